"""Identical beds in both models: salt_core runs on exactly the exported spheres, and the export grows along the
path of a grain that goes over its edge (a constructed roll-out), in salt_core and in YADE (marked ``yade``)."""

import numpy as np
import pytest

from comparisons import dem_runs

D = 0.005


@pytest.fixture(scope="module")
def rollout():
    """A grain that lands on a lone 19-sphere sector, hops off downstream and would come down beyond any ring of
    margin: entering 1 d_b upstream of the centre, 2 mm over the sphere tops, at 0.1 m/s in the u* = 0.07 m/s flow."""
    from salt_core import bed
    from salt_core.saltation import COLLISION_COLUMNS, BedEntry

    params = dem_runs.dem_params(0.07)
    sector = bed.build_sector(np.random.default_rng(3), bed.HEXAGONAL, D, D / 3, 0.0, 0.0)
    entry = BedEntry(index=0, sector=sector, t0=1.0, state0=np.array([-D, 0.007, 0, 0.1, -0.01, 0, 0, 0, 0]),
                     outcome="left_zone", collisions=np.empty((0, len(COLLISION_COLUMNS))))
    setup = dem_runs.DemSetup(preset="test", seed=0, u_star=0.07, n_entries=1, tc=5e-5, t_max=0.2, sweep_tcs=(),
                              n_sweep=0, margin_rings=1)
    return params, entry, setup


def test_salt_core_runs_on_exactly_the_exported_spheres(rollout):
    params, entry, setup = rollout
    spec, record = dem_runs.identical_bed_pair(setup, params, entry, 0, "e")
    assert [tuple(b) for b in record.bed] == [b.centre for b in spec.bed]
    assert record.n_sector == 19 and record.n_margin == len(spec.bed) - 19 - len(record.dropped)
    # every sphere salt_core hit is one of the scene's, under the scene's index
    indices = {b.index for b in spec.bed}
    assert record.collisions and all(c["sphere"] in indices for c in record.collisions)


def test_salt_core_grain_going_over_the_edge_widens_the_export_along_its_path(rollout):
    params, entry, setup = rollout
    spec0 = dem_runs._entry_spec(setup, params, entry, 0, 1, "ring", [])
    _, fixed0, _, _ = dem_runs.fixed_bed_run(entry, spec0, params)
    assert fixed0.outcome == "passed_through"     # the constructed case: one ring is not enough
    spec, record = dem_runs.identical_bed_pair(setup, params, entry, 0, "e")
    assert record.outcome != "passed_through"
    assert len(record.margin_path) > 0 and len(spec.bed) > len(spec0.bed)
    # the ring's spheres are kept as they were; the added ones lie downstream, where the grain went
    assert [b.centre for b in spec.bed[:len(spec0.bed)]] == [b.centre for b in spec0.bed]
    added = np.array([b.centre for b in spec.bed[len(spec0.bed):]])
    assert added[:, 0].min() > 0.0


@pytest.mark.yade
def test_entry_run_re_exports_until_no_dem_grain_leaves_the_bed(rollout, monkeypatch, tmp_path):
    from salt_core import saltation
    from yade_scenes.runner import find_yade, run_scenes

    find_yade()
    params, entry, setup = rollout
    # the constructed case: on the sector and its ring the DEM grain goes over the edge
    ring = dem_runs._entry_spec(setup, params, entry, 0, 1, "ring", [])
    assert run_scenes([ring], tmp_path / "ring", processes=1)[0].status == "left_bed"
    monkeypatch.setattr(saltation, "bed_entries", lambda p, rng, n: [entry])

    class Preset:
        name, seed, processes = "test", 0, 1

        @staticmethod
        def seed_sequence(key):
            return np.random.SeedSequence(0)

    run = dem_runs.entry_run(Preset(), tmp_path / "part", setup)
    pair = run.pairs[0]
    assert pair.scene.status not in ("left_bed", "failed"), (pair.scene.status, pair.scene.message)
    assert pair.entry.outcome != "passed_through"
    assert len(ring.bed) < len(pair.entry.bed)
    assert pair.scene.collisions and pair.entry.collisions


