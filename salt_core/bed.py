"""Bed sectors: the random rough bed of fixed spheres that a saltating sphere collides with.

The bed model is Kharlamova, Kharlamov, Chára & Vlasák, "Modelling of bed in process of particle saltation in
channel" (the reference paper of docs/model.md), with Sekine & Kikkawa's (1992) cubic packing as a second bed type. A
*sector* is a small patch of bed built only where the particle is about to collide (docs/model.md §1):

1. its centre is the anticipated collision point ``(x_c, z_c)``;
2. around it, 19 spheres of diameter ``d_b`` on a hexagonal lattice in x–z (centre, ring of 6, ring of 12);
   ``rings`` generalises the 2 rings of the paper;
3. the lattice is shifted uniformly within one lattice cell and turned by a uniform angle about the vertical;
4. the sector level ``y0 ~ U(-0.2 d_b, 0.2 d_b)``;
5. each sphere level ``y ~ N(y0, sigma^2)`` truncated to ``[y0 - 3 sigma, y0 + 3 sigma]``.

When the particle leaves the footprint while still in the bed zone, the sector is *extended*: the base hexagon
(square for the cubic bed) is moved by two lattice steps along the lattice direction nearest to the horizontal
velocity, and the sites it adds (10 for ``rings=2``) get spheres. Old spheres keep their indices.

Conventions
-----------
x streamwise, y vertical up, z lateral; SI units (m, rad). A lattice index ``(i, j)`` is the unrotated in-plane
offset ``i*e1 + j*e2`` in units of ``d_b``:

- hexagonal: ``e1 = (1, 0)``, ``e2 = (1/2, sqrt(3)/2)``; neighbour distance ``d_b``, cell ``d_b x (sqrt(3)/2) d_b``;
- cubic (Sekine & Kikkawa 1992): ``e1 = (1, 0)``, ``e2 = (0, 1)``; cell ``d_b x d_b``.

A sector frame is ``(ox, oz, theta)`` plus ``y0`` and ``d_b``. Site ``(i, j)`` has its centre at

    (x, z) = (ox, oz) + d_b * R(theta) @ (u, w),      R(theta) = [[cos theta, -sin theta], [sin theta, cos theta]]

with ``(u, w) = i*e1 + j*e2``. So ``theta`` turns the lattice from +x towards +z (counter-clockwise in a plot with
x to the right and z up; seen from +y in the right-handed frame this is a clockwise turn, i.e. a rotation by
``-theta`` about +y). The sign is immaterial for the statistics, since ``theta`` is uniform on ``[0, 2 pi)``.

The shift (paper step 3)
------------------------
The paper shifts the sector centre "in the rectangle ``(1 x sqrt(3)/2) d_b``" so that "there is uniform probability
to find a bed particle in any point of the x–z plane". That holds only if the rectangle is a cell *of the rotated
lattice*: the shift is drawn in the lattice frame, ``(su, sw)`` uniform in ``[-1/2, 1/2) x [-c/2, c/2)`` (times
``d_b``; ``c = sqrt(3)/2`` hexagonal, ``1`` cubic), and turned with the lattice, ``(shift_x, shift_z) = d_b R(theta)
(su, sw)``. A shift drawn in the global, unturned rectangle and then turned about the shifted centre makes the
sphere-centre density near the collision point vary by about +-30 % (tested in ``tests/test_bed.py``).

Random draws
------------
All randomness comes from one ``numpy.random.Generator`` argument ``rng``, in a fixed order:

- :func:`draw_frame`: four ``rng.random()`` calls, in this order: ``su``, ``sw``, ``theta``, ``y0`` (always four,
  even when ``y0_half_range`` is 0, so the stream never depends on the parameter values);
- :func:`draw_levels`: for each sphere in index order, ``rng.standard_normal()`` until ``|g| <= 3``; nothing is
  drawn when ``sigma == 0``;
- :func:`draw_sector` = :func:`draw_frame`, then :func:`draw_levels` for the sites in :func:`base_sites` order;
- :func:`extend_arrays` = :func:`draw_levels` for the new sites, in the order of the moved :func:`base_sites`.

The saltation loop builds and extends sectors in place (:func:`draw_into`, :func:`extend_into`): into buffers it
allocated once, with a hash grid of the sites (:func:`grid_insert`, :func:`grid_lookup`), so a bed entry allocates
nothing. :func:`draw_sector` and :func:`extend_arrays` are the same kernels returning new arrays.

The kernels (decorated with :func:`salt_core._jit.kernel`) take only floats, ints, arrays and the generator, run
compiled (numba) or as plain Python, and give the same numbers both ways. The Python-level functions
(:func:`build_sector`, :func:`extend_sector`, :func:`bed_zone`) validate their arguments and wrap the kernels.
"""

