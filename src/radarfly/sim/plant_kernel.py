"""The single flight's plant between two control steps as one compiled call (numba), when numba is installed.

:class:`radarfly.sim.loop.simulate`'s readable plant is the specification: per sub-step the gust update of
:meth:`radarfly.sim.disturbance.DisturbanceModel.external_terms`, the clamp and the motor lag of
:meth:`radarfly.vehicle.Quadrotor.step_floats` and its RK4 kernel (``radarfly.vehicle.plant._rk4``).
:func:`advance` runs the same scalar operations in the same order over a control period (numba's default
floating point: no fast-math, no reassociation), and :func:`measure` adds the measurement noise as
:meth:`DisturbanceModel.measure_vector` does, so a flight equals the readable one to roundoff (tested
to 1e-9 on every logged array). The random draws are the model's own stream, drawn in blocks by the
caller in the order the readable loop draws them (per step: 12 noise draws, then 3 per sub-step for the
gusts). Without numba :data:`AVAILABLE` is False and the loop keeps its readable plant.
"""

from __future__ import annotations

import math

import numpy as np

from radarfly.runtime.jit import AVAILABLE
from radarfly.runtime.jit import jit as _jit
from radarfly.scenario import DisturbanceConfig
from radarfly.vehicle import VehicleParams

#: Layout of the plant's constants (:func:`plant_constants`).
PLANT_FIELDS = (
    "mass", "g", "ct", "ct_arm", "cq", "rotor_inertia", "Ixx", "Iyy", "Izz", "x_frame", "omega_min",
    "omega_max", "lag", "lag_alpha", "h", "n_sub",
)  # fmt: skip
#: Layout of the disturbance's floats (:func:`disturbance_floats`): force, wind, drag, gust, a, b, gusty.
DIST_SIZE = 16


def _advance(x: np.ndarray, motors: np.ndarray, w: np.ndarray, pc: np.ndarray, dist: np.ndarray,
             draws: np.ndarray) -> None:  # fmt: skip
    """One control period of the plant in place: ``x`` (12,) state, ``motors`` (4,) actual speeds (lag).

    ``w`` (4,) the command held over the period, ``pc`` the constants (:data:`PLANT_FIELDS`), ``dist``
    the disturbance (:data:`DIST_SIZE` floats; its gust, entries 9-11, is advanced in place), ``draws``
    the gusts' normal draws (3 per sub-step; read only when gusty).
    """
    m, g, ct, ct_arm, cq, jtp = pc[0], pc[1], pc[2], pc[3], pc[4], pc[5]
    ixx, iyy, izz, x_frame, lo, hi = pc[6], pc[7], pc[8], pc[9] != 0.0, pc[10], pc[11]
    lag, alpha, dt, n_sub = pc[12] != 0.0, pc[13], pc[14], int(pc[15])
    fx, fy, fz, dx, dy, dz = dist[0], dist[1], dist[2], dist[6], dist[7], dist[8]
    ga, gb, gusty = dist[12], dist[13], dist[14] != 0.0
    c0 = lo if w[0] < lo else (hi if w[0] > hi else w[0])
    c1 = lo if w[1] < lo else (hi if w[1] > hi else w[1])
    c2 = lo if w[2] < lo else (hi if w[2] > hi else w[2])
    c3 = lo if w[3] < lo else (hi if w[3] > hi else w[3])
    a, b, c, d = np.empty(9), np.empty(9), np.empty(9), np.empty(9)
    h2 = 0.5 * dt
    s = dt / 6.0
    for j in range(n_sub):
        g0, g1, g2 = dist[9], dist[10], dist[11]
        if gusty:  # external_terms: g = a g + b n per axis
            g0 = ga * g0 + gb * draws[3 * j]
            g1 = ga * g1 + gb * draws[3 * j + 1]
            g2 = ga * g2 + gb * draws[3 * j + 2]
            dist[9], dist[10], dist[11] = g0, g1, g2
        wx, wy, wz = dist[3] + g0, dist[4] + g1, dist[5] + g2
        s0, s1, s2, s3 = c0, c1, c2, c3
        if lag:  # step_floats: the lag's exact step, the mid-step speed
            n0 = c0 + (motors[0] - c0) * alpha
            n1 = c1 + (motors[1] - c1) * alpha
            n2 = c2 + (motors[2] - c2) * alpha
            n3 = c3 + (motors[3] - c3) * alpha
            s0, s1, s2, s3 = (
                0.5 * (motors[0] + n0),
                0.5 * (motors[1] + n1),
                0.5 * (motors[2] + n2),
                0.5 * (motors[3] + n3),
            )
            motors[0], motors[1], motors[2], motors[3] = n0, n1, n2, n3
        q0, q1, q2, q3 = s0 * s0, s1 * s1, s2 * s2, s3 * s3  # _motor_terms
        u1 = ct * (q0 + q1 + q2 + q3)
        u2 = ct_arm * (q0 + q1 - q2 - q3) if x_frame else ct_arm * (q1 - q3)
        u3 = ct_arm * (q1 + q2 - q0 - q3) if x_frame else ct_arm * (q2 - q0)
        u4 = cq * (-q0 + q1 - q2 + q3)
        bo = s0 - s1 + s2 - s3
        u1m = u1 / m
        x0, x1, x2, x3, x4, x5 = x[0], x[1], x[2], x[3], x[4], x[5]
        x6, x7, x8, x9, x10, x11 = x[6], x[7], x[8], x[9], x[10], x[11]
        _acc(x3, x4, x5, x6, x7, x8, x9, x10, x11, u1m, u2, u3, u4, bo, m, g, jtp, ixx, iyy, izz,
             fx, fy, fz, wx, wy, wz, dx, dy, dz, a)  # fmt: skip
        _acc(x3 + h2 * a[0], x4 + h2 * a[1], x5 + h2 * a[2], x6 + h2 * a[3], x7 + h2 * a[4], x8 + h2 * a[5],
             x9 + h2 * a[6], x10 + h2 * a[7], x11 + h2 * a[8], u1m, u2, u3, u4, bo, m, g, jtp, ixx, iyy,
             izz, fx, fy, fz, wx, wy, wz, dx, dy, dz, b)  # fmt: skip
        _acc(x3 + h2 * b[0], x4 + h2 * b[1], x5 + h2 * b[2], x6 + h2 * b[3], x7 + h2 * b[4], x8 + h2 * b[5],
             x9 + h2 * b[6], x10 + h2 * b[7], x11 + h2 * b[8], u1m, u2, u3, u4, bo, m, g, jtp, ixx, iyy,
             izz, fx, fy, fz, wx, wy, wz, dx, dy, dz, c)  # fmt: skip
        _acc(x3 + dt * c[0], x4 + dt * c[1], x5 + dt * c[2], x6 + dt * c[3], x7 + dt * c[4], x8 + dt * c[5],
             x9 + dt * c[6], x10 + dt * c[7], x11 + dt * c[8], u1m, u2, u3, u4, bo, m, g, jtp, ixx, iyy,
             izz, fx, fy, fz, wx, wy, wz, dx, dy, dz, d)  # fmt: skip
        x[0] = x0 + s * (x3 + 2.0 * (x3 + h2 * a[0]) + 2.0 * (x3 + h2 * b[0]) + (x3 + dt * c[0]))
        x[1] = x1 + s * (x4 + 2.0 * (x4 + h2 * a[1]) + 2.0 * (x4 + h2 * b[1]) + (x4 + dt * c[1]))
        x[2] = x2 + s * (x5 + 2.0 * (x5 + h2 * a[2]) + 2.0 * (x5 + h2 * b[2]) + (x5 + dt * c[2]))
        xs = (x3, x4, x5, x6, x7, x8, x9, x10, x11)
        for e in range(9):
            x[3 + e] = xs[e] + s * (a[e] + 2.0 * b[e] + 2.0 * c[e] + d[e])


