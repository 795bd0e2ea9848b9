"""``radarfly compare SCENARIO --controllers a,b,c [--ablate cbf,adaptation] [--disturbed]``.

Plans once, flies every controller (and ablation of the cascade) on that plan with the same seed, and
writes into ``DIR`` (default ``out/<scenario>/compare``): ``comparison.md`` and ``comparison.csv`` (every
metric, one row per controller) and ``tracking_error_overlay.png``; prints a table and a summary.
"""

from __future__ import annotations

import argparse
import math
from collections.abc import Callable
from pathlib import Path

from rich.console import Console
from rich.markup import escape
from rich.table import Table

from radarfly.errors import ScenarioError

#: (header, metric, format) of the terminal table; the files hold every metric.
_TABLE = (
    ("RMSE [m]", "rmse_pos_m", "{:.3g}"),
    ("max error [m]", "max_err_pos_m", "{:.3g}"),
    ("detected steps", "detected_steps", "{}"),
    ("min radar margin [m]", "min_radar_margin_m", "{:.1f}"),
    ("min clearance [m]", "min_terrain_clearance_m", "{:.1f}"),
    ("exposure [s]", "exposure_integral", "{:.3g}"),
    ("effort", "control_effort", "{:.4g}"),
    ("CBF active", "cbf_active_fraction", "{:.1%}"),
    ("CBF slack steps", "cbf_slack_steps", "{}"),
    ("QP infeasible", "qp_infeasible_steps", "{}"),
    ("step median [us]", "step_time_median_us", "{:.0f}"),
    ("step p99 [us]", "step_time_p99_us", "{:.0f}"),
    ("goal reached", "reached_goal", "{}"),
)


def register(sub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    """Add the ``compare`` parser."""
    p = sub.add_parser("compare", help="fly several controllers on the same plan and disturbances")
    p.add_argument("scenario")
    p.add_argument("--controllers", default="lpv-mpc-itasmc,pid,lqr", help="comma-separated names")
    p.add_argument("--ablate", default="", help="comma-separated ablations of the cascade: cbf, adaptation")
    p.add_argument(
        "--disturbed",
        action="store_true",
        help="replace the scenario's disturbance with the paper-run's disturbed condition "
        "(3 m/s wind + gusts through drag, +20%% mass and inertia, sensor noise)",
    )
    p.add_argument("--seed", type=int, default=None)
    p.add_argument("--duration", type=float, default=None, help="simulated time of each flight, s")
    p.add_argument("--out", default=None, help="output folder (default out/<name>/compare)")
    p.set_defaults(func=run)


def _split(s: str) -> list[str]:
    return [x.strip() for x in s.split(",") if x.strip()]


def run(args: argparse.Namespace) -> int:
    """Plan once, fly each, tabulate; exit 1 when a flight failed."""
    import radarfly as rf
    from radarfly.campaign.compare import (
        compare,
        overlay_figure,
        parse_entries,
        with_disturbance,
        write_tables,
    )
    from radarfly.commands._console import RunProgress, plan_budget
    from radarfly.planning.budget import with_work_budget
    from radarfly.scenario import load_scenario

    scn = with_work_budget(load_scenario(args.scenario))  # a comparison plans the same on any machine
    if args.disturbed:
        scn = with_disturbance(scn)
    if args.seed is not None and args.seed < 0:
        raise ScenarioError("--seed", f"must be >= 0, got {args.seed}")
    if args.duration is not None and not (math.isfinite(args.duration) and 0.0 < args.duration <= 1.0e4):
        raise ScenarioError("--duration", f"must be a number of seconds in (0, 1e4], got {args.duration}")
    controllers, ablations = _split(args.controllers), _split(args.ablate)
    entries = parse_entries(controllers, ablations)  # validate names before planning
    console = Console()
    out = Path(args.out) if args.out else Path("out") / scn.name / "compare"
    from radarfly.pipeline import mission_plan

    world = rf.World.from_scenario(scn)
    with RunProgress(console) as bar:
        with bar.planning(scn.name, scn.planner.backend, *plan_budget(scn)):
            # rf.plan, or against the radars known at take-off when some appear or move
            plan = mission_plan(scn, seed=args.seed, world=world)
        bar.overall(len(entries), "flights")

        flown = 0

        def hook(label: str) -> Callable[[float, float], None]:
            nonlocal flown
            if flown:
                bar.advance()
            flown += 1
            return bar.flight(label)

        comp = compare(
            scn,
            controllers,
            ablations=ablations,
            seed=args.seed,
            plan=plan,
            world=world,
            duration=args.duration,
            progress=hook,
        )
    out.mkdir(parents=True, exist_ok=True)
    md, path_csv = write_tables(comp, out)
    fig = overlay_figure(
        comp,
        out / "tracking_error_overlay.png",
        title=f"{scn.name}: tracking error and radar margin, same plan and seeded disturbances",
    )
    console.print(
        comparison_table(comp, f"{scn.name}: same plan ({comp.plan.length:.0f} m), seed {comp.seed}")
    )
    for note in comp.notes():
        console.print(f"[dim]note:[/dim] {escape(note)}")
    failed = 0
    for e in comp.entries:
        m = e.result.metrics
        if not e.result.ok:
            failed += 1
            console.print(f"[red]failed[/red]: {escape(e.label)}: {escape(e.result.status)}")
        if m.get("detected_steps", 0):
            console.print(
                f"[red]warning[/red]: {escape(e.label)} was detected on {m['detected_steps']} steps"
            )
        if m.get("qp_infeasible_steps", 0):
            console.print(
                f"[yellow]warning[/yellow]: {escape(e.label)} had {m['qp_infeasible_steps']} "
                "infeasible QP steps"
            )
        slack = int((e.result.log.cbf_slack > 0).sum())
        if slack:
            console.print(f"[yellow]warning[/yellow]: {escape(e.label)} used CBF slack on {slack} steps")
        if e.result.ok and not m.get("reached_goal", False):
            console.print(f"[yellow]warning[/yellow]: {escape(e.label)} did not reach the goal")
    console.print(f"outputs: {md}, {path_csv}, {fig}")
    return 1 if failed else 0


def comparison_table(comp: object, title: str) -> Table:
    """Build the terminal table: the key metrics as rows, one column per entry (fits 80 columns)."""
    from radarfly.sim.metrics import UNBOUNDED_M

    entries = comp.entries  # type: ignore[attr-defined]
    t = Table(title=title)
    t.add_column("metric", no_wrap=True)
    for e in entries:
        t.add_column(escape(e.label), justify="right", overflow="fold")
    t.add_row("status", *("ok" if e.result.ok else f"[red]{escape(e.result.status)}[/red]" for e in entries))
    t.add_row("CBF filter", *("yes" if e.cbf else "[yellow]no[/yellow]" for e in entries))
    for header, key, fmt in _TABLE:
        cells = []
        for e in entries:
            v = e.result.metrics.get(key)
            if isinstance(v, bool):
                cells.append("yes" if v else "[yellow]no[/yellow]")
            elif key == "min_radar_margin_m" and isinstance(v, float) and v >= UNBOUNDED_M:
                cells.append("none in sight")
            elif key == "detected_steps" and v:
                cells.append(f"[red]{v}[/red]")
            else:
                cells.append(fmt.format(v))
        t.add_row(escape(header), *cells)
    return t
