"""The inversion of the array forms as one compiled loop over the rows (numba), when numba is installed.

:func:`rows_thrust_and_attitude` is :func:`radarfly.control.position.thrust_and_attitude` (the
specification) row by row, the same scalar operations in its order; without numba :data:`AVAILABLE` is
False and :func:`radarfly.control.batch.thrust_and_attitude_batch` uses its numpy path.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from radarfly.control.mpc import batch_kernel as mpc_kernel
from radarfly.control.position import invert_acceleration
from radarfly.runtime.jit import AVAILABLE
from radarfly.runtime.jit import jit as _jit


def _rows(v: np.ndarray, yaw: np.ndarray, lim: np.ndarray, out: np.ndarray, flags: np.ndarray) -> None:
    """Every row's ``(U1, phi, theta)`` into ``out`` (B, 3) and ``(limited_h, limited_v)`` into ``flags``.

    ``v`` (B, 3), ``yaw`` (B,), ``lim`` (B, 7): mass, g, tan_tilt_max, min_lift_acc, u1_min, u1_max,
    tilt_lift.
    """
    for i in range(v.shape[0]):
        u1, phi, theta, limited_h, limited_v = _invert(
            v[i, 0], v[i, 1], v[i, 2], yaw[i], lim[i, 0], lim[i, 1], lim[i, 2], lim[i, 3], lim[i, 4],
            lim[i, 5], lim[i, 6],
        )  # fmt: skip
        out[i, 0], out[i, 1], out[i, 2] = u1, phi, theta
        flags[i, 0], flags[i, 1] = limited_h, limited_v


def _clip(x: float, lo: float, hi: float) -> float:
    """``min(max(x, lo), hi)`` with numpy's clip semantics (NaN stays NaN)."""
    y = lo if lo > x else x
    return hi if hi < y else y


def _lqr_law(
    x: np.ndarray, rpos: np.ndarray, rvel: np.ndarray, racc: np.ndarray, pem: np.ndarray, kx: np.ndarray,
    ky: np.ndarray, kz: np.ndarray, int_max: np.ndarray, g: np.ndarray, mass: np.ndarray, hover: np.ndarray,
    acting: np.ndarray, z: np.ndarray, freeze: np.ndarray, integral: bool, lag: bool, dt: float,
    v: np.ndarray,
) -> None:  # fmt: skip
    """The desired acceleration of :meth:`radarfly.control.batch.BatchLQR.step_arrays` into ``v`` (B, 3).

    Advances the integrals ``z`` (B, 3) in place. The operations of the array form, row by row.
    """
    for i in range(x.shape[0]):
        e0, e1, e2 = x[i, 0] - rpos[i, 0], x[i, 1] - rpos[i, 1], x[i, 2] - rpos[i, 2]
        n = math.sqrt(e0 * e0 + e1 * e1 + e2 * e2)
        clamped = not n <= pem[i]
        if clamped:
            f = pem[i] / n
            e0, e1, e2 = e0 * f, e1 * f, e2 * f
        ev0, ev1, ev2 = x[i, 3] - rvel[i, 0], x[i, 4] - rvel[i, 1], x[i, 5] - rvel[i, 2]
        if integral:
            if not (freeze[i, 0] or clamped):
                z[i, 0] = _clip(z[i, 0] + e0 * dt, -int_max[i, 0], int_max[i, 0])
            if not (freeze[i, 1] or clamped):
                z[i, 1] = _clip(z[i, 1] + e1 * dt, -int_max[i, 1], int_max[i, 1])
            if not (freeze[i, 2] or clamped):
                z[i, 2] = _clip(z[i, 2] + e2 * dt, -int_max[i, 2], int_max[i, 2])
        yaw = x[i, 8]
        cy, sy = math.cos(yaw), math.sin(yaw)
        ex_h, ey_h = cy * e0 + sy * e1, -sy * e0 + cy * e1
        vx_h, vy_h = cy * ev0 + sy * ev1, -sy * ev0 + cy * ev1
        zx_h, zy_h = cy * z[i, 0] + sy * z[i, 1], -sy * z[i, 0] + cy * z[i, 1]
        ix = kx[i, 4] * zx_h if integral else 0.0
        iy = ky[i, 4] * zy_h if integral else 0.0
        iz = kz[i, 2] * z[i, 2] if integral else 0.0
        gi = g[i]
        dax = -gi * (kx[i, 0] * ex_h + kx[i, 1] * vx_h + ix) / kx[i, 2]
        day = -gi * (ky[i, 0] * ey_h + ky[i, 1] * vy_h + iy) / ky[i, 2]
        lag_z = kz[i, kz.shape[1] - 1] * (acting[i, 0] - hover[i]) if lag else 0.0
        daz = -(kz[i, 0] * e2 + kz[i, 1] * ev2 + iz + lag_z) / mass[i]
        v[i, 0] = racc[i, 0] + cy * dax - sy * day
        v[i, 1] = racc[i, 1] + sy * dax + cy * day
        v[i, 2] = racc[i, 2] + daz


