"""numba's compiler for the lockstep's kernels, where numba is installed (the ``fast`` extra).

Every compiled kernel of the batched flights is plain Python on floats and arrays, compiled with
``numba.njit(cache=True)`` (numba's default floating point: no fast-math, no reassociation, so a kernel's
results equal its array path's to roundoff). Without numba :func:`jit` returns the function itself and
:data:`AVAILABLE` is False; the callers then take their numpy paths.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Literal, TypeVar

try:  # pragma: no cover - which branch runs depends on the environment
    import numba

    AVAILABLE = True
except ImportError:  # pragma: no cover
    numba = None  # type: ignore[assignment]
    AVAILABLE = False

F = TypeVar("F", bound=Callable[..., object])


def jit(fn: F, *, error_model: Literal["python", "numpy"] = "python") -> F:
    """``fn`` compiled with ``numba.njit(cache=True, error_model=...)``, or ``fn`` itself without numba.

    ``error_model="numpy"``: a division by zero gives inf or nan, as in the arrays, never an exception.
    """
    if numba is None:  # pragma: no cover
        return fn
    return numba.njit(cache=True, error_model=error_model)(fn)  # type: ignore[return-value]


__all__ = ["AVAILABLE", "jit"]
