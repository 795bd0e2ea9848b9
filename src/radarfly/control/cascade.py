"""The paper's controller ``lpv-mpc-itasmc``: the whole cascade behind one ``step``.

FL + IT-ASMC position loop -> CBF safety filter -> inversion to thrust and attitude references -> LPV-MPC
attitude loop -> mixer.

Rates: the attitude MPC runs every call (``ctrl.dt``, default 0.01 s = 100 Hz); the position loop runs on
every ``outer_divisor``-th call (default 2: 50 Hz) and its thrust and attitude references are held in
between. The ``paper`` preset (``{"preset": "paper"}``) reproduces the teaching example: MPC at 0.1 s with
its weights, position loop every 0.4 s, and the position gains at its poles (-1, -2).

With a world and ``cbf.enabled`` (default true) the desired acceleration ``v`` passes through
``radarfly.control.cbf.SafetyFilter`` before the inversion. See ``docs/control.md``.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

# the shared control settings; the baselines import the same names (one implementation, two users)
from radarfly.control.config import (
    CommonConfig,
    cbf_config,
    clamp_error,
    design_bandwidths,
    make_safety_filter,
    position_error_limit,
    wrap_angle,
)
from radarfly.control.delay import DelayPredictor, lag_position_bandwidth
from radarfly.control.mpc.config import MPCConfig
from radarfly.control.position import (
    InversionLimits,
    ITASMCGains,
    ITASMCState,
    PDGains,
    ThrustLead,
    itasmc_step,
    pd_step,
    position_law_from_dict,
    thrust_and_attitude,
)
from radarfly.control.registry import ControllerSettings, register_controller
from radarfly.errors import ScenarioError
from radarfly.interfaces import Command, Reference
from radarfly.vehicle import QuadState, VehicleParams, mixer_matrix

#: Position bandwidth of the ``paper`` preset: the IT-ASMC sliding dynamics get the teaching example's
#: poles -1 and -2 (lambda = 3, k = 2), i.e. the geometric mean sqrt(2) rad/s.
PAPER_POSITION_POLES = (1.0, 2.0)


class LpvMpcItasmc:
    """The cascade (see the module docstring).

    Parameters
    ----------
    params
        The controller's model of the vehicle.
    world
        A :class:`radarfly.World` for the CBF safety filter, or None (no filter).
    config
        The scenario's ``[controller]`` table (see :mod:`radarfly.control.config`).

    Attributes
    ----------
    dt : float
        Inner-loop period, s.
    outer_dt : float
        Position-loop period, s.
    gains : ITASMCGains | PDGains
        The position law's gains.
    mpc : radarfly.control.mpc.AttitudeMPC
        The attitude loop.
    safety_filter
        The CBF filter, or None.
    """

    name = "lpv-mpc-itasmc"

    def __init__(
        self, params: VehicleParams, world: Any = None, config: dict[str, Any] | None = None
    ) -> None:
        from radarfly.control.mpc import AttitudeMPC

        common = CommonConfig.from_dict(config, params)
        mpc_cfg = mpc_settings(params, common)
        self.params = params
        self.common = common
        self.mpc = AttitudeMPC(params, mpc_cfg)
        self.dt = float(self.mpc.dt)
        self.outer_divisor = common.outer_divisor
        self.outer_dt = common.outer_dt
        self.bandwidths = design_bandwidths(params, common)
        self.law, omega, self.gains = position_settings(params, common)
        self.position_bandwidth = omega
        self.position_error_max = position_error_limit(params, common, omega)
        self.limits = InversionLimits.from_params(
            params, common.tilt_max, common.min_lift_acc or 0.1 * params.g
        )
        self._itasmc = isinstance(self.gains, ITASMCGains)
        # the thrust lag: the command that brings the acting thrust to U1 in two position-loop periods
        self.thrust_lead = ThrustLead(
            params.motor_tau, self.dt, 2.0 * self.outer_dt, self.limits.u1_min, self.limits.u1_max
        )
        self._motor_map = _MotorMap(params)
        self.safety_filter = make_safety_filter(world, params, common)
        self.delay = DelayPredictor(params, self.dt)  # vehicle.input_delay: act on the state at t + D
        self.reset()

    @property
    def qp_infeasible_steps(self) -> int:
        """Steps at which the attitude QP failed (clipped unconstrained fallback used)."""
        return int(self.mpc.qp_infeasible_steps)

    def reset(self) -> None:
        """Forget the integrals, adaptive gains, held references, the MPC's previous input and the filter."""
        self.mpc.reset()
        self.mpc.qp_infeasible_steps = 0
        if isinstance(self.gains, ITASMCGains):
            self.law_state = ITASMCState.initial(self.gains)
        else:
            self.law_state = ITASMCState()
        self._k = 0
        self._freeze = (False, False, False)
        self._thrust = self.params.hover_thrust
        self.thrust_lead.reset(self._thrust)
        self.delay.reset()
        self._phi_r = self._theta_r = 0.0
        self._v = (0.0, 0.0, 0.0)
        self._v_safe = (0.0, 0.0, 0.0)
        self._s = (0.0, 0.0, 0.0)
        self._cbf = (False, 0.0, False)
        self._big_omega = 0.0
        if self.safety_filter is not None:
            self.safety_filter.reset()

    # ---------------------------------------------------------------- outer loop

    def _outer(self, t: float, state: QuadState, ref: Reference) -> None:
        self.command_acceleration(t, state, self.position_command(state, ref))

    def position_command(self, state: QuadState, ref: Reference) -> tuple[float, float, float]:
        """The position law's desired acceleration (m/s^2) towards ``ref``; advances the law's state.

        The first half of the position loop (its second half is :meth:`command_acceleration`).
        """
        px, py, pz = state.pos.tolist()
        vx, vy, vz = state.vel.tolist()
        rx, ry, rz = ref.pos.tolist()
        rvx, rvy, rvz = ref.vel.tolist()
        acc = tuple(ref.acc.tolist())
        e, clamped = clamp_error((px - rx, py - ry, pz - rz), self.position_error_max)
        de = (vx - rvx, vy - rvy, vz - rvz)
        if self._itasmc:
            freeze = (True, True, True) if clamped else self._freeze
            gains: ITASMCGains = self.gains  # type: ignore[assignment]
            v, s, self.law_state = itasmc_step(
                e, de, acc, self.law_state, gains, self.outer_dt, freeze=freeze
            )
            self._s = s
        else:
            v = pd_step(e, de, acc, self.gains)  # type: ignore[arg-type]
        self._v = v
        return v

    def command_acceleration(self, t: float, state: QuadState, v: tuple[float, float, float]) -> None:
        """Fly the desired acceleration ``v`` (m/s^2) until the next position-loop step.

        The second half of the position loop: the CBF filter (with a world), the inversion to thrust and
        roll/pitch references (held by the inner steps) and the anti-windup flags of the position law.
        """
        self._v = v
        if self.safety_filter is not None:
            v_safe, info = self.safety_filter.filter(t, state.pos, state.vel, np.array(v))
            v = (float(v_safe[0]), float(v_safe[1]), float(v_safe[2]))
            self._cbf = (
                bool(info.get("active", False)),
                float(info.get("slack", 0.0)),
                bool(info.get("infeasible", False)),
            )
        self._v_safe = v
        u1, phi_r, theta_r, lim_h, lim_v = thrust_and_attitude(v, float(state.euler[2]), self.limits)
        # Anti-windup: while the safety filter holds the vehicle back, the error integral must not grow
        # (it would wind up to the huge v_nom that makes the filter's intervention brutal when it lets go).
        held = self._cbf[0] if self.safety_filter is not None else False
        self._freeze = (lim_h or held, lim_h or held, lim_v or held)
        self._thrust = u1
        self._phi_r, self._theta_r = phi_r, theta_r

    # ---------------------------------------------------------------- the step

    def step(self, t: float, state: QuadState, ref: Reference) -> Command:
        """One inner step at ``t`` (s); the position loop runs first on every ``outer_divisor``-th call."""
        delay = self.delay
        if delay.on:  # the state the commands of this step will meet (at t + input_delay)
            state, ref = delay.predict(state), delay.reference_ahead(ref)
        if self._k % self.outer_divisor == 0:
            self._outer(t, state, ref)
        self._k += 1
        lead = self.thrust_lead
        u1 = lead.command(self._thrust) if lead.on else self._thrust
        # roll/pitch references held from the position loop; the yaw reference is refreshed every inner step
        # and previewed over the horizon with the reference yaw rate (the MPC tracks a yaw ramp without lag)
        yaw = float(state.euler[2])
        yaw_r = yaw + wrap_angle(float(ref.yaw) - yaw)
        yaw_rate = float(ref.yaw_rate)
        # gyroscopic scheduling: the signed rotor-speed sum of the speeds the rotors turn at (last command)
        ms = state.motor_speeds
        if ms is None:
            big_omega = self._big_omega
        else:  # in floats (numpy scalars cost ~0.1 us an operation)
            w1, w2, w3, w4 = ms.tolist()
            big_omega = w1 - w2 + w3 - w4
        moments, qp = self.mpc.step(
            state, (self._phi_r, self._theta_r, yaw_r), thrust=u1, big_omega=big_omega, yaw_rate=yaw_rate
        )
        m2, m3, m4 = moments.tolist()
        # attitude priority: the moments are realised as the QP chose them (they lie in its motor set at
        # qp["thrust_used"]); where U1 with them would clip a motor, the collective gives way, only as far as
        # needed (docs/attitude_mpc.md, section 5)
        w, u1_mixed = self._motor_map.priority(u1, m2, m3, m4)
        if lead.on:
            lead.advance(u1_mixed)
        if delay.on:
            delay.record(w)
        self._big_omega = w[0] - w[1] + w[2] - w[3]
        speeds = np.array(w)
        info = {
            "euler_ref": (self._phi_r, self._theta_r, yaw_r),
            "v_des": self._v,
            "v_safe": self._v_safe,
            "sliding": self._s,
            "K": self.law_state.K,
            "cbf_active": self._cbf[0],
            "cbf_slack": self._cbf[1],
            "cbf_infeasible": self._cbf[2],
            "qp_status": qp["qp_status"],
            "qp_fallback": qp["fallback"],
            "qp_active": qp["active"],  # active QP constraints (the agile set reports their share)
        }
        return Command(u1, moments, speeds, info)


