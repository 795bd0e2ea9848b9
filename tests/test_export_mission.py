"""radarfly export on bundled worlds placed on the globe: every straight leg of the exported file, read back
by pymavlink and converted to local metres by the closed-form ENU chain (not pyproj), re-sampled every 1 m:
no detected point, the clearance kept, inside the bounds."""

from __future__ import annotations

import functools
import json
import math
import tomllib
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from radarfly.commands.cli import main
from radarfly.pipeline import prepare_mission
from radarfly.scenario import Scenario
from radarfly.world import World
from radarfly.world.geo import geodetic_to_enu_closed_form

from .test_export import check_plan

pytest.importorskip("pyproj")
mavwp = pytest.importorskip("pymavlink.mavwp")

ROOT = Path(__file__).resolve().parents[1]
#: the placed worlds' work budget (the legs, not the plan's quality, are under test): the same plan on any
#: machine, whatever its load
MAX_SAMPLES = 300

#: where each world is placed: ridge at DESIGN.md's Knoxville origin; shadow in the southern hemisphere,
#: near Sydney; jacksboro_geo is the bundled geographic Jacksboro (its real GeoTIFF reprojected, its own
#: [geo] origin, radars and endpoints given as latlon)
PLACES = {
    "ridge": (35.96, -83.92, 270.0),
    "jacksboro_geo": (36.58, -84.386666667, 369.0),
    "shadow": (-33.87, 151.21, 50.0),
}


def _placed(name: str) -> Scenario:
    path = ROOT / "scenarios" / f"{name}.toml"
    data = tomllib.loads(path.read_text())
    data.setdefault("geo", {"origin": list(PLACES[name])})
    assert tuple(data["geo"]["origin"]) == PLACES[name]
    data["planner"] = {**data.get("planner", {}), "max_samples": MAX_SAMPLES}
    return Scenario.from_dict(data, base_dir=path.parent)


@functools.cache
def _prepared(name: str) -> Any:
    """The mission of the placed world, planned once for the tests that share it."""
    scn = _placed(name)
    return prepare_mission(scn, seed=0, world=World.from_scenario(scn))


def _read_back(path: Path, origin: tuple[float, float, float]) -> tuple[np.ndarray, Any]:
    """The NAV_WAYPOINT positions of a mission text in local metres (closed form, N = 0), and the loader."""
    loader = mavwp.MAVWPLoader()
    n = loader.load(str(path))
    assert n == loader.count() == len(path.read_text().splitlines()) - 1  # every row returned
    home = loader.wp(0)
    nav = [loader.wp(i) for i in range(1, n) if loader.wp(i).command == 16]
    assert all(w.frame == 3 for w in nav)  # relative to home
    lat = np.array([w.x for w in nav])
    lon = np.array([w.y for w in nav])
    alt = np.array([w.z for w in nav]) + home.z
    local = geodetic_to_enu_closed_form(lat, lon, alt, origin[0], origin[1], origin[2])
    return local, loader


def _recheck(scn: Scenario, world: Any, local: np.ndarray) -> None:
    """Every leg at 1 m: never detected (mission margin), clearance kept, inside the bounds."""
    pts = []
    for a, b in zip(local[:-1], local[1:], strict=True):
        n = max(1, math.ceil(float(np.linalg.norm(b - a)) / 1.0))
        pts.append(a + np.linspace(0.0, 1.0, n + 1)[:, None] * (b - a))
    p = np.concatenate(pts)
    assert not world.detected(p, margin=scn.mission.margin).any()
    assert not world.detected(p).any()
    assert world.clearance(p).min() >= scn.mission.clearance
    bounds = scn.world.as_array()
    assert np.all(p >= bounds[:, 0]) and np.all(p <= bounds[:, 1])


@pytest.mark.parametrize("name", sorted(PLACES))
def test_every_exported_leg_passes_an_independent_recheck_at_1_m(name: str, tmp_path: Path) -> None:
    from radarfly.export.planned import planned_route, write_route

    prep = _prepared(name)
    scn = prep.scenario
    planned = planned_route(prep)
    path = write_route(planned, "waypoints", tmp_path / f"{name}.waypoints")
    local, loader = _read_back(path, PLACES[name])
    # the file holds the refined waypoints (to its 0.1 mm and 1e-9 degree rounding)
    assert np.max(np.abs(local - planned.local)) < 2e-3
    start, goal = scn.start_goal_absolute()
    assert np.linalg.norm(local[0] - start) < 0.05 and np.linalg.norm(local[-1] - goal) < 0.05
    _recheck(scn, prep.world, local)
    # home (row 0) is the ground under the start, at absolute altitude
    home = loader.wp(0)
    ground = geodetic_to_enu_closed_form(home.x, home.y, home.z, *PLACES[name])
    assert ground[:2] == pytest.approx(start[:2], abs=0.01)
    assert ground[2] == pytest.approx(float(prep.world.terrain.height(start[0], start[1])), abs=0.01)
    # a leg speed never exceeds the spline's limit, and the first leg gets its DO_CHANGE_SPEED
    speeds = [loader.wp(i).param2 for i in range(1, loader.count()) if loader.wp(i).command == 178]
    assert speeds and loader.wp(2).command == 178
    assert 0.0 < min(speeds) and max(speeds) <= scn.trajectory.v_max + 1e-6
    # the other formats of the same route
    doc = json.loads(write_route(planned, "plan", tmp_path / "m.plan").read_text())
    check_plan(doc)  # every field QGroundControl's plan-file documentation requires
    assert doc["mission"]["items"][0]["command"] == 16
    assert doc["mission"]["plannedHomePosition"] == pytest.approx([home.x, home.y, home.z], abs=1e-4)
    kinds = [
        f["properties"]["kind"]
        for f in json.loads(write_route(planned, "geojson", tmp_path / "m.geojson").read_text())["features"]
    ]
    assert kinds.count("radar") == kinds.count("coverage") == len(scn.radars) and kinds.count("route") == 1
    kml = write_route(planned, "kml", tmp_path / "m.kml").read_text()
    assert kml.count("<Placemark>") == 1 + 2 * len(scn.radars)


