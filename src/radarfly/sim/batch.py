"""Many flights in lockstep: the batched plant and the lockstep loop behind ``rf.fly_many``.

The single-flight loop (:func:`radarfly.sim.simulate`) is the specification; this module flies the same
flights together, one control step of every flight after another, with the plant stepped as arrays.

* :class:`BatchPlant`: the quadrotor of B flights as arrays of shape (B, ...): the RK4 (or Euler)
  sub-steps of :meth:`radarfly.vehicle.Quadrotor.step_lists`, the motor lag and the input delay line, with
  the same floating-point operations in the same order, so each row equals the single plant's state. The
  gusts of each flight are drawn from its own Generator in the order the single flight draws them (its
  measurement noise of a control step, then the gusts of that step's sub-steps).
* :func:`simulate_many`: the lockstep loop. Flights that share the control period, the sub-steps, the
  integrator, the delay-line length and whether the motors lag fly in one group; each group in batches of
  ``batch`` flights. A flight stops alone (its end, a guard, a controller exception) and drops out of the
  arrays; the others fly on. When every controller of a batch has a batched form
  (:func:`radarfly.control.batch.batched_controller`: PID and LQR without an input delay) the control step
  is one array step; otherwise each flight's own controller object steps inside the lockstep (the
  cascade: its array form is not built).

Each flight's log, metrics and status equal :func:`~radarfly.sim.simulate`'s to 1e-9 (in practice
bit-for-bit), except the wall-time figures: a batched control step's ``step_time_s`` is the batch's step
time divided by the flights in it.
"""

from __future__ import annotations

import copy
import math
import time
from collections import defaultdict
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from radarfly.control.batch import BatchOutput, batched_controller
from radarfly.control.batch_cascade import batched_cascade
from radarfly.errors import FlightError
from radarfly.interfaces import Controller, TrajectoryLike
from radarfly.sim import batch_fused, batch_kernel
from radarfly.sim.batch_inputs import StepInputs
from radarfly.sim.batch_plant import BatchPlant, derivative_batch, motor_terms_batch
from radarfly.sim.flightlog import FlightLog, FlightResult
from radarfly.sim.loop import (
    FLYAWAY_MARGIN_M,
    TERRAIN_CHECK_EVERY,
    _flight_bounds,
    _initial_state,
    _Recorder,
    _ReferenceFeed,
    _Replanning,
    _world_columns,
    as_flown,
)
from radarfly.sim.metrics import compute_metrics
from radarfly.vehicle import QuadState, VehicleParams
from radarfly.world.flight_detection import detection_metrics

if TYPE_CHECKING:
    from radarfly.world import World

#: Default number of flights stepped together.
DEFAULT_BATCH = 64
#: Rows of a batched control step buffered before they are copied into each flight's log.
_CHUNK = 256


@dataclass
class FlightSpec:
    """One flight of :func:`simulate_many`: the keywords of :func:`radarfly.sim.simulate`."""

    controller: Controller
    reference: TrajectoryLike
    params: VehicleParams
    duration: float | None = None
    initial_state: QuadState | None = None
    disturbance: Any = None
    plant_dt: float = 0.005
    integrator: str = "rk4"
    world: World | None = None
    bounds: np.ndarray | None = None
    goal: np.ndarray | None = None
    goal_tolerance: float = 3.0
    controller_name: str = ""
    replanner: Any = None

    def simulate_keywords(self) -> dict[str, Any]:
        """The keywords of :func:`radarfly.sim.simulate` in this spec (all but controller and reference)."""
        out = dict(vars(self))
        del out["controller"], out["reference"]
        return out


