"""Terrain masking seen from an antenna: the exact ray march and the per-radar horizon tables.

:func:`line_of_sight` marches along the segment antenna -> point (the exact reference);
:class:`HorizonTable` holds, per azimuth, the steepest terrain slope up to each range, the fast path every
query of the world uses (docs/world.md, "Line of sight"). :class:`~radarfly.world.Radar` builds one table
per antenna.
"""

from __future__ import annotations

import hashlib
import time
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np
from numpy.typing import ArrayLike

from radarfly.world import table_cache
from radarfly.world.terrain import Terrain

#: Upper limits on a horizon table's size, to bound its memory (8 bytes x 4096 x 2048 = 64 MiB).
MAX_AZIMUTH_BINS = 4096
MAX_RANGE_BINS = 2048
MIN_AZIMUTH_BINS = 720
MIN_FLAT_AZIMUTH_BINS = 16

#: Finest range bin of a horizon table on hills, as a fraction of the narrowest hill's sigma; and the
#: closest spacing of its rays at the table's reach (the slope is interpolated between rays).
INFO_FRACTION = 1.0 / 48.0
INFO_FRACTION_ARC = 1.0 / 24.0
#: Finest bin of a horizon table on a grid (DEM), along and across the rays, as a fraction of its cell.
GRID_INFO_FRACTION = 1.0 / 16.0

#: Points evaluated together by the vectorised kernels (and ray-march samples per batch).
_CHUNK = 65_536
#: Samples (rays x range bins) of one block of :func:`compute_slope`: 32,768 (256 kB per work array, within
#: the core's 1 MiB L2). Least CPU, or within 5 % of it, on the three kinds measured (min of 3-5 rounds,
#: CPU s): the theatre's 3 largest DEM tables 0.47 (131,072: 0.50, 16,384: 0.58), Jacksboro's 0.086
#: (0.088, 0.101), the 20 km hills world's 100 tables 0.70 (131,072: 0.83, 524,288 as before: 0.82,
#: 16,384: 0.55). The same tables bit for bit (each ray is computed alone); the deadline is read often.
_SLOPE_BLOCK = 32_768
_RAY_SAMPLES_PER_BATCH = 2_000_000


# ---- exact line of sight ------------------------------------------------------------------------------


def default_ray_step(terrain: Terrain) -> float:
    """Sample spacing of the exact ray march: a quarter of the terrain's feature size, at most 2 m."""
    return float(min(2.0, terrain.feature_size / 4.0))


