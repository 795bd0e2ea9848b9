"""Scenario files: the TOML models, :func:`load_scenario`, the estimates and the generated reference.

=====================  ================================================================================
:mod:`.model`          :class:`Scenario` and its tables, :func:`load_scenario`, the world-free checks
:mod:`.base`           the strict base model and the bounded number types
:mod:`.radar`          the ``[[radars]]`` tables and ``[vehicle.rcs]``
:mod:`.geo`            the ``[geo]`` table and ``latlon`` positions
:mod:`.estimates`      what a scenario will cost before it runs (memory, table time, plant steps)
:mod:`.world_checks`   the checks that need the scenario's world (start and goal clear)
:mod:`.doc`            the generator of ``docs/scenario.md``
=====================  ================================================================================
"""

from radarfly.scenario.geo import GeoConfig
from radarfly.scenario.model import (
    ControllerConfig,
    DisturbanceConfig,
    Hill,
    MissionConfig,
    PlannerConfig,
    Scenario,
    SimConfig,
    TerrainConfig,
    TrajectoryConfig,
    VehicleConfig,
    WorldConfig,
    check_controller,
    check_scenario_alone,
    load_scenario,
    vehicle_params,
)
from radarfly.scenario.radar import RadarConfig, RCSConfig

__all__ = [
    "ControllerConfig",
    "DisturbanceConfig",
    "GeoConfig",
    "Hill",
    "MissionConfig",
    "PlannerConfig",
    "RCSConfig",
    "RadarConfig",
    "Scenario",
    "SimConfig",
    "TerrainConfig",
    "TrajectoryConfig",
    "VehicleConfig",
    "WorldConfig",
    "check_controller",
    "check_scenario_alone",
    "load_scenario",
    "vehicle_params",
]
