"""The process pool (radarfly.runtime.parallel) and the machine/commit description
(radarfly.runtime.provenance) that ``radarfly paper``, the campaigns and the benchmarks share."""

from __future__ import annotations

import math
import os
import platform
import subprocess
from pathlib import Path

import numpy as np
import pytest

from radarfly.runtime.parallel import process_map
from radarfly.runtime.provenance import DIRTY_MARKER, commit_description, machine_description

TASKS = [5, 3, 8, 1, 6, 2]


@pytest.mark.parametrize("workers", [1, 2])
def test_ordered_results_are_in_task_order_and_each_is_reported(workers: int) -> None:
    seen: list[tuple[int, int, int, int]] = []
    out = list(
        process_map(
            math.factorial,
            TASKS,
            workers=workers,
            progress=lambda d, n, t, r: seen.append((d, n, t, r)),
        )
    )
    assert out == [math.factorial(t) for t in TASKS]
    assert [d for d, *_ in seen] == list(range(1, len(TASKS) + 1))
    assert all(n == len(TASKS) and r == math.factorial(t) for _, n, t, r in seen)


def test_unordered_results_are_every_result_once_with_their_own_task() -> None:
    pairs: list[tuple[int, int]] = []
    out = list(
        process_map(
            math.factorial, TASKS, workers=2, ordered=False, progress=lambda d, n, t, r: pairs.append((t, r))
        )
    )
    assert sorted(out) == sorted(math.factorial(t) for t in TASKS)
    assert sorted(pairs) == sorted((t, math.factorial(t)) for t in TASKS)


def test_spawned_workers_give_the_same_results() -> None:
    assert list(process_map(math.isqrt, [16, 99, 10**12], workers=2, start_method="spawn")) == [4, 9, 10**6]


def test_one_worker_runs_in_this_process_so_closures_need_no_pickling() -> None:
    pid = os.getpid()
    assert list(process_map(lambda x: (x, os.getpid()), [1, 2], workers=1)) == [(1, pid), (2, pid)]


def test_an_exception_in_a_worker_reaches_the_caller() -> None:
    with pytest.raises(ValueError):
        list(process_map(math.factorial, [3, -1, 4], workers=2))


def _git(repo: Path, *args: str) -> str:
    cmd = ["git", "-c", "user.email=t@example.org", "-c", "user.name=t", *args]
    return subprocess.run(cmd, cwd=repo, check=True, capture_output=True, text=True).stdout.strip()


def test_commit_is_the_short_head_and_marks_modified_tracked_files(tmp_path: Path) -> None:
    _git(tmp_path, "init", "-q")
    (tmp_path / "a.txt").write_text("one\n")
    _git(tmp_path, "add", "a.txt")
    _git(tmp_path, "commit", "-q", "-m", "first")
    head = _git(tmp_path, "rev-parse", "--short", "HEAD")
    assert commit_description(tmp_path) == head
    (tmp_path / "untracked.txt").write_text("not part of the commit's tree\n")
    assert commit_description(tmp_path) == head
    (tmp_path / "a.txt").write_text("two\n")
    assert commit_description(tmp_path) == head + DIRTY_MARKER == f"{head} + uncommitted changes"


def test_commit_outside_a_checkout_is_unknown(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("GIT_CEILING_DIRECTORIES", str(tmp_path))  # git must not look above tmp_path
    assert commit_description(tmp_path) == "unknown"


def test_machine_description_names_cores_python_and_numpy() -> None:
    text = machine_description()
    assert f", {os.cpu_count()} cores; Python {platform.python_version()}, numpy {np.__version__}" in text
    assert "RAM" not in text
    if Path("/proc/meminfo").is_file():
        kb = int(Path("/proc/meminfo").read_text().split()[1])
        assert f"{os.cpu_count()} cores, {kb / 2**20:.0f} GiB RAM;" in machine_description(memory=True)
