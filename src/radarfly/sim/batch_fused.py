"""Runs of many lockstep steps in one compiled call (numba): the closed loop of PID, LQR and cascade.

The step-by-step loop of :func:`radarfly.sim.batch._fly_arrays` is the specification. Where nothing in a
step needs Python (the array PID, LQR or cascade without CBF filters or input delay, every flight's
normal draws laid out alike, no replanner), :func:`run` flies the steps ``k .. k_end - 1`` in one call of
a compiled loop: per step each flight's measurement noise, the controller's compiled step
(:func:`radarfly.control.batch_kernel.pid_step`, :func:`~radarfly.control.batch_kernel.lqr_step`,
:func:`~radarfly.control.batch_kernel.cascade_step`), the row of the log buffer, the plant's control
period (:func:`radarfly.sim.batch_kernel.advance_rows`) and the guards' screen
(:func:`radarfly.sim.batch_kernel.suspects`), the same kernels with the same arrays, so the flights are
those of the step-by-step loop to the bit. A run ends early after a step at which a row is suspect; the
caller then applies the guards of that last step (their messages, the terrain) in Python. A cascade step
at which some row's MPC needs its QP (or expm) is undone, from a copy of the state taken before it, and
the run ends before it: the step-by-step loop flies it. The step time logged for a flight in a run is
the run's wall time over its steps and flights.
"""

from __future__ import annotations

import time
from typing import TYPE_CHECKING, Any, Protocol

import numpy as np

from radarfly.control import batch_kernel as control_kernel
from radarfly.control.batch import BatchLQR, BatchPID
from radarfly.control.batch_cascade import BatchCascade
from radarfly.control.mpc.discretise import SERIES_NORM_LIMIT
from radarfly.runtime.jit import AVAILABLE
from radarfly.runtime.jit import jit as _jit
from radarfly.sim import batch_kernel as plant_kernel

if TYPE_CHECKING:
    from radarfly.sim.batch_inputs import StepInputs
    from radarfly.sim.batch_plant import BatchPlant

#: The array controllers whose steps run compiled here.
Batched = BatchPID | BatchLQR | BatchCascade


class LogBuffers(Protocol):
    """The lockstep's log buffers (``radarfly.sim.batch._ArrayLog``): (chunk, flights, ...) arrays."""

    k0: int
    x: np.ndarray
    rpos: np.ndarray
    rvel: np.ndarray
    ryaw: np.ndarray
    u1: np.ndarray
    m: np.ndarray
    w: np.ndarray
    er: np.ndarray
    active: np.ndarray
    slack: np.ndarray
    st: np.ndarray
    n: np.ndarray


