"""``rf.plan``: plan a radar-avoiding path for a scenario with the configured backend.

Dependencies point one way: ``api`` -> ``registry`` -> the backends -> ``problem``; ``api`` ->
``trajectory`` (:meth:`Plan.trajectory`), which knows nothing of plans.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from radarfly.errors import PlanningError
from radarfly.planning.budget import BudgetCeilingError, SetupTimeoutError, resolve_budget
from radarfly.planning.picture import static_picture
from radarfly.planning.problem import BackendResult, Problem, make_problem
from radarfly.planning.registry import planner_backend
from radarfly.planning.repair import timed_takeoff
from radarfly.planning.risk_budget import plan_within_limit
from radarfly.planning.timed import known_radars, sub_world, threats_present
from radarfly.planning.trajectory import PLAN_SIMPLIFY, Trajectory
from radarfly.planning.tree import Tree
from radarfly.planning.validity import REPORT_RESOLUTION, ValidityChecker, path_length, sample_segments
from radarfly.world import World
from radarfly.world.table_build import TableBuildTimeout, tables_until

if TYPE_CHECKING:
    from radarfly.scenario import Scenario


@dataclass(frozen=True)
class Plan:
    """A planned path and how it was found.

    Attributes
    ----------
    waypoints
        (K, 3) absolute positions from start to goal, m: the smoothed (shortcut and taut-string polished)
        path; every vertex and every edge (sampled at ``planner.edge_resolution``) is valid.
    cost
        Edge cost summed along ``waypoints``: length + exposure_weight x exposure, m.
    length
        Length of ``waypoints``, m.
    exposure
        Integral of exposure along ``waypoints`` (exposure in [0, 1] per metre of path, sampled every
        1 m), m; ``mean_exposure`` is it divided by the length.
    planning_time_s
        Wall-clock seconds of everything :func:`plan` does after the world exists: the set-up (validity
        checker, line-of-sight tables), the search and the polish; ``info["setup_s"]`` is the set-up alone.
        The time budget covers all of it.
    first_solution_time_s
        Seconds from the start of :func:`plan` (set-up included) to the first valid path.
    tree
        The search tree (nodes and parent indices) for plots; empty for the grid backend.
    raw_waypoints
        (K', 3) the path as the search found it, before shortcutting and polishing, m.
    backend
        ``"rrtstar"``, ``"ompl"``, ``"grid"`` or the name of a registered backend.
    seed
        Seed of the generator the search drew from.
    iterations
        Samples drawn (grid: vertices of the voxel graph).
    history
        (H, 2) ``[seconds, best raw cost m]`` at each improvement of the search's solution.
    info
        Diagnostics: ``setup_s`` (set-up time, s), ``budget_s`` (the budget), ``metrics_s`` (the cost and
        exposure of the result, computed after the budget, s), ``point_checks`` and the backend's own
        (planner name, tree size, ``search_end_s``, ``polish_reserve_s``...).
    """

    waypoints: np.ndarray
    cost: float
    length: float
    exposure: float
    planning_time_s: float
    first_solution_time_s: float
    tree: Tree
    raw_waypoints: np.ndarray
    backend: str
    seed: int = 0
    iterations: int = 0
    history: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))
    info: dict[str, Any] = field(default_factory=dict)

    @property
    def mean_exposure(self) -> float:
        """Average exposure along the path (``exposure / length``), unitless in [0, 1]."""
        return self.exposure / self.length if self.length > 0.0 else 0.0

    @property
    def raw_length(self) -> float:
        """Length of ``raw_waypoints``, m."""
        return path_length(self.raw_waypoints)

    def trajectory(self, scn: Scenario, world: World | None = None) -> Trajectory:
        """Build the time-parameterised spline of this plan with the scenario's ``[trajectory]`` settings.

        It is re-checked against ``world`` (default: built from ``scn``) with the mission's margin and
        clearance.
        """
        return trajectory_for_plan(self, scn, world)


# rf.plan (binding): its keywords are the planner's; prepare_mission's signature has the same shape on purpose
def plan(
    scn: Scenario,
    seed: int | None = 0,
    time_budget_s: float | None = None,
    *,
    world: World | None = None,
    backend: str | None = None,
    max_samples: int | None = None,
    all_threats: bool = False,
) -> Plan:
    """Plan a path from the mission's start to its goal that no radar detects.

    Parameters
    ----------
    scn
        The scenario; ``scn.planner`` chooses the backend (``"rrtstar"``, ``"ompl"``, ``"grid"``) and its
        settings, ``scn.mission`` the endpoints, clearance and margin.
    seed
        Seed of the planner's ``numpy.random.Generator`` (None: ``scn.seed``); with a work budget the same
        seed gives the same plan, bit for bit, on any machine under any load.
    time_budget_s
        The anytime mode: wall-clock budget of everything after the world exists, s (None: the scenario's
        budget, ``planner.max_samples`` when set, else ``planner.time_budget_s``):
        the set-up (checker, line-of-sight tables), the search and the polish (which keeps its own share,
        :data:`~radarfly.planning.backends.POLISH_SHARE`). The ``rrtstar`` backend returns within 1.1x the
        budget plus the polish; a cold table build still running at the budget's end is stopped there (the
        tables finished stay in the disk cache) and the plan fails with
        :class:`~radarfly.planning.budget.SetupTimeoutError`.
    world
        A world built from ``scn`` to reuse (default: built here; its construction is not timed).
    backend
        A backend name to use instead of ``scn.planner.backend``: a built-in or one registered with
        :func:`~radarfly.planning.registry.register_planner_backend`.
    max_samples
        A work budget (it wins over ``time_budget_s``): the search stops after this many samples, never on
        the clock; ``planner.max_wall_s`` is its ceiling
        (:class:`~radarfly.planning.budget.BudgetCeilingError`).
        ``Plan.info["samples"]`` of an anytime plan, given here, replays it bit for bit when its
        ``info["clock_cuts"]`` is empty (docs/guide/reproducibility.md).
    all_threats
        False (default): the take-off plan that :func:`radarfly.fly` flies, against the radars known at
        t = 0 where they stand then (a pop-up is unknown to it, a moving radar is planned against on its
        predicted track). True: every radar as if on from take-off and still at its t = 0 position, as
        ``radarfly export --all-threats`` plans.

    Returns
    -------
    Plan

    With ``[mission] max_detection_probability = p``, the shortest route found whose P(seen), its spline
    flown at its time law, is at most ``p`` (:func:`~radarfly.planning.risk_budget.plan_within_limit`: up
    to :data:`~radarfly.planning.risk_budget.MAX_SEARCHES` plans on the risk cost and a final one, at most
    3 budgets in all); ``info["p_seen"]`` is that P(seen),
    the flight metric's own function on the spline (docs/guide/risk.md).

    Raises
    ------
    PlanningError
        When the start or goal is invalid, or no path is found within the budget (``reason`` says why);
        with a detection limit, when no route found meets it (the least P(seen) reached and its length);
        :class:`~radarfly.planning.budget.SetupTimeoutError` (a subclass) when the set-up took the budget.
    ValueError
        When the backend name is not registered.
    """
    name = scn.planner.backend if backend is None else backend
    runner = planner_backend(name)
    if all_threats:
        scn = static_picture(scn)
        world = None if world is not None and threats_present(world) else world  # rebuilt: all still
    world = World.from_scenario(scn) if world is None else world
    if not all_threats and threats_present(world):
        return _takeoff_plan(scn, world, seed, time_budget_s, max_samples, backend)
    if scn.mission.max_detection_probability is not None:  # risk as a budget
        return _plan_within_limit(scn, world, seed, time_budget_s, max_samples, backend)
    # The budget starts here, once the world exists: the set-up (checker, line-of-sight tables) counts,
    # and a cold table build stops at the budget's end (what it built stays in the disk cache).
    t0 = time.perf_counter()
    wall = resolve_budget(scn.planner, time_budget_s, max_samples).wall_s
    try:
        with tables_until(t0 + wall if wall is not None and wall > 0.0 else None):
            problem = make_problem(scn, seed, time_budget_s, world, max_samples)
    except TableBuildTimeout as exc:
        raise SetupTimeoutError(
            time.perf_counter() - t0, float(wall or 0.0), exc.built, exc.stats.tables
        ) from None
    setup = time.perf_counter() - t0
    if wall is not None and setup >= wall:
        raise PlanningError(
            f"no sample drawn within the budget: set-up took {setup:.2f} s of the {problem.budget_s:g} s "
            f"budget ({_setup_detail(problem)}); raise planner.time_budget_s (a second plan on the same "
            "world reuses the tables)"
        )
    try:
        result = runner(problem, t0)
    except BudgetCeilingError:
        raise
    except PlanningError as exc:
        raise PlanningError(f"{exc.reason} [set-up took {setup:.2f} s]", partial=exc.partial) from None
    elapsed = time.perf_counter() - t0
    return _finish(problem, result, name, elapsed, setup)


# ---- the take-off picture (radars that appear or move): what rf.fly flies ---------------------------------


def _takeoff_plan(
    scn: Scenario,
    world: World,
    seed: int | None,
    time_budget_s: float | None,
    max_samples: int | None,
    backend: str | None,
) -> Plan:
    """The plan against the radars known at t = 0, where they stand then (or on their predicted tracks).

    The still radars on at take-off alone when none of them moves; else the time-indexed search
    (:func:`~radarfly.planning.repair.timed_takeoff`). A radar that appears later is unknown to it.
    """
    still, moving = known_radars(world, 0.0)
    base = sub_world(world, still)
    if not moving:
        return plan(
            scn, seed, time_budget_s, world=base, backend=backend, max_samples=max_samples, all_threats=True
        )
    budget = resolve_budget(scn.planner, time_budget_s, max_samples)
    return Plan(**timed_takeoff(scn, world, base, seed, budget))


def _plan_within_limit(
    scn: Scenario,
    world: World,
    seed: int | None,
    time_budget_s: float | None,
    max_samples: int | None,
    backend: str | None,
) -> Plan:
    """The shortest route found within ``[mission] max_detection_probability`` (docs/guide/risk.md).

    Each plan gets its share of the budget (``risk_budget.PROBE_SHARE``, ``FINAL_SHARE``): of
    ``max_samples`` under a work budget (the search is then as deterministic as one plan), else of the time
    budget.
    """
    budget = resolve_budget(scn.planner, time_budget_s, max_samples)
    if budget.is_work:
        samples = int(budget.samples or 0)
        return plan_within_limit(
            scn,
            lambda v, share: plan(
                v, seed, world=world, backend=backend, max_samples=max(1, int(round(share * samples)))
            ),
            world,
        )
    seconds = budget.seconds
    assert seconds is not None  # a time budget (not a work budget) has its seconds
    return plan_within_limit(
        scn, lambda v, share: plan(v, seed, share * seconds, world=world, backend=backend), world
    )


def _setup_detail(problem: Problem) -> str:
    """What the set-up did: the radars' line-of-sight tables (how many, how obtained)."""
    stats = problem.checker.table_stats
    if stats is None:
        return f"line-of-sight tables of {len(problem.world.radars)} radars"
    return (
        f"line-of-sight tables of {stats.tables} radars: {stats.computed} computed, {stats.from_cache} "
        f"from the disk cache, {stats.in_memory} in memory"
    )


