"""Pop-ups and movers drawn for a campaign's missions (issue 13 item 7; :mod:`radarfly.campaign`)."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

#: Where the vehicle is expected at time t: ``route(t) -> (xy (2,) m, velocity (2,) m/s)``, and for how long.
Route = tuple[Callable[[float], tuple[np.ndarray, np.ndarray]], float]


def straight_route(d: dict[str, Any], speed: float) -> Route:
    """The straight start -> goal line of the scenario dict ``d`` flown at ``speed`` (m/s)."""
    a = np.array(d["mission"]["start"][:2], dtype=float)
    b = np.array(d["mission"]["goal"][:2], dtype=float)
    length = float(np.linalg.norm(b - a))
    u = (b - a) / max(length, 1e-9)
    return (lambda t: (a + u * speed * min(max(t, 0.0), length / speed), u * speed)), length / speed


def trajectory_route(trajectory: Any) -> Route:
    """The planned trajectory (``sample(t).pos / .vel``, ``duration``) as a :data:`Route`."""

    def at(t: float) -> tuple[np.ndarray, np.ndarray]:
        ref = trajectory.sample(t)
        return np.asarray(ref.pos, dtype=float)[:2], np.asarray(ref.vel, dtype=float)[:2]

    return at, float(trajectory.duration)


def draw_threats(
    rng: np.random.Generator, d: dict[str, Any], spec: Any, route: Route | None = None
) -> tuple[int, int]:
    """Append pop-ups and movers to the scenario dict ``d`` (its mission, bounds); return their numbers.

    ``spec`` is the campaign's :class:`~radarfly.campaign.CampaignSpec` (its threat fields). Both are aimed
    at where the vehicle is expected, ``route`` (:func:`trajectory_route` of the plan flown without them;
    None: :func:`straight_route` at ``spec.cruise_speed``), at a time ``t_v`` 30-70 % through it:

    * A pop-up stands at the route's point at ``t_v``, offset across it by up to 0.8 of its range, and
      appears when the vehicle is still 0.5 to 3 ranges (at its speed then) short of that point, at least
      1 s after take-off: from about 1.2 ranges down the encounter is unavoidable, above it the vehicle has
      room to turn.
    * A mover drives straight across the route at a speed in ``mover_speed``, on from take-off, from a
      start to one side at the distance it covers by ``t_v`` (times 0.8-1.2): an interception course. It
      starts at least range + margin + 40 m off the route (else the plan would simply avoid it).

    Neither may cover the start or the goal at t = 0 or the goal later (range + margin + 30 m; a mover's
    whole crossing); a draw that does, or that leaves the bounds, is drawn again (20 tries, then left out).
    """
    m = d["mission"]
    margin = float(m.get("margin", 10.0))
    a, b = np.array(m["start"][:2], dtype=float), np.array(m["goal"][:2], dtype=float)
    at, duration = route if route is not None else straight_route(d, spec.cruise_speed)
    lo = np.array([r[0] for r in d["world"]["bounds"][:2]], dtype=float) + 1.0
    hi = np.array([r[1] for r in d["world"]["bounds"][:2]], dtype=float) - 1.0
    n_pop = int(rng.integers(spec.n_popups[0], spec.n_popups[1] + 1))
    n_mov = int(rng.integers(spec.n_movers[0], spec.n_movers[1] + 1))
    made = [0, 0]
    for i in range(n_pop + n_mov):
        popup = i < n_pop
        for _ in range(20):
            rr = float(rng.uniform(*spec.threat_range))
            t_v = float(rng.uniform(0.3, 0.7)) * duration
            centre, vel = at(t_v)
            speed_v = max(float(np.linalg.norm(vel)), 1e-6)
            across = np.array([-vel[1], vel[0]]) / speed_v
            if popup:
                xy = centre + across * float(rng.uniform(-0.8, 0.8)) * rr
                short = float(rng.uniform(0.5, 3.0)) * rr  # the vehicle this far short of it when it appears
                extra: dict[str, Any] = {"appears_at": max(1.0, t_v - short / speed_v)}
                end = xy
            else:
                side = 1.0 if rng.uniform() < 0.5 else -1.0
                speed = float(rng.uniform(*spec.mover_speed))
                off = speed * t_v * float(rng.uniform(0.8, 1.2))
                if off < rr + margin + 40.0:
                    continue  # it would cover the route from take-off: the planner would just avoid it
                xy = centre + side * across * off
                extra = {"velocity": [float(-side * across[0] * speed), float(-side * across[1] * speed)]}
                end = xy - side * across * 2.0 * off  # where it has crossed the route by as much
            keep = rr + margin + 30.0
            if not (np.all(xy >= lo) and np.all(xy <= hi)):
                continue
            near = min(
                float(np.linalg.norm(xy - a)), float(np.linalg.norm(xy - b)), _segment_distance(b, xy, end)
            )
            if near > keep:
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


__all__ = ["Route", "draw_threats", "straight_route", "trajectory_route"]
