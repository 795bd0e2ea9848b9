"""Outer loop: feedback linearisation + IT-ASMC, and the inversion to thrust and attitude references.

The integral-terminal adaptive sliding mode (IT-ASMC) law of the paper's section 3.3 and the inversion from a
desired acceleration to the collective thrust U1 and the roll/pitch references.

After feedback linearisation each inertial axis is a double integrator with a matched disturbance,
``x'' = v + d`` (eq. (23)). Per axis, with the error ``e = x - x_ref`` and ``z = integral of e`` (eq. (25)):

* sliding surface (eq. (26), corrected)::

      s = e' + lambda e + k z + beta T_eps(e),     T_eps(e) = sgn(e) ((|e| + eps)^mu - eps^mu)

  ``T_eps`` is the **eps-regularised terminal term**: for ``|e| >> eps`` it is ``|e|^mu sgn(e)`` (shifted by
  the constant ``eps^mu``), and its derivative ``mu (|e| + eps)^(mu-1) e'`` is bounded by
  ``mu eps^(mu-1) |e'|``.
  The textbook term ``|e|^mu sgn(e)`` has the derivative ``mu |e|^(mu-1) e'`` that is infinite at e = 0 (the
  singularity of the paper's eq. (27)); the regularised surface is smooth, so its equivalent control is its
  exact derivative and stays bounded;
* equivalent control (eq. (27)), from ``s' = 0`` with d = 0::

      v_eq = x_ref'' - lambda e' - k e - beta mu (|e| + eps)^(mu-1) e'

* boundary-layer switching (eq. (28)): ``v_sw = -K sat(s / Phi)``, ``v = v_eq + v_sw`` (eq. (29)); then
  ``s' = d - K sat(s / Phi)``: inside the layer ``s`` relaxes at the rate ``K / Phi``;
* adaptive gain (eq. (30) with the bounds the right way round): ``K' = alpha |s| - sigma (K - K_min)``,
  ``K`` kept in ``[K_min, K_max]``, integrated by explicit Euler at the outer-loop period.

The integral ``z`` starts so that ``s = 0`` at the first step (no reaching phase), is clamped to
``|k z| <= K_max + g tan(tilt_max)`` and is frozen while the inversion saturates (anti-windup).

Every state of the law (``z``, ``K``) is held in an explicit :class:`ITASMCState` passed in and returned.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Any

from radarfly.control.config import check_keys, number
from radarfly.errors import ScenarioError
from radarfly.vehicle import VehicleParams

#: Keys of the ``[controller.position]`` sub-table.
POSITION_KEYS = frozenset(
    {
        "law",
        "bandwidth",
        "lambda",
        "k",
        "beta",
        "mu",
        "eps",
        "boundary_layer",
        "alpha",
        "sigma",
        "k_min",
        "k_max",
        "k_init",
    }
)


#: The matched disturbance (in g) the IT-ASMC design rejects, K_max (:meth:`ITASMCGains.design`). The first
#: design's 0.3 g was below the paper's own disturbed conditions while climbing (+20 % mass with 3 m/s of wind
#: through 0.25 N s/m of drag needs ~0.31 g at 5 m/s of climb): K saturated and the sliding mode was lost.
DISTURBANCE_BOUND_G = 0.5


@dataclass(frozen=True)
class ITASMCGains:
    """Gains of the IT-ASMC law, the same on the three axes.

    Build with :meth:`design` (derived from the position bandwidth, see ``docs/control.md``) or
    :meth:`from_dict` (the scenario's ``[controller.position]`` table overriding the design).
    """

    lam: float
    """Surface gain on the error, lambda, 1/s."""
    k: float
    """Surface gain on the error integral, 1/s^2."""
    beta: float
    """Terminal-term gain, m^(1-mu)/s."""
    mu: float
    """Terminal exponent, 0 < mu < 1."""
    eps: float
    """Regularisation of the terminal term, m (bounds its slope at e = 0 to beta mu eps^(mu-1))."""
    phi: float
    """Boundary-layer width Phi of sat(s / Phi), m/s."""
    alpha: float
    """Adaptation rate alpha of eq. (30), 1/s (K in m/s^2, s in m/s)."""
    sigma: float
    """Leakage sigma of eq. (30), 1/s: K relaxes to K_min with this rate when s = 0."""
    k_min: float
    """Lower bound (and rest value) of the switching gain K, m/s^2."""
    k_max: float
    """Upper bound of the switching gain K, m/s^2."""
    z_max: float
    """Clamp of the error integral |z|, m s."""
    k_init: float
    """K at the start of a flight, m/s^2 (default K_max: full robustness until adaptation has seen |s|)."""

    def __post_init__(self) -> None:
        # every gain checked (and made a float) when built: by design(), from_dict() or directly
        for attr, (key, lo_open) in _GAIN_RULES.items():
            object.__setattr__(
                self, attr, number(getattr(self, attr), f"position.{key}", lo=0.0, lo_open=lo_open, hi=1.0e6)
            )
        if not 0.0 < self.mu < 1.0:
            raise ScenarioError("controller.position.mu", f"must be in (0, 1), got {self.mu!r}")
        if self.k_max < self.k_min:
            raise ScenarioError(
                "controller.position.k_max", f"must be >= k_min = {self.k_min!r}, got {self.k_max!r}"
            )
        if not self.k_min <= self.k_init <= self.k_max:
            raise ScenarioError(
                "controller.position.k_init",
                f"must be in [k_min, k_max] = [{self.k_min!r}, {self.k_max!r}], got {self.k_init!r}",
            )

    @property
    def eps_mu(self) -> float:
        """eps^mu, the shift that makes T_eps(0) = 0."""
        return self.eps**self.mu

    @classmethod
    def design(
        cls, omega: float, params: VehicleParams, tilt_max: float, outer_dt: float = 0.01
    ) -> ITASMCGains:
        """Derive the gains from the position bandwidth, the airframe, the tilt limit and the outer period.

        ``omega`` in rad/s, ``tilt_max`` in rad, ``outer_dt`` in s.

        The rules (derivation in ``docs/control.md``):

        * ``K_max``: the largest matched disturbance rejected (sliding mode needs ``K >= |d|``; with the
          boundary layer, ``K sat(s / Phi)`` is the law's only authority against a constant ``d``). The design
          bound is ``DISTURBANCE_BOUND_G = 0.5 g``: a 25 % mass mismatch (0.2 g at hover, more while
          accelerating upwards) plus 0.3 g of unmodelled force (drag, wind, gusts: 0.25 N s/m at 8 m/s of air
          speed on the 0.7 kg reference airframe is 0.29 g), capped by the axis authority the inversion has:
          ``min(0.5 g, g tan(tilt_max), U1_max / m - g)``. ``K_min = K_max / 3``: what is rejected without
          adapting (adaptation range 3);
        * ``Phi = K_max / r_max`` with ``r_max = min(3 omega, 0.4 / outer_dt)``: inside the layer ``s`` decays
          at ``K / Phi``, at most ``r_max`` (with K at K_max) and ``r_max / 3`` at rest, i.e. ``omega`` unless
          the outer loop is sampled too slowly for it (the ``paper`` preset's 0.4 s);
        * ``k = omega^2``, ``lambda = omega`` and the terminal term's slope at e = 0 ``0.4 omega``: the
          sliding dynamics ``z'' + 1.4 omega z' + omega^2 z = 0`` near e = 0 (damping 0.7, natural
          frequency omega).
          At rest the linearised loop is ``(s + omega)(s^2 + 1.4 omega s + omega^2)``: the PID baseline's
          natural frequency and the same integral gain ``omega^3`` (low-frequency disturbance rejection);
          with K at K_max the velocity gain is ``4.4 omega = 0.88 omega_att`` (time-scale separation 5),
          the most the attitude loop's lag allows (checked by a flight with K held at K_max);
        * ``mu = 0.5``, ``eps = 0.05 m`` (below about 5 cm the terminal term is linear),
          ``beta = 0.4 omega eps^(1-mu) / mu`` (its slope at e = 0);
        * ``sigma = omega``; ``alpha = 3 sigma (K_max - K_min) / Phi``: with |s| held at a third of the layer,
          K settles at K_max, and it follows |s| within about ``1 / omega`` s.
        """
        g = params.g
        authority = min(g * math.tan(tilt_max), params.input_bounds()[1][0] / params.mass - g)
        k_max = min(DISTURBANCE_BOUND_G * g, authority)
        k_min = k_max / 3.0
        phi = k_max / min(3.0 * omega, 0.4 / outer_dt)
        k = omega * omega
        lam = omega
        mu, eps = 0.5, 0.05
        beta = 0.4 * omega * eps ** (1.0 - mu) / mu
        sigma = omega
        alpha = 3.0 * sigma * (k_max - k_min) / phi
        z_max = (k_max + g * math.tan(tilt_max)) / k
        return cls(lam, k, beta, mu, eps, phi, alpha, sigma, k_min, k_max, z_max, k_max)

    @classmethod
    def from_dict(
        cls,
        table: dict[str, Any],
        omega: float,
        params: VehicleParams,
        tilt_max: float,
        outer_dt: float = 0.01,
    ) -> ITASMCGains:
        """Build the design at ``omega`` with the keys of ``table`` overriding it.

        ``bandwidth`` and ``law`` are read by :func:`position_law_from_dict`. Invalid values raise
        ``ScenarioError("controller.position.<key>")``.
        """
        gains = cls.design(omega, params, tilt_max, outer_dt)
        upd = {
            attr: table[key]
            for attr, (key, _open) in _GAIN_RULES.items()
            if key in table and key in POSITION_KEYS
        }
        if "k_max" in upd and "k_init" not in upd:
            upd["k_init"] = upd["k_max"]
        return replace(gains, **upd)  # validated by __post_init__


#: ITASMCGains attribute -> (its ``[controller.position]`` key, whether 0 is excluded); each is a finite
#: number in [0, 1e6] (z_max, derived, has no key: its field is named after the attribute).
_GAIN_RULES: dict[str, tuple[str, bool]] = {
    "lam": ("lambda", True),
    "k": ("k", True),
    "beta": ("beta", False),
    "mu": ("mu", True),
    "eps": ("eps", True),
    "phi": ("boundary_layer", True),
    "alpha": ("alpha", False),
    "sigma": ("sigma", False),
    "k_min": ("k_min", False),
    "k_max": ("k_max", True),
    "z_max": ("z_max", True),
    "k_init": ("k_init", False),
}


@dataclass(frozen=True)
class PDGains:
    """Feedback linearisation with PD error dynamics (the teaching example's position loop)."""

    kp: float
    """Position gain, 1/s^2."""
    kd: float
    """Velocity gain, 1/s."""

    @classmethod
    def design(cls, omega: float) -> PDGains:
        """Critically damped double pole at ``-omega``: ``kp = omega^2``, ``kd = 2 omega``."""
        return cls(omega * omega, 2.0 * omega)


@dataclass(frozen=True)
class ITASMCState:
    """The law's explicit state, one entry per axis (x, y, z)."""

    z: tuple[float, float, float] = (0.0, 0.0, 0.0)
    """Error integrals, m s."""
    K: tuple[float, float, float] = (0.0, 0.0, 0.0)  # noqa: N815 - the paper's symbol
    """Adaptive switching gains, m/s^2."""
    started: bool = False
    """False until the first step (which sets z so that s = 0)."""

    @classmethod
    def initial(cls, gains: ITASMCGains) -> ITASMCState:
        """State before the first step: z = 0 (set at the first step so that s = 0), K = ``gains.k_init``."""
        return cls((0.0, 0.0, 0.0), (gains.k_init,) * 3, False)  # type: ignore[arg-type]


def terminal_term(e: float, gains: ITASMCGains) -> tuple[float, float]:
    """``(beta T_eps(e), beta dT_eps/de)`` of the eps-regularised terminal term (both finite at e = 0)."""
    a = abs(e) + gains.eps
    pw = a**gains.mu
    slope = gains.beta * gains.mu * pw / a
    if e > 0.0:
        return gains.beta * (pw - gains.eps_mu), slope
    if e < 0.0:
        return -gains.beta * (pw - gains.eps_mu), slope
    return 0.0, slope


def sliding_surface(e: float, de: float, z: float, gains: ITASMCGains) -> float:
    """Eq. (26), corrected and regularised: ``s = e' + lambda e + k z + beta T_eps(e)``, m/s."""
    return de + gains.lam * e + gains.k * z + terminal_term(e, gains)[0]


def itasmc_step(
    e: tuple[float, float, float],
    de: tuple[float, float, float],
    acc_ref: tuple[float, float, float],
    state: ITASMCState,
    gains: ITASMCGains,
    dt: float,
    *,
    freeze: tuple[bool, bool, bool] = (False, False, False),
) -> tuple[tuple[float, float, float], tuple[float, float, float], ITASMCState]:
    """One outer-loop step of the IT-ASMC law on the three axes.

    Parameters
    ----------
    e, de
        Position and velocity errors ``x - x_ref``, ``x' - x_ref'``, inertial frame, m and m/s.
    acc_ref
        Reference acceleration (feed-forward), m/s^2.
    state
        The law's state before the step.
    gains
        The law's gains.
    dt
        Outer-loop period over which z and K are integrated, s.
    freeze
        Per axis: do not integrate z (the inversion saturated at the previous step; anti-windup).

    Returns
    -------
    v, s, state
        Desired acceleration (m/s^2, eq. (29)), the sliding variables (m/s) and the state after the step.
    """
    lam, k, phi, beta, mu, eps = gains.lam, gains.k, gains.phi, gains.beta, gains.mu, gains.eps
    eps_mu = eps**mu
    alpha, sigma, k_min, k_max, z_max = gains.alpha, gains.sigma, gains.k_min, gains.k_max, gains.z_max
    started = state.started
    v: list[float] = []
    s_out: list[float] = []
    z_new: list[float] = []
    k_new: list[float] = []
    for i in range(3):
        ei, dei, ki = e[i], de[i], state.K[i]
        # eps-regularised terminal term beta T_eps(e) and its slope (inlined terminal_term, the hot path)
        a = (ei if ei >= 0.0 else -ei) + eps
        pw = a**mu
        slope = beta * mu * pw / a
        term = beta * (pw - eps_mu)
        if ei < 0.0:
            term = -term
        if started:
            zi = state.z[i]
        else:  # z such that s = 0 at the first step: no reaching phase (integral sliding mode)
            zi = min(max(-(dei + lam * ei + term) / k, -z_max), z_max)
        s = dei + lam * ei + k * zi + term  # eq. (26)
        v_eq = acc_ref[i] - lam * dei - k * ei - slope * dei  # eq. (27), non-singular
        r = s / phi
        sat = 1.0 if r > 1.0 else (-1.0 if r < -1.0 else r)
        v.append(v_eq - ki * sat)  # eqs. (28)-(29)
        s_out.append(s)
        if not freeze[i]:
            zi = min(max(zi + ei * dt, -z_max), z_max)
        z_new.append(zi)
        ki += (alpha * (s if s >= 0.0 else -s) - sigma * (ki - k_min)) * dt  # eq. (30)
        k_new.append(k_min if ki < k_min else (k_max if ki > k_max else ki))
    return (
        (v[0], v[1], v[2]),
        (s_out[0], s_out[1], s_out[2]),
        ITASMCState((z_new[0], z_new[1], z_new[2]), (k_new[0], k_new[1], k_new[2]), True),
    )


def pd_step(
    e: tuple[float, float, float],
    de: tuple[float, float, float],
    acc_ref: tuple[float, float, float],
    gains: PDGains,
) -> tuple[float, float, float]:
    """Feedback linearisation with PD error dynamics: ``v = x_ref'' - kd e' - kp e``.

    No integral: a constant disturbance d leaves the offset ``d / kp``.
    """
    kp, kd = gains.kp, gains.kd
    return (
        acc_ref[0] - kd * de[0] - kp * e[0],
        acc_ref[1] - kd * de[1] - kp * e[1],
        acc_ref[2] - kd * de[2] - kp * e[2],
    )


class ThrustLead:
    """Compensation of the thrust lag: the command that brings the acting thrust to U1 in ``lead_time``.

    The motors (time constant ``tau``) act ``a' = (u - a) / tau`` on the collective thrust (the same
    near-the-operating-point approximation as the attitude model's lag on the moments). The acting thrust
    ``a`` is not measured: it is the lag run on the commands (:meth:`advance` every inner step of ``dt``).
    Holding ``u`` over ``T = lead_time`` gives ``a(T) = u + (a - u) beta``, ``beta = e^{-T/tau}``, so the
    command ``u = (U1 - beta a) / (1 - beta)`` reaches U1 at T (clipped to the motor bounds). Without lag
    (tau = 0) the command is U1 itself.
    """

    def __init__(self, tau: float, dt: float, lead_time: float, u1_min: float, u1_max: float) -> None:
        self.on = tau > 0.0
        self.alpha = math.exp(-dt / tau) if self.on else 0.0
        self.beta = math.exp(-lead_time / tau) if self.on else 0.0
        self.u1_min, self.u1_max = u1_min, u1_max
        self.acting = 0.0

    def reset(self, thrust: float) -> None:
        """Start at rest: the acting thrust equals ``thrust`` (N)."""
        self.acting = thrust

    def command(self, u1: float) -> float:
        """The thrust to command (N) for the desired acting thrust ``u1`` (N)."""
        if not self.on:
            return u1
        u = (u1 - self.beta * self.acting) / (1.0 - self.beta)
        return self.u1_min if u < self.u1_min else (self.u1_max if u > self.u1_max else u)

    def advance(self, command: float) -> None:
        """The acting thrust after one inner step of the command ``command`` (N)."""
        self.acting = command + (self.acting - command) * self.alpha


@dataclass(frozen=True)
class InversionLimits:
    """Limits applied when turning a desired acceleration into thrust and attitude references."""

    mass: float
    """The controller's model of the mass, kg."""
    g: float
    """Gravity, m/s^2."""
    tan_tilt_max: float
    """tan of the tilt limit."""
    min_lift_acc: float
    """Smallest admissible ``v3 + g``, m/s^2 (> 0)."""
    u1_min: float
    """Smallest collective thrust the motors give, N."""
    u1_max: float
    """Largest collective thrust the motors give, N."""
    tilt_lift: float = 0.0
    """Below this ``v3 + g`` (m/s^2) the tilt is computed against it, not against ``v3 + g`` (0: never)."""

    @classmethod
    def from_params(cls, params: VehicleParams, tilt_max: float, min_lift_acc: float) -> InversionLimits:
        """Limits from the airframe (motor bounds, :func:`half_authority_lift`), tilt limit, lift floor."""
        lo, hi = params.input_bounds()
        lift = max(min_lift_acc, 1.0e-3 * params.g)
        u1_min, u1_max = float(lo[0]), float(hi[0])
        tilt_lift = half_authority_lift(params.mass, params.g, u1_min, u1_max)
        return cls(params.mass, params.g, math.tan(tilt_max), lift, u1_min, u1_max, tilt_lift)


def half_authority_lift(mass: float, g: float, u1_min: float, u1_max: float) -> float:
    """The vertical specific force (m/s^2) at which the roll/pitch authority is half the one at hover.

    A roll or pitch moment speeds one rotor up and slows its opposite down, so at collective U1 its bound is
    proportional to ``min(U1 - U1_min, U1_max - U1)``. Below hover the slow side shrinks:
    ``m L - U1_min = A_hover / 2`` with ``A_hover = min(m g - U1_min, U1_max - m g)`` gives
    ``L = (U1_min + A_hover / 2) / m`` (``(g + U1_min / m) / 2`` when the slow side binds at hover).
    """
    a_hover = min(mass * g - u1_min, u1_max - mass * g)
    return (u1_min + 0.5 * max(a_hover, 0.0)) / mass


def thrust_and_attitude(
    v: tuple[float, float, float], yaw: float, lim: InversionLimits
) -> tuple[float, float, float, bool, bool]:
    """Invert eqs. (20)-(22): desired acceleration ``v`` (m/s^2) and yaw (rad) -> ``(U1, phi, theta)``.

    With ``a = v1/(v3+g)``, ``b = v2/(v3+g)``: ``theta = atan(a cos psi + b sin psi)``,
    ``phi = atan(cos theta (a sin psi - b cos psi))``, ``U1 = m (v3+g) / (cos phi cos theta)``.
    This is the paper's quadrant discussion in closed form: ``atan`` of these ratios is valid in every
    quadrant of psi because ``v3 + g > 0``.

    Limits, in priority order: ``v3 + g >= min_lift_acc``; the tilt (``cos phi cos theta`` is its cosine) is
    at most ``tilt_max`` and at most what ``U1_max`` allows while holding ``v3 + g`` (altitude first); the
    horizontal part of ``v`` is scaled down (direction kept) to meet them; U1 is clipped to the motor bounds.
    Low lift: below ``L = tilt_lift`` the tilt is computed against L, i.e. the horizontal demand is scaled
    by ``(v3 + g) / L`` (and ``limited_h`` set): the tilt reference's gain ``1 / (v3 + g)`` stops growing
    where the roll/pitch authority falls below half its hover value (``docs/control.md`` section 4).

    Returns
    -------
    u1, phi, theta, limited_h, limited_v
        Thrust (N), roll and pitch references (rad), and whether the horizontal / vertical demand was cut.
    """
    return invert_acceleration(
        v[0], v[1], v[2], yaw, lim.mass, lim.g, lim.tan_tilt_max, lim.min_lift_acc, lim.u1_min, lim.u1_max,
        lim.tilt_lift,
    )  # fmt: skip


def invert_acceleration(
    v1: float, v2: float, v3: float, yaw: float, mass: float, g: float, tan_tilt_max: float,
    min_lift_acc: float, u1_min: float, u1_max: float, tilt_floor: float,
) -> tuple[float, float, float, bool, bool]:  # fmt: skip
    """:func:`thrust_and_attitude` on plain floats, the limits as numbers.

    Math only, so that the lockstep's compiled kernel (:mod:`radarfly.control.batch_kernel`) compiles this
    very function.
    """
    lift = v3 + g
    limited_v = False
    if lift < min_lift_acc:
        lift = min_lift_acc
        limited_v = True
    tan_max = tan_tilt_max
    ratio = u1_max / (mass * lift)
    if ratio <= 1.0:
        tan_max = 0.0
        limited_v = True
    else:
        tan_max = min(tan_max, math.sqrt(ratio * ratio - 1.0))
    h = math.hypot(v1, v2)
    limited_h = False
    tilt_lift = lift if lift >= tilt_floor else tilt_floor  # the lift the tilt is computed against
    if tilt_lift > lift and h > 0.0:
        limited_h = True  # the horizontal acceleration is h lift / tilt_lift, below the demand
    hmax = tilt_lift * tan_max
    if h > hmax:
        scale = hmax / h
        v1, v2 = v1 * scale, v2 * scale
        limited_h = True
    a, b = v1 / tilt_lift, v2 / tilt_lift
    cp, sp = math.cos(yaw), math.sin(yaw)
    theta = math.atan(a * cp + b * sp)
    phi = math.atan(math.cos(theta) * (a * sp - b * cp))
    u1 = mass * lift / (math.cos(phi) * math.cos(theta))
    u1 = min(max(u1, u1_min), u1_max)
    return u1, phi, theta, limited_h, limited_v


def position_law_from_dict(table: dict[str, Any]) -> tuple[str, float | None]:
    """``(law, bandwidth override)`` from the ``[controller.position]`` table, keys checked."""
    check_keys(table, POSITION_KEYS, "controller.position")
    law = table.get("law", "itasmc")
    if law not in ("itasmc", "pd"):
        raise ScenarioError("controller.position.law", f"must be 'itasmc' or 'pd', got {law!r}")
    bw = table.get("bandwidth")
    bandwidth = None if bw is None else number(bw, "position.bandwidth", lo=0.0, hi=1.0e3)
    if law == "pd":
        extra = set(table) - {"law", "bandwidth"}
        if extra:
            key = sorted(extra)[0]
            raise ScenarioError(
                f"controller.position.{key}", "is an IT-ASMC gain; the 'pd' law takes only bandwidth"
            )
    return str(law), bandwidth
