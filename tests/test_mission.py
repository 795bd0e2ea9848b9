"""`radarfly fly SCENARIO`: the mission end to end on a small world (plan, fly with the CBF, every output)."""

from __future__ import annotations

import copy
import json
import math
from pathlib import Path
from typing import Any

import matplotlib.image as mpimg
import numpy as np
import pytest

import radarfly as rf
from radarfly.commands.cli import main
from radarfly.pipeline import prepare_mission
from radarfly.report.mission import fly_mission, mission_warnings
from radarfly.sim import simulate
from radarfly.sim.flightlog import FlightLog
from radarfly.sim.metrics import METRIC_NAMES
from radarfly.sim.references import builtin_reference

#: 300 m x 300 m, one hill between two radars, a 370 m mission (~60 s simulated, a few seconds of wall time).
SMALL_SCENARIO: dict[str, Any] = {
    "name": "small",
    "seed": 0,
    "world": {"bounds": [[0.0, 300.0], [0.0, 300.0], [0.0, 90.0]]},
    "terrain": {"kind": "hills", "hills": [{"x": 150.0, "y": 150.0, "height": 25.0, "sigma": 35.0}]},
    "radars": [
        {"name": "A", "position": [90.0, 210.0], "range": 60.0},
        {"name": "B", "position": [210.0, 90.0], "range": 60.0},
    ],
    "mission": {"start": [20.0, 20.0, 10.0], "goal": [280.0, 280.0, 10.0], "clearance": 5.0, "margin": 5.0},
    "planner": {"time_budget_s": 0.5, "step_size": 40.0},
}

#: The figures `radarfly fly` writes for a mission: the paper's 4-11 and the safety figure.
MISSION_FIGURES = [
    "fig04_plan.png",
    "fig05_3d.png",
    "fig06_result.png",
    "fig07_x_tracking.png",
    "fig08_y_tracking.png",
    "fig09_z_tracking.png",
    "fig10_attitude.png",
    "fig11_inputs.png",
    "fig12_safety.png",
]


def _toml_value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, dict):
        return "{ " + ", ".join(f"{k} = {_toml_value(x)}" for k, x in v.items()) + " }"
    if isinstance(v, list | tuple):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    return repr(float(v)) if isinstance(v, float) else str(v)


def write_scenario(data: dict[str, Any], path: Path) -> Path:
    """Write a scenario dict (tables of scalars/arrays, ``radars`` an array of tables) as TOML."""
    lines = [f"{k} = {_toml_value(v)}" for k, v in data.items() if not isinstance(v, dict | list)]
    for key, table in data.items():
        if key == "radars":
            for radar in table:
                lines += ["", "[[radars]]"] + [f"{k} = {_toml_value(v)}" for k, v in radar.items()]
        elif isinstance(table, dict):
            lines += ["", f"[{key}]"] + [f"{k} = {_toml_value(v)}" for k, v in table.items()]
    path.write_text("\n".join(lines) + "\n")
    return path


def small_scenario_file(tmp: Path, **changes: dict[str, Any]) -> Path:
    """The small scenario as a TOML file in ``tmp``, with some sections updated."""
    data = copy.deepcopy(SMALL_SCENARIO)
    for key, upd in changes.items():
        data[key] = {**data.get(key, {}), **upd}
    return write_scenario(data, tmp / ("_".join(["small", *sorted(changes)]) + ".toml"))


@pytest.fixture(scope="module")
def flown(tmp_path_factory: pytest.TempPathFactory) -> tuple[int, Path, str]:
    tmp = tmp_path_factory.mktemp("mission")
    out = tmp / "out"
    scn_file = small_scenario_file(tmp)
    import contextlib
    import io

    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        code = main(["fly", str(scn_file), "--out", str(out)])
    return code, out, buf.getvalue()


def test_mission_reaches_the_goal_undetected_with_every_metric(flown: tuple[int, Path, str]) -> None:
    code, out, _ = flown
    assert code == 0
    doc = json.loads((out / "metrics.json").read_text())
    assert doc["status"] == "ok"
    assert doc["reached_goal"] is True
    assert doc["detected_steps"] == 0
    missing = set(METRIC_NAMES) - set(doc)
    assert not missing, missing
    for key in METRIC_NAMES:
        v = doc[key]
        assert isinstance(v, bool | int | float), (key, v)
        assert math.isfinite(float(v)), (key, v)
    assert doc["min_radar_margin_m"] >= SMALL_SCENARIO["mission"]["margin"] - 0.05
    assert doc["min_terrain_clearance_m"] >= SMALL_SCENARIO["mission"]["clearance"] - 0.05
    assert doc["rmse_pos_m"] < 2.0 and doc["flight_time_s"] > 40.0
    assert doc["controller"] == "lpv-mpc-itasmc" and doc["plan"]["length_m"] > 360.0
    assert doc["warnings"] == []


