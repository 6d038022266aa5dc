"""Turbulent fluctuations as frozen eddies (flow.turbulence = "eddies", salt_core.turbulence).

What is promised: the draws have the stated intensities (at three heights), zero mean and the stated eddy sizes and
lifetimes; a point at rest sees the log law on time average; the draws of eddy k depend on the run's key and k
alone (a replay gives the same bits); the eddies change the force as a break of the law, located; a grain at rest
is tested again at every eddy change: a strong enough eddy moves it, weak ones leave it at rest until it is stuck.
"""

import math

import numpy as np
import pytest
from scipy import stats

from salt_core import turbulence as tb
from salt_core.layouts import M_TURB_U, M_TURB_V, M_TURB_W, M_Y_REF
from salt_core.params import SaltationParams
from salt_core.saltation import model_vector, simulate

EDDIES = {"turbulence": "eddies"}
KEY = 123456789012345


def _model(**flow):
    m = model_vector(SaltationParams().replace(flow={**EDDIES, "u_star": 0.05, "depth": 0.2, **flow}))
    m[tb.M_EDDY_KEY] = float(KEY)
    return m


def _draws(model, y, n, v=(0.0, 0.0, 0.0)):
    """(fluctuations (n, 3), lives (n,)) of eddies 0..n-1 born at height y with the grain's velocity v."""
    state = np.array([0.0, y, 0.0, *v, 0.0, 0.0, 0.0])
    out, life = np.empty((n, 3)), np.empty(n)
    from salt_core.dynamics import centre_flow
    u_mean = centre_flow(y, model)[0]
    for k in range(n):
        life[k] = tb.begin_eddy(k, state, u_mean, model)
        out[k] = model[M_TURB_U], model[M_TURB_V], model[M_TURB_W]
    return out, life


def test_the_hash_stays_below_two_to_the_63_and_is_uniform():
    u = np.array([tb.eddy_uniform(KEY, k, j) for k in range(5000) for j in range(4)])
    assert 0.0 < u.min() and u.max() < 1.0
    assert stats.kstest(u, "uniform").pvalue > 1e-3
    # neighbouring keys and counters give unrelated draws
    a = np.array([tb.eddy_uniform(KEY, k, 0) for k in range(3000)])
    b = np.array([tb.eddy_uniform(KEY + 1, k, 0) for k in range(3000)])
    assert abs(np.corrcoef(a, b)[0, 1]) < 0.06
    assert abs(np.corrcoef(a[:-1], a[1:])[0, 1]) < 0.06


#: the intensity test's intervals: 95 % for the family of its 18 (3 heights x 3 components x variance and mean),
#: so that the test as a whole is a 95 % statement (Bonferroni)
FAMILY = 18
LEVEL = 1.0 - 0.05 / FAMILY


@pytest.mark.parametrize("height", [0, 1, 2])
def test_fluctuations_have_the_stated_intensities_and_zero_mean(height):
    eta_rel = (0.02, 0.1, 0.5)[height]
    model = _model()
    model[tb.M_EDDY_KEY] = float(KEY + height)        # an independent sample at each height
    h = 0.2
    y = model[M_Y_REF] + eta_rel * h
    fl, _ = _draws(model, y, 20000)
    sigma = 0.05 * math.exp(-eta_rel) * np.array([2.30, 1.27, 1.63])
    n = len(fl)
    a = 1.0 - LEVEL
    for j in range(3):
        x = fl[:, j]
        # the sample variance's interval (chi-square) holds the stated one, the mean's (t) holds 0
        s2 = x.var(ddof=1)
        lo, hi = (n - 1) * s2 / stats.chi2.ppf(1 - a / 2, n - 1), (n - 1) * s2 / stats.chi2.ppf(a / 2, n - 1)
        assert lo <= sigma[j] ** 2 <= hi, (j, math.sqrt(lo), sigma[j], math.sqrt(hi))
        half = stats.t.ppf(1 - a / 2, n - 1) * math.sqrt(s2 / n)
        assert abs(x.mean()) <= half, (j, x.mean(), half)
        assert stats.kstest(x / sigma[j], "norm").pvalue > a
    assert tuple(tb.intensities(y, model)) == pytest.approx(tuple(sigma), rel=1e-12)


