"""The saltation loop, compiled: fly, enter the bed zone, build a sector, collide, extend, leave or stick.

:func:`run_trajectory` is the driver: each pass plans a step (:func:`plan_step`), takes it with the Dormand–Prince
stepper of :mod:`salt_core.integrate`, finds the first event inside it (``_flight_events`` or ``_contact_events``,
``_kink_events``, ``_break_events``: the scalar events of :mod:`salt_core.events`; ``_sphere_events``: the sphere
contacts of :mod:`salt_core.detect`), and either advances to the step's end
(:func:`advance`) or to the event, which changes the motion (:func:`take_event`): a zone entry builds a sector
(:mod:`salt_core.sectors`), a contact is an impact (:func:`impact`) after which the particle flies on, or stays in
enduring contact, or rests (:mod:`salt_core.contact_modes`); the records are :mod:`salt_core.records`. The loop's
state is one record, :data:`salt_core.layouts.RUN`; the kernel knows no units and no files, and
:mod:`salt_core.saltation` is the Python shell that packs parameters, sizes the buffers and reads the records.

A step that straddles a break of the forces loses the method's order where its error estimate cannot see it. At a
kink a step is aimed to end just past the kink level it would cross (on the parabola of the present vertical
motion), and a step whose stages still straddle a kink is taken again, shorter, to end there. A jump is a switch of
the law instead (:func:`salt_core.events.set_branches`). Above a kink the log term is a logarithm singular y_r below
it, whose Taylor series converges only within the centre's height above that level: a step moves the centre at most
``SINGULAR_ROOM`` of it.
"""

import math

import numpy as np

from salt_core import lattice as _lattice
from salt_core._jit import kernel
from salt_core.collision import impact_restitution, resolve_contacts_into
from salt_core.contact_modes import (after_collision, at_rest_in_contact, follow_contact, groove_lets_go, held,
                                     touching_spheres)
from salt_core.detect import (MAX_CANDIDATES, MAX_TOUCHING, STEP_REACH, TOUCH_TOL, TRAVEL_FRACTION,
                              first_gap_root, gather_touching, lift_clear, path_misses, path_speed_bound)
from salt_core.dynamics import centre_flow, history_size, particle_reynolds_in, rotational_reynolds_in
from salt_core.events import (DRAG_BY_SIDE, DRAG_HELD, DRAG_OWN, EV_APEX, EV_BOTTOM, EV_CONTACT, EV_DRAG_BREAK,
                              EV_EDDY, EV_ENTRY, EV_EXIT, EV_GRIP, EV_KINK, EV_LIFT, EV_NONE, EV_SLIP, EXCURSION_BAND,
                              KINK_AIM, KINK_REDO, MAX_STALLED, SINGULAR_ROOM, dense_ready, excursion_across,
                              finite_state, flow_has_kinks, in_hold_band, kink_level, locate_scalar, no_progress,
                              on_flow_branch_above, restart, scalar_event, time_to_level)
from salt_core.forces import SPIN_RE_CROSSING, drag_branch, drag_jump_reynolds
from salt_core.integrate import dense_coefficients_rows, dense_eval, dp5_step, next_step_size
from salt_core.layouts import (C_MU, C_RC, C_UREG, ENTRY_PASSED, ENTRY_STUCK, FAIL_BUFFER, FAIL_COLLISION_CAP,
                               FAIL_NONE, FAIL_NONFINITE, FAIL_STEP_BUDGET, FAIL_STEP_UNDERFLOW, FAILED, M_D,
                               M_DRAG_LAW, M_DRAG_ON, M_FLOW_SIDE, M_RHO_S, M_SHEAR_LIFT_ON, M_SPIN_TORQUE_ON,
                               M_TURB_U, M_TURB_V, M_TURB_W, M_TURBULENCE_ON, M_Y_R, MAX_JUMPS, MODE_FREE,
                               MODE_GROOVE, MODE_ROLL, MODE_SLIDE, N_CTX, P_BETA0, P_STUCK_TIME, P_EDDY_END,
                               P_REST_DRIFT, P_EDDY_INDEX, P_COLLAPSE_DT, P_DB, P_E, P_H_MAX, P_JUMP_FLIGHT, P_KIND,
                               P_MAX_COLL, P_MAX_EXT,
                               P_MAX_JUMPS, P_MAX_STEPS, P_MU, P_MU_F, P_RECORD_PATH, P_RINGS, P_RTOL, P_SUPPORT, P_T0,
                               P_T_MAX, P_V_REST, P_WET, P_Y_HIGH, P_Y_LOW, PASSED_THROUGH, RUNNING, SECT_COLLISIONS,
                               SECT_Y, STUCK, SUSPENDED, TIME_LIMIT)
from salt_core.motion import contact_forces, project_onto_contact
from salt_core.records import (MAX_RATTLE, account, bouncing_in_place, finish_run, rattles, record_collisions,
                               record_jump, record_path_point, record_takeoff)
from salt_core.sectors import close_entry, extend_to_hold, leave_zone, open_sector, step_candidates
from salt_core.turbulence import begin_eddy


# ---- buffers, allocated once per run -------------------------------------------------------------------------
@kernel(allocates=True)
def _state_buffers(state0, n_state):
    """The state (the nine of ``state0``, then a reset Basset history), the stepper's arrays, dense states."""
    y = np.zeros(n_state)
    for i in range(9):
        y[i] = state0[i]
    # dense states for event functions: ev9 for those that read the first nine, ev6 for position and velocity
    return (y, np.empty(n_state), np.empty(n_state), np.empty(n_state), np.empty(n_state), np.empty((7, n_state)),
            np.empty((n_state, 4)), np.empty(9), np.empty(6))


