"""Every bundled scenario, several seeds: the plan and the spline flown from it keep every rule."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import radarfly as rf
from radarfly.planning import plan
from radarfly.world import World

from .test_planner import NO_VIOLATIONS, violations

# The theatre (20 km, 60 radars) has its own test (tests/test_theatre.py): its cold tables take minutes.
SCENARIOS = sorted(
    p for p in (Path(__file__).resolve().parents[1] / "scenarios").glob("*.toml") if p.stem != "theatre"
)


@pytest.fixture(scope="module", params=[p.stem for p in SCENARIOS])
def bundled(request) -> tuple[rf.Scenario, World]:
    scn = rf.load_scenario(next(p for p in SCENARIOS if p.stem == request.param))
    world = World.from_scenario(scn)
    for r in world.radars:  # the tables built with the world: the 0.5 s budget (set-up included) searches
        assert r.horizon is not None and r.horizon.slope.size > 0
    return scn, world


def test_there_are_bundled_scenarios():
    assert {"ridge", "open", "jacksboro"} <= {p.stem for p in SCENARIOS}


@pytest.mark.parametrize("seed", [0, 1])
def test_plan_and_spline_never_detected_nor_low(bundled, seed):
    scn, world = bundled
    result = plan(scn, seed=seed, time_budget_s=0.5, world=world)
    assert violations(world, scn, result.waypoints) == NO_VIOLATIONS
    traj = result.trajectory(scn, world)
    pts = traj.positions(1.0)  # the spline, every 1 m of arc
    assert not world.detected(pts).any()
    assert not world.detected(pts, margin=scn.mission.margin).any()
    assert world.clearance(pts).min() >= scn.mission.clearance
    ts = np.linspace(0.0, traj.duration, 50_001)
    _pos, vel, acc, _yaw, _rate = traj.sample_many(ts)
    assert np.linalg.norm(vel, axis=1).max() <= scn.trajectory.v_max
    assert np.linalg.norm(acc, axis=1).max() <= scn.trajectory.a_max
