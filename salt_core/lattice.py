"""The bed lattices: hexagonal and cubic site geometry in a shifted, turned frame, and the hash grid of a sector.

Sites (i, j) of a lattice of spacing d_b lie at u = d_b (i + j/2), w = d_b a j for the hexagonal lattice (a = sqrt(3)/2,
the paper's cell d_b x a d_b) and at u = d_b i, w = d_b j for the cubic one (Sekine & Kikkawa 1992), in a frame of
origin (ox, oz) turned by theta about the vertical. The hash grid holds a sector's sites for lookup by index, so a
step's candidate spheres are found without a scan. Kernels only (:mod:`salt_core._jit`); :mod:`salt_core.bed` draws
and extends sectors on these lattices.
"""

import numpy as np

from salt_core._jit import kernel

HEXAGONAL = 0
CUBIC = 1
BED_KINDS = {"hexagonal": HEXAGONAL, "cubic": CUBIC}

# Row spacing of the hexagonal lattice, in units of d_b (the paper's a = sqrt(3)/2).
_HEX_A = np.sqrt(3.0) / 2.0
_TWO_PI = 2.0 * np.pi
# Truncation of the sphere-level normal law, in standard deviations (paper step 5).
LEVEL_TRUNCATION = 3.0
# Lattice directions as index steps, counter-clockwise from e1 (see lattice_steps)
_HEX_STEPS = np.array([[1, 0], [0, 1], [-1, 1], [-1, 0], [0, -1], [1, -1]], dtype=np.int64)
_CUBIC_STEPS = np.array([[1, 0], [0, 1], [-1, 0], [0, -1]], dtype=np.int64)
# Side of the hash grid of a sector's sites: site (i, j) sits in cell (i mod G, j mod G), G = grid.shape[0] a power of
# 2 (then i & (G - 1) is Python's i % G for every int, negative ones too); GRID is the smallest (grid_side).
GRID = 64


# ----------------------------------------------------------------------------------------------------------------
# Lattice geometry
# ----------------------------------------------------------------------------------------------------------------


@kernel
def _ring_of(kind, i, j):
    """Ring number of lattice index (i, j): hexagonal max(|i|, |j|, |i+j|), cubic max(|i|, |j|)."""
    r = max(abs(i), abs(j))
    if kind == HEXAGONAL:
        r = max(r, abs(i + j))
    return r


@kernel(allocates=True)
def base_sites(kind, rings):
    """Lattice indices of the base hexagon (hexagonal) or square (cubic) of a sector.

    Parameters
    ----------
    kind : int
        ``HEXAGONAL`` or ``CUBIC``.
    rings : int
        Number of rings around the centre site (>= 0; the paper's sector is ``rings=2``).

    Returns
    -------
    sites : ndarray of int64, shape (n, 2)
        ``(i, j)`` per site, the centre first, then ring by ring (within a ring by increasing ``i``, then ``j``).
        Hexagonal: all ``max(|i|, |j|, |i+j|) <= rings``, ``n = 1 + 3 rings (rings + 1)`` (19 for 2 rings).
        Cubic: all ``max(|i|, |j|) <= rings``, ``n = (2 rings + 1)**2`` (25 for 2 rings).
    """
    if kind == HEXAGONAL:
        n = 1 + 3 * rings * (rings + 1)
    else:
        n = (2 * rings + 1) * (2 * rings + 1)
    out = np.empty((n, 2), dtype=np.int64)
    k = 0
    for r in range(rings + 1):
        for i in range(-r, r + 1):
            for j in range(-r, r + 1):
                if _ring_of(kind, i, j) == r:
                    out[k, 0] = i
                    out[k, 1] = j
                    k += 1
    return out


@kernel
def _lattice_uw(kind, i, j):
    """Unrotated in-plane offset (u, w) of lattice index (i, j), in units of d_b."""
    if kind == HEXAGONAL:
        return i + 0.5 * j, _HEX_A * j
    return 1.0 * i, 1.0 * j


