"""Issue 16 wired in: the world's look models, the defaults bit for bit, the cumulative detection probability
of a flight against independent computations, a masked radar adding nothing."""

from __future__ import annotations

import dataclasses
import types

import numpy as np
import pytest

from radarfly.world import Radar, Terrain, World, pd_from_snr, snr_for_pd
from radarfly.world.detection import pd_swerling0, pd_swerling1, snr_required
from radarfly.world.flight_detection import detection_metrics, flight_detection, scanned_detection
from radarfly.world.looks import DEFAULT_CUTOFF_FACTOR, cutoff_pd, look_model, point_look
from radarfly.world.radar import EXPOSURE_RANGE_FACTOR
from radarfly.world.rcs import DEFAULT_RCS, AspectRCS

# ridge's world and first three radars, as tests/test_world.py and tests/test_cbf.py write them: data,
# alike on purpose (each test file states the world it checks)
BOUNDS = [[0.0, 1000.0], [0.0, 1000.0], [0.0, 200.0]]
HILLS = [(300.0, 600.0, 120.0, 120.0), (650.0, 350.0, 100.0, 100.0), (700.0, 750.0, 80.0, 90.0)]
RADARS = [
    Radar("R1", 250.0, 250.0, 220.0),
    Radar("R2", 500.0, 550.0, 250.0),
    Radar("R3", 800.0, 200.0, 200.0),
]


