"""The report's DEM cross-check parts: rebound angles and sequential collisions.

Fast tests build entries and DEM results by hand, so that the right angle, regime, sequence and cause are known.
The ``yade``/``slow`` test runs both parts on the tiny preset with the real YADE (one shared run, then the cache).
"""

import math
import re

import numpy as np
import pytest

from comparisons import dem_runs, rebound, sequences
from comparisons.dem_runs import EntryRecord
from comparisons.sections import Preset
from yade_scenes.runner import SceneResult

D = 0.005
RC = D            # contact distance (d_s + d_b)/2 for d_s = d_b
E, MU, BETA0 = 0.65, 0.1, 0.0
CONTACT = (E, MU, BETA0)


# --- constructed inputs -------------------------------------------------------------------------------------

def collision(sphere, t, x, v, v_after, *, n=(0.0, 1.0, 0.0), w=(0, 0, 0), w_after=(0, 0, 0), simultaneous=1,
              mode=0):
    keys = ("x", "y", "z", "vx", "vy", "vz", "wx", "wy", "wz", "vx_after", "vy_after", "vz_after",
            "wx_after", "wy_after", "wz_after", "nx", "ny", "nz")
    row = dict(zip(keys, [*x, *v, *w, *v_after, *w_after, *n]))
    row.update(t=t, sector=0, sphere=sphere, simultaneous=simultaneous, restitution=E, mode=mode)
    return row


def entry(collisions, bed, *, n_sector=None, outcome="left_zone", zone=(-0.01, 0.011)):
    return EntryRecord(index=0, t0=0.0, state0=[0.0] * 9, outcome=outcome, collisions=collisions,
                       n_sector=len(bed) if n_sector is None else n_sector, bed=[list(b) for b in bed],
                       zone=list(zone), d_s=D, d_b=D)


def contact(sphere, t_start, t_end, v_before, v_after, *, position=(0, 0, 0), normal=(0, 1, 0), margin=False,
            w_after=(0, 0, 0)):
    return {"bed_index": sphere, "t_start": t_start, "t_end": t_end, "t_force_end": t_end, "margin": margin,
            "normal": list(normal), "position_before": list(position), "v_before": list(v_before),
            "w_before": [0.0, 0.0, 0.0], "v_after": None if v_after is None else list(v_after),
            "w_after": list(w_after), "position_after": list(position), "max_penetration": 1e-6}


def scene(contacts, status="left_zone", *, open_contacts=(), samples=(), message="", t_final=0.1):
    return SceneResult(name="s", index=0, status=status, message=message, t_final=t_final,
                       collisions=list(contacts), open_contacts=list(open_contacts), samples=list(samples))


TC = 1e-5
IMPACT = 0.9 * TC   # impact duration of the constructed contacts' scale


# --- rebound: angles, regime, first impact ------------------------------------------------------------------

def test_impact_tangent_of_a_45_degree_impact_and_of_backspin():
    n = (0.0, 1.0, 0.0)
    assert rebound.impact_tangent((1.0, -1.0, 0.0), (0, 0, 0), n, D / 2) == pytest.approx(1.0)
    # ω×n = (−ω_z, 0, 0): the contact point moves at v − a ω×n = v + a ω_z x̂ = (1 + 2, −1, 0), tan θ = 3
    assert rebound.impact_tangent((1.0, -1.0, 0.0), (0, 0, 2 / (D / 2)), n, D / 2) == pytest.approx(3.0)
    assert rebound.impact_tangent((1.0, 0.5, 0.0), (0, 0, 0), n, D / 2) == math.inf   # separating


def test_regime_switches_at_the_walton_transition_angle():
    tan_c = 7 * MU * (1 + E) / (2 * (1 + BETA0))       # 0.5775
    assert rebound.regime(tan_c * 0.999, *CONTACT) == "no-slip"
    assert rebound.regime(tan_c * 1.001, *CONTACT) == "sliding"
    assert rebound.regime(1.0, *CONTACT) == "sliding"
    assert rebound.regime(1.0, E, MU, -0.5) == "no-slip"      # β0 = −0.5 doubles tan θc to 1.155


