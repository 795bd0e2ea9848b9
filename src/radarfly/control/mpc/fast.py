"""The fast path of the attitude MPC: the condensed QP (20) of one step, in persistent buffers.

:class:`FastQP` precomputes, once per controller, everything of the condensed QP (20) that does not depend
on the scheduling point: the series tables of the ZOH, the factors of the weights of the cost (19) (taken
from their one definition, :func:`radarfly.control.mpc.spec.cost_weights`), the gather indices that turn
the predicted states into ``[Gamma, free response]``, the constraint matrix and DAQP's bound buffers. Every
step, :meth:`FastQP.augmented_model` writes ``A~(sigma)`` of eq. (18) into a buffer and the assembly
condenses eqs. (18)-(19) at the measured state (references, trim target, bounds) into the buffers, with no
allocation; the numbers are those of the readable :func:`radarfly.control.mpc.spec.condensed_qp`, tested
equal to 1e-12. :meth:`FastQP.build_qp` copies them into a :class:`QPData`;
:class:`radarfly.control.mpc.AttitudeMPC` owns one and solves from its buffers directly.
"""

from __future__ import annotations

import math

import numpy as np

from radarfly.control.config import wrap_angle
from radarfly.control.mpc.config import MPCConfig
from radarfly.control.mpc.discretise import (
    SERIES_COEFFS,
    SERIES_MAX_ORDER,
    SERIES_NORM_LIMIT,
    discretise,
    dt_powers,
    lag_series_coefficients,
    phi_functions,
    series_order_lookup,
)
from radarfly.control.mpc.model import (
    ANGLES,
    N_INPUT,
    N_STATE,
    RATES,
    Mat3,
    inertia_terms,
    lagged_matrices,
    layout,
    motor_rows,
    rate_model_floats,
    signed_rotor_sum,
)
from radarfly.control.mpc.qp import QPData
from radarfly.control.mpc.spec import cost_weights
from radarfly.vehicle import QuadState, VehicleParams

_SQRT3 = math.sqrt(3.0)

#: The series rows reordered so that B~'s two blocks (the last two rows) come first, by the row count.
_B_FIRST = {4: [2, 3, 0, 1], 6: [4, 5, 0, 1, 2, 3]}


#: What :meth:`FastQP.assemble` returns beside its buffers: (y_ref, terminal offset, moment-row lower
#: and upper bounds, thrust_used, big_omega).
StepData = tuple[np.ndarray, np.ndarray, tuple[float, ...], tuple[float, ...], float, float]


