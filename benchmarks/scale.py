"""Theatre scale: planning time (set-up and search) and peak memory against world size and radar count.

Synthetic hilly worlds made from a seed (:func:`scale_scenario`): a square of side L with 8 Gaussian hills
(heights 40-150 m, sigma 4-10 % of L), a 300 m ceiling, radars placed uniformly at random (none within
R + 100 m of the start or the goal), the mission corner to corner at 20 m above the ground, the default
RRT* planner. Each case runs in a fresh child process (``python benchmarks/scale.py --case ...``) with its
own empty table cache (cold), then once more on the same cache (warm); the child reports ``rf.plan``'s
set-up time (``Plan.info["setup_s"]``: validity checkers and line-of-sight tables), its time to the first
valid path (set-up included), its planning time against the budget's bound (1.1x the budget plus the
polish's share) and its peak resident memory (``ru_maxrss``, interpreter and imports included).

Sweeps: world size 1, 3, 10, 30 km with 50 radars of range 1.5-4.5 % of L; radar count 5, 50, 200, 1,000
on 10 km with ranges 150-450 m. The set-up time's growth exponent is fitted on each sweep (log-log least
squares), and the first valid path's. The targets: 20 km with 100 radars of 0.5-1.5 km (cold and warm),
50 km with 200 radars of 0.5-1.5 km (cold, peak memory; on its own 60 s budget and on the others' 10 s).
Table building alone: local processes 1 vs 2 and a Dask LocalCluster of 1 vs 2 workers on the 20 km
world's tables (cache off).

Run: ``.venv/bin/python benchmarks/scale.py`` (~10 min here; writes docs/img/scale.png and
``benchmarks/results/scale.json``). ``--quick`` runs smaller sweeps and leaves out the 50 km cases and
the Dask table building (``benchmarks/scale_tables.py`` measures it). The bundled theatre's set-up from the disk
cache is timed too, before (every table read, then stacked) and after the stacked file (mapped).
"""

from __future__ import annotations

import json
import os
import re
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))  # for _report when run as a script

from _report import ROOT, section, table, write_results  # noqa: E402

PY = sys.executable
FIG = ROOT / "docs" / "img" / "scale.png"
#: Wall-clock limit of one child (a case whose plan overruns its budget is recorded as timed out).
CASE_TIMEOUT_S = 240


def scale_scenario(
    side: float, n_radars: int, r_lo: float, r_hi: float, seed: int = 1, budget_s: float = 30.0
) -> dict[str, Any]:
    """The scenario table of a synthetic hilly world of side ``side`` m with ``n_radars`` radars."""
    rng = np.random.default_rng(seed)
    hills = [
        {
            "x": float(rng.uniform(0, side)),
            "y": float(rng.uniform(0, side)),
            "height": float(rng.uniform(40.0, 150.0)),
            "sigma": float(rng.uniform(0.04, 0.10) * side),
        }
        for _ in range(8)
    ]
    start, goal = np.array([0.03, 0.03]) * side, np.array([0.97, 0.97]) * side
    radars: list[dict[str, Any]] = []
    while len(radars) < n_radars:
        p, r = rng.uniform(0, side, 2), float(rng.uniform(r_lo, r_hi))
        if min(np.linalg.norm(p - start), np.linalg.norm(p - goal)) < r + 100.0:
            continue
        radars.append({"name": f"R{len(radars) + 1}", "position": [float(p[0]), float(p[1])], "range": r})
    return {
        "name": f"scale-{side / 1000:g}km-{n_radars}",
        "seed": seed,
        "world": {"bounds": [[0.0, side], [0.0, side], [0.0, 300.0]]},
        "terrain": {"kind": "hills", "hills": hills},
        "radars": radars,
        "mission": {
            "start": [*map(float, start), 20.0],
            "goal": [*map(float, goal), 20.0],
            "clearance": 10.0,
            "margin": 10.0,
        },
        "planner": {"time_budget_s": budget_s, "max_iterations": 4000},
    }


# ---- one case, in a child process -------------------------------------------------------------------


