"""The start conditions of salt_core.saltation.initial_state: each kind gives exactly the state it states.

The expected states are built here from the documented definitions (heights from the bed geometry, the launch
vector from its speed and angle, the saltating state from the source run's own records), not by calling the
function under test. Bounds of every [start] field are covered by tests/test_params.py's metadata walk.
"""

import math
import re

import numpy as np
import pytest

from salt_core.flow import log_law_velocity
from salt_core.params import SaltationParams, Start
from salt_core.saltation import JUMP_COLUMNS, SECTOR_COLUMNS, bed_zone, initial_state, simulate

P = SaltationParams()
D_S = P.particle.diameter
Y_RELEASE = 0.5 * P.bed.diameter + 2.0 * D_S + 0.5 * D_S   # height_rel = 2


def test_release_at_rest_is_the_old_default():
    assert initial_state(P).tolist() == [0.0, 0.5 * P.bed.diameter + 1.5 * D_S, 0.0] + [0.0] * 6


def test_release_at_the_fluid_velocity_with_spin():
    p = P.replace(start={"height_rel": 2.0, "velocity_rel": 0.5, "spin": -40.0})
    u = log_law_velocity(Y_RELEASE, P.flow.u_star, P.y_ref, P.y_r, P.flow.kappa)
    assert initial_state(p).tolist() == [0.0, Y_RELEASE, 0.0, 0.5 * u, 0.0, 0.0, 0.0, 0.0, -40.0]


@pytest.mark.parametrize("speed,angle", [(0.3, 30.0), (0.25, 45.0), (1.0, -20.0), (0.4, 90.0), (0.0, 10.0)])
def test_launch_gives_the_stated_vector_and_spin(speed, angle):
    p = P.replace(start={"kind": "launch", "height_rel": 2.0, "launch_speed": speed, "launch_angle": angle,
                         "spin": 120.0, "velocity_rel": 1.5})   # velocity_rel is a release field: not read
    s = initial_state(p)
    a = math.radians(angle)
    assert s.tolist() == [0.0, Y_RELEASE, 0.0, speed * math.cos(a), speed * math.sin(a), 0.0, 0.0, 0.0, 120.0]
    assert math.hypot(s[3], s[4]) == pytest.approx(speed, rel=1e-15, abs=1e-18)
    if speed > 0:
        assert math.degrees(math.atan2(s[4], s[3])) == pytest.approx(angle, abs=1e-12)


def test_simulate_starts_from_the_launch_state():
    p = P.replace(start={"kind": "launch", "height_rel": 3.0, "launch_speed": 0.3, "launch_angle": 60.0,
                         "spin": -10.0}, numerics={"max_jumps": 2})
    run = simulate(p, 1)
    assert run.state0.tolist() == initial_state(p).tolist()
    # the first recorded step leaves the start along the launch direction
    dx, dy = run.path[0, 1] - run.state0[0], run.path[0, 2] - run.state0[1]
    assert math.degrees(math.atan2(dy, dx)) == pytest.approx(60.0, abs=0.5)


def _source_takeoff(p, jump):
    """The source run's exit state after the take-off of ``jump`` (1-based), from its own records: jump n takes
    off from the entry where jump n - 1 landed (jump 1: the first entry with a collision)."""
    src = simulate(p.replace(flow={"u_star": p.start.source_u_star}, start=Start(),
                             numerics={"max_jumps": jump}), np.random.default_rng(p.start.source_seed),
                   record_path=False)
    if jump == 1:
        entry = int(np.flatnonzero(src.sectors[:, SECTOR_COLUMNS.index("collisions")] > 0)[0])
    else:
        entry = int(src.jumps[jump - 2, JUMP_COLUMNS.index("sector")])
    return src, entry, src.exit_state(entry)


@pytest.mark.parametrize("jump,seed", [(1, 0), (3, 5), (10, 2)])
def test_saltating_start_is_the_source_take_off(jump, seed):
    p = P.replace(start={"kind": "saltating", "source_u_star": 0.1, "source_jump": jump, "source_seed": seed})
    src, entry, exit_state = _source_takeoff(p, jump)
    t_exit = src.sectors[entry, SECTOR_COLUMNS.index("t_exit")]
    takeoff, landing = src.jumps[jump - 1, [JUMP_COLUMNS.index("t_start"), JUMP_COLUMNS.index("t_end")]]
    assert takeoff < t_exit < landing
    s = initial_state(p)
    y_high = bed_zone(p)[1]
    assert s[:3].tolist() == [0.0, y_high, 0.0]
    assert s[3:].tolist() == exit_state[3:].tolist()          # velocity and spin, bitwise
    assert exit_state[1] == pytest.approx(y_high, abs=1e-9)   # it was on the zone top
    assert s[4] > 0.0                                         # moving up, away from the bed


