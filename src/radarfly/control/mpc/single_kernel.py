"""The single attitude MPC's unconstrained step as one compiled call (numba), when numba is installed.

:meth:`radarfly.control.mpc.AttitudeMPC.step` with the cascade's ramp reference is the specification:
:meth:`~radarfly.control.mpc.fast.FastQP._assemble_at` (model, ZOH, condensed QP (20)) and
:meth:`AttitudeMPC._unconstrained` (``-H^-1 f`` and the feasibility check). :class:`SingleStep` runs the
lockstep's compiled rows (:func:`radarfly.control.mpc.batch_kernel.row_inputs` and
:func:`~radarfly.control.mpc.batch_kernel.condense_rows`, tested equal to the array form to 1e-12) on
one row, behind a single compiled entry with few arguments (a numba call unboxes each array argument:
the constants are packed into one float and one integer array). Where the optimum violates a
constraint, or the model needs expm, nothing is applied and the controller takes its readable path
(DAQP). Flights equal the readable path's to 1e-9 (tested).
"""

from __future__ import annotations

import math

import numpy as np

from radarfly.control.mpc import batch_kernel
from radarfly.control.mpc.discretise import ORDER_LIMITS, SERIES_NORM_LIMIT
from radarfly.control.mpc.fast import FastQP
from radarfly.runtime.jit import AVAILABLE
from radarfly.runtime.jit import jit as _jit

#: Layout of the scalar head of the float constants of :func:`_step` (the arrays follow, at ``ic``'s offsets).
SCALAR_FIELDS = (
    *(f"inertia_c{i}" for i in range(5)), *(f"inv_inertia{i}" for i in range(3)),
    *(f"inertia{i}" for i in range(3)), *(f"motor_set{i}" for i in range(6)),
    "dt", "norm_limit", "alpha", "motors", "exact", "trim", "lag", "zoh", "horizon", "n_w", "n_check",
)  # fmt: skip
_N_SCALARS = len(SCALAR_FIELDS)
#: Length of the header of the integer constants: the offsets and shapes of the packed arrays.
_HEADER = 24


def _step(euler: np.ndarray, omega: np.ndarray, fc: np.ndarray, ic: np.ndarray, roll: float, pitch: float,
          yaw: float, rate: float, bo: float, thrust: float, u0: float, u1: float, u2: float, a0: float,
          a1: float, a2: float) -> tuple[bool, bool, float, float, float, float, float, float]:  # fmt: skip
    """One row through ``row_inputs`` and ``condense_rows``: (feasible, expm needed, u_prev, acting) after.

    ``fc`` the float constants (:data:`SCALAR_FIELDS`, then the arrays), ``ic`` the integer ones (a
    header of :data:`_HEADER` offsets and shapes, then the index arrays); see :class:`SingleStep`.
    """
    n, n_aug, lag = int(fc[25]), ic[7], fc[23] != 0.0
    times = fc[ic[0] : ic[0] + n]
    limits = fc[ic[1] : ic[1] + ic[2]]
    series = fc[ic[3] : ic[3] + ic[4] * ic[5] * ic[6]].reshape((ic[4], ic[5], ic[6]))
    template = fc[ic[8] : ic[8] + n_aug * n_aug].reshape((n_aug, n_aug))
    w_val = fc[ic[9] : ic[9] + ic[10]].reshape((1, ic[10]))
    btb = fc[ic[11] : ic[11] + 9 * n * n].reshape((1, 3 * n, 3 * n))
    c_val = fc[ic[12] : ic[12] + ic[13]].reshape((1, ic[13]))
    a_index = ic[ic[14] : ic[14] + ic[15]]
    gather = ic[ic[16] : ic[16] + ic[17] * ic[18]].reshape((ic[17], ic[18]))
    ref_index = ic[ic[19] : ic[19] + ic[20]]
    w_pat = ic[ic[21] : ic[21] + 2 * ic[10]].reshape((ic[10], 2))
    c_pat = ic[ic[22] : ic[22] + 2 * ic[13]].reshape((ic[13], 2))
    e_in = np.empty((1, 3))
    o_in = np.empty((1, 3))
    for e in range(3):
        e_in[0, e], o_in[0, e] = euler[e], omega[e]
    ref = np.empty((1, 4))
    ref[0, 0], ref[0, 1], ref[0, 2], ref[0, 3] = roll, pitch, yaw, rate
    u_prev = np.empty((1, 3))
    acting = np.empty((1, 3))
    u_prev[0, 0], u_prev[0, 1], u_prev[0, 2] = u0, u1, u2
    acting[0, 0], acting[0, 1], acting[0, 2] = a0, a1, a2
    consts = fc[0:11].copy().reshape((1, 11))
    motor_set = fc[11:17].copy().reshape((1, 6))
    m, b_r = np.empty((1, 9)), np.empty((1, 9))
    x0, target, tail = np.empty((1, n_aug)), np.empty((1, n_aug)), np.empty((1, 6))
    y_ref = np.empty((1, 3 * n))
    batch_kernel.row_inputs(e_in, o_in, ref, np.full(1, bo), acting, u_prev, np.full(1, thrust), motor_set,
                            fc[20] != 0.0, consts, times, fc[21] != 0.0, fc[22] != 0.0, lag, m, b_r, x0,
                            y_ref, target, tail)  # fmt: skip
    sol, worst = np.empty((1, 3 * n)), np.empty(1)
    big, free = np.zeros(1, dtype=np.bool_), np.zeros(1, dtype=np.bool_)
    batch_kernel.condense_rows(m, b_r, x0, y_ref, target, tail, fc[17], fc[24] != 0.0, fc[18], limits, series,
                               template, a_index, n, gather, ref_index, w_pat, w_val, int(fc[26]), btb,
                               c_pat, c_val, int(fc[27]), sol, worst, big, u_prev, acting, np.full(1, fc[19]),
                               lag, free)  # fmt: skip
    return free[0], big[0], u_prev[0, 0], u_prev[0, 1], u_prev[0, 2], acting[0, 0], acting[0, 1], acting[0, 2]


