"""The closed loop: plant, controller and disturbances at their rates; the flight log; ``rf.fly``.

One controller step every ``ctrl.dt``; between two steps the plant is integrated over ``n_sub =
round(ctrl.dt / plant_dt)`` sub-steps of ``ctrl.dt / n_sub`` (RK4 or Euler, :meth:`Quadrotor.step_vector`)
with the motor speeds held, the disturbance model advanced at every sub-step (gusts at the plant rate) and
measurement noise added to what the controller sees. The log holds the true state at the controller rate.

A flight that fails stops at once, sets ``status`` to the reason and keeps what it logged (the call returns
normally): a non-finite state, a flyaway beyond the bounds + 100 m, a tilt beyond 90 deg, a terrain collision
(with a world), a controller exception, or a plant that cannot fly (e.g. a mass its motors cannot lift).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from radarfly.interfaces import Controller, Reference
from radarfly.errors import FlightError, ScenarioError
from radarfly.metrics import compute_metrics, world_series
from radarfly.vehicle import ExternalInput, Quadrotor, QuadState, VehicleParams

#: Margin added to the flight bounds before a flight counts as a flyaway, m.
FLYAWAY_MARGIN_M = 100.0
#: The terrain is tested in the loop every this many controller steps; the log is then cut at the exact step.
TERRAIN_CHECK_EVERY = 5
#: The progress callback is considered every this many controller steps (a bit mask: a power of two - 1) ...
PROGRESS_CHECK_MASK = 31
#: ... and called at most once per this many seconds of wall time.
PROGRESS_PERIOD_S = 0.1

_VEC3 = {
    "pos": ("x", "y", "z"),
    "vel": ("x", "y", "z"),
    "euler": ("phi", "theta", "psi"),
    "omega": ("p", "q", "r"),
    "ref_pos": ("x", "y", "z"),
    "ref_vel": ("x", "y", "z"),
    "euler_ref": ("phi", "theta", "psi"),
    "moments": ("u2", "u3", "u4"),
    "motor_speeds": ("w1", "w2", "w3", "w4"),
}
_SCALAR = (
    "t",
    "ref_yaw",
    "thrust",
    "step_time_s",
    "cbf_active",
    "cbf_slack",
    "exposure",
    "detected",
    "radar_margin",
    "terrain_clearance",
)
_BOOL = ("cbf_active", "detected")


@dataclass
class FlightLog:
    """Time series of one flight at the controller rate (SI units, inertial frame, z up).

    Vector fields are (n, 3) (``motor_speeds`` (n, 4)); the others (n,). ``exposure``, ``detected``,
    ``radar_margin`` (min over the radars in line of sight, m) and ``terrain_clearance`` (m) are computed
    vectorised after the flight (+inf margins / zeros without a world).
    """

    dt: float
    """Controller period, s."""
    t: np.ndarray
    """Time of each sample, s."""
    pos: np.ndarray
    """True position, m."""
    vel: np.ndarray
    """True velocity, m/s."""
    euler: np.ndarray
    """True (roll, pitch, yaw), rad."""
    omega: np.ndarray
    """True body rates (p, q, r), rad/s."""
    ref_pos: np.ndarray
    """Reference position, m."""
    ref_vel: np.ndarray
    """Reference velocity, m/s."""
    ref_yaw: np.ndarray
    """Reference yaw, rad."""
    euler_ref: np.ndarray
    """Attitude references the controller produced (roll, pitch, yaw), rad (NaN if it reports none)."""
    thrust: np.ndarray
    """U1 wanted, N."""
    moments: np.ndarray
    """(U2, U3, U4) wanted, N m."""
    motor_speeds: np.ndarray
    """Motor speeds commanded (after mixing and clamping), rad/s."""
    step_time_s: np.ndarray
    """Wall time of each ``ctrl.step``, s."""
    cbf_active: np.ndarray
    """The CBF filter changed v at this step."""
    cbf_slack: np.ndarray
    """CBF slack (0 when inactive / no filter)."""
    exposure: np.ndarray
    """Radar exposure (probability some radar detects), in [0, 1]."""
    detected: np.ndarray
    """``world.detected(pos)``."""
    radar_margin: np.ndarray
    """Smallest ``|p - antenna| - R`` over the radars in line of sight, m (+inf: none)."""
    terrain_clearance: np.ndarray
    """Height above the terrain, m (+inf without a world)."""

    @classmethod
    def empty(cls, n: int, dt: float) -> FlightLog:
        """Allocate a log with room for ``n`` samples (filled by the simulator, then :meth:`truncated`)."""
        arrays: dict[str, np.ndarray] = {}
        for name, comps in _VEC3.items():
            arrays[name] = np.full((n, len(comps)), np.nan)
        for name in _SCALAR:
            arrays[name] = np.zeros(n, bool) if name in _BOOL else np.zeros(n)
        arrays["radar_margin"][:] = np.inf
        arrays["terrain_clearance"][:] = np.inf
        return cls(dt=float(dt), **arrays)

    def __len__(self) -> int:
        return int(self.t.shape[0])

    def truncated(self, n: int) -> FlightLog:
        """Return the first ``n`` samples (copies)."""
        arrays = {name: getattr(self, name)[:n].copy() for name in (*_VEC3, *_SCALAR)}
        return FlightLog(dt=self.dt, **arrays)

    def columns(self) -> dict[str, np.ndarray]:
        """Return flat named columns (``pos_x``, ``euler_phi``, ``motor_speeds_w1``...) for CSV / Parquet."""
        cols: dict[str, np.ndarray] = {"t": self.t}
        for name, comps in _VEC3.items():
            arr = getattr(self, name)
            for i, c in enumerate(comps):
                cols[f"{name}_{c}"] = arr[:, i]
        for name in _SCALAR[1:]:
            cols[name] = getattr(self, name)
        return cols

    @classmethod
    def from_columns(cls, cols: dict[str, np.ndarray], dt: float | None = None) -> FlightLog:
        """Inverse of :meth:`columns`."""
        arrays: dict[str, np.ndarray] = {}
        for name, comps in _VEC3.items():
            arrays[name] = np.column_stack([np.asarray(cols[f"{name}_{c}"], float) for c in comps])
        for name in _SCALAR:
            v = np.asarray(cols[name])
            arrays[name] = v.astype(bool) if name in _BOOL else v.astype(float)
        t = arrays["t"]
        if dt is None:
            dt = float(t[1] - t[0]) if len(t) > 1 else 0.0
        return cls(dt=float(dt), **arrays)

    def save(self, path: str | Path) -> Path:
        """Write the log by suffix: ``.csv`` or ``.parquet``.

        CSV: a ``# dt = ...`` comment line, a header of column names, then the rows; Parquet: dt in the schema
        metadata.
        """
        p = Path(path)
        cols = self.columns()
        if p.suffix == ".csv":
            names = list(cols)
            data = (
                np.column_stack([np.asarray(cols[k], float) for k in names])
                if len(self)
                else np.zeros((0, len(names)))
            )
            with p.open("w") as fh:
                fh.write(f"# radarfly flight log; dt = {self.dt!r}\n")
                fh.write(",".join(names) + "\n")
                np.savetxt(fh, data, delimiter=",", fmt="%.17g")
        elif p.suffix == ".parquet":
            import pyarrow as pa
            import pyarrow.parquet as pq

            table = pa.table({k: np.asarray(v) for k, v in cols.items()})
            table = table.replace_schema_metadata({b"radarfly.dt": repr(self.dt).encode()})
            pq.write_table(table, p)
        else:
            raise ValueError(f"unknown log format {p.suffix!r}: use .csv or .parquet")
        return p

    @classmethod
    def load(cls, path: str | Path) -> FlightLog:
        """Read a log written by :meth:`save`."""
        p = Path(path)
        if p.suffix == ".csv":
            with p.open() as fh:
                first = fh.readline()
                header = fh.readline().strip().split(",")
                data = np.loadtxt(fh, delimiter=",", ndmin=2)
            dt = float(first.split("dt =")[1]) if "dt =" in first else None
            if data.size == 0:
                data = np.zeros((0, len(header)))
            return cls.from_columns({k: data[:, i] for i, k in enumerate(header)}, dt)
        if p.suffix == ".parquet":
            import pyarrow.parquet as pq

            table = pq.read_table(p)
            meta = table.schema.metadata or {}
            dt = float(meta[b"radarfly.dt"]) if b"radarfly.dt" in meta else None
            return cls.from_columns({k: table.column(k).to_numpy() for k in table.column_names}, dt)
        raise ValueError(f"unknown log format {p.suffix!r}: use .csv or .parquet")


@dataclass
class FlightResult:
    """Outcome of one flight."""

    log: FlightLog
    """Time series at the controller rate."""
    metrics: dict[str, Any]
    """The DESIGN.md metrics (see :mod:`radarfly.metrics`)."""
    status: str
    """``"ok"`` or the reason the flight stopped."""
    reference: Any
    """The reference trajectory flown (``duration``, ``sample``)."""
    controller: str = ""
    """Name of the controller."""
    info: dict[str, Any] = field(default_factory=dict)
    """Extra facts: plant parameters, rates, the plan (when planned)."""

    @property
    def ok(self) -> bool:
        """True when the flight ran to its end."""
        return self.status == "ok"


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
) -> FlightResult:
    """Fly ``controller`` along ``reference`` on the plant and return the log, metrics and status.

    Parameters
    ----------
    controller
        Object with ``dt``, ``reset()``, ``step(t, state, ref) -> Command`` (reset before the flight).
    reference
        Object with ``duration`` (s) and ``sample(t) -> Reference``.
    params
        The nominal vehicle (the plant's parameters come from ``disturbance.plant_params(params)``).
    duration
        Simulated time, s; None: ``reference.duration``.
    initial_state
        None: ``reference.initial_state(params)`` if it has one, else hovering at ``reference.sample(0)``.
    disturbance
        A :class:`radarfly.disturbance.DisturbanceModel` (wind, gusts, force, plant mismatch, noise) or None.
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
    """
    dt = float(controller.dt)
    if duration is None:
        duration = float(reference.duration)
    if not (dt > 0.0 and math.isfinite(duration) and duration > 0.0):
        raise FlightError(f"need controller dt > 0 and duration > 0, got dt={dt}, duration={duration}")
    n_steps = max(1, int(round(duration / dt)))
    n_sub = max(1, int(round(dt / plant_dt)))
    h = dt / n_sub
    log = FlightLog.empty(n_steps, dt)
    info: dict[str, Any] = {"ctrl_dt": dt, "plant_dt": h, "n_sub": n_sub}

    def result(k_done: int, status: str, wall: float) -> FlightResult:
        lg = log.truncated(k_done)
        ws = world_series(world, lg.pos)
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
        metrics = compute_metrics(
            lg,
            hover_speed=params.hover_speed,
            wall_time_s=wall,
            qp_infeasible_steps=int(getattr(controller, "qp_infeasible_steps", 0)),
            goal=goal,
            goal_tolerance=goal_tolerance,
            status=status,
        )
        return FlightResult(lg, metrics, status, reference, controller_name, info)

    try:
        plant_params = disturbance.plant_params(params) if disturbance is not None else params
    except ValueError as exc:
        return result(0, f"plant cannot fly: {exc}", 0.0)
    info["plant_params"] = plant_params
    quad = Quadrotor(plant_params, integrator)  # type: ignore[arg-type]
    if initial_state is None:
        if hasattr(reference, "initial_state"):
            initial_state = reference.initial_state(params)
        else:
            r0 = reference.sample(0.0)
            initial_state = QuadState(pos=np.array(r0.pos, float), euler=np.array([0.0, 0.0, float(r0.yaw)]))
    lo_b, hi_b = _flight_bounds(world, bounds, reference, duration).T
    lo_b, hi_b = lo_b.tolist(), hi_b.tolist()
    terrain = world.terrain if world is not None else None
    w_min, w_max = plant_params.omega_min, plant_params.omega_max
    lag = plant_params.motor_tau > 0.0
    lag_alpha = math.exp(-h / plant_params.motor_tau) if lag else 0.0
    motors = (
        [plant_params.hover_speed] * 4
        if initial_state.motor_speeds is None
        else list(initial_state.motor_speeds)
    )
    no_input = ExternalInput()
    measure = disturbance.measure if disturbance is not None else None
    external = disturbance.external if disturbance is not None else None

    x = initial_state.as_vector().tolist()
    state = initial_state
    controller.reset()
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
    for k in range(n_steps):
        t = k * dt
        if progress is not None and not k & PROGRESS_CHECK_MASK:
            now = perf()
            if now >= next_report:
                progress(t, duration)
                next_report = now + PROGRESS_PERIOD_S
        if k:
            state = QuadState.from_vector(np.asarray(x), np.asarray(motors) if lag else None)
        meas = measure(state) if measure is not None else state
        if pre is None:
            ref: Reference = reference.sample(t)
        else:
            ref = Reference(pre_pos[k], pre_vel[k], pre_acc[k], pre_yaw[k], pre_rate[k])
        t0 = perf()
        try:
            cmd = controller.step(t, meas, ref)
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
        w = [min(max(v, w_min), w_max) if v == v else v for v in speeds.tolist()]
        for j in range(n_sub):
            ext = external(t + j * h, h) if external is not None else no_input
            if lag:
                nxt = [c + (m - c) * lag_alpha for c, m in zip(w, motors, strict=True)]
                x = quad.step_vector(x, [0.5 * (a + b) for a, b in zip(motors, nxt, strict=True)], h, ext)
                motors = nxt
            else:
                x = quad.step_vector(x, w, h, ext)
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
    if progress is not None:
        progress(k_done * dt, duration)
    if k_done:
        states = np.array(xs)
        log.t[:k_done] = dt * np.arange(k_done)
        log.pos[:k_done] = states[:, 0:3]
        log.vel[:k_done] = states[:, 3:6]
        log.euler[:k_done] = states[:, 6:9]
        log.omega[:k_done] = states[:, 9:12]
        log.ref_pos[:k_done] = np.array(r_pos)
        log.ref_vel[:k_done] = np.array(r_vel)
        log.ref_yaw[:k_done] = r_yaw
        log.euler_ref[:k_done] = np.array(c_er, dtype=float)
        log.thrust[:k_done] = c_u1
        log.moments[:k_done] = np.array(c_m)
        log.motor_speeds[:k_done] = np.array(c_w)
        log.step_time_s[:k_done] = c_st
        for k, slack in cbf_rows:
            log.cbf_active[k] = True
            log.cbf_slack[k] = slack
    return result(k_done, status, wall)


def _vehicle_params(scn: Any) -> VehicleParams:
    try:
        return VehicleParams(**scn.vehicle.overrides())
    except ValueError as exc:
        raise ScenarioError("vehicle", str(exc)) from None


def _controller_config(scn: Any, config: dict[str, Any] | None) -> dict[str, Any]:
    base = scn.controller.model_dump()
    base.pop("name", None)
    merged = {**base, **(config or {})}
    return merged


def fly(
    scn: Any,
    controller: str | Controller | None = None,
    seed: int | None = None,
    *,
    trajectory: Any = None,
    world: Any = None,
    config: dict[str, Any] | None = None,
    duration: float | None = None,
    params: VehicleParams | None = None,
    initial_state: QuadState | None = None,
    time_budget_s: float | None = None,
    plan: Any = None,
    progress: Callable[[float, float], None] | None = None,
) -> FlightResult:
    """Fly a scenario: ``rf.fly(scn, controller="lpv-mpc-itasmc", seed=0) -> FlightResult``.

    Parameters
    ----------
    scn
        A validated :class:`~radarfly.scenario.Scenario` (vehicle, controller, disturbance, sim sections).
    controller
        A registered name (None: ``scn.controller.name``) or a controller object.
    seed
        Seed of the flight's random stream (disturbances, noise) and of the planner; None: ``scn.seed``.
    trajectory
        A reference with ``duration``/``sample`` (e.g. :mod:`radarfly.references`); None: plan the mission
        with
        ``rf.plan`` and time it with ``rf.Trajectory.from_waypoints`` (needs :mod:`radarfly.planning`).
    world
        The world for the CBF filter and the radar/terrain metrics; None: ``World.from_scenario(scn)`` for a
        planned flight, no world for a given ``trajectory``.
    config
        Controller settings merged over ``scn.controller``.
    duration
        Simulated time, s; None: the trajectory's duration (+ ``sim.extra_time_s`` for a planned flight).
    params
        The nominal vehicle; None: the reference airframe with ``scn.vehicle`` overrides.
    initial_state
        None: the trajectory's start (on it, trimmed) or hovering at the mission start.
    time_budget_s
        Planner budget (None: the scenario's).
    plan
        An ``rf.Plan`` already made for ``scn`` (e.g. one plan flown by several controllers): the flight is
        then the mission (its goal, ``sim.extra_time_s``, the scenario's world) along ``trajectory`` or, if
        None, the spline through the plan's waypoints.
    progress
        ``progress(t, duration)`` during the flight (see :func:`simulate`), e.g. for a progress bar.
    """
    import radarfly.control as control
    from radarfly.disturbance import DisturbanceModel

    params = params or _vehicle_params(scn)
    seed = int(scn.seed if seed is None else seed)
    ctrl_cfg = _controller_config(scn, config)
    goal = None
    goal_tol = float(scn.mission.goal_tolerance)
    extra_time = 0.0
    info: dict[str, Any] = {}
    mission = trajectory is None or plan is not None
    if mission:  # fly the scenario's mission: planned (or the given plan), through its world and the CBF
        if world is None:
            from radarfly.world import World

            world = World.from_scenario(scn)
        if plan is None:
            try:
                from radarfly.planning import plan as plan_mission
            except ImportError as exc:
                raise FlightError(
                    "no trajectory given and the planner (radarfly.planning) is not available"
                ) from exc
            plan = plan_mission(scn, seed=seed, time_budget_s=time_budget_s, world=world)
        if trajectory is None and hasattr(plan, "trajectory"):
            # the planner's own spline of its plan: the one `radarfly plan` draws and `radarfly fly` flies
            trajectory = plan.trajectory(scn, world)
        if trajectory is None:
            from radarfly.planning.trajectory import Trajectory

            tcfg = scn.trajectory
            trajectory = Trajectory.from_waypoints(
                plan.waypoints,
                v_max=tcfg.v_max,
                a_max=tcfg.a_max,
                yaw=tcfg.yaw,
                yaw_fixed=tcfg.yaw_fixed,
                world=world,
                margin=float(scn.mission.margin),
                clearance=float(scn.mission.clearance),
            )
        info["plan"] = plan
        _, goal = scn.start_goal_absolute()
        extra_time = float(scn.sim.extra_time_s)
    if (
        world is not None
    ):  # the CBF keeps the mission's margin and clearance unless the scenario says otherwise
        cbf = dict(ctrl_cfg.get("cbf") or {})
        cbf.setdefault("margin", float(scn.mission.margin))
        cbf.setdefault("clearance", float(scn.mission.clearance))
        cbf.setdefault("speed_limit", 1.5 * float(scn.trajectory.v_max))
        ctrl_cfg["cbf"] = cbf
    if isinstance(controller, str) or controller is None:
        name = controller or scn.controller.name
        ctrl = control.make_controller(name, params, world=world, config=ctrl_cfg)
    else:
        ctrl, name = controller, getattr(controller, "name", type(controller).__name__)
    if duration is None:
        duration = float(trajectory.duration) + extra_time
    duration = min(float(duration), float(scn.sim.max_time_s))
    rng = np.random.default_rng(seed)
    # a nominal disturbance section is the paper's plant: skip the model's per-step calls entirely
    dist = None if scn.disturbance.is_nominal() else DisturbanceModel.from_config(scn.disturbance, rng)
    res = simulate(
        ctrl,
        trajectory,
        params=params,
        duration=duration,
        initial_state=initial_state,
        disturbance=dist,
        plant_dt=float(scn.sim.plant_dt),
        integrator=scn.sim.integrator,
        world=world,
        goal=goal,
        goal_tolerance=goal_tol,
        controller_name=str(name),
        progress=progress,
    )
    res.info.update(info)
    res.info["seed"] = seed
    # whether the flight went through a CBF safety filter (reports and comparisons state it)
    res.info["safety_filter"] = getattr(ctrl, "safety_filter", None) is not None
    return res


__all__ = ["FlightLog", "FlightResult", "fly", "simulate"]