@kernel(allocates=True)
def _bed_buffers(cfg, rc, travel, fixed):
    """Candidate list, hash grid, base sector, and the current sector's window: its sites, centres and sphere ids.
    A candidate search reaches R_c + half the chord + the path's deviation from the chord from the chord's midpoint,
    the last two each at most the step's path bound (a step whose bound exceeds STEP_REACH times its travel is taken
    again): the candidate buffer and the grid hold every site within that reach. The window holds
    ``numerics.max_extensions`` extensions, and at least twice the sites within :func:`window_radius`, so that a
    full window dropping what lies beyond that radius has room for many extensions more. With a support layer the
    centres and ids hold a second block of rows, the support sphere of window sphere k in row k + capacity
    (:func:`salt_core.lattice.place_support`), and a search finds twice the candidates."""
    d_b = cfg[P_DB]
    support = 2 if cfg[P_SUPPORT] > 0.0 and fixed.shape[0] == 0 else 1
    reach_sites = (rc + 1.5 * STEP_REACH * travel) / d_b + 1.0
    cand = np.empty(max(MAX_CANDIDATES, support * (int(math.pi * (reach_sites + 1.0) ** 2 / 0.8660254) + 16),
                        fixed.shape[0]), dtype=np.int64)
    # a window that dropped what lies beyond window_radius spans less than a grid side (1.16: lattice index steps
    # per d_b, hexagonal)
    side = _lattice.grid_side(max(reach_sites, 1.16 * window_radius(cfg, rc, travel) / d_b + 1.0))
    grid = -np.ones((side, side), dtype=np.int64)
    base = _lattice.base_sites(int(cfg[P_KIND]), int(cfg[P_RINGS]))
    kept_sites = int(math.pi * (window_radius(cfg, rc, travel) / d_b + 1.0) ** 2 / 0.8660254) + 1
    capacity = max(base.shape[0] * (int(cfg[P_MAX_EXT]) + 1), fixed.shape[0], 2 * kept_sites + base.shape[0])
    return (cand, grid, base, np.zeros((capacity, 2), dtype=np.int64), np.zeros((support * capacity, 3)),
            np.zeros(support * capacity, dtype=np.int64))


@kernel
def window_radius(cfg, rc, travel):
    """The horizontal distance [m] from the particle beyond which a full window drops spheres: the reach of a step's
    candidate search from the particle, and the reach of the extensions that searches make, with a base of room."""
    return rc + 2.0 * STEP_REACH * travel + 2.0 * (cfg[P_RINGS] + 1.0) * cfg[P_DB]


@kernel(allocates=True)
def _contact_buffers(rc, mu, v_rest):
    """Contact context, slip direction, touching spheres and their normals, velocities around an impact, and the
    scratch of the impact law and of the rest test."""
    ctx = np.zeros(N_CTX)
    ctx[C_RC] = rc
    ctx[C_MU] = mu
    ctx[C_UREG] = v_rest
    return (ctx, np.zeros(3), np.empty((MAX_TOUCHING, 3)), np.empty(MAX_TOUCHING, dtype=np.int64), np.empty(3),
            np.empty(3), np.empty(3), np.empty(3), np.empty((MAX_TOUCHING, 8)), np.empty((3, 5)),
            np.empty(3, dtype=np.int64))


@kernel(allocates=True)
def _break_buffers(model):
    """The force law's breaks: the kink levels of the flow, which breaks away from fixed levels are on (the drag
    law's jump, the spin torque's kink), their event functions at the step's start and end, and the model the
    stepper integrates with (the branches of the law's jumps, :func:`salt_core.events.set_branches`)."""
    kink_at = np.empty(3)
    for q in range(3):
        kink_at[q] = kink_level(q, model)
    break_on = np.zeros(2, dtype=np.bool_)
    break_on[0] = model[M_DRAG_ON] != 0.0 and drag_jump_reynolds(model[M_DRAG_LAW]) > 0.0
    break_on[1] = model[M_SPIN_TORQUE_ON] != 0.0
    return kink_at, break_on, np.full(2, np.nan), np.full(2, np.nan), model.copy()


@kernel
def _begin(st, y, model, flight, cfg, break_on):
    """The loop state at the release: free flight, no sector yet, a first step size."""
    st.t = cfg[P_T0]
    st.mode = MODE_FREE
    st.contact_k = -1
    st.contact_k2 = -1
    st.status = RUNNING
    st.reason = FAIL_NONE
    st.stalled = 0
    st.x_event = st.y_event = st.z_event = math.inf
    st.drag_rule = DRAG_BY_SIDE if break_on[0] else DRAG_OWN
    st.sector = -1
    st.cos_theta = 1.0
    st.sin_theta = 0.0
    st.max_y = y[1]
    st.last_coll_t = -1e300
    st.t_last_bed = -1e300
    st.in_zone = y[1] < cfg[P_Y_HIGH]
    st.build_now = st.in_zone
    st.t_acc = st.t
    st.x_acc = y[0]
    st.h = min(1e-3 * math.sqrt(model[M_D] / 9.81), cfg[P_H_MAX])
    st.n_eddies = 0
    st.t_eddy = math.inf
    st.turb_u = st.turb_v = st.turb_w = 0.0
    st.resting = False
    st.rest_x = st.rest_y = st.rest_z = math.inf
    if model[M_TURBULENCE_ON] != 0.0:
        if cfg[P_EDDY_INDEX] >= 0.0:
            # a run that starts inside a given eddy (another model's entry): its fluctuation is in the model vector
            enter_eddy(st, model, flight, int(cfg[P_EDDY_INDEX]) + 1, cfg[P_EDDY_END])
        else:
            next_eddy(st, y, model, flight)


