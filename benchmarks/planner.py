"""Planner benchmark on scenarios/ridge.toml: radarfly's RRT* against OMPL and the grid reference REF.

For exposure weight 0 (shortest undetected path) and a weight > 0, and budgets 0.5 / 1 / 2 / 5 s x 5 seeds,
all in one run on the same world and the same validity checker (same constraints, same 2 m edge checks,
same edge cost):

* ``radarfly``: ``rf.plan`` with the default ``rrtstar`` backend (lattice warm start, batched RRT*,
  polish), the budget covering search and post-processing;
* ``radarfly, no warm start``: the same without the lattice (the bidirectional RRT finds the first path);
* ``OMPL RRTstar`` / ``OMPL InformedRRTstar``: OMPL's planners for the whole budget, their raw path
  (what the planner returns); ``+ polish`` rows give the same paths after radarfly's polish, whose time
  is *not* in the budget (its median is listed);
* ``REF``: the grid backend (Dijkstra on a 10 m 26-connected voxel graph, then the taut-string polish).

Figures are medians over the seeds of: path length (weight 0) or cost (weight > 0) and its excess over REF,
exposure integral, time to the first solution. Writes ``benchmarks/results/planner.json`` and the
cost-vs-time plot docs/img/planner_cost_vs_time.png. Run ``python benchmarks/planner.py`` (``--quick``
for a smoke run with fewer budgets and seeds, ``--no-write`` to only print).

``--latency`` runs only the anytime mode's latency on ridge (20 seeds: first path median and p95 from the
call, valid plans and length at 20, 50 and 100 ms) and the cost per sample on ridge and the theatre (work
budgets, each phase timed), into ``benchmarks/results/planner-latency.json``.

``--replanning`` runs only the replanning benchmark (``benchmarks/results/planner_replanning.json``): ridge's plan
being flown, one pop-up across the rest of it at a time (:func:`replanning`), the online replanner's replan
against a replan from scratch, in the same run.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from collections import defaultdict
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).parent))

import matplotlib  # noqa: E402
import matplotlib.ticker  # noqa: E402

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

import radarfly as rf  # noqa: E402
from _report import ROOT, section, write_results
from _report import table as make_table  # noqa: E402
from radarfly.errors import PlanningError  # noqa: E402
from radarfly.planning.problem import make_problem  # noqa: E402
from radarfly.planning.shortcut import polish  # noqa: E402
from radarfly.planning.validity import path_length  # noqa: E402

BUDGETS = (0.5, 1.0, 2.0, 5.0)
SEEDS = tuple(range(5))
WEIGHTS = (0.0, 1.0)
SCENARIO = ROOT / "scenarios" / "ridge.toml"
IMG = ROOT / "docs" / "img" / "planner_cost_vs_time.png"

RADARFLY, PURE = "radarfly", "radarfly, no warm start"
OMPL = ("RRTstar", "InformedRRTstar")


def metrics(problem, path: np.ndarray) -> dict[str, float]:  # noqa: ANN001 - a Problem
    """Length, exposure (1 m samples) and cost of a path."""
    return {
        "length": path_length(path),
        "exposure": problem.checker.path_exposure(path),
        "cost": problem.cost.path(path),
    }


def run_radarfly(scn, world, seed: int, budget: float, warm: bool) -> dict[str, float]:  # noqa: ANN001
    """One ``rf.plan`` call; the warm start is switched through the planner options."""
    from radarfly.planning import backends

    original = backends.rrtstar_options

    def options(problem):  # noqa: ANN001, ANN202
        opt = original(problem)
        return type(opt)(**{**opt.__dict__, "warm_start": warm})

    backends.rrtstar_options = options
    try:
        plan = rf.plan(scn, seed=seed, time_budget_s=budget, world=world)
    finally:
        backends.rrtstar_options = original
    return {
        "length": plan.length,
        "exposure": plan.exposure,
        "cost": plan.cost,
        "first_ms": 1e3 * plan.first_solution_time_s,
        "time_s": plan.planning_time_s,
    }


def run_ompl(problem, planner: str, seed: int, budget: float) -> tuple[dict[str, float], dict[str, float]]:  # noqa: ANN001
    """OMPL for the whole budget: (raw path metrics, metrics after radarfly's polish + its time)."""
    from radarfly.planning.ompl_backend import solve_ompl

    cfg = problem.scn.planner
    out = solve_ompl(
        problem.checker,
        problem.cost,
        problem.start,
        problem.goal,
        planner=planner,
        budget_s=budget,
        step_size=cfg.step_size,
        goal_bias=cfg.goal_bias,
        seed=seed,
    )
    raw = {**metrics(problem, out["path"]), "first_ms": 1e3 * out["first_solution_time_s"], "time_s": budget}
    t0 = time.perf_counter()
    smooth = polish(out["path"], problem.checker, problem.cost)
    polished = {**metrics(problem, smooth), "first_ms": raw["first_ms"], "polish_s": time.perf_counter() - t0}
    return raw, polished


def reference(scn, world) -> dict[str, float]:  # noqa: ANN001
    """REF: the grid backend's polished path."""
    plan = rf.plan(scn.with_updates(planner={"backend": "grid"}), seed=0, world=world)
    return {
        "length": plan.length,
        "exposure": plan.exposure,
        "cost": plan.cost,
        "time_s": plan.planning_time_s,
    }


def run_weight(scn, world, weight: float, budgets, seeds) -> dict:  # noqa: ANN001
    """All planners at one exposure weight; returns ``results[planner][budget] = list of runs`` and REF."""
    scn_w = scn.with_updates(planner={"exposure_weight": weight})
    print(f"\n== exposure weight {weight}: REF (grid) ...", flush=True)
    ref = reference(scn_w, world)
    print(
        f"   REF length {ref['length']:.1f} m, cost {ref['cost']:.1f} m ({ref['time_s']:.1f} s)", flush=True
    )
    results: dict[str, dict[float, list[dict[str, float]]]] = defaultdict(lambda: defaultdict(list))
    problem = make_problem(scn_w, 0, 1.0, world)
    for budget in budgets:
        for seed in seeds:
            for name, warm in ((RADARFLY, True), (PURE, False)):
                try:
                    results[name][budget].append(run_radarfly(scn_w, world, seed, budget, warm))
                except PlanningError:
                    results[name][budget].append({"failed": 1.0})
            for planner in OMPL:
                try:
                    raw, polished = run_ompl(problem, planner, seed, budget)
                    results[f"OMPL {planner}"][budget].append(raw)
                    results[f"OMPL {planner} + polish"][budget].append(polished)
                except PlanningError:
                    results[f"OMPL {planner}"][budget].append({"failed": 1.0})
                    results[f"OMPL {planner} + polish"][budget].append({"failed": 1.0})
        line = ", ".join(
            f"{k}: {summary(v[budget], ref, weight)['excess']:+.2f} %" for k, v in results.items()
        )
        print(f"   budget {budget:g} s -> {line}", flush=True)
    return {"ref": ref, "results": results}


def summary(runs: list[dict[str, float]], ref: dict[str, float], weight: float) -> dict[str, float]:
    """Medians over the seeds (failed runs count as infinitely costly)."""
    key = "length" if weight == 0.0 else "cost"
    ok = [r for r in runs if "failed" not in r]
    value = np.median([r[key] for r in ok] + [np.inf] * (len(runs) - len(ok))) if runs else np.nan
    out = {
        "value": float(value),
        "excess": 100.0 * (float(value) / ref[key] - 1.0),
        "exposure": float(np.median([r["exposure"] for r in ok])) if ok else np.nan,
        "first_ms": float(np.median([r["first_ms"] for r in ok])) if ok else np.nan,
        "failed": len(runs) - len(ok),
    }
    if ok and "polish_s" in ok[0]:
        out["polish_s"] = float(np.median([r["polish_s"] for r in ok]))
    return out


def table(block: dict, weight: float, budgets) -> dict[str, object]:  # noqa: ANN001
    """The table of one weight: per planner and budget the median excess over REF and its figures."""
    ref = block["ref"]
    key = "length" if weight == 0.0 else "cost"
    rows: list[list[object]] = []
    for name, per_budget in block["results"].items():
        for b in budgets:
            s = summary(per_budget[b], ref, weight)
            rows.append(
                [
                    name,
                    b,
                    round(s["excess"], 2),
                    round(s["value"], 1),
                    round(s["exposure"], 0),
                    round(s["first_ms"], 1),
                    round(s["polish_s"], 2) if s.get("polish_s") is not None else None,
                    s["failed"],
                ]
            )
    rows.append(
        [
            "REF (grid: 10 m voxels + polish)",
            None,
            0.0,
            round(ref[key], 1),
            round(ref["exposure"]),
            None,
            None,
            0,
        ]
    )
    title = f"Exposure weight {weight:g}: " + (
        "the shortest undetected path, excess in % of length"
        if weight == 0
        else "cost = length + weight x exposure, excess in % of cost"
    )
    columns = [
        "planner",
        "budget s",
        "excess over REF %",
        f"median {key} m",
        "median exposure m",
        "first solution ms",
        "polish s",
        "failed",
    ]
    return make_table(columns, rows, title=title)


def plot(blocks: dict[float, dict], budgets, path: Path) -> None:  # noqa: ANN001
    """Median excess over REF against the budget, one panel per weight."""
    fig, axes = plt.subplots(1, len(blocks), figsize=(6.0 * len(blocks), 4.2), dpi=110, squeeze=False)
    for ax, (weight, block) in zip(axes[0], blocks.items(), strict=True):
        for name, per_budget in block["results"].items():
            ys = [summary(per_budget[b], block["ref"], weight)["excess"] for b in budgets]
            style = "-o" if name.startswith("radarfly") else ("--s" if "polish" in name else "-^")
            ax.plot(budgets, ys, style, label=name, ms=4)
        ax.axhline(1.0, color="0.5", lw=0.8, ls=":", label="1 % over REF")
        ax.set_xscale("log")
        ax.set_yscale("symlog", linthresh=1.0)
        ax.set_xticks(list(budgets), [f"{b:g}" for b in budgets])
        ax.xaxis.set_minor_formatter(matplotlib.ticker.NullFormatter())
        ax.set_xlabel("time budget [s]")
        ax.set_ylabel("median " + ("length" if weight == 0 else "cost") + " over REF [%]")
        ax.set_title(f"ridge, exposure weight {weight:g}")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path)
    plt.close(fig)