@kernel
def site_xz(kind, d_b, ox, oz, theta, i, j):
    """Centre (x, z) of lattice site (i, j) of a sector frame.

    Parameters
    ----------
    kind : int
        ``HEXAGONAL`` or ``CUBIC``.
    d_b : float
        Bed-sphere diameter = lattice spacing [m].
    ox, oz : float
        Frame origin, the centre of site (0, 0) [m].
    theta : float
        Lattice rotation [rad], ``R(theta) = [[cos, -sin], [sin, cos]]`` acting on (x, z).
    i, j : int
        Lattice index.

    Returns
    -------
    x, z : float
        Site centre [m].
    """
    return _site_xz_turned(kind, d_b, ox, oz, np.cos(theta), np.sin(theta), i, j)


@kernel
def _site_xz_turned(kind, d_b, ox, oz, c, s, i, j):
    """:func:`site_xz` with the rotation's cosine and sine given (loops over sites compute them once)."""
    u, w = _lattice_uw(kind, i, j)
    return ox + d_b * (c * u - s * w), oz + d_b * (s * u + c * w)


@kernel
def _to_lattice_frame(d_b, ox, oz, theta, x, z):
    """Point (x, z) [m] as the unrotated offset (u, w) from the origin, in units of d_b (inverse of site_xz)."""
    return _to_turned_frame(d_b, ox, oz, np.cos(theta), np.sin(theta), x, z)


@kernel
def _to_turned_frame(d_b, ox, oz, c, s, x, z):
    """:func:`_to_lattice_frame` with the rotation's cosine and sine given (a loop that asks often computes them
    once per sector)."""
    dx = (x - ox) / d_b
    dz = (z - oz) / d_b
    return c * dx + s * dz, -s * dx + c * dz


@kernel
def lattice_rows(kind, pw, r):
    """(j_lo, j_hi): the lattice rows that can hold a site within ``r`` of a point whose unrotated lattice-frame
    coordinate (see :func:`_to_lattice_frame`) is ``pw``; ``r`` and ``pw`` in units of d_b. Slightly generous, so
    that round-off never drops a site on the circle."""
    a = _HEX_A if kind == HEXAGONAL else 1.0
    return int(np.ceil((pw - r) / a - 1e-9)), int(np.floor((pw + r) / a + 1e-9))


@kernel
def row_span(kind, j, pu, pw, r):
    """(i_lo, i_hi): the sites (i, j) of row ``j`` within ``r`` of the point (pu, pw) (lattice frame, units of
    d_b); empty (i_lo > i_hi) if there are none. Slightly generous, as :func:`lattice_rows`."""
    shift, w = _lattice_uw(kind, 0, j)
    h2 = r * r - (w - pw) * (w - pw)
    if h2 < 0.0:
        return 1, 0
    half = np.sqrt(h2) + 1e-9
    return int(np.ceil(pu - half - shift)), int(np.floor(pu + half - shift))


@kernel
def nearest_site(kind, d_b, ox, oz, theta, x, z):
    """Lattice index of the site whose centre is nearest to the point (x, z).

    The lattice coordinates of the point are rounded and the 3 x 3 block of indices around the rounded value is
    searched exactly (the nearest site is always among the corners of the lattice cell containing the point).

    Parameters
    ----------
    kind, d_b, ox, oz, theta
        Sector frame, as in :func:`site_xz`.
    x, z : float
        Point [m].

    Returns
    -------
    i, j : int
        Index of the nearest site (ties go to the first in the search order, lower ``i`` then lower ``j``).
    """
    u, w = _to_lattice_frame(d_b, ox, oz, theta, x, z)
    if kind == HEXAGONAL:
        b = w / _HEX_A
        a = u - 0.5 * b
    else:
        a = u
        b = w
    i0 = int(np.floor(a + 0.5))
    j0 = int(np.floor(b + 0.5))
    best_i = i0
    best_j = j0
    best = np.inf
    for di in range(-1, 2):
        for dj in range(-1, 2):
            su, sw = _lattice_uw(kind, i0 + di, j0 + dj)
            d2 = (su - u) * (su - u) + (sw - w) * (sw - w)
            if d2 < best:
                best = d2
                best_i = i0 + di
                best_j = j0 + dj
    return best_i, best_j


