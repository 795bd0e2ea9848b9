"""Keeping the planner's time budget where one call could take seconds: set-up, straight line, lattice.

A cold set-up (the line-of-sight tables) longer than the budget is stopped at the budget's end
(:func:`radarfly.world.table_build.tables_until`), keeps what it built in the disk cache and fails with
:class:`SetupTimeoutError`. A straight start -> goal edge across a huge world (1,000 km at 2 m: 700,000
samples) takes seconds in one vectorised call, past any budget; :func:`straight_line_valid` checks it in
pieces with the deadline checked between them. The warm-start lattice aims at 8,000 vertices, but a flat
world (1,000 km x 200 m) keeps two layers and so holds 30x more: :func:`lattice_fits` says whether it can
be built in the time left (docs/concepts/planner.md; work budgets: docs/guide/reproducibility.md).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from radarfly.errors import PlanningError
from radarfly.planning.lattice import lattice_axes
from radarfly.planning.validity import ValidityChecker
from radarfly.world import table_cache

if TYPE_CHECKING:
    from radarfly.scenario import PlannerConfig, Scenario

#: Samples per call of the straight-line check: 100 km at the 2 m edge resolution.
STRAIGHT_PIECE_SAMPLES = 50_000
#: Vertices the warm-start lattice aims at (``LazyLattice``'s default ``target_points``).
LATTICE_TARGET = 8_000
#: Wall time per lattice vertex of building the lattice and its first search, s: about 3 us on a
#: 235,000-vertex lattice (1,000 km x 1,000 km x 200 m, 5 radars) on an idle core, more than twice that on a
#: busy machine; 10 us keeps the warm start within the budget on a busy one.
LATTICE_VERTEX_S = 1.0e-5


class SetupTimeoutError(PlanningError):
    """The set-up (the line-of-sight tables) took the whole budget: the plan stopped before its search.

    Attributes: ``setup_s`` and ``budget_s`` (s), ``built`` and ``total`` (radars whose tables are built,
    of those the mission needs; the built ones are in the disk cache when it is on, so the next run on
    the same world resumes from them).
    """

    def __init__(self, setup_s: float, budget_s: float, built: int, total: int) -> None:
        self.setup_s, self.budget_s, self.built, self.total = setup_s, budget_s, built, total
        cached = "built and cached: run again or"
        if table_cache.cache_dir() is None:
            cached = "built (the disk cache is off, RADARFLY_CACHE_DIR):"
        super().__init__(
            f"set-up (line-of-sight tables) took {setup_s:.2f} s of the {budget_s:g} s budget; {built} of "
            f"{total} radars {cached} raise planner.time_budget_s"
        )


def lattice_fits(checker: ValidityChecker, time_left: float | None) -> bool:
    """Whether the warm-start lattice can be built in ``time_left`` s (None: a work budget, always).

    Always True for a lattice of at most 4x its target size (every ordinary world: its cost there is a few
    tens of ms, and the warm start is the planner's default behaviour); a larger one must fit its estimate
    (:data:`LATTICE_VERTEX_S` per vertex).
    """
    if time_left is None:
        return True
    n = math.prod(len(a) for a in lattice_axes(checker.inner_bounds, LATTICE_TARGET))
    return n <= 4 * LATTICE_TARGET or n * LATTICE_VERTEX_S < time_left


def straight_line_valid(
    checker: ValidityChecker, start: np.ndarray, goal: np.ndarray, deadline: float | None
) -> bool:
    """Whether the straight edge ``start -> goal`` is valid; False when ``deadline`` passes first.

    Checked in pieces of at most :data:`STRAIGHT_PIECE_SAMPLES` samples. The pieces start at multiples of
    the check resolution from ``start``, so their samples are the whole edge's (nested,
    :func:`~radarfly.planning.validity.sample_segments`); an edge of one piece is the one call it always was
    (bit for bit). ``deadline`` is a ``time.perf_counter()`` value.
    """
    start, goal = np.asarray(start, dtype=float), np.asarray(goal, dtype=float)
    length = float(np.linalg.norm(goal - start))
    piece = checker.resolution * STRAIGHT_PIECE_SAMPLES
    if length <= piece:
        return bool(checker.edges_valid(start[None, :], goal[None, :])[0])
    u = (goal - start) / length
    for k in range(math.ceil(length / piece)):
        if deadline is not None and time.perf_counter() >= deadline:
            return False
        a = start + u * (k * piece)
        b = goal if (k + 1) * piece >= length else start + u * ((k + 1) * piece)
        if not checker.edges_valid(a[None, :], b[None, :])[0]:
            return False
    return True


class BudgetCeilingError(PlanningError):
    """A work budget's wall-clock ceiling passed before its samples were drawn.

    A work budget (``planner.max_samples``) never returns a different plan because the machine is slow:
    when ``planner.max_wall_s`` is set and passes first, the plan fails with this error instead.
    Attributes: ``samples`` (drawn when it passed), ``max_samples``, ``ceiling_s`` and ``elapsed_s``.
    """

    def __init__(self, what: str, samples: int, max_samples: int, ceiling_s: float, elapsed_s: float) -> None:
        self.samples, self.max_samples = samples, max_samples
        self.ceiling_s, self.elapsed_s = ceiling_s, elapsed_s
        super().__init__(
            f"{what}: the wall-clock ceiling of {ceiling_s:g} s passed after {elapsed_s:.2f} s with "
            f"{samples} of {max_samples} samples drawn; the work budget returns its plan or none, never a "
            "shorter search's (raise max_wall_s, lower max_samples, or plan on a less loaded machine)"
        )


@dataclass(frozen=True)
class Budget:
    """How long a search runs: a work budget (samples) or the anytime wall-clock budget (seconds).

    Attributes
    ----------
    seconds
        Anytime mode: the wall-clock budget of the whole plan, s; the search stops on the clock.
        Work mode: None.
    samples
        Work mode: the search stops after this many samples, never on the clock; every other phase (the
        straight line, the lattice warm start, the polish) runs to its end. Anytime mode: None.
    ceiling_s
        Work mode only: a wall-clock ceiling, s (None: none); passing it raises
        :class:`BudgetCeilingError` instead of returning a shorter search's plan.
    """

    seconds: float | None = None
    samples: int | None = None
    ceiling_s: float | None = None

    def __post_init__(self) -> None:
        if (self.seconds is None) == (self.samples is None):
            raise ValueError("a budget is either seconds (anytime) or samples (work), not both or neither")
        if self.seconds is not None and not self.seconds > 0.0:
            raise ValueError(f"time_budget_s must be > 0, got {self.seconds}")
        if self.samples is not None and not self.samples >= 0:  # 0: the replay of a plan that drew none
            raise ValueError(f"max_samples must be >= 0, got {self.samples}")
        if self.ceiling_s is not None and not self.ceiling_s > 0.0:
            raise ValueError(f"max_wall_s must be > 0, got {self.ceiling_s}")

    @property
    def is_work(self) -> bool:
        """True for a work budget (deterministic: no decision reads the clock)."""
        return self.samples is not None

    @property
    def wall_s(self) -> float | None:
        """The wall time the plan may take: the anytime budget, the work budget's ceiling, or None."""
        return self.seconds if self.seconds is not None else self.ceiling_s

    def describe(self) -> str:
        """``"600 samples"`` or ``"0.5 s"``, for messages."""
        return f"{self.samples} samples" if self.samples is not None else f"{self.seconds:g} s"


