"""Hard cases of the saltation loop on beds of known geometry (``simulate(..., bed=centres)``).

Each case is built so that the right answer is known: symmetric pockets, a tangent (grazing) path, a start exactly
at contact, inelastic collapse, rolling over a crest. numerics.max_steps and t_max bound every run, so none can
hang.
"""

import math

import numpy as np
import pytest

from salt_core.params import SaltationParams
from salt_core.saltation import COLLISION_COLUMNS, bed_zone, simulate

D = 5e-3
RC = D          # contact distance (d_s + d_b)/2 for d_s = d_b = D
G = 9.81
NO_FLUID = {"drag": False, "shear_lift": False, "magnus": False, "spin_torque": False}
COL = COLLISION_COLUMNS.index


def _still(**changes):
    """No flow and no fluid force but buoyancy and added mass: the particle moves under gravity alone."""
    base = dict(flow={"u_star": 0.0}, forces=NO_FLUID, numerics={"max_jumps": 20, "t_max": 2.0})
    for key, value in changes.items():
        base[key] = {**base.get(key, {}), **value}
    return SaltationParams().replace(**base)


def _drop(x, z, height):
    """At rest, centre ``height`` above y = 0."""
    return np.array([x, height, z, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0])


POCKETS = {
    2: np.array([[-0.6 * D, 0.0, 0.0], [0.6 * D, 0.0, 0.0]]),
    3: np.array([[D / math.sqrt(3) * math.cos(a), 0.0, D / math.sqrt(3) * math.sin(a)]
                 for a in (0.3, 0.3 + 2 * math.pi / 3, 0.3 + 4 * math.pi / 3)]),
}


@pytest.mark.parametrize("n", [2, 3])
def test_vertical_drop_into_symmetric_pocket_rebounds_vertically(n):
    """Both (all three) spheres are hit at one instant and resolved together: no sideways kick, no spin."""
    p = _still(contact={"restitution": 0.65, "friction": 0.3}, numerics={"t_max": 0.05})
    run = simulate(p, 0, state0=_drop(0.0, 0.0, 1.5 * D), bed=POCKETS[n])
    first = run.collisions[run.collisions[:, COL("t")] == run.collisions[0, COL("t")]]
    assert len(first) == n
    assert np.all(first[:, COL("simultaneous")] == n)
    assert sorted(first[:, COL("sphere")].astype(int)) == list(range(n))
    v_in = first[0, COL("vx"):COL("vz") + 1]
    v_out = first[0, COL("vx_after"):COL("vz_after") + 1]
    w_out = first[0, COL("wx_after"):COL("wz_after") + 1]
    speed = abs(v_in[1])
    assert v_out[1] > 0.0
    assert abs(v_out[0]) <= 1e-12 * speed and abs(v_out[2]) <= 1e-12 * speed
    assert np.all(np.abs(w_out) <= 1e-9 * speed / D)


def test_pocket_drop_with_frictionless_plastic_contacts_ends_stuck_in_place():
    """e = 0: the drop stops dead in the 3-sphere pocket, at its centre."""
    p = _still(contact={"restitution": 0.0, "friction": 0.5}, numerics={"t_max": 0.5})
    run = simulate(p, 0, state0=_drop(0.0, 0.0, 1.2 * D), bed=POCKETS[3])
    assert run.status == "stuck", run.message
    assert np.hypot(run.final_state[0], run.final_state[2]) <= 1e-9 * D
    assert run.final_state[1] == pytest.approx(math.sqrt(RC ** 2 - D ** 2 / 3), rel=1e-9)


def _tangent_launch(miss, x0=-3 * D):
    """A free parabola whose apex lies ``miss`` above the top contact point of a sphere at the origin."""
    apex = RC + miss
    vx = 0.4
    t_up = -x0 / vx
    # gravity reduced by buoyancy; added mass slows it further: use the model's own vertical acceleration
    return x0, apex, vx, t_up


def _grazing_run(miss_rel, h_max):
    p = _still(contact={"restitution": 1.0, "friction": 0.0}, numerics={"t_max": 0.2, "max_jumps": 1})
    from salt_core.motion import mass_properties
    from salt_core.saltation import model_vector
    m, m_f, big_m, _ = mass_properties(model_vector(p))
    g_eff = (m - m_f) * G / big_m
    x0, apex, vx, t_up = _tangent_launch(miss_rel * RC)
    vy = g_eff * t_up
    y0 = apex - 0.5 * g_eff * t_up ** 2
    assert y0 < bed_zone(p)[1]    # starts inside the bed zone: only the event guard can see the contact
    state0 = np.array([x0, y0, 0.0, vx, vy, 0.0, 0.0, 0.0, 0.0])
    return simulate(p, 0, state0=state0, bed=np.zeros((1, 3)), h_max=h_max)


