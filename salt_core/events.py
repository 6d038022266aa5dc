"""Events of the loop: the scalar event functions, their table, and their location on a step's dense output.

An event is a root of a scalar function of the state: the zone entry and exit, falling below the zone (passed
through), the flight apex, the breaks of the force law (the levels where the log law's forces break, the drag
law's jump, the spin torque's kink) and, in enduring contact, lift-off and the roll/slide transitions. Contacts with
bed spheres are events too, found by :mod:`salt_core.detect`. :func:`scalar_event` is the one definition of each
function; :data:`EVENT_TABLE` says in which mode each is watched and in which direction it fires. Roots are
located by the Illinois method on the dense output; the step restarts just past the root, so an event cannot fire
again at the restart.

A jump of the forces is a switch of the law (:func:`set_branches`): each step integrates the branch of the side it
started on, continued across the jump, and the law changes at the located crossing. A kink is an end of the step:
a step aimed at it ends just past it. A law declares its breaks itself (:mod:`salt_core.forces`:
``drag_jump_reynolds``, ``drag_branch``, ``SPIN_RE_CROSSING``); the loop reads them from there.
"""

import math

from salt_core._jit import kernel
from salt_core.dynamics import particle_reynolds, rotational_reynolds
from salt_core.forces import drag_branch, drag_jump_reynolds, SPIN_RE_CROSSING
from salt_core.integrate import dense_coefficients, dense_eval, illinois_update
from salt_core.layouts import (C_MU, M_D, M_DRAG_LAW, M_DRAG_ON, M_FLOW_SIDE, M_MAGNUS_ON, M_SHEAR_LIFT_ON,
                               M_U_STAR, M_Y_R, M_Y_REF, MODE_FREE, MODE_GROOVE, P_Y_HIGH, P_Y_LOW)
from salt_core.motion import contact_forces, contact_slip, groove_forces, rhs

EV_NONE, EV_ENTRY, EV_EXIT, EV_BOTTOM, EV_APEX, EV_CONTACT, EV_LIFT, EV_SLIP, EV_GRIP = 0, 1, 2, 3, 4, 5, 6, 7, 8
EV_KINK = 9          # 9, 10, 11: the centre crosses a level where the forces break (see kink_level; at 9 a jump)
EV_DRAG_BREAK = 12   # the particle Reynolds number crosses the drag law's jump
EV_SPIN_BREAK = 13   # the rotational Reynolds number crosses SPIN_RE_CROSSING, the kink of the spin torque
EV_EDDY = 14         # the eddy the grain is in ends (salt_core.turbulence): the flow's fluctuation changes
#: event -> (name, modes in which it is watched, direction: -1 fires where g falls through zero, 0 either way)
EVENT_TABLE = {
    EV_ENTRY: ("zone entry", "free, outside the zone", -1),
    EV_EXIT: ("zone exit", "free, in the zone", +1),
    EV_BOTTOM: ("below the zone (passed through)", "free, in the zone", -1),
    EV_APEX: ("flight apex", "free", -1),
    EV_CONTACT: ("contact with a bed sphere (salt_core.detect)", "every mode, in the zone", -1),
    EV_LIFT: ("lift-off: the normal force vanishes", "roll, slide, groove", -1),
    EV_SLIP: ("rolling starts to slip: friction exhausted", "roll", -1),
    EV_GRIP: ("sliding grips: the slip velocity reverses", "slide", -1),
    EV_KINK: ("centre crosses the log law's roughness level (a jump of du/dy)", "every mode", 0),
    EV_KINK + 1: ("shear lift's lower sample point crosses the roughness level (a kink)", "every mode", 0),
    EV_KINK + 2: ("shear lift's upper sample point crosses the roughness level (a kink)", "every mode", 0),
    EV_DRAG_BREAK: ("particle Reynolds number crosses the drag law's jump", "free", 0),
    EV_SPIN_BREAK: ("rotational Reynolds number crosses the spin torque's kink", "free", 0),
    EV_EDDY: ("the eddy the grain is in ends (a jump of the fluctuation in time; with eddies)", "every mode", 0),
}

