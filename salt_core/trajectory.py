"""The saltation loop as one compiled kernel: fly, enter the bed zone, build a sector, collide, extend, leave or stick.

Everything a trajectory does happens inside :func:`run_trajectory`, so a jump costs no Python overhead. The kernel
knows no units and no files: it reads packed vectors and writes into preallocated record arrays whose column
layouts are the ``COLL_*``, ``JUMP_*``, ``SECT_*`` and ``SPH_*`` constants below. :mod:`salt_core.saltation` is the
Python shell that packs parameters, sizes the buffers and turns the records into a result object.

Events are located by root-finding (Illinois) on the stepper's dense output: entry into and exit from the bed zone,
falling below it (passed through), the flight apex, contact with any candidate sphere, the breaks of the force law
(the levels where the log-law forces break, the jump of the Schiller–Naumann drag at Re = 1000 and the kink of the
spin torque at Re_omega = 7.93), and, in enduring contact, lift-off and the roll/slide transitions. A step that
straddles a break loses the method's order where its error estimate cannot see it. At a kink a step is aimed to end
just past the kink level it would cross (on the parabola of the present vertical motion), and a step whose stages
still straddle a kink is taken again, shorter, to end there. A jump is a switch of the law instead: each step
integrates with the branch of the side it started on, continued across the jump, and the law changes at the
located crossing (a step aimed just past a jump has its last stages on the other law: its error estimate rejects
it, again and again on the way to the level). Two jumps are switched so, both in free flight: the drag's at
Re = 1000, and that of du_x/dy where the centre crosses the log law's roughness level
(:func:`salt_core.dynamics.centre_flow`).
Above a kink the log term is a logarithm singular y_r below it, whose Taylor series converges only within the
centre's height above that level: a step moves the centre at most ``SINGULAR_ROOM`` of it, so that right after a
kink, where y_r is all the room there is, the error estimate still holds. In the bed zone (free flight or enduring
contact) a step travels at most ``TRAVEL_FRACTION`` of the contact distance (at its start speed; a step whose path
bound from its dense output exceeds ``STEP_REACH`` times that is taken again, shorter). After the step, its
candidate spheres are the sector's spheres whose centres lie horizontally within the contact distance plus half the
chord plus the path's deviation from the chord of the chord's midpoint (the sector is extended until it holds every
site there), looked up in a small hash grid of the lattice, never by a scan of the whole sector. A candidate that
the step's chord passes farther than the contact distance plus that deviation needs no search; for the others the
gap is sampled on the dense output with a minimum search between samples, so that a grazing contact is not missed
however long the integrator would like its steps to be.
"""

import math

import numpy as np

from salt_core._jit import kernel
from salt_core import bed as _bed
from salt_core.collision import impact_stokes, resolve_contacts, wet_restitution
from salt_core.dynamics import (M_D, M_DRAG_LAW, M_DRAG_ON, M_FLOW_SIDE, M_GX, M_GY, M_GZ, M_MAGNUS_ON,
                                M_SHEAR_LIFT_ON, M_SPIN_TORQUE_ON, M_U_STAR, M_Y_R, M_Y_REF, history_size,
                                particle_reynolds, rotational_reynolds)
from salt_core.forces import DRAG_SCHILLER_NAUMANN, DRAG_SN_ABOVE, DRAG_SN_BELOW, NEWTON_RE, SPIN_RE_CROSSING
from salt_core.integrate import dense_coefficients, dense_eval, dp5_step, next_step_size
from salt_core.motion import (C_C2X, C_CX, C_MU, C_RC, C_UREG, MODE_FREE, MODE_GROOVE, MODE_ROLL,
                              MODE_SLIDE, N_CTX, contact_forces, contact_slip, external_force_torque, groove_forces,
                              mass_properties, project_onto_contact, rhs)

# ---- status codes (the message table lives in salt_core.saltation) ------------------------------------------
RUNNING, STUCK, SUSPENDED, PASSED_THROUGH, MAX_JUMPS, TIME_LIMIT, FAILED = 0, 1, 2, 3, 4, 5, 6
# reasons for FAILED
FAIL_NONE, FAIL_COLLISION_CAP, FAIL_EXTENSION_CAP, FAIL_BUFFER, FAIL_STEP_UNDERFLOW, FAIL_NONFINITE, \
    FAIL_STEP_BUDGET = range(7)

# ---- configuration vector -----------------------------------------------------------------------------------
(P_KIND, P_DB, P_SIGMA, P_Y0H, P_RINGS, P_Y_LOW, P_Y_HIGH, P_E, P_MU, P_BETA0, P_WET, P_MU_F, P_RTOL, P_T0,
 P_T_MAX, P_MAX_JUMPS, P_MAX_COLL, P_MAX_EXT, P_V_REST, P_COLLAPSE_DT, P_RECORD_PATH, P_H_MAX, P_MAX_STEPS) = range(23)
N_CFG = 23

# ---- record layouts -----------------------------------------------------------------------------------------
(COLL_T, COLL_SECTOR, COLL_SPHERE, COLL_NX, COLL_NY, COLL_NZ, COLL_X, COLL_Y, COLL_Z,
 COLL_VX, COLL_VY, COLL_VZ, COLL_WX, COLL_WY, COLL_WZ,
 COLL_VX1, COLL_VY1, COLL_VZ1, COLL_WX1, COLL_WY1, COLL_WZ1, COLL_NSIM, COLL_E, COLL_MODE) = range(24)
N_COLL = 24
(JUMP_T0, JUMP_T1, JUMP_X0, JUMP_X1, JUMP_LENGTH, JUMP_DZ, JUMP_DURATION, JUMP_HEIGHT, JUMP_U,
 JUMP_IMPACT_ANGLE, JUMP_REBOUND_ANGLE, JUMP_TAKEOFF_COLLISIONS, JUMP_SECTOR) = range(13)
N_JUMP = 13
(SECT_T, SECT_CX, SECT_CZ, SECT_SHIFT_X, SECT_SHIFT_Z, SECT_OX, SECT_OZ, SECT_THETA, SECT_Y0, SECT_FIRST_SPHERE,
 SECT_N_SPHERES, SECT_EXTENSIONS, SECT_COLLISIONS, SECT_OUTCOME, SECT_FI, SECT_FJ) = range(16)
SECT_STATE0 = 16   # 9 columns: the particle state at zone entry
SECT_T_EXIT = 25   # time of the zone exit (NaN while the entry has not left the zone)
SECT_EXIT = 26     # 9 columns: the particle state at the zone exit
N_SECT = 35
SPH_SECTOR, SPH_I, SPH_J, SPH_X, SPH_Y, SPH_Z = range(6)
N_SPH = 6
# entry outcomes
ENTRY_OPEN, ENTRY_LEFT, ENTRY_STUCK, ENTRY_PASSED, ENTRY_ENDED = 0, 1, 2, 3, 4
# ---- counters in the info vector ----------------------------------------------------------------------------
(I_STATUS, I_REASON, I_N_COLL, I_N_JUMPS, I_N_SECT, I_N_SPH, I_N_PATH, I_N_STEPS, I_N_REJECTED, I_N_RHS,
 I_N_EXT) = range(11)
N_INFO = 11

TRAVEL_FRACTION = 1.5   # in the bed zone a step moves at most this fraction of the contact distance
STEP_REACH = 1.5         # a zone step whose path may be longer than this multiple of its travel is taken again
MAX_CANDIDATES = 256     # the largest fixed bed (and the least room for the spheres within reach of one step)
STALL_MOVE = 1e-9        # an event after which the centre moved less than this fraction of d_s: nothing happened
MAX_STALLED = 16         # after this many such events a groove contact is taken whatever its normal forces
GROOVE_LET_GO = 1e-6     # groove normal forces below this fraction of the submerged weight count as zero
TOUCH_TOL = 1e-9         # relative gap under which spheres touch at one instant (simultaneous contacts)
# a contact is located where the gap has closed to below this fraction of R_c (1000x below TOUCH_TOL): at 1e-15
# the location fought the round-off of positions a metre downstream, 19 secant iterations a contact instead of 4
LOCATE_GAP_TOL = 1e-12
# a scalar event of free flight is located to a bracket of this fraction of the step: 1e-15 lies below the
# round-off resolution of a typical level crossing (18.5 Illinois iterations an event; at 1e-12, 12; and 5.4 since
# an iterate on the root itself, frequent where g is a level's difference, ends the search), and the
# restart lies past the event by far less than TOUCH_TOL R_c. The events of enduring contact (lift-off, slip, grip)
# keep 1e-15: 1e-12 is not measured there
LOCATE_FREE_TOL = 1e-12
LOCATE_CONTACT_TOL = 1e-15
EV_NONE, EV_ENTRY, EV_EXIT, EV_BOTTOM, EV_APEX, EV_CONTACT, EV_LIFT, EV_SLIP, EV_GRIP = 0, 1, 2, 3, 4, 5, 6, 7, 8
EV_KINK = 9   # 9, 10, 11: the centre crosses a level where the forces break (see _kink_level; at 9 a jump)
EV_DRAG_BREAK = 12   # the particle Reynolds number crosses NEWTON_RE, where the Schiller–Naumann drag jumps
EV_SPIN_BREAK = 13   # the rotational Reynolds number crosses SPIN_RE_CROSSING, the kink of the spin torque
KINK_AIM = 1e-5          # a step toward a kink (the flow's or the spin torque's) ends this fraction of itself past it
KINK_REDO = 1.0 - 1e-4   # a kink (or the spin torque's) found before this fraction of a step: taken again to end there
EXCURSION_BAND = 0.05    # a step with both ends within this fraction of Re = 1000 is searched for an excursion across
SINGULAR_ROOM = 0.5      # a step moves the centre at most this fraction of its height above a log term's singular level
# the drag's branch in free flight (_set_branches): the model's own law, the side of Re = 1000, or held
DRAG_OWN, DRAG_BY_SIDE, DRAG_HELD = 0, 1, 2
# a path that clings to Re = 1000 (a discontinuous law can hold the motion on its jump: a sliding mode) would be
# switched at every fraction of a step; after MAX_STALLED switches without progress the branch is held until Re
# leaves this band around 1000 (within it the two branches differ by at most 2.1 %)
DRAG_HOLD_BAND = EXCURSION_BAND


