"""The data of one condensed QP (20): what both the readable spec and the fast path build, and DAQP solves."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from radarfly.control.mpc.model import ANGLES, INPUTS, RATES


@dataclass
class QPData:
    """The condensed QP (20) of one step and the model it came from.

    ``min_dU 1/2 dU' H dU + f' dU`` s.t. ``du_lower <= dU <= du_upper`` and ``b_lower <= A dU <= b_upper``,
    ``dU = [du_0; ...; du_{N-1}]`` (3N,), N m. ``1/2 dU' H dU + f' dU`` equals the cost (19) up to a
    constant. The bounds are stored as DAQP takes them: the 3N simple bounds first, then the rows of A.
    """

    H: np.ndarray  # noqa: N815 - the QP's own symbol
    """Hessian (3N, 3N), symmetric positive definite."""
    f: np.ndarray
    """Linear term (3N,)."""
    A: np.ndarray  # noqa: N815
    """General constraint matrix (m, 3N) on the absolute moments over the horizon (sigma-independent)."""
    bounds_upper: np.ndarray
    """``[du_upper (3N,); b_upper (m,)]``: DAQP's ``bupper``."""
    bounds_lower: np.ndarray
    """``[du_lower (3N,); b_lower (m,)]``: DAQP's ``blower``."""
    a_aug: np.ndarray
    """Augmented discrete ``A~(sigma)`` (9, 9) of eq. (18); (12, 12) with the motor lag."""
    x0: np.ndarray
    """Augmented initial state ``[phi, phi', theta, theta', psi, psi', U2, U3, U4 (previous)]`` (9,); with the
    motor lag ``[..., acting U2..U4, previous U2..U4]`` (12,)."""
    y_ref: np.ndarray
    """Output references for k = 1..N (N, 3), rad, yaw moved next to the measured yaw."""
    terminal_offset: np.ndarray
    """The terminal target without its angles (9,): ``[0, phi'_r, 0, theta'_r, 0, psi'_r, u_ss]``, the
    reference Euler rates at step N (rad/s, :meth:`AttitudeMPC.reference_rates`) and the trim moments
    (N m, :meth:`AttitudeMPC.trim_input`); zeros for a reference without rates and for
    ``terminal_target="zero"``."""
    moment_rows: np.ndarray
    """Constraint rows on one absolute ``u`` (A is ``kron(L, moment_rows)``, L lower-triangular ones)."""
    moment_lower: np.ndarray
    """Lower bounds of ``moment_rows @ u_k`` for every k."""
    moment_upper: np.ndarray
    """Upper bounds of ``moment_rows @ u_k`` for every k."""
    thrust_used: float
    """The thrust U1 whose motor-speed set the moment constraints describe, N."""
    big_omega: float
    """The scheduling signed rotor-speed sum, rad/s."""

    @property
    def terminal_ref(self) -> np.ndarray:
        """Target of the terminal cost ``(x~_N - terminal_ref)' P (x~_N - terminal_ref)`` (9,).

        ``[phi_N, phi'_r, theta_N, theta'_r, psi_N, psi'_r, u_ss]``: the trim trajectory's state at step N.
        """
        out = self.terminal_offset.copy()
        out[ANGLES] = self.y_ref[-1]
        return out

    @property
    def rates_ref(self) -> np.ndarray:
        """Reference Euler rates (phi', theta', psi') at step N of the terminal target (3,), rad/s."""
        return self.terminal_offset[RATES].copy()

    @property
    def u_ss(self) -> np.ndarray:
        """Trim moments (U2, U3, U4) of the terminal target (3,), N m: they hold ``rates_ref``.

        Indices 6:9 of the offset: the previous command without lag, the acting moments with it (equal at
        trim).
        """
        return self.terminal_offset[INPUTS].copy()

    @property
    def n_du(self) -> int:
        """Number of decision variables, 3N."""
        return self.f.shape[0]

    @property
    def b_aug(self) -> np.ndarray:
        """Augmented discrete ``B~(sigma)`` (9, 3) of eq. (18): ``[Bd; I]``, the last 3 columns of A~.

        Also with the motor lag, whose 12-state A~ ends with the previous command.
        """
        return self.a_aug[:, -3:]

    @property
    def du_upper(self) -> np.ndarray:
        """Upper bounds of dU (3N,), N m."""
        return self.bounds_upper[: self.n_du]

    @property
    def du_lower(self) -> np.ndarray:
        """Lower bounds of dU (3N,), N m."""
        return self.bounds_lower[: self.n_du]

    @property
    def b_upper(self) -> np.ndarray:
        """Upper bounds of ``A dU`` (m,)."""
        return self.bounds_upper[self.n_du :]

    @property
    def b_lower(self) -> np.ndarray:
        """Lower bounds of ``A dU`` (m,)."""
        return self.bounds_lower[self.n_du :]


__all__ = ["QPData"]
