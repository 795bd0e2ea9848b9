"""radarfly.world.geo: the local ENU frame via pyproj against the closed-form chain, the 4/3-Earth model."""

from __future__ import annotations

import math

import numpy as np
import pytest

from radarfly.world.geo import (
    EARTH_RADIUS_M,
    WGS84_A,
    WGS84_B,
    WGS84_E2,
    GeoFrame,
    curvature_drop,
    earth_bulge,
    ecef_to_enu,
    ecef_to_geodetic,
    effective_earth_radius,
    effective_height,
    enu_rotation,
    enu_to_geodetic_closed_form,
    geodetic_to_ecef,
    geodetic_to_enu_closed_form,
    radio_horizon,
    refracted_ray_lift,
    refraction_lift,
    slant_range,
    tangent_plane_drop,
)

pytest.importorskip("pyproj")

#: Origins: the DESIGN example, the southern hemisphere, near the antimeridian, high latitude, the equator.
ORIGINS = [
    (35.96, -83.92, 270.0),
    (-33.87, 151.21, 40.0),
    (64.5, 179.99, 1200.0),
    (78.2, 15.6, -30.0),
    (0.0, 0.0, 0.0),
]


def _square(half: float = 10_000.0, n: int = 21) -> np.ndarray:
    """A grid over a 2 half x 2 half square at three heights, local metres."""
    x = np.linspace(-half, half, n)
    xx, yy, zz = np.meshgrid(x, x, [-200.0, 0.0, 800.0], indexing="ij")
    return np.stack([xx.ravel(), yy.ravel(), zz.ravel()], axis=-1)


@pytest.mark.parametrize("origin", ORIGINS)
def test_local_geodetic_round_trip_within_a_centimetre_over_20_km(origin: tuple[float, float, float]) -> None:
    frame = GeoFrame.from_origin(origin)
    points = _square()
    lat, lon, alt = frame.to_geodetic(points)
    back = frame.to_local(lat, lon, alt)
    assert np.max(np.linalg.norm(back - points, axis=-1)) <= 0.01


@pytest.mark.parametrize("origin", ORIGINS)
def test_geodetic_local_round_trip_in_metres_on_the_ground(origin: tuple[float, float, float]) -> None:
    lat0, lon0, alt0 = origin
    frame = GeoFrame(lat0, lon0, alt0)
    # a 20 km square of geodetic points: 10 km is 0.09 deg of latitude, 0.09 / cos(lat) of longitude
    dlat = 10_000.0 / 111_000.0
    dlon = dlat / math.cos(math.radians(lat0))
    la, lo = np.meshgrid(np.linspace(lat0 - dlat, lat0 + dlat, 15), np.linspace(lon0 - dlon, lon0 + dlon, 15))
    al = alt0 + np.linspace(-100.0, 600.0, la.size).reshape(la.shape)
    lat, lon, alt = frame.to_geodetic(frame.to_local(la, lo, al))
    # the errors as ECEF distances (an independent metric: the closed-form geodetic -> ECEF)
    err = geodetic_to_ecef(lat, lon, alt) - geodetic_to_ecef(la, lo, al)
    assert np.max(np.linalg.norm(err, axis=-1)) <= 0.01


@pytest.mark.parametrize("origin", ORIGINS)
@pytest.mark.parametrize("geoid", [0.0, 31.5])
def test_pyproj_frame_matches_the_closed_form_chain_to_a_centimetre(
    origin: tuple[float, float, float], geoid: float
) -> None:
    frame = GeoFrame.from_origin(origin, geoid_height_m=geoid)
    lat0, lon0, alt0 = origin
    points = _square()
    lat, lon, alt = frame.to_geodetic(points)
    # closed form, in ellipsoidal heights h = alt + N
    closed = geodetic_to_enu_closed_form(lat, lon, alt + geoid, lat0, lon0, alt0 + geoid)
    assert np.max(np.linalg.norm(closed - points, axis=-1)) <= 0.01
    lat_c, lon_c, h_c = enu_to_geodetic_closed_form(points, lat0, lon0, alt0 + geoid)
    err = geodetic_to_ecef(lat_c, lon_c, h_c) - geodetic_to_ecef(lat, lon, alt + geoid)
    assert np.max(np.linalg.norm(err, axis=-1)) <= 0.01


def test_closed_form_ecef_at_known_points() -> None:
    assert np.allclose(geodetic_to_ecef(0.0, 0.0, 0.0), [WGS84_A, 0.0, 0.0], atol=1e-9)
    assert np.allclose(geodetic_to_ecef(0.0, 90.0, 10.0), [0.0, WGS84_A + 10.0, 0.0], atol=1e-6)
    assert np.allclose(geodetic_to_ecef(90.0, 0.0, 0.0), [0.0, 0.0, WGS84_B], atol=1e-6)
    # b = a (1 - f) and e^2 = 1 - b^2 / a^2
    assert WGS84_E2 == pytest.approx(1.0 - (WGS84_B / WGS84_A) ** 2, rel=1e-12)
    # Heikkinen's inverse reproduces the inputs
    lat = np.array([-89.0, -45.0, 0.0, 12.3, 60.0, 89.9])
    lon = np.array([-179.0, -30.0, 0.0, 45.0, 120.0, 179.5])
    h = np.array([-400.0, 0.0, 8848.0, 100.0, 2000.0, 30.0])
    la, lo, hh = ecef_to_geodetic(geodetic_to_ecef(lat, lon, h))
    assert np.allclose(la, lat, atol=1e-10) and np.allclose(lo, lon, atol=1e-10)
    assert np.allclose(hh, h, atol=1e-4)


