"""Encounters with radars that appear or move (issue 13 item 7): which could be avoided, and how they went.

An *encounter* is a radar that appears after take-off (``appears_at > 0``) or moves. At ``t0`` (its
``appears_at``; 0 for a mover on from take-off) the vehicle is at distance ``d`` from its antenna, flying at
speed ``v``. The encounter is **unavoidable** when

    d <= range + margin + v^2 / (2 a_max),

the vehicle already within the radar's range plus the mission's margin plus its braking distance at the
current speed (``a_max``: the largest horizontal acceleration the safety filter may ask for,
:func:`filter_a_max`). Every other encounter is avoidable: the target is no detected step in any of them.
For an unavoidable one the flight reports how long the vehicle took to get out: from ``t0`` to the end of
the first run of steps detected by that radar (0 when it was never detected).

A step is detected by a radar when it is inside its coverage sphere at that step's time and in its line of
sight (``World.radar_margin(p, t) <= 0`` and ``World.visible(p, t)``), as the flight's ``detected_steps``.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from radarfly.world.threats import antenna_at, is_timed


def filter_a_max(params: Any, cbf: dict[str, Any] | None = None) -> float:
    """Largest horizontal acceleration of the safety filter's polytope at hover thrust, m/s^2.

    ``g tan(tilt_max) cos(pi / tilt_facets)`` (the facets' inscribed cone; the CBF's settings ``cbf``, its
    defaults otherwise: 35 deg, 8 facets, 6.35 m/s^2 at g = 9.81).
    """
    from radarfly.control.cbf.config import CBFConfig, acceleration_limits

    limits = acceleration_limits(params, CBFConfig.from_dict(dict(cbf or {})))
    return float(limits.tan_eff * limits.g)


def encounters(world: Any, log: Any, *, margin: float, a_max: float) -> list[dict[str, Any]]:
    """Classify each encounter of a flown ``log`` in ``world`` (see the module docstring).

    Returns one dict per timed radar the flight lived to see switch on: ``radar``, ``t0`` (s), ``distance_m``
    (vehicle to antenna at t0), ``speed_m_s``, ``threshold_m`` (range + margin + braking distance),
    ``unavoidable``, ``detected_steps`` (steps detected by this radar), ``time_to_exit_s`` (unavoidable:
    from t0 to the end of the first detected run, or of the log if it never got out; nan for an avoidable
    one).
    """
    t = np.asarray(log.t, dtype=float)
    if len(t) == 0:
        return []
    pos = np.asarray(log.pos, dtype=float)
    vel = np.asarray(log.vel, dtype=float)
    margins = np.asarray(world.radar_margin(pos, t), dtype=float)
    seen = np.asarray(world.visible(pos, t), dtype=bool) & (margins <= 0.0)
    out: list[dict[str, Any]] = []
    for k, radar in enumerate(world.radars):
        if not is_timed(radar) or radar.appears_at > t[-1]:
            continue
        t0 = float(radar.appears_at)
        i0 = int(np.searchsorted(t, t0, side="left"))
        a0 = antenna_at(world, radar, t0)
        dist = float(np.linalg.norm(pos[i0] - a0))
        speed = float(np.linalg.norm(vel[i0]))
        threshold = radar.coverage_radius + margin + speed * speed / (2.0 * a_max)
        unavoidable = dist <= threshold
        det = seen[:, k]
        exit_s = math.nan
        if unavoidable:
            after = det[i0:]
            if not after.any():
                exit_s = 0.0
            else:
                first = int(np.argmax(after))
                clear = np.flatnonzero(~after[first:])
                end = i0 + first + (int(clear[0]) if clear.size else len(after) - first)
                exit_s = float(t[end - 1] - t0 + log.dt)
        out.append(
            {
                "radar": radar.name,
                "t0": t0,
                "distance_m": dist,
                "speed_m_s": speed,
                "threshold_m": threshold,
                "unavoidable": bool(unavoidable),
                "detected_steps": int(np.count_nonzero(det)),
                "time_to_exit_s": exit_s,
            }
        )
    return out


def encounter_columns(found: list[dict[str, Any]]) -> dict[str, Any]:
    """One flight's encounters as scalar table columns (the campaign's row)."""
    avoid = [e for e in found if not e["unavoidable"]]
    unavoid = [e for e in found if e["unavoidable"]]
    exits = [e["time_to_exit_s"] for e in unavoid]
    return {
        "encounters": len(found),
        "encounters_unavoidable": len(unavoid),
        "avoidable_detected_steps": int(sum(e["detected_steps"] for e in avoid)),
        "avoidable_encounters_detected": int(sum(1 for e in avoid if e["detected_steps"] > 0)),
        "unavoidable_detected_steps": int(sum(e["detected_steps"] for e in unavoid)),
        "time_to_exit_max_s": float(max(exits)) if exits else None,
        "time_to_exit_s_list": " ".join(f"{x:.3f}" for x in exits),
    }


__all__ = ["encounter_columns", "encounters", "filter_a_max"]
