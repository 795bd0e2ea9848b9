"""Tuned against untuned: every controller with its shipped ``tuned`` gains and with its design gains.

Flown on held-out references (:data:`HELD_OUT`: none of them is in the tuning's training set) under
:data:`radarfly.campaign.compare.DISTURBED` with :data:`EVAL_SEEDS` randomised disturbance seeds (seed streams
distinct from the training's), plus one noise-only hover per seed for the motor-speed jitter. Each
statistic is a mean with its 95 % bootstrap interval over the seeds
(:func:`radarfly.experiments.stats.bootstrap_ci`).

The Pareto sweep (in :func:`run_tuned`) flies each controller's tuned table with its position bandwidth (its
first tuning knob) scaled by :data:`PARETO_FACTORS`: RMSE against control effort and noise jitter, the
trade each controller's tuning parameter moves along (figure ``paper_pareto.png``).

The paper-rate variant (:data:`radarfly.experiments.definitions.PAPER_RATE_VARIANT`) flies the same
references and seeds with every controller at the teaching example's rates (10 / 2.5 Hz) and one position
bandwidth (:func:`radarfly.experiments.definitions.paper_rate_tables`); :func:`paper_rate_lines` writes its
section of docs/results.md.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, Protocol, runtime_checkable

import numpy as np

from radarfly.campaign.compare import DISTURBED
from radarfly.control.cascade import LpvMpcItasmc
from radarfly.experiments.definitions import CASCADE, CONTROLLERS, PAPER_RATE_VARIANT, paper_rate_tables
from radarfly.experiments.stats import Interval, bootstrap_ci
from radarfly.experiments.text import ci_text
from radarfly.sim.references import Figure8, Helix, Hover, Step
from radarfly.tuning.objective import effort, jitter, noise_only, refused, saturated_steps, tilt_deg
from radarfly.vehicle import VehicleParams

if TYPE_CHECKING:
    from radarfly.sim.batch import FlightSpec
    from radarfly.sim.disturbance import DisturbanceModel
    from radarfly.sim.flightlog import FlightResult

#: Randomised disturbance seeds of the evaluation (and of ``--quick``).
EVAL_SEEDS = 20
QUICK_EVAL_SEEDS = 2
#: First seed of the evaluation's streams (the training uses seed 0's).
EVAL_SEED_BASE = 1000
#: Variants flown: the shipped tuned gains and the design ("untuned").
VARIANTS = {"tuned": {"gains": "tuned"}, "untuned": {}}
#: Position-bandwidth factors of the Pareto sweep, and its seeds.
PARETO_FACTORS = (0.5, 0.7, 1.0, 1.4, 2.0)
QUICK_PARETO_FACTORS = (0.7, 1.4)
PARETO_SEEDS = 3
#: Simulated seconds of each evaluation flight (quick mode).
EVAL_S = 15.0
QUICK_EVAL_S = 1.5
#: Noise-only hover of each seed, s.
HOVER_S = 5.0


def held_out(duration: float = EVAL_S) -> list[tuple[str, Any]]:
    """The held-out references (not in :func:`radarfly.tuning.objective.training_references`)."""
    return [
        ("helix r8 4 m/s", Helix(radius=8.0, speed=4.0, climb_rate=0.3, phase=1.0, duration=duration)),
        ("figure8 yaw", Figure8(size=6.0, period=9.0, yaw="velocity", duration=duration)),
        ("step 1.3 m", Step(step=(-1.0, 0.6, -0.4), t_step=1.0, duration=duration)),
    ]


@dataclass(frozen=True)
class EvalRecord:
    """One evaluation flight."""

    controller: str
    variant: str
    """``tuned``, ``untuned`` or ``pareto x<factor>``."""
    reference: str
    """Reference label (``hover`` for the noise-only flight)."""
    seed: int
    status: str
    rmse: float
    max_err: float
    effort: float
    jitter: float
    tilt_deg: float
    saturation: float
    bandwidth: float = float("nan")
    """Position bandwidth of the flown table, rad/s (the Pareto sweep's parameter)."""


def _disturbance(keys: dict[str, Any], seed: int, index: int) -> DisturbanceModel:
    from radarfly.scenario import DisturbanceConfig
    from radarfly.sim.disturbance import DisturbanceModel

    rng = np.random.default_rng([EVAL_SEED_BASE + seed, index])
    return DisturbanceModel.from_config(DisturbanceConfig(**keys), rng)


@runtime_checkable
class Designed(Protocol):
    """A controller designed at stated bandwidths (the baselines)."""

    bandwidths: tuple[float, float, float]
    """Position, attitude and yaw bandwidths, rad/s."""


def position_bandwidth(controller: str, table: dict[str, Any], params: VehicleParams) -> float:
    """The position bandwidth a table flies ``controller`` at, rad/s: read from the built controller.

    So its ratios are resolved against the controller's own design (derated for lag/delay where it derates)
    exactly as flown. A table the schema refuses (an LQR pair no Bryson weights reach) gives the bandwidth it
    asks for: the controller's built from the table's position-bandwidth key alone (NaN if that fails too).
    """
    from radarfly.control import make_controller
    from radarfly.control.gains import resolve_gains
    from radarfly.errors import ScenarioError

    def built(t: dict[str, Any]) -> float:
        ctrl = make_controller(controller, params, config=t)
        if isinstance(ctrl, LpvMpcItasmc):  # the cascade's own, after its lag rule
            return float(ctrl.position_bandwidth)
        if isinstance(ctrl, Designed):  # the baselines' (position, attitude, yaw)
            return float(ctrl.bandwidths[0])
        raise TypeError(f"controller {controller!r} reports no design bandwidth")

    try:
        return built(dict(table))
    except ScenarioError:
        pass
    full = resolve_gains(controller, dict(table))
    cascade = controller == CASCADE
    sub = "position" if cascade else controller
    keys = ("bandwidth", "bandwidth_scale") if cascade else ("bandwidth_position", "bandwidth_position_scale")
    alone = {k: v for k, v in dict(full.get(sub, {})).items() if k in keys}
    try:
        return built({k: v for k, v in full.items() if k not in ("position", "pid", "lqr")} | {sub: alone})
    except ScenarioError:
        return float("nan")


#: A task of the evaluation: ``(controller, variant, table, label, reference, seed, index, params)``.
EvalTask = tuple[str, str, dict[str, Any], str, Any, int, int, VehicleParams]
#: Flights of the evaluation flown together in lockstep (:func:`fly_evals`).
EVAL_BATCH = 64


def fly_eval(task: EvalTask) -> EvalRecord:
    """Fly one ``(controller, variant, table, label, reference, seed, index, params)`` task (workers)."""
    from radarfly.sim import simulate

    spec = _eval_spec(task)
    if isinstance(spec, EvalRecord):
        return spec
    return _eval_record(task, simulate(spec.controller, spec.reference, **spec.simulate_keywords()))


def fly_evals(tasks: list[EvalTask]) -> list[EvalRecord]:
    """:func:`fly_eval` of every task, the flights flown together in lockstep (equal records)."""
    from radarfly.sim.batch import simulate_many

    specs = [_eval_spec(task) for task in tasks]
    # the noise-only hovers apart from the disturbed flights: one draw layout per lockstep call, so each
    # draws its flights' noise and gusts as one table per chunk of steps
    hover = [t[3] == "hover" for t in tasks]
    flown = [(s, h) for s, h in zip(specs, hover, strict=True) if not isinstance(s, EvalRecord)]
    hovers = iter(simulate_many([s for s, h in flown if h], batch=EVAL_BATCH))
    disturbed = iter(simulate_many([s for s, h in flown if not h], batch=EVAL_BATCH))
    return [
        s if isinstance(s, EvalRecord) else _eval_record(t, next(hovers if h else disturbed))
        for t, s, h in zip(tasks, specs, hover, strict=True)
    ]


def _eval_spec(task: EvalTask) -> FlightSpec | EvalRecord:
    """The flight of a task, or its record when the controller's schema refuses the table."""
    from radarfly.control import make_controller
    from radarfly.sim.batch import FlightSpec

    name, variant, table, label, ref, seed, index, params = task
    why = refused(name, table, params)
    if why:
        nan = float("nan")
        bw = position_bandwidth(name, table, params)
        # a record of the flight's metrics, field by field (AgileRecord in agile.py has its own fields)
        return EvalRecord(name, variant, label, seed, why, nan, nan, nan, nan, nan, nan, bw)
    keys = noise_only(DISTURBED) if label == "hover" else dict(DISTURBED)
    return FlightSpec(
        controller=make_controller(name, params, config=table),
        reference=ref,
        params=params,
        disturbance=_disturbance(keys, seed, index),
        controller_name=name,
    )


def _eval_record(task: EvalTask, res: FlightResult) -> EvalRecord:
    name, variant, table, label, _ref, seed, _index, params = task
    sat = saturated_steps(res.log, params)
    return EvalRecord(
        name,
        variant,
        label,
        seed,
        res.status,
        float(res.metrics["rmse_pos_m"]),
        float(res.metrics["max_err_pos_m"]),
        effort(res.log, params),
        jitter(res.log, params),
        tilt_deg(res.log),
        float(np.mean(sat)) if sat.size else 0.0,
        position_bandwidth(name, table, params),
    )


def _fly_all(tasks: list[EvalTask], jobs: int) -> list[EvalRecord]:
    """The records of ``tasks`` in order: runs of :data:`EVAL_BATCH` flown in lockstep on ``jobs`` workers."""
    from radarfly.runtime.parallel import process_map

    size = max(1, min(EVAL_BATCH, -(-len(tasks) // max(1, jobs))))
    runs = [tasks[j : j + size] for j in range(0, len(tasks), size)]
    return [r for records in process_map(fly_evals, runs, workers=jobs) for r in records]


def _tasks(
    tables: dict[tuple[str, str], dict[str, Any]], seeds: int, duration: float, params: VehicleParams
) -> list[EvalTask]:
    refs = held_out(duration)
    out = []
    for (name, variant), table in tables.items():
        for s in range(seeds):
            for i, (label, ref) in enumerate(refs):
                out.append((name, variant, table, label, ref, s, i, params))
            out.append(
                (name, variant, table, "hover", Hover(duration=min(HOVER_S, duration)), s, len(refs), params)
            )
    return out


@dataclass
class TunedRun:
    """The tuned/untuned evaluation and the Pareto sweep."""

    records: list[EvalRecord]
    pareto: list[EvalRecord] = field(default_factory=list)
    seeds: int = EVAL_SEEDS
    duration_s: float = EVAL_S
    paper_rate: list[EvalRecord] = field(default_factory=list)
    """The paper-rate variant at equal position bandwidths (same references and seeds)."""

    def select(self, **match: object) -> list[EvalRecord]:
        """Records whose fields equal every given value."""
        return [r for r in self.records if all(getattr(r, k) == v for k, v in match.items())]


def pareto_table(controller: str, factor: float, params: VehicleParams) -> dict[str, Any]:
    """The tuned table of ``controller`` with its position bandwidth scaled by ``factor``.

    The presets store ratios to the derived design (``docs/control.md``, section 11), so this scales the
    position ratio (``position.bandwidth_scale``, ``<table>.bandwidth_position_scale``). The cascade keeps its
    tuned boundary-layer ratio (``Phi`` follows its design value at the new bandwidth); the baselines keep
    their tuned attitude ratio. ``params`` (the airframe) is not needed for ratios; kept for the callers.
    """
    from radarfly.control.gains import resolve_gains

    tuned = resolve_gains(controller, dict(VARIANTS["tuned"]))
    cascade = controller == CASCADE
    sub, key = ("position", "bandwidth_scale") if cascade else (controller, "bandwidth_position_scale")
    values = dict(tuned.get(sub, {}))
    absolute = "bandwidth" if cascade else "bandwidth_position"
    if absolute in values:  # an absolute preset value (wins over a ratio): scale it
        values[absolute] = factor * float(values[absolute])
    else:
        values[key] = factor * float(values.get(key, 1.0))
    return {**tuned, sub: values}


def run_tuned(
    *, quick: bool = False, seeds: int | None = None, jobs: int = 1, params: VehicleParams | None = None
) -> TunedRun:
    """Fly every controller tuned and untuned on the held-out references, then the Pareto sweep."""
    from radarfly.control.gains import available_gain_presets

    params = params or VehicleParams()
    n = (QUICK_EVAL_SEEDS if quick else EVAL_SEEDS) if seeds is None else int(seeds)
    duration = QUICK_EVAL_S if quick else EVAL_S
    have = available_gain_presets().get("tuned", [])
    tables = {
        (name, variant): table
        for name in CONTROLLERS
        for variant, table in VARIANTS.items()
        if variant != "tuned" or name in have
    }
    records = _fly_all(_tasks(tables, n, duration, params), jobs)
    factors = QUICK_PARETO_FACTORS if quick else PARETO_FACTORS
    sweep = {
        (name, f"pareto x{f:g}"): pareto_table(name, f, params)
        for name in CONTROLLERS
        if name in have
        for f in factors
    }
    pareto = _fly_all(_tasks(sweep, 1 if quick else PARETO_SEEDS, duration, params), jobs)
    slow = {(name, PAPER_RATE_VARIANT): t for name, t in paper_rate_tables(params).items()}
    paper_rate = _fly_all(_tasks(slow, n, duration, params), jobs)
    return TunedRun(records, pareto, n, duration, paper_rate)


@dataclass(frozen=True)
class VariantSummary:
    """A controller variant over the held-out references: means with 95 % bootstrap intervals over seeds."""

    controller: str
    variant: str
    rmse: Interval
    """Per seed: the geometric mean over the references of the position RMSE, m (as the tuning's objective:
    a step's large RMSE does not drown the curves')."""
    effort: Interval
    """Per seed: the mean over the references of the RMS motor-speed deviation, hover speeds."""
    jitter: Interval
    """Per seed: the noise-only hover's jitter, hover speeds."""
    failed: int
    """Flights that did not fly to their end."""
    by_reference: dict[str, Interval]
    """Per reference: the RMSE over the seeds, m."""
    bandwidth: float = float("nan")
    """Position bandwidth, rad/s."""


def summarise_variant(records: list[EvalRecord], controller: str, variant: str) -> VariantSummary | None:
    """The :class:`VariantSummary` of one controller variant (None: not flown)."""
    recs = [r for r in records if r.controller == controller and r.variant == variant]
    if not recs:
        return None
    flights = [r for r in recs if r.reference != "hover"]
    seeds = sorted({r.seed for r in recs})
    labels = sorted({r.reference for r in flights})

    def per_seed(attr: str, geometric: bool = False) -> list[float]:
        out = []
        for s in seeds:
            v = np.array([getattr(r, attr) for r in flights if r.seed == s], dtype=float)
            out.append(
                float(np.exp(np.mean(np.log(np.maximum(v, 1e-9))))) if geometric else float(np.mean(v))
            )
        return out

    hover = [r.jitter for r in recs if r.reference == "hover"]
    return VariantSummary(
        controller,
        variant,
        bootstrap_ci(per_seed("rmse", geometric=True)),
        bootstrap_ci(per_seed("effort")),
        bootstrap_ci(hover),
        sum(r.status != "ok" for r in recs),
        {lab: bootstrap_ci([r.rmse for r in flights if r.reference == lab]) for lab in labels},
        float(recs[0].bandwidth),
    )


def summaries(run: TunedRun) -> list[VariantSummary]:
    """Every controller variant flown, tuned first."""
    out = []
    for name in CONTROLLERS:
        for variant in VARIANTS:
            s = summarise_variant(run.records, name, variant)
            if s is not None:
                out.append(s)
    return out


def paper_rate_summaries(run: TunedRun) -> list[VariantSummary]:
    """The paper-rate variant of every controller flown (empty if not flown)."""
    out = [summarise_variant(run.paper_rate, name, PAPER_RATE_VARIANT) for name in CONTROLLERS]
    return [s for s in out if s is not None]


def paper_rate_lines(run: TunedRun) -> list[str]:
    """The results.md section of the paper-rate variant (empty if not flown): a table and its reading."""
    rows = paper_rate_summaries(run)
    if not rows:
        return []
    refs = [label for label, _ in held_out(run.duration_s)]
    out = [
        "## Paper rates at equal bandwidths",
        "",
        'Every controller at the teaching example\'s rates (`preset = "paper"`: attitude 10 Hz, position '
        f"2.5 Hz) and at one position bandwidth, {rows[0].bandwidth:.3g} rad/s (the rates' own, which PID "
        "and LQR take by default; the cascade's preset alone would fly the teaching example's sqrt(2) "
        f"rad/s), on the held-out references and {run.seeds} disturbance seeds of the section above. RMSE "
        "in cm (geometric mean over the references per seed), means with 95 % bootstrap intervals.",
        "",
        "| controller | position bandwidth [rad/s] | RMSE [cm] | effort | noise jitter | "
        + " | ".join(f"{lab} [cm]" for lab in refs)
        + " | failed |",
        "|---|---:|---:|---:|---:|" + "---:|" * len(refs) + "---:|",
    ]
    for s in rows:
        per = " | ".join(ci_text(s.by_reference.get(lab), 100.0) for lab in refs)
        out.append(
            f"| {s.controller} | {s.bandwidth:.3g} | {ci_text(s.rmse, 100.0)} | {ci_text(s.effort)} | "
            f"{ci_text(s.jitter)} | {per} | {s.failed} |"
        )
    best = min(rows, key=lambda s: s.rmse.mean)
    cascade = next((s for s in rows if s.controller == CASCADE), None)
    out.append("")
    if cascade is not None and best.controller != CASCADE:
        sep = best.rmse.hi < cascade.rmse.lo
        out.append(
            f"- At the paper's rates {best.controller} tracks best ({best.rmse.mean * 100:.3g} cm against "
            f"the cascade's {cascade.rmse.mean * 100:.3g} cm; intervals "
            f"{'separated' if sep else 'overlapping'})."
        )
    elif cascade is not None:
        others = [s for s in rows if s is not cascade]
        sep = all(cascade.rmse.hi < s.rmse.lo for s in others)
        out.append(
            f"- At the paper's rates the cascade tracks best ({cascade.rmse.mean * 100:.3g} cm; "
            + ", ".join(f"{s.controller} {s.rmse.mean * 100:.3g} cm" for s in others)
            + f"; intervals {'separated' if sep else 'overlapping'})."
        )
    out.append("")
    return out


def pareto_points(run: TunedRun, controller: str) -> list[VariantSummary]:
    """The Pareto sweep of ``controller``, by increasing bandwidth."""
    variants = sorted({r.variant for r in run.pareto if r.controller == controller})
    pts = [summarise_variant(run.pareto, controller, v) for v in variants]
    return sorted((p for p in pts if p is not None), key=lambda p: p.bandwidth)


__all__ = [
    "EVAL_SEEDS",
    "PARETO_FACTORS",
    "VARIANTS",
    "EvalRecord",
    "TunedRun",
    "VariantSummary",
    "fly_eval",
    "held_out",
    "paper_rate_lines",
    "paper_rate_summaries",
    "pareto_points",
    "pareto_table",
    "position_bandwidth",
    "run_tuned",
    "summaries",
    "summarise_variant",
]