def _lqr_moments(
    x: np.ndarray, att: np.ndarray, ryaw: np.ndarray, rrate: np.ndarray, kx: np.ndarray, ky: np.ndarray,
    kyaw: np.ndarray, acting: np.ndarray, alpha: np.ndarray, lag: bool, mix: np.ndarray, xf: np.ndarray,
    moments: np.ndarray, yaw_r: np.ndarray, speeds: np.ndarray,
) -> None:  # fmt: skip
    """The attitude law, motor-lag terms and mixer of ``BatchLQR.step_arrays`` (``att``: U1, phi, theta).

    ``mix`` (B, 6): 4 ct, 4 cq, 2 ct arm, 4 ct moment arm, omega_min^2, omega_max^2.
    """
    pi, two_pi = math.pi, 2.0 * math.pi
    for i in range(x.shape[0]):
        phi, theta, yaw = x[i, 6], x[i, 7], x[i, 8]
        p, q, r = x[i, 9], x[i, 10], x[i, 11]
        sf, cf, sth, cth = math.sin(phi), math.cos(phi), math.sin(theta), math.cos(theta)
        tan_theta = sth / cth
        yaw_part = sf * q + cf * r
        d0, d1, d2 = p + yaw_part * tan_theta, cf * q - sf * r, yaw_part / cth
        u1 = att[i, 0]
        u2 = -ky[i, 2] * (phi - att[i, 1]) - ky[i, 3] * d0
        u3 = -kx[i, 2] * (theta - att[i, 2]) - kx[i, 3] * d1
        yr = yaw + ((ryaw[i] - yaw + pi) % two_pi - pi)
        u4 = -kyaw[i, 0] * (yaw - yr) - kyaw[i, 1] * (d2 - rrate[i])
        if lag:
            u2 = u2 - ky[i, ky.shape[1] - 1] * acting[i, 1]
            u3 = u3 - kx[i, kx.shape[1] - 1] * acting[i, 2]
            u4 = u4 - kyaw[i, kyaw.shape[1] - 1] * acting[i, 3]
            al = alpha[i]
            acting[i, 0] = u1 + (acting[i, 0] - u1) * al
            acting[i, 1] = u2 + (acting[i, 1] - u2) * al
            acting[i, 2] = u3 + (acting[i, 2] - u3) * al
            acting[i, 3] = u4 + (acting[i, 3] - u4) * al
        moments[i, 0], moments[i, 1], moments[i, 2] = u2, u3, u4
        yaw_r[i] = yr
        a, d = u1 / mix[i, 0], u4 / mix[i, 1]
        if xf[i]:
            bx, cx = u2 / mix[i, 3], u3 / mix[i, 3]
            w0, w1, w2, w3 = a + bx - cx - d, a + bx + cx + d, a - bx + cx - d, a - bx - cx + d
        else:
            bp, cp = u2 / mix[i, 2], u3 / mix[i, 2]
            w0, w1, w2, w3 = a - cp - d, a + bp + d, a + cp - d, a - bp + d
        lo, hi = mix[i, 4], mix[i, 5]
        speeds[i, 0] = math.sqrt(_clip(w0, lo, hi))
        speeds[i, 1] = math.sqrt(_clip(w1, lo, hi))
        speeds[i, 2] = math.sqrt(_clip(w2, lo, hi))
        speeds[i, 3] = math.sqrt(_clip(w3, lo, hi))


