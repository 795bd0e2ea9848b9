"""A sequential optimiser's candidates evaluated in batches, by replaying it until every answer is known.

:func:`scipy.optimize.differential_evolution` with ``updating="immediate"`` asks for one candidate at a
time and each answer can change the next candidate. :func:`replay` still evaluates them in batches, with
the same result: it runs the optimiser from the start on the answers known so far; an unknown candidate
is recorded and given a guessed answer, and the run is stopped once it asks for a candidate of a later
phase (a phase: ``phase`` consecutive asks, the initial population or one generation). The recorded
candidates are evaluated in one batch and the optimiser is run again. A run that asks only known
candidates is the one-by-one run itself (the objective is deterministic), so its result is returned.

Two guesses of a differential evolution's trial: ``+inf``, "rejected", which leaves the population as
it is, and "accepted": the lowest answer of the run's asks so far rounded up by one ulp, which replaces
the trial's member without making it the best. Every round runs the all-rejected guess and, with
``spread`` > 0, also the runs that guess one of the first ``spread`` unknown asks accepted (the others
rejected); the candidates of all these runs go to one batch (at most ``limit`` of them). A round then
confirms the answers past one accepted trial that is not a new best, where the all-rejected guess alone
stops at the first accepted trial. (Following "new best" guesses too flew about twice the candidates and
saved no round on the tuning's objective.) A guess that turns out wrong costs the evaluations of the
candidates asked after it in that phase.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Hashable, Sequence
from typing import Generic, TypeVar

import numpy as np

K = TypeVar("K", bound=Hashable)
R = TypeVar("R")
V = TypeVar("V")

#: The guessed outcomes of an unknown ask.
REJECTED, ACCEPTED = "rejected", "accepted"


class _Stop(Exception):
    """Raised inside an objective call to end a run that asked for a candidate of a later phase."""


def replay(
    solve: Callable[[Callable[[K], float]], R],
    evaluate_many: Callable[[Sequence[K]], Sequence[V]],
    cost: Callable[[V], float],
    phase: int,
    on_confirmed: Callable[[K, V], None] | None = None,
    spread: int = 0,
    limit: int | None = None,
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
    spread
        Unknown asks per round whose "accepted" outcome is followed too (0: all rejected).
    limit
        Largest batch of a round (None: no limit): the all-rejected run's first candidates, then the
        guesses'.

    Returns
    -------
    The result of the run that asked only known candidates, and every value evaluated (a speculative
    candidate the final run never asked included).
    """
    known: dict[K, V] = {}
    confirmed: set[K] = set()
    while True:
        run = _Run(known, cost, phase)
        result = _run(solve, run)
        # the prefix of asks answered from known values is the one-by-one run's: report it
        for key in run.asked:
            if key not in known:
                break
            if on_confirmed is not None and key not in confirmed:
                confirmed.add(key)
                on_confirmed(key, known[key])
        if not run.missing:
            return result, known  # type: ignore[return-value]
        cap = math.inf if limit is None else max(1, limit)
        batch = dict.fromkeys(run.missing[: int(min(cap, len(run.missing)))])
        for i in range(min(spread, len(run.missing))):
            if len(batch) >= cap:
                break
            guess = _Run(known, cost, phase, (REJECTED,) * i + (ACCEPTED,))
            _run(solve, guess)
            for key in guess.missing:
                if len(batch) < cap:
                    batch.setdefault(key)
        keys = list(batch)
        for key, value in zip(keys, evaluate_many(keys), strict=True):
            known[key] = value


def _run(solve: Callable[[Callable[[K], float]], R], run: _Run[K, V]) -> R | None:
    """One run of the optimiser on ``run``'s answers: its result, or None when it was stopped."""
    try:
        with np.errstate(invalid="ignore", over="ignore"):  # guessed answers in a population's statistics
            return solve(run.objective)
    except _Stop:
        return None


class _Run(Generic[K, V]):
    """One run of the optimiser: its asks, the unknown ones, their guesses, and where to stop it."""

    def __init__(
        self, known: dict[K, V], cost: Callable[[V], float], phase: int, guesses: tuple[str, ...] = ()
    ) -> None:
        self.known, self.cost, self.phase, self.guesses = known, cost, phase, guesses
        self.asked: list[K] = []
        self.missing: list[K] = []
        self.first_phase = -1
        self.best = math.inf  # the lowest answer given so far (known or guessed)

    def objective(self, key: K) -> float:
        """The known answer, or a guess for an unknown key (recorded); stop at a later phase's first ask."""
        p = len(self.asked) // self.phase
        if self.missing and p > self.first_phase:
            raise _Stop
        self.asked.append(key)
        if key in self.known:
            value = self.cost(self.known[key])
        else:
            if not self.missing:
                self.first_phase = p
            if key not in self.missing:
                self.missing.append(key)
            value = self._guess(self.missing.index(key))
        self.best = min(self.best, value)
        return value

    def _guess(self, index: int) -> float:
        """The guessed answer of the ``index``-th unknown key of the run."""
        outcome = self.guesses[index] if index < len(self.guesses) else REJECTED
        if outcome == REJECTED or not math.isfinite(self.best):
            return math.inf
        return float(np.nextafter(self.best, math.inf))  # accepted: above the best, so not promoted


__all__ = ["replay"]
