"""Measure the code-hygiene targets of the source tree and print them as a table.

Usage: ``python scripts/house_metrics.py [ROOT] [--no-pylint] [--list KIND]``, where ROOT is a checkout
(default: the one this script lives in) and KIND one of ``scn``, ``any``, ``anyin``, ``getattr``,
``markers``, ``likeness``, ``dup`` to list every occurrence of that figure.

The figures, all over ``src/radarfly``:

* ``scn: Any`` -- parameters named ``scn`` annotated with ``Any``;
* other ``Any`` annotations -- every other parameter, return or variable annotation whose type is ``Any``
  itself (``Any``, ``Any | None``, ``typing.Any``): a value of unknown type. ``Any`` inside a container
  (``dict[str, Any]``, a TOML table or a metrics record) is counted apart, as "Any inside a container",
  without a target;
* ``getattr(`` -- calls of the builtin ``getattr``;
* history markers -- session or issue numbers, commit hashes, load averages, "first round", "as before",
  and citations of a design file that is not in the repository, found by regex in comments and strings;
* likeness comments -- comments that only justify a likeness between two places ("alike in shape");
* pylint duplicate-code pairs -- the R0801 messages of ``pylint --disable=all --enable=R0801
  --min-similarity-lines=6`` (pylint's defaults ignore comments, docstrings, imports and signatures).

:func:`measure` returns the figures as a dict; ``tests/test_house.py`` asserts the targets on it.
"""

from __future__ import annotations

import argparse
import ast
import io
import re
import subprocess
import sys
import tokenize
from dataclasses import dataclass, field
from pathlib import Path

#: The targets: figure name -> the largest value that meets it.
TARGETS: dict[str, int] = {
    "scn: Any": 0,
    "other Any annotations": 80,
    "getattr( calls": 25,
    "history markers": 0,
    "likeness comments": 0,
    "pylint R0801 pairs": 10,
}

#: History markers: phrases that tell how the code got here instead of what it does.
MARKER_PATTERNS: tuple[tuple[str, re.Pattern[str]], ...] = (
    ("session number", re.compile(r"\bsessions?\s+\d+", re.I)),
    ("issue number", re.compile(r"\bissues?[\s-]+#?\d+", re.I)),
    ("load average", re.compile(r"\bload(\s+average)?\s+(of\s+)?\d|\bload\s+average", re.I)),
    ("first/second round", re.compile(r"\b(first|second|third)[\s-]+round", re.I)),
    ("as before", re.compile(r"\bas\s+before\b", re.I)),
    ("design file", re.compile(r"\bDESIGN\.md\b|\bdesign\s+notes?\b", re.I)),
    ("until then", re.compile(r"\buntil\s+then\b|\bonce\s+issue\b|\bwill\s+be\s+wired\b", re.I)),
    ("today's", re.compile(r"\btoday'?s\b|\bthe\s+earlier\s+rule\b|\bwas\s+dropped\b", re.I)),
)

#: Comments that only justify a likeness between two places (a real copy is merged instead).
LIKENESS_RE = re.compile(
    r"alike in shape|one implementation, two users|kept in sync|share their shape on purpose"
    r"|as in the cascade",
    re.I,
)

#: A commit hash: 7 to 40 hex digits with at least one digit and one letter.
HASH_RE = re.compile(r"\b(?=[0-9a-f]*[0-9])(?=[0-9a-f]*[a-f])[0-9a-f]{7,40}\b")
_HEX_LITERAL = re.compile(r"""^[rbuf]*(['"])#?[0-9a-fA-F]+\1$""")


@dataclass
class Occurrence:
    """One counted occurrence: where it is and the text that matched."""

    path: str
    line: int
    text: str


