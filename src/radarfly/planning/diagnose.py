"""Why a search found no path: a flood fill over the free space says whether an end is walled in.

When the RRT*'s first phase ends without a path, "the start is enclosed" and "the budget was too small" call
for opposite remedies. :func:`free_space_fill` decides between them by a reachability test that does not
depend on the search: the free space is voxelised at ``cell`` metres (the planner's resolution, coarsened
so that the grid holds at most :data:`MAX_CELLS` cells), each cell centre is checked with the planner's own
validity checker, and the valid cells are labelled into 26-connected components
(:func:`scipy.ndimage.label`). Each end joins the valid cells within 1.5 cells of it that it sees by a valid
straight edge. When no component joined to the start is joined to the goal, the end whose free space is
smaller is walled in (radar coverage + margin, terrain + clearance or the bounds close it); otherwise the
free space connects them and the failure was the budget's.

Passages narrower than a cell are invisible to the fill, so "walled in" holds at the cell size the message
names; walls thinner than a cell (never a coverage sphere or a hillside at these sizes) could be leaked
through, which makes the fill say "connected" rather than claim an enclosure it has not shown.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import ndimage

from radarfly.planning.validity import ValidityChecker

#: Most cells of the flood fill's grid (the cell is coarsened until the grid fits): tens of ms of checks.
MAX_CELLS = 50_000


@dataclass(frozen=True)
class FreeSpaceFill:
    """The result of :func:`free_space_fill`.

    Attributes
    ----------
    connected
        Whether some free-space component joined to the start is joined to the goal.
    cell
        Cell size of the fill, m.
    start_cells, goal_cells
        Cells of the components joined to each end (0: the end sees no valid cell centre).
    start_reach_m, goal_reach_m
        Farthest cell centre of those components from each end, m.
    """

    connected: bool
    cell: float
    start_cells: int
    goal_cells: int
    start_reach_m: float
    goal_reach_m: float

    @property
    def walled(self) -> str | None:
        """``"start"`` or ``"goal"`` when the fill shows that end walled in, else None."""
        if self.connected or self.start_cells == 0 or self.goal_cells == 0:
            return None  # an end that sees no cell centre: the grid is too coarse there to show anything
        return "start" if self.start_cells <= self.goal_cells else "goal"

    def describe(self, end: str) -> str:
        """One clause on the walled-in ``end`` for an error message."""
        cells = self.start_cells if end == "start" else self.goal_cells
        reach = self.start_reach_m if end == "start" else self.goal_reach_m
        other = "goal" if end == "start" else "start"
        return (
            f"the {end} is walled in: a flood fill over the free space in {self.cell:.1f} m cells reaches "
            f"{cells} cells from it, up to {reach:.0f} m away, and none the {other} reaches (radar "
            "coverage + margin, terrain + clearance or the bounds close it)"
        )


def fill_cell(checker: ValidityChecker, max_cells: int = MAX_CELLS) -> float:
    """Cell size of the fill: the checker's resolution, coarsened until the grid holds ``max_cells``."""
    extent = np.maximum(checker.inner_bounds[:, 1] - checker.inner_bounds[:, 0], 1e-9)
    return max(float(checker.resolution), float((np.prod(extent) / max_cells) ** (1.0 / 3.0)))


def fill_counts(extent: np.ndarray, finest: float, max_cells: int) -> list[int]:
    """Cells along each axis: cubes of one size holding about ``max_cells``, at least 3 across a thin axis.

    A thin axis (a flat, wide world's height) gets 3 cells and the others share the rest of the cells; no
    cell is finer than ``finest`` (the checker's resolution).
    """
    extent = np.maximum(np.asarray(extent, dtype=float), 1e-9)
    thin = np.zeros(len(extent), dtype=bool)
    for _ in range(len(extent)):
        free = ~thin
        budget = max_cells / 3.0 ** int(thin.sum())
        cell = max(finest, float((np.prod(extent[free]) / budget) ** (1.0 / max(int(free.sum()), 1))))
        now_thin = free & (extent < 3.0 * cell)
        if not now_thin.any():
            break
        thin |= now_thin
    return [3 if t else max(3, int(np.ceil(e / cell))) for e, t in zip(extent, thin, strict=True)]


def free_space_fill(
    checker: ValidityChecker, start: np.ndarray, goal: np.ndarray, max_cells: int = MAX_CELLS
) -> FreeSpaceFill:
    """Label the free space in cells and say whether it connects ``start`` and ``goal`` (module doc)."""
    b = checker.inner_bounds
    counts = fill_counts(b[:, 1] - b[:, 0], float(checker.resolution), max_cells)
    axes = [lo + (np.arange(n) + 0.5) * ((hi - lo) / n) for (lo, hi), n in zip(b, counts, strict=True)]
    cell = max(float(a[1] - a[0]) if len(a) > 1 else 0.0 for a in axes)
    shape = tuple(len(a) for a in axes)
    grids = np.meshgrid(*axes, indexing="ij")
    pts = np.column_stack([g.ravel() for g in grids])
    free = checker.valid(pts).reshape(shape)
    labels, _ = ndimage.label(free, structure=np.ones((3, 3, 3), dtype=bool))
    flat = labels.ravel()

    def joined(p: np.ndarray) -> np.ndarray:
        d = np.linalg.norm(pts - p, axis=1)
        cand = np.flatnonzero((flat > 0) & (d <= 1.5 * cell * np.sqrt(3.0)))
        if cand.size == 0:
            return np.zeros(0, dtype=flat.dtype)
        ok = checker.edges_valid(np.repeat(p[None, :], cand.size, axis=0), pts[cand])
        return np.unique(flat[cand[ok]])

    def extent_of(comps: np.ndarray, p: np.ndarray) -> tuple[int, float]:
        if comps.size == 0:
            return 0, 0.0
        mine = np.isin(flat, comps)
        return int(mine.sum()), float(np.max(np.linalg.norm(pts[mine] - p, axis=1)))

    start, goal = np.asarray(start, dtype=float), np.asarray(goal, dtype=float)
    s_comp, g_comp = joined(start), joined(goal)
    s_cells, s_reach = extent_of(s_comp, start)
    g_cells, g_reach = extent_of(g_comp, goal)
    connected = bool(np.intersect1d(s_comp, g_comp).size)
    return FreeSpaceFill(connected, cell, s_cells, g_cells, s_reach, g_reach)


__all__ = ["MAX_CELLS", "FreeSpaceFill", "fill_cell", "fill_counts", "free_space_fill"]
