"""Online replanning against threats that appear and move: triggers, search, stitching, log.

:class:`Replanner` rides along the closed loop (:func:`radarfly.sim.simulate` calls :meth:`Replanner.poll`
at the times it asks for) and hands back a new reference when the plan changes. It exists only when the
world has a radar that appears after take-off or moves (:func:`~radarfly.planning.timed.threats_present`):
every other mission flies the planner's spline unchanged.

Triggers (the ``cause`` of each logged replan)
    * ``appeared <names>``: a radar switched on (the check runs at the first control step at or after its
      ``appears_at``: the vehicle learns of it from its warning receiver at once);
    * ``mover <name>``: every :data:`CHECK_PERIOD_S`, the remaining reference is sampled (every
      :data:`CHECK_SPACING_S`) and compared with each known moving radar's predicted position at the time
      the vehicle gets there, with the growing margin (:func:`~radarfly.planning.timed.growth_margin`);
    * ``watchdog``: every :data:`WATCHDOG_S` without a replan, the remaining plan is re-checked against the
      whole current picture (still and moving radars, time-indexed); the plan is replaced only if it fails.
    * ``tracking <e> m``: every :data:`CHECK_PERIOD_S`, the vehicle's distance from its reference is
      compared with :func:`~radarfly.planning.takeover.tracking_bound` (the braking distance at cruise);
      beyond it the safety filter is holding the vehicle back while the reference runs on, and the flight
      is replanned from the vehicle's own state (position and velocity), whether the remaining plan is
      still valid or not (a kept plan is re-timed from where the vehicle is).

A replan of any cause starts from the vehicle's state instead of the reference's when the vehicle is
beyond that bound (the event's ``from_vehicle``). The replanner reads that state rounded to
:data:`STATE_DECIMALS` (0.1 mm, 0.1 mm/s, 1e-5 rad): a search is not continuous in its start (its
validity checks and polish accept or reject), so two flights whose states differ by roundoff (a flight
alone and in lockstep) would otherwise replan onto paths metres apart. The new reference starts at the
vehicle's predicted position and velocity at the junction and blends C^2 into the new spline
(:class:`~radarfly.planning.takeover.TakeOver`); it is continuous with the vehicle there, not with the old
reference the vehicle was not on.

A replan (:meth:`Replanner.replan`)
    1. **Latency model.** Triggered at ``t_c`` (sim time), the new reference takes over at ``t_j = t_c +
       latency_s`` (:data:`LATENCY_S`): the vehicle flies the old reference, through the safety filter,
       meanwhile. The plan starts from the old reference's state at ``t_j`` (position, velocity,
       acceleration): the state predicted one planning latency ahead. The search's wall time is measured
       and logged (``latency_s`` of the event) but the simulation is synchronous: sim time does not advance
       while it runs, so the flight is the same on a fast and a slow machine whenever the search fits its
       wall budget (``latency_s`` x :data:`SEARCH_SHARE`); an event whose wall time exceeded ``latency_s``
       is marked ``late``.
    2. **Warm start.** The remaining plan (the junction point, then the current path's vertices ahead of
       it) is checked first: if it is still valid it is kept (no new search); else radarfly's RRT* runs
       from the junction point with the lattice warm start (first feasible path in a few ms) and the
       polish for the rest of the budget. The known still radars' world (their stacked horizon tables) is
       built once per set of radars and reused by every later replan.
    3. **Time-indexed validity**: :class:`~radarfly.planning.timed.TimedChecker` (moving radars at their
       predicted positions over the window of times the vehicle can reach each point, margin growing
       with the horizon).
    4. **Stitching**: the new path gets a straight run-up behind the junction point along the flown
       velocity (``|v|^2 / a_max`` long) so that the new spline passes it near the flown speed, and the
       two are blended C^2 (:class:`~radarfly.planning.stitch.StitchedTrajectory`).
    5. **Log**: each event (time, cause, latency, first feasible, new remaining length, adopted or not)
       goes to ``FlightResult.info["replans"]``; ``radarfly fly`` prints them.
    6. **Risk budget** (``[mission] max_detection_probability = p``): a new reference's looks, by the
       radars known at the trigger (:func:`~radarfly.planning.risk_budget.route_detection`), give the
       P(seen) before the junction (the reference flown so far) and of the rest; the rest's budget is
       ``1 - (1 - p) / (1 - P_so_far)``. A rest over it is searched again on the risk cost (a least-risk
       rest, :func:`~radarfly.planning.risk_budget.least_risk_weight`); the rest that meets the budget is
       taken, else the one of least P(seen), and the event logs the breach (``risk_breach``, ``note``).
"""

