"""salt_core against its solve_ivp replay (salt_core.reference), and the replay against a closed form.

Measured on the runs of the acceptance test (u* = 0.1 m/s, u*/u*c = 1.53, 20 jumps each, salt_core at its default
rtol 3e-7 against DOP853 at rtol 1e-12, resynchronised at each collision): jump length differs by at most
1.4e-7 relative (median ~2e-8), height by at most 3.6e-7, collision times by at most 1.5e-6 of the interval since
the previous collision, and every collision hits the same sphere. Seed 5 has a take-off below the shear-lift kink
(y = y_ref + y_r + d_s/2); such flights were off by up to 1.8e-5 while steps crossed the kinks of the flow profile
(and by 3e-6 while they straddled them), see tests/test_force_breaks.py.
"""

import numpy as np
import pytest
from scipy.optimize import brentq

from salt_core import layouts as lay
from salt_core.params import SaltationParams
from salt_core.reference import METHODS, REFERENCE_STATUS, jump_differences, reference_tolerances, replay
from salt_core.saltation import absolute_tolerances, bed_zone, initial_state, model_vector, simulate
from test_integrate import fall_closed_form

U_STAR = 0.1   # m/s: transport stage 1.53 with the other parameters at their defaults (paper Fig. 4)


def saltating(max_jumps=20):
    return SaltationParams().replace(flow={"u_star": U_STAR}, numerics={"max_jumps": max_jumps})


def _landing_rows_agree(run, ref):
    """Times [s] of the collisions both recorded, and whether they hit the same entries and spheres."""
    n = len(ref.collisions)
    a, b = run.collisions[:n], ref.collisions
    cols = [lay.COLL_SECTOR, lay.COLL_SPHERE]
    return a[:, lay.COLL_T], b[:, lay.COLL_T], bool(np.array_equal(a[:, cols], b[:, cols]))


@pytest.mark.slow
@pytest.mark.parametrize("seed", [0, 1, 2, 3, 5])   # seed 5 crosses the shear-lift kink of the log law
def test_jumps_agree_with_the_dop853_replay_at_the_default_tolerance(seed):
    """Acceptance: jump length and height within 1e-5 relative; same collisions, at the same times."""
    p = saltating()
    run = simulate(p, seed, record_path=False)
    assert p.numerics.rtol == 3e-7 and 1.4 < p.transport_stage < 1.6
    ref = replay(run, method="DOP853", rtol=1e-12, resync=True)
    assert ref.status == "max_jumps", ref.message
    d = jump_differences(run, ref)
    assert d["n"] == len(run.jumps) == 20
    assert d["same_spheres"]
    assert d["length"].max() < 1e-5, d["length"]
    assert d["height"].max() < 1e-5, d["height"]
    t_run, t_ref, same = _landing_rows_agree(run, ref)
    assert same and len(t_ref) == len(run.collisions)
    interval = np.diff(np.concatenate([[0.0], t_run]))
    assert np.all(np.abs(t_ref - t_run) <= 1e-5 * interval)
    # the zone entries: same count, the same times to the same accuracy
    assert len(ref.entry_times) == len(run.sectors)
    assert np.allclose(ref.entry_times, run.sectors[:, lay.SECT_T_ENTRY], rtol=1e-6, atol=0.0)


def test_first_jump_agrees_without_resync_and_later_ones_drift():
    """Without resynchronisation the replay is independent of the run: the first landing agrees to 1e-6 of its
    time (2e-8 measured); the first jump after it carries that landing's difference, amplified by the rebound off a
    rough sphere (length 3.5e-6, height 1.1e-5 measured; with resynchronisation 2e-7 and 5e-7); and the bed's
    sensitivity then amplifies the differences by orders of magnitude within a few jumps."""
    run = simulate(saltating(6), 0, record_path=False)
    ref = replay(run)
    d = jump_differences(run, ref)
    assert d["n"] >= 2
    assert abs(ref.collisions[0, lay.COLL_T] / run.collisions[0, lay.COLL_T] - 1.0) < 1e-6
    assert d["length"][0] < 1e-4 and d["height"][0] < 1e-4
    assert max(d["length"][d["n"] - 1], d["height"][d["n"] - 1]) > 10.0 * max(d["length"][0], d["height"][0])


