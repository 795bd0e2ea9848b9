"""The scenario on the globe: WGS84 <-> the local east-north-up frame, and the 4/3-Earth model.

The local frame of a geographic scenario (issue 14, ``[geo] origin = [lat_deg, lon_deg, alt_m]``) is
east-north-up (x east, y north, z up), a Cartesian frame whose x-y plane is **tangent to the WGS84
ellipsoid** at the origin, lifted to the origin's altitude: local (0, 0, 0) is the origin, and local z is
the coordinate along the ellipsoid normal at the origin, not a height along the curved Earth. A point at
local (x, y, 0) lies *above* the curved surface of constant altitude through the origin by the tangent
plane's "drop", about d^2 / (2 R) for d = hypot(x, y) (7.85 m at 10 km, 0.80 m at 3.2 km, 8 cm at 1 km);
:func:`tangent_plane_drop` is that closed form and :meth:`GeoFrame.to_geodetic` the exact altitude.

Altitudes. ``alt`` everywhere in this module is the altitude above mean sea level (AMSL) that the scenario
and the autopilot formats use. The transformation itself works in ellipsoidal heights: ``h = alt + N``
with ``N`` the geoid undulation, a constant :attr:`GeoFrame.geoid_height_m` (default 0, no geoid grid
is bundled and none is downloaded at run time). A constant ``N`` cancels in local z; ignoring a true
``N`` of, say, 30 m scales horizontal local distances by N / R = 4.7e-6 (4.7 cm at 10 km), and the
variation of ``N`` over a 20 km mission area (well under 1 m almost everywhere) is below that again.

Two independent implementations of geodetic <-> local:

* :class:`GeoFrame` goes through pyproj (the ``geo`` extra): one PROJ pipeline
  ``axisswap -> unitconvert deg->rad -> cart (geodetic -> ECEF) -> topocentric (ECEF -> ENU)``, PROJ's own
  ``+proj=topocentric`` operation (PROJ >= 8), run forward and inverse, vectorised over arrays;
* the closed-form numpy chain :func:`geodetic_to_ecef` -> :func:`ecef_to_enu` (and back through
  :func:`enu_to_ecef` -> :func:`ecef_to_geodetic`, Heikkinen's closed-form inverse), used by the tests
  to check pyproj to 1 cm and usable where pyproj is not installed.

The 4/3-Earth model. Standard atmospheric refraction bends radar rays down with about a quarter of the
Earth's curvature; drawing the rays straight over an Earth of effective radius ``k R_e`` with k = 4/3
accounts for it. :func:`curvature_drop` (``d^2 / (2 k R_e)``, 5.9 m at 10 km), :func:`earth_bulge`,
:func:`effective_height`, :func:`radio_horizon` and :func:`slant_range` are its closed forms for heights
above the curved Earth (a flattened frame, the radar engineer's convention). In the ENU frame itself,
which is true geometry, the Earth's curvature is already in the coordinates and only refraction is left:
:func:`refraction_lift` and :func:`refracted_ray_lift`, and the range is the Euclidean distance. The
world's line of sight and range use them through :mod:`radarfly.world.earth` (docs/geo.md, "Earth
curvature in the line of sight and range").
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from functools import lru_cache
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

#: WGS84 semi-major axis (m).
WGS84_A = 6378137.0
#: WGS84 flattening.
WGS84_F = 1.0 / 298.257223563
#: WGS84 semi-minor axis (m).
WGS84_B = WGS84_A * (1.0 - WGS84_F)
#: WGS84 first eccentricity squared.
WGS84_E2 = WGS84_F * (2.0 - WGS84_F)
#: Mean Earth radius (IUGG R1, m): the R_e of the 4/3-Earth model.
EARTH_RADIUS_M = 6371008.8
#: The standard-refraction effective-radius factor k of the 4/3-Earth model.
STANDARD_REFRACTION_K = 4.0 / 3.0

FloatArray = NDArray[np.float64]


def _f(x: ArrayLike) -> FloatArray:
    return np.asarray(x, dtype=float)


# ------------------------------------------------------------------------------------------------------
# Closed-form chain (numpy only)
# ------------------------------------------------------------------------------------------------------


def geodetic_to_ecef(lat_deg: ArrayLike, lon_deg: ArrayLike, h: ArrayLike) -> FloatArray:
    """WGS84 geodetic (deg, deg, ellipsoidal height m) -> ECEF (..., 3) in metres (closed form)."""
    lat = np.radians(_f(lat_deg))
    lon = np.radians(_f(lon_deg))
    h = _f(h)
    sl, cl = np.sin(lat), np.cos(lat)
    n = WGS84_A / np.sqrt(1.0 - WGS84_E2 * sl * sl)  # prime-vertical radius of curvature
    x = (n + h) * cl * np.cos(lon)
    y = (n + h) * cl * np.sin(lon)
    z = (n * (1.0 - WGS84_E2) + h) * sl
    return np.stack(np.broadcast_arrays(x, y, z), axis=-1)


def ecef_to_geodetic(xyz: ArrayLike) -> tuple[FloatArray, FloatArray, FloatArray]:
    """ECEF (..., 3) -> WGS84 (lat deg, lon deg, ellipsoidal height m), Heikkinen's closed form.

    Exact to well under a millimetre for points near the Earth's surface (no iteration).
    """
    p3 = _f(xyz)
    x, y, z = p3[..., 0], p3[..., 1], p3[..., 2]
    a, b, e2 = WGS84_A, WGS84_B, WGS84_E2
    ep2 = (a * a - b * b) / (b * b)
    p = np.hypot(x, y)
    f_ = 54.0 * b * b * z * z
    g = p * p + (1.0 - e2) * z * z - e2 * (a * a - b * b)
    c = e2 * e2 * f_ * p * p / (g * g * g)
    s = np.cbrt(1.0 + c + np.sqrt(c * c + 2.0 * c))
    k = s + 1.0 + 1.0 / s
    pp = f_ / (3.0 * k * k * g * g)
    q = np.sqrt(1.0 + 2.0 * e2 * e2 * pp)
    r0 = -(pp * e2 * p) / (1.0 + q) + np.sqrt(
        0.5 * a * a * (1.0 + 1.0 / q) - pp * (1.0 - e2) * z * z / (q * (1.0 + q)) - 0.5 * pp * p * p
    )
    u = np.hypot(p - e2 * r0, z)
    v = np.sqrt((p - e2 * r0) ** 2 + (1.0 - e2) * z * z)
    z0 = b * b * z / (a * v)
    h = u * (1.0 - b * b / (a * v))
    lat = np.degrees(np.arctan2(z + ep2 * z0, p))
    lon = np.degrees(np.arctan2(y, x))
    return lat, lon, h


def enu_rotation(lat0_deg: float, lon0_deg: float) -> FloatArray:
    """The 3x3 rotation whose rows are the east, north and up unit vectors at (lat0, lon0), in ECEF."""
    lat, lon = np.radians(lat0_deg), np.radians(lon0_deg)
    sl, cl, so, co = np.sin(lat), np.cos(lat), np.sin(lon), np.cos(lon)
    return np.array([[-so, co, 0.0], [-sl * co, -sl * so, cl], [cl * co, cl * so, sl]])


def ecef_to_enu(xyz: ArrayLike, lat0_deg: float, lon0_deg: float, h0: float) -> FloatArray:
    """ECEF (..., 3) -> ENU (..., 3) at the origin (lat0, lon0, ellipsoidal height h0)."""
    origin = geodetic_to_ecef(lat0_deg, lon0_deg, h0)
    return (_f(xyz) - origin) @ enu_rotation(lat0_deg, lon0_deg).T


def enu_to_ecef(enu: ArrayLike, lat0_deg: float, lon0_deg: float, h0: float) -> FloatArray:
    """ENU (..., 3) at the origin (lat0, lon0, ellipsoidal height h0) -> ECEF (..., 3)."""
    origin = geodetic_to_ecef(lat0_deg, lon0_deg, h0)
    return _f(enu) @ enu_rotation(lat0_deg, lon0_deg) + origin


def geodetic_to_enu_closed_form(
    lat_deg: ArrayLike, lon_deg: ArrayLike, h: ArrayLike, lat0_deg: float, lon0_deg: float, h0: float
) -> FloatArray:
    """Geodetic -> ENU (..., 3) through the closed-form chain (ellipsoidal heights both sides)."""
    return ecef_to_enu(geodetic_to_ecef(lat_deg, lon_deg, h), lat0_deg, lon0_deg, h0)


def enu_to_geodetic_closed_form(
    enu: ArrayLike, lat0_deg: float, lon0_deg: float, h0: float
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """ENU (..., 3) -> geodetic (lat deg, lon deg, ellipsoidal height m) through the closed-form chain."""
    return ecef_to_geodetic(enu_to_ecef(enu, lat0_deg, lon0_deg, h0))


# ------------------------------------------------------------------------------------------------------
# The scenario's frame, through pyproj
# ------------------------------------------------------------------------------------------------------


def require_pyproj() -> Any:
    """The pyproj module, or an ImportError that names the extra to install."""
    try:
        import pyproj
    except ImportError as exc:  # pragma: no cover - the geo extra is installed in the tests
        raise ImportError("geographic scenarios need pyproj: pip install 'radarfly[geo]'") from exc
    return pyproj


@lru_cache(maxsize=32)
def _transformer_for(pipeline: str) -> Any:
    return require_pyproj().Transformer.from_pipeline(pipeline)


@dataclass(frozen=True)
class GeoFrame:
    """The local east-north-up frame of a geographic scenario, tangent to WGS84 at its origin.

    ``lat_deg``, ``lon_deg``: the origin (WGS84 degrees); ``alt_m``: the altitude AMSL of local z = 0;
    ``geoid_height_m``: the geoid undulation N at the origin (ellipsoidal height = AMSL + N; default 0,
    see the module docstring). Conversions go through one PROJ ``topocentric`` pipeline.
    """

    lat_deg: float
    lon_deg: float
    alt_m: float = 0.0
    geoid_height_m: float = 0.0

    def __post_init__(self) -> None:
        if not -90.0 < float(self.lat_deg) < 90.0:
            raise ValueError(f"[geo] origin latitude {self.lat_deg} is not in (-90, 90) degrees")
        if not -180.0 <= float(self.lon_deg) <= 360.0:
            raise ValueError(f"[geo] origin longitude {self.lon_deg} is not in [-180, 360] degrees")
        for name in ("lat_deg", "lon_deg", "alt_m", "geoid_height_m"):
            if not np.isfinite(float(getattr(self, name))):
                raise ValueError(f"[geo] origin {name} must be finite, got {getattr(self, name)}")

    @classmethod
    def from_origin(cls, origin: Sequence[float], geoid_height_m: float = 0.0) -> GeoFrame:
        """The frame of a ``[geo] origin = [lat_deg, lon_deg, alt_m]`` table entry."""
        values = [float(v) for v in origin]
        if len(values) != 3:
            raise ValueError(f"[geo] origin must be [lat_deg, lon_deg, alt_m], got {list(origin)}")
        return cls(values[0], values[1], values[2], geoid_height_m)

    @property
    def origin(self) -> tuple[float, float, float]:
        """``(lat_deg, lon_deg, alt_m)``, as the ``[geo]`` table spells it."""
        return (float(self.lat_deg), float(self.lon_deg), float(self.alt_m))

    @property
    def ellipsoidal_height_m(self) -> float:
        """The WGS84 ellipsoidal height of local z = 0 (alt + N)."""
        return float(self.alt_m) + float(self.geoid_height_m)

    @property
    def pipeline(self) -> str:
        """The PROJ pipeline string: geodetic (lat, lon deg, h m) -> local ENU (m)."""
        return (
            "+proj=pipeline +step +proj=axisswap +order=2,1"
            " +step +proj=unitconvert +xy_in=deg +xy_out=rad"
            " +step +proj=cart +ellps=WGS84"
            f" +step +proj=topocentric +ellps=WGS84 +lat_0={float(self.lat_deg)!r}"
            f" +lon_0={float(self.lon_deg)!r} +h_0={self.ellipsoidal_height_m!r}"
        )

    @property
    def ortho_crs(self) -> str:
        """The PROJ string of the ellipsoidal orthographic projection at the origin (EPSG method 9840).

        Its (x, y) of a point on the ellipsoid (height 0) are that point's east and north in the ENU
        frame of the same origin at height 0; a frame and points at height h see horizontal offsets
        larger by about h / R (0.47 m at 10 km for h = 300 m), see docs/geo.md. A CRS that rasterio's
        reprojection accepts, for a terrain grid aligned with the local x, y.
        """
        return (
            f"+proj=ortho +lat_0={float(self.lat_deg)!r} +lon_0={float(self.lon_deg)!r}"
            " +ellps=WGS84 +units=m +no_defs"
        )

    def _transformer(self) -> Any:
        return _transformer_for(self.pipeline)

    def to_local(self, lat_deg: ArrayLike, lon_deg: ArrayLike, alt_m: ArrayLike) -> FloatArray:
        """WGS84 (lat, lon deg; altitude AMSL m) -> local ENU points (..., 3), broadcast over the inputs."""
        lat, lon, alt = np.broadcast_arrays(_f(lat_deg), _f(lon_deg), _f(alt_m))
        h = alt + float(self.geoid_height_m)
        e, n, u = self._transformer().transform(lat.ravel(), lon.ravel(), h.ravel())
        out = np.stack([np.asarray(e), np.asarray(n), np.asarray(u)], axis=-1)
        return out.reshape(lat.shape + (3,))

    def to_geodetic(self, points: ArrayLike) -> tuple[FloatArray, FloatArray, FloatArray]:
        """Local ENU points (..., 3) -> (lat deg, lon deg, altitude AMSL m), each of shape (...)."""
        p = _f(points)
        if p.shape[-1] != 3:
            raise ValueError(f"local points must have 3 coordinates (x, y, z), got shape {p.shape}")
        flat = p.reshape(-1, 3)
        lat, lon, h = self._transformer().transform(flat[:, 0], flat[:, 1], flat[:, 2], direction="INVERSE")
        shape = p.shape[:-1]
        alt = np.asarray(h, dtype=float) - float(self.geoid_height_m)
        return (
            np.asarray(lat, dtype=float).reshape(shape),
            np.asarray(lon, dtype=float).reshape(shape),
            alt.reshape(shape),
        )

    def latlon_to_xy(self, lat_deg: ArrayLike, lon_deg: ArrayLike) -> FloatArray:
        """The local (x, y) (..., 2) of points given as ``latlon`` at the origin's altitude.

        For positions whose height the scenario gives separately (above ground level): x, y are the
        horizontal ENU coordinates of the point at altitude ``alt_m`` (a height difference of dz moves
        x, y by about dz * d / R, 1.6 mm per 1 km of height at 10 km from the origin).
        """
        return self.to_local(lat_deg, lon_deg, self.alt_m)[..., :2]

    def height_above_origin_level(self, points: ArrayLike) -> FloatArray:
        """Altitude AMSL of local points minus the origin's altitude: z plus the tangent plane's drop."""
        return self.to_geodetic(points)[2] - float(self.alt_m)


# ------------------------------------------------------------------------------------------------------
# Curvature: the tangent plane, and the 4/3-Earth model of standard refraction
# ------------------------------------------------------------------------------------------------------


def tangent_plane_drop(distance_m: ArrayLike, radius_m: float = EARTH_RADIUS_M) -> FloatArray:
    """How far the curved Earth falls below the local tangent plane at horizontal distance d.

    Exact on a sphere of radius R (``sqrt(R^2 + d^2) - R``, ~ d^2 / (2 R): 7.85 m at 10 km); the
    ellipsoid's radius of curvature varies by +-0.3 % with direction, so this is good to ~2 cm at 10 km.
    """
    d = _f(distance_m)
    return np.hypot(radius_m, d) - radius_m


def effective_earth_radius(k: float = STANDARD_REFRACTION_K, radius_m: float = EARTH_RADIUS_M) -> float:
    """The effective Earth radius k R_e, over which radar rays are straight (8 495 km for k = 4/3)."""
    if not k > 0.0:
        raise ValueError(f"the refraction factor k must be positive, got {k}")
    return float(k) * float(radius_m)


def curvature_drop(
    distance_m: ArrayLike, k: float = STANDARD_REFRACTION_K, radius_m: float = EARTH_RADIUS_M
) -> FloatArray:
    """The line-of-sight height correction h = d^2 / (2 k R_e) at ground distance d (5.9 m at 10 km).

    How far the effective Earth's surface falls below a horizontal ray from the radar at distance d.
    """
    d = _f(distance_m)
    return d * d / (2.0 * effective_earth_radius(k, radius_m))


def earth_bulge(
    d1_m: ArrayLike, d2_m: ArrayLike, k: float = STANDARD_REFRACTION_K, radius_m: float = EARTH_RADIUS_M
) -> FloatArray:
    """The height of the effective Earth above the chord between two surface points, at a profile point.

    ``d1 d2 / (2 k R_e)`` for a point d1 from one end and d2 from the other (the path-profile bulge:
    5.9 m in the middle of a 20 km path). Adding it to the terrain profile lets the ray be drawn as a
    straight line between the two ends' heights.
    """
    return _f(d1_m) * _f(d2_m) / (2.0 * effective_earth_radius(k, radius_m))


def effective_height(
    height_m: ArrayLike,
    distance_m: ArrayLike,
    k: float = STANDARD_REFRACTION_K,
    radius_m: float = EARTH_RADIUS_M,
) -> FloatArray:
    """A height above the curved Earth expressed in the radar's flat frame: h - d^2 / (2 k R_e).

    With every height (terrain and target) so lowered by its ground distance d from the radar, the
    refracted ray of the 4/3-Earth model is the straight segment of the flat frame.
    """
    return _f(height_m) - curvature_drop(distance_m, k, radius_m)


def refraction_lift(
    distance_m: ArrayLike, k: float = STANDARD_REFRACTION_K, radius_m: float = EARTH_RADIUS_M
) -> FloatArray:
    """In the true-geometry (ENU) frame: the height shift d^2 (1 - 1/k) / (2 R_e) that straightens rays.

    The ENU frame already holds the Earth's curvature (the terrain falls by :func:`tangent_plane_drop`),
    so only refraction is left: a refracted ray curves down with curvature (1 - 1/k) / R_e (1 / (4 R_e)
    for k = 4/3). Raising every height (terrain and target) by this amount at its ground distance d from
    the radar makes that ray the straight segment; 1.96 m at 10 km. Drop (7.85 m) minus this lift is the
    4/3-Earth :func:`curvature_drop` (5.89 m).
    """
    d = _f(distance_m)
    return d * d * (1.0 - 1.0 / float(k)) / (2.0 * float(radius_m))


def refracted_ray_lift(
    d1_m: ArrayLike, d2_m: ArrayLike, k: float = STANDARD_REFRACTION_K, radius_m: float = EARTH_RADIUS_M
) -> FloatArray:
    """How far a refracted ray lies above the straight chord, in the true-geometry (ENU) frame.

    ``d1 d2 (1 - 1/k) / (2 R_e)`` at a point d1 from one end and d2 from the other (the sagitta of the
    ray's arc of curvature (1 - 1/k) / R_e; 1.96 m in the middle of a 20 km path for k = 4/3).
    """
    return _f(d1_m) * _f(d2_m) * (1.0 - 1.0 / float(k)) / (2.0 * float(radius_m))


def radio_horizon(
    antenna_height_m: ArrayLike,
    target_height_m: ArrayLike = 0.0,
    k: float = STANDARD_REFRACTION_K,
    radius_m: float = EARTH_RADIUS_M,
) -> FloatArray:
    """The greatest ground distance at which a smooth Earth does not hide the target.

    ``sqrt(2 k R_e h1) + sqrt(2 k R_e h2)`` (heights above the surface under each; 4.12 km per sqrt(m)).
    """
    rr = 2.0 * effective_earth_radius(k, radius_m)
    h1 = np.maximum(_f(antenna_height_m), 0.0)
    h2 = np.maximum(_f(target_height_m), 0.0)
    return np.sqrt(rr * h1) + np.sqrt(rr * h2)


def slant_range(
    ground_distance_m: ArrayLike,
    h1_m: ArrayLike,
    h2_m: ArrayLike,
    k: float = STANDARD_REFRACTION_K,
    radius_m: float = EARTH_RADIUS_M,
) -> FloatArray:
    """The straight-ray range between two points at heights h1, h2 over a sphere of radius k R_e.

    The points are a great-circle (ground) distance d apart; law of cosines with the angle d / (k R_e).
    For d much less than k R_e it tends to the flat ``hypot(d, h2 - h1)``.
    """
    re = effective_earth_radius(k, radius_m)
    d = _f(ground_distance_m)
    r1 = re + _f(h1_m)
    r2 = re + _f(h2_m)
    theta = d / re
    # (r1 - r2)^2 + 2 r1 r2 (1 - cos theta), with 1 - cos written as 2 sin^2 for precision
    return np.sqrt((r1 - r2) ** 2 + 4.0 * r1 * r2 * np.sin(0.5 * theta) ** 2)
