"""Which (sample, radar) pairs the validity kernel must look at: radars pre-selected by blocks of samples.

:meth:`ValidityChecker.invalid <radarfly.planning.validity.ValidityChecker.invalid>` measures the distance
from every sample to every radar: with 200 radars in a 50 km world that is 13 us a sample here, although a
sample is within reach of a handful. The samples of an edge come in order along it, so
:func:`radar_pairs` cuts them into blocks of :data:`BLOCK` consecutive samples (128 m of an edge at 2 m),
keeps for each block the radars whose reach comes within :data:`SLACK` m of the block's bounding box, and
measures only those pairs.

The pairs kept are a superset of the pairs within reach (a sample in the box is at least as far from the
antenna as the box is, and the slack covers the rounding of both distances), and each pair's offsets and
distance are computed with the kernel's own operations in its own order (``x - antenna_x``, ...,
``sqrt(dx dx + dy dy + dz dz)``), so the kernel's answers are bit for bit those of the full (samples x radars)
computation; only the order of the pairs differs, which no answer depends on. Flat Earth only (the curved
Earth's slant range is left to the full computation), and only where it pays: :data:`MIN_RADARS` radars and
two blocks of samples at least, and at most :data:`DENSE_SHARE` of the (block, radar) pairs near (random
samples spread over the whole world fill every box).
"""

from __future__ import annotations

from collections.abc import Callable, Iterator

import numpy as np

#: Consecutive samples per block.
BLOCK = 64
#: Fewest radars for which the pre-selection is tried.
MIN_RADARS = 8
#: Largest share of (block, radar) pairs near enough, above which the full computation is used.
DENSE_SHARE = 0.5
#: Metres added to each reach in the block test (far above the rounding of a distance in any world).
SLACK = 1e-3


Pairs = tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]


def radar_pairs(p: np.ndarray, antennas: np.ndarray, reach: np.ndarray, bad: np.ndarray) -> Pairs | None:
    """The (sample, radar) pairs within reach, or None where the full computation is cheaper.

    Parameters
    ----------
    p
        (N, 3) samples, m.
    antennas, reach
        (R, 3) antenna positions and (R,) reach (coverage radius + margin + buffer) of the radars, m.
    bad
        (N,) samples already invalid (their pairs are dropped, as the kernel drops them).

    Returns
    -------
    tuple or None
        ``(pi, ki, dx, dy, distance)``: sample and radar index of each pair with ``|p - antenna| <= reach``
        and a sample not yet bad, the pair's horizontal offsets from the antenna and its distance; None: use
        the full computation.
    """
    n, r = len(p), len(antennas)
    if r < MIN_RADARS or n < 2 * BLOCK:
        return None
    starts = np.arange(0, n, BLOCK)
    lo = np.minimum.reduceat(p, starts, axis=0)
    hi = np.maximum.reduceat(p, starts, axis=0)
    gap = np.maximum(lo[:, None, :] - antennas[None, :, :], 0.0) + np.maximum(
        antennas[None, :, :] - hi[:, None, :], 0.0
    )
    near = np.einsum("brk,brk->br", gap, gap) <= (reach + SLACK)[None, :] ** 2
    if near.mean() > DENSE_SHARE:
        return None
    bi, ki = np.nonzero(near)
    sizes = np.minimum(starts[bi] + BLOCK, n) - starts[bi]
    first = np.cumsum(sizes) - sizes
    pi = np.repeat(starts[bi], sizes) + (np.arange(int(sizes.sum())) - np.repeat(first, sizes))
    ki = np.repeat(ki, sizes)
    # The kernel's arithmetic, pair by pair (validity.ValidityChecker._invalid_chunk).
    dx = p[pi, 0] - antennas[ki, 0]
    dy = p[pi, 1] - antennas[ki, 1]
    dz = p[pi, 2] - antennas[ki, 2]
    dist = np.sqrt(dx * dx + dy * dy + dz * dz)
    keep = (dist <= reach[ki]) & ~bad[pi]
    return pi[keep], ki[keep], dx[keep], dy[keep], dist[keep]


def radar_groups(
    p: np.ndarray,
    antennas: np.ndarray,
    reach: np.ndarray,
    flat: bool,
    full_range: Callable[[np.ndarray, np.ndarray, np.ndarray, np.ndarray], np.ndarray],
) -> Iterator[tuple[int, np.ndarray, np.ndarray, np.ndarray, np.ndarray]]:
    """For each radar ``k`` with samples within ``reach[k]``: ``(k, idx, distance, dx, dy)`` of those samples.

    ``idx`` ascending, as ``numpy.flatnonzero`` of the full (samples x radars) distances gives it (which is
    used when :func:`radar_pairs` declines, or the Earth is not flat: ``full_range(dx, dy, dz, z)`` then
    gives the distances of the (N, R) offsets).
    """
    near = radar_pairs(p, antennas, reach, np.zeros(len(p), dtype=bool)) if flat else None
    if near is None:
        x, y, z = p[:, 0], p[:, 1], p[:, 2]
        dx = x[:, None] - antennas[None, :, 0]
        dy = y[:, None] - antennas[None, :, 1]
        dz = z[:, None] - antennas[None, :, 2]
        dist = full_range(dx, dy, dz, z)
        for k in range(len(antennas)):
            idx = np.flatnonzero(dist[:, k] <= reach[k])
            if idx.size:
                yield k, idx, dist[idx, k], dx[idx, k], dy[idx, k]
        return
    pi, ki, dx, dy, dist = near
    order = np.lexsort((pi, ki))
    pi, ki, dx, dy, dist = pi[order], ki[order], dx[order], dy[order], dist[order]
    cuts = np.flatnonzero(np.diff(ki)) + 1
    for lo, hi in zip(np.r_[0, cuts], np.r_[cuts, len(ki)], strict=True):
        if hi > lo:
            yield int(ki[lo]), pi[lo:hi], dist[lo:hi], dx[lo:hi], dy[lo:hi]