def test_enu_axes_are_east_north_up() -> None:
    lat0, lon0, h0 = 35.96, -83.92, 270.0
    r = enu_rotation(lat0, lon0)
    assert np.allclose(r @ r.T, np.eye(3), atol=1e-15)
    assert np.linalg.det(r) == pytest.approx(1.0)
    # straight up the normal: (0, 0, H)
    up = geodetic_to_enu_closed_form(lat0, lon0, h0 + 500.0, lat0, lon0, h0)
    assert np.allclose(up, [0.0, 0.0, 500.0], atol=1e-6)
    # a small step north / east moves +y / +x
    north = geodetic_to_enu_closed_form(lat0 + 1e-4, lon0, h0, lat0, lon0, h0)
    east = geodetic_to_enu_closed_form(lat0, lon0 + 1e-4, h0, lat0, lon0, h0)
    assert north[1] > 11.0 and abs(north[0]) < 1e-6
    assert east[0] > 9.0 and abs(east[1]) < 1e-3
    # ecef_to_enu of the origin is zero
    assert np.allclose(ecef_to_enu(geodetic_to_ecef(lat0, lon0, h0), lat0, lon0, h0), 0.0, atol=1e-9)


def test_origin_maps_to_zero_and_latlon_to_xy() -> None:
    frame = GeoFrame(35.96, -83.92, 270.0)
    assert np.allclose(frame.to_local(35.96, -83.92, 270.0), 0.0, atol=1e-9)
    assert np.allclose(frame.latlon_to_xy(35.96, -83.92), 0.0, atol=1e-9)
    lat, lon, alt = frame.to_geodetic(np.zeros(3))
    assert (float(lat), float(lon), float(alt)) == pytest.approx((35.96, -83.92, 270.0), abs=1e-9)
    xy = frame.latlon_to_xy([35.96, 35.97], [-83.92, -83.92])
    assert xy.shape == (2, 2) and xy[1, 1] == pytest.approx(1110.0, rel=0.01)


def test_tangent_plane_drop_is_the_altitude_of_a_local_point() -> None:
    lat0 = 35.96
    frame = GeoFrame(lat0, -83.92, 270.0)
    d = np.array([1000.0, 5000.0, 10_000.0])
    east = np.stack([d, 0 * d, 0 * d], axis=-1)
    north = np.stack([0 * d, d, 0 * d], axis=-1)
    rise_e = frame.height_above_origin_level(east)
    rise_n = frame.height_above_origin_level(north)
    # the directional radii of curvature: prime vertical (east) and meridian (north)
    s2 = math.sin(math.radians(lat0)) ** 2
    n_radius = WGS84_A / math.sqrt(1 - WGS84_E2 * s2)
    m_radius = WGS84_A * (1 - WGS84_E2) / (1 - WGS84_E2 * s2) ** 1.5
    assert np.allclose(rise_e, tangent_plane_drop(d, n_radius), atol=5e-3)
    assert np.allclose(rise_n, tangent_plane_drop(d, m_radius), atol=5e-3)
    # the mean-radius closed form: 7.85 m at 10 km, good to 3 cm
    assert float(tangent_plane_drop(10_000.0)) == pytest.approx(7.85, abs=0.01)
    assert np.allclose(rise_e, tangent_plane_drop(d), atol=0.03)
    assert np.allclose(rise_n, tangent_plane_drop(d), atol=0.03)


def test_geoid_height_scales_horizontal_distances_by_n_over_r() -> None:
    plain = GeoFrame(35.96, -83.92, 270.0)
    shifted = GeoFrame(35.96, -83.92, 270.0, geoid_height_m=30.0)
    lat, lon, alt = plain.to_geodetic(np.array([10_000.0, 0.0, 0.0]))
    x = shifted.to_local(lat, lon, alt)
    # the same AMSL point is 30 m higher over the ellipsoid in both: the horizontal offset grows by ~N/R
    assert float(x[0]) / 10_000.0 - 1.0 == pytest.approx(30.0 / 6.38e6, rel=0.02)
    assert float(x[2]) == pytest.approx(0.0, abs=0.01)


