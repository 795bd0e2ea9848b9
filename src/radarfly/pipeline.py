"""The mission pipeline: world, plan, trajectory and controller settings of a scenario, then ``rf.fly``.

:func:`prepare_mission` is the one place that turns a scenario and a seed into what a flight needs (the
world, the plan, the trajectory, the vehicle, the controller's settings with the CBF's margin / clearance /
speed limit, the goal and the simulated time); :func:`fly_prepared` flies a :class:`PreparedMission` with one
controller; :func:`fly` (``rf.fly``, binding) is the two in a row. ``radarfly fly`` / ``compare`` /
``paper`` / ``campaign`` all go through :func:`prepare_mission`::

    prep = prepare_mission(scn, seed=0)                      # plans once
    for name in ("lpv-mpc-itasmc", "pid"):
        result = fly_prepared(prep, name)                    # same plan, same trajectory, same seed
    result = fly_prepared(prep.with_config({"cbf": {"enabled": False}}), "lpv-mpc-itasmc")

Two kinds of flight (``prepare_mission(..., mission=...)``; by default ``rf.fly``'s rule):

* **a mission** (no ``trajectory`` given, or a ``plan`` given, or ``mission=True``): the world is the
  scenario's (unless given), the plan is ``rf.plan(scn, seed)`` (unless given), the trajectory the
  planner's spline of the plan (``plan.trajectory(scn, world)``, the one ``radarfly plan`` draws, unless
  given), the goal is the mission's and the flight lasts the trajectory + ``sim.extra_time_s``;
* **a reference flight** (a ``trajectory`` and no ``plan``): nothing is planned, the world is the one given
  (None: no world, no CBF, no radar metrics), no goal, the flight lasts the trajectory.

Either way the duration is capped by ``sim.max_time_s``.

Threats that appear and move: when some radar of the world has ``appears_at > 0`` or a
``velocity``, a mission is planned against the radars known at take-off only
(``rf.plan``'s take-off picture) and flown with the online replanner
(:class:`radarfly.planning.replan.Replanner`, ``PreparedMission.replan``; ``prepare_mission(...,
replan=False)`` or :meth:`PreparedMission.with_replan` turns it off for the experiments). Every other
mission is planned once and flown without a replanner.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from radarfly.errors import FlightError
from radarfly.interfaces import Controller, TrajectoryLike
from radarfly.scenario import Scenario, vehicle_params
from radarfly.sim import as_flown, simulate
from radarfly.sim.batch import FlightSpec, simulate_many
from radarfly.sim.flightlog import FlightResult
from radarfly.vehicle import QuadState, VehicleParams

if TYPE_CHECKING:
    from radarfly.interfaces import FlownController
    from radarfly.planning import Plan
    from radarfly.planning.replan import Replanner, ReplanSettings
    from radarfly.sim.disturbance import DisturbanceModel
    from radarfly.world import World

#: The CBF's default speed limit, as a multiple of the scenario's ``trajectory.v_max``.
CBF_SPEED_LIMIT_PER_V_MAX = 1.5


@dataclass
class PreparedMission:
    """Everything a flight of one scenario with one seed needs except the controller.

    Fields: ``scenario``, ``world`` (None only for a reference flight without a world), ``plan`` (None for a
    reference flight), ``trajectory``, ``params``, ``seed``, ``controller_config``, ``goal`` (None for a
    reference flight), ``goal_tolerance``, ``duration``.
    """

    scenario: Scenario
    """The validated scenario flown."""
    world: World | None
    """The world of the CBF filter and of the radar/terrain metrics (None: a reference flight without one)."""
    plan: Any
    """The :class:`~radarfly.planning.Plan` flown (None: a reference flight, nothing planned)."""
    trajectory: TrajectoryLike
    """The reference flown (``duration``, ``sample``): the planner's spline of the plan for a mission."""
    params: VehicleParams
    """The controllers' model of the vehicle (the plant's comes from the disturbance section)."""
    seed: int
    """Seed of the planner and of the flight's random stream (disturbances, noise)."""
    controller_config: dict[str, Any]
    """``scn.controller`` (without ``name``) merged with the overrides; with a world, its ``cbf`` table has
    the mission's margin, clearance and speed limit unless set (:func:`controller_settings`)."""
    goal: np.ndarray | None
    """The mission's goal (absolute, m); None for a reference flight (its end counts)."""
    goal_tolerance: float
    """Distance to the goal that counts as reached, m (``mission.goal_tolerance``)."""
    duration: float
    """Simulated time, s: the trajectory (+ ``sim.extra_time_s`` for a mission) or the one asked for,
    capped by ``sim.max_time_s``."""
    replan: ReplanSettings | None = None
    """The online replanner's :class:`~radarfly.planning.replan.ReplanSettings` (a mission in a world
    with threats that appear or move), or None: the trajectory is flown as it is."""

    @property
    def is_mission(self) -> bool:
        """A planned mission (True) or a reference flight (False)."""
        return self.plan is not None

    def with_replan(self, enabled: bool) -> PreparedMission:
        """The same mission with the online replanner on (its default settings) or off."""
        if not enabled:
            return dataclasses.replace(self, replan=None)
        from radarfly.planning.replan import ReplanSettings

        return dataclasses.replace(self, replan=self.replan or ReplanSettings())

    def with_config(self, config: dict[str, Any] | None) -> PreparedMission:
        """The same mission (same world, plan, trajectory, seed) with other controller overrides."""
        return dataclasses.replace(
            self, controller_config=controller_settings(self.scenario, config, self.world)
        )


