"""The safety filter against radars that appear and move (issue 13 item 4): time-varying barriers.

Scripted encounters on the full cascade and plant: a radar driving at 4 m/s onto a hovering vehicle, and a
pop-up that switches on round the vehicle. The world scores each logged step at its own time
(``world.detected(p_k, t_k)``); the same encounters flown without the filter, or with the filter but
without the radar's motion in dh/dt, are detected: the tests are not void.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import pytest

import radarfly as rf
from radarfly.control.cbf import SafetyFilter
from radarfly.control.cbf.config import CBFConfig
from radarfly.interfaces import Reference
from radarfly.sim import FlightResult, simulate
from radarfly.vehicle import QuadState
from radarfly.world import Radar, Terrain, World

PARAMS = rf.VehicleParams()
BOUNDS = [[0.0, 1000.0], [0.0, 1000.0], [0.0, 200.0]]
HOVER = np.array([500.0, 500.0, 40.0])


@dataclass(frozen=True)
class Hold:
    """Hover at ``pos`` for ``duration`` s."""

    pos: np.ndarray
    duration: float

    def sample(self, t: float) -> Reference:
        return Reference(self.pos.copy(), np.zeros(3))

    def initial_state(self, params: rf.VehicleParams) -> QuadState:
        return QuadState(pos=self.pos.copy(), vel=np.zeros(3))


def fly(world: World, cbf: dict[str, Any] | None, duration: float) -> FlightResult:
    ctrl = rf.make_controller(
        "lpv-mpc-itasmc", PARAMS, world=world if cbf is not None else None, config={"cbf": cbf or {}}
    )
    ref = Hold(HOVER, duration)
    return simulate(ctrl, ref, params=PARAMS, world=world, initial_state=ref.initial_state(PARAMS))


@pytest.fixture(scope="module")
def chase() -> tuple[World, Radar]:
    # 4 m/s east from 160 m west of the vehicle: the coverage (100 m) reaches it at t = (160 - 100) / 4 = 15 s
    radar = Radar("M", 340.0, 500.0, 100.0, velocity=(4.0, 0.0))
    return World(Terrain.flat(0.0), [radar], BOUNDS), radar


def test_barrier_derivative_of_a_moving_radar_is_the_closed_form(chase):
    world, radar = chase
    filt = SafetyFilter(world, PARAMS, CBFConfig(margin=2.0))
    p, v, t = np.array([420.0, 530.0, 40.0]), np.array([1.0, -0.5, 0.2]), 12.5
    h, gx, gy, gz, hd, c = filt.barrier_terms(p, v, t)["M"]
    a = np.array([340.0 + 4.0 * t, 500.0, 10.0])  # flat ground at 0, mast 10
    d = p - a
    r = np.linalg.norm(d)
    n = d / r
    w = v - np.array([4.0, 0.0, 0.0])
    assert h == pytest.approx(r - 102.0, abs=1e-9)
    np.testing.assert_allclose([gx, gy, gz], n, atol=1e-12)
    assert hd == pytest.approx(n @ w, abs=1e-12)  # dh/dt = -n . v_radar is in h'
    assert c == pytest.approx((w @ w - (n @ w) ** 2) / r, abs=1e-12)
    # the numerical time derivative of h along (p + v s, t + s) agrees
    eps = 1e-4
    h2 = filt.barrier_terms(p + v * eps, v, t + eps)["M"][0]
    assert (h2 - h) / eps == pytest.approx(hd, abs=1e-5)
    # before appears_at a pop-up has no barrier; from then on it has
    pop = World(Terrain.flat(0.0), [Radar("P", 450.0, 500.0, 60.0, appears_at=20.0)], BOUNDS)
    pf = SafetyFilter(pop, PARAMS, CBFConfig())
    assert "P" not in pf.barrier_terms(p, v, 19.99) and "P" in pf.barrier_terms(p, v, 20.0)


def test_radar_driving_at_4_m_s_onto_a_hovering_vehicle_is_outrun(chase):
    world, radar = chase
    res = fly(world, {"margin": 2.0}, 32.0)
    assert res.ok, res.status
    assert res.metrics["detected_steps"] == 0
    a = np.column_stack([radar.xy_at(res.log.t, BOUNDS), np.full(len(res.log.t), 10.0)])
    h = np.linalg.norm(res.log.pos - a, axis=1) - radar.coverage_radius
    assert h.min() >= 0.0  # outside the coverage at every step (the 2 m margin mostly held too)
    assert res.log.pos[-1, 0] > HOVER[0] + 50.0  # pushed east ahead of the radar
    # not void: without the filter the radar drives over the vehicle ...
    free = fly(world, None, 32.0)
    assert free.metrics["detected_steps"] > 1000
    # ... and with the filter but the radar frozen in its barrier (no dh/dt) the vehicle reacts too late
    frozen = fly(world, {"margin": 2.0, "time_varying": False}, 32.0)
    assert frozen.metrics["detected_steps"] > 1000  # measured 1574 of 1584


def test_pop_up_round_the_vehicle_is_left_and_the_time_to_get_out_is_measured():
    popup = Radar("P", 520.0, 500.0, 80.0, appears_at=5.0)  # the vehicle 20 m from it when it switches on
    world = World(Terrain.flat(0.0), [popup], BOUNDS)
    res = fly(world, {}, 20.0)
    assert res.ok, res.status
    t, det = res.log.t, res.log.detected
    assert not det[t < 5.0].any() and det[(t >= 5.0) & (t < 5.2)].all()  # silent, then on over it
    last = float(t[np.flatnonzero(det)[-1]])
    time_out = last - 5.0 + res.log.dt
    assert 1.0 < time_out < 12.0  # out of 60 m of coverage within the filter's reach of the limits
    assert not det[t > last].any()  # and stays out (the filter holds it while the reference sits inside)
    free = fly(world, None, 20.0)
    assert free.log.detected[free.log.t >= 5.0].all()  # without the filter it never leaves
