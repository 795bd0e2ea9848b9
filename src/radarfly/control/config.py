"""Controller configuration shared by the cascade and the baselines: rates, presets, limits, bandwidths.

A controller's ``config`` is the scenario's ``[controller]`` table as a dict. Every controller accepts the
same top-level keys (so one scenario can be flown with any controller): the keys below and the sub-table of
every registered controller. Each controller's registered schema
(:class:`~radarfly.control.ControllerSettings`) checks the common keys, ``cbf`` and its own sub-tables; a
sub-table of another controller is checked by its owner's schema
(:func:`radarfly.control.validate_controller_config`):

=================  ==============================================================================  =========
key                meaning                                                                          default
=================  ==============================================================================  =========
``name``           registered controller name (consumed by the scenario / ``make_controller``)        --
``preset``         ``"default"`` (fast rates) or ``"paper"`` (the teaching example's rates/weights)   default
``dt``             inner (attitude) period = ``ctrl.dt``, s                                          0.01
``outer_divisor``  the position loop runs every ``outer_divisor`` inner steps                         2
``tilt_max_deg``   largest tilt (angle between body z and inertial z) the outer loop commands, deg    35 [#]
``min_lift_acc``   lower bound of ``v3 + g`` (commanded vertical specific force), m/s^2              0.1 g
``position_error_max``  clamp of the position error the position laws see, m (a large step becomes a
                   bounded-speed approach instead of a saturated overshoot)               g tan(tilt)/w^2
``position``       sub-table of the cascade's FL + IT-ASMC law (``position.ITASMCGains``)
``mpc``            sub-table of the LPV-MPC attitude loop (``radarfly.control.mpc.MPCConfig``)
``cbf``            sub-table of the CBF safety filter (``radarfly.control.cbf.config.CBFConfig``)
``pid``, ``lqr``   sub-tables of the baselines (:class:`BaselineConfig`)
=================  ==============================================================================  =========

[#] or less on an airframe whose thrust cannot hold altitude at 35 degrees (:func:`default_tilt_max_deg`).

The ``paper`` preset sets ``dt = 0.1`` s and ``outer_divisor = 4`` (position loop every 0.4 s), the
teaching example's rates; explicit keys override a preset's values.

Bandwidths (:func:`design_bandwidths`) are derived from :class:`~radarfly.vehicle.VehicleParams` and the
rates, never tuned for one airframe; the cascade and both baselines use the same ones, so their comparison
is fair.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

from radarfly.control.cbf.config import CBFConfig, acceleration_limits
from radarfly.control.registry import owned_tables
from radarfly.errors import ScenarioError
from radarfly.vehicle import VehicleParams

if TYPE_CHECKING:
    from radarfly.control.cbf.filter import SafetyFilter
    from radarfly.world.world import World

#: Top-level keys every controller accepts (with the sub-tables of controllers registered from outside).
COMMON_KEYS = frozenset(
    {
        "name",
        "preset",
        "dt",
        "outer_divisor",
        "tilt_max_deg",
        "min_lift_acc",
        "position_error_max",
        "position",
        "mpc",
        "cbf",
        "pid",
        "lqr",
    }
)

#: Rates of each preset: inner period (s) and outer divisor.
PRESETS: dict[str, dict[str, float | int]] = {
    "default": {"dt": 0.01, "outer_divisor": 2},
    "paper": {"dt": 0.1, "outer_divisor": 4},
}

#: Least thrust margin a controller is built for: ``T_max >= MIN_THRUST_MARGIN m g`` (below it the thrust
#: left over at hover cannot hold altitude at more than ~33 degrees of tilt nor climb at 0.2 g) and
#: ``T_min <= m g / MIN_THRUST_MARGIN`` (the idle thrust must leave as much room to descend and to take
#: thrust off a rotor). Physical limits, the same for every controller (:func:`check_airframe`).
MIN_THRUST_MARGIN = 1.2

#: Attitude bandwidth rule: the angular acceleration a tilt-sized attitude error asks for,
#: ``omega_att^2 * tilt_max``, is at most this fraction of the moment authority ``U2_max / Ixx``.
ATTITUDE_AUTHORITY_FRACTION = 0.5
#: Sampling rule: a loop's bandwidth is at most ``2 pi / (SAMPLES_PER_PERIOD * period)``, i.e. at least
#: this many samples per closed-loop period.
SAMPLES_PER_PERIOD = 10.0
#: Time-scale separation of the cascade: position bandwidth = attitude bandwidth / this.
TIMESCALE_SEPARATION = 5.0
#: The position bandwidth is at most 1 / (this x the mean zero-order-hold delay of the two loops).
HOLD_DELAY_FACTOR = 8.0


#: The smallest non-zero size of a controller setting: below it no gain, weight or bandwidth means anything,
#: and the designs built from it underflow (a gain of zero, a Riccati equation without a finite solution).
SMALLEST_SETTING = 1.0e-12


def number(
    value: object, key: str, *, lo: float | None = None, hi: float | None = None, lo_open: bool = True
) -> float:
    """Return ``value`` as a finite float within bounds, else raise ``ScenarioError("controller.<key>")``."""
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ScenarioError(f"controller.{key}", f"must be a number, got {value!r}")
    v = float(value)
    if not math.isfinite(v):
        raise ScenarioError(f"controller.{key}", f"must be finite, got {value!r}")
    if 0.0 < abs(v) < SMALLEST_SETTING:
        raise ScenarioError(
            f"controller.{key}", f"must be 0 or at least {SMALLEST_SETTING:g} in size, got {value!r}"
        )
    if lo is not None and (v <= lo if lo_open else v < lo):
        raise ScenarioError(f"controller.{key}", f"must be {'>' if lo_open else '>='} {lo}, got {value!r}")
    if hi is not None and v > hi:
        raise ScenarioError(f"controller.{key}", f"must be <= {hi}, got {value!r}")
    return v


def sub_table(cfg: dict[str, Any], key: str) -> dict[str, Any]:
    """``cfg[key]`` as a dict (missing: empty); a non-table value is a :class:`ScenarioError`."""
    val = cfg.get(key, {})
    if val is None:
        return {}
    if not isinstance(val, dict):
        raise ScenarioError(f"controller.{key}", f"must be a table, got {type(val).__name__}")
    return dict(val)


def check_keys(table: dict[str, Any], allowed: set[str] | frozenset[str], prefix: str) -> None:
    """Reject unknown keys: ``ScenarioError("<prefix>.<key>", "unknown key ...")``."""
    for key in table:
        if key not in allowed:
            raise ScenarioError(f"{prefix}.{key}", f"unknown key; expected one of {sorted(allowed)}")


def check_airframe(params: VehicleParams) -> None:
    """Refuse, naming the physical reason, an airframe no controller can fly (:data:`MIN_THRUST_MARGIN`).

    Raises ``ScenarioError("vehicle", ...)``: thrust-to-weight ``4 ct w_max^2 / (m g)`` below the margin,
    or idle thrust ``4 ct w_min^2`` above ``m g`` / margin. Everything else (any hover point in the motor
    range, ``omega_min = 0``, either frame, any mass) is flown with settings derived from the airframe.
    """
    weight = params.hover_thrust
    t_max, t_min = 4.0 * params.ct * params.omega_max**2, 4.0 * params.ct * params.omega_min**2
    if t_max < MIN_THRUST_MARGIN * weight:
        raise ScenarioError(
            "vehicle",
            f"thrust-to-weight {t_max / weight:.2f} is below {MIN_THRUST_MARGIN}: no thrust left at hover "
            "to tilt and hold altitude (raise omega_max or ct, or lower the mass)",
        )
    if MIN_THRUST_MARGIN * t_min > weight:
        raise ScenarioError(
            "vehicle",
            f"idle thrust 4 ct omega_min^2 = {t_min:.3g} N is {t_min / weight:.2f} of the weight, above "
            f"1/{MIN_THRUST_MARGIN}: no room below hover to descend or take thrust off a rotor "
            "(lower omega_min)",
        )


#: Default tilt limit, deg (:func:`default_tilt_max_deg`).
TILT_MAX_DEG = 35.0


def default_tilt_max_deg(params: VehicleParams) -> float:
    """The default ``tilt_max_deg``: 35 degrees, or less where the thrust cannot hold altitude at 35.

    The safety filter keeps ``thrust_max_fraction`` (0.9) of the thrust: at tilt ``t`` it holds altitude
    while ``0.9 T_max cos(t) > m g``. The default is ``min(35, acos(1.05 m g / (0.9 T_max)))``: 5 % of
    vertical thrust to spare at the limit. Only airframes with thrust-to-weight below 1.43 get less than 35
    (1.2: 13.6 degrees); the reference airframe (3.3) keeps 35.
    """
    t_max = 4.0 * params.ct * params.omega_max**2
    ratio = 1.05 * params.hover_thrust / (CBFConfig().thrust_max_fraction * t_max)
    return min(TILT_MAX_DEG, math.degrees(math.acos(min(1.0, ratio))))


@dataclass(frozen=True)
class CommonConfig:
    """The validated top-level controller settings."""

    preset: str = "default"
    """``"default"`` or ``"paper"``."""
    dt: float = 0.01
    """Inner-loop (attitude) period, s; the controller's ``dt``."""
    outer_divisor: int = 2
    """Position-loop period = ``outer_divisor * dt``."""
    tilt_max_deg: float = 35.0
    """Tilt limit of the commanded attitude, deg."""
    min_lift_acc: float | None = None
    """Lower bound of ``v3 + g``, m/s^2; None: ``0.1 g`` (set by :meth:`from_dict`)."""
    position_error_max: float | None = None
    """Clamp of |position error| fed to the position laws, m; None: ``g tan(tilt_max) / omega_pos^2``, the
    error whose proportional demand alone is the tilt-limited acceleration (:func:`position_error_limit`)."""
    position: dict[str, Any] = field(default_factory=dict)
    """The cascade's position-loop sub-table (validated by the position module)."""
    mpc: dict[str, Any] = field(default_factory=dict)
    """The LPV-MPC sub-table (validated by ``MPCConfig.from_dict``)."""
    cbf: dict[str, Any] = field(default_factory=dict)
    """The safety-filter sub-table."""
    pid: dict[str, Any] = field(default_factory=dict)
    """The PID baseline's sub-table."""
    lqr: dict[str, Any] = field(default_factory=dict)
    """The LQR baseline's sub-table."""

    @property
    def outer_dt(self) -> float:
        """Position-loop period, s."""
        return self.dt * self.outer_divisor

    @property
    def tilt_max(self) -> float:
        """Tilt limit, rad."""
        return math.radians(self.tilt_max_deg)

    @classmethod
    def from_dict(cls, cfg: dict[str, Any] | None, params: VehicleParams) -> CommonConfig:
        """Validate the top-level keys of a ``[controller]`` table (sub-tables: checked by their owners)."""
        cfg = dict(cfg or {})
        check_airframe(params)
        check_keys(cfg, COMMON_KEYS | owned_tables().keys(), "controller")
        preset = cfg.get("preset", "default")
        if preset not in PRESETS:
            raise ScenarioError("controller.preset", f"must be one of {sorted(PRESETS)}, got {preset!r}")
        base = PRESETS[preset]
        dt = number(cfg.get("dt", base["dt"]), "dt", lo=0.0, hi=1.0)
        div_raw = cfg.get("outer_divisor", base["outer_divisor"])
        if isinstance(div_raw, bool) or not isinstance(div_raw, int) or not 1 <= div_raw <= 1000:
            raise ScenarioError(
                "controller.outer_divisor", f"must be an integer in [1, 1000], got {div_raw!r}"
            )
        tilt = number(cfg.get("tilt_max_deg", default_tilt_max_deg(params)), "tilt_max_deg", lo=0.0, hi=80.0)
        lift = number(cfg.get("min_lift_acc", 0.1 * params.g), "min_lift_acc", lo=0.0, hi=params.g)
        emax_raw = cfg.get("position_error_max")
        emax = None if emax_raw is None else number(emax_raw, "position_error_max", lo=0.0, hi=1.0e6)
        return cls(
            preset=str(preset),
            dt=dt,
            outer_divisor=int(div_raw),
            tilt_max_deg=tilt,
            min_lift_acc=lift,
            position_error_max=emax,
            position=sub_table(cfg, "position"),
            mpc=sub_table(cfg, "mpc"),
            cbf=sub_table(cfg, "cbf"),
            pid=sub_table(cfg, "pid"),
            lqr=sub_table(cfg, "lqr"),
        )


