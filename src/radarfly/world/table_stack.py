"""The radars' horizon tables stacked into the flat arrays the validity checker indexes, cached on disk.

:func:`stack_tables` lays the tables of a world's radars end to end (one ``slope`` array, the per-radar
envelopes of the slope over the azimuths, offsets and shapes): the layout
:class:`radarfly.planning.validity.ValidityChecker` gathers from in one operation. The stacked slopes and
envelopes are stored in the disk cache as one file (:func:`radarfly.world.table_cache.store_stacked`),
keyed by the radars' table keys, and a warm start maps that file read-only
(:func:`~radarfly.world.table_cache.load_stacked`) instead of reading every table and stacking them again:
a query reads only the pages it touches (docs/world.md, "The stacked tables").
"""

from __future__ import annotations

import hashlib
import time
import weakref
from typing import TYPE_CHECKING

import numpy as np

from radarfly.world import table_cache
from radarfly.world.table_build import TableBuildStats

if TYPE_CHECKING:
    from radarfly.world.horizon import HorizonTable
    from radarfly.world.world import World

#: Stacked tables per world and set of reaching radars (dropped with the world).
_STACKED: weakref.WeakKeyDictionary[World, dict[tuple[int, ...], dict[str, np.ndarray]]] = (
    weakref.WeakKeyDictionary()
)

#: The placeholder of a radar that cannot reach the bounds: a 2 x 2 table of slope -inf (it sees all).
_PLACEHOLDER_SHAPE = (2, 2)

#: Stacked slopes smaller than this (bytes) are neither stored as a stacked file nor looked for: reading
#: their tables and stacking them again takes well under 0.1 s, while writing the file cost the replanner
#: ~25 ms per new picture (each replan's radars are another key) and filled the cache with one file per
#: picture. The theatre's 868 MB are far above it, the 20 km / 100-radar world's 45 MB above it too.
STACK_FILE_MIN_BYTES = 32 * 2**20


def stack_tables(world: World, extra: float) -> tuple[dict[str, np.ndarray], TableBuildStats]:
    """Concatenate the radars' horizon tables, with per-radar shape, spacing and antenna arrays.

    The layout :class:`radarfly.planning.validity.ValidityChecker` indexes (its kernel's one gather).

    Only the radars reaching the bounds (:meth:`World.radars_reaching`, ``extra`` m beyond the coverage
    radius) have their tables built (from the disk cache, else in parallel: :meth:`World.prepare_tables`).
    Each other radar gets a 2 x 2 table of slope -inf, i.e. it sees everything: it can only be asked
    about points outside the bounds (which are invalid anyway), and there the answer errs towards
    *seen*, the safe side.

    The stacked slopes and envelopes come from the disk cache's stacked file when it is there (memory-
    mapped: nothing is read until a query needs it), else from the tables, and are then stored as that
    file (only when they are at least :data:`STACK_FILE_MIN_BYTES`). Either way the arrays are the same,
    bit for bit (tested).
    """
    horizons: list[HorizonTable] = []
    for r in world.radars:
        if r.horizon is None:
            raise ValueError("the world's radars must be bound to its terrain (World binds them)")
        horizons.append(r.horizon)
    reaching = set(world.radars_reaching(extra).tolist())
    key = tuple(sorted(reaching))
    known = _STACKED.setdefault(world, {})
    if key in known:  # a second checker on the same world (the planner makes two): no second copy
        return known[key], world.prepare_tables(extra=extra)
    t0 = time.perf_counter()
    shapes = np.array(
        [h.shape if k in reaching else _PLACEHOLDER_SHAPE for k, h in enumerate(horizons)],
        dtype=np.intp,
    ).reshape(-1, 2)
    sizes = shapes[:, 0] * shapes[:, 1]
    n_slope, n_env = int(sizes.sum()), int(shapes[:, 1].sum())
    stored = 8 * n_slope >= STACK_FILE_MIN_BYTES
    skey = _stack_key(horizons, reaching) if stored else ""
    flat = table_cache.load_stacked(skey, n_slope + 2 * n_env) if stored else None
    if flat is not None:
        in_memory = sum(horizons[k].is_built for k in reaching)
        slope = flat[:n_slope]
        env_max, env_min = flat[n_slope : n_slope + n_env].copy(), flat[n_slope + n_env :].copy()
        stats = TableBuildStats(
            tables=len(reaching),
            in_memory=in_memory,
            from_cache=len(reaching) - in_memory,
            computed=0,
            samples=0,
            workers=1,
            seconds=0.0,
        )
    else:
        stats = world.prepare_tables(extra=extra)
        placeholder = np.full(_PLACEHOLDER_SHAPE, -np.inf)
        slopes = [h.slope if k in reaching else placeholder for k, h in enumerate(horizons)]
        env_max = np.concatenate([s.max(axis=0) for s in slopes])
        env_min = np.concatenate([s.min(axis=0) for s in slopes])
        slope = np.concatenate([s.ravel() for s in slopes])
        if stored:
            table_cache.store_stacked(skey, [slope, env_max, env_min])
    steps = [h.range_step if k in reaching else 1.0 for k, h in enumerate(horizons)]
    antennas = np.array([r.antenna for r in world.radars], dtype=float).reshape(-1, 3)
    tables = {
        "env_max": env_max,
        "env_min": env_min,
        "env_offset": np.cumsum(shapes[:, 1]) - shapes[:, 1],
        "slope": slope,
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
    for k in reaching:
        o, (n_az, n_r) = int(tables["offset"][k]), shapes[k]
        horizons[k].set_slope(slope[o : o + n_az * n_r].reshape(n_az, n_r))
    if flat is not None:
        stats = _with_seconds(stats, time.perf_counter() - t0)
    known[key] = tables
    return tables, stats


def _stack_key(horizons: list[HorizonTable], reaching: set[int]) -> str:
    """Key of the stacked file: the table key of each reaching radar, a placeholder mark for the others."""
    h = hashlib.blake2b(f"stack-v{table_cache.TABLE_FORMAT}".encode(), digest_size=20)
    for k, table in enumerate(horizons):
        h.update(table.cache_key.encode() if k in reaching else b"-")
        h.update(b";")
    return h.hexdigest()


def _with_seconds(stats: TableBuildStats, seconds: float) -> TableBuildStats:
    return TableBuildStats(**{**stats.__dict__, "seconds": seconds})


__all__ = ["STACK_FILE_MIN_BYTES", "stack_tables"]