@kernel
def _in_hold_band(g):
    """Whether Re - NEWTON_RE = ``g`` lies in the band where a held drag branch stays held (DRAG_HOLD_BAND)."""
    return abs(g) <= DRAG_HOLD_BAND * NEWTON_RE


@kernel
def _finite_state(y):
    """True if every component of the state is finite (a scalar loop: no temporary array per step)."""
    for i in range(y.shape[0]):
        if not math.isfinite(y[i]):
            return False
    return True


@kernel
def _gap(y, cx, cy, cz, rc):
    """Gap |r - c| - R_c [m] for the position y[:3]."""
    dx = y[0] - cx
    dy = y[1] - cy
    dz = y[2] - cz
    return math.sqrt(dx * dx + dy * dy + dz * dz) - rc


@kernel
def _gap_and_rate(y, cx, cy, cz, rc):
    """Gap |r - c| - R_c [m] and its rate d/dt [m/s] for the state ``y``."""
    dx = y[0] - cx
    dy = y[1] - cy
    dz = y[2] - cz
    r = math.sqrt(dx * dx + dy * dy + dz * dz)
    return r - rc, (dx * y[3] + dy * y[4] + dz * y[5]) / r


@kernel
def _lift_clear(y, centres, n, rc):
    """If the particle at ``y`` overlaps one of the spheres centres[:n], lift it vertically until it overlaps none
    (it then touches the highest one it must clear) and return True; else False."""
    inside = False
    top = y[1]
    for k in range(n):
        dx = y[0] - centres[k, 0]
        dz = y[2] - centres[k, 2]
        s2 = rc * rc - dx * dx - dz * dz
        if s2 > 0.0:
            s = math.sqrt(s2)
            if abs(y[1] - centres[k, 1]) < s:
                inside = True
            top = max(top, centres[k, 1] + s)
    if inside:
        y[1] = top
    return inside


@kernel
def _dense_ready(ready, h, K, Q):
    """Fill the dense-output coefficients ``Q`` of the step unless ``ready``; returns True."""
    if not ready:
        dense_coefficients(h, K, Q)
    return True


@kernel
def _no_progress(y, x_last, y_last, z_last, d_s):
    """Whether the centre at ``y`` moved less than STALL_MOVE d_s from the last event's (x_last, y_last, z_last):
    then nothing happened since (contact modes that cycle without time passing, or with a grain at rest, a few
    nanoseconds per cycle)."""
    dx = y[0] - x_last
    dy = y[1] - y_last
    dz = y[2] - z_last
    return dx * dx + dy * dy + dz * dz < (STALL_MOVE * d_s) ** 2


@kernel
def _time_to_level(dy, v, a):
    """First time tau > 0 [s] at which dy + v tau + a tau^2 / 2 = 0 (a height dy [m] above a level, vertical velocity
    v [m/s], acceleration a [m/s^2]), or inf if it never does."""
    if abs(a) > 1e-300:
        disc = v * v - 2.0 * a * dy
        if disc < 0.0:
            return math.inf
        r1 = (-v - math.sqrt(disc)) / a
        r2 = (-v + math.sqrt(disc)) / a
        tau = math.inf
        if r1 > 0.0:
            tau = r1
        if 0.0 < r2 < tau:
            tau = r2
        return tau
    if v * dy < 0.0:
        return -dy / v
    return math.inf


@kernel
def _flow_has_kinks(model):
    """Whether the forces read the log law (a flow, and a force that reads it): then they have breaks at fixed
    levels (:func:`_kink_level`)."""
    return model[M_U_STAR] > 0.0 and (model[M_DRAG_ON] != 0.0 or model[M_MAGNUS_ON] != 0.0
                                      or model[M_SHEAR_LIFT_ON] != 0.0)


@kernel
def _on_flow_branch_above(y, model):
    """Whether the centre at ``y`` is above the roughness level y_ref + y_r, on the log law's logarithm branch (the
    test :func:`salt_core.flow.log_law_velocity` makes; the event function of that level is the same difference)."""
    return y[1] - model[M_Y_REF] > model[M_Y_R]


@kernel
def _set_branches(flight, model, mode, y, sided):
    """The branches of the force law the stepper integrates with, into ``flight`` (a copy of ``model``), so that a
    step may straddle a jump of the forces with every stage on one law (the crossing is an event, where the branch
    changes):

    - the drag, by ``sided``: DRAG_BY_SIDE (the Schiller–Naumann law in free flight) the branch of the side of
      Re = 1000 the state ``y`` is on, continued across it; DRAG_HELD the branch ``flight`` has (a path that
      clings to Re = 1000, see DRAG_HOLD_BAND); DRAG_OWN (or in enduring contact) the model's own law;
    - the log law at the centre (where the flow's forces read it), in free flight: the branch of the side of the
      roughness level (:func:`salt_core.dynamics.centre_flow`), where du_x/dy, and with it Ω_r and the fluid
      acceleration, jump; otherwise the law itself (in enduring contact a step can start on the level, where a
      projection onto the contact put it, and would end at it again and again)."""
    law = model[M_DRAG_LAW]
    if mode == MODE_FREE and sided != DRAG_OWN:
        held = flight[M_DRAG_LAW]
        re = particle_reynolds(y, model)
        if (sided == DRAG_HELD and (held == DRAG_SN_ABOVE or held == DRAG_SN_BELOW)
                and _in_hold_band(re - NEWTON_RE)):
            law = held   # (a collision that takes Re out of the band ends the hold)
        else:
            law = DRAG_SN_ABOVE if re > NEWTON_RE else DRAG_SN_BELOW
    flight[M_DRAG_LAW] = law
    side = 0.0
    if mode == MODE_FREE and _flow_has_kinks(model):
        side = 1.0 if _on_flow_branch_above(y, model) else -1.0
    flight[M_FLOW_SIDE] = side


@kernel
def _restart(mode, y, model, flight, ctx, f0, sided):
    """f0 = f(y) for the next step, with the branches of the force law that step integrates (:func:`_set_branches`
    into ``flight``): every restart of the stepper sets them, so a step always has them."""
    _set_branches(flight, model, mode, y, sided)
    rhs(mode, y, flight, ctx, f0)


@kernel
def _kink_level(q, model):
    """Centre height [m] of break ``q`` of the force law: the log law is zero below y_ref + y_r, so where the centre
    crosses that level (q = 0) the flow velocity has a kink and its gradient (in Ω_r, hence the Magnus force and
    the spin torque, and in the fluid acceleration) a jump; the shear lift has a kink where its sample points at
    y +- d_s/2 cross it (q = 1, 2). A step across a break loses the integrator's order unseen by its error
    estimate, so steps end there."""
    base = model[M_Y_REF] + model[M_Y_R]
    if q == 1:
        return base - 0.5 * model[M_D]
    if q == 2:
        return base + 0.5 * model[M_D]
    return base


@kernel(inline=True)
def _scalar_event(ev, mode, y, model, ctx, cfg, slip):
    """Value of a scalar event function at state ``y`` (roots are the events). Inlined: a call passed its five
    arrays as some 35 words, three times a step and at every iteration of a locator (2 % of a run; the same runs)."""
    if ev == EV_DRAG_BREAK:
        return particle_reynolds(y, model) - NEWTON_RE
    if ev == EV_SPIN_BREAK:
        return rotational_reynolds(y, model) - SPIN_RE_CROSSING
    if ev == EV_KINK:
        return (y[1] - model[M_Y_REF]) - model[M_Y_R]   # the test of _on_flow_branch_above
    if ev > EV_KINK:
        return y[1] - _kink_level(ev - EV_KINK, model)
    if ev == EV_ENTRY or ev == EV_EXIT:
        return y[1] - cfg[P_Y_HIGH]
    if ev == EV_BOTTOM:
        return y[1] - cfg[P_Y_LOW]
    if ev == EV_APEX:
        return y[4]
    if mode == MODE_GROOVE:
        n1, n2, fx, fy, fz, tx, ty, tz = groove_forces(y, model, ctx)
        return min(n1, n2)
    normal, fx, fy, fz, nx, ny, nz, f_roll = contact_forces(mode, y, model, ctx)
    if ev == EV_LIFT:
        return normal
    if ev == EV_SLIP:
        return ctx[C_MU] * normal - f_roll
    # EV_GRIP: slip velocity of the contact point along the initial slip direction
    ucx, ucy, ucz = contact_slip(y, nx, ny, nz, 0.5 * model[0])
    return ucx * slip[0] + ucy * slip[1] + ucz * slip[2]


@kernel
def _locate_scalar(ev, mode, y0, Q, sa, sb, ga, model, ctx, cfg, slip, tmp):
    """Illinois root of a scalar event in [sa, sb] with g(sa) = ga and a sign change; returns the fraction just past it."""
    dense_eval(y0, Q, sb, tmp)
    gb = _scalar_event(ev, mode, tmp, model, ctx, cfg, slip)
    tol = LOCATE_FREE_TOL if mode == MODE_FREE else LOCATE_CONTACT_TOL
    side = 0
    for _ in range(80):
        if gb == ga or sb - sa < tol:
            break
        s = sb - gb * (sb - sa) / (gb - ga)
        if not (sa < s < sb):
            s = 0.5 * (sa + sb)
        if ga == 0.0:
            # an iterate fell exactly on the root (counted on the start's side): the point just past it closes the
            # bracket, where the secant would only repeat sa and bisection crawl toward it (30 iterations)
            s = sa + 0.5 * tol
        # at least half the tolerance from either end, so that an iterate that converged onto the root from one
        # side is followed by one just across it
        s = min(max(s, sa + 0.5 * tol), sb - 0.5 * tol)
        dense_eval(y0, Q, s, tmp)
        g = _scalar_event(ev, mode, tmp, model, ctx, cfg, slip)
        if (g > 0.0) == (ga > 0.0):
            sa, ga = s, g
            if side == -1:
                gb *= 0.5
            side = -1
        else:
            sb, gb = s, g
            if side == 1:
                ga *= 0.5
            side = 1
        if gb == 0.0:   # sb is the root itself, and no iterate can move it
            break
    # the far side of the root: the next step starts past the event, so it cannot fire again at the restart
    return sb


