"""The loop's bed: a sector drawn where the particle is about to land, extended while it stays in the zone.

The paper's steps (:mod:`salt_core.bed` draws and extends): on zone entry a sector is drawn around the anticipated
collision point, the point where the path, extrapolated at constant acceleration, reaches the contact level of a
sphere at y = 0; while the particle stays in the zone, each step's candidate spheres (:mod:`salt_core.detect`) must
all be there, and the sector is extended toward the missing site nearest to the particle until they are. On a
fixed bed (``simulate(bed=...)``) the same spheres serve every entry and nothing is drawn.

The current sector lives in buffers allocated once per run (``sites``, ``centres``, the hash ``grid``); its frame,
counts and footprint are fields of the loop state ``st`` (:data:`salt_core.layouts.RUN`). Every sphere drawn is
appended to the sphere records, and the entry's row of the sector records follows each change.
"""

import math

from salt_core import bed as _bed
from salt_core import lattice as _lattice
from salt_core._jit import kernel
from salt_core.detect import chord_deviation, fixed_candidates, near_sites
from salt_core.events import time_to_level
from salt_core.records import account
from salt_core.layouts import (ENTRY_LEFT, ENTRY_OPEN, FAIL_BUFFER, FAIL_EXTENSION_CAP, FAIL_NONE, P_DB, P_KIND,
                               P_KEEP_ALL, P_SIGMA, P_SUPPORT, P_Y0H, SECT_CENTRE_X, SECT_CENTRE_Z, SECT_COLLISIONS,
                               SECT_EXTENSIONS, SECT_FIRST_SPHERE, SECT_FOOTPRINT_I, SECT_FOOTPRINT_J,
                               SECT_N_SPHERES, SECT_ORIGIN_X, SECT_ORIGIN_Z, SECT_OUTCOME, SECT_SHIFT_X,
                               SECT_SHIFT_Z, SECT_T_ENTRY, SECT_EDDY, SECT_EDDY_END, SECT_EDDY_U, SECT_EDDY_V,
                               SECT_EDDY_W, SECT_T_EXIT, SECT_THETA, SECT_X, SECT_X_EXIT, SECT_Y0,
                               SPH_I, SPH_J, SPH_LAYER, SPH_SECTOR, SPH_X, SPH_Y, SPH_Z)

# extensions one search may need at most: a safety limit far above the reach of any step (a few dozen)
MAX_EXTENSIONS_AT_ONCE = 4096


@kernel
def record_spheres(st, sph, sites, centres, ids, lo, hi):
    """Number the new spheres lo..hi-1 of the window (``ids[k] = -1``; a sphere brought back keeps its id) in the
    order drawn, and append them to the sphere records (unless those have no rows: not kept). With a support
    layer, each one's support sphere (window row k + n, n = ``sites.shape[0]``) has the next id and record."""
    support = _lattice.has_support(sites, centres)
    n = sites.shape[0]
    for k in range(lo, hi):
        if ids[k] >= 0:
            if support:
                ids[k + n] = ids[k] + 1
            continue
        _record_sphere(st, sph, sites, centres, ids, k, k, 0)
        if support:
            _record_sphere(st, sph, sites, centres, ids, k, k + n, 1)


@kernel
def _record_sphere(st, sph, sites, centres, ids, k, row_k, layer):
    """Number window sphere ``row_k`` (of site ``k``, in ``layer``) and append it to the sphere records."""
    ids[row_k] = st.entry_spheres
    st.entry_spheres += 1
    st.n_drawn += 1
    if sph.shape[0] == 0:
        return
    row = sph[st.n_sph]
    row[SPH_SECTOR] = st.sector
    row[SPH_I] = sites[k, 0]
    row[SPH_J] = sites[k, 1]
    row[SPH_X] = centres[row_k, 0]
    row[SPH_Y] = centres[row_k, 1]
    row[SPH_Z] = centres[row_k, 2]
    row[SPH_LAYER] = layer
    st.n_sph += 1


