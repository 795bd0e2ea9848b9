"""The planner page's targets, measured in chromium against the running ``radarfly serve``.

* first paint: from the page's request (the navigation's time origin) to the terrain and the coverage drawn
  on the map (the page's ``performance.now()`` then), ridge; target <= 2 s;
* coverage re-drawn for a new altitude: from the slider's input event to the new layer drawn (request,
  server's coverage slice, decode, paint), ridge (target <= 150 ms) and the 20 km theatre (<= 1 s);
* a plan after dragging the goal: from the mouse's release to the new route and its numbers shown, against
  the planner's budget (ridge's ``planner.time_budget_s``); target <= budget + 300 ms;
* with ``--tests``: the wall time of ``pytest tests/test_serve_browser.py`` (target <= 90 s).

Run: ``python benchmarks/serve.py [--repeats N] [--tests]``; writes ``benchmarks/results/serve.json``.
"""

from __future__ import annotations

import argparse
import os
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _report import ROOT, section, table, write_results  # noqa: E402

# the launch flags of tests/test_serve_browser.py, repeated: a benchmark does not import the tests
CHROMIUM_ARGS = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
]


class Server:
    """``radarfly serve SCENARIO --port 0`` as a subprocess; its URL."""

    def __init__(self, scenario: Path) -> None:
        env = dict(os.environ, PYTHONPATH=str(ROOT / "src"))
        cmd = [sys.executable, "-m", "radarfly.commands.cli", "serve", str(scenario), "--port", "0"]
        self.proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, text=True, env=env)
        line = self.proc.stdout.readline() if self.proc.stdout else ""
        if not line.startswith("radarfly serve: http"):
            self.stop()
            raise RuntimeError(f"the server did not start: {line!r}")
        self.url = line.split()[2]

    def stop(self) -> None:
        self.proc.send_signal(signal.SIGINT)
        try:
            self.proc.wait(timeout=15)
        except subprocess.TimeoutExpired:
            self.proc.kill()


def first_paints(browser: Any, url: str, repeats: int) -> list[float]:
    out = []
    for _ in range(repeats):
        ctx = browser.new_context(viewport={"width": 1300, "height": 1000})
        page = ctx.new_page()
        page.goto(url, timeout=60_000)
        page.wait_for_selector("body[data-ready='1']", timeout=60_000)
        out.append(float(page.evaluate("rf.T.firstPaint")))
        ctx.close()
    return out


def coverage_redraws(browser: Any, url: str, altitudes: list[float]) -> list[float]:
    page = browser.new_page(viewport={"width": 1300, "height": 1000})
    page.goto(url, timeout=60_000)
    page.wait_for_selector("body[data-ready='1']", timeout=120_000)
    out = []
    for z in altitudes:
        n = page.evaluate("rf.T.coverage.length")
        t0 = page.evaluate(
            """(z) => { const a = document.getElementById('altitude'); a.value = String(z);
                        const t = performance.now(); a.dispatchEvent(new Event('input')); return t; }""",
            z,
        )
        page.wait_for_function(f"rf.T.coverage.length > {n}", timeout=60_000)
        out.append(float(page.evaluate(f"rf.T.coverage[{n}].at")) - float(t0))
    page.close()
    return out


