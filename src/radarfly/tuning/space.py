"""What ``radarfly tune`` varies: each controller's design knobs, their bounds, their ``[controller]`` keys.

A :class:`TuningSpace` maps a point ``x`` (one float per knob, inside its bounds) to the sub-tables of the
controller's ``[controller]`` table; the table is then built and checked by the controller's own settings
schema (:func:`radarfly.control.make_controller`), so the optimiser never sees a key the schema would refuse.

The knobs (decisions, ``docs/control.md`` section "Tuning"):

* ``lpv-mpc-itasmc``: ``position.bandwidth`` (rad/s; the IT-ASMC gains follow it by their design rules), the
  boundary-layer ratio ``Phi / Phi_design`` (``position.boundary_layer``; the IT-ASMC ratio that decides
  how much of the law acts as sliding mode) and ``log10 q`` of the MPC's attitude weight (``mpc.q``, the
  same on the three axes, against the increment weight ``r``: the attitude loop's bandwidth);
* ``pid`` and ``lqr``: their position and attitude bandwidths (``<table>.bandwidth_position``,
  ``<table>.bandwidth_attitude``).

Each knob's start (``default``) is the untuned design, so the optimiser's first candidate is the controller
as it flies without tuning.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from radarfly.control.config import CommonConfig, design_bandwidths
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


def _cascade_space(params: VehicleParams, base: dict[str, Any]) -> TuningSpace:
    from radarfly.control.position import ITASMCGains  # the cascade's own design rules

    common = CommonConfig.from_dict(base, params)
    bw = design_bandwidths(params, common)
    q0 = float(dict(base.get("mpc", {})).get("q", (10.0,) * 3)[0])
    knobs = (
        Knob("position.bandwidth", 0.5 * bw.position, 2.0 * bw.position, bw.position),
        Knob("boundary_layer ratio", 0.25, 4.0, 1.0),
        Knob("log10 mpc.q", 0.0, 3.0, _clip(math.log10(q0), 0.0, 3.0)),
    )

    def to_table(x: tuple[float, ...]) -> dict[str, Any]:
        omega, ratio, log_q = (float(v) for v in x)
        phi = ITASMCGains.design(omega, params, common.tilt_max, common.outer_dt).phi
        q = round(10.0**log_q, 6)
        return {
            "position": {"bandwidth": round(omega, 6), "boundary_layer": round(ratio * phi, 6)},
            "mpc": {"q": [q, q, q]},
        }

    return TuningSpace("lpv-mpc-itasmc", knobs, to_table)


def _baseline_space(name: str, params: VehicleParams, base: dict[str, Any]) -> TuningSpace:
    bw = design_bandwidths(params, CommonConfig.from_dict(base, params))
    knobs = (
        Knob(f"{name}.bandwidth_position", 0.5 * bw.position, 3.0 * bw.position, bw.position),
        Knob(f"{name}.bandwidth_attitude", 0.5 * bw.attitude, 2.0 * bw.attitude, bw.attitude),
    )

    def to_table(x: tuple[float, ...]) -> dict[str, Any]:
        return {
            name: {"bandwidth_position": round(float(x[0]), 6), "bandwidth_attitude": round(float(x[1]), 6)}
        }

    return TuningSpace(name, knobs, to_table)


#: Controllers ``radarfly tune`` knows the design knobs of.
TUNABLE = ("lpv-mpc-itasmc", "pid", "lqr")


def tuning_space(controller: str, params: VehicleParams, base: dict[str, Any] | None = None) -> TuningSpace:
    """The knobs of ``controller`` on the airframe ``params`` at the rates of the ``base`` table.

    Raises ``ScenarioError("--controller")`` for a controller without a tuning space.
    """
    base = dict(base or {})
    if controller == "lpv-mpc-itasmc":
        return _cascade_space(params, base)
    if controller in ("pid", "lqr"):
        return _baseline_space(controller, params, base)
    raise ScenarioError(
        "--controller", f"no tuning space for {controller!r}; expected one of {list(TUNABLE)}"
    )


__all__ = ["TUNABLE", "Knob", "TuningSpace", "tuning_space"]
