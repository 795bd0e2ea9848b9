"""The cascade ``lpv-mpc-itasmc`` of B flights as arrays: one array step for every flight of a batch.

:class:`radarfly.control.cascade.LpvMpcItasmc` is the specification; :class:`BatchCascade` holds the
gains of B such controllers as (B,) arrays and their states as (B, 3) arrays and steps them with the same
floating-point operations in the same order: the position loop (IT-ASMC with its integrals and adaptive
gains, or PD) on every ``outer_divisor``-th step, the CBF filter, the feedback-linearising inversion, the
thrust lead of the motor lag, the LPV-MPC (:class:`radarfly.control.mpc.batch.BatchAttitudeMPC`) and the
mixer with attitude priority. The flights' CBF filters are stepped together
(:class:`~radarfly.control.cbf.batch.BatchSafetyFilter`). With an input delay each flight's own
:class:`~radarfly.control.delay.DelayPredictor` predicts its state over the delay (per row), the rest is
arrays. Cascades whose MPC structure differs (horizon, layout, discretisation) have no array form:
:func:`batched_cascade` returns None and the lockstep steps each flight's own object.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from radarfly.control import batch_kernel
from radarfly.control.batch import BatchOutput, _BatchBase, _clip, _wrap, thrust_and_attitude_batch
from radarfly.control.cascade import LpvMpcItasmc
from radarfly.control.mpc.batch import BatchAttitudeMPC, shares_constants
from radarfly.vehicle import QuadState


def batched_cascade(controllers: Sequence[object]) -> BatchCascade | None:
    """The array form of ``controllers`` (cascades sharing the step's structure), else None."""
    ctrls = [c for c in controllers if type(c) is LpvMpcItasmc]
    if not ctrls or len(ctrls) != len(controllers):
        return None
    shared = {(c.outer_divisor, c._itasmc, c.delay.on, c.thrust_lead.on, float(c.dt)) for c in ctrls}
    if len(shared) != 1 or not shares_constants([c.mpc for c in ctrls]):
        return None
    return BatchCascade(list(ctrls))


def _gains(ctrls: Sequence[LpvMpcItasmc], names: Sequence[str]) -> dict[str, np.ndarray]:
    return {n: np.array([float(vars(c.gains)[n]) for c in ctrls])[:, None] for n in names}


_ITASMC = ("lam", "k", "beta", "mu", "eps", "phi", "alpha", "sigma", "k_min", "k_max", "z_max")


class BatchCascade(_BatchBase):
    """:class:`LpvMpcItasmc` of B flights, stepped as arrays (from the controllers' reset state)."""

    def __init__(self, ctrls: Sequence[LpvMpcItasmc]) -> None:
        super().__init__(ctrls)
        c0 = ctrls[0]
        self.outer_divisor = int(c0.outer_divisor)
        self.outer_dt = np.array([float(c.outer_dt) for c in ctrls])[:, None]
        self.itasmc = bool(c0._itasmc)
        if self.itasmc:
            self.g = _gains(ctrls, _ITASMC)
            eps_mu = [vars(c.gains)["eps"] ** vars(c.gains)["mu"] for c in ctrls]
            self.g["eps_mu"] = np.array(eps_mu, dtype=float)[:, None]
            self.g_table = np.ascontiguousarray(np.hstack([self.g[n] for n in (*_ITASMC, "eps_mu")]))
            self.z = np.array([c.law_state.z for c in ctrls], dtype=float).reshape(-1, 3)
            self.k_gain = np.array([c.law_state.K for c in ctrls], dtype=float).reshape(-1, 3)
            self.started = bool(c0.law_state.started)
        else:
            self.g = _gains(ctrls, ("kp", "kd"))
        b = len(ctrls)
        self._k = 0
        self.freeze = np.zeros((b, 3), dtype=bool)
        self.thrust = np.array([c._thrust for c in ctrls], dtype=float)
        self.ref_att = np.zeros((b, 2))  # the held roll and pitch references
        self.big_omega = np.array([c._big_omega for c in ctrls], dtype=float)
        self.has_filter = np.array([c.safety_filter is not None for c in ctrls])
        lead = [c.thrust_lead for c in ctrls]
        self.lead_on = bool(lead[0].on)
        self.lead_alpha = np.array([x.alpha for x in lead])
        self.lead_beta = np.array([x.beta for x in lead])
        self.lead_lo = np.array([x.u1_min for x in lead])
        self.lead_hi = np.array([x.u1_max for x in lead])
        self.lead_acting = np.array([x.acting for x in lead])
        self.mix = np.array([c._motor_map.rows for c in ctrls], dtype=float).reshape(b, 4, 4)
        self.mix_lo = np.array([c._motor_map.lo for c in ctrls])
        self.mix_hi = np.array([c._motor_map.hi for c in ctrls])
        self.mpc = BatchAttitudeMPC([c.mpc for c in ctrls])
        self.compiled = batch_kernel.AVAILABLE
        """Whether the mixer runs compiled (:mod:`radarfly.control.batch_kernel`; the MPC has its own)."""
        self.delay_on = bool(c0.delay.on)
        self.delay = np.array([c.delay.delay for c in ctrls])[:, None]

    _ROWS = (
        "outer_dt", "z", "k_gain", "freeze", "thrust", "ref_att", "big_omega", "has_filter", "lead_alpha",
        "lead_beta", "lead_lo", "lead_hi", "lead_acting", "mix", "mix_lo", "mix_hi", "delay", "g_table",
    )  # fmt: skip

    def keep(self, rows: np.ndarray) -> None:
        """Keep the flights of ``rows`` (in order)."""
        self._keep_common(rows)
        for name in self._ROWS:
            if name in vars(self):
                setattr(self, name, vars(self)[name][rows])
        self.g = {k: v[rows] for k, v in self.g.items()}
        self.mpc.keep(rows)

    def _law(self, e: np.ndarray, de: np.ndarray, acc: np.ndarray, clamped: np.ndarray) -> np.ndarray:
        """:func:`radarfly.control.position.itasmc_step` (or ``pd_step``) on rows; advances the law."""
        g = self.g
        if not self.itasmc:
            return acc - g["kd"] * de - g["kp"] * e
        lam, k, beta, mu, eps = g["lam"], g["k"], g["beta"], g["mu"], g["eps"]
        z_max = g["z_max"]
        a = np.abs(e) + eps
        pw = a**mu
        slope = beta * mu * pw / a
        term = beta * (pw - g["eps_mu"])
        term = np.where(e < 0.0, -term, term)
        if self.started:
            zi = self.z
        else:  # z such that s = 0 at the first step
            zi = _clip(-(de + lam * e + term) / k, -z_max, z_max)
        s = de + lam * e + k * zi + term
        v_eq = acc - lam * de - k * e - slope * de
        r = s / g["phi"]
        sat = np.where(r > 1.0, 1.0, np.where(r < -1.0, -1.0, r))
        ki = self.k_gain
        v = v_eq - ki * sat
        freeze = self.freeze | clamped[:, None]
        dt = self.outer_dt
        self.z = np.where(freeze, zi, _clip(zi + e * dt, -z_max, z_max))
        ki = ki + (g["alpha"] * np.abs(s) - g["sigma"] * (ki - g["k_min"])) * dt
        k_min, k_max = g["k_min"], g["k_max"]
        self.k_gain = np.where(ki < k_min, k_min, np.where(ki > k_max, k_max, ki))
        self.started = True
        return v

    def _outer(self, t: float, x: np.ndarray, rpos: np.ndarray, rvel: np.ndarray, racc: np.ndarray,
               errors: dict[int, Exception]) -> None:  # fmt: skip
        """The position loop (:meth:`LpvMpcItasmc._outer`): law, filter, inversion, anti-windup flags."""
        if self.compiled and self.itasmc:
            v = np.empty((len(x), 3))
            batch_kernel.itasmc(
                x, rpos, rvel, racc, self.pem, self.g_table, self.z, self.k_gain, self.started, self.freeze,
                np.ascontiguousarray(self.outer_dt[:, 0]), v,
            )  # fmt: skip
            self.started = True
        else:
            e, clamped = self._clamped_error(x[:, 0:3] - rpos)
            v = self._law(e, x[:, 3:6] - rvel, racc, clamped)
        if self.has_filter.any():
            self._filter(t, x, v, errors)
        u1, phi_r, theta_r, lim_h, lim_v = thrust_and_attitude_batch(v, x[:, 8], self.limits)
        held = (self.cbf[:, 0] != 0.0) & self.has_filter
        self.freeze = np.column_stack([lim_h | held, lim_h | held, lim_v | held])
        self.thrust = u1
        self.ref_att = np.column_stack([phi_r, theta_r])

    def _priority(self, u1: np.ndarray, m: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`radarfly.control.cascade._MotorMap.priority` on rows: (speeds (B, 4), collective)."""
        if self.compiled:
            speeds, u1_out = np.empty((len(u1), 4)), np.empty(len(u1))
            mc = np.ascontiguousarray(m)
            batch_kernel.priority(u1, mc, self.mix, self.mix_lo, self.mix_hi, speeds, u1_out)
            return speeds, u1_out
        r = self.mix
        u2, u3, u4 = m[:, 0], m[:, 1], m[:, 2]
        s = [r[:, j, 0] * u1 + r[:, j, 1] * u2 + r[:, j, 2] * u3 + r[:, j, 3] * u4 for j in range(4)]
        lo, hi = self.mix_lo, self.mix_hi
        inside = np.ones(len(u1), dtype=bool)
        for sj in s:
            inside &= (lo <= sj) & (sj <= hi)
        w2 = np.column_stack(s)
        if inside.all():
            return np.sqrt(w2), u1
        out = ~inside
        d = [r[:, j, 1] * u2 + r[:, j, 2] * u3 + r[:, j, 3] * u4 for j in range(4)]
        floor = np.max(np.column_stack([(lo - d[j]) / r[:, j, 0] for j in range(4)]), axis=1)
        ceil = np.min(np.column_stack([(hi - d[j]) / r[:, j, 0] for j in range(4)]), axis=1)
        fits = out & (floor <= ceil)
        u1c = np.where(u1 < floor, floor, np.where(u1 > ceil, ceil, u1))
        moved = np.column_stack([r[:, j, 0] * u1c + d[j] for j in range(4)])
        w2 = np.where(fits[:, None], moved, w2)
        u1_out = np.where(fits, u1c, u1)
        clipped = np.where(w2 < lo[:, None], lo[:, None], np.where(w2 > hi[:, None], hi[:, None], w2))
        return np.sqrt(np.where(out[:, None], clipped, w2)), u1_out

    def _predict(self, x: np.ndarray, motors: np.ndarray | None) -> tuple[np.ndarray, np.ndarray | None]:
        """Each row's state at t + input_delay by its controller's own :class:`DelayPredictor`."""
        out = np.empty_like(x)
        pm = np.full((len(x), 4), np.nan)
        for i, c in enumerate(self.ctrls):
            ms = None if motors is None or np.isnan(motors[i, 0]) else motors[i].copy()
            s = QuadState.from_vector(x[i].copy(), ms)
            pred = c.delay.predict(s)
            out[i] = pred.as_vector()
            if pred.motor_speeds is not None:
                pm[i] = pred.motor_speeds
        return out, pm

    def step_arrays(
        self, t: float, x: np.ndarray, ref: Sequence[np.ndarray], motors: np.ndarray | None = None
    ) -> BatchOutput:
        """One control step of every row (:meth:`LpvMpcItasmc.step`).

        ``motors`` (B, 4): the rotor speeds the measured states carry (NaN rows: none, the last command's
        signed sum is used); None: none on any row.
        """
        rpos, rvel, racc, ryaw, rrate = ref
        if self.delay_on:  # the state and reference at t + input_delay (each flight's own predictor)
            x, motors = self._predict(x, motors)
            d = self.delay
            rpos = rpos + d * rvel + (0.5 * d * d) * racc
            rvel, ryaw = rvel + d * racc, ryaw + d[:, 0] * rrate
        errors: dict[int, Exception] = {}
        if self._k % self.outer_divisor == 0:
            self._outer(t, x, rpos, rvel, racc, errors)
        self._k += 1
        u1 = self.thrust
        if self.lead_on:
            cmd = (u1 - self.lead_beta * self.lead_acting) / (1.0 - self.lead_beta)
            u1 = np.where(cmd < self.lead_lo, self.lead_lo, np.where(cmd > self.lead_hi, self.lead_hi, cmd))
        yaw = x[:, 8]
        yaw_r = yaw + _wrap(ryaw - yaw)
        big_omega = self.big_omega
        if motors is not None:
            w1, w2, w3, w4 = motors[:, 0], motors[:, 1], motors[:, 2], motors[:, 3]
            known = ~np.isnan(w1)
            big_omega = np.where(known, w1 - w2 + w3 - w4, big_omega)
        phi_r, theta_r = self.ref_att[:, 0], self.ref_att[:, 1]
        moments = self.mpc.step(x[:, 6:9], x[:, 9:12], (phi_r, theta_r, yaw_r), rrate, u1, big_omega)
        speeds, u1_mixed = self._priority(u1, moments)
        if self.lead_on:
            self.lead_acting = u1_mixed + (self.lead_acting - u1_mixed) * self.lead_alpha
        self.big_omega = speeds[:, 0] - speeds[:, 1] + speeds[:, 2] - speeds[:, 3]
        if self.delay_on:
            for c, w in zip(self.ctrls, speeds.tolist(), strict=True):
                c.delay.record(w)
        euler_ref = np.column_stack([phi_r, theta_r, yaw_r])
        return BatchOutput(u1.copy(), moments, speeds, euler_ref, self.cbf.copy(), errors)


__all__ = ["BatchCascade", "batched_cascade"]
