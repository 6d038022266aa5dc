"""YADE's cost per step in the project's scenes against the bare step of the same scenes, side by side in one run.

Two sets of real scenes: the DEM cross-check's bed entries (comparisons.dem_runs: u* = 0.07 m/s, tc = 3e-5 s,
dt = tc/50, dt_free = 1e-5 s) and the sticking part's near the onset (rolling and resting grains: tc = 2e-4 s,
dt = tc/25, dt_free = 5e-5 s, the force every 4th near step), each with the fluid force refreshed at every
free-flight step and held over 10 (cross-check) or 4 (sticking) of them, as the report runs them. In one YADE process,
alternating round by round: each scene run by the scene script (``run_scene``: the checks, the contact log, the
fluid force in Python), and the same scene built again and stepped bare for as many steps (``O.step()`` in a Python
loop at its contact dt: YADE's own engines in a tight loop). Prints
µs per step of each, their ratio, and ms per entry. The bare scene of a ``bed_on_demand`` entry (the sticking part's)
holds the particle alone (its bed spheres enter only as the script runs): each round also steps bare the scene with
the bed spheres the script's run had inserted at its end ("bare, its bed"), and runs the script once more with its
own ``O.step()`` calls timed ("its steps": YADE's engines on the script's scene, bed and contacts included, between
the script's Python, the floor of any script that steps from Python). With ``--old SCRIPT`` another version of
the scene script (a copy of an earlier one) runs in the same alternation, and each scene's record of both is
compared as JSON.

Run: .venv/bin/python benchmarks/yade_step_cost.py [--old SCRIPT] [entries [rounds]]   (defaults 12, 2)
"""

import json
import subprocess
import sys
import tempfile
import time
from dataclasses import replace
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _specs(n):
    import numpy as np

    from comparisons import dem_runs, sticking
    from comparisons.sections import Preset
    from salt_core.saltation import bed_entries
    from yade_scenes.export import scene_from_bed_entry

    params = dem_runs.dem_params()
    ss = np.random.SeedSequence(20261225).spawn(n + 1)
    cross = [scene_from_bed_entry(e, params, name=f"cross{k}", margin_seed=ss[k + 1], tc=3e-5, dt=3e-5 / 50,
                                  t_max=0.25, contact_inertia="M", sample_dt=1e-4, dt_free=1e-5,
                                  force_interval=1e-5)
             for k, e in enumerate(bed_entries(params, np.random.default_rng(ss[0]), n))]
    part = sticking.PART
    setup = part.setup(Preset("quick"))
    fixed = sticking._Fixed(setup)
    u_star = 0.62 * fixed.base.critical_shear_velocity          # near the onset: grains roll, rest and hop
    entries = sticking._entries_from(sticking._entries_task(setup, 0, 1, u_star))[:n]
    stick = [sticking.exported_entry(setup, 0, 1, u_star, e, None)[0][0] for e in entries]
    # the fluid force in free flight: refreshed every free step, and held over several at their mean time
    held = {"cross-check entries": (cross, 1e-5, 1e-4), "sticking entries": (stick, 5e-5, 2e-4)}
    out = {}
    for name, (specs, every, interval) in held.items():
        out[f"{name}, force every free step"] = [replace(s, force_interval=every).to_json() for s in specs]
        out[f"{name}, held {interval:g} s"] = [replace(s, force_interval=interval).to_json() for s in specs]
    return out


