"""Every interval and test of the validation layer, at one confidence level.

The Student-t interval of a mean and the Wilson interval of a proportion live in :mod:`salt_core.analysis` (a run's
own summary needs them, and salt_core imports nothing from here); this module gives them again beside the others,
so that a part takes all its statistics from one place. Where SciPy gives the same numbers, the tests compare them
with it (``tests/test_stats.py``): the Wilson interval with ``binomtest(k, n).proportion_ci("wilson")``, the mean
with ``ttest_1samp(...).confidence_interval()``, the median with ``quantile_test(...).confidence_interval()``. What
no library here has stays written out: Newcombe's intervals of a difference of proportions, independent and paired
(checked against Newcombe's own worked examples).
"""

from __future__ import annotations

import math

import numpy as np

from salt_core.analysis import mean_ci, wilson_interval

__all__ = ["CONFIDENCE", "mean_ci", "wilson_interval", "mean_interval", "median_interval", "newcombe_interval",
           "paired_newcombe_interval", "paired_cells", "family_level", "welch"]

#: the two-sided confidence of every interval of the report
CONFIDENCE = 0.95


def mean_interval(values, confidence: float = CONFIDENCE) -> tuple[float, float, float, int]:
    """(mean, lo, hi, n) of the finite values: Student-t interval of :func:`salt_core.analysis.mean_ci`."""
    mean, _, lo, hi, n = mean_ci(values, confidence)
    return mean, lo, hi, n


def median_interval(values, confidence: float = CONFIDENCE) -> tuple:
    """(median, lo, hi, n): the sample median and the distribution-free interval [x_(r), x_(n+1-r)] of the
    order statistics, r the largest rank with P(B <= r - 1) <= (1 - confidence)/2 for B ~ Binomial(n, 1/2)
    (coverage at least ``confidence``); NaN bounds when n is too small for any r >= 1, NaN for n = 0."""
    from scipy.stats import binom
    x = np.sort(np.asarray(values, dtype=float))
    n = len(x)
    if n == 0:
        return math.nan, math.nan, math.nan, 0
    alpha = 0.5 * (1.0 - confidence)
    r = int(np.searchsorted(binom.cdf(np.arange(n), n, 0.5), alpha, side="right"))   # ranks with cdf(r-1) <= alpha
    if r < 1:
        return float(np.median(x)), math.nan, math.nan, n
    return float(np.median(x)), float(x[r - 1]), float(x[n - r]), n


def newcombe_interval(k1: int, n1: int, k2: int, n2: int, confidence: float = CONFIDENCE):
    """Difference p1 - p2 of two proportions with Newcombe's hybrid score interval (Newcombe 1998, method 10).

    The interval combines the two Wilson intervals (l_i, u_i):
    ``d - sqrt((p1 - l1)^2 + (u2 - p2)^2)`` to ``d + sqrt((u1 - p1)^2 + (p2 - l2)^2)``. For paired samples (the same
    entries in two models) it is conservative.

    Returns
    -------
    d, lo, hi : float
        NaN when either n is 0.

    Examples
    --------
    >>> d, lo, hi = newcombe_interval(56, 70, 48, 80)     # Newcombe (1998), example (a)
    >>> round(d, 4), round(lo, 4), round(hi, 4)
    (0.2, 0.0524, 0.3339)
    """
    p1, l1, u1 = wilson_interval(k1, n1, confidence)
    p2, l2, u2 = wilson_interval(k2, n2, confidence)
    if n1 == 0 or n2 == 0:
        return math.nan, math.nan, math.nan
    d = p1 - p2
    return d, d - math.hypot(p1 - l1, u2 - p2), d + math.hypot(u1 - p1, p2 - l2)


def paired_newcombe_interval(a: int, b: int, c: int, d: int, confidence: float = CONFIDENCE):
    """Difference p1 - p2 of two proportions measured on the same items, with Newcombe's square-and-add interval
    for paired data (Newcombe 1998, Stat. Med. 17, 2635, method 10).

    ``a``: items positive in both; ``b``: positive in the first only; ``c``: in the second only; ``d``: in neither;
    p1 = (a + b)/n, p2 = (a + c)/n. The two Wilson intervals (l_i, u_i) are combined with the correlation of the
    pair, phi = max(ad - bc - n/2, 0) / sqrt((a+b)(c+d)(a+c)(b+d)) (a negative ad - bc is kept as it is):
    ``d - sqrt((p1-l1)^2 - 2 phi (p1-l1)(u2-p2) + (u2-p2)^2)`` to
    ``d + sqrt((u1-p1)^2 - 2 phi (u1-p1)(p2-l2) + (p2-l2)^2)``. Items that agree narrow it: with phi = 0 it is
    :func:`newcombe_interval` of the two margins.

    Returns
    -------
    d, lo, hi : float
        NaN when there is no item.

    Examples
    --------
    >>> d, lo, hi = paired_newcombe_interval(36, 12, 2, 0)     # Newcombe (1998), paired, example (a)
    >>> round(d, 4), round(lo, 4), round(hi, 4)
    (0.2, 0.0569, 0.3404)
    """
    n = a + b + c + d
    p1, l1, u1 = wilson_interval(a + b, n, confidence)
    p2, l2, u2 = wilson_interval(a + c, n, confidence)
    if n == 0:
        return math.nan, math.nan, math.nan
    margins = (a + b) * (c + d) * (a + c) * (b + d)
    cross = a * d - b * c
    if margins == 0 or 0 <= cross <= n / 2:
        phi = 0.0
    else:
        phi = (cross - n / 2 if cross > 0 else cross) / math.sqrt(margins)
    diff = p1 - p2
    lo = diff - math.sqrt(max((p1 - l1) ** 2 - 2.0 * phi * (p1 - l1) * (u2 - p2) + (u2 - p2) ** 2, 0.0))
    hi = diff + math.sqrt(max((u1 - p1) ** 2 - 2.0 * phi * (u1 - p1) * (p2 - l2) + (p2 - l2) ** 2, 0.0))
    return diff, lo, hi


def paired_cells(pairs) -> tuple[int, int, int, int]:
    """(a, b, c, d) of :func:`paired_newcombe_interval` from (first, second) booleans, one pair per item."""
    pairs = [(bool(x), bool(y)) for x, y in pairs]
    return tuple(pairs.count(key) for key in ((True, True), (True, False), (False, True), (False, False)))


def family_level(family: int) -> float:
    """The confidence of each of ``family`` checks that hold together at CONFIDENCE (Bonferroni)."""
    return 1.0 - (1.0 - CONFIDENCE) / max(1, family)


def welch(a, b, alternative: str = "two-sided", confidence: float = CONFIDENCE):
    """Welch's t-test of mean(b) - mean(a): (difference, lo, hi, p); NaN where either sample has < 2 values."""
    from scipy.stats import ttest_ind
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    a, b = a[np.isfinite(a)], b[np.isfinite(b)]
    if len(a) < 2 or len(b) < 2:
        return math.nan, math.nan, math.nan, math.nan
    res = ttest_ind(b, a, equal_var=False, alternative=alternative)
    ci = ttest_ind(b, a, equal_var=False).confidence_interval(confidence)
    return float(b.mean() - a.mean()), float(ci.low), float(ci.high), float(res.pvalue)
