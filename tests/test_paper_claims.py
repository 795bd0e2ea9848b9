"""The paper's claims as data (radarfly.experiments.claims): each verdict against its named threshold, on
synthetic records whose ratios are known in closed form (no flight)."""

from __future__ import annotations

import math
from typing import Any

import pytest

from radarfly.experiments import claims as cl
from radarfly.experiments.definitions import CASCADE, Layout
from radarfly.experiments.records import FlightRecord, LayoutRun, PaperRun
from radarfly.report.results_md import claims_table

LAYS = ("ridge", "shadow")


def rec(
    layout: str,
    controller: str,
    *,
    condition: str = "nominal",
    cbf: bool = False,
    rmse: float = 0.02,
    detected: int = 0,
    p99: float = 5000.0,
    masked: float = 0.0,
    status: str = "ok",
) -> FlightRecord:
    metrics: dict[str, Any] = {
        "rmse_pos_m": rmse,
        "max_err_pos_m": 3 * rmse,
        "detected_steps": detected,
        "min_radar_margin_m": 40.0,
        "min_terrain_clearance_m": 20.0,
        "exposure_integral": 0.0,
        "control_effort": 10.0,
        "step_time_median_us": p99 / 2,
        "step_time_p99_us": p99,
        "cbf_active_fraction": 0.0,
        "flight_time_s": 10.0,
        "qp_infeasible_steps": 0,
        "reached_goal": True,
        "cbf_slack_steps": 0,
    }
    return FlightRecord(layout, condition, 0, controller, cbf, status, metrics, masked)


def run_of(records: list[FlightRecord], sensitivity: list[FlightRecord] | None = None) -> PaperRun:
    layouts = [LayoutRun(Layout(n, f"{n}.toml", n), None, None, None, None) for n in LAYS]
    return PaperRun(layouts, records, sensitivity or [], quick=True, seeds=1, duration_s=8.0)


def grid(rmse: dict[str, dict[str, float]], **kw: Any) -> list[FlightRecord]:
    """Records of every layout x controller x CBF setting, ``rmse[layout][controller]``."""
    return [
        rec(lay, c, cbf=cbf, rmse=v, **kw)
        for lay, per in rmse.items()
        for c, v in per.items()
        for cbf in (True, False)
    ]


def ratios(pid: dict[str, float], base: float = 0.02) -> dict[str, dict[str, float]]:
    """RMSE tables with PID/cascade = ``pid[layout]`` and LQR = PID."""
    return {lay: {CASCADE: base, "pid": q * base, "lqr": q * base} for lay, q in pid.items()}


def test_advantage_holds_just_above_its_threshold_and_is_weak_just_below() -> None:
    thr = cl.CLAIM_ADVANTAGE_RATIO_MIN
    above = cl.advantage(run_of(grid(ratios({"ridge": thr + 0.01, "shadow": thr + 0.2}))), "nominal")
    below = cl.advantage(run_of(grid(ratios({"ridge": thr - 0.01, "shadow": thr + 0.2}))), "nominal")
    assert above is not None and below is not None
    assert above.verdict == "holds" and below.verdict == "weak"
    assert above.threshold == below.threshold == thr
    assert above.value == pytest.approx(thr + 0.01, rel=1e-12)  # the smallest ratio over the layouts
    assert below.value == pytest.approx(thr - 0.01, rel=1e-12)
    assert "ridge: PID/cascade 1.51, LQR/cascade 1.51" in above.evidence


def test_advantage_fails_where_the_cascade_is_worse() -> None:
    one = cl.advantage(run_of(grid(ratios({"ridge": 0.8, "shadow": 2.0}))), "nominal")
    both = cl.advantage(run_of(grid(ratios({"ridge": 0.8, "shadow": 0.9}))), "nominal")
    assert one is not None and both is not None
    assert one.verdict == "does not hold on ridge" and both.verdict == "does not hold"
    assert both.value == pytest.approx(0.8, rel=1e-12)


def test_advantage_on_millimetre_errors_says_so() -> None:
    base = cl.MILLIMETRE_LEVEL_M / 10
    claim = cl.advantage(run_of(grid(ratios({"ridge": 2.0, "shadow": 2.0}, base=base))), "nominal")
    assert claim is not None and claim.verdict == "holds, at the millimetre level"


def test_the_verdict_reads_the_named_threshold(monkeypatch: pytest.MonkeyPatch) -> None:
    run = run_of(grid(ratios({"ridge": 2.0, "shadow": 2.0})))
    assert (c := cl.advantage(run, "nominal")) is not None and c.verdict == "holds"
    monkeypatch.setattr(cl, "CLAIM_ADVANTAGE_RATIO_MIN", 2.5)
    assert (c := cl.advantage(run, "nominal")) is not None and c.verdict == "weak" and c.threshold == 2.5