from dataclasses import dataclass

import numpy as np

from salt_core._jit import kernel
from salt_core.layouts import N_SPH, SPH_I, SPH_J, SPH_Y
# the lattice API, re-exported: salt_core.bed is the bed API
from salt_core.lattice import (  # noqa: F401
    HEXAGONAL, CUBIC, BED_KINDS, _HEX_A, _TWO_PI, LEVEL_TRUNCATION, GRID, base_sites, _lattice_uw, site_xz,
    lattice_rows, row_span, nearest_site, lattice_steps, lattice_step, lattice_directions, nearest_direction,
    sites_near, site_index, sites_cover, site_centres, _place_sites, grid_lookup, _holds_site, grid_side,
    grid_insert, grid_clear, support_offset, place_support)

__all__ = [
    "HEXAGONAL",
    "CUBIC",
    "BED_KINDS",
    "base_sites",
    "site_xz",
    "nearest_site",
    "draw_frame",
    "draw_levels",
    "lattice_directions",
    "lattice_steps",
    "nearest_direction",
    "grid_insert",
    "grid_clear",
    "grid_lookup",
    "draw_into",
    "extend_into",
    "sites_near",
    "site_index",
    "sites_cover",
    "site_centres",
    "draw_sector",
    "extend_arrays",
    "Sector",
    "build_sector",
    "extend_sector",
    "bed_zone",
    "paper_bed_zone",
    "support_depth",
]



# ----------------------------------------------------------------------------------------------------------------
# Random draws
# ----------------------------------------------------------------------------------------------------------------


@kernel
def draw_frame(rng, kind, d_b, x_c, z_c, y0_half_range):
    """Draw a sector frame around the anticipated collision point (paper steps 1, 3, 4).

    Draws, in this order, four ``rng.random()`` numbers ``r1..r4``:

    - shift in the lattice frame ``su = d_b (r1 - 1/2)`` in ``[-d_b/2, d_b/2)``, ``sw = c d_b (r2 - 1/2)`` in
      ``[-c d_b/2, c d_b/2)`` with ``c = sqrt(3)/2`` (hexagonal) or 1 (cubic): uniform over one lattice cell;
    - ``theta = 2 pi r3`` in ``[0, 2 pi)``;
    - ``y0 = y0_half_range (2 r4 - 1)`` in ``[-y0_half_range, y0_half_range)``.

    The shift is turned with the lattice, ``(shift_x, shift_z) = R(theta) (su, sw)``: this is what makes the
    sphere-centre density uniform over x–z (see the module notes).

    Parameters
    ----------
    rng : numpy.random.Generator
    kind : int
        ``HEXAGONAL`` or ``CUBIC``.
    d_b : float
        Bed-sphere diameter [m].
    x_c, z_c : float
        Anticipated collision point, the sector centre before the shift [m].
    y0_half_range : float
        Half-width of the sector-level range [m] (the paper: ``0.2 d_b``).

    Returns
    -------
    ox, oz : float
        Frame origin ``(x_c + shift_x, z_c + shift_z)``, the centre of site (0, 0) [m].
    theta : float
        Lattice rotation [rad].
    y0 : float
        Sector level [m].
    shift_x, shift_z : float
        The shift in global x–z components [m].
    """
    if kind == HEXAGONAL:
        cell = _HEX_A
    else:
        cell = 1.0
    su = d_b * (rng.random() - 0.5)
    sw = cell * d_b * (rng.random() - 0.5)
    theta = _TWO_PI * rng.random()
    if theta >= _TWO_PI:  # cannot happen in float64, kept so that [0, 2 pi) holds by construction
        theta = 0.0
    y0 = y0_half_range * (2.0 * rng.random() - 1.0)
    c = np.cos(theta)
    s = np.sin(theta)
    shift_x = c * su - s * sw
    shift_z = s * su + c * sw
    return x_c + shift_x, z_c + shift_z, theta, y0, shift_x, shift_z


