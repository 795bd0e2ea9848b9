"""Scenario files: TOML validated by pydantic into a typed :class:`Scenario`.

Every field, its unit and its default is documented in ``docs/scenario.md``. Bad input raises
:class:`~radarfly.errors.ScenarioError` whose ``field`` is the dotted path of the offending key
(``"radars[2].range"``) and whose message says what was expected.
"""

from __future__ import annotations

import math
import tomllib
from pathlib import Path
from typing import Annotated, Any, Literal

import numpy as np
from pydantic import ConfigDict, Field, ValidationError, field_validator, model_validator

from radarfly.errors import ScenarioError
from radarfly.interfaces import TerrainPlacement, planner_backend_names
from radarfly.scenario.base import Length, NonNegLength, PositiveLength, StrictModel
from radarfly.scenario.estimates import check_estimates
from radarfly.scenario.geo import GeoConfig, Latitude, Longitude, place_terrain, resolve_latlon
from radarfly.scenario.radar import RadarConfig, RCSConfig
from radarfly.vehicle import VehicleParams
from radarfly.vehicle.airframes import PRESET_NAMES

# the shared base and number types (scenario/base.py); _Model is this module's name for the base
_Model = StrictModel


class WorldConfig(_Model):
    """The flight volume."""

    bounds: tuple[tuple[Length, Length], tuple[Length, Length], tuple[Length, Length]]
    """[[xmin, xmax], [ymin, ymax], [zmin, zmax]], m (inertial frame, z up)."""
    earth_curvature: bool | None = None
    """4/3-Earth curvature and refraction in line of sight and range; default: on iff [geo]
    (guide: Maps and export)."""

    @field_validator("bounds")
    @classmethod
    def _ordered(cls, v: tuple[tuple[float, float], ...]) -> tuple[tuple[float, float], ...]:
        for axis, (lo, hi) in zip("xyz", v, strict=True):
            if not lo < hi:
                raise ValueError(f"{axis} range must have min < max, got [{lo}, {hi}]")
        return v

    def as_array(self) -> np.ndarray:
        """Bounds as a (3, 2) float array."""
        return np.asarray(self.bounds, dtype=float)


class Hill(_Model):
    """One Gaussian bump: height * exp(-((x-x0)^2 + (y-y0)^2) / (2 sigma^2))."""

    x: Length
    """Centre x, m."""
    y: Length
    """Centre y, m."""
    height: Annotated[float, Field(ge=-1.0e4, le=1.0e4)]
    """Peak height above the base elevation, m."""
    sigma: PositiveLength
    """Standard deviation of the bump, m."""


class TerrainConfig(_Model):
    """Terrain height field: ``flat``, ``hills`` (sum of Gaussians on a base) or ``dem`` (file)."""

    kind: Literal["flat", "hills", "dem"] = "flat"
    """Which terrain model."""
    elevation: Annotated[float, Field(ge=-1.0e4, le=1.0e4)] = 0.0
    """Base elevation, m (flat ground height; added under the hills)."""
    hills: list[Hill] = Field(default_factory=list)
    """Gaussian bumps for ``kind = "hills"``."""
    file: str | None = None
    """DEM file for ``kind = "dem"``: .npz with ``elevation``, ``dx``, ``dy`` or a GeoTIFF (needs rasterio).
    Relative paths are relative to the scenario file; the loader stores the absolute path."""
    crop: tuple[tuple[int, int], tuple[int, int]] | None = None
    """[[row0, row1], [col0, col1]] half-open cell ranges of the DEM array to use; None: all."""
    cell_size: Annotated[float, Field(gt=0.0, le=1.0e4)] | None = None
    """Metres per DEM cell; None: the file's own spacing."""
    subtract_min: bool = True
    """Shift the DEM so its lowest (cropped) cell is at 0 m."""
    resolution: PositiveLength | None = None
    """GeoTIFF only: reproject it (bilinear, any CRS) onto a local grid of this spacing, m
    (guide: Maps and export)."""
    # the [geo] origin and the x-y extent to cover, set at load (place_terrain)
    _placement: TerrainPlacement | None = None

    @model_validator(mode="after")
    def _kind_fields(self) -> TerrainConfig:
        if self.kind == "dem" and not self.file:
            raise ValueError("kind 'dem' needs 'file' (path to a .npz or GeoTIFF DEM)")
        if self.kind == "hills" and not self.hills:
            raise ValueError("kind 'hills' needs at least one entry in 'hills'")
        return self