def _measure(
    xt: np.ndarray, std: np.ndarray, z: np.ndarray, noisy: bool, n_gust: int, xm: np.ndarray,
    dr: np.ndarray,
) -> None:  # fmt: skip
    """The measured states ``xm`` (B, 12) of the true ``xt`` (12, B) and the gust draws ``dr`` of a step.

    ``z`` (B, n_draws): the step's normal draws, the noise (12, when ``noisy``) then ``n_gust`` gust draws.
    """
    off = 12 if noisy else 0
    for i in range(xm.shape[0]):
        for a in range(12):
            xm[i, a] = xt[a, i] + std[i, a] * z[i, a] if noisy else xt[a, i]
        for e in range(n_gust):
            dr[i, e // 3, e % 3] = z[i, off + e]


def _record(
    jl: int, k: int, cols: np.ndarray, xt: np.ndarray, rpos: np.ndarray, rvel: np.ndarray, ryaw: np.ndarray,
    u1: np.ndarray, moments: np.ndarray, speeds: np.ndarray, er: np.ndarray, log_x: np.ndarray,
    log_rpos: np.ndarray, log_rvel: np.ndarray, log_ryaw: np.ndarray, log_u1: np.ndarray, log_m: np.ndarray,
    log_w: np.ndarray, log_er: np.ndarray, log_active: np.ndarray, log_slack: np.ndarray, log_n: np.ndarray,
) -> None:  # fmt: skip
    """Row ``jl`` of the log buffers (``_ArrayLog``) of step ``k``: what ``_ArrayLog.add`` records."""
    for i in range(cols.shape[0]):
        c = cols[i]
        for a in range(12):
            log_x[jl, c, a] = xt[a, i]
        for a in range(3):
            log_rpos[jl, c, a], log_rvel[jl, c, a] = rpos[i, a], rvel[i, a]
            log_m[jl, c, a], log_er[jl, c, a] = moments[i, a], er[i, a]
        for a in range(4):
            log_w[jl, c, a] = speeds[i, a]
        log_ryaw[jl, c], log_u1[jl, c] = ryaw[i], u1[i]
        log_active[jl, c], log_slack[jl, c] = False, 0.0
        log_n[c] = k + 1


def _advance(
    xt: np.ndarray, speeds: np.ndarray, wt: np.ndarray, plant: tuple[Any, ...], dr: np.ndarray, head: int,
    lo: np.ndarray, hi: np.ndarray, sus: np.ndarray,
) -> tuple[int, bool]:  # fmt: skip
    """The plant's control period under ``speeds`` (B, 4), then the guards' screen: (head, any suspect)."""
    for i in range(speeds.shape[0]):
        for a in range(4):
            wt[a, i] = speeds[i, a]
    mt, lag, alpha, fifo, ck, xf, base, gust, ga, gc, gusty, n_sub, h, rk4 = plant
    head = plant_kernel.advance_rows(
        xt, mt, lag, alpha, fifo, head, wt, ck, xf, base, gust, ga, gc, gusty, dr, n_sub, h, rk4
    )
    plant_kernel.suspects(xt, lo, hi, sus)
    bad = False
    for i in range(sus.shape[0]):
        bad = bad or sus[i]
    return head, bad


def _run_pid(
    k0: int, m: int, j_in: int, j_log: int, xt: np.ndarray, std: np.ndarray, draws: np.ndarray, noisy: bool,
    n_gust: int, refs: tuple[np.ndarray, ...], ctrl: tuple[Any, ...], plant: tuple[Any, ...], head: int,
    lo: np.ndarray, hi: np.ndarray, cols: np.ndarray, log: tuple[np.ndarray, ...],
) -> tuple[int, int, bool]:  # fmt: skip
    """Steps ``k0 .. k0 + m - 1`` of a PID batch; (steps flown, the delay line's head, undone)."""
    nb = xt.shape[1]
    pos, vel, acc, yaw, rate = refs
    (divisor, pem, pos_k, zpos, freeze, pos_int_max, dt_o, lim, held, v, att_k, sw, inertia, att_int_max,
     zatt, dt, mix, xf) = ctrl  # fmt: skip
    xm, dr = np.empty((nb, 12)), np.zeros((nb, max(n_gust // 3, 1), 3))
    att, moments, speeds, wt = np.empty((nb, 3)), np.empty((nb, 3)), np.empty((nb, 4)), np.empty((4, nb))
    u1, er, sus = np.empty(nb), np.empty((nb, 3)), np.empty(nb, dtype=np.bool_)
    for s in range(m):
        k, ji = k0 + s, j_in + s
        _measure(xt, std, draws[ji], noisy, n_gust, xm, dr)
        control_kernel.pid_step(
            k, divisor, xm, pos[ji], vel[ji], acc[ji], yaw[ji], rate[ji], pem, pos_k, zpos, freeze,
            pos_int_max, dt_o, lim, held, v, att_k, sw, inertia, att_int_max, zatt, dt, mix, xf, att,
            moments, speeds,
        )  # fmt: skip
        for i in range(nb):
            u1[i], er[i, 0], er[i, 1], er[i, 2] = held[i, 0], held[i, 1], held[i, 2], held[i, 3]
        _record(j_log + s, k, cols, xt, pos[ji], vel[ji], yaw[ji], u1, moments, speeds, er, *log)
        head, bad = _advance(xt, speeds, wt, plant, dr, head, lo, hi, sus)
        if bad:
            return s + 1, head, False
    return m, head, False


def _run_lqr(
    k0: int, m: int, j_in: int, j_log: int, xt: np.ndarray, std: np.ndarray, draws: np.ndarray, noisy: bool,
    n_gust: int, refs: tuple[np.ndarray, ...], ctrl: tuple[Any, ...], plant: tuple[Any, ...], head: int,
    lo: np.ndarray, hi: np.ndarray, cols: np.ndarray, log: tuple[np.ndarray, ...],
) -> tuple[int, int, bool]:  # fmt: skip
    """Steps ``k0 .. k0 + m - 1`` of an LQR batch; (steps flown, the delay line's head, undone)."""
    nb = xt.shape[1]
    pos, vel, acc, yaw, rate = refs
    (pem, kx, ky, kz, kyaw, int_max, g, mass, hover, acting, z, freeze, integral, lag, alpha, dt, lim, mix,
     xf) = ctrl  # fmt: skip
    xm, dr = np.empty((nb, 12)), np.zeros((nb, max(n_gust // 3, 1), 3))
    att, moments, speeds, wt = np.empty((nb, 3)), np.empty((nb, 3)), np.empty((nb, 4)), np.empty((4, nb))
    v, yaw_r, er, sus = np.empty((nb, 3)), np.empty(nb), np.empty((nb, 3)), np.empty(nb, dtype=np.bool_)
    u1 = np.empty(nb)
    for s in range(m):
        k, ji = k0 + s, j_in + s
        _measure(xt, std, draws[ji], noisy, n_gust, xm, dr)
        control_kernel.lqr_step(
            xm, pos[ji], vel[ji], acc[ji], yaw[ji], rate[ji], pem, kx, ky, kz, kyaw, int_max, g, mass, hover,
            acting, z, freeze, integral, lag, alpha, dt, lim, mix, xf, v, att, moments, yaw_r, speeds,
        )  # fmt: skip
        for i in range(nb):
            u1[i], er[i, 0], er[i, 1], er[i, 2] = att[i, 0], att[i, 1], att[i, 2], yaw_r[i]
        _record(j_log + s, k, cols, xt, pos[ji], vel[ji], yaw[ji], u1, moments, speeds, er, *log)
        head, bad = _advance(xt, speeds, wt, plant, dr, head, lo, hi, sus)
        if bad:
            return s + 1, head, False
    return m, head, False


def _run_cascade(
    k0: int, m: int, j_in: int, j_log: int, xt: np.ndarray, std: np.ndarray, draws: np.ndarray, noisy: bool,
    n_gust: int, refs: tuple[np.ndarray, ...], ctrl: tuple[Any, ...], plant: tuple[Any, ...], head: int,
    lo: np.ndarray, hi: np.ndarray, cols: np.ndarray, log: tuple[np.ndarray, ...],
) -> tuple[int, int, bool]:  # fmt: skip
    """Steps ``k0 .. k0 + m - 1`` of a cascade batch; (steps flown, the delay line's head, undone).

    A step at which some row's MPC needs its QP (or expm) is undone (its state restored) and the run
    ends there: that step is flown by the step-by-step path.
    """
    nb = xt.shape[1]
    pos, vel, acc, yaw, rate = refs
    (divisor, pem, g_table, z, k_gain, freeze, outer_dt, lim, thrust, ref_att, lead, big_omega, mixer,
     mpc) = ctrl  # fmt: skip
    lead_acting, u_prev, acting = lead[5], mpc[24], mpc[25]
    saved = (z.copy(), k_gain.copy(), freeze.copy(), thrust.copy(), ref_att.copy(), lead_acting.copy(),
             big_omega.copy(), u_prev.copy(), acting.copy())  # fmt: skip
    xm, dr = np.empty((nb, 12)), np.zeros((nb, max(n_gust // 3, 1), 3))
    work = (np.empty((nb, 3)), np.empty((nb, 3)), np.empty((nb, 3)), np.empty((nb, 3)), np.empty((nb, 4)),
            np.empty(nb), np.empty(nb))  # fmt: skip
    speeds, wt, u1, yaw_r = np.empty((nb, 4)), np.empty((4, nb)), np.empty(nb), np.empty(nb)
    moments, er, sus = np.empty((nb, 3)), np.empty((nb, 3)), np.empty(nb, dtype=np.bool_)
    mt, has_motors = plant[0], plant[1]
    for s in range(m):
        k, ji = k0 + s, j_in + s
        z_s, kg_s, fr_s, th_s, ra_s, la_s, bo_s, up_s, ac_s = saved
        z_s[:], kg_s[:], fr_s[:], th_s[:], ra_s[:] = z, k_gain, freeze, thrust, ref_att
        la_s[:], bo_s[:], up_s[:], ac_s[:] = lead_acting, big_omega, u_prev, acting
        _measure(xt, std, draws[ji], noisy, n_gust, xm, dr)
        ok = control_kernel.cascade_step(
            k, divisor, xm, pos[ji], vel[ji], acc[ji], yaw[ji], rate[ji], pem, g_table, z, k_gain, freeze,
            outer_dt, lim, thrust, ref_att, lead, big_omega, mt, has_motors, mixer, mpc, work, u1, yaw_r,
            speeds,
        )  # fmt: skip
        if not ok:  # this step is the step-by-step path's: undo it
            z[:], k_gain[:], freeze[:], thrust[:], ref_att[:] = z_s, kg_s, fr_s, th_s, ra_s
            lead_acting[:], big_omega[:], u_prev[:], acting[:] = la_s, bo_s, up_s, ac_s
            return s, head, True
        for i in range(nb):
            er[i, 0], er[i, 1], er[i, 2] = ref_att[i, 0], ref_att[i, 1], yaw_r[i]
            moments[i, 0], moments[i, 1], moments[i, 2] = u_prev[i, 0], u_prev[i, 1], u_prev[i, 2]
        _record(j_log + s, k, cols, xt, pos[ji], vel[ji], yaw[ji], u1, moments, speeds, er, *log)
        head, bad = _advance(xt, speeds, wt, plant, dr, head, lo, hi, sus)
        if bad:
            return s + 1, head, False
    return m, head, False


_measure = _jit(_measure)
_record = _jit(_record)
_advance = _jit(_advance)
run_pid = _jit(_run_pid)
run_lqr = _jit(_run_lqr)
run_cascade = _jit(_run_cascade)


def fusable(batched: object, inputs: StepInputs, uniform_draws: bool, replanning: bool) -> bool:
    """Whether the batch's steps can run compiled (module docstring).

    PID, LQR or the cascade (IT-ASMC, no input delay) with compiled steps, no CBF filter, every flight's
    draws laid out alike and no replanner.
    """
    if not AVAILABLE or replanning or not uniform_draws:
        return False
    if type(batched) is BatchCascade:  # exactly: a subclass may step otherwise
        c = batched
        return c.filters is None and c.compiled and c.itasmc and not c.delay_on and c.mpc.compiled
    if type(batched) not in (BatchPID, BatchLQR):
        return False
    return batched.filters is None and batched.compiled  # type: ignore[attr-defined]


def ready(batched: Batched) -> bool:
    """Whether a run may start now (the cascade: its law started, no MPC warm start to clear)."""
    if isinstance(batched, BatchCascade):
        return bool(batched.started) and not bool(batched.mpc.warm.any())
    return True


def _cascade(c: BatchCascade) -> tuple[tuple[Any, ...], Any]:
    """The compiled step's arguments of the cascade batch ``c``."""
    mp, f = c.mpc, c.mpc._f
    nb, n, n_aug = len(c.thrust), mp.n, mp.n_aug
    lead = (c.lead_on, c.lead_alpha, c.lead_beta, c.lead_lo, c.lead_hi, c.lead_acting)
    mpc = (
        mp.motor_set, f._motors, mp.consts, mp.times, f._exact, f._trim_target, mp.lag, f.dt, f._zoh,
        SERIES_NORM_LIMIT, mp.order_limits, mp.series, mp.template, mp.a_index, n, mp.gather, mp.ref_index,
        *mp._sparse("w_sqrt"), mp.btb, *mp._sparse("check"), mp.u_prev, mp.acting, mp.alpha_flat,
        np.empty((nb, 9)), np.empty((nb, 9)), np.empty((nb, n_aug)), np.empty((nb, 3 * n)),
        np.empty((nb, n_aug)), np.empty((nb, 6)), np.empty((nb, 3 * n)), np.empty(nb),
        np.zeros(nb, dtype=np.bool_), np.empty(nb, dtype=np.bool_),
    )  # fmt: skip
    args = (
        c.outer_divisor, c.pem, c.g_table, c.z, c.k_gain, c.freeze, np.ascontiguousarray(c.outer_dt[:, 0]),
        c.limits.table, c.thrust, c.ref_att, lead, c.big_omega, (c.mix, c.mix_lo, c.mix_hi), mpc,
    )  # fmt: skip
    return args, run_cascade


def _controller(batched: Batched) -> tuple[tuple[Any, ...], Any]:
    """The compiled step's arguments of ``batched`` and its runner."""
    if isinstance(batched, BatchCascade):
        return _cascade(batched)
    mix, xf = batched.unmix.table, batched.unmix.xf
    lim = batched.limits.table
    if isinstance(batched, BatchPID):
        c = batched
        args = (
            c.outer_divisor, c.pem, c.pos_k, c.zpos, c.freeze, np.ascontiguousarray(c.pos_int_max[:, 0]),
            c.dt * c.outer_divisor, lim, c.held, c.v, c.att_k, c.sw, c.inertia, c.att_int_max, c.zatt, c.dt,
            mix, xf,
        )  # fmt: skip
        return args, run_pid
    q = batched
    lqr_args: tuple[Any, ...] = (
        q.pem, q.kx, q.ky, q.kz, q.kyaw, q.int_max, q.g, q.mass, q.hover, q.acting, q.z, q.freeze, q.integral,
        q.lag, np.ascontiguousarray(q.alpha[:, 0]), q.dt, lim, mix, xf,
    )  # fmt: skip
    return lqr_args, run_lqr


_STATE = {
    BatchPID: ("zpos", "zatt", "freeze", "held", "v"),
    BatchLQR: ("acting", "z", "freeze"),
    BatchCascade: ("z", "k_gain", "freeze", "thrust", "ref_att", "lead_acting", "big_omega"),
}


def _owned(batched: Batched) -> None:
    """Make the state arrays the compiled step writes in place C-contiguous arrays of their own."""
    for name in _STATE[type(batched)]:
        vars(batched)[name] = np.array(vars(batched)[name], dtype=vars(batched)[name].dtype, order="C")
    if isinstance(batched, BatchCascade):
        mp = batched.mpc
        mp.u_prev, mp.acting = np.array(mp.u_prev, order="C"), np.array(mp.acting, order="C")


def run(
    k: int,
    k_end: int,
    batched: Batched,
    plant: BatchPlant,
    inputs: StepInputs,
    rec: LogBuffers,
    cols: np.ndarray,
    std: np.ndarray,
    noisy: bool,
    bounds: tuple[np.ndarray, np.ndarray],
) -> tuple[int, bool]:
    """Fly steps ``k .. k_end - 1`` (``k >= 1``) in one compiled call: (steps flown, a step undone).

    ``k_end`` must lie within the current tables of ``inputs`` and the chunk of the log ``rec``. Fewer
    steps than asked (none, even) where a cascade's step needs its MPC's QP: that step is undone, not
    flown.
    """
    t0 = time.perf_counter()
    if not isinstance(batched, BatchLQR) and batched._k != k:
        raise RuntimeError(f"the batch's controller stepped {batched._k} times before step {k}")
    _owned(batched)
    inputs.step_draws(k)  # the tables of step k (filled if k starts a chunk)
    inputs.sample_ahead(k, k_end, batched.dt)  # references sampled per step: the run's steps at once
    j_in, j_log = k - inputs.k0, k - rec.k0
    m = k_end - k
    g = plant.gusts
    n_gust = plant.n_sub * 3 if g.gusty else 0
    mt = plant._mt if plant._mt is not None else np.zeros((4, len(plant)))
    fifo = plant._fifo if plant._fifo is not None else np.zeros((0, 4, len(plant)))
    gusty, ga, gc = plant._gust_rows
    plant_args = (
        mt, plant._mt is not None, plant.alpha, fifo, plant._ck, plant.c["xf"], g._base_t, g.gust, ga, gc,
        gusty, plant.n_sub, plant.h, plant.integrator == "rk4",
    )  # fmt: skip
    log = (rec.x, rec.rpos, rec.rvel, rec.ryaw, rec.u1, rec.m, rec.w, rec.er, rec.active, rec.slack, rec.n)
    refs = (inputs.pos, inputs.vel, inputs.acc, inputs.yaw, inputs.rate)
    args, runner = _controller(batched)
    std_c = np.ascontiguousarray(std, dtype=float)
    lo, hi = (np.ascontiguousarray(b, dtype=float) for b in bounds)
    done, plant._head, undone = runner(
        k, m, j_in, j_log, plant._xt, std_c, inputs.draws, noisy, n_gust, refs, args, plant_args,
        plant._head, lo, hi, np.ascontiguousarray(cols, dtype=np.int64), log,
    )  # fmt: skip
    if not done:
        return 0, undone
    inputs.used = j_in + done
    if not isinstance(batched, BatchLQR):
        batched._k += done
    share = (time.perf_counter() - t0) / (done * len(cols))
    rec.st[j_log : j_log + done, cols] = share
    return int(done), bool(undone)


__all__ = ["LogBuffers", "fusable", "ready", "run", "run_cascade", "run_lqr", "run_pid"]