class _Flight:
    """One flight of the lockstep: what :func:`radarfly.sim.simulate` sets up before its loop."""

    def __init__(
        self,
        spec: FlightSpec,
        bounds_cache: dict[tuple[int, float], np.ndarray] | None = None,
        feeds: dict[tuple[int, float, int], _ReferenceFeed] | None = None,
    ) -> None:
        self._feeds = feeds
        self.spec = spec
        ctrl = self.ctrl = as_flown(spec.controller)
        dt = self.dt = float(ctrl.dt)
        duration = float(spec.reference.duration) if spec.duration is None else float(spec.duration)
        if not (dt > 0.0 and math.isfinite(duration) and duration > 0.0):
            raise FlightError(f"need controller dt > 0 and duration > 0, got dt={dt}, duration={duration}")
        self.duration = duration
        self.n_steps = max(1, int(round(duration / dt)))
        self.n_sub = max(1, int(round(dt / spec.plant_dt)))
        self.h = dt / self.n_sub
        rp = spec.replanner
        self.n_alloc = self.n_steps if rp is None else max(self.n_steps, int(round(rp.max_time / dt)))
        self.log = FlightLog.empty(self.n_alloc, dt)
        self.info: dict[str, Any] = {
            "ctrl_dt": dt,
            "plant_dt": self.h,
            "n_sub": self.n_sub,
            "safety_filter": ctrl.safety_filter is not None,
        }
        self.status = "ok"
        self.done = False
        self.arrays = False  # the log was filled by an array step (_ArrayLog), not by the recorder
        self.noise: np.ndarray | None = None  # the (12,) noise standard deviations (None: no noise)
        self.n_draws = 0
        self.k_done = 0
        self.wall = 0.0
        self.feed: _ReferenceFeed | None = None
        self.flown = spec.reference
        dist = spec.disturbance
        try:
            self.plant_params = dist.plant_params(spec.params) if dist is not None else spec.params
        except ValueError as exc:
            self.status, self.done = f"plant cannot fly: {exc}", True
            return
        self.info["plant_params"] = self.plant_params
        self.initial = (
            spec.initial_state
            if spec.initial_state is not None
            else _initial_state(spec.reference, spec.params)
        )
        self.info["input_delay_steps"] = int(round(self.plant_params.input_delay / self.h))
        if spec.world is None and spec.bounds is None and bounds_cache is not None:
            # the reference's extent: one sampling per reference object (flights often share one)
            key = (id(spec.reference), duration)
            if key not in bounds_cache:
                bounds_cache[key] = _flight_bounds(None, None, spec.reference, duration)
            bounds = bounds_cache[key]
        else:
            bounds = _flight_bounds(spec.world, spec.bounds, spec.reference, duration)
        self.lo, self.hi = bounds[:, 0], bounds[:, 1]
        self.terrain = spec.world.terrain if spec.world is not None else None
        self.measure = dist.measure if dist is not None else None
        if dist is not None and dist.has_noise:
            c = dist.cfg
            stds = (c.noise_pos_std, c.noise_vel_std, c.noise_att_std, c.noise_rate_std)
            self.noise = np.repeat(np.array(stds, dtype=float), 3)
        gusty = dist is not None and dist.cfg.gust_std > 0.0
        # normal draws per control step: the noise, then the sub-steps' gusts
        self.n_draws = (12 if self.noise is not None else 0) + (3 * self.n_sub if gusty else 0)
        ctrl.reset()
        self.feed = _feed(spec.reference, dt, self.n_steps, self._feeds)
        self.replanning = _Replanning(rp, dt, self.n_alloc)
        self.rec = _Recorder()

    def key(self) -> tuple[Any, ...]:
        """The lockstep group: flights that can share a :class:`BatchPlant`."""
        p = self.plant_params
        return (
            self.dt,
            self.n_sub,
            self.h,
            self.spec.integrator,
            self.info["input_delay_steps"],
            p.motor_tau > 0,
        )

    def stop(self, status: str, k_done: int) -> None:
        self.status, self.done, self.k_done = status, True, k_done

    def result(self) -> FlightResult:
        """The flight's :class:`FlightResult`, as :func:`radarfly.sim.simulate` builds it."""
        spec = self.spec
        if self.spec.replanner is not None and self.feed is not None:
            self.info["replans"] = spec.replanner.records()
        if self.feed is not None and len(self.rec) and not self.arrays:
            self.rec.fill(self.log, self.dt)
        lg, status = _world_columns(self.log.truncated(self.k_done), spec.world, self.status)
        metrics = compute_metrics(
            lg,
            hover_speed=spec.params.hover_speed,
            wall_time_s=self.wall,
            qp_infeasible_steps=int(self.ctrl.qp_infeasible_steps),
            goal=spec.goal,
            goal_tolerance=spec.goal_tolerance,
            status=status,
        )
        metrics.update(detection_metrics(spec.world, lg))
        flown = self.feed.reference if self.feed is not None else self.flown
        return FlightResult(lg, metrics, status, flown, spec.controller_name, self.info)


