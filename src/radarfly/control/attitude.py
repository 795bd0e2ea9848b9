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

The derivation, the matrices and every deviation from the paper are in ``docs/attitude_mpc.md``.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, fields, replace
from typing import Any, Literal

import daqp
import numpy as np
import scipy.linalg

from radarfly.control.lpv_model import (  # noqa: F401 - re-exported: the model is part of this module's API
    _SERIES_COEFFS,
    _SERIES_MAX_ORDER,
    _SERIES_NORM_LIMIT,
    ANGLES,
    INPUTS,
    N_AUG,
    N_INPUT,
    N_STATE,
    RATES,
    Mat3,
    _dt_powers,
    _inertia_terms,
    discretise,
    euler_rates,
    lpv_matrices,
    moment_set,
    motor_rows,
    phi_functions,
    rate_coupling,
    rate_model,
    rate_model_floats,
    series_order,
    series_order_lookup,
    signed_rotor_sum,
)
from radarfly.errors import ScenarioError
from radarfly.vehicle import QuadState, VehicleParams

Vec3 = tuple[float, float, float]

#: The terminal offset of a reference without rates: no rates, no trim moments (read-only, shared).
_NO_OFFSET = np.zeros(9)
_NO_OFFSET.flags.writeable = False


#: What :meth:`AttitudeMPC._assemble` returns beside its buffers: (y_ref, terminal offset, moment-row lower
#: and upper bounds, thrust_used, big_omega).
_StepData = tuple[np.ndarray, np.ndarray, tuple[float, ...], tuple[float, ...], float, float]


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


# --------------------------------------------------------------------------------------------- config


@dataclass(frozen=True)
class MPCConfig:
    """Settings of :class:`AttitudeMPC`; build from a scenario table with :meth:`from_dict`.

    With ``weight_scaling="vehicle"`` the weights are dimensionless (see :meth:`AttitudeMPC.weights`):
    ``Q = diag(q)`` per rad^2 of attitude error and ``R_i = r_i (tau_i / dt)^2 / Umax_i^2`` per (N m)^2 of
    increment, ``tau_i = sqrt(I_i / Umax_i)`` the axis' attitude time constant; with ``"none"`` they are
    used as given (the teaching example's raw numbers).
    """

    horizon: int = 4
    """Prediction horizon N, steps (never shrinks, eq. (19))."""
    dt: float = 0.01
    """Sampling period Ts of the inner loop, s."""
    q: Vec3 = (10.0, 10.0, 10.0)
    """Stage weight on the (roll, pitch, yaw) error, eq. (19) ``Q``."""
    s: Vec3 | None = None
    """Terminal weight on the (roll, pitch, yaw) error ``Q_f``; None: the discrete Riccati terminal cost."""
    terminal_target: Literal["trim", "zero"] = "trim"
    """What the Riccati terminal cost penalises the augmented state around: ``trim`` (the reference's trim
    trajectory at step N: reference angles, reference Euler rates and the steady-state moments ``u_ss``
    that hold them) or ``zero`` (reference angles, zero rates, zero moments: the former formulation,
    biased in a turn)."""
    r: Vec3 = (1.0, 1.0, 1.0)
    """Weight on the increments (dU2, dU3, dU4), eq. (19) ``R``."""
    du_max: Vec3 | None = None
    """Bound on |du| per step, N m; None: twice the moment bound (never binding, implied by the box)."""
    discretisation: Literal["zoh", "euler"] = "zoh"
    """Zero-order hold (exact for inputs held over Ts) or forward Euler (the paper's eq. (17))."""
    kinematics: Literal["exact", "small_angle"] = "exact"
    """Euler-angle model of eq. (17): exact Z-Y-X kinematics in A, B(sigma), or the paper's phi''=p'."""
    weight_scaling: Literal["vehicle", "none"] = "vehicle"
    """Scale Q, S, R from the vehicle parameters (dimensionless weights) or use them raw."""
    moment_constraint: Literal["motors", "box"] = "motors"
    """``motors``: the exact motor-speed set at the commanded U1; ``box``: ``input_bounds()`` of U2..U4."""
    moment_reserve: float = 0.1
    """Fraction of the squared-speed span kept for moments when U1 is near its limits (``motors`` only)."""
    warm_start: bool = True
    """Start DAQP from the previous step's active set (shifted by one step)."""
    max_iter: int = 200
    """DAQP iteration limit per step."""

    def __post_init__(self) -> None:
        _validate(self)

    @classmethod
    def preset(cls, name: str = "default") -> MPCConfig:
        """Return the preset ``"default"`` (100 Hz, ZOH, Riccati terminal) or ``"paper"``.

        ``paper`` (the teaching example): Ts = 0.1 s, N = 4, Q = 10 I, S = 20 I, R = 10 I raw, forward
        Euler, small-angle kinematics, box bounds.
        """
        if name == "default":
            return cls()
        if name == "paper":
            return cls(
                horizon=4,
                dt=0.1,
                q=(10.0, 10.0, 10.0),
                s=(20.0, 20.0, 20.0),
                r=(10.0, 10.0, 10.0),
                du_max=None,
                discretisation="euler",
                kinematics="small_angle",
                weight_scaling="none",
                moment_constraint="box",
            )
        raise ScenarioError("controller.mpc.preset", f"unknown preset {name!r}; expected 'default', 'paper'")

    @classmethod
    def from_dict(
        cls, d: dict[str, Any] | None, params: VehicleParams | None = None, preset: str = "default"
    ) -> MPCConfig:
        """Build from the scenario's ``[controller.mpc]`` table, over the preset (``d["preset"]`` wins).

        Raises
        ------
        ScenarioError
            ``controller.mpc.<key>`` for an unknown key or a bad value.
        """
        d = dict(d or {})
        base = cls.preset(str(d.pop("preset", preset)))
        known = {f.name for f in fields(cls)}
        for key in d:
            if key not in known:
                raise ScenarioError(f"controller.mpc.{key}", f"unknown key; expected one of {sorted(known)}")
        values = {key: _coerce(key, value) for key, value in d.items()}
        cfg = replace(base, **values)
        if params is not None:
            cfg.check_vehicle(params)
        return cfg

    def check_vehicle(self, params: VehicleParams) -> None:
        """Raise ScenarioError if ``moment_reserve`` leaves no thrust range that contains hover."""
        if self.moment_constraint != "motors":
            return
        lo2, hi2 = params.omega_min**2, params.omega_max**2
        hover2 = params.hover_speed**2
        margin = self.moment_reserve * (hi2 - lo2)
        if not lo2 + margin < hover2 < hi2 - margin:
            raise ScenarioError(
                "controller.mpc.moment_reserve",
                f"{self.moment_reserve} of the squared-speed span leaves no moment authority at hover (hover "
                f"speed {params.hover_speed:.1f} rad/s in [{params.omega_min:.1f}, {params.omega_max:.1f}])",
            )


