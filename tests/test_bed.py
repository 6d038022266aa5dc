"""Tests of salt_core.bed: lattice geometry, extension, the random laws of the paper, reproducibility, messages.

Each test is built so that its answer is known: exact lattice geometry, exact counts, exact binomial/KS/chi-square
laws with fixed seeds (deterministic), and a deliberately wrong alternative that the same statistic rejects.

Run as a script (``python tests/test_bed.py``) it prints a JSON fingerprint of a few sectors; the JIT-parity test
runs it under ``NUMBA_DISABLE_JIT=1`` and compares with the compiled run.
"""

import hashlib
import json
import os
import pathlib
import subprocess
import sys

import numpy as np
import pytest

from salt_core import _jit
from salt_core import bed
from salt_core.bed import CUBIC, HEXAGONAL

D_B = 5e-3  # the paper's Fig. 4 bed-sphere diameter [m]
SIGMA = D_B / 3.0  # Sekine & Kikkawa (1992) [m]
X_C, Z_C = 0.137, -0.021  # an arbitrary fixed collision point [m]
N_SECTORS = 6000
KINDS = [HEXAGONAL, CUBIC]
CELL = {HEXAGONAL: np.sqrt(3.0) / 2.0, CUBIC: 1.0}  # cell height / d_b; area = CELL * d_b**2
N_NEIGHBOURS = {HEXAGONAL: 6, CUBIC: 4}
SYMMETRY = {HEXAGONAL: np.pi / 3.0, CUBIC: np.pi / 2.0}  # angle between lattice directions [rad]


def _frame(seed):
    """A random sector frame (origin [m], theta [rad]) that is not special in any way."""
    r = np.random.default_rng(seed)
    return r.uniform(-1.0, 1.0), r.uniform(-1.0, 1.0), r.uniform(0.0, 2.0 * np.pi)


def _xz(kind, d_b, ox, oz, theta, sites):
    return np.array([bed.site_xz(kind, d_b, ox, oz, theta, i, j) for i, j in sites])


def _pairwise(points):
    diff = points[:, None, :] - points[None, :, :]
    return np.sqrt((diff**2).sum(axis=-1))


@pytest.fixture(scope="module", params=KINDS, ids=["hexagonal", "cubic"])
def sectors(request):
    """N_SECTORS sectors of one kind built at the same point with one fixed seed."""
    rng = np.random.default_rng(20240611 + request.param)
    kind = request.param
    return kind, [bed.build_sector(rng, kind, D_B, SIGMA, X_C, Z_C) for _ in range(N_SECTORS)]


# ----------------------------------------------------------------------------------------------------------------
# Lattice geometry
# ----------------------------------------------------------------------------------------------------------------


def test_base_sites_paper_counts():
    hexagon = bed.base_sites(HEXAGONAL, 2)
    square = bed.base_sites(CUBIC, 2)
    assert hexagon.shape == (19, 2) and hexagon.dtype == np.int64
    assert square.shape == (25, 2)
    # Centre, then the ring of 6, then the ring of 12 (the paper's Fig. 2).
    ring = np.max(np.abs(np.column_stack([hexagon, hexagon.sum(axis=1)])), axis=1)
    assert list(ring) == [0] + [1] * 6 + [2] * 12
    assert tuple(hexagon[0]) == (0, 0) and tuple(square[0]) == (0, 0)


@pytest.mark.parametrize("rings", [1, 2, 3, 5])
def test_base_sites_general_counts_distinct_and_by_ring(rings):
    for kind, n in [(HEXAGONAL, 1 + 3 * rings * (rings + 1)), (CUBIC, (2 * rings + 1) ** 2)]:
        sites = bed.base_sites(kind, rings)
        assert len(sites) == n
        assert len({tuple(s) for s in sites}) == n
        norm = np.max(np.abs(sites), axis=1)
        if kind == HEXAGONAL:
            norm = np.maximum(norm, np.abs(sites.sum(axis=1)))
        assert norm.max() == rings and np.all(np.diff(norm) >= 0)


@pytest.mark.parametrize("kind", KINDS)
def test_nearest_neighbour_distance_is_d_b_in_any_frame(kind):
    sites = bed.base_sites(kind, 2)
    for seed in range(5):
        dist = _pairwise(_xz(kind, D_B, *_frame(seed), sites))
        np.fill_diagonal(dist, np.inf)
        np.testing.assert_allclose(dist.min(axis=1), D_B, rtol=1e-12)
        # The centre has the full set of neighbours at exactly d_b.
        assert np.sum(np.isclose(dist[0], D_B, rtol=1e-12)) == N_NEIGHBOURS[kind]


