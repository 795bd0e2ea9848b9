"""The array looks of a few samples (radarfly.world.step_looks) and their compiled loops."""

from __future__ import annotations

import numpy as np
import pytest

import radarfly as rf
from radarfly.world import step_looks_kernel
from radarfly.world.flight_detection import look_pd, still_reach
from radarfly.world.looks import look_model
from radarfly.world.step_looks import step_looks

RIDGE = rf.load_scenario("scenarios/ridge.toml")


def _popup_ridge(swerling: int = 0) -> rf.Scenario:
    """The ridge with two of its radars popping up late, optionally Swerling 1 (closed-form looks)."""
    d = RIDGE.model_dump(mode="json")
    for r in d["radars"][:2]:
        r["appears_at"] = 40.0
    for r in d["radars"]:
        r["swerling"] = swerling
    return rf.Scenario.from_dict(d)


def _samples(world: rf.World, m: int, seed: int) -> tuple[np.ndarray, ...]:
    rng = np.random.default_rng(seed)
    b = world.bounds
    p = np.column_stack([rng.uniform(b[0, 0], b[0, 1], m), rng.uniform(b[1, 0], b[1, 1], m)])
    p = np.column_stack([p, world.terrain.height(p[:, 0], p[:, 1]) + rng.uniform(-5.0, 120.0, m)])
    euler = rng.uniform(-0.6, 0.6, (m, 3)) * [1.0, 1.0, 5.0]
    t = rng.uniform(0.0, 80.0, m)
    return p, euler, t, np.asarray(world.terrain.height(p[:, 0], p[:, 1]), dtype=float)


def _evaluate(world: rf.World, compiled: bool, p, euler, t, ground):
    models = [look_model(r, world.rcs) for r in world.radars]
    looks = step_looks(world, models, world.rcs)
    assert looks is not None
    if not compiled:
        looks.compiled = looks.compiled_pd = False
    d, counted, movers = looks.ranges(p, t, ground)
    return looks, d, counted, looks.pd(p, euler, d, counted, movers)


@pytest.mark.skipif(not step_looks_kernel.AVAILABLE, reason="the compiled loops need numba (fast extra)")
@pytest.mark.parametrize("scenario", ["ridge", "popups", "swerling1"])
def test_compiled_looks_equal_the_numpy_path(scenario):
    scn = {"ridge": RIDGE, "popups": _popup_ridge(), "swerling1": _popup_ridge(1)}[scenario]
    world = rf.World.from_scenario(scn)
    p, euler, t, ground = _samples(world, 3000, 4)
    fast, d1, c1, pd1 = _evaluate(world, True, p, euler, t, ground)
    assert fast.compiled and fast.compiled_pd == (scenario != "swerling1")
    _, d0, c0, pd0 = _evaluate(world, False, p, euler, t, ground)
    # the pairs that count: some seen, some masked by the hills, some off (pop-ups) or out of reach
    assert 500 < c0.sum() < c0.size - 500
    assert np.array_equal(c1, c0)
    np.testing.assert_allclose(d1, d0, rtol=1e-12, atol=0.0)
    np.testing.assert_allclose(pd1, pd0, rtol=1e-12, atol=1e-15)
    if scenario == "popups":
        assert np.isinf(d1[t < 40.0, :2]).all() and np.isfinite(d1[t >= 40.0, :2]).all()


@pytest.mark.parametrize("compiled", [False, True])
def test_step_looks_equal_the_flight_metric_radar_by_radar(compiled):
    """Against the per-radar code of the flight metric (still_reach and look_pd), an independent path."""
    if compiled and not step_looks_kernel.AVAILABLE:
        pytest.skip("the compiled loops need numba (fast extra)")
    world = rf.World.from_scenario(RIDGE)
    p, euler, _t, ground = _samples(world, 2000, 9)
    t = np.zeros(len(p))
    _, d, counted, pd = _evaluate(world, compiled, p, euler, t, ground)
    ok = np.ones(len(p), dtype=bool)
    for j, radar in enumerate(world.radars):
        dj, sees = still_reach(world, radar, p)
        sees &= p[:, 2] > ground
        expect = look_pd(world, radar, look_model(radar, world.rcs), world.rcs, t, p, euler, ok, dj, sees)
        np.testing.assert_allclose(d[:, j], dj, rtol=1e-12)
        assert np.array_equal(counted[:, j], sees & (dj <= radar.exposure_range))
        np.testing.assert_allclose(pd[:, j], expect, rtol=1e-12, atol=1e-15)
    assert 0.05 < counted.mean() < 0.95 and pd.max() > 0.5
