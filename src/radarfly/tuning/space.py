"""What ``radarfly tune`` varies: each controller's design knobs, their bounds, their ``[controller]`` keys.

A :class:`TuningSpace` maps a point ``x`` (one float per knob, inside its bounds) to the sub-tables of the
controller's ``[controller]`` table; the table is then built and checked by the controller's own settings
schema (:func:`radarfly.control.make_controller`), so the optimiser never sees a key the schema would refuse.

The knobs (decisions, ``docs/control.md`` section "Tuning") are ratios to the controller's derived design,
and they are written as such, so a tuned table keeps the design's airframe scaling and its lag/delay derating
(a point tuned at ``motor_tau = 0`` is derated like the design on a lagged airframe):

* ``lpv-mpc-itasmc``: ``position.bandwidth_scale`` (the position bandwidth over the derived one; the
  IT-ASMC gains follow it by their design rules), ``position.boundary_layer_scale`` (``Phi / Phi_design``:
  the IT-ASMC ratio that decides how much of the law acts as sliding mode; both resolved by
  :func:`radarfly.control.gains.relative.resolve_relative`) and ``log10 q`` of the MPC's attitude weight
  (``mpc.q``, the same on the three axes, against the increment weight ``r``: already a ratio, the attitude
  loop's bandwidth follows the airframe's ``sqrt(U_max / I)``);
* ``pid`` and ``lqr``: their position and attitude bandwidths over the derived ones
  (``<table>.bandwidth_position_scale``, ``<table>.bandwidth_attitude_scale``,
  :class:`radarfly.control.config.BaselineConfig`).

Each knob's start (``default``) is the untuned design, so the optimiser's first candidate is the controller
as it flies without tuning.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from radarfly.errors import ScenarioError
from radarfly.vehicle import VehicleParams


@dataclass(frozen=True)
class Knob:
    """One tuned design parameter."""

    name: str
    """Label (progress, the written file's comments)."""
    lo: float
    """Lower bound."""
    hi: float
    """Upper bound."""
    default: float
    """The untuned design's value (clipped into the bounds)."""


@dataclass(frozen=True)
class TuningSpace:
    """A controller's knobs and the map from a point to its ``[controller]`` sub-tables."""

    controller: str
    """Registered controller name."""
    knobs: tuple[Knob, ...]
    """The design parameters, in the order of ``x``."""
    to_table: Callable[[tuple[float, ...]], dict[str, Any]]
    """``x -> {sub-table: {key: value}}`` (the tuned keys only)."""

    @property
    def bounds(self) -> list[tuple[float, float]]:
        """``[(lo, hi), ...]`` for scipy.optimize."""
        return [(k.lo, k.hi) for k in self.knobs]

    @property
    def default(self) -> tuple[float, ...]:
        """The untuned point."""
        return tuple(k.default for k in self.knobs)


def _clip(v: float, lo: float, hi: float) -> float:
    return min(max(v, lo), hi)


def _cascade_space(base: dict[str, Any]) -> TuningSpace:
    q0 = float(dict(base.get("mpc", {})).get("q", (10.0,) * 3)[0])
    knobs = (
        Knob("position.bandwidth_scale", 0.5, 2.0, 1.0),
        Knob("position.boundary_layer_scale", 0.25, 4.0, 1.0),
        Knob("log10 mpc.q", 0.0, 3.0, _clip(math.log10(q0), 0.0, 3.0)),
    )

    def to_table(x: tuple[float, ...]) -> dict[str, Any]:
        scale, ratio, log_q = (float(v) for v in x)
        q = round(10.0**log_q, 6)
        return {
            "position": {"bandwidth_scale": round(scale, 6), "boundary_layer_scale": round(ratio, 6)},
            "mpc": {"q": [q, q, q]},
        }

    return TuningSpace("lpv-mpc-itasmc", knobs, to_table)


def _baseline_space(name: str) -> TuningSpace:
    knobs = (
        Knob(f"{name}.bandwidth_position_scale", 0.5, 3.0, 1.0),
        Knob(f"{name}.bandwidth_attitude_scale", 0.5, 2.0, 1.0),
    )

    def to_table(x: tuple[float, ...]) -> dict[str, Any]:
        return {
            name: {
                "bandwidth_position_scale": round(float(x[0]), 6),
                "bandwidth_attitude_scale": round(float(x[1]), 6),
            }
        }

    return TuningSpace(name, knobs, to_table)


#: The absolute key each tuned ratio stands for: an absolute key of the base table would win over the knob
#: (:func:`radarfly.control.gains.relative.resolve_relative`, ``BaselineConfig.bandwidths``), so
#: :func:`radarfly.tuning.optimise.tune` drops it from the base before the tuned keys go on top.
ABSOLUTE_OF = {
    "bandwidth_scale": "bandwidth",
    "boundary_layer_scale": "boundary_layer",
    "bandwidth_position_scale": "bandwidth_position",
    "bandwidth_attitude_scale": "bandwidth_attitude",
}


#: Controllers ``radarfly tune`` knows the design knobs of.
TUNABLE = ("lpv-mpc-itasmc", "pid", "lqr")


def tuning_space(controller: str, params: VehicleParams, base: dict[str, Any] | None = None) -> TuningSpace:
    """The knobs of ``controller`` for the airframe ``params`` and the ``base`` table (its ``mpc.q``).

    The knobs are ratios to the derived design, so neither their bounds nor their start depend on the
    airframe ``params`` (kept in the signature: the design they are ratios to is the airframe's).

    Raises ``ScenarioError("--controller")`` for a controller without a tuning space.
    """
    base = dict(base or {})
    if controller == "lpv-mpc-itasmc":
        return _cascade_space(base)
    if controller in ("pid", "lqr"):
        return _baseline_space(controller)
    raise ScenarioError(
        "--controller", f"no tuning space for {controller!r}; expected one of {list(TUNABLE)}"
    )


__all__ = ["ABSOLUTE_OF", "TUNABLE", "Knob", "TuningSpace", "tuning_space"]