class FastQP:
    """The condensed QP (20) of the attitude MPC: its constant buffers and the per-step assembly.

    Built from the controller's vehicle model ``params`` and its ``config`` (None: the ``"default"`` preset).
    """

    def __init__(self, params: VehicleParams, config: MPCConfig | None = None) -> None:
        self.params = params
        self.config = config or MPCConfig()
        self.config.check_vehicle(params)
        self.dt = float(self.config.dt)
        self.horizon = self.config.steps(params)
        self.moment_bound = params.input_bounds()[1][1:].copy()
        self.layout = layout(params)
        self.n_aug = self.layout.n_aug
        self._lag = self.layout.acting is not None
        self._inertia_c = inertia_terms(params)
        self._precompute_model()
        self.stage_weight, self.terminal_weight, self.du_weight = self.weights()
        self._precompute_qp()
        self.u_prev: tuple[float, float, float] = (0.0, 0.0, 0.0)
        """The moments (U2, U3, U4) applied at the last step, N m: the previous input of the augmented state
        (18) (set by :class:`radarfly.control.mpc.AttitudeMPC`)."""
        self.acting: tuple[float, float, float] = (0.0, 0.0, 0.0)
        """With the motor lag: the estimated acting moments, N m (the lag model run on the commands, set by
        :class:`radarfly.control.mpc.AttitudeMPC`); unused without lag."""

    def weights(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(Q 3x3 on outputs, terminal 9x9 on the augmented state, R 3x3 on du) of eq. (19).

        :func:`radarfly.control.mpc.spec.cost_weights` (the one definition of the cost) with this
        controller's ``A~`` at sigma = 0 for the Riccati terminal cost.
        """
        return cost_weights(self.config, self.params, self.augmented_model(np.zeros(3), np.zeros(3), 0.0))

    def _precompute_model(self) -> None:
        """Per-order series coefficients, the flat positions of the sigma-dependent blocks of A~, buffers.

        The per-step model lives in persistent buffers (no allocation per step): ``_powers`` holds
        ``X^0..X^K`` (``X = M dt``) followed by ``X^0 B..X^K B``, and one product with ``_series[K]``
        (4 x 2(K+1)) gives the four blocks ``phi1, phi0, phi2 B, phi1 B`` of A~ at once.
        """
        h = self.dt
        self._series: list[np.ndarray] = []
        lag_rows = self._lag_series() if self._lag else None
        if self.config.discretisation == "zoh":
            c = SERIES_COEFFS * dt_powers(h)  # rows j = 0, 1, 2: h^j / (k + j)!
            for order in range(SERIES_MAX_ORDER + 1):
                s = np.zeros((4, 2 * (order + 1)))
                s[0, : order + 1] = c[1, : order + 1]  # phi1 = h sum X^k / (k+1)!
                s[1, : order + 1] = c[0, : order + 1]  # phi0 = sum X^k / k!
                s[2, order + 1 :] = c[2, : order + 1]  # phi2 B = h^2 sum X^k B / (k+2)!
                s[3, order + 1 :] = c[1, : order + 1]  # phi1 B
                if lag_rows is not None:  # rows E_ang, E_rate, phi2 B - E_ang, phi1 B - E_rate
                    e = np.zeros((2, 2 * (order + 1)))
                    e[:, order + 1 :] = lag_rows[:, : order + 1]
                    s = np.vstack([s[:2], e, s[2:] - e])
                self._series.append(s[_B_FIRST[s.shape[0]]])
        else:  # forward Euler (17) on the powers (I, X): phi1 = h I, phi0 = I + X, phi2 = 0
            euler = [[h, 0.0, 0.0, 0.0], [1.0, 1.0, 0.0, 0.0], [0.0] * 4, [0.0, 0.0, h, 0.0]]
            if lag_rows is not None:  # Euler of the lagged model: the rates see the acting moment only
                euler = euler[:2] + [[0.0] * 4, [0.0, 0.0, h, 0.0], [0.0] * 4, [0.0] * 4]
            self._series.append(np.array(euler)[_B_FIRST[len(euler)]])
        ixx, iyy, izz = (float(v) for v in self.params.inertia)
        self._inv_inertia = (1.0 / ixx, 1.0 / iyy, 1.0 / izz)
        self._inertia = tuple(float(v) for v in self.params.inertia)
        self._trim_target = self.config.terminal_target == "trim"
        self._exact = self.config.kinematics == "exact"
        self._zoh = self.config.discretisation == "zoh"
        self._powers = np.zeros((2 * (SERIES_MAX_ORDER + 1), 9))
        self._powers[0] = np.eye(3).reshape(-1)
        self._powers3 = self._powers.reshape(-1, 3, 3)
        self._powers_rows = self._powers.reshape(-1, 3)
        self._b_r = np.zeros((3, 3))
        self._b_flat = self._b_r.reshape(-1)
        self._discrete_plans()
        n_aug, lay, n = self.n_aug, self.layout, self.horizon
        # one buffer: the powers A~, A~^2, ..., A~^N (A~, the current step's, first), then the prediction
        # Z_k = A~^k [B~, x~0] (n_aug x 4 each, k = 0..N) and a trailing 0 (the upper blocks of Gamma)
        width = N_INPUT + 1
        n_pow, z_size = n * n_aug * n_aug, (n + 1) * n_aug * width
        self._model_buffer = np.zeros(n_pow + z_size + 1)
        self._a_pows = self._model_buffer[:n_pow].reshape(n, n_aug, n_aug)
        self._a_aug = self._a_pows[0]  # the blocks below are overwritten per step
        self._a_aug[...] = np.eye(n_aug)
        self._a_aug_flat = self._a_aug.reshape(-1)
        self._z_buffer = self._model_buffer[n_pow:]
        self._z = self._z_buffer[:z_size].reshape(n + 1, n_aug, width)
        self._z0_b = self._z[0, :, :N_INPUT]
        self._a_aug_b = self._a_aug[:, n_aug - N_INPUT :]  # B~ of the A~ buffer (a view)
        self._x0 = self._z[0, :, N_INPUT]
        # A~^(k+1..k+m) = A~^(1..m) A~^k: the powers by doubling, one stacked product each, then all
        # Z_1..Z_N = [A~; ...; A~^N] Z_0 in one product
        self._pow_steps = []
        have = 1
        while have < n:
            m = min(have, n - have)
            src = self._a_pows[:m].reshape(m * n_aug, n_aug)
            out = self._a_pows[have : have + m].reshape(m * n_aug, n_aug)
            self._pow_steps.append((src, self._a_pows[have - 1], out))
            have += m
        self._pows_stacked = self._a_pows.reshape(n * n_aug, n_aug)
        self._z_next = self._z[1:].reshape(n * n_aug, width)
        # the sigma-dependent blocks (B~'s first: the series rows are in that order), their flat positions in
        # A~; B~'s two blocks again at their place in Z_0 (np.put repeats the values: the first ones go there)
        columns = [lay.inputs, lay.inputs, RATES, RATES]
        columns += [lay.acting, lay.acting] if lay.acting is not None else []
        blocks = list(zip([ANGLES, RATES] * (len(columns) // 2), columns, strict=True))
        a_index = [(rows[:, None] * n_aug + cols[None, :]).ravel() for rows, cols in blocks]
        z0_index = [
            n_pow + (rows[:, None] * width + np.arange(N_INPUT)[None, :]).ravel() for rows in (ANGLES, RATES)
        ]
        self._a_flat_index = np.concatenate(a_index)
        self._put_index = np.concatenate(a_index + z0_index)
        if lay.acting is not None:  # the lag block, sigma-independent: M_act+ = alpha M_act + (1-alpha) u
            self._a_aug[lay.acting, lay.acting] = self._lag_alpha
            self._a_aug[lay.acting, lay.inputs] = 1.0 - self._lag_alpha
        self._z0_b[...] = self._a_aug_b  # the sigma-independent part of B~ (I on the inputs, the lag's)

    def _lag_series(self) -> np.ndarray:
        """The rows (2, K+1) of E_ang, E_rate on ``X^k B`` (:func:`lag_series_coefficients`); sets alpha.

        Forward Euler: ``alpha = 1 - dt/tau`` (the rows are then set by :meth:`_precompute_model`).
        """
        c_ang, c_rate, alpha = lag_series_coefficients(self.dt, self.layout.tau)
        self._lag_alpha = alpha if self.config.discretisation == "zoh" else 1.0 - self.dt / self.layout.tau
        return np.vstack([c_ang, c_rate])

    def _precompute_qp(self) -> None:
        """Everything of the QP that does not depend on sigma: weight factors, gathers, constraint rows.

        ``H = E' E`` and ``f = E' e0`` with ``E = [sqrt(2) W^(1/2) Gamma; (2 R_bar)^(1/2)]`` and
        ``e0 = [sqrt(2) W^(1/2) (free response - reference); 0]``: the second block of E is constant, so the
        per-step work is one product ``W^(1/2) [Gamma, free]`` (its weighed rows) into the top rows and one
        product ``[E, e0]' [E, e0]``, which holds H and f.
        """
        n = self.horizon
        # rows k = 1..N-1 pick sqrt(Q) y_k, the last block is P^(1/2) x~_N of the terminal cost
        n_aug = self.n_aug
        stage = _weight_sqrt(self.stage_weight) @ self.layout.output
        term_sqrt = _psd_sqrt(self.terminal_weight)
        rows = stage.shape[0]
        w_sqrt = np.zeros((rows * (n - 1) + term_sqrt.shape[0], n_aug * n))
        for k in range(n - 1):
            w_sqrt[rows * k : rows * (k + 1), n_aug * k : n_aug * (k + 1)] = stage
        w_sqrt[rows * (n - 1) :, n_aug * (n - 1) :] = term_sqrt
        self._w_sqrt = math.sqrt(2.0) * w_sqrt
        self._r_bar2 = 2.0 * np.kron(np.eye(n), self.du_weight)
        n_w, n_du = self._w_sqrt.shape[0], 3 * n
        self._ef = np.zeros((n_w + n_du, n_du + 1))
        self._ef[n_w:, :n_du] = _psd_sqrt(self._r_bar2)
        self._ef_top = self._ef[:n_w]
        self._ef_t = self._ef.T
        # [E, e0]' [E, e0] = [[H, f], [f', e0' e0]] in one product: H its leading block (a view, copied into
        # the contiguous _hess when DAQP or a QPData needs it), f its last row (contiguous)
        self._hf = np.zeros((n_du + 1, n_du + 1))
        self._hess_view = self._hf[:n_du, :n_du]
        self._lin = self._hf[n_du, :n_du]
        self._hess = np.zeros((n_du, n_du))
        self._precompute_gathers()
        self._precompute_constraints()

    def _precompute_constraints(self) -> None:
        """Constant constraint matrix, bound buffers, DAQP's sense array and the warm-start shift."""
        n = self.horizon
        # absolute inputs u_k = u_prev + sum_{j<=k} du_j: constraint matrix kron(L, T), sigma-independent
        rows = motor_rows(self.params) if self.config.moment_constraint == "motors" else np.eye(3)
        self.moment_rows = rows
        self._n_rows = rows.shape[0]
        self._motors = self.config.moment_constraint == "motors"
        self._box = tuple(float(v) for v in self.moment_bound)
        self._box_lower = tuple(-v for v in self._box)
        self._rows_floats = [tuple(float(v) for v in row) for row in rows]  # the rows T in floats
        # moment_set's constants: clamp range of a = U1/(4 ct), 4 ct, the squared-speed bounds, their span
        lo2, hi2 = self.params.omega_min**2, self.params.omega_max**2
        span = hi2 - lo2
        reserve = self.config.reserve(self.params)
        four_ct = 4.0 * self.params.ct
        self._motor_set = (lo2 + reserve * span, hi2 - reserve * span, four_ct, lo2, hi2, span)
        self._a_ineq = np.ascontiguousarray(np.kron(np.tril(np.ones((n, n))), rows))
        cfg_du = self.config.du_max
        du_max = 2.0 * self.moment_bound if cfg_du is None else np.asarray(cfg_du, dtype=float)
        self._n_du = 3 * n
        n_rows = rows.shape[0]
        self._bounds_upper = np.concatenate([np.tile(du_max, n), np.zeros(n * n_rows)])
        self._bounds_lower = -self._bounds_upper
        self._upper_rows = self._bounds_upper[3 * n :].reshape(n, n_rows)
        self._lower_rows = self._bounds_lower[3 * n :].reshape(n, n_rows)
        self._sense = np.zeros(3 * n + self._a_ineq.shape[0], dtype=np.int32)
        self._precompute_check(du_max)
        shift = np.minimum(np.arange(n) + 1, n - 1)
        self._dual_shift = np.concatenate(
            [
                (3 * shift[:, None] + np.arange(3)).ravel(),
                3 * n + (n_rows * shift[:, None] + np.arange(n_rows)).ravel(),
            ]
        )

    def _precompute_check(self, du_max: np.ndarray) -> None:
        """The feasibility check of the unconstrained optimum: every row of the QP as ``D z <= 0``.

        ``z = [-dU (3N); u_prev (3); 1; hi; lo]`` (``hi``, ``lo`` the motor-speed set's bounds of this step,
        the same on every row; 0 for ``box``, whose bounds are constants in the ``1`` column). The rows:
        ``dU - du_max``, ``-dU - du_max``, ``A dU + T u_prev - upper``, ``lower - A dU - T u_prev`` (the
        bounds of :meth:`FastQP._write_bounds` with ``T u_prev`` moved to the left).
        """
        n, n_du, rows = self.horizon, self._n_du, self.moment_rows
        m = self._a_ineq.shape[0]
        tiled = np.kron(np.ones((n, 1)), rows)  # T u_prev on every step
        d = np.zeros((2 * (n_du + m), n_du + 6))
        eye, du = np.eye(n_du), np.tile(du_max, n)
        d[:n_du, :n_du], d[n_du : 2 * n_du, :n_du] = eye, -eye
        d[: 2 * n_du, n_du + 3] = -np.concatenate([du, du])
        top = 2 * n_du
        d[top : top + m, :n_du], d[top : top + m, n_du : n_du + 3] = self._a_ineq, tiled
        d[top + m :, :n_du], d[top + m :, n_du : n_du + 3] = -self._a_ineq, -tiled
        if self._motors:
            d[top : top + m, n_du + 4] = -1.0
            d[top + m :, n_du + 5] = 1.0
        else:
            box = np.tile(self.moment_bound, n)
            d[top : top + m, n_du + 3] = -box
            d[top + m :, n_du + 3] = -box
        d[:, :n_du] *= -1.0  # z holds H^-1 f = -dU (dposv's solution, copied as it is)
        self._check = d
        self._check_z = np.zeros(n_du + 6)
        self._check_du, self._check_tail = self._check_z[:n_du], self._check_z[n_du:]
        self._check_w = np.zeros(d.shape[0])

    def _precompute_gathers(self) -> None:
        """One flat gather from the prediction buffer into the weighed rows of ``[Gamma, free response]``.

        The buffer holds ``Z_k = A~^k [B~, x~0]``, k = 0..N (9 x 4 each), and one trailing 0 for the upper
        blocks of Gamma. Block (k, j) of Gamma (prediction k+1, increment j) is ``A~^(k-j) B~`` for k >= j,
        else 0; the last column is the free response ``A~^(k+1) x~0``.
        """
        n = self.horizon
        n_aug = self.n_aug
        width = N_INPUT + 1
        size = (n + 1) * n_aug * width  # the z buffer (of _precompute_model) and its trailing 0
        self._y_ref = np.zeros((n, 3))  # the output references of the current step
        self._preview_times = (self.dt * np.arange(1, n + 1)).tolist()  # t_k = k Ts, s
        self._y_ref_flat = self._y_ref.reshape(-1)
        row_blk, col_blk = np.meshgrid(np.arange(n), np.arange(n), indexing="ij")
        k_idx, j_idx = np.repeat(row_blk, n_aug, 0), np.repeat(col_blk, n_aug, 0)
        k_idx, j_idx = np.repeat(k_idx, N_INPUT, 1), np.repeat(j_idx, N_INPUT, 1)
        a_idx = np.tile(np.arange(n_aug)[:, None], (n, 3 * n))
        b_idx = np.tile(np.arange(N_INPUT)[None, :], (n_aug * n, n))
        flat = ((k_idx - j_idx) * n_aug + a_idx) * width + b_idx
        gamma_index = np.where(k_idx >= j_idx, flat, size)
        steps = np.arange(1, n + 1)[:, None]
        free_index = ((steps * n_aug + np.arange(n_aug)) * width + N_INPUT).reshape(-1, 1)
        # only the rows of the prediction that the cost weighs: those with a weight (the angles of the stage
        # steps) and the last block (the terminal cost); the columns of W^(1/2) dropped with the others are
        # zero, so the product is the same
        ref_rows = (n_aug * np.arange(n)[:, None] + ANGLES[None, :]).ravel()
        weighed = np.flatnonzero(np.any(self._w_sqrt != 0.0, axis=0))
        keep = np.union1d(np.union1d(weighed, ref_rows), n_aug * (n - 1) + np.arange(n_aug))
        self._w_sqrt = np.ascontiguousarray(self._w_sqrt[:, keep])
        self._gather_index = np.hstack([gamma_index, free_index])[keep]
        self._gathered = np.zeros(self._gather_index.shape)
        # the free-response column (a strided view) and what is subtracted from it: the references on the
        # angles of every step, the terminal target on the last block (the last rows), 0 elsewhere (exact)
        self._free_col = self._gathered[:, 3 * n]
        self._x_ref = np.zeros(keep.shape[0])
        self._ref_index = np.searchsorted(keep, ref_rows)
        self._terminal = self._x_ref[keep.shape[0] - n_aug :]
        self._target_set = False  # a terminal target is in _terminal (cleared when a step has none)
        # the terminal offset of a reference without rates: no rates, no trim moments (read-only zeros)
        self._no_offset = np.zeros(n_aug)
        self._no_offset.flags.writeable = False

    # ---------------------------------------------------------------- model (sigma-dependent, per step)

    def augmented_model(self, euler: np.ndarray, body_rates: np.ndarray, big_omega: float) -> np.ndarray:
        """Discrete augmented ``A~(sigma)`` (9x9) of eq. (18) at sigma = (phi, theta, p, q, r, Omega).

        ``B~ = A~[:, 6:9]``. Arguments as :func:`rate_model` (rad, rad/s).
        """
        p, q, r = (float(v) for v in body_rates)
        _, m, b_r = self._model(float(euler[0]), float(euler[1]), p, q, r, float(big_omega))
        return self._discrete(m, b_r).copy()

    def _model(
        self, phi: float, theta: float, p: float, q: float, r: float, big_omega: float
    ) -> tuple[tuple[float, float, float], Mat3, Mat3]:
        """(Euler rates, M, B) of :func:`rate_model` in floats with this controller's constants."""
        return rate_model_floats(
            phi, theta, p, q, r, big_omega, self._inertia_c, self._inv_inertia, self._exact
        )

    def _discrete(self, m: Mat3, b_r: Mat3) -> np.ndarray:
        """Discretise M, B (row-major floats) into ``A~ = [[Ad, Bd], [0, I]]`` of eq. (18), in place.

        ``Ad = [[I, phi1], [0, phi0]]``, ``Bd = [[phi2 B], [phi1 B]]`` in (angles, rates) blocks.
        ZOH: the phi-functions of ``X = M dt`` by the truncated series of :func:`phi_functions` (order
        from :func:`series_order` on the bound ``||X||_1 <= sqrt(3) ||X||_F``, scipy's expm above the
        norm limit); forward Euler: ``phi0 = I + X``, ``phi1 = dt I``, ``phi2 = 0``. Returns the
        controller's A~ buffer (valid until the next call; copy to keep it).
        """
        h = self.dt
        x = [v * h for v in m]
        order = 1
        if self._zoh:
            norm = _SQRT3 * math.hypot(*x)  # sqrt(3) ||X||_F
            if not norm <= SERIES_NORM_LIMIT:  # also NaN: expm carries it into A~ (the QP then fails)
                return self._discrete_expm(m, b_r)
            order = series_order_lookup(norm)
        x_steps, b_src, b_out, series, powers = self._plans[order]
        self._powers[1] = x
        # X^k by doubling: [X^(k+1); ...; X^(k+m)] = [X; ...; X^m] X^k in one product of the stacked rows
        # (the powers of X commute); ndarray.dot(out=) is np.dot's BLAS call without its dispatch
        for src, power, out in x_steps:
            src.dot(power, out=out)
        self._b_flat[:] = b_r
        b_src.dot(self._b_r, out=b_out)  # X^k B for k = 0..K: the stacked powers (3(K+1), 3) times B
        self._model_buffer.put(self._put_index, series.dot(powers))  # into A~ and Z_0
        return self._a_aug

    def _discrete_plans(self) -> None:
        """Per series order K, the views :meth:`_discrete` multiplies (no slicing per step).

        ``(doubling steps (rows, X^k, out), X^0..X^K rows, X^0 B..X^K B rows, series, X^0..X^K B)``.
        """
        rows, powers3 = self._powers_rows, self._powers3
        self._plans = []
        for order in range(SERIES_MAX_ORDER + 1 if self._zoh else 2):
            steps, k = [], 1
            while k < order:
                m = min(k, order - k)
                steps.append((rows[3 : 3 * m + 3], powers3[k], rows[3 * k + 3 : 3 * (k + m) + 3]))
                k += m
            series = self._series[order if self._zoh else 0]
            b_src, b_out = rows[: 3 * order + 3], rows[3 * order + 3 : 6 * order + 6]
            self._plans.append((steps, b_src, b_out, series, self._powers[: 2 * order + 2]))

    def _discrete_expm(self, m: Mat3, b_r: Mat3) -> np.ndarray:
        """Large ``||M dt||``: the same blocks from scipy's expm (scaling and squaring)."""
        b_mat = np.array(b_r).reshape(3, 3)
        if self._lag:  # the lagged model (9 states + the command) through scipy's expm, as the spec
            a = np.zeros((N_STATE, N_STATE))
            a[ANGLES, RATES] = 1.0
            a[np.ix_(RATES, RATES)] = np.array(m).reshape(3, 3)
            b = np.zeros((N_STATE, N_INPUT))
            b[RATES] = b_mat
            a_d, b_d = discretise(*lagged_matrices(a, b, self.layout.tau), self.dt)
            self._a_aug[: a_d.shape[0], : a_d.shape[0]] = a_d
            self._a_aug[: a_d.shape[0], a_d.shape[0] :] = b_d
        else:
            phi0, phi1, phi2 = phi_functions(np.array(m).reshape(3, 3), self.dt)
            blocks = [(phi2 @ b_mat).ravel(), (phi1 @ b_mat).ravel(), phi1.ravel(), phi0.ravel()]
            self._a_aug_flat[self._a_flat_index] = np.concatenate(blocks)
        self._z0_b[...] = self._a_aug_b
        return self._a_aug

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
            big_omega = signed_rotor_sum(self.params, thrust, self.u_prev)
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
            (phi, d0, theta, d1, psi, d2, *self.acting, *self.u_prev)
            if self._lag
            else (phi, d0, theta, d1, psi, d2, *self.u_prev)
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
        u0, u1, u2 = self.u_prev
        offsets = [r0 * u0 + r1 * u1 + r2 * u2 for r0, r1, r2 in self._rows_floats]
        # one row per step of the horizon (views of the bounds' row blocks): the rows broadcast over N
        self._upper_rows[:] = [b - o for b, o in zip(upper, offsets, strict=True)]
        self._lower_rows[:] = [b - o for b, o in zip(lower, offsets, strict=True)]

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


def _psd_sqrt(w: np.ndarray) -> np.ndarray:
    """Factor a symmetric positive semi-definite w as ``L' L`` (rows of zero weight dropped)."""
    vals, vecs = np.linalg.eigh(0.5 * (w + w.T))
    keep = vals > 1e-12 * max(float(vals.max()), 1e-300)
    return (vecs[:, keep] * np.sqrt(vals[keep])).T


def _weight_sqrt(w: np.ndarray) -> np.ndarray:
    """``L`` with ``L' L = w``: ``diag(sqrt(w_ii))`` for a diagonal w (all rows kept), else by eigh."""
    if np.count_nonzero(w - np.diag(np.diag(w))) == 0:
        return np.diag(np.sqrt(np.diag(w)))
    return _psd_sqrt(w)


__all__ = ["FastQP", "StepData"]
