"""Breaks of the force law: where the forces are not smooth, an integrator step that straddles the break loses its
order, and its error estimate cannot tell. The loop therefore ends its steps at every break, as at an event, and
takes a step again when its stages straddled one (at a jump it switches the branch of the law instead):

- the breaks of the flow: the log law is zero below y_ref + y_r, so where the centre crosses that level the flow
  velocity has a kink and its gradient (in Ω_r: the Magnus force, the spin torque) a jump, and the shear lift has
  kinks where its sample points at y -+ d_s/2 cross it;
- the jump of the Schiller–Naumann drag at Re = 1000 (C_D from 0.4384 to the Newton 0.44);
- the kink of the spin torque at Re_omega = 7.93, where the law of Dennis et al. joins the Stokes rotlet.

Each test releases a grain over a row of bed spheres on a path through a break and compares its first landing with
:func:`salt_core.reference.replay` (DOP853 at rtol 1e-12, whose error control shrinks its steps onto the break).
"""

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from salt_core import layouts as lay
from salt_core.dynamics import derivatives_py, particle_reynolds, rotational_reynolds
from salt_core.flow import log_law_velocity
from salt_core.forces import NEWTON_RE, SPIN_RE_CROSSING
from salt_core.params import SaltationParams
from salt_core.reference import replay
from salt_core.saltation import model_vector, simulate

D = 0.005
# bed spheres along x at the level y_bed: a grain on them has its centre at y_bed + (d_s + d_b)/2 or higher
def _row(y_bed):
    return np.array([[k * D, y_bed, 0.0] for k in range(-20, 100)])


def _params():
    # rtol 1e-8, whatever the default: the breaks' error stands out of the integration error there
    return SaltationParams().replace(flow={"u_star": 0.1}, numerics={"max_jumps": 2, "rtol": 1e-8})


def _first_landing_difference(p, state0, y_bed):
    """|Δt| [s] and |Δr| [m] between salt_core's first collision on the row at ``y_bed`` and the replay's."""
    run = simulate(p, 0, state0=state0, bed=_row(y_bed))
    ref = replay(run, method="DOP853", rtol=1e-12, max_jumps=1)
    a, b = run.collisions[0], ref.collisions[0]
    assert a[lay.COLL_SPHERE] == b[lay.COLL_SPHERE]
    dr = np.linalg.norm(a[lay.COLL_X:lay.COLL_Z + 1] - b[lay.COLL_X:lay.COLL_Z + 1])
    return abs(a[lay.COLL_T] - b[lay.COLL_T]), dr, run


def test_a_flight_through_the_drag_jump_at_re_1000_lands_where_the_reference_does():
    """Thrown up from 20 mm at 0.1 m/s behind the flow (Re = 1570), the grain slows to Re < 1000 near its apex and
    passes Re = 1000 again on its way down. Measured: the landing agrees to 3.7e-9 m and 2.9e-9 s; with steps
    across the jump (before it was a break) 2.9e-7 m and 3.2e-7 s off."""
    p = _params()
    model = model_vector(p)
    y = 0.02
    state0 = np.array([0.0, y, 0.0, log_law_velocity(y, 0.1, p.y_ref, p.y_r, p.flow.kappa) - 0.1, 0.3, 0, 0, 0, 0])
    # the path crosses Re = 1000 twice (an independent solution, sampled)
    sol = solve_ivp(lambda t, s: derivatives_py(t, s, model), (0.0, 0.15), state0, method="DOP853", rtol=1e-10,
                    atol=1e-13, dense_output=True)
    re = np.array([particle_reynolds(sol.sol(t), model) for t in np.linspace(0.0, 0.15, 301)])
    assert np.count_nonzero(np.diff(np.sign(re - NEWTON_RE))) == 2
    dt, dr, run = _first_landing_difference(p, state0, 0.0)
    assert run.collisions[0, lay.COLL_T] > 0.15
    assert dr < 2e-8 and dt < 2e-8, (dr, dt)


