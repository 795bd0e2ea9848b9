"""report.html in a real browser: loads offline from disk, no console errors, a non-blank WebGL 3-D view.

Two pages: a hand-made report of a helix flight, and the report `radarfly fly` writes for a planned mission
(the small world of tests/test_mission.py) with its time series, tables and embedded figures.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import radarfly as rf
from radarfly.pipeline import prepare_mission
from radarfly.report.html import write_report
from radarfly.report.mission import fly_mission, write_mission_report
from radarfly.sim.references import builtin_reference

from .browser import PageCheck, open_page
from .test_mission import SMALL_SCENARIO

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def report(tmp_path_factory: pytest.TempPathFactory) -> Path:
    scn = rf.load_scenario(ROOT / "scenarios" / "ridge.toml")
    world = rf.World.from_scenario(scn)
    ref = builtin_reference("helix", duration=6.0, centre=(60.0, 60.0, 30.0), radius=8.0)
    result = rf.fly(scn, controller="pid", trajectory=ref, world=world)
    start, goal = scn.start_goal_absolute()
    out = tmp_path_factory.mktemp("report") / "report.html"
    write_report(
        out,
        world=world,
        log=result.log,
        metrics=result.metrics,
        planned=result.log.ref_pos,
        start=start,
        goal=goal,
        title="browser test",
    )
    return out


def test_report_is_self_contained(report: Path) -> None:
    text = report.read_text()
    assert '<script src="http' not in text and "cdn.plot.ly" not in text.split("plotly.js v")[0][:5000]
    assert "Plotly.newPlot" in text and len(text) > 1_000_000  # plotly.js inlined
    assert "rmse_pos_m" in text


@pytest.mark.browser
def test_report_renders_webgl_without_errors(report: Path) -> None:
    _assert_rendered(open_page(report, "#scene3d"))


def _assert_rendered(page: PageCheck) -> None:
    """No console error, nothing fetched from the network, a WebGL canvas showing the terrain."""
    assert page.errors == [], page.errors
    assert page.webgl_renderer is not None, "no WebGL context on the 3-D canvas"
    assert all(u.startswith(("file:", "data:", "blob:", "about:")) for u in page.requests), page.requests
    img = page.screenshot
    non_white = np.mean(np.any(img < 0.97, axis=-1))
    colours = len(np.unique((img * 255).astype(np.uint8).reshape(-1, 3), axis=0))
    assert non_white > 0.12, f"3-D view mostly blank ({non_white:.1%} non-white)"
    assert colours > 500, f"only {colours} colours: the scene did not render"
    # the terrain's green-brown colour scale is on screen (the surface rendered, not just axes)
    greenish = np.mean((img[..., 1] > img[..., 2] + 0.05) & (img[..., 1] > 0.3))
    assert greenish > 0.05, f"terrain surface not visible ({greenish:.1%} terrain-coloured pixels)"


@pytest.fixture(scope="module")
def mission_report(tmp_path_factory: pytest.TempPathFactory) -> Path:
    scn = rf.Scenario.from_dict(SMALL_SCENARIO)
    mission = fly_mission(prepare_mission(scn, seed=0), "lpv-mpc-itasmc")
    assert mission.ok and mission.result.metrics["detected_steps"] == 0
    out = tmp_path_factory.mktemp("mission_report") / "report.html"
    return write_mission_report(mission, out)


@pytest.mark.browser
def test_mission_report_renders_scene_series_and_tables(mission_report: Path) -> None:
    page = open_page(mission_report, "#scene3d", wait_for=("#series .main-svg", "table.metrics"))
    _assert_rendered(page)
    # the 3-D scene holds the terrain, each radar's visible coverage, both paths and the endpoints
    for name in (
        "terrain",
        "A coverage (visible)",
        "B coverage (visible)",
        "planned (colour: exposure)",
        "flown (colour: exposure)",
        "start",
        "goal",
    ):
        assert name in page.traces, (name, page.traces)
    assert page.found["#series .main-svg"] >= 1  # the time series drew (SVG)
    assert page.found["table.metrics"] == 2  # metrics and plan facts
    # the flown path is coloured (an exposure colour scale, not plain black): orange-red pixels on screen
    img = page.screenshot
    orange = np.mean(
        (img[..., 0] > 0.85) & (img[..., 1] > 0.35) & (img[..., 1] < 0.75) & (img[..., 2] < 0.35)
    )
    assert orange > 0.0005, f"no exposure-coloured path on screen ({orange:.3%})"
