"""Time-indexed validity: the threat picture at a time, and a checker for radars that move.

A radar with ``appears_at > 0`` is unknown to the vehicle before that time (the plan cannot know it); a
radar with a ``velocity`` is somewhere else at each time (:class:`~radarfly.world.radar.Radar`'s
``on_at``, ``xy_at``, ``velocity_at``, ``stop_time``). This module gives the planner what it needs:

* :func:`threats_present` - whether a world has any radar that appears later or moves (only then does
  the replanner run);
* :func:`known_world` - the world the vehicle knows at time ``t``: the *still* radars on at ``t``, as a
  :class:`~radarfly.world.World` sharing the terrain and the bound radars (their horizon tables);
* :func:`detected_at` - detection at given times (one per point): the radars on at each point's time, at
  their positions at that time (``world.detected(points, t)``);
* :class:`TimedChecker` - the planners' :class:`~radarfly.planning.validity.ValidityChecker` with the
  known moving radars added as *time-indexed* constraints.

Time-indexed validity
    A planner's state is a point, not a (point, time) pair, so the checker assigns each point the window of
    times at which the vehicle can be there: it leaves ``start`` at ``t0`` and flies at most ``v_fast`` (the
    trajectory's ``v_max``), so it reaches a point at distance ``d`` no earlier than ``t0 + d / v_fast``;
    with a path at most :data:`DETOUR_FACTOR` times the straight distance and slow-downs of at most
    :data:`ARRIVAL_SLACK_S` (and at most ``d / v_fast``: the window shrinks to one instant at the start), no
    later than ``t0 + DETOUR_FACTOR d / v_fast + min(ARRIVAL_SLACK_S, d / v_fast)``. A point is invalid
    when, at some time of its window, it is within a moving radar's coverage radius + margin + buffer + the
    *growing margin*: the prediction assumes the radar keeps its reported velocity, and the margin grows
    with the prediction's horizon ``tau = t - t0`` by :data:`MARGIN_GROWTH` x the radar's speed x ``tau`` (a
    quarter of the distance it drives: room for a change of course). The radar's positions over the window
    form a segment (it stops at the bounds), so the test is a distance to a segment, vectorised over points.
    The trajectory built from the plan is then checked with the exact time of each of its samples
    (:func:`detected_at`), which the window bounds.
"""

from __future__ import annotations

import copy
from collections.abc import Sequence
from typing import TYPE_CHECKING, Required, TypedDict, Unpack

import numpy as np
from numpy.typing import ArrayLike

from radarfly.planning.validity import ValidityChecker
from radarfly.world import World
from radarfly.world.radar import Radar

if TYPE_CHECKING:
    from radarfly.scenario import Scenario

#: A path is taken to be at most this many times the straight distance from the replan's start.
DETOUR_FACTOR = 1.3
#: Slow-downs (turns, the end ramps) add at most this much to the arrival time, s (less near the start:
#: at most the time to fly the distance at ``v_fast``, so the window is one instant at the start itself).
ARRIVAL_SLACK_S = 5.0
#: The margin kept from a moving radar grows by this share of the distance it drives over the horizon.
MARGIN_GROWTH = 0.25


def threats_present(world: World) -> bool:
    """Whether some radar of ``world`` appears after take-off or moves (the replanner's condition)."""
    return any(r.appears_at > 0.0 or r.is_moving for r in world.radars)


def known_radars(world: World, t: float) -> tuple[list[int], list[int]]:
    """Indices of the radars known at ``t`` (on at ``t``): ``(still, moving)``."""
    still: list[int] = []
    moving: list[int] = []
    for i, r in enumerate(world.radars):
        if bool(r.on_at(t)):
            (moving if r.is_moving else still).append(i)
    return still, moving