@kernel
def next_eddy(st, y, model, flight):
    """The next eddy, born at the state ``y`` at ``st.t``: its fluctuation into ``model`` and ``flight`` (the
    stepper's copy), the time it ends into ``st.t_eddy``."""
    life = begin_eddy(st.n_eddies, y, centre_flow(y[1], model)[0], model)
    enter_eddy(st, model, flight, st.n_eddies + 1, st.t + life)


@kernel
def enter_eddy(st, model, flight, n_eddies, t_end):
    """The eddy whose fluctuation ``model`` holds becomes the current one: into ``flight`` (the stepper's copy)
    and the loop state, with ``n_eddies`` drawn so far and its end ``t_end`` [s]."""
    flight[M_TURB_U] = model[M_TURB_U]
    flight[M_TURB_V] = model[M_TURB_V]
    flight[M_TURB_W] = model[M_TURB_W]
    st.n_eddies = n_eddies
    st.t_eddy = t_end
    st.turb_u = model[M_TURB_U]
    st.turb_v = model[M_TURB_V]
    st.turb_w = model[M_TURB_W]


# ---- one pass of the loop --------------------------------------------------------------------------------------
@kernel(inline=True)
def plan_step(st, y, f0, model, cfg, rng, fixed, flight, ctx, base, sites, centres, ids, grid, cand, sph,
              sects, kink_at, n_kinks, rc, travel):
    """The next step's size ``st.h``: within the time limit; in the zone, at most ``travel`` [m] at the start
    speed; ending just past a kink it would cross. At the release in the zone the sector first holds every sphere
    the particle could overlap, and the particle is lifted onto one it lies inside. Returns False if that fails."""
    h = st.h
    if h > cfg[P_T_MAX] - st.t:
        h = cfg[P_T_MAX] - st.t
    st.n_cand = 0
    if st.in_zone:
        if st.t == cfg[P_T0] and st.sector == 0 and fixed.shape[0] == 0:
            n_cand, reason = extend_to_hold(st, y[0], y[2], rc, rng, cfg, base, sites, centres, ids, grid, cand,
                                            sph, sects)
            st.n_cand = n_cand
            if reason != FAIL_NONE:
                st.status = FAILED
                st.reason = reason
                return False
            if lift_clear(y, centres, st.n_sites, rc, sites.shape[0] if _lattice.has_support(sites, centres) else 0):
                sects[0, SECT_Y] = y[1]
                restart(st.mode, y, model, flight, ctx, f0, st.drag_rule)
                st.n_rhs += 1
        speed = math.sqrt(y[3] * y[3] + y[4] * y[4] + y[5] * y[5])
        if speed * h > travel:
            h = travel / speed
    # (a remainder too short to be a step is taken as an event at the start of the next)
    rem = st.t_eddy - st.t
    if rem < h and rem > 1e-9 * h:
        h = rem * (1.0 + KINK_AIM)
    y_r = model[M_Y_R]
    for q in range(n_kinks):
        g0 = y[1] - kink_at[q]
        if g0 > -TOUCH_TOL * rc:
            # above its kink the log term is analytic only within g0 + y_r of the centre: a step that moves farther
            # than a fraction of that has an error estimate that does not hold
            room = SINGULAR_ROOM * (g0 + y_r)
            if h * (abs(y[4]) + 0.5 * abs(f0[4]) * h) > room:
                h = min(h, time_to_level(-room, abs(y[4]), abs(f0[4])))
        # (in free flight the centre's own level, q = 0, is a switch of the branch instead, see set_branches)
        if (q > 0 or st.mode != MODE_FREE) and TOUCH_TOL * rc < abs(g0) < h * (abs(y[4]) + 0.5 * abs(f0[4]) * h):
            tau = time_to_level(g0, y[4], f0[4])
            if tau * (1.0 + KINK_AIM) < h:
                h = tau * (1.0 + KINK_AIM)
    st.h = h
    return True


@kernel(inline=True)
def _flight_events(st, y, y_new, K, Q, model, ctx, cfg, slip, ev6, q_ready):
    """Zone entry, passing below the zone, and (taken where they lie) zone exit and apex, of a free-flight step:
    (s_ev, ev, s_exit, s_apex, q_ready)."""
    h = st.h
    s_ev = 2.0
    ev = EV_NONE
    s_exit = 2.0
    s_apex = 2.0
    y_high = cfg[P_Y_HIGH]
    if not st.in_zone:
        if y_new[1] < y_high:
            q_ready = dense_ready(q_ready, h, K, Q)
            s_ev = locate_scalar(EV_ENTRY, MODE_FREE, y, Q, 0.0, 1.0, y[1] - y_high, model, ctx, cfg, slip, ev6)
            ev = EV_ENTRY
    else:
        if y_new[1] > y_high and y[1] <= y_high:
            q_ready = dense_ready(q_ready, h, K, Q)
            s_exit = locate_scalar(EV_EXIT, MODE_FREE, y, Q, 0.0, 1.0, y[1] - y_high, model, ctx, cfg, slip, ev6)
        y_low = cfg[P_Y_LOW]
        if y_new[1] < y_low:
            q_ready = dense_ready(q_ready, h, K, Q)
            s = locate_scalar(EV_BOTTOM, MODE_FREE, y, Q, 0.0, 1.0, y[1] - y_low, model, ctx, cfg, slip, ev6)
            if s < s_ev:
                s_ev, ev = s, EV_BOTTOM
    if y[4] > 0.0 and y_new[4] <= 0.0:
        q_ready = dense_ready(q_ready, h, K, Q)
        s_apex = locate_scalar(EV_APEX, MODE_FREE, y, Q, 0.0, 1.0, y[4], model, ctx, cfg, slip, ev6)
    return s_ev, ev, s_exit, s_apex, q_ready


