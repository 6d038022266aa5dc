"""The speed part at the tiny preset: YADE's scenes run from a process of their own beside the salt_core and
solve_ivp timing and come back into the tables and checks; without YADE, the salt_core results still stand."""

import pytest

from comparisons import speed
from comparisons.sections import Preset
from yade_scenes.runner import find_yade

YADE_TIMING = "YADE impacts and work-precision entries (one process, beside the above)"
YADE_CHECK = "YADE rebound-angle error falls with the contact time"
TIMED = ("salt_core faster than solve_ivp", "salt_core against solve_ivp", "salt_core's loop against its step floor")


@pytest.mark.yade
@pytest.mark.slow
def test_yade_runs_beside_the_timing_and_its_results_come_back(tmp_path):
    find_yade()
    section = speed.run(Preset("tiny", seed=3, processes=1), tmp_path)
    assert section.timings[YADE_TIMING] > 0.0
    assert "waiting for YADE after the solve_ivp replays" in section.timings
    impacts = next(t for t in section.tables if t.title.startswith("YADE: one impact"))
    assert len(impacts.rows) == 2 * 2 * 2   # sliding and sticking, 2 contact times, 2 steps per tc
    assert all(row[-1] != "failed" for row in impacts.rows), impacts.rows
    assert any(t.title.startswith("YADE work and precision") for t in section.tables)
    check = next(c for c in section.checks if c.name.startswith(YADE_CHECK))
    assert check.passed, check
    bare = next(c for c in section.checks if c.name.startswith("YADE's cross-check entries against YADE's bare"))
    assert float(bare.value.split("x")[0]) > 0.0 and "µs a plain O.step()" in bare.value, bare   # (measured)
    # the rtols come out in their order, although the default one ran first
    flight = next(t for t in section.tables if t.title == "Work and precision of the flight integration")
    rtols = [float(row[1].split()[1]) for row in flight.rows if row[0] == "salt_core"]
    assert len(rtols) == 4 and rtols == sorted(rtols, reverse=True)


def test_without_yade_the_salt_core_and_solve_ivp_results_stand(tmp_path, monkeypatch):
    monkeypatch.setenv("PATH", str(tmp_path / "no-yade-here"))
    section = speed.run(Preset("tiny", seed=3, processes=1), tmp_path)
    yade = next(c for c in section.checks if c.name.startswith("YADE"))
    assert not yade.passed and "YadeNotFoundError" in yade.detail
    others = [c for c in section.checks if not c.name.startswith("YADE")]
    # (a verdict made of times is the machine's, not the code's: it is measured, not asserted)
    timed = [c for c in others if c.name.startswith(TIMED)]
    assert len(timed) == 3 and all(any(ch.isdigit() for ch in c.value) for c in timed), timed
    untimed = [c for c in others if c not in timed]
    assert untimed and all(c.passed for c in untimed), untimed


def test_the_step_floor_is_a_ratio_of_times_measured_side_by_side():
    """The floor share of a run is its steps' time (steps times the cost of one step, timed in this process) over
    the run's time: a run said to take exactly its steps' time has share 1, twice that 1/2."""
    import numpy as np

    from salt_core.params import SaltationParams
    from salt_core.saltation import simulate

    p = SaltationParams().replace(flow={"u_star": 0.1}, start={"velocity_rel": 1.0}, numerics={"max_jumps": 5})
    runs = [simulate(p, np.random.default_rng(seed), record_path=False) for seed in (1, 2)]
    one = speed.step_floor(runs, p, 1.0)
    steps = sum(r.counters["steps"] + r.counters["rejected_steps"] for r in runs)
    assert one.jumps == sum(len(r.jumps) for r in runs) and one.steps_per_jump == steps / one.jumps
    assert one.t_rhs > 0.0 and one.t_step > 0.0   # (their sizes are the machine's: measured, not asserted)
    assert one.share == steps * one.t_step and one.t_jump == 1.0 / one.jumps
    twice = speed.step_floor(runs, p, 2.0)
    assert twice.share == steps * twice.t_step / 2.0


def test_a_bare_scene_is_built_and_stepped_and_nothing_else(tmp_path):
    """SceneSpec.bare_steps: YADE's own step on a scene, the floor the speed part holds the scene script against."""
    import dataclasses

    from yade_scenes.runner import run_scenes
    from yade_scenes.spec import BedSphere, SceneSpec

    find_yade()
    spec = SceneSpec(name="fall", d_s=0.005, rho_s=2650.0, state0=(0.0, 0.02, 0.0, 0.3, 0.0, 0.0, 0.0, 0.0, 0.0),
                     bed=(BedSphere(index=0, centre=(0.0, 0.0, 0.0), d=0.005),), dt=2e-7, t_max=0.005)
    ran, bare = run_scenes([spec, dataclasses.replace(spec, name="fall-bare", bare_steps=250)], tmp_path,
                           processes=1, reuse=False, local=True)
    assert ran.status != "bare" and ran.n_steps > 0
    assert bare.status == "bare" and bare.n_steps == 250 and bare.collisions == []
    assert bare.counters["bare_seconds"] > 0.0 and bare.counters["build_seconds"] > 0.0
    with pytest.raises(ValueError, match=r"^`bare_steps` must be an integer >= 0 steps \(0: the scene as it runs\) "
                                         r"\(got -1\)$"):
        dataclasses.replace(spec, bare_steps=-1)
