"""The types passed between layers: the bottom of the import graph (imports only :mod:`radarfly.vehicle`).

The trajectory layer produces :class:`Reference` points through a :class:`TrajectoryLike`; the control layer
turns them into :class:`Command` s through a :class:`Controller`; the simulator flies any pair. Planning and
control both import this module and never each other.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any, Protocol, TypedDict, runtime_checkable

import numpy as np

from radarfly.vehicle import QuadState


@dataclass(frozen=True)
class Reference:
    """A point of the reference trajectory at one instant."""

    pos: np.ndarray
    """Desired position, inertial frame, m."""
    vel: np.ndarray = field(default_factory=lambda: np.zeros(3))
    """Desired velocity, inertial frame, m/s."""
    acc: np.ndarray = field(default_factory=lambda: np.zeros(3))
    """Desired acceleration (feed-forward), inertial frame, m/s^2."""
    yaw: float = 0.0
    """Desired yaw psi, rad."""
    yaw_rate: float = 0.0
    """Desired yaw rate, rad/s."""

    @classmethod
    def hover(cls, pos: np.ndarray | list[float], yaw: float = 0.0) -> Reference:
        """Hold position ``pos`` with yaw ``yaw``."""
        return cls(np.asarray(pos, dtype=float), np.zeros(3), np.zeros(3), float(yaw), 0.0)


@dataclass(frozen=True, slots=True, kw_only=True)
class Telemetry:
    """What a controller reports about one step, for the log: the fields every controller can fill.

    A controller with more to say subclasses it (:class:`radarfly.control.cascade.CascadeTelemetry`,
    :class:`radarfly.control.baselines.PidTelemetry`); readers of those fields check the subclass.
    """

    euler_ref: tuple[float, float, float] | np.ndarray | None = None
    """Attitude references (phi, theta, psi) handed to the attitude loop, rad (None: not reported)."""
    cbf_active: bool = False
    """Whether the CBF safety filter changed the desired acceleration at this step."""
    cbf_slack: float = 0.0
    """The safety filter's slack at this step (0 without a filter)."""
    cbf_infeasible: bool = False
    """Whether the safety filter's QP had no solution at this step."""


#: The record of a controller that reports nothing.
NO_TELEMETRY = Telemetry()


@dataclass
class Command:
    """What a controller asks of the vehicle at one step."""

    thrust: float
    """Collective thrust U1 wanted, before motor saturation, N."""
    moments: np.ndarray
    """Body moments (U2, U3, U4) wanted, before motor saturation, N m."""
    motor_speeds: np.ndarray
    """Motor speeds (w1..w4) after mixing and clamping to [omega_min, omega_max], rad/s."""
    info: Telemetry = NO_TELEMETRY
    """Diagnostics for the log: a :class:`Telemetry` record (attitude references, CBF slack...)."""


@runtime_checkable
class Controller(Protocol):
    """The binding contract of a controller: ``dt``, ``reset()``, ``step()``.

    Register new ones with ``register_controller``. The simulator also reads the members of
    :class:`FlownController`; a controller without them is flown through :func:`radarfly.sim.as_flown`, which
    gives them their neutral values (no name but the class's, no QP, no safety filter).
    """

    dt: float
    """Period at which :meth:`step` must be called (the inner-loop period), s."""

    def reset(self) -> None:
        """Forget all internal state (integrators, adaptive gains, previous inputs)."""

    def step(self, t: float, state: QuadState, ref: Reference) -> Command:
        """One control step at time ``t`` (s) from the measured ``state`` towards ``ref``."""
        ...


@runtime_checkable
class SafetyFilterLike(Protocol):
    """What the simulator and the reports read of a controller's safety filter."""

    def reset(self) -> None:
        """Forget the filter's state (observer, last active set)."""

    def stats(self) -> dict[str, float]:
        """Counters of the flight so far (active steps, slack steps, ...)."""
        ...


