"""One process pool for the experiments (``radarfly paper``) and the Monte Carlo campaigns.

:func:`process_map` maps a picklable function over tasks on local worker processes and yields the results
in task order or as they complete, reporting each to an optional progress callback. With one worker it runs
the tasks in this process, in order (nothing is pickled then).
"""

from __future__ import annotations

import multiprocessing
from collections.abc import Callable, Iterable, Iterator
from concurrent.futures import Future, ProcessPoolExecutor, as_completed
from typing import Any, TypeVar

T = TypeVar("T")
R = TypeVar("R")


def process_map(
    fn: Callable[[T], R],
    tasks: Iterable[T],
    *,
    workers: int,
    ordered: bool = True,
    progress: Callable[[int, int, T, R], None] | None = None,
    start_method: str | None = None,
    initializer: Callable[..., Any] | None = None,
    initargs: tuple[Any, ...] = (),
) -> Iterator[R]:
    """Yield ``fn(task)`` for every task, computed on ``workers`` local processes.

    Parameters
    ----------
    fn
        A module-level function (or a ``functools.partial`` of one): workers unpickle it.
    tasks
        Its arguments, one per call (picklable when ``workers > 1``).
    workers
        Worker processes; 1 or fewer: every call in this process, in order.
    ordered
        Yield in task order (True) or as the results complete (False).
    progress
        Called after each result with ``(done, total, task, result)`` (``done`` counts from 1).
    start_method
        ``multiprocessing`` start method of the workers (None: the platform's default).
    initializer, initargs
        Called once in each worker process before its first task, ``initializer(*initargs)``: a way to
        ship a large argument once per worker instead of once per task. With one worker it is called
        here, before the tasks.

    Closing the iterator early (or an exception from ``fn``) cancels the tasks not yet started.
    """
    items = list(tasks)
    total = len(items)
    if workers <= 1:
        if initializer is not None:
            initializer(*initargs)
        for done, task in enumerate(items, 1):
            result = fn(task)
            if progress is not None:
                progress(done, total, task, result)
            yield result
        return
    context = multiprocessing.get_context(start_method) if start_method else None
    with ProcessPoolExecutor(
        max_workers=workers, mp_context=context, initializer=initializer, initargs=initargs
    ) as pool:
        futures: dict[Future[R], T] = {pool.submit(fn, task): task for task in items}
        try:
            stream = iter(futures) if ordered else as_completed(futures)
            for done, fut in enumerate(stream, 1):
                result = fut.result()
                if progress is not None:
                    progress(done, total, futures[fut], result)
                yield result
        finally:
            for fut in futures:
                fut.cancel()


__all__ = ["process_map"]
