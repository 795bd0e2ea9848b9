"""The batched CBF safety filter: 64 vehicles in one array step against 64 single filters, same run.

Run ``python benchmarks/cbf_batch.py`` (``--quick`` for fewer steps). Writes
``benchmarks/results/cbf_batch.json``:

1. **Step time.** 64 double-integrator flights in a world of hills (terrain shadows), five still radars, a
   pop-up and a mover are flown under their single :class:`SafetyFilter` and recorded; the recorded states
   and nominal commands are then replayed, per step, through the 64 single filters one after another and
   through one :class:`BatchSafetyFilter`, alternating, in the same run. Median wall time per step of
   both, their ratio, and the share of vehicle-steps that solved a QP; for two fleets: cruising (most
   vehicles far from every barrier) and encounters (every vehicle aimed at a radar).
2. **The QP of the active vehicles.** On the same replayed QPs: DAQP per QP through the filter's own
   ``FilterQP``, the shares of QPs of one and two rows, the share the compiled kernel solves in closed
   form (the KKT point of an active set of one or two rows, inside the limits) and its largest difference
   from DAQP's solution.
"""

from __future__ import annotations

import argparse
import copy
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from _report import section, table, write_results  # noqa: E402
from radarfly import VehicleParams  # noqa: E402
from radarfly.control.cbf import SafetyFilter  # noqa: E402
from radarfly.control.cbf import batch_kernel as kernel  # noqa: E402
from radarfly.control.cbf.batch import BatchSafetyFilter  # noqa: E402
from radarfly.control.cbf.qp import FilterQP  # noqa: E402
from radarfly.world import Radar, Terrain, World  # noqa: E402

PARAMS = VehicleParams()
BOUNDS = [[0.0, 1000.0], [0.0, 1000.0], [0.0, 200.0]]
HILLS = [(300.0, 600.0, 120.0, 120.0), (650.0, 350.0, 100.0, 100.0), (700.0, 750.0, 80.0, 90.0)]
RADARS = [
    Radar("R1", 250.0, 250.0, 150.0),
    Radar("R2", 500.0, 550.0, 170.0),
    Radar("R3", 800.0, 200.0, 140.0),
    Radar("R4", 450.0, 850.0, 120.0),
    Radar("R5", 850.0, 650.0, 130.0),
    Radar("P", 880.0, 420.0, 60.0, appears_at=2.0),
    Radar("M", 150.0, 800.0, 90.0, velocity=(4.0, -1.0)),
]
MISSION = {"margin": 10.0, "clearance": 10.0}
N = 64
DT = 0.05

Record = list[tuple[float, np.ndarray, np.ndarray, np.ndarray]]


def twin(f: SafetyFilter) -> SafetyFilter:
    """A filter of the same world and settings with its own state (as each flight has its own)."""
    g = copy.copy(f)
    g.qp = FilterQP(f.limits, f.qp.slack_weights)
    g.reset()
    return g


def clear_start(world: World, base: SafetyFilter, rng: np.random.Generator) -> np.ndarray:
    """A seeded start 40-80 m above the terrain, at least 30 m outside every keep-out sphere at t = 0."""
    while True:
        xy = rng.uniform(50.0, 950.0, 2)
        p = np.array([*xy, float(world.terrain.height(*xy)) + rng.uniform(40.0, 80.0)])
        terms = base.barrier_terms(p, np.zeros(3), 0.0)
        if all(terms[r.name][0] > 30.0 for r in world.radars if r.appears_at == 0.0):
            return p


def fleet(world: World, base: SafetyFilter, encounters: bool, steps: int, seed: int) -> list[Record]:
    """Fly N double integrators under their single filters; return each one's (t, p, v, v_nom) per step."""
    rng = np.random.default_rng(seed)
    antennas = [r.antenna for r in world.radars]
    out = []
    for i in range(N):
        p = clear_start(world, base, rng)
        if encounters or i % 8 == 0:
            goal = np.array(antennas[i % len(antennas)], dtype=float)
        else:
            goal = p + np.array([*rng.uniform(-40.0, 40.0, 2), 0.0])
        filt, v, rec = twin(base), np.zeros(3), []
        push = rng.normal(size=3) * 0.3
        for k in range(steps):
            a = 1.2 * (goal - p) - 2.0 * v
            vn = a * min(1.0, 6.0 / max(float(np.linalg.norm(a)), 1e-12))
            rec.append((k * DT, p.copy(), v.copy(), vn))
            flown, _info = filt.filter(k * DT, p, v, vn)
            acc = flown + push
            p, v = p + v * DT + 0.5 * acc * DT * DT, v + acc * DT
        out.append(rec)
    return out


