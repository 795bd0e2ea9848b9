"""The readable reference of the attitude MPC's QP: eqs. (17)-(20) of the paper, condensed in plain numpy.

Every matrix of the condensing is built here explicitly, in the paper's order (see section 4 of
``docs/attitude_mpc.md``):

1. the state ``x = [phi, phi', theta, theta', psi, psi']`` and the LPV model ``A(sigma)``, ``B(sigma)`` of
   eq. (17) at the measured ``sigma``, discretised over Ts (ZOH by scipy's expm, or forward Euler);
2. the augmented model of eq. (18): ``x~ = [x; u_{k-1}]``, ``x~_{k+1} = A~ x~_k + B~ du_k``;
3. the prediction over N steps, ``X = Phi x~0 + Gamma dU``;
4. the cost (19), ``J = (X - X_ref)' W (X - X_ref) + dU' R_bar dU``;
5. the condensed QP (20), ``min 1/2 dU' H dU + f' dU`` with ``H = 2 (Gamma' W Gamma + R_bar)``,
   ``f = 2 Gamma' W (Phi x~0 - X_ref)``, subject to the increment bounds and the moment set of every
   predicted input.

The fast per-step path (:class:`radarfly.control.mpc.AttitudeMPC`) writes the same numbers into
preallocated buffers; ``tests/test_mpc_spec.py`` asserts both equal to 1e-12 on the states of a recorded
cascade flight. **The cost (19) is defined once, in** :func:`cost_weights`: the fast path takes its Q, P, R
from it, so changing the cost means editing that function only (the equality test then still holds).
"""

from __future__ import annotations

import daqp
import numpy as np
import scipy.linalg

from radarfly.control.mpc.config import MPCConfig
from radarfly.control.mpc.discretise import discretise
from radarfly.control.mpc.model import (
    ANGLES,
    N_INPUT,
    RATES,
    lagged_matrices,
    layout,
    lpv_matrices,
    moment_set,
    motor_rows,
    rate_model,
)
from radarfly.control.mpc.qp import QPData
from radarfly.vehicle import QuadState, VehicleParams


