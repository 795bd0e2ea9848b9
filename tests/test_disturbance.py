"""Disturbances: the gust process's statistics, determinism, noise, and the mismatched plant."""

from __future__ import annotations

import math

import numpy as np
import pytest

from radarfly.scenario import DisturbanceConfig
from radarfly.sim.disturbance import DisturbanceModel
from radarfly.vehicle import QuadState, VehicleParams


def test_gust_process_has_stated_std_and_correlation() -> None:
    cfg = DisturbanceConfig(gust_std=1.5, gust_tau=0.5, drag=(0.2, 0.2, 0.2))
    d = DisturbanceModel.from_config(cfg, np.random.default_rng(0))
    dt, n = 0.05, 100_000
    g = np.empty((n, 3))
    for i in range(n):
        d.external(0.0, dt)
        g[i] = d.gust
    assert np.std(g, axis=0) == pytest.approx([1.5] * 3, rel=0.05)
    lag1 = np.mean([np.corrcoef(g[:-1, k], g[1:, k])[0, 1] for k in range(3)])
    assert lag1 == pytest.approx(math.exp(-dt / 0.5), abs=0.01)


def test_same_seed_same_draws() -> None:
    cfg = DisturbanceConfig(gust_std=1.0, drag=(0.1, 0.1, 0.1), noise_pos_std=0.01)
    a = DisturbanceModel.from_config(cfg, np.random.default_rng(7))
    b = DisturbanceModel.from_config(cfg, np.random.default_rng(7))
    s = QuadState()
    for _ in range(50):
        assert a.external(0.0, 0.01) == b.external(0.0, 0.01)
        np.testing.assert_array_equal(a.measure(s).pos, b.measure(s).pos)


def test_wind_needs_drag() -> None:
    with pytest.raises(ValueError, match="drag"):
        DisturbanceConfig(wind=(3.0, 0.0, 0.0))


def test_noise_off_returns_state_itself_and_on_has_std() -> None:
    s = QuadState(pos=[1, 2, 3])
    off = DisturbanceModel.from_config(DisturbanceConfig(), np.random.default_rng(0))
    assert off.measure(s) is s
    on = DisturbanceModel.from_config(DisturbanceConfig(noise_pos_std=0.01), np.random.default_rng(0))
    samples = np.array([on.measure(s).pos for _ in range(20000)])
    assert np.std(samples, axis=0) == pytest.approx([0.01] * 3, rel=0.05)
    assert np.mean(samples, axis=0) == pytest.approx([1, 2, 3], abs=5e-4)


def test_plant_params_scaled() -> None:
    d = DisturbanceModel.from_config(
        DisturbanceConfig(mass_scale=1.2, inertia_scale=0.9), np.random.default_rng(0)
    )
    p = d.plant_params(VehicleParams())
    assert p.mass == pytest.approx(0.698 * 1.2) and p.Izz == pytest.approx(0.006 * 0.9)
    assert p.ct == VehicleParams().ct
