"""Attitude LPV-MPC: AttitudeMPC.step (numpy build + DAQP) against the same QP in cvxpy + OSQP.

Helpers for other benchmarks (``benchmarks/control_step.py`` imports them):

* :func:`realistic_sequence` - states, attitude references, thrusts and rotor sums of a closed-loop
  flight of the MPC on the RK4 plant, references shaped like an outer loop's (smooth tilts up to
  ~25 deg, steps that saturate the moments, a yaw ramp through +-pi, thrust varying around hover);
* :func:`build_cvxpy_problem` - the same QP, not condensed, as a *parametrised* cvxpy Problem (compiled
  once, DPP), with :func:`set_cvxpy_parameters` to load one step's data and :func:`solve_cvxpy`;
* :func:`time_mpc_steps`, :func:`time_cvxpy_steps` - per-step wall times, s.

Run ``python benchmarks/mpc_qp.py`` (``--steps N``): it replays the sequence through both, side by side,
prints the figures and writes ``benchmarks/results/mpc_qp.json``.
"""

from __future__ import annotations

import argparse
import gc
import math
import sys
import time
import warnings
from dataclasses import dataclass
from pathlib import Path

import cvxpy as cp
import numpy as np

sys.path.insert(0, str(Path(__file__).parent))

from _report import section, table, write_results  # noqa: E402
from radarfly.control.mpc import AttitudeMPC, MPCConfig, QPData  # noqa: E402
from radarfly.control.mpc.model import ANGLES  # noqa: E402
from radarfly.vehicle import Quadrotor, QuadState, VehicleParams, unmix  # noqa: E402

DEG = math.pi / 180.0


@dataclass
class StepInput:
    """One controller call: what the cascade passes to AttitudeMPC.step."""

    state: QuadState
    euler_ref: np.ndarray  # (3,) rad
    thrust: float  # N
    big_omega: float  # rad/s


def attitude_reference(t: float) -> np.ndarray:
    """(roll, pitch, yaw) references, rad, at time t (s): smooth tilts, saturating steps, a yaw ramp."""
    roll = 15.0 * math.sin(2 * math.pi * 0.35 * t) + 10.0 * math.sin(2 * math.pi * 1.1 * t)
    pitch = 12.0 * math.cos(2 * math.pi * 0.25 * t) - 8.0 * math.sin(2 * math.pi * 0.9 * t)
    phase = t % 6.0
    if 3.0 <= phase < 3.6:  # saturating steps: +60 deg of roll, then -50 deg of pitch, every 6 s
        roll += 60.0
    elif 4.5 <= phase < 5.1:
        pitch -= 50.0
    yaw = math.remainder(40.0 * t * DEG, 2 * math.pi) / DEG  # ramp 40 deg/s, wrapped into [-180, 180]
    return np.array([roll * DEG, pitch * DEG, yaw * DEG])


def realistic_sequence(
    params: VehicleParams | None = None, n_steps: int = 2000, config: MPCConfig | None = None
) -> list[StepInput]:
    """Inputs of ``n_steps`` consecutive MPC calls along a closed-loop flight on the RK4 plant.

    The MPC (``config``) flies the nonlinear plant (two RK4 sub-steps per period) towards
    :func:`attitude_reference`; U1 varies +-30 % around hover and is tilt-compensated, and the cascade's
    ``big_omega`` is the signed sum of the motor speeds commanded at the previous step. Deterministic.
    """
    params = params or VehicleParams()
    mpc = AttitudeMPC(params, config)
    quad = Quadrotor(params)
    x = QuadState(pos=[0.0, 0.0, 50.0]).as_vector().tolist()
    big_omega, out = 0.0, []
    for k in range(n_steps):
        t = k * mpc.dt
        state = QuadState.from_vector(np.asarray(x))
        tilt = max(math.cos(x[6]) * math.cos(x[7]), 0.5)
        thrust = params.hover_thrust * (1.0 + 0.3 * math.sin(2 * math.pi * 0.2 * t)) / tilt
        ref = attitude_reference(t)
        out.append(StepInput(state, ref, thrust, big_omega))
        moments, _ = mpc.step(state, ref, thrust=thrust, big_omega=big_omega)
        w = unmix(np.r_[thrust, moments], params)
        big_omega = float(w[0] - w[1] + w[2] - w[3])
        for _ in range(2):
            x = quad.step_vector(x, w.tolist(), mpc.dt / 2)
    return out


# ------------------------------------------------------------------------------------------- cvxpy twin


