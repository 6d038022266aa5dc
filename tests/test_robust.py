"""Robust over the parameter space: bed entries of any length (the sector as a moving window), motion inside the zone
as a measured regime, chatter and wedges that end physically, and the jump definition users choose.

The named cases are parameter sets of the fuzz harness (salt_core.fuzz) that once ended `failed`: a light grain
that hops inside the zone for its whole life, a coarse grain rolling and sliding over a fine cubic bed, a grain
that grazes a crest where its normal force vanishes, and a grain wedged between two spheres with high friction.
"""

import warnings

import numpy as np
import pytest

from salt_core import layouts as L
from salt_core.fuzz import _one
from salt_core.params import SaltationParams
from salt_core.saltation import COLLISION_COLUMNS, simulate

#: the fuzz harness's earlier parameter space, where the hard cases below were found (salt_core.fuzz)
NARROW = False

C = COLLISION_COLUMNS.index
NAMED = {
    "light_hops": (0, {"particle": {"diameter": 0.8733e-3, "density": 1050.0},
                       "bed": {"kind": "hexagonal", "diameter": 1.246e-3, "sigma_rel": 0.0841},
                       "flow": {"u_star": 0.008554},
                       "contact": {"restitution": 0.5834, "friction": 0.4585, "beta0": -0.07703},
                       "start": {"height_rel": 2.527, "velocity_rel": 1.184}}),
    "coarse_rolls": (0, {"particle": {"diameter": 3.286e-3}, "bed": {"kind": "cubic", "diameter": 1.009e-3,
                                                                     "sigma_rel": 0.1556},
                         "flow": {"u_star": 0.02184},
                         "contact": {"restitution": 0.3752, "friction": 0.7056, "beta0": -0.1867, "wet": True},
                         "start": {"height_rel": 2.099, "velocity_rel": 1.396}}),
    "grazes_crest": (1, {"particle": {"diameter": 1.015e-3}, "bed": {"kind": "hexagonal", "diameter": 1.159e-3,
                                                                     "sigma_rel": 0.3874},
                         "flow": {"u_star": 0.05907},
                         "contact": {"restitution": 0.5341, "friction": 0.4457, "beta0": 0.3832, "wet": True},
                         "start": {"height_rel": 4.236, "velocity_rel": 0.09725}}),
}


def _named(name, **extra):
    seed, overrides = NAMED[name]
    overrides = {**overrides, "numerics": {"max_jumps": 200, "rtol": 3e-7}, **extra}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        p = SaltationParams().replace(**overrides)
    return p, simulate(p, np.random.default_rng(seed), record_path=False)


@pytest.fixture(scope="module")
def runs():
    return {name: _named(name) for name in NAMED}


@pytest.mark.parametrize("name", sorted(NAMED))
def test_the_named_cases_end_physically_with_their_regimes_accounted(runs, name):
    p, run = runs[name]
    assert run.status in ("time_limit", "max_jumps", "stuck", "passed_through", "suspended"), run.message
    # every second and every metre of the run is in exactly one regime
    assert sum(t for t, _ in run.regimes.values()) == pytest.approx(run.t_end, rel=1e-12)
    assert sum(x for _, x in run.regimes.values()) == pytest.approx(run.final_state[0] - run.state0[0], rel=1e-9)
    assert all(t >= 0.0 for t, _ in run.regimes.values())


def test_a_grain_that_hops_inside_the_zone_for_its_life_is_a_regime_with_statistics(runs):
    p, run = runs["light_hops"]
    assert run.status == "time_limit" and len(run.jumps) == 0   # it never leaves the zone: no jump of the paper's
    hops_t, hops_x = run.regimes["hops"]
    assert hops_t > 0.9 * p.numerics.t_max and hops_x > 100 * p.bed.diameter
    # one bed entry for the whole life, far longer than a window holds: spheres out of reach were dropped
    assert len(run.sectors) == 1 and run.counters["dropped_spheres"] > 0
    # ... and with the flight definition the same motion has jumps of the stated least length
    p2, run2 = _named("light_hops", jumps={"definition": "flight", "flight_min_rel": 2.0})
    assert len(run2.jumps) > 20
    flight = np.hypot(run2.jump("length"), run2.jump("lateral_shift"))
    assert flight.min() >= 2.0 * p2.particle.diameter * (1 - 1e-12)


