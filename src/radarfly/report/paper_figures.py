"""The figures of ``docs/results.md`` (``radarfly paper``), as PNG files (matplotlib, headless Agg backend).

Per layout: the plan (fig. 4), the planned and flown paths (fig. 6), the 3-D view (fig. 5) and the tracking
error overlay; over all layouts: the RMSE bars and the sensitivity bars; the ridge cascade's Figures 7-11.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")  # headless: figures are files
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from radarfly.experiments.definitions import CASCADE, CONDITIONS, CONTROLLERS, SENSITIVITY_LAYOUT  # noqa: E402
from radarfly.experiments.records import LayoutRun, PaperRun  # noqa: E402
from radarfly.experiments.summary import summarise  # noqa: E402


def error_overlay(run: PaperRun, lr: LayoutRun, path: Path) -> Path:
    """Tracking error against time of every controller on one layout (seed 0): condition x CBF panels."""
    fig, axes = plt.subplots(2, 2, figsize=(12, 7), dpi=110, sharex=True, sharey=True)
    for i, cond in enumerate(CONDITIONS):
        for j, cbf in enumerate((True, False)):
            ax = axes[i, j]
            for k, name in enumerate(CONTROLLERS):
                recs = run.select(layout=lr.layout.name, condition=cond, controller=name, cbf=cbf, seed=0)
                if not recs or recs[0].log is None or len(recs[0].log) == 0:
                    continue
                log = recs[0].log
                err = np.maximum(np.linalg.norm(log.pos - log.ref_pos, axis=1), 1e-5)
                ax.plot(
                    log.t,
                    err,
                    color=f"C{k}",
                    lw=0.9,
                    label=f"{name} (RMSE {recs[0].metrics['rmse_pos_m']:.3g} m)",
                )
            ax.set_yscale("log")
            ax.grid(alpha=0.3, which="both")
            ax.set_title(
                f"{cond}, {'through the CBF (mission)' if cbf else 'CBF off (tracking law alone)'}",
                fontsize=10,
            )
            ax.legend(fontsize=7, loc="lower right")
    for ax in axes[:, 0]:
        ax.set_ylabel("|p - p_ref| [m]")
    for ax in axes[-1]:
        ax.set_xlabel("t [s]")
    fig.suptitle(f"{lr.layout.name}: tracking error, same plan, same seeded disturbances (seed 0)")
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
    return path


def rmse_bars(run: PaperRun, path: Path) -> Path:
    """Position RMSE per layout, condition and controller, through the CBF and without it."""
    groups = [(lr.layout.name, cond) for lr in run.layouts for cond in CONDITIONS]
    fig, axes = plt.subplots(1, 2, figsize=(13, 4.6), dpi=110, sharey=True)
    width = 0.26
    for ax, cbf in zip(axes, (True, False), strict=True):
        x = np.arange(len(groups))
        for k, name in enumerate(CONTROLLERS):
            vals, errs = [], []
            for lay, cond in groups:
                s = summarise(run.select(layout=lay, condition=cond, controller=name, cbf=cbf))
                vals.append(s.rmse if s else np.nan)
                errs.append(s.rmse_sd if s else 0.0)
            ax.bar(
                x + (k - 1) * width,
                np.maximum(vals, 1e-5),
                width,
                yerr=errs,
                label=name,
                color=f"C{k}",
                capsize=2,
            )
        ax.set_xticks(x, [f"{lay}\n{cond}" for lay, cond in groups], fontsize=8)
        ax.set_yscale("log")
        ax.grid(alpha=0.3, axis="y", which="both")
        ax.set_title("through the CBF (the mission)" if cbf else "CBF off (the tracking law alone)")
    axes[0].set_ylabel("position RMSE [m] (disturbed: mean +- sd over seeds)")
    axes[0].legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
    return path


def sensitivity_bars(run: PaperRun, path: Path) -> Path:
    """Position RMSE of each controller under each disturbance alone."""
    names = list(dict.fromkeys(r.condition for r in run.sensitivity))
    fig, ax = plt.subplots(figsize=(11, 4.2), dpi=110)
    width = 0.26
    x = np.arange(len(names))
    for k, ctrl in enumerate(CONTROLLERS):
        vals = []
        for n in names:
            recs = [r for r in run.sensitivity if r.condition == n and r.controller == ctrl]
            vals.append(recs[0].metrics["rmse_pos_m"] if recs else np.nan)
        ax.bar(x + (k - 1) * width, np.maximum(vals, 1e-5), width, label=ctrl, color=f"C{k}")
    ax.set_xticks(x, names, fontsize=8)
    ax.set_yscale("log")
    ax.set_ylabel("position RMSE [m]")
    ax.grid(alpha=0.3, axis="y", which="both")
    ax.legend(fontsize=8)
    ax.set_title(f"{SENSITIVITY_LAYOUT}, CBF off: each disturbance alone (seed 0)")
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
    return path


def write_figures(run: PaperRun, img_dir: Path) -> dict[str, Path]:
    """Write the figures of ``results.md`` into ``img_dir``; returns them by key."""
    from radarfly.report.flight_figures import flight_figures
    from radarfly.report.mission_figures import plan_figure, result_figure, scene3d_figure

    img_dir.mkdir(parents=True, exist_ok=True)
    out: dict[str, Path] = {}
    for lr in run.layouts:
        name = lr.layout.name
        planned = lr.trajectory.positions(2.0)
        out[f"{name}_plan"] = plan_figure(
            lr.world, lr.scenario, lr.plan, lr.trajectory, img_dir / f"paper_{name}_plan.png"
        )
        flights = {}
        for ctrl in CONTROLLERS:
            recs = run.select(layout=name, condition="disturbed", controller=ctrl, cbf=True, seed=0)
            if recs and recs[0].log is not None and len(recs[0].log) > 1:
                flights[ctrl] = recs[0].log
        if flights:
            out[f"{name}_paths"] = result_figure(
                lr.world,
                lr.scenario,
                planned,
                flights,
                img_dir / f"paper_{name}_paths.png",
                title=f"{name}: planned and flown paths, disturbed (seed 0), through the CBF",
            )
        nominal = run.select(layout=name, condition="nominal", controller=CASCADE, cbf=True, seed=0)
        if nominal and nominal[0].log is not None and len(nominal[0].log) > 1:
            out[f"{name}_3d"] = scene3d_figure(
                lr.world,
                lr.scenario,
                planned,
                nominal[0].log,
                img_dir / f"paper_{name}_3d.png",
                title=f"{name}: {CASCADE}, nominal, in 3-D (fig. 5)",
            )
        out[f"{name}_error"] = error_overlay(run, lr, img_dir / f"paper_{name}_error.png")
    ridge = run.select(layout="ridge", condition="nominal", controller=CASCADE, cbf=True, seed=0)
    if ridge and ridge[0].log is not None and len(ridge[0].log) > 1:
        for p in flight_figures(ridge[0].log, img_dir / "paper_ridge", label=f"ridge, {CASCADE}, nominal"):
            out[f"ridge_{p.stem}"] = p
    out["rmse"] = rmse_bars(run, img_dir / "paper_rmse.png")
    if run.sensitivity:
        out["sensitivity"] = sensitivity_bars(run, img_dir / "paper_sensitivity.png")
    return out


__all__ = ["error_overlay", "rmse_bars", "sensitivity_bars", "write_figures"]