def test_rebound_measures_known_angles():
    n = (0.0, 1.0, 0.0)
    m = rebound.rebound_measures((1.0, -1.0, 0.0), (1.0, 1.0, 0.0), (0.0, 0.0, 3.0), n)
    assert m["angle_xy"] == pytest.approx(45.0)
    assert m["angle_tangent"] == pytest.approx(45.0)
    assert m["deflection"] == pytest.approx(0.0)
    assert m["speed_ratio"] == pytest.approx(1.0)
    assert m["spin"] == pytest.approx(3.0)
    # backwards rebound, tilted normal, lateral turn of 45°
    tilted = (math.sin(0.3), math.cos(0.3), 0.0)
    m = rebound.rebound_measures((1.0, -1.0, 0.0), (-0.5, 0.5, 0.0), (0, 0, 0), tilted)
    assert m["angle_xy"] == pytest.approx(135.0)
    assert m["angle_tangent"] == pytest.approx(math.degrees(math.asin((-0.5 * math.sin(0.3) + 0.5 * math.cos(0.3))
                                                                      / math.sqrt(0.5))))
    m = rebound.rebound_measures((2.0, -1.0, 0.0), (1.0, 0.5, 1.0), (0, 0, 0), n)
    assert m["deflection"] == pytest.approx(45.0)
    assert m["speed_ratio"] == pytest.approx(1.5 / math.sqrt(5.0))


def test_lateral_deflection_wraps_across_180_degrees():
    m = rebound.rebound_measures((-1.0, -1.0, -0.01), (-1.0, 1.0, 0.01), (0, 0, 0), (0, 1, 0))
    assert m["deflection"] == pytest.approx(-2 * math.degrees(math.atan(0.01)))
    d = rebound.differences({**m, "angle_xy": 179.0}, {**m, "angle_xy": -179.0})
    assert d["angle_xy"] == pytest.approx(-2.0)


def _walton(v, n):
    from salt_core.collision import walton_single

    return walton_single(*v, 0, 0, 0, *n, D / 2, *CONTACT)


def test_first_impact_compares_same_sphere_and_lists_the_others():
    n = (0.0, 1.0, 0.0)
    v = (0.3, -0.1, 0.0)                      # tan θ = 3: sliding
    out = _walton(v, n)
    ana = entry([collision(2, 0.01, (0, RC, 0), v, out[0:3], w_after=out[3:6])], [(0, 0, 0)] * 5)
    same = rebound.first_impact(ana, scene([contact(2, 0.01, 0.01 + TC, v, out[0:3], w_after=out[3:6])]), CONTACT)
    assert same.compared and same.regime == "sliding"
    assert all(abs(x) < 1e-12 for x in same.diff.values())
    # the DEM rebounds 1° steeper in the x–y plane
    s, c = math.hypot(out[0], out[1]), math.atan2(out[1], out[0]) + math.radians(1.0)
    steeper = rebound.first_impact(ana, scene([contact(2, 0.01, 0.01 + TC, v, (s * math.cos(c), s * math.sin(c), 0),
                                                       w_after=out[3:6])]), CONTACT)
    assert steeper.diff["angle_xy"] == pytest.approx(1.0)
    other = rebound.first_impact(ana, scene([contact(4, 0.01, 0.01 + TC, v, out[0:3], margin=True)]), CONTACT)
    assert not other.compared and "first sphere differs: salt_core 2, DEM 4 (margin sphere)" in other.reason
    none = rebound.first_impact(ana, scene([], status="left_bed"), CONTACT)
    assert none.reason == "no DEM contact (scene ended left_bed)"
    two = entry([collision(1, 0.01, (0, RC, 0), v, out[0:3], simultaneous=2),
                 collision(2, 0.01, (0, RC, 0), v, out[0:3], simultaneous=2)], [(0, 0, 0)] * 5)
    assert "touches 2 spheres at once" in rebound.first_impact(two, scene([]), CONTACT).reason


def test_sweep_difference_is_zero_when_the_dem_follows_walton():
    n = (0.0, 1.0, 0.0)
    v = (0.1, -0.3, 0.0)                      # tan θ = 1/3: no-slip
    out = _walton(v, n)
    ana = entry([collision(0, 0.01, (0, RC, 0), v, out[0:3])], [(0, 0, 0)])
    sweep = dem_runs.SweepRun(setup=None, results={1e-5: [(0, scene([contact(0, 0, TC, v, out[0:3],
                                                                              w_after=out[3:6])]))]})
    (reg, delta), = rebound.sweep_differences({0: ana}, sweep, CONTACT)[1e-5]
    assert reg == "no-slip" and delta == pytest.approx(0.0, abs=1e-12)


# --- sequences: ordering and classification -----------------------------------------------------------------

