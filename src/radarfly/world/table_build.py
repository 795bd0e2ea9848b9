"""Building many horizon tables at once: from the disk cache, else in parallel over radars.

:func:`build_tables` fills the :attr:`~radarfly.world.HorizonTable.slope` of every table not yet in memory:
first from the disk cache (:mod:`radarfly.world.table_cache`), then by computing the rest, spread over local
processes (:func:`radarfly.runtime.parallel.process_map`) or a Dask cluster (``dask=`` an address such as
``"tcp://10.0.0.5:8786"`` or a ``distributed.Client``), and stores what it computed in the cache. Each table
is computed by :func:`~radarfly.world.horizon.compute_slope`, vectorised over blocks of rays, so the result is
the same whichever way it is built (tested).

Local processes (docs/world.md, "Building the tables in parallel"): this process and ``workers - 1``
forked children (:func:`radarfly.runtime.parallel.share_tasks`) take the tables one at a time from a shared
counter, costliest (rays x range bins) first, so the one that finishes early takes the next and all finish
within about one small table of each other; the children inherit the terrain and the task list (nothing is
pickled under ``fork``), and every process writes its slopes straight into one shared-memory block and
stores them in the disk cache itself: nothing comes back through a pipe (pickling 45 MB of tables back had
cost as much as the building) and this process does not idle while the children work. On a Dask cluster
the terrain is scattered to every worker once and :data:`TASKS_PER_WORKER` groups per worker thread come
back through the scheduler.

A deadline (``deadline=``, or :func:`tables_until` around ``rf.plan``'s set-up) stops the local build
between tables and between blocks of rays; what was finished stays in memory and in the disk cache, and
:class:`TableBuildTimeout` reports how much (docs/planner.md, "The time budget").
"""

from __future__ import annotations

import mmap
import multiprocessing
import os
import socket
import time
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from contextvars import ContextVar
from dataclasses import dataclass
from multiprocessing import shared_memory
from typing import TYPE_CHECKING, Any, cast

import numpy as np

from radarfly.errors import RadarflyError, ScenarioError
from radarfly.runtime.parallel import share_tasks
from radarfly.world import table_cache
from radarfly.world.horizon import HorizonTable, compute_slope
from radarfly.world.terrain import Terrain

if TYPE_CHECKING:
    from distributed import Client

#: Below this many samples (rays x range bins) in all the tables to compute, local building stays in this
#: process: starting worker processes costs more than it saves (about 0.1 s of samples on 2 cores).
PARALLEL_MIN_SAMPLES = 2_000_000
#: Groups of tables per Dask worker thread (of about equal cost, taken as workers free up): the last to
#: finish is at most about 1/16 of a worker's share behind the others.
TASKS_PER_WORKER = 16


@dataclass(frozen=True)
class TableBuildStats:
    """What :func:`build_tables` did."""

    tables: int
    """Tables asked for."""
    in_memory: int
    """Already built (nothing done)."""
    from_cache: int
    """Loaded from the disk cache."""
    computed: int
    """Computed now (and stored in the cache when it is on)."""
    samples: int
    """Rays x range bins computed now."""
    workers: int
    """Processes or Dask tasks the computation was spread over (1: this process)."""
    seconds: float
    """Wall time of the whole call, s."""
    worker_cpu_s: tuple[float, ...] = ()
    """CPU time spent computing tables in each process that computed some (this one, each local worker
    process or each Dask worker), s; empty when nothing was computed."""
    main_cpu_s: float = 0.0
    """The part of :attr:`worker_cpu_s` this process spent computing tables itself, s."""