def _path_valid(problem: Problem, wp: np.ndarray) -> bool:
    """Whether a backend's path is valid on the planning checker, the ends of the route aside.

    The mission's start and goal are checked exactly (coverage + margin) by ``make_problem``; the planning
    checker's buffer (the safety band) is the planner's preference for the rest of the route. An endpoint
    may lie within that band but outside the coverage, and then so must the path's first or last metres:
    samples within the buffer plus one edge resolution of an endpoint are checked exactly.
    """
    checker = problem.checker
    pts = sample_segments(wp[:-1], wp[1:], checker.resolution, include_start=True).points
    bad = checker.invalid(pts)
    if not bad.any():
        return True
    reach = max(checker.buffer, checker.sphere_buffer, checker.shadow_buffer) + checker.resolution
    near = (np.linalg.norm(pts - problem.start, axis=1) <= reach) | (
        np.linalg.norm(pts - problem.goal, axis=1) <= reach
    )
    if (bad & ~near).any():
        return False
    exact = ValidityChecker(problem.world, clearance=checker.clearance, margin=checker.margin)
    return not bool(exact.invalid(pts[bad]).any())


def _finish(problem: Problem, result: BackendResult, backend: str, elapsed: float, setup: float) -> Plan:
    wp = np.asarray(result.waypoints, dtype=float)
    if not _path_valid(problem, wp):
        raise PlanningError(
            f"{backend} returned a path that fails the validity check (a bug: please report it)"
        )
    info = dict(result.info)
    info["point_checks"] = problem.checker.n_point_checks
    info["setup_s"] = setup
    info["budget_s"] = problem.budget_s
    t = time.perf_counter()
    cost, exposure = problem.cost.path(wp), problem.checker.path_exposure(wp, REPORT_RESOLUTION)
    info["metrics_s"] = time.perf_counter() - t  # after the budget: the plan's cost and exposure at 1 m
    return Plan(
        waypoints=wp,
        cost=cost,
        length=path_length(wp),
        exposure=exposure,
        planning_time_s=elapsed,
        first_solution_time_s=result.first_solution_time_s,
        tree=result.tree,
        raw_waypoints=np.asarray(result.raw_waypoints, dtype=float),
        backend=backend,
        seed=problem.seed,
        iterations=result.iterations,
        history=np.array(result.history, dtype=float).reshape(-1, 2),
        info=info,
    )


def trajectory_for_plan(plan: Plan, scn: Scenario, world: World | None = None) -> Trajectory:
    """Build the trajectory of a plan with the scenario's ``[trajectory]`` settings.

    It is re-checked against the world (default: built from ``scn``) with the mission's margin and
    clearance, after the :data:`~radarfly.planning.trajectory.PLAN_SIMPLIFY` simplification.
    """
    world = World.from_scenario(scn) if world is None else world
    cfg = scn.trajectory
    return Trajectory.from_waypoints(
        plan.waypoints,
        cfg.v_max,
        cfg.a_max,
        yaw=cfg.yaw,
        yaw_fixed=cfg.yaw_fixed,
        world=world,
        margin=scn.mission.margin,
        clearance=scn.mission.clearance,
        simplify=PLAN_SIMPLIFY,
    )
