"""The batched plant's control period as one compiled loop (numba), when numba is installed.

:meth:`radarfly.sim.batch.BatchPlant.advance` is the specification: per sub-step the delay line, the
gusts, the clamp, the motor lag and RK4 (or Euler) of :func:`radarfly.sim.batch.derivative_batch`, row
by row. :func:`advance_rows` runs the same scalar operations in the same order for every row in one
compiled call (numba's default floating point: no fast-math, no reassociation), so the states equal the
array path's to roundoff (tested to 1e-12). Without numba (the ``fast`` extra) :data:`AVAILABLE` is
False and the plant uses its numpy path.
"""

from __future__ import annotations

import math

import numpy as np

from radarfly.runtime.jit import AVAILABLE
from radarfly.runtime.jit import jit as _jit


def _derivative(
    x: np.ndarray, i: int, u1: float, u2: float, u3: float, u4: float, bo: float,
    c: np.ndarray, ext: np.ndarray, out: np.ndarray,
) -> None:  # fmt: skip
    """Row ``i`` of :func:`radarfly.sim.batch.derivative_batch` into ``out`` (12,); ``x`` is (12, B)."""
    vx, vy, vz = x[3, i], x[4, i], x[5, i]
    phi, theta, psi = x[6, i], x[7, i], x[8, i]
    p, q, r = x[9, i], x[10, i], x[11, i]
    m, g, jtp, ixx, iyy, izz = c[0, i], c[1, i], c[5, i], c[6, i], c[7, i], c[8, i]
    fx, fy, fz = ext[0], ext[1], ext[2]
    wx, wy, wz = ext[3], ext[4], ext[5]
    dx, dy, dz = ext[6], ext[7], ext[8]
    cf, sf = math.cos(phi), math.sin(phi)
    cth, sth = math.cos(theta), math.sin(theta)
    cp, sp = math.cos(psi), math.sin(psi)
    cp_sth, sp_sth = cp * sth, sp * sth
    r11, r12, r13 = cp * cth, cp_sth * sf - sp * cf, cp_sth * cf + sp * sf
    r21, r22, r23 = sp * cth, sp_sth * sf + cp * cf, sp_sth * cf - cp * sf
    r31, r32, r33 = -sth, cth * sf, cth * cf
    ub = r11 * vx + r21 * vy + r31 * vz
    vb = r12 * vx + r22 * vy + r32 * vz
    wb = r13 * vx + r23 * vy + r33 * vz
    fx = fx - dx * (vx - wx)
    fy = fy - dy * (vy - wy)
    fz = fz - dz * (vz - wz)
    fbx = (r11 * fx + r21 * fy + r31 * fz) / m
    fby = (r12 * fx + r22 * fy + r32 * fz) / m
    fbz = (r13 * fx + r23 * fy + r33 * fz) / m
    du = vb * r - wb * q + g * sth + fbx
    dv = wb * p - ub * r - g * cth * sf + fby
    dw = ub * q - vb * p - g * cth * cf + u1 / m + fbz
    ax_b = du + (q * wb - r * vb)
    ay_b = dv + (r * ub - p * wb)
    az_b = dw + (p * vb - q * ub)
    out[0], out[1], out[2] = vx, vy, vz
    out[3] = r11 * ax_b + r12 * ay_b + r13 * az_b
    out[4] = r21 * ax_b + r22 * ay_b + r23 * az_b
    out[5] = r31 * ax_b + r32 * ay_b + r33 * az_b
    tan_theta = sth / cth
    yaw_part = sf * q + cf * r
    out[6], out[7], out[8] = p + yaw_part * tan_theta, cf * q - sf * r, yaw_part / cth
    out[9] = ((iyy - izz) * q * r - jtp * q * bo + u2) / ixx
    out[10] = ((izz - ixx) * p * r + jtp * p * bo + u3) / iyy
    out[11] = ((ixx - iyy) * p * q + u4) / izz


