"""The vehicle's radar cross-section by aspect: a {front, side, top, bottom} table blended smoothly.

The aspect is the radar-to-vehicle unit vector ``d`` seen in the body frame (x forward, y left, z up; body
from Z-Y-X Euler angles, ``d_body = R^T d``, ``R = Rz(psi) Ry(theta) Rx(phi)`` body-to-inertial). With
``d = (dx, dy, dz)``,

    sigma(d) = front dx^2 + side dy^2 + (bottom if dz > 0 else top) dz^2,

``dz > 0`` meaning the radar is below the vehicle (in body axes), so it sees the bottom. The weights
``dx^2 + dy^2 + dz^2 = 1``, so sigma is a convex combination of the table: it returns the table's value on
each axis (front for +-x: the table has no "back"), stays within the table's range, is smooth away from the
plane dz = 0 and continuously differentiable across it (the dz^2 weight and its derivative vanish there).
See docs/detection.md for why this form and for the default's source.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike


@dataclass(frozen=True)
class AspectRCS:
    """RCS (m^2) seen from the front (+-x body), side (+-y), top (radar above) and bottom (radar below)."""

    front: float = 0.02
    side: float = 0.03
    top: float = 0.05
    bottom: float = 0.05

    def __post_init__(self) -> None:
        aspects = (("front", self.front), ("side", self.side), ("top", self.top), ("bottom", self.bottom))
        for name, value in aspects:
            if not (np.isfinite(value) and value > 0.0):
                raise ValueError(f"rcs.{name} must be a finite value > 0 (m^2), got {value!r}")

    @classmethod
    def from_mapping(cls, table: Mapping[str, float]) -> AspectRCS:
        """From ``{front, side, top, bottom}`` (missing keys take the defaults; unknown keys are an error)."""
        unknown = set(table) - {"front", "side", "top", "bottom"}
        if unknown:
            raise ValueError(f"rcs: unknown aspect(s) {sorted(unknown)}; use front, side, top, bottom")
        return cls(**{k: float(v) for k, v in table.items()})

    @property
    def mean(self) -> float:
        """Mean over directions uniform on the sphere: ``(front + side) / 3 + (top + bottom) / 6``.

        (E[dx^2] = E[dy^2] = 1/3 and E[dz^2; dz > 0] = 1/6.) The default ``rcs_reference`` of a radar.
        """
        return (self.front + self.side) / 3.0 + (self.top + self.bottom) / 6.0

    def of_body_direction(self, d_body: ArrayLike) -> np.ndarray:
        """RCS (m^2) for radar-to-vehicle directions ``(..., 3)`` in the body frame (normalised here).

        A zero vector (radar at the vehicle) has no aspect and gets :attr:`mean`.
        """
        d = np.asarray(d_body, dtype=float)
        n2 = np.sum(d * d, axis=-1)
        safe = np.where(n2 > 0.0, n2, 1.0)
        vertical = np.where(d[..., 2] > 0.0, self.bottom, self.top)
        sigma = (self.front * d[..., 0] ** 2 + self.side * d[..., 1] ** 2 + vertical * d[..., 2] ** 2) / safe
        return np.where(n2 > 0.0, sigma, self.mean)

    def seen_from(self, antenna: ArrayLike, position: ArrayLike, euler: ArrayLike) -> np.ndarray:
        """RCS (m^2) of a vehicle at ``position`` (..., 3), attitude ``euler``, seen from ``antenna``."""
        d = np.asarray(position, dtype=float) - np.asarray(antenna, dtype=float)
        return self.of_body_direction(to_body(d, euler))


#: The default table (m^2): the order of published X-band measurements of DJI Phantom-class quadrotors
#: (docs/detection.md); the ratios between aspects are a modelling choice, not a measurement.
DEFAULT_RCS = AspectRCS()


def to_body(vectors: ArrayLike, euler: ArrayLike) -> np.ndarray:
    """Inertial vectors ``(..., 3)`` in the body frame of Z-Y-X Euler angles ``(..., 3)`` (roll, pitch, yaw).

    ``R^T v`` for ``R = Rz(psi) Ry(theta) Rx(phi)``, applied as the three elementary inverse rotations in
    turn (yaw, then pitch, then roll), vectorised over broadcast leading axes. The scalar
    :func:`radarfly.vehicle.rotation_matrix` builds the full matrix; a test checks the two agree.
    """
    v = np.asarray(vectors, dtype=float)
    e = np.asarray(euler, dtype=float)
    phi, theta, psi = e[..., 0], e[..., 1], e[..., 2]
    x, y, z = v[..., 0], v[..., 1], v[..., 2]
    c, s = np.cos(psi), np.sin(psi)  # undo the yaw about z
    x, y = c * x + s * y, -s * x + c * y
    c, s = np.cos(theta), np.sin(theta)  # undo the pitch about y
    x, z = c * x - s * z, s * x + c * z
    c, s = np.cos(phi), np.sin(phi)  # undo the roll about x
    y, z = c * y + s * z, -s * y + c * z
    return np.stack(np.broadcast_arrays(x, y, z), axis=-1)


__all__ = ["DEFAULT_RCS", "AspectRCS", "to_body"]