@pytest.mark.parametrize("kind", KINDS)
def test_cell_area_exact_and_site_density(kind):
    ox, oz, theta = _frame(7)
    p00 = np.array(bed.site_xz(kind, D_B, ox, oz, theta, 0, 0))
    e1 = np.array(bed.site_xz(kind, D_B, ox, oz, theta, 1, 0)) - p00
    e2 = np.array(bed.site_xz(kind, D_B, ox, oz, theta, 0, 1)) - p00
    area = abs(e1[0] * e2[1] - e1[1] * e2[0])
    assert area == pytest.approx(CELL[kind] * D_B**2, rel=1e-12)
    # Density: sites in a large disc / disc area -> 1 / cell area (lattice-point error ~ perimeter, < 1 % here).
    radius = 40.0 * D_B
    n = len(bed.sites_near(kind, D_B, ox, oz, theta, ox + 0.3 * D_B, oz - 0.1 * D_B, radius))
    assert n / (np.pi * radius**2) == pytest.approx(1.0 / (CELL[kind] * D_B**2), rel=0.01)


@pytest.mark.parametrize("kind", KINDS)
def test_rotation_and_translation_preserve_all_pairwise_distances(kind):
    sites = bed.base_sites(kind, 3)
    reference = _pairwise(_xz(kind, D_B, 0.0, 0.0, 0.0, sites))
    for seed in range(5):
        np.testing.assert_allclose(_pairwise(_xz(kind, D_B, *_frame(seed), sites)), reference, atol=1e-15)


@pytest.mark.parametrize("kind", KINDS)
def test_row_spans_hold_every_site_within_the_radius(kind):
    """lattice_rows/row_span (the per-step site search of the trajectory kernel) list every site within r of a
    point, including points on a site and radii that pass through sites, and at most a round-off more."""
    rng = np.random.default_rng(5)
    box = [(i, j) for i in range(-12, 13) for j in range(-12, 13)]
    uw = np.array([bed._lattice_uw(kind, i, j) for i, j in box])
    points = [(rng.uniform(-3, 3), rng.uniform(-3, 3), rng.uniform(0.0, 4.5)) for _ in range(400)]
    points += [(*bed._lattice_uw(kind, 1, 2), r) for r in (0.0, 1.0, 2.0, np.sqrt(3.0))]
    for pu, pw, r in points:
        inside = {box[k] for k in np.nonzero(np.hypot(uw[:, 0] - pu, uw[:, 1] - pw) <= r)[0]}
        listed = set()
        j_lo, j_hi = bed.lattice_rows(kind, pw, r)
        for j in range(j_lo, j_hi + 1):
            i_lo, i_hi = bed.row_span(kind, j, pu, pw, r)
            listed |= {(i, j) for i in range(i_lo, i_hi + 1)}
        assert inside <= listed
        for i, j in listed - inside:
            u, w = bed._lattice_uw(kind, i, j)
            assert np.hypot(u - pu, w - pw) <= r + 1e-8


@pytest.mark.parametrize("kind", KINDS)
def test_nearest_site_matches_brute_force(kind):
    rng = np.random.default_rng(11)
    box = [(i, j) for i in range(-6, 7) for j in range(-6, 7)]
    for _ in range(300):
        ox, oz, theta = rng.uniform(-0.01, 0.01), rng.uniform(-0.01, 0.01), rng.uniform(0, 2 * np.pi)
        x, z = ox + rng.uniform(-2, 2) * D_B, oz + rng.uniform(-2, 2) * D_B
        pts = _xz(kind, D_B, ox, oz, theta, box)
        best = np.hypot(pts[:, 0] - x, pts[:, 1] - z).min()
        i, j = bed.nearest_site(kind, D_B, ox, oz, theta, x, z)
        sx, sz = bed.site_xz(kind, D_B, ox, oz, theta, i, j)
        assert np.hypot(sx - x, sz - z) == pytest.approx(best, rel=1e-12, abs=1e-18)
    # A site centre is its own nearest site.
    for i, j in [(0, 0), (3, -2), (-4, 1)]:
        assert bed.nearest_site(kind, D_B, 0.01, -0.02, 1.234, *bed.site_xz(kind, D_B, 0.01, -0.02, 1.234, i, j)) == (
            i, j,
        )


@pytest.mark.parametrize("kind", KINDS)
def test_sites_near_matches_brute_force(kind):
    rng = np.random.default_rng(12)
    box = [(i, j) for i in range(-12, 13) for j in range(-12, 13)]
    for _ in range(100):
        ox, oz, theta = rng.uniform(-0.01, 0.01), rng.uniform(-0.01, 0.01), rng.uniform(0, 2 * np.pi)
        x, z = ox + rng.uniform(-3, 3) * D_B, oz + rng.uniform(-3, 3) * D_B
        radius = rng.uniform(0.0, 4.0) * D_B
        pts = _xz(kind, D_B, ox, oz, theta, box)
        inside = {box[k] for k in np.flatnonzero((pts[:, 0] - x) ** 2 + (pts[:, 1] - z) ** 2 <= radius**2)}
        found = bed.sites_near(kind, D_B, ox, oz, theta, x, z, radius)
        assert len(found) == len(inside) == len({tuple(s) for s in found})
        assert {tuple(s) for s in found} == inside


