"""The mission's figures around the paper's tracking plots: Figures 4, 5, 6 and a safety figure (PNG).

* fig. 4 (``fig04_plan.png``): the RRT* search in the top view - the planner's own drawing
  (:func:`radarfly.report.plan_figures.top_view`): tree, raw and smoothed path, coverage at its altitude.
* fig. 5 (``fig05_3d.png``): 3-D view - terrain surface, the visible part of each radar's coverage sphere
  (:mod:`radarfly.report.coverage`), the planned trajectory and the flown path coloured by exposure.
* fig. 6 (``fig06_result.png``): the result after tracking - the shared top view
  (:func:`radarfly.report.topview.draw_top_view`, the coverage slice at the altitude flown along the path)
  with the planned and the flown paths and each flight's detected steps beside its P(seen), over the
  altitude profile of the flight (terrain under the vehicle, clearance floor, reference and flown altitude).
* ``fig12_safety.png`` (not in the paper): radar margin, terrain clearance, exposure and the CBF's activity
  and slack against time - the evidence for "strict radar-evasion compliance".

Figures 7-11 (x, y, z and attitude tracking, U1-U4) are :mod:`radarfly.report.flight_figures`.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import TYPE_CHECKING

import matplotlib

matplotlib.use("Agg")  # headless: figures are files
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.collections import LineCollection  # noqa: E402
from matplotlib.colors import LinearSegmentedColormap, Normalize  # noqa: E402

from radarfly.report.coverage import coverage_shell  # noqa: E402
from radarfly.report.topview import draw_top_view  # noqa: E402

if TYPE_CHECKING:
    from matplotlib.axes import Axes

    from radarfly.planning import Plan, Trajectory
    from radarfly.scenario import Scenario
    from radarfly.sim.flightlog import FlightLog
    from radarfly.world import World

#: File names of the mission figures, by the paper's numbering (12: ours).
MISSION_FIGURE_FILES = {
    4: "fig04_plan.png",
    5: "fig05_3d.png",
    6: "fig06_result.png",
    12: "fig12_safety.png",
}
#: Colour map of exposure along paths: YlOrRd without its palest third, so a path of zero exposure (orange)
#: still stands out on the grey hillshade and the green terrain.
EXPOSURE_CMAP = LinearSegmentedColormap.from_list(
    "exposure", plt.get_cmap("YlOrRd")(np.linspace(0.35, 1.0, 64))
)
#: Colour map of the 3-D terrain: matplotlib's "terrain" without its sea blues.
TERRAIN_CMAP = LinearSegmentedColormap.from_list("land", plt.get_cmap("terrain")(np.linspace(0.25, 0.95, 64)))
DPI = 110


def _finite(a: np.ndarray) -> np.ndarray:
    return np.where(np.isfinite(a), a, np.nan)


def plan_figure(
    world: World, scn: Scenario, plan: Plan, traj: Trajectory, path: Path, *, title: str = ""
) -> Path:
    """Figure 4: the planner's top view of the search (tree, raw and smoothed paths) at ``path``."""
    from radarfly.report.plan_figures import top_view
    from radarfly.report.plan_ids import budget_text

    fig, ax = plt.subplots(figsize=(8.0, 7.6), dpi=DPI)
    top_view(ax, world, scn, plan, traj)
    ax.set_title(
        title or f"{scn.name}: RRT* plan ({plan.backend}, seed {plan.seed}, {budget_text(plan)}) (fig. 4)"
    )
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
    return path


