"""Every radar's slant range, line of sight and one look's Pd at a few samples, as one array evaluation.

:class:`DetectionTracker` takes a flight's looks a few samples at a time (the learning environment's one
step: two samples); per radar and per query the world's general code pays numpy's call overhead many times
over. :class:`StepLooks` answers the same three questions for all radars at once, over the (sample, radar)
pairs that count: element by element the operations of :func:`~radarfly.world.flight_detection.still_reach`,
the world's timed queries (:mod:`radarfly.world.threats`) and :func:`~radarfly.world.flight_detection.
look_pd`, in their order, so each value equals theirs to the last bit.

It covers a flat Earth: still radars (pop-ups included) through one :class:`HorizonStack`, moving ones
through :class:`~radarfly.world.threats.RadarAtTimes`, and Swerling-0 tabulated look models through one
stacked table (other look models are evaluated per radar on their pairs). :func:`step_looks` returns None
where it does not apply (a curved Earth, or masking without flat-Earth horizon tables).

With numba installed (the ``fast`` extra) and no moving radar, :meth:`StepLooks.ranges` and, with every
look model tabulated, :meth:`StepLooks.pd` run as compiled loops over the pairs
(:mod:`radarfly.world.step_looks_kernel`; the numpy path here is their specification, equal to roundoff).
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

from radarfly.world import step_looks_kernel as kernel
from radarfly.world.horizon_stack import HorizonStack
from radarfly.world.threats import RadarAtTimes

if TYPE_CHECKING:
    from radarfly.world.detection import LookModel
    from radarfly.world.rcs import AspectRCS
    from radarfly.world.world import World

_DB_PER_NEPER = 10.0 / math.log(10.0)  # as Swerling0Table's


class _StackedTables:
    """The Swerling-0 tables of several look models as one: :meth:`Swerling0Table.pd` on pairs."""

    def __init__(self, models: list[LookModel]) -> None:
        tables = [m.table for m in models]
        sizes = np.array([t.snr_db.size for t in tables], dtype=np.intp)
        self.offset = np.concatenate([[0], np.cumsum(sizes)[:-1]]).astype(np.intp)
        self.top = sizes - 1.0
        self.knots = np.concatenate([t.pd_knots for t in tables])
        self.slope = np.concatenate([t._pd_slope for t in tables])
        self.db0 = np.array([t._db0 for t in tables])
        self.step_db = np.array([t._step_db for t in tables])
        self.snr_ref = np.array([m.snr_ref for m in models])
        self.rcs_reference = np.array([m.rcs_reference for m in models])
        self.range = np.array([m.range for m in models])

    def pd(self, c: np.ndarray, r: np.ndarray, rcs: np.ndarray) -> np.ndarray:
        """Pd of one look of the models ``c`` (pairs) at slant ranges ``r`` for cross-sections ``rcs``."""
        snr = self.snr_ref[c] * (rcs / self.rcs_reference[c]) * (self.range[c] / r) ** 4
        with np.errstate(divide="ignore"):
            u = (np.log(snr) * _DB_PER_NEPER - self.db0[c]) / self.step_db[c]
        u = np.clip(u, 0.0, self.top[c])
        i = u.astype(np.intp)
        f = u - i
        j = self.offset[c] + i
        return self.knots[j] + f * self.slope[j]  # type: ignore[no-any-return]


class StepLooks:
    """Slant ranges, lines of sight and one look's Pd of every radar of a world at a few samples.

    Build it with :func:`step_looks`. Parameters: the world (flat Earth), its radars' look models
    (:func:`~radarfly.world.looks.look_model`) and the vehicle's :class:`~radarfly.world.rcs.AspectRCS`.
    """

    def __init__(self, world: World, models: list[LookModel], vehicle: AspectRCS) -> None:
        radars = list(world.radars)
        self.world, self.models, self.vehicle = world, models, vehicle
        self.timed = bool(world.has_timed_radars)
        self.masking = bool(world.terrain_masking)
        self.moving = [j for j, r in enumerate(radars) if r.is_moving]
        self.still = np.array([j for j, r in enumerate(radars) if not r.is_moving], dtype=np.intp)
        self.radars = radars
        self.antennas = np.array([r.antenna for r in radars], dtype=float).reshape(-1, 3)
        self.cover = np.array([r.coverage_radius for r in radars], dtype=float)
        self.reach = np.array([r.exposure_range for r in radars], dtype=float)
        self.appears = np.array([r.appears_at for r in radars], dtype=float)
        self.stack = None
        if self.masking and len(self.still):
            self.stack = HorizonStack([radars[j].horizon for j in self.still])
        tab = [m.swerling == 0 and m.tabulated and not m.north for m in models]
        self.tabulated = np.array(tab, dtype=bool)
        self.table_index = np.cumsum(self.tabulated) - 1  # each tabulated radar's row in the stack
        self.tables = _StackedTables([m for m, t in zip(models, tab, strict=True) if t]) if any(tab) else None
        self.compiled = kernel.AVAILABLE and not self.moving
        """Whether :meth:`ranges` runs compiled (and :meth:`pd`, every look model tabulated)."""
        self.compiled_pd = self.compiled and bool(self.tabulated.all())
        if self.compiled:
            self._kernel_tables()

    def _kernel_tables(self) -> None:
        """The constants of :mod:`radarfly.world.step_looks_kernel` as contiguous tables."""
        cols = [self.antennas[:, 0], self.antennas[:, 1], self.antennas[:, 2], self.cover, self.reach]
        self._radar_table = np.ascontiguousarray(np.column_stack([*cols, self.appears]))
        st = self.stack
        if st is None:
            self._horizon_table, self._slopes = np.zeros((0, 8)), np.zeros(1)
        else:
            ant = st.antenna
            hor = [ant[:, 0], ant[:, 1], ant[:, 2], st.range_step, st.daz, st.n_az, st.n_r]
            self._horizon_table = np.ascontiguousarray(np.column_stack([*hor, st.offset]), dtype=float)
            self._slopes = np.ascontiguousarray(st.flat)
        v = self.vehicle
        self._aspect = np.array([v.front, v.side, v.top, v.bottom, v.mean], dtype=float)
        tb = self.tables
        if self.compiled_pd and tb is not None:
            look = [tb.snr_ref, tb.rcs_reference, tb.range, tb.db0, tb.step_db, tb.top, tb.offset]
            self._look_table = np.ascontiguousarray(np.column_stack(look), dtype=float)
            self._knots, self._slope = np.ascontiguousarray(tb.knots), np.ascontiguousarray(tb.slope)

    def ranges(
        self, p: np.ndarray, t: np.ndarray, ground: np.ndarray | None
    ) -> tuple[np.ndarray, np.ndarray, dict[int, RadarAtTimes]]:
        """Slant ranges (m, K; +inf while a radar is off) and the pairs that count (on, within reach, seen).

        Also the moving radars at the samples' times (radar index -> :class:`RadarAtTimes`).
        ``ground``: the terrain height under ``p`` (None: evaluated here).
        """
        movers: dict[int, RadarAtTimes] = {}
        if self.compiled:
            d, counted = self._ranges_compiled(p, t, ground)
            return d, counted, movers
        d = np.linalg.norm(p[:, None, :] - self.antennas[None, :, :], axis=-1)
        if self.timed:  # the world's timed queries: (|p - a| - R) + R, +inf while off
            for j in self.moving:
                movers[j] = c = RadarAtTimes(self.world, self.radars[j], p, t)
                d[:, j] = c.rng
            on = t[:, None] >= self.appears[None, :]
            d = np.where(on, d - self.cover, np.inf) + self.cover
        counted = d <= self.reach
        if self.masking and counted.any():
            if ground is None:
                ground = np.asarray(self.world.terrain.height(p[:, 0], p[:, 1]), dtype=float)
            above = p[:, 2] > ground
            counted &= above[:, None]
            if self.stack is not None and counted[:, self.still].any():
                counted[:, self.still] &= self.stack.visible(p)
            for j in self.moving:
                idx = np.flatnonzero(counted[:, j])
                if idx.size:  # the exact ray march from the moving antenna (above the ground already)
                    counted[idx, j] = movers[j].sees(idx)
        return d, counted, movers

    def _ranges_compiled(
        self, p: np.ndarray, t: np.ndarray, ground: np.ndarray | None
    ) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`ranges` by :func:`~radarfly.world.step_looks_kernel.ranges_pairs` (still radars only)."""
        pc = np.ascontiguousarray(p, dtype=float)
        m = len(pc)
        if not self.masking:
            g = np.zeros(m)
        elif ground is None:
            g = np.asarray(self.world.terrain.height(pc[:, 0], pc[:, 1]), dtype=float).reshape(m)
        else:
            g = np.ascontiguousarray(ground, dtype=float).reshape(m)
        d = np.empty((m, len(self.radars)))
        counted = np.empty((m, len(self.radars)), dtype=np.bool_)
        tc = np.ascontiguousarray(t, dtype=float).reshape(m)
        kernel.ranges_pairs(
            pc, tc, g, self._radar_table, self.timed, self.masking, self._horizon_table, self._slopes, d,
            counted,
        )  # fmt: skip
        return d, counted

    def pd(
        self,
        p: np.ndarray,
        euler: np.ndarray,
        d: np.ndarray,
        counted: np.ndarray,
        movers: dict[int, RadarAtTimes],
    ) -> np.ndarray:
        """One look's Pd (m, K) at the samples ``p``, ``euler`` (0 where a pair does not count)."""
        if self.compiled_pd and not movers:
            pd_all = np.empty(d.shape)
            kernel.pd_pairs(
                np.ascontiguousarray(p, dtype=float), np.ascontiguousarray(euler, dtype=float),
                np.ascontiguousarray(d), np.ascontiguousarray(counted), self.antennas, self._aspect,
                self._look_table, self._knots, self._slope, pd_all,
            )  # fmt: skip
            return pd_all
        pd = np.zeros(d.shape)
        rows, cols = np.nonzero(counted)
        if not rows.size:
            return pd
        ant = self.antennas[cols]
        for j, c in movers.items():
            sel = cols == j
            if sel.any() and c.antennas is not None:
                ant[sel] = c.antennas[rows[sel]]
        rcs = self.vehicle.seen_from(ant, p[rows], euler[rows])
        r = d[rows, cols]
        tab = self.tabulated[cols]
        out = np.empty(rows.size)
        if self.tables is not None and tab.any():
            out[tab] = self.tables.pd(self.table_index[cols[tab]], r[tab], rcs[tab])
        for j in np.unique(cols[~tab]).tolist():
            sel = cols == j
            out[sel] = self.models[j].pd(r[sel], rcs[sel])
        pd[rows, cols] = out
        return pd


def step_looks(world: World, models: list[LookModel], vehicle: AspectRCS) -> StepLooks | None:
    """A :class:`StepLooks` of ``world``, or None where it does not apply (module docstring)."""
    radars = list(world.radars)
    if not radars or not all(r.earth.is_flat for r in radars):
        return None
    if world.terrain_masking:
        horizons = [r.horizon for r in radars if not r.is_moving]
        if any(h is None or h.lowering for h in horizons):
            return None
    return StepLooks(world, models, vehicle)


__all__ = ["StepLooks", "step_looks"]
