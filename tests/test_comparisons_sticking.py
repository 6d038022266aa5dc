"""Tests of the report part "sticking": its statistics helpers on synthetic data with known answers, and the tiny
preset end to end with the real YADE (marked ``yade`` and ``slow``)."""

import math
from types import SimpleNamespace

import numpy as np
import pytest
from scipy.special import expit

from comparisons import sticking as st
from comparisons.sections import Preset, Section


# -- logistic fit -----------------------------------------------------------------------------------------------

def test_fit_recovers_exact_logistic_counts():
    # k = n p exactly: the maximum-likelihood curve is the generating one and its deviance is zero
    x = np.linspace(-2.0, 2.0, 9)
    n = np.full(x.size, 40.0)
    fit = st.fit_logistic(x, n * expit(3.0 * (x - 0.4)), n)
    assert fit.converged
    assert fit.slope == pytest.approx(3.0, rel=1e-8)
    assert fit.midpoint == pytest.approx(0.4, abs=1e-9)
    assert fit.deviance == pytest.approx(0.0, abs=1e-9)
    assert fit.dof == 7


def test_fit_of_a_decreasing_curve_in_log_u():
    # the shape of the sweep: p falls with ln u*, midpoint at u* = 0.04 m/s
    u = np.geomspace(0.02, 0.16, 8)
    n = np.full(u.size, 100.0)
    fit = st.fit_logistic(np.log(u), n * expit(-8.0 * np.log(u / 0.04)), n)
    assert fit.slope == pytest.approx(-8.0, rel=1e-8)
    assert math.exp(fit.midpoint) == pytest.approx(0.04, rel=1e-9)
    np.testing.assert_allclose(fit.probability(np.log(0.04)), 0.5, atol=1e-12)


def test_fit_does_not_converge_on_separated_data():
    # all successes below x = 0, none above: the likelihood has no finite maximum
    x = np.linspace(-2.0, 2.0, 8)
    fit = st.fit_logistic(x, [20, 20, 20, 20, 0, 0, 0, 0], np.full(8, 20.0))
    assert not fit.converged
    assert math.isnan(fit.midpoint)


def test_fit_skips_empty_bins_and_needs_two():
    fit = st.fit_logistic([0.0, 1.0, 2.0], [0, 3, 1], [0, 4, 4])
    assert fit.converged and fit.dof == 0
    assert fit.midpoint == pytest.approx(1.5, abs=1e-9)   # two bins are fitted exactly: p(1) = 3/4, p(2) = 1/4
    assert not st.fit_logistic([0.0, 1.0], [0, 3], [0, 4]).converged


@pytest.mark.parametrize("args, match", [
    (([0.0, 1.0], [1, 5], [2, 4]), r"0 <= k <= n"),
    (([0.0, 1.0], [1, 2, 3], [2, 4]), r"one length"),
])
def test_fit_messages(args, match):
    with pytest.raises(ValueError, match=match):
        st.fit_logistic(*args)


def test_interpolated_crossing():
    # p = 0.8 at x = 1 and 0.2 at x = 2: p = 1/2 half-way; empty bins are skipped
    assert st.interpolated_crossing([0.0, 1.0, 1.5, 2.0], [10, 8, 0, 2], [10, 10, 0, 10]) == pytest.approx(1.5)
    assert st.interpolated_crossing([0.0, 1.0, 2.0], [10, 6, 1], [10, 10, 10]) == pytest.approx(1.0 + 0.1 / 0.5)
    assert math.isnan(st.interpolated_crossing([0.0, 1.0], [1, 0], [10, 10]))     # never above 1/2


# -- bootstrap --------------------------------------------------------------------------------------------------

def test_bootstrap_interval_covers_the_known_midpoint():
    # one entry per run: a Bernoulli sample from a logistic curve with midpoint x0 = 0.3
    rng = np.random.default_rng(12)
    x = np.linspace(-1.5, 1.5, 7)
    x0, runs = 0.3, 60
    per_run = []
    for xi in x:
        k = (rng.random(runs) < expit(-4.0 * (xi - x0))).astype(float)
        per_run.append((k, np.ones(runs)))
    fit = st.fit_logistic(x, [k.sum() for k, _ in per_run], [n.sum() for _, n in per_run])
    lo, hi, failed = st.bootstrap_midpoint(x, per_run, np.random.default_rng(3), 400)
    assert failed == 0
    assert lo < fit.midpoint < hi
    assert lo < x0 < hi
    assert hi - lo < 0.6          # about 4 standard errors (0.07 here) wide, not unbounded
    lo, hi, failed = st.bootstrap_midpoint(x, per_run, np.random.default_rng(3), 400,
                                           estimator=st.interpolated_crossing)
    assert failed == 0 and lo < x0 < hi


