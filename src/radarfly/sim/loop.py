"""The closed loop: plant, controller and disturbances at their rates, filling the flight log.

``rf.fly`` (which prepares the mission, then calls :func:`simulate`) is :mod:`radarfly.pipeline`; the log
and the result types are :mod:`radarfly.sim.flightlog`.

One controller step every ``ctrl.dt``; between two steps the plant is integrated over ``n_sub =
round(ctrl.dt / plant_dt)`` sub-steps of ``ctrl.dt / n_sub`` (RK4 or Euler, :meth:`Quadrotor.step_lists`)
with the motor speeds held, the disturbance model advanced at every sub-step (gusts at the plant rate) and
measurement noise added to what the controller sees. The log holds the true state at the controller rate.

A flight that fails stops at once, sets ``status`` to the reason and keeps what it logged (the call returns
normally): a non-finite state, a flyaway beyond the bounds + 100 m, a tilt beyond 90 deg, a terrain collision
(with a world), a controller exception, or a plant that cannot fly (e.g. a mass its motors cannot lift).

With ``input_delay > 0`` (the plant's :class:`VehicleParams`) every commanded motor speed reaches the
motors ``round(input_delay / h)`` plant sub-steps later (``h`` the sub-step: the delay is quantised to it;
``info["input_delay_steps"]`` records the count); before t = input_delay the motors get the start's speeds.
"""

from __future__ import annotations

import math
import time
from collections import deque
from collections.abc import Callable
from typing import Any

import numpy as np

from radarfly.errors import FlightError
from radarfly.interfaces import Controller, FlownController, Reference, SafetyFilterLike
from radarfly.sim.flightlog import FlightLog, FlightResult
from radarfly.sim.metrics import compute_metrics, world_series
from radarfly.vehicle import ExternalInput, Quadrotor, QuadState, VehicleParams
from radarfly.world.flight_detection import detection_metrics

#: Margin added to the flight bounds before a flight counts as a flyaway, m.
FLYAWAY_MARGIN_M = 100.0
#: The terrain is tested in the loop every this many controller steps; the log is then cut at the exact step.
TERRAIN_CHECK_EVERY = 5
#: The progress callback is considered every this many controller steps (a bit mask: a power of two - 1) ...
PROGRESS_CHECK_MASK = 31
#: ... and called at most once per this many seconds of wall time.
PROGRESS_PERIOD_S = 0.1


class _Minimal:
    """A minimal :class:`Controller` seen as a :class:`FlownController` with the neutral diagnostics."""

    qp_infeasible_steps = 0
    safety_filter: SafetyFilterLike | None = None

    def __init__(self, inner: Controller) -> None:
        self.inner = inner
        self.name = type(inner).__name__
        self.dt = inner.dt
        self.reset = inner.reset  # bound methods: no extra call per step
        self.step = inner.step


def as_flown(ctrl: Controller) -> FlownController:
    """Return ``ctrl`` as the simulator reads it: a :class:`~radarfly.interfaces.FlownController`.

    A controller that has ``name``, ``qp_infeasible_steps`` and ``safety_filter`` is returned as it is. A
    minimal one (only ``dt``, ``reset``, ``step``: the binding contract) is wrapped with the neutral values:
    ``name`` its class name, ``qp_infeasible_steps`` 0 (no QP), ``safety_filter`` None (no CBF filter).
    Partial diagnostics count as none: a controller reports them all through the protocol or not at all.
    """
    return ctrl if isinstance(ctrl, FlownController) else _Minimal(ctrl)


def _flight_bounds(world: Any, bounds: np.ndarray | None, reference: Any, duration: float) -> np.ndarray:
    if bounds is not None:
        b = np.asarray(bounds, float)
    elif world is not None:
        b = np.asarray(world.bounds, float)
    else:
        ts = np.linspace(0.0, duration, 201)
        pts = np.array([reference.sample(float(t)).pos for t in ts])
        b = np.column_stack([pts.min(axis=0), pts.max(axis=0)])
    return b + np.array([-FLYAWAY_MARGIN_M, FLYAWAY_MARGIN_M])


def _initial_state(reference: Any, params: VehicleParams) -> QuadState:
    """The reference's own start (``initial_state``, on it and trimmed) or hovering at ``sample(0)``."""
    if hasattr(reference, "initial_state"):
        return reference.initial_state(params)  # type: ignore[no-any-return]
    r0 = reference.sample(0.0)
    return QuadState(pos=np.array(r0.pos, float), euler=np.array([0.0, 0.0, float(r0.yaw)]))