def test_free_fall_in_still_fluid_matches_the_closed_form():
    """Release from rest in still water, drag law yade-hydro (linear + quadratic drag): the zone entry of both
    salt_core and the replay against the closed-form fall of test_integrate."""
    p = SaltationParams().replace(flow={"u_star": 0.0}, forces={"drag_law": "yade-hydro"},
                                  start={"height_rel": 10.0}, numerics={"max_jumps": 1, "t_max": 0.5})
    run = simulate(p, 3, record_path=False)
    ref = replay(run, max_jumps=1)
    model = model_vector(p)
    drop = initial_state(p)[1] - bed_zone(p)[1]
    t_entry = brentq(lambda t: fall_closed_form(model, t)[0] - drop, 1e-4, 1.0, xtol=1e-15, rtol=1e-15)
    speed = fall_closed_form(model, t_entry)[1]
    assert abs(ref.entry_times[0] - t_entry) <= 1e-10 * t_entry
    assert abs(-ref.entry_states[0][4] - speed) <= 1e-10 * speed
    assert abs(run.sectors[0, lay.SECT_T_ENTRY] - t_entry) <= 1e-6 * t_entry
    assert abs(-run.entry_state(0)[4] - speed) <= 1e-6 * speed
    assert np.all(ref.entry_states[0][[0, 2, 3, 5, 6, 7, 8]] == 0.0)   # a vertical fall without spin


@pytest.mark.parametrize("seed", [0, 1, 4])
def test_replay_stops_where_salt_core_leaves_free_flight(seed):
    """Paper Fig. 4 (u* = 0.025 m/s): the particle ends in enduring contact; the replay stops at the collision
    after which salt_core switched (the one before its first record in a contact mode)."""
    run = simulate(SaltationParams(), seed, record_path=False)
    modes = run.collisions[:, lay.COLL_MODE]
    first = int(np.nonzero(modes != 0)[0][0])
    ref = replay(run, resync=True)
    assert ref.status == "enduring_contact"
    assert ref.t_end == run.collisions[first - 1, lay.COLL_T]
    assert len(ref.collisions) == first


def test_replay_ends_with_the_sectors_of_the_run():
    run = simulate(saltating(2), 0, record_path=False)
    for resync in (False, True):
        ref = replay(run, max_jumps=10, resync=resync)
        assert ref.status == "no_replayed_sector"
        assert len(ref.entry_times) == len(run.sectors)
        assert len(ref.jumps) == 2


def test_replay_stops_near_a_site_the_run_did_not_build():
    """Released one sector width to the side of the run's start, the replay falls past the edge of the sector."""
    p = saltating(2)
    run = simulate(p, 0, record_path=False)
    start = initial_state(p)
    start[2] += 2.5 * p.bed.diameter
    ref = replay(run, state0=start)
    assert ref.status == "left_replayed_bed"
    centres = run.sector(0).centres
    # it stopped before touching any sphere of the sector, at reach of the missing ones
    assert len(ref.collisions) == 0 or ref.collisions[-1, lay.COLL_T] < ref.t_end
    assert np.min(np.linalg.norm(centres - ref.final_state[:3], axis=1)) > 0.5 * (p.particle.diameter +
                                                                                p.bed.diameter)


def test_tolerances_keep_salt_cores_ratio():
    p = saltating()
    assert np.allclose(reference_tolerances(p, 1e-12), absolute_tolerances(p) * (1e-12 / 3e-7), rtol=1e-15)


def test_statuses_have_messages():
    run = simulate(saltating(1), 0, record_path=False)
    ref = replay(run)
    assert ref.status in REFERENCE_STATUS and ref.message == REFERENCE_STATUS[ref.status]
    assert set(METHODS) == {"DOP853", "RK45", "RK23"}


