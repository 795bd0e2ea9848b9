"""The time law of a trajectory: ``u(t)`` along a spline ``S(u)`` under speed and acceleration limits.

``u`` is the spline's parameter (its cumulative chord length, m). :func:`time_law` finds ``u(t)`` in three
steps:

1. Time-optimal profile ``w(u) = (du/dt)^2`` under ``|v| <= v_max`` and ``|a| <= a_max`` (a forward and a
   backward pass over a dense grid of ``u``, the standard path-parameterisation recursion): with
   ``v = S' du/dt`` and ``a = S'' w + S' w' / 2`` each grid point bounds ``w`` (speed, and the
   centripetal ``|S' x S''|`` term) and ``w'`` (tangential acceleration). It runs at 95 % of ``v_max``
   and 90 % of ``a_max`` to leave room for step 2.
   Within a few metres of each end the tangential acceleration is also held to ``a_max sqrt(d / ramp)``
   (``d`` the distance to the end), so that the vehicle leaves and reaches hover with zero velocity *and*
   zero acceleration.
   The grid: 0.25 m, at least 1000 points, for the plan (``spacing=None``); the replanner's splines use a
   coarser one (:func:`coarse_spacing`, 0.5 m, no floor). The passes are not a Python loop over the grid:
   one vectorised evaluation on the caps finds where the acceleration binds, and only those stretches are
   followed point by point (:func:`_forward_pass`; the same values as the loop).
2. Smoothing: a running mean over +-2 m, which makes the slope of ``w`` (hence the acceleration)
   continuous where the optimal profile switches between accelerating, braking and riding a limit.
3. ``u(t)`` is a clamped cubic spline through the integrated ``(t, u)`` samples, so ``p(t) = S(u(t))`` is
   C^2 in time everywhere. Finally ``|v|`` and ``|a|`` are evaluated on a dense sample of the whole
   trajectory (refined around its peaks) and time is scaled uniformly (``v`` scales by 1/k, ``a`` by
   1/k^2) so that the binding limit is met to within 0.1 %: the smoothing's slack is given back, and
   any excess removed.

A variable-speed profile rather than one uniform time scaling of the whole spline: uniform scaling lets
the tightest bend set the speed of the whole flight (with a_max = 2 m/s^2, one 3 m-radius turn would hold
a 1.5 km mission to 2.4 m/s), while the profile slows down only where the curve needs it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numpy as np
from scipy.interpolate import CubicSpline

#: Grid spacing of the time-law computation along the chord parameter, m (at most; at least 1000 points).
_DU = 0.25

#: Fewest grid points of a grid given by its spacing.
_MIN_POINTS = 64

#: Half-width of the profile smoothing window, m.
_SMOOTH = 2.0

#: Limits used by the time-optimal pass, as fractions of v_max and a_max (room for the smoothing).
_V_SHARE, _A_SHARE = 0.95, 0.9


@dataclass(frozen=True)
class TimeLaw:
    """``u(t)`` as a cubic spline in the internal time ``t / scale``."""

    spline: CubicSpline
    scale: float
    duration: float


def time_law(
    geometry: CubicSpline, v_max: float, a_max: float, spacing: float | Literal["coarse"] | None = None
) -> TimeLaw:
    """Compute the time law ``u(t)`` of the module docstring (steps 1-3).

    ``spacing``: the grid of steps 1-2 along ``u``. None: the plan's fine grid (``_DU`` = 0.25 m, at least
    1000 points); ``"coarse"``: :func:`coarse_spacing` (the replanner's); a number: that spacing, m (at
    least 64 points).
    """
    u_end = float(geometry.x[-1])
    ramp = _ramp(u_end, v_max, a_max)
    if spacing is None:
        n = max(1000, int(np.ceil(u_end / _DU)) + 1)
    else:
        du = coarse_spacing(u_end, v_max, a_max) if spacing == "coarse" else float(spacing)
        if not du > 0.0:
            raise ValueError(f"spacing must be > 0 m or 'coarse', got {spacing!r}")
        n = max(_MIN_POINTS, int(np.ceil(u_end / du)) + 1)
    u = np.linspace(0.0, u_end, n)
    d1, d2 = geometry(u, 1), geometry(u, 2)
    w = _optimal_profile(u, d1, d2, _V_SHARE * v_max, _A_SHARE * a_max, ramp)
    w = _running_mean(u, w, _SMOOTH)
    u, w = _refine_ends(u, w)
    law = _fit_law(u, w)
    return _stretch_to_limits(law, geometry, v_max, a_max)


def _ramp(u_end: float, v_max: float, a_max: float) -> float:
    """Length over which the tangential acceleration grows from 0 at each end, m (step 1)."""
    return min(u_end / 3.0, max(0.1 * v_max * v_max / a_max, 2.0))


def coarse_spacing(length: float, v_max: float, a_max: float) -> float:
    """The replanner's grid spacing for a spline ``length`` m long, m: ``min(_SMOOTH / 4, ramp / 4)``.

    The finest features of the profile are set by the smoothing window (+-``_SMOOTH`` = 2 m: 9 points across
    it) and the end ramps (``ramp`` = ``0.1 v_max^2 / a_max``, 2 m at least, a third of a short spline: 4
    intervals along it, the first resolved by the end refinement): 0.5 m for the usual vehicles, twice the
    plan's 0.25 m, without its 1000-point floor. The limits hold on either grid (step 3 measures them on
    the spline itself); what the coarse grid costs is a slightly slower profile: on the replanning
    benchmark's splines the duration is within 0.5 % of a 0.05 m grid's (0.25 m: 0.11 %;
    ``tests/test_time_law.py`` bounds it).
    """
    return min(_SMOOTH / 4.0, _ramp(length, v_max, a_max) / 4.0)


def _optimal_profile(
    u: np.ndarray, d1: np.ndarray, d2: np.ndarray, v_max: float, a_max: float, ramp: float
) -> np.ndarray:
    """Forward/backward passes for the largest ``w = (du/dt)^2`` meeting the limits on the grid ``u``.

    At rest at both ends; within ``ramp`` (m) of an end the tangential acceleration is further limited to
    ``a_max sqrt(d / ramp)`` (``d`` the distance to the end), so it grows from zero: ``w ~ d^1.5`` there,
    the end is reached in finite time with zero velocity *and* zero acceleration.
    """
    A = np.einsum("ij,ij->i", d1, d1)  # noqa: N806 - |S'|^2, the usual names of the recursion
    B = np.einsum("ij,ij->i", d1, d2)  # noqa: N806 - S'.S''
    C = np.einsum("ij,ij->i", d2, d2)  # noqa: N806 - |S''|^2
    X = np.maximum(A * C - B * B, 0.0)  # noqa: N806 - |S' x S''|^2
    A = np.maximum(A, 1e-12)  # noqa: N806 - a natural spline's |S'| only vanishes in a cusp
    with np.errstate(divide="ignore"):
        w_bend = np.where(X > 1e-18, a_max * np.sqrt(A) / np.sqrt(X), np.inf)
    w_lim = np.minimum(np.minimum(v_max**2 / A, w_bend), 1e12)
    du = np.diff(u)
    mid = 0.5 * (u[1:] + u[:-1])
    soft = (
        a_max
        * np.sqrt(np.minimum(1.0, np.minimum(mid, u[-1] - mid) / ramp))
        / np.sqrt(0.5 * (A[1:] + A[:-1]))
    )
    w = w_lim.copy()
    w[0] = w[-1] = 0.0
    a2 = a_max * a_max
    w = _forward_pass(w, A, B, X, du, soft, a2)
    # the backward pass is the forward one on the reversed grid: S' changes sign (so B does), S'' does not;
    # each operation is then the negative of the original's, exactly (IEEE negation is exact)
    return _forward_pass(w[::-1], A[::-1], -B[::-1], X[::-1], du[::-1], soft[::-1], a2)[::-1]


def _forward_pass(
    w: np.ndarray,
    A: np.ndarray,  # noqa: N803 - the names of _optimal_profile
    B: np.ndarray,  # noqa: N803
    X: np.ndarray,  # noqa: N803
    du: np.ndarray,
    soft: np.ndarray,
    a2: float,
) -> np.ndarray:
    """The forward pass ``w[k+1] = min(w[k+1], F_k(w[k]))``, ``k = 0 .. n-2``, without a loop over all ``k``.

    ``F_k(w) = max(w + 2 du_k x_hi(w), 0)``, ``x_hi`` the most tangential acceleration the limits leave at
    ``k`` (the recursion of the path-parameterisation literature). Each ``w[k+1]`` depends on ``w[k]``
    alone, so the loop over every ``k`` is not needed: all the equations are evaluated at once on the upper
    bound (``w`` as given, vectorised); the few whose output is lowered start the stretches where the
    acceleration binds (leaving a hover, coming out of a bend), and only those stretches are then followed,
    point by point in increasing ``k``, each for as long as it lowers ``w``. Every other equation already
    holds, its input being the bound it was evaluated on. The result is the loop's, computed with the same
    floating-point operations (``math.sqrt`` and ``np.sqrt`` are both correctly rounded): equal to it bit for
    bit (``tests/test_time_law.py``), in the time of one vectorised pass plus the accelerating stretches.
    """
    n = len(w)
    wk = w[:-1]
    root = np.sqrt(np.maximum(A[:-1] * a2 - wk * wk * X[:-1], 0.0))
    x_hi = np.minimum((-B[:-1] * wk + root) / A[:-1], soft)
    new = np.minimum(w[1:], np.maximum(wk + 2.0 * du * x_hi, 0.0))
    starts = np.flatnonzero(new != w[1:])  # equation k lowers w[k + 1]
    if not starts.size:
        return w.copy()
    at, bt, xt = A.tolist(), B.tolist(), X.tolist()
    dul, sft, cap, ww = du.tolist(), soft.tolist(), w.tolist(), w.tolist()
    done = -1  # every equation up to this one holds
    for j in starts.tolist():
        if j <= done:
            continue  # a stretch followed from further back has passed it
        while j < n - 1:  # follow the stretch while it lowers w
            root_j = math.sqrt(max(at[j] * a2 - ww[j] * ww[j] * xt[j], 0.0))
            x = min((-bt[j] * ww[j] + root_j) / at[j], sft[j])
            lowered = min(cap[j + 1], max(ww[j] + 2.0 * dul[j] * x, 0.0))
            if lowered == ww[j + 1]:
                break
            ww[j + 1] = lowered
            j += 1
        done = j
    return np.array(ww)


def _running_mean(u: np.ndarray, w: np.ndarray, half_width: float) -> np.ndarray:
    """Average ``w`` over ``+-half_width`` (m) on the uniform grid ``u``.

    The window shrinks to half the distance to an end near the ends (so ``w(0) = 0`` and the ``d^1.5``
    rise keep their shape).
    """
    du = u[1] - u[0]
    i = np.arange(len(w))
    h = np.minimum(int(round(half_width / du)), np.minimum(i, len(w) - 1 - i) // 2)
    c = np.r_[0.0, np.cumsum(w)]
    return (c[i + h + 1] - c[i - h]) / (2 * h + 1)


def _refine_ends(u: np.ndarray, w: np.ndarray, levels: int = 16) -> tuple[np.ndarray, np.ndarray]:
    """Add points at ``d = du / 2^j`` from each end, with ``w = w(du) (d / du)^1.5`` there.

    So the time-law spline resolves the slow start and stop (``u ~ t^4`` near an end).
    """
    du = u[1] - u[0]
    d = du * 0.5 ** np.arange(levels, 0, -1)
    w_start = w[1] * (d / du) ** 1.5
    w_end = w[-2] * (d / du) ** 1.5
    uu = np.r_[u[0], u[0] + d, u[1:-1], u[-1] - d[::-1], u[-1]]
    ww = np.r_[0.0, w_start, w[1:-1], w_end[::-1], 0.0]
    return uu, ww


def _fit_law(u: np.ndarray, w: np.ndarray) -> TimeLaw:
    """Integrate ``dt = du / sqrt(w)`` and fit the clamped cubic spline ``u(t)``."""
    sigma = np.sqrt(np.maximum(w, 0.0))
    du = np.diff(u)
    with np.errstate(divide="ignore"):
        dt = 2.0 * du / (sigma[1:] + sigma[:-1])
    # The end intervals, where sigma ~ d^0.75 (d the distance to the end), integrate exactly:
    # 4 du / sigma(inner).
    dt[0] = 4.0 * du[0] / sigma[1]
    dt[-1] = 4.0 * du[-1] / sigma[-2]
    t = np.r_[0.0, np.cumsum(dt)]
    spline = CubicSpline(t, u, bc_type=((1, 0.0), (1, 0.0)))
    return TimeLaw(spline=spline, scale=1.0, duration=float(t[-1]))


def _stretch_to_limits(law: TimeLaw, geometry: CubicSpline, v_max: float, a_max: float) -> TimeLaw:
    """Scale time uniformly so that ``max |v| = v_max`` or ``max |a| = a_max`` (whichever binds, less 0.1 %).

    The maxima are found on 8 samples per interval of the time-law spline, then refined on a fine sample
    around the 16 highest peaks of each (a peak between two samples would otherwise be missed).
    """
    t_knots = law.spline.x
    frac = np.arange(8) / 8.0
    ts = np.r_[(t_knots[:-1, None] + frac[None, :] * np.diff(t_knots)[:, None]).ravel(), t_knots[-1]]
    v2, a2 = _speed_accel_squared(law, geometry, ts)
    peaks = []
    for values in (v2, a2):
        top = np.argpartition(values, -16)[-16:]
        lo, hi = ts[np.maximum(top - 1, 0)], ts[np.minimum(top + 1, len(ts) - 1)]
        peaks.append((lo[:, None] + np.linspace(0.0, 1.0, 129)[None, :] * (hi - lo)[:, None]).ravel())
    fine_v2, fine_a2 = _speed_accel_squared(law, geometry, np.concatenate(peaks))
    v_peak = float(np.sqrt(max(float(v2.max()), float(fine_v2.max()))))
    a_peak = float(np.sqrt(max(float(a2.max()), float(fine_a2.max()))))
    k = max(v_peak / v_max, float(np.sqrt(a_peak / a_max))) * (1.0 + 1e-3)
    return TimeLaw(spline=law.spline, scale=k, duration=law.duration * k)


def _speed_accel_squared(
    law: TimeLaw, geometry: CubicSpline, ts: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """``|v|^2`` and ``|a|^2`` of the unscaled law at internal times ``ts``.

    From the dot products of ``S'`` and ``S''`` (``|a|^2 = |S''|^2 u'^4 + 2 S'.S'' u'^2 u'' + |S'|^2 u''^2``):
    the same values as the norms of the vectors to round-off, in a third of the time; the square root is
    taken of the maxima only.
    """
    u = np.clip(law.spline(ts), 0.0, geometry.x[-1])
    ud, udd = law.spline(ts, 1), law.spline(ts, 2)
    d1, d2 = geometry(u, 1), geometry(u, 2)
    aa = np.einsum("ij,ij->i", d1, d1)
    bb = np.einsum("ij,ij->i", d1, d2)
    cc = np.einsum("ij,ij->i", d2, d2)
    ud2 = ud * ud
    return aa * ud2, np.maximum((cc * ud2 + 2.0 * bb * udd) * ud2 + aa * (udd * udd), 0.0)
