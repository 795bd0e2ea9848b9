"""Count the hand-written words of the documentation and the history markers left in it.

Words: every whitespace-separated token (code blocks included, as ``wc -w`` counts) of ``README.md`` and
the Markdown files under ``docs/``, except the generated pages (``GENERATED``: the benchmark, results and
scenario references, and the API reference stubs under ``docs/reference/``) and the fenced blocks of the
tutorials (``EXECUTED``: code and output that ``tests/test_tutorials.py`` runs and checks, not prose).

History markers: the patterns of ``MARKERS`` (session or issue numbers, ``#N`` references, commit hashes,
load figures, "first round", "as before", "before/after") in every Markdown file under ``docs/``, the
generated pages included, except the decision records (``docs/decisions/``), which may tell history. The
changelog lives outside ``docs/`` (``CHANGELOG.md``, included into the site by a one-line stub). A
generated page's provenance stamp, "commit <hash>" (which commit produced the figures), is not history and
is not counted; in a hand-written page a hash counts wherever it stands.

Run ``python scripts/doc_words.py`` (``--markers`` lists each marker found); ``tests/test_doc_words.py``
asserts the limits ``MAX_WORDS`` and 0 markers.
"""

from __future__ import annotations

import argparse
import re
import sys
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"
MAX_WORDS = 30_000

#: Pages written by a program, relative to docs/ (a directory ends with "/").
GENERATED = ("BENCHMARKS.md", "results.md", "scenario.md", "reference/")

#: Pages whose fenced blocks the tests execute (code under test, not counted as words), relative to docs/.
EXECUTED = ("tutorials/",)
_FENCED = re.compile(r"^```.*?^```[ \t]*$", re.S | re.M)

#: Pages exempt from the marker count, relative to docs/.
HISTORY_ALLOWED = ("decisions/", "changelog.md")

MARKERS = {
    "session N": re.compile(r"\bsessions? \d", re.I),
    "issue N": re.compile(r"\bissues? \d", re.I),
    "#N": re.compile(r"(?<![\w&])#\d+\b"),
    # a commit hash: 7-40 hex digits with at least one letter and one digit
    "commit hash": re.compile(r"\b(?=[0-9a-f]*[a-f])(?=[0-9a-f]*\d)[0-9a-f]{7,40}\b"),
    "load N": re.compile(r"\bload (?:average )?(?:of )?~?\d", re.I),
    "first round": re.compile(r"\bfirst round\b", re.I),
    "as before": re.compile(r"\bas before\b", re.I),
    "before/after": re.compile(r"\bbefore ?/ ?after\b", re.I),
}


#: What stands right before a provenance hash in a generated page.
_STAMP = re.compile(r"\bcommit[: `]*$", re.I)


@dataclass(frozen=True)
class Marker:
    """One history marker: where, which pattern, the text matched."""

    path: str
    line: int
    kind: str
    text: str


def _rel(path: Path) -> str:
    return path.relative_to(DOCS).as_posix()


def _matches(rel: str, prefixes: tuple[str, ...]) -> bool:
    return any(rel == p or (p.endswith("/") and rel.startswith(p)) for p in prefixes)


def doc_pages() -> list[Path]:
    """Every Markdown page under docs/, sorted."""
    return sorted(DOCS.rglob("*.md"))


def hand_written() -> list[Path]:
    """README.md and the pages under docs/ that no program writes."""
    return [ROOT / "README.md"] + [p for p in doc_pages() if not _matches(_rel(p), GENERATED)]


def words(text: str) -> int:
    """The words of a text: its whitespace-separated tokens, as ``wc -w`` counts them."""
    return len(text.split())


def word_count(paths: list[Path]) -> dict[str, int]:
    """Words per file, keyed by the path relative to the repository."""
    out = {}
    for p in paths:
        text = p.read_text(encoding="utf-8")
        if p.is_relative_to(DOCS) and _matches(_rel(p), EXECUTED):
            text = _FENCED.sub("", text)
        out[p.relative_to(ROOT).as_posix()] = words(text)
    return out


def line_markers(line: str, generated: bool = False) -> list[tuple[str, str]]:
    """The history markers of one line, as (kind, text); ``generated``: the line is from a generated page."""
    found = []
    for kind, pattern in MARKERS.items():
        for m in pattern.finditer(line):
            if generated and kind == "commit hash" and _STAMP.search(line[: m.start()]):
                continue  # a generated page's provenance stamp
            if generated and kind == "commit hash" and line[m.start() - 1 : m.end() + 1] == f"`{m.group(0)}`":
                continue  # a generated page's plan hash (docs/results.md's layouts table), not a commit
            found.append((kind, m.group(0)))
    return found


def markers() -> list[Marker]:
    """Every history marker in docs/ outside the pages allowed to tell history."""
    found = []
    for page in doc_pages():
        rel = _rel(page)
        if _matches(rel, HISTORY_ALLOWED):
            continue
        generated = _matches(rel, GENERATED)
        for n, line in enumerate(page.read_text(encoding="utf-8").splitlines(), start=1):
            found += [Marker(f"docs/{rel}", n, kind, text) for kind, text in line_markers(line, generated)]
    return found


def main(argv: list[str] | None = None) -> int:
    """Print the word count per file, the total, and the markers; exit 1 past a limit."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--markers", action="store_true", help="list each marker found")
    parser.add_argument("--quiet", action="store_true", help="totals only")
    args = parser.parse_args(argv)
    counts = word_count(hand_written())
    if not args.quiet:
        for path, n in sorted(counts.items(), key=lambda kv: -kv[1]):
            print(f"{n:7d}  {path}")
    total = sum(counts.values())
    found = markers()
    if args.markers:
        for m in found:
            print(f"{m.path}:{m.line}: {m.kind}: {m.text!r}")
    print(f"hand-written words: {total} (limit {MAX_WORDS})")
    print(f"history markers in docs/ outside the decisions and the changelog: {len(found)}")
    return 0 if total <= MAX_WORDS and not found else 1


if __name__ == "__main__":
    sys.exit(main())
