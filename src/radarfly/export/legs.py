"""From a dense planned path to waypoints whose straight legs are valid.

An autopilot flies straight lines between waypoints, not the planner's spline. :func:`refine_legs` picks
waypoints among the dense path's points so that every straight leg between consecutive waypoints,
sampled at <= ``max_spacing``, passes a validity test (the world's detection, clearance, bounds and margin
checks, given as one vectorised function):

1. start from the Douglas-Peucker simplification of the path (:func:`douglas_peucker`, ``tolerance``);
2. sample every leg not yet verified at <= ``max_spacing`` (both ends included), test all samples in one
   call of ``valid``;
3. split every failing leg at its interior path point of largest distance from the leg (the
   Douglas-Peucker choice; if the interior is collinear with the leg, its middle point);
4. repeat 2-3 until no leg fails. A failing leg between two *consecutive* path points cannot be split:
   the dense path itself is invalid there, and :class:`LegRefinementError` names the place.

Everything is deterministic (no randomness, ties broken by the lowest index). A sample spacing of s
tests every point of a leg to within s / 2 of a tested point, so a validity test that keeps a margin of
at least ``max_spacing / 2`` around what must be avoided makes the whole continuous leg valid.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
from numpy.typing import ArrayLike, NDArray

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]

#: The validity test: points (M, 3) -> bool (M,), True where a point is acceptable; with ``times``
#: given to :func:`refine_legs`, points (M, 3), times (M,) -> bool (M,) (moving or appearing radars).
Validity = Callable[..., ArrayLike]


class LegRefinementError(ValueError):
    """The dense path itself fails the validity test between two consecutive points."""


def _as_path(path: ArrayLike) -> FloatArray:
    p = np.asarray(path, dtype=float)
    if p.ndim != 2 or p.shape[0] < 2 or p.shape[1] not in (2, 3):
        raise ValueError(f"a path is an (N >= 2, 3) array of points, got shape {p.shape}")
    if not np.all(np.isfinite(p)):
        raise ValueError("the path has non-finite coordinates")
    return p


def point_segment_distance(points: ArrayLike, a: ArrayLike, b: ArrayLike) -> FloatArray:
    """Euclidean distance of each of ``points`` (M, D) from the segment a-b (closed form)."""
    p = np.asarray(points, dtype=float)
    a_ = np.asarray(a, dtype=float)
    ab = np.asarray(b, dtype=float) - a_
    denom = float(ab @ ab)
    if denom == 0.0:
        return np.asarray(np.linalg.norm(p - a_, axis=-1), dtype=float)
    t = np.clip((p - a_) @ ab / denom, 0.0, 1.0)
    return np.asarray(np.linalg.norm(p - (a_ + t[..., None] * ab), axis=-1), dtype=float)


def douglas_peucker(path: ArrayLike, tolerance: float) -> IntArray:
    """Indices (sorted, first and last included) of the Douglas-Peucker simplification of ``path``.

    Every dropped point lies within ``tolerance`` of the simplified polyline's segment that spans it.
    """
    p = _as_path(path)
    if tolerance < 0.0:
        raise ValueError(f"tolerance must be >= 0, got {tolerance}")
    keep = np.zeros(len(p), dtype=bool)
    keep[0] = keep[-1] = True
    stack = [(0, len(p) - 1)]
    while stack:
        i, j = stack.pop()
        if j - i < 2:
            continue
        d = point_segment_distance(p[i + 1 : j], p[i], p[j])
        k = int(np.argmax(d))
        if d[k] > tolerance:
            k += i + 1
            keep[k] = True
            stack.append((k, j))
            stack.append((i, k))
    return np.flatnonzero(keep).astype(np.int64)


def leg_samples(a: ArrayLike, b: ArrayLike, max_spacing: float) -> FloatArray:
    """Points from a to b (both included), evenly spaced, at most ``max_spacing`` apart."""
    a_ = np.asarray(a, dtype=float)
    b_ = np.asarray(b, dtype=float)
    n = max(1, math.ceil(float(np.linalg.norm(b_ - a_)) / max_spacing))
    t = np.linspace(0.0, 1.0, n + 1)[:, None]
    out = np.asarray(a_ + t * (b_ - a_), dtype=float)
    out[-1] = b_  # the waypoint itself, not a rounding of it
    return out


def _split_index(p: FloatArray, i: int, j: int) -> int:
    d = point_segment_distance(p[i + 1 : j], p[i], p[j])
    k = int(np.argmax(d))
    if not d[k] > 1e-9:  # the interior is on the leg: split in the middle
        return (i + j) // 2
    return i + 1 + k


def refine_legs(
    path: ArrayLike,
    valid: Validity,
    max_spacing: float = 2.0,
    tolerance: float = 0.5,
    times: ArrayLike | None = None,
) -> IntArray:
    """Indices into ``path`` (N, 3) of waypoints whose straight legs all pass ``valid``.

    ``valid``: points (M, 3) -> bool (M,); ``max_spacing``: the largest distance between two tested
    points of a leg (m); ``tolerance``: the Douglas-Peucker tolerance of the starting simplification (m).
    ``times``: optional (N,) planned passing times of the path's points; then ``valid`` is called as
    ``valid(points, t)`` with each sample's time interpolated linearly along its leg between the two
    waypoints' times. The result is sorted and holds 0 and N - 1. See the module docstring.
    """
    p = _as_path(path)
    if not max_spacing > 0.0:
        raise ValueError(f"max_spacing must be > 0, got {max_spacing}")
    tp = None if times is None else np.asarray(times, dtype=float).reshape(-1)
    if tp is not None and (tp.shape != (len(p),) or not np.all(np.isfinite(tp))):
        raise ValueError(f"times must be {len(p)} finite values, one per path point")
    chosen = set(douglas_peucker(p, tolerance).tolist())
    verified: set[tuple[int, int]] = set()
    while True:
        order = sorted(chosen)
        pending = [(i, j) for i, j in zip(order[:-1], order[1:], strict=True) if (i, j) not in verified]
        if not pending:
            return np.asarray(order, dtype=np.int64)
        samples = [leg_samples(p[i], p[j], max_spacing) for i, j in pending]
        if tp is None:
            ok = np.asarray(valid(np.concatenate(samples)), dtype=bool).reshape(-1)
        else:
            t = [
                tp[i] + np.linspace(0.0, 1.0, len(s)) * (tp[j] - tp[i])
                for (i, j), s in zip(pending, samples, strict=True)
            ]
            ok = np.asarray(valid(np.concatenate(samples), np.concatenate(t)), dtype=bool).reshape(-1)
        total = sum(len(s) for s in samples)
        if ok.shape != (total,):
            raise ValueError(f"the validity test returned {ok.shape[0]} values for {total} points")
        start = 0
        for (i, j), s in zip(pending, samples, strict=True):
            leg_ok = ok[start : start + len(s)]
            start += len(s)
            if leg_ok.all():
                verified.add((i, j))
            elif j - i < 2:
                bad = s[int(np.argmin(leg_ok))]
                raise LegRefinementError(
                    f"the planned path is invalid between its points {i} and {j}, at "
                    f"{np.array2string(bad, precision=2)}: no choice of waypoints can fix it"
                )
            else:
                chosen.add(_split_index(p, i, j))
