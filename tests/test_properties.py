"""Property-based tests (hypothesis): invariants that must hold for every input, not just chosen ones."""

from __future__ import annotations

import copy
import tomllib
from pathlib import Path
from typing import Any

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import radarfly as rf
from radarfly.scenario import Scenario
from radarfly.vehicle import VehicleParams, mix, unmix

ROOT = Path(__file__).resolve().parents[1]
BASE: dict[str, Any] = tomllib.loads((ROOT / "scenarios" / "ridge.toml").read_text())
P = VehicleParams()

anything = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.integers(-(10**30), 10**30),
    st.text(max_size=5),
    st.booleans(),
    st.none(),
    st.lists(st.floats(), max_size=4),
)


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    index=st.integers(0, 4),
    key=st.sampled_from(["range", "mast", "pd_at_range", "pfa", "position"]),
    value=anything,
)
def test_scenario_validation_accepts_valid_or_names_the_radar_field(index: int, key: str, value: Any) -> None:
    d = copy.deepcopy(BASE)
    d["radars"][index][key] = value
    try:
        scn = Scenario.from_dict(d, check_world=False)
    except rf.ScenarioError as exc:
        assert exc.field.startswith(f"radars[{index}].{key}"), str(exc)
        return
    r = scn.radars[index]
    assert 0 < r.range <= 1e6 and np.isfinite(r.range)
    assert 0 < r.pd_at_range < 1 and 0 < r.pfa < 0.5 and r.mast >= 0


@settings(max_examples=100, deadline=None)
@given(
    section=st.sampled_from(["mission", "world", "terrain", "planner", "trajectory", "disturbance", "sim"]),
    key=st.text(alphabet="abcdefghijklmnopqrstuvwxyz_", min_size=1, max_size=12),
    value=anything,
)
def test_unknown_or_bad_keys_never_escape_as_other_exceptions(section: str, key: str, value: Any) -> None:
    d = copy.deepcopy(BASE)
    d.setdefault(section, {})[key] = value
    try:
        Scenario.from_dict(d, check_world=False)
    except rf.ScenarioError as exc:
        assert exc.field.startswith(section), str(exc)


@settings(max_examples=300, deadline=None)
@given(st.lists(st.floats(P.omega_min, P.omega_max), min_size=4, max_size=4))
def test_mixer_round_trip(w: list[float]) -> None:
    np.testing.assert_allclose(unmix(mix(np.array(w), P), P), w, rtol=1e-9)


@settings(max_examples=300, deadline=None)
@given(st.lists(st.floats(-1e3, 1e3), min_size=4, max_size=4))
def test_unmix_always_within_motor_bounds(u: list[float]) -> None:
    w = unmix(np.array(u), P)
    assert np.all(np.isfinite(w)) and np.all(w >= P.omega_min) and np.all(w <= P.omega_max)


waypoint_lists = st.lists(
    st.tuples(st.floats(-200, 200), st.floats(-200, 200), st.floats(5, 100)), min_size=2, max_size=7
).filter(lambda w: all(np.linalg.norm(np.subtract(a, b)) > 5.0 for a, b in zip(w, w[1:], strict=False)))


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(wps=waypoint_lists, v_max=st.floats(2.0, 12.0), a_max=st.floats(1.0, 4.0))
def test_spline_is_continuous_and_within_limits(
    wps: list[tuple[float, float, float]], v_max: float, a_max: float
) -> None:
    traj = rf.Trajectory.from_waypoints(np.array(wps), v_max=v_max, a_max=a_max)
    eps = 1e-6
    for tk in traj.knot_times()[1:-1]:
        before, after = traj.sample(tk - eps), traj.sample(tk + eps)
        # C2 at the junctions: position, velocity and acceleration continuous (no jump across a knot)
        np.testing.assert_allclose(before.pos, after.pos, atol=1e-4)
        np.testing.assert_allclose(before.vel, after.vel, atol=1e-3)
        np.testing.assert_allclose(before.acc, after.acc, atol=2e-2 * a_max)
    ts = np.linspace(0.0, traj.duration, 2000)
    _pos, vel, acc, _yaw, _rate = traj.sample_many(ts)
    assert np.max(np.linalg.norm(vel, axis=1)) <= v_max * (1 + 1e-3)
    assert np.max(np.linalg.norm(acc, axis=1)) <= a_max * (1 + 2e-2)
    np.testing.assert_allclose(traj.sample(0.0).vel, 0.0, atol=1e-9)
    np.testing.assert_allclose(traj.sample(traj.duration).vel, 0.0, atol=1e-6)


_RIDGE_WORLD = rf.World.from_scenario(Scenario.from_dict(BASE))


@settings(max_examples=60, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), n=st.integers(1, 300))
def test_detected_and_exposure_invariant_to_point_order(seed: int, n: int) -> None:
    rng = np.random.default_rng(seed)
    b = _RIDGE_WORLD.bounds
    pts = rng.uniform(b[:, 0], b[:, 1], (n, 3))
    perm = rng.permutation(n)
    det, exp_ = _RIDGE_WORLD.detected(pts), _RIDGE_WORLD.exposure(pts)
    np.testing.assert_array_equal(_RIDGE_WORLD.detected(pts[perm]), det[perm])
    np.testing.assert_array_equal(_RIDGE_WORLD.exposure(pts[perm]), exp_[perm])
