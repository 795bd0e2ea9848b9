"""PID and LQR baselines: the stated tuning procedures hold (poles where they were placed, the per-channel
LQR equals the full 15-state Riccati solution), the limits hold, and both fly."""

from __future__ import annotations

import math

import numpy as np
import pytest
import scipy.linalg

from radarfly.control import available_controllers, make_controller
from radarfly.control.baselines import LQRController, PIDController, discrete_pid_gains
from radarfly.control.config import CommonConfig, design_bandwidths
from radarfly.control.lqr_design import lqr_design
from radarfly.control.lqr_design import zoh as _zoh
from radarfly.errors import ScenarioError
from radarfly.sim import simulate
from radarfly.sim.references import Helix, Step
from radarfly.vehicle import VehicleParams

P = VehicleParams()


def test_registered() -> None:
    assert {"pid", "lqr", "lpv-mpc-itasmc"} <= set(available_controllers())
    assert isinstance(make_controller("pid", P), PIDController)
    assert isinstance(make_controller("lqr", P), LQRController)


@pytest.mark.parametrize(("omega", "period"), [(3.0, 0.01), (15.0, 0.01), (6.28, 0.1), (1.2, 0.4)])
def test_discrete_pid_places_the_triple_pole(omega: float, period: float) -> None:
    kp, kd, ki = discrete_pid_gains(omega, period)
    t = period
    a = np.array([[1.0, t, 0.0], [0.0, 1.0, 0.0], [t, 0.0, 1.0]])
    b = np.array([[0.5 * t * t], [t], [0.0]])
    closed = a - b @ np.array([[kp, kd, ki]])
    poles = np.linalg.eigvals(closed)
    np.testing.assert_allclose(np.abs(poles), math.exp(-omega * t), rtol=2e-3)
    if omega * t < 0.05:  # the continuous design (s + w)^3 in the limit
        assert (kp, kd, ki) == pytest.approx((3 * omega**2, 3 * omega, omega**3), rel=0.1)


def _full_hover_model(p: VehicleParams) -> tuple[np.ndarray, np.ndarray]:
    """The 15-state hover model [x y z vx vy vz phi theta psi p q r ix iy iz], inputs (dU1, U2, U3, U4)."""
    a = np.zeros((15, 15))
    a[0:3, 3:6] = np.eye(3)
    a[3, 7], a[4, 6] = p.g, -p.g  # x'' = g theta, y'' = -g phi
    a[6:9, 9:12] = np.eye(3)
    a[12:15, 0:3] = np.eye(3)
    b = np.zeros((15, 4))
    b[5, 0] = 1.0 / p.mass
    b[9, 1], b[10, 2], b[11, 3] = 1.0 / p.Ixx, 1.0 / p.Iyy, 1.0 / p.Izz
    return a, b


def test_per_channel_lqr_equals_the_full_15_state_riccati_solution() -> None:
    common = CommonConfig.from_dict({}, P)
    bw = design_bandwidths(P, common)
    d = lqr_design(P, common.dt, bw.position, bw.attitude, bw.yaw, True)
    lo, hi = P.input_bounds()
    a, b = _full_hover_model(P)
    ad, bd = _zoh(a, b, common.dt)
    e_p, e_a, w_p, w_a = d["e_pos"], d["e_att"], bw.position, bw.attitude
    allow = np.array(
        [
            e_p,
            e_p,
            d["e_z"],
            w_p * e_p,
            w_p * e_p,
            w_p * d["e_z"],
            e_a,
            e_a,
            d["e_yaw"],
            w_a * e_a,
            w_a * e_a,
            bw.yaw * d["e_yaw"],
            e_p / w_p,
            e_p / w_p,
            d["e_z"] / w_p,
        ]
    )
    q = np.diag(1.0 / allow**2)
    r = np.diag(1.0 / np.array([hi[0] - P.hover_thrust, hi[1], hi[2], hi[3]]) ** 2)
    pmat = scipy.linalg.solve_discrete_are(ad, bd, q, r)
    k = np.linalg.solve(r + bd.T @ pmat @ bd, bd.T @ pmat @ ad)
    # x channel -> U3: (x, vx, theta, q, ix); y channel -> U2 with the sign of phi folded
    np.testing.assert_allclose(k[2, [0, 3, 7, 10, 12]], d["kx"], rtol=1e-6)
    np.testing.assert_allclose(k[1, [1, 4, 6, 9, 13]], d["ky"] * np.array([-1, -1, 1, 1, -1]), rtol=1e-6)
    np.testing.assert_allclose(k[0, [2, 5, 14]], d["kz"], rtol=1e-6)
    np.testing.assert_allclose(k[3, [8, 11]], d["kyaw"], rtol=1e-6)
    # the block structure: no cross-channel gains
    assert abs(k[2, 1]) < 1e-9 * abs(k[2, 0]) and abs(k[0, 0]) < 1e-9


