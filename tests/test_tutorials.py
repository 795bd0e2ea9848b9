"""The tutorials of docs/tutorials/ run as written and print what their pages show.

Each page is a markdown file. Its fenced blocks run in order, in one namespace, in a fresh temporary
directory that holds a link to the checkout's ``scenarios/`` (so the pages name ``scenarios/ridge.toml`` as a
reader in the checkout would):

* a ```` ```python ```` block is executed; what it prints is compared with the ```` ```text ```` block
  that follows it (a python block with no text block after it must print nothing);
* a block with a file name, e.g. ```` ```toml title="first.toml" ````, is written to that file (relative
  to the temporary directory) when the steps reach it;
* a ```` ```console ```` block holds ``$ radarfly ...`` lines, each run through the command line's entry
  point in this process, followed by the lines it prints (stdout, then stderr) and, when it exits non-zero,
  nothing else: the exit code must be 0.

Comparison, line by line: the text between numbers must be equal (runs of spaces count as one), and each
number must agree with the page's within the page's relative tolerance (default :data:`REL_TOL`, set by a
comment ``<!-- tutorial: rel_tol=0.05 -->`` on the page) or half a unit of its last printed digit, whichever
is larger. A line ``...`` on the page stands for any number of printed lines.

``python -m tests.test_tutorials --update docs/tutorials/PAGE.md`` rewrites a page's text blocks, and
its console blocks that show no output yet, with what its code prints now (to write a new page; review
the diff before committing it).
"""

from __future__ import annotations

import contextlib
import importlib
import io
import os
import re
import shlex
import sys
import tomllib
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pytest

ROOT = Path(__file__).resolve().parents[1]
PAGES = sorted((ROOT / "docs" / "tutorials").glob("*.md"))
#: Default relative tolerance of a printed number.
REL_TOL = 0.01

_FENCE = re.compile(r"^```(\w*)([^\n]*)\n(.*?)^```[ \t]*$", re.S | re.M)
_TITLE = re.compile(r'title="([^"]+)"')
_NUMBER = re.compile(r"[-+]?(?:\d[\d,]*\.?\d*|\.\d+)(?:[eE][-+]?\d+)?")
_TOL = re.compile(r"<!--\s*tutorial:\s*rel_tol\s*=\s*([0-9.eE+-]+)\s*-->")


@dataclass
class Block:
    """One fenced block of a page: its language, its text and where its text starts in the page."""

    lang: str
    text: str
    start: int
    end: int
    title: str | None = None


def blocks(page: str) -> list[Block]:
    """The page's fenced blocks, in order."""
    out = []
    for m in _FENCE.finditer(page):
        title = _TITLE.search(m.group(2))
        out.append(Block(m.group(1), m.group(3), m.start(3), m.end(3), title.group(1) if title else None))
    return out


def steps(page: str) -> list[tuple[Block, Block | None]]:
    """(code block, its expected-output block or None) pairs: python, console and file blocks."""
    out: list[tuple[Block, Block | None]] = []
    bs = blocks(page)
    for i, b in enumerate(bs):
        if b.lang == "python":
            nxt = bs[i + 1] if i + 1 < len(bs) and bs[i + 1].lang == "text" else None
            out.append((b, nxt))
        elif b.lang == "console" or (b.title is not None and b.lang != "text"):
            out.append((b, None))
    return out


def _number(token: str) -> float:
    return float(token.replace(",", ""))


def _unit(token: str) -> float:
    """Half a unit of the last printed digit of ``token``."""
    mantissa = re.split(r"[eE]", token)[0]
    decimals = len(mantissa.split(".", 1)[1]) if "." in mantissa else 0
    exponent = int(re.split(r"[eE]", token)[1]) if re.search(r"[eE]", token) else 0
    return 0.5 * 10.0 ** (exponent - decimals)


def line_matches(expected: str, actual: str, rel_tol: float) -> bool:
    """Whether a printed line agrees with the page's line (see the module docstring)."""
    e_nums, a_nums = _NUMBER.findall(expected), _NUMBER.findall(actual)
    e_text = " ".join(_NUMBER.sub("#", expected).split())
    a_text = " ".join(_NUMBER.sub("#", actual).split())
    if e_text != a_text or len(e_nums) != len(a_nums):
        return False
    for e, a in zip(e_nums, a_nums, strict=True):
        want, got = _number(e), _number(a)
        if abs(got - want) > max(rel_tol * abs(want), _unit(e)):
            return False
    return True