def test_radar_evasion_counts_the_cascades_filtered_flights_only() -> None:
    clean = grid(ratios({"ridge": 2.0, "shadow": 2.0}))
    assert cl.radar_evasion(run_of(clean)).verdict == "holds"
    off_detected = [*clean, rec("ridge", "pid", cbf=False, detected=7)]
    claim = cl.radar_evasion(run_of(off_detected))
    assert claim.verdict == "holds" and claim.value == 0.0
    assert "detected on 7 steps in total: the filter is what kept them undetected." in claim.evidence
    on_detected = [*clean, rec("ridge", CASCADE, cbf=True, detected=cl.CLAIM_DETECTED_STEPS_MAX + 1)]
    claim = cl.radar_evasion(run_of(on_detected))
    assert claim.verdict == "does not hold" and claim.value == cl.CLAIM_DETECTED_STEPS_MAX + 1
    failed = [*clean, rec("ridge", CASCADE, cbf=True, status="flyaway")]
    assert cl.radar_evasion(run_of(failed)).verdict == "does not hold"


def test_real_time_holds_under_the_inner_period_only() -> None:
    thr = cl.CLAIM_STEP_P99_MAX_US
    fast = cl.real_time(run_of(grid(ratios({"ridge": 2.0, "shadow": 2.0}), p99=thr - 1.0)))
    slow = cl.real_time(run_of(grid(ratios({"ridge": 2.0, "shadow": 2.0}), p99=thr)))
    assert fast is not None and slow is not None
    assert fast.verdict == "holds on this machine" and slow.verdict == "does not hold on this machine"
    assert slow.value == thr and "against its 10 ms period" in slow.evidence


def sens(q: dict[str, float]) -> list[FlightRecord]:
    out = []
    for name, ratio in q.items():
        out += [
            rec("ridge", CASCADE, condition=name, rmse=0.01),
            rec("ridge", "pid", condition=name, rmse=0.01 * ratio),
        ]
    return out


@pytest.mark.parametrize(
    ("q", "verdict"),
    [
        ({"wind": 2.0, "mass": 1.2}, "holds"),
        ({"wind": 2.0, "mass": 0.9}, "partly"),
        ({"wind": 0.5, "mass": 1.0}, "does not hold"),  # equal to the threshold is not better
    ],
)
def test_disturbance_rejection_per_disturbance(q: dict[str, float], verdict: str) -> None:
    claim = cl.disturbance_rejection(run_of([], sens(q)))
    assert claim is not None and claim.verdict == verdict
    assert claim.value == pytest.approx(min(q.values()), rel=1e-12)
    assert claim.threshold == cl.CLAIM_DISTURBED_RATIO_MIN


def test_terrain_occlusion_appears_only_when_a_filtered_flight_was_masked() -> None:
    base = grid(ratios({"ridge": 2.0, "shadow": 2.0}))
    assert cl.terrain_occlusion(run_of(base)) is None
    masked = [*base, rec("shadow", "lqr", cbf=False, masked=30.0)]  # CBF off: does not count
    assert cl.terrain_occlusion(run_of(masked)) is None
    masked.append(rec("shadow", "pid", cbf=True, masked=12.5, condition="disturbed"))
    claim = cl.terrain_occlusion(run_of(masked))
    assert claim is not None and claim.verdict == "holds" and claim.value == 12.5
    assert "up to 12.5 s (shadow, pid, disturbed)" in claim.evidence


def test_accurate_tracking_names_the_layouts_where_the_filter_dominates() -> None:
    f = cl.CBF_DOMINATES_RATIO
    records = grid(ratios({"ridge": 2.0, "shadow": 2.0}))
    for lay, on in (("ridge", 0.02 * (f + 0.5)), ("shadow", 0.02 * (f - 0.5))):
        records += [
            rec(lay, CASCADE, condition="disturbed", cbf=True, rmse=on),
            rec(lay, CASCADE, condition="disturbed", cbf=False, rmse=0.02),
        ]
    claim = cl.accurate_tracking(run_of(records))
    assert claim is not None
    assert claim.verdict.startswith("holds for the tracking law; on ridge the CBF's deviations dominate")
    assert claim.value == pytest.approx(f + 0.5, rel=1e-12) and claim.threshold == f


def test_check_claims_orders_the_table_and_the_table_shows_each_verdict() -> None:
    records = grid(ratios({"ridge": 2.0, "shadow": 2.0}))
    records += grid(ratios({"ridge": 1.2, "shadow": 1.2}), condition="disturbed")
    claims = cl.check_claims(run_of(records, sens({"wind": 2.0})))
    names = [c.statement.split(" (")[0] for c in claims]
    assert names == [
        "strict radar-evasion compliance",
        "accurate tracking",
        "clear advantages over PID and LQR",
        "clear advantages over PID and LQR",
        "robust, disturbance-rejected tracking",
        "a foundation for real-time implementation",
    ]
    assert [c.verdict for c in claims[2:4]] == ["holds", "weak"]
    table = claims_table(claims)
    assert table[:2] == ["| the paper says | verdict | measured |", "|---|---|---|"]
    for line, c in zip(table[2:], claims, strict=True):
        assert line == f"| {c.statement} | **{c.verdict}** | {c.evidence} |"
    assert all(math.isfinite(c.value) for c in claims)
