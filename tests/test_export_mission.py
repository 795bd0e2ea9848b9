"""radarfly export on bundled worlds placed on the globe: every straight leg of the exported file, read back
by pymavlink and converted to local metres by the closed-form ENU chain (not pyproj), re-sampled every 1 m:
no detected point, the clearance kept, inside the bounds."""

from __future__ import annotations

import json
import math
import tomllib
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from radarfly.cli import main
from radarfly.geo import geodetic_to_enu_closed_form
from radarfly.pipeline import prepare_mission
from radarfly.scenario import Scenario

pytest.importorskip("pyproj")
mavwp = pytest.importorskip("pymavlink.mavwp")

ROOT = Path(__file__).resolve().parents[1]
# small planner budgets (the legs, not the plan's quality, are under test) that still cover the set-up
# of the line-of-sight tables (~0.7 s for ridge's five radars on this loaded machine)
BUDGET_S = 1.0
BUDGETS = {"ridge": BUDGET_S, "jacksboro": 1.2, "shadow": BUDGET_S}

#: where each world is placed: ridge at DESIGN.md's Knoxville origin; jacksboro at the south-west cell of
#: its crop from the npz's own metadata (lon -84.41375 + 32/1200, lat 36.73292 - 183/1200) at the crop's
#: lowest cell (369 m: subtract_min puts it at z = 0); shadow in the southern hemisphere, near Sydney
PLACES = {
    "ridge": (35.96, -83.92, 270.0),
    "jacksboro": (36.58042, -84.38708, 369.0),
    "shadow": (-33.87, 151.21, 50.0),
}


def _placed(name: str) -> Scenario:
    path = ROOT / "scenarios" / f"{name}.toml"
    data = tomllib.loads(path.read_text())
    data["geo"] = {"origin": list(PLACES[name])}
    return Scenario.from_dict(data, base_dir=path.parent)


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

    scn = _placed(name)
    prep = prepare_mission(scn, seed=0, time_budget_s=BUDGETS[name])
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
    assert doc["fileType"] == "Plan" and doc["mission"]["items"][0]["command"] == 16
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
    geo = ROOT / "scenarios" / "ridge_geo.toml"
    out = tmp_path / "m.waypoints"
    args = ["export", str(geo), "--out", str(out), "--seed", "0", "--budget", str(BUDGET_S)]
    assert main([*args, "--format", "waypoints"]) == 0
    scn = Scenario.from_dict(tomllib.loads(geo.read_text()))
    assert scn.geo is not None
    local, _ = _read_back(out, scn.geo.origin)
    from radarfly.world import World

    _recheck(scn, World.from_scenario(scn), local)
    capsys.readouterr()
    plain = ROOT / "scenarios" / "ridge.toml"
    assert main(["export", str(plain), "--format", "kml", "--out", str(tmp_path / "x.kml")]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "[geo]" in err and "geo" in err.split(":")[2]
    assert not (tmp_path / "x.kml").exists()