@kernel
def _seen_from_side(ev, mode, y0, Q, s, side, model, ctx, cfg, slip, tmp):
    """side * g(s): the scalar event function at the fraction ``s`` of the step, positive on the ``side`` (+-1)."""
    dense_eval(y0, Q, s, tmp)
    return side * _scalar_event(ev, mode, tmp, model, ctx, cfg, slip)


@kernel
def _excursion_across(ev, mode, y0, Q, side, model, ctx, cfg, slip, tmp):
    """The fraction just past the first crossing of a brief excursion of the event function across zero, between
    two ends of the step on ``side``, or 2.0 if there is none: side * g falls at the start and rises at the end,
    and its minimum, found by bisection on the sign of its slope (differences on the dense output), is below zero."""
    ds = 1e-6
    g0 = _seen_from_side(ev, mode, y0, Q, 0.0, side, model, ctx, cfg, slip, tmp)
    if _seen_from_side(ev, mode, y0, Q, ds, side, model, ctx, cfg, slip, tmp) >= g0:
        return 2.0
    if _seen_from_side(ev, mode, y0, Q, 1.0, side, model, ctx, cfg, slip, tmp) <= _seen_from_side(
            ev, mode, y0, Q, 1.0 - ds, side, model, ctx, cfg, slip, tmp):
        return 2.0
    lo = 0.0
    hi = 1.0
    for _ in range(40):
        mid = 0.5 * (lo + hi)
        gm = _seen_from_side(ev, mode, y0, Q, mid, side, model, ctx, cfg, slip, tmp)
        if gm < 0.0:
            return _locate_scalar(ev, mode, y0, Q, 0.0, mid, side * g0, model, ctx, cfg, slip, tmp)
        if _seen_from_side(ev, mode, y0, Q, mid + ds, side, model, ctx, cfg, slip, tmp) < gm:
            lo = mid
        else:
            hi = mid
        if hi - lo < 4.0 * ds:
            break
    return 2.0


@kernel
def _locate_gap(y0, Q, sa, sb, cx, cy, cz, rc, off, tmp):
    """Root of gap - ``off`` to one sphere in [sa, sb] (>= 0 at sa, < 0 at sb); returns the fraction just before."""
    tmp = tmp[:3]   # the gap reads the position only
    dense_eval(y0, Q, sa, tmp)
    ga = _gap(tmp, cx, cy, cz, rc) - off
    dense_eval(y0, Q, sb, tmp)
    gb = _gap(tmp, cx, cy, cz, rc) - off
    side = 0
    for _ in range(100):
        if sb - sa < 1e-16 or gb == ga:
            break
        s = sb - gb * (sb - sa) / (gb - ga)
        if not (sa < s < sb):
            s = 0.5 * (sa + sb)
        dense_eval(y0, Q, s, tmp)
        g = _gap(tmp, cx, cy, cz, rc) - off
        if g >= 0.0:
            sa, ga = s, g
            if side == -1:
                gb *= 0.5
            side = -1
        else:
            sb, gb = s, g
            if side == 1:
                ga *= 0.5
            side = 1
        if ga < LOCATE_GAP_TOL * rc:
            break
    return sa


@kernel
def _chord_deviation(Q):
    """A bound [m] of the distance between the dense output's path of a step and its chord (the straight line between
    its ends): p(s) - chord(s) = sum_k Q_k (s^k - s) for k = 2..4, and |s^k - s| <= 1/4, 2/(3 sqrt 3), 3/4^(4/3)."""
    d2 = 0.0
    for i in range(3):
        d = 0.25 * abs(Q[i, 1]) + 0.3849002 * abs(Q[i, 2]) + 0.4724704 * abs(Q[i, 3])
        d2 += d * d
    return math.sqrt(d2)


@kernel
def _path_speed_bound(Q):
    """A bound [m] of |dp/ds| of the dense output's path p(s) over the step (s in [0, 1]), so also of its length:
    |dp_i/ds| <= |Q_i1| + 2 |Q_i2| + 3 |Q_i3| + 4 |Q_i4| per component."""
    b2 = 0.0
    for i in range(3):
        b = abs(Q[i, 0]) + 2.0 * abs(Q[i, 1]) + 3.0 * abs(Q[i, 2]) + 4.0 * abs(Q[i, 3])
        b2 += b * b
    return math.sqrt(b2)


@kernel
def _path_misses(y0, Q, cx, cy, cz, rc, deviation):
    """Whether the step's path stays farther than rc from the centre (cx, cy, cz): its chord does by more than the
    path's ``deviation`` from it (with a margin), so that the gap search could find nothing."""
    ax = y0[0]
    ay = y0[1]
    az = y0[2]
    bx = Q[0, 0] + Q[0, 1] + Q[0, 2] + Q[0, 3]   # the chord, to the dense output's end
    by = Q[1, 0] + Q[1, 1] + Q[1, 2] + Q[1, 3]
    bz = Q[2, 0] + Q[2, 1] + Q[2, 2] + Q[2, 3]
    px = cx - ax
    py = cy - ay
    pz = cz - az
    bb = bx * bx + by * by + bz * bz
    u = 0.0
    if bb > 0.0:
        u = min(1.0, max(0.0, (px * bx + py * by + pz * bz) / bb))
    dx = px - u * bx
    dy = py - u * by
    dz = pz - u * bz
    return math.sqrt(dx * dx + dy * dy + dz * dz) - deviation > rc * (1.0 + 1e-9) + 1e-15


@kernel
def _first_gap_root(y0, Q, cx, cy, cz, rc, reach, tmp):
    """First fraction in [0, 1] of the step at which the gap to one sphere closes while approaching, or 2.0.

    The gap is sampled at five points with its rate; between two samples it closes either by a sign change, or by
    a minimum below zero between a falling and a rising sample (a grazing path), found by bisection on the rate.
    ``reach`` [m] bounds the path length of the whole step: the gap changes no faster than the path, so a segment
    (or a bisection bracket) whose samples stand farther apart from the sphere than that allows holds no contact.
    A contact just resolved may start the step at a round-off overlap while separating: its gap is then measured
    from that overlap, so that only a return to it is a new contact.
    """
    n_seg = 4
    dense_eval(y0, Q, 0.0, tmp)
    ga, ra = _gap_and_rate(tmp, cx, cy, cz, rc)
    # touching and approaching at the start of the step: a contact now (an approach at the round-off level of
    # a tangent motion is none)
    if ga <= 0.0 and ra < -TOUCH_TOL * math.sqrt(tmp[3] * tmp[3] + tmp[4] * tmp[4] + tmp[5] * tmp[5]):
        return 0.0
    off = 0.0
    if ga < 0.0:
        off = ga
        ga = 0.0
    sa = 0.0
    for seg in range(1, n_seg + 1):
        sb = seg / n_seg
        dense_eval(y0, Q, sb, tmp)
        gb, rb = _gap_and_rate(tmp, cx, cy, cz, rc)
        gb -= off
        if gb < 0.0:
            if sa == 0.0 and off < 0.0:
                # the measured gap starts at zero and opens first: bracket its return from an open point
                s_open = sb
                for _ in range(60):
                    s_open *= 0.5
                    dense_eval(y0, Q, s_open, tmp)
                    if _gap_and_rate(tmp, cx, cy, cz, rc)[0] - off > 0.0:
                        sa = s_open
                        break
            return _locate_gap(y0, Q, sa, sb, cx, cy, cz, rc, off, tmp)
        if ra < 0.0 and rb > 0.0 and ga + gb <= reach * (sb - sa):
            # minimum inside, perhaps below zero: bisection on the rate
            lo = sa
            hi = sb
            for _ in range(60):
                mid = 0.5 * (lo + hi)
                dense_eval(y0, Q, mid, tmp)
                gm, rm = _gap_and_rate(tmp, cx, cy, cz, rc)
                if gm - off < 0.0:
                    return _locate_gap(y0, Q, sa, mid, cx, cy, cz, rc, off, tmp)
                if gm - off > 0.5 * reach * (hi - lo):
                    break   # the minimum lies in [lo, hi], within half that path of mid: above zero
                if rm < 0.0:
                    lo = mid
                else:
                    hi = mid
                if hi - lo < 1e-14:
                    break
        sa = sb
        ga = gb
        ra = rb
    return 2.0


@kernel
def _set_contact_sphere(ctx, first, centres, k):
    """Put sphere k's centre into the context: the first contact sphere (first=True) or the second."""
    base = C_CX if first else C_C2X
    ctx[base] = centres[k, 0]
    ctx[base + 1] = centres[k, 1]
    ctx[base + 2] = centres[k, 2]


@kernel
def _store_normal(normals, row, y, centres, k):
    """Unit normal from sphere k's centre to the particle centre, into normals[row]."""
    dx = y[0] - centres[k, 0]
    dy = y[1] - centres[k, 1]
    dz = y[2] - centres[k, 2]
    r = math.sqrt(dx * dx + dy * dy + dz * dz)
    normals[row, 0] = dx / r
    normals[row, 1] = dy / r
    normals[row, 2] = dz / r


@kernel
def _record_spheres(sph, n_sph, sector, sites, centres, first, n):
    """Append the sector's spheres first..n-1 to the sphere records; returns the new record count."""
    for k in range(first, n):
        sph[n_sph, SPH_SECTOR] = sector
        sph[n_sph, SPH_I] = sites[k, 0]
        sph[n_sph, SPH_J] = sites[k, 1]
        sph[n_sph, SPH_X] = centres[k, 0]
        sph[n_sph, SPH_Y] = centres[k, 1]
        sph[n_sph, SPH_Z] = centres[k, 2]
        n_sph += 1
    return n_sph


