"""The bottom of the bed as a choice: a support layer of the same lattice one layer down (``bed.support_layer``).

Its geometry (in the hollows, at the level where the deepest random sphere touches it, no overlap), its bookkeeping
(each support sphere recorded after its random sphere, the collision records naming it, the moving window keeping
the pairs), and what it is for: no grain larger than the layer's pores passes through the bed.
"""

import math
import warnings

import numpy as np
import pytest

from salt_core import bed as B
from salt_core import lattice as L
from salt_core.params import SaltationParams
from salt_core.saltation import COLLISION_COLUMNS, SECTOR_COLUMNS, bed_zone, simulate, support_depth

C = COLLISION_COLUMNS.index
S = SECTOR_COLUMNS.index
LAYER = 6   # the layer column of Trajectory.spheres


def _params(kind="hexagonal", ratio=0.5, u_star=0.03, support=True, **extra):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return SaltationParams().replace(particle={"diameter": 5e-3 * ratio},
                                         bed={"kind": kind, "support_layer": support},
                                         flow={"u_star": u_star}, **extra)


def _run(p, seed):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return simulate(p, np.random.default_rng(seed), record_path=False)


@pytest.mark.parametrize("kind", ["hexagonal", "cubic"])
def test_the_deepest_random_sphere_touches_the_support_spheres_under_it(kind):
    code = B.BED_KINDS[kind]
    du, dw, depth = L.support_offset(code)
    d_b, sigma = 1.0, 1.0 / 3.0
    assert B.support_depth(kind, d_b, sigma) == pytest.approx(3.0 * sigma + depth)
    # the random sphere of site (0, 0) at its lowest level, y0 - 3 sigma, and the support spheres around it
    lowest = np.array([0.0, -3.0 * sigma, 0.0])
    y_support = -B.support_depth(kind, d_b, sigma)
    gaps = []
    for i in range(-2, 3):
        for j in range(-2, 3):
            u, w = L._lattice_uw(code, i, j)
            centre = np.array([u + du, y_support, w + dw])
            gaps.append(np.linalg.norm(centre - lowest) - d_b)
    # it touches the three (hexagonal) or four (cubic) under its hollow, and overlaps none
    assert min(gaps) > -1e-12
    assert sum(abs(g) < 1e-12 for g in gaps) == (3 if kind == "hexagonal" else 4)
    # the pores of the support layer: the largest sphere that passes between its touching spheres
    pore = (2.0 / math.sqrt(3.0) - 1.0) if kind == "hexagonal" else (math.sqrt(2.0) - 1.0)
    assert pore == pytest.approx(0.155 if kind == "hexagonal" else 0.414, abs=1e-3)


