"""The single flight's compiled paths against their readable specification.

With numba installed ``rf.fly`` steps the plant's control period (:mod:`radarfly.sim.plant_kernel`) and
the attitude MPC's unconstrained step (:mod:`radarfly.control.mpc.single_kernel`) compiled. The readable
plant and ``FastQP`` + ``AttitudeMPC._unconstrained`` are the specification: every logged array of a
flight equals the readable flight's to 1e-9, with every disturbance on, with the motor lag, with the CBF
filter on a mission, and on the agile climb whose QP has active constraints (DAQP steps).
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

import radarfly as rf
from radarfly.control import make_controller
from radarfly.control.mpc import controller as mpc_controller
from radarfly.experiments.agile import AGILE_CLIMB_SHARE, AGILE_SIDESTEP_M, ClimbSidestep
from radarfly.scenario import DisturbanceConfig
from radarfly.sim import loop, simulate
from radarfly.sim.disturbance import DisturbanceModel
from radarfly.sim.references import Helix
from radarfly.vehicle import QuadState, VehicleParams

from .test_batch import ALL_ON, assert_equal_flights

pytest.importorskip("numba")  # without numba there is no compiled path: rf.fly is the readable code

ROOT = Path(__file__).resolve().parents[1]
CASCADE = "lpv-mpc-itasmc"


@contextmanager
def readable(monkeypatch: pytest.MonkeyPatch) -> Iterator[None]:
    """Fly the readable plant and build attitude MPCs without their compiled step."""
    with monkeypatch.context() as m:
        m.setattr(loop, "compiled_plant", lambda *a: False)
        m.setattr(mpc_controller, "_COMPILED", False)
        yield


def both(monkeypatch: pytest.MonkeyPatch, fly: Callable[[], rf.FlightResult]) -> tuple[rf.FlightResult, ...]:
    """(readable, compiled) flights of ``fly``."""
    with readable(monkeypatch):
        slow = fly()
    fast = fly()
    assert slow.info["compiled_plant"] is False
    assert fast.info["compiled_plant"] is True
    return slow, fast


def helix_flight(name: str, params: VehicleParams, seed: int = 3) -> rf.FlightResult:
    dist = DisturbanceModel.from_config(DisturbanceConfig(**ALL_ON), np.random.default_rng(seed))
    return simulate(make_controller(name, params), Helix(duration=4.0), params=params, disturbance=dist)


@pytest.mark.parametrize("name", [CASCADE, "pid", "lqr"])
@pytest.mark.parametrize("tau", [0.0, 0.04])
def test_compiled_flight_equals_the_readable_one(
    monkeypatch: pytest.MonkeyPatch, name: str, tau: float
) -> None:
    params = replace(VehicleParams(), motor_tau=tau)
    slow, fast = both(monkeypatch, lambda: helix_flight(name, params))
    assert slow.status == "ok"
    assert_equal_flights(slow, fast)


def test_the_compiled_plant_draws_the_readable_stream(monkeypatch: pytest.MonkeyPatch) -> None:
    """Gusts and noise from the model's own stream: the gust left at the end is the readable one's."""
    params = VehicleParams()
    gusts = []
    for compiled in (False, True):
        dist = DisturbanceModel.from_config(DisturbanceConfig(**ALL_ON), np.random.default_rng(9))
        ctrl = make_controller("pid", params)
        res = simulate(ctrl, Helix(duration=1.0), params=params, disturbance=dist, compiled=compiled)
        assert res.info["compiled_plant"] is compiled
        gusts.append(dist.gust.copy())
    np.testing.assert_allclose(gusts[1], gusts[0], rtol=0.0, atol=1e-12)
    assert np.all(gusts[0] != 0.0)


def test_the_first_measurement_keeps_the_initial_speeds(monkeypatch: pytest.MonkeyPatch) -> None:
    """A lagged plant started from given rotor speeds: the controller's first state carries them."""
    params = replace(VehicleParams(), motor_tau=0.04)
    start = QuadState(motor_speeds=np.array([400.0, 420.0, 410.0, 430.0]))
    seen: list[np.ndarray | None] = []
    ctrl = make_controller(CASCADE, params)
    inner = ctrl.step

    def spy(t: float, s: QuadState, r: rf.Reference) -> rf.Command:
        seen.append(None if s.motor_speeds is None else s.motor_speeds.copy())
        return inner(t, s, r)

    ctrl.step = spy  # type: ignore[method-assign]
    simulate(ctrl, Helix(duration=0.05), params=params, initial_state=start)
    np.testing.assert_array_equal(seen[0], start.motor_speeds)
    assert seen[1] is not None and not np.array_equal(seen[1], start.motor_speeds)


def test_the_mission_with_its_cbf_filter(monkeypatch: pytest.MonkeyPatch) -> None:
    scn = rf.load_scenario(ROOT / "scenarios" / "ridge.toml").with_updates(planner={"max_samples": 300})
    scn = scn.model_copy(update={"disturbance": DisturbanceConfig(**ALL_ON)})
    plan = rf.plan(scn, seed=0)
    slow, fast = both(monkeypatch, lambda: rf.fly(scn, CASCADE, 0, plan=plan, duration=12.0))
    assert slow.info["safety_filter"]
    assert_equal_flights(slow, fast)


def test_active_constraints_go_to_daqp(monkeypatch: pytest.MonkeyPatch) -> None:
    """The agile climb's sidestep: steps with active QP rows take DAQP, the others the compiled step."""
    params = VehicleParams()
    ref = ClimbSidestep.at_motor_limit(
        params, AGILE_CLIMB_SHARE, speed=12.0, coast_s=1.0, duration=6.0, side=AGILE_SIDESTEP_M
    )
    free = [0]

    def fly() -> rf.FlightResult:
        ctrl = make_controller(CASCADE, params, config={"gains": "tuned"})
        inner = ctrl.mpc._free_step  # what step() does after a compiled step that was feasible

        def counted(*a: object) -> tuple[float, ...]:
            free[0] += 1
            return inner(*a)  # type: ignore[arg-type]

        ctrl.mpc._free_step = counted  # type: ignore[method-assign]
        return simulate(ctrl, ref, params=params)

    slow, fast = both(monkeypatch, fly)
    assert_equal_flights(slow, fast)
    n = len(fast.log)
    assert 0 < free[0] < n  # some steps compiled, some (active constraints) through DAQP
