"""Tuned gains stored relative to the derived design: equal to the old absolute presets at tau 0, derated on a
lagged airframe, scaled on another one; absolute keys win; bad ratios are refused naming the field."""

from __future__ import annotations

import math
from dataclasses import fields, replace

import numpy as np
import pytest

from radarfly.control import make_controller, validate_controller_config
from radarfly.control.config import CommonConfig, design_bandwidths
from radarfly.control.gains import gain_preset
from radarfly.errors import ScenarioError
from radarfly.vehicle import VehicleParams

#: The presets as session 4 shipped them: absolute values tuned at motor_tau = 0 on the reference airframe.
OLD_ABSOLUTE = {
    "lpv-mpc-itasmc": {
        "position": {"bandwidth": 3.02099, "boundary_layer": 0.541213},
        "mpc": {"q": [10.0] * 3},
    },
    "pid": {"pid": {"bandwidth_position": 3.02099, "bandwidth_attitude": 15.104949}},
    "lqr": {"lqr": {"bandwidth_position": 3.601529, "bandwidth_attitude": 8.977687}},
}


def _rel(a: float, b: float) -> float:
    return abs(a - b) / max(abs(b), 1e-300)


def test_tuned_gains_at_tau_0_equal_the_old_absolute_presets() -> None:
    p = VehicleParams()
    new = make_controller("lpv-mpc-itasmc", p, config={"gains": "tuned"})
    old = make_controller("lpv-mpc-itasmc", p, config=OLD_ABSOLUTE["lpv-mpc-itasmc"])
    assert _rel(new.position_bandwidth, old.position_bandwidth) < 1e-12
    for f in fields(old.gains):
        assert _rel(getattr(new.gains, f.name), getattr(old.gains, f.name)) < 1e-12, f.name
    np.testing.assert_array_equal(new.mpc.config.q, old.mpc.config.q)
    for name in ("pid", "lqr"):
        new_b = make_controller(name, p, config={"gains": "tuned"})
        old_b = make_controller(name, p, config=OLD_ABSOLUTE[name])
        for a, b in zip(new_b.bandwidths, old_b.bandwidths, strict=True):
            assert _rel(a, b) < 1e-12, name
    pid_new = make_controller("pid", p, config={"gains": "tuned"})
    pid_old = make_controller("pid", p, config=OLD_ABSOLUTE["pid"])
    np.testing.assert_allclose(pid_new.pos_gains, pid_old.pos_gains, rtol=1e-12)
    np.testing.assert_allclose(pid_new.att_gains, pid_old.att_gains, rtol=1e-12)
    lqr_new = make_controller("lqr", p, config={"gains": "tuned"})
    lqr_old = make_controller("lqr", p, config=OLD_ABSOLUTE["lqr"])
    for key in ("kx", "kz"):
        np.testing.assert_allclose(lqr_new.design[key], lqr_old.design[key], rtol=1e-9, atol=1e-12)


def test_tuned_gains_on_a_lagged_airframe_are_the_ratio_times_the_derated_design() -> None:
    p = replace(VehicleParams(), motor_tau=0.04)
    common = CommonConfig.from_dict({}, p)
    bw = design_bandwidths(p, common)  # the same at every lag: the derating comes after it
    # the lag rules by hand (docs/control.md, section 12): the cascade's position bandwidth
    # 1 / (3.3 (1/omega_att + tau)); PID's attitude within 30 deg of lag phase, atan(omega tau) = 30 deg
    cascade_design = min(bw.position, 1.0 / (3.3 * (1.0 / bw.attitude + 0.04)))
    assert cascade_design < 0.95 * bw.position  # the derating binds at 40 ms
    tuned = gain_preset("tuned", "lpv-mpc-itasmc")["position"]
    ctrl = make_controller("lpv-mpc-itasmc", p, config={"gains": "tuned"})
    assert ctrl.position_bandwidth == pytest.approx(tuned["bandwidth_scale"] * cascade_design, rel=1e-12)
    # Phi = ratio x K_max / min(3 omega, 0.4 / outer_dt), K_max = 0.5 g here (the tilt and thrust allow more)
    k_max = 0.5 * p.g
    phi = k_max / min(3.0 * ctrl.position_bandwidth, 0.4 / common.outer_dt)
    assert ctrl.gains.k_max == pytest.approx(k_max, rel=1e-12)
    assert ctrl.gains.phi == pytest.approx(tuned["boundary_layer_scale"] * phi, rel=1e-12)
    # PID: ratio x its derated design; LQR: ratio x its design (its model carries the lag, no derating)
    att = math.tan(math.radians(30.0)) / 0.04
    assert att < bw.attitude
    pid_pos = min(bw.position, att / 5.0, 1.0 / (3.3 * (1.0 / att + 0.04)))
    for name, (pos, att_d) in (("pid", (pid_pos, att)), ("lqr", (bw.position, bw.attitude))):
        t = gain_preset("tuned", name)[name]
        b = make_controller(name, p, config={"gains": "tuned"}).bandwidths
        assert b[0] == pytest.approx(t["bandwidth_position_scale"] * pos, rel=1e-9), name
        assert b[1] == pytest.approx(t["bandwidth_attitude_scale"] * att_d, rel=1e-9), name