def scene3d_figure(
    world: World, scn: Scenario, planned: np.ndarray, log: FlightLog | None, path: Path, *, title: str = ""
) -> Path:
    """Figure 5: terrain, visible coverage, planned (dashed) and flown (coloured by exposure) paths in 3-D."""
    from mpl_toolkits.mplot3d.art3d import Line3DCollection

    b = np.asarray(world.bounds, float)
    fig = plt.figure(figsize=(9.0, 7.5), dpi=DPI)
    ax = fig.add_subplot(projection="3d", computed_zorder=False)
    n = 70
    gx, gy = np.meshgrid(np.linspace(b[0, 0], b[0, 1], n), np.linspace(b[1, 0], b[1, 1], n))
    gz = world.terrain.height(gx, gy)
    relief = max(float(np.ptp(gz)), 1.0)
    ax.plot_surface(
        gx,
        gy,
        gz,
        cmap=TERRAIN_CMAP,
        linewidth=0,
        antialiased=False,
        alpha=0.85,
        zorder=1,
        vmin=float(gz.min()) - 0.1 * relief,
        vmax=float(gz.max()) + 0.3 * relief,
    )
    for radar in world.radars:
        shell = coverage_shell(world, radar, n_az=40, n_el=20)
        quad = shell.quad_visible()
        pts = np.concatenate([shell.points, shell.points[:, :1]], axis=1)  # close the azimuth seam
        colours = np.zeros(pts.shape[:2] + (4,))
        colours[..., 0] = 0.85
        colours[:-1, :-1, 3] = np.where(quad, 0.16, 0.0)
        if quad.any():
            ax.plot_surface(
                pts[..., 0], pts[..., 1], pts[..., 2], facecolors=colours, linewidth=0, shade=False, zorder=2
            )
        x, y, z = radar.antenna
        ax.scatter([x], [y], [z], marker="^", color="darkred", s=40, zorder=6)
        ax.text(x, y, z + 0.04 * np.ptp(b[2]), radar.name, color="darkred", fontsize=8, zorder=7)
    ax.plot(
        planned[:, 0],
        planned[:, 1],
        planned[:, 2],
        "--",
        color="royalblue",
        lw=1.4,
        zorder=5,
        label="planned",
    )
    if log is not None and len(log) > 1:
        p = log.pos
        seg = np.stack([p[:-1], p[1:]], axis=1)
        e = log.exposure
        norm = Normalize(0.0, max(1e-6, float(np.nanmax(e))))
        lc = Line3DCollection(list(seg), cmap=EXPOSURE_CMAP, norm=norm, linewidths=2.2, zorder=6)
        lc.set_array(0.5 * (e[:-1] + e[1:]))
        ax.add_collection3d(lc)
        fig.colorbar(lc, ax=ax, shrink=0.55, pad=0.08, label="exposure along the flown path")
        ax.plot([], [], color="orangered", lw=2.2, label="flown (colour: exposure)")
    start, goal = planned[0], planned[-1]
    ax.scatter(*start, color="limegreen", edgecolor="k", s=60, zorder=8, label="start")
    ax.scatter(*goal, color="gold", edgecolor="k", marker="*", s=140, zorder=8, label="goal")
    ax.plot([], [], color=(0.85, 0, 0, 0.4), lw=6, label="coverage (visible part)")
    span = b[:, 1] - b[:, 0]
    ax.set_box_aspect((1.0, span[1] / span[0], max(0.25, span[2] / span[0])))
    ax.set_xlim(*b[0])
    ax.set_ylim(*b[1])
    ax.set_zlim(*b[2])
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_zlabel("z [m]")
    ax.view_init(elev=32, azim=-120)
    ax.legend(loc="upper left", fontsize=7)
    ax.set_title(title or f"{scn.name}: the tracking process in 3-D (fig. 5)")
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
    return path


