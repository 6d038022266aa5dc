"""DEM cost per entry and per step, old scene script against the current one, side by side on the same entries.

The entries are bed entries of salt_core runs at the DEM cross-check's parameters (comparisons.dem_runs: defaults,
u* = 0.07 m/s, dry impacts), exported as the cross-check exports them (ViscElMat, contact inertia M, a margin ring,
trajectory samples every 1e-4 s) at contact time TC and dt = TC/50. Each scheme runs the very same scenes:

- ``old``: the scene script of commit OLD_COMMIT (every step at dt, the fluid force and the contact bookkeeping at
  every step), launched as before (``yade -n -x``);
- ``new ...``: the current script with a free-flight step ``dt_free`` and the fluid force every ``force_interval``
  (``reference``: dt_free = dt and the force every step, i.e. the new loop with the old numerics).

Rounds alternate the order of the schemes (old first, then last), one YADE process at a time, so that machine load
falls on all of them alike. Cost = the scenes' own wall time (YADE start-up excluded) per entry and per step.
Error: the first-collision rebound angle (x–y plane) and the exit velocity of each scheme against the old script's
(the every-step result), and the rebound-angle agreement with salt_core (median and p95 of |Δ| over the entries
whose first contact is the same single sphere), for each scheme.

Run: .venv/bin/python benchmarks/dem_entry_cost.py [entries [rounds [tc]]] [--reference]   (defaults 30, 2, 3e-5 s;
--reference adds the new loop with the old numerics, which reproduces the old script's results to the bit)
"""

import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from comparisons import dem_runs, rebound
from comparisons.stats import median_interval
from salt_core import portable
from salt_core.saltation import bed_entries
from yade_scenes.export import scene_from_bed_entry
from yade_scenes.runner import REPO_ROOT, SCRIPT, run_scenes
from yade_scenes.spec import SceneSpec

OLD_COMMIT = "8dc3d22"   # main before the cheaper scene loop
SCHEMES = {             # name: (dt_free [s] or None, force_interval [s], near_force_steps)
    "new reference": (None, 0.0, 1),
    "new dt_free 1e-5, k 1": (1e-5, 1e-5, 1),
    "new dt_free 2e-5, k 4": (2e-5, 2e-5, 4),
    "new dt_free 5e-5, k 4": (5e-5, 5e-5, 4),
    "new dt_free 5e-5, k 16": (5e-5, 5e-5, 16),
}


def old_script(workdir: Path) -> Path:
    text = subprocess.run(["git", "-C", str(REPO_ROOT), "show", f"{OLD_COMMIT}:yade_scenes/scene_script.py"],
                          check=True, capture_output=True, text=True).stdout
    path = workdir / "scene_script_old.py"
    path.write_text(text)
    return path


def exit_velocity(res):
    return np.array(res.final_state[3:6]) if res.status == "left_zone" else None


def main():
    argv = [a for a in sys.argv[1:] if not a.startswith("--")]
    n = int(argv[0]) if len(argv) > 0 else 30
    rounds = int(argv[1]) if len(argv) > 1 else 2
    tc = float(argv[2]) if len(argv) > 2 else 3e-5
    params = dem_runs.dem_params()
    ss = np.random.SeedSequence(20261218)
    children = ss.spawn(n + 1)
    entries = bed_entries(params, np.random.default_rng(children[0]), n)
    base = [scene_from_bed_entry(e, params, name=f"entry{k:04d}", margin_seed=children[k + 1], tc=tc, dt=tc / 50,
                                 t_max=0.25, contact_inertia="M", sample_dt=1e-4) for k, e in enumerate(entries)]
    records = [dem_runs.EntryRecord.from_entry(e, s) for e, s in zip(entries, base)]
    contact = (params.contact.restitution, params.contact.friction, params.contact.beta0)
    specs = {"old": base}
    for name, (dt_free, interval, k) in SCHEMES.items():
        if name == "new reference" and "--reference" not in sys.argv:
            continue
        specs[name] = [SceneSpec.from_json({**s.to_json(), "dt_free": dt_free, "force_interval": interval,
                                            "near_force_steps": k}) for s in base]
    wall = {k: 0.0 for k in specs}
    steps = {k: 0 for k in specs}
    results = {}
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        script = old_script(tmp)
        order = list(specs)
        for r in range(rounds):
            for name in (order if r % 2 == 0 else order[::-1]):
                t = time.perf_counter()
                res = run_scenes(specs[name], tmp / f"{r}-{order.index(name)}", processes=1, timeout=600,
                                 script=script if name == "old" else SCRIPT, legacy_launch=name == "old")
                print(f"round {r + 1}, {name}: {time.perf_counter() - t:.1f} s wall (with start-up)", flush=True)
                failed = [x for x in res if x.status == "failed"]
                if failed:
                    print(f"  {len(failed)} failed scenes, first: {failed[0].message[:300]}")
                wall[name] += sum(x.wall_time for x in res)
                steps[name] += sum(x.n_steps for x in res)
                results[name] = res
    ref = results["old"]
    print(f"\n{n} entries, tc = {tc:g} s, dt = tc/50 = {tc / 50:g} s, {rounds} rounds; costs per entry and per step "
          f"are the mean over the rounds; errors against the old script (every step at dt)")
    head = (f"{'scheme':34s} {'ms/entry':>9s} {'steps/entry':>11s} {'us/step':>8s} {'x cheaper':>9s} "
            f"{'|d angle| med/p95 [deg]':>24s} {'|d v_exit|/|v| med/p95':>23s} {'vs salt_core med/p95':>21s} "
            f"{'same end':>8s}")
    print(head)
    per_entry_old = wall["old"] / (rounds * n)
    medians = {}
    for name, res in results.items():
        per_entry = wall[name] / (rounds * n)
        per_step = wall[name] / max(steps[name], 1)
        d_angle, d_exit, vs_ana, same = [], [], [], 0
        for k, (a, b) in enumerate(zip(ref, res)):
            same += a.status == b.status
            ia = rebound.first_impact(records[k], a, contact)
            ib = rebound.first_impact(records[k], b, contact)
            if ib.compared:
                vs_ana.append(abs(ib.diff["angle_xy"]))
            if ia.compared and ib.compared:
                d_angle.append(abs(rebound._wrap_deg(ib.dem["angle_xy"] - ia.dem["angle_xy"])))
            ea, eb = exit_velocity(a), exit_velocity(b)
            if ea is not None and eb is not None:
                d_exit.append(portable.norm(eb - ea) / portable.norm(ea))

        def mp(x, fmt):
            return "n/a" if not x else f"{np.median(x):{fmt}}/{np.percentile(x, 95):{fmt}}"
        medians[name] = vs_ana
        print(f"{name:34s} {1e3 * per_entry:9.2f} {steps[name] / (rounds * n):11.0f} {1e6 * per_step:8.2f} "
              f"{per_entry_old / per_entry:9.1f} {mp(d_angle, '.3f'):>24s} {mp(d_exit, '.2e'):>23s} "
              f"{mp(vs_ana, '.3f'):>21s} {same:4d}/{n}")
    _, lo, hi, _ = median_interval(medians["old"])
    print(f"95 % interval of the old script's median |d rebound angle| against salt_core: [{lo:.3f}, {hi:.3f}] deg "
          f"(order statistics, {len(medians['old'])} entries)")


if __name__ == "__main__":
    main()
