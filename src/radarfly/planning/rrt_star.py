"""radarfly's RRT* on the radar-exposure cost field, engineered for numpy: every step works on a batch.

The phases share one validity checker and one generator:

1. **First solution.** The straight line is tried first; then, with ``warm_start`` (the default), a lazy
   search on a coarse lattice (:mod:`radarfly.planning.lattice`): an exactly valid path of the best homotopy
   class the lattice resolves, in 10-20 ms. Without it, or where the lattice sees no way through, a
   bidirectional, RRT-Connect-style search: a tree from the start and one from the goal take turns; a batch
   of samples (goal bias: the other tree's root) is drawn, each extends its nearest node towards it as far
   as the edge stays valid (up to ``extend_factor x step_size``, one vectorised prefix check for the whole
   batch, nodes laid every step), and the other tree then reaches for each new tip in a straight line (up
   to ``connect_factor x step_size``); where it gets through, the trees are merged into one rooted at the
   start, the goal becoming a node.
2. **Candidates** (warm start only). The lattice path and up to ``alternatives`` lattice paths that avoid
   the corridors of the previous ones (other homotopy classes) are polished
   (:func:`~radarfly.planning.shortcut.polish`) and hung in the tree; the goal takes the best.
3. **Optimisation** (RRT*, Karaman & Frazzoli 2011). Samples are drawn in batches, uniformly in the
   free volume until a solution exists and then in the informed prolate hyperspheroid of the best cost
   (Gammell et al. 2014). Each is steered to at most ``step_size`` from its nearest node; its neighbours
   within ``r = min(gamma (log n / n)^(1/3), step_size)``, with ``gamma = rewire_factor x
   2 (1 + 1/3)^(1/3) (mu(X_free) / zeta_3)^(1/3)`` and ``mu(X_free)`` estimated by sampling, are ranked by
   cost-to-come; edges are checked lazily in that order (the best few of every sample in one call, then
   the rest only where needed), and the rewiring candidates of the whole batch in one more call.
   With ``inject`` (the default) each clearly better solution is polished and put back into the tree as
   a chain of nodes, so the informed set shrinks to what could still beat a taut path (the idea of
   RRT*-Smart, Nasir et al. 2013) and the samples go to other homotopy classes.

Edge cost = length + exposure_weight x the exposure integral along the edge (symmetric, so the goal tree's
edges keep their cost when it is re-rooted).
"""

from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import dataclass, field

import numpy as np

from radarfly.errors import PlanningError
from radarfly.planning.budget import BudgetCeilingError, lattice_fits, straight_line_valid
from radarfly.planning.diagnose import free_space_fill
from radarfly.planning.lattice import LatticeSearch, lattice_for
from radarfly.planning.sampling import Sampler
from radarfly.planning.shortcut import CLEANUP_S, polish
from radarfly.planning.tree import SearchTree, Tree, merge_trees
from radarfly.planning.validity import EdgeCost, ValidityChecker, unit_ball_volume

_EPS = 1e-9


@dataclass(frozen=True)
class RRTStarOptions:
    """Settings of :class:`RRTStar` (the scenario's ``[planner]`` table supplies the first five)."""

    time_budget_s: float = 1.0
    """Wall-clock budget of the search, s (the caller reserves time for the final polish within it)."""
    max_iterations: int = 200_000
    """Samples drawn at most (anytime mode)."""
    max_samples: int | None = None
    """A work budget: the search stops after this many samples and never reads the clock to decide
    anything (None: the anytime mode, limited by ``time_budget_s`` and ``max_iterations``)."""
    step_size: float = 60.0
    """Steering distance (longest RRT* edge), m."""
    goal_bias: float = 0.05
    """Probability that a first-phase sample is the other tree's root."""
    batch_size: int = 24
    """Samples per batch (the unit of vectorisation)."""
    rewire_factor: float = 1.1
    """Factor on the smallest RRT* radius constant that guarantees asymptotic optimality."""
    extend_factor: float = 4.0
    """First phase: longest extension towards a sample, in step sizes."""
    connect_factor: float = 12.0
    """First phase: longest straight connection attempt between the trees, in step sizes."""
    warm_start: bool = True
    """Look for the first solution on a coarse lazy lattice first (:mod:`radarfly.planning.lattice`)."""
    warm_start_share: float = 0.5
    """Largest share of the budget the lattice search may take before the bidirectional RRT takes over."""
    alternatives: int = 2
    """Warm start: lattice paths of other homotopy classes also polished and put in the tree."""
    connect_k: int = 1
    """First phase: connection attempts from each new tip to this many nearest nodes of the other tree."""
    inject: bool = True
    """Polish improved solutions and insert them into the tree (see the module docstring)."""
    inject_gain: float = 0.005
    """Relative improvement of the best cost that triggers another injection."""
    min_segment: float = 5.0
    """Finest subdivision of the polish, m."""
    polish_sweeps: int = 60
    """Relaxation sweeps per subdivision level of an injection's polish at most."""
    candidate_segment: float = 40.0
    """Finest subdivision of the lattice candidates' polish, m."""
    candidate_sweeps: int = 2
    """Relaxation sweeps per subdivision level of the lattice candidates' polish at most."""