@dataclass(frozen=True)
class Bandwidths:
    """Closed-loop design bandwidths shared by every controller, rad/s."""

    attitude: float
    """Attitude loop (roll, pitch)."""
    yaw: float
    """Yaw loop."""
    position: float
    """Position loop (per axis, after feedback linearisation)."""


def design_bandwidths(params: VehicleParams, common: CommonConfig) -> Bandwidths:
    """Bandwidths derived from the airframe and the rates (documented in ``docs/control.md``).

    * attitude: ``omega_att = min(sqrt(f * alpha_max / tilt_max), 2 pi / (10 dt))`` where
      ``alpha_max = min(U2_max / Ixx, U3_max / Iyy)`` is the angular-acceleration authority and ``f = 0.5``:
      a tilt-sized error then asks for at most half the available moment;
    * yaw: the same rule with ``U4_max / Izz`` and a tilt-sized yaw error;
    * position: ``omega_pos = min(omega_att / 5, 2 pi / (10 outer_dt), 1 / (8 tau_hold))`` (time-scale
      separation 5), ``tau_hold = (outer_dt + dt) / 2`` the mean delay of the two zero-order holds: only
      binding at slow rates (the ``paper`` preset: 0.5 rad/s, where a faster loop was measured to oscillate).

    For the reference airframe at the default rates: attitude 15.1 rad/s, yaw 7.3 rad/s, position 3.02 rad/s.
    """
    _, hi = params.input_bounds()
    alpha_rp = min(hi[1] / params.Ixx, hi[2] / params.Iyy)
    alpha_yaw = hi[3] / params.Izz
    tilt = common.tilt_max
    sample_limit = 2.0 * math.pi / (SAMPLES_PER_PERIOD * common.dt)
    att = min(math.sqrt(ATTITUDE_AUTHORITY_FRACTION * alpha_rp / tilt), sample_limit)
    yaw = min(math.sqrt(ATTITUDE_AUTHORITY_FRACTION * alpha_yaw / tilt), sample_limit)
    hold_delay = 0.5 * (common.outer_dt + common.dt)
    pos = min(
        att / TIMESCALE_SEPARATION,
        2.0 * math.pi / (SAMPLES_PER_PERIOD * common.outer_dt),
        1.0 / (HOLD_DELAY_FACTOR * hold_delay),
    )
    return Bandwidths(attitude=att, yaw=yaw, position=pos)