def _pid_outer(
    x: np.ndarray, rpos: np.ndarray, rvel: np.ndarray, racc: np.ndarray, pem: np.ndarray, pos_k: np.ndarray,
    zpos: np.ndarray, freeze: np.ndarray, int_max: np.ndarray, dt_o: float, v: np.ndarray,
) -> None:  # fmt: skip
    """The desired acceleration of ``BatchPID._outer`` into ``v`` (B, 3); advances ``zpos`` in place."""
    for i in range(x.shape[0]):
        e0, e1, e2 = x[i, 0] - rpos[i, 0], x[i, 1] - rpos[i, 1], x[i, 2] - rpos[i, 2]
        n = math.sqrt(e0 * e0 + e1 * e1 + e2 * e2)
        clamped = not n <= pem[i]
        if clamped:
            f = pem[i] / n
            e0, e1, e2 = e0 * f, e1 * f, e2 * f
        kp, kd, ki, m = pos_k[i, 0], pos_k[i, 1], pos_k[i, 2], int_max[i]
        e = (e0, e1, e2)
        for a in range(3):
            de = x[i, 3 + a] - rvel[i, a]
            v[i, a] = racc[i, a] - kd * de - kp * e[a] - ki * zpos[i, a]
            if not (freeze[i, a] or clamped):
                zpos[i, a] = _clip(zpos[i, a] + e[a] * dt_o, -m, m)


def _pid_inner(
    x: np.ndarray, held: np.ndarray, rrate: np.ndarray, att_k: np.ndarray, sw: np.ndarray,
    inertia: np.ndarray, int_max: np.ndarray, zatt: np.ndarray, dt: float, mix: np.ndarray, xf: np.ndarray,
    moments: np.ndarray, speeds: np.ndarray,
) -> None:  # fmt: skip
    """The attitude loop and mixer of ``BatchPID.step_arrays`` (``held``: U1 and the angle references)."""
    for i in range(x.shape[0]):
        phi, theta = x[i, 6], x[i, 7]
        p, q, r = x[i, 9], x[i, 10], x[i, 11]
        sf, cf, sth, cth = math.sin(phi), math.cos(phi), math.sin(theta), math.cos(theta)
        tan_theta = sth / cth
        yaw_part = sf * q + cf * r
        rates = (p + yaw_part * tan_theta, cf * q - sf * r, yaw_part / cth)
        rate_ref = (0.0, 0.0, rrate[i])
        for a in range(3):
            ang = held[i, 1 + a]
            e = ang - x[i, 6 + a]
            de = rate_ref[a] - rates[a]
            zi = zatt[i, a]
            e_p = sw[i, a] * ang - x[i, 6 + a]
            moments[i, a] = inertia[i, a] * (att_k[i, a, 0] * e_p + att_k[i, a, 1] * de + att_k[i, a, 2] * zi)
            zatt[i, a] = _clip(zi + e * dt, -int_max[i, a], int_max[i, a])
        u1, u2, u3, u4 = held[i, 0], moments[i, 0], moments[i, 1], moments[i, 2]
        a0, d = u1 / mix[i, 0], u4 / mix[i, 1]
        if xf[i]:
            bx, cx = u2 / mix[i, 3], u3 / mix[i, 3]
            w0, w1, w2, w3 = a0 + bx - cx - d, a0 + bx + cx + d, a0 - bx + cx - d, a0 - bx - cx + d
        else:
            bp, cp = u2 / mix[i, 2], u3 / mix[i, 2]
            w0, w1, w2, w3 = a0 - cp - d, a0 + bp + d, a0 + cp - d, a0 - bp + d
        lo, hi = mix[i, 4], mix[i, 5]
        speeds[i, 0] = math.sqrt(_clip(w0, lo, hi))
        speeds[i, 1] = math.sqrt(_clip(w1, lo, hi))
        speeds[i, 2] = math.sqrt(_clip(w2, lo, hi))
        speeds[i, 3] = math.sqrt(_clip(w3, lo, hi))


def _priority(
    u1: np.ndarray, m: np.ndarray, mix: np.ndarray, lo: np.ndarray, hi: np.ndarray, speeds: np.ndarray,
    u1_out: np.ndarray,
) -> None:  # fmt: skip
    """``_MotorMap.priority`` of :mod:`radarfly.control.cascade` row by row (``mix``: the inverse mixers)."""
    for i in range(u1.shape[0]):
        a, u2, u3, u4 = u1[i], m[i, 0], m[i, 1], m[i, 2]
        lo_i, hi_i = lo[i], hi[i]
        w2 = np.empty(4)
        inside = True
        for j in range(4):
            w2[j] = mix[i, j, 0] * a + mix[i, j, 1] * u2 + mix[i, j, 2] * u3 + mix[i, j, 3] * u4
            if not (lo_i <= w2[j] <= hi_i):
                inside = False
        if inside:
            for j in range(4):
                speeds[i, j] = math.sqrt(w2[j])
            u1_out[i] = a
            continue
        floor, ceil = -np.inf, np.inf
        d = np.empty(4)
        for j in range(4):
            d[j] = mix[i, j, 1] * u2 + mix[i, j, 2] * u3 + mix[i, j, 3] * u4
            lo_j, hi_j = (lo_i - d[j]) / mix[i, j, 0], (hi_i - d[j]) / mix[i, j, 0]
            if j == 0 or lo_j > floor:
                floor = lo_j
            if j == 0 or hi_j < ceil:
                ceil = hi_j
        if floor <= ceil:
            a = floor if a < floor else (ceil if a > ceil else a)
            for j in range(4):
                w2[j] = mix[i, j, 0] * a + d[j]
        for j in range(4):
            v = w2[j]
            speeds[i, j] = math.sqrt(lo_i if v < lo_i else (hi_i if v > hi_i else v))
        u1_out[i] = a


