"""The sigma-independent part of the fast MPC path and its per-step discrete model, in persistent buffers.

:class:`FastSetup` precomputes, once per controller, everything of the condensed QP (20) that does not depend
on the scheduling point: the series tables of the ZOH, the factors of the weights of the cost (19) (taken
from their one definition, :func:`radarfly.control.mpc.spec.cost_weights`), the gather indices that turn
the predicted states into ``[Gamma, free response]``, the constraint matrix and DAQP's bound buffers. Its
:meth:`FastSetup.augmented_model` writes ``A~(sigma)`` of eq. (18) into a buffer every step (no allocation).
:class:`radarfly.control.mpc.fast.FastQP` condenses from these buffers; the readable twin of all of it is
:mod:`radarfly.control.mpc.spec`.
"""

from __future__ import annotations

import math

import numpy as np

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
)
from radarfly.control.mpc.spec import cost_weights
from radarfly.vehicle import VehicleParams

_SQRT3 = math.sqrt(3.0)

#: The series rows reordered so that B~'s two blocks (the last two rows) come first, by the row count.
_B_FIRST = {4: [2, 3, 0, 1], 6: [4, 5, 0, 1, 2, 3]}


class FastSetup:
    """The constant buffers of the fast path and the per-step ``A~(sigma)`` (base of :class:`AttitudeMPC`).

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


__all__ = ["FastSetup"]
