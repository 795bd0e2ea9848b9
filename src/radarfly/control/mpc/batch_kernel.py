"""The batched MPC's unconstrained step as one compiled loop over the rows (numba), when numba is installed.

For every row: the discretisation of its scheduled model (the series of
:meth:`radarfly.control.mpc.fast.FastQP._discrete` at the row's own order), the horizon's prediction, the
condensation of :meth:`FastQP._condense` into ``H`` and ``f``, ``H^-1 f`` and the largest row of the
feasibility check (:meth:`FastQP._precompute_check`). The array form in
:class:`radarfly.control.mpc.batch.BatchAttitudeMPC` is the specification (tested equal to 1e-12);
without numba :data:`AVAILABLE` is False and it runs instead.
"""

from __future__ import annotations

import math

import numpy as np

from radarfly.runtime.jit import AVAILABLE
from radarfly.runtime.jit import jit as _jit


def _rows(
    m: np.ndarray, b_r: np.ndarray, x0: np.ndarray, y_ref: np.ndarray, target: np.ndarray, tail: np.ndarray,
    dt: float, zoh: bool, norm_limit: float, limits: np.ndarray, series: np.ndarray, template: np.ndarray,
    a_index: np.ndarray, n: int, gather: np.ndarray, ref_index: np.ndarray, w_pat: np.ndarray,
    w_val: np.ndarray, n_w: int, btb: np.ndarray, c_pat: np.ndarray, c_val: np.ndarray, n_check: int,
    sol: np.ndarray, worst: np.ndarray, big: np.ndarray, u_prev: np.ndarray, acting: np.ndarray,
    alpha: np.ndarray, lag: bool, free: np.ndarray,
) -> None:  # fmt: skip
    """Every row's ``H^-1 f`` into ``sol`` (B, 3N) and its check's largest row into ``worst`` (B,).

    ``m``, ``b_r`` (B, 9) the rate model, ``x0`` (B, n_aug), ``y_ref`` (B, 3N), ``target`` (B, n_aug),
    ``tail`` (B, 6) the check's ``[u_prev, 1, hi, lo]``; ``series`` (K + 1, rows, 2 (K + 1)) the series
    matrices per order, zero-padded; ``W^(1/2)`` and the check matrix as their nonzero pattern ``(k, 2)``
    (row, column; the union over the rows, row-major) and each row's values ``(B, k)``; ``btb`` (B, 3N,
    3N) the constant ``R`` block of ``[E, e0]' [E, e0]``; ``big`` is
    set where the row needs expm (its outputs NaN). Where the optimum meets every constraint (``free``)
    its first move is applied to ``u_prev`` and, with the lag, ``acting`` (in place). Plain loops: the
    matrices are a few dozen wide.
    """
    nb, n_aug = m.shape[0], template.shape[0]
    n_du = 3 * n
    z_size = (n + 1) * n_aug * 4
    rows, cols = gather.shape
    n_ser = series.shape[1]
    s3 = math.sqrt(3.0)
    pw = np.empty((series.shape[2], 9))
    a = np.empty(n_aug * n_aug)
    buf = np.zeros(z_size + 1)
    g = np.empty((rows, cols))
    top = np.empty((n_w, cols))
    h = np.empty((n_du, n_du))
    f = np.empty(n_du)
    w_row = np.empty(n_check)
    x = np.empty(9)
    acc9 = np.empty(9)
    for i in range(nb):
        sq = 0.0
        for e in range(9):
            x[e] = m[i, e] * dt
            sq += x[e] * x[e]
        order = 1
        if zoh:
            norm = s3 * math.sqrt(sq)
            if not norm <= norm_limit:
                big[i] = True
                sol[i, :] = np.nan
                worst[i] = np.nan
                free[i] = False
                continue
            order = int(np.searchsorted(limits, norm))
        k_pow = order + 1
        # X^k and X^k B, k = 0..K, as rows of 9
        for e in range(9):
            pw[0, e] = 1.0 if e % 4 == 0 else 0.0
        for k in range(1, k_pow):
            for r in range(3):
                for c in range(3):
                    acc = 0.0
                    for q in range(3):
                        acc += pw[k - 1, 3 * r + q] * x[3 * q + c]
                    pw[k, 3 * r + c] = acc
        for k in range(k_pow):
            for r in range(3):
                for c in range(3):
                    acc = 0.0
                    for q in range(3):
                        acc += pw[k, 3 * r + q] * b_r[i, 3 * q + c]
                    pw[k_pow + k, 3 * r + c] = acc
        sk = order if zoh else 0
        a[:] = template.ravel()
        for r in range(n_ser):  # each entry's sum over k in order; the nine entries side by side
            for e in range(9):
                acc9[e] = 0.0
            for k in range(2 * k_pow):
                sv = series[sk, r, k]
                for e in range(9):
                    acc9[e] += sv * pw[k, e]
            for e in range(9):
                a[a_index[9 * r + e]] = acc9[e]
        a2 = a.reshape(n_aug, n_aug)
        # Z_0 = [B~, x~0], Z_k = A~^k Z_0 into the buffer
        for r in range(n_aug):
            for c in range(3):
                buf[4 * r + c] = a2[r, n_aug - 3 + c]
            buf[4 * r + 3] = x0[i, r]
        for k in range(1, n + 1):  # Z_k = A~ Z_(k-1) (the powers of A~ are not needed)
            base, prev = k * n_aug * 4, (k - 1) * n_aug * 4
            for r in range(n_aug):  # each sum over q in order; the four columns side by side
                z0 = z1 = z2 = z3 = 0.0
                for q in range(n_aug):
                    av, o = a2[r, q], prev + 4 * q
                    z0 += av * buf[o]
                    z1 += av * buf[o + 1]
                    z2 += av * buf[o + 2]
                    z3 += av * buf[o + 3]
                o = base + 4 * r
                buf[o], buf[o + 1], buf[o + 2], buf[o + 3] = z0, z1, z2, z3
        for r in range(rows):
            for c in range(cols):
                g[r, c] = buf[gather[r, c]]
        for r in range(rows - n_aug, rows):
            g[r, n_du] -= target[i, r - rows + n_aug]
        for j in range(ref_index.shape[0]):
            g[ref_index[j], n_du] -= y_ref[i, j]
        # [E, e0] = [W^(1/2) [Gamma, free]; R^(1/2), 0]: H = top' top + R, f = top' e0
        top[:, :] = 0.0
        for j in range(w_pat.shape[0]):  # the nonzeros of W^(1/2), row-major: the dense sums' order
            r, q, wv = w_pat[j, 0], w_pat[j, 1], w_val[i, j]
            for c in range(cols):
                top[r, c] += wv * g[q, c]
        for r in range(n_du):  # each sum over q in order (from R's entry); a row's entries side by side
            for c in range(r, n_du):
                h[r, c] = btb[i, r, c]
            f[r] = 0.0
            for q in range(n_w):
                tq = top[q, r]
                for c in range(r, n_du):
                    h[r, c] += tq * top[q, c]
                f[r] += tq * top[q, n_du]
            for c in range(r + 1, n_du):
                h[c, r] = h[r, c]
        # Cholesky H = L L' in place (lower triangle), then L L' s = f
        ok = True
        for c in range(n_du):
            d = h[c, c]
            for q in range(c):
                d -= h[c, q] * h[c, q]
            if not d > 0.0:
                ok = False
                break
            d = math.sqrt(d)
            h[c, c] = d
            for q in range(c):  # each entry's sum over q in order; the column's entries side by side
                hcq = h[c, q]
                for r in range(c + 1, n_du):
                    h[r, c] -= h[r, q] * hcq
            for r in range(c + 1, n_du):
                h[r, c] = h[r, c] / d
        if not ok:
            sol[i, :] = np.nan
            worst[i] = np.nan
            free[i] = False
            continue
        for r in range(n_du):
            acc = f[r]
            for q in range(r):
                acc -= h[r, q] * sol[i, q]
            sol[i, r] = acc / h[r, r]
        for r in range(n_du - 1, -1, -1):
            acc = sol[i, r]
            for q in range(r + 1, n_du):
                acc -= h[q, r] * sol[i, q]
            sol[i, r] = acc / h[r, r]
        for r in range(n_check):
            w_row[r] = 0.0
        for j in range(c_pat.shape[0]):
            r, c = c_pat[j, 0], c_pat[j, 1]
            w_row[r] += c_val[i, j] * (sol[i, c] if c < n_du else tail[i, c - n_du])
        best = -np.inf
        for r in range(n_check):
            acc = w_row[r]
            if acc != acc:
                best = np.nan
                break
            if acc > best:
                best = acc
        worst[i] = best
        free[i] = best <= 0.0
        if best <= 0.0:  # the unconstrained optimum is the QP's: apply its first move
            for ax in range(3):
                u = u_prev[i, ax] - sol[i, ax]
                u_prev[i, ax] = u
                if lag:
                    acting[i, ax] = u + (acting[i, ax] - u) * alpha[i]


