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

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, Protocol

import numpy as np

from radarfly.world.detection import detection_probability, look_times
from radarfly.world.horizon_stack import HorizonStack
from radarfly.world.looks import look_model
from radarfly.world.step_looks import StepLooks, step_looks
from radarfly.world.threats import antenna_at
from radarfly.world.tracker_kernel import extend_continuous

if TYPE_CHECKING:
    from radarfly.interfaces import SampledTrajectoryLike
    from radarfly.world.detection import LookModel
    from radarfly.world.radar import Radar
    from radarfly.world.rcs import AspectRCS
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
        else:
            d, sees = still_reach(world, radar, p)
        model = look_model(radar, vehicle)
        pds.append(look_pd(world, radar, model, vehicle, t[idx], p, euler[idx], ok[idx], d, sees))
        index.append(idx)
    return FlightDetection(names, index, pds, n, [float(r.scan_period) == 0.0 for r in world.radars])


def scanned_detection(
    world: World, n: int, dt: float, states: Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]]
) -> FlightDetection | None:
    """:func:`flight_detection` of a track of ``n`` samples every ``dt`` s, reading only the looks' samples.

    ``states(idx)`` gives the positions and attitudes (m, 3) of the samples ``idx`` (sorted, unique): a
    spline is evaluated only where a radar looks, the same numbers as :func:`flight_detection` over the
    whole track when ``states`` is pointwise (the same samples give the same bits). None when a radar
    looks continuously or the world has timed radars (every sample counts there: call
    :func:`flight_detection`).
    """
    names = [r.name for r in world.radars]
    if n <= 0 or not world.radars:
        return None
    if world.has_timed_radars or any(float(r.scan_period) == 0.0 for r in world.radars):
        return None
    t = dt * np.arange(n)
    index = [_look_samples(t, dt, float(r.scan_period)) for r in world.radars]
    used = np.unique(np.concatenate(index))
    pos, euler = (np.asarray(a, dtype=float) for a in states(used))
    ok = np.all(np.isfinite(pos), axis=1) & np.all(np.isfinite(euler), axis=1)
    safe_pos = np.where(ok[:, None], pos, world.bounds[:, 0])
    vehicle = world.rcs
    pds = []
    for radar, idx in zip(world.radars, index, strict=True):
        rows = np.searchsorted(used, idx)
        p = safe_pos[rows]
        d, sees = still_reach(world, radar, p)
        model = look_model(radar, vehicle)
        pds.append(look_pd(world, radar, model, vehicle, t[idx], p, euler[rows], ok[rows], d, sees))
    return FlightDetection(names, index, pds, n, [False] * len(names))


