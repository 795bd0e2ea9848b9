"""One process pool for the experiments (``radarfly paper``) and the Monte Carlo campaigns; shared tasks.

:func:`process_map` maps a picklable function over tasks on local worker processes and yields the results
in task order or as they complete, reporting each to an optional progress callback. With one worker it runs
the tasks in this process, in order (nothing is pickled then).

:func:`share_tasks` runs tasks 0..n-1 on this process *and* ``workers - 1`` child processes, each taking
the next index from one shared counter as it frees up (no pool, no pipes, no pickled results: the tasks
write their output somewhere shared), until the tasks run out or a deadline passes. The line-of-sight
tables are built this way (:mod:`radarfly.world.table_build`).
"""

from __future__ import annotations

import multiprocessing
import time
from collections.abc import Callable, Iterable, Iterator
from concurrent.futures import Future, ProcessPoolExecutor, as_completed
from contextlib import AbstractContextManager, nullcontext
from dataclasses import dataclass
from multiprocessing.process import BaseProcess
from typing import Any, Protocol, TypeVar

T = TypeVar("T")
R = TypeVar("R")
N = TypeVar("N", int, float)


class _SharedCounter(Protocol):
    """The next task index, shared by the processes of :func:`share_tasks`, and its lock."""

    value: int

    def get_lock(self) -> AbstractContextManager[Any]: ...


class _Slots(Protocol[N]):
    """A shared array of numbers (a ``multiprocessing`` array, or a list in one process)."""

    def __getitem__(self, i: int, /) -> N: ...

    def __setitem__(self, i: int, value: N, /) -> None: ...

    def __iter__(self) -> Iterator[N]: ...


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


@dataclass(frozen=True)
class SharedRun:
    """What :func:`share_tasks` did."""

    done: tuple[bool, ...]
    """Per task: whether it completed (False: the deadline came first)."""
    cpu_s: tuple[float, ...]
    """CPU seconds each process spent in the tasks: this process first, then each child."""
    tasks: tuple[int, ...]
    """Tasks each process completed, in the order of :attr:`cpu_s`."""


def share_tasks(
    fn: Callable[[int], bool],
    n_tasks: int,
    *,
    workers: int,
    deadline: float | None = None,
    initializer: Callable[..., Any] | None = None,
    initargs: tuple[Any, ...] = (),
    start_method: str | None = None,
) -> SharedRun:
    """Run ``fn(i)`` for i in 0..n_tasks-1 on this process and ``workers - 1`` children, sharing them out.

    Each process takes the next index from a shared counter when it is free, so the tasks are taken in
    index order (put the costliest first) and a process that finishes early takes more. ``fn`` returns
    True when its task is done, False when it stopped at the deadline (the process then stops). No result
    comes back: ``fn`` writes its output where the caller reads it (shared memory, files).

    Parameters
    ----------
    fn
        The task; in the children a module-level function (under a start method other than ``fork`` it is
        pickled, with ``initargs``). In this process it runs as given, without ``initializer``: the caller
        sets up this process's state itself.
    n_tasks
        Number of tasks.
    workers
        Processes in all, this one included (1 or fewer: every task here, in order).
    deadline
        A ``time.perf_counter()`` value after which no process takes another task (None: none).
    initializer, initargs
        Called in each child before its first task, ``initializer(*initargs)``.
    start_method
        ``multiprocessing`` start method of the children (None: the platform's default).

    A task a child did not complete (it failed or died) is run again here afterwards, unless the deadline
    has passed; an exception in this process stops the children taking more tasks and propagates.
    """
    n_proc = max(1, min(int(workers), n_tasks))
    if multiprocessing.current_process().daemon:  # a daemonic process (a Dask worker) may have no children
        n_proc = 1
    ctx = multiprocessing.get_context(start_method)
    counter: _SharedCounter = ctx.Value("q", 0) if n_proc > 1 else _Counter()
    flags: _Slots[int] = ctx.Array("b", n_tasks, lock=False) if n_proc > 1 else [0] * n_tasks  # 1: done
    # CPU s, tasks done
    stats: _Slots[float] = ctx.Array("d", 2 * n_proc, lock=False) if n_proc > 1 else [0.0, 0.0]
    # 1: that child is past its last task
    ends: _Slots[int] = ctx.Array("b", n_proc, lock=False) if n_proc > 1 else [0]
    children: list[BaseProcess] = [
        ctx.Process(  # type: ignore[attr-defined]  # typeshed's BaseContext lacks it; each context has it
            target=_share_child,
            args=(fn, n_tasks, deadline, counter, flags, stats, ends, k, initializer, initargs),
            daemon=True,
        )
        for k in range(1, n_proc)
    ]
    for c in children:
        c.start()
    try:
        _share_loop(fn, n_tasks, deadline, counter, flags, stats, 0)
    except BaseException:
        with counter.get_lock():
            counter.value = n_tasks  # the children take no more tasks
        raise
    finally:
        _wait_for(children, counter, ends)
    for i in range(n_tasks):  # a task a child failed or died in: once more here (before the deadline)
        if not flags[i] and (deadline is None or time.perf_counter() < deadline):
            c0 = time.process_time()
            if fn(i):
                flags[i] = 1
                stats[1] += 1.0
            stats[0] += time.process_time() - c0
    return SharedRun(
        done=tuple(bool(f) for f in flags),
        cpu_s=tuple(float(stats[2 * k]) for k in range(n_proc)),
        tasks=tuple(int(stats[2 * k + 1]) for k in range(n_proc)),
    )