@kernel(inline=True)
def _contact_events(st, y, y_new, K, Q, model, ctx, cfg, slip, ev9, q_ready):
    """Lift-off and, on one sphere, the roll/slide transitions of an enduring-contact step: (s_ev, ev, q_ready)."""
    mode = st.mode
    s_ev = 2.0
    ev = EV_NONE
    g0 = scalar_event(EV_LIFT, mode, y, model, ctx, cfg, slip)
    g1 = scalar_event(EV_LIFT, mode, y_new, model, ctx, cfg, slip)
    # (not while the modes cycle: the contact then holds for this step, see MAX_STALLED)
    if g0 > 0.0 and g1 <= 0.0 and st.stalled < MAX_STALLED:
        q_ready = dense_ready(q_ready, st.h, K, Q)
        s_ev = locate_scalar(EV_LIFT, mode, y, Q, 0.0, 1.0, g0, model, ctx, cfg, slip, ev9)
        ev = EV_LIFT
    if mode != MODE_GROOVE:
        sub = EV_SLIP if mode == MODE_ROLL else EV_GRIP
        g0 = scalar_event(sub, mode, y, model, ctx, cfg, slip)
        g1 = scalar_event(sub, mode, y_new, model, ctx, cfg, slip)
        if g0 > 0.0 and g1 <= 0.0:
            q_ready = dense_ready(q_ready, st.h, K, Q)
            s = locate_scalar(sub, mode, y, Q, 0.0, 1.0, g0, model, ctx, cfg, slip, ev9)
            if s < s_ev:
                s_ev, ev = s, sub
    return s_ev, ev, q_ready


@kernel(inline=True)
def _kink_events(st, y, y_new, K, Q, model, flight, ctx, cfg, slip, ev6, kink_at, n_kinks, rc, s_ev, ev, q_ready):
    """The first crossing of a kink level of the flow inside the step, if before ``s_ev``: (s_ev, ev, q_ready)."""
    mode = st.mode
    for q in range(n_kinks):
        g0 = y[1] - kink_at[q]
        g1 = y_new[1] - kink_at[q]
        if q == 0 and mode == MODE_FREE:
            # the step integrated the branch of its side of the roughness level (restart): an end on the other
            # side is the crossing, also when the step starts on the level
            crossed = on_flow_branch_above(y_new, model) != (flight[M_FLOW_SIDE] > 0.0)
            g0 = scalar_event(EV_KINK, mode, y, model, ctx, cfg, slip)   # the event function's own value
        else:
            # a step that starts on the level (just after this event; a contact projection may have nudged the
            # centre back across it) has its kink at its start: nothing to end
            crossed = abs(g0) > TOUCH_TOL * rc and (g0 > 0.0) != (g1 > 0.0)
        if crossed:
            q_ready = dense_ready(q_ready, st.h, K, Q)
            s = locate_scalar(EV_KINK + q, mode, y, Q, 0.0, 1.0, g0, model, ctx, cfg, slip, ev6)
            if s < s_ev:
                s_ev, ev = s, EV_KINK + q
    return s_ev, ev, q_ready


@kernel(inline=True)
def _break_events(st, y, y_new, K, Q, model, flight, ctx, cfg, slip, ev9, break_on, break_prev, break_end, s_ev,
                  ev, q_ready):
    """The drag law's jump and the spin torque's kink, in free flight (in enduring contact the motion can follow a
    break, and its steps would end at every one of them): (s_ev, ev, q_ready)."""
    mode = st.mode
    if mode != MODE_FREE or not (break_on[0] or break_on[1]):
        return s_ev, ev, q_ready
    # both event functions at the step's end (scalar_event's values, to the bit) from one evaluation of the flow
    u_end, du_dy_end = centre_flow(y_new[1], model)
    for b in range(2):
        if not (break_on[b] and not (b == 0 and st.drag_rule == DRAG_HELD)):
            continue
        g0 = break_prev[b]
        if g0 != g0:
            g0 = scalar_event(EV_DRAG_BREAK + b, mode, y, model, ctx, cfg, slip)
        if b == 0:
            break_end[b] = particle_reynolds_in(y_new, model, u_end) - drag_jump_reynolds(model[M_DRAG_LAW])
        else:
            break_end[b] = rotational_reynolds_in(y_new, model, du_dy_end) - SPIN_RE_CROSSING
        break_prev[b] = np.nan
        if b == 0:
            # the step integrated the branch of its side of the drag's jump (restart): an end on the other side is
            # the crossing, also when the step starts on the jump (just after the crossing before it)
            side = 1.0 if flight[M_DRAG_LAW] == drag_branch(model[M_DRAG_LAW], True) else -1.0
            crossed = side * break_end[b] < 0.0 and side * g0 >= 0.0
            if (side * g0 > 0.0 and side * break_end[b] > 0.0 and max(side * g0, side * break_end[b])
                    < EXCURSION_BAND * drag_jump_reynolds(model[M_DRAG_LAW])):
                # both ends on the branch's side, near the jump: a brief excursion across it between them is a
                # crossing too
                q_ready = dense_ready(q_ready, st.h, K, Q)
                s = excursion_across(EV_DRAG_BREAK, mode, y, Q, side, model, ctx, cfg, slip, ev9)
                if s < s_ev:
                    s_ev, ev = s, EV_DRAG_BREAK
        else:
            crossed = abs(g0) > TOUCH_TOL * SPIN_RE_CROSSING and (g0 > 0.0) != (break_end[b] > 0.0)
        if crossed:
            q_ready = dense_ready(q_ready, st.h, K, Q)
            s = locate_scalar(EV_DRAG_BREAK + b, mode, y, Q, 0.0, 1.0, g0, model, ctx, cfg, slip, ev9)
            if s < s_ev:
                s_ev, ev = s, EV_DRAG_BREAK + b
    return s_ev, ev, q_ready


