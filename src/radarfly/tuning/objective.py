"""The tuning objective: fly a candidate on a set of references and disturbance draws, under shared limits.

One evaluation flies the candidate's ``[controller]`` table on every reference of a :class:`TrainingSet`
under :data:`radarfly.campaign.compare.DISTURBED` (each flight its own seeded draw), plus one hover under the
sensor noise alone, and measures (definitions in ``docs/control.md``, section "Tuning"):

* ``rmse``: the geometric mean over the references of the position RMSE, m (the quantity minimised; the
  geometric mean weighs a relative gain on each reference alike, so a step's large RMSE does not drown the
  curves');
* ``tilt_deg``: the largest true tilt ``acos(cos phi cos theta)`` of any flight, deg;
* ``saturation``: the share of steps at which some commanded motor speed sits on a bound
  (``omega_min`` or ``omega_max``), over every flight;
* ``effort``: RMS of ``(w_i - w_hover) / w_hover`` over the motors and steps of the disturbed flights;
* ``jitter``: RMS of the step-to-step change of the commanded motor speeds, ``(w_i,k - w_i,k-1) / w_hover``,
  on the noise-only hover: the motor-speed chatter that the sensor noise causes.

The same :class:`Limits` hold for every controller; each exceeded limit multiplies the cost by
``1 + PENALTY x (value / limit - 1)``, a flight that fails (tilt beyond 90 deg, flyaway, controller error)
costs :data:`FAILED_COST` m.
"""

from __future__ import annotations

import copy
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, Protocol, runtime_checkable

import numpy as np

from radarfly.campaign.compare import DISTURBED
from radarfly.errors import ScenarioError
from radarfly.sim.batch import DEFAULT_BATCH, FlightSpec
from radarfly.sim.references import Figure8, Helix, Hover, Step
from radarfly.vehicle import QuadState, VehicleParams

if TYPE_CHECKING:
    from radarfly.interfaces import Reference, Samples, TrajectoryLike
    from radarfly.sim import FlightLog
    from radarfly.sim.disturbance import DisturbanceModel
    from radarfly.sim.flightlog import FlightResult

#: Cost of a candidate whose flight failed, m (far above any flown RMSE).
FAILED_COST = 100.0
#: Weight of a relative limit excess in the cost.
PENALTY = 10.0


@dataclass(frozen=True)
class Limits:
    """The limits every controller is tuned under (the same for all)."""

    tilt_deg: float = 40.0
    """Largest true tilt, deg (the controllers command at most ``tilt_max_deg`` = 35; 5 deg of overshoot)."""
    saturation: float = 0.02
    """Largest share of steps with a commanded motor speed on a bound."""
    jitter: float = 0.03
    """Largest RMS step-to-step motor-speed change under sensor noise alone, in hover speeds (3 % of the
    hover speed per control step: the untuned designs measure 0.022-0.035 on the reference airframe)."""


def training_references(duration: float = 10.0) -> list[tuple[str, Any]]:
    """The training references: a helix, a figure-eight and a 3-axis step (``duration`` s each).

    The step is small (0.5 m, 0.5 m, 0.25 m): its response stays inside the tilt limit, so it measures the
    tuned loop and not the tilt-limited approach every design shares (the agile set flies 10 m steps).
    """
    return [
        ("helix", Helix(radius=5.0, speed=3.0, climb_rate=0.2, duration=duration)),
        ("figure8", Figure8(size=5.0, period=10.0, duration=duration)),
        ("step", Step(step=(0.5, 0.5, 0.25), t_step=1.0, duration=duration)),
    ]


@dataclass(frozen=True)
class TrainingSet:
    """References, disturbance draws and limits of a tuning run."""

    references: tuple[tuple[str, Any], ...] = field(default_factory=lambda: tuple(training_references()))
    """``(label, reference)`` flown by each candidate."""
    seed: int = 0
    """Base seed: flight ``i`` draws its disturbance from ``default_rng([seed, i])``."""
    disturbance: dict[str, Any] = field(default_factory=lambda: dict(DISTURBED))
    """The ``[disturbance]`` keys of the training flights."""
    hover_s: float = 3.0
    """Length of the noise-only hover that measures the jitter, s."""
    limits: Limits = field(default_factory=Limits)
    """The shared limits."""

    @classmethod
    def quick(cls, seed: int = 0, duration: float = 2.0) -> TrainingSet:
        """A tiny set (short flights) for tests."""
        return cls(tuple(training_references(duration)), seed, hover_s=duration)


