"""The paper's controller against the issue's tracking targets.

Helix radius 5 m, 3 m/s, climbing 0.2 m/s, starting on the trajectory; the comparison with the baselines on
the same seeded disturbances, other airframes with the same code, the presets and the step's outputs.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from radarfly.control import make_controller
from radarfly.control.cascade import LpvMpcItasmc, _MotorMap
from radarfly.scenario import DisturbanceConfig
from radarfly.sim import simulate
from radarfly.sim.disturbance import DisturbanceModel
from radarfly.sim.references import Helix
from radarfly.vehicle import VehicleParams, mixer_matrix, unmix

P0 = VehicleParams()
HELIX = Helix(radius=5.0, speed=3.0, climb_rate=0.2, duration=30.0)
#: The issue's disturbed case: 3 m/s wind through linear drag 0.25 N s/m per axis, +20 % plant mass,
#: 1 cm (1 sigma) position noise.
DISTURBED = DisturbanceConfig(
    wind=(3.0, 0.0, 0.0), drag=(0.25, 0.25, 0.25), mass_scale=1.2, noise_pos_std=0.01
)


def airframe(mass: float) -> VehicleParams:
    """The reference airframe scaled geometrically to ``mass`` (kg): lengths ~ m^(1/3), inertias ~ m L^2,
    thrust and drag-torque coefficients ~ m (same thrust-to-weight) and ~ m L, same motor-speed range."""
    s = mass / P0.mass
    ln = s ** (1.0 / 3.0)
    return replace(
        P0,
        mass=mass,
        Ixx=P0.Ixx * s * ln * ln,
        Iyy=P0.Iyy * s * ln * ln,
        Izz=P0.Izz * s * ln * ln,
        ct=P0.ct * s,
        cq=P0.cq * s * ln,
        arm=P0.arm * ln,
        rotor_inertia=P0.rotor_inertia * s * ln * ln,
    )


def fly_helix(name: str, params: VehicleParams, dist: DisturbanceConfig | None, seed: int = 0) -> dict:
    ctrl = make_controller(name, params)
    model = DisturbanceModel.from_config(dist, np.random.default_rng(seed)) if dist is not None else None
    res = simulate(ctrl, HELIX, params=params, disturbance=model)
    assert res.ok, f"{name}: {res.status}"
    return res.metrics


@pytest.fixture(scope="module")
def disturbed_rmse() -> dict[str, float]:
    return {name: fly_helix(name, P0, DISTURBED)["rmse_pos_m"] for name in ("lpv-mpc-itasmc", "pid", "lqr")}


def test_helix_nominal_rmse_within_5_cm() -> None:
    m = fly_helix("lpv-mpc-itasmc", P0, None)
    assert m["rmse_pos_m"] <= 0.05
    assert m["max_err_pos_m"] <= 0.05
    assert m["qp_infeasible_steps"] == 0


def test_helix_disturbed_within_10_cm_and_at_least_2x_better_than_pid_and_lqr(disturbed_rmse: dict) -> None:
    ours = disturbed_rmse["lpv-mpc-itasmc"]
    assert ours <= 0.10
    assert disturbed_rmse["pid"] >= 2.0 * ours, disturbed_rmse
    assert disturbed_rmse["lqr"] >= 2.0 * ours, disturbed_rmse


def test_fast_climb_under_mass_and_wind_keeps_the_sliding_mode() -> None:
    """+20 % mass and 3 m/s of wind through drag on a 5 m/s climb need ~0.3 g of matched rejection in z.

    The first design's K_max = 0.3 g lost the sliding mode there (8.9 cm RMSE, PID 3.8 cm); the stated
    0.5 g bound keeps it (measured 1.6 cm): the cascade must stay within 3 cm and at least 2x better than PID.
    """
    climb = Helix(radius=5.0, speed=3.0, climb_rate=5.0, duration=20.0)
    dist = DisturbanceConfig(wind=(3.0, 0.0, 0.0), drag=(0.25, 0.25, 0.25), mass_scale=1.2)
    rmse: dict[str, float] = {}
    sliding: list[float] = []
    cascade = make_controller("lpv-mpc-itasmc", P0)
    inner = cascade.step

    def recording_step(t: float, state: object, ref: object) -> object:
        cmd = inner(t, state, ref)  # type: ignore[arg-type]
        if t > 2.0:  # after the take-off transient
            sliding.append(abs(cmd.info["sliding"][2]))
        return cmd

    cascade.step = recording_step  # type: ignore[method-assign]
    for name, ctrl in (("lpv-mpc-itasmc", cascade), ("pid", make_controller("pid", P0))):
        model = DisturbanceModel.from_config(dist, np.random.default_rng(0))
        res = simulate(ctrl, climb, params=P0, disturbance=model)
        assert res.ok, res.status
        rmse[name] = res.metrics["rmse_pos_m"]
    assert rmse["lpv-mpc-itasmc"] <= 0.03, rmse
    assert rmse["pid"] >= 2.0 * rmse["lpv-mpc-itasmc"], rmse
    # the sliding mode holds: the vertical sliding variable stays in the boundary layer |s| <= Phi
    assert max(sliding) <= cascade.gains.phi, (max(sliding), cascade.gains.phi)


@pytest.mark.parametrize("mass", [0.5, 1.5])
def test_other_airframes_fly_the_helix_with_the_same_code(mass: float) -> None:
    params = airframe(mass)
    nominal = fly_helix("lpv-mpc-itasmc", params, None)
    disturbed = fly_helix("lpv-mpc-itasmc", params, DISTURBED)
    assert nominal["rmse_pos_m"] <= 0.05
    assert disturbed["rmse_pos_m"] <= 0.05
    # the gains moved with the airframe (nothing tuned for 0.698 kg)
    ref = make_controller("lpv-mpc-itasmc", P0)
    other = make_controller("lpv-mpc-itasmc", params)
    assert other.bandwidths.attitude != pytest.approx(ref.bandwidths.attitude)


def test_gain_held_at_k_max_is_still_stable() -> None:
    """The design's stability claim: with K frozen at K_max the loop does not limit-cycle."""
    g = make_controller("lpv-mpc-itasmc", P0).gains
    cfg = {"position": {"k_min": g.k_max, "k_max": g.k_max, "boundary_layer": g.phi}}
    ctrl = make_controller("lpv-mpc-itasmc", P0, config=cfg)
    res = simulate(ctrl, Helix(duration=15.0), params=P0)
    assert res.ok and res.metrics["rmse_pos_m"] < 0.01


