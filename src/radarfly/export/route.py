"""The exporters' input, independent of the planner: a route on the globe, the radars, the mission items.

A :class:`Route` is what the writers need of a plan: waypoint latitudes, longitudes and altitudes AMSL (the
straight legs between consecutive waypoints are what an autopilot flies) and the planned speed of each
leg. A :class:`RadarSite` is a radar as the map formats draw it. :func:`mission_items` turns a route into
the MAVLink mission items that both the ``QGC WPL 110`` text and the QGroundControl ``.plan`` carry, so
the two formats cannot disagree.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

#: MAV_CMD_NAV_WAYPOINT: fly to (lat, lon, alt).
MAV_CMD_NAV_WAYPOINT = 16
#: MAV_CMD_DO_CHANGE_SPEED: from this point on, fly at param2 m/s.
MAV_CMD_DO_CHANGE_SPEED = 178
#: MAV_FRAME_GLOBAL: WGS84, altitude AMSL.
MAV_FRAME_GLOBAL = 0
#: MAV_FRAME_MISSION: a command without a position (QGroundControl's frame for DO_ items).
MAV_FRAME_MISSION = 2
#: MAV_FRAME_GLOBAL_RELATIVE_ALT: WGS84, altitude relative to the home position's.
MAV_FRAME_GLOBAL_RELATIVE_ALT = 3
#: The DO_CHANGE_SPEED speed type: 1 = ground speed (the planner's speeds are ground speeds).
SPEED_TYPE_GROUND = 1

#: MAV_AUTOPILOT values of the ``firmware`` argument (QGroundControl's ``firmwareType``).
FIRMWARE_TYPES = {"generic": 0, "ardupilot": 3, "px4": 12}
#: MAV_TYPE_QUADROTOR (QGroundControl's ``vehicleType``).
MAV_TYPE_QUADROTOR = 2

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class Route:
    """Waypoints on the globe and the planned speed of each leg.

    ``lat``, ``lon``: WGS84 degrees; ``alt``: altitude AMSL in metres; ``speed[i]`` (m/s, > 0) is the
    speed of the leg from waypoint i to waypoint i + 1 (the last entry is unused, kept so that every
    waypoint has one). ``home``: ``(lat, lon, alt AMSL)`` of the home position; ``None`` is the first
    waypoint (the start), which is what row 0 of the text format and ``plannedHomePosition`` hold.
    Relative altitudes (MAV_FRAME_GLOBAL_RELATIVE_ALT) are measured from ``home``'s altitude.
    """

    lat: FloatArray
    lon: FloatArray
    alt: FloatArray
    speed: FloatArray
    home: tuple[float, float, float] | None = None
    name: str = "radarfly mission"
    description: str = ""
    """Free text for the formats' description fields (the route's P(seen) and the limit)."""
    risk: dict[str, Any] | None = None
    """The route's ``p_seen``, ``p_seen_per_radar`` and ``max_detection_probability`` (None: not given)."""

    def __post_init__(self) -> None:
        arrays = {}
        for key in ("lat", "lon", "alt", "speed"):
            value = np.asarray(getattr(self, key), dtype=float).reshape(-1)
            object.__setattr__(self, key, value)
            arrays[key] = value
        n = arrays["lat"].size
        if n < 2:
            raise ValueError(f"a route needs at least 2 waypoints, got {n}")
        for key, value in arrays.items():
            if value.size != n:
                raise ValueError(f"route {key} has {value.size} values for {n} waypoints")
            if not np.all(np.isfinite(value)):
                raise ValueError(
                    f"route {key} has a non-finite value at index {int(np.argmin(np.isfinite(value)))}"
                )
        if np.any(np.abs(arrays["lat"]) > 90.0) or np.any(np.abs(arrays["lon"]) > 180.0):
            raise ValueError("route latitudes must be in [-90, 90] and longitudes in [-180, 180] degrees")
        if np.any(arrays["speed"][:-1] <= 0.0):
            bad = int(np.argmax(arrays["speed"][:-1] <= 0.0))
            raise ValueError(f"route speed of leg {bad} is {arrays['speed'][bad]} m/s, it must be > 0")
        if self.home is not None:
            home = tuple(float(v) for v in self.home)
            if len(home) != 3 or not all(math.isfinite(v) for v in home):
                raise ValueError(f"route home must be (lat, lon, alt) finite, got {self.home}")
            object.__setattr__(self, "home", home)

    @classmethod
    def from_arrays(
        cls,
        lat: ArrayLike,
        lon: ArrayLike,
        alt: ArrayLike,
        speed: ArrayLike | float,
        home: Sequence[float] | None = None,
        name: str = "radarfly mission",
    ) -> Route:
        """A route from array-likes; a scalar ``speed`` is the speed of every leg."""
        n = np.asarray(lat, dtype=float).size
        sp = np.broadcast_to(np.asarray(speed, dtype=float), (n,)).copy()
        home_t = None if home is None else (float(home[0]), float(home[1]), float(home[2]))
        return cls(
            np.asarray(lat, dtype=float), np.asarray(lon, dtype=float), np.asarray(alt, dtype=float),
            sp, home_t, name,
        )  # fmt: skip

    @property
    def home_position(self) -> tuple[float, float, float]:
        """``(lat, lon, alt AMSL)`` of home: ``home`` or the first waypoint."""
        if self.home is not None:
            return self.home
        return (float(self.lat[0]), float(self.lon[0]), float(self.alt[0]))

    def __len__(self) -> int:
        return int(self.lat.size)