def line_of_sight(
    terrain: Terrain,
    antenna: ArrayLike,
    points: ArrayLike,
    step: float | None = None,
    *,
    lowering: float = 0.0,
) -> np.ndarray:
    """Tell whether the segment antenna -> point stays above the terrain: the exact reference.

    The segment is sampled at ``n = ceil(length / step)`` (or more) equal intervals, excluding the
    antenna and including the point; it is clear iff every sample is strictly above the terrain. With
    ``lowering`` (an :class:`~radarfly.world.earth.EarthModel`'s, 1/m) the Earth's curvature and
    refraction are in: the point and every terrain sample are lowered by ``lowering * d^2`` at their
    horizontal distance d from the antenna and the ray is straight between the lowered ends; 0 (the
    default): a flat Earth (the 4/3-Earth model would lower by 0.06 m at 1 km).

    Parameters
    ----------
    terrain
        The height field.
    antenna
        Antenna position (3,), m.
    points
        Targets (N, 3), m.
    step
        Longest sample spacing, m; default :func:`default_ray_step`.
    lowering
        The Earth model's lowering, 1/m (:attr:`HorizonTable.lowering`); 0: a flat Earth.

    Returns
    -------
    numpy.ndarray
        Bool (N,): True where the point is visible from the antenna.
    """
    a = np.asarray(antenna, dtype=float).reshape(3)
    p = np.asarray(points, dtype=float).reshape(-1, 3)
    step = default_ray_step(terrain) if step is None else float(step)
    d = p - a
    n = np.maximum(np.ceil(np.linalg.norm(d, axis=1) / step).astype(np.intp), 1)
    # Sorting by sample count lets each batch share one count without oversampling short rays much.
    order = np.argsort(n, kind="stable")
    n_sorted = n[order]
    out = np.empty(len(p), dtype=bool)
    start = 0
    while start < len(p):
        count = max(1, _RAY_SAMPLES_PER_BATCH // int(n_sorted[start]))
        end = min(start + count, len(p))
        while end - start > 1 and (end - start) * int(n_sorted[end - 1]) > _RAY_SAMPLES_PER_BATCH:
            end = start + (end - start) // 2
        idx = order[start:end]
        m = int(n_sorted[end - 1])
        t = np.arange(1, m + 1) / m
        sx = a[0] + t[None, :] * d[idx, 0:1]
        sy = a[1] + t[None, :] * d[idx, 1:2]
        if lowering:
            dh2 = d[idx, 0:1] ** 2 + d[idx, 1:2] ** 2  # the point's horizontal distance, squared
            sz = a[2] + t[None, :] * (d[idx, 2:3] - lowering * dh2)
            out[idx] = np.all(sz > terrain.height(sx, sy) - lowering * (t * t)[None, :] * dh2, axis=1)
        else:
            sz = a[2] + t[None, :] * d[idx, 2:3]
            out[idx] = np.all(sz > terrain.height(sx, sy), axis=1)
        start = end
    return out


# ---- horizon (masking) table --------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class HorizonTable:
    """Terrain masking seen from one antenna: the steepest terrain slope up to each range, per azimuth.

    ``slope[k, j]`` is ``max over 0 < r' <= ranges[j] of (h(a + r' u_k) - a_z) / r'`` along the ray of
    azimuth ``azimuths[k]`` (u_k the horizontal unit vector), i.e. the tangent of the terrain's masking
    (horizon) elevation angle. A point at horizontal range r and azimuth az is visible iff it lies above
    the masking ray, ``z > a_z + r * slope(az, r)``, with the slope interpolated bilinearly in azimuth
    (periodic) and range. Beyond the last range bin the last column is used: the true mask can only be
    higher there, so the table errs towards *visible*, the safe side for an avoidance planner. Inside,
    the shadow boundary it gives is within about 0.6 m (vertically) of the exact one on the test DEMs
    (docs/world.md, "Horizon tables").

    The table is computed on first use and cached, so building a world with many radars costs nothing
    until a query needs a radar's line of sight.
    """

    terrain: Terrain = field(repr=False)
    """The height field the table samples."""
    antenna: np.ndarray
    """Antenna position (3,), m."""
    azimuths: np.ndarray
    """Ray azimuths (n_az,), rad, counter-clockwise from +x: ``k * 2 pi / n_az``."""
    ranges: np.ndarray
    """Horizontal ranges (n_r,), m: ``j * range_step``, from 0 to at least the table's maximum range."""
    lowering: float = 0.0
    """Earth curvature and refraction (:class:`~radarfly.world.earth.EarthModel`, 1/m): every height at
    horizontal range r from the antenna, terrain and point, is lowered by ``lowering * r^2`` before the
    slopes are taken; 0: a flat Earth."""

    @classmethod
    def build(
        cls,
        terrain: Terrain,
        antenna: ArrayLike,
        max_range: float,
        *,
        n_azimuth: int | None = None,
        range_step: float | None = None,
        lowering: float = 0.0,
    ) -> HorizonTable:
        """Lay out ``n_azimuth`` rays sampled every ``range_step`` out to ``max_range`` (m).

        Defaults (:func:`_default_resolution`, which states the rule): from the terrain's own resolution
        (a grid's cell, the narrowest hill's sigma) and the reach, coarsened to keep <= 2048 range bins;
        azimuth bins from the ray spacing at ``max_range``, within [720, 4096].
        """
        step, arc = _default_resolution(terrain, float(max_range))
        dr = float(range_step) if range_step is not None else max(step, max_range / (MAX_RANGE_BINS - 1))
        if not (np.isfinite(dr) and dr > 0.0 and max_range > 0.0):
            raise ValueError(f"need range_step > 0 and max_range > 0, got {dr} and {max_range}")
        n_r = int(np.ceil(max_range / dr)) + 1
        if n_azimuth is None:
            n_azimuth = _azimuth_bins(terrain, float(max_range), arc)
        return cls(
            terrain=terrain,
            antenna=np.asarray(antenna, dtype=float).reshape(3),
            azimuths=np.arange(n_azimuth) * (2.0 * np.pi / n_azimuth),
            ranges=np.arange(max(n_r, 2)) * dr,
            lowering=float(lowering),
        )

    @cached_property
    def slope(self) -> np.ndarray:
        """Masking slope (n_az, n_r), tan(rad); non-decreasing along each row. Column 0 copies column 1.

        Read from the on-disk cache (:mod:`radarfly.world.table_cache`) when a table of the same key is
        there, else computed by :func:`compute_slope` and stored;
        :func:`radarfly.world.table_build.build_tables` fills many tables at once, in parallel.
        """
        key = self.cache_key
        cached = table_cache.load(key, self.shape)
        if cached is not None:
            return cached
        slope = compute_slope(self.terrain, self.antenna, self.azimuths, self.ranges, self.lowering)
        table_cache.store(key, slope)
        return slope

    @property
    def shape(self) -> tuple[int, int]:
        """``(n_az, n_r)``, the shape of :attr:`slope` (known before it is built)."""
        return len(self.azimuths), len(self.ranges)

    @property
    def is_built(self) -> bool:
        """Whether :attr:`slope` is in memory already (built, loaded or set)."""
        return "slope" in self.__dict__

    def set_slope(self, slope: np.ndarray) -> None:
        """Install a slope array computed elsewhere (a worker process); its shape must be the table's."""
        if slope.shape != self.shape:
            raise ValueError(f"slope of shape {slope.shape} for a table of shape {self.shape}")
        self.__dict__["slope"] = slope  # what cached_property itself does (works on a frozen dataclass)

    @cached_property
    def cache_key(self) -> str:
        """Key of the table in the disk cache: a hash of the terrain, the antenna, the layout, the Earth.

        The Earth model's lowering enters only when it is not 0, so a flat world's keys are those of the
        tables cached before the model existed.
        """
        h = hashlib.blake2b(f"horizon-v{table_cache.TABLE_FORMAT}".encode(), digest_size=20)
        h.update(self.terrain.fingerprint.encode())
        h.update(np.asarray(self.antenna, dtype=float).tobytes())
        h.update(np.array(self.shape, dtype=np.int64).tobytes())
        h.update(np.array([self.range_step], dtype=float).tobytes())
        if self.lowering:
            h.update(b"lowering")
            h.update(np.array([self.lowering], dtype=float).tobytes())
        return h.hexdigest()

    @property
    def range_step(self) -> float:
        """Spacing of the range bins, m."""
        return float(self.ranges[1] - self.ranges[0])

    @property
    def max_range(self) -> float:
        """Last range bin, m; beyond it the mask is held constant (errs towards visible)."""
        return float(self.ranges[-1])

    def _interp(self, az: np.ndarray, rng: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Bilinear masking slope at (azimuth rad, horizontal range m) and its partials d/daz, d/drange."""
        n_az, n_r = self.slope.shape
        daz = 2.0 * np.pi / n_az
        fa = np.mod(az, 2.0 * np.pi) / daz
        # NaN positions index bin 0 but keep NaN weights, so their results are NaN (never visible).
        k0 = np.floor(np.nan_to_num(fa)).astype(np.intp)
        wa = fa - k0
        k0 %= n_az
        k1 = (k0 + 1) % n_az
        fr = np.clip(rng / self.range_step, 0.0, n_r - 1)
        j0 = np.minimum(np.nan_to_num(fr).astype(np.intp), n_r - 2)
        wr = fr - j0
        flat = self.slope.ravel()
        s0 = flat[k0 * n_r + j0] * (1.0 - wr) + flat[k0 * n_r + j0 + 1] * wr
        s1 = flat[k1 * n_r + j0] * (1.0 - wr) + flat[k1 * n_r + j0 + 1] * wr
        value = s0 + wa * (s1 - s0)
        d_az = (s1 - s0) / daz
        row0 = flat[k0 * n_r + j0 + 1] - flat[k0 * n_r + j0]
        row1 = flat[k1 * n_r + j0 + 1] - flat[k1 * n_r + j0]
        beyond = rng >= self.ranges[-1]  # held constant there
        d_r = np.where(beyond, 0.0, (row0 + wa * (row1 - row0)) / self.range_step)
        return value, d_az, d_r

    def _slope(self, az: np.ndarray, rng: np.ndarray) -> np.ndarray:
        """The value of :meth:`_interp` alone (the same operations: the same bits), for the LOS queries."""
        n_az, n_r = self.slope.shape
        fa = np.mod(az, 2.0 * np.pi) / (2.0 * np.pi / n_az)
        k0 = np.floor(np.nan_to_num(fa)).astype(np.intp)
        wa = fa - k0
        k0 %= n_az
        k1 = (k0 + 1) % n_az
        fr = np.clip(rng / self.range_step, 0.0, n_r - 1)
        j0 = np.minimum(np.nan_to_num(fr).astype(np.intp), n_r - 2)
        wr = fr - j0
        flat = self.slope.ravel()
        i0, i1 = k0 * n_r + j0, k1 * n_r + j0
        s0 = flat[i0] * (1.0 - wr) + flat[i0 + 1] * wr
        s1 = flat[i1] * (1.0 - wr) + flat[i1 + 1] * wr
        return s0 + wa * (s1 - s0)  # type: ignore[no-any-return]

    def _polar(self, x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        dx, dy = x - self.antenna[0], y - self.antenna[1]
        return np.arctan2(dy, dx), np.hypot(dx, dy), dx, dy

    def mask_slope(self, az: ArrayLike, rng: ArrayLike) -> np.ndarray:
        """Tangent of the masking elevation angle at azimuth ``az`` (rad) and horizontal range ``rng`` (m)."""
        return self._interp(np.asarray(az, dtype=float), np.asarray(rng, dtype=float))[0]

    def mask_angle(self, az: ArrayLike, rng: ArrayLike) -> np.ndarray:
        """Masking (horizon) elevation angle, rad, at azimuth ``az`` (rad) and horizontal range ``rng``, m."""
        return np.arctan(self.mask_slope(az, rng))

    def mask_height(self, x: ArrayLike, y: ArrayLike) -> np.ndarray:
        """Height of the masking ray above (x, y), m: ``a_z + r * slope(az, r)``; visible above it.

        With the Earth's curvature (:attr:`lowering`) the ray bends: ``+ lowering * r^2``.
        """
        az, rng, dx, dy = self._polar(np.asarray(x, dtype=float), np.asarray(y, dtype=float))
        if self.lowering:
            return self.antenna[2] + rng * self._slope(az, rng) + self.lowering * (dx * dx + dy * dy)
        return self.antenna[2] + rng * self._slope(az, rng)

    def shadow_margin(self, points: ArrayLike) -> np.ndarray:
        """Height of points above the masking ray, m (..., from (..., 3)): positive = in line of sight.

        Continuous in position (the table is interpolated bilinearly), piecewise smooth; its gradient is
        :meth:`shadow_margin_gradient`. Suited to a barrier function ``b(p) = -shadow_margin(p)`` (stay
        in the shadow) or ``shadow_margin(p)`` (stay visible).
        """
        p = np.asarray(points, dtype=float)
        if not self.lowering:
            return p[..., 2] - self.mask_height(p[..., 0], p[..., 1])
        # the point lowered first, as the planner's checker does (same operations: the same bits)
        az, rng, dx, dy = self._polar(p[..., 0], p[..., 1])
        z = p[..., 2] - self.lowering * (dx * dx + dy * dy)
        return z - (self.antenna[2] + rng * self._slope(az, rng))

    def shadow_margin_gradient(self, points: ArrayLike) -> np.ndarray:
        """Gradient of :meth:`shadow_margin` with respect to (x, y, z), (..., 3), m/m.

        Exact for the bilinear interpolant away from bin edges; at the antenna's own (x, y) the
        horizontal part is set to zero.
        """
        p = np.asarray(points, dtype=float)
        az, rng, dx, dy = self._polar(p[..., 0], p[..., 1])
        s, ds_daz, ds_dr = self._interp(az, rng)
        # z_mask = a_z + r s(az, r): d/dr = s + r ds/dr, d/daz = r ds/daz; chain through r and az.
        dz_dr = s + rng * ds_dr + 2.0 * self.lowering * rng
        safe = np.where(rng > 0.0, rng, 1.0)
        gx = np.where(rng > 0.0, dz_dr * dx / safe - ds_daz * dy / safe, 0.0)
        gy = np.where(rng > 0.0, dz_dr * dy / safe + ds_daz * dx / safe, 0.0)
        return np.stack([-gx, -gy, np.ones_like(gx)], axis=-1)

    def visible(self, points: ArrayLike) -> np.ndarray:
        """Tell where points are above the masking ray (bool, (...) from (..., 3))."""
        return self.shadow_margin(points) > 0.0


def compute_slope(
    terrain: Terrain,
    antenna: np.ndarray,
    azimuths: np.ndarray,
    ranges: np.ndarray,
    lowering: float = 0.0,
    *,
    out: np.ndarray | None = None,
    deadline: float | None = None,
) -> np.ndarray:
    """Masking slope table (n_az, n_r) of the antenna's rays (the contents of :attr:`HorizonTable.slope`).

    Vectorised over blocks of rays (each block one array operation over rays x range bins, about
    :data:`_SLOPE_BLOCK` samples, so memory stays bounded for any table); a pure function of its
    arguments, so worker processes compute it for :func:`radarfly.world.table_build.build_tables`.
    ``lowering``: :attr:`HorizonTable.lowering` (terrain heights lowered by ``lowering * r^2``). ``out``:
    a float64 array of shape (n_az, n_r) to fill and return (a worker's shared block) instead of a new one.
    ``deadline``: a ``time.perf_counter()`` value; :class:`TimeoutError` when it has passed before a block.
    """
    a = np.asarray(antenna, dtype=float).reshape(3)
    slope = np.empty((len(azimuths), len(ranges))) if out is None else out
    rows = max(1, _SLOPE_BLOCK // len(ranges))
    for k0 in range(0, len(azimuths), rows):
        if deadline is not None and time.perf_counter() >= deadline:
            raise TimeoutError("the table's deadline passed")
        slope[k0 : k0 + rows, 1:] = np.maximum.accumulate(
            _ray_slopes(terrain, a, ranges, azimuths[k0 : k0 + rows], lowering), axis=1
        )
    slope[:, 0] = slope[:, 1]  # the slope is undefined at r = 0
    return slope


def _ray_slopes(
    terrain: Terrain, a: np.ndarray, ranges: np.ndarray, az: np.ndarray, lowering: float = 0.0
) -> np.ndarray:
    """Return the steepest terrain slope in each range bin (r_{j-1}, r_j], j >= 1, of rays ``az``.

    Shape (m, n_r - 1). Regular samples every range step; on smooth (analytic) terrain crests between
    samples are refined by a parabola, on grid terrain every crossing of a grid line is sampled too,
    where the bilinear surface has its kinks (ridges on a DEM are mostly such kinks, which regular
    sampling would clip).
    """
    r = ranges[1:]
    range_step = float(ranges[1] - ranges[0])
    cos, sin = np.cos(az)[:, None], np.sin(az)[:, None]
    h = terrain.height(a[0] + r * cos, a[1] + r * sin)
    if lowering:
        h = h - lowering * (r * r)
    grid = terrain.grid
    if grid is None:
        return _refine_peaks((h - a[2]) / r)
    # No parabola on grids: a crest there is mostly a kink, over which a parabola overshoots; the kinks
    # are sampled exactly below, and between them the profile is a gentle in-cell quadratic.
    out = (h - a[2]) / r
    _z, cell, origin = grid
    for direction, start, org in ((cos[:, 0], a[0], origin[0]), (sin[:, 0], a[1], origin[1])):
        rc = _grid_crossings(direction, start, org, cell, r[-1], max_count=len(r))
        if rc is None:  # cells finer than the range step: the regular samples already resolve them
            continue
        row, col = np.nonzero(np.isfinite(rc))
        rho = rc[row, col]
        hc = terrain.height(a[0] + rho * cos[row, 0], a[1] + rho * sin[row, 0])
        if lowering:
            hc = hc - lowering * (rho * rho)
        j = np.clip(np.ceil(rho / range_step).astype(np.intp) - 1, 0, len(r) - 1)
        np.maximum.at(out, (row, j), (hc - a[2]) / rho)
    return out


def _default_resolution(terrain: Terrain, max_range: float) -> tuple[float, float]:
    """Return the default range step and ray spacing (at the table's reach ``max_range``) of a table, m.

    The rule (docs/world.md, "Horizon tables"): no bin finer than the terrain has information for.

    - Grids (DEMs): min(4 m, cell/4) along the rays and min(4 m, cell/2) between rays at the reach, but
      never finer than cell / 16 (:data:`GRID_INFO_FRACTION`). The kinks, where a DEM's crests are, are
      sampled exactly at the grid-line crossings besides; between two crossings the bilinear profile is a
      gentle quadratic. (Coarser, e.g. cell/4, the stored slope's interpolation in range loses accuracy
      near the crests: jacksboro's agreement with the exact ray march fell from 99.965 % to 99.77 %.)
    - Hills: min(2 m, sigma/2) along and min(4 m, sigma/2) across, but never finer than sigma / 48
      along (:data:`INFO_FRACTION`) and sigma / 24 across (:data:`INFO_FRACTION_ARC`), sigma the
      narrowest hill's: a Gaussian of sigma has no detail on a finer scale, crests between samples are
      refined by a parabola, and the slope is interpolated between rays.
    - Flat ground: the mask is the ground itself, identical in every direction; 2 m along the rays (no
      finer than 1/512 of the reach) and 16 rays (:func:`_azimuth_bins`).

    The range step is then coarsened to keep <= :data:`MAX_RANGE_BINS` bins (each radar's range sets it).
    On the bundled worlds (hills of sigma >= 45 m) this is the earlier rule, bit for bit.
    """
    feature = terrain.feature_size
    if terrain.grid is not None:
        floor = feature * GRID_INFO_FRACTION
        return max(min(4.0, feature / 4.0), floor), max(min(4.0, feature / 2.0), floor)
    if not np.isfinite(feature):
        return max(2.0, max_range / 512.0), np.inf
    return (
        max(min(2.0, feature / 2.0), feature * INFO_FRACTION),
        max(min(4.0, feature / 2.0), feature * INFO_FRACTION_ARC),
    )


def _azimuth_bins(terrain: Terrain, max_range: float, arc: float) -> int:
    """Rays of a table: ``2 pi max_range / arc`` within [lowest, :data:`MAX_AZIMUTH_BINS`].

    The lowest count is :data:`MIN_AZIMUTH_BINS`, but never more rays than the terrain has information
    for (rays ``feature * INFO_FRACTION_ARC`` apart at the reach; a grid's half cell), and 16 on flat
    ground, whose mask is the same in every direction.
    """
    feature = terrain.feature_size
    if not np.isfinite(feature):
        return MIN_FLAT_AZIMUTH_BINS
    info_arc = feature * (GRID_INFO_FRACTION if terrain.grid is not None else INFO_FRACTION_ARC)
    lowest = max(
        MIN_FLAT_AZIMUTH_BINS, min(MIN_AZIMUTH_BINS, int(np.ceil(2.0 * np.pi * max_range / info_arc)))
    )
    return int(np.clip(np.ceil(2.0 * np.pi * max_range / arc), lowest, MAX_AZIMUTH_BINS))


def _grid_crossings(
    direction: np.ndarray, start: float, origin: float, cell: float, max_range: float, max_count: int
) -> np.ndarray | None:
    """Return the ranges (m, Q) where rays cross the grid lines ``origin + k * cell`` of one axis.

    The rays leave ``start`` with direction cosines ``direction`` along that axis; only crossings in
    (0, max_range] count, NaN pads the rest. None when a ray would cross more than ``max_count`` lines.
    """
    count = int(np.ceil(max_range / cell)) + 1
    if count > max_count:
        return None
    u0 = (start - origin) / cell
    sign = np.sign(direction)
    first = np.where(direction > 0.0, np.floor(u0) + 1.0, np.ceil(u0) - 1.0)  # first line strictly ahead
    lines = first[:, None] + sign[:, None] * np.arange(count)
    with np.errstate(divide="ignore", invalid="ignore"):
        rc = (origin + lines * cell - start) / direction[:, None]
    return np.where((direction[:, None] != 0.0) & (rc > 0.0) & (rc <= max_range), rc, np.nan)


def _refine_peaks(s: np.ndarray) -> np.ndarray:
    """Raise each interior local maximum of the rows of ``s`` to the vertex of its parabola.

    The parabola is the one through the maximum and its two neighbours. Sampling every ``range_step``
    misses the top of a crest that falls between samples, which makes the table optimistic (visible
    where the crest hides); the parabolic vertex recovers most of it for smooth crests. The rise is at
    most 1/8 of the drop to the neighbours. Used on analytic terrain only: over a kink (a DEM's ridge)
    a parabola overshoots.
    """
    mid, left, right = s[:, 1:-1], s[:, :-2], s[:, 2:]
    d1, d2 = mid - left, mid - right
    peak = (d1 >= 0.0) & (d2 >= 0.0) & (d1 + d2 > 0.0)
    rise = np.where(peak, (d1 - d2) ** 2 / (8.0 * np.where(peak, d1 + d2, 1.0)), 0.0)
    out = s.copy()
    out[:, 1:-1] += rise
    return out
