"""A replan's path: the remaining plan kept, repaired around the new threat, or searched again.

:func:`plan_path` is the search of one replan (:mod:`radarfly.planning.replan`), warm-started from the
remaining plan (the junction point, then the vertices of the path being flown that are still ahead):

1. **Kept.** The remaining plan is checked against the new picture (a
   :class:`~radarfly.planning.timed.TimedChecker`); if it is still valid it is the answer.
2. **Spliced** (:func:`splice`). The remaining plan is sampled as the planners sample their edges
   (:func:`nested_samples`: the points the take-off plan was validated on, so only the new threat makes
   a sample of the old plan invalid; the junction's own edge, from the flown spline, with the smoothing
   buffer's tolerance); each run of invalid samples (where it crosses the new coverage) is cut out between
   two valid anchors a little before and after it, and bridged by the shortest valid of a fan of
   detours: one via point, or two (a box), offset sideways (both sides), upwards or up-and-sideways from
   the cut by 20 to 640 m (held inside the bounds). All the candidate edges are checked in one vectorised
   call, so the first feasible path takes a few ms; the still-valid vertices of the old plan are reused
   as they are. The spliced path is then polished (:func:`~radarfly.planning.shortcut.polish`) for the
   rest of the budget.
3. **Searched.** When no detour of the fan is valid (a maze, not a pop-up across the route), radarfly's
   RRT* with its lattice warm start searches from the junction point for 70 % of the budget and the polish
   has the rest (the replanner gives this a longer budget on its second attempt).

:func:`timed_takeoff` is the take-off path of a world with moving radars: against the radars known at t = 0.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from radarfly.errors import PlanningError
from radarfly.planning.budget import Budget
from radarfly.planning.risk import edge_cost
from radarfly.planning.rrt_star import RRTStar, RRTStarOptions
from radarfly.planning.shortcut import polish
from radarfly.planning.timed import TimedChecker, known_radars, timed_checker
from radarfly.planning.validity import SMOOTHING_BUFFER, EdgeCost, path_length, sample_segments
from radarfly.world import World

if TYPE_CHECKING:
    from radarfly.scenario import Scenario

#: Offsets of the splice's detours from the cut, m, in the batches tried in turn (the first batch with a
#: valid detour gives the answer: larger offsets make longer paths).
DETOUR_OFFSETS = ((20.0, 40.0, 80.0), (120.0, 160.0, 240.0), (320.0, 480.0, 640.0))
#: The polish of a spliced path stops at the first old vertex this far past the last bridge (m of path);
#: the old plan is kept from there (the replanner rejoins the flown reference there).
REJOIN_GAP_M = 60.0
#: Anchors of a cut: this far (m of path) before and after the invalid run, then twice and four times it.
ANCHOR_GAPS = (10.0, 40.0, 120.0)


@dataclass
class PathResult:
    """A path from the junction point to the goal and how it was found."""

    path: np.ndarray
    """(K, 3) valid path, m."""
    first_feasible_s: float
    """Wall time to the first valid path, s."""
    method: str
    """``kept``, ``spliced`` or ``searched``."""
    info: dict[str, Any] = field(default_factory=dict)
    """Diagnostics (the search's iterations and tree)."""

    @property
    def kept(self) -> bool:
        """Whether the remaining plan was kept as it is."""
        return self.method == "kept"


def search_options(scn: Scenario, budget_s: float, max_samples: int | None = None) -> RRTStarOptions:
    """RRT* settings of a replan: the scenario's ``[planner]`` with the replan's budget."""
    cfg = scn.planner
    return RRTStarOptions(
        time_budget_s=budget_s,
        max_samples=max_samples,
        max_iterations=cfg.max_iterations,
        step_size=cfg.step_size,
        goal_bias=cfg.goal_bias,
        warm_start=cfg.warm_start,
    )


def _detours(a: np.ndarray, b: np.ndarray, inner: np.ndarray, offsets: tuple[float, ...]) -> list[np.ndarray]:
    """Candidate bridges ``a -> ... -> b`` (each (m, 3) with its ends), their via points kept in ``inner``.

    Via points are offset from the cut sideways (either side), upwards, and up-and-sideways, by each of
    ``offsets``; a via point beyond the bounds is moved back onto them (a detour along a wall).
    """
    chord = b - a
    length = float(np.linalg.norm(chord[:2]))
    side = np.array([-chord[1], chord[0], 0.0]) / length if length > 1e-9 else np.array([0.0, 1.0, 0.0])
    up = np.array([0.0, 0.0, 1.0])
    dirs = [side, -side, up, (side + up) / np.sqrt(2.0), (up - side) / np.sqrt(2.0)]
    mid = 0.5 * (a + b)
    lo, hi = inner[:, 0], inner[:, 1]
    out = []
    for d in offsets:
        for n in dirs:
            out.append(np.vstack([a, np.clip(mid + d * n, lo, hi), b]))
            out.append(np.vstack([a, np.clip(a + d * n, lo, hi), np.clip(b + d * n, lo, hi), b]))
    return out


def _cut(path: np.ndarray, bad: np.ndarray, gap: float, resolution: float) -> list[tuple[int, int]]:
    """Index pairs (valid anchor before, valid anchor after) around each invalid run of the samples."""
    k = max(1, int(round(gap / resolution)))
    runs: list[tuple[int, int]] = []
    idx = np.flatnonzero(bad)
    if idx.size == 0:
        return []
    starts = idx[np.r_[True, np.diff(idx) > k]]
    ends = idx[np.r_[np.diff(idx) > k, True]]
    for s, e in zip(starts.tolist(), ends.tolist(), strict=True):
        i, j = max(0, s - k), min(len(path) - 1, e + k)
        while i > 0 and bad[i]:
            i -= 1
        while j < len(path) - 1 and bad[j]:
            j += 1
        if bad[i] or bad[j]:
            return []
        if runs and i <= runs[-1][1]:
            runs[-1] = (runs[-1][0], j)
        else:
            runs.append((i, j))
    return runs


def _bridge(checker: TimedChecker, a: np.ndarray, b: np.ndarray) -> np.ndarray | None:
    """The shortest valid detour ``a -> ... -> b`` of the first batch of offsets that has one, or None."""
    for offsets in DETOUR_OFFSETS:
        cands = _detours(a, b, checker.inner_bounds, offsets)
        valid = checker.edges_valid(np.vstack([c[:-1] for c in cands]), np.vstack([c[1:] for c in cands]))
        owner = np.repeat(np.arange(len(cands)), [len(c) - 1 for c in cands])
        good = np.flatnonzero(np.bincount(owner[~valid], minlength=len(cands)) == 0)
        if good.size:
            return cands[min(good.tolist(), key=lambda m: path_length(cands[m]))]
    return None


def _arc(path: np.ndarray) -> np.ndarray:
    return np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(path, axis=0), axis=1))]


