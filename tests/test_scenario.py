"""Scenario files: the bundled ones load, every kind of bad input is rejected naming its field."""

from __future__ import annotations

import copy
import subprocess
import sys
import tomllib
from pathlib import Path
from typing import Any

import numpy as np
import pytest

import radarfly as rf
from radarfly.scenario import Scenario

ROOT = Path(__file__).resolve().parents[1]
RIDGE = ROOT / "scenarios" / "ridge.toml"


def ridge_dict() -> dict[str, Any]:
    return tomllib.loads(RIDGE.read_text())


def test_ridge_is_the_design_world() -> None:
    scn = rf.load_scenario(RIDGE)
    assert scn.world.as_array().tolist() == [[0, 1000], [0, 1000], [0, 200]]
    assert [(h.x, h.y, h.height, h.sigma) for h in scn.terrain.hills] == [
        (300, 600, 120, 120),
        (650, 350, 100, 100),
        (700, 750, 80, 90),
    ]
    assert [(r.position[0], r.position[1], r.range) for r in scn.radars] == [
        (250, 250, 220),
        (500, 550, 250),
        (800, 200, 200),
        (450, 850, 180),
        (850, 650, 200),
    ]
    assert all(r.mast == 10 and r.pd_at_range == 0.9 and r.pfa == 1e-6 for r in scn.radars)
    assert scn.mission.start == (50, 50, 20) and scn.mission.goal == (950, 950, 20)
    assert scn.mission.clearance == 10 and scn.mission.margin == 10


@pytest.mark.parametrize("name", ["ridge", "open", "jacksboro"])
def test_bundled_scenarios_load(name: str) -> None:
    scn = rf.load_scenario(ROOT / "scenarios" / f"{name}.toml")
    start, goal = scn.start_goal_absolute()
    world = rf.World.from_scenario(scn)
    assert not world.detected(np.array([start, goal]), margin=scn.mission.margin).any()
    assert start[2] - world.terrain.height(start[0], start[1]) == pytest.approx(scn.mission.start[2])


def test_minimal_file_is_complete() -> None:
    d = ridge_dict()
    minimal = {k: d[k] for k in ("world", "terrain", "radars", "mission")}
    scn = Scenario.from_dict(minimal)
    assert scn.trajectory.v_max == 8.0 and scn.sim.integrator == "rk4" and scn.disturbance.is_nominal()


def _set(d: dict[str, Any], path: str, value: Any) -> dict[str, Any]:
    d = copy.deepcopy(d)
    keys = path.replace("]", "").replace("[", ".").split(".")
    node: Any = d
    for k in keys[:-1]:
        node = node[int(k)] if k.isdigit() else node.setdefault(k, {})
    last = keys[-1]
    if value is _DELETE:
        del node[last]
    elif last.isdigit():
        node[int(last)] = value
    else:
        node[last] = value
    return d


_DELETE = object()

BAD_CASES = [
    # (path to change, new value, field named in the error, words in the message)
    ("radars[2].range", -5.0, "radars[2].range", "greater than 0"),
    ("radars[2].range", float("nan"), "radars[2].range", "finite"),
    ("radars[1].range", 1e300, "radars[1].range", "less than or equal"),
    ("radars[0].range", "far", "radars[0].range", "number"),
    ("radars[0].pd_at_range", 1.5, "radars[0].pd_at_range", "less than 1"),
    ("radars[0].pfa", 0.0, "radars[0].pfa", "greater than 0"),
    ("radars[0].position", [1.0], "radars[0].position", "too few values"),
    ("radars[0].colour", "red", "radars[0].colour", "unknown key"),
    ("radars", [], "radars", "at least 1"),
    ("mission.start", _DELETE, "mission.start", "required"),
    ("mission.margin", -1.0, "mission.margin", "greater than or equal"),
    ("world.bounds", [[0, 1000], [1000, 0], [0, 200]], "world.bounds", "min < max"),
    ("terrain.kind", "mountains", "terrain.kind", "flat"),
    ("terrain.hills[0].sigma", 0.0, "terrain.hills[0].sigma", "greater than 0"),
    ("planner.exposure_weight", -1.0, "planner.exposure_weight", ""),
    ("trajectory.v_max", 0.0, "trajectory.v_max", "greater than 0"),
    ("vehicle.mass", "heavy", "vehicle.mass", "number"),
    ("disturbance.wind", [3.0, 0.0, 0.0], "disturbance", "drag"),
    ("sim.integrator", "rk45", "sim.integrator", "rk4"),
    ("seed", -1, "seed", "greater than or equal"),
    ("unknown_section", {"a": 1}, "unknown_section", "unknown key"),
]


@pytest.mark.parametrize(
    ("path", "value", "field", "words"), BAD_CASES, ids=[c[0] + "=" + repr(c[1])[:12] for c in BAD_CASES]
)
def test_bad_values_name_their_field(path: str, value: Any, field: str, words: str) -> None:
    with pytest.raises(rf.ScenarioError) as info:
        Scenario.from_dict(_set(ridge_dict(), path, value))
    assert info.value.field == field, str(info.value)
    assert words.lower() in str(info.value).lower()
    assert isinstance(info.value, ValueError)


