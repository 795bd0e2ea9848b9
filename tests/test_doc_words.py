"""The documentation's size and its freedom from history: scripts/doc_words.py, and the limits it checks."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
_spec = importlib.util.spec_from_file_location("doc_words", ROOT / "scripts" / "doc_words.py")
assert _spec is not None and _spec.loader is not None
doc_words = importlib.util.module_from_spec(_spec)
sys.modules["doc_words"] = doc_words  # its dataclass looks its module up while the class is made
_spec.loader.exec_module(doc_words)


@pytest.mark.parametrize(
    ("line", "kind"),
    [
        ("(decision, session 5). Until then", "session N"),
        ("the sessions 4-5 build", "session N"),
        ("once issue 16 is wired in", "issue N"),
        ("see #42 for the thread", "#N"),
        ("from the clean commit 66a25b2 (10.3 min)", "commit hash"),
        ("before 62c8664 and the rest", "commit hash"),
        ("measured at load 7-12 while", "load N"),
        ("a load average of 11-13 on 2 cores", "load N"),
        ("the first round's, bit for bit", "first round"),
        ("exactly as before", "as before"),
        ("a before/after table", "before/after"),
    ],
)
def test_each_history_marker_is_found(line: str, kind: str) -> None:
    assert [k for k, _ in doc_words.line_markers(line)] == [kind]


@pytest.mark.parametrize(
    "line",
    [
        "Pd 1e-12 at 3.2e-5, 1234567 points, 0.1234567 s",  # numbers: no hex letter, or no word boundary
        "a deadbeef facade",  # all-letter words are not hashes
        "colour #1f77b4 and the 3rd issue of the journal",  # a colour; 'issue' without a number
        "the session's budget; a loaded machine; load_scenario(path)",
        "the first rounding step; as beforehand; before and after",
    ],
)
def test_ordinary_text_is_not_a_marker(line: str) -> None:
    assert doc_words.line_markers(line) == []


def test_a_provenance_stamp_counts_only_in_hand_written_pages() -> None:
    stamp = "_Machine: AMD EPYC, 2 cores; commit 3d9f485 + uncommitted changes_"
    assert doc_words.line_markers(stamp, generated=True) == []
    assert doc_words.line_markers(stamp, generated=False) == [("commit hash", "3d9f485")]
    # a hash elsewhere in a generated line still counts
    assert doc_words.line_markers("fixed in 3d9f485", generated=True) == [("commit hash", "3d9f485")]
    # a plan hash in a generated table is a code span; in a hand-written page it still counts
    assert doc_words.line_markers("| ridge | `d80d59c15ac4` |", generated=True) == []
    assert doc_words.line_markers("| ridge | `d80d59c15ac4` |") == [("commit hash", "d80d59c15ac4")]


def test_words_are_whitespace_tokens_and_generated_pages_are_left_out() -> None:
    assert doc_words.words("# Title\n\nTwo  words\tand `code x = 1`\n") == 9
    counted = {p.relative_to(ROOT).as_posix() for p in doc_words.hand_written()}
    assert "README.md" in counted and "docs/decisions/index.md" in counted
    assert not {"docs/BENCHMARKS.md", "docs/results.md", "docs/scenario.md"} & counted
    assert not any(p.startswith("docs/reference/") for p in counted)


def test_the_tutorials_code_and_output_blocks_are_not_counted() -> None:
    page = ROOT / "docs" / "tutorials" / "01-first-mission.md"
    text = page.read_text(encoding="utf-8")
    fenced = sum(doc_words.words(m.group(0)) for m in doc_words._FENCED.finditer(text))  # noqa: SLF001
    assert fenced > 100
    key = page.relative_to(ROOT).as_posix()
    assert doc_words.word_count([page])[key] == doc_words.words(text) - fenced


def test_the_documentation_is_within_its_word_budget() -> None:
    total = sum(doc_words.word_count(doc_words.hand_written()).values())
    assert total <= doc_words.MAX_WORDS


#: Generated pages whose checked-in copy predates the clean text of their generator: the results page until
#: ``radarfly paper`` regenerates it from a clean commit. The second test below fails as soon as one of them
#: is clean, so the entry must then be removed: the allowance cannot outlive its reason.
AWAITING_REGENERATION: tuple[str, ...] = ()


def test_no_history_marker_is_left_in_docs() -> None:
    found = doc_words.markers()
    left = [f"{m.path}:{m.line}: {m.text!r}" for m in found if m.path not in AWAITING_REGENERATION]
    assert left == []


def test_pages_awaiting_regeneration_still_need_it() -> None:
    marked = {m.path for m in doc_words.markers()}
    assert [p for p in AWAITING_REGENERATION if p not in marked] == []