@runtime_checkable
class FlownController(Controller, Protocol):
    """Everything the simulator reads of a controller: :class:`Controller` plus its diagnostics."""

    name: str
    """The registered name (or the class name of an unregistered controller)."""
    qp_infeasible_steps: int
    """Steps whose QP (if any) was infeasible and a fallback was used; 0 for a controller without a QP."""
    safety_filter: SafetyFilterLike | None
    """The CBF safety filter the controller's commands pass through, or None."""


@runtime_checkable
class TrajectoryLike(Protocol):
    """What the simulator needs of a reference: anything with these two members can be flown."""

    @property
    def duration(self) -> float:
        """Time from the start to the end of the reference, s (it holds its last point after)."""
        ...

    def sample(self, t: float) -> Reference:
        """Return the reference at time ``t`` (s), clamped to ``[0, duration]``."""
        ...


#: The names of the planner backends a scenario may choose (``planner.backend``): the built-ins, and every
#: name :func:`radarfly.planning.register_planner_backend` adds (the runners live in the planning layer).
_PLANNER_BACKEND_NAMES: set[str] = {"rrtstar", "grid", "ompl"}


def planner_backend_names() -> list[str]:
    """The planner backends a scenario file or the CLI may name, sorted (built-in and registered)."""
    return sorted(_PLANNER_BACKEND_NAMES)


def add_planner_backend_name(name: str) -> None:
    """Let scenarios name the planner backend ``name`` (called by ``register_planner_backend``)."""
    _PLANNER_BACKEND_NAMES.add(name)


#: Many samples at once: positions (n, 3), velocities (n, 3), accelerations (n, 3), yaws (n,), yaw rates (n,).
Samples = tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]


@runtime_checkable
class ManySamples(Protocol):
    """Anything that samples a reference at many times at once."""

    def sample_many(self, ts: np.ndarray) -> Samples:
        """Return the samples at the times ``ts`` (s), each clamped to ``[0, duration]``."""
        ...


@runtime_checkable
class SampledTrajectoryLike(TrajectoryLike, ManySamples, Protocol):
    """A reference that also samples many times at once (the planner's splines and the replanner's)."""


# ---- what the layers below the scenario read of one ------------------------------------------------------
# The world layer and the scenario package's own helpers (estimates, geo placement, world checks) run on a
# validated radarfly.scenario.Scenario but sit below the module that defines it: they name it by these
# protocols, which the scenario's sections satisfy.

Span = tuple[float, float]


class ScenarioWorld(Protocol):
    """A scenario's ``[world]`` section."""

    @property
    def bounds(self) -> tuple[Span, Span, Span]:
        """[x], [y], [z] ranges, m."""
        ...

    @property
    def earth_curvature(self) -> bool | None:
        """Earth curvature in the line of sight (None: on iff ``[geo]`` is present)."""
        ...

    def as_array(self) -> np.ndarray:
        """The bounds as a (3, 2) array, m."""
        ...


class TerrainPlacement(TypedDict):
    """Where a reprojected GeoTIFF terrain is placed (set at load by the scenario)."""

    origin: tuple[float, float, float] | None
    """The ``[geo]`` origin [lat_deg, lon_deg, alt_m] (None: the raster's centre)."""
    extent: tuple[float, float, float, float]
    """The x-y extent the grid must cover (x_min, x_max, y_min, y_max), m."""


class ConfigTable(Protocol):
    """A validated scenario table: its fields as a dict."""

    def model_dump(self) -> dict[str, Any]:
        """The table as a dict."""
        ...


class ScenarioTerrain(ConfigTable, Protocol):
    """A scenario's ``[terrain]`` section (the world layer builds the terrain from it)."""

    @property
    def kind(self) -> str:
        """``flat``, ``hills`` or ``dem``."""
        ...

    @property
    def file(self) -> str | None:
        """The DEM file of a ``dem`` terrain."""
        ...

    @property
    def resolution(self) -> float | None:
        """A GeoTIFF's reprojection grid spacing, m (None: used as it is)."""
        ...

    _placement: TerrainPlacement | None
    """Where a reprojected GeoTIFF is placed (set at load)."""


