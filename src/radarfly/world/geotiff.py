"""A GeoTIFF in any CRS reprojected onto a regular grid of the local east-north-up frame.

Used by :meth:`radarfly.world.Terrain.from_config` when ``[terrain] resolution`` is set (``kind = "dem"``,
a ``.tif`` / ``.tiff`` with a CRS; needs rasterio and pyproj, extras ``dem`` and ``geo``):

1. **The frame.** The scenario's ``[geo]`` origin; without ``[geo]``, the raster's centre at altitude 0.
2. **Reprojection.** ``rasterio.warp.reproject`` (bilinear) of band 1 onto the ellipsoidal orthographic
   projection at the origin (:attr:`GeoFrame.ortho_crs`, the ENU x-y plane at height 0), on a north-up
   grid whose spacing is ``resolution / (1 + alt0 / R)``, so that in the frame (lifted to the origin's
   altitude alt0) the cells are ``resolution`` metres apart: the ENU offsets of points at altitude alt0
   are larger than their orthographic ones by 1 + alt0 / R. The residual, for a cell at altitude h, is
   (h - alt0) / R of its distance: 0.8 mm per 100 m of height and km of distance.
3. **Heights.** A cell's local z is its ENU z, ``frame.to_local(lat, lon, h_amsl)[2]``: the altitude above
   the origin's minus the tangent plane's drop (docs/geo.md). Without ``[geo]``, ``subtract_min`` then
   puts the lowest cell at 0 as for any DEM; with ``[geo]`` z = 0 is the origin's altitude and
   ``subtract_min`` has no effect (a dumped scenario carries it, so it cannot be refused).
4. **Coverage.** The grid spans the world's x-y bounds and every radar station, plus two cells. A cell
   there that the raster does not cover or marks no-data is an error naming how many and where (local
   x, y and lat, lon). Without a scenario (a plain mapping), the grid spans the raster's footprint and its
   uncovered corners take the nearest covered height.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from pathlib import Path
from types import ModuleType
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from radarfly.errors import ScenarioError

if TYPE_CHECKING:
    from radarfly.interfaces import TerrainPlacement

FloatArray = NDArray[np.float64]

#: Cells beyond the mission's x-y extent the grid also covers.
PAD_CELLS = 2


def _rasterio() -> ModuleType:
    try:
        import rasterio
        import rasterio.warp  # noqa: F401 - the submodule used below
    except ImportError as exc:
        raise ImportError(
            "reprojecting a GeoTIFF DEM needs the optional dependency rasterio: pip install 'radarfly[dem]'"
        ) from exc
    return rasterio


def reproject_dem(
    cfg: Mapping[str, Any], placement: TerrainPlacement | None = None
) -> tuple[FloatArray, float, tuple[float, float]]:
    """``(elevation (ny, nx), cell m, origin (x, y) m)`` of the ``[terrain]`` GeoTIFF in the local frame.

    ``cfg``: the ``[terrain]`` table with ``file`` and ``resolution``; ``placement``: a scenario terrain's
    placement (the ``[geo]`` origin, the x-y extent to cover), set at load by
    :func:`radarfly.scenario.geo.place_terrain`. Row i, column j is local (x0 + j cell, y0 + i cell).
    """
    from radarfly.world.geo import EARTH_RADIUS_M, GeoFrame, require_pyproj

    path = Path(str(cfg.get("file")))
    resolution = float(cfg["resolution"])
    origin = None if placement is None else placement.get("origin")
    extent = None if placement is None else placement.get("extent")
    geographic = origin is not None  # [geo] given: z = 0 is its altitude
    for key in ("crop", "cell_size"):
        if cfg.get(key) is not None:
            raise ScenarioError(
                f"terrain.{key}", "does not apply to a reprojected GeoTIFF (resolution is set)"
            )
    if path.suffix.lower() not in (".tif", ".tiff"):
        raise ScenarioError("terrain.resolution", f"reprojection needs a GeoTIFF, got {path.name}")
    if not path.is_file():
        raise ScenarioError("terrain.file", f"DEM file not found: {path}")
    rasterio = _rasterio()
    pyproj = require_pyproj()
    try:
        with rasterio.open(path) as src:
            if src.crs is None:
                raise ScenarioError("terrain.file", f"{path.name} has no CRS: it cannot be placed")
            if origin is None:  # the raster's centre, at altitude 0
                b = src.bounds
                lon_c, lat_c = rasterio.warp.transform(
                    src.crs, "EPSG:4326", [(b.left + b.right) / 2], [(b.bottom + b.top) / 2]
                )
                origin = (float(lat_c[0]), float(lon_c[0]), 0.0)
            frame = GeoFrame.from_origin(origin)
            scale = 1.0 + frame.alt_m / EARTH_RADIUS_M  # local metres per orthographic metre
            step = resolution / scale
            if extent is None:  # the raster's footprint in the orthographic plane
                left, bottom, right, top = rasterio.warp.transform_bounds(
                    src.crs, frame.ortho_crs, *src.bounds, densify_pts=21
                )
            else:
                left, right, bottom, top = (float(v) / scale for v in extent)
            pad = PAD_CELLS * step
            x0, y0 = left - pad, bottom - pad
            nx = math.ceil((right + pad - x0) / step) + 1
            ny = math.ceil((top + pad - y0) / step) + 1
            if nx * ny > 25_000_000:
                raise ScenarioError(
                    "terrain.resolution", f"{resolution:g} m gives a {ny} x {nx} grid: choose a coarser one"
                )
            # north-up destination: row 0 is the northern edge, pixel centres on the grid nodes
            dst_transform = rasterio.transform.from_origin(
                x0 - step / 2, y0 + (ny - 1) * step + step / 2, step, step
            )
            dst = np.full((ny, nx), np.nan)
            rasterio.warp.reproject(
                source=rasterio.band(src, 1),
                destination=dst,
                src_nodata=src.nodata,
                dst_transform=dst_transform,
                dst_crs=frame.ortho_crs,
                dst_nodata=np.nan,
                resampling=rasterio.warp.Resampling.bilinear,
            )
    except rasterio.errors.RasterioError as exc:
        raise ScenarioError("terrain.file", f"cannot read {path.name} as GeoTIFF: {exc}") from None
    amsl = dst[::-1]  # row i at y0 + i step (south up)
    gx, gy = np.meshgrid(x0 + step * np.arange(nx), y0 + step * np.arange(ny))
    to_geo = pyproj.Transformer.from_crs(frame.ortho_crs, "EPSG:4326", always_xy=True)
    lon, lat = to_geo.transform(gx, gy)
    missing = ~np.isfinite(amsl)
    if missing.all():
        raise ScenarioError("terrain.file", f"{path.name} covers none of the mission area")
    if missing.any():
        if extent is not None:
            _refuse_missing(missing, gx * scale, gy * scale, lat, lon, path.name)
        amsl = _nearest_fill(amsl, missing)
    z = frame.to_local(lat, lon, amsl)[..., 2]
    if not geographic and bool(cfg.get("subtract_min", True)):
        z = z - z.min()
    return np.ascontiguousarray(z), resolution, (x0 * scale, y0 * scale)


def _refuse_missing(
    missing: NDArray[np.bool_], x: FloatArray, y: FloatArray, lat: FloatArray, lon: FloatArray, name: str
) -> None:
    idx = np.argwhere(missing)
    shown = "; ".join(
        f"x {x[i, j]:.0f} m, y {y[i, j]:.0f} m ({lat[i, j]:.5f}, {lon[i, j]:.5f})" for i, j in idx[:3]
    )
    more = f" and {len(idx) - 3} more" if len(idx) > 3 else ""
    raise ScenarioError(
        "terrain.file",
        f"{len(idx)} cells under the mission volume have no data in {name} (no-data or outside the raster): "
        f"{shown}{more}",
    )


def _nearest_fill(z: FloatArray, missing: NDArray[np.bool_]) -> FloatArray:
    from scipy.ndimage import distance_transform_edt

    _, (ii, jj) = distance_transform_edt(missing, return_indices=True)
    return np.asarray(z[ii, jj], dtype=float)
