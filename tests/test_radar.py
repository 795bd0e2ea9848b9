"""Radar detection probability (validated against published forms) and terrain masking (fast vs exact)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from scipy.optimize import brentq
from scipy.stats import ncx2

from radarfly.world import HorizonTable, Radar, Terrain, line_of_sight, pd_from_snr, snr_for_pd

ROOT = Path(__file__).resolve().parents[1]
JACKSBORO = ROOT / "scenarios" / "data" / "jacksboro_fault_dem.npz"
HILLS = [(300.0, 600.0, 120.0, 120.0), (650.0, 350.0, 100.0, 100.0), (700.0, 750.0, 80.0, 90.0)]


def marcum_pd(snr: np.ndarray, pfa: float) -> np.ndarray:
    """Exact single-pulse Swerling-0 Pd: Marcum Q1(sqrt(2 SNR), sqrt(-2 ln Pfa)) as a noncentral chi^2."""
    return ncx2.sf(-2.0 * np.log(pfa), df=2, nc=2.0 * snr)


def albersheim_snr_db(pd: float, pfa: float, n_pulses: int = 1) -> float:
    """Albersheim's equation: single-pulse-equivalent SNR (dB) for Pd, Pfa, N non-coherent pulses."""
    a = np.log(0.62 / pfa)
    b = np.log(pd / (1.0 - pd))
    return float(
        -5.0 * np.log10(n_pulses)
        + (6.2 + 4.54 / np.sqrt(n_pulses + 0.44)) * np.log10(a + 0.12 * a * b + 1.7 * b)
    )


# ---- detection probability ----------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("pd", "pfa", "radius"), [(0.9, 1e-6, 220.0), (0.5, 1e-4, 80.0), (0.99, 1e-8, 1500.0)]
)
def test_pd_at_coverage_radius_equals_pd_at_range(pd, pfa, radius):
    radar = Radar("R", 0.0, 0.0, radius, pd_at_range=pd, pfa=pfa)
    assert float(radar.pd(radius)) == pytest.approx(pd, abs=1e-12)
    assert float(pd_from_snr(snr_for_pd(pd, pfa), pfa)) == pytest.approx(pd, abs=1e-12)


def test_pd_decreases_with_range():
    radar = Radar("R", 0.0, 0.0, 200.0)
    r = np.linspace(1.0, 600.0, 2000)
    pd = radar.pd(r)
    assert np.all(np.diff(pd) <= 0.0)
    assert np.all(np.diff(pd)[(pd[1:] > 1e-9) & (pd[1:] < 1 - 1e-9)] < 0.0)  # strictly where resolvable
    assert float(radar.pd(0.0)) == 1.0
    assert pd[-1] < 1e-4  # Pd(3 R)
    assert float(radar.pd(radar.exposure_range)) < 1e-4


@pytest.mark.parametrize("pfa", [1e-4, 1e-6, 1e-8])
def test_north_approximation_tracks_the_exact_marcum_q(pfa):
    snr = 10.0 ** (np.linspace(0.0, 20.0, 201) / 10.0)
    assert np.max(np.abs(pd_from_snr(snr, pfa) - marcum_pd(snr, pfa))) < 0.01


def test_required_snr_agrees_with_albersheim_and_the_exact_inverse():
    # The classic figure: Pd 0.9, Pfa 1e-6, one pulse needs ~13.1 dB (Albersheim), 13.2 dB exact.
    ours = 10.0 * np.log10(snr_for_pd(0.9, 1e-6))
    assert albersheim_snr_db(0.9, 1e-6) == pytest.approx(13.1, abs=0.05)
    assert ours == pytest.approx(albersheim_snr_db(0.9, 1e-6), abs=0.15)
    for pd in (0.3, 0.5, 0.7, 0.9, 0.99):
        for pfa in (1e-4, 1e-6, 1e-7):
            ours = 10.0 * np.log10(snr_for_pd(pd, pfa))
            exact = 10.0 * np.log10(brentq(lambda s, pd=pd, pfa=pfa: marcum_pd(s, pfa) - pd, 1e-6, 1e4))
            assert ours == pytest.approx(exact, abs=0.2), (pd, pfa)
            # Albersheim's own error grows at low Pd with one pulse; above Pd 0.3 it is within 0.3 dB.
            assert ours == pytest.approx(albersheim_snr_db(pd, pfa), abs=0.3), (pd, pfa)


def test_snr_for_pd_rejects_unreachable_probabilities():
    with pytest.raises(ValueError, match="pd must lie"):
        snr_for_pd(1e-9, 1e-6)  # below Pd(SNR = 0)
    with pytest.raises(ValueError, match="pd must lie"):
        snr_for_pd(1.0, 1e-6)


