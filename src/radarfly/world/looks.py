"""Each radar's look model in a world: its calibration bound to the vehicle's cross-section.

The calibration is :mod:`radarfly.world.detection`'s, the cross-section :mod:`radarfly.world.rcs`'s.

Two uses, two models (docs/detection.md, "Wired in"):

* **Point queries** (``world.exposure``, ``per_radar_pd``, the planner's exposure cost) have no attitude: a
  point is seen with the vehicle's mean cross-section :attr:`AspectRCS.mean`. A radar whose detection fields
  are all at their defaults (``scan_period = 0``, ``swerling = 0``, no ``rcs_reference``) on a vehicle of the
  default cross-section keeps the default model exactly (:meth:`Radar.pd`, North's approximation, cut off at
  2.5 R): :func:`is_default_look`, and the world attaches no :class:`PointLook`. Any other radar gets a
  :class:`PointLook`: the exact (tabulated) Pd of its Swerling case at ``SNR_ref (mean / rcs_reference)
  (R / r)^4``, cut off where it falls below the default model's Pd at 2.5 R (:func:`exposure_reach`).
* **Looks along a flight** (:mod:`radarfly.world.flight_detection`) and the planner's **risk**
  (:mod:`radarfly.planning.risk`): :func:`look_model`, always exact (the Swerling-0 table, never North:
  North overestimates small Pd by a large factor, which many looks accumulate), with the RCS of the flown
  aspect (flight) or the mean (planner).

This module does not import :mod:`radarfly.world.radar` (which holds a :class:`PointLook`): the radar is
duck-typed here.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from functools import lru_cache
from typing import TYPE_CHECKING, Protocol

import numpy as np
from numpy.typing import ArrayLike

from radarfly.world.detection import LookModel, Swerling0Table, linear_to_db, pd_north, snr_required_north
from radarfly.world.rcs import DEFAULT_RCS, AspectRCS

if TYPE_CHECKING:
    from radarfly.interfaces import ConfigTable

#: The default model's exposure cut-off, as a multiple of the coverage radius
#: (``radar.EXPOSURE_RANGE_FACTOR``; repeated here because radar.py imports this module's type; a test
#: checks the two agree).
DEFAULT_CUTOFF_FACTOR = 2.5



class LookedRadar(Protocol):
    """What a look model reads of a radar (:class:`radarfly.world.radar.Radar` is one)."""

    @property
    def coverage_radius(self) -> float:
        """Range at which Pd = ``pd_at_range``, m."""
        ...

    @property
    def pd_at_range(self) -> float:
        """Pd at the coverage radius."""
        ...

    @property
    def pfa(self) -> float:
        """False-alarm probability."""
        ...

    @property
    def scan_period(self) -> float:
        """Time between two looks, s (0: continuous)."""
        ...

    @property
    def swerling(self) -> int:
        """Swerling case 0, 1 or 3."""
        ...

    @property
    def rcs_reference(self) -> float | None:
        """The cross-section ``range`` was set for, m^2 (None: the vehicle's mean)."""
        ...


def is_default_look(radar: LookedRadar, rcs: AspectRCS) -> bool:
    """Whether ``radar`` and the vehicle's ``rcs`` have every detection field at its default."""
    fields = radar.scan_period == 0.0 and radar.swerling == 0 and radar.rcs_reference is None
    return bool(fields and rcs == DEFAULT_RCS)


def reference_rcs(radar: LookedRadar, rcs: AspectRCS) -> float:
    """The cross-section ``pd_at_range`` holds for at ``range``: ``rcs_reference``, default the mean RCS."""
    return float(rcs.mean if radar.rcs_reference is None else radar.rcs_reference)


@lru_cache(maxsize=64)
def _table(pfa: float, anchor_db: float) -> Swerling0Table:
    return Swerling0Table(pfa, anchor_db=anchor_db)


def look_model(radar: LookedRadar, rcs: AspectRCS) -> LookModel:
    """The exact look model of ``radar`` for a vehicle of cross-section ``rcs`` (tabulated for Swerling 0).

    The Swerling-0 table (~0.3 s to build) is shared by every radar with the same ``pfa`` and
    ``pd_at_range`` (it depends on the range only through the SNR, which it is indexed by).
    """
    model = LookModel(
        range=float(radar.coverage_radius),
        rcs_reference=reference_rcs(radar, rcs),
        pd_at_range=float(radar.pd_at_range),
        pfa=float(radar.pfa),
        swerling=int(radar.swerling),
    )
    if model.swerling == 0:
        # share the table between models (LookModel.table is a cached_property: its slot is the instance's)
        model.__dict__["table"] = _table(model.pfa, float(linear_to_db(model.snr_ref)))
    return model


def cutoff_pd(radar: LookedRadar) -> float:
    """The default model's Pd at its cut-off ``2.5 R`` (North, the radar's ``pd_at_range`` and ``pfa``).

    6.7e-5 at the defaults. A look less likely than this is not counted by any model.
    """
    snr = snr_required_north(radar.pd_at_range, radar.pfa) * DEFAULT_CUTOFF_FACTOR**-4
    return float(pd_north(snr, radar.pfa))


def exposure_reach(radar: LookedRadar, model: LookModel, rcs: AspectRCS) -> float:
    """Exposure cut-off (m) of a radar with a new look (never less than the default 2.5 R).

    Where one look at the vehicle's largest aspect cross-section has :func:`cutoff_pd`. Fluctuating targets
    are seen much farther out (Swerling 1 at the defaults: 4.6 R instead of 2.5 R).
    """
    largest = max(rcs.front, rcs.side, rcs.top, rcs.bottom)
    reach = model.range_at_pd(cutoff_pd(radar), largest)
    return float(max(DEFAULT_CUTOFF_FACTOR * radar.coverage_radius, reach))


@dataclass(frozen=True)
class PointLook:
    """A radar's Pd at a point for the vehicle's mean cross-section (no attitude), and its cut-off."""

    model: LookModel
    """The exact look model (:func:`look_model`)."""
    rcs: float
    """Cross-section of a point query: the vehicle's mean RCS, m^2."""
    reach: float
    """Exposure cut-off, m (:func:`exposure_reach`)."""

    def pd(self, distance: ArrayLike) -> np.ndarray:
        """Pd of one look at slant ranges ``distance`` (m), no masking, no cut-off."""
        return self.model.pd(distance, self.rcs)


def point_look(radar: LookedRadar, rcs: AspectRCS) -> PointLook | None:
    """The :class:`PointLook` of ``radar`` for the vehicle ``rcs``; None at the defaults (the North model)."""
    if is_default_look(radar, rcs):
        return None
    model = look_model(radar, rcs)
    return PointLook(model, float(rcs.mean), exposure_reach(radar, model, rcs))


def rcs_from_config(cfg: Mapping[str, float] | ConfigTable | None) -> AspectRCS:
    """The vehicle's :class:`AspectRCS` from ``[vehicle] rcs`` (``RCSConfig``, mapping; None: default)."""
    if cfg is None:
        return DEFAULT_RCS
    table = cfg if isinstance(cfg, Mapping) else cfg.model_dump()
    return AspectRCS.from_mapping(table)


__all__ = [
    "DEFAULT_CUTOFF_FACTOR",
    "PointLook",
    "cutoff_pd",
    "exposure_reach",
    "is_default_look",
    "look_model",
    "point_look",
    "rcs_from_config",
    "reference_rcs",
]
