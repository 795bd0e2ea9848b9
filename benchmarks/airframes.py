"""The four airframe presets on the disturbed helix scaled to their size, every controller at its defaults.

Not a speed benchmark: each figure is an RMSE, deterministic for its seed. The helix is scaled to the
airframe: radius 30 arm lengths (the reference airframe's 0.171 m arm gives 5.1 m, about the 5 m helix),
speed ``sqrt(1.8 m/s^2 x radius)`` (the reference helix's centripetal acceleration, 1.8 m/s^2), climb
0.2 m/s per 3 m/s of speed, 30 s. The disturbance is the disturbed helix's, per unit mass: 3 m/s wind through drag
0.358 N s/m per kg (the reference's 0.25 N s/m on 0.698 kg), +20 % mass, 1 cm position noise. Each
preset is flown with motor_tau = 0 (the paper's model) and with its own published motor time constant.

Run ``python benchmarks/airframes.py`` (``--no-write``: print only; ``--seeds N``). Writes
``benchmarks/results/airframes.json``.
"""

from __future__ import annotations

import argparse
import math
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
from radarfly.sim.references import Helix  # noqa: E402
from radarfly.vehicle import VehicleParams  # noqa: E402
from radarfly.vehicle.airframes import PRESET_NAMES  # noqa: E402

CONTROLLERS = ("lpv-mpc-itasmc", "pid", "lqr")
#: Radius of the helix in arm lengths, and its centripetal acceleration, m/s^2.
RADIUS_ARMS, CENTRIPETAL = 30.0, 1.8
#: Drag per unit mass, 1/s (0.25 N s/m on the reference's 0.698 kg).
DRAG_PER_KG = 0.25 / 0.698


def scaled_helix(p: VehicleParams) -> Helix:
    """The disturbed helix scaled to the airframe (see the module docstring)."""
    radius = RADIUS_ARMS * p.arm
    speed = math.sqrt(CENTRIPETAL * radius)
    return Helix(radius=radius, speed=speed, climb_rate=0.2 * speed / 3.0, duration=30.0)


def disturbance(p: VehicleParams) -> DisturbanceConfig:
    """The disturbed helix's disturbance per unit mass of the airframe."""
    d = DRAG_PER_KG * p.mass
    return DisturbanceConfig(wind=(3.0, 0.0, 0.0), drag=(d, d, d), mass_scale=1.2, noise_pos_std=0.01)


#: Rows flown with one setting changed (not the defaults): label, preset, controller table.
EXTRA = [("f450, controller.mpc.horizon = 4", "f450", {"mpc": {"horizon": 4}})]


def flight(name: str, p: VehicleParams, seed: int, config: dict | None = None) -> tuple[float, str]:
    """(RMSE cm, status) of one flight of controller ``name`` (defaults, or ``config``) on airframe ``p``."""
    ctrl = make_controller(name, p, config=config or {})
    model = DisturbanceModel.from_config(disturbance(p), np.random.default_rng(seed))
    res = simulate(ctrl, scaled_helix(p), params=p, disturbance=model)
    return 100.0 * float(res.metrics["rmse_pos_m"]), res.status


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--no-write", action="store_true", help="print only")
    parser.add_argument("--seeds", type=int, default=2, help="seeds 1..N (default 2)")
    args = parser.parse_args(argv)
    seeds = list(range(1, args.seeds + 1))
    columns = ["preset", "frame, mass, TW", "helix", "motor_tau [ms]", *(f"`{c}`" for c in CONTROLLERS)]
    out_rows: list[list[object]] = []
    rows = [(preset, preset, None) for preset in PRESET_NAMES] + EXTRA
    for label, preset, config in rows:
        base = VehicleParams.preset(preset)
        tw = 4.0 * base.ct * base.omega_max**2 / base.hover_thrust
        h = scaled_helix(base)
        for tau in sorted({0.0, base.motor_tau}):
            p = replace(base, motor_tau=tau)
            cells: list[object] = []
            for c in CONTROLLERS:
                if config is not None and c != "lpv-mpc-itasmc":
                    cells.append("(as above)")
                    continue
                runs = [flight(c, p, s, config) for s in seeds]
                bad = [st for _, st in runs if st != "ok"]
                worst = max(r for r, _ in runs)
                cells.append(round(worst, 2) if not bad else f"fails ({bad[0]})")
                print(label, tau, c, [f"{r:.2f} {st}" for r, st in runs], flush=True)
            out_rows.append(
                [
                    label,
                    f"{base.frame}, {base.mass:g} kg, {tw:.1f}",
                    f"R {h.radius:.2f} m, {h.speed:.2f} m/s",
                    round(1000 * tau, 1),
                    *cells,
                ]
            )
    what = (
        "The bundled airframe presets on the disturbed helix scaled to their size (radius 30 arm lengths, "
        "speed sqrt(1.8 m/s^2 x radius), 30 s; 3 m/s wind through drag per unit mass, +20 % mass, 1 cm "
        "position noise), each controller at its defaults, flown with motor_tau = 0 and with the preset's "
        f"own motor time constant: the worst position RMSE [cm] of seeds {seeds[0]}-{seeds[-1]} (a failed "
        "flight shows its status). The last rows fly the F450 with the attitude MPC's horizon fixed at 4 "
        "instead of the one derived from the airframe."
    )
    sec = section(
        "airframes", "Airframe presets on the scaled helix", what, tables=[table(columns, out_rows)]
    )
    for r in out_rows:
        print(r)
    if not args.no_write:
        write_results("airframes", [sec])


if __name__ == "__main__":
    main()