def test_step_outputs_and_info() -> None:
    ctrl = make_controller("lpv-mpc-itasmc", P0)
    assert isinstance(ctrl, LpvMpcItasmc)
    assert ctrl.dt == 0.01 and ctrl.outer_dt == pytest.approx(0.02)  # MPC at 100 Hz, position loop at 50 Hz
    state = HELIX.initial_state(P0)
    cmd = ctrl.step(0.0, state, HELIX.sample(0.0))
    lo, hi = P0.input_bounds()
    assert lo[0] <= cmd.thrust <= hi[0]
    assert cmd.moments.shape == (3,) and cmd.motor_speeds.shape == (4,)
    np.testing.assert_allclose(cmd.motor_speeds, unmix(np.r_[cmd.thrust, cmd.moments], P0), rtol=1e-12)
    for key in ("euler_ref", "v_des", "v_safe", "K", "sliding", "cbf_active", "cbf_slack", "qp_status"):
        assert key in cmd.info
    assert cmd.info["cbf_active"] is False and ctrl.safety_filter is None
    assert ctrl.qp_infeasible_steps == 0
    ctrl.reset()
    assert ctrl.law_state.K == (ctrl.gains.k_init,) * 3


def test_motor_map_gives_unmix_or_the_moments_exactly_at_the_nearest_collective() -> None:
    """Inside the motor range: unmix's speeds and U1 unchanged. Outside: the moments realised exactly at the
    feasible collective nearest U1 (an independent scan of U1 over a fine grid), or unmix's clipping when
    no collective holds the moments."""
    rng = np.random.default_rng(3)
    mm = _MotorMap(P0)
    lo, hi = P0.input_bounds()
    mix = mixer_matrix(P0)
    w2_lo, w2_hi = P0.omega_min**2, P0.omega_max**2
    grid = np.linspace(0.0, hi[0], 20_001)
    seen = {"inside": 0, "shifted": 0, "clipped": 0}
    for k in range(300):
        u = rng.uniform(1.3 * lo, 1.3 * hi) * (1.0 if k % 3 else np.array([1.0, 0.3, 0.3, 0.3]))
        w, u1 = mm.priority(*u)
        w2_free = np.linalg.solve(mix, u)
        if np.all((w2_free >= w2_lo) & (w2_free <= w2_hi)):
            seen["inside"] += 1
            assert u1 == u[0]
            np.testing.assert_allclose(w, unmix(u, P0), rtol=1e-12)
            continue
        w2_grid = np.linalg.solve(mix, np.vstack([grid, np.tile(u[1:, None], (1, grid.size))]))
        ok = np.all((w2_grid >= w2_lo - 1e-9) & (w2_grid <= w2_hi + 1e-9), axis=0)
        if not ok.any():
            seen["clipped"] += 1
            assert u1 == u[0]
            np.testing.assert_allclose(w, unmix(u, P0), rtol=1e-12)
            continue
        seen["shifted"] += 1
        nearest = grid[ok][np.argmin(np.abs(grid[ok] - u[0]))]
        assert abs(u1 - nearest) <= 2.0 * (grid[1] - grid[0])
        np.testing.assert_allclose(mix @ np.square(w), [u1, *u[1:]], rtol=1e-9, atol=1e-12)
    assert min(seen.values()) > 10  # every branch was exercised


