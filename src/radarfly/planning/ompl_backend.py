"""The ``ompl`` backend: OMPL's RRTstar / InformedRRTstar on the same problem as radarfly's planner.

PyPI ``ompl`` 2.x (the nanobind bindings).

* State space: ``RealVectorStateSpace(3)`` over ``world.bounds``.
* Validity: a ``StateValidityChecker`` and a ``MotionValidator`` that call the same
  :class:`~radarfly.planning.validity.ValidityChecker` (a motion is checked in one vectorised call at
  ``edge_resolution``, the same samples radarfly's planner uses).
* Objective: ``PathLengthOptimizationObjective`` for ``exposure_weight = 0`` (it has the cost-to-go
  heuristic InformedRRTstar needs); otherwise a ``StateCostIntegralObjective`` subclass whose motion cost is
  the radarfly edge cost (length + weight x exposure integral) computed in numpy. OMPL's informed sampler
  needs a C++ heuristic for custom objectives, which these bindings cannot take, so with a weight > 0
  InformedRRTstar samples like RRTstar (OMPL warns).
* Settings: ``range`` = ``planner.step_size``, ``goal_bias`` = ``planner.goal_bias``; the rest are OMPL's
  defaults (k-nearest rewiring, delayed collision checking).

The raw OMPL path is what the backend returns as ``raw_waypoints``; ``waypoints`` is the same path through
radarfly's shortcut + taut-string polish (within the budget), so ``rf.plan`` gives comparable paths
whatever the backend. Benchmarks report both.
"""

from __future__ import annotations

import time
from types import ModuleType
from typing import Any, Protocol

import numpy as np

from radarfly.errors import PlanningError
from radarfly.planning.problem import BackendResult, Problem
from radarfly.planning.shortcut import polish
from radarfly.planning.tree import Tree
from radarfly.planning.validity import EdgeCost, ValidityChecker

#: Share of the budget the OMPL search gets; the polish of its path has the rest.
SEARCH_SHARE = 0.9

_SEEDED = False


class _State(Protocol):
    """An OMPL ``RealVectorStateSpace`` state: its coordinates by index."""

    def __getitem__(self, i: int) -> float: ...


class _PlannerData(Protocol):
    """What :func:`_tree` reads from an OMPL planner: its search graph."""

    def getPlannerData(self, data: object) -> None: ...  # noqa: N802 - OMPL's name


def _import_ompl() -> tuple[ModuleType, ModuleType, ModuleType]:
    try:
        from ompl import base as ob
        from ompl import geometric as og
        from ompl import util as ou
    except ImportError as exc:  # pragma: no cover - depends on the installation
        raise PlanningError(
            "planner.backend = 'ompl' needs the optional extra: pip install 'radarfly[ompl]' "
            "(PyPI ompl >= 2.0)"
        ) from exc
    return ob, og, ou


def _xyz(state: _State) -> np.ndarray:
    return np.array([state[0], state[1], state[2]])


def build_setup(
    checker: ValidityChecker, cost: EdgeCost, start: np.ndarray, goal: np.ndarray, step_size: float
) -> dict[str, Any]:
    """Build the space, space information and problem definition for one query.

    They are kept together: OMPL holds references, so the Python objects must outlive the solve.
    """
    ob, _og, ou = _import_ompl()
    ou.setLogLevel(ou.LOG_ERROR)
    space = ob.RealVectorStateSpace(3)
    bounds = ob.RealVectorBounds(3)
    for i, (lo, hi) in enumerate(checker.bounds):
        bounds.setLow(i, float(lo))
        bounds.setHigh(i, float(hi))
    space.setBounds(bounds)
    space.setLongestValidSegmentFraction(checker.resolution / space.getMaximumExtent())
    si = ob.SpaceInformation(space)
    si.setStateValidityChecker(lambda s: checker.is_valid(_xyz(s)))
    motion = _motion_validator(ob, si, checker)
    si.setMotionValidator(motion)
    si.setup()
    pdef = ob.ProblemDefinition(si)
    s, g = space.allocState(), space.allocState()
    for i in range(3):
        s[i], g[i] = float(start[i]), float(goal[i])
    pdef.setStartAndGoalStates(s, g)
    objective = _objective(ob, si, cost)
    pdef.setOptimizationObjective(objective)
    return {
        "space": space,
        "si": si,
        "pdef": pdef,
        "motion": motion,
        "objective": objective,
        "states": (s, g),
    }