def test_a_take_off_below_the_flow_kinks_lands_where_the_reference_does():
    """A grain thrown up from 1 mm, below y_ref + y_r = 1.42 mm, crosses that level and the shear lift's kink at
    3.92 mm on its way up and again on its way down to a row whose contact level is y = 0. Where the centre crosses
    y_ref + y_r, du_x/dy jumps (and with it Ω_r and the Magnus force): a switch of the law's branch, as at the
    drag's jump. Measured: the landing agrees to 1.2e-9 m and 9e-10 s, in 80 accepted steps and events before it.
    While the steps were aimed just past that level, each aimed step had its last stages across the jump and was
    rejected, so the steps crept up to it (127 before the landing; 5.5e-9 m off); while they were cut there on
    their dense output, 1.3e-7 m and 6.6e-8 s off."""
    p = _params()
    base = p.y_ref + p.y_r
    y = 0.001
    assert 0.0 < y < base
    state0 = np.array([0.0, y, 0.0, 0.3, 0.45, 0.0, 0.0, 0.0, 0.0])
    dt, dr, run = _first_landing_difference(p, state0, -D)
    t_landing = run.collisions[0, lay.COLL_T]
    assert t_landing > 0.05
    assert dr < 2e-8 and dt < 2e-8, (dr, dt)
    assert np.count_nonzero(run.path[:, 0] < t_landing) < 100


@pytest.mark.filterwarnings("ignore::salt_core.params.PhysicsWarning")
def test_a_flight_through_the_kink_of_the_spin_torque_lands_where_the_reference_does():
    """A 0.5 mm grain thrown from 3 mm with 400 rad/s of spin: its spin decays (in about 10 ms) through
    Re_omega = 7.93, 127 rad/s here. Measured: the landing on a row of 0.5 mm spheres agrees to 1.3e-11 m and
    4.4e-11 s; with steps across the kink 2.0e-9 m and 2.6e-9 s off (for 0.5 mm grains the kink set the median
    jump error at rtol 1e-7: 1e-7 with steps across it, 3e-9 with steps ending there)."""
    d = 0.5e-3
    p = SaltationParams().replace(particle={"diameter": d}, bed={"diameter": d}, flow={"u_star": 0.03},
                                  numerics={"max_jumps": 2, "rtol": 1e-8})
    model = model_vector(p)
    state0 = np.array([0.0, 0.003, 0.0, 0.1, 0.1, 0.0, 0.0, 0.0, -400.0])
    sol = solve_ivp(lambda t, s: derivatives_py(t, s, model), (0.0, 0.04), state0, method="DOP853", rtol=1e-10,
                    atol=1e-13, dense_output=True)
    re_w = np.array([rotational_reynolds(sol.sol(t), model) for t in np.linspace(0.0, 0.04, 401)])
    assert np.count_nonzero(np.diff(np.sign(re_w - SPIN_RE_CROSSING))) == 1
    run = simulate(p, 0, state0=state0, bed=np.array([[k * d, 0.0, 0.0] for k in range(-20, 200)]))
    ref = replay(run, method="DOP853", rtol=1e-12, max_jumps=1)
    a, b = run.collisions[0], ref.collisions[0]
    assert a[lay.COLL_SPHERE] == b[lay.COLL_SPHERE] and a[lay.COLL_T] > 0.04
    dr = np.linalg.norm(a[lay.COLL_X:lay.COLL_Z + 1] - b[lay.COLL_X:lay.COLL_Z + 1])
    dt = abs(a[lay.COLL_T] - b[lay.COLL_T])
    assert dr < 2e-10 and dt < 2e-10, (dr, dt)


def _rise(p, state0, y_bed):
    """salt_core's path from ``state0`` over the row at ``y_bed`` (x, y, z at its step ends), an independent DOP853
    solution (rtol 1e-13) at those times and as a dense solution, and the indices of the path up to its apex."""
    model = model_vector(p)
    run = simulate(p, 0, state0=state0, bed=_row(y_bed), record_path=True)
    t = run.path[:, 0]
    sol = solve_ivp(lambda t, s: derivatives_py(t, s, model), (0.0, t[-1]), state0, method="DOP853", rtol=1e-13,
                    atol=1e-20, dense_output=True)
    ref = sol.sol(t)
    return run.path[:, 1:4], ref, sol, np.nonzero(ref[4] >= 0.0)[0]


