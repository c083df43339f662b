"""Statistics of a sweep: shares with Wilson intervals, medians with bootstrap intervals, paired
tests between conditions on the same robots.

Everything here is plain NumPy/SciPy on lists of numbers; a sweep's rows are reduced to those
lists by :mod:`bodyimage.experiments.sweep`.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from scipy import stats

from bodyimage.exceptions import InvalidInputError

#: Two-sided 95 % intervals.
CONFIDENCE = 0.95
#: Bootstrap resamples for a median's interval (a fixed seed: the same data, the same interval).
BOOTSTRAP_RESAMPLES = 4000
BOOTSTRAP_SEED = 20240601


def wilson_interval(successes: int, n: int, confidence: float = CONFIDENCE) -> tuple[float, float]:
    """Wilson score interval of a share ``successes / n`` (Wilson 1927; Newcombe 1998's method 3).

    Unlike the normal approximation it stays within [0, 1] and is not degenerate at 0 or n.
    """
    if n <= 0 or not 0 <= successes <= n:
        raise InvalidInputError(
            f"A share needs 0 <= successes <= n and n >= 1; got {successes}/{n}."
        )
    z = float(stats.norm.ppf(0.5 + confidence / 2.0))
    p = successes / n
    denom = 1.0 + z * z / n
    centre = (p + z * z / (2 * n)) / denom
    half = z * np.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / denom
    low, high = max(0.0, centre - half), min(1.0, centre + half)
    return float(min(low, p)), float(max(high, p))  # the share itself is always inside


def bootstrap_median_interval(
    values: Sequence[float],
    confidence: float = CONFIDENCE,
    resamples: int = BOOTSTRAP_RESAMPLES,
    seed: int = BOOTSTRAP_SEED,
) -> tuple[float, float, float]:
    """(median, low, high): the median and its percentile-bootstrap interval.

    With fewer than 2 values the interval is the value itself.
    """
    x = np.asarray([v for v in values if v is not None and np.isfinite(v)], dtype=float)
    if x.size == 0:
        raise InvalidInputError("A median needs at least one finite value.")
    median = float(np.median(x))
    if x.size < 2:
        return median, median, median
    rng = np.random.default_rng(seed)
    meds = np.median(x[rng.integers(0, x.size, size=(resamples, x.size))], axis=1)
    alpha = (1.0 - confidence) / 2.0
    low, high = np.quantile(meds, [alpha, 1.0 - alpha])
    return median, float(low), float(high)


def paired_difference(a: Sequence[float], b: Sequence[float]) -> dict[str, float | int | None]:
    """Paired comparison of two conditions on the same robots (``a[i]`` and ``b[i]`` from robot i).

    Returns the median of ``b − a`` with its bootstrap interval and the two-sided Wilcoxon
    signed-rank test's p-value (None when fewer than 2 pairs differ: no test is possible).
    Pairs with a missing value on either side are dropped.
    """
    pairs = [
        (x, y)
        for x, y in zip(a, b, strict=True)
        if x is not None and y is not None and np.isfinite(x) and np.isfinite(y)
    ]
    if not pairs:
        return {"pairs": 0, "median_difference": None, "low": None, "high": None, "p_value": None}
    d = np.array([y - x for x, y in pairs], dtype=float)
    median, low, high = bootstrap_median_interval(d)
    p = None
    if np.count_nonzero(d) >= 2:
        p = float(stats.wilcoxon(d, zero_method="wilcox", alternative="two-sided").pvalue)
    return {
        "pairs": len(pairs),
        "median_difference": median,
        "low": low,
        "high": high,
        "p_value": p,
    }
