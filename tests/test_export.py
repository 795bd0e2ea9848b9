"""radarfly.export: the mission text and .plan against their readers / documentation, the map formats,
and the straight-leg refinement against an independent re-check."""

from __future__ import annotations

import json
import math
import xml.etree.ElementTree as ET
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from radarfly.export import (
    LegRefinementError,
    MissionOptions,
    RadarSite,
    Route,
    douglas_peucker,
    format_waypoints,
    geojson_dict,
    leg_samples,
    mission_items,
    plan_dict,
    refine_legs,
    speed_changes,
    write_geojson,
    write_kml,
    write_plan,
    write_waypoints,
)
from radarfly.world.geo import GeoFrame

pyproj = pytest.importorskip("pyproj")

FRAME = GeoFrame(35.96, -83.92, 270.0)
LOCAL = np.array(
    [[0.0, 0.0, 3.0], [40.0, 10.0, 8.0], [90.0, 60.0, 12.5], [150.0, 70.0, 12.5], [210.0, 20.0, 6.0],
     [260.0, 0.0, 3.0]]
)  # fmt: skip
SPEEDS = np.array([3.0, 3.0, 5.0, 5.0, 2.0, 2.0])
#: legs 0, 2 and 4 start a new speed
CHANGES = [(0, 3.0), (2, 5.0), (4, 2.0)]


def _route(home: tuple[float, float, float] | None = None) -> Route:
    lat, lon, alt = FRAME.to_geodetic(LOCAL)
    return Route.from_arrays(lat, lon, alt, SPEEDS, home=home, name="ridge <test> & co")


def _radars() -> list[RadarSite]:
    lat, lon, alt = FRAME.to_geodetic(np.array([[120.0, -40.0, 15.0], [60.0, 150.0, 9.0]]))
    return [
        RadarSite("r&1", float(lat[0]), float(lon[0]), float(alt[0]), 60.0, {"pd_at_range": 0.5}),
        RadarSite("r<2>", float(lat[1]), float(lon[1]), float(alt[1]), 45.0),
    ]


# ---------------------------------------------------------------------------------------------- waypoints


def _expected_rows(route: Route, frame: int) -> list[tuple[int, int, tuple[float, ...]]]:
    """(command, frame, (p1..p4, lat, lon, alt)) of rows 1.., written out from the format's rules."""
    base = route.alt[0] if frame == 3 else 0.0
    rows = []
    changes = dict(CHANGES)
    for i in range(len(route)):
        rows.append((16, frame, (0.0, 0.0, 0.0, math.nan, route.lat[i], route.lon[i], route.alt[i] - base)))
        if i in changes:
            rows.append((178, 2, (1.0, changes[i], -1.0, 0.0, 0.0, 0.0, 0.0)))
    return rows


@pytest.mark.parametrize("frame", [3, 0])
def test_pymavlink_loads_every_item_of_the_mission_text(tmp_path: Path, frame: int) -> None:
    mavwp = pytest.importorskip("pymavlink.mavwp")
    route = _route()
    path = write_waypoints(route, tmp_path / "mission.waypoints", MissionOptions(frame=frame))
    lines = path.read_text().splitlines()
    assert lines[0] == "QGC WPL 110"
    assert all(line.count("\t") == 11 for line in lines[1:])  # twelve tab-separated fields
    loader = mavwp.MAVWPLoader()
    expected = _expected_rows(route, frame)
    assert loader.load(str(path)) == 1 + len(expected) == 1 + len(route) + len(CHANGES)
    home = loader.wp(0)
    assert (home.seq, home.current, home.frame, home.command) == (0, 1, 0, 16)
    assert (home.x, home.y) == pytest.approx((route.lat[0], route.lon[0]), abs=5e-10)  # 1e-9 degree
    assert home.z == pytest.approx(route.alt[0], abs=5e-5)
    for seq, (command, fr, params) in enumerate(expected, start=1):
        w = loader.wp(seq)
        assert (w.seq, w.current, w.frame, w.command, w.autocontinue) == (seq, 0, fr, command, 1)
        got = (w.param1, w.param2, w.param3, w.param4, w.x, w.y, w.z)
        # written to 0.1 mm: 5e-5 m for params 1-4 and the altitude, 5e-10 degree for lat and lon
        for g, e, tol in zip(got, params, (5e-5,) * 4 + (5e-10, 5e-10, 5e-5), strict=True):
            assert (math.isnan(g) and math.isnan(e)) or g == pytest.approx(e, abs=tol)
    # the NAV items' positions back in the local frame: the route to a millimetre
    nav = [loader.wp(i) for i in range(1, loader.count()) if loader.wp(i).command == 16]
    alt0 = route.alt[0] if frame == 3 else 0.0
    back = FRAME.to_local([w.x for w in nav], [w.y for w in nav], [w.z + alt0 for w in nav])
    assert np.max(np.abs(back - LOCAL)) < 2e-4  # written to 0.1 mm