def nested_samples(path: np.ndarray, resolution: float) -> tuple[np.ndarray, np.ndarray]:
    """The samples the planners check a polyline on, and the edge of each: ``(points (N, 3), edge (N,))``.

    The first vertex, then each edge's :func:`~radarfly.planning.validity.sample_segments` (at multiples of
    ``resolution`` from its start, and its end): the samples :meth:`ValidityChecker.edges_valid` and the
    polish validated the plan's edges on, point for point (docs/planner.md, "A replan's path").
    """
    p = np.asarray(path, dtype=float)
    es = sample_segments(p[:-1], p[1:], resolution)
    return np.vstack([p[:1], es.points]), np.r_[0, es.owner]


def _invalid_samples(checker: TimedChecker, rem: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The remaining plan's nested samples and which of them are invalid (the junction's edge tolerated).

    The junction point is on the flown spline, which leaves the path by up to the smoothing buffer; its
    edge to the old plan's next vertex (edge 0, and the junction itself) is judged with the buffers less
    :data:`~radarfly.planning.validity.SMOOTHING_BUFFER` (:meth:`TimedChecker.loosened`), against the
    same new picture: a sample the new threat covers is still invalid there.
    """
    dense, edge = nested_samples(rem, checker.resolution)
    bad = checker.invalid(dense)
    head = np.flatnonzero(bad & (edge == 0))
    if head.size:
        bad[head] = checker.loosened(SMOOTHING_BUFFER).invalid(dense[head])
    return dense, bad


def splice(checker: TimedChecker, remaining: np.ndarray) -> np.ndarray | None:
    """The remaining plan with each invalid stretch bridged by a valid detour (module doc), or None.

    :func:`splice_with_end` without the index of the last bridge's end.
    """
    return splice_with_end(checker, remaining)[0]


def splice_with_end(checker: TimedChecker, remaining: np.ndarray) -> tuple[np.ndarray | None, int]:
    """The spliced remaining plan (or None) and the index in it of the last bridge's end (-1: none).

    Outside the cuts the path keeps the remaining plan's own vertices (not the check's samples), so the
    polish that follows has as few vertices to work on as the old plan had. The samples are the planners'
    own (:func:`nested_samples`), so an edge of the old plan that the new threat does not reach is valid
    as it was when it was planned; the junction's edge has the spline's tolerance (:func:`_invalid_samples`).
    A remaining plan whose samples are all valid is returned as it is (the same array).
    """
    rem = np.asarray(remaining, dtype=float)
    dense, bad = _invalid_samples(checker, rem)
    if not bad.any():
        return rem, -1
    s_rem, s_dense = _arc(rem), _arc(dense)
    for gap in ANCHOR_GAPS:
        runs = _cut(dense, bad, gap, checker.resolution)
        if not runs:
            continue
        pieces, last, ok = [], 0.0, True
        for i, j in runs:
            bridge = _bridge(checker, dense[i], dense[j])
            if bridge is None:
                ok = False
                break
            keep = (s_rem >= last) & (s_rem < s_dense[i] - 1e-9)
            pieces += [rem[keep], bridge]  # the bridge from anchor a to anchor b, both included
            last = s_dense[j]
        if ok:
            end = sum(len(p) for p in pieces) - 1
            return np.vstack([*pieces, rem[s_rem > last + 1e-9]]), end
    return None, -1


def plan_path(
    checker: TimedChecker,
    scn: Scenario,
    goal: np.ndarray,
    budget_s: float | Budget,
    rng: np.random.Generator,
    remaining: np.ndarray | None = None,
) -> PathResult:
    """A valid path from ``checker.start`` to ``goal`` within ``budget_s`` of wall time (module doc).

    ``budget_s`` may be a :class:`~radarfly.planning.budget.Budget`: a work budget's search draws its
    samples and every polish runs to its end (no decision reads the clock); its ceiling is not applied here.

    Raises
    ------
    PlanningError
        When the start or the goal is invalid, or no path is found.
    """
    budget = budget_s if isinstance(budget_s, Budget) else Budget(seconds=float(budget_s))
    t0 = time.perf_counter()
    seconds = float(budget.seconds) if budget.seconds is not None else 0.0
    end = None if budget.is_work else t0 + seconds
    if checker.loosened(SMOOTHING_BUFFER).invalid(checker.start[None, :])[0]:  # on the spline: as edge 0
        raise PlanningError("the replan's start is inside the new threat picture (the filter must hold)")
    if not checker.is_valid(goal):
        raise PlanningError("the goal is inside the new threat picture")
    cost = edge_cost(checker, scn)  # the planner's cost: length, exposure or risk (planning/risk.py)
    if remaining is not None and len(remaining) >= 2:
        rem = np.asarray(remaining, dtype=float)
        spliced, b = splice_with_end(checker, rem)  # one check of the samples decides "kept" too
        if spliced is rem:
            return PathResult(rem, time.perf_counter() - t0, "kept")
        if spliced is not None:
            first = time.perf_counter() - t0
            # polish up to a point of the old plan REJOIN_GAP_M past the last bridge; the old plan is kept
            # after it (a point put on the old leg there: the flown reference passes it)
            s = _arc(spliced)
            target = s[b] + REJOIN_GAP_M
            m = int(np.searchsorted(s, target))
            if m >= len(spliced):
                path = polish(spliced, checker, cost, min_segment=5.0, deadline=end)
                return PathResult(path, first, "spliced")
            # split the old leg at the rejoin point, at a multiple of the resolution from the leg's start:
            # both parts are then sampled at the leg's own samples (a later replan checks the same points)
            res, leg = checker.resolution, s[m] - s[m - 1]
            k = int(np.ceil((target - s[m - 1]) / res - 1e-9))
            if k * res < leg - 1e-6:
                point = spliced[m - 1] + (k * (res / leg)) * (spliced[m] - spliced[m - 1])
                spliced = np.vstack([spliced[:m], point[None, :], spliced[m:]])
            head = polish(spliced[: m + 1], checker, cost, min_segment=5.0, deadline=end)
            if not np.allclose(head[-1], spliced[m]):  # the polish keeps its ends: a guard only
                return PathResult(spliced, first, "spliced")
            path = np.vstack([head, spliced[m + 1 :]])
            return PathResult(path, first, "spliced", {"rejoin": len(head) - 1})
    planner = RRTStar(checker, cost, checker.start, goal, search_options(scn, seconds, budget.samples), rng)
    found = planner.solve(deadline=None if end is None else t0 + 0.7 * seconds, polish_end=end)
    first = found.first_solution_time_s + (planner.t_start - t0)
    if planner.polished is not None and planner.polished[0] <= found.cost + 1e-9:
        path = planner.polished[1]
    elif len(found.path) == 2:
        path = found.path
    else:
        path = polish(found.path, checker, cost, min_segment=5.0, deadline=end)
    info = {"iterations": found.iterations, "tree_nodes": len(found.tree), "tree": found.tree}
    return PathResult(path, first, "searched", info)


def timed_takeoff(
    scn: Scenario, world: World, still: World, seed: int | None, budget: Budget
) -> dict[str, Any]:
    """The take-off path of a world whose radars known at t = 0 include a moving one, as Plan fields.

    The time-indexed search (:class:`TimedChecker` from the start at t = 0, the still radars of ``still``)
    for the whole ``budget``; a radar that appears later is unknown to it (it is the replanner's).
    :func:`radarfly.planning.plan` makes the :class:`~radarfly.planning.Plan` of these fields.
    """
    from radarfly.planning.problem import endpoints
    from radarfly.planning.tree import Tree
    from radarfly.planning.validity import REPORT_RESOLUTION

    moving = known_radars(world, 0.0)[1]
    seed = int(scn.seed if seed is None else seed)
    start, goal = endpoints(scn, world)
    t0 = time.perf_counter()
    checker = timed_checker(world, scn, start=start, t0=0.0, still=still)
    found = plan_path(checker, scn, goal, budget, np.random.default_rng(seed))
    elapsed = time.perf_counter() - t0
    cost = EdgeCost(checker, scn.planner.exposure_weight)
    return {
        "waypoints": found.path,
        "cost": cost.path(found.path),
        "length": path_length(found.path),
        "exposure": checker.path_exposure(found.path, REPORT_RESOLUTION),
        "planning_time_s": elapsed,
        "first_solution_time_s": found.first_feasible_s,
        "tree": found.info.get("tree", Tree.empty()),
        "raw_waypoints": found.path,
        "backend": "rrtstar",
        "seed": seed,
        "iterations": int(found.info.get("iterations", 0)),
        "info": {
            "timed": True,
            "movers": [world.radars[i].name for i in moving],
            "budget_s": budget.wall_s,
            "budget": "work" if budget.is_work else "anytime",
            "samples": int(found.info.get("iterations", 0)),
        },
    }


__all__ = [
    "ANCHOR_GAPS",
    "DETOUR_OFFSETS",
    "REJOIN_GAP_M",
    "PathResult",
    "nested_samples",
    "plan_path",
    "search_options",
    "splice",
    "splice_with_end",
    "timed_takeoff",
]
