"""Mode transitions of enduring contact: after a collision, after a step in contact, and at rest.

A collision that leaves the particle pressed against a sphere at a small normal speed (or at the end of an
inelastic collapse: impacts in quick succession) hands it over to an enduring-contact mode of
:mod:`salt_core.motion`: rolling or sliding on one sphere, or sliding along the groove of two. A motion that would
run into another touching sphere is refused, and the next choice is tried. Rest among two or more spheres ends the
run as stuck when friction holds the particle (:func:`held`), or when every motion the modes offer runs into
another touching sphere without time passing.
"""

import math

from salt_core._jit import kernel
from salt_core.detect import fixed_candidates, gap_and_rate, near_sites, store_normal
from salt_core import lattice as _lattice
from salt_core.events import MAX_STALLED
from salt_core.layouts import (C_C2X, C_CX, M_D, M_GX, M_GY, M_GZ, MODE_FREE, MODE_GROOVE, MODE_ROLL, MODE_SLIDE,
                               P_DB, P_KIND, STUCK)
from salt_core.motion import (JAM_DET, contact_forces, contact_slip, external_force_torque, groove_forces,
                              mass_properties, project_onto_contact, rhs, unit)

GROOVE_LET_GO = 1e-6     # groove normal forces below this fraction of the submerged weight count as zero


@kernel
def set_contact_sphere(ctx, first, centres, k):
    """Put sphere k's centre into the context: the first contact sphere (first=True) or the second."""
    base = C_CX if first else C_C2X
    ctx[base] = centres[k, 0]
    ctx[base + 1] = centres[k, 1]
    ctx[base + 2] = centres[k, 2]


@kernel
def runs_into(state, deriv, centres, q, v_rest):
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
def try_groove(y, model, ctx, centres, k, k2, touch, n_t, v_rest, tmp, work, force):
    """Sliding along the groove of spheres ``k`` and ``k2``: (True, -1) if both normal forces push back and the
    motion runs into no other touching sphere (``touch[:n_t]``), with ``y`` projected onto the groove and
    ``ctx`` holding both spheres; otherwise nothing changes but ``ctx``, and the result is (False, q) with q the
    touching sphere it runs into, or -1.

    A normal force below ``GROOVE_LET_GO`` of the submerged weight counts as none: such a groove lets go at once,
    and taking it would alternate with the lift-off event without time passing. With ``force`` the groove is taken
    whatever its forces and neighbours (the way out of contact modes that cycle without time passing)."""
    set_contact_sphere(ctx, True, centres, k)
    set_contact_sphere(ctx, False, centres, k2)
    for i in range(y.shape[0]):
        tmp[i] = y[i]
    project_onto_contact(MODE_GROOVE, tmp, model, ctx)
    if not force:
        n1, n2, gfx, gfy, gfz, gtx, gty, gtz, det = groove_forces(tmp, model, ctx)
        m, m_f, big_m, inertia = mass_properties(model)
        floor = GROOVE_LET_GO * abs(m - m_f) * math.sqrt(model[M_GX] ** 2 + model[M_GY] ** 2 + model[M_GZ] ** 2)
        if not (n1 > floor and n2 > floor):
            return False, -1
        rhs(MODE_GROOVE, tmp, model, ctx, work)
        for p in range(n_t):
            q = touch[p]
            if q != k and q != k2 and runs_into(tmp, work, centres, q, v_rest):
                return False, q
    for i in range(y.shape[0]):
        y[i] = tmp[i]
    return True, -1


@kernel
def single_contact(y, model, ctx, centres, k, touch, n_t, mu, v_rest, a, slip, tmp, work):
    """Enduring contact on sphere ``k`` alone: MODE_ROLL if the contact point does not slip and friction suffices,
    else MODE_SLIDE (``slip`` set to its direction). A motion that would run into another touching sphere
    (``touch[:n_t]``) is refused: rolling falls back to sliding, and if sliding runs in too the result is
    (-1, the sphere it runs into) and ``y`` is unchanged. On success, (mode, -1), ``y`` projected onto the
    contact, ``ctx`` holding sphere ``k``."""
    set_contact_sphere(ctx, True, centres, k)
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
        if not runs_into(tmp, work, centres, q, v_rest):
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


