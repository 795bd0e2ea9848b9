"""Can the airframe fly the mission's trajectory limits: the tilt and thrust they need against those it has.

``radarfly check`` prints :meth:`Feasibility.lines`. The trajectory may accelerate at ``a_max`` in any
direction while flying at up to ``v_max`` (:class:`radarfly.scenario.TrajectoryConfig`); the disturbance's
drag acts on the air-relative speed ``v_max + |wind|`` and its constant force adds to the demand. The plant
mass is the vehicle's times ``disturbance.mass_scale``.

* horizontal: the specific force ``a_h = a_max + (drag_h (v_max + |wind|) + |F_h|) / m`` is produced by
  tilting the thrust; holding altitude needs the tilt ``atan(a_h / g)`` and the thrust ``m sqrt(g^2 +
  a_h^2)``;
* vertical: climbing at ``a_max`` against drag needs ``m (g + a_max) + drag_z (v_max + |wind|) + F_down``;
* available: the thrust ``4 ct omega_max^2`` and the tilt ``min(tilt_max, acos(m g / T_max))``, the
  controller's limit or the steepest tilt at which the thrust still holds altitude, whichever is lower.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Protocol

from radarfly.control.config import CommonConfig
from radarfly.control.gains import resolve_gains
from radarfly.vehicle import VehicleParams


@dataclass(frozen=True)
class Feasibility:
    """The demand of a trajectory's limits on an airframe and what the airframe has."""

    tilt_needed_deg: float
    """Tilt that produces the horizontal specific force at constant altitude, deg."""
    tilt_available_deg: float
    """``min(tilt_max, acos(m g / T_max))``, deg."""
    tilt_limited_by: str
    """``"controller"`` (tilt_max_deg) or ``"thrust"``."""
    thrust_needed: float
    """Largest thrust the limits ask for (horizontal at tilt, or the climb), N."""
    thrust_available: float
    """``4 ct omega_max^2``, N."""
    weight: float
    """Weight of the plant (mass scale included), N."""

    @property
    def tilt_ok(self) -> bool:
        """Whether the tilt needed is within the tilt available."""
        return self.tilt_needed_deg <= self.tilt_available_deg

    @property
    def thrust_ok(self) -> bool:
        """Whether the thrust needed is within the thrust available."""
        return self.thrust_needed <= self.thrust_available

    def lines(self) -> list[tuple[str, str]]:
        """Rows (item, value) for ``radarfly check``: one for the tilt, one for the thrust."""
        tilt = "ok" if self.tilt_ok else "NOT flyable: lower trajectory.a_max or v_max"
        thrust = "ok" if self.thrust_ok else "NOT flyable: lower trajectory.a_max or the drag"
        return [
            (
                "tilt needed / available [deg]",
                f"{self.tilt_needed_deg:.1f} / {self.tilt_available_deg:.1f} "
                f"(limited by the {self.tilt_limited_by}): {tilt}",
            ),
            (
                "thrust needed / available [N]",
                f"{self.thrust_needed:.3g} / {self.thrust_available:.3g} "
                f"(thrust-to-weight {self.thrust_available / self.weight:.2f}): {thrust}",
            ),
        ]


def feasibility(
    params: VehicleParams,
    v_max: float,
    a_max: float,
    tilt_max_deg: float,
    *,
    drag: tuple[float, float, float] = (0.0, 0.0, 0.0),
    wind: tuple[float, float, float] = (0.0, 0.0, 0.0),
    force: tuple[float, float, float] = (0.0, 0.0, 0.0),
    mass_scale: float = 1.0,
) -> Feasibility:
    """The demand of ``v_max`` (m/s) and ``a_max`` (m/s^2) on ``params`` (see the module docstring)."""
    g = params.g
    mass = params.mass * mass_scale
    weight = mass * g
    v_air = v_max + math.sqrt(sum(w * w for w in wind))
    a_h = a_max + (max(drag[0], drag[1]) * v_air + math.hypot(force[0], force[1])) / mass
    t_horizontal = mass * math.hypot(g, a_h)
    t_climb = mass * (g + a_max) + drag[2] * v_air + max(0.0, -force[2])
    t_max = 4.0 * params.ct * params.omega_max**2
    tilt_thrust = math.degrees(math.acos(min(1.0, weight / t_max)))
    limited = "controller" if tilt_max_deg <= tilt_thrust else "thrust"
    return Feasibility(
        tilt_needed_deg=math.degrees(math.atan2(a_h, g)),
        tilt_available_deg=min(tilt_max_deg, tilt_thrust),
        tilt_limited_by=limited,
        thrust_needed=max(t_horizontal, t_climb),
        thrust_available=t_max,
        weight=weight,
    )


class DisturbanceTable(Protocol):
    """What :func:`mission_feasibility` reads of a scenario's ``[disturbance]`` table."""

    @property
    def drag(self) -> tuple[float, float, float]:
        """Linear drag coefficients, N s/m."""
        ...

    @property
    def wind(self) -> tuple[float, float, float]:
        """Constant wind velocity, m/s."""
        ...

    @property
    def force(self) -> tuple[float, float, float]:
        """Constant external force, N."""
        ...

    @property
    def mass_scale(self) -> float:
        """The plant's mass over the nominal mass."""
        ...


def mission_feasibility(
    params: VehicleParams,
    controller: dict[str, Any],
    v_max: float,
    a_max: float,
    disturbance: DisturbanceTable,
) -> Feasibility:
    """:func:`feasibility` of a scenario's ``[controller]`` table (its tilt_max_deg) and trajectory limits.

    ``disturbance`` is the ``[disturbance]`` table (drag, wind, force, mass_scale; any object with those).
    """
    name = str(controller.get("name", "lpv-mpc-itasmc"))
    # a `gains = "<preset>"` key expanded first, as make_controller does (control/gains)
    table = resolve_gains(name, dict(controller))
    tilt = CommonConfig.from_dict(table, params).tilt_max_deg
    return feasibility(
        params,
        v_max,
        a_max,
        tilt,
        drag=disturbance.drag,
        wind=disturbance.wind,
        force=disturbance.force,
        mass_scale=float(disturbance.mass_scale),
    )
