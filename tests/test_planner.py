"""radarfly's planner: the validity checker, plans that never break a constraint, budgets, seeds, exposure."""

from __future__ import annotations

import time
from typing import Any

import numpy as np
import pytest

import radarfly as rf
from radarfly import interfaces
from radarfly.errors import PlanningError
from radarfly.interfaces import planner_backend_names
from radarfly.planning import available_planner_backends, plan, register_planner_backend, registry
from radarfly.planning.backends import run_rrtstar
from radarfly.planning.grid import run_grid
from radarfly.planning.ompl_backend import run_ompl
from radarfly.planning.problem import BackendResult, Problem, endpoints, make_problem
from radarfly.planning.tree import Tree
from radarfly.planning.validity import SMOOTHING_BUFFER, ValidityChecker, sample_segments
from radarfly.scenario import PlannerConfig, Scenario
from radarfly.world import World


def scenario(**sections: Any) -> Scenario:
    """A small world (600 x 400 x 120 m, two hills, three radars) with section overrides."""
    data: dict[str, Any] = {
        "name": "small",
        "world": {"bounds": [[0.0, 600.0], [0.0, 400.0], [0.0, 120.0]]},
        "terrain": {
            "kind": "hills",
            "hills": [
                {"x": 300.0, "y": 200.0, "height": 60.0, "sigma": 50.0},
                {"x": 450.0, "y": 320.0, "height": 40.0, "sigma": 40.0},
            ],
        },
        "radars": [
            {"position": [180.0, 120.0], "range": 110.0},
            {"position": [380.0, 200.0], "range": 100.0},  # behind the first hill, seen from the west
            {"position": [470.0, 60.0], "range": 80.0},
        ],
        "mission": {
            "start": [30.0, 30.0, 15.0],
            "goal": [570.0, 370.0, 15.0],
            "clearance": 10.0,
            "margin": 10.0,
        },
        "planner": {"time_budget_s": 0.4, "step_size": 40.0},
    }
    for key, value in sections.items():
        data[key] = {**data.get(key, {}), **value} if isinstance(value, dict) else value
    return Scenario.from_dict(data)


def violations(world: World, scn: Scenario, path: np.ndarray, spacing: float = 1.0) -> dict[str, int]:
    """Samples of a polyline (every ``spacing`` m) that break the mission's rules, by rule."""
    s = sample_segments(path[:-1], path[1:], spacing, include_start=True)
    p = s.points
    b = world.bounds
    return {
        "detected": int(world.detected(p, margin=scn.mission.margin).sum()),
        "low": int((world.clearance(p) < scn.mission.clearance - 1e-9).sum()),
        "outside": int(np.any((p < b[:, 0] - 1e-9) | (p > b[:, 1] + 1e-9), axis=1).sum()),
    }


NO_VIOLATIONS = {"detected": 0, "low": 0, "outside": 0}


# ---- the validity checker ---------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def ridge() -> tuple[Scenario, World]:
    scn = rf.load_scenario(rf.__file__.replace("src/radarfly/__init__.py", "scenarios/ridge.toml"))
    return scn, World.from_scenario(scn)


def test_checker_is_world_detected_point_for_point(ridge):
    scn, world = ridge
    checker = ValidityChecker(world, clearance=10.0, margin=10.0)
    rng = np.random.default_rng(0)
    pts = [rng.uniform(world.bounds[:, 0], world.bounds[:, 1], size=(50_000, 3))]
    for radar in world.radars:  # points within 1e-9 m of each inflated sphere and of each masking surface
        u = rng.normal(size=(5_000, 3))
        u /= np.linalg.norm(u, axis=1, keepdims=True)
        pts.append(
            radar.antenna + u * (radar.coverage_radius + 10.0 + rng.normal(scale=1e-9, size=(5_000, 1)))
        )
        xy = rng.uniform(0.0, 1000.0, size=(5_000, 2))
        z = radar.horizon.mask_height(xy[:, 0], xy[:, 1]) + rng.normal(scale=1e-9, size=5_000)
        pts.append(np.column_stack([xy, z]))
    p = np.vstack(pts)
    outside = np.any((p < world.bounds[:, 0]) | (p > world.bounds[:, 1]), axis=1)
    expected = world.detected(p, margin=10.0) | (world.clearance(p) < 10.0) | outside
    np.testing.assert_array_equal(checker.invalid(p), expected)


def test_checker_exposure_is_world_exposure(ridge):
    _scn, world = ridge
    checker = ValidityChecker(world, clearance=10.0, margin=10.0, buffer=SMOOTHING_BUFFER)
    p = np.random.default_rng(2).uniform(world.bounds[:, 0], world.bounds[:, 1], size=(50_000, 3))
    np.testing.assert_array_equal(checker.exposure(p), world.exposure(p))