@kernel
def drop_out_of_reach(st, x, z, keep, sites, centres, ids, grid):
    """Make room in a full window, or one that outgrew its grid: the spheres farther than ``keep`` [m]
    horizontally from (x, z) [m] leave it (their grid cells marked with their ids, so that an extension over their
    sites brings the same spheres back from the records), the others close up, in order. The contact spheres are
    within reach and stay (with their support spheres, rows k + sites.shape[0])."""
    mask = grid.shape[0] - 1
    support = _lattice.has_support(sites, centres)
    n = sites.shape[0]
    m = 0
    for k in range(st.n_sites):
        dx = centres[k, 0] - x
        dz = centres[k, 2] - z
        ci = sites[k, 0] & mask
        cj = sites[k, 1] & mask
        if dx * dx + dz * dz > keep * keep:
            if grid[ci, cj] == k:
                grid[ci, cj] = _bed.dropped_mark(ids[k])
            continue
        if m != k:
            sites[m, 0] = sites[k, 0]
            sites[m, 1] = sites[k, 1]
            for c in range(3):
                centres[m, c] = centres[k, c]
            ids[m] = ids[k]
            if support:
                for c in range(3):
                    centres[m + n, c] = centres[k + n, c]
                ids[m + n] = ids[k + n]
            st.contact_k = _moved(st.contact_k, k, m, n)
            st.contact_k2 = _moved(st.contact_k2, k, m, n)
        m += 1
    st.entry_dropped += st.n_sites - m
    st.n_dropped += st.n_sites - m
    st.n_sites = m
    # the kept sites at their new indices (over the marks of far sites that shared their cells)
    _lattice.grid_insert(grid, sites, 0, m)


@kernel
def _moved(index, k, m, n):
    """A window row ``index`` after window sphere k moved to row m (its support sphere from k + n to m + n)."""
    if index == k:
        return m
    if index == k + n:
        return m + n
    return index


@kernel
def open_sector(st, y, f0, rc, rng, cfg, fixed, base, sites, centres, ids, grid, sects, sph):
    """A new bed entry at the state ``y`` (derivative ``f0``): its sector drawn around the anticipated collision
    point (or the fixed bed), its row of the sector records opened. Returns False if a record buffer is full."""
    # constant-acceleration extrapolation of the path to the contact level of a sphere at y = 0
    tau = 0.0
    if y[1] > rc:
        tau = time_to_level(y[1] - rc, y[4], f0[4])
        if tau == math.inf:
            tau = 0.0
    x_c = y[0] + y[3] * tau + 0.5 * f0[3] * tau * tau
    z_c = y[2] + y[5] * tau + 0.5 * f0[5] * tau * tau
    # an entry that barely descends (lift near its weight) has its landing far ahead, and uncertain: the sector
    # goes no farther than a window's reach from the particle, which the path must cross first anyway
    far = math.sqrt((x_c - y[0]) ** 2 + (z_c - y[2]) ** 2) / st.window_radius
    if far > 1.0:
        x_c = y[0] + (x_c - y[0]) / far
        z_c = y[2] + (z_c - y[2]) / far
    if fixed.shape[0] > 0:
        ox = oz = theta = y0 = shx = shz = 0.0
        n_sites = fixed.shape[0]
        for k in range(n_sites):
            for i in range(3):
                centres[k, i] = fixed[k, i]
    else:
        ox, oz, theta, y0, shx, shz, n_sites = _bed.draw_into(rng, int(cfg[P_KIND]), cfg[P_DB], x_c, z_c,
                                                              cfg[P_Y0H], cfg[P_SIGMA], base, sites, centres, grid)
        if _lattice.has_support(sites, centres):
            _lattice.place_support(int(cfg[P_KIND]), cfg[P_DB], ox, oz, theta, y0 - cfg[P_SUPPORT], sites, centres,
                                   0, n_sites)
    st.ox = ox
    st.oz = oz
    st.theta = theta
    st.y0 = y0
    st.n_sites = n_sites
    st.cos_theta = math.cos(theta)
    st.sin_theta = math.sin(theta)
    st.fi = 0
    st.fj = 0
    for k in range(n_sites):
        ids[k] = -1
    keep = cfg[P_KEEP_ALL] != 0.0
    layers = 2 if _lattice.has_support(sites, centres) else 1
    if keep and (st.n_sect >= sects.shape[0] or st.n_sph + layers * n_sites > sph.shape[0]):
        return False
    sector = st.n_sect
    st.entry_row = sector if keep else 0
    row = sects[st.entry_row]
    row[SECT_T_ENTRY] = st.t
    row[SECT_CENTRE_X] = x_c
    row[SECT_CENTRE_Z] = z_c
    row[SECT_SHIFT_X] = shx
    row[SECT_SHIFT_Z] = shz
    row[SECT_ORIGIN_X] = ox
    row[SECT_ORIGIN_Z] = oz
    row[SECT_THETA] = theta
    row[SECT_Y0] = y0
    row[SECT_FIRST_SPHERE] = st.n_sph
    row[SECT_N_SPHERES] = n_sites
    row[SECT_EXTENSIONS] = 0
    row[SECT_COLLISIONS] = 0
    row[SECT_OUTCOME] = ENTRY_OPEN
    row[SECT_FOOTPRINT_I] = 0
    row[SECT_FOOTPRINT_J] = 0
    for i in range(9):
        row[SECT_X + i] = y[i]
        row[SECT_X_EXIT + i] = math.nan
    row[SECT_T_EXIT] = math.nan
    row[SECT_EDDY] = st.n_eddies - 1
    row[SECT_EDDY_END] = st.t_eddy
    row[SECT_EDDY_U] = st.turb_u
    row[SECT_EDDY_V] = st.turb_v
    row[SECT_EDDY_W] = st.turb_w
    st.sector = sector
    st.entry_spheres = 0
    record_spheres(st, sph, sites, centres, ids, 0, n_sites)
    st.n_sect += 1
    st.n_ext_entry = 0
    st.entry_coll = 0
    st.entry_dropped = 0
    st.anchor_coll = 0
    st.rattle_n = 0
    return True