def _world_columns(lg: FlightLog, world: Any, status: str) -> tuple[FlightLog, str]:
    """Fill the world columns of a log (vectorised); with a world, cut it at the first sample underground."""
    k_done = len(lg)
    ws = world_series(world, lg.pos, lg.t)  # each step at its own time (radars that appear or move)
    if world is not None and k_done:
        below = np.flatnonzero(ws["clearance"] < 0.0)
        if below.size:  # cut at the first logged sample below the terrain
            cut = int(below[0])
            if status == "ok" or cut < k_done - 1:
                status = f"terrain collision at t = {lg.t[cut]:.2f} s"
            lg = lg.truncated(cut + 1)
            ws = {k: v[: cut + 1] for k, v in ws.items()}
    lg.detected[:] = ws["detected"]
    lg.exposure[:] = ws["exposure"]
    lg.radar_margin[:] = ws["margin"]
    lg.terrain_clearance[:] = ws["clearance"]
    return lg, status


def _fill_log(
    log: FlightLog,
    dt: float,
    xs: list[list[float]],
    r_pos: list[np.ndarray],
    r_vel: list[np.ndarray],
    r_yaw: list[float],
    c_er: list[Any],
    c_u1: list[float],
    c_m: list[np.ndarray],
    c_w: list[np.ndarray],
    c_st: list[float],
    cbf_rows: list[tuple[int, float]],
) -> None:
    """Copy the rows the loop appended (states, references, commands, step times, CBF) into the log."""
    n = len(xs)
    states = np.array(xs)
    log.t[:n] = dt * np.arange(n)
    log.pos[:n] = states[:, 0:3]
    log.vel[:n] = states[:, 3:6]
    log.euler[:n] = states[:, 6:9]
    log.omega[:n] = states[:, 9:12]
    log.ref_pos[:n] = np.array(r_pos)
    log.ref_vel[:n] = np.array(r_vel)
    log.ref_yaw[:n] = r_yaw
    log.euler_ref[:n] = np.array(c_er, dtype=float)
    log.thrust[:n] = c_u1
    log.moments[:n] = np.array(c_m)
    log.motor_speeds[:n] = np.array(c_w)
    log.step_time_s[:n] = c_st
    for k, slack in cbf_rows:
        log.cbf_active[k] = True
        log.cbf_slack[k] = slack