class MissionConfig(_Model):
    """Where to go and what to keep away from."""

    start: tuple[Length, Length, NonNegLength]
    """[x, y, z above ground level], m."""
    goal: tuple[Length, Length, NonNegLength]
    """[x, y, z above ground level], m."""
    start_latlon: tuple[Latitude, Longitude, NonNegLength] | None = None
    """[lat, lon, z above ground level] (deg, deg, m) instead of start (needs [geo]; converted at load)."""
    goal_latlon: tuple[Latitude, Longitude, NonNegLength] | None = None
    """[lat, lon, z above ground level] (deg, deg, m) instead of goal (needs [geo]; converted at load)."""
    clearance: NonNegLength = 10.0
    """Minimum height above the terrain, m."""
    margin: NonNegLength = 10.0
    """Distance kept outside every radar's coverage sphere, m."""
    goal_tolerance: PositiveLength = 3.0
    """Distance to the goal at the end of the flight that counts as reached, m."""
    max_detection_probability: Annotated[float, Field(gt=0.0, lt=1.0)] | None = None
    """Largest P(seen at least once by any radar) of the route, in (0, 1); None: no limit.
    ``rf.plan`` returns the shortest route it finds whose spline, flown at its time law, stays within it."""


class PlannerConfig(_Model):
    """The global planner (exposure-field RRT* by default)."""

    backend: str = "rrtstar"
    """A registered planner backend: ``rrtstar`` (radarfly's RRT*), ``ompl`` (extra ``radarfly[ompl]``),
    ``grid`` (the reference: Dijkstra + taut string), or a name given to ``register_planner_backend``."""
    ompl_planner: Literal["RRTstar", "InformedRRTstar"] = "InformedRRTstar"
    """OMPL planner when ``backend = "ompl"``."""
    exposure_weight: Annotated[float, Field(ge=0.0, le=1.0e9)] = 0.0
    """Edge cost = length + exposure_weight x the penalty of ``cost``: m per exposure-m, or m per nat."""
    cost: Literal["length", "exposure", "risk"] = "length"
    """The penalty (guide: Planning): none, the exposure integral along the edge (m), or the
    risk -log P(unseen) of the edge's looks at ``trajectory.v_max`` (nats). A weight > 0 alone means
    "exposure"."""
    time_budget_s: Annotated[float, Field(gt=0.0, le=3600.0)] = 1.0
    """Wall-clock budget of the anytime mode (used when ``max_samples`` is not set), s: the search stops on
    the clock, so the plan depends on the machine's load (docs/guide/reproducibility.md)."""
    max_samples: Annotated[int, Field(gt=0, le=10_000_000)] | None = None
    """A work budget: the search stops after this many samples, never on the clock, and the polish runs to
    its end; the same scenario, seed and ``max_samples`` give the same plan, bit for bit, on any machine
    under any load (None: the anytime mode, ``time_budget_s``)."""
    max_wall_s: Annotated[float, Field(gt=0.0, le=1.0e5)] | None = None
    """Wall-clock ceiling of a work budget, s (None: none): past it the plan fails with
    ``BudgetCeilingError`` instead of returning a shorter search's plan."""
    max_iterations: Annotated[int, Field(gt=0, le=10_000_000)] = 200_000
    """Samples drawn at most in the anytime mode."""
    replan_max_samples: Annotated[int, Field(gt=0, le=10_000_000)] | None = 240
    """A work budget for each search of the online replanner (threats that appear or move): its first
    attempt stops after this many samples (a later, longer attempt after this many x its longer latency
    allowance / the first's) and polishes to the end, so a flight with threats is the same on any machine.
    None: the wall-clock budget of the latency allowance x ``SEARCH_SHARE`` (40 ms), load-dependent."""
    goal_bias: Annotated[float, Field(ge=0.0, lt=1.0)] = 0.05
    """Probability of sampling the goal."""
    step_size: PositiveLength = 60.0
    """Steering distance (longest new edge), m."""
    edge_resolution: Annotated[float, Field(gt=0.0, le=2.0)] = 2.0
    """Spacing of validity checks along an edge, m (at most 2 m)."""
    grid_resolution: PositiveLength = 10.0
    """Voxel size of the ``grid`` backend, m."""
    safety_band: NonNegLength = 2.0
    """Extra distance the plan keeps from every barrier (coverage spheres + margin, clearance, walls,
    ceiling), m, on top of a 0.5 m smoothing buffer: room for the CBF
    filter's robust band, so a nominal flight tracks the plan without the filter pushing it."""
    shadow_depth: NonNegLength = 6.0
    """Depth below a radar's masking ray a planned point inside its coverage keeps, m (the CBF's default
    shadow margin of 5 m plus its smooth-maximum gap)."""
    warm_start: bool = True
    """Seed RRT* with a coarse lattice search (a fast first solution); False: pure RRT* sampling."""

    @field_validator("backend")
    @classmethod
    def _registered_backend(cls, name: str) -> str:
        names = planner_backend_names()
        if name not in names:
            raise ValueError(f"unknown planner backend {name!r}; expected one of {names}")
        return name

    @model_validator(mode="before")
    @classmethod
    def _weight_alone_means_exposure(cls, data: object) -> object:
        # exposure_weight > 0 with no cost given (or "length") means the exposure cost
        if isinstance(data, dict) and data.get("cost", "length") == "length":
            weight = data.get("exposure_weight", 0.0)
            if isinstance(weight, int | float) and not isinstance(weight, bool) and weight > 0.0:
                return {**data, "cost": "exposure"}
        return data


