"""radarfly serve's API (Starlette's TestClient) and its layers, against independent computations.

The coverage slice against a plain sphere test and the exact line-of-sight march; its area on flat ground
against pi (R^2 - dz^2); the plan against rf.plan; P(seen) against the per-radar Pd maxima; the schema's
own messages; size limits; two clients at once; the saved TOML; the .plan export; a cancelled and a
failed flight; Ctrl-C on the real server.
"""

from __future__ import annotations

import base64
import copy
import json
import math
import os
import signal
import socket
import subprocess
import sys
import threading
import time
import tomllib
import warnings
from pathlib import Path
from typing import Any

import numpy as np
import pytest

import radarfly as rf
from radarfly.planning.risk_budget import RESERVE as RISK_RESERVE
from radarfly.report.coverage import CLEAR, MASKED, UNDERGROUND, VISIBLE, coverage_grid, coverage_slice
from radarfly.serve.layers import coverage_layer, grid_axes, grid_ground, slice_points
from radarfly.serve.scenarios import scenario_json
from radarfly.world.horizon import line_of_sight

from .test_export import check_plan
from .test_mission import SMALL_SCENARIO

with warnings.catch_warnings():
    warnings.simplefilter("ignore")  # starlette's note on httpx
    from starlette.testclient import TestClient

ROOT = Path(__file__).resolve().parents[1]
RIDGE = ROOT / "scenarios" / "ridge.toml"
#: A sample budget and a budget in time that never binds: the same plan on any machine.
FIXED_BUDGET = {"max_iterations": 600, "time_budget_s": 60.0}


@pytest.fixture(scope="module")
def client(tmp_path_factory: pytest.TempPathFactory) -> Any:
    from radarfly.serve import make_app

    out = tmp_path_factory.mktemp("serve_out")
    with TestClient(make_app(RIDGE, out)) as c:
        c.out_dir = out
        yield c


@pytest.fixture(scope="module")
def ridge() -> dict[str, Any]:
    return scenario_json(rf.load_scenario(RIDGE))


def _fixed(data: dict[str, Any]) -> dict[str, Any]:
    out = copy.deepcopy(data)
    out["planner"] = {**out["planner"], **FIXED_BUDGET}
    return out


# ---- the layers ------------------------------------------------------------------------------------


def test_coverage_slice_is_the_sphere_less_the_masked_part() -> None:
    scn = rf.load_scenario(RIDGE)
    world = rf.World.from_scenario(scn)
    for z in (60.0, 120.0, 180.0):
        pts = slice_points(world, z, "z")
        code = coverage_slice(world, pts)
        flat, c = pts.reshape(-1, 3), code.ravel()
        ground = world.terrain.height(flat[:, 0], flat[:, 1])
        antennas = np.array([r.antenna for r in world.radars])
        ranges = np.array([r.coverage_radius for r in world.radars])
        inside = np.linalg.norm(flat[:, None, :] - antennas[None], axis=-1) <= ranges  # (n, K)
        assert np.array_equal(c == UNDERGROUND, flat[:, 2] <= ground)
        assert np.array_equal(c == CLEAR, ~inside.any(axis=1) & (flat[:, 2] > ground))
        # the exact line-of-sight march (not the horizon tables) on a sample of the cells in some sphere
        rng = np.random.default_rng(4)
        covered = np.flatnonzero((c == VISIBLE) | (c == MASKED))
        disagree = 0
        for i in rng.choice(covered, size=min(150, len(covered)), replace=False):
            seen = any(
                inside[i, k] and line_of_sight(world.terrain, r.antenna, flat[i])
                for k, r in enumerate(world.radars)
            )
            disagree += seen != (c[i] == VISIBLE)
        assert disagree <= 3, f"z={z}: {disagree} of 150 cells differ from the exact march"
    # above every sphere nothing is covered
    top = max(r.antenna[2] + r.coverage_radius for r in world.radars) + 1.0
    world_high = rf.World(world.terrain, world.radars, [[0, 1000], [0, 1000], [0, top + 10.0]])
    high = coverage_slice(world_high, slice_points(world_high, top, "z"))
    assert not np.any((high == VISIBLE) | (high == MASKED))


