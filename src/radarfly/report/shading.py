"""Hillshaded terrain for the top views: matplotlib's ``LightSource`` on the terrain's height samples.

The one hillshade of the project: the plan, mission, CBF-benchmark and top-view figures all call
:func:`hillshade`.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
from matplotlib.colors import LightSource
from numpy.typing import ArrayLike

if TYPE_CHECKING:
    from radarfly.world import Terrain


def hillshade(
    terrain: Terrain,
    bounds: ArrayLike,
    shape: tuple[int, int] = (256, 256),
    *,
    azimuth_deg: float = 315.0,
    altitude_deg: float = 45.0,
    vert_exag: float = 1.0,
) -> np.ndarray:
    """Shading in [0, 1] of ``terrain`` on the grid of ``terrain.sample(bounds, shape)``, row 0 at ymin.

    For ``imshow(shade, origin="lower", extent=(xmin, xmax, ymin, ymax))``.

    Parameters
    ----------
    terrain
        A :class:`radarfly.world.Terrain` (anything with ``sample(bounds, shape) -> (X, Y, H)``).
    bounds
        ``[[xmin, xmax], [ymin, ymax], ...]``, m (extra rows ignored).
    shape
        Output (ny, nx), each >= 2.
    azimuth_deg
        Direction the light comes from, degrees clockwise from north (315: north-west, the cartographic
        convention).
    altitude_deg
        Light elevation above the horizon, degrees.
    vert_exag
        Factor on the heights (exaggerates relief).

    Notes
    -----
    ``LightSource.hillshade`` computes the Lambertian ``n . l`` from the heights' finite differences and, when
    the image is not uniform, stretches it to the full [0, 1] range (a contrast stretch; level ground or a
    single plane keeps its absolute value).
    """
    gx, gy, h = terrain.sample(bounds, shape)
    dx, dy = float(gx[0, 1] - gx[0, 0]), float(gy[1, 0] - gy[0, 0])
    light = LightSource(azdeg=azimuth_deg, altdeg=altitude_deg)
    # LightSource expects row 0 at the top (north); the grid has row 0 at ymin, so flip around the call.
    return light.hillshade(h[::-1], vert_exag=vert_exag, dx=dx, dy=dy)[::-1]