def time_replay(base: SafetyFilter, records: list[Record], repeats: int) -> dict[str, float]:
    """Median per-step wall time of N single filters and of one batch (compiled, numpy) on the same steps."""
    steps = len(records[0])
    times: dict[str, list[float]] = {"single": [], "compiled": [], "numpy": []}
    solved, n_qp_steps, closed = 0, 0, 0
    for rep in range(repeats):
        singles = [twin(base) for _ in range(N)]
        batches = {
            "compiled": BatchSafetyFilter([twin(base) for _ in range(N)], compiled=kernel.AVAILABLE),
            "numpy": BatchSafetyFilter([twin(base) for _ in range(N)], compiled=False),
        }
        for k in range(steps):
            t = records[0][k][0]
            pos = np.array([r[k][1] for r in records])
            vel = np.array([r[k][2] for r in records])
            vn = np.array([r[k][3] for r in records])
            order = ["single", "compiled", "numpy"]
            order = order[(k + rep) % 3 :] + order[: (k + rep) % 3]  # each goes first in turn
            active: dict[str, int] = {}
            for name in order:
                t0 = time.perf_counter()
                if name == "single":
                    active[name] = sum(
                        bool(f.filter(t, pos[i], vel[i], vn[i])[1]["active"]) for i, f in enumerate(singles)
                    )
                else:
                    out = batches[name].filter(t, pos, vel, vn)
                    active[name] = int(out.active.sum())
                times[name].append(time.perf_counter() - t0)
                if name == "compiled" and rep == 0:
                    n_qp = int((out.active & (out.exitflag > 0)).sum())
                    solved += n_qp
                    n_qp_steps += n_qp > 0
            assert len(set(active.values())) == 1  # the same vehicles filtered
        if rep == 0:
            closed = batches["compiled"].closed_form_solves
    med = {name: float(np.median(v) * 1e6) for name, v in times.items()}
    return {
        "single_us": med["single"],
        "batch_us": med["compiled"],
        "numpy_us": med["numpy"],
        "ratio": med["single"] / med["compiled"],
        "numpy_ratio": med["single"] / med["numpy"],
        "qp_share": solved / (N * steps),
        "closed_share": closed / solved if solved else 0.0,
    }


def qp_comparison(base: SafetyFilter, records: list[Record]) -> dict[str, float]:
    """DAQP per QP against the kernel's closed form (one or two rows), on the replayed steps' QPs."""
    bf = BatchSafetyFilter([twin(base) for _ in range(N)], compiled=kernel.AVAILABLE)
    qp = FilterQP(base.limits, base.qp.slack_weights)
    perf = time.perf_counter
    daqp_us: list[float] = []
    n_rows: list[int] = []
    closed, worst, steps = 0, 0.0, len(records[0])
    for k in range(steps):
        t = records[0][k][0]
        pos = np.array([r[k][1] for r in records])
        vel = np.array([r[k][2] for r in records])
        vn = np.array([r[k][3] for r in records])
        solved = np.flatnonzero(bf.filter(t, pos, vel, vn).exitflag > 0)
        bf.sync()  # the observer's estimate into the filters: their rows are the batch's
        for i in solved.tolist():
            f = bf.filters[i]
            assert f is not None
            grad, lb, groups = f.constraint_rows(pos[i], vel[i], t)  # the rows the single filter writes
            target = vn[i] if f._in_limits(*vn[i].tolist()) else f.limits.clip(vn[i])
            flat = np.column_stack([grad, lb]).ravel().tolist()
            t0 = perf()
            v, _flag, _slacks = qp.solve(target, flat, groups)
            daqp_us.append((perf() - t0) * 1e6)
            n_rows.append(len(lb))
            if kernel.AVAILABLE and 1 <= len(lb) <= 2 and v is not None:
                rows = np.zeros((1, len(lb), 4))
                rows[0, :, :3], rows[0, :, 3] = grad, lb
                v_closed = np.zeros((1, 3))
                keep = np.ones((1, len(lb)), dtype=bool)
                if kernel._closed_form(bf.k_sc[i : i + 1], bf.facets[i : i + 1], rows, keep, v_closed, 0,
                                       *vn[i].tolist()):  # fmt: skip
                    closed += 1
                    worst = max(worst, float(np.max(np.abs(v_closed[0] - v))))
    total = len(n_rows)
    counts = np.bincount(np.minimum(n_rows, 3), minlength=4) / max(total, 1)
    return {
        "qps": total,
        "qp_per_step": total / steps,
        "daqp_us": float(np.median(daqp_us)) if daqp_us else float("nan"),
        "one_row_share": float(counts[1]),
        "two_row_share": float(counts[2]),
        "closed_share": closed / total if total else 0.0,
        "worst_diff": worst,
    }