def test_eddy_size_and_lifetime_are_the_stated_ones():
    model = _model(eddy_size=0.7, eddy_lifetime=1.5)
    y = model[M_Y_REF] + 0.01
    size, life = tb.eddy_scales(y, model)
    su, sv, sw = tb.intensities(y, model)
    assert size == pytest.approx(0.7 * 0.41 * 0.01, rel=1e-12)
    assert life == pytest.approx(1.5 * size / math.sqrt((su ** 2 + sv ** 2 + sw ** 2) / 3.0), rel=1e-12)
    # a grain carried at the mean flow never crosses its eddy: the eddy's own lifetime
    from salt_core.dynamics import centre_flow
    u = centre_flow(y, model)[0]
    _, lives = _draws(model, y, 5, v=(u, 0.0, 0.0))
    assert lives == pytest.approx(life, rel=1e-12)
    # a grain at rest in a fast flow crosses it first: Gosman & Ioannides' crossing time
    _, lives = _draws(_model(u_star=0.3, eddy_lifetime=10.0), y, 3)
    assert (lives < 10.0 * size / math.sqrt((su ** 2 + sv ** 2 + sw ** 2) / 3.0)).all()
    assert lives == pytest.approx(lives[0], rel=1e-12)            # the same for every eddy: no bias of the draws


def test_a_point_at_rest_sees_the_log_law_on_time_average():
    model = _model()
    from salt_core.dynamics import centre_flow
    for eta in (0.005, 0.02, 0.08):
        y = model[M_Y_REF] + eta
        fl, lives = _draws(model, y, 3000)
        u = centre_flow(y, model)[0] + fl[:, 0]
        w = lives / lives.sum()
        mean = float((w * u).sum())
        # the time average's 95 % interval (lives equal here: the plain mean's) holds the log law
        half = 1.96 * float(np.sqrt((w * w * (u - mean) ** 2).sum()))
        assert abs(mean - centre_flow(y, model)[0]) <= half


#: a pocket of three touching spheres (d_s = d_b = 5 mm) and the height at which a grain rests in it
_R0 = 0.005 / math.sqrt(3.0)
POCKET = [(_R0 * math.cos(a), 0.0, _R0 * math.sin(a)) for a in (0.0, 2.0944, 4.18879)]
Y_REST = math.sqrt(0.005 ** 2 - _R0 ** 2)


def _windy(seed, **flow):
    p = SaltationParams().replace(flow={**EDDIES, "u_star": 0.1, **flow}, numerics={"max_jumps": 15})
    return simulate(p, np.random.default_rng(seed))


def test_a_replay_of_the_same_seed_gives_the_same_bits_and_another_seed_other_eddies():
    a, b, c = _windy(11), _windy(11), _windy(12)
    assert a.counters["eddies"] > 20
    for x, y in ((a.final_state, b.final_state), (a.jumps, b.jumps), (a.collisions, b.collisions)):
        assert np.array_equal(x, y)
    assert a.counters == b.counters
    assert not np.array_equal(a.jumps[:, :4], c.jumps[:, :4])


