"""Horizon tables at the world's cost: the resolution rule, the disk cache, parallel building, reach."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from radarfly.world import HorizonTable, Radar, Terrain, World, line_of_sight, table_cache
from radarfly.world.horizon import compute_slope
from radarfly.world.table_build import build_tables

HILLS = [(300.0, 600.0, 120.0, 120.0), (650.0, 350.0, 100.0, 100.0), (700.0, 750.0, 80.0, 90.0)]


@pytest.fixture
def cache(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    monkeypatch.setenv(table_cache.CACHE_ENV, str(tmp_path))
    return tmp_path / "horizon"


def small_world(n: int = 4, seed: int = 0) -> World:
    rng = np.random.default_rng(seed)
    radars = [
        Radar(f"R{i}", *rng.uniform(200, 800, 2), coverage_radius=float(rng.uniform(60, 90)))
        for i in range(n)
    ]
    return World(Terrain.hills(HILLS), radars, [[0, 1000], [0, 1000], [0, 200]])


def test_resolution_follows_the_terrain_and_the_range() -> None:
    # Broad hills (sigma 2 km): bins of sigma/48 along and rays sigma/24 apart at the reach, not 2 m / 4 m.
    broad = Terrain.hills([(0.0, 0.0, 100.0, 2000.0)])
    t = HorizonTable.build(broad, (100.0, 0.0, 10.0), 3000.0)
    assert t.range_step == pytest.approx(2000.0 / 48.0)
    assert t.shape == (
        int(np.ceil(2 * np.pi * 3000.0 / (2000.0 / 24.0))),
        int(np.ceil(3000.0 / t.range_step)) + 1,
    )
    # A 100 m DEM: never finer than a sixteenth of a cell; a 5 m DEM keeps min(4 m, cell/4) and cell/2.
    coarse = Terrain.from_grid(np.zeros((50, 50)) + np.arange(50), 100.0)
    assert HorizonTable.build(coarse, (2500.0, 2500.0, 60.0), 1000.0).range_step == pytest.approx(6.25)
    fine = Terrain.from_grid(np.zeros((50, 50)) + np.arange(50), 5.0)
    t5 = HorizonTable.build(fine, (100.0, 100.0, 60.0), 100.0)
    assert t5.range_step == pytest.approx(1.25) and t5.shape[0] == 720
    # Flat ground: the mask is the same in every direction, 16 rays; the range still sets the bins.
    flat = HorizonTable.build(Terrain.flat(5.0), (0.0, 0.0, 15.0), 4000.0)
    assert flat.shape[0] == 16 and flat.range_step == pytest.approx(4000.0 / 512.0)
    np.testing.assert_array_equal(
        flat.slope[:, 1:], np.broadcast_to(-10.0 / flat.ranges[1:], (16, flat.shape[1] - 1))
    )


def test_broad_hill_table_agrees_with_the_exact_ray_march() -> None:
    # A 10 km world's hill at the coarse bins: the shadow boundary stays within 1 m of the exact one.
    terrain = Terrain.hills([(3000.0, 0.0, 150.0, 800.0), (-2000.0, 1500.0, 90.0, 1000.0)])
    radar = Radar("R", 0.0, 0.0, coverage_radius=1500.0).bind(terrain)
    assert radar.horizon is not None and radar.horizon.range_step > 16.0
    rng = np.random.default_rng(3)
    az, r = rng.uniform(0, 2 * np.pi, 3000), rng.uniform(50.0, 3700.0, 3000)
    x, y = r * np.cos(az), r * np.sin(az)
    mask = radar.horizon.mask_height(x, y)
    near = np.column_stack([x, y, np.maximum(mask, terrain.height(x, y)) + rng.uniform(-1.0, 1.0, 3000)])
    fast, exact = radar.visible(near), line_of_sight(terrain, radar.antenna, near)
    assert np.mean(fast == exact) >= 0.97  # the points are all within 1 m of the table's boundary
    for dz, want in ((1.0, True), (-1.0, False)):  # 1 m beyond it, both sides, the exact march agrees
        shifted = near.copy()
        shifted[:, 2] = mask + dz
        keep = shifted[:, 2] > terrain.height(x, y) + 1.0
        assert np.all(line_of_sight(terrain, radar.antenna, shifted[keep]) == want)


def test_disk_cache_round_trip_key_and_off(cache: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    w = small_world(2)
    t = w.radars[0].horizon
    assert t is not None
    built = t.slope  # computed and stored
    files = list(cache.glob("*.npy"))
    assert [f.stem for f in files] == [t.cache_key]
    again = small_world(2).radars[0].horizon  # a new world object, same terrain and antenna
    assert again is not None and again.cache_key == t.cache_key
    np.testing.assert_array_equal(table_cache.load(t.cache_key, t.shape), built)
    # Another antenna, mast or terrain: another key.
    moved = Radar("R0", w.radars[0].x, w.radars[0].y, coverage_radius=w.radars[0].coverage_radius, mast=11.0)
    other = moved.bind(w.terrain).horizon
    assert other is not None and other.cache_key != t.cache_key
    hills2 = Terrain.hills([(*h[:2], h[2] + 1e-9, h[3]) for h in HILLS])
    assert hills2.fingerprint != w.terrain.fingerprint
    # A corrupt file is a miss; with the cache off nothing is read or written.
    files[0].write_bytes(b"not a numpy file")
    assert table_cache.load(t.cache_key, t.shape) is None
    monkeypatch.setenv(table_cache.CACHE_ENV, "off")
    assert table_cache.cache_dir() is None and not table_cache.store("k", built)
    assert not list(cache.glob(".*.tmp"))  # no temporary file left behind


def test_build_tables_in_parallel_equals_serial_and_reuses_the_cache(cache: Path) -> None:
    serial = [
        compute_slope(r.horizon.terrain, r.antenna, r.horizon.azimuths, r.horizon.ranges)
        for r in small_world(4).radars
        if r.horizon
    ]
    w = small_world(4)
    tables = [r.horizon for r in w.radars if r.horizon is not None]
    stats = build_tables(tables, workers=2)
    assert (stats.computed, stats.from_cache, stats.workers) == (4, 0, 2)
    for t, s in zip(tables, serial, strict=True):
        np.testing.assert_array_equal(t.slope, s)
    warm = [r.horizon for r in small_world(4).radars if r.horizon is not None]
    stats2 = build_tables(warm)
    assert (stats2.computed, stats2.from_cache) == (0, 4)
    assert build_tables(warm).in_memory == 4


def test_only_radars_reaching_the_bounds_are_built(cache: Path) -> None:
    terrain = Terrain.hills(HILLS)
    inside = Radar("in", 500.0, 500.0, coverage_radius=80.0)
    edge = Radar("edge", 1150.0, 500.0, coverage_radius=80.0)  # 2.5 R = 200 m reaches x = 1000
    far = Radar("far", 1500.0, 500.0, coverage_radius=80.0)  # 500 m from the bounds > 2.5 R
    w = World(terrain, [inside, edge, far], [[0, 1000], [0, 1000], [0, 200]])
    assert list(w.radars_reaching()) == [0, 1]
    assert list(w.radars_reaching(extra=600.0)) == [0, 1, 2]
    stats = w.prepare_tables()
    assert stats.computed == 2 and not w.radars[2].horizon.is_built
    assert w.with_masking(False).prepare_tables().tables == 0


def test_checker_with_a_radar_out_of_reach_matches_the_world(cache: Path) -> None:
    from radarfly.planning.validity import ValidityChecker

    terrain = Terrain.hills(HILLS)
    radars = [
        Radar("in", 500.0, 500.0, coverage_radius=150.0),
        Radar("far", 1900.0, 500.0, coverage_radius=80.0),
    ]
    w = World(terrain, radars, [[0, 1000], [0, 1000], [0, 200]])
    checker = ValidityChecker(w, clearance=5.0, margin=10.0)
    assert checker.table_stats is not None and checker.table_stats.computed == 1
    rng = np.random.default_rng(1)
    p = rng.uniform([0, 0, 0], [1000, 1000, 200], (4000, 3))
    p[:, 2] = np.minimum(terrain.height(p[:, 0], p[:, 1]) + rng.uniform(0, 100, 4000), 200)
    want = (w.clearance(p) >= 5.0) & ~w.detected(p, margin=10.0)
    np.testing.assert_array_equal(checker.valid(p), want)
    np.testing.assert_array_equal(checker.exposure(p), w.exposure(p))
    assert not w.radars[1].horizon.is_built


def test_build_tables_on_a_dask_cluster_equals_serial(cache: Path) -> None:
    distributed = pytest.importorskip("distributed")
    w = small_world(3, seed=4)
    serial = [
        compute_slope(t.terrain, t.antenna, t.azimuths, t.ranges) for t in (r.horizon for r in w.radars) if t
    ]
    with distributed.LocalCluster(
        n_workers=2, threads_per_worker=1, processes=False, dashboard_address=None
    ) as cl:
        with distributed.Client(cl) as client:
            stats = w.prepare_tables(dask=client)
    assert stats.computed == 3 and stats.workers == 2
    for r, s in zip(w.radars, serial, strict=True):
        assert r.horizon is not None
        np.testing.assert_array_equal(r.horizon.slope, s)


def _checker_world() -> World:
    radars = [Radar(f"R{i}", 250.0 + 150.0 * i, 300.0 + 90.0 * i, coverage_radius=120.0) for i in range(4)]
    radars.append(Radar("far", 1900.0, 500.0, coverage_radius=80.0))  # out of reach: the 2 x 2 placeholder
    return World(Terrain.hills(HILLS), radars, [[0, 1000], [0, 1000], [0, 200]])


def test_the_stacked_tables_are_mapped_from_the_cache_bit_for_bit(
    cache: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    from radarfly.planning.validity import ValidityChecker
    from radarfly.world import table_stack

    ValidityChecker(_checker_world(), clearance=5.0, margin=10.0)
    assert cache.is_dir() and not list(cache.glob("stack-*.npy"))  # small tables: no stacked file
    for f in cache.glob("*.npy"):
        f.unlink()
    monkeypatch.setattr(table_stack, "STACK_FILE_MIN_BYTES", 0)
    rng = np.random.default_rng(5)
    p = rng.uniform([0, 0, 0], [1000, 1000, 200], (6000, 3))
    cold = ValidityChecker(_checker_world(), clearance=5.0, margin=10.0)
    assert cold.table_stats is not None and cold.table_stats.computed == 4
    stacked = list(cache.glob("stack-*.npy"))
    assert len(stacked) == 1  # the stacked slopes and envelopes, besides the 4 tables
    warm_world = _checker_world()
    warm = ValidityChecker(warm_world, clearance=5.0, margin=10.0)
    assert warm.table_stats is not None
    assert (warm.table_stats.from_cache, warm.table_stats.computed) == (4, 0)
    assert not warm._tables["slope"].flags.writeable  # mapped read-only from the file, not read into memory
    assert set(warm._tables) == set(cold._tables)
    for name, arr in cold._tables.items():
        np.testing.assert_array_equal(warm._tables[name], arr, err_msg=name)
        assert warm._tables[name].dtype == arr.dtype
    np.testing.assert_array_equal(warm.invalid(p), cold.invalid(p))
    np.testing.assert_array_equal(warm.exposure(p), cold.exposure(p))
    for r in warm_world.radars[:4]:  # each radar's table is a view of the mapping, equal to its own build
        t = r.horizon
        assert t is not None and t.is_built
        np.testing.assert_array_equal(t.slope, compute_slope(t.terrain, t.antenna, t.azimuths, t.ranges))
    assert not warm_world.radars[4].horizon.is_built
    # A truncated stacked file is a miss: rebuilt from the tables (the same arrays) and stored again.
    stacked[0].write_bytes(stacked[0].read_bytes()[:1000])
    again = ValidityChecker(_checker_world(), clearance=5.0, margin=10.0)
    assert again._tables["slope"].flags.writeable
    for name, arr in cold._tables.items():
        np.testing.assert_array_equal(again._tables[name], arr, err_msg=name)
    assert stacked[0].stat().st_size > 1000


@pytest.mark.parametrize("grid", [False, True])
def test_the_slope_does_not_depend_on_the_block_of_rays(grid: bool, monkeypatch: pytest.MonkeyPatch) -> None:
    from radarfly.world import horizon

    terrain = Terrain.hills(HILLS)
    if grid:  # a DEM sampled from the hills, 7 m cells: the grid-line crossings are sampled too
        xs = np.arange(0.0, 1001.0, 7.0)
        z = terrain.height(*np.meshgrid(xs, xs, indexing="xy"))
        terrain = Terrain.from_grid(z, 7.0)
        assert terrain.grid is not None
    t = HorizonTable.build(terrain, (480.0, 520.0, 12.0), 400.0)
    want = compute_slope(terrain, t.antenna, t.azimuths, t.ranges)  # blocks of 32,768 samples
    for block in (524_288, 131_072, 5_000, 1):  # session 4's, a larger one, about 25 rays, one ray
        monkeypatch.setattr(horizon, "_SLOPE_BLOCK", block)
        np.testing.assert_array_equal(compute_slope(terrain, t.antenna, t.azimuths, t.ranges), want)