def _acc(vx: float, vy: float, vz: float, phi: float, theta: float, psi: float, p: float, q: float,
         r: float, u1m: float, u2: float, u3: float, u4: float, bo: float, m: float, g: float, jtp: float,
         ixx: float, iyy: float, izz: float, fx: float, fy: float, fz: float, wx: float, wy: float,
         wz: float, dx: float, dy: float, dz: float, out: np.ndarray) -> None:  # fmt: skip
    """``accelerations`` of ``radarfly.vehicle.plant._rk4`` into ``out`` (9,): the same expressions."""
    cf, sf = math.cos(phi), math.sin(phi)
    cth, sth = math.cos(theta), math.sin(theta)
    cp, sp = math.cos(psi), math.sin(psi)
    yaw_part = sf * q + cf * r
    out[0] = (cp * sth * cf + sp * sf) * u1m + (fx - dx * (vx - wx)) / m
    out[1] = (sp * sth * cf - cp * sf) * u1m + (fy - dy * (vy - wy)) / m
    out[2] = cth * cf * u1m - g + (fz - dz * (vz - wz)) / m
    out[3] = p + yaw_part * (sth / cth)
    out[4] = cf * q - sf * r
    out[5] = yaw_part / cth
    out[6] = ((iyy - izz) * q * r - jtp * q * bo + u2) / ixx
    out[7] = ((izz - ixx) * p * r + jtp * p * bo + u3) / iyy
    out[8] = ((ixx - iyy) * p * q + u4) / izz


def _measure(x: np.ndarray, std: np.ndarray, draws: np.ndarray, out: np.ndarray) -> None:
    """``out = x + std n`` per component (``std`` (12,), ``draws`` (12,)): ``measure_vector``'s sums."""
    for e in range(12):
        out[e] = x[e] + std[e] * draws[e]


def plant_constants(params: VehicleParams, h: float, n_sub: int) -> np.ndarray:
    """The plant's constants for :func:`advance` (:data:`PLANT_FIELDS`): ``n_sub`` sub-steps of ``h`` s."""
    lag = params.motor_tau > 0.0
    ct = params.ct
    return np.array(
        [params.mass, params.g, ct, ct * params.moment_arm, params.cq, params.rotor_inertia, params.Ixx,
         params.Iyy, params.Izz, float(params.frame == "x"), params.omega_min, params.omega_max, float(lag),
         math.exp(-h / params.motor_tau) if lag else 0.0, h, float(n_sub)]
    )  # fmt: skip


def disturbance_floats(cfg: DisturbanceConfig, gust: np.ndarray, h: float) -> np.ndarray:
    """The disturbance's floats for :func:`advance` (:data:`DIST_SIZE`) at the gust ``gust`` (3,), m/s.

    Force, wind, drag, the gust, and ``external_terms``' factors ``a``, ``b`` of a sub-step of ``h`` s
    with the flag of gusts on.
    """
    out = np.zeros(DIST_SIZE)
    out[0:9] = (*cfg.force, *cfg.wind, *cfg.drag)
    out[9:12] = gust
    if cfg.gust_std > 0.0:
        a = math.exp(-h / cfg.gust_tau)
        out[12:15] = (a, cfg.gust_std * math.sqrt(1.0 - a * a), 1.0)
    return out


_acc = _jit(_acc)
advance = _jit(_advance)
measure = _jit(_measure)

__all__ = [
    "AVAILABLE", "DIST_SIZE", "PLANT_FIELDS", "advance", "disturbance_floats", "measure", "plant_constants",
]  # fmt: skip
