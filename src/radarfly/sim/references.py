"""Built-in reference trajectories: ``helix``, ``figure8``, ``step``, ``hover``, ``steps``, ``climb``.

Each has ``duration`` (s), ``sample(t) -> Reference`` (position, velocity, acceleration feed-forward, yaw and
yaw rate, inertial frame, z up) and ``initial_state(params) -> QuadState``: the vehicle on the reference at
t = 0 with its velocity and the trimmed attitude and body rates that produce the reference acceleration and
yaw rate, so a flight starts without a transient ("starting on the trajectory"). After ``duration`` the
reference holds its final point.

They mirror the teaching example's test trajectories (helices, yaw along the velocity); the planner's
``radarfly.Trajectory`` has the same ``duration`` / ``sample`` interface. The agile set of the experiments
(:mod:`radarfly.experiments.agile`) adds a fast figure-eight (:meth:`Figure8.for_speed`), a sequence of
10 m position steps (:class:`Steps`) and a vertical climb at the motors' limit (:meth:`Climb.at_motor_limit`).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Literal

import numpy as np

from radarfly.errors import ScenarioError
from radarfly.interfaces import Reference
from radarfly.vehicle import QuadState, VehicleParams

if TYPE_CHECKING:
    from radarfly.interfaces import Samples, TrajectoryLike

YawMode = Literal["velocity", "fixed"]


def trimmed_state(ref: Reference, params: VehicleParams) -> QuadState:
    """Return the state on ``ref`` trimmed so its thrust gives ``ref.acc`` and its rates ``ref.yaw_rate``.

    Attitude from the same inversion as the controllers (``v = ref.acc``); body rates from the Euler rates
    ``(0, 0, yaw_rate)``: ``p = -psi' sin theta``, ``q = psi' sin phi cos theta``,
    ``r = psi' cos phi cos theta``.
    """
    a1, a2, a3 = (float(x) for x in ref.acc)
    lift = a3 + params.g
    if lift <= 0.0:
        raise ValueError(f"reference acceleration {ref.acc.tolist()} needs less than zero thrust")
    a, b = a1 / lift, a2 / lift
    yaw = float(ref.yaw)
    cp, sp = math.cos(yaw), math.sin(yaw)
    theta = math.atan(a * cp + b * sp)
    phi = math.atan(math.cos(theta) * (a * sp - b * cp))
    w = float(ref.yaw_rate)
    omega = [-w * math.sin(theta), w * math.sin(phi) * math.cos(theta), w * math.cos(phi) * math.cos(theta)]
    return QuadState(
        pos=np.array(ref.pos, float),
        vel=np.array(ref.vel, float),
        euler=np.array([phi, theta, yaw]),
        omega=np.array(omega),
    )


def _yaw_from_velocity(vx: float, vy: float, ax: float, ay: float) -> tuple[float, float]:
    """(atan2(vy, vx), its rate) - the teaching example's yaw reference."""
    yaw = math.atan2(vy, vx)
    sq = vx * vx + vy * vy
    rate = (vx * ay - vy * ax) / sq if sq > 1e-12 else 0.0
    return yaw, rate


class _Unwrapped:
    """Keeps a yaw sequence continuous (no 2 pi jumps) across successive samples."""

    def __init__(self) -> None:
        self._last: float | None = None

    def __call__(self, yaw: float) -> float:
        if self._last is not None:
            yaw = self._last + (yaw - self._last + math.pi) % (2.0 * math.pi) - math.pi
        self._last = yaw
        return yaw