class TrajectoryConfig(_Model):
    """Time parameterisation of the smoothed path."""

    v_max: Annotated[float, Field(gt=0.0, le=100.0)] = 8.0
    """Speed limit along the whole curve, m/s."""
    a_max: Annotated[float, Field(gt=0.0, le=100.0)] = 2.0
    """Acceleration limit along the whole curve, m/s^2."""
    yaw: Literal["velocity", "fixed"] = "fixed"
    """Yaw reference: along the horizontal velocity, or the constant ``yaw_fixed``."""
    yaw_fixed: Annotated[float, Field(ge=-10.0, le=10.0)] = 0.0
    """Yaw reference when ``yaw = "fixed"``, rad."""


class VehicleConfig(_Model):
    """Overrides of :class:`radarfly.vehicle.VehicleParams` (None: the reference airframe)."""

    mass: Annotated[float, Field(gt=0.0, le=1.0e3)] | None = None
    """Mass, kg."""
    Ixx: Annotated[float, Field(gt=0.0, le=1.0e3)] | None = None  # noqa: N815 - the field's name in the field
    """Roll moment of inertia, kg m^2."""
    Iyy: Annotated[float, Field(gt=0.0, le=1.0e3)] | None = None  # noqa: N815
    """Pitch moment of inertia, kg m^2."""
    Izz: Annotated[float, Field(gt=0.0, le=1.0e3)] | None = None  # noqa: N815
    """Yaw moment of inertia, kg m^2."""
    ct: Annotated[float, Field(gt=0.0, le=1.0)] | None = None
    """Thrust coefficient, N s^2 (thrust = ct omega^2)."""
    cq: Annotated[float, Field(gt=0.0, le=1.0)] | None = None
    """Yaw-moment coefficient, N m s^2."""
    arm: Annotated[float, Field(gt=0.0, le=10.0)] | None = None
    """Arm length (rotor to centre), m."""
    rotor_inertia: Annotated[float, Field(ge=0.0, le=1.0)] | None = None
    """Rotor + propeller inertia J_TP, kg m^2."""
    omega_min: Annotated[float, Field(ge=0.0, le=1.0e5)] | None = None
    """Lowest motor speed, rad/s."""
    omega_max: Annotated[float, Field(gt=0.0, le=1.0e5)] | None = None
    """Highest motor speed, rad/s."""
    motor_tau: Annotated[float, Field(ge=0.0, le=10.0)] | None = None
    """First-order motor time constant, s (0: no lag, the paper's model)."""
    input_delay: Annotated[float, Field(ge=0.0, le=1.0)] | None = None
    """Transport delay from command to motors, s (0: none)."""
    rcs: RCSConfig = Field(default_factory=RCSConfig)
    """Radar cross-section by aspect, m^2 (concepts: Detection); the default is a small
    quadrotor at X band."""
    frame: Literal["+", "x"] | None = None
    """Rotor layout: "+" (rotor 1 on the body x axis) or "x" (rotors at 45 degrees to it)."""
    preset: str | None = None
    """A bundled airframe (reference, crazyflie2, hummingbird, f450); the explicit fields override it."""

    @field_validator("preset")
    @classmethod
    def _known_preset(cls, v: str | None) -> str | None:
        if v is not None and v not in PRESET_NAMES:
            raise ValueError(f"unknown airframe preset {v!r}; known: {', '.join(PRESET_NAMES)}")
        return v

    def overrides(self) -> dict[str, float | str]:
        """The fields that are set, as keyword arguments of VehicleParams (the preset's name excluded)."""
        return {k: v for k, v in self.model_dump().items() if v is not None and k not in ("preset", "rcs")}