from __future__ import annotations

import dataclasses
import time
from dataclasses import asdict, dataclass
from typing import TYPE_CHECKING, Any, cast

import numpy as np

from radarfly.errors import PlanningError
from radarfly.interfaces import SampledTrajectoryLike, TrajectoryLike
from radarfly.planning.budget import Budget
from radarfly.planning.repair import PathResult, plan_path
from radarfly.planning.risk_budget import flight_times, least_risk_weight, remaining_limit, route_detection
from radarfly.planning.stitch import (
    BLEND_S,
    PlannedReference,
    StitchedTrajectory,
    rejoin_reference,
    trajectory_from,
)
from radarfly.planning.takeover import TakeOver, VehicleTrack, start_margin, tracking_bound
from radarfly.planning.timed import (
    TimedChecker,
    detected_at,
    growth_margin,
    known_radars,
    sub_world,
    timed_checker,
)
from radarfly.planning.validity import path_length
from radarfly.world import World

if TYPE_CHECKING:
    from radarfly.scenario import Scenario
    from radarfly.vehicle import QuadState

#: The vehicle's (position, velocity, yaw) when a replan starts from its state.
_VehicleAt = tuple[np.ndarray, np.ndarray, float]

#: Watchdog period: the remaining plan is re-checked this long after the last replan, s.
WATCHDOG_S = 5.0
#: Planning latency allowance, s: the junction is this long after the trigger (sim time), and the search's
#: wall budget is :data:`SEARCH_SHARE` of it.
LATENCY_S = 0.1
#: Share of the latency allowance the search (and its polish) may take; the rest builds the spline.
SEARCH_SHARE = 0.4
#: The latency allowance of a second attempt, s, when the first finds no path in its budget (the RRT*
#: needs more than the fast path's few tens of ms): its junction is this long after the trigger.
FALLBACK_LATENCY_S = 0.5
#: How often moving radars' predictions are compared with the remaining plan, s.
CHECK_PERIOD_S = 0.5
#: Spacing of the remaining reference's samples in that comparison, s.
CHECK_SPACING_S = 0.5
#: Shortest time between two replans for the same kind of cause, s.
MIN_INTERVAL_S = 1.0
#: Decimals the vehicle's measured position (m), velocity (m/s) and yaw (rad) are rounded to when the
#: replanner reads them: far below the sensor noise, far above the roundoff between two equal flights.
STATE_DECIMALS = (4, 4, 5)


@dataclass(frozen=True)
class ReplanSettings:
    """The replanner's settings (the module constants by default; docs/planner.md, "Replanning")."""

    watchdog_s: float = WATCHDOG_S
    """Watchdog period, s."""
    latency_s: float = LATENCY_S
    """Planning latency allowance (trigger to junction, sim time), s."""
    check_period_s: float = CHECK_PERIOD_S
    """Period of the moving radars' check, s."""
    blend_s: float = BLEND_S
    """Blend window of the junction, s."""
    fallback_latency_s: float = FALLBACK_LATENCY_S
    """Latency allowance of the second attempt when the first finds no path, s."""


@dataclass(frozen=True)
class RestBudget:
    """What a flight has spent of its detection limit at a junction, and what the new rest takes."""

    p_so_far: float
    """P(seen) of the looks before the junction."""
    p_rest: float
    """P(seen) of the looks of the new rest (junction to the end of the flight)."""
    limit: float
    """The rest's budget (:func:`~radarfly.planning.risk_budget.remaining_limit`; <= 0: spent)."""
    breach: bool = False
    """The rest taken misses ``limit``."""