def position_error_limit(params: VehicleParams, common: CommonConfig, omega_pos: float) -> float:
    """Return the position-error clamp, m: ``position_error_max`` or ``g tan(tilt_max) / omega_pos^2``."""
    if common.position_error_max is not None:
        return common.position_error_max
    return params.g * math.tan(common.tilt_max) / (omega_pos * omega_pos)


def clamp_error(e: tuple[float, float, float], limit: float) -> tuple[tuple[float, float, float], bool]:
    """``e`` scaled to norm ``limit`` when longer (direction kept); and whether it was clamped."""
    n = math.sqrt(e[0] * e[0] + e[1] * e[1] + e[2] * e[2])
    if n <= limit:
        return e, False
    f = limit / n
    return (e[0] * f, e[1] * f, e[2] * f), True


def cbf_config(params: VehicleParams, common: CommonConfig) -> CBFConfig:
    """Return the validated ``[controller.cbf]`` table (ScenarioError ``controller.cbf.<key>`` otherwise).

    Its tilt limit defaults to the controller's ``tilt_max_deg`` (the filter never asks for an acceleration
    the inversion would clip); its thrust and tilt limits must leave the airframe ``params`` an
    acceleration polytope.
    """
    table = dict(common.cbf)
    table.setdefault("tilt_max_deg", common.tilt_max_deg)
    cfg = CBFConfig.from_dict(table)
    acceleration_limits(params, cfg)
    return cfg