def _feed(
    reference: TrajectoryLike,
    dt: float,
    n_steps: int,
    cache: dict[tuple[int, float, int], _ReferenceFeed] | None,
) -> _ReferenceFeed:
    """The flight's reference feed; flights of one reference object share its pre-sampled arrays.

    A shallow copy per flight: a replan's splice gives that flight's feed new arrays, never changes them.
    """
    if cache is None:
        return _ReferenceFeed(reference, dt, n_steps)
    key = (id(reference), dt, n_steps)
    if key not in cache:
        cache[key] = _ReferenceFeed(reference, dt, n_steps)
    return copy.copy(cache[key])


def _guard(f: _Flight, x: np.ndarray, k: int, t_next: float) -> str | None:
    """:class:`radarfly.sim.loop._Guards` on row ``x`` (the same tests, the same messages)."""
    xs = x.tolist()
    total = sum(xs)
    if total != total or total in (math.inf, -math.inf):
        return f"non-finite state at t = {t_next:.2f} s"
    lo, hi = f.lo, f.hi
    if not (lo[0] <= xs[0] <= hi[0] and lo[1] <= xs[1] <= hi[1] and lo[2] <= xs[2] <= hi[2]):
        return f"flyaway: left the flight bounds + {FLYAWAY_MARGIN_M:.0f} m at t = {t_next:.2f} s"
    if math.cos(xs[6]) * math.cos(xs[7]) <= 0.0:
        return f"tilt beyond 90 deg at t = {t_next:.2f} s"
    terrain = f.terrain
    if terrain is not None and k % TERRAIN_CHECK_EVERY == 0 and xs[2] < float(terrain.height(xs[0], xs[1])):
        return f"terrain collision at t = {t_next:.2f} s"
    return None


def _fly_batch(flights: list[_Flight]) -> None:
    """Fly ``flights`` (one lockstep group) together; each ends with its status, rows and wall time."""
    ctrls = [f.ctrl for f in flights]
    batched = batched_controller(ctrls)
    if batched is None:
        batched = batched_cascade(ctrls)
    if batched is not None:
        _fly_arrays(flights, batched)
        return
    f0 = flights[0]
    dt = f0.dt
    plant = _batch_plant(flights)
    rows = list(flights)
    perf = time.perf_counter
    wall0 = perf()
    n_max = max(f.n_alloc for f in flights)
    with np.errstate(all="ignore"):  # a failing flight may go non-finite: its guard stops it alone
        for k in range(n_max):
            t = k * dt
            ended = [i for i, f in enumerate(rows) if k >= f.feed.n_steps]  # type: ignore[union-attr]
            for i in ended:
                rows[i].stop(rows[i].status, k)
            if ended:
                keep = np.array([i for i in range(len(rows)) if i not in set(ended)], dtype=int)
                rows, plant = _keep(rows, plant, keep)
            if not rows:
                break
            w, failed = _object_step(rows, plant, k, t)
            if failed:
                keep = np.array([i for i in range(len(rows)) if i not in failed], dtype=int)
                w = w[keep]
                rows, plant = _keep(rows, plant, keep)
                if not rows:
                    break
            plant.advance(w)
            t_next = t + dt
            x = plant.x
            stopped = []
            for i, f in enumerate(rows):
                why = _guard(f, x[i], k, t_next)
                if why is not None:
                    f.stop(why, k + 1)
                    stopped.append(i)
            if stopped:
                keep = np.array([i for i in range(len(rows)) if i not in set(stopped)], dtype=int)
                rows, plant = _keep(rows, plant, keep)
                if not rows:
                    break
    plant.gusts.sync()
    wall = perf() - wall0
    for f in flights:
        if not f.done:
            f.stop(f.status, len(f.rec))
        f.wall = wall / len(flights)
        f.k_done = len(f.rec)