def test_home_may_differ_from_the_start_and_relative_altitudes_follow_it() -> None:
    lat, lon, alt = FRAME.to_geodetic(np.array([0.0, 0.0, 0.0]))
    route = _route(home=(float(lat), float(lon), float(alt)))
    rows = [line.split("\t") for line in format_waypoints(route).splitlines()[1:]]
    assert float(rows[0][10]) == pytest.approx(float(alt))
    assert float(rows[1][10]) == pytest.approx(route.alt[0] - float(alt))  # the start is 3 m above home


def test_speed_changes_track_the_last_commanded_speed() -> None:
    assert speed_changes(SPEEDS) == CHANGES
    assert speed_changes([3.0, 3.02, 3.04, 3.08, 5.0, 5.0]) == [(0, 3.0), (3, 3.08), (4, 5.0)]
    assert speed_changes([2.0, 2.0]) == [(0, 2.0)]  # the last entry is not a leg


def test_route_rejects_bad_input() -> None:
    with pytest.raises(ValueError, match="at least 2"):
        Route.from_arrays([1.0], [2.0], [3.0], 1.0)
    with pytest.raises(ValueError, match="speed"):
        Route.from_arrays([1.0, 1.1], [2.0, 2.0], [3.0, 3.0], [0.0, 1.0])
    with pytest.raises(ValueError, match="alt"):
        Route.from_arrays([1.0, 1.1], [2.0, 2.0], [3.0], 1.0)
    with pytest.raises(ValueError, match="frame"):
        MissionOptions(frame=10)
    with pytest.raises(ValueError, match="acceptance"):
        MissionOptions(acceptance_radius_m=-1.0)
    assert mission_items(_route()) == mission_items(_route(), MissionOptions(frame=3))


# ---------------------------------------------------------------------------------------------- .plan

#: The fields QGroundControl's "Plan File Format" documentation requires, with their JSON types.
PLAN_TOP = {"fileType": str, "version": int, "groundStation": str, "mission": dict}
PLAN_MISSION = {
    "version": int,
    "firmwareType": int,
    "vehicleType": int,
    "cruiseSpeed": (int, float),
    "hoverSpeed": (int, float),
    "items": list,
    "plannedHomePosition": list,
}
PLAN_SIMPLE_ITEM = {
    "type": str,
    "autoContinue": bool,
    "command": int,
    "doJumpId": int,
    "frame": int,
    "params": list,
}


def check_plan(plan: dict[str, Any]) -> None:
    """Assert ``plan`` has every field the format documentation requires, each of its type and value."""

    def fields(obj: dict[str, Any], spec: dict[str, Any], where: str) -> None:
        for key, kind in spec.items():
            assert key in obj, f"{where} lacks {key}"
            assert isinstance(obj[key], kind), f"{where}.{key} is {type(obj[key]).__name__}"
            assert not (kind is int and isinstance(obj[key], bool)), f"{where}.{key} is a bool"

    fields(plan, PLAN_TOP, "plan")
    assert plan["fileType"] == "Plan" and plan["version"] == 1
    mission = plan["mission"]
    fields(mission, PLAN_MISSION, "mission")
    assert mission["version"] == 2
    home = mission["plannedHomePosition"]
    assert len(home) == 3 and all(isinstance(v, (int, float)) for v in home)
    assert len(mission["items"]) >= 1  # "it must contain at least one mission item"
    for n, item in enumerate(mission["items"]):
        fields(item, PLAN_SIMPLE_ITEM, f"items[{n}]")
        assert item["type"] == "SimpleItem"
        assert len(item["params"]) == 7
        assert all(p is None or (isinstance(p, (int, float)) and math.isfinite(p)) for p in item["params"])
    # the optional sections, when present, in their documented shape
    if "geoFence" in plan:
        fence = plan["geoFence"]
        assert isinstance(fence["circles"], list) and isinstance(fence["polygons"], list)
        assert fence["version"] == 2
    if "rallyPoints" in plan:
        assert isinstance(plan["rallyPoints"]["points"], list) and plan["rallyPoints"]["version"] == 2