@kernel(allocates=True)
def lattice_steps(kind):
    """Lattice directions as index steps (di, dj).

    Parameters
    ----------
    kind : int
        ``HEXAGONAL`` or ``CUBIC``.

    Returns
    -------
    steps : ndarray of int64, shape (6, 2) hexagonal or (4, 2) cubic
        Hexagonal: ``e1, e2, e2-e1, -e1, -e2, e1-e2`` (unrotated angles 0, 60, ..., 300 deg).
        Cubic: ``e1, e2, -e1, -e2`` (0, 90, 180, 270 deg).
    """
    n = _n_directions(kind)
    out = np.empty((n, 2), dtype=np.int64)
    for k in range(n):
        out[k, 0], out[k, 1] = lattice_step(kind, k)
    return out


@kernel
def _n_directions(kind):
    """Number of lattice directions: 6 hexagonal, 4 cubic."""
    return 6 if kind == HEXAGONAL else 4


@kernel
def lattice_step(kind, k):
    """Index step (di, dj) of lattice direction ``k`` (row ``k`` of :func:`lattice_steps`)."""
    if kind == HEXAGONAL:
        return _HEX_STEPS[k, 0], _HEX_STEPS[k, 1]
    return _CUBIC_STEPS[k, 0], _CUBIC_STEPS[k, 1]


@kernel(allocates=True)
def lattice_directions(kind):
    """Unit lattice vectors (unrotated, in the x–z plane), in the order of :func:`lattice_steps`.

    Parameters
    ----------
    kind : int
        ``HEXAGONAL`` or ``CUBIC``.

    Returns
    -------
    directions : ndarray of float64, shape (6, 2) hexagonal or (4, 2) cubic
        ``(u, w)`` per direction, unit length (the offset of the neighbour one step away, in units of d_b).
    """
    n = _n_directions(kind)
    out = np.empty((n, 2), dtype=np.float64)
    for k in range(n):
        di, dj = lattice_step(kind, k)
        out[k, 0], out[k, 1] = _lattice_uw(kind, di, dj)
    return out


@kernel
def nearest_direction(kind, theta, vx, vz):
    """Index of the (rotated) lattice direction most nearly along the horizontal velocity.

    Parameters
    ----------
    kind : int
        ``HEXAGONAL`` or ``CUBIC``.
    theta : float
        Lattice rotation [rad].
    vx, vz : float
        Horizontal velocity [m/s] (any horizontal vector; only its direction matters).

    Returns
    -------
    k : int
        Row of :func:`lattice_steps` with the largest dot product with ``(vx, vz)``; ties (and a zero velocity) go
        to the lowest index.
    """
    # Turn the velocity into the lattice frame instead of turning every direction.
    c = np.cos(theta)
    s = np.sin(theta)
    vu = c * vx + s * vz
    vw = -s * vx + c * vz
    best_k = 0
    best = -np.inf
    for k in range(_n_directions(kind)):
        di, dj = lattice_step(kind, k)
        du, dw = _lattice_uw(kind, di, dj)
        dot = du * vu + dw * vw
        if dot > best:
            best = dot
            best_k = k
    return best_k


@kernel(allocates=True)
def sites_near(kind, d_b, ox, oz, theta, x, z, radius):
    """All lattice indices whose site centre lies within horizontal distance ``radius`` of (x, z).

    Exhaustive over the index box that can contain such sites (whether or not the sector holds them).

    Parameters
    ----------
    kind, d_b, ox, oz, theta
        Sector frame, as in :func:`site_xz`.
    x, z : float
        Point [m].
    radius : float
        Horizontal distance [m] (inclusive); a negative radius gives no sites.

    Returns
    -------
    sites : ndarray of int64, shape (k, 2)
        Ordered by ``j``, then ``i``.
    """
    u, w = _to_lattice_frame(d_b, ox, oz, theta, x, z)
    rr = radius / d_b
    if kind == HEXAGONAL:
        row = _HEX_A
        skew = 0.5
    else:
        row = 1.0
        skew = 0.0
    # One index of margin on every side, so rounding can never drop a site on the circle.
    j_lo = int(np.floor((w - rr) / row)) - 1
    j_hi = int(np.ceil((w + rr) / row)) + 1
    ni = int(np.ceil(2.0 * rr)) + 4
    nj = j_hi - j_lo + 1
    if nj < 1 or rr < 0.0:
        return np.empty((0, 2), dtype=np.int64)
    out = np.empty((nj * ni, 2), dtype=np.int64)
    r2 = radius * radius
    c = np.cos(theta)
    s = np.sin(theta)
    k = 0
    for j in range(j_lo, j_hi + 1):
        i_lo = int(np.floor(u - rr - skew * j)) - 1
        for i in range(i_lo, i_lo + ni):
            sx, sz = _site_xz_turned(kind, d_b, ox, oz, c, s, i, j)
            if (sx - x) * (sx - x) + (sz - z) * (sz - z) <= r2:
                out[k, 0] = i
                out[k, 1] = j
                k += 1
    return out[:k].copy()