@pytest.mark.parametrize("kind", KINDS)
def test_lattice_directions_and_steps_agree(kind):
    dirs = bed.lattice_directions(kind)
    steps = bed.lattice_steps(kind)
    assert dirs.shape == steps.shape == (N_NEIGHBOURS[kind], 2)
    np.testing.assert_allclose(np.hypot(dirs[:, 0], dirs[:, 1]), 1.0, rtol=1e-15)
    angles = np.arctan2(dirs[:, 1], dirs[:, 0]) % (2 * np.pi)
    np.testing.assert_allclose(angles, SYMMETRY[kind] * np.arange(len(dirs)), atol=1e-15)
    for (di, dj), (u, w) in zip(steps, dirs):
        x, z = bed.site_xz(kind, 1.0, 0.0, 0.0, 0.0, di, dj)
        assert (x, z) == pytest.approx((u, w), abs=1e-15)


@pytest.mark.parametrize("kind", KINDS)
def test_nearest_direction(kind):
    rng = np.random.default_rng(13)
    dirs = bed.lattice_directions(kind)
    for _ in range(200):
        theta = rng.uniform(0, 2 * np.pi)
        c, s = np.cos(theta), np.sin(theta)
        turned = dirs @ np.array([[c, s], [-s, c]])  # rows R(theta) @ d
        # Exactly along a turned direction, with any speed.
        k = rng.integers(len(dirs))
        speed = rng.uniform(1e-3, 10.0)
        assert bed.nearest_direction(kind, theta, *(speed * turned[k])) == k
        # Any velocity: the chosen direction is within half the lattice angle of it.
        phi = rng.uniform(0, 2 * np.pi)
        k = bed.nearest_direction(kind, theta, np.cos(phi), np.sin(phi))
        gap = np.angle(np.exp(1j * (np.arctan2(turned[k, 1], turned[k, 0]) - phi)))
        assert abs(gap) <= SYMMETRY[kind] / 2 + 1e-12


# ----------------------------------------------------------------------------------------------------------------
# Extension
# ----------------------------------------------------------------------------------------------------------------


@pytest.mark.parametrize("kind", KINDS)
@pytest.mark.parametrize("rings", [1, 2, 3])
def test_extension_adds_two_rows_of_new_sites(kind, rings):
    """Along each lattice direction: the moved base hexagon (square) less the sites already held, in base order."""
    base = bed.base_sites(kind, rings)
    centres = bed.site_centres(kind, D_B, 0.0, 0.0, 0.0, base, np.zeros(len(base)))
    for k, (di, dj) in enumerate(bed.lattice_steps(kind)):
        u, w = bed.lattice_directions(kind)[k]
        sites, _, fi, fj = bed.extend_arrays(np.random.default_rng(1), kind, D_B, SIGMA, 0.0, 0.0, 0.0, 0.0, rings,
                                             base, centres, 0, 0, u, w)
        assert (fi, fj) == (2 * di, 2 * dj)
        moved = [tuple(s) for s in base + 2 * np.array([di, dj])]
        expected = [s for s in moved if s not in {tuple(b) for b in base}]
        assert len(expected) == 2 * (2 * rings + 1)
        np.testing.assert_array_equal(sites[:len(base)], base)
        assert [tuple(s) for s in sites[len(base):]] == expected


def test_site_grid_is_exact_when_two_sites_share_a_cell():
    """Sites GRID lattice steps apart share a hash cell: the lookup finds the one entered last, the membership test
    of an extension finds both (a sector that ran that far must not draw an old site again)."""
    sites = np.array([[0, 0], [bed.GRID, 0], [1, 0]], dtype=np.int64)
    grid = -np.ones((bed.GRID, bed.GRID), dtype=np.int64)
    bed.grid_insert(grid, sites, 0, 3)
    assert bed.grid_lookup(grid, sites, bed.GRID, 0) == 1
    assert bed.grid_lookup(grid, sites, 0, 0) == -1
    assert bed.grid_lookup(grid, sites, 1, 0) == 2
    assert bed._holds_site(grid, sites, 3, 0, 0) and bed._holds_site(grid, sites, 3, bed.GRID, 0)
    assert not bed._holds_site(grid, sites, 3, 2 * bed.GRID, 0) and not bed._holds_site(grid, sites, 3, 2, 0)
    bed.grid_clear(grid, sites, 3)
    assert np.all(grid == -1)