def test_zero_intensities_are_the_mean_flow_with_other_steps():
    """Eddies of zero intensity: the same forces, steps that end at every eddy's end. On a fixed bed (no bed
    draws) the grain dropped off-centre onto three spheres bounces, slides and falls over their edge as in the
    calm flow, to the integrator's tolerance."""
    p = SaltationParams().replace(flow={"u_star": 0.02})
    state0 = [0.00005, 0.009, 0.00002, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
    calm = simulate(p, np.random.default_rng(10), bed=POCKET, state0=state0)
    zero = simulate(p.replace(flow={**EDDIES, "intensity_u": 0.0, "intensity_v": 0.0, "intensity_w": 0.0}),
                    np.random.default_rng(10), bed=POCKET, state0=state0)
    assert calm.counters["eddies"] == 0 and zero.counters["eddies"] > 100
    assert zero.status == calm.status == "passed_through"
    assert len(zero.collisions) == len(calm.collisions) >= 10
    assert zero.collisions[:, 0] == pytest.approx(calm.collisions[:, 0], abs=1e-6)
    assert zero.final_state[:3] == pytest.approx(calm.final_state[:3], abs=1e-6)


def test_a_run_started_inside_an_entrys_eddy_repeats_that_entry_on_its_spheres():
    """simulate(..., eddy=entry.eddy): a fixed-bed run from a random-bed run's entry state, in the eddy the grain
    was in there and the later ones by index, hits the same spheres at the same times (the DEM cross-check's
    salt_core side); with a new key of its own it goes its own way on many of them."""
    from salt_core.saltation import COLLISION_COLUMNS, bed_entries

    p = SaltationParams().replace(flow={**EDDIES, "u_star": 0.06})
    col = COLLISION_COLUMNS.index
    same, new_key_same, worst = 0, 0, 0.0
    entries = bed_entries(p, 3, 30)
    for e in entries:
        key, index, end, fluct = e.eddy
        for eddy in ((key, index, end - e.t0, fluct), None):
            run = simulate(p, 0, state0=e.state0, bed=e.sector.centres, eddy=eddy, record_path=False)
            c = run.collisions[run.collisions[:, col("sector")] == 0]
            hit = c[:, col("sphere")].tolist() == e.collisions[:, col("sphere")].tolist()
            if eddy is None:
                new_key_same += hit
            elif hit:
                same += 1
                worst = max(worst, float(np.abs(c[:, col("t")] + e.t0 - e.collisions[:, col("t")]).max()))
    assert same == len(entries) and worst < 1e-6
    assert new_key_same < 0.8 * len(entries)


@pytest.mark.parametrize("eddy, message", [
    ((KEY, 0, 0.1, (0.0, 0.0, 0.0)), "`eddy` needs flow.turbulence = 'eddies' (got 'none')"),
    ((KEY, -1, 0.1, (0.0, 0.0, 0.0)), "`eddy` must be (key: an integer in [0, 2**53), index: an integer >= 0"),
    ((KEY, 0, 0.0, (0.0, 0.0, 0.0)), "end: a time > 0 s"),
    ((KEY, 0, 0.1, (0.0, math.nan, 0.0)), "(u', v', w'): three finite velocities in m/s) (got "),
    ((KEY, 0, 0.1), "`eddy` must be (key"),
])
def test_a_run_refuses_an_eddy_it_cannot_start_in(eddy, message):
    flow = {} if "needs" in message else EDDIES
    with pytest.raises(ValueError) as err:
        simulate(SaltationParams().replace(flow=flow), 0, eddy=eddy)
    assert message in str(err.value)


def _pocket_run(intensity, stuck_time=1.0, u_star=0.04, seed=10, **more):
    """A grain set down in the pocket (1e-7 m above its resting height): the mean flow at u* = 0.04 m/s cannot move
    it (without eddies it is stuck at once)."""
    flow = {"u_star": u_star}
    if intensity is not None:
        flow.update(turbulence="eddies", intensity_u=intensity, intensity_v=intensity, intensity_w=intensity,
                    stuck_time=stuck_time, **more)
    p = SaltationParams().replace(flow=flow, numerics={"t_max": 5.0})
    return simulate(p, np.random.default_rng(seed), bed=POCKET, state0=[0.0, Y_REST + 1e-7, 0.0, 0, 0, 0, 0, 0, 0])


def test_without_eddies_the_pocket_holds_the_grain_at_once():
    run = _pocket_run(None)
    assert run.status == "stuck" and run.t_end < 0.01
    assert run.counters["eddies"] == 0 and run.regimes["rest"][0] == 0.0


def test_a_grain_at_rest_stays_under_weak_eddies_until_it_is_stuck():
    run = _pocket_run(0.05)
    assert run.status == "stuck"
    assert run.counters["reentrainments"] == 0
    assert run.counters["eddies"] > 100                      # the rest was tested again at each of them
    # stuck once it had rested stuck_time, at the first eddy change after that
    assert 1.0 <= run.regimes["rest"][0] < 1.0 + 0.05
    assert run.final_state[:3] == pytest.approx([0.0, Y_REST, 0.0], abs=1e-6)   # where it came to rest
    assert np.all(run.final_state[3:] == 0.0)


def test_a_strong_eddy_sets_a_resting_grain_moving_out_of_its_pocket():
    run = _pocket_run(5.0)
    assert run.counters["reentrainments"] >= 1
    assert run.regimes["rest"][0] > 0.0                     # it had come to rest first
    assert run.final_state[0] > 0.005                        # carried downstream, out of the pocket
    assert run.status == "passed_through"                    # over the edge of the three-sphere bed


def test_a_grain_rattling_in_its_pocket_rests_on_within_its_drift():
    """Under eddies of intensity 2.0 the held test fails now and then: the grain is re-entrained, rattles and comes
    to rest again in the same pocket. With rest_drift 0 each such move ends its rest, so that it never rests 0.3 s
    in a row; with the default (0.01 d_s) the rest goes on across them and it is stuck after 0.3 s, where it
    began."""
    strict = _pocket_run(2.0, stuck_time=0.3, rest_drift=0.0)
    assert strict.status != "stuck" and strict.counters["reentrainments"] > 20
    drift = _pocket_run(2.0, stuck_time=0.3)
    assert drift.status == "stuck" and drift.counters["reentrainments"] >= 1
    assert drift.t_end == pytest.approx(0.3, abs=0.01)
    assert drift.final_state[:3] == pytest.approx([0.0, Y_REST, 0.0], abs=0.0001 * 0.005)


def test_stuck_time_zero_is_the_calm_flow_definition_of_stuck():
    run = _pocket_run(5.0, stuck_time=0.0)
    assert run.status == "stuck" and run.counters["reentrainments"] == 0
    assert run.t_end < 0.01


# -- the same eddies in YADE ----------------------------------------------------------------------------------------

def _flight_scene(run, params, t_max):
    """A YADE scene of ``run``'s free flight from its release (no bed), with the run's eddies: eddy 0 as salt_core
    drew it at the release."""
    from salt_core.dynamics import centre_flow
    from yade_scenes.spec import ContactLaw, SceneSpec

    model = model_vector(params)
    model[tb.M_EDDY_KEY] = float(run.eddy_key)
    state0 = run.state0
    life = tb.begin_eddy(0, state0, centre_flow(state0[1], model)[0], model)
    fluct = (model[M_TURB_U], model[M_TURB_V], model[M_TURB_W])
    model[M_TURB_U] = model[M_TURB_V] = model[M_TURB_W] = 0.0
    return SceneSpec(name="flight", d_s=params.particle.diameter, rho_s=params.particle.density,
                     state0=tuple(state0), gravity=params.gravity_vector, model=tuple(model),
                     contact=ContactLaw(tc=1e-4), dt=1e-6, t_max=t_max, contact_inertia="M",
                     eddies=(run.eddy_key, 0, life, fluct))


@pytest.mark.yade
def test_a_yade_flight_meets_the_same_eddies_as_salt_core(tmp_path):
    """A free flight through some thirty eddies: YADE's leap-frog (dt = 1e-6 s) with the scene's eddies ends where
    salt_core's does, to the leap-frog's error; with another run's key (other draws) it ends elsewhere."""
    from yade_scenes.runner import find_yade, run_scenes

    find_yade()
    params = SaltationParams().replace(flow={**EDDIES, "u_star": 0.1, "eddy_size": 0.1}, numerics={"t_max": 0.05},
                                       start={"height_rel": 5.0, "velocity_rel": 0.0})
    run = simulate(params, np.random.default_rng(4))
    other = simulate(params, np.random.default_rng(5))
    assert run.status == "suspended" and run.counters["eddies"] > 20       # in flight all along
    same, wrong = _flight_scene(run, params, 0.05), _flight_scene(other, params, 0.05)
    wrong = type(wrong)(**{**wrong.__dict__, "state0": same.state0, "name": "other eddies"})
    res = run_scenes([same, wrong], tmp_path, processes=2, timeout=300)
    assert [r.status for r in res] == ["time_limit", "time_limit"], [r.message for r in res]
    assert res[0].counters["eddies"] == run.counters["eddies"] - 1
    x_dem, x_ana = np.array(res[0].final_state[:6]), run.final_state[:6]
    scale = np.abs(x_ana).max()
    assert np.abs(x_dem - x_ana).max() < 1e-3 * scale
    assert np.abs(np.array(res[1].final_state[:6]) - x_ana).max() > 1e-2 * scale


def _pocket_scene(intensity, rest_drift, key=77):
    """salt_core's run and the YADE scene of a grain set down in the pocket under eddies of ``intensity``
    (u* = 0.04 m/s, stuck after a rest of 0.3 s), eddy 0 the same in both."""
    from salt_core.dynamics import centre_flow
    from yade_scenes.spec import BedSphere, ContactLaw, SceneSpec, StopRules

    p = SaltationParams().replace(flow={"u_star": 0.04, **EDDIES, "intensity_u": intensity, "stuck_time": 0.3,
                                        "intensity_v": intensity, "intensity_w": intensity},
                                  numerics={"t_max": 2.0})
    model = model_vector(p)
    model[tb.M_EDDY_KEY] = float(key)
    state0 = np.array([0.0, Y_REST + 1e-7, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0])
    life = tb.begin_eddy(0, state0, centre_flow(state0[1], model)[0], model)
    fluct = (model[M_TURB_U], model[M_TURB_V], model[M_TURB_W])
    model[M_TURB_U] = model[M_TURB_V] = model[M_TURB_W] = 0.0
    run = simulate(p, 0, bed=POCKET, state0=state0, eddy=(key, 0, life, fluct))
    spec = SceneSpec(name=f"pocket {intensity} {rest_drift}", d_s=0.005, rho_s=2650.0, state0=tuple(state0),
                     gravity=p.gravity_vector, model=tuple(model),
                     bed=tuple(BedSphere(index=k, centre=c, d=0.005) for k, c in enumerate(POCKET)),
                     contact=ContactLaw(e=0.65, mu=0.1, beta0=0.0, tc=2e-4), dt=2e-4 / 25, t_max=2.0,
                     zone=(-0.005, 0.015), stop=StopRules(stuck_time=0.3, rest_drift=rest_drift),
                     eddies=(key, 0, life, fluct), contact_inertia="M", dt_free=5e-5, force_interval=2e-4,
                     near_force_steps=4)
    return run, spec


@pytest.mark.yade
def test_a_dem_grain_that_rocks_in_its_pocket_at_eddy_changes_rests_within_its_drift(tmp_path):
    """Under eddies whose force changes come as steps, salt_core's rigid contacts hold the grain at every change
    (no re-entrainment, stuck after 0.3 s of rest); the DEM's soft contacts answer each step with an overshoot
    that opens a contact for a moment. Counted as a break of the rest, that puts the DEM's stuck later; with the
    rest held while the centre stays within 0.01 d_s of its place (the export's rule with eddies) it is stuck
    when salt_core is."""
    from yade_scenes.runner import find_yade, run_scenes

    find_yade()
    run, strict = _pocket_scene(1.0, None)
    _, drifting = _pocket_scene(1.0, 5e-5)
    assert run.status == "stuck" and run.counters["reentrainments"] == 0
    assert run.t_end == pytest.approx(0.3, abs=0.01)
    res_strict, res_drift = run_scenes([strict, drifting], tmp_path, processes=2, timeout=600)
    assert res_strict.status == res_drift.status == "stuck", (res_strict.message, res_drift.message)
    assert len(res_strict.collisions) > 20 and res_strict.t_final > 0.5       # it rocked, and rested later
    assert res_drift.t_final == pytest.approx(run.t_end, abs=0.01)
    assert "the centre within 5e-05 m of one place" in res_drift.message
    assert np.allclose(res_drift.final_state[:3], run.final_state[:3], atol=5e-6)


@pytest.mark.parametrize("drift", [0.0, -1e-5, math.inf, "5e-5"])
def test_a_rest_drift_must_be_a_positive_distance(drift):
    from yade_scenes.spec import StopRules

    with pytest.raises(ValueError, match=r"`rest_drift` must be a positive finite number \[m\] \(got "):
        StopRules(rest_drift=drift)


def test_a_scene_refuses_eddies_it_cannot_impose():
    from yade_scenes.spec import SceneSpec

    p = SaltationParams().replace(flow=EDDIES)
    m = tuple(model_vector(p))
    base = dict(name="x", d_s=0.005, rho_s=2650.0, state0=(0, 0.01, 0, 0, 0, 0, 0, 0, 0), model=m, t_max=0.1)
    with pytest.raises(ValueError, match="the model has eddy fluctuations on: give `eddies`"):
        SceneSpec(**base)
    with pytest.raises(ValueError, match="`eddies` needs a model with eddy fluctuations on"):
        SceneSpec(**{**base, "model": tuple(model_vector(SaltationParams())), "eddies": (1, 0, 0.01, (0, 0, 0))})
    with pytest.raises(ValueError, match=r"`eddies` end = 0.0 s must be after the start t0 = 0.0 s"):
        SceneSpec(**base, eddies=(1, 0, 0.0, (0, 0, 0)))


# -- the report's turbulence part -----------------------------------------------------------------------------------

def test_the_dispersion_exponent_is_one_for_a_random_walk_and_two_for_a_drift():
    from comparisons.turbulence import dispersion_exponent, dispersion_interval

    rng = np.random.default_rng(2)
    walk = [(np.arange(1, 61) * 0.01, np.cumsum(rng.normal(0.0, 1e-3, 60))) for _ in range(400)]
    drift = [(np.arange(1, 61) * 0.01, np.arange(1, 61) * 0.01 * rng.normal(0.0, 0.1)) for _ in range(400)]
    assert dispersion_exponent(walk) == pytest.approx(1.0, abs=0.1)
    assert dispersion_exponent(drift) == pytest.approx(2.0, abs=0.1)    # (the spread of X within a bin)
    a, lo, hi = dispersion_interval(walk, np.random.default_rng(3), 100)
    assert lo <= 1.0 <= hi and lo < a < hi
    assert math.isnan(dispersion_exponent([]))


def test_the_turbulence_part_compares_the_same_runs_without_and_with_eddies(tmp_path):
    from comparisons import turbulence
    from comparisons.sections import Preset

    section = turbulence.run(Preset("tiny", processes=1), tmp_path)
    assert not section.error, section.error
    titles = [t.title for t in section.tables]
    assert titles[0] == "The same runs without and with eddies"
    assert "Lateral dispersion exponent α (var Z ∝ X^α)" in titles
    assert any(t.startswith("Sticking onset") for t in titles)
    assert all(c.passed for c in section.checks), [(c.name, c.value) for c in section.checks]
    rows = section.tables[0].rows
    assert len(rows) == 2 and all(r[4].startswith(("+", "-")) for r in rows)      # a difference with its interval
    assert "Checks of the published relations that change their verdict with eddies" in section.summary