@kernel
def site_index(sites, i, j):
    """Row of ``sites`` holding lattice index (i, j), or -1.

    Parameters
    ----------
    sites : ndarray of int64, shape (n, 2)
    i, j : int

    Returns
    -------
    k : int
        Sphere index, -1 when absent.
    """
    for k in range(sites.shape[0]):
        if sites[k, 0] == i and sites[k, 1] == j:
            return k
    return -1


@kernel(allocates=True)
def sites_cover(kind, d_b, ox, oz, theta, sites, x, z, radius):
    """Whether every lattice site within ``radius`` of (x, z) is present in ``sites``.

    With ``radius = (d_s + d_b)/2`` this says that the sector holds every sphere the particle at (x, z) could touch.

    Parameters
    ----------
    kind, d_b, ox, oz, theta
        Sector frame, as in :func:`site_xz`.
    sites : ndarray of int64, shape (n, 2)
        The sector's sites.
    x, z : float
        Point [m].
    radius : float
        Horizontal distance [m].

    Returns
    -------
    covered : bool
    """
    near = sites_near(kind, d_b, ox, oz, theta, x, z, radius)
    for k in range(near.shape[0]):
        if site_index(sites, near[k, 0], near[k, 1]) < 0:
            return False
    return True


@kernel(allocates=True)
def site_centres(kind, d_b, ox, oz, theta, sites, levels):
    """Sphere centres of the given sites.

    Parameters
    ----------
    kind, d_b, ox, oz, theta
        Sector frame, as in :func:`site_xz`.
    sites : ndarray of int64, shape (n, 2)
    levels : ndarray of float64, shape (n,)
        Centre levels y [m].

    Returns
    -------
    centres : ndarray of float64, shape (n, 3)
        ``(x, y, z)`` per sphere [m].
    """
    n = sites.shape[0]
    out = np.empty((n, 3), dtype=np.float64)
    for k in range(n):
        out[k, 1] = levels[k]
    _place_sites(kind, d_b, ox, oz, theta, sites, out, 0, n)
    return out


@kernel
def _place_sites(kind, d_b, ox, oz, theta, sites, centres, lo, hi):
    """The horizontal centres (x, z) of sites ``lo..hi-1`` into ``centres[:, 0]`` and ``centres[:, 2]``."""
    c = np.cos(theta)
    s = np.sin(theta)
    for k in range(lo, hi):
        centres[k, 0], centres[k, 2] = _site_xz_turned(kind, d_b, ox, oz, c, s, sites[k, 0], sites[k, 1])


# ----------------------------------------------------------------------------------------------------------------
# The support layer: the same lattice one layer down, under the hollows of the random layer
# ----------------------------------------------------------------------------------------------------------------


@kernel
def support_offset(kind):
    """In-plane offset (u, w) [d_b] of the support sphere of site (i, j) from that site, and the depth [d_b] at
    which it touches the level spheres above it: the centroid of the hollow between sites (i, j), (i+1, j) and
    (i, j+1) (hexagonal, a close-packed second layer), or of the square (i..i+1, j..j+1) (cubic, its pores under
    the sites above)."""
    if kind == HEXAGONAL:
        return 0.5, _HEX_A / 3.0, np.sqrt(2.0 / 3.0)
    return 0.5, 0.5, np.sqrt(0.5)