def _load_script(path, name):
    import importlib.util

    spec = importlib.util.spec_from_file_location(name, path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


class _StepClock:
    """Stands for ``O`` in a SceneRun: its step() timed, everything else passed on."""

    def __init__(self, omega):
        object.__setattr__(self, "omega", omega)
        object.__setattr__(self, "time", 0.0)

    def step(self):
        t0 = time.perf_counter()
        self.omega.step()
        object.__setattr__(self, "time", self.time + time.perf_counter() - t0)

    def __getattr__(self, name):
        return getattr(self.omega, name)

    def __setattr__(self, name, value):
        setattr(self.omega, name, value)


def _own_steps(ss, sc, omega):
    """Seconds the script's own O.step() calls take on ``sc`` (run_scene's loop, its steps timed), and the bed
    spheres in its scene at the end."""
    run = ss.SceneRun(sc)
    run.O = clock = _StepClock(omega)
    while True:
        n = run.check()
        if n is None:
            break
        run.advance(n)
    return clock.time, list(run.bed_of.values())


def _inside_yade(path, rounds, old=None):
    """Runs under YADE's Python: the timings of each way for each set (and the records compared)."""
    sys.path.insert(0, str(ROOT))
    ss = _load_script(ROOT / "yade_scenes" / "scene_script.py", "scene_script")
    ss.load_yade("/usr/bin/yade")
    from yade import O

    scripts = {"script": ss}
    if old:
        scripts["old"] = _load_script(old, "scene_script_old")
    sets = json.loads(Path(path).read_text())
    out = {}
    for name, scenes in sets.items():
        t = {way: 0.0 for way in (*scripts, "own", "bare", "bare_bed")}
        steps = same = 0
        n_of, bed_of = {}, {}
        for r in range(rounds):
            for k, sc in enumerate(scenes):
                ways = [*scripts, "own", "bare", "bare_bed"]
                records = {}
                for way in (ways if r % 2 == 0 else ways[::-1]):
                    if way in scripts:
                        t0 = time.perf_counter()
                        rec = scripts[way].run_scene(sc)
                        t[way] += time.perf_counter() - t0
                        n_of.setdefault(k, rec["n_steps"])
                        records[way] = json.dumps(rec, sort_keys=True)
                    elif way == "own":
                        seconds, bed = _own_steps(ss, sc, O)
                        t[way] += seconds
                        bed_of.setdefault(k, bed)
                    else:
                        bare = dict(sc, bare_steps=n_of[k])
                        if way == "bare_bed":
                            bare.update(bed_on_demand=False, bed=bed_of[k])
                        t[way] += ss.bare_run(bare)["counters"]["bare_seconds"]
                steps += n_of[k] if r == 0 else 0
                same += len(set(records.values())) == 1
        out[name] = {"entries": len(scenes), "steps": steps, "rounds": rounds, "same": same, **t}
    print(json.dumps(out))


def main():
    if sys.argv[1:2] == ["--inside"]:
        return _inside_yade(sys.argv[2], int(sys.argv[3]), *sys.argv[4:5])
    from yade_scenes.runner import clean_environment, find_yade

    argv = [a for a in sys.argv[1:]]
    old = []
    if argv[:1] == ["--old"]:
        old, argv = [str(Path(argv[1]).resolve())], argv[2:]
    n = int(argv[0]) if argv else 12
    rounds = int(argv[1]) if len(argv) > 1 else 2
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "scenes.json"
        path.write_text(json.dumps(_specs(n)))
        yade = find_yade()
        python = open(yade, "rb").readline()[2:].decode().strip()
        proc = subprocess.run([python, __file__, "--inside", str(path), str(rounds), *old], env=clean_environment(),
                              capture_output=True, text=True, timeout=3600)
    if proc.returncode:
        raise SystemExit(proc.stderr[-3000:])
    res = json.loads(proc.stdout.strip().splitlines()[-1])
    print(f"{rounds} rounds, alternating; the bare step: O.step() in a Python loop on the same scene at its dt; "
          f"its steps: the script's own O.step() calls")
    for name, r in res.items():
        ways = [w for w in ("old", "script") if w in r]
        per = {w: 1e6 * r[w] / (r["steps"] * r["rounds"]) for w in (*ways, "own", "bare", "bare_bed")}
        for w in ways:
            entry = 1e3 * r[w] / (r["entries"] * r["rounds"])
            label = "old script" if w == "old" else "scene script"
            print(f"  {name:45s} {r['entries']:3d} entries, {r['steps'] / r['entries']:8.0f} steps each: {label} "
                  f"{per[w]:6.1f} µs/step, bare {per['bare']:5.1f} µs/step, ratio {per[w] / per['bare']:5.2f}; "
                  f"bare, its bed {per['bare_bed']:5.1f}, ratio {per[w] / per['bare_bed']:5.2f}; "
                  f"its steps {per['own']:5.1f}, ratio {per[w] / per['own']:5.2f}; "
                  f"{entry:7.1f} ms per entry")
        if old:
            print(f"  {name:45s} records of both scripts identical in {r['same']} of "
                  f"{r['entries'] * r['rounds']} runs")


if __name__ == "__main__":
    main()
