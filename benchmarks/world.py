"""World queries: points per second of ``detected`` and ``exposure`` against the exact ray-march LOS.

Setup: a synthetic 200 x 200 DEM (5 m cells, 1 km square, seeded Gaussian hills plus 1 m roughness), five
radars with ranges 200-250 m, 1e5 random points from the ground to 120 m above it. ``detected`` and
``exposure`` use the radars' horizon tables; the baseline answers ``detected`` with the exact ray march
(:func:`radarfly.world.line_of_sight`, samples every min(2 m, cell/4)) for the same radars, on a subset.

Run: ``.venv/bin/python benchmarks/world.py`` (writes ``benchmarks/results/world.json``).
"""

from __future__ import annotations

import dataclasses
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))  # for _report when run as a script

from _report import section, table, time_call, write_results  # noqa: E402
from radarfly.planning.risk import RiskCost  # noqa: E402
from radarfly.planning.validity import ValidityChecker  # noqa: E402
from radarfly.world import Radar, Terrain, World, line_of_sight  # noqa: E402

N_POINTS = 100_000
N_EXACT = 5_000  # the ray march is far slower: time it on a subset
REPEATS = 7


def synthetic_dem(seed: int = 0, n: int = 200, cell: float = 5.0) -> Terrain:
    rng = np.random.default_rng(seed)
    gx, gy = np.meshgrid(np.arange(n) * cell, np.arange(n) * cell)
    z = rng.normal(0.0, 1.0, gx.shape)
    for _ in range(14):
        x0, y0 = rng.uniform(0.0, n * cell, 2)
        z += rng.uniform(30.0, 100.0) * np.exp(
            -((gx - x0) ** 2 + (gy - y0) ** 2) / (2 * rng.uniform(30, 90) ** 2)
        )
    return Terrain.from_grid(z - z.min(), cell)


def build_world(seed: int = 0) -> World:
    rng = np.random.default_rng(seed + 1)
    radars = [
        Radar(f"R{i + 1}", *rng.uniform(150.0, 850.0, 2), coverage_radius=float(rng.uniform(200.0, 250.0)))
        for i in range(5)
    ]
    return World(synthetic_dem(seed), radars, [[0.0, 1000.0], [0.0, 1000.0], [0.0, 250.0]])


