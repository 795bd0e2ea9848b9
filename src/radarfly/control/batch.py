"""Array forms of the PID and LQR baselines: B flights' control steps as one array step.

:class:`PIDController` and :class:`LQRController` (:mod:`radarfly.control.baselines`) are the
specification; :class:`BatchPID` and :class:`BatchLQR` hold the gains of B such controllers as (B, 1)
columns and their states as (B, 3) arrays and step them with the same floating-point operations in the
same order (tested equal to 1e-12 per step). The CBF safety filters of the flights that have one are
stepped together by :class:`~radarfly.control.cbf.batch.BatchSafetyFilter`. A controller behind an
input-delay compensator, or any other controller, has no array form here: :func:`batched_controller`
returns None (the cascade's is :func:`radarfly.control.batch_cascade.batched_cascade`).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from radarfly.control import batch_kernel
from radarfly.control.baselines import LQRController, PIDController, PidTelemetry
from radarfly.control.cbf.batch import BatchSafetyFilter
from radarfly.control.position import InversionLimits
from radarfly.interfaces import Command, Reference, Telemetry
from radarfly.vehicle import QuadState


def batched_controller(ctrls: Sequence[Any]) -> Any:
    """The array form of ``ctrls`` (all :class:`PIDController` or all :class:`LQRController`), else None."""
    if not ctrls:
        return None
    kinds = {type(c) for c in ctrls}
    if kinds == {PIDController}:
        return BatchPID(list(ctrls))
    if kinds == {LQRController}:
        shared = {(c.integral, c._lag) for c in ctrls}
        return BatchLQR(list(ctrls)) if len(shared) == 1 else None
    return None


def _col(values: Sequence[float]) -> np.ndarray:
    return np.array(values, dtype=float)[:, None]


def _clip(x: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """``min(max(x, lo), hi)`` with Python's semantics (NaN stays NaN)."""
    y = np.where(lo > x, lo, x)
    return np.where(hi < y, hi, y)


def _wrap(a: np.ndarray) -> np.ndarray:
    """:func:`radarfly.control.config.wrap_angle` on an array."""
    return np.remainder(a + math.pi, 2.0 * math.pi) - math.pi


class _Limits:
    """:class:`~radarfly.control.position.InversionLimits` of B controllers, as (B,) arrays."""

    def __init__(self, limits: Sequence[InversionLimits]) -> None:
        rows = np.array(
            [(m.mass, m.g, m.tan_tilt_max, m.min_lift_acc, m.u1_min, m.u1_max, m.tilt_lift) for m in limits],
            dtype=float,
        ).reshape(-1, 7)
        self.mass, self.g, self.tan_tilt_max = rows[:, 0].copy(), rows[:, 1].copy(), rows[:, 2].copy()
        self.min_lift_acc, self.u1_min, self.u1_max = rows[:, 3].copy(), rows[:, 4].copy(), rows[:, 5].copy()
        self.tilt_lift = rows[:, 6].copy()
        self.table = np.ascontiguousarray(rows)  # the seven columns in one (B, 7) array (compiled loop)

    def keep(self, rows: np.ndarray) -> None:
        for k, v in vars(self).items():
            setattr(self, k, v[rows])
        self.table = np.ascontiguousarray(self.table)