# ---- the radar object ---------------------------------------------------------------------------------


def test_bind_places_the_antenna_on_the_terrain():
    terrain = Terrain.hills([(100.0, 100.0, 40.0, 30.0)], base=5.0)
    spec = Radar("R", 100.0, 100.0, 150.0, mast=12.0)
    with pytest.raises(ValueError, match="not bound"):
        _ = spec.antenna
    radar = spec.bind(terrain)
    np.testing.assert_allclose(radar.antenna, [100.0, 100.0, 57.0])
    assert radar == spec  # equality is the specification; binding adds derived state
    assert radar.horizon is not None and radar.horizon.max_range >= radar.exposure_range
    assert radar.distance([100.0, 100.0, 57.0 + 150.0]) == pytest.approx(150.0)


@pytest.mark.parametrize(
    ("kwargs", "what"),
    [
        ({"coverage_radius": -1.0}, "coverage_radius"),
        ({"mast": -2.0}, "mast"),
        ({"pfa": 0.7}, "pfa"),
        ({"pd_at_range": 1.0}, "pd_at_range"),
        ({"x": float("nan")}, "x"),
    ],
)
def test_radar_validates_its_parameters(kwargs, what):
    args = {"name": "R", "x": 0.0, "y": 0.0, "coverage_radius": 100.0} | kwargs
    with pytest.raises(ValueError, match=what):
        Radar(**args)


def test_radar_from_config_mapping_and_default_name():
    r = Radar.from_config({"position": [10.0, 20.0], "range": 300.0, "pfa": 1e-5}, index=2)
    assert (r.name, r.x, r.y, r.coverage_radius, r.mast, r.pd_at_range, r.pfa) == (
        "R3",
        10.0,
        20.0,
        300.0,
        10.0,
        0.9,
        1e-5,
    )


# ---- exact line of sight ------------------------------------------------------------------------------


def test_exact_los_over_flat_ground_and_behind_a_ridge():
    flat = Terrain.flat(0.0)
    antenna = np.array([0.0, 0.0, 10.0])
    rng = np.random.default_rng(0)
    above = np.column_stack([rng.uniform(-500, 500, (200, 2)), rng.uniform(0.1, 100, 200)])
    assert line_of_sight(flat, antenna, above).all()
    assert not line_of_sight(flat, antenna, above * [1, 1, -1]).any()  # buried points are never seen
    ridge = Terrain.hills([(200.0, 0.0, 80.0, 30.0)])
    behind = np.array([[400.0, 0.0, 5.0], [400.0, 0.0, 200.0], [0.0, 400.0, 5.0]])
    np.testing.assert_array_equal(line_of_sight(ridge, antenna, behind), [False, True, True])


# ---- horizon tables: fast path against the exact ray march ------------------------------------------


def random_points_around(terrain: Terrain, centre: tuple[float, float], radius: float, n: int, seed: int):
    rng = np.random.default_rng(seed)
    ang = rng.uniform(0.0, 2.0 * np.pi, n)
    rad = radius * np.sqrt(rng.uniform(0.0, 1.0, n))
    x, y = centre[0] + rad * np.cos(ang), centre[1] + rad * np.sin(ang)
    return np.column_stack([x, y, terrain.height(x, y) + rng.uniform(0.0, 60.0, n)])


def synthetic_dem(seed: int = 1, n: int = 140, cell: float = 5.0) -> Terrain:
    rng = np.random.default_rng(seed)
    gx, gy = np.meshgrid(np.arange(n) * cell, np.arange(n) * cell)
    z = rng.normal(0.0, 1.0, gx.shape)  # metre-scale roughness on top of the hills
    for _ in range(10):
        x0, y0 = rng.uniform(0, n * cell, 2)
        z += rng.uniform(40, 120) * np.exp(
            -((gx - x0) ** 2 + (gy - y0) ** 2) / (2 * rng.uniform(20, 70) ** 2)
        )
    return Terrain.from_grid(z, cell)


TERRAINS = {
    # name: (terrain, radar position, coverage radius, reference step (None: default), tolerance m)
    "hills": (lambda: Terrain.hills(HILLS), (500.0, 500.0), 300.0, None, 1.0),
    "synthetic_dem": (synthetic_dem, (350.0, 350.0), 250.0, 0.25, 1.0),
    # A 1 km crop of the real DEM squeezed to 10 m cells: slopes ~9x steeper than nature, a hard case.
    "jacksboro_10m": (
        lambda: Terrain.from_dem_file(JACKSBORO, crop=[[100, 200], [100, 200]], cell_size=10.0),
        (500.0, 500.0),
        300.0,
        0.25,
        1.5,
    ),
    # The crop and cell size of scenarios/jacksboro.toml (true slopes, up to ~0.7).
    "jacksboro_scenario": (
        lambda: Terrain.from_dem_file(JACKSBORO, crop=[[144, 184], [32, 72]], cell_size=83.0),
        (1620.0, 2020.0),
        600.0,
        None,
        1.0,
    ),
}