class _MotorMap:
    """(U1, U2, U3, U4) -> motor speeds through the inverse of :func:`radarfly.vehicle.mixer_matrix`.

    :func:`radarfly.vehicle.unmix` with attitude priority (:meth:`priority`; equal to it where no motor
    leaves its range, tested), in plain floats: it runs every step.
    """

    def __init__(self, params: VehicleParams) -> None:
        self.rows = np.linalg.inv(mixer_matrix(params)).tolist()
        self._flat = tuple(v for row in self.rows for v in row)  # the 16 entries, row-major (unrolled below)
        self.lo, self.hi = params.omega_min**2, params.omega_max**2

    def priority(self, u1: float, u2: float, u3: float, u4: float) -> tuple[list[float], float]:
        """Motor speeds with attitude priority, and the collective thrust they give (N).

        ``U1`` itself when no motor leaves its range (then :func:`radarfly.vehicle.unmix`'s speeds); otherwise
        the collective closest to U1 at which every squared speed ``r0_i U1' + d_i`` (``d_i`` the moments'
        part) is in ``[omega_min^2, omega_max^2]``, so the moments are realised exactly; if no collective
        holds them all (moments outside every motor set), the speeds are clipped as by ``unmix``.
        """
        lo, hi = self.lo, self.hi
        a0, a1, a2, a3, b0, b1, b2, b3, c0, c1, c2, c3, d0, d1, d2, d3 = self._flat
        # the inverse mixer's rows unrolled (the products of ``unmix``'s solve, in plain floats)
        s0 = a0 * u1 + a1 * u2 + a2 * u3 + a3 * u4
        s1 = b0 * u1 + b1 * u2 + b2 * u3 + b3 * u4
        s2 = c0 * u1 + c1 * u2 + c2 * u3 + c3 * u4
        s3 = d0 * u1 + d1 * u2 + d2 * u3 + d3 * u4
        if lo <= s0 <= hi and lo <= s1 <= hi and lo <= s2 <= hi and lo <= s3 <= hi:  # the common case
            sqrt = math.sqrt
            return [sqrt(s0), sqrt(s1), sqrt(s2), sqrt(s3)], u1
        w2 = [s0, s1, s2, s3]  # some motor leaves its range
        parts = [(r0, r1 * u2 + r2 * u3 + r3 * u4) for r0, r1, r2, r3 in self.rows]
        floor = max((lo - d) / r0 for r0, d in parts)  # r0 = 1 / (4 ct) > 0 on every row
        ceil = min((hi - d) / r0 for r0, d in parts)
        if floor <= ceil:
            u1 = floor if u1 < floor else (ceil if u1 > ceil else u1)
            w2 = [r0 * u1 + d for r0, d in parts]
        sqrt = math.sqrt
        return [sqrt(lo if v < lo else (hi if v > hi else v)) for v in w2], u1


