"""Means with 95 % bootstrap intervals (percentile bootstrap, seeded numpy Generator).

The interval of the mean of ``x`` is the ``(alpha/2, 1 - alpha/2)`` percentiles of the means of
``resamples`` resamples of ``x`` with replacement, drawn by ``numpy.random.default_rng(seed)``; for a seed
the interval is the same on every run. For normal data it approaches the t interval
``mean +- t_{n-1} s / sqrt(n)`` (the percentile bootstrap is slightly narrower at small n: it uses the
resampling variance ``(n-1)/n s^2`` and normal quantiles; ``tests/test_tuning.py`` checks both).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: Bootstrap resamples per interval.
RESAMPLES = 2000
#: Seed of the resampling.
BOOTSTRAP_SEED = 12


@dataclass(frozen=True)
class Interval:
    """A mean and its bootstrap interval."""

    mean: float
    """Sample mean."""
    lo: float
    """Lower end of the interval."""
    hi: float
    """Upper end of the interval."""
    n: int
    """Sample size."""

    def __str__(self) -> str:
        return f"{self.mean:.4g} [{self.lo:.4g}, {self.hi:.4g}]"


def bootstrap_ci(
    x: np.ndarray | list[float],
    *,
    level: float = 0.95,
    resamples: int = RESAMPLES,
    seed: int = BOOTSTRAP_SEED,
) -> Interval:
    """The mean of ``x`` and its percentile-bootstrap interval at ``level`` (non-finite values dropped)."""
    a = np.asarray(x, dtype=float)
    a = a[np.isfinite(a)]
    if a.size == 0:
        return Interval(float("nan"), float("nan"), float("nan"), 0)
    rng = np.random.default_rng(seed)
    idx = rng.integers(0, a.size, size=(int(resamples), a.size))
    means = a[idx].mean(axis=1)
    alpha = 1.0 - level
    lo, hi = np.quantile(means, [0.5 * alpha, 1.0 - 0.5 * alpha])
    return Interval(float(a.mean()), float(lo), float(hi), int(a.size))


__all__ = ["BOOTSTRAP_SEED", "RESAMPLES", "Interval", "bootstrap_ci"]