def resolve_budget(
    cfg: PlannerConfig, time_budget_s: float | None = None, max_samples: int | None = None
) -> Budget:
    """The budget of one plan from a call's arguments and the scenario's ``[planner]`` table ``cfg``.

    A call's ``max_samples`` wins, then a call's ``time_budget_s`` (the anytime mode), then the scenario's
    ``max_samples``, then its ``time_budget_s``. A work budget takes ``cfg.max_wall_s`` as its ceiling.
    """
    ceiling = cfg.max_wall_s
    if max_samples is not None:
        return Budget(samples=int(max_samples), ceiling_s=ceiling)
    if time_budget_s is not None:
        return Budget(seconds=float(time_budget_s))
    if cfg.max_samples is not None:
        return Budget(samples=int(cfg.max_samples), ceiling_s=ceiling)
    return Budget(seconds=float(cfg.time_budget_s))


#: The work budget the products (``radarfly compare``) give a scenario that sets no ``max_samples``.
PRODUCT_MAX_SAMPLES = 600


def with_work_budget(scn: Scenario) -> Scenario:
    """``scn`` with ``planner.max_samples`` = :data:`PRODUCT_MAX_SAMPLES` when it sets none (else ``scn``)."""
    if scn.planner.max_samples is not None:
        return scn
    return scn.with_updates(planner={"max_samples": PRODUCT_MAX_SAMPLES})
