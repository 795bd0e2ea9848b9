"""Replanning from the vehicle's own state when the safety filter holds it back.

The replanner (:mod:`radarfly.planning.replan`) normally starts a replan from the *reference's* state one
latency ahead: the vehicle tracks its reference to a fraction of a metre, so that state predicts the
vehicle's and the new spline is blended onto the old one C^2. When the CBF filter holds the vehicle out of a
coverage the reference runs into, that prediction fails: the reference runs on, the vehicle stays at the
coverage's edge, and a plan checked from the reference's position reports the way ahead as clear while the
vehicle never gets there. This module gives the replanner what it needs then:

* :func:`tracking_bound`: the tracking error beyond which the reference no longer stands for the vehicle,
  the braking distance at cruise, ``v_max^2 / (2 a_max)``. A vehicle further than that from its reference is
  one the position loop cannot bring onto it within one stop: the pull is saturated, the reference's state
  is no prediction of the vehicle's, and a spline started there is one the vehicle is not on. (The cascade
  tracks the planner's splines to well under a metre: only a held vehicle crosses it.)
* :class:`VehicleTrack` and :class:`TakeOver`: the new reference of a replan from the vehicle's state.
  From the junction ``t_j`` it starts at the vehicle's predicted state (``p + v (t_j - t)``, velocity ``v``,
  zero acceleration, the vehicle's yaw) and blends C^2 into the new spline
  (:class:`~radarfly.planning.stitch.StitchedTrajectory` of the track and the spline). Before ``t_j`` it
  is the old reference. At ``t_j`` the reference is continuous with the *vehicle's* state, not with the old
  reference (which the vehicle was not on): the replan's event says so (``from_vehicle``).
* :func:`start_margin`: the margin at which a start held close to a coverage is still a valid start. The
  filter holds the vehicle at about the mission's margin outside the coverage, a few metres inside the
  planner's own (margin + smoothing buffer + safety band), so the full-margin search refuses it. The
  replanner then plans at this margin, not at zero: a path planned at zero margin runs where the filter
  (which keeps the full margin) does not let the vehicle go, and the vehicle stalls again.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from radarfly.interfaces import Reference, SampledTrajectoryLike, Samples
from radarfly.planning.stitch import PlannedReference, StitchedTrajectory, junctions_of

if TYPE_CHECKING:
    from radarfly.scenario import Scenario
    from radarfly.world import World

#: What a start's margin is lowered by below its own distance to the nearest coverage, m (so that the
#: start is strictly valid at the margin :func:`start_margin` returns, whatever the checker's rounding).
START_MARGIN_SLACK_M = 0.5



def tracking_bound(scn: Scenario) -> float:
    """The tracking error beyond which a replan starts from the vehicle's state, ``v_max^2 / (2 a_max)``."""
    v, a = float(scn.trajectory.v_max), float(scn.trajectory.a_max)
    return v * v / (2.0 * a)


def start_margin(
    world: World, known: list[int], point: np.ndarray, t: float, margin: float, buffer: float
) -> float:
    """The largest margin (<= ``margin``) at which ``point`` clears the known radars' spheres at ``t``, m.

    ``|p - antenna(t)| - R - buffer - START_MARGIN_SLACK_M`` for the nearest known radar on at ``t``
    (``buffer``: the checker's sphere buffer), clipped to ``[0, margin]``; ``margin`` when none is known.
    """
    if not known:
        return float(margin)
    m = np.asarray(world.radar_margin(np.asarray(point, dtype=float)[None, :], t), dtype=float)[0]
    nearest = float(np.min(m[known]))
    return float(np.clip(nearest - buffer - START_MARGIN_SLACK_M, 0.0, margin))


class VehicleTrack:
    """The vehicle's predicted state from ``t0``: ``pos + vel (t - t0)``, zero acceleration, yaw held."""

    def __init__(self, pos: np.ndarray, vel: np.ndarray, yaw: float, t0: float) -> None:
        self.pos = np.asarray(pos, dtype=float).reshape(3)
        self.vel = np.asarray(vel, dtype=float).reshape(3)
        self.yaw = float(yaw)
        self.t0 = float(t0)
        self.duration = float("inf")

    def sample_many(self, ts: np.ndarray) -> Samples:
        """Samples at ``ts`` as :meth:`Trajectory.sample_many` (pos, vel, acc, yaw, yaw rate)."""
        t = np.asarray(ts, dtype=float).reshape(-1)
        n = len(t)
        pos = self.pos + (t - self.t0)[:, None] * self.vel
        return pos, np.tile(self.vel, (n, 1)), np.zeros((n, 3)), np.full(n, self.yaw), np.zeros(n)


class TakeOver:
    """The old reference until ``t_join``, then the vehicle's track blended C^2 into ``new`` (module doc).

    Parameters
    ----------
    old
        The reference flown so far.
    track
        The vehicle's predicted state from ``t_join`` (:class:`VehicleTrack`).
    new
        The new plan's spline (passing its first waypoint at ``offset``).
    t_join, offset, blend_s
        As :class:`~radarfly.planning.stitch.StitchedTrajectory`'s.
    """

    def __init__(
        self,
        old: SampledTrajectoryLike,
        track: VehicleTrack,
        new: PlannedReference,
        t_join: float,
        offset: float,
        blend_s: float,
    ):
        self.old = old
        self.t_join = float(t_join)
        self.after = StitchedTrajectory(track, new, self.t_join, offset, blend_s)
        self.duration = self.after.duration
        self.junctions: list[float] = [*junctions_of(old), self.t_join]
        self.waypoints = new.waypoints
        self.v_max = new.v_max
        self.a_max = new.a_max

    def sample_many(self, ts: np.ndarray) -> Samples:
        """Samples at ``ts`` clamped to ``[0, duration]`` (as :meth:`StitchedTrajectory.sample_many`)."""
        t = np.clip(np.asarray(ts, dtype=float).reshape(-1), 0.0, self.duration)
        before = t < self.t_join
        # both pieces at every time (each clamps or extrapolates outside its own part), then picked per time
        old, after = self.old.sample_many(t), self.after.sample_many(t)
        pick = [
            np.where(before[:, None] if np.ndim(x) == 2 else before, x, y)
            for x, y in zip(old, after, strict=True)
        ]
        return pick[0], pick[1], pick[2], pick[3], pick[4]

    def sample(self, t: float) -> Reference:
        """The reference at ``t`` (s)."""
        pos, vel, acc, yaw, rate = self.sample_many(np.array([float(t)]))
        return Reference(pos[0], vel[0], acc[0], float(yaw[0]), float(rate[0]))

    # the same sampling of the whole reference as a stitched one's (it reads duration, v_max, sample_many)
    positions = StitchedTrajectory.positions

    def __repr__(self) -> str:
        return f"TakeOver({len(self.junctions)} junctions, {self.duration:.1f} s)"


__all__ = ["START_MARGIN_SLACK_M", "TakeOver", "VehicleTrack", "start_margin", "tracking_bound"]
