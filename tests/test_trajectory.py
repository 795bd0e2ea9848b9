"""Trajectory: C^2 spline through the waypoints, speed and acceleration limits, rest at the ends, re-check."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.interpolate import CubicSpline

from radarfly.interfaces import Reference, TrajectoryLike
from radarfly.planning.trajectory import Trajectory, fit_geometry, simplify_polyline
from radarfly.world import Radar, Terrain, World

ZIGZAG = np.array(
    [
        [0.0, 0.0, 10.0],
        [60.0, 5.0, 12.0],
        [80.0, 60.0, 30.0],
        [150.0, 70.0, 25.0],
        [155.0, 140.0, 15.0],
        [260.0, 150.0, 40.0],
        [262.0, 152.0, 40.0],
        [300.0, 100.0, 20.0],
    ]
)


@pytest.fixture(scope="module")
def zigzag() -> Trajectory:
    return Trajectory.from_waypoints(ZIGZAG, v_max=8.0, a_max=2.0, yaw="velocity")


def dense(traj: Trajectory, n: int = 200_001) -> tuple[np.ndarray, ...]:
    ts = np.linspace(0.0, traj.duration, n)
    return (ts, *traj.sample_many(ts))


def test_passes_through_every_waypoint_in_order(zigzag):
    ts = zigzag.knot_times()
    assert np.all(np.diff(ts) > 0.0)
    pos = zigzag.sample_many(ts)[0]
    np.testing.assert_allclose(pos, ZIGZAG, atol=1e-6)


def test_geometry_is_c2_at_every_knot():
    spline = fit_geometry(ZIGZAG)
    u = spline.x[1:-1]
    for nu in (0, 1, 2):
        left = spline(u - 1e-9, nu)
        right = spline(u + 1e-9, nu)
        np.testing.assert_allclose(left, right, atol=1e-6)
    # ... and the third derivative does jump there: these are real knots of a cubic spline.
    assert np.abs(spline(u - 1e-9, 3) - spline(u + 1e-9, 3)).max() > 1e-4


def test_trajectory_is_c2_in_time_at_every_knot(zigzag):
    tk = zigzag.knot_times()[1:-1]
    eps = 1e-7
    before = zigzag.sample_many(tk - eps)
    after = zigzag.sample_many(tk + eps)
    for i in (1, 2):  # velocity and acceleration have no jump at a junction
        np.testing.assert_allclose(before[i], after[i], atol=1e-4)


@pytest.mark.parametrize("v_max, a_max", [(8.0, 2.0), (3.0, 0.5), (15.0, 6.0)])
def test_speed_and_acceleration_limits_hold_on_a_dense_sample(v_max, a_max):
    traj = Trajectory.from_waypoints(ZIGZAG, v_max=v_max, a_max=a_max)
    _ts, _pos, vel, acc, _yaw, _rate = dense(traj)
    speed = np.linalg.norm(vel, axis=1)
    accel = np.linalg.norm(acc, axis=1)
    assert speed.max() <= v_max
    assert accel.max() <= a_max
    # Time-optimal up to the smoothing: one of the limits is (nearly) reached.
    assert max(speed.max() / v_max, accel.max() / a_max) > 0.99


def test_at_rest_at_start_and_goal_with_zero_acceleration(zigzag):
    ref0, ref1 = zigzag.sample(0.0), zigzag.sample(zigzag.duration)
    np.testing.assert_allclose(ref0.pos, ZIGZAG[0], atol=1e-9)
    np.testing.assert_allclose(ref1.pos, ZIGZAG[-1], atol=1e-9)
    for ref in (ref0, ref1):
        assert np.linalg.norm(ref.vel) < 1e-9
        assert np.linalg.norm(ref.acc) < 0.02


def test_sample_clamps_time_and_matches_sample_many(zigzag):
    assert isinstance(zigzag.sample(0.5 * zigzag.duration), Reference)
    np.testing.assert_array_equal(zigzag.sample(-5.0).pos, zigzag.sample(0.0).pos)
    np.testing.assert_array_equal(
        zigzag.sample(zigzag.duration + 9.0).pos, zigzag.sample(zigzag.duration).pos
    )
    ts = np.array([0.1, 3.0, 0.5 * zigzag.duration])
    pos, vel, acc, yaw, rate = zigzag.sample_many(ts)
    for i, t in enumerate(ts):
        ref = zigzag.sample(float(t))
        np.testing.assert_allclose(ref.pos, pos[i])
        np.testing.assert_allclose(ref.vel, vel[i])
        np.testing.assert_allclose(ref.acc, acc[i])
        assert ref.yaw == pytest.approx(yaw[i]) and ref.yaw_rate == pytest.approx(rate[i])


def test_velocity_yaw_follows_the_horizontal_velocity(zigzag):
    ts, _pos, vel, _acc, yaw, rate = dense(zigzag, 20_001)
    moving = np.hypot(vel[:, 0], vel[:, 1]) > 0.5
    heading = np.arctan2(vel[moving, 1], vel[moving, 0])
    np.testing.assert_allclose(np.angle(np.exp(1j * (yaw[moving] - heading))), 0.0, atol=1e-3)
    # yaw_rate is the time derivative of yaw.
    np.testing.assert_allclose(np.gradient(yaw, ts)[1:-1], rate[1:-1], atol=2e-3)


def test_fixed_yaw():
    traj = Trajectory.from_waypoints(ZIGZAG, 8.0, 2.0, yaw="fixed", yaw_fixed=0.7)
    _ts, _p, _v, _a, yaw, rate = dense(traj, 101)
    assert np.all(yaw == 0.7) and np.all(rate == 0.0)


def test_two_waypoints_and_duplicates():
    traj = Trajectory.from_waypoints(
        np.array([[0.0, 0.0, 5.0], [0.0, 0.0, 5.0], [100.0, 0.0, 5.0]]), 8.0, 2.0
    )
    assert len(traj.waypoints) == 2
    _ts, pos, vel, _a, _y, _r = dense(traj, 5001)
    np.testing.assert_allclose(pos[:, 1:], [[0.0, 5.0]] * len(pos), atol=1e-9)  # a straight line stays one
    assert np.all(np.diff(pos[:, 0]) >= -1e-12)  # never backs up
    assert traj.length == pytest.approx(100.0, rel=1e-6)


@pytest.mark.parametrize("bad", [np.zeros((1, 3)), np.zeros((4, 2)), np.array([[0, 0, 0], [np.nan, 0, 0]])])
def test_bad_waypoints_raise(bad):
    with pytest.raises(ValueError):
        Trajectory.from_waypoints(bad, 8.0, 2.0)


def test_bad_limits_raise():
    with pytest.raises(ValueError, match="v_max and a_max"):
        Trajectory.from_waypoints(ZIGZAG, 0.0, 2.0)
    with pytest.raises(ValueError, match="yaw"):
        Trajectory.from_waypoints(ZIGZAG, 8.0, 2.0, yaw="north")  # type: ignore[arg-type]


def test_anything_with_duration_and_sample_can_be_flown(zigzag):
    class Hover:
        duration = 10.0

        def sample(self, t: float) -> Reference:
            return Reference.hover([0.0, 0.0, 10.0])

    assert isinstance(zigzag, TrajectoryLike)
    assert isinstance(Hover(), TrajectoryLike)
    assert not isinstance(object(), TrajectoryLike)


# ---- the world re-check: where the spline bulges, waypoints are added --------------------------------------


def bulge_world() -> tuple[World, np.ndarray]:
    """An S-bend polyline and a radar just outside it (2 m) where its spline swings out furthest."""
    wp = np.array([[0.0, 0.0, 20.0], [200.0, 0.0, 20.0], [210.0, 60.0, 20.0], [400.0, 60.0, 20.0]])
    poly = _densify(wp)
    pts = fit_geometry(wp)(np.linspace(0.0, fit_geometry(wp).x[-1], 4001))
    gap = np.array([np.min(np.linalg.norm(poly - q, axis=1)) for q in pts])
    q = pts[int(np.argmax(gap))]
    closest = poly[int(np.argmin(np.linalg.norm(poly - q, axis=1)))]
    centre = q + 50.0 * (q - closest) / np.linalg.norm(q - closest)
    radius = float(np.min(np.linalg.norm(poly - centre, axis=1))) - 2.0
    assert radius > 50.0  # the spline's furthest point is inside the sphere
    world = World(
        Terrain.flat(0.0),
        [Radar("R", centre[0], centre[1], radius, mast=20.0)],
        [[-200.0, 600.0], [-300.0, 400.0], [0.0, 100.0]],
    )
    return world, wp


def _densify(wp: np.ndarray, spacing: float = 0.25) -> np.ndarray:
    out = [wp[:1]]
    for a, b in zip(wp[:-1], wp[1:], strict=True):
        m = int(np.ceil(np.linalg.norm(b - a) / spacing))
        out.append(a + np.outer(np.arange(1, m + 1) / m, b - a))
    return np.vstack(out)


def test_spline_bulging_into_a_zone_is_refitted():
    world, wp = bulge_world()
    assert not world.detected(_densify(wp)).any()  # the polyline itself is clear
    free = Trajectory.from_waypoints(wp, 8.0, 2.0)
    assert world.detected(free.positions(1.0)).any()  # ... but its spline is not
    checked = Trajectory.from_waypoints(wp, 8.0, 2.0, world=world)
    assert checked.refits >= 1 and len(checked.waypoints) > len(wp)
    assert not world.detected(checked.positions(0.5)).any()
    assert not world.detected(checked.sample_many(np.linspace(0.0, checked.duration, 20_001))[0]).any()


def test_simplification_drops_only_flat_vertices():
    arc = np.column_stack(
        [np.cos(np.linspace(0, 1, 60)) * 200.0, np.sin(np.linspace(0, 1, 60)) * 200.0, np.full(60, 30.0)]
    )
    line = np.vstack([arc, [[-50.0, 300.0, 30.0]]])
    keep = simplify_polyline(line, 0.25)
    assert keep[0] == 0 and keep[-1] == len(line) - 1
    assert 3 < len(keep) < 30
    # Every dropped vertex lies within the tolerance of the simplified polyline.
    kept = line[keep]
    d = [np.min(np.linalg.norm(_densify(kept, 0.01) - p, axis=1)) for p in line]
    assert max(d) <= 0.25 + 0.01


def test_cubic_spline_baseline_would_have_been_c2_anyway():
    # Sanity of the premise: an interpolating cubic spline is C^2, a polyline is not even C^1.
    spline = CubicSpline(np.arange(len(ZIGZAG)), ZIGZAG, bc_type="natural")
    k = np.arange(1, len(ZIGZAG) - 1)
    np.testing.assert_allclose(spline(k - 1e-9, 2), spline(k + 1e-9, 2), atol=1e-5)