def sub_world(world: World, indices: Sequence[int]) -> World:
    """The world with only the radars ``indices`` (the same terrain, bounds, bound radars and vehicle RCS)."""
    return World(
        world.terrain,
        [world.radars[i] for i in indices],
        world.bounds,
        terrain_masking=world.terrain_masking,
        rcs=world.rcs,
    )


def known_world(world: World, t: float = 0.0) -> World:
    """The world of the still radars on at ``t`` (the moving ones are :class:`TimedChecker`'s)."""
    return sub_world(world, known_radars(world, t)[0])


def growth_margin(radar: Radar, horizon: ArrayLike) -> np.ndarray:
    """The margin added for a prediction ``horizon`` s ahead, m: ``MARGIN_GROWTH x speed x horizon``."""
    speed = float(np.hypot(*radar.velocity))
    return MARGIN_GROWTH * speed * np.maximum(np.asarray(horizon, dtype=float), 0.0)


def detected_at(world: World, points: ArrayLike, t: ArrayLike, margin: float = 0.0) -> np.ndarray:
    """Whether each point is detected at its time ``t`` (scalar or one per point), (N,) bool.

    Only the radars on at a point's time count, at their positions then; ``margin`` (m) inflates every
    coverage sphere: ``world.detected(points, t, margin)``.
    """
    p = np.asarray(points, dtype=float).reshape(-1, 3)
    tt = np.broadcast_to(np.asarray(t, dtype=float), (len(p),))
    return np.asarray(world.detected(p, t=tt, margin=margin), dtype=bool)


def mover_reach(radar: Radar, horizon: ArrayLike, margin: float) -> np.ndarray:
    """Radius kept from a moving radar's antenna ``horizon`` s ahead: R + ``margin`` + the growth, m."""
    return radar.coverage_radius + margin + growth_margin(radar, horizon)


class CheckerSettings(TypedDict, total=False):
    """The keywords of :class:`~radarfly.planning.validity.ValidityChecker` after the world."""

    clearance: Required[float]
    margin: Required[float]
    resolution: float
    buffer: float
    sphere_buffer: float | None
    shadow_buffer: float | None


