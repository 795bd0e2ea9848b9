"""The time law (planning/time_law.py): the vectorised passes against the sequential recursion, the
replanner's coarse grid against a fine solution, and the limits on either grid."""

from __future__ import annotations

import numpy as np
import pytest

from radarfly.planning import time_law as tl
from radarfly.planning.trajectory import Trajectory, fit_geometry
from tests.test_trajectory import ZIGZAG  # the trajectory tests' zigzag path


def detour() -> np.ndarray:
    """A replan-like path: a run-up, a box detour round a pop-up, then a run-out with knots every 15 m."""
    head = np.array([[0.0, 0.0, 30.0], [40.0, 0.0, 30.0], [70.0, 25.0, 32.0], [130.0, 28.0, 35.0]])
    bend = np.array([[160.0, 5.0, 33.0], [175.0, 0.0, 30.0]])
    runout = np.c_[np.arange(190.0, 400.0, 15.0), np.zeros(14), np.full(14, 30.0)]
    return np.vstack([head, bend, runout])


def random_walk(seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return np.cumsum(rng.normal(size=(int(rng.integers(4, 20)), 3)) * rng.uniform(5.0, 40.0), axis=0)


def sequential_profile(u, d1, d2, v_max, a_max, ramp):
    """The forward/backward recursion as a plain loop over the grid (the module's formulas, point by point).

    Kept here as the independent reference of the vectorised passes (the loop the module ran until session
    5): the same equations written the obvious way, so the test checks the relaxation, not the formulas.
    """
    A = np.einsum("ij,ij->i", d1, d1)  # noqa: N806
    B = np.einsum("ij,ij->i", d1, d2)  # noqa: N806
    X = np.maximum(A * np.einsum("ij,ij->i", d2, d2) - B * B, 0.0)  # noqa: N806
    A = np.maximum(A, 1e-12)  # noqa: N806
    with np.errstate(divide="ignore"):
        w_bend = np.where(X > 1e-18, a_max * np.sqrt(A) / np.sqrt(X), np.inf)
    w = np.minimum(np.minimum(v_max**2 / A, w_bend), 1e12).tolist()
    mid = 0.5 * (u[1:] + u[:-1])
    rise = np.sqrt(np.minimum(1.0, np.minimum(mid, u[-1] - mid) / ramp))
    soft = a_max * rise / np.sqrt(0.5 * (A[1:] + A[:-1]))
    du, a2 = np.diff(u), a_max * a_max
    w[0] = w[-1] = 0.0
    for k in range(len(w) - 1):
        root = max(A[k] * a2 - w[k] * w[k] * X[k], 0.0) ** 0.5
        x_hi = min((-B[k] * w[k] + root) / A[k], soft[k])
        w[k + 1] = min(w[k + 1], max(w[k] + 2.0 * du[k] * x_hi, 0.0))
    for k in range(len(w) - 1, 0, -1):
        root = max(A[k] * a2 - w[k] * w[k] * X[k], 0.0) ** 0.5
        x_lo = max((-B[k] * w[k] - root) / A[k], -soft[k - 1])
        w[k - 1] = min(w[k - 1], max(w[k] - 2.0 * du[k - 1] * x_lo, 0.0))
    return np.array(w)


@pytest.mark.parametrize("v_max, a_max", [(8.0, 2.0), (15.0, 3.0), (3.0, 6.0), (20.0, 1.0)])
@pytest.mark.parametrize("path", ["zigzag", "detour", "walk1", "walk2"])
def test_vectorised_passes_equal_the_sequential_recursion(path, v_max, a_max):
    wp = {"zigzag": ZIGZAG, "detour": detour(), "walk1": random_walk(1), "walk2": random_walk(2)}[path]
    g = fit_geometry(wp)
    u = np.linspace(0.0, float(g.x[-1]), 1500)
    d1, d2 = g(u, 1), g(u, 2)
    ramp = tl._ramp(float(g.x[-1]), v_max, a_max)
    fast = tl._optimal_profile(u, d1, d2, 0.95 * v_max, 0.9 * a_max, ramp)
    slow = sequential_profile(u, d1, d2, 0.95 * v_max, 0.9 * a_max, ramp)
    # the same operations: equal but where C's pow(x, 0.5) (the loop's) and sqrt round differently (1 ulp)
    np.testing.assert_allclose(fast, slow, rtol=1e-15, atol=0.0)
    assert np.mean(fast == slow) > 0.99
    # not void: the acceleration binds somewhere (w below its speed/bend cap), and both ends are at rest
    assert fast[0] == fast[-1] == 0.0
    assert np.any(np.diff(fast) > 0) and np.any(np.diff(fast) < 0)


def test_the_plan_keeps_the_fine_grid():
    short = fit_geometry(ZIGZAG / 4.0)  # 110 m: the 1000-point floor applies
    assert len(tl.time_law(short, 8.0, 2.0).spline.x) == 1000 + 32  # the grid + 16 end points at each end
    g = fit_geometry(ZIGZAG)  # 442 m: 0.25 m
    assert len(tl.time_law(g, 8.0, 2.0).spline.x) == int(np.ceil(g.x[-1] / 0.25)) + 1 + 32


def test_coarse_spacing_rule():
    assert tl.coarse_spacing(500.0, 8.0, 2.0) == pytest.approx(0.5)  # the smoothing window binds
    assert tl.coarse_spacing(6.0, 8.0, 2.0) == pytest.approx(0.5)  # ramp = 2 m: 0.5
    assert tl.coarse_spacing(3.0, 8.0, 2.0) == pytest.approx(0.25)  # a third of a 3 m spline: 1 m ramp
    g = fit_geometry(detour())
    n = len(tl.time_law(g, 8.0, 2.0, "coarse").spline.x) - 32
    assert n == int(np.ceil(g.x[-1] / 0.5)) + 1  # 0.5 m, no 1000-point floor


CASES = [
    (detour(), 8.0, 2.0),
    (ZIGZAG, 8.0, 2.0),
    (ZIGZAG, 3.0, 0.5),
    (ZIGZAG, 15.0, 6.0),
    (random_walk(3), 8.0, 2.0),
]


@pytest.mark.parametrize("case", range(len(CASES)))
def test_coarse_grid_against_a_fine_solution(case):
    """The replanner's grid: the limits hold as on the plan's grid, and the flight is hardly slower.

    Reference: the same law on a 0.05 m grid. Bound: 1.5 % of its duration (measured: 0.4 % at most on the
    20 replans of the replanning benchmark, 1 % on the zigzag; the plan's 0.25 m grid is itself 0.1-0.5 %
    off).
    """
    wp, v_max, a_max = CASES[case]
    g = fit_geometry(wp)
    ref = tl.time_law(g, v_max, a_max, 0.05)
    coarse = tl.time_law(g, v_max, a_max, "coarse")
    assert abs(coarse.duration / ref.duration - 1.0) < 0.015
    traj = Trajectory(g, coarse, wp, v_max=v_max, a_max=a_max, yaw="fixed", yaw_fixed=0.0)
    ts = np.linspace(0.0, traj.duration, 200_001)
    _, vel, acc, _, _ = traj.sample_many(ts)
    speed, accel = np.linalg.norm(vel, axis=1), np.linalg.norm(acc, axis=1)
    assert speed.max() <= v_max and accel.max() <= a_max
    assert max(speed.max() / v_max, accel.max() / a_max) > 0.99  # the binding limit is met (not void)
    # rest at both ends, (nearly) zero acceleration there: the bound of the plan's (tests/test_trajectory.py)
    for t in (0.0, traj.duration):
        ref_t = traj.sample(t)
        assert np.linalg.norm(ref_t.vel) < 1e-9 and np.linalg.norm(ref_t.acc) < 0.02


def test_squared_speed_and_acceleration_match_the_vector_norms():
    g = fit_geometry(ZIGZAG)
    law = tl.time_law(g, 8.0, 2.0)
    ts = np.linspace(0.0, float(law.spline.x[-1]), 5001)
    v2, a2 = tl._speed_accel_squared(law, g, ts)
    u = np.clip(law.spline(ts), 0.0, g.x[-1])
    ud, udd = law.spline(ts, 1), law.spline(ts, 2)
    v = np.linalg.norm(g(u, 1) * ud[:, None], axis=1)
    a = np.linalg.norm(g(u, 2) * (ud * ud)[:, None] + g(u, 1) * udd[:, None], axis=1)
    np.testing.assert_allclose(np.sqrt(v2), v, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(np.sqrt(a2), a, rtol=1e-9, atol=1e-9)


def test_the_replanners_spline_is_on_the_coarse_grid_and_within_the_limits():
    from pathlib import Path

    import radarfly as rf
    from radarfly.planning.stitch import trajectory_from

    scn = rf.load_scenario(Path(__file__).resolve().parents[1] / "scenarios" / "ridge.toml")
    v_max, a_max = float(scn.trajectory.v_max), float(scn.trajectory.a_max)
    vel = np.array([0.95 * v_max, 0.0, 0.0])  # flown at speed into the junction: a run-up is added
    traj, offset, note = trajectory_from(scn, detour(), vel)
    assert note == "" and offset > 0.0
    law = traj._law
    n = len(law.spline.x) - 32
    assert n == int(np.ceil(traj._geometry.x[-1] / tl.coarse_spacing(traj._geometry.x[-1], v_max, a_max))) + 1
    _, vel_s, acc_s, _, _ = traj.sample_many(np.linspace(0.0, traj.duration, 100_001))
    assert np.linalg.norm(vel_s, axis=1).max() <= v_max
    assert np.linalg.norm(acc_s, axis=1).max() <= a_max
    # the junction point is passed near the flown speed (the run-up), as the stitching needs
    assert abs(np.linalg.norm(traj.sample(offset).vel) - 0.95 * v_max) < 0.1 * v_max


def test_a_bad_spacing_is_refused():
    g = fit_geometry(ZIGZAG)
    for bad in (0.0, -1.0, float("nan")):
        with pytest.raises(ValueError, match="spacing"):
            tl.time_law(g, 8.0, 2.0, bad)