@dataclass
class RRTStarResult:
    """What :meth:`RRTStar.solve` found."""

    path: np.ndarray
    """(K, 3) best path in the tree, start to goal, m."""
    cost: float
    """Its cost, m."""
    tree: Tree
    """The final tree."""
    first_solution_time_s: float
    """Seconds from the start of :meth:`RRTStar.solve` to the first valid path."""
    iterations: int
    """Samples drawn."""
    history: list[tuple[float, float]] = field(default_factory=list)
    """(seconds, best cost) at every improvement."""
    polish_time_s: float = 0.0
    """Longest single polish of an injection, s (a guide for the caller's final polish)."""
    clock_cuts: list[str] = field(default_factory=list)
    """Anytime mode: the phases other than the sampling that the clock cut short (empty: the plan is what
    a work budget of ``iterations`` samples gives, bit for bit)."""


class RRTStar:
    """The planner; build one per query.

    Parameters
    ----------
    checker
        Constraints (bounds, clearance, ceiling, detection with margin).
    cost
        Edge cost.
    start, goal
        (3,) absolute positions, m; both must be valid.
    options
        Settings.
    rng
        Source of every random draw.
    """

    def __init__(
        self,
        checker: ValidityChecker,
        cost: EdgeCost,
        start: np.ndarray,
        goal: np.ndarray,
        options: RRTStarOptions,
        rng: np.random.Generator,
    ) -> None:
        self.checker = checker
        self.cost = cost
        self.start = np.asarray(start, dtype=float)
        self.goal = np.asarray(goal, dtype=float)
        self.opt = options
        self.rng = rng
        self.sampler = Sampler(checker, self.start, self.goal, rng)
        self.iterations = 0
        self.history: list[tuple[float, float]] = []
        self.t_start = 0.0
        """``time.perf_counter()`` at the start of :meth:`solve` (times in the result are from it), s."""
        self._polish_time = 0.0
        self._lattice: LatticeSearch | None = None
        self._lattice_paths: list[np.ndarray] = []
        self.polished: tuple[float, np.ndarray] | None = None
        """(tree cost of the goal when injected, polished path) of the last injection."""
        self.clock_cuts: list[str] = []
        """Phases other than the sampling that the clock cut short (anytime mode only)."""
        self._polish_end: float | None = None
        self._ceiling: float | None = None
        self.ceiling_s = 0.0
        """A work budget's ceiling as the plan's setting, s (for messages)."""
        self.diagnose = True
        """Whether a failure runs the diagnosis (:meth:`_failure_reason`); off in the diagnosis's rerun."""

    @property
    def is_work(self) -> bool:
        """Whether the search runs on a work budget (``options.max_samples``)."""
        return self.opt.max_samples is not None

    @property
    def sample_cap(self) -> int:
        """Samples drawn at most: ``max_samples`` (work budget) or ``max_iterations``."""
        return self.opt.max_samples if self.opt.max_samples is not None else self.opt.max_iterations

    # ---- driver ---------------------------------------------------------------------------------------

    def solve(
        self,
        deadline: float | None = None,
        *,
        polish_end: float | None = None,
        ceiling: float | None = None,
        ceiling_s: float = 0.0,
    ) -> RRTStarResult:
        """Search until ``deadline`` (``time.perf_counter()``; default: now + budget) or the sample budget.

        With a work budget (``options.max_samples``) ``deadline`` and ``polish_end`` are ignored: the search
        draws its samples, every polish runs to its end, and ``ceiling`` (a ``time.perf_counter()`` value or
        None) only stops it with :class:`~radarfly.planning.budget.BudgetCeilingError`. In the anytime mode
        the polishes of the candidates and the injections are cut at ``polish_end`` at the latest (default:
        ``deadline``); a cut is recorded in the result's ``clock_cuts``.

        Raises
        ------
        PlanningError
            When no path is found within the budgets; the reason says whether a flood fill over the free
            space shows the start or the goal walled in, or how many samples a first path needs.
        """
        self.t_start = time.perf_counter()
        if self.is_work:
            deadline, self._polish_end, self._ceiling = None, None, ceiling
            self.ceiling_s = ceiling_s
        else:
            deadline = self.t_start + self.opt.time_budget_s if deadline is None else deadline
            self._polish_end = deadline if polish_end is None else max(polish_end, deadline)
        tree, goal = self._first_solution(deadline)
        first = time.perf_counter() - self.t_start
        self._record(tree.cost[goal])
        if not (self.cost.weight == 0.0 and tree.n == 2):  # a valid straight line is already optimal
            self._optimise(tree, goal, deadline)
        path = tree.pos[tree.path_to(goal)]
        return RRTStarResult(
            path=path.copy(),
            cost=float(tree.cost[goal]),
            tree=tree.snapshot(),
            first_solution_time_s=first,
            iterations=self.iterations,
            history=self.history,
            polish_time_s=self._polish_time,
            clock_cuts=list(self.clock_cuts),
        )

    def check_ceiling(self, what: str = "the search") -> None:
        """Raise :class:`~radarfly.planning.budget.BudgetCeilingError` when a work budget's ceiling passed."""
        if self._ceiling is not None and time.perf_counter() >= self._ceiling:
            raise BudgetCeilingError(
                what,
                self.iterations,
                self.sample_cap,
                self.ceiling_s,
                time.perf_counter() - self._ceiling + self.ceiling_s,
            )

    def _out_of_budget(self, deadline: float | None) -> bool:
        self.check_ceiling()
        if self.iterations >= self.sample_cap:
            return True
        return deadline is not None and time.perf_counter() >= deadline

    def _batch_size(self) -> int:
        """Samples of the next batch: a full batch, or what is left of the sample cap."""
        return min(self.opt.batch_size, self.sample_cap - self.iterations)

    def _polish(
        self,
        path: np.ndarray,
        min_segment: float,
        until: float | None,
        what: str,
        sweeps: int = 60,
        descend: int = 40,
    ) -> np.ndarray:
        """Polish ``path``: to its end with a work budget, else until ``until`` (a cut is recorded)."""
        if self.is_work:  # to its end; the ceiling only stops it to raise
            out = polish(
                path,
                self.checker,
                self.cost,
                min_segment=min_segment,
                deadline=self._ceiling,
                max_sweeps=sweeps,
                descend_sweeps=descend,
            )
            self.check_ceiling(f"the {what}")
            return out
        assert until is not None
        if time.perf_counter() >= until:
            self.clock_cuts.append(what)
            return path
        cleanup = min(CLEANUP_S, 0.1 * self.opt.time_budget_s)  # past the deadline: a share of a small budget
        out = polish(
            path,
            self.checker,
            self.cost,
            min_segment=min_segment,
            deadline=until,
            max_sweeps=sweeps,
            cleanup_s=cleanup,
            descend_sweeps=descend,
        )
        if time.perf_counter() >= until:
            self.clock_cuts.append(what)
        return out

    def _record(self, best: float) -> None:
        if not self.history or best < self.history[-1][1] - _EPS:
            self.history.append((time.perf_counter() - self.t_start, float(best)))

    # ---- phase 1: bidirectional connect ---------------------------------------------------------------

    def _first_solution(self, deadline: float | None) -> tuple[SearchTree, int]:
        s, g = self.start[None, :], self.goal[None, :]
        if straight_line_valid(self.checker, self.start, self.goal, deadline):
            tree = SearchTree(self.start)
            tree.add(g, np.array([0]), self.cost(s, g))
            return tree, 1
        if deadline is not None and time.perf_counter() >= deadline:
            self.clock_cuts.append("straight line")
        left = None if deadline is None else deadline - time.perf_counter()
        if self.opt.warm_start and not lattice_fits(self.checker, left):
            self.clock_cuts.append("lattice skipped")
        elif self.opt.warm_start:
            # The lattice may take up to warm_start_share of what is left of a small budget's search and at
            # least its share of the search when the budget is large (its own cost is fixed, 10-20 ms).
            until = None if left is None else time.perf_counter() + max(self.opt.warm_start_share, 0.9) * left
            self._lattice = lattice_for(self.checker).search(
                self.start, self.goal, self.cost.weight, self.cost.rate
            )
            path = self._lattice.shortest(until if until is not None else self._ceiling or math.inf)
            self.check_ceiling("the lattice warm start")
            if until is not None and path is None and time.perf_counter() >= until:
                self.clock_cuts.append("lattice")
            if path is not None:
                self._lattice_paths = [path]
                return self._chain_tree(path)
            self._lattice = None
        return self._bidirectional(deadline)

    def _seed_candidates(self, tree: SearchTree, goal: int) -> None:
        """Polish the lattice paths and hang them all in the tree.

        The first lattice path and up to ``alternatives`` of other homotopy classes: the goal then starts
        from the best taut path of the classes the lattice sees. A fixed amount of work (each polish runs to
        its end), cut only by the anytime mode's polish deadline.
        """
        if self._lattice is None:
            return
        end = self._polish_end
        for i in range(self.opt.alternatives + 1):
            if end is not None and time.perf_counter() >= end:
                self.clock_cuts.append("candidates")
                return
            if i > 0:
                self._lattice.block_corridor(self._lattice_paths[-1], 4.0 * self._lattice.lattice.spacing)
                path = self._lattice.shortest(math.inf if end is None else end)
                if path is None:
                    if end is not None and time.perf_counter() >= end:
                        self.clock_cuts.append("candidates")
                    return
                self._lattice_paths.append(path)
            path = self._lattice_paths[-1]
            # the candidates only seed the tree: a short taut string, no descent (the injections do that)
            tight = self._polish(
                path, self.opt.candidate_segment, end, "candidate polish", self.opt.candidate_sweeps, 0
            )
            self._hang(tree, goal, tight)

    def _hang(self, tree: SearchTree, goal: int, path: np.ndarray) -> None:
        """Add ``path`` (start to goal) to the tree as a chain from the root; re-parent the goal if better."""
        if len(path) > 2:
            last = self._add_chain(tree, 0, path[:-1])
        else:
            last = 0
        edge = float(self.cost(path[-2:-1], path[-1:])[0])
        if tree.cost[last] + edge < tree.cost[goal] - _EPS:
            tree.set_parent(goal, last, edge)

    def _chain_tree(self, path: np.ndarray) -> tuple[SearchTree, int]:
        """Make a tree that is just ``path`` (nodes at most a step apart); return it and its goal's index."""
        tree = SearchTree(path[0])
        self._add_chain(tree, 0, path)
        return tree, tree.n - 1

    def _add_chain(self, tree: SearchTree, root: int, path: np.ndarray) -> int:
        """Hang ``path`` (whose first point is node ``root``) below ``root``; returns the last node added."""
        spacing = self._node_spacing()
        pts = np.vstack([chain_points(a, b, spacing) for a, b in zip(path[:-1], path[1:], strict=True)])
        c = self.cost(np.vstack([path[:1], pts[:-1]]), pts)
        first = tree.n
        tree.add(pts, np.concatenate([[root], np.arange(first, first + len(pts) - 1)]), c)
        return tree.n - 1

    def _bidirectional(self, deadline: float | None) -> tuple[SearchTree, int]:
        """Run the RRT-Connect-style search of the module docstring."""
        trees = [SearchTree(self.start), SearchTree(self.goal)]
        side = 0
        while not self._out_of_budget(deadline):
            grow, other = trees[side], trees[1 - side]
            q = self.sampler.uniform(self._batch_size())
            q[self.rng.uniform(size=len(q)) < self.opt.goal_bias] = other.pos[0]
            self.iterations += len(q)
            tips = self._extend(grow, q)
            if tips.size:
                hit = self._reach(other, grow, tips)
                if hit is not None:
                    return self._join(trees, side, *hit)
            side = 1 - side
        raise PlanningError(self._failure_reason() if self.diagnose else "no first path")

    def _extend(self, tree: SearchTree, q: np.ndarray) -> np.ndarray:
        """Grow ``tree`` from its nearest nodes towards ``q`` as far as valid; returns the new tip nodes."""
        idx, d = tree.nearest(q)
        keep = d > 1e-6
        idx, d, q = idx[keep], d[keep], q[keep]
        if idx.size == 0:
            return np.zeros(0, dtype=np.intp)
        base = tree.pos[idx]
        reach = np.minimum(d, self.opt.extend_factor * self.opt.step_size)
        target = base + (q - base) * (reach / d)[:, None]
        frac = self.checker.valid_prefix(base, target)
        return self._grow_chains(tree, idx, target, frac)

    def _grow_chains(
        self, tree: SearchTree, base_idx: np.ndarray, target: np.ndarray, frac: np.ndarray
    ) -> np.ndarray:
        """Add, for each row, nodes every ``step_size`` along the valid part ``frac`` of base -> target."""
        base = tree.pos[base_idx]
        seg = (target - base) * frac[:, None]
        travel = np.linalg.norm(seg, axis=1)
        ok = travel >= min(self.opt.step_size, 2.0 * self.checker.resolution)
        rows = np.flatnonzero(ok)
        if rows.size == 0:
            return np.zeros(0, dtype=np.intp)
        chains = [chain_points(base[r], base[r] + seg[r], self._node_spacing()) for r in rows]
        starts = [np.vstack([base[r], c[:-1]]) for r, c in zip(rows, chains, strict=True)]
        costs = self.cost(np.vstack(starts), np.vstack(chains))
        tips = []
        offset = 0
        for r, c in zip(rows.tolist(), chains, strict=True):
            m = len(c)
            first = tree.n
            parents = np.concatenate([[base_idx[r]], np.arange(first, first + m - 1)])
            tree.add(c, parents, costs[offset : offset + m])
            offset += m
            tips.append(first + m - 1)
        return np.array(tips, dtype=np.intp)

    def _node_spacing(self) -> float:
        """Return the spacing of nodes laid along one checked edge, m.

        The largest multiple of the check resolution not above the step size, so that each sub-edge is
        sampled at exactly the points already checked.
        """
        res = self.checker.resolution
        return res * max(1.0, math.floor(self.opt.step_size / res + 1e-9))

    def _reach(self, other: SearchTree, grow: SearchTree, tips: np.ndarray) -> tuple[int, int, float] | None:
        """``other`` reaches for the new ``tips`` of ``grow`` in straight lines.

        Returns ``(tip, node of other, edge cost)`` of the cheapest full connection, or None (then the
        valid parts of the attempts are added to ``other``).
        """
        jk, dk = other.k_nearest(grow.pos[tips], self.opt.connect_k)
        tips = np.repeat(tips, jk.shape[1])
        j, d = jk.ravel(), dk.ravel()
        tp = grow.pos[tips]
        sel = np.flatnonzero((d <= self.opt.connect_factor * self.opt.step_size) & (d > 1e-9))
        if sel.size == 0:
            return None
        frac = self.checker.valid_prefix(other.pos[j[sel]], tp[sel])
        full = sel[frac >= 1.0]
        if full.size:
            c = self.cost(other.pos[j[full]], tp[full])
            total = grow.cost[tips[full]] + other.cost[j[full]] + c
            k = int(np.argmin(total))
            return int(tips[full[k]]), int(j[full[k]]), float(c[k])
        first = sel[np.r_[True, tips[sel][1:] != tips[sel][:-1]]]  # grow only from the nearest of each tip
        self._grow_chains(other, j[first], tp[first], frac[np.searchsorted(sel, first)])
        return None

    def _join(
        self, trees: list[SearchTree], side: int, tip: int, node: int, edge: float
    ) -> tuple[SearchTree, int]:
        start_tree, goal_tree = trees
        if side == 0:  # tip is in the start tree
            return merge_trees(start_tree, goal_tree, tip, node, edge)
        return merge_trees(start_tree, goal_tree, node, tip, edge)

    def _failure_reason(self) -> str:
        """Why the first phase found no path: an end walled in (shown by a flood fill) or the budget.

        The flood fill (:func:`~radarfly.planning.diagnose.free_space_fill`) runs after the budget; when it
        connects the ends, a work-budget rerun of the first phase (:func:`first_path_samples`) measures
        the samples and seconds a first path needs here.
        """
        elapsed = time.perf_counter() - self.t_start
        fill = free_space_fill(self.checker, self.start, self.goal)
        end = fill.walled
        if end is not None:
            return f"no valid path from start to goal: {fill.describe(end)}"
        drawn = f"{self.iterations} samples in {elapsed:.3f} s"
        # the rerun's allowance: the budget's length, between 0.1 and 1 s (a work budget: 1 s)
        allow = 1.0 if self.is_work else min(max(self.opt.time_budget_s, 0.1), 1.0)
        need = first_path_samples(self.checker, self.cost, self.start, self.goal, self.opt, allow)
        return f"no valid path from start to goal: budget too small: {drawn}; {need}"

    # ---- phase 2: RRT* --------------------------------------------------------------------------------

    def _optimise(self, tree: SearchTree, goal: int, deadline: float | None) -> None:
        volume = self.checker.free_volume(self.rng)
        gamma = (
            self.opt.rewire_factor
            * 2.0
            * (4.0 / 3.0) ** (1.0 / 3.0)
            * (volume / unit_ball_volume(3)) ** (1 / 3)
        )
        self._seed_candidates(tree, goal)
        injected = np.inf
        while True:
            best = float(tree.cost[goal])
            # A pending injection comes before the stop test, so a search stopped by the clock after K
            # samples has done what a work budget of K samples does (the replay of Plan.info["samples"]).
            if self.opt.inject and best < injected * (1.0 - self.opt.inject_gain):
                injected = self._inject(tree, goal)
                self._record(tree.cost[goal])
                continue
            if self._out_of_budget(deadline):
                return
            q = self.sampler.informed(self._batch_size(), best)
            self.iterations += len(q)
            self._batch(tree, goal, q, gamma)
            self._record(tree.cost[goal])

    def _radius(self, n: int, gamma: float) -> float:
        n = max(n, 2)
        return float(min(gamma * (math.log(n) / n) ** (1.0 / 3.0), self.opt.step_size))

    def _batch(self, tree: SearchTree, goal: int, q: np.ndarray, gamma: float) -> None:
        """One batch of RRT* insertions with lazy, vectorised edge checks and rewiring."""
        idx, d = tree.nearest(q)
        keep = d > 1e-6
        idx, d, q = idx[keep], d[keep], q[keep]
        if idx.size == 0:
            return
        base = tree.pos[idx]
        x = base + (q - base) * (np.minimum(1.0, self.opt.step_size / d))[:, None]
        rows, nodes = self._candidates(tree, goal, x, idx, gamma)
        edge = self.cost(x[rows], tree.pos[nodes])
        status = np.full(len(rows), -1, dtype=np.int8)  # -1 unknown, 0 invalid, 1 valid
        order = np.lexsort((tree.cost[nodes] + edge, rows))
        rank = np.empty(len(rows), dtype=np.intp)
        first_of_row = np.r_[0, np.flatnonzero(np.diff(rows[order])) + 1]
        rank[order] = np.arange(len(rows)) - np.repeat(first_of_row, np.diff(np.r_[first_of_row, len(rows)]))
        for limit in (2, 8, len(rows)):
            resolved = np.zeros(len(x), dtype=bool)
            resolved[rows[status == 1]] = True
            todo = np.flatnonzero((status == -1) & (rank < limit) & ~resolved[rows])
            if todo.size == 0:
                break
            status[todo] = self.checker.edges_valid(tree.pos[nodes[todo]], x[rows[todo]])
        came = np.full(len(x), np.inf)
        valid = status == 1
        np.minimum.at(came, rows[valid], tree.cost[nodes[valid]] + edge[valid])
        todo = np.flatnonzero((status == -1) & (came[rows] + edge < tree.cost[nodes] - _EPS))
        if todo.size:
            status[todo] = self.checker.edges_valid(tree.pos[nodes[todo]], x[rows[todo]])
        self._insert(tree, x, rows, nodes, edge, status == 1)

    def _candidates(
        self, tree: SearchTree, goal: int, x: np.ndarray, nearest: np.ndarray, gamma: float
    ) -> tuple[np.ndarray, np.ndarray]:
        """List the (row, node) candidate parent pairs of the new points.

        Each new point's neighbours within the RRT* radius, its nearest node, and the goal when it lies
        within a step (the direct connection attempt).
        """
        near = tree.near(x, self._radius(tree.n, gamma))
        to_goal = np.linalg.norm(x - tree.pos[goal], axis=1) <= self.opt.step_size
        rows_l, nodes_l = [], []
        for i, nb in enumerate(near):
            extra = [int(nearest[i])] + ([goal] if to_goal[i] else [])
            nb = np.unique(np.concatenate([nb, extra]).astype(np.intp))
            rows_l.append(np.full(len(nb), i, dtype=np.intp))
            nodes_l.append(nb)
        return np.concatenate(rows_l), np.concatenate(nodes_l)

    def _insert(
        self,
        tree: SearchTree,
        x: np.ndarray,
        rows: np.ndarray,
        nodes: np.ndarray,
        edge: np.ndarray,
        valid: np.ndarray,
    ) -> None:
        """Add each new point under its cheapest valid parent, then rewire its neighbours through it."""
        for i in range(len(x)):
            sel = np.flatnonzero((rows == i) & valid)
            if sel.size == 0:
                continue
            through = tree.cost[nodes[sel]] + edge[sel]
            k = int(np.argmin(through))
            new = int(tree.add(x[i : i + 1], nodes[sel[k : k + 1]], edge[sel[k : k + 1]])[0])
            for s in np.delete(sel, k).tolist():
                j = int(nodes[s])
                if tree.cost[new] + edge[s] < tree.cost[j] - _EPS:
                    tree.set_parent(j, new, float(edge[s]))

    def _inject(self, tree: SearchTree, goal: int) -> float:
        """Polish the best path and hang it in the tree as a chain that ends at the goal.

        Returns the best cost after; the polished path is kept as :attr:`polished`.
        """
        t = time.perf_counter()
        path = tree.pos[tree.path_to(goal)]
        tight = self._polish(
            path, self.opt.min_segment, self._polish_end, "injection polish", self.opt.polish_sweeps
        )
        self._polish_time = max(self._polish_time, time.perf_counter() - t)
        tight_cost = self.cost.path(tight)
        self._hang(tree, goal, tight)
        if tight_cost <= tree.cost[goal] + 1e-6:
            self.polished = (float(tree.cost[goal]), tight)
        return float(tree.cost[goal])


