"""The batched filter's rows as one compiled loop over the vehicles (numba), when numba is installed.

:class:`~radarfly.control.cbf.SafetyFilter` is the specification and
:class:`~radarfly.control.cbf.batch.BatchSafetyFilter`'s numpy path its array form. :func:`rows_kernel`
runs, for every vehicle in one compiled call, the single filter's own scalar code: the observer update,
the finiteness test, the barrier rows (still radars with their shadows, timed radars, terrain, walls,
speed), the least barrier and the pass-through tests, with the same operations in the same order
(numba's default floating point: no fast-math, no reassociation). The QPs of the vehicles that need one
are solved outside, by their own filters. Without numba (the ``fast`` extra) :data:`AVAILABLE` is False
and the batch uses its numpy path.
"""

from __future__ import annotations

import math

import numpy as np

from radarfly.control.cbf.barriers import BLOCK
from radarfly.control.cbf.filter import TOL
from radarfly.runtime.jit import AVAILABLE, F, jit

#: Status of a vehicle after the kernel: filter off, non-finite input (the fallback), no row, v_nom
#: passes every row and the limits, a QP to solve.
OFF, NON_FINITE, NO_ROWS, PASSES, SOLVE, CLOSED = 0, 1, 2, 3, 4, 5
#: The closed form is taken only where its point is this far inside every limit (m/s^2).
INSIDE = 1e-12
_LN2 = math.log(2.0)
_INF = math.inf


def _jit(fn: F) -> F:
    # numpy's error model: a division by zero gives inf or nan (as in the arrays), never an exception
    return jit(fn, error_model="numpy")


@_jit
def _surface(
    tab: np.ndarray, ints: np.ndarray, nodes: np.ndarray, s: int, x: float, y: float, vx: float, vy: float
) -> tuple[float, float, float, float]:
    """:meth:`GridSurface.evaluate` / :meth:`FlatSurface.evaluate` of bank surface ``s`` at one point."""
    if tab[s, 0] != 0.0:
        return tab[s, 1], 0.0, 0.0, 0.0
    nx, ny = ints[s, 3], ints[s, 4]
    u = (x - tab[s, 2]) / tab[s, 4]
    w = (y - tab[s, 3]) / tab[s, 4]
    if tab[s, 15] != 0.0:
        if not (0.0 <= u <= nx - 1.0 and 0.0 <= w <= ny - 1.0):
            return tab[s, 8], 0.0, 0.0, 0.0
        if tab[s, 16] != 0.0:
            hx, hy, hr = tab[s, 9], tab[s, 10], tab[s, 11]
            if (x - hx) * (x - hx) + (y - hy) * (y - hy) < hr * hr:
                return tab[s, 8], 0.0, 0.0, 0.0
    u = min(max(u, 0.0), nx - 1.0)
    w = min(max(w, 0.0), ny - 1.0)
    j, i = min(int(u), nx - 2), min(int(w), ny - 2)
    fu, fv = u - j, w - i
    k = ints[s, 0] + 3 * (i * nx + j)
    h00, gx00, gy00, h01, gx01, gy01 = (
        nodes[k],
        nodes[k + 1],
        nodes[k + 2],
        nodes[k + 3],
        nodes[k + 4],
        nodes[k + 5],
    )
    k += 3 * nx
    h10, gx10, gy10, h11, gx11, gy11 = (
        nodes[k],
        nodes[k + 1],
        nodes[k + 2],
        nodes[k + 3],
        nodes[k + 4],
        nodes[k + 5],
    )
    value = h00 + fu * (h01 - h00) + fv * (h10 - h00 + fu * (h00 - h01 - h10 + h11))
    cx, cy = gx00 - gx01 - gx10 + gx11, gy00 - gy01 - gy10 + gy11
    gx = gx00 + fu * (gx01 - gx00) + fv * (gx10 - gx00 + fu * cx)
    gy = gy00 + fu * (gy01 - gy00) + fv * (gy10 - gy00 + fu * cy)
    inv = 1.0 / tab[s, 4]
    jxx, jxy = (gx01 - gx00 + fv * cx) * inv, (gx10 - gx00 + fu * cx) * inv
    jyx, jyy = (gy01 - gy00 + fv * cy) * inv, (gy10 - gy00 + fu * cy) * inv
    curvature = vx * (jxx * vx + jxy * vy) + vy * (jyx * vx + jyy * vy)
    return value, gx, gy, curvature


