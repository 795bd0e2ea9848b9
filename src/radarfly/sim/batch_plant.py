"""The batched plant: the quadrotor of B flights as arrays (the plant of ``rf.fly_many``'s lockstep).

:class:`BatchPlant` steps B flights' plants together: the RK4 (or Euler) sub-steps of
:meth:`radarfly.vehicle.Quadrotor.step_lists`, the motor lag and the input delay line, with the same
floating-point operations in the same order, so each row equals the single plant's state. The gusts of
each flight are drawn from its own Generator in the order the single flight draws them. With numba
installed a control period is one compiled call (:mod:`radarfly.sim.batch_kernel`), else numpy arrays.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from radarfly.sim import batch_kernel
from radarfly.vehicle import QuadState, VehicleParams


def _plant_columns(params: Sequence[VehicleParams]) -> dict[str, np.ndarray]:
    """The per-flight constants of the plant as (B,) arrays (``_plant_constants`` of each flight)."""

    def col(values: Sequence[float]) -> np.ndarray:
        return np.array(values, dtype=float)

    return {
        "m": col([p.mass for p in params]),
        "g": col([p.g for p in params]),
        "ct": col([p.ct for p in params]),
        "ct_arm": col([p.ct * p.moment_arm for p in params]),
        "cq": col([p.cq for p in params]),
        "jtp": col([p.rotor_inertia for p in params]),
        "ixx": col([p.Ixx for p in params]),
        "iyy": col([p.Iyy for p in params]),
        "izz": col([p.Izz for p in params]),
        "xf": np.array([p.frame == "x" for p in params]),
        "lo": col([p.omega_min for p in params]),
        "hi": col([p.omega_max for p in params]),
    }


def motor_terms_batch(w: np.ndarray, c: dict[str, np.ndarray]) -> np.ndarray:
    """(U1, U2, U3, U4, Omega) (5, B) of the rotor speeds ``w`` (4, B), as the single plant's motor terms."""
    w1, w2, w3, w4 = w
    s1, s2, s3, s4 = w1 * w1, w2 * w2, w3 * w3, w4 * w4
    ct_arm, xf = c["ct_arm"], c["xf"]
    if xf.any():
        u2 = np.where(xf, ct_arm * (s1 + s2 - s3 - s4), ct_arm * (s2 - s4))
        u3 = np.where(xf, ct_arm * (s2 + s3 - s1 - s4), ct_arm * (s3 - s1))
    else:
        u2, u3 = ct_arm * (s2 - s4), ct_arm * (s3 - s1)
    return np.array(
        [c["ct"] * (s1 + s2 + s3 + s4), u2, u3, c["cq"] * (-s1 + s2 - s3 + s4), w1 - w2 + w3 - w4]
    )


def derivative_batch(x: np.ndarray, u: np.ndarray, c: dict[str, np.ndarray], ext: np.ndarray) -> np.ndarray:
    """The state derivative of B flights, (12, B): :func:`radarfly.vehicle.derivative` column by column.

    ``x`` (12, B) the states, ``u`` (5, B) the motor terms of :func:`motor_terms_batch`, ``ext`` (9, B) the
    force, wind and drag. The operations are the single plant's, in its order (equal to the last bit).
    """
    _, _, _, vx, vy, vz, phi, theta, psi, p, q, r = x
    u1, u2, u3, u4, big_omega = u
    m, g, jtp, ixx, iyy, izz = c["m"], c["g"], c["jtp"], c["ixx"], c["iyy"], c["izz"]
    fx, fy, fz, wx, wy, wz, dx, dy, dz = ext

    cf, sf = np.cos(phi), np.sin(phi)
    cth, sth = np.cos(theta), np.sin(theta)
    cp, sp = np.cos(psi), np.sin(psi)
    cp_sth, sp_sth = cp * sth, sp * sth  # (cp sth) sf: the single plant's order of the products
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
    ax = r11 * ax_b + r12 * ay_b + r13 * az_b
    ay = r21 * ax_b + r22 * ay_b + r23 * az_b
    az = r31 * ax_b + r32 * ay_b + r33 * az_b

    tan_theta = sth / cth  # euler_rates_from_trig, written out on the rows
    yaw_part = sf * q + cf * r
    dphi, dtheta, dpsi = p + yaw_part * tan_theta, cf * q - sf * r, yaw_part / cth

    dp = ((iyy - izz) * q * r - jtp * q * big_omega + u2) / ixx
    dq = ((izz - ixx) * p * r + jtp * p * big_omega + u3) / iyy
    dr = ((ixx - iyy) * p * q + u4) / izz
    return np.array([vx, vy, vz, ax, ay, az, dphi, dtheta, dpsi, dp, dq, dr])