def test_every_figure_and_the_report_are_written(flown: tuple[int, Path, str]) -> None:
    _, out, _ = flown
    pngs = sorted(p.name for p in out.glob("*.png"))
    assert pngs == MISSION_FIGURES
    for name in MISSION_FIGURES:
        path = out / name
        assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n", name
        assert path.stat().st_size > 25_000, (name, path.stat().st_size)  # a drawing, not an empty canvas
        img = mpimg.imread(path)[..., :3]
        assert img.shape[0] > 400 and img.shape[1] > 600, (name, img.shape)
        assert len(np.unique((img * 255).astype(np.uint8).reshape(-1, 3), axis=0)) > 50, name
    report = (out / "report.html").read_text()
    assert len(report) > 1_000_000 and "Plotly.newPlot" in report  # plotly.js inlined
    for text in (
        "scene3d",
        "series",
        "rmse_pos_m",
        "planned (colour: exposure)",
        "flown (colour: exposure)",
        "A coverage (visible)",
        "barrier margins",
        "data:image/png;base64,",
    ):
        assert text in report, text


def test_log_waypoints_and_trajectory_files(flown: tuple[int, Path, str]) -> None:
    _, out, _ = flown
    doc = json.loads((out / "metrics.json").read_text())
    log = FlightLog.load(out / "log.csv")
    assert len(log) == round(doc["flight_time_s"] / log.dt)
    assert not log.detected.any()
    wp = np.loadtxt(out / "waypoints.csv", delimiter=",", skiprows=1)
    scn = rf.Scenario.from_dict(SMALL_SCENARIO)
    start, goal = scn.start_goal_absolute()
    np.testing.assert_allclose(wp[0, 1:], start, atol=1e-3)
    np.testing.assert_allclose(wp[-1, 1:], goal, atol=1e-3)
    np.testing.assert_allclose(log.pos[-1], goal, atol=scn.mission.goal_tolerance)
    traj = np.loadtxt(out / "trajectory.csv", delimiter=",", skiprows=1)
    assert traj.shape[1] == 12 and traj[-1, 0] == pytest.approx(doc["plan"]["trajectory_duration_s"])


def test_summary_names_the_outputs_and_key_metrics(flown: tuple[int, Path, str]) -> None:
    _, out, text = flown
    flat = " ".join(text.split())
    assert "0 detected steps" in flat and "goal reached" in flat and "RMSE" in flat
    assert "report.html" in flat and str(out.name) in flat
    assert len(text.splitlines()) < 40  # one screen


def test_planning_failure_is_one_line_and_exit_1(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    # the goal walled in: two more radars close the corner it sits in, under a 40 m ceiling
    data = copy.deepcopy(SMALL_SCENARIO)
    data["world"]["bounds"][2] = [0.0, 40.0]
    data["radars"] += [
        {"name": "C", "position": [285.0, 190.0], "range": 90.0},
        {"name": "D", "position": [190.0, 285.0], "range": 90.0},
    ]
    data["mission"]["goal"] = [292.0, 292.0, 10.0]
    scn_file = write_scenario(data, tmp_path / "enclosed.toml")
    out = tmp_path / "out"
    code = main(["fly", str(scn_file), "--out", str(out)])
    err = capsys.readouterr().err.strip()
    assert code == 1
    assert len(err.splitlines()) == 1 and err.startswith("radarfly: planning failed:"), err
    assert "goal" in err
    assert not out.exists()


def test_failed_flight_keeps_log_and_metrics_and_exits_1(tmp_path: Path) -> None:
    # a constant 25 N downward force: more than the motors can lift, the vehicle hits the ground
    scn_file = small_scenario_file(tmp_path, disturbance={"force": [0.0, 0.0, -25.0]})
    out = tmp_path / "out"
    code = main(["fly", str(scn_file), "--out", str(out), "--no-figures"])
    assert code == 1
    doc = json.loads((out / "metrics.json").read_text())
    assert "terrain collision" in doc["status"]
    assert doc["reached_goal"] is False and any("flight failed" in w for w in doc["warnings"])
    assert set(METRIC_NAMES) <= set(doc)
    log = FlightLog.load(out / "log.csv")
    assert 10 < len(log) < 2000
    assert (out / "report.html").exists()


def test_flight_progress_is_reported_at_most_ten_times_a_second() -> None:
    calls: list[tuple[float, float]] = []
    ref = builtin_reference("helix", duration=20.0)
    ctrl = rf.make_controller("pid", rf.VehicleParams())
    import time

    t0 = time.perf_counter()
    res = simulate(ctrl, ref, params=rf.VehicleParams(), progress=lambda t, d: calls.append((t, d)))
    wall = time.perf_counter() - t0
    assert res.ok
    assert calls, "no progress reported"
    assert calls[-1] == (pytest.approx(20.0), pytest.approx(20.0))  # the final call: done
    assert len(calls) <= 10.0 * wall + 2
    ts = [c[0] for c in calls]
    assert ts == sorted(ts)


def test_mission_warnings_name_detection_slack_and_goal() -> None:
    scn = rf.Scenario.from_dict(SMALL_SCENARIO)
    world = rf.World.from_scenario(scn)
    # cut short: the goal is not reached
    mission = fly_mission(prepare_mission(scn, world=world, duration=20.0), "pid")
    warnings = mission_warnings(scn, mission.result)
    assert any("did not reach the goal" in w for w in warnings)
    log = mission.result.log
    log.detected[5:8] = True
    log.cbf_slack[10:12] = 0.3
    metrics = dict(mission.result.metrics, detected_steps=3)
    fake = type(mission.result)(log, metrics, "ok", mission.result.reference, "pid", mission.result.info)
    warnings = mission_warnings(scn, fake)
    assert any(w.startswith("DETECTED on 3 steps") for w in warnings)
    assert any("CBF slack used on 2 steps" in w for w in warnings)
