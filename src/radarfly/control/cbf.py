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

Barriers (:mod:`radarfly.control.cbf_barriers`):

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
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from typing import Any

import daqp
import numpy as np

from radarfly.control.cbf_barriers import (
    AccelerationLimits,
    GridSurface,
    Term,
    shadow_surface,
    shadow_term,
    smooth_max,
    sphere_term,
    terrain_surface,
    terrain_term,
)
from radarfly.errors import ScenarioError
from radarfly.vehicle import VehicleParams

_INF = 1.0e30  # DAQP's "no bound"
_WALL_NAMES = ("x_min", "x_max", "y_min", "y_max", "z_min", "z_max")
#: A radar as the filter holds it: (antenna position m, keep-out radius rho m, shadow surface or None).
_Candidate = tuple[tuple[float, float, float], float, GridSurface | None]
_LN2 = math.log(2.0)
#: Feasibility tolerance when testing v_nom against the rows (m/s^2): v_nom passes through bitwise.
_TOL = 1e-9


@dataclass(frozen=True)
class CBFConfig:
    """Settings of the safety filter: the scenario's ``[controller.cbf]`` table plus the mission's margins."""

    enabled: bool = True
    """Filter on (False: :meth:`SafetyFilter.filter` returns v_nom untouched)."""
    margin: float = 10.0
    """Distance kept outside every radar's coverage sphere, m (the mission's ``margin``)."""
    clearance: float = 10.0
    """Minimum height above the terrain, m (the mission's ``clearance``)."""
    rate: float = 1.0
    """Critical-damping pole of the exponential CBF, 1/s: k1 = k2 = rate unless k1, k2 are given."""
    k1: float | None = None
    """Class-K gain of the first order, 1/s (alpha1(h) = k1 h); None: ``rate``."""
    k2: float | None = None
    """Class-K gain of the second order, 1/s; None: ``rate``."""
    accel_error_bound: float = 1.5
    """Robustness term: bound on |flown acceleration - filtered v| the rows tolerate, m/s^2 (measured)."""
    tilt_max_deg: float = 35.0
    """Largest tilt the filter may ask for, deg."""
    thrust_max_fraction: float = 0.9
    """Fraction of U1_max (all motors at omega_max) the filter may ask for (headroom for the moments)."""
    thrust_accel_min: float | None = None
    """Smallest specific thrust v3 + g the filter may ask for, m/s^2; None: max(U1_min/m, 0.25 g)."""
    tilt_facets: int = 8
    """Planes approximating the tilt cone (inscribed polygon)."""
    lookahead: float | str = "auto"
    """Radars whose keep-out sphere is farther than this enter no QP, m; "auto": the distance beyond which
    no admissible acceleration can violate the radar's row at the current speed (exact)."""
    refresh_distance: float = 20.0
    """Distance flown before the radar candidate list is rebuilt, m."""
    speed_max: float = 20.0
    """Speed used to size the candidate lists and shadow tables, m/s (faster flight rebuilds them)."""
    terrain_masking: bool = True
    """Credit terrain shadows: a radar only needs avoiding where it has line of sight."""
    shadow_margin: float = 5.0
    """Depth kept below a radar's masking ray when inside its sphere, m."""
    smooth_max_sharpness: float = 1.0
    """k of the log-sum-exp maximum of sphere and shadow barriers, 1/m (error <= ln 2 / k, conservative)."""
    shadow_grid_step: float = 2.0
    """Node spacing of the grids the masking-ray heights are resampled on, m."""
    bounds_margin: float = 0.0
    """Distance kept inside the world bounds (walls, floor, ceiling), m."""
    speed_limit: float = 15.0
    """Largest speed the filter lets the vehicle reach, m/s (keeps sliding along a barrier bounded)."""
    speed_rate: float = 5.0
    """Class-K gain of the speed-limit row (relative degree 1), 1/s."""
    terrain_slack_weight: float = 1.0e9
    """Weight of the squared slack on the terrain rows when the QP is infeasible (the heaviest: they soften
    last), per (m/s^2)^2; the objective |v - v_nom|^2 is at most ~2500 (m/s^2)^2 (v_nom is first clipped
    into the limit polytope), so these weights make the relaxation practically lexicographic."""
    radar_slack_weight: float = 1.0e6
    """Weight of the squared slack on the radar rows (soften before the terrain)."""
    bounds_slack_weight: float = 1.0e3
    """Weight of the squared slack on the bound and speed rows (soften first: never being detected outranks
    staying inside the flight volume)."""
    disturbance_observer: bool = True
    """Write every row on the acceleration the vehicle will fly, ``v + d_hat``, with ``d_hat`` the matched
    disturbance estimated from the measured velocity (False: on v itself, the paper's filter)."""
    observer_tau: float = 1.0
    """Time constant of the observer's low-pass filter, s."""
    observer_bound: float = 4.9
    """Largest |d_hat| the observer reports, m/s^2 (0.5 g, the IT-ASMC's design bound)."""

    @classmethod
    def from_dict(cls, cfg: dict[str, Any] | None) -> CBFConfig:
        """Validate a ``[controller.cbf]`` table; :class:`ScenarioError` names ``controller.cbf.<key>``."""
        cfg = dict(cfg or {})
        known = {f.name for f in fields(cls)}
        for key in cfg:
            if key not in known:
                raise ScenarioError(f"controller.cbf.{key}", f"unknown key; expected one of {sorted(known)}")
        out = {key: _check(key, value) for key, value in cfg.items()}
        return cls(**out)

    @property
    def gains(self) -> tuple[float, float]:
        """(k1, k2), 1/s."""
        return (self.k1 if self.k1 is not None else self.rate, self.k2 if self.k2 is not None else self.rate)