@pytest.mark.parametrize("kind", KINDS)
def test_five_extensions_along_the_velocity(kind):
    rng = np.random.default_rng(21)
    sector = bed.build_sector(rng, kind, D_B, SIGMA, X_C, Z_C)
    first = sector
    # A velocity along the turned lattice direction k: every extension must step along k.
    k = 1
    u, w = bed.lattice_directions(kind)[k]
    c, s = np.cos(sector.theta), np.sin(sector.theta)
    vx, vz = 0.3 * (c * u - s * w), 0.3 * (s * u + c * w)
    step = bed.lattice_steps(kind)[k]
    for n in range(1, 6):
        previous = sector
        sector = bed.extend_sector(sector, rng, vx, vz)
        assert sector.n_spheres == previous.n_spheres + 10
        assert sector.extensions == n
        assert sector.footprint == tuple(int(v) for v in 2 * n * step)
        # Append only: old indices keep their sites and positions bit for bit.
        np.testing.assert_array_equal(sector.sites[: previous.n_spheres], previous.sites)
        np.testing.assert_array_equal(sector.centres[: previous.n_spheres], previous.centres)
        new_y = sector.centres[previous.n_spheres :, 1]
        assert np.all(np.abs(new_y - sector.y0) <= 3 * SIGMA)
    assert sector.n_spheres == len(bed.base_sites(kind, 2)) + 50
    assert len({tuple(v) for v in sector.sites}) == sector.n_spheres
    np.testing.assert_array_equal(sector.sites[: first.n_spheres], first.sites)
    # Every centre sits on its lattice site in the unchanged frame.
    np.testing.assert_allclose(
        _xz(kind, D_B, sector.origin_x, sector.origin_z, sector.theta, sector.sites),
        sector.centres[:, [0, 2]],
        rtol=0,
        atol=0,
    )
    # The extended sector covers the new footprint; the first one did not.
    fx, fz = bed.site_xz(kind, D_B, sector.origin_x, sector.origin_z, sector.theta, *sector.footprint)
    inradius = 2 * CELL[kind] * D_B if kind == HEXAGONAL else 2 * D_B
    assert sector.covers(fx, fz, inradius * 0.999)
    assert not first.covers(fx, fz, D_B)
    assert sector.index_of(*sector.footprint) >= first.n_spheres
    assert first.index_of(*sector.footprint) == -1
    # Going back over covered ground appends nothing.
    back = bed.extend_sector(sector, rng, -vx, -vz)
    assert back.n_spheres == sector.n_spheres
    assert back.footprint == tuple(int(v) for v in 8 * step)


def test_extension_is_repeatable():
    runs = []
    for _ in range(2):
        rng = np.random.default_rng(33)
        sector = bed.build_sector(rng, HEXAGONAL, D_B, SIGMA, X_C, Z_C)
        for vx, vz in [(1.0, 0.1), (1.0, -0.4), (0.2, 1.0)]:
            before = sector.footprint
            sector = bed.extend_sector(sector, rng, vx, vz)
            # The footprint moved two steps along the turned lattice direction within 30 deg of the velocity.
            di, dj = (np.array(sector.footprint) - before) // 2
            x1, z1 = bed.site_xz(HEXAGONAL, 1.0, 0.0, 0.0, sector.theta, di, dj)
            assert (di, dj) in {tuple(v) for v in bed.lattice_steps(HEXAGONAL)}
            assert np.arccos((x1 * vx + z1 * vz) / np.hypot(vx, vz)) <= np.pi / 6 + 1e-12
        runs.append(sector)
    np.testing.assert_array_equal(runs[0].centres, runs[1].centres)
    np.testing.assert_array_equal(runs[0].sites, runs[1].sites)
    assert 19 < runs[0].n_spheres <= 19 + 30
    assert len({tuple(v) for v in runs[0].sites}) == runs[0].n_spheres


# ----------------------------------------------------------------------------------------------------------------
# The random laws (fixed seeds: these statistics are deterministic)
# ----------------------------------------------------------------------------------------------------------------


def test_levels_are_truncated_normal(sectors):
    stats = pytest.importorskip("scipy.stats")
    kind, secs = sectors
    g = np.concatenate([(s.centres[:, 1] - s.y0) / SIGMA for s in secs])  # i.i.d., independent of y0
    assert np.abs(g).max() <= 3.0 and np.abs(g).max() > 2.9
    assert stats.kstest(g, stats.truncnorm(-3, 3).cdf).pvalue > 0.01
    # Would fail: a plain normal with a 10 % larger sigma.
    assert stats.kstest(g, stats.norm(scale=1.1).cdf).pvalue < 1e-6


def test_sector_level_is_uniform(sectors):
    stats = pytest.importorskip("scipy.stats")
    kind, secs = sectors
    y0 = np.array([s.y0 for s in secs])
    assert np.abs(y0).max() <= 0.2 * D_B
    assert stats.kstest(y0, stats.uniform(-0.2 * D_B, 0.4 * D_B).cdf).pvalue > 0.01
    assert stats.kstest(y0, stats.uniform(-0.25 * D_B, 0.5 * D_B).cdf).pvalue < 1e-6  # would fail


def test_rotation_is_uniform(sectors):
    stats = pytest.importorskip("scipy.stats")
    kind, secs = sectors
    theta = np.array([s.theta for s in secs])
    assert theta.min() >= 0.0 and theta.max() < 2 * np.pi
    assert stats.kstest(theta, stats.uniform(0, 2 * np.pi).cdf).pvalue > 0.01
    assert stats.kstest(theta, stats.uniform(0, np.pi).cdf).pvalue < 1e-6  # would fail


