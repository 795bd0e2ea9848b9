"""``radarfly export`` on ridge placed on the globe: the time beyond planning (target <= 2 s).

Setup: ``scenarios/ridge_geo.toml`` (ridge at DESIGN.md's Knoxville origin), its own planner budget, seeds
0-4. Each seed is planned once through :func:`radarfly.pipeline.prepare_mission` (what ``radarfly fly``
and ``radarfly export`` do), then :func:`radarfly.export.planned.planned_route` (dense spline, straight
legs refined at 2 m against bounds, clearance and detection, conversion to WGS84) and the four writers are
timed on it, median of 3 repeats each.

Run: ``.venv/bin/python benchmarks/export.py`` (writes ``benchmarks/results/export.json``).
"""

from __future__ import annotations

import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))  # for _report when run as a script

from _report import ROOT, section, table, time_call, write_results  # noqa: E402
from radarfly.export.planned import FORMATS, planned_route, write_route  # noqa: E402
from radarfly.pipeline import prepare_mission  # noqa: E402
from radarfly.scenario import load_scenario  # noqa: E402

SEEDS = (0, 1, 2, 3, 4)
REPEATS = 3


def main() -> None:
    scn = load_scenario(ROOT / "scenarios" / "ridge_geo.toml")
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for seed in SEEDS:
            t0 = time.perf_counter()
            prep = prepare_mission(scn, seed=seed)
            plan_s = time.perf_counter() - t0
            t0 = time.perf_counter()
            planned_route(prep)  # the first call: for seed 0 also pyproj's import and transformer
            first_s = time.perf_counter() - t0
            route_s = float(np.median(time_call(lambda p=prep: planned_route(p), repeats=REPEATS)))
            planned = planned_route(prep)
            write_s = float(
                np.median(
                    time_call(
                        lambda pl=planned: [write_route(pl, f, Path(tmp) / f"m.{f}") for f in FORMATS],
                        repeats=REPEATS,
                    )
                )
            )
            rows.append((seed, plan_s, first_s, route_s, write_s, len(planned.route), planned.dense_points))
    beyond = [max(f, r) + w / len(FORMATS) for _s, _p, f, r, w, _n, _d in rows]
    what = (
        f"`radarfly export` of `scenarios/ridge_geo.toml` (ridge on the globe), planner budget "
        f"{scn.planner.time_budget_s:g} s, seeds {SEEDS[0]}-{SEEDS[-1]}, medians of {REPEATS} repeats: the "
        "time it adds to the plan (target <= 2 s). Route: `planned_route` (the spline sampled every <= 0.5 m, "
        "straight legs refined at 2 m against bounds, clearance and detection, conversion to WGS84); write: "
        "the waypoints, .plan, KML and GeoJSON files; beyond planning: the slower of the first and the median "
        "route, plus one format."
    )
    sec = section(
        "export",
        "Export",
        what,
        tables=[
            table(
                [
                    "seed",
                    "plan + world, s",
                    "route, first call, s",
                    "route, s",
                    "write, 4 formats, s",
                    "beyond planning, s",
                    "waypoints",
                    "dense points",
                ],
                [
                    [s, round(p, 2), round(f, 3), round(r, 3), round(w, 3), round(b, 3), n, d]
                    for (s, p, f, r, w, n, d), b in zip(rows, beyond, strict=True)
                ],
            )
        ],
        figures={
            "beyond planning, median, s": round(float(np.median(beyond)), 3),
            "beyond planning, worst, s": round(max(beyond), 3),
        },
    )
    write_results("export", [sec])


if __name__ == "__main__":
    main()