@pytest.mark.parametrize("name", ["ridge", "ridge_geo", "theatre"])
def test_coverage_grid_is_the_slice_of_the_grids_points(name: str) -> None:
    world = rf.World.from_scenario(rf.load_scenario(ROOT / "scenarios" / f"{name}.toml"))
    x, y, ground = grid_ground(world)
    top = float(world.bounds[2, 1])
    for z in (0.3 * top, 0.6 * top, 0.9 * top):
        pts = slice_points(world, z, "z")
        assert np.array_equal(coverage_grid(world, x, y, pts[..., 2], ground), coverage_slice(world, pts))
    agl = slice_points(world, 30.0, "agl")
    assert np.array_equal(coverage_grid(world, x, y, agl[..., 2], ground), coverage_slice(world, agl))


@pytest.mark.parametrize("dz", [0.0, 40.0, 70.0])
def test_slice_area_on_flat_ground_is_the_circle_of_the_sphere_at_that_height(dz: float) -> None:
    data = {
        "world": {"bounds": [[0.0, 600.0], [0.0, 600.0], [0.0, 200.0]]},
        "radars": [{"position": [300.0, 300.0], "range": 100.0, "mast": 10.0}],
        "mission": {"start": [20.0, 20.0, 10.0], "goal": [580.0, 580.0, 10.0]},
    }
    world = rf.World.from_scenario(rf.Scenario.from_dict(data))
    layer = coverage_slice(world, slice_points(world, 10.0 + dz, "z"))
    x, y = grid_axes(world.bounds)
    cell = (x[1] - x[0]) * (y[1] - y[0])
    area = float(np.sum(layer == VISIBLE)) * cell
    expected = math.pi * (100.0**2 - dz**2)
    assert area == pytest.approx(expected, rel=0.03)
    assert not np.any(layer == MASKED)  # flat ground hides nothing above it


# ---- the API ---------------------------------------------------------------------------------------


def test_page_and_its_files_are_served_from_the_package(client: Any) -> None:
    page = client.get("/")
    assert page.status_code == 200 and "async function planNow" in page.text  # the script, inlined
    assert '"scenario": {"name": "ridge"' in page.text  # with the initial scenario
    assert "http://" not in page.text and "https://" not in page.text  # no CDN
    js = client.get("/static/app.js")
    assert js.status_code == 200 and "api(" in js.text and "https://" not in js.text
    plotly = client.get("/static/plotly.min.js")
    assert plotly.status_code == 200 and len(plotly.content) > 1_000_000
    assert client.get("/static/../app.py").status_code == 404


def test_view_layers_are_the_worlds_own(client: Any, ridge: dict[str, Any]) -> None:
    r = client.post("/api/view", json={"scenario": ridge, "altitude": 150.0, "terrain": True})
    assert r.status_code == 200
    body = r.json()
    codes = np.frombuffer(base64.b64decode(body["coverage"]["codes"]), np.uint8)
    world = rf.World.from_scenario(rf.load_scenario(RIDGE))
    expect = coverage_layer(world, 150.0, "z")
    assert body["coverage"]["codes"] == expect["codes"]
    assert codes.size == body["terrain"]["nx"] * body["terrain"]["ny"]
    assert len(body["terrain"]["contours"]) > 5 and body["terrain"]["geo_lines"] == []
    assert [q["name"] for q in body["radars"]] == ["R1", "R2", "R3", "R4", "R5"]


def test_geo_scenario_has_lat_lon_lines(client: Any) -> None:
    data = scenario_json(rf.load_scenario(ROOT / "scenarios" / "ridge_geo.toml"))
    body = client.post("/api/view", json={"scenario": data, "terrain": True, "layers": []}).json()
    lines = body["terrain"]["geo_lines"]
    frame = rf.load_scenario(ROOT / "scenarios" / "ridge_geo.toml").geo.frame()
    lats = [g for g in lines if g["kind"] == "lat"]
    assert lats and any(g["kind"] == "lon" for g in lines)
    for g in lats:  # each latitude line's points are at its latitude
        xy = np.asarray(g["xy"])
        lat, _, _ = frame.to_geodetic(np.column_stack([xy, np.zeros(len(xy))]))
        assert np.ptp(lat) < 1e-6


def test_invalid_edit_answers_with_the_schemas_own_message(client: Any, ridge: dict[str, Any]) -> None:
    bad = copy.deepcopy(ridge)
    bad["radars"][1]["range"] = -5.0
    r = client.post("/api/validate", json={"scenario": bad})
    with pytest.raises(rf.ScenarioError) as exc:
        rf.Scenario.from_dict(copy.deepcopy(bad))
    assert r.status_code == 422
    assert r.json()["error"] == {"field": "radars[1].range", "message": str(exc.value)}


