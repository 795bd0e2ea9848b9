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

try:  # pragma: no cover - which branch runs depends on the environment
    import numba

    AVAILABLE = True
except ImportError:  # pragma: no cover
    numba = None
    AVAILABLE = False


def _rows(
    m: np.ndarray, b_r: np.ndarray, x0: np.ndarray, y_ref: np.ndarray, target: np.ndarray, tail: np.ndarray,
    dt: float, zoh: bool, norm_limit: float, limits: np.ndarray, series: np.ndarray, template: np.ndarray,
    a_index: np.ndarray, n: int, gather: np.ndarray, ref_index: np.ndarray, w_sqrt: np.ndarray,
    btb: np.ndarray, check: np.ndarray, sol: np.ndarray, worst: np.ndarray, big: np.ndarray,
) -> None:  # fmt: skip
    """Every row's ``H^-1 f`` into ``sol`` (B, 3N) and its check's largest row into ``worst`` (B,).

    ``m``, ``b_r`` (B, 9) the rate model, ``x0`` (B, n_aug), ``y_ref`` (B, 3N), ``target`` (B, n_aug),
    ``tail`` (B, 6) the check's ``[u_prev, 1, hi, lo]``; ``series`` (K + 1, rows, 2 (K + 1)) the series
    matrices per order, zero-padded; ``btb`` the constant ``R`` block of ``[E, e0]' [E, e0]``; ``big`` is
    set where the row needs expm (its outputs NaN). Plain loops: the matrices are a few dozen wide.
    """
    nb, n_aug = m.shape[0], template.shape[0]
    n_du = 3 * n
    z_size = (n + 1) * n_aug * 4
    rows, cols = gather.shape
    n_w = w_sqrt.shape[0]
    n_ser = series.shape[1]
    s3 = math.sqrt(3.0)
    pw = np.empty((series.shape[2], 9))
    a = np.empty(n_aug * n_aug)
    power = np.empty((n_aug, n_aug))
    nxt = np.empty((n_aug, n_aug))
    buf = np.zeros(z_size + 1)
    g = np.empty((rows, cols))
    top = np.empty((n_w, cols))
    h = np.empty((n_du, n_du))
    f = np.empty(n_du)
    for i in range(nb):
        x = m[i] * dt
        order = 1
        if zoh:
            norm = s3 * math.sqrt(np.sum(x * x))
            if not norm <= norm_limit:
                big[i] = True
                sol[i, :] = np.nan
                worst[i] = np.nan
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
        for r in range(n_ser):
            for e in range(9):
                acc = 0.0
                for k in range(2 * k_pow):
                    acc += series[sk, r, k] * pw[k, e]
                a[a_index[9 * r + e]] = acc
        a2 = a.reshape(n_aug, n_aug)
        # Z_0 = [B~, x~0], Z_k = A~^k Z_0 into the buffer
        for r in range(n_aug):
            for c in range(3):
                buf[4 * r + c] = a2[r, n_aug - 3 + c]
            buf[4 * r + 3] = x0[i, r]
        power[:, :] = a2
        for k in range(1, n + 1):
            base = k * n_aug * 4
            for r in range(n_aug):
                for c in range(4):
                    acc = 0.0
                    for q in range(n_aug):
                        acc += power[r, q] * buf[4 * q + c]
                    buf[base + 4 * r + c] = acc
            if k < n:
                for r in range(n_aug):
                    for c in range(n_aug):
                        acc = 0.0
                        for q in range(n_aug):
                            acc += power[r, q] * a2[q, c]
                        nxt[r, c] = acc
                power[:, :] = nxt
        for r in range(rows):
            for c in range(cols):
                g[r, c] = buf[gather[r, c]]
        for r in range(rows - n_aug, rows):
            g[r, n_du] -= target[i, r - rows + n_aug]
        for j in range(ref_index.shape[0]):
            g[ref_index[j], n_du] -= y_ref[i, j]
        # [E, e0] = [W^(1/2) [Gamma, free]; R^(1/2), 0]: H = top' top + R, f = top' e0
        for r in range(n_w):
            for c in range(cols):
                acc = 0.0
                for q in range(rows):
                    acc += w_sqrt[r, q] * g[q, c]
                top[r, c] = acc
        for r in range(n_du):
            for c in range(r, n_du):
                acc = btb[r, c]
                for q in range(n_w):
                    acc += top[q, r] * top[q, c]
                h[r, c] = acc
                h[c, r] = acc
            acc = 0.0
            for q in range(n_w):
                acc += top[q, r] * top[q, n_du]
            f[r] = acc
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
            for r in range(c + 1, n_du):
                acc = h[r, c]
                for q in range(c):
                    acc -= h[r, q] * h[c, q]
                h[r, c] = acc / d
        if not ok:
            sol[i, :] = np.nan
            worst[i] = np.nan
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
        best = -np.inf
        for r in range(check.shape[0]):
            acc = 0.0
            for c in range(n_du):
                acc += check[r, c] * sol[i, c]
            for c in range(6):
                acc += check[r, n_du + c] * tail[i, c]
            if acc != acc:
                best = np.nan
                break
            if acc > best:
                best = acc
        worst[i] = best


if AVAILABLE:
    condense_rows = numba.njit(cache=True)(_rows)
else:  # pragma: no cover
    condense_rows = _rows

__all__ = ["AVAILABLE", "condense_rows"]
