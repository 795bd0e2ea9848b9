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
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from radarfly.control.cbf.config import CBFConfig
from radarfly.control.cbf.qp import FilterQP
from radarfly.control.cbf.rows import BarrierRows
from radarfly.vehicle import VehicleParams


class SafetyFilter(BarrierRows):
    """Exponential-CBF safety filter on the desired acceleration v (paper section 5.2).

    Build with :meth:`from_config`; call :meth:`filter` once per outer-loop step. The barriers and their
    rows are :class:`~radarfly.control.cbf.rows.BarrierRows`' (the base class), the QP is :attr:`qp`
    (:class:`~radarfly.control.cbf.qp.FilterQP`); this class adds the disturbance observer, the fast
    paths, the counters and the fallback.

    Parameters and the barrier attributes (``config``, ``limits``, ``terrain_model``, ``masking``,
    ``shadows``) are :class:`~radarfly.control.cbf.rows.BarrierRows`'.

    Attributes
    ----------
    qp : FilterQP
        The QP's preallocated DAQP data and its solves.
    """

    def __init__(self, world: Any, params: VehicleParams, config: CBFConfig) -> None:
        super().__init__(world, params, config)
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
