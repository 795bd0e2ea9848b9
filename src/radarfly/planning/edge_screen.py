"""Edge validity for the polish at theatre scale: coarse-to-fine screening, early exit, a deadline.

The polish asks about long edges that are mostly invalid: the shortcut's jumps ``i -> i + 2^m`` and
``i -> K-1`` along a 50 km path of 1,000 nodes add up to ~80,000 km of edges, 40 million samples at 2 m, of
which a few per cent are valid (radars and hills stand in the way). Checking them all at the edge resolution
took 200 s of a 60 s budget in one uninterruptible call. :func:`edges_valid` gives the same answers as
:meth:`ValidityChecker.edges_valid` for a fraction of the work:

1. **Screens.** Each edge is first sampled at every :data:`SCREEN_STRIDES` ``[0]``-th of its own samples
   (512 m at 2 m), then the edges still alive at every ``[1]``-th (32 m). The screen's points are *exactly*
   some of the edge's own samples (the arithmetic of :func:`~radarfly.planning.validity.sample_segments`,
   tested bit for bit), so an invalid screen point proves the edge invalid. Only edges of at least
   :data:`SCREEN_MIN_SAMPLES` samples are screened.
2. **Full check** of the survivors at the edge resolution (the checker's own ``edges_valid``), so a valid
   answer is the exact one.
3. **Deadline.** The edges are taken in their order in groups (:data:`GROUP_PIECES` pieces), each stage
   works in pieces of at most :data:`PIECE_PAIRS` (sample x radar) pairs and the clock is read between
   pieces. An edge not
   decided when ``deadline`` passes is reported invalid: the polish then keeps the edges it already has,
   which are valid, so its result stays valid and only less polished.

Without a deadline (or before it) the answers are identical to the checker's, edge for edge, so plans that
finish within their budget are unchanged bit for bit.
"""

from __future__ import annotations

import time

import numpy as np

from radarfly.planning.validity import ValidityChecker

#: Screening strides, in edge samples, coarsest first (512 m and 32 m at the default 2 m resolution).
SCREEN_STRIDES = (256, 16)
#: Samples of the shortest edge screened (1 km at 2 m): a shorter one is checked at once (a screen is one
#: more checker call, whose fixed cost, ~1 ms on a DEM, outweighs what it saves on short edges).
SCREEN_MIN_SAMPLES = 2 * SCREEN_STRIDES[0]
#: (sample x radar) pairs per call of the checker between two reads of the clock: the checker computes
#: every radar's distance to every sample, ~65 ns a pair here (5,000 samples with 200 radars: 0.07 s).
PIECE_PAIRS = 1_000_000
#: Fewest samples per call (the calls' own overhead).
PIECE_MIN_SAMPLES = 1_000
#: Checker calls' worth of edge samples in a group, decided through every stage before the next group.
GROUP_PIECES = 2


def _passed(deadline: float | None) -> bool:
    return deadline is not None and time.perf_counter() >= deadline


def _counts(a: np.ndarray, b: np.ndarray, resolution: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``sample_segments``'s length, safe length and last sample index of each edge (same arithmetic)."""
    d = b - a
    length = np.sqrt(np.einsum("ij,ij->i", d, d))
    counts = np.maximum(np.ceil(length / resolution - 1e-9).astype(np.intp), 1)
    safe = np.where(length > 0.0, length, 1.0)
    return counts, safe, d


def screen_points(
    a: np.ndarray, b: np.ndarray, resolution: float, stride: int
) -> tuple[np.ndarray, np.ndarray]:
    """Samples ``stride, 2 stride, ...`` and the end point of each edge ``a[i] -> b[i]``; (P, 3), owners (P,).

    Each point is bit for bit the sample of the same index that
    :func:`~radarfly.planning.validity.sample_segments` lays on the edge at ``resolution``.
    """
    counts, safe, d = _counts(a, b, resolution)
    per = (counts - 1) // stride + 1  # the multiples of stride below counts, and counts itself
    owner = np.repeat(np.arange(len(a)), per)
    offsets = np.cumsum(per) - per
    k = np.arange(int(per.sum())) - np.repeat(offsets, per) + 1
    step = np.minimum(k * stride, counts[owner])
    t = np.minimum(step * (resolution / safe)[owner], 1.0)
    t[step == counts[owner]] = 1.0
    return a[owner] + t[:, None] * d[owner], owner


def piece_samples(checker: ValidityChecker) -> int:
    """Samples per checker call: :data:`PIECE_PAIRS` over the radars, at least :data:`PIECE_MIN_SAMPLES`."""
    return max(PIECE_MIN_SAMPLES, PIECE_PAIRS // max(1, len(checker.radars)))


def _pieces(samples: np.ndarray, size: int) -> list[np.ndarray]:
    """Split indices ``0..M-1`` into consecutive runs of at most ``size`` samples (at least one index)."""
    ends = np.cumsum(samples)
    out, start = [], 0
    while start < len(samples):
        base = ends[start - 1] if start else 0
        stop = int(np.searchsorted(ends, base + size, side="right"))
        stop = max(stop, start + 1)
        out.append(np.arange(start, stop))
        start = stop
    return out


def edges_valid(
    checker: ValidityChecker,
    a: np.ndarray,
    b: np.ndarray,
    *,
    deadline: float | None = None,
    check_start: bool = False,
) -> np.ndarray:
    """Whether each edge ``a[i] -> b[i]`` is valid, (M,) bool; False where ``deadline`` came first.

    The checker's own answer for every edge decided before ``deadline`` (a ``time.perf_counter()`` value).
    Screened coarse to fine (module docstring); the start points are assumed valid unless ``check_start``.
    The edges are decided in their order, in groups of :data:`GROUP_PIECES` checker calls that go through
    every stage before the next group starts, so a caller that lists the edges it wants most first gets
    them.
    """
    a = np.asarray(a, dtype=float).reshape(-1, 3)
    b = np.asarray(b, dtype=float).reshape(-1, 3)
    out = np.zeros(len(a), dtype=bool)
    if len(a) == 0:
        return out
    counts = _counts(a, b, checker.resolution)[0]
    piece = piece_samples(checker)
    if counts.max() < SCREEN_MIN_SAMPLES and counts.sum() + len(a) <= piece:  # one call, as the checker
        return out if _passed(deadline) else checker.edges_valid(a, b, check_start=check_start)
    for group in _pieces(counts + 1, GROUP_PIECES * piece):
        ok = _decide(checker, a[group], b[group], counts[group], deadline, check_start, piece)
        if ok is None:
            break
        out[group] = ok
    return out


def _decide(
    checker: ValidityChecker,
    a: np.ndarray,
    b: np.ndarray,
    counts: np.ndarray,
    deadline: float | None,
    check_start: bool,
    size: int,
) -> np.ndarray | None:
    """The screens and the full check of one group of edges; None when ``deadline`` passes first."""
    res = checker.resolution
    alive = np.ones(len(a), dtype=bool)
    for stride in SCREEN_STRIDES:
        rows = np.flatnonzero(alive & (counts >= SCREEN_MIN_SAMPLES))
        for piece in _pieces((counts[rows] - 1) // stride + 1, size):
            if _passed(deadline):
                return None
            sel = rows[piece]
            pts, owner = screen_points(a[sel], b[sel], res, stride)
            alive[sel[np.unique(owner[checker.invalid(pts)])]] = False
    rows = np.flatnonzero(alive)
    for piece in _pieces(counts[rows] + 1, size):
        if _passed(deadline):
            return None
        sel = rows[piece]
        alive[sel] = checker.edges_valid(a[sel], b[sel], check_start=check_start)
    return alive