@pytest.mark.parametrize("frame", [3, 0])
def test_plan_file_has_every_documented_field(tmp_path: Path, frame: int) -> None:
    route = _route()
    path = write_plan(route, tmp_path / "mission.plan", MissionOptions(frame=frame, firmware="ardupilot"))

    def no_constants(name: str) -> None:
        raise AssertionError(f"the plan holds {name}, which is not JSON")

    plan = json.loads(path.read_text(), parse_constant=no_constants)
    check_plan(plan)
    mission = plan["mission"]
    assert mission["firmwareType"] == 3 and mission["vehicleType"] == 2
    assert mission["hoverSpeed"] == mission["cruiseSpeed"] == 3.0
    assert mission["globalPlanAltitudeMode"] == {3: 1, 0: 2}[frame]
    assert mission["plannedHomePosition"] == [route.lat[0], route.lon[0], route.alt[0]]
    assert plan["geoFence"] == {"circles": [], "polygons": [], "version": 2}
    assert plan["rallyPoints"] == {"points": [], "version": 2}
    # the items are the mission text's rows 1.. (same commands, frames, params; NaN as null)
    expected = _expected_rows(route, frame)
    items = mission["items"]
    assert [it["doJumpId"] for it in items] == list(range(1, len(expected) + 1))
    for item, (command, fr, params) in zip(items, expected, strict=True):
        assert (item["command"], item["frame"], item["autoContinue"]) == (command, fr, True)
        for got, exp in zip(item["params"], params, strict=True):
            assert (got is None and math.isnan(exp)) or got == pytest.approx(exp, abs=1e-9)
        if command == 16:
            assert item["Altitude"] == item["params"][6] and item["AltitudeMode"] == {3: 1, 0: 2}[fr]


def test_plan_rejects_an_unknown_firmware() -> None:
    with pytest.raises(ValueError, match="firmware"):
        plan_dict(_route(), MissionOptions(firmware="betaflight"))


# ---------------------------------------------------------------------------------------------- maps


def _signed_area(lon: np.ndarray, lat: np.ndarray) -> float:
    """Shoelace area in lon/lat (> 0: counter-clockwise)."""
    return 0.5 * float(np.sum(lon[:-1] * lat[1:] - lon[1:] * lat[:-1]))


def test_geojson_route_and_coverage_rings(tmp_path: Path) -> None:
    route, radars = _route(), _radars()
    data = json.loads(write_geojson(route, tmp_path / "m.geojson", radars).read_text())
    assert data["type"] == "FeatureCollection"
    features = data["features"]
    assert [f["properties"]["kind"] for f in features] == ["route", "radar", "coverage", "radar", "coverage"]
    line = features[0]["geometry"]
    assert line["type"] == "LineString"
    coords = np.array(line["coordinates"])
    assert coords.shape == (len(route), 3)  # [lon, lat, alt]: longitude first
    assert np.array_equal(coords[:, 0], route.lon) and np.array_equal(coords[:, 1], route.lat)
    assert np.array_equal(coords[:, 2], route.alt)
    assert features[0]["properties"]["leg_speed_m_s"] == list(SPEEDS[:-1])
    geod = pyproj.Geod(ellps="WGS84")
    for radar, point, cover in zip(radars, features[1::2], features[2::2], strict=True):
        assert point["geometry"] == {"type": "Point", "coordinates": [radar.lon, radar.lat, radar.alt]}
        assert point["properties"]["name"] == radar.name and point["properties"]["range_m"] == radar.range_m
        assert cover["geometry"]["type"] == "Polygon"
        ring = np.array(cover["geometry"]["coordinates"][0])
        assert len(cover["geometry"]["coordinates"]) == 1 and ring.shape[1] == 3
        assert np.array_equal(ring[0], ring[-1])  # closed
        assert _signed_area(ring[:, 0], ring[:, 1]) > 0.0  # counter-clockwise (RFC 7946 exterior ring)
        n = len(ring)
        _, _, dist = geod.inv(np.full(n, radar.lon), np.full(n, radar.lat), ring[:, 0], ring[:, 1])
        assert np.allclose(dist, radar.range_m, atol=1e-3)  # the footprint's radius is the range
        assert np.all(ring[:, 2] == radar.alt)
    assert features[1]["properties"]["pd_at_range"] == 0.5