@kernel
def _solve3(g, b, sol):
    """Solve the 3x3 system g x = b into ``sol`` by Gaussian elimination with partial pivoting (``g`` and ``b`` are
    overwritten); returns det(g), and leaves ``sol`` unset when it is 0."""
    det = 1.0
    for c in range(3):
        p = c
        for r in range(c + 1, 3):
            if abs(g[r, c]) > abs(g[p, c]):
                p = r
        if p != c:
            for j in range(3):
                g[c, j], g[p, j] = g[p, j], g[c, j]
            b[c], b[p] = b[p], b[c]
            det = -det
        det *= g[c, c]
        if g[c, c] == 0.0:
            return 0.0
        for r in range(c + 1, 3):
            f = g[r, c] / g[c, c]
            for j in range(c, 3):
                g[r, j] -= f * g[c, j]
            b[r] -= f * b[c]
    for c in range(2, -1, -1):
        acc = b[c]
        for j in range(c + 1, 3):
            acc -= g[c, j] * sol[j]
        sol[c] = acc / g[c, c]
    return det


@kernel
def held(y, model, normals, k, mu, rest, lin, idx):
    """Whether a particle at rest at ``y`` touching ``k`` spheres is held against the external force.

    Quasi-static: the normal forces N_i >= 0 that best balance the external force at rest F (least squares over
    the active sets of at most three contacts) must leave a residual that friction can carry, |r| <= mu sum N_i.
    A single contact holds only an exactly balanced particle (no rolling resistance). Scratch: ``rest`` (as ``y``),
    ``lin`` (3, 5) floats, ``idx`` (3,) ints.
    """
    for i in range(y.shape[0]):
        rest[i] = y[i]
    for i in range(3, 9):
        rest[i] = 0.0
    fx, fy, fz, tx, ty, tz = external_force_torque(rest, model)
    fmag = math.sqrt(fx * fx + fy * fy + fz * fz)
    if fmag == 0.0:
        return True
    best_res = 1e300
    best_sum = 0.0
    kk = min(k, 3)
    g = lin[:, 0:3]
    b = lin[:, 3]
    sol = lin[:, 4]
    # enumerate non-empty subsets of the first kk contacts
    for mask in range(1, 1 << kk):
        m = 0
        for i in range(kk):
            if mask & (1 << i):
                idx[m] = i
                m += 1
        # normal equations G N = -n.F
        for p in range(3):
            b[p] = 0.0
            for q in range(3):
                g[p, q] = 1.0 if p == q else 0.0
        for p in range(m):
            for q in range(m):
                g[p, q] = (normals[idx[p], 0] * normals[idx[q], 0] + normals[idx[p], 1] * normals[idx[q], 1]
                           + normals[idx[p], 2] * normals[idx[q], 2])
            b[p] = -(normals[idx[p], 0] * fx + normals[idx[p], 1] * fy + normals[idx[p], 2] * fz)
        if abs(_solve3(g, b, sol)) < 1e-12:
            continue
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


@kernel
def presses(y, acc, normals, p, v_rest, collapse_dt, dt_prev):
    """Whether the particle at ``y`` with free-flight acceleration ``acc`` presses into touching sphere ``p``
    (normal ``normals[p]``) and leaves it slowly: normal speed below ``v_rest`` [m/s], or any speed at the end of an
    inelastic collapse (the interval ``dt_prev`` [s] since the previous collision below ``collapse_dt``). Then
    free flight hands over to enduring contact."""
    vn = y[3] * normals[p, 0] + y[4] * normals[p, 1] + y[5] * normals[p, 2]
    an = acc[3] * normals[p, 0] + acc[4] * normals[p, 1] + acc[5] * normals[p, 2]
    return an < 0.0 and (vn < v_rest or dt_prev < collapse_dt)