def _keep(rows: list[_Flight], plant: BatchPlant, keep: np.ndarray) -> tuple[list[_Flight], BatchPlant]:
    plant.gusts.sync()
    plant.keep(keep)
    return [rows[i] for i in keep], plant


def _measured(rows: list[_Flight], plant: BatchPlant, k: int) -> list[QuadState]:
    """Each row's true state (the initial state itself at step 0) through its measurement noise."""
    out = []
    for i, f in enumerate(rows):
        state = f.initial if k == 0 else plant.state(i)
        out.append(f.measure(state) if f.measure is not None else state)
    return out


def _object_step(rows: list[_Flight], plant: BatchPlant, k: int, t: float) -> tuple[np.ndarray, set[int]]:
    """Each flight's own controller object steps (the specification's step, inside the lockstep)."""
    perf = time.perf_counter
    w = np.empty((len(rows), 4))
    failed: set[int] = set()
    meas = _measured(rows, plant, k)
    x = plant.x
    for i, f in enumerate(rows):
        feed = f.feed
        assert feed is not None
        m = meas[i]
        if t >= f.replanning.next_poll:
            f.replanning.poll(k, t, m, feed)
        ref = feed.at(k, t)
        t0 = perf()
        try:
            cmd = f.ctrl.step(t, m, ref)
        except Exception as exc:  # noqa: BLE001 - a failing controller ends its flight only
            f.stop(f"controller error at t = {t:.2f} s: {type(exc).__name__}: {exc}", k)
            failed.add(i)
            continue
        f.rec.add(k, x[i].tolist(), ref, cmd, perf() - t0)
        w[i] = cmd.motor_speeds
    return w, failed


class _ArrayLog:
    """The rows of the array steps of a batch, buffered for ``_CHUNK`` steps, then copied into the logs.

    Column ``c`` of every buffer is flight ``c`` of the batch (fixed while flights drop out); a flight's
    rows are the steps it flew, from 0 on.
    """

    def __init__(self, flights: Sequence[_Flight]) -> None:
        c, g = _CHUNK, len(flights)
        self.flights = list(flights)
        self.k0 = 0
        self.x = np.zeros((c, g, 12))
        self.rpos, self.rvel, self.er = np.zeros((c, g, 3)), np.zeros((c, g, 3)), np.zeros((c, g, 3))
        self.ryaw, self.u1, self.slack, self.st = (
            np.zeros((c, g)),
            np.zeros((c, g)),
            np.zeros((c, g)),
            np.zeros((c, g)),
        )
        self.m, self.w = np.zeros((c, g, 3)), np.zeros((c, g, 4))
        self.active = np.zeros((c, g), dtype=bool)
        self.n = np.zeros(g, dtype=int)  # rows recorded per flight

    def add(
        self, k: int, cols: np.ndarray, x: np.ndarray, ref: Sequence[np.ndarray], out: Any, share: float
    ) -> None:
        """Record step ``k`` of the flights ``cols``: true states ``x``, references, the array output."""
        j = k - self.k0
        if len(cols) == self.x.shape[1]:  # every flight of the batch: a slice, not a gather
            cols = slice(None)  # type: ignore[assignment]
        self.x[j, cols] = x
        self.rpos[j, cols], self.rvel[j, cols], self.ryaw[j, cols] = ref[0], ref[1], ref[3]
        self.u1[j, cols], self.m[j, cols], self.w[j, cols] = out.u1, out.moments, out.speeds
        self.er[j, cols] = out.euler_ref
        active = out.cbf[:, 0] != 0.0
        self.active[j, cols] = active
        self.slack[j, cols] = np.where(active, out.cbf[:, 1], 0.0)
        self.st[j, cols] = share
        self.n[cols] = k + 1
        if j == _CHUNK - 1:
            self.flush()

    def flush(self) -> None:
        """Copy the buffered rows into each flight's log; the next chunk starts."""
        k0 = self.k0
        for c, f in enumerate(self.flights):
            n = min(int(self.n[c]), k0 + _CHUNK) - k0
            if n <= 0:
                continue
            lg, sl = f.log, slice(k0, k0 + n)
            x = self.x[:n, c]
            lg.t[sl] = f.dt * np.arange(k0, k0 + n)
            lg.pos[sl], lg.vel[sl], lg.euler[sl], lg.omega[sl] = x[:, 0:3], x[:, 3:6], x[:, 6:9], x[:, 9:12]
            lg.ref_pos[sl], lg.ref_vel[sl], lg.ref_yaw[sl] = (
                self.rpos[:n, c],
                self.rvel[:n, c],
                self.ryaw[:n, c],
            )
            lg.euler_ref[sl], lg.thrust[sl] = self.er[:n, c], self.u1[:n, c]
            lg.moments[sl], lg.motor_speeds[sl] = self.m[:n, c], self.w[:n, c]
            lg.step_time_s[sl], lg.cbf_active[sl], lg.cbf_slack[sl] = (
                self.st[:n, c],
                self.active[:n, c],
                self.slack[:n, c],
            )
        self.k0 += _CHUNK


