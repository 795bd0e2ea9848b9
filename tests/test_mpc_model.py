"""The LPV model, its discretisation and the kinematics of the MPC (radarfly.control.mpc.model / .discretise,
radarfly.vehicle.kinematics): against the plant, scipy's expm and closed-form integrals.
"""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg

from radarfly.control.mpc import AttitudeMPC, MPCConfig
from radarfly.control.mpc import discretise as disc
from radarfly.control.mpc.discretise import discretise, phi_functions
from radarfly.control.mpc.model import ANGLES, RATES, lpv_matrices, rate_model
from radarfly.vehicle import VehicleParams, derivative, mix, rotation_matrix
from radarfly.vehicle.kinematics import euler_rates

P = VehicleParams()


def test_euler_rates_move_the_rotation_as_the_body_rates_do() -> None:
    # R(eta)' = R [omega]x (body rates): a central difference of R along the Euler rates, against the closed
    # form, at random attitudes away from theta = +-90 deg; the plant and the MPC's model use the same rates.
    rng = np.random.default_rng(4)
    h = 1e-6
    for _ in range(100):
        euler = rng.uniform(-1.3, 1.3, 3)
        omega = rng.normal(0.0, 2.0, 3)
        eta_dot = np.array(euler_rates(euler, omega))
        d_rot = (rotation_matrix(euler + h * eta_dot) - rotation_matrix(euler - h * eta_dot)) / (2 * h)
        p, q, r = omega
        skew = np.array([[0.0, -r, q], [r, 0.0, -p], [-q, p, 0.0]])
        np.testing.assert_allclose(d_rot, rotation_matrix(euler) @ skew, atol=1e-8)
        plant = derivative(np.r_[np.zeros(6), euler, omega], np.full(4, P.hover_speed), params=P)
        np.testing.assert_array_equal(plant[6:9], eta_dot)
        model = rate_model(euler, omega, 0.0, P, "exact")[0]
        np.testing.assert_allclose(model, eta_dot, rtol=1e-15, atol=1e-15)


def test_lpv_model_small_angle_equals_plant_body_accelerations() -> None:
    # A(sigma) x + B u with x's rates = the scheduling body rates reproduces p', q', r' of the plant exactly,
    # gyroscopic term included: Omega and u come from the same random motor speeds.
    rng = np.random.default_rng(1)
    for _ in range(50):
        w = rng.uniform(P.omega_min, P.omega_max, 4)
        u = mix(w, P)[1:]
        big_omega = w[0] - w[1] + w[2] - w[3]
        euler, rates = rng.uniform(-0.8, 0.8, 3), rng.normal(0.0, 3.0, 3)
        plant = derivative(np.r_[np.zeros(6), euler, rates], w, params=P)
        a, b = lpv_matrices(euler, rates, big_omega, P, kinematics="small_angle")
        x = np.zeros(6)
        x[ANGLES], x[RATES] = euler, rates
        np.testing.assert_allclose((a @ x + b @ u)[RATES], plant[9:12], rtol=1e-10, atol=1e-9)


