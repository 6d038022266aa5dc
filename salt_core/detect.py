"""Contact detection: which bed spheres a step could touch, and where on the step the particle first does.

Resolution (the impulse laws) is :mod:`salt_core.collision`; this module is geometry only. After each step in the
bed zone, its candidate spheres are the sector's spheres whose centres lie horizontally within the contact distance
plus half the chord plus the path's deviation from the chord of the chord's midpoint (:mod:`salt_core.sectors`
extends the sector until it holds every site there), looked up in a small hash grid of the lattice, never by a scan
of the whole sector. A candidate that the step's chord passes farther than the contact distance plus that deviation
needs no search (:func:`path_misses`); for the others the gap is sampled on the dense output with a minimum search
between samples (:func:`first_gap_root`), so that a grazing contact is not missed however long the integrator would
like its steps to be. In the zone a step travels at most ``TRAVEL_FRACTION`` of the contact distance at its start
speed, and one whose path bound exceeds ``STEP_REACH`` times that is taken again, shorter.
"""

import math

from salt_core import lattice as _lattice
from salt_core._jit import kernel
from salt_core.integrate import dense_eval, illinois_update

TRAVEL_FRACTION = 1.5   # in the bed zone a step moves at most this fraction of the contact distance
STEP_REACH = 1.5        # a zone step whose path may be longer than this multiple of its travel is taken again
MAX_CANDIDATES = 256    # the largest fixed bed (and the least room for the spheres within reach of one step)
MAX_TOUCHING = 8        # the most spheres touched at one instant (resolved together)
TOUCH_TOL = 1e-9        # relative gap under which spheres touch at one instant (simultaneous contacts)
# a contact is located where the gap has closed to below this fraction of R_c, well below TOUCH_TOL, and above the
# round-off of positions a metre downstream
LOCATE_GAP_TOL = 1e-12


@kernel
def gap(y, cx, cy, cz, rc):
    """Gap |r - c| - R_c [m] for the position y[:3]."""
    dx = y[0] - cx
    dy = y[1] - cy
    dz = y[2] - cz
    return math.sqrt(dx * dx + dy * dy + dz * dz) - rc


@kernel
def gap_and_rate(y, cx, cy, cz, rc):
    """Gap |r - c| - R_c [m] and its rate d/dt [m/s] for the state ``y``."""
    dx = y[0] - cx
    dy = y[1] - cy
    dz = y[2] - cz
    r = math.sqrt(dx * dx + dy * dy + dz * dz)
    return r - rc, (dx * y[3] + dy * y[4] + dz * y[5]) / r


@kernel
def lift_clear(y, centres, n, rc, support):
    """If the particle at ``y`` overlaps one of the spheres centres[:n] (and centres[support:support + n], the
    support layer, if ``support`` > 0), lift it vertically until it overlaps none (it then touches the highest one
    it must clear) and return True; else False."""
    inside = False
    top = y[1]
    for m in range(2 * n if support > 0 else n):
        k = m if m < n else support + m - n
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
def locate_gap(y0, Q, sa, sb, cx, cy, cz, rc, off, tmp):
    """Root of gap - ``off`` to one sphere in [sa, sb] (>= 0 at sa, < 0 at sb); returns the fraction just before."""
    tmp = tmp[:3]   # the gap reads the position only
    dense_eval(y0, Q, sa, tmp)
    ga = gap(tmp, cx, cy, cz, rc) - off
    dense_eval(y0, Q, sb, tmp)
    gb = gap(tmp, cx, cy, cz, rc) - off
    side = 0
    for _ in range(100):
        if sb - sa < 1e-16 or gb == ga:
            break
        s = sb - gb * (sb - sa) / (gb - ga)
        if not (sa < s < sb):
            s = 0.5 * (sa + sb)
        dense_eval(y0, Q, s, tmp)
        g = gap(tmp, cx, cy, cz, rc) - off
        sa, ga, sb, gb, side = illinois_update(s, g, g >= 0.0, sa, ga, sb, gb, side)
        if ga < LOCATE_GAP_TOL * rc:
            break
    return sa


@kernel
def chord_deviation(Q):
    """A bound [m] of the distance between the dense output's path of a step and its chord (the straight line between
    its ends): p(s) - chord(s) = sum_k Q_k (s^k - s) for k = 2..4, and |s^k - s| <= 1/4, 2/(3 sqrt 3), 3/4^(4/3)."""
    d2 = 0.0
    for i in range(3):
        d = 0.25 * abs(Q[i, 1]) + 0.3849002 * abs(Q[i, 2]) + 0.4724704 * abs(Q[i, 3])
        d2 += d * d
    return math.sqrt(d2)


@kernel
def path_speed_bound(Q):
    """A bound [m] of |dp/ds| of the dense output's path p(s) over the step (s in [0, 1]), so also of its length:
    |dp_i/ds| <= |Q_i1| + 2 |Q_i2| + 3 |Q_i3| + 4 |Q_i4| per component."""
    b2 = 0.0
    for i in range(3):
        b = abs(Q[i, 0]) + 2.0 * abs(Q[i, 1]) + 3.0 * abs(Q[i, 2]) + 4.0 * abs(Q[i, 3])
        b2 += b * b
    return math.sqrt(b2)