@dataclass(frozen=True)
class RadarSite:
    """A radar as the map formats draw it: its antenna on the globe and its detection range."""

    name: str
    lat: float
    lon: float
    alt: float  # antenna altitude AMSL (m)
    range_m: float  # the range at which Pd = pd_at_range (the coverage footprint's radius)
    properties: dict[str, object] = field(default_factory=dict)  # extra fields for GeoJSON / KML

    def __post_init__(self) -> None:
        for key in ("lat", "lon", "alt", "range_m"):
            value = float(getattr(self, key))
            if not math.isfinite(value):
                raise ValueError(f"radar {self.name!r} {key} must be finite, got {value}")
            object.__setattr__(self, key, value)
        if not self.range_m > 0.0:
            raise ValueError(f"radar {self.name!r} range must be > 0, got {self.range_m}")


@dataclass(frozen=True)
class MissionItem:
    """One MAVLink MISSION_ITEM: command, frame, params 1..7 (5, 6, 7 = lat, lon, alt), autocontinue."""

    command: int
    frame: int
    params: tuple[float, float, float, float, float, float, float]
    autocontinue: bool = True


def speed_changes(speed: ArrayLike, tolerance: float = 0.05) -> list[tuple[int, float]]:
    """``(leg index, new speed)`` wherever the commanded speed must change, the first leg included.

    The commanded speed changes when a leg's planned speed differs from the last commanded one by more
    than ``tolerance`` m/s (so a slowly varying speed does not put an item before every waypoint, and
    never drifts by more than ``tolerance`` from the plan). The last entry of ``speed`` is not a leg.
    """
    legs = np.asarray(speed, dtype=float).reshape(-1)[:-1]
    out: list[tuple[int, float]] = []
    current = math.nan
    for i, v in enumerate(legs):
        if not abs(float(v) - current) <= tolerance:
            current = float(v)
            out.append((i, current))
    return out


