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

Every plan of a world has the same seed and the same **work budget** (:data:`SAMPLES`: the scenario's own
``planner.max_samples``; the constrained search gives each probe and its final plan their shares of it), so
every plan, spline and flight is the same on any machine under any load; only the plan times move with the
load. The radars' tables are built before the timed plans. A plan's seeds are flown in lockstep by
:func:`radarfly.fly_many` (each flight equal to ``rf.fly`` to 1e-9), ``--batch`` flights at a time.

Run: ``.venv/bin/python benchmarks/risk.py`` (``--worlds ridge jacksboro``, ``--seeds 10``, ``--no-fly
theatre``: plan only there, ``--fly-tightest theatre``: fly only the plan of the least limit met there,
``--quick``: ridge only, 3 seeds; ``--anytime ridge jacksboro``: only section 'anytime' there, the
constrained plans' time on a wall-clock budget, into ``risk_anytime.json``; ``--no-write``: print only). Writes ``benchmarks/results/risk.json``;
``--merge`` keeps the worlds of that file that this run does not plan (their figures and provenance, kept
per world in the file) and rebuilds the tables and headline figures from all of them, so the worlds can be
run one at a time: ``--worlds theatre --merge``.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))  # for _report when run as a script

import radarfly as rf  # noqa: E402
from _report import RESULTS_DIR, ROOT, commit_description, section, table, write_results  # noqa: E402
from radarfly.campaign.compare import DISTURBED  # noqa: E402
from radarfly.errors import PlanningError  # noqa: E402
from radarfly.planning.risk_budget import RESERVE, route_detection  # noqa: E402
from radarfly.world import World  # noqa: E402

SCAN_PERIOD_S = 10.0
SWERLING = 0
#: The work budget of every plan of a world, samples: the bundled scenario's ``planner.max_samples``
#: (the constrained search: up to 5 probes of 0.4 of it and a final plan of all of it).
SAMPLES = {"ridge": 600, "jacksboro": 2400, "theatre": 8000}
#: The time budget of section 'anytime', s.
ANYTIME_S = {"ridge": 1.0, "jacksboro": 3.0, "theatre": 10.0}
#: Flights stepped together by :func:`radarfly.fly_many`.
FLY_BATCH = 10
#: The weight sweep of the front, m per nat (0: the shortest route).
WEIGHTS = (0.0, 1e2, 3e2, 1e3, 3e3, 1e4, 3e4, 1e5, 1e6)
LIMITS = (0.5, 0.2, 0.05, 0.01)
#: A flight holds the limit when its P(seen) is at most p + this.
FLOWN_TOLERANCE = 0.01
SEED = 0

# the 'costs' section (the planner's costs at a range of work budgets, samples)
COST_BUDGETS = (300, 600, 1200, 2400)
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


def sweep(scn: rf.Scenario, world: World, budget: int) -> list[dict[str, float]]:
    """One plan per weight of :data:`WEIGHTS`: its length, exact P(seen) and plan time."""
    out = []
    for w in WEIGHTS:
        s = _weighted(scn, w)
        try:
            plan = rf.plan(s, seed=SEED, max_samples=budget, world=world)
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


def constrained(scn: rf.Scenario, world: World, budget: int, limit: float) -> tuple[dict[str, Any], Any]:
    """The plan under ``limit``: its figures, and the plan (None when the limit cannot be met)."""
    s = scn.with_updates(mission={"max_detection_probability": limit})
    t0 = time.perf_counter()
    try:
        plan = rf.plan(s, seed=SEED, max_samples=budget, world=world)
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
            "search": list(part.get("risk_search", [])),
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
        "search": list(info["risk_search"]),
        "reserve_met": info["risk_reserve_met"],
    }, (s, plan)