def _coerce(key: str, value: Any) -> Any:
    """Turn TOML values (lists) into the field types; bad types raise ScenarioError naming the key."""
    if key in ("q", "s", "r", "du_max"):
        if value is None and key in ("s", "du_max"):
            return None
        if isinstance(value, int | float) and not isinstance(value, bool):
            value = (value, value, value)
        if not isinstance(value, list | tuple) or len(value) != 3:
            raise ScenarioError(f"controller.mpc.{key}", f"must be 3 numbers (roll, pitch, yaw), got {value}")
        if any(isinstance(v, bool) or not isinstance(v, int | float) for v in value):
            raise ScenarioError(f"controller.mpc.{key}", f"must be 3 numbers, got {value!r}")
        return tuple(float(v) for v in value)
    if key in ("horizon", "max_iter"):
        if isinstance(value, bool) or not isinstance(value, int):
            raise ScenarioError(f"controller.mpc.{key}", f"must be an integer, got {value!r}")
        return value
    if key in ("dt", "moment_reserve"):
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise ScenarioError(f"controller.mpc.{key}", f"must be a number, got {value!r}")
        return float(value)
    if key == "warm_start" and not isinstance(value, bool):
        raise ScenarioError("controller.mpc.warm_start", f"must be true or false, got {value!r}")
    return value