@pytest.mark.parametrize("kind", ["hexagonal", "cubic"])
def test_each_random_sphere_is_followed_by_its_support_sphere_in_the_hollow_under_it(kind):
    p = _params(kind, u_star=0.06, numerics={"max_jumps": 20})
    run = _run(p, 3)
    sph = run.spheres
    assert len(sph) > 0 and len(sph) % 2 == 0
    assert sph[0::2, LAYER].tolist() == [0] * (len(sph) // 2)
    assert sph[1::2, LAYER].tolist() == [1] * (len(sph) // 2)
    np.testing.assert_array_equal(sph[0::2, :3], sph[1::2, :3])   # same entry and site
    code = B.BED_KINDS[kind]
    du, dw, _ = L.support_offset(code)
    depth = support_depth(p)
    for row in range(1, len(sph), 2):
        sec = run.sectors[int(sph[row, 0])]
        # the support sphere lies at the site's centre plus the hollow's offset, turned with the lattice
        u, w = L._lattice_uw(code, int(sph[row, 1]), int(sph[row, 2]))
        c, s = math.cos(sec[S("theta")]), math.sin(sec[S("theta")])
        u, w = u + du, w + dw
        expect = (sec[S("origin_x")] + p.bed.diameter * (c * u - s * w), sec[S("y0")] - depth,
                  sec[S("origin_z")] + p.bed.diameter * (s * u + c * w))
        np.testing.assert_allclose(sph[row, 3:6], expect, rtol=0, atol=1e-15)
        # and the random sphere of that site lies above the hollow's corner
        x, z = L.site_xz(code, p.bed.diameter, sec[S("origin_x")], sec[S("origin_z")], sec[S("theta")],
                         int(sph[row, 1]), int(sph[row, 2]))
        np.testing.assert_allclose(sph[row - 1, [3, 5]], (x, z), rtol=0, atol=1e-15)
    # no two spheres of an entry overlap
    for entry in np.unique(sph[:, 0]):
        c = sph[sph[:, 0] == entry][:, 3:6]
        d = np.linalg.norm(c[:, None, :] - c[None, :, :], axis=2) + np.eye(len(c)) * 1e9
        assert d.min() >= p.bed.diameter * (1.0 - 1e-12)


def test_collisions_with_support_spheres_name_them():
    # a small grain over a loose bed reaches the support layer: every collision lies a contact distance from the
    # sphere its record names, and some of those are support spheres
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        p = SaltationParams().replace(particle={"diameter": 2e-3}, bed={"support_layer": True, "sigma_rel": 0.5},
                                      flow={"u_star": 0.03}, numerics={"max_jumps": 30, "t_max": 5.0})
    rc = 0.5 * (p.particle.diameter + p.bed.diameter)
    layers = set()
    for seed in range(12):
        run = _run(p, seed)
        assert run.status != "passed_through"
        for c in run.collisions:
            row = int(run.sectors[int(c[C("sector")]), S("first_sphere")]) + int(c[C("sphere")])
            centre = run.spheres[row, 3:6]
            assert np.linalg.norm(c[[C("x"), C("y"), C("z")]] - centre) == pytest.approx(rc, rel=1e-6)
            layers.add(int(run.spheres[row, LAYER]))
    assert layers == {0, 1}


@pytest.mark.parametrize("kind, ratio", [("hexagonal", 0.5), ("cubic", 0.5)])
def test_no_grain_larger_than_the_pores_passes_through_a_bed_with_a_support_layer(kind, ratio):
    counts = {}
    for support in (False, True):
        p = _params(kind, ratio, support=support, numerics={"max_jumps": 30, "t_max": 5.0})
        statuses = [_run(p, seed).status for seed in range(40)]
        counts[support] = statuses.count("passed_through")
        assert "failed" not in statuses
    # measured: 4 (hexagonal) and 13 (cubic) of 40 fall through the single layer
    assert counts[False] >= 2 and counts[True] == 0, counts


def test_the_zone_bottom_lies_below_the_support_layer():
    for kind in ("hexagonal", "cubic"):
        p = _params(kind)
        off = _params(kind, support=False)
        low, high = bed_zone(p)
        rc = 0.5 * (p.particle.diameter + p.bed.diameter)
        y0h = p.bed.y0_half_range_rel * p.bed.diameter
        assert low == pytest.approx(-y0h - support_depth(p) - rc)
        assert low < bed_zone(off)[0] and high == bed_zone(off)[1]
        assert support_depth(off) == 0.0


def test_a_window_that_drops_and_restores_spheres_keeps_the_pairs():
    # a coarse grain rolling over a fine bed travels far in one entry: its window drops spheres and brings them
    # back; the records still pair each random sphere with its support sphere, no site twice per layer
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        p = SaltationParams().replace(particle={"diameter": 3.286e-3},
                                      bed={"kind": "cubic", "diameter": 1.009e-3, "sigma_rel": 0.1556,
                                           "support_layer": True},
                                      flow={"u_star": 0.02184},
                                      contact={"restitution": 0.3752, "friction": 0.7056, "beta0": -0.1867,
                                               "wet": True},
                                      start={"height_rel": 2.099, "velocity_rel": 1.396},
                                      numerics={"max_jumps": 200, "rtol": 3e-7, "max_extensions": 20, "t_max": 3.0})
    run = _run(p, 0)
    assert run.status != "failed", run.message
    assert run.counters["dropped_spheres"] > 0
    sph = run.spheres
    np.testing.assert_array_equal(sph[0::2, :3], sph[1::2, :3])
    assert set(sph[0::2, LAYER]) == {0} and set(sph[1::2, LAYER]) == {1}
    for entry in np.unique(sph[:, 0]):
        rows = sph[(sph[:, 0] == entry) & (sph[:, LAYER] == 0)]
        assert len(np.unique(rows[:, 1:3], axis=0)) == len(rows)
    rc = 0.5 * (p.particle.diameter + p.bed.diameter)
    for c in run.collisions:
        row = int(run.sectors[int(c[C("sector")]), S("first_sphere")]) + int(c[C("sphere")])
        assert np.linalg.norm(c[[C("x"), C("y"), C("z")]] - sph[row, 3:6]) == pytest.approx(rc, rel=1e-6)


def test_a_fixed_bed_is_taken_as_given():
    p = _params("hexagonal", u_star=0.02)
    r = 0.005 / math.sqrt(3.0)
    pocket = [(r * math.cos(a), 0.0, r * math.sin(a)) for a in (0.0, 2.0944, 4.18879)]
    run = simulate(p, np.random.default_rng(10), bed=pocket,
                   state0=[0.00005, 0.009, 0.00002, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0])
    assert set(run.spheres[:, LAYER]) == {0} and len(run.spheres) % 3 == 0


def test_an_exported_bed_carries_the_support_layer_under_its_margin_too():
    from salt_core.saltation import bed_entries
    from yade_scenes.export import scene_from_bed_entry

    p = _params("hexagonal", u_star=0.06, numerics={"max_jumps": 5})
    entry = bed_entries(p, np.random.default_rng(4), 1)[0]
    spec = scene_from_bed_entry(entry, p, name="e0", margin_rings=1, margin_path=[(entry.state0[0] + 0.02,
                                                                                   entry.state0[2])])
    bed = spec.bed
    depth = support_depth(p)
    margin = [b for b in bed if b.margin]
    assert len(margin) > 0 and len(margin) % 2 == 0
    y0 = entry.sector.y0
    # every margin sphere is followed by its support sphere, at the support level, in its site's hollow
    for top, under in zip(margin[0::2], margin[1::2]):
        assert top.site == under.site and under.centre[1] == pytest.approx(y0 - depth, abs=1e-15)
        u = L.support_xz(entry.sector.kind, p.bed.diameter, entry.sector.origin_x, entry.sector.origin_z,
                         entry.sector.theta, *top.site)
        assert (under.centre[0], under.centre[2]) == pytest.approx(u, abs=1e-15)
    assert [b.index for b in bed] == list(range(len(bed)))
    c = np.array([b.centre for b in bed])
    d = np.linalg.norm(c[:, None, :] - c[None, :, :], axis=2) + np.eye(len(c)) * 1e9
    assert d.min() >= p.bed.diameter * (1.0 - 1e-12)


def test_the_switch_is_validated():
    with pytest.raises(ValueError, match=r"^`bed.support_layer` must be true or false \(got 'yes'\)$"):
        SaltationParams().replace(bed={"support_layer": "yes"})
