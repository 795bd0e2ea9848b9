"""The planning layer: radar-avoiding paths (RRT*, OMPL, grid reference) and time-parameterised splines.

``plan(scn, seed=0, time_budget_s=None) -> Plan`` dispatches on ``scn.planner.backend``;
``Trajectory.from_waypoints(waypoints, v_max, a_max, ...)`` turns a path into a C^2 reference. See
``docs/planner.md``.
"""

from radarfly.errors import PlanningError
from radarfly.planning.api import Plan, plan
from radarfly.interfaces import TrajectoryLike
from radarfly.planning.trajectory import Trajectory
from radarfly.planning.tree import Tree

__all__ = ["Plan", "PlanningError", "Trajectory", "TrajectoryLike", "Tree", "plan"]
