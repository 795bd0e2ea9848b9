"""Settings of the CBF safety filter (``[controller.cbf]``) and the acceleration polytope they imply.

:class:`CBFConfig` validates every field when built (:class:`~radarfly.errors.ScenarioError` naming
``controller.cbf.<key>``); :func:`acceleration_limits` turns it and the airframe into the polytope of
admissible desired accelerations. The filter itself is :mod:`radarfly.control.cbf`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from typing import Any

from radarfly.control.cbf.barriers import AccelerationLimits
from radarfly.errors import ScenarioError
from radarfly.vehicle import VehicleParams

#: Fields whose None means "derived" (k1, k2: ``rate``; thrust_accel_min: from the airframe).
_OPTIONAL = frozenset({"k1", "k2", "thrust_accel_min"})


# typed fields with docstrings (the project's dataclass style): alike in shape only
@dataclass(frozen=True)
class CBFConfig:
    """Settings of the safety filter: the scenario's ``[controller.cbf]`` table plus the mission's margins."""

    enabled: bool = True
    """Filter on (False: :meth:`SafetyFilter.filter` returns v_nom untouched)."""
    margin: float = 10.0
    """Distance kept outside every radar's coverage sphere, m (the mission's ``margin``)."""
    clearance: float = 10.0
    """Minimum height above the terrain, m (the mission's ``clearance``)."""
    rate: float = 1.0
    """Critical-damping pole of the exponential CBF, 1/s: k1 = k2 = rate unless k1, k2 are given."""
    k1: float | None = None
    """Class-K gain of the first order, 1/s (alpha1(h) = k1 h); None: ``rate``."""
    k2: float | None = None
    """Class-K gain of the second order, 1/s; None: ``rate``."""
    accel_error_bound: float = 1.5
    """Robustness term: bound on |flown acceleration - filtered v| the rows tolerate, m/s^2 (measured)."""
    tilt_max_deg: float = 35.0
    """Largest tilt the filter may ask for, deg."""
    thrust_max_fraction: float = 0.9
    """Fraction of U1_max (all motors at omega_max) the filter may ask for (headroom for the moments)."""
    thrust_accel_min: float | None = None
    """Smallest specific thrust v3 + g the filter may ask for, m/s^2; None: max(U1_min/m, 0.25 g)."""
    tilt_facets: int = 8
    """Planes approximating the tilt cone (inscribed polygon)."""
    lookahead: float | str = "auto"
    """Radars whose keep-out sphere is farther than this enter no QP, m; "auto": the distance beyond which
    no admissible acceleration can violate the radar's row at the current speed (exact)."""
    refresh_distance: float = 20.0
    """Distance flown before the radar candidate list is rebuilt, m."""
    speed_max: float = 20.0
    """Speed used to size the candidate lists and shadow tables, m/s (faster flight rebuilds them)."""
    terrain_masking: bool = True
    """Credit terrain shadows: a radar only needs avoiding where it has line of sight."""
    shadow_margin: float = 5.0
    """Depth kept below a radar's masking ray when inside its sphere, m."""
    smooth_max_sharpness: float = 1.0
    """k of the log-sum-exp maximum of sphere and shadow barriers, 1/m (error <= ln 2 / k, conservative)."""
    shadow_grid_step: float = 2.0
    """Node spacing of the grids the masking-ray heights are resampled on, m."""
    bounds_margin: float = 0.0
    """Distance kept inside the world bounds (walls, floor, ceiling), m."""
    speed_limit: float = 15.0
    """Largest speed the filter lets the vehicle reach, m/s (keeps sliding along a barrier bounded)."""
    speed_rate: float = 5.0
    """Class-K gain of the speed-limit row (relative degree 1), 1/s."""
    terrain_slack_weight: float = 1.0e9
    """Weight of the squared slack on the terrain rows when the QP is infeasible (the heaviest: they soften
    last), per (m/s^2)^2; the objective |v - v_nom|^2 is at most ~2500 (m/s^2)^2 (v_nom is first clipped
    into the limit polytope), so these weights make the relaxation practically lexicographic."""
    radar_slack_weight: float = 1.0e6
    """Weight of the squared slack on the radar rows (soften before the terrain)."""
    bounds_slack_weight: float = 1.0e3
    """Weight of the squared slack on the bound and speed rows (soften first: never being detected outranks
    staying inside the flight volume)."""
    disturbance_observer: bool = True
    """Write every row on the acceleration the vehicle will fly, ``v + d_hat``, with ``d_hat`` the matched
    disturbance estimated from the measured velocity (False: on v itself, the paper's filter)."""
    observer_tau: float = 1.0
    """Time constant of the observer's low-pass filter, s."""
    observer_bound: float = 4.9
    """Largest |d_hat| the observer reports, m/s^2 (0.5 g, the IT-ASMC's design bound)."""
    time_varying: bool = True
    """Carry a moving radar's velocity in its barrier's time derivative (issue 13; False: the ablation that
    places the sphere where the radar is at each step, as if it stood still)."""

    def __post_init__(self) -> None:
        # every field checked (and ints made floats) when built, however it is built
        for f in fields(self):
            value = getattr(self, f.name)
            if value is None and f.name in _OPTIONAL:
                continue
            object.__setattr__(self, f.name, check_value(f.name, value))

    @classmethod
    def from_dict(cls, cfg: dict[str, Any] | None) -> CBFConfig:
        """Validate a ``[controller.cbf]`` table; :class:`ScenarioError` names ``controller.cbf.<key>``."""
        cfg = dict(cfg or {})
        known = {f.name for f in fields(cls)}
        for key in cfg:
            if key not in known:
                raise ScenarioError(f"controller.cbf.{key}", f"unknown key; expected one of {sorted(known)}")
        return cls(**cfg)

    @property
    def gains(self) -> tuple[float, float]:
        """(k1, k2), 1/s."""
        return (self.k1 if self.k1 is not None else self.rate, self.k2 if self.k2 is not None else self.rate)


#: Range of each numeric key: key -> (kind, lower bound, lower inclusive, upper bound).
RULES: dict[str, tuple[str, float, bool, float]] = {
    "margin": ("float", 0.0, True, 1e5),
    "clearance": ("float", 0.0, True, 1e5),
    "rate": ("float", 0.0, False, 100.0),
    "k1": ("float", 0.0, False, 100.0),
    "k2": ("float", 0.0, False, 100.0),
    "accel_error_bound": ("float", 0.0, True, 50.0),
    "tilt_max_deg": ("float", 0.0, False, 80.0),
    "thrust_max_fraction": ("float", 0.0, False, 1.0),
    "thrust_accel_min": ("float", 0.0, False, 100.0),
    "tilt_facets": ("int", 4, True, 64),
    "refresh_distance": ("float", 0.0, False, 1e5),
    "speed_max": ("float", 0.0, False, 500.0),
    "shadow_margin": ("float", 0.0, True, 1e4),
    "smooth_max_sharpness": ("float", 0.0, False, 100.0),
    "shadow_grid_step": ("float", 0.0, False, 100.0),
    "bounds_margin": ("float", 0.0, True, 1e4),
    "speed_limit": ("float", 0.0, False, 500.0),
    "speed_rate": ("float", 0.0, False, 100.0),
    "terrain_slack_weight": ("float", 0.0, False, 1e12),
    "radar_slack_weight": ("float", 0.0, False, 1e12),
    "bounds_slack_weight": ("float", 0.0, False, 1e12),
    "observer_tau": ("float", 0.0, False, 1e4),
    "observer_bound": ("float", 0.0, True, 100.0),
}


def check_value(key: str, value: Any) -> Any:
    """One validated config value (ScenarioError naming ``controller.cbf.<key>`` otherwise)."""
    field = f"controller.cbf.{key}"
    if key in ("enabled", "terrain_masking", "disturbance_observer", "time_varying"):
        if not isinstance(value, bool):
            raise ScenarioError(field, f"must be true or false, got {value!r}")
        return value
    if key == "lookahead" and value == "auto":
        return value
    kind, lo, lo_incl, hi = RULES.get(key, ("float", 0.0, False, 1e5))
    if isinstance(value, bool) or not isinstance(value, int | float):
        expected = '"auto" or a number' if key == "lookahead" else "a number"
        raise ScenarioError(field, f"must be {expected}, got {value!r}")
    if kind == "int" and not isinstance(value, int):
        raise ScenarioError(field, f"must be an integer, got {value!r}")
    ok_lo = value >= lo if lo_incl else value > lo
    if not (math.isfinite(value) and ok_lo and value <= hi):
        bound = ">=" if lo_incl else ">"
        raise ScenarioError(field, f"must be a finite number {bound} {lo:g} and <= {hi:g}, got {value!r}")
    return int(value) if kind == "int" else float(value)


def acceleration_limits(params: VehicleParams, cfg: CBFConfig) -> AccelerationLimits:
    """Build the acceleration polytope from the vehicle's thrust bounds and the configured tilt.

    Raises ScenarioError ``controller.cbf.thrust_max_fraction`` when the limits leave no polytope that holds
    hover (a rule that needs the airframe, checked at load by the controllers' schemas).
    """
    (u1_min, *_), (u1_max, *_) = params.input_bounds()
    g = params.g
    accel_min = cfg.thrust_accel_min
    if accel_min is None:
        accel_min = max(u1_min / params.mass, 0.25 * g)
    accel_max = cfg.thrust_max_fraction * u1_max / params.mass
    if accel_max * math.cos(math.radians(cfg.tilt_max_deg)) <= max(accel_min, g):
        raise ScenarioError(
            "controller.cbf.thrust_max_fraction",
            f"thrust_max_fraction x U1_max/m x cos(tilt_max) = "
            f"{accel_max * math.cos(math.radians(cfg.tilt_max_deg)):.2f} m/s^2 must exceed both g and "
            f"thrust_accel_min ({accel_min:.2f} m/s^2)",
        )
    return AccelerationLimits.build(
        tilt_max_deg=cfg.tilt_max_deg, accel_min=accel_min, accel_max=accel_max, g=g, n_facets=cfg.tilt_facets
    )


__all__ = ["RULES", "CBFConfig", "acceleration_limits", "check_value"]
