"""radarfly as a learning environment: ``radarfly/RadarAvoid-v0`` and its baseline policies.

Needs the optional extra ``env`` (``gymnasium>=1.0``). Importing this package registers the environment::

    import gymnasium
    import radarfly.envs  # noqa: F401 (registers radarfly/RadarAvoid-v0)

    env = gymnasium.make("radarfly/RadarAvoid-v0", scenario="scenarios/ridge.toml", action="acceleration")

``gymnasium.make("radarfly.envs:radarfly/RadarAvoid-v0", ...)`` imports it on the way. See
``docs/guide/learning.md``.
"""

from __future__ import annotations

import gymnasium

from radarfly.envs.env import RadarAvoidEnv, RewardWeights
from radarfly.envs.policies import (
    EpisodeStats,
    PlannedPolicy,
    Policy,
    RandomPolicy,
    StraightPolicy,
    run_episode,
)
from radarfly.envs.vector import RadarAvoidVectorEnv

#: The binding environment id.
ENV_ID = "radarfly/RadarAvoid-v0"

if ENV_ID not in gymnasium.registry:
    gymnasium.register(id=ENV_ID, entry_point="radarfly.envs.env:RadarAvoidEnv")

__all__ = [
    "ENV_ID",
    "EpisodeStats",
    "PlannedPolicy",
    "Policy",
    "RadarAvoidEnv",
    "RadarAvoidVectorEnv",
    "RandomPolicy",
    "RewardWeights",
    "StraightPolicy",
    "run_episode",
]
