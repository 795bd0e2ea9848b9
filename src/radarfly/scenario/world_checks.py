"""Scenario checks that need the world: the mission's endpoints against the terrain, bounds and radars.

They live in the world layer (they build a :class:`~radarfly.world.World`) so that ``radarfly.scenario``,
below it, does not import the world at module level: :meth:`radarfly.Scenario.from_dict` (hence
``load_scenario``) calls :func:`check_scenario_world` through a function-level import, after its own
world-free checks. This module does not import ``radarfly.scenario`` (the scenario is duck-typed), so the
two modules form no cycle.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from radarfly.errors import ScenarioError
from radarfly.scenario.estimates import check_world_estimates
from radarfly.world.world import World


def check_scenario_world(scn: Any) -> None:
    """Check the mission's start and goal on the scenario's world; raise :class:`ScenarioError` if not valid.

    Each endpoint must be inside ``world.bounds`` (x, y and the absolute z), at least ``mission.clearance``
    above the ground, and not detected by a radar on at t = 0 (coverage plus ``mission.margin``, in line
    of sight, the radar where it stands at 0). A radar that appears later may appear on top of either
    endpoint (the flight reports it: issue 13). A moving radar must start inside ``world.bounds`` x/y (it
    stops at them): ``radars[i].velocity`` otherwise. ``scn`` is a validated :class:`radarfly.Scenario`
    (its terrain section already checked).
    """
    bounds = scn.world.as_array()
    world = World.from_scenario(scn)
    for i, radar in enumerate(world.radars):
        try:
            radar.stop_time(bounds)
        except ValueError:
            raise ScenarioError(
                f"radars[{i}].velocity",
                f"a moving radar must start inside world.bounds x/y; position [{radar.x}, {radar.y}] is not",
            ) from None
    check_world_estimates(scn, world)  # tables that cannot fit: refused before one is built
    for key in ("start", "goal"):
        x, y, agl = getattr(scn.mission, key)
        field = f"mission.{key}"
        if not (bounds[0, 0] <= x <= bounds[0, 1] and bounds[1, 0] <= y <= bounds[1, 1]):
            raise ScenarioError(field, f"[{x}, {y}] is outside world.bounds x/y")
        ground = float(world.terrain.height(x, y))
        z = ground + agl
        if agl < scn.mission.clearance:
            raise ScenarioError(
                field, f"z = {agl} m above ground is below mission.clearance = {scn.mission.clearance} m"
            )
        if not bounds[2, 0] <= z <= bounds[2, 1]:
            raise ScenarioError(
                field, f"absolute z = {z:.1f} m (ground {ground:.1f} + {agl}) is outside world.bounds z"
            )
        p = np.array([[x, y, z]])
        if bool(world.detected(p, None, margin=scn.mission.margin)[0]):  # None: the radars on at t = 0
            raise ScenarioError(
                field,
                "is inside the coverage (plus mission.margin) of a radar on at t = 0, in its line of sight",
            )