def output_matches(expected: list[str], actual: list[str], rel_tol: float) -> bool:
    """Whether the printed lines agree with the page's, ``...`` matching any run of lines."""
    if not expected:
        return not actual
    if expected[0].strip() == "...":
        return any(output_matches(expected[1:], actual[k:], rel_tol) for k in range(len(actual) + 1))
    return (
        bool(actual)
        and line_matches(expected[0], actual[0], rel_tol)
        and (output_matches(expected[1:], actual[1:], rel_tol))
    )


def run_cli(command: str) -> tuple[int, str]:
    """Run one ``radarfly ...`` line through the command line's entry point; its exit code and output."""
    main = cli_entry_point()
    argv = shlex.split(command)
    assert argv and argv[0] == "radarfly", f"a console block may only run radarfly: {command!r}"
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            code = main(argv[1:])
        except SystemExit as exc:  # argparse's own errors
            code = int(exc.code or 0)
    return code, out.getvalue() + err.getvalue()


def cli_entry_point() -> Callable[[list[str]], int]:
    """The ``radarfly`` console script's function, as ``pyproject.toml`` declares it."""
    scripts = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["scripts"]
    module, _, name = scripts["radarfly"].partition(":")
    return getattr(importlib.import_module(module), name)  # type: ignore[no-any-return]


def console_steps(text: str) -> list[tuple[str, list[str]]]:
    """The ``$ command`` lines of a console block, each with the lines shown below it."""
    out: list[tuple[str, list[str]]] = []
    for line in text.splitlines():
        if line.startswith("$ "):
            out.append((line[2:].strip(), []))
        elif out:
            out[-1][1].append(line)
        elif line.strip():
            raise AssertionError(f"console block does not start with a '$ ' line: {line!r}")
    return out


@dataclass
class Ran:
    """One step run: its code block, its output block (python), what ran, the page's lines, the printed."""

    code: Block
    shown: Block | None
    ran: str
    expected: list[str]
    printed: list[str]


def run_page(path: Path, workdir: Path) -> list[Ran]:
    """Run every block of the page in ``workdir``, in order."""
    page = path.read_text()
    (workdir / "scenarios").symlink_to(ROOT / "scenarios")
    namespace: dict[str, object] = {"__name__": f"tutorial_{path.stem.replace('-', '_')}"}
    results: list[Ran] = []
    cwd = os.getcwd()
    os.chdir(workdir)
    try:
        for code, shown in steps(page):
            if code.lang == "python":
                out = io.StringIO()
                with contextlib.redirect_stdout(out):
                    exec(compile(code.text, f"{path.name}, python block at {code.start}", "exec"), namespace)
                expected = shown.text.splitlines() if shown is not None else []
                results.append(Ran(code, shown, code.text, expected, out.getvalue().splitlines()))
            elif code.lang != "console":
                assert code.title is not None and not Path(code.title).is_absolute(), code.title
                (workdir / code.title).parent.mkdir(parents=True, exist_ok=True)
                (workdir / code.title).write_text(code.text)
            else:
                for command, expected in console_steps(code.text):
                    status, printed = run_cli(command)
                    assert status == 0, f"{path.name}: `{command}` exited {status}:\n{printed}"
                    results.append(Ran(code, None, command, expected, printed.splitlines()))
    finally:
        os.chdir(cwd)
    return results


def page_tolerance(page: str) -> float:
    m = _TOL.search(page)
    return float(m.group(1)) if m else REL_TOL


@pytest.fixture
def registries() -> Iterator[None]:
    """The controller and planner registries as they were: a page's registrations do not outlive it."""
    import radarfly as rf
    from radarfly.control import registry as controllers
    from radarfly.planning import registry as planners

    rf.make_controller("pid", rf.VehicleParams())  # the built-ins are registered on first use: now
    planners.available_planner_backends()
    live: list[dict[str, Any]] = [controllers.REGISTRY, planners._REGISTRY]  # noqa: SLF001
    saved = [dict(r) for r in live]
    yield
    for registry, kept in zip(live, saved, strict=True):
        registry.clear()
        registry.update(kept)


