"""Inner loop: the LPV-MPC attitude controller of the paper's section 3.2, eqs. (14)-(20).

State ``x = [phi, phi', theta, theta', psi, psi']`` (Z-Y-X Euler angles, rad, and Euler-angle rates, rad/s),
input ``u = [U2, U3, U4]`` (body moments, N m), output ``y = [phi, theta, psi]``. Every step:

1. the measured body rates (p, q, r) are converted to Euler rates for ``x``;
2. ``A(sigma)``, ``B(sigma)`` are scheduled on ``sigma = (phi, theta, p, q, r, Omega)``, with
   ``Omega = w1 - w2 + w3 - w4`` the signed rotor-speed sum of the gyroscopic term, eqs. (14)-(17);
3. the model is discretised (zero-order hold by default, forward Euler in the ``paper`` preset) and
   augmented with the previous input so that the decision variables are the increments ``du``, eq. (18);
4. the tracking cost (19) over the horizon, its Riccati terminal cost centred on the reference's trim
   trajectory (reference angles and Euler rates at step N, the moments ``u_ss`` that hold those rates),
   is condensed into the QP (20),
   ``min 1/2 dU' H dU + f' dU  s.t.  du bounds, b_lower <= A dU <= b_upper``, solved by DAQP;
5. only the first increment is applied (receding horizon).

Steps 1-4 are the controller's :class:`radarfly.control.mpc.fast.FastQP` (:attr:`AttitudeMPC.fast`;
readable twin: :mod:`radarfly.control.mpc.spec`); this module adds the solver, the fallback and the one
public :meth:`AttitudeMPC.step`. The derivation, the
matrices and every deviation from the paper are in ``docs/attitude_mpc.md``.
"""

from __future__ import annotations

import math
import time
from typing import Any

import daqp
import numpy as np
from scipy.linalg.lapack import dposv as _dposv

from radarfly.control.config import wrap_angle
from radarfly.control.mpc.config import MPCConfig
from radarfly.control.mpc.fast import FastQP, StepData
from radarfly.control.mpc.qp import QPData
from radarfly.control.mpc.single_kernel import AVAILABLE as _COMPILED
from radarfly.control.mpc.single_kernel import SingleStep
from radarfly.vehicle import QuadState, VehicleParams

_DAQP_STATUS = {
    1: "optimal",
    2: "soft optimal",
    -1: "infeasible",
    -2: "cycling",
    -3: "unbounded",
    -4: "iteration limit",
    -5: "nonconvex",
    -6: "overdetermined initial working set",
}


