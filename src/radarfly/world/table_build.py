"""Building many horizon tables at once: from the disk cache, else in parallel over radars.

:func:`build_tables` fills the :attr:`~radarfly.world.HorizonTable.slope` of every table not yet in memory:
first from the disk cache (:mod:`radarfly.world.table_cache`), then by computing the rest, spread over
local processes (:func:`radarfly.parallel.process_map`) or a Dask cluster (``dask=`` an address such as
``"tcp://10.0.0.5:8786"`` or a ``distributed.Client``), and stores what it computed in the cache. Each table
is computed by :func:`~radarfly.world.horizon.compute_slope`, vectorised over blocks of rays, so the result
is the same whichever way it is built (tested).

Local processes (docs/world.md, "Building the tables in parallel"): the terrain is shipped once per worker
(the pool's initializer), the tables are dealt out largest first in :data:`TASKS_PER_WORKER` groups of about
equal cost (rays x range bins) per worker, so a worker that finishes early takes the next group, and each
worker writes its slopes straight into one shared-memory block and stores them in the disk cache itself:
nothing but a few bytes per task goes back through the pool's pipes (pickling 45 MB of tables back had
cost as much as the building). On a Dask cluster the terrain is scattered to every worker once and one
group per worker thread comes back through the scheduler.
"""

from __future__ import annotations

import mmap
import multiprocessing
import os
import socket
import time
import weakref
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass
from multiprocessing import shared_memory
from typing import Any

import numpy as np

from radarfly.errors import ScenarioError
from radarfly.parallel import process_map
from radarfly.world import table_cache
from radarfly.world.horizon import HorizonTable, compute_slope
from radarfly.world.terrain import Terrain

#: Below this many samples (rays x range bins) in all the tables to compute, local building stays in this
#: process: starting worker processes costs more than it saves (about 0.1 s of samples on 2 cores).
PARALLEL_MIN_SAMPLES = 2_000_000
#: Groups of tables per worker (of about equal cost, taken as workers free up): the last to finish is
#: at most about 1/16 of a worker's share behind the others.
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


def build_tables(
    tables: Sequence[HorizonTable], *, workers: int | None = None, dask: Any = None
) -> TableBuildStats:
    """Make every table's slope available in memory: cached ones loaded, the others computed and cached.

    Parameters
    ----------
    tables
        Horizon tables, typically of the radars that can reach the mission volume
        (:meth:`radarfly.world.World.prepare_tables`).
    workers
        Local processes; None: all cores (``os.cpu_count()``) when there are at least
        :data:`PARALLEL_MIN_SAMPLES` samples to compute, else 1 (this process).
    dask
        None, a Dask scheduler address, or a ``distributed.Client``: compute on that cluster instead
        (:data:`TASKS_PER_WORKER` groups per worker thread, the terrain scattered to every worker once).
        None with ``workers`` None inside a :func:`tables_on_dask` block: that block's cluster.
    """
    t0 = time.perf_counter()
    todo: list[HorizonTable] = []
    in_memory = from_cache = 0
    for t in tables:
        if t.is_built:
            in_memory += 1
            continue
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
    for terrain, group in _by_terrain(todo):
        stored = False
        if dask is not None:
            slopes, used = _compute_dask(terrain, group, dask, cpu)
        else:
            n = workers if workers is not None else (os.cpu_count() or 1)
            if workers is None and samples < PARALLEL_MIN_SAMPLES:
                n = 1
            n = max(1, min(n, len(group)))
            slopes, stored = _compute_local(terrain, group, n, cpu)
            used = max(used, n)
        for t, s in zip(group, slopes, strict=True):
            t.set_slope(s)
            if not stored:
                table_cache.store(t.cache_key, s)
    return TableBuildStats(
        tables=len(tables),
        in_memory=in_memory,
        from_cache=from_cache,
        computed=len(todo),
        samples=samples,
        workers=used,
        seconds=time.perf_counter() - t0,
        worker_cpu_s=tuple(cpu.values()),
    )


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
    terrain: Terrain, group: list[HorizonTable], n: int, cpu: dict[str, float]
) -> tuple[list[np.ndarray], bool]:
    """The group's slopes on ``n`` local processes (module docstring); and whether they are cached already.

    ``cpu`` accumulates the CPU seconds each process spent computing. The shared block is an anonymous
    shared mapping inherited by the forked workers (the slopes are views of it: nothing is copied), or a
    named shared-memory block under another start method (copied out, then removed).
    """
    if n <= 1:
        c0 = time.process_time()
        slopes = _compute_group_on(_specs(group, range(len(group))), terrain)
        cpu[_process_key()] = cpu.get(_process_key(), 0.0) + time.process_time() - c0
        return slopes, False
    sizes = [t.shape[0] * t.shape[1] for t in group]
    offsets = np.cumsum([0, *sizes[:-1]]).tolist()
    nbytes = 8 * max(1, sum(sizes))
    fork = multiprocessing.get_start_method() == "fork"
    shm = None if fork else shared_memory.SharedMemory(create=True, size=nbytes)
    block: Any = mmap.mmap(-1, nbytes) if shm is None else shm.buf
    try:
        specs = _specs(group, range(len(group)))
        tasks = [
            [(offsets[i], group[i].cache_key, specs[i]) for i in idx]
            for idx in _balanced(sizes, min(len(group), n * TASKS_PER_WORKER))
        ]
        # under fork the mapping itself is inherited (initargs are not pickled then); else its name
        state = (terrain, block if shm is None else shm.name)
        for seconds, proc in process_map(
            _compute_into, tasks, workers=n, initializer=_set_worker_state, initargs=state
        ):
            cpu[proc] = cpu.get(proc, 0.0) + seconds
        flat = np.frombuffer(block, dtype=float, count=sum(sizes))
        if shm is not None:
            flat = flat.copy()
    finally:
        if shm is not None:
            del block
            shm.close()
            shm.unlink()
    return [flat[o : o + s].reshape(t.shape) for o, s, t in zip(offsets, sizes, group, strict=True)], True