@kernel
def _pressing(y, model, ctx, centres, touch, normals, n_t, v_rest, collapse_dt, dt_prev, tmp, work):
    """The two touching spheres pressed hardest by the free-flight acceleration at ``y``, among those it
    :func:`presses`: (best, second) as rows of ``touch``, -1 for none."""
    rhs(MODE_FREE, y, model, ctx, work)
    best = -1
    second = -1
    best_normal = 0.0
    second_normal = 0.0
    for p in range(n_t):
        if presses(y, work, normals, p, v_rest, collapse_dt, dt_prev):
            set_contact_sphere(ctx, True, centres, touch[p])
            for i in range(y.shape[0]):
                tmp[i] = y[i]
            project_onto_contact(MODE_SLIDE, tmp, model, ctx)
            normal, frx, fry, frz, nx, ny, nz, f_roll = contact_forces(MODE_ROLL, tmp, model, ctx)
            if normal > best_normal:
                second, second_normal = best, best_normal
                best_normal = normal
                best = p
            elif normal > second_normal:
                second, second_normal = p, normal
    return best, second


@kernel
def _groove_of_three(y, model, ctx, centres, k, k2, touch, n_t, v_rest, tmp, work, force):
    """Slide along the groove of ``k`` and ``k2``; a groove that runs into a third touching sphere q gives way to
    q's groove with either of the two. Returns (taken, k, k2): the groove's spheres."""
    taken, q = try_groove(y, model, ctx, centres, k, k2, touch, n_t, v_rest, tmp, work, force)
    if taken or q < 0:
        return taken, k, k2
    taken, q2 = try_groove(y, model, ctx, centres, k, q, touch, n_t, v_rest, tmp, work, force)
    if taken:
        return True, k, q
    taken, q2 = try_groove(y, model, ctx, centres, k2, q, touch, n_t, v_rest, tmp, work, force)
    return taken, k2, q


@kernel
def _on_one_sphere(st, y, model, ctx, centres, k, touch, n_t, mu, v_rest, a, slip, tmp, work):
    """On the sphere ``k`` pressed hardest, unless that motion runs into another touching sphere q: then in the
    groove of the two, or on q alone, or (whatever it runs into) on ``k``. Sets the mode and contact spheres."""
    single, q = single_contact(y, model, ctx, centres, k, touch, n_t, mu, v_rest, a, slip, tmp, work)
    if single < 0:
        taken, q2 = try_groove(y, model, ctx, centres, k, q, touch, n_t, v_rest, tmp, work,
                               st.stalled >= MAX_STALLED)
        if taken:
            single = MODE_GROOVE
            st.contact_k2 = q
            st.groove_forced = st.stalled >= MAX_STALLED
    if single < 0:
        single, q2 = single_contact(y, model, ctx, centres, q, touch, n_t, mu, v_rest, a, slip, tmp, work)
        if single >= 0:
            k = q
    if single < 0:
        single, q2 = single_contact(y, model, ctx, centres, k, touch, 0, mu, v_rest, a, slip, tmp, work)
    st.mode = single
    st.contact_k = k
    if single != MODE_GROOVE:
        st.contact_k2 = -1


