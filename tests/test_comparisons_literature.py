"""The 'literature' and 'beds' parts of the report: the published relations at hand-worked points, their validity
ranges, the statistics helpers, and tiny-preset runs of both parts."""

import dataclasses
import math

import numpy as np
import pytest

from comparisons import beds, literature, stats
from comparisons.literature import RELATIONS, Conditions
from salt_core.ensemble import RunSummary, run_ensembles
from comparisons.sections import Preset, Section

REL = {r.key: r for r in RELATIONS}

# quartz-like grain of d = 1 mm in a fluid with round numbers: D* = 1e-3 (1.65 * 9.81 / 1e-12)^(1/3) = 25.2959
GRAIN = Conditions(d=1e-3, s=2.65, g=9.81, nu=1e-6, u_star=0.03, u_star_c=0.02, w_s=1.0)
RGD = 1.65 * 9.81 * 1e-3      # (s-1) g d [m^2/s^2]


def at_shields(theta, c=GRAIN):
    """The same grain at Shields number theta."""
    return c.with_u_star(math.sqrt(theta * RGD))


# -- the relations at hand-worked points ----------------------------------------------------------------------------

@pytest.mark.parametrize("d_star, expected", [(2.0, 0.12), (5.0, 0.049979), (15.0, 0.030511), (25.0, 0.033063),
                                              (200.0, 0.055)])
def test_van_rijn_shields_curve_pieces(d_star, expected):
    # 0.24/D*, 0.14 D*^-0.64, 0.04 D*^-0.10, 0.013 D*^0.29, 0.055
    assert literature.van_rijn_critical_shields(d_star) == pytest.approx(expected, rel=2e-5)


def test_van_rijn_saltation_height_at_T_3():
    assert GRAIN.d_star == pytest.approx(25.29595, rel=1e-6)
    theta_cr = 0.013 * 25.29595**0.29                      # = 0.0331763
    c = at_shields(4.0 * theta_cr)                          # theta/theta_cr = 4: T = 3
    assert literature.van_rijn_stage(c) == pytest.approx(3.0, rel=1e-6)
    # 0.3 * 25.29595^0.7 * sqrt(3) = 0.3 * 9.5966 * 1.73205
    assert REL["vanrijn1984_H"].evaluate(c) == pytest.approx(4.98675, rel=1e-5)


@pytest.mark.parametrize("theta, length, height, velocity_rgd", [
    (0.06, 8.0, 1.44, 1.56),                                # tau*/tau*c - 1 = 1
    (0.15, 8.0 * 4**0.88, 2.88, 1.56 * 4**0.56),            # = 4: 27.0958, 2.88, 3.39061
])
def test_sklar_dietrich_at_known_excess(theta, length, height, velocity_rgd):
    c = at_shields(theta)
    assert REL["sklardietrich2004_L"].evaluate(c) == pytest.approx(length, rel=1e-12)
    assert REL["sklardietrich2004_H"].evaluate(c) == pytest.approx(height, rel=1e-12)
    # returned as U/u*: U/sqrt(Rgd) * sqrt(Rgd)/u* = 1.56 (...)^0.56 / sqrt(theta)
    assert REL["sklardietrich2004_U"].evaluate(c) == pytest.approx(velocity_rgd / math.sqrt(theta), rel=1e-12)


def test_sklar_dietrich_velocity_in_units_of_u_star():
    assert REL["sklardietrich2004_U"].evaluate(at_shields(0.06)) == pytest.approx(6.36867, rel=1e-5)


def test_fernandez_luque_van_beek_velocity():
    c = GRAIN.with_u_star(2 * GRAIN.u_star_c)              # theta = 0.0016/0.0161865 = 0.0988 <= 0.1
    assert REL["fernandezluque1976_U"].evaluate(c) == pytest.approx(11.5 * 0.65, rel=1e-12)


# -- validity ranges ------------------------------------------------------------------------------------------------

def test_van_rijn_applies_to_sand_only_and_above_its_threshold():
    rel = REL["vanrijn1984_H"]
    gravel = dataclasses.replace(at_shields(0.2), d=5e-3)
    assert not rel.applies(gravel) and math.isnan(rel.evaluate(gravel))
    below = at_shields(0.9 * 0.013 * 25.29595**0.29)
    assert not rel.applies(below) and math.isnan(rel.evaluate(below))
    assert rel.applies(at_shields(0.1))


