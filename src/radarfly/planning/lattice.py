"""A fast first solution: a lazy search on a coarse 26-connected lattice.

The lattice spacing is chosen so that the flight volume holds about ``target_points`` vertices (29 m on the
ridge world, 97 m on the Jacksboro DEM). All vertices are checked in one vectorised call; edges between
valid neighbours are *assumed* valid (Lazy PRM, Bohlin & Kavraki 2000): Dijkstra
(``scipy.sparse.csgraph``) finds the shortest such path, only its edges are then checked (at the full
``edge_resolution``), the invalid ones are removed and the search repeats until a path checks out. The
result is an exactly valid path in the best homotopy class the lattice resolves, typically 5-10 % longer
than the continuous optimum, in 10-20 ms: the RRT* starts from it instead of from nothing. Corridors
narrower than the spacing are invisible to it; then no lattice path is found and the RRT*'s own
bidirectional search takes over. Further paths that avoid the corridors of the previous ones
(:meth:`LazyLattice.paths`) seed the RRT* with other homotopy classes.
"""

from __future__ import annotations

import copy
import itertools
import time
import weakref
from collections.abc import Callable
from typing import Any

import numpy as np
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import dijkstra

from radarfly.planning.validity import ValidityChecker, densify

#: Removal weight of an edge found invalid (any path using one is rejected).
_BLOCKED = 1.0e15


def half_offsets() -> np.ndarray:
    """Return the 13 offsets of the 26-neighbourhood whose first non-zero component is positive, (13, 3)."""
    out = [o for o in itertools.product((-1, 0, 1), repeat=3) if any(o) and [c for c in o if c][0] > 0]
    return np.array(out, dtype=np.intp)


def lattice_axes(bounds: np.ndarray, target_points: int) -> list[np.ndarray]:
    """Space coordinates evenly over each bounds range (ends included), about ``target_points`` in all."""
    extent = bounds[:, 1] - bounds[:, 0]
    spacing = float((np.prod(extent) / target_points) ** (1.0 / 3.0))
    counts = np.maximum(np.round(extent / spacing).astype(int), 1) + 1
    return [np.linspace(lo, hi, n) for (lo, hi), n in zip(bounds, counts, strict=True)]


class LazyLattice:
    """The lattice graph with vertex validity known and edge validity discovered on demand.

    Parameters
    ----------
    checker
        Constraints.
    target_points
        Approximate number of lattice vertices.
    """

    def __init__(self, checker: ValidityChecker, target_points: int = 8_000) -> None:
        self.checker = checker
        self.axes = lattice_axes(checker.inner_bounds, target_points)
        shape = tuple(len(a) for a in self.axes)
        grids = np.meshgrid(*self.axes, indexing="ij")
        self.points = np.column_stack([g.ravel() for g in grids])
        self.valid = checker.valid(self.points)
        self.spacing = max(float(a[1] - a[0]) for a in self.axes if len(a) > 1)
        src, dst = neighbour_pairs(shape, self.valid)
        self.src, self.dst = src, dst
        self.length = np.linalg.norm(self.points[dst] - self.points[src], axis=1)

    def paths(
        self, start: np.ndarray, goal: np.ndarray, deadline: float, alternatives: int = 0
    ) -> list[np.ndarray]:
        """Find valid paths start -> goal through the lattice, (K, 3) each.

        The shortest first, then up to ``alternatives`` more, each avoiding a corridor (4 spacings wide)
        around the middle 80 % of the paths before it, so they take other ways round (other homotopy
        classes). Empty when there is none (or the deadline passes first).
        """
        query = self.search(start, goal)
        out: list[np.ndarray] = []
        while len(out) <= alternatives and time.perf_counter() < deadline:
            path = query.shortest(deadline)
            if path is None:
                break
            out.append(path)
            query.block_corridor(path, 4.0 * self.spacing)
        return out

    def search(
        self,
        start: np.ndarray,
        goal: np.ndarray,
        exposure_weight: float = 0.0,
        rate: Callable[[np.ndarray], np.ndarray] | None = None,
    ) -> LatticeSearch:
        """Join the lattice graph to ``start`` and ``goal``, ready for repeated searches.

        Each is joined to the valid vertices it sees within 1.5 spacings. ``rate``: the penalty per metre
        of path at points (default the exposure; :meth:`radarfly.planning.risk.RiskCost.rate` on risk).
        The joined graph of one (start, goal, weight) on the exposure is kept (a few tens of KB) and a fresh
        copy handed out each time: a second plan of the same mission on the same world starts from the same
        graph without rebuilding it. A search with its own ``rate`` is built each time.
        """
        start, goal = np.asarray(start, dtype=float), np.asarray(goal, dtype=float)
        if rate is not None:
            return LatticeSearch(self, start, goal, exposure_weight, rate)
        key = (start.tobytes(), goal.tobytes(), float(exposure_weight))
        cache: dict[Any, LatticeSearch] = self.__dict__.setdefault("_searches", {})
        if key not in cache:
            if len(cache) >= 8:
                cache.clear()
            cache[key] = LatticeSearch(self, start, goal, exposure_weight)
        return cache[key].fresh(self)

    def path(self, start: np.ndarray, goal: np.ndarray, deadline: float) -> np.ndarray | None:
        """Find the shortest valid path start -> goal through the lattice, or None."""
        found = self.paths(start, goal, deadline)
        return found[0] if found else None

    def _visible_vertices(self, p: np.ndarray) -> np.ndarray:
        """Find the valid lattice vertices within 1.5 spacings of ``p`` joined to it by a valid edge."""
        d = np.linalg.norm(self.points - p, axis=1)
        cand = np.flatnonzero(self.valid & (d <= 1.5 * self.spacing * np.sqrt(3.0)))
        ok = self.checker.edges_valid(np.repeat(p[None, :], cand.size, axis=0), self.points[cand])
        return cand[ok]


