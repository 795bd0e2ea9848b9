"""The lockstep's compiled runs (:mod:`radarfly.sim.batch_fused`) against its step-by-step loop and rf.fly.

The step-by-step loop of :func:`radarfly.sim.batch._fly_arrays` is the specification of a compiled run: the
same kernels on the same arrays, so the flights must agree bit for bit; and both must equal ``rf.fly``
to 1e-9. A cascade step whose MPC needs its QP is undone in the run and flown step by step.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pytest

import radarfly as rf
from radarfly.experiments.agile import AGILE_CLIMB_SHARE, AGILE_SIDESTEP_M, ClimbSidestep
from radarfly.scenario import DisturbanceConfig
from radarfly.sim import batch_fused
from radarfly.sim.references import Helix
from radarfly.vehicle import VehicleParams
from tests.disturbances import ALL_ON

pytestmark = pytest.mark.skipif(not batch_fused.AVAILABLE, reason="numba (the 'fast' extra) is not installed")

ROOT = Path(__file__).resolve().parents[1]
LOGGED = (
    "t", "pos", "vel", "euler", "omega", "ref_pos", "ref_vel", "ref_yaw", "euler_ref", "thrust", "moments",
    "motor_speeds", "cbf_active", "cbf_slack",
)  # fmt: skip


@pytest.fixture(scope="module")
def open_scn() -> rf.Scenario:
    scn = rf.load_scenario(ROOT / "scenarios" / "open.toml")
    return scn.model_copy(update={"disturbance": DisturbanceConfig(**ALL_ON)})


class _Counted:
    """``batch_fused.run`` counting the steps its compiled runs flew and the steps they undid."""

    def __init__(self) -> None:
        self.calls, self.flown, self.undone, self.inner = 0, 0, 0, batch_fused.run

    def __call__(self, *args: Any) -> tuple[int, bool]:
        done, undone = self.inner(*args)
        self.calls += 1
        self.flown += done
        self.undone += int(undone)
        return done, undone


def _fly(
    monkeypatch: pytest.MonkeyPatch, compiled: bool, *args: Any, **kw: Any
) -> tuple[list[Any], _Counted]:
    counted = _Counted()
    with monkeypatch.context() as m:
        m.setattr(batch_fused, "run", counted)
        if not compiled:
            m.setattr(batch_fused, "fusable", lambda *a: False)
        return rf.fly_many(*args, **kw), counted


def _assert_close(a: Any, b: Any, tol: float) -> None:
    assert a.status == b.status and len(a.log) == len(b.log)
    for c in LOGGED:
        x, y = getattr(a.log, c), getattr(b.log, c)
        if tol == 0.0:
            assert np.array_equal(x, y), c
        else:
            np.testing.assert_allclose(x, y, rtol=0.0, atol=tol, err_msg=c)


@pytest.mark.parametrize("name", ["pid", "lqr", "lpv-mpc-itasmc"])
def test_compiled_runs_equal_the_step_by_step_loop_bit_for_bit(
    name: str, open_scn: rf.Scenario, monkeypatch: pytest.MonkeyPatch
) -> None:
    short = open_scn.model_copy(update={"sim": open_scn.sim.model_copy(update={"max_time_s": 0.73})})
    wild = open_scn.model_copy(
        update={"disturbance": DisturbanceConfig(**{**ALL_ON, "noise_att_std": 1.0, "noise_rate_std": 10.0})}
    )
    missions, seeds = [open_scn, short, wild, open_scn], [0, 1, 2, 3]
    kw = {"seeds": seeds, "trajectory": Helix(duration=1.5)}
    fast, counted = _fly(monkeypatch, True, missions, name, **kw)
    slow, none = _fly(monkeypatch, False, missions, name, **kw)
    assert none.flown == 0
    steps = len(fast[0].log) - 1  # the batch's steps after k = 0
    if name == "lpv-mpc-itasmc":  # the wild flight's MPC solves QPs: those steps go step by step
        assert 0.3 * steps <= counted.flown < steps and counted.undone > 0
    else:
        assert counted.flown == steps and counted.undone == 0
    assert len(fast[1].log) == 73 < len(fast[0].log) == 150  # a flight ends at its own time
    assert fast[0].ok and fast[1].ok and fast[3].ok
    for a, b in zip(fast, slow, strict=True):
        _assert_close(a, b, 0.0)
    for a, mission, seed in zip(fast, missions, seeds, strict=True):
        _assert_close(a, rf.fly(mission, name, seed, trajectory=kw["trajectory"]), 1e-9)


def test_a_cascade_step_that_needs_its_qp_is_undone_and_flown_step_by_step(
    open_scn: rf.Scenario, monkeypatch: pytest.MonkeyPatch
) -> None:
    climb = ClimbSidestep.at_motor_limit(
        VehicleParams(), AGILE_CLIMB_SHARE, speed=12.0, coast_s=1.0, duration=6.0, side=AGILE_SIDESTEP_M
    )
    kw: dict[str, Any] = {"seeds": [0, 1], "trajectory": climb, "config": {"gains": "tuned"}}
    many, counted = _fly(monkeypatch, True, [open_scn] * 2, "lpv-mpc-itasmc", **kw)
    assert counted.undone > 0 and counted.flown > 0  # both paths flew parts of the flights
    for res, seed in zip(many, [0, 1], strict=True):
        one = rf.fly(open_scn, "lpv-mpc-itasmc", seed, trajectory=climb, config={"gains": "tuned"})
        _assert_close(res, one, 1e-9)


def test_compiled_runs_stop_for_the_terrain_guard_and_equal_rf_fly(monkeypatch: pytest.MonkeyPatch) -> None:
    scn = rf.load_scenario(ROOT / "scenarios" / "ridge.toml")
    scn = scn.model_copy(update={"disturbance": DisturbanceConfig(**ALL_ON)})
    world = rf.World.from_scenario(scn)
    kw: dict[str, Any] = {
        "plan": rf.plan(scn, seed=0, world=world), "world": world, "duration": 1.0,
        "config": {"cbf": {"enabled": False}},
    }  # fmt: skip
    many, counted = _fly(monkeypatch, True, [scn, scn], "pid", seeds=[0, 1], **kw)
    assert counted.flown == len(many[0].log) - 1  # every step but the first, compiled
    assert counted.calls >= counted.flown // 5  # a run ends at each terrain check
    for res, seed in zip(many, [0, 1], strict=True):
        assert not res.info["safety_filter"]
        _assert_close(res, rf.fly(scn, "pid", seed, **kw), 1e-9)