def test_pair_orientations_are_uniform_in_angle(sectors):
    stats = pytest.importorskip("scipy.stats")
    kind, secs = sectors
    period = SYMMETRY[kind]
    # One pair per sector (centre sphere to its neighbour along e1): independent samples.
    vec = np.array([s.centres[s.index_of(1, 0), [0, 2]] - s.centres[0, [0, 2]] for s in secs])
    angle = np.arctan2(vec[:, 1], vec[:, 0]) % period
    assert stats.kstest(angle, stats.uniform(0, period).cdf).pvalue > 0.01
    assert stats.kstest(angle, stats.uniform(0, period / 2).cdf).pvalue < 1e-6  # would fail
    # And every neighbour pair of a sector is at d_b and at that angle plus a multiple of the lattice angle.
    s = secs[0]
    base = np.arctan2(vec[0, 1], vec[0, 0])
    for di, dj in bed.lattice_steps(kind):
        d = s.centres[s.index_of(di, dj), [0, 2]] - s.centres[0, [0, 2]]
        assert np.hypot(*d) == pytest.approx(D_B, rel=1e-12)
        turns = (np.arctan2(d[1], d[0]) - base) / period
        assert turns == pytest.approx(round(turns), abs=1e-9)


def _disc_hits(centres_xz, points, r):
    """Per test point: the number of sectors with a sphere centre in the disc of radius r (at most one each).

    ``centres_xz`` has shape (n_sectors, n_spheres, 2), ``points`` (n_points, 2).
    """
    d2 = ((centres_xz[:, None, :, :] - points[None, :, None, :]) ** 2).sum(axis=-1)
    inside = (d2 < r * r).sum(axis=-1)  # (n_sectors, n_points)
    assert inside.max() <= 1  # r < d_b/2: a disc holds one centre at most
    return inside.sum(axis=0)


# Test points around the collision point, in units of d_b: all well inside the base hexagon whatever the shift.
_TEST_POINTS = np.array([(0, 0), (0.49, 0), (0, 0.42), (0.3, 0.3), (-0.45, 0.2), (0.7, -0.6), (-1.0, -0.5), (0.2, 1.1)])


def test_sphere_centres_are_uniform_over_xz(sectors):
    """The paper's "uniform probability to find a bed particle in any point of the x–z plane".

    For a fixed disc of radius r < d_b/2, each sector puts 0 or 1 sphere centre in it, independently of the other
    sectors; uniform density 1/cell means P(1) = pi r^2 / cell exactly. So the count over N sectors is exactly
    Binomial(N, pi r^2 / cell): an exact test at each point (Bonferroni over the points).
    """
    stats = pytest.importorskip("scipy.stats")
    kind, secs = sectors
    r = 0.24 * D_B
    p = np.pi * r**2 / (CELL[kind] * D_B**2)
    points = np.array([X_C, Z_C]) + D_B * _TEST_POINTS
    # Every lattice site that could fall in a disc is in the sector (else a missing sphere would bias the count).
    assert all(s.covers(x, z, r) for s in secs[:300] for x, z in points)
    hits = _disc_hits(np.array([s.centres[:, [0, 2]] for s in secs]), points, r)
    pvalues = [stats.binomtest(int(h), N_SECTORS, p).pvalue for h in hits]
    assert min(pvalues) > 0.01 / len(points), (hits, N_SECTORS * p)


def test_shift_in_the_unturned_rectangle_would_not_be_uniform(sectors):
    """Why the shift turns with the lattice: the same draws with the shift left in the global rectangle fail."""
    stats = pytest.importorskip("scipy.stats")
    kind, secs = sectors
    r = 0.24 * D_B
    p = np.pi * r**2 / (CELL[kind] * D_B**2)
    points = np.array([X_C, Z_C]) + D_B * _TEST_POINTS
    moved = []
    for s in secs:
        c, sn = np.cos(s.theta), np.sin(s.theta)
        # The lattice-frame shift (su, sw) = R(-theta) (shift_x, shift_z), applied unturned instead.
        su, sw = c * s.shift_x + sn * s.shift_z, -sn * s.shift_x + c * s.shift_z
        moved.append(s.centres[:, [0, 2]] + np.array([su - s.shift_x, sw - s.shift_z]))
    hits = _disc_hits(np.array(moved), points, r)
    pvalues = [stats.binomtest(int(h), N_SECTORS, p).pvalue for h in hits]
    # The criterion of the test above rejects it (the density is off by up to -30 %/+20 % at these points).
    assert min(pvalues) < 0.01 / len(points) / 10, (hits, N_SECTORS * p)


