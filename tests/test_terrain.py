"""Terrain height fields: analytic values, bilinear grids, DEM files and their error messages."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

from radarfly.errors import ScenarioError
from radarfly.report.shading import hillshade
from radarfly.world import Terrain

ROOT = Path(__file__).resolve().parents[1]
JACKSBORO = ROOT / "scenarios" / "data" / "jacksboro_fault_dem.npz"
HILLS = [(300.0, 600.0, 120.0, 120.0), (650.0, 350.0, 100.0, 100.0), (700.0, 750.0, 80.0, 90.0)]


def central_difference(terrain: Terrain, x: np.ndarray, y: np.ndarray, h: float) -> tuple[np.ndarray, ...]:
    gx = (terrain.height(x + h, y) - terrain.height(x - h, y)) / (2 * h)
    gy = (terrain.height(x, y + h) - terrain.height(x, y - h)) / (2 * h)
    return gx, gy


# ---- flat and hills -----------------------------------------------------------------------------------


def test_flat_is_level_and_broadcasts():
    t = Terrain.flat(12.5)
    h = t.height(np.zeros((3, 1)), np.zeros((1, 4)))
    assert h.shape == (3, 4)
    assert np.all(h == 12.5)
    assert t.height(1.0, 2.0).shape == ()
    gx, gy = t.gradient([1.0, 2.0], 3.0)
    assert np.all(gx == 0.0) and np.all(gy == 0.0)
    assert t.max_height() == 12.5


def test_hills_match_the_formula():
    t = Terrain.hills(HILLS, base=5.0)
    rng = np.random.default_rng(0)
    x, y = rng.uniform(0, 1000, 50), rng.uniform(0, 1000, 50)
    expected = 5.0 + sum(h * np.exp(-((x - x0) ** 2 + (y - y0) ** 2) / (2 * s * s)) for x0, y0, h, s in HILLS)
    np.testing.assert_allclose(t.height(x, y), expected, rtol=1e-14)
    assert t.height(1e6, 1e6) == pytest.approx(5.0)  # far away only the base remains


def test_hills_gradient_matches_finite_differences():
    t = Terrain.hills(HILLS)
    rng = np.random.default_rng(1)
    x, y = rng.uniform(0, 1000, 200), rng.uniform(0, 1000, 200)
    gx, gy = t.gradient(x, y)
    fx, fy = central_difference(t, x, y, 1e-3)
    np.testing.assert_allclose(gx, fx, atol=1e-7)
    np.testing.assert_allclose(gy, fy, atol=1e-7)


def test_hills_max_height_is_the_peak_of_the_sum():
    # Two overlapping hills: the peak of the sum lies between them and above either height.
    t = Terrain.hills([(0.0, 0.0, 50.0, 40.0), (50.0, 0.0, 50.0, 40.0)], base=2.0)
    xs = np.linspace(-50, 100, 3001)
    brute = t.height(xs, 0.0).max()
    assert brute > 52.0 + 10.0
    assert t.max_height() == pytest.approx(brute, rel=1e-3)


def test_hills_reject_bad_parameters():
    with pytest.raises(ValueError, match="sigma"):
        Terrain.hills([(0.0, 0.0, 10.0, 0.0)])
    with pytest.raises(ValueError, match="x0, y0, height, sigma"):
        Terrain.hills([(0.0, 0.0, 10.0)])


# ---- grids --------------------------------------------------------------------------------------------


def random_grid(seed: int = 2, shape: tuple[int, int] = (7, 9)) -> np.ndarray:
    return np.random.default_rng(seed).uniform(0.0, 50.0, shape)


def test_bilinear_height_is_exact_at_nodes():
    z = random_grid()
    t = Terrain.from_grid(z, cell_size=4.0, origin=(10.0, -20.0))
    jj, ii = np.meshgrid(np.arange(z.shape[1]), np.arange(z.shape[0]))
    np.testing.assert_allclose(t.height(10.0 + 4.0 * jj, -20.0 + 4.0 * ii), z, rtol=0, atol=1e-12)


def test_bilinear_height_inside_a_cell():
    z = np.array([[0.0, 10.0], [20.0, 40.0]])  # rows +y: z[1, 0] is at (0, cell)
    t = Terrain.from_grid(z, cell_size=2.0)
    assert t.height(1.0, 1.0) == pytest.approx(17.5)  # the mean of the corners at the centre
    assert t.height(2.0, 0.0) == pytest.approx(10.0)
    assert t.height(0.0, 2.0) == pytest.approx(20.0)
    assert t.height(0.5, 1.5) == pytest.approx(
        0.75 * 0.25 * 0 + 0.25 * 0.25 * 10 + 0.75 * 0.75 * 20 + 0.25 * 0.75 * 40
    )


def test_grid_gradient_matches_finite_differences_inside_cells():
    z = random_grid(3, (6, 6))
    cell = 5.0
    t = Terrain.from_grid(z, cell)
    rng = np.random.default_rng(4)
    # Points away from the cell edges, so the central difference stays within one bilinear patch.
    i, j = rng.integers(0, 5, 300), rng.integers(0, 5, 300)
    x = (j + rng.uniform(0.1, 0.9, 300)) * cell
    y = (i + rng.uniform(0.1, 0.9, 300)) * cell
    gx, gy = t.gradient(x, y)
    fx, fy = central_difference(t, x, y, 1e-4)
    np.testing.assert_allclose(gx, fx, rtol=1e-6, atol=1e-8)
    np.testing.assert_allclose(gy, fy, rtol=1e-6, atol=1e-8)


def test_grid_is_clamped_outside():
    z = random_grid(5, (4, 5))
    t = Terrain.from_grid(z, cell_size=1.0)
    np.testing.assert_allclose(t.height(-10.0, np.arange(4.0)), z[:, 0])
    np.testing.assert_allclose(t.height(np.arange(5.0), 100.0), z[-1, :])
    assert t.height(1e9, -1e9) == pytest.approx(z[0, -1])
    gx, gy = t.gradient(-3.0, 1.5)
    assert gx == 0.0 and gy != 0.0  # flat across the clamped edge, still sloped along it
    assert t.max_height() == pytest.approx(z.max())


def test_from_grid_validates():
    with pytest.raises(ValueError, match="2-D"):
        Terrain.from_grid(np.zeros(5), 1.0)
    with pytest.raises(ValueError, match="2 x 2"):
        Terrain.from_grid(np.zeros((1, 5)), 1.0)
    with pytest.raises(ValueError, match="NaN"):
        Terrain.from_grid(np.array([[0.0, np.nan], [0.0, 0.0]]), 1.0)
    with pytest.raises(ValueError, match="cell_size"):
        Terrain.from_grid(np.zeros((2, 2)), -1.0)


# ---- DEM files ----------------------------------------------------------------------------------------


def write_npz(path: Path, **arrays: object) -> Path:
    np.savez(path, **arrays)
    return path


def test_npz_dem_is_flipped_north_up_cropped_and_shifted(tmp_path):
    # File rows run north to south (raster convention): row 0 is the northern edge.
    z = np.arange(20.0).reshape(4, 5) + 100.0
    path = write_npz(tmp_path / "dem.npz", elevation=z, dx=30.0, dy=30.0)
    t = Terrain.from_dem_file(path, subtract_min=False)
    assert t.kind == "dem"
    assert t.grid[1] == 30.0  # the file's spacing, already in metres
    assert t.height(0.0, 3 * 30.0) == pytest.approx(z[0, 0])  # north-west corner
    assert t.height(4 * 30.0, 0.0) == pytest.approx(z[3, 4])  # south-east corner
    cropped = Terrain.from_dem_file(path, crop=[[1, 3], [2, 5]], cell_size=10.0, subtract_min=True)
    elevation = cropped.grid[0]
    np.testing.assert_allclose(elevation, (z[1:3, 2:5] - z[1:3, 2:5].min())[::-1])
    assert cropped.height(0.0, 0.0) == pytest.approx(z[2, 2] - z[1:3, 2:5].min())  # origin: south-west cell


@pytest.mark.parametrize(
    ("case", "field"),
    [
        ("missing_file", "terrain.file"),
        ("missing_key", "terrain.file"),
        ("not_2d", "terrain.file"),
        ("nan_cells", "terrain.file"),
        ("not_a_zip", "terrain.file"),
        ("corrupt_zip", "terrain.file"),
        ("truncated_zip", "terrain.file"),
        ("bad_suffix", "terrain.file"),
        ("crop_out_of_range", "terrain.crop"),
        ("crop_too_small", "terrain.crop"),
        ("crop_malformed", "terrain.crop"),
        ("no_spacing", "terrain.cell_size"),
        ("angular_spacing", "terrain.cell_size"),
        ("non_square", "terrain.cell_size"),
        ("negative_cell", "terrain.cell_size"),
    ],
)
def test_malformed_dem_raises_scenario_error_naming_the_field(tmp_path, case, field):
    good = np.arange(12.0).reshape(3, 4)
    path = tmp_path / "dem.npz"
    kwargs: dict[str, object] = {"cell_size": 10.0}
    if case == "missing_file":
        path = tmp_path / "nowhere.npz"
    elif case == "missing_key":
        write_npz(path, height=good)
    elif case == "not_2d":
        write_npz(path, elevation=np.zeros((2, 3, 4)))
    elif case == "nan_cells":
        write_npz(path, elevation=np.where(good == 5.0, np.nan, good))
    elif case == "not_a_zip":
        path.write_text("this is not an npz archive")
    elif case == "corrupt_zip":
        path.write_bytes(b"PK\x03\x04 this is not really a zip archive")
    elif case == "truncated_zip":
        write_npz(tmp_path / "whole.npz", elevation=good)
        path.write_bytes((tmp_path / "whole.npz").read_bytes()[:200])
    elif case == "bad_suffix":
        path = tmp_path / "dem.csv"
        path.write_text("1,2\n3,4\n")
    elif case == "crop_out_of_range":
        write_npz(path, elevation=good)
        kwargs["crop"] = [[0, 3], [1, 9]]
    elif case == "crop_too_small":
        write_npz(path, elevation=good)
        kwargs["crop"] = [[0, 1], [0, 4]]
    elif case == "crop_malformed":
        write_npz(path, elevation=good)
        kwargs["crop"] = [[0, 3]]
    elif case == "no_spacing":
        write_npz(path, elevation=good)
        kwargs["cell_size"] = None
    elif case == "angular_spacing":
        write_npz(path, elevation=good, dx=1 / 1200, dy=1 / 1200)
        kwargs["cell_size"] = None
    elif case == "non_square":
        write_npz(path, elevation=good, dx=30.0, dy=20.0)
        kwargs["cell_size"] = None
    elif case == "negative_cell":
        write_npz(path, elevation=good)
        kwargs["cell_size"] = -3.0
    with pytest.raises(ScenarioError) as info:
        Terrain.from_dem_file(path, **kwargs)
    assert info.value.field == field
    assert str(info.value).startswith(f"{field}: ")


def test_nan_outside_the_crop_is_fine(tmp_path):
    z = np.arange(16.0).reshape(4, 4)
    z[0, 0] = np.nan
    path = write_npz(tmp_path / "dem.npz", elevation=z)
    t = Terrain.from_dem_file(path, crop=[[1, 4], [0, 4]], cell_size=1.0)
    assert np.all(np.isfinite(t.grid[0]))


def test_jacksboro_sample_loads_with_plausible_elevations():
    raw = np.load(JACKSBORO)
    assert raw["elevation"].shape == (344, 403)
    assert float(raw["dx"]) == pytest.approx(1 / 1200)  # 3 arc-seconds: degrees, not metres
    t = Terrain.from_dem_file(JACKSBORO, cell_size=83.0, subtract_min=False)
    z = t.grid[0]
    # Appalachian valley-and-ridge near Jacksboro, Tennessee: roughly 240 m to 1080 m above sea level.
    assert 200.0 < z.min() < 300.0 and 1000.0 < z.max() < 1100.0
    assert np.median(np.abs(np.diff(z, axis=1))) < 50.0  # neighbouring cells differ by tens of metres
    shifted = Terrain.from_dem_file(JACKSBORO, crop=[[144, 184], [32, 72]], cell_size=83.0)
    assert shifted.grid[0].shape == (40, 40)
    assert shifted.grid[0].min() == 0.0 and 100.0 < shifted.max_height() < 840.0
    # North-up: the file's first cropped row is the terrain's northern edge.
    np.testing.assert_allclose(shifted.height(np.arange(40) * 83.0, 39 * 83.0), shifted.grid[0][-1])
    with pytest.raises(ScenarioError, match="degrees"):
        Terrain.from_dem_file(JACKSBORO)


def test_geotiff_matches_npz_orientation(tmp_path):
    rasterio = pytest.importorskip("rasterio", reason="GeoTIFF support is the optional extra radarfly[dem]")
    from rasterio.transform import Affine

    z = np.random.default_rng(6).uniform(0, 100, (6, 8)).astype("float32")
    path = tmp_path / "dem.tif"
    profile = {
        "driver": "GTiff",
        "height": 6,
        "width": 8,
        "count": 1,
        "dtype": "float32",
        "crs": "EPSG:32616",
    }
    with rasterio.open(
        path, "w", transform=Affine(25.0, 0.0, 500000.0, 0.0, -25.0, 4000000.0), **profile
    ) as dst:
        dst.write(z, 1)
    tif = Terrain.from_dem_file(path)
    npz = Terrain.from_dem_file(write_npz(tmp_path / "dem.npz", elevation=z, dx=25.0, dy=25.0))
    assert tif.grid[1] == 25.0
    np.testing.assert_allclose(tif.grid[0], npz.grid[0], atol=1e-4)


def test_geotiff_without_rasterio_names_the_extra(tmp_path, monkeypatch):
    path = tmp_path / "dem.tif"
    path.write_bytes(b"II*\x00")
    monkeypatch.setitem(sys.modules, "rasterio", None)  # makes `import rasterio` fail
    with pytest.raises(ImportError, match=r"radarfly\[dem\]"):
        Terrain.from_dem_file(path)


# ---- configuration and plotting helpers ---------------------------------------------------------------


def test_from_config_accepts_scenario_models_and_mappings():
    from radarfly.scenario import TerrainConfig

    cfg = TerrainConfig(kind="hills", elevation=3.0, hills=[{"x": 0, "y": 0, "height": 10, "sigma": 5}])
    assert Terrain.from_config(cfg).height(0.0, 0.0) == pytest.approx(13.0)
    assert Terrain.from_config({"kind": "flat", "elevation": 7.0}).height(5.0, 5.0) == 7.0
    dem = Terrain.from_config(
        {"kind": "dem", "file": str(JACKSBORO), "crop": [[0, 10], [0, 10]], "cell_size": 50.0}
    )
    assert dem.grid[0].shape == (10, 10)


def test_sample_and_hillshade_are_north_up_images():
    t = Terrain.hills([(50.0, 80.0, 30.0, 10.0)])
    bounds = [[0.0, 100.0], [0.0, 100.0], [0.0, 50.0]]
    gx, gy, h = t.sample(bounds, (51, 101))
    assert h.shape == (51, 101)
    assert gy[0, 0] == 0.0 and gy[-1, 0] == 100.0  # row 0 at ymin
    peak = np.unravel_index(np.argmax(h), h.shape)
    assert (gx[peak], gy[peak]) == (50.0, 80.0)
    shade = hillshade(t, bounds, (51, 101), azimuth_deg=270.0, altitude_deg=30.0)
    assert shade.shape == (51, 101) and shade.min() >= 0.0 and shade.max() <= 1.0
    # Light from the west: the hill's west flank is brighter than its east flank.
    assert shade[40, 45] > shade[40, 55]
    # Light from the north: the hill's north flank (larger y, higher rows) is brighter than its south flank.
    north = hillshade(t, bounds, (51, 101), azimuth_deg=0.0, altitude_deg=30.0)
    assert north[45, 50] > north[35, 50]
    flat = hillshade(Terrain.flat(0.0), bounds, (4, 4), altitude_deg=30.0)
    np.testing.assert_allclose(flat, 0.5)  # sin(30 deg) on level ground


@pytest.mark.parametrize("slope", [0.3, -0.5, 1.0])
def test_hillshade_of_a_plane_is_lamberts_law(slope):
    # A plane h = slope * x has the normal (-slope, 0, 1) / sqrt(1 + slope^2); light from the west at
    # altitude alt comes along (-cos alt, 0, sin alt) (x east), so
    # n . l = (slope cos alt + sin alt) / sqrt(1 + slope^2).
    # A uniform image is not contrast-stretched, so the closed form holds everywhere.
    xs = np.arange(0.0, 101.0, 10.0)
    plane = Terrain.from_grid(np.tile(slope * xs, (6, 1)), cell_size=10.0)
    bounds = [[0.0, 100.0], [0.0, 50.0]]
    alt = np.radians(40.0)
    shade = hillshade(plane, bounds, (6, 11), azimuth_deg=270.0, altitude_deg=40.0)
    expected = (slope * np.cos(alt) + np.sin(alt)) / np.sqrt(1.0 + slope * slope)
    np.testing.assert_allclose(shade, np.clip(expected, 0.0, 1.0), atol=1e-12)
