"""Risk as a budget: ``[mission] max_detection_probability``, the constrained search, its exact check against
the flight metric on a perfect flight, the remaining budget of a replan, the infeasible limit on the CLI."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pytest

import radarfly as rf
from radarfly.commands import cli
from radarfly.errors import PlanningError, ScenarioError
from radarfly.planning.risk_budget import (
    FINAL_SHARE,
    MAX_SEARCHES,
    PROBE_SHARE,
    RESERVE,
    flight_times,
    remaining_limit,
)
from radarfly.scenario import Scenario
from radarfly.sim import FlightLog
from radarfly.world import World
from radarfly.world.flight_detection import detection_metrics, reference_euler

ROOT = Path(__file__).resolve().parents[1]


def small(**sections: Any) -> Scenario:
    """Flat 800 x 400 m, one radar across the straight line (Swerling 1, a look every 2 s), a work budget."""
    data: dict[str, Any] = {
        "name": "risk-budget-small",
        "world": {"bounds": [[0.0, 800.0], [0.0, 400.0], [0.0, 120.0]]},
        "radars": [{"position": [400.0, 150.0], "range": 80.0, "scan_period": 2.0, "swerling": 1}],
        "mission": {"start": [40.0, 200.0, 20.0], "goal": [760.0, 200.0, 20.0], "margin": 10.0},
        "planner": {"time_budget_s": 2.0, "max_iterations": 100, "step_size": 40.0},
    }
    for key, value in sections.items():
        data[key] = {**data.get(key, {}), **value} if isinstance(value, dict) else value
    return Scenario.from_dict(data)


def test_the_limit_field() -> None:
    assert small().mission.max_detection_probability is None
    assert small(mission={"max_detection_probability": 0.05}).mission.max_detection_probability == 0.05
    for bad in (0.0, 1.0, -0.1, 1.5, "often"):
        with pytest.raises(ScenarioError) as err:
            small(mission={"max_detection_probability": bad})
        assert err.value.field == "mission.max_detection_probability"


def test_remaining_limit_keeps_the_whole_flight_within_the_limit() -> None:
    assert remaining_limit(0.1, 0.0) == pytest.approx(0.1)
    for limit, so_far in ((0.1, 0.05), (0.5, 0.2), (0.01, 0.009)):
        rest = remaining_limit(limit, so_far)
        # independent looks: P(seen over the whole flight) = 1 - (1 - P_so_far)(1 - P_rest) = the limit
        assert 1.0 - (1.0 - so_far) * (1.0 - rest) == pytest.approx(limit, rel=1e-12)
    assert remaining_limit(0.1, 0.2) < 0.0  # already spent
    assert remaining_limit(0.1, 1.0) == -np.inf


def perfect_flight_log(traj: Any, scn: Scenario) -> FlightLog:
    """A perfect flight's log of ``traj``: its samples at the sim's times, the perfect tracker's attitude."""
    t = flight_times(traj, scn)
    pos, _vel, acc, yaw, _rate = traj.sample_many(t)
    log = FlightLog.empty(len(t), float(scn.controller.model_dump().get("dt") or 0.01))
    log.t[:] = t
    log.pos[:] = pos
    log.euler[:] = reference_euler(acc, yaw)
    return log


LIMIT = 0.05
#: the small world placed on the globe (for the export)
ORIGIN = [35.96, -83.92, 270.0]


@pytest.fixture(scope="module")
def limited() -> tuple[Scenario, World, Any]:
    """The small world under a 0.05 limit, its constrained plan."""
    scn = small(mission={"max_detection_probability": LIMIT}, geo={"origin": ORIGIN})
    world = World.from_scenario(scn)
    return scn, world, rf.plan(scn, seed=0, world=world)


