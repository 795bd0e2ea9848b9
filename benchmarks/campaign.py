"""Campaign benchmark: 200 random missions with disturbances (safety counts, margin distribution) and the
throughput with 1 and 2 local workers on the same flights.

    .venv/bin/python benchmarks/campaign.py [--n 200] [--n-throughput 40] [--repeats 2] [--quick]
        [--throughput-only | --no-throughput]
    .venv/bin/python benchmarks/campaign.py --lockstep-only [--n-lockstep 40]   # 200: the full target

Writes ``benchmarks/results/campaign.json`` (the safety counts), ``benchmarks/results/campaign_throughput.json``
and docs/img/campaign_margins.png. ``--quick``: 40 missions and 12 throughput flights, 1 round.

``--lockstep-only`` writes ``benchmarks/results/campaign_lockstep.json``: the threat campaign
(``radarfly campaign --n N --seed 13 --threats --workers 2``) flown one mission at a time (``batch=None``)
and in lockstep batches (the default), in the same run, with its rows compared.
"""

from __future__ import annotations

import argparse
import os
import shutil
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).parent))
from _report import ROOT, section, table, write_results  # noqa: E402
from radarfly.campaign import CampaignSpec, run_campaign, summarize  # noqa: E402
from radarfly.campaign.monte_carlo import CAMPAIGN_BATCH  # noqa: E402

#: Row fields that are wall times (they differ between any two runs).
TIMING = {"step_time_median_us", "step_time_p99_us", "realtime_factor", "wall_time_s"}


def timed_campaign(
    n: int,
    seed: int,
    workers: int,
    spec: CampaignSpec,
    batch: int | None = CAMPAIGN_BATCH,
    keep: Path | None = None,
) -> tuple[float, object]:
    """Wall time and table of a fresh campaign; its folder is ``keep`` (kept) or a temporary one."""
    if keep is not None:
        shutil.rmtree(keep, ignore_errors=True)
    out = keep if keep is not None else Path(tempfile.mkdtemp(prefix=f"rf-campaign-w{workers}-"))
    try:
        t0 = time.perf_counter()
        flights = run_campaign(n, seed, out, workers=workers, spec=spec, batch=batch)
        return time.perf_counter() - t0, flights
    finally:
        if keep is None:
            shutil.rmtree(out, ignore_errors=True)