@kernel
def after_collision(st, y, model, ctx, centres, touch, normals, n_t, mu, v_rest, collapse_dt, dt_prev, a, slip,
                    tmp, work, lin, idx):
    """The motion after a collision at ``y`` with the spheres ``touch[:n_t]``: rest (the run ends stuck), enduring
    contact (rolling, sliding, groove), or free flight; into ``st.mode``, ``st.contact_k``, ``st.contact_k2``."""
    speed = math.sqrt(y[3] ** 2 + y[4] ** 2 + y[5] ** 2)
    spin_speed = a * math.sqrt(y[6] ** 2 + y[7] ** 2 + y[8] ** 2)
    # at rest against two or more spheres: stuck if friction holds it, or if every motion the contact modes offer
    # ran into another touching sphere without time passing (a spin left in such a pocket only grinds)
    if n_t >= 2 and ((speed + spin_speed < v_rest and held(y, model, normals, n_t, mu, tmp, lin, idx))
                     or (speed < v_rest and st.stalled >= MAX_STALLED)):
        st.status = STUCK
        return
    best, second = _pressing(y, model, ctx, centres, touch, normals, n_t, v_rest, collapse_dt, dt_prev, tmp, work)
    st.n_rhs += 1
    if second < 0 and st.stalled >= MAX_STALLED and n_t >= 2:
        # the contact modes cycle without time passing between spheres not both pressed (sliding on one runs into
        # the other, and on that one into the first): their groove, whatever its forces, for one step
        best = 0 if best < 0 else best
        second = 1 if best == 0 else 0
    if second >= 0:
        # pressed against two spheres at once: slide along the groove if both push back (or, when the contact
        # modes cycle without time passing, whatever they do)
        taken, k, k2 = _groove_of_three(y, model, ctx, centres, touch[best], touch[second], touch, n_t, v_rest,
                                        tmp, work, st.stalled >= MAX_STALLED)
        if taken:
            st.mode = MODE_GROOVE
            st.contact_k = k
            st.contact_k2 = k2
            st.groove_forced = st.stalled >= MAX_STALLED
            return
    if best >= 0:
        _on_one_sphere(st, y, model, ctx, centres, touch[best], touch, n_t, mu, v_rest, a, slip, tmp, work)
        return
    st.mode = MODE_FREE
    st.contact_k = -1
    st.contact_k2 = -1
    if n_t == 1 and st.stalled >= MAX_STALLED:
        # at a crest where the normal force vanishes (flight presses in, contact would pull) the collisions repeat
        # without time passing from inside the sphere, where a graze the steps missed left the particle: the
        # flight goes on from the sphere's surface, along it
        set_contact_sphere(ctx, True, centres, touch[0])
        project_onto_contact(MODE_SLIDE, y, model, ctx)


@kernel
def groove_lets_go(st, y, model, ctx, centres, touch, mu, v_rest, a, slip, tmp, work):
    """A groove contact whose normal force on one sphere has vanished goes on on the other sphere alone (rolling
    or sliding; the sphere let go is its neighbour in ``touch``), if that sphere still pushes and the motion does
    not run into the one let go. Returns True if it does, False if the particle flies."""
    n1, n2, gfx, gfy, gfz, gtx, gty, gtz, det = groove_forces(y, model, ctx)
    if det < JAM_DET:
        stick_in_wedge(y, model, ctx)   # jammed: the contacts stick, and the particle leaves the groove
        return False
    keep = st.contact_k if n1 > n2 else st.contact_k2
    touch[0] = st.contact_k2 if n1 > n2 else st.contact_k
    # (a motion refused leaves y as it was; one taken has projected y onto sphere keep, where it touches)
    mode, q = single_contact(y, model, ctx, centres, keep, touch, 1, mu, v_rest, a, slip, tmp, work)
    if mode < 0 or contact_forces(mode, y, model, ctx)[0] <= 0.0:
        return False
    st.mode = mode
    st.contact_k = keep
    st.contact_k2 = -1
    return True


@kernel
def stick_in_wedge(y, model, ctx):
    """The contacts of a groove stick: a plastic impact without slip at either contact point. Of the particle's
    motion only the rotation about the axis through both contact points is left (the projection of velocity and
    spin that keeps the least kinetic energy, in the metric of the translational and rotational inertia)."""
    a = 0.5 * model[M_D]
    m, m_f, big_m, inertia = mass_properties(model)
    n1x, n1y, n1z = unit(y[0] - ctx[C_CX], y[1] - ctx[C_CX + 1], y[2] - ctx[C_CX + 2])
    n2x, n2y, n2z = unit(y[0] - ctx[C_C2X], y[1] - ctx[C_C2X + 1], y[2] - ctx[C_C2X + 2])
    # the axis runs along r1 - r2 = a (n2 - n1), r_i = -a n_i the contact points from the centre
    ux, uy, uz = unit(n2x - n1x, n2y - n1y, n2z - n1z)
    # the rotation lam u about that axis moves the centre at lam a (u x n1)
    bx = a * (uy * n1z - uz * n1y)
    by = a * (uz * n1x - ux * n1z)
    bz = a * (ux * n1y - uy * n1x)
    num = big_m * (bx * y[3] + by * y[4] + bz * y[5]) + inertia * (ux * y[6] + uy * y[7] + uz * y[8])
    lam = num / (big_m * (bx * bx + by * by + bz * bz) + inertia * (ux * ux + uy * uy + uz * uz))
    y[3] = lam * bx
    y[4] = lam * by
    y[5] = lam * bz
    y[6] = lam * ux
    y[7] = lam * uy
    y[8] = lam * uz


