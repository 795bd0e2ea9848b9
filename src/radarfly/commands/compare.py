"""``radarfly compare SCENARIO --controllers a,b,c [--ablate cbf,adaptation]``."""

from __future__ import annotations

import argparse
from pathlib import Path

from rich.console import Console
from rich.table import Table


def register(sub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    """Add the ``compare`` parser."""
    p = sub.add_parser("compare", help="fly several controllers on the same plan and disturbances")
    p.add_argument("scenario")
    p.add_argument("--controllers", default="lpv-mpc-itasmc,pid,lqr", help="comma-separated names")
    p.add_argument("--ablate", default="", help="comma-separated ablations of the cascade: cbf, adaptation")
    p.add_argument("--seed", type=int, default=None)
    p.add_argument("--out", default=None, help="output folder (default out/<name>/compare)")
    p.set_defaults(func=run)


def _split(s: str) -> list[str]:
    return [x.strip() for x in s.split(",") if x.strip()]


def run(args: argparse.Namespace) -> int:
    """Plan once, fly each, tabulate."""
    from radarfly.compare import compare, overlay_figure, parse_entries, write_tables
    from radarfly.scenario import load_scenario

    scn = load_scenario(args.scenario)
    parse_entries(_split(args.controllers), _split(args.ablate))  # validate names before planning
    console = Console()
    out = Path(args.out) if args.out else Path("out") / scn.name / "compare"
    out.mkdir(parents=True, exist_ok=True)
    with console.status("planning and flying...") as status:
        comp = compare(scn, _split(args.controllers), ablations=_split(args.ablate), seed=args.seed,
                       progress=lambda label: status.update(f"flying {label}..."))
    md, path_csv = write_tables(comp, out)
    fig = overlay_figure(comp, out / "tracking_error_overlay.png")
    t = Table(title=f"{scn.name}: same plan ({comp.plan.length:.0f} m), same seed")
    cols = ["rmse_pos_m", "max_err_pos_m", "detected_steps", "min_radar_margin_m", "exposure_integral",
            "control_effort", "step_time_median_us", "reached_goal"]
    t.add_column("controller")
    t.add_column("status")
    for c in cols:
        t.add_column(c.replace("_", " "), justify="right")
    for r in comp.rows():
        t.add_row(r["controller"], r["status"], *[_cell(r[c]) for c in cols])
    console.print(t)
    for e in comp.entries:
        m = e.result.metrics
        if m.get("detected_steps", 0):
            console.print(f"[red]warning[/red]: {e.label} was detected on {m['detected_steps']} steps")
        if m.get("qp_infeasible_steps", 0):
            console.print(f"[yellow]warning[/yellow]: {e.label} had {m['qp_infeasible_steps']} infeasible QP steps")
    console.print(f"tables: {md}, {path_csv}; figure: {fig}")
    return 0


def _cell(v: object) -> str:
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, float):
        return f"{v:.4g}"
    return str(v)