def test_buffered_checker_is_stricter_never_looser(ridge):
    _scn, world = ridge
    exact = ValidityChecker(world, clearance=10.0, margin=10.0)
    buffered = ValidityChecker(world, clearance=10.0, margin=10.0, buffer=SMOOTHING_BUFFER)
    p = np.random.default_rng(1).uniform(world.bounds[:, 0], world.bounds[:, 1], size=(100_000, 3))
    assert not np.any(exact.invalid(p) & ~buffered.invalid(p))
    assert np.any(buffered.invalid(p) & ~exact.invalid(p))


def test_edge_samples_are_nested_and_at_most_the_resolution_apart():
    a, b = np.array([[0.0, 0.0, 0.0]]), np.array([[9.0, 0.0, 0.0]])
    whole = sample_segments(a, b, 2.0, include_start=True).points[:, 0]
    np.testing.assert_allclose(whole, [0, 2, 4, 6, 8, 9])
    part = sample_segments(a, np.array([[6.0, 0.0, 0.0]]), 2.0).points[:, 0]
    assert set(part) <= set(whole)  # a prefix at a multiple of the resolution re-uses the same samples


# ---- plans -------------------------------------------------------------------------------------------------


@pytest.mark.parametrize("seed", [0, 1, 2])
@pytest.mark.parametrize("masking_hill", [60.0, 0.0])
def test_plans_are_never_detected_nor_low(seed, masking_hill):
    scn = scenario(
        terrain={
            "kind": "hills",
            "hills": [{"x": 300.0, "y": 200.0, "height": masking_hill or 1.0, "sigma": 50.0}],
        }
    )
    world = World.from_scenario(scn)
    result = plan(scn, seed=seed, world=world)
    assert violations(world, scn, result.waypoints) == NO_VIOLATIONS
    assert violations(world, scn, result.raw_waypoints, 2.0) == NO_VIOLATIONS
    np.testing.assert_allclose(result.waypoints[[0, -1], :2], [scn.mission.start[:2], scn.mission.goal[:2]])
    assert result.length <= result.raw_length + 1e-6  # the polish never lengthens the path
    assert result.length >= np.linalg.norm(result.waypoints[-1] - result.waypoints[0]) - 1e-9


def test_plan_fields_are_consistent():
    scn = scenario()
    world = World.from_scenario(scn)
    result = plan(scn, seed=0, world=world)
    seg = np.linalg.norm(np.diff(result.waypoints, axis=0), axis=1)
    assert result.length == pytest.approx(seg.sum())
    assert result.cost == pytest.approx(result.length)  # exposure weight 0: cost is length
    assert 0.0 < result.mean_exposure < 1.0
    assert result.first_solution_time_s <= result.planning_time_s
    assert result.backend == "rrtstar" and result.seed == 0
    tree = result.tree
    assert tree.nodes.shape == (len(tree), 3) and tree.parents[0] == -1
    assert np.all(tree.parents[1:] >= 0) and np.all(tree.parents < len(tree))
    assert tree.segments().shape == (len(tree) - 1, 2, 3)
    assert np.all(np.diff(result.history[:, 1]) < 0)  # the best cost only improves


def test_a_clear_straight_line_is_the_plan():
    scn = scenario(
        radars=[{"position": [300.0, 380.0], "range": 40.0}],
        terrain={"kind": "flat"},
        mission={"start": [30.0, 30.0, 15.0], "goal": [570.0, 200.0, 15.0]},
    )
    result = plan(scn, seed=0)
    assert len(result.waypoints) == 2
    assert result.length == pytest.approx(np.linalg.norm(result.waypoints[1] - result.waypoints[0]))


def test_same_seed_same_path_other_seed_other_tree():
    # Limited by samples, not time: the search is then a function of the seed alone.
    scn = scenario(planner={"max_iterations": 600, "time_budget_s": 60.0})
    world = World.from_scenario(scn)
    a, b, c = (plan(scn, seed=s, world=world) for s in (7, 7, 8))
    np.testing.assert_array_equal(a.waypoints, b.waypoints)
    np.testing.assert_array_equal(a.tree.nodes, b.tree.nodes)
    assert a.iterations == b.iterations <= 600 + 24
    assert len(c.tree) != len(a.tree) or not np.array_equal(c.tree.nodes, a.tree.nodes)


