"""The CBF safety filter of B vehicles as one array step, equal to each vehicle's own filter.

:class:`~radarfly.control.cbf.SafetyFilter` is the specification: :class:`BatchSafetyFilter` is built from
B of them (each flight's own; their worlds, airframes and settings may differ) and writes every barrier row
of every vehicle as arrays with a leading batch axis -- the still radars' spheres and terrain shadows, the
radars that appear or move, the terrain, the walls and the speed limit, on ``v + d_hat`` with the
disturbance observer stepped as arrays -- with the same floating-point operations in the same order as the
single filter. A vehicle with no row that can bind, or whose ``v_nom`` satisfies its rows and the limits,
gets ``v_nom`` back bitwise with no QP, as in the single filter. The rows come from a compiled kernel
(:mod:`~radarfly.control.cbf.batch_kernel`, numba) when numba is installed, else from numpy arrays; both
solve a QP of one or two rows in closed form where its solution lies inside the limits. The
other QPs are solved one at a time by each vehicle's own filter (DAQP, the same data, slack relaxation and
fallback), so the outputs equal the single filter's (tests/test_batch_cbf.py asserts 1e-9 on both paths;
docs/decisions/0065).

Rows are ordered as the single filter orders them: still radars in the world's order, timed radars, the
terrain, the six walls, the speed limit. Radars are padded to the batch's largest count (padding is never a
row); the surfaces (terrain models, shadows) of all vehicles sit in one
:class:`~radarfly.control.cbf.bank.SurfaceBank`, each distinct surface once.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from radarfly.control.cbf import batch_kernel as kernel
from radarfly.control.cbf.bank import SurfaceBank
from radarfly.control.cbf.barriers import FlatSurface
from radarfly.control.cbf.filter import TOL, SafetyFilter

_LN2 = math.log(2.0)
#: A bound method of one vehicle's own :class:`SafetyFilter` that gives its (v, info).
_Step = Callable[..., tuple[np.ndarray, dict[str, Any]]]
_SIGNS = np.array([1.0, -1.0, 1.0, -1.0, 1.0, -1.0])
_AXES = (0, 0, 1, 1, 2, 2)
_WALL_G = np.zeros((6, 3))
_WALL_G[np.arange(6), _AXES] = _SIGNS


class BatchFilterOutput:
    """One batched filter step: the filtered accelerations and, per vehicle, what the single ``info`` holds.

    Attributes
    ----------
    v : numpy.ndarray
        (B, 3) filtered desired accelerations, m/s^2 (a row is ``v_nom``'s, bitwise, where no row binds).
    active, infeasible, fast_path : numpy.ndarray
        (B,) bool, the single filter's ``info`` keys of those names.
    slack, min_barrier : numpy.ndarray
        (B,) float, m/s^2 and m.
    n_rows, n_radars, exitflag : numpy.ndarray
        (B,) int.
    slack_radar, slack_terrain, slack_bounds : numpy.ndarray
        (B,) float, m/s^2: the relaxation's slacks per group (NaN where the QP needed none).
    errors : dict of int to Exception
        Vehicles whose filter raised (their ``v`` row is ``v_nom`` and their telemetry zeros).
    """

    def __init__(self, v_nom: np.ndarray) -> None:
        b = len(v_nom)
        self.v = v_nom.copy()
        self.active = np.zeros(b, dtype=bool)
        self.infeasible = np.zeros(b, dtype=bool)
        self.fast_path = np.ones(b, dtype=bool)
        self.slack = np.zeros(b)
        self.min_barrier = np.full(b, math.inf)
        self.n_rows = np.zeros(b, dtype=np.int64)
        self.n_radars = np.zeros(b, dtype=np.int64)
        self.exitflag = np.zeros(b, dtype=np.int64)
        self.slack_radar = np.full(b, math.nan)
        self.slack_terrain = np.full(b, math.nan)
        self.slack_bounds = np.full(b, math.nan)
        self.errors: dict[int, Exception] = {}

    def set_row(self, i: int, v: np.ndarray, info: dict[str, Any]) -> None:
        """Write vehicle ``i``'s result from a single filter's ``(v, info)``."""
        self.v[i] = v
        self.active[i], self.infeasible[i] = bool(info["active"]), bool(info["infeasible"])
        self.fast_path[i], self.slack[i] = bool(info["fast_path"]), float(info["slack"])
        self.min_barrier[i], self.n_rows[i] = float(info["min_barrier"]), int(info["n_rows"])
        self.n_radars[i], self.exitflag[i] = int(info["n_radars"]), int(info["exitflag"])
        if "slack_radar" in info:
            self.slack_radar[i] = float(info["slack_radar"])
            self.slack_terrain[i] = float(info["slack_terrain"])
            self.slack_bounds[i] = float(info["slack_bounds"])

    @property
    def cbf(self) -> np.ndarray:
        """(B, 3) columns (active, slack, infeasible), as the controllers hold their last filter step."""
        return np.column_stack([self.active, self.slack, self.infeasible]).astype(float)

    def info(self, i: int) -> dict[str, Any]:
        """Vehicle ``i``'s ``info`` dict, key for key the single filter's."""
        out: dict[str, Any] = {
            "active": bool(self.active[i]),
            "slack": float(self.slack[i]),
            "infeasible": bool(self.infeasible[i]),
            "n_rows": int(self.n_rows[i]),
            "min_barrier": float(self.min_barrier[i]),
            "n_radars": int(self.n_radars[i]),
            "fast_path": bool(self.fast_path[i]),
            "exitflag": int(self.exitflag[i]),
        }
        if not math.isnan(self.slack_radar[i]):
            out.update(
                slack_radar=float(self.slack_radar[i]),
                slack_terrain=float(self.slack_terrain[i]),
                slack_bounds=float(self.slack_bounds[i]),
            )
        return out


class BatchSafetyFilter:
    """B vehicles' :class:`SafetyFilter` stepped as arrays (``filter``), equal to each one's own ``filter``.

    Parameters
    ----------
    filters
        One entry per vehicle: its own filter (its state -- the observer's estimate, the counters -- is read
        from it), or None for a vehicle without one (``v_nom`` passes through).

    Notes
    -----
    The per-vehicle state lives in arrays while the batch flies; :meth:`sync` writes it back to the
    filters (:meth:`keep` does so for the vehicles it drops). A QP that goes to DAQP is the vehicle's own
    filter's and counts on the filter at once; the steps and the closed-form solves are added by
    :meth:`sync`.
    """

    def __init__(self, filters: Sequence[SafetyFilter | None], *, compiled: bool | None = None) -> None:
        if compiled and not kernel.AVAILABLE:
            raise ValueError("compiled=True needs numba (the 'fast' extra)")
        #: whether the rows come from the compiled kernel (numba) or the numpy path
        self.compiled = kernel.AVAILABLE if compiled is None else bool(compiled)
        self.filters = list(filters)
        b = len(self.filters)
        self.bank = SurfaceBank()
        flat = self.bank.add(FlatSurface(0.0))  # what a vehicle without a filter stands on
        real = [f for f in self.filters if f is not None]
        n_still = max((len(f._radar_data) for f in real), default=0)
        n_timed = max((len(f.timed.entries) for f in real), default=0)
        n_facets = max((len(f._facets) for f in real), default=1)
        self.has = np.array([f is not None for f in self.filters], dtype=bool)
        self.on = np.array([f is not None and f.config.enabled for f in self.filters], dtype=bool)
        self.observe = np.array([f is not None and bool(f._observe) for f in self.filters], dtype=bool)
        scalars = [_scalars(f) for f in self.filters]
        cols = np.array(scalars, dtype=float).reshape(b, len(_SCALARS))
        (
            self.k1, self.k2, self.robust, self.d_max, self.look_slope, self.look_offset, self.look_d,
            self.wall_slope, self.wall_offset, self.clearance, self.shadow_margin, self.sharpness,
            self.speed_rate, self.speed_limit, self.observer_tau, self.v3_min, self.v3_max, self.g,
            self.tan_eff, self.stretch,
        ) = (cols[:, k].copy() for k in range(len(_SCALARS)))  # fmt: skip
        self.ksum, self.kprod = self.k1 + self.k2, self.k1 * self.k2
        self.lift_lo, self.lift_hi = self.v3_min + self.g, self.v3_max + self.g
        self.box = np.zeros((b, 6))
        self.wall_offsets = np.zeros((b, 6))
        self.wall_support = np.zeros((b, 6))
        self.facets = np.zeros((b, n_facets, 2))
        self.terrain = np.full(b, flat, dtype=np.int64)
        # still radars (B, R): antenna, keep-out radius, shadow surface index (-1: none), valid
        self.ant = np.zeros((b, n_still, 3))
        self.rho = np.zeros((b, n_still))
        self.shadow = np.full((b, n_still), -1, dtype=np.int64)
        self.valid = np.zeros((b, n_still), dtype=bool)
        # timed radars (B, T)
        self.t_on = np.full((b, n_timed), math.inf)
        self.t_valid = np.zeros((b, n_timed), dtype=bool)
        self.t_moving = np.zeros((b, n_timed), dtype=bool)
        self.t_rho = np.zeros((b, n_timed))
        self.t_stop = np.zeros((b, n_timed))
        self.t_xy = np.zeros((b, n_timed, 2))
        self.t_vel = np.zeros((b, n_timed, 2))
        self.t_mast = np.zeros((b, n_timed))
        self.t_ant = np.zeros((b, n_timed, 3))
        self.t_shadow = np.full((b, n_timed), -1, dtype=np.int64)
        self.time_varying = np.zeros(b, dtype=bool)
        # the per-vehicle state
        self.d = np.zeros((b, 3))
        self.d_norm = np.zeros(b)
        self.obs_prev = np.zeros((b, 4))
        self.has_prev = np.zeros(b, dtype=bool)
        self.v_out = np.zeros((b, 3))
        self.has_vout = np.zeros(b, dtype=bool)
        self.steps = np.zeros(b, dtype=np.int64)
        #: QPs of one or two rows solved in closed form (docs/decisions/0065)
        self.closed_form_solves = 0
        self.closed_active = np.zeros(b, dtype=np.int64)
        self._v_closed = np.zeros((b, 3))
        for i, f in enumerate(self.filters):
            if f is not None:
                self._load(i, f)
        # the radar block's columns: still radars, then timed ones; then the terrain's
        self.r_rho = np.concatenate([self.rho, self.t_rho], axis=1)
        self.r_shadow = np.concatenate([self.shadow, self.t_shadow], axis=1)
        self.unit = np.concatenate([self.shadow < 0, np.zeros((b, n_timed + 1), dtype=bool)], axis=1)
        self.terrain_error = self.bank.errors(self.terrain)
        self.t_terrain = np.repeat(self.terrain[:, None], n_timed, axis=1)
        # the same data in the compiled kernel's layout (batch_kernel.rows_kernel)
        self.k_sc = np.ascontiguousarray(cols)
        self.k_flags = np.column_stack([self.on, self.observe, self.time_varying, self.terrain]).astype(
            np.int64
        )
        self.k_walls = np.column_stack([self.wall_offsets, self.wall_support])
        self.k_still = np.concatenate([self.ant, self.rho[..., None]], axis=2)
        self.k_still_i = np.stack([self.valid.astype(np.int64), self.shadow], axis=2)
        self.k_timed = np.concatenate(
            [np.stack([self.t_on, self.t_rho, self.t_stop], axis=2), self.t_xy, self.t_vel,
             self.t_mast[..., None], self.t_ant, np.zeros((b, n_timed, 1))],
            axis=2,
        )  # fmt: skip
        self.k_timed_i = np.stack([self.t_valid, self.t_moving, self.t_shadow], axis=2).astype(np.int64)

    def _load(self, i: int, f: SafetyFilter) -> None:
        """Fill row ``i`` from filter ``f``."""
        bank = self.bank
        self.box[i] = f._box
        for w, (_axis, _sign, offset, support) in enumerate(f._walls):
            self.wall_offsets[i, w], self.wall_support[i, w] = offset, support
        facets = np.array(f._facets, dtype=float).reshape(-1, 2)
        self.facets[i] = facets[np.minimum(np.arange(self.facets.shape[1]), len(facets) - 1)]
        self.terrain[i] = bank.add(f.terrain_model)
        for r, (antenna, rho, surface) in enumerate(f._radar_data):
            self.ant[i, r], self.rho[i, r], self.valid[i, r] = antenna, rho, True
            if surface is not None:
                self.shadow[i, r] = bank.add(surface)
        timed = f.timed
        self.time_varying[i] = timed.time_varying
        for k, (_name, on_at, radar, rho, t_stop) in enumerate(timed.entries):
            self.t_on[i, k], self.t_valid[i, k], self.t_moving[i, k] = on_at, True, radar.is_moving
            self.t_rho[i, k], self.t_stop[i, k], self.t_mast[i, k] = rho, t_stop, radar.mast
            self.t_xy[i, k], self.t_vel[i, k] = (radar.x, radar.y), radar.velocity
            if not radar.is_moving:
                self.t_ant[i, k] = radar.antenna
            surface = timed.shadows[k]
            if surface is not None:
                self.t_shadow[i, k] = bank.add(surface)
        self.d[i], self.d_norm[i], self.steps[i] = f._d, f._d_norm, f.steps
        if f._obs_prev is not None:
            self.obs_prev[i], self.has_prev[i] = f._obs_prev, True
        if f._v_out is not None:
            self.v_out[i], self.has_vout[i] = f._v_out, True

    def __len__(self) -> int:
        return len(self.filters)

    @property
    def disturbance_estimate(self) -> np.ndarray:
        """(B, 3) the observers' estimates d_hat, m/s^2 (zeros where off)."""
        return self.d.copy()

    # ---- bookkeeping ----------------------------------------------------------------------------------

    def sync(self, rows: Sequence[int] | None = None) -> None:
        """Write the state of ``rows`` (default: all) back to their filters: observer, last command, steps."""
        for i in range(len(self.filters)) if rows is None else rows:
            f = self.filters[i]
            if f is None:
                continue
            d0, d1, d2 = self.d[i].tolist()
            f._d, f._d_norm, f.steps = (d0, d1, d2), float(self.d_norm[i]), int(self.steps[i])
            f.active_steps += int(self.closed_active[i])  # the QPs solved here, not by the filter
            self.closed_active[i] = 0
            p = self.obs_prev[i].tolist()
            f._obs_prev = (p[0], p[1], p[2], p[3]) if self.has_prev[i] else None
            o = self.v_out[i].tolist()
            f._v_out = (o[0], o[1], o[2]) if self.has_vout[i] else None

    def keep(self, rows: Sequence[int] | np.ndarray) -> None:
        """Keep the vehicles of ``rows`` (in order); the others' state is written back to their filters."""
        idx = np.asarray(rows, dtype=np.int64).reshape(-1)
        dropped = sorted(set(range(len(self.filters))) - set(idx.tolist()))
        self.sync(dropped)
        self.filters = [self.filters[i] for i in idx.tolist()]
        for name, value in list(vars(self).items()):
            if isinstance(value, np.ndarray):
                setattr(self, name, value[idx])

    # ---- the step -------------------------------------------------------------------------------------

    def filter(
        self, t: float | np.ndarray, pos: np.ndarray, vel: np.ndarray, v_nom: np.ndarray
    ) -> BatchFilterOutput:
        """:meth:`SafetyFilter.filter` of every vehicle: ``t`` s (scalar or (B,)), (B, 3) arrays in.

        Returns
        -------
        BatchFilterOutput
            The filtered accelerations and each vehicle's telemetry; ``errors`` holds the vehicles whose
            filter raised (the others' outputs are unaffected).
        """
        b = len(self.filters)
        tt = np.broadcast_to(np.asarray(t, dtype=float), (b,)).astype(float)
        p = np.asarray(pos, dtype=float).reshape(b, 3)
        vel = np.asarray(vel, dtype=float).reshape(b, 3)
        vn = np.asarray(v_nom, dtype=float).reshape(b, 3)
        out = BatchFilterOutput(vn)
        self.steps += self.has
        if not self.on.any():
            return out
        rows_of = self._kernel_rows if self.compiled else self._array_rows
        rows, keep, work, none, passes, min_barrier, n_rows, n_radar, n_terrain, closed = rows_of(
            tt, p, vel, vn
        )
        out.min_barrier = np.where(work, min_barrier, out.min_barrier)
        through = work & ~none & (passes | closed)
        out.n_rows = np.where(through, n_rows, 0)
        out.n_radars = np.where(through, n_radar, 0)
        out.fast_path = ~self.has | ~self.on | none
        if closed.any():  # one-row QPs solved in closed form, reported as SafetyFilter._solve reports DAQP's
            out.v = np.where(closed[:, None], self._v_closed, out.v)
            out.active |= closed
            out.exitflag[closed] = 1
            self.closed_active += closed  # added to the filters' active_steps by sync
            self.closed_form_solves += int(closed.sum())
        passes = passes | closed
        for i in np.flatnonzero(self.on & ~work).tolist():  # non-finite input: the filter's fallback
            self._one(out, i, self._filter_of(i)._fallback, vn[i].copy(), math.nan, 0, 0)
        for i in np.flatnonzero(work & ~none & ~passes).tolist():
            flat = rows[i][keep[i]].ravel().tolist()
            groups = (int(n_radar[i]), int(n_terrain[i]))
            self._one(out, i, self._filter_of(i)._solve, vn[i].copy(), flat, groups, float(min_barrier[i]))
        ok = self.observe & self.on
        if out.errors:
            ok[list(out.errors)] = False
        self.v_out = np.where(ok[:, None], out.v, self.v_out)
        self.has_vout |= ok
        return out

    def _array_rows(
        self, t: np.ndarray, p: np.ndarray, vel: np.ndarray, vn: np.ndarray
    ) -> tuple[np.ndarray, ...]:
        """The observer, the rows and the pass-through tests of every vehicle, as numpy arrays.

        Returns (rows (B, M, 4), which are rows, finite and on, no row, v_nom passes, min barrier,
        number of rows, of radar rows, of terrain rows, QP solved in closed form).
        """
        with np.errstate(all="ignore"):
            self._observe(t, vel)
            s = (p[:, 0] + p[:, 1] + p[:, 2]) + vel[:, 0] + vel[:, 1] + vel[:, 2]
            work = self.on & np.isfinite(s + vn[:, 0] + vn[:, 1] + vn[:, 2])
            x = np.where(work[:, None], p, 0.0)
            v = np.where(work[:, None], vel, 0.0)
            g, lb, keep, min_barrier, n_head = self._rows(t, x, v)
            keep &= work[:, None]
            a0, a1, a2 = vn[:, 0:1], vn[:, 1:2], vn[:, 2:3]
            violated = keep & (g[..., 0] * a0 + g[..., 1] * a1 + g[..., 2] * a2 < lb - TOL)
            in_limits = self._in_limits(vn)
            passes = ~violated.any(axis=1) & in_limits
            n_rows = keep.sum(axis=1)
            rows = np.concatenate([g, lb[..., None]], axis=2)
            none = work & (n_rows == 0)
            closed = self._closed_form(rows, keep, vn, work & ~none & ~passes & (n_rows <= 2), in_limits)
        n_radar, n_terrain = keep[:, :n_head].sum(axis=1), keep[:, n_head]
        return rows, keep, work, none, passes, min_barrier, n_rows, n_radar, n_terrain, closed

    def _closed_form(
        self, rows: np.ndarray, keep: np.ndarray, vn: np.ndarray, cand: np.ndarray, in_limits: np.ndarray
    ) -> np.ndarray:
        """:func:`batch_kernel._closed_form` of the vehicles ``cand`` (QPs of one or two rows), as arrays.

        Returns which vehicles' QPs it solved; their points go into ``_v_closed``.
        """
        closed = np.zeros(len(vn), dtype=bool)
        idx = np.flatnonzero(cand)
        if not len(idx) or rows.shape[1] < 2:
            return closed
        with np.errstate(all="ignore"):  # a one-row QP leaves its second row empty: nan, never taken
            lo, hi, g, tan_eff = self.v3_min[idx], self.v3_max[idx], self.g[idx], self.tan_eff[idx]
            a = vn[idx]
            v3 = np.minimum(np.maximum(a[:, 2], lo), hi)  # AccelerationLimits.clip
            radius = tan_eff * (v3 + g)
            vxy = np.hypot(a[:, 0], a[:, 1])
            scale = np.where(vxy <= radius, 1.0, radius / np.where(vxy > 0.0, vxy, 1.0))
            clipped = np.column_stack([a[:, 0] * scale, a[:, 1] * scale, v3])
            t = np.where(in_limits[idx, None], a, clipped)
            first = np.argsort(~keep[idx], axis=1, kind="stable")[:, :2]
            r1, r2 = rows[idx, first[:, 0]], rows[idx, first[:, 1]]
            two = keep[idx].sum(axis=1) == 2
            p, lb1, q, lb2 = r1[:, :3], r1[:, 3], r2[:, :3], r2[:, 3]
            gap1, n11 = lb1 - _dot(p, t), _dot(p, p)
            gap2, n22 = lb2 - _dot(q, t), _dot(q, q)
            v1 = t + np.where(gap1 > 0.0, gap1 / n11, 0.0)[:, None] * p
            v2 = t + np.where(gap2 > 0.0, gap2 / n22, 0.0)[:, None] * q
            n12 = _dot(p, q)
            det = n11 * n22 - n12 * n12
            l1 = (n22 * gap1 - n12 * gap2) / det
            l2 = (n11 * gap2 - n12 * gap1) / det
            both = t + l1[:, None] * p + l2[:, None] * q
            use1 = ~two | (_dot(q, v1) >= lb2)  # the kernel's order of the active sets: {1}, {2}, {1, 2}
            use2 = ~use1 & (_dot(p, v2) >= lb1)
            use_both = ~use1 & ~use2 & (det > 1e-9 * n11 * n22) & (l1 >= 0.0) & (l2 >= 0.0)
            v = np.where(use1[:, None], v1, np.where(use2[:, None], v2, both))
            ok = (n11 > 0.0) & (use1 | ((n22 > 0.0) & (use2 | use_both))) & self._inside(v, idx)
        closed[idx[ok]] = True
        self._v_closed = np.zeros((len(vn), 3))
        self._v_closed[idx[ok]] = v[ok]
        return closed

    def _inside(self, v: np.ndarray, idx: np.ndarray) -> np.ndarray:
        """:func:`batch_kernel._inside`: ``v`` (N, 3) strictly inside the limits of vehicles ``idx``."""
        lo, hi, g, tan_eff = self.v3_min[idx], self.v3_max[idx], self.g[idx], self.tan_eff[idx]
        inside = (lo + kernel.INSIDE <= v[:, 2]) & (v[:, 2] <= hi - kernel.INSIDE)
        f = self.facets[idx]
        lhs = f[..., 0] * v[:, 0:1] + f[..., 1] * v[:, 1:2] - tan_eff[:, None] * v[:, 2:3]
        return inside & (lhs <= (tan_eff * g - kernel.INSIDE)[:, None]).all(axis=1)

    def _kernel_rows(
        self, t: np.ndarray, p: np.ndarray, vel: np.ndarray, vn: np.ndarray
    ) -> tuple[np.ndarray, ...]:
        """:meth:`_array_rows` by the compiled kernel (:func:`batch_kernel.rows_kernel`).

        The last value is which vehicles' QPs it solved in closed form (points in ``_v_closed``).
        """
        b = len(p)
        n_cols = self.ant.shape[1] + self.t_on.shape[1] + 8
        rows, keep, out = np.zeros((b, n_cols, 4)), np.zeros((b, n_cols), dtype=bool), np.zeros((b, 5))
        self._v_closed = np.zeros((b, 3))
        st = np.column_stack([self.obs_prev, self.v_out, self.d_norm])
        has = np.column_stack([self.has_prev, self.has_vout])
        self.d = np.ascontiguousarray(self.d)
        bank = self.bank
        kernel.rows_kernel(
            t, np.ascontiguousarray(p), np.ascontiguousarray(vel), np.ascontiguousarray(vn), self.k_sc,
            self.k_flags, self.k_walls, self.facets, self.k_still, self.k_still_i, self.k_timed,
            self.k_timed_i, *bank.kernel_data(), self.d, st, has, rows, keep, out, self._v_closed,
        )  # fmt: skip
        self.obs_prev, self.d_norm, self.has_prev = st[:, 0:4], st[:, 7], has[:, 0]
        status = out[:, 0]
        work = (status != kernel.OFF) & (status != kernel.NON_FINITE)
        none, passes = status == kernel.NO_ROWS, status == kernel.PASSES
        n_rows, n_radar, n_terrain = out[:, 2].astype(np.int64), out[:, 3].astype(np.int64), out[:, 4] != 0.0
        closed = status == kernel.CLOSED
        return rows, keep, work, none, passes, out[:, 1], n_rows, n_radar, n_terrain, closed

    def _filter_of(self, i: int) -> SafetyFilter:
        f = self.filters[i]
        assert f is not None
        return f

    def _one(self, out: BatchFilterOutput, i: int, step: _Step, *args: object) -> None:
        """Run vehicle ``i``'s own filter ``step(*args)``; an exception is that vehicle's error."""
        try:
            v, info = step(*args)
        except Exception as exc:  # noqa: BLE001 - this vehicle fails, the batch flies on
            out.errors[i] = exc
            out.min_barrier[i], out.fast_path[i] = math.inf, False
            return
        out.set_row(i, v, info)

    def _observe(self, t: np.ndarray, vel: np.ndarray) -> None:
        """:meth:`SafetyFilter._update_observer` of every vehicle whose observer is on."""
        on = self.observe & self.on
        prev, had = self.obs_prev.copy(), self.has_prev & self.has_vout
        self.obs_prev = np.where(on[:, None], np.column_stack([t, vel]), self.obs_prev)
        self.has_prev |= on
        dt = t - prev[:, 0]
        step = on & had & (dt > 0.0) & (dt <= 0.5)
        if not step.any():
            return
        w = dt / (self.observer_tau + dt)
        inv = 1.0 / dt
        d = self.d
        d0 = d[:, 0] + w * ((vel[:, 0] - prev[:, 1]) * inv - self.v_out[:, 0] - d[:, 0])
        d1 = d[:, 1] + w * ((vel[:, 1] - prev[:, 2]) * inv - self.v_out[:, 1] - d[:, 1])
        d2 = d[:, 2] + w * ((vel[:, 2] - prev[:, 3]) * inv - self.v_out[:, 2] - d[:, 2])
        norm = np.sqrt(d0 * d0 + d1 * d1 + d2 * d2)
        step &= np.isfinite(norm)
        over = norm > self.d_max
        scale = self.d_max / np.where(over, norm, 1.0)
        d0, d1, d2 = (
            np.where(over, d0 * scale, d0),
            np.where(over, d1 * scale, d1),
            np.where(over, d2 * scale, d2),
        )
        norm = np.where(over, self.d_max, norm)
        self.d = np.where(step[:, None], np.column_stack([d0, d1, d2]), self.d)
        self.d_norm = np.where(step, norm, self.d_norm)

    def _in_limits(self, a: np.ndarray) -> np.ndarray:
        """:meth:`SafetyFilter._in_limits` of every row of ``a`` (B, 3)."""
        a0, a1, a2 = a[:, 0], a[:, 1], a[:, 2]
        in_z = (self.v3_min <= a2) & (a2 <= self.v3_max)
        apothem = self.tan_eff * (a2 + self.g)
        disc = a0 * a0 + a1 * a1 <= apothem * apothem
        facets = (
            self.facets[..., 0] * a0[:, None] + self.facets[..., 1] * a1[:, None] <= apothem[:, None]
        ).all(1)
        return in_z & (disc | facets)

    # ---- the rows -------------------------------------------------------------------------------------

    def _support_holds(self, lb: np.ndarray, gx: np.ndarray, gy: np.ndarray, gz: np.ndarray) -> np.ndarray:
        """Whether some admissible v can violate the rows ``G . v >= lb`` (``lb`` above the support)."""
        sxy = np.sqrt(gx * gx + gy * gy) * _c(self.stretch, lb)
        lo, hi = _c(self.v3_min, lb), _c(self.v3_max, lb)
        return (lb > gz * lo - sxy * _c(self.lift_lo, lb)) | (lb > gz * hi - sxy * _c(self.lift_hi, lb))

    def _rows(
        self, t: np.ndarray, p: np.ndarray, vel: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, int]:
        """Every vehicle's rows: (B, M, 3) ``G``, (B, M) ``lb``, which are rows, min barrier, radar count.

        Columns: the still radars, the timed radars, the terrain (one block of barrier terms, whose rows
        are ``SafetyFilter._append``'s), then the six walls and the speed limit.
        """
        x, y, z = p[:, 0], p[:, 1], p[:, 2]
        vx, vy, vz = vel[:, 0], vel[:, 1], vel[:, 2]
        speed = np.sqrt(vx * vx + vy * vy + vz * vz)
        reach = self.look_slope * speed + self.look_offset + self.look_d * self.d_norm
        h, gx, gy, gz, hd, c, counted = self._radar_block(t, p, vel, reach)
        n_head = h.shape[1]
        # the terrain, one more column of the block
        height, tgx, tgy, curv = self.bank.evaluate(self.terrain, x, y, vx, vy)
        h_ter = z - height - self.clearance - self.terrain_error
        h = np.column_stack([h, h_ter])
        gx, gy = np.column_stack([gx, -tgx]), np.column_stack([gy, -tgy])
        gz = np.column_stack([gz, np.ones_like(x)])
        hd = np.column_stack([hd, vz - tgx * vx - tgy * vy])
        c = np.column_stack([c, -curv])
        d0, d1, d2 = self.d[:, 0:1], self.d[:, 1:2], self.d[:, 2:3]
        norm = np.where(self.unit, 1.0, np.sqrt(gx * gx + gy * gy + gz * gz))
        lb = -self.ksum[:, None] * hd - self.kprod[:, None] * h - c + self.robust[:, None] * norm
        lb = lb - (gx * d0 + gy * d1 + gz * d2)
        keep = self._support_holds(lb, gx, gy, gz)
        keep[:, :n_head] &= counted
        min_radar = np.where(counted, h[:, :n_head], math.inf).min(axis=1) if n_head else math.inf
        # the walls, floor and ceiling (SafetyFilter._bound_rows)
        h_wall = _SIGNS * p[:, _AXES] - self.wall_offsets
        min_wall = h_wall.min(axis=1)
        skip = min_wall >= self.wall_slope * speed + self.wall_offset + self.d_norm / self.kprod
        lb_wall = (-self.ksum[:, None] * _SIGNS) * vel[:, _AXES] - self.kprod[:, None] * h_wall
        lb_wall = lb_wall + self.robust[:, None] - _SIGNS * self.d[:, _AXES]
        keep_wall = (lb_wall > self.wall_support) & ~skip[:, None]
        # the speed limit (SafetyFilter._speed_row)
        lim = self.speed_limit
        lb_speed = -0.5 * self.speed_rate * (lim * lim - speed * speed) + self.robust * speed
        lb_speed = lb_speed + (vx * self.d[:, 0] + vy * self.d[:, 1] + vz * self.d[:, 2])
        keep_speed = (speed > 0.0) & self._support_holds(lb_speed, -vx, -vy, -vz)
        b = len(p)
        g = np.concatenate(
            [np.stack([gx, gy, gz], axis=-1), np.broadcast_to(_WALL_G, (b, 6, 3)), -vel[:, None, :]], axis=1
        )
        lb_all = np.column_stack([lb, lb_wall, lb_speed])
        keep_all = np.column_stack([keep, keep_wall, keep_speed])
        min_barrier = np.minimum(np.minimum(min_radar, h_ter), min_wall)
        return g, lb_all, keep_all, min_barrier, n_head

    def _radar_block(
        self, t: np.ndarray, p: np.ndarray, vel: np.ndarray, reach: np.ndarray
    ) -> tuple[np.ndarray, ...]:
        """Barrier terms (B, R + T) of the still and the timed radars, and which are evaluated.

        A still radar is evaluated within ``reach`` of its sphere (``SafetyFilter._radar_rows``), a timed
        one once on (``TimedRadars.terms``); a radar with a shadow gets ``SafetyFilter._radar_term``'s
        smooth maximum. Returns (h, gx, gy, gz, hd, c, evaluated).
        """
        n_still = self.ant.shape[1]
        ant, sv = self.ant, vel[:, None, :]
        rel = curv = None
        if self.t_on.shape[1]:
            on = self.t_valid & (t[:, None] >= self.t_on)
            t_ant, t_sv, rel, curv = self._timed_antennas(t, vel)
            ant = np.concatenate([ant, t_ant], axis=1)
            if rel.any():
                sv = np.concatenate([np.broadcast_to(sv, self.ant.shape), t_sv], axis=1)
        dx = p[:, None, 0] - ant[..., 0]
        dy = p[:, None, 1] - ant[..., 1]
        dz = p[:, None, 2] - ant[..., 2]
        r2 = dx * dx + dy * dy + dz * dz
        big = self.rho + reach[:, None]
        near = self.valid & (r2[:, :n_still] < big * big)
        counted = near if rel is None else np.concatenate([near, on], axis=1)
        r = np.where(r2 > 1e-18, np.sqrt(r2), 1e-9)
        inv = 1.0 / r
        gx, gy, gz = dx * inv, dy * inv, dz * inv
        wx, wy, wz = sv[..., 0], sv[..., 1], sv[..., 2]
        hd = gx * wx + gy * wy + gz * wz
        h = r - self.r_rho
        c = (wx * wx + wy * wy + wz * wz - hd * hd) * inv
        if rel is not None and curv is not None and rel.any():  # h'' = n . (p'' - a'') + |w_perp|^2 / r
            c[:, n_still:] = np.where(rel, c[:, n_still:] - gz[:, n_still:] * curv, c[:, n_still:])
        sel = np.nonzero(counted & (self.r_shadow >= 0))
        if len(sel[0]):
            self._shadowed(sel, p, vel, (h, gx, gy, gz, hd, c))
        return h, gx, gy, gz, hd, c, counted

    def _timed_antennas(self, t: np.ndarray, vel: np.ndarray) -> tuple[np.ndarray, ...]:
        """The timed radars' antennas (B, T, 3) at ``t`` (``TimedRadars.antenna``).

        Returns the antennas, the velocity their spheres see, which spheres see the radar's motion and the
        antennas' vertical accelerations.
        """
        moving = self.t_moving
        tt = np.minimum(np.maximum(t[:, None], 0.0), self.t_stop)
        ax = self.t_xy[..., 0] + self.t_vel[..., 0] * tt
        ay = self.t_xy[..., 1] + self.t_vel[..., 1] * tt
        going = t[:, None] < self.t_stop
        wx = np.where(going, self.t_vel[..., 0], 0.0)
        wy = np.where(going, self.t_vel[..., 1], 0.0)
        height, tgx, tgy, curv = self.bank.evaluate(self.t_terrain, ax, ay, wx, wy)
        ant = np.where(moving[..., None], np.stack([ax, ay, height + self.t_mast], axis=-1), self.t_ant)
        rel = moving & self.time_varying[:, None]
        w = np.stack([wx, wy, tgx * wx + tgy * wy], axis=-1)
        sv = np.where(rel[..., None], vel[:, None, :] - w, vel[:, None, :])
        return ant, sv, rel, curv

    def _shadowed(
        self,
        sel: tuple[np.ndarray, ...],
        p: np.ndarray,
        vel: np.ndarray,
        terms: tuple[np.ndarray, ...],
    ) -> None:
        """Smooth-max the sphere terms at ``sel`` with their shadows, in place (``_radar_term``)."""
        h, gx, gy, gz, hd, c = terms
        bi, s = sel[0], self.r_shadow[sel]
        x, y, z = p[bi, 0], p[bi, 1], p[bi, 2]
        vx, vy, vz = vel[bi, 0], vel[bi, 1], vel[bi, 2]
        depth, k = self.shadow_margin[bi], self.sharpness[bi]
        err = self.bank.errors(s)
        hs = h[sel]
        far = hs - (self.bank.upper_bound(s, x, y) - z - depth - err) > 30.0 / k
        zm, mgx, mgy, mc = self.bank.evaluate(s, x, y, vx, vy)
        sphere = (hs, gx[sel], gy[sel], gz[sel], hd[sel], c[sel])
        shadow = (zm - z - depth - err, mgx, mgy, -np.ones_like(zm), mgx * vx + mgy * vy - vz, mc)
        sm = _smooth_max(sphere, shadow, k)
        h[sel] = np.where(far, hs - _LN2 / k, sm[0])
        for arr, old, new in zip((gx, gy, gz, hd, c), sphere[1:], sm[1:], strict=True):
            arr[sel] = np.where(far, old, new)


#: Per-vehicle scalars read from each filter (and what a vehicle without one gets).
_SCALARS = (
    "k1",
    "k2",
    "robust",
    "d_max",
    "look_slope",
    "look_offset",
    "look_d",
    "wall_slope",
    "wall_offset",
    "clearance",
    "shadow_margin",
    "sharpness",
    "speed_rate",
    "speed_limit",
    "observer_tau",
    "v3_min",
    "v3_max",
    "g",
    "tan_eff",
    "stretch",
)
_NEUTRAL = (
    1.0,
    1.0,
    0.0,
    0.0,
    0.0,
    0.0,
    0.0,
    0.0,
    0.0,
    0.0,
    0.0,
    1.0,
    1.0,
    1.0,
    1.0,
    -1.0,
    1.0,
    9.81,
    0.5,
    0.5,
)


def _scalars(f: SafetyFilter | None) -> tuple[float, ...]:
    if f is None:
        return _NEUTRAL
    cfg, lim = f.config, f.limits
    return (
        f.k1,
        f.k2,
        f.robust,
        f._d_max,
        f._look_slope,
        f._look_offset,
        f._look_d,
        f._wall_slope,
        f._wall_offset,
        cfg.clearance,
        cfg.shadow_margin,
        cfg.smooth_max_sharpness,
        cfg.speed_rate,
        cfg.speed_limit,
        cfg.observer_tau,
        lim.v3_min,
        lim.v3_max,
        lim.g,
        lim.tan_eff,
        f._stretch_tan,
    )


def _dot(u: np.ndarray, w: np.ndarray) -> np.ndarray:
    """Row-wise dot products of (N, 3) arrays, summed as the kernel sums them."""
    return u[:, 0] * w[:, 0] + u[:, 1] * w[:, 1] + u[:, 2] * w[:, 2]


def _c(col: np.ndarray, like: np.ndarray) -> np.ndarray:
    """A (B,) column broadcast against ``like`` ((B,) or (B, N))."""
    return col if like.ndim == 1 else col.reshape((-1,) + (1,) * (like.ndim - 1))


def _smooth_max(
    a: tuple[np.ndarray, ...], b: tuple[np.ndarray, ...], k: np.ndarray
) -> tuple[np.ndarray, ...]:
    """:func:`radarfly.control.cbf.barriers.smooth_max` on (h, Gx, Gy, Gz, hd, c) arrays, the same sums."""
    gap = a[0] - b[0]
    h = np.where(gap >= 0.0, a[0], b[0]) + (np.log1p(np.exp(-(k * np.abs(gap)))) - _LN2) / k
    wa = 0.5 * (1.0 + np.tanh(0.5 * k * gap))  # the softmax weight of a
    wb = 1.0 - wa
    blend = [wa * ai + wb * bi for ai, bi in zip(a[1:], b[1:], strict=True)]  # G, hd and c blended
    dhd = a[4] - b[4]
    return (h, *blend[:4], blend[4] + k * wa * wb * dhd * dhd)


__all__ = ["BatchFilterOutput", "BatchSafetyFilter"]
