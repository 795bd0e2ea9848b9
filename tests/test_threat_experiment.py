"""The threat experiment of ``radarfly paper`` (issue 13, item 5) on a small case: a short pop-up layout
flown the four ways, its table, its verdict and its timeline figure."""

from __future__ import annotations

from pathlib import Path
from types import SimpleNamespace

import pytest

from radarfly.experiments.threats import VARIANTS, both_needed, fly_threat_layout
from radarfly.report.threat_figures import threat_lines, write_threat_figures
from radarfly.scenario import Scenario


def small_popup() -> Scenario:
    return Scenario.from_dict(
        {
            "name": "small-popup",
            "seed": 0,
            "world": {"bounds": [[0, 320], [0, 200], [0, 90]]},
            "terrain": {"kind": "flat", "elevation": 0.0},
            "radars": [{"name": "P", "position": [170.0, 100.0], "range": 40.0, "appears_at": 2.0}],
            "mission": {"start": [20, 100, 20], "goal": [300, 100, 20], "clearance": 10.0, "margin": 8.0},
            "trajectory": {"v_max": 10.0, "a_max": 3.0},
            "planner": {"time_budget_s": 0.3},
            "controller": {"name": "pid"},  # the cheapest controller with the filter: a small case
        }
    )


@pytest.fixture(scope="module")
def records() -> list:
    return fly_threat_layout("small pop-up", small_popup())


def test_four_ways_and_the_verdict(records: list) -> None:
    assert [r.variant for r in records] == [v for v, _, _ in VARIANTS]
    by = {r.variant: r for r in records}
    full, neither = by["replanning + filter"], by["neither"]
    assert full.detected_steps == 0 and full.reached_goal and full.min_margin_m > 0.0
    assert any(e["adopted"] and e["cause"] == "appeared P" for e in full.replans)
    assert neither.detected_steps > 0 and not neither.replans
    assert neither.min_margin_m < 0.0 and len(neither.detected_times) == neither.detected_steps
    # the verdict is the table's: replanning + filter clean, every other way detected or short of the goal
    expected = all(by[v].detected_steps > 0 or not by[v].reached_goal for v, _, _ in VARIANTS[1:])
    assert both_needed(records) == {"small pop-up": expected}
    assert full.appearances == [("P", 2.0)]


def test_the_section_and_the_timeline(records: list, tmp_path: Path) -> None:
    run = SimpleNamespace(threats=records)
    figures = write_threat_figures(run, tmp_path)
    assert figures["threats_timeline"].stat().st_size > 5_000
    lines = threat_lines(run, figures, tmp_path)
    rows = [ln for ln in lines if ln.startswith("| small pop-up |")]
    assert len(rows) == 4
    assert rows[-1].split("|")[3].strip() == str(records[-1].detected_steps)
    assert any("paper_threats_timeline.png" in ln for ln in lines)
    assert threat_lines(SimpleNamespace(threats=None), {}, tmp_path) == []


def test_the_3d_view_has_a_time_slider_with_the_radars_where_they_are() -> None:
    import numpy as np
    import plotly.graph_objects as go

    from radarfly.report.threat_scene import add_threat_frames, frame_times
    from radarfly.world import Radar, Terrain, World

    still = Radar("S", 100.0, 100.0, 50.0)
    mover = Radar("M", 300.0, 50.0, 60.0, mast=5.0, velocity=(0.0, 4.0), appears_at=3.0)
    world = World(Terrain.flat(2.0), [still, mover], [[0, 400], [0, 300], [0, 100]])
    t = np.arange(0.0, 20.0, 0.01)
    pos = np.column_stack([10 * t, np.full_like(t, 150.0), np.full_like(t, 20.0)])
    log = type("Log", (), {"t": t, "pos": pos, "__len__": lambda self: len(t)})()  # a FlightLog's fields
    base = go.Figure(
        [go.Scatter3d(x=[0], y=[0], z=[0], name="M"), go.Scatter3d(x=[1], y=[1], z=[1], name="S")]
    )
    fig = add_threat_frames(base, world, log)
    times = frame_times(float(t[-1]))
    assert len(fig.frames) == len(times) and list(fig.layout.sliders[0].steps[5].args[0]) == [
        f"{times[5]:.1f}"
    ]
    assert (
        fig.data[0].visible is False and fig.data[1].visible is not False
    )  # the mover's static marker hidden
    for frame, tf in zip(fig.frames, times, strict=True):
        shell, marker, vehicle = frame.data
        if tf < 3.0:
            assert len(shell.x) == 0 and "silent" in marker.text[0]
        else:  # the sphere of radius R round the antenna at (300, 50 + 4 t, ground + mast)
            p = np.column_stack([shell.x, shell.y, shell.z])
            centre = np.array([300.0, 50.0 + 4.0 * tf, 7.0])
            np.testing.assert_allclose(np.linalg.norm(p - centre, axis=1), 60.0, atol=1e-9)
            np.testing.assert_allclose([marker.x[0], marker.y[0], marker.z[0]], centre, atol=1e-9)
        k = min(int(np.searchsorted(t, tf)), len(t) - 1)
        np.testing.assert_allclose(vehicle.x[0], 10 * t[k])
    # a world without such radars: the figure is left alone
    plain = go.Figure([go.Scatter3d(x=[0], y=[0], z=[0], name="S")])
    assert not add_threat_frames(plain, World(Terrain.flat(0.0), [still], world.bounds), log).frames


def _rec(layout: str, variant: str, detected: int, goal: bool):
    from radarfly.experiments.threats import ThreatRecord

    return ThreatRecord(layout, variant, True, True, "ok", goal, detected, 1.0, 50.0, 0.0)


def test_the_claim_per_layout_follows_its_criterion(tmp_path: Path) -> None:
    from radarfly.experiments.threats import CRITERION, claim_outcomes

    names = [v for v, _, _ in VARIANTS]  # replanning + filter, replanning only, filter only, neither
    table = {
        "needed": [(0, True), (66, True), (0, False), (1185, True)],
        "filter unneeded": [(0, True), (0, True), (0, False), (1185, True)],
        "combination fails": [(0, False), (66, True), (0, False), (1185, True)],
        "detected": [(3, True), (66, True), (0, False), (1185, True)],
        "no threat": [(0, True), (0, True), (0, True), (0, True)],
    }
    recs = [_rec(lay, v, d, g) for lay, rows in table.items() for v, (d, g) in zip(names, rows, strict=True)]
    got = claim_outcomes(recs)
    assert {lay: ok for lay, (ok, _) in got.items()} == {
        "needed": True,
        "filter unneeded": False,
        "combination fails": False,
        "detected": False,
        "no threat": False,
    }
    assert both_needed(recs) == {lay: ok for lay, (ok, _) in got.items()}
    assert "replanning only: detected (66 steps)" in got["needed"][1]
    assert "filter only: undetected, short of the goal" in got["needed"][1]
    assert got["filter unneeded"][1] == "replanning only also undetected at the goal"
    assert got["combination fails"][1] == "replanning + filter is undetected, short of the goal"
    assert got["detected"][1] == "replanning + filter is detected (3 steps)"
    assert "replanning only and filter only and neither" in got["no threat"][1]
    # the section states the criterion and one line per layout
    lines = threat_lines(SimpleNamespace(threats=recs), {}, tmp_path)
    assert any(CRITERION in ln and "holds in 1 of 5" in ln for ln in lines)
    per = [ln for ln in lines if ln.startswith("- ")]
    assert len(per) == 5 and per[0].startswith("- needed: both needed (")
    assert per[1].startswith("- filter unneeded: not borne out (")
