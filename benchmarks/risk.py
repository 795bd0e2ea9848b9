"""Risk as a budget: length against P(seen), and the plans under ``[mission] max_detection_probability``.

Every world is flown with every radar a surveillance radar that looks once per antenna turn
(``scan_period = 10`` s, 6 rpm) at a steady target (``swerling = 0``). P(seen) is always the exact one of
the plan's spline flown perfectly at the sim's rate, the hover at the goal included
(:func:`radarfly.planning.risk_budget.route_detection`, the flight metric's function).

Section ``limit`` (the default), per world (ridge, jacksboro, the 20 km theatre):

* **the front**: plans on ``planner.cost = "risk"`` at a sweep of weights (0 = the shortest route) and the
  Pareto front of length against P(seen) they span;
* **the constrained plans** at p = 0.5, 0.2, 0.05, 0.01: length, P(seen), plan time (and its ratio to the
  shortest route's plan of the same budget), the plans the search ran, the gap to the best sweep point
  that meets the same p;
* **the flights**: each constrained plan flown with :data:`radarfly.campaign.compare.DISTURBED` (wind, gusts, mass,
  inertia, sensor noise) for ``--seeds`` seeds, its flown P(seen) (the flight metric) against p + 0.01.

Section ``costs`` (``--costs``): the length-, exposure- and risk-optimal plans at each budget of the planner
benchmark, their P(seen).

Every plan of a world has the same seed and time budget (:data:`BUDGETS`); the radars' tables are built
before the timed plans. Run: ``.venv/bin/python benchmarks/risk.py`` (``--worlds ridge jacksboro``,
``--seeds 10``, ``--no-fly theatre``: plan only there, ``--fly-tightest theatre``: fly only the plan of the
least limit met there, ``--quick``: ridge only, 3 seeds; ``--no-write``: print only). Writes
``benchmarks/results/risk.json``.
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))  # for _report when run as a script

import radarfly as rf  # noqa: E402
from _report import ROOT, section, table, write_results  # noqa: E402
from radarfly.campaign.compare import DISTURBED  # noqa: E402
from radarfly.errors import PlanningError  # noqa: E402
from radarfly.pipeline import fly_prepared, prepare_mission  # noqa: E402
from radarfly.planning.risk_budget import RESERVE, route_detection  # noqa: E402
from radarfly.world import World  # noqa: E402

SCAN_PERIOD_S = 10.0
SWERLING = 0
#: The planner's time budget of every plan of a world, s (the constrained search: up to 5 plans of 0.8x).
BUDGETS = {"ridge": 1.0, "jacksboro": 3.0, "theatre": 10.0}
#: The weight sweep of the front, m per nat (0: the shortest route).
WEIGHTS = (0.0, 1e2, 3e2, 1e3, 3e3, 1e4, 3e4, 1e5, 1e6)
LIMITS = (0.5, 0.2, 0.05, 0.01)
#: A flight holds the limit when its P(seen) is at most p + this.
FLOWN_TOLERANCE = 0.01
SEED = 0

# the 'costs' section (the planner's costs at the planner benchmark's budgets)
COST_BUDGETS = (0.5, 1.0, 2.0, 5.0)
COST_SEEDS = (0, 1, 2)
RISK_WEIGHT = 1.0e4
COSTS = {
    "length": {"exposure_weight": 0.0},
    "exposure": {"exposure_weight": 1.0},
    "risk": {"exposure_weight": RISK_WEIGHT, "cost": "risk"},
}


def variant(name: str) -> rf.Scenario:
    """The bundled scenario with every radar at ``scan_period = 10`` s, ``swerling = 0``."""
    scn = rf.load_scenario(ROOT / "scenarios" / f"{name}.toml")
    radars = [{**r.model_dump(), "scan_period": SCAN_PERIOD_S, "swerling": SWERLING} for r in scn.radars]
    return scn.with_updates(radars=radars)


def _world(scn: rf.Scenario) -> tuple[World, float]:
    world = World.from_scenario(scn)
    t0 = time.perf_counter()
    world.prepare_tables(extra=float(scn.mission.margin) + 5.0)
    return world, time.perf_counter() - t0


# ---- section 'limit' ---------------------------------------------------------------------------------


def _weighted(scn: rf.Scenario, weight: float) -> rf.Scenario:
    planner = {"cost": "risk", "exposure_weight": weight} if weight > 0.0 else {"exposure_weight": 0.0}
    return scn.with_updates(planner=planner)


def sweep(scn: rf.Scenario, world: World, budget: float) -> list[dict[str, float]]:
    """One plan per weight of :data:`WEIGHTS`: its length, exact P(seen) and plan time."""
    out = []
    for w in WEIGHTS:
        s = _weighted(scn, w)
        try:
            plan = rf.plan(s, seed=SEED, time_budget_s=budget, world=world)
        except PlanningError:
            out.append({"weight": w, "failed": 1.0})
            continue
        p = route_detection(world, plan.trajectory(s, world), s).p_seen
        out.append({"weight": w, "length": plan.length, "p_seen": p, "time_s": plan.planning_time_s})
        print(
            f"  sweep {w:g}: {plan.length:.0f} m, P(seen) {p:.4g}, {plan.planning_time_s:.2f} s", flush=True
        )
    return out


def front(points: list[dict[str, float]]) -> list[dict[str, float]]:
    """The Pareto front (no other point both shorter and less seen), by P(seen)."""
    ok = [p for p in points if "failed" not in p]
    return sorted(
        (
            p
            for p in ok
            if not any(
                q["length"] <= p["length"]
                and q["p_seen"] <= p["p_seen"]
                and (q["length"] < p["length"] or q["p_seen"] < p["p_seen"])
                for q in ok
            )
        ),
        key=lambda p: p["p_seen"],
    )


def best_within(points: list[dict[str, float]], p: float) -> float:
    """The shortest sweep point with P(seen) <= p, m (nan: none)."""
    lengths = [q["length"] for q in points if "failed" not in q and q["p_seen"] <= p]
    return min(lengths) if lengths else math.nan


def constrained(scn: rf.Scenario, world: World, budget: float, limit: float) -> tuple[dict[str, Any], Any]:
    """The plan under ``limit``: its figures, and the plan (None when the limit cannot be met)."""
    s = scn.with_updates(mission={"max_detection_probability": limit})
    t0 = time.perf_counter()
    try:
        plan = rf.plan(s, seed=SEED, time_budget_s=budget, world=world)
    except PlanningError as exc:
        part = exc.partial if isinstance(exc.partial, dict) else {}
        least = part.get("least")
        return {
            "limit": limit,
            "infeasible": True,
            "time_s": time.perf_counter() - t0,
            "least_p_seen": part.get("p_seen", math.nan),
            "least_length": getattr(least, "length", math.nan),
            "plans": len(part.get("risk_search", [])),
            "message": exc.reason,
        }, None
    info = plan.info
    return {
        "limit": limit,
        "infeasible": False,
        "time_s": plan.planning_time_s,
        "length": plan.length,
        "p_seen": info["p_seen"],
        "weight": info["risk_weight"],
        "plans": len(info["risk_search"]),
        "reserve_met": info["risk_reserve_met"],
    }, (s, plan)


def fly_seeds(s: rf.Scenario, world: World, plan: Any, seeds: int) -> list[float]:
    """The flown P(seen) of ``plan`` with :data:`DISTURBED`, seeds ``0 .. seeds - 1``."""
    flown = s.with_updates(disturbance=dict(DISTURBED))
    traj = plan.trajectory(flown, world)
    out = []
    for seed in range(seeds):
        prep = prepare_mission(flown, seed, world=world, plan=plan, trajectory=traj)
        res = fly_prepared(prep)
        out.append(float(res.metrics["detection_probability"]) if res.ok else math.nan)
    return out


def world_block(name: str, seeds: int, tightest_only: bool = False) -> dict[str, Any]:
    """The sweep, the constrained plans and their flights (``tightest_only``: only the plan of the least
    limit that returned one is flown)."""
    scn = variant(name)
    world, setup = _world(scn)
    budget = BUDGETS[name]
    print(f"{name}: tables {setup:.1f} s; budget {budget:g} s", flush=True)
    points = sweep(scn, world, budget)
    base = next((p for p in points if p["weight"] == 0.0 and "failed" not in p), None)
    plans, returned = [], []
    for limit in LIMITS:
        rec, got = constrained(scn, world, budget, limit)
        rec["sweep_best"] = best_within(points, limit)
        rec["sweep_best_reserve"] = best_within(points, RESERVE * limit)
        rec["time_ratio"] = rec["time_s"] / base["time_s"] if base else math.nan
        rec["flown"] = []
        if got is not None:
            rec["gap"] = rec["length"] / rec["sweep_best"] - 1.0 if rec["sweep_best"] > 0 else math.nan
            on_front = best_within(points, rec["p_seen"])
            rec["front_gap"] = rec["length"] / on_front - 1.0 if on_front > 0 else math.nan
            returned.append((rec, got))
            print(
                f"  p = {limit:g}: {rec['length']:.0f} m, P(seen) {rec['p_seen']:.4g}, "
                f"{rec['time_s']:.1f} s ({rec['time_ratio']:.2f}x), gap {100 * rec['gap']:.1f} %",
                flush=True,
            )
        else:
            print(f"  p = {limit:g}: {rec['message']} ({rec['time_s']:.1f} s)", flush=True)
        plans.append(rec)
    for rec, got in returned[-1:] if tightest_only else returned:
        if not seeds:
            break
        t0 = time.perf_counter()
        rec["flown"] = fly_seeds(got[0], world, got[1], seeds)
        rec["fly_s"] = time.perf_counter() - t0
        rec["held"] = sum(1 for f in rec["flown"] if f <= rec["limit"] + FLOWN_TOLERANCE)
        print(
            f"  p = {rec['limit']:g} flown: {rec['held']}/{seeds} within p + {FLOWN_TOLERANCE:g} "
            f"(max {max(rec['flown']):.4g}) in {rec['fly_s']:.0f} s ({rec['fly_s'] / seeds:.0f} s a flight)",
            flush=True,
        )
    return {"setup_s": setup, "budget_s": budget, "sweep": points, "front": front(points), "plans": plans}


def _fmt(v: float, spec: str = ".3g") -> str:
    return "-" if v is None or (isinstance(v, float) and math.isnan(v)) else format(v, spec)


def limit_section(blocks: dict[str, dict[str, Any]], seeds: int, load: tuple[float, float]) -> dict:
    tables, figures = [], {}
    n_plans = n_ok = n_flown_sets = n_flown_ok = 0
    worst_gap, worst_ratio = -math.inf, 0.0
    for name, b in blocks.items():
        rows = [[_fmt(p["weight"], "g"), _fmt(p.get("length"), ".0f"), _fmt(p.get("p_seen"), ".4g"),
                 _fmt(p.get("time_s"), ".2f"), "yes" if p in b["front"] else ""]
                for p in b["sweep"]]  # fmt: skip
        tables.append(
            table(
                ["weight [m/nat]", "length [m]", "P(seen)", "plan [s]", "on the front"],
                rows,
                f"{name}: the weight sweep (budget {b['budget_s']:g} s, seed {SEED})",
            )  # fmt: skip
        )
        rows = []
        for r in b["plans"]:
            if r["infeasible"]:
                rows.append([f"{r['limit']:g}", "none", _fmt(r["least_p_seen"], ".4g"), _fmt(r["time_s"], ".1f"),
                             _fmt(r["time_ratio"], ".2f"), r["plans"], _fmt(r["sweep_best"], ".0f"), "-", "-", "-",
                             f"least P(seen) {r['least_p_seen']:.3g} ({r['least_length']:.0f} m)"])  # fmt: skip
                continue
            n_plans += 1
            n_ok += int(r["p_seen"] <= r["limit"])
            worst_ratio = max(worst_ratio, r["time_ratio"])
            if not math.isnan(r["gap"]):
                worst_gap = max(worst_gap, r["gap"])
            flown = r.get("flown", [])
            if flown:
                n_flown_sets += 1
                n_flown_ok += int(r["held"] >= math.ceil(0.9 * len(flown)))
            rows.append([f"{r['limit']:g}", _fmt(r["length"], ".0f"), _fmt(r["p_seen"], ".4g"),
                         _fmt(r["time_s"], ".1f"), _fmt(r["time_ratio"], ".2f"), r["plans"],
                         _fmt(r["sweep_best"], ".0f"), _fmt(100 * r["gap"], "+.1f"), _fmt(100 * r["front_gap"], "+.1f"),
                         f"{r['held']}/{len(flown)}" if flown else "not flown",
                         f"median {_fmt(float(np.median(flown)), '.4g')}, max {_fmt(max(flown), '.4g')}; "
                         f"{r['fly_s'] / len(flown):.0f} s a flight" if flown else ""])  # fmt: skip
        tables.append(
            table(
                [
                    "p",
                    "length [m]",
                    "P(seen)",
                    "plan [s]",
                    "x shortest's plan",
                    "plans",
                    "best sweep <= p [m]",
                    "gap [%]",
                    "off the front [%]",
                    f"flown <= p + {FLOWN_TOLERANCE:g}",
                    "flown P(seen)",
                ],
                rows,
                f"{name}: the constrained plans (aim {RESERVE:g} p) and their disturbed flights",
            )  # fmt: skip
        )
    figures.update(
        plans_returned=n_plans,
        plans_within_limit=n_ok,
        worst_length_gap=worst_gap if n_plans else math.nan,
        worst_time_ratio=worst_ratio,
        flight_sets=n_flown_sets,
        flight_sets_held_9_of_10=n_flown_ok,
    )
    what = (
        f"Each world with every radar scanning (one look per {SCAN_PERIOD_S:g} s, Swerling {SWERLING}). The front: "
        f"plans on the risk cost at weights {', '.join(f'{w:g}' for w in WEIGHTS)} m/nat; the constrained plans: "
        f"rf.plan under max_detection_probability = p (aim {RESERVE:g} p), P(seen) the exact one of the spline "
        f"flown perfectly; the gap: length over the shortest sweep point with P(seen) <= p; the ratio: plan "
        f"time over the shortest route's plan of the same budget; each plan flown disturbed (compare.DISTURBED) "
        f"with {seeds} seeds ('not flown': the flights did not fit in the run; the seconds a flight are given "
        f"where flown). Times are wall time on the machine's shared cores."
    )
    sec = section("limit", "Risk as a budget: length against P(seen)", what, tables, figures)
    sec["load_average"] = {"start": load[0], "end": load[1]}  # kept in the file, not shown on the page
    return sec


# ---- section 'costs' ---------------------------------------------------------------------------------


def cost_run(scn: rf.Scenario, world: World, cost: str, budget: float, seed: int) -> dict[str, float]:
    s = scn.with_updates(planner=COSTS[cost])
    try:
        plan = rf.plan(s, seed=seed, time_budget_s=budget, world=world)
    except PlanningError:
        return {"failed": 1.0}
    p = route_detection(world, plan.trajectory(s, world), s).p_seen
    return {"P": p, "length": plan.length}


def _median(runs: list[dict[str, float]], key: str) -> float:
    vals = [r[key] for r in runs if "failed" not in r]
    return float(np.median(vals)) if vals else float("nan")


def costs_section(names: list[str], budgets: tuple[float, ...], seeds: tuple[int, ...]) -> dict:
    tables = []
    for name in names:
        scn = variant(name)
        world, _ = _world(scn)
        runs = {c: {b: [cost_run(scn, world, c, b, s) for s in seeds] for b in budgets} for c in COSTS}
        rows = [[c] + [f"{_median(runs[c][b], 'P'):.3g} ({_median(runs[c][b], 'length'):.0f} m)" for b in budgets]
                for c in COSTS]  # fmt: skip
        tables.append(
            table(["plan", *[f"{b:g} s" for b in budgets]], rows, f"{name}: median P(seen) (length)")
        )
    what = (
        "The length-optimal (weight 0), exposure-optimal (weight 1) and risk-optimal (cost risk, weight "
        f"{RISK_WEIGHT:g} m/nat) plans at each budget x {len(seeds)} seeds: the median P(seen) of the spline "
        "flown perfectly and the median length."
    )
    return section("costs", "P(seen) by planner cost", what, tables)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--worlds", nargs="+", default=["ridge", "jacksboro", "theatre"], choices=list(BUDGETS))
    ap.add_argument("--seeds", type=int, default=10, help="disturbed flights per constrained plan")
    ap.add_argument(
        "--no-fly", nargs="*", default=[], choices=list(BUDGETS), help="worlds whose plans are not flown"
    )
    ap.add_argument(
        "--fly-tightest",
        nargs="*",
        default=[],
        choices=list(BUDGETS),
        help="worlds where only the plan of the least limit met is flown",
    )
    ap.add_argument("--quick", action="store_true", help="ridge only, 3 seeds")
    ap.add_argument("--costs", action="store_true", help="also the 'costs' section")
    ap.add_argument("--no-write", action="store_true", help="print only")
    args = ap.parse_args()
    worlds = ["ridge"] if args.quick else args.worlds
    seeds = 3 if args.quick else args.seeds
    load0 = os.getloadavg()[0]
    blocks = {
        name: world_block(name, 0 if name in args.no_fly else seeds, name in args.fly_tightest)
        for name in worlds
    }
    sections = [limit_section(blocks, seeds, (load0, os.getloadavg()[0]))]
    if args.costs:
        sections.append(costs_section(["ridge", "jacksboro"], COST_BUDGETS, COST_SEEDS))
    for sec in sections:
        print(sec["figures"])
    if not args.no_write:
        write_results("risk", sections)


if __name__ == "__main__":
    main()