def jacksboro(seeds) -> dict[str, object]:  # noqa: ANN001
    """Plan the real-DEM scenario with its own budget: planning time, first solution, length."""
    t0 = time.perf_counter()
    scn = rf.load_scenario(ROOT / "scenarios" / "jacksboro.toml")
    world = rf.World.from_scenario(scn)
    t_world = time.perf_counter() - t0
    runs = [rf.plan(scn, seed=s, world=world) for s in seeds]
    total = [r.planning_time_s for r in runs]
    first = [1e3 * r.first_solution_time_s for r in runs]
    length = [r.length for r in runs]
    return make_table(
        ["quantity", "value"],
        [
            ["budget s", scn.planner.time_budget_s],
            ["planning time, median s", round(float(np.median(total)), 2)],
            ["planning time, max s", round(float(np.max(total)), 2)],
            ["first solution, median ms", round(float(np.median(first)), 1)],
            ["length, median m", round(float(np.median(length)))],
            ["seeds", len(runs)],
            ["loading the scenario and building its world once (not included), s", round(t_world, 2)],
        ],
        title="jacksboro.toml (real DEM, 3.2 km x 3.2 km) with its own budget",
    )


def replanning(trials: int = 20) -> dict[str, object]:
    """:func:`replanning_trials` with a fresh, empty table cache (a temporary directory).

    So that every run is measured the same way, as a flight meets a pop-up: its tables are built before the
    timing (as the simulation does), but the stacked tables of the new picture are not on disk yet (the
    replan stacks them, and stores them: :func:`radarfly.world.table_stack.stack_tables`). With the user's
    cache a second run would map the files the first one wrote.
    """
    import os
    import tempfile

    from radarfly.world.table_cache import CACHE_ENV

    before = os.environ.get(CACHE_ENV)
    with tempfile.TemporaryDirectory(prefix="radarfly-bench-") as tmp:
        os.environ[CACHE_ENV] = tmp
        try:
            return replanning_trials(trials, cache_root=Path(tmp))
        finally:
            if before is None:
                os.environ.pop(CACHE_ENV, None)
            else:
                os.environ[CACHE_ENV] = before


