"""A growing search tree with batched nearest/near queries and cost propagation.

Nodes live in pre-allocated numpy arrays that double when full. Neighbour queries combine a
``scipy.spatial.cKDTree`` over the first ``n_indexed`` nodes, rebuilt in batches (when the unindexed tail
exceeds a quarter of the indexed part, at least 256 nodes: O(log n) rebuilds in all), with a brute-force
numpy scan of the recent unindexed nodes, so every node is found without rebuilding per insertion.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

_MIN_UNINDEXED = 256


@dataclass(frozen=True)
class Tree:
    """A snapshot of a search tree, for plots and diagnostics.

    Attributes
    ----------
    nodes
        (N, 3) node positions, m.
    parents
        (N,) index of each node's parent, -1 for a root.
    """

    nodes: np.ndarray
    parents: np.ndarray

    @classmethod
    def empty(cls) -> Tree:
        """Return a tree without nodes (for backends that build none)."""
        return cls(np.zeros((0, 3)), np.zeros(0, dtype=np.intp))

    def __len__(self) -> int:
        return len(self.nodes)

    def segments(self) -> np.ndarray:
        """(E, 2, 3) parent -> child segments, m, e.g. for ``Line3DCollection`` / ``LineCollection``."""
        child = np.flatnonzero(self.parents >= 0)
        return np.stack([self.nodes[self.parents[child]], self.nodes[child]], axis=1)


class SearchTree:
    """Mutable tree of positions with cost-to-come, parent links and children lists.

    Parameters
    ----------
    root
        (3,) root position, m.
    capacity
        Initial array size (grows by doubling).
    """

    def __init__(self, root: np.ndarray, capacity: int = 4096) -> None:
        self.pos = np.empty((capacity, 3))
        self.parent = np.full(capacity, -1, dtype=np.intp)
        self.cost = np.zeros(capacity)
        self.edge_cost = np.zeros(capacity)
        self.children: list[list[int]] = [[]]
        self.pos[0] = root
        self.n = 1
        self._kd: cKDTree | None = None
        self.n_indexed = 0

    # ---- growth ---------------------------------------------------------------------------------------

    def _reserve(self, extra: int) -> None:
        need = self.n + extra
        cap = len(self.pos)
        if need <= cap:
            return
        while cap < need:
            cap *= 2
        for name, fill in (("pos", np.nan), ("parent", -1), ("cost", 0.0), ("edge_cost", 0.0)):
            old = getattr(self, name)
            new = np.full((cap, *old.shape[1:]), fill, dtype=old.dtype)
            new[: self.n] = old[: self.n]
            setattr(self, name, new)

    def add(self, points: np.ndarray, parents: np.ndarray, edge_costs: np.ndarray) -> np.ndarray:
        """Append nodes (parents must already exist or come earlier in ``points``); returns their indices.

        ``parents`` entries may refer to nodes of this same call (a chain), by their final index.
        """
        pts = np.asarray(points, dtype=float).reshape(-1, 3)
        m = len(pts)
        self._reserve(m)
        idx = np.arange(self.n, self.n + m)
        self.pos[idx] = pts
        self.parent[idx] = parents
        self.edge_cost[idx] = edge_costs
        self.children.extend([] for _ in range(m))
        for i, p in zip(idx.tolist(), np.asarray(parents).tolist(), strict=True):
            self.cost[i] = self.cost[p] + self.edge_cost[i]
            self.children[p].append(i)
        self.n += m
        return idx

    def set_parent(self, node: int, parent: int, edge_cost: float) -> None:
        """Re-attach ``node`` under ``parent`` and lower the cost of its whole subtree accordingly."""
        old = int(self.parent[node])
        if old >= 0:
            self.children[old].remove(node)
        self.parent[node] = parent
        self.children[parent].append(node)
        self.edge_cost[node] = edge_cost
        delta = self.cost[parent] + edge_cost - self.cost[node]
        self.cost[self.subtree(node)] += delta

    def subtree(self, node: int) -> np.ndarray:
        """Return the indices of ``node`` and all its descendants."""
        out = [node]
        stack = [node]
        while stack:
            kids = self.children[stack.pop()]
            out.extend(kids)
            stack.extend(kids)
        return np.array(out, dtype=np.intp)

    def path_to(self, node: int) -> np.ndarray:
        """Node indices from the root to ``node``."""
        out = [node]
        while self.parent[out[-1]] >= 0:
            out.append(int(self.parent[out[-1]]))
        return np.array(out[::-1], dtype=np.intp)

    # ---- queries --------------------------------------------------------------------------------------

    def _index(self) -> None:
        unindexed = self.n - self.n_indexed
        if unindexed > max(_MIN_UNINDEXED, self.n_indexed // 4):
            self._kd = cKDTree(self.pos[: self.n])
            self.n_indexed = self.n

    def nearest(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Nearest node of each query (B, 3): ``(indices (B,), distances (B,) m)``."""
        self._index()
        q = np.asarray(q, dtype=float).reshape(-1, 3)
        best_d = np.full(len(q), np.inf)
        best_i = np.zeros(len(q), dtype=np.intp)
        if self._kd is not None:
            best_d, best_i = self._kd.query(q)
            best_i = np.asarray(best_i, dtype=np.intp)
        if self.n > self.n_indexed:
            tail = self.pos[self.n_indexed : self.n]
            d = np.linalg.norm(q[:, None, :] - tail[None, :, :], axis=2)
            j = np.argmin(d, axis=1)
            dj = d[np.arange(len(q)), j]
            closer = dj < best_d
            best_d = np.where(closer, dj, best_d)
            best_i = np.where(closer, j + self.n_indexed, best_i)
        return best_i, best_d

    def k_nearest(self, q: np.ndarray, k: int) -> tuple[np.ndarray, np.ndarray]:
        """Find the ``k`` nearest nodes of each query (B, 3), sorted by distance.

        Returns ``(indices (B, k'), distances (B, k'))`` with ``k' = min(k, n)``.
        """
        k = min(k, self.n)
        self._index()
        q = np.asarray(q, dtype=float).reshape(-1, 3)
        parts_i, parts_d = [], []
        if self._kd is not None:
            d, i = self._kd.query(q, k=min(k, self.n_indexed))
            parts_d.append(np.asarray(d).reshape(len(q), -1))
            parts_i.append(np.asarray(i, dtype=np.intp).reshape(len(q), -1))
        if self.n > self.n_indexed:
            tail = self.pos[self.n_indexed : self.n]
            parts_d.append(np.linalg.norm(q[:, None, :] - tail[None, :, :], axis=2))
            parts_i.append(np.broadcast_to(np.arange(self.n_indexed, self.n), parts_d[-1].shape))
        d = np.hstack(parts_d)
        i = np.hstack(parts_i)
        order = np.argsort(d, axis=1, kind="stable")[:, :k]
        return np.take_along_axis(i, order, axis=1), np.take_along_axis(d, order, axis=1)

    def near(self, q: np.ndarray, radius: float) -> list[np.ndarray]:
        """Nodes within ``radius`` (m) of each query (B, 3), as one index array per query."""
        self._index()
        q = np.asarray(q, dtype=float).reshape(-1, 3)
        found: list[list[int]] = [[] for _ in range(len(q))]
        if self._kd is not None:
            found = [list(f) for f in self._kd.query_ball_point(q, radius)]
        if self.n > self.n_indexed:
            tail = self.pos[self.n_indexed : self.n]
            d = np.linalg.norm(q[:, None, :] - tail[None, :, :], axis=2)
            rows, cols = np.nonzero(d <= radius)
            for r, c in zip(rows.tolist(), (cols + self.n_indexed).tolist(), strict=True):
                found[r].append(c)
        return [np.array(f, dtype=np.intp) for f in found]

    def snapshot(self) -> Tree:
        """Return an immutable :class:`Tree` copy of the current nodes."""
        return Tree(self.pos[: self.n].copy(), self.parent[: self.n].copy())


