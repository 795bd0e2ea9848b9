"""`radarfly paper --quick`: the experiment's pipeline end to end (short flights, the real layouts)."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from radarfly.commands.cli import main
from radarfly.experiments import CONTROLLERS, LAYOUTS, QUICK_DURATION_S, QUICK_SENSITIVITY

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def quick(tmp_path_factory: pytest.TempPathFactory) -> tuple[int, Path]:
    out = tmp_path_factory.mktemp("paper") / "results.md"
    code = main(["paper", "--quick", "--out", str(out), "--scenarios", str(ROOT / "scenarios")])
    return code, out


def test_quick_run_writes_the_document_with_every_layout_and_claim(quick: tuple[int, Path]) -> None:
    code, md = quick
    assert code == 0
    text = md.read_text()
    assert "**Quick run**" in text and f"first {QUICK_DURATION_S:g} s" in text
    assert "## Findings" in text and "## The paper's claims, checked" in text
    for claim in (
        "strict radar-evasion compliance",
        "accurate tracking",
        "clear advantages over PID and LQR",
        "robust, disturbance-rejected tracking",
        "real-time",
    ):
        assert claim in text, claim
    verdicts = re.findall(r"\| \*\*([^*]+)\*\* \|", text)
    assert len(verdicts) >= 5, verdicts
    assert all(v.startswith(("holds", "does not hold", "weak", "partly")) for v in verdicts), verdicts
    for lay in LAYOUTS:
        assert f"### {lay.name}" in text
        section = text.split(f"### {lay.name}")[1].split("### ")[0]
        rows = [
            line
            for line in section.splitlines()
            if line.startswith("| ") and (" | on |" in line or " | off |" in line)
        ]
        assert len(rows) == 2 * len(CONTROLLERS), (lay.name, rows)
    for name in QUICK_SENSITIVITY:
        assert f"| {name} |" in text


def test_every_figure_the_document_shows_exists(quick: tuple[int, Path]) -> None:
    _, md = quick
    links = re.findall(r"!\[[^\]]*\]\(([^)]+)\)", md.read_text())
    assert len(links) >= 4 * len(LAYOUTS) + 2
    for link in links:
        path = md.parent / link
        assert path.is_file(), link
        assert path.stat().st_size > 15_000, (link, path.stat().st_size)


def test_no_flight_through_the_filter_is_detected(quick: tuple[int, Path]) -> None:
    _, md = quick
    text = md.read_text()
    claim = next(line for line in text.splitlines() if line.startswith("| strict radar-evasion compliance"))
    assert "**holds**" in claim and ": 0 detected steps" in claim
