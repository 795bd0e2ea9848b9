"""``rf.plan``: plan a radar-avoiding path for a scenario with the configured backend."""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from radarfly.errors import PlanningError
from radarfly.planning.tree import Tree
from radarfly.planning.validity import (
    REPORT_RESOLUTION,
    SMOOTHING_BUFFER,
    EdgeCost,
    ValidityChecker,
    path_length,
)
from radarfly.world import World

if TYPE_CHECKING:
    from radarfly.planning.trajectory import Trajectory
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
        Wall-clock seconds of the search and post-processing (building the world is not included).
    first_solution_time_s
        Seconds from the start of the search to the first valid path.
    tree
        The search tree (nodes and parent indices) for plots; empty for the grid backend.
    raw_waypoints
        (K', 3) the path as the search found it, before shortcutting and polishing, m.
    backend
        ``"rrtstar"``, ``"ompl"`` or ``"grid"``.
    seed
        Seed of the generator the search drew from.
    iterations
        Samples drawn (grid: vertices of the voxel graph).
    history
        (H, 2) ``[seconds, best raw cost m]`` at each improvement of the search's solution.
    info
        Backend-specific diagnostics (planner name, tree size, point checks...).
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
        from radarfly.planning.trajectory import trajectory_for_plan

        return trajectory_for_plan(self, scn, world)


@dataclass(frozen=True)
class Problem:
    """Everything a backend needs: constraints, cost, endpoints, settings and the generator."""

    world: World
    checker: ValidityChecker
    cost: EdgeCost
    start: np.ndarray
    goal: np.ndarray
    scn: Scenario
    budget_s: float
    seed: int
    rng: np.random.Generator


@dataclass
class BackendResult:
    """What a backend returns to :func:`plan` (before metrics are computed)."""

    waypoints: np.ndarray
    raw_waypoints: np.ndarray
    first_solution_time_s: float
    tree: Tree
    iterations: int
    history: list[tuple[float, float]]
    info: dict[str, Any]


def endpoints(scn: Scenario, world: World) -> tuple[np.ndarray, np.ndarray]:
    """Start and goal with z converted from above-ground to absolute on ``world``'s terrain, m."""
    out = []
    for x, y, agl in (scn.mission.start, scn.mission.goal):
        out.append(np.array([x, y, float(world.terrain.height(x, y)) + agl]))
    return out[0], out[1]


def make_problem(
    scn: Scenario, seed: int | None, time_budget_s: float | None, world: World | None
) -> Problem:
    """Assemble a :class:`Problem`; raise :class:`PlanningError` if the start or goal is invalid."""
    world = World.from_scenario(scn) if world is None else world
    checker = ValidityChecker(
        world,
        clearance=scn.mission.clearance,
        margin=scn.mission.margin,
        resolution=scn.planner.edge_resolution,
        # Keep the plan out of the safety filter's robust band (its rows act within about
        # accel_error_bound / rate^2 = 1.5 m of each barrier: spheres, walls, ceiling, clearance) and deep
        # enough in a shadow for its shadow barrier (5 m + the smooth maximum's ln 2 gap): a nominal
        # flight then tracks the plan instead of being pushed by the filter (docs/planner.md).
        buffer=SMOOTHING_BUFFER + scn.planner.safety_band,
        shadow_buffer=max(SMOOTHING_BUFFER, scn.planner.shadow_depth),
    )
    exact = ValidityChecker(world, clearance=scn.mission.clearance, margin=scn.mission.margin)
    start, goal = endpoints(scn, world)
    for name, p in (("start", start), ("goal", goal)):
        if not exact.is_valid(p):
            raise PlanningError(
                f"the mission's {name} {np.round(p, 1).tolist()} is not valid: {_why(exact, p)}"
            )
    budget = scn.planner.time_budget_s if time_budget_s is None else float(time_budget_s)
    if not budget > 0.0:
        raise ValueError(f"time_budget_s must be > 0, got {time_budget_s}")
    seed = scn.seed if seed is None else int(seed)
    return Problem(
        world=world,
        checker=checker,
        cost=EdgeCost(checker, scn.planner.exposure_weight),
        start=start,
        goal=goal,
        scn=scn,
        budget_s=budget,
        seed=seed,
        rng=np.random.default_rng(seed),
    )


def _why(checker: ValidityChecker, p: np.ndarray) -> str:
    b = checker.bounds
    if np.any(p < b[:, 0]) or np.any(p > b[:, 1]):
        return "outside world.bounds"
    agl = float(p[2] - checker.terrain.height(p[0], p[1]))
    if agl < checker.clearance:
        return f"{agl:.1f} m above the terrain, below mission.clearance = {checker.clearance} m"
    return f"detected by a radar (coverage + mission.margin = {checker.margin} m, in line of sight)"


def plan(
    scn: Scenario, seed: int | None = 0, time_budget_s: float | None = None, *, world: World | None = None
) -> Plan:
    """Plan a path from the mission's start to its goal that no radar detects.

    Parameters
    ----------
    scn
        The scenario; ``scn.planner`` chooses the backend (``"rrtstar"``, ``"ompl"``, ``"grid"``) and its
        settings, ``scn.mission`` the endpoints, clearance and margin.
    seed
        Seed of the planner's ``numpy.random.Generator`` (None: ``scn.seed``); the same seed gives the same
        path when the search is limited by ``planner.max_iterations`` rather than by time.
    time_budget_s
        Wall-clock budget of search and post-processing, s (None: ``scn.planner.time_budget_s``).
    world
        A world built from ``scn`` to reuse (default: built here; its construction is not timed).

    Returns
    -------
    Plan

    Raises
    ------
    PlanningError
        When the start or goal is invalid, or no path is found within the budget (``reason`` says why).
    """
    problem = make_problem(scn, seed, time_budget_s, world)
    backend = scn.planner.backend
    t0 = time.perf_counter()
    if backend == "rrtstar":
        from radarfly.planning.backends import run_rrtstar

        result = run_rrtstar(problem, t0)
    elif backend == "grid":
        from radarfly.planning.grid import run_grid

        result = run_grid(problem, t0)
    elif backend == "ompl":
        from radarfly.planning.ompl_backend import run_ompl

        result = run_ompl(problem, t0)
    else:  # pragma: no cover - the scenario model restricts the names
        raise ValueError(f"unknown planner backend {backend!r}")
    elapsed = time.perf_counter() - t0
    return _finish(problem, result, backend, elapsed)


def _finish(problem: Problem, result: BackendResult, backend: str, elapsed: float) -> Plan:
    wp = np.asarray(result.waypoints, dtype=float)
    if not problem.checker.path_valid(wp):
        raise PlanningError(
            f"{backend} returned a path that fails the validity check (a bug: please report it)"
        )
    info = dict(result.info)
    info["point_checks"] = problem.checker.n_point_checks
    return Plan(
        waypoints=wp,
        cost=problem.cost.path(wp),
        length=path_length(wp),
        exposure=problem.checker.path_exposure(wp, REPORT_RESOLUTION),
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