def draw_flown_top(
    ax: Axes,
    world: World,
    scn: Scenario,
    planned: np.ndarray,
    flights: Mapping[str, FlightLog],
    *,
    colour_by_exposure: bool = True,
) -> LineCollection | None:
    """Draw the shared top view with the planned and each flown path; returns the colour-bar mappable.

    One flight is coloured by its exposure (``colour_by_exposure``); several get one colour each.
    """
    start, goal = scn.start_goal_absolute()
    logs = [log for log in flights.values() if len(log) >= 2]
    # the coverage at the altitude flown along the path (the first flight's, else the plan's)
    path = logs[0].pos[np.all(np.isfinite(logs[0].pos), axis=1)] if logs else planned
    draw_top_view(ax, world, agl=float(scn.mission.start[2]), start=start, goal=goal, path=path)
    ax.plot(planned[:, 0], planned[:, 1], "--", color="royalblue", lw=1.6, label="planned", zorder=4)
    mappable = None
    for i, (label, log) in enumerate(flights.items()):
        if len(log) < 2:
            continue
        xy = log.pos[:, :2]
        if colour_by_exposure and len(flights) == 1:
            e = log.exposure
            lc = LineCollection(
                list(np.stack([xy[:-1], xy[1:]], axis=1)),
                cmap=EXPOSURE_CMAP,
                norm=Normalize(0.0, max(1e-6, float(np.nanmax(e)))),
                linewidths=2.4,
                zorder=5,
            )
            lc.set_array(0.5 * (e[:-1] + e[1:]))
            ax.add_collection(lc)
            mappable = lc
            ax.plot([], [], color="orangered", lw=2.4, label=f"{label} flown (colour: exposure)")
        else:
            ax.plot(xy[:, 0], xy[:, 1], color=f"C{i + 1}", lw=1.3, label=f"{label} flown", zorder=5)
    legend = ax.get_legend()  # the top view's, naming its two coverage shades
    shades = [] if legend is None else list(legend.legend_handles[:2])
    ax.legend(
        handles=shades + ax.get_legend_handles_labels()[0], loc="upper left", fontsize=7, framealpha=0.85
    )
    lines = [detection_line(world, label, log) for label, log in flights.items() if len(log) >= 2]
    if lines:
        ax.text(
            0.99,
            0.01,
            "\n".join(lines),
            transform=ax.transAxes,
            ha="right",
            va="bottom",
            fontsize=7,
            bbox={"facecolor": "white", "alpha": 0.85, "edgecolor": "0.6"},
            zorder=6,
        )
    return mappable


def detection_line(world: World | None, label: str, log: FlightLog) -> str:
    """``<label>: N detected steps, P(seen) p`` of a flown log (P(seen): the flight's looks, all radars)."""
    from radarfly.world.flight_detection import detection_metrics

    steps = int(np.sum(log.detected))
    p_seen = float(detection_metrics(world, log)["detection_probability"])
    return f"{label}: {steps} detected steps, P(seen) {p_seen:.3g}"


def result_figure(
    world: World,
    scn: Scenario,
    planned: np.ndarray,
    flights: Mapping[str, FlightLog],
    path: Path,
    *,
    title: str = "",
) -> Path:
    """Figure 6: the top view with planned and flown paths over the altitude profile of the flight(s)."""
    fig = plt.figure(figsize=(8.0, 10.0), dpi=DPI)
    grid = fig.add_gridspec(2, 1, height_ratios=[3.2, 1.3])
    ax = fig.add_subplot(grid[0])
    mappable = draw_flown_top(ax, world, scn, planned, flights)
    if mappable is not None:
        fig.colorbar(mappable, ax=ax, shrink=0.6, pad=0.02, label="exposure")
    ax.set_title(title or f"{scn.name}: results after tracking (fig. 6)")
    side = fig.add_subplot(grid[1])
    clearance = float(scn.mission.clearance)
    for i, (label, log) in enumerate(flights.items()):
        if len(log) < 2:
            continue
        ground = world.terrain.height(log.pos[:, 0], log.pos[:, 1])
        if i == 0:
            side.fill_between(
                log.t,
                float(world.bounds[2, 0]),
                ground,
                color="tan",
                alpha=0.8,
                label="terrain under the vehicle",
            )
            side.plot(
                log.t,
                ground + clearance,
                ":",
                color="saddlebrown",
                lw=1.0,
                label=f"clearance floor (+{clearance:g} m)",
            )
            side.plot(log.t, log.ref_pos[:, 2], "--", color="royalblue", lw=1.2, label="reference z")
        side.plot(
            log.t,
            log.pos[:, 2],
            color=f"C{i + 1}" if len(flights) > 1 else "orangered",
            lw=1.1,
            label=f"{label} flown z",
        )
    side.set_xlabel("t [s]")
    side.set_ylabel("altitude [m]")
    side.grid(alpha=0.3)
    side.legend(loc="best", fontsize=7)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
    return path