def test_paper_preset_has_the_teaching_rates_and_flies() -> None:
    ctrl = make_controller("lpv-mpc-itasmc", P0, config={"preset": "paper"})
    assert ctrl.dt == pytest.approx(0.1) and ctrl.outer_dt == pytest.approx(0.4)
    assert ctrl.mpc.config.q == (10.0, 10.0, 10.0)
    assert (ctrl.gains.lam, ctrl.gains.k) == (3.0, 2.0)  # the teaching example's poles -1, -2
    res = simulate(ctrl, Helix(duration=20.0), params=P0)
    assert res.ok and res.metrics["rmse_pos_m"] < 0.05


def test_world_builds_a_safety_filter_and_it_can_be_disabled() -> None:
    import radarfly as rf

    scn = rf.load_scenario("scenarios/open.toml")
    world = rf.World.from_scenario(scn)
    ctrl = make_controller("lpv-mpc-itasmc", P0, world=world, config={"cbf": {"margin": 5.0}})
    assert ctrl.safety_filter is not None
    assert ctrl.safety_filter.config.tilt_max_deg == 35.0
    off = make_controller("lpv-mpc-itasmc", P0, world=world, config={"cbf": {"enabled": False}})
    assert off.safety_filter is None


def test_tilt_reference_stays_within_the_limit_on_an_aggressive_helix() -> None:
    fast = Helix(radius=2.0, speed=6.0, duration=6.0)  # 18 m/s^2 centripetal: far beyond 35 deg of tilt
    ctrl = make_controller("lpv-mpc-itasmc", P0, config={"tilt_max_deg": 30.0})
    res = simulate(ctrl, fast, params=P0)
    er = res.log.euler_ref
    tilt = np.degrees(np.arccos(np.cos(er[:, 0]) * np.cos(er[:, 1])))
    assert np.nanmax(tilt) <= 30.0 + 1e-9
    assert math.isfinite(res.metrics["rmse_pos_m"])
