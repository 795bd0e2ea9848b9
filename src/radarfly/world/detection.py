"""Detection per look and over a flight: Swerling 0/1/3 Pd from SNR, calibration, cumulative Pd, risk.

Conventions (docs/detection.md):

- One look = one square-law detection of one resolution cell, single pulse (no integration), complex Gaussian
  noise. With the test statistic normalised to the noise power, ``x = |z|^2 / sigma_n^2``, noise alone gives
  ``x ~ Exp(1)``; a threshold ``Y = -ln Pfa`` gives the false-alarm probability ``Pfa`` exactly. Scipy's
  noncentral chi-square works on ``2 x`` (2 degrees of freedom), so its threshold is ``2 Y = -2 ln Pfa`` and
  a steady target of SNR ``s`` has noncentrality ``2 s``: ``Pd = Q1(sqrt(2 s), sqrt(2 Y))`` (Marcum).
- SNR is the linear power ratio of the look (mean SNR for the fluctuating cases); ``*_db`` helpers convert.
- Swerling 1: exponential RCS (chi-square, 2 dof); Swerling 3: chi-square with 4 dof. Both are scan-to-scan
  fluctuations: successive looks (scans) see independent draws, as the cumulative probability assumes.

Nothing here knows scenarios or radars: :class:`LookModel` is the calibration ``range`` / ``pd_at_range`` /
``rcs_reference`` a radar holds; :mod:`radarfly.world.radar` calibrates its coverage with :func:`pd_north` and
:func:`snr_required_north` (there named ``pd_from_snr`` and ``snr_for_pd``; the first is :func:`north_pd`,
:func:`pd_north` without its argument checks).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from functools import cached_property, lru_cache

import numpy as np
from numpy.typing import ArrayLike
from scipy.optimize import brentq
from scipy.special import erfc, erfcinv
from scipy.stats import ncx2

#: The Swerling cases this module implements.
SWERLING_CASES = (0, 1, 3)

#: North's approximation is within 0.01 (absolute) of the exact Swerling-0 Pd for every SNR >= 0 when
#: PFA_NORTH_MIN <= pfa <= PFA_NORTH_MAX (tests/test_detection.py checks it on a fine grid; the largest
#: error, 0.0098, is at pfa = 5e-3 and SNR ~ 0.6 dB, and it grows past 0.01 from pfa ~ 5.4e-3).
PFA_NORTH_MAX = 5e-3
PFA_NORTH_MIN = 1e-12

#: Floor of ``log(1 - Pd)`` (a cap of 100 on the risk of one look): see :func:`log_miss_single_look`.
LOG_MISS_FLOOR = -100.0


def db_to_linear(db: ArrayLike) -> np.ndarray:
    """Power ratio from decibels: ``10 ** (db / 10)``."""
    return np.power(10.0, np.asarray(db, dtype=float) / 10.0)


def linear_to_db(x: ArrayLike) -> np.ndarray:
    """Decibels from a power ratio: ``10 log10 x`` (-inf at 0)."""
    with np.errstate(divide="ignore"):
        return 10.0 * np.log10(np.asarray(x, dtype=float))


def _snr(snr: ArrayLike, db: bool) -> np.ndarray:
    s = db_to_linear(snr) if db else np.asarray(snr, dtype=float)
    if np.any(s < 0.0):
        raise ValueError("snr must be >= 0 (linear)")
    return s


def _threshold(pfa: ArrayLike) -> np.ndarray:
    p = np.asarray(pfa, dtype=float)
    if np.any(~((p > 0.0) & (p < 1.0))):
        raise ValueError(f"pfa must lie in (0, 1), got {pfa!r}")
    return -np.log(p)  # Y: Pfa = exp(-Y) for x ~ Exp(1)


# ---- Pd of one look -----------------------------------------------------------------------------------


def pd_swerling0(snr: ArrayLike, pfa: ArrayLike, *, db: bool = False) -> np.ndarray:
    """Exact single-look Pd of a steady target: Marcum ``Q1(sqrt(2 snr), sqrt(-2 ln pfa))``.

    Computed as scipy's noncentral chi-square survival function, 2 dof, noncentrality ``2 snr``, at
    ``-2 ln pfa``. ``snr`` (linear, or dB with ``db=True``) and ``pfa`` broadcast; an infinite SNR gives 1.
    """
    s = _snr(snr, db)
    y = _threshold(pfa)
    with np.errstate(invalid="ignore"):
        pd = ncx2.sf(2.0 * y, 2.0, 2.0 * s)
    return np.where(np.isinf(s), 1.0, pd)


def pd_swerling1(snr: ArrayLike, pfa: ArrayLike, *, db: bool = False) -> np.ndarray:
    """Single-look Pd of a Swerling-1 target (exponential RCS of mean ``snr``): ``pfa ** (1 / (1 + snr))``."""
    s = _snr(snr, db)
    return np.exp(-_threshold(pfa) / (1.0 + s))


def pd_swerling3(snr: ArrayLike, pfa: ArrayLike, *, db: bool = False) -> np.ndarray:
    """Single-look Pd of a Swerling-3 target (chi-square 4 dof RCS of mean ``snr``).

    ``Pd = exp(-2 Y / (2 + s)) (1 + 2 s Y / (2 + s)^2)``, ``Y = -ln pfa``: the steady-target density of
    ``x`` averaged over the 4-dof RCS density and integrated above ``Y`` (derivation in docs/detection.md;
    the same form as the single-pulse Swerling-3 entry of Richards' and Mahafza's tables). An infinite SNR
    gives 1.
    """
    s = _snr(snr, db)
    y = _threshold(pfa)
    with np.errstate(invalid="ignore"):
        pd = np.exp(-2.0 * y / (2.0 + s)) * (1.0 + 2.0 * s * y / (2.0 + s) ** 2)
    return np.where(np.isinf(s), 1.0, pd)


def pd_north(snr: ArrayLike, pfa: ArrayLike, *, db: bool = False) -> np.ndarray:
    """North's approximation of the steady-target Pd: ``0.5 erfc(sqrt(-ln pfa) - sqrt(snr + 0.5))``.

    Checks its arguments, then :func:`north_pd`. Within 0.01 of the exact value only in the region of
    :func:`north_within_tolerance`.
    """
    s = _snr(snr, db)
    _threshold(pfa)  # checks pfa
    return north_pd(s, pfa)


def north_pd(snr: ArrayLike, pfa: ArrayLike) -> np.ndarray:
    """North's approximation without argument checks: ``snr`` linear and >= 0, ``pfa`` in (0, 1).

    The radar's coverage model (``radarfly.world.pd_from_snr`` is this function), called in the planner's
    and the world's inner loops with a ``pfa`` checked when the radar was built.
    """
    return 0.5 * erfc(np.sqrt(-np.log(pfa)) - np.sqrt(np.asarray(snr, dtype=float) + 0.5))


def snr_required_north(pd: ArrayLike, pfa: float) -> np.ndarray:
    """Closed-form inverse of :func:`pd_north`: ``(sqrt(-ln pfa) - erfcinv(2 pd))^2 - 0.5``.

    The radar's calibration (``radarfly.world.snr_for_pd`` is this function), so a :class:`LookModel` with
    ``north=True`` reproduces the coverage model's calibration exactly.
    """
    p = np.asarray(pd, dtype=float)
    root = np.sqrt(-np.log(pfa)) - erfcinv(2.0 * p)  # = sqrt(snr + 0.5)
    if np.any(~np.isfinite(root)) or np.any(root < np.sqrt(0.5)):
        raise ValueError(f"pd must lie in ({float(pd_north(0.0, pfa)):.3g}, 1) for pfa={pfa:g}, got {pd!r}")
    return root * root - 0.5


def north_within_tolerance(pfa: ArrayLike) -> np.ndarray:
    """Whether North's approximation is within 0.01 of the exact Pd at ``pfa`` for every SNR >= 0."""
    p = np.asarray(pfa, dtype=float)
    return (p >= PFA_NORTH_MIN) & (p <= PFA_NORTH_MAX)


