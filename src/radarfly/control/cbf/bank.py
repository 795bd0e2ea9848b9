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
        (
            self._flat,
            self._elev,
            self._ox,
            self._oy,
            self._cell,
            self._nx,
            self._ny,
            self.error,
            self._out,
            self._hx,
            self._hy,
            self._hr,
            self._noff,
            self._boff,
            self._bcols,
        ) = (meta[:, k] for k in range(15))
        self._has_out = ~np.isnan(self._out)
        self._has_hole = ~np.isnan(self._hr)
        self._flat_mask = self._flat != 0.0
        self._inv = 1.0 / self._cell
        self._inode = self._noff.astype(np.int64)
        self._iblock = self._boff.astype(np.int64)
        self._inx = self._nx.astype(np.int64)
        self._ibcols = self._bcols.astype(np.int64)
        self._all_nodes = np.concatenate(self._nodes) if self._nodes else np.zeros(6)
        self._all_blocks = np.concatenate(self._blocks) if self._blocks else np.zeros(1)

    def errors(self, index: np.ndarray) -> np.ndarray:
        """Each surface's ``error`` (m)."""
        self._freeze()
        return self.error[index]

    def _cells(
        self, s: np.ndarray, x: np.ndarray, y: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Grid coordinates (u, w) of the points, clamped, and the cell (j, i) of each."""
        nx, ny = self._nx[s], self._ny[s]
        u = (x - self._ox[s]) / self._cell[s]
        w = (y - self._oy[s]) / self._cell[s]
        u = np.minimum(np.maximum(u, 0.0), nx - 1.0)
        w = np.minimum(np.maximum(w, 0.0), ny - 1.0)
        u = np.where(np.isfinite(u), u, 0.0)
        w = np.where(np.isfinite(w), w, 0.0)
        j = np.minimum(u.astype(np.int64), self._inx[s] - 2)
        i = np.minimum(w.astype(np.int64), ny.astype(np.int64) - 2)
        return u, w, j, i

    def upper_bound(self, s: np.ndarray, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """:meth:`GridSurface.upper_bound` of surfaces ``s`` (grid surfaces only) at the points (x, y), m."""
        self._freeze()
        _u, _w, j, i = self._cells(s, x, y)
        at = self._iblock[s] + (i // BLOCK) * self._ibcols[s] + j // BLOCK
        bound = self._all_blocks[at]
        return np.where(
            self._has_out[s], np.maximum(bound, np.where(self._has_out[s], self._out[s], 0.0)), bound
        )

    def evaluate(
        self, s: np.ndarray, x: np.ndarray, y: np.ndarray, vx: np.ndarray, vy: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """:meth:`GridSurface.evaluate` (or :meth:`FlatSurface.evaluate`) of surfaces ``s`` at the points.

        Returns value (m), slopes df/dx, df/dy (m/m) and ``v_xy^T Hess(f) v_xy`` (m/s^2), arrays like ``x``.
        """
        self._freeze()
        flat = self._flat_mask[s]
        u, w, j, i = self._cells(s, x, y)
        fu, fv = u - j, w - i
        k = self._inode[s] + 3 * (i * self._inx[s] + j)
        nodes = self._all_nodes
        k2 = k + 3 * self._inx[s]
        k = np.where(flat, 0, k)
        k2 = np.where(flat, 0, k2)
        h00, gx00, gy00, h01, gx01, gy01 = (nodes[k + m] for m in range(6))
        h10, gx10, gy10, h11, gx11, gy11 = (nodes[k2 + m] for m in range(6))
        value = h00 + fu * (h01 - h00) + fv * (h10 - h00 + fu * (h00 - h01 - h10 + h11))
        cx, cy = gx00 - gx01 - gx10 + gx11, gy00 - gy01 - gy10 + gy11
        gx = gx00 + fu * (gx01 - gx00) + fv * (gx10 - gx00 + fu * cx)
        gy = gy00 + fu * (gy01 - gy00) + fv * (gy10 - gy00 + fu * cy)
        inv = self._inv[s]
        jxx, jxy = (gx01 - gx00 + fv * cx) * inv, (gx10 - gx00 + fu * cx) * inv
        jyx, jyy = (gy01 - gy00 + fv * cy) * inv, (gy10 - gy00 + fu * cy) * inv
        curvature = vx * (jxx * vx + jxy * vy) + vy * (jyx * vx + jyy * vy)
        # outside the grid, or in its hole: the surface's outside value with zero slopes
        raw_u = (x - self._ox[s]) / self._cell[s]
        raw_w = (y - self._oy[s]) / self._cell[s]
        off = ~((raw_u >= 0.0) & (raw_u <= self._nx[s] - 1.0) & (raw_w >= 0.0) & (raw_w <= self._ny[s] - 1.0))
        dx, dy, hr = x - self._hx[s], y - self._hy[s], self._hr[s]
        in_hole = self._has_hole[s] & (dx * dx + dy * dy < hr * hr)
        out = self._has_out[s] & (off | in_hole) & ~flat
        zero = np.zeros_like(value)
        value = np.where(out, self._out[s], np.where(flat, self._elev[s], value))
        gone = out | flat
        return value, np.where(gone, zero, gx), np.where(gone, zero, gy), np.where(gone, zero, curvature)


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
