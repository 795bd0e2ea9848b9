"""Mission detection probability of the length-, exposure- and risk-optimal plans at equal time budget.

On ridge and jacksboro, with every radar a long-range surveillance radar that looks once per
antenna turn (``scan_period = 10`` s, 6 rpm) at a steady target (``swerling = 0``, the exact Marcum Pd),
plan three ways at each budget of the planner benchmark (0.5 / 1 / 2 / 5 s) x seeds:

* **length**: ``exposure_weight = 0`` (the shortest undetected path);
* **exposure**: ``exposure_weight = 1`` (the planner benchmark's weight: 1 m per exposure-metre);
* **risk**: ``cost = "risk"``, ``exposure_weight = 1e4`` (1 nat of -log P(unseen) is worth 10 km: the
  risk term dominates, the length only breaks ties).

The mission detection probability of a plan is that of its spline flown perfectly
(:func:`radarfly.world.flight_detection.trajectory_detection`: the looks at 0, 10, 20, ... s along the time
law, the vehicle's RCS from the attitude a perfect tracker flies). The horizon tables are built before the
timed plans (the variant's cut-off is farther than today's, so its tables are new).

Run: ``.venv/bin/python benchmarks/risk.py`` (``--quick``: budget 1 s, one seed; ``--no-write``: print
only). Writes ``benchmarks/results/risk.json`` and docs/img/risk_benchmark.png.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))  # for _report when run as a script

import radarfly as rf  # noqa: E402
from _report import ROOT, section, table, write_results  # noqa: E402
from radarfly.errors import PlanningError  # noqa: E402
from radarfly.world import World  # noqa: E402
from radarfly.world.flight_detection import trajectory_detection  # noqa: E402

BUDGETS = (0.5, 1.0, 2.0, 5.0)
SEEDS = (0, 1, 2)
SCAN_PERIOD_S = 10.0
SWERLING = 0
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


def run(scn: rf.Scenario, world: World, cost: str, budget: float, seed: int) -> dict[str, float]:
    s = scn.with_updates(planner=COSTS[cost])
    try:
        plan = rf.plan(s, seed=seed, time_budget_s=budget, world=world)
    except PlanningError:
        return {"failed": 1.0}
    traj = plan.trajectory(s, world)
    p_all, _ = trajectory_detection(world, traj).probabilities
    return {"P": p_all, "length": plan.length, "duration": float(traj.duration)}


def scenario_block(name: str, budgets: tuple[float, ...], seeds: tuple[int, ...]) -> dict:
    scn = variant(name)
    world = World.from_scenario(scn)
    t0 = time.perf_counter()
    world.prepare_tables(extra=float(scn.mission.margin) + 5.0)
    setup = time.perf_counter() - t0
    out: dict = {"setup_s": setup, "runs": {c: {b: [] for b in budgets} for c in COSTS}}
    for budget in budgets:
        for seed in seeds:
            for cost in COSTS:
                out["runs"][cost][budget].append(run(scn, world, cost, budget, seed))
        med = {c: _median(out["runs"][c][budget], "P") for c in COSTS}
        print(f"{name} {budget:g} s: " + ", ".join(f"{c} {v:.4f}" for c, v in med.items()), flush=True)
    return out


def _median(runs: list[dict[str, float]], key: str) -> float:
    vals = [r[key] for r in runs if "failed" not in r]
    return float(np.median(vals)) if vals else float("nan")


def _table(name: str, block: dict, budgets: tuple[float, ...]) -> dict[str, object]:
    rows = []
    for b in budgets:
        for cost in COSTS:
            runs = block["runs"][cost][b]
            failed = sum(1 for r in runs if "failed" in r)
            rows.append(
                [b, cost, float(f"{_median(runs, 'P'):.3g}"), round(_median(runs, "length"), 0), failed]
            )
    return table(
        ["budget s", "plan", "median detection probability", "median length m", "no path"],
        rows,
        title=f"{name} (horizon tables built or read from the cache in {block['setup_s']:.1f} s before the plans)",
    )


def _verdict(block: dict, budgets: tuple[float, ...]) -> tuple[bool, list[float]]:
    """Whether the risk-optimal plan is at most the others' at every budget, and by what factor each."""
    ok, factors = True, []
    for b in budgets:
        p = {c: _median(block["runs"][c][b], "P") for c in COSTS}
        best_other = min(p["length"], p["exposure"])
        ok &= bool(p["risk"] <= best_other)
        if np.isnan(p["risk"]) or np.isnan(best_other):
            factors.append(None)  # no plan at this budget
        else:
            factors.append(round(best_other / p["risk"], 1) if p["risk"] > 0.0 else float("inf"))
    return ok, factors


def _plot(blocks: dict, budgets: tuple[float, ...], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(blocks), figsize=(5.0 * len(blocks), 3.6), dpi=110)
    for ax, (name, block) in zip(np.atleast_1d(axes), blocks.items(), strict=True):
        for cost, style in zip(COSTS, ("o-", "s--", "^-"), strict=True):
            ax.plot(budgets, [_median(block["runs"][cost][b], "P") for b in budgets], style, label=cost)
        ax.set_xscale("log")
        ax.minorticks_off()
        ax.set_xticks(list(budgets), [f"{b:g}" for b in budgets])
        ax.set_ylim(-0.02, 1.02)
        ax.set_xlabel("time budget [s]")
        ax.set_ylabel("mission detection probability")
        ax.set_title(f"{name}, scan {SCAN_PERIOD_S:g} s, Swerling {SWERLING}")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="budget 1 s, one seed")
    ap.add_argument("--no-write", action="store_true", help="print only")
    args = ap.parse_args()
    budgets = (1.0,) if args.quick else BUDGETS
    seeds = SEEDS[:1] if args.quick else SEEDS
    blocks = {name: scenario_block(name, budgets, seeds) for name in ("ridge", "jacksboro")}
    img = ROOT / "docs" / "img" / "risk_benchmark.png"
    what = (
        f"Mission detection probability of three plans at each time budget x {len(seeds)} seeds, ridge and "
        f"jacksboro with every radar at `scan_period = {SCAN_PERIOD_S:g}` s (one look per turn of a 6 rpm "
        f"surveillance antenna) and `swerling = {SWERLING}`: the length-optimal plan (`exposure_weight = 0`), "
        'the exposure-optimal one (`exposure_weight = 1`) and the risk-optimal one (`cost = "risk"`, '
        f"`exposure_weight = {RISK_WEIGHT:g}` m per nat). The probability is that of the plan's spline flown "
        "perfectly (`trajectory_detection`: looks along the time law, the RCS from the attitude a perfect "
        "tracker flies). The budgets are wall time."
    )
    figures: dict[str, object] = {}
    for name, block in blocks.items():
        ok, factors = _verdict(block, budgets)
        figures[f"{name}: risk-optimal at most length- and exposure-optimal at every budget"] = ok
        figures[f"{name}: times lower than the better of the two, per budget"] = factors
    sec = section(
        "risk",
        "Mission detection probability by planner cost",
        what,
        tables=[_table(name, block, budgets) for name, block in blocks.items()],
        figures=figures,
        images=["img/risk_benchmark.png"],
    )
    print(json.dumps(sec, indent=1))
    if not args.no_write:
        img.parent.mkdir(parents=True, exist_ok=True)
        _plot(blocks, budgets, img)
        write_results("risk", [sec])


if __name__ == "__main__":
    main()
