"""The replanner when the safety filter holds the vehicle back (issue 13): the tracking-error trigger, the
take-over from the vehicle's own state, and the start's own margin.

Flights on small flat layouts (the threat experiment's builder): the pop-up close ahead of the threat
experiment, a pop-up whose margin covers the start, and a pop-up on top of the vehicle. Before this fix the
first two stalled short of the goal with the replanner and the filter (the plan was re-made at zero margin,
where the filter does not let the vehicle go), and the third too (the reference ran on while the filter
held the vehicle, and the replanner, checking from the reference's position, kept the plan). The take-off
plans see no radar (a straight line, no search), so the outcomes do not depend on the machine's load.
"""

from __future__ import annotations

import numpy as np
import pytest

from radarfly.experiments.threats import flat_threat_scenario, threat_layouts
from radarfly.pipeline import fly_prepared, prepare_mission
from radarfly.planning.replan import LATENCY_S, STATE_DECIMALS, Replanner
from radarfly.planning.takeover import start_margin, tracking_bound
from radarfly.planning.timed import detected_at
from radarfly.vehicle.state import QuadState
from radarfly.world import World

BOUNDS = [[0.0, 500.0], [0.0, 300.0], [0.0, 100.0]]


def popup(x: float, appears_at: float, name: str = "held") -> object:
    radar = {"name": "P", "position": [x, 150.0], "range": 60.0, "appears_at": appears_at}
    return flat_threat_scenario(name, BOUNDS, [radar], [30, 150, 20], [470, 150, 20], max_samples=300)


def close_ahead() -> object:
    return dict(threat_layouts(quick=True))["pop-up close ahead"]


def near_start() -> object:
    # on at 0.5 s, its coverage's edge 10 m ahead of the vehicle (x = 40 m): the start is inside its margin
    return popup(100.0, 0.5, "near-start")


def _fly(scn, replan: bool, cbf: bool):
    prep = prepare_mission(scn, 0).with_replan(replan)
    if not cbf:
        prep = prep.with_config({"cbf": {"enabled": False}})
    return fly_prepared(prep)


def test_tracking_bound_is_the_braking_distance_at_cruise():
    scn = near_start()
    v, a = scn.trajectory.v_max, scn.trajectory.a_max
    assert tracking_bound(scn) == pytest.approx(v * v / (2 * a), rel=1e-12)


def test_start_margin_against_the_sphere_distance():
    scn = near_start()
    world = World.from_scenario(scn)
    p = np.array([33.0, 150.0, 20.0])
    # the antenna at (100, 150, mast) on flat ground at 0 m: |p - a| - R - buffer - slack, clipped
    mast = world.radars[0].mast
    d = float(np.linalg.norm(p - [100.0, 150.0, mast])) - 60.0
    got = start_margin(world, [0], p, 1.0, 10.0, 2.5)
    assert got == pytest.approx(np.clip(d - 2.5 - 0.5, 0.0, 10.0), abs=1e-9)
    assert start_margin(world, [0], p, 0.2, 10.0, 2.5) == 10.0  # not on yet: the full margin
    assert start_margin(world, [], p, 1.0, 10.0, 2.5) == 10.0
    assert start_margin(world, [0], np.array([100.0, 150.0, 20.0]), 1.0, 10.0, 2.5) == 0.0