def test_collision_point_is_uniform_in_the_lattice_cell(sectors):
    """Lattice coordinates of the collision point, mod 1, are uniform on the unit square (one per sector)."""
    stats = pytest.importorskip("scipy.stats")
    kind, secs = sectors
    frac = []
    for s in secs:
        p00 = s.centres[s.index_of(0, 0), [0, 2]]
        e1 = s.centres[s.index_of(1, 0), [0, 2]] - p00
        e2 = s.centres[s.index_of(0, 1), [0, 2]] - p00
        ab = np.linalg.solve(np.column_stack([e1, e2]), np.array([X_C, Z_C]) - p00)
        frac.append(ab % 1.0)
    frac = np.array(frac)
    counts, _, _ = np.histogram2d(frac[:, 0], frac[:, 1], bins=6, range=[[0, 1], [0, 1]])
    assert stats.chisquare(counts.ravel()).pvalue > 0.01
    # The shift lies in one cell of the turned lattice: R(-theta) shift in [-d_b/2, d_b/2) x [-c d_b/2, c d_b/2).
    su = np.array([np.cos(s.theta) * s.shift_x + np.sin(s.theta) * s.shift_z for s in secs])
    sw = np.array([-np.sin(s.theta) * s.shift_x + np.cos(s.theta) * s.shift_z for s in secs])
    assert np.abs(su).max() <= 0.5 * D_B * (1 + 1e-12) and np.abs(su).max() > 0.49 * D_B
    assert np.abs(sw).max() <= 0.5 * CELL[kind] * D_B * (1 + 1e-12) and np.abs(sw).max() > 0.49 * CELL[kind] * D_B
    assert all(s.origin_x == X_C + s.shift_x and s.origin_z == Z_C + s.shift_z for s in secs)


# ----------------------------------------------------------------------------------------------------------------
# Draw order, reproducibility, special cases
# ----------------------------------------------------------------------------------------------------------------


@pytest.mark.parametrize("kind", KINDS)
def test_draw_frame_order_is_as_documented(kind):
    r = np.random.default_rng(5).random(4)
    rng = np.random.default_rng(5)
    ox, oz, theta, y0, sx, sz = bed.draw_frame(rng, kind, D_B, X_C, Z_C, 0.2 * D_B)
    su, sw = D_B * (r[0] - 0.5), CELL[kind] * D_B * (r[1] - 0.5)
    assert theta == 2 * np.pi * r[2]
    assert y0 == 0.2 * D_B * (2 * r[3] - 1)
    assert sx == pytest.approx(np.cos(theta) * su - np.sin(theta) * sw, rel=1e-14)
    assert sz == pytest.approx(np.sin(theta) * su + np.cos(theta) * sw, rel=1e-14)
    assert (ox, oz) == (X_C + sx, Z_C + sz)
    # Exactly four numbers consumed.
    ref = np.random.default_rng(5)
    ref.random(4)
    assert rng.random() == ref.random()


def test_draw_levels_rejection_order_and_sigma_zero():
    ref = np.random.default_rng(8)
    expected = []
    while len(expected) < 500:
        g = ref.standard_normal()
        if abs(g) <= 3.0:
            expected.append(0.01 + SIGMA * g)
    rng = np.random.default_rng(8)
    out = np.empty(500)
    bed.draw_levels(rng, 0.01, SIGMA, out)
    np.testing.assert_array_equal(out, expected)
    assert rng.random() == ref.random()
    # sigma = 0: exactly y0, and no randomness consumed.
    rng = np.random.default_rng(9)
    out = np.full(7, np.nan)
    bed.draw_levels(rng, -0.002, 0.0, out)
    assert np.all(out == -0.002)
    assert rng.random() == np.random.default_rng(9).random()


@pytest.mark.parametrize("kind", ["hexagonal", "cubic"])
def test_sigma_zero_gives_a_flat_sector(kind):
    sector = bed.build_sector(np.random.default_rng(3), kind, D_B, 0.0, X_C, Z_C)
    assert np.all(sector.centres[:, 1] == sector.y0)
    sector = bed.extend_sector(sector, np.random.default_rng(4), 1.0, 0.0)
    assert np.all(sector.centres[:, 1] == sector.y0)


def test_same_seed_bit_identical_different_seed_differs():
    def build(seed, kind):
        return bed.build_sector(np.random.default_rng(seed), kind, D_B, SIGMA, X_C, Z_C)

    for kind in KINDS:
        a, b, c = build(99, kind), build(99, kind), build(100, kind)
        assert a.centres.tobytes() == b.centres.tobytes()
        assert (a.theta, a.y0, a.shift_x, a.shift_z) == (b.theta, b.y0, b.shift_x, b.shift_z)
        assert a.theta != c.theta and not np.array_equal(a.centres, c.centres)


def test_cubic_bed_is_sekine_kikkawa_grid():
    sector = bed.build_sector(np.random.default_rng(1), "cubic", D_B, SIGMA, X_C, Z_C)
    assert sector.kind == CUBIC and sector.kind_name == "cubic" and sector.n_spheres == 25
    c, s = np.cos(sector.theta), np.sin(sector.theta)
    rel = sector.centres[:, [0, 2]] - [sector.origin_x, sector.origin_z]
    unturned = rel @ np.array([[c, -s], [s, c]]) / D_B  # R(-theta) per row
    np.testing.assert_allclose(unturned, sector.sites, atol=1e-12)


