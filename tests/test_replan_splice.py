"""The replan's splice bridges only what the new threat picture makes invalid (issue 13, latency target).

The take-off plan was validated on the planners' nested samples (:func:`sample_segments` from each edge's
start); the splice used to resample the remaining plan uniformly (``densify``), and those other points of
the polished plan's chords dip millimetres into the buffered spheres it hugs: 1-17 isolated "invalid"
samples per junction on ridge, each one bridged. These tests pin the root fix: the same samples, and the
junction's edge (from the flown spline) judged with the smoothing buffer's tolerance.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import radarfly as rf
from radarfly.planning.repair import ANCHOR_GAPS, _cut, _invalid_samples, nested_samples, splice_with_end
from radarfly.planning.replan import remaining_path
from radarfly.planning.stitch import REJOIN_SEARCH_M, REJOIN_TOLERANCE_M, _rejoin_point, time_near
from radarfly.planning.timed import TimedChecker, known_world, timed_checker
from radarfly.planning.validity import SMOOTHING_BUFFER, densify, path_length
from radarfly.world import Radar, World

SCENARIOS = Path(__file__).resolve().parents[1] / "scenarios"


@pytest.fixture(scope="module")
def ridge():
    """Ridge, its take-off plan on 400 samples (the replanning benchmark's plan) and the plan's spline."""
    scn = rf.load_scenario(SCENARIOS / "ridge.toml")
    world = rf.World.from_scenario(scn)
    fixed = scn.with_updates(planner={"max_iterations": 400, "time_budget_s": 60.0})
    plan = rf.plan(fixed, seed=0, world=world)
    return scn, world, plan, plan.trajectory(scn, world)


def test_nested_samples_are_each_edges_multiples_of_the_resolution():
    path = np.array([[0.0, 0.0, 0.0], [5.0, 0.0, 0.0], [5.0, 3.0, 4.0], [5.0, 3.0, 4.5]])
    pts, edge = nested_samples(path, 2.0)
    # independent: each edge from its start at 2, 4, ... m and its end (lengths 5, 5, 0.5)
    want = [path[0], [2, 0, 0], [4, 0, 0], [5, 0, 0], [5, 1.2, 1.6], [5, 2.4, 3.2], [5, 3, 4], path[3]]
    np.testing.assert_allclose(pts, np.array(want, dtype=float), atol=1e-12)
    np.testing.assert_array_equal(edge, [0, 0, 0, 0, 1, 1, 1, 2])


def test_loosened_checker_is_a_checker_built_with_the_smaller_buffers(ridge):
    scn, world, plan, _ = ridge
    kw = known_world(world, 0.0)
    mover = Radar("M", 900.0, 700.0, 70.0, velocity=(3.0, -2.0))
    kwargs = dict(start=plan.waypoints[0], t0=2.0, v_fast=10.0, full_bounds=world.bounds)
    full = TimedChecker(kw, [mover], **kwargs, clearance=10.0, margin=10.0, buffer=2.5, shadow_buffer=6.0)
    small = TimedChecker(kw, [mover], **kwargs, clearance=10.0, margin=10.0, buffer=2.0, shadow_buffer=5.5)
    loose = full.loosened(SMOOTHING_BUFFER)
    # points near the plan (it hugs the buffered spheres and shadows), jittered by up to 4 m
    rng = np.random.default_rng(3)
    pts = densify(plan.waypoints, 1.0)
    pts = np.vstack([pts + rng.uniform(-4.0, 4.0, pts.shape) for _ in range(4)])
    got, want = loose.invalid(pts), small.invalid(pts)
    assert 0 < int(np.sum(full.invalid(pts) & ~want))  # the tolerance changes some answers: not void
    np.testing.assert_array_equal(got, want)
    assert full.invalid(pts).sum() > got.sum() > 100  # the original is untouched and stricter


def test_the_take_off_plan_passes_the_replanners_check_at_every_junction(ridge):
    scn, world, plan, traj = ridge
    kw = known_world(world, 0.0)
    old_bad = 0
    for t_c in np.linspace(1.0, traj.duration - 3.0, 60):
        start = np.asarray(traj.sample(t_c + 0.1).pos)
        ck = timed_checker(world, scn, start=start, t0=t_c + 0.1, still=kw)
        rem = remaining_path(plan.waypoints, start)
        spliced, end = splice_with_end(ck, rem)
        assert spliced is rem and end == -1, f"bridged at t = {t_c:.1f} s without a new radar"
        old_bad += int(ck.invalid(densify(rem, ck.resolution)).any())
    assert old_bad > 20  # the uniform resampling flagged most junctions: the test is not void


def test_a_pop_up_across_the_route_is_bridged_there_only(ridge):
    scn, world, plan, traj = ridge
    t_c = 40.0
    ahead = np.asarray(traj.sample(t_c + 20.0).pos)
    agl = float(ahead[2] - world.terrain.height(ahead[0], ahead[1]))
    # its antenna 10 m below the path (a mast), 70 m range: across the route
    popup = Radar("P", float(ahead[0]), float(ahead[1]), 70.0, mast=agl - 10.0, appears_at=t_c)
    w = World(world.terrain, [*world.radars, popup], world.bounds)
    w.prepare_tables()
    popup = w.radars[-1]  # the world's bound copy
    start = np.asarray(traj.sample(t_c + 0.1).pos)
    ck = timed_checker(w, scn, start=start, t0=t_c + 0.1, still=known_world(w, t_c))
    rem = remaining_path(plan.waypoints, start)
    dense, bad = _invalid_samples(ck, rem)
    assert bad.any()  # a real conflict: it must be repaired
    # every invalid sample is one of the pop-up's (within its sphere + margin + buffer)
    reach = popup.coverage_radius + ck.margin + ck.sphere_buffer
    assert np.all(np.linalg.norm(dense[bad] - popup.antenna, axis=1) <= reach + 1e-9)
    spliced, end = splice_with_end(ck, rem)
    assert spliced is not None and spliced is not rem and ck.path_valid(spliced)
    # the bridge replaces only the stretch near the pop-up: the old plan is kept, vertex for vertex, up to
    # an anchor at most the largest anchor gap before the first invalid sample, and from the bridge's end
    s = np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(dense, axis=0), axis=1))]
    first, last = s[np.flatnonzero(bad)[[0, -1]]]
    s_rem = np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(rem, axis=0), axis=1))]
    before = rem[s_rem < first - ANCHOR_GAPS[-1] - 2.0]
    np.testing.assert_array_equal(spliced[: len(before)], before)
    after = rem[s_rem > last + ANCHOR_GAPS[-1] + 2.0]
    np.testing.assert_array_equal(spliced[len(spliced) - len(after) :], after)
    # one run to bridge (the uniform resampling of before found 6 here), and after the bridge's end the
    # old plan's vertices as they are; the bridge ends at most the largest anchor gap past the run
    assert len(_cut(dense, bad, ANCHOR_GAPS[0], ck.resolution)) == 1
    tail = len(spliced) - end - 1
    np.testing.assert_array_equal(spliced[end + 1 :], rem[len(rem) - tail :])
    s_end = path_length(rem) - path_length(np.vstack([spliced[end], rem[len(rem) - tail :]]))
    assert last < s_end <= last + ANCHOR_GAPS[-1] + ck.resolution + 1e-6


def test_the_junctions_tolerance_does_not_hide_a_new_radar_on_that_edge(ridge):
    scn, world, plan, traj = ridge
    # the first junction whose edge to the old plan is over 100 m long
    for t_c in np.arange(10.0, traj.duration - 10.0, 1.0):
        start = np.asarray(traj.sample(t_c + 0.1).pos)
        rem = remaining_path(plan.waypoints, start)
        if np.linalg.norm(rem[1] - rem[0]) > 100.0:
            break
    else:
        pytest.fail("no long junction edge")
    # a pop-up whose antenna (mast to the path's height) is on the middle of that edge, 30 m range
    mid = 0.5 * (rem[0] + rem[1])
    mast = float(mid[2] - world.terrain.height(mid[0], mid[1]))
    popup = Radar("Q", float(mid[0]), float(mid[1]), 30.0, mast=mast, appears_at=t_c)
    w = World(world.terrain, [*world.radars, popup], world.bounds)
    w.prepare_tables()
    popup = w.radars[-1]  # the world's bound copy
    ck = timed_checker(w, scn, start=start, t0=t_c + 0.1, still=known_world(w, t_c))
    dense, bad = _invalid_samples(ck, rem)
    _, edge = nested_samples(rem, ck.resolution)
    near = np.linalg.norm(dense - popup.antenna, axis=1) <= popup.coverage_radius + ck.margin
    assert np.sum(near & (edge == 0)) >= 10 and not bad[0]
    assert np.all(bad[near])  # inside the new coverage + margin: invalid whatever the tolerance
    spliced, end = splice_with_end(ck, rem)
    assert spliced is not None and spliced is not rem and end > 0 and ck.path_valid(spliced)


def test_the_rejoin_moves_on_to_where_the_flown_reference_passes(ridge):
    _, _, plan, traj = ridge
    w = densify(plan.waypoints, 5.0)  # the plan's legs, a point every <= 5 m (the polyline unchanged)
    ts = np.arange(0.0, traj.duration, 0.05)
    ref = traj.sample_many(ts)[0]
    miss = np.array([np.min(np.linalg.norm(ref - p, axis=1)) for p in w])
    # a point of the plan the spline passes more than the rejoin tolerance away (it cuts a corner there)
    i = int(np.flatnonzero(miss > REJOIN_TOLERANCE_M)[0])
    path, r = _rejoin_point(traj, w, i, 0.0)
    q = path[r]
    assert r > i and np.linalg.norm(traj.sample(time_near(traj, q, 0.0, traj.duration)).pos - q) <= 0.5
    # q is on the old plan (inserted on a leg, or a vertex of it), at most REJOIN_SEARCH_M further on
    inserted = len(path) == len(w) + 1
    np.testing.assert_array_equal(np.delete(path, r, axis=0) if inserted else path, w)
    assert path_length(path) == pytest.approx(path_length(w), abs=1e-9)
    assert 0.0 < path_length(path[i : r + 1]) <= REJOIN_SEARCH_M + 1e-9
    # a point the reference passes is kept as it is
    j = int(np.flatnonzero(miss <= 0.25)[5])
    p2, r2 = _rejoin_point(traj, w, j, 0.0)
    assert p2 is w and r2 == j
