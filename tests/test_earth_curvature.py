"""Earth curvature and standard refraction (the 4/3-Earth model) in line of sight and range (issue 14, 3).

Checked against closed forms: the 4/3-Earth drop d^2 / (2 k R_e) (5.9 m at 10 km), the radio horizon
sqrt(2 k R_e h_a) + sqrt(2 k R_e h_t) of a smooth sphere, the chord between two points on concentric
spheres (explicit coordinates), and the ENU convention (geometric drop minus refraction lift) against the
level one. Flat worlds are unchanged (and tests/test_golden.py).
"""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest

from radarfly.planning.validity import ValidityChecker
from radarfly.scenario import Scenario
from radarfly.world import HorizonTable, Radar, Terrain, World, line_of_sight
from radarfly.world.earth import FLAT, EarthModel, earth_model_for
from radarfly.world.geo import EARTH_RADIUS_M, tangent_plane_drop
from radarfly.world.horizon import compute_slope
from radarfly.world.table_build import build_tables

K = 4.0 / 3.0
KR = K * EARTH_RADIUS_M
LEVEL = EarthModel.standard("level")
ENU = EarthModel.standard("enu")


def horizon_closed_form(h_a: float, h_t: float) -> float:
    return math.sqrt(2.0 * KR * h_a) + math.sqrt(2.0 * KR * h_t)


def test_bulge_is_5_9_m_at_10_km() -> None:
    closed = 10_000.0**2 / (2.0 * KR)
    assert closed == pytest.approx(5.886, abs=1e-3)
    assert float(LEVEL.drop(10_000.0, 0.0)) == pytest.approx(closed, rel=1e-12)
    assert float(LEVEL.drop(6_000.0, 8_000.0)) == pytest.approx(closed, rel=1e-12)
    # exact geometry: a horizontal ray from the surface of the sphere of radius k R_e, at arc length d
    theta = 10_000.0 / KR
    exact = KR / math.cos(theta) - KR  # height of the ray above the sphere at angle theta
    assert float(LEVEL.drop(10_000.0, 0.0)) == pytest.approx(exact, abs=1e-5)
    # the table's masking ray over flat ground bends by the same amount
    radar = Radar("r", 0.0, 0.0, 4_000.0, mast=0.0).bind(Terrain.flat(), earth=LEVEL)
    assert radar.horizon is not None
    # (within the first range bin: the steepest ground sample is the nearest, c r_1 below the horizontal)
    tol = 1.001 * LEVEL.lowering * 10_000.0 * radar.horizon.range_step
    assert float(radar.horizon.mask_height(10_000.0, 0.0)) == pytest.approx(closed, abs=tol)


@pytest.mark.parametrize(("h_a", "h_t"), [(10.0, 50.0), (30.0, 5.0)])
def test_smooth_sphere_hides_beyond_the_radio_horizon(h_a: float, h_t: float) -> None:
    d_h = horizon_closed_form(h_a, h_t)  # 42.2 km and 31.8 km
    ground = Terrain.flat()
    radar = Radar("r", 0.0, 0.0, d_h / 2.0, mast=h_a).bind(ground, earth=LEVEL)
    world = World(ground, [radar], [[-1, 6e4], [-1, 1], [0, 100]], earth=LEVEL)
    assert world.radars[0] is radar  # bound with the same Earth: not rebound
    az = np.radians(37.0)
    u = np.array([np.cos(az), np.sin(az), 0.0])

    def at(d: float) -> np.ndarray:
        return d * u + np.array([0.0, 0.0, h_t])

    # the table: visible inside the horizon, hidden beyond it; the boundary within 1 m of the closed form
    lo, hi = d_h - 2_000.0, d_h + 2_000.0
    assert radar.visible(at(lo)) and not radar.visible(at(hi))
    for _ in range(40):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if radar.visible(at(mid)) else (lo, mid)
    assert lo == pytest.approx(d_h, abs=1.0)
    # the exact ray march agrees 20 m either side, and so does the flat Earth's (visible everywhere)
    pts = np.array([at(d_h - 20.0), at(d_h + 20.0)])
    assert line_of_sight(Terrain.flat(), radar.antenna, pts, lowering=LEVEL.lowering).tolist() == [
        True,
        False,
    ]
    assert line_of_sight(Terrain.flat(), radar.antenna, pts).tolist() == [True, True]
    assert world.visible(pts)[:, 0].tolist() == [True, False]