class SimConfig(_Model):
    """The closed-loop simulation."""

    plant_dt: Annotated[float, Field(gt=0.0, le=0.1)] = 0.005
    """Plant integration step, s (independent of the controller's rates)."""
    integrator: Literal["rk4", "euler"] = "rk4"
    """RK4 (default) or explicit Euler (the paper's)."""
    extra_time_s: Annotated[float, Field(ge=0.0, le=600.0)] = 3.0
    """Time flown after the trajectory ends (hover at the goal), s."""
    max_time_s: Annotated[float, Field(gt=0.0, le=1.0e5)] = 1200.0
    """Hard cap on simulated time, s."""


class DisturbanceConfig(_Model):
    """Disturbances the flight turns on; all zero by default (the paper's nominal plant)."""

    wind: tuple[float, float, float] = (0.0, 0.0, 0.0)
    """Constant wind velocity, inertial frame, m/s."""
    gust_std: Annotated[float, Field(ge=0.0, le=50.0)] = 0.0
    """Standard deviation of each gust component (first-order Gauss-Markov process), m/s."""
    gust_tau: Annotated[float, Field(gt=0.0, le=1000.0)] = 2.0
    """Correlation time of the gusts, s."""
    drag: tuple[float, float, float] = (0.0, 0.0, 0.0)
    """Linear drag coefficients on the air-relative velocity, inertial axes, N s/m."""
    force: tuple[float, float, float] = (0.0, 0.0, 0.0)
    """Constant external force, inertial frame, N."""
    mass_scale: Annotated[float, Field(gt=0.0, le=10.0)] = 1.0
    """Plant mass / controller's nominal mass."""
    inertia_scale: Annotated[float, Field(gt=0.0, le=10.0)] = 1.0
    """Plant inertia / controller's nominal inertia."""
    noise_pos_std: Annotated[float, Field(ge=0.0, le=100.0)] = 0.0
    """Position measurement noise, m (1 sigma)."""
    noise_vel_std: Annotated[float, Field(ge=0.0, le=100.0)] = 0.0
    """Velocity measurement noise, m/s (1 sigma)."""
    noise_att_std: Annotated[float, Field(ge=0.0, le=1.0)] = 0.0
    """Euler-angle measurement noise, rad (1 sigma)."""
    noise_rate_std: Annotated[float, Field(ge=0.0, le=10.0)] = 0.0
    """Body-rate measurement noise, rad/s (1 sigma)."""

    @field_validator("wind", "drag", "force")
    @classmethod
    def _finite_small(cls, v: tuple[float, float, float]) -> tuple[float, float, float]:
        if any(not math.isfinite(c) or abs(c) > 1.0e4 for c in v):
            raise ValueError(f"components must be finite and |.| <= 1e4, got {list(v)}")
        return v

    @model_validator(mode="after")
    def _drag_needed(self) -> DisturbanceConfig:
        has_wind = any(c != 0.0 for c in self.wind) or self.gust_std > 0.0
        if has_wind and all(c == 0.0 for c in self.drag):
            raise ValueError(
                "wind and gusts act through linear drag: set 'drag' > 0 (e.g. [0.25, 0.25, 0.25])"
            )
        if any(c < 0.0 for c in self.drag):
            raise ValueError(f"'drag' coefficients must be >= 0, got {list(self.drag)}")
        return self

    def is_nominal(self) -> bool:
        """True when every disturbance is off."""
        return self == DisturbanceConfig()