def controller_settings(
    scn: Scenario, config: dict[str, Any] | None = None, world: World | None = None
) -> dict[str, Any]:
    """The controller settings of a flight: ``scn.controller`` (without ``name``) with ``config`` over it.

    With a world, the CBF keeps the mission's margin and clearance and a speed limit of
    :data:`CBF_SPEED_LIMIT_PER_V_MAX` x ``trajectory.v_max`` unless the settings name them (this is the one
    place that sets them). ``config`` is not modified.
    """
    base = scn.controller.model_dump()
    base.pop("name", None)
    merged = {**base, **(config or {})}
    if world is not None:
        cbf = dict(merged.get("cbf") or {})
        cbf.setdefault("margin", float(scn.mission.margin))
        cbf.setdefault("clearance", float(scn.mission.clearance))
        cbf.setdefault("speed_limit", CBF_SPEED_LIMIT_PER_V_MAX * float(scn.trajectory.v_max))
        merged["cbf"] = cbf
    return merged


def prepare_mission(
    scn: Scenario,
    seed: int | None = None,
    *,
    world: World | None = None,
    plan: Plan | None = None,
    trajectory: TrajectoryLike | None = None,
    config: dict[str, Any] | None = None,
    time_budget_s: float | None = None,
    duration: float | None = None,
    params: VehicleParams | None = None,
    mission: bool | None = None,
    replan: ReplanSettings | bool | None = None,
) -> PreparedMission:
    """Prepare a flight of ``scn`` with ``seed``: world, plan, trajectory, vehicle and controller settings.

    Parameters
    ----------
    scn
        The validated scenario.
    seed
        Planner and flight seed (None: ``scn.seed``).
    world, plan, trajectory
        Reuse what was already built for ``scn`` (None: build the world, plan with ``rf.plan``, time the plan
        with the planner's spline). A ``trajectory`` without a ``plan`` is a reference flight (module doc).
    config
        Controller settings merged over ``scn.controller``.
    time_budget_s
        Planner budget, s (None: the scenario's).
    duration
        Simulated time, s (None: the trajectory, + ``sim.extra_time_s`` for a mission); capped by
        ``sim.max_time_s``.
    params
        The controllers' vehicle model (None: :func:`radarfly.scenario.vehicle_params`).
    mission
        True: a mission even with a ``trajectory`` and no ``plan`` (it is planned; ``radarfly fly`` /
        ``compare`` always fly the mission); None: ``rf.fly``'s rule, a mission unless a ``trajectory`` is
        given without a ``plan``; False: a reference flight (``plan`` must be None).
    replan
        The online replanner of a mission in a world with threats that appear or move: None or True its
        default :class:`~radarfly.planning.replan.ReplanSettings`, a ``ReplanSettings``, or False (off).
        Ignored (no replanner) in a world without such threats and for a reference flight.

    Raises
    ------
    radarfly.PlanningError
        When the planner finds no path.
    """
    params = vehicle_params(scn) if params is None else params
    seed = int(scn.seed if seed is None else seed)
    goal = None
    extra_time = 0.0
    if mission is None:
        mission = trajectory is None or plan is not None
    if not mission and (plan is not None or trajectory is None):
        raise ValueError("a reference flight (mission=False) needs a trajectory and no plan")
    settings = None
    if mission:  # planned (or the given plan), in its world, towards its goal
        if world is None:
            from radarfly.world import World

            world = World.from_scenario(scn)
        from radarfly.planning.timed import threats_present

        if threats_present(world):
            plan, trajectory, settings = _threat_mission(
                scn, world, seed, time_budget_s, plan, trajectory, replan
            )
        if plan is None:
            try:
                from radarfly.planning import plan as plan_mission
            except ImportError as exc:
                raise FlightError(
                    "no trajectory given and the planner (radarfly.planning) is not available"
                ) from exc
            plan = plan_mission(scn, seed=seed, time_budget_s=time_budget_s, world=world)
        if trajectory is None:
            # the planner's own spline of its plan (one construction, with its `simplify`): the one
            # `radarfly plan` draws and `radarfly fly` flies
            trajectory = plan.trajectory(scn, world)
        _, goal = scn.start_goal_absolute()
        extra_time = float(scn.sim.extra_time_s)
    assert trajectory is not None  # a mission's spline, or the reference flight's own (checked above)
    if duration is None:
        duration = float(trajectory.duration) + extra_time
    return PreparedMission(
        scenario=scn,
        world=world,
        plan=plan,
        trajectory=trajectory,
        params=params,
        seed=seed,
        controller_config=controller_settings(scn, config, world),
        goal=goal,
        goal_tolerance=float(scn.mission.goal_tolerance),
        duration=min(float(duration), float(scn.sim.max_time_s)),
        replan=settings,
    )


