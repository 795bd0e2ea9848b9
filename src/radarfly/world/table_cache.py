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
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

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
    """The cached float64 array of ``key`` if present, readable and of ``shape``; else None."""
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


def store(key: str, arr: np.ndarray) -> bool:
    """Write ``arr`` under ``key`` (temporary file + rename); False when the cache is off or unwritable."""
    path = _path(key)
    if path is None:
        return False
    tmp = None
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=f".{key}.", suffix=".tmp", dir=path.parent)
        with os.fdopen(fd, "wb") as f:
            np.save(f, np.ascontiguousarray(arr, dtype=np.float64), allow_pickle=False)
        os.replace(tmp, path)
        return True
    except OSError:
        if tmp is not None:
            try:
                os.unlink(tmp)
            except OSError:
                pass
        return False


__all__ = ["CACHE_ENV", "TABLE_FORMAT", "cache_dir", "load", "store"]