def test_enu_heights_give_the_same_horizon() -> None:
    # A terrain in ENU coordinates (a reprojected GeoTIFF): the sphere falls below the tangent plane by
    # the geometric drop; the ENU model (refraction only) must put the horizon where the level model does.
    cell, half = 100.0, 24_000.0
    xs = np.arange(-half, half + cell, cell)
    gx, gy = np.meshgrid(xs, xs)
    z = -tangent_plane_drop(np.hypot(gx, gy))
    terrain = Terrain.from_grid(z, cell, origin=(-half, -half))
    h_a, h_t = 8.0, 6.0
    d_h = horizon_closed_form(h_a, h_t)  # 21.7 km
    radar = Radar("r", 0.0, 0.0, 9_000.0, mast=h_a).bind(terrain, n_azimuth=64, earth=ENU)
    d = np.array([d_h - 60.0, d_h + 60.0])
    az = np.radians(20.0)
    pts = np.stack([d * np.cos(az), d * np.sin(az), h_t - tangent_plane_drop(d)], axis=-1)
    assert radar.visible(pts).tolist() == [True, False]
    assert line_of_sight(terrain, radar.antenna, pts, lowering=ENU.lowering).tolist() == [True, False]
    # without refraction the geometric horizon is nearer: sqrt(2 R h_a) + sqrt(2 R h_t) = 18.8 km
    assert line_of_sight(terrain, radar.antenna, pts[:1]).tolist() == [False]


def test_slant_range_is_the_chord_in_the_curved_geometry() -> None:
    rng = np.random.default_rng(3)
    d = rng.uniform(0.0, 50_000.0, 200)
    az = rng.uniform(0.0, 2 * np.pi, 200)
    zp = rng.uniform(0.0, 3_000.0, 200)
    radar = Radar("r", 100.0, -50.0, 5_000.0, mast=12.0).bind(Terrain.flat(20.0), earth=LEVEL)
    pts = np.stack([100.0 + d * np.cos(az), -50.0 + d * np.sin(az), zp], axis=-1)
    # independent: explicit coordinates in the plane of the great circle, radius R_e + z
    za = 32.0
    theta = d / EARTH_RADIUS_M
    ra, rp = EARTH_RADIUS_M + za, EARTH_RADIUS_M + zp
    chord = np.hypot(rp * np.sin(theta), rp * np.cos(theta) - ra)
    assert np.allclose(radar.distance(pts), chord, rtol=0.0, atol=1e-6)
    # longer than the flat distance; a level path: the chord 2 (R_e + z) sin(d / (2 R_e)), +4.9 cm at 10 km
    flat = np.linalg.norm(pts - radar.antenna, axis=-1)
    assert np.all(radar.distance(pts) >= flat - 1e-9)
    level = float(radar.distance(np.array([10_000.0 + 100.0, -50.0, 32.0])))
    chord_level = 2.0 * (EARTH_RADIUS_M + 32.0) * math.sin(5_000.0 / EARTH_RADIUS_M)
    assert level == pytest.approx(chord_level, abs=1e-6)
    assert level - 10_000.0 == pytest.approx(0.0492, abs=1e-4)
    # ENU heights: the range is Euclidean (true geometry)
    enu = Radar("r", 100.0, -50.0, 5_000.0, mast=12.0).bind(Terrain.flat(20.0), earth=ENU)
    assert np.allclose(enu.distance(pts), flat, rtol=0.0, atol=1e-9)


def hills_world(earth: EarthModel) -> World:
    terrain = Terrain.hills([(1_500.0, 0.0, 60.0, 300.0), (-800.0, 900.0, 45.0, 250.0)])
    radars = [Radar("a", 0.0, 0.0, 2_500.0, mast=5.0), Radar("b", 2_800.0, 600.0, 2_000.0, mast=5.0)]
    return World(terrain, radars, [[-3_000, 4_000], [-2_000, 3_000], [0, 300]], earth=earth)


