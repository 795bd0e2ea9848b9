"""Tracking figures the docs quote: the disturbed helix over seeds, the adaptation ablation, the fast
climb under +20 % mass and wind, and level flight under the ceiling with the CBF's disturbance observer on
and off. Not a speed benchmark: each figure here is an RMSE or a fraction, deterministic for its seed.

Run ``python benchmarks/tracking.py`` (``--no-write``: print only). Writes
``benchmarks/results/tracking.json``. ``--lag``: the motor-lag and input-delay study instead
(``tracking_lag.json``): the disturbed helix and a disturbed figure-eight at motor_tau 0-80 ms and with
a 10 ms input delay, the three tuned controllers (the shipped ``tuned`` presets; ``--gains design``: the
untuned designs), RMSE, max error and whether the vehicle kept attitude. ``--sidestep``: the motor-limit
climb with a sidestep swept over sidestep, climb share and motor_tau (``tracking_sidestep.json``). The presets store
ratios to each controller's derived design, so the lag/delay derating applies to them (docs/control.md,
section 11). The tests assert thresholds on the same flights (tests/test_cascade.py, tests/test_cbf_cascade.py,
tests/test_relative_gains.py); this script prints the numbers themselves.
"""

from __future__ import annotations

import argparse
import json
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).parent))
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from _report import section, table, write_results  # noqa: E402
from radarfly.control import make_controller  # noqa: E402
from radarfly.scenario import DisturbanceConfig  # noqa: E402
from radarfly.sim import simulate  # noqa: E402
from radarfly.sim.disturbance import DisturbanceModel  # noqa: E402
from radarfly.sim.references import Figure8, Helix  # noqa: E402
from radarfly.vehicle import VehicleParams  # noqa: E402
from radarfly.world import Radar, Terrain, World  # noqa: E402

P = VehicleParams()
HELIX = Helix(radius=5.0, speed=3.0, climb_rate=0.2, duration=30.0)
#: The disturbed case (tests/test_cascade.py): 3 m/s wind through drag, +20 % mass, 1 cm noise.
DISTURBED = DisturbanceConfig(
    wind=(3.0, 0.0, 0.0), drag=(0.25, 0.25, 0.25), mass_scale=1.2, noise_pos_std=0.01
)
HEAVY_WIND = DisturbanceConfig(wind=(3.0, 0.0, 0.0), drag=(0.25, 0.25, 0.25), mass_scale=1.2)
CONTROLLERS = ("lpv-mpc-itasmc", "pid", "lqr")


def rmse_cm(
    name: str,
    ref: object,
    dist: DisturbanceConfig | None,
    seed: int = 0,
    config: dict | None = None,
    world: World | None = None,
) -> tuple[float, float]:
    """(position RMSE in cm, CBF active fraction) of one flight on the reference airframe."""
    ctrl = make_controller(name, P, world=world, config=config or {})
    model = DisturbanceModel.from_config(dist, np.random.default_rng(seed)) if dist is not None else None
    res = simulate(ctrl, ref, params=P, world=world, disturbance=model)
    assert res.ok, res.status
    return 100.0 * float(res.metrics["rmse_pos_m"]), float(res.metrics.get("cbf_active_fraction", 0.0))


#: The lag study's conditions: (label, motor_tau s, input_delay s).
LAG_CONDITIONS = [(f"tau {1000 * t:.0f} ms", t, 0.0) for t in (0.0, 0.02, 0.04, 0.06, 0.08)] + [
    ("delay 10 ms", 0.0, 0.01)
]
#: The figure-eight of the study: half-width 5 m at 3 m/s RMS (as fast as the helix), two laps.
FIGURE8 = Figure8.for_speed(3.0, 5.0, duration=2 * 2 * np.pi * 5.0 / 3.0)


def lag_flight(
    name: str, ref: object, tau: float, delay: float, seed: int = 0, gains: str = "tuned"
) -> tuple[float, float, str]:
    """(RMSE cm, max error cm, status) of one disturbed flight with the lag/delay in plant and model.

    ``gains``: the gain preset (``design``: the derived design; ``tuned``: the shipped tuned presets).
    """
    params = replace(P, motor_tau=tau, input_delay=delay)
    model = DisturbanceModel.from_config(DISTURBED, np.random.default_rng(seed))
    ctrl = make_controller(name, params, config={"gains": gains})
    res = simulate(ctrl, ref, params=params, disturbance=model)
    err = np.linalg.norm(res.log.pos - res.log.ref_pos, axis=1)
    return 100.0 * float(res.metrics["rmse_pos_m"]), 100.0 * float(err.max()), res.status


