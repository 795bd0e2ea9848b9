"""The state of the quadrotor and the disturbances acting on it: plain data, re-exported by radarfly.vehicle.

Kept apart from the plant so that :mod:`radarfly.vehicle` (parameters, mixer, model, integrators) stays one
readable module under the size limit; ``from radarfly.vehicle.plant import QuadState`` keeps working.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass
class QuadState:
    """Full state of the quadrotor."""

    pos: np.ndarray = field(default_factory=lambda: np.zeros(3))
    """Position of the centre of mass, inertial frame (z up), m."""
    vel: np.ndarray = field(default_factory=lambda: np.zeros(3))
    """Velocity, inertial frame, m/s."""
    euler: np.ndarray = field(default_factory=lambda: np.zeros(3))
    """(roll phi, pitch theta, yaw psi), Z-Y-X convention, rad."""
    omega: np.ndarray = field(default_factory=lambda: np.zeros(3))
    """Body rates (p, q, r), body frame, rad/s."""
    motor_speeds: np.ndarray | None = None
    """Actual rotor speeds (w1..w4), rad/s; only tracked when the plant has motor lag (else None)."""

    def __post_init__(self) -> None:
        for name in ("pos", "vel", "euler", "omega"):
            arr = np.asarray(getattr(self, name), dtype=float).reshape(-1)
            if arr.shape != (3,):
                raise ValueError(f"QuadState.{name} must have 3 components, got shape {arr.shape}")
            setattr(self, name, arr)
        if self.motor_speeds is not None:
            self.motor_speeds = np.asarray(self.motor_speeds, dtype=float).reshape(4)

    def as_vector(self) -> np.ndarray:
        """[pos, vel, euler, omega] as one (12,) array."""
        return np.concatenate([self.pos, self.vel, self.euler, self.omega])

    @classmethod
    def from_vector(cls, x: np.ndarray, motor_speeds: np.ndarray | None = None) -> QuadState:
        """Inverse of :meth:`as_vector`."""
        arr = np.array(x, dtype=float)  # a copy: the state does not alias x
        if arr.shape != (12,):
            raise ValueError(f"QuadState.from_vector needs 12 components, got shape {arr.shape}")
        state = cls.__new__(cls)  # the fields are valid by construction: skip __post_init__ (per step)
        state.pos, state.vel, state.euler, state.omega = arr[0:3], arr[3:6], arr[6:9], arr[9:12]
        state.motor_speeds = (
            None if motor_speeds is None else np.asarray(motor_speeds, dtype=float).reshape(4)
        )
        return state

    def copy(self) -> QuadState:
        """Deep copy."""
        ms = None if self.motor_speeds is None else self.motor_speeds.copy()
        return QuadState(self.pos.copy(), self.vel.copy(), self.euler.copy(), self.omega.copy(), ms)


@dataclass(frozen=True)
class ExternalInput:
    """Disturbances acting on the plant during one step (held constant over it)."""

    force: tuple[float, float, float] = (0.0, 0.0, 0.0)
    """External force, inertial frame, N."""
    wind: tuple[float, float, float] = (0.0, 0.0, 0.0)
    """Wind velocity, inertial frame, m/s."""
    drag: tuple[float, float, float] = (0.0, 0.0, 0.0)
    """Linear drag coefficients on the air-relative velocity, inertial axes, N s/m."""
