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
