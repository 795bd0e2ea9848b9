"""The exposure field flown in ``docs/results.md`` (issue 13 item 6, issue 16): the figure, the section.

:func:`write_exposure_figures` draws ``paper_exposure_tradeoff.png``: per layout, the plan's exposure
integral against its length (one point per exposure weight, the risk plan apart) above the flown mission
detection probability with 10 s scans against the length. :func:`exposure_lines` writes the section's
table.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")  # headless: figures are files
import matplotlib.pyplot as plt  # noqa: E402

from radarfly.experiments.exposure import CONTROLLER, SCAN_PERIOD_S  # noqa: E402


def tradeoff_figure(records: list[Any], path: Path) -> Path:
    """Plan exposure and flown detection probability against plan length, per layout."""
    layouts = list(dict.fromkeys(r.layout for r in records))
    fig, axes = plt.subplots(2, len(layouts), figsize=(5.0 * len(layouts), 6.4), dpi=110, squeeze=False)
    for col, lay in enumerate(layouts):
        recs = [r for r in records if r.layout == lay]
        top, bottom = axes[0, col], axes[1, col]
        for ax, key in ((top, "plan_exposure_m"), (bottom, "detection_probability_scan")):
            weighted = [r for r in recs if r.cost != "risk"]
            ax.plot([r.length_m for r in weighted], [getattr(r, key) for r in weighted], "o-", color="C0")
            for r in weighted:
                ax.annotate(
                    f"w {r.weight:g}",
                    (r.length_m, getattr(r, key)),
                    fontsize=7,
                    xytext=(4, 4),
                    textcoords="offset points",
                )
            for r in (r for r in recs if r.cost == "risk"):
                ax.plot(r.length_m, getattr(r, key), "^", color="C3", ms=8, label="risk plan")
            ax.grid(alpha=0.3)
        top.set_ylabel("plan exposure integral [m]")
        top.set_title(f"{lay}: length against exposure")
        bottom.set_ylabel(f"flown P(seen), {SCAN_PERIOD_S:g} s scans")
        bottom.set_ylim(-0.02, 1.02)
        bottom.set_xlabel("plan length [m]")
        if any(r.cost == "risk" for r in recs):
            bottom.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
    return path


def write_exposure_figures(run: Any, img_dir: str | Path) -> dict[str, Path]:
    """The experiment's figure into ``img_dir`` (nothing when it was not flown)."""
    records = getattr(run, "exposure", None)
    if not records:
        return {}
    img = Path(img_dir)
    img.mkdir(parents=True, exist_ok=True)
    return {"exposure_tradeoff": tradeoff_figure(records, img / "paper_exposure_tradeoff.png")}


# the shape of every optional section of results.md (threat_figures.threat_lines, tuning_lines): alike on
# purpose, each with its own records and text
def exposure_lines(run: Any, figures: dict[str, Path], md_dir: Path) -> list[str]:
    """The section of ``results.md`` (empty when the experiment was not flown)."""
    records = getattr(run, "exposure", None)
    if not records:
        return []
    lines = [
        "## The exposure field flown",
        "",
        "Ridge and jacksboro planned at several `planner.exposure_weight` values (0: the shortest undetected "
        'path; > 0: length + weight x the exposure integral) and on risk (`cost = "risk"`, the radars '
        f"looking once every {SCAN_PERIOD_S:g} s; benchmarks/risk.py), each plan flown once by "
        f"{CONTROLLER} through its CBF filter (nominal plant). Plan exposure: the integral along the "
        "waypoints (m). P(seen): the mission detection probability of the flight, with the scenario's "
        f"continuous look (one correlated look: the largest Pd met) and with every radar looking"
        f" once per {SCAN_PERIOD_S:g} s.",
        "",
        "| layout | cost | weight | plan length [m] | plan exposure [m] | flight | detected steps | "
        f"flown exposure [s] | P(seen), continuous | P(seen), {SCAN_PERIOD_S:g} s scans |",
        "|---|---|---:|---:|---:|---|---:|---:|---:|---:|",
    ]
    for r in records:
        flight = "goal reached" if r.reached_goal else r.status
        lines.append(
            f"| {r.layout} | {r.cost} | {r.weight:g} | {r.length_m:.0f} | {r.plan_exposure_m:.1f} | "
            f"{flight} | {r.detected_steps} | {r.exposure_integral_s:.3g} | {r.detection_probability:.3g} | "
            f"{r.detection_probability_scan:.3g} |"
        )
    if "exposure_tradeoff" in figures:
        rel = os.path.relpath(figures["exposure_tradeoff"], md_dir)
        lines += ["", f"![length against exposure, and the flown detection probability]({rel})"]
    return lines


__all__ = ["exposure_lines", "tradeoff_figure", "write_exposure_figures"]