@dataclass
class ReplanEvent:
    """One replan of a flight (an entry of ``FlightResult.info["replans"]``)."""

    t: float
    """Trigger time, s (sim)."""
    cause: str
    """``appeared <names>``, ``mover <name>``, ``tracking <e> m`` or ``watchdog``."""
    latency_s: float
    """Wall time of the replan (checks, search, spline), s."""
    first_feasible_s: float
    """Wall time to the first valid path, s (the remaining plan's check when it was kept)."""
    path_s: float
    """Wall time to the final (polished) path, s: ``latency_s`` less the spline, its stitching and check."""
    length: float
    """Length of the path from the junction to the goal, m."""
    adopted: bool
    """Whether a new reference took over (False: the remaining plan was still valid, or no path)."""
    t_join: float
    """Junction time, s (sim)."""
    late: bool = False
    """The wall time exceeded the latency allowance."""
    note: str = ""
    """What happened when nothing was adopted, or the check of the new reference."""
    from_vehicle: bool = False
    """The replan started from the vehicle's state (it was beyond the tracking bound), not the reference's."""
    tracking_error_m: float = 0.0
    """The vehicle's distance from its reference at the trigger, m (0 when the loop gave no state)."""
    p_seen_so_far: float | None = None
    """With ``mission.max_detection_probability``: P(seen) of the looks before the junction (the reference
    flown so far), by the radars known at the trigger; None without a limit or a new reference."""
    p_seen_rest: float | None = None
    """P(seen) of the looks along the new reference from the junction on (the hover at the goal included)."""
    rest_limit: float | None = None
    """The rest's budget ``1 - (1 - p) / (1 - p_seen_so_far)`` (:func:`~.risk_budget.remaining_limit`)."""
    risk_breach: bool = False
    """No rest of the route met ``rest_limit``: the least-risk one was taken (``note`` says so)."""


def remaining_path(path: np.ndarray, point: np.ndarray) -> np.ndarray:
    """``point`` followed by the vertices of ``path`` ahead of its nearest segment, (K, 3) m."""
    p = np.asarray(path, dtype=float)
    a, b = p[:-1], p[1:]
    ab = b - a
    den = np.maximum(np.einsum("ij,ij->i", ab, ab), 1e-12)
    s = np.clip(np.einsum("ij,ij->i", point - a, ab) / den, 0.0, 1.0)
    d = np.linalg.norm(a + s[:, None] * ab - point, axis=1)
    i = int(np.argmin(d))
    rest = p[i + 1 :]
    if len(rest) and np.linalg.norm(rest[0] - point) < 1e-6:
        rest = rest[1:]
    return np.vstack([point[None, :], rest]) if len(rest) else np.vstack([point, p[-1]])


def describe(event: dict[str, Any]) -> str:
    """One line for a logged replan (``FlightResult.info["replans"]`` entry): what ``radarfly fly`` prints."""
    what = (
        f"new path {event['length']:.0f} m, junction at {event['t_join']:.2f} s"
        if event["adopted"]
        else f"kept ({event['note']})"
    )
    late = " (late: over the latency allowance)" if event.get("late") else ""
    risk = ""
    if event.get("p_seen_rest") is not None:
        risk = (
            f"; rest P(seen) {event['p_seen_rest']:.3g} of a budget {max(event['rest_limit'], 0.0):.3g}"
            + (" (BREACHED: the least-risk rest)" if event.get("risk_breach") else "")
        )
    return (
        f"t = {event['t']:.2f} s, {event['cause']}: {what}; {1000 * event['latency_s']:.0f} ms"
        f" (first path {1000 * event['first_feasible_s']:.0f} ms){late}{risk}"
    )


def summary_lines(events: list[dict[str, Any]]) -> list[str]:
    """What ``radarfly fly`` prints of a flight's replans.

    Each one triggered by a threat or adopted, and one line for the watchdog checks that kept the plan.
    """
    lines = [describe(e) for e in events if e["adopted"] or not e["cause"].startswith("watchdog")]
    kept = [e for e in events if not e["adopted"] and e["cause"].startswith("watchdog")]
    if kept:
        worst = max(1000 * e["latency_s"] for e in kept)
        lines.append(f"{len(kept)} watchdog checks kept the plan (longest {worst:.0f} ms)")
    return lines


