"""Line-of-sight tables on a Dask cluster from the command line (``--dask ADDRESS``), and on local processes.

Issue 15, item 1: ``radarfly plan`` / ``fly`` build their tables on the cluster at ``--dask ADDRESS`` (bit for
bit the tables built in this process), ``campaign`` runs its flights there; an unreachable scheduler is one
line and a non-zero exit, no traceback. The local build ships the terrain once per worker and gets the slopes
back through shared memory: the same tables, stored in the cache by the workers.
"""

from __future__ import annotations

import mmap
import os
import time
from pathlib import Path

import numpy as np
import pytest

from radarfly.commands import cli
from radarfly.scenario import load_scenario
from radarfly.world import Radar, Terrain, World, table_cache
from radarfly.world import table_build as tb
from radarfly.world.horizon import compute_slope

ROOT = Path(__file__).resolve().parents[1]
RIDGE = ROOT / "scenarios" / "ridge.toml"


@pytest.fixture
def cache(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    monkeypatch.setenv(table_cache.CACHE_ENV, str(tmp_path / "cache"))
    return tmp_path / "cache" / "horizon"


def test_plan_with_dask_builds_the_same_tables_on_the_cluster(
    cache: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(
        n_workers=2, threads_per_worker=1, processes=False, dashboard_address=None
    ) as cluster:
        args = ["plan", str(RIDGE), "--dask", cluster.scheduler_address, "--budget", "2", "--no-figures"]
        code = cli.main([*args, "--out", str(tmp_path / "out")])
        ran_on_cluster = any(p.endswith("dask_task") for p in cluster.scheduler.task_prefixes)
    assert code == 0, capsys.readouterr().err
    assert ran_on_cluster  # the tables were computed by the cluster's workers
    world = World.from_scenario(load_scenario(RIDGE))
    tables = [r.horizon for r in world.radars if r.horizon is not None]
    built = [t for t in tables if (cache / f"{t.cache_key}.npy").is_file()]
    assert len(built) >= 1
    for t in built:  # the cached tables (gathered from the cluster) equal this process's, bit for bit
        local = compute_slope(t.terrain, t.antenna, t.azimuths, t.ranges, t.lowering)
        np.testing.assert_array_equal(np.load(cache / f"{t.cache_key}.npy"), local)
    assert not tb._DASK_STACK  # the block closed its client


@pytest.mark.parametrize("command", ["plan", "fly", "campaign"])
def test_an_unreachable_scheduler_is_one_line(
    command: str, tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    pytest.importorskip("distributed")
    monkeypatch.setattr(tb, "DASK_CONNECT_TIMEOUT_S", 0.5)
    dead = "tcp://127.0.0.1:9"  # the discard port: nothing listens there
    head = ["campaign", "--n", "1"] if command == "campaign" else [command, str(RIDGE)]
    code = cli.main([*head, "--dask", dead, "--out", str(tmp_path / "out")])
    err = capsys.readouterr().err
    assert code == 2
    assert "Traceback" not in err and len(err.strip().splitlines()) == 1
    assert "--dask" in err and dead in err
    with pytest.raises(tb.ScenarioError, match="--dask"):
        tb.connect_dask("not a scheduler address")


def test_local_workers_share_out_the_tables_and_cache_them(cache: Path) -> None:
    terrain = Terrain.hills([(400.0, 300.0, 50.0, 150.0), (-200.0, 100.0, 30.0, 90.0)])
    radars = [Radar(f"R{i}", 60.0 * i - 150.0, 20.0 * i, 250.0 + 20.0 * i).bind(terrain) for i in range(7)]
    tables = [r.horizon for r in radars if r.horizon is not None]
    stats = tb.build_tables(tables, workers=2)
    assert stats.computed == 7 and stats.workers == 2
    assert len(stats.worker_cpu_s) == 2 and min(stats.worker_cpu_s) > 0.0  # both processes computed
    for t in tables:
        local = compute_slope(t.terrain, t.antenna, t.azimuths, t.ranges, t.lowering)
        np.testing.assert_array_equal(t.slope, local)
        np.testing.assert_array_equal(np.load(cache / f"{t.cache_key}.npy"), local)  # stored by a worker
    fresh = [
        Radar(f"R{i}", 60.0 * i - 150.0, 20.0 * i, 250.0 + 20.0 * i).bind(terrain).horizon for i in range(7)
    ]
    again = tb.build_tables([t for t in fresh if t is not None], workers=2)
    assert again.from_cache == 7 and again.computed == 0


_MAIN_PID = os.getpid()
_BLOCK = mmap.mmap(-1, 8 * 64)  # shared with the forked children


def _square_into_block(i: int) -> bool:
    """A task of share_tasks: i^2 into the shared block; the child that takes task 5 dies instead."""
    if i == 5 and os.getpid() != _MAIN_PID:
        os._exit(3)
    np.frombuffer(_BLOCK, dtype=float)[i] = float(i * i)
    time.sleep(0.002)
    return True


def test_share_tasks_runs_every_task_once_and_redoes_a_dead_childs() -> None:
    from radarfly.runtime.parallel import share_tasks

    out = np.frombuffer(_BLOCK, dtype=float)
    out[:] = -1.0
    run = share_tasks(_square_into_block, 40, workers=2)
    assert all(run.done) and len(run.done) == 40
    np.testing.assert_array_equal(out[:40], np.arange(40.0) ** 2)
    assert np.all(out[40:] == -1.0)
    # this process took tasks too; task 5 was redone here after its child died (or taken here first)
    assert len(run.tasks) == 2 and run.tasks[0] >= 1 and sum(run.tasks) <= 40


def test_share_tasks_stops_at_the_deadline() -> None:
    from radarfly.runtime.parallel import share_tasks

    t0 = time.perf_counter()
    run = share_tasks(_square_into_block, 64, workers=1, deadline=t0 + 0.02)  # 2 ms a task
    assert time.perf_counter() - t0 < 0.02 + 0.03
    n = sum(run.done)
    assert 1 <= n < 64 and run.done == tuple(i < n for i in range(64))  # in order, up to the deadline
