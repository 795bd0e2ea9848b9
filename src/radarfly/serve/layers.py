"""The pictures the planner page draws, computed on a grid: terrain, coverage slice, exposure, lat/lon grid.

Every layer is a grid of ``ny x nx`` cells over the world's horizontal bounds (row 0 at ``ymin``), sent to
the page as bytes (base64) that it paints on a canvas:

* the terrain: a hillshade (:func:`radarfly.report.shading.hillshade`), contour lines (``contourpy``, the
  library behind matplotlib's contours) and, on a ``[geo]`` scenario, latitude / longitude lines;
* the coverage at one altitude: :func:`radarfly.report.coverage.coverage_slice` per cell (the horizontal
  slice of each radar's coverage sphere less what the terrain masks, by the world's own line of sight);
* the exposure (probability that some radar detects the point, ``world.exposure``) at that altitude,
  quantised to 0-255.
"""

from __future__ import annotations

import base64
import math
import weakref
from typing import Any

import numpy as np

from radarfly.report.coverage import coverage_grid

#: Cells along the longer side of the layers' grid.
GRID_CELLS = 240
#: Contour lines drawn on the terrain (at most).
CONTOUR_LEVELS = 10


def b64(a: np.ndarray) -> str:
    """Base64 text of a uint8 array's bytes (row-major)."""
    return base64.b64encode(np.ascontiguousarray(a, dtype=np.uint8).tobytes()).decode("ascii")


def grid_axes(bounds: np.ndarray, cells: int = GRID_CELLS) -> tuple[np.ndarray, np.ndarray]:
    """Cell-centre coordinates (x (nx,), y (ny,)) of the layers' grid over ``bounds``, m."""
    b = np.asarray(bounds, float)
    span = b[:2, 1] - b[:2, 0]
    step = float(span.max()) / cells
    nx, ny = (max(2, int(math.ceil(s / step))) for s in span)
    x = b[0, 0] + (np.arange(nx) + 0.5) * span[0] / nx
    y = b[1, 0] + (np.arange(ny) + 0.5) * span[1] / ny
    return x, y


def _nice_step(span: float, lines: int = 6) -> float:
    raw = span / lines
    mag = 10.0 ** math.floor(math.log10(raw))
    return float(next(m * mag for m in (1.0, 2.0, 5.0, 10.0) if m * mag >= raw))


def geo_lines(scn: Any, bounds: np.ndarray) -> list[dict[str, Any]]:
    """Latitude and longitude lines over the bounds of a ``[geo]`` scenario (local x, y polylines, m)."""
    if scn.geo is None:
        return []
    frame = scn.geo.frame()
    b = np.asarray(bounds, float)
    cx, cy = np.meshgrid(b[0], b[1])
    lat, lon, _ = frame.to_geodetic(np.stack([cx.ravel(), cy.ravel(), np.zeros(4)], axis=1))
    out: list[dict[str, Any]] = []
    for kind, lo, hi, other in (
        ("lat", lat.min(), lat.max(), (lon.min(), lon.max())),
        ("lon", lon.min(), lon.max(), (lat.min(), lat.max())),
    ):
        step = _nice_step(float(hi - lo))
        for v in np.arange(math.ceil(lo / step) * step, hi, step):
            s = np.linspace(other[0], other[1], 24)
            la, lo_ = (np.full_like(s, v), s) if kind == "lat" else (s, np.full_like(s, v))
            xy = np.asarray(frame.latlon_to_xy(la, lo_), float).reshape(-1, 2)
            label = (
                f"{abs(v):.4f}\u00b0{('N' if v >= 0 else 'S') if kind == 'lat' else ('E' if v >= 0 else 'W')}"
            )
            out.append({"kind": kind, "label": label, "xy": np.round(xy, 1).tolist()})
    return out


def terrain_picture(world: Any, scn: Any) -> dict[str, Any]:
    """The terrain layer: hillshade bytes, contour polylines, height range and the lat/lon lines."""
    import contourpy

    from radarfly.report.shading import hillshade

    b = world.bounds
    x, y = grid_axes(b)
    gx, gy = np.meshgrid(x, y)
    h = np.asarray(world.terrain.height(gx, gy), float)
    shade = hillshade(world.terrain, b, (len(y), len(x)))
    contours: list[dict[str, Any]] = []
    lo, hi = float(h.min()), float(h.max())
    if hi - lo > 1e-6:
        gen = contourpy.contour_generator(x, y, h)
        step = _nice_step(hi - lo, CONTOUR_LEVELS)
        for level in np.arange(math.ceil(lo / step) * step, hi, step):
            for line in gen.lines(float(level)):  # LineType.Separate: one (n, 2) array a line
                pts = np.asarray(line, float)
                if len(pts) >= 2:
                    contours.append({"level": float(level), "xy": np.round(pts[::2], 1).tolist()})
    return {
        "nx": len(x),
        "ny": len(y),
        "hillshade": b64(np.clip(shade, 0.0, 1.0) * 255.0),
        "height_min": lo,
        "height_max": hi,
        "contours": contours,
        "geo_lines": geo_lines(scn, b),
    }