@kernel(inline=True)
def _eddy_event(st, s_ev, ev):
    """The end of the eddy inside the step, if before ``s_ev`` (never without eddies: t_eddy is inf)."""
    if st.t + st.h >= st.t_eddy:
        s = max((st.t_eddy - st.t) / st.h, 0.0)
        if s < s_ev:
            return s, EV_EDDY
    return s_ev, ev


@kernel(inline=True)
def _sphere_events(st, y, Q, rc, travel, rng, cfg, fixed, base, sites, centres, ids, grid, cand, sph, sects, ev6,
                   s_ev, ev):
    """The first contact with a candidate sphere inside a zone step, if before ``s_ev``: (s_ev, ev, ev_k, redo),
    with redo True if the step must be taken again, shorter (its path bound exceeds its reach; ``st.h`` set)."""
    ev_k = -1
    path_bound = path_speed_bound(Q) * (1.0 + 1e-9) + 1e-12 * rc
    if path_bound > STEP_REACH * travel:
        # much faster at its end than at its start (a grain falling from its apex): the same step, shorter
        st.h *= 0.9 * STEP_REACH * travel / path_bound
        return s_ev, ev, ev_k, True
    n_cand, deviation, reason = step_candidates(st, y, Q, rc, rng, cfg, fixed, base, sites, centres, ids, grid,
                                                cand, sph, sects)
    st.n_cand = n_cand
    if reason != FAIL_NONE:
        st.status = FAILED
        st.reason = reason
        return s_ev, ev, ev_k, False
    mode = st.mode
    for c in range(n_cand):
        k = cand[c]
        if mode != MODE_FREE and (k == st.contact_k or (mode == MODE_GROOVE and k == st.contact_k2)):
            continue
        if path_misses(y, Q, centres[k, 0], centres[k, 1], centres[k, 2], rc, deviation):
            continue
        s = first_gap_root(y, Q, centres[k, 0], centres[k, 1], centres[k, 2], rc, path_bound, ev6)
        if s < s_ev:
            s_ev, ev, ev_k = s, EV_CONTACT, k
    return s_ev, ev, ev_k, False


@kernel(inline=True)
def advance(st, y, y_new, f0, K, model, flight, ctx, err, n_kinks, break_prev, break_end, slip, cfg):
    """To the end of a step without event: the state, the contact it follows, the branches of the law."""
    h = st.h
    if not no_progress(y_new, st.x_event, st.y_event, st.z_event, model[M_D]):
        st.stalled = 0
    st.t += h
    account(st, st.t, y_new[0])
    for i in range(y.shape[0]):
        y[i] = y_new[i]
    if st.mode != MODE_FREE:
        follow_contact(st, y, model, ctx, cfg[P_MU], cfg[P_V_REST], 0.5 * model[M_D], slip)
        restart(st.mode, y, model, flight, ctx, f0, st.drag_rule)
        st.n_rhs += 1
    else:
        for i in range(y.shape[0]):
            f0[i] = K[6, i]
        if st.drag_rule == DRAG_HELD:
            break_end[0] = scalar_event(EV_DRAG_BREAK, st.mode, y, model, ctx, cfg, slip)
            if not in_hold_band(break_end[0], drag_jump_reynolds(model[M_DRAG_LAW])):
                st.drag_rule = DRAG_BY_SIDE   # Re has left the jump: its side decides again (just below)
        for b in range(2):
            break_prev[b] = break_end[b]
        if ((st.drag_rule == DRAG_BY_SIDE
             and (flight[M_DRAG_LAW] == drag_branch(model[M_DRAG_LAW], True)) != (break_end[0] > 0.0))
                or (n_kinks > 0 and (flight[M_FLOW_SIDE] > 0.0) != on_flow_branch_above(y, model))):
            # a step that started a round-off across a jump from its branch's side ends on the other: the law
            # follows from here
            restart(st.mode, y, model, flight, ctx, f0, st.drag_rule)
            st.n_rhs += 1
    if y[1] > st.max_y:
        st.max_y = y[1]
    st.h = min(next_step_size(h, err), cfg[P_H_MAX])


