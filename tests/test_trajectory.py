"""The saltation loop: reproducibility, event accuracy against solve_ivp, invariants and hard cases.

Every run here ends by a status; numerics.max_steps bounds the work of each, so none can hang.
"""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.integrate import solve_ivp

from salt_core.dynamics import derivatives_py
from salt_core.motion import mass_properties
from salt_core.params import SaltationParams
from salt_core.saltation import STATUS_MESSAGES, bed_zone, initial_state, model_vector, simulate
from salt_core.detect import chord_deviation as _chord_deviation, path_misses as _path_misses

ENDINGS = set(STATUS_MESSAGES)


def test_same_seed_gives_bitwise_identical_runs():
    p = SaltationParams().replace(numerics={"max_jumps": 5, "t_max": 2.0})
    a = simulate(p, 7)
    b = simulate(p, 7)
    assert a.status == b.status
    for name in ("jumps", "collisions", "sectors", "spheres", "path"):
        assert np.array_equal(getattr(a, name), getattr(b, name), equal_nan=True), name
    c = simulate(p, 8)
    assert not np.array_equal(a.spheres[:5], c.spheres[:5])


def test_zone_entry_matches_solve_ivp_dop853():
    """Free flight with every force on: the located zone entry equals a DOP853 (rtol 1e-12) event.

    The bound is the issue's 1e-5 relative; at the default rtol 1e-8 the measured error is about 8e-7, set by the
    4th-order dense output on which the event is located.
    """
    p = SaltationParams().replace(flow={"u_star": 0.05}, start={"height_rel": 10.0, "velocity_rel": 1.0},
                                  numerics={"max_jumps": 1, "t_max": 1.0})
    run = simulate(p, 1)
    assert len(run.sectors) >= 1
    t_entry = run.sectors[0, 0]
    x_entry = run.entry_state(0)
    y_high = bed_zone(p)[1]
    model = model_vector(p)
    event = lambda t, s, m: s[1] - y_high
    event.terminal = True
    event.direction = -1
    ref = solve_ivp(derivatives_py, (0.0, 1.0), initial_state(p), method="DOP853", rtol=1e-12, atol=1e-15,
                    events=event, args=(model,))
    t_ref = ref.t_events[0][0]
    s_ref = ref.y_events[0][0]
    assert abs(t_entry - t_ref) <= 1e-5 * t_ref
    assert abs(x_entry[0] - s_ref[0]) <= 1e-5 * abs(s_ref[0])
    assert np.allclose(x_entry[3:6], s_ref[3:6], rtol=1e-5, atol=1e-9)


def _mechanical_energy(p, state):
    m, m_f, big_m, inertia = mass_properties(model_vector(p))
    g = p.flow.gravity
    v2 = state[3] ** 2 + state[4] ** 2 + state[5] ** 2
    w2 = state[6] ** 2 + state[7] ** 2 + state[8] ** 2
    return 0.5 * big_m * v2 + 0.5 * inertia * w2 + (m - m_f) * g * state[1]


def test_elastic_frictionless_bouncing_keeps_energy_over_100_jumps():
    """No flow, no fluid forces, e = 1, mu = 0: 100 jumps over random sectors keep the mechanical energy."""
    p = SaltationParams().replace(
        flow={"u_star": 0.0}, contact={"restitution": 1.0, "friction": 0.0},
        forces={"drag": False, "shear_lift": False, "magnus": False, "spin_torque": False},
        start={"height_rel": 2.0}, numerics={"max_jumps": 100, "t_max": 1000.0})
    run = simulate(p, 3)
    assert run.status == "max_jumps", run.message
    e0 = _mechanical_energy(p, run.sectors[0, 16:25])
    col = run.collisions
    before = np.column_stack([col[:, 6:9], col[:, 9:12], col[:, 12:15]])
    after = np.column_stack([col[:, 6:9], col[:, 15:18], col[:, 18:21]])
    energies = np.array([_mechanical_energy(p, s) for s in np.vstack([before, after])])
    assert np.max(np.abs(energies - e0)) <= 1e-9 * abs(e0)


def test_high_shear_velocity_ends_suspended():
    p = SaltationParams().replace(flow={"u_star": 0.6}, start={"velocity_rel": 1.0},
                                  numerics={"t_max": 5.0, "max_jumps": 1000})
    run = simulate(p, 2)
    assert run.status in ("suspended", "time_limit", "max_jumps"), run.message


