"""MAVLink mission text, ``QGC WPL 110``: what QGroundControl, Mission Planner and MAVProxy load.

The format (mavlink.io, "File Formats", Mission Plain-Text File Format): the first line is ``QGC WPL 110``;
each further line is one mission item, twelve tab-separated fields::

    INDEX CURRENT_WP COORD_FRAME COMMAND PARAM1 PARAM2 PARAM3 PARAM4
    X/LATITUDE Y/LONGITUDE Z/ALTITUDE AUTOCONTINUE          (all on one line)

Row 0 is home: the route's home (its start unless given), ``current`` 1, frame MAV_FRAME_GLOBAL (0),
command MAV_CMD_NAV_WAYPOINT (16), altitude AMSL. Rows 1.. are :func:`radarfly.export.route.mission_items`:
NAV_WAYPOINT (16) in MAV_FRAME_GLOBAL_RELATIVE_ALT (3, altitude relative to home) or MAV_FRAME_GLOBAL
(0), and MAV_CMD_DO_CHANGE_SPEED (178) where the planned speed changes. Numbers are written in fixed
point to 0.1 mm (:data:`DECIMALS`), trailing zeros dropped; NaN (param4, yaw: unchanged) is ``nan``.
"""

from __future__ import annotations

from pathlib import Path

from radarfly.export.route import (
    MAV_CMD_NAV_WAYPOINT,
    MAV_FRAME_GLOBAL,
    MissionItem,
    MissionOptions,
    Route,
    mission_items,
)

#: The first line of the format.
HEADER = "QGC WPL 110"


#: Decimals written: params 1-4 and the altitude to 0.1 mm, latitude and longitude to 1e-9 degree
#: (0.1 mm; the MAVLink upload, MISSION_ITEM_INT, carries 1e-7 degree, about 1 cm).
DECIMALS = (4, 4, 4, 4, 9, 9, 4)


def _number(value: float, decimals: int) -> str:
    value = float(value)
    if value != value:
        return "nan"
    text = f"{value:.{decimals}f}".rstrip("0").rstrip(".")
    return "0" if text in ("", "-0") else text


def _row(index: int, current: bool, item: MissionItem) -> str:
    fields = [str(index), "1" if current else "0", str(item.frame), str(item.command)]
    fields += [_number(p, d) for p, d in zip(item.params, DECIMALS, strict=True)]
    fields.append("1" if item.autocontinue else "0")
    return "\t".join(fields)


def format_waypoints(route: Route, options: MissionOptions | None = None) -> str:
    """The ``QGC WPL 110`` text of ``route`` (see the module docstring); ends with a newline."""
    lat, lon, alt = route.home_position
    home = MissionItem(MAV_CMD_NAV_WAYPOINT, MAV_FRAME_GLOBAL, (0.0, 0.0, 0.0, 0.0, lat, lon, alt))
    lines = [HEADER, _row(0, True, home)]
    lines += [_row(i, False, item) for i, item in enumerate(mission_items(route, options), start=1)]
    return "\n".join(lines) + "\n"


def write_waypoints(route: Route, path: str | Path, options: MissionOptions | None = None) -> Path:
    """Write :func:`format_waypoints` to ``path`` (conventionally ``*.waypoints``); returns the path."""
    out = Path(path)
    out.write_text(format_waypoints(route, options), encoding="ascii")
    return out
