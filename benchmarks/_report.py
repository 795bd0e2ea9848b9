"""Shared helpers for the benchmark scripts: timing, machine description, docs/BENCHMARKS.md sections.

Every benchmark writes one section of ``docs/BENCHMARKS.md`` between markers
``<!-- BEGIN name -->`` and ``<!-- END name -->`` so the scripts can run in any order and re-running one
replaces only its own section.
"""

from __future__ import annotations

import os
import platform
import re
import subprocess
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
BENCH_MD = ROOT / "docs" / "BENCHMARKS.md"
HEADER = (
    "# Benchmarks\n\n"
    "Produced by `make bench` (each script in `benchmarks/` rewrites its own section). Figures are medians "
    "over repeats, with ratios against a baseline measured in the same run; the machines are shared and "
    "noisy, so compare ratios rather than absolute times across runs.\n\n"
)


def machine_description() -> str:
    """One line describing the machine: CPU model, cores, memory, Python and numpy versions."""
    cpu = platform.processor() or platform.machine()
    try:
        with open("/proc/cpuinfo") as fh:
            for line in fh:
                if line.startswith("model name"):
                    cpu = line.split(":", 1)[1].strip()
                    break
    except OSError:
        pass
    mem = ""
    try:
        with open("/proc/meminfo") as fh:
            kb = int(fh.readline().split()[1])
            mem = f", {kb / 2**20:.0f} GiB RAM"
    except (OSError, ValueError, IndexError):
        pass
    try:
        commit = subprocess.run(
            ["git", "rev-parse", "--short", "HEAD"], cwd=ROOT, capture_output=True, text=True, check=False
        ).stdout.strip()
    except OSError:
        commit = "?"
    return (
        f"{cpu}, {os.cpu_count()} cores{mem}; Python {platform.python_version()}, numpy {np.__version__}; "
        f"commit {commit or '?'}; {time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}"
    )


def time_call(fn: Callable[[], object], repeats: int = 7, number: int = 1) -> np.ndarray:
    """Wall-clock seconds per call of ``fn`` for each of ``repeats`` rounds of ``number`` calls."""
    out = np.empty(repeats)
    for i in range(repeats):
        t0 = time.perf_counter()
        for _ in range(number):
            fn()
        out[i] = (time.perf_counter() - t0) / number
    return out


def write_section(name: str, markdown: str) -> None:
    """Replace (or append) the section ``name`` of docs/BENCHMARKS.md with ``markdown``."""
    BENCH_MD.parent.mkdir(parents=True, exist_ok=True)
    text = BENCH_MD.read_text() if BENCH_MD.exists() else HEADER
    block = f"<!-- BEGIN {name} -->\n{markdown.rstrip()}\n\n_Machine: {machine_description()}_\n<!-- END {name} -->"
    pattern = re.compile(rf"<!-- BEGIN {re.escape(name)} -->.*?<!-- END {re.escape(name)} -->", re.S)
    if pattern.search(text):
        text = pattern.sub(lambda _m: block, text)
    else:
        text = text.rstrip() + "\n\n" + block + "\n"
    BENCH_MD.write_text(text)
    print(f"wrote section '{name}' of {BENCH_MD}")