def chain_points(a: np.ndarray, b: np.ndarray, spacing: float) -> np.ndarray:
    """Lay points on ``a -> b`` at multiples of ``spacing`` from ``a`` (excluded), then ``b``; (m, 3)."""
    d = b - a
    length = float(np.linalg.norm(d))
    k = np.arange(1, max(int(math.ceil(length / spacing - 1e-9)), 1))
    return np.vstack([a + np.outer(k * spacing / max(length, 1e-300), d), b[None, :]])


#: Samples the diagnosis's rerun of the first phase draws at most (:func:`first_path_samples`).
DIAGNOSIS_SAMPLES = 20_000


def first_path_samples(
    checker: ValidityChecker,
    cost: EdgeCost,
    start: np.ndarray,
    goal: np.ndarray,
    options: RRTStarOptions,
    seconds: float,
    cap: int = DIAGNOSIS_SAMPLES,
) -> str:
    """Measure what a first path needs here: a rerun of the first phase (seed 0, ``cap`` samples at most).

    The rerun has ``seconds`` of wall time at most (the diagnosis's allowance, so that a failure costs a
    bounded time after its budget). Returns the clause of the failure message: samples and seconds to the
    first path (the lattice warm start's when it finds one: 0 samples), or that none was found in them.
    """
    opts = dataclasses.replace(options, max_samples=None, max_iterations=cap, time_budget_s=seconds)
    probe = RRTStar(checker, cost, start, goal, opts, np.random.default_rng(0))
    probe.diagnose = False
    probe.t_start = time.perf_counter()
    how = f"measured by a rerun of the first phase, seed 0, up to {cap} samples or {seconds:.2g} s"
    try:
        probe._first_solution(probe.t_start + seconds)
    except PlanningError:
        took = time.perf_counter() - probe.t_start
        return f"a first path here needs more than {probe.iterations} samples and {took:.2f} s ({how}: none)"
    took = time.perf_counter() - probe.t_start
    via = "the lattice warm start" if probe._lattice is not None else "the bidirectional search"
    return (
        f"a first path here needs about {probe.iterations} samples and {took:.3f} s ({how}; {via} found it)"
    )
