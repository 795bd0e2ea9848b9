"""Figures of a plan: the paper's Figure 4 (top view of the RRT* search) and a side view of the path.

Top view: hillshaded terrain (``matplotlib.colors.LightSource`` on ``world.terrain.height``), the radars'
coverage on the horizontal plane at the path's mean altitude (red where a radar sees it, blue where the
sphere reaches but the terrain masks it), each coverage circle at that altitude and the margin around it,
the search tree, the raw path as found and the smoothed trajectory, start and goal.

Side view: altitude along the smoothed trajectory against distance flown, over the terrain profile under it
and the clearance floor.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import matplotlib

matplotlib.use("Agg")  # headless: figures are files
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.axes import Axes  # noqa: E402
from matplotlib.collections import LineCollection  # noqa: E402
from matplotlib.colors import ListedColormap  # noqa: E402

from radarfly.report.shading import hillshade as shade_terrain  # noqa: E402
from radarfly.report.topview import finish_map  # noqa: E402

if TYPE_CHECKING:
    from radarfly.planning.api import Plan
    from radarfly.planning.trajectory import Trajectory
    from radarfly.scenario import Scenario
    from radarfly.world import World

#: Largest number of tree edges drawn (a random subset beyond; plots of 10^5 segments are unreadable).
MAX_TREE_EDGES = 20_000


def hillshade(world: World, resolution: int = 300) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Shade the terrain on a grid over the world's x/y bounds (``LightSource``, light from the NW at 45 deg).

    Returns ``(shade (ny, nx) in [0, 1], x (nx,) m, y (ny,) m, height (ny, nx) m)``.
    """
    gx, gy, h = world.terrain.sample(world.bounds, (resolution, resolution))
    return shade_terrain(world.terrain, world.bounds, (resolution, resolution)), gx[0], gy[:, 0], h


def draw_coverage(ax: Axes, world: World, altitude: float, margin: float, resolution: int = 240) -> None:
    """Draw the coverage on the plane ``z = altitude`` (absolute, m).

    Visible (red) and terrain-masked (blue) parts, each sphere's circle at that altitude (solid) and with
    the margin (dashed).
    """
    b = world.bounds
    gx, gy = np.meshgrid(np.linspace(b[0, 0], b[0, 1], resolution), np.linspace(b[1, 0], b[1, 1], resolution))
    pts = np.stack([gx.ravel(), gy.ravel(), np.full(gx.size, altitude)], axis=1)
    ground = world.terrain.height(gx, gy)
    in_sphere = (world.radar_margin(pts) <= 0.0).any(axis=-1).reshape(gx.shape)
    seen = world.detected(pts).reshape(gx.shape)
    masked = in_sphere & ~seen & (altitude > ground)
    extent = (b[0, 0], b[0, 1], b[1, 0], b[1, 1])
    # the coverage layers of a top view, as report/topview.py draws them for radarfly check (other masks)
    for mask, colour, alpha in ((seen, "red", 0.35), (masked, "royalblue", 0.30)):
        ax.imshow(
            np.where(mask, 1.0, np.nan),
            origin="lower",
            extent=extent,
            cmap=ListedColormap([colour]),
            alpha=alpha,
            interpolation="nearest",
        )
    theta = np.linspace(0.0, 2.0 * np.pi, 241)
    for r in world.radars:
        ax_, ay, az = r.antenna
        for extra, style in ((0.0, "-"), (margin, "--")):
            rad2 = (r.coverage_radius + extra) ** 2 - (altitude - az) ** 2
            if rad2 > 0.0:
                rad = np.sqrt(rad2)
                ax.plot(ax_ + rad * np.cos(theta), ay + rad * np.sin(theta), style, color="darkred", lw=0.8)
        ax.plot(ax_, ay, "^", color="darkred", mec="k", ms=7)
        ax.annotate(r.name, (ax_, ay), textcoords="offset points", xytext=(5, 5), fontsize=8, color="darkred")


def draw_tree(ax: Axes, plan: Plan, rng: np.random.Generator | None = None) -> None:
    """Draw the search tree's edges in the x/y plane (a random subset if there are very many)."""
    seg = plan.tree.segments()
    if len(seg) == 0:
        return
    if len(seg) > MAX_TREE_EDGES:
        rng = rng or np.random.default_rng(0)
        seg = seg[rng.choice(len(seg), MAX_TREE_EDGES, replace=False)]
    ax.add_collection(
        LineCollection(
            list(seg[:, :, :2]),
            colors="0.25",
            linewidths=0.3,
            alpha=0.45,
            label=f"tree ({len(plan.tree)} nodes)",
        )
    )


