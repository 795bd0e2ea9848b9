"""Short identities of a plan for reports: its budget as text and a hash of its waypoints.

Two runs that planned the same show the same hash; with a work budget (``planner.max_samples``) that is
every run, on any machine (docs/guide/reproducibility.md).
"""

from __future__ import annotations

import hashlib
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike

if TYPE_CHECKING:
    from radarfly.planning import Plan


def plan_hash(waypoints: ArrayLike) -> str:
    """The first 12 hex digits of the SHA-256 of the waypoints' float64 bytes (C order)."""
    data = np.ascontiguousarray(np.asarray(waypoints, dtype=np.float64)).tobytes()
    return hashlib.sha256(data).hexdigest()[:12]


def budget_text(plan: Plan) -> str:
    """``"600 samples"`` (a work budget) or ``"1 s (anytime)"``, from ``plan.info``."""
    info = plan.info or {}
    if info.get("budget") == "work":
        return f"{info.get('samples', plan.iterations)} samples"
    seconds = info.get("budget_s")
    return f"{seconds:g} s (anytime)" if seconds is not None else "-"


__all__ = ["budget_text", "plan_hash"]