class TimedChecker(ValidityChecker):
    """A :class:`ValidityChecker` of the still radars + time-indexed constraints of moving ones.

    Parameters
    ----------
    world
        The world of the still radars known at ``t0`` (:func:`known_world`): the fast static kernel.
    movers
        The moving radars known at ``t0`` (bound radars of the full world).
    start
        Where the vehicle is at ``t0`` (the plan's start), m.
    t0
        The time of ``start``, s.
    v_fast
        The fastest the vehicle flies, m/s (``trajectory.v_max``).
    full_bounds
        The bounds at which the movers stop (the full world's).
    **kwargs
        :class:`ValidityChecker`'s (``clearance``, ``margin``, ``resolution``, buffers).
    """

    def __init__(
        self,
        world: World,
        movers: Sequence[Radar],
        *,
        start: ArrayLike,
        t0: float,
        v_fast: float,
        full_bounds: ArrayLike | None = None,
        **kwargs: Unpack[CheckerSettings],
    ) -> None:
        super().__init__(world, **kwargs)
        self.movers = tuple(movers)
        self.start = np.asarray(start, dtype=float).reshape(3)
        self.t0 = float(t0)
        self.v_fast = float(v_fast)
        self.full_bounds = np.asarray(world.bounds if full_bounds is None else full_bounds, dtype=float)

    def arrival_window(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Earliest and latest times the vehicle can be at each point (module docstring), (N,) s each."""
        d = np.linalg.norm(np.asarray(points, dtype=float).reshape(-1, 3) - self.start, axis=1)
        early = self.t0 + d / self.v_fast
        late = self.t0 + DETOUR_FACTOR * d / self.v_fast + np.minimum(ARRIVAL_SLACK_S, d / self.v_fast)
        return early, late

    def _invalid_chunk(self, p: np.ndarray) -> np.ndarray:
        bad = super()._invalid_chunk(p)
        if self.movers:
            bad |= self.mover_conflict(p)
        return bad

    def mover_conflict(self, p: np.ndarray) -> np.ndarray:
        """Whether a moving radar can reach each point (N, 3) while the vehicle may be there, (N,) bool."""
        p = np.asarray(p, dtype=float).reshape(-1, 3)
        early, late = self.arrival_window(p)
        out = np.zeros(len(p), dtype=bool)
        for r in self.movers:
            a = r.xy_at(early, self.full_bounds)
            b = r.xy_at(late, self.full_bounds)
            ab = b - a
            q = p[:, :2] - a
            den = np.einsum("ij,ij->i", ab, ab)
            s = np.clip(np.einsum("ij,ij->i", q, ab) / np.where(den > 0.0, den, 1.0), 0.0, 1.0)
            near = a + s[:, None] * ab
            az = self.terrain.height(near[:, 0], near[:, 1]) + r.mast
            dh = p[:, :2] - near
            dist = np.sqrt(np.einsum("ij,ij->i", dh, dh) + (p[:, 2] - az) ** 2)
            reach = mover_reach(r, late - self.t0, self.margin + self.sphere_buffer)
            out |= dist <= reach
        return out

    def loosened(self, by: float) -> TimedChecker:
        """A copy with every buffer ``by`` m smaller (at least 0): the same tables, picture and windows.

        The replan's tolerance for the junction's own edge (:func:`radarfly.planning.repair.splice_with_end`):
        a shallow copy (the stacked tables are shared, not rebuilt: they reach the full buffer, which is
        beyond the smaller one) with the derived thresholds recomputed as ``ValidityChecker.__init__`` does
        (``tests/test_replan_splice.py`` checks it against a checker built with the smaller buffers).
        """
        out = copy.copy(self)
        out.buffer = max(0.0, self.buffer - by)
        out.sphere_buffer = max(0.0, self.sphere_buffer - by)
        out.shadow_buffer = max(0.0, self.shadow_buffer - by)
        out._floor = self.clearance + out.buffer
        out._inner = np.asarray(self.world.bounds, dtype=float) + np.array([out.buffer, -out.buffer])
        out.reach = np.array([r.coverage_radius + self.margin + out.sphere_buffer for r in self.radars])
        return out


def timed_checker(
    world: World,
    scn: Scenario,
    *,
    start: ArrayLike,
    t0: float,
    still: World | None = None,
    margin: float | None = None,
) -> TimedChecker:
    """The planners' checker for ``scn`` at time ``t0`` from ``start``: the threat picture known at ``t0``.

    ``still`` reuses a :func:`known_world` already built for the same still radars (its stacked tables);
    ``margin`` overrides ``mission.margin``. The buffers are those of
    :func:`radarfly.planning.problem.make_problem` (the filter's band, the shadow depth).
    """
    from radarfly.planning.validity import SMOOTHING_BUFFER

    still_idx, moving_idx = known_radars(world, t0)
    base = sub_world(world, still_idx) if still is None else still
    return TimedChecker(
        base,
        [world.radars[i] for i in moving_idx],
        start=start,
        t0=t0,
        v_fast=float(scn.trajectory.v_max),
        full_bounds=world.bounds,
        clearance=scn.mission.clearance,
        margin=scn.mission.margin if margin is None else float(margin),
        resolution=scn.planner.edge_resolution,
        buffer=SMOOTHING_BUFFER + scn.planner.safety_band,
        shadow_buffer=max(SMOOTHING_BUFFER, scn.planner.shadow_depth),
    )


__all__ = [
    "ARRIVAL_SLACK_S",
    "DETOUR_FACTOR",
    "MARGIN_GROWTH",
    "TimedChecker",
    "detected_at",
    "growth_margin",
    "known_radars",
    "known_world",
    "mover_reach",
    "sub_world",
    "threats_present",
    "timed_checker",
]
