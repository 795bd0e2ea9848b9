"""Many flights in lockstep (``rf.fly_many``) against the same flights flown one by one (``rf.fly``).

For each controller: N disturbed helix flights (every disturbance on, seeds 0..N-1) flown by
``rf.fly_many`` in one batch and by ``rf.fly`` one after another, in the same run; the throughput ratio is
the one-by-one wall time over the lockstep's. The largest difference of the logged states between the two
is reported beside it (the lockstep is equal to the single flight to 1e-9).

    python benchmarks/batch.py                 # 64 flights of 10 s per controller
    python benchmarks/batch.py --n 8 --duration 3 --controllers pid
"""

from __future__ import annotations

import argparse
import contextlib
import os
import sys
import time
from collections.abc import Iterator
from pathlib import Path

# one BLAS thread on both sides: the QPs are small, and a threaded BLAS on the shared 2-core machine spends
# milliseconds per call spinning (set before numpy is imported; an explicit setting is kept)
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent))
import radarfly as rf  # noqa: E402
from _disturbed import ALL_ON  # noqa: E402
from _report import section, table, write_results  # noqa: E402
from radarfly.scenario import DisturbanceConfig  # noqa: E402
from radarfly.sim import batch_fused  # noqa: E402
from radarfly.sim.references import Helix  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
STATE = ("pos", "vel", "euler", "omega", "motor_speeds")


@contextlib.contextmanager
def _step_by_step() -> Iterator[None]:
    """The lockstep without its compiled runs (every step through Python), for the comparison."""
    fusable = batch_fused.fusable
    batch_fused.fusable = lambda *a: False  # type: ignore[assignment]
    try:
        yield
    finally:
        batch_fused.fusable = fusable


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=64, help="flights per controller (one batch)")
    ap.add_argument("--duration", type=float, default=10.0, help="simulated seconds per flight")
    ap.add_argument("--controllers", nargs="+", default=["pid", "lqr", "lpv-mpc-itasmc"])
    ap.add_argument("--scale-n", type=int, default=256, help="a larger batch, PID only (0: skip)")
    ap.add_argument("--scale-duration", type=float, default=2.0, help="its flights' simulated seconds")
    ap.add_argument("--repeats", type=int, default=3, help="lockstep runs per controller (median)")
    ap.add_argument("--no-write", action="store_true", help="print only; do not write the results file")
    args = ap.parse_args()
    scn = rf.load_scenario(ROOT / "scenarios" / "open.toml")
    scn = scn.model_copy(update={"disturbance": DisturbanceConfig(**ALL_ON)})
    rows, figures = [], {}
    runs = [(name, args.n, args.duration) for name in args.controllers]
    if args.scale_n:
        runs.append(("pid", args.scale_n, args.scale_duration))
    for name, n, duration in runs:
        helix = Helix(duration=duration)
        seeds = list(range(n))
        # imports, caches and the compiled plant's load outside the timing
        rf.fly(scn, name, 0, trajectory=Helix(duration=0.2))
        rf.fly_many([scn] * 2, name, seeds=[0, 1], trajectory=Helix(duration=0.2))
        times, stepwise = [], []
        for _ in range(args.repeats):  # the lockstep is short: the median of a few runs
            t0 = time.perf_counter()
            many = rf.fly_many([scn] * n, name, seeds=seeds, batch=n, trajectory=helix)
            times.append(time.perf_counter() - t0)
            t0 = time.perf_counter()
            with _step_by_step():
                rf.fly_many([scn] * n, name, seeds=seeds, batch=n, trajectory=helix)
            stepwise.append(time.perf_counter() - t0)
        t_many, t_steps = float(np.median(times)), float(np.median(stepwise))
        t0 = time.perf_counter()
        ones = [rf.fly(scn, name, s, trajectory=helix) for s in seeds]
        t_ones = time.perf_counter() - t0
        diff = max(
            float(np.max(np.abs(getattr(a.log, c) - getattr(b.log, c))))
            for a, b in zip(many, ones, strict=True)
            for c in STATE
        )
        ok = sum(r.ok for r in many)
        ratio = t_ones / t_many
        sim_s = n * duration
        rows.append([name, n, duration, ok, round(t_ones, 2), round(t_steps, 2), round(t_many, 2),
                     round(ratio, 1), round(sim_s / t_ones, 1), round(sim_s / t_many, 1),
                     f"{diff:.1e}"])  # fmt: skip
        tag = name if n == args.n else f"{name}_{n}"
        figures[f"throughput_ratio_{tag}"] = round(ratio, 2)
        figures[f"max_state_difference_{tag}"] = diff
        figures[f"compiled_runs_speedup_{tag}"] = round(t_steps / t_many, 2)
        print(
            f"{name}: one by one {t_ones:.2f} s, lockstep {t_many:.2f} s (step by step {t_steps:.2f} s), "
            f"ratio {ratio:.1f}x, diff {diff:.1e}"
        )
    load = os.getloadavg()[0]
    figures["load_1min"] = round(load, 2)
    cols = ["controller", "flights", "flight, s", "ok", "one by one, s", "lockstep step by step, s", "lockstep, s",
            "ratio", "RTF one by one", "RTF lockstep", "max |state diff|"]  # fmt: skip
    what = (
        f"{args.n} disturbed helix flights of {args.duration:g} s (and {args.scale_n} of "
        f"{args.scale_duration:g} s for PID, a larger batch) (wind, gusts, drag, force, mismatched "
        "plant, noise; seeds 0..N-1) per controller, flown by rf.fly_many in one batch against the same "
        "flights flown by rf.fly one by one, in the same run; ratio = one-by-one wall time / lockstep wall "
        "time (the median of three lockstep runs; preparation included on both sides). RTF is the "
        "aggregate real-time factor. Every controller is stepped as arrays (the cascade's vehicles with "
        "an active MPC constraint solve it with their own DAQP); with numba the plant, the control laws "
        "and the MPC's unconstrained step are compiled loops, and runs of steps are one compiled call "
        "(noise, control, log, plant, guards); 'lockstep step by step' is the same lockstep with those "
        "runs off (each step through Python), in the same run. One BLAS thread on both sides."
    )
    if not args.no_write:
        write_results(
            "batch", [section("batch", "Many flights in lockstep", what, [table(cols, rows)], figures)]
        )


if __name__ == "__main__":
    main()
