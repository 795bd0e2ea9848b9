"""The mission pipeline (``radarfly.pipeline``) and what the simulator reads of a controller (``as_flown``).

``prepare_mission`` is checked against independent constructions (the plan's own spline, the scenario's
sections), ``rf.fly`` against the flight assembled by hand from ``make_controller`` and ``simulate``, and the
Controller protocol against a minimal and a full outside controller.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pytest

import radarfly as rf
from radarfly.control import make_controller
from radarfly.interfaces import Command, Controller, FlownController, SafetyFilterLike
from radarfly.pipeline import (
    CBF_SPEED_LIMIT_PER_V_MAX,
    PreparedMission,
    controller_settings,
    fly_prepared,
    prepare_mission,
)
from radarfly.scenario import Scenario, vehicle_params
from radarfly.sim import as_flown, simulate
from radarfly.sim.disturbance import DisturbanceModel
from radarfly.sim.references import Helix, Hover
from radarfly.vehicle import QuadState
from tests.test_mission import SMALL_SCENARIO

ROOT = Path(__file__).resolve().parents[1]
#: The small mission of test_mission, with an iteration-capped planner (the same plan on any machine) and
#: disturbances with noise (so the flight's random stream is exercised).
SCN = Scenario.from_dict(
    {
        **SMALL_SCENARIO,
        "planner": {"time_budget_s": 30.0, "max_iterations": 300, "step_size": 40.0},
        "disturbance": {
            "wind": [2.0, 0.0, 0.0],
            "drag": [0.2, 0.2, 0.2],
            "gust_std": 0.3,
            "noise_pos_std": 0.01,
        },
    }
)
LOG_COLUMNS = ("pos", "vel", "euler", "omega", "ref_pos", "motor_speeds", "thrust", "cbf_slack")


@pytest.fixture(scope="module")
def prepared() -> PreparedMission:
    return prepare_mission(SCN, 0)


@pytest.fixture(scope="module")
def open_scn() -> Scenario:
    return rf.load_scenario(ROOT / "scenarios" / "open.toml")


def assert_same_flight(a: Any, b: Any) -> None:
    assert len(a.log) == len(b.log) > 0
    for c in LOG_COLUMNS:
        np.testing.assert_array_equal(getattr(a.log, c), getattr(b.log, c), err_msg=c)


# --- prepare_mission ----------------------------------------------------------------------------------------


def test_a_mission_is_planned_and_timed_with_the_plans_own_spline(prepared: PreparedMission) -> None:
    p = prepared
    assert p.is_mission and p.seed == 0 and p.plan is not None and p.world is not None
    # the planner's own spline (with its simplification), built independently from the same plan
    ref = p.plan.trajectory(SCN, p.world)
    ts = np.linspace(0.0, ref.duration, 97)
    pos, vel, *_ = p.trajectory.sample_many(ts)
    pos_ref, vel_ref, *_ = ref.sample_many(ts)
    np.testing.assert_array_equal(pos, pos_ref)
    np.testing.assert_array_equal(vel, vel_ref)
    assert p.duration == pytest.approx(ref.duration + SCN.sim.extra_time_s)
    _, goal = SCN.start_goal_absolute()
    np.testing.assert_array_equal(p.goal, goal)
    assert p.goal_tolerance == SCN.mission.goal_tolerance
    assert p.params == vehicle_params(SCN)
    # the same seed plans the same path (iteration-capped planner)
    np.testing.assert_array_equal(prepare_mission(SCN, 0, world=p.world).plan.waypoints, p.plan.waypoints)


def test_duration_is_capped_by_the_scenario(prepared: PreparedMission) -> None:
    capped = prepare_mission(
        SCN.with_updates(sim={"max_time_s": 5.0}), 0, plan=prepared.plan, world=prepared.world
    )
    assert capped.duration == 5.0 and capped.plan is prepared.plan
    asked = prepare_mission(SCN, 0, plan=prepared.plan, world=prepared.world, duration=7.5)
    assert asked.duration == 7.5


def test_a_reference_flight_plans_nothing() -> None:
    hover = Hover(pos=(20.0, 20.0, 10.0), duration=2.0)
    p = prepare_mission(SCN, 4, trajectory=hover)
    assert not p.is_mission and p.plan is None and p.world is None and p.goal is None
    assert p.trajectory is hover and p.duration == 2.0 and p.seed == 4
    assert "margin" not in (p.controller_config.get("cbf") or {})  # no world: no CBF settings
    with pytest.raises(ValueError, match="reference flight"):
        prepare_mission(SCN, 0, mission=False)


def test_mission_true_plans_even_with_a_trajectory(prepared: PreparedMission) -> None:
    hover = Hover(pos=(20.0, 20.0, 10.0), duration=2.0)
    p = prepare_mission(SCN, 0, trajectory=hover, world=prepared.world, mission=True)
    assert p.is_mission and p.trajectory is hover
    np.testing.assert_array_equal(p.plan.waypoints, prepared.plan.waypoints)
    assert p.duration == pytest.approx(2.0 + SCN.sim.extra_time_s)


def test_controller_settings_give_the_cbf_the_mission_values(prepared: PreparedMission) -> None:
    world = prepared.world
    cfg = controller_settings(SCN, None, world)
    assert "name" not in cfg
    assert cfg["cbf"]["margin"] == SCN.mission.margin == 5.0
    assert cfg["cbf"]["clearance"] == SCN.mission.clearance == 5.0
    assert cfg["cbf"]["speed_limit"] == pytest.approx(CBF_SPEED_LIMIT_PER_V_MAX * SCN.trajectory.v_max)
    own = {"cbf": {"margin": 2.0}, "tilt_max_deg": 20.0}
    cfg = controller_settings(SCN, own, world)
    assert cfg["cbf"]["margin"] == 2.0 and cfg["cbf"]["clearance"] == 5.0 and cfg["tilt_max_deg"] == 20.0
    assert own == {"cbf": {"margin": 2.0}, "tilt_max_deg": 20.0}  # not modified
    assert controller_settings(SCN, None, None).get("cbf", {}).get("margin") is None
    # the controller built from them filters with those values
    ctrl = make_controller("lpv-mpc-itasmc", prepared.params, world, controller_settings(SCN, own, world))
    assert ctrl.safety_filter.config.margin == 2.0 and ctrl.safety_filter.config.clearance == 5.0
    # with_config: the same mission, other overrides
    off = prepared.with_config({"cbf": {"enabled": False}})
    assert off.plan is prepared.plan and off.trajectory is prepared.trajectory and off.world is world
    assert off.controller_config["cbf"] == {**prepared.controller_config["cbf"], "enabled": False}


# --- rf.fly = prepare_mission + fly_prepared ----------------------------------------------------------------


def test_rf_fly_is_the_flight_assembled_by_hand(prepared: PreparedMission) -> None:
    """The pipeline wires the scenario's vehicle, CBF settings, seeded disturbances, rates and goal."""
    res = rf.fly(SCN, "pid", seed=0, plan=prepared.plan, world=prepared.world, duration=4.0)
    world, scn = prepared.world, SCN
    params = vehicle_params(scn)
    cfg = scn.controller.model_dump()
    cfg.pop("name")
    cfg["cbf"] = {
        **(cfg.get("cbf") or {}),
        "margin": 5.0,
        "clearance": 5.0,
        "speed_limit": 1.5 * scn.trajectory.v_max,
    }
    ctrl = make_controller("pid", params, world=world, config=cfg)
    dist = DisturbanceModel.from_config(scn.disturbance, np.random.default_rng(0))
    _, goal = scn.start_goal_absolute()
    by_hand = simulate(
        ctrl,
        prepared.plan.trajectory(scn, world),
        params=params,
        duration=4.0,
        disturbance=dist,
        plant_dt=scn.sim.plant_dt,
        integrator=scn.sim.integrator,
        world=world,
        goal=goal,
        goal_tolerance=scn.mission.goal_tolerance,
    )
    assert_same_flight(res, by_hand)
    assert res.info["plan"] is prepared.plan and res.info["seed"] == 0 and res.info["safety_filter"] is True
    assert (
        res.controller == "pid"
        and res.metrics["cbf_active_fraction"] == by_hand.metrics["cbf_active_fraction"]
    )
    # and a prepared mission flown twice is the same flight (one seed, one plan)
    again = fly_prepared(
        prepare_mission(SCN, 0, plan=prepared.plan, world=prepared.world, duration=4.0), "pid"
    )
    assert_same_flight(res, again)