@pytest.mark.parametrize("name", list(TERRAINS))
def test_horizon_table_agrees_with_the_exact_ray_march(name):
    make, centre, radius, fine_step, tolerance = TERRAINS[name]
    terrain = make()
    radar = Radar("R", *centre, radius).bind(terrain)
    points = random_points_around(terrain, centre, 1.1 * radius, 6000, seed=7)
    fast = radar.visible(points)
    # On the DEMs the reference samples finer than its default (a quarter cell or 2 m), whose own misses
    # of thin crests would otherwise dominate the comparison.
    exact = line_of_sight(terrain, radar.antenna, points, step=fine_step)
    assert 0.1 < exact.mean() < 0.99  # the sample has both sides of the shadow boundary
    assert np.mean(fast == exact) >= 0.995
    wrong = points[fast != exact]
    # Each disagreement is within `tolerance` (vertically) of the exact shadow boundary.
    up = line_of_sight(terrain, radar.antenna, wrong + [0.0, 0.0, tolerance], step=fine_step)
    down = line_of_sight(terrain, radar.antenna, wrong - [0.0, 0.0, tolerance], step=fine_step)
    assert np.all(up & ~down), f"a disagreement farther than {tolerance} m from the shadow boundary"


def test_horizon_table_layout_and_mask_angle():
    terrain = Terrain.hills(HILLS)
    table = HorizonTable.build(terrain, (500.0, 500.0, 30.0), 400.0)
    n_az, n_r = table.slope.shape
    # Rays 4 m apart at the reach, but never fewer than min(720, rays sigma/24 apart at the reach).
    lowest = min(720, int(np.ceil(2.0 * np.pi * 400.0 / (90.0 / 24.0))))
    assert n_az == max(lowest, int(np.ceil(2.0 * np.pi * 400.0 / 4.0))) == 671
    assert table.ranges[-1] >= 400.0 and table.range_step == 2.0
    assert np.all(np.diff(table.slope, axis=1) >= 0.0)  # a cumulative maximum along every ray
    az, r = table.azimuths[5], table.ranges[40]
    assert float(table.mask_angle(az, r)) == pytest.approx(np.arctan(table.slope[5, 40]))
    # At a node the mask height is the antenna plus range times the tabulated slope.
    x, y = 500.0 + r * np.cos(az), 500.0 + r * np.sin(az)
    assert float(table.mask_height(x, y)) == pytest.approx(30.0 + r * table.slope[5, 40])


def test_shadow_margin_sign_and_gradient():
    terrain = synthetic_dem()
    radar = Radar("R", 350.0, 350.0, 250.0).bind(terrain)
    table = radar.horizon
    points = random_points_around(terrain, (350.0, 350.0), 260.0, 400, seed=8)
    margin = table.shadow_margin(points)
    np.testing.assert_array_equal(margin > 0.0, table.visible(points))
    # Keep points away from table bin edges, where the bilinear interpolant has kinks.
    dx, dy = points[:, 0] - 350.0, points[:, 1] - 350.0
    fa = np.mod(np.arctan2(dy, dx), 2 * np.pi) / (2 * np.pi / len(table.azimuths)) % 1.0
    fr = np.hypot(dx, dy) / table.range_step % 1.0
    keep = (fa > 0.05) & (fa < 0.95) & (fr > 0.05) & (fr < 0.95)
    p = points[keep]
    grad = table.shadow_margin_gradient(p)
    h = 1e-5
    for axis in range(3):
        step = np.zeros(3)
        step[axis] = h
        fd = (table.shadow_margin(p + step) - table.shadow_margin(p - step)) / (2 * h)
        np.testing.assert_allclose(grad[:, axis], fd, rtol=1e-5, atol=1e-6)


def test_beyond_the_table_the_mask_is_held_not_invented():
    terrain = Terrain.hills([(100.0, 0.0, 50.0, 10.0)])
    table = HorizonTable.build(terrain, (0.0, 0.0, 10.0), 200.0)
    far = float(table.mask_slope(0.0, 5000.0))
    assert far == pytest.approx(table.slope[0, -1])
    assert far > 0.0  # the hill's crest still masks along that ray