@_jit
def _upper_bound(tab: np.ndarray, ints: np.ndarray, blocks: np.ndarray, s: int, x: float, y: float) -> float:
    """:meth:`GridSurface.upper_bound` of bank surface ``s`` at (x, y)."""
    nx, ny = ints[s, 3], ints[s, 4]
    u = min(max((x - tab[s, 2]) / tab[s, 4], 0.0), nx - 1.0)
    w = min(max((y - tab[s, 3]) / tab[s, 4], 0.0), ny - 1.0)
    j, i = min(int(u), nx - 2) // BLOCK, min(int(w), ny - 2) // BLOCK
    bound = blocks[ints[s, 1] + i * ints[s, 2] + j]
    return bound if tab[s, 15] == 0.0 else max(bound, tab[s, 8])


@_jit
def _sphere(
    ax: float, ay: float, az: float, rho: float, x: float, y: float, z: float, vx: float, vy: float, vz: float
) -> tuple[float, float, float, float, float, float]:
    """:func:`radarfly.control.cbf.barriers.sphere_term`."""
    dx, dy, dz = x - ax, y - ay, z - az
    r = max(math.sqrt(dx * dx + dy * dy + dz * dz), 1e-9)
    inv = 1.0 / r
    gx, gy, gz = dx * inv, dy * inv, dz * inv
    hd = gx * vx + gy * vy + gz * vz
    return r - rho, gx, gy, gz, hd, (vx * vx + vy * vy + vz * vz - hd * hd) * inv


@_jit
def _radar_term(
    sphere: tuple[float, float, float, float, float, float],
    tab: np.ndarray,
    ints: np.ndarray,
    nodes: np.ndarray,
    blocks: np.ndarray,
    s: int,
    depth: float,
    k: float,
    x: float,
    y: float,
    z: float,
    vx: float,
    vy: float,
    vz: float,
) -> tuple[float, float, float, float, float, float]:
    """``SafetyFilter._radar_term`` on a shadowed radar: smooth-max(sphere, shadow), or its shortcut."""
    err = tab[s, 7]
    if sphere[0] - (_upper_bound(tab, ints, blocks, s, x, y) - z - depth - err) > 30.0 / k:
        return sphere[0] - _LN2 / k, sphere[1], sphere[2], sphere[3], sphere[4], sphere[5]
    zm, mgx, mgy, mc = _surface(tab, ints, nodes, s, x, y, vx, vy)
    b0, b1, b2, b3, b4, b5 = zm - z - depth - err, mgx, mgy, -1.0, mgx * vx + mgy * vy - vz, mc
    a0, a1, a2, a3, a4, a5 = sphere
    gap = a0 - b0
    kg = k * abs(gap)
    top = a0 if gap >= 0.0 else b0
    h = top + (math.log1p(math.exp(-kg)) - _LN2) / k
    wa = 0.5 * (1.0 + math.tanh(0.5 * k * gap))
    wb = 1.0 - wa
    dhd = a4 - b4
    return (
        h,
        wa * a1 + wb * b1,
        wa * a2 + wb * b2,
        wa * a3 + wb * b3,
        wa * a4 + wb * b4,
        wa * a5 + wb * b5 + k * wa * wb * dhd * dhd,
    )


@_jit
def _support(sc: np.ndarray, i: int, gx: float, gy: float, gz: float) -> float:
    """``SafetyFilter._support``."""
    sxy = math.sqrt(gx * gx + gy * gy) * sc[i, 19]
    lo, hi, g = sc[i, 15], sc[i, 16], sc[i, 17]
    return min(gz * lo - sxy * (lo + g), gz * hi - sxy * (hi + g))


@_jit
def _append(
    rows: np.ndarray,
    keep: np.ndarray,
    sc: np.ndarray,
    d: np.ndarray,
    i: int,
    col: int,
    term: tuple[float, float, float, float, float, float],
) -> None:
    """``SafetyFilter._append`` into column ``col`` of vehicle ``i``."""
    h, gx, gy, gz, hd, c = term
    norm = math.sqrt(gx * gx + gy * gy + gz * gz)
    k1, k2 = sc[i, 0], sc[i, 1]
    lb = -(k1 + k2) * hd - k1 * k2 * h - c + sc[i, 2] * norm
    lb -= gx * d[i, 0] + gy * d[i, 1] + gz * d[i, 2]
    if lb > _support(sc, i, gx, gy, gz):
        rows[i, col, 0], rows[i, col, 1], rows[i, col, 2], rows[i, col, 3] = gx, gy, gz, lb
        keep[i, col] = True