def random_points(world: World, n: int, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    x, y = rng.uniform(0.0, 1000.0, n), rng.uniform(0.0, 1000.0, n)
    return np.column_stack([x, y, world.terrain.height(x, y) + rng.uniform(0.0, 120.0, n)])


def detected_exact(world: World, points: np.ndarray) -> np.ndarray:
    """``World.detected`` with the exact ray march in place of the horizon tables."""
    out = np.zeros(len(points), dtype=bool)
    for radar in world.radars:
        idx = np.flatnonzero(~out & (radar.distance(points) <= radar.coverage_radius))
        out[idx] = line_of_sight(world.terrain, radar.antenna, points[idx])
    return out


def main() -> None:
    t0 = time.perf_counter()
    world = build_world()
    for radar in world.radars:
        assert radar.horizon is not None
        _ = radar.horizon.slope  # build the tables now, outside the timed queries
    build_s = time.perf_counter() - t0
    table_shape = world.radars[0].horizon.slope.shape if world.radars[0].horizon is not None else None

    points = random_points(world, N_POINTS, seed=2)
    subset = points[:N_EXACT]
    no_masking = world.with_masking(False)
    t_det = float(np.median(time_call(lambda: world.detected(points), repeats=REPEATS)))
    t_exp = float(np.median(time_call(lambda: world.exposure(points), repeats=REPEATS)))
    t_open = float(np.median(time_call(lambda: no_masking.detected(points), repeats=REPEATS)))
    t_fast_sub = float(np.median(time_call(lambda: world.detected(subset), repeats=REPEATS)))
    t_exact_sub = float(np.median(time_call(lambda: detected_exact(world, subset), repeats=3)))
    agree = float(np.mean(world.detected(subset) == detected_exact(world, subset)))
    # Line of sight alone, for every (point, radar) pair within the exposure range (the table's reach).
    pairs = [(r, subset[r.distance(subset) <= r.exposure_range]) for r in world.radars]
    n_pairs = sum(len(p) for _r, p in pairs)
    t_los_table = float(np.median(time_call(lambda: [r.visible(p) for r, p in pairs], repeats=REPEATS)))
    t_los_exact = float(
        np.median(
            time_call(lambda: [line_of_sight(world.terrain, r.antenna, p) for r, p in pairs], repeats=3)
        )
    )
    same = [r.visible(p) == line_of_sight(world.terrain, r.antenna, p) for r, p in pairs]
    los_agree = float(np.concatenate(same).mean())

    # the exact look of fluctuating radars (farther cut-off: 4.6 R) and the planner's risk rate
    fluct = World(
        world.terrain,
        [dataclasses.replace(r, swerling=1, scan_period=2.0) for r in world.radars],
        world.bounds,
    )
    for radar in fluct.radars:
        _ = radar.horizon.slope if radar.horizon is not None else None
    risks = {}
    for name, w in (("today's radars", world), ("Swerling 1, scan 2 s", fluct)):
        risk = RiskCost(ValidityChecker(w, clearance=0.0, margin=0.0), speed=8.0, continuous_period=0.01)
        risk.rate(points[:100])  # the Swerling-0 table, built once
        risks[name] = float(np.median(time_call(lambda risk=risk: risk.rate(points), repeats=REPEATS)))
    t_exp_f = float(np.median(time_call(lambda: fluct.exposure(points), repeats=REPEATS)))
    checker = ValidityChecker(world, clearance=0.0, margin=0.0)
    t_exp_checker = float(np.median(time_call(lambda: checker.exposure(points), repeats=REPEATS)))

    rate = {
        "detected": N_POINTS / t_det,
        "exposure": N_POINTS / t_exp,
        "exposure, Swerling 1 / scan 2 s (exact look, 4.6 R cut-off)": N_POINTS / t_exp_f,
        "planner exposure (ValidityChecker.exposure)": N_POINTS / t_exp_checker,
        "planner risk rate (RiskCost.rate), today's radars": N_POINTS / risks["today's radars"],
        "planner risk rate, Swerling 1 / scan 2 s": N_POINTS / risks["Swerling 1, scan 2 s"],
        "detected, no masking": N_POINTS / t_open,
        "detected, exact ray march": N_EXACT / t_exact_sub,
    }
    ratio = t_exact_sub / t_fast_sub
    los_ratio = t_los_exact / t_los_table
    what = (
        f"Points per second of the world's queries on a synthetic 200 x 200 DEM (5 m cells, 1 km square) "
        f"with 5 radars of range 200-250 m, {N_POINTS:,} random points from the ground to 120 m above it, "
        f"medians of {REPEATS} repeats; against `detected` answered by the exact ray march (on "
        f"{N_EXACT:,} of the points) in the same run. The risk rows evaluate the exact look model of every "
        'radar within its cut-off and in sight, as the planner\'s `cost = "risk"` does per sample.'
    )
    sec = section(
        "world",
        "World queries",
        what,
        tables=[table(["query", "points / s"], [[f"`{name}`", round(r)] for name, r in rate.items()])],
        figures={
            "horizon tables per radar (azimuths x ranges)": f"{table_shape[0]} x {table_shape[1]}",
            "world and tables built, s": round(build_s, 2),
            "`detected`, tables against the exact ray march: speed-up": round(ratio, 1),
            "`detected`, points on which both agree, %": round(100 * agree, 2),
            f"line of sight alone ({n_pairs:,} pairs within 2.5 R), tables, pairs/s": round(
                n_pairs / t_los_table
            ),
            "line of sight alone, ray march, pairs/s": round(n_pairs / t_los_exact),
            "line of sight alone: speed-up": round(los_ratio, 1),
            "line of sight alone, pairs on which both agree, %": round(100 * los_agree, 2),
        },
    )
    write_results("world", [sec])


if __name__ == "__main__":
    main()
