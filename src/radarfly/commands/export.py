"""``radarfly export SCENARIO --format {waypoints,plan,kml,geojson} --out PATH [--seed N] [--budget S]``.

Plans exactly as ``radarfly fly`` would for that seed (:func:`radarfly.pipeline.prepare_mission`), turns
the planner's spline into waypoints whose straight legs are valid (every leg sampled at <= 2 m against the
bounds, the clearance and detection with the mission's margin, refined until it passes:
:func:`radarfly.export.planned.planned_route`) and writes them on the globe:

* ``waypoints``: MAVLink mission text ``QGC WPL 110`` (row 0 home, the ground under the start);
* ``plan``: a QGroundControl ``.plan``;
* ``kml``: the route and each radar's coverage, for Google Earth;
* ``geojson``: the same for QGIS.

It needs a ``[geo]`` table (exit 2 with one line otherwise). Exit 1 when planning fails or the spline
itself fails the leg test somewhere (one line naming the place).

With radars that appear or move the exported route is the take-off plan (``radarfly fly``'s:
the radars known at take-off, movers time-indexed); one line per pop-up or mover says whether the route
meets it (:func:`radarfly.planning.picture.picture_lines`). ``--all-threats`` exports the plan against every
radar as if on and standing from take-off (docs/planner.md).
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from radarfly.errors import RadarflyError

FORMATS = ("waypoints", "plan", "kml", "geojson")  # radarfly.export.planned.FORMATS, without importing it


class ExportError(RadarflyError):
    """The planned spline fails the straight-leg test at some point (no waypoints can fix it)."""


def register(sub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    """Add the ``export`` parser."""
    p = sub.add_parser(
        "export", help="plan a geographic scenario and write its waypoints for an autopilot or a GIS"
    )
    p.add_argument("scenario", help="scenario TOML file with a [geo] table")
    p.add_argument("--format", choices=FORMATS, required=True, help="output format")
    p.add_argument("--out", required=True, help="output file")
    p.add_argument("--seed", type=int, default=None, help="planner seed (default: the scenario's)")
    p.add_argument(
        "--budget", type=float, default=None, help="planning time budget, s (default: the scenario's)"
    )
    p.add_argument(
        "--all-threats",
        action="store_true",
        help="plan against every radar as if on and standing still from take-off (default: the radars"
        " known at take-off, as radarfly fly; pop-ups are listed, not avoided)",
    )
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Plan, refine the legs, write the file, print one summary line; 0 on success."""
    from radarfly.commands._console import check_budget_and_seed
    from radarfly.export import LegRefinementError
    from radarfly.export.planned import planned_route, require_geo, write_route
    from radarfly.pipeline import prepare_mission
    from radarfly.planning.picture import picture_lines, static_picture
    from radarfly.planning.timed import threats_present
    from radarfly.scenario import load_scenario

    check_budget_and_seed(args)
    scn = load_scenario(args.scenario)
    require_geo(scn)  # before planning: a plain scenario fails at once
    if args.all_threats:
        scn = static_picture(scn)
    t0 = time.perf_counter()
    # the same call radarfly fly makes (its budget: the scenario's unless --budget)
    prep = prepare_mission(scn, seed=args.seed, time_budget_s=args.budget)
    t1 = time.perf_counter()
    try:
        planned = planned_route(prep)
    except LegRefinementError as exc:
        raise ExportError(f"export failed: {exc}") from None
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    write_route(planned, args.format, out)
    t2 = time.perf_counter()
    print(
        f"{out}: {len(planned.route)} waypoints ({args.format}), {scn.name} seed {prep.seed}; "
        f"planned in {t1 - t0:.2f} s, legs refined and written in {t2 - t1:.2f} s"
    )
    if prep.world is not None and threats_present(prep.world):
        for line in picture_lines(prep.world, prep.trajectory, float(scn.mission.margin)):
            print(line)
    return 0
