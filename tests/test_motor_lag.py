"""Motor lag and input delay in the controller (issue 12, item 2): the lagged prediction model against the
closed-form first-order response and against the plant, the delay FIFO of the simulator and the predictor
that compensates it, and a lagged plant flown by the cascade."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
import scipy.integrate
import scipy.linalg

from radarfly.control import make_controller
from radarfly.control.config import CommonConfig, design_bandwidths
from radarfly.control.delay import DelayPredictor
from radarfly.control.lqr_design import lqr_design
from radarfly.control.mpc import AttitudeMPC, spec
from radarfly.control.mpc.discretise import lag_gammas
from radarfly.interfaces import Command
from radarfly.scenario import DisturbanceConfig
from radarfly.sim import simulate
from radarfly.sim.disturbance import DisturbanceModel
from radarfly.sim.references import Helix, Hover
from radarfly.vehicle import Quadrotor, QuadState, VehicleParams, unmix

P = VehicleParams()
TAU = 0.04


def closed_form(t: np.ndarray, b: float, u: float, tau: float) -> tuple[np.ndarray, np.ndarray]:
    """(angle, rate) of ``angle'' = b m``, ``m' = (u - m)/tau`` from rest, u stepped at t = 0."""
    e = np.exp(-t / tau)
    rate = b * u * (t - tau * (1.0 - e))
    angle = b * u * (0.5 * t * t - tau * t + tau * tau * (1.0 - e))
    return angle, rate


@pytest.mark.parametrize("x", [0.05, 0.25, 0.9, 1.0, 1.7, 4.0, 30.0])
def test_lag_gammas_against_quadrature(x: float) -> None:
    """gamma_k(x) = int_0^1 w^k/k! e^{-x(1-w)} dw, both recursion directions, to 1e-15 absolute."""
    got = lag_gammas(x, 12)
    for k in range(12):
        ref = scipy.integrate.quad(lambda w, k=k: w**k / math.factorial(k) * math.exp(-x * (1 - w)), 0, 1)[0]
        assert got[k] == pytest.approx(ref, abs=1e-15, rel=1e-12)


def test_lagged_prediction_model_is_the_closed_form_step_response() -> None:
    """At level hover (sigma = 0: M = 0, B = I^-1) the 12-state A~ rolled out after one increment du_0 = u
    is the closed-form response of the first-order lag: angle and rate at every step to 1e-12 relative."""
    params = replace(P, motor_tau=TAU)
    mpc = AttitudeMPC(params)
    a = mpc.augmented_model(np.zeros(3), np.zeros(3), 0.0)
    assert a.shape == (12, 12)
    u = np.array([0.01, -0.02, 0.004])
    x = np.zeros(12)
    x = a @ x + a[:, 9:] @ u  # step 1: u_0 = u_prev + du_0 = u
    t = mpc.dt * np.arange(1, 41)
    angles, rates, acting = [], [], []
    for _ in t:
        angles.append(x[[0, 2, 4]].copy())
        rates.append(x[[1, 3, 5]].copy())
        acting.append(x[6:9].copy())
        x = a @ x
    for i, inertia in enumerate(params.inertia):
        ang, rate = closed_form(t, 1.0 / inertia, u[i], TAU)
        np.testing.assert_allclose(np.array(angles)[:, i], ang, rtol=1e-12, atol=1e-15)
        np.testing.assert_allclose(np.array(rates)[:, i], rate, rtol=1e-12, atol=1e-15)
        np.testing.assert_allclose(np.array(acting)[:, i], u[i] * (1 - np.exp(-t / TAU)), rtol=1e-12)
    # the readable spec (scipy's expm of the lagged model) is the same matrix
    np.testing.assert_allclose(
        spec.augmented_model(np.zeros(3), np.zeros(3), 0.0, params, mpc.config), a, rtol=0, atol=1e-12
    )


def test_the_plant_follows_the_lagged_model_to_the_stated_tolerance() -> None:
    """The plant lags each motor speed, the model the moments (squared speeds): for a roll moment step of 2 %
    of its bound at hover the plant's roll rate follows the closed form to 1 % of the response over 0.3 s
    (the difference is the relative term (w_c - w)/(2 w) of the squared-speed lag, and the gyroscopic and
    Coriolis terms the closed form leaves out)."""
    params = replace(P, motor_tau=TAU)
    u2 = 0.02 * float(params.input_bounds()[1][1])
    cmd = unmix(np.array([params.hover_thrust, u2, 0.0, 0.0]), params).tolist()
    quad = Quadrotor(params)
    x = QuadState().as_vector().tolist()
    motors = [params.hover_speed] * 4
    h, rates = 0.001, []
    for _ in range(300):
        x, motors = quad.step_lists(x, cmd, h, motors=motors)
        rates.append(x[9])
    t = h * np.arange(1, 301)
    _, ref = closed_form(t, 1.0 / params.Ixx, u2, TAU)
    err = np.max(np.abs(np.array(rates) - ref))
    assert err <= 0.01 * np.max(np.abs(ref))


class _Scripted:
    """Open-loop commands: hover, then a motor-speed step at ``t_step`` (s)."""

    dt = 0.01

    def __init__(self, params: VehicleParams, t_step: float) -> None:
        self.hover = np.full(4, params.hover_speed)
        self.step_w = self.hover + np.array([20.0, -10.0, 5.0, 0.0])
        self.t_step = t_step

    def reset(self) -> None:
        pass

    def step(self, t: float, state: QuadState, ref: object) -> Command:
        w = self.step_w if t >= self.t_step - 1e-9 else self.hover
        return Command(0.0, np.zeros(3), w.copy(), {})