def safety_figure(
    scn: Scenario, log: FlightLog, path: Path, *, title: str = "", world: World | None = None
) -> Path:
    """Radar margin, terrain clearance, exposure and CBF activity/slack against time.

    With ``world``, the exposure panel also shows P(seen at least once) growing over the flight.
    """
    fig, axes = plt.subplots(4, 1, figsize=(8.0, 8.5), dpi=DPI, sharex=True)
    t = log.t
    margin, clearance = float(scn.mission.margin), float(scn.mission.clearance)
    axes[0].plot(t, _finite(log.radar_margin), color="red", lw=1.1)
    axes[0].axhline(margin, color="k", ls="--", lw=0.8, label=f"mission margin {margin:g} m")
    axes[0].axhline(0.0, color="red", ls=":", lw=0.8, label="coverage boundary")
    axes[0].set_ylabel("radar margin [m]\n(radars in sight)")
    axes[0].legend(loc="best", fontsize=7)
    if not np.isfinite(log.radar_margin).any():
        axes[0].text(
            0.5,
            0.5,
            "no radar ever had line of sight",
            transform=axes[0].transAxes,
            ha="center",
            va="center",
            fontsize=9,
            color="0.3",
        )
    axes[1].plot(t, _finite(log.terrain_clearance), color="saddlebrown", lw=1.1)
    axes[1].axhline(clearance, color="k", ls="--", lw=0.8, label=f"mission clearance {clearance:g} m")
    axes[1].set_ylabel("terrain clearance [m]")
    axes[1].legend(loc="best", fontsize=7)
    axes[2].plot(t, log.exposure, color="darkorange", lw=1.1)
    if log.detected.any():
        axes[2].plot(t[log.detected], log.exposure[log.detected], "rx", ms=4, label="detected")
        axes[2].legend(loc="best", fontsize=7)
    if world is not None:
        from radarfly.world.flight_detection import detection_curve

        axes[2].plot(t, detection_curve(world, log), color="purple", lw=1.1, label="P(seen at least once)")
        axes[2].legend(loc="best", fontsize=7)
    axes[2].set_ylabel("exposure,\nP(seen at least once)")
    axes[2].set_ylim(-0.02, 1.02)
    axes[3].fill_between(
        t,
        0.0,
        log.cbf_active.astype(float),
        step="mid",
        color="C0",
        alpha=0.25,
        label=f"CBF active ({100.0 * float(np.mean(log.cbf_active)):.1f} % of steps)",
    )
    ax_s = axes[3].twinx()
    ax_s.plot(t, log.cbf_slack, color="C3", lw=1.0, label="slack")
    ax_s.set_ylabel("CBF slack [m/s^2]", color="C3")
    ax_s.set_ylim(0.0, max(1e-3, 1.1 * float(np.nanmax(log.cbf_slack, initial=0.0))))
    axes[3].set_ylabel("CBF active")
    axes[3].set_ylim(0.0, 1.05)
    axes[3].legend(loc="upper left", fontsize=7)
    axes[-1].set_xlabel("t [s]")
    for ax in axes:
        ax.grid(alpha=0.3)
    axes[0].set_title(title or f"{scn.name}: safety margins, exposure and the CBF")
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
    return path


def mission_figures(
    world: World,
    scn: Scenario,
    plan: Plan,
    traj: Trajectory,
    log: FlightLog,
    out_dir: str | Path,
    *,
    label: str = "",
) -> list[Path]:
    """Write figures 4-11 (and 12) for one mission into ``out_dir``; returns the PNG paths in order.

    The flight figures (5-12) need at least two logged samples; a flight that failed at once gets fig. 4.
    """
    from radarfly.report.flight_figures import flight_figures

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    prefix = f"{label}: " if label else ""
    planned = traj.positions(2.0)
    files = [plan_figure(world, scn, plan, traj, out / MISSION_FIGURE_FILES[4])]
    if len(log) < 2:
        return files
    files.append(
        scene3d_figure(
            world,
            scn,
            planned,
            log,
            out / MISSION_FIGURE_FILES[5],
            title=f"{prefix}{scn.name} in 3-D (fig. 5)",
        )
    )
    files.append(
        result_figure(
            world,
            scn,
            planned,
            {label or "flown": log},
            out / MISSION_FIGURE_FILES[6],
            title=f"{prefix}{scn.name}, results after tracking (fig. 6)",
        )
    )
    files += flight_figures(log, out, label=label)
    files.append(
        safety_figure(
            scn,
            log,
            out / MISSION_FIGURE_FILES[12],
            title=f"{prefix}safety margins, exposure and the CBF",
            world=world,
        )
    )
    return files


__all__ = [
    "MISSION_FIGURE_FILES",
    "detection_line",
    "draw_flown_top",
    "mission_figures",
    "plan_figure",
    "result_figure",
    "safety_figure",
    "scene3d_figure",
]
