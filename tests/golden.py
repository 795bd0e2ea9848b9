"""Golden flights: one seeded 20 s mission per controller, recorded so that a restructuring can prove that it
changed nothing.

The "mission" case plans the ridge mission on a work budget of 400 samples (so the plan does not depend on
the machine's speed or load) and flies its first 20 s with every
disturbance on (wind through drag, gusts, +20 % mass, sensor noise) through the CBF filter. The stored log is
decimated to every 20th controller step (0.2 s) and holds the states, the commands and the metrics that do not
measure wall time. The "cbf" case flies a helix whose seaward side reaches into R1's coverage + margin, so the
CBF filter decides part of the flight (same disturbances, same world).

Regenerate after a deliberate change of behaviour (and say why in the commit)::

    .venv/bin/python -m tests.golden
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

import radarfly as rf

ROOT = Path(__file__).resolve().parents[1]
DATA = Path(__file__).resolve().parent / "data" / "golden_flights.npz"

CONTROLLERS = ("lpv-mpc-itasmc", "pid", "lqr")
CASES = ("mission", "cbf")
SEED = 3
DURATION_S = 20.0
EVERY = 20  # keep every 20th controller step (0.2 s)
COLUMNS = ("t", "pos", "vel", "euler", "omega", "thrust", "moments", "motor_speeds", "cbf_slack")
#: Metrics compared (the timing metrics measure the machine, not the flight).
METRICS = (
    "rmse_pos_m",
    "max_err_pos_m",
    "detected_steps",
    "min_radar_margin_m",
    "min_terrain_clearance_m",
    "exposure_integral",
    "control_effort",
    "cbf_active_fraction",
    "qp_infeasible_steps",
)
DISTURBANCE = {
    "wind": [3.0, -2.0, 0.0],
    "drag": [0.25, 0.25, 0.25],
    "gust_std": 0.8,
    "gust_tau": 2.0,
    "mass_scale": 1.2,
    "noise_pos_std": 0.01,
    "noise_vel_std": 0.02,
    "noise_att_std": 0.002,
    "noise_rate_std": 0.01,
}


def scenario() -> Any:
    """The ridge scenario with the deterministic planner settings and the disturbances of the golden cases."""
    scn = rf.load_scenario(ROOT / "scenarios" / "ridge.toml")
    return scn.with_updates(planner={"max_samples": 400}, disturbance=DISTURBANCE)


#: The helix of the "cbf" case: its nearest point is ~224 m from R1's antenna (coverage 220 m + margin 10 m).
HELIX = {"centre": (85.0, 85.0, 30.0), "radius": 10.0, "speed": 3.0, "climb_rate": 0.0}


def _columns(key: str, result: Any) -> dict[str, np.ndarray]:
    log = result.log
    out = {f"{key}/{c}": np.asarray(getattr(log, c))[::EVERY].copy() for c in COLUMNS}
    for m in METRICS:
        out[f"{key}/metric/{m}"] = np.asarray(float(result.metrics[m]))
    return out


def fly_case(
    case: str, controller: str, scn: Any, plan: Any = None, world: Any = None
) -> dict[str, np.ndarray]:
    """Fly one golden case; its decimated columns and metrics, keyed ``<case>/<controller>/<name>``."""
    if case == "mission":
        result = rf.fly(scn, controller=controller, seed=SEED, plan=plan, duration=DURATION_S)
    else:
        from radarfly.sim.references import builtin_reference

        ref = builtin_reference("helix", duration=DURATION_S, **HELIX)
        result = rf.fly(scn, controller=controller, seed=SEED, trajectory=ref, world=world)
    return _columns(f"{case}/{controller}", result)


def record() -> dict[str, np.ndarray]:
    """Fly every case (one plan shared by the three controllers, as a comparison flies them)."""
    scn = scenario()
    plan = rf.plan(scn, seed=SEED)
    world = rf.World.from_scenario(scn)
    data: dict[str, np.ndarray] = {"plan/waypoints": np.asarray(plan.waypoints)}
    for case in CASES:
        for name in CONTROLLERS:
            data.update(fly_case(case, name, scn, plan=plan, world=world))
    return data


def main() -> None:
    data = record()
    DATA.parent.mkdir(parents=True, exist_ok=True)
    np.savez_compressed(DATA, **data)
    print(f"wrote {DATA.relative_to(ROOT)} ({DATA.stat().st_size / 1024:.0f} KiB, {len(data)} arrays)")


if __name__ == "__main__":
    main()
