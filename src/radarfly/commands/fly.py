"""``radarfly fly SCENARIO [--controller NAME] [--trajectory helix|figure8|step|hover]``: fly, log, plot.

Writes ``DIR/log.csv`` (or ``log.parquet`` with ``--format parquet``), ``DIR/metrics.json`` and the paper's
figures 7-11 as PNG into ``DIR`` (default ``out/<scenario>/<controller>-<trajectory>``), and prints a summary.
Without ``--trajectory`` the mission is planned (``rf.plan``) and flown through the CBF filter.
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

from rich.console import Console
from rich.table import Table

from radarfly.errors import ScenarioError

_TRAJECTORIES = ("helix", "figure8", "step", "hover")


def register(sub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    """Add the ``fly`` parser."""
    p = sub.add_parser(
        "fly", help="fly a scenario (planned mission or a built-in reference), log and plot it"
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
    p.add_argument("--out", default=None, help="output folder")
    p.add_argument("--format", choices=("csv", "parquet"), default="csv", help="log file format")
    p.add_argument("--no-figures", action="store_true", help="skip the PNG figures")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Fly and write the outputs; exit code 0 when the flight is ok, 1 when it failed."""
    from radarfly.references import builtin_reference
    from radarfly.report.flight_figures import flight_figures
    from radarfly.scenario import load_scenario
    from radarfly.sim import fly

    scn = load_scenario(args.scenario)
    if args.duration is not None and not (math.isfinite(args.duration) and 0.0 < args.duration <= 1.0e4):
        raise ScenarioError("--duration", f"must be a number of seconds in (0, 1e4], got {args.duration}")
    if args.duration is not None and args.trajectory is None:
        raise ScenarioError("--duration", "only applies to a built-in --trajectory")
    controller = args.controller or scn.controller.name
    traj = builtin_reference(args.trajectory, args.duration) if args.trajectory else None
    result = fly(scn, controller, seed=args.seed, trajectory=traj)
    label = f"{controller}-{args.trajectory or 'mission'}"
    out = Path(args.out) if args.out else Path("out") / scn.name / label
    out.mkdir(parents=True, exist_ok=True)
    log_path = result.log.save(out / f"log.{args.format}")
    (out / "metrics.json").write_text(
        json.dumps({"status": result.status, "controller": controller, **result.metrics}, indent=2) + "\n"
    )
    figures = [] if args.no_figures or len(result.log) < 2 else flight_figures(result.log, out, label=label)

    console = Console()
    table = Table(title=f"{scn.name}: {label} ({result.status})")
    table.add_column("metric")
    table.add_column("value", justify="right")
    for key, value in result.metrics.items():
        shown = f"{value:.4g}" if isinstance(value, float) else str(value)
        table.add_row(key, shown)
    console.print(table)
    console.print(f"log: {log_path}; metrics: {out / 'metrics.json'}; {len(figures)} figures in {out}")
    if not result.ok:
        console.print(f"[red]flight failed:[/red] {result.status}")
        return 1
    return 0