@dataclass
class Helix:
    """Circle of ``radius`` flown counter-clockwise at horizontal ``speed`` climbing at ``climb_rate``.

    ``x = cx + r cos(w t + phase)``, ``y = cy + r sin(w t + phase)``, ``z = cz + climb_rate t``,
    ``w = speed / r``.
    Yaw along the horizontal velocity (``yaw="velocity"``, unwrapped) or the constant ``yaw_fixed``.
    """

    radius: float = 5.0
    """Radius, m."""
    speed: float = 3.0
    """Horizontal speed along the circle, m/s."""
    climb_rate: float = 0.2
    """Vertical speed, m/s."""
    centre: tuple[float, float, float] = (0.0, 0.0, 10.0)
    """Centre of the first turn (z: height at t = 0), m."""
    duration: float = 30.0
    """Length, s."""
    phase: float = 0.0
    """Angle of the start point on the circle, rad."""
    yaw: YawMode = "velocity"
    """Yaw reference mode."""
    yaw_fixed: float = 0.0
    """Yaw when ``yaw="fixed"``, rad."""

    def __post_init__(self) -> None:
        _positive(self.radius, "radius")
        _positive(self.speed, "speed")
        _positive(self.duration, "duration")
        _finite(self.climb_rate, "climb_rate")

    def sample(self, t: float) -> Reference:
        """Return the reference at ``t`` s (held after ``duration``)."""
        t = min(max(float(t), 0.0), self.duration)
        r, w = self.radius, self.speed / self.radius
        ang = w * t + self.phase
        c, s = math.cos(ang), math.sin(ang)
        cx, cy, cz = self.centre
        moving = float(t) < self.duration
        pos = np.array([cx + r * c, cy + r * s, cz + self.climb_rate * t])
        if not moving:
            vel, acc = np.zeros(3), np.zeros(3)
        else:
            vel = np.array([-r * w * s, r * w * c, self.climb_rate])
            acc = np.array([-r * w * w * c, -r * w * w * s, 0.0])
        if self.yaw == "velocity":
            yaw = ang + 0.5 * math.pi  # atan2 of the CCW tangent, already continuous
            rate = w if moving else 0.0
        else:
            yaw, rate = self.yaw_fixed, 0.0
        return Reference(pos, vel, acc, yaw, rate)

    def sample_many(self, ts: np.ndarray) -> Samples:
        """:meth:`sample` at each time of ``ts`` (s): positions, velocities, accelerations (n, 3), yaw, rate.

        The same expressions per time, in floats (equal to :meth:`sample` bitwise, tested), stacked once.
        """
        r, w, phase, climb, end = (
            self.radius,
            self.speed / self.radius,
            self.phase,
            self.climb_rate,
            self.duration,
        )
        cx, cy, cz = self.centre
        fixed = self.yaw != "velocity"
        half_pi = 0.5 * math.pi
        rows: list[tuple[float, ...]] = []
        for t_raw in np.asarray(ts, dtype=float).reshape(-1).tolist():
            t = min(max(t_raw, 0.0), end)
            ang = w * t + phase
            c, s = math.cos(ang), math.sin(ang)
            moving = t < end
            yaw, rate = (self.yaw_fixed, 0.0) if fixed else (ang + half_pi, w if moving else 0.0)
            if moving:
                rows.append((cx + r * c, cy + r * s, cz + climb * t, -r * w * s, r * w * c, climb,
                             -r * w * w * c, -r * w * w * s, 0.0, yaw, rate))  # fmt: skip
            else:
                rows.append((cx + r * c, cy + r * s, cz + climb * t, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, yaw, rate))
        data = np.array(rows, dtype=float).reshape(-1, 11)
        pos, vel, acc, yaw_col, rate_col = (
            data[:, a:b].copy() for a, b in ((0, 3), (3, 6), (6, 9), (9, 10), (10, 11))
        )
        return pos, vel, acc, yaw_col.reshape(-1), rate_col.reshape(-1)

    def initial_state(self, params: VehicleParams) -> QuadState:
        """On the helix at t = 0 with its velocity, trimmed attitude and yaw rate."""
        return trimmed_state(self.sample(0.0), params)