def walled_in_goal(**planner: Any) -> Scenario:
    """Six radars in a ring round the goal, overlapping up to the ceiling: the goal is valid, unreachable."""
    ring = [[300.0 + 170.0 * np.cos(a), 300.0 + 170.0 * np.sin(a)] for a in np.linspace(0, 2 * np.pi, 7)[:-1]]
    return Scenario.from_dict(
        {
            "world": {"bounds": [[0.0, 600.0], [0.0, 600.0], [0.0, 120.0]]},
            "terrain": {"kind": "flat"},
            "radars": [{"position": p, "range": 150.0, "mast": 10.0} for p in ring],
            "mission": {"start": [20.0, 20.0, 20.0], "goal": [300.0, 300.0, 20.0], "margin": 10.0},
            "planner": {"time_budget_s": 0.5, **planner},
        }
    )


def test_walled_in_goal_raises_planning_error_within_budget():
    scn = walled_in_goal()
    world = World.from_scenario(scn)
    t0 = time.perf_counter()
    with pytest.raises(PlanningError) as err:
        plan(scn, seed=0, world=world)
    assert time.perf_counter() - t0 < scn.planner.time_budget_s + 1.0
    assert "no valid path" in err.value.reason


@pytest.mark.parametrize("end", ["goal", "start"])
def test_a_walled_in_end_is_shown_by_the_flood_fill(end: str) -> None:
    # the ring of radars closes the free space round one end up to the ceiling: the flood fill over the
    # free space finds that end's component apart from the other's, whatever the budget
    scn = walled_in_goal(max_samples=240)
    if end == "start":
        m = scn.mission
        scn = scn.with_updates(mission={"start": list(m.goal), "goal": list(m.start)})
    with pytest.raises(PlanningError) as err:
        plan(scn, seed=0, world=World.from_scenario(scn))
    reason = err.value.reason
    assert f"the {end} is walled in" in reason and "budget too small" not in reason
    # its component: the free cells inside the ring, all within the ring's inner radius (170 - 150 - 10 m
    # of gap at the ring's radius, so well under 170 m from the centre)
    cells = int(reason.split("reaches ")[1].split(" cells")[0])
    reach = float(reason.split("up to ")[1].split(" m away")[0])
    assert 0 < cells and reach < 170.0


def test_invalid_endpoint_is_reported_by_name():
    scn = scenario()
    world = World.from_scenario(scn)
    bad = scn.model_copy(update={"mission": scn.mission.model_copy(update={"goal": (180.0, 120.0, 15.0)})})
    with pytest.raises(PlanningError, match="goal .* detected by a radar"):
        plan(bad, seed=0, world=world)


@pytest.mark.parametrize("end", ["start", "goal"])
def test_an_endpoint_inside_the_safety_band_but_outside_coverage_is_planned_from(end: str) -> None:
    # 2 m outside the first radar's coverage + margin (110 + 10 m): valid exactly, but within the
    # planning checker's buffer (SMOOTHING_BUFFER + safety band), which the plan keeps to elsewhere
    scn = scenario(radars=[{"position": [180.0, 120.0], "range": 110.0}], planner={"max_samples": 600})
    point = (180.0 - 122.0, 120.0, 15.0)
    scn = scn.model_copy(update={"mission": scn.mission.model_copy(update={end: point})})
    world = World.from_scenario(scn)
    at = endpoints(scn, world)[0 if end == "start" else 1]
    band = SMOOTHING_BUFFER + scn.planner.safety_band
    assert ValidityChecker(world, clearance=10.0, margin=10.0).is_valid(at)
    assert not ValidityChecker(world, clearance=10.0, margin=10.0, buffer=band).is_valid(at)
    p = plan(scn, seed=0, world=world)
    assert np.array_equal(p.waypoints[0 if end == "start" else -1], at)
    assert violations(world, scn, p.waypoints) == NO_VIOLATIONS


def exposure_corridor(weight: float) -> Scenario:
    """Flat ground, one radar beside the straight line start-goal: the line is valid but well exposed,
    and room on the far side lets a path trade length for exposure."""
    return Scenario.from_dict(
        {
            "world": {"bounds": [[0.0, 800.0], [0.0, 500.0], [0.0, 80.0]]},
            "terrain": {"kind": "flat"},
            "radars": [{"position": [400.0, 130.0], "range": 105.0}],
            "mission": {"start": [40.0, 250.0, 20.0], "goal": [760.0, 250.0, 20.0], "margin": 10.0},
            "planner": {"exposure_weight": weight, "time_budget_s": 0.6},
        }
    )


def test_exposure_weight_lowers_the_exposure():
    # searches ended by an iteration budget (1,500 samples), not the clock: the same plans at any load
    def searched(weight: float) -> Scenario:
        return exposure_corridor(weight).with_updates(planner={"time_budget_s": 60.0, "max_iterations": 1500})

    world = World.from_scenario(exposure_corridor(0.0))
    shortest = plan(searched(0.0), seed=0, world=world)
    careful = plan(searched(3.0), seed=0, world=world)
    assert len(shortest.waypoints) == 2  # the straight line is valid, hence optimal at weight 0
    assert careful.exposure < 0.8 * shortest.exposure
    assert careful.length > shortest.length
    # Its cost (length + 3 x exposure) beats the straight line's, by the planners' own cost model.
    problem = make_problem(exposure_corridor(3.0), 0, None, world)
    straight = problem.cost.path(np.array([problem.start, problem.goal]))
    assert careful.cost < straight - 10.0


