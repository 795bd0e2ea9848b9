"""The top view of fig. 6 and radarfly check: the coverage slice at the altitude flown, not range circles."""

from __future__ import annotations

from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
import pytest

import radarfly as rf
from radarfly.report.coverage import VISIBLE, coverage_grid, route_altitude
from radarfly.report.topview import draw_top_view

ROOT = Path(__file__).resolve().parents[1]


def test_route_altitude_is_the_nearest_samples_height() -> None:
    path = np.array([[0.0, 0.0, 10.0], [100.0, 0.0, 50.0], [100.0, 100.0, 90.0]])
    x = np.array([[1.0, 60.0], [99.0, 100.0]])
    y = np.array([[2.0, -5.0], [70.0, 40.0]])
    assert np.array_equal(route_altitude(path, x, y), [[10.0, 50.0], [90.0, 50.0]])


@pytest.mark.parametrize(("z", "most"), [(120.0, 1.0), (199.0, 0.5)])
def test_top_view_draws_the_slice_at_the_paths_altitude(z: float, most: float) -> None:
    world = rf.World.from_scenario(rf.load_scenario(ROOT / "scenarios" / "ridge.toml"))
    path = np.array([[50.0, 50.0, z], [950.0, 950.0, z]])
    fig, ax = plt.subplots()
    n = 120
    draw_top_view(ax, world, path=path, resolution=n)
    seen_layer = np.asarray(ax.images[1].get_array().filled(np.nan), float)
    plt.close(fig)
    b = world.bounds
    x, y = np.linspace(b[0, 0], b[0, 1], n), np.linspace(b[1, 0], b[1, 1], n)
    gx, gy = np.meshgrid(x, y)
    ground = world.terrain.height(gx, gy)
    expected = coverage_grid(world, x, y, np.full(gx.shape, z), ground) == VISIBLE
    assert np.array_equal(np.isfinite(seen_layer), expected)
    # within the range circles, and near the 200 m ceiling far smaller than them
    circles = np.zeros(gx.shape, bool)
    for r in world.radars:
        circles |= np.hypot(gx - r.antenna[0], gy - r.antenna[1]) <= r.coverage_radius
    assert not np.any(expected & ~circles) and expected.sum() <= most * circles.sum()
    assert "flight's altitude" in ax.get_legend().get_texts()[0].get_text()