def test_kml_parses_and_holds_the_route(tmp_path: Path) -> None:
    route, radars = _route(), _radars()
    root = ET.parse(write_kml(route, tmp_path / "m.kml", radars)).getroot()
    ns = {"k": "http://www.opengis.net/kml/2.2"}
    assert root.tag == "{http://www.opengis.net/kml/2.2}kml"
    marks = root.findall("k:Document/k:Placemark", ns)
    assert len(marks) == 1 + 2 * len(radars)
    assert marks[0].findtext("k:name", namespaces=ns) == route.name  # escaped and read back
    line = marks[0].find("k:LineString", ns)
    assert line is not None and line.findtext("k:altitudeMode", namespaces=ns) == "absolute"
    text = line.findtext("k:coordinates", namespaces=ns) or ""
    coords = np.array([[float(v) for v in t.split(",")] for t in text.split()])
    assert np.array_equal(coords, np.stack([route.lon, route.lat, route.alt], axis=-1))
    for radar, point_mark, cover in zip(radars, marks[1::2], marks[2::2], strict=True):
        assert point_mark.findtext("k:name", namespaces=ns) == radar.name
        point = point_mark.findtext("k:Point/k:coordinates", namespaces=ns) or ""
        assert [float(v) for v in point.split(",")] == [radar.lon, radar.lat, radar.alt]
        ring_text = cover.findtext("k:Polygon/k:outerBoundaryIs/k:LinearRing/k:coordinates", namespaces=ns)
        ring = np.array([[float(v) for v in t.split(",")] for t in (ring_text or "").split()])
        assert np.array_equal(ring[0], ring[-1]) and _signed_area(ring[:, 0], ring[:, 1]) > 0.0
        assert cover.findtext("k:Polygon/k:altitudeMode", namespaces=ns) == "absolute"


def test_geojson_without_radars_is_the_route_alone() -> None:
    data = geojson_dict(_route())
    assert len(data["features"]) == 1


# ---------------------------------------------------------------------------------------------- legs

DISC_R = 20.0  # the forbidden disc (a vertical cylinder of radius 20 m around the z axis)
MARGIN = 1.0  # = max_spacing / 2: a 2 m sampling then guarantees the whole leg


def _valid_with_margin(points: np.ndarray) -> np.ndarray:
    return np.hypot(points[:, 0], points[:, 1]) >= DISC_R + MARGIN


def _around_the_disc(step: float = 0.25) -> np.ndarray:
    """A smooth dense path from (-60, 0) to (60, 0) bowing around the disc (closest 23 m), rising."""
    t = np.linspace(0.0, 1.0, int(130 / step))
    x = -60.0 + 120.0 * t
    y = 23.0 * np.sin(np.pi * t) ** 0.35
    y = np.maximum(y, np.sqrt(np.maximum((DISC_R + 3.0) ** 2 - x * x, 0.0)))
    z = 5.0 + 10.0 * t
    return np.stack([x, y, z], axis=-1)


def _independent_check(points: np.ndarray, indices: np.ndarray) -> tuple[int, float]:
    """(points inside the bare disc at 1 m resampling, least exact distance of a leg from the centre)."""
    bad, least = 0, math.inf
    for i, j in zip(indices[:-1], indices[1:], strict=True):
        a, b = points[i, :2], points[j, :2]
        n = max(1, math.ceil(float(np.linalg.norm(b - a)) / 1.0))
        s = a + np.linspace(0.0, 1.0, n + 1)[:, None] * (b - a)
        bad += int(np.sum(np.hypot(s[:, 0], s[:, 1]) < DISC_R))
        ab = b - a
        t = float(np.clip(-a @ ab / (ab @ ab), 0.0, 1.0))
        least = min(least, float(np.linalg.norm(a + t * ab)))
    return bad, least


@pytest.mark.parametrize("tolerance", [0.5, 100.0])
def test_refined_legs_are_valid_when_resampled_at_1_m(tolerance: float) -> None:
    path = _around_the_disc()
    assert _valid_with_margin(path).all()  # the dense path is valid
    indices = refine_legs(path, _valid_with_margin, max_spacing=2.0, tolerance=tolerance)
    assert indices[0] == 0 and indices[-1] == len(path) - 1 and np.all(np.diff(indices) > 0)
    bad, least = _independent_check(path, indices)
    assert bad == 0 and least >= DISC_R
    assert len(indices) < len(path) / 10  # a simplification, not the dense path
    # the refinement mattered: the simplification alone cuts through the disc (tolerance 100: start-end)
    start = douglas_peucker(path, tolerance)
    assert _independent_check(path, start)[0] > 0 or tolerance < 1.0