def test_lqr_poles_have_the_design_bandwidths() -> None:
    ctrl = make_controller("lqr", P)
    w_pos, w_att, _ = ctrl.bandwidths
    mags = ctrl.design["poles_x"]
    assert ctrl.design["converged"]
    assert math.exp(np.mean(np.log(mags[:3]))) == pytest.approx(w_pos, rel=1e-3)
    assert math.exp(np.mean(np.log(mags[3:]))) == pytest.approx(w_att, rel=1e-3)


@pytest.mark.parametrize("name", ["pid", "lqr"])
def test_baselines_track_a_helix_and_keep_the_limits(name: str) -> None:
    ctrl = make_controller(name, P)
    res = simulate(ctrl, Helix(duration=12.0), params=P)
    assert res.ok, res.status
    assert res.metrics["rmse_pos_m"] < 0.02
    # a 28 m step asks for far more than the limits allow: tilt-limited, error-clamped approach
    ctrl = make_controller(name, P)
    res = simulate(ctrl, Step(step=(20.0, -20.0, 0.0), t_step=0.5, duration=16.0), params=P)
    assert res.ok, res.status
    log = res.log
    tilt = np.degrees(np.arccos(np.cos(log.euler_ref[:, 0]) * np.cos(log.euler_ref[:, 1])))
    assert tilt.max() <= 35.0 + 1e-6
    assert np.all(log.motor_speeds >= P.omega_min - 1e-9) and np.all(log.motor_speeds <= P.omega_max + 1e-9)
    flown_tilt = np.degrees(np.arccos(np.cos(log.euler[:, 0]) * np.cos(log.euler[:, 1])))
    assert flown_tilt.max() < 40.0
    direction = np.array([1.0, -1.0, 0.0]) / math.sqrt(2.0)
    overshoot = np.max((log.pos - log.ref_pos[-1]) @ direction)
    assert overshoot < 0.3  # the error clamp turns the step into a bounded-speed approach
    assert np.linalg.norm(log.pos[-1] - log.ref_pos[-1]) < 2.0  # and it got there


def test_baseline_config_is_validated() -> None:
    with pytest.raises(ScenarioError) as exc:
        make_controller("pid", P, config={"pid": {"kp": 3.0}})
    assert exc.value.field == "controller.pid.kp"
    with pytest.raises(ScenarioError) as exc:
        make_controller("lqr", P, config={"lqr": {"integral": "yes"}})
    assert exc.value.field == "controller.lqr.integral"
    with pytest.raises(ScenarioError) as exc:
        make_controller("pid", P, config={"pid": {"bandwidth_position": -1.0}})
    assert exc.value.field == "controller.pid.bandwidth_position"
    # sub-tables of other controllers are accepted (one scenario flies with any controller)
    make_controller("pid", P, config={"mpc": {"horizon": 6}, "position": {"lambda": 3.0}})
    assert make_controller("lqr", P, config={"lqr": {"integral": False}}).integral is False


def test_same_rates_as_the_cascade() -> None:
    for cfg in ({}, {"preset": "paper"}, {"dt": 0.005, "outer_divisor": 4}):
        dts = {make_controller(n, P, config=cfg).dt for n in ("pid", "lqr", "lpv-mpc-itasmc")}
        assert len(dts) == 1
    pid = make_controller("pid", P, config={"preset": "paper"})
    assert pid.dt == 0.1 and pid.dt * pid.outer_divisor == pytest.approx(0.4)


@pytest.mark.parametrize("name", ["pid", "lqr"])
def test_baselines_fly_at_the_paper_rates(name: str) -> None:
    ctrl = make_controller(name, P, config={"preset": "paper"})
    assert ctrl.bandwidths[0] == pytest.approx(0.5)  # the hold-delay rule binds at 0.1 s / 0.4 s
    res = simulate(ctrl, Helix(duration=20.0), params=P)
    assert res.ok and res.metrics["rmse_pos_m"] < 0.1
