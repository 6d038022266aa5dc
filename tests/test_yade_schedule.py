"""The cheaper scene loop (free-flight step, fluid force refreshed at intervals) against the every-step loop, and
YADE without its network servers. Real YADE (marked ``yade``).

Stated error of the scheme: below the step-phase scatter of the contact itself. At dt = tc/50 the restitution of a
ViscEl impact scatters by ±0.5 % with the impact's phase within a step (the free-flight step moves that phase); the
rebound velocity of the cheap loop must agree with the every-step loop's within 1 % and its direction within 0.2°,
and the approach (the state at the contact's first step) within 1e-4 relative.
"""

import math
import os
import threading
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from yade_scenes.runner import find_yade, run_scenes
from yade_scenes.spec import BedSphere, ContactLaw, SceneSpec, StopRules

pytestmark = pytest.mark.yade

D = 0.005
RHO = 2650.0
TC = 3e-5
CHEAP = {"dt_free": 2e-5, "force_interval": 2e-5, "near_force_steps": 4}


def water(u_star):
    from salt_core import dynamics

    return tuple(dynamics.pack_model(d=D, rho_s=RHO, rho_f=998.2, nu=1.004e-6, u_star=u_star, y_ref=0.00125,
                                     y_r=0.005 / 30, drag_law=0))


def single_impact(**kw):
    """Launched 4 d_s above one fixed sphere into a log-law flow, it falls on the sphere's crest slope."""
    return SceneSpec(name="impact" + "".join(f"_{k}" for k in kw), d_s=D, rho_s=RHO,
                     state0=(-0.003, 4 * D, 0.0, 0.05, 0.0, 0.0, 0.0, 0.0, 0.0),
                     bed=(BedSphere(index=0, centre=(0.0, 0.0, 0.0), d=D),), model=water(0.02),
                     contact=ContactLaw(e=0.65, mu=0.1, beta0=0.0, tc=TC), dt=TC / 50, t_max=0.5,
                     zone=(-D, 5 * D), stop_after_collisions=1, contact_inertia="M", **kw)


def pocket_landing(**kw):
    """Dropped 0.1 d_s above its resting place in a pocket of three touching spheres in still water, a little off
    the pocket's axis: bounces, settles, stuck."""
    r = D / math.sqrt(3.0)
    bed = tuple(BedSphere(index=k, centre=(r * math.cos(2 * math.pi * k / 3 + 0.3), 0.0,
                                           r * math.sin(2 * math.pi * k / 3 + 0.3)), d=D) for k in range(3))
    return SceneSpec(name="pocket" + "".join(f"_{k}" for k in kw), d_s=D, rho_s=RHO,
                     state0=(5e-5, (math.sqrt(2.0 / 3.0) + 0.1) * D, -3e-5, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0), bed=bed,
                     model=water(0.0),
                     contact=ContactLaw(e=0.65, mu=0.1, beta0=0.0, tc=2e-4), dt=2e-4 / 50, t_max=1.0,
                     zone=(-D, 3 * D), stop=StopRules(stuck_speed=2e-3, stuck_time=0.02), contact_inertia="M", **kw)


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    find_yade()
    specs = [single_impact(), single_impact(**CHEAP), pocket_landing(), pocket_landing(**CHEAP)]
    res = run_scenes(specs, tmp_path_factory.mktemp("schedule"), processes=2, timeout=300)
    return {s.name: (s, r) for s, r in zip(specs, res)}


def _angle(a, b):
    a, b = np.asarray(a), np.asarray(b)
    return math.degrees(math.acos(min(1.0, float(a @ b) / (np.linalg.norm(a) * np.linalg.norm(b)))))