def replanning_trials(
    trials: int = 20, repeats: int = 3, cache_root: Path | None = None
) -> dict[str, object]:
    """Replanning latency on ridge with one pop-up: the replanner against a replan from scratch.

    Ridge's plan and spline are flown; each trial puts one pop-up (range 60-100 m, mast 10 m) across the
    reference 15-30 s ahead of a trigger time drawn along the flight, and replans at the trigger:

    * ``replanner``: :meth:`Replanner.replan` (the remaining plan checked, spliced round the pop-up, polished;
      the spline stitched and checked), its logged wall latency and first feasible path;
    * ``from scratch``: a new checker for the new picture and radarfly's RRT* (lattice warm start) from the
      same junction point without the remaining plan, for the replanner's second-attempt search budget
      (:data:`FALLBACK_LATENCY_S` x :data:`SEARCH_SHARE`), then the same spline.

    The replanner's logged first feasible path is timed from the start of the search (``plan_path``); the
    checker of the new picture is built before it. The benchmark also times the search's start from the
    trigger (``plan_path`` wrapped for the trial), so "from the trigger" includes that build. The pop-up's
    line-of-sight table is built before the timing (the simulation builds every radar's table before the
    flight). Each replan is run ``repeats`` times (a new replanner, the same seed: the same computation)
    and each figure is the minimum over the repeats: the machine is shared, and the minimum is the figure
    least disturbed by the other processes. With ``cache_root``, each repeat has its own empty cache
    directory under it (the stacked tables of the new picture are not on disk: as in a flight). Returns the
    result section.
    """
    import os

    import radarfly.planning.replan as replan_module
    from radarfly.planning.repair import plan_path
    from radarfly.planning.replan import FALLBACK_LATENCY_S, SEARCH_SHARE, Replanner
    from radarfly.planning.stitch import trajectory_from
    from radarfly.planning.time_law import time_law
    from radarfly.planning.timed import known_world, timed_checker
    from radarfly.world import Radar, World
    from radarfly.world.table_cache import CACHE_ENV

    scn = rf.load_scenario(SCENARIO)
    world = rf.World.from_scenario(scn)
    # the take-off plan on an iteration budget (the golden flights' 400 samples): the same plan, hence the
    # same 20 trials, at any load (a time budget gave a different plan, and trials, on each run)
    fixed = scn.with_updates(planner={"max_iterations": 400, "time_budget_s": 60.0})
    plan = rf.plan(fixed, seed=0, world=world)
    traj = plan.trajectory(scn, world)
    rng = np.random.default_rng(13)
    # per trial: (latency, path, first feasible (search), first feasible (trigger), spline, found), minima
    rows: dict[str, list[tuple[float, ...]]] = {"replanner": [], "from scratch": []}
    methods: dict[str, int] = defaultdict(int)
    done = kept = 0
    search_starts: list[float] = []
    law_s: dict[str, list[float]] = {"fine": [], "coarse": []}

    def timed_plan_path(*args, **kwargs):  # noqa: ANN002, ANN003, ANN202 - plan_path's own
        search_starts.append(time.perf_counter())
        return plan_path(*args, **kwargs)

    # the splice's bridges of a replan: the runs it cut (the last cut tried) and the bridges it built
    repair_module = sys.modules[plan_path.__module__]
    cut, bridge = repair_module._cut, repair_module._bridge  # noqa: SLF001 - counted, not changed
    bridges = [0]

    def counted_cut(*args):  # noqa: ANN002, ANN202 - _cut's own
        bridges[0] = 0
        return cut(*args)

    def counted_bridge(*args):  # noqa: ANN002, ANN202 - _bridge's own
        out = bridge(*args)
        bridges[0] += out is not None
        return out

    bridge_counts: list[int] = []
    spline_m: list[float] = []

    while done < trials:
        t_c = float(rng.uniform(10.0, traj.duration - 60.0))
        ahead = traj.sample(t_c + float(rng.uniform(15.0, 30.0)))
        side = rng.normal(size=2)
        xy = np.asarray(ahead.pos[:2]) + 20.0 * side / np.linalg.norm(side) * rng.uniform()
        popup = Radar("P", float(xy[0]), float(xy[1]), float(rng.uniform(60.0, 100.0)), appears_at=t_c)
        w = World(world.terrain, [*world.radars, popup], world.bounds)
        w.prepare_tables()
        start = traj.sample(t_c + 0.1).pos
        if w.detected(np.vstack([start, plan.waypoints[-1]]), t_c + 0.1, margin=scn.mission.margin).any():
            continue
        runs, scratch = [], []
        for rep in range(repeats):
            if cache_root is not None:
                os.environ[CACHE_ENV] = str(cache_root / f"trial{done}-{rep}")
            # the replanner as it is in a flight: its take-off picture cached, then the pop-up appears
            rp = Replanner(scn, w, plan.waypoints, traj, seed=done)
            rp.checker_at(0.0, plan.waypoints[0], 0.0)
            rp._known = {0, 1, 2, 3, 4}  # noqa: SLF001 - the pop-up is not known yet
            search_starts.clear()
            replan_module.plan_path = timed_plan_path  # type: ignore[assignment]
            repair_module._cut, repair_module._bridge = counted_cut, counted_bridge  # noqa: SLF001
            bridges[0] = 0
            try:
                t_poll, c_poll = time.perf_counter(), time.process_time()
                rp.poll(t_c)
                cpu = time.process_time() - c_poll
            finally:
                replan_module.plan_path = plan_path  # type: ignore[assignment]
                repair_module._cut, repair_module._bridge = cut, bridge  # noqa: SLF001
            n_bridges = bridges[0]
            ev = rp.events[-1]
            # the first feasible path of the attempt that found one (the last search started)
            trig = search_starts[-1] - t_poll + ev.first_feasible_s if search_starts else float("nan")
            runs.append((ev, trig, cpu))
            # from scratch: a new checker, no remaining plan, the RRT* for the second attempt's budget
            t0, c0 = time.perf_counter(), time.process_time()
            ok, first, path_s, first_trigger = True, float("nan"), float("nan"), float("nan")
            try:
                ck = timed_checker(w, scn, start=start, t0=t_c + 0.1, still=known_world(w, t_c))
                t_search = time.perf_counter()
                budget = SEARCH_SHARE * FALLBACK_LATENCY_S
                found = plan_path(ck, scn, plan.waypoints[-1], budget, np.random.default_rng(1000 + done))
                path_s = time.perf_counter() - t0
                trajectory_from(scn, found.path, traj.sample(t_c + 0.1).vel, ck.world)
                first = found.first_feasible_s
                first_trigger = t_search - t0 + first
            except PlanningError:
                ok = False
            scratch.append(
                (time.perf_counter() - t0, path_s, first, first_trigger, ok, time.process_time() - c0)
            )
        ev = runs[0][0]
        if not ev.adopted and ev.note.startswith("the remaining plan is still valid"):
            kept += 1  # the pop-up does not reach the rest of the plan: no replan needed
            continue
        new_spline = _new_spline(rp.reference)
        if ev.adopted and ev.note.startswith("spliced"):
            bridge_counts.append(n_bridges)
        if new_spline is not None:
            spline_m.append(
                new_spline.length
            )  # its time law on the plan's fine grid and on the coarse one used
            geometry = new_spline._geometry  # noqa: SLF001 - the spline the replan built
            v_max, a_max = float(scn.trajectory.v_max), float(scn.trajectory.a_max)
            for grid, key in ((None, "fine"), ("coarse", "coarse")):
                law_s[key].append(min(_timed(time_law, geometry, v_max, a_max, grid) for _ in range(3)))
        rows["replanner"].append(
            (
                min(e.latency_s for e, _, _ in runs),
                min(e.path_s for e, _, _ in runs),
                min(e.first_feasible_s for e, _, _ in runs),
                min(x for _, x, _ in runs),
                min(e.latency_s - e.path_s for e, _, _ in runs),
                all(e.adopted for e, _, _ in runs),
                min(c for _, _, c in runs),
            )
        )
        method = ev.note.split(";")[0] + (", rejoined the flown reference" if "rejoined" in ev.note else "")
        methods[method if ev.adopted else "no path"] += 1
        rows["from scratch"].append(
            (
                *(float(np.min([x[i] for x in scratch])) for i in range(4)),
                float(np.min([x[0] - x[1] for x in scratch])),
                all(x[4] for x in scratch),
                float(np.min([x[5] for x in scratch])),
            )
        )
        done += 1

    def pct(values: list[float], q: float) -> float:
        v = np.array([x for x in values if np.isfinite(x)])
        return float(np.percentile(v, q)) if v.size else float("nan")

    def cell(values: list[float]) -> str:
        v = np.array([x for x in values if np.isfinite(x)]) * 1000
        return f"{np.median(v):.1f} / {np.percentile(v, 95):.1f}" if v.size else "-"

    rows_out: list[list[object]] = []
    for name, r in rows.items():
        ok = int(sum(x[5] for x in r))
        rows_out.append(
            [
                name,
                cell([x[1] for x in r]),
                cell([x[4] for x in r]),
                cell([x[0] for x in r]),
                cell([x[6] for x in r]),
                cell([x[2] for x in r]),
                cell([x[3] for x in r]),
                f"{ok}/{len(r)}",
            ]
        )
    mine, scratch = rows["replanner"], rows["from scratch"]
    what = (
        f"Replanning latency on ridge with one pop-up: {trials} pop-ups (range 60-100 m) across the plan "
        "15-30 s ahead of the trigger, each replanned by the online replanner (the remaining plan checked, "
        "spliced round the pop-up, polished; the spline stitched and checked) against a replan from scratch "
        "(a new checker, radarfly's RRT* with the lattice warm start from the same junction point, "
        f"{SEARCH_SHARE * FALLBACK_LATENCY_S:.2f} s search budget, then the spline), in the same run. The "
        "take-off plan is planned on 400 samples (the same trials on every run); the table cache is empty. "
        f"Each cell: median / p95 over the trials of the minimum over {repeats} repeats, ms. Path: trigger to "
        "the polished path; spline: the new spline, its stitching and checks; with spline: the whole replan "
        "(CPU: its process time); first feasible: the first valid path from the start of the search, and "
        "from the trigger. Targets: p95 <= 100 ms and first feasible <= 30 ms for the replanner."
    )
    figures: dict[str, object] = {
        "from scratch / replanner, whole replan, median": round(
            pct([x[0] for x in scratch], 50) / pct([x[0] for x in mine], 50), 2
        ),
        "from scratch / replanner, whole replan, p95": round(
            pct([x[0] for x in scratch], 95) / pct([x[0] for x in mine], 95), 2
        ),
        "replanner, whole replan p95, ms": round(1000 * pct([x[0] for x in mine], 95), 1),
        "replanner, first feasible (search) p95, ms": round(1000 * pct([x[2] for x in mine], 95), 1),
        "time law of the new splines, coarse grid (median / p95 ms)": cell(law_s["coarse"]),
        "time law of the new splines, the plan's 0.25 m grid (median / p95 ms)": cell(law_s["fine"]),
        "how the replanner's paths were found": ", ".join(f"{k} {v}" for k, v in sorted(methods.items())),
        "bridges of the spliced replans (median, max)": [
            float(np.median(bridge_counts)) if bridge_counts else None,
            max(bridge_counts) if bridge_counts else None,
        ],
        "new splines' length, median / max m": [
            round(float(np.median(spline_m))) if spline_m else None,
            round(max(spline_m)) if spline_m else None,
        ],
        "pop-ups drawn that left the rest of the plan valid (not counted)": kept,
    }
    return section(
        "planner-replanning",
        "Replanning latency (ridge and one pop-up)",
        what,
        tables=[
            make_table(
                [
                    "replan",
                    "path",
                    "spline",
                    "with spline",
                    "with spline, CPU",
                    "first feasible (search)",
                    "first feasible (trigger)",
                    "path found",
                ],
                rows_out,
            )
        ],
        figures=figures,
    )