class ControllerConfig(_Model):
    """The controller and its settings; the other keys are checked by the controller's registered schema."""

    model_config = ConfigDict(extra="allow", allow_inf_nan=False, use_attribute_docstrings=True)

    name: str = "lpv-mpc-itasmc"
    """Registered controller name: ``lpv-mpc-itasmc``, ``pid``, ``lqr``."""


class Scenario(_Model):
    """A validated scenario. Build with :func:`load_scenario` or :meth:`from_dict`."""

    name: str = "scenario"
    """Label used in reports."""
    seed: Annotated[int, Field(ge=0, lt=2**63)] = 0
    """Seed of every random draw of a flight (disturbances, noise, planner unless overridden)."""
    world: WorldConfig
    """The flight volume (required)."""
    terrain: TerrainConfig = Field(default_factory=TerrainConfig)
    """The ground (default: flat at 0 m)."""
    radars: list[RadarConfig] = Field(min_length=1)
    """The radars, one ``[[radars]]`` table each (required, at least one)."""
    mission: MissionConfig
    """Start, goal and the distances to keep (required)."""
    planner: PlannerConfig = Field(default_factory=PlannerConfig)
    """The global planner."""
    trajectory: TrajectoryConfig = Field(default_factory=TrajectoryConfig)
    """The time-parameterised spline."""
    vehicle: VehicleConfig = Field(default_factory=VehicleConfig)
    """Airframe overrides (default: the reference airframe)."""
    controller: ControllerConfig = Field(default_factory=ControllerConfig)
    """The controller and its settings (guide: Controllers and baselines)."""
    disturbance: DisturbanceConfig = Field(default_factory=DisturbanceConfig)
    """Disturbances (default: none, the paper's nominal plant)."""
    sim: SimConfig = Field(default_factory=SimConfig)
    """The closed-loop simulation."""
    geo: GeoConfig | None = None
    """The scenario on the globe (optional; guide: Maps and export): [geo] origin = [lat_deg, lon_deg,
    alt_m]."""
    source: str | None = Field(default=None, exclude=True)
    """Path of the file this scenario came from (not a TOML key)."""

    @model_validator(mode="before")
    @classmethod
    def _latlon(cls, data: object) -> object:
        # positions given in degrees become local x, y before any field is validated (scenario/geo.py)
        return resolve_latlon(data)

    @model_validator(mode="after")
    def _names(self) -> Scenario:
        for i, r in enumerate(self.radars):
            if not r.name:
                r.name = f"R{i + 1}"
        place_terrain(self)  # a reprojected GeoTIFF learns the [geo] origin and the extent to cover
        return self

    @classmethod
    def from_dict(
        cls, data: dict[str, Any], *, base_dir: Path | None = None, check_world: bool = True
    ) -> Scenario:
        """Validate a parsed TOML document; raise :class:`ScenarioError` naming the field."""
        if not isinstance(data, dict):
            raise ScenarioError("<root>", f"expected a table, got {type(data).__name__}")
        if "source" in data:
            raise ScenarioError("source", "unknown key")
        try:
            scn = cls.model_validate(data)
        except ValidationError as exc:
            raise _to_scenario_error(exc) from None
        if scn.terrain.kind == "dem" and scn.terrain.file is not None:
            path = Path(scn.terrain.file)
            if not path.is_absolute():
                path = (base_dir or Path.cwd()) / path
            scn.terrain.file = str(path.resolve())
        if check_world:
            check_scenario_alone(scn)
            # The endpoint checks build the world, a layer above this one: imported here, not at module
            # level, so radarfly.scenario is importable (and `import radarfly` cheap) without the world layer.
            from radarfly.scenario.world_checks import check_scenario_world

            check_scenario_world(scn)
        check_controller(scn)
        return scn

    def with_updates(self, **sections: dict[str, Any] | list[dict[str, Any]]) -> Scenario:
        """A copy with some sections' keys replaced, re-validated (e.g. ``disturbance={"wind": ...}``).

        A table (dict) updates the section's keys; a list (``radars``) replaces the section.
        """
        data = self.model_dump()
        for key, upd in sections.items():
            if isinstance(upd, dict) and isinstance(data.get(key), dict):
                data[key] = {**data[key], **upd}
            else:
                data[key] = upd
        scn = Scenario.from_dict(data, check_world=True)
        scn.source = self.source
        return scn

    def start_goal_absolute(self) -> tuple[np.ndarray, np.ndarray]:
        """Start and goal with z converted from AGL to absolute height, m (needs the terrain)."""
        from radarfly.world import Terrain

        terrain = Terrain.from_config(self.terrain)
        out = []
        for p in (self.mission.start, self.mission.goal):
            x, y, agl = p
            out.append(np.array([x, y, float(terrain.height(x, y)) + agl]))
        return out[0], out[1]