@pytest.mark.parametrize("tau", [0.0, TAU])
def test_the_delay_fifo_shifts_the_response(tau: float) -> None:
    """A 10 ms delay (two 5 ms plant steps) gives the undelayed flight shifted by one controller step."""
    hover = Hover(duration=0.3)
    base = replace(P, motor_tau=tau)
    plain = simulate(_Scripted(base, 0.1), hover, params=base, initial_state=QuadState())
    late = simulate(
        _Scripted(base, 0.1), hover, params=replace(base, input_delay=0.01), initial_state=QuadState()
    )
    assert late.info["input_delay_steps"] == 2
    np.testing.assert_allclose(late.log.euler[1:], plain.log.euler[:-1], rtol=0, atol=1e-13)
    np.testing.assert_allclose(late.log.pos[1:], plain.log.pos[:-1], rtol=0, atol=1e-13)


def test_the_delay_predictor_gives_the_state_the_commands_meet() -> None:
    """On the nominal plant the predicted state at t + D equals the delayed plant's state at t + D."""
    params = replace(P, motor_tau=TAU, input_delay=0.02)
    ctrl = _Scripted(params, 0.05)
    pred = DelayPredictor(params, ctrl.dt)
    hover = Hover(duration=0.3)
    res = simulate(ctrl, hover, params=params, initial_state=QuadState())
    pred.reset()
    for k in range(25):
        t = k * ctrl.dt
        state = QuadState(
            pos=res.log.pos[k],
            vel=res.log.vel[k],
            euler=res.log.euler[k],
            omega=res.log.omega[k],
            motor_speeds=_motors_at(params, res.log.motor_speeds, k),
        )
        ahead = pred.predict(state)
        np.testing.assert_allclose(ahead.euler, res.log.euler[k + 2], rtol=0, atol=1e-12, err_msg=f"t {t}")
        np.testing.assert_allclose(ahead.pos, res.log.pos[k + 2], rtol=0, atol=1e-12)
        pred.record(res.log.motor_speeds[k].tolist())


def _motors_at(params: VehicleParams, commanded: np.ndarray, k: int) -> np.ndarray:
    """The plant's actual speeds at step k: the lag (exact per 5 ms step) run on the delayed commands."""
    quad = Quadrotor(params)
    motors = [params.hover_speed] * 4
    delay = round(params.input_delay / 0.005)
    applied = [[params.hover_speed] * 4] * delay + [w.tolist() for w in commanded for _ in range(2)]
    x = QuadState().as_vector().tolist()
    for j in range(2 * k):
        x, motors = quad.step_lists(x, applied[j], 0.005, motors=motors)
    return np.array(motors)


def test_a_lagged_plant_flown_by_the_cascade_keeps_attitude() -> None:
    """motor_tau = 40 ms (the cascade lost attitude at t = 6.1 s before the lag model): 8 s of the disturbed
    helix (wind through drag, +20 % mass, 1 cm noise) with tilt well below 90 deg and cm-level tracking."""
    params = replace(P, motor_tau=TAU)
    helix = Helix(radius=5.0, speed=3.0, climb_rate=0.2, duration=8.0)
    dist = DisturbanceConfig(
        wind=(3.0, 0.0, 0.0), drag=(0.25, 0.25, 0.25), mass_scale=1.2, noise_pos_std=0.01
    )
    model = DisturbanceModel.from_config(dist, np.random.default_rng(0))
    res = simulate(make_controller("lpv-mpc-itasmc", params), helix, params=params, disturbance=model)
    assert res.ok, res.status
    tilt = np.degrees(np.arccos(np.cos(res.log.euler[:, 0]) * np.cos(res.log.euler[:, 1])))
    assert tilt.max() < 45.0
    assert res.metrics["rmse_pos_m"] < 0.05


def test_the_lagged_lqr_places_its_poles_on_the_augmented_model() -> None:
    """The LQR for a lagged actuator: its x-channel gain, applied to the augmented model built here by hand
    (x, vx, theta, q, ix, m with q' = m/Iyy, m' = (U3 - m)/tau; ZOH by scipy's expm), gives a stable loop
    whose three slow poles have the geometric mean omega_pos and the next two omega_att (0.1 %)."""
    params = replace(P, motor_tau=TAU)
    common = CommonConfig.from_dict({}, params)
    bw = design_bandwidths(params, common)
    d = lqr_design(params, common.dt, bw.position, bw.attitude, bw.yaw, True, TAU)
    assert (len(d["kx"]), len(d["ky"]), len(d["kz"]), len(d["kyaw"])) == (6, 6, 4, 3)
    a = np.zeros((6, 6))
    a[0, 1], a[1, 2], a[2, 3], a[4, 0], a[3, 5], a[5, 5] = (
        1.0,
        params.g,
        1.0,
        1.0,
        1.0 / params.Iyy,
        -1.0 / TAU,
    )
    b = np.zeros((6, 1))
    b[5, 0] = 1.0 / TAU
    blk = np.zeros((7, 7))
    blk[:6, :6], blk[:6, 6:] = a, b
    e = scipy.linalg.expm(blk * common.dt)
    z = np.linalg.eigvals(e[:6, :6] - e[:6, 6:] @ d["kx"][None, :])
    assert np.max(np.abs(z)) < 1.0
    mags = np.sort(np.abs(np.log(z.astype(complex))) / common.dt)
    assert math.exp(np.mean(np.log(mags[:3]))) == pytest.approx(bw.position, rel=1e-3)
    assert math.exp(np.mean(np.log(mags[3:5]))) == pytest.approx(bw.attitude, rel=1e-3)