WORLD_CASES = [
    ("mission.start", [-10.0, 50.0, 20.0], "mission.start", "outside world.bounds"),
    ("mission.goal", [950.0, 950.0, 5.0], "mission.goal", "below mission.clearance"),
    ("mission.start", [250.0, 300.0, 20.0], "mission.start", "coverage"),
    ("mission.goal", [300.0, 600.0, 190.0], "mission.goal", "outside world.bounds z"),
]


@pytest.mark.parametrize(("path", "value", "field", "words"), WORLD_CASES)
def test_world_checks_name_their_field(path: str, value: Any, field: str, words: str) -> None:
    with pytest.raises(rf.ScenarioError) as info:
        Scenario.from_dict(_set(ridge_dict(), path, value))
    assert info.value.field == field
    assert words in str(info.value)


def test_missing_and_corrupt_dem(tmp_path: Path) -> None:
    d = ridge_dict()
    d["terrain"] = {"kind": "dem", "file": str(tmp_path / "nope.npz"), "cell_size": 5.0}
    with pytest.raises(rf.ScenarioError) as info:
        Scenario.from_dict(d)
    assert info.value.field.startswith("terrain")
    bad = tmp_path / "bad.npz"
    bad.write_bytes(b"this is not a zip file")
    d["terrain"]["file"] = str(bad)
    with pytest.raises(rf.ScenarioError) as info:
        Scenario.from_dict(d)
    assert info.value.field.startswith("terrain")


def test_file_errors(tmp_path: Path) -> None:
    with pytest.raises(rf.ScenarioError, match="not found"):
        rf.load_scenario(tmp_path / "absent.toml")
    bad = tmp_path / "syntax.toml"
    bad.write_text("[world\nbounds = 1")
    with pytest.raises(rf.ScenarioError, match="not valid TOML"):
        rf.load_scenario(bad)


def test_cli_check_bad_file_one_line_exit_2(tmp_path: Path) -> None:
    bad = tmp_path / "bad.toml"
    d = RIDGE.read_text().replace("range = 220.0", "range = -220.0")
    bad.write_text(d)
    proc = subprocess.run(
        [sys.executable, "-m", "radarfly.commands.cli", "check", str(bad)], capture_output=True, text=True
    )
    assert proc.returncode == 2
    lines = [ln for ln in proc.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and "radars[0].range" in lines[0], proc.stderr
    assert "Traceback" not in proc.stderr


def test_cli_check_writes_top_view(tmp_path: Path) -> None:
    out = tmp_path / "check"
    proc = subprocess.run(
        [sys.executable, "-m", "radarfly.commands.cli", "check", str(RIDGE), "--out", str(out)],
        capture_output=True,
        text=True,
    )
    assert proc.returncode == 0, proc.stderr
    png = out / "ridge_top.png"
    assert png.stat().st_size > 20_000
    assert "R5" in proc.stdout


def test_every_field_documented_and_doc_current() -> None:
    from radarfly.scenario import doc as scenario_doc

    for title, model in scenario_doc.SECTIONS:
        for name, f in model.model_fields.items():
            if not f.exclude:
                assert f.description, f"{title}.{name} has no docstring"
    assert (ROOT / "docs" / "scenario.md").read_text() == scenario_doc.render(), (
        "docs/scenario.md is stale: run python -m radarfly.scenario.doc > docs/scenario.md"
    )


def test_controller_table_is_checked_by_from_dict_and_with_updates() -> None:
    d = ridge_dict()
    d["controller"] = {"name": "lqr", "lqr": {"bandwidth_position": 1.5}, "mpc": {"horizon": 6}}
    scn = Scenario.from_dict(d)
    assert scn.controller.model_dump()["lqr"] == {"bandwidth_position": 1.5}
    # a later update is checked too, by the same schemas
    with pytest.raises(rf.ScenarioError) as info:
        scn.with_updates(controller={"mpc": {"horizon": 0}})
    assert info.value.field == "controller.mpc.horizon"
    with pytest.raises(rf.ScenarioError) as info:
        scn.with_updates(controller={"name": "pid", "lqr": {"bandwidth_position": -1.0}})
    assert info.value.field == "controller.lqr.bandwidth_position"


def test_cli_check_bad_controller_setting_one_line_exit_2(tmp_path: Path) -> None:
    bad = tmp_path / "bad_controller.toml"
    bad.write_text(RIDGE.read_text() + '\n[controller]\nname = "pid"\n\n[controller.cbf]\nmargin = "10"\n')
    proc = subprocess.run(
        [sys.executable, "-m", "radarfly.commands.cli", "check", str(bad), "--out", str(tmp_path / "o")],
        capture_output=True,
        text=True,
    )
    assert proc.returncode == 2, proc.stdout
    lines = [ln for ln in proc.stderr.splitlines() if ln.strip()]
    assert lines == ["radarfly: invalid scenario: controller.cbf.margin: must be a number, got '10'"], (
        proc.stderr
    )
    assert not (tmp_path / "o").exists()