def mpc_settings(params: VehicleParams, common: CommonConfig) -> MPCConfig:
    """The validated ``[controller.mpc]`` table at the controller's rate (``mpc.dt`` may only repeat it)."""
    table = dict(common.mpc)
    if "dt" in table and table["dt"] != common.dt:
        raise ScenarioError("controller.mpc.dt", f"conflicts with controller.dt = {common.dt}; set only one")
    table["dt"] = common.dt
    return MPCConfig.from_dict(table, params, preset=common.preset)


def position_settings(
    params: VehicleParams, common: CommonConfig
) -> tuple[str, float, ITASMCGains | PDGains]:
    """``(law, bandwidth rad/s, gains)`` of the position loop from the validated ``[controller.position]``.

    The bandwidth is ``position.bandwidth``, else the derived one (:func:`design_bandwidths`), else, with
    the ``paper`` preset, the teaching example's poles (:data:`PAPER_POSITION_POLES`), which also set
    ``lambda`` and ``k`` (IT-ASMC) or the PD gains unless the table gives them.
    """
    table = common.position
    law, bw = position_law_from_dict(table)
    if bw is not None:
        omega = bw
    else:
        derived = design_bandwidths(params, common)
        omega = lag_position_bandwidth(derived.position, derived.attitude, params)
    paper = common.preset == "paper"
    p1, p2 = PAPER_POSITION_POLES
    if paper and bw is None:
        omega = math.sqrt(p1 * p2)
    if law == "itasmc":
        upd = {}
        if paper:
            if "lambda" not in table:
                upd["lambda"] = p1 + p2
            if "k" not in table:
                upd["k"] = p1 * p2
        gains = ITASMCGains.from_dict({**table, **upd}, omega, params, common.tilt_max, common.outer_dt)
        return law, omega, gains
    return law, omega, PDGains(p1 * p2, p1 + p2) if paper else PDGains.design(omega)


def check_settings(config: dict[str, Any], params: VehicleParams) -> None:
    """The cascade's settings schema: the common keys, ``position``, ``mpc`` and ``cbf``, nothing built."""
    common = CommonConfig.from_dict(config, params)
    mpc_settings(params, common)
    position_settings(params, common)
    cbf_config(params, common)


def _make(params: VehicleParams, world: Any, config: dict[str, Any]) -> LpvMpcItasmc:
    return LpvMpcItasmc(params, world, config)


register_controller(
    "lpv-mpc-itasmc", _make, settings=ControllerSettings(tables=("position", "mpc"), check=check_settings)
)

__all__ = ["LpvMpcItasmc"]