@kernel
def draw_levels(rng, y0, sigma, out):
    """Fill ``out`` with centre levels ``y ~ N(y0, sigma^2)`` truncated to ``[y0 - 3 sigma, y0 + 3 sigma]``.

    Rejection sampling: for each element in order, ``g = rng.standard_normal()`` until ``|g| <= 3``, then
    ``y = y0 + sigma g`` (acceptance 99.73 %). ``sigma == 0`` fills ``y0`` and draws nothing.

    Parameters
    ----------
    rng : numpy.random.Generator
    y0 : float
        Sector level [m].
    sigma : float
        Standard deviation of the untruncated law [m], >= 0.
    out : ndarray of float64, shape (n,)
        Filled in place [m].
    """
    for k in range(out.shape[0]):
        out[k] = _draw_level(rng, y0, sigma)


@kernel
def _draw_level(rng, y0, sigma):
    """One level of :func:`draw_levels` [m]."""
    if sigma == 0.0:
        return y0
    g = rng.standard_normal()
    while abs(g) > LEVEL_TRUNCATION:
        g = rng.standard_normal()
    return y0 + sigma * g


@kernel(allocates=True)
def draw_sector(rng, kind, d_b, sigma, x_c, z_c, rings, y0_half_range):
    """Draw a whole sector (paper steps 1–5) as arrays: :func:`draw_frame`, then :func:`draw_levels`.

    Parameters
    ----------
    rng : numpy.random.Generator
    kind : int
        ``HEXAGONAL`` or ``CUBIC``.
    d_b : float
        Bed-sphere diameter [m].
    sigma : float
        Standard deviation of the sphere levels [m].
    x_c, z_c : float
        Anticipated collision point [m].
    rings : int
        Rings of the base hexagon (square).
    y0_half_range : float
        Half-width of the sector-level range [m].

    Returns
    -------
    ox, oz, theta, y0, shift_x, shift_z : float
        As returned by :func:`draw_frame`.
    sites : ndarray of int64, shape (n, 2)
        :func:`base_sites`; the footprint centre is (0, 0).
    centres : ndarray of float64, shape (n, 3)
        ``(x, y, z)`` per sphere [m].
    """
    base = base_sites(kind, rings)
    sites = np.empty_like(base)
    centres = np.empty((base.shape[0], 3), dtype=np.float64)
    grid = -np.ones((GRID, GRID), dtype=np.int64)
    ox, oz, theta, y0, shift_x, shift_z, n = draw_into(rng, kind, d_b, x_c, z_c, y0_half_range, sigma, base, sites,
                                                      centres, grid)
    return ox, oz, theta, y0, shift_x, shift_z, sites, centres


@kernel
def draw_into(rng, kind, d_b, x_c, z_c, y0_half_range, sigma, base, sites, centres, grid):
    """:func:`draw_sector` into buffers: the sites ``base`` (:func:`base_sites`) and their spheres into the first
    rows of ``sites`` and ``centres``, entered into the empty hash ``grid``. Returns the frame (as
    :func:`draw_frame`) and the sphere count."""
    ox, oz, theta, y0, shift_x, shift_z = draw_frame(rng, kind, d_b, x_c, z_c, y0_half_range)
    n = base.shape[0]
    for k in range(n):
        sites[k, 0] = base[k, 0]
        sites[k, 1] = base[k, 1]
        centres[k, 1] = _draw_level(rng, y0, sigma)
    _place_sites(kind, d_b, ox, oz, theta, sites, centres, 0, n)
    grid_insert(grid, sites, 0, n)
    return ox, oz, theta, y0, shift_x, shift_z, n