@_jit
def _observe(
    sc: np.ndarray,
    st: np.ndarray,
    has: np.ndarray,
    d: np.ndarray,
    i: int,
    t: float,
    vx: float,
    vy: float,
    vz: float,
) -> None:
    """``SafetyFilter._update_observer``; ``st`` rows: (t_prev, vel_prev (3), v_out (3), |d_hat|)."""
    had_prev, had_out = has[i, 0], has[i, 1]
    t0, p1, p2, p3 = st[i, 0], st[i, 1], st[i, 2], st[i, 3]
    st[i, 0], st[i, 1], st[i, 2], st[i, 3] = t, vx, vy, vz
    has[i, 0] = True
    if not (had_prev and had_out):
        return
    dt = t - t0
    if not 0.0 < dt <= 0.5:
        return
    w = dt / (sc[i, 14] + dt)
    d0, d1, d2 = d[i, 0], d[i, 1], d[i, 2]
    inv = 1.0 / dt
    d0 += w * ((vx - p1) * inv - st[i, 4] - d0)
    d1 += w * ((vy - p2) * inv - st[i, 5] - d1)
    d2 += w * ((vz - p3) * inv - st[i, 6] - d2)
    norm = math.sqrt(d0 * d0 + d1 * d1 + d2 * d2)
    if not math.isfinite(norm):
        return
    d_max = sc[i, 3]
    if norm > d_max:
        scale = d_max / norm
        d0, d1, d2, norm = d0 * scale, d1 * scale, d2 * scale, d_max
    d[i, 0], d[i, 1], d[i, 2] = d0, d1, d2
    st[i, 7] = norm