def test_terrain_file_outside_the_folders_is_refused(client: Any) -> None:
    data = scenario_json(rf.load_scenario(ROOT / "scenarios" / "theatre.toml"))
    data["terrain"]["file"] = "/etc/passwd"
    r = client.post("/api/validate", json={"scenario": data})
    assert r.status_code == 422 and r.json()["error"]["field"] == "terrain.file"


def test_size_limits_refuse_with_a_message(client: Any, ridge: dict[str, Any]) -> None:
    huge = copy.deepcopy(ridge)
    huge["radars"] = [dict(ridge["radars"][0], name=f"X{i}") for i in range(10_000)]
    r = client.post("/api/plan", json={"scenario": huge})
    assert r.status_code == 413 and "at most 1,000,000" in r.json()["error"]["message"]
    many = copy.deepcopy(ridge)
    many["radars"] = [{"position": [500.0, 500.0], "range": 50.0} for _ in range(600)]
    r = client.post("/api/view", json={"scenario": many})
    assert r.status_code == 422 and "at most 500" in r.json()["error"]["message"]
    assert client.post("/api/plan", content=b"not json").status_code == 400


def test_plan_equals_rf_plan_and_its_p_seen_the_radars_pd(client: Any, ridge: dict[str, Any]) -> None:
    data = _fixed(ridge)
    data["mission"]["goal"] = [900.0, 930.0, 20.0]
    # one cross-section from every aspect: the route's looks are then the world's point Pd
    data["vehicle"]["rcs"] = {"front": 0.03, "side": 0.03, "top": 0.03, "bottom": 0.03}
    r = client.post("/api/plan", json={"scenario": data, "seed": 3})
    assert r.status_code == 200, r.text
    shown = r.json()
    scn = rf.Scenario.from_dict(copy.deepcopy(data))
    world = rf.World.from_scenario(scn)
    plan = rf.plan(scn, seed=3, world=world)
    assert np.allclose(shown["waypoints"], plan.waypoints, atol=1e-3)
    assert shown["length_m"] == pytest.approx(plan.length)
    # P(seen): each radar's largest Pd along the route (a continuous look), combined as independent radars
    traj = plan.trajectory(scn, world)
    ts = np.arange(0.0, traj.duration, 0.05)
    pd = world.per_radar_pd(traj.sample_many(ts)[0])
    per = pd.max(axis=0)
    assert np.allclose(shown["p_seen_per_radar"], per, atol=5e-3)
    assert shown["p_seen"] == pytest.approx(
        1.0 - np.prod(1.0 - np.asarray(shown["p_seen_per_radar"])), abs=1e-9
    )
    assert shown["detected_samples"] == 0 and shown["min_margin_m"] > 0.0


def test_page_p_seen_is_the_plans_and_the_flight_metric_on_a_perfect_flight(
    client: Any, ridge: dict[str, Any]
) -> None:
    from radarfly.pipeline import prepare_mission
    from radarfly.planning.risk_budget import route_detection
    from radarfly.world.flight_detection import detection_metrics

    from .test_risk_budget import LIMIT, perfect_flight_log, small

    # ridge without a limit (the server computes it), the small world under a limit (rf.plan reports it)
    for data, seed in (
        (_fixed(ridge), 3),
        (scenario_json(small(mission={"max_detection_probability": LIMIT}, planner=FIXED_BUDGET)), 0),
    ):
        r = client.post("/api/plan", json={"scenario": data, "seed": seed})
        assert r.status_code == 200, r.text
        shown = r.json()
        scn = rf.Scenario.from_dict(copy.deepcopy(data))
        world = rf.World.from_scenario(scn)
        plan = rf.plan(scn, seed=seed, world=world)
        traj = plan.trajectory(scn, world)
        metric = detection_metrics(world, perfect_flight_log(traj, scn))
        found = route_detection(world, traj, scn)
        for want in (metric["detection_probability"], found.p_seen):
            assert shown["p_seen"] == pytest.approx(want, abs=1e-12)
        for want in (metric["detection_probability_per_radar"], found.per_radar):
            assert np.allclose(shown["p_seen_per_radar"], want, rtol=0.0, atol=1e-12)
        if scn.mission.max_detection_probability is not None:
            assert shown["p_seen"] == plan.info["p_seen"] <= RISK_RESERVE * LIMIT
            assert shown["within_limit"] is True and shown["max_detection_probability"] == LIMIT
        else:
            assert "p_seen" not in plan.info and shown["within_limit"] is None
        assert 0.0 < shown["p_seen"] < 1.0  # a figure that tells the definitions apart
    # a radar that pops up: the take-off plan was judged on the radar on at take-off only; the page counts
    # both at their times (the flight metric's looks)
    popup = small(mission={"max_detection_probability": LIMIT}, planner=FIXED_BUDGET)
    data = scenario_json(popup)
    data["radars"].append({"position": [600.0, 250.0], "range": 80.0, "appears_at": 20.0})
    shown = client.post("/api/plan", json={"scenario": data, "seed": 0}).json()
    scn = rf.Scenario.from_dict(copy.deepcopy(data))
    prep = prepare_mission(scn, seed=0)
    assert shown["timed"] and len(prep.plan.info["p_seen_per_radar"]) == 1
    metric = detection_metrics(prep.world, perfect_flight_log(prep.trajectory, scn))
    assert shown["p_seen"] == pytest.approx(metric["detection_probability"], abs=1e-12)
    assert np.allclose(
        shown["p_seen_per_radar"], metric["detection_probability_per_radar"], rtol=0.0, atol=1e-12
    )
    assert len(shown["p_seen_per_radar"]) == 2 and shown["p_seen_per_radar"][1] > 0.0


