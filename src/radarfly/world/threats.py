"""Time in the world: the world's per-point queries when radars appear or move.

These answer :class:`~radarfly.world.World`'s queries for worlds with a radar that appears
(``appears_at > 0``) or moves (``velocity != 0``).

A query at times ``t`` (a scalar or one per point; None: t = 0, the radars on at 0 where they stand at 0)
counts radar k at point i only when it is on at ``t_i`` (:meth:`Radar.on_at`), with its antenna where the
station is at ``t_i`` (:meth:`Radar.xy_at`, held at the world's bounds) and terrain height + mast under it.

Terrain masking (docs/world.md, "Time in the world"): a radar that stands still - a pop-up included - keeps
its horizon table (the antenna never moves). A moving radar's table would have to be rebuilt for every
antenna position, so its line of sight is the exact ray march :func:`~radarfly.world.horizon.line_of_sight`
from the antenna at each point's time (one vectorised call per distinct time among the points in its reach;
on flat ground no march at all: every point above the ground is seen). Only the points a query needs are
marched (within ``R + margin`` for ``detected``, within the exposure range for the Pd).

:class:`World` sends a query here only when one of its radars is timed (:func:`has_timed`), so a world of
still radars on from take-off keeps its time-free code path, whatever ``t``.
"""

from __future__ import annotations

import hashlib
from collections import OrderedDict
from collections.abc import Callable, Sequence
from typing import Any, Protocol

import numpy as np
from numpy.typing import ArrayLike

from radarfly.world.horizon import line_of_sight
from radarfly.world.radar import Radar
from radarfly.world.terrain import Terrain

#: Points per chunk of a timed query (bounded memory, as in :mod:`radarfly.world.world`).
CHUNK = 65_536

#: The last few moving-radar line-of-sight answers (:meth:`RadarAtTimes.sees`), oldest first.
_SIGHT_CACHE: OrderedDict[tuple[Any, ...], np.ndarray] = OrderedDict()
_SIGHT_CACHE_SIZE = 16


def is_timed(radar: Radar) -> bool:
    """Whether a radar appears after take-off or moves (its coverage depends on time)."""
    return radar.appears_at > 0.0 or radar.is_moving


def has_timed(radars: Sequence[Radar]) -> bool:
    """Whether any radar of ``radars`` is timed (:func:`is_timed`)."""
    return any(is_timed(r) for r in radars)


def times_for(points: ArrayLike, t: ArrayLike | None) -> tuple[np.ndarray, np.ndarray]:
    """Flatten points (..., 3) to (n, 3) and broadcast ``t`` (None: 0) to one time per point (n,).

    Raises ValueError on a bad shape (points not (..., 3), or t neither a scalar nor of the points' shape).
    """
    p = np.asarray(points, dtype=float)
    if p.shape[-1:] != (3,):
        raise ValueError(f"points must have shape (..., 3), got {p.shape}")
    tt = np.zeros(p.shape[:-1]) if t is None else np.asarray(t, dtype=float)
    if tt.shape not in ((), p.shape[:-1]):
        raise ValueError(f"t must be a scalar or one time per point {p.shape[:-1]}, got shape {tt.shape}")
    flat = p.reshape(-1, 3)
    return flat, np.broadcast_to(tt, p.shape[:-1]).reshape(-1).astype(float)



#: A kernel of the timed queries: points (m, 3) and their times (m,) -> one row per point.
Kernel = Callable[[np.ndarray, np.ndarray], np.ndarray]


class TimedWorld(Protocol):
    """What the timed queries read of a world (:class:`radarfly.world.World` is one)."""

    @property
    def terrain(self) -> Terrain:
        """The terrain."""
        ...

    @property
    def radars(self) -> Sequence[Radar]:
        """The bound radars."""
        ...

    @property
    def bounds(self) -> np.ndarray:
        """The (3, 2) flight bounds, m."""
        ...

    @property
    def terrain_masking(self) -> bool:
        """Whether the terrain hides what is behind it."""
        ...


