"""The exposure field flown (issue 13 item 6, issue 16): the bundled exposure / risk scenarios load and plan
lower exposure / risk than ridge's length plan; the experiment's quick run, its section and its figure."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import radarfly as rf
from radarfly.experiments.exposure import QUICK_WEIGHTS, run_exposure
from radarfly.planning.risk import RiskCost, continuous_look_period
from radarfly.planning.validity import ValidityChecker
from radarfly.report.exposure_figures import exposure_lines, write_exposure_figures
from radarfly.world import World

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def ridge_length() -> tuple[rf.Scenario, World, np.ndarray]:
    scn = rf.load_scenario(ROOT / "scenarios" / "ridge.toml")
    world = World.from_scenario(scn)
    world.prepare_tables(extra=20.0)  # the tables outside the plans' budgets
    return scn, world, rf.plan(scn, seed=0, time_budget_s=1.0, world=world).waypoints


def test_bundled_exposure_scenario_plans_less_exposure(ridge_length) -> None:
    scn0, world, length_plan = ridge_length
    scn = rf.load_scenario(ROOT / "scenarios" / "ridge_exposure.toml")
    assert scn.planner.cost == "exposure" and scn.planner.exposure_weight == 1.0
    assert scn.radars == scn0.radars and scn.mission == scn0.mission  # the same mission as ridge
    plan = rf.plan(scn, seed=0, time_budget_s=1.0, world=world)
    checker = ValidityChecker(world, clearance=10.0, margin=10.0)
    assert checker.path_valid(plan.waypoints, resolution=1.0)
    assert checker.path_exposure(plan.waypoints) < 0.8 * checker.path_exposure(length_plan)


def test_bundled_risk_scenario_plans_less_risk(ridge_length) -> None:
    _, _, length_plan = ridge_length
    scn = rf.load_scenario(ROOT / "scenarios" / "ridge_risk.toml")
    assert scn.planner.cost == "risk" and all(r.scan_period == 10.0 for r in scn.radars)
    world = World.from_scenario(scn)
    world.prepare_tables(extra=20.0)
    plan = rf.plan(scn, seed=0, time_budget_s=1.5, world=world)
    checker = ValidityChecker(world, clearance=10.0, margin=10.0)
    assert checker.path_valid(plan.waypoints, resolution=1.0)
    risk = RiskCost(checker, float(scn.trajectory.v_max), continuous_look_period(scn))
    # -log P(unseen): the length plan is all but certainly seen (> 4 nats), the risk plan far less
    assert risk.path(length_plan) > 4.0 and risk.path(plan.waypoints) < 0.5 * risk.path(length_plan)


def test_quick_experiment_section_and_figure(tmp_path: Path) -> None:
    records = run_exposure(ROOT / "scenarios", quick=True)
    assert [(r.layout, r.weight) for r in records] == [("ridge", w) for w in QUICK_WEIGHTS]
    length, exposed = records
    assert length.cost == "length" and exposed.cost == "exposure"
    assert exposed.plan_exposure_m < length.plan_exposure_m and exposed.length_m > length.length_m
    for r in records:
        assert r.status == "ok" and r.detected_steps == 0
        assert r.flight_time_s == pytest.approx(8.0, abs=0.02)
        # looks every 10 s instead of every control step: fewer looks, never more likely seen
        assert 0.0 <= r.detection_probability_scan <= r.detection_probability <= 1.0
    run = type("Run", (), {"exposure": records})()
    figures = write_exposure_figures(run, tmp_path)
    assert figures["exposure_tradeoff"].stat().st_size > 10_000
    lines = exposure_lines(run, figures, tmp_path)
    rows = [ln for ln in lines if ln.startswith("| ridge |")]
    assert len(rows) == 2 and "| length | 0 |" in rows[0] and "| exposure | 1 |" in rows[1]
    assert lines[-1].endswith("(paper_exposure_tradeoff.png)")