@kernel
def _near_sites(kind, d_b, pu, pw, grid, sites, centres, x, z, radius, out):
    """The spheres of the sector within horizontal ``radius`` [m] of the particle at (x, z) [m], lattice frame
    (pu, pw), into ``out``, and the site there nearest to the particle that the sector lacks (one traversal of the
    lattice around the particle): (count, missing, i, j), with missing False (and i = j = 0) if it lacks none."""
    r = radius / d_b
    best = r * r
    missing = False
    bi = 0
    bj = 0
    n = 0
    j_lo, j_hi = _bed.lattice_rows(kind, pw, r)
    for j in range(j_lo, j_hi + 1):
        i_lo, i_hi = _bed.row_span(kind, j, pu, pw, r)
        for i in range(i_lo, i_hi + 1):
            k = _bed.grid_lookup(grid, sites, i, j)
            if k >= 0:
                n = _take_if_near(centres, k, x, z, radius, out, n)
            else:
                su, sw = _bed._lattice_uw(kind, i, j)
                d2 = (su - pu) * (su - pu) + (sw - pw) * (sw - pw)
                if d2 <= best:
                    best = d2
                    missing = True
                    bi = i
                    bj = j
    return n, missing, bi, bj


@kernel
def _take_if_near(centres, k, x, z, radius, out, n):
    """Append sphere ``k`` to ``out[:n]`` if its centre lies within horizontal ``radius`` of (x, z); the new n."""
    dx = centres[k, 0] - x
    dz = centres[k, 2] - z
    if dx * dx + dz * dz <= radius * radius and n < out.shape[0]:
        out[n] = k
        n += 1
    return n


@kernel
def _extend_to_hold(x, z, radius, rng, kind, d_b, sigma, ox, oz, theta, cos_theta, sin_theta, y0, base, sites,
                    centres, n_sites, grid, fi, fj, cand, sph, n_sph, sector, sects, max_ext, n_ext):
    """Extend the current sector (paper: by the base's spheres, toward the missing site nearest to (x, z), the
    direction the particle is going) until it holds every lattice site within horizontal ``radius`` [m] of (x, z)
    [m]; its spheres there into ``cand``. Returns (n_cand, n_sites, fi, fj, n_sph, n_ext, reason), with reason
    FAIL_NONE, or FAIL_EXTENSION_CAP / FAIL_BUFFER if the sector could not be extended (then the run fails)."""
    pu, pw = _bed._to_turned_frame(d_b, ox, oz, cos_theta, sin_theta, x, z)
    while True:
        n_cand, missing, mi, mj = _near_sites(kind, d_b, pu, pw, grid, sites, centres, x, z, radius, cand)
        if not missing:
            return n_cand, n_sites, fi, fj, n_sph, n_ext, FAIL_NONE
        if n_ext >= max_ext:
            return n_cand, n_sites, fi, fj, n_sph, n_ext, FAIL_EXTENSION_CAP
        if n_sph + base.shape[0] > sph.shape[0]:
            return n_cand, n_sites, fi, fj, n_sph, n_ext, FAIL_BUFFER
        fx_c, fz_c = _bed._site_xz_turned(kind, d_b, ox, oz, cos_theta, sin_theta, fi, fj)
        mx, mz = _bed._site_xz_turned(kind, d_b, ox, oz, cos_theta, sin_theta, mi, mj)
        n_old = n_sites
        n_sites, fi, fj = _bed.extend_into(rng, kind, d_b, sigma, ox, oz, theta, y0, base, sites, centres, n_sites,
                                           grid, fi, fj, mx - fx_c, mz - fz_c)
        n_sph = _record_spheres(sph, n_sph, sector, sites, centres, n_old, n_sites)
        n_ext += 1
        sects[sector, SECT_N_SPHERES] = n_sites
        sects[sector, SECT_EXTENSIONS] = n_ext
        sects[sector, SECT_FI] = fi
        sects[sector, SECT_FJ] = fj


@kernel
def _fixed_candidates(centres, n_bed, x, z, radius, out):
    """Spheres centres[:n_bed] of a fixed bed within horizontal ``radius`` of (x, z), by a scan (a fixed bed is
    small)."""
    n = 0
    for k in range(n_bed):
        n = _take_if_near(centres, k, x, z, radius, out, n)
    return n


@kernel
def _runs_into(state, deriv, centres, q, v_rest):
    """Whether the motion of ``state`` with time derivative ``deriv`` runs into sphere ``q`` it touches: it
    approaches, or separates so slowly that the second derivative of the distance turns it round at once."""
    dx = state[0] - centres[q, 0]
    dy = state[1] - centres[q, 1]
    dz = state[2] - centres[q, 2]
    r = math.sqrt(dx * dx + dy * dy + dz * dz)
    vn = (state[3] * dx + state[4] * dy + state[5] * dz) / r
    v2 = state[3] * state[3] + state[4] * state[4] + state[5] * state[5]
    gap_acc = (deriv[3] * dx + deriv[4] * dy + deriv[5] * dz) / r + (v2 - vn * vn) / r
    return vn < v_rest and gap_acc < 0.0


@kernel
def _try_groove(y, model, ctx, centres, k, k2, touch, n_t, v_rest, tmp, work, force):
    """Sliding along the groove of spheres ``k`` and ``k2``: (True, -1) if both normal forces push back and the
    motion runs into no other touching sphere (``touch[:n_t]``), with ``y`` projected onto the groove and
    ``ctx`` holding both spheres; otherwise nothing changes but ``ctx``, and the result is (False, q) with q the
    touching sphere it runs into, or -1.

    A normal force below ``GROOVE_LET_GO`` of the submerged weight counts as none: such a groove lets go at once,
    and taking it would alternate with the lift-off event without time passing. With ``force`` the groove is taken
    whatever its forces and neighbours (the way out of contact modes that cycle without time passing)."""
    _set_contact_sphere(ctx, True, centres, k)
    _set_contact_sphere(ctx, False, centres, k2)
    for i in range(y.shape[0]):
        tmp[i] = y[i]
    project_onto_contact(MODE_GROOVE, tmp, model, ctx)
    if not force:
        n1, n2, gfx, gfy, gfz, gtx, gty, gtz = groove_forces(tmp, model, ctx)
        m, m_f, big_m, inertia = mass_properties(model)
        floor = GROOVE_LET_GO * abs(m - m_f) * math.sqrt(model[M_GX] ** 2 + model[M_GY] ** 2 + model[M_GZ] ** 2)
        if not (n1 > floor and n2 > floor):
            return False, -1
        rhs(MODE_GROOVE, tmp, model, ctx, work)
        for p in range(n_t):
            q = touch[p]
            if q != k and q != k2 and _runs_into(tmp, work, centres, q, v_rest):
                return False, q
    for i in range(y.shape[0]):
        y[i] = tmp[i]
    return True, -1


@kernel
def _single_contact(y, model, ctx, centres, k, touch, n_t, mu, v_rest, a, slip, tmp, work):
    """Enduring contact on sphere ``k`` alone: MODE_ROLL if the contact point does not slip and friction suffices,
    else MODE_SLIDE (``slip`` set to its direction). A motion that would run into another touching sphere
    (``touch[:n_t]``) is refused: rolling falls back to sliding, and if sliding runs in too the result is
    (-1, the sphere it runs into) and ``y`` is unchanged. On success, (mode, -1), ``y`` projected onto the
    contact, ``ctx`` holding sphere ``k``."""
    _set_contact_sphere(ctx, True, centres, k)
    for i in range(y.shape[0]):
        tmp[i] = y[i]
    project_onto_contact(MODE_SLIDE, tmp, model, ctx)
    normal, frx, fry, frz, nx, ny, nz, f_roll = contact_forces(MODE_ROLL, tmp, model, ctx)
    ucx, ucy, ucz = contact_slip(tmp, nx, ny, nz, a)
    uc = math.sqrt(ucx * ucx + ucy * ucy + ucz * ucz)
    mode = MODE_SLIDE
    if uc <= v_rest and f_roll <= mu * normal:
        mode = MODE_ROLL
        project_onto_contact(MODE_ROLL, tmp, model, ctx)
    p = 0
    while p < n_t:
        q = touch[p]
        p += 1
        if q == k:
            continue
        rhs(mode, tmp, model, ctx, work)
        if not _runs_into(tmp, work, centres, q, v_rest):
            continue
        if mode == MODE_SLIDE:
            return -1, q
        # rolling would run into sphere q: sliding on k may not; check every sphere again
        mode = MODE_SLIDE
        for i in range(y.shape[0]):
            tmp[i] = y[i]
        project_onto_contact(MODE_SLIDE, tmp, model, ctx)
        p = 0
    for i in range(y.shape[0]):
        y[i] = tmp[i]
    if mode == MODE_SLIDE:
        if uc > 0.0:
            slip[0] = ucx / uc
            slip[1] = ucy / uc
            slip[2] = ucz / uc
        else:
            slip[0] = -frx / max(f_roll, 1e-300)
            slip[1] = -fry / max(f_roll, 1e-300)
            slip[2] = -frz / max(f_roll, 1e-300)
    return mode, -1