def mission_plan(
    scn: Scenario, seed: int | None = None, time_budget_s: float | None = None, *, world: World | None = None
) -> Plan:
    """The take-off plan of a mission (what ``radarfly fly`` plans): ``rf.plan``.

    With a radar that appears or moves, that is the plan against the radars known at t = 0 only.
    """
    from radarfly.world import World

    world = World.from_scenario(scn) if world is None else world
    seed = int(scn.seed if seed is None else seed)
    from radarfly.planning import plan as plan_mission

    return plan_mission(scn, seed=seed, time_budget_s=time_budget_s, world=world)


def _threat_mission(
    scn: Scenario,
    world: World,
    seed: int,
    budget: float | None,
    plan: Plan | None,
    trajectory: TrajectoryLike | None,
    replan: ReplanSettings | bool | None,
) -> tuple[Plan, TrajectoryLike, ReplanSettings | None]:
    """Plan, spline and replanner settings of a mission with threats that appear or move (module doc)."""
    from radarfly.planning import plan as plan_mission
    from radarfly.planning.replan import ReplanSettings
    from radarfly.planning.timed import known_world

    still = known_world(world, 0.0)
    if plan is None:  # the take-off picture: the radars known at t = 0
        plan = plan_mission(scn, seed=seed, time_budget_s=budget, world=world)
    if trajectory is None:
        trajectory = plan.trajectory(scn, still)  # checked against the radars known at take-off
    if replan is False:
        return plan, trajectory, None
    return plan, trajectory, replan if isinstance(replan, ReplanSettings) else ReplanSettings()


def fly_prepared(
    prep: PreparedMission,
    controller: str | Controller | None = None,
    *,
    initial_state: QuadState | None = None,
    progress: Callable[[float, float], None] | None = None,
) -> FlightResult:
    """Fly a prepared mission with one controller (a registered name, None: the scenario's, or an object).

    The flight's random stream is ``numpy.random.default_rng(prep.seed)``; ``result.info`` gets ``plan``
    (a mission), ``seed`` and ``safety_filter`` (whether the commands went through a CBF filter); in a world
    with radars that appear or move, ``encounters`` (:func:`radarfly.sim.encounters.encounters`: each one
    avoidable or not, its detected steps and the time to get out).
    """
    spec = _flight_spec(prep, controller, initial_state)
    res = simulate(spec.controller, spec.reference, progress=progress, **spec.simulate_keywords())
    return _finish(prep, res)


def _flight_spec(
    prep: PreparedMission, controller: str | Controller | None, initial_state: QuadState | None = None
) -> FlightSpec:
    """Everything :func:`radarfly.sim.simulate` needs to fly ``prep``: one spec for one flight or many."""
    ctrl, dist, replanner = _flight_parts(prep, controller)
    scn = prep.scenario
    return FlightSpec(
        controller=ctrl,
        reference=prep.trajectory,
        params=prep.params,
        duration=prep.duration,
        initial_state=initial_state,
        disturbance=dist,
        plant_dt=float(scn.sim.plant_dt),
        integrator=scn.sim.integrator,
        world=prep.world,
        goal=prep.goal,
        goal_tolerance=prep.goal_tolerance,
        controller_name=str(ctrl.name),
        replanner=replanner,
    )