def lag_study(gains: str = "tuned") -> dict[str, object]:
    """The lag and delay study as a section (one table per reference), with the preset ``gains``."""
    tables = []
    for ref in (HELIX, FIGURE8):
        if ref is FIGURE8:
            title = f"disturbed figure-eight (half-width 5 m, 3 m/s RMS, {FIGURE8.duration:.0f} s)"
        else:
            title = "disturbed helix (radius 5 m, 3 m/s, 30 s)"
        rows: list[list[object]] = []
        for label, tau, delay in LAG_CONDITIONS:
            for name in CONTROLLERS:
                rmse, emax, status = lag_flight(name, ref, tau, delay, gains=gains)
                kept = "yes" if status == "ok" else f"no: {status}"
                rows.append([label, f"`{name}`", round(rmse, 2), round(emax, 2), kept])
                print(rows[-1], flush=True)
        tables.append(
            table(["condition", "controller", "RMSE cm", "max error cm", "kept attitude"], rows, title)
        )
    what = (
        f"Tracking with motor lag and input delay, gain preset `{gains}`: plant and controller model share "
        "`motor_tau` and `input_delay`; the disturbance of the tracking section (3 m/s wind through 0.25 N s/m "
        "of drag, +20 % mass, 1 cm position noise), seed 0. Kept attitude: the flight ran to its end (no "
        "tilt beyond 90 deg; otherwise the status, and the error up to it)."
    )
    return section("lag", f"Motor lag and input delay (gains `{gains}`)", what, tables=tables)


#: The sidestep sweep (docs/control.md, section 11): sidesteps (m), climb shares of the motors' limit, lags (s).
SIDESTEPS_M = (0.0, 2.0, 5.0, 8.0)
SIDESTEP_SHARES = (0.80, 0.95)
SIDESTEP_TAUS = (0.0, 0.02, 0.04, 0.06)


