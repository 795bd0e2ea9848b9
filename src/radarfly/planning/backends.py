"""The ``rrtstar`` backend: radarfly's RRT* search followed by the constraint-keeping polish."""

from __future__ import annotations

import dataclasses
import time

from radarfly.planning.budget import Budget, BudgetCeilingError
from radarfly.planning.problem import BackendResult, Problem
from radarfly.planning.rrt_star import RRTStar, RRTStarOptions
from radarfly.planning.shortcut import CLEANUP_S, polish

#: Share of the budget kept for the final polish: ``clip(POLISH_SHARE x budget, POLISH_MIN_S,
#: POLISH_MAX_S)`` s at the end of the budget, which the search leaves alone. The tree's best path already
#: contains the polished injected chain, so the final polish mostly re-tightens a taut path.
POLISH_SHARE = 0.1
#: Shortest polish reserve, s: none, the reserve is the share of any budget (a 50 ms budget keeps 5 ms).
POLISH_MIN_S = 0.0
#: Longest polish reserve, s.
POLISH_MAX_S = 0.5


def polish_reserve(budget_s: float) -> float:
    """Seconds at the end of a budget of ``budget_s`` kept for the final polish (:data:`POLISH_SHARE`)."""
    return min(max(POLISH_SHARE * budget_s, POLISH_MIN_S), POLISH_MAX_S)


def rrtstar_options(problem: Problem) -> RRTStarOptions:
    """Read the search settings from the scenario's ``[planner]`` table."""
    cfg = problem.scn.planner
    return RRTStarOptions(
        time_budget_s=problem.budget_s,
        max_iterations=cfg.max_iterations,
        step_size=cfg.step_size,
        goal_bias=cfg.goal_bias,
        warm_start=cfg.warm_start,
    )


def run_rrtstar(problem: Problem, t0: float) -> BackendResult:
    """Search, then polish the best path: on a work budget to the end, else within the time budget.

    Anytime mode: the search runs until the budget minus the polish reserve and the polishes end at the
    budget's end at the latest. ``t0`` is when :func:`~radarfly.planning.plan` started (before the set-up),
    so the set-up's time is taken from the search's share, not added to the budget. Work mode
    (``problem.budget.samples``): the search draws its samples and every polish runs to its end; no
    decision reads the clock, and the ceiling (``planner.max_wall_s``) raises
    :class:`~radarfly.planning.budget.BudgetCeilingError` when it passes.
    """
    budget = problem.budget if problem.budget is not None else Budget(seconds=problem.budget_s)
    opts = rrtstar_options(problem)
    planner_cuts: list[str] = []
    if budget.is_work:
        opts = dataclasses.replace(opts, max_samples=budget.samples)
        reserve, end = 0.0, None
        ceiling = None if budget.ceiling_s is None else t0 + budget.ceiling_s
    else:
        reserve = polish_reserve(problem.budget_s)
        end, ceiling = t0 + problem.budget_s, None
    planner = RRTStar(problem.checker, problem.cost, problem.start, problem.goal, opts, problem.rng)
    found = planner.solve(
        deadline=None if end is None else end - reserve,
        polish_end=end,
        ceiling=ceiling,
        ceiling_s=float(budget.ceiling_s or 0.0),
    )
    search_end = time.perf_counter() - t0
    if planner.polished is not None and planner.polished[0] <= found.cost + 1e-9:
        smooth = planner.polished[1]  # no better path since the last injection: it is already polished
    elif len(found.path) == 2 and problem.cost.weight == 0.0:
        # The valid straight line is the shortest path: nothing to polish (and the polish's subdivision of
        # a 50 km line into 5 m pieces would take longer than a small budget).
        smooth = found.path
    else:
        smooth = polish(  # a work budget: to its end (the ceiling only stops it to raise below)
            found.path,
            problem.checker,
            problem.cost,
            min_segment=opts.min_segment,
            deadline=end if end is not None else ceiling,
            cleanup_s=min(CLEANUP_S, 0.1 * problem.budget_s),
        )
        if end is not None and time.perf_counter() >= end:
            planner_cuts.append("final polish")
    if ceiling is not None and time.perf_counter() >= ceiling:
        raise BudgetCeilingError(
            "the plan",
            found.iterations,
            int(budget.samples or 0),
            float(budget.ceiling_s or 0.0),
            time.perf_counter() - t0,
        )
    cuts = found.clock_cuts + planner_cuts
    return BackendResult(
        waypoints=smooth,
        raw_waypoints=found.path,
        first_solution_time_s=found.first_solution_time_s + (planner.t_start - t0),
        tree=found.tree,
        iterations=found.iterations,
        history=[(t + planner.t_start - t0, c) for t, c in found.history],
        info={
            "tree_nodes": len(found.tree),
            "raw_cost": found.cost,
            "search_end_s": search_end,
            "polish_reserve_s": reserve,
            "samples": found.iterations,
            "budget": "work" if budget.is_work else "anytime",
            "clock_cuts": cuts,
        },
    )
