"""``radarfly campaign``: Monte Carlo over random missions on local processes or Dask, resumable."""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import TYPE_CHECKING, Any

from rich.console import Console
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeRemainingColumn
from rich.table import Table

if TYPE_CHECKING:
    import pyarrow as pa


def register(sub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    """Add the ``campaign`` parser."""
    p = sub.add_parser("campaign", help="Monte Carlo campaign of random missions (resumable)")
    p.add_argument("--n", type=int, required=True, help="number of flights")
    p.add_argument("--seed", type=int, default=0, help="campaign seed; flight i uses (seed, i)")
    p.add_argument("--template", default=None, help="scenario whose world is kept (default: random worlds)")
    p.add_argument("--controller", default="lpv-mpc-itasmc")
    p.add_argument(
        "--threats",
        action="store_true",
        help="also draw pop-ups and moving radars in each mission (encounters scored apart)",
    )
    p.add_argument(
        "--no-replan",
        action="store_true",
        help="with --threats: fly without the online replanner (the safety filter alone)",
    )
    g = p.add_mutually_exclusive_group()
    g.add_argument("--workers", type=int, default=1, help="local worker processes")
    g.add_argument("--dask", default=None, metavar="ADDRESS", help="address of a running Dask scheduler")
    p.add_argument("--out", required=True, help="output folder (resumes what is there)")
    p.add_argument(
        "--batch",
        type=int,
        default=None,
        help="missions a worker flies together in lockstep (default 64; 0: one at a time, same rows)",
    )
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Run the campaign with a progress bar, then print the summary and write the plots.

    ``--dask``: the flights (and the tables each builds) run on that cluster.
    """
    from radarfly.campaign import CampaignSpec, run_campaign, summarize
    from radarfly.campaign.monte_carlo import CAMPAIGN_BATCH
    from radarfly.errors import ScenarioError
    from radarfly.world.table_build import connect_dask

    if args.n <= 0:
        raise ScenarioError("--n", f"must be a positive number of flights, got {args.n}")
    if args.workers <= 0:
        raise ScenarioError("--workers", f"must be >= 1, got {args.workers}")
    if args.batch is not None and args.batch < 0:
        raise ScenarioError("--batch", f"must be >= 0 (0: one mission at a time), got {args.batch}")
    batch = CAMPAIGN_BATCH if args.batch is None else (args.batch or None)
    if args.dask is not None:  # an unreachable scheduler: one line (ScenarioError --dask), before any flight
        connect_dask(args.dask).close()
    console = Console()
    out = Path(args.out)
    with Progress(
        TextColumn("[bold]campaign"),
        BarColumn(),
        MofNCompleteColumn(),
        TimeRemainingColumn(),
        TextColumn("{task.fields[last]}"),
        console=console,
    ) as bar:
        task = bar.add_task("flights", total=args.n, last="")

        def progress(done: int, total: int, row: dict[str, Any]) -> None:
            bar.update(task, completed=done, last=f"#{row['index']} {row['status']}")

        table = run_campaign(
            args.n,
            args.seed,
            out,
            controller=args.controller,
            template=args.template,
            workers=args.workers,
            dask_address=args.dask,
            spec=CampaignSpec(threats=True, replan=not args.no_replan) if args.threats else None,
            progress=progress,
            batch=batch,
        )
    summary = summarize(table)
    (out / "summary.json").write_text(json.dumps(summary, indent=2))
    _print_summary(console, summary, out)
    _plots(table, out)
    return 0 if summary["unhandled_exceptions"] == 0 else 1


def _print_summary(console: Console, s: dict[str, Any], out: Path) -> None:
    t = Table(title=f"campaign summary ({s['flights']} flights)")
    t.add_column("quantity")
    t.add_column("value")
    for k, v in s["status"].items():
        t.add_row(f"status {k}", str(v))
    t.add_row("flights detected / detected steps", f"{s['flights_detected']} / {s['detected_steps_total']}")
    t.add_row("terrain collisions", str(s["terrain_collisions"]))
    t.add_row("unhandled exceptions", str(s["unhandled_exceptions"]))
    t.add_row("reached goal", str(s["reached_goal"]))
    enc = s.get("encounters")
    if enc:  # threats drawn (--threats): the avoidable ones are the target, the unavoidable ones apart
        t.add_row(
            "encounters avoidable / detected / detected steps",
            f"{enc['avoidable']} / {enc['avoidable_detected']} / {enc['avoidable_detected_steps']}",
        )
        exits = enc["time_to_exit_s"]
        spread = (
            f"  time to get out median {exits['median']:.2f} s, max {exits['max']:.2f} s" if exits else ""
        )
        t.add_row("encounters unavoidable", f"{enc['unavoidable']}{spread}")
    for key in ("min_radar_margin_m", "rmse_pos_m", "exposure_integral", "detection_probability"):
        d = s[key]
        if d:
            t.add_row(
                key, f"min {d['min']:.3g}  p5 {d['p5']:.3g}  median {d['median']:.3g}  max {d['max']:.3g}"
            )
    console.print(t)
    console.print(f"results: {out / 'campaign.parquet'}  plots: {out / 'distributions.png'}")


def _plots(table: pa.Table, out: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    rows = [r for r in table.to_pylist() if r["status"] == "ok"]
    if not rows:
        return
    fig, axes = plt.subplots(1, 3, figsize=(12, 3.5), dpi=110)
    for ax, key, label in zip(
        axes,
        ("min_radar_margin_m", "rmse_pos_m", "exposure_integral"),
        ("min radar margin [m]", "position RMSE [m]", "exposure integral [s]"),
        strict=True,
    ):
        vals = np.array([r[key] for r in rows if r.get(key) is not None], dtype=float)
        ax.hist(vals, bins=min(30, max(5, len(vals) // 5)), color="steelblue", edgecolor="k")
        ax.set_xlabel(label)
        ax.set_ylabel("flights")
        if key == "min_radar_margin_m":
            ax.axvline(0.0, color="r", ls="--", label="coverage boundary")
            ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(out / "distributions.png")
    plt.close(fig)
