"""Mission export: a route on the globe to autopilot and GIS formats, and the straight-leg refinement.

Independent of the planner: the writers take a :class:`Route` (lat, lon, alt AMSL, leg speeds) and
:class:`RadarSite` descriptions; :func:`refine_legs` takes a dense local path and a validity test.

* :func:`write_waypoints` / :func:`format_waypoints`: MAVLink mission text ``QGC WPL 110``;
* :func:`write_plan` / :func:`plan_dict`: QGroundControl ``.plan`` JSON;
* :func:`write_kml` / :func:`kml_tree`: KML for Google Earth;
* :func:`write_geojson` / :func:`geojson_dict`: GeoJSON (RFC 7946) for QGIS.

docs/geo.md describes the formats' fields and conventions.
"""

from radarfly.export.geojson import geojson_dict, write_geojson
from radarfly.export.kml import kml_tree, write_kml
from radarfly.export.legs import LegRefinementError, douglas_peucker, leg_samples, refine_legs
from radarfly.export.plan import plan_dict, write_plan
from radarfly.export.route import (
    MissionItem,
    MissionOptions,
    RadarSite,
    Route,
    coverage_ring,
    mission_items,
    speed_changes,
)
from radarfly.export.waypoints import format_waypoints, write_waypoints

__all__ = [
    "LegRefinementError",
    "MissionItem",
    "MissionOptions",
    "RadarSite",
    "Route",
    "coverage_ring",
    "douglas_peucker",
    "format_waypoints",
    "geojson_dict",
    "kml_tree",
    "leg_samples",
    "mission_items",
    "plan_dict",
    "refine_legs",
    "speed_changes",
    "write_geojson",
    "write_kml",
    "write_plan",
    "write_waypoints",
]