@kernel(allocates=True)
def _held(y, model, normals, k, mu):
    """Whether a particle at rest at ``y`` touching ``k`` spheres is held against the external force.

    Quasi-static: the normal forces N_i >= 0 that best balance the external force at rest F (least squares over
    the active sets of at most three contacts) must leave a residual that friction can carry, |r| <= mu sum N_i.
    A single contact holds only an exactly balanced particle (no rolling resistance).
    """
    rest = y.copy()
    for i in range(3, 9):
        rest[i] = 0.0
    fx, fy, fz, tx, ty, tz = external_force_torque(rest, model)
    fmag = math.sqrt(fx * fx + fy * fy + fz * fz)
    if fmag == 0.0:
        return True
    best_res = 1e300
    best_sum = 0.0
    kk = min(k, 3)
    # enumerate non-empty subsets of the first kk contacts
    for mask in range(1, 1 << kk):
        idx = np.empty(3, dtype=np.int64)
        m = 0
        for i in range(kk):
            if mask & (1 << i):
                idx[m] = i
                m += 1
        # normal equations G N = -n.F
        g = np.zeros((3, 3))
        b = np.zeros(3)
        for p in range(m):
            for q in range(m):
                g[p, q] = (normals[idx[p], 0] * normals[idx[q], 0] + normals[idx[p], 1] * normals[idx[q], 1]
                           + normals[idx[p], 2] * normals[idx[q], 2])
            b[p] = -(normals[idx[p], 0] * fx + normals[idx[p], 1] * fy + normals[idx[p], 2] * fz)
        for p in range(m, 3):
            g[p, p] = 1.0
        if abs(np.linalg.det(g)) < 1e-12:
            continue
        sol = np.linalg.solve(g, b)
        ok = True
        for p in range(m):
            if sol[p] < 0.0:
                ok = False
        if not ok:
            continue
        rx, ry, rz = fx, fy, fz
        total = 0.0
        for p in range(m):
            rx += sol[p] * normals[idx[p], 0]
            ry += sol[p] * normals[idx[p], 1]
            rz += sol[p] * normals[idx[p], 2]
            total += sol[p]
        res = math.sqrt(rx * rx + ry * ry + rz * rz)
        if res < best_res:
            best_res = res
            best_sum = total
    if k == 1:
        return best_res <= 1e-9 * fmag
    return best_res <= mu * best_sum + 1e-9 * fmag