@_jit
def rows_kernel(
    t: np.ndarray,
    p: np.ndarray,
    vel: np.ndarray,
    vn: np.ndarray,
    sc: np.ndarray,
    flags: np.ndarray,
    walls: np.ndarray,
    facets: np.ndarray,
    still: np.ndarray,
    still_i: np.ndarray,
    timed: np.ndarray,
    timed_i: np.ndarray,
    tab: np.ndarray,
    ints: np.ndarray,
    nodes: np.ndarray,
    blocks: np.ndarray,
    d: np.ndarray,
    st: np.ndarray,
    has: np.ndarray,
    rows: np.ndarray,
    keep: np.ndarray,
    out: np.ndarray,
    v_closed: np.ndarray,
) -> None:
    """Every vehicle's observer update, rows and decision (``SafetyFilter.filter`` up to the QP).

    Per vehicle ``i``: ``flags`` (on, observe, time_varying, terrain surface); ``walls`` (6 offsets, 6
    supports); ``still`` (R, 4) antenna and rho with ``still_i`` (R, 2) (valid, shadow surface);
    ``timed`` (T, 12) (appears_at, rho, stop time, x, y, vx, vy, mast, antenna (3), unused) with
    ``timed_i`` (T, 3) (valid, moving, shadow surface). Writes ``rows`` (B, M, 4) and ``keep`` (B, M) in
    the single filter's column order and ``out`` (B, 5): status, min barrier, rows, radar rows, terrain
    rows; updates the observer state ``d``, ``st``, ``has`` in place. A QP of one or two rows whose
    solution lies inside the limits is solved here (status ``CLOSED``, the point in ``v_closed``).
    """
    n_still, n_timed = still.shape[1], timed.shape[1]
    col_ter = n_still + n_timed
    for i in range(p.shape[0]):
        for m in range(keep.shape[1]):
            keep[i, m] = False
        out[i, 0], out[i, 1], out[i, 2], out[i, 3], out[i, 4] = OFF, _INF, 0.0, 0.0, 0.0
        if flags[i, 0] == 0:
            continue
        x, y, z = p[i, 0], p[i, 1], p[i, 2]
        vx, vy, vz = vel[i, 0], vel[i, 1], vel[i, 2]
        if flags[i, 1] != 0:
            _observe(sc, st, has, d, i, t[i], vx, vy, vz)
        a0, a1, a2 = vn[i, 0], vn[i, 1], vn[i, 2]
        if not math.isfinite(x + y + z + vx + vy + vz + a0 + a1 + a2):
            out[i, 0] = NON_FINITE
            continue
        k1, k2, robust = sc[i, 0], sc[i, 1], sc[i, 2]
        ksum, kprod = k1 + k2, k1 * k2
        d0, d1, d2, d_norm = d[i, 0], d[i, 1], d[i, 2], st[i, 7]
        depth, sharp = sc[i, 10], sc[i, 11]
        speed = math.sqrt(vx * vx + vy * vy + vz * vz)
        reach = sc[i, 4] * speed + sc[i, 5] + sc[i, 6] * d_norm
        lo, hi, g, stretch = sc[i, 15], sc[i, 16], sc[i, 17], sc[i, 19]
        lift_lo, lift_hi = lo + g, hi + g
        vv = vx * vx + vy * vy + vz * vz
        min_h = _INF
        for r in range(n_still):  # SafetyFilter._radar_rows
            if still_i[i, r, 0] == 0:
                continue
            ax, ay, az, rho = still[i, r, 0], still[i, r, 1], still[i, r, 2], still[i, r, 3]
            dx, dy, dz = x - ax, y - ay, z - az
            r2 = dx * dx + dy * dy + dz * dz
            if r2 >= (rho + reach) * (rho + reach):
                continue
            s = still_i[i, r, 1]
            if s < 0:
                rr = math.sqrt(r2) if r2 > 1e-18 else 1e-9
                inv = 1.0 / rr
                gx, gy, gz = dx * inv, dy * inv, dz * inv
                hd = gx * vx + gy * vy + gz * vz
                h, c, norm = rr - rho, (vv - hd * hd) * inv, 1.0
            else:
                sphere = _sphere(ax, ay, az, rho, x, y, z, vx, vy, vz)
                h, gx, gy, gz, hd, c = _radar_term(
                    sphere, tab, ints, nodes, blocks, s, depth, sharp, x, y, z, vx, vy, vz
                )
                norm = math.sqrt(gx * gx + gy * gy + gz * gz)
            if h < min_h:
                min_h = h
            lb = -ksum * hd - kprod * h - c + robust * norm - (gx * d0 + gy * d1 + gz * d2)
            sxy = math.sqrt(gx * gx + gy * gy) * stretch
            if lb > gz * lo - sxy * lift_lo or lb > gz * hi - sxy * lift_hi:
                rows[i, r, 0], rows[i, r, 1], rows[i, r, 2], rows[i, r, 3] = gx, gy, gz, lb
                keep[i, r] = True
        terrain = flags[i, 3]
        for k in range(n_timed):  # TimedRadars.terms, then SafetyFilter._append
            if timed_i[i, k, 0] == 0 or t[i] < timed[i, k, 0]:
                continue
            rho, s = timed[i, k, 1], timed_i[i, k, 2]
            if timed_i[i, k, 1] == 0:  # appears, stands still
                ax, ay, az = timed[i, k, 8], timed[i, k, 9], timed[i, k, 10]
                term = _sphere(ax, ay, az, rho, x, y, z, vx, vy, vz)
                if s >= 0:
                    term = _radar_term(term, tab, ints, nodes, blocks, s, depth, sharp, x, y, z, vx, vy, vz)
            else:
                t_stop = timed[i, k, 2]
                tt = min(max(t[i], 0.0), t_stop)
                ax, ay = timed[i, k, 3] + timed[i, k, 5] * tt, timed[i, k, 4] + timed[i, k, 6] * tt
                wx, wy = (timed[i, k, 5], timed[i, k, 6]) if t[i] < t_stop else (0.0, 0.0)
                height, tgx, tgy, curvature = _surface(tab, ints, nodes, terrain, ax, ay, wx, wy)
                az, wz = height + timed[i, k, 7], tgx * wx + tgy * wy
                if flags[i, 2] != 0:
                    h, gx, gy, gz, hd, c = _sphere(ax, ay, az, rho, x, y, z, vx - wx, vy - wy, vz - wz)
                    term = (h, gx, gy, gz, hd, c - gz * curvature)
                else:
                    term = _sphere(ax, ay, az, rho, x, y, z, vx, vy, vz)
            _append(rows, keep, sc, d, i, n_still + k, term)
            min_h = min(min_h, term[0])
        n_radar = 0
        for m in range(col_ter):
            n_radar += keep[i, m]
        # the terrain (terrain_term)
        height, tgx, tgy, curvature = _surface(tab, ints, nodes, terrain, x, y, vx, vy)
        h_ter = z - height - sc[i, 9] - tab[terrain, 7]
        _append(rows, keep, sc, d, i, col_ter, (h_ter, -tgx, -tgy, 1.0, vz - tgx * vx - tgy * vy, -curvature))
        # the walls (SafetyFilter._bound_rows)
        pv = (x, y, z)
        ve = (vx, vy, vz)
        de = (d0, d1, d2)
        min_wall = _INF
        for w in range(6):
            sign = 1.0 if w % 2 == 0 else -1.0
            min_wall = min(min_wall, sign * pv[w // 2] - walls[i, w])
        if not min_wall >= sc[i, 7] * speed + sc[i, 8] + d_norm / kprod:
            for w in range(6):
                axis = w // 2
                sign = 1.0 if w % 2 == 0 else -1.0
                hw = sign * pv[axis] - walls[i, w]
                lb = -ksum * sign * ve[axis] - kprod * hw + robust - sign * de[axis]
                if lb > walls[i, 6 + w]:
                    col = col_ter + 1 + w
                    rows[i, col, 0], rows[i, col, 1], rows[i, col, 2] = 0.0, 0.0, 0.0
                    rows[i, col, axis], rows[i, col, 3] = sign, lb
                    keep[i, col] = True
        # the speed limit (SafetyFilter._speed_row)
        rate, limit = sc[i, 12], sc[i, 13]
        lb = -0.5 * rate * (limit * limit - speed * speed) + robust * speed
        lb += vx * d0 + vy * d1 + vz * d2
        if speed > 0.0 and lb > _support(sc, i, -vx, -vy, -vz):
            col = col_ter + 7
            rows[i, col, 0], rows[i, col, 1], rows[i, col, 2], rows[i, col, 3] = -vx, -vy, -vz, lb
            keep[i, col] = True
        out[i, 1] = min(min_h, h_ter, min_wall)
        n_rows = 0
        satisfied = True
        for m in range(keep.shape[1]):
            if keep[i, m]:
                n_rows += 1
                if rows[i, m, 0] * a0 + rows[i, m, 1] * a1 + rows[i, m, 2] * a2 < rows[i, m, 3] - TOL:
                    satisfied = False
        out[i, 2], out[i, 3], out[i, 4] = n_rows, n_radar, keep[i, col_ter]
        if n_rows == 0:
            out[i, 0] = NO_ROWS
        elif satisfied and _in_limits(sc, facets, i, a0, a1, a2):
            out[i, 0] = PASSES
        elif n_rows <= 2 and _closed_form(sc, facets, rows, keep, v_closed, i, a0, a1, a2):
            out[i, 0] = CLOSED
        else:
            out[i, 0] = SOLVE


@_jit
def _inside(sc: np.ndarray, facets: np.ndarray, i: int, a0: float, a1: float, a2: float) -> bool:
    """Whether v = (a0, a1, a2) lies ``INSIDE`` every limit of vehicle ``i`` (the polytope's facets)."""
    lo, hi, g, tan_eff = sc[i, 15], sc[i, 16], sc[i, 17], sc[i, 18]
    if not lo + INSIDE <= a2 <= hi - INSIDE:
        return False
    rhs = tan_eff * g - INSIDE
    for f in range(facets.shape[1]):
        if not facets[i, f, 0] * a0 + facets[i, f, 1] * a1 - tan_eff * a2 <= rhs:
            return False
    return True


@_jit
def _closed_form(
    sc: np.ndarray,
    facets: np.ndarray,
    rows: np.ndarray,
    keep: np.ndarray,
    v_closed: np.ndarray,
    i: int,
    a0: float,
    a1: float,
    a2: float,
) -> bool:
    """The QP ``min |v - target|^2, G v >= lb, v in the limits`` of one or two rows, in closed form.

    ``target`` is v_nom, clipped into the limits as ``SafetyFilter._solve`` clips it. Without the limits
    the QP's solution is the target moved along the rows' normals, ``v = target + G^T lambda``, with the
    rows of a set A met with equality, ``lambda >= 0`` on A and the rows off A satisfied (the KKT
    conditions; for two rows A is one row, the other or both). That point lying inside the limits solves
    the QP. Returns False (the QP goes to DAQP) when no such point is found inside the limits.
    """
    lo, hi, g, tan_eff = sc[i, 15], sc[i, 16], sc[i, 17], sc[i, 18]
    if not _in_limits(sc, facets, i, a0, a1, a2):  # AccelerationLimits.clip
        v3 = min(max(a2, lo), hi)
        radius = tan_eff * (v3 + g)
        vxy = math.hypot(a0, a1)
        scale = 1.0 if vxy <= radius else radius / vxy
        a0, a1, a2 = a0 * scale, a1 * scale, v3
    m1 = 0
    while m1 < keep.shape[1] and not keep[i, m1]:
        m1 += 1
    if m1 == keep.shape[1]:  # no row
        return False
    m2 = m1 + 1
    while m2 < keep.shape[1] and not keep[i, m2]:
        m2 += 1
    two = m2 < keep.shape[1]
    p0, p1, p2, lb1 = rows[i, m1, 0], rows[i, m1, 1], rows[i, m1, 2], rows[i, m1, 3]
    gap1 = lb1 - (p0 * a0 + p1 * a1 + p2 * a2)
    n11 = p0 * p0 + p1 * p1 + p2 * p2
    if not n11 > 0.0:
        return False
    s1 = gap1 / n11 if gap1 > 0.0 else 0.0
    v0, v1, v2 = a0 + s1 * p0, a1 + s1 * p1, a2 + s1 * p2
    if not two:
        if _inside(sc, facets, i, v0, v1, v2):
            v_closed[i, 0], v_closed[i, 1], v_closed[i, 2] = v0, v1, v2
            return True
        return False
    q0, q1, q2, lb2 = rows[i, m2, 0], rows[i, m2, 1], rows[i, m2, 2], rows[i, m2, 3]
    if q0 * v0 + q1 * v1 + q2 * v2 >= lb2:  # A = {row 1}
        if _inside(sc, facets, i, v0, v1, v2):
            v_closed[i, 0], v_closed[i, 1], v_closed[i, 2] = v0, v1, v2
            return True
        return False
    gap2 = lb2 - (q0 * a0 + q1 * a1 + q2 * a2)
    n22 = q0 * q0 + q1 * q1 + q2 * q2
    if not n22 > 0.0:
        return False
    s2 = gap2 / n22 if gap2 > 0.0 else 0.0
    w0, w1, w2 = a0 + s2 * q0, a1 + s2 * q1, a2 + s2 * q2
    if p0 * w0 + p1 * w1 + p2 * w2 >= lb1:  # A = {row 2}
        if _inside(sc, facets, i, w0, w1, w2):
            v_closed[i, 0], v_closed[i, 1], v_closed[i, 2] = w0, w1, w2
            return True
        return False
    n12 = p0 * q0 + p1 * q1 + p2 * q2  # A = both rows: (G G^T) lambda = lb - G target
    det = n11 * n22 - n12 * n12
    if not det > 1e-9 * n11 * n22:  # nearly parallel rows: DAQP
        return False
    l1 = (n22 * gap1 - n12 * gap2) / det
    l2 = (n11 * gap2 - n12 * gap1) / det
    if l1 < 0.0 or l2 < 0.0:
        return False
    v0, v1, v2 = a0 + l1 * p0 + l2 * q0, a1 + l1 * p1 + l2 * q1, a2 + l1 * p2 + l2 * q2
    if _inside(sc, facets, i, v0, v1, v2):
        v_closed[i, 0], v_closed[i, 1], v_closed[i, 2] = v0, v1, v2
        return True
    return False


@_jit
def _in_limits(sc: np.ndarray, facets: np.ndarray, i: int, a0: float, a1: float, a2: float) -> bool:
    """``SafetyFilter._in_limits``."""
    if not sc[i, 15] <= a2 <= sc[i, 16]:
        return False
    apothem = sc[i, 18] * (a2 + sc[i, 17])
    if a0 * a0 + a1 * a1 <= apothem * apothem:
        return True
    for f in range(facets.shape[1]):
        if not facets[i, f, 0] * a0 + facets[i, f, 1] * a1 <= apothem:
            return False
    return True


__all__ = ["AVAILABLE", "CLOSED", "NON_FINITE", "NO_ROWS", "OFF", "PASSES", "SOLVE", "rows_kernel"]
