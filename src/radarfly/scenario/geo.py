"""The ``[geo]`` table of a scenario and its ``latlon`` positions, converted to local x, y at load.

``[geo] origin = [lat_deg, lon_deg, alt_m]`` places the scenario's local east-north-up frame on the WGS84
globe (:class:`radarfly.world.geo.GeoFrame`, docs/geo.md). With it, a position may be given in degrees:

* a radar: ``latlon = [lat, lon]`` instead of ``position = [x, y]``;
* the mission: ``start_latlon = [lat, lon, z_agl]`` instead of ``start = [x, y, z_agl]`` (and
  ``goal_latlon`` for ``goal``); the third value stays the height above ground level.

:func:`resolve_latlon` runs before the scenario's fields are validated (a ``mode="before"`` model validator
of :class:`radarfly.scenario.Scenario`): it fills ``position`` / ``start`` / ``goal`` with the local x, y
of the point at the origin's altitude (:meth:`GeoFrame.latlon_to_xy`), so the rest of radarfly only ever
sees local metres. The ``latlon`` keys stay in the model as a record; both keys are accepted together only
when they agree to 1 mm (a dumped scenario holds both). Errors name the key: ``radars[1].latlon: needs a
[geo] table ...`` (without ``[geo]``), ``mission.start_latlon: give start or start_latlon, not both``.

This module imports pyproj (through :mod:`radarfly.world.geo`) only when a ``latlon`` is converted.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Annotated, Any

import numpy as np
from pydantic import BaseModel, ConfigDict, Field
from pydantic_core import PydanticCustomError, ValidationError

if TYPE_CHECKING:
    from radarfly.interfaces import ScenarioLike

#: A WGS84 latitude of a position, degrees.
Latitude = Annotated[float, Field(ge=-90.0, le=90.0)]
#: A WGS84 longitude, degrees.
Longitude = Annotated[float, Field(ge=-180.0, le=180.0)]
#: The origin's latitude: the local east-north-up frame is undefined at a pole, so +-90 are excluded.
OriginLatitude = Annotated[float, Field(gt=-90.0, lt=90.0)]
#: The origin's altitude above mean sea level, m (Dead Sea shore to above Everest, with room).
Altitude = Annotated[float, Field(ge=-1.0e3, le=1.0e4)]

#: A latlon farther than this from the origin (straight line, m) is refused: scenario lengths are limited
#: to 1e6 m (radarfly.scenario.MAX_LENGTH_M), and the tangent plane is meaningless half a globe away.
MAX_DISTANCE_M = 1.0e6

# the mission's keys in degrees and the local keys they fill
_MISSION_KEYS = (("start_latlon", "start"), ("goal_latlon", "goal"))


class GeoConfig(BaseModel):
    """The scenario on the globe: the WGS84 position of the local east-north-up frame's origin."""

    # the same rules as radarfly.scenario's models (its base class cannot be imported here: no cycle)
    model_config = ConfigDict(
        extra="forbid", allow_inf_nan=False, validate_assignment=True, use_attribute_docstrings=True
    )

    origin: tuple[OriginLatitude, Longitude, Altitude]
    """[lat_deg, lon_deg, alt_m]: WGS84 latitude and longitude of local (0, 0, 0), and the altitude above
    mean sea level of local z = 0. Local x is east, y north, z up, tangent to the ellipsoid there; with
    [geo], radars[].latlon and mission.start_latlon / goal_latlon may replace local x, y."""

    def frame(self) -> Any:
        """The :class:`radarfly.world.geo.GeoFrame` of this origin (needs pyproj, the ``geo`` extra)."""
        from radarfly.world.geo import GeoFrame

        return GeoFrame.from_origin(self.origin)


def _error(loc: tuple[str | int, ...], message: str, value: object) -> ValidationError:
    line = {"type": PydanticCustomError("geo_position", message), "loc": loc, "input": value}
    return ValidationError.from_exception_data("Scenario", [line])  # type: ignore[list-item]


