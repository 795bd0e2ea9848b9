"""One call of :meth:`~radarfly.world.flight_detection.DetectionTracker.extend` as one compiled loop (numba).

When every radar looks continuously and :class:`~radarfly.world.step_looks.StepLooks` runs compiled for
all of them (still radars on a flat Earth, Swerling-0 tables), a call's looks are its new samples alone.
:func:`extend_continuous` then appends the samples to the tracker's buffers, evaluates every (sample,
radar) pair by :func:`~radarfly.world.step_looks_kernel.ranges_pairs` and
:func:`~radarfly.world.step_looks_kernel.pd_pairs`, and takes the largest Pd of the call per radar into
the running maximum: the operations of the tracker's array path, in its order, so the values equal it to
the last bit. The array path stays the specification (and runs where this one does not apply: a
non-finite sample, scanning radars, numba absent).
"""

from __future__ import annotations

import math

import numpy as np

from radarfly.runtime.jit import AVAILABLE
from radarfly.runtime.jit import jit as _jit
from radarfly.world.step_looks_kernel import pd_pairs, ranges_pairs


def _extend_continuous(
    pos: np.ndarray, euler: np.ndarray, ground: np.ndarray, n0: int, dt: float, t_buf: np.ndarray,
    pos_buf: np.ndarray, euler_buf: np.ndarray, radar: np.ndarray, timed: bool, masking: bool,
    horizon: np.ndarray, slopes: np.ndarray, antennas: np.ndarray, aspect: np.ndarray, looks: np.ndarray,
    knots: np.ndarray, slope: np.ndarray, d: np.ndarray, counted: np.ndarray, pd: np.ndarray,
    max_pd: np.ndarray, step: np.ndarray,
) -> bool:  # fmt: skip
    """Append ``pos``, ``euler`` (m, 3) at rows ``n0..n0+m`` of the buffers; evaluate their looks in place.

    Returns False (nothing evaluated) if a sample is not finite. Else fills the slant ranges ``d``, the
    counted pairs ``counted`` and one look's Pd ``pd`` (m, K), ``step`` (K,) with each radar's largest Pd
    of the call, and raises ``max_pd`` (K,) to it. The tables are :class:`StepLooks`'s.
    """
    m = pos.shape[0]
    finite = True
    for i in range(m):
        t_buf[n0 + i] = dt * (n0 + i)
        for c in range(3):
            pos_buf[n0 + i, c] = pos[i, c]
            euler_buf[n0 + i, c] = euler[i, c]
            if not (math.isfinite(pos[i, c]) and math.isfinite(euler[i, c])):
                finite = False
    if not finite:
        return False
    ranges_pairs(pos, t_buf[n0 : n0 + m], ground, radar, timed, masking, horizon, slopes, d, counted)
    pd_pairs(pos, euler, d, counted, antennas, aspect, looks, knots, slope, pd)
    for j in range(pd.shape[1]):
        best = pd[0, j]
        for i in range(1, m):
            best = max(best, pd[i, j])
        step[j] = best
        max_pd[j] = max(max_pd[j], best)
    return True


extend_continuous = _jit(_extend_continuous, error_model="numpy")

__all__ = ["AVAILABLE", "extend_continuous"]