def test_the_rolling_grain_rolls_and_slides_and_its_records_name_the_spheres_it_touched(runs):
    p, run = runs["coarse_rolls"]
    assert run.regimes["rolling"][0] > 1.0 and run.regimes["sliding"][0] > 0.5
    rc = 0.5 * (p.particle.diameter + p.bed.diameter)
    # through every drop from the window a collision names the entry's sphere it touched: at contact distance (an
    # enduring contact's sphere to within its projection, a wrong sphere a good part of d_b away)
    for i in range(len(run.sectors)):
        coll = run.collisions[run.collisions[:, C("sector")] == i]
        centres = run.sector(i).centres
        gap = np.linalg.norm(coll[:, C("x"):C("z") + 1] - centres[coll[:, C("sphere")].astype(int)], axis=1) - rc
        assert np.abs(gap).max() < 1e-5 * rc


def test_a_site_the_window_dropped_is_given_back_the_same_sphere(runs):
    for name in ("light_hops", "coarse_rolls"):
        p, run = runs[name]
        for i in range(len(run.sectors)):
            sites = run.spheres[run.spheres[:, 0] == i][:, 1:3]
            assert len(np.unique(sites, axis=0)) == len(sites)   # no site drawn twice in one entry


def test_a_crest_where_the_normal_force_vanishes_is_no_chatter(runs):
    # touching a crest at zero normal speed where the contact force is zero: flight and contact both let go, no
    # collision repeats at the same instant
    p, run = runs["grazes_crest"]
    t = run.collisions[:, C("t")]
    assert np.sum(np.diff(t) == 0.0) <= np.sum(run.collisions[:, C("simultaneous")] > 1)
    assert len(run.collisions) < 20 * max(1, len(run.jumps) + len(run.sectors))


@pytest.mark.parametrize("index, max_jumps", [(164, 200), (325, 200), (403, 200), (887, 200), (1439, 300),
                                              (4736, 300)])
def test_wedges_rattles_creeping_grooves_and_touches_end_physically(index, max_jumps):
    # 164: a grain between two spheres, mu = 0.91, whose groove pulls off one and whose slide on either runs into
    # the other (Painleve's paradox): the contacts stick and the wedge holds it. 325: a groove that creeps for
    # seconds at mu = 0.97 (many steps). 403: e = 0.996, a 15 mm grain rattling in a pocket of 40 mm spheres with
    # hops of 50 nm that the flow keeps up: bouncing in place is a contact. 887: a groove that lets go of one
    # sphere every 0.1 us goes on on the other. 1439, 4736: touching a sphere while leaving it is no new contact
    case = _one((index, 0, max_jumps, 30.0, 0.0, NARROW))
    assert case.status != "failed" and not case.error, case.reason
    if index == 164:
        assert case.status == "stuck"


def test_a_grain_pinched_between_a_random_and_a_support_sphere_jams():
    # case 1868 (support layer on): a 1 mm grain in the cave under a cubic bed of 3.3 mm spheres, wedged between a
    # random sphere and a support sphere 0.85 mm apart (normals 150 deg apart, mu = 0.91): the groove's normal
    # forces reach 10^6 times its weight and change sign through infinity; jammed, its contacts stick
    case = _one((1868, 0, 400, 30.0, 0.5, NARROW))
    assert case.params["bed"]["support_layer"]
    assert case.status != "failed" and not case.error, case.reason


