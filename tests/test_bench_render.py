"""docs/BENCHMARKS.md is the rendering of benchmarks/results/*.json, and the renderer shows every figure."""

from __future__ import annotations

import importlib.util
import json
import sys
from pathlib import Path
from types import ModuleType
from typing import Any

ROOT = Path(__file__).resolve().parents[1]


def _module(name: str) -> ModuleType:
    spec = importlib.util.spec_from_file_location(f"bench_{name}", ROOT / "benchmarks" / f"{name}.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.path.insert(0, str(ROOT / "benchmarks"))
    try:
        spec.loader.exec_module(module)
    finally:
        sys.path.remove(str(ROOT / "benchmarks"))
    return module


render = _module("render")

#: A result file made by hand: two sections, one with a titled table and figures, one with an image.
HAND_MADE: dict[str, Any] = {
    "benchmark": "toy",
    "command": "python benchmarks/toy.py --quick",
    "machine": "Toy CPU, 2 cores, 4 GiB RAM; Python 3.11.7, numpy 2.4.6",
    "commit": "abc1234",
    "date": "2026-01-02 03:04 UTC",
    "sections": [
        {
            "id": "toy",
            "title": "Toy queries",
            "what": "Queries per second of the toy against its baseline.",
            "tables": [
                {
                    "title": "Rates",
                    "columns": ["query", "points / s", "ratio", "ok"],
                    "rows": [["`a|b`", 1234567.8, 0.123456, True], ["c", 12, None, False]],
                }
            ],
            "figures": {"speed-up": 16.6666, "agree, %": 100.0, "range": [1.5, 2.25]},
        },
        {
            "id": "toy-2",
            "title": "Second part, with: punctuation",
            "what": "Only an image.",
            "tables": [],
            "figures": {},
            "images": ["img/toy.png"],
        },
    ],
}

EXPECTED_BODY = """## Contents

- [Toy queries](#toy-queries)
- [Second part, with: punctuation](#second-part-with-punctuation)

## Toy queries

Queries per second of the toy against its baseline.

**Rates**

| query | points / s | ratio | ok |
|---|---|---|---|
| `a\\|b` | 1,234,568 | 0.1235 | yes |
| c | 12 | - | no |

- speed-up: **16.67**
- agree, %: **100**
- range: **1.5, 2.25**

_Command: `python benchmarks/toy.py --quick`; machine: Toy CPU, 2 cores, 4 GiB RAM; \
Python 3.11.7, numpy 2.4.6; commit abc1234; 2026-01-02 03:04 UTC._

## Second part, with: punctuation

Only an image.

![Second part, with: punctuation](img/toy.png)

_Command: `python benchmarks/toy.py --quick`; machine: Toy CPU, 2 cores, 4 GiB RAM; \
Python 3.11.7, numpy 2.4.6; commit abc1234; 2026-01-02 03:04 UTC._
"""


def test_the_renderer_shows_a_hand_made_result_file_exactly() -> None:
    assert render.render([HAND_MADE]) == render.HEADER + "\n" + EXPECTED_BODY


def test_the_renderer_reads_every_json_file_in_name_order(tmp_path: Path) -> None:
    second = {**HAND_MADE, "benchmark": "b", "sections": [{**HAND_MADE["sections"][1], "title": "From b"}]}
    (tmp_path / "b.json").write_text(json.dumps(second))
    (tmp_path / "a.json").write_text(json.dumps(HAND_MADE))
    (tmp_path / "notes.txt").write_text("not a result")
    page = render.render(render.load_results(tmp_path))
    assert page.index("## Toy queries") < page.index("## Second part") < page.index("## From b")
    out = tmp_path / "B.md"
    assert render.main(["--results", str(tmp_path), "--out", str(out)]) == 0
    assert out.read_text() == page
    assert render.main(["--results", str(tmp_path), "--out", str(out), "--check"]) == 0
    out.write_text(page.replace("16.67", "17.00"))  # a figure edited by hand
    assert render.main(["--results", str(tmp_path), "--out", str(out), "--check"]) == 1


def test_a_row_of_the_wrong_width_is_refused() -> None:
    bad = {**HAND_MADE["sections"][0]["tables"][0], "rows": [[1, 2]]}
    try:
        render.render_table(bad)
    except ValueError as exc:
        assert "2 cells for 4 columns" in str(exc)
    else:
        raise AssertionError("a short row was rendered")


def test_the_committed_page_is_the_rendering_of_the_committed_results() -> None:
    results = render.load_results(ROOT / "benchmarks" / "results")
    names = {r["benchmark"] for r in results}
    assert {"world", "detection", "planner", "control_step"} <= names
    for r in results:  # every file carries its provenance
        assert r["command"].startswith("python benchmarks/") and r["machine"] and r["commit"] and r["date"]
    assert (ROOT / "docs" / "BENCHMARKS.md").read_text() == render.render(results), (
        "docs/BENCHMARKS.md differs from the rendering of benchmarks/results/*.json: "
        "run `python benchmarks/render.py` (never edit a figure by hand)"
    )


def test_the_contents_links_are_the_anchors_mkdocs_makes() -> None:
    from markdown.extensions.toc import slugify  # the slug mkdocs gives a heading (its toc extension)

    titles = [s["title"] for r in render.load_results(ROOT / "benchmarks" / "results") for s in r["sections"]]
    titles += ["radarfly tune --budget 48: one by one vs in lockstep", "A, b -- c (x 2)"]
    for title in titles:
        assert render.anchor(title) == slugify(title, "-"), title