class ScenarioMission(Protocol):
    """A scenario's ``[mission]`` section."""

    @property
    def start(self) -> tuple[float, float, float]:
        """[x, y, z above ground level], m."""
        ...

    @property
    def goal(self) -> tuple[float, float, float]:
        """[x, y, z above ground level], m."""
        ...

    @property
    def clearance(self) -> float:
        """Minimum height above the terrain, m."""
        ...

    @property
    def margin(self) -> float:
        """Distance kept outside every radar's coverage, m."""
        ...


class ScenarioPlanner(Protocol):
    """A scenario's ``[planner]`` section: what the resource estimates read."""

    @property
    def backend(self) -> str:
        """The planner backend's name."""
        ...

    @property
    def grid_resolution(self) -> float:
        """Voxel size of the ``grid`` backend, m."""
        ...

    @property
    def edge_resolution(self) -> float:
        """Spacing of validity checks along an edge, m."""
        ...


class ScenarioTrajectory(Protocol):
    """A scenario's ``[trajectory]`` section."""

    @property
    def v_max(self) -> float:
        """Speed limit of the time law, m/s."""
        ...


class ScenarioSim(Protocol):
    """A scenario's ``[sim]`` section."""

    @property
    def plant_dt(self) -> float:
        """The plant's integration step, s."""
        ...

    @property
    def extra_time_s(self) -> float:
        """Flight time after the trajectory's end, s."""
        ...

    @property
    def max_time_s(self) -> float:
        """Longest flight, s."""
        ...


class ScenarioRadar(ConfigTable, Protocol):
    """One ``[[radars]]`` table (the world layer builds the radar from it)."""

    @property
    def position(self) -> Span:
        """[x, y] of the mast, m."""
        ...


class ScenarioGeo(Protocol):
    """A scenario's ``[geo]`` section."""

    @property
    def origin(self) -> tuple[float, float, float]:
        """[lat_deg, lon_deg, alt_m] of the local frame's origin."""
        ...


class ScenarioVehicle(Protocol):
    """A scenario's ``[vehicle]`` section: the cross-section the radars see."""

    @property
    def rcs(self) -> ConfigTable | None:
        """The ``[vehicle.rcs]`` table (read by :func:`radarfly.world.looks.rcs_from_config`)."""
        ...


class ScenarioController(ConfigTable, Protocol):
    """A scenario's ``[controller]`` table."""


class ScenarioLike(Protocol):
    """What the layers below :mod:`radarfly.scenario` read of a validated scenario."""

    @property
    def world(self) -> ScenarioWorld:
        """``[world]``."""
        ...

    @property
    def terrain(self) -> ScenarioTerrain:
        """``[terrain]``."""
        ...

    @property
    def radars(self) -> Sequence[ScenarioRadar]:
        """``[[radars]]``."""
        ...

    @property
    def mission(self) -> ScenarioMission:
        """``[mission]``."""
        ...

    @property
    def planner(self) -> ScenarioPlanner:
        """``[planner]``."""
        ...

    @property
    def trajectory(self) -> ScenarioTrajectory:
        """``[trajectory]``."""
        ...

    @property
    def sim(self) -> ScenarioSim:
        """``[sim]``."""
        ...

    @property
    def vehicle(self) -> ScenarioVehicle:
        """``[vehicle]``."""
        ...

    @property
    def controller(self) -> ScenarioController:
        """``[controller]``."""
        ...

    @property
    def geo(self) -> ScenarioGeo | None:
        """``[geo]``, or None."""
        ...


__all__ = [
    "NO_TELEMETRY",
    "Command",
    "Controller",
    "FlownController",
    "ManySamples",
    "Reference",
    "SafetyFilterLike",
    "SampledTrajectoryLike",
    "ScenarioLike",
    "Samples",
    "Telemetry",
    "TrajectoryLike",
    "add_planner_backend_name",
    "planner_backend_names",
]