def main(argv: list[str] | None = None) -> dict[str, float]:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="fewer steps and one pass (a smoke run)")
    args = parser.parse_args(argv)
    steps, repeats = (60, 1) if args.quick else (200, 3)
    world = World(Terrain.hills(HILLS), RADARS, BOUNDS)
    base = SafetyFilter.from_config(world, PARAMS, MISSION)
    rows, qp_rows, key = [], [], {}
    for label, encounters in (("cruising (1 in 8 aimed at a radar)", False), ("encounters", True)):
        records = fleet(world, base, encounters, steps, seed=7 if encounters else 3)
        res = time_replay(base, records, repeats)
        qpc = qp_comparison(base, records)
        key[label] = res["ratio"]
        key[label + " batch_us"] = res["batch_us"]
        key[label + " single_us"] = res["single_us"]
        key[label + " numpy"] = res["numpy_ratio"]
        rows.append(
            [label, N, steps, round(res["single_us"], 1), round(res["batch_us"], 1), round(res["ratio"], 2),
             round(res["numpy_us"], 1), round(res["numpy_ratio"], 2), round(100 * res["qp_share"], 1),
             round(100 * res["closed_share"], 1)]
        )  # fmt: skip
        qp_rows.append(
            [label, qpc["qps"], round(qpc["qp_per_step"], 2), round(qpc["daqp_us"], 2),
             round(100 * qpc["one_row_share"], 1), round(100 * qpc["two_row_share"], 1),
             round(100 * qpc["closed_share"], 1), f"{qpc['worst_diff']:.1e}"]
        )  # fmt: skip
        print(rows[-1], qp_rows[-1])
    step_table = table(
        ["fleet", "vehicles", "steps", "64 single filters, us/step", "batch (compiled rows), us/step",
         "ratio", "batch (numpy rows), us/step", "ratio (numpy)", "vehicle-steps with a QP, %",
         "QPs the kernel solved in closed form, %"],
        rows,
        "Median wall time per step, replayed states, same run",
    )  # fmt: skip
    qp_table = table(
        ["fleet", "QPs", "QPs per step", "DAQP per QP (the filter's FilterQP), us", "QPs with 1 row, %",
         "QPs with 2 rows, %", "solved in closed form, %", "max |closed form - DAQP|, m/s^2"],
        qp_rows,
        "The active vehicles' QPs: DAQP one at a time against the kernel's closed form (1 or 2 rows)",
    )  # fmt: skip
    what = (
        f"The batched CBF filter (`BatchSafetyFilter`) on {N} vehicles against the same {N} single "
        "`SafetyFilter`s, stepped one after another, on the same replayed states and nominal commands in "
        "the same run (each goes first in turn): median wall time per step and the ratio, with the rows "
        "from the compiled kernel (numba) and from the numpy path. A world of "
        "hills with terrain shadows, five still radars, a pop-up and a mover. The QP table takes the QPs "
        "of the active vehicles: DAQP's time per QP through the filter's `FilterQP`, and the share the "
        "compiled kernel solves in closed form (KKT point of one or two rows inside the limits)."
        + (f" Quick mode: {steps} steps, one pass." if args.quick else "")
    )
    enc, cru = "encounters", "cruising (1 in 8 aimed at a radar)"
    sec = section(
        "cbf_batch",
        "Batched CBF safety filter",
        what,
        tables=[step_table, qp_table],
        figures={
            "64 vehicles, encounters: single filters / batch, per step": round(key[enc], 2),
            "64 vehicles, cruising: single filters / batch, per step": round(key[cru], 2),
            "64 vehicles, encounters: batch us per step": round(key[enc + " batch_us"], 1),
            "64 vehicles, cruising: single filters / batch with numpy rows": round(key[cru + " numpy"], 2),
        },
    )
    write_results("cbf_batch", [sec])
    return key


if __name__ == "__main__":
    main()