def test_bootstrap_resamples_whole_runs():
    # the unit of resampling is the run with all its entries: runs with identical counts give a zero-width
    # interval however many entries they hold, runs that differ give a spread
    x = np.array([0.0, 1.0])
    same = [(np.ones(8), np.full(8, 10.0)), (np.full(8, 3.0), np.full(8, 10.0))]
    lo, hi, failed = st.bootstrap_midpoint(x, same, np.random.default_rng(0), 50)
    assert failed == 0 and hi == pytest.approx(lo, abs=1e-9)
    differ = [(np.ones(8), np.full(8, 10.0)), (np.array([6.0, 2.0] * 4), np.full(8, 10.0))]
    lo, hi, failed = st.bootstrap_midpoint(x, differ, np.random.default_rng(0), 200)
    assert failed == 0 and hi - lo > 0.1


def test_monotone_decrease():
    ok, _ = st.monotone_decrease([1.0, 0.6, 0.1], [0.8, 0.4, 0.05], [1.0, 0.8, 0.2])
    assert ok
    # a later point significantly above an earlier one
    ok, why = st.monotone_decrease([0.9, 0.1, 0.6], [0.8, 0.05, 0.5], [1.0, 0.2, 0.7])
    assert not ok and "above" in why
    # flat: no significant overall decrease
    ok, why = st.monotone_decrease([0.5, 0.5], [0.3, 0.3], [0.7, 0.7])
    assert not ok and "no overall decrease" in why
    # NaN points (no trials) are skipped
    ok, _ = st.monotone_decrease([1.0, math.nan, 0.0], [0.9, math.nan, 0.0], [1.0, math.nan, 0.1])
    assert ok


# -- entries, grid, choice of the YADE points ------------------------------------------------------------------

def _run_with_sectors(rows):
    """A stand-in Trajectory: sectors with (collisions, outcome code) in SECTOR_COLUMNS layout."""
    from salt_core.saltation import ENTRY_OUTCOMES, SECTOR_COLUMNS
    code = {name: c for c, name in ENTRY_OUTCOMES.items()}
    sectors = np.zeros((len(rows), len(SECTOR_COLUMNS)))
    for i, (n_coll, outcome) in enumerate(rows):
        sectors[i, SECTOR_COLUMNS.index("collisions")] = n_coll
        sectors[i, SECTOR_COLUMNS.index("outcome")] = code[outcome]
    return SimpleNamespace(sectors=sectors)


def test_entry_counts():
    run = _run_with_sectors([(0, "left_zone"), (3, "left_zone"), (1, "passed_through"), (5, "left_zone"),
                             (7, "stuck")])
    assert st.entry_counts(run) == st.EntryCounts(stuck=1, trials=4, censored=0, first_stuck=0, first_trial=1)
    run = _run_with_sectors([(4, "stuck")])
    assert st.entry_counts(run) == st.EntryCounts(1, 1, 0, 1, 1)
    run = _run_with_sectors([(2, "left_zone"), (900, "run_ended")])
    assert st.entry_counts(run) == st.EntryCounts(0, 1, 1, 0, 1)
    assert st.entry_counts(_run_with_sectors([])) == st.EntryCounts(0, 0, 0, 0, 0)


def test_grid_holds_the_fig4_case_and_spans_the_stages():
    from salt_core.params import SaltationParams
    p = SaltationParams()
    grid = st.u_star_grid(p, 9)
    assert st.FIG4_U_STAR in grid
    assert np.all(np.diff(grid) > 0) and grid.size == 9
    assert grid[0] == pytest.approx(0.3 * p.critical_shear_velocity)
    assert grid[-1] == pytest.approx(2.5 * p.critical_shear_velocity)
    with pytest.raises(ValueError, match=r"`n_grid` must be an integer >= 2 \(got 1\)"):
        st.u_star_grid(p, 1)
    with pytest.raises(ValueError, match=r"`include` = 0.5 m/s must lie in the grid's span"):
        st.u_star_grid(p, 5, include=0.5)


def test_crossing_and_yade_points():
    pts = [SimpleNamespace(probability=lambda p=p: (p, p, p)) for p in (1.0, 0.9, 0.6, 0.2, 0.0)]
    assert st.crossing(pts) == (2, 3)
    assert st.crossing(pts[3:]) is None
    u = [0.02, 0.025, 0.03, 0.04, 0.05, 0.08]
    p = [1.0, 1.0, 0.9, 0.3, 0.1, 0.0]
    assert st.yade_grid_indices(u, p, 2) == [1, 3]         # Fig. 4 case, first point below 1/2
    assert st.yade_grid_indices(u, p, 4) == [1, 2, 3, 4]   # then the one before the crossing, then upwards
    assert st.yade_grid_indices(u, p, 10) == [0, 1, 2, 3, 4, 5]


def test_yade_verdicts():
    assert st.yade_verdict("stuck") is True
    assert st.yade_verdict("left_zone") is False and st.yade_verdict("passed_through") is False
    for status in ("left_bed", "time_limit", "failed", "collisions"):
        assert st.yade_verdict(status) is None
    yp = st.YadePoint(u_star=0.03, stage=0.5, entry_verdicts=[True, True, False, None, False],
                      yade_verdicts=[True, False, False, True, None], yade_statuses=[], wall_times=[])
    np.testing.assert_array_equal(yp.table(), [[1, 1, 0], [0, 1, 1], [1, 0, 0]])
    assert yp.decided() == (2, 1, 3)


