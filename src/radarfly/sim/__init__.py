"""The closed loop: the plant and the controller stepped at their rates, the log, the metrics.

=====================  ================================================================================
:mod:`.loop`           :func:`simulate`: one flight of a controller along a reference
:mod:`.flightlog`      :class:`FlightLog` (the time series) and :class:`FlightResult`
:mod:`.metrics`        the flight metrics, computed from a log
:mod:`.disturbance`    wind, gusts, a mismatched plant, sensor noise
:mod:`.references`     the built-in reference trajectories (helix, figure-8, steps, ...)
:mod:`.encounters`     radars that appear or move during a flight: avoidable or not, and how they went
=====================  ================================================================================
"""

from radarfly.sim.flightlog import FlightLog, FlightResult
from radarfly.sim.loop import (
    FLYAWAY_MARGIN_M,
    PROGRESS_CHECK_MASK,
    PROGRESS_PERIOD_S,
    TERRAIN_CHECK_EVERY,
    as_flown,
    simulate,
)

__all__ = [
    "FLYAWAY_MARGIN_M",
    "PROGRESS_CHECK_MASK",
    "PROGRESS_PERIOD_S",
    "TERRAIN_CHECK_EVERY",
    "FlightLog",
    "FlightResult",
    "as_flown",
    "simulate",
]
