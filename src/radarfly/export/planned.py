"""A planned mission of a geographic scenario as waypoints on the globe: ``radarfly export``'s engine.

:func:`planned_route` takes a :class:`~radarfly.pipeline.PreparedMission` (the plan and the planner's
spline ``radarfly fly`` flies for that seed) and

1. samples the spline densely (:func:`dense_path`, every :data:`DENSE_SPACING_M` of arc length or closer);
2. picks waypoints with :func:`~radarfly.export.refine_legs`, every straight leg sampled at <= 2 m and
   tested by :func:`leg_validity`: inside the world's bounds, clearance above the terrain, outside every
   radar's detection (``World.detected`` with the mission's margin), each inflated by the guard
   ``max_spacing / 2`` (see :func:`leg_validity`);
3. gives each leg its planned mean speed (arc length of the spline between the two waypoints over the
   planned time between them);
4. converts the waypoints and the radars' antennas to (lat, lon, altitude AMSL) with the scenario's
   :class:`~radarfly.world.geo.GeoFrame`; home is the ground under the start.

:func:`write_route` writes one of :data:`FORMATS`. The command line is ``radarfly.commands.export``.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from radarfly.errors import ScenarioError
from radarfly.export.geojson import write_geojson
from radarfly.export.kml import write_kml
from radarfly.export.legs import refine_legs
from radarfly.export.plan import write_plan
from radarfly.export.route import MissionOptions, RadarSite, Route
from radarfly.export.waypoints import write_waypoints
from radarfly.interfaces import ManySamples, TrajectoryLike

if TYPE_CHECKING:
    from radarfly.pipeline import PreparedMission
    from radarfly.world.geo import GeoFrame

if TYPE_CHECKING:

    from radarfly.scenario import Scenario
    from radarfly.world import World

FloatArray = NDArray[np.float64]

#: The export formats (``radarfly export --format``), binding.
FORMATS = ("waypoints", "plan", "kml", "geojson")
#: Largest arc length between two points of the dense path the waypoints are picked from, m.
DENSE_SPACING_M = 0.5


def require_geo(scn: Scenario) -> GeoFrame:
    """The scenario's :class:`~radarfly.world.geo.GeoFrame`; :class:`ScenarioError` naming ``geo`` if none."""
    if scn.geo is None:
        raise ScenarioError(
            "geo", "this needs a geographic scenario: add [geo] origin = [lat_deg, lon_deg, alt_m]"
        )
    return scn.geo.frame()


def dense_path(trajectory: TrajectoryLike, spacing: float = DENSE_SPACING_M) -> tuple[FloatArray, FloatArray]:
    """Points (N, 3) and times (N,) of the spline, at most ``spacing`` m of arc length apart.

    The time step is ``spacing`` over the largest sampled speed (a first pass at 0.05 s finds it), so no
    two consecutive points are farther apart than ``spacing`` along the curve.
    """
    duration = float(trajectory.duration)
    probe = np.linspace(0.0, duration, max(2, math.ceil(duration / 0.05) + 1))
    _, vel, *_ = _sample(trajectory, probe)
    v_top = max(float(np.max(np.linalg.norm(vel, axis=1))), 1e-6)
    n = max(2, math.ceil(duration * v_top * 1.05 / spacing) + 1)
    times = np.linspace(0.0, duration, n)
    pos, *_ = _sample(trajectory, times)
    return np.asarray(pos, dtype=float), times


def _sample(trajectory: TrajectoryLike, times: FloatArray) -> tuple[FloatArray, FloatArray]:
    if isinstance(trajectory, ManySamples):
        pos, vel, *_ = trajectory.sample_many(times)
        return np.asarray(pos, dtype=float), np.asarray(vel, dtype=float)
    refs = [trajectory.sample(float(t)) for t in times]
    return np.array([r.pos for r in refs], dtype=float), np.array([r.vel for r in refs], dtype=float)


def leg_validity(
    world: World, scn: Scenario, guard: float = 1.0
) -> Callable[[FloatArray], NDArray[np.bool_]]:
    """The test every sample of a straight leg passes, vectorised: points (M, 3) -> bool (M,).

    A point passes when it is inside the world's bounds, at least ``mission.clearance + guard`` above the
    terrain, outside every radar's sphere of radius ``R + mission.margin + guard`` or masked from it,
    and still masked (or outside) when lifted by ``guard`` (the masking ray rises with distance, so a
    point just below it whose neighbour within ``guard`` pokes above is caught). With ``guard`` =
    half the sample spacing every point of a leg is within ``guard`` of a tested sample (docs/geo.md).
    """
    bounds = scn.world.as_array()
    clearance = float(scn.mission.clearance) + guard
    margin = float(scn.mission.margin) + guard
    lift = np.array([0.0, 0.0, guard])

    def valid(points: FloatArray) -> NDArray[np.bool_]:
        p = np.asarray(points, dtype=float)
        ok = np.all((p >= bounds[:, 0]) & (p <= bounds[:, 1]), axis=1)
        ok &= world.clearance(p) >= clearance
        ok &= ~world.detected(p, margin=margin)
        ok &= ~world.detected(p + lift, margin=margin)
        return np.asarray(ok, dtype=bool)

    return valid