def test_canonical_sequence_orders_simultaneous_contacts_and_merges_repeats():
    events = [(0.0, 5, "a"), (0.5e-6, 2, "b"), (1.0, 2, "c"), (1.1, 2, "d"), (2.0, 7, "e")]
    assert sequences.canonical_sequence(events, 1e-6) == [(2, "b"), (5, "a"), (2, "d"), (7, "e")]
    assert [s for s, _ in sequences.canonical_sequence(events, 1e-7)] == [5, 2, 7]
    assert sequences.common_prefix([1, 2, 3], [1, 2, 4, 5]) == 2
    assert sequences.common_prefix([], [1]) == 0


def _pair(ana_spheres, dem_spheres, *, dem_dv=0.0, durations=None, modes=None, margin=(), bed=None, **scene_kw):
    """An entry with collisions on ``ana_spheres`` (1 ms apart) and a DEM scene with ``dem_spheres``."""
    bed = bed or [(k * D, 0.0, 0.0) for k in range(10)]
    v, va = (0.3, -0.2, 0.0), (0.3, 0.2, 0.0)
    rows = [collision(s, 1e-3 * (k + 1), (bed[s][0], RC, 0.0), v, va, mode=(modes or {}).get(k, 0))
            for k, s in enumerate(ana_spheres)]
    durations = durations or {}
    recs = [contact(s, 1e-3 * (k + 1), 1e-3 * (k + 1) + durations.get(k, 1.0) * IMPACT, v,
                    (va[0] + dem_dv * (k + 1), va[1], va[2]), position=(bed[s][0], RC, 0.0), margin=k in margin)
            for k, s in enumerate(dem_spheres)]
    return entry(rows, bed, n_sector=8), scene(recs, **scene_kw)


def compare(e, s):
    return sequences.compare_entry(e, s, IMPACT, TC)


def test_identical_entries_agree_without_a_cause():
    cmp = compare(*_pair([3, 4], [3, 4]))
    assert cmp.agrees and cmp.same_first(2) and cmp.cause == "" and cmp.dv == [0.0, 0.0]
    assert np.allclose(cmp.takeoff_ana, cmp.takeoff_dem)


def test_first_contact_differs_reports_both_gaps():
    bed = [(0.0, 0.0, 0.0), (0.1 * D + RC, 0.0, 0.0)] + [(5 * D, 0, 0)] * 8
    e = entry([collision(0, 1e-3, (0.0, RC, 0.0), (0.3, -0.2, 0), (0.3, 0.2, 0))], bed)
    # DEM touches sphere 1 from a point where sphere 0 is 0.2 d_s away
    s = scene([contact(1, 1e-3, 1e-3 + IMPACT, (0.3, -0.2, 0), (0.3, 0.2, 0), position=(bed[1][0], RC + 0.2 * D, 0))])
    cmp = compare(e, s)
    assert cmp.category == "first contact differs"
    gap_ana = (math.hypot(bed[1][0], RC) - RC) / D
    gap_dem = (math.hypot(bed[1][0], 1.2 * RC) - RC) / D
    assert f"{gap_ana:.3g} d_s away; the DEM hit 1 when 0 was {gap_dem:.3g} d_s" in cmp.cause


@pytest.mark.parametrize("kw, category, text", [
    (dict(margin=(1,)), "DEM margin sphere", "DEM hit margin sphere 5 outside the analytic sector after 1 agreeing"),
    (dict(durations={0: 10.0}), "DEM enduring contact", "lasted 10.0 impact durations"),
    (dict(modes={1: 1}), "salt_core enduring contact", "salt_core was rolling on sphere 3 before its next"),
    (dict(dem_dv=0.01), "divergence", "divergence after collision 1: sensitivity, |Δv'| = 0.01 m/s"),
])
def test_divergence_after_an_agreeing_collision_is_classified(kw, category, text):
    cmp = compare(*_pair([3, 4], [3, 5], **kw))
    assert not cmp.same_sequence and cmp.prefix == 1
    assert cmp.category == category and text in cmp.cause, cmp.cause