def test_planner_checker_agrees_with_the_world_bit_for_bit() -> None:
    world = hills_world(LEVEL)
    rng = np.random.default_rng(0)
    pts = rng.uniform([-2_900, -1_900, 0], [3_900, 2_900, 120], size=(4_000, 3))
    checker = ValidityChecker(world, clearance=0.0, margin=0.0)
    ground = world.terrain.height(pts[:, 0], pts[:, 1])
    above = pts[:, 2] > ground
    expected = world.detected(pts) | ~above
    assert np.array_equal(checker.invalid(pts) & above, expected & above)
    assert np.array_equal(checker.exposure(pts), world.exposure(pts))
    # the curvature matters here: some points change side against the flat world
    flat = hills_world(FLAT)
    assert np.count_nonzero(world.visible(pts) != flat.visible(pts)) > 0


def test_tables_keys_and_parallel_build_carry_the_curvature(tmp_path: object) -> None:
    terrain = Terrain.hills([(500.0, 0.0, 40.0, 200.0)])
    flat_t = Radar("a", 0.0, 0.0, 400.0).bind(terrain).horizon
    curved = Radar("a", 0.0, 0.0, 400.0).bind(terrain, earth=LEVEL).horizon
    assert isinstance(flat_t, HorizonTable) and isinstance(curved, HorizonTable)
    assert flat_t.cache_key != curved.cache_key
    assert flat_t.lowering == 0.0 and curved.lowering == LEVEL.lowering
    # flat: the slope is the one of the layout without any Earth model
    plain = compute_slope(terrain, flat_t.antenna, flat_t.azimuths, flat_t.ranges)
    assert np.array_equal(flat_t.slope, plain)
    # curved, computed on 2 worker processes: the same as in this process, and lower than flat
    tables = [
        Radar(n, x, 0.0, 400.0).bind(terrain, earth=LEVEL).horizon for n, x in (("b", 50.0), ("c", -90.0))
    ]
    ready = [t for t in tables if t is not None]
    build_tables(ready, workers=2)
    for t in ready:
        here = compute_slope(t.terrain, t.antenna, t.azimuths, t.ranges, t.lowering)
        assert np.array_equal(t.slope, here)
    assert np.all(curved.slope <= flat_t.slope + 1e-15)
    assert np.any(curved.slope < flat_t.slope)


def test_the_scenario_switch_and_its_default() -> None:
    def scn(world: dict, geo: bool, terrain: dict | None = None) -> SimpleNamespace:
        return SimpleNamespace(
            world=SimpleNamespace(**world),
            geo=SimpleNamespace(origin=(35.0, -83.0, 200.0)) if geo else None,
            terrain=SimpleNamespace(**(terrain or {"kind": "flat", "resolution": None})),
        )

    assert earth_model_for(scn({}, geo=False)) == FLAT
    assert earth_model_for(scn({"earth_curvature": None}, geo=True)) == LEVEL
    assert earth_model_for(scn({"earth_curvature": False}, geo=True)) == FLAT
    assert earth_model_for(scn({"earth_curvature": True}, geo=False)) == LEVEL
    geotiff = {"kind": "dem", "resolution": 30.0}
    assert earth_model_for(scn({"earth_curvature": None}, geo=True, terrain=geotiff)) == ENU
    # the consistency of the two conventions: geometric drop minus refraction lift = the 4/3-Earth drop
    d = 10_000.0
    assert float(tangent_plane_drop(d)) + float(ENU.drop(d, 0.0)) == pytest.approx(
        float(LEVEL.drop(d, 0.0)), abs=1e-4
    )


def test_a_scenario_file_turns_it_on_with_geo_only() -> None:
    base = {
        "world": {"bounds": [[0, 1000], [0, 1000], [0, 200]]},
        "terrain": {"kind": "flat"},
        "radars": [{"position": [500, 500], "range": 200}],
        "mission": {"start": [50, 50, 20], "goal": [950, 950, 20]},
    }
    assert World.from_scenario(Scenario.from_dict(base)).earth == FLAT
    geo = Scenario.from_dict({**base, "geo": {"origin": [35.9, -83.9, 270.0]}})
    assert World.from_scenario(geo).earth == LEVEL
    off = {
        **base,
        "geo": {"origin": [35.9, -83.9, 270.0]},
        "world": {**base["world"], "earth_curvature": False},
    }
    assert World.from_scenario(Scenario.from_dict(off)).earth == FLAT
