"""Discretisation of the LPV model: zero-order hold (exact phi-function series, scipy expm) or forward Euler.

``discretise`` is the reference (scipy's expm of the augmented matrix); the per-step path of
:class:`radarfly.control.mpc.AttitudeMPC` uses the same blocks from the truncated series of
:func:`phi_functions`, whose order :func:`series_order` makes exact to the unit roundoff. See section 2 of
``docs/attitude_mpc.md``.
"""

from __future__ import annotations

import bisect
import math

import numpy as np
import scipy.linalg

_UNIT_ROUNDOFF = 2.0**-53
#: Above this 1-norm of ``M dt`` the truncated series hands over to scipy's scaling-and-squaring expm.
SERIES_NORM_LIMIT = 0.5
#: The highest order of the truncated series.
SERIES_MAX_ORDER = 24


def discretise(a: np.ndarray, b: np.ndarray, dt: float, method: str = "zoh") -> tuple[np.ndarray, np.ndarray]:
    """Discretise ``x' = A x + B u`` over ``dt`` s: ``"zoh"`` (``expm([[A, B], [0, 0]] dt)``) or ``"euler"``.

    This is the reference implementation (scipy's expm); :class:`AttitudeMPC` uses the equivalent
    block-structured series of :func:`phi_functions` per step.
    """
    n, m = b.shape
    if method == "euler":
        return np.eye(n) + dt * a, dt * b
    if method != "zoh":
        raise ValueError(f"method must be 'zoh' or 'euler', got {method!r}")
    aug = np.zeros((n + m, n + m))
    aug[:n, :n], aug[:n, n:] = a, b
    e = scipy.linalg.expm(aug * dt)
    return e[:n, :n], e[:n, n:]


def series_order(norm: float) -> int:
    """Smallest K with ``norm^(K+1) / (K+1)! / (1 - norm/(K+2)) <= 2^-53``: the series' truncation order.

    That bound dominates the remainder of each ``sum_k X^k / (k+j)!`` (j = 0, 1, 2), so the truncated
    series equals the exact phi-functions to the unit roundoff (for ``norm < 1``).
    """
    term, k = 1.0, 0
    while k < SERIES_MAX_ORDER:
        nxt = term * norm / (k + 1)
        if nxt / (1.0 - norm / (k + 2)) <= _UNIT_ROUNDOFF:
            return k
        term, k = nxt, k + 1
    return k


def _order_limits() -> list[float]:
    """``limits[k]``: the largest norm whose :func:`series_order` is at most k (bisected to a float)."""
    limits = []
    for k in range(SERIES_MAX_ORDER):
        lo, hi = 0.0, 1.5 * SERIES_NORM_LIMIT  # the series is used up to the limit only
        if series_order(hi) <= k:
            limits.append(hi)
            continue
        while True:
            mid = 0.5 * (lo + hi)
            if mid in (lo, hi):
                break
            if series_order(mid) <= k:
                lo = mid
            else:
                hi = mid
        limits.append(lo)
    return limits


#: The norms at which :func:`series_order` steps up: ``series_order(x) == bisect_left(ORDER_LIMITS, x)``
#: (tested), a table look-up for the per-step path instead of the loop.
ORDER_LIMITS = _order_limits()


def series_order_lookup(norm: float) -> int:
    """:func:`series_order` by bisection in the precomputed table of its step points (same result)."""
    return bisect.bisect_left(ORDER_LIMITS, norm)


