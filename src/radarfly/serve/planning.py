"""Plans for the page: ``radarfly fly``'s take-off plan, what the page shows of it, and its exports.

A plan is :func:`radarfly.pipeline.prepare_mission`'s (the call ``radarfly fly`` and ``radarfly export``
make: ``rf.plan`` for a world of still radars, the plan against the radars known at take-off otherwise) on
the scenario the page sent, with the seed it sent. What the page shows of it:

* the planner's spline (``Plan.trajectory``) sampled every :data:`SAMPLE_DT` s, and the waypoints;
* its length (``Plan.length``), its minimum radar margin (:func:`radarfly.sim.metrics.world_series`'s margin:
  the smallest distance outside the coverage of any radar in line of sight, along the samples);
* its P(seen): the probability that the radars detect a vehicle flying the spline at least once, total and
  per radar, by :func:`radarfly.planning.risk_budget.plan_detection` -- the spline flown perfectly at the
  sim's rate, the hover at the goal included, at the attitude a perfect tracker flies, its looks counted by
  the flight metric ``detection_probability``'s own function; the same figure as ``rf.plan``'s
  ``Plan.info["p_seen"]`` (read from there when the plan has it) and ``radarfly export``'s;
* with radars that appear or move, the plan knows the radars on at take-off (``radarfly fly``'s plan, which
  the flight replans); its margin and P(seen) count every radar at its time, where it is then (``timed``);
* ``[mission] max_detection_probability`` when the scenario schema has it: the limit and whether the
  route's P(seen) is within it.

Plans are cached by the scenario's content and the seed, so the route the page exports is the one it drew.
"""

from __future__ import annotations

import threading
from collections import OrderedDict
from pathlib import Path
from typing import TYPE_CHECKING, Any, cast

import numpy as np

from radarfly.errors import RadarflyError
from radarfly.planning.risk_budget import plan_detection
from radarfly.serve.scenarios import content_key, scenario_json

if TYPE_CHECKING:
    from radarfly.pipeline import PreparedMission
    from radarfly.planning.trajectory import Trajectory
    from radarfly.scenario import Scenario
    from radarfly.world import World

#: Spacing in time of the spline samples the margin is computed on, s.
SAMPLE_DT = 0.1
#: Spacing in time of the spline samples the page draws, s.
DRAW_DT = 0.5
#: Plans kept in memory.
PLAN_CACHE_SIZE = 16
#: Export formats and their file suffixes (the ``radarfly export`` writers).
EXPORT_SUFFIX = {"plan": ".plan", "waypoints": ".waypoints", "kml": ".kml", "geojson": ".geojson"}


class RouteExportError(RadarflyError):
    """The planned spline fails the straight-leg test somewhere: no waypoints can fix it."""


def detection_limit(scn: Scenario) -> float | None:
    """``[mission] max_detection_probability`` where the schema has it (None: absent or no limit)."""
    value = scn.mission.max_detection_probability
    return None if value is None else float(value)


class PlanCache:
    """Prepared missions by (scenario content, seed), least recently used dropped."""

    def __init__(self, size: int = PLAN_CACHE_SIZE) -> None:
        self.size = size
        self._items: OrderedDict[str, PreparedMission] = OrderedDict()
        self._lock = threading.Lock()

    @staticmethod
    def key(scn: Scenario, seed: int) -> str:
        """The cache key of a plan: the scenario's content and the seed."""
        return content_key(scenario_json(scn), int(seed))

    def get(self, scn: Scenario, seed: int) -> PreparedMission | None:
        """The prepared mission of ``scn`` and ``seed`` if planned already."""
        k = self.key(scn, seed)
        with self._lock:
            if k in self._items:
                self._items.move_to_end(k)
                return self._items[k]
        return None

    def put(self, scn: Scenario, seed: int, prep: PreparedMission) -> None:
        """Keep a prepared mission."""
        with self._lock:
            self._items[self.key(scn, seed)] = prep
            while len(self._items) > self.size:
                self._items.popitem(last=False)