def _flight_parts(
    prep: PreparedMission, controller: str | Controller | None
) -> tuple[FlownController, DisturbanceModel | None, Replanner | None]:
    """The controller (as flown), the disturbance model and the replanner of a flight of ``prep``."""
    import radarfly.control as control
    from radarfly.sim.disturbance import DisturbanceModel

    scn = prep.scenario
    if isinstance(controller, str) or controller is None:
        name = controller or scn.controller.name
        ctrl = as_flown(
            control.make_controller(name, prep.params, world=prep.world, config=prep.controller_config)
        )
    else:
        ctrl = as_flown(controller)
    rng = np.random.default_rng(prep.seed)
    replanner = None
    if prep.replan is not None and prep.is_mission and prep.world is not None:
        from radarfly.planning.replan import Replanner

        replanner = Replanner(
            scn,
            prep.world,
            prep.plan.waypoints,
            prep.trajectory,
            prep.replan,
            seed=prep.seed,
            extra_time=float(scn.sim.extra_time_s),
            max_time=float(scn.sim.max_time_s),
        )
    # a nominal disturbance section is the paper's plant: skip the model's per-step calls entirely
    dist = None if scn.disturbance.is_nominal() else DisturbanceModel.from_config(scn.disturbance, rng)
    return ctrl, dist, replanner


def _finish(prep: PreparedMission, res: FlightResult) -> FlightResult:
    """``res`` with what :func:`fly_prepared` adds: the plan, the seed and, with timed radars, encounters."""
    scn = prep.scenario
    if prep.is_mission:
        res.info["plan"] = prep.plan
    res.info["seed"] = prep.seed
    if prep.world is not None and prep.world.has_timed_radars:  # the flight reports its encounters
        from radarfly.sim.encounters import encounters, filter_a_max

        a_max = filter_a_max(prep.params, (prep.controller_config or {}).get("cbf"))
        margin = float(scn.mission.margin)
        res.info["encounters"] = encounters(prep.world, res.log, margin=margin, a_max=a_max)
    return res


def flew_with_cbf(result: FlightResult) -> bool:
    """Tell whether the flight went through a CBF safety filter (``result.info["safety_filter"]``)."""
    return bool(result.info.get("safety_filter", False))


def fly(
    scn: Scenario,
    controller: str | Controller | None = None,
    seed: int | None = None,
    *,
    trajectory: TrajectoryLike | None = None,
    world: World | None = None,
    config: dict[str, Any] | None = None,
    duration: float | None = None,
    params: VehicleParams | None = None,
    initial_state: QuadState | None = None,
    time_budget_s: float | None = None,
    plan: Plan | None = None,
    progress: Callable[[float, float], None] | None = None,
) -> FlightResult:
    """Fly a scenario: ``rf.fly(scn, controller="lpv-mpc-itasmc", seed=0) -> FlightResult``.

    :func:`prepare_mission` then :func:`fly_prepared`.

    Parameters
    ----------
    scn
        A validated :class:`~radarfly.scenario.Scenario` (vehicle, controller, disturbance, sim sections).
    controller
        A registered name (None: ``scn.controller.name``) or a controller object (read through
        :func:`radarfly.sim.as_flown`).
    seed
        Seed of the flight's random stream (disturbances, noise) and of the planner; None: ``scn.seed``.
    trajectory
        A reference with ``duration``/``sample`` (e.g. :mod:`radarfly.sim.references`); None: plan the mission
        with ``rf.plan`` and fly the planner's spline of the plan (``Plan.trajectory``).
    world
        The world for the CBF filter and the radar/terrain metrics; None: ``World.from_scenario(scn)`` for a
        mission, no world for a given ``trajectory`` without a ``plan``.
    config
        Controller settings merged over ``scn.controller``.
    duration
        Simulated time, s; None: the trajectory's duration (+ ``sim.extra_time_s`` for a mission).
    params
        The nominal vehicle; None: the reference airframe with ``scn.vehicle`` overrides.
    initial_state
        None: the trajectory's start (on it, trimmed) or hovering at the mission start.
    time_budget_s
        Planner budget (None: the scenario's).
    plan
        An ``rf.Plan`` already made for ``scn`` (e.g. one plan flown by several controllers): the flight is
        then the mission (its goal, ``sim.extra_time_s``, the scenario's world) along ``trajectory`` or, if
        None, the planner's spline of the plan.
    progress
        ``progress(t, duration)`` during the flight (see :func:`radarfly.sim.simulate`).
    """
    prep = prepare_mission(
        scn,
        seed,
        world=world,
        plan=plan,
        trajectory=trajectory,
        config=config,
        time_budget_s=time_budget_s,
        duration=duration,
        params=params,
    )
    return fly_prepared(prep, controller, initial_state=initial_state, progress=progress)


