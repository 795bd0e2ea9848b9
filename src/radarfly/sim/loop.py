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

:func:`simulate` is a short loop over named parts: the plant between two control steps (``_Plant``: the
sub-steps, the delay line ``_DelayLine``, the motor lag), the reference at each step (``_ReferenceFeed``)
and the replanner's splice (``_Replanning``), the checks that end a flight (``_Guards``), the progress
callback (``_Progress``) and the logger (``_Recorder``).
"""

from __future__ import annotations

import math
import time
from collections import deque
from collections.abc import Callable
from typing import TYPE_CHECKING, Any

import numpy as np

from radarfly.errors import FlightError
from radarfly.interfaces import (
    Command,
    Controller,
    FlownController,
    ManySamples,
    Reference,
    SafetyFilterLike,
)
from radarfly.sim.flightlog import FlightLog, FlightResult
from radarfly.sim.metrics import compute_metrics, world_series
from radarfly.vehicle import Quadrotor, QuadState, VehicleParams
from radarfly.world.flight_detection import detection_metrics

if TYPE_CHECKING:
    from radarfly.interfaces import TrajectoryLike
    from radarfly.planning.replan import Replanner
    from radarfly.sim.disturbance import DisturbanceModel
    from radarfly.world import World

#: Margin added to the flight bounds before a flight counts as a flyaway, m.
FLYAWAY_MARGIN_M = 100.0
#: The terrain is tested in the loop every this many controller steps; the log is then cut at the exact step.
TERRAIN_CHECK_EVERY = 5
#: The progress callback is considered every this many controller steps (a bit mask: a power of two - 1) ...
PROGRESS_CHECK_MASK = 31
#: ... and called at most once per this many seconds of wall time.
PROGRESS_PERIOD_S = 0.1

_NAN3 = (math.nan, math.nan, math.nan)
#: The plant's disturbance floats (force, wind, drag) of no disturbance.
_NO_TERMS = (0.0,) * 9
#: The compiled plant draws the disturbance's normals for this many control steps at a time.
DRAW_BLOCK = 256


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


def _flight_bounds(
    world: World | None, bounds: np.ndarray | None, reference: TrajectoryLike, duration: float
) -> np.ndarray:
    if bounds is not None:
        b = np.asarray(bounds, float)
    elif world is not None:
        b = np.asarray(world.bounds, float)
    else:
        ts = np.linspace(0.0, duration, 201)
        pts = np.array([reference.sample(float(t)).pos for t in ts])
        b = np.column_stack([pts.min(axis=0), pts.max(axis=0)])
    return b + np.array([-FLYAWAY_MARGIN_M, FLYAWAY_MARGIN_M])


def _initial_state(reference: TrajectoryLike, params: VehicleParams) -> QuadState:
    """The reference's own start (``initial_state``, on it and trimmed) or hovering at ``sample(0)``."""
    if hasattr(reference, "initial_state"):
        return reference.initial_state(params)  # type: ignore[no-any-return]
    r0 = reference.sample(0.0)
    return QuadState(pos=np.array(r0.pos, float), euler=np.array([0.0, 0.0, float(r0.yaw)]))


def _world_columns(lg: FlightLog, world: World | None, status: str) -> tuple[FlightLog, str]:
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