def sidestep_study() -> dict[str, object]:
    """The motor-limit climb with a sidestep, swept (the cascade, design gains, nominal plant), as a section."""
    from radarfly.experiments.agile import ClimbSidestep

    rows: list[list[object]] = []
    kept, tilts, ends = 0, [], []
    for tau in SIDESTEP_TAUS:
        params = replace(P, motor_tau=tau)
        for share in SIDESTEP_SHARES:
            for side in SIDESTEPS_M:
                ref = ClimbSidestep.at_motor_limit(
                    params, share, speed=12.0, coast_s=1.0, duration=6.0, side=side
                )
                res = simulate(make_controller("lpv-mpc-itasmc", params), ref, params=params)
                e = res.log.euler
                tilt = float(
                    np.degrees(np.arccos(np.clip(np.cos(e[:, 0]) * np.cos(e[:, 1]), -1.0, 1.0))).max()
                )
                end = float(np.linalg.norm(res.log.pos[-1] - ref.sample(res.log.t[-1]).pos))
                ok = res.status == "ok"
                kept += ok
                if ok:
                    tilts.append(tilt)
                    ends.append(end)
                rows.append(
                    [
                        round(1000 * tau),
                        round(100 * share),
                        side,
                        "kept" if ok else res.status,
                        round(tilt, 1),
                        round(end, 3),
                    ]
                )
    what = (
        "The agile set's climb at the motors' limit (`Climb.at_motor_limit`, 12 m/s, 1 s coast, 6 s) with "
        "the position reference moved sideways at its start (`experiments.agile.ClimbSidestep`), flown by "
        "the cascade with its design gains on the nominal plant; plant and model share `motor_tau`. Tilt: "
        "the largest angle between the body z axis and the vertical (limit 35 deg); end: the distance to "
        "the reference at the flight's last step."
    )
    figures: dict[str, object] = {"flights that kept attitude": f"{kept} of {len(rows)}"}
    if tilts:
        figures["largest tilt of those, deg"] = round(max(tilts), 1)
        figures["largest end error of those, m"] = round(max(ends), 3)
    return section(
        "sidestep",
        "The motor-limit climb with a sidestep",
        what,
        tables=[
            table(
                ["motor_tau ms", "climb share %", "sidestep m", "attitude", "max tilt deg", "end error m"],
                rows,
            )
        ],
        figures=figures,
    )


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--no-write", action="store_true", help="print only")
    parser.add_argument(
        "--lag", action="store_true", help="the motor-lag and input-delay study (section lag)"
    )
    parser.add_argument(
        "--gains", default="tuned", help="with --lag: the gain preset flown (tuned, design); default tuned"
    )
    parser.add_argument("--sidestep", action="store_true", help="the sidestep-climb sweep (section sidestep)")
    args = parser.parse_args(argv)
    if args.sidestep:
        sec = sidestep_study()
        print(json.dumps(sec, indent=1))
        if not args.no_write:
            write_results("tracking_sidestep", [sec])
        return
    if args.lag:
        sec = lag_study(args.gains)
        if not args.no_write:
            write_results("tracking_lag" if args.gains == "tuned" else f"tracking_lag_{args.gains}", [sec])
        return

    seeds = range(5)
    g = make_controller("lpv-mpc-itasmc", P).gains
    # the first design: K_max = 0.3 g, K_min = 0.1 g, the boundary layer in proportion
    former = {"position": {"k_max": 0.3 * P.g, "k_min": 0.1 * P.g, "boundary_layer": g.phi * 0.3 / 0.5}}
    helix = {n: [rmse_cm(n, HELIX, DISTURBED, s)[0] for s in seeds] for n in CONTROLLERS}
    helix["lpv-mpc-itasmc, K_max 0.3 g"] = [
        rmse_cm("lpv-mpc-itasmc", HELIX, DISTURBED, s, config=former)[0] for s in seeds
    ]
    ours = np.array(helix["lpv-mpc-itasmc"])
    helix_rows = []
    for n in helix:
        r = np.array(helix[n]) / ours
        helix_rows.append([f"`{n}`", *(round(v, 2) for v in helix[n]), f"{r.min():.2f}-{r.max():.2f}"])

    fixed = {"position": {"alpha": 0.0, "sigma": 0.0, "k_init": g.k_max}}
    noise = DisturbanceConfig(noise_pos_std=0.01)
    adaptive_d, adaptive_n = (
        rmse_cm("lpv-mpc-itasmc", HELIX, DISTURBED)[0],
        rmse_cm("lpv-mpc-itasmc", HELIX, noise)[0],
    )
    fixed_d, fixed_n = (
        rmse_cm("lpv-mpc-itasmc", HELIX, DISTURBED, config=fixed)[0],
        rmse_cm("lpv-mpc-itasmc", HELIX, noise, config=fixed)[0],
    )
    noise_pid, noise_lqr = rmse_cm("pid", HELIX, noise)[0], rmse_cm("lqr", HELIX, noise)[0]

    climb = Helix(radius=5.0, speed=3.0, climb_rate=5.0, duration=20.0)
    c_new, c_old = (
        rmse_cm("lpv-mpc-itasmc", climb, HEAVY_WIND)[0],
        rmse_cm("lpv-mpc-itasmc", climb, HEAVY_WIND, config=former)[0],
    )
    c_pid = rmse_cm("pid", climb, HEAVY_WIND)[0]

    world = World(
        Terrain.flat(0.0), [Radar("far", 1900.0, 1900.0, 20.0)], [[0.0, 2000.0], [0.0, 2000.0], [0.0, 100.0]]
    )
    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
    from test_cbf_cascade import MISSION, line  # the test's reference and mission margins

    level = line([100.0, 100.0, 97.0], [6.0, 0.0, 0.0], 30.0)
    level_rows = []
    for observer in (True, False):
        cfg = {"cbf": {**MISSION, "disturbance_observer": observer}}
        rm, active = rmse_cm("lpv-mpc-itasmc", level, HEAVY_WIND, config=cfg, world=world)
        level_rows.append(["on" if observer else "off", round(rm, 2), round(100 * active, 1)])

    what = (
        "Position RMSE [cm] of the controllers on the disturbed helix (radius 5 m, 3 m/s, climb 0.2 m/s; "
        "3 m/s wind through 0.25 N s/m of drag, +20 % mass, 1 cm position noise), seeds 0-4, against the "
        "cascade of the same seed; the cascade with K_max = 0.3 g; the adaptation held at K_max; a fast "
        "climb (5 m/s, 20 s, +20 % mass, wind); level flight 3 m under the ceiling at 6 m/s through the CBF "
        "filter with its disturbance observer on and off. Deterministic for its seed."
    )
    sec = section(
        "tracking",
        "Tracking on the disturbed helix",
        what,
        tables=[
            table(
                ["controller", *(f"seed {s}" for s in seeds), "ratio to the cascade"],
                helix_rows,
                title="Disturbed helix, RMSE cm",
            ),
            table(
                ["case", "cascade", "K held at K_max", "pid", "lqr"],
                [
                    ["disturbed helix, seed 0", round(adaptive_d, 2), round(fixed_d, 2), None, None],
                    [
                        "1 cm position noise alone",
                        round(adaptive_n, 2),
                        round(fixed_n, 2),
                        round(noise_pid, 2),
                        round(noise_lqr, 2),
                    ],
                ],
                title=f"Adaptation ablation (K held at K_max = {g.k_max:.2f} m/s^2), RMSE cm",
            ),
            table(
                ["controller", "RMSE cm"],
                [
                    ["cascade", round(c_new, 2)],
                    ["cascade, K_max = 0.3 g", round(c_old, 2)],
                    ["pid", round(c_pid, 2)],
                ],
                title="Fast climb (helix climbing 5 m/s, 20 s; +20 % mass, 3 m/s wind through drag), seed 0",
            ),
            table(
                ["disturbance observer", "RMSE cm", "filter active %"],
                level_rows,
                title="Level flight 3 m under the ceiling at 6 m/s, 30 s, +20 % mass and 3 m/s wind",
            ),
        ],
    )
    print(json.dumps(sec, indent=1))
    if not args.no_write:
        write_results("tracking", [sec])


if __name__ == "__main__":
    main()
