"""Number formatting of the experiment's text.

Shared by the claims' evidence (:mod:`radarfly.experiments.claims`) and the results document
(:mod:`radarfly.report.results_md`).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

from radarfly.experiments.definitions import NEAR_M
from radarfly.experiments.records import FlightRecord
from radarfly.experiments.summary import cbf_active_time, near_share
from radarfly.sim.metrics import UNBOUNDED_M

#: Values closer than this (relative) print as one RMSE instead of a range.
SAME_RMSE_REL = 0.05
#: Ratios closer than this (relative) print as one ratio instead of a range.
SAME_RATIO_REL = 0.02
#: Below this a length prints in centimetres, m.
CM_BELOW_M = 0.995


def m_text(v: float, digits: int = 3) -> str:
    """A length in metres (``-`` for nan, ``none in sight`` for an unbounded margin)."""
    if not math.isfinite(v):
        return "-"
    if v >= UNBOUNDED_M:
        return "none in sight"
    return f"{v:.{digits}g}"


def cm_text(v: float) -> str:
    """A length with its unit: centimetres below :data:`CM_BELOW_M`, metres above."""
    return f"{100.0 * v:.2f} cm" if v < CM_BELOW_M else f"{v:.2f} m"


def span_x_text(values: Sequence[float]) -> str:
    """The range of some ratios, ``1.23x`` or ``1.10-1.50x``."""
    lo, hi = min(values), max(values)
    return f"{lo:.2f}x" if math.isclose(lo, hi, rel_tol=SAME_RATIO_REL) else f"{lo:.2f}-{hi:.2f}x"


def span_text(values: Sequence[float]) -> str:
    """The range of some lengths, ``1.20 cm`` or ``1.20 cm to 3.40 cm``."""
    lo, hi = min(values), max(values)
    return cm_text(lo) if math.isclose(lo, hi, rel_tol=SAME_RMSE_REL) else f"{cm_text(lo)} to {cm_text(hi)}"


def ratio_text(pairs: Sequence[tuple[str, float]]) -> str:
    """``name 1.23x, name 0.98x``."""
    return ", ".join(f"{n} {q:.2f}x" for n, q in pairs)


def rmse_text(spans: dict[str, list[float]]) -> str:
    """``controller <range>, ...`` of each controller's RMSEs."""
    return ", ".join(f"{c} {span_text(v)}" for c, v in spans.items() if v)


def ci_text(iv: Any, scale: float = 1.0, digits: int = 3) -> str:
    """``mean [lo, hi]`` of a bootstrap interval (``stats.Interval``) times ``scale``; ``-`` if empty."""
    if iv is None or getattr(iv, "n", 1) == 0 or not math.isfinite(iv.mean):
        return "-"
    return f"{iv.mean * scale:.{digits}g} [{iv.lo * scale:.{digits}g}, {iv.hi * scale:.{digits}g}]"


def cbf_context(records: Sequence[FlightRecord]) -> str:
    """Where the CBF acted in these flights: its active share and what it was near (step-weighted)."""
    total_t = sum(r.metrics["flight_time_s"] for r in records)
    act_t = sum(cbf_active_time(r) for r in records)
    if act_t <= 0.0:
        return "the filter never acted"
    words = {
        "ceiling": "of the world's ceiling",
        "radar": "of a radar's margin",
        "terrain": "of the clearance",
    }
    where = ", ".join(
        f"{100 * near_share(records, k):.0f} % within {NEAR_M:g} m {w}" for k, w in words.items()
    )
    return f"the filter acted on {100 * act_t / total_t:.1f} % of the time; of that, {where}"


__all__ = [
    "CM_BELOW_M",
    "SAME_RATIO_REL",
    "SAME_RMSE_REL",
    "cbf_context",
    "ci_text",
    "cm_text",
    "m_text",
    "ratio_text",
    "rmse_text",
    "span_text",
    "span_x_text",
]
