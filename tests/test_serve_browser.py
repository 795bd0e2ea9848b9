"""The planner page of ``radarfly serve`` in a real browser (Debian's chromium, driven by Playwright).

One server (the real command, as a subprocess) and one page for the module, in this order: load ridge; drag
the goal with mouse events; Plan, and the route and P(seen) shown are rf.plan's for the same scenario and
seed; drag a radar onto the route, and the new plan avoids it; an invalid range shows the schema's message
beside the field and the last valid scenario stays; Save gives a TOML that loads to the page's scenario;
a [geo] scenario loaded from a file exports a .plan that parses as QGroundControl's format.

The scenario is the bundled ridge, whose work budget (``planner.max_samples``) never stops on the clock, so
the page's plan and rf.plan's are the same path; the page's P(seen) is checked against
``risk_budget.route_detection`` of that path (the flight metric on a perfect flight).
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest

import radarfly as rf
from radarfly.planning.risk_budget import route_detection
from radarfly.serve.scenarios import scenario_json

from .test_export import check_plan

pytestmark = pytest.mark.browser

ROOT = Path(__file__).resolve().parents[1]
#: The launch flags of the project's browser tests (no GPU, no network of the browser's own).
CHROMIUM_ARGS = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
]
SEED = 0


@pytest.fixture(scope="module")
def server(tmp_path_factory: pytest.TempPathFactory) -> Iterator[dict[str, Any]]:
    folder = tmp_path_factory.mktemp("serve_browser")
    scenario = folder / "ridge.toml"
    # the bundled scenarios carry a work budget ([planner] max_samples): the same plan on any machine
    scenario.write_text((ROOT / "scenarios" / "ridge.toml").read_text())
    geo = folder / "ridge_geo.toml"
    geo.write_text((ROOT / "scenarios" / "ridge_geo.toml").read_text())
    out = folder / "out"
    env = dict(os.environ, PYTHONPATH=str(ROOT / "src"))
    cmd = [
        sys.executable,
        "-m",
        "radarfly.commands.cli",
        "serve",
        str(scenario),
        "--port",
        "0",
        "--out",
        str(out),
    ]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, text=True, env=env)
    try:
        line = proc.stdout.readline() if proc.stdout else ""
        assert line.startswith("radarfly serve: http://127.0.0.1:"), line
        yield {"url": line.split()[2], "scenario": scenario, "geo": geo, "out": out}
    finally:
        proc.send_signal(signal.SIGINT)
        try:
            proc.wait(timeout=15)
        except subprocess.TimeoutExpired:
            proc.kill()
            raise


@pytest.fixture(scope="module")
def page(server: dict[str, Any]) -> Iterator[Any]:
    from playwright.sync_api import sync_playwright

    from .browser import chromium_path

    with sync_playwright() as pw:
        browser = pw.chromium.launch(executable_path=chromium_path(), args=CHROMIUM_ARGS, headless=True)
        try:
            pg = browser.new_page(viewport={"width": 1300, "height": 1000}, accept_downloads=True)
            pg.errors = []
            pg.requests = []
            pg.on("console", lambda m: pg.errors.append(m.text) if m.type == "error" else None)
            pg.on("pageerror", lambda e: pg.errors.append(str(e)))
            pg.on("request", lambda r: pg.requests.append(r.url))
            pg.goto(server["url"], timeout=60_000)
            pg.wait_for_selector("body[data-ready='1']", timeout=60_000)
            yield pg
        finally:
            browser.close()


def _scenario(page: Any) -> dict[str, Any]:
    return page.evaluate("rf.S.scenario")


def _drag(page: Any, start_xy: tuple[float, float], end_xy: tuple[float, float]) -> None:
    """Press at world point ``start_xy`` on the map, move in steps, release at ``end_xy``."""
    box = page.locator("#map").bounding_box()
    size = page.evaluate("[document.getElementById('map').width, document.getElementById('map').height]")

    def screen(xy: tuple[float, float]) -> tuple[float, float]:
        u, v = page.evaluate(f"rf.toCanvas({xy[0]}, {xy[1]})")
        return box["x"] + u * box["width"] / size[0], box["y"] + v * box["height"] / size[1]

    a, b = screen(start_xy), screen(end_xy)
    page.mouse.move(*a)
    page.mouse.down()
    page.mouse.move(*b, steps=12)
    page.mouse.up()


def _wait_plans(page: Any, n: int) -> dict[str, Any]:
    page.wait_for_function(f"Number(document.body.dataset.plans || 0) >= {n}", timeout=60_000)
    return page.evaluate("rf.S.plan")


def _plans(page: Any) -> int:
    return int(page.evaluate("Number(document.body.dataset.plans || 0)"))


def test_ridge_loads_offline_and_paints_its_coverage(page: Any, server: dict[str, Any]) -> None:
    import io

    import matplotlib.image as mpimg

    assert page.errors == [], page.errors
    origin = server["url"].rstrip("/")
    assert all(u.startswith(origin) or u.startswith(("data:", "blob:")) for u in page.requests), page.requests
    img = mpimg.imread(io.BytesIO(page.locator("#map").screenshot()))[..., :3]
    red = np.mean((img[..., 0] > 0.6) & (img[..., 1] < 0.55) & (img[..., 2] < 0.55))
    grey = np.mean((np.ptp(img, axis=-1) < 0.05) & (img[..., 0] > 0.2) & (img[..., 0] < 0.95))
    assert red > 0.05, f"coverage layer not drawn ({red:.1%} red pixels)"
    assert grey > 0.15, f"hillshade not drawn ({grey:.1%} grey pixels)"
    assert page.text_content("#scn-name") == "ridge"


def test_goal_dragged_with_the_mouse_moves_the_mission_goal(page: Any) -> None:
    goal = _scenario(page)["mission"]["goal"]
    _drag(page, (goal[0], goal[1]), (880.0, 940.0))
    page.wait_for_function("Math.abs(rf.S.scenario.mission.goal[0] - 880) < 3", timeout=30_000)
    moved = _scenario(page)["mission"]["goal"]
    assert moved[0] == pytest.approx(880.0, abs=2.0) and moved[1] == pytest.approx(940.0, abs=2.0)
    assert moved[2] == goal[2]
    assert float(page.input_value("#m-goal-x")) == pytest.approx(moved[0], abs=0.06)


def test_plan_shown_is_rf_plan_for_the_same_scenario_and_seed(page: Any) -> None:
    n = _plans(page)
    page.click("#plan-btn")
    shown = _wait_plans(page, n + 1)
    scn = rf.Scenario.from_dict(_scenario(page))
    world = rf.World.from_scenario(scn)
    plan = rf.plan(scn, seed=SEED, world=world)
    assert np.allclose(shown["waypoints"], plan.waypoints, atol=1e-3)
    found = route_detection(world, plan.trajectory(scn, world), scn)
    p_seen, per_radar = found.p_seen, found.per_radar
    assert page.text_content("#r-pseen") == f"{p_seen:.4f}"
    assert page.text_content("#r-length") == f"{plan.length:.1f} m"
    cells = page.locator("#r-radars td").all_text_contents()
    assert cells[1::2] == [f"{p:.4f}" for p in per_radar]


def test_radar_dragged_onto_the_route_is_avoided_by_the_new_plan(page: Any) -> None:
    old = page.evaluate("rf.S.plan")
    xyz = np.asarray(old["samples"]["xyz"])
    n = len(xyz)
    mid = xyz[n // 5 : 4 * n // 5]
    target = mid[np.argmin(mid[:, 2])]  # the route's lowest point in its middle: right over the radar
    scn = _scenario(page)
    k = 2  # R3
    before = _plans(page)
    _drag(page, tuple(scn["radars"][k]["position"]), (float(target[0]), float(target[1])))
    new = _wait_plans(page, before + 1)
    moved = rf.Scenario.from_dict(_scenario(page))
    assert np.hypot(*(np.asarray(moved.radars[k].position) - target[:2])) < 3.0
    world = rf.World.from_scenario(moved)
    assert world.detected(xyz).any(), "the old route does not meet the moved radar"
    # the new route is rf.plan's for the moved radar, and its spline, every 0.05 s, is never detected
    plan = rf.plan(moved, seed=SEED, world=world)
    assert np.allclose(new["waypoints"], plan.waypoints, atol=1e-3)
    traj = plan.trajectory(moved, world)
    assert not world.detected(traj.sample_many(np.arange(0.0, traj.duration, 0.05))[0]).any()
    assert new["detected_samples"] == 0 and new["min_margin_m"] > 0.0


def test_invalid_range_shows_the_schemas_message_and_keeps_the_last_valid_state(page: Any) -> None:
    page.select_option("#radar-list", "0")
    before = _scenario(page)
    page.fill("#f-range", "-5")
    page.press("#f-range", "Tab")
    page.wait_for_function("document.getElementById('e-range').textContent.length > 0", timeout=30_000)
    bad = json.loads(json.dumps(before))
    bad["radars"][0]["range"] = -5
    with pytest.raises(rf.ScenarioError) as exc:
        rf.Scenario.from_dict(bad)
    assert page.text_content("#e-range") == str(exc.value)
    assert _scenario(page) == before
    # the browser logs the refused request (422) as a failed resource: that one and no other error
    assert page.errors == [
        "Failed to load resource: the server responded with a status of 422 (Unprocessable Entity)"
    ]
    page.errors.clear()


def test_radar_added_edited_and_deleted_in_the_side_panel(page: Any) -> None:
    n = len(_scenario(page)["radars"])
    page.click("#add-radar")
    page.wait_for_function(f"rf.S.scenario.radars.length === {n + 1}", timeout=30_000)
    edits = {"#f-appears_at": "20", "#f-vx": "1.5", "#f-vy": "-2", "#f-scan_period": "2", "#f-mast": "15"}
    for sel, value in edits.items():
        page.fill(sel, value)
        page.press(sel, "Tab")
        key = {"#f-vx": "velocity[0]", "#f-vy": "velocity[1]"}.get(sel, sel[3:])
        page.wait_for_function(f"rf.S.scenario.radars[{n}].{key} === {float(value)}", timeout=30_000)
    page.select_option("#f-swerling", "1")
    page.wait_for_function(f"rf.S.scenario.radars[{n}].swerling === 1", timeout=30_000)
    added = _scenario(page)["radars"][n]
    assert (added["appears_at"], added["velocity"], added["scan_period"], added["mast"]) == (
        20.0,
        [1.5, -2.0],
        2.0,
        15.0,
    )
    rf.Scenario.from_dict(_scenario(page))  # the page's scenario is valid as it stands
    page.click("#del-radar")
    page.wait_for_function(f"rf.S.scenario.radars.length === {n}", timeout=30_000)
    assert [r["name"] for r in _scenario(page)["radars"]] == ["R1", "R2", "R3", "R4", "R5"]


def test_flight_streams_its_progress_and_is_cancelled_from_the_page(page: Any) -> None:
    page.select_option("#controller", "pid")
    page.click("#fly-btn")
    # the progress bar moves with the server-sent events, then Cancel stops the flight
    page.wait_for_function("document.getElementById('fly-progress').value > 0", timeout=60_000)
    assert page.is_enabled("#cancel-btn")
    page.click("#cancel-btn")
    page.wait_for_function(
        "document.getElementById('status').textContent === 'flight cancelled'", timeout=30_000
    )
    assert page.is_enabled("#fly-btn") and not page.is_enabled("#cancel-btn")
    assert page.evaluate("rf.S.flight") is None  # nothing flown is shown


def test_saved_toml_loads_to_the_pages_scenario(page: Any, tmp_path: Path) -> None:
    with page.expect_download() as got:
        page.click("#save-btn")
    path = tmp_path / "saved.toml"
    got.value.save_as(path)
    assert scenario_json(rf.load_scenario(path)) == _scenario(page)


def test_geo_scenario_loaded_exports_a_qgroundcontrol_plan(
    page: Any, server: dict[str, Any], tmp_path: Path
) -> None:
    page.set_input_files("#load-file", str(server["geo"]))
    page.wait_for_function("rf.S.scenario.name === 'ridge_geo'", timeout=30_000)
    page.select_option("#export-format", "plan")
    with page.expect_download(timeout=60_000) as got:
        page.click("#export-btn")
    path = tmp_path / "ridge_geo.plan"
    got.value.save_as(path)
    plan = json.loads(path.read_text())
    check_plan(plan)
    scn = rf.load_scenario(server["geo"])
    start, _ = scn.start_goal_absolute()
    lat, lon, _ = scn.geo.frame().to_geodetic(start)
    first = plan["mission"]["items"][0]["params"]
    assert first[4] == pytest.approx(float(lat), abs=1e-5) and first[5] == pytest.approx(float(lon), abs=1e-5)
    assert (server["out"] / "ridge_geo.plan").read_bytes() == path.read_bytes()
    assert page.errors == [], page.errors