def run_case(side: float, n: int, r_lo: float, r_hi: float, seed: int, budget_s: float) -> dict[str, Any]:
    """Plan once in this process (the child): set-up, first path, totals, peak memory."""
    import radarfly as rf
    from radarfly.errors import PlanningError
    from radarfly.planning.backends import polish_reserve
    from radarfly.planning.budget import SetupTimeoutError
    from radarfly.scenario import Scenario

    scn = Scenario.from_dict(scale_scenario(side, n, r_lo, r_hi, seed, budget_s))
    world = rf.World.from_scenario(scn)
    out: dict[str, Any] = {"side": side, "radars": n, "budget_s": budget_s}
    # The budget's bound: the plan returns within 1.1x its budget plus the polish's share.
    out["bound_s"] = 1.1 * budget_s + polish_reserve(budget_s)
    t0 = time.perf_counter()
    try:
        plan = rf.plan(scn, world=world)
        out.update(found=True, setup_s=plan.info["setup_s"], first_s=plan.first_solution_time_s)
        out.update(planning_s=plan.planning_time_s, search_end_s=plan.info["search_end_s"])
        # The first path's raw cost (its length: exposure weight 0) and the returned, polished length.
        out.update(iterations=plan.iterations, length=plan.length, first_cost=float(plan.history[0][1]))
    except SetupTimeoutError as exc:  # the cold table build stopped at the budget's end, its tables cached
        out.update(found=False, setup_s=exc.setup_s, first_s=float("nan"), interrupted=[exc.built, exc.total])
        out["error"] = str(exc)[:200]
    except PlanningError as exc:
        m = re.search(r"set-up took ([0-9.]+) s", str(exc))
        out.update(found=False, setup_s=float(m.group(1)) if m else float("nan"), first_s=float("nan"))
        out["error"] = str(exc)[:160]
    out["plan_s"] = time.perf_counter() - t0  # rf.plan's wall time: planning_s and the result's metrics
    tables = [r.horizon for r in world.radars if r.horizon is not None and r.horizon.is_built]
    out["tables"] = len(tables)
    out["table_mib"] = sum(t.slope.nbytes for t in tables) / 2**20
    out["peak_mib"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
    return out


def child(
    side: float, n: int, r_lo: float, r_hi: float, cache: Path, seed: int = 1, budget: float = 10.0
) -> dict:
    """Run :func:`run_case` in a fresh interpreter with the table cache at ``cache``."""
    env = {**os.environ, "RADARFLY_CACHE_DIR": str(cache), "PYTHONPATH": str(ROOT / "src")}
    args = [PY, __file__, "--case", *(str(v) for v in (side, n, r_lo, r_hi, seed, budget))]
    try:
        done = subprocess.run(
            args, env=env, capture_output=True, text=True, timeout=CASE_TIMEOUT_S, check=False
        )
    except subprocess.TimeoutExpired:
        return {"side": side, "radars": n, "found": False, "error": f"timed out after {CASE_TIMEOUT_S} s"}
    lines = [ln for ln in done.stdout.splitlines() if ln.startswith("{")]
    if not lines:
        return {"side": side, "radars": n, "found": False, "error": done.stderr[-300:]}
    return dict(json.loads(lines[-1]))


def cold_and_warm(side: float, n: int, r_lo: float, r_hi: float, **kw: Any) -> tuple[dict, dict]:
    with tempfile.TemporaryDirectory(prefix="radarfly-scale-") as tmp:
        cold = child(side, n, r_lo, r_hi, Path(tmp), **kw)
        warm = child(side, n, r_lo, r_hi, Path(tmp), **kw)
    print(f"  {side / 1000:g} km, {n} radars: cold {cold}\n    warm {warm}", flush=True)
    return cold, warm


# ---- the bundled theatre: set-up from the disk cache, before and after the stacked file -------------

THEATRE = ROOT / "scenarios" / "theatre.toml"


def run_theatre(mode: str) -> dict[str, Any]:
    """In a child: ``build`` the theatre's tables (no deadline), or plan it once and time the set-up.

    ``before``: the set-up as it was before the stacked file (every table read from its own file, then
    stacked; the stacked file is neither read nor written); ``warm``: as it is now (the stacked file
    mapped when it is there, else written).
    """
    import radarfly as rf
    from radarfly.errors import PlanningError
    from radarfly.world import table_cache

    scn = rf.load_scenario(THEATRE)
    world = rf.World.from_scenario(scn)
    if mode == "build":
        stats = world.prepare_tables(extra=scn.mission.margin)
        return {"mode": mode, "seconds": stats.seconds, "tables": stats.computed, "workers": stats.workers}
    if mode == "before":
        table_cache.load_stacked = lambda key, size: None  # type: ignore[assignment]
        table_cache.store_stacked = lambda key, parts: False  # type: ignore[assignment]
    out: dict[str, Any] = {"mode": mode}
    try:
        plan = rf.plan(scn, world=world)
        out.update(
            setup_s=plan.info["setup_s"], first_s=plan.first_solution_time_s, plan_s=plan.planning_time_s
        )
    except PlanningError as exc:  # the set-up took the budget: its time is in the message
        out["error"] = str(exc)[:200]
        m = re.search(r"set-up took ([0-9.]+) s", str(exc))
        if m:
            out["setup_s"] = float(m.group(1))
    out["peak_mib"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
    return out


def theatre_setup() -> dict[str, dict[str, Any]]:
    """The theatre's tables built once (own cache), then set-up before / first run now / warm now."""
    out: dict[str, dict[str, Any]] = {}
    with tempfile.TemporaryDirectory(prefix="radarfly-theatre-") as tmp:
        env = {**os.environ, "RADARFLY_CACHE_DIR": tmp, "PYTHONPATH": str(ROOT / "src")}
        for label, mode in (("build", "build"), ("before", "before"), ("first", "warm"), ("warm", "warm")):
            done = subprocess.run(
                [PY, __file__, "--theatre", mode], env=env, capture_output=True, text=True, check=False
            )
            lines = [ln for ln in done.stdout.splitlines() if ln.startswith("{")]
            out[label] = dict(json.loads(lines[-1])) if lines else {"error": done.stderr[-300:]}
            print(f"  theatre {label}: {out[label]}", flush=True)
        out["stacked_mib"] = {
            "size": sum(p.stat().st_size for p in Path(tmp).glob("horizon/stack-*")) / 2**20
        }
    return out


# ---- table building alone: local processes and Dask -------------------------------------------------


def table_building(
    side: float, n: int, r_lo: float, r_hi: float, seed: int = 1, quick: bool = False
) -> dict[str, float]:
    """Best wall seconds to build the world's tables (cache off) on 1 and 2 local processes and Dask workers.

    Measured by ``benchmarks/scale_tables.py`` (1 and 2 alternated in the same run; it writes its own
    section with the CPU time of each worker and the parallel fraction).
    """
    from scale_tables import best, measure

    runs = measure((side, n, r_lo, r_hi, seed), rounds=2 if quick else 5, dask=not quick)
    out = {name: best(r) for name, r in runs.items()}
    print(f"  table building: {out}", flush=True)
    return out


# ---- the report -------------------------------------------------------------------------------------


def exponent(x: list[float], y: list[float]) -> float:
    ok = [(a, b) for a, b in zip(x, y, strict=True) if np.isfinite(b) and b > 0]
    if len(ok) < 2:
        return float("nan")
    lx, ly = np.log([a for a, _ in ok]), np.log([b for _, b in ok])
    return float(np.polyfit(lx, ly, 1)[0])


def figure(
    size_rows: list[dict], count_rows: list[dict], k_size: float, k_count: float, k_first: list[float]
) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(10, 4))
    for ax, rows, key, label, k, kf in (
        (axes[0], size_rows, "side", "world side, km", k_size, k_first[0]),
        (axes[1], count_rows, "radars", "radars", k_count, k_first[1]),
    ):
        x = [r[key] / (1000.0 if key == "side" else 1.0) for r in rows]
        ax.loglog(x, [r.get("setup_s", np.nan) for r in rows], "o-", label=f"set-up, cold (slope {k:.2f})")
        ax.loglog(
            x,
            [r.get("first_s", np.nan) for r in rows],
            "s--",
            label=f"first valid path, cold (slope {kf:.2f})",
        )
        ax.loglog(x, [r.get("warm_setup_s", np.nan) for r in rows], "^:", label="set-up, warm cache")
        ax2 = ax.twinx()
        ax2.semilogx(x, [r.get("peak_mib", np.nan) for r in rows], "k.-", alpha=0.4)
        ax2.set_ylabel("peak memory, MiB (grey)")
        ax.set_xlabel(label)
        ax.set_ylabel("seconds")
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=7, loc="upper left")
    axes[0].set_title("50 radars, ranges 1.5-4.5 % of the side")
    axes[1].set_title("10 km, ranges 150-450 m")
    fig.tight_layout()
    FIG.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(FIG, dpi=110)