def _new_spline(reference):  # noqa: ANN001, ANN202 - a stitched reference; its Trajectory or None
    """The :class:`~radarfly.planning.trajectory.Trajectory` a replan built, inside its stitched reference."""
    from radarfly.planning.trajectory import Trajectory

    seen, todo = set(), [reference]
    while todo:
        ref = todo.pop()
        if id(ref) in seen:
            continue
        seen.add(id(ref))
        new = getattr(ref, "new", None)
        if isinstance(new, Trajectory):
            return new
        todo += [x for x in (getattr(ref, "old", None), new, getattr(ref, "ref", None)) if x is not None]
    return None


def _timed(fn, *args) -> float:  # noqa: ANN001, ANN002 - a callable and its arguments
    """Wall time of ``fn(*args)``, s."""
    t0 = time.perf_counter()
    fn(*args)
    return time.perf_counter() - t0


# ---- latency in the anytime mode, and the cost per sample (section planner-latency, planner-samples) ------

#: Anytime budgets of the latency section, s.
LATENCY_BUDGETS = (0.02, 0.05, 0.1)
#: Work budgets of the samples section: (scenario file, samples).
SAMPLE_RUNS = (("ridge.toml", 600), ("theatre.toml", 2000))


def latency(n_seeds: int) -> dict[str, object]:
    """First-path latency from the call and success/length at each anytime budget, ridge, world built.

    One plan first builds the line-of-sight tables and the lattice (a world a session has planned on
    before); then for each seed ``100 + k`` and each budget of :data:`LATENCY_BUDGETS` one ``rf.plan``.
    """
    import _report

    scn = rf.load_scenario(SCENARIO)
    world = rf.World.from_scenario(scn)
    rf.plan(scn, seed=0, world=world, max_samples=24)
    rows, figures = [], {}
    first_all: list[float] = []
    for budget in LATENCY_BUDGETS:
        ok, lengths, firsts, walls = 0, [], [], []
        for k in range(n_seeds):
            t0 = time.perf_counter()
            try:
                p = rf.plan(scn, seed=100 + k, time_budget_s=budget, world=world)
            except PlanningError:
                walls.append(time.perf_counter() - t0)
                continue
            walls.append(time.perf_counter() - t0)
            ok += 1
            lengths.append(p.length)
            firsts.append(p.first_solution_time_s)
        first_all += firsts
        med_len = float(np.median(lengths)) if lengths else float("nan")
        rows.append(
            [
                f"{1e3 * budget:.0f} ms",
                f"{ok}/{n_seeds}",
                round(med_len, 1),
                round(1e3 * float(np.median(firsts)), 1) if firsts else None,
                round(1e3 * float(np.percentile(firsts, 95)), 1) if firsts else None,
                round(1e3 * float(np.median(walls)), 1),
            ]
        )
        figures[f"success_{1e3 * budget:.0f}ms"] = ok / n_seeds
        figures[f"length_{1e3 * budget:.0f}ms_m"] = med_len
    five = sum(1 for k in range(5) if _valid_50ms(scn, world, k))
    figures["valid_50ms_seeds_100_104"] = f"{five}/5"
    figures["first_path_median_ms"] = 1e3 * float(np.median(first_all)) if first_all else None
    figures["first_path_p95_ms"] = 1e3 * float(np.percentile(first_all, 95)) if first_all else None
    tab = _report.table(
        [
            "budget",
            "valid plans",
            "median length [m]",
            "first path median [ms]",
            "first path p95 [ms]",
            "call median [ms]",
        ],
        rows,
        f"ridge, world built, seeds 100-{99 + n_seeds}",
    )
    what = (
        "rf.plan(ridge, seed=100+k, time_budget_s=B, world=world) on a world that has planned once (its "
        "line-of-sight tables and lattice in memory): valid plans of the seeds, the median length of the "
        "valid ones, and the time from the call to the first valid path (set-up included; median and p95 "
        "over every valid plan of every budget), against the 20/50/100 ms budgets themselves."
    )
    return _report.section("planner-latency", "Planner latency (anytime mode)", what, [tab], figures)


