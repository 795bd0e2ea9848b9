"""Terminal feedback shared by ``fly``, ``compare`` and ``paper``: progress for planning and flights (rich).

Planning has no progress callback (``rf.plan`` is one call); the anytime RRT* usually runs to its time budget,
so its bar fills against the budget's wall time and a spinner shows it is alive. A flight reports
``progress(t, duration)`` from the simulator (:func:`radarfly.sim.simulate`, at most ten times per second);
its bar appears only once the flight has taken more than :data:`SHOW_FLIGHT_AFTER_S` of wall time, so
short flights do not flash a bar. On a console that is not a terminal rich draws nothing live.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from types import TracebackType
from typing import TYPE_CHECKING

from rich.console import Console
from rich.progress import (
    Progress,
    ProgressColumn,
    SpinnerColumn,
    Task,
    TaskID,
    TextColumn,
    TimeElapsedColumn,
)
from rich.progress_bar import ProgressBar
from rich.text import Text

if TYPE_CHECKING:
    import argparse

    from radarfly.scenario import Scenario

#: A flight's bar is shown once it has run for this long (wall time), s.
SHOW_FLIGHT_AFTER_S = 1.0


class _BudgetBar(ProgressColumn):
    """A bar filled by the task's elapsed wall time against its budget (``task.fields['budget']``, s)."""

    def render(self, task: Task) -> ProgressBar | Text:
        budget = task.fields.get("budget")
        if budget is None:
            return ProgressBar(total=task.total, completed=task.completed, width=30)
        return ProgressBar(
            total=float(budget), completed=min(float(task.elapsed or 0.0), float(budget)), width=30
        )


class _Detail(ProgressColumn):
    """The task's ``detail`` field (simulated time, etc.)."""

    def render(self, task: Task) -> Text:
        return Text(str(task.fields.get("detail", "")), style="progress.data.speed")


class RunProgress:
    """Progress display of a command: planning, flights and an optional overall count.

    Use as a context manager; ``planning(...)`` is itself a context manager around ``rf.plan``, and
    ``flight(label)`` returns the callback to pass to ``rf.fly(..., progress=...)``.
    """

    def __init__(self, console: Console) -> None:
        self.console = console
        self.progress = Progress(
            SpinnerColumn(),
            TextColumn("[progress.description]{task.description}"),
            _BudgetBar(),
            _Detail(),
            TimeElapsedColumn(),
            console=console,
            transient=True,
        )
        self._overall: TaskID | None = None
        self._flight: TaskID | None = None
        self._done = self._total = 0

    def __enter__(self) -> RunProgress:
        self.progress.start()
        return self

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        self.end_flight()
        self.progress.stop()

    # ---- overall -----------------------------------------------------------------------------------

    def overall(self, total: int, description: str) -> None:
        """Show an overall bar of ``total`` items."""
        self._overall = self.progress.add_task(description, total=total, detail=f"0 / {total}")
        self._done, self._total = 0, total

    def advance(self, detail: str = "") -> None:
        """One more item of the overall bar done."""
        if self._overall is not None:
            self._done += 1
            self.progress.update(
                self._overall, completed=self._done, detail=f"{self._done} / {self._total} {detail}".rstrip()
            )

    # ---- planning ----------------------------------------------------------------------------------

    @contextmanager
    def planning(
        self, name: str, backend: str, budget_s: float | None, samples: int | None = None
    ) -> Iterator[None]:
        """Show a bar over the planner's time budget (a work budget of ``samples``: a pulse) while it runs."""
        detail = f"budget {samples} samples" if samples is not None else f"budget {budget_s:g} s"
        task = self.progress.add_task(
            f"planning {name} ({backend})",
            total=None,
            budget=None if samples is not None else budget_s,
            detail=detail,
        )
        try:
            yield
        finally:
            self.progress.remove_task(task)

    # ---- flights -----------------------------------------------------------------------------------

    def flight(self, label: str) -> Callable[[float, float], None]:
        """Return the progress callback of one flight (its bar appears after ``SHOW_FLIGHT_AFTER_S``)."""
        self.end_flight()
        started = time.perf_counter()

        def report(t: float, duration: float) -> None:
            if self._flight is None:
                if time.perf_counter() - started < SHOW_FLIGHT_AFTER_S:
                    return
                self._flight = self.progress.add_task(f"flying {label}", total=duration)
            self.progress.update(
                self._flight, completed=t, total=duration, detail=f"t = {t:.1f} / {duration:.1f} s"
            )

        return report

    def end_flight(self) -> None:
        """Remove the current flight's bar."""
        if self._flight is not None:
            self.progress.remove_task(self._flight)
            self._flight = None


__all__ = ["SHOW_FLIGHT_AFTER_S", "RunProgress"]


def add_dask_option(p: argparse.ArgumentParser) -> None:
    """The ``--dask ADDRESS`` option of the commands that build line-of-sight tables."""
    p.add_argument(
        "--dask",
        default=None,
        metavar="ADDRESS",
        help="build the line-of-sight tables on this Dask scheduler",
    )


def run_on_dask_tables(run: Callable[[argparse.Namespace], int], args: argparse.Namespace) -> int:
    """``run(args)`` with the line-of-sight tables built on the ``--dask`` cluster when one is given."""
    from radarfly.world.table_build import tables_on_dask

    with tables_on_dask(args.dask):
        return run(args)


def check_budget_and_seed(args: argparse.Namespace) -> None:
    """The ``--budget`` / ``--seed`` checks every planning command shares (one line and exit 2 when bad)."""
    import math

    from radarfly.errors import ScenarioError

    budget = args.budget
    if budget is not None and not (math.isfinite(budget) and 0.0 < budget <= 3600.0):
        raise ScenarioError("--budget", f"must be a number of seconds in (0, 3600], got {budget}")
    if args.seed is not None and args.seed < 0:
        raise ScenarioError("--seed", f"must be >= 0, got {args.seed}")


def plan_budget(scn: Scenario, budget_s: float | None = None) -> tuple[float | None, int | None]:
    """``(seconds, samples)`` of the plan a command makes: ``--budget`` S, else the scenario's budget."""
    from radarfly.planning.budget import resolve_budget

    b = resolve_budget(scn.planner, budget_s)
    return b.seconds, b.samples