def make_safety_filter(
    world: World | None, params: VehicleParams, common: CommonConfig
) -> SafetyFilter | None:
    """Build the CBF safety filter every controller puts on its desired acceleration, or None.

    None without a world or with ``controller.cbf.enabled = false``; the table is validated either way
    (:func:`cbf_config`).
    """
    cfg = cbf_config(params, common)
    if world is None or not cfg.enabled:
        return None
    from radarfly.control.cbf import SafetyFilter  # imported only when a world asks for it

    return SafetyFilter(world, params, cfg)


#: The bandwidth keys of the baselines' sub-tables, each absolute (rad/s) or as ``<key>_scale``: a ratio to
#: the controller's own derived design (after its lag/delay derating), so a tuned ratio keeps the airframe
#: scaling and the derating (``radarfly tune`` writes ratios; docs/control.md, section 11).
BANDWIDTH_KEYS = ("bandwidth_position", "bandwidth_attitude", "bandwidth_yaw")
#: Largest bandwidth ratio accepted (the tuner's bounds are 0.5-3).
MAX_BANDWIDTH_SCALE = 100.0
_SCALED = frozenset(BANDWIDTH_KEYS) | {f"{k}_scale" for k in BANDWIDTH_KEYS}
#: Keys of the baselines' sub-tables.
BASELINE_KEYS: dict[str, frozenset[str]] = {
    "pid": _SCALED,
    "lqr": _SCALED | {"integral"},
}