def _motion_validator(ob: ModuleType, si: object, checker: ValidityChecker) -> object:
    class _Motion(ob.MotionValidator):  # type: ignore[misc, name-defined]
        def checkMotion(self, s1: _State, s2: _State) -> bool:  # noqa: N802 - OMPL's name
            return bool(checker.edges_valid(_xyz(s1)[None, :], _xyz(s2)[None, :])[0])

    return _Motion(si)


def _objective(ob: ModuleType, si: object, cost: EdgeCost) -> object:
    if cost.weight == 0.0:
        return ob.PathLengthOptimizationObjective(si)

    class _Exposure(ob.StateCostIntegralObjective):  # type: ignore[misc, name-defined]
        def motionCost(self, s1: _State, s2: _State) -> object:  # noqa: N802 - OMPL's name
            return ob.Cost(float(cost(_xyz(s1)[None, :], _xyz(s2)[None, :])[0]))

        def stateCost(self, s: _State) -> object:  # noqa: N802 - OMPL's name
            return ob.Cost(1.0)

    return _Exposure(si, True)


def solve_ompl(
    checker: ValidityChecker,
    cost: EdgeCost,
    start: np.ndarray,
    goal: np.ndarray,
    *,
    planner: str,
    budget_s: float,
    step_size: float,
    goal_bias: float,
    seed: int,
) -> dict[str, Any]:
    """Run one OMPL planner for ``budget_s`` seconds; returns path, first-solution time, tree, history.

    OMPL's random generator is process-global and can be seeded only once, before its first use: the
    first call in a process seeds it with ``seed``; later calls continue its stream (a sequence of runs is
    repeatable, a single run in the middle of one is not).
    """
    global _SEEDED
    ob, og, ou = _import_ompl()
    if not _SEEDED:
        ou.RNG.setSeed(int(seed) + 1)  # OMPL treats seed 0 as "pick one"
        _SEEDED = True
    setup = build_setup(checker, cost, start, goal, step_size)
    algo = {"RRTstar": og.RRTstar, "InformedRRTstar": og.InformedRRTstar}[planner](setup["si"])
    algo.setRange(float(step_size))
    algo.setGoalBias(float(goal_bias))
    algo.setProblemDefinition(setup["pdef"])
    algo.setup()
    t0 = time.perf_counter()
    history: list[tuple[float, float]] = []

    def stop() -> bool:
        now = time.perf_counter() - t0
        best = algo.bestCost().value()
        if np.isfinite(best) and (not history or best < history[-1][1] - 1e-9):
            history.append((now, float(best)))
        return now >= budget_s

    algo.solve(ob.PlannerTerminationCondition(stop))
    pdef = setup["pdef"]
    if not pdef.hasExactSolution():
        raise PlanningError(f"OMPL {planner} found no valid path within {budget_s:.2f} s")
    path = pdef.getSolutionPath()
    waypoints = np.array([_xyz(s) for s in path.getStates()])
    return {
        "path": waypoints,
        "first_solution_time_s": history[0][0] if history else time.perf_counter() - t0,
        "history": history,
        "tree": _tree(ob, setup["si"], algo),
        "iterations": int(algo.numIterations()),
    }


def _tree(ob: ModuleType, si: object, algo: _PlannerData) -> Tree:
    data = ob.PlannerData(si)
    algo.getPlannerData(data)
    n = data.numVertices()
    nodes = np.array([_xyz(data.getVertex(i).getState()) for i in range(n)]).reshape(-1, 3)
    parents = np.full(n, -1, dtype=np.intp)
    for i in range(n):
        for j in data.getEdges(i):
            parents[int(j)] = i
    return Tree(nodes, parents)


def run_ompl(problem: Problem, t0: float) -> BackendResult:
    """Run the ``ompl`` backend of :func:`radarfly.planning.plan`."""
    cfg = problem.scn.planner
    seed = int(problem.rng.integers(2**31 - 2))
    out = solve_ompl(
        problem.checker,
        problem.cost,
        problem.start,
        problem.goal,
        planner=cfg.ompl_planner,
        budget_s=SEARCH_SHARE * problem.budget_s,
        step_size=cfg.step_size,
        goal_bias=cfg.goal_bias,
        seed=seed,
    )
    smooth = polish(out["path"], problem.checker, problem.cost, deadline=t0 + problem.budget_s)
    return BackendResult(
        waypoints=smooth,
        raw_waypoints=out["path"],
        first_solution_time_s=out["first_solution_time_s"],
        tree=out["tree"],
        iterations=out["iterations"],
        history=out["history"],
        info={"planner": cfg.ompl_planner, "ompl_seed": seed},
    )
