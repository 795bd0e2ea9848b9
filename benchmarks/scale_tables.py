"""Table building of the theatre world on 1 vs 2 workers: local processes and a Dask LocalCluster.

The 20 km world of ``benchmarks/scale.py`` (100 radars of 0.5-1.5 km, seed 3), its line-of-sight tables
built with the cache off (:meth:`radarfly.World.prepare_tables`) on a fresh world each time, alternating
1 and 2 workers for ``ROUNDS`` rounds in the same run so that both see the same load; the Dask clusters
(processes, 1 thread per worker) are started before the timing and kept across the rounds.

Reported per configuration: the best and median wall time, the CPU seconds each worker spent computing
(``TableBuildStats.worker_cpu_s``) and this process's own CPU during the call (its serial part: forking,
the counter; with 2 workers it also computes a share, which is not counted as serial). The machine is
shared with other jobs, so besides the wall-time ratio the section gives the CPU-time bound: the speed-up
2 idle cores would give, ``T1 / (max worker CPU + serial CPU)``, T1 the 1-worker CPU, and the parallel
fraction of Amdahl's law.

Run: ``.venv/bin/python benchmarks/scale_tables.py`` (~1 min); writes
``benchmarks/results/scale_tables.json``. ``benchmarks/scale.py`` calls :func:`measure` for its table-building line.
"""

from __future__ import annotations

import json
import os
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))  # for _report and scale when run as a script

from _report import section, table, write_results  # noqa: E402

ROUNDS = 5
DASK_ROUNDS = 3
WORLD = (20000.0, 100, 500.0, 1500.0, 3)  # side, radars, range low, range high, seed


def _one(scn: Any, **kw: Any) -> dict[str, Any]:
    import radarfly as rf

    world = rf.World.from_scenario(scn)
    c0 = time.process_time()
    stats = world.prepare_tables(**kw)
    main_cpu = time.process_time() - c0
    cpu = list(stats.worker_cpu_s)
    # the serial part: this process's CPU besides computing its own share of the tables
    serial = max(0.0, main_cpu - stats.main_cpu_s)
    return {
        "wall": stats.seconds,
        "cpu": cpu,
        "main_cpu": main_cpu,
        "serial": serial,
        "tables": stats.computed,
        "samples": stats.samples,
    }


def measure(
    world: tuple[float, int, float, float, int] = WORLD, rounds: int = ROUNDS, dask: bool = True
) -> dict[str, list[dict[str, Any]]]:
    """Alternate 1 and 2 workers ``rounds`` times locally, then on Dask; the runs of each configuration."""
    os.environ["RADARFLY_CACHE_DIR"] = "off"
    from radarfly.scenario import Scenario
    from scale import scale_scenario

    scn = Scenario.from_dict(scale_scenario(*world))
    runs: dict[str, list[dict[str, Any]]] = {"local 1": [], "local 2": []}
    for _ in range(rounds):
        for w in (1, 2):
            runs[f"local {w}"].append(_one(scn, workers=w))
    if not dask:
        return runs
    try:
        from distributed import Client, LocalCluster
    except ImportError:
        return runs
    clusters = {
        w: LocalCluster(n_workers=w, threads_per_worker=1, processes=True, dashboard_address=None)
        for w in (1, 2)
    }
    try:
        clients = {w: Client(c) for w, c in clusters.items()}
        for c in clients.values():
            c.run(lambda: os.environ.__setitem__("RADARFLY_CACHE_DIR", "off"))
            _one(scn, dask=c)  # warm the workers (imports) outside the timing
        for _ in range(min(rounds, DASK_ROUNDS)):
            for w in (1, 2):
                runs.setdefault(f"dask {w}", []).append(_one(scn, dask=clients[w]))
        for c in clients.values():
            c.close()
    finally:
        for c in clusters.values():
            c.close()
    return runs


def best(runs: list[dict[str, Any]]) -> float:
    return float(min(r["wall"] for r in runs))


