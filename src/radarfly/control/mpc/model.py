"""The LPV attitude model of the inner loop: scheduled A(sigma), B(sigma), the motor-speed set of the moments.

Eqs. (14)-(17) of the paper with exact Z-Y-X Euler kinematics (the Euler rates themselves come from
:mod:`~radarfly.vehicle.kinematics`, shared with the plant), the state layout of eq. (18) and the motor-speed
polytope of the moments at a given collective thrust. The discretisation is in
:mod:`radarfly.control.mpc.discretise`. See ``docs/attitude_mpc.md``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from radarfly.vehicle import VehicleParams, squared_speeds
from radarfly.vehicle.kinematics import euler_rates_from_trig

#: Indices of the angles and of the Euler rates in the 6-state ``x`` (and in the 9-state augmented one).
ANGLES = np.array([0, 2, 4])
RATES = np.array([1, 3, 5])
#: Index of the previous input ``u_{k-1}`` in the augmented state of eq. (18).
INPUTS = np.array([6, 7, 8])
N_STATE, N_INPUT, N_AUG = 6, 3, 9
#: The output map ``y = C x~`` (3x9) of eq. (18): the angles (phi, theta, psi) of the augmented state.
OUTPUT = np.zeros((3, N_AUG))
OUTPUT[[0, 1, 2], ANGLES] = 1.0
OUTPUT.flags.writeable = False


@dataclass(frozen=True)
class Layout:
    """Where the parts of the augmented state sit: eq. (18) as printed, or with the motor lag.

    Without lag (``vehicle.motor_tau == 0``, the paper): ``x~ = [x (6); u_{k-1} (3)]``, 9 states. With lag:
    ``x~ = [x (6); M_act (3); u_{k-1} (3)]``, 12 states, the acting moments ``M_act`` following the
    commanded ones through ``M_act' = (u - M_act) / tau`` (section 3.1 of ``docs/attitude_mpc.md``).
    """

    n_aug: int
    """Size of the augmented state, 9 or 12."""
    inputs: np.ndarray
    """Indices of the previous command ``u_{k-1}`` (the columns of ``B~`` in ``A~``)."""
    acting: np.ndarray | None
    """Indices of the acting moments, None without lag."""
    output: np.ndarray
    """The output map ``C`` (3, n_aug): the angles."""
    tau: float
    """The motor time constant of the model, s (0: no lag)."""


def layout(params: VehicleParams) -> Layout:
    """The augmented-state layout of the controller's vehicle model: with the motor lag iff motor_tau > 0."""
    tau = float(params.motor_tau)
    if tau <= 0.0:
        return Layout(N_AUG, INPUTS, None, OUTPUT, 0.0)
    out = np.zeros((3, N_AUG + 3))
    out[[0, 1, 2], ANGLES] = 1.0
    out.flags.writeable = False
    return Layout(N_AUG + 3, INPUTS + 3, INPUTS.copy(), out, tau)


def lagged_matrices(a: np.ndarray, b: np.ndarray, tau: float) -> tuple[np.ndarray, np.ndarray]:
    """Continuous model with the motor lag: ``[x; M_act]' = [[A, B], [0, -I/tau]] [x; M_act] + [0; I/tau] u``.

    ``a`` (6x6), ``b`` (6x3) of :func:`lpv_matrices`; returns (9x9, 9x3). The plant's lag acts on each motor
    speed, the moments on squared speeds: ``d(w^2)/dt = 2 w (w_c - w) / tau = (w_c^2 - w^2) / tau`` up to
    the relative term ``(w_c - w) / (2 w)``, so near the operating point the moments (linear in the squared
    speeds) follow their command with the same tau.
    """
    a_l = np.zeros((N_AUG, N_AUG))
    a_l[:N_STATE, :N_STATE], a_l[:N_STATE, N_STATE:] = a, b
    a_l[N_STATE:, N_STATE:] = -np.eye(N_INPUT) / tau
    b_l = np.zeros((N_AUG, N_INPUT))
    b_l[N_STATE:] = np.eye(N_INPUT) / tau
    return a_l, b_l


def inertia_terms(params: VehicleParams) -> tuple[float, float, float, float, float]:
    """(J/Ixx, J/Iyy, (Iyy-Izz)/Ixx, (Izz-Ixx)/Iyy, (Ixx-Iyy)/(2 Izz)), the constants of M_b(sigma)."""
    ixx, iyy, izz, j = params.Ixx, params.Iyy, params.Izz, params.rotor_inertia
    return j / ixx, j / iyy, (iyy - izz) / ixx, (izz - ixx) / iyy, 0.5 * (ixx - iyy) / izz


