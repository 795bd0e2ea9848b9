"""The threat experiment in ``docs/results.md``: the timeline figure and the section.

:func:`write_threat_figures` draws ``paper_threats_timeline.png``: per layout, one row per way of flying
it, with the threats' appearances (dashed lines), the replans (triangles: filled when a new reference took
over), the detected steps (red) and the end of the flight (a dot: filled when the goal was reached).
:func:`threat_lines` writes the section: the detections of each way, and whether both are needed.
"""

from __future__ import annotations

import math
import os
from pathlib import Path
from typing import TYPE_CHECKING, Any

import matplotlib

matplotlib.use("Agg")  # headless: figures are files
import matplotlib.pyplot as plt  # noqa: E402

from radarfly.experiments.threats import CRITERION, VARIANTS, claim_outcomes  # noqa: E402

if TYPE_CHECKING:
    from radarfly.experiments.records import PaperRun


def timeline_figure(records: list[Any], path: Path) -> Path:
    """The timeline of appearances, replans and detections of every flight of the experiment."""
    layouts = list(dict.fromkeys(r.layout for r in records))
    fig, axes = plt.subplots(len(layouts), 1, figsize=(10, 1.0 + 1.3 * len(layouts)), dpi=110, squeeze=False)
    names = [v for v, _, _ in VARIANTS]
    for ax, lay in zip(axes[:, 0], layouts, strict=True):
        recs = {r.variant: r for r in records if r.layout == lay}
        for y, name in enumerate(names):
            r = recs.get(name)
            if r is None:
                continue
            ax.plot([0.0, r.flight_time_s], [y, y], color="0.7", lw=1.0)
            if len(r.detected_times):
                ax.plot(r.detected_times, [y] * len(r.detected_times), "|", color="C3", ms=8)
            for e in r.replans:
                if e["adopted"] or not str(e["cause"]).startswith("watchdog"):
                    ax.plot(e["t"], y, "^", color="C0", ms=7, mfc="C0" if e["adopted"] else "none")
            ax.plot(r.flight_time_s, y, "o", color="C2", mfc="C2" if r.reached_goal else "none")
            for _radar, t in r.appearances:
                ax.axvline(t, color="C1", ls="--", lw=0.8)
        ax.set_yticks(range(len(names)), names, fontsize=7)
        ax.set_ylim(-0.6, len(names) - 0.4)
        ax.set_title(lay, fontsize=9)
        ax.grid(axis="x", alpha=0.3)
    axes[-1, 0].set_xlabel(
        "time [s]  (dashed: a threat appears; triangle: replan, filled when adopted; red: detected; "
        "dot: end, filled at the goal)",
        fontsize=7,
    )
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path)
    plt.close(fig)
    return path


def write_threat_figures(run: PaperRun, img: Path) -> dict[str, Path]:
    """The figures of the threat experiment of a :class:`~radarfly.experiments.records.PaperRun` (if any)."""
    records = run.threats
    if not records:
        return {}
    return {"threats_timeline": timeline_figure(records, img / "paper_threats_timeline.png")}


def _m(v: float) -> str:
    return "-" if not math.isfinite(v) else f"{v:.1f}"


def threat_lines(run: PaperRun, figures: dict[str, Path], md_dir: Path) -> list[str]:
    """The section "Threats that appear and move" (empty when the run did not fly it)."""
    records = run.threats
    if not records:
        return []
    out = [
        "## Threats that appear and move: replanning and the filter",
        "",
        "Each layout's plan is made against the radars known at take-off; the threat appears after take-off"
        " (a pop-up across the route far ahead, the same pop-up close ahead, a radar that switches on and "
        "drives across the route at 4 m/s, a pop-up among ridge's five radars). Each is flown by the "
        "scenario's controller four ways: the online replanner and the CBF filter, each alone, and neither."
        " Detected steps count the radars on at each step's time, where they are then "
        "(`world.detected(points, t)`); the margin is the smallest distance outside the coverage of a radar"
        " on at the time (negative: inside). Replans: the ones a threat caused or that replaced the "
        "reference (the watchdog's checks that kept the plan are not counted).",
        "",
        "| layout | flown with | detected steps | min margin [m] | goal reached | replans (adopted) | "
        "CBF active | flight [s] |",
        "|---|---|---:|---:|---|---|---:|---:|",
    ]
    for r in records:
        caused = [e for e in r.replans if e["adopted"] or not str(e["cause"]).startswith("watchdog")]
        adopted = sum(1 for e in caused if e["adopted"])
        out.append(
            f"| {r.layout} | {r.variant} | {r.detected_steps} | {_m(r.min_margin_m)} | "
            f"{'yes' if r.reached_goal else 'no'} | {len(caused)} ({adopted}) | "
            f"{100 * r.cbf_active_fraction:.1f} % | {r.flight_time_s:.1f} |"
        )
    verdict = claim_outcomes(records)
    held = [lay for lay, (ok, _) in verdict.items() if ok]
    out += [
        "",
        f'The claim "both are needed", per layout ({CRITERION}): holds in {len(held)} of {len(verdict)}.',
        "",
        *(
            f"- {lay}: {'both needed' if ok else 'not borne out'} ({why})."
            for lay, (ok, why) in verdict.items()
        ),
    ]
    if "threats_timeline" in figures:
        rel = Path(os.path.relpath(figures["threats_timeline"], md_dir)).as_posix()
        out += ["", f"![timeline of appearances, replans and detections]({rel})"]
    return out


__all__ = ["threat_lines", "timeline_figure", "write_threat_figures"]