def pd_swerling0_fast(snr: ArrayLike, pfa: ArrayLike, *, db: bool = False) -> np.ndarray:
    """Steady-target Pd: North's approximation where it is within 0.01 of exact, the exact form elsewhere.

    The tolerance is absolute: at small Pd North overestimates by a large factor (x1.7 at pfa = 1e-6,
    0 dB), which a cumulative probability over many looks accumulates; use :func:`pd_swerling0` there.
    """
    s = _snr(snr, db)
    inside = north_within_tolerance(pfa)
    if np.all(inside):
        return pd_north(s, pfa)
    if not np.any(inside):
        return pd_swerling0(s, pfa)
    return np.where(inside, pd_north(s, pfa), pd_swerling0(s, pfa))


def pd_single_look(
    snr: ArrayLike, pfa: ArrayLike, swerling: int = 0, *, db: bool = False, fast: bool = False
) -> np.ndarray:
    """Pd of one look at SNR ``snr`` (mean SNR for fluctuating targets) for Swerling case 0, 1 or 3.

    ``fast=True`` uses :func:`pd_swerling0_fast` for case 0 (the closed forms of cases 1 and 3 are already
    fast).
    """
    if swerling == 0:
        return (pd_swerling0_fast if fast else pd_swerling0)(snr, pfa, db=db)
    if swerling == 1:
        return pd_swerling1(snr, pfa, db=db)
    if swerling == 3:
        return pd_swerling3(snr, pfa, db=db)
    raise ValueError(f"swerling must be one of {SWERLING_CASES}, got {swerling!r}")


