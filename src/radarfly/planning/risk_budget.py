"""Risk as a budget: the shortest route whose P(seen) stays within ``[mission] max_detection_probability``.

The analyst sets a limit ``p`` on the probability that any radar sees the vehicle at least once along the
route; :func:`plan_within_limit` returns the shortest route it finds whose spline, flown at its time law,
meets it (docs/guide/risk.md; the method and its measured optimality gap: docs/decisions/0030).

The method: a Lagrangian search over the weight of the planner's risk cost
-----------------------------------------------------------------------------
A route is a plan of ``planner.cost = "risk"`` at the weight ``lambda`` (m of length per nat of
``-log P(unseen)``): the edge cost ``length + lambda x risk``, the Lagrangian of "shortest route with risk
at most R". The search runs at most :data:`MAX_SEARCHES` plans, all on the same world (the radars'
horizon tables built once) with the same seed, each (a probe) on :data:`PROBE_SHARE` of the budget (of
the time, or of a work budget's samples):

1. ``lambda = 0``, the shortest route; the search ends if it meets the target;
2. ``lambda`` = that route's length (one nat worth the whole route; the straight line's when the shortest
   route's plan failed), then, while the target is missed,
   a larger weight: the log-log secant of the last two points (``log R`` against ``log lambda``) aimed at
   the target, at least :data:`MIN_STEP` and at most :data:`MAX_STEP` times the last;
3. once a weight meets the target and a smaller one does not, the log-space regula falsi between the
   two (Illinois), until the bracket is narrower than :data:`BRACKET_RATIO` or the searches are spent;
4. no weight meets it and a larger weight no longer lowers the risk (:data:`PLATEAU`): the least-risk
   route has been reached and the limit cannot be met;
5. the final plan: the weight of the route the search would return (else of the least-risk route) planned
   again on the whole budget (:data:`FINAL_SHARE`); it competes with the probes' routes.

Every route is judged on its **exact P(seen)**, never the planner's risk cost (a planning surrogate, see
:mod:`radarfly.planning.risk`): :func:`route_detection` flies its spline perfectly at the sim's rate, the
hover at the goal included, and counts the looks with
:func:`radarfly.world.flight_detection.flight_detection`, the flight metric's own function. The target
is the limit less a reserve, ``RESERVE x p``: a disturbed flight's looks fall at other times and places
than the plan's, and the reserve keeps room for that (docs/guide/risk.md). The result is the shortest
route that meets the target; when none does but one meets ``p`` itself, the shortest of those
(``info["risk_reserve_met"] = False``); when none meets ``p``, :class:`~radarfly.errors.PlanningError`
names the least P(seen) reached and that route's length.
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from radarfly.errors import PlanningError
from radarfly.planning.risk import continuous_look_period
from radarfly.world.flight_detection import (
    FlightDetection,
    flight_detection,
    reference_euler,
    scanned_detection,
)

if TYPE_CHECKING:
    from radarfly.interfaces import SampledTrajectoryLike, TrajectoryLike
    from radarfly.scenario import Scenario
    from radarfly.world import World

#: A :class:`radarfly.planning.api.Plan` (not imported: ``api`` calls this module).
Plan = Any

#: The planner aims at ``RESERVE x max_detection_probability``: room for a disturbed flight's looks.
RESERVE = 0.9
#: Most plans the weight search runs (the length-only one included; the final plan not).
MAX_SEARCHES = 5
#: Each probe's share of the budget (seconds, or a work budget's samples): the probes steer the weight.
PROBE_SHARE = 0.4
#: The final plan's share: the chosen weight planned again on the whole budget. The search runs at most
#: ``MAX_SEARCHES x PROBE_SHARE + FINAL_SHARE`` = 3 budgets of plans, plus the checks.
FINAL_SHARE = 1.0
#: The search stops once the bracketing weights are closer than this ratio.
BRACKET_RATIO = 1.5
#: Smallest and largest factor between two successive weights while no weight meets the target.
MIN_STEP, MAX_STEP = 3.0, 100.0
#: The search for a weight that meets the target stops when a larger weight's risk (nats) is not below
#: this fraction of the least risk of the smaller weights: the least-risk route has been reached.
PLATEAU = 0.95
#: Largest weight tried, m per nat (``planner.exposure_weight``'s own bound is 1e9).
MAX_WEIGHT = 1.0e9


@dataclass(frozen=True)
class RouteRisk:
    """The exact P(seen) of one route's spline flown perfectly."""

    p_seen: float
    """P(seen at least once by any radar)."""
    per_radar: list[float]
    """The same per radar, scenario order."""
    detection: FlightDetection
    """The looks (for the curve over time and the map of where the risk is taken)."""


