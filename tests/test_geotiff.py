"""GeoTIFF terrain in any CRS reprojected onto the local frame: heights at known points after a round trip
through a projected CRS (UTM) within 0.5 m, no-data under the mission volume refused by name."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pytest

from radarfly.errors import ScenarioError
from radarfly.scenario import Scenario
from radarfly.world import World

rasterio = pytest.importorskip("rasterio")
pyproj = pytest.importorskip("pyproj")

UTM = "EPSG:32617"  # UTM zone 17 N: Knoxville, Tennessee
E0, N0 = 236_000.0, 3_983_000.0  # the raster's south-west corner, m (about 35.96 N, 83.92 W)
CELL = 30.0
SHAPE = (80, 90)  # rows, columns: 2.4 km x 2.7 km


def height(e: Any, n: Any) -> Any:
    """The test's terrain, metres AMSL, as a function of UTM easting and northing: smooth on 30 m cells."""
    u, v = (np.asarray(e) - E0) / 1000.0, (np.asarray(n) - N0) / 1000.0
    return 300.0 + 25.0 * u + 40.0 * np.sin(1.3 * u) * np.cos(0.9 * v) + 12.0 * v * v


def write_tif(path: Path, nodata_block: tuple[slice, slice] | None = None) -> Path:
    rows, cols = np.mgrid[0 : SHAPE[0], 0 : SHAPE[1]]
    north = N0 + (SHAPE[0] - rows - 0.5) * CELL  # row 0 is the northern edge; values at pixel centres
    east = E0 + (cols + 0.5) * CELL
    z = height(east, north).astype(np.float32)
    if nodata_block is not None:
        z[nodata_block] = -9999.0
    transform = rasterio.transform.from_origin(E0, N0 + SHAPE[0] * CELL, CELL, CELL)
    profile = dict(driver="GTiff", width=SHAPE[1], height=SHAPE[0], count=1, dtype="float32", crs=UTM,
                   transform=transform, nodata=-9999.0)  # fmt: skip
    with rasterio.open(path, "w", **profile) as dst:
        dst.write(z, 1)
    return path


def centre_latlon() -> tuple[float, float]:
    lon, lat = pyproj.Transformer.from_crs(UTM, "EPSG:4326", always_xy=True).transform(
        E0 + SHAPE[1] * CELL / 2, N0 + SHAPE[0] * CELL / 2
    )
    return float(lat), float(lon)


def scenario(tif: Path, geo: bool = True, **terrain: Any) -> Scenario:
    lat, lon = centre_latlon()
    data: dict[str, Any] = {
        "world": {"bounds": [[-900.0, 900.0], [-800.0, 800.0], [0.0, 900.0]]},
        "terrain": {"kind": "dem", "file": str(tif), "resolution": 10.0, **terrain},
        "radars": [{"position": [0.0, 0.0], "range": 200.0}],
        "mission": {"start": [-800.0, -700.0, 30.0], "goal": [800.0, 700.0, 30.0]},
    }
    if geo:
        data["geo"] = {"origin": [lat, lon, 300.0]}
    return Scenario.from_dict(data, check_world=False)


def test_heights_round_trip_through_a_projected_crs_within_half_a_metre(tmp_path: Path) -> None:
    scn = scenario(write_tif(tmp_path / "utm.tif"))
    assert scn.geo is not None
    terrain = World.from_scenario(scn).terrain
    grid = terrain.grid
    assert grid is not None and grid[1] == 10.0
    frame = scn.geo.frame()
    rng = np.random.default_rng(0)
    x, y = rng.uniform(-890.0, 890.0, 400), rng.uniform(-790.0, 790.0, 400)
    z = terrain.height(x, y)
    # the local point on the terrain, back to the globe, then into UTM: the source's height there
    lat, lon, alt = frame.to_geodetic(np.column_stack([x, y, z]))
    e, n = pyproj.Transformer.from_crs("EPSG:4326", UTM, always_xy=True).transform(lon, lat)
    err = alt - height(e, n)
    assert np.max(np.abs(err)) < 0.5, np.max(np.abs(err))
    print(f"max height error after the round trip: {np.max(np.abs(err)):.3f} m")
    # the local grid is metric: 10 m cells in the frame (UTM's scale error is not carried over)
    p = frame.to_local(*frame.to_geodetic(np.array([[0.0, 0.0, 0.0], [1000.0, 0.0, 0.0]])))
    assert np.linalg.norm(p[1] - p[0]) == pytest.approx(1000.0, abs=1e-6)