@dataclass(frozen=True)
class Evaluation:
    """What one candidate did on the training set."""

    cost: float
    """The penalised cost, m."""
    rmse: float
    """Geometric mean of the position RMSEs over the references, m (FAILED_COST when a flight failed)."""
    tilt_deg: float
    """Largest true tilt, deg."""
    saturation: float
    """Share of steps with a motor on a bound."""
    effort: float
    """RMS motor-speed deviation from hover, in hover speeds."""
    jitter: float
    """RMS step-to-step motor-speed change under noise alone, in hover speeds."""
    failed: str = ""
    """The first failure's status ('' when every flight flew)."""


def tilt_deg(log: FlightLog) -> float:
    """Largest true tilt of a flight log, deg."""
    e = np.asarray(log.euler)
    if e.size == 0:
        return 0.0
    c = np.clip(np.cos(e[:, 0]) * np.cos(e[:, 1]), -1.0, 1.0)
    return float(np.degrees(np.max(np.arccos(c))))


def saturated_steps(log: FlightLog, params: VehicleParams) -> np.ndarray:
    """Per step: some commanded motor speed on ``omega_min`` or ``omega_max`` (relative tolerance 1e-9)."""
    w = np.asarray(log.motor_speeds)
    tol = 1e-9 * params.omega_max
    return np.any((w <= params.omega_min + tol) | (w >= params.omega_max - tol), axis=1)


def effort(log: FlightLog, params: VehicleParams) -> float:
    """RMS of ``(w - w_hover) / w_hover`` over the motors and steps."""
    w = np.asarray(log.motor_speeds) / params.hover_speed
    return float(np.sqrt(np.mean((w - 1.0) ** 2))) if w.size else 0.0


def jitter(log: FlightLog, params: VehicleParams) -> float:
    """RMS of the step-to-step change of the commanded motor speeds, in hover speeds."""
    w = np.asarray(log.motor_speeds) / params.hover_speed
    return float(np.sqrt(np.mean(np.diff(w, axis=0) ** 2))) if len(w) > 1 else 0.0


def _disturbance(keys: dict[str, Any], seed: int, index: int) -> DisturbanceModel:
    from radarfly.scenario import DisturbanceConfig
    from radarfly.sim.disturbance import DisturbanceModel

    return DisturbanceModel.from_config(DisturbanceConfig(**keys), np.random.default_rng([seed, index]))


def fly(
    controller: str,
    table: dict[str, Any],
    params: VehicleParams,
    reference: TrajectoryLike,
    disturbance: DisturbanceModel | None,
) -> FlightResult:
    """One flight of ``controller`` (built from ``table``) on ``reference``: the :class:`FlightResult`."""
    from radarfly.control import make_controller
    from radarfly.sim import simulate

    ctrl = make_controller(controller, params, config=table)
    return simulate(ctrl, reference, params=params, disturbance=disturbance, controller_name=controller)


def refused(controller: str, table: dict[str, Any], params: VehicleParams) -> str:
    """Why the controller's settings schema refuses ``table`` ('' when it accepts it)."""
    from radarfly.control import validate_controller_config

    try:
        validate_controller_config(controller, table, params)
    except ScenarioError as exc:
        return _refusal(exc)
    return ""


def _refusal(exc: ScenarioError) -> str:
    """The ``failed`` text of a table the schema refuses."""
    return f"refused by the settings schema: {exc}"


def noise_only(disturbance: dict[str, Any]) -> dict[str, Any]:
    """The sensor-noise keys of a ``[disturbance]`` table alone."""
    return {k: v for k, v in disturbance.items() if k.startswith("noise")}


@runtime_checkable
class Started(Protocol):
    """A reference with its own start state (the simulator's ``initial_state``)."""

    def initial_state(self, params: VehicleParams) -> QuadState:
        """The vehicle's state at the start of a flight of this reference."""
        ...