@pytest.mark.parametrize("h_max", [math.inf, 1.0])
def test_grazing_contact_is_found_however_long_the_steps(h_max):
    """The path dips 1e-7 R_c into the contact sphere over a chord of ~1e-3 R_c: the step guard must catch it."""
    run = _grazing_run(-1e-7, h_max)
    assert len(run.collisions) >= 1
    first = run.collisions[0]
    assert int(first[COL("sphere")]) == 0
    assert first[COL("ny")] == pytest.approx(1.0, abs=1e-3)
    assert abs(first[COL("x")]) <= 1e-3 * D


def test_path_just_above_the_sphere_is_not_a_contact():
    run = _grazing_run(+1e-7, math.inf)
    assert len(run.collisions) == 0


def test_start_exactly_at_contact():
    """Touching and approaching: the collision is at the start time. Touching and separating: none at all."""
    p = _still(contact={"restitution": 0.8, "friction": 0.2}, numerics={"t_max": 0.05})
    bed = np.zeros((1, 3))
    n = np.array([0.6, 0.8, 0.0])
    pos = RC * n
    approaching = simulate(p, 0, state0=np.r_[pos, -0.3 * n, 0, 0, 0], bed=bed)
    assert len(approaching.collisions) >= 1
    assert approaching.collisions[0, COL("t")] == 0.0
    v_after = approaching.collisions[0, COL("vx_after"):COL("vz_after") + 1]
    assert v_after @ n == pytest.approx(0.8 * 0.3, rel=1e-12)
    separating = simulate(p, 0, state0=np.r_[pos, 0.3 * n, 0, 0, 0], bed=bed)
    assert len(separating.collisions) == 0


def test_inelastic_collapse_ends_stuck_in_finite_time():
    """e = 0.1, no flow, a random bed: the bounces shorten geometrically; the run ends stuck, far below the cap."""
    p = _still(contact={"restitution": 0.1, "friction": 0.3}, numerics={"t_max": 2.0, "max_collisions": 2000})
    for seed in range(5):
        run = simulate(p, seed)
        assert run.status == "stuck", (seed, run.message)
        assert len(run.collisions) < 200
        assert run.t_end < 1.0


def _ridge(n=9):
    """A row of touching spheres along x, crests at y = 0."""
    return np.array([[k * D, 0.0, 0.0] for k in range(n)])


@pytest.mark.filterwarnings("ignore::salt_core.params.PhysicsWarning")
def test_rolling_over_crests_under_a_strong_flow_is_not_stuck():
    """A particle set in the saddle between two ridge spheres is driven over the next crests by the flow."""
    p = SaltationParams().replace(flow={"u_star": 0.12}, forces={"shear_lift": False, "magnus": False},
                                  numerics={"t_max": 0.5, "max_jumps": 50})
    saddle = np.array([0.5 * D, math.sqrt(RC ** 2 - (0.5 * D) ** 2), 0.0, 0, 0, 0, 0, 0, 0])
    run = simulate(p, 0, state0=saddle, bed=_ridge())
    assert run.status != "stuck", run.message
    assert run.path[:, 1].max() > 2.5 * D   # over the crests of spheres 1 and 2
    weak = simulate(p.replace(flow={"u_star": 0.01}), 0, state0=saddle, bed=_ridge())
    assert weak.status == "stuck", weak.message   # the same saddle holds against a weak flow


def test_small_particle_passes_between_bed_spheres():
    """d_s = d_b/10 dropped without flow slips through the gaps of some random sectors: a status, not a crash."""
    p = _still(particle={"diameter": 0.5e-3}, contact={"restitution": 0.5, "friction": 0.3},
               numerics={"t_max": 1.0})
    statuses = [simulate(p, seed).status for seed in range(12)]
    assert "passed_through" in statuses
    assert "failed" not in statuses