def build_cvxpy_problem(mpc: AttitudeMPC, state: QuadState, ref: np.ndarray) -> cp.Problem:
    """The QP of ``mpc`` at ``state`` written directly (not condensed) with cvxpy Parameters.

    Variables: augmented states ``x~_0..x~_N`` (9, N+1) and increments ``du`` (3, N); the dynamics (18)
    are equality constraints, the cost is (19) with the controller's Q, terminal weight and R, the
    constraints are the du bounds and the per-step moment rows; the terminal cost is taken around
    ``QPData.terminal_ref`` (the trim trajectory at step N: reference angles, reference Euler rates and the
    trim moments ``u_ss``). Every step-dependent quantity is a
    named Parameter (``a_aug``, ``b_aug``, ``x0``, ``y_ref``, ``terminal_ref``, ``moment_lower``,
    ``moment_upper``), so the problem is canonicalised once and each step only sets values
    (:func:`set_cvxpy_parameters`). ``state``/``ref`` give the first values (thrust at hover).
    """
    n, rows = mpc.horizon, mpc.fast.moment_rows.shape[0]
    a_aug = cp.Parameter((9, 9), name="a_aug")
    b_aug = cp.Parameter((9, 3), name="b_aug")
    x0 = cp.Parameter(9, name="x0")
    y_ref = cp.Parameter((n, 3), name="y_ref")
    terminal_ref = cp.Parameter(9, name="terminal_ref")
    lower, upper = cp.Parameter(rows, name="moment_lower"), cp.Parameter(rows, name="moment_upper")
    x = cp.Variable((9, n + 1))
    du = cp.Variable((3, n), name="du")
    du_max = mpc.build_qp(state, ref, mpc.params.hover_thrust).du_upper[:3]
    sqrt_q = np.sqrt(np.diag(mpc.stage_weight))
    vals, vecs = np.linalg.eigh(mpc.terminal_weight)
    sqrt_terminal = (vecs * np.sqrt(np.clip(vals, 0.0, None))).T
    cons = [x[:, 0] == x0]
    cost = cp.sum_squares(sqrt_terminal @ (x[:, n] - terminal_ref))
    for k in range(n):
        cons += [x[:, k + 1] == a_aug @ x[:, k] + b_aug @ du[:, k], cp.abs(du[:, k]) <= du_max]
        cons += [mpc.fast.moment_rows @ x[6:9, k + 1] <= upper, mpc.fast.moment_rows @ x[6:9, k + 1] >= lower]
        cost += cp.quad_form(du[:, k], mpc.du_weight)
        if k >= 1:
            cost += cp.sum_squares(cp.multiply(sqrt_q, x[ANGLES, k] - y_ref[k - 1]))
    problem = cp.Problem(cp.Minimize(cost), cons)
    set_cvxpy_parameters(problem, mpc.build_qp(state, ref, mpc.params.hover_thrust))
    return problem


def set_cvxpy_parameters(problem: cp.Problem, qp: QPData) -> None:
    """Load one step's model and bounds (from :meth:`AttitudeMPC.build_qp`) into the Parameters."""
    p = problem.param_dict
    p["a_aug"].value = qp.a_aug
    p["b_aug"].value = qp.b_aug
    p["x0"].value = qp.x0
    p["y_ref"].value = qp.y_ref
    p["terminal_ref"].value = qp.terminal_ref  # angles at N, reference rates, trim moments u_ss
    p["moment_lower"].value = qp.moment_lower
    p["moment_upper"].value = qp.moment_upper