def fly_many(
    missions: Sequence[Scenario | str | Path],
    controller: str | Controller | None = "lpv-mpc-itasmc",
    seeds: Sequence[int] | None = None,
    batch: int = 64,
    *,
    trajectory: TrajectoryLike | None = None,
    world: World | None = None,
    config: dict[str, Any] | None = None,
    duration: float | None = None,
    params: VehicleParams | None = None,
    initial_state: QuadState | None = None,
    time_budget_s: float | None = None,
    plan: Plan | None = None,
) -> list[FlightResult]:
    """Fly many missions in lockstep: ``rf.fly_many(missions, controller, seeds=[...], batch=64, **kw)``.

    Each mission is prepared as :func:`fly` prepares it (``rf.fly``'s keywords apply to every mission) and
    all are flown together by :func:`radarfly.sim.batch.simulate_many`, ``batch`` flights at a time. The
    results come in input order, each equal to ``rf.fly(missions[i], controller, seeds[i], **kw)`` to 1e-9
    on every logged array, with the same status and the same metrics other than the wall-time ones.

    Parameters
    ----------
    missions
        Scenarios (or paths to scenario files).
    controller
        A registered name (None: each scenario's ``controller.name``); a controller object is not accepted
        (every flight needs its own).
    seeds
        One seed per mission (a list of the same length).
    batch
        Flights stepped together (an integer >= 1).
    trajectory, world, config, duration, params, initial_state, time_budget_s, plan
        As in :func:`fly`, for every mission.

    Raises
    ------
    TypeError
        ``seeds`` not a list of integers of the missions' length, or ``controller`` an object.
    ValueError
        ``batch`` not an integer >= 1.
    """
    from radarfly.scenario import load_scenario

    missions = list(missions)
    if seeds is None or isinstance(seeds, (str, bytes)) or not hasattr(seeds, "__len__"):
        raise TypeError(f"fly_many: seeds must be a list of {len(missions)} integers, got {seeds!r}")
    seeds = list(seeds)
    if len(seeds) != len(missions):
        raise TypeError(f"fly_many: seeds has {len(seeds)} entries for {len(missions)} missions")
    if not all(isinstance(s, (int, np.integer)) and not isinstance(s, bool) for s in seeds):
        raise TypeError(f"fly_many: seeds must be integers, got {seeds!r}")
    if not (controller is None or isinstance(controller, str)):
        raise TypeError("fly_many: controller must be a registered name or None (each flight needs its own)")
    if not (isinstance(batch, (int, np.integer)) and not isinstance(batch, bool) and batch >= 1):
        raise ValueError(f"fly_many: batch must be an integer >= 1, got {batch!r}")
    preps: list[PreparedMission] = []
    for scn, seed in zip(missions, seeds, strict=True):
        if not isinstance(scn, Scenario):
            scn = load_scenario(scn)
        prep = prepare_mission(
            scn,
            int(seed),
            world=world,
            plan=plan,
            trajectory=trajectory,
            config=config,
            time_budget_s=time_budget_s,
            duration=duration,
            params=params,
        )
        preps.append(prep)
    return fly_prepared_many(preps, controller, batch=int(batch), initial_state=initial_state)


def fly_prepared_many(
    preps: Sequence[PreparedMission],
    controller: str | None = None,
    *,
    batch: int = 64,
    initial_state: QuadState | None = None,
) -> list[FlightResult]:
    """:func:`fly_prepared` of every prepared mission, flown in lockstep (``batch`` flights at a time).

    Each result equals ``fly_prepared(prep, controller)`` to 1e-9 on every logged array, with the same
    status, metrics (other than wall time) and ``info`` (plan, seed, encounters). A mission with the online
    replanner replans alone: at its poll times the lockstep asks its own replanner with its own measured
    state, in turn with the others, and splices the new reference into its own feed
    (:func:`radarfly.sim.batch.simulate_many`).
    """
    specs = [_flight_spec(prep, controller, initial_state) for prep in preps]
    results = simulate_many(specs, batch=int(batch))
    return [_finish(p, r) for p, r in zip(preps, results, strict=True)]


__all__ = [
    "CBF_SPEED_LIMIT_PER_V_MAX",
    "PreparedMission",
    "controller_settings",
    "flew_with_cbf",
    "fly",
    "fly_many",
    "fly_prepared",
    "fly_prepared_many",
    "mission_plan",
    "prepare_mission",
]