def test_two_clients_at_once_get_their_own_answers(client: Any, ridge: dict[str, Any]) -> None:
    a = copy.deepcopy(ridge)
    b = copy.deepcopy(ridge)
    b["radars"][0]["position"] = [600.0, 250.0]
    b["radars"][0]["range"] = 300.0
    alone = {
        k: client.post("/api/view", json={"scenario": s, "altitude": 120.0}).json()
        for k, s in (("a", a), ("b", b))
    }
    got: dict[str, list[str]] = {"a": [], "b": []}

    def run(key: str, scn: dict[str, Any]) -> None:
        for _ in range(4):
            got[key].append(
                client.post("/api/view", json={"scenario": scn, "altitude": 120.0}).json()["coverage"][
                    "codes"
                ]
            )

    threads = [threading.Thread(target=run, args=("a", a)), threading.Thread(target=run, args=("b", b))]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert alone["a"]["coverage"]["codes"] != alone["b"]["coverage"]["codes"]
    for key in "ab":
        assert got[key] == [alone[key]["coverage"]["codes"]] * 4


def test_saved_toml_loads_to_the_same_scenario(client: Any, tmp_path: Path) -> None:
    for name in ("ridge", "ridge_geo", "theatre"):
        scn = rf.load_scenario(ROOT / "scenarios" / f"{name}.toml")
        data = scenario_json(scn)
        data["radars"][0]["appears_at"] = 12.5
        data["radars"][0]["velocity"] = [1.5, -2.0]
        r = client.post("/api/save", json={"scenario": data})
        assert r.status_code == 200 and "attachment" in r.headers["content-disposition"]
        path = tmp_path / f"{name}.toml"
        path.write_text(r.text)
        assert scenario_json(rf.load_scenario(path)) == data


def test_export_plan_parses_as_qgroundcontrol(client: Any) -> None:
    data = _fixed(scenario_json(rf.load_scenario(ROOT / "scenarios" / "ridge_geo.toml")))
    r = client.post("/api/export", json={"scenario": data, "seed": 0, "format": "plan"})
    assert r.status_code == 200, r.text
    plan = json.loads(r.content)
    check_plan(plan)
    assert (client.out_dir / "ridge_geo.plan").read_bytes() == r.content
    # the same file radarfly export writes for that scenario and seed
    from radarfly.serve.planning import PlanCache, export_route, prepare

    scn = rf.Scenario.from_dict(copy.deepcopy(data))
    prep = prepare(scn, 0, rf.World.from_scenario(scn), PlanCache())
    alone = export_route(prep, "plan", client.out_dir / "alone")
    assert json.loads(alone.read_text())["mission"]["items"] == plan["mission"]["items"]
    # without [geo] the one-line reason
    r = client.post("/api/export", json={"scenario": scenario_json(rf.load_scenario(RIDGE)), "format": "kml"})
    assert r.status_code == 422 and r.json()["error"]["field"] == "geo"