@kernel(inline=True)
def follow_contact(st, y, model, ctx, mu, v_rest, a, slip):
    """After a step in enduring contact: back onto the contact; a groove taken against a pulling normal force
    (see MAX_STALLED) lets go once time passed, its contacts stuck (:func:`stick_in_wedge`: with this friction no
    sliding motion fits both contacts, Painleve's paradox; the rest test then decides whether the wedge holds
    it); a slide follows its slip direction (the grip event watches its reversal), or grips once the slip has
    faded."""
    project_onto_contact(st.mode, y, model, ctx)
    if st.mode == MODE_GROOVE:
        n1, n2, gfx, gfy, gfz, gtx, gty, gtz, det = groove_forces(y, model, ctx)
        if n1 <= 0.0 or n2 <= 0.0:
            if st.groove_forced or det < JAM_DET:
                stick_in_wedge(y, model, ctx)
            st.mode = MODE_FREE
            st.contact_k = -1
            st.contact_k2 = -1
    elif st.mode == MODE_SLIDE:
        normal, frx, fry, frz, nx, ny, nz, f_roll = contact_forces(MODE_ROLL, y, model, ctx)
        ucx, ucy, ucz = contact_slip(y, nx, ny, nz, a)
        uc = math.sqrt(ucx * ucx + ucy * ucy + ucz * ucz)
        if uc <= v_rest and f_roll <= mu * normal:
            st.mode = MODE_ROLL
            project_onto_contact(MODE_ROLL, y, model, ctx)
        elif uc > 0.0:
            slip[0] = ucx / uc
            slip[1] = ucy / uc
            slip[2] = ucz / uc


@kernel
def touching_spheres(st, y, cfg, rc, fixed, grid, sites, centres, cand, touch, normals):
    """The spheres the particle touches at ``y`` (within 1e-6 rc of contact, or its enduring contact's), at most 8:
    their ids into ``touch``, their normals into ``normals``; returns how many."""
    n_t = 0
    if fixed.shape[0] > 0:
        n_c2 = fixed_candidates(centres, st.n_sites, y[0], y[2], rc * 1.01, cand)
    else:
        kind = int(cfg[P_KIND])
        d_b = cfg[P_DB]
        pu, pw = _lattice._to_turned_frame(d_b, st.ox, st.oz, st.cos_theta, st.sin_theta, y[0], y[2])
        n_c2, missing, mi, mj, stale = near_sites(kind, d_b, pu, pw, grid, sites, centres, y[0], y[2], rc * 1.01, cand)
    for c in range(n_c2):
        k = cand[c]
        g, r = gap_and_rate(y, centres[k, 0], centres[k, 1], centres[k, 2], rc)
        if (g <= 1e-6 * rc or k == st.contact_k or k == st.contact_k2) and n_t < 8:
            store_normal(normals, n_t, y, centres, k)
            touch[n_t] = k
            n_t += 1
    return n_t


@kernel
def at_rest_in_contact(st, y, model, cfg, rc, mu, fixed, grid, sites, centres, cand, touch, normals, tmp, lin,
                       idx):
    """Whether the particle in enduring contact, slower than the rest speed, is held by the spheres it touches
    (:func:`touching_spheres`, into ``touch`` and ``normals``)."""
    n_t = touching_spheres(st, y, cfg, rc, fixed, grid, sites, centres, cand, touch, normals)
    return held(y, model, normals, n_t, mu, tmp, lin, idx)