def row_differences(
    rows_a: list[dict[str, object]], rows_b: list[dict[str, object]], tol: float = 1e-9
) -> list[tuple[int, str, object, object]]:
    """(mission index, field, value in a, value in b) of every field that differs (wall times aside).

    Discrete fields (status, detections, goals, encounters) must be equal; a float field differs when its
    relative difference exceeds ``tol``.
    """
    by_index = {int(r["index"]): r for r in rows_b}  # type: ignore[call-overload]
    out: list[tuple[int, str, object, object]] = []
    for ra in rows_a:
        i = int(ra["index"])  # type: ignore[call-overload]
        rb = by_index.get(i)
        if rb is None:
            out.append((i, "<row>", "present", "missing"))
            continue
        for k in sorted((set(ra) | set(rb)) - TIMING):
            va, vb = ra.get(k), rb.get(k)
            if isinstance(va, float) and isinstance(vb, float):
                if abs(va - vb) > tol * max(abs(va), abs(vb), 1e-12):
                    out.append((i, k, va, vb))
            elif va != vb:
                out.append((i, k, va, vb))
    return out


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--n", type=int, default=200)
    ap.add_argument(
        "--n-throughput",
        type=int,
        default=40,
        help="flights of the throughput pair (a flight takes ~3 s: fewer are dominated by the pool start)",
    )
    ap.add_argument("--seed", type=int, default=2026)
    ap.add_argument("--repeats", type=int, default=2, help="alternating throughput rounds")
    ap.add_argument("--quick", action="store_true", help="40 missions, 12 throughput flights, 1 round")
    ap.add_argument("--no-throughput", action="store_true", help="only the safety counts (campaign.json)")
    ap.add_argument(
        "--throughput-only",
        action="store_true",
        help="measure only the 1- vs 2-worker throughput (section campaign_throughput)",
    )
    ap.add_argument(
        "--lockstep-only",
        action="store_true",
        help="the threat campaign one by one against in lockstep (section campaign_lockstep)",
    )
    ap.add_argument("--n-lockstep", type=int, default=40, help="missions of the lockstep pair (200: target)")
    ap.add_argument("--keep", type=Path, default=None, help="keep the lockstep pair's campaign folders here")
    args = ap.parse_args()
    if args.lockstep_only:
        lockstep(args.n_lockstep, keep=args.keep)
        return
    if args.quick:
        args.n, args.n_throughput, args.repeats = min(args.n, 40), min(args.n_throughput, 12), 1
    spec = CampaignSpec()
    if args.throughput_only:
        throughput(args.n_throughput, args.seed + 1, spec, args.repeats, args.quick)
        return

    # throughput: the same flights with 1 and 2 workers, alternating (its own results file)
    if not args.no_throughput:
        throughput(args.n_throughput, args.seed + 1, spec, args.repeats, args.quick)

    # safety: n missions on 2 workers
    wall, flights = timed_campaign(args.n, args.seed, 2, spec)
    s = summarize(flights)
    rows = flights.to_pylist()
    margins = np.array([r["min_radar_margin_m"] for r in rows if r["min_radar_margin_m"] is not None], float)
    clear = np.array(
        [r["min_terrain_clearance_m"] for r in rows if r["min_terrain_clearance_m"] is not None], float
    )
    _plot(margins, ROOT / "docs" / "img" / "campaign_margins.png")
    failures = [r for r in rows if r["status"] != "ok"]
    pct = np.percentile(margins, [0, 5, 50, 95, 100]) if margins.size else [np.nan] * 5
    what = (
        f"Safety of {s['flights']} random missions with disturbances on 2 workers (campaign seed {args.seed}): "
        f"random worlds of {spec.size:.0f} m with {spec.n_radars[0]}-{spec.n_radars[1]} radars (range "
        f"{spec.radar_range[0]:.0f}-{spec.radar_range[1]:.0f} m) and {spec.n_hills[0]}-{spec.n_hills[1]} "
        f"hills, wind up to {spec.wind_max} m/s through drag {spec.drag} N s/m, gusts up to "
        f"{spec.gust_std_max} m/s, mass x{spec.mass_scale[0]}-{spec.mass_scale[1]}, inertia "
        f"x{spec.inertia_scale[0]}-{spec.inertia_scale[1]}, position noise up to "
        f"{spec.noise_pos_std_max * 100:.0f} cm; the controller `lpv-mpc-itasmc` with the CBF filter. The "
        "targets: no detected step, no terrain collision, no unhandled exception."
        + (" Quick mode (`--quick`): 40 missions." if args.quick else "")
    )
    quantities: list[list[object]] = [
        ["flights", s["flights"]],
        ["status", ", ".join(f"{k}: {v}" for k, v in s["status"].items())],
        ["detected steps (total)", s["detected_steps_total"]],
        ["flights detected", s["flights_detected"]],
        ["terrain collisions", s["terrain_collisions"]],
        ["unhandled exceptions", s["unhandled_exceptions"]],
        ["reached goal", s["reached_goal"]],
        ["min radar margin [m]: min / p5 / median / p95 / max", " / ".join(f"{v:.2f}" for v in pct)],
    ]
    if clear.size:
        quantities.append(
            ["min terrain clearance [m]: min / median", f"{clear.min():.2f} / {np.median(clear):.2f}"]
        )
    quantities.append(["wall time, 2 workers, s", round(wall)])
    quantities.append(["flights / min, 2 workers", round(60 * s["flights"] / wall, 1)])
    tables = [table(["quantity", "value"], quantities)]
    if failures:
        tables.append(
            table(
                ["flight", "status", "reason"],
                [[r["index"], r["status"], r["reason"][:160]] for r in failures[:20]],
                title="Flights that did not end ok",
            )
        )
    sec = section(
        "campaign",
        f"Campaign: {s['flights']} random missions with disturbances",
        what,
        tables=tables,
        figures={
            "detected steps": s["detected_steps_total"],
            "terrain collisions": s["terrain_collisions"],
            "unhandled exceptions": s["unhandled_exceptions"],
        },
        images=["img/campaign_margins.png"],
    )
    write_results("campaign", [sec])
    for q in quantities:
        print(*q)


def throughput(n: int, seed: int, spec: CampaignSpec, repeats: int = 3, quick: bool = False) -> None:
    """Median flights/min over ``repeats`` alternating 1- and 2-worker runs of the same ``n`` flights."""
    w1, w2 = [], []
    for _ in range(repeats):
        w1.append(timed_campaign(n, seed, 1, spec)[0])
        w2.append(timed_campaign(n, seed, 2, spec)[0])
    f1, f2 = 60.0 * n / float(np.median(w1)), 60.0 * n / float(np.median(w2))
    what = (
        f"Campaign throughput on 1 and 2 local workers: the same {n} random missions, 1-worker and "
        f"2-worker runs alternated, {repeats} of each, median flights per minute. The target is a speed-up "
        "of at least 1.7x on 2 workers." + (" Quick mode (`--quick`)." if quick else "")
    )
    sec = section(
        "campaign_throughput",
        "Campaign throughput: 1 vs 2 local workers",
        what,
        tables=[
            table(
                ["workers", "wall s per round", "flights / min (median)"],
                [[1, [round(w, 1) for w in w1], round(f1, 1)], [2, [round(w, 1) for w in w2], round(f2, 1)]],
            )
        ],
        figures={"speed-up on 2 workers": round(f2 / f1, 2)},
    )
    write_results("campaign_throughput", [sec])
    print(f"1 worker {f1:.1f} flights/min, 2 workers {f2:.1f}: {f2 / f1:.2f}x")


