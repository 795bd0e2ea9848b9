"""Many filter surfaces evaluated at many points in one array pass: the batched filter's terrain and shadows.

:class:`~radarfly.control.cbf.barriers.GridSurface` evaluates one surface at one point in plain floats (the
single filter's hot path). A batch of vehicles needs many points, each on its own vehicle's surface (its
terrain model, the shadow of one of its radars). :class:`SurfaceBank` holds every distinct surface once --
surfaces equal in content (the same world built for several flights) are stored once -- with their nodes and
block maxima in two flat arrays, and evaluates ``(surface index, point)`` pairs with the same arithmetic, in
the same order, as :meth:`GridSurface.evaluate` and :meth:`GridSurface.upper_bound` (tested equal).
"""

from __future__ import annotations

import hashlib

import numpy as np

from radarfly.control.cbf.barriers import BLOCK, FlatSurface, GridSurface


class SurfaceBank:
    """Distinct :class:`GridSurface` and :class:`FlatSurface` objects, evaluated together.

    :meth:`add` returns a surface's index; :meth:`evaluate` and :meth:`upper_bound` take an index array and
    point arrays of one shape.
    """

    def __init__(self) -> None:
        self._by_id: dict[int, int] = {}
        self._by_key: dict[tuple[object, ...], int] = {}
        self._keep: list[GridSurface | FlatSurface] = []  # holds the objects whose ids are keys
        self._nodes: list[np.ndarray] = []
        self._blocks: list[np.ndarray] = []
        self._meta: list[tuple[float, ...]] = []
        self._node_at = 0
        self._block_at = 0
        self._frozen = False

    def add(self, surface: GridSurface | FlatSurface) -> int:
        """Index of ``surface`` in the bank (added unless it, or a surface equal in content, is there)."""
        known = self._by_id.get(id(surface))
        if known is not None:
            return known
        key = _content_key(surface)
        index = self._by_key.get(key)
        if index is None:
            index = self._append(surface)
            self._by_key[key] = index
        self._by_id[id(surface)] = index
        self._keep.append(surface)
        return index

    def _append(self, surface: GridSurface | FlatSurface) -> int:
        if self._frozen:
            raise RuntimeError("surfaces are added before the first evaluation")
        nan = float("nan")
        if isinstance(surface, FlatSurface):
            # flat: value = elevation, no slopes, no curvature; never outside
            self._meta.append(
                (1.0, surface.elevation, 0.0, 0.0, 1.0, 2.0, 2.0, surface.error, nan)
                + (nan,) * 3
                + (0.0, 0.0, 1.0)
            )
            return len(self._meta) - 1
        ny, nx = surface.shape
        blocks = np.asarray(surface._block_max, dtype=float)
        outside = nan if surface.outside is None else float(surface.outside)
        hole = (nan, nan, nan) if surface.hole is None else tuple(float(c) for c in surface.hole)
        self._meta.append(
            (
                0.0,
                nan,
                surface.origin[0],
                surface.origin[1],
                surface.cell,
                float(nx),
                float(ny),
                surface.error,
                outside,
                *hole,
                float(self._node_at),
                float(self._block_at),
                float(blocks.shape[1]),
            )
        )
        self._nodes.append(surface._nodes)
        self._blocks.append(blocks.ravel())
        self._node_at += surface._nodes.size
        self._block_at += blocks.size
        return len(self._meta) - 1

    def _freeze(self) -> None:
        if self._frozen:
            return
        self._frozen = True
        meta = np.array(self._meta, dtype=float).reshape(-1, 15)
        #: per surface: (flat, elevation, ox, oy, cell, nx, ny, error, outside, hx, hy, hr, 1/cell, nx - 1,
        #: ny - 1, has outside, has hole), one gather per call
        self._table = np.column_stack(
            [meta[:, :12], 1.0 / meta[:, 4], meta[:, 5] - 1.0, meta[:, 6] - 1.0, ~np.isnan(meta[:, 8]),
             ~np.isnan(meta[:, 11])]
        )  # fmt: skip
        self.error = meta[:, 7].copy()
        self._flat_mask = meta[:, 0] != 0.0
        self._ints = np.column_stack([meta[:, 12], meta[:, 13], meta[:, 14], meta[:, 5], meta[:, 6]]).astype(
            np.int64
        )  # node offset, block offset, block columns, nx, ny
        nodes = np.concatenate([*self._nodes, np.zeros(12)])  # the tail: what flat surfaces index
        # row k of this view is nodes[k : k + 6]: a node and its right-hand neighbour (no copy)
        self._pairs = np.lib.stride_tricks.as_strided(
            nodes, shape=(nodes.size - 5, 6), strides=(nodes.itemsize, nodes.itemsize), writeable=False
        )
        self._nodes_flat = nodes
        self._all_blocks = np.concatenate(self._blocks) if self._blocks else np.zeros(1)

    def kernel_data(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(per-surface table, per-surface integers, nodes, block maxima): the compiled kernel's view."""
        self._freeze()
        return self._table, self._ints, self._nodes_flat, self._all_blocks

    def errors(self, index: np.ndarray) -> np.ndarray:
        """Each surface's ``error`` (m)."""
        self._freeze()
        return self.error[index]

    def flat(self, index: np.ndarray) -> np.ndarray:
        """Whether each surface is a :class:`FlatSurface`."""
        self._freeze()
        return self._flat_mask[index]

    def _cells(
        self, m: np.ndarray, n: np.ndarray, x: np.ndarray, y: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Raw grid coordinates (u, w), clamped ones, and the cell (j, i) of each point."""
        raw_u = (x - m[..., 2]) / m[..., 4]
        raw_w = (y - m[..., 3]) / m[..., 4]
        u = np.minimum(np.maximum(raw_u, 0.0), m[..., 13])
        w = np.minimum(np.maximum(raw_w, 0.0), m[..., 14])
        j = np.minimum(u.astype(np.int64), n[..., 3] - 2)
        i = np.minimum(w.astype(np.int64), n[..., 4] - 2)
        return raw_u, raw_w, u, w, j, i

    def upper_bound(self, s: np.ndarray, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """:meth:`GridSurface.upper_bound` of surfaces ``s`` (grid surfaces only) at the points (x, y), m."""
        self._freeze()
        m, n = self._table[s], self._ints[s]
        _ru, _rw, _u, _w, j, i = self._cells(m, n, x, y)
        bound = self._all_blocks[n[..., 1] + (i // BLOCK) * n[..., 2] + j // BLOCK]
        return np.where(m[..., 15] != 0.0, np.maximum(bound, m[..., 8]), bound)

    def evaluate(
        self, s: np.ndarray, x: np.ndarray, y: np.ndarray, vx: np.ndarray, vy: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """:meth:`GridSurface.evaluate` (or :meth:`FlatSurface.evaluate`) of surfaces ``s`` at the points.

        Returns value (m), slopes df/dx, df/dy (m/m) and ``v_xy^T Hess(f) v_xy`` (m/s^2), arrays like ``x``.
        """
        self._freeze()
        m, n = self._table[s], self._ints[s]
        raw_u, raw_w, u, w, j, i = self._cells(m, n, x, y)
        fu, fv = u - j, w - i
        k = n[..., 0] + 3 * (i * n[..., 3] + j)
        near = self._pairs[np.stack([k, k + 3 * n[..., 3]])]  # (2, ..., 6): rows i and i + 1 of the cell
        h00, gx00, gy00, h01, gx01, gy01 = np.moveaxis(near[0], -1, 0)
        h10, gx10, gy10, h11, gx11, gy11 = np.moveaxis(near[1], -1, 0)
        value = h00 + fu * (h01 - h00) + fv * (h10 - h00 + fu * (h00 - h01 - h10 + h11))
        cx, cy = gx00 - gx01 - gx10 + gx11, gy00 - gy01 - gy10 + gy11
        gx = gx00 + fu * (gx01 - gx00) + fv * (gx10 - gx00 + fu * cx)
        gy = gy00 + fu * (gy01 - gy00) + fv * (gy10 - gy00 + fu * cy)
        inv = m[..., 12]
        jxx, jxy = (gx01 - gx00 + fv * cx) * inv, (gx10 - gx00 + fu * cx) * inv
        jyx, jyy = (gy01 - gy00 + fv * cy) * inv, (gy10 - gy00 + fu * cy) * inv
        curvature = vx * (jxx * vx + jxy * vy) + vy * (jyx * vx + jyy * vy)
        flat = m[..., 0] != 0.0
        has_out = m[..., 15] != 0.0
        gone = flat
        if has_out.any():  # outside the grid, or in its hole: the outside value with zero slopes
            off = ~((raw_u >= 0.0) & (raw_u <= m[..., 13]) & (raw_w >= 0.0) & (raw_w <= m[..., 14]))
            dx, dy, hr = x - m[..., 9], y - m[..., 10], m[..., 11]
            in_hole = (m[..., 16] != 0.0) & (dx * dx + dy * dy < hr * hr)
            out = has_out & (off | in_hole)
            value = np.where(out, m[..., 8], value)
            gone = gone | out
        if flat.any():
            value = np.where(flat, m[..., 1], value)
        if gone.any():
            gx, gy = np.where(gone, 0.0, gx), np.where(gone, 0.0, gy)
            curvature = np.where(gone, 0.0, curvature)
        return value, gx, gy, curvature


def _content_key(surface: GridSurface | FlatSurface) -> tuple[object, ...]:
    """What makes two surfaces evaluate alike: their numbers, the nodes by a digest."""
    if isinstance(surface, FlatSurface):
        return ("flat", surface.elevation, surface.error)
    digest = hashlib.blake2b(np.ascontiguousarray(surface._nodes).tobytes(), digest_size=16).hexdigest()
    return (
        "grid",
        surface.shape,
        surface.cell,
        surface.origin,
        surface.error,
        surface.outside,
        surface.hole,
        digest,
    )


__all__ = ["SurfaceBank"]