@dataclass(frozen=True)
class MissionOptions:
    """How a route becomes mission items and files (every writer takes one; the defaults are fine).

    ``frame``: MAV_FRAME_GLOBAL_RELATIVE_ALT (3, altitudes relative to home) or MAV_FRAME_GLOBAL (0, AMSL);
    ``acceptance_radius_m``: NAV_WAYPOINT param2 (0: the autopilot's default); ``yaw_deg``: param4
    (``None``: NaN, the autopilot keeps its yaw behaviour); ``speed_tolerance``: m/s, see
    :func:`speed_changes`; ``firmware`` (``.plan`` ``firmwareType``): "px4", "ardupilot" or "generic";
    ``ground_station``: the ``.plan``'s ``groundStation``.
    """

    frame: int = MAV_FRAME_GLOBAL_RELATIVE_ALT
    acceptance_radius_m: float = 0.0
    yaw_deg: float | None = None
    speed_tolerance: float = 0.05
    firmware: str = "px4"
    ground_station: str = "radarfly"

    def __post_init__(self) -> None:
        if self.frame not in (MAV_FRAME_GLOBAL, MAV_FRAME_GLOBAL_RELATIVE_ALT):
            raise ValueError(
                f"waypoint frame must be {MAV_FRAME_GLOBAL} (AMSL) or "
                f"{MAV_FRAME_GLOBAL_RELATIVE_ALT} (relative), got {self.frame}"
            )
        if self.firmware not in FIRMWARE_TYPES:
            raise ValueError(f"firmware must be one of {sorted(FIRMWARE_TYPES)}, got {self.firmware!r}")
        if not (math.isfinite(self.acceptance_radius_m) and self.acceptance_radius_m >= 0.0):
            raise ValueError(f"acceptance_radius_m must be >= 0, got {self.acceptance_radius_m}")
        if not self.speed_tolerance >= 0.0:
            raise ValueError(f"speed_tolerance must be >= 0, got {self.speed_tolerance}")


def mission_items(route: Route, options: MissionOptions | None = None) -> list[MissionItem]:
    """The mission items of ``route`` after home: a NAV_WAYPOINT per waypoint, DO_CHANGE_SPEED between.

    The first item is the start (waypoint 0), so the vehicle is at the route's first point before the
    first leg. A DO_CHANGE_SPEED (param1 ground speed, param2 m/s, param3 -1 = throttle unchanged) comes
    right after the waypoint a leg starts from, as autopilots run DO_ commands after reaching the NAV item
    before them. ``options``: the frame, acceptance radius, yaw and speed tolerance (:class:`MissionOptions`).
    """
    opt = MissionOptions() if options is None else options
    frame = opt.frame
    base = route.home_position[2] if frame == MAV_FRAME_GLOBAL_RELATIVE_ALT else 0.0
    yaw = math.nan if opt.yaw_deg is None else float(opt.yaw_deg)
    changes = dict(speed_changes(route.speed, opt.speed_tolerance))
    items: list[MissionItem] = []
    for i in range(len(route)):
        params = (0.0, float(opt.acceptance_radius_m), 0.0, yaw,
                  float(route.lat[i]), float(route.lon[i]), float(route.alt[i]) - base)  # fmt: skip
        items.append(MissionItem(MAV_CMD_NAV_WAYPOINT, frame, params))
        if i in changes:
            speed_params = (float(SPEED_TYPE_GROUND), changes[i], -1.0, 0.0, 0.0, 0.0, 0.0)
            items.append(MissionItem(MAV_CMD_DO_CHANGE_SPEED, MAV_FRAME_MISSION, speed_params))
    return items


def coverage_ring(radar: RadarSite, segments: int = 72) -> tuple[FloatArray, FloatArray]:
    """The radar's coverage footprint: the geodesic circle of radius ``range_m`` around the antenna.

    Returns ``(lon, lat)`` of a closed ring (first point repeated last) running counter-clockwise seen
    from above (east -> north -> west), as RFC 7946 wants exterior rings. The circle is the horizontal
    section of the detection sphere through the antenna, drawn at the antenna's altitude: the largest
    horizontal extent of the coverage, ignoring terrain masking and the Earth's curvature (a footprint
    on the ground would be smaller by the antenna's height, sqrt(range^2 - h^2)).
    """
    from radarfly.world.geo import require_pyproj

    if segments < 8:
        raise ValueError(f"a coverage ring needs at least 8 segments, got {segments}")
    geod = require_pyproj().Geod(ellps="WGS84")
    # azimuth is clockwise from north: 90 - angle walks east -> north -> west, counter-clockwise
    azimuth = 90.0 - 360.0 * np.arange(segments) / segments
    n = segments
    lon, lat, _ = geod.fwd(np.full(n, radar.lon), np.full(n, radar.lat), azimuth, np.full(n, radar.range_m))
    lon = np.append(np.asarray(lon, dtype=float), float(lon[0]))
    lat = np.append(np.asarray(lat, dtype=float), float(lat[0]))
    return lon, lat
