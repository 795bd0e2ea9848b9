"""The CBF safety filter inside the full cascade (FL + IT-ASMC -> CBF -> inversion -> LPV-MPC) on the
nonlinear plant: the issue's flight tests. Each safety test has a twin flight without the filter (or with
masking off) that shows the test can fail.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pytest

import radarfly as rf
from radarfly.interfaces import Reference
from radarfly.scenario import DisturbanceConfig
from radarfly.sim import FlightResult, simulate
from radarfly.sim.disturbance import DisturbanceModel
from radarfly.sim.references import Helix
from radarfly.vehicle import QuadState
from radarfly.world import Radar, Terrain, World

ROOT = Path(__file__).resolve().parents[1]
PARAMS = rf.VehicleParams()
MISSION = {"margin": 10.0, "clearance": 10.0}


@dataclass(frozen=True)
class Polyline:
    """Constant-speed reference along straight segments through ``points`` (m), held at the last point."""

    points: np.ndarray
    speed: float

    @property
    def duration(self) -> float:
        return float(np.sum(np.linalg.norm(np.diff(self.points, axis=0), axis=1)) / self.speed)

    def sample(self, t: float) -> Reference:
        s = min(max(t, 0.0), self.duration) * self.speed
        for a, b in zip(self.points[:-1], self.points[1:], strict=True):
            length = float(np.linalg.norm(b - a))
            if s <= length or b is self.points[-1]:
                u = (b - a) / length
                moving = t < self.duration
                return Reference(a + u * min(s, length), u * self.speed if moving else np.zeros(3))
            s -= length
        raise AssertionError("unreachable")

    def initial_state(self, params: rf.VehicleParams) -> QuadState:
        ref = self.sample(0.0)
        return QuadState(pos=ref.pos.copy(), vel=ref.vel.copy())


def line(start: list[float] | np.ndarray, velocity: list[float] | np.ndarray, duration: float) -> Polyline:
    start, velocity = np.asarray(start, float), np.asarray(velocity, float)
    speed = float(np.linalg.norm(velocity))
    return Polyline(np.array([start, start + velocity * duration]), speed)


def fly(world: World, reference: Any, cbf: dict[str, Any] | None, **kwargs: Any) -> tuple[FlightResult, Any]:
    """Fly the cascade on the plant along ``reference``; ``cbf=None``: no filter (the world only scores)."""
    ctrl = rf.make_controller(
        "lpv-mpc-itasmc", PARAMS, world=world if cbf is not None else None, config={"cbf": cbf or {}}
    )
    return simulate(ctrl, reference, params=PARAMS, world=world, **kwargs), ctrl.safety_filter


def wind(speed: float, heading: float, seed: int) -> DisturbanceModel:
    cfg = DisturbanceConfig(
        wind=(speed * np.cos(heading), speed * np.sin(heading), 0.0), drag=(0.25, 0.25, 0.25)
    )
    return DisturbanceModel.from_config(cfg, np.random.default_rng(seed))


@pytest.fixture(scope="module")
def ridge_world() -> World:
    return World.from_scenario(rf.load_scenario(ROOT / "scenarios" / "ridge.toml"))


# ---- a reference straight through a radar's coverage sphere ----------------------------------------------


def test_straight_through_a_radar_sphere_is_stopped_outside(ridge_world: World):
    ref = line([30.0, 30.0, 40.0], [8.0 / np.sqrt(2), 8.0 / np.sqrt(2), 0.0], 40.0)  # aims at R1's mast
    res, filt = fly(ridge_world, ref, MISSION)
    assert res.ok, res.status
    assert res.metrics["detected_steps"] == 0
    assert res.metrics["min_radar_margin_m"] >= 0.0
    r1 = ridge_world.radars[0]
    assert np.min(r1.distance(res.log.pos)) - r1.coverage_radius >= 10.0  # the mission margin held too
    assert res.metrics["cbf_active_fraction"] > 0.3
    assert filt.stats["slack_steps"] == 0

    free, _ = fly(ridge_world, ref, None)
    assert free.metrics["detected_steps"] > 500
    assert free.metrics["min_radar_margin_m"] < -100.0


# ---- a reference into a hill ----------------------------------------------------------------------------


def test_reference_into_a_hill_keeps_the_clearance():
    hill = Terrain.hills([(500.0, 500.0, 120.0, 80.0)])
    world = World(hill, [Radar("far", 950.0, 50.0, 30.0)], [[0.0, 1000.0], [0.0, 1000.0], [0.0, 300.0]])
    ref = line([150.0, 500.0, 40.0], [8.0, 0.0, 0.0], 80.0)  # level flight at 40 m through a 120 m hill
    res, filt = fly(world, ref, MISSION)
    assert res.ok, res.status
    assert res.metrics["min_terrain_clearance_m"] >= 10.0
    assert filt.stats["active_steps"] > 0 and filt.stats["slack_steps"] == 0

    free, _ = fly(world, ref, None)
    assert free.metrics["min_terrain_clearance_m"] < 0.0 or "terrain collision" in free.status


# ---- no radar near: the filter is bitwise transparent -----------------------------------------------------


def test_no_radar_near_leaves_the_flight_bitwise_unchanged():
    bounds = [[-500.0, 6000.0], [-500.0, 6000.0], [0.0, 400.0]]
    world = World(Terrain.flat(0.0), [Radar("far", 5000.0, 5000.0, 200.0)], bounds)
    helix = Helix(radius=20.0, speed=6.0, climb_rate=0.5, duration=20.0, centre=(0.0, 0.0, 60.0))
    with_filter, filt = fly(world, helix, MISSION)
    without, _ = fly(world, helix, None)
    assert filt.stats["active_steps"] == 0 and filt.stats["steps"] > 0
    for name in ("pos", "vel", "euler", "motor_speeds", "thrust"):
        assert getattr(with_filter.log, name).tobytes() == getattr(without.log, name).tobytes(), name


# ---- 100 seeded random encounters ---------------------------------------------------------------------


def encounter(rng: np.random.Generator) -> tuple[World, Polyline, float]:
    """A radar placed at random and a straight reference through its coverage sphere.

    Random: the radar's position and coverage radius (80-200 m), the reference's heading, climb angle
    (+-15 deg) and speed (3 m/s to v_max = 8 m/s), its closest approach to the antenna (up to 0.85 R, so it
    goes at least 0.15 R deep into the coverage) and its start, 15-40 m outside the keep-out sphere. The
    reference stops 35 m (along itself) past the keep-out sphere, inside the coverage, and is held there
    for 4 s. Returns the world, the reference and a wind heading (rad).
    """
    radius = rng.uniform(80.0, 200.0)
    bounds = [[-1500.0, 1500.0], [-1500.0, 1500.0], [0.0, 400.0]]
    world = World(Terrain.flat(0.0), [Radar("R", *rng.uniform(-300.0, 300.0, 2), radius)], bounds)
    antenna = world.radars[0].antenna
    while True:  # until the start is at least 20 m above the ground
        heading, climb = rng.uniform(0.0, 2 * np.pi), np.radians(rng.uniform(-15.0, 15.0))
        u = np.array([np.cos(heading) * np.cos(climb), np.sin(heading) * np.cos(climb), np.sin(climb)])
        q = rng.normal(size=3)  # the closest approach: q _|_ u, |q| <= 0.85 R, 40 m or more above the ground
        q -= (q @ u) * u
        q *= rng.uniform(0.0, 0.85 * radius) / np.linalg.norm(q)
        chord = np.sqrt((radius + 10.0) ** 2 - q @ q)  # from entering the keep-out sphere to q
        lead = chord + rng.uniform(15.0, 40.0)
        start = antenna + q - u * lead
        if antenna[2] + q[2] >= 40.0 and start[2] >= 20.0:
            break
    speed = rng.uniform(3.0, 8.0)
    return world, line(start, u * speed, (lead - chord + 35.0) / speed + 4.0), rng.uniform(0.0, 2 * np.pi)


def test_100_random_encounters_in_wind_are_never_detected():
    rng = np.random.default_rng(2024)
    worst_margin, detected, entered_without = np.inf, 0, 0
    for k in range(100):
        world, ref, wind_heading = encounter(rng)
        res, filt = fly(world, ref, MISSION, disturbance=wind(3.0, wind_heading, seed=k))
        assert res.ok, (k, res.status)
        detected += res.metrics["detected_steps"]
        worst_margin = min(worst_margin, res.metrics["min_radar_margin_m"])
        assert filt.stats["max_radar_slack"] == 0.0, k
        if k < 10:  # the same encounters without the filter do enter the coverage
            free, _ = fly(world, ref, None, disturbance=wind(3.0, wind_heading, seed=k))
            entered_without += free.metrics["detected_steps"] > 0
    assert detected == 0
    assert worst_margin >= 0.0
    assert entered_without == 10


# ---- through a terrain shadow inside a radar's range --------------------------------------------------


@pytest.fixture(scope="module")
def shadow_mission() -> tuple[World, Polyline]:
    scn = rf.load_scenario(ROOT / "scenarios" / "shadow.toml")
    world = World.from_scenario(scn)
    plan = rf.plan(scn, seed=0)
    return world, Polyline(plan.waypoints, scn.trajectory.v_max)


def shadow_facts(world: World, res: FlightResult) -> tuple[float, float]:
    """(seconds flown inside R1's coverage radius, least depth below its masking ray while inside, m)."""
    radar = world.radars[0]
    pos = res.log.pos
    inside = radar.distance(pos) < radar.coverage_radius
    depth = radar.horizon.mask_height(pos[:, 0], pos[:, 1]) - pos[:, 2]
    return float(inside.sum() * res.log.dt), float(depth[inside].min()) if inside.any() else np.inf


def test_planned_path_through_a_shadow_is_flown_inside_the_range(shadow_mission: tuple[World, Polyline]):
    world, ref = shadow_mission
    res, filt = fly(world, ref, MISSION)
    assert res.ok, res.status
    inside_s, depth = shadow_facts(world, res)
    assert inside_s > 30.0  # the plan uses the shadow inside R1's range
    assert depth > 0.0  # and the vehicle never left the shadow there
    assert res.metrics["detected_steps"] == 0
    assert res.metrics["max_err_pos_m"] < 0.5  # the filter did not push it out
    assert filt.stats["active_steps"] == 0


def test_without_masking_the_filter_would_push_out_of_the_shadow(shadow_mission: tuple[World, Polyline]):
    world, ref = shadow_mission
    res, _ = fly(world, ref, {**MISSION, "terrain_masking": False})
    inside_s, _ = shadow_facts(world, res)
    assert inside_s == 0.0
    assert res.metrics["detected_steps"] == 0
    assert res.metrics["max_err_pos_m"] > 100.0


def test_shadow_mission_flown_end_to_end():
    """``rf.fly``: plan -> spline -> cascade with the filter, on scenarios/shadow.toml."""
    scn = rf.load_scenario(ROOT / "scenarios" / "shadow.toml")
    res = rf.fly(scn, seed=0)
    assert res.ok, res.status
    world = World.from_scenario(scn)
    inside_s, depth = shadow_facts(world, res)
    assert inside_s > 30.0 and depth > 0.0
    assert res.metrics["detected_steps"] == 0
    assert res.metrics["reached_goal"]
    assert res.metrics["cbf_active_fraction"] == 0.0  # the filter let the planned shadow through untouched


# ---- the disturbance observer: the rows are written on the acceleration the vehicle will fly ---------------


def test_extra_mass_under_the_ceiling_is_not_mistaken_for_a_climb():
    """+20 % mass: the loop commands ~+2 m/s^2 in z just to hold altitude (the plant is heavier than its
    model). On v alone the ceiling row, 3 m above, reads that as a climb and pulls the vehicle down (44 cm
    RMSE, the filter active 99 % of the flight); on v + d_hat it sees the level flight it is."""
    world = World(
        Terrain.flat(0.0), [Radar("far", 1900.0, 1900.0, 20.0)], [[0.0, 2000.0], [0.0, 2000.0], [0.0, 100.0]]
    )
    ref = line([100.0, 100.0, 97.0], [6.0, 0.0, 0.0], 30.0)
    heavy = DisturbanceConfig(mass_scale=1.2, wind=(3.0, 0.0, 0.0), drag=(0.25, 0.25, 0.25))
    out = {}
    for observer in (True, False):
        dist = DisturbanceModel.from_config(heavy, np.random.default_rng(0))
        res, filt = fly(world, ref, {**MISSION, "disturbance_observer": observer}, disturbance=dist)
        assert res.ok, res.status
        assert res.log.pos[:, 2].max() <= 100.0  # the ceiling holds either way
        out[observer] = (
            res.metrics["rmse_pos_m"],
            res.metrics["cbf_active_fraction"],
            filt.disturbance_estimate,
        )
    rmse, active, d_hat = out[True]
    assert rmse <= 0.02 and active <= 0.05, out[True]
    # the estimate is the plant's: at v = -d_hat the heavier plant holds a = 0, i.e. (v + g) / 1.2 = g in z,
    # and in x the thrust's share v / 1.2 balances the drag of 3 m/s air speed: v = -1.2 F / (1.2 m) = -F / m
    assert d_hat[2] == pytest.approx(-(1.0 - 1.0 / 1.2) * (PARAMS.g - d_hat[2]), rel=0.02)
    assert d_hat[0] == pytest.approx(-0.25 * (6.0 - 3.0) / PARAMS.mass, rel=0.05)
    assert out[False][0] >= 0.2 and out[False][1] >= 0.5, out[False]
