"""``radarfly tune`` one candidate at a time against its phases flown in lockstep, in the same run.

For each controller: :func:`radarfly.tuning.optimise.tune` with ``batch=None`` (every flight alone, the
specification) and with the default batch (each phase of the differential evolution evaluated in lockstep
rounds by replaying the optimiser, :mod:`radarfly.tuning.replay`), the same seed and budget; the ratio is
the one-by-one time over the batched one, and the two results are compared (best point, history, costs).
Wall and CPU (process) time are both reported: on a shared machine the CPU time is the steadier figure.
The LQR design's caches are emptied before each timed run, so the batched run reuses none of the
one-by-one run's designs.
The compiled kernels (numba's cache) of both paths are loaded before the timings, once per process; the
loads are reported as figures, and the ratio with each path's load counted in too.

    python benchmarks/tune.py                               # --budget 48, PID and LQR
    python benchmarks/tune.py --budget 16 --controllers pid
    python benchmarks/tune.py --controllers pid lqr lpv-mpc-itasmc
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _report import section, table, write_results  # noqa: E402
from radarfly.control.lqr_design import _yaw_channel, lqr_design  # noqa: E402
from radarfly.tuning import replay as replay_module  # noqa: E402
from radarfly.tuning.objective import TrainingSet, evaluate, evaluate_many  # noqa: E402
from radarfly.tuning.optimise import tune  # noqa: E402
from radarfly.vehicle import VehicleParams  # noqa: E402


def _counted_replay() -> list[int]:
    """Count the lockstep rounds (candidates per round) of the batched tunes (clear it before each)."""
    sizes: list[int] = []
    real = replay_module.replay

    def counting(solve, evaluate_many, cost, phase, on_confirmed=None, **keywords):  # type: ignore[no-untyped-def]
        def many(keys):  # type: ignore[no-untyped-def]
            sizes.append(len(keys))
            return evaluate_many(keys)

        return real(solve, many, cost, phase, on_confirmed, **keywords)

    import radarfly.tuning.optimise as optimise

    optimise.replay = counting  # type: ignore[assignment]
    return sizes


def _timed(fn):  # type: ignore[no-untyped-def]
    """``fn()``, its wall and CPU time; the LQR designs' caches emptied first (no run reuses another's)."""
    lqr_design.cache_clear()
    _yaw_channel.cache_clear()
    w0, c0 = time.perf_counter(), time.process_time()
    out = fn()
    return out, time.perf_counter() - w0, time.process_time() - c0


def _load_kernels(names: list[str]) -> tuple[float, float]:
    """Each controller's untuned design on a short training set, alone and in lockstep: the compiled
    kernels' load (CPU s) of the single flight and of the lockstep."""
    short = TrainingSet.quick(duration=0.2)
    _, _, alone = _timed(lambda: [evaluate(n, {}, VehicleParams(), short) for n in names])
    _, _, together = _timed(lambda: [evaluate_many(n, [{}], VehicleParams(), short) for n in names])
    return alone, together


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--budget", type=int, default=48)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--controllers", nargs="+", default=["pid", "lqr"])
    ap.add_argument("--repeat", type=int, default=3, help="runs of each path; the medians are reported")
    args = ap.parse_args()
    load = os.getloadavg()[0]
    alone_load, kernels_cpu = _load_kernels(args.controllers)
    rows, figures = [], {}
    sizes = _counted_replay()
    for name in args.controllers:
        a_walls, a_cpus, t_walls, t_cpus = [], [], [], []
        for _ in range(args.repeat):  # alternated, so a change of the machine's load touches both
            alone, a_wall, a_cpu = _timed(
                lambda n=name: tune(n, seed=args.seed, budget=args.budget, batch=None)
            )
            sizes.clear()
            together, t_wall, t_cpu = _timed(lambda n=name: tune(n, seed=args.seed, budget=args.budget))
            a_walls.append(a_wall), a_cpus.append(a_cpu), t_walls.append(t_wall), t_cpus.append(t_cpu)
        a_wall, a_cpu = statistics.median(a_walls), statistics.median(a_cpus)
        t_wall, t_cpu = statistics.median(t_walls), statistics.median(t_cpus)
        same_x = together.x == alone.x and [h[0] for h in together.history] == [h[0] for h in alone.history]
        worst = max(
            abs(b.cost - a.cost) / max(abs(a.cost), 1e-12)
            for (_, a), (_, b) in zip(alone.history, together.history, strict=True)
        )
        ratio_wall, ratio_cpu = a_wall / t_wall, a_cpu / t_cpu
        ratio_cold = (a_cpu + alone_load) / (t_cpu + kernels_cpu)
        rows.append(
            [
                name,
                alone.evaluations,
                round(a_wall, 1),
                round(t_wall, 1),
                round(ratio_wall, 2),
                round(a_cpu, 1),
                round(t_cpu, 2),
                round(ratio_cpu, 2),
                round(ratio_cold, 2),
                len(sizes),
                sum(sizes),
                same_x,
                f"{worst:.1e}",
            ]
        )
        figures[f"{name} speed-up (CPU)"] = round(ratio_cpu, 2)
        figures[f"{name} speed-up (wall)"] = round(ratio_wall, 2)
        print(rows[-1], flush=True)
    figures["kernel load, lockstep, s (CPU)"] = round(kernels_cpu, 2)
    figures["kernel load, single flight, s (CPU)"] = round(alone_load, 2)
    figures["load_1min"] = round(load, 2)
    what = (
        f"`radarfly tune --budget {args.budget} --seed {args.seed}` per controller: every candidate's four "
        "training flights one by one (`batch=None`) against each phase of the differential evolution "
        "(the first population, each generation) flown in lockstep rounds by replaying the optimiser, in "
        f"the same run, each {args.repeat} times (medians, the two paths alternated); ratio = one-by-one "
        "time / batched time, wall and CPU. The compiled kernels of both "
        f"paths are loaded before the timings (single flight {alone_load:.2f} s, lockstep {kernels_cpu:.2f} s "
        "CPU in this run); 'ratio with load' counts each path's load in its CPU time. 'rounds' and "
        "'candidates flown' count the lockstep batches and "
        "the candidates they flew (the replay's guesses fly some that the one-by-one run never asks); "
        "'same result' compares the best point and the candidates' order, 'max rel cost diff' the costs."
    )
    sec = section(
        "tune_lockstep",
        f"radarfly tune --budget {args.budget}: one by one vs in lockstep",
        what,
        tables=[
            table(
                [
                    "controller",
                    "candidates",
                    "one by one, s",
                    "lockstep, s",
                    "ratio (wall)",
                    "one by one, CPU s",
                    "lockstep, CPU s",
                    "ratio (CPU)",
                    "ratio with load (CPU)",
                    "rounds",
                    "candidates flown",
                    "same result",
                    "max rel cost diff",
                ],
                rows,
            )
        ],
        figures=figures,
    )
    write_results("tune", [sec])


if __name__ == "__main__":
    main()