@kernel
def path_misses(y0, Q, cx, cy, cz, rc, deviation):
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
def first_gap_root(y0, Q, cx, cy, cz, rc, reach, tmp):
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
    ga, ra = gap_and_rate(tmp, cx, cy, cz, rc)
    # touching and approaching at the start of the step: a contact now (an approach at the round-off level of
    # a tangent motion is none)
    if ga <= 0.0 and ra < -TOUCH_TOL * math.sqrt(tmp[3] * tmp[3] + tmp[4] * tmp[4] + tmp[5] * tmp[5]):
        return 0.0
    off = 0.0
    dip = 0.0
    if ga < 0.0:
        off = ga
        ga = 0.0
    if ga <= TOUCH_TOL * rc:
        # touching at the start without approaching, the gap stays flat at first: a dip below it within the touch
        # tolerance is its round-off, no return to the sphere
        dip = TOUCH_TOL * rc
    sa = 0.0
    for seg in range(1, n_seg + 1):
        sb = seg / n_seg
        dense_eval(y0, Q, sb, tmp)
        gb, rb = gap_and_rate(tmp, cx, cy, cz, rc)
        gb -= off
        if gb < -dip:
            if sa == 0.0 and dip > 0.0:
                # the measured gap starts at zero (touching) and opens first: bracket its return from an open
                # point, or the locator would stop at the start, where the gap is already within its tolerance
                s_open = sb
                for _ in range(60):
                    s_open *= 0.5
                    dense_eval(y0, Q, s_open, tmp)
                    if gap_and_rate(tmp, cx, cy, cz, rc)[0] - off > 0.0:
                        sa = s_open
                        break
            return locate_gap(y0, Q, sa, sb, cx, cy, cz, rc, off, tmp)
        if ra < 0.0 and rb > 0.0 and ga + gb <= reach * (sb - sa):
            # minimum inside, perhaps below zero: bisection on the rate
            lo = sa
            hi = sb
            for _ in range(60):
                mid = 0.5 * (lo + hi)
                dense_eval(y0, Q, mid, tmp)
                gm, rm = gap_and_rate(tmp, cx, cy, cz, rc)
                if gm - off < -dip:
                    return locate_gap(y0, Q, sa, mid, cx, cy, cz, rc, off, tmp)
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
def store_normal(normals, row, y, centres, k):
    """Unit normal from sphere k's centre to the particle centre, into normals[row]."""
    dx = y[0] - centres[k, 0]
    dy = y[1] - centres[k, 1]
    dz = y[2] - centres[k, 2]
    r = math.sqrt(dx * dx + dy * dy + dz * dz)
    normals[row, 0] = dx / r
    normals[row, 1] = dy / r
    normals[row, 2] = dz / r


@kernel
def near_sites(kind, d_b, pu, pw, grid, sites, centres, x, z, radius, out):
    """The spheres of the sector within horizontal ``radius`` [m] of the particle at (x, z) [m], lattice frame
    (pu, pw), into ``out``, and the site there nearest to the particle that the sector lacks (one traversal of the
    lattice around the particle): (count, missing, i, j, stale), with missing False (and i = j = 0) if it lacks
    none, and stale True if a site there shares its grid cell with a site a grid side away (then the lookup cannot
    tell whether the sector holds it: the window must first drop the far site, salt_core.sectors)."""
    support = _lattice.has_support(sites, centres)
    r = radius / d_b
    if support:
        # a support sphere lies off its site: the sites of those within radius lie within radius + that
        r += _lattice.support_reach(kind)
    best = r * r
    missing = False
    stale = False
    bi = 0
    bj = 0
    n = 0
    j_lo, j_hi = _lattice.lattice_rows(kind, pw, r)
    for j in range(j_lo, j_hi + 1):
        i_lo, i_hi = _lattice.row_span(kind, j, pu, pw, r)
        for i in range(i_lo, i_hi + 1):
            k, shared = _lattice.grid_probe(grid, sites, i, j)
            if k >= 0:
                n = take_if_near(centres, k, x, z, radius, out, n)
                if support:
                    n = take_if_near(centres, k + sites.shape[0], x, z, radius, out, n)
            else:
                stale = stale or shared
                su, sw = _lattice._lattice_uw(kind, i, j)
                d2 = (su - pu) * (su - pu) + (sw - pw) * (sw - pw)
                if d2 <= best:
                    best = d2
                    missing = True
                    bi = i
                    bj = j
    return n, missing, bi, bj, stale


@kernel
def take_if_near(centres, k, x, z, radius, out, n):
    """Append sphere ``k`` to ``out[:n]`` if its centre lies within horizontal ``radius`` of (x, z); the new n."""
    dx = centres[k, 0] - x
    dz = centres[k, 2] - z
    if dx * dx + dz * dz <= radius * radius and n < out.shape[0]:
        out[n] = k
        n += 1
    return n


@kernel
def fixed_candidates(centres, n_bed, x, z, radius, out):
    """Spheres centres[:n_bed] of a fixed bed within horizontal ``radius`` of (x, z), by a scan (a fixed bed is
    small)."""
    n = 0
    for k in range(n_bed):
        n = take_if_near(centres, k, x, z, radius, out, n)
    return n


@kernel
def gather_touching(y, centres, cand, n_cand, ev_k, contact_k, contact_k2, rc, touch, normals):
    """The candidate spheres ``cand[:n_cand]`` touching the particle at ``y`` at this instant, into ``touch`` with
    their unit normals in ``normals``; returns their number (at most MAX_TOUCHING). A sphere touches when its gap is
    within TOUCH_TOL R_c and it approaches, or it is the one whose contact event fired (``ev_k``), or the particle
    is in enduring contact with it (``contact_k``, ``contact_k2``; -1 for none)."""
    n_t = 0
    for c in range(n_cand):
        k = cand[c]
        g, r = gap_and_rate(y, centres[k, 0], centres[k, 1], centres[k, 2], rc)
        if g <= TOUCH_TOL * rc and n_t < MAX_TOUCHING:
            if k == ev_k or r <= 0.0 or k == contact_k or k == contact_k2:
                touch[n_t] = k
                store_normal(normals, n_t, y, centres, k)
                n_t += 1
    return n_t
