"""Shared helpers for the benchmark scripts: timing, machine description, docs/BENCHMARKS.md sections.

Every benchmark writes one section of ``docs/BENCHMARKS.md`` between markers
``<!-- BEGIN name -->`` and ``<!-- END name -->`` so the scripts can run in any order and re-running one
replaces only its own section.
"""

from __future__ import annotations

import re
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

from radarfly import provenance

ROOT = Path(__file__).resolve().parents[1]
BENCH_MD = ROOT / "docs" / "BENCHMARKS.md"
HEADER = (
    "# Benchmarks\n\n"
    "Produced by `make bench` (each script in `benchmarks/` rewrites its own section). Figures are medians "
    "over repeats, with ratios against a baseline measured in the same run; the machines are shared and "
    "noisy, so compare ratios rather than absolute times across runs.\n\n"
)


def machine_description() -> str:
    """One line: the machine, the commit and the time.

    The machine is :func:`radarfly.provenance.machine_description` (with its RAM), the commit
    :func:`radarfly.provenance.commit_description` (marked when the checkout has uncommitted changes): the
    same description as the header of ``docs/results.md``.
    """
    return (
        f"{provenance.machine_description(memory=True)}; commit {provenance.commit_description(ROOT)}; "
        f"{time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}"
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