def test_flight_cancels_and_a_failure_gives_its_reason(client: Any, monkeypatch: pytest.MonkeyPatch) -> None:
    import radarfly.sim.loop as loop

    # progress at every considered step, and the cancel sent at once: the flight stops within its first
    # steps however fast this machine flies it (no race against the wall clock)
    monkeypatch.setattr(loop, "PROGRESS_PERIOD_S", 0.0)
    small = scenario_json(rf.Scenario.from_dict(copy.deepcopy(SMALL_SCENARIO)))
    r = client.post("/api/fly", json={"scenario": small, "controller": "nope"})
    assert r.status_code == 400 and "unknown controller" in r.json()["error"]["message"]
    job = client.post("/api/fly", json={"scenario": small, "controller": "lpv-mpc-itasmc"}).json()
    assert client.post(f"/api/fly/{job['id']}/cancel").status_code == 200
    events = []
    with client.stream("GET", f"/api/fly/{job['id']}/events") as s:
        for line in s.iter_lines():
            if line.startswith("data: "):
                events.append(json.loads(line[6:]))
    assert events[-1]["state"] == "cancelled" and events[-1]["t"] < events[-1]["duration"]
    assert client.get("/api/fly/0000/events").status_code == 404


def test_flight_streams_progress_and_ends_with_the_flown_metrics(client: Any) -> None:
    data = copy.deepcopy(SMALL_SCENARIO)
    data["planner"] = {**data["planner"], "max_iterations": 300, "time_budget_s": 60.0}
    small = scenario_json(rf.Scenario.from_dict(copy.deepcopy(data)))
    job = client.post("/api/fly", json={"scenario": small, "controller": "pid", "seed": 0}).json()
    events = []
    with client.stream("GET", f"/api/fly/{job['id']}/events") as s:
        for line in s.iter_lines():
            if line.startswith("data: "):
                events.append(json.loads(line[6:]))
    end = events[-1]
    assert end["state"] == "done", end
    assert any(e["state"] == "running" for e in events) or len(events) == 1
    flown = rf.fly(rf.Scenario.from_dict(data), controller="pid", seed=0)
    m = end["result"]["metrics"]
    assert m["detected_steps"] == flown.metrics["detected_steps"]
    assert m["detection_probability"] == pytest.approx(flown.metrics["detection_probability"])
    assert end["result"]["xyz"][-1] == pytest.approx(flown.log.pos[-1].tolist(), abs=0.01)


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _children(pid: int) -> list[int]:
    out = []
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if int(fields[1]) == pid:
            out.append(int(stat.parent.name))
    return out


