"""The agile set (references, binding rows, its section of results.md) and the paper-rate variant."""

from __future__ import annotations

import math

import numpy as np
import pytest

from radarfly.control import make_controller
from radarfly.experiments.agile import (
    AgileRecord,
    ClimbSidestep,
    TurningSteps,
    agile_findings,
    agile_lines,
    agile_references,
    fly_agile,
)
from radarfly.experiments.definitions import PAPER_RATE_VARIANT, paper_rate_bandwidth, paper_rate_tables
from radarfly.experiments.tuned import EvalRecord, TunedRun, held_out, paper_rate_lines, position_bandwidth
from radarfly.sim.references import Climb
from radarfly.vehicle import VehicleParams


def test_turning_steps_turn_the_heading_at_every_jump() -> None:
    ref = TurningSteps(steps=((10.0, 0.0, 0.0), (0.0, 10.0, 0.0)), hold=2.0, yaw=0.3)
    for t, pos, yaw in (
        (1.0, (0, 0, 10), 0.3),
        (2.5, (10, 0, 10), 0.3 + math.pi / 2),
        (5.0, (10, 10, 10), 0.3 + math.pi),
    ):
        r = ref.sample(t)
        np.testing.assert_allclose(r.pos, pos)
        assert r.yaw == pytest.approx(yaw) and np.all(r.vel == 0.0) and np.all(r.acc == 0.0)
    np.testing.assert_allclose(ref.initial_state(VehicleParams()).euler, (0.0, 0.0, 0.3))


def test_climb_sidestep_is_the_climb_moved_sideways_from_its_start() -> None:
    p = VehicleParams()
    plain, side = Climb.at_motor_limit(p, 0.95), ClimbSidestep.at_motor_limit(p, 0.95, side=5.0)
    for t in (0.5, 1.0, 1.3, 2.7, 6.0):
        a, b = plain.sample(t), side.sample(t)
        np.testing.assert_allclose(b.pos - a.pos, (5.0 if t >= plain.t_start else 0.0, 0.0, 0.0))
        np.testing.assert_allclose(b.vel, a.vel)
        np.testing.assert_allclose(b.acc, a.acc)


def test_the_turning_steps_bind_the_cascades_motor_rows() -> None:
    p = VehicleParams()
    label, ref = next((lab, r) for lab, r in agile_references(p, quick=True) if "steps" in lab)
    rec = fly_agile((label, ref, "lpv-mpc-itasmc", {}, p, 0.0))
    assert rec.status == "ok"
    # one 10 m jump with a quarter turn in 2 s: the yaw cannot follow within its bound (measured 7 %)
    assert rec.qp_active > 0.03 and rec.outside_layer > 0.0


def test_agile_findings_name_who_lost_attitude_and_who_tracked_best() -> None:
    nan = math.nan
    recs = [
        AgileRecord("steps", "lpv-mpc-itasmc", 0.04, "ok", 5.2, 10.0, 0.03, 0.044, 0.16, 5.9),
        AgileRecord("steps", "pid", 0.04, "tilt beyond 90 deg at t = 5.39 s", 2.7, 10.0, 0.07, nan, nan, nan),
        AgileRecord("steps", "lqr", 0.04, "ok", 6.5, 10.6, 0.01, nan, nan, nan),
    ]
    (line,) = agile_findings(recs)
    assert "at 40 ms lpv-mpc-itasmc tracks best (5.2 m RMSE)" in line  # pid's lower RMSE is of a lost flight
    assert "pid lost attitude" in line and "bind on 4.4 %" in line and "outside the layer on 16.0 %" in line
    lines = agile_lines(recs)
    assert lines[0] == "## Agile set" and sum(row.startswith("| steps |") for row in lines) == 3


def test_paper_rate_variant_flies_every_controller_at_one_bandwidth() -> None:
    p = VehicleParams()
    tables = paper_rate_tables(p)
    assert set(tables) == {"lpv-mpc-itasmc", "pid", "lqr"}
    # the rates' own bandwidth: the hold-delay rule 1 / (8 (0.4 + 0.1) / 2) = 0.5 rad/s at 10 / 2.5 Hz
    assert paper_rate_bandwidth(p) == pytest.approx(0.5)
    for name, table in tables.items():
        assert table["preset"] == "paper"
        assert position_bandwidth(name, table, p) == pytest.approx(0.5), name
        make_controller(name, p, config=table)  # a valid table
    # the section: one row per controller, the best named with its intervals
    recs = [
        EvalRecord(c, PAPER_RATE_VARIANT, ref, s, "ok", rmse * (1 + 0.01 * s), 1.0, 0.1, 0.01, 5.0, 0.0, 0.5)
        for c, rmse in (("lpv-mpc-itasmc", 0.5), ("pid", 0.9), ("lqr", 0.7))
        for s in range(3)
        for ref in [label for label, _ in held_out(1.0)]
    ]
    lines = paper_rate_lines(TunedRun([], [], 3, 1.0, recs))
    assert lines[0] == "## Paper rates at equal bandwidths"
    assert (
        sum(row.startswith(("| lpv-mpc-itasmc | 0.5 |", "| pid | 0.5 |", "| lqr | 0.5 |")) for row in lines)
        == 3
    )
    assert any(row.startswith("- At the paper's rates the cascade tracks best") for row in lines)