def flight_times(trajectory: TrajectoryLike, scn: Scenario) -> np.ndarray:
    """The times a mission flight of ``trajectory`` logs, s: the simulator's (:func:`radarfly.sim.simulate`).

    One sample every ``controller.dt`` for the spline + ``sim.extra_time_s`` (the hover at the goal),
    at most ``sim.max_time_s``.
    """
    dt = continuous_look_period(scn)
    duration = min(float(trajectory.duration) + float(scn.sim.extra_time_s), float(scn.sim.max_time_s))
    return dt * np.arange(max(1, int(round(duration / dt))))


def route_detection(world: World, trajectory: SampledTrajectoryLike, scn: Scenario) -> RouteRisk:
    """The looks along ``trajectory`` flown perfectly: the mission flight's log, sampled as the sim does.

    The positions of the spline at :func:`flight_times` (the goal during the hover), the attitude a
    perfect tracker flies (:func:`~radarfly.world.flight_detection.reference_euler`), and the flight
    metric's own function (:func:`~radarfly.world.flight_detection.flight_detection`). When every radar
    scans, the spline is evaluated at the looks' samples only
    (:func:`~radarfly.world.flight_detection.scanned_detection`: the same bits).
    """
    t = flight_times(trajectory, scn)
    dt = continuous_look_period(scn)

    def states(idx: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        pos, _vel, acc, yaw, _rate = trajectory.sample_many(t[idx])
        return pos, reference_euler(acc, yaw)

    found = scanned_detection(world, len(t), dt, states)  # every radar scanning: only the looks' samples
    if found is None:
        pos, euler = states(np.arange(len(t)))
        found = flight_detection(world, t, pos, euler, dt)
    p_all, per_radar = found.probabilities
    return RouteRisk(p_all + 0.0, [p + 0.0 for p in per_radar], found)


def plan_detection(
    world: World, plan: Plan | None, trajectory: Any, scn: Scenario
) -> tuple[float, list[float]]:
    """The P(seen) of a plan's spline ``trajectory`` in ``world``: total and per radar (``world.radars``).

    ``plan.info["p_seen"]`` where the plan was judged on these radars (a plan of ``rf.plan`` under
    ``[mission] max_detection_probability`` in a world of still radars: :func:`plan_within_limit`'s
    :func:`route_detection` of the same spline); else :func:`route_detection` here. With radars that appear
    or move the take-off plan was judged on the radars known at take-off only: this counts every radar at
    its time.
    """
    info = (plan.info if plan is not None else None) or {}
    if "p_seen" in info and not world.has_timed_radars and len(info["p_seen_per_radar"]) == len(world.radars):
        return float(info["p_seen"]), [float(p) for p in info["p_seen_per_radar"]]
    found = route_detection(world, trajectory, scn)
    return found.p_seen, found.per_radar


def remaining_limit(limit: float, p_so_far: float) -> float:
    """The limit of the rest of a flight that has been seen with probability ``p_so_far``.

    ``1 - (1 - limit) / (1 - p_so_far)``: the whole flight then stays within ``limit`` (the looks of the
    rest independent of those flown). Zero or below when the flight has already spent its budget.
    """
    if p_so_far >= 1.0:
        return -math.inf
    return 1.0 - (1.0 - limit) / (1.0 - p_so_far)


def limit_verdict(limit: float, flown: float, planned: float | None = None) -> tuple[bool, str]:
    """Whether a flight held the limit, and one line saying so (``radarfly fly``, ``report.html``)."""
    held = bool(flown <= limit)
    plan = "" if planned is None else f"; planned {planned:.3g}, aimed at {RESERVE * limit:.3g}"
    word = "held" if held else "EXCEEDED"
    return held, f"mission.max_detection_probability = {limit:g} {word}: flown P(seen) {flown:.3g}{plan}"


@dataclass
class _Point:
    weight: float
    plan: Plan
    risk: RouteRisk
    share: float

    @property
    def nats(self) -> float:
        return -math.log1p(-min(self.risk.p_seen, 1.0 - 1e-300))

    def record(self, target: float) -> dict[str, Any]:
        return {
            "weight": self.weight,
            "length": float(self.plan.length),
            "p_seen": self.risk.p_seen,
            "meets_target": self.risk.p_seen <= target,
            "share": self.share,
            "samples": int(self.plan.iterations),
            "planning_time_s": float(self.plan.planning_time_s),
        }


def _variant(scn: Scenario, weight: float) -> Scenario:
    planner: dict[str, Any] = {"cost": "risk" if weight > 0.0 else "length", "exposure_weight": weight}
    return scn.with_updates(planner=planner, mission={"max_detection_probability": None})


def _next_weight(points: list[_Point], target_nats: float) -> float:
    """The next weight while none meets the target: the log-log secant, clamped (module doc)."""
    last = points[-1]
    if last.weight == 0.0:
        return max(float(last.plan.length), 1.0)
    prev = points[-2] if len(points) >= 2 and points[-2].weight > 0.0 else None
    step = 10.0
    if prev is not None and last.nats > 0.0 and prev.nats > 0.0 and target_nats > 0.0:
        slope = (math.log(last.nats) - math.log(prev.nats)) / (math.log(last.weight) - math.log(prev.weight))
        if slope < -1e-3:  # more weight, less risk: aim the secant at the target
            step = math.exp(min((math.log(target_nats) - math.log(last.nats)) / slope, math.log(MAX_STEP)))
    return float(min(last.weight * min(max(step, MIN_STEP), MAX_STEP), MAX_WEIGHT))


def _scale(scn: Scenario) -> float:
    """A first weight when the shortest route failed: the straight line's length, m per nat."""
    (x0, y0, z0), (x1, y1, z1) = scn.mission.start, scn.mission.goal
    return max(float(np.sqrt((x1 - x0) ** 2 + (y1 - y0) ** 2 + (z1 - z0) ** 2)), 1.0)


def _plateau(points: list[_Point]) -> bool:
    """More weight no longer lowers the risk: the last plan's within :data:`PLATEAU` of the least before."""
    weighted = [p for p in points if p.weight > 0.0]
    if len(weighted) < 2:
        return False
    return weighted[-1].nats >= PLATEAU * min(p.nats for p in weighted[:-1])


def _between(lo: _Point, hi: _Point, target_nats: float, side: int) -> float:
    """Regula falsi in (log weight, log nats) between ``lo`` (misses) and ``hi`` (meets); Illinois halving."""
    a, b = math.log(lo.weight), math.log(hi.weight)
    fa = math.log(max(lo.nats, 1e-300)) - math.log(target_nats)
    fb = math.log(max(hi.nats, 1e-300)) - math.log(target_nats)
    if side > 1:
        fa *= 0.5 ** (side - 1)
    elif side < -1:
        fb *= 0.5 ** (-side - 1)
    x = b - fb * (b - a) / (fb - fa) if fa != fb else 0.5 * (a + b)
    # stay strictly inside the bracket: at least a tenth of its width from either end
    x = min(max(x, a + 0.1 * (b - a)), b - 0.1 * (b - a))
    return math.exp(x)


def plan_within_limit(
    scn: Scenario,
    plan_one: Callable[[Scenario, float], Plan],
    world: World,
) -> Plan:
    """The shortest route found whose exact P(seen) is at most ``scn.mission.max_detection_probability``.

    ``plan_one(variant, share)`` plans one variant of ``scn`` (the risk weight set, no limit) on ``world``
    with the search's seed and ``share`` of the budget (:data:`PROBE_SHARE`, :data:`FINAL_SHARE`). The
    returned plan's ``info`` gets ``p_seen``, ``p_seen_per_radar``, ``max_detection_probability``,
    ``risk_target`` (``RESERVE x`` the limit), ``risk_reserve_met``, ``risk_weight`` (the chosen weight)
    and ``risk_search`` (every plan tried: weight, length, P(seen), share); its ``planning_time_s`` is the
    whole search's.

    Raises
    ------
    PlanningError
        No route within the limit: the least P(seen) reached, that route's length and weight.
    """
    limit = scn.mission.max_detection_probability
    if limit is None:
        raise ValueError("scn.mission.max_detection_probability is not set")
    target = RESERVE * float(limit)
    target_nats = -math.log1p(-target)
    t0 = time.perf_counter()
    points: list[_Point] = []

    failures: list[PlanningError] = []

    def run(weight: float, share: float) -> _Point | None:
        variant = _variant(scn, weight)
        try:
            found = plan_one(variant, share)
        except PlanningError as exc:  # no path within the budget at this weight
            failures.append(exc)
            return None
        risk = route_detection(world, found.trajectory(variant, world), variant)
        point = _Point(weight, found, risk, share)
        points.append(point)
        return point

    lo: _Point | None = None
    hi: _Point | None = None
    weight, side = 0.0, 0
    for attempt in range(MAX_SEARCHES):
        point = run(weight, PROBE_SHARE)
        if point is None:
            if attempt == 0:  # the shortest route failed: start from the straight line's scale
                weight = _scale(scn)
                continue
            break
        if point.risk.p_seen <= target:
            hi, side = point, (side - 1 if side < 0 else -1)
            if weight == 0.0:
                break  # the shortest route meets the target
        else:
            lo, side = point, (side + 1 if side > 0 else 1)
        if hi is None:
            if weight >= MAX_WEIGHT or _plateau(points):
                break
            weight = _next_weight(points, target_nats)
        elif lo is None or lo.weight == 0.0:  # no weight has missed yet, or only the shortest: a smaller one
            weight = hi.weight / MIN_STEP
        elif hi.weight / lo.weight < BRACKET_RATIO:
            break
        else:
            weight = _between(lo, hi, target_nats, side)
    if not points:
        raise failures[0]
    chosen = _chosen(points, target, float(limit))
    if chosen.share < FINAL_SHARE:
        run(chosen.weight, FINAL_SHARE)  # the chosen weight on the whole budget (step 5)
    return _result(scn, points, float(limit), target, time.perf_counter() - t0)


def _chosen(points: list[_Point], target: float, limit: float) -> _Point:
    """The shortest route meeting the target, else the limit, else the least-risk route."""
    for bound in (target, limit):
        within = [p for p in points if p.risk.p_seen <= bound]
        if within:
            return min(within, key=lambda p: p.plan.length)
    return min(points, key=lambda p: (p.risk.p_seen, p.plan.length))


def _result(scn: Scenario, points: list[_Point], limit: float, target: float, elapsed: float) -> Plan:
    records = [p.record(target) for p in points]
    best = _chosen(points, target, limit)
    if best.risk.p_seen > limit:
        least = best
        raise PlanningError(
            f"no route within mission.max_detection_probability = {limit:g}: the least P(seen) reached is "
            f"{least.risk.p_seen:.3g} (route {least.plan.length:.0f} m, risk weight {least.weight:.3g} "
            f"m/nat, {len(points)} plans)",
            partial={"least": least.plan, "p_seen": least.risk.p_seen, "risk_search": records},
        )
    info = dict(best.plan.info)
    info.update(
        p_seen=best.risk.p_seen,
        p_seen_per_radar=best.risk.per_radar,
        max_detection_probability=limit,
        risk_target=target,
        risk_reserve_met=bool(best.risk.p_seen <= target),
        risk_weight=best.weight,
        risk_search=records,
        search_planning_time_s=float(best.plan.planning_time_s),
    )
    return dataclasses.replace(best.plan, planning_time_s=elapsed, info=info)


def least_risk_weight(scn: Scenario) -> float:
    """The weight of a least-risk plan: the planner's weight when it is on risk and at least 1e4, else 1e6."""
    planner = scn.planner
    if planner.cost == "risk" and planner.exposure_weight >= 1e4:
        return float(planner.exposure_weight)
    return 1.0e6


__all__ = [
    "FINAL_SHARE",
    "MAX_SEARCHES",
    "PROBE_SHARE",
    "limit_verdict",
    "RESERVE",
    "RouteRisk",
    "least_risk_weight",
    "plan_detection",
    "plan_within_limit",
    "remaining_limit",
    "route_detection",
]
