"""A threat-campaign mission whose replan starts from the vehicle's state: alone and in lockstep, one row.

Flight 93 of ``radarfly campaign --seed 13 --threats`` is pushed 32 m off its reference by the safety
filter at a pop-up and replans from its own measured state (the ``tracking`` trigger). The lockstep's
cascade equals the single flight's only to roundoff (about 1e-11 m here), and a path search is not
continuous in its start: with the state read unrounded the two flights replanned onto references metres
apart and their rows differed (``rmse_pos_m`` by 24 %). The replanner reads the state rounded to
``STATE_DECIMALS``; the test flies the mission (its first 60 s: both replans from the vehicle's state)
both ways, and once more with the rounding off to show that the mission still splits without it.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

from radarfly.campaign import CampaignSpec, campaign_mission
from radarfly.pipeline import PreparedMission, fly_prepared, fly_prepared_many, prepare_mission
from radarfly.planning import replan
from radarfly.scenario import Scenario
from radarfly.sim.flightlog import FlightResult
from tests.test_fly_many_replan import TIMING, assert_close


@pytest.fixture(scope="module")
def mission() -> PreparedMission:
    d, _ = campaign_mission(13, 93, CampaignSpec(threats=True))
    d["sim"] = {**d.get("sim", {}), "max_time_s": 60.0}
    scn = Scenario.from_dict(d)
    return prepare_mission(scn, scn.seed)


def _replans(result: FlightResult) -> list[tuple[float, str, bool, bool]]:
    return [(e["t"], e["cause"], e["adopted"], e["from_vehicle"]) for e in result.info["replans"]]


def _both(prep: PreparedMission) -> tuple[FlightResult, FlightResult]:
    return fly_prepared(prep, "lpv-mpc-itasmc"), fly_prepared_many([prep], "lpv-mpc-itasmc", batch=1)[0]


def _physics(result: FlightResult) -> dict[str, Any]:
    return {k: v for k, v in result.metrics.items() if k not in TIMING}


def test_replan_from_the_vehicle_state_gives_one_row_alone_and_in_lockstep(
    mission: PreparedMission, monkeypatch: pytest.MonkeyPatch
) -> None:
    alone, together = _both(mission)
    assert together.status == alone.status == "ok"
    assert _replans(together) == _replans(alone)
    from_vehicle = [e for e in alone.info["replans"] if e["adopted"] and e["from_vehicle"]]
    assert from_vehicle  # not void: the replan (from the vehicle's state) that split the unrounded flights
    assert len(together.log) == len(alone.log)
    np.testing.assert_allclose(together.log.pos, alone.log.pos, rtol=0.0, atol=1e-9)
    np.testing.assert_allclose(together.log.ref_pos, alone.log.ref_pos, rtol=0.0, atol=1e-9)
    assert_close(_physics(together), _physics(alone))
    assert_close(together.info["encounters"], alone.info["encounters"])

    # the state read to the last bit: the roundoff between the two flights picks different paths
    monkeypatch.setattr(replan, "STATE_DECIMALS", (15, 15, 15))
    split_alone, split_together = _both(mission)
    n = min(len(split_alone.log), len(split_together.log))
    gap = float(np.abs(split_together.log.ref_pos[:n] - split_alone.log.ref_pos[:n]).max())
    assert gap > 1.0, gap
