"""The 'paper' report part: its jump-number statistic (first-landing sticking is 0 jumps, other endings are
censored), the crossing estimators, and the part itself in the tiny preset."""

import math

import numpy as np
import pytest

from comparisons import paper
from comparisons.paper import JumpNumbers, RunOutcome, jump_numbers, mean_crossing, median_region, statistics_of


def test_sticking_at_the_first_landing_counts_zero_jumps():
    jn = jump_numbers([0, 0, 0, 2], [True, True, True, True])
    assert (jn.stuck, jn.censored, jn.first_landing) == (4, 0, 3)
    assert jn.median == 0.0
    assert jn.mean == pytest.approx(0.5)        # (0 + 0 + 0 + 2) / 4
    assert jn.survival[0] == pytest.approx(0.25)


def test_a_run_that_never_sticks_is_censored_not_a_number():
    with_censored = jump_numbers([1, 3, 100], [True, True, False])
    assert (with_censored.stuck, with_censored.censored, with_censored.first_landing) == (2, 1, 0)
    # the mean is sum J / stuck: the censored run adds its 100 landings without a sticking, not a J of 100
    assert with_censored.mean == pytest.approx(104 / 2)
    assert with_censored.landings == 104 + 2
    # Kaplan-Meier by hand: S(1) = 2/3, S(3) = 2/3 * 1/2 = 1/3; the censored run stays at risk up to J = 99
    assert with_censored.survival[0] == 1.0
    assert with_censored.survival[1] == pytest.approx(2 / 3)
    assert with_censored.survival[3] == pytest.approx(1 / 3)
    assert with_censored.survival[-1] == pytest.approx(1 / 3)
    assert with_censored.median == 3.0
    # a censored run's jumps never act as a sticking: counting it as stuck at 100 would move the mean
    as_number = jump_numbers([1, 3, 100], [True, True, True])
    assert as_number.mean == pytest.approx(104 / 3) != with_censored.mean


def test_a_censored_run_is_not_at_risk_at_its_own_jump_count():
    # censored after 2 jumps: its 3rd landing has no outcome, so it is out of the risk set at J = 2
    jn = jump_numbers([2, 2], [True, False])
    assert jn.survival[2] == 0.0          # the one run at risk at J = 2 stuck there
    assert jn.median == 2.0


def test_all_censored_has_no_median_and_no_mean():
    jn = jump_numbers([5, 7], [False, False])
    assert (jn.stuck, jn.censored) == (0, 2)
    assert math.isnan(jn.median) and math.isnan(jn.mean)
    assert jn.p == 0.0 and jn.p_hi > 0.0


def test_median_interval_holds_the_median_and_shrinks_with_runs():
    rng = np.random.default_rng(3)
    small = jump_numbers(rng.geometric(0.08, 40) - 1, np.ones(40, bool))
    large = jump_numbers(rng.geometric(0.08, 4000) - 1, np.ones(4000, bool))
    for jn in (small, large):
        assert jn.median_lo <= jn.median <= jn.median_hi
        assert jn.mean_lo <= jn.mean <= jn.mean_hi
    assert large.median_hi - large.median_lo < small.median_hi - small.median_lo
    # geometric on 0, 1, ... with p = 0.08: mean (1 - p)/p = 11.5, median 8
    assert large.mean_lo < 11.5 < large.mean_hi
    assert large.median_lo <= 8 <= large.median_hi


def test_statistics_of_leaves_out_unbuilt_starts_and_measures_distances():
    outcomes = [RunOutcome("stuck", 0, 0.01), None, RunOutcome("max_jumps", 9, 1.5), RunOutcome("stuck", 4, 0.3)]
    jn, skipped, distances = statistics_of(outcomes)
    assert (jn.runs, jn.stuck, jn.censored, jn.first_landing, skipped) == (3, 2, 1, 1, 1)
    assert distances.tolist() == [0.01, 0.3]


def test_jump_numbers_refuses_mismatched_input():
    with pytest.raises(ValueError, match="must have one length"):
        jump_numbers([1, 2], [True])


def _jn(median, lo, hi):
    return JumpNumbers(runs=1, stuck=1, censored=0, first_landing=0, median=median, median_lo=lo, median_hi=hi,
                       p=0.1, p_lo=0.0, p_hi=1.0, mean=1.0, mean_lo=0.0, mean_hi=2.0, landings=1, survival=())


def test_median_region_and_its_interpolated_crossing():
    densities = (1200.0, 1300.0, 1400.0)
    region = median_region(densities, {"a": [_jn(40, 30, 50), _jn(16, 12, 20), _jn(4, 2, 6)],
                                       "b": [_jn(2, 1, 3), _jn(1, 0, 2), _jn(0, 0, 0)]})
    assert region["a"]["inside"] == [1300.0]
    assert region["a"]["crossing"] == pytest.approx(1300.0 + (16 - 13) / (16 - 4) * 100.0)
    assert region["b"]["inside"] == [] and math.isnan(region["b"]["crossing"])


def test_mean_crossing_is_linear_in_log_log_between_the_bins_around_the_target():
    x = np.log([0.04, 0.05, 0.06])
    k = np.array([100.0, 100.0, 100.0])
    n = k + np.array([100.0, 1000.0, 5000.0])      # means 1, 10, 50
    got = mean_crossing(13.0)(x, k, n)
    frac = (math.log(13) - math.log(10)) / (math.log(50) - math.log(10))
    assert got == pytest.approx(x[1] + frac * (x[2] - x[1]))
    assert math.isnan(mean_crossing(100.0)(x, k, n))


def test_the_part_in_the_tiny_preset(tmp_path):
    from comparisons.sections import Preset, Section
    work = tmp_path / "work" / "paper"
    work.mkdir(parents=True)
    section = paper.run(Preset("tiny", processes=1), work)
    assert isinstance(section, Section)
    names = [c.name for c in section.checks]
    assert any(n.startswith("Fig. 4: some (density, start)") for n in names)
    assert any("hexagonal, cubic" in n for n in names)
    assert sum("numerics." in n for n in names) == 4
    assert not any("beds part" in n for n in names)          # the beds part did not run in this report
    assert len(section.figures) >= 4
    for table in section.tables:
        assert all(len(row) == len(table.columns) for row in table.rows)


def test_the_beds_result_is_cited_from_this_report_when_it_ran(tmp_path):
    from comparisons.report import write_report
    from comparisons.sections import Check, Preset, Section

    check = Check("sticking per entry increases with sigma (paper §2.4: ...)", "v", "t", True)
    assert paper.cited_beds_check(None) is None and paper.cited_beds_check({}) is None
    beds = Section("beds", "Beds", checks=[Check("other", "1", "2", False), check])
    assert paper.cited_beds_check({"beds": beds}) is check
    # through the report: a part declaring USES gets the sections of those that ran before it, and only those
    seen = []

    def run_beds(preset, workdir):
        return beds

    def run_citer(preset, workdir, uses):
        seen.append(sorted(uses))
        return Section("citer", "Citer", checks=[Check("c", "1", "1", True)])

    import types
    fake_beds = types.ModuleType("fake_beds")
    fake_beds.KEY, fake_beds.TITLE, fake_beds.run = "beds", "Beds", run_beds
    citer = types.ModuleType("fake_citer")
    citer.KEY, citer.TITLE, citer.USES, citer.run = "citer", "Citer", ("beds",), run_citer
    write_report(Preset("tiny"), tmp_path / "a", parts=(fake_beds, citer), progress=lambda line: None)
    write_report(Preset("tiny"), tmp_path / "b", parts=(citer,), progress=lambda line: None)
    assert seen == [["beds"], []]
