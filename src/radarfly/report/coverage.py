"""The part of a radar's coverage sphere that the radar actually sees, sampled for 3-D drawings.

Both 3-D views (the matplotlib Figure 5 and the plotly scene of ``report.html``) draw each radar's coverage
as the shell of radius R around its antenna, keeping only the points that are inside the world's bounds,
above the terrain and in the radar's line of sight: the terrain-masked parts of a sphere are left out, so a
viewer sees the shadows the plan may use.
"""

from __future__ import annotations

import math
import weakref
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    from radarfly.world import Radar, World
    from radarfly.world.horizon import HorizonTable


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


#: Codes of :func:`coverage_slice`'s cells.
CLEAR, MASKED, VISIBLE, UNDERGROUND = 0, 1, 2, 3


def coverage_slice(world: World, points: np.ndarray, t: float | None = None) -> np.ndarray:
    """Classify points (..., 3) against the radars' coverage: the visible slice of the coverage spheres.

    Each point gets one code: :data:`VISIBLE` (inside some radar's coverage sphere and in its line of
    sight: ``world.detected``), :data:`MASKED` (inside a sphere, above the terrain, hidden from every radar
    whose sphere holds it), :data:`UNDERGROUND` (at or below the terrain) or :data:`CLEAR`. On a grid of one
    altitude this is the horizontal slice of the spheres at that height less what the terrain masks (not
    a circle of the range). ``t`` (s): the radars on at ``t``, where they stand then (None: at 0).

    The line of sight is the world's own (its horizon tables, ``world.detected``); the spheres are
    ``radar.distance <= coverage_radius``, tested only in each still radar's bounding box.
    """
    p = np.asarray(points, dtype=float)
    flat = p.reshape(-1, 3)
    n = len(flat)
    above = flat[:, 2] > world.terrain.height(flat[:, 0], flat[:, 1])
    if world.has_timed_radars:
        margins = np.asarray(world.radar_margin(flat, t), float)
        inside = np.any(margins <= 0.0, axis=-1) if margins.shape[-1] else np.zeros(n, bool)
    else:
        inside = np.zeros(n, bool)
        for radar in world.radars:
            a, r = np.asarray(radar.antenna, float), float(radar.coverage_radius)
            box = np.flatnonzero(np.all(np.abs(flat - a) <= r, axis=1) & ~inside)
            if box.size:
                inside[box] = radar.distance(flat[box]) <= r
    code = np.full(n, CLEAR, dtype=np.uint8)
    code[~above] = UNDERGROUND
    test = np.flatnonzero(inside & above)
    if test.size:
        seen = np.asarray(world.detected(flat[test]) if t is None else world.detected(flat[test], t), bool)
        code[test] = np.where(seen, VISIBLE, MASKED)
    return code.reshape(p.shape[:-1])


_WINDOWS: weakref.WeakKeyDictionary[Any, dict[tuple[float, ...], list[Any]]] = weakref.WeakKeyDictionary()


def _windows(world: World, x: np.ndarray, y: np.ndarray) -> list[Any]:
    """Per still radar: its window of the grid, the window's x and y, the radar, and its line of sight.

    The line of sight is the masking ray's height over the window (the horizon table's
    ``mask_height``, which does not depend on the altitude: computed once per world and grid) on a flat
    Earth, the horizon table itself with the Earth's curvature, None without terrain masking.
    """
    key = (len(x), float(x[0]), float(x[-1]), len(y), float(y[0]), float(y[-1]))
    per_world = _WINDOWS.setdefault(world, {})
    if key in per_world:
        return per_world[key]
    out = []
    masking = world.terrain_masking
    for radar in world.radars:
        a, r = np.asarray(radar.antenna, float), float(radar.coverage_radius)
        i0, i1 = np.searchsorted(x, a[0] - r), np.searchsorted(x, a[0] + r, side="right")
        j0, j1 = np.searchsorted(y, a[1] - r), np.searchsorted(y, a[1] + r, side="right")
        if i0 >= i1 or j0 >= j1:
            continue
        gx, gy = np.meshgrid(x[i0:i1], y[j0:j1])
        table = radar.horizon
        ray: np.ndarray | HorizonTable | None = None
        if masking and table is not None:  # a world's radars are bound: each has its table
            ray = table.mask_height(gx, gy) if not table.lowering else table
        out.append(((slice(j0, j1), slice(i0, i1)), gx, gy, radar, ray))
    per_world[key] = out
    return out


def coverage_grid(
    world: World, x: np.ndarray, y: np.ndarray, z: np.ndarray, ground: np.ndarray, t: float | None = None
) -> np.ndarray:
    """:func:`coverage_slice` of the grid ``x`` (nx,) by ``y`` (ny,) at heights ``z`` (ny, nx), faster.

    ``ground`` (ny, nx) is the terrain's height at the grid. Each still radar is tested only in the window
    of grid cells its sphere can reach, and its line of sight is its horizon table (the one
    ``world.detected`` reads; on a flat Earth the masking ray's height over the window, kept per world and
    grid): the same codes as :func:`coverage_slice` on the grid's points, in a time that grows with the
    cells the spheres cover rather than with cells x radars. A world whose radars appear or
    move is answered by :func:`coverage_slice` itself.
    """
    x, y = np.asarray(x, float), np.asarray(y, float)
    z, ground = np.asarray(z, float), np.asarray(ground, float)
    if world.has_timed_radars:
        gx, gy = np.meshgrid(x, y)
        return coverage_slice(world, np.stack([gx, gy, z], axis=-1), t)
    above = z > ground
    inside = np.zeros(z.shape, bool)
    seen = np.zeros(z.shape, bool)
    for win, gx, gy, radar, ray in _windows(world, x, y):
        zw = z[win]
        near = (
            radar.distance(np.stack([gx, gy, zw], axis=-1).reshape(-1, 3)) <= radar.coverage_radius
        ).reshape(gx.shape) & above[win]
        inside[win] |= near
        test = near & ~seen[win]
        if test.any():
            seen_win = seen[win]  # a view: filled in place
            if ray is None:  # no terrain masking
                seen_win[test] = True
            elif isinstance(ray, np.ndarray):  # the masking ray's height: HorizonTable.shadow_margin's test
                seen_win[test] = zw[test] - ray[test] > 0.0
            else:
                seen_win[test] = ray.visible(np.stack([gx[test], gy[test], zw[test]], axis=-1))
    code = np.full(z.shape, CLEAR, dtype=np.uint8)
    code[~above] = UNDERGROUND
    code[inside & ~seen] = MASKED
    code[seen] = VISIBLE
    return code


def route_altitude(path: np.ndarray, x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Altitude (z, m) of the sample of ``path`` (n, 3) nearest in the horizontal plane to each (x, y).

    The height at which a top view draws the coverage "at the flight's altitude along the route": near the
    route it is the altitude the vehicle passes there.
    """
    from scipy.spatial import cKDTree

    pts = np.asarray(path, float)
    tree = cKDTree(pts[:, :2])
    _, idx = tree.query(np.stack([np.ravel(x), np.ravel(y)], axis=1))
    return pts[idx, 2].reshape(np.shape(x))


__all__ = [
    "CLEAR",
    "MASKED",
    "UNDERGROUND",
    "VISIBLE",
    "CoverageShell",
    "coverage_grid",
    "coverage_shell",
    "coverage_slice",
    "route_altitude",
]