class _Recorder:
    """The logger: the log's rows, appended as plain Python objects in the loop, copied in once at the end.

    One row per control step: the true state before the step, the reference, the command and the controller's
    step time; the command's telemetry gives the attitude reference and the CBF's activity and slack.
    """

    def __init__(self) -> None:
        self.xs: list[list[float]] = []
        self.r_pos: list[np.ndarray] = []
        self.r_vel: list[np.ndarray] = []
        self.r_yaw: list[float] = []
        self.c_u1: list[float] = []
        self.c_m: list[np.ndarray] = []
        self.c_w: list[np.ndarray] = []
        self.c_er: list[Any] = []
        self.c_st: list[float] = []
        self.cbf_rows: list[tuple[int, float]] = []

    def __len__(self) -> int:
        return len(self.xs)

    def add(self, k: int, x: list[float], ref: Reference, cmd: Command, step_time: float) -> None:
        """Append control step ``k``: state ``x`` (the plant's, before the step), ``ref``, ``cmd``."""
        self.c_st.append(step_time)
        self.xs.append(x)
        self.r_pos.append(ref.pos)
        self.r_vel.append(ref.vel)
        self.r_yaw.append(ref.yaw)
        self.c_u1.append(cmd.thrust)
        self.c_m.append(cmd.moments)
        self.c_w.append(cmd.motor_speeds)
        cinfo = cmd.info
        er = cinfo.euler_ref
        self.c_er.append(_NAN3 if er is None else er)
        if cinfo.cbf_active:
            self.cbf_rows.append((k, float(cinfo.cbf_slack)))

    def fill(self, log: FlightLog, dt: float) -> None:
        """Copy the rows into the first ``len(self)`` rows of ``log`` (time ``dt`` apart)."""
        n = len(self.xs)
        states = np.array(self.xs)
        log.t[:n] = dt * np.arange(n)
        log.pos[:n] = states[:, 0:3]
        log.vel[:n] = states[:, 3:6]
        log.euler[:n] = states[:, 6:9]
        log.omega[:n] = states[:, 9:12]
        log.ref_pos[:n] = np.array(self.r_pos)
        log.ref_vel[:n] = np.array(self.r_vel)
        log.ref_yaw[:n] = self.r_yaw
        log.euler_ref[:n] = np.array(self.c_er, dtype=float)
        log.thrust[:n] = self.c_u1
        log.moments[:n] = np.array(self.c_m)
        log.motor_speeds[:n] = np.array(self.c_w)
        log.step_time_s[:n] = self.c_st
        for k, slack in self.cbf_rows:
            log.cbf_active[k] = True
            log.cbf_slack[k] = slack


class _DelayLine:
    """The transport delay: a command reaches the motors ``n`` plant sub-steps after it was issued.

    A FIFO of ``n`` commands, filled with ``w0`` (the start's speeds: a hover's commands before t = 0).
    """

    def __init__(self, n: int, w0: list[float]) -> None:
        self._fifo: deque[list[float]] = deque([w0] * n)

    def __call__(self, w: list[float]) -> list[float]:
        """Issue ``w``; return the command issued ``n`` sub-steps ago."""
        self._fifo.append(w)
        return self._fifo.popleft()


class _Plant:
    """The plant between two control steps: ``n_sub`` sub-steps of ``h`` with the commanded speeds held.

    Each sub-step is :meth:`Quadrotor.step_floats` (clamp, motor lag, integration) under the disturbance's
    external input at its time (``DisturbanceModel.external_terms``); the commands pass through the delay
    line (``input_delay > 0``) and, with
    ``motor_tau > 0``, the actual rotor speeds are the motor lag's state (from the initial state's speeds,
    else hovering).
    """

    def __init__(
        self,
        params: VehicleParams,
        integrator: str,
        initial: QuadState,
        n_sub: int,
        h: float,
        disturbance: DisturbanceModel | None,
    ) -> None:
        self._step = Quadrotor(params, integrator).step_floats  # type: ignore[arg-type]
        self.n_sub, self.h = n_sub, h
        start = initial.motor_speeds
        self.motors: list[float] | None = None
        if params.motor_tau > 0.0:
            self.motors = [params.hover_speed] * 4 if start is None else list(start)
        # the delay quantised to the plant sub-step
        self.n_delay = int(round(params.input_delay / h))
        self._delay: _DelayLine | None = None
        if self.n_delay:
            w0 = [params.hover_speed] * 4 if start is None else [float(v) for v in start]
            self._delay = _DelayLine(self.n_delay, w0)
        self._external = disturbance.external_terms if disturbance is not None else None
        self.x: list[float] = initial.as_vector().tolist()

    def state(self) -> QuadState:
        """The true state now."""
        motors = self.motors
        return QuadState.from_vector(np.asarray(self.x), None if motors is None else np.asarray(motors))

    def advance(self, t: float, w: list[float]) -> None:
        """Hold the command ``w`` (rad/s) from ``t`` over one control period."""
        x, motors, h, step, delay, external = (
            self.x,
            self.motors,
            self.h,
            self._step,
            self._delay,
            self._external,
        )
        for j in range(self.n_sub):
            ext = external(t + j * h, h) if external is not None else _NO_TERMS
            x, motors = step(x, w if delay is None else delay(w), h, ext, motors)
        self.x, self.motors = x, motors