def test_single_impact_cheap_loop_matches_every_step_within_the_phase_scatter(runs):
    (_, ref), (_, cheap) = runs["impact"], runs["impact_dt_free_force_interval_near_force_steps"]
    assert ref.status == cheap.status == "collisions", (ref.message, cheap.message, cheap.stderr)
    a, b = ref.collisions[0], cheap.collisions[0]
    assert np.linalg.norm(np.subtract(b["v_before"], a["v_before"])) < 1e-4 * np.linalg.norm(a["v_before"])
    assert abs(b["t_start"] - a["t_start"]) < 2 * TC / 50
    assert np.linalg.norm(np.subtract(b["v_after"], a["v_after"])) < 0.01 * np.linalg.norm(a["v_after"])
    assert _angle(b["v_after"], a["v_after"]) < 0.2
    assert b["w_after"][2] == pytest.approx(a["w_after"][2], rel=0.02)
    # what makes it cheap: most of the fall at dt_free, the force evaluated far less often than once a step
    assert cheap.n_steps < ref.n_steps / 10
    assert cheap.counters["steps_free"] > cheap.counters["steps_near"] / 10
    assert cheap.counters["force_evaluations"] < cheap.counters["steps_free"] + cheap.counters["steps_near"] / 2
    assert ref.counters["force_evaluations"] == ref.n_steps + 1


def test_pocket_landing_cheap_loop_rests_where_the_every_step_loop_rests(runs):
    (_, ref), (_, cheap) = runs["pocket"], runs["pocket_dt_free_force_interval_near_force_steps"]
    assert ref.status == cheap.status == "stuck", (ref.message, cheap.message, cheap.stderr)
    assert len(ref.open_contacts) == len(cheap.open_contacts) == 3
    # the resting place is the pocket's: the same to a micrometre, and over the pocket's centre
    assert np.allclose(cheap.final_state[:3], ref.final_state[:3], rtol=0, atol=1e-6)
    assert np.allclose(ref.final_state[0:3:2], 0.0, atol=2e-5)
    # the bounces before it: the same spheres in the same order, the first rebound within the phase scatter
    assert [c["bed_index"] for c in cheap.collisions[:3]] == [c["bed_index"] for c in ref.collisions[:3]]
    a, b = ref.collisions[0], cheap.collisions[0]
    assert np.linalg.norm(np.subtract(b["v_after"], a["v_after"])) < 0.01 * np.linalg.norm(a["v_after"])
    # the settling's micro-bounces shift the moment of rest, not its place
    assert cheap.t_final == pytest.approx(ref.t_final, rel=0.05)
    assert cheap.n_steps < ref.n_steps


def test_a_grain_held_in_the_pocket_is_stuck_while_it_still_spins(tmp_path):
    """salt_core's rest is the centre's: a grain held by three spheres whose spin only grinds there is stuck, not
    left to the time limit. Spun about the vertical axis on the pocket's axis, the friction forces of the three
    contacts cancel and the centre stays put while the spin decays (about 400 rad/s^2 at mu = 0.1)."""
    find_yade()
    spec = pocket_landing()
    r = D / math.sqrt(3.0)
    rest = math.sqrt(D * D - r * r)
    spec = replace(spec, name="spinning", state0=(0.0, rest + 0.005 * D, 0.0, 0.0, 0.0, 0.0, 0.0, 300.0, 0.0))
    res = run_scenes([spec], tmp_path, processes=1, timeout=300)[0]
    assert res.status == "stuck", (res.message, res.stderr)
    assert len(res.open_contacts) == 3
    assert np.allclose(res.final_state[0:3:2], 0.0, atol=1e-6)
    # stuck long before the spin is gone: it still turns at most of its start rate
    assert res.t_final < 0.3
    assert np.linalg.norm(res.final_state[6:9]) > 100.0


def test_a_force_held_over_free_steps_is_the_force_at_their_mean_time(tmp_path):
    """A 0.1 s free flight in a strong log-law flow (no bed), lifting, spinning and turning: the fluid force held
    over k = 10 and 40 free-flight steps (evaluated at the state predicted (k - 1)/2 steps ahead, where the mean of
    the held steps' kicks wants it) against the force at every step. Held at the start of its interval it would be
    first order: 3.4e-5 m off after 0.1 s at k = 10 (measured); at the mean time it is within 1e-6 m."""
    find_yade()

    def flight(k):
        return SceneSpec(name=f"flight{k}", d_s=D, rho_s=RHO, state0=(0.0, 3 * D, 0.0, 0.1, 0.3, 0.05, 0.0, 0.0, 20.0),
                         bed=(), model=water(0.1), contact=ContactLaw(e=0.65, mu=0.1, beta0=0.0, tc=TC), dt=TC / 50,
                         t_max=0.1, zone=None, contact_inertia="M", dt_free=1e-5, force_interval=k * 1e-5)

    every, ten, forty = run_scenes([flight(1), flight(10), flight(40)], tmp_path, processes=2, timeout=300)
    ref = np.asarray(every.final_state)
    assert every.status == ten.status == forty.status == "time_limit"
    assert every.counters["force_evaluations"] == 10_000 and ten.counters["force_evaluations"] == 1_000
    errors = []
    for held in (ten, forty):
        f = np.asarray(held.final_state)
        errors.append((np.linalg.norm(f[:3] - ref[:3]), np.linalg.norm(f[3:6] - ref[3:6]) / np.linalg.norm(ref[3:6])))
    assert errors[0][0] < 1e-6 and errors[0][1] < 3e-5
    assert errors[1][0] < 5e-6 and errors[1][0] > errors[0][0]