class Replanner:
    """The online replanner of one flight (module docstring).

    Parameters
    ----------
    scn
        The scenario (planner, trajectory, mission settings).
    world
        The full world (every radar, bound): the replanner only uses the radars known at each time.
    path
        The plan being flown (its waypoints, start to goal), m.
    reference
        The reference being flown: the plan's spline (a :class:`~radarfly.planning.stitch.PlannedReference`,
        as :func:`radarfly.pipeline.prepare_mission` makes it).
    settings
        :class:`ReplanSettings`.
    seed
        Seed of the replans' generators (replan ``i`` draws from ``seed + 1 + i``).
    extra_time, max_time
        The flight lasts the reference + ``extra_time`` s, at most ``max_time`` s.
    """

    def __init__(
        self,
        scn: Scenario,
        world: World,
        path: np.ndarray,
        reference: TrajectoryLike,
        settings: ReplanSettings | None = None,
        *,
        seed: int = 0,
        extra_time: float = 0.0,
        max_time: float = float("inf"),
    ) -> None:
        self.scn = scn
        self.world = world
        self.settings = settings or ReplanSettings()
        self.path = np.asarray(path, dtype=float)
        self.reference = cast("PlannedReference", reference)
        self.seed = int(seed)
        self.extra_time = float(extra_time)
        self.max_time = float(max_time)
        self.goal = self.path[-1].copy()
        self.events: list[ReplanEvent] = []
        #: ``mission.max_detection_probability`` (None: no limit): each new rest within what is left of it
        limit = scn.mission.max_detection_probability
        self.limit: float | None = None if limit is None else float(limit)
        self._risk_scn: Scenario | None = None  # the scenario of a least-risk rest (built at the first need)
        self._known = {i for i, r in enumerate(world.radars) if bool(r.on_at(0.0))}
        self._still_worlds: dict[tuple[int, ...], World] = {}
        self._last = {"appeared": -np.inf, "mover": -np.inf, "tracking": -np.inf, "watchdog": 0.0}
        self.tracking_bound = tracking_bound(scn)
        # the vehicle's (position, velocity, yaw) at the last poll and its distance from the reference
        self._vehicle: _VehicleAt | None = None
        self._error = 0.0
        self._appear_times = sorted({float(r.appears_at) for r in world.radars if r.appears_at > 0.0})
        self.next_check = self._next_after(0.0)

    # ---- scheduling ------------------------------------------------------------------------------------

    def _next_after(self, t: float) -> float:
        """The next time the loop must call :meth:`poll`, s."""
        cands = [self._last["watchdog"] + self.settings.watchdog_s]
        cands += [a for a in self._appear_times if a > t]
        cands.append(t + self.settings.check_period_s)  # the movers' and the tracking error's check
        return max(min(cands), t + 1e-9)

    def duration(self) -> float:
        """The flight's simulated time with the current reference, s."""
        return min(float(self.reference.duration) + self.extra_time, self.max_time)

    def poll(self, t: float, state: QuadState | None = None) -> PlannedReference | None:
        """Check the triggers at sim time ``t``; return the new reference if one took over, else None.

        ``state``: the vehicle's (measured) state (``pos``, ``vel``, ``euler``), for the tracking-error
        trigger and a replan from it; None: the reference's state stands for it.
        """
        cause = None
        self._error = 0.0
        self._vehicle = None
        if state is not None:  # rounded: the trigger and the search's start are the same for equal flights
            d_pos, d_vel, d_yaw = STATE_DECIMALS
            pos = np.round(np.asarray(state.pos, dtype=float), d_pos)
            vel = np.round(np.asarray(state.vel, dtype=float), d_vel)
            self._vehicle = (pos, vel, round(float(np.asarray(state.euler)[2]), d_yaw))
            self._error = float(np.linalg.norm(pos - np.asarray(self.reference.sample(t).pos, dtype=float)))
        held = self._error > self.tracking_bound
        new = sorted(i for i, r in enumerate(self.world.radars) if i not in self._known and bool(r.on_at(t)))
        if new:
            self._known.update(new)
            cause = "appeared " + ", ".join(self.world.radars[i].name for i in new)
        elif held and t - self._last["tracking"] >= MIN_INTERVAL_S:
            cause = f"tracking {self._error:.0f} m"
        elif t - self._last["mover"] >= MIN_INTERVAL_S and (hit := self._mover_conflict(t)):
            cause = f"mover {hit}"
        elif t - self._last["watchdog"] >= self.settings.watchdog_s - 1e-9:
            cause = "watchdog"
        out = None
        if cause is not None:
            out = self.replan(t, cause)
        self.next_check = self._next_after(t)
        return out

    def _mover_conflict(self, t: float) -> str:
        """Name of the first known mover whose predicted coverage meets the remaining reference ('' none)."""
        _, moving = known_radars(self.world, t)
        if not moving or t >= self.reference.duration:
            return ""
        ts = np.arange(t, float(self.reference.duration), CHECK_SPACING_S)
        pts = self.reference.sample_many(ts)[0]
        b = self.world.bounds
        for i in moving:
            r = self.world.radars[i]
            xy = r.xy_at(ts, b)
            az = self.world.terrain.height(xy[:, 0], xy[:, 1]) + r.mast
            d = np.sqrt(np.sum((pts[:, :2] - xy) ** 2, axis=1) + (pts[:, 2] - az) ** 2)
            reach = r.coverage_radius + float(self.scn.mission.margin) + growth_margin(r, ts - t)
            if np.any(d <= reach):
                return r.name
        return ""

    # ---- one replan ------------------------------------------------------------------------------------

    def checker_at(
        self, t_known: float, start: np.ndarray, t0: float, margin: float | None = None
    ) -> TimedChecker:
        """The time-indexed checker of the picture known at ``t_known``, from ``start`` at ``t0``.

        ``margin`` overrides ``mission.margin`` (None: the mission's).
        """
        still, _ = known_radars(self.world, t_known)
        key = tuple(still)
        if key not in self._still_worlds:
            self._still_worlds[key] = sub_world(self.world, still)
        return timed_checker(
            self.world, self.scn, start=start, t0=t0, still=self._still_worlds[key], margin=margin
        )

    def replan(self, t: float, cause: str) -> PlannedReference | None:
        """Replan at sim time ``t`` for ``cause``; log the event; return the new reference or None.

        From the vehicle's state when it is beyond the tracking bound (module doc), else the reference's.
        """
        kind = cause.split()[0]
        self._last[kind] = t
        self._last["watchdog"] = t
        s = self.settings
        wall0 = time.perf_counter()
        rng = np.random.default_rng(self.seed + 1 + len(self.events))
        vehicle = self._vehicle if self._error > self.tracking_bound else None
        # the fast attempt, then a longer one from further ahead, then at the margin the start still has (the
        # filter holds the vehicle about the mission's margin out, inside the planner's buffers), then at no
        # margin (the vehicle may already be within it of a radar that appeared close by); the filter holds
        reasons = []
        self._path_s = float("inf")
        attempts: tuple[tuple[float, float | str | None], ...] = (
            (s.latency_s, None),
            (s.fallback_latency_s, None),
            (s.fallback_latency_s, "start"),
            (s.fallback_latency_s, 0.0),
        )
        tried: set[float] = set()
        for latency, want in attempts:
            t_j = t + latency
            if vehicle is None and t_j >= float(self.reference.duration):
                return self._log(t, cause, wall0, 0.0, 0.0, False, t_j, "the reference has ended")
            if vehicle is None:
                ref = self.reference.sample(t_j)
                start, vel = np.asarray(ref.pos, dtype=float), np.asarray(ref.vel, dtype=float)
            else:  # where the vehicle will be at the junction, at its present velocity
                start, vel = vehicle[0] + latency * vehicle[1], vehicle[1]
            margin = self._margin_for(want, t, start, t_j)
            if margin is not None and margin in tried:
                continue  # the same search again: skip it
            checker = self.checker_at(t, start, t_j, margin)
            remaining = remaining_path(self.path, start)
            try:
                found = plan_path(checker, self.scn, self.goal, self.search_budget(latency), rng, remaining)
                self._path_s = time.perf_counter() - wall0
            except PlanningError as exc:
                reasons.append(exc.reason)
                if margin is not None:
                    tried.add(margin)
                continue
            break
        else:
            return self._log(t, cause, wall0, 0.0, path_length(remaining), False, t_j, "; ".join(reasons))
        if found.kept and vehicle is None:
            note = "the remaining plan is still valid"
            length = path_length(found.path)
            return self._log(t, cause, wall0, found.first_feasible_s, length, False, t_j, note)
        still = self._still_worlds[tuple(known_radars(self.world, t)[0])]
        stitched, spline_note = self._stitch(found, vel, t_j, start, vehicle, still)
        budget: RestBudget | None = None
        if self.limit is not None:  # risk as a budget: the rest within what the flight has left
            budget = self._rest_budget(stitched, t, t_j)
            if budget.p_rest > budget.limit:
                found, stitched, spline_note, budget = self._least_risk(
                    checker, rng, found, stitched, spline_note, budget, (t, vel, t_j, start, vehicle, still)
                )
        check = "; ".join(x for x in (spline_note, self._check(stitched, t, t_j)) if x)
        self.reference = stitched
        self.path = np.asarray(found.path, dtype=float)
        how = [found.method, *([f"margin {margin:g} m"] if margin is not None else [])]
        if vehicle is not None:
            how.append("from the vehicle's state")
        if budget is not None and budget.breach:
            how.append(
                f"risk budget breached: the least-risk rest has P(seen) {budget.p_rest:.3g}, over its budget "
                f"{max(budget.limit, 0.0):.3g}"
            )
        note = "; ".join([*how, *reasons])
        note = f"{note}; {check}" if check else note
        out = self._log(t, cause, wall0, found.first_feasible_s, path_length(found.path), True, t_j, note)
        if budget is not None:
            ev = self.events[-1]
            ev.p_seen_so_far, ev.p_seen_rest = budget.p_so_far, budget.p_rest
            ev.rest_limit, ev.risk_breach = budget.limit, budget.breach
        return out

    def _stitch(
        self,
        found: PathResult,
        vel: np.ndarray,
        t_j: float,
        start: np.ndarray,
        vehicle: _VehicleAt | None,
        still: World,
    ) -> tuple[PlannedReference, str]:
        """The new reference of a found path: a local detour back to the old reference, or a new spline."""
        s = self.settings
        if vehicle is None and "rejoin" in found.info:  # a local detour, then the old reference
            local = rejoin_reference(
                self.scn, self.reference, found.path, found.info["rejoin"], vel, t_j, still, s.blend_s
            )
            if local is not None:
                return local
        traj, offset, spline_note = trajectory_from(self.scn, found.path, vel, still)
        if vehicle is None:
            return StitchedTrajectory(self.reference, traj, t_j, offset, s.blend_s), spline_note
        # continuous with the vehicle's state at the junction, not with the old reference
        track = VehicleTrack(start, vel, vehicle[2], t_j)
        return TakeOver(self.reference, track, traj, t_j, offset, s.blend_s), spline_note

    def _rest_budget(self, reference: PlannedReference, t_known: float, t_j: float) -> RestBudget:
        """P(seen) before and after ``t_j`` along ``reference`` by the radars known at ``t_known``."""
        assert self.limit is not None
        still, moving = known_radars(self.world, t_known)
        world = sub_world(self.world, still + moving)
        found = route_detection(world, reference, self.scn)
        curve = found.detection.over_time()[0]
        k = int(np.searchsorted(flight_times(reference, self.scn), t_j))  # the looks before the junction
        so_far = float(curve[k - 1]) if k > 0 else 0.0
        rest = 1.0 - (1.0 - found.p_seen) / (1.0 - so_far) if so_far < 1.0 else 0.0
        return RestBudget(so_far, max(rest, 0.0), remaining_limit(self.limit, so_far))

    def _least_risk(
        self,
        checker: TimedChecker,
        rng: np.random.Generator,
        found: PathResult,
        stitched: PlannedReference,
        spline_note: str,
        budget: RestBudget,
        where: tuple[float, np.ndarray, float, np.ndarray, _VehicleAt | None, World],
    ) -> tuple[PathResult, PlannedReference, str, RestBudget]:
        """The rest misses its budget: search again on the risk cost (a least-risk rest).

        Keep the rest that meets the budget, else the one of least P(seen) (``breach``).
        """
        t, vel, t_j, start, vehicle, still = where
        if self._risk_scn is None:
            weight = least_risk_weight(self.scn)
            self._risk_scn = self.scn.with_updates(planner={"cost": "risk", "exposure_weight": weight})
        budget_s = SEARCH_SHARE * self.settings.fallback_latency_s
        try:
            other = plan_path(checker, self._risk_scn, self.goal, budget_s, rng)
        except PlanningError:
            return found, stitched, spline_note, dataclasses.replace(budget, breach=True)
        ref, note = self._stitch(other, vel, t_j, start, vehicle, still)
        again = self._rest_budget(ref, t, t_j)
        if again.p_rest < budget.p_rest:
            found, stitched, spline_note, budget = other, ref, note, again
        return found, stitched, spline_note, dataclasses.replace(budget, breach=budget.p_rest > budget.limit)

    def search_budget(self, latency: float) -> Budget:
        """The budget of one replan search with a latency allowance of ``latency`` s.

        ``planner.replan_max_samples`` set: a work budget of that many samples, scaled by ``latency /
        settings.latency_s`` for the later, longer attempts (the flight is then the same on any machine);
        else the wall-clock budget ``SEARCH_SHARE x latency``.
        """
        n = self.scn.planner.replan_max_samples
        if n is None:
            return Budget(seconds=SEARCH_SHARE * latency)
        return Budget(samples=max(1, int(round(n * latency / self.settings.latency_s))))

    def _margin_for(self, want: float | str | None, t: float, start: np.ndarray, t_j: float) -> float | None:
        """The margin of an attempt: None (the mission's), a number, or ``"start"`` (:func:`start_margin`)."""
        if want != "start":
            return None if want is None else float(want)
        known = [i for i in self._known if bool(self.world.radars[i].on_at(t_j))]
        buffer = float(self.checker_at(t, start, t_j).sphere_buffer)
        return start_margin(self.world, sorted(known), start, t_j, float(self.scn.mission.margin), buffer)

    def _check(self, ref: SampledTrajectoryLike, t_known: float, t_j: float) -> str:
        """Check the stitched reference after ``t_j`` against the picture known at ``t_known``."""
        still, moving = known_radars(self.world, t_known)
        world = sub_world(self.world, still + moving) if (still or moving) else None
        if world is None:
            return ""
        ts = np.arange(t_j, float(ref.duration), 0.1)
        pts = ref.sample_many(ts)[0]
        bad = detected_at(world, pts, ts)
        return f"the new reference is detected at {int(bad.sum())} of {len(ts)} samples" if bad.any() else ""

    def _log(
        self,
        t: float,
        cause: str,
        wall0: float,
        first: float,
        length: float,
        adopted: bool,
        t_j: float,
        note: str,
    ) -> PlannedReference | None:
        latency = time.perf_counter() - wall0
        ev = ReplanEvent(
            t=t,
            cause=cause,
            latency_s=latency,
            first_feasible_s=first,
            path_s=min(self._path_s, latency),
            length=length,
            adopted=adopted,
            t_join=t_j,
            late=latency > self.settings.latency_s,
            note=note,
            from_vehicle=self._error > self.tracking_bound,
            tracking_error_m=self._error,
        )
        self.events.append(ev)
        return self.reference if adopted else None

    def records(self) -> list[dict[str, Any]]:
        """The events as plain dicts (``FlightResult.info["replans"]``)."""
        return [asdict(e) for e in self.events]


__all__ = [
    "CHECK_PERIOD_S",
    "LATENCY_S",
    "SEARCH_SHARE",
    "STATE_DECIMALS",
    "WATCHDOG_S",
    "ReplanEvent",
    "ReplanSettings",
    "Replanner",
    "describe",
    "summary_lines",
    "remaining_path",
]
