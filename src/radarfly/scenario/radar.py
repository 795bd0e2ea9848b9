"""The ``[[radars]]`` tables of a scenario and the vehicle's radar cross-section ``[vehicle.rcs]``.

Every new field has a default that keeps the first round's model: a radar on from t = 0, standing still,
looking continuously at a steady (Swerling 0) target whose cross-section is the one ``range`` was set for.

* Threats that appear and move (issue 13): ``appears_at`` and ``velocity``.
* Detection as a probability (issue 16, docs/detection.md): ``scan_period``, ``swerling``,
  ``rcs_reference``, and ``[vehicle] rcs = {front, side, top, bottom}``.
"""

from __future__ import annotations

from typing import Annotated, Literal

from pydantic import Field

from radarfly.scenario.base import Length, NonNegLength, PositiveLength, StrictModel
from radarfly.scenario.geo import Latitude, Longitude

#: Largest speed of a moving radar, m/s (a fast road vehicle is ~40 m/s; more is a unit mistake).
MAX_RADAR_SPEED = 100.0
#: Latest ``appears_at``, s (a day).
MAX_APPEARS_AT = 86_400.0

Speed = Annotated[float, Field(ge=-MAX_RADAR_SPEED, le=MAX_RADAR_SPEED)]
CrossSection = Annotated[float, Field(gt=0.0, le=1.0e4)]


class RadarConfig(StrictModel):
    """A ground radar; its antenna sits at terrain height + mast."""

    name: str = ""
    """Label used in tables and plots (default ``R<index+1>``)."""
    position: tuple[Length, Length]
    """[x, y] of the station at t = 0, m (with [geo]: or give latlon)."""
    latlon: tuple[Latitude, Longitude] | None = None
    """[lat, lon] of the station, degrees WGS84, instead of position (needs [geo]; converted at load)."""
    mast: NonNegLength = 10.0
    """Antenna height above the terrain, m."""
    range: PositiveLength
    """Coverage radius R, m: detection probability equals ``pd_at_range`` there."""
    pd_at_range: Annotated[float, Field(gt=0.0, lt=1.0)] = 0.9
    """Detection probability at the coverage radius."""
    pfa: Annotated[float, Field(gt=0.0, lt=0.5)] = 1e-6
    """False-alarm probability."""
    appears_at: Annotated[float, Field(ge=0.0, le=MAX_APPEARS_AT)] = 0.0
    """Time the radar switches on, s. Before it, the radar is silent and unknown to the vehicle; from then
    on the vehicle knows its position, velocity and range (a warning receiver's report)."""
    velocity: tuple[Speed, Speed] = (0.0, 0.0)
    """[vx, vy] ground velocity from t = 0, m/s; the antenna stays at terrain height + mast under it, and
    the radar stops at the world's bounds."""
    scan_period: Annotated[float, Field(ge=0.0, le=3600.0)] = 0.0
    """Time between two looks at the vehicle, s (0: a continuous look, one correlated look)."""
    swerling: Literal[0, 1, 3] = 0
    """Fluctuation of the echo: 0 (steady target), 1 or 3 (concepts: Detection)."""
    rcs_reference: CrossSection | None = None
    """Cross-section for which ``pd_at_range`` holds at ``range``, m^2 (default: the vehicle's mean RCS,
    so ``range`` keeps its meaning)."""


class RCSConfig(StrictModel):
    """The vehicle's radar cross-section by aspect, m^2, interpolated on the direction seen in the body.

    The default is that of :class:`radarfly.world.rcs.AspectRCS` (the Detection concept page names
    its source).
    """

    front: CrossSection = 0.02
    """Seen along the body x axis, m^2."""
    side: CrossSection = 0.03
    """Seen along the body y axis, m^2."""
    top: CrossSection = 0.05
    """Seen from above (radar above the rotor plane), m^2."""
    bottom: CrossSection = 0.05
    """Seen from below, m^2."""