def test_saltating_start_runs_and_its_first_landing_is_not_a_jump():
    p = P.replace(start={"kind": "saltating", "source_u_star": 0.1, "source_jump": 5}, flow={"u_star": 0.1},
                  numerics={"max_jumps": 3})
    run = simulate(p, 4)
    assert run.state0.tolist() == initial_state(p).tolist()
    assert run.status == "max_jumps" and len(run.jumps) == 3
    # the first jump takes off from the first landing, after the flight from the start
    assert run.jump("t_start")[0] > run.sectors[0, SECTOR_COLUMNS.index("t_entry")]


def test_a_saltating_start_whose_source_sticks_is_refused():
    p = P.replace(start={"kind": "saltating", "source_u_star": 0.03, "source_jump": 4, "source_seed": 7})
    message = ("`start.source_jump` = 4 is not reached: the source run (u* = 0.03 m/s, seed 7) ended stuck after 0 "
               "jumps; choose a smaller `start.source_jump`, a larger `start.source_u_star` or another "
               "`start.source_seed`")
    with pytest.raises(ValueError, match=re.escape(message)):
        initial_state(p)
    with pytest.raises(ValueError, match=re.escape(message)):
        simulate(p, 0)


@pytest.mark.parametrize("values,message", [
    ({"kind": "shot"}, "`start.kind` must be one of 'release', 'launch', 'saltating' (got 'shot')"),
    ({"launch_angle": 90.5}, "`start.launch_angle` must be in [-90, 90] deg (got 90.5 deg)"),
    ({"launch_speed": -0.1}, "`start.launch_speed` must be in [0, 20] m/s (got -0.1 m/s)"),
    ({"spin": 2e4}, "`start.spin` must be in [-10000, 10000] rad/s (got 20000.0 rad/s)"),
    ({"source_u_star": 0.0}, "`start.source_u_star` must be in (0, 2] m/s (got 0.0 m/s)"),
    ({"source_jump": 0}, "`start.source_jump` must be in [1, 10000] (got 0)"),
    ({"source_seed": -1}, "`start.source_seed` must be in [0, 9.22337e+18] (got -1)"),
    ({"source_jump": 2.0}, "`start.source_jump` must be an integer (got 2.0)"),
])
def test_start_fields_out_of_bounds_are_refused_with_the_field_value_and_range(values, message):
    with pytest.raises(ValueError, match=re.escape(message)):
        P.replace(start=values)


def test_start_round_trips_through_toml(tmp_path):
    from salt_core.params import dumps_toml, load_toml
    p = P.replace(start={"kind": "saltating", "source_u_star": 0.08, "source_jump": 12, "source_seed": 2**63 - 1,
                         "launch_angle": -45.0, "spin": 3.5})
    path = tmp_path / "p.toml"
    path.write_text(dumps_toml(p))
    assert load_toml(path) == p


@pytest.mark.parametrize("bed", ["hexagonal", "cubic"])
@pytest.mark.parametrize("definition", ["zone_exit", "flight"])
@pytest.mark.parametrize("kind", ["release", "launch", "saltating"])
def test_every_start_with_every_jump_definition_and_bed(kind, definition, bed):
    # a flight-definition hop may take off and land inside the bed zone: the saltating start takes the source
    # run's paper jumps all the same (its state on the zone top), so the start does not depend on the definition
    start = {"kind": kind, "source_u_star": 0.1, "source_jump": 6}
    p = P.replace(start=start, jumps={"definition": definition}, bed={"kind": bed},
                  flow={"u_star": 0.1}, numerics={"max_jumps": 8})
    paper = p.replace(jumps={"definition": "zone_exit"})
    assert initial_state(p).tolist() == initial_state(paper).tolist()
    for seed in range(6):
        run = simulate(p, seed)
        assert run.status in ("max_jumps", "stuck", "passed_through"), (seed, run.status, run.reason)
        if kind == "saltating":
            assert run.state0[1] == bed_zone(p)[1] and run.state0[4] > 0.0
