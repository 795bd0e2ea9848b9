"""Radars that appear or move in the CBF safety filter (issue 13): time-varying barriers.

The filter's barriers of :mod:`radarfly.control.cbf.filter` are functions of the position alone. A radar that
appears (``appears_at > 0``) or moves (``velocity != 0``) makes its barrier a function of time too; this
module writes those (docs/cbf.md, "Time-varying barriers"):

* **appearing**: a radar is unknown to the vehicle before ``appears_at`` and enters the rows at once at
  ``t >= appears_at``. Its barrier is then the same as a still radar's (sphere, smooth-maxed with its
  terrain shadow when it stands still and has one). If the vehicle is inside then (h < 0), the exponential
  CBF's row drives h back up at the rate of the critical-damping pole: the filter pushes it out.
* **moving**: the sphere barrier round the antenna at ``a(t)``, ``h(p, t) = |p - a(t)| - rho``. With the
  relative velocity ``w = p' - a'``, ``h' = n . w`` (so ``dh/dt = -n . a'`` is in it) and
  ``h'' = n . (p'' - a'') + |w_perp|^2 / |p - a|``. The antenna drives at the radar's ground velocity at
  terrain height + mast, so ``a' = (vx, vy, grad(terrain) . v)`` and ``a'' = (0, 0, v^T Hess(terrain) v)``
  on the filter's terrain model (whose error is added to ``rho``); the velocity drops to 0 when the radar
  stops at the world's bounds (:meth:`radarfly.world.Radar.stop_time`). A moving radar has **no shadow
  barrier**: its masking table would change with every antenna position, so the filter keeps the vehicle
  out of the whole sphere (conservative; the world's truth is the exact ray march, docs/world.md).

``CBFConfig.time_varying = False`` is the ablation that drops the radar's motion from the barrier's
derivatives (the sphere is placed where the radar is at each step, as if it stood still there).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from radarfly.control.cbf.barriers import GridSurface, Term, sphere_term
from radarfly.control.cbf.config import CBFConfig
from radarfly.world.radar import Radar
from radarfly.world.threats import is_timed

#: How a still radar's barrier is evaluated: (candidate (antenna, rho, shadow), x, y, z, vx, vy, vz) -> Term.
RadarTerm = Callable[..., Term]


class TimedRadars:
    """The radars of a world that appear or move, with what their barriers need.

    Parameters
    ----------
    world
        The :class:`radarfly.World` (bound radars, bounds).
    config
        The filter's settings (margin, ``time_varying``).
    terrain_model
        The filter's terrain surface (``evaluate(x, y, vx, vy)`` and ``error``), under a moving antenna.
    """

    def __init__(self, world: Any, config: CBFConfig, terrain_model: Any) -> None:
        self.terrain_model = terrain_model
        self.time_varying = bool(config.time_varying)
        bounds = world.bounds
        #: per timed radar: (name, appears_at, radar, keep-out radius rho m, stop time s)
        self.entries: list[tuple[str, float, Radar, float, float]] = []
        for radar in world.radars:
            if not is_timed(radar):
                continue
            rho = radar.coverage_radius + config.margin
            if radar.is_moving:
                rho += terrain_model.error  # the antenna's height on the model is off by at most this
            self.entries.append((radar.name, radar.appears_at, radar, rho, radar.stop_time(bounds)))
        #: per timed radar: its shadow surface (a still pop-up's; None for a mover or without one)
        self.shadows: list[GridSurface | None] = [None] * len(self.entries)

    def __bool__(self) -> bool:
        return bool(self.entries)

    @property
    def names(self) -> list[str]:
        """Names of the timed radars, in the world's order."""
        return [e[0] for e in self.entries]

    def set_shadows(self, shadows: list[GridSurface | None]) -> None:
        """Give the timed radars their shadow surfaces, in :attr:`entries` order (built with the others')."""
        if len(shadows) != len(self.entries):
            raise ValueError(f"{len(shadows)} shadow surfaces for {len(self.entries)} timed radars")
        self.shadows = [None if e[2].is_moving else s for e, s in zip(self.entries, shadows, strict=True)]

    def antenna(self, k: int, t: float) -> tuple[float, float, float, float, float, float, float]:
        """Antenna of timed radar ``k`` at ``t``: (ax, ay, az) m, (a'x, a'y, a'z) m/s, a''z m/s^2."""
        _name, _on, radar, _rho, t_stop = self.entries[k]
        if not radar.is_moving:
            ax, ay, az = radar.antenna.tolist()
            return ax, ay, az, 0.0, 0.0, 0.0, 0.0
        tt = min(max(t, 0.0), t_stop)
        ax, ay = radar.x + radar.velocity[0] * tt, radar.y + radar.velocity[1] * tt  # = Radar.xy_at
        wx, wy = radar.velocity if t < t_stop else (0.0, 0.0)
        height, gx, gy, curvature = self.terrain_model.evaluate(ax, ay, wx, wy)
        return ax, ay, height + radar.mast, wx, wy, gx * wx + gy * wy, curvature

    def terms(
        self, t: float, radar_term: RadarTerm, x: float, y: float, z: float, vx: float, vy: float, vz: float
    ) -> list[tuple[str, Term]]:
        """Barrier terms of the timed radars on at ``t`` (s): (name, (h, Gx, Gy, Gz, h', c)) each.

        ``radar_term`` evaluates a still radar (sphere and shadow) as the filter does its other radars.
        """
        out: list[tuple[str, Term]] = []
        for k, (name, on_at, radar, rho, _stop) in enumerate(self.entries):
            if t < on_at:
                continue  # silent and unknown to the vehicle
            ax, ay, az, wx, wy, wz, acc_z = self.antenna(k, t)
            if not radar.is_moving:
                term = radar_term(((ax, ay, az), rho, self.shadows[k]), x, y, z, vx, vy, vz)
            elif self.time_varying:
                h, gx, gy, gz, hd, c = sphere_term((ax, ay, az), rho, x, y, z, vx - wx, vy - wy, vz - wz)
                term = (h, gx, gy, gz, hd, c - gz * acc_z)  # h'' = n . (p'' - a'') + |w_perp|^2 / r
            else:  # the ablation: the sphere where the radar is now, as if it stood still
                term = sphere_term((ax, ay, az), rho, x, y, z, vx, vy, vz)
            out.append((name, term))
        return out


__all__ = ["TimedRadars"]