def log_miss_single_look(
    snr: ArrayLike, pfa: ArrayLike, swerling: int = 0, *, db: bool = False
) -> np.ndarray:
    """``log(1 - Pd)`` of one look, computed without forming ``1 - Pd`` where that would cancel.

    Case 0 through the noncentral chi-square CDF (``log1p(-sf)`` where the CDF is above 1/2), case 1 as
    ``log(-expm1(-Y / (1 + s)))``, case 3 as ``log(-expm1(-u) - v exp(-u))`` from its closed form.
    Floored at :data:`LOG_MISS_FLOOR` (-100, a miss probability of 4e-44): scipy's noncentral chi-square
    CDF underflows to 0 below about e^-215 at pfa 1e-6 (e^-119 at pfa 0.9), so the floor keeps the
    function continuous; a risk ``-log(1 - Pd)`` is capped at 100 per look (certain detection).
    """
    s = _snr(snr, db)
    y = _threshold(pfa)
    with np.errstate(divide="ignore", invalid="ignore"):
        if swerling == 0:  # log of the CDF (direct, no cancellation); log1p(-sf) where the CDF is near 1
            s, y = np.broadcast_arrays(s, y)
            out = np.array(np.log(np.asarray(ncx2.cdf(2.0 * y, 2.0, 2.0 * s), dtype=float)))
            near_one = out > -0.7
            out[near_one] = np.log1p(-ncx2.sf(2.0 * y[near_one], 2.0, 2.0 * s[near_one]))
        elif swerling == 1:
            out = np.log(-np.expm1(-y / (1.0 + s)))
        elif swerling == 3:
            u, v = 2.0 * y / (2.0 + s), 2.0 * s * y / (2.0 + s) ** 2  # 1 - Pd = 1 - exp(-u) (1 + v)
            out = np.log(-np.expm1(-u) - v * np.exp(-u))
        else:
            raise ValueError(f"swerling must be one of {SWERLING_CASES}, got {swerling!r}")
    return np.where(np.isinf(s) | ~(out > LOG_MISS_FLOOR), LOG_MISS_FLOOR, out)


class Swerling0Table:
    """The exact steady-target Pd and ``log(1 - Pd)`` at one ``pfa``, tabulated for fast lookup.

    Knots every ``step_db`` (0.0025 dB) over [-80, 60] dB of SNR, one of them at ``anchor_db`` (a radar's
    calibration SNR, so the table is exact there), linear interpolation in dB on the uniform grid (direct
    indexing, no search): within 5e-7 of :func:`pd_swerling0` at every SNR >= 0 (tests/test_detection.py).
    Below -80 dB the first knot (Pd - pfa < 14 pfa 1e-8 there); above 60 dB the last (Pd = 1; 1 - Pd
    underflows from ~26 dB). ``log(1 - Pd)`` as :func:`log_miss_single_look`, floored at -100.
    """

    LO_DB, HI_DB = -80.0, 60.0

    def __init__(self, pfa: float, step_db: float = 0.0025, anchor_db: float = 0.0) -> None:
        self.pfa = float(pfa)
        k0 = math.ceil((self.LO_DB - anchor_db) / step_db)
        k1 = math.floor((self.HI_DB - anchor_db) / step_db)
        self.snr_db = anchor_db + np.arange(k0, k1 + 1) * step_db
        s = db_to_linear(self.snr_db)
        self.pd_knots = pd_swerling0(s, self.pfa)
        self.log_miss_knots = log_miss_single_look(s, self.pfa, 0)
        self._db0, self._step_db = float(self.snr_db[0]), float(step_db)
        self._pd_slope = np.append(np.diff(self.pd_knots), 0.0)
        self._log_miss_slope = np.append(np.diff(self.log_miss_knots), 0.0)

    def _locate(self, snr: ArrayLike, db: bool) -> tuple[np.ndarray, np.ndarray]:
        """Knot index and fraction of the way to the next knot (clamped to the table's ends)."""
        if db:
            u = (np.asarray(snr, dtype=float) - self._db0) / self._step_db
        else:
            with np.errstate(divide="ignore"):  # SNR 0 -> -inf -> the first knot
                u = (np.log(_snr(snr, False)) * _DB_PER_NEPER - self._db0) / self._step_db
        u = np.clip(u, 0.0, self.snr_db.size - 1.0)
        i = u.astype(np.intp)
        return i, u - i

    def pd(self, snr: ArrayLike, *, db: bool = False) -> np.ndarray:
        """Pd of one look (linear ``snr``, or dB with ``db=True``)."""
        i, f = self._locate(snr, db)
        return self.pd_knots[i] + f * self._pd_slope[i]

    def log_miss(self, snr: ArrayLike, *, db: bool = False) -> np.ndarray:
        """``log(1 - Pd)`` of one look, >= -100."""
        i, f = self._locate(snr, db)
        return self.log_miss_knots[i] + f * self._log_miss_slope[i]


