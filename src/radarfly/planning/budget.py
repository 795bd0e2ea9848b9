"""Keeping the planner's time budget where one call could take seconds: set-up, straight line, lattice.

A cold set-up (the line-of-sight tables) longer than the budget is stopped at the budget's end
(:func:`radarfly.world.table_build.tables_until`), keeps what it built in the disk cache and fails with
:class:`SetupTimeoutError`. A straight start -> goal edge across a huge world (1,000 km at 2 m: 700,000
samples) takes seconds in one vectorised call, past any budget; :func:`straight_line_valid` checks it in
pieces with the deadline checked between them. The warm-start lattice aims at 8,000 vertices, but a flat
world (1,000 km x 200 m) keeps two layers and so holds 30x more: :func:`lattice_fits` says whether it can
be built in the time left (docs/planner.md, "The time budget").
"""

from __future__ import annotations

import math
import time

import numpy as np

from radarfly.errors import PlanningError
from radarfly.planning.lattice import lattice_axes
from radarfly.planning.validity import ValidityChecker
from radarfly.world import table_cache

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


def lattice_fits(checker: ValidityChecker, time_left: float) -> bool:
    """Whether the warm-start lattice can be built in ``time_left`` s.

    Always True for a lattice of at most 4x its target size (every ordinary world: its cost there is a few
    tens of ms, and the warm start is the planner's default behaviour); a larger one must fit its estimate
    (:data:`LATTICE_VERTEX_S` per vertex).
    """
    n = math.prod(len(a) for a in lattice_axes(checker.inner_bounds, LATTICE_TARGET))
    return n <= 4 * LATTICE_TARGET or n * LATTICE_VERTEX_S < time_left


def straight_line_valid(
    checker: ValidityChecker, start: np.ndarray, goal: np.ndarray, deadline: float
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
        if time.perf_counter() >= deadline:
            return False
        a = start + u * (k * piece)
        b = goal if (k + 1) * piece >= length else start + u * ((k + 1) * piece)
        if not checker.edges_valid(a[None, :], b[None, :])[0]:
            return False
    return True