def _advance_rows(
    xt: np.ndarray, mt: np.ndarray, lag: bool, alpha: np.ndarray, fifo: np.ndarray, head: int,
    w: np.ndarray, c: np.ndarray, xf: np.ndarray, base: np.ndarray, gust: np.ndarray, ga: np.ndarray,
    gc: np.ndarray, gusty: np.ndarray, draws: np.ndarray, n_sub: int, h: float, rk4: bool,
) -> int:  # fmt: skip
    """One control period of every row, in place; returns the delay line's new head.

    ``xt`` (12, B) states, ``mt`` (4, B) motor speeds (lag), ``fifo`` (n_delay, 4, B), ``w`` (4, B) the
    commands, ``c`` (12, B) the plant columns in :data:`COLUMNS` order, ``base`` (9, B) force, wind, drag,
    ``gust`` (B, 3) and ``ga``, ``gc`` (B,) its AR(1) factors, ``gusty`` the gusty rows, ``draws``
    (G, n_sub, 3) their normal draws.
    """
    nb = xt.shape[1]
    n_delay = fifo.shape[0]
    cmd = np.empty(4)
    ext = np.empty(9)
    k1, k2, k3, k4 = np.empty(12), np.empty(12), np.empty(12), np.empty(12)
    xs, x0 = np.empty((12, 1)), np.empty((12, 1))
    h2 = 0.5 * h
    for j in range(n_sub):
        for gi in range(gusty.shape[0]):
            i = gusty[gi]
            for a in range(3):
                gust[i, a] = ga[i] * gust[i, a] + gc[i] * draws[gi, j, a]
        hd = head
        for i in range(nb):
            for a in range(4):
                wa = w[a, i]
                if n_delay:
                    out = fifo[hd, a, i]
                    fifo[hd, a, i] = wa
                    wa = out
                lo, hi = c[10, i], c[11, i]
                cmd[a] = lo if wa < lo else (hi if wa > hi else wa)
            if lag:
                for a in range(4):
                    nxt = cmd[a] + (mt[a, i] - cmd[a]) * alpha[i]
                    cmd_a = 0.5 * (mt[a, i] + nxt)
                    mt[a, i] = nxt
                    cmd[a] = cmd_a
            w1, w2, w3, w4 = cmd[0], cmd[1], cmd[2], cmd[3]
            s1, s2, s3, s4 = w1 * w1, w2 * w2, w3 * w3, w4 * w4
            ct_arm = c[3, i]
            if xf[i]:
                u2, u3 = ct_arm * (s1 + s2 - s3 - s4), ct_arm * (s2 + s3 - s1 - s4)
            else:
                u2, u3 = ct_arm * (s2 - s4), ct_arm * (s3 - s1)
            u1, u4 = c[2, i] * (s1 + s2 + s3 + s4), c[4, i] * (-s1 + s2 - s3 + s4)
            bo = w1 - w2 + w3 - w4
            for a in range(9):
                ext[a] = base[a, i]
            if gusty.shape[0]:
                ext[3], ext[4], ext[5] = ext[3] + gust[i, 0], ext[4] + gust[i, 1], ext[5] + gust[i, 2]
            for a in range(12):
                xs[a, 0] = xt[a, i]
            if not rk4:
                _derivative(xs, 0, u1, u2, u3, u4, bo, c[:, i : i + 1], ext, k1)
                for a in range(12):
                    xt[a, i] = xs[a, 0] + h * k1[a]
                continue
            for a in range(12):
                x0[a, 0] = xs[a, 0]
            _derivative(x0, 0, u1, u2, u3, u4, bo, c[:, i : i + 1], ext, k1)
            for a in range(12):
                xs[a, 0] = x0[a, 0] + h2 * k1[a]
            _derivative(xs, 0, u1, u2, u3, u4, bo, c[:, i : i + 1], ext, k2)
            for a in range(12):
                xs[a, 0] = x0[a, 0] + h2 * k2[a]
            _derivative(xs, 0, u1, u2, u3, u4, bo, c[:, i : i + 1], ext, k3)
            for a in range(12):
                xs[a, 0] = x0[a, 0] + h * k3[a]
            _derivative(xs, 0, u1, u2, u3, u4, bo, c[:, i : i + 1], ext, k4)
            for a in range(12):
                xt[a, i] = x0[a, 0] + (h / 6.0) * (k1[a] + 2.0 * k2[a] + 2.0 * k3[a] + k4[a])
        if n_delay:
            head = (head + 1) % n_delay
    return head


def _suspects(xt: np.ndarray, lo: np.ndarray, hi: np.ndarray, out: np.ndarray) -> None:
    """Rows that may fail a guard: a non-finite state, a position outside ``[lo, hi]``, tilt past 90 deg."""
    for i in range(xt.shape[1]):
        total = 0.0
        for a in range(12):
            total += xt[a, i]
        bad = not math.isfinite(total)
        for a in range(3):
            if not (lo[i, a] <= xt[a, i] <= hi[i, a]):
                bad = True
        if not math.cos(xt[6, i]) * math.cos(xt[7, i]) > 0.0:
            bad = True
        out[i] = bad


#: The rows of the ``c`` argument of :func:`advance_rows`: the plant columns of ``_plant_columns``.
COLUMNS = ("m", "g", "ct", "ct_arm", "cq", "jtp", "ixx", "iyy", "izz", "_", "lo", "hi")

_derivative = _jit(_derivative)  # the compiled row is what the compiled loop calls
advance_rows = _jit(_advance_rows)
suspects = _jit(_suspects)

__all__ = ["AVAILABLE", "COLUMNS", "advance_rows", "suspects"]