def test_a_bed_bigger_than_salt_cores_fixed_bed_loses_its_spheres_farthest_from_the_path(rollout, monkeypatch):
    from salt_core import saltation
    from salt_core.layouts import SECT_T_EXIT

    MAX_CANDIDATES = 256   # a small limit of the fixed bed, so that this bed exceeds it
    monkeypatch.setattr(saltation, "MAX_FIXED_BED", MAX_CANDIDATES)
    params, entry, setup = rollout
    big = dem_runs._entry_spec(setup, params, entry, 0, 9, "big", [])
    assert len(big.bed) > MAX_CANDIDATES
    spec, fixed, dropped, _ = dem_runs.fixed_bed_run(entry, big, params)
    assert len(spec.bed) == MAX_CANDIDATES and len(dropped) == len(big.bed) - MAX_CANDIDATES
    x0, z0 = entry.state0[0], entry.state0[2]   # the random run's path here: its entry state (no collisions)
    far = {b.index: np.hypot(b.centre[0] - x0, b.centre[2] - z0) for b in big.bed}
    assert min(far[k] for k in dropped) >= max(far[b.index] for b in spec.bed)
    assert all(b.index < 19 or b.margin for b in spec.bed) and sum(b.index < 19 for b in spec.bed) == 19


def test_each_widening_reaches_twice_as_far_ahead_of_the_dem_grain():
    from types import SimpleNamespace

    # a grain hopping on along the bed at 0.2 m/s: 0.1 s of travel is 4 d_b, then 8, 16, ... with each attempt
    result = SimpleNamespace(samples=[[0.0, 0.0, 0.0, 0.0]], final_state=[0.01, 0.0, 0.0, 0.2, 0.0, 0.0])
    reach = [max(x for x, _ in dem_runs.dem_path(result, D, 2.0 ** k)) - 0.01 for k in range(4)]
    assert reach == pytest.approx([4 * D, 8 * D, 16 * D, 32 * D])
    assert all(z == 0.0 for _, z in dem_runs.dem_path(result, D, 8.0))


def _records(pairs):
    from types import SimpleNamespace

    return [SimpleNamespace(outcome=fixed, random_outcome=random) for fixed, random in pairs]


def test_margin_cells_pair_the_two_beds_and_leave_out_runs_cut_inside_the_entry():
    records = _records([("left_zone", "left_zone")] * 5 + [("stuck", "stuck")] * 2 + [("left_zone", "stuck")]
                       + [("stuck", "left_zone")] * 3 + [("left_zone", "run_ended")] * 4 + [("open", "stuck")])
    assert dem_runs.margin_cells(records, "left_zone") == ((5, 1, 3, 2), 5)
    assert dem_runs.margin_cells(records, "stuck") == ((2, 3, 1, 5), 5)


def test_margin_check_passes_on_concordant_beds_and_fails_on_a_shifted_one():
    # a random-bed run cut at the end of its trajectory is censored, not a different outcome
    same = dem_runs.margin_check(_records([("left_zone", "left_zone")] * 2956 + [("stuck", "stuck")] * 27
                                          + [("left_zone", "run_ended")] * 17), "left_zone", "the entries")
    assert same.passed
    assert "2956/2983 on the exported bed, 2956/2983 on the random bed" in same.value
    assert "censored (left out): 17," in same.detail
    # 40 more entries leave the zone on the exported bed than on the random one, none the other way
    shifted = dem_runs.margin_check(_records([("left_zone", "left_zone")] * 200 + [("left_zone", "stuck")] * 40
                                             + [("stuck", "stuck")] * 60), "left_zone", "the entries")
    assert not shifted.passed
    assert "difference +13.33 points" in shifted.value
    # judged at 99 % when it is one of five checks
    assert "99 % paired interval" in dem_runs.margin_check(_records([("stuck", "stuck")]), "stuck", "x", 5).tolerance
    assert not dem_runs.margin_check([], "stuck", "x").passed