@dataclass(frozen=True)
class BaselineConfig:
    """A baseline's sub-table, ``[controller.pid]`` or ``[controller.lqr]``, validated when built."""

    table: str = "pid"
    """Which sub-table (``"pid"`` or ``"lqr"``): the prefix of the fields in errors."""
    bandwidth_position: float | None = None
    """Position bandwidth, rad/s, in (0, 1e3]; None: :func:`design_bandwidths`."""
    bandwidth_attitude: float | None = None
    """Roll/pitch bandwidth, rad/s, in (0, 1e4]; None: derived."""
    bandwidth_yaw: float | None = None
    """Yaw bandwidth, rad/s, in (0, 1e4]; None: derived."""
    bandwidth_position_scale: float | None = None
    """Position bandwidth as a ratio to the derived one, in (0, 100]; ``bandwidth_position`` wins over it."""
    bandwidth_attitude_scale: float | None = None
    """Roll/pitch bandwidth as a ratio to the derived one; ``bandwidth_attitude`` wins over it."""
    bandwidth_yaw_scale: float | None = None
    """Yaw bandwidth as a ratio to the derived one; ``bandwidth_yaw`` wins over it."""
    integral: bool = True
    """``lqr`` only: integral states on x, y, z."""

    def __post_init__(self) -> None:
        if self.table not in BASELINE_KEYS:
            raise ScenarioError("controller", f"no baseline sub-table {self.table!r}")
        for key, hi in (
            ("bandwidth_position", 1.0e3),
            ("bandwidth_attitude", 1.0e4),
            ("bandwidth_yaw", 1.0e4),
        ):
            for name, top in ((key, hi), (f"{key}_scale", MAX_BANDWIDTH_SCALE)):
                value = getattr(self, name)
                if value is not None:
                    object.__setattr__(self, name, number(value, f"{self.table}.{name}", lo=0.0, hi=top))
        if not isinstance(self.integral, bool):
            raise ScenarioError(
                f"controller.{self.table}.integral", f"must be true or false, got {self.integral!r}"
            )

    @classmethod
    def from_dict(cls, table: str, values: dict[str, Any]) -> BaselineConfig:
        """Validate the sub-table ``values`` of the baseline ``table`` (unknown keys are errors)."""
        check_keys(values, BASELINE_KEYS[table], f"controller.{table}")
        return cls(table, **values)

    def bandwidths(self, derived: Bandwidths) -> tuple[float, float, float]:
        """(position, attitude, yaw) bandwidths, rad/s: each override, else its ratio times ``derived``'s.

        Without either, ``derived``'s: the caller's own design (derated for lag/delay where it derates).
        """
        pairs = (
            (self.bandwidth_position, self.bandwidth_position_scale, derived.position),
            (self.bandwidth_attitude, self.bandwidth_attitude_scale, derived.attitude),
            (self.bandwidth_yaw, self.bandwidth_yaw_scale, derived.yaw),
        )
        out = [
            value if value is not None else base if scale is None else scale * base
            for value, scale, base in pairs
        ]
        return (out[0], out[1], out[2])


def wrap_angle(a: float) -> float:
    """Wrap ``a`` (rad) to [-pi, pi)."""
    return (a + math.pi) % (2.0 * math.pi) - math.pi