def fmt(v: Any, spec: str = ".2f") -> str:
    return "-" if v is None or (isinstance(v, float) and not np.isfinite(v)) else format(v, spec)


def plan_time(r: dict) -> float | None:
    """The plan's time against its budget: ``planning_s`` (set-up, search, polish), or rf.plan's wall."""
    return r.get("planning_s", r.get("plan_s"))


def within_bound(r: dict) -> str:
    """Whether the plan returned within 1.1x its budget plus the polish's share ('yes, set-up stopped N/M':
    the cold table build was stopped at the budget's end with N of M radars built and cached)."""
    t, bound = plan_time(r), r.get("bound_s")
    if t is None or bound is None:
        return "-"
    if t <= bound:
        return (
            f"yes, set-up stopped {r['interrupted'][0]}/{r['interrupted'][1]}"
            if "interrupted" in r
            else "yes"
        )
    return "set-up" if r.get("setup_s", 0.0) >= r.get("budget_s", np.inf) else "NO"


COLUMNS = [
    "world",
    "radars",
    "tables built",
    "set-up cold s",
    "first path cold s",
    "set-up warm s",
    "first path warm s",
    "plan s cold / warm of budget",
    "within bound cold / warm",
    "peak MiB",
    "tables MiB",
    "path found",
]