def test_sklar_dietrich_length_stops_where_suspension_starts_to_matter():
    rel = REL["sklardietrich2004_L"]
    c = at_shields(0.1)
    fast_settling = dataclasses.replace(c, w_s=c.u_star / 0.49)
    slow_settling = dataclasses.replace(c, w_s=c.u_star / 0.51)
    assert rel.applies(fast_settling)
    assert not rel.applies(slow_settling)
    assert math.isfinite(rel.value(slow_settling)) and math.isnan(rel.evaluate(slow_settling))
    # the height and velocity relations have no such limit
    assert REL["sklardietrich2004_H"].applies(slow_settling)


def test_no_transport_at_or_below_a_relation_threshold():
    at_threshold = at_shields(0.0299)                        # just below tau*c = 0.03
    for key in ("sklardietrich2004_L", "sklardietrich2004_H", "sklardietrich2004_U"):
        assert math.isnan(REL[key].value(at_threshold)) and not REL[key].applies(at_threshold)
    slow = GRAIN.with_u_star(0.7 * GRAIN.u_star_c)
    assert math.isnan(REL["fernandezluque1976_U"].value(slow))


def test_fernandez_luque_van_beek_limited_to_the_shields_range_of_the_experiments():
    rel = REL["fernandezluque1976_U"]
    assert rel.applies(at_shields(0.099))
    assert not rel.applies(at_shields(0.101))


def test_every_relation_is_documented_as_data():
    assert len({r.key for r in RELATIONS}) == len(RELATIONS)
    assert len({r.citation for r in RELATIONS}) >= 3
    for r in RELATIONS:
        assert r.quantity in literature.QUANTITIES
        for text in (r.label, r.formula, r.variables, r.threshold, r.validity, r.checked):
            assert text.strip()
        assert any(str(year) in r.citation for year in range(1950, 2030)) and "doi:" in r.citation
    assert {r.quantity for r in RELATIONS} == set(literature.QUANTITIES)


def test_conditions_from_params_agree_with_the_params():
    from salt_core.params import SaltationParams
    p = SaltationParams().replace(flow={"u_star": 0.1})
    c = Conditions.from_params(p)
    assert c.shields == pytest.approx(p.shields_number, rel=1e-12)
    assert c.d_star == pytest.approx(p.dimensionless_diameter, rel=1e-12)
    assert c.stage == pytest.approx(p.transport_stage, rel=1e-12)
    assert c.excess_stage == pytest.approx(p.transport_stage**2 - 1, rel=1e-12)


# -- statistics helpers ---------------------------------------------------------------------------------------------

def summary(length, status="max_jumps", entries=10, stuck=0, collisions=20, kept=None):
    kept = (0 if math.isnan(length) else 5) if kept is None else kept
    return RunSummary(status=status, jumps=kept + 5, kept=kept, length=length, height=length / 10,
                      velocity=10.0, entries=entries, stuck_entries=stuck, collisions=collisions)


def test_point_statistics_over_saltating_runs_and_entries():
    runs = [summary(1.0), summary(2.0), summary(3.0, stuck=1, status="stuck"),
            summary(math.nan, status="failed", entries=5, collisions=50)]
    st = literature.point_statistics(runs)
    mean, lo, hi, n = st["length"]
    assert (mean, n) == (2.0, 3)
    # std 1, n 3: 2 -+ t_{0.975,2} / sqrt(3) = 2 -+ 4.302653 / 1.732051
    assert (lo, hi) == pytest.approx((-0.484138, 4.484138), rel=1e-6)
    assert st["saltating"] == 3 and st["failed"] == 1 and st["runs"] == 4
    assert st["collisions_per_entry"][0] == pytest.approx((2 + 2 + 2 + 10) / 4)
    p, plo, phi, entries = st["sticking_per_entry"]
    assert entries == 35 and p == pytest.approx(1 / 35)
    assert 0 < plo < p < phi < 1


def test_fmt_interval():
    assert literature.fmt_interval(22.84, 22.51, 23.16) == "22.8 [22.5, 23.2]"
    assert literature.fmt_interval(3.0, math.nan, math.nan) == "3"
    assert literature.fmt_interval(math.nan, 1, 2) == "—"