def _noisy(rows: list[_Flight], x: np.ndarray, n_sub: int) -> tuple[np.ndarray, np.ndarray | None]:
    """What the controllers see (``x`` plus each flight's noise) and the gust draws of the step.

    One call per flight and control step on its own Generator: its 12 noise draws, then its ``n_sub``
    gusts' 3 draws each, the order in which the single flight reads its stream (the measurement, then the
    sub-steps). A Generator's ``standard_normal(n)`` reads the stream as ``n`` single draws do.
    """
    noisy, noise, gusts = [], [], []
    for i, f in enumerate(rows):
        n = f.n_draws
        if not n:
            continue
        z = f.spec.disturbance.rng.standard_normal(n)
        if f.noise is not None:
            noisy.append(i)
            noise.append(z[:12])
            if n > 12:
                gusts.append(z[12:])
        else:
            gusts.append(z)
    gust_draws = np.array(gusts).reshape(len(gusts), n_sub, 3) if gusts else None
    if not noisy:
        return x, gust_draws
    xm = x.copy()
    std = np.array([rows[i].noise for i in noisy])
    xm[noisy] = x[noisy] + std * np.array(noise)
    return xm, gust_draws


def _array_guards(
    rows: list[_Flight], x: np.ndarray, k: int, t_next: float, bounds: tuple[np.ndarray, np.ndarray]
) -> list[int]:
    """:func:`_guard` on every row at once (``bounds``: the rows' lo, hi); the rows that stop."""
    lo, hi = bounds
    if batch_kernel.AVAILABLE:  # the same tests in one compiled pass over the rows
        suspect = np.empty(len(x), dtype=np.bool_)
        batch_kernel.suspects(np.ascontiguousarray(x.T), lo, hi, suspect)
    else:
        tot = x.sum(axis=1)
        inside = ((lo <= x[:, 0:3]) & (x[:, 0:3] <= hi)).all(axis=1)
        upright = np.cos(x[:, 6]) * np.cos(x[:, 7]) > 0.0
        suspect = ~np.isfinite(tot) | ~inside | ~upright
    if k % TERRAIN_CHECK_EVERY == 0:
        for i, f in enumerate(rows):
            if f.terrain is not None and x[i, 2] < float(f.terrain.height(x[i, 0], x[i, 1])):
                suspect[i] = True
    stopped = []
    for i in np.flatnonzero(suspect).tolist():
        why = _guard(rows[i], x[i], k, t_next)  # the single loop's messages, in its order
        if why is not None:
            rows[i].stop(why, k + 1)
            stopped.append(i)
    return stopped