def test_ctrl_c_stops_the_server_and_leaves_no_process(tmp_path: Path) -> None:
    env = dict(os.environ, PYTHONPATH=str(ROOT / "src"))
    cmd = [sys.executable, "-m", "radarfly.commands.cli", "serve", str(RIDGE), "--out", str(tmp_path)]
    proc = subprocess.Popen(
        cmd + ["--port", "0"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env
    )
    try:
        line = proc.stdout.readline() if proc.stdout else ""
        assert line.startswith("radarfly serve: http://127.0.0.1:"), line
        port = int(line.split(":")[3].split("/")[0])
        import httpx

        base = f"http://127.0.0.1:{port}"
        scn = httpx.get(base + "/api/initial", timeout=60).json()["scenario"]
        job = httpx.post(base + "/api/fly", json={"scenario": scn, "controller": "pid"}, timeout=120).json()
        events: list[str] = []

        def listen() -> None:  # an open event stream of a running flight while the server stops
            try:
                with httpx.stream("GET", f"{base}/api/fly/{job['id']}/events", timeout=60) as s:
                    events.extend(line for line in s.iter_lines() if line.startswith("data"))
            except httpx.HTTPError as exc:
                events.append(repr(exc))

        listener = threading.Thread(target=listen, daemon=True)
        listener.start()
        time.sleep(1.0)
        children = _children(proc.pid)
        proc.send_signal(signal.SIGINT)
        rc = proc.wait(timeout=15)
        listener.join(timeout=5)
    finally:
        if proc.poll() is None:
            proc.kill()
    stderr = proc.stderr.read() if proc.stderr else ""
    assert rc in (0, 130)  # 130: the conventional exit of a process stopped by SIGINT
    assert "Traceback" not in stderr, stderr
    assert events and events[-1].startswith("data"), events  # the stream ended, not cut
    assert not [c for c in children if Path(f"/proc/{c}").exists()]
    with pytest.raises(OSError):
        socket.create_connection(("127.0.0.1", port), timeout=1).close()
    # a port in use: one line, exit 1, no traceback
    taken = socket.socket()
    taken.bind(("127.0.0.1", _free_port()))
    taken.listen()
    r = subprocess.run(
        cmd + ["--port", str(taken.getsockname()[1])], capture_output=True, text=True, env=env, timeout=60
    )
    taken.close()
    assert r.returncode == 1 and "cannot listen on 127.0.0.1" in r.stderr, r.stderr
    assert "Traceback" not in r.stderr and len(r.stderr.strip().splitlines()) == 1


def test_toml_upload_is_validated(client: Any) -> None:
    text = RIDGE.read_text().replace("range = 220.0", "range = -1.0")
    r = client.post("/api/load", json={"toml": text})
    assert r.status_code == 422 and r.json()["error"]["field"] == "radars[0].range"
    good = client.post("/api/load", json={"toml": RIDGE.read_text()}).json()["scenario"]
    assert good == scenario_json(rf.load_scenario(RIDGE))
    assert tomllib.loads(RIDGE.read_text())["name"] == good["name"]


def test_view_at_a_time_moves_and_switches_the_radars(client: Any, ridge: dict[str, Any]) -> None:
    data = copy.deepcopy(ridge)
    data["radars"][1]["velocity"] = [3.0, -2.0]  # R2 moves
    data["radars"][3]["appears_at"] = 40.0  # R4 pops up
    scn = rf.Scenario.from_dict(copy.deepcopy(data))
    world = rf.World.from_scenario(scn)
    for t in (0.0, 30.0, 60.0):
        body = client.post("/api/view", json={"scenario": data, "altitude": 100.0, "t": t}).json()
        r2, r4 = body["radars"][1], body["radars"][3]
        assert [r2["x"], r2["y"]] == pytest.approx(
            world.radars[1].xy_at(np.asarray(t), world.bounds).tolist()
        )
        assert r4["on"] == (t >= 40.0) and r2["on"]
        expect = coverage_slice(world, slice_points(world, 100.0, "z"), t)
        assert np.array_equal(
            np.frombuffer(base64.b64decode(body["coverage"]["codes"]), np.uint8), expect.ravel()
        )


def test_scene_holds_the_worlds_traces_and_the_route(client: Any, ridge: dict[str, Any]) -> None:
    route = [[50.0, 50.0, 20.0], [500.0, 520.0, 190.0], [950.0, 950.0, 30.0]]
    fig = client.post("/api/scene", json={"scenario": ridge, "route": route}).json()
    names = [t.get("name") for t in fig["data"]]
    assert "planned" in names and "start" in names and "goal" in names
    assert sum(1 for t in fig["data"] if t["type"] == "surface") == 1  # the terrain
    assert sum(1 for n in names if n and n.endswith("coverage (visible)")) == 5
    planned = fig["data"][names.index("planned")]

    def values(v: Any) -> np.ndarray:  # plotly's JSON packs arrays as {"dtype", "bdata" (base64)}
        return (
            np.frombuffer(base64.b64decode(v["bdata"]), v["dtype"]) if isinstance(v, dict) else np.asarray(v)
        )

    assert np.allclose(np.column_stack([values(planned[k]) for k in "xyz"]), route)
    assert fig["layout"]["scene"]["zaxis"]["range"] == [0.0, 200.0]


def test_failed_plan_answers_its_one_line_reason(client: Any, ridge: dict[str, Any]) -> None:
    data = copy.deepcopy(ridge)
    data["planner"].pop("max_samples", None)  # the anytime mode (ridge.toml carries a work budget)
    data["planner"]["time_budget_s"] = 1e-4  # the set-up alone takes longer: rf.plan raises PlanningError
    r = client.post("/api/plan", json={"scenario": data})
    with pytest.raises(rf.PlanningError):
        rf.plan(rf.Scenario.from_dict(copy.deepcopy(data)), seed=0)
    message = r.json()["error"]["message"]
    assert r.status_code == 409 and "\n" not in message
    assert message.startswith("planning failed: ") and "budget" in message


def test_a_streamed_body_over_the_limit_is_cut_off(client: Any) -> None:
    def chunks() -> Any:
        for _ in range(30):
            yield b" " * 65_536  # 1.9 MB with no content-length: refused once 1 MB has arrived

    r = client.post("/api/validate", content=chunks(), headers={"Content-Type": "application/json"})
    assert r.status_code == 413 and "over 1,000,000 bytes" in r.json()["error"]["message"]
