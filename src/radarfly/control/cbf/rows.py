"""The barriers of a world and their exponential-CBF rows at a state: the geometry of the safety filter.

:class:`BarrierRows` holds what the filter (:class:`radarfly.control.cbf.SafetyFilter`, its subclass) writes
its QP from: the radar candidates (keep-out spheres, with their terrain shadows), the terrain, the bounds
and the speed limit, each turned into a row ``G . v >= lb`` of the exponential CBF
``h'' + (k1 + k2) h' + k1 k2 h >= 0`` robust to ``|e| <= accel_error_bound`` (see the module docstring of
:mod:`radarfly.control.cbf` and docs/cbf.md). Rows that no admissible v can violate are dropped.

Radars that appear or move (issue 13) are held apart, in :class:`~radarfly.control.cbf.threats.TimedRadars`
(time-varying barriers, written at the filter's time ``t``); a world of still radars on from take-off has
none, and its rows are the first round's, bit for bit.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from radarfly.control.cbf.barriers import (
    GridSurface,
    Term,
    shadow_surface,
    shadow_term,
    smooth_max,
    sphere_term,
    terrain_surface,
    terrain_term,
)
from radarfly.control.cbf.config import CBFConfig, acceleration_limits
from radarfly.control.cbf.threats import TimedRadars
from radarfly.vehicle import VehicleParams
from radarfly.world.threats import is_timed

_WALL_NAMES = ("x_min", "x_max", "y_min", "y_max", "z_min", "z_max")
#: A radar as the filter holds it: (antenna position m, keep-out radius rho m, shadow surface or None).
_Candidate = tuple[tuple[float, float, float], float, GridSurface | None]
_LN2 = math.log(2.0)
#: Feasibility tolerance when testing v_nom against the rows (m/s^2): v_nom passes through bitwise.
TOL = 1e-9


class BarrierRows:
    """The barriers of ``world`` for the vehicle ``params`` under ``config``, and their rows at a state.

    Parameters
    ----------
    world
        The :class:`radarfly.World` (terrain, bound radars, bounds).
    params
        The controller's vehicle model (mass, thrust bounds, g).
    config
        Validated settings.

    Attributes
    ----------
    config : CBFConfig
    limits : AccelerationLimits
        The polytope of admissible v.
    terrain_model : GridSurface or FlatSurface
        The terrain as evaluated by the filter (its ``error`` is added to the clearance).
    masking : bool
        Whether shadow barriers are used (config and the world's own masking both on).
    shadows : list of GridSurface or None
        Per radar, its masking-ray height surface; None for a radar without a shadow (or masking off).
    """

    def __init__(self, world: Any, params: VehicleParams, config: CBFConfig) -> None:
        self.config = config
        self.world = world
        self.params = params
        self.k1, self.k2 = config.gains
        self.robust = config.accel_error_bound
        #: |d_hat| at most this (the candidate cache is sized for it); the row tests that skip far barriers
        #: add the current |d_hat| to the robust term, so they stay exact
        self._d_max = config.observer_bound if config.disturbance_observer else 0.0
        self.limits = acceleration_limits(params, config)
        self.terrain_model = terrain_surface(world.terrain, world.bounds)
        radars = tuple(world.radars)
        self._antennas = np.array([r.antenna for r in radars], dtype=float).reshape(-1, 3)
        self._radii = np.array([r.coverage_radius for r in radars], dtype=float) + config.margin
        self.masking = bool(config.terrain_masking and getattr(world, "terrain_masking", True) and radars)
        self._lse_gap = _LN2 / config.smooth_max_sharpness if self.masking else 0.0
        k1, k2 = self.k1, self.k2
        if config.lookahead == "auto":
            self._look_slope = (k1 + k2) / (k1 * k2)
            self._look_offset = (self.robust + self.limits.max_norm) / (k1 * k2) + self._lse_gap + 1.0
            self._look_d = 1.0 / (k1 * k2)  # per m/s^2 of |d_hat|
        else:
            self._look_slope, self._look_offset, self._look_d = 0.0, float(config.lookahead), 0.0
        self._max_lookahead = self.lookahead(max(config.speed_max, 0.0), self._d_max)
        self.shadows: list[GridSurface | None] = [None] * len(radars)
        if self.masking:
            # 2 m: the space between horizon-table nodes
            floor = config.clearance + self.terrain_model.error + config.shadow_margin - 2.0
            # The shadow only matters where the sphere barrier is small: out to the look-ahead (<= 100 m).
            reach = self._radii + min(self._max_lookahead, 100.0) + config.refresh_distance
            cell = config.shadow_grid_step
            # The planner's tables (disk cache, built in parallel), only for the radars that can reach the
            # bounds; a radar out of reach has no shadow barrier: its sphere alone is the stricter one.
            extra = float(np.max(reach - self._radii)) + config.margin
            near = set(range(len(radars)))
            if hasattr(world, "prepare_tables") and world.terrain.kind != "flat":  # flat: no shadows
                world.prepare_tables(extra=extra)
                near = set(world.radars_reaching(extra).tolist())
            self.shadows = [
                shadow_surface(r, world.terrain, world.bounds, float(d), cell=cell, floor=floor)
                if k in near and not r.is_moving  # a moving radar has no shadow barrier (cbf/threats.py)
                else None
                for k, (r, d) in enumerate(zip(radars, reach, strict=True))
            ]
        #: the radars that appear or move: their rows are written at the filter's time (issue 13)
        self.timed = TimedRadars(world, config, self.terrain_model)
        still = [k for k, r in enumerate(radars) if not is_timed(r)]
        self.timed.set_shadows([self.shadows[k] for k, r in enumerate(radars) if is_timed(r)])
        self._antennas, self._radii = self._antennas[still], self._radii[still]
        self._radar_data: list[_Candidate] = [
            ((float(a[0]), float(a[1]), float(a[2])), float(rho), self.shadows[k])
            for k, a, rho in zip(still, self._antennas, self._radii, strict=True)
        ]
        self._names = [radars[k].name for k in still]
        self._bounds_setup(np.asarray(world.bounds, dtype=float))
        lim = self.limits
        self._facets = [(float(cx), float(cy)) for cx, cy, _cz in lim.rows]
        self._stretch_tan = lim.tan_eff / math.cos(math.pi / len(lim.rhs))
        self._reset_rows()

    def _reset_rows(self) -> None:
        """Forget the radar candidate cache and the disturbance estimate the rows are written on."""
        self._cache_pos: tuple[float, float, float] | None = None
        self._cache_reach = -1.0
        self._cache: list[_Candidate] = []
        self._d = (0.0, 0.0, 0.0)
        self._d_norm = 0.0

    def _bounds_setup(self, bounds: np.ndarray) -> None:
        lim, bm = self.limits, self.config.bounds_margin
        rxy = lim.tan_eff * (lim.v3_max + lim.g) / math.cos(math.pi / len(lim.rhs))
        # (axis, sign, offset, support): h = sign * p[axis] - offset, G = sign * e_axis, and the least value
        # of G . v over the limit polytope.
        self._walls = [
            (0, 1.0, float(bounds[0, 0] + bm), -rxy),
            (0, -1.0, float(-bounds[0, 1] + bm), -rxy),
            (1, 1.0, float(bounds[1, 0] + bm), -rxy),
            (1, -1.0, float(-bounds[1, 1] + bm), -rxy),
            (2, 1.0, float(bounds[2, 0] + bm), lim.v3_min),
            (2, -1.0, float(-bounds[2, 1] + bm), -lim.v3_max),
        ]
        self._box = tuple(sign * offset for _axis, sign, offset, _support in self._walls)
        # A wall row holds for every admissible v once the wall is this far (m): h >= (k1+k2) speed / (k1 k2)
        # + (robust + the largest |support|) / (k1 k2); one test then skips all six.
        kprod = self.k1 * self.k2
        self._wall_slope = (self.k1 + self.k2) / kprod
        self._wall_offset = (self.robust + max(-w[3] for w in self._walls)) / kprod

    def lookahead(self, speed: float, d_norm: float = 0.0) -> float:
        """Distance to a keep-out sphere beyond which its row cannot bind at ``speed`` (m/s), m.

        "auto": a sphere row ``n . v >= -(k1+k2) h' - k1 k2 h - c + robust - n . d_hat`` with
        ``h' >= -speed``, ``c >= 0`` holds for every admissible v (|v| <= the polytope's largest norm)
        once ``h`` exceeds ``((k1+k2) speed + robust + |d_hat| + max|v|) / (k1 k2)``, ``d_norm = |d_hat|``
        (m/s^2); returned with ln(2)/k (the smooth maximum's gap) and 1 m added. Otherwise the configured
        constant.
        """
        return self._look_slope * speed + self._look_offset + self._look_d * d_norm

    # ---- diagnostics --------------------------------------------------------------------------------

    def barrier_terms(self, pos: np.ndarray, vel: np.ndarray, t: float = 0.0) -> dict[str, Term]:
        """Evaluate every barrier at position ``pos`` (m) and velocity ``vel`` (m/s), for plots and tests.

        Keys: each radar's name (its sphere, smooth-maxed with its shadow where it has one), ``"terrain"``,
        ``"x_min"``, ``"x_max"``, ``"y_min"``, ``"y_max"``, ``"z_min"``, ``"z_max"``. Values: ``(h m, Gx, Gy,
        Gz, h' m/s, p'^T Hess(h) p' m/s^2)``, so that ``h'' = G . a + c`` for the acceleration a.
        Unlike :meth:`filter` this evaluates every radar, however far; a radar that appears or moves at
        time ``t`` (s): only once on, where it is then (:mod:`radarfly.control.cbf.threats`).
        """
        x, y, z = (float(c) for c in pos)
        vx, vy, vz = (float(c) for c in vel)
        out: dict[str, Term] = {
            name: self._radar_term(radar, x, y, z, vx, vy, vz)
            for name, radar in zip(self._names, self._radar_data, strict=True)
        }
        if self.timed:
            out.update(self.timed.terms(float(t), self._radar_term, x, y, z, vx, vy, vz))
        out["terrain"] = terrain_term(self.terrain_model, self.config.clearance, x, y, z, vx, vy, vz)
        for (axis, sign, offset, _support), name in zip(self._walls, _WALL_NAMES, strict=True):
            grad = [0.0, 0.0, 0.0]
            grad[axis] = sign
            out[name] = (sign * (x, y, z)[axis] - offset, *grad, sign * (vx, vy, vz)[axis], 0.0)  # type: ignore[assignment]
        return out

    def constraint_rows(
        self, pos: np.ndarray, vel: np.ndarray, t: float = 0.0
    ) -> tuple[np.ndarray, np.ndarray, tuple[int, int]]:
        """Return the rows :meth:`filter` uses at (``pos`` m, ``vel`` m/s): ``G (n, 3) @ v >= lb (n,)``.

        Radar rows first, then the terrain row, then the bound and speed rows; the second value of the
        tuple returned is (number of radar rows, number of terrain rows). The limit polytope
        (:attr:`limits`) comes on top. With the disturbance observer the current estimate is folded into
        the bounds: ``lb = lb(v + d_hat) - G . d_hat``. ``t`` (s): the time of the radars that appear or
        move.
        """
        x, y, z = (float(c) for c in pos)
        vx, vy, vz = (float(c) for c in vel)
        rows, groups, _ = self._rows(x, y, z, vx, vy, vz, float(t))
        data = np.array(rows, dtype=float).reshape(-1, 4)
        return data[:, :3].copy(), data[:, 3].copy(), groups

    # ---- rows ---------------------------------------------------------------------------------------

    def _rows(
        self, x: float, y: float, z: float, vx: float, vy: float, vz: float, t: float = 0.0
    ) -> tuple[list[float], tuple[int, int], float]:
        """Collect the rows that can bind, flat ``[Gx, Gy, Gz, lb, ...]``: radars, terrain, then bounds/speed.

        Returns the rows, (number of radar rows, number of terrain rows) and the least barrier value (m).
        ``t`` (s) places the radars that appear or move (every one on at ``t`` is evaluated; its row is
        kept when some admissible v can violate it, as for the others).
        """
        rows: list[float] = []
        speed = math.sqrt(vx * vx + vy * vy + vz * vz)
        min_radar = self._radar_rows(rows, x, y, z, vx, vy, vz, self.lookahead(speed, self._d_norm))
        if self.timed:
            for _name, term in self.timed.terms(t, self._radar_term, x, y, z, vx, vy, vz):
                self._append(rows, term)
                min_radar = min(min_radar, term[0])
        n_radar = len(rows) // 4
        min_terrain = self._terrain_row(rows, x, y, z, vx, vy, vz)
        n_terrain = len(rows) // 4 - n_radar
        min_wall = self._bound_rows(rows, x, y, z, vx, vy, vz, speed)
        return rows, (n_radar, n_terrain), min(min_radar, min_terrain, min_wall)

    def _support(self, gx: float, gy: float, gz: float) -> float:
        """Return a lower bound on ``min over the limit polytope of G . v``, m/s^2."""
        lim = self.limits
        sxy = math.sqrt(gx * gx + gy * gy) * self._stretch_tan
        lo, hi = lim.v3_min, lim.v3_max
        return min(gz * lo - sxy * (lo + lim.g), gz * hi - sxy * (hi + lim.g))

    def _append(self, rows: list[float], term: Term) -> None:
        """Append the exponential-CBF row of ``term`` if it can bind (else it holds for any admissible v).

        ``G . v >= -(k1 + k2) h' - k1 k2 h - c + robust |G|`` ensures ``h'' + (k1 + k2) h' + k1 k2 h >= 0``
        for ``h'' = G . (v + e) + c`` and every acceleration error ``|e| <= robust``.
        """
        h, gx, gy, gz, hd, c = term
        norm = math.sqrt(gx * gx + gy * gy + gz * gz)
        d0, d1, d2 = self._d
        lb = -(self.k1 + self.k2) * hd - self.k1 * self.k2 * h - c + self.robust * norm
        lb -= gx * d0 + gy * d1 + gz * d2  # the row on v + d_hat (d_hat = 0 without the observer)
        if lb > self._support(gx, gy, gz):
            rows += (gx, gy, gz, lb)

    def _radar_term(
        self, radar: _Candidate, x: float, y: float, z: float, vx: float, vy: float, vz: float
    ) -> Term:
        """Evaluate a radar's barrier: its sphere, or smooth-max(sphere, shadow) when it has a shadow."""
        sphere = sphere_term(radar[0], radar[1], x, y, z, vx, vy, vz)
        surface = radar[2]
        if surface is None:
            return sphere
        depth, k = self.config.shadow_margin, self.config.smooth_max_sharpness
        if sphere[0] - (surface.upper_bound(x, y) - z - depth - surface.error) > 30.0 / k:
            # The shadow's softmax weight is below e^-30: the smooth maximum is h_sphere - ln(2)/k (to 1e-13).
            return (sphere[0] - _LN2 / k, *sphere[1:])  # type: ignore[return-value]
        return smooth_max(sphere, shadow_term(surface, depth, x, y, z, vx, vy, vz), k)

    def _radar_rows(
        self, rows: list[float], x: float, y: float, z: float, vx: float, vy: float, vz: float, reach: float
    ) -> float:
        """Append the rows of radars within ``reach`` (m) of their sphere that can bind; return min h (m).

        The same barrier, row and test as :meth:`_radar_term` and :meth:`_append`, unrolled: this loop is the
        filter's hot path.
        """
        ksum, kprod, robust = self.k1 + self.k2, self.k1 * self.k2, self.robust
        d0, d1, d2 = self._d
        lim, stretch = self.limits, self._stretch_tan
        lo, hi, lift_lo, lift_hi = lim.v3_min, lim.v3_max, lim.v3_min + lim.g, lim.v3_max + lim.g
        vv = vx * vx + vy * vy + vz * vz
        min_h = math.inf
        for radar in self._candidates(x, y, z, reach):
            (ax, ay, az), rho, surface = radar
            dx, dy, dz = x - ax, y - ay, z - az
            r2 = dx * dx + dy * dy + dz * dz
            if r2 >= (rho + reach) * (rho + reach):
                continue
            if surface is None:  # sphere_term, inlined (tests/test_cbf.py checks they agree)
                r = math.sqrt(r2) if r2 > 1e-18 else 1e-9
                inv = 1.0 / r
                gx, gy, gz = dx * inv, dy * inv, dz * inv
                hd = gx * vx + gy * vy + gz * vz
                h, c, norm = r - rho, (vv - hd * hd) * inv, 1.0
            else:
                h, gx, gy, gz, hd, c = self._radar_term(radar, x, y, z, vx, vy, vz)
                norm = math.sqrt(gx * gx + gy * gy + gz * gz)
            if h < min_h:
                min_h = h
            lb = -ksum * hd - kprod * h - c + robust * norm - (gx * d0 + gy * d1 + gz * d2)
            sxy = math.sqrt(gx * gx + gy * gy) * stretch
            if lb > gz * lo - sxy * lift_lo or lb > gz * hi - sxy * lift_hi:
                rows += (gx, gy, gz, lb)
        return min_h

    def _candidates(self, x: float, y: float, z: float, reach: float) -> list[_Candidate]:
        """Radars whose keep-out sphere may be within ``reach`` m: (antenna, rho, shadow surface) each.

        Rebuilt (one numpy pass over all radars) after ``refresh_distance`` m of flight or when ``reach``
        grows; between rebuilds it holds every radar with ``h < reach`` because h is 1-Lipschitz in p.
        """
        cached = self._cache_pos
        step = self.config.refresh_distance
        if cached is not None and reach <= self._cache_reach:
            dx, dy, dz = x - cached[0], y - cached[1], z - cached[2]
            if dx * dx + dy * dy + dz * dz <= step * step:
                return self._cache
        self._cache_reach = max(reach, self._max_lookahead)
        self._cache_pos = (x, y, z)
        if len(self._radii) == 0:
            return self._cache
        d = self._antennas - np.array([x, y, z])
        h = np.sqrt(np.einsum("ij,ij->i", d, d)) - self._radii
        self._cache = [self._radar_data[i] for i in np.flatnonzero(h < self._cache_reach + step).tolist()]
        return self._cache

    def _terrain_row(
        self, rows: list[float], x: float, y: float, z: float, vx: float, vy: float, vz: float
    ) -> float:
        """Append the terrain row if it can bind; return the terrain barrier (m)."""
        term = terrain_term(self.terrain_model, self.config.clearance, x, y, z, vx, vy, vz)
        self._append(rows, term)
        return term[0]

    def _bound_rows(
        self, rows: list[float], x: float, y: float, z: float, vx: float, vy: float, vz: float, speed: float
    ) -> float:
        """Append the bound (walls, floor, ceiling) and speed-limit rows that can bind; return min wall h (m).

        The speed limit is the relative-degree-1 barrier ``h_v = (speed_limit^2 - |p'|^2) / 2`` (m^2/s^2):
        ``-p' . v >= -speed_rate h_v + robust |p'|``.
        """
        ksum, kprod, robust = self.k1 + self.k2, self.k1 * self.k2, self.robust
        xlo, xhi, ylo, yhi, zlo, zhi = self._box
        min_h = min(x - xlo, xhi - x, y - ylo, yhi - y, z - zlo, zhi - z)
        if min_h >= self._wall_slope * speed + self._wall_offset + self._d_norm / kprod:
            return self._speed_row(rows, vx, vy, vz, speed, min_h)
        for axis, sign, offset, support in self._walls:
            if axis == 0:
                p, v = x, vx
            elif axis == 1:
                p, v = y, vy
            else:
                p, v = z, vz
            h = sign * p - offset
            lb = -ksum * sign * v - kprod * h + robust - sign * self._d[axis]
            if lb > support:
                if axis == 0:
                    rows += (sign, 0.0, 0.0, lb)
                elif axis == 1:
                    rows += (0.0, sign, 0.0, lb)
                else:
                    rows += (0.0, 0.0, sign, lb)
        return self._speed_row(rows, vx, vy, vz, speed, min_h)

    def _speed_row(
        self, rows: list[float], vx: float, vy: float, vz: float, speed: float, min_h: float
    ) -> float:
        """Append the speed-limit row if it can bind; pass ``min_h`` through."""
        cfg = self.config
        d0, d1, d2 = self._d
        lb = -0.5 * cfg.speed_rate * (cfg.speed_limit * cfg.speed_limit - speed * speed) + self.robust * speed
        lb += vx * d0 + vy * d1 + vz * d2  # G = -p': the row on v + d_hat
        if speed > 0.0 and lb > self._support(-vx, -vy, -vz):
            rows += (-vx, -vy, -vz, lb)
        return min_h

    def _satisfied(self, rows: list[float], a0: float, a1: float, a2: float) -> bool:
        """Whether v = (a0, a1, a2) satisfies every row (to ``TOL``)."""
        for k in range(0, len(rows), 4):
            if rows[k] * a0 + rows[k + 1] * a1 + rows[k + 2] * a2 < rows[k + 3] - TOL:
                return False
        return True

    def _in_limits(self, a0: float, a1: float, a2: float) -> bool:
        """Whether v = (a0, a1, a2) lies in the limit polytope."""
        lim = self.limits
        if not lim.v3_min <= a2 <= lim.v3_max:
            return False
        apothem = lim.tan_eff * (a2 + lim.g)
        if a0 * a0 + a1 * a1 <= apothem * apothem:
            return True
        return all(cx * a0 + cy * a1 <= apothem for cx, cy in self._facets)


__all__ = ["TOL", "BarrierRows"]
