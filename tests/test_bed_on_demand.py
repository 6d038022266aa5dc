"""Bed spheres that enter the YADE scene only as the grain comes near them (``SceneSpec.bed_on_demand``), and the
downstream fan of the sticking part's exports.

The promise: a sphere is in the scene before the particle can reach it, so the contacts are those of the whole
bed (the same spheres in the same order, the states equal to round-off), while spheres the grain never comes near
cost YADE nothing.
"""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from yade_scenes import scene_script as ss
from yade_scenes.spec import BedSphere, ContactLaw, SceneSpec, StopRules

D = 0.005
RHO = 2650.0


def _row_bed(n_row=30, decoys=True):
    """Three rows of touching spheres along x at y = 0, and (``decoys``) a block of spheres 12 d_b to the side."""
    beds = []
    for j in range(3):
        for i in range(n_row):
            beds.append(((i + 0.5 * (j % 2)) * D - 0.01, 0.0, (j - 1) * D * math.sqrt(3) / 2))
    if decoys:
        beds += [(i * D, 0.0, 12 * D + k * D) for i in range(20) for k in range(5)]
    return tuple(BedSphere(index=k, centre=c, d=D) for k, c in enumerate(beds))


def _hopping(**kw):
    """Thrown along the rows at 0.8 m/s from 1.2 d_s above them, without a fluid: it hops some 20 d_b along them."""
    return SceneSpec(name="hop" + "".join(f"_{k}" for k in kw), d_s=D, rho_s=RHO,
                     state0=(-0.005, 1.2 * D, 0.0, 0.8, 0.0, 0.0, 0.0, 0.0, 0.0), bed=_row_bed(),
                     contact=ContactLaw(e=0.65, mu=0.3, beta0=0.0, tc=1e-4), dt=1e-4 / 25, t_max=0.5,
                     zone=(-D, 4 * D), stop_after_collisions=9, diagnostics=True, **kw)


def _pocket(**kw):
    r = D / math.sqrt(3.0)
    bed = tuple(BedSphere(index=k, centre=(r * math.cos(2 * math.pi * k / 3 + 0.3), 0.0,
                                           r * math.sin(2 * math.pi * k / 3 + 0.3)), d=D) for k in range(3))
    return SceneSpec(name="pocket" + "".join(f"_{k}" for k in kw), d_s=D, rho_s=RHO,
                     state0=(5e-5, (math.sqrt(2.0 / 3.0) + 0.1) * D, -3e-5, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0), bed=bed,
                     contact=ContactLaw(e=0.65, mu=0.1, beta0=0.0, tc=2e-4), dt=2e-4 / 50, t_max=1.0,
                     zone=(-D, 3 * D), stop=StopRules(stuck_speed=2e-3, stuck_time=0.02), **kw)


# -- the insertion rule, without YADE ------------------------------------------------------------------------------

@settings(max_examples=60, deadline=None)
@given(st.lists(st.tuples(st.floats(-1.0, 1.0), st.floats(-1.0, 1.0)), min_size=1, max_size=60),
       st.floats(0.05, 1.0))
def test_a_sphere_is_in_the_scene_before_the_particle_can_reach_it(turns, travel):
    """A random walk whose checks lie at most MAX_TRAVEL d_b apart: at every point between two checks, each sphere
    within contact reach horizontally was inserted at or before the check that began the stretch."""
    rng = np.random.default_rng(3)
    centres = np.column_stack([rng.uniform(-0.1, 0.1, 800), rng.normal(0.0, D / 3, 800), rng.uniform(-0.1, 0.1, 800)])
    reach = np.full(800, D)
    inserted = []
    bed = ss.OnDemandBed([{"index": k} for k in range(800)], centres, reach, D, lambda b: inserted.append(b["index"]))
    x = np.zeros(3)
    bed.refresh(tuple(x))
    for dx, dz in turns:
        length = math.hypot(dx, dz) or 1.0
        move = np.array([dx, 0.0, dz]) / length * travel * ss.MAX_TRAVEL * D
        for f in np.linspace(0.0, 1.0, 9):
            p = x + f * move
            near = np.flatnonzero(np.hypot(centres[:, 0] - p[0], centres[:, 2] - p[2]) < reach)
            assert set(near.tolist()) <= set(inserted)
        x = x + move
        bed.refresh(tuple(x))
    assert len(set(inserted)) == len(inserted)            # each sphere once


def test_on_demand_gap_is_exact_near_the_bed_and_a_lower_bound_far_from_it():
    rng = np.random.default_rng(5)
    centres = np.column_stack([rng.uniform(-0.05, 0.05, 300), np.zeros(300), rng.uniform(-0.05, 0.05, 300)])
    reach = np.full(300, D)
    bed = ss.OnDemandBed([{}] * 300, centres, reach, D, lambda b: None)
    for x in [(0.0, 1.05 * D, 0.0), (0.01, 1.3 * D, -0.02), (0.0, 4 * D, 0.0)]:
        bed.refresh(x)
        exact, off = ss.bed_gap(x, centres, reach)
        gap, off_od = bed.gap(x)
        assert off_od == off
        assert gap == (exact if exact < bed.cap else bed.cap)