def _itasmc(
    x: np.ndarray, rpos: np.ndarray, rvel: np.ndarray, racc: np.ndarray, pem: np.ndarray, g: np.ndarray,
    z: np.ndarray, k_gain: np.ndarray, started: bool, freeze: np.ndarray, dt: np.ndarray, v: np.ndarray,
) -> None:  # fmt: skip
    """:func:`radarfly.control.position.itasmc_step` after ``clamp_error``, row by row, into ``v`` (B, 3).

    ``g`` (B, 12): lam, k, beta, mu, eps, phi, alpha, sigma, k_min, k_max, z_max, eps^mu. Advances the
    integrals ``z`` and the gains ``k_gain`` (B, 3) in place.
    """
    for i in range(x.shape[0]):
        e0, e1, e2 = x[i, 0] - rpos[i, 0], x[i, 1] - rpos[i, 1], x[i, 2] - rpos[i, 2]
        n = math.sqrt(e0 * e0 + e1 * e1 + e2 * e2)
        clamped = not n <= pem[i]
        if clamped:
            f = pem[i] / n
            e0, e1, e2 = e0 * f, e1 * f, e2 * f
        e = (e0, e1, e2)
        lam, k, beta, mu, eps, phi = g[i, 0], g[i, 1], g[i, 2], g[i, 3], g[i, 4], g[i, 5]
        alpha, sigma, k_min, k_max, z_max, eps_mu = g[i, 6], g[i, 7], g[i, 8], g[i, 9], g[i, 10], g[i, 11]
        for ax in range(3):
            ei, dei, ki = e[ax], x[i, 3 + ax] - rvel[i, ax], k_gain[i, ax]
            a = (ei if ei >= 0.0 else -ei) + eps
            pw = a**mu
            slope = beta * mu * pw / a
            term = beta * (pw - eps_mu)
            if ei < 0.0:
                term = -term
            zi = z[i, ax] if started else _clip(-(dei + lam * ei + term) / k, -z_max, z_max)
            s = dei + lam * ei + k * zi + term
            v_eq = racc[i, ax] - lam * dei - k * ei - slope * dei
            r = s / phi
            sat = 1.0 if r > 1.0 else (-1.0 if r < -1.0 else r)
            v[i, ax] = v_eq - ki * sat
            if not (clamped or freeze[i, ax]):
                zi = _clip(zi + ei * dt[i], -z_max, z_max)
            z[i, ax] = zi
            ki += (alpha * (s if s >= 0.0 else -s) - sigma * (ki - k_min)) * dt[i]
            k_gain[i, ax] = k_min if ki < k_min else (k_max if ki > k_max else ki)


def _invert_rows(v: np.ndarray, x: np.ndarray, lim: np.ndarray, att: np.ndarray, freeze: np.ndarray) -> None:
    """:func:`_rows` on ``v`` (B, 3) with the measured yaw ``x[:, 8]``: ``(U1, phi, theta)`` into ``att``.

    The anti-windup flags of the baselines (no CBF filter) into ``freeze`` (B, 3): ``(lim_h, lim_h,
    lim_v)``.
    """
    for i in range(v.shape[0]):
        u1, phi, theta, limited_h, limited_v = _invert(
            v[i, 0], v[i, 1], v[i, 2], x[i, 8], lim[i, 0], lim[i, 1], lim[i, 2], lim[i, 3], lim[i, 4],
            lim[i, 5], lim[i, 6],
        )  # fmt: skip
        att[i, 0], att[i, 1], att[i, 2] = u1, phi, theta
        freeze[i, 0], freeze[i, 1], freeze[i, 2] = limited_h, limited_h, limited_v


