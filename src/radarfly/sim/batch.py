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

import math
import time
from collections import defaultdict
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from radarfly.control.batch import BatchOutput, batched_controller, stack_references
from radarfly.errors import FlightError
from radarfly.interfaces import Controller, Reference, TrajectoryLike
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


def _plant_columns(params: Sequence[VehicleParams]) -> dict[str, np.ndarray]:
    """The per-flight constants of the plant as (B,) arrays (``_plant_constants`` of each flight)."""

    def col(values: Sequence[float]) -> np.ndarray:
        return np.array(values, dtype=float)

    return {
        "m": col([p.mass for p in params]),
        "g": col([p.g for p in params]),
        "ct": col([p.ct for p in params]),
        "ct_arm": col([p.ct * p.moment_arm for p in params]),
        "cq": col([p.cq for p in params]),
        "jtp": col([p.rotor_inertia for p in params]),
        "ixx": col([p.Ixx for p in params]),
        "iyy": col([p.Iyy for p in params]),
        "izz": col([p.Izz for p in params]),
        "xf": np.array([p.frame == "x" for p in params]),
        "lo": col([p.omega_min for p in params]),
        "hi": col([p.omega_max for p in params]),
    }


def motor_terms_batch(w: np.ndarray, c: dict[str, np.ndarray]) -> np.ndarray:
    """(U1, U2, U3, U4, Omega) (5, B) of the rotor speeds ``w`` (4, B), as the single plant's motor terms."""
    w1, w2, w3, w4 = w
    s1, s2, s3, s4 = w1 * w1, w2 * w2, w3 * w3, w4 * w4
    ct_arm, xf = c["ct_arm"], c["xf"]
    if xf.any():
        u2 = np.where(xf, ct_arm * (s1 + s2 - s3 - s4), ct_arm * (s2 - s4))
        u3 = np.where(xf, ct_arm * (s2 + s3 - s1 - s4), ct_arm * (s3 - s1))
    else:
        u2, u3 = ct_arm * (s2 - s4), ct_arm * (s3 - s1)
    return np.array(
        [c["ct"] * (s1 + s2 + s3 + s4), u2, u3, c["cq"] * (-s1 + s2 - s3 + s4), w1 - w2 + w3 - w4]
    )


def derivative_batch(x: np.ndarray, u: np.ndarray, c: dict[str, np.ndarray], ext: np.ndarray) -> np.ndarray:
    """The state derivative of B flights, (12, B): :func:`radarfly.vehicle.derivative` column by column.

    ``x`` (12, B) the states, ``u`` (5, B) the motor terms of :func:`motor_terms_batch`, ``ext`` (9, B) the
    force, wind and drag. The operations are the single plant's, in its order (equal to the last bit).
    """
    _, _, _, vx, vy, vz, phi, theta, psi, p, q, r = x
    u1, u2, u3, u4, big_omega = u
    m, g, jtp, ixx, iyy, izz = c["m"], c["g"], c["jtp"], c["ixx"], c["iyy"], c["izz"]
    fx, fy, fz, wx, wy, wz, dx, dy, dz = ext

    cf, sf = np.cos(phi), np.sin(phi)
    cth, sth = np.cos(theta), np.sin(theta)
    cp, sp = np.cos(psi), np.sin(psi)
    cp_sth, sp_sth = cp * sth, sp * sth  # (cp sth) sf: the single plant's order of the products
    r11, r12, r13 = cp * cth, cp_sth * sf - sp * cf, cp_sth * cf + sp * sf
    r21, r22, r23 = sp * cth, sp_sth * sf + cp * cf, sp_sth * cf - cp * sf
    r31, r32, r33 = -sth, cth * sf, cth * cf

    ub = r11 * vx + r21 * vy + r31 * vz
    vb = r12 * vx + r22 * vy + r32 * vz
    wb = r13 * vx + r23 * vy + r33 * vz

    fx = fx - dx * (vx - wx)
    fy = fy - dy * (vy - wy)
    fz = fz - dz * (vz - wz)
    fbx = (r11 * fx + r21 * fy + r31 * fz) / m
    fby = (r12 * fx + r22 * fy + r32 * fz) / m
    fbz = (r13 * fx + r23 * fy + r33 * fz) / m

    du = vb * r - wb * q + g * sth + fbx
    dv = wb * p - ub * r - g * cth * sf + fby
    dw = ub * q - vb * p - g * cth * cf + u1 / m + fbz
    ax_b = du + (q * wb - r * vb)
    ay_b = dv + (r * ub - p * wb)
    az_b = dw + (p * vb - q * ub)
    ax = r11 * ax_b + r12 * ay_b + r13 * az_b
    ay = r21 * ax_b + r22 * ay_b + r23 * az_b
    az = r31 * ax_b + r32 * ay_b + r33 * az_b

    tan_theta = sth / cth  # euler_rates_from_trig, written out on the rows
    yaw_part = sf * q + cf * r
    dphi, dtheta, dpsi = p + yaw_part * tan_theta, cf * q - sf * r, yaw_part / cth

    dp = ((iyy - izz) * q * r - jtp * q * big_omega + u2) / ixx
    dq = ((izz - ixx) * p * r + jtp * p * big_omega + u3) / iyy
    dr = ((ixx - iyy) * p * q + u4) / izz
    return np.array([vx, vy, vz, ax, ay, az, dphi, dtheta, dpsi, dp, dq, dr])