def build_tables(
    tables: Sequence[HorizonTable],
    *,
    workers: int | None = None,
    dask: str | Client | None = None,
    deadline: float | None = None,
) -> TableBuildStats:
    """Make every table's slope available in memory: cached ones loaded, the others computed and cached.

    Parameters
    ----------
    tables
        Horizon tables, typically of the radars that can reach the mission volume
        (:meth:`radarfly.world.World.prepare_tables`).
    workers
        Local processes, this one included; None: all cores (``os.cpu_count()``) when there are at least
        :data:`PARALLEL_MIN_SAMPLES` samples to compute, else 1 (this process).
    dask
        None, a Dask scheduler address, or a ``distributed.Client``: compute on that cluster instead
        (:data:`TASKS_PER_WORKER` groups per worker thread, the terrain scattered to every worker once).
        None with ``workers`` None inside a :func:`tables_on_dask` block: that block's cluster.
    deadline
        A ``time.perf_counter()`` value (None: the enclosing :func:`tables_until` block's, if any). Local
        building stops there (between tables, and between blocks of rays within one); the tables finished
        stay in memory and in the disk cache, and :class:`TableBuildTimeout` says how many. Reading the
        disk cache stops there too. A Dask build is not interrupted.

    Raises
    ------
    TableBuildTimeout
        When the deadline passed before every table was built.
    """
    t0 = time.perf_counter()
    if deadline is None:
        deadline = _DEADLINE.get()
    todo: list[HorizonTable] = []
    in_memory = from_cache = 0
    for t in tables:
        if t.is_built:
            in_memory += 1
            continue
        if deadline is not None and time.perf_counter() >= deadline:
            continue  # neither read nor built: counted as not built below
        cached = table_cache.load(t.cache_key, t.shape)
        if cached is not None:
            t.set_slope(cached)
            from_cache += 1
        else:
            todo.append(t)
    samples = int(sum(t.shape[0] * t.shape[1] for t in todo))
    used = 1
    cpu: dict[str, float] = {}
    if dask is None and workers is None and _DASK_STACK:
        dask = _DASK_STACK[-1]
    computed = 0
    for terrain, group in _by_terrain(todo):
        stored = False
        slopes: list[np.ndarray | None]
        if dask is not None:
            slopes, used = _compute_dask(terrain, group, dask, cpu)
        else:
            n = workers if workers is not None else (os.cpu_count() or 1)
            if workers is None and samples < PARALLEL_MIN_SAMPLES:
                n = 1
            n = max(1, min(n, len(group)))
            slopes, stored = _compute_local(terrain, group, n, cpu, deadline)
            used = max(used, n)
        for t, s in zip(group, slopes, strict=True):
            if s is None:
                continue
            t.set_slope(s)
            computed += 1
            if not stored:
                table_cache.store(t.cache_key, s)
    stats = TableBuildStats(
        tables=len(tables),
        in_memory=in_memory,
        from_cache=from_cache,
        computed=computed,
        samples=samples,
        workers=used,
        seconds=time.perf_counter() - t0,
        worker_cpu_s=tuple(cpu.values()),
        main_cpu_s=cpu.get(_process_key(), 0.0),
    )
    built = in_memory + from_cache + computed
    if built < len(tables):
        raise TableBuildTimeout(stats, built)
    return stats


class TableBuildTimeout(RadarflyError):
    """The deadline of :func:`build_tables` passed before every table was built.

    Attributes: ``stats`` (:class:`TableBuildStats` of the call), ``built`` (tables in memory now, of
    ``stats.tables``; those computed are in the disk cache too, when it is on).
    """

    def __init__(self, stats: TableBuildStats, built: int) -> None:
        self.stats = stats
        self.built = built
        super().__init__(
            f"line-of-sight tables: the deadline passed after {stats.seconds:.2f} s with {built} of "
            f"{stats.tables} built"
        )


#: The deadline of the enclosing :func:`tables_until` block (a ``time.perf_counter()`` value), or None.
_DEADLINE: ContextVar[float | None] = ContextVar("radarfly_table_deadline", default=None)


@contextmanager
def tables_until(deadline: float | None) -> Iterator[None]:
    """Within the block, :func:`build_tables` stops at ``deadline`` (``rf.plan``: the end of its budget)."""
    token = _DEADLINE.set(deadline)
    try:
        yield
    finally:
        _DEADLINE.reset(token)


_Spec = tuple[np.ndarray, np.ndarray, np.ndarray, float]  # antenna, azimuths, ranges, lowering


def _by_terrain(tables: list[HorizonTable]) -> list[tuple[Terrain, list[HorizonTable]]]:
    groups: dict[int, tuple[Terrain, list[HorizonTable]]] = {}
    for t in tables:
        groups.setdefault(id(t.terrain), (t.terrain, []))[1].append(t)
    return list(groups.values())


