"""``radarfly tune`` one candidate at a time against its phases flown in lockstep, in the same run.

For each controller: :func:`radarfly.tuning.optimise.tune` with ``batch=None`` (every flight alone, the
specification) and with the default batch (each phase of the differential evolution evaluated in one
lockstep by replaying the optimiser, :mod:`radarfly.tuning.replay`), the same seed and budget; the ratio is
the one-by-one wall time over the batched one, and the two results are compared (best point, history).

    python benchmarks/tune.py                               # --budget 48, every tunable controller
    python benchmarks/tune.py --budget 16 --controllers pid
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _report import section, table, write_results  # noqa: E402
from radarfly.tuning import replay as replay_module  # noqa: E402
from radarfly.tuning.optimise import tune  # noqa: E402
from radarfly.tuning.space import TUNABLE  # noqa: E402


def _counted_replay() -> list[int]:
    """Count the lockstep batches (candidates per batch) of the next batched tune."""
    sizes: list[int] = []
    real = replay_module.replay

    def counting(solve, evaluate_many, cost, phase, on_confirmed=None):  # type: ignore[no-untyped-def]
        def many(keys):  # type: ignore[no-untyped-def]
            sizes.append(len(keys))
            return evaluate_many(keys)

        return real(solve, many, cost, phase, on_confirmed)

    import radarfly.tuning.optimise as optimise

    optimise.replay = counting  # type: ignore[assignment]
    return sizes


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--budget", type=int, default=48)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--controllers", nargs="+", default=list(TUNABLE))
    args = ap.parse_args()
    load = os.getloadavg()[0]
    rows, figures = [], {}
    for name in args.controllers:
        t0 = time.perf_counter()
        alone = tune(name, seed=args.seed, budget=args.budget, batch=None)
        t1 = time.perf_counter()
        sizes = _counted_replay()
        together = tune(name, seed=args.seed, budget=args.budget)
        t2 = time.perf_counter()
        same_x = together.x == alone.x and [h[0] for h in together.history] == [h[0] for h in alone.history]
        worst = max(
            abs(b.cost - a.cost) / max(abs(a.cost), 1e-12)
            for (_, a), (_, b) in zip(alone.history, together.history, strict=True)
        )
        ratio = (t1 - t0) / (t2 - t1)
        rows.append(
            [
                name,
                alone.evaluations,
                round(t1 - t0, 1),
                round(t2 - t1, 1),
                round(ratio, 2),
                len(sizes),
                sum(sizes),
                same_x,
                f"{worst:.1e}",
            ]
        )
        figures[f"{name} speed-up"] = round(ratio, 2)
        print(rows[-1], flush=True)
    figures["load_1min"] = round(load, 2)
    what = (
        f"`radarfly tune --budget {args.budget} --seed {args.seed}` per controller: every candidate's four "
        "training flights one by one (`batch=None`) against each phase of the differential evolution "
        "(the first population, each generation) flown in lockstep by replaying the optimiser, in the same "
        "run; ratio = one-by-one wall time / batched wall time. 'lockstep calls' and 'candidates flown' "
        "count the replay's batches and the candidates they flew (a wrong guess flies a few twice over); "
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
                    "ratio",
                    "lockstep calls",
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
