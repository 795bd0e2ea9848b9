"""``radarfly plan SCENARIO [--out DIR] [--seed N] [--budget S] [--backend NAME]``: plan, smooth, plot.

Writes into ``DIR`` (default ``out/<scenario>/plan``): ``plan_top.png`` (the paper's Figure 4),
``plan_side.png`` (altitude along the path), ``waypoints.csv`` (the smoothed polyline) and
``trajectory.csv`` (the time-parameterised spline sampled at 10 Hz), and prints a summary.

With radars that appear or move the plan is the take-off plan ``radarfly fly`` flies
(:func:`radarfly.pipeline.mission_plan`: the radars on at take-off, movers time-indexed); the summary lists
each pop-up the plan does not know of and each mover, with whether the planned trajectory meets it
(:func:`radarfly.planning.picture.picture_lines`). ``--all-threats`` plans against every radar as if on and
standing from take-off instead (docs/planner.md).
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
from rich.console import Console
from rich.markup import escape
from rich.table import Table

from radarfly.commands._console import add_dask_option, run_on_dask_tables
from radarfly.interfaces import planner_backend_names

if TYPE_CHECKING:
    from radarfly.planning.api import Plan
    from radarfly.planning.trajectory import Trajectory
    from radarfly.world import World


def register(sub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    """Add the ``plan`` parser."""
    p = sub.add_parser(
        "plan", help="plan a scenario's mission, smooth it into a trajectory and plot it (Fig. 4)"
    )
    p.add_argument("scenario", help="scenario TOML file")
    p.add_argument("--out", default=None, help="output folder (default out/<name>/plan)")
    p.add_argument("--seed", type=int, default=None, help="planner seed (default: the scenario's)")
    p.add_argument(
        "--budget", type=float, default=None, help="planning time budget, s (default: the scenario's)"
    )
    p.add_argument(
        "--backend",
        choices=planner_backend_names(),
        default=None,
        help="planner backend (default: the scenario's planner.backend)",
    )
    p.add_argument("--no-figures", action="store_true", help="skip the PNG figures")
    p.add_argument(
        "--all-threats",
        action="store_true",
        help="plan against every radar as if on and standing still from take-off (default: the radars"
        " known at take-off, as radarfly fly; pop-ups are listed, not avoided)",
    )
    add_dask_option(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Plan (the tables on the ``--dask`` cluster when given), write the files, print the summary."""
    return run_on_dask_tables(_run, args)


def _run(args: argparse.Namespace) -> int:
    """Plan, write the files, print the summary; 0 on success (planning failures raise PlanningError)."""
    from radarfly.commands._console import check_budget_and_seed
    from radarfly.pipeline import mission_plan
    from radarfly.planning.picture import static_picture
    from radarfly.planning.timed import known_world, threats_present
    from radarfly.report.plan_files import write_trajectory_csv, write_waypoints_csv
    from radarfly.scenario import load_scenario
    from radarfly.world import World

    check_budget_and_seed(args)
    scn = load_scenario(args.scenario)
    if args.backend is not None:
        scn = scn.with_updates(planner={"backend": args.backend})
    if args.all_threats:
        scn = static_picture(scn)
    world = World.from_scenario(scn)
    # the take-off plan radarfly fly flies (with timed radars: those known at take-off, module doc)
    result = mission_plan(scn, seed=args.seed, time_budget_s=args.budget, world=world)
    traj = result.trajectory(scn, known_world(world, 0.0) if threats_present(world) else world)
    out = Path(args.out) if args.out else Path("out") / scn.name / "plan"
    out.mkdir(parents=True, exist_ok=True)
    files = [
        write_waypoints_csv(result.waypoints, out / "waypoints.csv"),
        write_trajectory_csv(traj, out / "trajectory.csv"),
    ]
    if not args.no_figures:
        from radarfly.report.plan_figures import plan_figures

        files += plan_figures(world, scn, result, traj, out)
    print_summary(Console(), scn.name, result, traj, world, files, float(scn.mission.margin))
    return 0


def print_summary(
    console: Console,
    name: str,
    plan: Plan,
    traj: Trajectory,
    world: World,
    files: list[Path],
    margin: float = 0.0,
) -> None:
    """Print a short table of the plan and its trajectory (and the timed radars, :mod:`planning.picture`)."""
    from radarfly.planning.picture import picture_lines
    from radarfly.planning.timed import threats_present

    timed = threats_present(world)
    pts = traj.positions(1.0)
    ts = np.linspace(0.0, traj.duration, 20_001)
    _pos, vel, acc, _yaw, _rate = traj.sample_many(ts)
    t = Table(title=f"plan '{name}' ({plan.backend}, seed {plan.seed})")
    t.add_column("item")
    t.add_column("value", justify="right")
    rows = [
        ("planning time [s] (set-up + search + polish)", f"{plan.planning_time_s:.3f}"),
        ("set-up [s] (checker, line-of-sight tables)", f"{float(plan.info.get('setup_s', 0.0)):.3f}"),
        ("first solution [ms]", f"{1e3 * plan.first_solution_time_s:.1f}"),
        ("length raw -> smoothed [m]", f"{plan.raw_length:.1f} -> {plan.length:.1f}"),
        ("exposure integral [m] (mean)", f"{plan.exposure:.1f} ({plan.mean_exposure:.3f})"),
        ("cost [m]", f"{plan.cost:.1f}"),
        ("waypoints / tree nodes", f"{len(plan.waypoints)} / {len(plan.tree)}"),
        ("trajectory duration [s]", f"{traj.duration:.1f}"),
        (
            "max speed [m/s] / accel [m/s^2]",
            f"{np.linalg.norm(vel, axis=1).max():.2f} / {np.linalg.norm(acc, axis=1).max():.2f}",
        ),
        _detected_row(world, traj, pts, timed),
        *_risk_rows(plan),
        ("min terrain clearance [m]", f"{float(world.clearance(pts).min()):.1f}"),
    ]
    for k, v in rows:
        t.add_row(escape(k), v)
    console.print(t)
    if timed:
        for line in picture_lines(world, traj, margin):
            console.print(escape(line))
    console.print("wrote " + ", ".join(str(f) for f in files))


def _risk_rows(plan: Plan) -> list[tuple[str, str]]:
    """The plan's P(seen) under ``mission.max_detection_probability`` (none without a limit)."""
    info = plan.info
    if "p_seen" not in info:
        return []
    per = ", ".join(f"{p:.3g}" for p in info["p_seen_per_radar"])
    return [
        (
            f"P(seen) (limit {info['max_detection_probability']:g}, aimed at {info['risk_target']:.3g})",
            f"{info['p_seen']:.3g}",
        ),
        ("P(seen) per radar", per),
        ("risk weight [m/nat] (plans searched)", f"{info['risk_weight']:.3g} ({len(info['risk_search'])})"),
    ]


def _detected_row(world: World, traj: Trajectory, pts: np.ndarray, timed: bool) -> tuple[str, str]:
    """The summary's detection row.

    Every 1 m against the radars on at 0; with timed radars, every 0.1 s of the time law against the radars
    on at each time, where they are then.
    """
    if not timed:
        return ("detected samples (1 m)", f"{int(world.detected(pts).sum())}")
    ts = np.arange(0.0, traj.duration + 0.1, 0.1)
    got = world.detected(traj.sample_many(ts)[0], ts)
    return ("detected samples (0.1 s, radars on at the time)", f"{int(np.sum(got))}")
