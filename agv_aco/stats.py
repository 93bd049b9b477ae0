"""Summary statistics with 95% confidence intervals: Student-t for means, Wilson for proportions.

Every interval lies inside the range its quantity can take, by construction: a Wilson interval inside
[0, 1] always; a mean's t interval is clipped to the quantity's ``support`` (``(0, inf)`` for counts,
lengths, times), which never lowers its coverage (the true mean lies inside the support, so clipping
removes only values it cannot take). A mean collision count of 1.6 over two runs had the t interval
[-0.07, 3.27]; clipped to the support it reads [0, 3.27].
"""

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


#: the support of a non-negative quantity (counts, lengths, durations, clearances)
NONNEGATIVE = (0.0, math.inf)


def mean_ci(values: Sequence[float], support: tuple[float, float] = (-math.inf, math.inf)) -> Estimate:
    """Mean and its t interval, over the finite values (NaN/inf dropped), clipped to ``support``.

    ``support`` is the range the quantity can take (e.g. :data:`NONNEGATIVE`); a value outside it is
    a ValueError. Clipping keeps the interval's coverage: the true mean lies inside the support.
    """
    lo_s, hi_s = float(support[0]), float(support[1])
    if not lo_s <= hi_s:
        raise ValueError(f"support must be a (low, high) pair with low <= high, got {support!r}")
    v = np.asarray([x for x in values if x is not None], dtype=float)
    v = v[np.isfinite(v)]
    n = len(v)
    if n == 0:
        return Estimate(math.nan, math.nan, math.nan, 0)
    if v.min() < lo_s or v.max() > hi_s:
        raise ValueError(f"values outside the support {support!r}: min {v.min():g}, max {v.max():g}")
    m = float(v.mean())
    if n == 1:
        return Estimate(m, m, m, 1)
    half = t95(n - 1) * float(v.std(ddof=1)) / math.sqrt(n)
    return Estimate(m, max(lo_s, m - half), min(hi_s, m + half), n)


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
