"""The single attitude MPC's unconstrained step as one compiled call (numba), when numba is installed.

:meth:`radarfly.control.mpc.AttitudeMPC.step` with the cascade's ramp reference is the specification:
:meth:`~radarfly.control.mpc.fast.FastQP._assemble_at` (model, ZOH, condensed QP (20)) and
:meth:`AttitudeMPC._unconstrained` (``-H^-1 f`` and the feasibility check). :class:`SingleStep` runs the
lockstep's compiled rows (:func:`radarfly.control.mpc.batch_kernel.row_inputs` and
:func:`~radarfly.control.mpc.batch_kernel.condense_rows`, tested equal to the array form to 1e-12) on
one row, behind a single compiled entry with few arguments (a numba call costs ~0.2 us per array
argument). Where the optimum violates a constraint, or the model needs expm, nothing is applied and the
controller takes its readable path (DAQP). Flights equal the readable path's to 1e-9 (tested).
"""

from __future__ import annotations

import math

import numpy as np

from radarfly.control.mpc import batch_kernel
from radarfly.control.mpc.discretise import ORDER_LIMITS, SERIES_NORM_LIMIT
from radarfly.control.mpc.fast import FastQP
from radarfly.runtime.jit import AVAILABLE
from radarfly.runtime.jit import jit as _jit

#: Layout of the ``io`` array of :func:`_step`: inputs, then what the step leaves there.
IO_FIELDS = (
    "phi", "theta", "psi", "p", "q", "r", "roll", "pitch", "yaw", "yaw_rate", "big_omega", "thrust",
    "u0", "u1", "u2", "a0", "a1", "a2", "free",
)  # fmt: skip
_FREE = 18
#: Layout of the scalar constants of :func:`_step` (then the preview times and the series' order limits).
SCALAR_FIELDS = (
    *(f"inertia_c{i}" for i in range(5)), *(f"inv_inertia{i}" for i in range(3)),
    *(f"inertia{i}" for i in range(3)), *(f"motor_set{i}" for i in range(6)),
    "dt", "norm_limit", "alpha", "motors", "exact", "trim", "lag", "zoh", "horizon", "n_w", "n_check",
)  # fmt: skip
_N_SCALARS = len(SCALAR_FIELDS)


def _step(io: np.ndarray, sc: np.ndarray, series: np.ndarray, template: np.ndarray, w_val: np.ndarray,
          btb: np.ndarray, c_val: np.ndarray, a_index: np.ndarray, gather: np.ndarray, ref_index: np.ndarray,
          w_pat: np.ndarray, c_pat: np.ndarray) -> None:  # fmt: skip
    """One row through ``row_inputs`` and ``condense_rows``; ``io`` (:data:`IO_FIELDS`) in place."""
    n = int(sc[25])
    n_aug = template.shape[0]
    lag = sc[23] != 0.0
    euler = np.empty((1, 3))
    omega = np.empty((1, 3))
    ref = np.empty((1, 4))
    u_prev = np.empty((1, 3))
    acting = np.empty((1, 3))
    for e in range(3):
        euler[0, e], omega[0, e] = io[e], io[3 + e]
        u_prev[0, e], acting[0, e] = io[12 + e], io[15 + e]
    for e in range(4):
        ref[0, e] = io[6 + e]
    big_omega = np.full(1, io[10])
    thrust = np.full(1, io[11])
    consts = np.empty((1, 11))
    motor_set = np.empty((1, 6))
    for e in range(11):
        consts[0, e] = sc[e]
    for e in range(6):
        motor_set[0, e] = sc[11 + e]
    times = sc[_N_SCALARS : _N_SCALARS + n].copy()
    limits = sc[_N_SCALARS + n :].copy()
    m, b_r = np.empty((1, 9)), np.empty((1, 9))
    x0, target, tail = np.empty((1, n_aug)), np.empty((1, n_aug)), np.empty((1, 6))
    y_ref = np.empty((1, 3 * n))
    batch_kernel.row_inputs(euler, omega, ref, big_omega, acting, u_prev, thrust, motor_set, sc[20] != 0.0,
                            consts, times, sc[21] != 0.0, sc[22] != 0.0, lag, m, b_r, x0, y_ref, target,
                            tail)  # fmt: skip
    sol, worst = np.empty((1, 3 * n)), np.empty(1)
    big, free = np.zeros(1, dtype=np.bool_), np.zeros(1, dtype=np.bool_)
    alpha = np.full(1, sc[19])
    batch_kernel.condense_rows(m, b_r, x0, y_ref, target, tail, sc[17], sc[24] != 0.0, sc[18], limits, series,
                               template, a_index, n, gather, ref_index, w_pat, w_val, int(sc[26]), btb,
                               c_pat, c_val, int(sc[27]), sol, worst, big, u_prev, acting, alpha, lag,
                               free)  # fmt: skip
    for e in range(3):
        io[12 + e], io[15 + e] = u_prev[0, e], acting[0, e]
    io[_FREE] = 1.0 if free[0] else 0.0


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
    False.
    """

    def __init__(self, fast: FastQP, acting_alpha: float) -> None:
        self.fast = fast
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
        self._sc = np.array([*scalars, *f._preview_times, *ORDER_LIMITS], dtype=float)
        self._a_index = np.ascontiguousarray(f._a_flat_index, dtype=np.int64)
        self._gather = np.ascontiguousarray(f._gather_index, dtype=np.int64)
        self._ref_index = np.ascontiguousarray(f._ref_index, dtype=np.int64)
        self._io = np.zeros(len(IO_FIELDS))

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
        f, io = self.fast, self._io
        io[0:3] = euler
        io[3:6] = omega
        io[6:18] = (roll, pitch, yaw, yaw_rate, big_omega, thrust, *f.u_prev, *f.acting)
        _step(io, self._sc, self._series, self._template, self._w_val, self._btb, self._c_val,
              self._a_index, self._gather, self._ref_index, self._w_pat, self._c_pat)  # fmt: skip
        if io[_FREE] == 0.0:
            return False
        u0, u1, u2, a0, a1, a2 = io[12:18].tolist()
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
