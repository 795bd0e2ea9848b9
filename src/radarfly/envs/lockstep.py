"""The inner loops of several environments as one array cascade: :class:`ActionCascade`.

:class:`~radarfly.control.batch_cascade.BatchCascade` steps the cascades of B flights as arrays; in the
environment the position loop is the agent, so :class:`ActionCascade` replaces the batch's position law
by the held actions, as the environment's own cascade (``envs.env._Cascade``) replaces the single
cascade's: an acceleration through the CBF filter (with a world) and the inversion, or the collective
thrust and attitude references directly. The rest (thrust lead, LPV-MPC, mixer) is the batch's.

The batch starts from its controllers' current state; :meth:`ActionCascade.write_back` returns its state
to them, so a new batch over other rows (after an autoreset) goes on where this one stopped.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from radarfly.control.batch import thrust_and_attitude_batch
from radarfly.control.batch_cascade import BatchCascade
from radarfly.control.cascade import LpvMpcItasmc
from radarfly.control.mpc.batch import shares_constants


class ActionCascade(BatchCascade):
    """:class:`BatchCascade` flying the held actions of ``mode`` (``"acceleration"`` or ``"attitude"``)."""

    def __init__(self, ctrls: Sequence[LpvMpcItasmc], mode: str) -> None:
        super().__init__(ctrls)
        b = len(ctrls)
        self.mode = mode
        self.v_cmd = np.zeros((b, 3))
        """The held desired accelerations (B, 3), m/s^2."""
        self.attitude_cmd = np.zeros((b, 3))
        """The held collective thrust (N), roll and pitch references (rad), (B, 3)."""
        self.v_des = np.zeros((b, 3))
        self.v_safe = np.zeros((b, 3))
        self.outer_ran = False

    @staticmethod
    def applies(ctrls: Sequence[object]) -> bool:
        """Whether ``ctrls`` have one array form (cascades sharing the step's structure, no delay)."""
        cs = [c for c in ctrls if isinstance(c, LpvMpcItasmc)]
        if not cs or len(cs) != len(ctrls):
            return False
        shared = {(c.outer_divisor, c._itasmc, c.delay.on, c.thrust_lead.on, float(c.dt)) for c in cs}
        return len(shared) == 1 and not cs[0].delay.on and shares_constants([c.mpc for c in cs])

    def _outer(self, t: float, x: np.ndarray, rpos: np.ndarray, rvel: np.ndarray, racc: np.ndarray,
               errors: dict[int, Exception]) -> None:  # fmt: skip
        """The held actions (``_Cascade._outer``): filter and inversion, or the attitude references."""
        self.outer_ran = True
        if self.mode != "acceleration":
            self.thrust = self.attitude_cmd[:, 0].copy()
            self.ref_att = self.attitude_cmd[:, 1:3].copy()
            return
        v = self.v_cmd.copy()
        self.v_des = self.v_cmd.copy()
        if self.has_filter.any():
            self._filter(t, x, v, errors)
        self.v_safe = v
        u1, phi_r, theta_r, lim_h, lim_v = thrust_and_attitude_batch(v, x[:, 8], self.limits)
        held = (self.cbf[:, 0] != 0.0) & self.has_filter
        self.freeze = np.column_stack([lim_h | held, lim_h | held, lim_v | held])
        self.thrust = u1
        self.ref_att = np.column_stack([phi_r, theta_r])

    def report(self) -> None:
        """The position loop's outputs back into the controllers (what ``info["shield"]`` reads)."""
        cbf, v, vs, fr = self.cbf.tolist(), self.v_des.tolist(), self.v_safe.tolist(), self.freeze.tolist()
        for i, c in enumerate(self.ctrls):
            c._cbf = (bool(cbf[i][0]), float(cbf[i][1]), bool(cbf[i][2]))
            c._v, c._v_safe = (v[i][0], v[i][1], v[i][2]), (vs[i][0], vs[i][1], vs[i][2])
            c._freeze = (bool(fr[i][0]), bool(fr[i][1]), bool(fr[i][2]))

    def write_back(self) -> None:
        """The batch's state back into its controllers: held references, thrust lead, MPC, filters."""
        self.report()
        self.finish()
        for i, c in enumerate(self.ctrls):
            c._k = self._k
            c._thrust = float(self.thrust[i])
            c._phi_r, c._theta_r = (float(a) for a in self.ref_att[i])
            c._big_omega = float(self.big_omega[i])
            c.thrust_lead.acting = float(self.lead_acting[i])
            u, a = self.mpc.u_prev[i].tolist(), self.mpc.acting[i].tolist()
            c.mpc.fast.u_prev, c.mpc.fast.acting = (u[0], u[1], u[2]), (a[0], a[1], a[2])


__all__ = ["ActionCascade"]
