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