def test_tuned_gains_scale_with_another_airframe() -> None:
    p = VehicleParams.preset("crazyflie2")  # (the Hummingbird refuses the tuned LQR pair, as it did absolute)
    bw = design_bandwidths(p, CommonConfig.from_dict({}, p))
    ref = VehicleParams()
    assert abs(bw.position - design_bandwidths(ref, CommonConfig.from_dict({}, ref)).position) > 0.1
    t = gain_preset("tuned", "lqr")["lqr"]
    b = make_controller("lqr", p, config={"gains": "tuned"}).bandwidths
    assert b[0] == pytest.approx(t["bandwidth_position_scale"] * bw.position, rel=1e-12)
    ctrl = make_controller("lpv-mpc-itasmc", p, config={"gains": "tuned"})
    scale = gain_preset("tuned", "lpv-mpc-itasmc")["position"]["bandwidth_scale"]
    # the preset's own motor lag derates the cascade's design (section 12 of docs/control.md)
    lagged = min(bw.position, 1.0 / (3.3 * (1.0 / bw.attitude + p.motor_tau + p.input_delay)))
    assert p.motor_tau > 0.0 and lagged < bw.position
    assert ctrl.position_bandwidth == pytest.approx(scale * lagged, rel=1e-12)


def test_an_absolute_key_wins_over_the_ratio() -> None:
    p = replace(VehicleParams(), motor_tau=0.04)
    ctrl = make_controller("lpv-mpc-itasmc", p, config={"gains": "tuned", "position": {"bandwidth": 2.0}})
    assert ctrl.position_bandwidth == 2.0
    both = {"position": {"bandwidth": 2.0, "bandwidth_scale": 0.5, "boundary_layer": 0.7}}
    ctrl = make_controller("lpv-mpc-itasmc", p, config=both)
    assert (ctrl.position_bandwidth, ctrl.gains.phi) == (2.0, 0.7)
    pid = make_controller("pid", p, config={"gains": "tuned", "pid": {"bandwidth_attitude": 9.0}})
    assert pid.bandwidths[1] == 9.0


@pytest.mark.parametrize(
    ("table", "field"),
    [
        ({"position": {"bandwidth_scale": -1.0}}, "controller.position.bandwidth_scale"),
        ({"position": {"bandwidth_scale": 0.0}}, "controller.position.bandwidth_scale"),
        ({"position": {"bandwidth_scale": "fast"}}, "controller.position.bandwidth_scale"),
        ({"position": {"boundary_layer_scale": 1e3}}, "controller.position.boundary_layer_scale"),
        (
            {"position": {"law": "pd", "boundary_layer_scale": 1.0}},
            "controller.position.boundary_layer_scale",
        ),
        ({"pid": {"bandwidth_position_scale": math.nan}}, "controller.pid.bandwidth_position_scale"),
        ({"lqr": {"bandwidth_attitude_scale": -2.0}}, "controller.lqr.bandwidth_attitude_scale"),
        # a bad ratio next to the absolute key that wins is still an error
        ({"position": {"bandwidth": 2.0, "bandwidth_scale": -1.0}}, "controller.position.bandwidth_scale"),
    ],
)
def test_a_bad_ratio_is_refused_naming_the_field(table: dict, field: str) -> None:
    for name in ("lpv-mpc-itasmc", "pid"):  # checked whichever controller the scenario names
        with pytest.raises(ScenarioError) as err:
            validate_controller_config(name, table)
        assert err.value.field == field


def test_tuned_cascade_at_40_ms_keeps_attitude_on_the_disturbed_helix() -> None:
    from radarfly.scenario import DisturbanceConfig
    from radarfly.sim import simulate
    from radarfly.sim.disturbance import DisturbanceModel
    from radarfly.sim.references import Helix

    p = replace(VehicleParams(), motor_tau=0.04)
    ref = Helix(radius=5.0, speed=3.0, climb_rate=0.2, duration=8.0)
    dist = DisturbanceConfig(wind=(3.0, 0.0, 0.0), drag=(0.25,) * 3, mass_scale=1.2, noise_pos_std=0.01)

    def fly(config: dict) -> tuple[str, float, float]:
        model = DisturbanceModel.from_config(dist, np.random.default_rng(0))
        res = simulate(make_controller("lpv-mpc-itasmc", p, config=config), ref, params=p, disturbance=model)
        tilt = np.degrees(
            np.arccos(np.clip(np.cos(res.log.euler[:, 0]) * np.cos(res.log.euler[:, 1]), -1, 1))
        )
        return res.status, float(res.metrics["rmse_pos_m"]), float(tilt[200:].max())

    status, rmse, tilt = fly({"gains": "tuned"})
    assert status == "ok" and rmse < 0.03 and tilt < 20.0  # the second half (4-8 s): measured 13 deg
    # the old absolute preset pinned the bandwidth tuned at tau 0: the 40 ms attitude limit cycle builds up
    # (measured 40 deg at 8 s, 41 at 12 s; 8.6 cm over the full 30 s helix)
    _, rmse_old, tilt_old = fly(OLD_ABSOLUTE["lpv-mpc-itasmc"])
    assert tilt_old > 30.0 and rmse_old > 2.0 * rmse


def test_tune_drops_the_base_tables_absolute_key_for_each_ratio_it_tunes() -> None:
    from radarfly.tuning.optimise import merged

    base = {"dt": 0.01, "position": {"bandwidth": 2.0, "k_max": 3.0}, "pid": {"bandwidth_position": 2.0}}
    out = merged(base, {"position": {"bandwidth_scale": 1.2, "boundary_layer_scale": 0.9}})
    # the absolute bandwidth would win over the tuned ratio: dropped; the other keys stay
    assert out == {
        "dt": 0.01,
        "position": {"k_max": 3.0, "bandwidth_scale": 1.2, "boundary_layer_scale": 0.9},
        "pid": {"bandwidth_position": 2.0},
    }
    out = merged(base, {"pid": {"bandwidth_position_scale": 0.8, "bandwidth_attitude_scale": 1.1}})
    assert out["pid"] == {"bandwidth_position_scale": 0.8, "bandwidth_attitude_scale": 1.1}
    assert out["position"] == base["position"]
