"""Ground radars: detection probability, line of sight over terrain, and per-radar horizon tables.

Detection model (docs/world.md, "Detection probability"): a Swerling-0 (non-fluctuating) target seen in
one pulse, with North's approximation as given by Mahafza,

    Pd = 0.5 erfc( sqrt(-ln Pfa) - sqrt(SNR + 0.5) ),

and the radar range equation SNR(r) = SNR_R (R / r)^4, SNR_R chosen so that Pd(R) = ``pd_at_range``.

Terrain masking (:mod:`radarfly.world.horizon`) has two implementations: :func:`line_of_sight`, an exact
reference that marches along the segment antenna -> point, and :class:`HorizonTable`, the fast path every
query of the world uses; a :class:`Radar` lays its table out on binding, and the table is filled on first
use (from the disk cache when it is there: :mod:`radarfly.world.table_cache`).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike

from radarfly.world.detection import north_pd as pd_from_snr
from radarfly.world.detection import snr_required_north as snr_for_pd
from radarfly.world.earth import FLAT, EarthModel
from radarfly.world.horizon import HorizonTable
from radarfly.world.terrain import Terrain

if TYPE_CHECKING:
    from radarfly.interfaces import ScenarioRadar
    from radarfly.world.looks import PointLook

#: Exposure is counted out to this multiple of the coverage radius and is zero beyond (the radar is not
#: evaluated there at all): with the defaults pd_at_range = 0.9, pfa = 1e-6, Pd(2.5 R) = 7e-5.
EXPOSURE_RANGE_FACTOR = 2.5


# ---- the radar ----------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Radar:
    """A ground radar station with a coverage sphere of radius ``coverage_radius`` around its antenna.

    A radar is a specification until :meth:`bind` places it on a terrain: that sets the antenna height
    (terrain + mast) and builds its :class:`HorizonTable`. :class:`~radarfly.world.World` binds its
    radars itself.
    """

    name: str
    """Label used in tables and plots."""
    x: float
    """Station x (east), m."""
    y: float
    """Station y (north), m."""
    coverage_radius: float
    """Range R at which the detection probability equals ``pd_at_range``, m."""
    mast: float = 10.0
    """Antenna height above the terrain, m."""
    pd_at_range: float = 0.9
    """Detection probability at the coverage radius, in (0, 1)."""
    pfa: float = 1e-6
    """False-alarm probability, in (0, 0.5)."""
    appears_at: float = 0.0
    """Time the radar switches on, s (0: on from take-off)."""
    velocity: tuple[float, float] = (0.0, 0.0)
    """Ground velocity [vx, vy] from t = 0, m/s ((0, 0): a fixed station)."""
    scan_period: float = 0.0
    """Time between two looks, s (0: a continuous look)."""
    swerling: int = 0
    """Echo fluctuation case: 0, 1 or 3 (:mod:`radarfly.world.detection`)."""
    rcs_reference: float | None = None
    """Cross-section for which ``pd_at_range`` holds at the coverage radius, m^2 (None: the vehicle mean)."""
    antenna_z: float | None = field(default=None, kw_only=True, compare=False)
    """Absolute antenna height, m (terrain + mast); set by :meth:`bind`, None before."""
    horizon: HorizonTable | None = field(default=None, kw_only=True, repr=False, compare=False)
    """Masking table of the bound radar; set by :meth:`bind`, None before."""
    terrain: Terrain | None = field(default=None, kw_only=True, repr=False, compare=False)
    """The terrain the radar is bound to; None before :meth:`bind`."""
    earth: EarthModel = field(default=FLAT, kw_only=True, repr=False, compare=False)
    """Earth curvature and refraction in the line of sight and range (set by :meth:`bind`; flat)."""
    point_look: PointLook | None = field(default=None, kw_only=True, repr=False, compare=False)
    """Pd at a point and cut-off of a radar with a new look (:mod:`radarfly.world.looks`, set by
    the world); None: the default model (North's Pd, cut off at 2.5 R)."""

    def __post_init__(self) -> None:
        checks = {
            "coverage_radius": np.isfinite(self.coverage_radius) and self.coverage_radius > 0.0,
            "mast": np.isfinite(self.mast) and self.mast >= 0.0,
            "pfa": 0.0 < self.pfa < 0.5,
            "x": np.isfinite(self.x),
            "y": np.isfinite(self.y),
            "appears_at": np.isfinite(self.appears_at) and self.appears_at >= 0.0,
            "velocity": len(self.velocity) == 2 and bool(np.all(np.isfinite(self.velocity))),
            "scan_period": np.isfinite(self.scan_period) and self.scan_period >= 0.0,
            "swerling": self.swerling in (0, 1, 3),
            "rcs_reference": self.rcs_reference is None
            or (np.isfinite(self.rcs_reference) and self.rcs_reference > 0.0),
        }
        for name, ok in checks.items():
            if not ok:
                raise ValueError(f"Radar {self.name!r}: invalid {name} = {getattr(self, name)!r}")
        if not float(pd_from_snr(0.0, self.pfa)) < self.pd_at_range < 1.0:
            raise ValueError(
                f"Radar {self.name!r}: pd_at_range must be in (Pd(SNR=0), 1), got {self.pd_at_range}"
            )

    @classmethod
    def from_config(cls, cfg: Mapping[str, Any] | ScenarioRadar, index: int = 0) -> Radar:
        """Build from one ``[[radars]]`` entry (a ``RadarConfig`` or a mapping); unnamed: ``R<index+1>``."""
        table: Mapping[str, Any] = cfg if isinstance(cfg, Mapping) else cfg.model_dump()
        get = table.get
        x, y = table["position"]
        rcs_reference = get("rcs_reference")
        return cls(
            name=get("name") or f"R{index + 1}",
            x=float(x),
            y=float(y),
            coverage_radius=float(table["range"]),
            mast=float(get("mast", 10.0)),
            pd_at_range=float(get("pd_at_range", 0.9)),
            pfa=float(get("pfa", 1e-6)),
            appears_at=float(get("appears_at", 0.0)),
            velocity=tuple(float(v) for v in get("velocity", (0.0, 0.0))),  # type: ignore[arg-type]
            scan_period=float(get("scan_period", 0.0)),
            swerling=int(get("swerling", 0)),
            rcs_reference=None if rcs_reference is None else float(rcs_reference),
        )

    # ---- binding --------------------------------------------------------------------------------------

    def bind(
        self,
        terrain: Terrain,
        *,
        max_range: float | None = None,
        n_azimuth: int | None = None,
        range_step: float | None = None,
        earth: EarthModel = FLAT,
    ) -> Radar:
        """Return a copy placed on ``terrain``: antenna at terrain height + mast, horizon table laid out.

        ``max_range`` (default :attr:`exposure_range`) is how far the table reaches, m; see
        :meth:`HorizonTable.build` for the resolution defaults. ``earth``: the Earth model of the line of
        sight and the range (:mod:`radarfly.world.earth`; default a flat Earth).
        """
        z = float(terrain.height(self.x, self.y)) + self.mast
        reach = self.exposure_range if max_range is None else float(max_range)
        table = HorizonTable.build(
            terrain,
            (self.x, self.y, z),
            reach,
            n_azimuth=n_azimuth,
            range_step=range_step,
            lowering=earth.lowering,
        )
        return dataclasses.replace(self, antenna_z=z, horizon=table, terrain=terrain, earth=earth)

    @property
    def antenna(self) -> np.ndarray:
        """Antenna position (3,), m; needs a bound radar."""
        if self.antenna_z is None:
            raise ValueError(f"Radar {self.name!r} is not bound to a terrain: call radar.bind(terrain)")
        return np.array([self.x, self.y, self.antenna_z])

    # ---- threats that appear and move -----------------------------------------------------------------

    @property
    def is_moving(self) -> bool:
        """Whether the radar has a non-zero ground velocity."""
        return self.velocity[0] != 0.0 or self.velocity[1] != 0.0

    def on_at(self, t: ArrayLike) -> np.ndarray:
        """Whether the radar is on (and known to the vehicle) at time(s) ``t``, s: ``t >= appears_at``."""
        return np.asarray(t, dtype=float) >= self.appears_at

    def stop_time(self, bounds_xy: ArrayLike | None) -> float:
        """Time at which a moving radar reaches the edge of ``bounds_xy`` and stops, s.

        ``bounds_xy`` is ``[[xmin, xmax], [ymin, ymax]]`` (a world's bounds; a third row is ignored).
        ``inf`` for a still radar or without bounds. A radar that starts outside the bounds with a velocity
        is refused (ValueError naming it): it would never be stopped by them.
        """
        if not self.is_moving or bounds_xy is None:
            return float("inf")
        b = np.asarray(bounds_xy, dtype=float)[:2]
        t_stop = float("inf")
        for axis, (p, v) in enumerate(zip((self.x, self.y), self.velocity, strict=True)):
            lo, hi = b[axis]
            if not lo <= p <= hi:
                raise ValueError(f"Radar {self.name!r}: a moving radar must start inside the world's bounds")
            if v > 0.0:
                t_stop = min(t_stop, (hi - p) / v)
            elif v < 0.0:
                t_stop = min(t_stop, (lo - p) / v)
        return t_stop

    def xy_at(self, t: ArrayLike, bounds_xy: ArrayLike | None = None) -> np.ndarray:
        """Station (x, y) at time(s) ``t`` (s), shape ``t.shape + (2,)``: ``position + velocity * t``.

        The radar is held where it meets ``bounds_xy`` (see :meth:`stop_time`); times before 0 give the
        t = 0 position.
        """
        tt = np.clip(np.asarray(t, dtype=float), 0.0, self.stop_time(bounds_xy))
        return np.stack([self.x + self.velocity[0] * tt, self.y + self.velocity[1] * tt], axis=-1)

    def velocity_at(self, t: ArrayLike, bounds_xy: ArrayLike | None = None) -> np.ndarray:
        """Ground velocity (vx, vy) at time(s) ``t``: the radar's ``velocity`` until it stops, then 0."""
        moving = (np.asarray(t, dtype=float) < self.stop_time(bounds_xy))[..., None]
        return np.where(moving, np.asarray(self.velocity, dtype=float), 0.0)

    # ---- detection ------------------------------------------------------------------------------------

    @property
    def snr_at_range(self) -> float:
        """Linear SNR at the coverage radius, from inverting the Pd formula at ``pd_at_range``."""
        return float(snr_for_pd(self.pd_at_range, self.pfa))

    @property
    def exposure_range(self) -> float:
        """Range beyond which the radar's Pd is taken as zero, m.

        ``EXPOSURE_RANGE_FACTOR`` x R = 2.5 R, or the point look's reach
        (:func:`radarfly.world.looks.exposure_reach`).
        """
        if self.point_look is not None:
            return self.point_look.reach
        return EXPOSURE_RANGE_FACTOR * self.coverage_radius

    def snr(self, rng: ArrayLike) -> np.ndarray:
        """Linear SNR at slant range ``rng`` (m): ``SNR_R (R / r)^4`` (infinite at r = 0)."""
        r = np.asarray(rng, dtype=float)
        with np.errstate(divide="ignore"):
            return self.snr_at_range * (self.coverage_radius / r) ** 4

    def pd(self, rng: ArrayLike) -> np.ndarray:
        """Return the free-space detection probability at slant range ``rng``, m: no masking, no cut-off.

        North's approximation unless the world attached a :attr:`point_look` (the exact Pd of the
        radar's Swerling case for the vehicle's mean cross-section).
        """
        if self.point_look is not None:
            return self.point_look.pd(rng)
        return pd_from_snr(self.snr(rng), self.pfa)

    def distance(self, points: ArrayLike) -> np.ndarray:
        """Slant range from the antenna to points (..., 3), m.

        Euclidean on a flat Earth; with the Earth's curvature the chord in the curved geometry
        (:meth:`EarthModel.slant_range`).
        """
        if self.earth.is_flat:
            return np.linalg.norm(np.asarray(points, dtype=float) - self.antenna, axis=-1)
        p = np.asarray(points, dtype=float)
        a = self.antenna
        return self.earth.slant_range(p[..., 0] - a[0], p[..., 1] - a[1], a[2], p[..., 2])

    def visible(self, points: ArrayLike) -> np.ndarray:
        """Line of sight from the antenna by the horizon table (bool, (...) from (..., 3)).

        A point must also be above the terrain at its own (x, y), as the exact :func:`line_of_sight`
        requires: a buried point is never visible.
        """
        if self.horizon is None or self.terrain is None:
            raise ValueError(f"Radar {self.name!r} is not bound to a terrain: call radar.bind(terrain)")
        p = np.asarray(points, dtype=float)
        above = p[..., 2] > self.terrain.height(p[..., 0], p[..., 1])
        return above & self.horizon.visible(p)
