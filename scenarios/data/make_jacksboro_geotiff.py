"""Write jacksboro_fault_dem.tif: the bundled Jacksboro DEM (.npz) as a GeoTIFF with its true extent.

The .npz (matplotlib's sample data, USGS 3 arc-second DEM of the Jacksboro fault, Tennessee) stores its
own georeferencing: ``xmin`` / ``xmax`` (west and east edges, degrees east), ``ymin`` (the northern edge:
row 0 is north) / ``ymax`` (the southern edge), and ``dx`` = ``dy`` = 1/1200 degree. 403 columns x dx and
344 rows x dy span those edges exactly, so they are the outer pixel edges. The GeoTIFF is band 1, int16
metres AMSL, WGS84 geographic (EPSG:4326), north-up, deflate-compressed. Run from the repository root:
``.venv/bin/python scenarios/data/make_jacksboro_geotiff.py``.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import rasterio
from rasterio.transform import from_origin

HERE = Path(__file__).resolve().parent


def main() -> None:
    """Write the GeoTIFF beside the .npz."""
    with np.load(HERE / "jacksboro_fault_dem.npz") as d:
        z = np.asarray(d["elevation"], dtype=np.int16)
        west, east, north, south = (float(d[k]) for k in ("xmin", "xmax", "ymin", "ymax"))
        dx, dy = float(d["dx"]), float(d["dy"])
    rows, cols = z.shape
    assert np.isclose(west + cols * dx, east) and np.isclose(north - rows * dy, south)
    profile = dict(
        driver="GTiff", width=cols, height=rows, count=1, dtype="int16", crs="EPSG:4326",
        transform=from_origin(west, north, dx, dy), compress="deflate",
    )  # fmt: skip
    with rasterio.open(HERE / "jacksboro_fault_dem.tif", "w", **profile) as dst:
        dst.write(z, 1)
        dst.update_tags(source="matplotlib sample data jacksboro_fault_dem.npz (USGS 3 arc-second DEM)")


if __name__ == "__main__":
    main()
