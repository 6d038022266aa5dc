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

from salt_core.analysis import mean_ci, wilson_bounds, wilson_interval

__all__ = ["CONFIDENCE", "mean_ci", "wilson_interval", "mean_interval", "median_interval", "newcombe_interval",
           "paired_newcombe_interval", "paired_cells", "family_level", "welch", "VERDICTS", "entries_to_decide",
           "proportion_verdict", "proportion_entries", "difference_verdict", "difference_entries",
           "median_below_verdict", "median_below_entries"]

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
    x = np.sort(np.asarray(values, dtype=float))
    n = len(x)
    if n == 0:
        return math.nan, math.nan, math.nan, 0
    r = _median_rank(n, confidence)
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


# -- three-valued verdicts ----------------------------------------------------------------------------------------
#
# A check of a sample is "pass" or "fail" only when its interval says so; a sample too small to tell is
# "undecided", with the number of entries that would decide it if the observed proportion or spread held.

#: a check's verdict: True passes, False fails, None is undecided (comparisons.sections.Check.passed)
VERDICTS = {True: "pass", False: "fail", None: "undecided"}
#: the largest sample :func:`entries_to_decide` looks at
DECIDE_LIMIT = 10 ** 7


def entries_to_decide(verdict_at, n: int, limit: int = DECIDE_LIMIT):
    """The smallest sample size m > n with ``verdict_at(m)`` not None (the verdict of a sample of m entries with
    the observed proportion or spread), or None when no m up to ``limit`` decides. Assumes that once decided, a
    larger sample stays decided (true of every interval here: they only narrow)."""
    hi = max(1, n)
    while verdict_at(hi) is None or hi <= n:
        if hi >= limit:
            return None
        hi = min(2 * hi, limit)
    lo = n          # undecided at lo (or lo is the given n), decided at hi
    while hi - lo > 1:
        mid = (lo + hi) // 2
        if verdict_at(mid) is None:
            lo = mid
        else:
            hi = mid
    return hi


def proportion_verdict(k: int, n: int, at_least: float, lower_at_least: float, confidence: float = CONFIDENCE):
    """Whether a proportion k/n is at least ``at_least`` with the Wilson interval's lower end at least
    ``lower_at_least`` (True), is below ``at_least`` with confidence (False: the interval's upper end is below
    it), or cannot tell yet (None); n = 0 is None."""
    return _proportion_verdict(k / n, n, at_least, lower_at_least, confidence) if n else None


def proportion_entries(k: int, n: int, at_least: float, lower_at_least: float, confidence: float = CONFIDENCE):
    """:func:`entries_to_decide` of :func:`proportion_verdict` with the observed proportion k/n held (None for
    n = 0, or when no sample decides: k/n exactly at ``at_least`` below ``lower_at_least``)."""
    if n == 0:
        return None
    return entries_to_decide(lambda m: _proportion_verdict(k / n, m, at_least, lower_at_least, confidence), n)


def _proportion_verdict(p: float, n: float, at_least: float, lower_at_least: float, confidence: float):
    _, lo, hi = wilson_bounds(p, n, confidence)
    if p >= at_least and lo >= lower_at_least:
        return True
    if hi < at_least:
        return False
    return None


def difference_verdict(d: float, lo: float, hi: float, half_width: float | None = None):
    """A difference that should be 0: False when its interval [lo, hi] excludes 0 (the samples differ), True when
    it holds 0 and (with ``half_width``) lies within ±half_width of d, None when it holds 0 but is wider (the
    sample cannot tell a difference of that size from none), or when there is no interval (NaN)."""
    if not (math.isfinite(lo) and math.isfinite(hi)):
        return None
    if not lo <= 0.0 <= hi:
        return False
    if half_width is not None and max(d - lo, hi - d) > half_width:
        return None
    return True


def difference_entries(d: float, lo: float, hi: float, n: int, half_width: float):
    """The entries that would narrow an interval of ``n`` entries to ±half_width (its width shrinking as 1/sqrt n)
    at the observed spread; None when there is no interval."""
    wide = max(d - lo, hi - d)
    if not (n and math.isfinite(wide)):
        return None
    return max(n + 1, math.ceil(n * (wide / half_width) ** 2))


def median_below_verdict(exceed: int, n: int, confidence: float = CONFIDENCE):
    """Whether the median of n values lies below a limit, ``exceed`` of them at or above it: True when the
    distribution-free interval of :func:`median_interval` lies below it (at most r - 1 values at or above), False
    when it lies at or above it (at most r - 1 below), None otherwise, and for n < 6 at 95 %, where that interval
    is unbounded."""
    return _median_verdict(exceed, n - exceed, n, confidence) if n else None


def median_below_entries(exceed: int, n: int, confidence: float = CONFIDENCE):
    """:func:`entries_to_decide` of :func:`median_below_verdict` with the observed share of values at or above the
    limit held (None when no sample decides: half of them at or above)."""
    q = exceed / n if n else 0.0
    return entries_to_decide(lambda m: _median_verdict(q * m, (1.0 - q) * m, m, confidence), n)


def _median_verdict(above: float, below: float, n: int, confidence: float):
    """The verdict of n values, ``above`` of them at or above the limit and ``below`` below it (counts, or the
    shares of a larger sample)."""
    r = _median_rank(n, confidence)
    if r < 1:
        return None
    if above <= r - 1:
        return True
    if below <= r - 1:
        return False
    return None


def _median_rank(n: int, confidence: float) -> int:
    """r of :func:`median_interval`: the number of ranks j in [0, n) with P(B <= j) <= (1 - confidence)/2,
    B ~ Binomial(n, 1/2)."""
    from scipy.stats import binom
    alpha = 0.5 * (1.0 - confidence)
    j = int(binom.ppf(alpha, n, 0.5))     # the smallest j with P(B <= j) >= alpha
    while j >= 0 and binom.cdf(j, n, 0.5) > alpha:
        j -= 1
    while j + 1 < n and binom.cdf(j + 1, n, 0.5) <= alpha:
        j += 1
    return j + 1
