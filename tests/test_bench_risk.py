"""benchmarks/risk.py's bookkeeping: the front, the search's ratios, merging worlds, the held count."""

from __future__ import annotations

import importlib.util
import json
import math
import sys
from pathlib import Path
from types import ModuleType
from typing import Any

import pytest

ROOT = Path(__file__).resolve().parents[1]


def _module(name: str) -> ModuleType:
    spec = importlib.util.spec_from_file_location(f"bench_{name}", ROOT / "benchmarks" / f"{name}.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.path.insert(0, str(ROOT / "benchmarks"))
    try:
        spec.loader.exec_module(module)
    finally:
        sys.path.remove(str(ROOT / "benchmarks"))
    return module


risk = _module("risk")


def _plan(limit: float, flown: list[float], length: float = 1000.0) -> dict[str, Any]:
    search = [{"share": 0.4, "samples": 40, "planning_time_s": 1.0} for _ in range(5)]
    search.append({"share": 1.0, "samples": 100, "planning_time_s": 2.0})
    return {
        "limit": limit, "infeasible": False, "time_s": 8.0, "length": length, "p_seen": 0.9 * limit,
        "weight": 1.0, "plans": 6, "search": search, "sweep_best": length, "time_ratio": 4.0, "gap": 0.0,
        "front_gap": 0.0, "flown": flown, "fly_s": 10.0,
        "held": sum(1 for f in flown if f <= limit + risk.FLOWN_TOLERANCE),
    }  # fmt: skip


def _block(plans: list[dict[str, Any]], tag: str) -> dict[str, Any]:
    sweep = [{"weight": 0.0, "length": 900.0, "p_seen": 1.0, "time_s": 1.0}]
    return {"setup_s": 0.0, "budget_samples": 100, "sweep": sweep, "plans": plans, "run": {"command": tag}}


def test_the_front_keeps_exactly_the_points_nothing_beats() -> None:
    pts = [
        {"weight": 0.0, "length": 10.0, "p_seen": 1.0},
        {"weight": 1.0, "length": 12.0, "p_seen": 0.5},
        {"weight": 2.0, "length": 13.0, "p_seen": 0.6},  # longer and more seen than weight 1
        {"weight": 3.0, "length": 15.0, "p_seen": 0.1},
        {"weight": 4.0, "failed": 1.0},
    ]
    assert [p["weight"] for p in risk.front(pts)] == [3.0, 1.0, 0.0]
    assert risk.best_within(pts, 0.55) == 12.0
    assert math.isnan(risk.best_within(pts, 0.05))


def test_the_search_ratios_are_its_time_over_its_final_plan_and_its_samples_over_the_budget() -> None:
    final, work = risk.search_ratios(_plan(0.5, []), 100)
    assert final == pytest.approx(8.0 / 2.0)
    assert work == pytest.approx((5 * 40 + 100) / 100)
    no_final = {"time_s": 3.0, "search": [{"share": 0.4, "samples": 40, "planning_time_s": 1.0}]}
    assert math.isnan(risk.search_ratios(no_final, 100)[0])


def test_a_set_of_ten_with_two_flights_over_p_plus_tolerance_does_not_hold() -> None:
    ok = [0.45] * 9 + [0.52]  # 9 of 10 within 0.5 + 0.01
    bad = [0.45] * 8 + [0.52, 0.6]  # 8 of 10
    sec = risk.limit_section(
        {"ridge": _block([_plan(0.5, ok)], "a"), "theatre": _block([_plan(0.5, bad)], "b")}
    )
    assert sec["figures"]["flight_sets"] == 2
    assert sec["figures"]["flight_sets_held_9_of_10"] == 1
    assert sec["figures"]["worst_time_ratio_to_final_plan"] == pytest.approx(4.0)
    assert sec["figures"]["worst_samples_ratio"] == pytest.approx(3.0)


def test_merge_keeps_the_other_worlds_and_replaces_the_rerun_one(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    old = {
        "ridge": _block([_plan(0.5, [0.4] * 10)], "old ridge"),
        "theatre": _block([_plan(0.5, [0.4] * 10, length=1.0)], "old theatre"),
    }
    sec = risk.limit_section(old)
    (tmp_path / "risk.json").write_text(json.dumps({"sections": [sec]}))
    monkeypatch.setattr(risk, "RESULTS_DIR", tmp_path)
    new = {"theatre": _block([_plan(0.5, [0.4] * 10, length=2.0)], "new theatre")}
    merged = risk.merged_blocks(new)
    assert list(merged) == ["ridge", "theatre"]  # the order of SAMPLES
    assert merged["ridge"]["run"]["command"] == "old ridge"
    assert merged["theatre"]["run"]["command"] == "new theatre"
    assert merged["theatre"]["plans"][0]["length"] == 2.0
