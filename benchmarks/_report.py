"""Shared helpers for the benchmark scripts: timing, and their figures written as JSON.

Every benchmark writes ``benchmarks/results/<name>.json`` with :func:`write_results` (sections made by
:func:`section`, tables by :func:`table`); ``python benchmarks/render.py`` renders all of them into
``docs/BENCHMARKS.md``.
"""

from __future__ import annotations

import json
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

from radarfly.runtime import provenance

ROOT = Path(__file__).resolve().parents[1]
RESULTS_DIR = ROOT / "benchmarks" / "results"
#: What produces the figures: a change here (not yet committed) marks the commit of a result as dirty.
CODE_PATHS = ("src", "benchmarks/*.py", "scenarios", "pyproject.toml")


def commit_description() -> str:
    """The short hash of ``HEAD``, marked when the code that produces the figures differs from it.

    As :func:`radarfly.runtime.provenance.commit_description`, but only :data:`CODE_PATHS` count: the
    result files, the rendered page and the rest of the docs do not change a figure.
    """
    head = provenance.commit_description(ROOT).removesuffix(provenance.DIRTY_MARKER)
    if head == "unknown":
        return head
    try:
        dirty = subprocess.run(
            ["git", "status", "--porcelain", "--untracked-files=no", "--", *CODE_PATHS],
            capture_output=True,
            text=True,
            timeout=5,
            cwd=ROOT,
            check=False,
        ).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return head
    return head + (provenance.DIRTY_MARKER if dirty else "")


def time_call(fn: Callable[[], object], repeats: int = 7, number: int = 1) -> np.ndarray:
    """Wall-clock seconds per call of ``fn`` for each of ``repeats`` rounds of ``number`` calls."""
    out = np.empty(repeats)
    for i in range(repeats):
        t0 = time.perf_counter()
        for _ in range(number):
            fn()
        out[i] = (time.perf_counter() - t0) / number
    return out


def table(columns: list[str], rows: list[list[object]], title: str | None = None) -> dict[str, object]:
    """One table of a results section: column headers and rows of plain values (numbers or strings)."""
    return {"title": title, "columns": list(columns), "rows": [list(r) for r in rows]}


def section(
    id: str,
    title: str,
    what: str,
    tables: list[dict[str, object]] | None = None,
    figures: dict[str, object] | None = None,
    images: list[str] | None = None,
) -> dict[str, object]:
    """One section of a results file.

    ``what`` is at most a short paragraph: what is measured and against what. ``figures`` holds the named
    headline numbers (a target's figure, a ratio) that the closing notes and targets quote. ``images``:
    paths relative to ``docs/`` of plots the script drew (shown below the figures).
    """
    out: dict[str, object] = {"id": id, "title": title, "what": what}
    out.update(tables=tables or [], figures=figures or {})
    if images:
        out["images"] = list(images)
    return out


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
        "commit": commit_description(),
        "date": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()),
        "sections": sections,
    }
    path = RESULTS_DIR / f"{name}.json"
    path.write_text(json.dumps(payload, indent=1, default=float) + "\n")
    print(f"wrote {path}")
    return path