@kernel
def impact(st, y, model, cfg, ctx, centres, ids, cand, ev_k, coll, jumps, sects, touch, normals, v_in, w_in,
           v_out, w_out, slip, tmp, work, scratch):
    """A collision at ``y`` with every sphere touching at this instant, resolved together; its records, the jump it
    ends, and the motion after it. Returns False if a record buffer is full."""
    d_s = model[M_D]
    a = 0.5 * d_s
    rc = ctx[C_RC]
    in_contact = st.mode != MODE_FREE
    n_t = gather_touching(y, centres, cand, st.n_cand, ev_k, st.contact_k if in_contact else -1,
                          st.contact_k2 if in_contact else -1, rc, touch, normals)
    for i in range(3):
        v_in[i] = y[3 + i]
        w_in[i] = y[6 + i]
    e = impact_restitution(cfg[P_E], cfg[P_WET] != 0.0, v_in, normals, n_t, model[M_RHO_S], d_s, cfg[P_MU_F])
    # a non-converged multi-contact sweep returns the frictionless plastic impulse: dissipative, order-independent
    # and non-penetrating, so the run goes on
    rwork, lin, idx = scratch
    resolve_contacts_into(v_in, w_in, normals, n_t, a, e, cfg[P_MU], cfg[P_BETA0], 1e-12, 2000, v_out, w_out, rwork)
    for i in range(3):
        y[3 + i] = v_out[i]
        y[6 + i] = w_out[i]
    for i in range(9, y.shape[0]):
        y[i] = 0.0   # the Basset history restarts at a collision (salt_core.dynamics)
    if not record_collisions(st, coll, touch, ids, normals, n_t, y, v_in, w_in, v_out, w_out, e):
        st.status = FAILED
        st.reason = FAIL_BUFFER
        return False
    # a jump ends at the first collision after the particle left the zone, or (jumps.definition = "flight") at
    # the end of a free flight that went far enough
    jump_flight = cfg[P_JUMP_FLIGHT]
    if jump_flight > 0.0:
        ends_jump = (not in_contact and st.have_takeoff
                     and (y[0] - st.to_x) ** 2 + (y[2] - st.to_z) ** 2 >= jump_flight * jump_flight)
    else:
        ends_jump = st.entry_coll == 0 and st.left_zone and st.have_takeoff
    if ends_jump:
        record_jump(st, jumps, y, v_in, d_s, cfg[P_DB])
        if st.n_jumps >= int(cfg[P_MAX_JUMPS]):
            st.status = MAX_JUMPS
    st.left_zone = False
    st.entry_coll += 1
    sects[st.entry_row, SECT_COLLISIONS] = st.entry_coll
    if bouncing_in_place(st, y, cfg[P_DB], int(cfg[P_MAX_COLL]), cfg[P_COLLAPSE_DT]) and st.status == RUNNING:
        st.status = FAILED
        st.reason = FAIL_COLLISION_CAP
    st.have_takeoff = True
    record_takeoff(st, y)
    st.to_entry_coll = st.entry_coll
    dt_prev = st.t - st.last_coll_t
    if rattles(st, y, d_s):
        dt_prev = 0.0   # bouncing in place is an inelastic collapse, however slowly it dies away
    st.last_coll_t = st.t
    st.t_last_bed = st.t
    if st.status == RUNNING:
        after_collision(st, y, model, ctx, centres, touch, normals, n_t, cfg[P_MU], cfg[P_V_REST],
                        cfg[P_COLLAPSE_DT], dt_prev, a, slip, tmp, work, lin, idx)
    if st.status == STUCK:
        settle(st, y, cfg, model, sects)
    return True


@kernel
def settle(st, y, cfg, model, sects):
    """The particle is at rest, held by the spheres it touches (``st.status`` STUCK): without eddies the run ends
    stuck. With them it rests (:func:`rest_until_eddy`) and is stuck once it has rested ``stuck_time``."""
    if model[M_TURBULENCE_ON] != 0.0:
        st.status = RUNNING
        if not st.resting:
            account(st, st.t, y[0])
            st.resting = True
            # a grain that rattles in its pocket and comes to rest again near where it began rests on
            drift = cfg[P_REST_DRIFT]
            if not ((y[0] - st.rest_x) ** 2 + (y[1] - st.rest_y) ** 2 + (y[2] - st.rest_z) ** 2 < drift * drift):
                st.rest_since = st.t
                st.rest_x = y[0]
                st.rest_y = y[1]
                st.rest_z = y[2]
            for i in range(3, 9):
                y[i] = 0.0
        if st.t - st.rest_since >= cfg[P_STUCK_TIME]:
            st.status = STUCK
    if st.status == STUCK:
        close_entry(st, sects, ENTRY_STUCK)


@kernel
def rest_until_eddy(st, y, f0, model, flight, cfg, rc, fixed, grid, sites, centres, cand, sects, contact, tmp,
                    work):
    """At rest until the eddy ends (or the run's time limit): then the next eddy, and the rest test again with its
    force; held, the rest goes on (stuck once it lasted ``stuck_time``); moved, the motion from rest is chosen as
    after an impact (:func:`salt_core.contact_modes.after_collision`), a free flight being a take-off."""
    ctx, slip, normals, touch, v_in, w_in, v_out, w_out, rwork, lin, idx = contact
    t_next = min(st.t_eddy, cfg[P_T_MAX])
    account(st, t_next, y[0])
    st.t = t_next
    st.t_last_bed = t_next
    if t_next < st.t_eddy:
        return
    next_eddy(st, y, model, flight)
    mu = cfg[P_MU]
    n_t = touching_spheres(st, y, cfg, rc, fixed, grid, sites, centres, cand, touch, normals)
    if held(y, model, normals, n_t, mu, tmp, lin, idx):
        settle(st, y, cfg, model, sects)
        return
    st.resting = False
    st.n_reentrained += 1
    st.stalled = 0
    after_collision(st, y, model, ctx, centres, touch, normals, n_t, mu, cfg[P_V_REST], cfg[P_COLLAPSE_DT],
                    st.t - st.last_coll_t, 0.5 * model[M_D], slip, tmp, work, lin, idx)
    if st.status == STUCK:
        settle(st, y, cfg, model, sects)
        return
    if st.mode == MODE_FREE:
        record_takeoff(st, y)
    restart(st.mode, y, model, flight, ctx, f0, st.drag_rule)
    st.n_rhs += 1


@kernel(inline=True)
def eddy_turns(st, y, model, ctx, cfg, slip):
    """The contact event the new eddy's force has already passed at ``y`` (lift-off, slip, grip: its event
    function <= 0), taken at once; EV_NONE in free flight or if none."""
    mode = st.mode
    if mode == MODE_FREE:
        return EV_NONE
    if scalar_event(EV_LIFT, mode, y, model, ctx, cfg, slip) <= 0.0:
        return EV_LIFT
    if mode == MODE_ROLL and scalar_event(EV_SLIP, mode, y, model, ctx, cfg, slip) <= 0.0:
        return EV_SLIP
    if mode == MODE_SLIDE and scalar_event(EV_GRIP, mode, y, model, ctx, cfg, slip) <= 0.0:
        return EV_GRIP
    return EV_NONE