@dataclass
class Figure8:
    """Lemniscate of Gerono in a horizontal plane.

    ``x = a sin(w t)``, ``y = (a/2) sin(2 w t)``, ``w = 2 pi / period``.
    """

    size: float = 5.0
    """Half-width a, m."""
    period: float = 12.0
    """Time of one full figure eight, s."""
    centre: tuple[float, float, float] = (0.0, 0.0, 10.0)
    """Centre, m."""
    duration: float = 24.0
    """Length, s."""
    yaw: YawMode = "fixed"
    """Yaw reference mode (velocity: along the horizontal velocity)."""
    yaw_fixed: float = 0.0
    """Yaw when ``yaw="fixed"``, rad."""

    @classmethod
    def for_speed(cls, speed: float, size: float, **kwargs: Any) -> Figure8:
        """The figure-eight of half-width ``size`` (m) flown at the RMS speed ``speed`` (m/s).

        ``|v|^2 = a^2 w^2 (cos^2 wt + cos^2 2wt)`` averages ``a^2 w^2`` over a period, so ``w = speed / a``
        (``period = 2 pi / w``); the speed ranges over ``[sqrt(7/16), sqrt(2)] x speed`` (the minimum at
        ``cos^2 wt = 3/8``, the maximum at the crossing).
        """
        _positive(speed, "speed")
        _positive(size, "size")
        w = speed / size
        return cls(size=size, period=2.0 * math.pi / w, **kwargs)

    def __post_init__(self) -> None:
        _positive(self.size, "size")
        _positive(self.period, "period")
        _positive(self.duration, "duration")
        self._unwrap = _Unwrapped()

    def sample(self, t: float) -> Reference:
        """Return the reference at ``t`` s (held after ``duration``)."""
        t = min(max(float(t), 0.0), self.duration)
        a, w = self.size, 2.0 * math.pi / self.period
        cx, cy, cz = self.centre
        s1, c1, s2, c2 = math.sin(w * t), math.cos(w * t), math.sin(2 * w * t), math.cos(2 * w * t)
        pos = np.array([cx + a * s1, cy + 0.5 * a * s2, cz])
        if t >= self.duration:
            vel, acc = np.zeros(3), np.zeros(3)
        else:
            vel = np.array([a * w * c1, a * w * c2, 0.0])
            acc = np.array([-a * w * w * s1, -2.0 * a * w * w * s2, 0.0])
        if self.yaw == "velocity":
            yaw, rate = _yaw_from_velocity(vel[0], vel[1], acc[0], acc[1])
            yaw = self._unwrap(yaw)
        else:
            yaw, rate = self.yaw_fixed, 0.0
        return Reference(pos, vel, acc, yaw, rate)

    def initial_state(self, params: VehicleParams) -> QuadState:
        """On the curve at t = 0 with its velocity and trimmed attitude."""
        state = trimmed_state(self.sample(0.0), params)
        self._unwrap = _Unwrapped()
        return state


@dataclass
class Step:
    """Hover at ``start``, then at ``t_step`` a step of ``step`` in the position reference.

    Velocity and acceleration references stay zero: a setpoint change, as in a step-response test.
    """

    start: tuple[float, float, float] = (0.0, 0.0, 10.0)
    """Initial hover point, m."""
    step: tuple[float, float, float] = (1.0, 1.0, 1.0)
    """Step of the position reference, m."""
    t_step: float = 1.0
    """Time of the step, s."""
    duration: float = 10.0
    """Length, s."""
    yaw: float = 0.0
    """Yaw reference, rad."""

    def __post_init__(self) -> None:
        _positive(self.duration, "duration")

    def sample(self, t: float) -> Reference:
        """Return the reference at ``t`` s."""
        p = np.array(self.start, float)
        if t >= self.t_step:
            p = p + np.array(self.step, float)
        return Reference.hover(p, self.yaw)

    def initial_state(self, params: VehicleParams) -> QuadState:
        """Hovering at ``start``."""
        return QuadState(pos=np.array(self.start, float), euler=np.array([0.0, 0.0, self.yaw]))