@pytest.mark.parametrize("changes", [
    {"particle": {"diameter": 1e-3}},                              # d_s << d_b: may slip between spheres
    {"particle": {"diameter": 12e-3}, "bed": {"diameter": 3e-3}},  # d_s >> d_b
    {"bed": {"sigma_rel": 0.0, "y0_half_range_rel": 0.0}},         # a regular bed
    {"bed": {"kind": "cubic"}},
], ids=["small-particle", "large-particle", "sigma-0", "cubic"])
def test_hard_beds_end_with_a_status(changes):
    p = SaltationParams().replace(numerics={"max_jumps": 10, "t_max": 3.0}, flow={"u_star": 0.06}, **changes)
    run = simulate(p, 5)
    assert run.status in ENDINGS
    assert run.status != "failed", run.message
    assert len(run.collisions) > 0


def test_below_threshold_particle_sticks_with_a_place_and_time():
    """The paper's Fig. 4 grain at u* = 0.025 m/s (u*/u*c = 0.38) comes to rest in the bed."""
    p = SaltationParams().replace(numerics={"max_jumps": 50, "t_max": 20.0})
    stuck = 0
    for seed in range(6):
        run = simulate(p, seed)
        assert run.status in ENDINGS
        if run.status == "stuck":
            stuck += 1
            assert run.t_end > 0
            assert abs(run.final_state[1]) < 2 * p.bed.diameter
            speed = np.linalg.norm(run.final_state[3:6])
            assert speed < p.numerics.rest_speed_rel * math.sqrt(p.flow.gravity * p.particle.diameter)
    assert stuck >= 4


def test_zone_exit_state_is_recorded_on_the_zone_top():
    """Entries that left the zone carry the exit time and state (centre on the zone top, moving up); others NaN."""
    from salt_core.saltation import ENTRY_OUTCOMES, SECTOR_COLUMNS, bed_entries
    p = SaltationParams().replace(flow={"u_star": 0.1}, numerics={"max_jumps": 20, "t_max": 5.0})
    run = simulate(p, 11, record_path=False)
    outcome = run.sectors[:, SECTOR_COLUMNS.index("outcome")]
    left = [i for i, o in enumerate(outcome) if ENTRY_OUTCOMES[int(o)] == "left_zone"]
    assert len(left) >= 10
    y_high = bed_zone(p)[1]
    for i in left:
        s = run.exit_state(i)
        assert s[1] == pytest.approx(y_high, rel=1e-9) and s[4] > 0.0
        assert run.sectors[i, SECTOR_COLUMNS.index("t_exit")] > run.sectors[i, 0]
    others = [i for i in range(len(outcome)) if i not in left]
    for i in others:
        assert np.isnan(run.exit_state(i)).all()
    entry = bed_entries(p, 11, 1)[0]
    assert entry.outcome == "left_zone" and entry.exit_state[1] == pytest.approx(y_high, rel=1e-9)


def test_a_full_record_buffer_is_retried_with_larger_buffers(monkeypatch):
    """The record buffers are sized from the limits; when one is full the run is repeated from the same random
    state with larger ones, so that the result is the run itself, as with ample buffers from the start."""
    import salt_core.saltation as sa
    p = SaltationParams().replace(flow={"u_star": 0.1}, numerics={"max_jumps": 20, "t_max": 5.0})
    ample = simulate(p, 4, record_path=False)
    calls = []
    real = sa._tr.run_trajectory

    def small_first(y0, model, cfg, atol, rng, fixed, coll, *rest):
        calls.append(len(coll))
        return real(y0, model, cfg, atol, rng, fixed, coll[:5] if len(calls) == 1 else coll, *rest)

    monkeypatch.setattr(sa._tr, "run_trajectory", small_first)
    again = simulate(p, 4, record_path=False)
    assert len(calls) == 2 and calls[1] == 8 * calls[0]
    assert again.status == ample.status and len(ample.collisions) > 5
    assert np.array_equal(again.collisions, ample.collisions)
    assert np.array_equal(again.sectors, ample.sectors, equal_nan=True)


def test_a_run_far_downstream_makes_the_same_jumps():
    """The physics does not change along x, so a release 1 km downstream flies the same first jump, to round-off of
    the larger coordinate (ulp(1 km) ~ 1e-13 m; 4e-11 relative measured): the error control must not loosen with
    |x| (it did, scaled by rtol |x|: 1.5e-9 relative here, 1.3e-5 at a grazing landing 6 m downstream). Later jumps
    are not compared: each collision with a rough sphere amplifies the round-off (6e-9 at the second jump)."""
    p = SaltationParams().replace(flow={"u_star": 0.1}, start={"velocity_rel": 1.0}, numerics={"max_jumps": 1})
    s0 = initial_state(p)
    near = simulate(p, 5, state0=s0)
    s0[0] += 1000.0
    far = simulate(p, 5, state0=s0)
    np.testing.assert_allclose(far.jump("length"), near.jump("length"), rtol=1e-10)
    np.testing.assert_allclose(far.jump("height"), near.jump("height"), rtol=1e-10)


