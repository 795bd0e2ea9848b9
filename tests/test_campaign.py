"""Campaigns: seeded, deterministic on processes and on a real Dask cluster, resumable, failures as data."""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any

import numpy as np
import pytest

import radarfly as rf
from radarfly import campaign
from radarfly.campaign import CampaignSpec, random_scenario, run_campaign, run_one, summarize
from radarfly.scenario import Scenario
from tests.test_fly_many_replan import assert_close

#: Small, quick missions (seconds each) that still have radars, hills, wind, gusts, mismatch and noise.
SMALL = CampaignSpec(
    size=300.0, radar_range=(50.0, 80.0), ceiling=100.0, hill_height=(10.0, 40.0), planner_iterations=1500
)
TIMING = {"step_time_median_us", "step_time_p99_us", "realtime_factor", "wall_time_s"}


def _physics(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    return [{k: v for k, v in r.items() if k not in TIMING} for r in sorted(rows, key=lambda r: r["index"])]


def test_random_scenarios_valid_seeded_and_distinct() -> None:
    a, pa = random_scenario(5, 3, SMALL)
    b, pb = random_scenario(5, 3, SMALL)
    c, _ = random_scenario(5, 4, SMALL)
    assert a == b and pa == pb
    assert a != c
    for i in range(30):
        d, _ = random_scenario(11, i, SMALL)
        Scenario.from_dict(d)  # every drawn mission is a valid scenario (start/goal clear of coverage)


def test_local_processes_and_dask_give_identical_metrics(tmp_path: Path) -> None:
    from distributed import Client, LocalCluster

    n = 4
    local = run_campaign(n, 7, tmp_path / "local", workers=2, spec=SMALL)
    with (
        LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cluster,
        Client(cluster) as client,
    ):
        dask = run_campaign(n, 7, tmp_path / "dask", dask_client=client, spec=SMALL)
    rows_l, rows_d = local.to_pylist(), dask.to_pylist()
    assert [r["index"] for r in rows_l] == list(range(n))
    assert _physics(rows_l) == _physics(rows_d)
    assert all(r["status"] == "ok" for r in rows_l), [r["reason"] for r in rows_l]
    assert sum(r["detected_steps"] for r in rows_l) == 0


#: SMALL with pop-ups and movers (smaller, so that they fit its world).
THREATS = dataclasses.replace(SMALL, threats=True, threat_range=(40.0, 60.0))


def test_batched_campaign_with_threats_gives_the_rows_flown_one_by_one(tmp_path: Path) -> None:
    n = 4
    # PID: an array form, so the batches fly in lockstep (the cascade's replanning flights in lockstep:
    # tests/test_fly_many_replan.py)
    kw = {"spec": THREATS, "controller": "pid"}
    alone = run_campaign(n, 0, tmp_path / "alone", batch=None, **kw).to_pylist()
    one = run_campaign(n, 0, tmp_path / "w1", **kw).to_pylist()
    two = run_campaign(n, 0, tmp_path / "w2", workers=2, **kw).to_pylist()
    # same detections, goals, encounters (exactly), P(seen) and every other float to 1e-9
    assert_close(_physics(one), _physics(alone))
    assert_close(_physics(two), _physics(alone))
    flown = [r for r in alone if r["status"] == "ok"]
    # not void: flights with threats that replanned, with and without a mover (the plan shared without one)
    assert len(flown) >= 3 and all(r["encounters"] >= 1 for r in flown)
    assert {r["n_movers"] for r in flown} == {0.0, 1.0}
    assert all(r["reached_goal"] for r in flown) and all(
        r["detection_probability"] is not None for r in flown
    )


def test_cascade_campaign_shares_plans_and_gives_the_rows_flown_one_by_one(tmp_path: Path) -> None:
    # the cascade in lockstep (its array form), the take-off plan shared where no threat moves
    alone = run_campaign(3, 0, tmp_path / "alone", spec=THREATS, batch=None).to_pylist()
    shared = run_campaign(3, 0, tmp_path / "shared", spec=THREATS).to_pylist()
    assert_close(_physics(shared), _physics(alone))
    assert [r["n_movers"] for r in alone] == [0.0, 1.0, 0.0] and all(r["status"] == "ok" for r in alone)


def test_interrupted_campaign_resumes_without_rerunning(tmp_path: Path) -> None:
    out = tmp_path / "c"

    def stop_after_two(done: int, total: int, row: dict[str, Any]) -> None:
        if done == 2:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        run_campaign(4, 3, out, spec=SMALL, progress=stop_after_two)
    assert campaign.done_indices(out) == {0, 1}
    assert len(pq_rows(out)) == 2  # consolidated even when interrupted
    first = {p.name: p.stat().st_mtime_ns for p in (out / "flights").iterdir()}
    ran: list[int] = []
    table = run_campaign(4, 3, out, spec=SMALL, progress=lambda d, t, r: ran.append(r["index"]))
    assert sorted(ran) == [2, 3]
    assert {p.name: p.stat().st_mtime_ns for p in (out / "flights").iterdir() if p.name in first} == first
    assert [r["index"] for r in table.to_pylist()] == [0, 1, 2, 3]
    # a resumed campaign equals one run straight through
    straight = run_campaign(4, 3, tmp_path / "straight", spec=SMALL)
    assert _physics(table.to_pylist()) == _physics(straight.to_pylist())


def pq_rows(out: Path) -> list[dict[str, Any]]:
    import pyarrow.parquet as pq

    return pq.read_table(out / "campaign.parquet").to_pylist()


def test_failures_are_rows_not_crashes(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    # a walled-in goal: planning must fail within its budget and be recorded as such
    walled = {
        "world": {"bounds": [[0.0, 300.0], [0.0, 300.0], [0.0, 40.0]]},
        "terrain": {"kind": "flat"},
        "radars": [{"position": [x, y], "range": 60.0} for x in (150.0, 250.0) for y in (150.0, 250.0)],
        "mission": {
            "start": [30.0, 30.0, 20.0],
            "goal": [200.0, 200.0, 20.0],
            "clearance": 10.0,
            "margin": 5.0,
        },
    }
    rf.World.from_scenario(Scenario.from_dict(walled))
    row = run_one(0, 0, template=walled, spec=CampaignSpec(planner_iterations=400))
    assert row["status"] == "planning_failed" and row["reason"]
    assert row["rmse_pos_m"] is None

    calls = {"n": 0}
    from radarfly import pipeline

    real_fly = pipeline.fly_prepared

    def flaky_fly(*args: Any, **kwargs: Any) -> Any:
        calls["n"] += 1
        if calls["n"] == 2:
            raise RuntimeError("injected failure")
        return real_fly(*args, **kwargs)

    def broken_lockstep(*args: Any, **kwargs: Any) -> Any:
        raise RuntimeError("lockstep failure")

    monkeypatch.setattr("radarfly.pipeline.fly_prepared", flaky_fly)
    # a batch whose lockstep fails is flown again one flight at a time: only the failing flight is an error
    monkeypatch.setattr("radarfly.pipeline.fly_prepared_many", broken_lockstep)
    table = run_campaign(3, 1, tmp_path / "f", spec=SMALL, controller="pid")
    rows = table.to_pylist()
    assert [r["status"] for r in rows].count("error") == 1
    err = next(r for r in rows if r["status"] == "error")
    assert "RuntimeError: injected failure" in err["reason"]
    s = summarize(table)
    assert s["unhandled_exceptions"] == 1 and s["flights"] == 3
    assert s["status"]["ok"] == 2
    # issue 16: the detection probabilities are tabulated (the per-radar list as its values, space-separated)
    ok = [r for r in rows if r["status"] == "ok"]
    for r in ok:
        per = [float(v) for v in r["detection_probability_per_radar"].split()]
        assert per and all(0.0 <= p <= 1.0 for p in per)
        assert r["detection_probability"] == pytest.approx(1.0 - np.prod([1.0 - p for p in per]), abs=1e-5)
    assert s["detection_probability"]["max"] == max(r["detection_probability"] for r in ok)


def test_cli_campaign(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from radarfly.commands.cli import main

    assert main(["campaign", "--n", "0", "--out", str(tmp_path)]) == 2
    assert "--n" in capsys.readouterr().err
    assert main(["campaign", "--n", "2", "--batch", "-1", "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert "--batch" in err and "Traceback" not in err and len(err.strip().splitlines()) == 1
    assert main(["tune", "--controller", "pid", "--batch", "-3", "--out", str(tmp_path / "g.toml")]) == 2
    assert "--batch" in capsys.readouterr().err
    summary_min = np.inf
    code = main(["campaign", "--n", "2", "--seed", "4", "--out", str(tmp_path / "cli")])
    assert code == 0
    import json

    s = json.loads((tmp_path / "cli" / "summary.json").read_text())
    assert s["flights"] == 2 and s["unhandled_exceptions"] == 0
    summary_min = s["min_radar_margin_m"]["min"]
    assert summary_min > 0.0
    assert (tmp_path / "cli" / "distributions.png").stat().st_size > 10_000
