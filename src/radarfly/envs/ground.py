"""The terrain under an environment step's points: a scenario's hills as one compiled loop.

Each step evaluates the terrain at a few dozen points (under the new samples, under the vehicle and at the
observation's grid). For ``kind = "hills"`` :func:`hills_height` runs :meth:`Terrain.height`'s operations
on the hills (base, then each hill's ``h exp(-((x - x0)^2 + (y - y0)^2) / (2 s^2))`` added in order) in
one compiled call where numba is installed; :func:`ground_of` checks it against the world's terrain at
the mission's start and goal and returns None (use ``Terrain.height``) otherwise or for other terrains.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from radarfly.runtime.jit import AVAILABLE, jit

#: The heights at points (n, 2) of the step, m.
Ground = Callable[[np.ndarray], np.ndarray]


def _hills_height(xy: np.ndarray, hills: np.ndarray, base: float, out: np.ndarray) -> None:
    """Heights (n,) at ``xy`` (n, 2) of ``base`` + the hills ``(x0, y0, height, sigma)`` (K, 4), in place."""
    for i in range(xy.shape[0]):
        out[i] = base
    for k in range(hills.shape[0]):
        x0, y0, h, s = hills[k, 0], hills[k, 1], hills[k, 2], hills[k, 3]
        two_s2 = 2.0 * s * s
        for i in range(xy.shape[0]):
            dx = xy[i, 0] - x0
            dy = xy[i, 1] - y0
            t = (dx * dx + dy * dy) / two_s2
            out[i] += math.exp(-t) * h


hills_height = jit(_hills_height)


def _hills_height_step(
    samples: np.ndarray, under: np.ndarray, pos: np.ndarray, hills: np.ndarray, base: float, out: np.ndarray
) -> None:
    """:func:`hills_height` under ``samples`` (m, 3), then at ``pos[:2] + under`` (n, 2), into ``out``."""
    m = samples.shape[0]
    xy = np.empty((m + under.shape[0], 2))
    for i in range(m):
        xy[i, 0] = samples[i, 0]
        xy[i, 1] = samples[i, 1]
    for i in range(under.shape[0]):
        xy[m + i, 0] = under[i, 0] + pos[0]
        xy[m + i, 1] = under[i, 1] + pos[1]
    hills_height(xy, hills, base, out)


hills_height_step = jit(_hills_height_step)


class HillsGround:
    """The compiled heights of a hills terrain (:func:`ground_of`): called on points (n, 2), m."""

    def __init__(self, hills: np.ndarray, base: float) -> None:
        self.hills = np.ascontiguousarray(hills, dtype=float)
        """The hills ``(x0, y0, height, sigma)`` (K, 4), m."""
        self.base = float(base)
        """The base elevation, m."""

    def __call__(self, xy: np.ndarray) -> np.ndarray:
        """The heights (n,) at the points ``xy`` (n, 2), m."""
        out = np.empty(len(xy))
        hills_height(np.ascontiguousarray(xy, dtype=float), self.hills, self.base, out)
        return out

    def at_step(self, samples: np.ndarray, under: np.ndarray, pos: np.ndarray) -> np.ndarray:
        """The heights under ``samples`` (m, 3), then at ``pos[:2] + under`` (n, 2): one compiled call.

        The same values as calling on those points stacked (the environment's ``ground_points``).
        """
        out = np.empty(len(samples) + len(under))
        hills_height_step(
            np.ascontiguousarray(samples, dtype=float), np.ascontiguousarray(under, dtype=float),
            np.ascontiguousarray(pos, dtype=float), self.hills, self.base, out,
        )  # fmt: skip
        return out


def ground_of(terrain_config: object, terrain: object, probe: np.ndarray) -> HillsGround | None:
    """The compiled heights of a hills terrain, or None (not hills, no numba, or not the world's terrain).

    ``terrain_config`` is the scenario's ``[terrain]`` (``kind``, ``elevation``, ``hills``), ``terrain``
    the world's :class:`~radarfly.world.terrain.Terrain`, ``probe`` (n, 2) points where both must agree to
    the last bit.
    """
    from radarfly.scenario.model import TerrainConfig
    from radarfly.world.terrain import Terrain

    if not AVAILABLE or not isinstance(terrain_config, TerrainConfig) or not isinstance(terrain, Terrain):
        return None
    if terrain_config.kind != "hills" or not terrain_config.hills:
        return None
    hills = np.array([(h.x, h.y, h.height, h.sigma) for h in terrain_config.hills], dtype=float)
    base = float(terrain_config.elevation)

    height = HillsGround(hills, base)
    pts = np.ascontiguousarray(probe, dtype=float).reshape(-1, 2)
    expect = np.asarray(terrain.height(pts[:, 0], pts[:, 1]), dtype=float)
    return height if height(pts).tobytes() == expect.tobytes() else None


__all__ = ["Ground", "HillsGround", "ground_of", "hills_height", "hills_height_step"]
