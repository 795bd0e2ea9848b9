"""At the motors' limit the cascade mixes the thrust its attitude QP's motor set was taken at, and keeps its
attitude on the agile set's motor-limit climb with a sidestep."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from radarfly.control import make_controller
from radarfly.experiments.agile import AGILE_CLIMB_SHARE, AGILE_SIDESTEP_M, ClimbSidestep
from radarfly.interfaces import Reference
from radarfly.sim import simulate
from radarfly.vehicle import QuadState, VehicleParams, mixer_matrix


def test_full_thrust_keeps_the_moments_the_qp_chose() -> None:
    p = VehicleParams()
    ctrl = make_controller("lpv-mpc-itasmc", p)
    # a 30 m/s^2 climb asked (more than the full thrust gives) while rolled 20 deg: the attitude loop wants
    # a roll moment the motors can only give by slowing some rotors
    state = QuadState(pos=np.zeros(3), euler=np.radians([20.0, 0.0, 0.0]))
    cmd = ctrl.step(0.0, state, Reference(pos=np.zeros(3), acc=np.array([0.0, 0.0, 30.0])))
    u1_max = p.input_bounds()[1][0]
    assert cmd.thrust == u1_max  # the wanted thrust, saturated
    assert cmd.info.qp_active > 0  # the motor set binds
    # the motor speeds realise exactly the QP's moments (no motor clipped by the mixer) at the thrust the
    # moment set was taken at, which is below U1_max by the reserve
    realised = mixer_matrix(p) @ (cmd.motor_speeds**2)
    np.testing.assert_allclose(realised[1:], cmd.moments, rtol=1e-9, atol=1e-12)
    # the collective gave way only as far as needed: the fastest motor is at its limit, the thrust at least
    # the one the QP's motor set was taken at (U1_max less the reserve's share)
    assert cmd.motor_speeds.max() == pytest.approx(p.omega_max, rel=1e-12)
    lo2, hi2 = p.omega_min**2, p.omega_max**2
    reserve = ctrl.mpc.config.reserve(p)  # type: ignore[attr-defined]
    thrust_used = 4.0 * p.ct * (hi2 - reserve * (hi2 - lo2))  # moment_set's clamp at the top
    assert thrust_used - 1e-9 <= realised[0] < u1_max
    assert np.all(cmd.motor_speeds <= p.omega_max + 1e-9) and np.all(cmd.motor_speeds >= p.omega_min - 1e-9)


def test_no_moment_no_thrust_given_away() -> None:
    # level, at rest, asked a 30 m/s^2 climb: no moment is needed, the motors all run at full speed
    p = VehicleParams()
    cmd = make_controller("lpv-mpc-itasmc", p).step(
        0.0, QuadState(pos=np.zeros(3)), Reference(pos=np.zeros(3), acc=np.array([0.0, 0.0, 30.0]))
    )
    np.testing.assert_allclose(cmd.motor_speeds, p.omega_max, rtol=1e-9)


@pytest.mark.parametrize("tau", [0.0, 0.04])
def test_sidestep_climb_at_the_motor_limit_keeps_attitude(tau: float) -> None:
    # the agile set's climb (95 % of the motors' authority up, then down at the lowest collective) with its
    # 5 m sidestep; before the low-lift rule of the inversion the cascade flipped in the braking (t = 3.6 /
    # 3.85 s): at the 0.1 g lift floor a 1 m/s^2 horizontal demand was the full 35 deg tilt
    p = dataclasses.replace(VehicleParams(), motor_tau=tau)
    ref = ClimbSidestep.at_motor_limit(
        p, AGILE_CLIMB_SHARE, speed=12.0, coast_s=1.0, duration=6.0, side=AGILE_SIDESTEP_M
    )
    res = simulate(make_controller("lpv-mpc-itasmc", p, config={"gains": "tuned"}), ref, params=p)
    assert res.ok, res.status
    log = res.log
    tilt = np.degrees(np.arccos(np.cos(log.euler[:, 0]) * np.cos(log.euler[:, 1])))
    # the 35 deg limit plus 10 deg of attitude overshoot (measured 38 / 39 deg)
    assert tilt.max() < 35.0 + 10.0
    # the climb's end point (5 m aside, 23.5 m up) reached within 0.25 m (measured 0.04 / 0.09 m)
    end = ref.sample(ref.duration).pos
    assert np.linalg.norm(log.pos[-1] - end) < 0.25
    assert math.isclose(end[0], AGILE_SIDESTEP_M)
