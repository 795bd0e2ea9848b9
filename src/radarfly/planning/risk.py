"""The planner on risk (``planner.cost = "risk"``): ``-log P(unseen)`` integrated along the edges.

One look of radar k at a point adds the risk ``-log(1 - Pd_k)`` (additive over looks and radars, so a path's
total is ``-log`` of the probability that no radar ever sees the vehicle). The radar looks ``1 / T_k`` times
a second (``scan_period`` T_k; a continuous look, T = 0, once per control step,
:func:`continuous_look_period`: an additive upper bound, since a flight's ``detection_probability`` takes a
continuous look as one correlated look, P = max Pd, which does not add along a path), and the vehicle flies at
the trajectory's speed ``v`` (``trajectory.v_max``, the cruise speed of the time law), so the risk per metre
of path is

    rho(p) = sum_k  -log(1 - Pd_k(p)) / (T_k v),

and an edge's risk is ``int rho ds`` (trapezoid rule on the checker's exposure samples, 5 m), the looks
spread uniformly in time (an expectation over the unknown scan phase). Pd is the radar's exact look model
(:func:`radarfly.world.looks.look_model`) for the vehicle's mean cross-section (the attitude is unknown
while planning), zero where the terrain masks the radar and beyond its exposure cut-off: the same kernel as
the exposure (:meth:`ValidityChecker.radar_values`). The edge cost is
``length + planner.exposure_weight x risk`` (m per nat). The hard constraints are unchanged: no plan enters
a radar's visible coverage whatever the cost.

Where the time law slows down (turns, the start and the goal), the vehicle spends longer than ``ds / v``:
the planner's risk is then a lower bound of the flight's. The flown probability is the flight's metric.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from radarfly.errors import ScenarioError
from radarfly.planning.validity import EdgeCost, ValidityChecker
from radarfly.world.looks import look_model

if TYPE_CHECKING:
    from radarfly.scenario import Scenario

#: The controller period of a scenario that sets neither ``controller.dt`` nor ``controller.preset``, s
#: (:data:`radarfly.control.config.PRESETS` ``"default"``; a test checks they agree).
DEFAULT_CONTROL_DT = 0.01
#: ``controller.preset = "paper"``'s period, s (:data:`radarfly.control.config.PRESETS`).
PAPER_CONTROL_DT = 0.1


def continuous_look_period(scn: Scenario) -> float:
    """The period of a continuous look (``scan_period = 0``) in ``scn``'s flights: the control step, s.

    A flight's log holds one sample per control step (``controller.dt``, or its preset's), and a continuous
    look watches every logged step (:mod:`radarfly.world.flight_detection`, where those looks are one
    correlated look; here each counts, an upper bound of its risk).
    """
    cfg = scn.controller.model_dump()
    if cfg.get("dt") is not None:
        return float(cfg["dt"])
    return PAPER_CONTROL_DT if cfg.get("preset") == "paper" else DEFAULT_CONTROL_DT


class RiskCost:
    """``-log P(unseen)`` of straight edges at the speed ``speed`` (m/s), vectorised.

    ``continuous_period`` (s) is the look period of the radars with ``scan_period = 0``.
    """

    def __init__(self, checker: ValidityChecker, speed: float, continuous_period: float) -> None:
        if not (speed > 0.0 and continuous_period > 0.0):
            raise ValueError("speed and continuous_period must be > 0")
        self.checker = checker
        world = checker.world
        vehicle = world.rcs
        self.rcs = float(vehicle.mean)
        self.models = [look_model(r, vehicle) for r in world.radars]
        periods = [r.scan_period if r.scan_period > 0.0 else continuous_period for r in world.radars]
        #: nats per metre of path per nat of one look: 1 / (T_k v)
        self.per_metre = np.array([1.0 / (t * speed) for t in periods])

    def _value(self, k: int, distance: np.ndarray) -> np.ndarray:
        return self.models[k].risk(distance, self.rcs) * self.per_metre[k]

    def rate(self, points: np.ndarray) -> np.ndarray:
        """Risk per metre of path at points (N, 3), nats/m: ``rho`` of the module docstring."""
        return self.checker.radar_values(points, self._value).sum(axis=-1)

    def __call__(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        """Risk of each segment ``a[i] -> b[i]``, (M,), nats."""
        return self.checker.edge_integral(a, b, self.rate)

    def path(self, waypoints: np.ndarray) -> float:
        """Risk of a polyline, nats (``-log`` of the probability that no radar sees it)."""
        w = np.asarray(waypoints, dtype=float)
        return float(self(w[:-1], w[1:]).sum()) if len(w) > 1 else 0.0


def edge_cost(checker: ValidityChecker, scn: Scenario) -> EdgeCost:
    """The planner's edge cost for ``scn.planner.cost`` (docs/planner.md, "Cost").

    ``"length"`` and ``"exposure"``: ``length + exposure_weight x`` the exposure integral
    (``"length"`` always has weight 0: the scenario maps a weight alone to ``"exposure"``).
    ``"risk"``: ``length + exposure_weight x`` :class:`RiskCost` (m per nat).

    Raises
    ------
    ScenarioError
        ``planner.cost = "risk"`` with ``backend = "grid"`` (the grid's graph weighs exposure only).
    """
    planner = scn.planner
    if planner.cost != "risk":
        return EdgeCost(checker, planner.exposure_weight)
    if planner.backend == "grid":
        msg = "'risk' needs backend 'rrtstar' or 'ompl' (the grid weighs exposure)"
        raise ScenarioError("planner.cost", msg)
    risk = RiskCost(checker, float(scn.trajectory.v_max), continuous_look_period(scn))
    return EdgeCost(checker, planner.exposure_weight, risk, rate=risk.rate)


__all__ = ["DEFAULT_CONTROL_DT", "PAPER_CONTROL_DT", "RiskCost", "continuous_look_period", "edge_cost"]