# key -> (kind, lower bound, lower inclusive, upper bound)
_RULES: dict[str, tuple[str, float, bool, float]] = {
    "margin": ("float", 0.0, True, 1e5),
    "clearance": ("float", 0.0, True, 1e5),
    "rate": ("float", 0.0, False, 100.0),
    "k1": ("float", 0.0, False, 100.0),
    "k2": ("float", 0.0, False, 100.0),
    "accel_error_bound": ("float", 0.0, True, 50.0),
    "tilt_max_deg": ("float", 0.0, False, 80.0),
    "thrust_max_fraction": ("float", 0.0, False, 1.0),
    "thrust_accel_min": ("float", 0.0, False, 100.0),
    "tilt_facets": ("int", 4, True, 64),
    "refresh_distance": ("float", 0.0, False, 1e5),
    "speed_max": ("float", 0.0, False, 500.0),
    "shadow_margin": ("float", 0.0, True, 1e4),
    "smooth_max_sharpness": ("float", 0.0, False, 100.0),
    "shadow_grid_step": ("float", 0.0, False, 100.0),
    "bounds_margin": ("float", 0.0, True, 1e4),
    "speed_limit": ("float", 0.0, False, 500.0),
    "speed_rate": ("float", 0.0, False, 100.0),
    "terrain_slack_weight": ("float", 0.0, False, 1e12),
    "radar_slack_weight": ("float", 0.0, False, 1e12),
    "bounds_slack_weight": ("float", 0.0, False, 1e12),
    "observer_tau": ("float", 0.0, False, 1e4),
    "observer_bound": ("float", 0.0, True, 100.0),
}


def _check(key: str, value: Any) -> Any:
    """One validated config value (ScenarioError naming ``controller.cbf.<key>`` otherwise)."""
    field = f"controller.cbf.{key}"
    if key in ("enabled", "terrain_masking", "disturbance_observer"):
        if not isinstance(value, bool):
            raise ScenarioError(field, f"must be true or false, got {value!r}")
        return value
    if key == "lookahead" and value == "auto":
        return value
    kind, lo, lo_incl, hi = _RULES.get(key, ("float", 0.0, False, 1e5))
    if isinstance(value, bool) or not isinstance(value, int | float):
        expected = '"auto" or a number' if key == "lookahead" else "a number"
        raise ScenarioError(field, f"must be {expected}, got {value!r}")
    if kind == "int" and not isinstance(value, int):
        raise ScenarioError(field, f"must be an integer, got {value!r}")
    ok_lo = value >= lo if lo_incl else value > lo
    if not (math.isfinite(value) and ok_lo and value <= hi):
        bound = ">=" if lo_incl else ">"
        raise ScenarioError(field, f"must be a finite number {bound} {lo:g} and <= {hi:g}, got {value!r}")
    return int(value) if kind == "int" else float(value)