@pytest.mark.parametrize("index", [3703, 7255, 8356, 8588])
def test_a_crest_graze_and_pocket_rattles_end_physically(index):
    # seed 1 (support layers in half the runs): 3703, a light grain at a crest where the normal force vanishes,
    # left a little inside the sphere by a graze the steps missed, collided 2000 times without time passing;
    # 7255, 8356, 8588, grains the flow keeps bouncing in a pocket (intervals of 0.5-3 ms, spins of 100-340 rad/s)
    # reached the collision limit, which is for collisions without time passing only
    case = _one((index, 1, 400, 30.0, 0.5, NARROW))
    assert case.status != "failed" and not case.error, case.reason


def test_a_touch_that_opens_is_no_contact_before_the_path_returns():
    from salt_core.detect import first_gap_root
    # a parabola that starts touching the top of a sphere (gap 1e-18 m), rises and comes down past it
    rc, h = 1e-3, 0.02
    y0 = np.zeros(9)
    y0[1] = rc + 1e-18
    y0[3], y0[4] = 0.01, 0.02   # m/s
    g = -9.81
    q = np.zeros((9, 4))
    q[0, 0] = y0[3] * h
    q[1, 0], q[1, 1] = y0[4] * h, 0.5 * g * h * h
    q[4, 0] = g * h
    s = first_gap_root(y0, q, 0.0, 0.0, 0.0, rc, 1.0, np.empty(6))
    t = s * h
    # where the centre is back at the contact distance: |(x, y)| = rc on the parabola
    ts = np.linspace(1e-6, h, 200001)
    r = np.hypot(y0[3] * ts, rc + y0[4] * ts + 0.5 * g * ts * ts)
    t_return = ts[np.argmax(r < rc)]
    assert 0.5 * t_return < t <= t_return + 1e-6


def test_random_parameter_sets_end_physically():
    cases = [_one((i, 1, 40, 5.0, 0.5)) for i in range(60)]
    bad = [(c.index, c.status, c.reason or c.error) for c in cases if c.status in ("failed", "exception")]
    assert bad == []


def test_the_jump_definition_is_validated():
    with pytest.raises(ValueError, match="jumps.definition"):
        SaltationParams().replace(jumps={"definition": "hop"})
    with pytest.raises(ValueError, match="jumps.flight_min_rel"):
        SaltationParams().replace(jumps={"flight_min_rel": 0.0})


def test_the_regimes_are_declared_once():
    assert [name for name, _ in L.REGIMES] == ["hops", "flight", "rolling", "sliding", "groove", "rest"]
    assert all(f"t_{name}" in L.RUN.names and f"x_{name}" in L.RUN.names for name, _ in L.REGIMES)


MEMORY_SCRIPT = r"""
import json, resource, sys, warnings
import numpy as np
warnings.simplefilter("ignore")
sys.path.insert(0, sys.argv[1])
from test_robust import NAMED
from salt_core.params import SaltationParams
from salt_core.saltation import simulate
seed, overrides = NAMED["coarse_rolls"]
def run(t_max):
    p = SaltationParams().replace(**{**overrides, "numerics": {"max_jumps": 200, "t_max": t_max}})
    return simulate(p, np.random.default_rng(seed), record_path=False, records=sys.argv[2])
def resident_kb():   # now, not the peak: compiling the kernels may have set that
    with open("/proc/self/statm") as fh:
        return int(fh.read().split()[1]) * resource.getpagesize() // 1024
run(1.0)
before = resident_kb()
r = run(float(sys.argv[3]))   # held: its records stay resident
after = resident_kb()
print(json.dumps({"grown_kb": after - before, "spheres": r.counters["spheres"], "collisions": r.counters["collisions"],
                  "t_end": r.t_end, "status": r.status, "rolling_s": r.regimes["rolling"][0]}))
"""


