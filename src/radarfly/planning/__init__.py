"""The planning layer: radar-avoiding paths (RRT*, OMPL, grid reference) and time-parameterised splines.

``plan(scn, seed=0, time_budget_s=None) -> Plan`` dispatches on ``scn.planner.backend`` through the backend
registry (``register_planner_backend`` / ``available_planner_backends``);
``Trajectory.from_waypoints(waypoints, v_max, a_max, ...)`` turns a path into a C^2 reference. See
``docs/planner.md``.
"""

from radarfly.errors import PlanningError
from radarfly.interfaces import TrajectoryLike
from radarfly.planning.api import Plan, plan
from radarfly.planning.registry import available_planner_backends, register_planner_backend
from radarfly.planning.trajectory import Trajectory
from radarfly.planning.tree import Tree

__all__ = [
    "Plan",
    "PlanningError",
    "Trajectory",
    "TrajectoryLike",
    "Tree",
    "available_planner_backends",
    "plan",
    "register_planner_backend",
]
