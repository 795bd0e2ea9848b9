"""``tune``: a seeded, bounded differential evolution over a controller's knobs on a training set.

:func:`scipy.optimize.differential_evolution` with ``seed=``, Latin-hypercube initialisation, the untuned
design as one member of the first population (``x0``; so the result is never worse than the untuned design
on the training set), no polishing, ``updating="immediate"`` and one worker: for a seed, a controller and
a training set the candidates, their order and the result are the same on every run (the flights are
seeded; ``tests/test_tuning.py`` asserts it). The budget is a number of candidate evaluations: the
population is ``popsize x dims`` and the generations ``budget // population - 1``.
"""

from __future__ import annotations

import contextlib
import math
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import scipy.optimize

from radarfly.sim.batch import DEFAULT_BATCH
from radarfly.tuning.objective import Evaluation, TrainingSet, evaluate, evaluate_many
from radarfly.tuning.replay import replay
from radarfly.tuning.space import TuningSpace, tuning_space
from radarfly.vehicle import VehicleParams

#: Population of the differential evolution per knob.
POPSIZE = 4
#: Default number of candidate evaluations of ``radarfly tune``.
DEFAULT_BUDGET = 48
#: Per controller: the unknown trials per lockstep round whose "accepted" outcome the replay follows too,
#: and the largest round, candidates (:func:`radarfly.tuning.replay.replay`). A PID round's fixed cost
#: (its 1000 steps) is worth more candidates than a phase holds, so it guesses; an LQR candidate costs
#: its weight fit (about 25 Riccati solves), so its rounds fly the next three unknown trials alone.
ROUNDS: dict[str, tuple[int, int]] = {"pid": (8, 16), "lqr": (0, 3)}


@dataclass(frozen=True)
class TuneResult:
    """The outcome of :func:`tune`."""

    controller: str
    """Tuned controller."""
    space: TuningSpace
    """Its knobs."""
    x: tuple[float, ...]
    """The best point."""
    best: Evaluation
    """Its evaluation on the training set."""
    untuned: Evaluation
    """The untuned design's evaluation on the same set."""
    table: dict[str, Any]
    """The ``[controller]`` table to fly: the base table with the tuned sub-tables merged in."""
    evaluations: int
    """Candidates flown."""
    seed: int
    """The optimiser's and the training set's seed."""
    history: list[tuple[tuple[float, ...], Evaluation]] = field(default_factory=list)
    """Every candidate in evaluation order."""


def merged(base: dict[str, Any], tuned: dict[str, Any]) -> dict[str, Any]:
    """``base`` with the tuned sub-tables merged in key by key.

    A tuned ratio (``position.bandwidth_scale``...) replaces the base's absolute key for it too, which would
    otherwise win over the ratio (:data:`radarfly.tuning.space.ABSOLUTE_OF`).
    """
    from radarfly.control.gains import merge_tables
    from radarfly.tuning.space import ABSOLUTE_OF

    bare = dict(base)
    for sub, keys in tuned.items():
        if isinstance(keys, dict) and isinstance(bare.get(sub), dict):
            drop = {ABSOLUTE_OF[k] for k in keys if k in ABSOLUTE_OF}
            bare[sub] = {k: v for k, v in bare[sub].items() if k not in drop}
    return merge_tables(bare, tuned)


@contextlib.contextmanager
def one_blas_thread() -> Iterator[None]:
    """BLAS on one thread inside the block (threadpoolctl, where installed; else as configured).

    The tuning's linear algebra is small (the LQR design's Riccati solves on 6 x 6 pencils, the lockstep's
    (B, 12) arrays): a second BLAS thread only adds its hand-over, which costs more than
    the solve itself.
    """
    try:
        from threadpoolctl import threadpool_limits
    except ImportError:  # pragma: no cover - the `fast` extra installs it
        yield
        return
    with threadpool_limits(limits=1, user_api="blas"):
        yield


