"""The Markdown of ``docs/results.md`` (``radarfly paper``).

Findings, setup, the claims table, per-layout tables and figures, failures.

Every number comes from the records of a :class:`~radarfly.experiments.PaperRun`; every verdict from a
:class:`~radarfly.experiments.Claim` (:mod:`radarfly.experiments.claims`) or, in the findings, from the
same named thresholds.
"""

from __future__ import annotations

import math
import os
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from radarfly.campaign.compare import with_disturbance
from radarfly.control.position import DISTURBANCE_BOUND_G
from radarfly.experiments.claims import (
    ALIKE_RMSE_RATIO_MAX,
    CBF_DOMINATES_RATIO,
    CEILING_SHARE_MIN,
    CLAIM_DISTURBED_RATIO_MIN,
    CLAIM_PARITY_RATIO,
    MILLIMETRE_LEVEL_M,
    VERTICAL_SHARE_MIN,
    Claim,
    check_claims,
)
from radarfly.experiments.definitions import (
    CASCADE,
    COMBINED,
    CONDITIONS,
    CONTROLLERS,
    QUICK_DURATION_S,
    SENSITIVITY_LAYOUT,
)
from radarfly.experiments.records import LayoutRun, PaperRun
from radarfly.experiments.summary import (
    layout_ratios,
    near_share,
    ratio,
    rmses,
    sensitivity_names,
    sensitivity_rmse,
    slack_steps,
    summarise,
    vertical_share,
)
from radarfly.experiments.text import (
    cbf_context,
    cm_text,
    m_text,
    ratio_text,
    rmse_text,
    span_x_text,
)
from radarfly.report.exposure_figures import exposure_lines, write_exposure_figures
from radarfly.report.paper_figures import write_figures
from radarfly.report.plan_ids import budget_text, plan_hash
from radarfly.report.threat_figures import threat_lines, write_threat_figures
from radarfly.report.tuning_figures import tuning_lines, write_tuning_figures
from radarfly.runtime.provenance import commit_description


def _rel(path: Path, base: Path) -> str:
    return os.path.relpath(path, base).replace(os.sep, "/")


def claims_table(claims: Sequence[Claim]) -> list[str]:
    """The claims table: what the paper says, the verdict, what was measured; one row per claim."""
    lines = ["| the paper says | verdict | measured |", "|---|---|---|"]
    lines += [f"| {c.statement} | **{c.verdict}** | {c.evidence} |" for c in claims]
    return lines


