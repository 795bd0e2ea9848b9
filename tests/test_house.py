"""The code-hygiene targets, measured by scripts/house_metrics.py on this checkout."""

import importlib.util
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
_spec = importlib.util.spec_from_file_location("house_metrics", ROOT / "scripts" / "house_metrics.py")
assert _spec is not None and _spec.loader is not None
house = importlib.util.module_from_spec(_spec)
sys.modules["house_metrics"] = house
_spec.loader.exec_module(house)


@pytest.fixture(scope="module")
def figures():
    return house.measure(ROOT, pylint=importlib.util.find_spec("pylint") is not None)


def _where(occurrences):
    return "\n".join(f"{o.path}:{o.line}: {o.text}" for o in occurrences[:40])


def test_no_scenario_typed_any(figures):
    assert figures.scn_any == [], _where(figures.scn_any)


#: The untyped (``Any``) annotations reached so far; the target is ``TARGETS["other Any annotations"]``
#: (80). Lower this as annotations are typed; a change that adds one types it instead.
ANY_CEILING = 41


def test_any_annotations_do_not_grow(figures):
    assert len(figures.other_any) <= ANY_CEILING, _where(figures.other_any)


def test_no_likeness_comments(figures):
    assert figures.likeness == [], _where(figures.likeness)


#: The getattr calls reached so far; the target is ``TARGETS["getattr( calls"]`` (25). Lower this as
#: probes become typed attributes or protocols.
GETATTR_CEILING = 22


def test_getattr_calls_do_not_grow(figures):
    assert len(figures.getattr_calls) <= GETATTR_CEILING, _where(figures.getattr_calls)


def test_no_history_markers_in_src(figures):
    assert figures.markers == [], _where(figures.markers)


def test_duplicate_code_pairs_within_target(figures):
    if not figures.pylint_ran:
        pytest.fail("pylint is not installed: `make test` installs it with the 'all' extra")
    assert len(figures.dup_pairs) <= house.TARGETS["pylint R0801 pairs"], _where(figures.dup_pairs)


def test_marker_patterns_find_and_spare():
    """The regexes catch each kind of history marker and leave ordinary prose and hex colours alone."""
    caught = [
        '"""Threats that appear (issue 13): triggers."""',
        "# the first round's model, bit for bit",
        "# flies exactly as before",
        "# 6.5 us at a load average of 10",
        '"""Defaults are the reference airframe of DESIGN.md."""',
        "# the low-lift rule of 62c8664 took the climb",
        "# (decision, session 5)",
    ]
    spared = [
        '"""The sliding surface, eq. (26)."""',
        '_style(doc, "route", "ff0000ff", "3", None)',
        "# before the first sample the filter holds its input",
        "x = 1234567  # a count",
    ]
    for text in caught:
        figs = house.Figures()
        house._scan_text("m.py", text + "\n", figs)
        assert len(figs.markers) >= 1, text
    for text in spared:
        figs = house.Figures()
        house._scan_text("m.py", text + "\n", figs)
        assert figs.markers == [], text


def test_any_counting_on_a_known_module(tmp_path):
    mod = tmp_path / "src" / "radarfly" / "m.py"
    mod.parent.mkdir(parents=True)
    mod.write_text(
        "from typing import Any\n"
        "def f(scn: Any, w: Any | None, d: dict[str, Any], n: int) -> Any:\n"
        "    x: Any = getattr(w, 'a', None)\n"
        "    return getattr(scn, 'b')\n"
    )
    figs = house.measure(tmp_path, pylint=False)
    assert len(figs.scn_any) == 1
    assert len(figs.other_any) == 3  # w, the return, x
    assert len(figs.contained_any) == 1  # d
    assert len(figs.getattr_calls) == 2
