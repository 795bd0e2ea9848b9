"""At the motors' limit the cascade mixes the thrust its attitude QP's motor set was taken at."""

from __future__ import annotations

import numpy as np
import pytest

from radarfly.control import make_controller
from radarfly.interfaces import Reference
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
    assert cmd.info["qp_active"] > 0  # the motor set binds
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
