"""The part of a radar's coverage sphere that the radar actually sees, sampled for 3-D drawings.

Both 3-D views (the matplotlib Figure 5 and the plotly scene of ``report.html``) draw each radar's coverage
as the shell of radius R around its antenna, keeping only the points that are inside the world's bounds,
above the terrain and in the radar's line of sight: the terrain-masked parts of a sphere are left out, so a
viewer sees the shadows the plan may use.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from radarfly.world import Radar, World


@dataclass(frozen=True)
class CoverageShell:
    """A radar's coverage sphere on an (elevation, azimuth) grid.

    Attributes
    ----------
    name
        The radar's name.
    points
        (n_el, n_az, 3) points of the sphere of radius ``coverage_radius`` around the antenna, m.
    visible
        (n_el, n_az) bool: in bounds, above the terrain and in the radar's line of sight.
    """

    name: str
    points: np.ndarray
    visible: np.ndarray

    def quad_visible(self) -> np.ndarray:
        """Return (n_el - 1, n_az) bool: the quad ``[i, j]``-``[i + 1, j + 1]`` (azimuth wraps) is visible."""
        v = self.visible
        nxt = np.roll(v, -1, axis=1)
        return v[:-1] & nxt[:-1] & v[1:] & nxt[1:]


def coverage_shell(world: World, radar: Radar, n_az: int = 48, n_el: int = 24) -> CoverageShell:
    """Sample ``radar``'s coverage sphere and mark the points it sees (elevation -45 deg to the zenith)."""
    ax, ay, az = (float(c) for c in radar.antenna)
    r = float(radar.coverage_radius)
    azimuth = np.linspace(0.0, 2.0 * math.pi, n_az, endpoint=False)
    elevation = np.linspace(-0.25 * math.pi, 0.5 * math.pi, n_el)
    ga, ge = np.meshgrid(azimuth, elevation)
    pts = np.stack(
        [ax + r * np.cos(ge) * np.cos(ga), ay + r * np.cos(ge) * np.sin(ga), az + r * np.sin(ge)], axis=-1
    )
    flat = pts.reshape(-1, 3)
    b = np.asarray(world.bounds, float)
    inside = np.all((flat >= b[:, 0]) & (flat <= b[:, 1]), axis=1)
    above = flat[:, 2] >= world.terrain.height(flat[:, 0], flat[:, 1])
    seen = radar.visible(flat) if world.terrain_masking else np.ones(len(flat), bool)
    keep = (inside & above & seen).reshape(n_el, n_az)
    return CoverageShell(str(radar.name), pts, keep)


__all__ = ["CoverageShell", "coverage_shell"]