@kernel(inline=True)
def take_event(st, y, f0, K, Q, tmp, model, flight, cfg, err, s_ev, ev, ev_k, q_ready, break_prev, centres, ids,
               cand, coll, jumps, sects, contact, work):
    """To the event ``ev`` at the fraction ``s_ev`` of the step, and what it changes (``contact``: the buffers of
    :func:`_contact_buffers`). Returns False if a record buffer is full (the run then ends at once)."""
    ctx, slip, normals, touch, v_in, w_in, v_out, w_out, rwork, lin, idx = contact
    q_ready = dense_ready(q_ready, st.h, K, Q)
    dense_eval(y, Q, s_ev, tmp)
    st.t += s_ev * st.h
    account(st, st.t, tmp[0])
    # events that follow each other while nothing happens: the contact modes are cycling (measured from the last
    # event, not from the step's start: the steps between such events are as short as they); so do collisions
    # closer in time than an inelastic collapse's bounces (between two spheres whose groove the modes refuse)
    if ev != EV_EDDY:   # (an eddy's end is the flow's event, not a sign of the contact modes cycling)
        quick = ev == EV_CONTACT and (st.t - st.last_coll_t < cfg[P_COLLAPSE_DT] or st.rattle_n >= MAX_RATTLE)
        st.stalled = (st.stalled + 1 if quick or no_progress(tmp, st.x_event, st.y_event, st.z_event, model[M_D])
                      else 0)
        st.x_event = tmp[0]
        st.y_event = tmp[1]
        st.z_event = tmp[2]
    if ev == EV_DRAG_BREAK and st.stalled >= MAX_STALLED:
        st.drag_rule = DRAG_HELD
    for b in range(2):
        break_prev[b] = np.nan   # the state changes here (and a contact mode may follow)
    for i in range(y.shape[0]):
        y[i] = tmp[i]
    if ev == EV_EDDY:
        next_eddy(st, y, model, flight)
        ev = eddy_turns(st, y, model, ctx, cfg, slip)
        if ev == EV_NONE and st.mode != MODE_FREE:
            project_onto_contact(st.mode, y, model, ctx)   # as at a kink: the contact goes on from its surface
    st.h = min(max(next_step_size(st.h, err), 1e-6 * st.h), cfg[P_H_MAX])
    if y[1] > st.max_y:
        st.max_y = y[1]
    if ev == EV_ENTRY:
        st.in_zone = True
        st.build_now = True
    elif ev == EV_BOTTOM:
        st.status = PASSED_THROUGH
        close_entry(st, sects, ENTRY_PASSED)
    elif ev == EV_LIFT and not (st.mode == MODE_GROOVE
                                and groove_lets_go(st, y, model, ctx, centres, touch, cfg[P_MU], cfg[P_V_REST],
                                                   0.5 * model[M_D], slip, tmp, work)):
        st.mode = MODE_FREE
        st.contact_k = -1
        st.contact_k2 = -1
        record_takeoff(st, y)   # leaving an enduring contact is the take-off of the next jump
    elif ev == EV_SLIP:
        st.mode = MODE_SLIDE
        normal, frx, fry, frz, nx, ny, nz, f_roll = contact_forces(MODE_ROLL, y, model, ctx)
        # the contact point starts to slip against the friction rolling would have needed
        slip[0] = -frx / max(f_roll, 1e-300)
        slip[1] = -fry / max(f_roll, 1e-300)
        slip[2] = -frz / max(f_roll, 1e-300)
    elif ev == EV_GRIP:
        st.mode = MODE_ROLL
        project_onto_contact(st.mode, y, model, ctx)
    elif ev >= EV_KINK:
        if st.mode != MODE_FREE:
            project_onto_contact(st.mode, y, model, ctx)
    elif ev == EV_CONTACT:
        if not impact(st, y, model, cfg, ctx, centres, ids, cand, ev_k, coll, jumps, sects, touch, normals, v_in,
                      w_in, v_out, w_out, slip, tmp, work, (rwork, lin, idx)):
            return False
    restart(st.mode, y, model, flight, ctx, f0, st.drag_rule)
    st.n_rhs += 1
    return True


@kernel(allocates=True)
def run_trajectory(state0, model, cfg, atol, rng, fixed, coll, jumps, sects, sph, path, st, final):
    """Run one trajectory from ``state0`` until it ends; fill the record arrays and the loop state ``st`` (a
    :data:`salt_core.layouts.RUN` record: status, reason, counters); return the status.

    ``fixed`` (n, 3): with n > 0, the bed is these sphere centres at every entry, never extended and never drawn
    (a scene of known geometry); with n = 0 the random sectors of :mod:`salt_core.bed`. The buffers are allocated
    here, once; the loop itself (:func:`_loop`) allocates nothing, so it runs without reference counting.
    """
    if model[M_TURBULENCE_ON] != 0.0:
        model = model.copy()   # the loop writes each eddy's fluctuation into its model
    rc = 0.5 * (model[M_D] + cfg[P_DB])
    travel = TRAVEL_FRACTION * rc   # the most a zone step may travel at its start speed [m]
    state = _state_buffers(state0, 9 + history_size(model))
    bed = _bed_buffers(cfg, rc, travel, fixed)
    st.window_radius = window_radius(cfg, rc, travel)
    contact = _contact_buffers(rc, cfg[P_MU], cfg[P_V_REST])
    breaks = _break_buffers(model)
    _loop(st, model, cfg, atol, rng, fixed, coll, jumps, sects, sph, path, final, rc, travel, state, bed, contact,
          breaks)
    return st.status


