"""A CPU-burning load beside a test: processes that spin on both cores while a block runs."""

from __future__ import annotations

import multiprocessing as mp
import time
from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any


def _burn(stop: Any) -> None:
    x = 0.0
    while not stop.is_set():
        for i in range(10_000):
            x += i * 1e-9


@contextmanager
def cpu_burner(processes: int = 2) -> Iterator[None]:
    """Processes spinning on the CPU while the block runs (they compete with it for both cores)."""
    ctx = mp.get_context("spawn")
    stop = ctx.Event()
    procs = [ctx.Process(target=_burn, args=(stop,), daemon=True) for _ in range(processes)]
    for p in procs:
        p.start()
    time.sleep(0.3)  # let them spin up
    try:
        yield
    finally:
        stop.set()
        for p in procs:
            p.join(timeout=5.0)
            if p.is_alive():
                p.kill()