def test_divergence_reports_the_growth_of_the_velocity_difference_and_the_miss():
    e, s = _pair([3, 4, 6], [3, 4, 5], dem_dv=0.01)
    s.samples = [[2.5e-3, 4 * D, RC + 0.5 * D, 0, 0, 0, 0, 0, 0, 0]]   # after collision 2, above sphere 4
    cmp = compare(e, s)
    assert cmp.dv == pytest.approx([0.01, 0.02])
    miss = (math.hypot(2 * D, 1.5 * D) - RC) / D
    gap = (math.hypot(6 * D - 5 * D, RC) - RC) / D      # sphere 5 seen from salt_core's contact with 6
    assert cmp.cause == (f"divergence after collision 2: sensitivity, |Δv'| grew from 0.01 to 0.02 m/s; the contact "
                         f"normals differed by up to 0° (collision 1, salt_core's |v_n|/|v| = 0.55); salt_core hit "
                         f"6 next; the DEM path came within {miss:.3g} d_s of it and hit 5 first, {gap:.3g} d_s from "
                         f"salt_core's path at its collision")
    s.collisions[1]["normal"] = [math.sin(math.radians(3.0)), math.cos(math.radians(3.0)), 0.0]
    assert "normals differed by up to 3° (collision 2," in compare(e, s).cause
    # a sample after the DEM's contact with 5 does not count as a miss of 6
    s.samples.append([3.5e-3, 6 * D, RC + 0.01 * D, 0, 0, 0, 0, 0, 0, 0])
    assert f"came within {miss:.3g} d_s" in compare(e, s).cause
    s.samples.append([2.9e-3, 6 * D, RC + 0.01 * D, 0, 0, 0, 0, 0, 0, 0])
    assert "came within 0.01 d_s of it" in compare(e, s).cause and compare(e, s).cause.endswith("(grazing)")


@pytest.mark.parametrize("status, outcome, category", [
    ("failed", "left_zone", "DEM failed"), ("left_zone", "run_ended", "analytic truncated"),
    ("time_limit", "left_zone", "DEM time limit"), ("left_bed", "left_zone", "DEM left the bed"),
    ("stuck", "left_zone", "outcome")])
def test_endings_are_classified(status, outcome, category):
    e, s = _pair([3], [3], status=status, message="boom\nmore")
    e.outcome = outcome
    cmp = compare(e, s)
    assert not cmp.agrees and cmp.category == category
    if status == "failed":
        assert cmp.cause == "DEM scene failed: boom"


def test_a_dem_ending_after_the_sequences_parted_is_classified_by_the_parting():
    cmp = compare(*_pair([3, 4, 6], [3, 5], dem_dv=0.01, status="time_limit"))
    assert cmp.category == "divergence" and "and hit 5" in cmp.cause
    cmp = compare(*_pair([3, 4, 6], [3, 4], status="time_limit"))
    assert cmp.category == "DEM time limit" and "after 2 collisions agreeing with salt_core's 3" in cmp.cause


def test_marginal_zone_exit_needs_a_dem_apex_close_to_the_zone_top():
    e, s = _pair([3], [3], status="left_bed")
    top = e.zone[1]
    s.samples = [[0.5e-3, 0, 0.0, 0] + [0] * 6, [2e-3, 0, top - 0.05 * D, 0] + [0] * 6]
    cmp = compare(e, s)
    assert cmp.category == "marginal zone exit" and "peaked 0.05 d_s below the zone top" in cmp.cause
    s.samples = [[2e-3, 0, top - 0.5 * D, 0] + [0] * 6]
    assert compare(e, s).category == "DEM left the bed"


def test_open_dem_contact_without_velocity_is_unclassified():
    e, s = _pair([3, 4], [])
    s.open_contacts = [contact(3, 1e-3, None, (0.3, -0.2, 0), None)]
    s.status = "left_zone"
    s.collisions = [contact(6, 5e-3, 6e-3, (0.3, -0.2, 0), (0.3, 0.2, 0))]
    s.t_final = 1e-3 + IMPACT           # the open contact is as short as an impact: not an enduring one
    cmp = compare(e, s)
    assert cmp.seq_dem == [3, 6] and cmp.category == "unclassified"


def _reference_check(ana, dem, ref, ref_status="left_zone"):
    """The reference check of entries whose salt_core, DEM and reference-DEM sequences are ``ana``, ``dem``,
    ``ref`` (lists of sphere lists); ``ref_status``: the reference scenes' status, one for all or a list."""
    from types import SimpleNamespace

    comps = [compare(*_pair(a, d)) for a, d in zip(ana, dem)]
    statuses = [ref_status] * len(ref) if isinstance(ref_status, str) else ref_status
    refs = [_pair(r, r, status=s)[1] for r, s in zip(ref, statuses)]
    setup = SimpleNamespace(tc=TC, reference_tc=TC / 2, dt_fraction=50.0)
    return sequences._reference(comps, SimpleNamespace(reference=refs), setup)


