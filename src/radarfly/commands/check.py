"""``radarfly check SCENARIO``: validate, print the world, the estimates and the radars, write a top view.

Whether the airframe can fly the trajectory's ``v_max`` / ``a_max``: the tilt and thrust needed against
those available (:func:`radarfly.control.feasibility.mission_feasibility`), one line each.

The estimates (:func:`radarfly.scenario.estimates.estimate`): planning memory, the time to build the
line-of-sight tables from cold and the flight's plant steps and wall time; an input beyond the machine's means
is refused by the loader in one line naming the field and its estimate.

Validation is :func:`radarfly.load_scenario`'s, the ``[controller]`` table included: it is checked against
the controller the scenario names (its registered settings schema; a sub-table of another registered
controller by that controller's schema), so a scenario that passes ``check`` builds its controller.
Errors: one line, exit 2.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
from rich.console import Console
from rich.table import Table

from radarfly.control.feasibility import mission_feasibility
from radarfly.scenario import load_scenario, vehicle_params
from radarfly.scenario.estimates import estimate


def register(sub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    """Add the ``check`` parser."""
    p = sub.add_parser("check", help="validate a scenario and draw its top view")
    p.add_argument("scenario", help="scenario TOML file")
    p.add_argument("--out", default=None, help="output folder for the PNG (default out/<name>)")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Validate, tabulate, draw."""
    from radarfly.report.topview import top_view_figure
    from radarfly.world import World

    scn = load_scenario(args.scenario)
    world = World.from_scenario(scn)
    console = Console()
    b = world.bounds
    start, goal = scn.start_goal_absolute()
    t = Table(title=f"scenario '{scn.name}' ({args.scenario})")
    t.add_column("item")
    t.add_column("value")
    t.add_row("bounds [m]", f"x {b[0].tolist()}  y {b[1].tolist()}  z {b[2].tolist()}")
    t.add_row("terrain", f"{scn.terrain.kind}, max height {world.terrain.max_height():.1f} m")
    t.add_row("start (abs) [m]", np.array2string(start, precision=1))
    t.add_row("goal (abs) [m]", np.array2string(goal, precision=1))
    t.add_row("straight-line distance [m]", f"{np.linalg.norm(goal - start):.1f}")
    t.add_row("clearance / margin [m]", f"{scn.mission.clearance} / {scn.mission.margin}")
    # load_scenario checked [controller] by the named controller's schema (and each other table by its owner)
    tables = sorted(k for k, v in scn.controller.model_dump().items() if isinstance(v, dict))
    t.add_row("controller", f"{scn.controller.name}, settings checked ({', '.join(tables) or 'defaults'})")
    # Can the airframe fly the trajectory limits: tilt and thrust needed against available (one line each)
    params = vehicle_params(scn)
    feas = mission_feasibility(
        params, scn.controller.model_dump(), scn.trajectory.v_max, scn.trajectory.a_max, scn.disturbance
    )
    tw = 4.0 * params.ct * params.omega_max**2 / params.hover_thrust
    t.add_row(
        "airframe",
        f"{scn.vehicle.preset or 'reference'}, {params.frame} frame, {params.mass:g} kg, TW {tw:.2f}",
    )
    for item, value in feas.lines():
        t.add_row(item, value)
    # Estimates from stated per-unit costs (radarfly.scenario.estimates; docs/planner.md, "Estimates and
    # refusals")
    for item, value in estimate(scn, world).lines():
        t.add_row(item, value)
    console.print(t)
    rt = Table(title="radars")
    for col in (
        "name",
        "x [m]",
        "y [m]",
        "antenna z [m]",
        "range [m]",
        "Pd at range",
        "Pfa",
        "SNR at range [dB]",
    ):
        rt.add_column(col)
    for r in world.radars:
        ax, ay, az = r.antenna
        rt.add_row(
            r.name,
            f"{ax:.1f}",
            f"{ay:.1f}",
            f"{az:.1f}",
            f"{r.coverage_radius:.1f}",
            f"{r.pd_at_range:.3f}",
            f"{r.pfa:.1e}",
            f"{10 * np.log10(r.snr_at_range):.2f}",
        )
    console.print(rt)
    out = Path(args.out) if args.out else Path("out") / scn.name
    out.mkdir(parents=True, exist_ok=True)
    png = out / f"{scn.name}_top.png"
    top_view_figure(world, scn, str(png))
    console.print(f"[green]valid[/green]; top view written to {png}")
    return 0