def solve_cvxpy(problem: cp.Problem) -> np.ndarray:
    """Solve with OSQP (cvxpy's default settings, warm start) and return dU (3N,), N m."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        problem.solve(solver=cp.OSQP, warm_start=True)
    return np.asarray(problem.var_dict["du"].value).T.reshape(-1)


# ------------------------------------------------------------------------------------------- timing


def time_mpc_steps(mpc: AttitudeMPC, sequence: list[StepInput]) -> tuple[np.ndarray, np.ndarray]:
    """Wall time (s) of each ``mpc.step`` (build + DAQP) along the sequence, and the moments (n, 3)."""
    mpc.reset()
    times, moments = np.empty(len(sequence)), np.empty((len(sequence), 3))
    for k, s in enumerate(sequence):
        t0 = time.perf_counter()
        moments[k], _ = mpc.step(s.state, s.euler_ref, thrust=s.thrust, big_omega=s.big_omega)
        times[k] = time.perf_counter() - t0
    return times, moments


def time_cvxpy_steps(mpc: AttitudeMPC, sequence: list[StepInput]) -> tuple[np.ndarray, np.ndarray]:
    """Wall time (s) of each cvxpy+OSQP step (model data from build_qp, set Parameters, solve).

    The previous moments follow the cvxpy solution itself (its own closed loop of the first move).
    Returns the times and the first moves' moments (n, 3).
    """
    mpc.reset()
    problem = build_cvxpy_problem(mpc, sequence[0].state, sequence[0].euler_ref)
    solve_cvxpy(problem)  # the first solve compiles; not timed
    times, moments = np.empty(len(sequence)), np.empty((len(sequence), 3))
    for k, s in enumerate(sequence):
        t0 = time.perf_counter()
        qp = mpc.build_qp(s.state, s.euler_ref, s.thrust, s.big_omega)
        set_cvxpy_parameters(problem, qp)
        du = solve_cvxpy(problem)
        times[k] = time.perf_counter() - t0
        moments[k] = qp.x0[6:9] + du[:3]
        mpc.reset(moments=moments[k])
    return times, moments


@dataclass
class Comparison:
    """Per-step wall times of both pipelines over the rounds (rounds, steps), s, and their first moves."""

    daqp: np.ndarray
    cvxpy: np.ndarray
    moments_daqp: np.ndarray
    moments_cvxpy: np.ndarray

    @staticmethod
    def figures(times: np.ndarray) -> tuple[float, float, float]:
        """(median, p99, p99 of the per-step minimum over rounds), us.

        Median and p99 are the median over rounds of each round's figure; the last one filters the
        preemptions of a shared machine (a step is slow in every round only if its QP is).
        """
        med = float(np.median(np.median(times, axis=1))) * 1e6
        p99 = float(np.median(np.percentile(times, 99, axis=1))) * 1e6
        p99_min = float(np.percentile(times.min(axis=0), 99)) * 1e6
        return med, p99, p99_min


def compare(mpc_cfg: MPCConfig, sequence: list[StepInput], rounds: int) -> Comparison:
    """Alternate the two pipelines ``rounds`` times (GC off while timing) so both see the same load."""
    params = VehicleParams()
    daqp_t, cvx_t = [], []
    m_daqp = m_cvx = np.empty(0)
    gc.disable()
    try:
        for _ in range(rounds):
            t, m_daqp = time_mpc_steps(AttitudeMPC(params, mpc_cfg), sequence)
            daqp_t.append(t)
            t, m_cvx = time_cvxpy_steps(AttitudeMPC(params, mpc_cfg), sequence)
            cvx_t.append(t)
    finally:
        gc.enable()
    return Comparison(np.array(daqp_t), np.array(cvx_t), m_daqp, m_cvx)


def main(argv: list[str] | None = None) -> None:
    """Measure, print and (unless ``--no-write``) write ``benchmarks/results/mpc_qp.json``."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=2000, help="controller calls in the sequence")
    parser.add_argument("--rounds", type=int, default=3, help="interleaved repetitions of both pipelines")
    parser.add_argument("--no-write", action="store_true", help="print only, write no results")
    args = parser.parse_args(argv)
    rows = []
    bound = VehicleParams().input_bounds()[1][1:]
    for label, cfg in (("4 (default)", MPCConfig()), ("16", MPCConfig(horizon=16))):
        sequence = realistic_sequence(VehicleParams(), args.steps, cfg)
        res = compare(cfg, sequence, args.rounds)
        mpc = AttitudeMPC(VehicleParams(), cfg)
        active = sum(
            bool(mpc.step(s.state, s.euler_ref, thrust=s.thrust, big_omega=s.big_omega)[1]["active"])
            for s in sequence
        )
        d_med, d_p99, d_p99_min = Comparison.figures(res.daqp)
        c_med, c_p99, c_p99_min = Comparison.figures(res.cvxpy)
        gap = float(np.max(np.abs(res.moments_daqp - res.moments_cvxpy) / bound))
        rows.append(
            [
                label,
                round(d_med, 1),
                round(d_p99),
                round(d_p99_min),
                round(c_med),
                round(c_p99),
                round(c_p99_min),
                round(c_med / d_med, 1),
                f"{active} / {len(sequence)}",
                float(f"{gap:.1e}"),
            ]
        )
        print(
            f"N = {label}: AttitudeMPC.step median {d_med:.1f} us, p99 {d_p99:.1f} us (per-step min "
            f"{d_p99_min:.1f}); cvxpy+OSQP median {c_med:.0f} us, p99 {c_p99:.0f} us (per-step min "
            f"{c_p99_min:.0f}); ratio {c_med / d_med:.0f}x; steps with active constraints {active}; "
            f"max |moment gap| / bound {gap:.1e}"
        )
    what = (
        f"`AttitudeMPC.step` (schedule, ZOH, condensing, warm-started DAQP) against the same QP written "
        f"non-condensed in cvxpy with Parameters (compiled once) and solved by OSQP (cvxpy defaults, warm "
        f"start), on {args.steps} consecutive 100 Hz calls along a closed-loop flight of the MPC on the RK4 "
        "plant (smooth tilts, saturating +60 deg roll and -50 deg pitch steps, a yaw ramp through +-180 deg, "
        f"U1 +-30 % around hover), replayed {args.rounds} times with the two interleaved and GC off. Median "
        "and p99: the median over rounds of each round's figure; p99*: the p99 of each step's minimum over "
        "the rounds (it filters preemptions on a shared machine)."
    )
    sec = section(
        "mpc_qp",
        "Attitude LPV-MPC QP",
        what,
        tables=[
            table(
                [
                    "horizon N",
                    "step median us",
                    "step p99 us",
                    "step p99* us",
                    "cvxpy+OSQP median us",
                    "cvxpy p99 us",
                    "cvxpy p99* us",
                    "ratio of medians",
                    "steps with active constraints",
                    "max moment gap / bound (OSQP accuracy)",
                ],
                rows,
            )
        ],
    )
    if not args.no_write:
        write_results("mpc_qp", [sec])


if __name__ == "__main__":
    main()
