"""Summary statistics with 95% confidence intervals: Student-t for means, Wilson for proportions."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from statistics import NormalDist

import numpy as np

# two-sided 95% Student-t critical values for 1..30 degrees of freedom
_T95 = (12.706, 4.303, 3.182, 2.776, 2.571, 2.447, 2.365, 2.306, 2.262, 2.228, 2.201, 2.179, 2.160, 2.145, 2.131,
        2.120, 2.110, 2.101, 2.093, 2.086, 2.080, 2.074, 2.069, 2.064, 2.060, 2.056, 2.052, 2.048, 2.045, 2.042)
_Z95 = NormalDist().inv_cdf(0.975)


def t95(df: int) -> float:
    """Two-sided 95% critical value of Student's t (normal beyond 30 degrees of freedom, +-1.5%)."""
    if df < 1:
        return math.nan
    if df <= 30:
        return _T95[df - 1]
    return _Z95 + (_Z95**3 + _Z95) / (4 * df)  # Cornish-Fisher first term


@dataclass(frozen=True)
class Estimate:
    """A point estimate with its 95% interval ``[low, high]`` and the sample size."""

    value: float
    low: float
    high: float
    n: int

    def __str__(self) -> str:
        if self.n == 0 or math.isnan(self.value):
            return "n/a"
        return f"{self.value:.3g} [{self.low:.3g}, {self.high:.3g}]"


def mean_ci(values: Sequence[float]) -> Estimate:
    """Mean and its t interval, over the finite values (NaN/inf dropped)."""
    v = np.asarray([x for x in values if x is not None], dtype=float)
    v = v[np.isfinite(v)]
    n = len(v)
    if n == 0:
        return Estimate(math.nan, math.nan, math.nan, 0)
    m = float(v.mean())
    if n == 1:
        return Estimate(m, m, m, 1)
    half = t95(n - 1) * float(v.std(ddof=1)) / math.sqrt(n)
    return Estimate(m, m - half, m + half, n)


def proportion_ci(successes: int, n: int) -> Estimate:
    """Proportion with the Wilson score interval (sound at 0% and 100%)."""
    if n == 0:
        return Estimate(math.nan, math.nan, math.nan, 0)
    p = successes / n
    z = _Z95
    denom = 1 + z * z / n
    centre = (p + z * z / (2 * n)) / denom
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / denom
    return Estimate(p, max(0.0, centre - half), min(1.0, centre + half), n)
