"""The planner's time budget covers the set-up (issue 15), its failures say what happened, and the
estimates that refuse or warn are the stated counts times the stated per-unit costs."""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
import pytest
from rich.console import Console

import radarfly as rf
from radarfly import estimates as est
from radarfly.planning import api
from radarfly.planning.backends import polish_reserve
from radarfly.planning.budget import STRAIGHT_PIECE_SAMPLES, straight_line_valid
from radarfly.planning.problem import make_problem
from radarfly.planning.rrt_star import RRTStar, RRTStarOptions
from radarfly.planning.validity import ValidityChecker, sample_segments
from radarfly.world import World

RIDGE = Path(__file__).resolve().parents[1] / "scenarios" / "ridge.toml"


def test_the_polish_reserve_is_a_bounded_share() -> None:
    assert polish_reserve(0.1) == 0.02  # floor
    assert polish_reserve(1.0) == pytest.approx(0.1)  # 10 %
    assert polish_reserve(60.0) == 0.5  # ceiling


def test_the_budget_covers_the_setup_and_reports_it() -> None:
    scn = rf.load_scenario(RIDGE)
    world = World.from_scenario(scn)
    budget = 1.5  # ample for the ridge even when the 2 cores are shared by several test runs
    result = rf.plan(scn, seed=0, time_budget_s=budget, world=world)
    info = result.info
    assert 0.0 < info["setup_s"] <= result.first_solution_time_s <= result.planning_time_s
    assert info["budget_s"] == budget
    # the search stopped before the reserve; the whole returned within 1.1 x the budget (+ scheduling slack)
    assert info["search_end_s"] <= budget - info["polish_reserve_s"] + 0.15
    assert result.planning_time_s <= 1.1 * budget + 0.25


def test_a_setup_that_eats_the_budget_says_so(monkeypatch: pytest.MonkeyPatch) -> None:
    scn = rf.load_scenario(RIDGE)
    world = World.from_scenario(scn)
    real = api.make_problem

    def slow(*args: object, **kwargs: object) -> object:
        time.sleep(0.3)  # a cold table build, say
        return real(*args, **kwargs)  # type: ignore[arg-type]

    monkeypatch.setattr(api, "make_problem", slow)
    with pytest.raises(rf.PlanningError) as info:
        rf.plan(scn, seed=0, time_budget_s=0.2, world=world)
    reason = info.value.reason
    assert reason.startswith("no sample drawn within the budget: set-up took 0.3"), reason
    assert "of the 0.2 s budget" in reason and "enclosed" not in reason


def test_no_sample_is_not_an_enclosed_goal() -> None:
    scn = rf.load_scenario(RIDGE)
    world = World.from_scenario(scn)
    problem = make_problem(scn, 0, 1.0, world)
    planner = RRTStar(
        problem.checker, problem.cost, problem.start, problem.goal, RRTStarOptions(), problem.rng
    )
    with pytest.raises(rf.PlanningError) as info:
        planner.solve(deadline=time.perf_counter())  # no time at all
    assert planner.iterations == 0
    assert info.value.reason.startswith("no sample drawn within the time budget")
    assert "enclosed" not in info.value.reason


def _long_flat(radar_x: float | None) -> World:
    scn = rf.Scenario.from_dict(
        {
            "world": {"bounds": [[0.0, 250_000.0], [0.0, 1_000.0], [0.0, 100.0]]},
            "radars": [{"position": [radar_x if radar_x is not None else -5_000.0, 500.0], "range": 50.0}],
            "mission": {"start": [10.0, 500.0, 20.0], "goal": [249_990.0, 500.0, 20.0]},
        }
    )
    return World.from_scenario(scn)


@pytest.mark.parametrize("radar_x", [None, 180_000.0])
def test_the_straight_line_in_pieces_is_the_whole_edge(radar_x: float | None) -> None:
    checker = ValidityChecker(_long_flat(radar_x), clearance=10.0, margin=10.0)
    a, b = np.array([10.0, 500.0, 20.0]), np.array([249_990.0, 500.0, 20.0])
    whole = bool(checker.edges_valid(a[None, :], b[None, :])[0])
    assert whole == (radar_x is None)
    assert straight_line_valid(checker, a, b, time.perf_counter() + 60.0) == whole
    assert not straight_line_valid(checker, a, b, time.perf_counter() - 1.0)  # deadline passed: unknown
    # the pieces sample exactly the whole edge's points (nested): 3 pieces of 100 km here
    piece = checker.resolution * STRAIGHT_PIECE_SAMPLES
    u = (b - a) / np.linalg.norm(b - a)
    ends = [a + u * (k * piece) for k in range(3)] + [b]
    parts = np.vstack(
        [sample_segments(p[None], q[None], 2.0).points for p, q in zip(ends[:-1], ends[1:], strict=True)]
    )
    np.testing.assert_allclose(parts, sample_segments(a[None], b[None], 2.0).points, atol=1e-6)


def test_the_flight_estimates_are_the_stated_costs() -> None:
    scn = rf.load_scenario(RIDGE)
    t = np.hypot(900.0, 900.0) / 8.0 + 3.0  # straight distance at v_max + extra_time_s
    assert est.flight_time(scn) == pytest.approx(t)
    assert est.plant_steps(scn) == pytest.approx(t / 0.01 * 2)  # 10 ms controller, 5 ms plant: 2 sub-steps
    assert est.flight_wall_s(scn) == pytest.approx(
        t / 0.01 * 2 * est.PLANT_STEP_S + t / 0.01 * est.CONTROL_STEP_S
    )
    capped = scn.with_updates(sim={"max_time_s": 50.0})
    assert est.flight_time(capped) == 50.0


def test_radarfly_fly_warns_before_a_long_or_cut_flight() -> None:
    from radarfly.commands.fly import flight_estimate

    scn = rf.load_scenario(RIDGE).with_updates(sim={"plant_dt": 1e-4})  # 100 sub-steps per control step
    console = Console(record=True, width=200)
    sim = 5_000.0 / 8.0 + 3.0
    wall = sim / 0.01 * (100 * est.PLANT_STEP_S + est.CONTROL_STEP_S)
    assert wall > est.LONG_FLIGHT_S
    shown = flight_estimate(console, scn, 5_000.0)
    text = console.export_text()
    assert shown == f"{est.human_seconds(wall)} wall"
    assert "warning" in text and f"is estimated to take {est.human_seconds(wall)}" in text
    short = Console(record=True, width=200)
    flight_estimate(short, rf.load_scenario(RIDGE), 1_300.0)
    assert "warning" not in short.export_text()
    cut = Console(record=True, width=200)
    flight_estimate(cut, rf.load_scenario(RIDGE).with_updates(sim={"max_time_s": 60.0}), 1_300.0)
    assert "cut at sim.max_time_s = 60 s" in cut.export_text()
