"""The validation layer's statistics (comparisons.stats): against SciPy where it computes the same interval, against
the published worked examples where it does not, and at the edges (empty, all, none, too few to decide)."""

import math

import numpy as np
import pytest
import scipy.stats

from comparisons import stats


@pytest.mark.parametrize("k,n", [(0, 1), (1, 1), (0, 7), (3, 7), (7, 7), (12, 40), (270, 295), (1, 1000)])
@pytest.mark.parametrize("confidence", [0.9, 0.95, 0.99])
def test_wilson_is_scipys(k, n, confidence):
    p, lo, hi = stats.wilson_interval(k, n, confidence)
    ref = scipy.stats.binomtest(k, n).proportion_ci(confidence, method="wilson")
    assert p == k / n
    assert lo == pytest.approx(ref.low, abs=1e-15) and hi == pytest.approx(ref.high, abs=1e-15)


@pytest.mark.parametrize("values", [[1.0, 2.0, 3.0], [0.3, -1.2, 5.5, 2.0, 2.0, 7.1], list(np.linspace(0, 1, 50))])
def test_the_mean_interval_is_scipys(values):
    mean, lo, hi, n = stats.mean_interval(values)
    ref = scipy.stats.ttest_1samp(values, 0.0).confidence_interval(stats.CONFIDENCE)
    assert (mean, n) == (pytest.approx(np.mean(values), rel=1e-15), len(values))
    assert lo == pytest.approx(ref.low, rel=1e-12, abs=1e-15) and hi == pytest.approx(ref.high, rel=1e-12, abs=1e-15)


def test_the_mean_interval_leaves_out_non_finite_values_and_needs_two():
    assert stats.mean_interval([1.0, math.nan, 3.0, math.inf])[3] == 2
    mean, lo, hi, n = stats.mean_interval([2.0])
    assert (mean, n) == (2.0, 1) and math.isnan(lo) and math.isnan(hi)


@pytest.mark.parametrize("n", range(1, 31))
def test_the_median_interval_is_scipys_quantile_test(n):
    quantile_test = getattr(scipy.stats, "quantile_test", None)
    if quantile_test is None:
        pytest.skip("scipy.stats.quantile_test needs SciPy >= 1.12")
    x = np.random.default_rng(n).normal(size=n)
    median, lo, hi, count = stats.median_interval(x)
    ref = quantile_test(x, q=float(np.median(x)), p=0.5).confidence_interval(stats.CONFIDENCE)
    assert (median, count) == (float(np.median(x)), n)
    if math.isnan(lo):   # too few values for 95 %: SciPy leaves the bound open
        assert not (math.isfinite(ref.low) and math.isfinite(ref.high)), (n, ref)
    else:
        assert (lo, hi) == (ref.low, ref.high)


def test_the_median_interval_is_that_of_the_order_statistics():
    # n = 10, 95 %: P(B <= 1) = 11/1024 <= 0.025 < P(B <= 2) = 56/1024, so r = 2: [x_(2), x_(9)]
    assert stats.median_interval(list(range(10, 0, -1)), 0.95) == (5.5, 2.0, 9.0, 10)
    # n = 5: P(B <= 0) = 1/32 > 0.025, no interval at 95 % (one at 90 %: [x_(1), x_(5)])
    m, lo, hi, n = stats.median_interval([3.0, 1.0, 2.0, 5.0, 4.0], 0.95)
    assert (m, n) == (3.0, 5) and lo != lo and hi != hi
    assert stats.median_interval([3.0, 1.0, 2.0, 5.0, 4.0], 0.9) == (3.0, 1.0, 5.0, 5)
    assert stats.median_interval([], 0.95)[3] == 0


def test_the_median_interval_covers_at_least_its_confidence():
    # the order-statistic interval [x_(r), x_(n+1-r)] covers the median with the binomial probability 1 - 2 F(r-1)
    for n in range(6, 60):
        x = np.arange(n, dtype=float)
        _, lo, hi, _ = stats.median_interval(x)
        r = int(lo) + 1
        coverage = 1.0 - 2.0 * scipy.stats.binom.cdf(r - 1, n, 0.5)
        assert coverage >= stats.CONFIDENCE
        assert 1.0 - 2.0 * scipy.stats.binom.cdf(r, n, 0.5) < stats.CONFIDENCE   # and r is the largest such rank
    assert math.isnan(stats.median_interval([1.0, 2.0, 3.0, 4.0, 5.0])[1])   # 5 values cannot give 95 %


