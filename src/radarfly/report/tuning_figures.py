"""The tuned/untuned evaluation and the agile set in ``docs/results.md``: the Pareto figure and the sections.

:func:`write_tuning_figures` draws ``paper_pareto.png`` (RMSE against control effort and against noise
jitter, each controller's sweep of its position bandwidth, its tuned and untuned points marked);
:func:`tuning_lines` writes the two sections (means with 95 % bootstrap intervals; the agile table).
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")  # headless: figures are files
import matplotlib.pyplot as plt  # noqa: E402

from radarfly.experiments.definitions import CONTROLLERS  # noqa: E402
from radarfly.experiments.text import ci_text
from radarfly.experiments.tuned import TunedRun, pareto_points, summaries  # noqa: E402


def pareto_figure(run: TunedRun, path: Path) -> Path:
    """RMSE against effort (left) and against noise jitter (right) over each controller's bandwidth sweep."""
    fig, axes = plt.subplots(1, 2, figsize=(12, 4.8), dpi=110, sharey=True)
    summ = {(s.controller, s.variant): s for s in summaries(run)}
    for k, name in enumerate(CONTROLLERS):
        pts = pareto_points(run, name)
        for ax, attr in zip(axes, ("effort", "jitter"), strict=True):
            if pts:
                xs = [getattr(p, attr).mean for p in pts]
                ys = [p.rmse.mean for p in pts]
                ax.plot(xs, ys, "-o", color=f"C{k}", ms=4, lw=1.0, label=f"{name} (bandwidth sweep)")
                for p, x, y in zip(pts, xs, ys, strict=True):
                    ax.annotate(f"{p.bandwidth:.2g}", (x, y), fontsize=6, color=f"C{k}")
            for variant, marker in (("tuned", "*"), ("untuned", "s")):
                s = summ.get((name, variant))
                if s is None:
                    continue
                ax.errorbar(
                    getattr(s, attr).mean,
                    s.rmse.mean,
                    yerr=[[s.rmse.mean - s.rmse.lo], [s.rmse.hi - s.rmse.mean]],
                    fmt=marker,
                    color=f"C{k}",
                    ms=10 if marker == "*" else 6,
                    mfc="none" if variant == "untuned" else f"C{k}",
                    label=f"{name} {variant}",
                )
    axes[0].set_xlabel("control effort: RMS (w - w_hover) / w_hover")
    axes[1].set_xlabel("noise jitter: RMS step change of w / w_hover (noise-only hover)")
    axes[0].set_ylabel("position RMSE, m (geometric mean over the held-out references)")
    for ax in axes:
        ax.set_yscale("log")
        ax.grid(True, which="both", alpha=0.3)
    axes[1].legend(fontsize=7, loc="best")
    fig.suptitle("Held-out references, disturbed: RMSE against effort and jitter (labels: bandwidth, rad/s)")
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path)
    plt.close(fig)
    return path


def write_tuning_figures(run: Any, img: Path) -> dict[str, Path]:
    """The figures of the tuned evaluation of a :class:`~radarfly.experiments.records.PaperRun` (if any)."""
    tuned = getattr(run, "tuned", None)
    if tuned is None or not tuned.pareto:
        return {}
    return {"pareto": pareto_figure(tuned, img / "paper_pareto.png")}


def _rel(path: Path, base: Path) -> str:
    return Path(os.path.relpath(path, base)).as_posix()


_ci = ci_text  # the one interval format (experiments/text.py), also the paper-rate section's


def tuning_lines(run: Any, figures: dict[str, Path], md_dir: Path) -> list[str]:
    """The sections "Tuned and untuned" and "Agile set" (empty when the run flew neither)."""
    from radarfly.experiments.agile import agile_lines
    from radarfly.experiments.tuned import HOVER_S, held_out, paper_rate_lines

    out: list[str] = []
    tuned: TunedRun | None = getattr(run, "tuned", None)
    if tuned is not None:
        refs = ", ".join(label for label, _ in held_out(tuned.duration_s))
        out += [
            "## Tuned and untuned controllers",
            "",
            f'Each controller with its shipped `tuned` gains (`[controller] gains = "tuned"`, written by '
            f"`radarfly tune`) and with its design gains, on held-out references ({refs}; "
            f"{tuned.duration_s:g} s each) under the disturbed condition with {tuned.seeds} randomised "
            f"disturbance seeds, plus a {min(HOVER_S, tuned.duration_s):g} s noise-only hover per seed for "
            "the jitter. Means over the seeds with 95 % bootstrap intervals (2,000 resamples, seeded); RMSE "
            "in cm, per seed the geometric mean over the references (as in the tuning's objective); effort: "
            "RMS (w - w_hover) / w_hover; jitter: RMS step-to-step change of w / w_hover under sensor noise "
            "alone (definitions: [airframes and tuning](guide/airframes.md)).",
            "",
            "| controller | gains | position bandwidth [rad/s] | RMSE [cm] | effort | noise jitter | "
            + " | ".join(f"{label} [cm]" for label, _ in held_out(tuned.duration_s))
            + " | failed |",
            "|---|---|---:|---:|---:|---:|" + "---:|" * len(held_out(tuned.duration_s)) + "---:|",
        ]
        for s in summaries(tuned):
            per = " | ".join(
                _ci(s.by_reference.get(lab, _NAN), 100.0) for lab, _ in held_out(tuned.duration_s)
            )
            out.append(
                f"| {s.controller} | {s.variant} | {s.bandwidth:.3g} | {_ci(s.rmse, 100.0)} | "
                f"{_ci(s.effort)} | {_ci(s.jitter)} | {per} | {s.failed} |"
            )
        out.append("")
        out += [f"- {line}" for line in tuned_findings(tuned)]
        out.append("")
        if "pareto" in figures:
            out += [f"![RMSE against effort and jitter]({_rel(figures['pareto'], md_dir)})", ""]
    if tuned is not None:
        out += paper_rate_lines(tuned)  # the paper-rate variant at equal bandwidths (experiments/tuned.py)
    out += agile_lines(getattr(run, "agile", None) or [])  # the agile set's section (experiments/agile.py)
    return out


class _Nan:
    n = 0
    mean = lo = hi = float("nan")


_NAN = _Nan()


def tuned_findings(tuned: TunedRun) -> list[str]:
    """One sentence per baseline: whether the tuned baseline beats the tuned cascade (intervals separated)."""
    from radarfly.experiments.claims import tuned_verdicts

    return [text for _name, _verdict, text in tuned_verdicts(tuned)]


__all__ = ["pareto_figure", "tuned_findings", "tuning_lines", "write_tuning_figures"]
