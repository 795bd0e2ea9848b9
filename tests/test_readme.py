"""The README's Python snippet runs as written and does what its comments say."""

from __future__ import annotations

import contextlib
import io
import os
import re
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]


def _snippets() -> list[str]:
    return re.findall(r"```python\n(.*?)```", (ROOT / "README.md").read_text(), flags=re.S)


def test_readme_snippet_runs_and_flies_the_mission_unseen() -> None:
    (code,) = _snippets()
    ns: dict[str, object] = {}
    out = io.StringIO()
    cwd = os.getcwd()
    os.chdir(ROOT)  # the snippet names scenarios/ridge.toml relative to the checkout
    try:
        with contextlib.redirect_stdout(out):
            exec(compile(code, "README.md", "exec"), ns)
    finally:
        os.chdir(cwd)
    world, plan, result, scn = ns["world"], ns["plan"], ns["result"], ns["scn"]
    lines = out.getvalue().splitlines()
    # line 1: the exposure of the point, a probability, equal to 1 - prod(1 - Pd_i) over the radars that
    # see it (numpy prints 8 significant digits)
    p = np.array([[500.0, 100.0, 40.0]])
    unseen = [1.0 - float(r.pd(r.distance(p))[0]) * bool(r.visible(p)[0]) for r in world.radars]
    expected = 1.0 - float(np.prod(unseen))
    assert 0.0 < expected < 1.0
    assert abs(float(lines[0].strip("[] ")) - expected) <= 1e-8 * max(1.0, expected) + 1e-9
    # the plan is no shorter than the straight line from start to goal
    start, goal = scn.start_goal_absolute()
    assert plan.length >= np.linalg.norm(goal - start) - 1e-9
    # line 2: the mission flown unseen to the goal, tracking to a few cm
    rmse, detected, reached = lines[1].split()
    assert float(rmse) == result.metrics["rmse_pos_m"] < 0.05
    assert int(detected) == 0 and reached == "True"