class _Gusts:
    """The disturbance models of the rows: the external input of each sub-step as a (B, 9) array.

    Rows without a model get zeros (:class:`~radarfly.vehicle.ExternalInput`'s defaults). The gusts of a
    row advance as :meth:`DisturbanceModel.external` does, from the row's own Generator: the ``n_sub``
    draws of a control step are taken at once (``standard_normal((n_sub, 3))`` reads the stream as
    ``n_sub`` calls of ``standard_normal(3)`` do).
    """

    def __init__(self, models: Sequence[Any], h: float) -> None:
        b = len(models)
        self.models = list(models)
        self.base = np.zeros((b, 9))  # force, wind (without the gust), drag
        self.gust = np.zeros((b, 3))
        a, c = np.zeros((b, 1)), np.zeros((b, 1))
        self.gusty: list[int] = []
        for i, mdl in enumerate(models):
            if mdl is None:
                continue
            cfg = mdl.cfg
            self.base[i] = [*cfg.force, *cfg.wind, *cfg.drag]
            self.gust[i] = mdl.gust
            if cfg.gust_std > 0.0:
                ai = math.exp(-h / cfg.gust_tau)
                a[i], c[i] = ai, cfg.gust_std * math.sqrt(1.0 - ai * ai)
                self.gusty.append(i)
        self.a, self.c = a, c
        self._base_t = np.ascontiguousarray(self.base.T)

    def keep(self, rows: np.ndarray) -> None:
        """Keep only ``rows`` (in that order)."""
        self.models = [self.models[i] for i in rows]
        self.base, self.gust, self.a, self.c = self.base[rows], self.gust[rows], self.a[rows], self.c[rows]
        self._base_t = np.ascontiguousarray(self.base.T)
        pos = {int(r): j for j, r in enumerate(rows)}
        self.gusty = [pos[i] for i in self.gusty if i in pos]

    def draws(self, n_sub: int) -> np.ndarray | None:
        """The normal draws of one control step's sub-steps, (G, n_sub, 3) for the gusty rows."""
        if not self.gusty:
            return None
        return np.stack([self.models[i].rng.standard_normal((n_sub, 3)) for i in self.gusty])

    def external(self, j: int, draws: np.ndarray | None) -> np.ndarray:
        """The (9, B) input of sub-step ``j`` (advancing the gusts with ``draws[:, j]``)."""
        if draws is None:
            return self._base_t
        g = self.gusty
        self.gust[g] = self.a[g] * self.gust[g] + self.c[g] * draws[:, j]
        ext = self._base_t.copy()
        ext[3:6] += self.gust.T
        return ext

    def sync(self) -> None:
        """Write the gusts back into the models (their state after the flights)."""
        for i in self.gusty:
            self.models[i].gust = self.gust[i].copy()


