"""`radarfly compare`: one plan, one seed, every controller; the table has one row per controller."""

from __future__ import annotations

import csv
import dataclasses
from pathlib import Path

import numpy as np
import pytest

import radarfly as rf
from radarfly.campaign.compare import COLUMNS, DISTURBED, compare, with_disturbance, write_tables
from radarfly.commands.cli import main

from .test_mission import SMALL_SCENARIO, write_scenario

CONTROLLERS = ("lpv-mpc-itasmc", "pid", "lqr")
#: Flights are cut to their first 20 s: enough to pass the hill between the radars' spheres.
DURATION = 20.0


@pytest.fixture(scope="module")
def disturbed_comparison() -> rf.compare.Comparison:  # type: ignore[name-defined]
    scn = with_disturbance(rf.Scenario.from_dict(SMALL_SCENARIO))
    return compare(scn, CONTROLLERS, ablations=("cbf",), seed=3, duration=DURATION)


def test_one_row_per_controller_and_the_same_plan_for_each(disturbed_comparison) -> None:  # type: ignore[no-untyped-def]
    comp = disturbed_comparison
    rows = comp.rows()
    assert [r["controller"] for r in rows] == [*CONTROLLERS, "lpv-mpc-itasmc -cbf"]
    for e in comp.entries:
        # the very same plan and trajectory objects, and the same seed (hence the same disturbance draws)
        assert e.result.info["plan"] is comp.plan
        assert e.result.reference is comp.trajectory
        assert e.result.info["seed"] == 3
        # and what was flown is that reference, sample by sample
        ts = e.result.log.t
        np.testing.assert_array_equal(e.result.log.ref_pos, comp.trajectory.sample_many(ts)[0])
    comp.check_same_plan()
    first = comp.entries[0].result.log.ref_pos
    for e in comp.entries[1:]:
        np.testing.assert_array_equal(e.result.log.ref_pos, first)
    # the plant each flew is the same disturbed plant (+20 % mass)
    masses = [e.result.info["plant_params"].mass for e in comp.entries]
    assert masses == [pytest.approx(rf.VehicleParams().mass * DISTURBED["mass_scale"])] * len(masses)


def test_the_filter_is_stated_per_row_and_the_ablation_has_none(disturbed_comparison) -> None:  # type: ignore[no-untyped-def]
    comp = disturbed_comparison
    cbf = {e.label: e.cbf for e in comp.entries}
    assert cbf["lpv-mpc-itasmc"] is True and cbf["lpv-mpc-itasmc -cbf"] is False
    ablated = comp.entries[-1].result.metrics
    assert ablated["cbf_active_fraction"] == 0.0
    assert any("without a CBF safety filter: " in n and "lpv-mpc-itasmc -cbf" in n for n in comp.notes())
    for e in comp.entries:
        assert e.result.ok, e.result.status
        assert e.result.metrics["detected_steps"] == 0


def test_check_same_plan_catches_another_plan(disturbed_comparison) -> None:  # type: ignore[no-untyped-def]
    comp = disturbed_comparison
    other = dataclasses.replace(comp, entries=list(comp.entries))
    e = other.entries[1]
    info = dict(e.result.info, plan=object())
    other.entries[1] = dataclasses.replace(e, result=dataclasses.replace(e.result, info=info))
    with pytest.raises(AssertionError, match="another plan"):
        other.check_same_plan()


def test_tables_have_every_metric(disturbed_comparison, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    md, path_csv = write_tables(disturbed_comparison, tmp_path)
    with path_csv.open() as fh:
        rows = list(csv.DictReader(fh))
    assert [r["controller"] for r in rows] == [*CONTROLLERS, "lpv-mpc-itasmc -cbf"]
    assert set(COLUMNS) <= set(rows[0])
    text = md.read_text()
    assert "the same plan" in text and "mass_scale = 1.2" in text
    assert text.count("\n| ") == 1 + len(rows)  # header + one line per row


def test_cli_compare_writes_tables_and_overlay(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    scn_file = write_scenario(SMALL_SCENARIO, tmp_path / "small.toml")
    out = tmp_path / "cmp"
    code = main(
        [
            "compare",
            str(scn_file),
            "--controllers",
            ",".join(CONTROLLERS),
            "--duration",
            "12",
            "--out",
            str(out),
        ]
    )
    text = " ".join(capsys.readouterr().out.split())
    assert code == 0
    with (out / "comparison.csv").open() as fh:
        rows = list(csv.DictReader(fh))
    assert [r["controller"] for r in rows] == list(CONTROLLERS)
    assert all(r["status"] == "ok" and r["detected_steps"] == "0" for r in rows)
    assert (out / "tracking_error_overlay.png").stat().st_size > 20_000
    for name in CONTROLLERS:
        assert name in text
    assert "same plan" in text and "comparison.md" in text


def test_cli_compare_rejects_an_unknown_controller_before_planning(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    scn_file = write_scenario(SMALL_SCENARIO, tmp_path / "small.toml")
    code = main(["compare", str(scn_file), "--controllers", "pid,nope", "--out", str(tmp_path / "o")])
    assert code == 2
    assert "nope" in capsys.readouterr().err
    assert not (tmp_path / "o").exists()
