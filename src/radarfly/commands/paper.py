"""``radarfly paper [--quick] [--out docs/results.md] [--img DIR] [--seeds N] [--jobs N]``.

Regenerates ``docs/results.md`` and its figures (``docs/img/paper_*``): the paper's simulation section
measured on three radar layouts (:mod:`radarfly.experiments`, written by
:mod:`radarfly.report.results_md`). The full run takes several minutes; ``--quick``
cuts every flight to a few seconds (a test of the pipeline, written to ``out/paper-quick/`` by default).
"""

from __future__ import annotations

import argparse
from pathlib import Path

from rich.console import Console
from rich.markup import escape
from rich.table import Table

from radarfly.errors import ScenarioError


def register(sub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    """Add the ``paper`` parser."""
    p = sub.add_parser("paper", help="regenerate docs/results.md: the paper's simulation section, measured")
    p.add_argument("--quick", action="store_true", help="reduced run (short flights, one seed) for tests")
    p.add_argument(
        "--out",
        default=None,
        help="results file (default docs/results.md; with --quick out/paper-quick/results.md)",
    )
    p.add_argument("--img", default=None, help="figure folder (default: img/ beside the results file)")
    p.add_argument("--scenarios", default="scenarios", help="folder of the layouts' scenario files")
    p.add_argument("--seeds", type=int, default=3, help="seeds of the disturbed condition (default 3)")
    p.add_argument("--jobs", type=int, default=1, help="worker processes (default 1: cleanest step times)")
    p.add_argument(
        "--no-tuned",
        action="store_true",
        help="skip the tuned/untuned evaluation and the agile set (radarfly.experiments.tuned / .agile)",
    )
    p.add_argument(
        "--eval-seeds", type=int, default=None, help="seeds of the tuned evaluation (default 20; quick 2)"
    )
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Run the experiment, write the document, print the headline."""
    from radarfly.commands._console import RunProgress
    from radarfly.experiments import CONDITIONS, CONTROLLERS, LAYOUTS, run_paper, summarise
    from radarfly.report.results_md import write_results

    if not 1 <= args.seeds <= 100:
        raise ScenarioError("--seeds", f"must be in [1, 100], got {args.seeds}")
    if args.eval_seeds is not None and not 2 <= args.eval_seeds <= 1000:
        raise ScenarioError("--eval-seeds", f"must be in [2, 1000], got {args.eval_seeds}")
    if not 1 <= args.jobs <= 64:
        raise ScenarioError("--jobs", f"must be in [1, 64], got {args.jobs}")
    folder = Path(args.scenarios)
    missing = [lay.file for lay in LAYOUTS if not (folder / lay.file).is_file()]
    if missing:
        raise ScenarioError("--scenarios", f"{folder} lacks {', '.join(missing)}")
    out = (
        Path(args.out)
        if args.out
        else (Path("out/paper-quick/results.md") if args.quick else Path("docs/results.md"))
    )
    console = Console()
    with RunProgress(console) as bar:
        result = run_paper(
            folder,
            quick=args.quick,
            seeds=args.seeds,
            jobs=args.jobs,
            feedback=bar,
            tuned=not args.no_tuned,
            eval_seeds=args.eval_seeds,
        )
    with console.status("writing figures and results..."):
        files = write_results(result, out, args.img)
    t = Table(
        title=f"radarfly paper{' --quick' if args.quick else ''}: position RMSE \\[m] (disturbed: mean)"
    )
    t.add_column("layout")
    t.add_column("condition")
    for cbf in (True, False):
        for name in CONTROLLERS:
            t.add_column(f"{name}{'' if cbf else ' -cbf'}", justify="right")
    for lr in result.layouts:
        for cond in CONDITIONS:
            cells = []
            for cbf in (True, False):
                for name in CONTROLLERS:
                    s = summarise(
                        result.select(layout=lr.layout.name, condition=cond, controller=name, cbf=cbf)
                    )
                    cells.append("-" if s is None else f"{s.rmse:.3g}")
            t.add_row(lr.layout.name, cond, *cells)
    console.print(t)
    detected = sum(r.metrics["detected_steps"] for r in result.records if r.cbf)
    failed = [r for r in result.records if r.status != "ok"]
    console.print(
        f"{len(result.records) + len(result.sensitivity)} flights in {result.wall_s / 60:.1f} min; "
        f"detected steps through the CBF: {detected}; failed flights: {len(failed)}"
    )
    for r in failed:
        console.print(
            f"[red]failed[/red]: {r.layout} {r.condition} s{r.seed} {r.controller}: {escape(r.status)}"
        )
    console.print(
        f"results: {files[0]} ({len(files) - 1} figures in {files[1].parent if len(files) > 1 else '-'})"
    )
    return 0
