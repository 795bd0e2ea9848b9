"""World queries: detection, exposure, per-radar values, masking switch, scenario construction."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from radarfly.world import Radar, Terrain, World, line_of_sight, pd_from_snr, snr_for_pd

ROOT = Path(__file__).resolve().parents[1]
BOUNDS = [[0.0, 1000.0], [0.0, 1000.0], [0.0, 200.0]]
HILLS = [(300.0, 600.0, 120.0, 120.0), (650.0, 350.0, 100.0, 100.0), (700.0, 750.0, 80.0, 90.0)]
RIDGE_RADARS = [  # the five radars of scenarios/ridge.toml
    Radar("R1", 250.0, 250.0, 220.0),
    Radar("R2", 500.0, 550.0, 250.0),
    Radar("R3", 800.0, 200.0, 200.0),
    Radar("R4", 450.0, 850.0, 180.0),
    Radar("R5", 850.0, 650.0, 200.0),
]


@pytest.fixture(scope="module")
def ridge_world() -> World:
    return World(Terrain.hills(HILLS), RIDGE_RADARS, BOUNDS)


def random_points(world: World, n: int, seed: int, max_agl: float = 150.0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    x, y = rng.uniform(0.0, 1000.0, n), rng.uniform(0.0, 1000.0, n)
    return np.column_stack([x, y, world.terrain.height(x, y) + rng.uniform(-5.0, max_agl, n)])


# ---- line of sight ------------------------------------------------------------------------------------


def test_ridge_blocks_a_low_point_that_flat_ground_reveals():
    radar = Radar("R", 0.0, 0.0, 400.0, mast=10.0)
    ridge = Terrain.hills([(150.0, 0.0, 60.0, 25.0)])  # a 60 m ridge half-way to the target
    target = np.array([[300.0, 0.0, 15.0]])  # inside the coverage sphere, 15 m above the ground
    masked = World(ridge, [radar], BOUNDS)
    assert masked.radar_margin(target)[0, 0] < 0.0  # inside the sphere
    assert not masked.visible(target)[0, 0]
    assert not masked.detected(target)[0]
    assert masked.exposure(target)[0] == 0.0
    assert not line_of_sight(ridge, masked.radars[0].antenna, target)[0]  # the exact reference agrees
    assert World(Terrain.flat(0.0), [radar], BOUNDS).detected(target)[0]
    assert masked.with_masking(False).detected(target)[0]
    high = np.array([[300.0, 0.0, 160.0]])  # seen over the ridge
    assert masked.detected(high)[0]


# ---- detection probability and exposure ---------------------------------------------------------------


def test_pd_at_the_coverage_radius_equals_pd_at_range(ridge_world):
    # Straight above each antenna the line of sight is always clear.
    for k, r in enumerate(ridge_world.radars):
        p = r.antenna + [0.0, 0.0, r.coverage_radius]
        assert ridge_world.per_radar_pd(p)[k] == pytest.approx(r.pd_at_range, abs=1e-12)
        assert ridge_world.detected(p)
        assert not ridge_world.detected(p + [0.0, 0.0, 1e-6]) or any(
            o.distance(p + [0.0, 0.0, 1e-6]) <= o.coverage_radius for o in ridge_world.radars if o is not r
        )


def test_exposure_combines_radars_as_independent_detections():
    # Flat ground, points well above it: every radar sees every point, so Pd_i follows from the range
    # alone and can be computed here independently of the world's code.
    radars = [
        Radar("A", 200.0, 200.0, 250.0),
        Radar("B", 500.0, 300.0, 200.0, pd_at_range=0.8, pfa=1e-5),
        Radar("C", 350.0, 600.0, 300.0, mast=20.0, pd_at_range=0.95, pfa=1e-7),
    ]
    world = World(Terrain.flat(3.0), radars, BOUNDS)
    rng = np.random.default_rng(0)
    p = np.column_stack([rng.uniform(0, 800, (3000, 2)), rng.uniform(10.0, 150.0, 3000)])
    expected = np.zeros((len(p), len(radars)))
    for k, r in enumerate(radars):
        antenna = np.array([r.x, r.y, 3.0 + r.mast])
        d = np.linalg.norm(p - antenna, axis=1)
        pd = pd_from_snr(snr_for_pd(r.pd_at_range, r.pfa) * (r.coverage_radius / d) ** 4, r.pfa)
        expected[:, k] = np.where(d <= 2.5 * r.coverage_radius, pd, 0.0)
    np.testing.assert_allclose(world.per_radar_pd(p), expected, rtol=1e-12, atol=1e-15)
    combined = 1.0 - (1.0 - expected[:, 0]) * (1.0 - expected[:, 1]) * (1.0 - expected[:, 2])
    np.testing.assert_allclose(world.exposure(p), combined, rtol=1e-12, atol=1e-15)
    assert world.exposure(p).max() > 0.99 and world.exposure(p).min() < 0.01


def test_masked_radars_contribute_nothing(ridge_world):
    p = random_points(ridge_world, 5000, seed=1)
    pd = ridge_world.per_radar_pd(p)
    seen = ridge_world.visible(p)
    assert np.all(pd[~seen] == 0.0)
    assert np.any(~seen & (ridge_world.radar_margin(p) < 0.0))  # some masked points are inside a sphere
    np.testing.assert_allclose(ridge_world.exposure(p), 1.0 - np.prod(1.0 - pd, axis=1), rtol=1e-13)


def test_detected_and_exposure_agree(ridge_world):
    p = random_points(ridge_world, 20000, seed=2)
    det = ridge_world.detected(p)
    exposure = ridge_world.exposure(p)
    pd = ridge_world.per_radar_pd(p)
    pd_at_range = np.array([r.pd_at_range for r in ridge_world.radars])
    assert 0.05 < det.mean() < 0.95
    # Detected means some radar sees the point from within R, where its Pd >= pd_at_range.
    assert np.all(exposure[det] >= pd_at_range.min() - 1e-12)
    assert np.all(np.any(pd[det] >= pd_at_range - 1e-12, axis=1))
    # Undetected means every radar is either masked (Pd 0) or farther than R (Pd < pd_at_range).
    assert np.all(pd[~det] < pd_at_range + 1e-12)
    np.testing.assert_array_equal(
        det, np.any((ridge_world.radar_margin(p) <= 0.0) & ridge_world.visible(p), axis=1)
    )
    assert np.all((exposure >= 0.0) & (exposure <= 1.0))


def test_queries_are_invariant_to_point_order_and_chunking(ridge_world):
    p = random_points(ridge_world, 70_000, seed=3)  # more than one chunk
    perm = np.random.default_rng(4).permutation(len(p))
    det, exp = ridge_world.detected(p), ridge_world.exposure(p)
    np.testing.assert_array_equal(ridge_world.detected(p[perm]), det[perm])
    np.testing.assert_array_equal(ridge_world.exposure(p[perm]), exp[perm])
    pieces = np.concatenate([ridge_world.detected(p[i : i + 997]) for i in range(0, len(p), 997)])
    np.testing.assert_array_equal(pieces, det)


def test_detected_by_the_kd_tree_equals_the_direct_test_on_the_spheres_skin(ridge_world):
    # 60k points x 5 radars: the k-d tree's path; half the points a hair inside or outside a sphere
    rng = np.random.default_rng(9)
    n = 60_000
    p = random_points(ridge_world, n, seed=8)
    k = rng.integers(0, 5, n // 2)
    u = rng.normal(size=(n // 2, 3))
    u[:, 2] = np.abs(u[:, 2])
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    radius = np.array([r.coverage_radius for r in RIDGE_RADARS])[k] + 10.0
    skin = radius * (1.0 + rng.choice([-1e-12, 0.0, 1e-12], n // 2))
    p[: n // 2] = np.array([r.antenna for r in ridge_world.radars])[k] + skin[:, None] * u
    expected = np.any((ridge_world.radar_margin(p) <= 10.0) & ridge_world.visible(p), axis=1)
    got = ridge_world.detected(p, margin=10.0)
    assert 0.1 < got.mean() < 0.9
    np.testing.assert_array_equal(got, expected)


def test_point_shapes(ridge_world):
    p = random_points(ridge_world, 12, seed=5)
    assert ridge_world.detected(p[0]).shape == ()
    assert ridge_world.exposure(p.reshape(3, 4, 3)).shape == (3, 4)
    assert ridge_world.per_radar_pd(p.reshape(3, 4, 3)).shape == (3, 4, 5)
    np.testing.assert_array_equal(ridge_world.detected(p.reshape(3, 4, 3)).ravel(), ridge_world.detected(p))
    assert ridge_world.detected(np.zeros((0, 3))).shape == (0,)
    with pytest.raises(ValueError, match=r"\(\.\.\., 3\)"):
        ridge_world.detected(np.zeros((4, 2)))


def test_margin_inflates_the_coverage_sphere(ridge_world):
    p = random_points(ridge_world, 20000, seed=6)
    plain, inflated = ridge_world.detected(p), ridge_world.detected(p, margin=25.0)
    assert np.all(inflated >= plain) and inflated.sum() > plain.sum()
    expected = np.any((ridge_world.radar_margin(p) <= 25.0) & ridge_world.visible(p), axis=1)
    np.testing.assert_array_equal(inflated, expected)


def test_margin_and_clearance_are_distances(ridge_world):
    r = ridge_world.radars[0]
    p = np.array([r.antenna + [30.0, 40.0, 0.0]])  # 50 m from the antenna
    np.testing.assert_allclose(ridge_world.radar_margin(p)[0, 0], 50.0 - r.coverage_radius)
    q = np.array([[100.0, 900.0, 75.0]])
    assert ridge_world.clearance(q)[0] == pytest.approx(75.0 - ridge_world.terrain.height(100.0, 900.0))


def test_masking_off_sees_everywhere(ridge_world):
    open_world = ridge_world.with_masking(False)
    assert all(a is b for a, b in zip(open_world.radars, ridge_world.radars, strict=True))  # no rebuild
    p = random_points(ridge_world, 5000, seed=7)
    assert open_world.visible(p).all()
    np.testing.assert_array_equal(open_world.detected(p), np.any(ridge_world.radar_margin(p) <= 0.0, axis=1))
    assert np.all(open_world.exposure(p) >= ridge_world.exposure(p))
    assert open_world.detected(p).sum() > ridge_world.detected(p).sum()


def test_far_points_have_no_exposure(ridge_world):
    far = np.array([[5000.0, 5000.0, 50.0], [-4000.0, 0.0, 10.0]])
    assert np.all(ridge_world.exposure(far) == 0.0)
    assert not ridge_world.detected(far).any()


# ---- construction -------------------------------------------------------------------------------------


def test_world_validates_bounds():
    with pytest.raises(ValueError, match="bounds"):
        World(Terrain.flat(), [], [[0.0, 1.0], [0.0, 1.0]])
    with pytest.raises(ValueError, match="bounds"):
        World(Terrain.flat(), [], [[0.0, 1.0], [2.0, 1.0], [0.0, 1.0]])


def test_world_from_scenario_dicts():
    from radarfly.scenario import Scenario

    data = {
        "world": {"bounds": BOUNDS},
        "terrain": {
            "kind": "hills",
            "hills": [{"x": x, "y": y, "height": h, "sigma": s} for x, y, h, s in HILLS],
        },
        "radars": [{"position": [r.x, r.y], "range": r.coverage_radius} for r in RIDGE_RADARS],
        "mission": {"start": [50.0, 50.0, 20.0], "goal": [950.0, 950.0, 20.0]},
    }
    world = World.from_scenario(Scenario.from_dict(data))
    assert world.radar_names == ["R1", "R2", "R3", "R4", "R5"]
    direct = World(Terrain.hills(HILLS), RIDGE_RADARS, BOUNDS)
    p = random_points(direct, 2000, seed=8)
    np.testing.assert_array_equal(world.detected(p), direct.detected(p))
    np.testing.assert_array_equal(world.exposure(p), direct.exposure(p))
    assert not World.from_scenario(Scenario.from_dict(data), terrain_masking=False).terrain_masking


def test_world_on_the_jacksboro_dem():
    from radarfly.scenario import load_scenario

    scn = load_scenario(ROOT / "scenarios" / "jacksboro.toml")
    world = World.from_scenario(scn)
    assert world.terrain.kind == "dem" and world.terrain.grid[0].shape == (40, 40)
    p = np.column_stack([np.random.default_rng(9).uniform(0, 3237, (3000, 2)), np.zeros(3000)])
    p[:, 2] = world.terrain.height(p[:, 0], p[:, 1]) + 40.0
    seen = world.visible(p)
    assert 0.05 < seen.mean() < 0.95  # real relief hides a good share of low-flying points


def test_world_without_radars_has_empty_radar_axis() -> None:
    import numpy as np

    from radarfly.world import Terrain, World

    w = World(Terrain.flat(0.0), [], [[0, 100], [0, 100], [0, 50]])
    pts = np.array([[10.0, 10.0, 5.0], [20.0, 30.0, 8.0]])
    assert w.radar_margin(pts).shape == (2, 0) and w.visible(pts).shape == (2, 0)
    assert not w.detected(pts).any()
    np.testing.assert_array_equal(w.exposure(pts), [0.0, 0.0])
