"""The reference backends (grid, OMPL) and the ``radarfly plan`` command."""

from __future__ import annotations

import numpy as np
import pytest

from radarfly.commands.cli import main
from radarfly.errors import PlanningError
from radarfly.planning import plan
from radarfly.planning.lattice import LazyLattice, half_offsets
from radarfly.planning.validity import path_length
from radarfly.world import World

from .test_planner import NO_VIOLATIONS, scenario, violations, walled_in_goal


def test_half_neighbourhood_has_13_offsets_covering_26():
    off = half_offsets()
    assert len(off) == 13 and len({tuple(o) for o in off} | {tuple(-o) for o in off}) == 26


def test_grid_reference_is_valid_and_no_longer_than_its_lattice_path():
    scn = scenario(planner={"backend": "grid", "grid_resolution": 15.0})
    world = World.from_scenario(scn)
    result = plan(scn, seed=0, world=world)
    assert result.backend == "grid"
    assert violations(world, scn, result.waypoints) == NO_VIOLATIONS
    assert result.length < result.raw_length  # the taut string beats the 26-connected lattice path
    rrt = plan(scn.with_updates(planner={"backend": "rrtstar"}), seed=0, world=world)
    assert result.length == pytest.approx(rrt.length, rel=0.03)


def test_grid_reports_an_enclosed_goal():
    scn = walled_in_goal(backend="grid", grid_resolution=20.0)
    with pytest.raises(PlanningError, match="no path"):
        plan(scn, seed=0)


def test_lattice_alternatives_take_other_ways_round():
    scn = scenario()
    world = World.from_scenario(scn)
    from radarfly.planning.problem import make_problem

    problem = make_problem(scn, 0, 1.0, world)
    paths = LazyLattice(problem.checker, 4000).paths(
        problem.start, problem.goal, deadline=float("inf"), alternatives=2
    )
    assert len(paths) >= 2
    for p in paths:
        assert problem.checker.path_valid(p)
    assert path_length(paths[0]) <= min(path_length(p) for p in paths[1:])
    assert np.min(np.linalg.norm(paths[1][:, None, :2] - paths[0][None, :, :2], axis=2), axis=1).max() > 30.0


@pytest.mark.parametrize("planner", ["RRTstar", "InformedRRTstar"])
def test_ompl_backend_plans_a_valid_path(planner):
    scn = scenario(planner={"backend": "ompl", "ompl_planner": planner, "time_budget_s": 1.0})
    world = World.from_scenario(scn)
    result = plan(scn, seed=0, world=world)
    assert result.backend == "ompl" and result.info["planner"] == planner
    assert violations(world, scn, result.waypoints) == NO_VIOLATIONS
    assert violations(world, scn, result.raw_waypoints, 2.0) == NO_VIOLATIONS
    assert len(result.tree) > 2 and result.length <= result.raw_length + 1e-6


def test_plan_command_writes_the_figures_and_files(tmp_path, capsys):
    toml = tmp_path / "small.toml"
    toml.write_text(
        'name = "small"\n[world]\nbounds = [[0.0, 600.0], [0.0, 400.0], [0.0, 120.0]]\n'
        '[terrain]\nkind = "hills"\nhills = [{ x = 300.0, y = 200.0, height = 60.0, sigma = 50.0 }]\n'
        "[[radars]]\nposition = [180.0, 120.0]\nrange = 110.0\n"
        "[[radars]]\nposition = [380.0, 200.0]\nrange = 100.0\n"
        "[mission]\nstart = [30.0, 30.0, 15.0]\ngoal = [570.0, 370.0, 15.0]\n"
    )
    out = tmp_path / "out"
    assert main(["plan", str(toml), "--out", str(out), "--seed", "3", "--budget", "0.4"]) == 0
    for name in ("plan_top.png", "plan_side.png", "waypoints.csv", "trajectory.csv"):
        assert (out / name).stat().st_size > 0
    traj = np.loadtxt(out / "trajectory.csv", delimiter=",", skiprows=1)
    assert traj.shape[1] == 12 and np.all(np.diff(traj[:, 0]) > 0)
    wp = np.loadtxt(out / "waypoints.csv", delimiter=",", skiprows=1)
    np.testing.assert_allclose(wp[0, 1:3], [30.0, 30.0])
    assert "detected samples" in capsys.readouterr().out


def test_plan_command_rejects_a_bad_budget(tmp_path, capsys):
    assert main(["plan", "scenarios/ridge.toml", "--budget", "-1", "--out", str(tmp_path)]) == 2
    assert "--budget" in capsys.readouterr().err
