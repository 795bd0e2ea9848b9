"""GeoJSON (RFC 7946) of a mission, for QGIS and web maps.

A FeatureCollection of:

* the route: a ``LineString`` of ``[lon, lat, alt]`` positions (RFC 7946 order: longitude first; the
  altitude AMSL in metres as the optional third element), ``properties`` ``kind`` "route", ``name`` and
  ``leg_speed_m_s`` (the planned speed of each leg), ``description`` (one line: the route's P(seen) and
  the limit) and its numbers ``p_seen``, ``p_seen_per_radar``, ``max_detection_probability`` (null: none);
* each radar: a ``Point`` ``[lon, lat, alt]`` at its antenna, ``properties`` ``kind`` "radar", ``name``,
  ``range_m``, ``antenna_alt_m`` and the radar's own extra properties;
* each radar's coverage footprint: a ``Polygon`` whose one ring is the closed, counter-clockwise circle
  of :func:`radarfly.export.route.coverage_ring` (radius ``range``, at the antenna's altitude),
  ``properties`` ``kind`` "coverage", ``name``, ``radius_m``.

RFC 7946 has no CRS member: coordinates are WGS84 longitude, latitude, and the altitude is written as
given (AMSL here; RFC 7946 says "height in meters above or below the WGS 84 reference ellipsoid", the
difference is the geoid undulation, see docs/geo.md).
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from radarfly.export.route import RadarSite, Route, coverage_ring


def geojson_dict(route: Route, radars: Sequence[RadarSite] = (), *, segments: int = 72) -> dict[str, Any]:
    """The FeatureCollection of ``route`` and ``radars`` (see the module docstring)."""
    line = [
        [float(lo), float(la), float(al)] for la, lo, al in zip(route.lat, route.lon, route.alt, strict=True)
    ]
    features: list[dict[str, Any]] = [
        {
            "type": "Feature",
            "geometry": {"type": "LineString", "coordinates": line},
            "properties": {
                "kind": "route",
                "name": route.name,
                "leg_speed_m_s": [float(v) for v in route.speed[:-1]],
                **({"description": route.description} if route.description else {}),
                **(route.risk or {}),
            },
        }
    ]
    for radar in radars:
        props: dict[str, Any] = dict(radar.properties)
        props.update(kind="radar", name=radar.name, range_m=radar.range_m, antenna_alt_m=radar.alt)
        features.append(
            {
                "type": "Feature",
                "geometry": {"type": "Point", "coordinates": [radar.lon, radar.lat, radar.alt]},
                "properties": props,
            }
        )
        lon, lat = coverage_ring(radar, segments)
        ring = [[float(a), float(b), radar.alt] for a, b in zip(lon, lat, strict=True)]
        features.append(
            {
                "type": "Feature",
                "geometry": {"type": "Polygon", "coordinates": [ring]},
                "properties": {"kind": "coverage", "name": radar.name, "radius_m": radar.range_m},
            }
        )
    return {"type": "FeatureCollection", "features": features}


def write_geojson(
    route: Route, path: str | Path, radars: Sequence[RadarSite] = (), *, segments: int = 72
) -> Path:
    """Write :func:`geojson_dict` to ``path`` (conventionally ``*.geojson``); returns the path."""
    out = Path(path)
    out.write_text(json.dumps(geojson_dict(route, radars, segments=segments), allow_nan=False) + "\n")
    return out