@dataclass
class Hover:
    """Hold ``pos`` with yaw ``yaw`` for ``duration`` s."""

    pos: tuple[float, float, float] = (0.0, 0.0, 10.0)
    """Hover point, m."""
    duration: float = 10.0
    """Length, s."""
    yaw: float = 0.0
    """Yaw, rad."""

    def __post_init__(self) -> None:
        _positive(self.duration, "duration")

    def sample(self, t: float) -> Reference:
        """Return the reference at ``t`` s."""
        return Reference.hover(np.array(self.pos, float), self.yaw)

    def initial_state(self, params: VehicleParams) -> QuadState:
        """Hovering at ``pos``."""
        return QuadState(pos=np.array(self.pos, float), euler=np.array([0.0, 0.0, self.yaw]))


@dataclass
class Steps:
    """Hover at ``start``; every ``hold`` s the position reference jumps by the next of ``steps``.

    The reference is ``start + sum(steps[:j])`` on ``[j hold, (j + 1) hold)``, ``j = 0 .. len(steps)``;
    velocity and acceleration references stay zero (setpoint changes). ``duration`` None:
    ``(len(steps) + 1) hold``.
    """

    start: tuple[float, float, float] = (0.0, 0.0, 10.0)
    """Initial hover point, m."""
    steps: tuple[tuple[float, float, float], ...] = (
        (10.0, 0.0, 0.0),
        (0.0, 10.0, 0.0),
        (-10.0, 0.0, 0.0),
        (0.0, -10.0, 0.0),
    )
    """The jumps, m, in order."""
    hold: float = 5.0
    """Time between jumps, s (the first at ``hold``)."""
    duration: float | None = None
    """Length, s."""
    yaw: float = 0.0
    """Yaw reference, rad."""

    def __post_init__(self) -> None:
        _positive(self.hold, "hold")
        self.steps = tuple(tuple(float(c) for c in st) for st in self.steps)  # type: ignore[misc]
        if self.duration is None:
            self.duration = (len(self.steps) + 1) * self.hold
        _positive(self.duration, "duration")
        self._points = np.cumsum(np.vstack([np.array(self.start, float), *self.steps]), axis=0)

    def sample(self, t: float) -> Reference:
        """Return the reference at ``t`` s."""
        j = min(max(int(math.floor(float(t) / self.hold)), 0), len(self.steps))
        return Reference.hover(self._points[j].copy(), self.yaw)

    def initial_state(self, params: VehicleParams) -> QuadState:
        """Hovering at ``start``."""
        return QuadState(pos=np.array(self.start, float), euler=np.array([0.0, 0.0, self.yaw]))


