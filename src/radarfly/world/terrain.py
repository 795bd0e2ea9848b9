"""Terrain height fields: flat ground, Gaussian hills, and gridded elevation models (DEM files).

Every terrain answers ``height(x, y)`` and ``gradient(x, y)`` for numpy arrays of any broadcastable shape
(scalars too), in metres in the inertial frame (x east, y north, z up). See ``docs/world.md`` for the
conventions of DEM files (north-up, bilinear inside, clamped outside).
"""

from __future__ import annotations

import hashlib
import os
import zipfile
import zlib
from collections.abc import Iterator, Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any, Protocol, TypeVar

import numpy as np
from numpy.typing import ArrayLike

from radarfly.errors import ScenarioError

if TYPE_CHECKING:
    from radarfly.interfaces import ScenarioTerrain

_T = TypeVar("_T")

#: Spacing of DEM files below this is taken as angular (degrees), not metres: no elevation model has
#: centimetre cells, and geographic rasters have spacings like 0.000833 deg (3 arc-seconds).
_ANGULAR_SPACING_MAX = 1.0e-2

#: What numpy raises on a damaged .npz: not a zip, a truncated or corrupt member, a pickled object.
_UNREADABLE = (OSError, ValueError, TypeError, EOFError, KeyError, zipfile.BadZipFile, zlib.error)

#: Metres per degree of latitude, used only to suggest a cell size in error messages.
_M_PER_DEG = 111_200.0


class _Surface(Protocol):
    """What a terrain representation must provide (all lengths in metres)."""

    def height(self, x: np.ndarray, y: np.ndarray) -> np.ndarray: ...
    def gradient(self, x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]: ...
    def max_height(self) -> float: ...

    @property
    def feature_size(self) -> float: ...