@kernel
def support_reach(kind):
    """Horizontal distance [d_b] of a support sphere from its site (a search for spheres near a point looks that
    much farther for their sites)."""
    du, dw, _ = support_offset(kind)
    return np.sqrt(du * du + dw * dw)


@kernel
def place_support(kind, d_b, ox, oz, theta, y_support, sites, centres, lo, hi):
    """The support spheres of sites ``lo..hi-1`` into rows ``lo + n..hi - 1 + n`` of ``centres``, n =
    ``sites.shape[0]`` (a window with a support layer holds twice the rows of its sites), at level ``y_support``
    [m]."""
    c = np.cos(theta)
    s = np.sin(theta)
    n = sites.shape[0]
    for k in range(lo, hi):
        centres[k + n, 0], centres[k + n, 2] = _support_xz_turned(kind, d_b, ox, oz, c, s, sites[k, 0], sites[k, 1])
        centres[k + n, 1] = y_support


@kernel
def support_xz(kind, d_b, ox, oz, theta, i, j):
    """Centre (x, z) [m] of the support sphere of site (i, j) of a sector frame (as :func:`site_xz`)."""
    return _support_xz_turned(kind, d_b, ox, oz, np.cos(theta), np.sin(theta), i, j)


@kernel
def _support_xz_turned(kind, d_b, ox, oz, c, s, i, j):
    du, dw, _ = support_offset(kind)
    u, w = _lattice_uw(kind, i, j)
    u += du
    w += dw
    return ox + d_b * (c * u - s * w), oz + d_b * (s * u + c * w)


@kernel
def has_support(sites, centres):
    """Whether a window's buffers hold a support layer (twice the rows of its sites in ``centres``)."""
    return centres.shape[0] >= 2 * sites.shape[0] and sites.shape[0] > 0


# ----------------------------------------------------------------------------------------------------------------
# The hash grid of a sector's sites
# ----------------------------------------------------------------------------------------------------------------


@kernel
def grid_probe(grid, sites, i, j):
    """Site (i, j) in the hash grid (G x G int64, -1 for empty, <= -2 a dropped site's mark; see
    :func:`grid_side`): (its sphere index or -1, stale), stale True when its cell holds another site, one a
    multiple of G lattice steps away (a cell holds the site inserted last)."""
    mask = grid.shape[0] - 1
    k = grid[i & mask, j & mask]
    if k < 0:
        return -1, False
    if sites[k, 0] == i and sites[k, 1] == j:
        return k, False
    return -1, True


@kernel
def grid_lookup(grid, sites, i, j):
    """Sphere index of site (i, j) from the hash grid, or -1 (:func:`grid_probe`).

    A site whose cell was taken by one G lattice steps away is not found: exact for sites within G/2 steps of each
    other (a particle's reach). :func:`_holds_site` is exact everywhere."""
    return grid_probe(grid, sites, i, j)[0]


@kernel
def _holds_site(grid, sites, n, i, j):
    """Whether sites[:n] hold (i, j): the grid decides unless the cell holds another site, then a scan does."""
    k, stale = grid_probe(grid, sites, i, j)
    if not stale:
        return k >= 0
    for m in range(n):
        if sites[m, 0] == i and sites[m, 1] == j:
            return True
    return False


@kernel
def grid_side(reach):
    """Side of a hash grid whose lookups are exact within ``reach`` lattice steps of a point (sites up to 2 reach
    apart must not share a cell): the smallest power of 2 >= max(GRID, 2 reach + 4)."""
    side = GRID
    while side < 2.0 * reach + 4.0:
        side *= 2
    return side


@kernel
def grid_insert(grid, sites, lo, hi):
    """Enter sites ``lo..hi-1`` into the hash grid."""
    mask = grid.shape[0] - 1
    for k in range(lo, hi):
        grid[sites[k, 0] & mask, sites[k, 1] & mask] = k


@kernel
def grid_clear(grid, sites, n):
    """Empty the cells of sites[:n] (the grid is then all -1 again, at the cost of n, not GRID^2)."""
    mask = grid.shape[0] - 1
    for k in range(n):
        grid[sites[k, 0] & mask, sites[k, 1] & mask] = -1
