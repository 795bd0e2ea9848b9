"""Disturbances of a flight: wind and gusts through drag, a force, a mismatched plant, measurement noise.

Wind and gusts act through linear drag; the plant may differ from the controller's model (mass, inertia);
all randomness comes from one seeded Generator.

Gusts are a first-order Gauss-Markov process per axis (an Ornstein-Uhlenbeck process, the simplest
coloured-noise gust model; a Dryden filter is the aerospace refinement), discretised exactly:
``g_{k+1} = a g_k + sigma sqrt(1 - a^2) n_k`` with ``a = exp(-dt / tau)``, so its stationary standard
deviation is ``gust_std`` whatever the step. The process starts from its stationary distribution.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from radarfly.scenario import DisturbanceConfig
from radarfly.vehicle import ExternalInput, QuadState, VehicleParams


@dataclass
class DisturbanceModel:
    """The disturbance side of a flight; build with :meth:`from_config`."""

    cfg: DisturbanceConfig
    """The scenario's ``[disturbance]`` section."""
    rng: np.random.Generator
    """The flight's random stream (gusts, then noise draws, in call order)."""
    gust: np.ndarray
    """Current gust velocity, inertial frame, m/s."""

    @classmethod
    def from_config(cls, cfg: DisturbanceConfig | None, rng: np.random.Generator) -> DisturbanceModel:
        """A model at t = 0 with the gust drawn from its stationary distribution."""
        cfg = cfg or DisturbanceConfig()
        gust = rng.normal(0.0, cfg.gust_std, 3) if cfg.gust_std > 0.0 else np.zeros(3)
        return cls(cfg, rng, gust)

    def __post_init__(self) -> None:
        cfg = self.cfg
        # the constant parts of external_terms as floats, and its gust factors per step length
        self._force = tuple(float(f) for f in cfg.force)
        self._wind = tuple(float(w) for w in cfg.wind)
        self._drag = tuple(float(d) for d in cfg.drag)
        self._gust_key, self._gust_a, self._gust_b = math.nan, 0.0, 0.0
        self._noise = (cfg.noise_pos_std, cfg.noise_vel_std, cfg.noise_att_std, cfg.noise_rate_std)

    def plant_params(self, nominal: VehicleParams) -> VehicleParams:
        """The plant's parameters: the controller's model with mass and inertia scaled."""
        return nominal.scaled(self.cfg.mass_scale, self.cfg.inertia_scale)

    def external(self, t: float, dt: float) -> ExternalInput:
        """Forces held over the next plant step of ``dt`` s starting at ``t``; advances the gusts."""
        cfg = self.cfg
        if cfg.gust_std > 0.0:
            a = math.exp(-dt / cfg.gust_tau)
            self.gust = a * self.gust + cfg.gust_std * math.sqrt(1.0 - a * a) * self.rng.standard_normal(3)
        wind = np.asarray(cfg.wind, dtype=float) + self.gust
        return ExternalInput(
            force=tuple(float(f) for f in cfg.force),  # type: ignore[arg-type]
            wind=(float(wind[0]), float(wind[1]), float(wind[2])),
            drag=tuple(float(d) for d in cfg.drag),  # type: ignore[arg-type]
        )

    def external_terms(self, t: float, dt: float) -> tuple[float, ...]:
        """:meth:`external` as the 9 floats (force, wind, drag) the plant reads; the same draws and numbers.

        The gust update ``a g + (sigma sqrt(1 - a^2)) n`` per axis in floats, as numpy computes it
        element-wise (tested equal, bitwise); the gust state stays in :attr:`gust`.
        """
        cfg = self.cfg
        w0, w1, w2 = self._wind
        if cfg.gust_std > 0.0:
            if dt != self._gust_key:
                a = math.exp(-dt / cfg.gust_tau)
                self._gust_key, self._gust_a, self._gust_b = dt, a, cfg.gust_std * math.sqrt(1.0 - a * a)
            a, b = self._gust_a, self._gust_b
            n0, n1, n2 = self.rng.standard_normal(3).tolist()
            g0, g1, g2 = self.gust.tolist()
            g0, g1, g2 = a * g0 + b * n0, a * g1 + b * n1, a * g2 + b * n2
            self.gust = np.array((g0, g1, g2))
            w0, w1, w2 = w0 + g0, w1 + g1, w2 + g2
        else:
            g0, g1, g2 = self.gust.tolist()
            w0, w1, w2 = w0 + g0, w1 + g1, w2 + g2
        return (*self._force, w0, w1, w2, *self._drag)

    def measure_vector(self, x: list[float], motor_speeds: list[float] | None = None) -> QuadState:
        """:meth:`measure` of the state ``[pos, vel, euler, omega]`` given as 12 floats (and its speeds).

        The same draw and numbers (``x_i + std n_i`` per component, tested equal bitwise), without the
        intermediate state; a new :class:`QuadState` also without noise.
        """
        ms = None if motor_speeds is None else np.array(motor_speeds, dtype=float)
        if not self.has_noise:
            return QuadState.from_vector(np.array(x), ms)
        sp, sv, sa, sr = self._noise
        n = self.rng.standard_normal(12).tolist()
        arr = np.array(
            [
                x[0] + sp * n[0], x[1] + sp * n[1], x[2] + sp * n[2],
                x[3] + sv * n[3], x[4] + sv * n[4], x[5] + sv * n[5],
                x[6] + sa * n[6], x[7] + sa * n[7], x[8] + sa * n[8],
                x[9] + sr * n[9], x[10] + sr * n[10], x[11] + sr * n[11],
            ]
        )  # fmt: skip
        return QuadState.from_vector(arr, ms)

    @property
    def has_noise(self) -> bool:
        """True when any measurement noise is on."""
        c = self.cfg
        return c.noise_pos_std > 0 or c.noise_vel_std > 0 or c.noise_att_std > 0 or c.noise_rate_std > 0

    def measure(self, state: QuadState) -> QuadState:
        """What the controller sees: ``state`` plus seeded Gaussian noise (``state`` itself without noise)."""
        if not self.has_noise:
            return state
        c, n = self.cfg, self.rng.standard_normal(12)
        return QuadState(
            pos=state.pos + c.noise_pos_std * n[0:3],
            vel=state.vel + c.noise_vel_std * n[3:6],
            euler=state.euler + c.noise_att_std * n[6:9],
            omega=state.omega + c.noise_rate_std * n[9:12],
            motor_speeds=state.motor_speeds,
        )


def disturbance_text(d: DisturbanceConfig) -> str:
    """Format the non-default keys of a ``[disturbance]`` section as ``key = value`` pairs."""
    default = type(d)()
    return ", ".join(f"{k} = {v}" for k, v in d.model_dump().items() if v != getattr(default, k))