def cost_weights(
    config: MPCConfig, params: VehicleParams, a_aug_level: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The weights of the cost (19): ``(Q 3x3 on the outputs, P 9x9 terminal on x~_N, R 3x3 on du)``.

    THE one definition of the cost, used by this spec and by the fast path alike.

    ``vehicle`` scaling: ``Q = diag(q)`` (per rad^2), ``R = diag(r_i (tau_i/dt)^2 / Umax_i^2)`` with
    ``tau_i = sqrt(I_i / Umax_i)`` (s) and ``Umax`` from ``input_bounds()``: an increment is measured
    against the change of moment that sweeps the full bound in one attitude time constant, so the same
    q, r give the same closed-loop shape (bandwidth ~ 1/tau) on any airframe and at any dt.
    Terminal: ``C' diag(s) C``, or for ``s=None`` the solution P of the discrete algebraic Riccati
    equation (scipy ``solve_discrete_are``) of the augmented model (18) at sigma = 0 with stage cost
    ``C' Q C`` and ``R``: the infinite-horizon cost-to-go from step N.

    Parameters
    ----------
    config, params
        The settings and the controller's vehicle model.
    a_aug_level
        The augmented ``A~`` (9x9) of eq. (18) at sigma = 0 (level, no rates, Omega = 0), for the Riccati
        terminal cost: the caller's own discretisation (the fast path passes its series, the spec scipy's
        expm; they agree to the unit roundoff).
    """
    moment_bound = params.input_bounds()[1][1:]
    q = np.diag(np.asarray(config.q, dtype=float))
    r = np.asarray(config.r, dtype=float)
    if config.weight_scaling == "vehicle":
        tau = np.sqrt(params.inertia / moment_bound)
        r = r * (tau / config.dt) ** 2 / moment_bound**2
    r_mat = np.diag(r)
    lay = layout(params)
    c_out = lay.output
    if config.s is not None:
        return q, c_out.T @ np.diag(np.asarray(config.s, dtype=float)) @ c_out, r_mat
    terminal = riccati(a_aug_level, a_aug_level[:, lay.inputs], c_out.T @ q @ c_out, r_mat)
    return q, 0.5 * (terminal + terminal.T), r_mat


#: Solutions of :func:`riccati` by the bytes of their inputs (controllers of one airframe share them).
_RICCATI: dict[bytes, np.ndarray] = {}
_RICCATI_MAX = 256


def riccati(a: np.ndarray, b: np.ndarray, q: np.ndarray, r: np.ndarray) -> np.ndarray:
    """The solution of scipy's ``solve_discrete_are(a, b, q, r)``, remembered for the inputs it has seen.

    Returns a copy. The same inputs give the same solution bit for bit, so a campaign's controllers of one
    airframe and settings solve it once (it is most of a cascade's construction).
    """
    arrays = [np.ascontiguousarray(x, dtype=float) for x in (a, b, q, r)]
    key = repr([x.shape for x in arrays]).encode() + b"".join(x.tobytes() for x in arrays)
    p = _RICCATI.get(key)
    if p is None:
        p = scipy.linalg.solve_discrete_are(*arrays)
        if len(_RICCATI) < _RICCATI_MAX:
            _RICCATI[key] = p
    return np.array(p)


def augmented_model(
    euler: np.ndarray, body_rates: np.ndarray, big_omega: float, params: VehicleParams, config: MPCConfig
) -> np.ndarray:
    """``A~(sigma)`` (9x9) of eq. (18) from eq. (17) discretised over Ts: ``[[Ad, Bd], [0, I]]``.

    ``x~_{k+1} = A~ x~_k + B~ du_k`` with ``B~ = [Bd; I]`` (the last three columns of A~), because
    ``u_k = u_{k-1} + du_k``. sigma = (phi, theta, p, q, r, Omega) in rad, rad/s. With the motor lag
    (``params.motor_tau > 0``) the model discretised is :func:`lagged_matrices` (12x12 A~: the acting
    moments between x and ``u_{k-1}``).
    """
    a, b = lpv_matrices(euler, body_rates, big_omega, params, config.kinematics)  # eq. (17)
    lay = layout(params)
    if lay.acting is not None:  # the acting moments as states (motor lag), the command as input
        a, b = lagged_matrices(a, b, lay.tau)
    n = a.shape[0]
    a_d, b_d = discretise(a, b, config.dt, config.discretisation)
    a_aug = np.eye(lay.n_aug)
    a_aug[:n, :n] = a_d
    a_aug[:n, n:] = b_d
    return a_aug


def prediction_matrices(a_aug: np.ndarray, horizon: int) -> tuple[np.ndarray, np.ndarray]:
    """``(Phi (9N, 9), Gamma (9N, 3N))`` with ``[x~_1; ...; x~_N] = Phi x~0 + Gamma dU``: eq. (18) rolled out.

    Block k of Phi is ``A~^k``; block (k, j) of Gamma is ``A~^(k-1-j) B~`` for j < k, else 0 (k = 1..N,
    j = 0..N-1).
    """
    n_aug = a_aug.shape[0]
    b_aug = a_aug[:, n_aug - N_INPUT :]
    powers = [np.eye(n_aug)]
    for _ in range(horizon):
        powers.append(powers[-1] @ a_aug)
    phi = np.vstack(powers[1:])
    gamma = np.zeros((n_aug * horizon, N_INPUT * horizon))
    for k in range(1, horizon + 1):
        for j in range(k):
            gamma[n_aug * (k - 1) : n_aug * k, N_INPUT * j : N_INPUT * (j + 1)] = powers[k - 1 - j] @ b_aug
    return phi, gamma


def stacked_weights(
    q: np.ndarray, terminal: np.ndarray, r: np.ndarray, horizon: int
) -> tuple[np.ndarray, np.ndarray]:
    """``(W (9N, 9N), R_bar (3N, 3N))`` of the cost (19) written on the stacked prediction.

    ``J = sum_{k=1}^{N-1} (C x~_k - r_k)' Q (C x~_k - r_k) + (x~_N - x~_ref)' P (x~_N - x~_ref)
    + sum_{k=0}^{N-1} du_k' R du_k = (X - X_ref)' W (X - X_ref) + dU' R_bar dU``: W is block-diagonal with
    ``C' Q C`` for k < N and P at k = N, ``R_bar = I_N (x) R``.
    """
    n_aug = terminal.shape[0]
    output = np.zeros((3, n_aug))
    output[[0, 1, 2], ANGLES] = 1.0
    stage = output.T @ q @ output
    w = scipy.linalg.block_diag(*([stage] * (horizon - 1)), terminal)
    return w, np.kron(np.eye(horizon), r)


def trim_moments(
    euler: np.ndarray,
    body_rates: np.ndarray,
    big_omega: float,
    rates_ref: np.ndarray,
    params: VehicleParams,
    config: MPCConfig,
) -> np.ndarray:
    """``u_ss`` (N m) with ``M(sigma) eta'_r + B(sigma) u_ss = 0``: the moments that hold the rates eta'_r.

    The trim trajectory ``angles = r_N + eta'_r t``, ``eta' = eta'_r`` solves the frozen model (17) with these
    moments (section 4.1 of ``docs/attitude_mpc.md``).
    """
    _, m, b = rate_model(euler, body_rates, big_omega, params, config.kinematics)
    return -np.linalg.solve(b, m @ np.asarray(rates_ref, dtype=float))


def reference_trajectory(y_ref: np.ndarray, terminal_offset: np.ndarray) -> np.ndarray:
    """``X_ref`` (9N,): the output references ``r_k`` on the angles of every step, plus the terminal offset.

    The last block (the terminal cost's target) is ``[r_N angles, eta'_r, u_ss]``: ``terminal_offset`` holds
    its rates and moments (zeros for a reference without rates).
    """
    horizon = y_ref.shape[0]
    x_ref = np.zeros((horizon, terminal_offset.shape[0]))
    x_ref[:, ANGLES] = y_ref
    x_ref[-1] += terminal_offset
    return x_ref.reshape(-1)


def condensed_qp(
    state: QuadState,
    y_ref: np.ndarray,
    rates_ref: np.ndarray | None,
    u_prev: np.ndarray,
    thrust: float,
    big_omega: float,
    params: VehicleParams,
    config: MPCConfig,
    weights: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None,
    acting: np.ndarray | None = None,
) -> QPData:
    """The QP (20) of one step, built as the paper writes it.

    Parameters
    ----------
    state
        The measured QuadState; its Euler angles (rad) and body rates (rad/s) are the scheduling point.
    y_ref
        Output references (roll, pitch, yaw) for k = 1..N, (N, 3) rad, yaw already next to the measured yaw.
    rates_ref
        Reference Euler rates at step N (3,), rad/s, for the trim target of the terminal cost; None: none.
    u_prev
        The moments applied at the previous step (U2, U3, U4), N m.
    thrust
        Commanded collective thrust U1, N (sets the motor-speed set of the moments).
    big_omega
        Signed rotor-speed sum, rad/s (the gyroscopic scheduling variable).
    params, config
        The controller's vehicle model and settings.
    weights
        ``cost_weights(config, params, augmented_model at sigma = 0)`` if already computed (they do not
        depend on the step); None: computed here.
    acting
        With the motor lag: the estimated acting moments (3,), N m (the controller runs the lag model on its
        commands); None: ``u_prev`` (at rest). Ignored without lag.
    """
    n = config.steps(params)
    euler, body_rates = np.asarray(state.euler, dtype=float), np.asarray(state.omega, dtype=float)
    # eq. (17) at sigma, discretised, augmented (18); the cost's weights (19) from their one definition
    eta_dot, _, _ = rate_model(euler, body_rates, big_omega, params, config.kinematics)
    a_aug = augmented_model(euler, body_rates, big_omega, params, config)
    if weights is None:
        weights = cost_weights(config, params, augmented_model(np.zeros(3), np.zeros(3), 0.0, params, config))
    q, terminal, r = weights
    lay = layout(params)
    x0 = np.zeros(lay.n_aug)
    x0[ANGLES], x0[RATES], x0[lay.inputs] = euler, eta_dot, u_prev
    if lay.acting is not None:
        x0[lay.acting] = u_prev if acting is None else acting
    # the terminal target: the trim trajectory of the reference rates (zero without rates); with lag the
    # acting moments equal the command at trim
    offset = np.zeros(lay.n_aug)
    if rates_ref is not None and config.terminal_target == "trim" and np.any(np.asarray(rates_ref) != 0.0):
        offset[RATES] = rates_ref
        offset[lay.inputs] = trim_moments(euler, body_rates, big_omega, rates_ref, params, config)
        if lay.acting is not None:
            offset[lay.acting] = offset[lay.inputs]
    # eqs. (19) -> (20)
    phi, gamma = prediction_matrices(a_aug, n)
    w, r_bar = stacked_weights(q, terminal, r, n)
    x_ref = reference_trajectory(np.asarray(y_ref, dtype=float), offset)
    hess = 2.0 * (gamma.T @ w @ gamma + r_bar)
    lin = 2.0 * gamma.T @ w @ (phi @ x0 - x_ref)
    # constraints: |du_k| <= du_max and lower <= T u_k <= upper, u_k = u_prev + sum_{j<=k} du_j
    moment_bound = params.input_bounds()[1][1:]
    du_max = 2.0 * moment_bound if config.du_max is None else np.asarray(config.du_max, dtype=float)
    if config.moment_constraint == "motors":
        rows = motor_rows(params)
        lo, hi, thrust_used = moment_set(params, thrust, config.reserve(params))
        lower, upper = np.full(rows.shape[0], lo), np.full(rows.shape[0], hi)
    else:
        rows, lower, upper, thrust_used = np.eye(3), -moment_bound, moment_bound.copy(), thrust
    a_ineq = np.kron(np.tril(np.ones((n, n))), rows)
    offsets = np.tile(rows @ u_prev, n)
    return QPData(
        H=hess,
        f=lin,
        A=a_ineq,
        bounds_upper=np.concatenate([np.tile(du_max, n), np.tile(upper, n) - offsets]),
        bounds_lower=np.concatenate([-np.tile(du_max, n), np.tile(lower, n) - offsets]),
        a_aug=a_aug,
        x0=x0,
        y_ref=np.asarray(y_ref, dtype=float).copy(),
        terminal_offset=offset,
        moment_rows=rows,
        moment_lower=lower,
        moment_upper=upper,
        thrust_used=float(thrust_used),
        big_omega=float(big_omega),
    )


def solve(qp: QPData) -> np.ndarray:
    """The minimiser dU (3N,) of the QP (20) by DAQP from a cold start; raises RuntimeError unless optimal."""
    x, _, status, _ = daqp.solve(
        qp.H, qp.f, qp.A, qp.bounds_upper, qp.bounds_lower, np.zeros(qp.bounds_upper.shape[0], dtype=np.int32)
    )
    if status < 1:
        raise RuntimeError(f"DAQP exit flag {status}")
    return np.asarray(x)


__all__ = [
    "augmented_model",
    "condensed_qp",
    "cost_weights",
    "prediction_matrices",
    "reference_trajectory",
    "riccati",
    "solve",
    "stacked_weights",
    "trim_moments",
]
