"""Work budgets: the same scenario, seed and max_samples give the same plan and flight, bit for bit, under
any load and with any number of workers; an anytime plan replays from its sample count; a ceiling fails."""

from __future__ import annotations

import hashlib
import time
from pathlib import Path
from typing import Any

import numpy as np
import pytest

import radarfly as rf
from radarfly.campaign import CampaignSpec, run_campaign
from radarfly.planning.budget import Budget, BudgetCeilingError, resolve_budget
from radarfly.world import World

from .burner import cpu_burner

ROOT = Path(__file__).resolve().parents[1]
RIDGE = ROOT / "scenarios" / "ridge.toml"


def digest(a: np.ndarray) -> str:
    return hashlib.sha256(np.ascontiguousarray(a, dtype=float).tobytes()).hexdigest()


def test_the_scenario_budget_is_work_unless_a_time_is_asked_for() -> None:
    scn = rf.load_scenario(RIDGE)
    assert scn.planner.max_samples == 600
    assert resolve_budget(scn.planner) == Budget(samples=600)
    assert resolve_budget(scn.planner, 0.5) == Budget(seconds=0.5)  # a call's time budget: anytime
    assert resolve_budget(scn.planner, 0.5, 100) == Budget(samples=100)  # a call's max_samples wins
    with pytest.raises(ValueError, match="max_samples"):
        Budget(samples=-1)


def test_a_work_budget_draws_exactly_its_samples_and_says_so() -> None:
    scn = rf.load_scenario(RIDGE)
    world = World.from_scenario(scn)
    p = rf.plan(scn, seed=3, world=world, max_samples=100)  # not a multiple of the batch of 24
    assert p.iterations == p.info["samples"] == 100
    assert p.info["budget"] == "work" and p.info["clock_cuts"] == []


def test_work_budget_plans_are_bit_identical_quiet_loaded_and_on_a_new_world() -> None:
    scn = rf.load_scenario(RIDGE).with_updates(planner={"max_samples": 300})
    world = World.from_scenario(scn)
    quiet = rf.plan(scn, seed=5, world=world)
    with cpu_burner():
        loaded = rf.plan(scn, seed=5, world=world)
    fresh = rf.plan(scn, seed=5)  # another world object: nothing carried over from the first
    assert digest(quiet.waypoints) == digest(loaded.waypoints) == digest(fresh.waypoints)
    assert digest(quiet.raw_waypoints) == digest(loaded.raw_waypoints)
    assert len(quiet.tree) == len(loaded.tree) and quiet.cost == loaded.cost
    # the spline is a fixed amount of work too: the same time law, sample for sample
    ts = np.linspace(0.0, quiet.trajectory(scn, world).duration, 400)
    a = quiet.trajectory(scn, world).sample_many(ts)
    b = loaded.trajectory(scn, world).sample_many(ts)
    assert all(np.array_equal(x, y) for x, y in zip(a, b, strict=True))


def test_an_anytime_plan_replays_from_its_sample_count() -> None:
    scn = rf.load_scenario(RIDGE)
    world = World.from_scenario(scn)
    rf.plan(scn, seed=0, world=world, max_samples=24)  # the tables and the lattice in memory
    anytime = rf.plan(scn, seed=7, time_budget_s=1.5, world=world)
    # no phase but the sampling was cut by the clock (the polishes of ridge take tens of ms each)
    assert anytime.info["budget"] == "anytime" and anytime.info["clock_cuts"] == [], anytime.info
    replay = rf.plan(scn, seed=7, world=world, max_samples=anytime.info["samples"])
    assert np.array_equal(replay.waypoints, anytime.waypoints)
    assert np.array_equal(replay.raw_waypoints, anytime.raw_waypoints)
    assert replay.iterations == anytime.iterations


def test_a_work_budget_past_its_ceiling_fails_instead_of_returning_less() -> None:
    scn = rf.load_scenario(RIDGE).with_updates(planner={"max_samples": 2_000_000, "max_wall_s": 0.3})
    world = World.from_scenario(scn)
    rf.plan(rf.load_scenario(RIDGE), seed=0, world=world, max_samples=24)  # tables built: the search meets it
    t0 = time.perf_counter()
    with pytest.raises(BudgetCeilingError) as err:
        rf.plan(scn, seed=0, world=world)
    assert time.perf_counter() - t0 < 5.0
    e = err.value
    assert e.max_samples == 2_000_000 and 0 <= e.samples < 2_000_000 and e.ceiling_s == 0.3
    assert "wall-clock ceiling of 0.3 s" in e.reason and isinstance(e, rf.PlanningError)


#: Small missions with threats (the replanner's work budget flies too), PID for speed.
TINY = CampaignSpec(
    size=150.0,
    radar_range=(25.0, 40.0),
    ceiling=60.0,
    hill_height=(5.0, 20.0),
    planner_iterations=300,
    threats=True,
    threat_range=(20.0, 30.0),
    aim_at_plan=False,
)
TIMING = {"step_time_median_us", "step_time_p99_us", "realtime_factor", "wall_time_s"}


def test_a_campaign_gives_the_same_rows_on_one_and_two_workers(tmp_path: Path) -> None:
    one = run_campaign(8, 21, tmp_path / "w1", workers=1, spec=TINY, controller="pid").to_pylist()
    two = run_campaign(8, 21, tmp_path / "w2", workers=2, spec=TINY, controller="pid").to_pylist()

    def physics(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
        return [
            {k: v for k, v in r.items() if k not in TIMING} for r in sorted(rows, key=lambda r: r["index"])
        ]

    assert [r["index"] for r in sorted(one, key=lambda r: r["index"])] == list(range(8))
    assert physics(one) == physics(two)
    assert all(r["status"] == "ok" for r in one), [r["reason"] for r in one]


def test_plan_is_the_takeoff_plan_fly_flies_and_all_threats_plans_every_radar() -> None:
    from radarfly.experiments.threats import threat_layouts
    from radarfly.pipeline import prepare_mission
    from radarfly.planning.picture import static_picture
    from radarfly.planning.validity import densify

    name, scn = threat_layouts(ROOT / "scenarios", quick=True)[0]  # a pop-up close ahead, at 9 s
    takeoff = rf.plan(scn)
    flown = prepare_mission(scn, scn.seed).plan
    assert digest(takeoff.waypoints) == digest(flown.waypoints)
    every = rf.plan(scn, all_threats=True)
    static = rf.plan(static_picture(scn))
    assert digest(every.waypoints) == digest(static.waypoints)
    # the pop-up is unknown at take-off: the take-off plan is the straight line through its coverage;
    # every radar on and still: the plan goes round it
    on_world = World.from_scenario(static_picture(scn))
    assert len(takeoff.waypoints) == 2 and on_world.detected(densify(takeoff.waypoints, 1.0)).any()
    assert not on_world.detected(densify(every.waypoints, 1.0)).any() and every.length > takeoff.length