@dataclass
class Climb:
    """A vertical climb from hover: accelerate, coast, brake, hover (a trapezoidal speed profile).

    ``z'' = accel_up`` until the speed is ``speed`` (``t1 = speed / accel_up``), then ``z' = speed`` for
    ``coast_s``, then ``z'' = -accel_down`` to rest (``t3 = speed / accel_down``); the height gained is
    ``speed^2 / (2 accel_up) + speed coast_s + speed^2 / (2 accel_down)``. The position, velocity and
    acceleration references are exact (the acceleration is the feed-forward).
    """

    start: tuple[float, float, float] = (0.0, 0.0, 10.0)
    """Initial hover point, m."""
    accel_up: float = 10.0
    """Upward acceleration of the first phase, m/s^2."""
    accel_down: float = 5.0
    """Deceleration of the braking phase, m/s^2 (at most g: below it the thrust would be negative)."""
    speed: float = 8.0
    """Climb speed, m/s."""
    coast_s: float = 1.0
    """Time at ``speed``, s."""
    t_start: float = 1.0
    """Hover before the climb, s."""
    duration: float = 8.0
    """Length, s."""
    yaw: float = 0.0
    """Yaw reference, rad."""

    def __post_init__(self) -> None:
        for name, v in (
            ("accel_up", self.accel_up),
            ("accel_down", self.accel_down),
            ("speed", self.speed),
            ("duration", self.duration),
        ):
            _positive(v, name)
        for name, v in (("coast_s", self.coast_s), ("t_start", self.t_start)):
            _finite(v, name)

    @classmethod
    def at_motor_limit(cls, params: VehicleParams, share: float = 0.95, **kwargs: Any) -> Climb:
        """The climb whose accelerations are ``share`` of what the motors can give.

        Up: ``share (4 ct omega_max^2 / m - g)`` (all rotors at full speed); braking:
        ``share (g - 4 ct omega_min^2 / m)`` (all rotors at their slowest).
        """
        up = 4.0 * params.ct * params.omega_max**2 / params.mass - params.g
        down = params.g - 4.0 * params.ct * params.omega_min**2 / params.mass
        return cls(accel_up=share * up, accel_down=share * down, **kwargs)

    @property
    def phases(self) -> tuple[float, float, float, float]:
        """Start times of the acceleration, coast, braking and final hover, s."""
        t1 = self.t_start + self.speed / self.accel_up
        t2 = t1 + self.coast_s
        return self.t_start, t1, t2, t2 + self.speed / self.accel_down

    def sample(self, t: float) -> Reference:
        """Return the reference at ``t`` s."""
        t = float(t)
        t0, t1, t2, t3 = self.phases
        v, au, ad = self.speed, self.accel_up, self.accel_down
        if t < t0:
            z, vz, az = 0.0, 0.0, 0.0
        elif t < t1:
            tau = t - t0
            z, vz, az = 0.5 * au * tau * tau, au * tau, au
        elif t < t2:
            z, vz, az = v * v / (2.0 * au) + v * (t - t1), v, 0.0
        elif t < t3:
            tau = t - t2
            z = v * v / (2.0 * au) + v * self.coast_s + v * tau - 0.5 * ad * tau * tau
            vz, az = v - ad * tau, -ad
        else:
            z, vz, az = v * v / (2.0 * au) + v * self.coast_s + v * v / (2.0 * ad), 0.0, 0.0
        x0, y0, z0 = self.start
        pos = np.array([x0, y0, z0 + z])
        return Reference(pos, np.array([0.0, 0.0, vz]), np.array([0.0, 0.0, az]), self.yaw, 0.0)

    def initial_state(self, params: VehicleParams) -> QuadState:
        """Hovering at ``start``."""
        return QuadState(pos=np.array(self.start, float), euler=np.array([0.0, 0.0, self.yaw]))


BUILTIN: dict[str, Callable[..., Any]] = {
    "helix": Helix,
    "figure8": Figure8,
    "step": Step,
    "hover": Hover,
    "steps": Steps,
    "climb": Climb,
}


def builtin_reference(name: str, duration: float | None = None, **kwargs: Any) -> TrajectoryLike:
    """Build a built-in reference by name (``helix``, ``figure8``, ``step``, ``hover``, ``steps``, ``climb``).

    ``duration`` None keeps the reference's default length.
    """
    if name not in BUILTIN:
        raise ScenarioError(
            "trajectory", f"unknown built-in reference {name!r}; expected one of {sorted(BUILTIN)}"
        )
    if duration is not None:
        kwargs["duration"] = duration
    try:
        return BUILTIN[name](**kwargs)
    except ValueError as exc:
        raise ScenarioError("trajectory", str(exc)) from None


def _positive(v: float, name: str) -> None:
    if not (isinstance(v, int | float) and math.isfinite(v) and v > 0.0):
        raise ValueError(f"{name} must be a finite number > 0, got {v!r}")


def _finite(v: float, name: str) -> None:
    if not (isinstance(v, int | float) and math.isfinite(v)):
        raise ValueError(f"{name} must be finite, got {v!r}")
