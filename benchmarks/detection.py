"""Detection per look: Pd evaluations per second of the exact Swerling-0 path, the closed forms and North.

Setup: 1e5 looks with SNR uniform in dB over [-5, 30] dB (the accuracy grid of the tests), Pfa = 1e-6;
medians of 7 repeats. Also the full chain of one look as the world will run it (aspect RCS from attitude and
geometry, SNR by the range equation, Pd), the additive risk ``-log(1 - Pd)``, the cumulative probability of
1e5 looks, the calibration root-find, and the size of North's error where it counts for a cumulative
probability (small Pd).

Run: ``.venv/bin/python benchmarks/detection.py`` (writes ``benchmarks/results/detection.json``).
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))  # for _report when run as a script

from _report import section, table, time_call, write_results  # noqa: E402
from radarfly.world.detection import (  # noqa: E402
    LookModel,
    Swerling0Table,
    cumulative_probability,
    db_to_linear,
    log_miss_single_look,
    pd_north,
    pd_swerling0,
    pd_swerling0_fast,
    pd_swerling1,
    pd_swerling3,
    snr_required,
)
from radarfly.world.rcs import DEFAULT_RCS  # noqa: E402

N = 100_000
REPEATS = 15
PFA = 1e-6
TARGET = 1e5  # points/s that world.exposure and the risk cost must keep
EXACT = "Swerling 0 exact (Marcum Q, `ncx2.sf`)"
RISK_EXACT = "risk -log(1 - Pd), Swerling 0 exact (`ncx2.cdf`)"
RISK_TABLE = "risk -log(1 - Pd), Swerling 0 table"
CHAIN_EXACT = "full look, Swerling 0 exact: aspect RCS + range equation + Pd + mask"
CHAIN_TABLE = "full look, Swerling 0 table: aspect RCS + range equation + Pd + mask"


def rate(fn: object, n: int = N, repeats: int = REPEATS) -> float:
    return n / float(np.median(time_call(fn, repeats=repeats)))  # type: ignore[arg-type]


def main() -> None:
    rng = np.random.default_rng(16)
    snr = db_to_linear(rng.uniform(-5.0, 30.0, N))
    model = LookModel(range=220.0, rcs_reference=DEFAULT_RCS.mean, pfa=PFA, swerling=0)
    exact_model = LookModel(range=220.0, rcs_reference=DEFAULT_RCS.mean, pfa=PFA, swerling=0, tabulated=False)
    t0 = time.perf_counter()
    sw_table = Swerling0Table(PFA)
    t_table = time.perf_counter() - t0
    _ = model.table  # build it outside the timed calls
    antenna = np.array([500.0, 500.0, 10.0])
    pos = np.column_stack([rng.uniform(0.0, 1000.0, (N, 2)), rng.uniform(10.0, 120.0, N)])
    euler = np.column_stack([rng.normal(0.0, 0.1, (N, 2)), rng.uniform(-np.pi, np.pi, N)])
    visible = rng.random(N) < 0.5
    dist = np.linalg.norm(pos - antenna, axis=1)

    def chain(m: LookModel) -> np.ndarray:
        return m.pd(
            np.linalg.norm(pos - antenna, axis=1), DEFAULT_RCS.seen_from(antenna, pos, euler), visible
        )

    rows = {
        EXACT: rate(lambda: pd_swerling0(snr, PFA)),
        "Swerling 0 table (`Swerling0Table.pd`, within 5e-7)": rate(lambda: sw_table.pd(snr)),
        "Swerling 0 fast (North inside its region)": rate(lambda: pd_swerling0_fast(snr, PFA)),
        "North's approximation alone": rate(lambda: pd_north(snr, PFA)),
        "Swerling 1 closed form": rate(lambda: pd_swerling1(snr, PFA)),
        "Swerling 3 closed form": rate(lambda: pd_swerling3(snr, PFA)),
        RISK_EXACT: rate(lambda: log_miss_single_look(snr, PFA, 0)),
        RISK_TABLE: rate(lambda: sw_table.log_miss(snr)),
        "risk -log(1 - Pd), Swerling 1": rate(lambda: log_miss_single_look(snr, PFA, 1)),
        "risk -log(1 - Pd), Swerling 3": rate(lambda: log_miss_single_look(snr, PFA, 3)),
        "aspect RCS alone (`AspectRCS.seen_from`)": rate(lambda: DEFAULT_RCS.seen_from(antenna, pos, euler)),
        CHAIN_EXACT: rate(lambda: chain(exact_model)),
        CHAIN_TABLE: rate(lambda: chain(model)),
        "risk of a look, Swerling 0 table (`LookModel.risk`, no RCS)": rate(lambda: model.risk(dist, 0.03)),
    }
    pd = pd_swerling0(snr, PFA)
    t_cum = float(np.median(time_call(lambda: cumulative_probability(pd), repeats=REPEATS)))
    t0 = time.perf_counter()
    for k in (0, 1, 3):
        snr_required(0.9, PFA, k)
    t_cal = (time.perf_counter() - t0) / 3.0

    exact_rate, risk_exact = rows[EXACT], rows[RISK_EXACT]
    chain_exact, chain_table = rows[CHAIN_EXACT], rows[CHAIN_TABLE]
    # North where it matters for a cumulative probability: its relative error at small Pd.
    s_db = np.array([-5.0, 0.0, 3.0, 6.0, 9.0, 13.2])
    ex, no = pd_swerling0(db_to_linear(s_db), PFA), pd_north(db_to_linear(s_db), PFA)
    looks = 600
    p_ex = float(cumulative_probability(np.full(looks, ex[1])))
    p_no = float(cumulative_probability(np.full(looks, no[1])))

    what = (
        f"Detection probability evaluations per second: {N:,} looks, SNR uniform in dB over [-5, 30] dB, "
        f"Pfa = {PFA:g}, medians of {REPEATS} repeats, each against the exact Swerling-0 Pd (Marcum Q) of "
        "the same run. The full look adds the default aspect RCS (random attitudes and positions around one "
        "radar), the range equation of a radar calibrated to Pd 0.9 at 220 m and a random mask. The target "
        f"is {TARGET:g} points/s for the world's exposure and the risk cost (one look per radar in reach)."
    )
    main_sec = section(
        "detection",
        "Detection per look",
        what,
        tables=[
            table(
                ["evaluation", "looks / s", "x exact Swerling 0"],
                [[name, round(r), round(r / exact_rate, 1)] for name, r in rows.items()],
            )
        ],
        figures={
            "exact Swerling-0 Pd, looks/s": round(exact_rate),
            "exact risk, looks/s": round(risk_exact),
            "full look, exact, points/s (1 radar)": round(chain_exact),
            "full look, table, points/s (1 radar)": round(chain_table),
            "full look, exact, points/s (5 radars in reach)": round(chain_exact / 5),
            "full look, table, points/s (5 radars in reach)": round(chain_table / 5),
            "Swerling-0 table (56,001 knots) built, s": round(t_table, 3),
            f"cumulative probability of {N:,} looks, looks/s": round(N / t_cum),
            "calibration (SNR for Pd 0.9, Brent), ms": round(1e3 * t_cal, 3),
        },
    )
    north_sec = section(
        "detection-north",
        "North's approximation at small Pd",
        f"North's approximation against the exact steady-target Pd at Pfa {PFA:g}: its absolute error stays "
        "small, its relative error at small Pd does not, and a cumulative probability sums the small ones. "
        f"The figures: {looks} looks at 0 dB (a 6 s exposure at one look per 0.01 s step).",
        tables=[
            table(
                ["SNR (dB)", "exact Pd", "North", "ratio"],
                [
                    [float(d), float(f"{e:.3g}"), float(f"{n:.3g}"), round(float(n / e), 2)]
                    for d, e, n in zip(s_db, ex, no, strict=True)
                ],
            )
        ],
        figures={
            f"cumulative probability of {looks} looks at 0 dB, exact": round(p_ex, 3),
            f"cumulative probability of {looks} looks at 0 dB, North": round(p_no, 3),
        },
    )
    write_results("detection", [main_sec, north_sec])


if __name__ == "__main__":
    main()