def test_a_dem_that_goes_towards_salt_core_as_its_contact_shortens_passes_the_reference_check():
    # 60 entries: at the shorter contact the DEM leaves its own sequence for salt_core's in 6 entries and salt_core's
    # for its own in 6 others; salt_core and the DEM at the main tc part in 12
    ana = [[1, 2, 3]] * 48 + [[1, 4]] * 6 + [[1, 2, 3]] * 6
    dem = [[1, 2, 3]] * 48 + [[1, 5]] * 6 + [[1, 6]] * 6
    ref = [[1, 2, 3]] * 48 + [[1, 4]] * 6 + [[1, 6]] * 6
    table, check = _reference_check(ana, dem, ref)
    assert check.passed, check.value
    assert check.value.startswith("with salt_core 54/60, with the DEM at 1e-05 s 54/60; difference +0.0 points")
    assert "salt_core and the DEM at 1e-05 s: 48/60" in check.detail
    assert [row[1] for row in table.rows] == ["48/60", "54/60", "54/60", "48/60"]


def test_salt_core_parting_from_a_converged_dem_fails_the_reference_check():
    ana = [[1, 2, 3]] * 40 + [[1, 4]] * 20
    dem = [[1, 2, 3]] * 60
    table, check = _reference_check(ana, dem, dem)
    assert not check.passed
    assert "difference -33.3 points" in check.value and "with the DEM at 1e-05 s only 20" in check.detail
    # undecided reference scenes are left out, and more than 2 % of them fail the check
    _, check = _reference_check(dem, dem, dem, ref_status="time_limit")
    assert not check.passed and check.value == "no entry decided in both DEM runs"
    _, check = _reference_check(dem, dem, dem, ref_status=["left_bed"] * 2 + ["left_zone"] * 58)   # 3.3 %
    assert not check.passed and check.value.startswith("with salt_core 58/58, with the DEM at 1e-05 s 58/58")
    assert check.detail.endswith("reference scenes undecided: 2")
    _, check = _reference_check(dem, dem, dem, ref_status=["left_bed"] + ["left_zone"] * 59)       # 1.7 %
    assert check.passed


def test_a_reference_scene_is_the_same_scene_with_a_shorter_contact():
    from yade_scenes.spec import BedSphere, ContactLaw, SceneSpec

    spec = SceneSpec(name="e0", d_s=D, rho_s=2650.0, state0=(0.0, 0.01, 0.0, 0.2, -0.1, 0.0, 0.0, 0.0, 0.0),
                     bed=(BedSphere(index=0, centre=(0.0, 0.0, 0.0), d=D),), contact=ContactLaw(tc=2e-5),
                     dt=4e-7, t_max=0.1)
    ref = dem_runs.reference_scene(spec, 1e-5, 50.0)
    assert (ref.name, ref.contact.tc, ref.dt) == ("e0_ref", 1e-5, pytest.approx(2e-7, rel=1e-12))
    assert (ref.contact.en, ref.contact.et, ref.bed, ref.state0) == (spec.contact.en, spec.contact.et, spec.bed,
                                                                     spec.state0)
    for bad in (-1e-5, 1e-5, math.nan):
        with pytest.raises(ValueError, match=r"`reference_tc` must be a contact time in \[0, tc = 1e-05 s\) \(0: no "
                                             rf"reference run; got {bad!r}\)"):
            dem_runs.DemSetup(preset="tiny", seed=1, u_star=0.07, n_entries=2, tc=1e-5, t_max=0.1,
                              sweep_tcs=(1e-5,), n_sweep=1, reference_tc=bad)


def test_setup_validation_names_the_parameter():
    with pytest.raises(ValueError, match=r"`n_sweep` must be an integer in \[0, n_entries = 2\] \(got 3\)"):
        dem_runs.DemSetup(preset="tiny", seed=1, u_star=0.07, n_entries=2, tc=1e-5, t_max=0.1, sweep_tcs=(1e-5,),
                          n_sweep=3)
    with pytest.raises(ValueError, match=r"`sweep_dt_fraction` must be >= 20.*got 10"):
        dem_runs.DemSetup(preset="tiny", seed=1, u_star=0.07, n_entries=2, tc=1e-5, t_max=0.1, sweep_tcs=(1e-5,),
                          n_sweep=1, sweep_dt_fraction=10)