def _pid_step(
    k: int, divisor: int, x: np.ndarray, rpos: np.ndarray, rvel: np.ndarray, racc: np.ndarray,
    ryaw: np.ndarray, rrate: np.ndarray, pem: np.ndarray, pos_k: np.ndarray, zpos: np.ndarray,
    freeze: np.ndarray, pos_int_max: np.ndarray, dt_o: float, lim: np.ndarray, held: np.ndarray,
    v: np.ndarray, att_k: np.ndarray, sw: np.ndarray, inertia: np.ndarray, att_int_max: np.ndarray,
    zatt: np.ndarray, dt: float, mix: np.ndarray, xf: np.ndarray, att: np.ndarray, moments: np.ndarray,
    speeds: np.ndarray,
) -> None:  # fmt: skip
    """One step ``k >= 1`` of ``BatchPID.step_arrays`` without CBF filters (its compiled path, in place).

    The position loop on every ``divisor``-th step (the law, the inversion, the anti-windup flags and the
    held ``(U1, phi, theta, yaw)`` references in ``held``), then the attitude loop and the mixer into
    ``moments``, ``speeds``; ``att`` (B, 3) is scratch.
    """
    pi, two_pi = math.pi, 2.0 * math.pi
    if k % divisor == 0:
        pid_outer(x, rpos, rvel, racc, pem, pos_k, zpos, freeze, pos_int_max, dt_o, v)
        invert_rows(v, x, lim, att, freeze)
        for i in range(x.shape[0]):
            yaw = x[i, 8]
            held[i, 0], held[i, 1], held[i, 2] = att[i, 0], att[i, 1], att[i, 2]
            held[i, 3] = yaw + ((ryaw[i] - yaw + pi) % two_pi - pi)
    pid_inner(x, held, rrate, att_k, sw, inertia, att_int_max, zatt, dt, mix, xf, moments, speeds)


def _lqr_step(
    x: np.ndarray, rpos: np.ndarray, rvel: np.ndarray, racc: np.ndarray, ryaw: np.ndarray, rrate: np.ndarray,
    pem: np.ndarray, kx: np.ndarray, ky: np.ndarray, kz: np.ndarray, kyaw: np.ndarray, int_max: np.ndarray,
    g: np.ndarray, mass: np.ndarray, hover: np.ndarray, acting: np.ndarray, z: np.ndarray,
    freeze: np.ndarray, integral: bool, lag: bool, alpha: np.ndarray, dt: float, lim: np.ndarray,
    mix: np.ndarray, xf: np.ndarray, v: np.ndarray, att: np.ndarray, moments: np.ndarray, yaw_r: np.ndarray,
    speeds: np.ndarray,
) -> None:  # fmt: skip
    """One step of ``BatchLQR.step_arrays`` without CBF filters (its compiled path, in place).

    ``att`` (B, 3) receives ``(U1, phi, theta)``, ``yaw_r`` the yaw references; ``v`` is scratch.
    """
    lqr_law(x, rpos, rvel, racc, pem, kx, ky, kz, int_max, g, mass, hover, acting, z, freeze, integral, lag,
            dt, v)  # fmt: skip
    invert_rows(v, x, lim, att, freeze)
    lqr_moments(x, att, ryaw, rrate, kx, ky, kyaw, acting, alpha, lag, mix, xf, moments, yaw_r, speeds)


