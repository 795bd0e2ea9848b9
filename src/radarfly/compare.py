"""A fair comparison of controllers on one mission: the same plan, the same seeded disturbances.

The mission is planned once (``rf.plan``) and timed once (``rf.Trajectory.from_waypoints``); every
controller then flies that same trajectory with the same seed, so the disturbance and noise draws are
identical. Ablations fly the paper's cascade with one part switched off:

* ``cbf``: no safety filter (``controller.cbf.enabled = false``) - does the CBF earn its keep?
* ``adaptation``: the IT-ASMC switching gain held fixed at ``K_max`` (``alpha = sigma = 0``) - a
  conventional integral-terminal SMC; does the adaptive law (30) earn its keep?
"""

from __future__ import annotations

import csv
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from radarfly.errors import ScenarioError

#: Configuration overrides of each ablation of the paper's cascade.
ABLATIONS: dict[str, dict[str, Any]] = {
    "cbf": {"cbf": {"enabled": False}},
    "adaptation": {"position": {"alpha": 0.0, "sigma": 0.0}},
}

#: Metric columns of the comparison table, in order (DESIGN.md names).
COLUMNS = (
    "rmse_pos_m", "max_err_pos_m", "detected_steps", "min_radar_margin_m", "min_terrain_clearance_m",
    "exposure_integral", "control_effort", "cbf_active_fraction", "qp_infeasible_steps",
    "step_time_median_us", "step_time_p99_us", "realtime_factor", "flight_time_s", "reached_goal",
)


@dataclass
class Entry:
    """One row: a controller (or ablation) and its flight."""

    label: str
    """Row label, e.g. ``lpv-mpc-itasmc`` or ``lpv-mpc-itasmc -cbf``."""
    controller: str
    """Registered controller name."""
    config: dict[str, Any]
    """Controller configuration overrides."""
    result: Any
    """The :class:`~radarfly.sim.FlightResult`."""


@dataclass
class Comparison:
    """The outcome of :func:`compare`."""

    plan: Any
    trajectory: Any
    world: Any
    entries: list[Entry] = field(default_factory=list)

    def rows(self) -> list[dict[str, Any]]:
        """One dict per entry: label, status and every metric."""
        out = []
        for e in self.entries:
            row: dict[str, Any] = {"controller": e.label, "status": e.result.status}
            row.update({k: e.result.metrics.get(k) for k in COLUMNS})
            out.append(row)
        return out


def parse_entries(controllers: Sequence[str], ablations: Sequence[str]) -> list[tuple[str, str, dict[str, Any]]]:
    """(label, controller, config) for each controller and each ablation of the paper's cascade."""
    from radarfly.control import available_controllers

    known = available_controllers()
    out: list[tuple[str, str, dict[str, Any]]] = []
    for name in controllers:
        if name not in known:
            raise ScenarioError("--controllers", f"unknown controller {name!r}; expected some of {known}")
        out.append((name, name, {}))
    for ab in ablations:
        if ab not in ABLATIONS:
            raise ScenarioError("--ablate", f"unknown ablation {ab!r}; expected some of {sorted(ABLATIONS)}")
        out.append((f"lpv-mpc-itasmc -{ab}", "lpv-mpc-itasmc", ABLATIONS[ab]))
    return out


def compare(
    scn: Any,
    controllers: Sequence[str] = ("lpv-mpc-itasmc", "pid", "lqr"),
    *,
    ablations: Sequence[str] = (),
    seed: int | None = None,
    plan: Any = None,
    progress: Callable[[str], None] | None = None,
) -> Comparison:
    """Plan once, then fly every controller (and ablation) on that plan with the same seed."""
    import radarfly as rf
    from radarfly.sim import fly

    seed = int(scn.seed if seed is None else seed)
    entries = parse_entries(controllers, ablations)
    world = rf.World.from_scenario(scn)
    if plan is None:
        plan = rf.plan(scn, seed=seed)
    traj = trajectory_for(scn, plan, world)
    comp = Comparison(plan=plan, trajectory=traj, world=world)
    for label, name, cfg in entries:
        if progress is not None:
            progress(label)
        result = fly(scn, controller=name, seed=seed, plan=plan, trajectory=traj, world=world, config=cfg)
        comp.entries.append(Entry(label, name, cfg, result))
    return comp


def trajectory_for(scn: Any, plan: Any, world: Any) -> Any:
    """The scenario's time-parameterised spline through the plan's waypoints, re-checked against the world."""
    import radarfly as rf

    t = scn.trajectory
    return rf.Trajectory.from_waypoints(
        plan.waypoints, v_max=t.v_max, a_max=t.a_max, yaw=t.yaw, yaw_fixed=t.yaw_fixed,
        world=world, margin=scn.mission.margin, clearance=scn.mission.clearance,
    )


def _fmt(v: Any) -> str:
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if not math.isfinite(v):
            return str(v)
        return f"{v:.4g}"
    return "" if v is None else str(v)


def write_tables(comp: Comparison, out: Path) -> tuple[Path, Path]:
    """``comparison.md`` and ``comparison.csv`` in ``out``."""
    rows = comp.rows()
    cols = ["controller", "status", *COLUMNS]
    md = out / "comparison.md"
    lines = [
        f"Plan: {len(comp.plan.waypoints)} waypoints, length {comp.plan.length:.1f} m, "
        f"trajectory {comp.trajectory.duration:.1f} s; the same plan and seed for every row.", "",
        "| " + " | ".join(cols) + " |", "|" + "---|" * len(cols),
    ]
    lines += ["| " + " | ".join(_fmt(r[c]) for c in cols) + " |" for r in rows]
    md.write_text("\n".join(lines) + "\n")
    path_csv = out / "comparison.csv"
    with path_csv.open("w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=cols)
        w.writeheader()
        for r in rows:
            w.writerow({c: r[c] for c in cols})
    return md, path_csv


def overlay_figure(comp: Comparison, path: Path) -> Path:
    """Tracking error |p - p_ref| of every entry against time, one figure."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(2, 1, figsize=(9, 6), dpi=120, sharex=True)
    for e in comp.entries:
        log = e.result.log
        err = np.linalg.norm(log.pos - log.ref_pos, axis=1)
        axes[0].plot(log.t, err, label=e.label, lw=1.0)
        axes[1].plot(log.t, np.where(np.isfinite(log.radar_margin), log.radar_margin, np.nan), label=e.label, lw=1.0)
    axes[0].set_ylabel("|p - p_ref| [m]")
    axes[0].set_yscale("log")
    axes[0].legend(fontsize=8)
    axes[1].axhline(0.0, color="r", ls="--", lw=0.8)
    axes[1].set_ylabel("radar margin [m]")
    axes[1].set_xlabel("t [s]")
    axes[0].set_title("tracking error and radar margin, same plan and disturbances")
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
    return path