class SafetyFilter:
    """Exponential-CBF safety filter on the desired acceleration v (paper section 5.2).

    Build with :meth:`from_config`; call :meth:`filter` once per outer-loop step.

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
        self._observe = config.disturbance_observer
        #: |d_hat| at most this (the candidate cache is sized for it); the row tests that skip far barriers
        #: add the current |d_hat| to the robust term, so they stay exact
        self._d_max = config.observer_bound if self._observe else 0.0
        self.limits = _limits(params, config)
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
            self.shadows = [
                shadow_surface(r, world.terrain, world.bounds, float(d), cell=cell, floor=floor)
                for r, d in zip(radars, reach, strict=True)
            ]
        self._radar_data: list[_Candidate] = [
            ((float(a[0]), float(a[1]), float(a[2])), float(rho), surface)
            for a, rho, surface in zip(self._antennas, self._radii, self.shadows, strict=True)
        ]
        self._names = [r.name for r in radars]
        self._bounds_setup(np.asarray(world.bounds, dtype=float))
        self._qp_setup()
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

    def _qp_setup(self) -> None:
        """Preallocate the QP data: the limit rows come first, so a step only writes its barrier rows."""
        lim = self.limits
        self._h_eye = np.eye(3)
        self._facets = [(float(cx), float(cy)) for cx, cy, _cz in lim.rows]
        self._stretch_tan = lim.tan_eff / math.cos(math.pi / len(lim.rhs))
        self._grow(64)

    def _grow(self, n_rows: int) -> None:
        """(Re)allocate the QP buffers for up to ``n_rows`` barrier rows.

        Layout (DAQP's): ``upper``/``lower`` start with the simple bounds on (v1, v2, v3); the rows of ``A``
        are the limit facets (``A v <= rhs``), then the barrier rows (``G v >= lb``).
        """
        lim = self.limits
        n_lim = len(lim.rhs)
        self._capacity = n_rows
        self._a = np.zeros((n_lim + n_rows, 3))
        self._a[:n_lim] = lim.rows
        self._upper = np.full(3 + n_lim + n_rows, _INF)
        self._upper[2] = lim.v3_max
        self._upper[3 : 3 + n_lim] = lim.rhs
        self._lower = np.full(3 + n_lim + n_rows, -_INF)
        self._lower[2] = lim.v3_min
        self._sense = np.zeros(3 + n_lim + n_rows + 3, dtype=np.int32)

    def reset(self) -> None:
        """Forget the radar candidate cache and the counters."""
        self._cache_pos: tuple[float, float, float] | None = None
        self._cache_reach = -1.0
        self._cache: list[_Candidate] = []
        self.steps = 0
        self.active_steps = 0
        self.infeasible_steps = 0
        self.slack_steps = 0
        self.max_slack = 0.0
        self.max_radar_slack = 0.0
        self._d = (0.0, 0.0, 0.0)
        self._d_norm = 0.0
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

    def barrier_terms(self, pos: np.ndarray, vel: np.ndarray) -> dict[str, Term]:
        """Evaluate every barrier at position ``pos`` (m) and velocity ``vel`` (m/s), for plots and tests.

        Keys: each radar's name (its sphere, smooth-maxed with its shadow where it has one), ``"terrain"``,
        ``"x_min"``, ``"x_max"``, ``"y_min"``, ``"y_max"``, ``"z_min"``, ``"z_max"``. Values: ``(h m, Gx, Gy,
        Gz, h' m/s, p'^T Hess(h) p' m/s^2)``, so that ``h'' = G . a + c`` for the acceleration a.
        Unlike :meth:`filter` this evaluates every radar, however far.
        """
        x, y, z = (float(c) for c in pos)
        vx, vy, vz = (float(c) for c in vel)
        out: dict[str, Term] = {
            name: self._radar_term(radar, x, y, z, vx, vy, vz)
            for name, radar in zip(self._names, self._radar_data, strict=True)
        }
        out["terrain"] = terrain_term(self.terrain_model, self.config.clearance, x, y, z, vx, vy, vz)
        for (axis, sign, offset, _support), name in zip(self._walls, _WALL_NAMES, strict=True):
            grad = [0.0, 0.0, 0.0]
            grad[axis] = sign
            out[name] = (sign * (x, y, z)[axis] - offset, *grad, sign * (vx, vy, vz)[axis], 0.0)  # type: ignore[assignment]
        return out

    def constraint_rows(
        self, pos: np.ndarray, vel: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, tuple[int, int]]:
        """Return the rows :meth:`filter` uses at (``pos`` m, ``vel`` m/s): ``G (n, 3) @ v >= lb (n,)``.

        Radar rows first, then the terrain row, then the bound and speed rows; the second value of the
        tuple returned is (number of radar rows, number of terrain rows). The limit polytope
        (:attr:`limits`) comes on top. With the disturbance observer the current estimate is folded into
        the bounds: ``lb = lb(v + d_hat) - G . d_hat``.
        """
        x, y, z = (float(c) for c in pos)
        vx, vy, vz = (float(c) for c in vel)
        rows, groups, _ = self._rows(x, y, z, vx, vy, vz)
        data = np.array(rows, dtype=float).reshape(-1, 4)
        return data[:, :3].copy(), data[:, 3].copy(), groups

    # ---- the filter ---------------------------------------------------------------------------------

    def filter(
        self, t: float, pos: np.ndarray, vel: np.ndarray, v_nom: np.ndarray
    ) -> tuple[np.ndarray, dict[str, Any]]:
        """Return the safe desired acceleration nearest ``v_nom``.

        Parameters
        ----------
        t
            Time, s (diagnostics only).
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
            out, info = self._filter(vn, x, y, z, vx, vy, vz)
            o0, o1, o2 = out.tolist()
            self._v_out = (o0, o1, o2)
            return out, info
        return self._filter(vn, x, y, z, vx, vy, vz)

    def _filter(
        self, vn: np.ndarray, x: float, y: float, z: float, vx: float, vy: float, vz: float
    ) -> tuple[np.ndarray, dict[str, Any]]:
        """:meth:`filter` once the arguments are floats (and the observer updated)."""
        a0, a1, a2 = vn.tolist()
        if not math.isfinite(x + y + z + vx + vy + vz + a0 + a1 + a2):
            return self._fallback(vn, math.nan, 0, 0)
        rows, groups, min_barrier = self._rows(x, y, z, vx, vy, vz)
        if not rows:
            return vn, _info(False, 0.0, False, 0, min_barrier, 0, True, 0)
        if self._satisfied(rows, a0, a1, a2) and self._in_limits(a0, a1, a2):
            return vn, _info(False, 0.0, False, len(rows) // 4, min_barrier, groups[0], False, 0)
        return self._solve(vn, rows, groups, min_barrier)

    # ---- rows ---------------------------------------------------------------------------------------

    def _rows(
        self, x: float, y: float, z: float, vx: float, vy: float, vz: float
    ) -> tuple[list[float], tuple[int, int], float]:
        """Collect the rows that can bind, flat ``[Gx, Gy, Gz, lb, ...]``: radars, terrain, then bounds/speed.

        Returns the rows, (number of radar rows, number of terrain rows) and the least barrier value (m).
        """
        rows: list[float] = []
        speed = math.sqrt(vx * vx + vy * vy + vz * vz)
        min_radar = self._radar_rows(rows, x, y, z, vx, vy, vz, self.lookahead(speed, self._d_norm))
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
        """Whether v = (a0, a1, a2) satisfies every row (to ``_TOL``)."""
        for k in range(0, len(rows), 4):
            if rows[k] * a0 + rows[k + 1] * a1 + rows[k + 2] * a2 < rows[k + 3] - _TOL:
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

    # ---- the QP -------------------------------------------------------------------------------------

    def _qp_data(self, rows: list[float]) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Return (A, upper, lower, sense) for DAQP: views of the buffers with ``rows`` written in."""
        data = np.array(rows).reshape(-1, 4)
        n = len(data)
        if n > self._capacity:
            self._grow(2 * n)
        n_lim = len(self.limits.rhs)
        self._a[n_lim : n_lim + n] = data[:, :3]
        self._lower[3 + n_lim : 3 + n_lim + n] = data[:, 3]
        m = 3 + n_lim + n
        return self._a[: n_lim + n], self._upper[:m], self._lower[:m], self._sense[:m]

    def _solve(
        self, vn: np.ndarray, rows: list[float], groups: tuple[int, int], min_barrier: float
    ) -> tuple[np.ndarray, dict[str, Any]]:
        """DAQP on the hard rows; on infeasibility the slack QP; on failure the clipped v_nom.

        The objective's target is v_nom clipped into the limit polytope (the inversion would cut it there
        anyway): a wound-up v_nom of 1000 m/s^2 must not outweigh the slack penalties.
        """
        target = vn if self._in_limits(*vn.tolist()) else self.limits.clip(vn)
        a, upper, lower, sense = self._qp_data(rows)
        n_rows = len(rows) // 4
        try:
            v, _fval, flag, _ = daqp.solve(self._h_eye, -target, a, upper, lower, sense)
        except Exception:  # noqa: BLE001 - the solver must never bring the flight down
            flag = -100
        if flag > 0:
            self.active_steps += 1
            return v, _info(True, 0.0, False, n_rows, min_barrier, groups[0], False, int(flag))
        return self._solve_soft(target, a, upper, lower, n_rows, groups, min_barrier)

    def _solve_soft(
        self,
        target: np.ndarray,
        a: np.ndarray,
        upper: np.ndarray,
        lower: np.ndarray,
        n_rows: int,
        groups: tuple[int, int],
        min_barrier: float,
    ) -> tuple[np.ndarray, dict[str, Any]]:
        """Solve the QP with one slack >= 0 per group of rows: radar, terrain, bounds/speed (limits hard)."""
        cfg = self.config
        n_radar, n_terrain = groups
        first = len(self.limits.rhs)  # the barrier rows follow the limit facets
        soft = np.zeros((len(a), 6))
        soft[:, :3] = a
        soft[first : first + n_radar, 3] = 1.0
        soft[first + n_radar : first + n_radar + n_terrain, 4] = 1.0
        soft[first + n_radar + n_terrain :, 5] = 1.0
        weights = [cfg.radar_slack_weight, cfg.terrain_slack_weight, cfg.bounds_slack_weight]
        cost = np.diag([1.0, 1.0, 1.0, *weights])
        upper6 = np.concatenate((upper[:3], [_INF, _INF, _INF], upper[3:]))
        lower6 = np.concatenate((lower[:3], [0.0, 0.0, 0.0], lower[3:]))
        f = np.concatenate((-target, [0.0, 0.0, 0.0]))
        try:
            sense = np.zeros(len(upper6), dtype=np.int32)
            x, _fval, flag, _ = daqp.solve(cost, f, soft, upper6, lower6, sense)
        except Exception:  # noqa: BLE001 - the solver must never bring the flight down
            flag = -100
        if flag <= 0:
            return self._fallback(target, min_barrier, n_rows, n_radar, int(flag))
        radar_slack = float(x[3])
        slack = float(max(x[3], x[4], x[5]))
        self.active_steps += 1
        self.slack_steps += 1
        self.max_slack = max(self.max_slack, slack)
        self.max_radar_slack = max(self.max_radar_slack, radar_slack)
        info = _info(True, slack, True, n_rows, min_barrier, n_radar, False, int(flag))
        info.update(slack_radar=radar_slack, slack_terrain=float(x[4]), slack_bounds=float(x[5]))
        return x[:3].copy(), info

    def _fallback(
        self, vn: np.ndarray, min_barrier: float, n_rows: int, n_radar: int, flag: int = -100
    ) -> tuple[np.ndarray, dict[str, Any]]:
        """Last resort (solver failure or non-finite input): v_nom clipped into the limit polytope."""
        self.infeasible_steps += 1
        self.active_steps += 1
        v = self.limits.clip(np.nan_to_num(vn, nan=0.0, posinf=0.0, neginf=0.0))
        return v, _info(True, math.inf, True, n_rows, min_barrier, n_radar, False, flag)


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


def _limits(params: VehicleParams, cfg: CBFConfig) -> AccelerationLimits:
    """Build the acceleration polytope from the vehicle's thrust bounds and the configured tilt."""
    (u1_min, *_), (u1_max, *_) = params.input_bounds()
    g = params.g
    accel_min = cfg.thrust_accel_min
    if accel_min is None:
        accel_min = max(u1_min / params.mass, 0.25 * g)
    accel_max = cfg.thrust_max_fraction * u1_max / params.mass
    if accel_max * math.cos(math.radians(cfg.tilt_max_deg)) <= max(accel_min, g):
        raise ScenarioError(
            "controller.cbf.thrust_max_fraction",
            f"thrust_max_fraction x U1_max/m x cos(tilt_max) = "
            f"{accel_max * math.cos(math.radians(cfg.tilt_max_deg)):.2f} m/s^2 must exceed both g and "
            f"thrust_accel_min ({accel_min:.2f} m/s^2)",
        )
    return AccelerationLimits.build(
        tilt_max_deg=cfg.tilt_max_deg, accel_min=accel_min, accel_max=accel_max, g=g, n_facets=cfg.tilt_facets
    )