@kernel(inline=True)
def extend_to_hold(st, x, z, radius, rng, cfg, base, sites, centres, ids, grid, cand, sph, sects):
    """Extend the current sector (paper: by the base's spheres, toward the missing site nearest to (x, z), the
    direction the particle is going) until it holds every lattice site within horizontal ``radius`` [m] of (x, z)
    [m]; its spheres there into ``cand``. A full window first drops the spheres out of the particle's reach
    (:func:`drop_out_of_reach`). Returns (n_cand, reason), with reason FAIL_NONE, or FAIL_EXTENSION_CAP /
    FAIL_BUFFER if the sector could not be extended (then the run fails)."""
    kind = int(cfg[P_KIND])
    d_b = cfg[P_DB]
    ox = st.ox
    oz = st.oz
    c = st.cos_theta
    s = st.sin_theta
    pu, pw = _lattice._to_turned_frame(d_b, ox, oz, c, s, x, z)
    first = int(sects[st.entry_row, SECT_FIRST_SPHERE])
    layers = 2 if _lattice.has_support(sites, centres) else 1
    n_ext = 0
    while True:
        n_cand, missing, mi, mj, stale = near_sites(kind, d_b, pu, pw, grid, sites, centres, x, z, radius, cand)
        if stale:
            # the window spans more than its grid: what lies beyond the particle's reach goes first (a window
            # within reach spans less than the grid, see salt_core.trajectory._bed_buffers)
            n_before = st.n_sites
            drop_out_of_reach(st, x, z, max(radius, st.window_radius), sites, centres, ids, grid)
            if st.n_sites < n_before:
                continue
        if not missing:
            return n_cand, FAIL_NONE
        if n_ext >= MAX_EXTENSIONS_AT_ONCE:
            return n_cand, FAIL_EXTENSION_CAP
        if st.n_sites + base.shape[0] > sites.shape[0]:
            drop_out_of_reach(st, x, z, max(radius, st.window_radius), sites, centres, ids, grid)
            if st.n_sites + base.shape[0] > sites.shape[0]:
                return n_cand, FAIL_BUFFER
            continue   # the candidates' window indices have changed
        if sph.shape[0] > 0 and st.n_sph + layers * base.shape[0] > sph.shape[0]:
            return n_cand, FAIL_BUFFER
        fx_c, fz_c = _lattice._site_xz_turned(kind, d_b, ox, oz, c, s, st.fi, st.fj)
        mx, mz = _lattice._site_xz_turned(kind, d_b, ox, oz, c, s, mi, mj)
        n_old = st.n_sites
        n_sites, fi, fj = _bed.extend_into(rng, kind, d_b, cfg[P_SIGMA], ox, oz, st.theta, st.y0, base, sites,
                                           centres, n_old, grid, st.fi, st.fj, mx - fx_c, mz - fz_c, ids, sph,
                                           first)
        if _lattice.has_support(sites, centres):
            _lattice.place_support(kind, d_b, ox, oz, st.theta, st.y0 - cfg[P_SUPPORT], sites, centres, n_old,
                                   n_sites)
        st.n_sites = n_sites
        st.fi = fi
        st.fj = fj
        record_spheres(st, sph, sites, centres, ids, n_old, n_sites)
        st.n_ext_entry += 1
        st.n_ext += 1
        n_ext += 1
        sects[st.entry_row, SECT_N_SPHERES] = st.entry_spheres
        sects[st.entry_row, SECT_EXTENSIONS] = st.n_ext_entry
        sects[st.entry_row, SECT_FOOTPRINT_I] = fi
        sects[st.entry_row, SECT_FOOTPRINT_J] = fj


