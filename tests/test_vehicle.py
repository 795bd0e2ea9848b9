"""The plant: physical laws, the mixer, the integrators, and an independent twin of the derivative."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from radarfly.vehicle import (
    ExternalInput,
    Quadrotor,
    QuadState,
    VehicleParams,
    derivative,
    mix,
    mixer_matrix,
    rotation_matrix,
    unmix,
)

P = VehicleParams()


def hover_speeds(p: VehicleParams = P) -> np.ndarray:
    return unmix(np.array([p.hover_thrust, 0.0, 0.0, 0.0]), p)


def test_reference_airframe_numbers() -> None:
    # reference.md: ct ~ 6.947e-6, cq ~ 2.447e-7, hover ~ 496 rad/s, U1 max 22.54 N, U2/U3 +-0.948, U4 +-0.391
    assert P.ct == pytest.approx(6.947e-6, rel=1e-3)
    assert P.cq == pytest.approx(2.447e-7, rel=1e-3)
    assert P.hover_speed == pytest.approx(496.4, abs=0.1)
    lo, hi = P.input_bounds()
    assert hi[0] == pytest.approx(22.54, abs=0.01) and lo[0] == pytest.approx(0.369, abs=0.001)
    assert hi[1] == pytest.approx(0.948, abs=0.001) and hi[2] == pytest.approx(0.948, abs=0.001)
    assert hi[3] == pytest.approx(0.3905, abs=0.0005)


def test_input_bounds_attained_by_motor_corners() -> None:
    # every corner of the motor-speed box maps inside the bounds, and the bounds are attained
    lo, hi = P.input_bounds()
    corners = np.array(np.meshgrid(*[[P.omega_min, P.omega_max]] * 4)).reshape(4, -1).T
    u = np.array([mix(c, P) for c in corners])
    assert np.all(u <= hi + 1e-12) and np.all(u >= lo - 1e-12)
    np.testing.assert_allclose(u.max(axis=0), hi, rtol=1e-12)
    np.testing.assert_allclose(u.min(axis=0), lo, rtol=1e-12)


def test_hover_stays_put_for_10_s() -> None:
    quad = Quadrotor(P)
    s = QuadState(pos=[1.0, 2.0, 30.0])
    w = hover_speeds()
    for _ in range(2000):
        s = quad.step(s, w, 0.005)
    assert np.max(np.abs(s.pos - [1.0, 2.0, 30.0])) < 1e-9
    assert np.max(np.abs(s.vel)) < 1e-9 and np.max(np.abs(s.euler)) < 1e-9


def test_free_fall_at_minimum_speed_with_zero_thrust_model() -> None:
    # with ct -> thrust only from omega_min: set omega_min = 0 and command 0 to get a true free fall
    p = VehicleParams(omega_min=0.0)
    quad = Quadrotor(p)
    s = QuadState(pos=[0.0, 0.0, 100.0], vel=[1.0, 0.0, 0.0])
    t, dt = 0.0, 0.01
    for _ in range(300):
        s = quad.step(s, np.zeros(4), dt)
        t += dt
    assert s.pos[2] == pytest.approx(100.0 - 0.5 * p.g * t * t, abs=1e-9)
    assert s.pos[0] == pytest.approx(1.0 * t, abs=1e-9)


def test_pure_yaw_moment_changes_only_yaw() -> None:
    quad = Quadrotor(P)
    w = unmix(np.array([P.hover_thrust, 0.0, 0.0, 0.05]), P)
    s = QuadState(pos=[0.0, 0.0, 10.0])
    for _ in range(400):
        s = quad.step(s, w, 0.005)
    assert np.max(np.abs(s.pos - [0.0, 0.0, 10.0])) < 1e-9
    assert abs(s.euler[0]) < 1e-12 and abs(s.euler[1]) < 1e-12
    r_expected = 0.05 / P.Izz * 2.0  # r' = U4 / Izz over 2 s
    assert s.omega[2] == pytest.approx(r_expected, rel=1e-9)
    assert s.euler[2] == pytest.approx(0.5 * 0.05 / P.Izz * 4.0, rel=1e-9)


def test_mixer_round_trip() -> None:
    rng = np.random.default_rng(1)
    for _ in range(200):
        w = rng.uniform(P.omega_min, P.omega_max, 4)
        np.testing.assert_allclose(unmix(mix(w, P), P), w, rtol=1e-12)
    u = np.array([7.0, 0.1, -0.2, 0.03])
    np.testing.assert_allclose(mix(unmix(u, P), P), u, rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(np.linalg.inv(mixer_matrix(P)) @ u, unmix(u, P) ** 2, rtol=1e-12)


def test_unmix_saturates_instead_of_nan() -> None:
    w = unmix(np.array([100.0, 5.0, 0.0, 0.0]), P)
    assert np.all(np.isfinite(w)) and np.all(w <= P.omega_max) and np.all(w >= P.omega_min)
    with pytest.raises(ValueError, match="negative squared"):
        unmix(np.array([0.1, 5.0, 0.0, 0.0]), P, clamp=False)


def _random_state(rng: np.random.Generator) -> np.ndarray:
    return np.concatenate(
        [rng.uniform(-10, 10, 3), rng.uniform(-5, 5, 3), rng.uniform(-0.6, 0.6, 3), rng.uniform(-2, 2, 3)]
    )


def test_rk4_error_falls_16x_when_dt_halves() -> None:
    rng = np.random.default_rng(2)
    x0 = _random_state(rng)
    w = rng.uniform(400, 600, 4)
    p = VehicleParams()
    quad = Quadrotor(p)

    def integrate(dt: float, t_end: float = 0.4) -> np.ndarray:
        x = x0.tolist()
        for _ in range(round(t_end / dt)):
            x = quad.step_vector(x, w.tolist(), dt)
        return np.array(x)

    ref = integrate(0.4 / 3200)
    e1 = np.linalg.norm(integrate(0.4 / 50) - ref)
    e2 = np.linalg.norm(integrate(0.4 / 100) - ref)
    assert 12.0 < e1 / e2 < 20.0, e1 / e2
    # explicit Euler is first order: ~2x
    eul = Quadrotor(p, integrator="euler")
    x1, x2 = x0.tolist(), x0.tolist()
    for _ in range(400):
        x1 = eul.step_vector(x1, w.tolist(), 0.001)
    for _ in range(800):
        x2 = eul.step_vector(x2, w.tolist(), 0.0005)
    ratio = np.linalg.norm(np.array(x1) - ref) / np.linalg.norm(np.array(x2) - ref)
    assert 1.7 < ratio < 2.3, ratio


def test_body_model_agrees_with_inertial_equations_8_to_10() -> None:
    rng = np.random.default_rng(3)
    for _ in range(50):
        x = _random_state(rng)
        w = rng.uniform(P.omega_min, P.omega_max, 4)
        d = np.array(derivative(x, w, params=P))
        u1 = mix(w, P)[0]
        phi, th, psi = x[6:9]
        a8 = (math.cos(phi) * math.sin(th) * math.cos(psi) + math.sin(phi) * math.sin(psi)) * u1 / P.mass
        a9 = (math.cos(phi) * math.sin(th) * math.sin(psi) - math.sin(phi) * math.cos(psi)) * u1 / P.mass
        a10 = -P.g + math.cos(phi) * math.cos(th) * u1 / P.mass
        np.testing.assert_allclose(d[3:6], [a8, a9, a10], atol=1e-9)


def _independent_derivative(x: np.ndarray, w: np.ndarray, p: VehicleParams, ext: ExternalInput) -> np.ndarray:
    """Newton-Euler written with scipy Rotation and vector algebra, in the inertial frame."""
    vel, euler, omega = x[3:6], x[6:9], x[9:12]
    rot = Rotation.from_euler("ZYX", euler[::-1])  # intrinsic yaw, pitch, roll
    thrust_dirs = np.array([[0, 0, 1.0]] * 4)
    arms = p.arm * np.array([[1.0, 0, 0], [0, 1.0, 0], [-1.0, 0, 0], [0, -1.0, 0]])
    spin = np.array([1.0, -1.0, 1.0, -1.0])  # rotors 1, 3 spin about +z body
    f_rotors = p.ct * w[:, None] ** 2 * thrust_dirs
    f_body = f_rotors.sum(axis=0)
    tau = np.cross(arms, f_rotors).sum(axis=0) + np.array([0, 0, -1.0]) * (spin * p.cq * w**2).sum()
    force = rot.apply(f_body) + np.array([0, 0, -p.mass * p.g]) + np.array(ext.force)
    force -= np.array(ext.drag) * (vel - np.array(ext.wind))
    acc = force / p.mass
    inertia = np.diag([p.Ixx, p.Iyy, p.Izz])
    h_rotor = np.array([0, 0, p.rotor_inertia * (spin * w).sum()])
    omega_dot = np.linalg.solve(inertia, tau - np.cross(omega, inertia @ omega + h_rotor))
    phi, th = euler[0], euler[1]
    w_mat = np.array(
        [
            [1, math.sin(phi) * math.tan(th), math.cos(phi) * math.tan(th)],
            [0, math.cos(phi), -math.sin(phi)],
            [0, math.sin(phi) / math.cos(th), math.cos(phi) / math.cos(th)],
        ]
    )
    return np.concatenate([vel, acc, w_mat @ omega, omega_dot])


def test_derivative_matches_independent_formulation() -> None:
    rng = np.random.default_rng(4)
    for _ in range(100):
        x = _random_state(rng)
        w = rng.uniform(P.omega_min, P.omega_max, 4)
        ext = ExternalInput(
            force=tuple(rng.normal(0, 1, 3)),
            wind=tuple(rng.normal(0, 3, 3)),
            drag=tuple(rng.uniform(0, 0.5, 3)),
        )
        np.testing.assert_allclose(
            derivative(x, w, params=P, ext=ext), _independent_derivative(x, w, P, ext), rtol=1e-9, atol=1e-9
        )


def test_rotation_matrix_matches_scipy() -> None:
    rng = np.random.default_rng(5)
    for _ in range(20):
        e = rng.uniform(-1, 1, 3)
        np.testing.assert_allclose(
            rotation_matrix(e), Rotation.from_euler("ZYX", e[::-1]).as_matrix(), atol=1e-12
        )


def test_drag_gives_terminal_velocity_in_wind() -> None:
    # hovering thrust, wind along x: the vehicle drifts to the wind speed (drag balances at v = wind)
    quad = Quadrotor(P)
    ext = ExternalInput(wind=(3.0, 0.0, 0.0), drag=(0.5, 0.5, 0.5))
    s = QuadState(pos=[0, 0, 50.0])
    for _ in range(3000):
        s = quad.step(s, hover_speeds(), 0.01, ext)
    assert s.vel[0] == pytest.approx(3.0, abs=1e-3)
    assert abs(s.pos[2] - 50.0) < 1e-9


def test_motor_lag_first_order() -> None:
    p = VehicleParams(motor_tau=0.05)
    quad = Quadrotor(p)
    w0 = hover_speeds(p)
    s = QuadState(pos=[0, 0, 50.0], motor_speeds=w0)
    cmd = w0 + 50.0
    for _ in range(10):
        s = quad.step(s, cmd, 0.005)
    expected = cmd + (w0 - cmd) * math.exp(-0.05 / 0.05)
    np.testing.assert_allclose(s.motor_speeds, expected, rtol=1e-12)


def test_motor_speed_clamping() -> None:
    quad = Quadrotor(P)
    s0 = QuadState(pos=[0, 0, 50.0])
    a = quad.step(s0, np.full(4, 1e5), 0.01)
    b = quad.step(s0, np.full(4, P.omega_max), 0.01)
    np.testing.assert_array_equal(a.as_vector(), b.as_vector())


def test_params_validation() -> None:
    with pytest.raises(ValueError, match="mass"):
        VehicleParams(mass=-1.0)
    with pytest.raises(ValueError, match="cannot lift"):
        VehicleParams(mass=5.0)
    with pytest.raises(ValueError, match="omega_min"):
        VehicleParams(omega_min=2000.0)
    with pytest.raises(ValueError, match="integrator"):
        Quadrotor(P, integrator="rk45")  # type: ignore[arg-type]