def test_sector_is_immutable():
    sector = bed.build_sector(np.random.default_rng(1), 0, D_B, SIGMA, X_C, Z_C)
    with pytest.raises(AttributeError):
        sector.theta = 0.0
    with pytest.raises(ValueError):
        sector.centres[0, 1] = 0.0


def test_kernels_callable_from_compiled_code():
    """The saltation loop will be one numba kernel: the bed kernels must compose inside njit, same numbers."""
    numba = pytest.importorskip("numba")

    @numba.njit
    def loop(rng):
        ox, oz, theta, y0, sx, sz, sites, centres = bed.draw_sector(rng, 0, D_B, SIGMA, X_C, Z_C, 2, 0.2 * D_B)
        fi, fj = 0, 0
        for _ in range(3):
            sites, centres, fi, fj = bed.extend_arrays(
                rng, 0, D_B, SIGMA, ox, oz, theta, y0, 2, sites, centres, fi, fj, 1.0, 0.5
            )
        covered = bed.sites_cover(0, D_B, ox, oz, theta, sites, X_C, Z_C, D_B)
        return centres, covered

    centres, covered = loop(np.random.default_rng(77))
    rng = np.random.default_rng(77)
    sector = bed.build_sector(rng, 0, D_B, SIGMA, X_C, Z_C)
    for _ in range(3):
        sector = bed.extend_sector(sector, rng, 1.0, 0.5)
    assert centres.tobytes() == sector.centres.tobytes()
    assert covered == sector.covers(X_C, Z_C, D_B)


def _fingerprint():
    """Digest of a few sectors and kernel results; identical compiled and uncompiled."""
    h = {}
    for kind in KINDS:
        rng = np.random.default_rng(2024)
        sector = bed.build_sector(rng, kind, D_B, SIGMA, X_C, Z_C)
        for vx, vz in [(1.0, 0.0), (0.7, 0.9), (-0.2, 1.0)]:
            sector = bed.extend_sector(sector, rng, vx, vz)
        parts = [
            sector.centres.tobytes(),
            sector.sites.tobytes(),
            np.array([sector.theta, sector.y0, sector.shift_x, sector.shift_z]).tobytes(),
            bed.sites_near(kind, D_B, 0.01, 0.02, 0.7, 0.012, 0.019, 2.5 * D_B).tobytes(),
            repr(bed.nearest_site(kind, D_B, 0.01, 0.02, 0.7, 0.013, 0.011)).encode(),
            repr(bed.nearest_direction(kind, 0.7, 0.3, -1.0)).encode(),
        ]
        h[str(kind)] = hashlib.sha256(b"|".join(parts)).hexdigest()
    h["compiled"] = type(bed.draw_sector).__name__ != "function"
    return h


def test_compiled_and_plain_python_give_identical_sectors():
    env = dict(os.environ, NUMBA_DISABLE_JIT="1")
    root = str(pathlib.Path(bed.__file__).resolve().parents[1])
    env["PYTHONPATH"] = os.pathsep.join([root] + [p for p in [os.environ.get("PYTHONPATH")] if p])
    out = subprocess.run(
        [sys.executable, str(pathlib.Path(__file__).resolve())], env=env, capture_output=True, text=True, timeout=120
    )
    assert out.returncode == 0, out.stderr
    plain = json.loads(out.stdout)
    here = _fingerprint()
    assert plain.pop("compiled") is False
    if _jit.HAVE_NUMBA and os.environ.get("NUMBA_DISABLE_JIT", "0") in ("", "0"):
        assert here["compiled"] is True
    here.pop("compiled")
    assert plain == here


# ----------------------------------------------------------------------------------------------------------------
# Bed zone
# ----------------------------------------------------------------------------------------------------------------


@pytest.mark.parametrize("d_s", [D_B, 1e-3, 2e-2])
def test_paper_bed_zone_exact(d_s):
    low, high = bed.paper_bed_zone(d_s, D_B)
    assert low == -D_B - (d_s + D_B) / 2
    assert high == D_B + (d_s + D_B) / 2


@pytest.mark.parametrize("d_s", [D_B, 1e-3, 2e-2])
def test_bed_zone_top_holds_the_highest_contact(d_s):
    contact = (d_s + D_B) / 2
    low, high = bed.bed_zone(d_s, D_B)  # sigma = d_b/3, y0 range 0.2 d_b
    assert low == bed.paper_bed_zone(d_s, D_B)[0]
    assert high == pytest.approx(1.2 * D_B + contact, rel=1e-14)
    assert high >= 0.2 * D_B + 3 * SIGMA + contact
    # No drawn sphere can be touched from above the zone top.
    rng = np.random.default_rng(6)
    top = max(bed.build_sector(rng, 0, D_B, SIGMA, 0.0, 0.0).centres[:, 1].max() for _ in range(300))
    assert top + contact <= high
    # A tight bed keeps the paper's top; a loose one raises it further.
    assert bed.bed_zone(d_s, D_B, sigma=0.0) == bed.paper_bed_zone(d_s, D_B)
    assert bed.bed_zone(d_s, D_B, sigma=D_B, y0_half_range=0.1 * D_B)[1] == pytest.approx(
        3.1 * D_B + contact, rel=1e-14
    )


