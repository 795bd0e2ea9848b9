"""Planner backends by name, as the controllers are (:func:`radarfly.control.register_controller`).

A backend is a *runner* ``runner(problem, t0) -> BackendResult``: it searches the :class:`Problem`
(constraints, cost, endpoints, settings, generator) until ``t0 + problem.budget_s`` (``t0`` a
``time.perf_counter()`` reading) and returns the path; :func:`radarfly.planning.plan` computes the metrics
and re-checks the path. The built-ins ``"rrtstar"``, ``"grid"`` and ``"ompl"`` are registered on first use,
so importing this module does not import them. A scenario's ``planner.backend`` and ``radarfly plan
--backend`` accept every name registered here (:func:`radarfly.interfaces.planner_backend_names`).

This module imports the built-in runners (lazily); they import only :mod:`radarfly.planning.problem`, so
registering never closes an import cycle.
"""

from __future__ import annotations

import threading
from collections.abc import Callable

from radarfly.interfaces import add_planner_backend_name
from radarfly.planning.problem import BackendResult, Problem

PlannerBackend = Callable[[Problem, float], BackendResult]
_REGISTRY: dict[str, PlannerBackend] = {}
_BUILTIN_LOADED = False


class _Loading(threading.local):
    """Per thread: whether this thread is registering the built-ins (a re-entrant call returns)."""

    active = False


_LOADING = _Loading()
_LOCK = threading.Lock()


def register_planner_backend(name: str, runner: PlannerBackend) -> None:
    """Register ``runner(problem, t0) -> BackendResult`` under ``name`` (replacing any of that name)."""
    if not isinstance(name, str) or not name:
        raise ValueError(f"a planner backend's name must be a non-empty string, got {name!r}")
    if not callable(runner):
        raise TypeError(f"the runner of planner backend {name!r} must be callable, got {runner!r}")
    _load_builtin()
    _REGISTRY[name] = runner
    add_planner_backend_name(name)


def available_planner_backends() -> list[str]:
    """Names :func:`planner_backend` (hence :func:`radarfly.planning.plan`) accepts, sorted."""
    _load_builtin()
    return sorted(_REGISTRY)


def planner_backend(name: str) -> PlannerBackend:
    """The runner registered under ``name``; raise ``ValueError`` naming the known ones otherwise."""
    _load_builtin()
    try:
        return _REGISTRY[name]
    except KeyError:
        raise ValueError(f"unknown planner backend {name!r}; expected one of {sorted(_REGISTRY)}") from None


def _load_builtin() -> None:
    # Imported on first use, not at module import: grid needs scipy.sparse, and a user who registers their
    # own backend need not load the others. Threads (a Dask worker's, say) wait for the first one's
    # registration; a re-entrant call from the registering thread returns at once.
    global _BUILTIN_LOADED
    if _BUILTIN_LOADED or _LOADING.active:
        return
    with _LOCK:
        if _BUILTIN_LOADED:
            return
        _LOADING.active = True
        try:
            from radarfly.planning.backends import run_rrtstar
            from radarfly.planning.grid import run_grid
            from radarfly.planning.ompl_backend import run_ompl  # needs ompl only when it runs

            _REGISTRY.update({"rrtstar": run_rrtstar, "grid": run_grid, "ompl": run_ompl})
            _BUILTIN_LOADED = True
        finally:
            _LOADING.active = False