def still_reach(world: World, radar: Radar, p: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Slant range (m) of a still radar to the points ``p`` (m, 3) and whether it sees them within reach.

    Line of sight is tested only for the points within the cut-off (as ``world.exposure``).
    """
    d = np.asarray(radar.distance(p), float)
    sees = d <= radar.exposure_range
    if world.terrain_masking and sees.any():
        sees[sees] = radar.visible(p[sees])
    return d, sees


def look_pd(
    world: World,
    radar: Radar,
    model: LookModel,
    vehicle: AspectRCS,
    t: np.ndarray,
    p: np.ndarray,
    euler: np.ndarray,
    ok: np.ndarray,
    d: np.ndarray,
    sees: np.ndarray,
    rcs: np.ndarray | None = None,
) -> np.ndarray:
    """Pd of the looks of ``radar`` at the samples ``(t, p, euler)`` (0 for a masked or failed sample).

    ``model`` is :func:`~radarfly.world.looks.look_model` of the radar for ``vehicle`` (the world's
    :class:`AspectRCS`), ``ok`` marks the finite samples, ``d`` and ``sees`` the slant range (+inf: the radar
    is off) and the line of sight; ``rcs`` the cross-section the antenna sees (None: computed here). The one
    look model of :func:`flight_detection` and of :class:`DetectionTracker`.
    """
    counted = sees & ok & (d <= radar.exposure_range)  # +inf distance: the radar is off
    if rcs is None:
        rcs = vehicle.seen_from(antenna_at(world, radar, t), p, np.where(ok[:, None], euler, 0.0))
    return np.asarray(model.pd(np.where(counted, d, radar.coverage_radius), rcs, counted), dtype=float)


def _grown(old: np.ndarray, size: int, n: int) -> np.ndarray:
    """``old`` (rows first) in an array of ``size`` zero rows, its first ``n`` rows kept."""
    new = np.zeros((size,) + old.shape[1:])
    new[:n] = old[:n]
    return new


class DetectionTracker:
    """The looks of :func:`flight_detection` taken sample by sample, as a flight is flown.

    The samples are at ``0, dt, 2 dt, ...`` (:meth:`extend` appends them); after any number of them,
    :attr:`probability` equals :func:`flight_detection`'s over the same track (``probabilities[0]``, the
    metric ``detection_probability``) up to the order of a sum. A scanning radar's look at ``j T`` is taken
    once the track's last time reaches it (:func:`~radarfly.world.detection.look_times`), at the sample
    nearest it; a continuous radar looks at every sample and enters as the largest Pd so far.

    :meth:`extend` returns each radar's Pd of the looks that fell in the call: the largest Pd of the new
    samples for a continuous radar, ``1 - prod(1 - Pd)`` of its new looks for a scanning one. It also keeps
    every radar's slant range, line of sight and one look's Pd at the last sample (:attr:`distance_now`,
    :attr:`sees_now`, :attr:`pd_now`), whether a look fell there or not.
    """

    def __init__(self, world: World, dt: float, capacity: int = 4096) -> None:
        self.world = world
        self.dt = float(dt)
        self.radars = list(world.radars)
        self.vehicle = world.rcs
        self.models = [look_model(r, self.vehicle) for r in self.radars]
        self.periods = [float(r.scan_period) for r in self.radars]
        self._all_continuous = all(period == 0.0 for period in self.periods)
        self._continuous = np.array([period == 0.0 for period in self.periods], dtype=bool)
        self.timed = world.has_timed_radars
        self.reach = np.array([float(r.exposure_range) for r in self.radars])
        still_flat = not self.timed and all(r.earth.is_flat for r in self.radars)
        self._antennas = np.array([r.antenna for r in self.radars]) if still_flat and self.radars else None
        self._stack: HorizonStack | None = None
        horizons: list[Any] = [r.horizon for r in self.radars]
        if self._antennas is not None and all(h is not None and not h.lowering for h in horizons):
            self._stack = HorizonStack(horizons)  # every radar's line of sight in one gather
        self._fast = step_looks(world, self.models, self.vehicle)
        self.compiled = bool(self._all_continuous and self._fast is not None and self._fast.compiled_pd)
        """Whether :meth:`extend` runs as one compiled loop (:mod:`radarfly.world.tracker_kernel`): every
        radar continuous and :class:`StepLooks` compiled for all; False takes the array path."""
        k = len(self.radars)
        self.t = np.zeros(capacity)
        self.pos = np.zeros((capacity, 3))
        self.euler = np.zeros((capacity, 3))
        self.n = 0
        self._max_pd = np.zeros(k)
        self._log_miss = np.zeros(k)
        self._n_looks = [0] * k
        self.pd_now = np.zeros(k)
        self.sees_now = np.zeros(k, dtype=bool)
        self.distance_now = np.full(k, np.inf)

    def _grow(self, need: int) -> None:
        size = max(need, 2 * len(self.t))
        self.t, self.pos, self.euler = (_grown(a, size, self.n) for a in (self.t, self.pos, self.euler))

    def _distances(
        self, idx: np.ndarray, p: np.ndarray, ground: np.ndarray | None = None
    ) -> tuple[np.ndarray, np.ndarray]:
        """Slant ranges (m, K) and lines of sight (m, K) of every radar to the samples ``idx`` at ``p``.

        ``ground``: the terrain height under ``p`` if the caller has it (None: evaluated here).
        """
        k = len(self.radars)
        if self.timed:
            tt = self.t[idx]
            d = np.asarray(self.world.radar_margin(p, tt), float) + [r.coverage_radius for r in self.radars]
            return d, np.asarray(self.world.visible(p, tt), bool)
        if self._antennas is not None:  # still radars on a flat Earth: the ranges at once, LOS where in reach
            d = np.linalg.norm(p[:, None, :] - self._antennas[None, :, :], axis=-1)
            sees = d <= self.reach
            if self.world.terrain_masking and self._stack is not None and sees.any():
                if ground is None:
                    ground = self.world.terrain.height(p[:, 0], p[:, 1])
                above = p[:, 2] > ground
                return d, sees & above[:, None] & self._stack.visible(p)
            if self.world.terrain_masking and sees.any():  # an Earth's curvature in a table: one by one
                for j in np.flatnonzero(sees.any(axis=0)):
                    col = sees[:, j]
                    col[col] = self.radars[j].visible(p[col])
            return d, sees
        d, sees = np.empty((len(idx), k)), np.empty((len(idx), k), dtype=bool)
        for c, radar in enumerate(self.radars):
            d[:, c], sees[:, c] = still_reach(self.world, radar, p)
        return d, sees

    def _looks(
        self,
        idx: np.ndarray,
        tt: np.ndarray,
        safe: np.ndarray,
        eul: np.ndarray,
        ok: np.ndarray,
        all_ok: bool,
        ground: np.ndarray | None,
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Slant ranges, counted looks and their Pd (m, K) radar by radar (the general path)."""
        k = len(self.radars)
        d, sees = self._distances(idx, safe, ground if self._all_continuous and all_ok else None)
        pd = np.zeros((len(idx), k))
        counted = sees & (d <= self.reach)
        if not all_ok:
            counted &= ok[:, None]
        cols = np.flatnonzero(counted.any(axis=0)).tolist()
        rcs = None
        if self._antennas is not None and cols:  # still antennas: every radar's aspect in one call
            att = eul if all_ok else np.where(ok[:, None], eul, 0.0)
            rcs = self.vehicle.seen_from(self._antennas[cols, None, :], safe[None, :, :], att[None, :, :])
        for c, j in enumerate(cols):
            pd[:, j] = look_pd(
                self.world,
                self.radars[j],
                self.models[j],
                self.vehicle,
                tt,
                safe,
                eul,
                ok,
                d[:, j],
                sees[:, j],
                None if rcs is None else rcs[c],
            )
        return d, counted, pd

    @property
    def step_looks(self) -> StepLooks | None:
        """The array evaluation of the looks when every radar looks continuously (else None).

        Then a call's looks are at its new samples alone, so a caller may evaluate those of several
        trackers of one world at once (:meth:`StepLooks.ranges`, :meth:`StepLooks.pd`) and hand each its
        rows (``extend(..., evaluated=...)``).
        """
        return self._fast if self._all_continuous else None

    def extend(
        self,
        pos: np.ndarray,
        euler: np.ndarray,
        ground: np.ndarray | None = None,
        evaluated: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None,
    ) -> np.ndarray:
        """Append samples ``pos``, ``euler`` (m, 3) at the next times; return each radar's Pd of the call.

        The returned array (K,) holds the Pd of the looks that fell in the call (class docstring).
        ``ground`` (m,): the terrain height under the new samples, if the caller has it (saves one terrain
        evaluation; the same values either way). ``evaluated``: ``(slant ranges, counted, Pd)`` (m, K) of the
        new samples from :attr:`step_looks`, if the caller evaluated them (finite samples only).
        """
        pos = np.asarray(pos, dtype=float).reshape(-1, 3)
        euler = np.asarray(euler, dtype=float).reshape(-1, 3)
        m, n0 = len(pos), self.n
        n1 = n0 + m
        if n1 > len(self.t):
            self._grow(n1)
        k = len(self.radars)
        fast = self._fast
        take_compiled = ground is not None or not self.world.terrain_masking  # the kernel needs the ground
        if self.compiled and evaluated is None and m and take_compiled:
            step = self._extend_compiled(pos, euler, ground, n0)
            self.n = n1
            if step is not None:
                return step
        else:
            self.t[n0:n1] = self.dt * np.arange(n0, n1)
            self.pos[n0:n1] = pos
            self.euler[n0:n1] = euler
            self.n = n1
        step = np.zeros(k)
        if not k or not m:
            return step
        if self._all_continuous:  # every radar looks at every new sample
            looks: list[np.ndarray] = []
            idx = np.arange(n0, n1)
        else:  # a scanning radar's new looks: j T up to the last time (look_times' count), nearest sample
            t_last = float(self.t[n1 - 1])
            looks = []
            for j, period in enumerate(self.periods):
                if period == 0.0:
                    looks.append(np.arange(n0, n1))
                    continue
                count = int(math.floor(t_last / period * (1.0 + 1e-12))) + 1
                times = np.arange(self._n_looks[j], count) * period
                self._n_looks[j] = max(count, self._n_looks[j])
                looks.append(np.clip(np.rint(times / self.dt).astype(np.intp), 0, n1 - 1))
            idx = np.unique(np.concatenate([*looks, [n1 - 1]]))
        p, eul = self.pos[idx], self.euler[idx]
        ok = np.asarray(np.isfinite(p).all(axis=1) & np.isfinite(eul).all(axis=1))
        all_ok = bool(ok.all())
        safe = p if all_ok else np.where(ok[:, None], p, self.world.bounds[:, 0])
        tt = self.t[idx]
        if evaluated is not None and self._all_continuous and all_ok:
            d, counted, pd = evaluated
        elif fast is not None and all_ok:  # every radar at once (radarfly.world.step_looks)
            g = ground if ground is not None and int(idx[0]) >= n0 else None
            d, counted, movers = fast.ranges(p, tt, None if g is None else g[idx - n0])
            pd = fast.pd(p, eul, d, counted, movers)
        else:
            d, counted, pd = self._looks(idx, tt, safe, eul, ok, all_ok, ground)
        self.pd_now = pd[-1]
        self.sees_now = counted[-1]
        self.distance_now = d[-1]
        if self._all_continuous:
            step = pd.max(axis=0)
            np.maximum(self._max_pd, step, out=self._max_pd)
            return step
        row = {int(i): r for r, i in enumerate(idx)}
        for j, look in enumerate(looks):
            if not len(look):
                continue
            p_look = pd[[row[int(i)] for i in look], j]
            if self.periods[j] == 0.0:
                step[j] = float(np.max(p_look))
                self._max_pd[j] = max(self._max_pd[j], step[j])
            else:
                with np.errstate(divide="ignore"):
                    miss = np.log1p(-p_look)
                self._log_miss[j] += float(np.sum(miss))
                step[j] = float(-np.expm1(np.sum(miss)))
        return step

    def _extend_compiled(
        self, pos: np.ndarray, euler: np.ndarray, ground: np.ndarray | None, n0: int
    ) -> np.ndarray | None:
        """:meth:`extend`'s samples appended and their looks taken by the compiled loop.

        None if a sample is not finite (nothing evaluated: the array path takes the call).
        """
        fast = self._fast
        assert fast is not None
        m, k = len(pos), len(self.radars)
        g = np.zeros(m) if ground is None else np.ascontiguousarray(ground, dtype=float).reshape(m)
        d, pd = np.empty((m, k)), np.empty((m, k))
        counted = np.empty((m, k), dtype=np.bool_)
        step = np.empty(k)
        ok = extend_continuous(
            np.ascontiguousarray(pos), np.ascontiguousarray(euler), g, n0, self.dt, self.t, self.pos,
            self.euler, fast._radar_table, fast.timed, fast.masking, fast._horizon_table, fast._slopes,
            fast.antennas, fast._aspect, fast._look_table, fast._knots, fast._slope, d, counted, pd,
            self._max_pd, step,
        )  # fmt: skip
        if not ok:
            return None
        self.pd_now, self.sees_now, self.distance_now = pd[-1], counted[-1], d[-1]
        return step

    def _logs(self) -> list[float]:
        """Each radar's log P(not seen) so far: ``log(1 - max Pd)`` continuous, the looks' sum scanning."""
        cont = self._continuous.tolist()
        return [
            _log1m(p) if c else lm
            for p, c, lm in zip(self._max_pd.tolist(), cont, self._log_miss.tolist(), strict=True)
        ]

    @property
    def probability(self) -> float:
        """P(seen at least once by any radar) over the samples so far (the metric's combination)."""
        total = 0.0  # summed in order from 0.0: np.sum's own order for fewer than 8 radars
        if self._all_continuous:  # each radar's largest Pd so far (the env reads this every step)
            for p in self._max_pd.tolist():
                total += math.log1p(-p) if p < 1.0 else _log1m(p)
            return -math.expm1(total) + 0.0
        for v in self._logs():
            total += v
        return -math.expm1(total) + 0.0

    @property
    def per_radar(self) -> list[float]:
        """P(seen at least once) by each radar so far, scenario order."""
        return [-math.expm1(v) + 0.0 for v in self._logs()]

    def track(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The samples so far: ``t`` (n,), ``pos`` and ``euler`` (n, 3) (copies)."""
        n = self.n
        return self.t[:n].copy(), self.pos[:n].copy(), self.euler[:n].copy()


def _log1m(p: float) -> float:
    """``log(1 - p)`` as numpy's ``log1p(-p)``: -inf at 1, nan above (where ``math.log1p`` raises)."""
    if p >= 1.0:
        return -math.inf if p == 1.0 else math.nan
    return math.log1p(-p)


def combine_step(step_pd: np.ndarray) -> float:
    """The per-step detection cost: the looks' Pd of one step combined over radars, ``1 - prod(1 - Pd)``.

    In the log domain (``-expm1(sum log1p(-Pd))``), on Python floats: a step has a handful of radars.
    """
    total = 0.0
    for p in np.asarray(step_pd, dtype=float).ravel().tolist():
        total += _log1m(p)
    return -math.expm1(total) + 0.0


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
    "DetectionTracker",
    "FlightDetection",
    "combine_step",
    "detection_curve",
    "detection_metrics",
    "flight_detection",
    "look_pd",
    "reference_euler",
    "scanned_detection",
    "still_reach",
    "trajectory_detection",
]
