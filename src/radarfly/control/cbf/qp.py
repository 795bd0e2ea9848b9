"""The safety filter's QP in DAQP's form: preallocated data, the hard solve and the slack relaxation.

``minimise |v - target|^2`` subject to the limit polytope (hard) and the barrier rows ``G v >= lb``; when the
rows are infeasible, one slack ``>= 0`` per group of rows (radar, terrain, bounds/speed) with a heavy
weight each (:class:`~radarfly.control.cbf.config.CBFConfig`'s ``*_slack_weight``). The filter that builds
the rows and keeps the counters is :class:`radarfly.control.cbf.SafetyFilter`.
"""

from __future__ import annotations

import daqp
import numpy as np

from radarfly.control.cbf.barriers import AccelerationLimits

INF = 1.0e30
"""DAQP's "no bound"."""


class FilterQP:
    """DAQP data of the filter's QP, preallocated: the limit facets first, so a step writes only its rows.

    Parameters
    ----------
    limits
        The polytope of admissible v.
    slack_weights
        Weights of the squared slacks of the (radar, terrain, bounds/speed) rows, per (m/s^2)^2.

    Attributes
    ----------
    hessian : numpy.ndarray
        The objective's Hessian, the 3 x 3 identity (``|v - target|^2`` up to a factor 2).
    """

    def __init__(self, limits: AccelerationLimits, slack_weights: tuple[float, float, float]) -> None:
        self.limits = limits
        self.slack_weights = slack_weights
        self.hessian = np.eye(3)
        self._soft_cost = np.diag([1.0, 1.0, 1.0, *slack_weights])
        self._grow(64)

    def _grow(self, n_rows: int) -> None:
        """(Re)allocate the buffers for up to ``n_rows`` barrier rows.

        Layout (DAQP's): ``upper``/``lower`` start with the simple bounds on (v1, v2, v3); the rows of ``A``
        are the limit facets (``A v <= rhs``), then the barrier rows (``G v >= lb``).
        """
        lim = self.limits
        n_lim = len(lim.rhs)
        self._capacity = n_rows
        self._a = np.zeros((n_lim + n_rows, 3))
        self._a[:n_lim] = lim.rows
        self._upper = np.full(3 + n_lim + n_rows, INF)
        self._upper[2] = lim.v3_max
        self._upper[3 : 3 + n_lim] = lim.rhs
        self._lower = np.full(3 + n_lim + n_rows, -INF)
        self._lower[2] = lim.v3_min
        self._sense = np.zeros(3 + n_lim + n_rows + 3, dtype=np.int32)

    def data(self, rows: list[float]) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Return (A, upper, lower, sense) for DAQP: views of the buffers with ``rows`` written in.

        ``rows`` is flat ``[Gx, Gy, Gz, lb, ...]``.
        """
        data = np.array(rows).reshape(-1, 4)
        n = len(data)
        if n > self._capacity:
            self._grow(2 * n)
        n_lim = len(self.limits.rhs)
        self._a[n_lim : n_lim + n] = data[:, :3]
        self._lower[3 + n_lim : 3 + n_lim + n] = data[:, 3]
        m = 3 + n_lim + n
        return self._a[: n_lim + n], self._upper[:m], self._lower[:m], self._sense[:m]

    def solve(
        self, target: np.ndarray, rows: list[float], groups: tuple[int, int]
    ) -> tuple[np.ndarray | None, int, tuple[float, float, float] | None]:
        """Solve for the v nearest ``target`` (3,): the hard QP, else the slack QP.

        ``groups`` = (number of radar rows, number of terrain rows) at the head of ``rows``.

        Returns
        -------
        v, exitflag, slacks
            ``v`` None when both solves failed (DAQP's exit flag <= 0, or the solver raised: -100);
            ``slacks`` (radar, terrain, bounds/speed) m/s^2 when the relaxation was needed, else None.
        """
        a, upper, lower, sense = self.data(rows)
        try:
            v, _fval, flag, _ = daqp.solve(self.hessian, -target, a, upper, lower, sense)
        except Exception:  # noqa: BLE001 - the solver must never bring the flight down
            flag = -100
        if flag > 0:
            return v, int(flag), None
        return self._solve_soft(target, a, upper, lower, groups)

    def _solve_soft(
        self,
        target: np.ndarray,
        a: np.ndarray,
        upper: np.ndarray,
        lower: np.ndarray,
        groups: tuple[int, int],
    ) -> tuple[np.ndarray | None, int, tuple[float, float, float] | None]:
        """The QP with one slack >= 0 per group of rows: radar, terrain, bounds/speed (the limits hard)."""
        n_radar, n_terrain = groups
        first = len(self.limits.rhs)  # the barrier rows follow the limit facets
        soft = np.zeros((len(a), 6))
        soft[:, :3] = a
        soft[first : first + n_radar, 3] = 1.0
        soft[first + n_radar : first + n_radar + n_terrain, 4] = 1.0
        soft[first + n_radar + n_terrain :, 5] = 1.0
        upper6 = np.concatenate((upper[:3], [INF, INF, INF], upper[3:]))
        lower6 = np.concatenate((lower[:3], [0.0, 0.0, 0.0], lower[3:]))
        f = np.concatenate((-target, [0.0, 0.0, 0.0]))
        try:
            sense = np.zeros(len(upper6), dtype=np.int32)
            x, _fval, flag, _ = daqp.solve(self._soft_cost, f, soft, upper6, lower6, sense)
        except Exception:  # noqa: BLE001 - the solver must never bring the flight down
            flag = -100
        if flag <= 0:
            return None, int(flag), None
        return x[:3].copy(), int(flag), (float(x[3]), float(x[4]), float(x[5]))


__all__ = ["INF", "FilterQP"]