def thrust_and_attitude_batch(
    v: np.ndarray, yaw: np.ndarray, lim: _Limits, compiled: bool = batch_kernel.AVAILABLE
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """:func:`radarfly.control.position.thrust_and_attitude` on B rows (``v`` (B, 3), ``yaw`` (B,)).

    ``compiled``: by :func:`radarfly.control.batch_kernel.rows_thrust_and_attitude` (numba), else arrays.
    """
    if compiled:
        out, flags = np.empty((len(yaw), 3)), np.empty((len(yaw), 2), dtype=np.bool_)
        vc, yc = np.ascontiguousarray(v, dtype=float), np.ascontiguousarray(yaw, dtype=float)
        batch_kernel.rows_thrust_and_attitude(vc, yc, lim.table, out, flags)
        return out[:, 0], out[:, 1], out[:, 2], flags[:, 0], flags[:, 1]
    v1, v2, v3 = v[:, 0], v[:, 1], v[:, 2]
    lift = v3 + lim.g
    limited_v = lift < lim.min_lift_acc
    lift = np.where(limited_v, lim.min_lift_acc, lift)
    ratio = lim.u1_max / (lim.mass * lift)
    low = ratio <= 1.0
    root = np.sqrt(np.where(low, 2.0, ratio) * np.where(low, 2.0, ratio) - 1.0)
    tan_max = np.where(low, 0.0, np.where(root < lim.tan_tilt_max, root, lim.tan_tilt_max))
    limited_v = limited_v | low
    h = np.hypot(v1, v2)
    tilt_lift = np.where(lift >= lim.tilt_lift, lift, lim.tilt_lift)
    limited_h = (tilt_lift > lift) & (h > 0.0)
    hmax = tilt_lift * tan_max
    over = h > hmax
    scale = hmax / np.where(over, h, 1.0)
    v1, v2 = np.where(over, v1 * scale, v1), np.where(over, v2 * scale, v2)
    limited_h = limited_h | over
    a, b = v1 / tilt_lift, v2 / tilt_lift
    cp, sp = np.cos(yaw), np.sin(yaw)
    theta = np.arctan(a * cp + b * sp)
    phi = np.arctan(np.cos(theta) * (a * sp - b * cp))
    u1 = lim.mass * lift / (np.cos(phi) * np.cos(theta))
    u1 = _clip(u1, lim.u1_min, lim.u1_max)
    return u1, phi, theta, limited_h, limited_v


class _Unmix:
    """:func:`radarfly.vehicle.unmix` (clamped) of B airframes."""

    def __init__(self, params: Sequence[Any]) -> None:
        self.ct4 = np.array([4.0 * p.ct for p in params])
        self.cq4 = np.array([4.0 * p.cq for p in params])
        self.plus_k = np.array([2.0 * p.ct * p.arm for p in params])
        self.x_k = np.array([4.0 * p.ct * p.moment_arm for p in params])
        self.xf = np.array([p.frame == "x" for p in params])
        self.lo2 = np.array([p.omega_min**2 for p in params])[:, None]
        self.hi2 = np.array([p.omega_max**2 for p in params])[:, None]
        # the compiled mixer's columns: 4 ct, 4 cq, 2 ct arm, 4 ct moment arm, omega_min^2, omega_max^2
        cols = [self.ct4, self.cq4, self.plus_k, self.x_k, self.lo2[:, 0], self.hi2[:, 0]]
        self.table = np.column_stack(cols)

    def keep(self, rows: np.ndarray) -> None:
        for k, v in vars(self).items():
            setattr(self, k, v[rows])

    def __call__(self, u1: np.ndarray, u2: np.ndarray, u3: np.ndarray, u4: np.ndarray) -> np.ndarray:
        a, d = u1 / self.ct4, u4 / self.cq4
        n_x = int(self.xf.sum())
        w2 = np.empty((len(a), 4))
        if n_x < len(a):
            bp, cp = u2 / self.plus_k, u3 / self.plus_k
            w2[:, 0], w2[:, 1], w2[:, 2], w2[:, 3] = a - cp - d, a + bp + d, a + cp - d, a - bp + d
        if n_x:
            bx, cx = u2 / self.x_k, u3 / self.x_k
            cross = (a + bx - cx - d, a + bx + cx + d, a - bx + cx - d, a - bx - cx + d)
            if n_x == len(a):
                w2[:, 0], w2[:, 1], w2[:, 2], w2[:, 3] = cross
            else:
                w2 = np.where(self.xf[:, None], np.column_stack(cross), w2)
        return np.sqrt(np.clip(w2, self.lo2, self.hi2))


class BatchOutput:
    """One batched control step: the commands of the rows and, per row, what its :class:`Command` holds."""

    def __init__(
        self,
        u1: np.ndarray,
        moments: np.ndarray,
        speeds: np.ndarray,
        euler_ref: np.ndarray,
        cbf: np.ndarray,
        errors: dict[int, Exception],
        extra: dict[str, np.ndarray] | None = None,
    ) -> None:
        self.u1, self.moments, self.speeds, self.euler_ref = u1, moments, speeds, euler_ref
        self.cbf, self.errors, self.extra = cbf, errors, extra or {}

    def command(self, i: int) -> Command:
        """Row ``i`` as the single controller's :class:`Command`."""
        a, s, inf = self.cbf[i]
        er, active, slack, infeasible = self.euler_ref[i], bool(a), float(s), bool(inf)
        v_des = self.extra.get("v_des")
        info = (
            Telemetry(euler_ref=er, cbf_active=active, cbf_slack=slack, cbf_infeasible=infeasible)
            if v_des is None
            else PidTelemetry(
                euler_ref=er, cbf_active=active, cbf_slack=slack, cbf_infeasible=infeasible, v_des=v_des[i]
            )
        )
        return Command(float(self.u1[i]), self.moments[i], self.speeds[i], info)


class _BatchBase:
    """What the two array forms share: the controllers, their filters, limits, mixer and CBF state."""

    def __init__(self, ctrls: Sequence[Any]) -> None:
        self.ctrls = list(ctrls)
        self.dt = float(ctrls[0].dt)
        if any(float(c.dt) != self.dt for c in ctrls):
            raise ValueError("the controllers of a batch must share dt")
        self.limits = _Limits([c.limits for c in ctrls])
        self.unmix = _Unmix([c.params for c in ctrls])
        self.pem = np.array([c.position_error_max for c in ctrls])
        self.cbf = np.zeros((len(ctrls), 3))  # active, slack, infeasible
        filters = [c.safety_filter for c in ctrls]
        self.filters = BatchSafetyFilter(filters) if any(f is not None for f in filters) else None

    def _keep_common(self, rows: np.ndarray) -> None:
        self.ctrls = [self.ctrls[i] for i in rows]
        self.limits.keep(rows)
        self.unmix.keep(rows)
        self.pem, self.cbf = self.pem[rows], self.cbf[rows]
        if self.filters is not None:
            self.filters.keep(rows)

    def finish(self) -> None:
        """Write the array state the flights' own objects report from back into them (the CBF filters)."""
        if self.filters is not None:
            self.filters.sync()

    def step(self, t: float, meas: Sequence[QuadState], refs: Sequence[Reference]) -> BatchOutput:
        """One control step of every row, from the measured states and the references as objects."""
        return self.step_arrays(t, stack_states(meas), stack_references(refs))

    def step_arrays(
        self, t: float, x: np.ndarray, ref: Sequence[np.ndarray], motors: np.ndarray | None = None
    ) -> BatchOutput:
        """One control step: measured states ``x`` (B, 12), ``ref`` as :func:`stack_references` gives.

        ``motors`` (B, 4): the rotor speeds the measured states carry (NaN rows: none; None: none at all).
        """
        raise NotImplementedError

    def _filter(self, t: float, x: np.ndarray, v: np.ndarray, errors: dict[int, Exception]) -> None:
        """The flights' CBF filters on the rows of ``v`` (in place), as ``_Filtered._filter``.

        One :class:`~radarfly.control.cbf.batch.BatchSafetyFilter` call over the batch (equal to each
        flight's own :class:`~radarfly.control.cbf.SafetyFilter`); a row whose filter raised is in
        ``errors`` (its flight stops).
        """
        if self.filters is None:
            return
        out = self.filters.filter(t, x[:, 0:3], x[:, 3:6], v)
        has = self.filters.has
        v[has] = out.v[has]
        self.cbf[has] = out.cbf[has]
        errors.update(out.errors)

    def _clamped_error(self, err: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """:func:`radarfly.control.config.clamp_error` of each row against its limit."""
        n = np.sqrt(err[:, 0] * err[:, 0] + err[:, 1] * err[:, 1] + err[:, 2] * err[:, 2])
        inside = n <= self.pem
        f = self.pem / np.where(inside, 1.0, n)
        return np.where(inside[:, None], err, err * f[:, None]), ~inside


def stack_states(meas: Sequence[QuadState]) -> np.ndarray:
    """The measured states as one (B, 12) array."""
    return np.array([m.as_vector() for m in meas]).reshape(len(meas), 12)


def stack_references(refs: Sequence[Reference]) -> tuple[np.ndarray, ...]:
    """The references as arrays: pos, vel, acc (B, 3), yaw, yaw rate (B,)."""
    return (
        np.array([r.pos for r in refs], dtype=float).reshape(len(refs), 3),
        np.array([r.vel for r in refs], dtype=float).reshape(len(refs), 3),
        np.array([r.acc for r in refs], dtype=float).reshape(len(refs), 3),
        np.array([float(r.yaw) for r in refs]),
        np.array([float(r.yaw_rate) for r in refs]),
    )


def _stack(x: np.ndarray, ref: Sequence[np.ndarray]) -> tuple[np.ndarray, ...]:
    return (x[:, 0:3], x[:, 3:6], x[:, 6:9], x[:, 9:12], *ref)


def _euler_rates(euler: np.ndarray, omega: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """:func:`radarfly.vehicle.kinematics.euler_rates_from_trig` of each row (the same expressions)."""
    phi, theta = euler[:, 0], euler[:, 1]
    sf, cf, sth, cth = np.sin(phi), np.cos(phi), np.sin(theta), np.cos(theta)
    p, q, r = omega[:, 0], omega[:, 1], omega[:, 2]
    tan_theta = sth / cth
    yaw_part = sf * q + cf * r
    return p + yaw_part * tan_theta, cf * q - sf * r, yaw_part / cth


class BatchPID(_BatchBase):
    """:class:`PIDController` of B flights, stepped as arrays (the flights' controllers give the gains).

    Starts from the reset state (the lockstep resets every controller before the flight).
    """

    def __init__(self, ctrls: Sequence[PIDController]) -> None:
        super().__init__(ctrls)
        self.outer_divisor = int(ctrls[0].outer_divisor)
        if any(int(c.outer_divisor) != self.outer_divisor for c in ctrls):
            raise ValueError("the controllers of a batch must share outer_divisor")
        self.pos_k = np.array([c.pos_gains for c in ctrls])  # (B, 3): kp, kd, ki
        self.att_k = np.array([c.att_gains for c in ctrls])  # (B, 3 axes, 3)
        self.inertia = np.array([c.inertia for c in ctrls])
        self.pos_int_max = np.array([c.pos_int_max for c in ctrls])[:, None]
        self.att_int_max = np.array([c.att_int_max for c in ctrls])
        self.sw = np.array([c.setpoint_weight for c in ctrls])
        b = len(ctrls)
        self._k = 0
        self.zpos = np.zeros((b, 3))
        self.zatt = np.zeros((b, 3))
        self.freeze = np.zeros((b, 3), dtype=bool)
        self.held = np.array([[c.params.hover_thrust, 0.0, 0.0, 0.0] for c in ctrls])
        self.v = np.zeros((b, 3))
        self.compiled = batch_kernel.AVAILABLE
        """Whether the step runs the compiled loops (:mod:`radarfly.control.batch_kernel`), else arrays."""

    def keep(self, rows: np.ndarray) -> None:
        """Keep the flights of ``rows`` (in order)."""
        self._keep_common(rows)
        self.pos_k, self.att_k, self.inertia = self.pos_k[rows], self.att_k[rows], self.inertia[rows]
        self.pos_int_max, self.att_int_max = self.pos_int_max[rows], self.att_int_max[rows]
        self.sw, self.zpos, self.zatt = self.sw[rows], self.zpos[rows], self.zatt[rows]
        self.freeze, self.held, self.v = self.freeze[rows], self.held[rows], self.v[rows]

    def _outer(self, t: float, x: np.ndarray, st: tuple[np.ndarray, ...], errors: Any) -> None:
        pos, vel, euler, _, rpos, rvel, racc, ryaw, _ = st
        dt_o = self.dt * self.outer_divisor
        if self.compiled:
            v = np.empty((len(x), 3))
            batch_kernel.pid_outer(
                x, rpos, rvel, racc, self.pem, self.pos_k, self.zpos, self.freeze,
                np.ascontiguousarray(self.pos_int_max[:, 0]), dt_o, v,
            )  # fmt: skip
        else:
            kp, kd, ki = self.pos_k[:, 0:1], self.pos_k[:, 1:2], self.pos_k[:, 2:3]
            e, clamped = self._clamped_error(pos - rpos)
            de = vel - rvel
            v = racc - kd * de - kp * e - ki * self.zpos
            upd = ~(self.freeze | clamped[:, None])
            m = self.pos_int_max
            self.zpos = np.where(upd, _clip(self.zpos + e * dt_o, -m, m), self.zpos)
        yaw = euler[:, 2]
        v_safe = v.copy()
        self._filter(t, x, v_safe, errors)
        u1, phi_r, theta_r, lim_h, lim_v = thrust_and_attitude_batch(v_safe, yaw, self.limits)
        held = self.cbf[:, 0] != 0.0
        self.freeze = np.column_stack([lim_h | held, lim_h | held, lim_v | held])
        yaw_r = yaw + _wrap(ryaw - yaw)
        self.held = np.column_stack([u1, phi_r, theta_r, yaw_r])
        self.v = v

    def step_arrays(
        self, t: float, x: np.ndarray, ref: Sequence[np.ndarray], motors: np.ndarray | None = None
    ) -> BatchOutput:
        """One control step of every row (:meth:`PIDController.step`; ``motors`` unused)."""
        st = _stack(x, ref)
        errors: dict[int, Exception] = {}
        if self._k % self.outer_divisor == 0:
            self._outer(t, x, st, errors)
        _, _, euler, omega, _, _, _, _, rrate = st
        u1, ang_ref = self.held[:, 0], self.held[:, 1:4]
        att = self.att_k
        if self._k == 0:
            for i in range(2):
                kp, ki = att[:, i, 0], att[:, i, 2]
                z0 = kp * (1.0 - self.sw[:, i]) * ang_ref[:, i] / ki
                self.zatt[:, i] = _clip(z0, -self.att_int_max[:, i], self.att_int_max[:, i])
        self._k += 1
        if self.compiled:
            m, speeds = np.empty((len(x), 3)), np.empty((len(x), 4))
            batch_kernel.pid_inner(
                x, self.held, rrate, self.att_k, self.sw, self.inertia, self.att_int_max, self.zatt, self.dt,
                self.unmix.table, self.unmix.xf, m, speeds,
            )  # fmt: skip
            return BatchOutput(u1, m, speeds, ang_ref.copy(), self.cbf.copy(), errors, {"v_des": self.v})
        rates = np.column_stack(_euler_rates(euler, omega))
        rate_ref = np.zeros_like(rates)
        rate_ref[:, 2] = rrate
        kp, kd, ki = att[:, :, 0], att[:, :, 1], att[:, :, 2]  # the three axes at once, (B, 3) each
        e = ang_ref - euler
        de = rate_ref - rates
        zi = self.zatt
        e_p = self.sw * ang_ref - euler
        m = self.inertia * (kp * e_p + kd * de + ki * zi)
        self.zatt = _clip(zi + e * self.dt, -self.att_int_max, self.att_int_max)
        speeds = self.unmix(u1, m[:, 0], m[:, 1], m[:, 2])
        return BatchOutput(u1, m, speeds, ang_ref.copy(), self.cbf.copy(), errors, {"v_des": self.v})


class BatchLQR(_BatchBase):
    """:class:`LQRController` of B flights, stepped as arrays (they share ``integral`` and the motor lag)."""

    def __init__(self, ctrls: Sequence[LQRController]) -> None:
        super().__init__(ctrls)
        self.integral = bool(ctrls[0].integral)
        self.lag = bool(ctrls[0]._lag)
        d = [c.design for c in ctrls]
        self.kx = np.array([x["kx"] for x in d])
        self.ky = np.array([x["ky"] for x in d])
        self.kz = np.array([x["kz"] for x in d])
        self.kyaw = np.array([x["kyaw"] for x in d])
        self.int_max = np.array([c.int_max for c in ctrls])
        self.g = np.array([c.params.g for c in ctrls])
        self.mass = np.array([c.params.mass for c in ctrls])
        self.hover = np.array([c.params.hover_thrust for c in ctrls])
        self.alpha = np.array([c._alpha for c in ctrls])[:, None]
        b = len(ctrls)
        self.acting = np.column_stack([self.hover, np.zeros((b, 3))])
        self.z = np.zeros((b, 3))
        self.freeze = np.zeros((b, 3), dtype=bool)
        self.compiled = batch_kernel.AVAILABLE
        """Whether the step runs the compiled loops (:mod:`radarfly.control.batch_kernel`), else arrays."""

    def keep(self, rows: np.ndarray) -> None:
        """Keep the flights of ``rows`` (in order)."""
        self._keep_common(rows)
        self.kx, self.ky, self.kz, self.kyaw = self.kx[rows], self.ky[rows], self.kz[rows], self.kyaw[rows]
        self.int_max, self.g, self.mass = self.int_max[rows], self.g[rows], self.mass[rows]
        self.hover, self.alpha = self.hover[rows], self.alpha[rows]
        self.acting, self.z = self.acting[rows], self.z[rows]
        self.freeze = self.freeze[rows]

    def step_arrays(
        self, t: float, x: np.ndarray, ref: Sequence[np.ndarray], motors: np.ndarray | None = None
    ) -> BatchOutput:
        """One control step of every row (:meth:`LQRController.step`; ``motors`` unused)."""
        if self.compiled:
            return self._compiled(t, x, ref)
        pos, vel, euler, omega, rpos, rvel, racc, ryaw, rrate = _stack(x, ref)
        errors: dict[int, Exception] = {}
        kx, ky, kz, kyaw = self.kx, self.ky, self.kz, self.kyaw
        yaw = euler[:, 2]
        cy, sy = np.cos(yaw), np.sin(yaw)
        e, clamped = self._clamped_error(pos - rpos)
        ev = vel - rvel
        if self.integral:
            upd = ~(self.freeze | clamped[:, None])
            self.z = np.where(upd, _clip(self.z + e * self.dt, -self.int_max, self.int_max), self.z)
        z = self.z
        ex_h, ey_h = cy * e[:, 0] + sy * e[:, 1], -sy * e[:, 0] + cy * e[:, 1]
        vx_h, vy_h = cy * ev[:, 0] + sy * ev[:, 1], -sy * ev[:, 0] + cy * ev[:, 1]
        zx_h, zy_h = cy * z[:, 0] + sy * z[:, 1], -sy * z[:, 0] + cy * z[:, 1]
        g = self.g
        zero = np.zeros(len(g))
        ix = kx[:, 4] * zx_h if self.integral else zero
        iy = ky[:, 4] * zy_h if self.integral else zero
        iz = kz[:, 2] * z[:, 2] if self.integral else zero
        dax = -g * (kx[:, 0] * ex_h + kx[:, 1] * vx_h + ix) / kx[:, 2]
        day = -g * (ky[:, 0] * ey_h + ky[:, 1] * vy_h + iy) / ky[:, 2]
        lag_z = kz[:, -1] * (self.acting[:, 0] - self.hover) if self.lag else zero
        daz = -(kz[:, 0] * e[:, 2] + kz[:, 1] * ev[:, 2] + iz + lag_z) / self.mass
        v = np.column_stack(
            [racc[:, 0] + cy * dax - sy * day, racc[:, 1] + sy * dax + cy * day, racc[:, 2] + daz]
        )
        self._filter(t, x, v, errors)
        u1, phi_c, theta_c, lim_h, lim_v = thrust_and_attitude_batch(v, yaw, self.limits)
        held = self.cbf[:, 0] != 0.0
        self.freeze = np.column_stack([lim_h | held, lim_h | held, lim_v | held])
        rates = _euler_rates(euler, omega)
        u2 = -ky[:, 2] * (euler[:, 0] - phi_c) - ky[:, 3] * rates[0]
        u3 = -kx[:, 2] * (euler[:, 1] - theta_c) - kx[:, 3] * rates[1]
        yaw_r = yaw + _wrap(ryaw - yaw)
        u4 = -kyaw[:, 0] * (yaw - yaw_r) - kyaw[:, 1] * (rates[2] - rrate)
        if self.lag:
            act = self.acting
            u2, u3, u4 = u2 - ky[:, -1] * act[:, 1], u3 - kx[:, -1] * act[:, 2], u4 - kyaw[:, -1] * act[:, 3]
            cmd = np.column_stack([u1, u2, u3, u4])
            self.acting = cmd + (act - cmd) * self.alpha
        moments = np.column_stack([u2, u3, u4])
        speeds = self.unmix(u1, u2, u3, u4)
        return BatchOutput(
            u1, moments, speeds, np.column_stack([phi_c, theta_c, yaw_r]), self.cbf.copy(), errors
        )


    def _compiled(self, t: float, x: np.ndarray, ref: Sequence[np.ndarray]) -> BatchOutput:
        """:meth:`step_arrays` by the compiled loops of :mod:`radarfly.control.batch_kernel`."""
        rpos, rvel, racc, ryaw, rrate = ref
        errors: dict[int, Exception] = {}
        b = len(x)
        v = np.empty((b, 3))
        batch_kernel.lqr_law(
            x, rpos, rvel, racc, self.pem, self.kx, self.ky, self.kz, self.int_max, self.g, self.mass,
            self.hover, self.acting, self.z, self.freeze, self.integral, self.lag, self.dt, v,
        )  # fmt: skip
        self._filter(t, x, v, errors)
        u1, phi_c, theta_c, lim_h, lim_v = thrust_and_attitude_batch(v, x[:, 8], self.limits)
        held = self.cbf[:, 0] != 0.0
        self.freeze = np.column_stack([lim_h | held, lim_h | held, lim_v | held])
        moments, yaw_r, speeds = np.empty((b, 3)), np.empty(b), np.empty((b, 4))
        batch_kernel.lqr_moments(
            x, np.column_stack([u1, phi_c, theta_c]), ryaw, rrate, self.kx, self.ky, self.kyaw, self.acting,
            np.ascontiguousarray(self.alpha[:, 0]), self.lag, self.unmix.table, self.unmix.xf, moments, yaw_r,
            speeds,
        )  # fmt: skip
        euler_ref = np.column_stack([phi_c, theta_c, yaw_r])
        return BatchOutput(u1, moments, speeds, euler_ref, self.cbf.copy(), errors)

__all__ = [
    "BatchLQR",
    "BatchOutput",
    "BatchPID",
    "batched_controller",
    "stack_references",
    "stack_states",
    "thrust_and_attitude_batch",
]
