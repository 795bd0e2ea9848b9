"""Time in the world (issue 13): detected / exposure / margins of radars that appear and move, against
closed forms on flat ground and against still radars placed where the mover is on hills."""

from __future__ import annotations

import tomllib
from pathlib import Path

import numpy as np
import pytest

import radarfly as rf
from radarfly.scenario import Scenario
from radarfly.world import Radar, Terrain, World, pd_from_snr

BOUNDS = [[0.0, 1000.0], [0.0, 1000.0], [0.0, 300.0]]
GROUND = 20.0


def flat_world(*radars: Radar) -> World:
    return World(Terrain.flat(GROUND), list(radars), BOUNDS)


def points_and_times(n: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    p = np.column_stack([rng.uniform(0, 1000, n), rng.uniform(0, 1000, n), GROUND + rng.uniform(-3, 250, n)])
    return p, rng.uniform(0.0, 200.0, n)


def test_moving_radar_detected_is_the_sphere_round_the_moved_antenna_on_flat_ground():
    # 4 m/s east and 1.5 m/s north from (300, 400): it reaches x = 1000 at t = 175 s and stops there
    mover = Radar("M", 300.0, 400.0, 150.0, mast=8.0, velocity=(4.0, 1.5))
    world = flat_world(mover)
    p, t = points_and_times(40_000, 1)
    tc = np.minimum(t, (1000.0 - 300.0) / 4.0)
    antenna = np.column_stack([300.0 + 4.0 * tc, 400.0 + 1.5 * tc, np.full_like(t, GROUND + 8.0)])
    dist = np.linalg.norm(p - antenna, axis=1)
    above = p[:, 2] > GROUND
    expected = above & (dist <= 150.0)
    got = world.detected(p, t)
    assert expected.sum() > 500 and (~expected).sum() > 2_000  # both sides are exercised
    np.testing.assert_array_equal(got, expected)
    # with a margin: the sphere R + margin
    np.testing.assert_array_equal(world.detected(p, t, margin=25.0), above & (dist <= 175.0))
    # the exposure: the free-space Pd of the slant range within 2.5 R, 0 beyond (and below the ground)
    pd = np.where(above & (dist <= 2.5 * 150.0), mover.pd(dist), 0.0)
    np.testing.assert_allclose(world.exposure(p, t), pd, rtol=0, atol=1e-15)
    np.testing.assert_allclose(world.radar_margin(p, t)[:, 0], dist - 150.0, rtol=0, atol=1e-9)
    # a scalar t is every point at that time; None is t = 0
    a0 = np.array([300.0, 400.0, GROUND + 8.0])
    np.testing.assert_array_equal(world.detected(p), above & (np.linalg.norm(p - a0, axis=1) <= 150.0))
    a50 = np.array([500.0, 475.0, GROUND + 8.0])
    np.testing.assert_array_equal(world.detected(p, 50.0), above & (np.linalg.norm(p - a50, axis=1) <= 150.0))


def test_pop_up_is_silent_before_appears_at_and_detects_after():
    still = Radar("S", 200.0, 200.0, 100.0)
    popup = Radar("P", 700.0, 700.0, 120.0, appears_at=30.0)
    world = flat_world(still, popup)
    near_popup = np.array([[700.0, 700.0, 80.0], [760.0, 700.0, 60.0]])
    near_still = np.array([[220.0, 210.0, 60.0]])
    for t, seen in ((0.0, False), (29.999, False), (30.0, True), (500.0, True)):
        np.testing.assert_array_equal(world.detected(near_popup, t), [seen, seen])
        assert bool(world.detected(near_still, t)[0])  # the still radar is on throughout
        expo = world.exposure(near_popup, t)
        assert (expo > 0.5).all() if seen else (expo == 0.0).all()
        m = world.radar_margin(near_popup, t)[:, 1]
        assert np.isfinite(m).all() if seen else np.isinf(m).all()
    assert not world.detected(near_popup).any()  # t = None: the radars on at 0
    # per-point times straddling appears_at
    np.testing.assert_array_equal(world.detected(near_popup, np.array([10.0, 31.0])), [False, True])
    pd = world.per_radar_pd(near_popup, 40.0)
    d = np.linalg.norm(near_popup - popup.bind(world.terrain).antenna, axis=1)
    np.testing.assert_allclose(pd[:, 1], pd_from_snr(popup.snr_at_range * (120.0 / d) ** 4, popup.pfa))


def test_still_world_ignores_t_bit_for_bit():
    radars = [Radar("A", 300.0, 300.0, 150.0), Radar("B", 700.0, 600.0, 200.0)]
    world = World(Terrain.hills([(500.0, 450.0, 80.0, 60.0)]), radars, BOUNDS)
    assert not world.has_timed_radars
    p, t = points_and_times(5_000, 2)
    np.testing.assert_array_equal(world.detected(p, t), world.detected(p))
    np.testing.assert_array_equal(world.exposure(p, t), world.exposure(p))
    np.testing.assert_array_equal(world.visible(p, 3.0), world.visible(p))


def test_mover_on_hills_sees_as_a_still_radar_placed_where_it_is():
    hills = Terrain.hills([(380.0, 420.0, 120.0, 40.0), (520.0, 560.0, 90.0, 40.0)])
    mover = Radar("M", 200.0, 300.0, 300.0, velocity=(3.0, 2.0))
    world = World(hills, [mover], BOUNDS)
    rng = np.random.default_rng(3)
    n = 6_000
    p = np.column_stack([rng.uniform(0, 1000, n), rng.uniform(0, 1000, n), np.zeros(n)])
    p[:, 2] = hills.height(p[:, 0], p[:, 1]) + rng.uniform(1.0, 40.0, n)
    for t in (0.0, 40.0, 100.0):
        x, y = 200.0 + 3.0 * t, 300.0 + 2.0 * t
        still = World(hills, [Radar("S", x, y, 300.0)], BOUNDS)  # its own horizon table
        got, ref = world.detected(p, t), still.detected(p)
        assert ref.sum() > 300 and (~ref & (still.radar_margin(p)[:, 0] < 0)).sum() > 50  # masking matters
        assert np.mean(got == ref) > 0.995  # exact ray march against the table (bins of a few m)
        np.testing.assert_allclose(world.radar_margin(p, t), still.radar_margin(p), atol=1e-9)


def test_time_shapes_and_errors():
    world = flat_world(Radar("M", 500.0, 500.0, 100.0, velocity=(1.0, 0.0)))
    p = np.full((2, 3, 3), [500.0, 500.0, 60.0])
    assert world.detected(p, np.zeros((2, 3))).shape == (2, 3)
    assert world.radar_margin(p, 1.0).shape == (2, 3, 1)
    with pytest.raises(ValueError, match="one time per point"):
        world.detected(p, np.zeros(4))


# ---- validation at load (item 1) ----------------------------------------------------------------------


def _ridge_with(radar: dict) -> dict:
    d = tomllib.loads((Path(__file__).resolve().parents[1] / "scenarios" / "ridge.toml").read_text())
    d["radars"].append(radar)
    return d


def test_start_inside_a_radar_on_at_0_is_refused_and_a_pop_up_on_the_start_is_allowed():
    on_top = {"name": "P", "position": [60.0, 60.0], "range": 80.0}
    with pytest.raises(rf.ScenarioError, match="mission.start") as info:
        Scenario.from_dict(_ridge_with(on_top))
    assert "on at t = 0" in str(info.value)
    scn = Scenario.from_dict(_ridge_with({**on_top, "appears_at": 5.0}))
    world = World.from_scenario(scn)
    start = np.array([[50.0, 50.0, float(world.terrain.height(50.0, 50.0)) + 20.0]])
    assert not world.detected(start)[0] and world.detected(start, 5.0)[0]
    # a mover that drives onto the start later is allowed too (where it stands at 0 is what is checked)
    Scenario.from_dict(_ridge_with({"position": [400.0, 60.0], "range": 80.0, "velocity": [-4.0, 0.0]}))


def test_a_moving_radar_outside_the_bounds_is_refused_naming_its_velocity():
    with pytest.raises(rf.ScenarioError) as info:
        Scenario.from_dict(_ridge_with({"position": [1200.0, 500.0], "range": 80.0, "velocity": [-3.0, 0.0]}))
    assert info.value.field == "radars[5].velocity"
    # a still radar outside the bounds stays allowed (it never moves)
    Scenario.from_dict(_ridge_with({"position": [1200.0, 500.0], "range": 80.0}))


def test_paper_records_count_masked_coverage_at_each_steps_time() -> None:
    # a pop-up (on at 5 s) behind a 60 m hill from a point 100 m away, inside its 200 m coverage: masked
    # coverage only from 5 s on, 5.0 s of a 10 s log (the record read the radars on at t = 0 before)
    import types

    from radarfly.experiments.records import masked_coverage_time

    world = World(
        Terrain.hills([(50.0, 0.0, 60.0, 10.0)]),
        [Radar("P", 0.0, 0.0, 200.0, mast=5.0, appears_at=5.0)],
        [[-300.0, 300.0], [-300.0, 300.0], [0.0, 200.0]],
    )

    class Log(types.SimpleNamespace):  # the members of a FlightLog the record reads
        def __len__(self) -> int:
            return len(self.t)

    t = 0.1 * np.arange(100)
    flown = Log(t=t, pos=np.tile([100.0, 0.0, 20.0], (100, 1)), dt=0.1)
    assert not bool(world.visible(flown.pos[:1], 6.0)[0, 0])  # the hill masks it
    assert masked_coverage_time(world, flown) == pytest.approx(5.0, abs=1e-9)