@pytest.mark.parametrize("height_rel, velocity, spin", [
    (0.30, (0.473, 0.573, -0.331), (-67.0, -86.0, -233.0)),   # take-offs of two jumps whose height was worst
    (0.68, (0.147, 0.299, -0.627), (-30.0, -70.0, -110.0)),   # at rtol 1e-6 (u* = 0.1 m/s, seeds 4 and 14)
])
def test_a_rise_through_the_shear_lift_kink_keeps_the_tolerance_on_its_way_to_the_apex(height_rel, velocity, spin):
    """Above the shear lift's kink its bottom sample's velocity is (u*/kappa) ln(1 + s/y_r), s the height above
    the kink: a logarithm whose Taylor series converges only within s + y_r. A step out of the kink that rose
    several y_r had an error its estimate could not see. Steps now move the centre at most half its height above
    that singular level. Measured at rtol 1e-6 (where it stands out; the path to the apex against an independent
    DOP853 solution at rtol 1e-13): the largest height error 1.1e-8 and 5.1e-9 m of a 10 mm rise, 1.4e-7 and
    9.4e-8 m before, at 2 to 3 more steps on the rise."""
    p = SaltationParams().replace(flow={"u_star": 0.1}, numerics={"max_jumps": 1, "rtol": 1e-6})
    kink = p.y_ref + p.y_r + 0.5 * D
    state0 = np.array((0.0, height_rel * D, 0.0) + velocity + spin)
    assert state0[1] < kink
    r, ref, sol, rising = _rise(p, state0, -0.5 * D)
    assert ref[1, rising[-1]] > kink + D   # the path rises well past the kink
    err = np.abs(r[rising, 1] - ref[1, rising]).max()
    assert err < 3e-8, err


def test_a_step_across_the_drag_jump_integrates_one_law_and_the_law_changes_at_the_crossing():
    """A 2 mm grain on 5 mm spheres rises through Re = 1000 (the take-off of the worst jump of a sweep at rtol 5e-7,
    u* = 0.08 m/s, seed 4). Steps that ended just past the jump still had their last stages on the other law, and
    the path error grew from 1e-10 to 1e-8 m within three steps of the crossing. Each step now integrates the
    branch of its own side, continued across the jump, and the law changes at the located crossing. Measured at
    rtol 5e-7 against an independent DOP853 solution at rtol 1e-13: the largest error up to the apex 1.3e-9 m,
    6.2e-8 m before (the sweep's worst height error 7.6e-6 before, 8.7e-7 now). With the horizontal components'
    error measured against the height (:func:`salt_core.integrate.error_scales`) instead of each step's own
    displacement, that largest error is 6.0e-9 m."""
    p = SaltationParams().replace(particle={"diameter": 0.002}, flow={"u_star": 0.08},
                                  numerics={"max_jumps": 1, "rtol": 5e-7})
    model = model_vector(p)
    d = p.particle.diameter
    state0 = np.array([0.0, 1.639 * d, 0.0, 0.0781, 0.4704, -0.1543, -40.09, -77.62, -250.39])
    r, ref, sol, rising = _rise(p, state0, -0.3 * D)
    re = np.array([particle_reynolds(ref[:, k], model) for k in rising])
    assert re[0] > NEWTON_RE > re[-1]   # the rise crosses the jump
    err = np.linalg.norm(r[rising] - ref[:3, rising].T, axis=1).max()
    assert err < 2e-8, err