class _Counter:
    """The shared counter's interface, for one process (no lock needed)."""

    def __init__(self) -> None:
        self.value = 0

    def get_lock(self) -> nullcontext[None]:
        return nullcontext()


def _share_loop(
    fn: Callable[[int], bool],
    n_tasks: int,
    deadline: float | None,
    counter: _SharedCounter,
    flags: _Slots[int],
    stats: _Slots[float],
    k: int,
) -> None:
    """Take the next index and run it until the tasks run out, the deadline passes or a task stops early."""
    c0 = time.process_time()
    try:
        while deadline is None or time.perf_counter() < deadline:
            with counter.get_lock():
                i = counter.value
                counter.value = i + 1
            if i >= n_tasks or not fn(i):
                break
            flags[i] = 1
            stats[2 * k + 1] += 1.0
    finally:
        stats[2 * k] += time.process_time() - c0


def _share_child(
    fn: Callable[[int], bool],
    n_tasks: int,
    deadline: float | None,
    counter: _SharedCounter,
    flags: _Slots[int],
    stats: _Slots[float],
    ends: _Slots[int],
    k: int,
    initializer: Callable[..., Any] | None,
    initargs: tuple[Any, ...],
) -> None:
    """A child of :func:`share_tasks`: its initializer, then its share of the tasks."""
    try:
        if initializer is not None:
            initializer(*initargs)
        _share_loop(fn, n_tasks, deadline, counter, flags, stats, k)
    except KeyboardInterrupt:  # Ctrl-C reaches the whole process group: the parent reports it, once
        pass
    finally:
        with counter.get_lock():  # (the lock orders this after the task's writes)
            ends[k] = 1


def _wait_for(children: list[BaseProcess], counter: _SharedCounter, ends: _Slots[int]) -> None:
    """Until every child is past its last task (or dead); they exit on their own.

    Not ``join``: tearing down a forked process's address space takes ~10 ms, which the parent need not
    wait for (multiprocessing reaps the exited children at the next start or at exit).
    """
    for k, c in enumerate(children, 1):
        while True:
            with counter.get_lock():
                if ends[k]:
                    break
            if not c.is_alive():
                break
            time.sleep(0.0002)


__all__ = ["SharedRun", "process_map", "share_tasks"]