# ----------------------------------------------------------------------------------------------------------------
# Messages
# ----------------------------------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    "kwargs, error, match",
    [
        (dict(kind="hex"), ValueError, r"`kind` must be one of 'hexagonal', 'cubic' .*\(got 'hex'\)"),
        (dict(kind=2), ValueError, r"`kind` must be one of .*\(got 2\)"),
        (dict(kind=True), ValueError, r"`kind` must be one of"),
        (dict(rings=0), ValueError, r"`rings` must be an integer >= 1 \(got 0\)"),
        (dict(rings=2.0), ValueError, r"`rings` must be an integer >= 1 \(got 2.0\)"),
        (dict(d_b=0.0), ValueError, r"`d_b` must be > 0 m \(got 0 m\)"),
        (dict(d_b=-0.005), ValueError, r"`d_b` must be > 0 m \(got -0.005 m\)"),
        (dict(sigma=-0.001), ValueError, r"`sigma` must be >= 0 m \(got -0.001 m\)"),
        (dict(x_c=np.nan), ValueError, r"`x_c` must be finite \(got nan m\)"),
        (dict(y0_half_range=-1.0), ValueError, r"`y0_half_range` must be >= 0 m \(got -1 m\)"),
        (dict(rng=42), TypeError, r"`rng` must be a numpy.random.Generator \(got int\)"),
    ],
)
def test_build_sector_messages(kwargs, error, match):
    args = dict(rng=np.random.default_rng(0), kind="hexagonal", d_b=D_B, sigma=SIGMA, x_c=X_C, z_c=Z_C)
    args.update(kwargs)
    keywords = {k: args.pop(k) for k in ("rings", "y0_half_range") if k in args}
    with pytest.raises(error, match=match):
        bed.build_sector(args["rng"], args["kind"], args["d_b"], args["sigma"], args["x_c"], args["z_c"], **keywords)


def test_kind_accepts_names_and_codes():
    for kind in ("hexagonal", "Cubic", HEXAGONAL, np.int64(CUBIC)):
        bed.build_sector(np.random.default_rng(0), kind, D_B, SIGMA, X_C, Z_C)


def test_extend_and_zone_messages():
    sector = bed.build_sector(np.random.default_rng(0), 0, D_B, SIGMA, X_C, Z_C)
    with pytest.raises(ValueError, match=r"`vx`, `vz` must not both be 0 m/s"):
        bed.extend_sector(sector, np.random.default_rng(0), 0.0, 0.0)
    with pytest.raises(ValueError, match=r"`vx` must be finite \(got inf m/s\)"):
        bed.extend_sector(sector, np.random.default_rng(0), np.inf, 0.0)
    with pytest.raises(ValueError, match=r"`x` must be finite \(got nan m\)"):
        sector.covers(np.nan, 0.0, D_B)
    with pytest.raises(ValueError, match=r"`radius` must be >= 0 m \(got -1 m\)"):
        sector.covers(X_C, Z_C, -1.0)
    with pytest.raises(TypeError, match=r"`sector` must be a Sector"):
        bed.extend_sector("sector", np.random.default_rng(0), 1.0, 0.0)
    with pytest.raises(ValueError, match=r"`d_s` must be > 0 m \(got 0 m\)"):
        bed.bed_zone(0.0, D_B)
    with pytest.raises(ValueError, match=r"`sigma` must be >= 0 m \(got -1 m\)"):
        bed.bed_zone(D_B, D_B, sigma=-1.0)


if __name__ == "__main__":
    print(json.dumps(_fingerprint()))


def test_a_grid_sized_for_a_longer_reach_keeps_sites_apart():
    """A grain much larger than the bed spheres reaches farther than GRID/2 lattice steps: the grid of
    grid_side(reach) is a power of 2 with room for sites 2 reach apart, so those no longer share a cell."""
    assert [bed.grid_side(r) for r in (1.0, 30.0, 31.0, 62.0, 100.0)] == [64, 64, 128, 128, 256]
    side = bed.grid_side(40.0)
    sites = np.array([[0, 0], [bed.GRID, 0], [-bed.GRID, 3]], dtype=np.int64)
    grid = -np.ones((side, side), dtype=np.int64)
    bed.grid_insert(grid, sites, 0, 3)
    assert [bed.grid_lookup(grid, sites, i, j) for i, j in sites] == [0, 1, 2]
    bed.grid_clear(grid, sites, 3)
    assert np.all(grid == -1)
