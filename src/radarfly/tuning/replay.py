"""A sequential optimiser's candidates evaluated in batches, by replaying it until every answer is known.

:func:`scipy.optimize.differential_evolution` with ``updating="immediate"`` asks for one candidate at a
time and each answer can change the next candidate. :func:`replay` still evaluates them in batches, with
the same result: it runs the optimiser from the start on the answers known so far; an unknown candidate
is recorded and answered ``+inf`` (the guess "rejected", which leaves the population as it is), and the
run is stopped once it asks for a candidate of a later phase (a phase: ``phase`` consecutive asks, the
initial population or one generation). The recorded candidates are evaluated in one batch and the
optimiser is run again. A run that asks only known candidates is the one-by-one run itself (the objective
is deterministic), so its result is returned.

Each run confirms at least one more answer. A guess that turns out wrong (the candidate was accepted and a
later candidate depends on it) costs the evaluations of the candidates asked after it in that phase.
"""

from __future__ import annotations

from collections.abc import Callable, Hashable, Sequence
from typing import Generic, TypeVar

import numpy as np

K = TypeVar("K", bound=Hashable)
R = TypeVar("R")
V = TypeVar("V")


class _Stop(Exception):
    """Raised inside an objective call to end a run that asked for a candidate of a later phase."""


def replay(
    solve: Callable[[Callable[[K], float]], R],
    evaluate_many: Callable[[Sequence[K]], Sequence[V]],
    cost: Callable[[V], float],
    phase: int,
    on_confirmed: Callable[[K, V], None] | None = None,
) -> tuple[R, dict[K, V]]:
    """Run ``solve(objective)`` with its candidates evaluated ``evaluate_many`` at a time (module doc).

    Parameters
    ----------
    solve
        Runs the optimiser from the start with ``objective(key) -> float``; deterministic given the answers.
    evaluate_many
        The values of many keys (in their order); ``cost(value)`` is the objective's answer.
    cost
        The objective's answer of a value.
    phase
        Asks per phase (the population size of a differential evolution).
    on_confirmed
        Called once per distinct key in the order the one-by-one run asks it, as soon as its answer and all
        the answers before it are known (progress reports).

    Returns
    -------
    The result of the run that asked only known candidates, and every value evaluated (a speculative
    candidate the final run never asked included).
    """
    known: dict[K, V] = {}
    confirmed: set[K] = set()
    while True:
        run = _Run(known, cost, phase)
        try:
            with np.errstate(invalid="ignore", over="ignore"):  # +inf answers in a population's statistics
                result = solve(run.objective)
        except _Stop:
            result = None
        # the prefix of asks answered from known values is the one-by-one run's: report it
        for key in run.asked:
            if key not in known:
                break
            if on_confirmed is not None and key not in confirmed:
                confirmed.add(key)
                on_confirmed(key, known[key])
        if not run.missing:
            return result, known  # type: ignore[return-value]
        for key, value in zip(run.missing, evaluate_many(run.missing), strict=True):
            known[key] = value


class _Run(Generic[K, V]):
    """One run of the optimiser: its asks, the unknown ones, and where to stop it."""

    def __init__(self, known: dict[K, V], cost: Callable[[V], float], phase: int) -> None:
        self.known, self.cost, self.phase = known, cost, phase
        self.asked: list[K] = []
        self.missing: list[K] = []
        self.first_phase = -1

    def objective(self, key: K) -> float:
        """The known answer, or +inf for an unknown key (recorded); stop at a later phase's first ask."""
        p = len(self.asked) // self.phase
        if self.missing and p > self.first_phase:
            raise _Stop
        self.asked.append(key)
        if key in self.known:
            return self.cost(self.known[key])
        if not self.missing:
            self.first_phase = p
        if key not in self.missing:
            self.missing.append(key)
        return float("inf")


__all__ = ["replay"]
