"""``radarfly fly SCENARIO [--controller NAME] [--out DIR] [--trajectory helix|figure8|step|hover]``.

Without ``--trajectory``: the mission (:mod:`radarfly.report.mission`) - plan, trajectory, closed loop
through the CBF, metrics - and into ``DIR`` (default ``out/<scenario>/<controller>-mission``): ``log.csv`` (or
``log.parquet``), ``metrics.json``, ``waypoints.csv``, ``trajectory.csv``, the paper's Figures 4-11 and a
safety figure as PNG, and ``report.html``. With ``--trajectory``: a built-in reference flown without a world
(no plan, no CBF): log, metrics and Figures 7-11. Either way a one-screen summary ends the run.

Exit codes: 0 when the flight ran to its end (warnings are printed, e.g. detection or a missed goal), 1 when
it failed (its log and metrics are still written) or when planning failed (one line with the reason), 2 on
invalid input.
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path
from typing import TYPE_CHECKING

from rich.console import Console
from rich.markup import escape
from rich.table import Table

from radarfly.commands._console import add_dask_option, run_on_dask_tables
from radarfly.errors import ScenarioError

if TYPE_CHECKING:
    from radarfly.report.mission import Mission
    from radarfly.scenario import Scenario

_TRAJECTORIES = ("helix", "figure8", "step", "hover")


def register(sub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    """Add the ``fly`` parser."""
    p = sub.add_parser(
        "fly", help="plan and fly a scenario's mission (or a built-in reference), log, plot and report it"
    )
    p.add_argument("scenario", help="scenario TOML file (vehicle, controller, disturbance and sim sections)")
    p.add_argument("--controller", default=None, help="lpv-mpc-itasmc, pid, lqr (default: the scenario's)")
    p.add_argument(
        "--trajectory",
        choices=_TRAJECTORIES,
        default=None,
        help="built-in reference instead of the planned mission",
    )
    p.add_argument("--duration", type=float, default=None, help="length of the built-in reference, s")
    p.add_argument("--seed", type=int, default=None, help="seed of disturbances, noise and planner")
    p.add_argument(
        "--budget", type=float, default=None, help="planning time budget, s (default: the scenario's)"
    )
    p.add_argument("--out", default=None, help="output folder")
    p.add_argument("--format", choices=("csv", "parquet"), default="csv", help="log file format")
    p.add_argument("--no-figures", action="store_true", help="skip the PNG figures")
    p.add_argument("--no-report", action="store_true", help="skip report.html")
    add_dask_option(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Fly (the tables on the ``--dask`` cluster when given) and write the outputs; 0 when it is ok."""
    return run_on_dask_tables(_run, args)


def _run(args: argparse.Namespace) -> int:
    """Fly and write the outputs; exit code 0 when the flight is ok, 1 when it failed."""
    from radarfly.commands._console import check_budget_and_seed
    from radarfly.scenario import load_scenario

    scn = load_scenario(args.scenario)
    if args.duration is not None and not (math.isfinite(args.duration) and 0.0 < args.duration <= 1.0e4):
        raise ScenarioError("--duration", f"must be a number of seconds in (0, 1e4], got {args.duration}")
    if args.duration is not None and args.trajectory is None:
        raise ScenarioError("--duration", "only applies to a built-in --trajectory")
    check_budget_and_seed(args)
    controller = args.controller or scn.controller.name
    from radarfly.control import available_controllers

    if controller not in available_controllers():
        raise ScenarioError(
            "--controller", f"unknown controller {controller!r}; expected one of {available_controllers()}"
        )
    console = Console()
    if args.trajectory:
        return _run_reference(args, scn, controller, console)
    return _run_mission(args, scn, controller, console)


