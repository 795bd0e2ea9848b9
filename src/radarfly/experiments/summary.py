"""Aggregation of the experiment's records: per-group summaries and the RMSE ratios the claims compare."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from radarfly.experiments.definitions import CASCADE, CONTROLLERS
from radarfly.experiments.records import FlightRecord, PaperRun


@dataclass
class Summary:
    """One controller x CBF setting x condition on a layout, aggregated over seeds."""

    n: int
    rmse: float
    rmse_sd: float
    max_err: float
    detected: int
    margin: float
    clearance: float
    exposure: float
    effort: float
    step_median: float
    step_p99: float
    cbf_fraction: float
    slack_steps: int
    qp_infeasible: int
    reached: int
    failed: int
    masked_s: float
    statuses: list[str] = field(default_factory=list)


def slack_steps(r: FlightRecord) -> int:
    """Steps of the flight on which the CBF needed its slack."""
    if "cbf_slack_steps" in r.metrics:
        return int(r.metrics["cbf_slack_steps"])
    return int(np.count_nonzero(r.log.cbf_slack > 0)) if r.log is not None else 0


def summarise(records: Sequence[FlightRecord]) -> Summary | None:
    """Aggregate records (means of RMSE/exposure/effort, worst of max error/margin, sums of counts)."""
    if not records:
        return None
    m = [r.metrics for r in records]
    rmse = np.array([x["rmse_pos_m"] for x in m])
    slack = sum(slack_steps(r) for r in records)
    return Summary(
        n=len(records),
        rmse=float(rmse.mean()),
        rmse_sd=float(rmse.std(ddof=1)) if len(rmse) > 1 else 0.0,
        max_err=float(max(x["max_err_pos_m"] for x in m)),
        detected=int(sum(x["detected_steps"] for x in m)),
        margin=float(min(x["min_radar_margin_m"] for x in m)),
        clearance=float(min(x["min_terrain_clearance_m"] for x in m)),
        exposure=float(np.mean([x["exposure_integral"] for x in m])),
        effort=float(np.mean([x["control_effort"] for x in m])),
        step_median=float(np.median([x["step_time_median_us"] for x in m])),
        step_p99=float(max(x["step_time_p99_us"] for x in m)),
        cbf_fraction=float(np.mean([x["cbf_active_fraction"] for x in m])),
        slack_steps=slack,
        qp_infeasible=int(sum(x["qp_infeasible_steps"] for x in m)),
        reached=int(sum(bool(x["reached_goal"]) for x in m)),
        failed=int(sum(r.status != "ok" for r in records)),
        masked_s=float(np.mean([r.in_masked_coverage_s for r in records])),
        statuses=sorted({r.status for r in records if r.status != "ok"}),
    )


def ratio(a: float, b: float) -> float:
    """Return ``a / b`` (nan when ``b`` is 0)."""
    return a / b if b > 0 else math.nan


def rmses(records: Sequence[FlightRecord]) -> list[float]:
    """Position RMSE of each record, m."""
    return [float(r.metrics["rmse_pos_m"]) for r in records]


def layout_ratios(run: PaperRun, layout: str, condition: str, cbf: bool) -> dict[str, float]:
    """Mean RMSE of each other controller over the cascade's, on one layout and condition.

    Above 1 the cascade is better; empty when the cascade was not flown there.
    """
    s = {
        c: summarise(run.select(layout=layout, condition=condition, controller=c, cbf=cbf))
        for c in CONTROLLERS
    }
    base = s[CASCADE]
    if base is None:
        return {}
    return {c: ratio(v.rmse, base.rmse) for c, v in s.items() if v is not None and c != CASCADE}


def sensitivity_rmse(run: PaperRun, condition: str) -> dict[str, float]:
    """RMSE of each controller in the sensitivity row ``condition``, m."""
    return {r.controller: r.metrics["rmse_pos_m"] for r in run.sensitivity if r.condition == condition}


def sensitivity_names(run: PaperRun) -> list[str]:
    """The sensitivity rows flown, in order."""
    return list(dict.fromkeys(r.condition for r in run.sensitivity))


def vertical_share(axes: tuple[float, float, float]) -> float:
    """Share of the squared position error that is vertical."""
    return axes[2] ** 2 / max(sum(a * a for a in axes), 1e-18)


def cbf_active_time(r: FlightRecord) -> float:
    """Seconds of the flight the CBF was active."""
    return float(r.metrics["cbf_active_fraction"] * r.metrics["flight_time_s"])


def near_share(records: Sequence[FlightRecord], key: str) -> float:
    """Of the time the CBF was active in these flights, the share near ``key`` (a :attr:`cbf_near` key)."""
    weights = [cbf_active_time(r) for r in records]
    total = sum(weights)
    if total <= 0.0:
        return 0.0
    return sum(w * r.cbf_near.get(key, 0.0) for w, r in zip(weights, records, strict=True)) / total


__all__ = [
    "Summary",
    "cbf_active_time",
    "layout_ratios",
    "near_share",
    "ratio",
    "rmses",
    "sensitivity_names",
    "sensitivity_rmse",
    "slack_steps",
    "summarise",
    "vertical_share",
]
