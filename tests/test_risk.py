"""The planner on risk (issue 16): planner.cost, the risk rate against its closed form, the edge integral
against quadrature, a risk-optimal plan that lowers the risk and never enters coverage."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest
from scipy.integrate import quad

import radarfly as rf
from radarfly.control.config import PRESETS
from radarfly.errors import ScenarioError
from radarfly.planning.problem import make_problem
from radarfly.planning.risk import DEFAULT_CONTROL_DT, PAPER_CONTROL_DT, RiskCost, continuous_look_period
from radarfly.planning.validity import ValidityChecker
from radarfly.scenario import Scenario
from radarfly.world import World
from radarfly.world.detection import pd_swerling1, snr_required


def small(**sections: Any) -> Scenario:
    """Flat 800 x 400 m, one radar across the straight line (Swerling 1, a look every 2 s)."""
    data: dict[str, Any] = {
        "name": "risk-small",
        "world": {"bounds": [[0.0, 800.0], [0.0, 400.0], [0.0, 120.0]]},
        "radars": [{"position": [400.0, 150.0], "range": 80.0, "scan_period": 2.0, "swerling": 1}],
        "mission": {"start": [40.0, 200.0, 20.0], "goal": [760.0, 200.0, 20.0], "margin": 10.0},
        "planner": {"time_budget_s": 0.6, "step_size": 40.0},
    }
    for key, value in sections.items():
        data[key] = {**data.get(key, {}), **value} if isinstance(value, dict) else value
    return Scenario.from_dict(data)


def test_the_cost_field_and_todays_meaning_of_the_weight() -> None:
    assert small().planner.cost == "length"
    assert small(planner={"exposure_weight": 2.0}).planner.cost == "exposure"  # a weight alone: exposure
    assert small(planner={"exposure_weight": 2.0, "cost": "risk"}).planner.cost == "risk"
    with pytest.raises(ScenarioError) as err:
        small(planner={"cost": "time"})
    assert err.value.field == "planner.cost"
    scn = small(planner={"exposure_weight": 2.0, "cost": "risk", "backend": "grid"})
    with pytest.raises(ScenarioError) as err:
        make_problem(scn, 0, None, None)
    assert err.value.field == "planner.cost"


def test_continuous_look_period_is_the_control_step() -> None:
    assert DEFAULT_CONTROL_DT == PRESETS["default"]["dt"] and PAPER_CONTROL_DT == PRESETS["paper"]["dt"]
    assert continuous_look_period(small()) == 0.01
    assert continuous_look_period(small(controller={"preset": "paper"})) == 0.1
    assert continuous_look_period(small(controller={"dt": 0.02})) == 0.02


@pytest.fixture(scope="module")
def flat() -> tuple[World, ValidityChecker, RiskCost]:
    world = World.from_scenario(small())
    checker = ValidityChecker(world, clearance=10.0, margin=10.0)
    return world, checker, RiskCost(checker, speed=8.0, continuous_period=0.01)


def _rho(world: World, p: np.ndarray) -> np.ndarray:
    """The closed form: -log(1 - Pd) / (T v), Swerling 1 at the mean RCS, cut off at the exposure reach."""
    r = world.radars[0]
    d = np.linalg.norm(np.atleast_2d(p) - r.antenna, axis=1)
    snr = float(snr_required(0.9, 1e-6, 1)) * (80.0 / d) ** 4
    return np.where(d <= r.exposure_range, -np.log1p(-pd_swerling1(snr, 1e-6)), 0.0) / (2.0 * 8.0)


def test_risk_rate_against_its_closed_form(flat: tuple[World, ValidityChecker, RiskCost]) -> None:
    world, _, risk = flat
    rng = np.random.default_rng(0)
    p = np.column_stack([rng.uniform(0, 800, 3000), rng.uniform(0, 400, 3000), rng.uniform(1, 120, 3000)])
    got, want = risk.rate(p), _rho(world, p)
    np.testing.assert_allclose(got, want, rtol=1e-9, atol=1e-15)
    assert np.count_nonzero(want) > 1000  # the case is not void


def test_edge_risk_against_quadrature(flat: tuple[World, ValidityChecker, RiskCost]) -> None:
    world, _, risk = flat
    a = np.array([[100.0, 200.0, 30.0], [300.0, 300.0, 60.0]])
    b = np.array([[700.0, 220.0, 30.0], [500.0, 250.0, 20.0]])
    got = risk(a, b)
    for i, (p0, p1) in enumerate(zip(a, b, strict=True)):
        want, _ = quad(lambda s, p0=p0, p1=p1: float(_rho(world, p0 + s * (p1 - p0))[0]), 0.0, 1.0, limit=200)
        assert got[i] == pytest.approx(want * float(np.linalg.norm(p1 - p0)), rel=2e-3)
    assert risk.path(np.vstack([a[0], b[0]])) == pytest.approx(got[0])


def test_risk_plan_lowers_the_risk_and_never_enters_coverage() -> None:
    length_scn = small()
    risk_scn = small(planner={"cost": "risk", "exposure_weight": 2000.0})
    world = World.from_scenario(length_scn)
    p_len = rf.plan(length_scn, seed=0, world=world)
    p_risk = rf.plan(risk_scn, seed=0, world=world)
    checker = ValidityChecker(world, clearance=10.0, margin=10.0)
    risk = RiskCost(checker, speed=8.0, continuous_period=0.01)
    r_len, r_risk = risk.path(p_len.waypoints), risk.path(p_risk.waypoints)
    # the length plan skims the coverage sphere (~20 nats at the defaults), the risk plan keeps away (~0.03)
    assert r_risk < 0.1 * r_len and r_len > 1.0
    assert p_risk.length > p_len.length
    # the hard rule: the risk plan stays out of the coverage (+ margin) at 1 m samples
    assert checker.path_valid(p_risk.waypoints, resolution=1.0)
