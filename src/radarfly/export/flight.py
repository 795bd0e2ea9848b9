"""Geographic outputs of a flown mission (``radarfly fly`` on a scenario with ``[geo]``).

* :func:`geo_log_columns`: ``lat_deg``, ``lon_deg``, ``alt_amsl_m`` of every logged position (WGS84, the
  altitude above mean sea level), added to ``log.csv`` / ``log.parquet`` beside the local ``pos_*``
  columns; ``{}`` for a scenario without ``[geo]``, whose log is unchanged. ``FlightLog.load`` ignores them
  (they are derived from ``pos_*``).
* :func:`mission_geojson` / :func:`write_mission_geojson`: ``mission.geojson`` (RFC 7946, for QGIS): the
  flown track as the route ``LineString`` (``kind: "route"``, thinned to one point per
  :data:`TRACK_SPACING_M` of travel, ends kept), the planner's waypoints as a ``LineString`` with
  ``kind: "plan"``, and each radar as a ``Point`` with its coverage ``Polygon``
  (:func:`radarfly.export.geojson_dict`).
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import TYPE_CHECKING, Any, Protocol

import numpy as np
from numpy.typing import NDArray

from radarfly.export.geojson import geojson_dict
from radarfly.export.planned import radar_sites, require_geo
from radarfly.export.route import Route

if TYPE_CHECKING:
    from radarfly.interfaces import TrajectoryLike
    from radarfly.planning import Plan
    from radarfly.scenario import Scenario
    from radarfly.sim.flightlog import FlightResult
    from radarfly.world import World

#: Least travel between two points of the track written to mission.geojson, m.
TRACK_SPACING_M = 1.0
#: The log's geographic column names.
GEO_COLUMNS = ("lat_deg", "lon_deg", "alt_amsl_m")


class FlownMission(Protocol):
    """What :func:`mission_geojson` reads of a flown mission (:class:`radarfly.report.mission.Mission`)."""

    @property
    def scenario(self) -> Scenario:
        """The scenario flown (with ``[geo]``)."""
        ...

    @property
    def world(self) -> World:
        """Its world (the radars drawn)."""
        ...

    @property
    def plan(self) -> Plan:
        """The plan (its waypoints drawn)."""
        ...

    @property
    def trajectory(self) -> TrajectoryLike:
        """The reference flown."""
        ...

    @property
    def result(self) -> FlightResult:
        """The flight (its logged track)."""
        ...

    @property
    def controller(self) -> str:
        """The controller's registered name."""
        ...


def geo_log_columns(scn: Scenario, pos: NDArray[np.float64]) -> dict[str, NDArray[np.float64]]:
    """The geographic columns of positions ``pos`` (n, 3) of a flight of ``scn`` ({} without [geo])."""
    if scn.geo is None:
        return {}
    lat, lon, alt = scn.geo.frame().to_geodetic(np.asarray(pos, dtype=float).reshape(-1, 3))
    return dict(zip(GEO_COLUMNS, (lat, lon, alt), strict=True))


def _thinned(pos: NDArray[np.float64], spacing: float) -> NDArray[np.int64]:
    """Indices of ``pos`` keeping a point once the track has moved ``spacing`` from the last kept one."""
    finite = np.flatnonzero(np.all(np.isfinite(pos), axis=1))
    keep = [int(finite[0])] if finite.size else []
    for i in finite[1:]:
        if float(np.linalg.norm(pos[i] - pos[keep[-1]])) >= spacing:
            keep.append(int(i))
    last = int(finite[-1]) if finite.size else -1
    if finite.size and keep[-1] != last and float(np.linalg.norm(pos[last] - pos[keep[-1]])) > 0.0:
        keep.append(last)
    return np.asarray(keep, dtype=np.int64)


def mission_geojson(mission: FlownMission) -> dict[str, Any]:
    """The FeatureCollection of a flown geographic mission (module docstring)."""
    scn = mission.scenario
    frame = require_geo(scn)
    log = mission.result.log
    pos = np.asarray(log.pos, dtype=float)
    t = np.asarray(log.t, dtype=float)
    idx = _thinned(pos, TRACK_SPACING_M)
    if idx.size < 2:  # a flight cut at its start: the planned start and goal stand in for the track
        pos = np.asarray(mission.plan.waypoints, dtype=float)[[0, -1]]
        t = np.array([0.0, float(mission.trajectory.duration)])
        idx = np.array([0, 1])
    lat, lon, alt = frame.to_geodetic(pos[idx])
    # each leg's mean ground speed over the track; the last entry of a route's speeds is not a leg
    speed = np.append(np.linalg.norm(np.diff(pos[idx], axis=0), axis=1) / np.diff(t[idx]), 0.0)
    track = Route.from_arrays(lat, lon, alt, speed, name=f"{scn.name}: flown by {mission.controller}")
    doc = geojson_dict(track, radar_sites(mission.world, frame))
    plat, plon, palt = frame.to_geodetic(np.asarray(mission.plan.waypoints, dtype=float))
    planned = [[float(a), float(b), float(c)] for a, b, c in zip(plon, plat, palt, strict=True)]
    doc["features"].insert(
        1,
        {
            "type": "Feature",
            "geometry": {"type": "LineString", "coordinates": planned},
            "properties": {"kind": "plan", "name": f"{scn.name}: planned waypoints"},
        },
    )
    return doc


def write_mission_geojson(mission: FlownMission, path: str | Path) -> Path:
    """Write :func:`mission_geojson` to ``path``; returns it."""
    out = Path(path)
    out.write_text(json.dumps(mission_geojson(mission), allow_nan=False) + "\n")
    return out