# --- both parts with the real YADE --------------------------------------------------------------------------

@pytest.fixture(scope="module")
def parts(tmp_path_factory):
    from yade_scenes.runner import find_yade

    find_yade()
    work = tmp_path_factory.mktemp("work")     # the report's layout: work/<key>/ per part
    preset = Preset("tiny")
    first = rebound.run(preset, work / "rebound")
    second = sequences.run(preset, work / "sequences")
    return first, second, work


@pytest.mark.yade
@pytest.mark.slow
def test_rebound_part_on_tiny_meets_its_tolerances(parts):
    sec = parts[0]
    assert sec.key == "rebound" and sec.figures and sec.tables
    slide = next(c for c in sec.checks if "sliding regime" in c.name)
    # every sliding entry of tiny lies below the tolerance; fewer than 6 cannot decide the median
    n_slide, exceed = (int(x) for x in re.search(r"over (\d+) entries \((\d+) at or above", slide.value).groups())
    assert exceed == 0 and slide.passed is (True if n_slide >= 6 else None), (slide.value, slide.detail)
    assert all(c.passed for c in sec.checks if c is not slide), [(c.name, c.value) for c in sec.checks]
    compared = sec.tables[0].rows
    assert sum(int(r[3]) for r in compared if r[1].startswith("Δ rebound angle")) >= 1


@pytest.mark.yade
@pytest.mark.slow
def test_sequences_part_on_tiny_reuses_the_run_and_lists_every_disagreement(parts):
    sec = parts[1]
    assert any("(cached run)" in k for k in sec.timings)       # one YADE run for both parts
    # on tiny's 4 entries the agreement fraction is a coin toss (2 of 4 agree on some trajectories) and one
    # undecided scene is 25 %: those checks must state the fractions they judged; every other check must pass
    from salt_core.analysis import wilson_interval

    agree = next(c for c in sec.checks if c.name == "the sequence of bed spheres agrees in most entries")
    k, n = (int(v) for v in agree.value.split(" = ")[0].split("/"))
    p_seq, lo, hi = wilson_interval(k, n)
    assert agree.passed is (True if p_seq >= sequences.AGREEMENT_TOLERANCE and lo >= sequences.AGREEMENT_LOWER
                            else False if hi < sequences.AGREEMENT_TOLERANCE else None), agree.value
    undecided = next(c for c in sec.checks if c.name == "DEM scenes that end undecided")
    k, n = (int(v) for v in undecided.value.split(" (")[0].split(" of "))
    assert n == 4 and undecided.passed == (k <= sequences.UNDECIDED_MAX * n), undecided.value
    others = [c for c in sec.checks if c not in (agree, undecided)]
    assert others and all(c.passed for c in others), [(c.name, c.value, c.detail) for c in others]
    table = sec.tables[0]
    n_bad = int(table.caption.split(" of ")[0])
    assert len(table.rows) == n_bad
    assert all(row[4] != "unclassified" and row[5] for row in table.rows)
    assert len(list((parts[2] / "dem_runs").glob("entries-tiny-*.json"))) == 1


@pytest.mark.yade
@pytest.mark.slow
def test_the_reference_run_at_a_shorter_contact_is_cached_and_compared(tmp_path):
    from yade_scenes.runner import find_yade
    from comparisons.config import config_from_dict

    find_yade()
    preset = Preset("tiny", processes=1, config=config_from_dict({"dem": {"reference_tc": 1.5e-5}}))
    sec = sequences.run(preset, tmp_path / "sequences")
    run = dem_runs.entry_run(preset, tmp_path / "sequences", cached_only=True)
    assert run.cached and len(run.reference) == len(run.pairs) == 4
    assert all(r.name.endswith("_ref") for r in run.reference)
    check = next(c for c in sec.checks if c.name.startswith("the DEM at tc = 1.5e-05 s has salt_core's sequence"))
    n = int(check.value.split("/")[1].split(",")[0])   # "with salt_core k/n, ..."
    undecided = sum(r.status in sequences.UNDECIDED_STATUSES for r in run.reference)
    assert n + undecided <= 4 and "reference scenes undecided: " in check.detail
    table = next(t for t in sec.tables if t.title.startswith("Sequences: salt_core against the DEM, and the DEM"))
    assert table.rows[1][0] == "the DEM at tc = 3e-05 s and at 1.5e-05 s"
    assert sec.parameters["reference DEM run, tc [s]"] == 1.5e-5