# a scalar event of free flight is located to a bracket of this fraction of the step, below the round-off
# resolution of a typical level crossing; the restart then lies past the event by far less than TOUCH_TOL R_c.
# The events of enduring contact (lift-off, slip, grip) are located to the round-off itself
LOCATE_FREE_TOL = 1e-12
LOCATE_CONTACT_TOL = 1e-15
STALL_MOVE = 1e-9        # an event after which the centre moved less than this fraction of d_s: nothing happened
MAX_STALLED = 16         # after this many such events a groove contact is taken whatever its normal forces
KINK_AIM = 1e-5          # a step toward a kink (the flow's or the spin torque's) ends this fraction of itself past it
KINK_REDO = 1.0 - 1e-4   # a kink (or the spin torque's) found before this fraction of a step: taken again to end there
EXCURSION_BAND = 0.05    # a step with both ends within this fraction of a drag jump is searched for an excursion across
SINGULAR_ROOM = 0.5      # a step moves the centre at most this fraction of its height above a log term's singular level
# the drag's branch in free flight (set_branches): the model's own law, the side of the jump, or held
DRAG_OWN, DRAG_BY_SIDE, DRAG_HELD = 0, 1, 2
# a path that clings to a drag jump (a discontinuous law can hold the motion on its jump: a sliding mode) would be
# switched at every fraction of a step; after MAX_STALLED switches without progress the branch is held until Re
# leaves this band around the jump
DRAG_HOLD_BAND = EXCURSION_BAND


@kernel
def in_hold_band(g, re_jump):
    """Whether Re - re_jump = ``g`` lies in the band where a held drag branch stays held (DRAG_HOLD_BAND)."""
    return abs(g) <= DRAG_HOLD_BAND * re_jump


@kernel
def finite_state(y):
    """True if every component of the state is finite (a scalar loop: no temporary array per step)."""
    for i in range(y.shape[0]):
        if not math.isfinite(y[i]):
            return False
    return True


@kernel
def dense_ready(ready, h, K, Q):
    """Fill the dense-output coefficients ``Q`` of the step unless ``ready``; returns True."""
    if not ready:
        dense_coefficients(h, K, Q)
    return True


@kernel
def no_progress(y, x_last, y_last, z_last, d_s):
    """Whether the centre at ``y`` moved less than STALL_MOVE d_s from the last event's (x_last, y_last, z_last):
    then nothing happened since (contact modes that cycle without time passing, or with a grain at rest, a few
    nanoseconds per cycle)."""
    dx = y[0] - x_last
    dy = y[1] - y_last
    dz = y[2] - z_last
    return dx * dx + dy * dy + dz * dz < (STALL_MOVE * d_s) ** 2


@kernel
def time_to_level(dy, v, a):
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
def flow_has_kinks(model):
    """Whether the forces read the log law (a flow, and a force that reads it): then they have breaks at fixed
    levels (:func:`kink_level`)."""
    return model[M_U_STAR] > 0.0 and (model[M_DRAG_ON] != 0.0 or model[M_MAGNUS_ON] != 0.0
                                      or model[M_SHEAR_LIFT_ON] != 0.0)


@kernel
def on_flow_branch_above(y, model):
    """Whether the centre at ``y`` is above the roughness level y_ref + y_r, on the log law's logarithm branch (the
    test :func:`salt_core.flow.log_law_velocity` makes; the event function of that level is the same difference)."""
    return y[1] - model[M_Y_REF] > model[M_Y_R]


@kernel
def set_branches(flight, model, mode, y, sided):
    """The branches of the force law the stepper integrates with, into ``flight`` (a copy of ``model``), so that a
    step may straddle a jump of the forces with every stage on one law (the crossing is an event, where the branch
    changes):

    - the drag, by ``sided``: DRAG_BY_SIDE (a law with a jump, in free flight) the branch of the side of the
      jump the state ``y`` is on, continued across it; DRAG_HELD the branch ``flight`` has (a path that clings to
      the jump, see DRAG_HOLD_BAND); DRAG_OWN (or in enduring contact) the model's own law;
    - the log law at the centre (where the flow's forces read it), in free flight: the branch of the side of the
      roughness level (:func:`salt_core.dynamics.centre_flow`), where du_x/dy, and with it Ω_r and the fluid
      acceleration, jump; otherwise the law itself (in enduring contact a step can start on the level, where a
      projection onto the contact put it, and would end at it again and again)."""
    law = model[M_DRAG_LAW]
    if mode == MODE_FREE and sided != DRAG_OWN:
        held = flight[M_DRAG_LAW]
        re = particle_reynolds(y, model)
        re_jump = drag_jump_reynolds(law)
        if sided == DRAG_HELD and held != law and in_hold_band(re - re_jump, re_jump):
            law = held   # (a collision that takes Re out of the band ends the hold)
        else:
            law = drag_branch(law, re > re_jump)
    flight[M_DRAG_LAW] = law
    side = 0.0
    if mode == MODE_FREE and flow_has_kinks(model):
        side = 1.0 if on_flow_branch_above(y, model) else -1.0
    flight[M_FLOW_SIDE] = side