def prepare(scn: Scenario, seed: int, world: World, cache: PlanCache) -> PreparedMission:
    """The prepared mission (plan, spline) of ``scn`` with ``seed`` in ``world``, from ``cache`` if there."""
    from radarfly.pipeline import prepare_mission

    prep = cache.get(scn, seed)
    if prep is None:
        prep = prepare_mission(scn, seed=seed, world=world)
        cache.put(scn, seed, prep)
    return prep


def plan_summary(prep: PreparedMission) -> dict[str, Any]:
    """What the page shows of a plan (module docstring), JSON-ready."""
    world, plan, scn = prep.world, prep.plan, prep.scenario
    if world is None or plan is None:
        raise ValueError("plan_summary needs a planned mission: a world and a plan")
    traj = cast("Trajectory", prep.trajectory)  # a planned mission flies its plan's spline
    ts = np.arange(0.0, float(traj.duration) + 0.5 * SAMPLE_DT, SAMPLE_DT)
    pos = traj.sample_many(ts)[0]
    at = (pos, ts) if world.has_timed_radars else (pos,)
    # the flight metric's margin (sim.metrics.world_series): outside the spheres of the radars in sight
    margins = np.where(world.visible(*at), world.radar_margin(*at), np.inf)
    detected = world.detected(*at)
    total, per_radar = plan_detection(world, plan, traj, scn)
    limit = detection_limit(scn)
    margin = float(np.min(margins, initial=np.inf))
    draw = np.unique(np.append(np.arange(0.0, float(traj.duration), DRAW_DT), float(traj.duration)))
    return {
        "scenario": scenario_json(scn),
        "seed": int(prep.seed),
        "backend": str(plan.backend),
        "waypoints": np.round(plan.waypoints, 3).tolist(),
        "samples": {"t": np.round(draw, 3).tolist(), "xyz": np.round(traj.sample_many(draw)[0], 2).tolist()},
        "length_m": float(plan.length),
        "trajectory_length_m": float(traj.length),
        "duration_s": float(traj.duration),
        "planning_time_s": float(plan.planning_time_s),
        "iterations": int(plan.iterations),
        "min_margin_m": margin if np.isfinite(margin) else None,
        "detected_samples": int(np.sum(detected)),
        "p_seen": total,
        "p_seen_per_radar": per_radar,
        "radar_names": [r.name for r in world.radars],
        "timed": bool(world.has_timed_radars),
        "max_detection_probability": limit,
        "within_limit": None if limit is None else bool(total <= limit),
    }


def export_route(prep: PreparedMission, fmt: str, out_dir: Path) -> Path:
    """Write the plan's route as ``fmt`` into ``out_dir`` (the ``radarfly export`` writers); its path.

    Raises :class:`radarfly.ScenarioError` without ``[geo]`` and :class:`RouteExportError` where the
    spline fails the straight-leg test.
    """
    from radarfly.export import LegRefinementError
    from radarfly.export.planned import planned_route, require_geo, write_route

    if fmt not in EXPORT_SUFFIX:
        raise ValueError(f"unknown export format {fmt!r}; expected one of {sorted(EXPORT_SUFFIX)}")
    require_geo(prep.scenario)
    try:
        planned = planned_route(prep)
    except LegRefinementError as exc:
        raise RouteExportError(f"export failed: {exc}") from None
    out_dir.mkdir(parents=True, exist_ok=True)
    return write_route(planned, fmt, out_dir / f"{prep.scenario.name}{EXPORT_SUFFIX[fmt]}")


__all__ = [
    "EXPORT_SUFFIX",
    "RouteExportError",
    "SAMPLE_DT",
    "PlanCache",
    "detection_limit",
    "export_route",
    "plan_summary",
    "prepare",
]