def _balanced(costs: Sequence[int], n: int) -> list[list[int]]:
    """Indices split into ``n`` groups of about equal total cost (largest first, onto the lightest group)."""
    bins: list[list[int]] = [[] for _ in range(n)]
    load = [0] * n
    for i in sorted(range(len(costs)), key=lambda i: -costs[i]):
        k = load.index(min(load))
        bins[k].append(i)
        load[k] += costs[i]
    return [b for b in bins if b]


def _compute_group_on(specs: list[_Spec], terrain: Terrain) -> list[np.ndarray]:
    """Dask worker: the slope tables of a group of antennas on one terrain."""
    return [compute_slope(terrain, a, az, r, lw) for a, az, r, lw in specs]


def _specs(group: list[HorizonTable], idx: Sequence[int]) -> list[_Spec]:
    return [(group[i].antenna, group[i].azimuths, group[i].ranges, group[i].lowering) for i in idx]


def _compute_local(
    terrain: Terrain, group: list[HorizonTable], n: int, cpu: dict[str, float], deadline: float | None
) -> tuple[list[np.ndarray | None], bool]:
    """The group's slopes on ``n`` local processes (module docstring); and whether they are cached already.

    None for a table the deadline stopped. ``cpu`` accumulates the CPU seconds each process spent
    computing. The shared block is an anonymous shared mapping inherited by the forked workers (the slopes
    are views of it: nothing is copied), or a named shared-memory block under another start method (copied
    out, then removed).
    """
    if n <= 1:
        out: list[np.ndarray | None] = [None] * len(group)
        c0 = time.process_time()
        try:
            for i, (a, az, r, lw) in enumerate(_specs(group, range(len(group)))):
                if deadline is not None and time.perf_counter() >= deadline:
                    break
                out[i] = compute_slope(terrain, a, az, r, lw, deadline=deadline)
        except TimeoutError:
            pass
        finally:
            cpu[_process_key()] = cpu.get(_process_key(), 0.0) + time.process_time() - c0
        return out, False
    sizes = [t.shape[0] * t.shape[1] for t in group]
    offsets = np.cumsum([0, *sizes[:-1]]).tolist()
    nbytes = 8 * max(1, sum(sizes))
    fork = multiprocessing.get_start_method() == "fork"
    shm = None if fork else shared_memory.SharedMemory(create=True, size=nbytes)
    block: mmap.mmap | memoryview = mmap.mmap(-1, nbytes) if shm is None else cast(memoryview, shm.buf)
    try:
        specs = _specs(group, range(len(group)))
        order = sorted(range(len(group)), key=lambda i: -sizes[i])  # the costliest first
        items = [(offsets[i], group[i].cache_key, specs[i]) for i in order]
        # this process computes its share too, with its own state; under fork the children inherit it
        _WORKER.update(terrain=terrain, block=block, items=items, deadline=deadline)
        run = share_tasks(
            _compute_into,
            len(items),
            workers=n,
            deadline=deadline,
            initializer=_set_worker_state,
            initargs=(terrain, block if shm is None else shm.name, items, deadline),
        )
        for k, (seconds, done) in enumerate(zip(run.cpu_s, run.tasks, strict=True)):
            if done:
                key = _process_key() if k == 0 else f"{socket.gethostname()}:worker-{k}"
                cpu[key] = cpu.get(key, 0.0) + seconds
        flat = np.frombuffer(block, dtype=np.float64, count=sum(sizes))
        if shm is not None:
            flat = flat.copy()
    finally:
        _WORKER.clear()
        if shm is not None:
            del block
            shm.close()
            shm.unlink()
    built = {order[j] for j, d in enumerate(run.done) if d}
    return [
        flat[o : o + s].reshape(t.shape) if i in built else None
        for i, (o, s, t) in enumerate(zip(offsets, sizes, group, strict=True))
    ], True


#: A worker process's terrain, shared output block, tasks and deadline (:func:`_set_worker_state`).
_WORKER: dict[str, Any] = {}


def _set_worker_state(
    terrain: Terrain, block: mmap.mmap | memoryview | str, items: list[Any], deadline: float | None
) -> None:
    """Worker initializer: keep the state (the block: a mapping, or a named block's name to attach)."""
    if isinstance(block, str):  # a named block: attach for this worker's life
        _WORKER["shm"] = shared_memory.SharedMemory(name=block)
        block = _WORKER["shm"].buf
    _WORKER.update(terrain=terrain, block=block, items=items, deadline=deadline)