def test_many_extensions_in_one_entry():
    """A grain rolling along a regular bed (sigma = 0) under a flow that cannot lift it travels many lattice
    cells in one entry: the sector is extended again and again, ahead of the particle, never missing a sphere."""
    p = SaltationParams().replace(flow={"u_star": 0.05}, forces={"shear_lift": False, "magnus": False},
                                  bed={"sigma_rel": 0.0, "y0_half_range_rel": 0.0},
                                  contact={"restitution": 0.1, "friction": 0.3},
                                  start={"height_rel": 0.05, "velocity_rel": 1.0},
                                  numerics={"t_max": 1.0, "max_jumps": 5, "max_extensions": 200})
    run = simulate(p, 4)
    assert run.status != "failed", run.message
    assert run.sectors[:, 11].max() >= 5
    # no sphere was missed: the particle never overlaps a sphere of the extended sector
    spheres = run.sector_spheres(0)
    entry = run.path[run.path[:, 0] >= run.sectors[0, 0]]
    end = run.sectors[1, 0] if len(run.sectors) > 1 else np.inf
    entry = entry[entry[:, 0] < end]
    dist = np.linalg.norm(entry[:, None, 1:4] - spheres[None, :, :], axis=2)
    assert dist.min() >= RC * (1 - 1e-6)


@pytest.mark.filterwarnings("ignore::salt_core.params.PhysicsWarning")
@pytest.mark.parametrize("kind", ["hexagonal", "cubic"])
@pytest.mark.parametrize("u_star, d_s", [(0.025, 5e-3), (0.04, 5e-3), (0.1, 5e-3), (0.027, 1e-3)])
def test_no_failed_runs_across_regimes(kind, u_star, d_s):
    """Below, near and above threshold, 5 mm and 1 mm grains, both beds: every run ends with a physical status.

    These regimes once exhausted the collision cap or the step budget by contact modes cycling without time
    passing (groove <-> lift-off, sliding into a second sphere, a tangent motion's round-off approach)."""
    p = SaltationParams().replace(flow={"u_star": u_star}, particle={"diameter": d_s}, bed={"kind": kind},
                                  start={"velocity_rel": 1.0}, numerics={"max_jumps": 50, "t_max": 10.0})
    statuses = [simulate(p, seed, record_path=False).status for seed in range(60)]
    assert "failed" not in statuses


@pytest.mark.filterwarnings("ignore::salt_core.params.PhysicsWarning")
@pytest.mark.parametrize("kind", ["hexagonal", "cubic"])
def test_a_release_inside_a_sphere_of_the_release_sector_is_lifted_onto_it_and_no_path_overlaps(kind):
    """A 1 mm grain released 1 d_s above the mean bed top can lie inside a raised sphere of the release sector
    (3 sigma = d_b above the mean). It is lifted vertically onto it; and no point of any path (steps and events)
    lies inside a sphere of its own bed entry."""
    p = SaltationParams().replace(flow={"u_star": 0.04}, particle={"diameter": 1e-3}, bed={"kind": kind},
                                  start={"velocity_rel": 1.0}, numerics={"max_jumps": 20, "t_max": 2.0})
    rc = 0.5 * (1e-3 + p.bed.diameter)
    lifted = 0
    for seed in range(40):
        run = simulate(p, seed, record_path=True)
        assert run.status != "failed", run.message
        start = run.entry_state(0)
        assert start[1] >= run.state0[1]
        np.testing.assert_array_equal(np.delete(start, 1), np.delete(run.state0, 1))
        if start[1] > run.state0[1]:
            lifted += 1
            gaps = np.linalg.norm(run.sector_spheres(0) - start[:3], axis=1) - rc
            assert abs(gaps.min()) <= 1e-12 * rc   # touching the sphere it was lifted onto
        bounds = list(run.sectors[:, 0]) + [np.inf]
        for s in range(len(run.sectors)):
            pts = run.path[(run.path[:, 0] >= bounds[s]) & (run.path[:, 0] < bounds[s + 1]), 1:4]
            if len(pts):
                dist = np.linalg.norm(pts[:, None, :] - run.sector_spheres(s)[None], axis=2)
                assert dist.min() >= rc * (1 - 1e-6), (seed, s)   # (enduring contact: round-off)
    assert lifted >= 1


def _touching_three(centres, rc):
    """The upper of the two points at distance rc from three sphere centres (trilateration)."""
    c = np.asarray(centres, dtype=float)
    ex = (c[1] - c[0]) / np.linalg.norm(c[1] - c[0])
    i = ex @ (c[2] - c[0])
    ey = c[2] - c[0] - i * ex
    ey /= np.linalg.norm(ey)
    ez = np.cross(ex, ey)
    d = np.linalg.norm(c[1] - c[0])
    j = ey @ (c[2] - c[0])
    x = d / 2
    y = (i * i + j * j) / (2 * j) - i * x / j
    z = math.sqrt(rc * rc - x * x - y * y)
    return max((c[0] + x * ex + y * ey + s * z * ez for s in (1.0, -1.0)), key=lambda q: q[1])


