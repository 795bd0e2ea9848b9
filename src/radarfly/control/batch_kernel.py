"""The inversion of the array forms as one compiled loop over the rows (numba), when numba is installed.

:func:`rows_thrust_and_attitude` is :func:`radarfly.control.position.thrust_and_attitude` (the
specification) row by row, the same scalar operations in its order; without numba :data:`AVAILABLE` is
False and :func:`radarfly.control.batch.thrust_and_attitude_batch` uses its numpy path.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import TypeVar

import numpy as np

try:  # pragma: no cover - which branch runs depends on the environment
    import numba

    AVAILABLE = True
except ImportError:  # pragma: no cover
    numba = None  # type: ignore[assignment]
    AVAILABLE = False

_F = TypeVar("_F", bound=Callable[..., object])


def _jit(fn: _F) -> _F:
    if numba is None:  # pragma: no cover
        return fn
    return numba.njit(cache=True)(fn)  # type: ignore[return-value]


def _rows(v: np.ndarray, yaw: np.ndarray, lim: np.ndarray, out: np.ndarray, flags: np.ndarray) -> None:
    """Every row's ``(U1, phi, theta)`` into ``out`` (B, 3) and ``(limited_h, limited_v)`` into ``flags``.

    ``v`` (B, 3), ``yaw`` (B,), ``lim`` (B, 7): mass, g, tan_tilt_max, min_lift_acc, u1_min, u1_max,
    tilt_lift.
    """
    for i in range(v.shape[0]):
        v1, v2, v3 = v[i, 0], v[i, 1], v[i, 2]
        mass, g, tan_tilt, min_lift, u1_min, u1_max, tilt_floor = (
            lim[i, 0], lim[i, 1], lim[i, 2], lim[i, 3], lim[i, 4], lim[i, 5], lim[i, 6],
        )  # fmt: skip
        lift = v3 + g
        limited_v = False
        if lift < min_lift:
            lift = min_lift
            limited_v = True
        tan_max = tan_tilt
        ratio = u1_max / (mass * lift)
        if ratio <= 1.0:
            tan_max = 0.0
            limited_v = True
        else:
            tan_max = min(tan_max, math.sqrt(ratio * ratio - 1.0))
        h = math.hypot(v1, v2)
        limited_h = False
        tilt_lift = lift if lift >= tilt_floor else tilt_floor
        if tilt_lift > lift and h > 0.0:
            limited_h = True
        hmax = tilt_lift * tan_max
        if h > hmax:
            scale = hmax / h
            v1, v2 = v1 * scale, v2 * scale
            limited_h = True
        a, b = v1 / tilt_lift, v2 / tilt_lift
        cp, sp = math.cos(yaw[i]), math.sin(yaw[i])
        theta = math.atan(a * cp + b * sp)
        phi = math.atan(math.cos(theta) * (a * sp - b * cp))
        u1 = mass * lift / (math.cos(phi) * math.cos(theta))
        u1 = min(max(u1, u1_min), u1_max)
        out[i, 0], out[i, 1], out[i, 2] = u1, phi, theta
        flags[i, 0], flags[i, 1] = limited_h, limited_v


rows_thrust_and_attitude = _jit(_rows)

__all__ = ["AVAILABLE", "rows_thrust_and_attitude"]