@kernel(allocates=True)
def extend_arrays(rng, kind, d_b, sigma, ox, oz, theta, y0, rings, sites, centres, fi, fj, vx, vz):
    """Extend a sector along the lattice direction nearest to the horizontal velocity.

    The footprint centre moves two lattice steps; the sites of the moved base hexagon (square) that the sector does
    not hold yet are appended, with levels drawn for them only. Old rows are unchanged (sphere indices stay valid).
    Moving back over ground already covered appends nothing.

    Parameters
    ----------
    rng : numpy.random.Generator
    kind, d_b, ox, oz, theta
        Sector frame, as in :func:`site_xz`.
    sigma : float
        Standard deviation of the sphere levels [m].
    y0 : float
        Sector level [m].
    rings : int
        Rings of the base hexagon (square).
    sites : ndarray of int64, shape (n, 2)
    centres : ndarray of float64, shape (n, 3)
    fi, fj : int
        Current footprint centre (lattice index).
    vx, vz : float
        Horizontal velocity [m/s].

    Returns
    -------
    sites : ndarray of int64, shape (n + k, 2)
    centres : ndarray of float64, shape (n + k, 3)
    fi, fj : int
        New footprint centre.
    """
    base = base_sites(kind, rings)
    n = sites.shape[0]
    out_sites = np.empty((n + base.shape[0], 2), dtype=np.int64)
    out_centres = np.empty((n + base.shape[0], 3), dtype=np.float64)
    out_sites[:n] = sites
    out_centres[:n] = centres
    grid = -np.ones((GRID, GRID), dtype=np.int64)
    grid_insert(grid, out_sites, 0, n)
    m, fi, fj = extend_into(rng, kind, d_b, sigma, ox, oz, theta, y0, base, out_sites, out_centres, n, grid, fi, fj,
                            vx, vz, np.empty(n + base.shape[0], dtype=np.int64), np.empty((0, N_SPH)), 0)
    return out_sites[:m].copy(), out_centres[:m].copy(), fi, fj


@kernel
def extend_into(rng, kind, d_b, sigma, ox, oz, theta, y0, base, sites, centres, n, grid, fi, fj, vx, vz, ids, kept,
                first):
    """:func:`extend_arrays` in place: the new sites and spheres go to rows n.. of ``sites`` and ``centres`` (which
    must have room for ``base.shape[0]`` more) and into the hash ``grid`` of sites[:n]. Returns the new sphere
    count and footprint centre (count, fi, fj).

    A site whose grid cell marks it as dropped from a window (:func:`dropped_mark`) gets its sphere back from the
    records ``kept`` (rows ``first + id``, the layout of :data:`salt_core.layouts.SPHERE`) and ``ids[k]`` its id;
    a new site gets a drawn level and ``ids[k] = -1`` (the caller numbers it)."""
    di, dj = lattice_step(kind, nearest_direction(kind, theta, vx, vz))
    ni = fi + 2 * di
    nj = fj + 2 * dj
    m = n
    for b in range(base.shape[0]):
        i = base[b, 0] + ni
        j = base[b, 1] + nj
        if not _holds_site(grid, sites, n, i, j):
            sites[m, 0] = i
            sites[m, 1] = j
            m += 1
    mask = grid.shape[0] - 1
    for k in range(n, m):
        row = first + dropped_id(grid[sites[k, 0] & mask, sites[k, 1] & mask])
        if (row >= first and row < kept.shape[0] and kept[row, SPH_I] == sites[k, 0]
                and kept[row, SPH_J] == sites[k, 1]):
            ids[k] = row - first
            centres[k, 1] = kept[row, SPH_Y]
        else:
            ids[k] = -1
            centres[k, 1] = _draw_level(rng, y0, sigma)
    _place_sites(kind, d_b, ox, oz, theta, sites, centres, n, m)
    grid_insert(grid, sites, n, m)
    return m, ni, nj


@kernel
def dropped_mark(sphere_id):
    """The grid value that marks a cell's site as dropped from the window, its sphere being ``sphere_id`` (>= 0) of
    the entry: at most -2, apart from the empty cell's -1 and from every window index."""
    return -2 - sphere_id


