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

from dataclasses import dataclass

import numpy as np
from scipy.interpolate import CubicSpline

#: Grid spacing of the time-law computation along the chord parameter, m (at most; at least 1000 points).
_DU = 0.25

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


def time_law(geometry: CubicSpline, v_max: float, a_max: float) -> TimeLaw:
    """Compute the time law ``u(t)`` of the module docstring (steps 1-3)."""
    u_end = float(geometry.x[-1])
    n = max(1000, int(np.ceil(u_end / _DU)) + 1)
    u = np.linspace(0.0, u_end, n)
    d1, d2 = geometry(u, 1), geometry(u, 2)
    ramp = min(u_end / 3.0, max(0.1 * v_max * v_max / a_max, 2.0))
    w = _optimal_profile(u, d1, d2, _V_SHARE * v_max, _A_SHARE * a_max, ramp)
    w = _running_mean(u, w, _SMOOTH)
    u, w = _refine_ends(u, w)
    law = _fit_law(u, w)
    return _stretch_to_limits(law, geometry, v_max, a_max)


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
    a2 = a_max * a_max
    At, Bt, Xt, dul, sft = A.tolist(), B.tolist(), X.tolist(), du.tolist(), soft.tolist()  # noqa: N806
    w = w_lim.tolist()
    w[0] = w[-1] = 0.0
    for k in range(len(w) - 1):  # forward: the most the tangential acceleration allows
        root = max(At[k] * a2 - w[k] * w[k] * Xt[k], 0.0) ** 0.5
        x_hi = min((-Bt[k] * w[k] + root) / At[k], sft[k])
        w[k + 1] = min(w[k + 1], max(w[k] + 2.0 * dul[k] * x_hi, 0.0))
    for k in range(len(w) - 1, 0, -1):  # backward: the most the braking allows
        root = max(At[k] * a2 - w[k] * w[k] * Xt[k], 0.0) ** 0.5
        x_lo = max((-Bt[k] * w[k] - root) / At[k], -sft[k - 1])
        w[k - 1] = min(w[k - 1], max(w[k] - 2.0 * dul[k - 1] * x_lo, 0.0))
    return np.array(w)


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
    v, a = _speed_accel(law, geometry, ts)
    peaks = []
    for values in (v, a):
        top = np.argsort(values)[-16:]
        lo, hi = ts[np.maximum(top - 1, 0)], ts[np.minimum(top + 1, len(ts) - 1)]
        peaks.append((lo[:, None] + np.linspace(0.0, 1.0, 129)[None, :] * (hi - lo)[:, None]).ravel())
    fine_v, fine_a = _speed_accel(law, geometry, np.concatenate(peaks))
    v_peak = max(float(v.max()), float(fine_v.max()))
    a_peak = max(float(a.max()), float(fine_a.max()))
    k = max(v_peak / v_max, float(np.sqrt(a_peak / a_max))) * (1.0 + 1e-3)
    return TimeLaw(spline=law.spline, scale=k, duration=law.duration * k)


def _speed_accel(law: TimeLaw, geometry: CubicSpline, ts: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """|v| and |a| of the unscaled law at internal times ``ts``."""
    u = np.clip(law.spline(ts), 0.0, geometry.x[-1])
    ud, udd = law.spline(ts, 1), law.spline(ts, 2)
    d1, d2 = geometry(u, 1), geometry(u, 2)
    v = np.linalg.norm(d1 * ud[:, None], axis=1)
    a = np.linalg.norm(d2 * (ud * ud)[:, None] + d1 * udd[:, None], axis=1)
    return v, a