@pytest.mark.slow
def test_a_long_stay_in_the_zone_needs_a_fixed_memory_with_the_jump_records_alone(tmp_path):
    import json
    import subprocess
    import sys
    from pathlib import Path

    def grown(records, t_max):
        out = subprocess.run([sys.executable, "-c", MEMORY_SCRIPT, str(Path(__file__).parent), records, str(t_max)],
                             capture_output=True, text=True, timeout=600)
        assert out.returncode == 0, out.stderr[-2000:]
        return json.loads(out.stdout.strip().splitlines()[-1])

    long_jumps = grown("jumps", 600.0)
    long_all = grown("all", 600.0)
    # ten minutes rolling, sliding and hopping along the bed: some 10^5 spheres drawn and 10^5 collisions
    assert long_jumps["t_end"] == 600.0 and long_jumps["rolling_s"] > 60.0
    assert long_jumps["spheres"] == long_all["spheres"] > 50_000 and long_jumps["collisions"] > 50_000
    # the records of every sphere and collision take their room (48 and 192 bytes); without them, nothing more
    assert long_all["grown_kb"] > 10_000
    assert long_jumps["grown_kb"] < 2_000, long_jumps


@pytest.mark.parametrize("name", ["coarse_rolls", "light_hops"])
def test_what_is_recorded_does_not_change_the_run(name):
    seed, overrides = NAMED[name]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        p = SaltationParams().replace(**{**overrides, "numerics": {"max_jumps": 200, "t_max": 10.0}},
                                      jumps={"definition": "flight"})
    runs = {rec: simulate(p, np.random.default_rng(seed), record_path=False, records=rec)
            for rec in ("all", "jumps", "none")}
    for rec in ("jumps", "none"):
        assert runs[rec].counters == runs["all"].counters
        assert runs[rec].regimes == runs["all"].regimes
        assert np.array_equal(runs[rec].final_state, runs["all"].final_state)
    assert np.array_equal(runs["jumps"].jumps, runs["all"].jumps) and len(runs["all"].jumps) > 0
    assert len(runs["none"].jumps) == 0 and len(runs["jumps"].collisions) == len(runs["jumps"].sectors) == 0
    with pytest.raises(ValueError, match="`records` must be one of 'all', 'jumps', 'none'"):
        simulate(p, 0, records="some")


def test_a_wedge_that_sticks_keeps_only_the_rotation_about_its_two_contact_points():
    from salt_core.contact_modes import stick_in_wedge
    from salt_core.layouts import C_C2X, C_CX, N_CTX
    from salt_core.motion import mass_properties
    from salt_core.saltation import model_vector
    p = SaltationParams()
    model = model_vector(p)
    a, rc = 0.5 * p.particle.diameter, 0.5 * (p.particle.diameter + p.bed.diameter)
    ctx = np.zeros(N_CTX)
    n1, n2 = np.array([0.6, 0.8, 0.0]), np.array([-0.3, 0.8, 0.52])
    n2 /= np.linalg.norm(n2)
    y = np.zeros(9)
    y[3:6], y[6:9] = [0.05, -0.02, 0.01], [3.0, -1.0, 7.0]
    ctx[C_CX:C_CX + 3] = -rc * n1          # the sphere centres at contact distance from the particle's (origin)
    ctx[C_C2X:C_C2X + 3] = -rc * n2
    m, m_f, big_m, inertia = mass_properties(model)
    energy_before = big_m * y[3:6] @ y[3:6] + inertia * y[6:9] @ y[6:9]
    stick_in_wedge(y, model, ctx)
    v, w = y[3:6], y[6:9]
    for n in (n1, n2):   # no slip, no approach at either contact point (at -a n from the centre)
        assert np.abs(v + np.cross(w, -a * n)).max() < 1e-12
    assert big_m * v @ v + inertia * w @ w <= energy_before
    assert abs(np.dot(w / np.linalg.norm(w), (n2 - n1) / np.linalg.norm(n2 - n1))) == pytest.approx(1.0)
