"""Shared helpers for the benchmark scripts: timing, machine description, docs/BENCHMARKS.md sections.

Every benchmark writes one section of ``docs/BENCHMARKS.md`` between markers
``<!-- BEGIN name -->`` and ``<!-- END name -->`` so the scripts can run in any order and re-running one
replaces only its own section.
"""

from __future__ import annotations

import json
import re
import sys
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

from radarfly.runtime import provenance

ROOT = Path(__file__).resolve().parents[1]
BENCH_MD = ROOT / "docs" / "BENCHMARKS.md"
RESULTS_DIR = ROOT / "benchmarks" / "results"
HEADER = (
    "# Benchmarks\n\n"
    "Produced by `make bench` (each script in `benchmarks/` rewrites its own section). Figures are medians "
    "over repeats, with ratios against a baseline measured in the same run; the machines are shared and "
    "noisy, so compare ratios rather than absolute times across runs.\n\n"
)


def machine_description() -> str:
    """One line: the machine, the commit and the time.

    The machine is :func:`radarfly.runtime.provenance.machine_description` (with its RAM), the commit
    :func:`radarfly.runtime.provenance.commit_description` (marked when the checkout has uncommitted changes): the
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


def table(columns: list[str], rows: list[list[object]], title: str | None = None) -> dict[str, object]:
    """One table of a results section: column headers and rows of plain values (numbers or strings)."""
    return {"title": title, "columns": list(columns), "rows": [list(r) for r in rows]}


def section(
    id: str,
    title: str,
    what: str,
    tables: list[dict[str, object]] | None = None,
    figures: dict[str, object] | None = None,
) -> dict[str, object]:
    """One section of a results file.

    ``what`` is at most a short paragraph: what is measured and against what. ``figures`` holds the named
    headline numbers (a target's figure, a ratio) that the closing notes and targets quote.
    """
    return {"id": id, "title": title, "what": what, "tables": tables or [], "figures": figures or {}}


def write_results(name: str, sections: list[dict[str, object]], command: str | None = None) -> Path:
    """Write ``benchmarks/results/<name>.json``: the figures of one benchmark script with its provenance.

    The file holds ``benchmark``, ``command`` (how to reproduce it), ``machine``, ``commit``, ``date`` and
    ``sections`` (each made by :func:`section`). ``docs/BENCHMARKS.md`` is rendered from these files; nobody
    edits a figure by hand.
    """
    RESULTS_DIR.mkdir(parents=True, exist_ok=True)
    payload = {
        "benchmark": name,
        "command": command or "python " + " ".join(["benchmarks/" + Path(sys.argv[0]).name, *sys.argv[1:]]),
        "machine": provenance.machine_description(memory=True),
        "commit": provenance.commit_description(ROOT),
        "date": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()),
        "sections": sections,
    }
    path = RESULTS_DIR / f"{name}.json"
    path.write_text(json.dumps(payload, indent=1, default=float) + "\n")
    print(f"wrote {path}")
    return path
