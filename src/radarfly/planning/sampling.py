"""Samplers of the RRT*: the free volume above the terrain, and the informed prolate hyperspheroid."""

from __future__ import annotations

import numpy as np

from radarfly.planning.validity import ValidityChecker


class Sampler:
    """Draws candidate states for the tree (cheap pre-filters only: bounds, terrain floor, ceiling).

    Parameters
    ----------
    checker
        Supplies bounds, terrain and clearance.
    start, goal
        (3,) the foci of the informed set, m.
    rng
        The planner's generator (all randomness of a plan comes from it).
    """

    def __init__(
        self, checker: ValidityChecker, start: np.ndarray, goal: np.ndarray, rng: np.random.Generator
    ):
        self.checker = checker
        self.rng = rng
        self.start = np.asarray(start, dtype=float)
        self.goal = np.asarray(goal, dtype=float)
        self.c_min = float(np.linalg.norm(self.goal - self.start))
        self.centre = 0.5 * (self.start + self.goal)
        self.rotation = _frame_with_first_axis(self.goal - self.start)

    def uniform(self, n: int) -> np.ndarray:
        """``n`` points, x and y uniform in the bounds, z uniform between terrain + clearance and the ceiling.

        The density is positive everywhere in the free space (what RRT*'s optimality needs) and no draw is
        wasted under the ground.
        """
        b = self.checker.inner_bounds
        out = np.empty((0, 3))
        while len(out) < n:
            xy = self.rng.uniform(b[:2, 0], b[:2, 1], size=(2 * n, 2))
            floor = self.checker.terrain.height(xy[:, 0], xy[:, 1]) + self.checker.clearance
            floor = np.maximum(floor, b[2, 0])
            keep = floor < b[2, 1]
            u = self.rng.uniform(size=int(keep.sum()))
            z = floor[keep] + u * (b[2, 1] - floor[keep])
            out = np.vstack([out, np.column_stack([xy[keep], z])])
        return out[:n]

    def informed(self, n: int, c_best: float) -> np.ndarray:
        """Draw ``n`` points uniform in the informed set ``{x : |x - start| + |x - goal| <= c_best}``.

        Within the bounds and above the terrain floor (Gammell et al., Informed RRT*, 2014); falls back
        to :meth:`uniform` when the set is unbounded or hardly meets the flight volume.
        """
        if not np.isfinite(c_best) or c_best <= self.c_min:
            return self.uniform(n)
        radii = np.array([c_best / 2.0, *([np.sqrt(max(c_best**2 - self.c_min**2, 0.0)) / 2.0] * 2)])
        out = np.empty((0, 3))
        for _ in range(20):
            ball = self._unit_ball(4 * n)
            pts = self.centre + (ball * radii) @ self.rotation.T
            pts = pts[self._cheap_ok(pts)]
            out = np.vstack([out, pts])
            if len(out) >= n:
                return out[:n]
        return np.vstack([out, self.uniform(n - len(out))])

    def _unit_ball(self, n: int) -> np.ndarray:
        g = self.rng.standard_normal((n, 3))
        g /= np.linalg.norm(g, axis=1, keepdims=True)
        return g * self.rng.uniform(size=(n, 1)) ** (1.0 / 3.0)

    def _cheap_ok(self, pts: np.ndarray) -> np.ndarray:
        b = self.checker.inner_bounds
        inside = np.all((pts >= b[:, 0]) & (pts <= b[:, 1]), axis=1)
        floor = self.checker.terrain.height(pts[:, 0], pts[:, 1]) + self.checker.clearance
        return inside & (pts[:, 2] >= floor)


def _frame_with_first_axis(direction: np.ndarray) -> np.ndarray:
    """Return a rotation matrix (3, 3) whose first column is ``direction`` normalised."""
    d = np.asarray(direction, dtype=float)
    norm = np.linalg.norm(d)
    if norm == 0.0:
        return np.eye(3)
    e1 = d / norm
    helper = np.eye(3)[np.argmin(np.abs(e1))]
    e2 = np.cross(e1, helper)
    e2 /= np.linalg.norm(e2)
    e3 = np.cross(e1, e2)
    return np.column_stack([e1, e2, e3])