_DB_PER_NEPER = 10.0 / math.log(10.0)  # 10 log10 x = ln x * 10 / ln 10


# ---- inverse and calibration --------------------------------------------------------------------------


def snr_required(pd: ArrayLike, pfa: float, swerling: int = 0) -> np.ndarray:
    """Linear SNR at which one look has detection probability ``pd`` (exact forms, not North's).

    Swerling 1 inverts in closed form, ``s = ln pfa / ln pd - 1``; cases 0 and 3 by Brent's method on the
    SNR in dB over [-40, 80] dB (Pd is increasing in SNR), to ~1e-12 dB.

    Raises
    ------
    ValueError
        If ``pd`` is not in (pfa, 1): Pd(SNR = 0) = pfa, so no non-negative SNR gives a smaller one.
    """
    p = np.asarray(pd, dtype=float)
    _threshold(pfa)
    if np.any(~((p > pfa) & (p < 1.0))):
        raise ValueError(f"pd must lie in ({pfa:g}, 1) for pfa={pfa:g}, got {pd!r}")
    if swerling == 1:
        return np.log(pfa) / np.log(p) - 1.0
    if swerling not in SWERLING_CASES:
        raise ValueError(f"swerling must be one of {SWERLING_CASES}, got {swerling!r}")

    return np.vectorize(
        lambda target: _snr_required_one(float(target), float(pfa), int(swerling)), otypes=[float]
    )(p)


@lru_cache(maxsize=1024)
def _snr_required_one(target: float, pfa: float, swerling: int) -> float:
    """:func:`snr_required` of one Pd (Brent's method; kept: every look model of a radar asks again)."""

    def f(x_db: float) -> float:
        return float(pd_single_look(10.0 ** (x_db / 10.0), pfa, swerling)) - target

    lo, hi = -40.0, 80.0
    if f(lo) >= 0.0:  # pd within rounding of pfa: the SNR is ~0
        return 0.0
    return 10.0 ** (brentq(f, lo, hi, xtol=1e-12, rtol=1e-14, maxiter=200) / 10.0)


