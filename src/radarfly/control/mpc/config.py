"""Settings of the LPV-MPC attitude loop: :class:`MPCConfig` (validated when built), presets, ``from_dict``.

Every bad value raises :class:`radarfly.errors.ScenarioError` naming the field (``controller.mpc.<field>``),
whether it comes from a scenario table (:meth:`MPCConfig.from_dict`) or from Python (``MPCConfig(...)``
checks itself in ``__post_init__``). What each weight means is in :mod:`radarfly.control.mpc.spec`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields, replace
from typing import Any, Literal

from radarfly.errors import ScenarioError
from radarfly.vehicle import VehicleParams

Vec3 = tuple[float, float, float]

#: Largest weight q, s or r accepted, and smallest r: the Riccati terminal cost is solved on every airframe,
#: dt and scaling within these (tested at the corners).
WEIGHT_MAX = 1.0e6
WEIGHT_MIN_R = 1.0e-6
#: Smallest non-zero tracking weight (q, s): below it the Riccati terminal cost has no finite solution.
WEIGHT_MIN_QS = 1.0e-9


@dataclass(frozen=True)
class MPCConfig:
    """Settings of :class:`AttitudeMPC`; build from a scenario table with :meth:`from_dict`.

    With ``weight_scaling="vehicle"`` the weights are dimensionless (see
    :func:`radarfly.control.mpc.spec.cost_weights`): ``Q = diag(q)`` per rad^2 of attitude error and
    ``R_i = r_i (tau_i / dt)^2 / Umax_i^2`` per (N m)^2 of increment, ``tau_i = sqrt(I_i / Umax_i)`` the
    axis' attitude time constant; with ``"none"`` they are used as given (the teaching example's raw numbers).
    """

    horizon: int | None = None
    """Prediction horizon N, steps (never shrinks, eq. (19)); None: derived from the airframe,
    :func:`derived_horizon` (4 on the reference airframe; see :meth:`steps`)."""
    dt: float = 0.01
    """Sampling period Ts of the inner loop, s."""
    q: Vec3 = (10.0, 10.0, 10.0)
    """Stage weight on the (roll, pitch, yaw) error, eq. (19) ``Q``."""
    s: Vec3 | None = None
    """Terminal weight on the (roll, pitch, yaw) error ``Q_f``; None: the discrete Riccati terminal cost."""
    terminal_target: Literal["trim", "zero"] = "trim"
    """What the Riccati terminal cost penalises the augmented state around: ``trim`` (the reference's trim
    trajectory at step N: reference angles, reference Euler rates and the steady-state moments ``u_ss``
    that hold them) or ``zero`` (reference angles, zero rates, zero moments: the former formulation,
    biased in a turn)."""
    r: Vec3 = (1.0, 1.0, 1.0)
    """Weight on the increments (dU2, dU3, dU4), eq. (19) ``R``."""
    du_max: Vec3 | None = None
    """Bound on |du| per step, N m; None: twice the moment bound (never binding, implied by the box)."""
    discretisation: Literal["zoh", "euler"] = "zoh"
    """Zero-order hold (exact for inputs held over Ts) or forward Euler (the paper's eq. (17))."""
    kinematics: Literal["exact", "small_angle"] = "exact"
    """Euler-angle model of eq. (17): exact Z-Y-X kinematics in A, B(sigma), or the paper's phi''=p'."""
    weight_scaling: Literal["vehicle", "none"] = "vehicle"
    """Scale Q, S, R from the vehicle parameters (dimensionless weights) or use them raw."""
    moment_constraint: Literal["motors", "box"] = "motors"
    """``motors``: the exact motor-speed set at the commanded U1; ``box``: ``input_bounds()`` of U2..U4."""
    moment_reserve: float | None = None
    """Fraction of the squared-speed span kept for moments when U1 is near its limits (``motors`` only);
    None: derived from the airframe, :func:`derived_moment_reserve` (see :meth:`reserve`)."""
    warm_start: bool = True
    """Start DAQP from the previous step's active set (shifted by one step)."""
    max_iter: int = 200
    """DAQP iteration limit per step."""

    def __post_init__(self) -> None:
        _validate(self)

    @classmethod
    def preset(cls, name: str = "default") -> MPCConfig:
        """Return the preset ``"default"`` (100 Hz, ZOH, Riccati terminal) or ``"paper"``.

        ``paper`` (the teaching example): Ts = 0.1 s, N = 4, Q = 10 I, S = 20 I, R = 10 I raw, forward
        Euler, small-angle kinematics, box bounds.
        """
        if name == "default":
            return cls()
        if name == "paper":
            return cls(
                horizon=4,
                dt=0.1,
                q=(10.0, 10.0, 10.0),
                s=(20.0, 20.0, 20.0),
                r=(10.0, 10.0, 10.0),
                du_max=None,
                discretisation="euler",
                kinematics="small_angle",
                weight_scaling="none",
                moment_constraint="box",
            )
        raise ScenarioError("controller.mpc.preset", f"unknown preset {name!r}; expected 'default', 'paper'")

    @classmethod
    def from_dict(
        cls, d: dict[str, Any] | None, params: VehicleParams | None = None, preset: str = "default"
    ) -> MPCConfig:
        """Build from the scenario's ``[controller.mpc]`` table, over the preset (``d["preset"]`` wins).

        Raises
        ------
        ScenarioError
            ``controller.mpc.<key>`` for an unknown key or a bad value.
        """
        d = dict(d or {})
        base = cls.preset(str(d.pop("preset", preset)))
        known = {f.name for f in fields(cls)}
        for key in d:
            if key not in known:
                raise ScenarioError(f"controller.mpc.{key}", f"unknown key; expected one of {sorted(known)}")
        values: dict[str, Any] = {key: _coerce(key, value) for key, value in d.items()}
        cfg = replace(base, **values)
        if params is not None:
            cfg.check_vehicle(params)
        return cfg

    def steps(self, params: VehicleParams) -> int:
        """The horizon in use on ``params``: ``horizon`` if set, else the airframe's own."""
        return derived_horizon(params, self) if self.horizon is None else int(self.horizon)

    def reserve(self, params: VehicleParams) -> float:
        """The moment reserve in use on ``params``: ``moment_reserve`` if set, else the airframe's own."""
        return derived_moment_reserve(params) if self.moment_reserve is None else float(self.moment_reserve)

    def check_vehicle(self, params: VehicleParams) -> None:
        """Raise ScenarioError if ``moment_reserve`` leaves no thrust range that contains hover.

        The derived reserve (None) always leaves one: it is a share of the headroom at hover.
        """
        if self.moment_constraint != "motors":
            return
        lo2, hi2 = params.omega_min**2, params.omega_max**2
        hover2 = params.hover_speed**2
        reserve = self.reserve(params)
        margin = reserve * (hi2 - lo2)
        if not lo2 + margin < hover2 < hi2 - margin:
            raise ScenarioError(
                "controller.mpc.moment_reserve",
                f"{reserve} of the squared-speed span leaves no moment authority at hover (hover "
                f"speed {params.hover_speed:.1f} rad/s in [{params.omega_min:.1f}, {params.omega_max:.1f}]; "
                f"unset it for the airframe's own, {derived_moment_reserve(params):.3g})",
            )


#: Share of the squared-speed headroom at hover (on the tighter side) that the derived reserve keeps.
RESERVE_HEADROOM_SHARE = 1.0 / 3.0


def hover_headroom(params: VehicleParams) -> float:
    """Squared-speed headroom at hover on the tighter side, as a share of the span, in (0, 0.5].

    ``h = (w_hover^2 - w_min^2) / (w_max^2 - w_min^2)``; returns ``min(h, 1 - h)``: how far every motor can
    move from hover, down or up, before one of them reaches its limit. With ``omega_min = 0`` it is
    ``min(1 / TW, 1 - 1 / TW)``, TW the thrust-to-weight ratio.
    """
    lo2, hi2 = params.omega_min**2, params.omega_max**2
    h = (params.hover_speed**2 - lo2) / (hi2 - lo2)
    return min(h, 1.0 - h)


def derived_moment_reserve(params: VehicleParams) -> float:
    """The default ``moment_reserve``: :data:`RESERVE_HEADROOM_SHARE` of :func:`hover_headroom`.

    The clamp of ``U1/(4 ct)`` into ``[w_min^2 + r span, w_max^2 - r span]`` then always contains hover,
    wherever hover sits in the motor range (any thrust-to-weight, ``omega_min = 0`` included), and keeps at
    least a third of the hover headroom for moments when the thrust command runs to a limit. For the
    reference airframe (hover at 29 % of the span) it is 0.097; for a thrust-to-weight 10 airframe with
    ``omega_min = 0``, 0.033.
    """
    return RESERVE_HEADROOM_SHARE * hover_headroom(params)


#: The shortest derived horizon, steps: the teaching example's N = 4 (the reference airframe keeps it).
HORIZON_MIN = 4
#: Share of the slowest axis' closed-loop time constant that the derived horizon covers. Measured, not
#: derived (docs/attitude_mpc.md, section "The horizon"): the F450 preset needs N dt >= 0.37 T (horizon 10
#: at its 13.6 ms motor lag; 9 tracks 5.8-8.8 cm, 6 diverges), and the reference airframe keeps N = 4 up to
#: 0.47 T; 0.4 lies in that band.
HORIZON_SHARE = 0.4


def closed_loop_time_constants(params: VehicleParams, cfg: MPCConfig) -> tuple[float, float, float]:
    """The (roll, pitch, yaw) closed-loop time constants ``1 / w_i`` (s) of the MPC's cost on ``params``.

    At sigma = 0 each axis is a triple integrator (angle, rate, moment; the increments are the input). With
    the ``vehicle`` scaling of :func:`radarfly.control.mpc.spec.cost_weights` (``tau_i = sqrt(I_i / Umax_i)``,
    ``R_i = r_i (tau_i / dt)^2 / Umax_i^2``) its dimensionless form in time ``t / tau_i`` and moment rate
    ``v = tau_i (du/dt) / Umax_i`` has the cost ``q_i e^2 + r_i v^2``, whose LQ optimum places the poles on
    the Butterworth pattern of radius ``(q_i / r_i)^(1/6)``: ``w_i = (q_i / r_i)^(1/6) / tau_i``. It matches
    the poles of the discrete Riccati loop at 100 Hz to 0.5 % (tests/test_attitude_mpc.py); with
    ``weight_scaling = "none"`` the raw ``r`` is first turned into its dimensionless equivalent. An axis
    with ``q_i = 0`` has no tracking loop: 0.
    """
    umax = params.input_bounds()[1][1:]
    out = []
    for inertia, bound, q, r in zip(params.inertia, umax, cfg.q, cfg.r, strict=True):
        tau = math.sqrt(float(inertia) / float(bound))
        if cfg.weight_scaling != "vehicle":  # raw R = r: the dimensionless r is R Umax^2 (dt / tau)^2
            r = r * float(bound) ** 2 * (cfg.dt / tau) ** 2
        out.append(0.0 if q <= 0.0 else tau * (r / q) ** (1.0 / 6.0))
    return (out[0], out[1], out[2])


def derived_horizon(params: VehicleParams, cfg: MPCConfig) -> int:
    """The default horizon, steps: ``max(4, ceil(0.4 T / dt))``, T the slowest closed-loop time constant.

    ``T = max_i (r_i / q_i)^(1/6) sqrt(I_i / Umax_i)`` (:func:`closed_loop_time_constants`): the attitude
    loop the cost (19) makes of this airframe, whose slowest axis (the yaw on every preset) sets it. Why the
    horizon must cover a share of T although the Riccati terminal cost is the infinite-horizon cost-to-go:
    that cost is solved at sigma = 0, where the axes decouple; tilted, the exact kinematics couple the
    roll/pitch moments into the yaw angle (``psi' = (q sin phi + r cos phi) / cos theta``), and on an airframe
    whose yaw authority is small against its roll/pitch authority (the F450's is 1/25) a short horizon spends
    pitch moment on yaw at a cost the decoupled terminal cost does not see: a roll/pitch oscillation grows.
    A horizon covering :data:`HORIZON_SHARE` of T leaves the coupled stage costs in charge. Reference
    airframe 4 (T = 84 ms), F450 10 (T = 243 ms); at most 100 (the field's bound).
    """
    slowest = max(closed_loop_time_constants(params, cfg))
    if slowest <= 0.0:
        return HORIZON_MIN
    return min(100, max(HORIZON_MIN, math.ceil(HORIZON_SHARE * slowest / cfg.dt - 1e-9)))


def _coerce(key: str, value: object) -> object:
    """Turn TOML values (lists) into the field types; bad types raise ScenarioError naming the key."""
    if key in ("q", "s", "r", "du_max"):
        if value is None and key in ("s", "du_max"):
            return None
        if isinstance(value, int | float) and not isinstance(value, bool):
            value = (value, value, value)
        if not isinstance(value, list | tuple) or len(value) != 3:
            raise ScenarioError(f"controller.mpc.{key}", f"must be 3 numbers (roll, pitch, yaw), got {value}")
        if any(isinstance(v, bool) or not isinstance(v, int | float) for v in value):
            raise ScenarioError(f"controller.mpc.{key}", f"must be 3 numbers, got {value!r}")
        return tuple(float(v) for v in value)
    if key in ("horizon", "max_iter"):
        if isinstance(value, bool) or not isinstance(value, int):
            raise ScenarioError(f"controller.mpc.{key}", f"must be an integer, got {value!r}")
        return value
    if key in ("dt", "moment_reserve"):
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise ScenarioError(f"controller.mpc.{key}", f"must be a number, got {value!r}")
        return float(value)
    if key == "warm_start" and not isinstance(value, bool):
        raise ScenarioError("controller.mpc.warm_start", f"must be true or false, got {value!r}")
    return value


def _validate(cfg: MPCConfig) -> None:
    """Check every field; raise ScenarioError ``controller.mpc.<field>`` with what was expected."""

    def bad(key: str, msg: str) -> ScenarioError:
        return ScenarioError(f"controller.mpc.{key}", msg)

    if cfg.horizon is not None and (
        isinstance(cfg.horizon, bool) or not isinstance(cfg.horizon, int) or not 1 <= cfg.horizon <= 100
    ):
        raise bad("horizon", f"must be an integer in [1, 100], got {cfg.horizon!r}")
    if not (isinstance(cfg.dt, float | int) and math.isfinite(cfg.dt) and 0.0 < cfg.dt <= 1.0):
        raise bad("dt", f"must be a number in (0, 1] s, got {cfg.dt!r}")
    for key, strict in (("q", False), ("s", False), ("r", True), ("du_max", True)):
        v = getattr(cfg, key)
        if v is None and key in ("s", "du_max"):
            continue
        ok = isinstance(v, tuple) and len(v) == 3
        ok = ok and all(isinstance(c, float | int) and math.isfinite(c) for c in v)
        if not ok or any(c < 0.0 or (strict and c == 0.0) for c in v):
            need = "> 0" if strict else ">= 0"
            raise bad(key, f"must be 3 finite numbers {need} (roll, pitch, yaw), got {v!r}")
        # the weights are dimensionless (or the teaching example's O(10) raw numbers): beyond these bounds
        # the Riccati terminal cost of spec.cost_weights becomes ill-posed (r = 1e12 fails to solve)
        if key in ("q", "s") and any(0.0 < c < WEIGHT_MIN_QS for c in v):
            raise bad(key, f"weights must be 0 or at least {WEIGHT_MIN_QS:g} (roll, pitch, yaw), got {v!r}")
        if key != "du_max" and any(c > WEIGHT_MAX or (key == "r" and c < WEIGHT_MIN_R) for c in v):
            need = f"in [{WEIGHT_MIN_R:g}, {WEIGHT_MAX:g}]" if key == "r" else f"<= {WEIGHT_MAX:g}"
            raise bad(key, f"weights must be {need} (roll, pitch, yaw), got {v!r}")
    if not any(c > 0.0 for c in cfg.q) and (cfg.s is None or not any(c > 0.0 for c in cfg.s)):
        raise bad("q", "q and s are all zero: nothing to track")
    if cfg.terminal_target not in ("trim", "zero"):
        raise bad("terminal_target", f"must be 'trim' or 'zero', got {cfg.terminal_target!r}")
    if cfg.discretisation not in ("zoh", "euler"):
        raise bad("discretisation", f"must be 'zoh' or 'euler', got {cfg.discretisation!r}")
    if cfg.kinematics not in ("exact", "small_angle"):
        raise bad("kinematics", f"must be 'exact' or 'small_angle', got {cfg.kinematics!r}")
    if cfg.weight_scaling not in ("vehicle", "none"):
        raise bad("weight_scaling", f"must be 'vehicle' or 'none', got {cfg.weight_scaling!r}")
    if cfg.moment_constraint not in ("motors", "box"):
        raise bad("moment_constraint", f"must be 'motors' or 'box', got {cfg.moment_constraint!r}")
    if cfg.moment_reserve is not None and not (
        isinstance(cfg.moment_reserve, float | int) and 0.0 < cfg.moment_reserve <= 0.5
    ):
        raise bad("moment_reserve", f"must be a number in (0, 0.5] or unset, got {cfg.moment_reserve!r}")
    if not isinstance(cfg.warm_start, bool):
        raise bad("warm_start", f"must be a bool, got {cfg.warm_start!r}")
    if isinstance(cfg.max_iter, bool) or not isinstance(cfg.max_iter, int) or cfg.max_iter < 1:
        raise bad("max_iter", f"must be an integer >= 1, got {cfg.max_iter!r}")


__all__ = [
    "MPCConfig",
    "closed_loop_time_constants",
    "derived_horizon",
    "derived_moment_reserve",
    "hover_headroom",
]