@pytest.mark.filterwarnings("ignore::salt_core.params.PhysicsWarning")
@pytest.mark.parametrize("rtol", [1e-8, 1e-7, 3e-7])
@pytest.mark.parametrize("spin", [(0.0, 0.0, 0.0), (-13.0, -7.6, -118.0)])
def test_grain_at_rest_in_a_three_sphere_pocket_whose_motions_are_all_blocked_is_stuck(spin, rtol):
    """A 0.5 mm grain at rest against three spheres, one of them above its centre (the pocket of a random run
    at 1.2 u*c). The three normal forces cannot balance the flow (the upper sphere would have to pull), so
    friction does not hold it, but every motion the contact modes offer runs into a third sphere at once.
    Spinning, it once cycled through thousands of zero-time contacts until a buffer was full; at rest, a groove
    that ran into the third sphere stopped every step after 1e-14 s until the collision cap; and at rtol 1e-7
    the cycle's events came 1.4e-14 s apart with a step between them, which reset the count of events without
    time passing (they are now counted from the last event, by the distance the centre moved). It is stuck."""
    p = SaltationParams().replace(particle={"diameter": 0.5e-3}, bed={"diameter": 0.5e-3},
                                  numerics={"max_jumps": 40, "rtol": rtol})
    p = p.replace(flow={"u_star": 1.2 * p.critical_shear_velocity})
    rc = 0.5e-3
    bed = np.array([[0.0304, 0.0601, -0.4708], [0.4075, 0.4778, -0.1426], [0.3119, 0.0481, 0.3482]]) * 1e-3
    centre = _touching_three(bed, rc)
    np.testing.assert_allclose(np.linalg.norm(bed - centre, axis=1), rc, rtol=1e-14)
    run = simulate(p, 0, bed=bed, state0=np.r_[centre, 0.0, 0.0, 0.0, spin], record_path=False)
    assert run.status == "stuck", run.message
    assert len(run.collisions) < 1000
    assert np.linalg.norm(run.final_state[3:6]) < p.numerics.rest_speed_rel * math.sqrt(9.81 * 0.5e-3)
    assert np.linalg.norm(run.final_state[:3] - centre) < 1e-9 * rc


# a pocket of a random run (0.5 mm grain and bed, 1.2 u*c, seed 37): the grain comes to rest against spheres 0-2
SLOW_POCKET_STATE = np.array([7.0058782733615071e-02, 2.1103520561920107e-04, -7.5573848451404909e-03,
                              3.4401536004620312e-05, 3.9645962736758116e-05, -1.1336579322319266e-05,
                              -1.4547992559226508e+01, -1.3185228050342168e+01, -1.5778472840582964e+02])
SLOW_POCKET_BED = np.array([[7.0457210315602453e-02, 4.5930425111995117e-04, -7.7294834882433196e-03],
                            [7.0063045549843106e-02, 7.0161147747012522e-05, -8.0371101084078991e-03],
                            [7.0387880230539254e-02, 1.7852056554211900e-05, -7.2343134777366966e-03],
                            [6.9993715464779907e-02, -2.9079208413776599e-04, -7.5419400979012761e-03],
                            [6.9924385379716708e-02, 3.0579849182620577e-04, -7.0467700873946531e-03],
                            [6.9599550699020574e-02, 1.2354789581386265e-04, -7.8495667180658556e-03],
                            [6.9530220613957361e-02, -1.3096464399881897e-04, -7.3543967075592334e-03]])


@pytest.mark.filterwarnings("ignore::salt_core.params.PhysicsWarning")
@pytest.mark.parametrize("rtol", [1e-8, 1e-7, 3e-7])
def test_a_grain_at_rest_whose_contact_modes_cycle_nanoseconds_apart_is_stuck(rtol):
    """Touching three spheres at 4e-5 m/s and spinning, the grain slows to rest while its contact modes cycle
    (groove, three-sphere collision, groove) with events 1.6 and 6.3 ns apart: time passes, but the centre moves
    by 1e-17 m per cycle. Counted as cycling by the time between the events, it ran to the collision cap at every
    tolerance; counted by the distance moved (less than 1e-9 d_s), it is stuck after 68 collisions."""
    p = SaltationParams().replace(particle={"diameter": 0.5e-3}, bed={"diameter": 0.5e-3},
                                  numerics={"max_jumps": 40, "rtol": rtol})
    p = p.replace(flow={"u_star": 1.2 * p.critical_shear_velocity})
    gaps = np.linalg.norm(SLOW_POCKET_BED[:3] - SLOW_POCKET_STATE[:3], axis=1) - 0.5e-3
    assert np.all(np.abs(gaps) < 1e-15)
    run = simulate(p, 0, state0=SLOW_POCKET_STATE, bed=SLOW_POCKET_BED, record_path=False)
    assert run.status == "stuck", run.message
    assert len(run.collisions) < 200
    assert np.linalg.norm(run.final_state[:3] - SLOW_POCKET_STATE[:3]) < 1e-3 * 0.5e-3