def num(v: Any, digits: int = 2) -> float | None:
    """A figure rounded for the results file, None where there is none."""
    return None if v is None or (isinstance(v, float) and not np.isfinite(v)) else round(float(v), digits)


def table_rows(rows: list[dict]) -> list[list[object]]:
    out: list[list[object]] = []
    for r in rows:
        w = r.get("warm", {})
        out.append(
            [
                f"{r['side'] / 1000:g} km",
                r["radars"],
                r.get("tables"),
                num(r.get("setup_s")),
                num(r.get("first_s")),
                num(r.get("warm_setup_s")),
                num(r.get("warm_first_s")),
                f"{fmt(plan_time(r))} / {fmt(plan_time(w))} of {fmt(r.get('budget_s'), 'g')}",
                f"{within_bound(r)} / {within_bound(w)}",
                num(r.get("peak_mib"), 0),
                num(r.get("table_mib"), 1),
                bool(r.get("found")),
            ]
        )
    return out


def merged(side: float, n: int, r_lo: float, r_hi: float, **kw: Any) -> dict:
    cold, warm = cold_and_warm(side, n, r_lo, r_hi, **kw)
    return {**cold, "warm_setup_s": warm.get("setup_s"), "warm_first_s": warm.get("first_s"), "warm": warm}