def test_the_export_command_writes_a_valid_mission_and_refuses_a_plain_scenario(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    geo = tmp_path / "ridge_geo.toml"  # the bundled file and its work budget
    geo.write_text((ROOT / "scenarios" / "ridge_geo.toml").read_text())
    out = tmp_path / "m.waypoints"
    args = ["export", str(geo), "--out", str(out), "--seed", "0"]
    assert main([*args, "--format", "waypoints"]) == 0
    scn = Scenario.from_dict(tomllib.loads(geo.read_text()))
    assert scn.geo is not None
    local, _ = _read_back(out, scn.geo.origin)
    _recheck(scn, World.from_scenario(scn), local)
    capsys.readouterr()
    plain = ROOT / "scenarios" / "ridge.toml"
    assert main(["export", str(plain), "--format", "kml", "--out", str(tmp_path / "x.kml")]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "[geo]" in err and "geo" in err.split(":")[2]
    assert not (tmp_path / "x.kml").exists()


def test_a_geographic_flight_logs_lat_lon_alt_and_writes_mission_geojson(tmp_path: Path) -> None:
    from radarfly.export.flight import geo_log_columns
    from radarfly.report.mission import fly_mission, write_outputs
    from radarfly.sim.flightlog import FlightLog

    prep = _prepared("ridge")
    scn = prep.scenario
    mission = fly_mission(
        prepare_mission(scn, 0, world=prep.world, plan=prep.plan, duration=3.0), "pid"
    )  # a short flight
    files = write_outputs(mission, tmp_path, figures=False, report=False)
    header = (tmp_path / "log.csv").read_text().splitlines()[1].split(",")
    assert header[-3:] == ["lat_deg", "lon_deg", "alt_amsl_m"]
    data = np.loadtxt(tmp_path / "log.csv", delimiter=",", skiprows=2, ndmin=2)
    col = {k: data[:, i] for i, k in enumerate(header)}
    back = geodetic_to_enu_closed_form(col["lat_deg"], col["lon_deg"], col["alt_amsl_m"], *PLACES["ridge"])
    pos = np.column_stack([col["pos_x"], col["pos_y"], col["pos_z"]])
    assert len(pos) > 100 and np.max(np.abs(back - pos)) < 0.01  # the closed form agrees to 1 cm
    # the log still loads, and equals the flight's own log
    loaded = FlightLog.load(files["log"])
    np.testing.assert_array_equal(loaded.pos, mission.result.log.pos)
    # mission.geojson: the flown track (thinned, on the logged positions), the plan, the radars
    doc = json.loads((tmp_path / "mission.geojson").read_text())
    kinds = [f["properties"]["kind"] for f in doc["features"]]
    assert kinds[:2] == ["route", "plan"] and kinds.count("radar") == kinds.count("coverage") == 5
    lon, lat, alt = np.array(doc["features"][0]["geometry"]["coordinates"]).T
    track = geodetic_to_enu_closed_form(lat, lon, alt, *PLACES["ridge"])
    dist = np.min(np.linalg.norm(track[:, None, :] - pos[None, :, :], axis=2), axis=1)
    assert np.max(dist) < 0.01 and np.linalg.norm(track[0] - pos[0]) < 0.01
    assert np.all(np.linalg.norm(np.diff(track, axis=0), axis=1)[:-1] >= 1.0 - 0.01)  # a point per metre
    plon, plat, palt = np.array(doc["features"][1]["geometry"]["coordinates"]).T
    planned = geodetic_to_enu_closed_form(plat, plon, palt, *PLACES["ridge"])
    assert np.max(np.abs(planned - np.asarray(mission.plan.waypoints))) < 0.01
    # a plain scenario's log gets no geographic columns
    plain = Scenario.from_dict(tomllib.loads((ROOT / "scenarios" / "ridge.toml").read_text()))
    assert geo_log_columns(plain, pos) == {}


@pytest.mark.parametrize("name", ["ridge", "jacksboro_geo"])  # shadow's plan is one straight leg
def test_legs_that_cut_through_coverage_are_refined_until_they_pass(name: str) -> None:
    from radarfly.export.legs import douglas_peucker
    from radarfly.export.planned import dense_path, planned_route

    prep = _prepared(name)
    # a Douglas-Peucker start of 300 m keeps almost nothing: its legs cut corners through coverage and
    # terrain, and the refinement must split them until every one passes
    path, _ = dense_path(prep.trajectory)
    start = douglas_peucker(path, 300.0)
    coarse = planned_route(prep, tolerance=300.0)
    assert len(coarse.route) > len(start)  # legs were split
    _recheck(prep.scenario, prep.world, coarse.local)
    # the waypoints are points of the planned spline, not new ones
    spline = prep.trajectory.positions(0.25)
    nearest = np.min(np.linalg.norm(coarse.local[:, None, :] - spline[None, :, :], axis=2), axis=1)
    assert np.max(nearest) < 0.5