def _valid_50ms(scn, world, k: int) -> bool:  # noqa: ANN001
    try:
        rf.plan(scn, seed=100 + k, time_budget_s=0.05, world=world)
    except PlanningError:
        return False
    return True


def samples_per_second() -> dict[str, object]:
    """Samples per second of the RRT* on a work budget, and where a plan's time goes, ridge and theatre.

    The phases are timed by wrapping the planner's methods: the first solution (straight line, lattice),
    the candidates' polish, the injections' polish, the sample batches (the per-sample cost: samples /
    batch time), the final polish; each on a world that has planned once.
    """
    import _report
    from radarfly.planning import backends, rrt_star

    spent: dict[str, float] = defaultdict(float)

    def timed(owner, name: str, label: str):  # noqa: ANN001, ANN202
        original = getattr(owner, name)

        def wrapper(*a, **k):  # noqa: ANN002, ANN003, ANN202
            t0, c0 = time.perf_counter(), time.process_time()
            try:
                return original(*a, **k)
            finally:
                spent[label] += time.perf_counter() - t0
                spent[label + " cpu"] += time.process_time() - c0

        setattr(owner, name, wrapper)
        return original

    rows, figures = [], {}
    for file, n in SAMPLE_RUNS:
        scn = rf.load_scenario(ROOT / "scenarios" / file)
        world = rf.World.from_scenario(scn)
        rf.plan(scn, seed=0, world=world, max_samples=24)
        saved = [
            (rrt_star.RRTStar, "_first_solution", timed(rrt_star.RRTStar, "_first_solution", "first")),
            (rrt_star.RRTStar, "_seed_candidates", timed(rrt_star.RRTStar, "_seed_candidates", "candidates")),
            (rrt_star.RRTStar, "_inject", timed(rrt_star.RRTStar, "_inject", "injections")),
            (rrt_star.RRTStar, "_batch", timed(rrt_star.RRTStar, "_batch", "batches")),
            (backends, "polish", timed(backends, "polish", "final polish")),
        ]
        spent.clear()
        t0 = time.perf_counter()
        p = rf.plan(scn, seed=1, world=world, max_samples=n)
        total = time.perf_counter() - t0
        for owner, name, original in saved:
            setattr(owner, name, original)
        rate = p.iterations / spent["batches"] if spent["batches"] > 0 else float("nan")
        cpu_rate = p.iterations / spent["batches cpu"] if spent["batches cpu"] > 0 else float("nan")
        rows.append(
            [
                scn.name,
                p.iterations,
                round(rate),
                round(cpu_rate),
                *(
                    round(spent[k], 3)
                    for k in ("first", "candidates", "injections", "batches", "final polish")
                ),
                round(total, 3),
            ]
        )
        figures[f"samples_per_s_{scn.name}"] = rate
        figures[f"samples_per_cpu_s_{scn.name}"] = cpu_rate
        figures[f"plan_s_{scn.name}_{n}_samples"] = total
    tab = _report.table(
        [
            "scenario",
            "samples",
            "samples/s (batches)",
            "samples per CPU-s (batches)",
            "first path [s]",
            "candidates' polish [s]",
            "injections [s]",
            "batches [s]",
            "final polish [s]",
            "plan [s]",
        ],
        rows,
    )
    what = (
        "rf.plan on a work budget (ridge 600 samples, theatre 2000), world built: samples per wall second "
        "and per CPU second (the process's CPU time: what a quiet machine gives) of the sample batches alone "
        "(nearest, steer, neighbours, lazy edge checks, rewiring) and the wall seconds of each phase of the "
        "plan; the phases other than the batches are a fixed amount of work per plan."
    )
    return _report.section("planner-samples", "Planner cost per sample", what, [tab], figures)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="budgets 0.5 and 1 s, 2 seeds, weight 0 only")
    parser.add_argument("--no-write", action="store_true", help="print only; write no results")
    parser.add_argument("--replanning", action="store_true", help="only the replanning benchmark")
    parser.add_argument(
        "--latency",
        action="store_true",
        help="only the anytime latency (20 seeds; --quick 5) and samples-per-second sections",
    )
    args = parser.parse_args()
    if args.latency:
        import _report

        sections = [latency(5 if args.quick else 20), samples_per_second()]
        for sec in sections:
            print(sec["title"], sec["figures"])
            for t in sec["tables"]:
                print(t["columns"])
                for r in t["rows"]:
                    print(r)
        if not args.no_write:
            _report.write_results("planner-latency", sections)
        return
    if args.replanning:
        sec = replanning(5 if args.quick else 20)
        print(json.dumps(sec, indent=1))
        if not args.no_write:
            write_results("planner_replanning", [sec])
        return
    budgets = BUDGETS[:2] if args.quick else BUDGETS
    seeds = SEEDS[:2] if args.quick else SEEDS
    weights = WEIGHTS[:1] if args.quick else WEIGHTS
    scn = rf.load_scenario(SCENARIO)
    world = rf.World.from_scenario(scn)
    blocks = {w: run_weight(scn, world, w, budgets, seeds) for w in weights}
    what = (
        "radarfly's RRT* on `scenarios/ridge.toml` against OMPL's RRTstar and InformedRRTstar and the grid "
        "reference REF (Dijkstra on 10 m voxels, then the polish), all on the same world, validity checker "
        "(edges checked every 2 m) and edge cost, at each time budget; medians over "
        f"{len(seeds)} seeds of the length or cost and its excess over REF, the exposure integral and the "
        "time to the first solution. OMPL rows are the planners' own paths for the whole budget; `+ polish` "
        "rows add radarfly's polish after the budget (its time shown). Also jacksboro (a real DEM) with its "
        "own budget."
    )
    sec = section(
        "planner",
        "Planner",
        what,
        tables=[*(table(block, w, budgets) for w, block in blocks.items()), jacksboro(seeds)],
        images=[f"img/{IMG.name}"],
    )
    print(json.dumps(sec, indent=1))
    if not args.no_write:
        plot(blocks, budgets, IMG)
        write_results("planner", [sec])


if __name__ == "__main__":
    main()
