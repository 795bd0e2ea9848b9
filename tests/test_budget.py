"""The planner's time budget covers the set-up (issue 15), its failures say what happened, and the
estimates that refuse or warn are the stated counts times the stated per-unit costs."""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
import pytest
from rich.console import Console

import radarfly as rf
from radarfly.planning import api
from radarfly.planning.backends import polish_reserve
from radarfly.planning.budget import STRAIGHT_PIECE_SAMPLES, straight_line_valid
from radarfly.planning.problem import make_problem
from radarfly.planning.rrt_star import RRTStar, RRTStarOptions
from radarfly.planning.validity import ValidityChecker, sample_segments
from radarfly.scenario import estimates as est
from radarfly.world import World
from radarfly.world.horizon import compute_slope
from radarfly.world.table_build import TableBuildTimeout, build_tables

RIDGE = Path(__file__).resolve().parents[1] / "scenarios" / "ridge.toml"


def test_the_polish_reserve_is_a_bounded_share() -> None:
    assert polish_reserve(0.05) == pytest.approx(0.005)  # a share of a small budget too: 10 %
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
    real(scn, 0, 1.0, world)  # the tables in memory: the set-up's other work eats the budget here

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
    reason = info.value.reason
    # the flood fill connects start and goal, so the budget is blamed, with what a first path needs here:
    # the lattice warm start finds one before any sample is drawn
    assert "budget too small: 0 samples in" in reason and "walled in" not in reason
    assert "a first path here needs about 0 samples" in reason and "lattice warm start found it" in reason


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


@pytest.fixture
def fine_blocks(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    """An empty disk cache of its own, and tables computed in blocks of 4,096 samples (about 1 ms each)."""
    from radarfly.world import horizon, table_cache

    monkeypatch.setenv(table_cache.CACHE_ENV, str(tmp_path / "cache"))
    monkeypatch.setattr(horizon, "_SLOPE_BLOCK", 4_096)
    return tmp_path / "cache" / "horizon"


def _cached(cache: Path) -> set[str]:
    return {p.stem for p in cache.glob("*.npy")} if cache.is_dir() else set()


def test_a_cold_setup_longer_than_the_budget_stops_at_it_and_keeps_its_tables(fine_blocks: Path) -> None:
    from radarfly.planning.budget import SetupTimeoutError
    from radarfly.planning.registry import planner_backend

    scn = rf.load_scenario(RIDGE)  # 5 tables, about 0.12 CPU s to build: 4x the budget
    world = World.from_scenario(scn)
    planner_backend(scn.planner.backend)  # imported on first use: not part of the budget
    budget = 0.03
    t0 = time.perf_counter()
    with pytest.raises(SetupTimeoutError) as info:
        rf.plan(scn, seed=0, time_budget_s=budget, world=world)
    elapsed = time.perf_counter() - t0
    # the bound (1.1 x the budget + the polish share), with 30 ms of scheduling slack
    assert elapsed <= 1.1 * budget + polish_reserve(budget) + 0.03
    err = info.value
    assert isinstance(err, rf.PlanningError) and err.total == 5 and err.built < 5
    assert err.budget_s == budget and budget <= err.setup_s <= elapsed
    assert str(err) == (
        f"set-up (line-of-sight tables) took {err.setup_s:.2f} s of the 0.03 s budget; {err.built} of 5 "
        "radars built and cached: run again or raise planner.time_budget_s"
    )
    # exactly the tables built are in the cache, each the full table; a second run resumes from them
    keys = {r.horizon.cache_key for r in world.radars if r.horizon is not None and r.horizon.is_built}
    assert _cached(fine_blocks) == keys and len(keys) == err.built
    again = World.from_scenario(scn).prepare_tables(workers=1)
    assert (again.from_cache, again.computed) == (err.built, 5 - err.built)
    for r in World.from_scenario(scn).radars:
        t = r.horizon
        assert t is not None
        np.testing.assert_array_equal(t.slope, compute_slope(t.terrain, t.antenna, t.azimuths, t.ranges))


def test_the_parallel_build_stops_at_its_deadline_too(fine_blocks: Path) -> None:
    world = World.from_scenario(rf.load_scenario(RIDGE))
    tables = [r.horizon for r in world.radars if r.horizon is not None]
    t0 = time.perf_counter()
    with pytest.raises(TableBuildTimeout) as info:
        build_tables(tables, workers=2, deadline=t0 + 0.03)  # of about 0.12 CPU s of tables
    # the budget's 1.1x, with 70 ms for the fork, the child's last block and its exit on a loaded machine
    assert time.perf_counter() - t0 <= 0.03 * 1.1 + 0.07
    built = [t for t in tables if t.is_built]
    assert info.value.built == len(built) < 5 and info.value.stats.tables == 5
    assert _cached(fine_blocks) == {t.cache_key for t in built}  # stored by the process that built it
    for t in built:
        np.testing.assert_array_equal(t.slope, compute_slope(t.terrain, t.antenna, t.azimuths, t.ranges))
    # a deadline already passed: not even the cached tables are read
    fresh = [r.horizon for r in World.from_scenario(rf.load_scenario(RIDGE)).radars if r.horizon is not None]
    with pytest.raises(TableBuildTimeout) as late:
        build_tables(fresh, deadline=time.perf_counter())
    assert late.value.built == 0 and not any(t.is_built for t in fresh)


def test_radarfly_plan_says_so_in_one_line(
    fine_blocks: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from radarfly.commands import cli

    code = cli.main(["plan", str(RIDGE), "--budget", "0.03", "--no-figures", "--out", str(tmp_path / "o")])
    err = capsys.readouterr().err.strip()
    assert code == 1 and len(err.splitlines()) == 1 and "Traceback" not in err
    assert err.startswith("radarfly: planning failed: set-up (line-of-sight tables) took ")
    assert "of the 0.03 s budget;" in err and "of 5 radars built and cached" in err