def test_without_geo_the_origin_is_the_raster_centre(tmp_path: Path) -> None:
    tif = write_tif(tmp_path / "utm.tif")
    placed = World.from_scenario(scenario(tif)).terrain
    plain = World.from_scenario(scenario(tif, geo=False)).terrain
    x, y = np.array([-500.0, 0.0, 300.0]), np.array([200.0, 0.0, -600.0])
    # same frame (the centre), heights shifted so the lowest cell is 0, within the drop of the two
    # frames' altitudes (300 m vs 0 m: 1 + h / R scales distances by 5e-5)
    d = placed.height(x, y) - plain.height(x, y)
    assert np.ptp(d) < 0.2
    assert plain.grid is not None and float(plain.grid[0].min()) == 0.0


def test_no_data_under_the_mission_volume_is_refused_naming_the_cells(tmp_path: Path) -> None:
    tif = write_tif(tmp_path / "holes.tif", (slice(30, 33), slice(40, 44)))
    with pytest.raises(ScenarioError) as info:
        World.from_scenario(scenario(tif))
    assert info.value.field == "terrain.file"
    assert "cells under the mission volume have no data" in info.value.message
    # a world larger than the raster: its uncovered strip is refused the same way
    data = scenario(tif).model_dump()
    data["world"]["bounds"] = [[-2000.0, 900.0], [-800.0, 800.0], [0.0, 900.0]]
    data["terrain"]["file"] = str(write_tif(tmp_path / "full.tif"))
    with pytest.raises(ScenarioError, match="no data"):
        World.from_scenario(Scenario.from_dict(data, check_world=False))


def test_reprojection_settings_that_do_not_apply_are_refused(tmp_path: Path) -> None:
    tif = write_tif(tmp_path / "utm.tif")
    for extra, field in (
        ({"cell_size": 5.0}, "terrain.cell_size"),
        ({"crop": [[0, 9], [0, 9]]}, "terrain.crop"),
    ):
        with pytest.raises(ScenarioError) as info:
            World.from_scenario(scenario(tif, **extra))
        assert info.value.field == field


def test_the_bundled_jacksboro_geotiff_is_the_npz_at_its_true_extent() -> None:
    root = Path(__file__).resolve().parents[1]
    with np.load(root / "scenarios" / "data" / "jacksboro_fault_dem.npz") as d:
        z = np.asarray(d["elevation"])
        meta = {k: float(d[k]) for k in ("xmin", "xmax", "ymin", "ymax", "dx")}
    with rasterio.open(root / "scenarios" / "data" / "jacksboro_fault_dem.tif") as src:
        np.testing.assert_array_equal(src.read(1), z)
        assert src.crs.to_epsg() == 4326
        b = src.bounds  # the npz's ymin is its northern edge (row 0 is north)
        assert (b.left, b.right, b.top, b.bottom) == pytest.approx(
            (meta["xmin"], meta["xmax"], meta["ymin"], meta["ymax"]), abs=1e-9
        )
        assert src.res == pytest.approx((meta["dx"], meta["dx"]), rel=1e-12)


def test_jacksboro_geo_reads_the_geotiff_through_the_reprojection(tmp_path: Path) -> None:
    from radarfly.scenario import load_scenario
    from radarfly.world import Terrain

    scn = load_scenario(Path(__file__).resolve().parents[1] / "scenarios" / "jacksboro_geo.toml")
    assert scn.geo is not None and scn.terrain.resolution == 50.0
    # finer than the source (10 m), the reprojected heights at the source's pixel centres are the source's
    fine = Terrain.from_config(scn.terrain.model_copy(update={"resolution": 10.0}))  # keeps _placement
    with np.load(Path(scn.terrain.file).with_suffix(".npz")) as d:
        z = np.asarray(d["elevation"], dtype=float)[150:178, 38:66]  # inside the crop, off its edges
    rows, cols = np.mgrid[150:178, 38:66]
    lat = 36.73291666666667 - (rows + 0.5) / 1200.0
    lon = -84.41375 + (cols + 0.5) / 1200.0
    p = scn.geo.frame().to_local(lat, lon, z)
    err = fine.height(p[..., 0], p[..., 1]) - p[..., 2]
    assert np.median(np.abs(err)) < 0.5 and np.max(np.abs(err)) < 2.0, (
        np.median(np.abs(err)),
        np.max(np.abs(err)),
    )
    # the true proportions: the crop is 2.91 km east-west by 3.61 km north-south, not 3.24 km square
    assert p[0, -1, 0] - p[0, 0, 0] == pytest.approx(27 * 74.5, rel=0.01)
    assert p[-1, 0, 1] - p[0, 0, 1] == pytest.approx(-27 * 92.5, rel=0.01)