def _compute_into(i: int) -> bool:
    """Task ``i``: its table straight into the shared block, then into the disk cache; False if too late."""
    offset, key, (a, az, r, lw) = _WORKER["items"][i]
    out = np.ndarray((len(az), len(r)), dtype=float, buffer=_WORKER["block"], offset=8 * offset)
    try:
        compute_slope(_WORKER["terrain"], a, az, r, lw, out=out, deadline=_WORKER["deadline"])
    except TimeoutError:
        return False
    table_cache.store(key, out)
    return True


def _compute_dask(
    terrain: Terrain, group: list[HorizonTable], dask: str | Client, cpu: dict[str, float]
) -> tuple[list[np.ndarray | None], int]:
    from distributed import Client  # optional: only when a cluster is given

    client = dask if isinstance(dask, Client) else connect_dask(dask)
    try:
        threads = max(1, sum(client.nthreads().values()))
        parts = _balanced(
            [t.shape[0] * t.shape[1] for t in group], min(threads * TASKS_PER_WORKER, len(group))
        )
        [terrain_f] = client.scatter([terrain], broadcast=True)
        futures = client.map(_dask_task, [_specs(group, idx) for idx in parts], terrain=terrain_f, pure=False)
        out: list[np.ndarray | None] = [None] * len(group)
        for idx, (slopes, seconds, proc) in zip(parts, client.gather(futures), strict=True):
            cpu[proc] = cpu.get(proc, 0.0) + seconds
            for i, s in zip(idx, slopes, strict=True):
                out[i] = s
        return out, min(threads, len(parts))
    finally:
        if client is not dask:
            client.close()


def _dask_task(specs: list[_Spec], terrain: Terrain) -> tuple[list[np.ndarray], float, str]:
    """Dask worker: a group's slope tables, the CPU seconds they took and the process that computed them."""
    c0 = time.process_time()
    slopes = _compute_group_on(specs, terrain)
    return slopes, time.process_time() - c0, _process_key()


def _process_key() -> str:
    return f"{socket.gethostname()}:{os.getpid()}"


#: Dask connection timeout of :func:`connect_dask`, s.
DASK_CONNECT_TIMEOUT_S = 10.0

#: The clusters of the enclosing :func:`tables_on_dask` blocks (innermost last).
_DASK_STACK: list[Client] = []


def connect_dask(address: str) -> Client:
    """A ``distributed.Client`` of the scheduler at ``address``; else :class:`ScenarioError` ``--dask``.

    Waits at most :data:`DASK_CONNECT_TIMEOUT_S` for the scheduler; the error is one line.
    """
    try:
        from distributed import Client
    except ImportError as exc:
        raise ScenarioError("--dask", "needs dask.distributed: pip install 'radarfly[dask]'") from exc
    try:
        return Client(address, timeout=DASK_CONNECT_TIMEOUT_S, set_as_default=False)
    except (OSError, ValueError, TypeError, TimeoutError) as exc:
        reason = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise ScenarioError("--dask", f"cannot reach a Dask scheduler at {address!r}: {reason}") from None


@contextmanager
def tables_on_dask(address: str | None) -> Iterator[Client | None]:
    """Within the block, :func:`build_tables` computes on the Dask cluster at ``address`` (CLI ``--dask``).

    Connects on entry (an unreachable address is :class:`ScenarioError` ``--dask`` at once, before any
    work) and closes the client on exit; yields it. ``None``: nothing changes (yields None).
    """
    if address is None:
        yield None
        return
    client = connect_dask(address)
    _DASK_STACK.append(client)
    try:
        yield client
    finally:
        _DASK_STACK.remove(client)
        client.close()


__all__ = [
    "DASK_CONNECT_TIMEOUT_S",
    "PARALLEL_MIN_SAMPLES",
    "TASKS_PER_WORKER",
    "TableBuildStats",
    "TableBuildTimeout",
    "build_tables",
    "connect_dask",
    "tables_on_dask",
    "tables_until",
]