def plans_after_drags(browser: Any, url: str, goals: list[tuple[float, float]]) -> list[dict[str, float]]:
    page = browser.new_page(viewport={"width": 1300, "height": 1000})
    page.goto(url, timeout=60_000)
    page.wait_for_selector("body[data-ready='1']", timeout=60_000)
    page.click("#plan-btn")
    page.wait_for_function("Number(document.body.dataset.plans || 0) >= 1", timeout=60_000)
    box = page.locator("#map").bounding_box()
    width = page.evaluate("document.getElementById('map').width")
    out = []
    for gx, gy in goals:
        goal = page.evaluate("rf.S.scenario.mission.goal")
        n = len(page.evaluate("rf.T.plans"))

        def screen(x: float, y: float) -> tuple[float, float]:
            u, v = page.evaluate(f"rf.toCanvas({x}, {y})")
            return box["x"] + u * box["width"] / width, box["y"] + v * box["height"] / width

        page.mouse.move(*screen(goal[0], goal[1]))
        page.mouse.down()
        page.mouse.move(*screen(gx, gy), steps=5)
        page.mouse.up()
        page.wait_for_function(f"rf.T.plans.length > {n}", timeout=60_000)
        plan = page.evaluate(f"rf.T.plans[{n}]")
        drag_end = float(page.evaluate("rf.T.dragEnd"))
        out.append(
            {
                "ms": float(plan["at"]) - drag_end,
                "planning_time_s": float(plan["planning_time_s"]),
                "server_s": float(page.evaluate("rf.S.plan.server_s")),
            }
        )
    page.close()
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--repeats", type=int, default=5, help="page loads / drags per figure")
    parser.add_argument("--tests", action="store_true", help="also time the browser tests")
    args = parser.parse_args()
    from playwright.sync_api import sync_playwright

    import radarfly as rf

    ridge_path = ROOT / "scenarios" / "ridge.toml"
    budget = float(rf.load_scenario(ridge_path).planner.time_budget_s)
    load = os.getloadavg()[0]
    with sync_playwright() as pw:
        browser = pw.chromium.launch(executable_path="/usr/bin/chromium", args=CHROMIUM_ARGS, headless=True)
        ridge = Server(ridge_path)  # one server at a time: a server warming its tables competes for the CPU
        try:
            paint = first_paints(browser, ridge.url, args.repeats)
            alts = [float(z) for z in np.linspace(40.0, 190.0, 4 * args.repeats)]
            cov_ridge = coverage_redraws(browser, ridge.url, alts)
            goals = [(950.0 - 15.0 * i, 950.0 - 25.0 * (i % 3)) for i in range(1, args.repeats + 1)]
            drags = plans_after_drags(browser, ridge.url, goals)
        finally:
            ridge.stop()
        theatre = Server(ROOT / "scenarios" / "theatre.toml")
        try:
            theatre_alts = [float(z) for z in np.linspace(100.0, 650.0, 2 * args.repeats)]
            cov_theatre = coverage_redraws(browser, theatre.url, theatre_alts)
        finally:
            theatre.stop()
        browser.close()
    tests_s = None
    if args.tests:
        t0 = time.perf_counter()
        env = dict(os.environ, PYTHONPATH=str(ROOT / "src"))
        subprocess.run(
            [sys.executable, "-m", "pytest", "-q", "tests/test_serve_browser.py"],
            cwd=ROOT,
            env=env,
            check=True,
        )
        tests_s = time.perf_counter() - t0
    load_end = os.getloadavg()[0]
    plan_ms = [d["ms"] for d in drags]
    over = [d["ms"] - 1e3 * budget for d in drags]
    beyond_planner = [d["ms"] - 1e3 * d["planning_time_s"] for d in drags]
    server_extra = [1e3 * (d["server_s"] - d["planning_time_s"]) for d in drags]
    planner_ms = [1e3 * d["planning_time_s"] for d in drags]
    med = lambda v: float(np.median(v))  # noqa: E731
    p90 = lambda v: float(np.percentile(v, 90))  # noqa: E731
    rows = [
        ["first paint, ridge [ms]", med(paint), p90(paint), len(paint), "<= 2000"],
        ["coverage re-drawn, ridge [ms]", med(cov_ridge), p90(cov_ridge), len(cov_ridge), "<= 150"],
        ["coverage re-drawn, theatre [ms]", med(cov_theatre), p90(cov_theatre), len(cov_theatre), "<= 1000"],
        [
            "plan after a goal drag, ridge [ms]",
            med(plan_ms),
            p90(plan_ms),
            len(plan_ms),
            f"<= {1e3 * budget + 300:.0f}",
        ],
        ["  of which beyond the planner's budget [ms]", med(over), p90(over), len(over), "<= 300"],
        [
            "  the planner's own time (rf.plan) [ms]",
            med(planner_ms),
            p90(planner_ms),
            len(drags),
            f"budget {1e3 * budget:.0f}",
        ],
        ["  beyond the planner's own time [ms]", med(beyond_planner), p90(beyond_planner), len(drags), "-"],
        [
            "  of which in the server (summary, JSON) [ms]",
            med(server_extra),
            p90(server_extra),
            len(drags),
            "-",
        ],
    ]
    if tests_s is not None:
        rows.append(["browser tests, wall [s]", tests_s, tests_s, 1, "<= 90"])
    figures = {
        "first_paint_ridge_ms": med(paint),
        "coverage_redraw_ridge_ms": med(cov_ridge),
        "coverage_redraw_theatre_ms": med(cov_theatre),
        "plan_after_drag_ms": med(plan_ms),
        "plan_after_drag_over_budget_ms": med(over),
        "plan_after_drag_beyond_planner_ms": med(beyond_planner),
        "planner_budget_s": budget,
        "load_1min_start_end": [load, load_end],
    }
    if tests_s is not None:
        figures["browser_tests_s"] = tests_s
    sec = section(
        "serve",
        "radarfly serve: the planner page in chromium",
        "Headless chromium (Playwright) against radarfly serve as a subprocess: time from the page's request "
        "to the first paint of ridge (terrain and coverage drawn); from an altitude slider input to the new "
        "coverage layer drawn (ridge, the 20 km theatre); from releasing a dragged goal to the new plan shown "
        "(validation, plan with ridge's 1 s time budget, P(seen), drawing), against that budget.",
        tables=[table(["figure", "median", "p90", "n", "target"], rows)],
        figures=figures,
    )
    write_results("serve", [sec])
    for r in rows:
        print(f"{r[0]:<45} median {r[1]:9.1f}  p90 {r[2]:9.1f}  (n={r[3]}, target {r[4]})")
    print(f"load average (1 min) {load:.2f} -> {load_end:.2f}")


if __name__ == "__main__":
    main()
