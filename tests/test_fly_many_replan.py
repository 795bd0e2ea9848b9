"""Flights that replan, flown in lockstep: each replans alone and equals its flight flown by itself.

A mission with a pop-up or a mover is flown with the online replanner. In ``fly_prepared_many`` each
flight's own replanner is polled at its own times with its own measured state, inside the lockstep, and
the new reference is spliced into that flight's feed only. These flights are compared, array by array, to
``fly_prepared`` of the same prepared missions, on the controller stepped as objects (the cascade) and on
the array form (PID).
"""

from __future__ import annotations

import numpy as np
import pytest

from radarfly.pipeline import fly_prepared, fly_prepared_many, prepare_mission
from tests.test_replan import mover_across, popup_across

#: Metrics that are wall times (they differ between any two runs).
TIMING = {"step_time_median_us", "step_time_p99_us", "realtime_factor", "wall_time_s"}
#: Replan record fields that are wall times, or follow from one (``late``: the wall time exceeded the
#: latency allowance, which a loaded machine decides; it is reported, never acted on).
WALL = {"latency_s", "first_feasible_s", "path_s", "late"}


def assert_close(got: object, want: object) -> None:
    """``got == want`` with floats to 1e-9 (the lockstep's contract), everything else exactly."""
    if isinstance(want, dict):
        assert isinstance(got, dict) and got.keys() == want.keys()
        for k in want:
            assert_close(got[k], want[k])
    elif isinstance(want, list | tuple):
        assert isinstance(got, list | tuple) and len(got) == len(want)
        for x, y in zip(got, want, strict=True):
            assert_close(x, y)
    elif isinstance(want, float) and not isinstance(want, bool):
        assert got == pytest.approx(want, rel=1e-9, abs=1e-12, nan_ok=True)
    else:
        assert got == want


def _replans(result) -> list[dict]:
    """The replan records without their wall-clock figures."""
    return [{k: v for k, v in e.items() if k not in WALL} for e in result.info["replans"]]


@pytest.mark.parametrize("controller", ["lpv-mpc-itasmc", "pid"])
def test_replanning_flights_in_lockstep_equal_their_single_flights(controller: str) -> None:
    preps = [prepare_mission(popup_across(), 0), prepare_mission(mover_across(), 1)]
    # neither replanner nor filter: it flies on into the pop-up
    preps.append(
        prepare_mission(popup_across(), 2).with_replan(False).with_config({"cbf": {"enabled": False}})
    )
    alone = [fly_prepared(p, controller) for p in preps]
    together = fly_prepared_many(preps, controller, batch=len(preps))
    for a, b in zip(alone, together, strict=True):
        assert a.status == b.status
        assert len(a.log) == len(b.log)
        cols_b = b.log.columns()
        for name, x in a.log.columns().items():
            if name == "step_time_s":  # wall time
                continue
            y = cols_b[name]
            if x.dtype.kind == "f":
                np.testing.assert_allclose(y, x, rtol=0.0, atol=1e-9, err_msg=name)
            else:
                np.testing.assert_array_equal(y, x, err_msg=name)
        assert_close(
            {k: v for k, v in b.metrics.items() if k not in TIMING},
            {k: v for k, v in a.metrics.items() if k not in TIMING},
        )
        assert_close(b.info["encounters"], a.info["encounters"])
    for a, b in zip(alone[:2], together[:2], strict=True):  # the two with a replanner
        assert_close(_replans(b), _replans(a))
        # not void: each replanned (a new reference spliced in) and reached the goal undetected
        assert any(e["adopted"] for e in b.info["replans"])
        assert b.metrics["reached_goal"] and b.metrics["detected_steps"] == 0
    # and the one without a replanner was seen: the replans above made the difference
    assert together[2].metrics["detected_steps"] > 0