@kernel(allocates=True)
def run_trajectory(state0, model, cfg, atol, rng, fixed, coll, jumps, sects, sph, path, info, final):
    """Run one trajectory from ``state0`` until it ends; fill the record arrays and ``info``; return the status.

    ``fixed`` (n, 3): with n > 0, the bed is these sphere centres at every entry, never extended and never drawn
    (a scene of known geometry); with n = 0 the random sectors of :mod:`salt_core.bed`.
    """
    is_fixed = fixed.shape[0] > 0
    kind = int(cfg[P_KIND])
    d_b = cfg[P_DB]
    sigma = cfg[P_SIGMA]
    y0h = cfg[P_Y0H]
    rings = int(cfg[P_RINGS])
    y_low = cfg[P_Y_LOW]
    y_high = cfg[P_Y_HIGH]
    e_dry = cfg[P_E]
    mu = cfg[P_MU]
    beta0 = cfg[P_BETA0]
    wet = cfg[P_WET] != 0.0
    rtol = cfg[P_RTOL]
    t_max = cfg[P_T_MAX]
    max_jumps = int(cfg[P_MAX_JUMPS])
    max_coll = int(cfg[P_MAX_COLL])
    max_ext = int(cfg[P_MAX_EXT])
    v_rest = cfg[P_V_REST]
    collapse_dt = cfg[P_COLLAPSE_DT]
    stalled = 0
    x_event = y_event = z_event = math.inf   # the centre [m] at the last event
    record_path = cfg[P_RECORD_PATH] != 0.0
    d_s = model[0]
    a = 0.5 * d_s
    rc = 0.5 * (d_s + d_b)
    m, m_f, big_m, inertia = mass_properties(model)
    h_max = cfg[P_H_MAX]
    max_steps = int(cfg[P_MAX_STEPS])
    n_kinks = 0
    if _flow_has_kinks(model):
        n_kinks = 3 if model[M_SHEAR_LIFT_ON] != 0.0 else 1
    # breaks of the force law away from fixed levels: the drag jump at Re = NEWTON_RE, the spin torque's kink
    break_on = np.zeros(2, dtype=np.bool_)
    break_on[0] = model[M_DRAG_ON] != 0.0 and int(model[M_DRAG_LAW]) == DRAG_SCHILLER_NAUMANN
    drag_rule = DRAG_BY_SIDE if break_on[0] else DRAG_OWN
    break_on[1] = model[M_SPIN_TORQUE_ON] != 0.0
    # the model the stepper integrates with: the branches of the force law's jumps (_set_branches)
    flight = model.copy()

    for i in range(info.shape[0]):
        info[i] = 0
    # the state: the nine of state0, then the Basset history (reset) when that force is on
    n_state = 9 + history_size(model)
    y = np.zeros(n_state)
    for i in range(9):
        y[i] = state0[i]
    y_new = np.empty(n_state)
    tmp = np.empty(n_state)
    work = np.empty(n_state)
    f0 = np.empty(n_state)
    K = np.empty((7, n_state))
    Q = np.empty((n_state, 4))
    ev9 = np.empty(9)   # dense states for event functions, which read only the first nine
    ev6 = np.empty(6)   # ... and for those that read only position and velocity (flight events, gap searches)
    kink_at = np.empty(3)
    for q in range(3):
        kink_at[q] = _kink_level(q, model)
    y_r = model[M_Y_R]
    # the break functions at the step's start (when the last step ended there, unchanged) and at its end
    break_prev = np.full(2, np.nan)
    break_end = np.full(2, np.nan)
    ctx = np.zeros(N_CTX)
    ctx[C_RC] = rc
    ctx[C_MU] = mu
    ctx[C_UREG] = v_rest
    slip = np.zeros(3)
    travel = TRAVEL_FRACTION * rc   # the most a zone step may travel at its start speed [m]
    # a candidate search reaches R_c + half the chord + the path's deviation from the chord from the chord's midpoint,
    # the last two each at most the step's path bound (a step whose bound exceeds STEP_REACH times its travel is
    # taken again): the candidate buffer and the hash grid hold every site within that reach, whatever d_s / d_b
    reach_sites = (rc + 1.5 * STEP_REACH * travel) / d_b + 1.0
    cand = np.empty(max(MAX_CANDIDATES, int(math.pi * (reach_sites + 1.0) ** 2 / 0.8660254) + 16), dtype=np.int64)
    normals = np.empty((8, 3))
    touch = np.empty(8, dtype=np.int64)
    v_in = np.empty(3)
    w_in = np.empty(3)
    v_out = np.empty(3)
    w_out = np.empty(3)
    side = _bed.grid_side(reach_sites)
    grid = -np.ones((side, side), dtype=np.int64)
    # the current sector, in buffers allocated once: its base hexagon (square) and room for every extension
    base = _bed.base_sites(kind, rings)
    capacity = max(base.shape[0] * (max_ext + 1), fixed.shape[0])
    sites = np.zeros((capacity, 2), dtype=np.int64)
    centres = np.zeros((capacity, 3))
    n_sites = 0
    ox = oz = theta = y0 = 0.0
    cos_theta = 1.0
    sin_theta = 0.0
    fi = fj = 0
    sector = -1
    n_ext_entry = 0
    entry_coll = 0

    t = cfg[P_T0]
    mode = MODE_FREE
    contact_k = -1
    contact_k2 = -1
    status = RUNNING
    reason = FAIL_NONE
    n_coll = 0
    n_jumps = 0
    n_sect = 0
    n_sph = 0
    n_path = 0
    n_steps = 0
    n_rej = 0
    n_rhs = 0
    # jump bookkeeping: the last collision of the previous entry is the take-off of the next jump
    have_takeoff = False
    left_zone = False
    to_t = to_x = to_z = to_vx = to_vy = to_vz = 0.0
    to_entry_coll = 0
    max_y = y[1]
    last_coll_t = -1e300
    t_last_bed = -1e300

    in_zone = y[1] < y_high
    build_now = in_zone
    _restart(mode, y, model, flight, ctx, f0, drag_rule)
    n_rhs += 1
    h = 1e-3 * math.sqrt(d_s / 9.81)
    if h > h_max:
        h = h_max

    while status == RUNNING:
        if not _finite_state(y):
            status = FAILED
            reason = FAIL_NONFINITE
            break
        # ---- a new sector at the anticipated collision point ----------------------------------------------
        if build_now:
            build_now = False
            # constant-acceleration extrapolation of the path to the contact level of a sphere at y = 0
            tau = 0.0
            if y[1] > rc:
                tau = _time_to_level(y[1] - rc, y[4], f0[4])
                if tau == math.inf:
                    tau = 0.0
            x_c = y[0] + y[3] * tau + 0.5 * f0[3] * tau * tau
            z_c = y[2] + y[5] * tau + 0.5 * f0[5] * tau * tau
            if is_fixed:
                ox = oz = theta = y0 = shx = shz = 0.0
                n_sites = fixed.shape[0]
                for k in range(n_sites):
                    for i in range(3):
                        centres[k, i] = fixed[k, i]
            else:
                ox, oz, theta, y0, shx, shz, n_sites = _bed.draw_into(rng, kind, d_b, x_c, z_c, y0h, sigma, base,
                                                                      sites, centres, grid)
            cos_theta = math.cos(theta)
            sin_theta = math.sin(theta)
            fi = 0
            fj = 0
            if n_sect >= sects.shape[0] or n_sph + n_sites > sph.shape[0]:
                status = FAILED
                reason = FAIL_BUFFER
                break
            sector = n_sect
            row = sects[sector]
            row[SECT_T] = t
            row[SECT_CX] = x_c
            row[SECT_CZ] = z_c
            row[SECT_SHIFT_X] = shx
            row[SECT_SHIFT_Z] = shz
            row[SECT_OX] = ox
            row[SECT_OZ] = oz
            row[SECT_THETA] = theta
            row[SECT_Y0] = y0
            row[SECT_FIRST_SPHERE] = n_sph
            row[SECT_N_SPHERES] = n_sites
            row[SECT_EXTENSIONS] = 0
            row[SECT_COLLISIONS] = 0
            row[SECT_OUTCOME] = ENTRY_OPEN
            row[SECT_FI] = 0
            row[SECT_FJ] = 0
            for i in range(9):
                row[SECT_STATE0 + i] = y[i]
                row[SECT_EXIT + i] = np.nan
            row[SECT_T_EXIT] = np.nan
            n_sph = _record_spheres(sph, n_sph, sector, sites, centres, 0, n_sites)
            n_sect += 1
            n_ext_entry = 0
            entry_coll = 0

        # ---- limits ----------------------------------------------------------------------------------------
        if t >= t_max:
            status = SUSPENDED if t_last_bed < 0.5 * (t_max + cfg[P_T0]) else TIME_LIMIT
            break
        if h > t_max - t:
            h = t_max - t
        n_cand = 0
        if in_zone:
            if t == cfg[P_T0] and sector == 0 and not is_fixed:
                # the release: the sector holds every sphere the particle could overlap, then the release point is
                # lifted onto one it lies inside (as drawn and extended around it)
                n_cand, n_sites, fi, fj, n_sph, n_ext_entry, reason = _extend_to_hold(
                    y[0], y[2], rc, rng, kind, d_b, sigma, ox, oz, theta, cos_theta, sin_theta, y0, base, sites,
                    centres, n_sites, grid, fi, fj, cand, sph, n_sph, sector, sects, max_ext, n_ext_entry)
                if reason != FAIL_NONE:
                    status = FAILED
                    break
                if _lift_clear(y, centres, n_sites, rc):
                    sects[0, SECT_STATE0 + 1] = y[1]
                    _restart(mode, y, model, flight, ctx, f0, drag_rule)
                    n_rhs += 1
            speed = math.sqrt(y[3] * y[3] + y[4] * y[4] + y[5] * y[5])
            if speed * h > travel:
                h = travel / speed

        # a step that would cross a kink of the forces ends just past it (by KINK_AIM of the step, on the parabola
        # of the present vertical motion): across a kink the error estimate is unreliable, and steps that straddle
        # it are rejected again and again on their way to it
        for q in range(n_kinks):
            g0 = y[1] - kink_at[q]
            if g0 > -TOUCH_TOL * rc:
                # above its kink the log term is analytic only within g0 + y_r of the centre (its logarithm is
                # singular y_r below the kink): a step that moves farther than a fraction of that has an error
                # estimate that does not hold, and right after the kink y_r is all the room there is
                room = SINGULAR_ROOM * (g0 + y_r)
                if h * (abs(y[4]) + 0.5 * abs(f0[4]) * h) > room:
                    h = min(h, _time_to_level(-room, abs(y[4]), abs(f0[4])))
            # (in free flight the centre's own level, q = 0, is a switch of the branch instead, see _set_branches)
            if (q > 0 or mode != MODE_FREE) and TOUCH_TOL * rc < abs(g0) < h * (abs(y[4]) + 0.5 * abs(f0[4]) * h):
                tau = _time_to_level(g0, y[4], f0[4])
                if tau * (1.0 + KINK_AIM) < h:
                    h = tau * (1.0 + KINK_AIM)

        # ---- one step ----------------------------------------------------------------------------------------
        ctx_mode = mode
        err = dp5_step(ctx_mode, y, f0, h, flight, ctx, atol, rtol, K, y_new, work)
        n_rhs += 6
        if not (err <= 1.0):  # also catches NaN
            n_rej += 1
            h = next_step_size(h, err) if err == err else 0.2 * h
            if h < 1e-14 * max(1.0, abs(t)):
                status = FAILED
                reason = FAIL_STEP_UNDERFLOW
            continue
        n_steps += 1
        if n_steps > max_steps:
            status = FAILED
            reason = FAIL_STEP_BUDGET
            break

        # ---- events in the step --------------------------------------------------------------------------
        s_ev = 2.0
        ev = EV_NONE
        ev_k = -1
        # the zone exit and the apex need no end of the step: they are taken where they lie, if the step gets there
        s_exit = 2.0
        s_apex = 2.0
        # the dense-output polynomial: at its first use (many steps need none: no event, no sphere near)
        q_ready = False
        if mode == MODE_FREE:
            if not in_zone:
                if y_new[1] < y_high:
                    q_ready = _dense_ready(q_ready, h, K, Q)
                    s = _locate_scalar(EV_ENTRY, mode, y, Q, 0.0, 1.0, y[1] - y_high, model, ctx, cfg,
                                       slip, ev6)
                    s_ev, ev = s, EV_ENTRY
            else:
                if y_new[1] > y_high and y[1] <= y_high:
                    q_ready = _dense_ready(q_ready, h, K, Q)
                    s_exit = _locate_scalar(EV_EXIT, mode, y, Q, 0.0, 1.0, y[1] - y_high, model, ctx, cfg,
                                            slip, ev6)
                if y_new[1] < y_low:
                    q_ready = _dense_ready(q_ready, h, K, Q)
                    s = _locate_scalar(EV_BOTTOM, mode, y, Q, 0.0, 1.0, y[1] - y_low, model, ctx, cfg,
                                       slip, ev6)
                    if s < s_ev:
                        s_ev, ev = s, EV_BOTTOM
            if y[4] > 0.0 and y_new[4] <= 0.0:
                q_ready = _dense_ready(q_ready, h, K, Q)
                s_apex = _locate_scalar(EV_APEX, mode, y, Q, 0.0, 1.0, y[4], model, ctx, cfg, slip, ev6)
        else:
            g0 = _scalar_event(EV_LIFT, mode, y, model, ctx, cfg, slip)
            g1 = _scalar_event(EV_LIFT, mode, y_new, model, ctx, cfg, slip)
            # (not while the modes cycle: the contact then holds for this step, see MAX_STALLED)
            if g0 > 0.0 and g1 <= 0.0 and stalled < MAX_STALLED:
                q_ready = _dense_ready(q_ready, h, K, Q)
                s = _locate_scalar(EV_LIFT, mode, y, Q, 0.0, 1.0, g0, model, ctx, cfg, slip, ev9)
                s_ev, ev = s, EV_LIFT
            if mode != MODE_GROOVE:
                sub = EV_SLIP if mode == MODE_ROLL else EV_GRIP
                g0 = _scalar_event(sub, mode, y, model, ctx, cfg, slip)
                g1 = _scalar_event(sub, mode, y_new, model, ctx, cfg, slip)
                if g0 > 0.0 and g1 <= 0.0:
                    q_ready = _dense_ready(q_ready, h, K, Q)
                    s = _locate_scalar(sub, mode, y, Q, 0.0, 1.0, g0, model, ctx, cfg, slip, ev9)
                    if s < s_ev:
                        s_ev, ev = s, sub
        if n_kinks > 0:
            for q in range(n_kinks):
                g0 = y[1] - kink_at[q]
                g1 = y_new[1] - kink_at[q]
                if q == 0 and mode == MODE_FREE:
                    # the step integrated the branch of its side of the roughness level (_restart): an end on the
                    # other side is the crossing, also when the step starts on the level
                    crossed = _on_flow_branch_above(y_new, model) != (flight[M_FLOW_SIDE] > 0.0)
                    g0 = _scalar_event(EV_KINK, mode, y, model, ctx, cfg, slip)   # the event function's own value
                else:
                    # a step that starts on the level (just after this event; a contact projection may have
                    # nudged the centre back across it) has its kink at its start: nothing to end
                    crossed = abs(g0) > TOUCH_TOL * rc and (g0 > 0.0) != (g1 > 0.0)
                if crossed:
                    q_ready = _dense_ready(q_ready, h, K, Q)
                    s = _locate_scalar(EV_KINK + q, mode, y, Q, 0.0, 1.0, g0, model, ctx, cfg, slip, ev6)
                    if s < s_ev:
                        s_ev, ev = s, EV_KINK + q
        for b in range(2):
            # the drag law's jump and the spin torque's kink are breaks of the forces like the kinks of the flow:
            # steps end there, in free flight (in enduring contact the motion can follow a break, and its steps
            # would end at every one of them)
            if break_on[b] and mode == MODE_FREE and not (b == 0 and drag_rule == DRAG_HELD):
                g0 = break_prev[b]
                if g0 != g0:
                    g0 = _scalar_event(EV_DRAG_BREAK + b, mode, y, model, ctx, cfg, slip)
                break_end[b] = _scalar_event(EV_DRAG_BREAK + b, mode, y_new, model, ctx, cfg, slip)
                break_prev[b] = np.nan
                if b == 0:
                    # the step integrated the branch of its side of the drag's jump (_restart): an end on the other
                    # side is the crossing, also when the step starts on the jump (just after the crossing before it)
                    side = 1.0 if flight[M_DRAG_LAW] == DRAG_SN_ABOVE else -1.0
                    crossed = side * break_end[b] < 0.0 and side * g0 >= 0.0
                    if (side * g0 > 0.0 and side * break_end[b] > 0.0
                            and max(side * g0, side * break_end[b]) < EXCURSION_BAND * NEWTON_RE):
                        # both ends on the branch's side, near the jump: a brief excursion across it between them
                        # (Re 998.6 -> 1000.7 -> 999.8 in one step of a 2 mm grain) is a crossing too
                        q_ready = _dense_ready(q_ready, h, K, Q)
                        s = _excursion_across(EV_DRAG_BREAK, mode, y, Q, side, model, ctx, cfg, slip, ev9)
                        if s < s_ev:
                            s_ev, ev = s, EV_DRAG_BREAK
                else:
                    crossed = abs(g0) > TOUCH_TOL * SPIN_RE_CROSSING and (g0 > 0.0) != (break_end[b] > 0.0)
                if crossed:
                    q_ready = _dense_ready(q_ready, h, K, Q)
                    s = _locate_scalar(EV_DRAG_BREAK + b, mode, y, Q, 0.0, 1.0, g0, model, ctx, cfg, slip, ev9)
                    if s < s_ev:
                        s_ev, ev = s, EV_DRAG_BREAK + b
        if in_zone:
            q_ready = _dense_ready(q_ready, h, K, Q)
            path_bound = _path_speed_bound(Q) * (1.0 + 1e-9) + 1e-12 * rc
            if path_bound > STEP_REACH * travel:
                # much faster at its end than at its start (a grain falling from its apex): the same step, shorter
                h *= 0.9 * STEP_REACH * travel / path_bound
                n_steps -= 1
                n_rej += 1
                continue
            # candidates: the spheres within rc of the path, whose horizontal projection lies within half the chord
            # plus the path's deviation from it of the chord's midpoint; the sector extended until it holds them all
            deviation = _chord_deviation(Q)
            bx = Q[0, 0] + Q[0, 1] + Q[0, 2] + Q[0, 3]
            bz = Q[2, 0] + Q[2, 1] + Q[2, 2] + Q[2, 3]
            mx = y[0] + 0.5 * bx
            mz = y[2] + 0.5 * bz
            radius = (rc + 0.5 * math.sqrt(bx * bx + bz * bz) + deviation) * (1.0 + 1e-9)
            if is_fixed:
                n_cand = _fixed_candidates(centres, n_sites, mx, mz, radius, cand)
            else:
                n_cand, n_sites, fi, fj, n_sph, n_ext_entry, reason = _extend_to_hold(
                    mx, mz, radius, rng, kind, d_b, sigma, ox, oz, theta, cos_theta, sin_theta, y0, base, sites,
                    centres, n_sites, grid, fi, fj, cand, sph, n_sph, sector, sects, max_ext, n_ext_entry)
                if reason != FAIL_NONE:
                    status = FAILED
                    break
            for c in range(n_cand):
                k = cand[c]
                if mode != MODE_FREE and (k == contact_k or (mode == MODE_GROOVE and k == contact_k2)):
                    continue
                if _path_misses(y, Q, centres[k, 0], centres[k, 1], centres[k, 2], rc, deviation):
                    continue
                s = _first_gap_root(y, Q, centres[k, 0], centres[k, 1], centres[k, 2], rc, path_bound, ev6)
                if s < s_ev:
                    s_ev, ev, ev_k = s, EV_CONTACT, k

        switched = ev == EV_DRAG_BREAK or (ev == EV_KINK and mode == MODE_FREE)   # a jump: the branch switches
        if ev >= EV_KINK and not switched and s_ev < KINK_REDO and s_ev * h > 1e-12 * max(1.0, abs(t)):
            # the step's stages straddle a kink the parabola did not foresee, so neither its end nor its dense
            # output keeps the method's order there: take it again, ending at the kink, every stage on one side
            h *= s_ev * (1.0 + KINK_AIM)
            n_steps -= 1
            n_rej += 1
            continue
        if s_exit <= min(s_ev, 1.0):
            # the step gets out of the zone: the entry ends there (the rest of the step is above every sphere)
            dense_eval(y, Q, s_exit, ev9)
            in_zone = False
            if not is_fixed:
                _bed.grid_clear(grid, sites, n_sites)
            sects[sector, SECT_OUTCOME] = ENTRY_LEFT
            sects[sector, SECT_COLLISIONS] = entry_coll
            sects[sector, SECT_T_EXIT] = t + s_exit * h
            for i in range(9):
                sects[sector, SECT_EXIT + i] = ev9[i]
            if entry_coll > 0:
                left_zone = True
        if s_apex <= min(s_ev, 1.0):
            dense_eval(y, Q, s_apex, ev9)
            if ev9[1] > max_y:
                max_y = ev9[1]
            if record_path and n_path < path.shape[0]:
                path[n_path, 0] = t + s_apex * h
                path[n_path, 1] = ev9[0]
                path[n_path, 2] = ev9[1]
                path[n_path, 3] = ev9[2]
                n_path += 1
        if ev == EV_NONE:
            if not _no_progress(y_new, x_event, y_event, z_event, d_s):
                stalled = 0
            t += h
            for i in range(y.shape[0]):
                y[i] = y_new[i]
            if mode != MODE_FREE:
                project_onto_contact(mode, y, model, ctx)
                if mode == MODE_GROOVE:
                    # a groove taken against a pulling normal force (see MAX_STALLED) lets go once time passed
                    n1, n2, gfx, gfy, gfz, gtx, gty, gtz = groove_forces(y, model, ctx)
                    if n1 <= 0.0 or n2 <= 0.0:
                        mode = MODE_FREE
                        contact_k = -1
                        contact_k2 = -1
                elif mode == MODE_SLIDE:
                    # follow the slip direction (the grip event watches its reversal), or grip once it faded
                    normal, frx, fry, frz, nx, ny, nz, f_roll = contact_forces(MODE_ROLL, y, model, ctx)
                    ucx, ucy, ucz = contact_slip(y, nx, ny, nz, a)
                    uc = math.sqrt(ucx * ucx + ucy * ucy + ucz * ucz)
                    if uc <= v_rest and f_roll <= mu * normal:
                        mode = MODE_ROLL
                        project_onto_contact(MODE_ROLL, y, model, ctx)
                    elif uc > 0.0:
                        slip[0] = ucx / uc
                        slip[1] = ucy / uc
                        slip[2] = ucz / uc
                _restart(mode, y, model, flight, ctx, f0, drag_rule)
                n_rhs += 1
            else:
                for i in range(y.shape[0]):
                    f0[i] = K[6, i]
                if drag_rule == DRAG_HELD:
                    break_end[0] = _scalar_event(EV_DRAG_BREAK, mode, y, model, ctx, cfg, slip)
                    if not _in_hold_band(break_end[0]):
                        drag_rule = DRAG_BY_SIDE   # Re has left the jump: its side decides again (just below)
                for b in range(2):
                    break_prev[b] = break_end[b]
                if ((drag_rule == DRAG_BY_SIDE and (flight[M_DRAG_LAW] == DRAG_SN_ABOVE) != (break_end[0] > 0.0))
                        or (n_kinks > 0 and (flight[M_FLOW_SIDE] > 0.0) != _on_flow_branch_above(y, model))):
                    # a step that started a round-off across a jump from its branch's side ends on the other:
                    # the law follows from here
                    _restart(mode, y, model, flight, ctx, f0, drag_rule)
                    n_rhs += 1
            if y[1] > max_y:
                max_y = y[1]
            h = next_step_size(h, err)
            if h > h_max:
                h = h_max
        else:
            q_ready = _dense_ready(q_ready, h, K, Q)
            dense_eval(y, Q, s_ev, tmp)
            t += s_ev * h
            # events that follow each other while nothing happens: the contact modes are cycling (measured from
            # the last event, not from the step's start: the steps between such events are as short as they)
            stalled = stalled + 1 if _no_progress(tmp, x_event, y_event, z_event, d_s) else 0
            if ev == EV_DRAG_BREAK and stalled >= MAX_STALLED:
                drag_rule = DRAG_HELD
            for b in range(2):
                break_prev[b] = np.nan   # the state changes here (and a contact mode may follow)
            x_event = tmp[0]
            y_event = tmp[1]
            z_event = tmp[2]
            for i in range(y.shape[0]):
                y[i] = tmp[i]
            h = max(next_step_size(h, err), 1e-6 * h)
            if h > h_max:
                h = h_max
            if y[1] > max_y:
                max_y = y[1]
            if ev == EV_ENTRY:
                in_zone = True
                build_now = True
            elif ev == EV_BOTTOM:
                status = PASSED_THROUGH
                sects[sector, SECT_OUTCOME] = ENTRY_PASSED
                sects[sector, SECT_COLLISIONS] = entry_coll
            elif ev == EV_LIFT:
                # a groove contact that lets go leaves the other touching: the next step finds it at once
                mode = MODE_FREE
                contact_k = -1
                contact_k2 = -1
                # leaving an enduring contact is the take-off of the next jump, as a collision would be
                to_t, to_x, to_z, to_vx, to_vy, to_vz = t, y[0], y[2], y[3], y[4], y[5]
                max_y = y[1]
            elif ev == EV_SLIP:
                mode = MODE_SLIDE
                normal, frx, fry, frz, nx, ny, nz, f_roll = contact_forces(MODE_ROLL, y, model, ctx)
                # the contact point starts to slip against the friction rolling would have needed
                slip[0] = -frx / max(f_roll, 1e-300)
                slip[1] = -fry / max(f_roll, 1e-300)
                slip[2] = -frz / max(f_roll, 1e-300)
            elif ev == EV_GRIP:
                mode = MODE_ROLL
                project_onto_contact(mode, y, model, ctx)
            elif ev >= EV_KINK:
                if mode != MODE_FREE:
                    project_onto_contact(mode, y, model, ctx)
            elif ev == EV_CONTACT:
                # ---- every sphere touching at this instant, resolved together -------------------------------
                n_t = 0
                for c in range(n_cand):
                    k = cand[c]
                    g, r = _gap_and_rate(y, centres[k, 0], centres[k, 1], centres[k, 2], rc)
                    if g <= TOUCH_TOL * rc and n_t < 8:
                        if k == ev_k or r <= 0.0 or (mode != MODE_FREE and (k == contact_k or k == contact_k2)):
                            touch[n_t] = k
                            _store_normal(normals, n_t, y, centres, k)
                            n_t += 1
                for i in range(3):
                    v_in[i] = y[3 + i]
                    w_in[i] = y[6 + i]
                e = e_dry
                if wet:
                    un = 0.0
                    for p in range(n_t):
                        un = max(un, -(v_in[0] * normals[p, 0] + v_in[1] * normals[p, 1] + v_in[2] * normals[p, 2]))
                    mu_f = cfg[P_MU_F]
                    e = wet_restitution(e_dry, impact_stokes(model[1], un, d_s, mu_f))
                # a non-converged multi-contact sweep returns the frictionless plastic impulse: dissipative,
                # order-independent and non-penetrating, so the run goes on
                iters, flag = resolve_contacts(v_in, w_in, normals, n_t, a, e, mu, beta0, 1e-12, 2000, v_out, w_out)
                for i in range(3):
                    y[3 + i] = v_out[i]
                    y[6 + i] = w_out[i]
                for i in range(9, n_state):
                    y[i] = 0.0   # the Basset history restarts at a collision (salt_core.dynamics)
                # records
                if n_coll + n_t > coll.shape[0]:
                    status = FAILED
                    reason = FAIL_BUFFER
                    break
                for p in range(n_t):
                    row = coll[n_coll]
                    row[COLL_T] = t
                    row[COLL_SECTOR] = sector
                    row[COLL_SPHERE] = touch[p]
                    row[COLL_NX] = normals[p, 0]
                    row[COLL_NY] = normals[p, 1]
                    row[COLL_NZ] = normals[p, 2]
                    row[COLL_X] = y[0]
                    row[COLL_Y] = y[1]
                    row[COLL_Z] = y[2]
                    for i in range(3):
                        row[COLL_VX + i] = v_in[i]
                        row[COLL_WX + i] = w_in[i]
                        row[COLL_VX1 + i] = v_out[i]
                        row[COLL_WX1 + i] = w_out[i]
                    row[COLL_NSIM] = n_t
                    row[COLL_E] = e
                    row[COLL_MODE] = mode
                    n_coll += 1
                # a jump ends at the first collision after the particle left the zone
                if entry_coll == 0 and left_zone and have_takeoff:
                    if n_jumps < jumps.shape[0]:
                        jr = jumps[n_jumps]
                        jr[JUMP_T0] = to_t
                        jr[JUMP_T1] = t
                        jr[JUMP_X0] = to_x
                        jr[JUMP_X1] = y[0]
                        jr[JUMP_LENGTH] = y[0] - to_x
                        jr[JUMP_DZ] = y[2] - to_z
                        jr[JUMP_DURATION] = t - to_t
                        jr[JUMP_HEIGHT] = max_y - 0.5 * d_s - 0.5 * d_b
                        jr[JUMP_U] = (y[0] - to_x) / (t - to_t)
                        jr[JUMP_IMPACT_ANGLE] = math.degrees(math.atan2(-v_in[1], math.hypot(v_in[0], v_in[2])))
                        jr[JUMP_REBOUND_ANGLE] = math.degrees(math.atan2(to_vy, math.hypot(to_vx, to_vz)))
                        jr[JUMP_TAKEOFF_COLLISIONS] = to_entry_coll
                        jr[JUMP_SECTOR] = sector
                    n_jumps += 1
                    if n_jumps >= max_jumps:
                        status = MAX_JUMPS
                left_zone = False
                entry_coll += 1
                sects[sector, SECT_COLLISIONS] = entry_coll
                if entry_coll > max_coll and status == RUNNING:
                    status = FAILED
                    reason = FAIL_COLLISION_CAP
                have_takeoff = True
                to_t, to_x, to_z, to_vx, to_vy, to_vz = t, y[0], y[2], y[3], y[4], y[5]
                to_entry_coll = entry_coll
                max_y = y[1]
                dt_prev = t - last_coll_t
                last_coll_t = t
                t_last_bed = t
                # ---- enduring contact, rest, or free flight ---------------------------------------------------
                if status == RUNNING:
                    speed = math.sqrt(y[3] ** 2 + y[4] ** 2 + y[5] ** 2)
                    spin_speed = a * math.sqrt(y[6] ** 2 + y[7] ** 2 + y[8] ** 2)
                    # at rest against two or more spheres: stuck if friction holds it, or if every motion the
                    # contact modes offer ran into another touching sphere without time passing (a spin left
                    # in such a pocket only grinds against the spheres)
                    if n_t >= 2 and ((speed + spin_speed < v_rest and _held(y, model, normals, n_t, mu))
                                     or (speed < v_rest and stalled >= MAX_STALLED)):
                        status = STUCK
                    else:
                        rhs(MODE_FREE, y, model, ctx, work)
                        n_rhs += 1
                        best = -1
                        second = -1
                        best_normal = 0.0
                        second_normal = 0.0
                        for p in range(n_t):
                            vn = y[3] * normals[p, 0] + y[4] * normals[p, 1] + y[5] * normals[p, 2]
                            an = work[3] * normals[p, 0] + work[4] * normals[p, 1] + work[5] * normals[p, 2]
                            if an < 0.0 and (vn < v_rest or dt_prev < collapse_dt):
                                _set_contact_sphere(ctx, True, centres, touch[p])
                                for i in range(y.shape[0]):
                                    tmp[i] = y[i]
                                project_onto_contact(MODE_SLIDE, tmp, model, ctx)
                                normal, frx, fry, frz, nx, ny, nz, f_roll = contact_forces(MODE_ROLL, tmp, model,
                                                                                           ctx)
                                if normal > best_normal:
                                    second, second_normal = best, best_normal
                                    best_normal = normal
                                    best = p
                                elif normal > second_normal:
                                    second, second_normal = p, normal
                        groove = False
                        if second < 0 and stalled >= MAX_STALLED and n_t >= 2:
                            # the contact modes cycle without time passing between spheres not both pressed
                            # (sliding on one runs into the other, and on that one into the first): their groove,
                            # whatever its forces, for one step
                            best = 0 if best < 0 else best
                            second = 1 if best == 0 else 0
                        if second >= 0:
                            # pressed against two spheres at once: slide along the groove if both push back
                            # (or, when the contact modes cycle without time passing, whatever they do); a
                            # groove that runs into a third touching sphere q gives way to q's groove with
                            # either of the two
                            k = touch[best]
                            k2 = touch[second]
                            force = stalled >= MAX_STALLED
                            taken, q = _try_groove(y, model, ctx, centres, k, k2, touch, n_t, v_rest, tmp, work,
                                                   force)
                            if not taken and q >= 0:
                                taken, q2 = _try_groove(y, model, ctx, centres, k, q, touch, n_t, v_rest, tmp,
                                                        work, force)
                                if taken:
                                    k2 = q
                                else:
                                    taken, q2 = _try_groove(y, model, ctx, centres, k2, q, touch, n_t, v_rest, tmp,
                                                            work, force)
                                    if taken:
                                        k = k2
                                        k2 = q
                            if taken:
                                groove = True
                                mode = MODE_GROOVE
                                contact_k = k
                                contact_k2 = k2
                        if not groove and best >= 0:
                            # on the sphere pressed hardest, unless that motion runs into another touching
                            # sphere q: then in the groove of the two, or on q alone
                            k = touch[best]
                            single, q = _single_contact(y, model, ctx, centres, k, touch, n_t, mu, v_rest, a,
                                                        slip, tmp, work)
                            if single < 0:
                                taken, q2 = _try_groove(y, model, ctx, centres, k, q, touch, n_t, v_rest, tmp,
                                                        work, stalled >= MAX_STALLED)
                                if taken:
                                    groove = True
                                    single = MODE_GROOVE
                                    contact_k2 = q
                            if single < 0:
                                single, q2 = _single_contact(y, model, ctx, centres, q, touch, n_t, mu, v_rest,
                                                             a, slip, tmp, work)
                                if single >= 0:
                                    k = q
                            if single < 0:
                                single, q2 = _single_contact(y, model, ctx, centres, k, touch, 0, mu, v_rest,
                                                             a, slip, tmp, work)
                            mode = single
                            contact_k = k
                            if single != MODE_GROOVE:
                                contact_k2 = -1
                        elif not groove:
                            mode = MODE_FREE
                            contact_k = -1
                            contact_k2 = -1
                if status == STUCK:
                    sects[sector, SECT_OUTCOME] = ENTRY_STUCK
            _restart(mode, y, model, flight, ctx, f0, drag_rule)
            n_rhs += 1

        if record_path and n_path < path.shape[0]:
            path[n_path, 0] = t
            path[n_path, 1] = y[0]
            path[n_path, 2] = y[1]
            path[n_path, 3] = y[2]
            n_path += 1
        # ---- rest in enduring contact --------------------------------------------------------------------
        if status == RUNNING and mode != MODE_FREE:
            speed = math.sqrt(y[3] ** 2 + y[4] ** 2 + y[5] ** 2)
            if speed < v_rest:
                n_t = 0
                if is_fixed:
                    n_c2 = _fixed_candidates(centres, n_sites, y[0], y[2], rc * 1.01, cand)
                else:
                    pu, pw = _bed._to_turned_frame(d_b, ox, oz, cos_theta, sin_theta, y[0], y[2])
                    n_c2, missing, mi, mj = _near_sites(kind, d_b, pu, pw, grid, sites, centres, y[0], y[2],
                                                        rc * 1.01, cand)
                for c in range(n_c2):
                    k = cand[c]
                    g, r = _gap_and_rate(y, centres[k, 0], centres[k, 1], centres[k, 2], rc)
                    if (g <= 1e-6 * rc or k == contact_k or k == contact_k2) and n_t < 8:
                        _store_normal(normals, n_t, y, centres, k)
                        n_t += 1
                if _held(y, model, normals, n_t, mu):
                    status = STUCK
                    sects[sector, SECT_OUTCOME] = ENTRY_STUCK

    if status != RUNNING and sector >= 0 and sects[sector, SECT_OUTCOME] == ENTRY_OPEN:
        sects[sector, SECT_OUTCOME] = ENTRY_ENDED
        sects[sector, SECT_COLLISIONS] = entry_coll
    info[I_STATUS] = status
    info[I_REASON] = reason
    info[I_N_COLL] = n_coll
    info[I_N_JUMPS] = min(n_jumps, jumps.shape[0])
    info[I_N_SECT] = n_sect
    info[I_N_SPH] = n_sph
    info[I_N_PATH] = n_path
    info[I_N_STEPS] = n_steps
    info[I_N_REJECTED] = n_rej
    info[I_N_RHS] = n_rhs
    n_ext_total = 0
    for k in range(n_sect):
        n_ext_total += int(sects[k, SECT_EXTENSIONS])
    info[I_N_EXT] = n_ext_total
    final[0] = t
    for i in range(9):
        final[1 + i] = y[i]
    return status
