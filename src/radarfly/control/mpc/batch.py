"""The attitude MPC of B flights as arrays: the LPV model, its discretisation and the condensed QP (20).

:class:`radarfly.control.mpc.AttitudeMPC` (with :class:`~radarfly.control.mpc.fast.FastQP`) is the
specification. :class:`BatchAttitudeMPC` steps B such controllers with the cascade's reference form (roll
and pitch held, the yaw previewed as a ramp): the scheduled model ``A~(sigma)`` of every row, the
horizon's powers and the condensation into ``H``, ``f`` are stacked array products on the constants of the
first controller (the batch's controllers must share them: :func:`shares_constants`). Every row's
unconstrained optimum ``-H^-1 f`` is one batched solve and its feasibility one product with the check
matrix of :meth:`FastQP._precompute_check`. A row whose optimum violates a constraint (or is not finite)
is stepped by its own controller object, as the single flight steps it: its assembly, DAQP with its warm
start, its fallback and its infeasibility count. The series order of a step is the largest the rows need
(each row's own order is already exact to the unit roundoff), and a row beyond the series' norm limit
takes its controller's expm. The results equal the single controllers' to roundoff (tested to 1e-9).
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence

import numpy as np

from radarfly.control.mpc import batch_kernel
from radarfly.control.mpc.controller import AttitudeMPC
from radarfly.control.mpc.discretise import ORDER_LIMITS, SERIES_NORM_LIMIT
from radarfly.control.mpc.model import N_INPUT
from radarfly.vehicle import QuadState

_SQRT3 = math.sqrt(3.0)


def _structure(mpc: AttitudeMPC) -> tuple[object, ...]:
    """What the rows of a batch must share: the QP's shapes, index maps and discretisation series."""
    f = mpc.fast
    return (
        f.horizon, f.n_aug, f._lag, f.dt, f._zoh, f._exact, f._trim_target, f._motors, len(f._series),
        f._w_sqrt.shape, f._check.shape, f._ef.shape, f.config.moment_constraint,
    )  # fmt: skip


def _signature(mpc: AttitudeMPC) -> bytes:
    """The index maps and discretisation series of a controller's QP, as bytes (one comparison)."""
    f = mpc.fast
    parts = [f._gather_index, f._ref_index, f._a_flat_index, *f._series]
    return b"".join(np.ascontiguousarray(a).tobytes() for a in parts)


def shares_constants(mpcs: Sequence[AttitudeMPC]) -> bool:
    """Whether the controllers share the structure of the batched step (their numbers may differ).

    The same horizon, state layout, discretisation (and so the series of the phi-functions and the motor
    lag's block), cost structure and constraint rows; the weights, the inertia, the motor set and the
    bounds are per row.
    """
    s0, b0 = _structure(mpcs[0]), _signature(mpcs[0])
    return all(_structure(m) == s0 and _signature(m) == b0 for m in mpcs[1:])


def _mat3(a: list[np.ndarray], b: list[np.ndarray]) -> list[np.ndarray]:
    """:func:`radarfly.control.mpc.model.mat3_mul` on rows (row-major lists of 9 arrays)."""
    a0, a1, a2, a3, a4, a5, a6, a7, a8 = a
    b0, b1, b2, b3, b4, b5, b6, b7, b8 = b
    return [
        a0 * b0 + a1 * b3 + a2 * b6, a0 * b1 + a1 * b4 + a2 * b7, a0 * b2 + a1 * b5 + a2 * b8,
        a3 * b0 + a4 * b3 + a5 * b6, a3 * b1 + a4 * b4 + a5 * b7, a3 * b2 + a4 * b5 + a5 * b8,
        a6 * b0 + a7 * b3 + a8 * b6, a6 * b1 + a7 * b4 + a8 * b7, a6 * b2 + a7 * b5 + a8 * b8,
    ]  # fmt: skip