def main(quick: bool = False) -> None:
    t_start = time.perf_counter()
    sides = [1000.0, 3000.0, 10000.0] if quick else [1000.0, 3000.0, 10000.0, 30000.0]
    counts = [5, 50, 200] if quick else [5, 50, 200, 1000]
    print("size sweep", flush=True)
    size_rows = [merged(L, 50, 0.015 * L, 0.045 * L) for L in sides]
    print("count sweep", flush=True)
    count_rows = [merged(10000.0, n, 150.0, 450.0) for n in counts]
    print("targets", flush=True)
    # Seed 3: the first seed whose 20 km world has a path within 4,000 samples (seeds 1, 2: none found).
    t20 = merged(20000.0, 100, 500.0, 1500.0, seed=3)
    t50 = merged(50000.0, 200, 500.0, 1500.0, seed=3, budget=60.0) if not quick else {}
    # The same world on the 10 s budget of the other cases: the polish must keep its deadline there.
    t50b = merged(50000.0, 200, 500.0, 1500.0, seed=3, budget=10.0) if not quick else {}
    build = table_building(20000.0, 100, 500.0, 1500.0, seed=3, quick=quick)
    print("theatre", flush=True)
    th = theatre_setup()
    k_size = exponent([r["side"] for r in size_rows], [r.get("setup_s", np.nan) for r in size_rows])
    k_count = exponent([r["radars"] for r in count_rows], [r.get("setup_s", np.nan) for r in count_rows])
    k_first = [
        exponent([r["side"] for r in size_rows], [r.get("first_s", np.nan) for r in size_rows]),
        exponent([r["radars"] for r in count_rows], [r.get("first_s", np.nan) for r in count_rows]),
    ]
    figure(size_rows, count_rows, k_size, k_count, k_first)
    runs = [x for r in (*size_rows, *count_rows, t20, t50, t50b) if r for x in (r, r.get("warm", {})) if x]
    held = sum(within_bound(x).startswith("yes") for x in runs)
    stopped = sum("interrupted" in x for x in runs)
    setup_only = sum(within_bound(x) == "set-up" for x in runs)
    after = [x["plan_s"] - x["planning_s"] for x in runs if "planning_s" in x]
    local = build.get("local 1", np.nan) / build.get("local 2", np.nan)
    dask = build.get("dask 1", np.nan) / build.get("dask 2", np.nan) if "dask 2" in build else float("nan")
    what = (
        "Planning time (set-up and search) and peak memory against world size and radar count on synthetic "
        "hilly worlds from a seed (8 Gaussian hills of 40-150 m, ceiling 300 m, radars uniformly at random), "
        "the mission corner to corner, the default RRT* (max_iterations 4000). Each case is a fresh process "
        "on an empty horizon-table cache (cold), then a second one on the same cache (warm). Set-up: "
        '`Plan.info["setup_s"]`; first path: `first_solution_time_s` (set-up included); plan s: '
        "`Plan.planning_time_s`, within bound when at most 1.1x the budget plus the polish's share; peak: "
        "the child's `ru_maxrss` (interpreter and imports included). Targets: 20 km with 100 radars, first "
        "path <= 10 s cold and <= 2 s warm; 50 km with 200 radars, first path <= 60 s cold within 4 GiB."
        + (
            " Quick mode (`--quick`): smaller sweeps, no 50 km case, table building 2 rounds, no Dask."
            if quick
            else ""
        )
    )
    targets = [r for r in (t20, t50, t50b) if r]
    figures: dict[str, object] = {
        "set-up growth exponent with the world's side": round(k_size, 2),
        "first valid path growth exponent with the side": round(k_first[0], 2),
        "set-up growth exponent with the radar count": round(k_count, 2),
        "first valid path growth exponent with the count": round(k_first[1], 2),
        "plans within their bound": f"{held} of {len(runs)}",
        "plans that ended right after a cold table build longer than the budget": setup_only,
        "cold table builds stopped at the budget's end": stopped,
        "rf.plan's time after the budget (re-check, cost, exposure), max s": num(
            max(after) if after else None
        ),
        "20 km, 100 radars: first path cold, s": num(t20.get("first_s")),
        "20 km, 100 radars: first path warm, s": num(t20.get("warm_first_s")),
    }
    if t50:
        figures["50 km, 200 radars: first path cold, s"] = num(t50.get("first_s"))
        figures["50 km, 200 radars: peak MiB"] = num(t50.get("peak_mib"), 0)
    figures["table building of the 20 km world, s"] = ", ".join(f"{k}: {v:.2f}" for k, v in build.items())
    figures["table building speed-up on 2 of 1, local processes"] = num(local)
    figures["table building speed-up on 2 of 1, Dask LocalCluster"] = num(dask)
    figures["theatre: tables built cold (no deadline), s"] = num(th["build"].get("seconds"))
    figures["theatre: set-up from the cache, every table read then stacked, s"] = num(
        th["before"].get("setup_s")
    )
    figures["theatre: first warm start (the stacked file written), s"] = num(th["first"].get("setup_s"))
    figures["theatre: warm start, the stacked file mapped, s"] = num(th["warm"].get("setup_s"), 3)
    figures["theatre: stacked file, MiB"] = num(th["stacked_mib"]["size"], 0)
    figures["theatre: peak MiB, warm"] = num(th["warm"].get("peak_mib"), 0)
    figures["whole run, s"] = round(time.perf_counter() - t_start)
    sec = section(
        "scale",
        "Theatre scale",
        what,
        tables=[
            table(
                COLUMNS, table_rows(size_rows), title="World size (50 radars, ranges 1.5-4.5 % of the side)"
            ),
            table(COLUMNS, table_rows(count_rows), title="Radar count (10 km, ranges 150-450 m)"),
            table(COLUMNS, table_rows(targets), title="Targets (ranges 0.5-1.5 km, seed 3)"),
        ],
        figures=figures,
        images=["img/scale.png"],
    )
    print(json.dumps(sec, indent=1))
    write_results("scale", [sec])


if __name__ == "__main__":
    if len(sys.argv) > 2 and sys.argv[1] == "--theatre":
        print(json.dumps(run_theatre(sys.argv[2])))
    elif len(sys.argv) > 1 and sys.argv[1] == "--case":
        side, n, r_lo, r_hi, seed, budget = sys.argv[2:8]
        res = run_case(float(side), int(n), float(r_lo), float(r_hi), int(seed), float(budget))
        print(json.dumps(res))
    else:
        main(quick="--quick" in sys.argv)