class _Gusts:
    """The disturbance models of the rows: the external input of each sub-step as a (B, 9) array.

    Rows without a model get zeros (:class:`~radarfly.vehicle.ExternalInput`'s defaults). The gusts of a
    row advance as :meth:`DisturbanceModel.external` does, from the row's own Generator: the ``n_sub``
    draws of a control step are taken at once (``standard_normal((n_sub, 3))`` reads the stream as
    ``n_sub`` calls of ``standard_normal(3)`` do).
    """

    def __init__(self, models: Sequence[Any], h: float) -> None:
        b = len(models)
        self.models = list(models)
        self.base = np.zeros((b, 9))  # force, wind (without the gust), drag
        self.gust = np.zeros((b, 3))
        a, c = np.zeros((b, 1)), np.zeros((b, 1))
        self.gusty: list[int] = []
        for i, mdl in enumerate(models):
            if mdl is None:
                continue
            cfg = mdl.cfg
            self.base[i] = [*cfg.force, *cfg.wind, *cfg.drag]
            self.gust[i] = mdl.gust
            if cfg.gust_std > 0.0:
                ai = math.exp(-h / cfg.gust_tau)
                a[i], c[i] = ai, cfg.gust_std * math.sqrt(1.0 - ai * ai)
                self.gusty.append(i)
        self.a, self.c = a, c
        self._base_t = np.ascontiguousarray(self.base.T)

    def keep(self, rows: np.ndarray) -> None:
        """Keep only ``rows`` (in that order)."""
        self.models = [self.models[i] for i in rows]
        self.base, self.gust, self.a, self.c = self.base[rows], self.gust[rows], self.a[rows], self.c[rows]
        self._base_t = np.ascontiguousarray(self.base.T)
        pos = {int(r): j for j, r in enumerate(rows)}
        self.gusty = [pos[i] for i in self.gusty if i in pos]

    def draws(self, n_sub: int) -> np.ndarray | None:
        """The normal draws of one control step's sub-steps, (G, n_sub, 3) for the gusty rows."""
        if not self.gusty:
            return None
        return np.stack([self.models[i].rng.standard_normal((n_sub, 3)) for i in self.gusty])

    def external(self, j: int, draws: np.ndarray | None) -> np.ndarray:
        """The (9, B) input of sub-step ``j`` (advancing the gusts with ``draws[:, j]``)."""
        if draws is None:
            return self._base_t
        g = self.gusty
        self.gust[g] = self.a[g] * self.gust[g] + self.c[g] * draws[:, j]
        ext = self._base_t.copy()
        ext[3:6] += self.gust.T
        return ext

    def sync(self) -> None:
        """Write the gusts back into the models (their state after the flights)."""
        for i in self.gusty:
            self.models[i].gust = self.gust[i].copy()


