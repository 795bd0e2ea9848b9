"""Online replanning (issue 13, item 3): the C^2 junction, time-indexed validity, the splice, and flights
against a pop-up across the route, a radar driving across it at 4 m/s and a pop-up among ridge's radars.

Every flight is checked with each step's time (``world.detected(points, t)``): 0 detected steps with the
replanner and the filter, and the same flight with neither is detected (the test is not void).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import radarfly as rf
from radarfly.experiments.threats import flat_threat_scenario
from radarfly.pipeline import fly_prepared, prepare_mission
from radarfly.planning.repair import splice
from radarfly.planning.stitch import StitchedTrajectory, smoothstep5
from radarfly.planning.timed import TimedChecker, detected_at, known_world, threats_present, timed_checker
from radarfly.planning.trajectory import Trajectory
from radarfly.scenario import Scenario
from radarfly.world import Radar, Terrain, World

SCENARIOS = Path(__file__).resolve().parents[1] / "scenarios"


def flat(name: str, bounds: list, radars: list, start: list, goal: list, **extra: object) -> Scenario:
    # the threat experiment's own layout builder, on a smaller work budget
    return flat_threat_scenario(name, bounds, radars, start, goal, max_samples=300, **extra)


def popup_across() -> Scenario:
    radar = {"name": "P", "position": [250.0, 150.0], "range": 60.0, "appears_at": 4.0}
    return flat("popup", [[0, 500], [0, 300], [0, 100]], [radar], [30, 150, 20], [470, 150, 20])


def mover_across() -> Scenario:
    # it switches on at t = 4 s at (250, 116) and drives north across the route y = 200 at 4 m/s
    radar = {
        "name": "M",
        "position": [250.0, 100.0],
        "range": 60.0,
        "velocity": [0.0, 4.0],
        "appears_at": 4.0,
    }
    return flat("mover", [[0, 500], [0, 400], [0, 100]], [radar], [30, 200, 20], [470, 200, 20])


def ridge_popup() -> Scenario:
    # ridge's last leg (from a point of its plan to its goal) with a pop-up across it at t = 4 s
    data = rf.load_scenario(SCENARIOS / "ridge.toml").model_dump(exclude_none=True)
    data["radars"].append({"name": "P", "position": [780.0, 885.0], "range": 120.0, "appears_at": 4.0})
    data["mission"]["start"] = [600.0, 810.0, 140.0]
    data["trajectory"] = {"v_max": 10.0, "a_max": 3.0}
    return Scenario.from_dict(data)


# ---- the junction ------------------------------------------------------------------------------------


def _two_trajectories() -> tuple[Trajectory, Trajectory]:
    old = Trajectory.from_waypoints(np.array([[0, 0, 10], [100, 0, 10], [200, 40, 20.0]]), 8.0, 2.0)
    new = Trajectory.from_waypoints(np.array([[50, -30, 5], [120, 60, 30], [220, 80, 25.0]]), 8.0, 2.0)
    return old, new


def test_smoothstep_closed_form():
    s = np.linspace(0.0, 1.0, 11)
    sig, d1, d2 = smoothstep5(s)
    np.testing.assert_allclose(sig, 10 * s**3 - 15 * s**4 + 6 * s**5, atol=1e-15)
    np.testing.assert_allclose(d1, 30 * s**2 - 60 * s**3 + 30 * s**4, atol=1e-12)
    np.testing.assert_allclose(d2, 60 * s - 180 * s**2 + 120 * s**3, atol=1e-12)
    assert sig[0] == d1[0] == d2[0] == 0.0 and sig[-1] == 1.0 and d1[-1] == 0.0 and d2[-1] == 0.0


@pytest.mark.parametrize("offset", [0.0, 7.3])
def test_stitched_reference_is_c2_at_the_junction_to_1e9(offset: float):
    # two unrelated splines (different positions, velocities and accelerations at the junction)
    old, new = _two_trajectories()
    tj = 9.0
    st = StitchedTrajectory(old, new, tj, offset=offset, blend_s=2.0)
    left = old.sample_many(np.array([tj]))
    for t_end, right_ref in ((tj, left), (tj + 2.0, new.sample_many(np.array([offset + 2.0])))):
        # the blend's own formula at each end of its window against the piece it meets there
        got = st.blended(np.array([t_end]))
        for a, b in zip(got, right_ref, strict=True):
            np.testing.assert_allclose(a, b, rtol=0, atol=1e-9)

    # the one-sided limits of the stitched reference itself: the gap across t_j shrinks linearly with the
    # distance h from it (a jump would not), for position, velocity and acceleration
    def gap(h: float) -> list[float]:
        below, above = st.sample_many(np.array([tj - h])), st.sample_many(np.array([tj + h]))
        return [float(np.max(np.abs(a - b))) for a, b in zip(below[:3], above[:3], strict=True)]

    for g6, g7 in zip(gap(1e-6), gap(1e-7), strict=True):
        assert g7 <= 1e-9 or 8.0 < g6 / g7 < 12.0
    # inside the window the blended velocity and acceleration are the derivatives of the blended position
    ts = np.linspace(tj + 0.1, tj + 1.9, 7)
    e = 1e-4
    p0, v0, a0 = st.sample_many(ts)[:3]
    pp, pm = st.sample_many(ts + e)[0], st.sample_many(ts - e)[0]
    np.testing.assert_allclose((pp - pm) / (2 * e), v0, atol=1e-6)
    np.testing.assert_allclose((pp - 2 * p0 + pm) / e**2, a0, atol=2e-3)
    # and the junctions accumulate
    assert StitchedTrajectory(st, old, 15.0).junctions == [tj, 15.0]


def test_knot_time_is_the_knot_times_entry():
    old, _ = _two_trajectories()
    np.testing.assert_allclose(old.knot_time(1), old.knot_times()[1], rtol=0, atol=1e-9)
    np.testing.assert_allclose(old.sample(old.knot_time(1)).pos, old.waypoints[1], atol=1e-7)


# ---- time-indexed validity ------------------------------------------------------------------------


def test_mover_conflict_against_a_dense_time_sample():
    terrain = Terrain.flat(0.0)
    mover = Radar("M", 300.0, 200.0, 80.0, mast=10.0, velocity=(3.0, -2.0))
    full = World(terrain, [mover], [[0, 800], [0, 600], [0, 150]])
    ck = TimedChecker(
        World(terrain, [], full.bounds),
        full.radars,
        start=[50, 50, 30],
        t0=12.0,
        v_fast=8.0,
        full_bounds=full.bounds,
        clearance=0.0,
        margin=10.0,
    )
    rng = np.random.default_rng(3)
    p = np.column_stack([rng.uniform(0, 800, 3000), rng.uniform(0, 600, 3000), rng.uniform(1, 150, 3000)])
    early, late = ck.arrival_window(p)
    # independently: the antenna at 400 times of each window, the closest approach against the grown reach
    s = np.linspace(0.0, 1.0, 400)
    tt = early[:, None] + s[None, :] * (late - early)[:, None]
    stop = min((800 - 300) / 3.0, (0 - 200) / -2.0)
    tc = np.minimum(tt, stop)
    ax, ay = 300.0 + 3.0 * tc, 200.0 - 2.0 * tc
    d = np.sqrt((p[:, 0:1] - ax) ** 2 + (p[:, 1:2] - ay) ** 2 + (p[:, 2:3] - 10.0) ** 2).min(axis=1)
    reach = 80.0 + 10.0 + 0.25 * np.hypot(3.0, 2.0) * (late - 12.0)
    got = ck.mover_conflict(p)
    clear = np.abs(d - reach) > 0.5  # away from the boundary the dense sample decides
    assert got.sum() > 100 and (~got).sum() > 100
    np.testing.assert_array_equal(got[clear], (d <= reach)[clear])
    # at the start the window is one instant: t0 itself
    e0, l0 = ck.arrival_window(np.array([[50.0, 50.0, 30.0]]))
    assert e0[0] == l0[0] == 12.0


def test_known_world_hides_the_pop_up_and_the_splice_bridges_it():
    scn = popup_across()
    world = World.from_scenario(scn)
    assert threats_present(world) and not known_world(world, 0.0).radars
    assert [r.name for r in known_world(world, 4.0).radars] == ["P"]
    start, goal = np.array([80.0, 150.0, 20.0]), np.array([470.0, 150.0, 20.0])
    ck = timed_checker(world, scn, start=start, t0=5.0)
    assert not ck.path_valid(np.vstack([start, goal]))
    path = splice(ck, np.vstack([start, goal]))
    assert path is not None and ck.path_valid(path)
    np.testing.assert_array_equal(path[0], start)
    np.testing.assert_array_equal(path[-1], goal)
    assert not detected_at(world, path, 5.0).any()


def test_a_world_without_threats_has_no_replanner():
    scn = rf.load_scenario(SCENARIOS / "open.toml")
    prep = prepare_mission(scn, 0)
    assert prep.replan is None and not threats_present(prep.world)


# ---- flights --------------------------------------------------------------------------------------


def _fly_four(scn: Scenario) -> dict[str, rf.FlightResult]:
    prep = prepare_mission(scn, 0)
    assert prep.replan is not None
    off = {"cbf": {"enabled": False}}
    return {
        "both": fly_prepared(prep),
        "neither": fly_prepared(prep.with_replan(False).with_config(off)),
    }


def _detected_steps(res: rf.FlightResult, world: World) -> int:
    return int(detected_at(world, res.log.pos, res.log.t).sum())


@pytest.mark.parametrize("make", [popup_across, mover_across, ridge_popup], ids=["popup", "mover", "ridge"])
def test_flight_avoids_the_new_threat_and_reaches_the_goal(make):
    scn = make()
    world = World.from_scenario(scn)
    flights = _fly_four(scn)
    both, neither = flights["both"], flights["neither"]
    assert both.ok and both.metrics["reached_goal"]
    assert both.metrics["detected_steps"] == 0 and _detected_steps(both, world) == 0
    # the replan that did it: logged with its cause, latency and the new length
    adopted = [e for e in both.info["replans"] if e["adopted"]]
    assert adopted and adopted[0]["cause"].startswith("appeared")
    assert adopted[0]["t"] == pytest.approx(4.0, abs=0.02) and adopted[0]["t_join"] > adopted[0]["t"]
    assert adopted[0]["length"] > 0.0 and adopted[0]["latency_s"] > 0.0
    # the stitched reference flown is continuous at every junction
    ref = both.reference
    # (a take-over from the vehicle's state is continuous with the vehicle, not the old reference: there the
    # reference starts at the vehicle's state, tests/test_replan_held.py)
    takeovers = {e["t_join"] for e in both.info["replans"] if e["adopted"] and e["from_vehicle"]}
    for tj in (tj for tj in ref.junctions if tj not in takeovers):
        a, b = ref.sample_many(np.array([tj - 1e-7])), ref.sample_many(np.array([tj + 1e-7]))
        for x, y in zip(a[:3], b[:3], strict=True):
            assert np.max(np.abs(x - y)) < 1e-5
    # not void: without the replanner and the filter the same flight is detected
    assert neither.metrics["detected_steps"] > 0 and _detected_steps(neither, world) > 0


def test_a_local_detour_rejoins_the_flown_reference_delayed_and_c2():
    from radarfly.planning.stitch import ShiftedReference, rejoin_reference

    scn = popup_across()
    old = Trajectory.from_waypoints(np.array([[0.0, 150, 20], [1200.0, 150, 20]]), 10.0, 3.0)
    t_j = 20.0
    p_j = old.sample(t_j).pos
    # a detour round (400, 150) back onto the old line at x = 520, then the old line to its end
    path = np.array(
        [p_j, [330.0, 150, 20], [400.0, 220, 20], [470.0, 150, 20], [520.0, 150, 20], [1200, 150, 20]]
    )
    out = rejoin_reference(scn, old, path, 4, old.sample(t_j).vel, t_j, None, 2.0)
    assert out is not None
    ref, note = out
    t_r = ref.junctions[-1]
    assert ref.junctions[0] == t_j and t_r > t_j + 2.0 and "rejoined" in note
    # after the second blend: the old reference, delayed by the detour's extra time
    shifted = ref.new
    assert isinstance(shifted, ShiftedReference) and shifted.shift > 0.0
    ts = np.linspace(t_r + 2.0, ref.duration - 1.0, 9)
    np.testing.assert_allclose(ref.sample_many(ts)[0], old.sample_many(ts - shifted.shift)[0], atol=1e-9)
    # where the flight rejoins, the new spline and the delayed old reference meet (the guard's tolerance)
    assert np.linalg.norm(ref.old.sample(t_r).pos - shifted.sample(t_r).pos) < 1.0
    assert np.linalg.norm(ref.old.sample(t_r).vel - shifted.sample(t_r).vel) < 1.5
    # both junctions C^2 (the blend's formula at its start equals the piece before it, to 1e-9)
    for st in (ref, ref.old):
        left = st.old.sample_many(np.array([st.t_join]))
        for a, b in zip(st.blended(np.array([st.t_join])), left, strict=True):
            np.testing.assert_allclose(a, b, rtol=0, atol=1e-9)
    # the detour itself is flown: the reference passes the via point's side of the line
    assert ref.sample_many(np.linspace(t_j, t_r, 400))[0][:, 1].max() > 190.0
    # where the two do not meet (a flown reference 20 m off the old line), no blend between them: None
    far = Trajectory.from_waypoints(np.array([[0.0, 170, 20], [1200.0, 170, 20]]), 10.0, 3.0)
    assert rejoin_reference(scn, far, path, 4, old.sample(t_j).vel, t_j, None, 2.0) is None