@dataclass(frozen=True)
class LookModel:
    """One radar's look: calibration ``range`` / ``pd_at_range`` / ``rcs_reference`` and Swerling case.

    One look at a target of ``rcs_reference`` (m^2) at ``range`` (m) has ``Pd = pd_at_range`` under the
    radar's own case, so the reference SNR depends on the case; then
    ``SNR(r, rcs) = snr_ref * (rcs / rcs_reference) * (range / r) ** 4``.

    ``north=True`` (Swerling 0 only, and only inside :func:`north_within_tolerance`): North's approximation
    for both the calibration and the looks, bit for bit today's model (``Radar.snr`` / ``Radar.pd``) when
    ``rcs == rcs_reference``. Otherwise ``tabulated`` (default): Swerling 0 looks up a
    :class:`Swerling0Table` (within 5e-7 of the exact Pd, ~15x faster, built on first use in ~0.3 s);
    ``False`` evaluates the Marcum Q every time. The closed forms of cases 1 and 3 are always direct.
    """

    range: float
    rcs_reference: float
    pd_at_range: float = 0.9
    pfa: float = 1e-6
    swerling: int = 0
    tabulated: bool = True
    north: bool = False
    snr_ref: float = field(init=False)

    def __post_init__(self) -> None:
        if not (self.range > 0.0 and self.rcs_reference > 0.0):
            raise ValueError("range and rcs_reference must be > 0")
        if self.swerling not in SWERLING_CASES:
            raise ValueError(f"swerling must be one of {SWERLING_CASES}, got {self.swerling!r}")
        if self.north and not (self.swerling == 0 and bool(north_within_tolerance(self.pfa))):
            raise ValueError(
                f"north=True needs swerling 0 and {PFA_NORTH_MIN:g} <= pfa <= {PFA_NORTH_MAX:g} (within 0.01)"
            )
        inverse = snr_required_north(self.pd_at_range, self.pfa) if self.north else None
        if inverse is None:
            inverse = snr_required(self.pd_at_range, self.pfa, self.swerling)
        object.__setattr__(self, "snr_ref", float(inverse))

    def snr(self, distance: ArrayLike, rcs: ArrayLike) -> np.ndarray:
        """Linear SNR of one look at ``distance`` (m) from the antenna for a cross-section ``rcs`` (m^2)."""
        r = np.asarray(distance, dtype=float)
        with np.errstate(divide="ignore"):
            return self.snr_ref * (np.asarray(rcs, dtype=float) / self.rcs_reference) * (self.range / r) ** 4

    def range_at_pd(self, pd: float, rcs: float | None = None) -> float:
        """Distance (m) at which one look at ``rcs`` (default ``rcs_reference``) has Pd ``pd``.

        ``range * (snr_ref / SNR(pd) * rcs / rcs_reference) ** (1/4)``: e.g. the exposure cut-off, which
        the fluctuating cases push out (Pd 1e-4 at 2.2 R for Swerling 0 but 4.0 R for Swerling 1).
        """
        need = snr_required_north(pd, self.pfa) if self.north else snr_required(pd, self.pfa, self.swerling)
        ratio = 1.0 if rcs is None else rcs / self.rcs_reference
        return float(self.range * (self.snr_ref * ratio / float(need)) ** 0.25)

    @cached_property
    def table(self) -> Swerling0Table:
        """The Swerling-0 lookup table at this radar's ``pfa``, exact at ``snr_ref`` (built on first use)."""
        return Swerling0Table(self.pfa, anchor_db=float(linear_to_db(self.snr_ref)))

    def pd(self, distance: ArrayLike, rcs: ArrayLike, visible: ArrayLike | None = None) -> np.ndarray:
        """Pd of one look; a look without line of sight (``visible`` False) has Pd 0."""
        snr = self.snr(distance, rcs)
        if self.north:
            pd = pd_north(snr, self.pfa)
        elif self.swerling == 0 and self.tabulated:
            pd = self.table.pd(snr)
        else:
            pd = pd_single_look(snr, self.pfa, self.swerling)
        return pd if visible is None else np.where(np.asarray(visible, dtype=bool), pd, 0.0)

    def risk(self, distance: ArrayLike, rcs: ArrayLike, visible: ArrayLike | None = None) -> np.ndarray:
        """``-log(1 - Pd)`` of one look, accurate near Pd = 1; 0 without line of sight."""
        snr = self.snr(distance, rcs)
        if self.north:
            with np.errstate(divide="ignore"):
                r = np.minimum(-np.log1p(-pd_north(snr, self.pfa)), -LOG_MISS_FLOOR)
        elif self.swerling == 0 and self.tabulated:
            r = -self.table.log_miss(snr)
        else:
            r = -log_miss_single_look(snr, self.pfa, self.swerling)
        return r if visible is None else np.where(np.asarray(visible, dtype=bool), r, 0.0)


# ---- looks along a flight -----------------------------------------------------------------------------


def look_times(duration: float, scan_period: float, dt: float) -> np.ndarray:
    """Times of a radar's looks over ``[0, duration]``: ``0, T, 2T, ...`` for ``scan_period`` T > 0.

    ``scan_period = 0`` ("continuous look", today's model) means one look per simulation step ``dt``: a
    cumulative probability over truly continuous independent looks is 1 for any Pd > 0, so "continuous" is
    only meaningful at a finite look rate, and the step is the rate at which the simulation (and today's
    ``detected_steps``) observes the vehicle. Such a probability depends on ``dt``; a finite ``scan_period``
    does not.
    """
    if duration < 0.0 or scan_period < 0.0 or dt <= 0.0:
        raise ValueError("need duration >= 0, scan_period >= 0, dt > 0")
    step = dt if scan_period == 0.0 else scan_period
    n = int(math.floor(duration / step * (1.0 + 1e-12))) + 1
    return np.arange(n) * step


