"""KML 2.2 of a mission, for Google Earth.

One ``Document`` holding:

* the route: a ``Placemark`` with a ``LineString`` in ``altitudeMode`` ``absolute`` (altitude AMSL), its
  ``coordinates`` the ``lon,lat,alt`` tuples of the waypoints separated by spaces (KML's order), its
  ``description`` the route's P(seen), per radar, and ``mission.max_detection_probability``;
* each radar: a ``Placemark`` with a ``Point`` (``absolute``) at the antenna, its range in the
  ``description``;
* each radar's coverage: a ``Placemark`` with a ``Polygon`` (``absolute``) whose ``outerBoundaryIs``
  ``LinearRing`` is the closed, counter-clockwise circle of :func:`radarfly.export.route.coverage_ring`:
  radius ``range``, drawn at the antenna's altitude (the widest horizontal section of the coverage, not
  the ground footprint; terrain masking is not drawn).
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from collections.abc import Iterable, Sequence
from pathlib import Path

from radarfly.export.route import RadarSite, Route, coverage_ring

#: The KML 2.2 namespace.
KML_NS = "http://www.opengis.net/kml/2.2"


def _coordinates(lon: Iterable[float], lat: Iterable[float], alt: Iterable[float]) -> str:
    return " ".join(f"{float(a)!r},{float(b)!r},{float(c)!r}" for a, b, c in zip(lon, lat, alt, strict=True))


def _sub(parent: ET.Element, tag: str, text: str | None = None) -> ET.Element:
    element = ET.SubElement(parent, tag)
    if text is not None:
        element.text = text
    return element


def _style(doc: ET.Element, sid: str, line: str, width: str, poly: str | None) -> None:
    style = _sub(doc, "Style")
    style.set("id", sid)
    line_style = _sub(style, "LineStyle")
    _sub(line_style, "color", line)
    _sub(line_style, "width", width)
    if poly is not None:
        _sub(_sub(style, "PolyStyle"), "color", poly)


def kml_tree(route: Route, radars: Sequence[RadarSite] = (), *, segments: int = 72) -> ET.ElementTree:
    """The KML document of ``route`` and ``radars`` as an ElementTree (see the module docstring)."""
    root = ET.Element("kml", xmlns=KML_NS)
    doc = _sub(root, "Document")
    _sub(doc, "name", route.name)
    # KML colours are aabbggrr
    _style(doc, "route", "ff0000ff", "3", None)
    _style(doc, "coverage", "ff00a5ff", "1", "4000a5ff")
    mark = _sub(doc, "Placemark")
    _sub(mark, "name", route.name)
    if route.description:
        _sub(mark, "description", route.description)
    _sub(mark, "styleUrl", "#route")
    line = _sub(mark, "LineString")
    _sub(line, "altitudeMode", "absolute")
    _sub(line, "coordinates", _coordinates(route.lon, route.lat, route.alt))
    for radar in radars:
        point_mark = _sub(doc, "Placemark")
        _sub(point_mark, "name", radar.name)
        _sub(point_mark, "description", f"radar, range {radar.range_m:g} m, antenna at {radar.alt:g} m AMSL")
        point = _sub(point_mark, "Point")
        _sub(point, "altitudeMode", "absolute")
        _sub(point, "coordinates", _coordinates([radar.lon], [radar.lat], [radar.alt]))
        cover = _sub(doc, "Placemark")
        _sub(cover, "name", f"{radar.name} coverage")
        _sub(cover, "styleUrl", "#coverage")
        polygon = _sub(cover, "Polygon")
        _sub(polygon, "altitudeMode", "absolute")
        ring = _sub(_sub(polygon, "outerBoundaryIs"), "LinearRing")
        lon, lat = coverage_ring(radar, segments)
        _sub(ring, "coordinates", _coordinates(lon, lat, [radar.alt] * len(lon)))
    return ET.ElementTree(root)


def write_kml(
    route: Route, path: str | Path, radars: Sequence[RadarSite] = (), *, segments: int = 72
) -> Path:
    """Write :func:`kml_tree` to ``path`` (conventionally ``*.kml``, UTF-8); returns the path."""
    out = Path(path)
    tree = kml_tree(route, radars, segments=segments)
    ET.indent(tree)
    tree.write(out, encoding="utf-8", xml_declaration=True)
    return out
