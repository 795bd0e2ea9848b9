"""Outer loop: the IT-ASMC law (surface, non-singular equivalent control, adaptive gain), the inversion to
thrust and attitude, and the constant-force rejection of the full cascade against FL + PD."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from radarfly.control import make_controller
from radarfly.control.config import CommonConfig, design_bandwidths
from radarfly.control.position import (
    InversionLimits,
    ITASMCGains,
    ITASMCState,
    half_authority_lift,
    itasmc_step,
    sliding_surface,
    terminal_term,
    thrust_and_attitude,
)
from radarfly.errors import ScenarioError
from radarfly.scenario import DisturbanceConfig
from radarfly.sim import simulate
from radarfly.sim.disturbance import DisturbanceModel
from radarfly.sim.references import Hover
from radarfly.vehicle import VehicleParams

P = VehicleParams()
GAINS = ITASMCGains.design(3.0, P, math.radians(35.0), 0.01)


def test_terminal_term_is_finite_at_zero_and_its_slope_is_its_derivative() -> None:
    value, slope = terminal_term(0.0, GAINS)
    assert value == 0.0 and math.isfinite(slope)
    assert slope == pytest.approx(GAINS.beta * GAINS.mu * GAINS.eps ** (GAINS.mu - 1.0))
    for e in (-0.3, -1e-4, 1e-6, 0.02, 2.0):
        h = 1e-7
        num = (terminal_term(e + h, GAINS)[0] - terminal_term(e - h, GAINS)[0]) / (2 * h)
        assert terminal_term(e, GAINS)[1] == pytest.approx(num, rel=1e-5)
    # odd, and for |e| >> eps the textbook beta |e|^mu sgn(e) up to the constant shift beta eps^mu
    assert terminal_term(-0.4, GAINS)[0] == pytest.approx(-terminal_term(0.4, GAINS)[0])
    big = 50.0
    assert terminal_term(big, GAINS)[0] == pytest.approx(GAINS.beta * big**GAINS.mu, rel=0.05)


def _double_integrator(
    d: float, t_end: float, e0: float = 0.3, dt: float = 0.01
) -> tuple[np.ndarray, list[float]]:
    """x'' = v + d on one axis (x: e since the reference is 0), the law at dt; returns e(t) and K(t)."""
    x, xd = e0, 0.0
    state = ITASMCState.initial(GAINS)
    es, ks = [], []
    for _ in range(int(round(t_end / dt))):
        v, _, state = itasmc_step((x, 0.0, 0.0), (xd, 0.0, 0.0), (0.0, 0.0, 0.0), state, GAINS, dt)
        a = v[0] + d
        x, xd = x + xd * dt + 0.5 * a * dt * dt, xd + a * dt
        es.append(x)
        ks.append(state.K[0])
    return np.array(es), ks


def test_no_reaching_phase_and_finite_time_convergence_without_disturbance() -> None:
    state = ITASMCState.initial(GAINS)
    _, s, state = itasmc_step((0.3, 0.0, 0.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), state, GAINS, 0.01)
    assert s[0] == pytest.approx(0.0, abs=1e-12)  # z set so that s(0) = 0
    e, _ = _double_integrator(0.0, 8.0)
    assert abs(e[-1]) < 1e-3
    assert np.all(np.isfinite(e))


def test_adaptive_gain_rises_under_constant_disturbance_and_relaxes_to_k_min_without() -> None:
    gains = GAINS
    state = ITASMCState((0.0, 0.0, 0.0), (gains.k_min,) * 3, True)  # type: ignore[arg-type]
    x = xd = 0.0
    dt, d = 0.01, 2.0
    for _ in range(1500):  # 15 s with a constant 2 m/s^2 disturbance
        v, s, state = itasmc_step((x, 0.0, 0.0), (xd, 0.0, 0.0), (0.0, 0.0, 0.0), state, gains, dt)
        a = v[0] + d
        x, xd = x + xd * dt + 0.5 * a * dt * dt, xd + a * dt
    k_dist = state.K[0]
    # equilibrium of K' = alpha |s| - sigma (K - K_min) with |s| = Phi d / K: a root of a quadratic
    c = gains.alpha * gains.phi * d / gains.sigma
    k_eq = 0.5 * (gains.k_min + math.sqrt(gains.k_min**2 + 4 * c))
    assert k_dist > 1.5 * gains.k_min
    assert k_dist == pytest.approx(min(k_eq, gains.k_max), rel=0.02)
    assert abs(x) < 1e-3  # the integral took the disturbance: no offset
    for _ in range(1500):  # the disturbance stops: K relaxes to K_min
        v, s, state = itasmc_step((x, 0.0, 0.0), (xd, 0.0, 0.0), (0.0, 0.0, 0.0), state, gains, dt)
        x, xd = x + xd * dt + 0.5 * v[0] * dt * dt, xd + v[0] * dt
    assert state.K[0] == pytest.approx(gains.k_min, abs=0.01 * gains.k_min)
    assert state.K[1] == gains.k_min  # an axis that never saw an error stays at K_min


def test_surface_function_matches_the_law() -> None:
    state = ITASMCState((0.1, -0.2, 0.05), (1.0, 1.5, 2.0), True)
    e, de = (0.02, -0.5, 0.0), (0.1, 0.0, -0.3)
    _, s, _ = itasmc_step(e, de, (0.0, 0.0, 0.0), state, GAINS, 0.01)
    for i in range(3):
        assert s[i] == pytest.approx(sliding_surface(e[i], de[i], state.z[i], GAINS))


def test_gains_scale_with_the_bandwidth_not_the_airframe_numbers() -> None:
    g1 = ITASMCGains.design(2.0, P, 0.6, 0.01)
    g2 = ITASMCGains.design(4.0, P, 0.6, 0.01)
    assert g2.lam == 2 * g1.lam and g2.k == 4 * g1.k
    assert g2.k_min / g2.phi == pytest.approx(2 * g1.k_min / g1.phi)
    heavy = VehicleParams(mass=1.5, Ixx=0.0122, Iyy=0.0122, Izz=0.0215, ct=1.49e-5, cq=6.8e-7, arm=0.221)
    bw_ref = design_bandwidths(P, CommonConfig.from_dict({}, P))
    bw_heavy = design_bandwidths(heavy, CommonConfig.from_dict({}, heavy))
    assert bw_heavy.attitude < bw_ref.attitude  # more inertia per unit moment: a slower attitude loop
    assert bw_heavy.position == pytest.approx(bw_heavy.attitude / 5.0)


@pytest.mark.parametrize("yaw", [0.3, 2.0, -2.5, -1.0, math.pi])
def test_inversion_reproduces_the_acceleration_in_every_quadrant(yaw: float) -> None:
    lim = InversionLimits.from_params(P, math.radians(35.0), 0.1 * P.g)
    rng = np.random.default_rng(1)
    for _ in range(50):
        v = rng.uniform([-3, -3, -3], [3, 3, 3])
        u1, phi, theta, lim_h, lim_v = thrust_and_attitude(tuple(v), yaw, lim)
        assert not lim_h and not lim_v
        # eqs. (8)-(10), corrected: the inertial acceleration the thrust produces
        acc = np.array(
            [
                (math.cos(phi) * math.sin(theta) * math.cos(yaw) + math.sin(phi) * math.sin(yaw))
                * u1
                / P.mass,
                (math.cos(phi) * math.sin(theta) * math.sin(yaw) - math.sin(phi) * math.cos(yaw))
                * u1
                / P.mass,
                -P.g + math.cos(phi) * math.cos(theta) * u1 / P.mass,
            ]
        )
        np.testing.assert_allclose(acc, v, atol=1e-9)


def test_inversion_limits_tilt_lift_and_thrust() -> None:
    tilt = math.radians(35.0)
    lim = InversionLimits.from_params(P, tilt, 0.1 * P.g)
    lo, hi = P.input_bounds()
    u1, phi, theta, lim_h, _ = thrust_and_attitude((40.0, -25.0, 0.0), 1.0, lim)
    assert lim_h
    assert math.acos(math.cos(phi) * math.cos(theta)) == pytest.approx(tilt, abs=1e-9)
    u1, phi, theta, _, lim_v = thrust_and_attitude((0.0, 0.0, -30.0), 0.0, lim)  # faster than free fall
    assert lim_v and u1 == pytest.approx(max(P.mass * 0.1 * P.g, lo[0]))
    u1, phi, theta, lim_h, lim_v = thrust_and_attitude(
        (5.0, 0.0, 40.0), 0.0, lim
    )  # more than the motors give
    assert lim_v and u1 <= hi[0] + 1e-12
    assert phi == 0.0 and theta == 0.0  # altitude first: no thrust left for tilting


def _pitch_authority(p: VehicleParams, u1: float) -> float:
    """Largest pitch moment at collective ``u1`` with ``u1`` held: one rotor up, its opposite down, per-rotor
    thrust ``ct w^2`` within the motor bounds (an independent count, not the mixer)."""
    f_min, f_max, f = p.ct * p.omega_min**2, p.ct * p.omega_max**2, u1 / 4.0
    return 2.0 * p.arm * max(0.0, min(f - f_min, f_max - f))


@pytest.mark.parametrize("omega_max_scale", [1.0, 0.7])  # thrust-to-weight 3.3 and 1.6 (fast side binds)
def test_half_authority_lift_halves_the_pitch_authority(omega_max_scale: float) -> None:
    p = dataclasses.replace(P, omega_max=P.omega_max * omega_max_scale)
    lo, hi = p.input_bounds()
    lift = half_authority_lift(p.mass, p.g, float(lo[0]), float(hi[0]))
    assert 0.0 < lift < p.g
    hover = _pitch_authority(p, p.mass * p.g)
    assert _pitch_authority(p, p.mass * lift) == pytest.approx(0.5 * hover, rel=1e-12)
    if omega_max_scale == 1.0:  # the slow side binds at hover: (g + U1_min / m) / 2
        assert lift == pytest.approx(0.5 * (p.g + lo[0] / p.mass), rel=1e-12)
    assert InversionLimits.from_params(p, 0.6, 0.1 * p.g).tilt_lift == lift


def _acceleration(u1: float, phi: float, theta: float, yaw: float) -> np.ndarray:
    """Eqs. (8)-(10), corrected: the inertial acceleration of thrust u1 at (phi, theta, yaw)."""
    cf, sf, ct_, st, cy, sy = (
        math.cos(phi),
        math.sin(phi),
        math.cos(theta),
        math.sin(theta),
        math.cos(yaw),
        math.sin(yaw),
    )
    return np.array(
        [
            (cf * st * cy + sf * sy) * u1 / P.mass,
            (cf * st * sy - sf * cy) * u1 / P.mass,
            -P.g + cf * ct_ * u1 / P.mass,
        ]
    )


def test_below_the_half_authority_lift_the_tilt_is_computed_against_it() -> None:
    lim = InversionLimits.from_params(P, math.radians(35.0), 0.1 * P.g)
    big_l, yaw = lim.tilt_lift, 0.7
    for v in ((1.0, -0.5, -8.0), (-2.0, 1.5, -6.5), (0.3, 0.2, -8.5)):
        lift = v[2] + P.g
        assert lift < big_l
        u1, phi, theta, lim_h, lim_v = thrust_and_attitude(v, yaw, lim)
        assert lim_h and not lim_v
        # closed form: the exact inversion of (v1, v2) lift / L, i.e. a tilt of atan(|v_h| / L)
        tilt = math.acos(math.cos(phi) * math.cos(theta))
        assert tilt == pytest.approx(math.atan(math.hypot(v[0], v[1]) / big_l), abs=1e-12)
        # the vertical demand is met exactly, the horizontal one in its direction, scaled by lift / L
        np.testing.assert_allclose(
            _acceleration(u1, phi, theta, yaw), (v[0] * lift / big_l, v[1] * lift / big_l, v[2]), atol=1e-9
        )
    # continuous at L: just below and just above give the same references
    lo_ = thrust_and_attitude((1.0, 2.0, big_l - P.g - 1e-9), yaw, lim)
    hi_ = thrust_and_attitude((1.0, 2.0, big_l - P.g + 1e-9), yaw, lim)
    np.testing.assert_allclose(lo_[:3], hi_[:3], rtol=0.0, atol=1e-8)
    assert lo_[3] and not hi_[3]
    # at the lift floor a 1 m/s^2 horizontal demand of either sign is a tilt of atan(1 / L), about 11 deg;
    # against the floor itself (0.1 g) it was the 35 deg limit: the relay between the limits
    for sign in (1.0, -1.0):
        _, phi, theta, _, lim_v = thrust_and_attitude((sign, 0.0, -30.0), 0.0, lim)
        assert lim_v and phi == 0.0 and theta == pytest.approx(sign * math.atan(1.0 / big_l), abs=1e-12)
    old = dataclasses.replace(lim, tilt_lift=0.0)
    assert thrust_and_attitude((1.0, 0.0, -30.0), 0.0, old)[2] == pytest.approx(math.radians(35.0))


def test_conditional_integration_stops_while_frozen_and_resumes() -> None:
    # anti-windup of the error integral: z_{n+1} = z_n + e dt on a free axis (within its clamp), z held on a
    # frozen one (the inversion limited that axis at the previous step, e.g. the low-lift rule's limited_h)
    dt, e = 0.02, (0.05, -0.04, 0.03)
    state = ITASMCState((0.01, -0.02, 0.0), (GAINS.k_min,) * 3, True)
    z0 = state.z
    for _ in range(10):
        _, _, state = itasmc_step(e, (0.0,) * 3, (0.0,) * 3, state, GAINS, dt, freeze=(True, True, False))
    assert state.z[:2] == z0[:2]
    assert state.z[2] == pytest.approx(z0[2] + 10 * e[2] * dt, abs=1e-15)
    for _ in range(5):  # released: the x/y integrals resume from where they were held
        _, _, state = itasmc_step(e, (0.0,) * 3, (0.0,) * 3, state, GAINS, dt)
    np.testing.assert_allclose(state.z[:2], np.add(z0[:2], np.multiply(e[:2], 5 * dt)), atol=1e-15)
    # the low-lift rule raises the flag that freezes x and y, not z
    lim = InversionLimits.from_params(P, math.radians(35.0), 0.1 * P.g)
    _, _, _, lim_h, lim_v = thrust_and_attitude((0.5, 0.0, -7.0), 0.0, lim)
    assert lim_h and not lim_v


def _hover_error_under_force(config: dict, force_acc: float, duration: float = 12.0) -> np.ndarray:
    ctrl = make_controller("lpv-mpc-itasmc", P, config=config)
    ref = Hover(pos=(0.0, 0.0, 10.0), duration=duration)
    dist = DisturbanceModel.from_config(
        DisturbanceConfig(force=(force_acc * P.mass, 0.0, 0.0)), np.random.default_rng(0)
    )
    res = simulate(ctrl, ref, params=P, disturbance=dist)
    assert res.ok, res.status
    log = res.log
    tail = log.t > duration - 2.0
    return np.abs(log.pos[tail] - log.ref_pos[tail]).max(axis=0)


def test_constant_force_is_rejected_by_itasmc_where_fl_pd_keeps_an_offset() -> None:
    err_itasmc = _hover_error_under_force({}, 2.0)
    err_pd = _hover_error_under_force({"position": {"law": "pd"}}, 2.0)
    assert err_itasmc[0] < 0.01  # steady-state error below 1 cm
    kp = make_controller("lpv-mpc-itasmc", P, config={"position": {"law": "pd"}}).gains.kp
    assert err_pd[0] == pytest.approx(2.0 / kp, rel=0.1)  # FL + PD: the offset d / kp
    assert err_pd[0] > 10 * err_itasmc[0]


def test_position_config_is_validated() -> None:
    with pytest.raises(ScenarioError) as exc:
        make_controller("lpv-mpc-itasmc", P, config={"gain": 1.0})
    assert exc.value.field == "controller.gain"
    with pytest.raises(ScenarioError) as exc:
        make_controller("lpv-mpc-itasmc", P, config={"position": {"lamda": 3.0}})
    assert exc.value.field == "controller.position.lamda"
    with pytest.raises(ScenarioError) as exc:
        make_controller("lpv-mpc-itasmc", P, config={"position": {"mu": 1.5}})
    assert exc.value.field == "controller.position.mu"
    with pytest.raises(ScenarioError) as exc:
        make_controller("lpv-mpc-itasmc", P, config={"position": {"k_min": 3.0, "k_max": 1.0}})
    assert exc.value.field == "controller.position.k_max"
    with pytest.raises(ScenarioError) as exc:
        make_controller("lpv-mpc-itasmc", P, config={"position": {"law": "pd", "beta": 1.0}})
    assert exc.value.field == "controller.position.beta"
    with pytest.raises(ScenarioError) as exc:
        make_controller("lpv-mpc-itasmc", P, config={"outer_divisor": 0})
    assert exc.value.field == "controller.outer_divisor"
    with pytest.raises(ScenarioError) as exc:
        make_controller("lpv-mpc-itasmc", P, config={"tilt_max_deg": float("nan")})
    assert exc.value.field == "controller.tilt_max_deg"
    with pytest.raises(ScenarioError) as exc:
        make_controller("lpv-mpc-itasmc", P, config={"mpc": {"horizon": 0}})
    assert exc.value.field == "controller.mpc.horizon"
    ctrl = make_controller("lpv-mpc-itasmc", P, config={"position": {"lambda": 4.0, "k_max": 4.0}})
    assert ctrl.gains.lam == 4.0 and ctrl.gains.k_max == 4.0 and ctrl.gains.k_init == 4.0


def test_itasmc_gains_validate_when_built() -> None:
    """The rules live in ITASMCGains.__post_init__: design(), from_dict() and direct builds share it."""
    g = ITASMCGains.design(3.0, P, math.radians(35.0), 0.02)
    assert all(type(getattr(g, f.name)) is float for f in dataclasses.fields(g))
    for attr, value, field in [
        ("mu", 0.0, "controller.position.mu"),
        ("mu", 1.0, "controller.position.mu"),
        ("lam", -1.0, "controller.position.lambda"),
        ("phi", 0.0, "controller.position.boundary_layer"),
        ("alpha", math.nan, "controller.position.alpha"),
        ("k_min", "1", "controller.position.k_min"),
        ("k_init", 100.0, "controller.position.k_init"),
        ("k_min", g.k_max + 1.0, "controller.position.k_max"),
    ]:
        with pytest.raises(ScenarioError) as exc:
            dataclasses.replace(g, **{attr: value})
        assert exc.value.field == field, (attr, value, str(exc.value))
    # an override that keeps the design valid passes; ints become floats
    h = ITASMCGains.from_dict({"lambda": 4, "k_max": 4}, 3.0, P, math.radians(35.0), 0.02)
    assert (h.lam, h.k_max, h.k_init) == (4.0, 4.0, 4.0) and type(h.lam) is float
