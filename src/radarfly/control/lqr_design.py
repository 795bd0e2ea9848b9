"""The LQR baseline's design: Bryson weights fitted to the design bandwidths, per channel of the hover model.

Moved out of :mod:`radarfly.control.baselines` (the controller stays there) when the motor lag joined the
model: with ``params.motor_tau > 0`` every channel carries its actuator state, the acting moment (or thrust)
``m' = (u - m) / tau`` - the textbook LQR for a lagged actuator: the lag is part of the plant the Riccati
equation sees, and the gain acts on the acting moment as on any other state (estimated by running the lag
on the commands, as the cascade does). See ``docs/control.md`` sections 6 and 12.
"""

from __future__ import annotations

import functools
import math
from typing import Any

import numpy as np
import scipy.linalg
import scipy.optimize

from radarfly.errors import ScenarioError
from radarfly.vehicle import VehicleParams


def zoh(a: np.ndarray, b: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Zero-order-hold discretisation of ``x' = A x + B u`` (matrix exponential of the block matrix)."""
    n, m = b.shape
    blk = np.zeros((n + m, n + m))
    blk[:n, :n], blk[:n, n:] = a, b
    e = scipy.linalg.expm(blk * dt)
    return e[:n, :n], e[:n, n:]


def _dlqr(a: np.ndarray, b: np.ndarray, q: np.ndarray, r: np.ndarray) -> np.ndarray:
    p = scipy.linalg.solve_discrete_are(a, b, q, r)
    return np.linalg.solve(r + b.T @ p @ b, b.T @ p @ a)


def _continuous_pole_magnitudes(a: np.ndarray, b: np.ndarray, k: np.ndarray, dt: float) -> np.ndarray:
    z = np.linalg.eigvals(a - b @ k)
    return np.sort(np.abs(np.log(z.astype(complex)) / dt))


def _horizontal_channel(
    g: float, inertia: float, integral: bool, tau: float = 0.0
) -> tuple[np.ndarray, np.ndarray]:
    """x-channel of the hover model: states (x, vx, theta, q[, ix]), input U3: x'' = g theta, q' = U3/Iyy.

    With the motor lag (tau > 0) the acting moment m is the last state: ``q' = m/Iyy``, ``m' = (U3 - m)/tau``.
    """
    n = (5 if integral else 4) + (1 if tau > 0.0 else 0)
    a = np.zeros((n, n))
    a[0, 1], a[1, 2], a[2, 3] = 1.0, g, 1.0
    if integral:
        a[4, 0] = 1.0
    b = np.zeros((n, 1))
    return _lagged(a, b, 3, 1.0 / inertia, tau)


def _lagged(a: np.ndarray, b: np.ndarray, row: int, gain: float, tau: float) -> tuple[np.ndarray, np.ndarray]:
    """The input enters ``row`` with ``gain``, directly (tau = 0) or through the lag state, the last one."""
    if tau > 0.0:
        a[row, -1], a[-1, -1], b[-1, 0] = gain, -1.0 / tau, 1.0 / tau
    else:
        b[row, 0] = gain
    return a, b


#: Largest |log(pole magnitude / bandwidth)| accepted from the weight fit of :func:`lqr_design` (0.1 %).
POLE_FIT_TOLERANCE = 1e-3


def checked_lqr_design(
    params: VehicleParams, dt: float, w_pos: float, w_att: float, w_yaw: float, integral: bool
) -> dict[str, Any]:
    """:func:`lqr_design` at the vehicle's ``motor_tau``; a design no weights reach is a ScenarioError.

    Not every pair of bandwidths has Bryson weights that place the horizontal channel's poles there: with the
    attitude bandwidth too close to (or below) the position bandwidth the Riccati equation has no stabilising
    solution or the fit ends away from the targets. The settings check and the constructor both call this, so
    a table accepted at load builds.
    """
    try:
        return lqr_design(params, dt, w_pos, w_att, w_yaw, integral, float(params.motor_tau))
    except (np.linalg.LinAlgError, ValueError) as exc:
        raise ScenarioError(
            "controller.lqr.bandwidth_attitude",
            f"no LQR design places the poles at position {w_pos:.4g} / attitude {w_att:.4g} / yaw "
            f"{w_yaw:.4g} rad/s ({exc}); keep bandwidth_attitude several times above bandwidth_position",
        ) from None


@functools.lru_cache(maxsize=64)
def lqr_design(
    params: VehicleParams,
    dt: float,
    w_pos: float,
    w_att: float,
    w_yaw: float,
    integral: bool,
    tau: float = 0.0,
) -> dict[str, Any]:
    """Design the per-channel discrete LQR gains of the 15-state (12 + 3 integrals) hover model.

    Bryson-weighted and matched to the design bandwidths (see the module docstring). Cached: the design is a
    pure function.

    Returns a dict with the gain rows ``kx`` (x, vx, theta, q[, ix]) -> U3, ``ky`` (the same for y with
    phi, p -> U2, signs folded in), ``kz`` (z, vz[, iz]) -> delta U1, ``kyaw`` (psi, r) -> U4, the allowances
    and the closed-loop pole magnitudes (rad/s). ``tau`` > 0: every row ends with the gain on its acting
    moment (or thrust, for ``kz``), the Bryson allowance of that state the input's own bound; the fitted
    poles are the slow ones and the next two (the actuator's own pole is left where the weights put it).
    """
    lo, hi = params.input_bounds()
    g = params.g
    lag = [tau] if tau > 0.0 else []
    ax, bx = _horizontal_channel(g, params.Iyy, integral, tau)
    axd, bxd = zoh(ax, bx, dt)

    def weights(e_pos: float, e_att: float, u_max: float = float(hi[2])) -> np.ndarray:
        allow = [e_pos, w_pos * e_pos, e_att, w_att * e_att] + ([e_pos / w_pos] if integral else [])
        return np.diag(1.0 / np.square(allow + [u_max for _ in lag]))

    r3 = np.array([[1.0 / hi[2] ** 2]])
    n_slow = 3 if integral else 2

    def residual(logs: np.ndarray) -> np.ndarray:
        e_pos, e_att = math.exp(logs[0]), math.exp(logs[1])
        k = _dlqr(axd, bxd, weights(e_pos, e_att), r3)
        mags = _continuous_pole_magnitudes(axd, bxd, k, dt)
        slow = math.exp(np.mean(np.log(mags[:n_slow])))
        fast = math.exp(np.mean(np.log(mags[n_slow : n_slow + 2])))
        return np.array([math.log(slow / w_pos), math.log(fast / w_att)])

    sol = scipy.optimize.fsolve(residual, np.log([0.1, 0.05]), full_output=True, xtol=1e-8)
    logs = sol[0]
    if not np.all(np.abs(residual(logs)) < POLE_FIT_TOLERANCE):
        raise np.linalg.LinAlgError("the Bryson weights found place the poles away from the bandwidths")
    e_pos, e_att = math.exp(logs[0]), math.exp(logs[1])
    kx = _dlqr(axd, bxd, weights(e_pos, e_att), r3)[0]
    poles_x = _continuous_pole_magnitudes(axd, bxd, kx[None, :], dt)

    # y channel: y'' = -g phi, p' = U2/Ixx. With phi' = -theta' the channel is the x channel with the
    # attitude sign flipped; design it with its own inertia and fold the sign into the angle/rate gains.
    ay, by = _horizontal_channel(g, params.Ixx, integral, tau)
    ayd, byd = zoh(ay, by, dt)
    r2 = np.array([[1.0 / hi[1] ** 2]])
    ky = _dlqr(ayd, byd, weights(e_pos, e_att, float(hi[1])), r2)[0]

    # z channel: z'' = dU1/m, states (z, vz[, iz]); Bryson with the same e_pos, fitted so the geometric mean
    # of its poles is omega_pos.
    nz = (3 if integral else 2) + len(lag)
    az = np.zeros((nz, nz))
    az[0, 1] = 1.0
    if integral:
        az[2, 0] = 1.0
    az, bz = _lagged(az, np.zeros((nz, 1)), 1, 1.0 / params.mass, tau)
    azd, bzd = zoh(az, bz, dt)
    du1 = float(hi[0] - params.hover_thrust)

    def z_weights(e: float) -> np.ndarray:
        allow = [e, w_pos * e] + ([e / w_pos] if integral else [])
        return np.diag(1.0 / np.square(allow + [du1 for _ in lag]))

    def z_res(loge: float) -> float:
        k = _dlqr(azd, bzd, z_weights(math.exp(loge)), np.array([[1.0 / du1**2]]))
        mags = _continuous_pole_magnitudes(azd, bzd, k, dt)[: nz - len(lag)]
        return math.log(math.exp(np.mean(np.log(mags))) / w_pos)

    ez = math.exp(scipy.optimize.brentq(z_res, math.log(1e-6), math.log(1e3)))
    kz = _dlqr(azd, bzd, z_weights(ez), np.array([[1.0 / du1**2]]))[0]

    eyaw, kyaw = _yaw_channel(params, dt, w_yaw, tau)
    return {
        "kx": kx,
        "ky": ky,
        "kz": kz,
        "kyaw": kyaw,
        "e_pos": e_pos,
        "e_att": e_att,
        "e_z": ez,
        "e_yaw": eyaw,
        "poles_x": poles_x,
        "converged": int(sol[2]) == 1,
    }


@functools.lru_cache(maxsize=16)
def _yaw_channel(params: VehicleParams, dt: float, w_yaw: float, tau: float) -> tuple[float, np.ndarray]:
    """The yaw channel's Bryson allowance and gain row: psi' = r, r' = U4/Izz (fitted to ``w_yaw``).

    Its own cache: the channel depends on the yaw bandwidth alone, which the tuning's knobs leave as it is.
    """
    lo, hi = params.input_bounds()
    lag = [tau] if tau > 0.0 else []
    ayaw = np.zeros((2 + len(lag), 2 + len(lag)))
    ayaw[0, 1] = 1.0
    ayaw, byaw = _lagged(ayaw, np.zeros((2 + len(lag), 1)), 1, 1.0 / params.Izz, tau)
    ayd_, byd_ = zoh(ayaw, byaw, dt)
    r4 = np.array([[1.0 / hi[3] ** 2]])

    def yaw_weights(e: float) -> np.ndarray:
        return np.diag(1.0 / np.square([e, w_yaw * e] + [float(hi[3]) for _ in lag]))

    def yaw_res(loge: float) -> float:
        k = _dlqr(ayd_, byd_, yaw_weights(math.exp(loge)), r4)
        mags = _continuous_pole_magnitudes(ayd_, byd_, k, dt)[:2]
        return math.log(math.exp(np.mean(np.log(mags))) / w_yaw)

    eyaw = math.exp(scipy.optimize.brentq(yaw_res, math.log(1e-8), math.log(1e3)))
    kyaw = _dlqr(ayd_, byd_, yaw_weights(eyaw), r4)[0]
    kyaw.setflags(write=False)  # shared by every design of this yaw bandwidth
    return eyaw, kyaw


__all__ = ["POLE_FIT_TOLERANCE", "checked_lqr_design", "lqr_design", "zoh"]