def test_bulge_at_10_km_is_5_9_m() -> None:
    h = float(curvature_drop(10_000.0))
    assert round(h, 1) == 5.9
    assert h == pytest.approx(10_000.0**2 / (2.0 * (4.0 / 3.0) * EARTH_RADIUS_M), rel=1e-12)
    # against the exact geometry of a sphere of radius k R_e: the surface falls sqrt(R^2 + d^2) - R below
    # the tangent ray (differs from d^2 / 2R by d^4 / 8 R^3, 2 micrometres here)
    r = effective_earth_radius()
    assert r == pytest.approx(8_494_678.4, abs=1.0)
    assert h == pytest.approx(math.hypot(r, 10_000.0) - r, abs=1e-5)
    # the bulge in the middle of a 20 km path, and without refraction (k = 1)
    assert float(earth_bulge(10_000.0, 10_000.0)) == pytest.approx(h, rel=1e-12)
    assert float(curvature_drop(10_000.0, k=1.0)) == pytest.approx(7.85, abs=0.01)
    assert float(effective_height(100.0, 10_000.0)) == pytest.approx(100.0 - h)
    with pytest.raises(ValueError):
        curvature_drop(1.0, k=0.0)


def test_refraction_in_the_enu_frame_completes_the_geometric_drop_to_the_4_3_earth() -> None:
    d = np.array([1000.0, 10_000.0, 30_000.0])
    # the ENU terrain falls by the geometric drop; the refracted ray lifts; together: the 4/3-Earth drop
    # (to d^4 / 8 R^3: the drop is the exact sphere, the other two are the quadratic closed forms)
    assert np.allclose(tangent_plane_drop(d) - refraction_lift(d), curvature_drop(d), atol=1e-3)
    assert float(refraction_lift(10_000.0)) == pytest.approx(1.962, abs=1e-3)
    assert np.allclose(earth_bulge(d, d, k=1.0) - refracted_ray_lift(d, d), earth_bulge(d, d), rtol=1e-12)
    # against the exact sagitta of a circular arc of curvature (1 - 1/k) / R over a chord of length c
    rho = EARTH_RADIUS_M / (1.0 - 3.0 / 4.0)
    c = 20_000.0
    sagitta = rho - math.sqrt(rho * rho - c * c / 4.0)
    assert float(refracted_ray_lift(c / 2, c / 2)) == pytest.approx(sagitta, abs=1e-6)
    # no refraction (k = 1): rays are straight in the true geometry
    assert float(refraction_lift(10_000.0, k=1.0)) == 0.0


def test_radio_horizon_inverts_the_drop() -> None:
    heights = np.array([1.0, 10.0, 100.0, 1000.0])
    d = radio_horizon(heights)
    assert np.allclose(curvature_drop(d), heights, rtol=1e-12)
    assert float(radio_horizon(100.0)) == pytest.approx(41_220.0, rel=1e-3)
    assert float(radio_horizon(100.0, 25.0)) == pytest.approx(
        float(radio_horizon(100.0)) + float(radio_horizon(25.0)), rel=1e-12
    )


def test_slant_range_against_coordinates_on_the_effective_sphere() -> None:
    re = effective_earth_radius()
    d, h1, h2 = (
        np.array([10.0, 5_000.0, 30_000.0]),
        np.array([20.0, 100.0, 300.0]),
        np.array([5.0, 50.0, 0.0]),
    )
    theta = d / re
    p1 = np.stack([np.zeros_like(d), re + h1], axis=-1)
    p2 = np.stack([(re + h2) * np.sin(theta), (re + h2) * np.cos(theta)], axis=-1)
    assert np.allclose(slant_range(d, h1, h2), np.linalg.norm(p2 - p1, axis=-1), atol=1e-6)
    assert float(slant_range(30.0, 10.0, 50.0)) == pytest.approx(50.0, abs=1e-3)  # the flat limit


def test_ortho_crs_is_the_enu_plane_at_height_zero() -> None:
    pyproj = pytest.importorskip("pyproj")
    lat0, lon0 = 35.96, -83.92
    frame0 = GeoFrame(lat0, lon0, 0.0)
    to_ortho = pyproj.Transformer.from_crs("EPSG:4326", frame0.ortho_crs, always_xy=True)
    ground_points = _square()[::3] * np.array([1.0, 1.0, 0.0])  # the 20 km square at z = 0
    lat, lon, _ = frame0.to_geodetic(ground_points)
    x, y = to_ortho.transform(lon, lat)
    ground = frame0.to_local(lat, lon, 0.0)
    assert np.max(np.abs(np.stack([x, y], axis=-1) - ground[:, :2])) <= 1e-3
    # a frame at 300 m AMSL and points at 300 m: offsets larger by ~ h / R
    high = GeoFrame(lat0, lon0, 300.0).to_local(lat, lon, 300.0)
    far = np.hypot(x, y) > 5000.0
    ratio = np.hypot(high[far, 0], high[far, 1]) / np.hypot(x[far], y[far])
    assert np.allclose(ratio, 1.0 + 300.0 / 6.37e6, atol=2e-6)


def test_frame_rejects_bad_origins() -> None:
    with pytest.raises(ValueError, match="origin"):
        GeoFrame.from_origin([35.0, -83.0])
    with pytest.raises(ValueError, match="latitude"):
        GeoFrame(95.0, 0.0, 0.0)
    with pytest.raises(ValueError, match="finite"):
        GeoFrame(10.0, 0.0, float("nan"))
    with pytest.raises(ValueError, match="3 coordinates"):
        GeoFrame(10.0, 0.0).to_geodetic(np.zeros((4, 2)))
