"""``radarfly plan`` / ``radarfly export`` with radars that appear or move (issue 13): the take-off plan
(what ``radarfly fly`` flies), the pop-ups it does not know of listed with where the trajectory meets them,
and ``--all-threats`` (every radar on and standing from take-off)."""

from __future__ import annotations

import csv
import math
from pathlib import Path

import numpy as np
import pytest

from radarfly.commands.cli import main
from radarfly.planning.picture import first_conflict, picture_lines, static_picture
from radarfly.planning.timed import threats_present
from radarfly.scenario import load_scenario
from radarfly.world import World

TOML = """
name = "popup-plan"
seed = 0
[world]
bounds = [[0, 500], [0, 400], [0, 100]]
[terrain]
kind = "flat"
elevation = 0.0
[[radars]]
name = "P"
position = [250.0, 200.0]
range = 60.0
appears_at = 4.0
[[radars]]
name = "M"
position = [150.0, 330.0]
range = 40.0
velocity = [0.0, -2.0]
[mission]
start = [30, 200, 20]
goal = [470, 200, 20]
clearance = 10.0
margin = 10.0
[trajectory]
v_max = 10.0
a_max = 3.0
[planner]
time_budget_s = 0.5
"""


class Straight:
    """x = 10 t along y = 200 m, z = 20 m (a closed-form trajectory)."""

    duration = 50.0

    def sample_many(self, ts):
        t = np.asarray(ts, dtype=float)
        pos = np.column_stack([10.0 * t, np.full_like(t, 200.0), np.full_like(t, 20.0)])
        return pos, None, None, None, None


@pytest.fixture
def scenario_file(tmp_path: Path) -> Path:
    path = tmp_path / "popup.toml"
    path.write_text(TOML)
    return path


def test_first_conflict_against_the_closed_form(scenario_file: Path):
    world = World.from_scenario(load_scenario(scenario_file))
    mast = world.radars[0].mast
    # |(10 t - 250, 0, 20 - mast)| = R + margin, first root; the pop-up is on by then (4 s)
    t_star = (250.0 - math.sqrt(70.0**2 - (20.0 - mast) ** 2)) / 10.0
    t_hit, closest = first_conflict(world, 0, Straight(), 10.0)
    assert t_star > 4.0 and t_star <= t_hit < t_star + 0.1 + 1e-9
    assert closest == pytest.approx(abs(20.0 - mast) - 60.0, abs=1e-6)
    # appearing after the flight: never on while flown
    late = load_scenario(scenario_file)
    late.radars[0] = late.radars[0].model_copy(update={"appears_at": 60.0})
    t_late, c_late = first_conflict(World.from_scenario(late), 0, Straight(), 10.0)
    assert math.isnan(t_late) and c_late == math.inf
    lines = picture_lines(world, Straight(), 10.0)
    assert len(lines) == 2 and lines[0].startswith("P: appears at 4 s, unknown to this plan")
    assert "enters its coverage + margin" in lines[0] and "M: moves at (0, -2) m/s" in lines[1]


def test_static_picture_puts_every_radar_on_and_still(scenario_file: Path):
    scn = load_scenario(scenario_file)
    assert threats_present(World.from_scenario(scn))
    st = static_picture(scn)
    assert [(r.appears_at, tuple(r.velocity)) for r in st.radars] == [(0.0, (0.0, 0.0))] * 2
    assert [tuple(r.position) for r in st.radars] == [tuple(r.position) for r in scn.radars]
    assert not threats_present(World.from_scenario(st))
    assert scn.radars[0].appears_at == 4.0  # the original is untouched


def _waypoints(path: Path) -> np.ndarray:
    with path.open() as fh:
        rows = [r for r in csv.reader(fh) if r and not r[0].startswith("#")]
    return np.array([[float(v) for v in r[1:4]] for r in rows[1:]])  # s_m, x_m, y_m, z_m


def test_the_plan_command_plans_the_take_off_picture_and_lists_the_pop_up(
    scenario_file: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
):
    out = tmp_path / "plan"
    assert main(["plan", str(scenario_file), "--out", str(out), "--no-figures"]) == 0
    text = " ".join(capsys.readouterr().out.split())
    assert "P: appears at 4 s, unknown to this plan" in text and "radarfly fly replans there" in text
    wp = _waypoints(out / "waypoints.csv")
    # the pop-up is not avoided: the take-off plan is the straight line through its (future) coverage
    d = np.linalg.norm(wp[:, :2] - [250.0, 200.0], axis=1)
    assert len(wp) == 2 or d.min() < 60.0
    # --all-threats: every radar avoided from take-off, and no timed radar left to list
    out2 = tmp_path / "plan_all"
    assert main(["plan", str(scenario_file), "--out", str(out2), "--no-figures", "--all-threats"]) == 0
    text2 = " ".join(capsys.readouterr().out.split())
    assert "unknown to this plan" not in text2 and "detected samples (1 m) │ 0 │" in text2
    world = World.from_scenario(static_picture(load_scenario(scenario_file)))
    wp2 = _waypoints(out2 / "waypoints.csv")
    dense = np.vstack([np.linspace(a, b, 200) for a, b in zip(wp2[:-1], wp2[1:], strict=True)])
    assert not world.detected(dense).any()


def test_the_export_command_lists_the_pop_up(
    scenario_file: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
):
    geo = tmp_path / "popup_geo.toml"
    geo.write_text(TOML + "\n[geo]\norigin = [35.96, -83.92, 270.0]\n")
    out = tmp_path / "m.geojson"
    assert main(["export", str(geo), "--format", "geojson", "--out", str(out)]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[0].startswith(str(out)) and any(ln.startswith("P: appears at 4 s") for ln in lines)
    assert main(["export", str(geo), "--format", "geojson", "--out", str(out), "--all-threats"]) == 0
    assert not any("unknown to this plan" in ln for ln in capsys.readouterr().out.splitlines())
