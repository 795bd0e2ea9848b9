"""The planner registry registers its built-ins once, also when threads ask for a backend at the same time.

A Dask cluster with thread workers (``LocalCluster(processes=False)``) plans several flights at once in
one process: every thread must find the built-in backends, not an empty registry being filled.
"""

from __future__ import annotations

import threading
import time
from typing import Any

import pytest

from radarfly.planning import registry


class SlowDict(dict):  # type: ignore[type-arg]
    """A registry whose filling takes long enough for the other threads to ask in the meantime."""

    def update(self, *args: Any, **kwargs: Any) -> None:
        time.sleep(0.05)
        super().update(*args, **kwargs)


def test_every_thread_finds_the_built_in_backends(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(registry, "_REGISTRY", SlowDict())
    monkeypatch.setattr(registry, "_BUILTIN_LOADED", False)
    n = 8
    start = threading.Barrier(n)
    found: list[object] = []
    errors: list[BaseException] = []

    def ask() -> None:
        start.wait()
        try:
            found.append(registry.planner_backend("rrtstar"))
        except BaseException as exc:  # noqa: BLE001 - collected and asserted below
            errors.append(exc)

    threads = [threading.Thread(target=ask) for _ in range(n)]
    for t in threads:
        t.start()
    for t in threads:
        t.join(timeout=10)
    assert not errors, errors[0]
    from radarfly.planning.backends import run_rrtstar

    assert found == [run_rrtstar] * n
    assert registry.available_planner_backends() == ["grid", "ompl", "rrtstar"]


def test_a_backend_registered_by_the_user_replaces_the_built_in(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(registry, "_REGISTRY", {})
    monkeypatch.setattr(registry, "_BUILTIN_LOADED", False)

    def mine(problem: Any, t0: float) -> Any:
        raise NotImplementedError

    registry.register_planner_backend("rrtstar", mine)
    assert registry.planner_backend("rrtstar") is mine
    assert registry.planner_backend("grid").__name__ == "run_grid"
