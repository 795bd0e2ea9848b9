"""The ``grid`` reference planner: Dijkstra on a 26-connected voxel graph, then the taut-string polish.

A 26-connected lattice path over-estimates the continuous optimum by 6-13 % (its steps are restricted to
26 directions), so its length is not a fair reference; its *homotopy class* is (the grid resolves every
corridor wider than a voxel). The polish (:func:`~radarfly.planning.shortcut.polish`, with a finer
subdivision than the RRT*'s) turns the voxel path into the shortest valid continuous path of that class:
that length is REF in the benchmarks.

To guard against a class that is shortest only on the lattice, the search is repeated with a corridor
around the first path blocked (``alternatives``); each candidate is polished and the cheapest wins.

Vertices are the lattice points ``min + i x grid_resolution`` that are valid; an edge joins two lattice
neighbours when the straight segment between them is valid (checked every ``edge_resolution``), weighted by
its cost (length + exposure_weight x exposure integral, the exposure from the trapezoid of the end points'
values). Start and goal join every vertex within 2 voxels they can see.
"""

from __future__ import annotations

import time

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import dijkstra

from radarfly.errors import PlanningError
from radarfly.planning.lattice import neighbour_pairs
from radarfly.planning.problem import BackendResult, Problem
from radarfly.planning.shortcut import polish
from radarfly.planning.tree import Tree
from radarfly.planning.validity import EdgeCost, ValidityChecker, densify
from radarfly.scenario.estimates import check_grid

#: Finest subdivision of the reference polish, m.
REF_MIN_SEGMENT = 2.5

#: Edges checked per call (bounds memory: ~10 samples of 24 bytes each).
_EDGE_CHUNK = 200_000


class VoxelGraph:
    """The valid lattice points and the valid edges between 26-neighbours.

    Parameters
    ----------
    checker
        Constraints.
    resolution
        Lattice spacing, m.
    exposure_weight
        Weight of the exposure term of the edge cost.
    """

    def __init__(self, checker: ValidityChecker, resolution: float, exposure_weight: float = 0.0) -> None:
        b = checker.inner_bounds
        self.axes = [np.arange(lo, hi + 1e-9, resolution) for lo, hi in b]
        self.shape = tuple(len(a) for a in self.axes)
        gx, gy, gz = np.meshgrid(*self.axes, indexing="ij")
        self.points = np.column_stack([gx.ravel(), gy.ravel(), gz.ravel()])
        self.valid = checker.valid(self.points)
        self.checker = checker
        self.weight = exposure_weight
        self.exposure = checker.world.exposure(self.points) if exposure_weight > 0 else None
        self.edges, self.lengths = self._lattice_edges()

    def _lattice_edges(self) -> tuple[np.ndarray, np.ndarray]:
        src, dst = neighbour_pairs(self.shape, self.valid)
        ok = np.zeros(len(src), dtype=bool)
        for s in range(0, len(src), _EDGE_CHUNK):
            a, b = src[s : s + _EDGE_CHUNK], dst[s : s + _EDGE_CHUNK]
            ok[s : s + _EDGE_CHUNK] = self.checker.edges_valid(self.points[a], self.points[b])
        edges = np.column_stack([src[ok], dst[ok]])
        lengths = np.linalg.norm(self.points[edges[:, 1]] - self.points[edges[:, 0]], axis=1)
        return edges, lengths

    def weights(self, edges: np.ndarray, lengths: np.ndarray) -> np.ndarray:
        """Edge costs, m."""
        if self.exposure is None:
            return lengths
        e = 0.5 * (self.exposure[edges[:, 0]] + self.exposure[edges[:, 1]])
        return lengths + self.weight * e * lengths

    def shortest(
        self, start: np.ndarray, goal: np.ndarray, blocked: np.ndarray | None = None
    ) -> np.ndarray | None:
        """Cheapest lattice path start -> goal as (K, 3) points, or None; ``blocked`` vertices are avoided."""
        n = len(self.points)
        edges, lengths = self.edges, self.lengths
        if blocked is not None:
            keep = ~(blocked[edges[:, 0]] | blocked[edges[:, 1]])
            edges, lengths = edges[keep], lengths[keep]
        s_e, s_l = self._attach(start, n, blocked)
        g_e, g_l = self._attach(goal, n + 1, blocked)
        all_e = np.vstack([edges, s_e, g_e])
        w = np.concatenate(
            [
                self.weights(edges, lengths),
                self._attach_weights(start, s_e, s_l),
                self._attach_weights(goal, g_e, g_l),
            ]
        )
        graph = coo_matrix((w, (all_e[:, 0], all_e[:, 1])), shape=(n + 2, n + 2)).tocsr()
        dist, pred = dijkstra(graph, directed=False, indices=n, return_predecessors=True)
        if not np.isfinite(dist[n + 1]):
            return None
        chain = [n + 1]
        while chain[-1] != n:
            chain.append(int(pred[chain[-1]]))
        pts = np.vstack([self.points, start[None, :], goal[None, :]])
        return pts[chain[::-1]]

    def _attach(self, p: np.ndarray, node: int, blocked: np.ndarray | None) -> tuple[np.ndarray, np.ndarray]:
        """Join an extra vertex ``node`` at ``p`` to the valid lattice points within 2 voxels it sees."""
        spacing = self.axes[0][1] - self.axes[0][0] if len(self.axes[0]) > 1 else 1.0
        d = np.linalg.norm(self.points - p, axis=1)
        cand = np.flatnonzero(self.valid & (d <= 2.0 * spacing * np.sqrt(3.0)))
        if blocked is not None:
            cand = cand[~blocked[cand]]
        ok = self.checker.edges_valid(np.repeat(p[None, :], len(cand), axis=0), self.points[cand])
        cand = cand[ok]
        return np.column_stack([np.full(len(cand), node), cand]), d[cand]

    def _attach_weights(self, p: np.ndarray, e: np.ndarray, lengths: np.ndarray) -> np.ndarray:
        if self.exposure is None or len(e) == 0:
            return lengths
        ep = float(self.checker.world.exposure(p[None, :])[0])
        return lengths + self.weight * 0.5 * (ep + self.exposure[e[:, 1]]) * lengths