def fly_seeds(s: rf.Scenario, world: World, plan: Any, seeds: int, batch: int = FLY_BATCH) -> list[float]:
    """The flown P(seen) of ``plan`` with :data:`DISTURBED`, seeds ``0 .. seeds - 1``, flown in lockstep
    (:func:`radarfly.fly_many`, the scenario's controller; nan: a flight that did not end ok)."""
    flown = s.with_updates(disturbance=dict(DISTURBED))
    traj = plan.trajectory(flown, world)
    results = rf.fly_many(
        [flown] * seeds, controller=None, seeds=list(range(seeds)), batch=batch, world=world, plan=plan,
        trajectory=traj,
    )  # fmt: skip
    return [float(r.metrics["detection_probability"]) if r.ok else math.nan for r in results]


def world_block(name: str, seeds: int, tightest_only: bool = False, batch: int = FLY_BATCH) -> dict[str, Any]:
    """The sweep, the constrained plans and their flights (``tightest_only``: only the plan of the least
    limit that returned one is flown), with the run's provenance (kept per world for ``--merge``)."""
    scn = variant(name)
    load0 = os.getloadavg()[0]
    world, setup = _world(scn)
    budget = SAMPLES[name]
    print(f"{name}: tables {setup:.1f} s; budget {budget} samples", flush=True)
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
        rec["flown"] = fly_seeds(got[0], world, got[1], seeds, batch)
        rec["fly_s"] = time.perf_counter() - t0
        rec["held"] = sum(1 for f in rec["flown"] if f <= rec["limit"] + FLOWN_TOLERANCE)
        print(
            f"  p = {rec['limit']:g} flown: {rec['held']}/{seeds} within p + {FLOWN_TOLERANCE:g} "
            f"(max {max(rec['flown']):.4g}) in {rec['fly_s']:.0f} s ({rec['fly_s'] / seeds:.0f} s a flight)",
            flush=True,
        )
    return {"setup_s": setup, "budget_samples": budget, "sweep": points, "plans": plans, "run": _run(load0)}


def _run(load0: float) -> dict[str, Any]:
    """The provenance of one world's figures: command, commit, date and the 1-min load at start and end."""
    return {
        "command": " ".join(["python", "benchmarks/" + Path(sys.argv[0]).name, *sys.argv[1:]]),
        "commit": commit_description(),
        "date": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()),
        "load_average": {"start": load0, "end": os.getloadavg()[0]},
    }


def _fmt(v: float, spec: str = ".3g") -> str:
    return "-" if v is None or (isinstance(v, float) and math.isnan(v)) else format(v, spec)


def search_ratios(rec: dict[str, Any], budget: int) -> tuple[float, float]:
    """The search's plan time over its final plan's (the chosen weight, unconstrained, on the whole budget;
    nan: no final plan), and the samples it drew over the budget."""
    search = rec.get("search", [])
    final = [r["planning_time_s"] for r in search if r["share"] >= 1.0]
    drawn = sum(int(r["samples"]) for r in search)
    return (rec["time_s"] / final[-1] if final else math.nan), drawn / budget