# ---- the backend registry ---------------------------------------------------------------------------------


def test_the_built_in_backends_are_the_names_the_scenario_accepts():
    names = set(planner_backend_names())
    assert {"rrtstar", "grid", "ompl"} <= names
    assert names == set(available_planner_backends())
    for name in ("rrtstar", "grid", "ompl"):
        assert PlannerConfig(backend=name).backend == name
    runners = {"rrtstar": run_rrtstar, "grid": run_grid, "ompl": run_ompl}
    for name, runner in runners.items():
        assert registry.planner_backend(name) is runner


@pytest.fixture
def own_registry(monkeypatch):
    """The registry with the built-ins, restored after the test."""
    available_planner_backends()  # loads the built-ins into the real registry first
    monkeypatch.setattr(registry, "_REGISTRY", dict(registry._REGISTRY))
    monkeypatch.setattr(interfaces, "_PLANNER_BACKEND_NAMES", set(interfaces._PLANNER_BACKEND_NAMES))
    return registry._REGISTRY


def straight_line(problem: Problem, t0: float) -> BackendResult:
    """A backend that proposes the straight segment from start to goal."""
    line = np.array([problem.start, problem.goal])
    return BackendResult(line, line, 0.0, Tree.empty(), 1, [(0.0, problem.cost.path(line))], {"mine": True})


def test_plan_dispatches_to_a_registered_backend(own_registry):
    scn = scenario(
        radars=[{"position": [300.0, 380.0], "range": 40.0}],
        terrain={"kind": "flat"},
        mission={"start": [30.0, 30.0, 15.0], "goal": [570.0, 200.0, 15.0]},
    )
    register_planner_backend("straight", straight_line)
    assert "straight" in available_planner_backends()
    result = plan(scn, seed=3, backend="straight")
    start, goal = np.array([30.0, 30.0, 15.0]), np.array([570.0, 200.0, 15.0])  # flat ground at 0
    np.testing.assert_array_equal(result.waypoints, [start, goal])
    assert result.backend == "straight" and result.seed == 3 and result.iterations == 1
    assert result.length == pytest.approx(float(np.linalg.norm(goal - start)), rel=1e-12)
    assert result.info["mine"] and result.info["point_checks"] > 0
    # the scenario's backend is used when none is given
    assert plan(scn, seed=0).backend == "rrtstar"


def test_a_scenario_and_the_cli_choose_a_backend_registered_at_run_time(own_registry, tmp_path, capsys):
    with pytest.raises(rf.ScenarioError, match=r"unknown planner backend 'straight'") as err:
        scenario(planner={"backend": "straight"})
    assert err.value.field == "planner.backend"
    register_planner_backend("straight", straight_line)
    scn = scenario(
        radars=[{"position": [300.0, 380.0], "range": 40.0}],
        terrain={"kind": "flat"},
        mission={"start": [30.0, 30.0, 15.0], "goal": [570.0, 200.0, 15.0]},
        planner={"backend": "straight"},
    )
    assert scn.planner.backend == "straight"
    result = plan(scn, seed=0)  # the scenario's backend
    assert result.backend == "straight" and result.info["mine"]
    # the CLI's --backend choices are the registry's names, the new one among them
    from radarfly.commands.cli import build_parser

    parser = build_parser()
    args = parser.parse_args(["plan", "x.toml", "--backend", "straight"])
    assert args.backend == "straight"
    with pytest.raises(SystemExit):
        parser.parse_args(["plan", "x.toml", "--backend", "nope"])
    assert "invalid choice: 'nope'" in capsys.readouterr().err


def test_a_backend_path_that_breaks_a_constraint_is_refused(own_registry):
    scn = scenario()  # the straight line crosses the hills' radars
    register_planner_backend("straight", straight_line)
    with pytest.raises(PlanningError, match="fails the validity check"):
        plan(scn, seed=0, backend="straight")


def test_unknown_backend_and_bad_registration_are_refused(own_registry):
    with pytest.raises(ValueError, match=r"unknown planner backend 'nope'; expected one of \['grid', 'ompl'"):
        plan(scenario(), backend="nope")
    with pytest.raises(ValueError, match="non-empty string"):
        register_planner_backend("", straight_line)
    with pytest.raises(TypeError, match="callable"):
        register_planner_backend("x", "not a function")  # type: ignore[arg-type]