class BatchPlant:
    """The plant of B flights as arrays: ``n_sub`` sub-steps of ``h`` per control step, commands held.

    Each row is :class:`radarfly.sim.loop._Plant` of one flight: the command passes through the delay line
    (``n_delay`` sub-steps, the start's speeds before), is clamped to the motor bounds, lags (with
    ``motor_tau > 0``: exact first-order lag, mid-step speed into the integrator) and drives RK4 or Euler
    under the flight's disturbance. The flights share ``n_sub``, ``h``, the integrator, ``n_delay`` and
    whether the motors lag (``simulate_many`` groups them so); their airframes and disturbances differ.

    Parameters
    ----------
    params
        The plants' parameters, one per flight.
    integrator
        ``"rk4"`` or ``"euler"``.
    initial
        The initial states (their ``motor_speeds`` start the lag and fill the delay line; None: hover).
    n_sub, h
        Sub-steps per control step and their length, s.
    disturbances
        One :class:`~radarfly.sim.disturbance.DisturbanceModel` or None per flight.
    """

    def __init__(
        self,
        params: Sequence[VehicleParams],
        integrator: str,
        initial: Sequence[QuadState],
        n_sub: int,
        h: float,
        disturbances: Sequence[Any] | None = None,
    ) -> None:
        if integrator not in ("rk4", "euler"):
            raise ValueError(f"integrator must be 'rk4' or 'euler', got {integrator!r}")
        b = len(params)
        if len(initial) != b:
            raise ValueError(f"need one initial state per flight, got {len(initial)} for {b}")
        lags = {p.motor_tau > 0.0 for p in params}
        delays = {int(round(p.input_delay / h)) for p in params}
        if len(lags) > 1 or len(delays) > 1:
            raise ValueError("the flights of a batch must share motor lag on/off and the delay steps")
        self.integrator, self.n_sub, self.h = integrator, n_sub, h
        self.c = _plant_columns(params)
        self.lag = lags.pop()
        self.n_delay = delays.pop()
        # stored transposed, (12, B) and (4, B): each state component is one contiguous row
        self._xt = np.ascontiguousarray(
            np.array([s.as_vector() for s in initial], dtype=float).reshape(b, 12).T
        )
        starts = [
            np.full(4, p.hover_speed) if s.motor_speeds is None else np.asarray(s.motor_speeds, float)
            for p, s in zip(params, initial, strict=True)
        ]
        start = np.ascontiguousarray(np.array(starts).reshape(b, 4).T)
        self._mt: np.ndarray | None = start.copy() if self.lag else None
        self.alpha = np.array([math.exp(-h / p.motor_tau) if self.lag else 0.0 for p in params])
        self._fifo = np.repeat(start[None], self.n_delay, axis=0) if self.n_delay else None
        self._head = 0
        self.gusts = _Gusts(disturbances if disturbances is not None else [None] * b, h)
        self.compiled = batch_kernel.AVAILABLE
        """Whether :meth:`advance` runs the compiled loop (:mod:`radarfly.sim.batch_kernel`)."""
        self._columns()

    def _columns(self) -> None:
        """The plant columns as one (12, B) array and the gusty rows for the compiled loop."""
        g = self.gusts
        a, c_ = np.ascontiguousarray(g.a[:, 0]), np.ascontiguousarray(g.c[:, 0])
        self._gust_rows = np.array(g.gusty, dtype=np.int64), a, c_
        c, b = self.c, len(self.c["m"])
        self._ck = np.ascontiguousarray(
            np.array([np.zeros(b) if k == "_" else c[k] for k in batch_kernel.COLUMNS], dtype=float)
        )

    @property
    def x(self) -> np.ndarray:
        """The true states, (B, 12) (a view)."""
        return self._xt.T

    @property
    def motors(self) -> np.ndarray | None:
        """The rotor speeds of the motor lag, (B, 4) (a view; None without lag)."""
        return None if self._mt is None else self._mt.T

    def __len__(self) -> int:
        return int(self._xt.shape[1])

    def keep(self, rows: np.ndarray) -> None:
        """Keep only the flights of ``rows`` (indices into the current rows, in order)."""
        self._xt = self._xt[:, rows]
        self.c = {k: v[rows] for k, v in self.c.items()}
        self.alpha = self.alpha[rows]
        if self._mt is not None:
            self._mt = self._mt[:, rows]
        if self._fifo is not None:
            self._fifo = self._fifo[:, :, rows]
        self.gusts.keep(rows)
        self._columns()

    def state(self, i: int) -> QuadState:
        """The true state of row ``i``."""
        return QuadState.from_vector(self._xt[:, i], None if self._mt is None else self._mt[:, i])

    def _delayed(self, w: np.ndarray) -> np.ndarray:
        fifo = self._fifo
        if fifo is None:
            return w
        out = fifo[self._head].copy()
        fifo[self._head] = w
        self._head = (self._head + 1) % self.n_delay
        return out

    def sub_step(self, w: np.ndarray, ext: np.ndarray) -> None:
        """One sub-step of every row with commands ``w`` (B, 4) and inputs ``ext`` (B, 9)."""
        self._sub_step(np.ascontiguousarray(w.T), np.ascontiguousarray(ext.T))

    def _sub_step(self, w: np.ndarray, ext: np.ndarray) -> None:
        c, h = self.c, self.h
        lo, hi = c["lo"], c["hi"]
        cmd = np.where(w < lo, lo, np.where(w > hi, hi, w))  # NaN stays NaN, as the single plant's clamp
        if self._mt is not None:
            nxt = cmd + (self._mt - cmd) * self.alpha
            speeds = 0.5 * (self._mt + nxt)
            self._mt = nxt
        else:
            speeds = cmd
        u = motor_terms_batch(speeds, c)
        x, f = self._xt, derivative_batch
        if self.integrator == "euler":
            self._xt = x + h * f(x, u, c, ext)
            return
        h2 = 0.5 * h
        k1 = f(x, u, c, ext)
        k2 = f(x + h2 * k1, u, c, ext)
        k3 = f(x + h2 * k2, u, c, ext)
        k4 = f(x + h * k3, u, c, ext)
        self._xt = x + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)

    def advance(self, w: np.ndarray, draws: np.ndarray | None = None) -> None:
        """Hold the commands ``w`` (B, 4), rad/s, over one control period (``n_sub`` sub-steps).

        ``draws``: the gusty rows' normal draws of the step, (G, n_sub, 3), if the caller took them from
        the flights' streams (None: drawn here, one call per gusty flight).
        """
        wt = np.ascontiguousarray(w.T)
        if draws is None:
            draws = self.gusts.draws(self.n_sub)
        if self.compiled:
            self._advance_compiled(wt, draws)
            return
        for j in range(self.n_sub):
            self._sub_step(self._delayed(wt), self.gusts.external(j, draws))


    def _advance_compiled(self, wt: np.ndarray, draws: np.ndarray | None) -> None:
        """:meth:`advance` by :func:`radarfly.sim.batch_kernel.advance_rows` (the same operations)."""
        g, b = self.gusts, len(self)
        mt = self._mt if self._mt is not None else np.zeros((4, b))
        fifo = self._fifo if self._fifo is not None else np.zeros((0, 4, b))
        dr = draws if draws is not None else np.zeros((0, self.n_sub, 3))
        gusty, ga, gc = self._gust_rows
        self._head = batch_kernel.advance_rows(
            self._xt, mt, self._mt is not None, self.alpha, fifo, self._head, wt, self._ck, self.c["xf"],
            g._base_t, g.gust, ga, gc, gusty, np.ascontiguousarray(dr, dtype=float), self.n_sub, self.h,
            self.integrator == "rk4",
        )  # fmt: skip


__all__ = ["BatchPlant", "derivative_batch", "motor_terms_batch"]