def _validate(cfg: MPCConfig) -> None:
    """Check every field; raise ScenarioError ``controller.mpc.<field>`` with what was expected."""

    def bad(key: str, msg: str) -> ScenarioError:
        return ScenarioError(f"controller.mpc.{key}", msg)

    if isinstance(cfg.horizon, bool) or not isinstance(cfg.horizon, int) or not 1 <= cfg.horizon <= 100:
        raise bad("horizon", f"must be an integer in [1, 100], got {cfg.horizon!r}")
    if not (isinstance(cfg.dt, float | int) and math.isfinite(cfg.dt) and 0.0 < cfg.dt <= 1.0):
        raise bad("dt", f"must be a number in (0, 1] s, got {cfg.dt!r}")
    for key, strict in (("q", False), ("s", False), ("r", True), ("du_max", True)):
        v = getattr(cfg, key)
        if v is None and key in ("s", "du_max"):
            continue
        ok = isinstance(v, tuple) and len(v) == 3
        ok = ok and all(isinstance(c, float | int) and math.isfinite(c) for c in v)
        if not ok or any(c < 0.0 or (strict and c == 0.0) for c in v):
            need = "> 0" if strict else ">= 0"
            raise bad(key, f"must be 3 finite numbers {need} (roll, pitch, yaw), got {v!r}")
    if not any(c > 0.0 for c in cfg.q) and (cfg.s is None or not any(c > 0.0 for c in cfg.s)):
        raise bad("q", "q and s are all zero: nothing to track")
    if cfg.terminal_target not in ("trim", "zero"):
        raise bad("terminal_target", f"must be 'trim' or 'zero', got {cfg.terminal_target!r}")
    if cfg.discretisation not in ("zoh", "euler"):
        raise bad("discretisation", f"must be 'zoh' or 'euler', got {cfg.discretisation!r}")
    if cfg.kinematics not in ("exact", "small_angle"):
        raise bad("kinematics", f"must be 'exact' or 'small_angle', got {cfg.kinematics!r}")
    if cfg.weight_scaling not in ("vehicle", "none"):
        raise bad("weight_scaling", f"must be 'vehicle' or 'none', got {cfg.weight_scaling!r}")
    if cfg.moment_constraint not in ("motors", "box"):
        raise bad("moment_constraint", f"must be 'motors' or 'box', got {cfg.moment_constraint!r}")
    if not (isinstance(cfg.moment_reserve, float | int) and 0.0 < cfg.moment_reserve <= 0.5):
        raise bad("moment_reserve", f"must be a number in (0, 0.5], got {cfg.moment_reserve!r}")
    if not isinstance(cfg.warm_start, bool):
        raise bad("warm_start", f"must be a bool, got {cfg.warm_start!r}")
    if isinstance(cfg.max_iter, bool) or not isinstance(cfg.max_iter, int) or cfg.max_iter < 1:
        raise bad("max_iter", f"must be an integer >= 1, got {cfg.max_iter!r}")


# --------------------------------------------------------------------------------------------- QP data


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
    """Augmented discrete ``A~(sigma)`` (9, 9) of eq. (18)."""
    x0: np.ndarray
    """Augmented initial state ``[phi, phi', theta, theta', psi, psi', U2, U3, U4 (previous)]`` (9,)."""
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
        """Trim moments (U2, U3, U4) of the terminal target (3,), N m: they hold ``rates_ref``."""
        return self.terminal_offset[INPUTS].copy()

    @property
    def n_du(self) -> int:
        """Number of decision variables, 3N."""
        return self.f.shape[0]

    @property
    def b_aug(self) -> np.ndarray:
        """Augmented discrete ``B~(sigma)`` (9, 3) of eq. (18): ``[Bd; I]``, the last 3 columns of A~."""
        return self.a_aug[:, INPUTS]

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


# --------------------------------------------------------------------------------------------- controller


