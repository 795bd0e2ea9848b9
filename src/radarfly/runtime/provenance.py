"""Where a result was measured: the machine and the commit.

One implementation for ``radarfly paper`` (the header of ``docs/results.md``) and the benchmarks (the
machine line of each ``docs/BENCHMARKS.md`` section).
"""

from __future__ import annotations

import os
import platform
import subprocess
from pathlib import Path

import numpy as np

#: Appended to the commit hash when tracked files differ from it.
DIRTY_MARKER = " + uncommitted changes"


def _cpu_model() -> str:
    cpu = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return cpu


def _memory_gib() -> float | None:
    try:
        with open("/proc/meminfo") as fh:
            return int(fh.readline().split()[1]) / 2**20
    except (OSError, ValueError, IndexError):
        return None


def machine_description(*, memory: bool = False) -> str:
    """CPU model, core count (with ``memory``: the RAM too), Python and numpy versions, on one line."""
    mem = _memory_gib() if memory else None
    ram = f", {mem:.0f} GiB RAM" if mem is not None else ""
    return (
        f"{_cpu_model()}, {os.cpu_count()} cores{ram}; Python {platform.python_version()}, "
        f"numpy {np.__version__}"
    )


def commit_description(cwd: str | Path | None = None) -> str:
    """The short hash of ``HEAD`` of the checkout holding ``cwd`` (default: this package).

    Followed by :data:`DIRTY_MARKER` when tracked files are modified; ``"unknown"`` outside a git checkout.
    """
    where = Path(cwd) if cwd is not None else Path(__file__).resolve().parent

    def git(*args: str) -> subprocess.CompletedProcess[str]:
        return subprocess.run(
            ["git", *args], capture_output=True, text=True, timeout=5, cwd=where, check=False
        )

    try:
        head = git("rev-parse", "--short", "HEAD")
        if head.returncode != 0:
            return "unknown"
        dirty = git("status", "--porcelain", "--untracked-files=no")
        return head.stdout.strip() + (DIRTY_MARKER if dirty.stdout.strip() else "")
    except (OSError, subprocess.SubprocessError):
        return "unknown"


__all__ = ["DIRTY_MARKER", "commit_description", "machine_description"]
