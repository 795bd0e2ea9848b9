"""The CBF safety filter on the outer loop's desired acceleration (paper section 5.2).

After feedback linearisation the translational dynamics are ``p'' = v + d`` (section 3.3; v the desired
acceleration, d what the loop does not model). The paper's filter (section 5.2) minimally adjusts the
nominal command so that a control barrier function condition holds; here that is the QP

    minimise  |v - v_nom|^2   subject to   G_i . v >= lb_i  (every barrier i),   v in the limit polytope,

solved with DAQP. Each barrier ``h_i(p)`` has relative degree 2, so its row is an **exponential CBF**
(Nguyen & Sreenath 2016; the high-order CBF of Xiao & Belta with linear class-K functions):
``h'' + (k1 + k2) h' + k1 k2 h >= 0`` with ``h'' = G . (v + e) + p'^T Hess(h) p'``; the gains default to a
critical-damping double pole, ``k1 = k2 = rate``. The filtered trajectory of the *real* loop differs from
the double integrator by an acceleration error e (attitude-loop lag, motor limits, wind): the rows require
the condition for every ``|e| <= accel_error_bound``, a margin measured on the full cascade (docs/cbf.md).

Barriers (:mod:`radarfly.control.cbf.barriers`):

* per radar, the distance outside its coverage sphere grown by ``margin``; with terrain masking, combined by
  a conservative smooth maximum with the radar's *shadow* barrier (depth below its masking ray), so flying
  in a terrain shadow inside the range is allowed and the visible part never is;
* the terrain, height above ``terrain.height`` minus ``clearance``;
* the world's bounds (floor, ceiling, walls), and a speed limit (a relative-degree-1 barrier);
* and the acceleration limits from the tilt and thrust bounds, as hard polytope rows.

Exact fast path: a row that no admissible v can violate is dropped (radars beyond the look-ahead are not
even evaluated); with no row left, or when v_nom satisfies every row and the limits, v_nom is returned
unchanged, bitwise. Infeasible QP: one slack per group of rows, heavily weighted - the bound/speed rows
soften first, then the radar rows, the terrain last; the limits stay hard. Every such step is counted and
its slacks logged; the filter never raises during flight. See docs/cbf.md.

Radars that appear or move are held apart, in :class:`~radarfly.control.cbf.threats.TimedRadars`
(time-varying barriers, written at the filter's time ``t``); a world of still radars on from take-off has
none.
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
from radarfly.control.cbf.qp import FilterQP
from radarfly.control.cbf.threats import TimedRadars
from radarfly.vehicle import VehicleParams
from radarfly.world.threats import is_timed

_WALL_NAMES = ("x_min", "x_max", "y_min", "y_max", "z_min", "z_max")
#: A radar as the filter holds it: (antenna position m, keep-out radius rho m, shadow surface or None).
_Candidate = tuple[tuple[float, float, float], float, GridSurface | None]
_LN2 = math.log(2.0)
#: Feasibility tolerance when testing v_nom against the rows (m/s^2): v_nom passes through bitwise.
TOL = 1e-9


class SafetyFilter:
    """Exponential-CBF safety filter on the desired acceleration v (paper section 5.2).

    Build with :meth:`from_config`; call :meth:`filter` once per outer-loop step. The filter holds the
    barriers of ``world`` for the vehicle ``params`` under ``config`` and writes their rows at each state
    (:meth:`barrier_terms`, :meth:`constraint_rows`); the QP is :attr:`qp`
    (:class:`~radarfly.control.cbf.qp.FilterQP`); the disturbance observer, the fast paths, the counters
    and the fallback complete it.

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
    qp : FilterQP
        The QP's preallocated DAQP data and its solves.
    """

    _d: tuple[float, float, float]
    """The observer's disturbance estimate the rows are written on, m/s^2."""
    _d_norm: float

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
        self._observe = config.disturbance_observer
        weights = (config.radar_slack_weight, config.terrain_slack_weight, config.bounds_slack_weight)
        self.qp = FilterQP(self.limits, weights)
        self.reset()

    # ---- construction -------------------------------------------------------------------------------

    @classmethod
    def from_config(cls, world: Any, params: VehicleParams, cfg: dict[str, Any] | None) -> SafetyFilter:
        """Build from the ``[controller.cbf]`` table plus the mission's ``margin`` and ``clearance``.

        Raises
        ------
        ScenarioError
            On an unknown key or a bad value (field ``controller.cbf.<key>``).
        """
        return cls(world, params, CBFConfig.from_dict(cfg))

    def reset(self) -> None:
        """Forget the radar candidate cache, the disturbance estimate and the counters."""
        self._reset_rows()
        self.steps = 0
        self.active_steps = 0
        self.infeasible_steps = 0
        self.slack_steps = 0
        self.max_slack = 0.0
        self.max_radar_slack = 0.0
        self._obs_prev: tuple[float, float, float, float] | None = None
        self._v_out: tuple[float, float, float] | None = None

    @property
    def disturbance_estimate(self) -> tuple[float, float, float]:
        """The observer's matched-disturbance estimate d_hat, inertial frame, m/s^2 (zeros when off)."""
        return self._d

    def _update_observer(self, t: float, vx: float, vy: float, vz: float) -> None:
        """``d_hat <- d_hat + w ((vel - vel_prev) / dt - v_prev - d_hat)``, ``w = dt / (tau + dt)``.

        The measured acceleration over the last period minus the filtered v commanded then is what the
        loop does not model (mass and thrust mismatch, drag, wind, attitude lag), low-passed with
        ``observer_tau`` and clipped to ``observer_bound``. A time step that is not in (0, 0.5] s (a new
        flight, isolated calls) or a non-finite value leaves the estimate unchanged.
        """
        prev, self._obs_prev = self._obs_prev, (t, vx, vy, vz)
        v_out = self._v_out
        if prev is None or v_out is None:
            return
        dt = t - prev[0]
        if not 0.0 < dt <= 0.5:
            return
        w, d0, d1, d2 = dt / (self.config.observer_tau + dt), *self._d
        inv = 1.0 / dt
        d0 += w * ((vx - prev[1]) * inv - v_out[0] - d0)
        d1 += w * ((vy - prev[2]) * inv - v_out[1] - d1)
        d2 += w * ((vz - prev[3]) * inv - v_out[2] - d2)
        norm = math.sqrt(d0 * d0 + d1 * d1 + d2 * d2)
        if not math.isfinite(norm):
            return
        if norm > self._d_max:
            scale = self._d_max / norm
            d0, d1, d2, norm = d0 * scale, d1 * scale, d2 * scale, self._d_max
        self._d = (d0, d1, d2)
        self._d_norm = norm

    @property
    def stats(self) -> dict[str, float]:
        """Counters since :meth:`reset`: steps, active/slack/infeasible steps, largest slack (m/s^2)."""
        return {
            "steps": self.steps,
            "active_steps": self.active_steps,
            "slack_steps": self.slack_steps,
            "infeasible_steps": self.infeasible_steps,
            "max_slack": self.max_slack,
            "max_radar_slack": self.max_radar_slack,
            "active_fraction": self.active_steps / self.steps if self.steps else 0.0,
        }

    # ---- the filter ---------------------------------------------------------------------------------

    def filter(
        self, t: float, pos: np.ndarray, vel: np.ndarray, v_nom: np.ndarray
    ) -> tuple[np.ndarray, dict[str, Any]]:
        """Return the safe desired acceleration nearest ``v_nom``.

        Parameters
        ----------
        t
            Time, s: places the radars that appear or move (issue 13; :mod:`radarfly.control.cbf.threats`)
            and steps the disturbance observer.
        pos, vel
            Measured position (m) and velocity (m/s), inertial frame, (3,).
        v_nom
            The outer loop's desired acceleration, m/s^2, (3,).

        Returns
        -------
        v, info
            The filtered acceleration (3,) m/s^2 (``v_nom`` itself, bitwise, when no row binds) and
            ``{"active", "slack" (m/s^2), "infeasible", "n_rows", "min_barrier" (m), "n_radars",
            "fast_path", "exitflag"}``: ``n_rows`` barrier rows and ``n_radars`` radar rows were in the QP,
            ``fast_path`` means no barrier could bind, ``min_barrier`` is the least barrier value evaluated.
        """
        self.steps += 1
        vn = v_nom if type(v_nom) is np.ndarray and v_nom.dtype == np.float64 else np.asarray(v_nom, float)
        if not self.config.enabled:
            return vn, _info(False, 0.0, False, 0, math.inf, 0, True, 0)
        x, y, z = pos.tolist() if type(pos) is np.ndarray else (float(c) for c in pos)
        vx, vy, vz = vel.tolist() if type(vel) is np.ndarray else (float(c) for c in vel)
        if self._observe:
            self._update_observer(t, vx, vy, vz)
            out, info = self._filter(vn, x, y, z, vx, vy, vz, t)
            o0, o1, o2 = out.tolist()
            self._v_out = (o0, o1, o2)
            return out, info
        return self._filter(vn, x, y, z, vx, vy, vz, t)

    def _filter(
        self, vn: np.ndarray, x: float, y: float, z: float, vx: float, vy: float, vz: float, t: float = 0.0
    ) -> tuple[np.ndarray, dict[str, Any]]:
        """:meth:`filter` once the arguments are floats (and the observer updated)."""
        a0, a1, a2 = vn.tolist()
        if not math.isfinite(x + y + z + vx + vy + vz + a0 + a1 + a2):
            return self._fallback(vn, math.nan, 0, 0)
        rows, groups, min_barrier = self._rows(x, y, z, vx, vy, vz, t)
        if not rows:
            return vn, _info(False, 0.0, False, 0, min_barrier, 0, True, 0)
        if self._satisfied(rows, a0, a1, a2) and self._in_limits(a0, a1, a2):
            return vn, _info(False, 0.0, False, len(rows) // 4, min_barrier, groups[0], False, 0)
        return self._solve(vn, rows, groups, min_barrier)

    # ---- the QP -------------------------------------------------------------------------------------

    def _solve(
        self, vn: np.ndarray, rows: list[float], groups: tuple[int, int], min_barrier: float
    ) -> tuple[np.ndarray, dict[str, Any]]:
        """DAQP on the hard rows; on infeasibility the slack QP; on failure the clipped v_nom.

        The objective's target is v_nom clipped into the limit polytope (the inversion would cut it there
        anyway): a wound-up v_nom of 1000 m/s^2 must not outweigh the slack penalties.
        """
        target = vn if self._in_limits(*vn.tolist()) else self.limits.clip(vn)
        n_rows = len(rows) // 4
        v, flag, slacks = self.qp.solve(target, rows, groups)
        if v is None:
            return self._fallback(target, min_barrier, n_rows, groups[0], flag)
        self.active_steps += 1
        if slacks is None:
            return v, _info(True, 0.0, False, n_rows, min_barrier, groups[0], False, flag)
        radar_slack, terrain_slack, bounds_slack = slacks
        slack = max(slacks)
        self.slack_steps += 1
        self.max_slack = max(self.max_slack, slack)
        self.max_radar_slack = max(self.max_radar_slack, radar_slack)
        info = _info(True, slack, True, n_rows, min_barrier, groups[0], False, flag)
        info.update(slack_radar=radar_slack, slack_terrain=terrain_slack, slack_bounds=bounds_slack)
        return v, info

    def _fallback(
        self, vn: np.ndarray, min_barrier: float, n_rows: int, n_radar: int, flag: int = -100
    ) -> tuple[np.ndarray, dict[str, Any]]:
        """Last resort (solver failure or non-finite input): v_nom clipped into the limit polytope."""
        self.infeasible_steps += 1
        self.active_steps += 1
        v = self.limits.clip(np.nan_to_num(vn, nan=0.0, posinf=0.0, neginf=0.0))
        return v, _info(True, math.inf, True, n_rows, min_barrier, n_radar, False, flag)

    # ---- the barrier rows ----------------------------------------------------------------------------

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


def _info(
    active: bool,
    slack: float,
    infeasible: bool,
    n_rows: int,
    min_barrier: float,
    n_radars: int,
    fast_path: bool,
    exitflag: int,
) -> dict[str, Any]:
    return {
        "active": active,
        "slack": slack,
        "infeasible": infeasible,
        "n_rows": n_rows,
        "min_barrier": min_barrier,
        "n_radars": n_radars,
        "fast_path": fast_path,
        "exitflag": exitflag,
    }


__all__ = ["TOL", "SafetyFilter"]