_step = _jit(_step)


def _pattern(mat: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The nonzero pattern (k, 2) of ``mat`` (row-major) and its values (1, k), as the lockstep's rows."""
    pat = np.argwhere(mat != 0.0).astype(np.int64)
    return pat, np.ascontiguousarray(mat[pat[:, 0], pat[:, 1]][None, :])


class SingleStep:
    """The compiled unconstrained step of one :class:`~radarfly.control.mpc.fast.FastQP` (its constants).

    :meth:`__call__` takes the measured attitude and rates, the ramp reference, the thrust and the rotor
    sum; where the unconstrained optimum meets every constraint it applies the first move to the
    controller's ``u_prev`` (and ``acting``) and returns True; otherwise it changes nothing and returns
    False (:attr:`constrained` tells whether a constraint was violated).
    """

    def __init__(self, fast: FastQP, acting_alpha: float) -> None:
        self.fast = fast
        self.constrained = False
        """Whether the last call found the unconstrained optimum infeasible (not for want of expm): the
        readable path then goes to DAQP without checking it again."""
        f = fast
        n = f.horizon
        top = f._ef_top.shape[0]
        bottom = f._ef[top:, : 3 * n]
        self._btb = np.ascontiguousarray((bottom.T @ bottom)[None])
        k_max = max(x.shape[1] for x in f._series)
        self._series = np.zeros((len(f._series), f._series[0].shape[0], k_max))
        for k, x in enumerate(f._series):
            self._series[k, :, : x.shape[1]] = x
        self._template = f._a_aug.copy()
        self._w_pat, self._w_val = _pattern(f._w_sqrt)
        self._c_pat, self._c_val = _pattern(f._check)
        scalars = [
            *f._inertia_c, *f._inv_inertia, *f._inertia, *f._motor_set, f.dt, SERIES_NORM_LIMIT, acting_alpha,
            float(f._motors), float(f._exact), float(f._trim_target), float(f._lag), float(f._zoh), float(n),
            float(f._w_sqrt.shape[0]), float(f._check.shape[0]),
        ]  # fmt: skip
        assert len(scalars) == _N_SCALARS
        floats: list[np.ndarray] = [np.array(scalars, dtype=float)]
        ints: list[np.ndarray] = [np.zeros(_HEADER, dtype=np.int64)]
        head = ints[0]

        def put(parts: list[np.ndarray], arr: np.ndarray, dtype: type) -> int:
            offset = sum(p.size for p in parts)
            parts.append(np.ascontiguousarray(arr, dtype=dtype).reshape(-1))
            return offset

        series, w_pat, w_val, c_pat, c_val = self._series, self._w_pat, self._w_val, self._c_pat, self._c_val
        gather = np.asarray(f._gather_index)
        head[0] = put(floats, np.array(f._preview_times), float)
        head[1], head[2] = put(floats, np.array(ORDER_LIMITS), float), len(ORDER_LIMITS)
        head[3], head[4:7] = put(floats, series, float), series.shape
        head[7], head[8] = f.n_aug, put(floats, self._template, float)
        head[9], head[10] = put(floats, w_val, float), w_val.shape[1]
        head[11] = put(floats, self._btb, float)
        head[12], head[13] = put(floats, c_val, float), c_val.shape[1]
        head[14], head[15] = (
            put(ints, np.asarray(f._a_flat_index), np.int64),
            np.asarray(f._a_flat_index).size,
        )
        head[16], head[17:19] = put(ints, gather, np.int64), gather.shape
        head[19], head[20] = put(ints, np.asarray(f._ref_index), np.int64), np.asarray(f._ref_index).size
        head[21], head[22] = put(ints, w_pat, np.int64), put(ints, c_pat, np.int64)
        self._fc, self._ic = np.concatenate(floats), np.concatenate(ints)

    def __call__(
        self,
        euler: np.ndarray,
        omega: np.ndarray,
        roll: float,
        pitch: float,
        yaw: float,
        yaw_rate: float,
        thrust: float,
        big_omega: float,
    ) -> bool:
        """Step the unconstrained optimum; True (and ``u_prev``, ``acting`` moved) where it is feasible."""
        f = self.fast
        u0, u1, u2 = f.u_prev
        a0, a1, a2 = f.acting
        free, big, u0, u1, u2, a0, a1, a2 = _step(
            euler,
            omega,
            self._fc,
            self._ic,
            roll,
            pitch,
            yaw,
            yaw_rate,
            big_omega,
            thrust,
            u0,
            u1,
            u2,
            a0,
            a1,
            a2,
        )
        self.constrained = not (free or big)
        if not free:
            return False
        f.u_prev = (u0, u1, u2)
        if f._lag:
            f.acting = (a0, a1, a2)
        return True

    def thrust_used(self, thrust: float) -> float:
        """The thrust the step's motor set describes (:meth:`FastQP._bounds`' third value), N."""
        if not self.fast._motors:
            return thrust
        a_min, a_max, four_ct, lo2, hi2, _ = self.fast._motor_set
        a_raw = thrust / four_ct if math.isfinite(thrust) else 0.5 * (lo2 + hi2)
        a = a_min if a_raw < a_min else (a_max if a_raw > a_max else a_raw)
        return thrust if a == a_raw and math.isfinite(thrust) else four_ct * a


__all__ = ["AVAILABLE", "SingleStep"]
