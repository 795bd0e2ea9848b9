"""Several radars' horizon tables queried at once (the environment's per-step lines of sight)."""

from __future__ import annotations

import numpy as np

from radarfly.world.horizon import HorizonTable


class HorizonStack:
    """Several :class:`HorizonTable` s (one per radar) queried at once: :meth:`visible` for all of them.

    Element by element the operations of :meth:`HorizonTable.visible` (flat Earth), so each column is that
    table's answer bit for bit; one gather over the concatenated tables replaces one call per radar.
    """

    def __init__(self, tables: list[HorizonTable]) -> None:
        if any(t.lowering for t in tables):
            raise ValueError("HorizonStack needs flat-Earth tables (lowering = 0)")
        shapes = np.array([t.slope.shape for t in tables], dtype=np.intp).reshape(-1, 2)
        self.n_az, self.n_r = shapes[:, 0], shapes[:, 1]
        sizes = self.n_az * self.n_r
        self.offset = np.concatenate([[0], np.cumsum(sizes)[:-1]]).astype(np.intp)
        self.flat = np.concatenate([t.slope.ravel() for t in tables]) if tables else np.zeros(0)
        self.antenna = np.array([t.antenna for t in tables], dtype=float).reshape(-1, 3)
        self.range_step = np.array([t.range_step for t in tables], dtype=float)
        self.daz = 2.0 * np.pi / self.n_az

    def visible(self, points: np.ndarray) -> np.ndarray:
        """Above each table's masking ray (bool, (m, K) from finite points (m, 3))."""
        p = np.asarray(points, dtype=float)
        dx = p[:, 0, None] - self.antenna[None, :, 0]
        dy = p[:, 1, None] - self.antenna[None, :, 1]
        az, rng = np.arctan2(dy, dx), np.hypot(dx, dy)
        fa = np.mod(az, 2.0 * np.pi) / self.daz
        k0 = np.floor(fa).astype(np.intp)
        wa = fa - k0
        k0 %= self.n_az
        k1 = (k0 + 1) % self.n_az
        fr = np.clip(rng / self.range_step, 0.0, self.n_r - 1)
        j0 = np.minimum(fr.astype(np.intp), self.n_r - 2)
        wr = fr - j0
        flat = self.flat
        i0 = self.offset + k0 * self.n_r + j0
        i1 = self.offset + k1 * self.n_r + j0
        s0 = flat[i0] * (1.0 - wr) + flat[i0 + 1] * wr
        s1 = flat[i1] * (1.0 - wr) + flat[i1 + 1] * wr
        height = self.antenna[None, :, 2] + rng * (s0 + wa * (s1 - s0))
        return p[:, 2, None] - height > 0.0  # type: ignore[no-any-return]


__all__ = ["HorizonStack"]