def _batch_plant(flights: list[_Flight]) -> BatchPlant:
    """The array plant of one batch (its flights share integrator, sub-steps and sub-step length)."""
    f0 = flights[0]
    return BatchPlant(
        [f.plant_params for f in flights],
        f0.spec.integrator,
        [f.initial for f in flights],
        f0.n_sub,
        f0.h,
        [f.spec.disturbance for f in flights],
    )


def _fly_arrays(flights: list[_Flight], batched: Any) -> None:
    """Fly one batch with an array controller: every step of every flight as array operations."""
    f0 = flights[0]
    dt = f0.dt
    plant = _batch_plant(flights)
    rows = list(flights)
    cols = np.arange(len(rows))
    rec = _ArrayLog(flights)
    perf = time.perf_counter
    wall0 = perf()
    replanning = any(f.spec.replanner is not None for f in flights)
    layouts = {(f.n_draws, f.noise is not None) for f in flights}
    n_draws = f0.n_draws if len(layouts) == 1 else 0  # the drawn tables, or one draw per flight and step
    inputs = StepInputs(
        [f.feed for f in flights],  # type: ignore[misc]
        [f.spec.disturbance.rng if f.n_draws else None for f in flights],
        n_draws,
    )
    bounds = np.array([f.lo for f in flights], dtype=float), np.array([f.hi for f in flights], dtype=float)
    std = np.array([f.noise if f.noise is not None else np.zeros(12) for f in flights])
    noisy = f0.noise is not None
    next_end = min(f.feed.n_steps for f in flights)  # type: ignore[union-attr]

    def keep(idx: list[int] | np.ndarray) -> None:
        nonlocal rows, cols, bounds, std
        idx = np.asarray(idx, dtype=int)
        plant.gusts.sync()
        plant.keep(idx)
        batched.keep(idx)
        inputs.keep(idx)
        rows, cols = [rows[i] for i in idx], cols[idx]
        bounds, std = (bounds[0][idx], bounds[1][idx]), std[idx]

    n_max = max(f.n_alloc for f in flights)
    fused = batch_fused.fusable(batched, inputs, len(layouts) == 1, replanning)
    terrain = any(f.terrain is not None for f in flights)
    fuse_at, backoff = 1, 1  # the first step a compiled run may start at; its back-off after a QP step
    k = -1
    with np.errstate(all="ignore"):
        while k + 1 < n_max:
            k += 1
            t = k * dt
            if k >= next_end:  # some flight's reference ends at this step
                ended = [i for i, f in enumerate(rows) if k >= f.feed.n_steps]  # type: ignore[union-attr]
                for i in ended:
                    rows[i].stop(rows[i].status, k)
                keep([i for i in range(len(rows)) if i not in set(ended)])
                next_end = min((f.feed.n_steps for f in rows), default=0)  # type: ignore[union-attr]
            if not rows:
                break
            if fused and k >= fuse_at and batch_fused.ready(batched):  # steps k .. k_end - 1 compiled
                k_end = min(n_max, next_end, inputs.table_end(k), rec.k0 + _CHUNK)
                if terrain:  # the terrain's guard runs here, in Python, every TERRAIN_CHECK_EVERY steps
                    k_end = min(k_end, k + (-k) % TERRAIN_CHECK_EVERY + 1)
                done, undone = batch_fused.run(
                    k, k_end, batched, plant, inputs, rec, cols, std, noisy, bounds
                )
                if undone:  # a step that needs a QP: the step-by-step path for a while
                    backoff = 1 if done > backoff else min(2 * backoff, 64)
                    fuse_at = k + done + backoff
                if done:
                    k += done - 1
                    if k - rec.k0 == _CHUNK - 1:
                        rec.flush()
                    stopped = _array_guards(rows, plant.x, k, k * dt + dt, bounds)
                    if stopped:
                        keep([i for i in range(len(rows)) if i not in set(stopped)])
                        if not rows:
                            break
                    continue
            x = plant.x
            if n_draws:
                z = inputs.step_draws(k)
                xm = x + std * z[:, :12] if noisy else x
                rest = z[:, 12:] if noisy else z
                gust_draws = rest.reshape(len(rows), plant.n_sub, 3) if rest.shape[1] else None
            else:
                xm, gust_draws = _noisy(rows, x, plant.n_sub)
            if replanning:
                for i, f in enumerate(rows):
                    if t >= f.replanning.next_poll:
                        m = QuadState.from_vector(xm[i], None if plant.motors is None else plant.motors[i])
                        f.replanning.poll(k, t, f.initial if k == 0 else m, f.feed)  # type: ignore[arg-type]
                        inputs.refresh(i, k)
                next_end = min(f.feed.n_steps for f in rows)  # type: ignore[union-attr]
            ref = inputs.references(k, t)
            motors = plant.motors if k else _initial_motors(rows)
            t0 = perf()
            out = batched.step_arrays(t, xm, ref, motors)
            share = (perf() - t0) / len(rows)
            if out.errors:
                for i, err in out.errors.items():
                    rows[i].stop(f"controller error at t = {t:.2f} s: {type(err).__name__}: {err}", k)
                ok = np.array([i not in out.errors for i in range(len(rows))])
                rec.add(k, cols[ok], x[ok], [r[ok] for r in ref], _rows_of(out, ok), share)
                keep(np.flatnonzero(ok))
                if not rows:
                    break
                speeds = out.speeds[ok]
                if gust_draws is not None:
                    gust_draws = gust_draws[ok]
            else:
                rec.add(k, cols, x, ref, out, share)
                speeds = out.speeds
            plant.advance(speeds, gust_draws)
            stopped = _array_guards(rows, plant.x, k, t + dt, bounds)
            if stopped:
                keep([i for i in range(len(rows)) if i not in set(stopped)])
                if not rows:
                    break
    plant.gusts.sync()
    inputs.close()
    batched.finish()
    rec.flush()
    wall = perf() - wall0
    for c, f in enumerate(flights):
        if not f.done:
            f.stop(f.status, int(rec.n[c]))
        f.k_done = int(rec.n[c])
        f.wall = wall / len(flights)
        f.arrays = True