def cpu_bound(one: list[dict[str, Any]], two: list[dict[str, Any]]) -> tuple[float, float, float, float]:
    """T1 (1-worker CPU), T2 (max worker CPU + serial CPU of 2), the bound T1/T2, Amdahl's fraction p.

    Each the least of its rounds: the CPU seconds of the same work vary by +-25 % here with the other
    jobs' contention (and the hypervisor's steal), the least contended round is the closest to the work.
    """
    t1 = float(min(sum(r["cpu"]) + r["serial"] for r in one))
    t2 = float(min(max(r["cpu"]) + r["serial"] for r in two))
    p = 2.0 * (1.0 - t2 / t1)
    return t1, t2, t1 / t2, p


def steal_ticks() -> tuple[int, int]:
    """(steal, total) CPU ticks of the machine so far (/proc/stat; zeros elsewhere)."""
    try:
        fields = [int(v) for v in Path("/proc/stat").read_text().split("\n", 1)[0].split()[1:]]
    except (OSError, ValueError):
        return 0, 0
    return (fields[7] if len(fields) > 7 else 0), sum(fields)


def report(runs: dict[str, list[dict[str, Any]]], seconds: float, steal: float) -> dict[str, object]:
    """The section: per configuration the wall times and CPU seconds, and the speed-ups."""
    first = runs["local 1"][0]
    rows = []
    for name, rs in runs.items():
        walls = [r["wall"] for r in rs]
        rows.append(
            [
                name,
                round(min(walls), 2),
                round(float(np.median(walls)), 2),
                "; ".join(" + ".join(f"{c:.2f}" for c in r["cpu"]) for r in rs),
                round(float(np.median([r["serial"] for r in rs])), 2),
            ]
        )
    figures: dict[str, object] = {}
    for kind in ("local", "dask"):
        if f"{kind} 2" not in runs:
            continue
        one, two = runs[f"{kind} 1"], runs[f"{kind} 2"]
        t1, t2, bound, p = cpu_bound(one, two)
        figures[f"{kind}: wall speed-up on 2 workers (best of each)"] = round(best(one) / best(two), 2)
        figures[f"{kind}: CPU-time bound T1 / T2"] = round(bound, 2)
        figures[f"{kind}: T1, CPU s of work on one worker"] = round(t1, 2)
        figures[f"{kind}: T2, the busier of two workers + the serial part, CPU s"] = round(t2, 2)
        figures[f"{kind}: parallel fraction p (Amdahl: speed-up 1 / (1 - p/2))"] = round(p, 2)
    figures["CPU time stolen by the hypervisor, %"] = round(100 * steal)
    figures["whole run, s"] = round(seconds)
    what = (
        f"Building the line-of-sight tables of the 20 km theatre world of `benchmarks/scale.py` "
        f"({first['tables']} tables, {first['samples'] / 1e6:.1f} M rays x range bins) with the cache off, a "
        f"fresh world each time, on 1 and 2 workers alternated {len(runs['local 1'])} times in the same run "
        f"(Dask LocalCluster {len(runs.get('dask 1', []))} times). The target is a speed-up of at least 1.7x "
        "on 2 workers. Since the cores are shared, the CPU-time bound gives the speed-up 2 idle cores would "
        "give: T1 (1-worker CPU) over T2 (the busier worker's CPU plus the serial part), each the least of "
        "its rounds."
    )
    return section(
        "scale_tables",
        "Table building: 1 vs 2 workers",
        what,
        tables=[
            table(
                ["workers", "best wall s", "median wall s", "CPU s per worker, each round", "serial CPU s"],
                rows,
            )
        ],
        figures=figures,
    )


def main() -> None:
    t0, (s0, n0) = time.perf_counter(), steal_ticks()
    runs = measure()
    s1, n1 = steal_ticks()
    steal = (s1 - s0) / max(1, n1 - n0)
    sec = report(runs, time.perf_counter() - t0, steal)
    print(json.dumps(sec, indent=1))
    write_results("scale_tables", [sec])


if __name__ == "__main__":
    main()