#: A worker process's terrain and shared output block, set once by :func:`_set_worker_state`.
_WORKER: dict[str, Any] = {}


def _set_worker_state(terrain: Terrain, block: Any) -> None:
    """Worker initializer: keep the terrain and the output block (a mapping, or a block's name)."""
    if isinstance(block, str):  # a named block: attach for this worker's life
        _WORKER["shm"] = shared_memory.SharedMemory(name=block)
        block = _WORKER["shm"].buf
    _WORKER.update(terrain=terrain, block=block)


def _compute_into(items: list[tuple[int, str, _Spec]]) -> tuple[float, str]:
    """Worker: compute tables straight into the shared block, store them in the disk cache; CPU s, process."""
    c0 = time.process_time()
    for offset, key, (a, az, r, lw) in items:
        out = np.ndarray((len(az), len(r)), dtype=float, buffer=_WORKER["block"], offset=8 * offset)
        table_cache.store(key, compute_slope(_WORKER["terrain"], a, az, r, lw, out=out))
    return time.process_time() - c0, _process_key()


def _compute_dask(
    terrain: Terrain, group: list[HorizonTable], dask: Any, cpu: dict[str, float]
) -> tuple[list[np.ndarray], int]:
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
        return [s for s in out if s is not None], min(threads, len(parts))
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
_DASK_STACK: list[Any] = []


def connect_dask(address: str) -> Any:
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
def tables_on_dask(address: str | None) -> Iterator[Any]:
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


#: Stacked tables per world and set of reaching radars (dropped with the world).
_STACKED: weakref.WeakKeyDictionary[Any, dict[tuple[int, ...], dict[str, np.ndarray]]] = (
    weakref.WeakKeyDictionary()
)


def stack_tables(world: Any, extra: float) -> tuple[dict[str, np.ndarray], TableBuildStats]:
    """Concatenate the radars' horizon tables, with per-radar shape, spacing and antenna arrays.

    The layout :class:`radarfly.planning.validity.ValidityChecker` indexes (its kernel's one gather).

    Only the radars reaching the bounds (:meth:`World.radars_reaching`, ``extra`` m beyond the coverage
    radius) have their tables built (from the disk cache, else in parallel: :meth:`World.prepare_tables`).
    Each other radar gets a 2 x 2 table of slope -inf, i.e. it sees everything: it can only be asked
    about points outside the bounds (which are invalid anyway), and there the answer errs towards
    *seen*, the safe side.
    """
    for r in world.radars:
        if r.horizon is None:
            raise ValueError("the world's radars must be bound to its terrain (World binds them)")
    stats = world.prepare_tables(extra=extra)
    reaching = set(world.radars_reaching(extra).tolist())
    key = tuple(sorted(reaching))
    known = _STACKED.setdefault(world, {})
    if key in known:  # a second checker on the same world (the planner makes two): no second copy
        return known[key], stats
    placeholder = np.full((2, 2), -np.inf)
    slopes, steps = [], []
    for k, r in enumerate(world.radars):
        assert r.horizon is not None
        slopes.append(r.horizon.slope if k in reaching else placeholder)
        steps.append(r.horizon.range_step if k in reaching else 1.0)
    shapes = np.array([s.shape for s in slopes], dtype=np.intp)
    sizes = shapes[:, 0] * shapes[:, 1]
    antennas = np.array([r.antenna for r in world.radars], dtype=float)
    tables = {
        "env_max": np.concatenate([s.max(axis=0) for s in slopes]),
        "env_min": np.concatenate([s.min(axis=0) for s in slopes]),
        "env_offset": np.cumsum(shapes[:, 1]) - shapes[:, 1],
        "slope": np.concatenate([s.ravel() for s in slopes]),
        "offset": np.cumsum(sizes) - sizes,
        "n_az_i": shapes[:, 0],
        "n_r_i": shapes[:, 1],
        "n_az": shapes[:, 0].astype(float),
        "n_r": shapes[:, 1].astype(float),
        "range_step": np.array(steps, dtype=float),
        "ax": antennas[:, 0].copy(),
        "ay": antennas[:, 1].copy(),
        "az_z": antennas[:, 2].copy(),
    }
    # The radars' tables become views of the stacked array: one copy of the tables in memory, not two.
    for k, r in enumerate(world.radars):
        if k in reaching and r.horizon is not None:
            o, (n_az, n_r) = int(tables["offset"][k]), shapes[k]
            r.horizon.set_slope(tables["slope"][o : o + n_az * n_r].reshape(n_az, n_r))
    known[key] = tables
    return tables, stats


__all__ = [
    "DASK_CONNECT_TIMEOUT_S",
    "PARALLEL_MIN_SAMPLES",
    "TASKS_PER_WORKER",
    "TableBuildStats",
    "build_tables",
    "connect_dask",
    "stack_tables",
    "tables_on_dask",
]