def _run_mission(args: argparse.Namespace, scn: Scenario, controller: str, console: Console) -> int:
    import radarfly as rf
    from radarfly.commands._console import RunProgress, plan_budget
    from radarfly.pipeline import mission_plan, prepare_mission
    from radarfly.report.mission import fly_mission, write_outputs

    out = Path(args.out) if args.out else Path("out") / scn.name / f"{controller}-mission"
    world = rf.World.from_scenario(scn)
    with RunProgress(console) as bar:
        with bar.planning(scn.name, scn.planner.backend, *plan_budget(scn, args.budget)):
            # rf.plan, or against the radars known at take-off when some appear or move
            plan = mission_plan(
                scn, seed=args.seed, time_budget_s=args.budget, world=world
            )  # PlanningError: 1
        label = f"{controller} (est. {flight_estimate(console, scn, plan.length)})"
        prep = prepare_mission(scn, args.seed, world=world, plan=plan)
        mission = fly_mission(prep, controller, progress=bar.flight(label))
    with console.status("writing the log, figures and report..."):
        files = write_outputs(
            mission, out, log_format=args.format, figures=not args.no_figures, report=not args.no_report
        )
    print_mission_summary(console, mission, out, files)
    return 0 if mission.ok else 1


def flight_estimate(console: Console, scn: Scenario, path_length: float) -> str:
    """Estimate the flight's wall time from the plan (:mod:`~radarfly.scenario.estimates`); warn if long.

    The simulated time is at least the path at ``trajectory.v_max`` + ``sim.extra_time_s`` (capped by
    ``sim.max_time_s``, with a warning when the cap cuts the flight short). Returns the estimate as text
    for the flight's progress bar.
    """
    from radarfly.scenario import estimates as est

    trajectory = path_length / float(scn.trajectory.v_max)
    sim_time = est.flight_time(scn, trajectory)
    wall = est.flight_wall_s(scn, sim_time)
    if trajectory + float(scn.sim.extra_time_s) > float(scn.sim.max_time_s):
        console.print(
            f"[yellow]warning[/yellow]: the trajectory takes >= {trajectory:.0f} s; the flight is cut at "
            f"sim.max_time_s = {scn.sim.max_time_s:g} s before the goal"
        )
    if wall > est.LONG_FLIGHT_S:
        console.print(
            f"[yellow]warning[/yellow]: the flight ({sim_time:.0f} s simulated, "
            f"{est.plant_steps(scn, sim_time):,.0f} plant steps) is estimated to take "
            f"{est.human_seconds(wall)} of wall time (raise sim.plant_dt or shorten the mission)"
        )
    return f"{est.human_seconds(wall)} wall"


