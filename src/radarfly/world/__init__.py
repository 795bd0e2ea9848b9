"""The world the vehicle flies in: terrain height fields, ground radars, detection and exposure queries."""

from radarfly.world.horizon import HorizonTable, line_of_sight
from radarfly.world.radar import Radar, pd_from_snr, snr_for_pd
from radarfly.world.terrain import Terrain
from radarfly.world.world import World

__all__ = ["HorizonTable", "Radar", "Terrain", "World", "line_of_sight", "pd_from_snr", "snr_for_pd"]