@kernel(inline=True)
def step_candidates(st, y, Q, rc, rng, cfg, fixed, base, sites, centres, ids, grid, cand, sph, sects):
    """The spheres a step in the zone could touch, into ``cand``: those within R_c of the path, whose horizontal
    projection lies within half the chord plus the path's deviation from it of the chord's midpoint; the sector
    extended until it holds them all. Returns (n_cand, deviation [m], reason)."""
    deviation = chord_deviation(Q)
    bx = Q[0, 0] + Q[0, 1] + Q[0, 2] + Q[0, 3]
    bz = Q[2, 0] + Q[2, 1] + Q[2, 2] + Q[2, 3]
    mx = y[0] + 0.5 * bx
    mz = y[2] + 0.5 * bz
    radius = (rc + 0.5 * math.sqrt(bx * bx + bz * bz) + deviation) * (1.0 + 1e-9)
    if fixed.shape[0] > 0:
        return fixed_candidates(centres, st.n_sites, mx, mz, radius, cand), deviation, FAIL_NONE
    n_cand, reason = extend_to_hold(st, mx, mz, radius, rng, cfg, base, sites, centres, ids, grid, cand, sph,
                                    sects)
    return n_cand, deviation, reason


@kernel(inline=True)
def leave_zone(st, t_exit, state, sects, grid, sites, fixed, sph):
    """The particle leaves the zone at ``t_exit`` [s] in ``state``: its entry ends (the rest of the step is above
    every sphere) and the sector is dropped, with the grid's marks of the spheres its window had dropped."""
    account(st, t_exit, state[0])
    st.in_zone = False
    row = st.entry_row
    if fixed.shape[0] == 0:
        _lattice.grid_clear(grid, sites, st.n_sites)
        if st.entry_dropped > 0:
            clear_marks(grid, sph, int(sects[row, SECT_FIRST_SPHERE]), st.n_sph)
    sects[row, SECT_OUTCOME] = ENTRY_LEFT
    sects[row, SECT_COLLISIONS] = st.entry_coll
    sects[row, SECT_T_EXIT] = t_exit
    for i in range(9):
        sects[row, SECT_X_EXIT + i] = state[i]
    if st.entry_coll > 0:
        st.left_zone = True


@kernel
def clear_marks(grid, sph, first, n):
    """Empty the grid cells that mark dropped spheres: those of the sphere records first..n-1, or (records not
    kept) the whole grid."""
    if sph.shape[0] == 0:
        for i in range(grid.shape[0]):
            for j in range(grid.shape[1]):
                if grid[i, j] <= -2:
                    grid[i, j] = -1
        return
    mask = grid.shape[0] - 1
    for row in range(first, n):
        ci = int(sph[row, SPH_I]) & mask
        cj = int(sph[row, SPH_J]) & mask
        if grid[ci, cj] <= -2:
            grid[ci, cj] = -1


@kernel
def close_entry(st, sects, outcome):
    """The current entry ends with ``outcome`` (an ENTRY_* code)."""
    sects[st.entry_row, SECT_OUTCOME] = outcome
    sects[st.entry_row, SECT_COLLISIONS] = st.entry_coll