def corridor(graph: VoxelGraph, path: np.ndarray, radius: float) -> np.ndarray:
    """Lattice vertices within ``radius`` (m) of a polyline, away from its ends (bool mask)."""
    from scipy.spatial import cKDTree

    pts = densify(path, graph.axes[0][1] - graph.axes[0][0])
    tree = cKDTree(pts[len(pts) // 10 : len(pts) - len(pts) // 10] if len(pts) > 10 else pts)
    d, _ = tree.query(graph.points, distance_upper_bound=radius)
    return np.isfinite(d)


def reference_path(
    checker: ValidityChecker,
    cost: EdgeCost,
    start: np.ndarray,
    goal: np.ndarray,
    resolution: float,
    *,
    alternatives: int = 2,
    min_segment: float = REF_MIN_SEGMENT,
) -> tuple[np.ndarray, np.ndarray, dict[str, float]]:
    """Compute the grid reference: ``(polished path, lattice path, info)``; see the module docstring.

    Raises
    ------
    PlanningError
        When the lattice has no path (the corridors are narrower than the voxels, or none exists).
    """
    t0 = time.perf_counter()
    graph = VoxelGraph(checker, resolution, cost.weight)
    t_graph = time.perf_counter() - t0
    first = graph.shortest(start, goal)
    if first is None:
        raise PlanningError(
            f"the {resolution:g} m voxel graph has no path from start to goal "
            f"({int(graph.valid.sum())} valid voxels): the goal is enclosed, or the passages are narrower "
            "than planner.grid_resolution"
        )
    candidates = [(first, polish(first, checker, cost, min_segment=min_segment))]
    blocked = np.zeros(len(graph.points), dtype=bool)
    for _ in range(alternatives):
        blocked |= corridor(graph, candidates[-1][0], 4.0 * resolution)
        alt = graph.shortest(start, goal, blocked)
        if alt is None:
            break
        candidates.append((alt, polish(alt, checker, cost, min_segment=min_segment)))
    costs = [cost.path(p) for _, p in candidates]
    k = int(np.argmin(costs))
    info = {
        "graph_s": t_graph,
        "vertices": float(graph.valid.sum()),
        "edges": float(len(graph.edges)),
        "candidates": float(len(candidates)),
        "candidate_costs": costs,
    }
    return candidates[k][1], candidates[k][0], info  # type: ignore[return-value]


def run_grid(problem: Problem, t0: float) -> BackendResult:
    """Run the ``grid`` backend of :func:`radarfly.planning.plan` (to the end: it ignores the budget).

    A voxel grid that cannot fit in memory is refused first (:func:`radarfly.scenario.estimates.check_grid`,
    the check ``load_scenario`` makes when the scenario names this backend; here for
    ``plan(backend="grid")``).
    """
    check_grid(problem.scn)
    cfg = problem.scn.planner
    smooth, lattice, info = reference_path(
        problem.checker, problem.cost, problem.start, problem.goal, cfg.grid_resolution
    )
    return BackendResult(
        waypoints=smooth,
        raw_waypoints=lattice,
        first_solution_time_s=info["graph_s"],
        tree=Tree.empty(),
        iterations=int(info["vertices"]),
        history=[],
        info=info,
    )