class BatchAttitudeMPC:
    """:class:`AttitudeMPC` of B flights (they share the model and QP constants), stepped as arrays.

    Starts from each controller's current state (the previous and acting moments, the warm start).
    """

    def __init__(self, mpcs: Sequence[AttitudeMPC]) -> None:
        if not shares_constants(mpcs):
            raise ValueError("the attitude MPCs of a batch must share their model and QP constants")
        self.mpcs = list(mpcs)
        f = self._f = mpcs[0].fast
        self.n, self.n_aug, self.lag = f.horizon, f.n_aug, f._lag
        self.u_prev = np.array([m.fast.u_prev for m in mpcs], dtype=float).reshape(-1, 3)
        self.acting = np.array([m.fast.acting for m in mpcs], dtype=float).reshape(-1, 3)
        self.warm = np.array([m._dual_prev is not None for m in mpcs])
        self.template = f._a_aug.copy()  # the sigma-independent entries of A~ (its blocks are overwritten)
        self.times = np.array(f._preview_times)
        self.order_limits = np.array(ORDER_LIMITS)
        top = f._ef_top.shape[0]
        self.bottom = np.array([m.fast._ef[top:] for m in mpcs])  # (B, 3N, 3N + 1)
        self.w_sqrt = np.array([m.fast._w_sqrt for m in mpcs])
        self.check = np.array([m.fast._check for m in mpcs])
        self.motor_set = np.array([m.fast._motor_set for m in mpcs], dtype=float).reshape(-1, 6)
        self.alpha = np.array([m._acting_alpha for m in mpcs], dtype=float)[:, None]
        self.alpha_flat = np.ascontiguousarray(self.alpha[:, 0])
        self.gather = f._gather_index
        self.z_size = f._z_buffer.shape[0] - 1
        self.a_index = f._a_flat_index
        self.ref_index = f._ref_index
        k_max = max(x.shape[1] for x in f._series)
        self.series = np.zeros((len(f._series), f._series[0].shape[0], k_max))
        for k, x in enumerate(f._series):
            self.series[k, :, : x.shape[1]] = x
        b3 = self.bottom[:, :, : 3 * self.n]
        self.btb = np.ascontiguousarray(np.matmul(b3.transpose(0, 2, 1), b3))  # H's constant part (e0 is 0)
        self._patterns: dict[str, tuple[np.ndarray, np.ndarray, int]] = {}
        self.consts = np.array(
            [[*m.fast._inertia_c, *m.fast._inv_inertia, *m.fast._inertia] for m in mpcs], dtype=float
        ).reshape(-1, 11)
        self.compiled = batch_kernel.AVAILABLE
        """Whether the unconstrained step runs compiled (:mod:`radarfly.control.mpc.batch_kernel`)."""
        self.qp_rows = 0  # rows stepped by their own object (an active constraint), counted for the record

    def keep(self, rows: np.ndarray) -> None:
        """Keep the flights of ``rows`` (in order)."""
        self.mpcs = [self.mpcs[i] for i in rows]
        self.u_prev, self.acting, self.warm = self.u_prev[rows], self.acting[rows], self.warm[rows]
        for name in ("bottom", "w_sqrt", "check", "motor_set", "alpha", "alpha_flat", "btb", "consts"):
            setattr(self, name, vars(self)[name][rows])
        self._patterns = {}

    def _model(
        self, phi: np.ndarray, theta: np.ndarray, p: np.ndarray, q: np.ndarray, r: np.ndarray, bo: np.ndarray
    ) -> tuple[list[np.ndarray], list[np.ndarray], list[np.ndarray]]:
        """:func:`radarfly.control.mpc.model.rate_model_floats` on rows: (eta', M, B) as lists of arrays."""
        f = self._f
        jx, jy, a1, a2, a3h = self.consts[:, :5].T
        z = np.zeros_like(phi)
        m_body = [z, -jx * bo, a1 * q, jy * bo, z, a2 * p, a3h * q, a3h * p, z]
        sf, cf = np.sin(phi), np.cos(phi)
        sth, cth = np.sin(theta), np.cos(theta)
        cth = np.where(np.abs(cth) < 1e-6, np.copysign(1e-6, cth), cth)
        sec = 1.0 / cth
        tth = sth * sec
        tan_theta = sth / cth
        yaw_part = sf * q + cf * r
        dphi, dtheta, dpsi = p + yaw_part * tan_theta, cf * q - sf * r, yaw_part / cth
        i0, i1, i2 = self.consts[:, 5:8].T
        if not f._exact:
            return [dphi, dtheta, dpsi], m_body, [z + i0, z, z, z, z + i1, z, z, z, z + i2]
        w = [z + 1.0, sf * tth, cf * tth, z, cf, -sf, z, sf * sec, cf * sec]
        w_inv = [z + 1.0, z, -sth, z, cf, sf * cth, z, -sf, cf * cth]
        sec2 = sec * sec
        w_dot = [
            z, dphi * cf * tth + dtheta * sf * sec2, -dphi * sf * tth + dtheta * cf * sec2,
            z, -dphi * sf, -dphi * cf,
            z, dphi * cf * sec + dtheta * sf * sth * sec2, -dphi * sf * sec + dtheta * cf * sth * sec2,
        ]  # fmt: skip
        wm = _mat3(w, m_body)
        m_eta = _mat3([wm[j] + w_dot[j] for j in range(9)], w_inv)
        b_eta = [w[0] * i0, w[1] * i1, w[2] * i2, z, w[4] * i1, w[5] * i2, z, w[7] * i1, w[8] * i2]
        return [dphi, dtheta, dpsi], m_eta, b_eta

    def _trim(
        self, phi: np.ndarray, theta: np.ndarray, m: list[np.ndarray], rates: tuple[np.ndarray, ...]
    ) -> list[np.ndarray]:
        """:meth:`FastQP._trim` on rows."""
        f = self._f
        r0, r1, r2 = rates
        m00, m01, m02, m10, m11, m12, m20, m21, m22 = m
        v0 = m00 * r0 + m01 * r1 + m02 * r2
        v1 = m10 * r0 + m11 * r1 + m12 * r2
        v2 = m20 * r0 + m21 * r1 + m22 * r2
        if f._exact:
            sf, cf, sth, cth = np.sin(phi), np.cos(phi), np.sin(theta), np.cos(theta)
            cth = np.where(np.abs(cth) < 1e-6, np.copysign(1e-6, cth), cth)
            v0, v1, v2 = v0 - sth * v2, cf * v1 + sf * cth * v2, cf * cth * v2 - sf * v1
        ix, iy, iz = self.consts[:, 8:11].T
        return [-ix * v0, -iy * v1, -iz * v2]

    def _discrete(self, m: list[np.ndarray], b_r: list[np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
        """``A~`` (B, n_aug, n_aug) of every row and the rows that took their controller's expm."""
        f = self._f
        nb = len(m[0])
        x = np.stack(m, axis=1) * f.dt  # (B, 9)
        bmat = np.stack(b_r, axis=1).reshape(nb, 3, 3)
        big = np.zeros(nb, dtype=bool)
        if f._zoh:
            norm = _SQRT3 * np.sqrt(np.einsum("ij,ij->i", x, x))
            big = ~(norm <= SERIES_NORM_LIMIT)
            orders = np.searchsorted(self.order_limits, np.where(big, 0.0, norm), side="left")
            order = int(orders.max()) if nb else 0
            series = f._series[order]
        else:
            order, series = 1, f._series[0]
        x3 = x.reshape(nb, 3, 3)
        powers = np.empty((nb, 2 * (order + 1), 3, 3))
        powers[:, 0] = np.eye(3)
        if order >= 1:
            powers[:, 1] = x3
        for k in range(2, order + 1):
            np.matmul(powers[:, k - 1], x3, out=powers[:, k])
        np.matmul(powers[:, : order + 1], bmat[:, None], out=powers[:, order + 1 :])
        vals = np.matmul(series, powers.reshape(nb, 2 * (order + 1), 9)).reshape(nb, -1)
        a = np.repeat(self.template[None], nb, axis=0)
        flat = a.reshape(nb, -1)
        flat[:, self.a_index] = vals
        for i in np.flatnonzero(big).tolist():  # beyond the series: the row's own controller (expm)
            mi = tuple(float(v[i]) for v in m)
            bi = tuple(float(v[i]) for v in b_r)
            a[i] = self.mpcs[i].fast._discrete_expm(mi, bi)  # type: ignore[arg-type]
        return a, big

    def step(
        self,
        euler: np.ndarray,
        omega: np.ndarray,
        ref: tuple[np.ndarray, np.ndarray, np.ndarray],
        yaw_rate: np.ndarray,
        thrust: np.ndarray,
        big_omega: np.ndarray,
    ) -> np.ndarray:
        """One step of every row (:meth:`AttitudeMPC.step` with ``yaw_rate``): the moments (B, 3), N m.

        ``euler``, ``omega`` (B, 3) measured; ``ref`` the roll, pitch, yaw references (B,) each;
        ``yaw_rate``, ``thrust``, ``big_omega`` (B,).
        """
        roll, pitch, yaw = ref
        if self.compiled:
            free = self._compiled(euler, omega, ref, yaw_rate, big_omega, thrust)
        else:
            lo, hi = self._bounds(thrust)
            sol, worst, big = self._arrays(euler, omega, ref, yaw_rate, big_omega, lo, hi)
            free = (worst <= 0.0) & ~big
            u = self.u_prev - sol[:, :3]
            new_u = np.where(free[:, None], u, self.u_prev)
            if self.lag:
                self.acting = np.where(free[:, None], new_u + (self.acting - new_u) * self.alpha, self.acting)
            self.u_prev = new_u
        for i in np.flatnonzero(self.warm & free).tolist():  # no active constraint: no warm start left
            self.mpcs[i]._dual_prev = None
        self.warm &= ~free
        for i in np.flatnonzero(~free).tolist():
            self._object_step(i, euler[i], omega[i], roll[i], pitch[i], yaw[i], yaw_rate[i], thrust[i],
                              big_omega[i])  # fmt: skip
        return self.u_prev.copy()

    def _arrays(
        self,
        euler: np.ndarray,
        omega: np.ndarray,
        ref: tuple[np.ndarray, np.ndarray, np.ndarray],
        yaw_rate: np.ndarray,
        big_omega: np.ndarray,
        lo: np.ndarray,
        hi: np.ndarray,
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The unconstrained step as numpy arrays: ``H^-1 f``, the check's largest row, the expm rows."""
        f = self._f
        nb, n, n_aug = len(yaw_rate), self.n, self.n_aug
        phi, theta, psi = euler[:, 0], euler[:, 1], euler[:, 2]
        roll, pitch, yaw = ref
        eta, m, b_r = self._model(phi, theta, omega[:, 0], omega[:, 1], omega[:, 2], big_omega)
        # the output references of the ramp (a held yaw where the rate is 0: the same expression)
        pi, two_pi = math.pi, 2.0 * math.pi
        ramp = self.times[None, :] * yaw_rate[:, None] + yaw[:, None]
        yaw_k = psi[:, None] - (np.remainder(psi[:, None] - ramp + pi, two_pi) - pi)
        held = yaw_rate == 0.0
        if held.any():
            yaw_0 = psi - (np.remainder(psi - yaw + pi, two_pi) - pi)
            yaw_k = np.where(held[:, None], yaw_0[:, None], yaw_k)
        y_ref = np.empty((nb, n, 3))
        y_ref[:, :, 0], y_ref[:, :, 1], y_ref[:, :, 2] = roll[:, None], pitch[:, None], yaw_k
        target = np.zeros((nb, n_aug))
        turning = ~held if f._trim_target else np.zeros(nb, dtype=bool)
        if turning.any():
            z = np.zeros(nb)
            u_ss = self._trim(phi, theta, m, (z, z, yaw_rate))
            target[:, 5] = yaw_rate
            target[:, 6:9] = np.column_stack(u_ss)
            if self.lag:
                target[:, 9:12] = target[:, 6:9]
            target[~turning] = 0.0
        x0 = np.concatenate([np.column_stack([phi, eta[0], theta, eta[1], psi, eta[2]])]
                            + ([self.acting] if self.lag else []) + [self.u_prev], axis=1)  # fmt: skip
        tail = np.concatenate([self.u_prev, np.ones((nb, 1)), hi[:, None], lo[:, None]], axis=1)
        return self._condensed(m, b_r, x0, y_ref, target, tail)

    def _compiled(
        self,
        euler: np.ndarray,
        omega: np.ndarray,
        ref: tuple[np.ndarray, np.ndarray, np.ndarray],
        yaw_rate: np.ndarray,
        big_omega: np.ndarray,
        thrust: np.ndarray,
    ) -> np.ndarray:
        """The unconstrained step by :mod:`radarfly.control.mpc.batch_kernel`; the rows it applied.

        Where the optimum meets every constraint its first move is applied in place (``u_prev``,
        ``acting``); the other rows are left to their objects.
        """
        f = self._f
        nb, n, n_aug = len(yaw_rate), self.n, self.n_aug
        m, b_r = np.empty((nb, 9)), np.empty((nb, 9))
        x0, target, tail = np.empty((nb, n_aug)), np.empty((nb, n_aug)), np.empty((nb, 6))
        y_ref = np.empty((nb, 3 * n))
        batch_kernel.row_inputs(
            np.ascontiguousarray(euler), np.ascontiguousarray(omega), np.column_stack([*ref, yaw_rate]),
            np.ascontiguousarray(big_omega, dtype=float), self.acting, self.u_prev,
            np.ascontiguousarray(thrust, dtype=float), self.motor_set, f._motors, self.consts, self.times,
            f._exact, f._trim_target, self.lag, m, b_r, x0, y_ref, target, tail,
        )  # fmt: skip
        sol, worst, big = np.empty((nb, 3 * n)), np.empty(nb), np.zeros(nb, dtype=bool)
        free = np.empty(nb, dtype=np.bool_)
        batch_kernel.condense_rows(
            m, b_r, x0, y_ref, target, tail, f.dt, f._zoh, SERIES_NORM_LIMIT, self.order_limits, self.series,
            self.template, self.a_index, n, self.gather, self.ref_index, *self._sparse("w_sqrt"), self.btb,
            *self._sparse("check"), sol, worst, big, self.u_prev, self.acting, self.alpha_flat, self.lag,
            free,
        )  # fmt: skip
        return free

    def _sparse(self, name: str) -> tuple[np.ndarray, np.ndarray, int]:
        """The rows' matrix ``name`` (B, R, C) as its nonzero pattern (k, 2), values (B, k) and R (cached)."""
        cached = self._patterns.get(name)
        if cached is None:
            mats = vars(self)[name]
            pat = np.argwhere(np.any(mats != 0.0, axis=0)).astype(np.int64)  # row-major
            vals = np.ascontiguousarray(mats[:, pat[:, 0], pat[:, 1]])
            cached = self._patterns[name] = (pat, vals, int(mats.shape[1]))
        return cached

    def _condensed(
        self,
        m: list[np.ndarray],
        b_r: list[np.ndarray],
        x0: np.ndarray,
        y_ref: np.ndarray,
        target: np.ndarray,
        tail: np.ndarray,
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``H^-1 f`` of every row, its check's largest row and the rows that took expm (numpy arrays)."""
        nb, n, n_aug = len(x0), self.n, self.n_aug
        a, big = self._discrete(m, b_r)
        # Z_0 = [B~, x~0], Z_k = A~^k Z_0
        zs = np.empty((nb, n + 1, n_aug, N_INPUT + 1))
        zs[:, 0, :, :N_INPUT] = a[:, :, n_aug - N_INPUT :]
        zs[:, 0, :, N_INPUT] = x0
        power = a
        for k in range(1, n + 1):
            zs[:, k] = np.matmul(power, zs[:, 0])
            if k < n:
                power = np.matmul(power, a)
        buf = np.zeros((nb, self.z_size + 1))
        buf[:, : self.z_size] = zs.reshape(nb, -1)
        gathered = buf[:, self.gather]  # (B, kept rows, 3N + 1)
        x_ref = np.zeros((nb, gathered.shape[1]))
        x_ref[:, -n_aug:] = target
        x_ref[:, self.ref_index] = y_ref.reshape(nb, -1)
        gathered[:, :, 3 * n] -= x_ref
        top = np.matmul(self.w_sqrt, gathered)
        ef = np.concatenate([top, self.bottom], axis=1)
        hf = np.matmul(ef.transpose(0, 2, 1), ef)
        hess, lin = hf[:, : 3 * n, : 3 * n], hf[:, 3 * n, : 3 * n]
        sol = self._solve(hess, lin)
        # the check of FastQP._precompute_check: z = [H^-1 f; u_prev; 1; hi; lo]
        zc = np.concatenate([sol, tail], axis=1)
        worst = np.matmul(self.check, zc[:, :, None])[:, :, 0].max(axis=1) if nb else np.zeros(0)
        return sol, worst, big

    def _solve(self, hess: np.ndarray, lin: np.ndarray) -> np.ndarray:
        """``H^-1 f`` of every row (NaN rows where the batch's solve fails: their objects decide)."""
        try:
            return np.linalg.solve(hess, lin[:, :, None])[:, :, 0]
        except np.linalg.LinAlgError:
            return np.full(lin.shape, np.nan)

    def _bounds(self, thrust: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The motor-set bounds ``lo``, ``hi`` of the check (:meth:`FastQP._bounds`; zeros for ``box``)."""
        f = self._f
        if not f._motors:
            return np.zeros(len(thrust)), np.zeros(len(thrust))
        a_min, a_max, four_ct, lo2, hi2, span = self.motor_set.T
        finite = np.isfinite(thrust)
        a_raw = np.where(finite, thrust / four_ct, 0.5 * (lo2 + hi2))
        a = np.where(a_raw < a_min, a_min, np.where(a_raw > a_max, a_max, a_raw))
        return (lo2 - a) / span, (hi2 - a) / span

    def _object_step(
        self,
        i: int,
        euler: np.ndarray,
        omega: np.ndarray,
        roll: float,
        pitch: float,
        yaw: float,
        yaw_rate: float,
        thrust: float,
        big_omega: float,
    ) -> None:
        """Row ``i`` stepped by its own controller (an active constraint: DAQP, as the single flight)."""
        mpc = self.mpcs[i]
        fast = mpc.fast
        fast.u_prev = (float(self.u_prev[i, 0]), float(self.u_prev[i, 1]), float(self.u_prev[i, 2]))
        fast.acting = (float(self.acting[i, 0]), float(self.acting[i, 1]), float(self.acting[i, 2]))
        state = QuadState(np.zeros(3), np.zeros(3), euler.copy(), omega.copy())
        data = mpc._ramp(state, float(roll), float(pitch), float(yaw), float(yaw_rate), float(thrust),
                         float(big_omega))  # fmt: skip
        self.u_prev[i] = mpc._advance(data, time.perf_counter())
        self.acting[i] = fast.acting
        self.warm[i] = mpc._dual_prev is not None
        self.qp_rows += 1


__all__ = ["BatchAttitudeMPC", "shares_constants"]