@pytest.mark.parametrize("kwargs, match", [
    ({"method": "LSODA"}, r"`method` must be one of DOP853, RK45, RK23 \(got 'LSODA'\)"),
    ({"rtol": 1e-15}, r"`rtol` must be a number in \[1e-13, 1e-2\] \(got 1e-15\)"),
    ({"atol": -1.0}, r"`atol` must be positive"),
    ({"max_jumps": 0}, r"`max_jumps` must be >= 1 \(got 0\)"),
    ({"state0": [0.0, 1.0]}, r"`state0` must be 9 finite numbers"),
])
def test_messages(kwargs, match):
    run = simulate(saltating(1), 0, record_path=False)
    with pytest.raises(ValueError, match=match):
        replay(run, **kwargs)
    with pytest.raises(TypeError, match=r"`run` must be a Trajectory returned by simulate \(got dict\)"):
        replay({})


def test_a_flight_with_two_apexes_has_the_higher_one_as_its_height():
    """The lift can carry a falling grain up again, to a second apex higher than the first. The replay ends a
    segment at each apex and, after one, at the next trough; before that it looked for no apex in the segment
    after an apex and reported such a jump 3.3e-4 low (then at u* = 0.1 m/s, seed 12, jump 14; the run's height
    was right: an independent solve_ivp of that flight at rtol 1e-13 gave it to 3e-7). Such flights are rare (one
    in about 360 jumps at u* = 0.15 m/s), so the test takes the first of 40 seeds' runs that has one: which seed
    that is changes with any change of the stepping."""
    p = SaltationParams().replace(flow={"u_star": 0.15}, start={"velocity_rel": 1.0},
                                  numerics={"max_jumps": 30, "rtol": 1e-8})
    y_high = bed_zone(p)[1]
    for seed in range(40):
        run = simulate(p, seed)
        t, y = run.path[:, 0], run.path[:, 2]
        twice = []
        for j, (t0, t1) in enumerate(run.jumps[:, [lay.JUMP_T_START, lay.JUMP_T_END]]):
            inside = np.nonzero((t >= t0) & (t <= t1))[0]
            ys = y[inside]
            peaks = np.nonzero((ys[1:-1] > ys[:-2]) & (ys[1:-1] >= ys[2:]) & (ys[1:-1] > y_high))[0]
            if len(peaks) >= 2 and ys[peaks[-1] + 1] > ys[peaks[0] + 1]:
                twice.append(j)
        if twice:
            break
    assert twice, "no flight with a higher second apex in 40 runs of 30 jumps"
    ref = replay(run, method="DOP853", rtol=1e-11, resync=True)
    d = jump_differences(run, ref)
    assert d["n"] == len(run.jumps)
    assert d["height"][twice].max() < 1e-6, d["height"][twice]


@pytest.mark.filterwarnings("ignore::salt_core.params.PhysicsWarning")
def test_the_replay_starts_from_a_release_the_run_lifted_out_of_a_sphere():
    """A release point inside a raised sphere of the release sector is lifted onto it by the run; the replay must
    start from there too (from the original point it started inside the sphere, and its rewind of the missed
    contact indexed before the segment's start and raised)."""
    p = SaltationParams().replace(flow={"u_star": 0.04}, particle={"diameter": 1e-3}, start={"velocity_rel": 1.0},
                                  numerics={"max_jumps": 3, "t_max": 2.0})
    run = next(r for r in (simulate(p, seed, record_path=False) for seed in range(200))
               if r.entry_state(0)[1] > r.state0[1])
    ref = replay(run, method="DOP853", rtol=1e-10, resync=True)
    assert ref.status in REFERENCE_STATUS and ref.status != "failed", ref.message
    t_run, t_ref, same = _landing_rows_agree(run, ref)
    assert len(t_ref) >= 1 and same
    assert abs(t_run[0] - t_ref[0]) <= 1e-6 * t_run[0]


@pytest.mark.filterwarnings("ignore::salt_core.params.PhysicsWarning")
def test_a_segment_that_starts_at_a_touch_is_no_missed_contact():
    """After a collision the next segment starts touching the sphere, which solve_ivp may report as a graze at the
    segment's first instant: that touch opens, so it is no contact missed inside the segment (its rewind indexed
    before the segment's start and raised)."""
    p = SaltationParams().replace(particle={"diameter": 2e-3}, bed={"sigma_rel": 0.5}, flow={"u_star": 0.05},
                                  numerics={"max_jumps": 10, "t_max": 5.0})
    run = simulate(p, np.random.default_rng(5))
    ref = replay(run)
    assert ref.status in REFERENCE_STATUS and ref.status != "failed", ref.message