class _Flat:
    """Level ground at one elevation."""

    def __init__(self, elevation: float) -> None:
        self.elevation = float(elevation)

    def height(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        return np.full(np.broadcast(x, y).shape, self.elevation)

    def gradient(self, x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        zero = np.zeros(np.broadcast(x, y).shape)
        return zero, zero.copy()

    def max_height(self) -> float:
        return self.elevation

    @property
    def feature_size(self) -> float:
        return np.inf


class _Hills:
    """Base elevation plus a sum of isotropic Gaussian bumps, evaluated analytically."""

    def __init__(self, hills: np.ndarray, base: float) -> None:
        self.hills = hills  # (K, 4): x0, y0, height, sigma
        self.base = float(base)
        # the columns and 2 sigma^2 per hill, for one point at a time (the simulator's terrain check)
        cols = np.asarray(hills, dtype=float).reshape(-1, 4).T
        self._x0, self._y0, self._h = cols[0].copy(), cols[1].copy(), cols[2].copy()
        self._two_s2 = 2.0 * cols[3] * cols[3]

    def _bumps(
        self, x: np.ndarray, y: np.ndarray
    ) -> Iterator[tuple[np.ndarray, np.ndarray, float, np.ndarray]]:
        # One hill at a time keeps memory at the size of the query, however many hills there are.
        for x0, y0, h, s in self.hills:
            dx, dy = x - x0, y - y0
            yield dx, dy, s, h * np.exp(-(dx * dx + dy * dy) / (2.0 * s * s))

    def height(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        # The operations of _bumps (same order, same rounding: bit for bit) in two reused buffers, which
        # halves the time of the large evaluations the horizon tables make.
        shape = np.broadcast(x, y).shape
        if not shape:
            return self._point_height(x, y)
        out = np.full(shape, self.base)
        t1, t2 = np.empty(shape), np.empty(shape)
        for x0, y0, h, s in self.hills:
            np.subtract(x, x0, out=t1)
            np.multiply(t1, t1, out=t1)
            np.subtract(y, y0, out=t2)
            np.multiply(t2, t2, out=t2)
            t1 += t2
            t1 /= 2.0 * s * s
            np.negative(t1, out=t1)
            np.exp(t1, out=t1)
            t1 *= h
            out += t1
        return out

    def _point_height(self, x: np.ndarray | float, y: np.ndarray | float) -> np.ndarray:
        """:meth:`height` at one point: the same operations on all hills at once, summed in hill order."""
        t1 = x - self._x0
        t1 *= t1
        t2 = y - self._y0
        t2 *= t2
        t1 += t2
        t1 /= self._two_s2
        np.negative(t1, out=t1)
        np.exp(t1, out=t1)
        t1 *= self._h
        out = self.base
        for bump in t1.tolist():
            out += bump
        return np.array(out)

    def gradient(self, x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        shape = np.broadcast(x, y).shape
        gx, gy = np.zeros(shape), np.zeros(shape)
        for dx, dy, s, bump in self._bumps(x, y):
            gx -= bump * dx / (s * s)
            gy -= bump * dy / (s * s)
        return gx, gy

    def max_height(self) -> float:
        # No closed form for the peak of a sum of Gaussians: search a grid of spacing sigma_min/16 over
        # the hills' +-3 sigma box; the sampled peak is within h/2 (1/32)^2 ~ 0.05 % of the true one.
        x0, y0, _h, s = self.hills.T
        lo = np.array([np.min(x0 - 3 * s), np.min(y0 - 3 * s)])
        hi = np.array([np.max(x0 + 3 * s), np.max(y0 + 3 * s)])
        n = np.clip(np.ceil((hi - lo) / (s.min() / 16.0)).astype(int) + 1, 2, 1024)
        gx, gy = np.meshgrid(np.linspace(lo[0], hi[0], n[0]), np.linspace(lo[1], hi[1], n[1]))
        return float(max(self.height(gx, gy).max(), self.base))

    @property
    def feature_size(self) -> float:
        return float(self.hills[:, 3].min())


class _Grid:
    """Elevation samples on a square grid, bilinearly interpolated, clamped to the edge value outside.

    Row ``i``, column ``j`` of ``elevation`` is at ``(origin_x + j * cell, origin_y + i * cell)``.
    """

    def __init__(self, elevation: np.ndarray, cell_size: float, origin: tuple[float, float]) -> None:
        self.elevation = elevation
        self.cell_size = float(cell_size)
        self.origin = (float(origin[0]), float(origin[1]))
        # Per cell the bilinear coefficients (z00, a, b, c) of h = z00 + a fu + b fv + c fu fv, stored
        # row-wise so that one gather fetches all four (the evaluation is memory-bound).
        z00, z01, z10, z11 = elevation[:-1, :-1], elevation[:-1, 1:], elevation[1:, :-1], elevation[1:, 1:]
        self._coef = np.stack([z00, z01 - z00, z10 - z00, z00 - z01 - z10 + z11], axis=-1).reshape(-1, 4)

    def _locate(self, x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, ...]:
        # Returns the fractional grid coordinates u, v (unclamped), the in-cell fractions fu, fv and the
        # coefficient rows (..., 4) of the cells, the points clamped onto the grid.
        ny, nx = self.elevation.shape
        u = (np.asarray(x, float) - self.origin[0]) / self.cell_size
        v = (np.asarray(y, float) - self.origin[1]) / self.cell_size
        u, v = np.broadcast_arrays(u, v)
        uc = np.clip(u, 0.0, nx - 1)
        vc = np.clip(v, 0.0, ny - 1)
        # NaN coordinates index cell 0 but keep NaN fractions, so their height is NaN.
        j = np.minimum(np.nan_to_num(uc).astype(np.intp), nx - 2)
        i = np.minimum(np.nan_to_num(vc).astype(np.intp), ny - 2)
        return u, v, uc - j, vc - i, np.take(self._coef, i * (nx - 1) + j, axis=0)

    def height(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        _u, _v, fu, fv, q = self._locate(x, y)
        return q[..., 0] + fu * q[..., 1] + fv * (q[..., 2] + fu * q[..., 3])

    def gradient(self, x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        u, v, fu, fv, q = self._locate(x, y)
        ny, nx = self.elevation.shape
        # Outside the grid the height is the edge value, so its slope across the edge is zero.
        gx = np.where((u >= 0.0) & (u <= nx - 1), (q[..., 1] + fv * q[..., 3]) / self.cell_size, 0.0)
        gy = np.where((v >= 0.0) & (v <= ny - 1), (q[..., 2] + fu * q[..., 3]) / self.cell_size, 0.0)
        return gx, gy

    def max_height(self) -> float:
        return float(self.elevation.max())

    @property
    def feature_size(self) -> float:
        return self.cell_size


class Terrain:
    """A terrain height field ``z = h(x, y)`` in metres.

    Build one with :meth:`flat`, :meth:`hills`, :meth:`from_grid`, :meth:`from_dem_file` or
    :meth:`from_config` (the scenario's ``[terrain]`` section).

    Attributes
    ----------
    kind
        ``"flat"``, ``"hills"``, ``"grid"`` (built from an array) or ``"dem"`` (read from a file).
    """

    def __init__(self, kind: str, surface: _Surface) -> None:
        self.kind = kind
        self._surface = surface

    def __repr__(self) -> str:
        return f"Terrain(kind={self.kind!r}, max_height={self.max_height():.1f} m)"

    # ---- constructors -------------------------------------------------------------------------------

    @classmethod
    def flat(cls, elevation: float = 0.0) -> Terrain:
        """Level ground at ``elevation`` metres."""
        if not np.isfinite(elevation):
            raise ValueError(f"elevation must be finite, got {elevation}")
        return cls("flat", _Flat(elevation))

    @classmethod
    def hills(cls, hills: Sequence[Sequence[float]] | np.ndarray, base: float = 0.0) -> Terrain:
        """Build a base elevation plus Gaussian bumps ``height * exp(-((x-x0)^2 + (y-y0)^2) / (2 sigma^2))``.

        Parameters
        ----------
        hills
            One ``(x0, y0, height, sigma)`` per hill, metres; sigma > 0. Heights may be negative (hollows).
        base
            Elevation added everywhere, m.
        """
        arr = np.asarray(hills, dtype=float)
        if arr.size == 0:
            return cls("flat", _Flat(base))
        if arr.ndim != 2 or arr.shape[1] != 4:
            raise ValueError(f"hills must be a sequence of (x0, y0, height, sigma), got shape {arr.shape}")
        if not np.all(np.isfinite(arr)) or np.any(arr[:, 3] <= 0.0):
            raise ValueError("hill parameters must be finite with sigma > 0")
        return cls("hills", _Hills(arr, base))

    @classmethod
    def from_grid(
        cls, elevation: ArrayLike, cell_size: float, origin: tuple[float, float] = (0.0, 0.0)
    ) -> Terrain:
        """Bilinear terrain over a grid of elevations.

        Parameters
        ----------
        elevation
            Heights, m, shape (ny, nx) with ny, nx >= 2. Row ``i``, column ``j`` is the point
            ``(origin[0] + j * cell_size, origin[1] + i * cell_size)``: rows go +y, columns +x.
        cell_size
            Grid spacing, m.
        origin
            Position of cell (0, 0), m.
        """
        z = np.array(elevation, dtype=float)
        if z.ndim != 2 or min(z.shape) < 2:
            raise ValueError(f"elevation must be a 2-D array of at least 2 x 2 cells, got shape {z.shape}")
        if not np.all(np.isfinite(z)):
            raise ValueError(f"elevation has {int(np.sum(~np.isfinite(z)))} NaN or infinite cells")
        if not (np.isfinite(cell_size) and cell_size > 0.0):
            raise ValueError(f"cell_size must be a finite number > 0, got {cell_size}")
        return cls("grid", _Grid(z, cell_size, origin))

    @classmethod
    def from_dem_file(
        cls,
        path: str | Path,
        crop: Sequence[Sequence[int]] | None = None,
        cell_size: float | None = None,
        subtract_min: bool = True,
    ) -> Terrain:
        """Read a digital elevation model: ``.npz`` (keys ``elevation``, ``dx``, ``dy``) or GeoTIFF.

        Both formats are taken north-up in the raster convention (row 0 is the northern edge); rows are
        flipped so that the terrain's y axis points north. After cropping and flipping, grid cell (i, j)
        is at ``x = j * cell``, ``y = i * cell``: the origin is the south-west cell of the crop.

        Parameters
        ----------
        path
            File name; ``.tif``/``.tiff`` needs the optional dependency rasterio (``radarfly[dem]``).
        crop
            ``[[row0, row1], [col0, col1]]``: half-open index ranges into the file's array (as stored,
            row 0 north), or None for the whole array.
        cell_size
            Metres per cell; None uses the file's spacing, which must then be in metres.
        subtract_min
            Shift heights so the lowest cell of the crop is at 0 m.

        Raises
        ------
        ScenarioError
            On a missing or unreadable file, a missing key, a non-2-D array, a bad crop, NaN cells or an
            unusable cell size; the field is ``terrain.file``, ``terrain.crop`` or ``terrain.cell_size``.
        """
        p = Path(path)
        if not p.is_file():
            raise ScenarioError("terrain.file", f"DEM file not found: {p}")
        suffix = p.suffix.lower()
        if suffix == ".npz":
            z, spacing, angular = _read_npz(p)
        elif suffix in (".tif", ".tiff"):
            z, spacing, angular = _read_geotiff(p)
        else:
            raise ScenarioError("terrain.file", f"unsupported DEM format {suffix!r}: use .npz, .tif or .tiff")
        z = _crop(z, crop)[::-1]  # north-up: the file's first row becomes the largest y
        if not np.all(np.isfinite(z)):
            bad = int(np.sum(~np.isfinite(z)))
            raise ScenarioError("terrain.file", f"{bad} NaN / no-data cells in the (cropped) elevation")
        cell = _cell_size(cell_size, spacing, angular)
        if subtract_min:
            z = z - z.min()
        return cls("dem", _Grid(np.ascontiguousarray(z), cell, (0.0, 0.0)))

    @classmethod
    def from_config(cls, cfg: Mapping[str, Any] | ScenarioTerrain) -> Terrain:
        """Build from the scenario's ``[terrain]`` section (a ``TerrainConfig`` or a plain mapping)."""
        table = cfg if isinstance(cfg, Mapping) else cfg.model_dump()
        kind = table.get("kind", "flat")
        elevation = float(table.get("elevation", 0.0))
        if kind == "flat":
            return cls.flat(elevation)
        if kind == "hills":
            hills = [
                (_get(h, "x"), _get(h, "y"), _get(h, "height"), _get(h, "sigma"))
                for h in _get(table, "hills")
            ]
            return cls.hills(hills, base=elevation)
        if kind == "dem":
            if table.get("resolution") is not None:  # a GeoTIFF reprojected onto the local frame
                from radarfly.world.geotiff import reproject_dem

                placement = table.get("_placement") if isinstance(cfg, Mapping) else cfg._placement
                return cls("dem", _Grid(*reproject_dem(table, placement)))
            return cls.from_dem_file(
                _get(table, "file"),
                crop=table.get("crop"),
                cell_size=table.get("cell_size"),
                subtract_min=bool(table.get("subtract_min", True)),
            )
        raise ScenarioError("terrain.kind", f"must be 'flat', 'hills' or 'dem', got {kind!r}")

    # ---- queries ------------------------------------------------------------------------------------

    def height(self, x: ArrayLike, y: ArrayLike) -> np.ndarray:
        """Terrain height at ``(x, y)``, m; arrays broadcast together, a scalar gives a 0-d array."""
        return self._surface.height(np.asarray(x, dtype=float), np.asarray(y, dtype=float))

    def gradient(self, x: ArrayLike, y: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
        """Slopes ``(dh/dx, dh/dy)`` at ``(x, y)``, m/m.

        Analytic for flat and hills; for grids the exact gradient of the bilinear interpolant (constant
        across a cell in the direction it differentiates; zero across the grid's edge, where the height is
        clamped). On a cell boundary the cell with the larger index is used.
        """
        return self._surface.gradient(np.asarray(x, dtype=float), np.asarray(y, dtype=float))

    def max_height(self) -> float:
        """Highest terrain point, m (for hills to within 0.05 % of the bumps' height)."""
        return self._surface.max_height()

    @property
    def feature_size(self) -> float:
        """Horizontal length over which the height can change shape, m.

        The cell size of a grid, the smallest sigma of the hills, infinite for flat ground. Line-of-sight
        sampling and the radars' horizon tables choose their resolution from it.
        """
        return self._surface.feature_size

    @property
    def fingerprint(self) -> str:
        """Hex digest (BLAKE2b, 128 bits) of what ``height`` depends on: the kind of surface and its numbers.

        Flat: the elevation; hills: the (K, 4) hill array and the base; grids: the elevation array, cell
        size and origin. Two terrains with equal fingerprints give equal heights everywhere, so it keys the
        on-disk horizon-table cache (:mod:`radarfly.world.table_cache`). Computed once per terrain.
        """
        cached = self.__dict__.get("_fingerprint")
        if cached is None:
            s = self._surface
            h = hashlib.blake2b(type(s).__name__.encode(), digest_size=16)
            if isinstance(s, _Flat):
                h.update(np.float64(s.elevation).tobytes())
            elif isinstance(s, _Hills):
                h.update(np.ascontiguousarray(s.hills, dtype=float).tobytes())
                h.update(np.float64(s.base).tobytes())
            elif isinstance(s, _Grid):
                z = np.ascontiguousarray(s.elevation, dtype=float)
                h.update(np.array(z.shape, dtype=np.int64).tobytes())
                h.update(z.tobytes())
                h.update(np.array([s.cell_size, *s.origin], dtype=float).tobytes())
            else:  # an unknown surface: no stable key, so a random one (never a cache hit)
                h.update(os.urandom(16))
            cached = self.__dict__["_fingerprint"] = h.hexdigest()
        return str(cached)

    @property
    def grid(self) -> tuple[np.ndarray, float, tuple[float, float]] | None:
        """``(elevation (ny, nx) m, cell_size m, origin m)`` for grid and DEM terrain, else None."""
        s = self._surface
        return (s.elevation, s.cell_size, s.origin) if isinstance(s, _Grid) else None

    def sample(
        self, bounds: ArrayLike, shape: tuple[int, int] = (256, 256)
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Heights on a regular grid over ``bounds``: ``(X, Y, H)``, each of ``shape`` = (ny, nx), m.

        ``bounds`` is ``[[xmin, xmax], [ymin, ymax], ...]`` (extra rows ignored); row 0 is at ymin, so
        ``imshow(H, origin="lower", extent=(xmin, xmax, ymin, ymax))`` shows it north-up.
        """
        b = np.asarray(bounds, dtype=float)
        xs = np.linspace(b[0, 0], b[0, 1], shape[1])
        ys = np.linspace(b[1, 0], b[1, 1], shape[0])
        gx, gy = np.meshgrid(xs, ys)
        return gx, gy, self.height(gx, gy)


def _get(cfg: Mapping[str, _T], name: str) -> _T:
    """The required key ``name`` of a ``[terrain]`` table (ScenarioError naming it when missing)."""
    if name not in cfg:
        raise ScenarioError(f"terrain.{name}", "required key is missing")
    return cfg[name]


def _read_npz(path: Path) -> tuple[np.ndarray, float | None, bool]:
    """Elevation array, spacing (None if absent) and whether the spacing looks angular (degrees)."""
    try:
        with np.load(path, allow_pickle=False) as data:
            if "elevation" not in data.files:
                raise ScenarioError(
                    "terrain.file", f"{path.name} has no 'elevation' array (keys: {data.files})"
                )
            z = np.array(data["elevation"], dtype=float)
            dx = float(data["dx"]) if "dx" in data.files else None
            dy = float(data["dy"]) if "dy" in data.files else None
    except ScenarioError:
        raise
    except _UNREADABLE as exc:
        raise ScenarioError("terrain.file", f"cannot read {path.name} as .npz: {exc}") from None
    if z.ndim != 2:
        raise ScenarioError("terrain.file", f"'elevation' must be a 2-D array, got shape {z.shape}")
    if dx is not None and dy is not None and not np.isclose(dx, dy, rtol=1e-6):
        raise ScenarioError(
            "terrain.cell_size", f"file cells are not square (dx={dx}, dy={dy}): give cell_size"
        )
    spacing = dx if dx is not None else dy
    angular = spacing is not None and 0.0 < abs(spacing) < _ANGULAR_SPACING_MAX
    return z, None if spacing is None else abs(spacing), angular


def _read_geotiff(path: Path) -> tuple[np.ndarray, float | None, bool]:
    """Band 1 of a GeoTIFF (no-data as NaN), its pixel size and whether its CRS is geographic."""
    try:
        import rasterio
    except ImportError as exc:
        raise ImportError(
            "reading a GeoTIFF DEM needs the optional dependency rasterio: pip install 'radarfly[dem]'"
        ) from exc
    try:
        with rasterio.open(path) as src:
            z = src.read(1, masked=True).astype(float).filled(np.nan)
            t = src.transform
            geographic = bool(src.crs is not None and src.crs.is_geographic)
    except rasterio.errors.RasterioError as exc:
        raise ScenarioError("terrain.file", f"cannot read {path.name} as GeoTIFF: {exc}") from None
    if t.b != 0.0 or t.d != 0.0 or t.e >= 0.0:
        raise ScenarioError(
            "terrain.file", f"{path.name} is not a north-up raster (transform {tuple(t)[:6]})"
        )
    if not np.isclose(abs(t.a), abs(t.e), rtol=1e-6):
        raise ScenarioError("terrain.cell_size", f"pixels are not square ({t.a} x {-t.e}): give cell_size")
    return z, abs(t.a), geographic or abs(t.a) < _ANGULAR_SPACING_MAX


def _crop(z: np.ndarray, crop: Sequence[Sequence[int]] | None) -> np.ndarray:
    """``z[row0:row1, col0:col1]`` after checking the ranges lie inside ``z`` and keep >= 2 x 2 cells."""
    if crop is None:
        out = z
    else:
        try:
            (r0, r1), (c0, c1) = ((int(a), int(b)) for a, b in crop)
        except (TypeError, ValueError):
            raise ScenarioError(
                "terrain.crop", f"must be [[row0, row1], [col0, col1]], got {crop!r}"
            ) from None
        ny, nx = z.shape
        if not (0 <= r0 < r1 <= ny and 0 <= c0 < c1 <= nx):
            raise ScenarioError(
                "terrain.crop", f"[[{r0}, {r1}], [{c0}, {c1}]] is outside the {ny} x {nx} elevation array"
            )
        out = z[r0:r1, c0:c1]
    if min(out.shape) < 2:
        raise ScenarioError(
            "terrain.crop", f"needs at least 2 x 2 cells, got {out.shape[0]} x {out.shape[1]}"
        )
    return out


def _cell_size(cell_size: float | None, spacing: float | None, angular: bool) -> float:
    """Return the cell size in metres: the explicit one, else the file's own spacing if in metres."""
    if cell_size is not None:
        if not (np.isfinite(cell_size) and cell_size > 0.0):
            raise ScenarioError("terrain.cell_size", f"must be a finite number > 0, got {cell_size}")
        return float(cell_size)
    if spacing is None:
        raise ScenarioError("terrain.cell_size", "the file gives no spacing (dx/dy): set cell_size in metres")
    if angular:
        raise ScenarioError(
            "terrain.cell_size",
            f"the file's spacing {spacing:g} is in degrees (~{spacing * _M_PER_DEG:.1f} m north-south): "
            "set cell_size in metres",
        )
    if not spacing > 0.0:
        raise ScenarioError("terrain.cell_size", f"the file's spacing must be > 0, got {spacing}")
    return spacing
