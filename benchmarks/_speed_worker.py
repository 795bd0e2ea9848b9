"""One side of ``control_step.py --speed``: flies the speed flights on the radarfly found first on the path.

Run by ``benchmarks/control_step.py`` with ``PYTHONPATH`` set to the ``src`` of the code under test (the
current tree, or a copy of a base commit); it uses only API that both sides have. It reads one command a
line from stdin: ``round`` flies every flight once and prints one JSON line of figures; ``quit`` ends it.
"""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path
from typing import Any

import daqp
import numpy as np

import radarfly as rf
from _disturbed import ALL_ON
from radarfly.control import make_controller
from radarfly.experiments.agile import AGILE_CLIMB_SHARE, AGILE_SIDESTEP_M, ClimbSidestep
from radarfly.scenario import DisturbanceConfig
from radarfly.sim import simulate
from radarfly.sim.references import Helix
from radarfly.vehicle import VehicleParams

CASCADE = "lpv-mpc-itasmc"


class Flights:
    """The flights of one round, prepared once (scenarios, the ridge plan, the sidestep reference)."""

    def __init__(self, scenarios: Path, helix_s: float, ridge_s: float) -> None:
        open_scn = rf.load_scenario(scenarios / "open.toml")
        self.helix_scn = open_scn.model_copy(update={"disturbance": DisturbanceConfig(**ALL_ON)})
        self.helix = Helix(duration=helix_s)
        ridge = rf.load_scenario(scenarios / "ridge.toml")
        self.ridge_scn = ridge.with_updates(planner={"max_samples": 400})  # a plan that ignores the clock
        self.ridge_plan = rf.plan(self.ridge_scn, seed=0)
        self.ridge_s = ridge_s
        self.params = VehicleParams()
        self.sidestep = ClimbSidestep.at_motor_limit(
            self.params, AGILE_CLIMB_SHARE, speed=12.0, coast_s=1.0, duration=6.0, side=AGILE_SIDESTEP_M
        )
        self.qps: list[tuple[np.ndarray, ...]] = []
        rf.fly(self.helix_scn, CASCADE, 0, trajectory=Helix(duration=0.2))  # imports and caches

    def round(self) -> dict[str, Any]:
        """Fly each flight once: real-time factors, step times (us) split by active QP constraints."""
        out: dict[str, Any] = {}
        cpu0 = time.process_time()
        res = rf.fly(self.helix_scn, CASCADE, 0, trajectory=self.helix)
        out["helix_cpu_s"] = time.process_time() - cpu0  # the whole call's CPU time: robust to other load
        out["helix_rtf"] = float(res.metrics["realtime_factor"])
        out["helix_steps"] = _quantiles(res.log.step_time_s * 1e6)
        res = rf.fly(self.ridge_scn, CASCADE, 0, plan=self.ridge_plan, duration=self.ridge_s)
        out["ridge_rtf"] = float(res.metrics["realtime_factor"])
        out["ridge_ok"] = res.status
        active, res = self._sidestep()
        st = res.log.step_time_s * 1e6
        out["sidestep_rtf"] = float(res.metrics["realtime_factor"])
        out["sidestep_active"] = _quantiles(st[active])
        out["sidestep_free"] = _quantiles(st[~active])
        out["sidestep_active_share"] = float(active.mean())
        out["daqp_us"] = self._bare_daqp()
        out["qp_size"] = [int(self.qps[0][0].shape[0]), int(self.qps[0][2].shape[0])] if self.qps else []
        return out

    def _sidestep(self) -> tuple[np.ndarray, Any]:
        """The agile climb with its sidestep; per step whether the attitude QP had active constraints."""
        ctrl = make_controller(CASCADE, self.params, config={"gains": "tuned"})
        flags: list[bool] = []
        inner, mpc = ctrl.step, ctrl.mpc
        solve = mpc._daqp

        def step(t: float, s: Any, r: Any) -> Any:
            cmd = inner(t, s, r)
            flags.append(cmd.info.qp_active > 0)
            return cmd

        def keep_qp(*a: Any) -> Any:  # the QPs DAQP solves, copied for the bare solve (first round only)
            out = solve(*a)
            if len(self.qps) < 200:
                f = mpc.fast
                data = (f._hess, f._lin, f._a_ineq, f._bounds_upper, f._bounds_lower, f._sense)
                self.qps.append(tuple(np.array(v) for v in data))
            return out

        ctrl.step = step  # type: ignore[method-assign]
        if not self.qps:
            mpc._daqp = keep_qp  # type: ignore[method-assign]
        res = simulate(ctrl, self.sidestep, params=self.params)
        return np.array(flags[: len(res.log)], dtype=bool), res

    def _bare_daqp(self) -> float:
        """Median over the recorded QPs of the median of 15 cold ``daqp.solve`` calls on each, us."""
        clock = time.perf_counter
        per_qp = []
        for h, f, a, bu, bl, sense in self.qps[::4]:
            times = []
            for _ in range(15):
                t0 = clock()
                daqp.solve(h, f, a, bu, bl, sense)
                times.append(clock() - t0)
            per_qp.append(float(np.median(times)))
        return float(np.median(per_qp)) * 1e6 if per_qp else float("nan")


def _quantiles(us: np.ndarray) -> list[float]:
    """(median, p99, count) of step times in us."""
    if us.size == 0:
        return [float("nan"), float("nan"), 0]
    return [float(np.median(us)), float(np.percentile(us, 99)), int(us.size)]


def main() -> None:
    scenarios, helix_s, ridge_s = Path(sys.argv[1]), float(sys.argv[2]), float(sys.argv[3])
    flights = Flights(scenarios, helix_s, ridge_s)
    print(json.dumps({"ready": rf.__file__}), flush=True)
    for line in sys.stdin:
        if line.strip() != "round":
            break
        print(json.dumps(flights.round()), flush=True)


if __name__ == "__main__":
    main()