@dataclass(frozen=True)
class PlannedRoute:
    """The exported mission: local waypoints and their route on the globe."""

    local: FloatArray
    """Waypoints (K, 3) in the local frame, m (start first, goal last)."""
    times: FloatArray
    """Planned passing time of each waypoint on the spline, s."""
    route: Route
    """The waypoints as (lat, lon, alt AMSL) with their leg speeds and home (the ground under the start)."""
    radars: tuple[RadarSite, ...]
    """Each radar's antenna on the globe and its coverage radius."""
    dense_points: int
    """How many spline points the waypoints were picked from."""


def planned_route(
    prep: PreparedMission, *, max_spacing: float = 2.0, tolerance: float = 0.5, guard: float | None = None
) -> PlannedRoute:
    """The waypoints of ``prep``'s planned spline whose straight legs are valid (module docstring).

    ``max_spacing``: the leg sample spacing (m, <= 2 in ``radarfly export``); ``tolerance``: the
    Douglas-Peucker start (m); ``guard``: the inflation of every test (None: ``max_spacing / 2``).
    Raises :class:`~radarfly.export.LegRefinementError` where the spline itself fails the test.
    """
    scn, world = prep.scenario, prep.world
    if world is None:
        raise ValueError("planned_route needs a planned mission (its world), not a bare reference flight")
    frame = require_geo(scn)
    path, times = dense_path(prep.trajectory)
    valid = leg_validity(world, scn, max_spacing / 2.0 if guard is None else guard)
    keep = refine_legs(path, valid, max_spacing=max_spacing, tolerance=tolerance)
    local = path[keep]
    arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(path, axis=0), axis=1))])
    dt = np.diff(times[keep])
    speed = np.append(np.diff(arc[keep]) / np.where(dt > 0.0, dt, 1.0), 0.0)
    lat, lon, alt = frame.to_geodetic(local)
    x0, y0 = local[0, 0], local[0, 1]
    ground = np.array([x0, y0, float(world.terrain.height(x0, y0))])
    hlat, hlon, halt = frame.to_geodetic(ground)
    route = Route.from_arrays(
        lat, lon, alt, speed, home=(float(hlat), float(hlon), float(halt)), name=scn.name
    )
    risk = route_risk(prep, world)
    route = dataclasses.replace(route, description=risk_description(risk, world), risk=risk)
    return PlannedRoute(local, times[keep], route, radar_sites(world, frame), len(path))


def route_risk(prep: PreparedMission, world: World) -> dict[str, Any]:
    """The planned spline's P(seen), per radar, and the limit.

    :func:`radarfly.planning.risk_budget.plan_detection`: the flight metric's looks along the spline flown
    perfectly (``plan.info``'s where the plan was judged on the world's radars).
    """
    from radarfly.planning.risk_budget import plan_detection

    p_seen, per_radar = plan_detection(world, prep.plan, prep.trajectory, prep.scenario)
    limit = prep.scenario.mission.max_detection_probability
    return {
        "p_seen": p_seen,
        "p_seen_per_radar": per_radar,
        "max_detection_probability": None if limit is None else float(limit),
    }


def risk_description(risk: dict[str, Any], world: World) -> str:
    """One line: the route's P(seen), per radar, and the limit."""
    names = [r.name for r in world.radars]
    per = ", ".join(f"{n} {p:.3g}" for n, p in zip(names, risk["p_seen_per_radar"], strict=False))
    limit = risk["max_detection_probability"]
    bound = "no limit" if limit is None else f"limit mission.max_detection_probability = {limit:g}"
    return f"P(seen at least once) {risk['p_seen']:.3g} ({per}); {bound}"


def radar_sites(world: World, frame: GeoFrame) -> tuple[RadarSite, ...]:
    """The world's radars on the globe: antenna (lat, lon, alt AMSL), coverage radius, Pd and Pfa."""
    sites = []
    for r in world.radars:
        lat, lon, alt = frame.to_geodetic(r.antenna)
        props: dict[str, object] = {
            "pd_at_range": float(r.pd_at_range),
            "pfa": float(r.pfa),
            "mast_m": float(r.mast),
        }
        sites.append(RadarSite(r.name, float(lat), float(lon), float(alt), float(r.coverage_radius), props))
    return tuple(sites)


def write_route(
    planned: PlannedRoute, fmt: str, path: str | Path, options: MissionOptions | None = None
) -> Path:
    """Write ``planned`` as ``fmt`` (one of :data:`FORMATS`) to ``path``; returns the path."""
    if fmt == "waypoints":
        return write_waypoints(planned.route, path, options)
    if fmt == "plan":
        return write_plan(planned.route, path, options)
    if fmt == "kml":
        return write_kml(planned.route, path, planned.radars)
    if fmt == "geojson":
        return write_geojson(planned.route, path, planned.radars)
    raise ValueError(f"unknown export format {fmt!r}; expected one of {FORMATS}")