class Tabled:
    """A reference sampled once at a flight's control steps, its table shared by every flight of it.

    ``sample(t)`` and ``initial_state`` are the reference's own; ``sample_many(ts)`` stacks
    ``sample(float(t))`` at each time, so a flight fed from the table (the simulator pre-samples a
    :class:`~radarfly.interfaces.ManySamples`) sees the values it would sample step by step, bit for bit,
    for a reference whose samples are a function of the time alone (the training references). The tables
    are read-only and kept per time grid: the candidates of a tuning run share them.
    """

    def __init__(self, reference: TrajectoryLike) -> None:
        self.reference = reference
        self._tables: dict[bytes, Samples] = {}

    @property
    def duration(self) -> float:
        """The reference's duration, s."""
        return float(self.reference.duration)

    def sample(self, t: float) -> Reference:
        """The reference at ``t``."""
        return self.reference.sample(t)

    def initial_state(self, params: VehicleParams) -> QuadState:
        """The reference's own start, else hovering at ``sample(0)`` (as the simulator starts a flight)."""
        if isinstance(self.reference, Started):
            return self.reference.initial_state(params)
        r0 = self.reference.sample(0.0)
        return QuadState(pos=np.array(r0.pos, float), euler=np.array([0.0, 0.0, float(r0.yaw)]))

    def sample_many(self, ts: np.ndarray) -> Samples:
        """The samples at the times ``ts`` (computed once per grid; read-only arrays)."""
        key = np.asarray(ts, dtype=float).tobytes()
        if key not in self._tables:
            refs = [self.reference.sample(float(t)) for t in np.asarray(ts, dtype=float)]
            cols = (
                np.array([r.pos for r in refs], dtype=float).reshape(-1, 3),
                np.array([r.vel for r in refs], dtype=float).reshape(-1, 3),
                np.array([r.acc for r in refs], dtype=float).reshape(-1, 3),
                np.array([float(r.yaw) for r in refs]),
                np.array([float(r.yaw_rate) for r in refs]),
            )
            for col in cols:
                col.setflags(write=False)
            self._tables[key] = cols
        return self._tables[key]


def _flights(training: TrainingSet) -> tuple[list[TrajectoryLike], list[dict[str, Any]]]:
    """The references and ``[disturbance]`` keys of an evaluation's flights (the hover last)."""
    refs = [ref for _label, ref in training.references] + [Hover(duration=training.hover_s)]
    keys = [training.disturbance] * len(training.references) + [noise_only(training.disturbance)]
    return refs, keys


#: The tabled references of the last training sets evaluated in lockstep: ``id -> (set, references)``
#: (the set is kept, so its id stays its own).
_TABLED: dict[int, tuple[TrainingSet, list[TrajectoryLike]]] = {}


def _tabled(training: TrainingSet) -> list[TrajectoryLike]:
    """:func:`_flights`'s references as :class:`Tabled`, the same objects for every call on ``training``."""
    if id(training) not in _TABLED:
        while len(_TABLED) >= 4:
            del _TABLED[next(iter(_TABLED))]
        _TABLED[id(training)] = (training, [Tabled(ref) for ref in _flights(training)[0]])
    return _TABLED[id(training)][1]


#: Controllers whose fresh build :func:`_flight_specs` copies for a candidate's further flights.
COPIED = ("pid", "lqr")


def _flight_specs(
    controller: str,
    table: dict[str, Any],
    params: VehicleParams,
    training: TrainingSet,
    references: Sequence[TrajectoryLike] | None = None,
) -> list[FlightSpec]:
    """The flights of one evaluation: every training reference disturbed, then the noise-only hover.

    ``references`` replaces :func:`_flights`'s (the same references, e.g. :class:`Tabled`); then a
    controller of :data:`COPIED` is built once and each further flight flies a deep copy of it (the copy of
    a fresh PID or LQR controller flies as a second build does, without its schema check and set-up).
    """
    from radarfly.control import make_controller

    refs, keys = _flights(training)
    if references is None or controller not in COPIED:
        refs = list(references) if references is not None else refs
        ctrls = [make_controller(controller, params, config=table) for _ in refs]
    else:
        refs = list(references)
        first = make_controller(controller, params, config=table)
        ctrls = [first] + [copy.deepcopy(first) for _ in refs[1:]]
    return [
        FlightSpec(
            controller=ctrl,
            reference=ref,
            params=params,
            disturbance=_disturbance(dist, training.seed, i),
            controller_name=controller,
        )
        for i, (ctrl, ref, dist) in enumerate(zip(ctrls, refs, keys, strict=True))
    ]