class LatticeSearch:
    """The lattice graph of one start/goal pair, with the edge weights found so far (lazy checks).

    Edge weights are lengths, times ``1 + exposure_weight x`` the mean penalty rate of the two ends when a
    weight is given (the planners' edge cost, its integral by the trapezoid rule; the rate is the exposure,
    or the risk per metre when the planner's cost is ``"risk"``).

    :meth:`shortest` gives the shortest valid lattice path; :meth:`block_corridor` then bars its
    neighbourhood so that the next call finds a path that goes another way.
    """

    def __init__(
        self,
        lattice: LazyLattice,
        start: np.ndarray,
        goal: np.ndarray,
        exposure_weight: float = 0.0,
        rate: Callable[[np.ndarray], np.ndarray] | None = None,
    ) -> None:
        self.lattice = lattice
        n = len(lattice.points)
        self.n = n
        s_nodes = lattice._visible_vertices(start)
        g_nodes = lattice._visible_vertices(goal)
        self.pts = np.vstack([lattice.points, start, goal])
        self.src = np.concatenate([lattice.src, np.full(s_nodes.size, n), np.full(g_nodes.size, n + 1)])
        self.dst = np.concatenate([lattice.dst, s_nodes, g_nodes])
        self.weight = np.linalg.norm(self.pts[self.dst] - self.pts[self.src], axis=1)
        if exposure_weight > 0.0:
            # The edge cost of the planners, with the exposure integral from the end points (trapezoid).
            used = np.zeros(n + 2, dtype=bool)
            used[self.src] = used[self.dst] = True
            exposure = np.zeros(n + 2)
            penalty = lattice.checker.world.exposure if rate is None else rate
            exposure[used] = penalty(self.pts[used])
            self.weight *= 1.0 + exposure_weight * 0.5 * (exposure[self.src] + exposure[self.dst])
        self.checked = np.zeros(len(self.src), dtype=bool)
        self.checked[len(lattice.src) :] = True  # the attachment edges were checked by _visible_vertices
        ids = np.arange(len(self.src), dtype=float) + 1.0
        # Entries carry their edge id (+1, exact in float64) so weights can be re-assigned in place.
        rows = np.concatenate([self.src, self.dst])
        cols = np.concatenate([self.dst, self.src])
        self.graph = csr_matrix((np.concatenate([ids, ids]), (rows, cols)), shape=(n + 2, n + 2))
        self.entry_edge = self.graph.data.astype(np.intp) - 1
        self.key = np.minimum(self.src, self.dst) * (n + 2) + np.maximum(self.src, self.dst)
        self.key_order = np.argsort(self.key)
        self.blocked = np.zeros(len(self.src), dtype=bool)
        self.empty = s_nodes.size == 0 or g_nodes.size == 0

    def shortest(self, deadline: float) -> np.ndarray | None:
        """Dijkstra, check the path's unchecked edges, drop the invalid ones, repeat until one checks out."""
        n = self.n
        if self.empty:
            return None
        while time.perf_counter() < deadline:
            self.graph.data = np.where(self.blocked, _BLOCKED, self.weight)[self.entry_edge]
            dist, pred = dijkstra(self.graph, directed=True, indices=n, return_predecessors=True)
            if not dist[n + 1] < _BLOCKED:
                return None
            chain = _chain(pred, n, n + 1)
            a, b = chain[:-1], chain[1:]
            want = np.minimum(a, b) * (n + 2) + np.maximum(a, b)
            edges = self.key_order[np.searchsorted(self.key[self.key_order], want)]
            todo = ~self.checked[edges]
            ok = np.ones(len(edges), dtype=bool)
            ok[todo] = self.lattice.checker.edges_valid(self.pts[a[todo]], self.pts[b[todo]])
            self.checked[edges] = True
            if ok.all():
                return self.pts[chain]
            self.weight[edges[~ok]] = _BLOCKED
        return None

    def fresh(self, lattice: LazyLattice) -> LatticeSearch:
        """A copy with the pristine state (no edge checked by a search, none blocked) on ``lattice``."""
        out = copy.copy(self)
        out.lattice = lattice
        out.weight = self.weight.copy()
        out.checked = self.checked.copy()
        out.blocked = self.blocked.copy()
        out.graph = self.graph.copy()
        return out

    def block_corridor(self, path: np.ndarray, radius: float) -> None:
        """Block the edges touching lattice vertices within ``radius`` (m) of the middle 80 % of ``path``."""
        seg = np.linalg.norm(np.diff(path, axis=0), axis=1)
        s = np.r_[0.0, np.cumsum(seg)]
        dense = densify(path, self.lattice.spacing / 2.0)
        ds = np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(dense, axis=0), axis=1))]
        middle = dense[(ds > 0.1 * s[-1]) & (ds < 0.9 * s[-1])]
        if len(middle) == 0:
            return
        from scipy.spatial import cKDTree

        d, _ = cKDTree(middle).query(self.pts, distance_upper_bound=radius)
        near = np.isfinite(d)
        near[[self.n, self.n + 1]] = False
        self.blocked |= near[self.src] | near[self.dst]


