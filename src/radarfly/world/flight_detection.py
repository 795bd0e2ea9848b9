"""The probability that the radars detect the vehicle at least once along a flown track.

For each radar, in scenario order (docs/detection.md, "Along a flight"):

* **looks** at ``0, T, 2T, ...`` up to the flight's last logged time for ``scan_period`` T > 0, each one
  independent of the others; for T = 0 (a continuous look, the default) the radar watches
  every logged step (the controller period ``log.dt``), and those looks are **one correlated look**: the
  radar sees the vehicle at least once with probability ``max_k Pd_k`` (see below). A look's state is the
  logged sample nearest its time (T > 0: within dt / 2);
* **one look's Pd**: the radar's exact :func:`~radarfly.world.looks.look_model` (the Swerling-0 table or the
  Swerling 1 / 3 closed forms, never North) at the slant range, for the cross-section of the aspect the
  flown attitude presents to the antenna (:meth:`AspectRCS.seen_from` with the logged Euler angles);
* **a masked look counts zero**: no line of sight (terrain), beyond the radar's exposure cut-off, or the
  radar not on yet (``appears_at``; the world's timed queries give the distance and the line of sight of a
  radar that appears or moves, at the look's time);
* ``P_radar = 1 - prod_k (1 - Pd_k)`` for a scanning radar, ``P_radar = max_k Pd_k`` for a continuous
  look, and over the radars ``P = 1 - prod_i (1 - P_i)`` (radars independent, in the log domain).

Why a continuous look is one correlated look (docs/detection.md, "A continuous look"): 100 independent
trials a second would make any flight near coverage "seen" almost surely (P = 1.0 on open, 8 m outside
every sphere), a number that depends on the log's step and not on the radar. A radar that dwells on its
target integrates the echoes of the dwell into one decision; the limit of full correlation is a single
threshold draw, for which the chance of at least one detection is the largest Pd met along the flight:
the deterministic model, in which a point is detected once its Pd reaches ``pd_at_range``, made a
probability. It is the lower bound of the independent-looks product, which a finite ``scan_period`` gives.

The metrics ``detection_probability`` and ``detection_probability_per_radar`` (binding names) are
:func:`detection_metrics`; :meth:`FlightDetection.over_time` is the curve the figures draw.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, Protocol

import numpy as np

from radarfly.world.detection import detection_probability, look_times
from radarfly.world.looks import look_model
from radarfly.world.threats import antenna_at

if TYPE_CHECKING:
    from radarfly.interfaces import SampledTrajectoryLike
    from radarfly.world.world import World


@dataclass(frozen=True)
class FlightDetection:
    """The looks of every radar along one flight and their detection probabilities."""

    names: list[str]
    """The radars, in scenario order."""
    look_index: list[np.ndarray]
    """Per radar: the logged sample of each look."""
    pd: list[np.ndarray]
    """Per radar: Pd of each look (0 for a masked look)."""
    n_steps: int
    """Number of logged steps."""
    continuous: list[bool] = field(default_factory=list)
    """Per radar: True for a continuous look (one correlated look: P = max Pd); empty = all scanning."""

    def _is_continuous(self, j: int) -> bool:
        return bool(self.continuous[j]) if self.continuous else False

    @property
    def probabilities(self) -> tuple[float, list[float]]:
        """``(P over all radars, [P per radar])``."""
        # a continuous look enters the independent-looks product as its one look of Pd max_k Pd_k
        looks = [
            np.array([np.max(pd, initial=0.0)]) if self._is_continuous(j) else pd
            for j, pd in enumerate(self.pd)
        ]
        return detection_probability(looks)

    def over_time(self) -> tuple[np.ndarray, np.ndarray]:
        """Probability of at least one detection by each logged step: over all radars (n,), per radar (n, K).

        A radar's curve steps up at its looks and is flat in between.
        """
        k = len(self.pd)
        logs = np.zeros((self.n_steps, k))
        for j, (idx, pd) in enumerate(zip(self.look_index, self.pd, strict=True)):
            with np.errstate(divide="ignore"):
                if self._is_continuous(j):  # the largest Pd so far (idx is every step, in order)
                    step_max = np.zeros(self.n_steps)
                    step_max[idx] = pd
                    logs[:, j] = np.log1p(-np.maximum.accumulate(step_max))
                    continue
                step = np.zeros(self.n_steps)
                np.add.at(step, idx, np.log1p(-pd))
            logs[:, j] = np.cumsum(step)
        return -np.expm1(logs.sum(axis=1)), -np.expm1(logs)


def _look_samples(t: np.ndarray, dt: float, scan_period: float) -> np.ndarray:
    """Logged sample of each look: every step when continuous, else the nearest to ``0, T, 2T, ...``."""
    n = len(t)
    if scan_period == 0.0:
        return np.arange(n)
    times = look_times(float(t[-1] - t[0]), scan_period, dt) + float(t[0])
    return np.clip(np.rint((times - t[0]) / dt).astype(np.intp), 0, n - 1)


def flight_detection(
    world: World, t: np.ndarray, pos: np.ndarray, euler: np.ndarray, dt: float
) -> FlightDetection:
    """The looks of every radar of ``world`` along a logged track.

    ``t`` (n,) s, ``pos`` and ``euler`` (n, 3), logged every ``dt`` s.
    """
    t = np.asarray(t, dtype=float)
    pos = np.asarray(pos, dtype=float)
    euler = np.asarray(euler, dtype=float)
    n = len(t)
    names = [r.name for r in world.radars]
    if n == 0 or not world.radars:
        empty = [np.zeros(0, dtype=np.intp) for _ in names]
        return FlightDetection(names, empty, [np.zeros(0) for _ in names], n)
    ok = np.all(np.isfinite(pos), axis=1) & np.all(np.isfinite(euler), axis=1)
    safe_pos = np.where(ok[:, None], pos, world.bounds[:, 0])  # a failed flight's last NaN sample: no look
    timed = world.has_timed_radars
    if timed:  # the world's timed queries: each radar on at the look's time, where it stands then
        dist = np.asarray(world.radar_margin(safe_pos, t), float)
        dist += np.array([r.coverage_radius for r in world.radars])
        seen = np.asarray(world.visible(safe_pos, t), bool)
    vehicle = world.rcs
    index, pds = [], []
    for k, radar in enumerate(world.radars):
        idx = _look_samples(t, dt, float(radar.scan_period))
        p = safe_pos[idx]
        if timed:
            d, sees = dist[idx, k], seen[idx, k]
        else:  # still radars: line of sight only for the looks within the cut-off (as world.exposure)
            d = np.asarray(radar.distance(p), float)
            sees = d <= radar.exposure_range
            if world.terrain_masking and sees.any():
                sees[sees] = radar.visible(p[sees])
        counted = sees & ok[idx] & (d <= radar.exposure_range)  # +inf distance: the radar is off
        rcs = vehicle.seen_from(antenna_at(world, radar, t[idx]), p, np.where(ok[idx, None], euler[idx], 0.0))
        pd = look_model(radar, vehicle).pd(np.where(counted, d, radar.coverage_radius), rcs, counted)
        index.append(idx)
        pds.append(np.asarray(pd, dtype=float))
    return FlightDetection(names, index, pds, n, [float(r.scan_period) == 0.0 for r in world.radars])


def reference_euler(acc: np.ndarray, yaw: np.ndarray, g: float = 9.81) -> np.ndarray:
    """Z-Y-X Euler angles (n, 3) of a vehicle that follows accelerations ``acc`` (n, 3) at yaw ``yaw`` (n,).

    Differential flatness: the thrust axis is ``acc + g e_z``, the body x axis the yaw heading projected
    normal to it (the attitude a perfect tracker flies).
    """
    zb = np.asarray(acc, dtype=float) + np.array([0.0, 0.0, g])
    zb /= np.linalg.norm(zb, axis=1, keepdims=True)
    heading = np.column_stack([np.cos(yaw), np.sin(yaw), np.zeros(len(zb))])
    yb = np.cross(zb, heading)
    yb /= np.linalg.norm(yb, axis=1, keepdims=True)
    xb = np.cross(yb, zb)
    return np.column_stack(
        [
            np.arctan2(yb[:, 2], zb[:, 2]),
            -np.arcsin(np.clip(xb[:, 2], -1.0, 1.0)),
            np.arctan2(xb[:, 1], xb[:, 0]),
        ]
    )


class FlownTrack(Protocol):
    """What the detection probability reads of a flight's log (:class:`radarfly.sim.FlightLog` is one)."""

    @property
    def t(self) -> np.ndarray:
        """Times of the logged steps (n,), s."""
        ...

    @property
    def pos(self) -> np.ndarray:
        """Positions (n, 3), m."""
        ...

    @property
    def euler(self) -> np.ndarray:
        """Attitudes (n, 3), rad."""
        ...

    @property
    def dt(self) -> float:
        """The logging period, s."""
        ...


