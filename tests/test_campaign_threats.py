"""Campaigns with threats (issue 13 item 7): the drawn pop-ups and movers, and the encounter classification
against hand-made logs (closed forms of the braking distance and of the time to get out)."""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest

import radarfly as rf
from radarfly.campaign import CampaignSpec, random_scenario
from radarfly.scenario import Scenario
from radarfly.sim.encounters import encounter_columns, encounters, filter_a_max
from radarfly.world import Radar, Terrain, World

BOUNDS = [[0.0, 1000.0], [0.0, 1000.0], [0.0, 200.0]]


def test_threats_are_drawn_after_the_rest_and_every_drawn_mission_loads():
    plain, spec = CampaignSpec(), CampaignSpec(threats=True, n_popups=(1, 2), n_movers=(1, 1))
    counts = {"P": 0, "M": 0}
    for i in range(12):
        d0, _ = random_scenario(7, i, plain)
        d1, params = random_scenario(7, i, spec)
        n0 = len(d0["radars"])
        assert d1["radars"][:n0] == d0["radars"]  # the mission without threats is unchanged
        assert d1["disturbance"] == d0["disturbance"] and d1["mission"] == d0["mission"]
        extra = d1["radars"][n0:]
        assert len(extra) == params["n_popups"] + params["n_movers"]
        scn = Scenario.from_dict(d1)  # loads: nothing covers the start at t = 0, movers start inside
        start, goal = np.array(d1["mission"]["start"][:2]), np.array(d1["mission"]["goal"][:2])
        for r in extra:
            counts[r["name"][0]] += 1
            xy = np.array(r["position"])
            keep = r["range"] + 10.0 + 30.0
            assert np.linalg.norm(xy - start) > keep and np.linalg.norm(xy - goal) > keep
            if r["name"][0] == "P":
                assert r["appears_at"] > 0.0 and "velocity" not in r
            else:
                speed = math.hypot(*r["velocity"])
                assert 2.0 <= speed <= 5.0
                # it drives across the route: its velocity points at the start -> goal line
                u = (goal - start) / np.linalg.norm(goal - start)
                side = u[0] * (xy - start)[1] - u[1] * (xy - start)[0]
                turn = u[0] * r["velocity"][1] - u[1] * r["velocity"][0]
                assert np.sign(turn) == -np.sign(side)
        assert World.from_scenario(scn).has_timed_radars
    assert counts["P"] >= 12 and counts["M"] >= 10


def fake_log(t: np.ndarray, pos: np.ndarray, vel: np.ndarray) -> SimpleNamespace:
    return SimpleNamespace(t=t, pos=pos, vel=vel, dt=float(t[1] - t[0]))


def test_encounter_classification_is_the_braking_distance_rule():
    a_max = filter_a_max(rf.VehicleParams())
    g = rf.VehicleParams().g
    assert a_max == pytest.approx(g * math.tan(math.radians(35.0)) * math.cos(math.pi / 8), rel=1e-12)
    world = World(
        Terrain.flat(0.0),
        [
            Radar("S", 100.0, 100.0, 50.0),  # on from take-off: no encounter
            Radar("P", 500.0, 500.0, 100.0, appears_at=10.0),
            Radar("Q", 800.0, 800.0, 60.0, appears_at=500.0),  # after the flight: not met
        ],
        BOUNDS,
    )
    dt = 0.01
    t = np.arange(0.0, 45.0, dt)
    v = 8.0
    braking = v * v / (2.0 * a_max)
    threshold = 100.0 + 10.0 + braking
    for dist, unavoidable in ((threshold - 1.0, True), (threshold + 1.0, False)):
        # flying west at 8 m/s, at `dist` from the antenna (z 10 m, as the antenna) when P appears at t = 10
        x = 500.0 + dist + v * (10.0 - t)
        pos = np.column_stack([x, np.full_like(t, 500.0), np.full_like(t, 10.0)])
        vel = np.tile([-v, 0.0, 0.0], (len(t), 1))
        found = encounters(world, fake_log(t, pos, vel), margin=10.0, a_max=a_max)
        assert [e["radar"] for e in found] == ["P"]
        e = found[0]
        assert e["distance_m"] == pytest.approx(dist, abs=1e-6)
        assert e["threshold_m"] == pytest.approx(threshold, abs=1e-9)
        assert e["unavoidable"] is unavoidable
        # it flies through the whole sphere: inside while |x - 500| <= 100 after t = 10
        inside = (np.abs(x - 500.0) <= 100.0) & (t >= 10.0)
        assert e["detected_steps"] == int(inside.sum())
        if unavoidable:
            enter = (dist - 100.0) / v  # s after t0 (0 < ... since dist > R)
            exit_expected = enter + 200.0 / v
            assert e["time_to_exit_s"] == pytest.approx(exit_expected, abs=2 * dt)
        else:
            assert math.isnan(e["time_to_exit_s"])
    cols = encounter_columns(found)
    assert cols["encounters"] == 1 and cols["encounters_unavoidable"] == 0
    assert cols["avoidable_detected_steps"] == found[0]["detected_steps"] > 0