class BatchPlant:
    """The plant of B flights as arrays: ``n_sub`` sub-steps of ``h`` per control step, commands held.

    Each row is :class:`radarfly.sim.loop._Plant` of one flight: the command passes through the delay line
    (``n_delay`` sub-steps, the start's speeds before), is clamped to the motor bounds, lags (with
    ``motor_tau > 0``: exact first-order lag, mid-step speed into the integrator) and drives RK4 or Euler
    under the flight's disturbance. The flights share ``n_sub``, ``h``, the integrator, ``n_delay`` and
    whether the motors lag (``simulate_many`` groups them so); their airframes and disturbances differ.

    Parameters
    ----------
    params
        The plants' parameters, one per flight.
    integrator
        ``"rk4"`` or ``"euler"``.
    initial
        The initial states (their ``motor_speeds`` start the lag and fill the delay line; None: hover).
    n_sub, h
        Sub-steps per control step and their length, s.
    disturbances
        One :class:`~radarfly.sim.disturbance.DisturbanceModel` or None per flight.
    """

    def __init__(
        self,
        params: Sequence[VehicleParams],
        integrator: str,
        initial: Sequence[QuadState],
        n_sub: int,
        h: float,
        disturbances: Sequence[Any] | None = None,
    ) -> None:
        if integrator not in ("rk4", "euler"):
            raise ValueError(f"integrator must be 'rk4' or 'euler', got {integrator!r}")
        b = len(params)
        if len(initial) != b:
            raise ValueError(f"need one initial state per flight, got {len(initial)} for {b}")
        lags = {p.motor_tau > 0.0 for p in params}
        delays = {int(round(p.input_delay / h)) for p in params}
        if len(lags) > 1 or len(delays) > 1:
            raise ValueError("the flights of a batch must share motor lag on/off and the delay steps")
        self.integrator, self.n_sub, self.h = integrator, n_sub, h
        self.c = _plant_columns(params)
        self.lag = lags.pop()
        self.n_delay = delays.pop()
        # stored transposed, (12, B) and (4, B): each state component is one contiguous row
        self._xt = np.ascontiguousarray(
            np.array([s.as_vector() for s in initial], dtype=float).reshape(b, 12).T
        )
        starts = [
            np.full(4, p.hover_speed) if s.motor_speeds is None else np.asarray(s.motor_speeds, float)
            for p, s in zip(params, initial, strict=True)
        ]
        start = np.ascontiguousarray(np.array(starts).reshape(b, 4).T)
        self._mt: np.ndarray | None = start.copy() if self.lag else None
        self.alpha = np.array([math.exp(-h / p.motor_tau) if self.lag else 0.0 for p in params])
        self._fifo = np.repeat(start[None], self.n_delay, axis=0) if self.n_delay else None
        self._head = 0
        self.gusts = _Gusts(disturbances if disturbances is not None else [None] * b, h)

    @property
    def x(self) -> np.ndarray:
        """The true states, (B, 12) (a view)."""
        return self._xt.T

    @property
    def motors(self) -> np.ndarray | None:
        """The rotor speeds of the motor lag, (B, 4) (a view; None without lag)."""
        return None if self._mt is None else self._mt.T

    def __len__(self) -> int:
        return int(self._xt.shape[1])

    def keep(self, rows: np.ndarray) -> None:
        """Keep only the flights of ``rows`` (indices into the current rows, in order)."""
        self._xt = self._xt[:, rows]
        self.c = {k: v[rows] for k, v in self.c.items()}
        self.alpha = self.alpha[rows]
        if self._mt is not None:
            self._mt = self._mt[:, rows]
        if self._fifo is not None:
            self._fifo = self._fifo[:, :, rows]
        self.gusts.keep(rows)

    def state(self, i: int) -> QuadState:
        """The true state of row ``i``."""
        return QuadState.from_vector(self._xt[:, i], None if self._mt is None else self._mt[:, i])

    def _delayed(self, w: np.ndarray) -> np.ndarray:
        fifo = self._fifo
        if fifo is None:
            return w
        out = fifo[self._head].copy()
        fifo[self._head] = w
        self._head = (self._head + 1) % self.n_delay
        return out

    def sub_step(self, w: np.ndarray, ext: np.ndarray) -> None:
        """One sub-step of every row with commands ``w`` (B, 4) and inputs ``ext`` (B, 9)."""
        self._sub_step(np.ascontiguousarray(w.T), np.ascontiguousarray(ext.T))

    def _sub_step(self, w: np.ndarray, ext: np.ndarray) -> None:
        c, h = self.c, self.h
        lo, hi = c["lo"], c["hi"]
        cmd = np.where(w < lo, lo, np.where(w > hi, hi, w))  # NaN stays NaN, as the single plant's clamp
        if self._mt is not None:
            nxt = cmd + (self._mt - cmd) * self.alpha
            speeds = 0.5 * (self._mt + nxt)
            self._mt = nxt
        else:
            speeds = cmd
        u = motor_terms_batch(speeds, c)
        x, f = self._xt, derivative_batch
        if self.integrator == "euler":
            self._xt = x + h * f(x, u, c, ext)
            return
        h2 = 0.5 * h
        k1 = f(x, u, c, ext)
        k2 = f(x + h2 * k1, u, c, ext)
        k3 = f(x + h2 * k2, u, c, ext)
        k4 = f(x + h * k3, u, c, ext)
        self._xt = x + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)

    def advance(self, w: np.ndarray, draws: np.ndarray | None = None) -> None:
        """Hold the commands ``w`` (B, 4), rad/s, over one control period (``n_sub`` sub-steps).

        ``draws``: the gusty rows' normal draws of the step, (G, n_sub, 3), if the caller took them from
        the flights' streams (None: drawn here, one call per gusty flight).
        """
        wt = np.ascontiguousarray(w.T)
        if draws is None:
            draws = self.gusts.draws(self.n_sub)
        for j in range(self.n_sub):
            self._sub_step(self._delayed(wt), self.gusts.external(j, draws))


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
        self, spec: FlightSpec, bounds_cache: dict[tuple[int, float], np.ndarray] | None = None
    ) -> None:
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
        self.feed = _ReferenceFeed(spec.reference, dt, self.n_steps)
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
    batched = batched_controller([f.ctrl for f in flights])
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