@kernel
def dropped_id(value):
    """The sphere id of a grid value made by :func:`dropped_mark`; -1 for any other value."""
    return -2 - value if value <= -2 else -1


# ----------------------------------------------------------------------------------------------------------------
# Python level: validation and the Sector record
# ----------------------------------------------------------------------------------------------------------------


def _kind_code(kind):
    """Bed kind as its integer code, from the code itself or its name."""
    allowed = "'hexagonal', 'cubic' (or the codes HEXAGONAL=0, CUBIC=1)"
    if isinstance(kind, str):
        code = BED_KINDS.get(kind.strip().lower())
        if code is None:
            raise ValueError(f"`kind` must be one of {allowed} (got {kind!r})")
        return code
    if isinstance(kind, (int, np.integer)) and not isinstance(kind, (bool, np.bool_)):
        if int(kind) in BED_KINDS.values():
            return int(kind)
    raise ValueError(f"`kind` must be one of {allowed} (got {kind!r})")


def _positive(name, value, unit="m"):
    value = _finite(name, value, unit)
    if not value > 0.0:
        raise ValueError(f"`{name}` must be > 0 {unit} (got {value:g} {unit})")
    return value


def _non_negative(name, value, unit="m"):
    value = _finite(name, value, unit)
    if not value >= 0.0:
        raise ValueError(f"`{name}` must be >= 0 {unit} (got {value:g} {unit})")
    return value


def _finite(name, value, unit="m"):
    try:
        value = float(value)
    except (TypeError, ValueError):
        raise TypeError(f"`{name}` must be a real number in {unit} (got {value!r})") from None
    if not np.isfinite(value):
        raise ValueError(f"`{name}` must be finite (got {value} {unit})")
    return value


def _rings(rings):
    if isinstance(rings, (bool, np.bool_)) or not isinstance(rings, (int, np.integer)) or rings < 1:
        raise ValueError(f"`rings` must be an integer >= 1 (got {rings!r})")
    return int(rings)


def _generator(rng):
    if not isinstance(rng, np.random.Generator):
        raise TypeError(
            f"`rng` must be a numpy.random.Generator (got {type(rng).__name__}); "
            "make one with numpy.random.default_rng(seed)"
        )
    return rng


def _frozen(array):
    array = np.ascontiguousarray(array)
    array.setflags(write=False)
    return array


def _writable(array):
    # Kernels get writable copies: numba types read-only arrays apart, which would compile every kernel twice.
    return np.array(array)


@dataclass(frozen=True, eq=False)
class Sector:
    """A bed sector: lattice frame, spheres and footprint (immutable; :func:`extend_sector` returns a new one).

    Equality is identity (the fields hold arrays); compare fields explicitly. The arrays are read-only.

    Attributes
    ----------
    kind : int
        ``HEXAGONAL`` (0) or ``CUBIC`` (1).
    d_b : float
        Bed-sphere diameter [m].
    sigma : float
        Standard deviation of the sphere levels [m].
    centre_x, centre_z : float
        Anticipated collision point the sector was built at [m].
    shift_x, shift_z : float
        Random shift, global x–z components [m] (uniform over one cell of the turned lattice).
    origin_x, origin_z : float
        Frame origin = centre + shift, the centre of lattice site (0, 0) [m].
    theta : float
        Lattice rotation [rad], in [0, 2 pi).
    y0 : float
        Sector level [m].
    rings : int
        Rings of the base hexagon (square).
    sites : ndarray of int64, shape (n, 2)
        Lattice index per sphere; row k is sphere k.
    centres : ndarray of float64, shape (n, 3)
        Sphere centres ``(x, y, z)`` [m].
    footprint : tuple of int
        Lattice index ``(ci, cj)`` of the centre of the last base hexagon (square) added.
    extensions : int
        Number of extensions so far.
    """

    kind: int
    d_b: float
    sigma: float
    centre_x: float
    centre_z: float
    shift_x: float
    shift_z: float
    origin_x: float
    origin_z: float
    theta: float
    y0: float
    rings: int
    sites: np.ndarray
    centres: np.ndarray
    footprint: tuple
    extensions: int

    @property
    def n_spheres(self):
        """Number of spheres."""
        return int(self.sites.shape[0])

    @property
    def kind_name(self):
        """``'hexagonal'`` or ``'cubic'``."""
        return {code: name for name, code in BED_KINDS.items()}[self.kind]

    def covers(self, x, z, radius):
        """Whether every lattice site within horizontal distance ``radius`` [m] of (x, z) [m] has its sphere."""
        x = _finite("x", x)
        z = _finite("z", z)
        radius = _non_negative("radius", radius)
        return bool(
            sites_cover(
                self.kind, self.d_b, self.origin_x, self.origin_z, self.theta, _writable(self.sites),
                x, z, radius,
            )
        )

    def index_of(self, i, j):
        """Sphere index of lattice site (i, j), or -1 when the sector does not hold it."""
        return int(site_index(_writable(self.sites), int(i), int(j)))