class _CompiledPlant:
    """:class:`_Plant` and the measurement noise as compiled calls (:mod:`radarfly.sim.plant_kernel`).

    The same operations in the same order (tested equal to the readable plant to 1e-9 on every logged
    array). The disturbance's random stream is drawn in blocks of :data:`DRAW_BLOCK` steps, each step's
    row in the readable loop's order: the 12 noise draws of its measurement, then 3 per sub-step for the
    gusts. Taken by :func:`simulate` when numba is installed, the integrator is RK4 and there is no input
    delay (:func:`compiled_plant`); the readable plant otherwise.
    """

    def __init__(
        self,
        params: VehicleParams,
        initial: QuadState,
        n_sub: int,
        h: float,
        disturbance: DisturbanceModel | None,
    ) -> None:
        from radarfly.sim import plant_kernel

        self._advance, self._measure = plant_kernel.advance, plant_kernel.measure
        self.n_delay = 0
        lag = params.motor_tau > 0.0
        start = initial.motor_speeds
        speeds = [params.hover_speed] * 4 if start is None else [float(v) for v in start]
        self._ma = np.array(speeds, dtype=float)
        self.motors: list[float] | None = speeds if lag else None
        self._xa = np.array(initial.as_vector(), dtype=float)
        self.x: list[float] = self._xa.tolist()
        self._pc = plant_kernel.plant_constants(params, h, n_sub)
        self._dist = np.zeros(plant_kernel.DIST_SIZE)
        self._disturbance = disturbance
        self._noise = np.zeros(12)
        self._rng: np.random.Generator | None = None
        n_noise = n_gust = 0
        if disturbance is not None:
            cfg = disturbance.cfg
            self._dist = plant_kernel.disturbance_floats(cfg, disturbance.gust, h)
            n_gust = 3 * n_sub if cfg.gust_std > 0.0 else 0
            if disturbance.has_noise:
                sp, sv, sa, sr = cfg.noise_pos_std, cfg.noise_vel_std, cfg.noise_att_std, cfg.noise_rate_std
                self._noise[:] = [sp] * 3 + [sv] * 3 + [sa] * 3 + [sr] * 3
                n_noise = 12
            self._rng = disturbance.rng if n_noise + n_gust else None
        self._n_noise, self._width = n_noise, n_noise + n_gust
        self._block = np.zeros((0, self._width))
        self._row = 0
        self._draws = np.zeros(max(1, n_gust))
        self._meas = np.empty(12)
        self._first: QuadState | None = initial  # the first measurement keeps the initial state's speeds

    def state(self) -> QuadState:
        """The true state now."""
        return QuadState.from_vector(self._xa, None if self.motors is None else self._ma.copy())

    def _speeds(self) -> np.ndarray | None:
        first = self._first
        if first is not None:
            self._first = None
            return first.motor_speeds
        return None if self.motors is None else self._ma.copy()

    def measure(self) -> QuadState:
        """What the controller sees now: the state with this step's noise (the step's row of draws)."""
        if self._rng is not None:
            if self._row >= self._block.shape[0]:
                self._block, self._row = self._rng.standard_normal((DRAW_BLOCK, self._width)), 0
            row = self._block[self._row]
            self._row += 1
            self._draws = row[self._n_noise :]
            if self._n_noise:
                self._measure(self._xa, self._noise, row, self._meas)
                return QuadState.from_vector(self._meas, self._speeds())
        if self._first is not None:  # as the readable loop: the initial state itself
            first, self._first = self._first, None
            return first
        return self.state()

    def advance(self, t: float, w: np.ndarray) -> None:
        """Hold the command ``w`` (rad/s) from ``t`` over one control period."""
        self._advance(self._xa, self._ma, np.asarray(w, dtype=float), self._pc, self._dist, self._draws)
        self.x = self._xa.tolist()
        if self.motors is not None:
            self.motors = self._ma.tolist()

    def finish(self) -> None:
        """Leave the disturbance model's gust where the flight left it."""
        if self._disturbance is not None:
            self._disturbance.gust = self._dist[9:12].copy()


def compiled_plant(integrator: str, params: VehicleParams, h: float) -> bool:
    """Whether :func:`simulate` takes :class:`_CompiledPlant`: numba installed, RK4, no input delay."""
    from radarfly.runtime.jit import AVAILABLE

    return AVAILABLE and integrator == "rk4" and int(round(params.input_delay / h)) == 0