def phi_functions(m: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(e^{M dt}, int_0^dt e^{M s} ds, int_0^dt int_0^s e^{M v} dv ds)`` for the 3x3 rate block M.

    Because ``A = [[0, I], [0, M]]`` (angles, rates), ``expm([[A, B], [0, 0]] dt)`` is built from these
    three matrices only: ``Ad = [[I, phi1], [0, phi0]]``, ``Bd = [[phi2 B_r], [phi1 B_r]]``. Each is the
    series ``dt^j sum_k (M dt)^k / (k+j)!`` truncated at :func:`series_order` (exact to the unit roundoff);
    for ``||M dt||_1 > 0.5`` the 9x9 augmented matrix goes to ``scipy.linalg.expm`` instead.
    """
    x = m * dt
    norm = float(np.abs(x).sum(axis=0).max())
    if norm > SERIES_NORM_LIMIT:
        aug = np.zeros((9, 9))
        aug[0:3, 3:6] = np.eye(3)
        aug[3:6, 3:6] = m
        aug[3:6, 6:9] = np.eye(3)
        e = scipy.linalg.expm(aug * dt)
        return e[3:6, 3:6], e[0:3, 3:6], e[0:3, 6:9]
    order = series_order(norm)
    powers = np.empty((order + 1, 3, 3))
    powers[0] = np.eye(3)
    for k in range(1, order + 1):
        np.matmul(powers[k - 1], x, out=powers[k])
    coeffs = SERIES_COEFFS[:, : order + 1] * dt_powers(dt)
    phi = (coeffs @ powers.reshape(order + 1, 9)).reshape(3, 3, 3)
    return phi[0], phi[1], phi[2]


def dt_powers(dt: float) -> np.ndarray:
    """The column ``(1, dt, dt^2)``: row j scales the series coefficients of ``dt^j sum X^k / (k+j)!``."""
    return np.array([[1.0], [dt], [dt * dt]])


#: ``1 / (k + j)!`` for j = 0, 1, 2 (rows) and k = 0..SERIES_MAX_ORDER (columns).
SERIES_COEFFS = np.array(
    [[1.0 / math.factorial(k + j) for k in range(SERIES_MAX_ORDER + 1)] for j in range(3)]
)


def lag_gammas(x: float, count: int) -> np.ndarray:
    """``gamma_k(x) = int_0^1 w^k / k! e^{-x (1 - w)} dw`` for k = 0..count-1 (``x = dt / tau``).

    By parts ``gamma_k = 1/(k+1)! - x gamma_{k+1}``, ``gamma_0 = (1 - e^{-x}) / x``. The recursion is run in
    its stable direction: forward (``gamma_{k+1} = (1/(k+1)! - gamma_k) / x``, errors divided by x) for
    x > 1, backward from 40 orders further with ``gamma = 0`` there (errors multiplied by x <= 1) otherwise;
    the absolute error is a few units of roundoff of ``gamma_0`` either way.
    """
    out = np.empty(count)
    if x > 1.0:
        g = -math.expm1(-x) / x
        for k in range(count):
            out[k] = g
            g = (1.0 / math.factorial(k + 1) - g) / x
        return out
    g = 0.0
    for k in range(count + 40, -1, -1):
        g = 1.0 / math.factorial(k + 1) - x * g
        if k < count:
            out[k] = g
    return out


def lag_series_coefficients(dt: float, tau: float) -> tuple[np.ndarray, np.ndarray, float]:
    """The ZOH of the motor lag on the powers ``X^k B`` (``X = M dt``): ``(c_ang, c_rate, alpha)``.

    With the acting moment ``m(s) = u + (m0 - u) e^{-s/tau}`` over a step of constant command u, the
    rates and angles of eq. (17) gain ``E (m0 - u)`` on top of the held-input response ``Bd u``:
    ``E_rate = int_0^dt e^{M (dt-s)} B e^{-s/tau} ds = sum_k dt gamma_k X^k B`` and
    ``E_ang = sum_k dt^2 gamma_{k+1} X^k B`` (:func:`lag_gammas` at ``x = dt / tau``), and
    ``m1 = alpha m0 + (1 - alpha) u``, ``alpha = e^{-dt/tau}``. ``gamma_k <= 1/(k+1)!``: the series
    truncates at the same order as the phi-functions (:func:`series_order`).
    """
    x = dt / tau
    g = lag_gammas(x, SERIES_MAX_ORDER + 2)
    return dt * dt * g[1:], dt * g[:-1], math.exp(-x)
