"""The top view every figure builds on: hillshaded terrain, coverage (visible vs terrain-masked), start/goal.

Coverage is drawn at a constant height above ground (``agl``, default the mission's cruise AGL): each radar's
range circle, the part of its coverage it actually sees shaded in red, the part hidden behind terrain shaded
grey ("masked"). A 2-D picture of a 3-D field is a choice: the view at the altitude the vehicle flies.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import matplotlib

matplotlib.use("Agg")  # headless: figures are files
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.axes import Axes  # noqa: E402
from matplotlib.colors import ListedColormap  # noqa: E402
from matplotlib.patches import Circle, Patch  # noqa: E402

from radarfly.report.shading import hillshade  # noqa: E402

if TYPE_CHECKING:
    from radarfly.scenario import Scenario
    from radarfly.world import World


def draw_top_view(
    ax: Axes,
    world: World,
    *,
    agl: float = 20.0,
    start: np.ndarray | None = None,
    goal: np.ndarray | None = None,
    resolution: int = 220,
) -> None:
    """Draw the terrain, the radars' coverage at ``agl`` m above ground, start and goal on ``ax``."""
    b = world.bounds
    extent = (b[0, 0], b[0, 1], b[1, 0], b[1, 1])
    shade = hillshade(world.terrain, b, (resolution, resolution))
    ax.imshow(shade, origin="lower", extent=extent, cmap="gray", vmin=0.0, vmax=1.2, interpolation="bilinear")
    gx, gy = np.meshgrid(np.linspace(b[0, 0], b[0, 1], resolution), np.linspace(b[1, 0], b[1, 1], resolution))
    gz = world.terrain.height(gx, gy)
    cs = ax.contour(gx, gy, gz, levels=8, colors="saddlebrown", linewidths=0.5, alpha=0.6)
    ax.clabel(cs, fontsize=6, fmt="%.0f")
    pts = np.stack([gx.ravel(), gy.ravel(), (gz + agl).ravel()], axis=1)
    inside = np.stack([r.distance(pts) <= r.coverage_radius for r in world.radars], axis=1)
    seen = world.detected(pts).reshape(gx.shape)
    masked = (inside.any(axis=1).reshape(gx.shape)) & ~seen
    # the coverage layers, as report/plan_figures.py draws them for the plan figure (other masks)
    for layer, colour, alpha in ((seen, "red", 0.35), (masked, "royalblue", 0.25)):
        ax.imshow(
            np.where(layer, 1.0, np.nan),
            origin="lower",
            extent=extent,
            cmap=ListedColormap([colour]),
            alpha=alpha,
            interpolation="nearest",
        )
    for r in world.radars:
        x, y = r.antenna[:2]
        ax.add_patch(Circle((x, y), r.coverage_radius, fill=False, ec="darkred", lw=1.0, ls="--"))
        ax.plot(x, y, marker="^", color="darkred", ms=7, mec="k")
        ax.annotate(r.name, (x, y), textcoords="offset points", xytext=(5, 5), fontsize=8, color="darkred")
    if start is not None:
        ax.plot(start[0], start[1], "o", color="limegreen", mec="k", ms=9, label="start")
    if goal is not None:
        ax.plot(goal[0], goal[1], "*", color="gold", mec="k", ms=14, label="goal")
    finish_map(ax, extent, f"coverage, visible ({agl:.0f} m AGL)", "coverage, terrain-masked")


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


def top_view_figure(world: World, scn: Scenario, path: str, *, title: str | None = None) -> None:
    """Write the scenario's top view as a PNG at ``path``."""
    start, goal = scn.start_goal_absolute()
    fig, ax = plt.subplots(figsize=(7.5, 7.0), dpi=120)
    draw_top_view(ax, world, agl=float(scn.mission.start[2]), start=start, goal=goal)
    ax.set_title(title or f"{scn.name}: terrain and radar coverage")
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