class AttitudeMPC:
    """LPV-MPC attitude controller (paper section 3.2): Euler references -> body moments (U2, U3, U4).

    Parameters
    ----------
    params
        The vehicle model the MPC predicts with (inertia, rotor and motor coefficients, speed limits).
    config
        Settings (None: :meth:`MPCConfig.preset` ``"default"``).

    Attributes
    ----------
    dt
        Sampling period, s: call :meth:`step` at this rate.
    horizon
        Prediction horizon N, steps.
    qp_infeasible_steps
        Steps at which the QP failed and the clipped unconstrained solution was used.
    stage_weight, terminal_weight, du_weight
        Q (3x3, outputs), terminal (9x9, augmented state) and R (3x3) of eq. (19), see
        :meth:`FastQP.weights`.
    fast
        The condensed QP's buffers and per-step assembly (:class:`~radarfly.control.mpc.fast.FastQP`).
    """

    def __init__(self, params: VehicleParams, config: MPCConfig | None = None) -> None:
        self.fast = FastQP(params, config)
        fast = self.fast
        self.params, self.config, self.dt, self.horizon = fast.params, fast.config, fast.dt, fast.horizon
        self.layout, self.n_aug, self.moment_bound = fast.layout, fast.n_aug, fast.moment_bound
        self.stage_weight, self.terminal_weight, self.du_weight = (
            fast.stage_weight,
            fast.terminal_weight,
            fast.du_weight,
        )
        self.qp_infeasible_steps = 0
        self.reset()
        self.compiled_step: SingleStep | None = SingleStep(fast, self._acting_alpha) if _COMPILED else None
        """The compiled unconstrained step of the ramp reference (numba installed), or None: the readable
        path only. Set it to None to fly the readable path."""

    # the fast path's QP, asked of the controller (the tests and benchmarks inspect it)

    def build_qp(
        self,
        state: QuadState,
        euler_ref_horizon: np.ndarray,
        thrust: float,
        big_omega: float | None = None,
        euler_rate_ref_horizon: np.ndarray | None = None,
    ) -> QPData:
        """The step's QP (20) as a :class:`QPData`: :meth:`FastQP.build_qp`."""
        return self.fast.build_qp(state, euler_ref_horizon, thrust, big_omega, euler_rate_ref_horizon)

    def augmented_model(self, euler: np.ndarray, body_rates: np.ndarray, big_omega: float) -> np.ndarray:
        """``A~(sigma)`` of eq. (18): :meth:`FastQP.augmented_model`."""
        return self.fast.augmented_model(euler, body_rates, big_omega)

    def reference_horizon(self, euler_ref: np.ndarray, psi_now: float) -> np.ndarray:
        """The reference rows for k = 1..N: :meth:`FastQP.reference_horizon`."""
        return self.fast.reference_horizon(euler_ref, psi_now)

    def reference_rates(
        self, euler_ref_horizon: np.ndarray, euler_rate_ref_horizon: np.ndarray | None = None
    ) -> np.ndarray:
        """The reference Euler rates at step N: :meth:`FastQP.reference_rates`."""
        return self.fast.reference_rates(euler_ref_horizon, euler_rate_ref_horizon)

    def trim_input(
        self, euler: np.ndarray, body_rates: np.ndarray, big_omega: float, euler_rates_ref: np.ndarray
    ) -> np.ndarray:
        """The moments that hold the reference rates: :meth:`FastQP.trim_input`."""
        return self.fast.trim_input(euler, body_rates, big_omega, euler_rates_ref)

    def reset(self, moments: np.ndarray | None = None, acting: np.ndarray | None = None) -> None:
        """Forget the previous input (zero moments, or ``moments`` N m for a bumpless start) and warm data.

        ``acting``: with the motor lag, the acting moments (N m) to start from; None: ``moments`` (at rest).
        """
        u = (0.0, 0.0, 0.0) if moments is None else np.asarray(moments, dtype=float).reshape(3).tolist()
        self.fast.u_prev = (float(u[0]), float(u[1]), float(u[2]))
        m = self.fast.u_prev if acting is None else np.asarray(acting, dtype=float).reshape(3).tolist()
        self.fast.acting = (float(m[0]), float(m[1]), float(m[2]))
        self._dual_prev: np.ndarray | None = None
        # the estimator of the acting moments: the plant's lag, exact over a step of held command
        self._acting_alpha = math.exp(-self.fast.dt / self.fast.layout.tau) if self.fast._lag else 0.0

    @property
    def previous_moments(self) -> np.ndarray:
        """The moments (U2, U3, U4) commanded at the last step, N m (last block of the augmented state)."""
        return np.array(self.fast.u_prev)

    @property
    def acting_moments(self) -> np.ndarray:
        """The estimated acting moments (U2, U3, U4), N m, at the next step (with the motor lag).

        Without lag: the last command. Not measured: the first-order lag run on the commands,
        ``M_act+ = alpha M_act + (1 - alpha) u`` with ``alpha = e^{-dt/tau}`` (exact for a command held over
        the step).
        """
        return np.array(self.fast.acting if self.fast._lag else self.fast.u_prev)

    # ---------------------------------------------------------------- the step

    def step(
        self,
        state: QuadState,
        euler_ref: np.ndarray | tuple[float, float, float],
        *,
        thrust: float,
        big_omega: float | None = None,
        yaw_rate: float | None = None,
        euler_ref_horizon: np.ndarray | None = None,
        euler_rate_ref_horizon: np.ndarray | None = None,
    ) -> tuple[np.ndarray, dict[str, Any]]:
        """One receding-horizon step: build the QP (20), solve it with DAQP, apply the first increment.

        The reference is one of three forms:

        * ``euler_ref`` alone: held over the horizon;
        * ``euler_ref`` and ``yaw_rate`` (the cascade's form): roll and pitch held, the yaw previewed as the
          ramp ``yaw + k Ts yaw_rate`` (k = 1..N) with the terminal rates ``(0, 0, yaw_rate)``; the same QP as
          the explicit horizon (tested), without building its arrays;
        * ``euler_ref_horizon`` (and optionally ``euler_rate_ref_horizon``): explicit rows for k = 1..N.

        Parameters
        ----------
        state
            Measured state (Euler angles rad, body rates rad/s).
        euler_ref
            (roll, pitch, yaw) reference, rad; ignored when ``euler_ref_horizon`` is given.
        thrust
            Commanded collective thrust U1, N.
        big_omega
            Signed rotor-speed sum of the motor speeds last commanded, rad/s; None: from the last moments.
        yaw_rate
            Reference yaw rate of the previewed ramp, rad/s (0: one reference held, no terminal rates); None:
            no ramp. Not together with the horizon arguments.
        euler_ref_horizon
            (M <= N, 3) references for k = 1..N, rad (the last one held).
        euler_rate_ref_horizon
            Reference Euler rates for k = 1..N, rad/s ((3,) or (M <= N, 3)); the one at N sets the terminal
            target. None: the backward difference of ``euler_ref_horizon`` at N (zero for a held reference).

        Returns
        -------
        moments
            (U2, U3, U4), N m, inside the constraint set (or clipped into it when the QP failed).
        info
            ``qp_status`` (DAQP exit flag; 0: exception or NaN), ``qp_status_text``, ``iterations`` (0: the
            unconstrained optimum was feasible, DAQP not called),
            ``fallback`` (bool), ``solve_time_s`` (build + solve, s), ``big_omega`` (rad/s),
            ``thrust_used`` (N, see :func:`moment_set`), ``active`` (number of active constraints).
        """
        t0 = time.perf_counter()
        if yaw_rate is not None:
            if euler_ref_horizon is not None or euler_rate_ref_horizon is not None:
                raise ValueError(
                    "yaw_rate previews euler_ref as a ramp: give it or a reference horizon, not both"
                )
            roll, pitch, yaw = euler_ref.tolist() if isinstance(euler_ref, np.ndarray) else euler_ref
            single = self.compiled_step
            if single is not None and big_omega is not None:
                thrust = float(thrust)
                if single(state.euler, state.omega, roll, pitch, yaw, yaw_rate, thrust, float(big_omega)):
                    return np.array(self._free_step(t0, thrust, float(big_omega), single)), self._info
                if single.constrained:  # the optimum violates a constraint: assemble the QP for DAQP
                    data = self._ramp(state, roll, pitch, yaw, yaw_rate, thrust, big_omega)
                    return np.array(self._advance(data, t0, constrained=True)), self._info
            data = self._ramp(state, roll, pitch, yaw, yaw_rate, float(thrust), big_omega)
        else:
            refs = euler_ref if euler_ref_horizon is None else euler_ref_horizon
            data = self.fast._assemble(state, refs, thrust, big_omega, euler_rate_ref_horizon)
        return np.array(self._advance(data, t0)), self._info

    def _ramp(
        self,
        state: QuadState,
        roll: float,
        pitch: float,
        yaw: float,
        yaw_rate: float,
        thrust: float,
        big_omega: float | None,
    ) -> StepData:
        """Assemble the QP of the ramp reference of :meth:`step` (angles rad, ``yaw_rate`` rad/s)."""
        wrap = wrap_angle
        psi = float(state.euler[2])
        if yaw_rate == 0.0:
            self.fast._y_ref_flat[:] = [roll, pitch, psi - wrap(psi - yaw)] * self.fast.horizon
            rates = None
        else:
            flat: list[float] = []
            pi, two_pi = math.pi, 2.0 * math.pi
            for t_k in self.fast._preview_times:  # wrap_angle inlined (the same expression): 4 calls a step
                flat += (roll, pitch, psi - ((psi - (t_k * yaw_rate + yaw) + pi) % two_pi - pi))
            self.fast._y_ref_flat[:] = flat
            rates = (0.0, 0.0, yaw_rate) if self.fast._trim_target else None
        return self.fast._assemble_at(state, self.fast._y_ref, rates, thrust, big_omega)

    def _free_step(self, t0: float, thrust: float, big_omega: float, single: SingleStep) -> tuple[float, ...]:
        """What :meth:`_advance` leaves after a compiled step whose unconstrained optimum was feasible."""
        self._dual_prev = None
        self._info = {
            "qp_status": 1,
            "qp_status_text": _DAQP_STATUS[1],
            "iterations": 0,
            "fallback": False,
            "solve_time_s": time.perf_counter() - t0,
            "big_omega": big_omega,
            "thrust_used": single.thrust_used(thrust),
            "active": 0,
        }
        return self.fast.u_prev

    def _advance(self, data: StepData, t0: float, constrained: bool = False) -> tuple[float, float, float]:
        """Solve the assembled QP, apply the first increment (or the fallback); set ``_info``.

        ``constrained``: the compiled step found the unconstrained optimum infeasible; straight to DAQP.
        """
        du, status, iterations, active = self._daqp(data[2], data[3]) if constrained else self._solve(data)
        if du is None:
            self.qp_infeasible_steps += 1
            u0, u1, u2 = self._fallback(self.fast._qp_data(data)).tolist()
        else:
            u0, u1, u2 = self.fast.u_prev
            u0, u1, u2 = u0 + du[0], u1 + du[1], u2 + du[2]
        self.fast.u_prev = (u0, u1, u2)
        if self.fast._lag:
            al = self._acting_alpha
            a0, a1, a2 = self.fast.acting
            self.fast.acting = (u0 + (a0 - u0) * al, u1 + (a1 - u1) * al, u2 + (a2 - u2) * al)
        self._info = {
            "qp_status": status,
            "qp_status_text": _DAQP_STATUS.get(status, "exception or non-finite data"),
            "iterations": iterations,
            "fallback": du is None,
            "solve_time_s": time.perf_counter() - t0,
            "big_omega": data[5],
            "thrust_used": data[4],
            "active": active,
        }
        return self.fast.u_prev

    def _solve(self, data: StepData) -> tuple[list[float] | None, int, int, int]:
        """The QP's first move: (du_0 or None on failure, exit flag, iterations, active constraints).

        The unconstrained minimiser first (:meth:`_unconstrained`): when it satisfies every constraint it is
        the QP's solution (a strictly convex QP), and DAQP is not called (exit flag 1, 0 iterations, 0
        active). Otherwise DAQP on the assembled QP.
        """
        du = self._unconstrained(data[2], data[3])
        if du is not None:
            self._dual_prev = None  # no active constraint: what DAQP's multipliers (all 0) would leave
            return du, 1, 0, 0
        return self._daqp(data[2], data[3])

    def _unconstrained(self, lower: tuple[float, ...], upper: tuple[float, ...]) -> list[float] | None:
        """``du_0`` of ``dU = -H^-1 f`` (Cholesky: LAPACK's dposv) if it meets every constraint, else None.

        The check is :meth:`FastQP._precompute_check`'s ``D z <= 0`` on every row of the QP (the du
        bounds and the motor/box rows over the horizon) in one product. A strictly convex QP's unconstrained
        minimiser that is feasible is its constrained minimiser, so the answer is DAQP's (which would find
        no violated row and stop at the same point; tested equal). Not positive definite, non-finite, or a
        row violated: None (DAQP decides).
        """
        _, x, info = _dposv(self.fast._hess_view, self.fast._lin)
        if info != 0:
            return None
        self.fast._check_du[:] = x  # x = H^-1 f = -dU (the check's dU columns are negated)
        u0, u1, u2 = self.fast.u_prev
        self.fast._check_tail[:] = (u0, u1, u2, 1.0, upper[0], lower[0])
        w = self.fast._check.dot(self.fast._check_z, out=self.fast._check_w)
        if not w[w.argmax()] <= 0.0:  # the largest row (argmax: the first NaN if any, which fails too)
            return None
        d0, d1, d2 = x[:3].tolist()
        return [-d0, -d1, -d2]

    def _daqp(
        self, lower: tuple[float, ...], upper: tuple[float, ...]
    ) -> tuple[list[float] | None, int, int, int]:
        """DAQP on the assembled QP: (first move du_0 or None on failure, exit flag, iterations, active)."""
        self.fast._write_bounds(lower, upper)
        self.fast._hess[...] = self.fast._hess_view  # DAQP reads H and f as contiguous buffers
        options: dict[str, Any] = {"iter_limit": self.fast.config.max_iter}
        if self._dual_prev is not None:
            options["dual_start"] = self._dual_prev
        try:
            x, _, status, info = daqp.solve(
                self.fast._hess,
                self.fast._lin,
                self.fast._a_ineq,
                self.fast._bounds_upper,
                self.fast._bounds_lower,
                self.fast._sense,
                **options,
            )
        except Exception:  # noqa: BLE001 - a solver failure must never stop the flight
            self._dual_prev = None
            return None, 0, 0, 0
        finite = math.isfinite(float(x.dot(x)))  # the whole of x: NaN data can leave du_0 finite
        if status < 1 or not finite:
            self._dual_prev = None
            return None, int(status) if finite else 0, int(info.get("iterations", 0)), 0
        lam = info["lam"]
        active = int(np.count_nonzero(lam))
        # receding-horizon shift of the multipliers (step k+1's become step k's) as the next warm start
        self._dual_prev = lam[self.fast._dual_shift] if (self.fast.config.warm_start and active) else None
        return x[:3].tolist(), int(status), int(info["iterations"]), active

    def _fallback(self, qp: QPData) -> np.ndarray:
        """Clipped unconstrained solution: ``du = -H^-1 f``, clipped to the du bounds, then into the set.

        Non-finite data (a NaN state) holds the previous moments instead. The result is always finite and
        inside ``input_bounds()`` and, for ``motors``, the motor-speed set at ``thrust_used``.
        """
        try:
            du = -np.linalg.solve(qp.H, qp.f)[:3]
        except (np.linalg.LinAlgError, ValueError):
            du = np.zeros(3)
        if not np.all(np.isfinite(du)):
            du = np.zeros(3)
        du = np.clip(du, qp.du_lower[:3], qp.du_upper[:3])
        u = np.clip(np.array(self.fast.u_prev) + du, -self.fast.moment_bound, self.fast.moment_bound)
        return self._into_moment_set(u, qp)

    def _into_moment_set(self, u: np.ndarray, qp: QPData) -> np.ndarray:
        """Scale u towards 0 (which is inside the set) until ``moment_lower <= T u <= moment_upper``."""
        rows = qp.moment_rows.shape[0]
        t_u = qp.moment_rows @ u
        scale = 1.0
        for value, lo, hi in zip(t_u, qp.moment_lower[:rows], qp.moment_upper[:rows], strict=True):
            if value > hi > 0.0:
                scale = min(scale, hi / value)
            elif value < lo < 0.0:
                scale = min(scale, lo / value)
        return u * scale


__all__ = ["AttitudeMPC"]