def limit_section(blocks: dict[str, dict[str, Any]]) -> dict:
    """The section from the worlds' blocks (:func:`world_block`; kept raw under ``worlds`` for ``--merge``)."""
    tables, figures = [], {}
    n_plans = n_ok = n_flown_sets = n_flown_ok = 0
    worst_gap, worst_ratio, worst_final, worst_work = -math.inf, 0.0, 0.0, 0.0
    seeds = 0
    for name, b in blocks.items():
        on_front = front(b["sweep"])
        rows = [[_fmt(p["weight"], "g"), _fmt(p.get("length"), ".0f"), _fmt(p.get("p_seen"), ".4g"),
                 _fmt(p.get("time_s"), ".2f"), "yes" if p in on_front else ""]
                for p in b["sweep"]]  # fmt: skip
        tables.append(
            table(
                ["weight [m/nat]", "length [m]", "P(seen)", "plan [s]", "on the front"],
                rows,
                f"{name}: the weight sweep (work budget {b['budget_samples']} samples, seed {SEED})",
            )  # fmt: skip
        )
        rows = []
        for r in b["plans"]:
            final, work = search_ratios(r, b["budget_samples"])
            worst_ratio = max(worst_ratio, r["time_ratio"])
            worst_final = max(worst_final, final) if not math.isnan(final) else worst_final
            worst_work = max(worst_work, work)
            if r["infeasible"]:
                rows.append([f"{r['limit']:g}", "none", _fmt(r["least_p_seen"], ".4g"), _fmt(r["time_s"], ".1f"),
                             _fmt(r["time_ratio"], ".2f"), _fmt(final, ".2f"), _fmt(work, ".2f"), r["plans"],
                             _fmt(r["sweep_best"], ".0f"), "-", "-", "-",
                             f"least P(seen) {r['least_p_seen']:.3g} ({r['least_length']:.0f} m)"])  # fmt: skip
                continue
            n_plans += 1
            n_ok += int(r["p_seen"] <= r["limit"])
            if not math.isnan(r["gap"]):
                worst_gap = max(worst_gap, r["gap"])
            flown = r.get("flown", [])
            if flown:
                seeds = max(seeds, len(flown))
                n_flown_sets += 1
                n_flown_ok += int(r["held"] >= math.ceil(0.9 * len(flown)))
            rows.append([f"{r['limit']:g}", _fmt(r["length"], ".0f"), _fmt(r["p_seen"], ".4g"),
                         _fmt(r["time_s"], ".1f"), _fmt(r["time_ratio"], ".2f"), _fmt(final, ".2f"),
                         _fmt(work, ".2f"), r["plans"],
                         _fmt(r["sweep_best"], ".0f"), _fmt(100 * r["gap"], "+.1f"), _fmt(100 * r["front_gap"], "+.1f"),
                         f"{r['held']}/{len(flown)}" if flown else "not flown",
                         f"min {_fmt(float(np.min(flown)), '.4g')}, median {_fmt(float(np.median(flown)), '.4g')}, "
                         f"max {_fmt(float(np.max(flown)), '.4g')}; {r['fly_s'] / len(flown):.1f} s a flight"
                         if flown else ""])  # fmt: skip
        tables.append(
            table(
                [
                    "p",
                    "length [m]",
                    "P(seen)",
                    "plan [s]",
                    "x shortest's plan",
                    "x its final plan",
                    "samples / budget",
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
        worst_time_ratio_to_final_plan=worst_final,
        worst_samples_ratio=worst_work,
        flight_sets=n_flown_sets,
        flight_sets_held_9_of_10=n_flown_ok,
    )
    what = (
        f"Each world with every radar scanning (one look per {SCAN_PERIOD_S:g} s, Swerling {SWERLING}), every plan "
        f"on the scenario's work budget (planner.max_samples; seed {SEED}), so plans and flights do not depend on "
        f"the machine's load, only the plan times do. The front: plans on the risk cost at weights "
        f"{', '.join(f'{w:g}' for w in WEIGHTS)} m/nat; the constrained plans: rf.plan under "
        f"max_detection_probability = p (aim {RESERVE:g} p), P(seen) the exact one of the spline flown perfectly; "
        f"the gap: length over the shortest sweep point with P(seen) <= p; the ratios: plan time over the "
        f"shortest route's plan of the same budget and over the search's final plan (the chosen weight on the "
        f"whole budget, an unconstrained plan on the risk cost), and the samples drawn over the budget; each plan flown disturbed (compare.DISTURBED) with "
        f"{seeds or '-'} seeds in lockstep (rf.fly_many), the flown P(seen) the flight metric; the seconds a "
        f"flight: the lockstep's wall time over its flights. Times are wall time on the machine's shared cores."
    )
    sec = section("limit", "Risk as a budget: length against P(seen)", what, tables, figures)
    sec["worlds"] = blocks  # the raw figures with each world's command, commit and load (not shown)
    return sec


# ---- section 'anytime' -------------------------------------------------------------------------------


def anytime_block(name: str) -> dict[str, Any]:
    """The constrained plans on the anytime (wall-clock) budget :data:`ANYTIME_S`: their plan time against
    the shortest route's plan of the same budget."""
    scn = variant(name)
    load0 = os.getloadavg()[0]
    world, _ = _world(scn)
    budget = ANYTIME_S[name]
    try:
        base = rf.plan(_weighted(scn, 0.0), seed=SEED, time_budget_s=budget, world=world).planning_time_s
    except PlanningError:
        base = math.nan
    plans = []
    for limit in LIMITS:
        s = scn.with_updates(mission={"max_detection_probability": limit})
        t0 = time.perf_counter()
        try:
            plan = rf.plan(s, seed=SEED, time_budget_s=budget, world=world)
            rec = {"time_s": plan.planning_time_s, "p_seen": plan.info["p_seen"]}
            rec["plans"] = len(plan.info["risk_search"])
        except PlanningError as exc:
            part = exc.partial if isinstance(exc.partial, dict) else {}
            rec = {
                "time_s": time.perf_counter() - t0,
                "p_seen": math.nan,
                "plans": len(part.get("risk_search", [])),
            }
        rec.update(limit=limit, ratio=rec["time_s"] / base)
        print(f"  anytime {name} p = {limit:g}: {rec['time_s']:.1f} s ({rec['ratio']:.2f}x)", flush=True)
        plans.append(rec)
    return {"budget_s": budget, "base_s": base, "plans": plans, "run": _run(load0)}


def anytime_section(blocks: dict[str, dict[str, Any]]) -> dict:
    rows, worst = [], 0.0
    for name, b in blocks.items():
        for r in b["plans"]:
            worst = max(worst, r["ratio"])
            rows.append([name, f"{b['budget_s']:g}", _fmt(b["base_s"], ".2f"), f"{r['limit']:g}",
                         _fmt(r["time_s"], ".1f"), _fmt(r["ratio"], ".2f"), r["plans"],
                         _fmt(r["p_seen"], ".4g") if not math.isnan(r["p_seen"]) else "none"])  # fmt: skip
    what = (
        "The constrained plans of section 'limit' on the anytime (wall-clock) budget instead of the work "
        "budget: rf.plan(time_budget_s=B) under max_detection_probability = p, its plan time over the "
        "shortest route's plan of the same B (the search runs at most 5 probes of 0.4 B and a final plan of B). "
        "Here the plans themselves depend on the machine's load; the ratio is the figure."
    )
    cols = [
        "world",
        "budget [s]",
        "shortest's plan [s]",
        "p",
        "plan [s]",
        "x shortest's plan",
        "plans",
        "P(seen)",
    ]
    tab = table(cols, rows, "the constrained plans on a time budget")
    sec = section("anytime", "Risk as a budget: plan time on a time budget", what, [tab],
                  {"worst_time_ratio": worst})  # fmt: skip
    sec["worlds"] = blocks  # the raw figures with each world's command, commit and load (not shown)
    return sec


# ---- section 'costs' ---------------------------------------------------------------------------------


def cost_run(scn: rf.Scenario, world: World, cost: str, budget: int, seed: int) -> dict[str, float]:
    s = scn.with_updates(planner=COSTS[cost])
    try:
        plan = rf.plan(s, seed=seed, max_samples=budget, world=world)
    except PlanningError:
        return {"failed": 1.0}
    p = route_detection(world, plan.trajectory(s, world), s).p_seen
    return {"P": p, "length": plan.length}


def _median(runs: list[dict[str, float]], key: str) -> float:
    vals = [r[key] for r in runs if "failed" not in r]
    return float(np.median(vals)) if vals else float("nan")


def costs_section(names: list[str], budgets: tuple[int, ...], seeds: tuple[int, ...]) -> dict:
    tables = []
    for name in names:
        scn = variant(name)
        world, _ = _world(scn)
        runs = {c: {b: [cost_run(scn, world, c, b, s) for s in seeds] for b in budgets} for c in COSTS}
        rows = [[c] + [f"{_median(runs[c][b], 'P'):.3g} ({_median(runs[c][b], 'length'):.0f} m)" for b in budgets]
                for c in COSTS]  # fmt: skip
        tables.append(
            table(["plan", *[f"{b} samples" for b in budgets]], rows, f"{name}: median P(seen) (length)")
        )
    what = (
        "The length-optimal (weight 0), exposure-optimal (weight 1) and risk-optimal (cost risk, weight "
        f"{RISK_WEIGHT:g} m/nat) plans at each work budget x {len(seeds)} seeds: the median P(seen) of the spline "
        "flown perfectly and the median length."
    )
    return section("costs", "P(seen) by planner cost", what, tables)


def _old_sections() -> list[dict[str, Any]]:
    path = RESULTS_DIR / "risk.json"
    return list(json.loads(path.read_text())["sections"]) if path.exists() else []


def merged_blocks(blocks: dict[str, dict[str, Any]]) -> dict[str, dict[str, Any]]:
    """``blocks`` and the worlds of ``risk.json``'s 'limit' section that ``blocks`` lacks."""
    sec = next((s for s in _old_sections() if s["id"] == "limit"), {})
    kept = {k: v for k, v in sec.get("worlds", {}).items() if k not in blocks}
    print(f"kept from risk.json: {', '.join(kept) or 'nothing'}", flush=True)
    out = {**kept, **blocks}
    return {name: out[name] for name in SAMPLES if name in out}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--worlds", nargs="*", default=["ridge", "jacksboro", "theatre"], choices=list(SAMPLES))
    ap.add_argument("--seeds", type=int, default=10, help="disturbed flights per constrained plan")
    ap.add_argument("--batch", type=int, default=FLY_BATCH, help="flights stepped together by rf.fly_many")
    ap.add_argument(
        "--no-fly", nargs="*", default=[], choices=list(SAMPLES), help="worlds whose plans are not flown"
    )
    ap.add_argument(
        "--fly-tightest",
        nargs="*",
        default=[],
        choices=list(SAMPLES),
        help="worlds where only the plan of the least limit met is flown",
    )
    ap.add_argument(
        "--merge", action="store_true", help="keep the other worlds of risk.json (their own provenance)"
    )
    ap.add_argument("--quick", action="store_true", help="ridge only, 3 seeds")
    ap.add_argument("--costs", action="store_true", help="also the 'costs' section")
    ap.add_argument(
        "--anytime", nargs="*", default=[], choices=list(SAMPLES), help="only section 'anytime', these worlds"
    )
    ap.add_argument("--no-write", action="store_true", help="print only")
    args = ap.parse_args()
    worlds = ["ridge"] if args.quick else args.worlds
    seeds = 3 if args.quick else args.seeds
    blocks = {
        name: world_block(name, 0 if name in args.no_fly else seeds, name in args.fly_tightest, args.batch)
        for name in worlds
    }
    if args.anytime:  # its own file: its plans depend on the load, and it runs beside the rest
        anytime = anytime_section({name: anytime_block(name) for name in args.anytime})
        print(anytime["figures"])
        if not args.no_write:
            write_results("risk_anytime", [anytime])
        return
    if args.merge:
        blocks = merged_blocks(blocks)
    sections = [limit_section(blocks)]
    if args.costs:
        sections.append(costs_section(["ridge", "jacksboro"], COST_BUDGETS, COST_SEEDS))
    elif args.merge:
        sections += [s for s in _old_sections() if s["id"] == "costs"]
    for sec in sections:
        print(sec["figures"])
    if not args.no_write:
        commands = dict.fromkeys(b["run"]["command"] for b in blocks.values())
        write_results("risk", sections, command="; ".join(commands) if args.merge else None)


if __name__ == "__main__":
    main()
