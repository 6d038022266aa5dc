"""What the eddies cost: jumps per CPU second with ``flow.turbulence = "none"`` and ``"eddies"``, side by side.

The same seeds, the same parameters (each case of CASES, released at the fluid velocity), one process,
the runs of the two settings alternating round by round (:func:`comparisons.speed.fastest_runs` in turn for each
setting, so that machine load falls on both alike); each run's time is the fastest of its repeats. Also the steps
and right-hand sides per jump and the eddies per jump of each setting: where the extra time goes (every eddy's end
is the end of a step).

Run: .venv/bin/python benchmarks/turbulence_cost.py [runs [jumps [rounds]]]   (defaults 8, 50, 3)
"""

import sys

from comparisons.speed import fastest_runs
from salt_core.params import SaltationParams

#: (grain size d_s = d_b [m], transport stage u*/u*c): the default grain, and the literature part's fine sand near
#: the threshold (eddies far shorter than a jump there)
CASES = ((5e-3, 1.5), (1e-3, 1.5), (0.5e-3, 1.25))
RUNS, JUMPS, ROUNDS, REPEATS = 8, 50, 3, 5


def measure(d, stage, n_runs, jumps, rounds):
    """{setting: (jumps/s, steps per jump, rhs per jump, eddies per jump, statuses)} side by side."""
    import warnings
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        grain = SaltationParams().replace(particle={"diameter": d}, bed={"diameter": d},
                                          numerics={"max_jumps": jumps}, start={"velocity_rel": 1.0})
        base = grain.replace(flow={"u_star": stage * grain.critical_shear_velocity})
        settings = {"none": base, "eddies": base.replace(flow={"turbulence": "eddies"})}
    seeds = list(range(1, n_runs + 1))
    for p in settings.values():   # compile or load the kernels outside the timing
        fastest_runs(p, seeds[:1], repeats=1)
    best = {k: [float("inf")] * n_runs for k in settings}
    runs = {}
    for r in range(rounds):
        for name in (list(settings) if r % 2 == 0 else list(settings)[::-1]):
            got, times = fastest_runs(settings[name], seeds, repeats=REPEATS)
            runs[name] = got
            best[name] = [min(a, b) for a, b in zip(best[name], times)]
    out = {}
    for name in settings:
        n_jumps = max(sum(len(r.jumps) for r in runs[name]), 1)
        count = {k: sum(r.counters[k] for r in runs[name]) / n_jumps
                 for k in ("steps", "rejected_steps", "rhs_evaluations", "eddies")}
        simulated = sum(r.t_end for r in runs[name])
        out[name] = (n_jumps / sum(best[name]), count["steps"] + count["rejected_steps"], count["rhs_evaluations"],
                     count["eddies"], sorted(set(r.status for r in runs[name])), simulated / sum(best[name]))
    return out


def main():
    args = [float(a) for a in sys.argv[1:]]
    n_runs = int(args[0]) if len(args) > 0 else RUNS
    jumps = int(args[1]) if len(args) > 1 else JUMPS
    rounds = int(args[2]) if len(args) > 2 else ROUNDS
    print(f"{n_runs} runs of up to {jumps} jumps per case and setting, {rounds} rounds of {REPEATS} repeats, one core")
    for d, stage in CASES:
        res = measure(d, stage, n_runs, jumps, rounds)
        print(f"d_s = d_b = {d * 1e3:g} mm, u*/u*c = {stage:g}")
        for name, (rate, steps, rhs, eddies, statuses, sim) in res.items():
            print(f"  {name:7s} {rate:9.0f} jumps/s, {sim:7.0f} simulated s per CPU s; per jump {steps:6.1f} steps, "
                  f"{rhs:7.1f} right-hand sides, {eddies:6.1f} eddies; statuses {statuses}")
        print(f"  cost of the eddies per jump: {res['none'][0] / res['eddies'][0]:.2f}x, per simulated second: "
              f"{res['none'][5] / res['eddies'][5]:.2f}x")


if __name__ == "__main__":
    main()