def _points(world: World, n: int, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    x, y = rng.uniform(0.0, 1000.0, n), rng.uniform(0.0, 1000.0, n)
    return np.column_stack([x, y, world.terrain.height(x, y) + rng.uniform(-5.0, 150.0, n)])


def _todays_exposure(world: World, p: np.ndarray) -> np.ndarray:
    """The first round's exposure written out: North at SNR_R (R/r)^4, masked, cut off at 2.5 R."""
    pd = np.zeros((len(p), len(world.radars)))
    for k, r in enumerate(world.radars):
        d = np.linalg.norm(p - r.antenna, axis=1)
        snr = float(snr_for_pd(r.pd_at_range, r.pfa)) * (r.coverage_radius / d) ** 4
        pd[:, k] = np.where(r.visible(p) & (d <= 2.5 * r.coverage_radius), pd_from_snr(snr, r.pfa), 0.0)
    return 1.0 - np.prod(1.0 - pd, axis=-1)


@pytest.fixture(scope="module")
def world() -> World:
    return World(Terrain.hills(HILLS), RADARS, BOUNDS)


# ---- the defaults keep today's model -------------------------------------------------------------------


def test_defaults_attach_no_look_and_keep_todays_exposure_and_detection_bit_for_bit(world: World) -> None:
    assert world.rcs == DEFAULT_RCS and all(r.point_look is None for r in world.radars)
    assert all(r.exposure_range == 2.5 * r.coverage_radius for r in world.radars)
    p = _points(world, 4000, 1)
    np.testing.assert_array_equal(world.exposure(p), _todays_exposure(world, p))
    # the same world given the default cross-section explicitly, and the scenario path, are the same world
    same = World(world.terrain, RADARS, BOUNDS, rcs=AspectRCS(0.02, 0.03, 0.05, 0.05))
    np.testing.assert_array_equal(same.exposure(p), world.exposure(p))
    np.testing.assert_array_equal(same.detected(p), world.detected(p))
    assert DEFAULT_CUTOFF_FACTOR == EXPOSURE_RANGE_FACTOR


@pytest.mark.parametrize(
    "change",
    [{"scan_period": 2.0}, {"swerling": 3}, {"rcs_reference": 0.01}, {"vehicle": AspectRCS(front=0.01)}],
)
def test_any_new_field_switches_to_the_exact_look(world: World, change: dict) -> None:
    rcs = change.pop("vehicle", DEFAULT_RCS)
    radars = [dataclasses.replace(r, **change) for r in RADARS]
    w = World(world.terrain, radars, BOUNDS, rcs=rcs)
    assert all(r.point_look is not None for r in w.radars)
    r = w.radars[0]
    d = np.linspace(20.0, r.exposure_range, 50)
    ratio = rcs.mean / (r.rcs_reference or rcs.mean)
    snr = float(snr_required(r.pd_at_range, r.pfa, r.swerling)) * ratio * (r.coverage_radius / d) ** 4
    exact = {0: pd_swerling0, 1: pd_swerling1}.get(r.swerling)
    if exact is not None:
        np.testing.assert_allclose(r.pd(d), exact(snr, r.pfa), atol=1e-6)
    # detection (the coverage sphere of `range`) does not depend on the look model
    p = _points(world, 2000, 2)
    np.testing.assert_array_equal(w.detected(p), world.detected(p))


def test_range_keeps_its_meaning_and_the_cutoff_grows_with_fluctuation(world: World) -> None:
    w = World(world.terrain, [dataclasses.replace(r, swerling=1) for r in RADARS], BOUNDS)
    for r in w.radars:
        assert float(r.pd(r.coverage_radius)) == pytest.approx(0.9, abs=1e-12)  # rcs_reference = the mean
        # the cut-off: one look at the largest aspect has today's Pd at 2.5 R there (6.7e-5)
        model = look_model(r, DEFAULT_RCS)
        assert float(model.pd(r.exposure_range, 0.05)) == pytest.approx(cutoff_pd(r), rel=1e-6)
        assert r.exposure_range > 4.0 * r.coverage_radius
    assert cutoff_pd(RADARS[0]) == pytest.approx(float(pd_from_snr(snr_for_pd(0.9, 1e-6) / 2.5**4, 1e-6)))


# ---- along a flight ------------------------------------------------------------------------------------


def _flat_world(radar: Radar, rcs: AspectRCS = DEFAULT_RCS, masking: bool = True) -> World:
    return World(Terrain.flat(0.0), [radar], BOUNDS, terrain_masking=masking, rcs=rcs)


def _track(n: int, dt: float, y: float = 300.0, z: float = 60.0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    t = dt * np.arange(n)
    pos = np.column_stack([100.0 + 6.0 * t, np.full(n, y), np.full(n, z)])
    return t, pos, np.zeros((n, 3))  # level, yaw 0: nose along +x


@pytest.mark.parametrize(("swerling", "y"), [(0, 300.0), (1, 550.0)])
def test_flight_probability_against_a_hand_computation(swerling: int, y: float) -> None:
    # a level flight along +x at y = 300 past a radar at (500, 0): its looks every 2 s, the aspect by hand
    radar = Radar("R", 500.0, 0.0, 250.0, mast=10.0, scan_period=2.0, swerling=swerling)
    w = _flat_world(radar)
    dt = 0.01
    t, pos, euler = _track(12001, dt, y=y)  # 120 s, 100 -> 820 m
    fd = flight_detection(w, t, pos, euler, dt)
    looks = np.arange(0.0, 120.0 + 1e-9, 2.0)
    np.testing.assert_array_equal(fd.look_index[0], np.rint(looks / dt).astype(int))
    p = pos[np.rint(looks / dt).astype(int)]
    d = p - np.array([500.0, 0.0, 10.0])
    dist = np.linalg.norm(d, axis=1)
    u = d / dist[:, None]  # level, yaw 0: the body frame is the inertial frame; z > 0 = radar below: bottom
    sigma = 0.02 * u[:, 0] ** 2 + 0.03 * u[:, 1] ** 2 + 0.05 * u[:, 2] ** 2
    snr = float(snr_required(0.9, 1e-6, swerling)) * sigma / DEFAULT_RCS.mean * (250.0 / dist) ** 4
    pd = (pd_swerling0 if swerling == 0 else pd_swerling1)(snr, 1e-6)
    pd = np.where(dist <= w.radars[0].exposure_range, pd, 0.0)
    expected = 1.0 - np.prod(1.0 - pd)
    p_all, per = fd.probabilities
    assert p_all == pytest.approx(expected, abs=2e-6) and per[0] == p_all
    assert 0.05 < expected < 0.999  # the case is not void
    curve, per_curve = fd.over_time()
    assert curve[-1] == pytest.approx(p_all, rel=1e-12) and np.all(np.diff(curve) >= -1e-15)
    # flat between looks: it changes only at the look samples
    assert set(np.flatnonzero(np.diff(curve) != 0.0) + 1) <= set(fd.look_index[0].tolist())


def test_a_continuous_look_watches_every_step_as_one_correlated_look() -> None:
    radar = Radar("R", 500.0, 0.0, 250.0, mast=10.0, swerling=1)
    w = _flat_world(radar)
    t, pos, euler = _track(500, 0.02, y=500.0)
    fd = flight_detection(w, t, pos, euler, 0.02)
    np.testing.assert_array_equal(fd.look_index[0], np.arange(500))
    assert fd.continuous == [True]
    # P = the largest Pd met (a single threshold draw), not 1 - prod over 500 looks
    p_all, (p_r,) = fd.probabilities
    assert p_r == pytest.approx(float(np.max(fd.pd[0])), rel=1e-12) and p_all == pytest.approx(p_r, rel=1e-12)
    independent = 1.0 - float(np.prod(1.0 - fd.pd[0]))
    assert p_r < independent  # the lower bound of the independent-looks product
    curve = fd.over_time()[0]
    np.testing.assert_allclose(curve, np.maximum.accumulate(fd.pd[0]), rtol=1e-12, atol=1e-15)
    # with a second, scanning radar the two combine as independent radars
    scan = Radar("S", 300.0, 900.0, 250.0, mast=10.0, scan_period=1.0)
    w2 = World(Terrain.flat(0.0), [radar, scan], BOUNDS)
    fd2 = flight_detection(w2, t, pos, euler, 0.02)
    p2, (pa, pb) = fd2.probabilities
    assert pb == pytest.approx(1.0 - float(np.prod(1.0 - fd2.pd[1])), rel=1e-12)
    assert p2 == pytest.approx(1.0 - (1.0 - pa) * (1.0 - pb), rel=1e-12)


def test_a_masked_radar_adds_no_probability() -> None:
    # the track flies 20 m above the ground north of a 60 m ridge; R2 stands south of the ridge (masked),
    # R1 north of it (in sight)
    ridge = Terrain.hills([(x, 200.0, 60.0, 25.0) for x in range(0, 1001, 50)])
    r1 = Radar("R1", 500.0, 700.0, 250.0, mast=10.0, scan_period=1.0)
    r2 = Radar("R2", 500.0, 120.0, 250.0, mast=5.0, scan_period=1.0)
    t, pos, euler = _track(6001, 0.01, y=330.0, z=20.0)
    seen = World(ridge, [r1], BOUNDS)
    both = World(ridge, [r1, r2], BOUNDS)
    assert not both.visible(pos)[:, 1].any() and both.visible(pos)[:, 0].any()
    # R2 is within reach of the track: only the terrain hides it
    assert np.min(np.linalg.norm(pos - both.radars[1].antenna, axis=1)) < both.radars[1].coverage_radius
    log = types.SimpleNamespace(t=t, pos=pos, euler=euler, dt=0.01)
    m1, m2 = detection_metrics(seen, log), detection_metrics(both, log)
    assert m2["detection_probability_per_radar"][1] == 0.0
    assert m2["detection_probability"] == m1["detection_probability"] > 0.01
    # without masking, R2 would see it
    assert detection_metrics(both.with_masking(False), log)["detection_probability_per_radar"][1] > 0.1


def test_a_radar_that_is_not_on_yet_looks_zero() -> None:
    radar = Radar("R", 500.0, 0.0, 250.0, mast=10.0, scan_period=1.0)
    t, pos, euler = _track(12001, 0.01)
    fd_all = flight_detection(_flat_world(radar), t, pos, euler, 0.01)
    late = dataclasses.replace(radar, appears_at=200.0)  # after the flight: never on
    w = _flat_world(late)
    if not getattr(w, "has_timed_radars", False):
        pytest.skip("the world's timed queries (issue 13) are not in yet")
    fd = flight_detection(w, t, pos, euler, 0.01)
    assert fd.probabilities[0] == 0.0 < fd_all.probabilities[0]


def test_no_world_no_probability_and_point_look_none_at_defaults() -> None:
    none = {"detection_probability": 0.0, "detection_probability_per_radar": []}
    assert detection_metrics(None, None) == none
    assert point_look(RADARS[0], DEFAULT_RCS) is None
    assert point_look(dataclasses.replace(RADARS[0], scan_period=1.0), DEFAULT_RCS) is not None


def test_reference_attitude_tilts_the_thrust_axis_along_the_acceleration() -> None:
    from radarfly.vehicle import rotation_matrix
    from radarfly.world.flight_detection import reference_euler

    rng = np.random.default_rng(3)
    acc = rng.normal(0.0, 3.0, (50, 3))
    yaw = rng.uniform(-3.0, 3.0, 50)
    euler = reference_euler(acc, yaw)
    for a, psi, e in zip(acc, yaw, euler, strict=True):
        r = rotation_matrix(e)
        thrust = (a + np.array([0.0, 0.0, 9.81])) / np.linalg.norm(a + np.array([0.0, 0.0, 9.81]))
        np.testing.assert_allclose(r[:, 2], thrust, atol=1e-12)  # body z along the specific force
        heading = np.array([np.cos(psi), np.sin(psi), 0.0])
        assert abs(r[:, 1] @ heading) < 1e-12  # body x in the plane of the heading and the thrust axis
        assert r[:, 0] @ heading > 0.0
    np.testing.assert_allclose(
        reference_euler(np.zeros((1, 3)), np.array([0.7])), [[0.0, 0.0, 0.7]], atol=1e-15
    )


def test_still_radars_shortcut_equals_the_worlds_timed_queries(world: World) -> None:
    # the per-radar path (line of sight only within the cut-off) against the world's queries over all steps
    class Timed(World):
        has_timed_radars = True  # type: ignore[assignment]

    radars = [dataclasses.replace(r, scan_period=s) for r, s in zip(RADARS, (0.0, 1.0, 3.0), strict=True)]
    plain = World(world.terrain, radars, BOUNDS)
    timed = Timed(world.terrain, plain.radars, BOUNDS)
    n, dt = 3000, 0.05
    t = dt * np.arange(n)
    x, y = 50.0 + 6.0 * t, 80.0 + 5.0 * t  # 150 s diagonally across the hills, 30 m above the ground
    pos = np.column_stack([x, y, world.terrain.height(x, y) + 30.0])
    euler = np.column_stack([0.05 * np.sin(t), 0.03 * np.cos(t), 0.2 * t])
    a = flight_detection(plain, t, pos, euler, dt)
    b = flight_detection(timed, t, pos, euler, dt)
    for pa, pb in zip(a.pd, b.pd, strict=True):
        np.testing.assert_array_equal(pa, pb)
    assert a.probabilities[0] > 0.01


def test_the_looks_samples_alone_give_the_whole_tracks_detection_bit_for_bit(world: World) -> None:
    # every radar scanning, on the hills (masking), a curving climbing track with a varying attitude and
    # one failed (NaN) sample: reading only the looks' samples gives the same looks and Pd bits
    radars = [dataclasses.replace(r, scan_period=T) for r, T in zip(RADARS, (1.7, 3.0, 0.45), strict=True)]
    w = World(world.terrain, radars, BOUNDS)
    dt, n = 0.01, 9001
    t = dt * np.arange(n)
    pos = np.column_stack([100.0 + 8.0 * t, 500.0 + 300.0 * np.sin(t / 20.0), 40.0 + 1.2 * t])
    euler = np.column_stack([0.1 * np.sin(t), 0.05 * np.cos(t / 3.0), t / 30.0])
    pos[4500] = np.nan
    whole = flight_detection(w, t, pos, euler, dt)
    asked: list[np.ndarray] = []

    def states(idx: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        asked.append(idx)
        return pos[idx], euler[idx]

    sparse = scanned_detection(w, n, dt, states)
    assert sparse is not None and len(asked) == 1
    assert len(asked[0]) < n // 20  # only the looks' samples were read
    assert sparse.probabilities == whole.probabilities
    assert any(0.01 < p < 0.999 for p in whole.probabilities[1])  # the case is not void
    assert any(np.any(pd == 0.0) for pd in whole.pd) and any(np.any(pd > 0.0) for pd in whole.pd)
    for a, b in zip(sparse.pd + sparse.look_index, whole.pd + whole.look_index, strict=True):
        np.testing.assert_array_equal(a, b)
    np.testing.assert_array_equal(sparse.over_time()[0], whole.over_time()[0])
    # a continuous radar watches every sample: no shortcut
    mixed = World(world.terrain, [*radars[:2], RADARS[2]], BOUNDS)
    assert scanned_detection(mixed, n, dt, states) is None