def rate_model(
    euler: np.ndarray,
    body_rates: np.ndarray,
    big_omega: float,
    params: VehicleParams,
    kinematics: str = "exact",
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Return the rate rows of eq. (17): ``eta'' = M(sigma) eta' + B(sigma) u`` on the Euler rates eta'.

    Returns ``(eta', M, B)``: the Euler rates (3,) rad/s of the measured state, and the 3x3 blocks.

    * ``kinematics="small_angle"`` (the paper's eqs. (14)-(16), ``phi'' = p'`` etc.): ``M = M_b``,
      ``B = I^-1``; exact at level attitude for the body accelerations.
    * ``kinematics="exact"``: with ``eta' = W(eta) omega`` (Z-Y-X), ``eta'' = W omega' + W' omega``, so
      ``M = (W M_b + W') W^-1`` and ``B = W I^-1``; at the scheduling point ``M eta' + B u`` is exactly
      the plant's Euler-angle acceleration, at any attitude (|theta| < 90 deg).

    Parameters
    ----------
    euler
        Scheduling attitude (phi, theta, psi), rad.
    body_rates
        Scheduling body rates (p, q, r), rad/s.
    big_omega
        Signed rotor-speed sum ``w1 - w2 + w3 - w4``, rad/s.
    params
        The vehicle.
    kinematics
        ``"exact"`` or ``"small_angle"``.
    """
    return _rate_model(
        float(euler[0]),
        float(euler[1]),
        body_rates.tolist() if isinstance(body_rates, np.ndarray) else [float(v) for v in body_rates],
        float(big_omega),
        inertia_terms(params),
        1.0 / params.inertia,
        kinematics == "exact",
    )


def _rate_model(
    phi: float,
    theta: float,
    rates: list[float],
    big_omega: float,
    c: tuple[float, float, float, float, float],
    inv_inertia: np.ndarray,
    exact: bool,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """:func:`rate_model` as arrays ``(eta' (3,), M (3, 3), B (3, 3))`` from :func:`rate_model_floats`."""
    p, q, r = rates
    i0, i1, i2 = (float(v) for v in inv_inertia)
    eta_dot, m, b = rate_model_floats(phi, theta, p, q, r, big_omega, c, (i0, i1, i2), exact)
    return np.array(eta_dot), np.array(m).reshape(3, 3), np.array(b).reshape(3, 3)


Mat3 = tuple[float, float, float, float, float, float, float, float, float]
"""A 3x3 matrix as 9 floats, row-major (the per-step model is computed in plain floats: cheaper than numpy
calls at this size)."""


def rate_model_floats(
    phi: float,
    theta: float,
    p: float,
    q: float,
    r: float,
    big_omega: float,
    c: tuple[float, float, float, float, float],
    inv_inertia: tuple[float, float, float],
    exact: bool,
) -> tuple[tuple[float, float, float], Mat3, Mat3]:
    """:func:`rate_model` in floats: ``(eta', M, B)`` with M and B as row-major 9-tuples.

    ``c`` is :func:`inertia_terms`, ``inv_inertia`` = (1/Ixx, 1/Iyy, 1/Izz). Near theta = +-90 deg cos
    theta is kept at +-1e-6.
    """
    jx, jy, a1, a2, a3h = c
    m_body = (0.0, -jx * big_omega, a1 * q, jy * big_omega, 0.0, a2 * p, a3h * q, a3h * p, 0.0)
    sf, cf = math.sin(phi), math.cos(phi)
    sth, cth = math.sin(theta), math.cos(theta)
    if abs(cth) < 1e-6:
        cth = math.copysign(1e-6, cth)
    sec = 1.0 / cth
    tth = sth * sec
    # the Euler rates from radarfly.vehicle.kinematics; W below is the same map as a matrix
    dphi, dtheta, dpsi = euler_rates_from_trig(sf, cf, sth, cth, p, q, r)
    i0, i1, i2 = inv_inertia
    if not exact:
        return (dphi, dtheta, dpsi), m_body, (i0, 0.0, 0.0, 0.0, i1, 0.0, 0.0, 0.0, i2)
    w = (1.0, sf * tth, cf * tth, 0.0, cf, -sf, 0.0, sf * sec, cf * sec)
    w_inv = (1.0, 0.0, -sth, 0.0, cf, sf * cth, 0.0, -sf, cf * cth)
    sec2 = sec * sec
    w_dot = (
        0.0,
        dphi * cf * tth + dtheta * sf * sec2,
        -dphi * sf * tth + dtheta * cf * sec2,
        0.0,
        -dphi * sf,
        -dphi * cf,
        0.0,
        dphi * cf * sec + dtheta * sf * sth * sec2,
        -dphi * sf * sec + dtheta * cf * sth * sec2,
    )
    wm = mat3_mul(w, m_body)
    w0, w1, w2, w3, w4, w5, w6, w7, w8 = wm
    m_eta = mat3_mul(
        (
            w0 + w_dot[0], w1 + w_dot[1], w2 + w_dot[2], w3 + w_dot[3], w4 + w_dot[4],
            w5 + w_dot[5], w6 + w_dot[6], w7 + w_dot[7], w8 + w_dot[8],
        ),
        w_inv,
    )  # fmt: skip
    b_eta = (w[0] * i0, w[1] * i1, w[2] * i2, 0.0, w[4] * i1, w[5] * i2, 0.0, w[7] * i1, w[8] * i2)
    return (dphi, dtheta, dpsi), m_eta, b_eta


def mat3_mul(a: Mat3, b: Mat3) -> Mat3:
    """Product of two 3x3 matrices given as row-major 9-tuples."""
    a0, a1, a2, a3, a4, a5, a6, a7, a8 = a
    b0, b1, b2, b3, b4, b5, b6, b7, b8 = b
    return (
        a0 * b0 + a1 * b3 + a2 * b6,
        a0 * b1 + a1 * b4 + a2 * b7,
        a0 * b2 + a1 * b5 + a2 * b8,
        a3 * b0 + a4 * b3 + a5 * b6,
        a3 * b1 + a4 * b4 + a5 * b7,
        a3 * b2 + a4 * b5 + a5 * b8,
        a6 * b0 + a7 * b3 + a8 * b6,
        a6 * b1 + a7 * b4 + a8 * b7,
        a6 * b2 + a7 * b5 + a8 * b8,
    )


def lpv_matrices(
    euler: np.ndarray,
    body_rates: np.ndarray,
    big_omega: float,
    params: VehicleParams,
    kinematics: str = "exact",
) -> tuple[np.ndarray, np.ndarray]:
    """Continuous ``A(sigma)`` (6x6), ``B(sigma)`` (6x3) of eq. (17) on ``x = [phi, phi', ..., psi']``.

    ``A`` has 1 from each rate to its angle and the block ``M`` of :func:`rate_model` on the rates; ``B`` has
    the block ``B`` of :func:`rate_model` on the rate rows. Arguments as :func:`rate_model`.
    """
    _, m, b_r = rate_model(euler, body_rates, big_omega, params, kinematics)
    a = np.zeros((N_STATE, N_STATE))
    a[ANGLES, RATES] = 1.0
    a[np.ix_(RATES, RATES)] = m
    b = np.zeros((N_STATE, N_INPUT))
    b[RATES] = b_r
    return a, b


# --------------------------------------------------------------------------------------------- constraints


def motor_rows(params: VehicleParams) -> np.ndarray:
    """Rows ``T`` (4x3) with ``w_i^2 = U1/(4 ct) + Delta (T u)_i``, ``u = (U2, U3, U4)``, ``Delta`` the span.

    The moment columns of the mixer's inverse (:func:`radarfly.vehicle.squared_speeds`, which follows
    ``params.frame``); + frame: ``w1^2 = a - c - d``, ``w2^2 = a + b + d``, ``w3^2 = a + c - d``,
    ``w4^2 = a - b + d`` with ``a = U1/(4 ct)``, ``b = U2/(2 ct l)``, ``c = U3/(2 ct l)``, ``d = U4/(4 cq)``;
    the rows are divided by ``Delta = omega_max^2 - omega_min^2`` so the constraints are O(1).
    """
    span = params.omega_max**2 - params.omega_min**2
    cols = [squared_speeds(0.0, *e, params) for e in ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0))]
    return np.array(cols).T / span


def moment_set(params: VehicleParams, thrust: float, reserve: float) -> tuple[float, float, float]:
    """Return the motor-speed set of the moments at thrust U1: ``lower <= T u <= upper`` (see motor_rows).

    ``a = U1/(4 ct)`` is clamped into ``[omega_min^2 + reserve Delta, omega_max^2 - reserve Delta]`` so the
    moments always keep some authority (attitude has priority over thrust: the mixer must then realise the
    clamped thrust). Returns ``(lower, upper, thrust_used)`` with thrust_used in N.
    """
    lo2, hi2 = params.omega_min**2, params.omega_max**2
    span = hi2 - lo2
    a_raw = thrust / (4.0 * params.ct) if math.isfinite(thrust) else 0.5 * (lo2 + hi2)
    a = min(max(a_raw, lo2 + reserve * span), hi2 - reserve * span)
    # unclamped: the thrust itself (4 ct (U1 / 4 ct) can differ from U1 in its last bit)
    used = thrust if a == a_raw and math.isfinite(thrust) else 4.0 * params.ct * a
    return (lo2 - a) / span, (hi2 - a) / span, used


def signed_rotor_sum(
    params: VehicleParams, thrust: float, moments: np.ndarray | tuple[float, float, float]
) -> float:
    """``Omega = w1 - w2 + w3 - w4`` (rad/s) of the motor speeds that realise (U1, U2, U3, U4), clamped."""
    u2, u3, u4 = moments.tolist() if isinstance(moments, np.ndarray) else (float(v) for v in moments)
    s1, s2, s3, s4 = squared_speeds(thrust, u2, u3, u4, params)  # the frame's mixer inverse
    lo2, hi2 = params.omega_min**2, params.omega_max**2
    sqrt = math.sqrt
    return (
        sqrt(min(max(s1, lo2), hi2))
        - sqrt(min(max(s2, lo2), hi2))
        + sqrt(min(max(s3, lo2), hi2))
        - sqrt(min(max(s4, lo2), hi2))
    )
