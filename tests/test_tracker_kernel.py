"""DetectionTracker's compiled step (radarfly.world.tracker_kernel) against its array path and the metric."""

from __future__ import annotations

import math

import numpy as np
import pytest

import radarfly as rf
from radarfly.world import tracker_kernel
from radarfly.world.flight_detection import DetectionTracker, combine_step, flight_detection

RIDGE = rf.load_scenario("scenarios/ridge.toml")
DT = 0.05  # 3000 samples span 150 s: the pop-ups below come on at 40 s


def _popup_ridge() -> rf.Scenario:
    d = RIDGE.model_dump(mode="json")
    for r in d["radars"][:2]:
        r["appears_at"] = 40.0
    return rf.Scenario.from_dict(d)


def _track(world: rf.World, m: int, seed: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Points -5 to 120 m above the terrain (seen, masked, out of reach), the farthest from a radar first."""
    rng = np.random.default_rng(seed)
    b = world.bounds
    xy = np.column_stack([rng.uniform(b[0, 0], b[0, 1], m), rng.uniform(b[1, 0], b[1, 1], m)])
    ground = np.asarray(world.terrain.height(xy[:, 0], xy[:, 1]), dtype=float)
    pos = np.column_stack([xy, ground + rng.uniform(-5.0, 120.0, m)])
    euler = rng.uniform(-0.6, 0.6, (m, 3)) * [1.0, 1.0, 5.0]
    antennas = np.array([r.antenna for r in world.radars])
    nearest = np.linalg.norm(pos[:, None, :] - antennas[None], axis=-1).min(axis=1)
    order = np.argsort(-nearest)  # closing in on the radars: the largest Pd so far grows along the track
    return pos[order], euler[order], ground[order]


@pytest.mark.skipif(not tracker_kernel.AVAILABLE, reason="the compiled step needs numba (fast extra)")
@pytest.mark.parametrize("scenario", ["ridge", "popups"])
def test_compiled_tracker_equals_the_array_path(scenario):
    world = rf.World.from_scenario(RIDGE if scenario == "ridge" else _popup_ridge())
    pos, euler, ground = _track(world, 3000, 5)
    pos[-1, 2] = np.nan  # a failed flight's last sample: the compiled call hands it to the array path
    fast, spec = DetectionTracker(world, DT, capacity=64), DetectionTracker(world, DT, capacity=64)
    spec.compiled = False
    assert fast.compiled
    seen, between = 0, 0
    for a in range(0, len(pos), 2):
        rows = slice(a, a + 2)
        s1 = fast.extend(pos[rows], euler[rows], ground[rows])
        s0 = spec.extend(pos[rows], euler[rows], ground[rows])
        np.testing.assert_allclose(s1, s0, rtol=1e-12, atol=0.0)
        assert np.array_equal(fast.sees_now, spec.sees_now)
        np.testing.assert_allclose(fast.distance_now, spec.distance_now, rtol=1e-12, atol=0.0)
        np.testing.assert_allclose(fast.pd_now, spec.pd_now, rtol=1e-12, atol=0.0)
        assert fast.probability == pytest.approx(spec.probability, rel=1e-12, abs=0.0)
        seen += int(spec.sees_now.sum())
        between += 0.0 < spec.probability < 0.99
    assert 500 < seen < 4 * len(pos)  # looks counted and masked (5 radars, 1500 calls)
    assert between > 10  # P(seen) compared while it grows, not only once it has reached 1
    for a, b in zip(fast.track(), spec.track(), strict=True):
        assert np.array_equal(a, b, equal_nan=True)
    t = DT * np.arange(len(pos))
    p_all, per_radar = flight_detection(world, t, pos, euler, DT).probabilities
    assert fast.probability == pytest.approx(p_all, rel=1e-12, abs=0.0)
    np.testing.assert_allclose(fast.per_radar, per_radar, rtol=1e-12, atol=0.0)


def test_combine_step_is_one_minus_the_product_of_misses():
    rng = np.random.default_rng(2)
    for _ in range(200):
        pd = rng.uniform(0.0, 1.0, rng.integers(0, 12)) ** 3
        assert combine_step(pd) == pytest.approx(1.0 - np.prod(1.0 - pd), rel=1e-12, abs=1e-15)
    assert combine_step(np.array([0.3, 1.0])) == 1.0
    empty = combine_step(np.zeros(0))
    assert empty == 0.0 and math.copysign(1.0, empty) == 1.0  # never -0.0