def test_constrained_plan_meets_the_limit_and_its_p_seen_is_the_flight_metric(
    limited: tuple[Scenario, World, Any],
) -> None:
    limit = LIMIT
    scn, world, plan = limited
    base = small(geo={"origin": ORIGIN})
    shortest = rf.plan(base, seed=0, world=world)
    short_p = detection_metrics(world, perfect_flight_log(shortest.trajectory(base, world), base))
    assert short_p["detection_probability"] > limit  # the shortest route skims the coverage
    info = plan.info
    assert info["max_detection_probability"] == limit
    assert info["risk_target"] == pytest.approx(RESERVE * limit)
    assert info["p_seen"] <= info["risk_target"] and info["risk_reserve_met"]
    assert len(info["risk_search"]) >= 2 and info["risk_search"][0]["weight"] == 0.0
    assert plan.length > shortest.length
    # the plan's P(seen) is the flight metric of a perfect flight of its trajectory, bit for bit
    metric = detection_metrics(world, perfect_flight_log(plan.trajectory(scn, world), scn))
    assert info["p_seen"] == metric["detection_probability"]
    assert info["p_seen_per_radar"] == metric["detection_probability_per_radar"]
    # the returned route is the shortest of the searched routes that meet the target
    meeting = [r["length"] for r in info["risk_search"] if r["p_seen"] <= info["risk_target"]]
    assert plan.length == pytest.approx(min(meeting))


def test_a_work_budget_search_is_the_same_plan_twice_within_three_budgets_of_samples() -> None:
    samples = 120
    scn = small(mission={"max_detection_probability": LIMIT}, planner={"max_samples": samples})
    world = World.from_scenario(scn)
    a, b = rf.plan(scn, seed=3, world=world), rf.plan(scn, seed=3, world=world)
    np.testing.assert_array_equal(a.waypoints, b.waypoints)
    assert a.info["p_seen"] == b.info["p_seen"] <= RESERVE * LIMIT
    search = a.info["risk_search"]
    assert [r["share"] for r in search[:-1]] == [PROBE_SHARE] * (len(search) - 1)
    assert search[-1]["share"] == FINAL_SHARE and search[-1]["weight"] == a.info["risk_weight"] > 0.0
    # each plan drew its share of the samples: the probes 0.4, the final all of them; 3 budgets at most
    assert [r["samples"] for r in search] == [round(r["share"] * samples) for r in search]
    assert sum(r["samples"] for r in search) <= (MAX_SEARCHES * PROBE_SHARE + FINAL_SHARE) * samples
    assert MAX_SEARCHES * PROBE_SHARE + FINAL_SHARE == pytest.approx(3.0)


def test_export_writes_the_routes_p_seen_and_the_limit(
    limited: tuple[Scenario, World, Any], tmp_path: Path
) -> None:
    import json
    import xml.etree.ElementTree as ET

    from radarfly.export.planned import planned_route, write_route
    from radarfly.pipeline import prepare_mission

    scn, world, plan = limited
    planned = planned_route(prepare_mission(scn, seed=0, world=world, plan=plan))
    p_seen = plan.info["p_seen"]
    want = f"P(seen at least once) {p_seen:.3g}"
    qgc = json.loads(write_route(planned, "plan", tmp_path / "m.plan").read_text())
    assert qgc["risk"]["p_seen"] == p_seen and qgc["risk"]["max_detection_probability"] == LIMIT
    assert qgc["risk"]["p_seen_per_radar"] == plan.info["p_seen_per_radar"]
    assert want in qgc["description"] and "max_detection_probability = 0.05" in qgc["description"]
    geo = json.loads(write_route(planned, "geojson", tmp_path / "m.geojson").read_text())
    route = next(f for f in geo["features"] if f["properties"]["kind"] == "route")["properties"]
    assert route["p_seen"] == p_seen and route["max_detection_probability"] == LIMIT
    assert route["description"] == qgc["description"]
    kml = ET.parse(write_route(planned, "kml", tmp_path / "m.kml")).getroot()
    ns = {"k": "http://www.opengis.net/kml/2.2"}
    first = kml.find("k:Document/k:Placemark", ns)
    assert first is not None and first.findtext("k:description", namespaces=ns) == qgc["description"]


