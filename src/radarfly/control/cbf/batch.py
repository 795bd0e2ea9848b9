"""The CBF safety filter of B vehicles as one array step, equal to each vehicle's own filter.

:class:`~radarfly.control.cbf.SafetyFilter` is the specification: :class:`BatchSafetyFilter` is built from
B of them (each flight's own; their worlds, airframes and settings may differ) and writes every barrier row
of every vehicle as arrays with a leading batch axis -- the still radars' spheres and terrain shadows, the
radars that appear or move, the terrain, the walls and the speed limit, on ``v + d_hat`` with the
disturbance observer stepped as arrays -- with the same floating-point operations in the same order as the
single filter. A vehicle with no row that can bind, or whose ``v_nom`` satisfies its rows and the limits,
gets ``v_nom`` back bitwise with no QP, as in the single filter. Only the others solve their QP, one at a
time, by their own filter's QP (DAQP, the same data and the same slack relaxation and fallback), so the
outputs equal the single filter's (tests/test_batch_cbf.py asserts 1e-9; docs/decisions/0065).

Rows are ordered as the single filter orders them: still radars in the world's order, timed radars, the
terrain, the six walls, the speed limit. Radars are padded to the batch's largest count (padding is never a
row); the surfaces (terrain models, shadows) of all vehicles sit in one
:class:`~radarfly.control.cbf.bank.SurfaceBank`, each distinct surface once.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from radarfly.control.cbf.bank import SurfaceBank
from radarfly.control.cbf.barriers import FlatSurface
from radarfly.control.cbf.filter import TOL, SafetyFilter

_LN2 = math.log(2.0)
_SIGNS = np.array([1.0, -1.0, 1.0, -1.0, 1.0, -1.0])
_AXES = (0, 0, 1, 1, 2, 2)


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
    filters (:meth:`keep` does so for the vehicles it drops). The QP of an active vehicle is its own
    filter's, so its active/slack/infeasible counters are kept on the filter object itself.
    """

    def __init__(self, filters: Sequence[SafetyFilter | None]) -> None:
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
        for i, f in enumerate(self.filters):
            if f is not None:
                self._load(i, f)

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
        with np.errstate(all="ignore"):
            self._observe(tt, vel)
            s = (p[:, 0] + p[:, 1] + p[:, 2]) + vel[:, 0] + vel[:, 1] + vel[:, 2]
            finite = np.isfinite(s + vn[:, 0] + vn[:, 1] + vn[:, 2])
            work = self.on & finite
            x = np.where(work[:, None], p, 0.0)
            v = np.where(work[:, None], vel, 0.0)
            g, lb, keep, min_barrier, n_head = self._rows(tt, x, v)
        keep &= work[:, None]
        n_rows = keep.sum(axis=1)
        n_radar = keep[:, :n_head].sum(axis=1)
        n_terrain = keep[:, n_head]
        a0, a1, a2 = vn[:, 0:1], vn[:, 1:2], vn[:, 2:3]
        with np.errstate(all="ignore"):
            violated = keep & (g[..., 0] * a0 + g[..., 1] * a1 + g[..., 2] * a2 < lb - TOL)
            passes = ~violated.any(axis=1) & self._in_limits(vn)
        out.min_barrier = np.where(work, min_barrier, out.min_barrier)
        none = work & (n_rows == 0)
        through = work & ~none & passes
        out.n_rows = np.where(through, n_rows, 0)
        out.n_radars = np.where(through, n_radar, 0)
        out.fast_path = ~self.has | ~self.on | none
        for i in np.flatnonzero(self.on & ~work).tolist():  # non-finite input: the filter's fallback
            self._one(out, i, lambda f, i=i: f._fallback(vn[i].copy(), math.nan, 0, 0))
        for i in np.flatnonzero(work & ~none & ~passes).tolist():
            rows = np.column_stack([g[i][keep[i]], lb[i][keep[i]]]).ravel().tolist()
            groups = (int(n_radar[i]), int(n_terrain[i]))
            mb = float(min_barrier[i])
            self._one(out, i, lambda f, i=i, r=rows, gr=groups, m=mb: f._solve(vn[i].copy(), r, gr, m))
        ok = self.observe & self.on
        if out.errors:
            ok[list(out.errors)] = False
        self.v_out = np.where(ok[:, None], out.v, self.v_out)
        self.has_vout |= ok
        return out

    def _one(self, out: BatchFilterOutput, i: int, call: Any) -> None:
        """Run vehicle ``i``'s own filter step ``call(filter)``; an exception is that vehicle's error."""
        f = self.filters[i]
        assert f is not None
        try:
            v, info = call(f)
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
        """Every vehicle's rows: (B, M, 3) ``G``, (B, M) ``lb``, which are rows, min barrier, radar count."""
        x, y, z = p[:, 0], p[:, 1], p[:, 2]
        vx, vy, vz = vel[:, 0], vel[:, 1], vel[:, 2]
        speed = np.sqrt(vx * vx + vy * vy + vz * vz)
        reach = self.look_slope * speed + self.look_offset + self.look_d * self.d_norm
        parts = [self._still(p, vel, reach), self._timed(t, p, vel)]
        n_head = sum(part[0].shape[1] for part in parts)
        # the terrain
        height, tgx, tgy, curv = self.bank.evaluate(self.terrain, x, y, vx, vy)
        h_ter = z - height - self.clearance - self.bank.errors(self.terrain)
        ones = np.ones_like(x)
        ter = self._term_rows(h_ter, -tgx, -tgy, ones, vz - tgx * vx - tgy * vy, -curv, unit=False)
        parts.append(
            (ter[0][:, None], ter[1][:, None], ter[2][:, None], h_ter[:, None], np.ones((len(x), 1), bool))
        )
        parts.append(self._walls(p, vel, speed))
        parts.append(self._speed(vel, speed))
        g = np.concatenate([part[0] for part in parts], axis=1)
        lb = np.concatenate([part[1] for part in parts], axis=1)
        keep = np.concatenate([part[2] for part in parts], axis=1)
        h = np.concatenate([part[3] for part in parts], axis=1)
        counted = np.concatenate([part[4] for part in parts], axis=1)
        min_barrier = np.where(counted, h, math.inf).min(axis=1) if h.shape[1] else np.full(len(x), math.inf)
        return g, lb, keep, min_barrier, n_head

    def _term_rows(
        self,
        h: np.ndarray,
        gx: np.ndarray,
        gy: np.ndarray,
        gz: np.ndarray,
        hd: np.ndarray,
        c: np.ndarray,
        *,
        unit: bool | np.ndarray,
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The exponential-CBF rows of barrier terms (``SafetyFilter._append``): (G, lb, can bind).

        ``unit``: where the gradient's norm is taken as 1 (the single filter's inlined sphere rows).
        """
        d = self.d
        d0, d1, d2 = (_c(d[:, k], h) for k in range(3))
        norm = np.where(unit, 1.0, np.sqrt(gx * gx + gy * gy + gz * gz))
        lb = -_c(self.ksum, h) * hd - _c(self.kprod, h) * h - c + _c(self.robust, h) * norm
        lb = lb - (gx * d0 + gy * d1 + gz * d2)
        return np.stack([gx, gy, gz], axis=-1), lb, self._support_holds(lb, gx, gy, gz)

    def _radar_terms(
        self,
        ant: np.ndarray,
        rho: np.ndarray,
        shadow: np.ndarray,
        p: np.ndarray,
        vel: np.ndarray,
        sphere_vel: np.ndarray,
        evaluate: np.ndarray,
    ) -> tuple[np.ndarray, ...]:
        """Radar barrier terms (B, N) at the antennas ``ant`` (B, N, 3) (``SafetyFilter._radar_term``).

        The sphere, smooth-maxed with the shadow where ``shadow >= 0`` and ``evaluate``; ``sphere_vel``
        (B, N, 3) is the velocity the sphere sees. Returns (h, gx, gy, gz, hd, c, r2).
        """
        dx = p[:, None, 0] - ant[..., 0]
        dy = p[:, None, 1] - ant[..., 1]
        dz = p[:, None, 2] - ant[..., 2]
        r2 = dx * dx + dy * dy + dz * dz
        r = np.where(r2 > 1e-18, np.sqrt(r2), 1e-9)
        inv = 1.0 / r
        gx, gy, gz = dx * inv, dy * inv, dz * inv
        wx, wy, wz = sphere_vel[..., 0], sphere_vel[..., 1], sphere_vel[..., 2]
        hd = gx * wx + gy * wy + gz * wz
        h = r - rho
        c = (wx * wx + wy * wy + wz * wz - hd * hd) * inv
        sel = np.nonzero(evaluate & (shadow >= 0))
        if len(sel[0]):
            h, gx, gy, gz, hd, c = (a.copy() for a in (h, gx, gy, gz, hd, c))
            bi = sel[0]
            s = shadow[sel]
            x, y, zz = p[bi, 0], p[bi, 1], p[bi, 2]
            vx, vy, vz = vel[bi, 0], vel[bi, 1], vel[bi, 2]
            depth, k = self.shadow_margin[bi], self.sharpness[bi]
            err = self.bank.errors(s)
            hs = h[sel]
            far = hs - (self.bank.upper_bound(s, x, y) - zz - depth - err) > 30.0 / k
            zm, mgx, mgy, mc = self.bank.evaluate(s, x, y, vx, vy)
            sm = _smooth_max(
                (hs, gx[sel], gy[sel], gz[sel], hd[sel], c[sel]),
                (zm - zz - depth - err, mgx, mgy, -np.ones_like(zm), mgx * vx + mgy * vy - vz, mc),
                k,
            )
            h[sel] = np.where(far, hs - _LN2 / k, sm[0])
            for arr, new in zip((gx, gy, gz, hd, c), sm[1:], strict=True):
                arr[sel] = np.where(far, arr[sel], new)
        return h, gx, gy, gz, hd, c, r2

    def _still(self, p: np.ndarray, vel: np.ndarray, reach: np.ndarray) -> tuple[np.ndarray, ...]:
        """Rows of the still radars (``SafetyFilter._radar_rows``)."""
        rho = self.rho
        big = rho + reach[:, None]
        dx = p[:, None, :] - self.ant
        r2 = dx[..., 0] * dx[..., 0] + dx[..., 1] * dx[..., 1] + dx[..., 2] * dx[..., 2]
        near = self.valid & (r2 < big * big)
        sv = np.broadcast_to(vel[:, None, :], self.ant.shape)
        h, gx, gy, gz, hd, c, _ = self._radar_terms(self.ant, rho, self.shadow, p, vel, sv, near)
        g, lb, binds = self._term_rows(h, gx, gy, gz, hd, c, unit=self.shadow < 0)
        return g, lb, near & binds, h, near

    def _timed(self, t: np.ndarray, p: np.ndarray, vel: np.ndarray) -> tuple[np.ndarray, ...]:
        """Rows of the radars that appear or move, on at ``t`` (``TimedRadars.terms``)."""
        on = self.t_valid & (t[:, None] >= self.t_on)
        if not self.t_valid.shape[1]:
            empty = np.zeros((len(t), 0))
            return np.zeros((len(t), 0, 3)), empty, empty.astype(bool), empty, empty.astype(bool)
        moving = self.t_moving
        tt = np.minimum(np.maximum(t[:, None], 0.0), self.t_stop)
        ax = self.t_xy[..., 0] + self.t_vel[..., 0] * tt
        ay = self.t_xy[..., 1] + self.t_vel[..., 1] * tt
        going = t[:, None] < self.t_stop
        wx = np.where(going, self.t_vel[..., 0], 0.0)
        wy = np.where(going, self.t_vel[..., 1], 0.0)
        terrain = np.broadcast_to(self.terrain[:, None], ax.shape)
        height, tgx, tgy, curv = self.bank.evaluate(terrain, ax, ay, wx, wy)
        mov_ant = np.stack([ax, ay, height + self.t_mast], axis=-1)
        ant = np.where(moving[..., None], mov_ant, self.t_ant)
        wz = tgx * wx + tgy * wy
        rel = moving & self.time_varying[:, None]
        sv = vel[:, None, :] - np.where(rel[..., None], np.stack([wx, wy, wz], axis=-1), 0.0)
        sv = np.where(rel[..., None], sv, vel[:, None, :])
        h, gx, gy, gz, hd, c, _ = self._radar_terms(ant, self.t_rho, self.t_shadow, p, vel, sv, on & ~moving)
        c = np.where(rel, c - gz * curv, c)
        g, lb, binds = self._term_rows(h, gx, gy, gz, hd, c, unit=False)
        return g, lb, on & binds, h, on

    def _walls(self, p: np.ndarray, vel: np.ndarray, speed: np.ndarray) -> tuple[np.ndarray, ...]:
        """Rows of the walls, floor and ceiling (``SafetyFilter._bound_rows``)."""
        b = len(p)
        pa, va = p[:, _AXES], vel[:, _AXES]
        box = self.box
        x, y, z = p[:, 0], p[:, 1], p[:, 2]
        dist = np.column_stack(
            [x - box[:, 0], box[:, 1] - x, y - box[:, 2], box[:, 3] - y, z - box[:, 4], box[:, 5] - z]
        )
        min_h = dist.min(axis=1)
        skip = min_h >= self.wall_slope * speed + self.wall_offset + self.d_norm / self.kprod
        h = _SIGNS * pa - self.wall_offsets
        lb = (-self.ksum[:, None] * _SIGNS) * va - self.kprod[:, None] * h + self.robust[:, None]
        lb = lb - _SIGNS * self.d[:, _AXES]
        keep = (lb > self.wall_support) & ~skip[:, None]
        g = np.zeros((b, 6, 3))
        g[:, np.arange(6), _AXES] = _SIGNS
        counted = np.zeros((b, 6), dtype=bool)
        counted[:, 0] = True
        return g, lb, keep, min_h[:, None] + np.zeros((b, 6)), counted

    def _speed(self, vel: np.ndarray, speed: np.ndarray) -> tuple[np.ndarray, ...]:
        """The speed-limit row (``SafetyFilter._speed_row``)."""
        vx, vy, vz = vel[:, 0], vel[:, 1], vel[:, 2]
        lim = self.speed_limit
        lb = -0.5 * self.speed_rate * (lim * lim - speed * speed) + self.robust * speed
        d = self.d
        lb = lb + (vx * d[:, 0] + vy * d[:, 1] + vz * d[:, 2])
        keep = (speed > 0.0) & self._support_holds(lb, -vx, -vy, -vz)
        b = len(vel)
        return (-vel)[:, None, :], lb[:, None], keep[:, None], np.zeros((b, 1)), np.zeros((b, 1), dtype=bool)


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


def _c(col: np.ndarray, like: np.ndarray) -> np.ndarray:
    """A (B,) column broadcast against ``like`` ((B,) or (B, N))."""
    return col if like.ndim == 1 else col.reshape((-1,) + (1,) * (like.ndim - 1))


def _smooth_max(
    a: tuple[np.ndarray, ...], b: tuple[np.ndarray, ...], k: np.ndarray
) -> tuple[np.ndarray, ...]:
    """:func:`radarfly.control.cbf.barriers.smooth_max` on arrays (the same expressions)."""
    gap = a[0] - b[0]
    kg = k * np.abs(gap)
    top = np.where(gap >= 0.0, a[0], b[0])
    h = top + (np.log1p(np.exp(-kg)) - _LN2) / k
    wa = 0.5 * (1.0 + np.tanh(0.5 * k * gap))
    wb = 1.0 - wa
    dhd = a[4] - b[4]
    return (
        h,
        wa * a[1] + wb * b[1],
        wa * a[2] + wb * b[2],
        wa * a[3] + wb * b[3],
        wa * a[4] + wb * b[4],
        wa * a[5] + wb * b[5] + k * wa * wb * dhd * dhd,
    )


__all__ = ["BatchFilterOutput", "BatchSafetyFilter"]
