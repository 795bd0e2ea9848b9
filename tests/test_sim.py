"""The closed-loop simulator: metrics with the binding names, logs that round-trip, failures that stop the
flight and keep the log, determinism, the built-in references, rf.fly and ``radarfly fly``."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

import radarfly as rf
from radarfly.commands.cli import main
from radarfly.control import make_controller
from radarfly.interfaces import Command
from radarfly.pipeline import fly
from radarfly.scenario import DisturbanceConfig
from radarfly.sim import simulate
from radarfly.sim.disturbance import DisturbanceModel
from radarfly.sim.flightlog import FlightLog
from radarfly.sim.metrics import EXTRA_METRIC_NAMES, METRIC_NAMES, UNBOUNDED_M
from radarfly.sim.references import Figure8, Helix, Hover, Step, builtin_reference
from radarfly.vehicle import QuadState, VehicleParams

P = VehicleParams()
ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def open_scn() -> rf.Scenario:
    return rf.load_scenario(ROOT / "scenarios" / "open.toml")


@pytest.mark.parametrize("name", ["lpv-mpc-itasmc", "pid", "lqr"])
def test_metric_keys_all_present_finite_and_json(name: str, open_scn: rf.Scenario) -> None:
    res = fly(open_scn, name, seed=0, trajectory=Helix(duration=4.0))
    assert res.ok and res.controller == name
    assert tuple(res.metrics) == METRIC_NAMES + EXTRA_METRIC_NAMES
    for key, value in res.metrics.items():
        if key == "detection_probability_per_radar":  # a list, one value per radar (none without a world)
            assert value == [], key
            continue
        assert isinstance(value, bool | int | float), key
        assert math.isfinite(float(value)), key
    json.dumps(res.metrics)
    m = res.metrics
    assert m["detection_probability"] == 0.0
    assert m["detected_steps"] == 0 and m["exposure_integral"] == 0.0
    assert m["min_radar_margin_m"] == UNBOUNDED_M and m["min_terrain_clearance_m"] == UNBOUNDED_M
    assert m["flight_time_s"] == pytest.approx(4.0)
    assert m["reached_goal"] is True
    assert m["step_time_median_us"] > 0 and m["step_time_p99_us"] >= m["step_time_median_us"]
    assert m["realtime_factor"] > 1.0
    assert 0.9 < m["control_effort"] / m["flight_time_s"] < 1.3  # about hover
    assert len(res.log) == 400 and res.log.dt == pytest.approx(0.01)


def test_world_metrics_when_a_world_is_given(open_scn: rf.Scenario) -> None:
    world = rf.World.from_scenario(open_scn)
    start, _ = open_scn.start_goal_absolute()
    hover = Hover(pos=tuple(start), duration=2.0)
    res = fly(open_scn, "pid", trajectory=hover, world=world)
    assert res.ok
    m = res.metrics
    np.testing.assert_allclose(res.log.terrain_clearance, world.clearance(res.log.pos))
    assert m["min_terrain_clearance_m"] == pytest.approx(float(world.clearance(res.log.pos).min()))
    expect_margin = np.where(world.visible(res.log.pos), world.radar_margin(res.log.pos), np.inf).min()
    assert m["min_radar_margin_m"] == pytest.approx(min(float(expect_margin), UNBOUNDED_M))
    assert m["exposure_integral"] == pytest.approx(float(world.exposure(res.log.pos).sum() * 0.01))
    assert m["detected_steps"] == int(world.detected(res.log.pos).sum()) == 0


@pytest.mark.parametrize("suffix", [".csv", ".parquet"])
def test_log_round_trip(tmp_path: Path, suffix: str) -> None:
    res = simulate(make_controller("pid", P), Helix(duration=1.0), params=P)
    path = res.log.save(tmp_path / f"log{suffix}")
    back = FlightLog.load(path)
    assert back.dt == res.log.dt and len(back) == len(res.log)
    for name, col in res.log.columns().items():
        np.testing.assert_array_equal(back.columns()[name], col, err_msg=name)
    with pytest.raises(ValueError, match="unknown log format"):
        res.log.save(tmp_path / "log.txt")


class _NaNAfter:
    """Wraps a controller; from ``t_bad`` on it commands NaN motor speeds."""

    def __init__(self, inner: object, t_bad: float) -> None:
        self.inner, self.t_bad = inner, t_bad
        self.dt = inner.dt  # type: ignore[attr-defined]

    def reset(self) -> None:
        self.inner.reset()  # type: ignore[attr-defined]

    def step(self, t: float, state: QuadState, ref: rf.Reference) -> Command:
        cmd = self.inner.step(t, state, ref)  # type: ignore[attr-defined]
        if t >= self.t_bad:
            cmd.motor_speeds = np.full(4, np.nan)
        return cmd


class _Constant:
    """Commands fixed motor speeds."""

    def __init__(self, speeds: list[float]) -> None:
        self.dt, self.speeds = 0.01, np.array(speeds)

    def reset(self) -> None:
        pass

    def step(self, t: float, state: QuadState, ref: rf.Reference) -> Command:
        return Command(0.0, np.zeros(3), self.speeds.copy())


def test_nan_injected_stops_the_flight_and_keeps_the_log() -> None:
    ctrl = _NaNAfter(make_controller("lpv-mpc-itasmc", P), 1.0)
    res = simulate(ctrl, Helix(duration=5.0), params=P)
    assert res.status.startswith("non-finite state at t = 1.01")
    assert len(res.log) == 101 and np.all(np.isfinite(res.log.pos))
    assert res.metrics["flight_time_s"] == pytest.approx(1.01)
    assert res.metrics["reached_goal"] is False
    assert all(math.isfinite(float(v)) for v in res.metrics.values() if not isinstance(v, list))


def test_a_plant_too_heavy_to_lift_is_a_status_not_an_exception() -> None:
    dist = DisturbanceModel.from_config(DisturbanceConfig(mass_scale=5.0), np.random.default_rng(0))
    res = simulate(make_controller("pid", P), Hover(duration=2.0), params=P, disturbance=dist)
    assert res.status.startswith("plant cannot fly") and "cannot lift" in res.status
    assert len(res.log) == 0 and res.metrics["flight_time_s"] == 0.0


def test_a_reference_into_the_ground_ends_in_a_terrain_collision(open_scn: rf.Scenario) -> None:
    world = rf.World.from_scenario(open_scn)
    ground = float(world.terrain.height(500.0, 500.0))
    dive = Step(start=(500.0, 500.0, ground + 15.0), step=(0.0, 0.0, -40.0), t_step=0.5, duration=20.0)
    res = simulate(make_controller("pid", P), dive, params=P, world=world)
    assert res.status.startswith("terrain collision at t =")
    t_hit = float(res.status.split("t = ")[1].split(" s")[0])
    assert 0.5 < t_hit < 20.0 and res.metrics["flight_time_s"] == pytest.approx(t_hit, abs=0.011)
    # the log stops at the first sample below the terrain and keeps everything before it
    assert np.all(res.log.terrain_clearance[:-1] >= 0.0) and res.log.terrain_clearance[-1] < 0.0
    assert res.metrics["min_terrain_clearance_m"] < 0.0


def test_flyaway_and_tilt_failures() -> None:
    up = simulate(_Constant([P.omega_max] * 4), Hover(duration=60.0), params=P)
    assert up.status.startswith("flyaway") and 0 < up.metrics["flight_time_s"] < 60.0
    w_lo, w_hi = P.omega_min, P.omega_max
    flip = simulate(_Constant([w_lo, w_hi, w_lo, w_lo]), Hover(duration=10.0), params=P)  # pure roll moment
    assert flip.status.startswith("tilt beyond 90 deg") and len(flip.log) > 0


def test_controller_exception_is_a_status() -> None:
    class Broken(_Constant):
        def step(self, t: float, state: QuadState, ref: rf.Reference) -> Command:
            if t > 0.5:
                raise RuntimeError("boom")
            return super().step(t, state, ref)

    res = simulate(Broken([P.hover_speed] * 4), Hover(duration=2.0), params=P)
    assert "controller error" in res.status and "boom" in res.status and len(res.log) == 51


def test_same_seed_same_flight_bit_for_bit(open_scn: rf.Scenario) -> None:
    scn = open_scn.with_updates(
        disturbance={"gust_std": 1.0, "drag": [0.25, 0.25, 0.25], "noise_pos_std": 0.01}
    )
    a = fly(scn, "lpv-mpc-itasmc", seed=5, trajectory=Helix(duration=3.0))
    b = fly(scn, "lpv-mpc-itasmc", seed=5, trajectory=Helix(duration=3.0))
    c = fly(scn, "lpv-mpc-itasmc", seed=6, trajectory=Helix(duration=3.0))
    np.testing.assert_array_equal(a.log.pos, b.log.pos)
    np.testing.assert_array_equal(a.log.motor_speeds, b.log.motor_speeds)
    assert not np.array_equal(a.log.pos, c.log.pos)


def test_plant_substeps_and_motor_lag(open_scn: rf.Scenario) -> None:
    res = simulate(make_controller("pid", P), Hover(duration=1.0), params=P, plant_dt=0.003)
    assert res.info["n_sub"] == 3 and res.info["plant_dt"] == pytest.approx(0.01 / 3)
    lagged = VehicleParams(motor_tau=0.02)
    res = simulate(make_controller("lpv-mpc-itasmc", lagged), Helix(duration=6.0), params=lagged)
    assert res.ok and res.metrics["rmse_pos_m"] < 0.05


@pytest.mark.parametrize("ref", [Helix(), Figure8(yaw="velocity"), Step(), Hover()])
def test_references_are_consistent(ref: object) -> None:
    h = 1e-5
    for t in (0.3, 2.0, 7.1):
        r0, r1 = ref.sample(t - h), ref.sample(t + h)  # type: ignore[attr-defined]
        r = ref.sample(t)  # type: ignore[attr-defined]
        if isinstance(ref, Step):
            continue
        np.testing.assert_allclose((r1.pos - r0.pos) / (2 * h), r.vel, atol=1e-5)
        np.testing.assert_allclose((r1.vel - r0.vel) / (2 * h), r.acc, atol=1e-4)
        assert (r1.yaw - r0.yaw) / (2 * h) == pytest.approx(r.yaw_rate, abs=1e-4)
    s0 = ref.initial_state(P)  # type: ignore[attr-defined]
    r = ref.sample(0.0)  # type: ignore[attr-defined]
    np.testing.assert_array_equal(s0.pos, r.pos)
    np.testing.assert_array_equal(s0.vel, r.vel)


def test_helix_starts_on_the_trajectory_trimmed() -> None:
    h = Helix(radius=5.0, speed=3.0, climb_rate=0.2)
    s = h.initial_state(P)
    assert np.linalg.norm(s.vel) == pytest.approx(math.hypot(3.0, 0.2))
    # the trimmed attitude makes the thrust direction produce the centripetal acceleration (1.8 m/s^2)
    assert math.degrees(abs(s.euler[0])) == pytest.approx(math.degrees(math.atan(1.8 / P.g)), rel=1e-6)
    assert s.omega[2] == pytest.approx(0.6 * math.cos(s.euler[0]))
    assert h.sample(1e3).pos[2] == pytest.approx(10.0 + 0.2 * h.duration)  # held after the end


def test_builtin_reference_by_name() -> None:
    assert isinstance(builtin_reference("figure8", 5.0), Figure8)
    assert builtin_reference("helix", 7.0).duration == 7.0
    with pytest.raises(rf.ScenarioError):
        builtin_reference("spiral")


def test_fly_uses_the_scenario_sections(open_scn: rf.Scenario) -> None:
    scn = open_scn.with_updates(
        vehicle={"mass": 0.9}, sim={"plant_dt": 0.0025}, controller={"tilt_max_deg": 25.0}
    )
    res = fly(scn, "lpv-mpc-itasmc", trajectory=Hover(duration=1.0))
    assert res.info["plant_params"].mass == 0.9 and res.info["n_sub"] == 4
    with pytest.raises(rf.ScenarioError) as exc:
        fly(open_scn.with_updates(controller={"gains": 1}), "pid", trajectory=Hover(duration=1.0))
    assert exc.value.field == "controller.gains"


def test_cli_fly_writes_log_metrics_and_figures(tmp_path: Path) -> None:
    out = tmp_path / "helix"
    code = main(
        [
            "fly",
            str(ROOT / "scenarios" / "open.toml"),
            "--trajectory",
            "helix",
            "--duration",
            "3",
            "--out",
            str(out),
            "--format",
            "parquet",
        ]
    )
    assert code == 0
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["status"] == "ok" and set(METRIC_NAMES) <= set(metrics)
    assert len(FlightLog.load(out / "log.parquet")) == 300
    pngs = sorted(p.name for p in out.glob("*.png"))
    assert pngs == [
        "fig07_x_tracking.png",
        "fig08_y_tracking.png",
        "fig09_z_tracking.png",
        "fig10_attitude.png",
        "fig11_inputs.png",
    ]
    assert (
        main(["fly", str(ROOT / "scenarios" / "open.toml"), "--trajectory", "hover", "--duration", "-1"]) == 2
    )