def test_newcombe_interval_matches_the_published_example():
    # Newcombe (1998), Stat. Med. 17, 873, example (a): 56/70 - 48/80, method 10 gives 0.0524 to 0.3339
    d, lo, hi = stats.newcombe_interval(56, 70, 48, 80)
    assert d == pytest.approx(0.2)
    assert lo == pytest.approx(0.0524, abs=5e-5)
    assert hi == pytest.approx(0.3339, abs=5e-5)


def test_newcombe_interval_of_equal_samples_contains_zero_and_of_opposite_ones_not():
    d, lo, hi = stats.newcombe_interval(5, 5, 5, 5)
    assert d == 0.0 and lo < 0.0 < hi
    d, lo, hi = stats.newcombe_interval(16, 16, 0, 16)
    assert d == 1.0 and lo > 0.0
    assert all(math.isnan(v) for v in stats.newcombe_interval(0, 0, 1, 2))


def test_paired_newcombe_interval_matches_the_published_example():
    # Newcombe (1998), Stat. Med. 17, 2635, example (a): 36 both, 12 and 2 discordant, 0 neither; method 10
    d, lo, hi = stats.paired_newcombe_interval(36, 12, 2, 0)
    assert d == pytest.approx(0.2)
    assert lo == pytest.approx(0.0569, abs=5e-5)
    assert hi == pytest.approx(0.3404, abs=5e-5)
    assert all(math.isnan(v) for v in stats.paired_newcombe_interval(0, 0, 0, 0))


def test_paired_newcombe_interval_without_correlation_is_the_unpaired_one_and_agreement_narrows_it():
    # ad - bc = 0: no correlation, so the margins' unpaired interval
    assert stats.paired_newcombe_interval(10, 10, 10, 10) == pytest.approx(stats.newcombe_interval(20, 40, 20, 40))
    # 100 entries, 6 discordant: the same margins, but the interval is several times narrower
    d, lo, hi = stats.paired_newcombe_interval(50, 4, 2, 44)
    d0, lo0, hi0 = stats.newcombe_interval(54, 100, 52, 100)
    assert d == pytest.approx(d0) and lo < d < hi
    assert hi - lo < 0.4 * (hi0 - lo0)


def test_paired_newcombe_interval_covers_the_true_difference_at_its_confidence():
    # paired verdicts of two models that agree on 90 % of the entries, p1 = 0.5, p2 = 0.45, 120 entries
    rng = np.random.default_rng(7)
    cells = np.array([0.425, 0.075, 0.025, 0.475])          # both, first only, second only, neither
    true_d = cells[1] - cells[2]
    counts = rng.multinomial(120, cells, size=2000)
    covered = [lo <= true_d <= hi for lo, hi in
               (stats.paired_newcombe_interval(*map(int, c))[1:] for c in counts)]
    assert 0.93 <= np.mean(covered) <= 0.975


def test_paired_cells_and_the_family_level():
    pairs = [(True, True)] * 4 + [(True, False)] * 2 + [(False, True)] + [(False, False)] * 3
    assert stats.paired_cells(pairs) == (4, 2, 1, 3)
    assert stats.family_level(1) == stats.CONFIDENCE
    assert stats.family_level(5) == pytest.approx(1.0 - 0.05 / 5)


def test_empty_samples_give_nan_not_errors():
    assert all(math.isnan(v) for v in stats.newcombe_interval(0, 0, 3, 5))
    assert all(math.isnan(v) for v in stats.paired_newcombe_interval(0, 0, 0, 0))
    assert stats.median_interval([])[3] == 0 and math.isnan(stats.median_interval([])[0])
    assert all(math.isnan(v) for v in stats.welch([1.0], [2.0, 3.0]))


def test_welch_is_scipys_welch():
    a, b = [1.0, 2.0, 3.0, 2.5], [4.0, 5.0, 6.5]
    diff, lo, hi, p = stats.welch(a, b)
    ref = scipy.stats.ttest_ind(b, a, equal_var=False)
    ci = ref.confidence_interval(stats.CONFIDENCE)
    assert (diff, lo, hi, p) == pytest.approx((np.mean(b) - np.mean(a), ci.low, ci.high, ref.pvalue), rel=1e-15)