def top_view(ax: Axes, world: World, scn: Scenario, plan: Plan, traj: Trajectory) -> float:
    """Draw the paper's Figure 4 on ``ax``; returns the altitude of the coverage slice, m."""
    shade, xs, ys, h = hillshade(world)
    extent = (xs[0], xs[-1], ys[0], ys[-1])
    ax.imshow(
        shade, origin="lower", extent=extent, cmap="gray", vmin=-0.2, vmax=1.2, interpolation="bilinear"
    )
    if np.ptp(h) > 1e-6:
        cs = ax.contour(xs, ys, h, levels=8, colors="saddlebrown", linewidths=0.5, alpha=0.6)
        ax.clabel(cs, fontsize=6, fmt="%.0f")
    path = traj.positions(2.0)
    altitude = float(np.mean(path[:, 2]))
    draw_coverage(ax, world, altitude, scn.mission.margin)
    draw_tree(ax, plan)
    raw = plan.raw_waypoints
    ax.plot(raw[:, 0], raw[:, 1], "--", color="orange", lw=1.2, label=f"raw path ({plan.raw_length:.0f} m)")
    line = LineCollection(
        list(np.stack([path[:-1, :2], path[1:, :2]], axis=1)),
        cmap="plasma",
        linewidths=2.2,
        label=f"smoothed ({traj.length:.0f} m)",
    )
    line.set_array(0.5 * (path[:-1, 2] + path[1:, 2]))
    ax.add_collection(line)
    ax.figure.colorbar(line, ax=ax, shrink=0.6, pad=0.02, label="altitude of the smoothed path [m]")
    ax.plot(*plan.waypoints[0, :2], "o", color="limegreen", mec="k", ms=9, label="start")
    ax.plot(*plan.waypoints[-1, :2], "*", color="gold", mec="k", ms=14, label="goal")
    finish_map(
        ax,
        extent,
        f"coverage seen at z = {altitude:.0f} m",
        "coverage masked by terrain",
        masked_alpha=0.30,
        framealpha=0.85,
    )
    return altitude


def side_view(ax: Axes, world: World, scn: Scenario, plan: Plan, traj: Trajectory) -> None:
    """Altitude of the smoothed trajectory against distance flown, over the terrain profile, on ``ax``."""
    path = traj.positions(1.0)
    s = np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(path, axis=0), axis=1))]
    ground = world.terrain.height(path[:, 0], path[:, 1])
    ax.fill_between(s, world.bounds[2, 0], ground, color="tan", alpha=0.8, label="terrain under the path")
    ax.plot(
        s,
        ground + scn.mission.clearance,
        ":",
        color="saddlebrown",
        lw=1.0,
        label=f"clearance floor (+{scn.mission.clearance:g} m)",
    )
    ax.plot(s, path[:, 2], "-", color="magenta", lw=1.8, label="smoothed trajectory")
    # Waypoints at the distance of their closest trajectory sample.
    idx = np.argmin(np.linalg.norm(path[None, :, :] - plan.waypoints[:, None, :], axis=2), axis=1)
    ax.plot(s[idx], plan.waypoints[:, 2], "o", color="k", ms=2.5, label="waypoints")
    ax.axhline(world.bounds[2, 1], color="0.4", lw=0.8, ls="--", label="ceiling")
    ax.set_xlim(0.0, s[-1])
    ax.set_xlabel("distance along the path [m]")
    ax.set_ylabel("altitude [m]")
    ax.legend(loc="best", fontsize=7)


def plan_figures(world: World, scn: Scenario, plan: Plan, traj: Trajectory, out: Path) -> list[Path]:
    """Write ``plan_top.png`` (Figure 4) and ``plan_side.png`` into ``out``; returns their paths."""
    out.mkdir(parents=True, exist_ok=True)
    fig, ax = plt.subplots(figsize=(8.0, 7.6), dpi=120)
    top_view(ax, world, scn, plan, traj)
    ax.set_title(
        f"{scn.name}: {plan.backend} plan, seed {plan.seed} ({plan.planning_time_s:.2f} s, "
        f"first solution {1e3 * plan.first_solution_time_s:.0f} ms)"
    )
    fig.tight_layout()
    top = out / "plan_top.png"
    fig.savefig(top)
    plt.close(fig)
    fig, ax = plt.subplots(figsize=(10.0, 3.6), dpi=120)
    side_view(ax, world, scn, plan, traj)
    ax.set_title(f"{scn.name}: altitude along the path ({traj.length:.0f} m, {traj.duration:.0f} s)")
    fig.tight_layout()
    side = out / "plan_side.png"
    fig.savefig(side)
    plt.close(fig)
    return [top, side]
