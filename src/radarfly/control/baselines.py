"""Baselines a reader can accept as fair: ``pid`` (position PID -> attitude PID) and ``lqr`` (hover LQR).

Both use the same limits as the cascade (tilt limit, lift floor, motor bounds through the same inversion
and mixer) and the same rates (``dt``, ``outer_divisor`` of :mod:`radarfly.control.config`), and both are
tuned by a stated procedure from :class:`~radarfly.vehicle.VehicleParams`, at the bandwidths the cascade is
designed for (:func:`~radarfly.control.config.design_bandwidths`):

* ``pid``: pole placement. Position (after feedback linearisation, per inertial axis) ``v = a_ref - kd e' -
  kp e - ki z`` with the triple pole ``(s + omega_pos)^3`` - the characteristic polynomial of the IT-ASMC law
  at rest -, run every ``outer_divisor`` steps; attitude (per Euler axis) ``M = I (kp e + ki z + kd e')``
  with the triple pole ``(s + omega_att)^3`` (``omega_yaw`` for yaw), the derivative from the measured body
  rates (Euler rates by the exact kinematics), run every step.
* ``lqr``: the hover-linearised 12-state model with integral states on x, y, z (15 states), discretised by
  zero-order hold at ``dt`` and solved with :func:`scipy.linalg.solve_discrete_are`. Weights by Bryson's rule
  ``Q_ii = 1/x_i,max^2``, ``R_jj = 1/u_j,max^2``, with the input allowances the motor bounds and the state
  allowances ``e_pos, omega_pos e_pos, e_pos / omega_pos`` (position, velocity, integral) and
  ``e_att, omega_att e_att`` (angle, rate); the two scalars ``e_pos``, ``e_att`` are solved for so the
  closed-loop poles have the design bandwidths (geometric mean of the three slow poles of a horizontal
  channel = omega_pos, of the two fast ones = omega_att). It runs entirely at ``dt``. Errors are expressed in
  the heading (yaw) frame, so the hover linearisation holds at any yaw, and the thrust is divided by
  ``cos phi cos theta``; the reference acceleration enters as feed-forward through the trimmed attitude.

See ``docs/control.md`` for the derivations and the resulting gains.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

# the shared control settings; the cascade imports the same names (one implementation, two users)
from radarfly.control.config import (
    BaselineConfig,
    CommonConfig,
    cbf_config,
    clamp_error,
    design_bandwidths,
    make_safety_filter,
    position_error_limit,
    wrap_angle,
)
from radarfly.control.delay import DelayCompensated, lag_bandwidths
from radarfly.control.lqr_design import checked_lqr_design
from radarfly.control.position import InversionLimits, thrust_and_attitude
from radarfly.control.registry import ControllerSettings, register_controller
from radarfly.interfaces import Command, Reference
from radarfly.vehicle import QuadState, VehicleParams, unmix
from radarfly.vehicle.kinematics import euler_rates


def discrete_pid_gains(omega: float, period: float) -> tuple[float, float, float]:
    """``(kp, kd, ki)`` placing the triple pole ``z = exp(-omega T)`` of a double integrator sampled at ``T``.

    The loop is ``x'' = u`` with u held over T (zero-order hold), the integral ``z_{k+1} = z_k + T e_k`` and
    ``u = -(kp e + kd e' + ki z)`` (position and rate measured): Ackermann's formula on the 3-state discrete
    model. For ``omega T -> 0`` this is the continuous ``(s + omega)^3`` design
    ``(3 omega^2, 3 omega, omega^3)``.
    """
    t = period
    a = np.array([[1.0, t, 0.0], [0.0, 1.0, 0.0], [t, 0.0, 1.0]])
    b = np.array([[0.5 * t * t], [t], [0.0]])
    ctrb = np.hstack([b, a @ b, a @ a @ b])
    p = math.exp(-omega * t)
    eye = np.eye(3)
    phi = (a - p * eye) @ (a - p * eye) @ (a - p * eye)
    k = np.linalg.solve(ctrb, eye)[2] @ phi
    return float(k[0]), float(k[1]), float(k[2])


class _Filtered:
    """The CBF safety filter on a baseline's desired acceleration, exactly as the cascade applies it.

    With a world (and ``controller.cbf.enabled``, the default) every controller is filtered, so a
    comparison differs in the tracking law only, never in the safety layer.
    """

    safety_filter: Any
    _cbf: tuple[bool, float, bool]

    def _filter(
        self, t: float, state: QuadState, v: tuple[float, float, float]
    ) -> tuple[float, float, float]:
        if self.safety_filter is None:
            return v
        v_safe, info = self.safety_filter.filter(t, state.pos, state.vel, np.array(v))
        self._cbf = (
            bool(info.get("active", False)),
            float(info.get("slack", 0.0)),
            bool(info.get("infeasible", False)),
        )
        return (float(v_safe[0]), float(v_safe[1]), float(v_safe[2]))

    def _cbf_info(self) -> dict[str, Any]:
        a, s, i = self._cbf
        return {"cbf_active": a, "cbf_slack": s, "cbf_infeasible": i}


class PIDController(_Filtered):
    """Position PID -> attitude PID with rate feedback (see the module docstring for the tuning).

    Parameters
    ----------
    params
        The controller's model of the vehicle.
    config
        The ``[controller]`` table; sub-table ``pid`` accepts ``bandwidth_position``, ``bandwidth_attitude``,
        ``bandwidth_yaw`` (rad/s) overriding the derived ones.
    """

    name = "pid"

    def __init__(
        self, params: VehicleParams, config: dict[str, Any] | None = None, world: Any = None
    ) -> None:
        common = CommonConfig.from_dict(config, params)
        derived = lag_bandwidths(design_bandwidths(params, common), params)  # = derived without lag/delay
        w_pos, w_att, w_yaw = BaselineConfig.from_dict("pid", common.pid).bandwidths(derived)
        self.params = params
        self.common = common
        self.dt = common.dt
        self.outer_divisor = common.outer_divisor
        self.limits = InversionLimits.from_params(
            params, common.tilt_max, common.min_lift_acc or 0.1 * params.g
        )
        # triple poles (s + w)^3, placed in discrete time at each loop's period (kp, kd, ki)
        self.pos_gains = discrete_pid_gains(w_pos, common.outer_dt)
        self.att_gains = [discrete_pid_gains(w, common.dt) for w in (w_att, w_att, w_yaw)]
        self.inertia = (params.Ixx, params.Iyy, params.Izz)
        # integral clamps: |ki z| at most 0.5 g (position) and kp (tilt_max + 20 deg) (attitude: the integral
        # also carries the (1 - b) kp r the setpoint weight leaves out)
        self.pos_int_max = 0.5 * params.g / self.pos_gains[2]
        self.att_int_max = [(common.tilt_max + math.radians(20.0)) * g[0] / g[2] for g in self.att_gains]
        self.bandwidths = (w_pos, w_att, w_yaw)
        self.position_error_max = position_error_limit(params, common, w_pos)
        # b = ki / (w kp): 1/3 for the continuous triple pole; yaw has its rate feed-forward, b = 1
        self.setpoint_weight = [
            g[2] / (w * g[0]) for g, w in zip(self.att_gains[:2], (w_att, w_att), strict=True)
        ]
        self.setpoint_weight.append(1.0)
        self.qp_infeasible_steps = 0
        self.safety_filter = make_safety_filter(world, params, common)
        self.reset()

    def reset(self) -> None:
        """Zero the integrators and the held outer-loop output."""
        self._k = 0
        self._zpos = [0.0, 0.0, 0.0]
        self._zatt = [0.0, 0.0, 0.0]
        self._freeze = (False, False, False)
        self._held = (self.params.hover_thrust, 0.0, 0.0, 0.0)  # U1, phi_ref, theta_ref, yaw
        self._v = (0.0, 0.0, 0.0)
        self._cbf = (False, 0.0, False)
        if self.safety_filter is not None:
            self.safety_filter.reset()

    def _outer(self, t: float, state: QuadState, ref: Reference) -> None:
        kp, kd, ki = self.pos_gains
        dt_o = self.dt * self.outer_divisor
        err = (state.pos - ref.pos).tolist()
        err_c, clamped = clamp_error((err[0], err[1], err[2]), self.position_error_max)
        v = [0.0, 0.0, 0.0]
        for i in range(3):
            e = err_c[i]
            de = float(state.vel[i] - ref.vel[i])
            v[i] = float(ref.acc[i]) - kd * de - kp * e - ki * self._zpos[i]
            if not (self._freeze[i] or clamped):
                self._zpos[i] = min(max(self._zpos[i] + e * dt_o, -self.pos_int_max), self.pos_int_max)
        yaw = float(state.euler[2])
        v_safe = self._filter(t, state, (v[0], v[1], v[2]))
        u1, phi_r, theta_r, lim_h, lim_v = thrust_and_attitude(v_safe, yaw, self.limits)
        held = self._cbf[0]  # anti-windup while the filter holds the vehicle back, as in the cascade
        self._freeze = (lim_h or held, lim_h or held, lim_v or held)
        yaw_r = yaw + wrap_angle(float(ref.yaw) - yaw)
        self._held = (u1, phi_r, theta_r, yaw_r)
        self._v = (v[0], v[1], v[2])

    def step(self, t: float, state: QuadState, ref: Reference) -> Command:
        """One control step (position PID on every ``outer_divisor``-th call, attitude PID every call)."""
        if self._k % self.outer_divisor == 0:
            self._outer(t, state, ref)
        u1, phi_r, theta_r, yaw_r = self._held
        ang_ref = (phi_r, theta_r, yaw_r)
        if self._k == 0:  # bumpless start: the integrators hold what the setpoint weight leaves out
            for i in range(2):
                kp, _, ki = self.att_gains[i]
                z0 = kp * (1.0 - self.setpoint_weight[i]) * ang_ref[i] / ki
                self._zatt[i] = min(max(z0, -self.att_int_max[i]), self.att_int_max[i])
        self._k += 1
        rates = euler_rates(state.euler, state.omega)
        rate_ref = (0.0, 0.0, float(ref.yaw_rate))
        m = [0.0, 0.0, 0.0]
        for i in range(3):
            kp, kd, ki = self.att_gains[i]
            e = ang_ref[i] - float(state.euler[i])
            de = rate_ref[i] - rates[i]
            zi = self._zatt[i]
            # setpoint weight b on the proportional term (2-DOF PID): feedback unchanged, the zero of the
            # reference path at -ki / (b kp) = -w cancels one pole (no overshoot on attitude steps)
            e_p = self.setpoint_weight[i] * ang_ref[i] - float(state.euler[i])
            m[i] = self.inertia[i] * (kp * e_p + kd * de + ki * zi)
            self._zatt[i] = min(max(zi + e * self.dt, -self.att_int_max[i]), self.att_int_max[i])
        moments = np.array(m)
        speeds = unmix(np.array([u1, m[0], m[1], m[2]]), self.params)
        info = {"euler_ref": np.array(ang_ref), "v_des": np.array(self._v), **self._cbf_info()}
        return Command(u1, moments, speeds, info)


class LQRController(_Filtered):
    """Discrete LQR on the hover-linearised model with integral action (see the module docstring).

    The position part of each channel's gain row is applied as a desired acceleration, e.g.
    ``a_x = a_ref,x - g (k_x e_x + k_v e_v + k_i z_x) / k_theta`` (heading frame), turned into
    ``(U1, phi_cmd, theta_cmd)`` by the cascade's inversion (same tilt, lift and thrust limits), and the
    attitude part acts on the commanded attitude: ``U3 = -k_theta (theta - theta_cmd) - k_q theta'``. Near
    hover (``theta = a_x / g``) this is exactly the linear LQR law; away from it, it saturates like the
    cascade.

    Parameters
    ----------
    params
        The controller's model of the vehicle.
    config
        The ``[controller]`` table; sub-table ``lqr`` accepts ``integral`` (bool, default True) and
        ``bandwidth_position``, ``bandwidth_attitude``, ``bandwidth_yaw`` (rad/s).
    """

    name = "lqr"

    def __init__(
        self, params: VehicleParams, config: dict[str, Any] | None = None, world: Any = None
    ) -> None:
        common = CommonConfig.from_dict(config, params)
        table = BaselineConfig.from_dict("lqr", common.lqr)
        integral = table.integral
        # the lag is in the LQR's model (augmented channels, lqr_design): no derating of its bandwidths
        w_pos, w_att, w_yaw = table.bandwidths(design_bandwidths(params, common))
        self.params = params
        self.common = common
        self.dt = common.dt
        self.integral = integral
        self.limits = InversionLimits.from_params(
            params, common.tilt_max, common.min_lift_acc or 0.1 * params.g
        )
        self.design = checked_lqr_design(params, common.dt, w_pos, w_att, w_yaw, integral)
        self.bandwidths = (w_pos, w_att, w_yaw)
        self.position_error_max = position_error_limit(params, common, w_pos)
        # integral clamps: the integral alone may command at most 0.5 rad of tilt / 0.5 g vertically
        if integral:
            kx, kz = self.design["kx"], self.design["kz"]
            zxy = 0.5 * abs(kx[2]) / max(abs(kx[4]), 1e-12)
            zz = 0.5 * params.g * params.mass / max(abs(kz[2]), 1e-12)
            self.int_max = (zxy, zxy, zz)
        else:
            self.int_max = (0.0, 0.0, 0.0)
        self.qp_infeasible_steps = 0
        self.safety_filter = make_safety_filter(world, params, common)
        # motor lag: the gains act on the acting thrust and moments too, estimated by the lag run on the
        # commands (exact for a command held over the step), as the cascade's MPC does
        self._lag = params.motor_tau > 0.0
        self._alpha = math.exp(-self.dt / params.motor_tau) if self._lag else 0.0
        self.reset()

    def reset(self) -> None:
        """Zero the integrators (and, with motor lag, start the actuators at hover)."""
        self._acting = [self.params.hover_thrust, 0.0, 0.0, 0.0]
        self._z = [0.0, 0.0, 0.0]
        self._freeze = (False, False, False)
        self._cbf = (False, 0.0, False)
        if self.safety_filter is not None:
            self.safety_filter.reset()

    def step(self, t: float, state: QuadState, ref: Reference) -> Command:
        """One LQR step at ``dt``."""
        p = self.params
        d = self.design
        kx, ky, kz, kyaw = d["kx"], d["ky"], d["kz"], d["kyaw"]
        yaw = float(state.euler[2])
        cy, sy = math.cos(yaw), math.sin(yaw)
        err = (state.pos - ref.pos).tolist()
        e, clamped = clamp_error((err[0], err[1], err[2]), self.position_error_max)
        ev = (state.vel - ref.vel).tolist()
        if self.integral:
            for i in range(3):
                if not (self._freeze[i] or clamped):
                    lim = self.int_max[i]
                    self._z[i] = min(max(self._z[i] + e[i] * self.dt, -lim), lim)
        z = self._z
        # heading-frame errors (rotate by -yaw)
        ex_h, ey_h = cy * e[0] + sy * e[1], -sy * e[0] + cy * e[1]
        vx_h, vy_h = cy * ev[0] + sy * ev[1], -sy * ev[0] + cy * ev[1]
        zx_h, zy_h = cy * z[0] + sy * z[1], -sy * z[0] + cy * z[1]
        # The LQR's position part as a desired acceleration (hover linearisation: theta = a_x / g,
        # phi = -a_y / g, dU1 = m a_z), fed forward with the reference acceleration through the same inversion
        # and limits as the cascade; the attitude part then acts on the commanded attitude.
        g = p.g
        ix = kx[4] * zx_h if self.integral else 0.0
        iy = ky[4] * zy_h if self.integral else 0.0
        iz = kz[2] * z[2] if self.integral else 0.0
        dax = -g * (kx[0] * ex_h + kx[1] * vx_h + ix) / kx[2]
        day = -g * (ky[0] * ey_h + ky[1] * vy_h + iy) / ky[2]
        lag_z = kz[-1] * (self._acting[0] - p.hover_thrust) if self._lag else 0.0
        daz = -(kz[0] * e[2] + kz[1] * ev[2] + iz + lag_z) / p.mass
        v = (
            float(ref.acc[0]) + cy * dax - sy * day,
            float(ref.acc[1]) + sy * dax + cy * day,
            float(ref.acc[2]) + daz,
        )
        v = self._filter(t, state, v)
        u1, phi_c, theta_c, lim_h, lim_v = thrust_and_attitude(v, yaw, self.limits)
        held = self._cbf[0]
        self._freeze = (lim_h or held, lim_h or held, lim_v or held)
        rates = euler_rates(state.euler, state.omega)
        u2 = -ky[2] * (float(state.euler[0]) - phi_c) - ky[3] * rates[0]
        u3 = -kx[2] * (float(state.euler[1]) - theta_c) - kx[3] * rates[1]
        yaw_r = yaw + wrap_angle(float(ref.yaw) - yaw)
        u4 = -kyaw[0] * (yaw - yaw_r) - kyaw[1] * (rates[2] - float(ref.yaw_rate))
        if self._lag:
            act, al = self._acting, self._alpha
            u2, u3, u4 = u2 - ky[-1] * act[1], u3 - kx[-1] * act[2], u4 - kyaw[-1] * act[3]
            self._acting = [c + (a - c) * al for c, a in zip((u1, u2, u3, u4), act, strict=True)]
        moments = np.array([u2, u3, u4])
        speeds = unmix(np.array([u1, u2, u3, u4]), p)
        info = {"euler_ref": np.array([phi_c, theta_c, yaw_r]), **self._cbf_info()}
        return Command(u1, moments, speeds, info)


def _factory(cls: type[PIDController] | type[LQRController]) -> Any:
    def make(params: VehicleParams, world: Any, config: dict[str, Any]) -> Any:
        ctrl = cls(params, config, world)  # with an input delay: on the state predicted over it
        return DelayCompensated(ctrl, params) if params.input_delay > 0.0 else ctrl

    return make


def _settings(table: str) -> ControllerSettings:
    """A baseline's settings schema: the common keys, its sub-table ``table`` and ``cbf``."""

    def check(config: dict[str, Any], params: VehicleParams) -> None:
        common = CommonConfig.from_dict(config, params)
        cfg = BaselineConfig.from_dict(table, getattr(common, table))
        cbf_config(params, common)
        if table == "lqr":  # the weight fit must reach the bandwidths (cached: the constructor reuses it)
            derived = design_bandwidths(params, common)
            w_pos, w_att, w_yaw = cfg.bandwidths(derived)
            checked_lqr_design(params, common.dt, w_pos, w_att, w_yaw, cfg.integral)

    return ControllerSettings(tables=(table,), check=check)


register_controller("pid", _factory(PIDController), settings=_settings("pid"))
register_controller("lqr", _factory(LQRController), settings=_settings("lqr"))
