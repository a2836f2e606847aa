"""Steady-state detection of a series: where its steady part starts and how precise its
mean is (pure functions of arrays).

The start of the steady part is found by the MSER-5 rule (White 1997; Hoad, Robinson &
Davies 2010): the series is cut into batches of 5 samples and the truncation point d is
the one that minimises the squared standard error of the mean of what remains,
s^2(d) / (n - d), searched over the first half of the series.  The mean's error is the
standard error from batch means (up to 10 contiguous batches), which accounts for the
correlation between neighbouring samples that a plain s / sqrt(n) ignores.

A run's adaptive steady stop (``motion.steady_error_fraction``) asks ``steady_error``;
the studies' analyses (``graindrag.studies.analysis``) use the same two rules.
"""

from __future__ import annotations

import math

import numpy as np


def batch_means_se(x: np.ndarray, max_batches: int = 10) -> float:
    """Standard error of the mean of a correlated series from contiguous batch means."""
    x = np.asarray(x, float)
    nb = max(2, min(max_batches, len(x) // 4))
    if len(x) < 2:
        return float("nan")
    if len(x) < 8:
        return float(x.std(ddof=1) / math.sqrt(len(x)))
    means = np.array([b.mean() for b in np.array_split(x, nb)])
    return float(means.std(ddof=1) / math.sqrt(nb))


def mser_start(x: np.ndarray, batch: int = 5) -> int:
    """MSER-5 truncation point (a sample index) within the first half of the series."""
    x = np.asarray(x, float)
    nb = len(x) // batch
    if nb < 4:
        return 0
    b = x[: nb * batch].reshape(nb, batch).mean(axis=1)
    best, best_d = math.inf, 0
    for d in range(nb // 2 + 1):
        rest = b[d:]
        stat = rest.var() / len(rest)
        if stat < best:
            best, best_d = stat, d
    return best_d * batch


def steady_error(series) -> tuple[float, bool]:
    """Batch-means error of the steady mean (after the MSER-5 start) relative to the mean,
    and whether the MSER start lies inside its search range (at its limit the series has
    not reached steady state)."""
    y = np.asarray(series, float)
    d = mser_start(y)
    tail = y[d:]
    if len(tail) < 8 or not np.isfinite(tail).all() or tail.mean() == 0:
        return math.inf, False
    limit = (len(y) // 5) // 2 * 5
    return float(batch_means_se(tail) / abs(tail.mean())), bool(d < limit or d == 0)