def _layout_table(run: PaperRun, lr: LayoutRun) -> list[str]:
    name = lr.layout.name
    lines = [
        "| controller | CBF | RMSE nominal | RMSE disturbed (mean +- sd) | max err nom / dist [m] | detected "
        "nom / dist | min radar margin nom / dist [m] | exposure nom / dist [s] | effort nom / dist | "
        "CBF active nom / dist | step median / p99 [us] | goal reached |",
        "|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for cbf in (True, False):
        for ctrl in CONTROLLERS:
            nom = summarise(run.select(layout=name, condition="nominal", controller=ctrl, cbf=cbf))
            dis = summarise(run.select(layout=name, condition="disturbed", controller=ctrl, cbf=cbf))
            if nom is None or dis is None:
                continue
            both = summarise(run.select(layout=name, controller=ctrl, cbf=cbf))
            assert both is not None
            lines.append(
                f"| {ctrl} | {'on' if cbf else 'off'} | {cm_text(nom.rmse)} | {cm_text(dis.rmse)} +- "
                f"{cm_text(dis.rmse_sd)} | "
                f"{m_text(nom.max_err)} / {m_text(dis.max_err)} | {nom.detected} / {dis.detected} | "
                f"{m_text(nom.margin)} / {m_text(dis.margin)} | {nom.exposure:.3g} / {dis.exposure:.3g} | "
                f"{nom.effort:.4g} / {dis.effort:.4g} | {100 * nom.cbf_fraction:.1f} % / "
                f"{100 * dis.cbf_fraction:.1f} % | {both.step_median:.0f} / {both.step_p99:.0f} | "
                f"{both.reached} / {both.n} |"
            )
    return lines


#: Why the cascade loses to PID under the combined disturbance (found by instrumenting it on ridge); printed
#: only when the measured pattern (the error mostly vertical, PID better) is there.
K_MAX_DIAGNOSIS = (
    "The likely cause (found by instrumenting the controller on ridge with the first design's "
    "K_max = 0.3 g): the IT-ASMC's switching gain is bounded by K_max (design bound "
    f"{DISTURBANCE_BOUND_G} g, control/position.py); where the disturbance needs more than that in z, "
    "K saturates at K_max, the error integral runs into its clamp and the sliding mode is lost. "
    "PID's integrator has no such bound."
)


def _headline(run: PaperRun) -> list[str]:
    """Summarise the findings in a few bullets, every number from the records."""
    out: list[str] = []
    every = run.records + run.sensitivity
    det = sum(r.metrics["detected_steps"] for r in every)
    det_on = sum(r.metrics["detected_steps"] for r in run.records if r.cbf)
    n_on = len(run.select(cbf=True))
    out.append(
        f"- **Never detected.** {det_on} detected steps in {n_on} flights through the CBF, {det} in all "
        f"{len(every)} flights (the filter off included)"
        + (": the plan alone keeps every controller out of coverage on these layouts." if det == 0 else ".")
    )
    nom = {c: rmses(run.select(controller=c, cbf=False, condition="nominal")) for c in CONTROLLERS}
    if all(nom.values()):
        q = float(np.median([ratio(a, b) for a, b in zip(nom["pid"], nom[CASCADE], strict=True)]))
        small = max(max(v) for v in nom.values()) < MILLIMETRE_LEVEL_M
        out.append(
            f"- **Nominal, the tracking law alone** (RMSE: {rmse_text(nom)}): the cascade is about {q:.1f}x "
            + ("better" if q >= CLAIM_PARITY_RATIO else "worse")
            + " than PID"
            + (
                ", on errors of millimetres: PID and LQR, with the reference acceleration fed forward, are "
                "near-perfect on the paper's own nominal plant too."
                if small
                else "."
            )
        )
    dis = {c: rmses(run.select(controller=c, cbf=False, condition="disturbed")) for c in CONTROLLERS}
    if all(dis.values()):
        per = []
        for lr in run.layouts:
            rq = layout_ratios(run, lr.layout.name, "disturbed", False)
            if rq:
                per.append((lr.layout.name, rq["pid"]))
        cas = run.select(controller=CASCADE, cbf=False, condition="disturbed")
        z_share = float(np.mean([vertical_share(r.rmse_axes) for r in cas]))
        text = (
            "- **Disturbed (wind, gusts, +20 % mass and inertia, noise), the tracking law alone**: "
            f"PID/cascade RMSE ratio {ratio_text(per)} (> 1: the cascade is better); RMSE {rmse_text(dis)}."
        )
        pid_better = any(
            ratio(a, b) < CLAIM_PARITY_RATIO for a, b in zip(dis["pid"], dis[CASCADE], strict=True)
        )
        if z_share > VERTICAL_SHARE_MIN and pid_better:
            text += f" {100 * z_share:.0f} % of the cascade's squared error is vertical. {K_MAX_DIAGNOSIS}"
        elif pid_better:
            text += (
                f" {100 * z_share:.0f} % of the cascade's squared error is vertical (mean over its flights)."
            )
        out.append(text)
    if run.sensitivity:
        single: list[tuple[str, float]] = []
        combo: list[tuple[str, float]] = []
        for n in sensitivity_names(run):
            rm = sensitivity_rmse(run, n)
            if CASCADE in rm and "pid" in rm:
                (combo if n in COMBINED else single).append((n, ratio(rm["pid"], rm[CASCADE])))
        if single:
            qs = [q for _, q in single]
            text = (
                f"- **Each disturbance alone** ({SENSITIVITY_LAYOUT}, CBF off): PID/cascade "
                f"{span_x_text(qs)} ({ratio_text(single)})"
            )
            if combo:
                text += f"; combined: {ratio_text(combo)}"
                pair = [r for r in run.sensitivity if r.condition == COMBINED[0] and r.controller == CASCADE]
                if pair and dict(combo).get(COMBINED[0], math.inf) < CLAIM_PARITY_RATIO:
                    ax = pair[0].rmse_axes
                    share = vertical_share(ax)
                    if share > VERTICAL_SHARE_MIN:
                        text += (
                            f". Under {COMBINED[0]} {100 * share:.0f} % of the cascade's squared error is "
                            f"vertical (z RMSE {cm_text(ax[2])}). {K_MAX_DIAGNOSIS[:-1]}"
                        )
            verdict = (
                "the paper's disturbance-rejection claim holds one disturbance at a time, "
                "not for their combination"
                if min(qs) > CLAIM_DISTURBED_RATIO_MIN and any(q < CLAIM_PARITY_RATIO for _, q in combo)
                else "see the claims table"
            )
            out.append(f"{text}: {verdict}.")
    on_dis = run.select(cbf=True, condition="disturbed")
    if on_dis:
        spans = {c: rmses([r for r in on_dis if r.controller == c]) for c in CONTROLLERS}
        means = [float(np.mean(v)) for v in spans.values() if v]
        alike = max(means) < ALIKE_RMSE_RATIO_MAX * min(means)
        text = f"- **Disturbed, through the CBF (the mission)**: RMSE {rmse_text(spans)}"
        text += (
            f", alike for every controller: the filter's deviations set the error ({cbf_context(on_dis)})."
            if alike
            else f" ({cbf_context(on_dis)})."
        )
        ceiling = near_share(on_dis, "ceiling")
        off_dis = run.select(cbf=False, condition="disturbed")
        on_mean = float(np.mean(rmses(on_dis)))
        off_mean = float(np.mean(rmses(off_dis))) if off_dis else math.inf
        if on_mean > CBF_DOMINATES_RATIO * off_mean and ceiling > CEILING_SHARE_MIN:
            text += (
                " Where the plan runs a few metres under the world's ceiling, the filter's bounds barrier, "
                "with its robustness allowance, pulls the disturbed vehicle down off the reference."
            )
        elif on_mean <= CBF_DOMINATES_RATIO * off_mean:
            text += (
                f" Mean RMSE through the CBF {cm_text(on_mean)}, of the tracking law alone "
                f"{cm_text(off_mean)}: the "
                "filter costs the disturbed flights little (its rows are written on v + d_hat, the "
                "disturbance observer's estimate of the flown acceleration; "
                "[the CBF filter](concepts/cbf.md))."
            )
        out.append(text)
    return out


def results_markdown(run: PaperRun, figures: dict[str, Path], md_dir: Path) -> str:
    """Compose the text of ``results.md``."""
    from radarfly.sim.disturbance import disturbance_text

    dist_scn = with_disturbance(run.layouts[0].scenario).disturbance
    n_flights = len(run.records) + len(run.sensitivity)
    lines = [
        "# Results: the paper's simulation section, measured",
        "",
        f"Generated by `radarfly paper{' --quick' if run.quick else ''}` on {run.started} in "
        f"{run.wall_s / 60.0:.1f} min ({n_flights} flights, {run.jobs} "
        f"process{'es' if run.jobs > 1 else ''}); "
        f"commit {run.commit or commit_description()}; machine: {run.machine}. "
        "Do not edit by hand: rerun the command.",
        "",
    ]
    if run.quick:
        lines += [
            f"**Quick run**: every flight is cut to its first {QUICK_DURATION_S:g} s, one disturbed seed; "
            "the numbers only show that the pipeline works, not the missions.",
            "",
        ]
    lines += [
        'The paper (Vu Tien, Pham) validates its architecture "in MATLAB simulations with multiple '
        "radar layouts "
        "and terrain occlusions, demonstrating accurate tracking, strict radar-evasion compliance, and clear "
        'advantages over traditional controllers (PID, LQR, ...)" with figures only. Here each claim is '
        "measured.",
        "",
        "## Findings",
        "",
        *_headline(run),
        "",
        "## Setup",
        "",
        "- **Layouts** (planned once each by RRT* with the scenario's seed and budget - a work budget of "
        "`planner.max_samples` samples, so the same plan on any machine; every flight of a layout flies "
        "that same plan and trajectory object; plan hash: the first 12 hex digits of the SHA-256 of the "
        "waypoints' float64 bytes, the same on a rerun that planned the same):",
        "",
        "| layout | what | radars | budget | plan hash | plan length [m] | trajectory [s] "
        "| plan exposure [m] | planning [s] |",
        "|---|---|---:|---|---|---:|---:|---:|---:|",
    ]
    for lr in run.layouts:
        lines.append(
            f"| {lr.layout.name} | {lr.layout.description} | {len(lr.world.radars)} | {budget_text(lr.plan)} "
            f"| `{plan_hash(lr.plan.waypoints)}` | {lr.plan.length:.0f} "
            f"| {lr.trajectory.duration:.1f} | {lr.plan.exposure:.1f} | {lr.plan.planning_time_s:.2f} |"
        )
    lines += [
        "",
        "- **Controllers**: `lpv-mpc-itasmc` (the paper's cascade: FL + IT-ASMC, LPV-MPC attitude "
        "loop), `pid` "
        "and `lqr` - same rates, limits, mixer and design bandwidths ([controllers](guide/controllers.md)).",
        "- **CBF**: every controller's desired acceleration goes through the same CBF safety filter "
        "([the CBF filter](concepts/cbf.md)) - the mission as the paper flies it (`CBF on`). "
        "Each is flown again with the "
        "filter off "
        "(`CBF off`): the tracking law alone, because with the filter on the error against the planned "
        "reference includes the deviations the filter makes on purpose.",
        "- **Conditions**: `nominal` = the paper's plant (no disturbance; deterministic, one flight); "
        f"`disturbed` = {disturbance_text(dist_scn)} (wind from the west; {run.seeds} seed"
        f"{'s' if run.seeds > 1 else ''}; every controller of a seed sees the same draws).",
        "- **Metrics** (binding names): RMSE and max of |p - p_ref| over the flight; detected steps "
        "(`world.detected`, must be 0); smallest radar margin among radars in line of sight; "
        "exposure integral "
        "(s); control effort (integral of squared motor speeds / hover, 1 per second of hover); controller "
        "step time (wall clock, Python, this machine).",
        "",
        "## The paper's claims, checked",
        "",
    ]
    lines += claims_table(check_claims(run))
    lines += ["", "## Per layout", ""]
    for lr in run.layouts:
        name = lr.layout.name
        lines += [f"### {name}", "", lr.layout.description + ".", ""]
        lines += _layout_table(run, lr)
        lines.append("")
        for key, caption in (
            (f"{name}_paths", "planned and flown paths, disturbed, through the CBF (fig. 6)"),
            (f"{name}_error", "tracking error against time"),
            (f"{name}_3d", "3-D view of the cascade's nominal flight (fig. 5)"),
            (f"{name}_plan", "the RRT* plan (fig. 4)"),
        ):
            if key in figures:
                lines.append(f"![{name}: {caption}]({_rel(figures[key], md_dir)})")
                lines.append("")
    lines += ["## All layouts", ""]
    if "rmse" in figures:
        lines += [
            f"![position RMSE per layout, condition and controller]({_rel(figures['rmse'], md_dir)})",
            "",
        ]
    lines += [
        "RMSE ratios (> 1: the cascade tracks better):",
        "",
        "| layout | condition | PID / cascade, CBF off | LQR / cascade, CBF off | PID / cascade, CBF on | "
        "LQR / cascade, CBF on |",
        "|---|---|---:|---:|---:|---:|",
    ]
    for lr in run.layouts:
        for cond in CONDITIONS:
            off, on = (
                layout_ratios(run, lr.layout.name, cond, False),
                layout_ratios(run, lr.layout.name, cond, True),
            )
            if off and on:
                lines.append(
                    f"| {lr.layout.name} | {cond} | {off['pid']:.2f} | {off['lqr']:.2f} | {on['pid']:.2f} | "
                    f"{on['lqr']:.2f} |"
                )
    if run.sensitivity:
        lines += [
            "",
            f"## Each disturbance alone ({SENSITIVITY_LAYOUT}, CBF off, seed 0)",
            "",
            "| disturbance | " + " | ".join(f"{c} RMSE" for c in CONTROLLERS) + " | PID / cascade | "
            "max err cascade / PID [m] |",
            "|---|" + "---:|" * (len(CONTROLLERS) + 2),
        ]
        for n in sensitivity_names(run):
            rec = {r.controller: r for r in run.sensitivity if r.condition == n}
            if CASCADE not in rec or "pid" not in rec:
                continue
            rm = {c: rec[c].metrics["rmse_pos_m"] for c in rec}
            lines.append(
                f"| {n} | "
                + " | ".join(cm_text(rm[c]) for c in CONTROLLERS if c in rm)
                + f" | {ratio(rm['pid'], rm[CASCADE]):.2f} | {rec[CASCADE].metrics['max_err_pos_m']:.3g} / "
                f"{rec['pid'].metrics['max_err_pos_m']:.3g} |"
            )
        if "sensitivity" in figures:
            lines += ["", f"![each disturbance alone]({_rel(figures['sensitivity'], md_dir)})"]
    ridge_figs = [figures[k] for k in sorted(figures) if k.startswith("ridge_fig")]
    if ridge_figs:
        lines += ["", f"## The paper's Figures 7-11 (ridge, {CASCADE}, nominal, through the CBF)", ""]
        lines += [f"![{p.stem}]({_rel(p, md_dir)})" for p in ridge_figs]
    lines += ["", *tuning_lines(run, figures, md_dir)]  # tuned/untuned and agile sections
    lines += ["", *threat_lines(run, figures, md_dir)]  # threats that appear and move
    lines += ["", *exposure_lines(run, figures, md_dir)]  # the exposure field flown
    lines += ["", "## Failures and warnings", ""]
    bad = [
        r
        for r in run.records + run.sensitivity
        if r.status != "ok"
        or not r.metrics["reached_goal"]
        or r.metrics["qp_infeasible_steps"]
        or r.metrics["detected_steps"]
    ]
    slack = [r for r in run.records if slack_steps(r)]
    if not bad and not slack:
        lines.append(
            "None among the layouts' flights and the sensitivity rows (the tuned, agile, threat and exposure "
            "sections above report their own outcomes): every one ran to its end and reached the goal, with "
            "no detection, no attitude-QP infeasibility and no CBF slack."
        )
    for r in bad:
        lines.append(
            f"- {r.layout} {r.condition} seed {r.seed} {r.controller} (CBF {'on' if r.cbf else 'off'}): "
            f"status {r.status}, reached goal {r.metrics['reached_goal']}, detected "
            f"{r.metrics['detected_steps']}, QP infeasible {r.metrics['qp_infeasible_steps']}"
        )
    for r in slack:
        lines.append(
            f"- {r.layout} {r.condition} seed {r.seed} {r.controller} (CBF {'on' if r.cbf else 'off'}): "
            f"CBF slack on {slack_steps(r)} steps"
        )
    lines += [
        "",
        "How to reproduce: `radarfly paper` (add `--jobs 2` to use two processes; step times then "
        "share the CPU). Every plan here stops on a work budget (`planner.max_samples`, the replanner's "
        "`planner.replan_max_samples`), so a rerun on any machine, under any load and with any `--jobs`, "
        "plans the same paths (the plan hashes above) and flies the same flights; only the wall times "
        "(planning, step times, real-time factors, replan latencies) and the date differ.",
        "",
    ]
    return "\n".join(lines)


def write_results(run: PaperRun, md_path: str | Path, img_dir: str | Path | None = None) -> list[Path]:
    """Write the figures and ``results.md``; returns every file written (the document first)."""
    md = Path(md_path)
    md.parent.mkdir(parents=True, exist_ok=True)
    img = Path(img_dir) if img_dir is not None else md.parent / "img"
    figures = write_figures(run, img)
    figures.update(write_tuning_figures(run, img))
    figures.update(write_threat_figures(run, img))
    figures.update(write_exposure_figures(run, img))
    md.write_text(results_markdown(run, figures, md.parent))
    return [md, *figures.values()]


__all__ = [
    "K_MAX_DIAGNOSIS",
    "claims_table",
    "results_markdown",
    "write_results",
]
