"""Campaign benchmark: 200 random missions with disturbances (safety counts, margin distribution) and the
throughput with 1 and 2 local workers on the same flights.

    .venv/bin/python benchmarks/campaign.py [--n 200] [--n-throughput 40] [--repeats 2] [--throughput-only]

Writes section "campaign" of docs/BENCHMARKS.md and docs/img/campaign_margins.png.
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
from _report import ROOT, write_section  # noqa: E402
from radarfly.campaign import CampaignSpec, run_campaign, summarize  # noqa: E402


def timed_campaign(n: int, seed: int, workers: int, spec: CampaignSpec) -> tuple[float, object]:
    out = Path(tempfile.mkdtemp(prefix=f"rf-campaign-w{workers}-"))
    try:
        t0 = time.perf_counter()
        table = run_campaign(n, seed, out, workers=workers, spec=spec)
        return time.perf_counter() - t0, table
    finally:
        shutil.rmtree(out, ignore_errors=True)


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
    ap.add_argument(
        "--throughput-only",
        action="store_true",
        help="measure only the 1- vs 2-worker throughput (section campaign_throughput)",
    )
    args = ap.parse_args()
    spec = CampaignSpec()
    if args.throughput_only:
        throughput(args.n_throughput, args.seed + 1, spec, args.repeats)
        return

    # throughput: the same flights with 1 and 2 workers, alternating (its own section)
    throughput(args.n_throughput, args.seed + 1, spec, args.repeats)

    # safety: n missions on 2 workers
    wall, table = timed_campaign(args.n, args.seed, 2, spec)
    s = summarize(table)
    rows = table.to_pylist()
    margins = np.array([r["min_radar_margin_m"] for r in rows if r["min_radar_margin_m"] is not None], float)
    clear = np.array(
        [r["min_terrain_clearance_m"] for r in rows if r["min_terrain_clearance_m"] is not None], float
    )
    _plot(margins, ROOT / "docs" / "img" / "campaign_margins.png")
    failures = [r for r in rows if r["status"] != "ok"]
    pct = np.percentile(margins, [0, 5, 50, 95, 100]) if margins.size else [np.nan] * 5
    md = [
        "## campaign: 200 random missions with disturbances",
        "",
        f"`python benchmarks/campaign.py` (campaign seed {args.seed}). Random worlds of {spec.size:.0f} m with "
        f"{spec.n_radars[0]}-{spec.n_radars[1]} radars (range {spec.radar_range[0]:.0f}-{spec.radar_range[1]:.0f} m), "
        f"{spec.n_hills[0]}-{spec.n_hills[1]} hills, wind up to {spec.wind_max} m/s through drag {spec.drag} N s/m, "
        f"gusts up to {spec.gust_std_max} m/s, mass x{spec.mass_scale[0]}-{spec.mass_scale[1]}, inertia "
        f"x{spec.inertia_scale[0]}-{spec.inertia_scale[1]}, position noise up to {spec.noise_pos_std_max * 100:.0f} cm; "
        "controller `lpv-mpc-itasmc` with the CBF filter.",
        "",
        "| quantity | value |",
        "|---|---:|",
        f"| flights | {s['flights']} |",
        f"| status | {', '.join(f'{k}: {v}' for k, v in s['status'].items())} |",
        f"| detected steps (total) / flights detected | **{s['detected_steps_total']}** / {s['flights_detected']} |",
        f"| terrain collisions | **{s['terrain_collisions']}** |",
        f"| unhandled exceptions | **{s['unhandled_exceptions']}** |",
        f"| reached goal | {s['reached_goal']} |",
        f"| min radar margin [m]: min / p5 / median / p95 / max | {' / '.join(f'{v:.2f}' for v in pct)} |",
        f"| min terrain clearance [m]: min / median | {clear.min():.2f} / {np.median(clear):.2f} |"
        if clear.size
        else "",
        f"| wall time, 2 workers | {wall:.0f} s ({60 * s['flights'] / wall:.1f} flights/min) |",
        "",
        "Throughput with 1 and 2 workers: section `campaign_throughput`.",
        "",
        "![min radar margin per flight](img/campaign_margins.png)",
    ]
    if failures:
        md += ["", "Flights that did not end `ok`:", ""]
        md += [f"- #{r['index']}: {r['status']}: {r['reason'][:160]}" for r in failures[:20]]
    write_section("campaign", "\n".join(line for line in md if line is not None))
    print("\n".join(md))


def throughput(n: int, seed: int, spec: CampaignSpec, repeats: int = 3) -> None:
    """Median flights/min over ``repeats`` alternating 1- and 2-worker runs of the same ``n`` flights."""
    w1, w2 = [], []
    for _ in range(repeats):
        w1.append(timed_campaign(n, seed, 1, spec)[0])
        w2.append(timed_campaign(n, seed, 2, spec)[0])
    f1, f2 = 60.0 * n / float(np.median(w1)), 60.0 * n / float(np.median(w2))
    load = os.getloadavg()
    md = (
        "## campaign_throughput: 1 vs 2 local workers\n\n"
        f"`python benchmarks/campaign.py [--throughput-only]`: the same {n} flights, alternating 1-worker and "
        f"2-worker runs, {repeats} of each, medians: 1 worker **{f1:.1f}** flights/min, 2 workers **{f2:.1f}** "
        f"flights/min: **{f2 / f1:.2f}x** (target >= 1.7x). Load average at the end {load[0]:.2f} / "
        f"{load[1]:.2f} / {load[2]:.2f} (1/5/15 min)."
    )
    write_section("campaign_throughput", md)
    print(md)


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