# --- what the simulator reads of a controller ---------------------------------------------------------------


class Minimal:
    """An outside controller with only the binding contract: ``dt``, ``reset()``, ``step()``."""

    def __init__(self, inner: Any) -> None:
        self._inner = inner
        self.dt = inner.dt

    def reset(self) -> None:
        self._inner.reset()

    def step(self, t: float, state: QuadState, ref: rf.Reference) -> Command:
        return self._inner.step(t, state, ref)


class _Filter:
    def reset(self) -> None:
        pass

    def stats(self) -> dict[str, float]:
        return {}


class Full(Minimal):
    """An outside controller with the diagnostics of :class:`FlownController`."""

    name = "outside"
    qp_infeasible_steps = 7
    safety_filter = _Filter()


def test_a_minimal_outside_controller_flies_with_neutral_diagnostics(open_scn: Scenario) -> None:
    params = vehicle_params(open_scn)
    minimal = Minimal(make_controller("pid", params))
    assert isinstance(minimal, Controller) and not isinstance(minimal, FlownController)
    flown = as_flown(minimal)
    assert isinstance(flown, FlownController)
    assert (flown.name, flown.qp_infeasible_steps, flown.safety_filter) == ("Minimal", 0, None)
    helix = Helix(duration=3.0)
    res = rf.fly(open_scn, minimal, trajectory=helix)
    assert res.ok and res.controller == "Minimal"
    assert res.metrics["qp_infeasible_steps"] == 0 and res.info["safety_filter"] is False
    # the adapter changes nothing of the flight: the same as the built-in flown by name
    assert_same_flight(res, rf.fly(open_scn, "pid", trajectory=helix))


def test_a_full_controller_is_read_through_the_protocol(open_scn: Scenario) -> None:
    full = Full(make_controller("pid", vehicle_params(open_scn)))
    assert isinstance(full, FlownController) and as_flown(full) is full
    res = rf.fly(open_scn, full, trajectory=Helix(duration=2.0))
    assert res.ok and res.controller == "outside"
    assert res.metrics["qp_infeasible_steps"] == 7 and res.info["safety_filter"] is True


@pytest.mark.parametrize("name", ["lpv-mpc-itasmc", "pid", "lqr"])
def test_builtin_controllers_are_flown_controllers(name: str, prepared: PreparedMission) -> None:
    for world in (None, prepared.world):
        ctrl = make_controller(
            name, prepared.params, world=world, config=controller_settings(SCN, None, world)
        )
        assert isinstance(ctrl, FlownController) and as_flown(ctrl) is ctrl
        assert ctrl.name == name and ctrl.qp_infeasible_steps == 0
        if world is None:
            assert ctrl.safety_filter is None
        else:
            assert isinstance(ctrl.safety_filter, SafetyFilterLike)
