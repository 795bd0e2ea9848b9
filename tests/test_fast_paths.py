"""The per-step fast paths of a flight equal their readable specifications: the unrolled RK4 kernel
(:func:`radarfly.vehicle.rk4_step`) against :func:`radarfly.vehicle.plant.rk4_reference` to round-off (its
inertial-frame Newton's law checked against the body-frame derivative); bitwise, the disturbance's float
forms (``external_terms``, ``measure_vector``) against ``external`` and ``measure``, the helix's
``sample_many`` against its ``sample`` and the hills' height at one point against their array evaluation;
and the attitude QP's bounds against their definition."""

from __future__ import annotations

import numpy as np
import pytest

from radarfly.control.mpc.config import MPCConfig
from radarfly.control.mpc.fast import FastQP
from radarfly.scenario import DisturbanceConfig
from radarfly.sim.disturbance import DisturbanceModel
from radarfly.sim.references import Helix
from radarfly.vehicle import (
    ExternalInput,
    Quadrotor,
    QuadState,
    VehicleParams,
    derivative,
    rk4_step,
    rotation_matrix,
)
from radarfly.vehicle.plant import rk4_reference
from radarfly.world.terrain import _Hills
from tests.disturbances import ALL_ON as DISTURBANCES

#: Every disturbance on, one noise level zero (its components must pass through unchanged, as in numpy).
ALL_ON = DisturbanceConfig(**{**DISTURBANCES, "mass_scale": 1.0, "inertia_scale": 1.0, "noise_att_std": 0.0})


def _random_case(
    rng: np.random.Generator, p: VehicleParams
) -> tuple[list[float], list[float], ExternalInput]:
    x = (rng.normal(size=12) * [50, 50, 50, 5, 5, 5, 0.7, 0.7, 3, 3, 3, 3]).tolist()
    w = (p.hover_speed * (1.0 + 0.3 * rng.normal(size=4))).tolist()
    ext = ExternalInput(
        tuple(rng.normal(size=3).tolist()), tuple(rng.normal(size=3).tolist()), tuple(rng.random(3).tolist())
    )  # type: ignore[arg-type]
    return x, w, ext


@pytest.mark.parametrize("frame", ["+", "x"])
def test_rk4_kernel_equals_the_readable_step(frame: str) -> None:
    rng = np.random.default_rng(7)
    p = VehicleParams(frame=frame)  # type: ignore[arg-type]
    for _ in range(500):
        x, w, ext = _random_case(rng, p)
        for dt in (0.005, 0.0025, 0.01):
            fast = rk4_step(x, w, dt, params=p, ext=ext)
            np.testing.assert_allclose(
                fast, rk4_reference(x, w, dt, params=p, ext=ext), rtol=1e-13, atol=1e-12
            )