# --- the chord test of the contact search -------------------------------------------------------------------------

coefficient = st.floats(min_value=-5e-3, max_value=5e-3, allow_nan=False, allow_subnormal=False)


@settings(max_examples=300, deadline=None)
@given(q=st.lists(coefficient, min_size=12, max_size=12), centre=st.tuples(coefficient, coefficient, coefficient),
       rc=st.floats(min_value=1e-4, max_value=5e-3))
def test_a_sphere_the_chord_test_skips_is_never_reached_by_the_path(q, centre, rc):
    """The search skips a sphere whose centre lies farther from the step's chord than rc plus the bound of the path's
    deviation from the chord: then no point of the dense-output path comes within rc of it (sampled densely), and
    the bound holds at every sample."""
    Q = np.zeros((6, 4))
    Q[:3] = np.array(q).reshape(3, 4)
    y0 = np.array([0.0, 0.0, 0.0, 0.0, 0.0, 0.0])
    s = np.linspace(0.0, 1.0, 2001)
    path = np.array([[y0[i] + si * (Q[i, 0] + si * (Q[i, 1] + si * (Q[i, 2] + si * Q[i, 3]))) for i in range(3)]
                     for si in s])
    chord = np.outer(s, path[-1] - path[0]) + path[0]
    deviation = _chord_deviation(Q)
    assert np.linalg.norm(path - chord, axis=1).max() <= deviation * (1.0 + 1e-12) + 1e-18
    if _path_misses(y0, Q, centre[0], centre[1], centre[2], rc, deviation):
        assert np.linalg.norm(path - np.array(centre), axis=1).min() > rc


def _apex_locator(vy0, vy_coefficients, monkeypatch):
    """Locate the apex (v_y = 0) on a dense output whose v_y is vy0 + sum_k c_k s^k, with the locator's Python
    source and the compiled dense output counted: (the fraction returned, the dense-output evaluations)."""
    import salt_core.events as ev
    from salt_core.integrate import dense_eval
    from salt_core.motion import MODE_FREE, N_CTX
    from salt_core.saltation import config_vector
    calls = []

    def counted(y0, Q, s, out):
        calls.append(s)
        dense_eval(y0, Q, s, out)

    monkeypatch.setattr(ev, "dense_eval", counted)
    p = SaltationParams()
    y0 = np.zeros(9)
    y0[4] = vy0
    Q = np.zeros((9, 4))
    Q[4, :len(vy_coefficients)] = vy_coefficients
    s = ev.locate_scalar.py_func(ev.EV_APEX, MODE_FREE, y0, Q, 0.0, 1.0, vy0, model_vector(p),
                                  np.zeros(N_CTX), config_vector(p, record_path=False, h_max=math.inf),
                                  np.zeros(3), np.zeros(9))
    return s, len(calls)


def test_an_iterate_on_the_root_ends_the_scalar_event_search(monkeypatch):
    """v_y = 1 - 2 s: the first secant iterate is the root 0.5 exactly. On the far side's count (g = 0 with the
    start positive) it is the answer; the search used to bisect toward it to the tolerance (about 40 more
    evaluations of the dense output)."""
    s, evaluations = _apex_locator(1.0, [-2.0], monkeypatch)
    assert s == 0.5
    assert evaluations == 2   # the step's end and the iterate


def test_an_iterate_on_the_root_from_below_is_followed_by_one_just_past_it(monkeypatch):
    """v_y = -1 + 2 s (the start negative): the iterate 0.5 with g = 0 counts on the start's side, so the root
    is at the bracket's start; the next point, half the tolerance past it, closes the bracket."""
    from salt_core.events import LOCATE_FREE_TOL
    s, evaluations = _apex_locator(-1.0, [2.0], monkeypatch)
    assert 0.5 < s <= 0.5 + LOCATE_FREE_TOL
    assert evaluations == 3


@pytest.mark.parametrize("coefficients", [[-1.1, 0.4], [-0.2, -1.3, 0.35], [-2.5, 3.0, -1.2, 0.05]])
def test_a_smooth_crossing_is_located_to_the_tolerance_in_few_evaluations(coefficients, monkeypatch):
    """A curved v_y(s) over a whole step: the returned fraction lies past the root by less than the tolerance, in
    9-11 evaluations of the dense output (bisection alone would take about 40)."""
    from salt_core.events import LOCATE_FREE_TOL
    vy0 = 0.3
    s, evaluations = _apex_locator(vy0, coefficients, monkeypatch)
    roots = np.polynomial.Polynomial([vy0] + coefficients).roots()
    root = min(r.real for r in roots if abs(r.imag) < 1e-12 and 0.0 < r.real < 1.0)
    assert 0.0 <= s - root <= LOCATE_FREE_TOL
    assert evaluations <= 12