@pytest.mark.filterwarnings("ignore::salt_core.params.PhysicsWarning")
def test_a_jump_takes_off_where_the_particle_lets_go_of_the_sphere_it_rolled_on():
    """Set at rest on the upstream side of a raised sphere (e = 0: the first contact is plastic), a strong flow
    rolls the grain over it until the normal force vanishes. That lift-off, not the collision at t = 0, is the
    take-off of the jump: it is later than every collision before it, and there the centre is at the contact
    distance of the raised sphere."""
    p = SaltationParams().replace(flow={"u_star": 0.2}, contact={"restitution": 0.0, "friction": 0.5},
                                  numerics={"t_max": 1.0, "max_jumps": 3})
    bed = np.array([[0.0, D, 0.0]] + [[k * D, 0.0, 0.0] for k in range(2, 80)])
    start = np.array([-RC * math.sin(0.3), D + RC * math.cos(0.3), 0, 0, 0, 0, 0, 0, 0])
    run = simulate(p, 0, state0=start, bed=bed)
    assert len(run.jumps) >= 1
    t0 = run.jump("t_start")[0]
    before = run.collisions[run.collisions[:, COL("t")] <= t0]
    assert len(before) >= 1 and t0 > before[:, COL("t")].max()
    at = run.path[run.path[:, 0] == t0][0, 1:4]
    assert np.linalg.norm(at - bed[0]) == pytest.approx(RC, rel=1e-9)
    assert run.jump("x_start")[0] == pytest.approx(at[0], rel=1e-12)


@pytest.mark.parametrize("bed, message", [
    (np.zeros((2, 2)), r"`bed` must be an \(n, 3\) array of sphere centres \[m\] with 1 <= n <= 4096 \(got shape "
                       r"\(2, 2\)\)"),
    (np.zeros((0, 3)), r"`bed` must be an \(n, 3\) array .* \(got shape \(0, 3\)\)"),
    (np.zeros((4097, 3)), r"with 1 <= n <= 4096 \(got shape \(4097, 3\)\)"),
    ([[0.0, math.nan, 0.0]], r"`bed` sphere centres must be finite \[m\]"),
    ([[0.0, 0.0, 0.0], [D, 0.02, 0.0]], r"`bed` sphere 1 at y = 0.02 m is outside the bed zone: its top contact "
                                        r"level y \+ \(d_s\+d_b\)/2 must lie in \[-0.01, 0.011\] m"),
    ([[0.0, -0.016, 0.0]], r"`bed` sphere 0 at y = -0.016 m is outside the bed zone"),
])
def test_fixed_bed_is_validated(bed, message):
    with pytest.raises(ValueError, match=message):
        simulate(_still(), 0, bed=bed)


def test_a_deep_sphere_of_a_fixed_bed_is_touched_from_above():
    # its centre's contact level below the zone's bottom, its top inside: a grain falling onto it lands on it
    run = simulate(_still(), 0, bed=[[0.0, -0.0102, 0.0]], state0=[0, 0.0, 0, 0, 0, 0, 0, 0, 0])
    assert len(run.collisions) >= 1


@pytest.mark.filterwarnings("ignore::salt_core.params.PhysicsWarning")
def test_a_grain_sliding_between_two_spheres_whose_modes_cycle_without_time_passing_goes_on():
    """A 1 mm grain on the cubic bed (u* = 0.0225 m/s, seed 6; found by a 1 600-run sweep): sliding on one sphere
    ran into a second, and sliding on that one into the first, at 1.6 mm/s. Neither pressed the grain at once, so
    no groove was tried, and the contact events followed each other at one instant up to the collision cap
    (failed, 4 090 collisions). After MAX_STALLED such events the groove of the two touching spheres is now taken
    for one step, whatever its forces: the run ends stuck after 18 jumps and 202 collisions. (A seed's run: the
    cycle is reached with the numerics of the day; the test still asks that this run ends with a physical status.)"""
    d = 1e-3
    p = SaltationParams().replace(particle={"diameter": d}, bed={"diameter": d, "kind": "cubic"},
                                  flow={"u_star": 0.05 * 0.45}, start={"velocity_rel": 1.0},
                                  numerics={"max_jumps": 50, "t_max": 10.0})
    run = simulate(p, 6, record_path=False)
    assert run.status in ("stuck", "max_jumps", "time_limit"), run.message
    assert run.counters["collisions"] < 1000