# -- the tiny preset with the real YADE -------------------------------------------------------------------------

@pytest.fixture(scope="module")
def tiny_section(tmp_path_factory):
    from yade_scenes.runner import YadeNotFoundError, find_yade
    try:
        find_yade()
    except YadeNotFoundError as exc:
        pytest.fail(f"the sticking part needs YADE: {exc}")
    return st.run(Preset("tiny"), tmp_path_factory.mktemp("sticking"))


@pytest.mark.yade
@pytest.mark.slow
def test_tiny_preset_checks(tiny_section):
    sec = tiny_section
    assert isinstance(sec, Section) and sec.key == "sticking" and sec.title == st.TITLE
    names = [c.name for c in sec.checks]
    for start in ("per-entry sticking probability decreases with u*", "Fig. 4 case (u* = 0.025 m/s)",
                  "onset of sticking u*_50", "salt_core vs YADE per-entry sticking"):
        assert any(n.startswith(start) for n in names), (start, names)
    for c in sec.checks:
        assert c.tolerance and c.value, c
        assert c.passed in (True, False, None)
    agree = [c for c in sec.checks if c.name.startswith("salt_core vs YADE")]
    assert len(agree) == st.setup_for(Preset("tiny")).yade_points
    # on tiny's 6 entries per u* the interval cannot be narrow: each verdict must follow from its numbers, every
    # entry be decided in both codes (identical beds, widened where a grain left) and the interval hold 0
    import re

    for c in agree:
        d, lo, hi, n_both, n = (float(x) for x in re.search(
            r"difference ([-+.\d]+), 97.5 % interval \[([-+.\d]+), ([-+.\d]+)\] \((\d+) of (\d+) entries",
            c.value).groups())
        assert n_both == n == 6, c.value
        assert lo <= 0.0 <= hi, (c.value, c.detail)
        # holding 0 it cannot fail; too wide it is undecided, with the entries that would narrow it enough
        wide = max(d - lo, hi - d)
        assert c.passed is (True if wide <= st.DIFFERENCE_HALF_WIDTH else None), c.value
        assert c.passed or c.needed == max(7, math.ceil(6 * (wide / st.DIFFERENCE_HALF_WIDTH) ** 2)), c.needed
    # the Fig. 4 case sticks (the model's result at the defaults: most runs at the first landing)
    fig4 = next(c for c in sec.checks if c.name.startswith("Fig. 4 case"))
    assert fig4.passed, fig4.value
    assert len(sec.figures) == 3 and all(f.png[:8] == b"\x89PNG\r\n\x1a\n" for f in sec.figures)
    assert "YADE scenes [s]" in sec.timings and sum(sec.timings.values()) < 120.0


@pytest.mark.yade
@pytest.mark.slow
def test_tiny_preset_agreement_tables_match_checks(tiny_section):
    # each 2x2 table's decided counts are the ones the agreement check compared
    tables = [t for t in tiny_section.tables if t.title.startswith("Same entries")]
    agree = [c for c in tiny_section.checks if c.name.startswith("salt_core vs YADE")]
    assert len(tables) == len(agree)
    for table, check in zip(tables, agree):
        counts = np.array([row[1:] for row in table.rows], dtype=int)
        decided = int(counts[:2, :2].sum())
        assert f"({decided} of {int(counts.sum())} entries decided in both)" in check.value


@pytest.mark.yade
@pytest.mark.slow
def test_tiny_preset_tc_sensitivity_row_follows_from_its_numbers(tiny_section):
    import re

    setup = st.setup_for(Preset("tiny"))
    check = next(c for c in tiny_section.checks if c.name.startswith("YADE per-entry sticking, tc"))
    assert f"tc = {setup.tc:g} s against tc = {setup.tc_check:g} s" in check.name
    d, lo, hi, n_both, n = (float(x) for x in re.search(
        r"difference ([-+.\d]+), 95 % interval \[([-+.\d]+), ([-+.\d]+)\] \((\d+) of (\d+) entries", check.value).groups())
    enough = n_both >= math.ceil(st.DECIDED_MIN * n)
    expected = (False if not enough or not lo <= 0.0 <= hi
                else True if max(d - lo, hi - d) <= st.DIFFERENCE_HALF_WIDTH else None)
    assert check.passed is expected, check.value
    table = next(t for t in tiny_section.tables if t.title.startswith("YADE contact-time sensitivity"))
    assert [row[0] for row in table.rows] == [f"{setup.tc:g}", f"{setup.tc_check:g}",
                                              f"{setup.tc:g} against {setup.tc_check:g}"]
    assert table.rows[-1][3] == int(n_both)