@dataclass
class Figures:
    """The measured figures and the occurrences behind each."""

    scn_any: list[Occurrence] = field(default_factory=list)
    other_any: list[Occurrence] = field(default_factory=list)
    contained_any: list[Occurrence] = field(default_factory=list)
    getattr_calls: list[Occurrence] = field(default_factory=list)
    markers: list[Occurrence] = field(default_factory=list)
    likeness: list[Occurrence] = field(default_factory=list)
    dup_pairs: list[Occurrence] = field(default_factory=list)
    pylint_ran: bool = False

    def table(self) -> dict[str, int | None]:
        """The figures by target name (None: not measured)."""
        return {
            "scn: Any": len(self.scn_any),
            "other Any annotations": len(self.other_any),
            "Any inside a container": len(self.contained_any),
            "getattr( calls": len(self.getattr_calls),
            "history markers": len(self.markers),
            "likeness comments": len(self.likeness),
            "pylint R0801 pairs": len(self.dup_pairs) if self.pylint_ran else None,
        }


def _names_any(node: ast.expr | None) -> bool:
    """Whether an annotation expression names ``Any`` (also inside a string annotation)."""
    if node is None:
        return False
    for sub in ast.walk(node):
        if isinstance(sub, ast.Name) and sub.id == "Any":
            return True
        if isinstance(sub, ast.Attribute) and sub.attr == "Any":
            return True
        if isinstance(sub, ast.Constant) and isinstance(sub.value, str):
            try:
                inner = ast.parse(sub.value, mode="eval").body
            except SyntaxError:
                continue
            if _names_any(inner):
                return True
    return False


def _is_any(node: ast.expr) -> bool:
    """Whether an annotation is ``Any`` itself, optionally with ``| None`` or ``Optional[...]``."""
    if isinstance(node, ast.Constant) and isinstance(node.value, str):
        try:
            node = ast.parse(node.value, mode="eval").body
        except SyntaxError:
            return False
    if isinstance(node, ast.Name):
        return node.id == "Any"
    if isinstance(node, ast.Attribute):
        return node.attr == "Any"
    if isinstance(node, ast.BinOp) and isinstance(node.op, ast.BitOr):
        sides = (node.left, node.right)
        return any(_is_any(s) for s in sides) and all(
            _is_any(s) or (isinstance(s, ast.Constant) and s.value is None) for s in sides
        )
    if isinstance(node, ast.Subscript) and isinstance(node.value, ast.Name) and node.value.id == "Optional":
        return _is_any(node.slice)
    return False


def _count_annotation(figs: Figures, occ: Occurrence, ann: ast.expr | None, is_scn: bool = False) -> None:
    if ann is None or not _names_any(ann):
        return
    if not _is_any(ann):
        figs.contained_any.append(occ)
    elif is_scn:
        figs.scn_any.append(occ)
    else:
        figs.other_any.append(occ)


def _scan_ast(rel: str, tree: ast.AST, figs: Figures) -> None:
    for node in ast.walk(tree):
        if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef):
            a = node.args
            for arg in [*a.posonlyargs, *a.args, *a.kwonlyargs, a.vararg, a.kwarg]:
                if arg is None or arg.annotation is None:
                    continue
                occ = Occurrence(rel, arg.lineno, f"{node.name}({arg.arg}: {ast.unparse(arg.annotation)})")
                _count_annotation(figs, occ, arg.annotation, is_scn=arg.arg == "scn")
            if node.returns is not None:
                occ = Occurrence(rel, node.lineno, f"{node.name} -> {ast.unparse(node.returns)}")
                _count_annotation(figs, occ, node.returns)
        elif isinstance(node, ast.AnnAssign):
            occ = Occurrence(rel, node.lineno, f"{ast.unparse(node.target)}: {ast.unparse(node.annotation)}")
            _count_annotation(figs, occ, node.annotation)
        elif isinstance(node, ast.Call) and isinstance(node.func, ast.Name) and node.func.id == "getattr":
            figs.getattr_calls.append(Occurrence(rel, node.lineno, ast.unparse(node)[:100]))