class AttitudeMPC:
    """LPV-MPC attitude controller (paper section 3.2): Euler references -> body moments (U2, U3, U4).

    Parameters
    ----------
    params
        The controller's model of the vehicle.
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
        Q (3x3, outputs), terminal (9x9, augmented state) and R (3x3) of eq. (19), see :meth:`weights`.
    """

    def __init__(self, params: VehicleParams, config: MPCConfig | None = None) -> None:
        self.params = params
        self.config = config or MPCConfig()
        self.config.check_vehicle(params)
        self.dt = float(self.config.dt)
        self.horizon = int(self.config.horizon)
        self.qp_infeasible_steps = 0
        self.moment_bound = params.input_bounds()[1][1:].copy()
        self._inertia_c = _inertia_terms(params)
        self._precompute_model()
        self.stage_weight, self.terminal_weight, self.du_weight = self.weights()
        self._precompute_qp()
        self.reset()

    # ---------------------------------------------------------------- set-up (sigma-independent)

    def weights(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(Q 3x3 on outputs, terminal 9x9 on the augmented state, R 3x3 on du) of eq. (19).

        ``vehicle`` scaling: ``Q = diag(q)`` (per rad^2), ``R = diag(r_i (tau_i/dt)^2 / Umax_i^2)`` with
        ``tau_i = sqrt(I_i / Umax_i)`` (s) and ``Umax`` from ``input_bounds()``: an increment is measured
        against the change of moment that sweeps the full bound in one attitude time constant, so the same
        q, r give the same closed-loop shape (bandwidth ~ 1/tau) on any airframe and at any dt.
        Terminal: ``C' diag(s) C``, or for ``s=None`` the solution P of the discrete algebraic Riccati
        equation (scipy ``solve_discrete_are``) of the augmented model (18) at sigma = 0 with stage cost
        ``C' Q C`` and ``R``: the infinite-horizon cost-to-go from step N.
        """
        cfg = self.config
        q = np.diag(np.asarray(cfg.q, dtype=float))
        r = np.asarray(cfg.r, dtype=float)
        if cfg.weight_scaling == "vehicle":
            tau = np.sqrt(self.params.inertia / self.moment_bound)
            r = r * (tau / cfg.dt) ** 2 / self.moment_bound**2
        r_mat = np.diag(r)
        c_out = np.zeros((3, N_AUG))
        c_out[[0, 1, 2], ANGLES] = 1.0
        if cfg.s is not None:
            return q, c_out.T @ np.diag(np.asarray(cfg.s, dtype=float)) @ c_out, r_mat
        a_aug = self.augmented_model(np.zeros(3), np.zeros(3), 0.0)
        terminal = scipy.linalg.solve_discrete_are(a_aug, a_aug[:, INPUTS], c_out.T @ q @ c_out, r_mat)
        return q, 0.5 * (terminal + terminal.T), r_mat

    def _precompute_model(self) -> None:
        """Per-order series coefficients, the flat positions of the sigma-dependent blocks of A~, buffers.

        The per-step model lives in persistent buffers (no allocation per step): ``_powers`` holds
        ``X^0..X^K`` (``X = M dt``) followed by ``X^0 B..X^K B``, and one product with ``_series[K]``
        (4 x 2(K+1)) gives the four blocks ``phi1, phi0, phi2 B, phi1 B`` of A~ at once.
        """
        h = self.dt
        self._series: list[np.ndarray] = []
        if self.config.discretisation == "zoh":
            c = _SERIES_COEFFS * _dt_powers(h)  # rows j = 0, 1, 2: h^j / (k + j)!
            for order in range(_SERIES_MAX_ORDER + 1):
                s = np.zeros((4, 2 * (order + 1)))
                s[0, : order + 1] = c[1, : order + 1]  # phi1 = h sum X^k / (k+1)!
                s[1, : order + 1] = c[0, : order + 1]  # phi0 = sum X^k / k!
                s[2, order + 1 :] = c[2, : order + 1]  # phi2 B = h^2 sum X^k B / (k+2)!
                s[3, order + 1 :] = c[1, : order + 1]  # phi1 B
                self._series.append(s)
        else:  # forward Euler (17) on the powers (I, X): phi1 = h I, phi0 = I + X, phi2 = 0
            euler = [[h, 0.0, 0.0, 0.0], [1.0, 1.0, 0.0, 0.0], [0.0] * 4, [0.0, 0.0, h, 0.0]]
            self._series.append(np.array(euler))
        ixx, iyy, izz = (float(v) for v in self.params.inertia)
        self._inv_inertia = (1.0 / ixx, 1.0 / iyy, 1.0 / izz)
        self._inertia = tuple(float(v) for v in self.params.inertia)
        self._trim_target = self.config.terminal_target == "trim"
        self._exact = self.config.kinematics == "exact"
        self._zoh = self.config.discretisation == "zoh"
        self._powers = np.zeros((2 * (_SERIES_MAX_ORDER + 1), 9))
        self._powers[0] = np.eye(3).reshape(-1)
        self._powers3 = self._powers.reshape(-1, 3, 3)
        self._powers_rows = self._powers.reshape(-1, 3)
        self._b_r = np.zeros((3, 3))
        self._b_flat = self._b_r.reshape(-1)
        self._a_aug = np.eye(N_AUG)  # the current step's A~ (the blocks below are overwritten per step)
        self._a_aug_flat = self._a_aug.reshape(-1)
        self._a_flat_index = np.concatenate(
            [
                (ANGLES[:, None] * N_AUG + RATES[None, :]).ravel(),
                (RATES[:, None] * N_AUG + RATES[None, :]).ravel(),
                (ANGLES[:, None] * N_AUG + INPUTS[None, :]).ravel(),
                (RATES[:, None] * N_AUG + INPUTS[None, :]).ravel(),
            ]
        )

    def _precompute_qp(self) -> None:
        """Everything of the QP that does not depend on sigma: weight factors, gathers, constraint rows.

        ``H = E' E`` and ``f = E' e0`` with ``E = [sqrt(2) W^(1/2) Gamma; (2 R_bar)^(1/2)]`` and
        ``e0 = [sqrt(2) W^(1/2) (free response - reference); 0]``: the second block of E is constant, so the
        per-step work is one product ``W^(1/2) [Gamma, free]`` into the top rows and two products with E'.
        """
        n = self.horizon
        # rows k = 1..N-1 pick sqrt(Q) y_k, the last block is P^(1/2) x~_N of the terminal cost
        stage = np.zeros((3, N_AUG))
        stage[[0, 1, 2], ANGLES] = np.sqrt(np.diag(self.stage_weight))
        term_sqrt = _psd_sqrt(self.terminal_weight)
        w_sqrt = np.zeros((3 * (n - 1) + term_sqrt.shape[0], N_AUG * n))
        for k in range(n - 1):
            w_sqrt[3 * k : 3 * k + 3, N_AUG * k : N_AUG * (k + 1)] = stage
        w_sqrt[3 * (n - 1) :, N_AUG * (n - 1) :] = term_sqrt
        self._w_sqrt = math.sqrt(2.0) * w_sqrt
        self._r_bar2 = 2.0 * np.kron(np.eye(n), self.du_weight)
        n_w, n_du = self._w_sqrt.shape[0], 3 * n
        self._ef = np.zeros((n_w + n_du, n_du + 1))
        self._ef[n_w:, :n_du] = _psd_sqrt(self._r_bar2)
        self._ef_top = self._ef[:n_w]
        self._e_mat = self._ef[:, :n_du]
        self._e_mat_t = self._e_mat.T
        self._e0 = self._ef[:, n_du]
        self._hess = np.zeros((n_du, n_du))
        self._lin = np.zeros(n_du)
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
        self._box_tiled = np.tile(self.moment_bound, n)
        self._rows_tiled = np.ascontiguousarray(np.tile(rows, (n, 1)))
        self._offsets = np.zeros(self._rows_tiled.shape[0])
        # moment_set's constants: clamp range of a = U1/(4 ct), 4 ct, the squared-speed bounds, their span
        lo2, hi2 = self.params.omega_min**2, self.params.omega_max**2
        span = hi2 - lo2
        reserve = self.config.moment_reserve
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
        shift = np.minimum(np.arange(n) + 1, n - 1)
        self._dual_shift = np.concatenate(
            [
                (3 * shift[:, None] + np.arange(3)).ravel(),
                3 * n + (n_rows * shift[:, None] + np.arange(n_rows)).ravel(),
            ]
        )

    def _precompute_gathers(self) -> None:
        """One flat gather from the prediction buffer into ``[Gamma, free response]`` (9N, 3N + 1).

        The buffer holds ``Z_k = A~^k [B~, x~0]``, k = 0..N (9 x 4 each), and one trailing 0 for the upper
        blocks of Gamma. Block (k, j) of Gamma (prediction k+1, increment j) is ``A~^(k-j) B~`` for k >= j,
        else 0; the last column is the free response ``A~^(k+1) x~0``.
        """
        n = self.horizon
        width = N_INPUT + 1
        size = (n + 1) * N_AUG * width
        self._z_buffer = np.zeros(size + 1)  # the last element stays 0: the upper blocks of Gamma
        self._z = self._z_buffer[:size].reshape(n + 1, N_AUG, width)
        self._z_steps = [(self._z[k], self._z[k + 1]) for k in range(n)]
        self._y_ref = np.zeros((n, 3))  # the output references of the current step
        self._preview_times = (self.dt * np.arange(1, n + 1)).tolist()  # t_k = k Ts, s
        self._y_ref_flat = self._y_ref.reshape(-1)
        self._z0_b = self._z[0, :, :N_INPUT]
        self._x0 = self._z[0, :, N_INPUT]
        row_blk, col_blk = np.meshgrid(np.arange(n), np.arange(n), indexing="ij")
        k_idx, j_idx = np.repeat(row_blk, N_AUG, 0), np.repeat(col_blk, N_AUG, 0)
        k_idx, j_idx = np.repeat(k_idx, N_INPUT, 1), np.repeat(j_idx, N_INPUT, 1)
        a_idx = np.tile(np.arange(N_AUG)[:, None], (n, 3 * n))
        b_idx = np.tile(np.arange(N_INPUT)[None, :], (N_AUG * n, n))
        flat = ((k_idx - j_idx) * N_AUG + a_idx) * width + b_idx
        gamma_index = np.where(k_idx >= j_idx, flat, size)
        steps = np.arange(1, n + 1)[:, None]
        free_index = ((steps * N_AUG + np.arange(N_AUG)) * width + N_INPUT).reshape(-1, 1)
        self._gather_index = np.hstack([gamma_index, free_index])
        cols = 3 * n + 1
        # flat positions in the gathered (9N, 3N+1) matrix of the references (angles of every step) and of
        # the terminal target (the whole last block), both in the free-response column
        self._ref_flat = ((N_AUG * np.arange(n)[:, None] + ANGLES[None, :]) * cols + 3 * n).ravel()
        self._terminal_flat = (N_AUG * (n - 1) + np.arange(N_AUG)) * cols + 3 * n

    def reset(self, moments: np.ndarray | None = None) -> None:
        """Forget the previous input (zero moments, or ``moments`` N m for a bumpless start) and warm data."""
        u = (0.0, 0.0, 0.0) if moments is None else np.asarray(moments, dtype=float).reshape(3).tolist()
        self._u: tuple[float, float, float] = (float(u[0]), float(u[1]), float(u[2]))
        self._dual_prev: np.ndarray | None = None

    @property
    def previous_moments(self) -> np.ndarray:
        """The moments (U2, U3, U4) commanded at the last step, N m (last block of the augmented state)."""
        return np.array(self._u)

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
            norm = math.sqrt(3.0 * sum([v * v for v in x]))
            if not norm <= _SERIES_NORM_LIMIT:  # also NaN: expm carries it into A~ (the QP then fails)
                return self._discrete_expm(m, b_r)
            order = series_order_lookup(norm)
        powers, powers3 = self._powers, self._powers3
        powers[1] = x
        for k in range(2, order + 1):  # X^k = X^(k-1) X (np.dot: a third of matmul's call overhead here)
            np.dot(powers3[k - 1], powers3[1], out=powers3[k])
        self._b_flat[:] = b_r
        # X^k B for k = 0..K in one product of the stacked powers (3(K+1), 3) with B
        np.dot(
            self._powers_rows[: 3 * order + 3],
            self._b_r,
            out=self._powers_rows[3 * order + 3 : 6 * order + 6],
        )
        series = self._series[order if self._zoh else 0]
        blocks = np.dot(series, powers[: 2 * order + 2])
        self._a_aug_flat[self._a_flat_index] = blocks.reshape(-1)
        return self._a_aug

    def _discrete_expm(self, m: Mat3, b_r: Mat3) -> np.ndarray:
        """Large ``||M dt||``: the same blocks from scipy's expm (scaling and squaring)."""
        b_mat = np.array(b_r).reshape(3, 3)
        phi0, phi1, phi2 = phi_functions(np.array(m).reshape(3, 3), self.dt)
        blocks = np.concatenate([phi1.ravel(), phi0.ravel(), (phi2 @ b_mat).ravel(), (phi1 @ b_mat).ravel()])
        self._a_aug_flat[self._a_flat_index] = blocks
        return self._a_aug

    def measured_state(self, state: QuadState) -> np.ndarray:
        """``x = [phi, phi', theta, theta', psi, psi']`` (rad, rad/s) from the measured QuadState."""
        e = state.euler
        p, q, r = state.omega.tolist()
        eta_dot = self._model(float(e[0]), float(e[1]), p, q, r, 0.0)[0]
        x = np.empty(N_STATE)
        x[ANGLES], x[RATES] = e, eta_dot
        return x

    def reference_horizon(self, euler_ref: np.ndarray, psi_now: float) -> np.ndarray:
        """Return the N output references (N, 3), rad, from one (held) or (M <= N, 3) (last one held).

        The yaw references are moved by multiples of 2 pi next to the measured yaw so that the yaw error
        of the prediction lies in (-pi, pi] (eq. (19) on a circle). The horizon never shrinks: more than
        N rows, or a bad shape, raises ValueError.
        """
        return self._horizon(np.asarray(euler_ref, dtype=float), psi_now)[0].copy()

    def _horizon(self, ref: np.ndarray, psi_now: float) -> tuple[np.ndarray, list[list[float]] | None]:
        """:meth:`reference_horizon` into the controller's (N, 3) buffer, and the raw rows.

        The buffer is valid until the next call. The rows: for a (M, 3) horizon its N rows padded with the
        last one (floats), for a (3,) reference None.
        """
        n = self.horizon
        wrap = _wrap_scalar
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
        ``(r_N - r_{N-1}) / Ts`` (the yaw difference wrapped into (-pi, pi]): exact for a ramp such as the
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
            r0, r1, r2 = (l0 - p0) * inv_dt, (l1 - p1) * inv_dt, _wrap_scalar(l2 - p2) * inv_dt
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
        euler_ref_horizon: np.ndarray,
        thrust: float,
        big_omega: float | None,
        euler_rate_ref_horizon: np.ndarray | None,
    ) -> _StepData:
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
    ) -> _StepData:
        """:meth:`_assemble` from the references ``y_ref`` (N, 3) and the terminal rates (or None)."""
        phi, theta, psi = state.euler.tolist()
        p, q, r = state.omega.tolist()
        if big_omega is None:
            big_omega = signed_rotor_sum(self.params, thrust, self._u)
        big_omega = float(big_omega)
        eta_dot, m, b_r = self._model(phi, theta, p, q, r, big_omega)
        target = _NO_OFFSET  # the terminal target's rates and u_ss (none for a reference without rates)
        if rates is not None:
            r0, r1, r2 = rates
            target = np.array((0.0, r0, 0.0, r1, 0.0, r2, *self._trim(phi, theta, m, rates)))
        d0, d1, d2 = eta_dot
        self._condense((phi, d0, theta, d1, psi, d2, *self._u), self._discrete(m, b_r), y_ref, target)
        lower, upper, thrust_used = self._bounds(thrust)
        return y_ref, target, lower, upper, thrust_used, big_omega

    def _condense(
        self, x0: tuple[float, ...], a_aug: np.ndarray, y_ref: np.ndarray, target: np.ndarray
    ) -> None:
        """Eq. (20) into ``_hess``, ``_lin`` from x~0 (``x0``, 9 floats) and A~ (``a_aug``).

        ``H = 2 (Gamma' W Gamma + R_bar)``, ``f = 2 Gamma' W (Phi x~0 - X_ref)``; ``X_ref`` has the output
        references on the angles of every step and, in the last block (the terminal cost), the reference
        rates and the trim moments ``u_ss`` (zero unless the reference turns).
        """
        self._z0_b[...] = a_aug[:, N_STATE:]
        self._x0[...] = x0
        for z_k, z_next in self._z_steps:
            np.dot(a_aug, z_k, out=z_next)
        gathered = self._z_buffer[self._gather_index]  # [Gamma, free response] (9N, 3N+1)
        flat = gathered.reshape(-1)
        flat[self._ref_flat] -= y_ref.reshape(-1)
        if target is not _NO_OFFSET:  # the last block: the angles are in _ref_flat, target has 0 there
            flat[self._terminal_flat] -= target
        np.dot(self._w_sqrt, gathered, out=self._ef_top)
        np.dot(self._e_mat_t, self._e_mat, out=self._hess)
        np.dot(self._e_mat_t, self._e0, out=self._lin)

    def _bounds(self, thrust: float) -> tuple[tuple[float, ...], tuple[float, ...], float]:
        """Write the bounds of ``A dU`` for thrust U1 (N); return the bounds of ``moment_rows @ u`` per row.

        ``motors``: the motor-speed set of :func:`moment_set` (inlined here), the same bound on every row;
        ``box``: ``input_bounds()`` of U2..U4. The rows bound ``T (u_prev + sum du)``, hence the offset
        ``T u_prev`` on every step of the horizon.
        """
        offsets = self._offsets
        np.dot(self._rows_tiled, self._u, out=offsets)
        nd = self._n_du
        if self._motors:
            a_min, a_max, four_ct, lo2, hi2, span = self._motor_set
            a = thrust / four_ct if math.isfinite(thrust) else 0.5 * (lo2 + hi2)
            a = a_min if a < a_min else (a_max if a > a_max else a)
            lo, hi = (lo2 - a) / span, (hi2 - a) / span
            np.subtract(hi, offsets, out=self._bounds_upper[nd:])
            np.subtract(lo, offsets, out=self._bounds_lower[nd:])
            rows = self._n_rows
            return (lo,) * rows, (hi,) * rows, four_ct * a
        np.subtract(self._box_tiled, offsets, out=self._bounds_upper[nd:])
        np.subtract(-self._box_tiled, offsets, out=self._bounds_lower[nd:])
        return tuple(-v for v in self._box), self._box, thrust

    def _qp_data(self, data: _StepData) -> QPData:
        """A :class:`QPData` with copies of the buffers :meth:`_assemble` just wrote."""
        y_ref, target, lower, upper, thrust_used, big_omega = data
        return QPData(
            H=self._hess.copy(),
            f=self._lin.copy(),
            A=self._a_ineq,
            bounds_upper=self._bounds_upper.copy(),
            bounds_lower=self._bounds_lower.copy(),
            a_aug=self._a_aug.copy(),
            x0=self._x0.copy(),
            y_ref=y_ref.copy(),
            terminal_offset=target,
            moment_rows=self.moment_rows,
            moment_lower=np.array(lower),
            moment_upper=np.array(upper),
            thrust_used=thrust_used,
            big_omega=big_omega,
        )

    # ---------------------------------------------------------------- the step

    def step(
        self,
        state: QuadState,
        euler_ref: np.ndarray,
        *,
        thrust: float,
        big_omega: float | None = None,
        euler_ref_horizon: np.ndarray | None = None,
        euler_rate_ref_horizon: np.ndarray | None = None,
    ) -> tuple[np.ndarray, dict[str, Any]]:
        """One receding-horizon step: build the QP (20), solve it with DAQP, apply the first increment.

        Parameters
        ----------
        state
            Measured state (Euler angles rad, body rates rad/s).
        euler_ref
            (roll, pitch, yaw) reference, rad; held over the horizon unless ``euler_ref_horizon`` is given.
        thrust
            Commanded collective thrust U1, N.
        big_omega
            Signed rotor-speed sum of the motor speeds last commanded, rad/s; None: from the last moments.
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
            ``qp_status`` (DAQP exit flag; 0: exception or NaN), ``qp_status_text``, ``iterations``,
            ``fallback`` (bool), ``solve_time_s`` (build + solve, s), ``big_omega`` (rad/s),
            ``thrust_used`` (N, see :func:`moment_set`), ``active`` (number of active constraints).
        """
        t0 = time.perf_counter()
        refs = euler_ref if euler_ref_horizon is None else euler_ref_horizon
        data = self._assemble(state, refs, thrust, big_omega, euler_rate_ref_horizon)
        return np.array(self._advance(data, t0)), self._info

    def step_ramp(
        self,
        state: QuadState,
        roll: float,
        pitch: float,
        yaw: float,
        yaw_rate: float,
        *,
        thrust: float,
        big_omega: float | None = None,
    ) -> tuple[tuple[float, float, float], dict[str, Any]]:
        """:meth:`step` for the cascade's reference: roll and pitch held, yaw previewed as a ramp.

        The same as ``step(state, ..., euler_ref_horizon=[(roll, pitch, yaw + k Ts yaw_rate), k = 1..N],
        euler_rate_ref_horizon=(0, 0, yaw_rate))`` (tested), without building the arrays: angles in rad,
        ``yaw_rate`` in rad/s (0: one reference held, no terminal rates). Returns the moments as floats.
        """
        t0 = time.perf_counter()
        wrap = _wrap_scalar
        psi = float(state.euler[2])
        if yaw_rate == 0.0:
            self._y_ref_flat[:] = [roll, pitch, psi - wrap(psi - yaw)] * self.horizon
            rates = None
        else:
            flat: list[float] = []
            for t_k in self._preview_times:
                flat += (roll, pitch, psi - wrap(psi - (t_k * yaw_rate + yaw)))
            self._y_ref_flat[:] = flat
            rates = (0.0, 0.0, yaw_rate) if self._trim_target else None
        data = self._assemble_at(state, self._y_ref, rates, float(thrust), big_omega)
        return self._advance(data, t0), self._info

    def _advance(self, data: _StepData, t0: float) -> tuple[float, float, float]:
        """Solve the assembled QP, apply the first increment (or the fallback); set ``_info``."""
        du, status, iterations, active = self._solve()
        if du is None:
            self.qp_infeasible_steps += 1
            u0, u1, u2 = self._fallback(self._qp_data(data)).tolist()
        else:
            u0, u1, u2 = self._u
            u0, u1, u2 = u0 + du[0], u1 + du[1], u2 + du[2]
        self._u = (u0, u1, u2)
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
        return self._u

    def _solve(self) -> tuple[list[float] | None, int, int, int]:
        """DAQP on the assembled QP: (first move du_0 or None on failure, exit flag, iterations, active)."""
        options: dict[str, Any] = {"iter_limit": self.config.max_iter}
        if self._dual_prev is not None:
            options["dual_start"] = self._dual_prev
        try:
            x, _, status, info = daqp.solve(
                self._hess,
                self._lin,
                self._a_ineq,
                self._bounds_upper,
                self._bounds_lower,
                self._sense,
                **options,
            )
        except Exception:  # noqa: BLE001 - a solver failure must never stop the flight
            self._dual_prev = None
            return None, 0, 0, 0
        finite = math.isfinite(float(np.dot(x, x)))  # the whole of x: NaN data can leave du_0 finite
        if status < 1 or not finite:
            self._dual_prev = None
            return None, int(status) if finite else 0, int(info.get("iterations", 0)), 0
        lam = info["lam"]
        active = int(np.count_nonzero(lam))
        # receding-horizon shift of the multipliers (step k+1's become step k's) as the next warm start
        self._dual_prev = lam[self._dual_shift] if (self.config.warm_start and active) else None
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
        u = np.clip(np.array(self._u) + du, -self.moment_bound, self.moment_bound)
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


def _psd_sqrt(w: np.ndarray) -> np.ndarray:
    """Factor a symmetric positive semi-definite w as ``L' L`` (rows of zero weight dropped)."""
    vals, vecs = np.linalg.eigh(0.5 * (w + w.T))
    keep = vals > 1e-12 * max(float(vals.max()), 1e-300)
    return (vecs[:, keep] * np.sqrt(vals[keep])).T


def _wrap_scalar(angle: float) -> float:
    """Wrap one angle (rad) into (-pi, pi]."""
    return math.pi - (math.pi - angle) % (2.0 * math.pi)


__all__ = [
    "AttitudeMPC",
    "MPCConfig",
    "QPData",
    "discretise",
    "euler_rates",
    "lpv_matrices",
    "moment_set",
    "motor_rows",
    "phi_functions",
    "rate_coupling",
    "series_order",
    "signed_rotor_sum",
]