def test_refinement_is_deterministic_and_batches_its_checks() -> None:
    path = _around_the_disc()
    calls: list[int] = []

    def counted(points: np.ndarray) -> np.ndarray:
        calls.append(len(points))
        return _valid_with_margin(points)

    first = refine_legs(path, counted, tolerance=100.0)
    n_calls = len(calls)
    second = refine_legs(path.copy(), counted, tolerance=100.0)
    assert np.array_equal(first, second) and len(calls) == 2 * n_calls
    assert calls[:n_calls] == calls[n_calls:]
    assert n_calls < len(first)  # one call per round, not per leg


def test_a_path_through_the_forbidden_disc_is_reported() -> None:
    x = np.linspace(-60.0, 60.0, 200)
    path = np.stack([x, np.zeros_like(x), np.full_like(x, 5.0)], axis=-1)
    with pytest.raises(LegRefinementError, match="invalid between"):
        refine_legs(path, _valid_with_margin)


def test_time_aware_validity_sees_each_sample_at_its_interpolated_time() -> None:
    x = np.linspace(-60.0, 60.0, 241)
    path = np.stack([x, np.zeros_like(x), np.full_like(x, 5.0)], axis=-1)
    times = (x + 60.0) / 2.0  # 2 m/s: the centre is crossed at t = 30 s
    seen: list[tuple[np.ndarray, np.ndarray]] = []

    def disc_from(t_on: float):
        def valid(points: np.ndarray, t: np.ndarray) -> np.ndarray:
            seen.append((points.copy(), t.copy()))
            return (t < t_on) | _valid_with_margin(points)

        return valid

    # the disc (with its margin, x in [-21, 21], passed at t <= 40.5 s) comes on after the crossing
    assert np.array_equal(refine_legs(path, disc_from(45.0), times=times, tolerance=100.0), [0, 240])
    points, t = seen[0]
    assert np.allclose(t, (points[:, 0] + 60.0) / 2.0)  # each sample at its own time on the leg
    # on before the crossing: the path itself crosses it
    with pytest.raises(LegRefinementError):
        refine_legs(path, disc_from(20.0), times=times)
    with pytest.raises(ValueError, match="times"):
        refine_legs(path, disc_from(20.0), times=times[:-1])


def test_leg_samples_and_douglas_peucker_closed_forms() -> None:
    s = leg_samples([0.0, 0.0, 0.0], [10.0, 0.0, 0.0], 2.0)
    assert np.allclose(s[:, 0], [0.0, 2.0, 4.0, 6.0, 8.0, 10.0], atol=1e-12) and s[-1, 0] == 10.0
    s = leg_samples([0.0, 0.0, 0.0], [3.0, 4.0, 0.0], 2.0)  # 5 m: 3 steps of 5/3
    assert len(s) == 4 and np.allclose(np.diff(s, axis=0), [1.0, 4.0 / 3.0, 0.0])
    path = _around_the_disc()
    tol = 0.5
    keep = douglas_peucker(path, tol)
    for i, j in zip(keep[:-1], keep[1:], strict=True):
        a, b = path[i], path[j]
        ab = b - a
        p = path[i + 1 : j]
        t = np.clip((p - a) @ ab / (ab @ ab), 0.0, 1.0)
        assert np.all(np.linalg.norm(p - (a + t[:, None] * ab), axis=1) <= tol + 1e-12)
    line = np.stack([np.linspace(0, 10, 11)] * 3, axis=-1)
    assert np.array_equal(douglas_peucker(line, 0.0), [0, 10])


def test_export_end_to_end_legs_stay_valid_in_the_file(tmp_path: Path) -> None:
    """Refined local waypoints -> the globe -> the mission text -> back: the legs are still valid."""
    mavwp = pytest.importorskip("pymavlink.mavwp")
    path = _around_the_disc()
    indices = refine_legs(path, _valid_with_margin)
    lat, lon, alt = FRAME.to_geodetic(path[indices])
    route = Route.from_arrays(lat, lon, alt, 4.0)
    loader = mavwp.MAVWPLoader()
    loader.load(str(write_waypoints(route, tmp_path / "m.waypoints", MissionOptions(frame=0))))
    nav = [loader.wp(i) for i in range(1, loader.count()) if loader.wp(i).command == 16]
    back = FRAME.to_local([w.x for w in nav], [w.y for w in nav], [w.z for w in nav])
    bad, least = _independent_check(back, np.arange(len(back)))
    assert len(nav) == len(indices) and bad == 0 and least >= DISC_R