def print_mission_summary(console: Console, mission: Mission, out: Path, files: dict[str, Path]) -> None:
    """One screen: where the outputs are, the key metrics, the replans, the warnings."""
    from radarfly.planning.replan import summary_lines as replan_lines

    r, m, plan, traj, scn = (
        mission.result,
        mission.result.metrics,
        mission.plan,
        mission.trajectory,
        mission.scenario,
    )
    verdict = "[green]ok[/green]" if r.ok else f"[red]FAILED[/red]: {escape(r.status)}"
    goal = "goal reached" if m["reached_goal"] else "[yellow]goal NOT reached[/yellow]"
    wall = m["flight_time_s"] / m["realtime_factor"] if m["realtime_factor"] > 0 else math.nan
    grid = Table.grid(padding=(0, 2))
    grid.add_column(style="bold")
    grid.add_column()
    grid.add_row(
        "mission",
        f"{escape(scn.name)} with {escape(mission.controller)}, seed {mission.seed}: {verdict}, {goal}",
    )
    grid.add_row(
        "plan",
        f"{plan.backend}: {plan.length:.0f} m (raw {plan.raw_length:.0f} m), "
        f"{len(plan.waypoints)} waypoints, {len(plan.tree)} tree nodes, {plan.planning_time_s:.2f} s "
        f"(set-up {plan.info.get('setup_s', 0.0):.2f} s); "
        f"trajectory {traj.duration:.1f} s",
    )
    grid.add_row(
        "flight",
        f"{m['flight_time_s']:.1f} s simulated in {wall:.1f} s ({m['realtime_factor']:.1f}x real time)",
    )
    grid.add_row("tracking", f"RMSE {m['rmse_pos_m']:.3g} m, max {m['max_err_pos_m']:.3g} m")
    det = m["detected_steps"]
    det_txt = "[green]0 detected steps[/green]" if det == 0 else f"[red]{det} DETECTED steps[/red]"
    grid.add_row(
        "safety",
        f"{det_txt}; min radar margin {_margin(m['min_radar_margin_m'])} "
        f"(mission {scn.mission.margin:g} m); min clearance {m['min_terrain_clearance_m']:.1f} m "
        f"(mission {scn.mission.clearance:g} m)",
    )
    slack_steps = int((r.log.cbf_slack > 0).sum())
    grid.add_row(
        "",
        f"exposure {m['exposure_integral']:.3g} s; CBF active {100 * m['cbf_active_fraction']:.1f} % "
        f"of steps, slack on {slack_steps}; QP infeasible {m['qp_infeasible_steps']}",
    )
    names = [c.name or f"R{i + 1}" for i, c in enumerate(scn.radars)]
    per_radar = zip(names, m.get("detection_probability_per_radar", []), strict=False)
    grid.add_row(  # the probability of being seen at least once (docs/detection.md)
        "detection",
        f"P(seen at least once) {m.get('detection_probability', 0.0):.3g}; per radar "
        + ", ".join(f"{escape(n)} {p:.3g}" for n, p in per_radar),
    )
    limit = scn.mission.max_detection_probability
    if limit is not None:  # risk as a budget: did the flown flight hold it?
        from radarfly.planning.risk_budget import limit_verdict

        held, line = limit_verdict(float(limit), float(m["detection_probability"]), plan.info.get("p_seen"))
        grid.add_row("risk limit", ("[green]" if held else "[red]") + escape(line) + ("[/]"))
    grid.add_row(
        "effort",
        f"{m['control_effort']:.4g} (hover = 1 per s); step time median "
        f"{m['step_time_median_us']:.0f} us, p99 {m['step_time_p99_us']:.0f} us",
    )
    for line in replan_lines(r.info.get("replans", [])):  # the online replanner's log
        grid.add_row("replan", escape(line))
    for w in mission.warnings:
        grid.add_row("[yellow]warning[/yellow]", escape(w))
    for n in mission.notes:
        grid.add_row("note", escape(n))
    figs = sorted(p.name for k, p in files.items() if k.startswith("fig"))
    listing = ", ".join(p.name for k, p in files.items() if not k.startswith("fig") and k != "report")
    grid.add_row(
        "outputs",
        f"{escape(str(out))}/: {listing}; {len(figs)} figures"
        + (f" ({figs[0]} ... {figs[-1]})" if figs else ""),
    )
    if "report" in files:
        grid.add_row("report", escape(str(files["report"].resolve())))
    console.print(grid)


def _margin(v: float) -> str:
    from radarfly.sim.metrics import UNBOUNDED_M

    return "none in sight" if v >= UNBOUNDED_M else f"{v:.1f} m"


def _run_reference(args: argparse.Namespace, scn: Scenario, controller: str, console: Console) -> int:
    from radarfly.commands._console import RunProgress
    from radarfly.pipeline import fly
    from radarfly.report.flight_figures import flight_figures
    from radarfly.sim.references import builtin_reference

    traj = builtin_reference(args.trajectory, args.duration)
    with RunProgress(console) as bar:
        result = fly(scn, controller, seed=args.seed, trajectory=traj, progress=bar.flight(controller))
    label = f"{controller}-{args.trajectory}"
    out = Path(args.out) if args.out else Path("out") / scn.name / label
    out.mkdir(parents=True, exist_ok=True)
    log_path = result.log.save(out / f"log.{args.format}")
    (out / "metrics.json").write_text(
        json.dumps({"status": result.status, "controller": controller, **result.metrics}, indent=2) + "\n"
    )
    figures = [] if args.no_figures or len(result.log) < 2 else flight_figures(result.log, out, label=label)
    table = Table(title=f"{scn.name}: {label} ({escape(result.status)})")
    table.add_column("metric")
    table.add_column("value", justify="right")
    for key, value in result.metrics.items():
        shown = f"{value:.4g}" if isinstance(value, float) else str(value)
        table.add_row(key, shown)
    console.print(table)
    console.print(
        f"log: {log_path}; metrics: {out / 'metrics.json'}; {len(figures)} figures in {out} "
        "(a built-in reference flies without a world: no plan, no CBF, no report)"
    )
    if not result.ok:
        console.print(f"[red]flight failed:[/red] {escape(result.status)}")
        return 1
    return 0
