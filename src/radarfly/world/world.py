"""The world: a terrain, the radars on it, and the flight volume; vectorised detection and exposure queries.

Every query takes points of shape (..., 3) (a single point (3,) too) in metres and returns arrays of the
leading shape (with a trailing radar axis for the per-radar queries). Points are processed in chunks so
memory stays bounded for any number of points.

Time: ``detected``, ``exposure``, ``per_radar_pd``, ``radar_margin`` and ``visible`` take ``t``
(s, a scalar or one per point; None: the radars on at 0, where they stand at 0) and count only the radars on
at ``t``, at their positions at ``t``. A world with a radar that appears or moves answers them in
:mod:`radarfly.world.threats`; any other world ignores ``t``.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike

from radarfly.world import threats
from radarfly.world.earth import FLAT, EarthModel, earth_model_for
from radarfly.world.looks import point_look, rcs_from_config
from radarfly.world.radar import Radar
from radarfly.world.rcs import DEFAULT_RCS, AspectRCS
from radarfly.world.table_build import TableBuildStats, build_tables
from radarfly.world.terrain import Terrain

if TYPE_CHECKING:
    from distributed import Client

    from radarfly.interfaces import ScenarioLike

_CHUNK = 65_536


class World:
    """Terrain + radars + bounds.

    Parameters
    ----------
    terrain
        The height field.
    radars
        Radar specifications (or radars already bound to ``terrain``); each is bound on construction.
    bounds
        ``[[xmin, xmax], [ymin, ymax], [zmin, zmax]]``, m.
    terrain_masking
        When False every radar sees everywhere (no line-of-sight test): for ablations and baselines.
    earth
        Earth curvature and refraction in the line of sight and range (:mod:`radarfly.world.earth`);
        default a flat Earth (the paper's local worlds). Radars bound with another model are rebound.
    rcs
        The vehicle's cross-section by aspect (None: :data:`~radarfly.world.rcs.DEFAULT_RCS`).
        Each radar gets its point look (:func:`radarfly.world.looks.point_look`): None, the default North
        look, when every detection field is at its default.

    Attributes
    ----------
    terrain : Terrain
    radars : tuple[Radar, ...]
        Bound radars (antenna position and horizon table set).
    bounds : numpy.ndarray
        (3, 2) flight volume, m.
    terrain_masking : bool
    earth : EarthModel
    rcs : AspectRCS
    """

    def __init__(
        self,
        terrain: Terrain,
        radars: Sequence[Radar],
        bounds: ArrayLike,
        *,
        terrain_masking: bool = True,
        earth: EarthModel = FLAT,
        rcs: AspectRCS | None = None,
    ) -> None:
        b = np.asarray(bounds, dtype=float)
        if b.shape != (3, 2) or not np.all(np.isfinite(b)) or np.any(b[:, 0] >= b[:, 1]):
            raise ValueError(
                f"bounds must be [[xmin, xmax], [ymin, ymax], [zmin, zmax]] with min < max, got {b}"
            )
        self.terrain = terrain
        self.bounds = b
        self.terrain_masking = bool(terrain_masking)
        self.earth = earth
        self.rcs = DEFAULT_RCS if rcs is None else rcs
        self.radars: tuple[Radar, ...] = tuple(self._placed(r) for r in radars)

    def _placed(self, radar: Radar) -> Radar:
        """``radar`` with this world's point look, bound to its terrain and Earth (as given if already)."""
        look = point_look(radar, self.rcs)
        if radar.terrain is self.terrain and radar.earth == self.earth and radar.point_look == look:
            return radar
        # the look is attached before binding: its exposure reach sets how far the horizon table reaches
        return dataclasses.replace(radar, point_look=look).bind(self.terrain, earth=self.earth)

    @classmethod
    def from_scenario(cls, scn: ScenarioLike, *, terrain_masking: bool = True) -> World:
        """Build from a validated :class:`~radarfly.scenario.Scenario` (its world, terrain, radars).

        The Earth model is :func:`~radarfly.world.earth.earth_model_for`: ``[world] earth_curvature``,
        by default the 4/3-Earth model when ``[geo]`` is present and a flat Earth otherwise.
        """
        terrain = Terrain.from_config(scn.terrain)
        radars = [Radar.from_config(r, i) for i, r in enumerate(scn.radars)]
        earth = earth_model_for(scn)
        rcs = rcs_from_config(scn.vehicle.rcs)
        return cls(terrain, radars, scn.world.bounds, terrain_masking=terrain_masking, earth=earth, rcs=rcs)

    def with_masking(self, enabled: bool) -> World:
        """Return the same world with terrain masking on or off (sharing the terrain and bound radars)."""
        return World(
            self.terrain, self.radars, self.bounds, terrain_masking=enabled, earth=self.earth, rcs=self.rcs
        )

    def __repr__(self) -> str:
        names = ", ".join(r.name for r in self.radars)
        return f"World({self.terrain!r}, radars=[{names}], masking={self.terrain_masking})"

    @property
    def radar_names(self) -> list[str]:
        """Names of the radars, in the order of the per-radar columns."""
        return [r.name for r in self.radars]

    # ---- horizon tables -----------------------------------------------------------------------------

    def radars_reaching(self, extra: float = 0.0) -> np.ndarray:
        """Indices of the radars whose reach touches the bounds: only their tables can matter.

        A radar's reach is the larger of its exposure range (2.5 R, beyond which its Pd is zero) and its
        coverage radius + ``extra`` (m, the mission's margin and buffers), measured from the antenna to the
        nearest point of the bounds box. A radar farther than that from the whole flight volume can
        neither detect nor expose a point inside it.
        """
        if not self.radars:
            return np.zeros(0, dtype=np.intp)
        a = np.array([r.antenna for r in self.radars])
        reach = np.array([max(r.exposure_range, r.coverage_radius + extra) for r in self.radars])
        nearest = np.clip(a, self.bounds[:, 0], self.bounds[:, 1])
        return np.flatnonzero(np.linalg.norm(a - nearest, axis=1) <= reach)

    def prepare_tables(
        self, *, extra: float = 0.0, workers: int | None = None, dask: str | Client | None = None
    ) -> TableBuildStats:
        """Build (or load from the disk cache) the horizon tables of the radars reaching the bounds.

        Queries build a radar's table on first use anyway; this builds them all at once, in parallel on
        ``workers`` local processes (None: all cores when worth it) or on a Dask cluster (``dask``: a
        scheduler address or a ``distributed.Client``). See :func:`radarfly.world.table_build.build_tables`.
        Without terrain masking no table is needed and nothing is built.
        """
        if not self.terrain_masking:
            return build_tables([])
        tables = [self.radars[i].horizon for i in self.radars_reaching(extra)]
        return build_tables([t for t in tables if t is not None], workers=workers, dask=dask)

    # ---- queries ------------------------------------------------------------------------------------

    def clearance(self, points: ArrayLike) -> np.ndarray:
        """Height above the terrain, m: ``z - h(x, y)`` (negative = underground)."""
        p = np.asarray(points, dtype=float)
        return p[..., 2] - self.terrain.height(p[..., 0], p[..., 1])

    @property
    def has_timed_radars(self) -> bool:
        """Whether a radar appears after take-off or moves (then the queries depend on ``t``)."""
        return threats.has_timed(self.radars)

    def radar_margin(self, points: ArrayLike, t: ArrayLike | None = None) -> np.ndarray:
        """Distance outside each radar's coverage sphere, m, (..., n_radars): ``|p - antenna| - R``.

        Positive outside, negative inside; masking is not considered. ``t``: see the module docstring (a
        radar not on at ``t`` has +inf).
        """
        if self.has_timed_radars:
            return threats.radar_margin(self, points, t)
        return self._map(points, self._margin_chunk, float)

    def visible(self, points: ArrayLike, t: ArrayLike | None = None) -> np.ndarray:
        """Line of sight from each radar's antenna (bool, (..., n_radars)), regardless of range.

        ``t``: see the module docstring (a radar not on at ``t`` sees nothing).
        """
        if self.has_timed_radars:
            return threats.visible(self, points, t)
        return self._map(points, self._visible_chunk, bool)

    def per_radar_pd(self, points: ArrayLike, t: ArrayLike | None = None) -> np.ndarray:
        """Return the detection probability of each radar, (..., n_radars), in [0, 1].

        The single-pulse Swerling-0 Pd at the slant range, zero where the terrain masks the radar and
        beyond ``radar.exposure_range`` (2.5 R). ``t``: see the module docstring (zero for a radar off).
        """
        if self.has_timed_radars:
            return threats.per_radar_pd(self, points, t)
        return self._map(points, self._pd_chunk, float)

    def exposure(self, points: ArrayLike, t: ArrayLike | None = None) -> np.ndarray:
        """Probability that at least one radar on at ``t`` detects the point: ``1 - prod_i (1 - Pd_i)``."""
        pd = self.per_radar_pd(points, t)
        return 1.0 - np.prod(1.0 - pd, axis=-1)

    def detected(self, points: ArrayLike, t: ArrayLike | None = None, *, margin: float = 0.0) -> np.ndarray:
        """Inside some radar's coverage sphere (radius R + ``margin``, m) and in its line of sight, (...).

        ``t`` (s): only the radars on at ``t``, at their positions at ``t`` (module docstring).
        """
        if self.has_timed_radars:
            return threats.detected(self, points, t, float(margin))
        p = np.asarray(points, dtype=float)
        if p.shape[-1:] != (3,):
            raise ValueError(f"points must have shape (..., 3), got {p.shape}")
        flat = p.reshape(-1, 3)
        out = np.empty(len(flat), dtype=bool)
        for s in range(0, len(flat), _CHUNK):
            out[s : s + _CHUNK] = self._detected_chunk(flat[s : s + _CHUNK], float(margin))
        return out.reshape(p.shape[:-1])

    # ---- chunk kernels (points (n, 3)) ---------------------------------------------------------------

    def _map(
        self, points: ArrayLike, kernel: Callable[[np.ndarray], np.ndarray], dtype: type[np.generic] | type
    ) -> np.ndarray:
        """Apply a per-radar kernel chunk by chunk; output (..., n_radars)."""
        p = np.asarray(points, dtype=float)
        if p.shape[-1:] != (3,):
            raise ValueError(f"points must have shape (..., 3), got {p.shape}")
        flat = p.reshape(-1, 3)
        out = np.empty((len(flat), len(self.radars)), dtype=dtype)
        for s in range(0, len(flat), _CHUNK):
            out[s : s + _CHUNK] = kernel(flat[s : s + _CHUNK])
        return out.reshape(*p.shape[:-1], len(self.radars))

    def _above_ground(self, p: np.ndarray) -> np.ndarray:
        # The horizon table tests the masking ray only; a buried point is never visible (as in the exact
        # ray march, whose last sample is the point itself).
        return p[:, 2] > self.terrain.height(p[:, 0], p[:, 1])

    def _sees(self, radar: Radar, p: np.ndarray, above: np.ndarray) -> np.ndarray:
        """Line of sight of ``radar`` to the points ``p`` (bool (n,)), given their above-ground flags."""
        if not self.terrain_masking:
            return np.ones(len(p), dtype=bool)
        assert radar.horizon is not None  # bound in __init__
        return above & radar.horizon.visible(p)

    def _margin_chunk(self, p: np.ndarray) -> np.ndarray:
        if not self.radars:  # a world without radars has an empty radar axis, not an error
            return np.zeros((len(p), 0))
        return np.stack([r.distance(p) - r.coverage_radius for r in self.radars], axis=-1)

    def _visible_chunk(self, p: np.ndarray) -> np.ndarray:
        if not self.radars:
            return np.zeros((len(p), 0), dtype=bool)
        above = self._above_ground(p)
        return np.stack([self._sees(r, p, above) for r in self.radars], axis=-1)

    def _pd_chunk(self, p: np.ndarray) -> np.ndarray:
        out = np.zeros((len(p), len(self.radars)))
        above = self._above_ground(p) if self.terrain_masking else None
        for k, radar in enumerate(self.radars):
            rng = radar.distance(p)
            # Distance prefilter: only points within the radar's exposure range reach the horizon table.
            idx = np.flatnonzero(rng <= radar.exposure_range)
            if idx.size == 0:
                continue
            pd = radar.pd(rng[idx])
            if above is not None:
                pd = np.where(self._sees(radar, p[idx], above[idx]), pd, 0.0)
            out[idx, k] = pd
        return out

    def _detected_chunk(self, p: np.ndarray, margin: float) -> np.ndarray:
        out: np.ndarray = np.zeros(len(p), dtype=bool)
        above = self._above_ground(p) if self.terrain_masking else np.ones(len(p), dtype=bool)
        near = _sphere_candidates(self.radars, p, margin)
        for k, radar in enumerate(self.radars):
            # Only points not yet detected and inside this radar's (inflated) sphere are tested for LOS.
            if near is None:
                idx = np.flatnonzero(~out & (radar.distance(p) <= radar.coverage_radius + margin))
            else:  # the exact test on the k-d tree's candidates: the same points
                cand = near[k][~out[near[k]]]
                idx = cand[radar.distance(p[cand]) <= radar.coverage_radius + margin]
            if idx.size:
                out[idx] = self._sees(radar, p[idx], above[idx])
        return out


#: Radars x points above which :meth:`World.detected` finds each sphere's points with a k-d tree.
_KD_WORK = 200_000


def _sphere_candidates(radars: Sequence[Radar], p: np.ndarray, margin: float) -> list[np.ndarray] | None:
    """Per radar, the points ``p`` that may lie within its coverage + ``margin`` (a superset), or None.

    A k-d tree over the points, queried at each antenna with a radius a hair larger than the sphere's
    (flat Earth only, and only when radars x points exceed :data:`_KD_WORK`: else the direct test is faster).
    """
    if len(radars) * len(p) < _KD_WORK or len(radars) < 4 or not all(r.earth.is_flat for r in radars):
        return None
    from scipy.spatial import cKDTree

    tree = cKDTree(p)
    antennas = np.array([r.antenna for r in radars])
    radii = np.array([(r.coverage_radius + margin) * (1.0 + 1e-9) + 1e-6 for r in radars])
    found = tree.query_ball_point(antennas, radii)
    return [np.asarray(f, dtype=np.intp) for f in found]
