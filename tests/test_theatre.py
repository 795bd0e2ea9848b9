"""The theatre-scale bundled scenario (issue 15): its files, their script, and ``radarfly fly`` end to end.

The full theatre (20 km x 20 km, 60 radars) plans fast only with the fast line-of-sight tables of issue 15;
its times are measured in docs/planner.md ("The theatre"). Here ``radarfly fly`` runs end to end (plan,
flight, figures, report) on a 2.4 km window of the same DEM with the theatre's radar that stands in it,
so the test stays fast.
"""

from __future__ import annotations

import importlib.util
import json
import tomllib
from pathlib import Path
from typing import Any

import numpy as np
import pytest

import radarfly as rf
from radarfly.commands.cli import main
from radarfly.world import World

ROOT = Path(__file__).resolve().parents[1]
THEATRE = ROOT / "scenarios" / "theatre.toml"
DEM = ROOT / "scenarios" / "data" / "theatre_dem.npz"


def _script() -> Any:
    spec = importlib.util.spec_from_file_location("make_theatre", ROOT / "scripts" / "make_theatre.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_theatre_is_theatre_scale() -> None:
    scn = rf.load_scenario(THEATRE)
    b = scn.world.as_array()
    assert np.all(b[:2, 1] - b[:2, 0] >= 20_000.0)
    assert len(scn.radars) >= 50
    world = World.from_scenario(scn)
    grid = world.terrain.grid
    assert grid is not None
    z, cell, origin = grid
    assert z.shape == (501, 501) and cell == 40.0 and origin == (0.0, 0.0)  # the DEM spans the bounds
    assert 0.0 <= float(z.min()) and float(z.max()) <= scn.world.bounds[2][1] - 200.0
    assert DEM.stat().st_size < 2 * 2**20


def test_the_script_remakes_the_shipped_files() -> None:
    make = _script()
    with np.load(DEM) as data:
        shipped = data["elevation"]
        assert float(data["dx"]) == float(data["dy"]) == make.CELL_M
    np.testing.assert_array_equal(make.make_dem(15), shipped)  # seeded: the same bits
    scn = tomllib.loads(THEATRE.read_text())
    assert scn["radars"] == make.place_radars(15)
    assert THEATRE.read_text() == make.scenario_text(15, make.place_radars(15))


def window(x0: float, y0: float, size: float) -> dict[str, Any]:
    """The theatre cut to a ``size`` m square at (x0, y0) (cells of 40 m), with the radars standing in it."""
    data = tomllib.loads(THEATRE.read_text())
    n = int(size / 40.0)
    col, row_south = int(x0 / 40.0), 500 - int(y0 / 40.0)  # the file's row 0 is the north edge
    data["terrain"]["file"] = str(DEM)
    data["terrain"]["crop"] = [[row_south - n, row_south + 1], [col, col + n + 1]]
    data["terrain"]["subtract_min"] = False
    data["world"]["bounds"][0] = [0.0, size]
    data["world"]["bounds"][1] = [0.0, size]
    inside = []
    for r in data["radars"]:
        x, y = r["position"][0] - x0, r["position"][1] - y0
        if 0.0 <= x <= size and 0.0 <= y <= size:
            inside.append({**r, "position": [x, y]})
    data["radars"] = inside
    return data


def test_the_window_is_the_theatre_there() -> None:
    full = World.from_scenario(rf.load_scenario(THEATRE))
    part = World.from_scenario(rf.Scenario.from_dict(_small()))
    xy = np.random.default_rng(0).uniform(0.0, 2400.0, size=(200, 2))
    np.testing.assert_allclose(
        part.terrain.height(xy[:, 0], xy[:, 1]), full.terrain.height(xy[:, 0], xy[:, 1] + 3600.0), atol=1e-9
    )


def _small() -> dict[str, Any]:
    data = window(0.0, 3600.0, 2400.0)
    assert [r["name"] for r in data["radars"]] == ["R36"]
    data["mission"]["start"] = [1100.0, 1100.0, 40.0]
    data["mission"]["goal"] = [2100.0, 2100.0, 40.0]  # the straight line passes 345 m from R36: detour
    data["planner"]["time_budget_s"] = 2.5  # the cold table of R36 takes ~1 s here
    data["planner"]["step_size"] = 120.0
    data["trajectory"]["v_max"] = 20.0
    return data


def test_radarfly_fly_end_to_end_on_a_window(tmp_path: Path) -> None:
    # Plan, flight and report; the PNG figures (matplotlib, ~2 s each here) are left to the full theatre's
    # measured run (docs/planner.md), and the PID controller flies (the cheapest per step): a fast test.
    path = tmp_path / "theatre_window.toml"
    path.write_text(_toml(_small()))
    out = tmp_path / "out"
    code = main(["fly", str(path), "--controller", "pid", "--out", str(out), "--no-figures"])
    assert code == 0
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["reached_goal"] and metrics["detected_steps"] == 0
    page = (out / "report.html").read_text()
    assert "R36 coverage (visible)" in page  # one radar: its own mesh trace (<= MAX_MESH_TRACES)


def _toml(data: dict[str, Any]) -> str:
    def value(v: Any) -> str:
        if isinstance(v, str):
            return '"' + v + '"'
        if isinstance(v, bool):
            return "true" if v else "false"
        if isinstance(v, list):
            return "[" + ", ".join(value(x) for x in v) + "]"
        return repr(v)

    out = [f"{k} = {value(v)}" for k, v in data.items() if not isinstance(v, dict | list)]
    for k, v in data.items():
        if isinstance(v, dict):
            out += [f"[{k}]"] + [f"{kk} = {value(vv)}" for kk, vv in v.items()]
    for r in data["radars"]:
        out += ["[[radars]]"] + [f"{kk} = {value(vv)}" for kk, vv in r.items()]
    return "\n".join(out) + "\n"


@pytest.mark.parametrize("n", [1, 12, 60, 200])
def test_report_meshes_are_decimated(n: int) -> None:
    from radarfly.report.html import MAX_MESH_VERTICES, mesh_resolution

    n_az, n_el = mesh_resolution(n)
    assert (
        (n_az, n_el) == (48, 24) if n * 48 * 24 <= MAX_MESH_VERTICES else n * n_az * n_el <= MAX_MESH_VERTICES
    )
    assert n_az >= 12 and n_el >= 6