def test_a_held_vehicle_is_replanned_from_its_own_state_continuously():
    scn = near_start()
    prep = prepare_mission(scn, 0)
    ref0 = prep.trajectory
    rp = Replanner(scn, prep.world, prep.plan.waypoints, ref0, prep.replan)
    t = 25.0
    p_ref = ref0.sample(t).pos
    assert p_ref[0] > 230.0  # 30 m behind it is past the coverage (x < 160 m on the route) and its margin
    # the vehicle 30 m behind its reference (beyond the bound), drifting at (1, 0.5, 0) m/s, yaw 0.3
    pos = p_ref - np.array([30.0, 0.0, 0.0])
    vel = np.array([1.0, 0.5, 0.0])
    state = QuadState(pos=pos, vel=vel, euler=np.array([0.0, 0.0, 0.3]))
    rp._known = {0}  # the pop-up is already known: only the tracking error can trigger
    new = rp.poll(t, state)
    ev = rp.records()[-1]
    assert ev["cause"].startswith("tracking") and ev["from_vehicle"] and ev["adopted"], ev
    # the replanner reads the state rounded (STATE_DECIMALS): the error and the start are the rounded ones
    read = np.round(pos, STATE_DECIMALS[0])
    assert np.abs(read - pos).max() <= 0.5 * 10.0 ** -STATE_DECIMALS[0] + 1e-12
    assert ev["tracking_error_m"] == pytest.approx(float(np.linalg.norm(read - p_ref)), abs=1e-12)
    assert ev["tracking_error_m"] == pytest.approx(30.0, abs=1e-4)
    assert new is not None and new is rp.reference
    t_j = ev["t_join"]
    assert t_j == pytest.approx(t + LATENCY_S)
    # before the junction the old reference; at it the vehicle's predicted state (p + v (t_j - t), v, 0)
    np.testing.assert_allclose(new.sample(t - 0.5).pos, ref0.sample(t - 0.5).pos, atol=1e-12)
    at = new.sample_many(np.array([t_j]))
    np.testing.assert_allclose(at[0][0], read + (t_j - t) * vel, rtol=0, atol=1e-9)
    np.testing.assert_allclose(at[1][0], vel, rtol=0, atol=1e-9)
    np.testing.assert_allclose(at[2][0], np.zeros(3), rtol=0, atol=1e-9)
    assert at[3][0] == pytest.approx(0.3, abs=1e-9)
    # just after it the reference moves on continuously from there (no jump back to the old reference)
    h = 1e-6
    after = new.sample_many(np.array([t_j + h]))
    assert np.linalg.norm(after[0][0] - at[0][0]) < 1e-4 and np.linalg.norm(after[1][0] - vel) < 1e-4
    # and ends at the goal, the new plan starting where the vehicle will be
    np.testing.assert_allclose(new.sample(new.duration).pos, scn.mission.goal, atol=0.5)
    np.testing.assert_allclose(rp.path[0], read + LATENCY_S * vel, atol=1e-9)
    # within the bound no tracking replan: the same vehicle 1 m off its reference
    rp2 = Replanner(scn, prep.world, prep.plan.waypoints, ref0, prep.replan)
    rp2._known = {0}
    near = QuadState(pos=p_ref + [1.0, 0.0, 0.0], vel=vel, euler=np.zeros(3))
    rp2.poll(t, near)
    (ev2,) = rp2.records()  # the watchdog's check only (25 s since take-off), from the reference's state
    assert ev2["cause"] == "watchdog" and not ev2["from_vehicle"]
    assert ev2["tracking_error_m"] == pytest.approx(
        float(np.linalg.norm(np.round(near.pos, STATE_DECIMALS[0]) - p_ref)), abs=1e-12
    )


@pytest.mark.parametrize("make", [close_ahead, near_start], ids=["close-ahead", "near-start"])
def test_held_back_by_the_filter_the_flight_still_reaches_the_goal_undetected(make):
    scn = make()
    world = World.from_scenario(scn)
    both = _fly(scn, True, True)
    assert both.ok and both.metrics["reached_goal"], both.info["replans"]
    assert both.metrics["detected_steps"] == 0
    assert int(detected_at(world, both.log.pos, both.log.t).sum()) == 0
    # the replan of the appearance is adopted at a margin the held start still has, not at zero
    first = next(e for e in both.info["replans"] if e["cause"].startswith("appeared"))
    assert first["adopted"] and "margin" in first["note"] and "margin 0 m" not in first["note"]
    # the filter alone holds the vehicle out but never gets it to the goal; with neither it is detected
    alone = _fly(scn, False, True)
    assert alone.metrics["detected_steps"] == 0 and not alone.metrics["reached_goal"]
    neither = _fly(scn, False, False)
    assert int(detected_at(world, neither.log.pos, neither.log.t).sum()) > 100


def test_a_pop_up_on_top_of_the_vehicle_is_left_and_the_goal_reached():
    # on at 1 s, 28.5 m from the vehicle (inside its coverage: unavoidable): the filter pushes the vehicle
    # out backwards while the reference runs on across the coverage; the tracking trigger replans from the
    # vehicle's state once it is out
    scn = popup(60.0, 1.0, "on-top")
    world = World.from_scenario(scn)
    res = _fly(scn, True, True)
    assert res.ok and res.metrics["reached_goal"], res.info["replans"]
    took = [e for e in res.info["replans"] if e["adopted"]]
    assert took and took[0]["cause"].startswith("tracking") and took[0]["from_vehicle"]
    assert took[0]["tracking_error_m"] > tracking_bound(scn)
    # every detected step is before the vehicle first got out (the encounter is the unavoidable kind), and
    # the plan it was given from there is flown undetected
    det = detected_at(world, res.log.pos, res.log.t)
    (enc,) = res.info["encounters"]
    assert enc["unavoidable"] and enc["detected_steps"] == int(det.sum()) > 0
    assert res.log.t[det].max() <= enc["t0"] + enc["time_to_exit_s"] + 1e-9
    assert not det[res.log.t >= took[0]["t_join"]].any()
