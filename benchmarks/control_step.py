"""Controller step time (lpv-mpc-itasmc, pid, lqr), the same MPC QP through cvxpy + OSQP, and the realtime
factor of a 60 s helix flight with the plant.

Run ``python benchmarks/control_step.py`` (``--rounds N``, ``--cvxpy-steps N``, ``--no-write``). Everything is
measured side by side in one run:

1. each controller flies the 60 s helix (radius 5 m, 3 m/s, climbing 0.2 m/s, nominal plant, RK4 at 5 ms)
   ``rounds`` times, interleaved; the simulator times every ``ctrl.step`` (``step_time_s`` of the log) and
   the whole loop (``realtime_factor``: simulated s / wall s of plant + controller + logging);
2. the attitude QPs of the first ``cvxpy_steps`` steps of the cascade's flight are replayed through
   ``AttitudeMPC.step`` (numpy build + DAQP) and through the same QP written in cvxpy and solved by OSQP
   (``benchmarks/mpc_qp.py``; parameters set per step, the problem compiled once), interleaved.

3. the same flights with the motor model on (plant and controllers at ``motor_tau`` = 40 ms);
4. a load-robust figure (``--replays R``, default 15): the (t, state, reference) of one 10 s helix flight are
   replayed R times through a fresh controller, each step's time is the minimum over the replays (a step
   slowed by the shared machine in one replay is not in another), and the figure is the median over the
   steps; cascade and PID, with and without the motor model. The controller does the same work in every
   replay (deterministic, reset between replays). One more replay counts the cascade's steps whose attitude
   QP went to DAQP (the others took the unconstrained optimum, which met every constraint).

Figures: medians over rounds of each round's median / 99th percentile, with the range over rounds; ratios
of medians from the same run.
Writes ``benchmarks/results/control_step.json``.

``--speed [--base COMMIT]``: the single flight's speed against a base commit's code in the same run
(``control_step_speed.json``): the base's tree is exported (``git archive``) into a temporary directory and
the same flights are flown there and here by two worker processes (``benchmarks/_speed_worker.py``), in
interleaved rounds: a disturbed 20 s cascade helix, the ridge mission's first 60 s (its CBF filter on) and
the agile set's motor-limit climb with its sidestep, whose control steps are split by whether the attitude
QP had active constraints; each is also set against the bare ``daqp.solve`` of the same QPs, timed there.
The same section flies the helix on this tree with each compiled path (plant, MPC step) on and off.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).parent))

from _report import section, table, write_results  # noqa: E402
from radarfly.control import make_controller  # noqa: E402
from radarfly.sim import simulate  # noqa: E402
from radarfly.sim.references import Helix  # noqa: E402
from radarfly.vehicle import VehicleParams  # noqa: E402

CONTROLLERS = ("lpv-mpc-itasmc", "pid", "lqr")
TARGET_STEP_US = 100.0
TARGET_CVXPY_RATIO = 20.0
TARGET_RTF = 50.0
#: The step-time target with the motor model on and the motor time constant it is measured at, s.
TARGET_LAG_STEP_US = 80.0
LAG_TAU = 0.04


def fly_rounds(
    rounds: int, duration: float, params: VehicleParams | None = None
) -> dict[str, dict[str, list[float]]]:
    """Per controller: per round median and p99 step time (us) and realtime factor (params: the plant and
    the controllers' model, None: the reference airframe)."""
    params = params or VehicleParams()
    helix = Helix(radius=5.0, speed=3.0, climb_rate=0.2, duration=duration)
    out: dict[str, dict[str, list[float]]] = {
        n: {"median": [], "p99": [], "rtf": [], "rmse": []} for n in CONTROLLERS
    }
    for _ in range(rounds):
        for name in CONTROLLERS:
            res = simulate(make_controller(name, params), helix, params=params)
            assert res.ok, res.status
            st = res.log.step_time_s * 1e6
            out[name]["median"].append(float(np.median(st)))
            out[name]["p99"].append(float(np.percentile(st, 99)))
            out[name]["rtf"].append(float(res.metrics["realtime_factor"]))
            out[name]["rmse"].append(float(res.metrics["rmse_pos_m"]))
    return out


def replay_medians(replays: int, duration: float = 10.0) -> dict[str, float]:
    """Per controller and motor_tau (0, LAG_TAU): the median over the steps of each step's minimum time
    over ``replays`` replays of one recorded flight (us); for the cascade also the share of its steps on
    which the attitude QP went to DAQP (``daqp@tau``: the others took the unconstrained optimum, feasible)."""
    import time

    helix = Helix(radius=5.0, speed=3.0, climb_rate=0.2, duration=duration)
    out: dict[str, float] = {}
    for tau in (0.0, LAG_TAU):
        params = replace(VehicleParams(), motor_tau=tau)
        for name in ("lpv-mpc-itasmc", "pid"):
            ctrl = make_controller(name, params)
            rec: list[tuple[float, Any, Any]] = []
            inner = ctrl.step

            def keep(t: float, s: Any, r: Any, inner: Any = inner, rec: Any = rec) -> Any:
                rec.append((t, s, r))
                return inner(t, s, r)

            ctrl.step = keep  # type: ignore[method-assign]
            simulate(ctrl, helix, params=params)
            ctrl = make_controller(name, params)
            times = np.full((replays, len(rec)), np.inf)
            clock = time.perf_counter
            for k in range(replays):
                ctrl.reset()
                step, row = ctrl.step, times[k]
                for i, (t, s, r) in enumerate(rec):
                    t0 = clock()
                    step(t, s, r)
                    row[i] = clock() - t0
            out[f"{name}@{tau}"] = float(np.median(times.min(axis=0))) * 1e6
            if name == "lpv-mpc-itasmc":  # one more replay, counting the steps that call DAQP
                ctrl.reset()
                mpc, calls = ctrl.mpc, [0]
                solve = mpc._daqp

                def counted(*a: Any, solve: Any = solve, calls: list[int] = calls) -> Any:
                    calls[0] += 1
                    return solve(*a)

                mpc._daqp = counted  # type: ignore[method-assign]
                for t, s, r in rec:
                    ctrl.step(t, s, r)
                out[f"daqp@{tau}"] = calls[0] / len(rec)
    return out


def record_mpc_inputs(n_steps: int) -> list[Any]:
    """The (state, reference horizon, thrust, Omega) the cascade passes to its MPC on the helix, n_steps."""
    from mpc_qp import StepInput

    params = VehicleParams()
    ctrl = make_controller("lpv-mpc-itasmc", params)
    mpc = ctrl.mpc
    inner = mpc.step
    seq: list[StepInput] = []
    preview = mpc.dt * np.arange(1, mpc.horizon + 1)

    def recording_step(state: Any, euler_ref: Any, **kw: Any) -> Any:
        moments, info = inner(state, euler_ref, **kw)
        roll, pitch, yaw = euler_ref
        yaw_rate = kw["yaw_rate"]
        # the same references as rows of an (N, 3) horizon (the replay's terminal rates are their difference)
        ref = np.column_stack(
            [np.full(mpc.horizon, roll), np.full(mpc.horizon, pitch), yaw + preview * yaw_rate]
        )
        seq.append(StepInput(state, ref, float(kw["thrust"]), float(info["big_omega"])))
        return moments, info

    mpc.step = recording_step  # type: ignore[method-assign]
    simulate(ctrl, Helix(duration=n_steps * ctrl.dt), params=params)
    return seq[:n_steps]


def cvxpy_comparison(n_steps: int, rounds: int) -> dict[str, float]:
    """Median per-step time (us) of AttitudeMPC.step and of the cvxpy + OSQP twin on the same QPs."""
    from mpc_qp import time_cvxpy_steps, time_mpc_steps
    from radarfly.control.mpc import AttitudeMPC

    params = VehicleParams()
    cfg = make_controller("lpv-mpc-itasmc", params).mpc.config
    seq = record_mpc_inputs(n_steps)
    daqp_med, cvx_med, max_diff = [], [], 0.0
    for _ in range(rounds):
        t_d, m_d = time_mpc_steps(AttitudeMPC(params, cfg), seq)
        t_c, m_c = time_cvxpy_steps(AttitudeMPC(params, cfg), seq)
        daqp_med.append(float(np.median(t_d)) * 1e6)
        cvx_med.append(float(np.median(t_c)) * 1e6)
        max_diff = max(max_diff, float(np.max(np.abs(m_d - m_c))))
    return {"mpc_us": float(np.median(daqp_med)), "cvxpy_us": float(np.median(cvx_med)), "max_diff": max_diff}


#: The commit ``--speed`` compares against by default: the single flight before its per-step fast paths.
SPEED_BASE = "55ad712"
#: The single-flight speed target: the cascade's real-time factor at least this many times the base's.
TARGET_SPEEDUP = 2.5
ROOT = Path(__file__).resolve().parents[1]


def _worker(src: Path, helix_s: float, ridge_s: float) -> subprocess.Popen[str]:
    """A speed worker on the radarfly of ``src``, prepared and waiting for rounds."""
    env = {**os.environ, "PYTHONPATH": str(src)}
    cmd = [sys.executable, str(ROOT / "benchmarks" / "_speed_worker.py"), str(ROOT / "scenarios")]
    proc = subprocess.Popen(
        [*cmd, str(helix_s), str(ridge_s)], stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True, env=env
    )
    assert proc.stdout is not None
    ready = json.loads(proc.stdout.readline())
    print(f"worker ready: {ready['ready']}", flush=True)
    return proc


def _round(proc: subprocess.Popen[str]) -> dict[str, Any]:
    assert proc.stdin is not None and proc.stdout is not None
    proc.stdin.write("round\n")
    proc.stdin.flush()
    return json.loads(proc.stdout.readline())  # type: ignore[no-any-return]


def speed_rounds(base: str, rounds: int, helix_s: float, ridge_s: float) -> dict[str, list[dict[str, Any]]]:
    """Interleaved rounds of the speed flights on the base commit's code and on this tree's."""
    out: dict[str, list[dict[str, Any]]] = {"base": [], "head": []}
    with tempfile.TemporaryDirectory(prefix="radarfly-base-") as tmp:
        archive = subprocess.run(["git", "archive", base, "src"], cwd=ROOT, capture_output=True, check=True)
        subprocess.run(["tar", "-x", "-C", tmp], input=archive.stdout, check=True)
        procs = {
            "base": _worker(Path(tmp) / "src", helix_s, ridge_s),
            "head": _worker(ROOT / "src", helix_s, ridge_s),
        }
        try:
            for k in range(rounds):
                order = ("base", "head") if k % 2 == 0 else ("head", "base")
                for side in order:
                    out[side].append(_round(procs[side]))
                b, h = out["base"][-1], out["head"][-1]
                print(f"round {k + 1}: helix RTF {b['helix_rtf']:.1f} -> {h['helix_rtf']:.1f}, "
                      f"ridge {b['ridge_rtf']:.1f} -> {h['ridge_rtf']:.1f}", flush=True)  # fmt: skip
        finally:
            for proc in procs.values():
                proc.communicate("quit\n", timeout=60)
    return out


def step_parts() -> list[list[object]]:
    """Where a control step's time goes on this tree: the pieces of the cascade's helix flight, each the
    minimum over repeats of its mean time (us, robust to a shared machine), with its calls per step."""
    import time
    import timeit

    import daqp

    from radarfly.scenario import DisturbanceConfig
    from radarfly.sim.disturbance import DisturbanceModel
    from radarfly.vehicle import Quadrotor

    sys.path.insert(0, str(ROOT / "benchmarks"))
    from _disturbed import ALL_ON

    params = VehicleParams()
    ctrl = make_controller("lpv-mpc-itasmc", params)
    rec: list[tuple[float, Any, Any]] = []
    calls: list[tuple[Any, Any, dict[str, Any]]] = []
    inner, mpc_step = ctrl.step, ctrl.mpc.step

    def keep(t: float, s: Any, r: Any) -> Any:
        rec.append((t, s, r))
        return inner(t, s, r)

    def keep_mpc(state: Any, ref: Any, **kw: Any) -> Any:
        calls.append((state, ref, kw))
        return mpc_step(state, ref, **kw)

    ctrl.step, ctrl.mpc.step = keep, keep_mpc  # type: ignore[method-assign]
    simulate(ctrl, Helix(duration=5.0), params=params)
    ctrl.step, ctrl.mpc.step = inner, mpc_step  # type: ignore[method-assign]

    def best(fn: Any, number: int = 100) -> float:  # short repeats: one is often left alone by the others
        return min(timeit.repeat(fn, number=number, repeat=31)) / number * 1e6

    times = np.full((15, len(rec)), np.inf)
    clock = time.perf_counter
    for k in range(15):
        ctrl.reset()
        for i, (t, s, r) in enumerate(rec):
            t0 = clock()
            ctrl.step(t, s, r)
            times[k, i] = clock() - t0
    per_step = times.min(axis=0) * 1e6
    mpc, fast = ctrl.mpc, ctrl.mpc.fast
    state, ref, kw = calls[len(calls) // 2]
    roll, pitch, yaw = ref
    args = (state, roll, pitch, yaw, kw["yaw_rate"], kw["thrust"], kw["big_omega"])
    data = mpc._ramp(*args)
    quad = Quadrotor(params)
    x, w = state.as_vector().tolist(), [params.hover_speed] * 4
    dist = DisturbanceModel.from_config(DisturbanceConfig(**ALL_ON), np.random.default_rng(0))
    terms = dist.external_terms(0.0, 0.005)
    mpc._daqp(data[2], data[3])  # DAQP's buffers of this step
    qp = (
        fast._hess.copy(),
        fast._lin.copy(),
        fast._a_ineq,
        fast._bounds_upper.copy(),
        fast._bounds_lower.copy(),
    )
    sense = fast._sense.copy()
    small, four = np.zeros((9, 9)), [1.0, 2.0, 3.0, 4.0]
    rows: list[list[object]] = []
    single = mpc.compiled_step
    plant_rows: list[tuple[str, float, float]] = []
    if single is not None:  # the compiled paths rf.fly takes with numba
        from radarfly.sim.loop import _CompiledPlant

        euler, omega, yr = state.euler, state.omega, float(kw["yaw_rate"])
        th, bo = float(kw["thrust"]), float(kw["big_omega"])
        u_keep, a_keep = mpc.fast.u_prev, mpc.fast.acting

        def compiled_mpc() -> None:
            single(euler, omega, roll, pitch, yaw, yr, th, bo)
            mpc.fast.u_prev, mpc.fast.acting = u_keep, a_keep

        cplant = _CompiledPlant(params, state, 2, 0.005, dist)
        w_arr = np.array(w)

        def compiled_period() -> None:
            cplant.measure()
            cplant.advance(0.0, w_arr)
            cplant._xa[:] = x

        plant_rows = [
            ("  MPC: compiled unconstrained step (SingleStep)", best(compiled_mpc), 1),
            ("plant period compiled: noise + 2 RK4 sub-steps + gusts", best(compiled_period), 1),
        ]
    pieces: list[tuple[str, float, float]] = [
        ("cascade step with the position loop (replay)", float(np.median(per_step[0::2])), 0.5),
        ("cascade step without it (replay)", float(np.median(per_step[1::2])), 0.5),
        ("  MPC readable: model, ZOH, condensed QP (_ramp)", best(lambda: mpc._ramp(*args)), 0),
        (
            "  MPC readable: unconstrained solve + row check",
            best(lambda: mpc._unconstrained(data[2], data[3])),
            0,
        ),
        *plant_rows[:1],
        ("  position loop (IT-ASMC + inversion)", best(lambda: ctrl._outer(0.0, state, rec[0][2])), 0.5),
        ("plant sub-step readable, RK4 (step_floats)", best(lambda: quad.step_floats(x, w, 0.005, terms)), 0),
        ("gust and wind readable (external_terms)", best(lambda: dist.external_terms(0.0, 0.005)), 0),
        ("measurement noise + QuadState readable (measure_vector)", best(lambda: dist.measure_vector(x)), 0),
        *plant_rows[1:],
        ("numpy: one 9x9 @ 9x9 ndarray.dot(out=)", best(lambda: small.dot(small, out=small)), 0),
        ("numpy: np.array of 4 floats", best(lambda: np.array(four)), 0),
        ("bare daqp.solve of one step's QP", best(lambda: daqp.solve(*qp, sense)), 0),
    ]
    for label, us, n in pieces:
        rows.append([label, round(us, 2), n, round(us * n, 2) if n else ""])
    return rows


def path_rounds(rounds: int, helix_s: float) -> dict[str, list[float]]:
    """What each compiled path buys on this tree: the disturbed cascade helix's real-time factor with the
    plant and the MPC step each readable or compiled, interleaved rounds (in this process)."""
    from radarfly.scenario import DisturbanceConfig
    from radarfly.sim.disturbance import DisturbanceModel

    sys.path.insert(0, str(ROOT / "benchmarks"))
    from _disturbed import ALL_ON

    params = VehicleParams()
    helix = Helix(duration=helix_s)
    out: dict[str, list[float]] = {k: [] for k in PATHS}
    for k in range(rounds + 1):  # the first round loads the compiled kernels: not counted
        for key, (plant, mpc) in PATHS.items():
            ctrl = make_controller("lpv-mpc-itasmc", params)
            if not mpc:
                ctrl.mpc.compiled_step = None
            dist = DisturbanceModel.from_config(DisturbanceConfig(**ALL_ON), np.random.default_rng(0))
            res = simulate(ctrl, helix if k else Helix(duration=0.5), params=params, disturbance=dist,
                           compiled=plant)  # fmt: skip
            if k:
                out[key].append(float(res.metrics["realtime_factor"]))
    return out


#: The combinations :func:`path_rounds` flies: (compiled plant, compiled MPC step).
PATHS = {
    "readable plant and MPC": (False, False),
    "compiled plant": (True, False),
    "compiled MPC step": (False, True),
    "both compiled (rf.fly)": (True, True),
}


def speed_section(base: str, rounds: int, helix_s: float, ridge_s: float) -> dict[str, object]:
    """The ``--speed`` section: real-time factors base vs this tree, step times against DAQP's bare solve."""
    runs = speed_rounds(base, rounds, helix_s, ridge_s)

    def med(side: str, key: str, i: int | None = None) -> float:
        vals = [r[key] if i is None else r[key][i] for r in runs[side]]
        return float(np.median(vals))

    flights = (("helix", f"disturbed cascade helix, {helix_s:g} s"), ("ridge", f"ridge mission, first {ridge_s:g} s"),
               ("sidestep", "agile motor-limit climb with sidestep, 6 s"))  # fmt: skip

    def paired(
        key: str,
    ) -> float:  # the median of the rounds' ratios: each round's two flights ran back to back
        pairs = zip(runs["head"], runs["base"], strict=True)
        return float(np.median([h[key] / b[key] for h, b in pairs]))

    rtf_rows, figures = [], {}
    for key, label in flights:
        b, h, ratio = med("base", f"{key}_rtf"), med("head", f"{key}_rtf"), paired(f"{key}_rtf")
        rtf_rows.append([label, round(b, 1), round(h, 1), round(h / b, 2), round(ratio, 2)])
        figures[f"{key}: RTF base / this tree / paired ratio"] = [round(b, 1), round(h, 1), round(ratio, 2)]
    step_rows = []
    for side in ("base", "head"):
        daqp_us = med(side, "daqp_us")
        for key, label in (("sidestep_active", "sidestep, active QP constraints"),
                           ("sidestep_free", "sidestep, no active constraint"), ("helix_steps", "helix (none active)")):  # fmt: skip
            m, p99 = med(side, key, 0), med(side, key, 1)
            n = int(runs[side][0][key][2])
            step_rows.append(
                [side, label, n, round(m, 1), round(p99, 1), round(m / daqp_us, 2), round(p99 / daqp_us, 2)]
            )
        step_rows.append([side, "bare daqp.solve of the same QPs", "", round(daqp_us, 1), "", 1.0, ""])
    head = runs["head"]
    daqp_h = med("head", "daqp_us")
    figures["helix RTF ratio this tree / base, paired (target >= 2.5)"] = round(paired("helix_rtf"), 2)
    # CPU time: what other processes take from the wall clock is not in it
    figures["helix CPU time of the rf.fly call, base / this tree (paired)"] = round(
        1.0 / paired("helix_cpu_s"), 2
    )
    figures["control step / bare DAQP, active constraints: median, p99"] = [
        round(med("head", "sidestep_active", 0) / daqp_h, 2),
        round(med("head", "sidestep_active", 1) / daqp_h, 2),
    ]
    figures["control step / bare DAQP, no active constraint: median, p99"] = [
        round(med("head", "sidestep_free", 0) / daqp_h, 2),
        round(med("head", "sidestep_free", 1) / daqp_h, 2),
    ]
    figures["bare DAQP solve, us (QP size n, rows)"] = f"{daqp_h:.1f} ({head[0]['qp_size']})"
    figures["sidestep steps with active constraints, %"] = round(100 * head[0]["sidestep_active_share"], 1)
    figures["position-loop periods per second, helix (2 control steps each)"] = round(
        med("head", "helix_rtf") / (2 * 0.01), 0
    )
    paths = path_rounds(rounds, helix_s)
    slow = float(np.median(paths["readable plant and MPC"]))
    path_rows = [
        [k, round(float(np.median(v)), 1), round(float(np.median(v)) / slow, 2)] for k, v in paths.items()
    ]
    figures["load_1min"] = round(os.getloadavg()[0], 2)  # fmt: skip
    what = (
        f"The single flight's speed, this tree against commit {base} (its src exported into a temporary "
        f"directory), {rounds} interleaved rounds of the same flights in two worker processes; medians over "
        "rounds (and of each round's ratio, its two flights back to back). RTF: simulated s / wall s of "
        "the closed loop (rf.fly's realtime_factor); the helix's CPU time (the whole rf.fly call, "
        "process_time: what other processes take is not in it) paired the same way. Step times: "
        "ctrl.step as the simulator logs it, on the agile climb split by whether the attitude QP had "
        "active constraints (DAQP called), as ratios to the median cold daqp.solve of the same QPs timed "
        "in the same run. What each compiled path buys: the helix flown on this tree with the plant and "
        "the MPC step each readable or compiled (simulate(compiled=...), AttitudeMPC.compiled_step), "
        f"interleaved in this process. Target: helix RTF >= {TARGET_SPEEDUP:g}x the base's."
    )
    return section(
        "speed",
        "Single-flight speed against the base code",
        what,
        tables=[
            table(
                ["flight", "RTF base", "RTF this tree", "ratio of medians", "median of round ratios"],
                rtf_rows,
                title="Real-time factor",
            ),
            table(
                ["code", "steps", "n", "median us", "p99 us", "median / DAQP", "p99 / DAQP"],
                step_rows,
                title="Cascade control step against the bare DAQP solve",
            ),
            table(
                ["paths (this tree)", "helix RTF", "x readable"],
                path_rows,
                title=f"What each compiled path buys: the disturbed cascade helix, {helix_s:g} s",
            ),
            table(
                ["piece", "us per call", "calls per control step", "us per control step"],
                step_parts(),
                title="Where a control step's time goes (this tree, helix; best of 15 replays / 31 repeats)",
            ),
        ],
        figures=figures,
    )


def main(argv: list[str] | None = None) -> None:
    """Measure, print, and write ``benchmarks/results/control_step.json``."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=5, help="interleaved flights per controller")
    parser.add_argument("--duration", type=float, default=60.0, help="helix length, s")
    parser.add_argument("--cvxpy-steps", type=int, default=1000, help="QPs replayed through cvxpy")
    parser.add_argument("--replays", type=int, default=15, help="replays of the load-robust figure")
    parser.add_argument("--no-write", action="store_true", help="print only")
    parser.add_argument("--speed", action="store_true", help="only the speed section against --base")
    parser.add_argument("--base", default=SPEED_BASE, help="the commit --speed compares against")
    parser.add_argument("--helix", type=float, default=20.0, help="--speed: the helix's simulated s")
    parser.add_argument("--ridge", type=float, default=60.0, help="--speed: the ridge flight's simulated s")
    args = parser.parse_args(argv)
    if args.speed:
        sec = speed_section(args.base, args.rounds, args.helix, args.ridge)
        print(json.dumps(sec, indent=1))
        if not args.no_write:
            write_results("control_step_speed", [sec])
        return

    flights = fly_rounds(args.rounds, args.duration)
    # the motor model on (12-state attitude model, thrust lead): plant and model at motor_tau = LAG_TAU
    lagged = fly_rounds(args.rounds, args.duration, replace(VehicleParams(), motor_tau=LAG_TAU))
    lag_med = float(np.median(lagged["lpv-mpc-itasmc"]["median"]))
    lag_pid = float(np.median(lagged["pid"]["median"]))
    cvx = cvxpy_comparison(args.cvxpy_steps, max(1, args.rounds - 1))
    rep = replay_medians(args.replays)
    casc = flights["lpv-mpc-itasmc"]
    casc_med = float(np.median(casc["median"]))
    ratio = cvx["cvxpy_us"] / casc_med
    rtf = float(np.median(casc["rtf"]))

    flight_rows = []
    for label, runs in (("", flights), (f", motor_tau {1000 * LAG_TAU:.0f} ms", lagged)):
        for name in CONTROLLERS:
            f = runs[name]
            flight_rows.append(
                [
                    f"`{name}`{label}",
                    round(float(np.median(f["median"])), 1),
                    round(float(np.median(f["p99"])), 1),
                    round(float(np.median(f["rtf"])), 1),
                    round(1000 * float(np.median(f["rmse"])), 3),
                ]
            )
    c0, p0 = rep["lpv-mpc-itasmc@0.0"], rep["pid@0.0"]
    c1, p1 = rep[f"lpv-mpc-itasmc@{LAG_TAU}"], rep[f"pid@{LAG_TAU}"]
    what = (
        f"Per-step wall time of `ctrl.step` as the simulator records it on the {args.duration:g} s helix "
        f"(radius 5 m, 3 m/s, climb 0.2 m/s; nominal plant, RK4 at 5 ms), {args.rounds} interleaved flights "
        f"per controller, without and with the motor model (motor_tau {1000 * LAG_TAU:.0f} ms), against the "
        "`pid` step of the same run; the realtime factor of the whole loop; the same attitude QPs "
        f"({args.cvxpy_steps} steps of the cascade's flight) through cvxpy + OSQP. The load-robust figure "
        f"replays one 10 s flight {args.replays} times and takes each step's minimum. Targets: cascade step "
        f"<= {TARGET_STEP_US:.0f} us ({TARGET_LAG_STEP_US:.0f} us with the motor model), cvxpy / cascade >= "
        f"{TARGET_CVXPY_RATIO:.0f}x, realtime factor >= {TARGET_RTF:.0f}."
    )
    sec = section(
        "control_step",
        "Controller step time, cvxpy comparison, realtime factor",
        what,
        tables=[
            table(
                ["controller", "step median us", "step p99 us", "realtime factor", "RMSE mm"],
                flight_rows,
                title=f"{args.duration:g} s helix flights",
            ),
            table(
                ["pipeline", "step median us"],
                [
                    ["`AttitudeMPC.step` (numpy build + DAQP)", round(cvx["mpc_us"], 1)],
                    [
                        "cvxpy + OSQP (parametrised, compiled once; build + set + solve)",
                        round(cvx["cvxpy_us"], 1),
                    ],
                ],
                title=f"The same attitude QPs ({args.cvxpy_steps} steps), replayed side by side",
            ),
        ],
        figures={
            "cascade full step (outer loop + MPC + QP), median us": round(casc_med, 1),
            "cascade step, range of the per-round medians, us": [
                round(min(casc["median"]), 1),
                round(max(casc["median"]), 1),
            ],
            "cascade step / pid step": round(casc_med / float(np.median(flights["pid"]["median"])), 2),
            f"cascade step with motor_tau {1000 * LAG_TAU:.0f} ms, median us": round(lag_med, 1),
            "with the motor model: cascade step / pid step": round(lag_med / lag_pid, 2),
            "with the motor model / without": round(lag_med / casc_med, 2),
            "cvxpy + OSQP / cascade step": round(ratio, 1),
            "cvxpy + OSQP / MPC step alone": round(cvx["cvxpy_us"] / cvx["mpc_us"], 1),
            "largest first-move difference, N m": float(f"{cvx['max_diff']:.2e}"),
            "realtime factor, cascade": round(rtf, 1),
            "load-robust replay: cascade us (x pid)": f"{c0:.1f} ({c0 / p0:.2f}x)",
            "load-robust replay with the motor model: cascade us (x pid)": f"{c1:.1f} ({c1 / p1:.2f}x)",
            "steps whose attitude QP went to DAQP, % (without / with the motor model)": [
                round(100 * rep["daqp@0.0"], 1),
                round(100 * rep[f"daqp@{LAG_TAU}"], 1),
            ],
        },
    )
    print(json.dumps(sec, indent=1))
    if not args.no_write:
        write_results("control_step", [sec])


if __name__ == "__main__":
    main()