def simulate(
    controller: Controller,
    reference: Any,
    *,
    params: VehicleParams,
    duration: float | None = None,
    initial_state: QuadState | None = None,
    disturbance: Any = None,
    plant_dt: float = 0.005,
    integrator: str = "rk4",
    world: Any = None,
    bounds: np.ndarray | None = None,
    goal: np.ndarray | None = None,
    goal_tolerance: float = 3.0,
    controller_name: str = "",
    progress: Callable[[float, float], None] | None = None,
    replanner: Any = None,
) -> FlightResult:
    """Fly ``controller`` along ``reference`` on the plant and return the log, metrics and status.

    Parameters
    ----------
    controller
        A :class:`~radarfly.interfaces.Controller` (``dt``, ``reset()``, ``step(t, state, ref) -> Command``;
        reset before the flight), read through :func:`as_flown` (its QP failures and safety filter).
    reference
        Object with ``duration`` (s) and ``sample(t) -> Reference``.
    params
        The nominal vehicle (the plant's parameters come from ``disturbance.plant_params(params)``).
    duration
        Simulated time, s; None: ``reference.duration``.
    initial_state
        None: ``reference.initial_state(params)`` if it has one, else hovering at ``reference.sample(0)``.
    disturbance
        A :class:`~radarfly.sim.disturbance.DisturbanceModel` (wind, gusts, force, plant mismatch, noise)
        or None.
    plant_dt
        Plant integration step, s (rounded so a whole number of sub-steps fits in ``controller.dt``).
    integrator
        ``"rk4"`` or ``"euler"``.
    world
        A :class:`radarfly.World` for the radar/terrain metrics and the collision check, or None.
    bounds
        Flight volume (3, 2), m, for the flyaway check; None: the world's, else the reference's extent.
    goal, goal_tolerance
        Goal position (m; None: the reference's end) and the distance that counts as reached (m).
    controller_name
        Label stored in the result.
    progress
        Called as ``progress(t, duration)`` (simulated seconds) at most every ``PROGRESS_PERIOD_S`` of wall
        time during the flight, and once at its end; None: no calls (the loop pays one test per step).
    replanner
        A :class:`radarfly.planning.replan.Replanner` (None: the reference is flown as given). The loop
        calls its ``poll(t, state)`` at the control steps at or after its ``next_check``; a new reference it
        returns is flown from that step on (re-sampled from there), and the flight then lasts
        ``replanner.duration()`` (room for up to ``replanner.max_time`` is allocated); its events go to
        ``info["replans"]``.
    """
    ctrl = as_flown(controller)
    dt = float(ctrl.dt)
    if duration is None:
        duration = float(reference.duration)
    if not (dt > 0.0 and math.isfinite(duration) and duration > 0.0):
        raise FlightError(f"need controller dt > 0 and duration > 0, got dt={dt}, duration={duration}")
    n_steps = max(1, int(round(duration / dt)))
    n_sub = max(1, int(round(dt / plant_dt)))
    h = dt / n_sub
    # with a replanner the reference (hence the flight) may grow: room for its cap; else exactly n_steps
    n_alloc = n_steps if replanner is None else max(n_steps, int(round(replanner.max_time / dt)))
    log = FlightLog.empty(n_alloc, dt)
    # whether the flight went through a CBF safety filter (reports and comparisons state it)
    info: dict[str, Any] = {
        "ctrl_dt": dt,
        "plant_dt": h,
        "n_sub": n_sub,
        "safety_filter": ctrl.safety_filter is not None,
    }

    def result(k_done: int, status: str, wall: float) -> FlightResult:
        lg, status = _world_columns(log.truncated(k_done), world, status)
        metrics = compute_metrics(
            lg,
            hover_speed=params.hover_speed,
            wall_time_s=wall,
            qp_infeasible_steps=int(ctrl.qp_infeasible_steps),
            goal=goal,
            goal_tolerance=goal_tolerance,
            status=status,
        )
        metrics.update(detection_metrics(world, lg))  # issue 16: P(seen at least once), all and per radar
        return FlightResult(lg, metrics, status, reference, controller_name, info)

    try:
        plant_params = disturbance.plant_params(params) if disturbance is not None else params
    except ValueError as exc:
        return result(0, f"plant cannot fly: {exc}", 0.0)
    info["plant_params"] = plant_params
    quad = Quadrotor(plant_params, integrator)  # type: ignore[arg-type]
    step_plant = quad.step_lists
    if initial_state is None:
        initial_state = _initial_state(reference, params)
    lo_b, hi_b = _flight_bounds(world, bounds, reference, duration).T
    lo_b, hi_b = lo_b.tolist(), hi_b.tolist()
    terrain = world.terrain if world is not None else None
    lag = plant_params.motor_tau > 0.0
    # actual rotor speeds (lag only): the initial state's, else hovering
    motors: list[float] | None = None
    if lag:
        motors = (
            [plant_params.hover_speed] * 4
            if initial_state.motor_speeds is None
            else list(initial_state.motor_speeds)
        )
    # the transport delay: the commanded speeds wait in a FIFO of round(input_delay / h) plant sub-steps (the
    # delay quantised to the plant step), filled with the start's speeds (a hover's commands before t = 0)
    n_delay = int(round(plant_params.input_delay / h))
    fifo: deque[list[float]] | None = None
    if n_delay:
        start = initial_state.motor_speeds
        w0 = [plant_params.hover_speed] * 4 if start is None else [float(v) for v in start]
        fifo = deque([w0] * n_delay)
    info["input_delay_steps"] = n_delay
    no_input = ExternalInput()
    measure = disturbance.measure if disturbance is not None else None
    external = disturbance.external if disturbance is not None else None

    x = initial_state.as_vector().tolist()
    state = initial_state
    ctrl.reset()
    # the hot loop appends plain Python objects; the log arrays are filled once at the end
    xs: list[list[float]] = []
    r_pos: list[np.ndarray] = []
    r_vel: list[np.ndarray] = []
    r_yaw: list[float] = []
    c_u1: list[float] = []
    c_m: list[np.ndarray] = []
    c_w: list[np.ndarray] = []
    c_er: list[Any] = []
    c_st: list[float] = []
    cbf_rows: list[tuple[int, float]] = []
    nan3 = (math.nan, math.nan, math.nan)
    perf = time.perf_counter
    status = "ok"
    wall0 = perf()
    next_report = wall0 + PROGRESS_PERIOD_S
    pre = None
    if hasattr(reference, "sample_many"):  # a spline trajectory: sample every step at once (vectorised)
        pre = reference.sample_many(dt * np.arange(n_steps))
        pre_pos, pre_vel, pre_acc = pre[0], pre[1], pre[2]
        pre_yaw, pre_rate = pre[3].tolist(), pre[4].tolist()
    next_poll = math.inf if replanner is None else replanner.next_check
    for k in range(n_alloc):
        if k >= n_steps:
            break
        t = k * dt
        if k:
            state = QuadState.from_vector(np.asarray(x), None if motors is None else np.asarray(motors))
        meas = measure(state) if measure is not None else state
        if t >= next_poll:  # a replan's reference is flown from this step on
            new_ref = replanner.poll(t, meas)  # the vehicle's state: the tracking trigger
            next_poll = replanner.next_check
            if new_ref is not None:
                reference = new_ref
                n_steps = max(k + 1, min(n_alloc, int(round(replanner.duration() / dt))))
                if pre is not None:
                    part = reference.sample_many(dt * np.arange(k, n_steps))
                    pre_pos = np.concatenate([pre_pos[:k], part[0]])
                    pre_vel = np.concatenate([pre_vel[:k], part[1]])
                    pre_acc = np.concatenate([pre_acc[:k], part[2]])
                    pre_yaw = pre_yaw[:k] + part[3].tolist()
                    pre_rate = pre_rate[:k] + part[4].tolist()
        if progress is not None and not k & PROGRESS_CHECK_MASK:
            now = perf()
            if now >= next_report:
                progress(t, duration)
                next_report = now + PROGRESS_PERIOD_S
        if pre is None:
            ref: Reference = reference.sample(t)
        else:
            ref = Reference(pre_pos[k], pre_vel[k], pre_acc[k], pre_yaw[k], pre_rate[k])
        t0 = perf()
        try:
            cmd = ctrl.step(t, meas, ref)
        except Exception as exc:  # noqa: BLE001 - a failing controller ends the flight, it does not crash it
            status = f"controller error at t = {t:.2f} s: {type(exc).__name__}: {exc}"
            break
        c_st.append(perf() - t0)
        xs.append(x)
        r_pos.append(ref.pos)
        r_vel.append(ref.vel)
        r_yaw.append(ref.yaw)
        c_u1.append(cmd.thrust)
        c_m.append(cmd.moments)
        speeds = cmd.motor_speeds
        c_w.append(speeds)
        cinfo = cmd.info
        if cinfo:
            c_er.append(cinfo.get("euler_ref", nan3))
            if cinfo.get("cbf_active"):
                cbf_rows.append((k, float(cinfo.get("cbf_slack", 0.0))))
        else:
            c_er.append(nan3)
        w = speeds.tolist()
        for j in range(n_sub):  # the plant's own step (clamp, motor lag, integration), speeds held
            ext = external(t + j * h, h) if external is not None else no_input
            if fifo is None:
                x, motors = step_plant(x, w, h, ext, motors)
            else:  # the command issued n_delay sub-steps ago
                fifo.append(w)
                x, motors = step_plant(x, fifo.popleft(), h, ext, motors)
        t_next = t + dt
        total = sum(x)
        if total != total or total in (math.inf, -math.inf):
            status = f"non-finite state at t = {t_next:.2f} s"
            break
        if not (lo_b[0] <= x[0] <= hi_b[0] and lo_b[1] <= x[1] <= hi_b[1] and lo_b[2] <= x[2] <= hi_b[2]):
            status = f"flyaway: left the flight bounds + {FLYAWAY_MARGIN_M:.0f} m at t = {t_next:.2f} s"
            break
        if math.cos(x[6]) * math.cos(x[7]) <= 0.0:
            status = f"tilt beyond 90 deg at t = {t_next:.2f} s"
            break
        if terrain is not None and k % TERRAIN_CHECK_EVERY == 0 and x[2] < float(terrain.height(x[0], x[1])):
            status = f"terrain collision at t = {t_next:.2f} s"
            break
    wall = perf() - wall0
    k_done = len(xs)
    if replanner is not None:
        info["replans"] = replanner.records()
    if progress is not None:
        progress(k_done * dt, duration)
    if k_done:
        _fill_log(log, dt, xs, r_pos, r_vel, r_yaw, c_er, c_u1, c_m, c_w, c_st, cbf_rows)
    return result(k_done, status, wall)


__all__ = ["FlightLog", "FlightResult", "as_flown", "simulate"]