def test_an_infeasible_limit_raises_with_the_least_p_seen() -> None:
    scn = small(mission={"max_detection_probability": 1e-9})
    with pytest.raises(PlanningError) as err:
        rf.plan(scn, seed=0)
    msg = err.value.reason
    assert "mission.max_detection_probability = 1e-09" in msg and "least P(seen) reached" in msg
    least = err.value.partial
    assert isinstance(least, dict) and least["p_seen"] > 1e-9
    assert f"{least['p_seen']:.3g}" in msg and f"route {least['least'].length:.0f} m" in msg


@pytest.mark.parametrize("command", ["plan", "fly"])
def test_cli_infeasible_limit_on_ridge_is_one_line_and_exit_1(
    command: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    text = (ROOT / "scenarios" / "ridge_risk.toml").read_text()
    text = text.replace("margin = 10.0 ", "max_detection_probability = 1e-9\nmargin = 10.0 ", 1)
    path = tmp_path / "ridge_limit.toml"
    path.write_text(text)
    assert rf.load_scenario(path).mission.max_detection_probability == 1e-9
    code = cli.main([command, str(path), "--no-figures", "--budget", "1", "--out", str(tmp_path / "o")])
    err = capsys.readouterr().err
    assert code == 1
    lines = [line for line in err.splitlines() if line.strip()]
    assert len(lines) == 1 and "Traceback" not in err
    assert lines[0].startswith("radarfly: planning failed: no route within mission.max_detection_probability")
    assert "least P(seen) reached" in lines[0]


def popup_under_limit(limit: float) -> Scenario:
    """A scanning still radar beside the start, a scanning pop-up across the route at t = 4 s."""
    from radarfly.experiments.threats import flat_threat_scenario

    radars = [
        {"name": "S", "position": [80.0, 230.0], "range": 40.0, "scan_period": 2.0, "swerling": 1},
        {"name": "P", "position": [250.0, 150.0], "range": 60.0, "appears_at": 4.0, "scan_period": 2.0},
    ]
    return flat_threat_scenario(
        "popup-limit",
        [[0, 500], [0, 300], [0, 100]],
        radars,
        [30, 150, 20],
        [470, 150, 20],
        mission={
            "start": [30, 150, 20],
            "goal": [470, 150, 20],
            "clearance": 10.0,
            "margin": 10.0,
            "max_detection_probability": limit,
        },
    )


@pytest.mark.parametrize("limit", [0.999, 1e-6])
def test_a_replan_plans_the_rest_within_the_remaining_budget(limit: float) -> None:
    from radarfly.pipeline import prepare_mission
    from radarfly.planning.replan import Replanner
    from radarfly.planning.risk_budget import route_detection
    from radarfly.planning.timed import sub_world

    scn = popup_under_limit(limit)
    # the take-off plan is unconstrained here (the limit is the replanner's under test)
    free = scn.with_updates(mission={"max_detection_probability": None})
    prep = prepare_mission(free, 0)
    rep = Replanner(scn, prep.world, prep.plan.waypoints, prep.trajectory, seed=0)
    new = rep.poll(4.0)
    assert new is not None
    event = rep.records()[-1]
    assert event["adopted"] and event["cause"].startswith("appeared")
    so_far, rest, budget = event["p_seen_so_far"], event["p_seen_rest"], event["rest_limit"]
    assert so_far > 0.0  # the still radar has looked before the junction
    assert budget == pytest.approx(remaining_limit(limit, so_far), rel=1e-12)
    # the rest's P(seen) from the looks along the new reference: the whole flight's, less the part flown
    whole = route_detection(sub_world(prep.world, [0, 1]), new, scn).p_seen
    assert 1.0 - (1.0 - so_far) * (1.0 - rest) == pytest.approx(whole, rel=1e-9, abs=1e-12)
    if limit > 0.5:  # room to spare: the whole flight within the limit
        assert not event["risk_breach"] and whole <= limit
    else:  # the flight has already spent more than the limit: the least-risk rest, the breach logged
        assert budget < 0.0 and event["risk_breach"] and "risk budget breached" in event["note"]
