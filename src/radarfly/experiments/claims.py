"""The paper's claims as data, their thresholds as named constants.

Each claim is a :class:`Claim` whose verdict is computed from the records against a named threshold.
:mod:`radarfly.report.results_md` lays them out as the claims table of ``results.md`` (and reuses the
thresholds in its findings).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from functools import partial
from typing import TYPE_CHECKING

import numpy as np

from radarfly.experiments.definitions import CASCADE, CONDITIONS, CONTROLLERS, SENSITIVITY_LAYOUT
from radarfly.experiments.records import PaperRun
from radarfly.experiments.summary import (
    layout_ratios,
    ratio,
    rmses,
    sensitivity_names,
    sensitivity_rmse,
    summarise,
)
from radarfly.experiments.text import cbf_context, cm_text, m_text, span_text

if TYPE_CHECKING:
    from radarfly.experiments.tuned import TunedRun

#: Detected steps a flight through the CBF may have for "strict radar-evasion compliance".
CLAIM_DETECTED_STEPS_MAX = 0
#: Mean RMSE through the CBF over that of the tracking law alone above which the filter's deviations
#: "dominate" a layout's error (claim "accurate tracking"; also the findings).
CBF_DOMINATES_RATIO = 2.0
#: PID/cascade and LQR/cascade RMSE ratio (tracking law alone) every layout must exceed for "clear
#: advantages over PID and LQR" to hold.
CLAIM_ADVANTAGE_RATIO_MIN = 1.5
#: RMSE ratio under which the cascade is worse than the other controller ("does not hold").
CLAIM_PARITY_RATIO = 1.0
#: Largest RMSE of the tracking law alone under which an advantage is "at the millimetre level", m.
MILLIMETRE_LEVEL_M = 0.01
#: PID/cascade RMSE ratio each disturbance alone must exceed for "disturbance-rejected tracking".
CLAIM_DISTURBED_RATIO_MIN = 1.0
#: Time inside a coverage sphere hidden by terrain that a filtered flight must exceed to show "terrain
#: occlusions" used, s.
CLAIM_MASKED_TIME_MIN_S = 0.0
#: Worst p99 step time of the cascade (through the CBF) for "real time": its default inner period, us.
CLAIM_STEP_P99_MAX_US = 1e4
#: Share of the cascade's squared error that is vertical above which the findings call it vertical.
VERTICAL_SHARE_MIN = 0.7
#: Largest over smallest controller mean RMSE through the CBF under which the findings call them alike.
ALIKE_RMSE_RATIO_MAX = 1.2
#: Share of the CBF's active time near the ceiling above which the findings blame the ceiling.
CEILING_SHARE_MIN = 0.5


@dataclass(frozen=True)
class Claim:
    """One claim of the paper, checked."""

    statement: str
    """What the paper says, and where."""
    quantity: str
    """The quantity measured against :attr:`threshold`."""
    value: float
    """That quantity, measured (nan when it does not apply)."""
    threshold: float
    """The threshold it is held against (one of this module's constants)."""
    verdict: str
    """``holds``, ``does not hold``, ``partly``, ``weak``, possibly qualified; computed from the records."""
    evidence: str
    """The measurements behind the verdict, one paragraph."""


def radar_evasion(run: PaperRun) -> Claim:
    """Every flight of the cascade through the CBF undetected."""
    casc = run.select(controller=CASCADE, cbf=True)
    det = sum(r.metrics["detected_steps"] for r in casc)
    det_off = sum(r.metrics["detected_steps"] for r in run.select(cbf=False))
    all_on = run.select(cbf=True)
    det_on = sum(r.metrics["detected_steps"] for r in all_on)
    margin = min(r.metrics["min_radar_margin_m"] for r in casc) if casc else math.nan
    holds = det <= CLAIM_DETECTED_STEPS_MAX and all(r.status == "ok" for r in casc)
    extra = f"Without the filter the flights were detected on {det_off} steps in total: " + (
        "the plan (with its margin) alone already kept every controller out of coverage on these layouts, "
        "so the filter was never the deciding factor here."
        if det_off <= CLAIM_DETECTED_STEPS_MAX
        else "the filter is what kept them undetected."
    )
    return Claim(
        "strict radar-evasion compliance (abstract)",
        "detected steps of the cascade's flights through the CBF",
        float(det),
        float(CLAIM_DETECTED_STEPS_MAX),
        "holds" if holds else "does not hold",
        f"{len(casc)} flights of the cascade through the CBF: {det} detected steps, smallest radar margin "
        f"{m_text(margin)} m; all {len(all_on)} filtered flights: {det_on} detected steps. {extra}",
    )


def accurate_tracking(run: PaperRun) -> Claim | None:
    """The tracking law's error, and where the CBF's deliberate deviations dominate the mission's."""
    t_nom = rmses(run.select(controller=CASCADE, cbf=False, condition="nominal"))
    t_dis = rmses(run.select(controller=CASCADE, cbf=False, condition="disturbed"))
    on_nom = run.select(cbf=True, condition="nominal")
    on_dis = run.select(cbf=True, condition="disturbed")
    if not (t_nom and t_dis and on_dis):
        return None
    dominated, ratios = [], []
    for lr in run.layouts:
        name = lr.layout.name
        rm_on = rmses(run.select(layout=name, controller=CASCADE, cbf=True, condition="disturbed"))
        rm_off = rmses(run.select(layout=name, controller=CASCADE, cbf=False, condition="disturbed"))
        if rm_on and rm_off:
            ratios.append(ratio(float(np.mean(rm_on)), float(np.mean(rm_off))))
            if np.mean(rm_on) > CBF_DOMINATES_RATIO * np.mean(rm_off):
                dominated.append(name)
    verdict = (
        f"holds for the tracking law; on {', '.join(dominated)} the CBF's deviations dominate the "
        "mission's error under disturbance"
        if dominated
        else "holds"
    )
    return Claim(
        "accurate tracking (abstract, conclusion)",
        "largest ratio over the layouts of the cascade's mean RMSE through the CBF to its tracking law's, "
        "disturbed",
        _finite(max, ratios),
        CBF_DOMINATES_RATIO,
        verdict,
        f"the cascade's tracking law alone (CBF off): RMSE {span_text(t_nom)} nominal, {span_text(t_dis)} "
        f"disturbed. Through the CBF, every controller: {span_text(rmses(on_nom))} nominal "
        f"({cbf_context(on_nom)}), {span_text(rmses(on_dis))} disturbed ({cbf_context(on_dis)}).",
    )


def advantage(run: PaperRun, condition: str) -> Claim | None:
    """The RMSE ratios of PID and LQR over the cascade, tracking law alone, on every layout."""
    lay = [lr.layout.name for lr in run.layouts]
    parts, ok_all, worse = [], True, False
    every: list[float] = []
    for name in lay:
        r_off = layout_ratios(run, name, condition, False)
        r_on = layout_ratios(run, name, condition, True)
        if not r_off:
            continue
        parts.append(
            f"{name}: PID/cascade {r_off.get('pid', math.nan):.2f}, LQR/cascade "
            f"{r_off.get('lqr', math.nan):.2f} (through the CBF {r_on.get('pid', math.nan):.2f}, "
            f"{r_on.get('lqr', math.nan):.2f})"
        )
        ok_all &= all(v > CLAIM_ADVANTAGE_RATIO_MIN for v in r_off.values())
        worse |= any(v < CLAIM_PARITY_RATIO for v in r_off.values())
        every += r_off.values()
    if not parts:
        return None
    absolute = {c: rmses(run.select(controller=c, cbf=False, condition=condition)) for c in CONTROLLERS}
    largest = max(max(v) for v in absolute.values() if v)
    losing = [
        name
        for name in lay
        if any(v < CLAIM_PARITY_RATIO for v in layout_ratios(run, name, condition, False).values())
    ]
    if ok_all:
        verdict = "holds"
    elif worse and len(losing) == len(lay):
        verdict = "does not hold"
    elif worse:
        verdict = f"does not hold on {', '.join(losing)}"
    else:
        verdict = "weak"
    if ok_all and largest < MILLIMETRE_LEVEL_M:
        verdict = "holds, at the millimetre level"
    values = ", ".join(f"{c} {span_text(v)}" for c, v in absolute.items() if v)
    return Claim(
        f"clear advantages over PID and LQR (abstract), {condition}",
        "smallest PID/cascade or LQR/cascade RMSE ratio over the layouts, tracking law alone",
        _finite(min, every),
        CLAIM_ADVANTAGE_RATIO_MIN,
        verdict,
        f"RMSE ratios of the tracking law alone (> 1: the cascade is better): {'; '.join(parts)}. RMSE, "
        f"CBF off: {values}.",
    )


def disturbance_rejection(run: PaperRun) -> Claim | None:
    """The sensitivity rows: PID/cascade ratio per disturbance, tracking law alone."""
    if not run.sensitivity:
        return None
    parts, better, qs = [], 0, []
    for n in sensitivity_names(run):
        rm = sensitivity_rmse(run, n)
        if CASCADE not in rm:
            continue
        q = ratio(rm.get("pid", math.nan), rm[CASCADE])
        better += q > CLAIM_DISTURBED_RATIO_MIN
        qs.append(q)
        pid = cm_text(rm.get("pid", math.nan))
        parts.append(f"{n}: cascade {cm_text(rm[CASCADE])}, PID {pid} ({q:.2f}x)")
    verdict = "holds" if better == len(parts) else ("partly" if better else "does not hold")
    return Claim(
        "robust, disturbance-rejected tracking (IT-ASMC, conclusion)",
        "smallest PID/cascade RMSE ratio over the disturbances applied alone",
        _finite(min, qs),
        CLAIM_DISTURBED_RATIO_MIN,
        verdict,
        f"{SENSITIVITY_LAYOUT}, CBF off, each disturbance alone (PID/cascade RMSE ratio): "
        f"{'; '.join(parts)}.",
    )


def terrain_occlusion(run: PaperRun) -> Claim | None:
    """Filtered flights inside a coverage sphere while terrain hid them, undetected (None: no such flight)."""
    shadow = [r for r in run.select(cbf=True) if r.in_masked_coverage_s > CLAIM_MASKED_TIME_MIN_S]
    if not shadow:
        return None
    best = max(shadow, key=lambda r: r.in_masked_coverage_s)
    return Claim(
        "validated with terrain occlusions (abstract)",
        "longest time a filtered flight spent inside a coverage sphere hidden by terrain, s",
        best.in_masked_coverage_s,
        CLAIM_MASKED_TIME_MIN_S,
        "holds",
        f"{len(shadow)} filtered flights spent time inside a radar's coverage sphere hidden by terrain, "
        f"up to {best.in_masked_coverage_s:.1f} s ({best.layout}, {best.controller}, {best.condition}), "
        "undetected: the plan and the CBF use terrain shadows.",
    )


def real_time(run: PaperRun) -> Claim | None:
    """The cascade's worst p99 step time (Python, through the CBF) against its inner period."""
    cas = summarise(run.select(controller=CASCADE, cbf=True))
    if cas is None:
        return None
    verdict = (
        "holds on this machine" if cas.step_p99 < CLAIM_STEP_P99_MAX_US else "does not hold on this machine"
    )
    cheaper = []
    for name in CONTROLLERS[1:]:
        b = summarise(run.select(controller=name, cbf=True))
        if b is not None and b.step_median > 0:
            cheaper.append(f"{name} {b.step_median:.0f} us ({cas.step_median / b.step_median:.1f}x cheaper)")
    return Claim(
        "a foundation for real-time implementation (conclusion)",
        "worst p99 step time of the cascade through the CBF, us",
        cas.step_p99,
        CLAIM_STEP_P99_MAX_US,
        verdict,
        f"cascade step (Python, through the CBF): median {cas.step_median:.0f} us, worst p99 "
        f"{cas.step_p99:.0f} us against its {CLAIM_STEP_P99_MAX_US / 1e3:g} ms period; medians of "
        f"{', '.join(cheaper)}.",
    )


def _finite(pick: Callable[[list[float]], float], values: Sequence[float]) -> float:
    """``pick`` (min or max) of the finite values; nan when there is none."""
    finite = [float(v) for v in values if math.isfinite(v)]
    return pick(finite) if finite else math.nan


def tuned_verdicts(tuned: TunedRun) -> list[tuple[str, str, str]]:
    """``(baseline, verdict, sentence)`` per tuned baseline against the tuned cascade (held-out, disturbed).

    ``"baseline wins"`` when the baseline's 95 % interval of the mean RMSE lies wholly below the
    cascade's, ``"cascade wins"`` when wholly above, else ``"tie"`` (the intervals overlap).
    """
    from radarfly.experiments.tuned import summaries

    summ = {(s.controller, s.variant): s for s in summaries(tuned)}
    casc = summ.get((CASCADE, "tuned"))
    out: list[tuple[str, str, str]] = []
    if casc is None:
        return out
    for name in CONTROLLERS:
        b = summ.get((name, "tuned"))
        if name == CASCADE or b is None:
            continue
        if b.rmse.hi < casc.rmse.lo:
            verdict = "baseline wins"
        elif b.rmse.lo > casc.rmse.hi:
            verdict = "cascade wins"
        else:
            verdict = "tie"
        text = {
            "baseline wins": f"the tuned {name} beats the tuned cascade",
            "cascade wins": f"the tuned cascade beats the tuned {name}",
            "tie": f"the tuned {name} and the tuned cascade are not separated (intervals overlap)",
        }[verdict]
        out.append(
            (
                name,
                verdict,
                f"{text}: held-out mean RMSE {cm_text(b.rmse.mean)} [{cm_text(b.rmse.lo)}, "
                f"{cm_text(b.rmse.hi)}] against {cm_text(casc.rmse.mean)} [{cm_text(casc.rmse.lo)}, "
                f"{cm_text(casc.rmse.hi)}] ({tuned.seeds} seeds, 95 % bootstrap intervals)",
            )
        )
    return out


def tuned_advantage(run: PaperRun) -> Claim | None:
    """The claim of clear advantages over PID and LQR once every controller is tuned under the same limits."""
    tuned = run.tuned
    if tuned is None:
        return None
    verdicts = tuned_verdicts(tuned)
    if not verdicts:
        return None
    from radarfly.experiments.tuned import summaries

    summ = {(s.controller, s.variant): s for s in summaries(tuned)}
    casc = summ[(CASCADE, "tuned")].rmse.mean
    ratios = [summ[(name, "tuned")].rmse.mean / casc for name, _, _ in verdicts if casc > 0]
    worst = _finite(min, ratios)
    winners = [name for name, v, _ in verdicts if v == "baseline wins"]
    if winners:
        verdict = f"does not hold: the tuned {' and '.join(winners)} win{'s' if len(winners) == 1 else ''}"
    elif all(v == "cascade wins" for _, v, _ in verdicts):
        verdict = (
            "holds"
            if worst > CLAIM_ADVANTAGE_RATIO_MIN
            else "partly (the cascade wins, by less than the threshold)"
        )
    else:
        verdict = "does not hold: no separation from every tuned baseline"
    return Claim(
        "clear advantages over PID and LQR, every controller tuned (radarfly tune, same limits), held-out",
        "smallest tuned-baseline / tuned-cascade mean RMSE ratio",
        worst,
        CLAIM_ADVANTAGE_RATIO_MIN,
        verdict,
        "; ".join(text for _, _, text in verdicts) + ".",
    )


#: The checks, in the order of the claims table.
CHECKS: tuple[Callable[[PaperRun], Claim | None], ...] = (
    radar_evasion,
    accurate_tracking,
    *(partial(advantage, condition=c) for c in CONDITIONS),
    disturbance_rejection,
    terrain_occlusion,
    real_time,
    tuned_advantage,
)


def check_claims(run: PaperRun) -> list[Claim]:
    """Every claim that the run's records can check, in the order of the claims table."""
    return [c for c in (check(run) for check in CHECKS) if c is not None]


__all__ = [
    "ALIKE_RMSE_RATIO_MAX",
    "CBF_DOMINATES_RATIO",
    "CEILING_SHARE_MIN",
    "CHECKS",
    "CLAIM_ADVANTAGE_RATIO_MIN",
    "CLAIM_DETECTED_STEPS_MAX",
    "CLAIM_DISTURBED_RATIO_MIN",
    "CLAIM_MASKED_TIME_MIN_S",
    "CLAIM_PARITY_RATIO",
    "CLAIM_STEP_P99_MAX_US",
    "MILLIMETRE_LEVEL_M",
    "VERTICAL_SHARE_MIN",
    "Claim",
    "accurate_tracking",
    "advantage",
    "check_claims",
    "disturbance_rejection",
    "radar_evasion",
    "real_time",
    "terrain_occlusion",
    "tuned_advantage",
    "tuned_verdicts",
]
