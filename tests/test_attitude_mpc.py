"""LPV-MPC attitude loop (paper section 3.2): condensed QP vs a direct cvxpy twin, flights, interface.

The model and its discretisation are tested in tests/test_mpc_model.py, the fast path against the readable
spec in tests/test_mpc_spec.py.

The stated closed-loop figures (docs/attitude_mpc.md) are asserted here, on the nonlinear plant (RK4, two
sub-steps per 10 ms control period, thrust held at hover, motors from unmix of [U1, U2, U3, U4]).
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass

import cvxpy as cp
import daqp
import numpy as np
import pytest

from radarfly.control.mpc import AttitudeMPC, MPCConfig, QPData
from radarfly.control.mpc.model import ANGLES, INPUTS, RATES, lpv_matrices, moment_set, signed_rotor_sum
from radarfly.errors import ScenarioError
from radarfly.vehicle import Quadrotor, QuadState, VehicleParams, derivative, unmix

P = VehicleParams()
DEG = math.pi / 180.0


def scaled_airframe(mass: float) -> VehicleParams:
    """Geometric scaling of the reference airframe: length ~ m^(1/3), inertia ~ m^(5/3).

    Thrust coefficient ~ m (same motor-speed range, same hover speed), yaw coefficient ~ m^(4/3)
    (torque ~ thrust x propeller size), rotor inertia ~ m^(5/3).
    """
    s = mass / P.mass
    return VehicleParams(
        mass=mass,
        Ixx=P.Ixx * s ** (5 / 3),
        Iyy=P.Iyy * s ** (5 / 3),
        Izz=P.Izz * s ** (5 / 3),
        ct=P.ct * s,
        cq=P.cq * s ** (4 / 3),
        arm=P.arm * s ** (1 / 3),
        rotor_inertia=P.rotor_inertia * s ** (5 / 3),
    )


# ----------------------------------------------------------------------------------------- closed loop


@dataclass
class Flight:
    t: np.ndarray  # (n+1,) s
    euler: np.ndarray  # (n+1, 3) rad
    moments: np.ndarray  # (n, 3) N m
    speeds_unclamped: np.ndarray  # (n, 4) rad/s (NaN where a square would be negative)
    fallbacks: int


def fly(
    mpc: AttitudeMPC, params: VehicleParams, ref: np.ndarray, duration: float, substeps: int = 2
) -> Flight:
    """Hold U1 at hover, close the loop on the RK4 plant; big_omega from the motors last commanded."""
    quad = Quadrotor(params)
    x = QuadState(pos=[0.0, 0.0, 50.0]).as_vector().tolist()
    n = int(round(duration / mpc.dt))
    u1 = params.hover_thrust
    euler, moments, speeds = np.zeros((n + 1, 3)), np.zeros((n, 3)), np.zeros((n, 4))
    big_omega = 0.0
    for k in range(n):
        state = QuadState.from_vector(np.asarray(x))
        u, _ = mpc.step(state, ref, thrust=u1, big_omega=big_omega)
        w = unmix(np.r_[u1, u], params)
        big_omega = float(w[0] - w[1] + w[2] - w[3])
        w2 = _squared_speeds(np.r_[u1, u], params)
        speeds[k] = np.sqrt(np.where(w2 >= 0.0, w2, np.nan))
        moments[k] = u
        for _ in range(substeps):
            x = quad.step_vector(x, w.tolist(), mpc.dt / substeps)
        euler[k + 1] = x[6:9]
    return Flight(np.arange(n + 1) * mpc.dt, euler, moments, speeds, mpc.qp_infeasible_steps)


def _squared_speeds(inputs: np.ndarray, params: VehicleParams) -> np.ndarray:
    ct, cq, arm = params.ct, params.cq, params.arm
    a, b, c, d = (
        inputs[0] / (4 * ct),
        inputs[1] / (2 * ct * arm),
        inputs[2] / (2 * ct * arm),
        inputs[3] / (4 * cq),
    )
    return np.array([a - c - d, a + b + d, a + c - d, a - b + d])


def settling_and_overshoot(
    t: np.ndarray, y: np.ndarray, target: float, band: float = 0.02
) -> tuple[float, float]:
    """(2% settling time s, overshoot % of the step) of a step response from y[0] to target."""
    step = target - y[0]
    outside = np.nonzero(np.abs(y - target) > band * abs(step))[0]
    if outside.size and outside[-1] == y.size - 1:
        settle = math.inf
    else:
        settle = float(t[outside[-1] + 1]) if outside.size else 0.0
    overshoot = max(0.0, float(np.max((y - target) * np.sign(step)))) / abs(step) * 100.0
    return settle, overshoot


# ----------------------------------------------------------------------------------------- condensed QP


def direct_solution(mpc: AttitudeMPC, qp: QPData) -> np.ndarray:
    """The same problem, not condensed: states and increments as variables, dynamics as equalities."""
    n = mpc.horizon
    x = cp.Variable((9, n + 1))
    du = cp.Variable((3, n))
    sqrt_q = np.sqrt(np.diag(mpc.stage_weight))
    vals, vecs = np.linalg.eigh(mpc.terminal_weight)
    sqrt_terminal = (vecs * np.sqrt(np.clip(vals, 0.0, None))).T
    # the terminal target: reference angles at N, reference Euler rates and the trim moments u_ss
    terminal_ref = np.zeros(9)
    terminal_ref[ANGLES], terminal_ref[RATES], terminal_ref[INPUTS] = qp.y_ref[-1], qp.rates_ref, qp.u_ss
    cons = [x[:, 0] == qp.x0]
    cost = cp.sum_squares(sqrt_terminal @ (x[:, n] - terminal_ref))
    for k in range(n):
        cons += [x[:, k + 1] == qp.a_aug @ x[:, k] + qp.b_aug @ du[:, k]]
        cons += [du[:, k] <= qp.du_upper[3 * k : 3 * k + 3], du[:, k] >= qp.du_lower[3 * k : 3 * k + 3]]
        cons += [qp.moment_rows @ x[6:9, k + 1] <= qp.moment_upper]
        cons += [qp.moment_rows @ x[6:9, k + 1] >= qp.moment_lower]
        cost += cp.quad_form(du[:, k], mpc.du_weight)
        if k >= 1:
            cost += cp.sum_squares(cp.multiply(sqrt_q, x[ANGLES, k] - qp.y_ref[k - 1]))
    prob = cp.Problem(cp.Minimize(cost), cons)
    # Interior point: x is accurate to ~sqrt(gap / curvature), so the gap must be far below 1e-12 for 1e-6
    # in dU; at these tolerances Clarabel sometimes reports "inaccurate" with a solution good to ~1e-8.
    # Rarely Clarabel cannot reach 1e-15 and raises; 1e-13 then still gives dU to ~1e-12.
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        try:
            prob.solve(
                solver=cp.CLARABEL, tol_gap_abs=1e-15, tol_gap_rel=1e-15, tol_feas=1e-14, max_iter=1000
            )
        except cp.error.SolverError:
            prob.solve(
                solver=cp.CLARABEL, tol_gap_abs=1e-13, tol_gap_rel=1e-13, tol_feas=1e-12, max_iter=1000
            )
    assert prob.status in (cp.OPTIMAL, cp.OPTIMAL_INACCURATE)
    return np.asarray(du.value).T.reshape(-1)


CONFIGS = {
    "default": MPCConfig(),
    "du_bounds": MPCConfig(du_max=(0.02, 0.02, 0.01), horizon=6),
    "paper": MPCConfig.preset("paper"),
    "terminal_s": MPCConfig(s=(50.0, 50.0, 20.0), discretisation="euler"),
}


@pytest.mark.parametrize("name", sorted(CONFIGS))
def test_condensed_qp_equals_direct_cvxpy_problem(name: str) -> None:
    rng, rng_rates = np.random.default_rng(4), np.random.default_rng(5)
    mpc = AttitudeMPC(P, CONFIGS[name])
    n_active = 0
    for i in range(20):
        euler = np.r_[rng.uniform(-0.6, 0.6, 2), rng.uniform(-math.pi, math.pi)]
        state = QuadState(euler=euler, omega=rng.normal(0.0, 2.0, 3))
        refs = euler + rng.uniform(-1.0, 1.0, (mpc.horizon, 3)) * (3.0 if i % 2 else 0.3)
        # reference rates of the terminal target: explicit zeros (set-point changes: a jump in the last row is
        # no ramp), explicit random ones, or None: the finite differences of a previewed ramp (a turn)
        rate_refs = (np.zeros(3), np.zeros(3), rng_rates.normal(0.0, 1.0, (mpc.horizon, 3)), None)[i % 4]
        if rate_refs is None:
            rates = rng_rates.normal(0.0, 1.5, 3)
            refs = refs[0] + np.outer(np.arange(mpc.horizon), rates) * mpc.dt
        thrust = P.hover_thrust * rng.uniform(0.6, 1.5)
        u_prev = 0.15 * mpc.moment_bound * rng.uniform(-1.0, 1.0, 3)  # inside the motor set at that thrust
        mpc.reset(moments=u_prev)
        qp = mpc.build_qp(
            state, refs, thrust, big_omega=rng.uniform(-800.0, 800.0), euler_rate_ref_horizon=rate_refs
        )
        if rate_refs is None:
            np.testing.assert_allclose(qp.rates_ref, rates, rtol=1e-9, atol=1e-9)
            assert np.abs(qp.u_ss).max() > 0.0
        else:
            np.testing.assert_array_equal(qp.rates_ref, np.reshape(rate_refs, (-1, 3))[-1])
        du, _, status, info = daqp.solve(qp.H, qp.f, qp.A, qp.bounds_upper, qp.bounds_lower)
        assert status == 1
        n_active += bool(np.any(info["lam"] != 0.0))
        direct = direct_solution(mpc, qp)
        np.testing.assert_allclose(du, direct, atol=1e-6)
        cost = 0.5 * du @ qp.H @ du + qp.f @ du
        assert cost <= 0.5 * direct @ qp.H @ direct + qp.f @ direct + 1e-9  # DAQP's is the better optimum
        # and step() applies the first increment of that solution
        moments, step_info = mpc.step(
            state,
            refs[0],
            thrust=thrust,
            big_omega=qp.big_omega,
            euler_ref_horizon=refs,
            euler_rate_ref_horizon=rate_refs,
        )
        np.testing.assert_allclose(moments, u_prev + du[:3], atol=1e-9)
        assert not step_info["fallback"]
    assert n_active >= 5, f"only {n_active} of 20 cases had active constraints"


def test_hessian_is_symmetric_positive_definite_and_constraints_constant() -> None:
    mpc = AttitudeMPC(P)
    state = QuadState(euler=[0.2, -0.1, 1.0], omega=[1.0, -2.0, 0.5])
    qp1 = mpc.build_qp(state, np.array([0.3, 0.0, 0.5]), P.hover_thrust)
    qp2 = mpc.build_qp(QuadState(omega=[-3.0, 0.0, 2.0]), np.zeros(3), 1.3 * P.hover_thrust, 300.0)
    np.testing.assert_allclose(qp1.H, qp1.H.T, atol=1e-12 * np.abs(qp1.H).max())
    assert np.linalg.eigvalsh(qp1.H).min() > 0.0
    assert qp1.A is qp2.A  # sigma-independent: built once
    assert qp1.H.shape == (12, 12) and qp1.A.shape == (16, 12) and qp1.bounds_upper.shape == (28,)


def test_qp_data_is_a_copy_not_the_controllers_step_buffers() -> None:
    """The per-step path assembles into persistent buffers; a QPData must not change with the next build."""
    mpc = AttitudeMPC(P)
    state = QuadState(euler=[0.2, -0.1, 1.0], omega=[1.0, -2.0, 0.5])
    ramp = np.array([[0.3, 0.0, 0.5 + 0.01 * k] for k in range(1, 5)])
    qp1 = mpc.build_qp(state, ramp, P.hover_thrust, 40.0)
    kept = {
        name: np.array(getattr(qp1, name))
        for name in ("H", "f", "bounds_upper", "bounds_lower", "a_aug", "x0", "y_ref")
    }
    mpc.build_qp(QuadState(omega=[-3.0, 0.0, 2.0]), np.zeros(3), 1.3 * P.hover_thrust, 300.0)
    mpc.step(QuadState(euler=[-0.3, 0.2, -2.0]), np.array([0.1, 0.1, 0.1]), thrust=0.7 * P.hover_thrust)
    for name, value in kept.items():
        np.testing.assert_array_equal(getattr(qp1, name), value, err_msg=name)
    # and building the same QP again gives the same numbers (no state leaks from the buffers but u_prev)
    mpc.reset()
    again = AttitudeMPC(P).build_qp(state, ramp, P.hover_thrust, 40.0)
    np.testing.assert_allclose(mpc.build_qp(state, ramp, P.hover_thrust, 40.0).H, again.H, rtol=1e-13)


@pytest.mark.parametrize("yaw_rate", [0.0, 0.6, -2.5])
def test_step_ramp_form_equals_step_with_the_explicit_horizon(yaw_rate: float) -> None:
    """The cascade's form step(yaw_rate=...) is step() on the ramp horizon, the ramp's rate as terminal."""
    ramp, full = AttitudeMPC(P), AttitudeMPC(P)
    rng = np.random.default_rng(3)
    for _ in range(30):
        state = QuadState(euler=rng.uniform(-0.4, 0.4, 3) + [0.0, 0.0, 3.0], omega=rng.uniform(-1.0, 1.0, 3))
        roll, pitch, yaw = rng.uniform(-0.3, 0.3, 3).tolist()
        yaw -= 3.2  # across +-pi from the measured yaw: the wrap is exercised
        thrust = float(rng.uniform(0.8, 1.2) * P.hover_thrust)
        u_ramp, info_ramp = ramp.step(
            state, (roll, pitch, yaw), thrust=thrust, big_omega=20.0, yaw_rate=yaw_rate
        )
        rows = np.array([(roll, pitch, yaw + k * ramp.dt * yaw_rate) for k in range(1, ramp.horizon + 1)])
        rates = None if yaw_rate == 0.0 else np.array([0.0, 0.0, yaw_rate])
        u_full, info_full = full.step(
            state,
            rows[0],
            thrust=thrust,
            big_omega=20.0,
            euler_ref_horizon=rows,
            euler_rate_ref_horizon=rates,
        )
        np.testing.assert_allclose(u_ramp, u_full, rtol=1e-12, atol=1e-15)
        assert info_ramp["qp_status"] == info_full["qp_status"]
    with pytest.raises(ValueError, match="not both"):
        ramp.step(QuadState(), (0.0, 0.0, 0.0), thrust=P.hover_thrust, yaw_rate=0.1, euler_ref_horizon=rows)


# ----------------------------------------------------------------------------------------- flights

# Stated figures (docs/attitude_mpc.md), default config, 100 Hz, N = 4, Riccati terminal cost:
ROLL_PITCH_SETTLE_S = 0.30  # measured 0.27 s for 10 deg
YAW_SETTLE_S = 0.60  # measured 0.56 s for 30 deg
# measured 8.1-8.2 %: the third-order Butterworth pattern of the LQ on a triple integrator
OVERSHOOT_PCT = 9.0
SATURATED_OVERSHOOT_PCT = 15.0  # 80 deg roll/pitch/yaw: 7.3 / 7.3 / 6.8 %; -170 deg yaw: 13.4 %
FAMILY_ROLL_SETTLE_S, FAMILY_YAW_SETTLE_S = 0.35, 0.70  # 0.5 / 0.7 / 1.5 kg: 0.26-0.31 s and 0.53-0.64 s


@pytest.mark.parametrize(
    ("axis", "amplitude_deg", "settle_s"),
    [(0, 10.0, ROLL_PITCH_SETTLE_S), (1, 10.0, ROLL_PITCH_SETTLE_S), (2, 30.0, YAW_SETTLE_S)],
)
def test_step_response_settles_with_stated_overshoot(
    axis: int, amplitude_deg: float, settle_s: float
) -> None:
    mpc = AttitudeMPC(P)
    ref = np.zeros(3)
    ref[axis] = amplitude_deg * DEG
    flight = fly(mpc, P, ref, 2.0)
    settle, overshoot = settling_and_overshoot(flight.t, flight.euler[:, axis], ref[axis])
    assert settle <= settle_s
    assert overshoot <= OVERSHOOT_PCT
    others = np.delete(flight.euler, axis, axis=1)
    assert np.abs(others).max() < 0.05 * DEG
    assert flight.fallbacks == 0


@pytest.mark.parametrize(("axis", "amplitude_deg"), [(0, 80.0), (1, -80.0), (2, 80.0), (2, -170.0)])
def test_moments_stay_in_bounds_when_the_reference_demands_more(axis: int, amplitude_deg: float) -> None:
    mpc = AttitudeMPC(P)
    ref = np.zeros(3)
    ref[axis] = amplitude_deg * DEG
    flight = fly(mpc, P, ref, 2.5)
    lo, hi = P.input_bounds()
    assert np.all(flight.moments <= hi[1:] + 1e-9) and np.all(flight.moments >= lo[1:] - 1e-9)
    # the motor-speed set at the commanded U1: the mixer never has to clip
    assert not np.any(np.isnan(flight.speeds_unclamped))
    assert flight.speeds_unclamped.min() >= P.omega_min - 1e-6
    assert flight.speeds_unclamped.max() <= P.omega_max + 1e-6
    # the constraint was active: the demanded step needs more than the motors give
    assert np.abs(flight.moments).max(axis=0)[axis] > 0.5 * hi[1 + axis]
    settle, overshoot = settling_and_overshoot(flight.t, flight.euler[:, axis], ref[axis])
    assert settle <= (0.35 if axis < 2 else 0.9)
    # a long saturation (-170 deg of yaw) is not seen by the 4-step horizon: 13.4 % (N = 16: 6.6 %)
    assert overshoot <= (OVERSHOOT_PCT if abs(amplitude_deg) < 100.0 else SATURATED_OVERSHOOT_PCT)
    assert flight.fallbacks == 0


@pytest.mark.parametrize("mass", [0.5, 0.698, 1.5])
def test_airframe_family_tracks_within_the_same_band_without_retuning(mass: float) -> None:
    params = scaled_airframe(mass)
    for axis, amplitude, settle_s in ((0, 10.0, FAMILY_ROLL_SETTLE_S), (2, 30.0, FAMILY_YAW_SETTLE_S)):
        mpc = AttitudeMPC(params)
        ref = np.zeros(3)
        ref[axis] = amplitude * DEG
        flight = fly(mpc, params, ref, 2.0)
        settle, overshoot = settling_and_overshoot(flight.t, flight.euler[:, axis], ref[axis])
        assert settle <= settle_s and overshoot <= OVERSHOOT_PCT


def test_paper_preset_flies_at_its_own_rate() -> None:
    # Ts 0.1 s, forward Euler, raw Q = 10 I, S = 20 I, R = 10 I: measured 0.7 s, no overshoot (10 deg roll).
    mpc = AttitudeMPC(P, MPCConfig.preset("paper"))
    assert mpc.dt == 0.1 and mpc.horizon == 4
    ref = np.array([10.0 * DEG, 0.0, 0.0])
    flight = fly(mpc, P, ref, 4.0, substeps=20)
    settle, overshoot = settling_and_overshoot(flight.t, flight.euler[:, 0], ref[0])
    assert settle <= 0.8 and overshoot <= 1.0


# ----------------------------------------------------------------------------------------- steady turns

#: The cascade's 30 s helix (r 5 m, 3 m/s): its bank (rad) and yaw rate (rad/s).
TURN_BANK, TURN_YAW_RATE = -0.18, 0.6


def fly_turn(
    mpc: AttitudeMPC, params: VehicleParams, bank: float, yaw_rate: float, duration: float, **step_kw: object
) -> np.ndarray:
    """A coordinated turn as the cascade commands it: bank held, the yaw ramp previewed over the horizon.

    Starts on the turn (trimmed attitude and body rates, zero previous moments); thrust tilt-compensated.
    Returns the attitude error (n, 3) rad, measured minus reference, after each step.
    """
    quad = Quadrotor(params)
    omega = [0.0, math.sin(bank) * yaw_rate, math.cos(bank) * yaw_rate]  # W^-1 (0, 0, psi') at theta = 0
    x = QuadState(pos=[0.0, 0.0, 50.0], euler=[bank, 0.0, 0.0], omega=omega).as_vector().tolist()
    n, u1, big_omega = int(round(duration / mpc.dt)), params.hover_thrust / math.cos(bank), 0.0
    preview = np.arange(1, mpc.horizon + 1) * mpc.dt
    err = np.zeros((n, 3))
    for k in range(n):
        t = k * mpc.dt
        horizon = np.column_stack(
            [np.full(mpc.horizon, bank), np.zeros(mpc.horizon), yaw_rate * (t + preview)]
        )
        state = QuadState.from_vector(np.asarray(x))
        u, _ = mpc.step(
            state, horizon[0], thrust=u1, big_omega=big_omega, euler_ref_horizon=horizon, **step_kw
        )
        w = unmix(np.r_[u1, u], params)
        big_omega = float(w[0] - w[1] + w[2] - w[3])
        for _ in range(2):
            x = quad.step_vector(x, w.tolist(), mpc.dt / 2)
        err[k] = np.asarray(x[6:9]) - (bank, 0.0, yaw_rate * (t + mpc.dt))
    return err


@pytest.mark.parametrize("mass", [0.5, 0.698, 1.5])
def test_steady_turn_has_no_yaw_lag_and_no_pitch_offset(mass: float) -> None:
    # The trim-trajectory terminal target (reference rates + u_ss): measured |error| < 1e-10 rad after 2 s.
    # The former zero target (rates and moments penalised around 0) held the measured bias of the cascade's
    # helix: 0.071 / 0.077 / 0.091 rad of yaw lag and -0.50 / -0.54 / -0.62 deg of pitch (0.5 / 0.7 / 1.5 kg).
    params = scaled_airframe(mass)
    err = fly_turn(AttitudeMPC(params), params, TURN_BANK, TURN_YAW_RATE, 3.0)
    assert np.abs(err[-100:]).max() < 1e-6
    old = fly_turn(
        AttitudeMPC(params, MPCConfig(terminal_target="zero")), params, TURN_BANK, TURN_YAW_RATE, 3.0
    )
    assert -0.1 < old[-100:, 2].mean() < -0.06 and -0.012 < old[-100:, 1].mean() < -0.008
    # the rates given explicitly instead of by finite differences of the horizon: the same flight
    explicit = fly_turn(
        AttitudeMPC(params),
        params,
        TURN_BANK,
        TURN_YAW_RATE,
        3.0,
        euler_rate_ref_horizon=np.array([0.0, 0.0, TURN_YAW_RATE]),
    )
    np.testing.assert_allclose(explicit, err, atol=1e-9)


def test_fast_turn_is_tracked_without_bias() -> None:
    # 30 deg bank at 2 rad/s of yaw: the zero target lags 0.24 rad and drops 4.8 deg of pitch.
    err = fly_turn(AttitudeMPC(P), P, -0.5, 2.0, 3.0)
    assert np.abs(err[-100:]).max() < 1e-6


@pytest.mark.parametrize("kinematics", ["exact", "small_angle"])
def test_trim_input_holds_the_reference_rates(kinematics: str) -> None:
    rng = np.random.default_rng(6)
    mpc = AttitudeMPC(P, MPCConfig(kinematics=kinematics))
    for _ in range(30):
        euler, body_rates = rng.uniform(-0.8, 0.8, 3), rng.normal(0.0, 2.0, 3)
        big_omega, eta_r = rng.uniform(-800.0, 800.0), rng.normal(0.0, 2.0, 3)
        u_ss = mpc.trim_input(euler, body_rates, big_omega, eta_r)
        # the frozen model holds the rates: M eta'_r + B u_ss = 0 ...
        a, b = lpv_matrices(euler, body_rates, big_omega, P, kinematics)
        x = np.zeros(6)
        x[RATES] = eta_r
        np.testing.assert_allclose((a @ x + b @ u_ss)[RATES], 0.0, atol=1e-12)
        # ... so the trim trajectory (angles ramping at eta'_r, u_ss held) solves the augmented model (18)
        target = np.zeros(9)
        target[ANGLES], target[RATES], target[INPUTS] = euler, eta_r, u_ss
        a_aug = mpc.augmented_model(euler, body_rates, big_omega)
        shifted = target.copy()
        shifted[ANGLES] += eta_r * mpc.dt
        np.testing.assert_allclose(a_aug @ target, shifted, atol=1e-12)


def test_trim_input_is_the_plants_steady_turn_moment() -> None:
    # A turn at constant bank and pitch (only psi' != 0) has constant body rates: with u_ss the plant's body
    # accelerations vanish (Coriolis omega x I omega, rotor gyroscope with Omega from the same motor speeds).
    rng = np.random.default_rng(7)
    mpc = AttitudeMPC(P)
    for _ in range(20):
        phi, theta, yaw_rate = rng.uniform(-0.6, 0.6), rng.uniform(-0.6, 0.6), rng.uniform(-3.0, 3.0)
        euler = np.array([phi, theta, rng.uniform(-math.pi, math.pi)])
        omega = yaw_rate * np.array(
            [-math.sin(theta), math.sin(phi) * math.cos(theta), math.cos(phi) * math.cos(theta)]
        )
        big_omega, w = 0.0, np.zeros(4)
        for _ in range(20):  # Omega depends on u_ss through the motor speeds: fixed point
            u_ss = mpc.trim_input(euler, omega, big_omega, np.array([0.0, 0.0, yaw_rate]))
            w = unmix(np.r_[P.hover_thrust, u_ss], P)
            big_omega = float(w[0] - w[1] + w[2] - w[3])
        plant = derivative(np.r_[np.zeros(6), euler, omega], w, params=P)
        np.testing.assert_allclose(plant[9:12], 0.0, atol=1e-9)
        assert plant[8] == pytest.approx(yaw_rate, rel=1e-12)


def test_reference_rates_from_the_horizon_or_given() -> None:
    mpc = AttitudeMPC(P)
    ramp = np.outer(np.arange(1, 5), [0.1, -0.2, 0.6]) * mpc.dt + [0.05, 0.0, 1.0]
    np.testing.assert_allclose(mpc.reference_rates(ramp), [0.1, -0.2, 0.6], rtol=1e-9)
    # a yaw ramp through +-pi: the difference is wrapped
    across = np.column_stack([np.zeros(4), np.zeros(4), _wrap(math.pi - 0.025 + 0.01 * np.arange(4))])
    np.testing.assert_allclose(mpc.reference_rates(across), [0.0, 0.0, 1.0], rtol=1e-9)
    np.testing.assert_array_equal(mpc.reference_rates(np.array([0.1, 0.2, 0.3])), 0.0)  # one held reference
    np.testing.assert_array_equal(mpc.reference_rates(ramp[:3]), 0.0)  # fewer rows: the last one is held
    np.testing.assert_array_equal(mpc.reference_rates(ramp, np.array([0.0, 0.0, 0.2])), [0.0, 0.0, 0.2])
    np.testing.assert_array_equal(mpc.reference_rates(ramp, np.zeros((2, 3))), 0.0)
    with pytest.raises(ValueError, match="euler_rate_ref_horizon"):
        mpc.reference_rates(ramp, np.zeros((5, 3)))
    state = QuadState(euler=[0.05, 0.0, 1.0], omega=[0.0, 0.0, 0.6])
    qp = mpc.build_qp(state, ramp, P.hover_thrust, 0.0)
    np.testing.assert_allclose(qp.terminal_ref[RATES], [0.1, -0.2, 0.6], rtol=1e-9)
    np.testing.assert_allclose(
        qp.terminal_ref[INPUTS], mpc.trim_input(state.euler, state.omega, 0.0, qp.rates_ref), rtol=1e-12
    )
    # no rates in the reference: the terminal target is the angles alone, as for a set-point
    held = mpc.build_qp(state, ramp[0], P.hover_thrust, 0.0)
    np.testing.assert_array_equal(held.terminal_ref[np.r_[RATES, INPUTS]], 0.0)
    zero = AttitudeMPC(P, MPCConfig(terminal_target="zero")).build_qp(state, ramp, P.hover_thrust, 0.0)
    np.testing.assert_array_equal(zero.terminal_ref[np.r_[RATES, INPUTS]], 0.0)


def test_cascade_helix_is_tracked_without_turn_bias() -> None:
    # the cascade engineer's case: 30 s helix (r 5 m, 3 m/s, 0.2 m/s climb), nominal plant, reference
    # airframe; measured 0.0003 mm RMSE and 4e-7 rad of yaw error (zero target: 1.54 mm, 0.077 rad yaw lag)
    from radarfly.control import make_controller
    from radarfly.sim import simulate
    from radarfly.sim.references import Helix

    res = simulate(make_controller("lpv-mpc-itasmc", P), Helix(duration=30.0), params=P)
    assert res.ok and res.metrics["rmse_pos_m"] < 1e-4
    yaw_err = _wrap(res.log.euler[:, 2] - res.log.ref_yaw)
    assert np.abs(yaw_err).max() < 1e-3


def _wrap(a: np.ndarray) -> np.ndarray:
    return np.remainder(np.asarray(a) + math.pi, 2.0 * math.pi) - math.pi


# ----------------------------------------------------------------------------------------- failures


def test_infeasible_qp_falls_back_to_clipped_moments_and_counts() -> None:
    # previous moments far outside the motor set at this thrust, increments too small to get back in
    mpc = AttitudeMPC(P, MPCConfig(du_max=(1e-4, 1e-4, 1e-4)))
    mpc.reset(moments=np.array([0.9, -0.9, 0.38]))
    state = QuadState(euler=[0.1, 0.0, 0.0])
    moments, info = mpc.step(state, np.zeros(3), thrust=P.hover_thrust)
    assert info["fallback"] and info["qp_status"] == -1
    assert mpc.qp_infeasible_steps == 1
    assert np.all(np.isfinite(moments))
    lo, hi = P.input_bounds()
    assert np.all(np.abs(moments) <= hi[1:] + 1e-12)
    w2 = _squared_speeds(np.r_[info["thrust_used"], moments], P)
    assert w2.min() >= P.omega_min**2 * (1 - 1e-9) and w2.max() <= P.omega_max**2 * (1 + 1e-9)


def test_nan_state_never_crashes_and_holds_finite_moments() -> None:
    mpc = AttitudeMPC(P)
    mpc.reset(moments=np.array([0.1, 0.0, 0.0]))
    moments, info = mpc.step(QuadState(euler=[np.nan, 0.0, 0.0]), np.zeros(3), thrust=P.hover_thrust)
    assert info["fallback"] and mpc.qp_infeasible_steps == 1
    np.testing.assert_allclose(moments, [0.1, 0.0, 0.0])
    moments, info = mpc.step(QuadState(), np.zeros(3), thrust=math.nan)
    assert info["fallback"] and info["qp_status"] == 0 and mpc.qp_infeasible_steps == 2
    assert np.all(np.isfinite(moments))


# ----------------------------------------------------------------------------------------- interface


def test_reference_horizon_is_held_never_shrunk_and_yaw_is_wrapped() -> None:
    mpc = AttitudeMPC(P)
    one = mpc.reference_horizon(np.array([0.1, 0.2, 0.3]), 0.0)
    assert one.shape == (4, 3) and np.all(one == one[0])
    two = mpc.reference_horizon(np.array([[0.1, 0.0, 0.0], [0.2, 0.0, 0.0]]), 0.0)
    np.testing.assert_array_equal(two[:, 0], [0.1, 0.2, 0.2, 0.2])
    with pytest.raises(ValueError, match="shape"):
        mpc.reference_horizon(np.zeros((5, 3)), 0.0)
    # measured yaw -179 deg, reference +179 deg: the error is 2 deg, not 358
    wrapped = mpc.reference_horizon(np.array([0.0, 0.0, 179.0 * DEG]), -179.0 * DEG)
    assert wrapped[0, 2] == pytest.approx(-181.0 * DEG)
    moments, _ = mpc.step(
        QuadState(euler=[0.0, 0.0, -179.0 * DEG]), np.array([0.0, 0.0, 179.0 * DEG]), thrust=P.hover_thrust
    )
    assert moments[2] < 0.0  # turns the short way (negative yaw)


def test_big_omega_none_uses_the_last_moments_through_unmix() -> None:
    mpc = AttitudeMPC(P)
    mpc.reset(moments=np.array([0.05, -0.02, 0.1]))
    w = unmix(np.array([P.hover_thrust, 0.05, -0.02, 0.1]), P)
    expected = w[0] - w[1] + w[2] - w[3]
    assert signed_rotor_sum(P, P.hover_thrust, np.array([0.05, -0.02, 0.1])) == pytest.approx(
        expected, rel=1e-12
    )
    _, info = mpc.step(QuadState(), np.zeros(3), thrust=P.hover_thrust)
    assert info["big_omega"] == pytest.approx(expected, rel=1e-12)


def test_moment_set_keeps_a_reserve_when_thrust_is_saturated() -> None:
    lo, hi, used = moment_set(P, 100.0, 0.1)  # far above U1 max
    span = P.omega_max**2 - P.omega_min**2
    assert used == pytest.approx(4 * P.ct * (P.omega_max**2 - 0.1 * span))
    assert hi == pytest.approx(0.1) and lo < 0.0
    mpc = AttitudeMPC(P, MPCConfig(moment_reserve=0.1))  # the default is the airframe's own (test_airframes)
    _, info = mpc.step(QuadState(), np.array([0.5, 0.0, 0.0]), thrust=100.0)
    assert info["thrust_used"] == pytest.approx(used) and not info["fallback"]


def test_warm_start_does_not_change_the_solution() -> None:
    ref = np.array([70.0 * DEG, -40.0 * DEG, 60.0 * DEG])
    warm = fly(AttitudeMPC(P, MPCConfig(warm_start=True)), P, ref, 0.6)
    cold = fly(AttitudeMPC(P, MPCConfig(warm_start=False)), P, ref, 0.6)
    np.testing.assert_allclose(warm.moments, cold.moments, atol=1e-9)


def test_weights_are_scaled_from_the_vehicle() -> None:
    for mass in (0.5, 1.5):
        params = scaled_airframe(mass)
        mpc = AttitudeMPC(params)
        umax = params.input_bounds()[1][1:]
        tau = np.sqrt(params.inertia / umax)
        np.testing.assert_allclose(np.diag(mpc.du_weight), (tau / 0.01) ** 2 / umax**2, rtol=1e-12)
        np.testing.assert_allclose(np.diag(mpc.stage_weight), [10.0, 10.0, 10.0])
    paper = AttitudeMPC(P, MPCConfig.preset("paper"))
    np.testing.assert_allclose(np.diag(paper.du_weight), [10.0, 10.0, 10.0])
    np.testing.assert_allclose(paper.terminal_weight[np.ix_(ANGLES, ANGLES)], 20.0 * np.eye(3))


def test_config_from_dict_validates_and_names_the_key() -> None:
    cfg = MPCConfig.from_dict({"horizon": 6, "q": [1, 2, 3], "du_max": 0.1}, P)
    assert cfg.horizon == 6 and cfg.q == (1.0, 2.0, 3.0) and cfg.du_max == (0.1, 0.1, 0.1)
    paper = MPCConfig.from_dict({"preset": "paper", "horizon": 5}, P)
    assert paper.dt == 0.1 and paper.discretisation == "euler" and paper.horizon == 5
    assert MPCConfig.from_dict(None, P, preset="paper") == MPCConfig.preset("paper")
    bad = [
        ({"horizn": 4}, "controller.mpc.horizn"),
        ({"horizon": 0}, "controller.mpc.horizon"),
        ({"horizon": 2.5}, "controller.mpc.horizon"),
        ({"dt": -0.01}, "controller.mpc.dt"),
        ({"q": [1, 2]}, "controller.mpc.q"),
        ({"r": [1, 0, 1]}, "controller.mpc.r"),
        ({"discretisation": "rk4"}, "controller.mpc.discretisation"),
        ({"kinematics": "full"}, "controller.mpc.kinematics"),
        ({"terminal_target": "reference"}, "controller.mpc.terminal_target"),
        ({"preset": "fast"}, "controller.mpc.preset"),
        ({"moment_reserve": 0.45}, "controller.mpc.moment_reserve"),  # no authority left at hover
    ]
    for table, field in bad:
        with pytest.raises(ScenarioError) as err:
            MPCConfig.from_dict(table, P)
        assert err.value.field == field


def test_weights_at_their_bounds_build_and_beyond_are_rejected_naming_the_field() -> None:
    from radarfly.control.mpc.config import WEIGHT_MAX, WEIGHT_MIN_R

    for q, r, scaling, dt in [(WEIGHT_MAX, WEIGHT_MIN_R, "vehicle", 0.01), (1e-6, WEIGHT_MAX, "none", 1.0)]:
        mpc = AttitudeMPC(P, MPCConfig(q=(q, q, q), r=(r, r, r), weight_scaling=scaling, dt=dt))
        assert np.all(np.isfinite(mpc.terminal_weight))  # the Riccati terminal cost is solved
    for key, value in [("q", 2 * WEIGHT_MAX), ("s", 2 * WEIGHT_MAX), ("r", 2 * WEIGHT_MAX), ("r", 1e-9)]:
        with pytest.raises(ScenarioError) as err:
            MPCConfig.from_dict({key: value})
        assert err.value.field == f"controller.mpc.{key}"