def test_a_brief_excursion_across_the_drag_jump_within_one_step_is_found():
    """A 2 mm grain whose Re rises from 979 to 1000.7 and falls back below 1000 within 1.1 ms (the take-off of the
    worst jump of a sweep at rtol 1e-6, u* = 0.08 m/s, seed 3): a step of 1.6 ms had both its ends below the jump
    and was integrated with the law below it throughout. A step whose ends lie near the jump on the same side is
    searched for the minimum distance to it on the dense output. Measured at rtol 1e-6 against an independent
    DOP853 solution at rtol 1e-13: the largest error up to the apex 2.2e-9 m, 8.9e-5 m with each step on the law
    of its ends' side and no search; 1.06e-8 m with the horizontal error scales of
    :func:`salt_core.integrate.error_scales`."""
    p = SaltationParams().replace(particle={"diameter": 0.002}, flow={"u_star": 0.08},
                                  numerics={"max_jumps": 1, "rtol": 1e-6})
    model = model_vector(p)
    d = p.particle.diameter
    state0 = np.array([0.0, 1.42951463 * d, 0.0, 0.21383268, 0.42158153, -0.1072642, 111.04583421, 31.91462935,
                       -214.3207699])
    r, ref, sol, rising = _rise(p, state0, -0.3 * D)
    re = np.array([particle_reynolds(sol.sol(s), model) for s in np.linspace(0.0, 0.006, 61)])
    assert re[0] < NEWTON_RE < re.max() < 1.001 * NEWTON_RE and re[-1] < NEWTON_RE   # the brief excursion
    err = np.linalg.norm(r[rising] - ref[:3, rising].T, axis=1).max()
    assert err < 3e-8, err


def test_a_fall_held_on_the_drag_jump_is_followed_by_a_held_branch_not_by_endless_switches():
    """A sliding mode on the jump: a grain settles in still water with a density whose terminal velocity lies
    inside the jump, so above Re = 1000 (C_D = 0.44) it slows down and below (C_D = 0.4384) it speeds up, and the
    motion clings to Re = 1000. The loop switched the branch at every crossing, a fraction of a step apart, until
    the step budget ran out (Basset run, u* = 0.05 m/s, seed 34: 299 421 events 4e-14 s apart; here, without the
    hold, the 3000 steps of this test's budget end the fall as failed at Re = 1000). Now the branch is held after
    MAX_STALLED switches without progress: the fall runs to its time limit in 35 steps, at a settling speed between
    the two branches' terminal speeds."""
    from salt_core.forces import DRAG_SN_BELOW, drag_coefficient
    from salt_core.saltation import initial_state
    p = SaltationParams().replace(flow={"u_star": 0.0}, start={"height_rel": 200.0},
                                  numerics={"max_jumps": 2, "t_max": 1.5, "max_steps": 3000})
    rho_f = p.fluid.density
    nu = p.fluid.kinematic_viscosity
    g = p.flow.gravity
    w_jump = NEWTON_RE * nu / D                          # the settling speed at Re = 1000
    c_below = drag_coefficient(NEWTON_RE, DRAG_SN_BELOW)   # C_D at the jump on the law's lower branch
    c_above = 0.44
    c_mid = 0.5 * (c_below + c_above)
    # the submerged weight balances the drag of C_D = c_mid at Re = 1000
    rho_s = rho_f * (1.0 + 3.0 * c_mid * w_jump**2 / (4.0 * g * D))
    p = p.replace(particle={"density": rho_s})
    state0 = initial_state(p)
    state0[3] = 0.0
    state0[4] = -0.98 * w_jump                           # below the jump, speeding up toward it
    run = simulate(p, 0, state0=state0, record_path=False)
    assert run.status == "suspended", run.reason
    assert run.counters["steps"] < 600
    # held on one branch, the fall tends to that branch's terminal speed: between the two, each 0.1 % from the
    # jump's (the exact sliding motion would keep Re = 1000)
    from scipy.optimize import brentq
    weight_per_drag = 4.0 * (rho_s / rho_f - 1.0) * g * D / 3.0   # C_D w^2 at the terminal speed
    w_above = (weight_per_drag / c_above) ** 0.5
    w_below = brentq(lambda w: drag_coefficient(w * D / nu, DRAG_SN_BELOW) * w * w - weight_per_drag,
                     0.5 * w_jump, 2.0 * w_jump)
    assert w_above < w_jump < w_below < 1.002 * w_jump
    w_end = -run.final_state[4]
    assert w_above * (1.0 - 1e-9) <= w_end <= w_below * (1.0 + 1e-9)
    assert abs(run.final_state[3]) < 1e-12 and abs(run.final_state[5]) < 1e-12