def test_inertial_acceleration_is_newtons_law() -> None:
    # the readable body-frame derivative gives vel' = R e3 U1/m - g e3 + (force - drag (vel - wind)) / m
    rng = np.random.default_rng(9)
    p = VehicleParams(frame="x")
    for _ in range(300):
        x, w, ext = _random_case(rng, p)
        acc = np.array(derivative(x, w, params=p, ext=ext))[3:6]
        u1 = p.ct * float(np.sum(np.square(w)))
        force = np.array(ext.force) - np.array(ext.drag) * (np.array(x[3:6]) - np.array(ext.wind))
        law = (
            rotation_matrix(np.array(x[6:9]))[:, 2] * u1 / p.mass - np.array([0.0, 0.0, p.g]) + force / p.mass
        )
        np.testing.assert_allclose(acc, law, rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("tau", [0.0, 0.03])
def test_step_floats_equals_step_lists(tau: float) -> None:
    rng = np.random.default_rng(8)
    p = VehicleParams(motor_tau=tau)
    quad = Quadrotor(p)
    for _ in range(200):
        x, w, ext = _random_case(rng, p)
        motors = None if tau == 0.0 else (p.hover_speed * (1.0 + 0.1 * rng.normal(size=4))).tolist()
        terms = (*ext.force, *ext.wind, *ext.drag)
        assert quad.step_floats(x, w, 0.005, terms, motors) == quad.step_lists(x, w, 0.005, ext, motors)
        # and step_lists is the readable RK4 on the clamped (or lagged mid-step) speeds
        xn, _ = quad.step_lists(x, w, 0.005, ext, motors)
        if tau == 0.0:
            clamped = np.clip(w, p.omega_min, p.omega_max).tolist()
            np.testing.assert_allclose(
                xn, rk4_reference(x, clamped, 0.005, params=p, ext=ext), rtol=1e-12, atol=1e-12
            )


def test_external_terms_are_external_bitwise() -> None:
    spec = DisturbanceModel.from_config(ALL_ON, np.random.default_rng(3))
    fast = DisturbanceModel.from_config(ALL_ON, np.random.default_rng(3))
    for k in range(300):
        h = 0.005 if k % 3 else 0.0025  # a change of step length too
        e = spec.external(k * h, h)
        assert fast.external_terms(k * h, h) == (*e.force, *e.wind, *e.drag)
        assert fast.gust.tolist() == spec.gust.tolist()


def test_measure_vector_is_measure_bitwise() -> None:
    rng = np.random.default_rng(4)
    spec = DisturbanceModel.from_config(ALL_ON, np.random.default_rng(5))
    fast = DisturbanceModel.from_config(ALL_ON, np.random.default_rng(5))
    for k in range(300):
        x = rng.normal(size=12)
        motors = None if k % 2 else rng.random(4) * 500.0
        a = spec.measure(QuadState.from_vector(x, motors))
        b = fast.measure_vector(x.tolist(), None if motors is None else motors.tolist())
        assert a.as_vector().tolist() == b.as_vector().tolist()
        assert (a.motor_speeds is None) == (b.motor_speeds is None)
        if a.motor_speeds is not None:
            assert a.motor_speeds.tolist() == b.motor_speeds.tolist()  # type: ignore[union-attr]
    quiet = DisturbanceModel.from_config(DisturbanceConfig(), np.random.default_rng(0))
    x = rng.normal(size=12)
    assert quiet.measure_vector(x.tolist()).as_vector().tolist() == x.tolist()


@pytest.mark.parametrize("yaw", ["velocity", "fixed"])
def test_helix_sample_many_is_sample_bitwise(yaw: str) -> None:
    helix = Helix(radius=7.0, speed=2.5, climb_rate=-0.3, phase=0.4, duration=9.0, yaw=yaw, yaw_fixed=0.2)  # type: ignore[arg-type]
    ts = np.concatenate([[-1.0], np.linspace(0.0, 9.0, 901), [9.0, 12.0]])
    pos, vel, acc, yaws, rates = helix.sample_many(ts)
    for k, t in enumerate(ts.tolist()):
        ref = helix.sample(t)
        assert pos[k].tolist() == ref.pos.tolist()
        assert vel[k].tolist() == ref.vel.tolist()
        assert acc[k].tolist() == ref.acc.tolist()
        assert (yaws[k], rates[k]) == (ref.yaw, ref.yaw_rate)


@pytest.mark.parametrize("constraint", ["motors", "box"])
def test_qp_bounds_are_the_rows_offset_by_the_previous_input(constraint: str) -> None:
    # DAQP's bounds of A dU: per step of the horizon, the moment rows' bounds less T u_prev (in floats)
    fast = FastQP(VehicleParams(), MPCConfig(moment_constraint=constraint))  # type: ignore[arg-type]
    fast.u_prev = (0.011, -0.007, 0.0023)
    lower, upper, _ = fast._bounds(6.5)
    fast._write_bounds(lower, upper)
    offsets = fast.moment_rows @ np.array(fast.u_prev)
    n, nd = fast.horizon, 3 * fast.horizon
    np.testing.assert_allclose(
        fast._bounds_upper[nd:], np.tile(np.array(upper) - offsets, n), rtol=0, atol=1e-15
    )
    np.testing.assert_allclose(
        fast._bounds_lower[nd:], np.tile(np.array(lower) - offsets, n), rtol=0, atol=1e-15
    )


def test_hills_height_at_one_point_is_the_array_evaluation_bitwise() -> None:
    rng = np.random.default_rng(11)
    hills = np.column_stack(
        [
            rng.uniform(-500, 500, 7),
            rng.uniform(-500, 500, 7),
            rng.uniform(10, 90, 7),
            rng.uniform(20, 200, 7),
        ]
    )
    surface = _Hills(hills, 3.0)
    pts = rng.uniform(-800, 800, (3000, 2))
    many = surface.height(pts[:, 0], pts[:, 1])
    for (x, y), h in zip(pts.tolist(), many.tolist(), strict=True):
        assert float(surface.height(x, y)) == h  # type: ignore[arg-type]
    # a hand value: one hill of 50 m, sigma 100 m, at 100 m from its top
    one = _Hills(np.array([[0.0, 0.0, 50.0, 100.0]]), 2.0)
    assert float(one.height(100.0, 0.0)) == pytest.approx(2.0 + 50.0 * np.exp(-0.5), rel=1e-15)  # type: ignore[arg-type]