def neighbour_pairs(shape: tuple[int, ...], valid: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Index pairs of lattice neighbours (13 half-offsets) with both vertices valid."""
    index = np.arange(int(np.prod(shape))).reshape(shape)
    src_l, dst_l = [], []
    for off in half_offsets():
        sl_src = tuple(slice(max(0, -o), n - max(0, o)) for o, n in zip(off, shape, strict=True))
        sl_dst = tuple(slice(max(0, o), n - max(0, -o)) for o, n in zip(off, shape, strict=True))
        s, d = index[sl_src].ravel(), index[sl_dst].ravel()
        keep = valid[s] & valid[d]
        src_l.append(s[keep])
        dst_l.append(d[keep])
    return np.concatenate(src_l), np.concatenate(dst_l)


def _chain(pred: np.ndarray, source: int, target: int) -> np.ndarray:
    out = [target]
    while out[-1] != source:
        out.append(int(pred[out[-1]]))
    return np.array(out[::-1], dtype=np.intp)


#: Lattices built per world, by the checker settings they depend on (:func:`lattice_for`).
_LATTICES: weakref.WeakKeyDictionary[Any, dict[Any, LazyLattice]] = weakref.WeakKeyDictionary()


def lattice_for(checker: ValidityChecker, target_points: int = 8_000) -> LazyLattice:
    """The lattice of ``checker``, built once per world and checker settings (a plain checker only).

    The vertices' validity depends only on the world and the checker's clearance, margin, buffers and
    resolution, so a second plan on the same world reuses the lattice (its searches start from a pristine
    copy, :meth:`LazyLattice.search`): the same answers, without the 5-10 ms of building it. A subclass
    (the replanner's time-indexed checker) gets a new lattice each time.
    """
    if type(checker) is not ValidityChecker:
        return LazyLattice(checker, target_points)
    key = (
        checker.clearance,
        checker.margin,
        checker.resolution,
        checker.buffer,
        checker.sphere_buffer,
        checker.shadow_buffer,
        checker.inner_bounds.tobytes(),
        int(target_points),
    )
    try:
        per_world = _LATTICES.setdefault(checker.world, {})
    except TypeError:  # a world that cannot be weakly referenced: no cache
        return LazyLattice(checker, target_points)
    if key not in per_world:
        per_world[key] = LazyLattice(checker, target_points)
    cached = per_world[key]
    out = copy.copy(cached)  # the current checker (its counters), the same arrays and searches
    out.checker = checker
    return out