def test_lpv_model_exact_equals_plant_euler_accelerations() -> None:
    # With exact kinematics, A(sigma) x + B(sigma) u is the plant's Euler-angle acceleration
    # d/dt W(eta) omega, computed here independently by a central difference along the plant's derivative.
    rng = np.random.default_rng(2)
    h = 1e-6
    for _ in range(50):
        w = rng.uniform(P.omega_min, P.omega_max, 4)
        u = mix(w, P)[1:]
        big_omega = w[0] - w[1] + w[2] - w[3]
        euler, rates = rng.uniform(-1.2, 1.2, 3), rng.normal(0.0, 3.0, 3)
        plant = np.asarray(derivative(np.r_[np.zeros(6), euler, rates], w, params=P))
        d_euler, d_rates = plant[6:9], plant[9:12]
        ahead = np.array(euler_rates(euler + h * d_euler, rates + h * d_rates))
        behind = np.array(euler_rates(euler - h * d_euler, rates - h * d_rates))
        euler_acc = (ahead - behind) / (2 * h)
        a, b = lpv_matrices(euler, rates, big_omega, P, kinematics="exact")
        x = np.zeros(6)
        x[ANGLES], x[RATES] = euler, euler_rates(euler, rates)
        xdot = a @ x + b @ u
        np.testing.assert_allclose(xdot[ANGLES], d_euler, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(xdot[RATES], euler_acc, rtol=1e-6, atol=1e-5)


def test_gyroscopic_signs_follow_the_plant_not_the_teaching_example() -> None:
    # p' has -J q Omega / Ixx and q' has +J p Omega / Iyy (the teaching example's copies print the opposite).
    a, _ = lpv_matrices(np.zeros(3), np.zeros(3), 700.0, P)
    assert a[1, 3] == pytest.approx(-P.rotor_inertia * 700.0 / P.Ixx, rel=1e-12)
    assert a[3, 1] == pytest.approx(+P.rotor_inertia * 700.0 / P.Iyy, rel=1e-12)
    w = np.array([600.0, 400.0, 600.0, 400.0])  # Omega = +400 rad/s, no moments
    plant = derivative([0, 0, 0, 0, 0, 0, 0, 0, 0, 0.0, 2.0, 0.0], w, params=P)
    assert plant[9] == pytest.approx(-P.rotor_inertia * 2.0 * 400.0 / P.Ixx, rel=1e-12)


@pytest.mark.parametrize("kinematics", ["exact", "small_angle"])
def test_zoh_series_equals_scipy_expm(kinematics: str) -> None:
    # The per-step truncated phi-function series (and its expm hand-over for large ||M dt||) equals
    # expm([[A, B], [0, 0]] dt) to machine precision; forward Euler is I + dt A, dt B exactly.
    rng = np.random.default_rng(3)
    zoh = AttitudeMPC(P, MPCConfig(kinematics=kinematics))
    euler_mpc = AttitudeMPC(P, MPCConfig(kinematics=kinematics, discretisation="euler"))
    for i in range(60):
        euler, rates = rng.uniform(-1.0, 1.0, 3), rng.normal(0.0, 4.0, 3) * (30.0 if i % 5 == 0 else 1.0)
        big_omega = rng.uniform(-1500.0, 1500.0)
        a, b = lpv_matrices(euler, rates, big_omega, P, kinematics)
        for mpc, method in ((zoh, "zoh"), (euler_mpc, "euler")):
            ad, bd = discretise(a, b, 0.01, method)
            a_aug = mpc.augmented_model(euler, rates, big_omega)
            np.testing.assert_allclose(a_aug[:6, :6], ad, rtol=0, atol=4e-15 * np.abs(ad).max())
            np.testing.assert_allclose(a_aug[:6, 6:], bd, rtol=0, atol=4e-15 * np.abs(bd).max())
            np.testing.assert_array_equal(a_aug[6:], np.c_[np.zeros((3, 6)), np.eye(3)])


def test_phi_functions_are_the_integrals_of_the_exponential() -> None:
    m = np.array([[0.0, -0.3, 2.0], [0.3, 0.0, -1.0], [0.5, 0.4, 0.0]])
    for dt in (0.01, 0.1, 1.0):  # the last one takes the expm branch
        phi0, phi1, phi2 = phi_functions(m, dt)
        s = np.linspace(0.0, dt, 2001)
        exps = np.array([scipy.linalg.expm(m * v) for v in s])
        np.testing.assert_allclose(phi0, exps[-1], atol=1e-14)
        np.testing.assert_allclose(phi1, np.trapezoid(exps, s, axis=0), atol=1e-7 * dt)
        inner = np.array([np.trapezoid(exps[: i + 1], s[: i + 1], axis=0) for i in range(s.size)])
        np.testing.assert_allclose(phi2, np.trapezoid(inner, s, axis=0), atol=1e-7 * dt**2)


def test_series_order_table_equals_the_series_bound() -> None:
    """The per-step look-up of the truncation order is the loop of series_order, at its step points too."""
    rng = np.random.default_rng(7)
    norms = np.r_[rng.uniform(0.0, 0.5, 20_000), 10.0 ** rng.uniform(-18, -0.31, 20_000), 0.0]
    limits = np.array(disc.ORDER_LIMITS)
    limits = limits[limits <= 0.5]
    norms = np.r_[norms, limits, np.nextafter(limits, 1.0), np.nextafter(limits, 0.0)]
    for x in norms.tolist():
        assert disc.series_order_lookup(x) == disc.series_order(x), x
