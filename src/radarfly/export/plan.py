"""QGroundControl plan files (``.plan``): the JSON QGroundControl saves and loads.

Written from QGroundControl's "Plan File Format" documentation (dev guide, file_formats/plan):

* top level: ``fileType`` "Plan", ``version`` 1, ``groundStation`` (the creating program), ``mission``,
  and the optional ``geoFence`` (``circles``, ``polygons``, ``version`` 2) and ``rallyPoints``
  (``points``, ``version`` 2), written here empty;
* ``mission``: ``version`` 2, ``firmwareType`` (MAV_AUTOPILOT), ``vehicleType`` (MAV_TYPE),
  ``cruiseSpeed`` and ``hoverSpeed`` (m/s; here both the first leg's planned speed),
  ``globalPlanAltitudeMode`` (1 relative, 2 absolute, following ``frame``), ``plannedHomePosition``
  ``[lat, lon, alt AMSL]`` and ``items``;
* each item a ``SimpleItem``: ``type``, ``autoContinue``, ``command`` (MAV_CMD), ``doJumpId`` (1, 2, ...
  in order), ``frame`` (MAV_FRAME) and ``params`` (the 7 MISSION_ITEM params, NaN as ``null``); a
  NAV_WAYPOINT also carries ``Altitude``, ``AltitudeMode`` and ``AMSLAltAboveTerrain`` (null) as
  QGroundControl itself writes them.

radarfly adds two top-level keys ground stations ignore: ``description`` (the route's P(seen), per
radar, and ``mission.max_detection_probability``) and ``risk`` (the same numbers: ``p_seen``,
``p_seen_per_radar``, ``max_detection_probability``, null without a limit).

The items are the same :func:`radarfly.export.route.mission_items` as the ``QGC WPL 110`` text, without
its row 0 (home lives in ``plannedHomePosition``).
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

from radarfly.export.route import (
    FIRMWARE_TYPES,
    MAV_CMD_NAV_WAYPOINT,
    MAV_FRAME_GLOBAL,
    MAV_FRAME_GLOBAL_RELATIVE_ALT,
    MAV_TYPE_QUADROTOR,
    MissionOptions,
    Route,
    mission_items,
)

#: QGroundControl's AltitudeMode values (QGroundControlQmlGlobal::AltMode) for the two frames used here.
ALTITUDE_MODE = {MAV_FRAME_GLOBAL_RELATIVE_ALT: 1, MAV_FRAME_GLOBAL: 2}


def _param(value: float) -> float | None:
    return None if math.isnan(value) else float(value)


def plan_dict(route: Route, options: MissionOptions | None = None) -> dict[str, Any]:
    """The plan of ``route`` as the JSON object (see the module docstring for its fields)."""
    opt = MissionOptions() if options is None else options
    items = []
    for jump_id, item in enumerate(mission_items(route, opt), start=1):
        entry: dict[str, Any] = {}
        if item.command == MAV_CMD_NAV_WAYPOINT:
            entry["AMSLAltAboveTerrain"] = None
            entry["Altitude"] = float(item.params[6])
            entry["AltitudeMode"] = ALTITUDE_MODE[item.frame]
        entry.update(
            autoContinue=bool(item.autocontinue),
            command=int(item.command),
            doJumpId=jump_id,
            frame=int(item.frame),
            params=[_param(p) for p in item.params],
            type="SimpleItem",
        )
        items.append(entry)
    speed = float(route.speed[0])
    mission = {
        "cruiseSpeed": speed,
        "firmwareType": FIRMWARE_TYPES[opt.firmware],
        "globalPlanAltitudeMode": ALTITUDE_MODE[opt.frame],
        "hoverSpeed": speed,
        "items": items,
        "plannedHomePosition": [float(v) for v in route.home_position],
        "vehicleType": MAV_TYPE_QUADROTOR,
        "version": 2,
    }
    extra: dict[str, Any] = {}
    if route.description:  # ground stations ignore keys they do not know
        extra["description"] = route.description
    if route.risk is not None:
        extra["risk"] = dict(route.risk)
    return {
        **extra,
        "fileType": "Plan",
        "geoFence": {"circles": [], "polygons": [], "version": 2},
        "groundStation": opt.ground_station,
        "mission": mission,
        "rallyPoints": {"points": [], "version": 2},
        "version": 1,
    }


def write_plan(route: Route, path: str | Path, options: MissionOptions | None = None) -> Path:
    """Write :func:`plan_dict` as indented JSON to ``path`` (conventionally ``*.plan``); returns it."""
    out = Path(path)
    out.write_text(json.dumps(plan_dict(route, options), indent=4, allow_nan=False) + "\n", encoding="utf-8")
    return out