def lockstep(n: int, seed: int = 13, workers: int = 2, keep: Path | None = None) -> None:
    """The threat campaign one mission at a time against lockstep batches: wall times, ratio, rows equal.

    ``keep``: keep both campaign folders there (``one/`` and ``default/``) to study a difference.
    """
    spec = CampaignSpec(threats=True)
    load = os.getloadavg()[0]
    w_one, one = timed_campaign(n, seed, workers, spec, batch=None, keep=keep and keep / "one")
    w_many, many = timed_campaign(n, seed, workers, spec, keep=keep and keep / "default")
    rows_one, rows_many = one.to_pylist(), many.to_pylist()  # type: ignore[attr-defined]
    diffs = row_differences(rows_one, rows_many)
    for i, k, va, vb in diffs:
        print(f"mission {i}: {k}: one by one {va!r}, default {vb!r}")
    worst, worst_key = 0.0, ""
    for _, k, va, vb in diffs:
        if isinstance(va, float) and isinstance(vb, float):
            d = abs(va - vb) / max(abs(va), 1e-12)
            worst, worst_key = (d, k) if d > worst else (worst, worst_key)
    discrete = [(i, k) for i, k, va, vb in diffs if not (isinstance(va, float) and isinstance(vb, float))]
    same = len(rows_one) == len(rows_many) and not discrete
    mismatched = sorted({i for i, *_ in diffs})
    s = summarize(one)  # type: ignore[arg-type]
    ratio = w_one / w_many
    what = (
        f"The threat campaign `radarfly campaign --n {n} --seed {seed} --threats --workers {workers}` "
        f"(controller `lpv-mpc-itasmc`, the online replanner), flown one mission per task with every plan "
        "made afresh (`batch=None`) and with the default (`--batch`: tasks of up to "
        f"{CAMPAIGN_BATCH} missions in lockstep for a controller with an array form, else one mission per "
        "task; the take-off plan shared with the aimed-at plan when no threat moves), in the same run; "
        "ratio = one-by-one wall time / default wall time. The rows are compared field by field (wall "
        "times aside): statuses, detections, goals and encounters exactly, floats to 1e-9 relative; the "
        "missions whose rows differ are listed by index. The target is 4x on 200 missions."
    )
    rows = [
        ["one by one", round(w_one, 1), round(60 * n / w_one, 1)],
        ["default (--batch)", round(w_many, 1), round(60 * n / w_many, 1)],
    ]
    tables = [table(["path", "wall, s", "missions / min"], rows)]
    if diffs:
        tables.append(
            table(
                ["mission", "field", "one by one", "default"],
                [[i, k, str(va), str(vb)] for i, k, va, vb in diffs[:40]],
                title="Fields that differ",
            )
        )
    sec = section(
        "campaign_lockstep",
        f"Threat campaign: {n} missions one by one vs in lockstep",
        what,
        tables=tables,
        figures={
            "speed-up": round(ratio, 2),
            "discrete fields equal (status, detections, goals, encounters)": same,
            "missions whose rows differ": mismatched,
            "max relative float difference": float(f"{worst:.1e}"),
            "in field": worst_key,
            "reached goal": s["reached_goal"],
            "detected steps": s["detected_steps_total"],
            "load_1min": round(load, 2),
        },
    )
    write_results("campaign_lockstep", [sec])
    print(
        f"one by one {w_one:.1f} s, default {w_many:.1f} s: {ratio:.2f}x; discrete equal: {same}; "
        f"missions that differ: {mismatched}; {worst:.1e} {worst_key}"
    )


def _plot(margins: np.ndarray, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    path.parent.mkdir(parents=True, exist_ok=True)
    fig, ax = plt.subplots(figsize=(6, 3.2), dpi=120)
    ax.hist(margins, bins=40, color="steelblue", edgecolor="k")
    ax.axvline(0.0, color="r", ls="--", label="coverage boundary")
    ax.set_xlabel("min radar margin over the flight [m]")
    ax.set_ylabel("flights")
    ax.legend()
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


if __name__ == "__main__":
    main()