def merge_trees(
    a: SearchTree, b: SearchTree, node_a: int, node_b: int, edge_cost: float
) -> tuple[SearchTree, int]:
    """Join ``b`` into ``a`` by the edge ``node_a -- node_b``.

    Returns the tree rooted at ``a``'s root and the index of ``b``'s root in it.

    ``b`` is re-rooted at ``node_b`` (the parent links on its path to its old root are reversed, each
    edge keeping its cost, as costs are symmetric), then appended under ``node_a``.
    """
    nb = b.n
    parent = b.parent[:nb].copy()
    ecost = b.edge_cost[:nb].copy()
    chain = b.path_to(node_b)[::-1]  # node_b, ..., b's root
    for child, up in zip(chain[:-1].tolist(), chain[1:].tolist(), strict=True):
        parent[up] = child
        ecost[up] = b.edge_cost[child]
    parent[node_b] = -1
    ecost[node_b] = edge_cost
    # Append in an order where every parent precedes its children: breadth-first from node_b.
    kids: list[list[int]] = [[] for _ in range(nb)]
    for i in range(nb):
        if parent[i] >= 0:
            kids[parent[i]].append(i)
    order = [node_b]
    for i in order:
        order.extend(kids[i])
    new_index = np.empty(nb, dtype=np.intp)
    new_index[order] = np.arange(a.n, a.n + nb)
    parents_new = np.where(parent[order] >= 0, new_index[np.maximum(parent[order], 0)], node_a)
    a.add(b.pos[order], parents_new, ecost[order])
    return a, int(new_index[0])
