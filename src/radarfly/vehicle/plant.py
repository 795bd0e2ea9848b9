"""The quadrotor plant: parameters, state, the corrected Newton-Euler model, the mixer, integrators.

The model is the paper's (section II), with the typos corrected as listed in ``docs/model.md``:

* body-frame translation (2)-(4): ``u' = v r - w q + g sin(theta)``,
  ``v' = w p - u r - g cos(theta) sin(phi)``, ``w' = u q - v p - g cos(theta) cos(phi) + U1/m``;
* rotation (5)-(7) with the rotor-gyroscopic term, ``Omega = w1 - w2 + w3 - w4``:
  ``p' = ((Iyy-Izz) q r - J q Omega + U2)/Ixx``, ``q' = ((Izz-Ixx) p r + J p Omega + U3)/Iyy``,
  ``r' = ((Ixx-Iyy) p q + U4)/Izz``;
* kinematics: position from the body velocity rotated by R = Rz(psi) Ry(theta) Rx(phi) (Z-Y-X), Euler
  rates from body rates.

The integrated state is inertial ``[pos, vel, euler, omega]`` (the public :class:`QuadState`); the derivative
is computed through the body-frame equations: ``vel' = R (v_b' + omega x v_b)``, ``v_b = R^T vel``, which is
the same physics written where the paper writes it (:func:`rk4_step`'s kernel, the simulator's plant step,
writes the translational part as Newton's law in the inertial frame: the same to round-off). Scalars are
plain Python floats on purpose: for 12 states ``math`` is several times faster than small numpy arrays, and
the plant runs at hundreds of Hz.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, replace
from typing import Literal

import numpy as np

from radarfly.vehicle.airframes import preset_fields
from radarfly.vehicle.kinematics import euler_rates_from_trig
from radarfly.vehicle.state import ExternalInput, QuadState  # public here too (their first home)

#: Gravitational acceleration, m/s^2 (the teaching example's value; the paper writes 9.8).
G = 9.81

_RPM_TO_RADS = 60.0 / (2.0 * math.pi)


@dataclass(frozen=True)
class VehicleParams:
    """Physical parameters of the quadrotor; defaults are the reference airframe."""

    mass: float = 0.698
    """Mass, kg."""
    Ixx: float = 0.0034  # noqa: N815 - the field's own symbol
    """Moment of inertia about body x (roll), kg m^2."""
    Iyy: float = 0.0034  # noqa: N815
    """Moment of inertia about body y (pitch), kg m^2."""
    Izz: float = 0.006  # noqa: N815
    """Moment of inertia about body z (yaw), kg m^2."""
    ct: float = 7.6184e-8 * _RPM_TO_RADS**2
    """Thrust coefficient: rotor thrust = ct omega^2, N s^2 (~6.947e-6)."""
    cq: float = 2.6839e-9 * _RPM_TO_RADS**2
    """Yaw-moment (drag torque) coefficient: rotor torque = cq omega^2, N m s^2 (~2.447e-7)."""
    arm: float = 0.171
    """Distance from the centre of mass to each rotor, m."""
    rotor_inertia: float = 1.302e-6
    """Moment of inertia of one rotor + propeller about its axis (J_TP), kg m^2."""
    omega_min: float = 110.0 * math.pi / 3.0
    """Lowest motor speed, rad/s (1,100 rpm)."""
    omega_max: float = 860.0 * math.pi / 3.0
    """Highest motor speed, rad/s (8,600 rpm)."""
    motor_tau: float = 0.0
    """First-order motor time constant, s; 0 means the motors follow their command instantly (the paper)."""
    g: float = G
    """Gravitational acceleration, m/s^2."""
    input_delay: float = 0.0
    """Transport delay from command to motors, s (0: none; the plant's semantics are the simulator's)."""
    frame: Literal["+", "x"] = "+"
    """Rotor layout: ``"+"`` (rotor 1 on +x, the paper's) or ``"x"`` (rotor 1 at 45 degrees, front-left)."""

    def __post_init__(self) -> None:
        positive = {
            "mass": self.mass,
            "Ixx": self.Ixx,
            "Iyy": self.Iyy,
            "Izz": self.Izz,
            "ct": self.ct,
            "cq": self.cq,
            "arm": self.arm,
            "omega_max": self.omega_max,
        }
        for name, v in positive.items():
            if not (math.isfinite(v) and v > 0.0):
                raise ValueError(f"VehicleParams.{name} must be a finite number > 0, got {v!r}")
        if not (0.0 <= self.omega_min < self.omega_max):
            raise ValueError(
                f"VehicleParams.omega_min must be in [0, omega_max), got {self.omega_min!r} "
                f"(max {self.omega_max!r})"
            )
        non_negative = {
            "rotor_inertia": self.rotor_inertia,
            "motor_tau": self.motor_tau,
            "input_delay": self.input_delay,
        }
        for name, v in non_negative.items():
            if not (math.isfinite(v) and v >= 0.0):
                raise ValueError(f"VehicleParams.{name} must be a finite number >= 0, got {v!r}")
        if self.frame not in ("+", "x"):
            raise ValueError(f"VehicleParams.frame must be '+' or 'x', got {self.frame!r}")
        if 4.0 * self.ct * self.omega_max**2 <= self.mass * self.g:
            raise ValueError(
                f"VehicleParams: max thrust 4 ct omega_max^2 = {4 * self.ct * self.omega_max**2:.3f} N "
                "cannot "
                f"lift m g = {self.mass * self.g:.3f} N"
            )

    @classmethod
    def preset(cls, name: str, **overrides: float | str) -> VehicleParams:
        """A bundled airframe (``reference``, ``crazyflie2``, ``hummingbird``, ``f450``; docs/model.md).

        Keyword arguments override the preset's fields (as the scenario's explicit ``[vehicle]`` fields do).
        """
        return cls(**{**preset_fields(name), **overrides})  # type: ignore[arg-type]

    @property
    def inertia(self) -> np.ndarray:
        """Diagonal inertia (Ixx, Iyy, Izz), kg m^2."""
        return np.array([self.Ixx, self.Iyy, self.Izz])

    @property
    def hover_thrust(self) -> float:
        """U1 that balances gravity, N."""
        return self.mass * self.g

    @property
    def hover_speed(self) -> float:
        """Motor speed at hover (all four equal), rad/s."""
        return math.sqrt(self.hover_thrust / (4.0 * self.ct))

    @property
    def moment_arm(self) -> float:
        """Lever of one rotor about the roll and pitch axes, m: ``arm`` (+ frame) or ``arm / sqrt(2)`` (x)."""
        return self.arm if self.frame == "+" else self.arm * math.sqrt(0.5)

    def input_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """Bounds of (U1, U2, U3, U4) implied by the motor-speed bounds, each attained by some speeds.

        U4 = cq(-w1^2 + w2^2 - w3^2 + w4^2) is largest with w2, w4 at omega_max and w1, w3 at omega_min:
        ``U4_max = 2 cq (omega_max^2 - omega_min^2)`` (the paper prints this bound wrongly). Roll and pitch:
        one rotor pair differs (+ frame, ``ct l span``) or two pairs do (x frame, ``2 ct (l/sqrt 2) span``).
        """
        lo2, hi2 = self.omega_min**2, self.omega_max**2
        span = hi2 - lo2
        pairs = 1.0 if self.frame == "+" else 2.0
        rp = pairs * self.ct * self.moment_arm * span
        hi = np.array([4 * self.ct * hi2, rp, rp, 2 * self.cq * span])
        lo = np.array([4 * self.ct * lo2, -hi[1], -hi[2], -hi[3]])
        return lo, hi

    def scaled(self, mass_scale: float = 1.0, inertia_scale: float = 1.0) -> VehicleParams:
        """A copy with mass and inertia multiplied (a plant that differs from the controller's model)."""
        return replace(
            self,
            mass=self.mass * mass_scale,
            Ixx=self.Ixx * inertia_scale,
            Iyy=self.Iyy * inertia_scale,
            Izz=self.Izz * inertia_scale,
        )


_NO_INPUT = ExternalInput()


def rotation_matrix(euler: np.ndarray) -> np.ndarray:
    """Body-to-inertial rotation R = Rz(psi) Ry(theta) Rx(phi)."""
    phi, theta, psi = (float(a) for a in euler)
    cf, sf, ct_, st, cp, sp = (
        math.cos(phi),
        math.sin(phi),
        math.cos(theta),
        math.sin(theta),
        math.cos(psi),
        math.sin(psi),
    )
    return np.array(
        [
            [cp * ct_, cp * st * sf - sp * cf, cp * st * cf + sp * sf],
            [sp * ct_, sp * st * sf + cp * cf, sp * st * cf - cp * sf],
            [-st, ct_ * sf, ct_ * cf],
        ]
    )


#: Rotor positions in units of the moment arm (x, y), per frame: + has rotor 1 on +x, 2 on +y, 3 on -x,
#: 4 on -y; x turns that by 45 degrees (1 front-left, 2 back-left, 3 back-right, 4 front-right). Rotors 1
#: and 3 spin alike (reaction torque -cq w^2 about z_body), so the yaw row is the same in both frames.
ROTOR_LAYOUT: dict[str, tuple[tuple[float, float], ...]] = {
    "+": ((1.0, 0.0), (0.0, 1.0), (-1.0, 0.0), (0.0, -1.0)),
    "x": ((1.0, 1.0), (-1.0, 1.0), (-1.0, -1.0), (1.0, -1.0)),
}


def mixer_matrix(params: VehicleParams) -> np.ndarray:
    """M with (U1, U2, U3, U4) = M (w1^2, w2^2, w3^2, w4^2), eq. (1), corrected.

    Roll moment ``U2 = sum ct y_i w_i^2``, pitch ``U3 = -sum ct x_i w_i^2`` with the rotor positions of
    :data:`ROTOR_LAYOUT` times :attr:`VehicleParams.moment_arm`.
    """
    ct, cq, lever = params.ct, params.cq, params.moment_arm
    layout = ROTOR_LAYOUT[params.frame]
    return np.array(
        [
            [ct, ct, ct, ct],
            [ct * lever * y for _, y in layout],
            [-ct * lever * x for x, _ in layout],
            [-cq, cq, -cq, cq],
        ]
    )


def mix(motor_speeds: np.ndarray, params: VehicleParams) -> np.ndarray:
    """Eq. (1): motor speeds (rad/s) -> (U1 N, U2 N m, U3 N m, U4 N m)."""
    w2 = np.square(np.asarray(motor_speeds, dtype=float))
    return mixer_matrix(params) @ w2


def squared_speeds(
    u1: float, u2: float, u3: float, u4: float, params: VehicleParams
) -> tuple[float, float, float, float]:
    """The exact inverse of the mixer: the squared rotor speeds (unclamped) that give (U1, U2, U3, U4).

    With ``a = U1/(4 ct)``, ``d = U4/(4 cq)``: + frame ``b = U2/(2 ct l)``, ``c = U3/(2 ct l)``,
    ``w^2 = (a - c - d, a + b + d, a + c - d, a - b + d)``; x frame ``b = U2/(4 ct l')``,
    ``c = U3/(4 ct l')`` with ``l' = l/sqrt 2``, ``w^2 = (a + b - c - d, a + b + c + d, a - b + c - d,
    a - b - c + d)``.
    """
    ct = params.ct
    a, d = u1 / (4.0 * ct), u4 / (4.0 * params.cq)
    if params.frame == "+":
        b, c = u2 / (2.0 * ct * params.arm), u3 / (2.0 * ct * params.arm)
        return a - c - d, a + b + d, a + c - d, a - b + d
    k = 4.0 * ct * params.moment_arm
    b, c = u2 / k, u3 / k
    return a + b - c - d, a + b + c + d, a - b + c - d, a - b - c + d


def unmix(inputs: np.ndarray, params: VehicleParams, *, clamp: bool = True) -> np.ndarray:
    """Inverse of eq. (1): (U1..U4) -> motor speeds, rad/s (:func:`squared_speeds`).

    The squared speeds are solved exactly from the 4x4 mixer; with ``clamp`` they are clipped to
    [omega_min^2, omega_max^2] first (so an unreachable command saturates instead of giving NaN).
    """
    u1, u2, u3, u4 = (float(v) for v in inputs)
    w2 = np.array(squared_speeds(u1, u2, u3, u4, params))
    if clamp:
        w2 = np.clip(w2, params.omega_min**2, params.omega_max**2)
    elif np.any(w2 < 0.0):
        raise ValueError(f"inputs {list(inputs)} need negative squared rotor speeds {w2.tolist()}")
    return np.sqrt(w2)


def derivative(
    x: np.ndarray | list[float],
    motor_speeds: np.ndarray | list[float],
    *,
    params: VehicleParams,
    ext: ExternalInput = _NO_INPUT,
) -> list[float]:
    """Time derivative of the inertial state ``[pos, vel, euler, omega]`` (12 floats).

    Computed through the body-frame equations (2)-(7), corrected; drag acts on the
    air-relative velocity ``vel - wind`` and, like the external force, is applied in the inertial frame.
    """
    consts = _plant_constants(params)
    return _state_derivative(x, _motor_terms(motor_speeds, consts), consts, _external_terms(ext))


_PlantConstants = tuple[float, float, float, float, float, float, float, float, float, bool]


@functools.lru_cache(maxsize=64)
def _plant_constants(params: VehicleParams) -> _PlantConstants:
    """What :func:`_state_derivative` reads, once per airframe: (m, g, ct, ct l', cq, J, Ixx, Iyy, Izz, x)."""
    return (
        params.mass,
        params.g,
        params.ct,
        params.ct * params.moment_arm,
        params.cq,
        params.rotor_inertia,
        params.Ixx,
        params.Iyy,
        params.Izz,
        params.frame == "x",
    )


def _motor_terms(
    motor_speeds: np.ndarray | list[float], consts: _PlantConstants
) -> tuple[float, float, float, float, float]:
    """(U1, U2, U3, U4, Omega) of the rotor speeds, eq. (1): constant over an integration step."""
    w1, w2, w3, w4 = motor_speeds
    _, _, ct, ct_arm, cq, _, _, _, _, x_frame = consts
    s1, s2, s3, s4 = w1 * w1, w2 * w2, w3 * w3, w4 * w4
    return (
        ct * (s1 + s2 + s3 + s4),
        ct_arm * (s1 + s2 - s3 - s4) if x_frame else ct_arm * (s2 - s4),
        ct_arm * (s2 + s3 - s1 - s4) if x_frame else ct_arm * (s3 - s1),
        cq * (-s1 + s2 - s3 + s4),
        w1 - w2 + w3 - w4,  # signed rotor speed sum, rotors 1 and 3 spin about +z_body
    )


#: :func:`_external_terms` of no disturbance.
_NO_TERMS = (0.0,) * 9


def _external_terms(ext: ExternalInput) -> tuple[float, ...]:
    """The disturbance as 9 floats (force, wind, drag): constant over an integration step."""
    return (*ext.force, *ext.wind, *ext.drag)


def _state_derivative(
    x: np.ndarray | list[float],
    motor: tuple[float, float, float, float, float],
    consts: _PlantConstants,
    ext: tuple[float, ...],
) -> list[float]:
    """:func:`derivative` with the motor terms, the constants and the disturbance already unpacked."""
    # plain unpacking: the simulator passes lists of floats (numpy scalars work too, only slower)
    _, _, _, vx, vy, vz, phi, theta, psi, p, q, r = x
    u1, u2, u3, u4, big_omega = motor
    m, g, _, _, _, jtp, ixx, iyy, izz, _ = consts
    fx, fy, fz, wx, wy, wz, dx, dy, dz = ext

    cf, sf = math.cos(phi), math.sin(phi)
    cth, sth = math.cos(theta), math.sin(theta)
    cp, sp = math.cos(psi), math.sin(psi)
    # R = Rz(psi) Ry(theta) Rx(phi), rows r_ij
    r11, r12, r13 = cp * cth, cp * sth * sf - sp * cf, cp * sth * cf + sp * sf
    r21, r22, r23 = sp * cth, sp * sth * sf + cp * cf, sp * sth * cf - cp * sf
    r31, r32, r33 = -sth, cth * sf, cth * cf

    # body velocity v_b = R^T vel
    ub = r11 * vx + r21 * vy + r31 * vz
    vb = r12 * vx + r22 * vy + r32 * vz
    wb = r13 * vx + r23 * vy + r33 * vz

    # external force (inertial) -> body, per unit mass
    fx -= dx * (vx - wx)
    fy -= dy * (vy - wy)
    fz -= dz * (vz - wz)
    fbx = (r11 * fx + r21 * fy + r31 * fz) / m
    fby = (r12 * fx + r22 * fy + r32 * fz) / m
    fbz = (r13 * fx + r23 * fy + r33 * fz) / m

    # eqs. (2)-(4), corrected
    du = vb * r - wb * q + g * sth + fbx
    dv = wb * p - ub * r - g * cth * sf + fby
    dw = ub * q - vb * p - g * cth * cf + u1 / m + fbz
    # inertial acceleration: d/dt (R v_b) = R (v_b' + omega x v_b)
    ax_b = du + (q * wb - r * vb)
    ay_b = dv + (r * ub - p * wb)
    az_b = dw + (p * vb - q * ub)
    ax = r11 * ax_b + r12 * ay_b + r13 * az_b
    ay = r21 * ax_b + r22 * ay_b + r23 * az_b
    az = r31 * ax_b + r32 * ay_b + r33 * az_b

    # Euler-angle kinematics (Z-Y-X)
    dphi, dtheta, dpsi = euler_rates_from_trig(sf, cf, sth, cth, p, q, r)

    # eqs. (5)-(7), rotor-gyroscopic term -omega x (0, 0, J Omega)
    dp = ((iyy - izz) * q * r - jtp * q * big_omega + u2) / ixx
    dq = ((izz - ixx) * p * r + jtp * p * big_omega + u3) / iyy
    dr = ((ixx - iyy) * p * q + u4) / izz
    return [vx, vy, vz, ax, ay, az, dphi, dtheta, dpsi, dp, dq, dr]


class Quadrotor:
    """The plant: integrates :func:`derivative` with RK4 (default) or explicit Euler (the paper's).

    Parameters
    ----------
    params
        The plant's physical parameters (may differ from the controller's model).
    integrator
        ``"rk4"`` or ``"euler"``.
    """

    def __init__(
        self, params: VehicleParams | None = None, integrator: Literal["rk4", "euler"] = "rk4"
    ) -> None:
        if integrator not in ("rk4", "euler"):
            raise ValueError(f"integrator must be 'rk4' or 'euler', got {integrator!r}")
        self.params = params or VehicleParams()
        self.integrator = integrator
        self._lag_key, self._lag_alpha = (math.nan, math.nan), 0.0
        self._consts = _plant_constants(self.params)

    def step(
        self,
        state: QuadState,
        motor_speeds: np.ndarray,
        dt: float,
        disturbance: ExternalInput | None = None,
    ) -> QuadState:
        """Advance ``state`` by ``dt`` seconds with the commanded motor speeds (clamped to the bounds).

        With ``params.motor_tau > 0`` the actual speeds follow the command through a first-order lag,
        integrated exactly over the step; otherwise they equal the (clamped) command.
        """
        now = None if state.motor_speeds is None else state.motor_speeds.tolist()
        cmd = np.asarray(motor_speeds, dtype=float).reshape(4).tolist()
        xn, motors_next = self.step_lists(state.as_vector().tolist(), cmd, dt, disturbance or _NO_INPUT, now)
        return QuadState.from_vector(np.asarray(xn), None if motors_next is None else np.asarray(motors_next))

    def step_lists(
        self,
        x: list[float],
        motor_speeds: list[float],
        dt: float,
        ext: ExternalInput = _NO_INPUT,
        motors: list[float] | None = None,
    ) -> tuple[list[float], list[float] | None]:
        """:meth:`step` on plain lists (the simulator's plant sub-step): clamp, motor lag, integrate.

        ``x`` is the (12,) state as a list, ``motor_speeds`` the command, ``motors`` the actual speeds at
        the start (lag only; None: the clamped command). Returns the next state and, with lag, the actual
        speeds at the end (None without lag).
        """
        return self.step_floats(
            x, motor_speeds, dt, _NO_TERMS if ext is _NO_INPUT else _external_terms(ext), motors
        )

    def step_floats(
        self,
        x: list[float],
        motor_speeds: list[float],
        dt: float,
        ext: tuple[float, ...] = (0.0,) * 9,
        motors: list[float] | None = None,
    ) -> tuple[list[float], list[float] | None]:
        """:meth:`step_lists` with the disturbance as its 9 floats (force, wind, drag; N, m/s, N s/m)."""
        p = self.params
        lo, hi = p.omega_min, p.omega_max
        w1, w2, w3, w4 = motor_speeds  # clamped; NaN stays NaN, as np.clip
        cmd = [
            lo if w1 < lo else hi if w1 > hi else w1,
            lo if w2 < lo else hi if w2 > hi else w2,
            lo if w3 < lo else hi if w3 > hi else w3,
            lo if w4 < lo else hi if w4 > hi else w4,
        ]
        if p.motor_tau <= 0.0:
            nxt = None
        else:
            now = cmd if motors is None else motors
            if (dt, p.motor_tau) != self._lag_key:  # exp(-dt / tau) once per step length, not per call
                self._lag_key, self._lag_alpha = (dt, p.motor_tau), math.exp(-dt / p.motor_tau)
            alpha = self._lag_alpha
            nxt = [c + (m - c) * alpha for c, m in zip(cmd, now, strict=True)]
            # mid-step speed: second-order accurate in dt
            cmd = [0.5 * (a + b) for a, b in zip(now, nxt, strict=True)]
        consts = self._consts
        if self.integrator == "euler":
            k1 = _state_derivative(x, _motor_terms(cmd, consts), consts, ext)
            return [a + dt * b for a, b in zip(x, k1, strict=True)], nxt
        return _rk4(x, _motor_terms(cmd, consts), consts, ext, dt), nxt

    def step_vector(
        self, x: list[float], motor_speeds: list[float], dt: float, ext: ExternalInput = _NO_INPUT
    ) -> list[float]:
        """Fast path of :meth:`step` on a plain list state, speeds already clamped and lag-free.

        The simulator uses it for the plant sub-steps between two controller calls.
        """
        if self.integrator == "euler":
            k1 = derivative(x, motor_speeds, params=self.params, ext=ext)
            return [a + dt * b for a, b in zip(x, k1, strict=True)]
        return rk4_step(x, motor_speeds, dt, params=self.params, ext=ext)


def rk4_step(
    x: list[float], w: list[float], dt: float, *, params: VehicleParams, ext: ExternalInput = _NO_INPUT
) -> list[float]:
    """One classical Runge-Kutta step of :func:`derivative` with inputs held over ``dt``.

    :func:`rk4_reference` (the readable form) computed by the unrolled kernel ``_rk4``; equal to it to
    round-off (tested to 1e-12): the kernel writes the translational part in the inertial frame.
    """
    consts = _plant_constants(params)
    return _rk4(x, _motor_terms(w, consts), consts, _external_terms(ext), dt)


def rk4_reference(
    x: list[float], w: list[float], dt: float, *, params: VehicleParams, ext: ExternalInput = _NO_INPUT
) -> list[float]:
    """The readable RK4 step of :func:`derivative` (inputs held over ``dt``), as :func:`rk4_step` does it."""
    consts = _plant_constants(params)
    motor, dist = _motor_terms(w, consts), _external_terms(ext)
    f = _state_derivative
    h2 = 0.5 * dt
    k1 = f(x, motor, consts, dist)
    k2 = f([a + h2 * b for a, b in zip(x, k1, strict=True)], motor, consts, dist)
    k3 = f([a + h2 * b for a, b in zip(x, k2, strict=True)], motor, consts, dist)
    k4 = f([a + dt * b for a, b in zip(x, k3, strict=True)], motor, consts, dist)
    s = dt / 6.0
    return [a + s * (b + 2.0 * c + 2.0 * d + e) for a, b, c, d, e in zip(x, k1, k2, k3, k4, strict=True)]


def _rk4(
    x: list[float],
    motor: tuple[float, float, float, float, float],
    consts: _PlantConstants,
    ext: tuple[float, ...],
    dt: float,
) -> list[float]:
    """:func:`rk4_reference` unrolled, each stage on the 9 states the derivative reads (vel, euler, omega).

    The derivative of the position is the velocity. The velocity's is Newton's law in the inertial frame,
    ``vel' = R e3 U1 / m - g e3 + (force - drag (vel - wind)) / m``: what the body-frame equations of
    :func:`_state_derivative` give, ``R (v_b' + omega x v_b)``, once ``R R^T = I`` and the cancelling
    ``omega x v_b`` terms are taken out (so only R's last column is needed). The Euler kinematics and the
    rotational equations (5)-(7) are :func:`_state_derivative`'s expressions. The two agree to round-off.
    """
    x0, x1, x2, x3, x4, x5, x6, x7, x8, x9, x10, x11 = x
    u1, u2, u3, u4, big_omega = motor
    m, g, _, _, _, jtp, ixx, iyy, izz, _ = consts
    fx, fy, fz, wx, wy, wz, dx, dy, dz = ext
    u1m = u1 / m
    cos, sin = math.cos, math.sin

    def accelerations(
        vx: float, vy: float, vz: float, phi: float, theta: float, psi: float, p: float, q: float, r: float
    ) -> tuple[float, float, float, float, float, float, float, float, float]:
        cf, sf = cos(phi), sin(phi)
        cth, sth = cos(theta), sin(theta)
        cp, sp = cos(psi), sin(psi)
        # R e3 (the thrust's direction): R's last column
        yaw_part = sf * q + cf * r
        return (
            (cp * sth * cf + sp * sf) * u1m + (fx - dx * (vx - wx)) / m,
            (sp * sth * cf - cp * sf) * u1m + (fy - dy * (vy - wy)) / m,
            cth * cf * u1m - g + (fz - dz * (vz - wz)) / m,
            p + yaw_part * (sth / cth),
            cf * q - sf * r,
            yaw_part / cth,
            ((iyy - izz) * q * r - jtp * q * big_omega + u2) / ixx,
            ((izz - ixx) * p * r + jtp * p * big_omega + u3) / iyy,
            ((ixx - iyy) * p * q + u4) / izz,
        )

    h2 = 0.5 * dt
    a3, a4, a5, a6, a7, a8, a9, a10, a11 = accelerations(x3, x4, x5, x6, x7, x8, x9, x10, x11)
    b3, b4, b5, b6, b7, b8, b9, b10, b11 = accelerations(
        x3 + h2 * a3, x4 + h2 * a4, x5 + h2 * a5, x6 + h2 * a6, x7 + h2 * a7, x8 + h2 * a8,
        x9 + h2 * a9, x10 + h2 * a10, x11 + h2 * a11,
    )  # fmt: skip
    c3, c4, c5, c6, c7, c8, c9, c10, c11 = accelerations(
        x3 + h2 * b3, x4 + h2 * b4, x5 + h2 * b5, x6 + h2 * b6, x7 + h2 * b7, x8 + h2 * b8,
        x9 + h2 * b9, x10 + h2 * b10, x11 + h2 * b11,
    )  # fmt: skip
    d3, d4, d5, d6, d7, d8, d9, d10, d11 = accelerations(
        x3 + dt * c3, x4 + dt * c4, x5 + dt * c5, x6 + dt * c6, x7 + dt * c7, x8 + dt * c8,
        x9 + dt * c9, x10 + dt * c10, x11 + dt * c11,
    )  # fmt: skip
    # the position's stages are the velocities of the stages (k1 = x3.., k2 = x3 + h2 a3.., ...)
    s = dt / 6.0
    return [
        x0 + s * (x3 + 2.0 * (x3 + h2 * a3) + 2.0 * (x3 + h2 * b3) + (x3 + dt * c3)),
        x1 + s * (x4 + 2.0 * (x4 + h2 * a4) + 2.0 * (x4 + h2 * b4) + (x4 + dt * c4)),
        x2 + s * (x5 + 2.0 * (x5 + h2 * a5) + 2.0 * (x5 + h2 * b5) + (x5 + dt * c5)),
        x3 + s * (a3 + 2.0 * b3 + 2.0 * c3 + d3),
        x4 + s * (a4 + 2.0 * b4 + 2.0 * c4 + d4),
        x5 + s * (a5 + 2.0 * b5 + 2.0 * c5 + d5),
        x6 + s * (a6 + 2.0 * b6 + 2.0 * c6 + d6),
        x7 + s * (a7 + 2.0 * b7 + 2.0 * c7 + d7),
        x8 + s * (a8 + 2.0 * b8 + 2.0 * c8 + d8),
        x9 + s * (a9 + 2.0 * b9 + 2.0 * c9 + d9),
        x10 + s * (a10 + 2.0 * b10 + 2.0 * c10 + d10),
        x11 + s * (a11 + 2.0 * b11 + 2.0 * c11 + d11),
    ]