def antenna_at(world: TimedWorld, radar: Radar, t: ArrayLike) -> np.ndarray:
    """Antenna position(s) of ``radar`` at time(s) ``t``, shape ``t.shape + (3,)``, m.

    The station's (x, y) at ``t`` (:meth:`Radar.xy_at`, stopped at ``world.bounds``), the antenna at terrain
    height + mast under it. A still radar's antenna is its bound one.
    """
    tt = np.asarray(t, dtype=float)
    if not radar.is_moving:
        return np.broadcast_to(radar.antenna, tt.shape + (3,)).copy()
    xy = radar.xy_at(tt, world.bounds)
    z = np.asarray(world.terrain.height(xy[..., 0], xy[..., 1]), dtype=float) + radar.mast
    return np.concatenate([xy, z[..., None]], axis=-1)


class RadarAtTimes:
    """One radar against points (n, 3) at times (n,): on flags, slant ranges and (lazily) line of sight."""

    def __init__(self, world: TimedWorld, radar: Radar, p: np.ndarray, t: np.ndarray) -> None:
        self.world, self.radar, self.p, self.t = world, radar, p, t
        self.on = radar.on_at(t)
        self.antennas: np.ndarray | None = None  # per-point antennas (n, 3) of a moving radar
        if radar.is_moving:
            self.antennas = antenna_at(world, radar, t)
            self.rng = _slant_range(radar, self.antennas, p)
        else:
            self.rng = radar.distance(p)

    def sees(self, idx: np.ndarray) -> np.ndarray:
        """Line of sight to the points ``idx`` (bool, len(idx)); True everywhere without masking.

        A moving radar's ray march is done once for every point on and within its exposure range, and kept
        (:data:`_SIGHT_CACHE`, keyed by the radar and the points' and times' bytes): the flight's metrics,
        its detection probability and its encounters ask the same log in turn.
        """
        if not self.world.terrain_masking:
            return np.ones(len(idx), dtype=bool)
        if self.antennas is None:
            return np.asarray(self.radar.visible(self.p[idx]), dtype=bool)
        reach = self.on & (self.rng <= self.radar.exposure_range)
        if reach[idx].all():
            return self._reach_sight(reach)[idx]
        return self._march(idx)

    def _reach_sight(self, reach: np.ndarray) -> np.ndarray:
        """Line of sight (n,) of a moving radar at the points ``reach`` (False elsewhere), cached."""
        r, terrain = self.radar, self.world.terrain
        digest = hashlib.blake2b(self.p.tobytes() + self.t.tobytes(), digest_size=16).digest()
        key = (id(terrain), r.name, r.x, r.y, r.velocity, r.mast, r.appears_at, r.exposure_range, digest)
        hit = _SIGHT_CACHE.get(key)
        if hit is None:
            hit = np.zeros(len(self.p), dtype=bool)
            idx = np.flatnonzero(reach)
            hit[idx] = self._march(idx)
            _SIGHT_CACHE[key] = hit
            while len(_SIGHT_CACHE) > _SIGHT_CACHE_SIZE:
                _SIGHT_CACHE.popitem(last=False)
        return hit

    def _march(self, idx: np.ndarray) -> np.ndarray:
        """The exact ray march from the moving antenna at each point's time to the points ``idx``."""
        p = self.p[idx]
        assert self.antennas is not None
        terrain = self.world.terrain
        above = p[:, 2] > terrain.height(p[:, 0], p[:, 1])
        if terrain.kind == "flat" or idx.size == 0:
            return above
        out = np.zeros(len(idx), dtype=bool)
        times = self.t[idx]
        lowering = float(self.radar.earth.lowering)
        for when in np.unique(times[above]):
            sel = np.flatnonzero(above & (times == when))
            a = self.antennas[idx[sel[0]]]
            curved = {"lowering": lowering} if lowering else {}  # a flat Earth: the plain ray march
            out[sel] = line_of_sight(terrain, a, p[sel], **curved)
        return out


def _slant_range(radar: Radar, antennas: np.ndarray, p: np.ndarray) -> np.ndarray:
    """Slant range from per-point antennas (n, 3) to points (n, 3), m (the radar's Earth model if curved)."""
    earth = radar.earth
    if earth.is_flat:
        return np.linalg.norm(p - antennas, axis=-1)
    dx, dy = p[:, 0] - antennas[:, 0], p[:, 1] - antennas[:, 1]
    return np.asarray(earth.slant_range(dx, dy, antennas[:, 2], p[:, 2]), dtype=float)


# ---- the timed queries (World delegates here when has_timed(world.radars)) ---------------------------