_GRIDS: weakref.WeakKeyDictionary[Any, tuple[np.ndarray, np.ndarray, np.ndarray]] = (
    weakref.WeakKeyDictionary()
)


def grid_ground(world: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The layers' grid of ``world`` and the terrain's height there: ``x`` (nx,), ``y`` (ny,), (ny, nx)."""
    if world not in _GRIDS:
        x, y = grid_axes(world.bounds)
        gx, gy = np.meshgrid(x, y)
        _GRIDS[world] = (x, y, np.asarray(world.terrain.height(gx, gy), float))
    return _GRIDS[world]


def slice_heights(world: Any, altitude: float, mode: str) -> np.ndarray:
    """Heights (ny, nx) of the grid at ``altitude``: absolute z (``mode="z"``) or above ground ("agl")."""
    ground = grid_ground(world)[2]
    if mode == "agl":
        return ground + float(altitude)
    if mode == "z":
        return np.full(ground.shape, float(altitude))
    raise ValueError(f"altitude mode must be 'z' or 'agl', got {mode!r}")


def slice_points(world: Any, altitude: float, mode: str) -> np.ndarray:
    """The grid's points (ny, nx, 3) at ``altitude``: absolute z (``mode="z"``) or above ground ("agl")."""
    x, y = grid_axes(world.bounds)
    gx, gy = np.meshgrid(x, y)
    if mode == "agl":
        gz = np.asarray(world.terrain.height(gx, gy), float) + altitude
    elif mode == "z":
        gz = np.full(gx.shape, float(altitude))
    else:
        raise ValueError(f"altitude mode must be 'z' or 'agl', got {mode!r}")
    return np.stack([gx, gy, gz], axis=-1)


def coverage_layer(world: Any, altitude: float, mode: str = "z", t: float | None = None) -> dict[str, Any]:
    """Coverage codes of the grid at one altitude (``coverage_slice``'s codes, one byte a cell)."""
    x, y, ground = grid_ground(world)
    code = coverage_grid(world, x, y, slice_heights(world, altitude, mode), ground, t)
    ny, nx = code.shape
    counts = np.bincount(code.ravel(), minlength=4)
    return {
        "nx": nx,
        "ny": ny,
        "codes": b64(code),
        "visible_cells": int(counts[2]),
        "masked_cells": int(counts[1]),
    }


def exposure_layer(world: Any, altitude: float, mode: str = "z", t: float | None = None) -> dict[str, Any]:
    """Exposure (0-1) of the grid at one altitude, quantised to 0-255; 0 under the terrain."""
    pts = slice_points(world, altitude, mode)
    flat = pts.reshape(-1, 3)
    above = flat[:, 2] > world.terrain.height(flat[:, 0], flat[:, 1])
    e = np.zeros(len(flat))
    if above.any():
        sel = flat[above]
        e[above] = world.exposure(sel) if t is None else world.exposure(sel, t)
    ny, nx = pts.shape[:2]
    return {"nx": nx, "ny": ny, "exposure": b64(np.rint(e * 255.0)), "max": float(e.max(initial=0.0))}


def radars_at(world: Any, t: float) -> list[dict[str, Any]]:
    """Each radar's station (x, y) and antenna height at ``t`` and whether it is on then."""
    from radarfly.world.threats import antenna_at

    out = []
    for r in world.radars:
        a = antenna_at(world, r, np.asarray(float(t)))
        out.append(
            {
                "name": r.name,
                "x": float(a[0]),
                "y": float(a[1]),
                "z": float(a[2]),
                "on": bool(np.asarray(r.on_at(np.asarray([float(t)])))[0]),
            }
        )
    return out


__all__ = [
    "GRID_CELLS",
    "coverage_layer",
    "exposure_layer",
    "geo_lines",
    "grid_axes",
    "grid_ground",
    "slice_heights",
    "radars_at",
    "slice_points",
    "terrain_picture",
]