@kernel
def _loop(st, model, cfg, atol, rng, fixed, coll, jumps, sects, sph, path, final, rc, travel, state, bed, contact,
          breaks):
    """The loop of :func:`run_trajectory`: one pass per step, until the run ends."""
    y, y_new, tmp, work, f0, K, Q, ev9, ev6 = state
    cand, grid, base, sites, centres, ids = bed
    ctx, slip, normals, touch, v_in, w_in, v_out, w_out, rwork, lin, idx = contact
    kink_at, break_on, break_prev, break_end, flight = breaks
    t_max = cfg[P_T_MAX]
    record_path = cfg[P_RECORD_PATH] != 0.0
    n_kinks = 0
    if flow_has_kinks(model):
        n_kinks = 3 if model[M_SHEAR_LIFT_ON] != 0.0 else 1
    _begin(st, y, model, flight, cfg, break_on)
    restart(st.mode, y, model, flight, ctx, f0, st.drag_rule)
    st.n_rhs += 1
    while st.status == RUNNING:
        if not finite_state(y):
            st.status = FAILED
            st.reason = FAIL_NONFINITE
            break
        if st.build_now:
            st.build_now = False
            if not open_sector(st, y, f0, rc, rng, cfg, fixed, base, sites, centres, ids, grid, sects, sph):
                st.status = FAILED
                st.reason = FAIL_BUFFER
                break
        if st.t >= t_max:
            st.status = SUSPENDED if st.t_last_bed < 0.5 * (t_max + cfg[P_T0]) else TIME_LIMIT
            break
        if st.resting:
            rest_until_eddy(st, y, f0, model, flight, cfg, rc, fixed, grid, sites, centres, cand, sects, contact,
                            tmp, work)
            continue
        if not plan_step(st, y, f0, model, cfg, rng, fixed, flight, ctx, base, sites, centres, ids, grid, cand,
                         sph, sects, kink_at, n_kinks, rc, travel):
            break
        err = dp5_step(st.mode, y, f0, st.h, flight, ctx, atol, cfg[P_RTOL], K, y_new, work)
        st.n_rhs += 6
        if not (err <= 1.0):  # also catches NaN
            st.n_rej += 1
            st.h = next_step_size(st.h, err) if err == err else 0.2 * st.h
            if st.h < 1e-14 * max(1.0, abs(st.t)):
                st.status = FAILED
                st.reason = FAIL_STEP_UNDERFLOW
            continue
        st.n_steps += 1
        if st.n_steps > int(cfg[P_MAX_STEPS]):
            st.status = FAILED
            st.reason = FAIL_STEP_BUDGET
            break
        # ---- the first event inside the step (the dense output is built at its first use) ------------------
        q_ready = False
        if st.mode == MODE_FREE:
            s_ev, ev, s_exit, s_apex, q_ready = _flight_events(st, y, y_new, K, Q, model, ctx, cfg, slip, ev6,
                                                               q_ready)
        else:
            s_exit = s_apex = 2.0
            s_ev, ev, q_ready = _contact_events(st, y, y_new, K, Q, model, ctx, cfg, slip, ev9, q_ready)
        s_ev, ev, q_ready = _kink_events(st, y, y_new, K, Q, model, flight, ctx, cfg, slip, ev6, kink_at, n_kinks,
                                         rc, s_ev, ev, q_ready)
        s_ev, ev, q_ready = _break_events(st, y, y_new, K, Q, model, flight, ctx, cfg, slip, ev9, break_on,
                                          break_prev, break_end, s_ev, ev, q_ready)
        s_ev, ev = _eddy_event(st, s_ev, ev)
        ev_k = -1
        if st.in_zone:
            if not q_ready:
                # the contact search reads the position and the velocity: the rest of the dense output waits for a
                # use (an event, the zone exit, the apex), which builds it whole
                dense_coefficients_rows(st.h, K, Q, 6)
            s_ev, ev, ev_k, redo = _sphere_events(st, y, Q, rc, travel, rng, cfg, fixed, base, sites, centres,
                                                  ids, grid, cand, sph, sects, ev6, s_ev, ev)
            if st.status != RUNNING:
                break
            if redo:
                st.n_steps -= 1
                st.n_rej += 1
                continue
        # a jump: the branch switches (an eddy's end: the frozen law of the step holds up to it)
        switched = ev == EV_DRAG_BREAK or ev == EV_EDDY or (ev == EV_KINK and st.mode == MODE_FREE)
        if ev >= EV_KINK and not switched and s_ev < KINK_REDO and s_ev * st.h > 1e-12 * max(1.0, abs(st.t)):
            # the step's stages straddle a kink the parabola did not foresee: take it again, ending at the kink
            st.h *= s_ev * (1.0 + KINK_AIM)
            st.n_steps -= 1
            st.n_rej += 1
            continue
        # ---- zone exit and apex inside the step, then to its end or to its event ----------------------------
        if s_exit <= min(s_ev, 1.0):
            dense_eval(y, Q, s_exit, ev9)
            leave_zone(st, st.t + s_exit * st.h, ev9, sects, grid, sites, fixed, sph)
        if s_apex <= min(s_ev, 1.0):
            dense_eval(y, Q, s_apex, ev9)
            if ev9[1] > st.max_y:
                st.max_y = ev9[1]
            if record_path:
                record_path_point(st, path, st.t + s_apex * st.h, ev9)
        if ev == EV_NONE:
            advance(st, y, y_new, f0, K, model, flight, ctx, err, n_kinks, break_prev, break_end, slip, cfg)
        elif not take_event(st, y, f0, K, Q, tmp, model, flight, cfg, err, s_ev, ev, ev_k, q_ready, break_prev,
                            centres, ids, cand, coll, jumps, sects, contact, work):
            break
        if record_path:
            record_path_point(st, path, st.t, y)
        if (st.status == RUNNING and st.mode != MODE_FREE
                and math.sqrt(y[3] ** 2 + y[4] ** 2 + y[5] ** 2) < cfg[P_V_REST]
                and at_rest_in_contact(st, y, model, cfg, rc, cfg[P_MU], fixed, grid, sites, centres, cand,
                                       touch, normals, tmp, lin, idx)):
            st.status = STUCK
            settle(st, y, cfg, model, sects)
    finish_run(st, sects, jumps, y, final)