class _ReferenceFeed:
    """The reference at each control step: pre-sampled at once (a spline's ``sample_many``) or sampled.

    :meth:`splice` flies a replan's reference from a step on; ``n_steps`` is the flight's length in steps.
    """

    def __init__(self, reference: TrajectoryLike, dt: float, n_steps: int) -> None:
        self.reference, self.dt, self.n_steps = reference, dt, n_steps
        self.presampled = isinstance(reference, ManySamples)
        if isinstance(reference, ManySamples):  # every step at once (vectorised)
            pre = reference.sample_many(dt * np.arange(n_steps))
            self._pos, self._vel, self._acc = pre[0], pre[1], pre[2]
            self._yaw, self._rate = pre[3].tolist(), pre[4].tolist()

    def at(self, k: int, t: float) -> Reference:
        """The reference of step ``k`` (time ``t`` = k dt)."""
        if not self.presampled:
            return self.reference.sample(t)  # type: ignore[no-any-return]
        return Reference(self._pos[k], self._vel[k], self._acc[k], self._yaw[k], self._rate[k])

    def splice(self, k: int, reference: TrajectoryLike, n_steps: int) -> None:
        """Fly ``reference`` from step ``k`` on, for ``n_steps`` steps in all."""
        self.reference, self.n_steps = reference, n_steps
        if self.presampled:
            assert isinstance(reference, ManySamples)  # a replan's reference is a spline or a splice of one
            part = reference.sample_many(self.dt * np.arange(k, n_steps))
            self._pos = np.concatenate([self._pos[:k], part[0]])
            self._vel = np.concatenate([self._vel[:k], part[1]])
            self._acc = np.concatenate([self._acc[:k], part[2]])
            self._yaw = self._yaw[:k] + part[3].tolist()
            self._rate = self._rate[:k] + part[4].tolist()


class _Replanning:
    """The replanner's splice: polled at the control steps at or after its ``next_check``."""

    def __init__(self, replanner: Replanner | None, dt: float, n_alloc: int) -> None:
        self.replanner, self.dt, self.n_alloc = replanner, dt, n_alloc
        self.next_poll = math.inf if replanner is None else replanner.next_check

    def poll(self, k: int, t: float, meas: QuadState, feed: _ReferenceFeed) -> None:
        """Ask the replanner at step ``k`` (the measured state: the tracking trigger); splice a new one."""
        replanner = self.replanner
        if replanner is None:  # never: without a replanner next_poll is infinite
            return
        new_ref = replanner.poll(t, meas)
        self.next_poll = replanner.next_check
        if new_ref is not None:
            n_steps = max(k + 1, min(self.n_alloc, int(round(replanner.duration() / self.dt))))
            feed.splice(k, new_ref, n_steps)


class _Progress:
    """The progress callback, called at most every :data:`PROGRESS_PERIOD_S` of wall time."""

    def __init__(self, callback: Callable[[float, float], None], duration: float, now: float) -> None:
        self.callback, self.duration = callback, duration
        self.next_report = now + PROGRESS_PERIOD_S

    def tick(self, t: float) -> None:
        now = time.perf_counter()
        if now >= self.next_report:
            self.callback(t, self.duration)
            self.next_report = now + PROGRESS_PERIOD_S


class _Guards:
    """The checks that end a flight after a control step: non-finite state, flyaway, tilt, terrain."""

    def __init__(self, bounds: np.ndarray, world: World | None) -> None:
        lo, hi = bounds.T
        self.lo, self.hi = lo.tolist(), hi.tolist()
        self.terrain = world.terrain if world is not None else None

    def check(self, x: list[float], k: int, t_next: float) -> str | None:
        """Why the flight stops at the state ``x`` after step ``k`` (time ``t_next``), or None."""
        total = sum(x)
        if total != total or total in (math.inf, -math.inf):
            return f"non-finite state at t = {t_next:.2f} s"
        lo, hi = self.lo, self.hi
        if not (lo[0] <= x[0] <= hi[0] and lo[1] <= x[1] <= hi[1] and lo[2] <= x[2] <= hi[2]):
            return f"flyaway: left the flight bounds + {FLYAWAY_MARGIN_M:.0f} m at t = {t_next:.2f} s"
        if math.cos(x[6]) * math.cos(x[7]) <= 0.0:
            return f"tilt beyond 90 deg at t = {t_next:.2f} s"
        terrain = self.terrain
        if terrain is not None and k % TERRAIN_CHECK_EVERY == 0 and x[2] < float(terrain.height(x[0], x[1])):
            return f"terrain collision at t = {t_next:.2f} s"
        return None