def positions_at(t: ArrayLike, pos: ArrayLike, times: ArrayLike) -> np.ndarray:
    """Positions (M, 3) at ``times``, linearly interpolated in a logged track ``pos`` (N, 3) at ``t`` (N,)."""
    tt = np.asarray(t, dtype=float)
    p = np.asarray(pos, dtype=float)
    q = np.asarray(times, dtype=float)
    return np.column_stack([np.interp(q, tt, p[:, k]) for k in range(p.shape[1])])


def risk_from_pd(pd: ArrayLike) -> np.ndarray:
    """The additive risk of a look, ``-log(1 - Pd)``: sums over looks to ``-log P(unseen)``; inf at Pd = 1."""
    with np.errstate(divide="ignore"):
        return -np.log1p(-np.asarray(pd, dtype=float))


def risk_rate(risk_per_look: ArrayLike, scan_period: float, dt: float) -> np.ndarray:
    """Risk per second of flight: ``risk / T`` (one look every ``scan_period`` T; every ``dt`` when T = 0).

    A planner integrates this along an edge at the trajectory's speed, ``int risk_rate ds / v``, to get the
    edge's ``-log P(unseen)`` (looks spread uniformly in time instead of at their exact instants).
    """
    return np.asarray(risk_per_look, dtype=float) / (dt if scan_period == 0.0 else scan_period)


def _masked(pd: ArrayLike, visible: ArrayLike | None) -> np.ndarray:
    p = np.asarray(pd, dtype=float)
    if np.any((p < 0.0) | (p > 1.0)):
        raise ValueError("pd must lie in [0, 1]")
    return p if visible is None else np.where(np.asarray(visible, dtype=bool), p, 0.0)


def cumulative_probability(pd: ArrayLike, visible: ArrayLike | None = None, axis: int = -1) -> np.ndarray:
    """``1 - prod_k (1 - Pd_k)`` along ``axis``, as ``-expm1(sum log1p(-Pd))``; masked looks count zero."""
    with np.errstate(divide="ignore"):  # a look with Pd = 1: log1p(-1) = -inf, P = 1
        return -np.expm1(np.sum(np.log1p(-_masked(pd, visible)), axis=axis))


def cumulative_over_time(pd: ArrayLike, visible: ArrayLike | None = None, axis: int = -1) -> np.ndarray:
    """Probability of at least one detection by each look (running :func:`cumulative_probability`)."""
    with np.errstate(divide="ignore"):
        return -np.expm1(np.cumsum(np.log1p(-_masked(pd, visible)), axis=axis))


def detection_probability(
    pd_per_radar: Sequence[ArrayLike], visible_per_radar: Sequence[ArrayLike | None] | None = None
) -> tuple[float, list[float]]:
    """Mission detection probability over all radars, and per radar (in the given order).

    ``pd_per_radar[i]`` holds radar i's per-look Pd at its own look times (radars may look a different
    number of times); ``visible_per_radar[i]`` masks them. Looks of different radars are independent, so
    ``P_all = 1 - prod_i (1 - P_i)``, summed in the log domain.
    """
    vis = visible_per_radar if visible_per_radar is not None else [None] * len(pd_per_radar)
    if len(vis) != len(pd_per_radar):
        raise ValueError("visible_per_radar must have one entry per radar")
    with np.errstate(divide="ignore"):
        logs = [float(np.sum(np.log1p(-_masked(p, v)))) for p, v in zip(pd_per_radar, vis, strict=True)]
    per_radar = [float(-math.expm1(s)) for s in logs]
    return float(-math.expm1(sum(logs))), per_radar


__all__ = [
    "LOG_MISS_FLOOR",
    "PFA_NORTH_MAX",
    "PFA_NORTH_MIN",
    "SWERLING_CASES",
    "LookModel",
    "Swerling0Table",
    "cumulative_over_time",
    "cumulative_probability",
    "db_to_linear",
    "detection_probability",
    "linear_to_db",
    "log_miss_single_look",
    "look_times",
    "north_within_tolerance",
    "pd_north",
    "pd_single_look",
    "pd_swerling0",
    "pd_swerling0_fast",
    "pd_swerling1",
    "pd_swerling3",
    "positions_at",
    "risk_from_pd",
    "risk_rate",
    "snr_required",
    "snr_required_north",
]