def _score(results: Sequence[FlightResult], params: VehicleParams, training: TrainingSet) -> Evaluation:
    """The :class:`Evaluation` of one candidate's flights (:func:`_flight_specs` order)."""
    *flown, hover = results
    failed = next((res.status for res in results if not res.ok), "")
    rmses = [float(res.metrics["rmse_pos_m"]) for res in flown]
    sat = [saturated_steps(res.log, params) for res in flown]
    jit = jitter(hover.log, params)
    steps = np.concatenate(sat) if sat else np.zeros(0, bool)
    ev = dict(
        rmse=float(np.exp(np.mean(np.log(np.maximum(rmses, 1e-9))))),
        tilt_deg=float(max(tilt_deg(res.log) for res in flown)),
        saturation=float(np.mean(steps)) if steps.size else 0.0,
        effort=float(np.mean([effort(res.log, params) for res in flown])),
        jitter=jit,
    )
    if failed or not math.isfinite(ev["rmse"]):
        return Evaluation(
            FAILED_COST, FAILED_COST, ev["tilt_deg"], ev["saturation"], ev["effort"], jit, failed
        )
    lim = training.limits
    excess = sum(
        max(0.0, value / limit - 1.0)
        for value, limit in (
            (ev["tilt_deg"], lim.tilt_deg),
            (ev["saturation"], lim.saturation),
            (jit, lim.jitter),
        )
    )
    cost = ev["rmse"] * (1.0 + PENALTY * excess)
    return Evaluation(cost, ev["rmse"], ev["tilt_deg"], ev["saturation"], ev["effort"], jit)


def _refused_evaluation(why: str) -> Evaluation:
    """A point the schema refuses (e.g. an LQR pair no Bryson weights reach): a failed candidate."""
    return Evaluation(FAILED_COST, FAILED_COST, math.nan, math.nan, math.nan, math.nan, why)


def evaluate(
    controller: str, table: dict[str, Any], params: VehicleParams, training: TrainingSet
) -> Evaluation:
    """Fly ``table`` on the training set and return its measured :class:`Evaluation` (deterministic).

    The flights one by one (:func:`radarfly.sim.simulate`): the specification of :func:`evaluate_many`.
    """
    from radarfly.sim import simulate

    why = refused(controller, table, params)
    if why:
        return _refused_evaluation(why)
    results = [
        simulate(s.controller, s.reference, **s.simulate_keywords())
        for s in _flight_specs(controller, table, params, training)
    ]
    return _score(results, params, training)


def evaluate_many(
    controller: str,
    tables: Sequence[dict[str, Any]],
    params: VehicleParams,
    training: TrainingSet,
    batch: int = DEFAULT_BATCH,
) -> list[Evaluation]:
    """:func:`evaluate` of every table, their flights flown together in lockstep (``batch`` at a time).

    Each candidate has its own controller (its own gains); the flights of all candidates go to one
    :func:`radarfly.sim.batch.simulate_many` call, equal to flying them one by one. The references are
    :class:`Tabled`: sampled once per training set, not once per flight and step.
    """
    from radarfly.sim.batch import simulate_many

    refs = _tabled(training)  # every candidate flies the same references: sampled once, shared
    whys, specs = [], []
    for table in tables:
        try:  # the build checks the table against the schema (make_controller): no check of its own
            group, why = _flight_specs(controller, table, params, training, refs), ""
        except ScenarioError as exc:  # the check make_controller runs is refused's, on the same table
            group, why = [], _refusal(exc)
        whys.append(why)
        specs.append(group)
    # the disturbed flights in one lockstep, the noise-only hovers in another: each batch then draws its
    # flights' noise (and gusts) as one table per chunk of steps (one draw layout per batch)
    flights = [s for group in specs for s in group]
    hover = {id(group[-1]) for group in specs if group}
    hovers = iter(simulate_many([s for s in flights if id(s) in hover], batch=batch))
    disturbed = iter(simulate_many([s for s in flights if id(s) not in hover], batch=batch))
    results = iter([next(hovers if id(s) in hover else disturbed) for s in flights])
    return [
        _refused_evaluation(why) if why else _score([next(results) for _ in group], params, training)
        for why, group in zip(whys, specs, strict=True)
    ]


__all__ = [
    "FAILED_COST",
    "refused",
    "PENALTY",
    "Evaluation",
    "Limits",
    "Tabled",
    "TrainingSet",
    "effort",
    "evaluate",
    "evaluate_many",
    "fly",
    "jitter",
    "noise_only",
    "saturated_steps",
    "tilt_deg",
    "training_references",
]