def test_on_demand_is_refused_with_the_native_fluid_engine():
    with pytest.raises(ValueError, match="`bed_on_demand` needs `flow_engine` = 'python'"):
        SceneSpec(name="x", d_s=D, rho_s=RHO, state0=(0, D, 0, 0, 0, 0, 0, 0, 0), bed=_row_bed(decoys=False),
                  bed_on_demand=True, flow_engine="native")


# -- in YADE -----------------------------------------------------------------------------------------------------

@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    from yade_scenes.runner import find_yade, run_scenes

    find_yade()
    specs = [_hopping(), _hopping(bed_on_demand=True), _pocket(), _pocket(bed_on_demand=True)]
    res = run_scenes(specs, tmp_path_factory.mktemp("on_demand"), processes=2, timeout=300)
    return {s.name: r for s, r in zip(specs, res)}


@pytest.mark.yade
def test_a_grain_hopping_along_the_bed_meets_the_same_spheres_with_the_bed_on_demand(runs):
    ref, lazy = runs["hop"], runs["hop_bed_on_demand"]
    assert ref.status == lazy.status == "collisions", (ref.message, lazy.message, lazy.stderr)
    spheres = [c["bed_index"] for c in ref.collisions]
    assert [c["bed_index"] for c in lazy.collisions] == spheres
    assert len(set(spheres)) >= 8                                      # it travels along the rows
    # the same contacts; the summation order of YADE's forces differs in round-off, which each impact on a curved
    # surface amplifies: equal to 1e-12 over the first impacts, to 1e-6 s and 1e-4 m after nine
    for k, (a, b) in enumerate(zip(ref.collisions, lazy.collisions)):
        tol = 1e-12 if k < 3 else 1e-6
        assert b["t_start"] == pytest.approx(a["t_start"], abs=tol)
        assert np.allclose(b["v_after"], a["v_after"], rtol=0, atol=1e-3 if k >= 3 else 1e-9)
    assert np.allclose(lazy.final_state[:3], ref.final_state[:3], rtol=0, atol=1e-4)
    # the spheres it never came near stayed out of YADE's scene: the decoys, and the rows' far end
    in_scene = {b["index"] for b in lazy.bed_bodies}
    assert len(ref.bed_bodies) == 190 and len(in_scene) < 90
    assert not in_scene & set(range(90, 190))


@pytest.mark.yade
def test_a_pocket_landing_rests_in_the_same_place_with_the_bed_on_demand(runs):
    ref, lazy = runs["pocket"], runs["pocket_bed_on_demand"]
    assert ref.status == lazy.status == "stuck", (ref.message, lazy.message)
    assert [c["bed_index"] for c in lazy.collisions] == [c["bed_index"] for c in ref.collisions]
    assert np.allclose(lazy.final_state[:3], ref.final_state[:3], rtol=0, atol=1e-12)


# -- the downstream fan of the sticking part's exports -------------------------------------------------------------

def test_the_downstream_fan_covers_its_wedge_within_the_export_width():
    from types import SimpleNamespace

    from comparisons import dem_runs

    entry = SimpleNamespace(state0=np.array([0.01, 0.02, -0.003, 0.3, 0.0, 0.0, 0.0, 0.0, 0.0]))
    assert dem_runs.downstream_fan(entry, D, 0.0) == []
    points = np.array(dem_runs.downstream_fan(entry, D, 32.0))
    rel = points - [0.01, -0.003]
    assert (rel[:, 0] >= -2.5 * D).all() and (np.hypot(rel[:, 0], rel[:, 1]) <= 34.0 * D).all()
    assert len(points) == len({tuple(p) for p in points.tolist()})
    # every place of the wedge lies within the export's path width (2 d_b) of a fan point
    rng = np.random.default_rng(0)
    r = 32.0 * D * np.sqrt(rng.uniform(0, 1, 4000))
    a = np.radians(dem_runs.FAN_HALF_ANGLE) * rng.uniform(-1, 1, 4000)
    probe = np.column_stack([r * np.cos(a), r * np.sin(a)])
    nearest = np.sqrt(((probe[:, None, :] - rel[None, :, :]) ** 2).sum(axis=2)).min(axis=1)
    assert nearest.max() < 2.0 * D


def test_the_new_export_and_tc_row_options_name_their_bad_values():
    from comparisons import dem_runs, sticking
    from comparisons.config import ReportConfig
    from comparisons.sections import Preset

    base = dict(preset="test", seed=0, u_star=0.05, n_entries=1, tc=2e-4, t_max=1.0, sweep_tcs=(), n_sweep=0)
    with pytest.raises(ValueError, match=r"^`fan_reach` must be a number >= 0 bed diameters \(got -1.0\)$"):
        dem_runs.DemSetup(**base, fan_reach=-1.0)
    assert dem_runs.DemSetup(**base, fan_reach=0.0).fan_reach == 0.0
    config = Preset("quick", config=ReportConfig(sticking={"tc_check_entries": 101}))
    with pytest.raises(ValueError, match=r"^`tc_check_entries` must be an integer in \[0, yade_entries = 100\] "
                                         r"\(0: all of them; got 101\)$"):
        sticking.setup_for(config)