@pytest.mark.parametrize("path", PAGES, ids=[p.stem for p in PAGES])
def test_tutorial_prints_what_its_page_shows(path: Path, tmp_path: Path, registries: None) -> None:
    rel_tol = page_tolerance(path.read_text())
    for r in run_page(path, tmp_path):
        assert output_matches(r.expected, r.printed, rel_tol), (
            f"{path.name}: the output of\n{r.ran}\ndiffers from the page (relative tolerance {rel_tol:g}).\n"
            "page:\n" + "\n".join(r.expected) + "\nprinted:\n" + "\n".join(r.printed)
        )


def test_there_are_the_six_tutorials() -> None:
    names = {p.stem for p in PAGES}
    assert len(PAGES) >= 6, names
    for page in PAGES:
        text = page.read_text()
        assert steps(text), f"{page.name} has no code the tests run"
        assert "import radarfly as rf" in text or "$ radarfly" in text, page.name


# ---- the matcher itself, against hand-made cases ------------------------------------------------------


def test_numbers_agree_within_the_tolerance_or_half_a_printed_unit() -> None:
    assert line_matches("length 1463.4 m, 78 waypoints", "length 1470.0 m, 78 waypoints", 0.01)
    assert not line_matches("length 1463.4 m, 78 waypoints", "length 1490.0 m, 78 waypoints", 0.01)
    assert not line_matches("length 1463.4 m, 78 waypoints", "length 1463.4 m, 79 waypoints", 0.001)
    assert line_matches("detected steps: 0", "detected steps: 0", 0.01)
    assert not line_matches("detected steps: 0", "detected steps: 1", 0.01)
    assert line_matches("rmse 0.0008 m", "rmse 0.00084 m", 0.0)  # half a unit of 0.0008
    assert not line_matches("rmse 0.0008 m", "rmse 0.00086 m", 0.0)
    assert line_matches("p 1.5e-03", "p 1.52e-03", 0.02)
    assert line_matches("1,234 points", "1,236 points", 0.01)
    assert not line_matches("reached goal: True", "reached goal: False", 0.5)
    assert line_matches("a   b", "a b", 0.0)


def test_an_ellipsis_line_matches_any_run_of_lines() -> None:
    assert output_matches(["first", "...", "last 2.0"], ["first", "x", "y", "last 2.0"], 0.0)
    assert output_matches(["first", "...", "last 2.0"], ["first", "last 2.0"], 0.0)
    assert not output_matches(["first", "...", "last 2.0"], ["first", "x"], 0.0)
    assert not output_matches(["only"], ["only", "extra"], 0.0)


def _update(path: Path) -> None:
    """Rewrite the output blocks of ``path`` with what its code prints now."""
    import tempfile

    page = path.read_text()
    with tempfile.TemporaryDirectory() as tmp:
        results = run_page(path, Path(tmp))
    replace: dict[int, tuple[int, str]] = {}  # start -> (end, new text)
    for r in results:
        if r.shown is not None:
            replace[r.shown.start] = (r.shown.end, "\n".join(r.printed) + "\n")
        elif r.code.lang == "console":
            if any(line.strip() for line in console_steps(r.code.text)[0][1]):
                continue  # a console block with its output written (often cut with '...'): kept as it is
            end, text = replace.get(r.code.start, (r.code.end, ""))
            replace[r.code.start] = (end, text + "\n".join([f"$ {r.ran}", *r.printed]) + "\n")
        elif r.printed:
            print(f"a python block printed but has no text block after it:\n{r.ran}")
    pieces, last = [], 0
    for start in sorted(replace):
        end, text = replace[start]
        pieces += [page[last:start], text]
        last = end
    pieces.append(page[last:])
    path.write_text("".join(pieces))
    print(f"updated {path}")


if __name__ == "__main__":
    if len(sys.argv) == 3 and sys.argv[1] == "--update":
        _update(Path(sys.argv[2]).resolve())
    else:
        raise SystemExit("usage: python -m tests.test_tutorials --update docs/tutorials/PAGE.md")