def _initial_motors(rows: list[_Flight]) -> np.ndarray:
    """The rotor speeds the initial states carry, (B, 4) (NaN rows: none)."""
    nan = np.full(4, np.nan)
    return np.array([nan if f.initial.motor_speeds is None else f.initial.motor_speeds for f in rows])


def _rows_of(out: BatchOutput, ok: np.ndarray) -> BatchOutput:
    """The rows ``ok`` of an array controller's output."""
    return BatchOutput(out.u1[ok], out.moments[ok], out.speeds[ok], out.euler_ref[ok], out.cbf[ok], {})


def simulate_many(specs: Sequence[FlightSpec], *, batch: int = DEFAULT_BATCH) -> list[FlightResult]:
    """Fly ``specs`` in lockstep (batches of ``batch``); the results in input order.

    Each result equals ``simulate(**spec)`` to 1e-9 on every logged array, with the same status and
    metrics other than the wall-time ones (module doc).
    """
    if not (isinstance(batch, int) and batch >= 1):
        raise ValueError(f"batch must be an integer >= 1, got {batch!r}")
    cache: dict[tuple[int, float], np.ndarray] = {}
    feeds: dict[tuple[int, float, int], _ReferenceFeed] = {}
    flights = [_Flight(s, cache, feeds) for s in specs]
    groups: dict[tuple[Any, ...], list[_Flight]] = defaultdict(list)
    for f in flights:
        if not f.done:
            groups[f.key()].append(f)
    for members in groups.values():
        for j in range(0, len(members), batch):
            _fly_batch(members[j : j + batch])
    return [f.result() for f in flights]


__all__ = [
    "DEFAULT_BATCH",
    "BatchPlant",
    "FlightSpec",
    "derivative_batch",
    "motor_terms_batch",
    "simulate_many",
]
