"""What the lockstep feeds a batch every control step, as arrays: the references and the normal draws.

* :class:`StepInputs` holds the references of a batch's flights in tables of ``chunk`` steps (a
  pre-sampled reference's own samples, copied once per chunk; a reference sampled per step is sampled once
  per step for all the flights that share it) and their normal draws, ``chunk`` steps at a time from each
  flight's own Generator: ``standard_normal((chunk, n))`` reads the stream as ``chunk`` calls of
  ``standard_normal(n)`` do, so each step's draws are the single flight's. When a flight leaves the batch
  its Generator is set back to the draws it used (the stream as the single flight leaves it).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from radarfly.interfaces import Reference
from radarfly.sim.loop import _ReferenceFeed

#: Control steps of references and draws prepared at once.
CHUNK = 128


class StepInputs:
    """The references and normal draws of a batch's flights, step by step (module docstring).

    Parameters
    ----------
    feeds
        Each flight's reference feed.
    rngs
        Each flight's Generator (None: the flight draws nothing).
    n_draws
        The normal draws a flight takes per control step (the same for every flight with a Generator).
    """

    def __init__(
        self, feeds: Sequence[_ReferenceFeed], rngs: Sequence[np.random.Generator | None], n_draws: int
    ) -> None:
        self.feeds = list(feeds)
        self.rngs = list(rngs)
        self.n = n_draws
        b = len(self.feeds)
        self.pre = np.array([f.presampled for f in self.feeds], dtype=bool)
        self.k0 = -CHUNK  # the first step of the current tables
        self.pos, self.vel, self.acc = (np.zeros((CHUNK, b, 3)) for _ in range(3))
        self.yaw, self.rate = np.zeros((CHUNK, b)), np.zeros((CHUNK, b))
        self.draws = np.zeros((CHUNK, b, n_draws))
        self.states: list[object] = [None] * b  # each Generator's state at the chunk's start
        self.used = 0  # steps of the chunk's draws taken
        self._groups_key: bool | None = None  # None: the groups are to be made (rows or references changed)
        self._groups: list[tuple[_ReferenceFeed, np.ndarray | slice]] = []

    def keep(self, rows: np.ndarray) -> None:
        """Keep the flights of ``rows`` (in order); the others' Generators are set back to what they used."""
        kept = {int(r) for r in rows}
        for i in range(len(self.feeds)):
            if i not in kept:
                self._rewind(i)
        self.feeds = [self.feeds[i] for i in rows]
        self.rngs = [self.rngs[i] for i in rows]
        self.states = [self.states[i] for i in rows]
        self.pre = self.pre[rows]
        self._groups_key = None
        self.pos, self.vel, self.acc = self.pos[:, rows], self.vel[:, rows], self.acc[:, rows]
        self.yaw, self.rate, self.draws = self.yaw[:, rows], self.rate[:, rows], self.draws[:, rows]

    def close(self) -> None:
        """Set every Generator back to the draws its flight used (at the end of the batch)."""
        for i in range(len(self.feeds)):
            self._rewind(i)
        self.states = [None] * len(self.feeds)

    def _rewind(self, i: int) -> None:
        rng, state = self.rngs[i], self.states[i]
        if rng is None or state is None or self.used == CHUNK:
            return
        rng.bit_generator.state = state  # type: ignore[assignment]
        if self.used:
            rng.standard_normal((self.used, self.n))

    def _fill(self, k: int) -> None:
        """The tables of steps k .. k + CHUNK - 1."""
        self.k0 = k
        for i, f in enumerate(self.feeds):
            if f.presampled:
                self._fill_row(i)
        self.used = 0
        if self.n:
            for i, rng in enumerate(self.rngs):
                if rng is not None:
                    self.states[i] = rng.bit_generator.state
                    self.draws[:, i] = rng.standard_normal((CHUNK, self.n))

    def _fill_row(self, i: int, start: int = 0) -> None:
        """Row ``i``'s pre-sampled references from step ``k0 + start`` to the chunk's end."""
        f, k0 = self.feeds[i], self.k0
        lo, hi = k0 + start, min(k0 + CHUNK, f.n_steps)
        m = hi - lo
        if m <= 0:
            return
        self.pos[start : start + m, i] = f._pos[lo:hi]
        self.vel[start : start + m, i] = f._vel[lo:hi]
        self.acc[start : start + m, i] = f._acc[lo:hi]
        self.yaw[start : start + m, i] = f._yaw[lo:hi]
        self.rate[start : start + m, i] = f._rate[lo:hi]

    def refresh(self, i: int, k: int) -> None:
        """Row ``i``'s feed changed from step ``k`` on (a replan's splice): its table from there."""
        self._groups_key = None
        if self.pre[i]:
            self._fill_row(i, k - self.k0)

    def references(self, k: int, t: float) -> tuple[np.ndarray, ...]:
        """The references of step ``k`` (time ``t``): pos, vel, acc (B, 3), yaw, yaw rate (B,)."""
        if k >= self.k0 + CHUNK:
            self._fill(k)
        j = k - self.k0
        if not self.pre.all():
            self._sample(j, k, t)
        return self.pos[j], self.vel[j], self.acc[j], self.yaw[j], self.rate[j]

    def sample_ahead(self, k: int, k_end: int, dt: float) -> None:
        """The sampled references of steps ``k .. k_end - 1`` (times ``k dt``) into the current tables."""
        if not self.pre.all():
            for kk in range(k, k_end):
                self._sample(kk - self.k0, kk, kk * dt)

    def _sample(self, j: int, k: int, t: float) -> None:
        """Row ``j`` of the tables for the references sampled per step: one sample per reference object."""
        for feed, idx in self._sampled_groups():
            ref: Reference = feed.at(k, t)
            self.pos[j, idx], self.vel[j, idx], self.acc[j, idx] = ref.pos, ref.vel, ref.acc
            self.yaw[j, idx], self.rate[j, idx] = float(ref.yaw), float(ref.yaw_rate)

    def _sampled_groups(self) -> list[tuple[_ReferenceFeed, np.ndarray | slice]]:
        """The rows sampled per step, grouped by reference object: (a feed of the group, its rows)."""
        if self._groups_key is None:
            groups: dict[int, list[int]] = {}
            for i in np.flatnonzero(~self.pre).tolist():
                groups.setdefault(id(self.feeds[i].reference), []).append(i)
            every = len(groups) == 1 and len(self.feeds) == sum(len(r) for r in groups.values())
            self._groups = [
                (self.feeds[rows[0]], slice(None) if every else np.array(rows)) for rows in groups.values()
            ]
            self._groups_key = True
        return self._groups

    def table_end(self, k: int) -> int:
        """The first step past the tables that hold step ``k`` (filled now if ``k`` starts a chunk)."""
        if k >= self.k0 + CHUNK:
            self._fill(k)
        return self.k0 + CHUNK

    def step_draws(self, k: int) -> np.ndarray:
        """The normal draws of step ``k`` (B, n_draws)."""
        if k >= self.k0 + CHUNK:
            self._fill(k)
        self.used = k - self.k0 + 1
        return self.draws[k - self.k0]


__all__ = ["CHUNK", "StepInputs"]