@one_blas_thread()
def tune(
    controller: str,
    *,
    params: VehicleParams | None = None,
    base: dict[str, Any] | None = None,
    seed: int = 0,
    budget: int = DEFAULT_BUDGET,
    training: TrainingSet | None = None,
    progress: Callable[[int, int, Evaluation, Evaluation], None] | None = None,
    batch: int | None = DEFAULT_BATCH,
) -> TuneResult:
    """Tune ``controller``'s knobs (:func:`tuning_space`) on ``training`` with a seeded optimiser.

    Parameters
    ----------
    controller
        ``"lpv-mpc-itasmc"``, ``"pid"`` or ``"lqr"``.
    params
        The airframe (None: the reference airframe); the plant of the training flights is its disturbed copy.
    base
        The scenario's ``[controller]`` table (rates, preset, cbf...); the tuned keys override its own.
    seed
        Seed of the optimiser and of the training set's disturbance draws (``training.seed`` is replaced).
    budget
        Candidate evaluations (at least one population, ``POPSIZE x dims``).
    training
        References, disturbances and limits (None: :class:`TrainingSet` defaults).
    progress
        Called as ``progress(done, budget, latest, best)`` after each candidate.
    batch
        Flights flown together in lockstep: the candidates of a phase (the initial population, a
        generation) are evaluated together (:func:`radarfly.tuning.replay.replay`), with the result of
        flying them one by one, when the controller has an array form
        (:func:`radarfly.control.batch.batched_controller`); None, or no array form: one at a time.
    """
    from radarfly.control.gains import resolve_gains

    params = params or VehicleParams()
    # the scenario's table with any `gains = "<preset>"` expanded: the tuned keys go on top of it
    base = resolve_gains(controller, {k: v for k, v in dict(base or {}).items() if k != "name"})
    training = TrainingSet(
        **{**(training or TrainingSet()).__dict__, "seed": int(seed)}  # type: ignore[arg-type]
    )
    space = tuning_space(controller, params, base)
    dims = len(space.knobs)
    pop = POPSIZE * dims
    budget = max(int(budget), pop)
    maxiter = max(0, budget // pop - 1)
    history: list[tuple[tuple[float, ...], Evaluation]] = []
    best: list[Evaluation] = []
    total = (maxiter + 1) * pop

    def record(x: tuple[float, ...], ev: Evaluation) -> None:
        history.append((x, ev))
        if not best or ev.cost < best[0].cost:
            best[:] = [ev]
        if progress is not None:
            progress(len(history), total, ev, best[0])

    def solve(objective: Callable[[tuple[float, ...]], float]) -> None:
        scipy.optimize.differential_evolution(
            lambda xv: objective(tuple(float(v) for v in xv)),
            space.bounds,
            seed=np.random.default_rng(seed),
            maxiter=maxiter,
            popsize=POPSIZE,
            init="latinhypercube",
            x0=np.array(space.default),
            polish=False,
            tol=0.0,
            atol=0.0,
            updating="immediate",
            workers=1,
        )

    def tables(xs: Sequence[tuple[float, ...]]) -> list[dict[str, Any]]:
        return [merged(base, space.to_table(x)) for x in xs]

    cache: dict[tuple[float, ...], Evaluation] = {}
    if batch is not None and not _steps_as_arrays(controller, params, base):
        batch = (
            None  # objects in lockstep gain only the plant's share; the replay's wrong guesses cost flights
        )
    if batch is None:  # one candidate after another, each flight alone: the specification

        def run(x: tuple[float, ...]) -> float:
            if x not in cache:
                cache[x] = evaluate(controller, tables([x])[0], params, training)
                record(x, cache[x])
            return cache[x].cost

        solve(run)
    else:
        _, cache = replay(
            solve,
            lambda xs: evaluate_many(controller, tables(xs), params, training, batch=batch),
            lambda ev: ev.cost,
            pop,
            on_confirmed=record,
            spread=ROUNDS.get(controller, (0, pop))[0],
            limit=ROUNDS.get(controller, (0, pop))[1],
        )
    if space.default not in {x for x, _ in history}:  # x0, asked in any run, scaled back to within an ulp
        untuned_table = tables([space.default])[0]
        # the same table (the knobs are written rounded): its flights are those of that candidate
        same = next((cache[x] for x, _ in history if tables([x])[0] == untuned_table), None)
        cache[space.default] = same or evaluate(controller, untuned_table, params, training)
        record(space.default, cache[space.default])
    x_best = min(history, key=lambda h: h[1].cost)[0]
    untuned = cache[space.default]
    return TuneResult(
        controller,
        space,
        x_best,
        cache[x_best],
        untuned,
        merged(base, space.to_table(x_best)),
        len(history),
        int(seed),
        history,
    )


def _steps_as_arrays(controller: str, params: VehicleParams, base: dict[str, Any]) -> bool:
    """Tell whether ``controller`` with the ``base`` table has a baseline's array form in the lockstep.

    The cascade's array form is not used: its single flight runs compiled, and its candidates fly slower
    in lockstep (decision 0085).
    """
    from radarfly.control import make_controller
    from radarfly.control.batch import batched_controller

    return batched_controller([make_controller(controller, params, config=base)]) is not None


def _toml_value(v: object) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int | float):
        return repr(float(v)) if isinstance(v, float) and math.isfinite(v) else repr(v)
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(v, list | tuple):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    raise TypeError(f"cannot write {v!r} as TOML")


def gains_toml(result: TuneResult, comment: str = "") -> str:
    """The ``[controller]`` table of ``result`` as TOML, with the training figures as comments."""
    b, u = result.best, result.untuned
    lines = [
        f"# radarfly tune --controller {result.controller} --seed {result.seed}: "
        f"{result.evaluations} candidates",
        *(f"# {line}" for line in comment.splitlines() if line),
        "# knobs: "
        + ", ".join(f"{k.name} = {v:.4g}" for k, v in zip(result.space.knobs, result.x, strict=True)),
        f"# training cost {b.cost:.4g} m (untuned {u.cost:.4g}); "
        f"RMSE {b.rmse:.4g} m (untuned {u.rmse:.4g}); "
        f"tilt {b.tilt_deg:.3g} deg; saturation {b.saturation:.3g}; "
        f"jitter {b.jitter:.3g}; effort {b.effort:.3g}",
        "[controller]",
        f"name = {_toml_value(result.controller)}",
    ]
    subs = {k: v for k, v in result.table.items() if isinstance(v, dict)}
    lines += [f"{k} = {_toml_value(v)}" for k, v in result.table.items() if not isinstance(v, dict)]
    for key, sub in subs.items():
        lines += ["", f"[controller.{key}]"]
        lines += [f"{k} = {_toml_value(v)}" for k, v in sub.items()]
    return "\n".join(lines) + "\n"


def write_gains(result: TuneResult, path: str | Path, comment: str = "") -> Path:
    """Write :func:`gains_toml` to ``path`` (parents created); return the path."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(gains_toml(result, comment), encoding="utf-8")
    return path


__all__ = ["DEFAULT_BUDGET", "POPSIZE", "TuneResult", "gains_toml", "tune", "write_gains"]