def simulate(
    controller: Controller,
    reference: TrajectoryLike,
    *,
    params: VehicleParams,
    duration: float | None = None,
    initial_state: QuadState | None = None,
    disturbance: DisturbanceModel | None = None,
    plant_dt: float = 0.005,
    integrator: str = "rk4",
    world: World | None = None,
    bounds: np.ndarray | None = None,
    goal: np.ndarray | None = None,
    goal_tolerance: float = 3.0,
    controller_name: str = "",
    progress: Callable[[float, float], None] | None = None,
    replanner: Replanner | None = None,
    compiled: bool = True,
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
    compiled
        Take the compiled plant (:class:`_CompiledPlant`) where :func:`compiled_plant` allows it; False: the
        readable plant, its specification (``info["compiled_plant"]`` says which ran).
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

    def result(k_done: int, status: str, wall: float, flown: TrajectoryLike) -> FlightResult:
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
        metrics.update(detection_metrics(world, lg))  # P(seen at least once), all and per radar
        return FlightResult(lg, metrics, status, flown, controller_name, info)

    try:
        plant_params = disturbance.plant_params(params) if disturbance is not None else params
    except ValueError as exc:
        return result(0, f"plant cannot fly: {exc}", 0.0, reference)
    info["plant_params"] = plant_params
    if initial_state is None:
        initial_state = _initial_state(reference, params)
    compiled = compiled and compiled_plant(integrator, plant_params, h)
    plant: _Plant | _CompiledPlant = (
        _CompiledPlant(plant_params, initial_state, n_sub, h, disturbance)
        if compiled
        else _Plant(plant_params, integrator, initial_state, n_sub, h, disturbance)
    )
    info["input_delay_steps"] = plant.n_delay
    info["compiled_plant"] = compiled
    guards = _Guards(_flight_bounds(world, bounds, reference, duration), world)
    measure = disturbance.measure if disturbance is not None else None
    measure_vector = disturbance.measure_vector if disturbance is not None else None  # the same, on floats
    ctrl.reset()
    feed = _ReferenceFeed(reference, dt, n_steps)
    replanning = _Replanning(replanner, dt, n_alloc)
    rec = _Recorder()
    perf = time.perf_counter
    status = "ok"
    wall0 = perf()
    ticker = None if progress is None else _Progress(progress, duration, wall0)
    state = initial_state
    for k in range(n_alloc):
        if k >= feed.n_steps:
            break
        t = k * dt
        if compiled:
            meas = plant.measure()  # type: ignore[union-attr]
        elif not k:
            meas = measure(state) if measure is not None else state
        elif measure_vector is not None:  # measure(plant.state()) without the intermediate state
            meas = measure_vector(plant.x, plant.motors)
        else:
            meas = plant.state()
        if t >= replanning.next_poll:  # a replan's reference is flown from this step on
            replanning.poll(k, t, meas, feed)
        if ticker is not None and not k & PROGRESS_CHECK_MASK:
            ticker.tick(t)
        ref = feed.at(k, t)
        t0 = perf()
        try:
            cmd = ctrl.step(t, meas, ref)
        except Exception as exc:  # noqa: BLE001 - a failing controller ends the flight, it does not crash it
            status = f"controller error at t = {t:.2f} s: {type(exc).__name__}: {exc}"
            break
        rec.add(k, plant.x, ref, cmd, perf() - t0)
        plant.advance(t, cmd.motor_speeds if compiled else cmd.motor_speeds.tolist())  # type: ignore[arg-type]
        stop = guards.check(plant.x, k, t + dt)
        if stop is not None:
            status = stop
            break
    wall = perf() - wall0
    if compiled:
        plant.finish()  # type: ignore[union-attr]
    k_done = len(rec)
    if replanner is not None:
        info["replans"] = replanner.records()
    if progress is not None:
        progress(k_done * dt, duration)
    if k_done:
        rec.fill(log, dt)
    return result(k_done, status, wall, feed.reference)


__all__ = ["FlightLog", "FlightResult", "as_flown", "simulate"]