def test_checks_fail_outside_the_band_and_pass_inside():
    rel = REL["sklardietrich2004_L"]
    stats = [dict(saltating=50, runs=50, failed=0)]
    rows = [dict(d=1e-3, stage=1.5, relation=rel, model=10.0, predicted=4.0, ratio=2.5, in_range=True),
            dict(d=1e-3, stage=2.5, relation=rel, model=10.0, predicted=20.0, ratio=0.5, in_range=True),
            dict(d=1e-3, stage=3.0, relation=rel, model=10.0, predicted=1.0, ratio=10.0, in_range=False)]
    band = {c.name: c for c in literature.checks(rows, stats, Preset("quick"))}
    c = band["model L/d_s within a factor 2 of Sklar & Dietrich (2004)"]
    assert not c.passed and "2.5" in c.value and c.tolerance
    c = literature.checks(rows[1:], stats, Preset("quick"))[0]
    assert c.passed and "over 1 points" in c.value                   # the out-of-range point is not judged
    coverage = [c for c in literature.checks(rows, stats, Preset("quick")) if "every relation" in c.name][0]
    assert not coverage.passed and "van Rijn" in coverage.detail


def test_run_ensembles_rejects_a_bad_process_count():
    with pytest.raises(ValueError, match=r"`processes` must be an integer >= 1 \(got 0\)"):
        run_ensembles([], [], processes=0)


def test_welch_and_fisher_known_answers():
    diff, lo, hi, p = stats.welch([1, 2, 3], [4, 5, 6])
    assert diff == 3.0
    assert p == pytest.approx(0.0213116, rel=1e-5)
    assert (lo, hi) == pytest.approx((0.733042, 5.266958), rel=1e-5)
    assert math.isnan(stats.welch([1.0], [2.0, 3.0])[3])
    a = [summary(1.0, entries=100, stuck=0)]
    b = [summary(1.0, entries=100, stuck=5)]
    d, p = beds.sticking_test(a, b, alternative="greater")
    assert d == pytest.approx(0.05) and p == pytest.approx(0.0296916, rel=1e-5)


def test_same_runs_treats_nan_as_equal_and_sees_any_difference():
    a = [summary(math.nan), summary(2.0)]
    assert beds.same_runs(a, [summary(math.nan), summary(2.0)])
    assert not beds.same_runs(a, [summary(math.nan), summary(2.0 + 1e-15)])
    assert not beds.same_runs(a, a[:1])


def test_direction_check_passes_and_fails():
    low = [summary(x) for x in np.linspace(20, 22, 30)]
    high = [summary(x) for x in np.linspace(24, 26, 30)]
    up = beds._direction_check("length", "e", low, high, (0.5, 0.8), True, "why")
    down = beds._direction_check("length", "e", low, high, (0.5, 0.8), False, "why")
    assert up.passed and not down.passed
    assert "one-sided Welch p" in up.value and up.tolerance


# -- the parts, tiny preset -----------------------------------------------------------------------------------------

def assert_complete(section, key, n_figures):
    assert isinstance(section, Section) and section.key == key and section.title
    assert section.summary and not section.error
    assert len(section.figures) == n_figures
    for fig in section.figures:
        assert fig.png.startswith(b"\x89PNG") and fig.title and fig.caption
    assert section.tables
    for table in section.tables:
        assert table.rows and all(len(row) == len(table.columns) for row in table.rows)
    assert section.checks
    for check in section.checks:
        assert check.name and check.value and check.tolerance and isinstance(check.passed, bool)
    assert section.parameters and section.seeds and section.timings


@pytest.mark.slow
def test_literature_part_tiny(tmp_path):
    section = literature.run(Preset("tiny", processes=2), tmp_path)
    assert_complete(section, "literature", 2)
    ensembles = section.tables[1]
    assert len(ensembles.rows) == 2                             # 1 grain size x 2 stages
    assert {c.name.split(" of ")[-1] for c in section.checks if "within a factor" in c.name} == \
        {r.label for r in RELATIONS}


@pytest.mark.slow
def test_beds_part_tiny(tmp_path):
    section = beds.run(Preset("tiny", processes=1), tmp_path)
    assert_complete(section, "beds", 2)
    assert len(section.tables[1].rows) == 2 + 2 * len(beds.SENSITIVITY)
    reproducible = [c for c in section.checks if c.name.startswith("results reproducible")]
    assert reproducible and reproducible[0].passed


@pytest.mark.slow
def test_ensembles_do_not_depend_on_the_process_count():
    from salt_core.params import SaltationParams
    p = SaltationParams().replace(flow={"u_star": 0.09}, numerics={"max_jumps": 8})
    seeds = np.random.SeedSequence(7).spawn(4)
    one = run_ensembles([p, p.replace(bed={"kind": "cubic"})], seeds, processes=1)
    two = run_ensembles([p, p.replace(bed={"kind": "cubic"})], seeds, processes=2)
    assert all(beds.same_runs(a, b) for a, b in zip(one, two))
    assert not beds.same_runs(one[0], one[1])                  # the bed kind does change the runs