def _loc_to_field(loc: tuple[int | str, ...]) -> str:
    out = ""
    for part in loc:
        if isinstance(part, int):
            out += f"[{part}]"
        else:
            # pydantic tags union/annotated branches with names like 'function-after[...]'
            if "[" in str(part) or str(part) in {"tuple", "list", "float", "int"}:
                continue
            out += ("." if out else "") + str(part)
    return out or "<root>"


def _to_scenario_error(exc: ValidationError) -> ScenarioError:
    err = exc.errors()[0]
    loc = tuple(err["loc"])
    msg = err["msg"]
    if err["type"] == "missing" and loc and isinstance(loc[-1], int):
        # a fixed-length list that is too short: name the list, not the absent element
        loc = loc[:-1]
        msg = "has too few values"
    elif err["type"] == "extra_forbidden":
        msg = "unknown key"
    elif err["type"] == "missing":
        msg = "required key is missing"
    field = _loc_to_field(loc)
    if "input" in err and err["type"] not in ("missing",):
        shown = repr(err["input"])
        if len(shown) > 60:
            shown = shown[:57] + "..."
        msg += f" (got {shown})"
    return ScenarioError(field, msg)


def check_scenario_alone(scn: Scenario) -> None:
    """Cross-field checks that need no world: radar ranges, a flyable airframe, the estimates.

    The estimates are :func:`radarfly.scenario.estimates.check_estimates`'s. A radar outside the flight
    area is legitimate (it looks in from outside) and passes.
    """
    bounds = scn.world.as_array()
    for i, r in enumerate(scn.radars):
        if r.range > 10.0 * float(np.max(bounds[:, 1] - bounds[:, 0])):
            raise ScenarioError(
                f"radars[{i}].range", f"{r.range} m is far larger than the world (check the unit)"
            )
    vehicle_params(scn)  # raises ScenarioError("vehicle", ...) for an airframe that cannot fly
    # Inputs beyond the machine's means (a DEM or voxel grid that cannot fit, a flight of hours): refused
    # here, before the world is built, naming the field and the estimate (radarfly.scenario.estimates).
    check_estimates(scn)


def check_controller(scn: Scenario) -> None:
    """Validate the ``[controller]`` table for the controller it names, by its registered schema.

    The named controller checks the common keys, ``cbf`` and its own sub-tables; a sub-table of another
    registered controller (a scenario is flown by every controller in ``radarfly compare``) is checked by
    its owner's schema; any other key is unknown (:func:`radarfly.control.validate_controller_config`).
    Raises :class:`ScenarioError` naming the full path, e.g. ``controller.mpc.horizon``.
    """
    # The control layer sits above this one: imported here, not at module level (no import cycle, and
    # radarfly.scenario stays importable without it).
    from radarfly.control import validate_controller_config

    validate_controller_config(scn.controller.name, scn.controller.model_dump(), vehicle_params(scn))


def vehicle_params(scn: Scenario) -> VehicleParams:
    """The controller's model of the vehicle: its preset (default "reference"), explicit fields over it."""
    try:
        return VehicleParams.preset(scn.vehicle.preset or "reference", **scn.vehicle.overrides())
    except ValueError as exc:
        raise ScenarioError("vehicle", str(exc).removeprefix("VehicleParams")) from None


def load_scenario(path: str | Path) -> Scenario:
    """Read and validate a scenario TOML file.

    Raises
    ------
    ScenarioError
        When the file is missing, is not valid TOML, or any field is invalid.
    """
    p = Path(path)
    if not p.is_file():
        raise ScenarioError("<file>", f"scenario file not found: {p}")
    try:
        data = tomllib.loads(p.read_text())
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError("<file>", f"not valid TOML ({exc})") from None
    except UnicodeDecodeError:
        raise ScenarioError("<file>", "not a UTF-8 text file") from None
    scn = Scenario.from_dict(data, base_dir=p.parent)
    scn.source = str(p)
    return scn
