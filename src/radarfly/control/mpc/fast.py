"""The fast per-step assembly of the QP (20): measured state, references, trim target, condensing, bounds.

:class:`FastQP` condenses eqs. (18)-(19) at the measured state into the buffers of
:class:`radarfly.control.mpc.fast_setup.FastSetup` (no allocation per step; the numbers are those of the
readable :func:`radarfly.control.mpc.spec.condensed_qp`, tested equal to 1e-12). :meth:`FastQP.build_qp`
copies them into a :class:`QPData`; :class:`radarfly.control.mpc.AttitudeMPC` solves from them directly.
"""

from __future__ import annotations

import math

import numpy as np

from radarfly.control.config import wrap_angle
from radarfly.control.mpc.fast_setup import FastSetup
from radarfly.control.mpc.model import ANGLES, Mat3, signed_rotor_sum
from radarfly.control.mpc.qp import QPData
from radarfly.vehicle import QuadState

#: What :meth:`FastQP.assemble` returns beside its buffers: (y_ref, terminal offset, moment-row lower
#: and upper bounds, thrust_used, big_omega).
StepData = tuple[np.ndarray, np.ndarray, tuple[float, ...], tuple[float, ...], float, float]


class FastQP(FastSetup):
    """The per-step QP (20) of the attitude MPC in the buffers of :class:`FastSetup`."""

    _u: tuple[float, float, float]
    """The moments (U2, U3, U4) applied at the last step, N m: the previous input of the augmented state (18)
    (kept by :class:`radarfly.control.mpc.AttitudeMPC`)."""
    _acting: tuple[float, float, float]
    """With the motor lag: the estimated acting moments, N m (the lag model run on the commands, kept by
    :class:`radarfly.control.mpc.AttitudeMPC`); unused without lag."""

    def reference_horizon(self, euler_ref: np.ndarray, psi_now: float) -> np.ndarray:
        """Return the N output references (N, 3), rad, from one (held) or (M <= N, 3) (last one held).

        The yaw references are moved by multiples of 2 pi next to the measured yaw so that the yaw error
        of the prediction lies in [-pi, pi) (eq. (19) on a circle). The horizon never shrinks: more than
        N rows, or a bad shape, raises ValueError.
        """
        return self._horizon(np.asarray(euler_ref, dtype=float), psi_now)[0].copy()

    def _horizon(self, ref: np.ndarray, psi_now: float) -> tuple[np.ndarray, list[list[float]] | None]:
        """:meth:`reference_horizon` into the controller's (N, 3) buffer, and the raw rows.

        The buffer is valid until the next call. The rows: for a (M, 3) horizon its N rows padded with the
        last one (floats), for a (3,) reference None.
        """
        n = self.horizon
        wrap = wrap_angle
        if ref.shape == (3,):
            a, b, c = ref.tolist()
            self._y_ref_flat[:] = [a, b, psi_now - wrap(psi_now - c)] * n
            return self._y_ref, None
        if ref.ndim != 2 or ref.shape[1] != 3 or not 1 <= ref.shape[0] <= n:
            raise ValueError(f"euler_ref_horizon must have shape (3,) or (M<={n}, 3), got {ref.shape}")
        rows = ref.tolist()
        if len(rows) < n:  # the last one held
            rows += [rows[-1]] * (n - len(rows))
        flat: list[float] = []
        for a, b, c in rows:
            flat += (a, b, psi_now - wrap(psi_now - c))
        self._y_ref_flat[:] = flat
        return self._y_ref, rows

    # ---------------------------------------------------------------- the QP (20)

    def reference_rates(
        self, euler_ref_horizon: np.ndarray, euler_rate_ref_horizon: np.ndarray | None = None
    ) -> np.ndarray:
        """Return the reference Euler rates (phi', theta', psi') at step N, rad/s, for the terminal target.

        ``euler_rate_ref_horizon`` given: its last row (shape (3,) or (M <= N, 3) for k = 1..N, the last
        row held). Otherwise the backward difference of the reference horizon at N,
        ``(r_N - r_{N-1}) / Ts`` (the yaw difference wrapped into [-pi, pi)): exact for a ramp such as the
        cascade's previewed yaw; zero for one reference held over the horizon, for fewer than N rows (the
        last one is held) and for N = 1.
        """
        rows = self._horizon(np.asarray(euler_ref_horizon, dtype=float), 0.0)[1]
        rates = self._rate_target(rows, euler_rate_ref_horizon)
        return np.zeros(3) if rates is None else np.array(rates)

    def _rate_target(
        self, rows: list[list[float]] | None, rate_ref: np.ndarray | None
    ) -> tuple[float, float, float] | None:
        """:meth:`reference_rates` in floats from the padded raw rows of :meth:`_horizon`; None if all 0."""
        n = self.horizon
        if rate_ref is not None:
            rates = np.asarray(rate_ref, dtype=float)
            bad = rates.ndim != 2 or rates.shape[1] != 3 or not 1 <= rates.shape[0] <= n
            if rates.shape != (3,) and bad:
                raise ValueError(
                    f"euler_rate_ref_horizon must have shape (3,) or (M<={n}, 3), got {rates.shape}"
                )
            r0, r1, r2 = rates.reshape(-1)[-3:].tolist()
        elif rows is not None and n >= 2:  # rows padded with the last one held: zero for M < N
            (p0, p1, p2), (l0, l1, l2) = rows[n - 2], rows[n - 1]
            inv_dt = 1.0 / self.dt
            r0, r1, r2 = (l0 - p0) * inv_dt, (l1 - p1) * inv_dt, wrap_angle(l2 - p2) * inv_dt
        else:
            return None
        if r0 == 0.0 and r1 == 0.0 and r2 == 0.0:
            return None
        return r0, r1, r2

    def trim_input(
        self, euler: np.ndarray, body_rates: np.ndarray, big_omega: float, euler_rates_ref: np.ndarray
    ) -> np.ndarray:
        """Steady-state moments ``u_ss`` (N m) that hold the Euler rates ``euler_rates_ref`` in the model.

        The trim trajectory ``angles(t) = angles_N + eta'_r t``, ``eta' = eta'_r`` (constant Euler rates)
        solves the frozen model (17) iff ``M(sigma) eta'_r + B(sigma) u_ss = 0``, so
        ``u_ss = -B(sigma)^-1 M(sigma) eta'_r`` (B is 3x3 and invertible: ``W I^-1``, or ``I^-1`` with
        small-angle kinematics). It carries the Coriolis (``omega x I omega``) and rotor-gyroscopic
        moments of the turn. sigma = (phi, theta, p, q, r, Omega) as :func:`rate_model` (rad, rad/s).
        """
        phi, theta = float(euler[0]), float(euler[1])
        p, q, r = (float(v) for v in body_rates)
        _, m, _ = self._model(phi, theta, p, q, r, float(big_omega))
        r0, r1, r2 = np.asarray(euler_rates_ref, dtype=float).tolist()
        return np.array(self._trim(phi, theta, m, (r0, r1, r2)))

    def _trim(self, phi: float, theta: float, m: Mat3, rates: tuple[float, float, float]) -> list[float]:
        """``u_ss = -B^-1 M eta'_r``, ``B^-1 = diag(I) W^-1`` (``diag(I)`` for small angles), in floats."""
        r0, r1, r2 = rates
        m00, m01, m02, m10, m11, m12, m20, m21, m22 = m
        v0 = m00 * r0 + m01 * r1 + m02 * r2
        v1 = m10 * r0 + m11 * r1 + m12 * r2
        v2 = m20 * r0 + m21 * r1 + m22 * r2
        if self._exact:  # W^-1 = [[1, 0, -s(th)], [0, c(ph), s(ph) c(th)], [0, -s(ph), c(ph) c(th)]]
            sf, cf, sth, cth = math.sin(phi), math.cos(phi), math.sin(theta), math.cos(theta)
            if abs(cth) < 1e-6:  # as in rate_model, so that W^-1 is the inverse of the W used in B
                cth = math.copysign(1e-6, cth)
            v0, v1, v2 = v0 - sth * v2, cf * v1 + sf * cth * v2, cf * cth * v2 - sf * v1
        ix, iy, iz = self._inertia
        return [-ix * v0, -iy * v1, -iz * v2]

    def build_qp(
        self,
        state: QuadState,
        euler_ref_horizon: np.ndarray,
        thrust: float,
        big_omega: float | None = None,
        euler_rate_ref_horizon: np.ndarray | None = None,
    ) -> QPData:
        """Condense eqs. (18)-(19) at the measured state into the QP (20) (the model is not advanced).

        Parameters
        ----------
        state
            Measured state (Euler angles rad, body rates rad/s).
        euler_ref_horizon
            (roll, pitch, yaw) references for k = 1..N, rad: shape (3,) (held) or (M <= N, 3).
        thrust
            Commanded collective thrust U1, N (sets the motor-speed set of the moments).
        big_omega
            Signed rotor-speed sum ``w1 - w2 + w3 - w4``, rad/s; None: from the last moments and ``thrust``.
        euler_rate_ref_horizon
            Reference Euler rates (phi', theta', psi') for k = 1..N, rad/s, shape (3,) or (M <= N, 3); only
            the one at N is used (terminal target, :meth:`reference_rates`). None: finite differences of
            ``euler_ref_horizon``.
        """
        data = self._assemble(state, euler_ref_horizon, thrust, big_omega, euler_rate_ref_horizon)
        return self._qp_data(data)

    def _assemble(
        self,
        state: QuadState,
        euler_ref_horizon: np.ndarray | tuple[float, float, float],
        thrust: float,
        big_omega: float | None,
        euler_rate_ref_horizon: np.ndarray | None,
    ) -> StepData:
        """:meth:`build_qp` into the controller's buffers (``_hess``, ``_lin``, bounds, ``_a_aug``, ``_x0``).

        Returns what the buffers do not hold. The buffers are overwritten by the next call: the per-step
        path solves from them directly, :meth:`build_qp` copies them into a :class:`QPData`.
        """
        y_ref, rows = self._horizon(np.asarray(euler_ref_horizon, dtype=float), float(state.euler[2]))
        rates = None
        if self._trim_target and (rows is not None or euler_rate_ref_horizon is not None):
            rates = self._rate_target(rows, euler_rate_ref_horizon)
        return self._assemble_at(state, y_ref, rates, float(thrust), big_omega)

    def _assemble_at(
        self,
        state: QuadState,
        y_ref: np.ndarray,
        rates: tuple[float, float, float] | None,
        thrust: float,
        big_omega: float | None,
    ) -> StepData:
        """:meth:`_assemble` from the references ``y_ref`` (N, 3) and the terminal rates (or None)."""
        phi, theta, psi = state.euler.tolist()
        p, q, r = state.omega.tolist()
        if big_omega is None:
            big_omega = signed_rotor_sum(self.params, thrust, self._u)
        big_omega = float(big_omega)
        eta_dot, m, b_r = self._model(phi, theta, p, q, r, big_omega)
        target = self._no_offset  # the terminal target's rates and u_ss (none for a reference without rates)
        if rates is not None:
            r0, r1, r2 = rates
            u_ss = self._trim(phi, theta, m, rates)
            # with the motor lag the acting moments equal the command at trim; written into the terminal block
            # of the reference buffer (its angles are the references', written over it by _condense)
            target = self._terminal
            target[:] = (0.0, r0, 0.0, r1, 0.0, r2, *(u_ss * 2 if self._lag else u_ss))
        d0, d1, d2 = eta_dot
        x0 = (
            (phi, d0, theta, d1, psi, d2, *self._acting, *self._u)
            if self._lag
            else (phi, d0, theta, d1, psi, d2, *self._u)
        )
        self._discrete(m, b_r)  # A~ and B~ of Z_0 in their buffers
        self._condense(x0, y_ref, target)
        lower, upper, thrust_used = self._bounds(thrust)
        return y_ref, target, lower, upper, thrust_used, big_omega

    def _condense(self, x0: tuple[float, ...], y_ref: np.ndarray, target: np.ndarray) -> None:
        """Eq. (20) into ``_hf`` (``H``, ``f``) from x~0 (``x0``, 9 floats) and the A~ of :meth:`_discrete`.

        ``H = 2 (Gamma' W Gamma + R_bar)``, ``f = 2 Gamma' W (Phi x~0 - X_ref)``; ``X_ref`` has the output
        references on the angles of every step and, in the last block (the terminal cost), the reference
        rates and the trim moments ``u_ss`` (zero unless the reference turns). ``target`` is the terminal
        block of ``_x_ref`` (written by :meth:`_assemble_at`) or ``_no_offset``.
        """
        self._x0[...] = x0  # Z_0 = [B~, x~0] (B~ put there by _discrete)
        # ndarray.dot(out=) throughout: the same BLAS call as np.dot without its dispatch (~0.2 us a call)
        for src, power, out in self._pow_steps:  # A~^2..A~^N by doubling
            src.dot(power, out=out)
        self._pows_stacked.dot(self._z[0], out=self._z_next)  # Z_k = A~^k Z_0, k = 1..N
        gathered = self._gathered  # the weighed rows of [Gamma, free response], gathered into its buffer
        self._z_buffer.take(self._gather_index, out=gathered, mode="clip")  # every index is in range
        # X_ref: the target first (zeros on its angles), then the references on the angles
        if target is self._no_offset:
            if self._target_set:  # the last step's target is still in the buffer
                self._terminal.fill(0.0)
                self._target_set = False
        else:
            if target is not self._terminal:
                self._terminal[:] = target
            self._target_set = True
        x_ref = self._x_ref
        x_ref.put(self._ref_index, self._y_ref_flat if y_ref is self._y_ref else y_ref.reshape(-1))
        free = self._free_col
        np.subtract(free, x_ref, out=free)
        self._w_sqrt.dot(gathered, out=self._ef_top)
        self._ef_t.dot(self._ef, out=self._hf)  # [[H, f], [f', .]] in one product

    def _write_bounds(self, lower: tuple[float, ...], upper: tuple[float, ...]) -> None:
        """Write DAQP's bounds of ``A dU`` from the bounds of ``moment_rows @ u`` (:meth:`_bounds`).

        The rows bound ``T (u_prev + sum du)``, hence the offset ``T u_prev`` on every step of the horizon.
        Only on the steps that need them (DAQP, a :class:`QPData`): the unconstrained step checks its rows
        without them.
        """
        # in floats (a numpy call costs more than these few products): T u_prev per moment row, tiled over N
        u0, u1, u2 = self._u
        offsets = [r0 * u0 + r1 * u1 + r2 * u2 for r0, r1, r2 in self._rows_floats]
        nd, n = self._n_du, self.horizon
        self._bounds_upper[nd:] = [b - o for b, o in zip(upper, offsets, strict=True)] * n
        self._bounds_lower[nd:] = [b - o for b, o in zip(lower, offsets, strict=True)] * n

    def _bounds(self, thrust: float) -> tuple[tuple[float, ...], tuple[float, ...], float]:
        """The bounds of ``moment_rows @ u`` per row for thrust U1 (N), and the thrust they describe.

        ``motors``: the motor-speed set of :func:`moment_set` (inlined here), the same bound on every row;
        ``box``: ``input_bounds()`` of U2..U4. :meth:`_write_bounds` turns them into DAQP's bounds.
        """
        if self._motors:
            a_min, a_max, four_ct, lo2, hi2, span = self._motor_set
            a_raw = thrust / four_ct if math.isfinite(thrust) else 0.5 * (lo2 + hi2)
            a = a_min if a_raw < a_min else (a_max if a_raw > a_max else a_raw)
            lo, hi = (lo2 - a) / span, (hi2 - a) / span
            rows = self._n_rows
            # unclamped: the thrust itself (4 ct (U1 / 4 ct) can differ from U1 in its last bit)
            return (lo,) * rows, (hi,) * rows, thrust if a == a_raw and math.isfinite(thrust) else four_ct * a
        box = self._box
        return self._box_lower, box, thrust

    def _qp_data(self, data: StepData) -> QPData:
        """A :class:`QPData` with copies of the buffers :meth:`_assemble` just wrote."""
        y_ref, target, lower, upper, thrust_used, big_omega = data
        self._write_bounds(lower, upper)
        return QPData(
            H=self._hess_view.copy(),
            f=self._lin.copy(),
            A=self._a_ineq,
            bounds_upper=self._bounds_upper.copy(),
            bounds_lower=self._bounds_lower.copy(),
            a_aug=self._a_aug.copy(),
            x0=self._x0.copy(),
            y_ref=y_ref.copy(),
            terminal_offset=self._offset_copy(target),
            moment_rows=self.moment_rows,
            moment_lower=np.array(lower),
            moment_upper=np.array(upper),
            thrust_used=thrust_used,
            big_omega=big_omega,
        )

    def _offset_copy(self, target: np.ndarray) -> np.ndarray:
        """The terminal offset without its angles (the buffer's terminal block holds the references there)."""
        if target is not self._terminal:
            return target
        out = target.copy()
        out[ANGLES] = 0.0
        return out


__all__ = ["FastQP", "StepData"]
