"""The Earth under the radars' line of sight: flat (the paper's local worlds) or the 4/3-Earth model.

An :class:`EarthModel` says how a radar's line of sight and range see the Earth's curvature and standard
atmospheric refraction (docs/geo.md, "Earth curvature in the line of sight"). It is two numbers:

* ``lowering`` (1/m): for the line of sight every height at ground (horizontal) distance d from the
  antenna, the terrain's along the ray and the target's, is lowered by ``lowering * d^2``; the refracted
  ray is then the straight segment. 0 on a flat Earth.
* ``radius`` (m): the radius of the level surface z = 0 for the slant range; ``inf``: the Euclidean
  distance in the local frame.

Two conventions of the world's heights have a 4/3-Earth model (:meth:`EarthModel.standard`):

* ``"level"``: z is the height above the curved Earth (analytic terrain, a DEM read in its own metres),
  the radar engineer's flattened profile. ``lowering = 1 / (2 k R_e)``
  (:func:`radarfly.world.geo.curvature_drop`: 5.9 m at 10 km) and the range is the chord between the two
  points over the sphere of radius R_e (:func:`radarfly.world.geo.slant_range` with k = 1): the true distance
  in space.
* ``"enu"``: z is the east-north-up coordinate of the tangent frame (a GeoTIFF reprojected onto the local
  frame, whose heights already fall by the tangent plane's drop): only refraction is left,
  ``lowering = -(1 - 1/k) / (2 R_e)`` (minus :func:`radarfly.world.geo.refraction_lift`: heights *raised* by
  1.96 m at 10 km), and the range is the Euclidean distance, which is true geometry there.

In both the range is the straight-line (chord) distance between antenna and point; the refracted path is
longer by ``L^3 / (96 R_e^2)``, 0.5 mm at 20 km, which is ignored.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np
from numpy.typing import ArrayLike

from radarfly.world.geo import (
    EARTH_RADIUS_M,
    STANDARD_REFRACTION_K,
    curvature_drop,
    refraction_lift,
    slant_range,
)


@dataclass(frozen=True)
class EarthModel:
    """How the line of sight and the range see the Earth: curvature and refraction, or a flat Earth."""

    lowering: float = 0.0
    """Line of sight: heights at ground distance d from the antenna are lowered by ``lowering * d^2``, 1/m."""
    radius: float = math.inf
    """Radius of the level surface z = 0 for the slant range, m; ``inf``: Euclidean range."""
    name: str = "flat"
    """``flat``, ``4/3-earth`` (heights above the curved Earth) or ``4/3-earth-enu`` (ENU heights)."""

    def __post_init__(self) -> None:
        if not (math.isfinite(self.lowering) and self.radius > 0.0):
            raise ValueError(f"EarthModel: lowering must be finite and radius > 0, got {self}")

    @classmethod
    def flat(cls) -> EarthModel:
        """A flat Earth without refraction: straight rays, Euclidean range (the paper's local worlds)."""
        return cls()

    @classmethod
    def standard(
        cls, heights: Literal["level", "enu"] = "level", k: float = STANDARD_REFRACTION_K
    ) -> EarthModel:
        """The 4/3-Earth model (``k``) for a world whose z is ``heights`` (module docstring)."""
        if heights == "level":
            return cls(float(curvature_drop(1.0, k)), EARTH_RADIUS_M, "4/3-earth")
        if heights == "enu":
            return cls(-float(refraction_lift(1.0, k)), math.inf, "4/3-earth-enu")
        raise ValueError(f"heights must be 'level' or 'enu', got {heights!r}")

    @property
    def is_flat(self) -> bool:
        """Whether this is the flat Earth (every query as without a model, bit for bit)."""
        return self.lowering == 0.0 and math.isinf(self.radius)

    def drop(self, dx: ArrayLike, dy: ArrayLike) -> np.ndarray:
        """How much the line of sight lowers a height at horizontal offsets (dx, dy) from the antenna, m."""
        dx, dy = np.asarray(dx, dtype=float), np.asarray(dy, dtype=float)
        return self.lowering * (dx * dx + dy * dy)

    def slant_range(
        self, dx: ArrayLike, dy: ArrayLike, z_antenna: ArrayLike, z_point: ArrayLike
    ) -> np.ndarray:
        """Range antenna -> point, m: the chord over the sphere of :attr:`radius`, or Euclidean.

        (dx, dy): the point's horizontal offset from the antenna; the z are the two heights. Euclidean
        exactly as ``sqrt(dx^2 + dy^2 + dz^2)`` when the radius is infinite.
        """
        dx, dy = np.asarray(dx, dtype=float), np.asarray(dy, dtype=float)
        za, zp = np.asarray(z_antenna, dtype=float), np.asarray(z_point, dtype=float)
        if math.isinf(self.radius):
            dz = zp - za
            return np.sqrt(dx * dx + dy * dy + dz * dz)
        return slant_range(np.hypot(dx, dy), za, zp, k=1.0, radius_m=self.radius)

    def key(self) -> bytes:
        """Bytes for a cache key: what changes a horizon table's contents (the lowering)."""
        return np.array([self.lowering], dtype=float).tobytes()


#: The flat Earth (the default everywhere).
FLAT = EarthModel()


def earth_model_for(scn: Any) -> EarthModel:
    """The Earth model of a scenario: ``[world] earth_curvature`` (default: on iff ``[geo]`` is present).

    On, the 4/3-Earth model in the heights' convention of the terrain: ``enu`` for a GeoTIFF reprojected
    onto the local frame (``terrain.resolution`` set), ``level`` otherwise.
    """
    flag = getattr(scn.world, "earth_curvature", None)
    if flag is None:
        flag = getattr(scn, "geo", None) is not None
    if not flag:
        return FLAT
    terrain = scn.terrain
    reprojected = getattr(terrain, "kind", None) == "dem" and getattr(terrain, "resolution", None) is not None
    return EarthModel.standard("enu" if reprojected else "level")


__all__ = ["FLAT", "EarthModel", "earth_model_for"]