def build_sector(rng, kind, d_b, sigma, x_c, z_c, *, rings=2, y0_half_range=None):
    """Build a bed sector at the anticipated collision point (paper steps 1–5).

    Parameters
    ----------
    rng : numpy.random.Generator
        The only source of randomness; draw order in :func:`draw_frame` and :func:`draw_levels`.
    kind : int or str
        ``HEXAGONAL``/``'hexagonal'`` (the paper) or ``CUBIC``/``'cubic'`` (Sekine & Kikkawa 1992).
    d_b : float
        Bed-sphere diameter [m], > 0.
    sigma : float
        Standard deviation of the sphere levels [m], >= 0 (the paper: ``d_b/3``).
    x_c, z_c : float
        Anticipated collision point [m].
    rings : int, optional
        Rings of the base hexagon (square), >= 1; 2 gives the paper's 19 spheres.
    y0_half_range : float, optional
        Half-width of the uniform sector level [m], >= 0; default ``0.2 d_b``.

    Returns
    -------
    Sector
    """
    rng = _generator(rng)
    kind = _kind_code(kind)
    d_b = _positive("d_b", d_b)
    sigma = _non_negative("sigma", sigma)
    x_c = _finite("x_c", x_c)
    z_c = _finite("z_c", z_c)
    rings = _rings(rings)
    y0_half_range = 0.2 * d_b if y0_half_range is None else _non_negative("y0_half_range", y0_half_range)
    ox, oz, theta, y0, shift_x, shift_z, sites, centres = draw_sector(
        rng, kind, d_b, sigma, x_c, z_c, rings, y0_half_range
    )
    return Sector(
        kind=kind, d_b=d_b, sigma=sigma, centre_x=x_c, centre_z=z_c,
        shift_x=float(shift_x), shift_z=float(shift_z), origin_x=float(ox), origin_z=float(oz),
        theta=float(theta), y0=float(y0), rings=rings,
        sites=_frozen(sites), centres=_frozen(centres), footprint=(0, 0), extensions=0,
    )


def extend_sector(sector, rng, vx, vz):
    """Extend a sector in the lattice direction nearest to the horizontal velocity.

    Parameters
    ----------
    sector : Sector
    rng : numpy.random.Generator
        Draws the levels of the new spheres only.
    vx, vz : float
        Horizontal velocity of the particle [m/s], not both zero.

    Returns
    -------
    Sector
        A new sector: the old spheres first, unchanged and in the same order, then the new ones (10 for the
        paper's 19-sphere hexagon when moving onto new ground; none when moving back over covered ground);
        ``footprint`` moved two lattice steps, ``extensions`` + 1.
    """
    if not isinstance(sector, Sector):
        raise TypeError(f"`sector` must be a Sector (got {type(sector).__name__})")
    rng = _generator(rng)
    vx = _finite("vx", vx, "m/s")
    vz = _finite("vz", vz, "m/s")
    if vx == 0.0 and vz == 0.0:
        raise ValueError(
            "`vx`, `vz` must not both be 0 m/s: the extension follows the direction of the horizontal velocity"
        )
    sites, centres, fi, fj = extend_arrays(
        rng, sector.kind, sector.d_b, sector.sigma, sector.origin_x, sector.origin_z, sector.theta, sector.y0,
        sector.rings, _writable(sector.sites), _writable(sector.centres), sector.footprint[0], sector.footprint[1],
        vx, vz,
    )
    return Sector(
        kind=sector.kind, d_b=sector.d_b, sigma=sector.sigma, centre_x=sector.centre_x, centre_z=sector.centre_z,
        shift_x=sector.shift_x, shift_z=sector.shift_z, origin_x=sector.origin_x, origin_z=sector.origin_z,
        theta=sector.theta, y0=sector.y0, rings=sector.rings,
        sites=_frozen(sites), centres=_frozen(centres), footprint=(int(fi), int(fj)),
        extensions=sector.extensions + 1,
    )