def test_one_confidence_in_the_validation_layer():
    from pathlib import Path
    root = Path(stats.__file__).parent
    defined = [p.name for p in sorted(root.glob("*.py")) if "\nCONFIDENCE = " in p.read_text()]
    assert defined == ["stats.py"]


# -- three-valued verdicts ----------------------------------------------------------------------------------------

def test_a_proportion_passes_fails_or_waits_for_its_interval():
    # 4 of 4 agree: the point estimate passes, but Wilson's lower end (51 %) is below 85 %: undecided, and 22 of 22
    # is the first sample whose lower end reaches 85 %
    assert stats.proportion_verdict(4, 4, 0.9, 0.85) is None
    assert stats.wilson_interval(21, 21)[1] < 0.85 <= stats.wilson_interval(22, 22)[1]
    assert stats.proportion_entries(4, 4, 0.9, 0.85) == 22
    assert stats.proportion_verdict(22, 22, 0.9, 0.85) is True
    # 1 of 4: the upper end (78 %) is below 90 %: that sample already says the models part
    assert stats.wilson_interval(1, 4)[2] < 0.9 and stats.proportion_verdict(1, 4, 0.9, 0.85) is False
    assert stats.proportion_verdict(0, 0, 0.9, 0.85) is None and stats.proportion_entries(0, 0, 0.9, 0.85) is None


@pytest.mark.parametrize("k,n", [(3, 4), (9, 10), (18, 20), (50, 60), (2, 3)])
def test_the_entries_that_decide_a_proportion_are_the_fewest(k, n):
    m = stats.proportion_entries(k, n, 0.9, 0.85)
    # the proportion held at k/n, the sample grown: the first size at which the interval decides
    at = lambda size: stats._proportion_verdict(k / n, size, 0.9, 0.85, stats.CONFIDENCE)   # noqa: E731
    assert at(m) is not None and all(at(size) is None for size in range(n + 1, m))
    assert at(m) is (True if k / n >= 0.9 else False)


def test_a_difference_fails_outside_zero_and_waits_when_too_wide():
    assert stats.difference_verdict(0.0, -0.49, 0.49, 0.15) is None
    assert stats.difference_verdict(0.05, -0.05, 0.15, 0.15) is True
    assert stats.difference_verdict(0.3, 0.01, 0.6, 0.15) is False
    assert stats.difference_verdict(0.0, -0.01, 0.01) is True and stats.difference_verdict(0.1, 0.02, 0.2) is False
    assert stats.difference_verdict(math.nan, math.nan, math.nan) is None
    # the half-width shrinks as 1/sqrt(n): 4 entries at ±0.49 need 4 (0.49/0.15)^2 = 42.7 -> 43
    assert stats.difference_entries(0.0, -0.49, 0.49, 4, 0.15) == 43
    assert stats.difference_entries(math.nan, math.nan, math.nan, 0, 0.15) is None


@pytest.mark.parametrize("n", [1, 5, 6, 9, 20, 57])
def test_the_median_verdict_is_the_median_intervals(n):
    rng = np.random.default_rng(n)
    for _ in range(20):
        values = rng.exponential(0.4, n)
        limit = 0.5
        median, lo, hi, _ = stats.median_interval(values)
        exceed = int(np.sum(values >= limit))
        expected = None if not np.isfinite(hi) else True if hi < limit else False if lo >= limit else None
        assert stats.median_below_verdict(exceed, n) is expected, (values, lo, hi)


def test_fewer_than_six_values_cannot_place_a_median():
    # at 95 % the distribution-free interval needs 6 values: P(all 6 on one side) = 2 / 64 < 5 %
    assert [stats.median_below_verdict(0, n) for n in range(1, 7)] == [None] * 5 + [True]
    assert stats.median_below_entries(0, 1) == 6 and stats.median_below_entries(1, 1) == 6
    assert stats.median_below_verdict(6, 6) is False
    # half the values above the limit never decides
    assert stats.median_below_entries(5, 10) is None
