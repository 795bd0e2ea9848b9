"""The problem every planner backend solves, and what a backend returns.

The bottom of the planning layer's dispatch: :mod:`radarfly.planning.api` builds a :class:`Problem` with
:func:`make_problem` and hands it to a backend runner (:mod:`radarfly.planning.registry`); the runners
(``backends``, ``grid``, ``ompl_backend`` or a registered one) import only this module, never ``api``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from radarfly.errors import PlanningError
from radarfly.planning.budget import Budget, resolve_budget
from radarfly.planning.risk import edge_cost
from radarfly.planning.tree import Tree
from radarfly.planning.validity import SMOOTHING_BUFFER, EdgeCost, ValidityChecker
from radarfly.world import World

if TYPE_CHECKING:
    from radarfly.scenario import Scenario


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
    """The wall-clock budget (anytime mode), or a work budget's ceiling (else the scenario's time budget:
    what a backend that only knows time gets), s."""
    seed: int
    rng: np.random.Generator
    budget: Budget | None = None
    """The plan's budget: work (samples) or anytime (seconds); None: anytime, ``budget_s``."""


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
    scn: Scenario,
    seed: int | None,
    time_budget_s: float | None,
    world: World | None,
    max_samples: int | None = None,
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
    plan_budget = resolve_budget(scn.planner, time_budget_s, max_samples)
    budget = plan_budget.wall_s if plan_budget.wall_s is not None else float(scn.planner.time_budget_s)
    seed = scn.seed if seed is None else int(seed)
    return Problem(
        world=world,
        checker=checker,
        cost=edge_cost(checker, scn),  # planner.cost: length / exposure / risk (planning/risk.py)
        start=start,
        goal=goal,
        scn=scn,
        budget_s=budget,
        seed=seed,
        rng=np.random.default_rng(seed),
        budget=plan_budget,
    )


def _why(checker: ValidityChecker, p: np.ndarray) -> str:
    b = checker.bounds
    if np.any(p < b[:, 0]) or np.any(p > b[:, 1]):
        return "outside world.bounds"
    agl = float(p[2] - checker.terrain.height(p[0], p[1]))
    if agl < checker.clearance:
        return f"{agl:.1f} m above the terrain, below mission.clearance = {checker.clearance} m"
    return f"detected by a radar (coverage + mission.margin = {checker.margin} m, in line of sight)"