def _cascade_step(
    k: int, divisor: int, x: np.ndarray, rpos: np.ndarray, rvel: np.ndarray, racc: np.ndarray,
    ryaw: np.ndarray, rrate: np.ndarray, pem: np.ndarray, g_table: np.ndarray, z: np.ndarray,
    k_gain: np.ndarray, freeze: np.ndarray, outer_dt: np.ndarray, lim: np.ndarray, thrust: np.ndarray,
    ref_att: np.ndarray, lead: tuple[Any, ...], big_omega: np.ndarray, mt: np.ndarray, has_motors: bool,
    mixer: tuple[np.ndarray, np.ndarray, np.ndarray], mpc: tuple[Any, ...], work: tuple[np.ndarray, ...],
    u1: np.ndarray, yaw_r: np.ndarray, speeds: np.ndarray,
) -> bool:  # fmt: skip
    """One step ``k >= 1`` of ``BatchCascade.step_arrays`` (IT-ASMC, no filter, no delay), in place.

    Returns False, with the batch's state partly advanced, where some row's unconstrained MPC optimum
    violates a constraint (or needs expm): that step belongs to the step-by-step path, whose caller
    restores the state first. ``lead``: the thrust lead's (on, alpha, beta, lo, hi, acting); ``mt`` (4, B):
    the plant's rotor speeds (``has_motors``: the motors lag); ``mixer``: the attitude-priority mixer's
    rows, lo, hi; ``mpc``: :func:`radarfly.control.mpc.batch_kernel.row_inputs`' and
    :func:`~radarfly.control.mpc.batch_kernel.condense_rows`' constants and state (``BatchAttitudeMPC``);
    ``work``: scratch arrays.
    """
    pi, two_pi = math.pi, 2.0 * math.pi
    v, att, eul, om, ref, bo, u1_mixed = work
    nb = x.shape[0]
    if k % divisor == 0:
        itasmc(x, rpos, rvel, racc, pem, g_table, z, k_gain, True, freeze, outer_dt, v)
        invert_rows(v, x, lim, att, freeze)
        for i in range(nb):
            thrust[i], ref_att[i, 0], ref_att[i, 1] = att[i, 0], att[i, 1], att[i, 2]
    lead_on, lead_alpha, lead_beta, lead_lo, lead_hi, lead_acting = lead
    for i in range(nb):
        u = thrust[i]
        if lead_on:
            cmd = (u - lead_beta[i] * lead_acting[i]) / (1.0 - lead_beta[i])
            u = lead_lo[i] if cmd < lead_lo[i] else (lead_hi[i] if cmd > lead_hi[i] else cmd)
        u1[i] = u
        yaw = x[i, 8]
        yaw_r[i] = yaw + ((ryaw[i] - yaw + pi) % two_pi - pi)
        bo[i] = big_omega[i]
        if has_motors and not math.isnan(mt[0, i]):
            bo[i] = mt[0, i] - mt[1, i] + mt[2, i] - mt[3, i]
        for a in range(3):
            eul[i, a], om[i, a] = x[i, 6 + a], x[i, 9 + a]
        ref[i, 0], ref[i, 1], ref[i, 2], ref[i, 3] = ref_att[i, 0], ref_att[i, 1], yaw_r[i], rrate[i]
    (motor_set, motors, consts, times, exact, trim, lag, dt, zoh, norm_limit, limits, series, template,
     a_index, n, gather, ref_index, w_pat, w_val, n_w, btb, c_pat, c_val, n_check, u_prev, acting, alpha, m,
     b_r, x0, y_ref, target, tail, sol, worst, big, free) = mpc  # fmt: skip
    mpc_kernel.row_inputs(
        eul, om, ref, bo, acting, u_prev, u1, motor_set, motors, consts, times, exact, trim, lag, m, b_r, x0,
        y_ref, target, tail,
    )  # fmt: skip
    for i in range(nb):
        big[i] = False
    mpc_kernel.condense_rows(
        m, b_r, x0, y_ref, target, tail, dt, zoh, norm_limit, limits, series, template, a_index, n, gather,
        ref_index, w_pat, w_val, n_w, btb, c_pat, c_val, n_check, sol, worst, big, u_prev, acting, alpha, lag,
        free,
    )  # fmt: skip
    for i in range(nb):
        if not free[i]:
            return False
    rows, lo, hi = mixer
    priority(u1, u_prev, rows, lo, hi, speeds, u1_mixed)
    for i in range(nb):
        if lead_on:
            lead_acting[i] = u1_mixed[i] + (lead_acting[i] - u1_mixed[i]) * lead_alpha[i]
        big_omega[i] = speeds[i, 0] - speeds[i, 1] + speeds[i, 2] - speeds[i, 3]
    return True


_invert = _jit(invert_acceleration)  # the single flight's inversion, compiled
rows_thrust_and_attitude = _jit(_rows)
_clip = _jit(_clip)
lqr_law = _jit(_lqr_law)
lqr_moments = _jit(_lqr_moments)
pid_outer = _jit(_pid_outer)
pid_inner = _jit(_pid_inner)
priority = _jit(_priority)
itasmc = _jit(_itasmc)
invert_rows = _jit(_invert_rows)
pid_step = _jit(_pid_step)
lqr_step = _jit(_lqr_step)
cascade_step = _jit(_cascade_step)

__all__ = [
    "AVAILABLE", "cascade_step", "invert_rows", "itasmc", "lqr_law", "lqr_moments", "lqr_step", "pid_inner",
    "pid_outer", "pid_step", "priority", "rows_thrust_and_attitude",
]  # fmt: skip