def _inputs(
    euler: np.ndarray, omega: np.ndarray, ref: np.ndarray, big_omega: np.ndarray, acting: np.ndarray,
    u_prev: np.ndarray, thrust: np.ndarray, motor_set: np.ndarray, motors: bool, consts: np.ndarray,
    times: np.ndarray, exact: bool, trim: bool, lag: bool, m: np.ndarray, b_r: np.ndarray, x0: np.ndarray,
    y_ref: np.ndarray, target: np.ndarray, tail: np.ndarray,
) -> None:  # fmt: skip
    """The per-row inputs of :func:`_rows` (``BatchAttitudeMPC``'s model, ramp, target and tail).

    ``ref`` (B, 4): roll, pitch, yaw references and the yaw rate; ``thrust`` (B,) and ``motor_set`` (B, 6)
    give the check's motor-set bounds (``FastQP._bounds``; zeros for ``box``, ``motors`` False);
    ``consts`` (B, 11): the inertia terms (5), the inverse inertia (3) and the inertia (3) of each row.
    """
    n = times.shape[0]
    pi, two_pi = math.pi, 2.0 * math.pi
    for i in range(euler.shape[0]):
        jx, jy, a1, a2, a3h = consts[i, 0], consts[i, 1], consts[i, 2], consts[i, 3], consts[i, 4]
        i0, i1, i2 = consts[i, 5], consts[i, 6], consts[i, 7]
        ix, iy, iz = consts[i, 8], consts[i, 9], consts[i, 10]
        phi, theta, psi = euler[i, 0], euler[i, 1], euler[i, 2]
        p, q, r = omega[i, 0], omega[i, 1], omega[i, 2]
        bo = big_omega[i]
        mb = (0.0, -jx * bo, a1 * q, jy * bo, 0.0, a2 * p, a3h * q, a3h * p, 0.0)
        sf, cf = math.sin(phi), math.cos(phi)
        sth, cth = math.sin(theta), math.cos(theta)
        if abs(cth) < 1e-6:
            cth = math.copysign(1e-6, cth)
        sec = 1.0 / cth
        tth = sth * sec
        tan_theta = sth / cth
        yaw_part = sf * q + cf * r
        dphi, dtheta, dpsi = p + yaw_part * tan_theta, cf * q - sf * r, yaw_part / cth
        if exact:
            w = (1.0, sf * tth, cf * tth, 0.0, cf, -sf, 0.0, sf * sec, cf * sec)
            wi = (1.0, 0.0, -sth, 0.0, cf, sf * cth, 0.0, -sf, cf * cth)
            sec2 = sec * sec
            wd = (
                0.0, dphi * cf * tth + dtheta * sf * sec2, -dphi * sf * tth + dtheta * cf * sec2,
                0.0, -dphi * sf, -dphi * cf,
                0.0, dphi * cf * sec + dtheta * sf * sth * sec2, -dphi * sf * sec + dtheta * cf * sth * sec2,
            )  # fmt: skip
            for rr in range(3):
                for cc in range(3):
                    acc = w[3 * rr] * mb[cc] + w[3 * rr + 1] * mb[3 + cc] + w[3 * rr + 2] * mb[6 + cc]
                    b_r[i, 3 * rr + cc] = acc + wd[3 * rr + cc]  # (W M_b + W'), times W^-1 below
            for rr in range(3):
                t0, t1, t2 = b_r[i, 3 * rr], b_r[i, 3 * rr + 1], b_r[i, 3 * rr + 2]
                for cc in range(3):
                    m[i, 3 * rr + cc] = t0 * wi[cc] + t1 * wi[3 + cc] + t2 * wi[6 + cc]
            b_r[i, 0], b_r[i, 1], b_r[i, 2] = w[0] * i0, w[1] * i1, w[2] * i2
            b_r[i, 3], b_r[i, 4], b_r[i, 5] = 0.0, w[4] * i1, w[5] * i2
            b_r[i, 6], b_r[i, 7], b_r[i, 8] = 0.0, w[7] * i1, w[8] * i2
        else:
            for e in range(9):
                m[i, e] = mb[e]
                b_r[i, e] = 0.0
            b_r[i, 0], b_r[i, 4], b_r[i, 8] = i0, i1, i2
        roll, pitch, yaw, rate = ref[i, 0], ref[i, 1], ref[i, 2], ref[i, 3]
        for k in range(n):
            y_ref[i, 3 * k], y_ref[i, 3 * k + 1] = roll, pitch
            if rate == 0.0:
                y_ref[i, 3 * k + 2] = psi - ((psi - yaw + pi) % two_pi - pi)
            else:
                y_ref[i, 3 * k + 2] = psi - ((psi - (times[k] * rate + yaw) + pi) % two_pi - pi)
        for e in range(target.shape[1]):
            target[i, e] = 0.0
        if trim and rate != 0.0:
            v0 = m[i, 2] * rate
            v1 = m[i, 5] * rate
            v2 = m[i, 8] * rate
            v0 = m[i, 0] * 0.0 + m[i, 1] * 0.0 + v0
            v1 = m[i, 3] * 0.0 + m[i, 4] * 0.0 + v1
            v2 = m[i, 6] * 0.0 + m[i, 7] * 0.0 + v2
            if exact:
                v0, v1, v2 = v0 - sth * v2, cf * v1 + sf * cth * v2, cf * cth * v2 - sf * v1
            target[i, 5] = rate
            target[i, 6], target[i, 7], target[i, 8] = -ix * v0, -iy * v1, -iz * v2
            if lag:
                target[i, 9], target[i, 10], target[i, 11] = -ix * v0, -iy * v1, -iz * v2
        x0[i, 0], x0[i, 1], x0[i, 2], x0[i, 3], x0[i, 4], x0[i, 5] = phi, dphi, theta, dtheta, psi, dpsi
        o = 6
        if lag:
            x0[i, 6], x0[i, 7], x0[i, 8] = acting[i, 0], acting[i, 1], acting[i, 2]
            o = 9
        x0[i, o], x0[i, o + 1], x0[i, o + 2] = u_prev[i, 0], u_prev[i, 1], u_prev[i, 2]
        tail[i, 0], tail[i, 1], tail[i, 2] = u_prev[i, 0], u_prev[i, 1], u_prev[i, 2]
        lo = hi = 0.0
        if motors:
            a_min, a_max, four_ct, lo2, hi2, span = (
                motor_set[i, 0], motor_set[i, 1], motor_set[i, 2], motor_set[i, 3], motor_set[i, 4],
                motor_set[i, 5],
            )  # fmt: skip
            th = thrust[i]
            a_raw = th / four_ct if math.isfinite(th) else 0.5 * (lo2 + hi2)
            a = a_min if a_raw < a_min else (a_max if a_raw > a_max else a_raw)
            lo, hi = (lo2 - a) / span, (hi2 - a) / span
        tail[i, 3], tail[i, 4], tail[i, 5] = 1.0, hi, lo


condense_rows = _jit(_rows)
row_inputs = _jit(_inputs)

__all__ = ["AVAILABLE", "condense_rows", "row_inputs"]
