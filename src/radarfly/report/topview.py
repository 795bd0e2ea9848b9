"""The top view every figure builds on: hillshaded terrain, coverage (visible vs terrain-masked), start/goal.

A 2-D picture of 3-D coverage is a slice: each cell shows the radars' coverage at one height, the part the
radars see shaded red, the part of the spheres hidden behind terrain shaded blue ("masked"), the outline of
the slice dark red (:func:`radarfly.report.coverage.coverage_grid`, the world's own line of sight). The
height is, with a flight path given, **the path's altitude**: each cell at the height of the path's sample
nearest to it in the plane (so along the route the picture shows what the vehicle met; far from it, the
coverage at the altitude of the nearest part of the route); without one, ``agl`` metres above the ground.
A radar's full range circle is not drawn: at the altitude flown the slice is smaller, or empty.
"""

from __future__ import annotations

from typing import Any

import matplotlib

matplotlib.use("Agg")  # headless: figures are files
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.axes import Axes  # noqa: E402
from matplotlib.colors import ListedColormap  # noqa: E402
from matplotlib.patches import Patch  # noqa: E402

from radarfly.report.shading import hillshade  # noqa: E402


def draw_top_view(
    ax: Axes,
    world: Any,
    *,
    agl: float = 20.0,
    start: np.ndarray | None = None,
    goal: np.ndarray | None = None,
    resolution: int = 220,
    path: np.ndarray | None = None,
) -> None:
    """Draw the terrain, the radars' coverage slice, start and goal on ``ax``.

    The slice is at ``path``'s altitude (each cell: its nearest path sample's z) when a path (n, 3) is
    given, else at ``agl`` m above the ground (module docstring).
    """
    from radarfly.report.coverage import MASKED, VISIBLE, coverage_grid, route_altitude

    b = world.bounds
    extent = (b[0, 0], b[0, 1], b[1, 0], b[1, 1])
    shade = hillshade(world.terrain, b, (resolution, resolution))
    ax.imshow(shade, origin="lower", extent=extent, cmap="gray", vmin=0.0, vmax=1.2, interpolation="bilinear")
    x, y = np.linspace(b[0, 0], b[0, 1], resolution), np.linspace(b[1, 0], b[1, 1], resolution)
    gx, gy = np.meshgrid(x, y)
    gz = world.terrain.height(gx, gy)
    cs = ax.contour(gx, gy, gz, levels=8, colors="saddlebrown", linewidths=0.5, alpha=0.6)
    ax.clabel(cs, fontsize=6, fmt="%.0f")
    flown = path is not None and len(path) > 0
    z = route_altitude(np.asarray(path, float), gx, gy) if flown else gz + agl
    code = coverage_grid(world, x, y, z, gz)
    seen, masked = code == VISIBLE, code == MASKED
    for layer, colour, alpha in ((seen, "red", 0.35), (masked, "royalblue", 0.25)):
        ax.imshow(
            np.where(layer, 1.0, np.nan),
            origin="lower",
            extent=extent,
            cmap=ListedColormap([colour]),
            alpha=alpha,
            interpolation="nearest",
        )
    if np.any(seen | masked):
        ax.contour(gx, gy, (seen | masked).astype(float), levels=[0.5], colors="darkred", linewidths=0.8)
    for r in world.radars:
        rx, ry = r.antenna[:2]
        ax.plot(rx, ry, marker="^", color="darkred", ms=7, mec="k")
        ax.annotate(r.name, (rx, ry), textcoords="offset points", xytext=(5, 5), fontsize=8, color="darkred")
    if start is not None:
        ax.plot(start[0], start[1], "o", color="limegreen", mec="k", ms=9, label="start")
    if goal is not None:
        ax.plot(goal[0], goal[1], "*", color="gold", mec="k", ms=14, label="goal")
    where = "at the flight's altitude (nearest point of the path)" if flown else f"{agl:.0f} m AGL"
    finish_map(ax, extent, f"coverage, visible ({where})", "coverage, terrain-masked")


def finish_map(
    ax: Axes,
    extent: tuple[float, float, float, float],
    visible_label: str,
    masked_label: str,
    *,
    masked_alpha: float = 0.25,
    framealpha: float = 0.8,
) -> None:
    """Limits (``extent`` = x0, x1, y0, y1 in m), equal aspect, axis labels and the legend of a map view.

    The legend lists the two coverage shades (visible red, terrain-masked blue) first, then whatever the
    axes already carry a label for (start, goal, paths).
    """
    ax.set_xlim(extent[0], extent[1])
    ax.set_ylim(extent[2], extent[3])
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    handles = [
        Patch(color="red", alpha=0.35, label=visible_label),
        Patch(color="royalblue", alpha=masked_alpha, label=masked_label),
    ]
    ax.legend(
        handles=handles + ax.get_legend_handles_labels()[0],
        loc="upper left",
        fontsize=7,
        framealpha=framealpha,
    )


def top_view_figure(world: Any, scn: Any, path: str, *, title: str | None = None) -> None:
    """Write the scenario's top view as a PNG at ``path``."""
    start, goal = scn.start_goal_absolute()
    fig, ax = plt.subplots(figsize=(7.5, 7.0), dpi=120)
    draw_top_view(ax, world, agl=float(scn.mission.start[2]), start=start, goal=goal)
    ax.set_title(title or f"{scn.name}: terrain and radar coverage")
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
