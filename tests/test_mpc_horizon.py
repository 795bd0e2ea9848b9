"""The derived MPC horizon: the closed-loop time constants it rests on, and the airframes it must fly."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from radarfly.control import make_controller
from radarfly.control.mpc.config import MPCConfig, closed_loop_time_constants, derived_horizon
from radarfly.control.mpc.model import layout
from radarfly.control.mpc.spec import augmented_model, cost_weights
from radarfly.vehicle import VehicleParams

PRESETS = ("reference", "crazyflie2", "hummingbird", "f450")


def riccati_pole_radii(p: VehicleParams, cfg: MPCConfig) -> np.ndarray:
    """|s| of the poles of the discrete Riccati attitude loop at sigma = 0 (continuous time, sorted)."""
    a = augmented_model(np.zeros(3), np.zeros(3), 0.0, p, cfg)
    _, terminal, r = cost_weights(cfg, p, a)
    b = a[:, layout(p).inputs]
    gain = np.linalg.solve(r + b.T @ terminal @ b, b.T @ terminal @ a)
    z = np.linalg.eigvals(a - b @ gain)
    return np.sort(np.abs(np.log(z.astype(complex)) / cfg.dt))


@pytest.mark.parametrize("name", PRESETS)
@pytest.mark.parametrize("weights", [{}, {"q": (4.0, 30.0, 10.0), "r": (2.0, 0.5, 1.0)}])
def test_time_constants_are_the_riccati_loops_butterworth_radius(name: str, weights: dict) -> None:
    # the paper's model (no motor lag: the closed form has no actuator state)
    p, cfg = replace(VehicleParams.preset(name), motor_tau=0.0), MPCConfig(**weights)
    t = closed_loop_time_constants(p, cfg)
    # every axis is a triple integrator: three poles of radius w_i = 1 / T_i each (sampling shifts them a bit)
    expected = np.sort(np.repeat(1.0 / np.array(t), 3))
    np.testing.assert_allclose(riccati_pole_radii(p, cfg), expected, rtol=5e-3)
    # the closed form by hand for the yaw axis
    tau = math.sqrt(p.Izz / p.input_bounds()[1][3])
    assert t[2] == pytest.approx(tau * (cfg.r[2] / cfg.q[2]) ** (1.0 / 6.0), rel=1e-12)


def test_raw_weights_give_the_same_loop_as_their_scaled_equivalent() -> None:
    p = VehicleParams.preset("f450")
    scaled = MPCConfig(r=(1.0, 1.0, 1.0))
    _, _, r = cost_weights(scaled, p, augmented_model(np.zeros(3), np.zeros(3), 0.0, p, scaled))
    raw = MPCConfig(r=tuple(float(v) for v in np.diag(r)), weight_scaling="none")  # type: ignore[arg-type]
    np.testing.assert_allclose(closed_loop_time_constants(p, raw), closed_loop_time_constants(p, scaled))


def test_derived_horizon_values() -> None:
    cfg = MPCConfig()
    steps = {name: cfg.steps(VehicleParams.preset(name)) for name in PRESETS}
    # the reference keeps the teaching example's 4 (golden flights identical); the F450's slow yaw asks 10
    assert steps == {"reference": 4, "crazyflie2": 4, "hummingbird": 4, "f450": 10}
    f450 = VehicleParams.preset("f450")
    t_yaw = closed_loop_time_constants(f450, cfg)[2]
    assert steps["f450"] == math.ceil(0.4 * t_yaw / cfg.dt)
    # the same time at another rate: half the steps at 50 Hz; an explicit horizon or the paper preset wins
    assert derived_horizon(f450, MPCConfig(dt=0.02)) == math.ceil(0.4 * t_yaw / 0.02)
    assert MPCConfig(horizon=6).steps(f450) == 6 and MPCConfig.preset("paper").steps(f450) == 4
    # the controller uses it
    ctrl = make_controller("lpv-mpc-itasmc", f450)
    assert ctrl.mpc.horizon == 10  # type: ignore[attr-defined]
    assert make_controller("lpv-mpc-itasmc", replace(f450, motor_tau=0.0)).mpc.horizon == 10  # type: ignore[attr-defined]