def test_a_pop_up_that_appears_round_the_vehicle_is_unavoidable_and_timed_out():
    world = World(Terrain.flat(0.0), [Radar("P", 500.0, 500.0, 100.0, appears_at=5.0)], BOUNDS)
    dt = 0.01
    t = np.arange(0.0, 20.0, dt)
    x = np.where(t < 5.0, 520.0, 520.0 + 10.0 * (t - 5.0))  # flees east at 10 m/s from 20 m off the mast
    pos = np.column_stack([x, np.full_like(t, 500.0), np.full_like(t, 10.0)])
    vel = np.column_stack([np.where(t < 5.0, 0.0, 10.0), np.zeros_like(t), np.zeros_like(t)])
    (e,) = encounters(world, fake_log(t, pos, vel), margin=10.0, a_max=6.0)
    assert e["unavoidable"] and e["distance_m"] == pytest.approx(20.0, abs=1e-9)
    assert e["time_to_exit_s"] == pytest.approx(80.0 / 10.0, abs=2 * dt)


def test_the_flight_reports_a_pop_up_that_appears_on_top_of_the_vehicle():
    d = {
        "world": {"bounds": [[0.0, 400.0], [0.0, 200.0], [0.0, 120.0]]},
        "terrain": {"kind": "flat"},
        "radars": [{"name": "P", "position": [60.0, 100.0], "range": 50.0, "appears_at": 2.0}],
        "mission": {"start": [50.0, 100.0, 20.0], "goal": [350.0, 100.0, 20.0]},
        "planner": {"max_iterations": 300},
    }
    res = rf.fly(Scenario.from_dict(d), seed=1)
    (e,) = res.info["encounters"]
    assert e["radar"] == "P" and e["t0"] == 2.0 and e["unavoidable"]
    assert e["distance_m"] < 50.0 and e["detected_steps"] > 0
    det = res.log.detected
    assert not det[res.log.t < 2.0].any() and det[res.log.t >= 2.0][0]  # on over the vehicle at 2 s
    assert 0.0 < e["time_to_exit_s"] < 15.0  # the filter pushed it out (measured 3.1 s)
    # (whether it then reaches the goal is the replanner's: measured not, the vehicle held west of the
    # pop-up while the reference ran on through it)


def test_threats_are_aimed_at_the_route_given():
    # an L-shaped route: east along y = 150 for 40 s at 10 m/s, then north along x = 550
    def at(t: float) -> tuple[np.ndarray, np.ndarray]:
        if t <= 40.0:
            return np.array([150.0 + 10.0 * t, 150.0]), np.array([10.0, 0.0])
        return np.array([550.0, 150.0 + 10.0 * (t - 40.0)]), np.array([0.0, 10.0])

    route = (at, 80.0)
    spec = CampaignSpec(threats=True, n_popups=(2, 2), n_movers=(1, 1))
    pts = np.array([at(t)[0] for t in np.linspace(0.0, 80.0, 801)])
    checked = 0
    for i in range(8):
        d, params = random_scenario(5, i, spec, None, route)
        for r in d["radars"][int(params["n_radars"]) - int(params["n_popups"] + params["n_movers"]) :]:
            xy, rr = np.array(r["position"]), r["range"]
            if "appears_at" in r:  # within 0.8 ranges of the route, switched on while the vehicle flies it
                assert np.min(np.linalg.norm(pts - xy, axis=1)) <= 0.8 * rr + 1e-6
                assert 1.0 <= r["appears_at"] <= 0.7 * 80.0
            else:  # on a straight course that crosses the route
                v = np.array(r["velocity"]) / np.linalg.norm(r["velocity"])
                s = np.clip((pts - xy) @ v, 0.0, None)
                miss = np.linalg.norm(pts - (xy + s[:, None] * v), axis=1)
                assert np.min(miss) < 1.0
            checked += 1
    assert checked >= 16
