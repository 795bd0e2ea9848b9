"""Validity and cost of states and straight edges, vectorised over many at once.

A state ``p = (x, y, z)`` (m, absolute) is **valid** when it is inside the world's bounds (the top of the z
range is the ceiling), at least ``clearance`` above the terrain, and not detected by any radar with the
mission's margin: ``not world.detected(p, margin)``, terrain masking included; the planners add a small
``buffer`` beyond each of these (:data:`SMOOTHING_BUFFER`). An edge (a straight segment) is valid when its
samples, at multiples of ``resolution`` (<= 2 m) from its start and at its end, all are.

Every planner backend (radarfly's RRT*, OMPL, the grid) and the shortcut/polish use this one checker, so
they solve exactly the same problem.

The kernel uses the world's own data (the radars' antennas and horizon tables, ``terrain.height``) with the
same arithmetic as :meth:`radarfly.world.World.detected` and :meth:`~radarfly.world.World.exposure`; with
``buffer = 0`` its answers are identical to theirs point for point (``tests/test_planner.py`` checks that
on random points and on points within 1e-9 m of every sphere and masking surface). What it adds is speed
for the planners' many small queries: one terrain evaluation shared by the clearance and masking tests, the
distances to the antennas near each block of samples (``radar_pairs``), the line-of-sight test only inside an
inflated sphere and above the floor, and most of those decided by the envelope of the masking slope over
azimuth instead of the full table lookup.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from radarfly.planning.radar_pairs import radar_groups, radar_pairs
from radarfly.world import World
from radarfly.world.table_build import TableBuildStats
from radarfly.world.table_stack import stack_tables

#: A field of points: values (P,) at points (P, 3).
PointField = Callable[[np.ndarray], np.ndarray]
#: A per-edge field: values (M,) of the segments ``a[i] -> b[i]`` from (M, 3) and (M, 3).
EdgeField = Callable[[np.ndarray, np.ndarray], np.ndarray]
#: A per-radar field of the slant range: ``value(k, distances (n,)) -> (n,)`` for radar k.
RadarValue = Callable[[int, np.ndarray], np.ndarray]

#: Spacing of exposure samples along an edge for the planner's edge cost, m. Exposure is smooth except
#: at shadow boundaries, so a coarser spacing than the validity check costs little accuracy; reported
#: path exposures use :data:`REPORT_RESOLUTION`.
EXPOSURE_RESOLUTION = 5.0

#: Sample spacing of the exposure integral and final checks of a reported path, m.
REPORT_RESOLUTION = 1.0

#: Buffer the planners keep beyond the mission's clearance, margin and shadow edges, m (see
#: :class:`ValidityChecker`): room for the spline to stray from the taut polyline.
SMOOTHING_BUFFER = 0.5


@dataclass(frozen=True)
class EdgeSamples:
    """Sample points of many segments laid end to end.

    Attributes
    ----------
    points
        (P, 3) sample positions, m.
    owner
        (P,) index of the segment each sample belongs to.
    step
        (P,) sample index along its segment, 0 (the start, when sampled) to ``counts``.
    t
        (P,) parameter of each sample in [0, 1] along its segment.
    counts
        (M,) index of the last sample (the end point) of each segment.
    """

    points: np.ndarray
    owner: np.ndarray
    step: np.ndarray
    t: np.ndarray
    counts: np.ndarray


def sample_segments(
    a: np.ndarray, b: np.ndarray, resolution: float, *, include_start: bool = False
) -> EdgeSamples:
    """Sample segments ``a[i] -> b[i]`` at ``k x resolution`` from the start, and at the end point.

    The spacing is ``resolution`` except for the last, shorter interval. Anchoring the samples at the
    start makes them *nested*: a part ``a -> a + j resolution u`` of a segment, or a chain of sub-edges
    whose nodes are multiples of ``resolution`` apart, is sampled at exactly the points of the whole, so
    the planners can lay nodes along an edge they checked once.

    Parameters
    ----------
    a, b
        (M, 3) segment ends, m.
    resolution
        Largest spacing, m.
    include_start
        Also sample ``t = 0`` (index 0) of each segment.
    """
    a = np.asarray(a, dtype=float).reshape(-1, 3)
    b = np.asarray(b, dtype=float).reshape(-1, 3)
    d = b - a
    length = np.sqrt(np.einsum("ij,ij->i", d, d))
    counts = np.maximum(np.ceil(length / resolution - 1e-9).astype(np.intp), 1)
    first = 0 if include_start else 1
    per = counts + 1 - first
    owner = np.repeat(np.arange(len(a)), per)
    offsets = np.cumsum(per) - per
    step = np.arange(int(per.sum())) - np.repeat(offsets, per) + first
    safe = np.where(length > 0.0, length, 1.0)
    t = np.minimum(step * (resolution / safe)[owner], 1.0)
    t[step == counts[owner]] = 1.0
    points = a[owner] + t[:, None] * d[owner]
    return EdgeSamples(points, owner, step, t, counts)


class ValidityChecker:
    """Hard constraints of a mission in a world: bounds, terrain clearance, ceiling, radar detection.

    Parameters
    ----------
    world
        Terrain, radars and bounds.
    clearance
        Minimum height above the terrain, m (``mission.clearance``).
    margin
        Distance kept outside every coverage sphere, m (``mission.margin``); line of sight is not
        inflated, so the shadow behind a hill can be used to its edge.
    resolution
        Largest spacing of the samples of an edge, m (``planner.edge_resolution``, <= 2 m).
    buffer
        Extra distance kept beyond every constraint, m: the bounds (walls and ceiling), the clearance, the
        coverage spheres' radius + margin and, inside a sphere, the radar's masking ray (a point in a
        shadow must be at least ``buffer`` below it). 0 reproduces ``world.detected`` exactly; the
        planners use :data:`SMOOTHING_BUFFER` so
        that the spline through their waypoints, which strays from the polyline by centimetres where the
        path is taut, still meets the mission's constraints exactly.

    Attributes
    ----------
    bounds : numpy.ndarray
        (3, 2) flight volume, m; the top of the z range is the ceiling.
    n_point_checks : int
        Number of points tested so far (for profiling and benchmarks).
    """

    def __init__(
        self,
        world: World,
        *,
        clearance: float,
        margin: float,
        resolution: float = 2.0,
        buffer: float = 0.0,
        sphere_buffer: float | None = None,
        shadow_buffer: float | None = None,
    ) -> None:
        if not 0.0 < resolution <= 2.0:
            raise ValueError(f"resolution must be in (0, 2] m, got {resolution}")
        if not buffer >= 0.0:
            raise ValueError(f"buffer must be >= 0 m, got {buffer}")
        self.buffer = float(buffer)
        #: Buffers of the radar constraints alone (default ``buffer``): the sphere's radius + margin is
        #: inflated by ``sphere_buffer``, a point in a shadow must be ``shadow_buffer`` below the masking ray.
        self.sphere_buffer = self.buffer if sphere_buffer is None else float(sphere_buffer)
        self.shadow_buffer = self.buffer if shadow_buffer is None else float(shadow_buffer)
        if not (self.sphere_buffer >= 0.0 and self.shadow_buffer >= 0.0):
            raise ValueError("sphere_buffer and shadow_buffer must be >= 0 m")
        self.world = world
        self.clearance = float(clearance)
        self.margin = float(margin)
        self._floor = self.clearance + self.buffer
        self._inner = np.asarray(world.bounds, dtype=float) + np.array([self.buffer, -self.buffer])
        self.resolution = float(resolution)
        self.bounds = np.asarray(world.bounds, dtype=float)
        self.terrain = world.terrain
        self.radars = world.radars
        self.masking = bool(world.terrain_masking)
        self.antennas = np.array([r.antenna for r in world.radars]).reshape(-1, 3)
        self.reach = np.array([r.coverage_radius + self.margin + self.sphere_buffer for r in world.radars])
        self.exposure_reach = np.array([r.exposure_range for r in world.radars])
        self.n_point_checks = 0
        self.earth = world.earth  # curvature and refraction in range and line of sight (world/earth.py)
        #: How the horizon tables were obtained (in memory, disk cache, computed; seconds), or None.
        self.table_stats: TableBuildStats | None = None
        self._tables: dict[str, np.ndarray] = {}
        if self.masking and world.radars:
            extra = self.margin + self.sphere_buffer
            self._tables, self.table_stats = stack_tables(world, extra)

    @property
    def inner_bounds(self) -> np.ndarray:
        """(3, 2) the bounds shrunk by the buffer: where valid points can be, m."""
        return self._inner.copy()

    # ---- states ---------------------------------------------------------------------------------------

    def invalid(self, points: np.ndarray) -> np.ndarray:
        """Flag the points that violate a constraint, (N,) from (N, 3).

        Chunked so that the (points x radars) work arrays stay under :data:`_PAIRS_PER_CHUNK` entries
        (memory bounded for any number of points and radars); the answer does not depend on the chunks.
        """
        return self._chunked(points, self._invalid_chunk)

    def _chunked(self, points: np.ndarray, fn: Callable[[np.ndarray], np.ndarray]) -> np.ndarray:
        """``fn`` over (N, 3) ``points`` in chunks of at most :data:`_PAIRS_PER_CHUNK` point-radar pairs."""
        p = np.asarray(points, dtype=float).reshape(-1, 3)
        step = max(1, _PAIRS_PER_CHUNK // max(1, len(self.radars)))
        if len(p) <= step:
            return np.asarray(fn(p))
        return np.concatenate([fn(p[s : s + step]) for s in range(0, len(p), step)])

    def _invalid_chunk(self, p: np.ndarray) -> np.ndarray:
        self.n_point_checks += len(p)
        b = self._inner
        x, y, z = p[:, 0], p[:, 1], p[:, 2]
        bad = (x < b[0, 0]) | (x > b[0, 1]) | (y < b[1, 0]) | (y > b[1, 1]) | (z > b[2, 1]) | (z < b[2, 0])
        ground = self.terrain.height(x, y)
        bad |= (z - ground) < self._floor
        if len(self.radars) == 0:
            return bad
        # The pairs within reach: radars pre-selected by blocks of samples (planning/radar_pairs.py), or all.
        near = radar_pairs(p, self.antennas, self.reach, bad) if self.earth.is_flat else None
        if near is not None:
            pi, ki, dxp, dyp = near[:4]
        else:
            # |p - antenna| exactly as Radar.distance computes it (same operations, same order).
            dx = x[:, None] - self.antennas[None, :, 0]
            dy = y[:, None] - self.antennas[None, :, 1]
            dz = z[:, None] - self.antennas[None, :, 2]
            pi, ki = np.nonzero((self._range(dx, dy, dz, z) <= self.reach[None, :]) & ~bad[:, None])
            dxp, dyp = dx[pi, ki], dy[pi, ki]
        if pi.size == 0:
            return bad
        if self.masking:
            keep = z[pi] > ground[pi]
            pi, ki, dxp, dyp = pi[keep], ki[keep], dxp[keep], dyp[keep]
            zs = self._lowered(z[pi], dxp, dyp)
            seen = self._line_of_sight(ki, dxp, dyp, zs, self.shadow_buffer)
            bad[pi[seen]] = True
        else:
            bad[pi] = True
        return bad

    def _range(self, dx: np.ndarray, dy: np.ndarray, dz: np.ndarray, z: np.ndarray) -> np.ndarray:
        """Radar.distance of the (point, radar) pairs: Euclidean, or the Earth model's slant range."""
        if self.earth.is_flat:
            return np.sqrt(dx * dx + dy * dy + dz * dz)
        return self.earth.slant_range(dx, dy, self.antennas[None, :, 2], z[:, None])

    def _lowered(self, z: np.ndarray, dx: np.ndarray, dy: np.ndarray) -> np.ndarray:
        """Heights as the line of sight sees them (as HorizonTable.shadow_margin lowers them)."""
        c = self.earth.lowering
        return z - c * (dx * dx + dy * dy) if c else z

    def _line_of_sight(
        self, ki: np.ndarray, dx: np.ndarray, dy: np.ndarray, z: np.ndarray, buffer: float
    ) -> np.ndarray:
        """Whether radar ``ki[j]`` sees a point at horizontal offsets ``dx, dy`` from it and height ``z``.

        Most pairs are decided by the envelope of the masking slope over all azimuths (its minimum and
        maximum at each range bin, interpolated in range like the table): a point above the highest
        possible masking ray is seen, one below the lowest is not. Only the pairs in between, within
        ``1e-7`` m of the envelope or between its bounds, get the exact table lookup.
        """
        t = self._tables
        rng = np.hypot(dx, dy)
        fr = np.clip(rng / t["range_step"][ki], 0.0, t["n_r"][ki] - 1)
        j0 = np.minimum(fr.astype(np.intp), t["n_r_i"][ki] - 2)
        wr = fr - j0
        e0 = t["env_offset"][ki] + j0
        hi = t["env_max"][e0] * (1.0 - wr) + t["env_max"][e0 + 1] * wr
        lo = t["env_min"][e0] * (1.0 - wr) + t["env_min"][e0 + 1] * wr
        # Seen when the height above the masking ray exceeds -buffer; decide by the envelope where it can.
        above = z - (t["az_z"][ki] + rng * hi) + buffer
        below = z - (t["az_z"][ki] + rng * lo) + buffer
        seen = above > 1e-7
        open_ = np.flatnonzero(~seen & (below >= -1e-7))
        if open_.size:
            seen[open_] = self._exact_mask(ki[open_], dx[open_], dy[open_], rng[open_], z[open_], buffer)
        return seen

    def _exact_mask(
        self, ki: np.ndarray, dx: np.ndarray, dy: np.ndarray, rng: np.ndarray, z: np.ndarray, buffer: float
    ) -> np.ndarray:
        """Evaluate ``HorizonTable.visible`` for (radar, point) pairs.

        Its operations in the same order, so the answer is bit for bit that of ``world.detected``
        (tested), without the partial derivatives it also computes.
        """
        t = self._tables
        n_az = t["n_az"][ki]
        az = np.arctan2(dy, dx)
        fa = np.mod(az, 2.0 * np.pi) / (2.0 * np.pi / n_az)
        k0 = np.floor(fa).astype(np.intp)
        wa = fa - k0
        k0 %= t["n_az_i"][ki]
        k1 = (k0 + 1) % t["n_az_i"][ki]
        fr = np.clip(rng / t["range_step"][ki], 0.0, t["n_r"][ki] - 1)
        nri = t["n_r_i"][ki]
        j0 = np.minimum(fr.astype(np.intp), nri - 2)
        wr = fr - j0
        base = t["offset"][ki]
        i0, i1 = base + k0 * nri + j0, base + k1 * nri + j0
        slope = t["slope"]
        s0 = slope[i0] * (1.0 - wr) + slope[i0 + 1] * wr
        s1 = slope[i1] * (1.0 - wr) + slope[i1 + 1] * wr
        value = s0 + wa * (s1 - s0)
        if buffer == 0.0:
            return (z - (t["az_z"][ki] + rng * value)) > 0.0
        return (z - (t["az_z"][ki] + rng * value)) > -buffer

    def valid(self, points: np.ndarray) -> np.ndarray:
        """Flag the points that satisfy every constraint, (N,) from (N, 3)."""
        return ~self.invalid(points)

    def is_valid(self, point: np.ndarray) -> bool:
        """Scalar form of :meth:`valid` for one point (3,)."""
        return bool(~self.invalid(np.asarray(point, dtype=float).reshape(1, 3))[0])

    def exposure(self, points: np.ndarray) -> np.ndarray:
        """Exposure ``1 - prod_i (1 - Pd_i)`` at points (N, 3), exactly as ``world.exposure`` computes it.

        Chunked like :meth:`invalid`; see :meth:`_exposure_chunk`.
        """
        return self._chunked(points, self._exposure_chunk)

    def _exposure_chunk(self, points: np.ndarray) -> np.ndarray:
        """Exposure ``1 - prod_i (1 - Pd_i)`` at points (N, 3), exactly as ``world.exposure`` computes it.

        Each radar's ``pd`` is evaluated on the points within its ``exposure_range``, zero where the
        terrain masks it (tested against ``world.exposure``); the masking test is this checker's fast one,
        without the buffer.
        """
        out = self._radar_values_chunk(points, lambda k, d: self.radars[k].pd(d))
        return 1.0 - np.prod(1.0 - out, axis=-1)

    def radar_values(self, points: np.ndarray, value: RadarValue) -> np.ndarray:
        """``value(k, distances)`` of each radar k in reach and in sight of the points, 0 elsewhere: (N, K).

        The kernel of :meth:`exposure` (``value`` = the radar's Pd) for any per-radar field of the slant
        range, e.g. the risk rate of :mod:`radarfly.planning.risk`; chunked like :meth:`invalid`.
        """
        return self._chunked(points, lambda p: self._radar_values_chunk(p, value))

    def _radar_values_chunk(self, points: np.ndarray, value: RadarValue) -> np.ndarray:
        p = np.asarray(points, dtype=float).reshape(-1, 3)
        out = np.zeros((len(p), len(self.radars)))
        if len(p) == 0 or len(self.radars) == 0:
            return out
        x, y, z = p[:, 0], p[:, 1], p[:, 2]
        ground = self.terrain.height(x, y) if self.masking else None
        # Each radar's samples in reach (radar_pairs.radar_groups: pre-selected by blocks, or all pairs).
        flat = self.earth.is_flat
        for k, idx, dist, dxk, dyk in radar_groups(p, self.antennas, self.exposure_reach, flat, self._range):
            pd = value(k, dist)
            if ground is not None:
                ki = np.full(idx.size, k)
                zs = self._lowered(z[idx], dxk, dyk)
                seen = (z[idx] > ground[idx]) & self._line_of_sight(ki, dxk, dyk, zs, 0.0)
                pd = np.where(seen, pd, 0.0)
            out[idx, k] = pd
        return out

    # ---- edges ----------------------------------------------------------------------------------------

    def edges_valid(self, a: np.ndarray, b: np.ndarray, *, check_start: bool = False) -> np.ndarray:
        """Whether each segment ``a[i] -> b[i]`` is valid, (M,) bool.

        The start points are assumed valid (tree nodes are) unless ``check_start``.
        """
        a = np.asarray(a, dtype=float).reshape(-1, 3)
        if len(a) == 0:
            return np.zeros(0, dtype=bool)
        s = sample_segments(a, b, self.resolution, include_start=check_start)
        bad = self.invalid(s.points)
        return np.bincount(s.owner[bad], minlength=len(a)) == 0

    def valid_prefix(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        """Fraction in [0, 1] of each segment ``a[i] -> b[i]`` that is valid from its start, (M,).

        The result is the parameter of the last valid sample before the first invalid one (1 when the
        whole segment is valid), so ``a + f (b - a)`` is valid and, the samples being nested (see
        :func:`sample_segments`), so is the segment up to it when checked on its own.
        """
        a = np.asarray(a, dtype=float).reshape(-1, 3)
        if len(a) == 0:
            return np.zeros(0)
        s = sample_segments(a, b, self.resolution)
        bad = self.invalid(s.points)
        first_bad = np.full(len(a), np.iinfo(np.intp).max)
        np.minimum.at(first_bad, s.owner[bad], s.step[bad])
        last_good = np.minimum(first_bad - 1, s.counts)
        length = np.linalg.norm(np.asarray(b, dtype=float).reshape(-1, 3) - a, axis=1)
        frac = np.minimum(last_good * self.resolution / np.where(length > 0.0, length, 1.0), 1.0)
        return np.where(last_good >= s.counts, 1.0, frac)

    # ---- costs ----------------------------------------------------------------------------------------

    def edge_exposure(
        self, a: np.ndarray, b: np.ndarray, resolution: float = EXPOSURE_RESOLUTION
    ) -> np.ndarray:
        """Integral of exposure along each segment (trapezoid rule), (M,), m (exposure is unitless)."""
        return self.edge_integral(a, b, self.exposure, resolution)

    def edge_integral(
        self, a: np.ndarray, b: np.ndarray, field: PointField, resolution: float = EXPOSURE_RESOLUTION
    ) -> np.ndarray:
        """Integral along each segment of a point field ``field(points (P, 3)) -> (P,)`` (trapezoid), (M,)."""
        a = np.asarray(a, dtype=float).reshape(-1, 3)
        b = np.asarray(b, dtype=float).reshape(-1, 3)
        if len(a) == 0:
            return np.zeros(0)
        s = sample_segments(a, b, resolution, include_start=True)
        e = field(s.points)
        length = np.linalg.norm(b - a, axis=1)
        # Trapezoid rule on the (possibly uneven) samples: each interval's mean value times its length.
        same = s.owner[1:] == s.owner[:-1]
        dt = np.diff(s.t)[same]
        mean = 0.5 * (e[1:] + e[:-1])[same]
        return np.bincount(s.owner[1:][same], weights=mean * dt, minlength=len(a)) * length

    def path_exposure(self, waypoints: np.ndarray, resolution: float = REPORT_RESOLUTION) -> float:
        """Integral of exposure along a polyline, m."""
        w = np.asarray(waypoints, dtype=float)
        if len(w) < 2:
            return 0.0
        return float(self.edge_exposure(w[:-1], w[1:], resolution).sum())

    def path_valid(self, waypoints: np.ndarray, resolution: float | None = None) -> bool:
        """Whether every vertex and every edge of a polyline is valid at ``resolution`` (default own)."""
        w = np.asarray(waypoints, dtype=float)
        s = sample_segments(w[:-1], w[1:], resolution or self.resolution, include_start=True)
        return not bool(self.invalid(s.points).any())

    # ---- free space -----------------------------------------------------------------------------------

    def free_volume(self, rng: np.random.Generator, n: int = 4000) -> float:
        """Monte-Carlo estimate of the valid volume within the bounds, m^3 (at least 1 % of the box)."""
        b = self.bounds
        pts = rng.uniform(b[:, 0], b[:, 1], size=(n, 3))
        box = float(np.prod(b[:, 1] - b[:, 0]))
        frac = float(self.valid(pts).mean())
        return box * max(frac, 0.01)


#: Largest (points x radars) work array of one chunk of :meth:`ValidityChecker.invalid` (32 MiB of float64).
_PAIRS_PER_CHUNK = 4_000_000


def densify(path: np.ndarray, spacing: float) -> np.ndarray:
    """Insert points along a polyline so that consecutive points are at most ``spacing`` (m) apart."""
    out = [path[:1]]
    for a, b in zip(path[:-1], path[1:], strict=True):
        m = max(int(np.ceil(np.linalg.norm(b - a) / spacing)), 1)
        out.append(a + np.outer(np.arange(1, m + 1) / m, b - a))
    return np.vstack(out)


def path_length(waypoints: np.ndarray) -> float:
    """Length of a polyline, m."""
    w = np.asarray(waypoints, dtype=float)
    return float(np.linalg.norm(np.diff(w, axis=0), axis=1).sum()) if len(w) > 1 else 0.0


def unit_ball_volume(dim: int) -> float:
    """Volume of the unit ball in ``dim`` dimensions."""
    return math.pi ** (dim / 2) / math.gamma(dim / 2 + 1)


class EdgeCost:
    """Edge cost ``length + exposure_weight x penalty`` (m; the penalty: the exposure integral), vectorised.

    Parameters
    ----------
    checker
        Provides the exposure integral along segments.
    exposure_weight
        Metres of length one unit of the penalty is worth (``planner.exposure_weight``); 0: length only.
    integral
        The penalty of each edge (default :meth:`ValidityChecker.edge_exposure`; docs/planner.md, "Cost").
    rate
        The penalty per metre of path at points, when ``integral`` is its line integral (the risk rate of
        ``planner.cost = "risk"``); None: the exposure's (the lattice warm start prices it itself).
    """

    def __init__(
        self,
        checker: ValidityChecker,
        exposure_weight: float,
        integral: EdgeField | None = None,
        rate: PointField | None = None,
    ) -> None:
        self.checker = checker
        self.rate = rate
        self.weight = float(exposure_weight)
        #: ``integral(a, b) -> (M,)``: the penalty the weight multiplies (default the exposure integral, m;
        #: ``planner.cost = "risk"``: :class:`radarfly.planning.risk.RiskCost`'s -log P(unseen) per edge)
        self.integral = checker.edge_exposure if integral is None else integral

    def __call__(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        """Cost of each segment ``a[i] -> b[i]``, (M,), m."""
        a = np.asarray(a, dtype=float).reshape(-1, 3)
        b = np.asarray(b, dtype=float).reshape(-1, 3)
        length = np.linalg.norm(b - a, axis=1)
        if self.weight == 0.0 or len(a) == 0:
            return length
        return length + self.weight * self.integral(a, b)

    def path(self, waypoints: np.ndarray) -> float:
        """Cost of a polyline, m."""
        w = np.asarray(waypoints, dtype=float)
        return float(self(w[:-1], w[1:]).sum()) if len(w) > 1 else 0.0
