"""Pop-ups and movers drawn for a campaign's missions (issue 13 item 7; :mod:`radarfly.campaign`)."""

from __future__ import annotations

from typing import Any

import numpy as np


def draw_threats(rng: np.random.Generator, d: dict[str, Any], spec: Any) -> tuple[int, int]:
    """Append pop-ups and movers to the scenario dict ``d`` (its mission, bounds); return their numbers.

    ``spec`` is the campaign's :class:`~radarfly.campaign.CampaignSpec` (its threat fields).

    * A pop-up stands at a point of the straight start -> goal line (40 % of its length in the middle),
      offset across it by up to 1.5 ranges, and appears when a vehicle at ``cruise_speed`` on the line would
      be there, times a factor in [0.5, 1.1] (so it may switch on ahead of the vehicle, or round it).
    * A mover starts 80 to 250 m beyond its range to one side of a point of that line (30-70 % of it), and
      drives straight across it at a speed in ``mover_speed``, on from take-off.

    Neither may cover the start or the goal at t = 0 or the goal later (range + margin + 30 m); a draw that
    does is drawn again (20 tries, then the threat is left out).
    """
    m = d["mission"]
    margin = float(m.get("margin", 10.0))
    a, b = np.array(m["start"][:2], dtype=float), np.array(m["goal"][:2], dtype=float)
    length = float(np.linalg.norm(b - a))
    u = (b - a) / max(length, 1e-9)
    across = np.array([-u[1], u[0]])
    lo = np.array([r[0] for r in d["world"]["bounds"][:2]], dtype=float) + 1.0
    hi = np.array([r[1] for r in d["world"]["bounds"][:2]], dtype=float) - 1.0
    n_pop = int(rng.integers(spec.n_popups[0], spec.n_popups[1] + 1))
    n_mov = int(rng.integers(spec.n_movers[0], spec.n_movers[1] + 1))
    made = [0, 0]
    for i in range(n_pop + n_mov):
        popup = i < n_pop
        for _ in range(20):
            rr = float(rng.uniform(*spec.threat_range))
            if popup:
                frac = float(rng.uniform(0.3, 0.7))
                xy = a + u * frac * length + across * float(rng.uniform(-1.5, 1.5)) * rr
                extra: dict[str, Any] = {
                    "appears_at": frac * length / spec.cruise_speed * float(rng.uniform(0.5, 1.1))
                }
                end = xy
            else:
                frac, side = float(rng.uniform(0.3, 0.7)), 1.0 if rng.uniform() < 0.5 else -1.0
                off = rr + float(rng.uniform(80.0, 250.0))
                xy = a + u * frac * length + side * across * off
                speed = float(rng.uniform(*spec.mover_speed))
                extra = {"velocity": [float(-side * across[0] * speed), float(-side * across[1] * speed)]}
                end = xy - side * across * 2.0 * off  # where it has crossed the route by as much
            keep = rr + margin + 30.0
            if not (np.all(xy >= lo) and np.all(xy <= hi)):
                continue
            if (
                min(
                    float(np.linalg.norm(xy - a)),
                    float(np.linalg.norm(xy - b)),
                    _segment_distance(b, xy, end),
                )
                > keep
            ):
                break
        else:
            continue
        made[0 if popup else 1] += 1
        name = f"P{made[0]}" if popup else f"M{made[1]}"
        d["radars"].append({"name": name, "position": [float(xy[0]), float(xy[1])], "range": rr, **extra})
    return made[0], made[1]


def _segment_distance(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> float:
    """Distance from point ``p`` to the segment a-b (2-D), m."""
    ab = b - a
    s = float(np.clip(np.dot(p - a, ab) / max(float(np.dot(ab, ab)), 1e-12), 0.0, 1.0))
    return float(np.linalg.norm(p - (a + s * ab)))


__all__ = ["draw_threats"]
