""":class:`~radarfly.world.step_looks.StepLooks` as two compiled loops over (sample, radar) pairs (numba).

The numpy path of :class:`StepLooks` is the specification: :func:`ranges_pairs` runs, pair by pair, the
operations of :meth:`StepLooks.ranges` for still radars on a flat Earth (the slant range, the timed
``(|p - a| - R) + R`` while a pop-up is off, the cut-off, the vehicle above the ground and the stacked
horizon tables' masking ray), and :func:`pd_pairs` those of :meth:`StepLooks.pd` for Swerling-0 tabulated
look models (the aspect's cross-section of :meth:`AspectRCS.seen_from`, then the stacked table). Both in
numba's default floating point (no fast-math, no reassociation), so the values equal the numpy path's to
roundoff (tested to 1e-12). Without numba (the ``fast`` extra) :data:`AVAILABLE` is False and
:class:`StepLooks` keeps its numpy path.
"""

from __future__ import annotations

import math

import numpy as np

from radarfly.runtime.jit import AVAILABLE
from radarfly.runtime.jit import jit as _jit

#: Columns of the radar table of :func:`ranges_pairs`: antenna x, y, z, coverage radius, reach, appears at.
RADAR_COLUMNS = ("ax", "ay", "az", "cover", "reach", "appears")
#: Columns of the horizon table of :func:`ranges_pairs`: antenna x, y, z, range step, azimuth step,
#: azimuth cells, range cells, offset into the flat slopes.
HORIZON_COLUMNS = ("ax", "ay", "az", "range_step", "daz", "n_az", "n_r", "offset")
#: Columns of the look table of :func:`pd_pairs`: snr_ref, rcs_reference, range, db0, step_db, top, offset.
LOOK_COLUMNS = ("snr_ref", "rcs_reference", "range", "db0", "step_db", "top", "offset")
_TWO_PI = 2.0 * math.pi
_DB_PER_NEPER = 10.0 / math.log(10.0)


def _ranges_pairs(
    p: np.ndarray, t: np.ndarray, ground: np.ndarray, radar: np.ndarray, timed: bool, masking: bool,
    horizon: np.ndarray, slopes: np.ndarray, d: np.ndarray, counted: np.ndarray,
) -> None:  # fmt: skip
    """Slant ranges ``d`` and counted pairs ``counted`` (m, K) of still radars at ``p`` (m, 3), in place.

    ``radar`` (K, 6) in :data:`RADAR_COLUMNS` order, ``horizon`` (K, 8) in :data:`HORIZON_COLUMNS` order
    (no rows: no tables), ``slopes`` the tables' slopes end to end, ``ground`` (m,) the terrain under ``p``.
    """
    m, k = d.shape
    tables = horizon.shape[0] > 0
    for i in range(m):
        px, py, pz = p[i, 0], p[i, 1], p[i, 2]
        above = pz > ground[i]
        for j in range(k):
            dx, dy, dz = px - radar[j, 0], py - radar[j, 1], pz - radar[j, 2]
            dist = math.sqrt(dx * dx + dy * dy + dz * dz)
            if timed:
                cover = radar[j, 3]
                dist = ((dist - cover) if t[i] >= radar[j, 5] else math.inf) + cover
            d[i, j] = dist
            c = dist <= radar[j, 4]
            if c and masking:
                c = above
                if c and tables:
                    hx, hy = px - horizon[j, 0], py - horizon[j, 1]
                    az = math.atan2(hy, hx)
                    rng = np.hypot(hx, hy)  # libm's hypot, as numpy's (math.hypot rounds otherwise)
                    n_az, n_r = int(horizon[j, 5]), int(horizon[j, 6])
                    fa = (az % _TWO_PI) / horizon[j, 4]  # Python's (and numpy's) floored modulo
                    k0 = int(math.floor(fa))
                    wa = fa - k0
                    k0 = k0 % n_az
                    k1 = (k0 + 1) % n_az
                    fr = min(max(rng / horizon[j, 3], 0.0), n_r - 1.0)
                    j0 = min(int(fr), n_r - 2)
                    wr = fr - j0
                    off = int(horizon[j, 7])
                    i0 = off + k0 * n_r + j0
                    i1 = off + k1 * n_r + j0
                    s0 = slopes[i0] * (1.0 - wr) + slopes[i0 + 1] * wr
                    s1 = slopes[i1] * (1.0 - wr) + slopes[i1 + 1] * wr
                    height = horizon[j, 2] + rng * (s0 + wa * (s1 - s0))
                    c = pz - height > 0.0
            counted[i, j] = c


def _pd_pairs(
    p: np.ndarray, euler: np.ndarray, d: np.ndarray, counted: np.ndarray, antennas: np.ndarray,
    aspect: np.ndarray, looks: np.ndarray, knots: np.ndarray, slope: np.ndarray, pd: np.ndarray,
) -> None:  # fmt: skip
    """One look's Pd ``pd`` (m, K) of the counted pairs (0 elsewhere), in place.

    ``antennas`` (K, 3), ``aspect`` the cross-sections front, side, top, bottom and their mean,
    ``looks`` (K, 7) in :data:`LOOK_COLUMNS` order, ``knots`` and ``slope`` the stacked tables.
    """
    m, k = d.shape
    front, side, top, bottom, mean = aspect[0], aspect[1], aspect[2], aspect[3], aspect[4]
    for i in range(m):
        cs, ss = math.cos(euler[i, 2]), math.sin(euler[i, 2])
        ct, st = math.cos(euler[i, 1]), math.sin(euler[i, 1])
        cf, sf = math.cos(euler[i, 0]), math.sin(euler[i, 0])
        for j in range(k):
            if not counted[i, j]:
                pd[i, j] = 0.0
                continue
            x, y, z = p[i, 0] - antennas[j, 0], p[i, 1] - antennas[j, 1], p[i, 2] - antennas[j, 2]
            x, y = cs * x + ss * y, -ss * x + cs * y  # to the body frame: yaw, pitch, roll undone
            x, z = ct * x - st * z, st * x + ct * z
            y, z = cf * y + sf * z, -sf * y + cf * z
            n2 = x * x + y * y + z * z
            vertical = bottom if z > 0.0 else top
            if n2 > 0.0:
                rcs = (front * (x * x) + side * (y * y) + vertical * (z * z)) / n2
            else:
                rcs = mean
            r = d[i, j]
            snr = looks[j, 0] * (rcs / looks[j, 1]) * (looks[j, 2] / r) ** 4.0
            u = ((math.log(snr) if snr > 0.0 else -math.inf) * _DB_PER_NEPER - looks[j, 3]) / looks[j, 4]
            u = min(max(u, 0.0), looks[j, 5])
            cell = int(u)
            f = u - cell
            q = int(looks[j, 6]) + cell
            pd[i, j] = knots[q] + f * slope[q]


ranges_pairs = _jit(_ranges_pairs, error_model="numpy")
pd_pairs = _jit(_pd_pairs, error_model="numpy")

__all__ = [
    "AVAILABLE",
    "HORIZON_COLUMNS",
    "LOOK_COLUMNS",
    "RADAR_COLUMNS",
    "pd_pairs",
    "ranges_pairs",
]