def paper_bed_zone(d_s, d_b):
    """The paper's bed zone ``(-d_b - (d_s + d_b)/2, d_b + (d_s + d_b)/2)`` for the particle centre.

    Parameters
    ----------
    d_s : float
        Saltating-sphere diameter [m], > 0.
    d_b : float
        Bed-sphere diameter [m], > 0.

    Returns
    -------
    y_low, y_high : float
        Bounds of the particle-centre level [m].
    """
    d_s = _positive("d_s", d_s)
    d_b = _positive("d_b", d_b)
    contact = 0.5 * (d_s + d_b)
    return -d_b - contact, d_b + contact


def support_depth(kind, d_b, sigma):
    """Depth [m] of the support layer's centres below a sector's level y0: 3 sigma (the deepest random sphere) and
    the layer spacing at which that sphere touches the support spheres under its hollows
    (:func:`salt_core.lattice.support_offset`), so that no random sphere overlaps the support layer."""
    return LEVEL_TRUNCATION * sigma + support_offset(BED_KINDS[kind] if isinstance(kind, str) else kind)[2] * d_b


def bed_zone(d_s, d_b, sigma=None, y0_half_range=None, support=None):
    """Bed zone for the particle centre: the paper's, with the top raised so no contact lies above it.

    The highest possible sphere centre is ``y0_half_range + 3 sigma`` (1.2 d_b with the defaults), above the
    paper's ``d_b``; a particle touching it from straight above has its centre ``(d_s + d_b)/2`` higher. So

        y_high = max(d_b + (d_s + d_b)/2, y0_half_range + 3 sigma + (d_s + d_b)/2).

    The bottom is the paper's, ``-d_b - (d_s + d_b)/2``; with a support layer (``support``: its depth below y0,
    :func:`support_depth`) it is a contact distance below the lowest support centre, ``-y0_half_range - support
    - (d_s + d_b)/2``: only a grain that went through that layer falls below it.

    Parameters
    ----------
    d_s : float
        Saltating-sphere diameter [m], > 0.
    d_b : float
        Bed-sphere diameter [m], > 0.
    sigma : float, optional
        Standard deviation of the sphere levels [m], >= 0; default ``d_b/3`` (Sekine & Kikkawa 1992).
    y0_half_range : float, optional
        Half-width of the sector level [m], >= 0; default ``0.2 d_b``.
    support : float, optional
        Depth of the support layer below the sector level [m], > 0; default None (no support layer).

    Returns
    -------
    y_low, y_high : float
        Bounds of the particle-centre level [m].
    """
    y_low, y_top = paper_bed_zone(d_s, d_b)
    d_s = float(d_s)
    d_b = float(d_b)
    sigma = d_b / 3.0 if sigma is None else _non_negative("sigma", sigma)
    y0_half_range = 0.2 * d_b if y0_half_range is None else _non_negative("y0_half_range", y0_half_range)
    highest_contact = y0_half_range + LEVEL_TRUNCATION * sigma + 0.5 * (d_s + d_b)
    if support is not None:
        y_low = min(y_low, -y0_half_range - _positive("support", support) - 0.5 * (d_s + d_b))
    return y_low, max(y_top, highest_contact)