def _degrees(loc: tuple[str | int, ...], value: object, n: int) -> list[float]:
    """``value`` as ``n`` finite numbers, the first two a latitude and a longitude in range."""
    ok = isinstance(value, (list, tuple)) and len(value) == n
    if ok and isinstance(value, (list, tuple)):
        try:
            out = [float(v) for v in value]
        except (TypeError, ValueError):
            ok = False
    if not ok or not all(np.isfinite(out)):
        shape = "[lat, lon]" if n == 2 else "[lat, lon, z above ground level]"
        raise _error(loc, f"must be {shape} (degrees; finite numbers)", value)
    if not (-90.0 <= out[0] <= 90.0 and -180.0 <= out[1] <= 180.0):
        raise _error(loc, "latitude must be in [-90, 90] and longitude in [-180, 180] degrees", value)
    if n == 3 and not 0.0 <= out[2] <= MAX_DISTANCE_M:
        raise _error(loc, "the height above ground level (third value) must be in [0, 1e6] m", value)
    return out


def _agrees(given: object, converted: list[float]) -> bool:
    try:
        g = np.asarray(given, dtype=float)
    except (TypeError, ValueError):
        return False
    return g.shape == (len(converted),) and bool(np.all(np.abs(g - np.asarray(converted)) <= 1e-3))


def _origin(data: dict[str, Any]) -> GeoConfig | None:
    raw = data.get("geo")
    if raw is None:
        return None
    if isinstance(raw, GeoConfig):
        return raw
    try:
        return GeoConfig.model_validate(raw)
    except ValidationError as exc:  # re-rooted under "geo" so the message names geo.origin
        err = exc.errors()[0]
        raise _error(("geo", *err["loc"]), err["msg"], err.get("input")) from None


def resolve_latlon(data: object) -> object:
    """Fill the local ``position`` / ``start`` / ``goal`` of the positions given in degrees (module doc).

    ``data``: the raw scenario table (returned unchanged when it is not a dict or has no ``latlon`` key).
    Raises a pydantic ``ValidationError`` located at the offending key (the scenario loader turns it into
    a :class:`~radarfly.errors.ScenarioError` naming it).
    """
    if not isinstance(data, dict):
        return data
    data = dict(data)  # copies of the tables it fills: the caller's dict is not modified
    wanted: list[tuple[tuple[str | int, ...], dict[str, Any], str, str, int]] = []
    if isinstance(data.get("radars"), list):
        data["radars"] = [dict(r) if isinstance(r, dict) else r for r in data["radars"]]
        for i, r in enumerate(data["radars"]):
            if isinstance(r, dict) and r.get("latlon") is not None:
                wanted.append((("radars", i, "latlon"), r, "latlon", "position", 2))
    if isinstance(data.get("mission"), dict):
        mission = data["mission"] = dict(data["mission"])
        for key, target in _MISSION_KEYS:
            if mission.get(key) is not None:
                wanted.append((("mission", key), mission, key, target, 3))
    if not wanted:
        return data
    geo = _origin(data)
    if geo is None:
        loc, table, key, _, _ = wanted[0]
        raise _error(
            loc, "a position in degrees needs a [geo] table with origin = [lat, lon, alt]", table[key]
        )
    frame = geo.frame()
    for loc, table, key, target, n in wanted:
        values = _degrees(loc, table[key], n)
        local = frame.to_local(values[0], values[1], frame.alt_m)
        if not float(np.linalg.norm(local)) <= MAX_DISTANCE_M:
            raise _error(loc, f"is more than {MAX_DISTANCE_M:g} m from the [geo] origin", table[key])
        converted = [float(local[0]), float(local[1]), *values[2:]]
        given = table.get(target)
        # both keys pass only when they agree to 1 mm: a dumped scenario (model_dump) holds both
        if given is not None and not _agrees(given, converted):
            raise _error(loc, f"give {target} or {key}, not both", table[key])
        table[key] = values
        table[target] = converted
    return data


def place_terrain(scn: ScenarioLike) -> None:
    """Tell a reprojected GeoTIFF terrain (``terrain.resolution`` set) where the scenario is.

    Sets ``scn.terrain._placement``: the ``[geo]`` origin (None: the raster's centre) and the x-y extent
    the grid must cover (the world's bounds and every radar station), read by
    :func:`radarfly.world.geotiff.reproject_dem`. Called at load by the scenario's validator.
    """
    terrain = scn.terrain
    if terrain.kind != "dem" or terrain.resolution is None:
        return
    bounds = scn.world.as_array()
    xs = [float(bounds[0, 0]), float(bounds[0, 1]), *(float(r.position[0]) for r in scn.radars)]
    ys = [float(bounds[1, 0]), float(bounds[1, 1]), *(float(r.position[1]) for r in scn.radars)]
    origin = None if scn.geo is None else scn.geo.origin
    terrain._placement = {"origin": origin, "extent": (min(xs), max(xs), min(ys), max(ys))}
