"""radarfly: plan and fly radar-avoidant quadrotor missions in simulation.

The public API (binding: the design notes of the first round, restated in README.md; the layers behind it in
docs/architecture.md)::

    import radarfly as rf
    scn = rf.load_scenario("scenarios/ridge.toml")
    world = rf.World.from_scenario(scn)
    plan = rf.plan(scn, seed=0)
    traj = rf.Trajectory.from_waypoints(plan.waypoints, v_max=8.0, a_max=2.0)
    ctrl = rf.make_controller("lpv-mpc-itasmc", rf.VehicleParams())
    result = rf.fly(scn, controller="lpv-mpc-itasmc", seed=0)
"""

from __future__ import annotations

from importlib import import_module
from typing import Any

from radarfly.errors import FlightError, PlanningError, RadarflyError, ScenarioError
from radarfly.scenario import Scenario, load_scenario
from radarfly.vehicle import ExternalInput, Quadrotor, QuadState, VehicleParams, mix, unmix

__version__ = "0.1.0"

# Later layers are imported lazily so that `import radarfly` stays cheap and a layer under construction
# cannot break the ones below it.
_LAZY = {
    "World": "radarfly.world",
    "Terrain": "radarfly.world",
    "Radar": "radarfly.world",
    "plan": "radarfly.planning",
    "Plan": "radarfly.planning",
    "Trajectory": "radarfly.planning",
    "Reference": "radarfly.interfaces",
    "Command": "radarfly.interfaces",
    "make_controller": "radarfly.control",
    "register_controller": "radarfly.control",
    "fly": "radarfly.pipeline",
    "fly_many": "radarfly.pipeline",
    "FlightResult": "radarfly.sim.flightlog",
    "FlightLog": "radarfly.sim.flightlog",
}


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        return getattr(import_module(_LAZY[name]), name)
    raise AttributeError(f"module 'radarfly' has no attribute {name!r}")


__all__ = [
    "ExternalInput",
    "FlightError",
    "PlanningError",
    "QuadState",
    "Quadrotor",
    "RadarflyError",
    "Scenario",
    "ScenarioError",
    "VehicleParams",
    "load_scenario",
    "mix",
    "unmix",
    *_LAZY,
]
