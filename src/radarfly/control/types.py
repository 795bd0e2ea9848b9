"""Data passed between the trajectory, the controllers and the simulator."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Protocol, runtime_checkable

import numpy as np

from radarfly.vehicle import QuadState


@dataclass(frozen=True)
class Reference:
    """A point of the reference trajectory at one instant."""

    pos: np.ndarray
    """Desired position, inertial frame, m."""
    vel: np.ndarray = field(default_factory=lambda: np.zeros(3))
    """Desired velocity, inertial frame, m/s."""
    acc: np.ndarray = field(default_factory=lambda: np.zeros(3))
    """Desired acceleration (feed-forward), inertial frame, m/s^2."""
    yaw: float = 0.0
    """Desired yaw psi, rad."""
    yaw_rate: float = 0.0
    """Desired yaw rate, rad/s."""

    @classmethod
    def hover(cls, pos: np.ndarray | list[float], yaw: float = 0.0) -> Reference:
        """Hold position ``pos`` with yaw ``yaw``."""
        return cls(np.asarray(pos, dtype=float), np.zeros(3), np.zeros(3), float(yaw), 0.0)


@dataclass
class Command:
    """What a controller asks of the vehicle at one step."""

    thrust: float
    """Collective thrust U1 wanted, before motor saturation, N."""
    moments: np.ndarray
    """Body moments (U2, U3, U4) wanted, before motor saturation, N m."""
    motor_speeds: np.ndarray
    """Motor speeds (w1..w4) after mixing and clamping to [omega_min, omega_max], rad/s."""
    info: dict[str, Any] = field(default_factory=dict)
    """Diagnostics for the log (attitude references, desired acceleration, CBF slack, QP status...)."""


@runtime_checkable
class Controller(Protocol):
    """What the simulator needs of a controller; register new ones with ``register_controller``."""

    dt: float
    """Period at which :meth:`step` must be called (the inner-loop period), s."""

    def reset(self) -> None:
        """Forget all internal state (integrators, adaptive gains, previous inputs)."""

    def step(self, t: float, state: QuadState, ref: Reference) -> Command:
        """One control step at time ``t`` (s) from the measured ``state`` towards ``ref``."""
        ...