def _per_chunk(
    points: ArrayLike, t: ArrayLike | None, n_cols: int | None, dtype: type, kernel: Kernel
) -> np.ndarray:
    """Run ``kernel(p (m, 3), t (m,))`` chunk by chunk; output (...) or (..., n_cols)."""
    p = np.asarray(points, dtype=float)
    flat, tt = times_for(p, t)
    cols = () if n_cols is None else (n_cols,)
    out = np.empty((len(flat), *cols), dtype=dtype)
    for s in range(0, len(flat), CHUNK):
        out[s : s + CHUNK] = kernel(flat[s : s + CHUNK], tt[s : s + CHUNK])
    return out.reshape(*p.shape[:-1], *cols)


def radar_margin(world: TimedWorld, points: ArrayLike, t: ArrayLike | None) -> np.ndarray:
    """``|p - antenna(t)| - R`` per radar (..., n_radars), m; +inf where the radar is not on at t."""

    def kernel(p: np.ndarray, tt: np.ndarray) -> np.ndarray:
        cols = [RadarAtTimes(world, r, p, tt) for r in world.radars]
        return np.stack([np.where(c.on, c.rng - c.radar.coverage_radius, np.inf) for c in cols], axis=-1)

    return _per_chunk(points, t, len(world.radars), float, _or_empty(world, kernel, float))


def visible(world: TimedWorld, points: ArrayLike, t: ArrayLike | None) -> np.ndarray:
    """Line of sight from each radar on at t, from its antenna at t (bool, (..., n_radars)).

    Regardless of range for a still radar, as :meth:`World.visible`; a moving radar's (an exact ray march
    per point) only within its exposure range, where it can detect or expose: False beyond.
    """

    def kernel(p: np.ndarray, tt: np.ndarray) -> np.ndarray:
        out = np.zeros((len(p), len(world.radars)), dtype=bool)
        for k, r in enumerate(world.radars):
            c = RadarAtTimes(world, r, p, tt)
            # a moving radar is marched only within its exposure range (beyond it, Pd = 0 and not seen)
            idx = np.flatnonzero(c.on & (c.rng <= r.exposure_range) if r.is_moving else c.on)
            out[idx, k] = c.sees(idx)
        return out

    return _per_chunk(points, t, len(world.radars), bool, kernel)


def per_radar_pd(world: TimedWorld, points: ArrayLike, t: ArrayLike | None) -> np.ndarray:
    """Detection probability of each radar on at t (..., n_radars): the world's Pd from the antenna at t."""

    def kernel(p: np.ndarray, tt: np.ndarray) -> np.ndarray:
        out = np.zeros((len(p), len(world.radars)))
        for k, r in enumerate(world.radars):
            c = RadarAtTimes(world, r, p, tt)
            idx = np.flatnonzero(c.on & (c.rng <= r.exposure_range))
            if idx.size:
                out[idx, k] = np.where(c.sees(idx), r.pd(c.rng[idx]), 0.0)
        return out

    return _per_chunk(points, t, len(world.radars), float, kernel)


def detected(world: TimedWorld, points: ArrayLike, t: ArrayLike | None, margin: float) -> np.ndarray:
    """Inside the sphere R + ``margin`` of a radar on at t (antenna at t) and in its line of sight, (...)."""

    def kernel(p: np.ndarray, tt: np.ndarray) -> np.ndarray:
        out = np.zeros(len(p), dtype=bool)
        for r in world.radars:
            c = RadarAtTimes(world, r, p, tt)
            idx = np.flatnonzero(~out & c.on & (c.rng <= r.coverage_radius + margin))
            if idx.size:
                out[idx] = c.sees(idx)
        return out

    return _per_chunk(points, t, None, bool, kernel)


def _or_empty(world: TimedWorld, kernel: Kernel, dtype: type) -> Kernel:
    """``kernel``, or a kernel of an empty radar axis for a world without radars."""
    if world.radars:
        return kernel
    return lambda p, tt: np.zeros((len(p), 0), dtype=dtype)


__all__ = [
    "CHUNK",
    "RadarAtTimes",
    "antenna_at",
    "detected",
    "has_timed",
    "is_timed",
    "per_radar_pd",
    "radar_margin",
    "times_for",
    "visible",
]
