"""The agile references' kinematics against closed forms (speed of the figure-eight, step sizes, climb)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from radarfly.sim.references import Climb, Figure8, Steps, builtin_reference
from radarfly.vehicle import VehicleParams


def _series(ref, t):
    samples = [ref.sample(float(x)) for x in t]
    return (
        np.array([s.pos for s in samples]),
        np.array([s.vel for s in samples]),
        np.array([s.acc for s in samples]),
    )


@pytest.mark.parametrize(("rms", "size"), [(9.0, 20.0), (8.0, 5.0)])
def test_figure8_for_speed_rms_peak_and_slowest_speed(rms: float, size: float) -> None:
    ref = Figure8.for_speed(rms, size, duration=100.0)
    # closed form: w = rms / a; mean |v|^2 = a^2 w^2; |v| in [sqrt(7/16), sqrt(2)] a w
    w = rms / size
    peak = math.sqrt(2.0) * rms
    assert ref.period == pytest.approx(2.0 * math.pi / w, rel=1e-12)
    t = np.linspace(0.0, ref.period, 20001)
    pos, vel, acc = _series(ref, t)
    speed = np.linalg.norm(vel, axis=1)
    assert math.sqrt(np.mean(speed[:-1] ** 2)) == pytest.approx(rms, rel=1e-9)
    assert speed.max() == pytest.approx(peak, rel=1e-6)
    assert speed.min() == pytest.approx(math.sqrt(7.0 / 16.0) * rms, rel=1e-6)
    # the velocity and acceleration references are the derivatives of the position (central differences)
    h = t[1] - t[0]
    np.testing.assert_allclose(np.gradient(pos, h, axis=0)[1:-1], vel[1:-1], atol=1e-4 * peak)
    np.testing.assert_allclose(np.gradient(vel, h, axis=0)[1:-1], acc[1:-1], atol=1e-3 * peak * w)
    # lemniscate of Gerono: y = (x / a) * sqrt(a^2 - x^2) up to sign, i.e. y^2 a^2 = x^2 (a^2 - x^2)
    x, y = pos[:, 0], pos[:, 1]
    np.testing.assert_allclose(y**2 * size**2, x**2 * (size**2 - x**2), atol=1e-9 * size**4)


def test_steps_jump_by_each_step_and_hold_in_between() -> None:
    steps = ((10.0, 0.0, 0.0), (0.0, 10.0, 0.0), (-10.0, 0.0, 0.0), (0.0, 0.0, -10.0))
    ref = Steps(start=(1.0, 2.0, 30.0), steps=steps, hold=4.0)
    assert ref.duration == pytest.approx(20.0)
    here = np.array([1.0, 2.0, 30.0])
    for j in range(len(steps) + 1):
        a, b = ref.sample(j * 4.0 + 1e-9), ref.sample(j * 4.0 + 3.999)
        np.testing.assert_array_equal(a.pos, here)
        np.testing.assert_array_equal(b.pos, here)
        assert np.all(a.vel == 0.0) and np.all(a.acc == 0.0)
        if j:
            before = ref.sample(j * 4.0 - 1e-9).pos
            assert np.linalg.norm(a.pos - before) == pytest.approx(10.0)
            np.testing.assert_allclose(a.pos - before, steps[j - 1])
        if j < len(steps):
            here = here + np.array(steps[j])
    # held after the end, and before the start
    np.testing.assert_array_equal(ref.sample(1e3).pos, ref.sample(19.0).pos)
    np.testing.assert_array_equal(ref.sample(-1.0).pos, [1.0, 2.0, 30.0])


def test_climb_at_motor_limit_closed_forms() -> None:
    params = VehicleParams()
    share = 0.95
    ref = Climb.at_motor_limit(params, share, speed=12.0, coast_s=1.0, duration=8.0)
    t_max = 4.0 * params.ct * params.omega_max**2
    t_min = 4.0 * params.ct * params.omega_min**2
    # the thrust the reference asks for: the share of the way from hover to the motors' limit
    up = params.mass * (params.g + ref.accel_up)
    down = params.mass * (params.g - ref.accel_down)
    assert up == pytest.approx(params.mass * params.g + share * (t_max - params.mass * params.g), rel=1e-12)
    assert down == pytest.approx(params.mass * params.g - share * (params.mass * params.g - t_min), rel=1e-12)
    assert t_min < down < up < t_max
    t0, t1, t2, t3 = ref.phases
    assert (t1 - t0, t2 - t1, t3 - t2) == pytest.approx((12.0 / ref.accel_up, 1.0, 12.0 / ref.accel_down))
    # the acceleration reference integrated (trapezoid, fine grid) gives the velocity and the position
    t = np.linspace(0.0, 8.0, 40001)
    pos, vel, acc = _series(ref, t)
    h = t[1] - t[0]
    v_int = np.concatenate([[0.0], np.cumsum(0.5 * (acc[1:, 2] + acc[:-1, 2]) * h)])
    z_int = 10.0 + np.concatenate([[0.0], np.cumsum(0.5 * (vel[1:, 2] + vel[:-1, 2]) * h)])
    np.testing.assert_allclose(v_int, vel[:, 2], atol=2e-3 * 12.0)
    np.testing.assert_allclose(z_int, pos[:, 2], atol=1e-3)
    gained = 12.0**2 / (2 * ref.accel_up) + 12.0 * 1.0 + 12.0**2 / (2 * ref.accel_down)
    assert pos[-1, 2] - 10.0 == pytest.approx(gained, rel=1e-12)
    assert vel[:, 2].max() == pytest.approx(12.0)
    assert np.all(pos[:, :2] == 0.0)


def test_agile_references_are_builtins() -> None:
    assert isinstance(builtin_reference("steps"), Steps)
    assert isinstance(builtin_reference("climb", duration=5.0), Climb)
    with pytest.raises(Exception, match="hold"):
        builtin_reference("steps", hold=-1.0)