def _references(rows: list[_Flight], k: int, t: float) -> tuple[np.ndarray, ...]:
    """The references of step ``k`` as arrays; a reference object shared by flights is sampled once."""
    shared: dict[int, Reference] = {}
    refs = []
    for f in rows:
        feed = f.feed
        assert feed is not None
        if feed.presampled:
            refs.append(feed.at(k, t))
            continue
        key = id(feed.reference)
        ref = shared.get(key)
        if ref is None:
            ref = shared[key] = feed.at(k, t)
        refs.append(ref)
    return stack_references(refs)


def _array_guards(rows: list[_Flight], x: np.ndarray, k: int, t_next: float) -> list[int]:
    """:func:`_guard` on every row at once; the rows that stop (each stopped with its reason)."""
    tot = x.sum(axis=1)
    lo = np.array([f.lo for f in rows])
    hi = np.array([f.hi for f in rows])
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

    def keep(idx: list[int] | np.ndarray) -> None:
        nonlocal rows, cols
        idx = np.asarray(idx, dtype=int)
        plant.gusts.sync()
        plant.keep(idx)
        batched.keep(idx)
        rows, cols = [rows[i] for i in idx], cols[idx]

    with np.errstate(all="ignore"):
        for k in range(max(f.n_alloc for f in flights)):
            t = k * dt
            ended = [i for i, f in enumerate(rows) if k >= f.feed.n_steps]  # type: ignore[union-attr]
            if ended:
                for i in ended:
                    rows[i].stop(rows[i].status, k)
                keep([i for i in range(len(rows)) if i not in set(ended)])
            if not rows:
                break
            x = plant.x
            xm, gust_draws = _noisy(rows, x, plant.n_sub)
            if replanning:
                for i, f in enumerate(rows):
                    if t >= f.replanning.next_poll:
                        m = QuadState.from_vector(xm[i], None if plant.motors is None else plant.motors[i])
                        f.replanning.poll(k, t, f.initial if k == 0 else m, f.feed)  # type: ignore[arg-type]
            ref = _references(rows, k, t)
            t0 = perf()
            out = batched.step_arrays(t, xm, ref)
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
            else:
                rec.add(k, cols, x, ref, out, share)
                speeds = out.speeds
            plant.advance(speeds, gust_draws)
            stopped = _array_guards(rows, plant.x, k, t + dt)
            if stopped:
                keep([i for i in range(len(rows)) if i not in set(stopped)])
                if not rows:
                    break
    plant.gusts.sync()
    rec.flush()
    wall = perf() - wall0
    for c, f in enumerate(flights):
        if not f.done:
            f.stop(f.status, int(rec.n[c]))
        f.k_done = int(rec.n[c])
        f.wall = wall / len(flights)
        f.arrays = True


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
    flights = [_Flight(s, cache) for s in specs]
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
