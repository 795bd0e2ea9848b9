"""Malformed scenario files: each is rejected naming its field; the CLI exits 2 with one line."""

from __future__ import annotations

from pathlib import Path

import pytest

import radarfly as rf
from radarfly.cli import main

HOSTILE = Path(__file__).parent / "hostile"
FILES = sorted(HOSTILE.glob("*.toml"))


def expected_field(path: Path) -> str:
    first = path.read_bytes().split(b"\n", 1)[0].decode()
    assert first.startswith("# expect: "), path
    return first.removeprefix("# expect: ").strip()


def test_corpus_is_large() -> None:
    assert len(FILES) >= 30


@pytest.mark.parametrize("path", FILES, ids=[p.stem for p in FILES])
def test_rejected_with_field_named(path: Path) -> None:
    with pytest.raises(rf.ScenarioError) as info:
        rf.load_scenario(path)
    assert info.value.field == expected_field(path), str(info.value)
    assert info.value.message  # says what was expected


@pytest.mark.parametrize("path", FILES, ids=[p.stem for p in FILES])
def test_cli_exit_2_one_line(path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    code = main(["check", str(path), "--out", str(path.parent / "_unused")])
    err = capsys.readouterr().err
    assert code == 2
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert len(lines) == 1 and expected_field(path) in lines[0], err
    assert not (path.parent / "_unused").exists()