@kernel
def restart(mode, y, model, flight, ctx, f0, sided):
    """f0 = f(y) for the next step, with the branches of the force law that step integrates (:func:`set_branches`
    into ``flight``): every restart of the stepper sets them, so a step always has them."""
    set_branches(flight, model, mode, y, sided)
    rhs(mode, y, flight, ctx, f0)


@kernel
def kink_level(q, model):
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
def scalar_event(ev, mode, y, model, ctx, cfg, slip):
    """Value of scalar event function ``ev`` at state ``y`` (its roots are the events). Inlined: it is called
    several times a step and at every iteration of a locator, and a call would pass its five arrays."""
    if ev == EV_DRAG_BREAK:
        return particle_reynolds(y, model) - drag_jump_reynolds(model[M_DRAG_LAW])
    if ev == EV_SPIN_BREAK:
        return rotational_reynolds(y, model) - SPIN_RE_CROSSING
    if ev == EV_KINK:
        return (y[1] - model[M_Y_REF]) - model[M_Y_R]   # the test of on_flow_branch_above
    if ev > EV_KINK:
        return y[1] - kink_level(ev - EV_KINK, model)
    if ev == EV_ENTRY or ev == EV_EXIT:
        return y[1] - cfg[P_Y_HIGH]
    if ev == EV_BOTTOM:
        return y[1] - cfg[P_Y_LOW]
    if ev == EV_APEX:
        return y[4]
    if mode == MODE_GROOVE:
        n1, n2, fx, fy, fz, tx, ty, tz, det = groove_forces(y, model, ctx)
        return min(n1, n2)
    normal, fx, fy, fz, nx, ny, nz, f_roll = contact_forces(mode, y, model, ctx)
    if ev == EV_LIFT:
        return normal
    if ev == EV_SLIP:
        return ctx[C_MU] * normal - f_roll
    # EV_GRIP: slip velocity of the contact point along the initial slip direction
    ucx, ucy, ucz = contact_slip(y, nx, ny, nz, 0.5 * model[M_D])
    return ucx * slip[0] + ucy * slip[1] + ucz * slip[2]


@kernel
def locate_scalar(ev, mode, y0, Q, sa, sb, ga, model, ctx, cfg, slip, tmp):
    """Illinois root of a scalar event in [sa, sb] with g(sa) = ga and a sign change; returns the fraction just past it."""
    dense_eval(y0, Q, sb, tmp)
    gb = scalar_event(ev, mode, tmp, model, ctx, cfg, slip)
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
        g = scalar_event(ev, mode, tmp, model, ctx, cfg, slip)
        sa, ga, sb, gb, side = illinois_update(s, g, (g > 0.0) == (ga > 0.0), sa, ga, sb, gb, side)
        if gb == 0.0:   # sb is the root itself, and no iterate can move it
            break
    # the far side of the root: the next step starts past the event, so it cannot fire again at the restart
    return sb


@kernel
def seen_from_side(ev, mode, y0, Q, s, side, model, ctx, cfg, slip, tmp):
    """side * g(s): the scalar event function at the fraction ``s`` of the step, positive on the ``side`` (+-1)."""
    dense_eval(y0, Q, s, tmp)
    return side * scalar_event(ev, mode, tmp, model, ctx, cfg, slip)


@kernel
def excursion_across(ev, mode, y0, Q, side, model, ctx, cfg, slip, tmp):
    """The fraction just past the first crossing of a brief excursion of the event function across zero, between
    two ends of the step on ``side``, or 2.0 if there is none: side * g falls at the start and rises at the end,
    and its minimum, found by bisection on the sign of its slope (differences on the dense output), is below zero."""
    ds = 1e-6
    g0 = seen_from_side(ev, mode, y0, Q, 0.0, side, model, ctx, cfg, slip, tmp)
    if seen_from_side(ev, mode, y0, Q, ds, side, model, ctx, cfg, slip, tmp) >= g0:
        return 2.0
    if seen_from_side(ev, mode, y0, Q, 1.0, side, model, ctx, cfg, slip, tmp) <= seen_from_side(
            ev, mode, y0, Q, 1.0 - ds, side, model, ctx, cfg, slip, tmp):
        return 2.0
    lo = 0.0
    hi = 1.0
    for _ in range(40):
        mid = 0.5 * (lo + hi)
        gm = seen_from_side(ev, mode, y0, Q, mid, side, model, ctx, cfg, slip, tmp)
        if gm < 0.0:
            return locate_scalar(ev, mode, y0, Q, 0.0, mid, side * g0, model, ctx, cfg, slip, tmp)
        if seen_from_side(ev, mode, y0, Q, mid + ds, side, model, ctx, cfg, slip, tmp) < gm:
            lo = mid
        else:
            hi = mid
        if hi - lo < 4.0 * ds:
            break
    return 2.0