def test_free_flight_step_is_refused_below_the_contact_step():
    with pytest.raises(ValueError, match=r"`dt_free` must be >= dt = 6e-07 s \(got 1e-07 s\)"):
        single_impact(dt_free=1e-7)
    with pytest.raises(ValueError, match=r"`force_interval` must be >= 0 s \(got -1\)"):
        single_impact(force_interval=-1)
    with pytest.raises(ValueError, match=r"`near_force_steps` must be an integer >= 1 \(got 0\)"):
        single_impact(near_force_steps=0)


# --- no open door ------------------------------------------------------------------------------------------

def _listening_inodes():
    """Inodes of the TCP sockets in LISTEN state (IPv4 and IPv6), from /proc/net."""
    inodes = set()
    for name in ("/proc/net/tcp", "/proc/net/tcp6"):
        try:
            lines = Path(name).read_text().splitlines()[1:]
        except OSError:
            continue
        for line in lines:
            fields = line.split()
            if fields[3] == "0A":
                inodes.add(fields[9])
    return inodes


def _processes_running(marker):
    """Pids whose command line contains ``marker``."""
    pids = []
    for d in Path("/proc").iterdir():
        if d.name.isdigit():
            try:
                if marker in (d / "cmdline").read_bytes().decode(errors="replace"):
                    pids.append(int(d.name))
            except OSError:
                pass
    return pids


def _listening_sockets_of(pid):
    listening = _listening_inodes()
    found = []
    try:
        for fd in os.listdir(f"/proc/{pid}/fd"):
            target = os.readlink(f"/proc/{pid}/fd/{fd}")
            if target.startswith("socket:[") and target[8:-1] in listening:
                found.append(target)
    except OSError:
        pass
    return found


def _sockets_while_a_scene_runs(workdir, legacy):
    """Run a hanging scene (killed by the launcher's time-out) and list the YADE process's listening sockets."""
    spec = SceneSpec(name="hang", d_s=D, rho_s=RHO, state0=(0,) * 9, crash="hang", dt=1e-6,
                     contact=ContactLaw(tc=1e-4))
    box = {}
    thread = threading.Thread(target=lambda: box.update(res=run_scenes([spec], workdir, processes=1, timeout=6,
                                                                        legacy_launch=legacy)))
    thread.start()
    marker = str(Path(workdir).resolve() / "progress-0.jsonl")
    progress = Path(workdir) / "progress-0.jsonl"
    # every look from the scene's start (servers, if any, are up by then) to the end of the process's life
    sockets = None
    while thread.is_alive():
        pids = _processes_running(marker)
        if pids and progress.exists() and progress.read_text():
            sockets = (sockets or []) + [s for pid in pids for s in _listening_sockets_of(pid)]
        time.sleep(0.1)
    thread.join()
    assert box["res"][0].status == "failed"
    assert sockets is not None, "the YADE process was not seen running"
    return sockets


def test_yade_process_opens_no_listening_socket_and_logs_no_cookie(tmp_path):
    find_yade()
    # the check itself: `yade -n -x` opens its TCP prompt and XML-RPC server, and the test sees them
    assert len(_sockets_while_a_scene_runs(tmp_path / "legacy", legacy=True)) >= 2
    assert _sockets_while_a_scene_runs(tmp_path / "runner", legacy=False) == []
    logs = "".join(p.read_text(errors="replace") for p in (tmp_path / "runner").glob("stderr-*.txt"))
    assert "cookie" not in logs and "TCP python prompt" not in logs