def _scan_text(rel: str, source: str, figs: Figures) -> None:
    """History markers in the comments and string literals of one module."""
    for tok in tokenize.generate_tokens(io.StringIO(source).readline):
        if tok.type not in (tokenize.COMMENT, tokenize.STRING):
            continue
        text = tok.string
        for lineno_off, line in enumerate(text.splitlines()):
            lineno = tok.start[0] + lineno_off
            for kind, pat in MARKER_PATTERNS:
                for m in pat.finditer(line):
                    what = f"{kind}: {m.group(0)!r} in {line.strip()[:90]}"
                    figs.markers.append(Occurrence(rel, lineno, what))
            for m in LIKENESS_RE.finditer(line):
                figs.likeness.append(Occurrence(rel, lineno, f"{m.group(0)!r} in {line.strip()[:90]}"))
            if tok.type == tokenize.STRING and _HEX_LITERAL.match(text.strip()):
                continue  # a colour or other hex literal, not a commit
            for m in HASH_RE.finditer(line):
                what = f"commit hash: {m.group(0)!r} in {line.strip()[:90]}"
                figs.markers.append(Occurrence(rel, lineno, what))


def _pylint_pairs(root: Path, figs: Figures) -> None:
    cmd = [
        sys.executable,
        "-m",
        "pylint",
        "--disable=all",
        "--enable=R0801",
        "--min-similarity-lines=6",
        "--score=n",
        "src/radarfly",
    ]
    out = subprocess.run(cmd, cwd=root, capture_output=True, text=True, check=False).stdout
    if "No module named pylint" in out:
        return
    figs.pylint_ran = True
    for block in out.split("R0801: Similar lines in ")[1:]:
        places = re.findall(r"^==([\w.]+):\[(\d+):(\d+)\]", block, re.M)
        text = ", ".join(f"{mod}:{a}-{b}" for mod, a, b in places)
        figs.dup_pairs.append(Occurrence(places[0][0] if places else "?", 0, text))


def measure(root: Path, pylint: bool = True) -> Figures:
    """Measure every figure on the checkout at ``root``."""
    figs = Figures()
    src = root / "src" / "radarfly"
    for path in sorted(src.rglob("*.py")):
        rel = str(path.relative_to(root))
        source = path.read_text(encoding="utf-8")
        _scan_ast(rel, ast.parse(source, filename=rel), figs)
        _scan_text(rel, source, figs)
    if pylint:
        _pylint_pairs(root, figs)
    return figs


def main(argv: list[str] | None = None) -> int:
    """Print the table (and the occurrences asked for); exit 1 when a measured target is missed."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("root", nargs="?", type=Path, default=Path(__file__).resolve().parent.parent)
    ap.add_argument("--no-pylint", action="store_true", help="skip the duplicate-code check (about 15 s)")
    kinds = ["scn", "any", "anyin", "getattr", "markers", "likeness", "dup"]
    ap.add_argument("--list", choices=kinds, action="append", default=[], help="list the occurrences")
    args = ap.parse_args(argv)
    figs = measure(args.root, pylint=not args.no_pylint)
    lists = {
        "scn": figs.scn_any,
        "any": figs.other_any,
        "anyin": figs.contained_any,
        "getattr": figs.getattr_calls,
        "markers": figs.markers,
        "likeness": figs.likeness,
        "dup": figs.dup_pairs,
    }
    for kind in args.list:
        print(f"## {kind}")
        for o in lists[kind]:
            print(f"{o.path}:{o.line}: {o.text}")
        print()
    ok = True
    print(f"| {'figure':<24} | {'measured':>8} | {'target':>8} | met |")
    print(f"|{'-' * 26}|{'-' * 10}|{'-' * 10}|-----|")
    for name, value in figs.table().items():
        target = TARGETS.get(name)
        met = "-" if value is None or target is None else ("yes" if value <= target else "no")
        ok &= met != "no"
        shown = "n/a" if value is None else str(value)
        want = "-" if target is None else f"<= {target}"
        print(f"| {name:<24} | {shown:>8} | {want:>8} | {met:<3} |")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
