"""On-disk cache of the radars' horizon tables: a second plan, flight or campaign on a world starts at once.

A table is stored as one ``.npy`` file named by its key (:meth:`radarfly.world.HorizonTable.cache_key`: a
hash of the terrain's :attr:`~radarfly.world.Terrain.fingerprint`, the antenna position, the table's layout
and :data:`TABLE_FORMAT`), under :func:`cache_dir`:

- ``$RADARFLY_CACHE_DIR`` when set (``off``, ``0``, ``none`` or the empty string: no cache at all);
- else ``$XDG_CACHE_HOME/radarfly``, else ``~/.cache/radarfly``;

with a ``horizon/`` subdirectory. Writers write a temporary file in the same directory and rename it into
place (atomic on POSIX), so concurrent writers of the same key (two processes of a campaign) never leave a
partial file; a reader sees the old file, the new one, or none. A file that is unreadable or of the wrong
shape counts as a miss and is rebuilt. The cache is an optimisation only: any I/O error is ignored.

Besides the tables, a world's tables stacked as the validity checker reads them (all its radars' slopes,
then their envelopes: :mod:`radarfly.world.table_stack`) are stored as one flat ``stack-<key>.npy``
(:func:`store_stacked`), and read back memory-mapped (:func:`load_stacked`): a warm start then reads only
the pages its queries touch, instead of every table (868 MB on the theatre) and a copy of them.
"""

from __future__ import annotations

import os
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import Any, BinaryIO

import numpy as np

#: Environment variable naming the cache directory, or ``off`` to disable the cache.
CACHE_ENV = "RADARFLY_CACHE_DIR"

#: Bumped whenever the table's contents for a given key would change (algorithm, resolution rule).
TABLE_FORMAT = 1

_OFF = {"off", "0", "none", "false", "no", ""}


def cache_dir() -> Path | None:
    """Directory of the horizon-table cache, or None when disabled (``RADARFLY_CACHE_DIR=off``)."""
    value = os.environ.get(CACHE_ENV)
    if value is not None:
        return None if value.strip().lower() in _OFF else Path(value).expanduser() / "horizon"
    xdg = os.environ.get("XDG_CACHE_HOME")
    base = Path(xdg).expanduser() if xdg else Path.home() / ".cache"
    return base / "radarfly" / "horizon"


def _path(key: str) -> Path | None:
    root = cache_dir()
    return None if root is None else root / f"{key}.npy"


def load(key: str, shape: tuple[int, ...]) -> np.ndarray | None:
    """The cached float64 array of ``key`` if present, readable and of ``shape``; else None.

    Read into memory, not mapped: a mapping holds a file descriptor for its life, and a world of thousands
    of radars would exhaust a common limit of 1,024 (the one stacked file per world is mapped instead).
    """
    path = _path(key)
    if path is None or not path.is_file():
        return None
    try:
        arr = np.load(path, allow_pickle=False)
    except (OSError, ValueError, EOFError):
        return None
    if arr.shape != tuple(shape) or arr.dtype != np.float64:
        return None
    return arr


def load_stacked(key: str, size: int) -> np.ndarray | None:
    """The stacked file of ``key``, memory-mapped read-only, if present and of ``size`` float64; else None."""
    path = _path(f"stack-{key}")
    if path is None or not path.is_file():
        return None
    try:
        arr = np.load(path, mmap_mode="r", allow_pickle=False)
    except (OSError, ValueError, EOFError):
        return None
    if arr.shape != (size,) or arr.dtype != np.float64:
        return None
    return np.asarray(arr)  # a plain ndarray view of the mapping (the memmap subclass slows indexing)


def store_stacked(key: str, parts: list[np.ndarray]) -> bool:
    """Write the 1-D float64 ``parts`` one after the other as the stacked file of ``key`` (no joined copy)."""
    path = _path(f"stack-{key}")
    if path is None:
        return False
    header = {"descr": "<f8", "fortran_order": False, "shape": (sum(p.size for p in parts),)}
    return _write(path, lambda f: _write_parts(f, header, parts))


def _write_parts(f: BinaryIO, header: dict[str, Any], parts: list[np.ndarray]) -> None:
    np.lib.format.write_array_header_1_0(f, header)
    for p in parts:
        np.ascontiguousarray(p, dtype="<f8").tofile(f)


def store(key: str, arr: np.ndarray) -> bool:
    """Write ``arr`` under ``key`` (temporary file + rename); False when the cache is off or unwritable."""
    path = _path(key)
    if path is None:
        return False
    return _write(path, lambda f: np.save(f, np.ascontiguousarray(arr, dtype=np.float64), allow_pickle=False))


def _write(path: Path, write: Callable[[BinaryIO], None]) -> bool:
    """``write(file)`` into a temporary file next to ``path``, then rename it into place; False on OSError."""
    tmp = None
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=f".{path.stem}.", suffix=".tmp", dir=path.parent)
        with os.fdopen(fd, "wb") as f:
            write(f)
        os.replace(tmp, path)
        return True
    except OSError:
        if tmp is not None:
            try:
                os.unlink(tmp)
            except OSError:
                pass
        return False


__all__ = ["CACHE_ENV", "TABLE_FORMAT", "cache_dir", "load", "load_stacked", "store", "store_stacked"]