def trajectory_detection(
    world: World, trajectory: SampledTrajectoryLike, dt: float = 0.01
) -> FlightDetection:
    """The looks along a reference (``duration``, ``sample_many``) flown perfectly, sampled every ``dt``.

    The planner benchmarks' mission detection probability of a plan: its spline at its time law, with
    the attitude of :func:`reference_euler`; a flight's own metric reads the flown log instead.
    """
    t = dt * np.arange(int(np.floor(float(trajectory.duration) / dt)) + 1)
    pos, _vel, acc, yaw, _rate = trajectory.sample_many(t)
    return flight_detection(world, t, pos, reference_euler(acc, yaw), dt)


def detection_curve(world: World | None, log: FlownTrack) -> np.ndarray | None:
    """P(seen at least once by any radar) by each logged step (n,), for the figures; None without a world."""
    if world is None or len(log.t) == 0:
        return None
    return flight_detection(world, log.t, log.pos, log.euler, float(log.dt)).over_time()[0]


def detection_metrics(world: World | None, log: FlownTrack) -> dict[str, Any]:
    """``detection_probability`` and ``detection_probability_per_radar`` of a log (0, [] without a world)."""
    if world is None:
        return {"detection_probability": 0.0, "detection_probability_per_radar": []}
    p_all, per_radar = flight_detection(world, log.t, log.pos, log.euler, float(log.dt)).probabilities
    # + 0.0: no look at all gives -expm1(0) = -0.0, reported as 0.0
    return {
        "detection_probability": p_all + 0.0,
        "detection_probability_per_radar": [p + 0.0 for p in per_radar],
    }


__all__ = [
    "FlightDetection",
    "detection_curve",
    "detection_metrics",
    "flight_detection",
    "reference_euler",
    "trajectory_detection",
]
