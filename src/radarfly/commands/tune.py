"""``radarfly tune --controller NAME [--scenario S] [--seed N] [--budget N] --out gains.toml``.

Tunes the controller's design knobs (:mod:`radarfly.tuning`) with a seeded differential evolution on the
training set (a helix, a figure-eight and a step under the disturbed condition, plus a noise-only hover)
under the limits every controller shares, shows the progress, and writes the best ``[controller]`` table,
its knobs as ratios to the controller's derived design (``position.bandwidth_scale``,
``<table>.bandwidth_position_scale``...), so the design's lag derating and airframe scaling apply on top.
The scenario, when given, supplies the airframe and the base ``[controller]`` table (rates, preset).
"""

from __future__ import annotations

import argparse

from radarfly.errors import ScenarioError


def register(sub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    """Add the ``tune`` parser."""
    from radarfly.tuning.optimise import DEFAULT_BUDGET

    p = sub.add_parser("tune", help="tune a controller's design parameters; write a [controller] table")
    p.add_argument("--controller", required=True, help="lpv-mpc-itasmc, pid or lqr")
    p.add_argument("--scenario", default=None, help="scenario file: its airframe and [controller] table")
    p.add_argument("--seed", type=int, default=0, help="seed of the optimiser and the disturbance draws")
    p.add_argument(
        "--budget", type=int, default=DEFAULT_BUDGET, help=f"candidate flights (default {DEFAULT_BUDGET})"
    )
    p.add_argument("--out", required=True, help="TOML file to write the [controller] table to")
    p.add_argument(
        "--batch",
        type=int,
        default=None,
        help="flights flown together in lockstep (default 64; 0: one at a time, the same result)",
    )
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Tune, show the progress and the result, write the table."""
    from rich.console import Console
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn
    from rich.table import Table

    from radarfly.sim.batch import DEFAULT_BATCH
    from radarfly.tuning.objective import Evaluation
    from radarfly.tuning.optimise import tune, write_gains
    from radarfly.tuning.space import TUNABLE
    from radarfly.vehicle import VehicleParams

    if args.controller not in TUNABLE:
        raise ScenarioError("--controller", f"must be one of {list(TUNABLE)}, got {args.controller!r}")
    if not 0 <= args.seed < 2**32:
        raise ScenarioError("--seed", f"must be in [0, 2^32), got {args.seed}")
    if not 1 <= args.budget <= 100_000:
        raise ScenarioError("--budget", f"must be in [1, 100000], got {args.budget}")
    if args.batch is not None and args.batch < 0:
        raise ScenarioError("--batch", f"must be >= 0 (0: one flight at a time), got {args.batch}")
    batch = DEFAULT_BATCH if args.batch is None else (args.batch or None)
    params, base, source = VehicleParams(), {}, "reference airframe, default [controller] table"
    if args.scenario:
        import radarfly as rf
        from radarfly.scenario import vehicle_params

        scn = rf.load_scenario(args.scenario)
        params, base, source = vehicle_params(scn), scn.controller.model_dump(), f"scenario {args.scenario}"
    console = Console()
    with Progress(
        TextColumn("[bold]tune {task.fields[name]}"),
        BarColumn(),
        MofNCompleteColumn(),
        TextColumn("best {task.fields[best]}"),
        TimeElapsedColumn(),
        console=console,
    ) as bar:
        task = bar.add_task("tune", total=None, name=args.controller, best="-")

        def progress(done: int, total: int, latest: Evaluation, best: Evaluation) -> None:
            bar.update(
                task,
                completed=done,
                total=max(total, done),
                best=f"{best.cost:.4g} m (RMSE {best.rmse:.4g}, jitter {best.jitter:.3g})",
            )

        result = tune(
            args.controller,
            params=params,
            base=base,
            seed=args.seed,
            budget=args.budget,
            progress=progress,
            batch=batch,
        )
    t = Table(title=f"radarfly tune {args.controller} (seed {args.seed}, {result.evaluations} candidates)")
    for col in ("", "cost [m]", "RMSE [m]", "tilt [deg]", "saturation", "jitter", "effort"):
        t.add_column(col, justify="right")
    for label, ev in (("untuned", result.untuned), ("tuned", result.best)):
        t.add_row(
            label,
            f"{ev.cost:.4g}",
            f"{ev.rmse:.4g}",
            f"{ev.tilt_deg:.3g}",
            f"{ev.saturation:.3g}",
            f"{ev.jitter:.3g}",
            f"{ev.effort:.3g}",
        )
    console.print(t)
    for knob, v in zip(result.space.knobs, result.x, strict=True):
        console.print(
            f"  {knob.name} = {v:.4g}  (untuned {knob.default:.4g}, bounds [{knob.lo:.4g}, {knob.hi:.4g}])"
        )
    path = write_gains(result, args.out, comment=source)
    console.print(f"written: {path}")
    return 0
