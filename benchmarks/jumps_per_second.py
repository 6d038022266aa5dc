"""Jumps per second on one core: salt_core's compiled loop, and the same trajectories replayed by solve_ivp.

salt_core: the full model without Basset (the default force set) at u* = 0.1 m/s and its default tolerance
(rtol 1e-7). Reference: :func:`salt_core.reference.replay` of the very same runs (same beds, resynchronised at each
collision, so it follows the same trajectories) with solve_ivp at the same rtol 1e-7, by RK45 (the same
Dormand–Prince 5(4) pair as salt_core's stepper: the like-for-like comparison) and by DOP853 (8th order: more
accurate at that rtol). Times are the CPU time of this process, pinned to one core (one thread: equal to the wall
time on an idle core); the warm-up run that compiles or loads the kernels is excluded, and salt_core's time is the
fastest of a few repeats. The replay stops where salt_core enters an enduring contact (out of its scope) or where
its integration parts from the run's (say a flight that only just leaves the bed zone in one of them), so each
code's rate counts its own jumps; salt_core's time also holds its enduring-contact phases.

Run: .venv/bin/python benchmarks/jumps_per_second.py [u_star [jumps [runs]]]   (defaults 0.1 m/s, 100, 5)
"""

import os
import sys
import time

from salt_core.params import SaltationParams
from salt_core.reference import replay
from salt_core.saltation import simulate

REPEATS = 5
RTOL = 1e-7


def main():
    u_star = float(sys.argv[1]) if len(sys.argv) > 1 else 0.1
    jumps = int(sys.argv[2]) if len(sys.argv) > 2 else 100
    n_runs = int(sys.argv[3]) if len(sys.argv) > 3 else 5
    if hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {min(os.sched_getaffinity(0))})
    p = SaltationParams().replace(flow={"u_star": u_star}, start={"velocity_rel": 1.0},
                                  numerics={"max_jumps": jumps, "t_max": 1e4})
    assert p.numerics.rtol == RTOL
    simulate(p.replace(numerics={"max_jumps": 2}), 0, record_path=False)   # compile / load the cache
    runs, cpu = [], 0.0
    for seed in range(1, n_runs + 1):
        best = float("inf")
        for _ in range(REPEATS):
            t0 = time.process_time()
            run = simulate(p, seed, record_path=False)
            best = min(best, time.process_time() - t0)
        runs.append(run)
        cpu += best
    n_salt = sum(len(r.jumps) for r in runs)
    rate_salt = n_salt / cpu
    statuses = sorted({r.status for r in runs})
    print(f"u* = {u_star} m/s (u*/u*c = {p.transport_stage:.2f}), {n_runs} runs of up to {jumps} jumps, one core")
    print(f"  salt_core            rtol {p.numerics.rtol:g}: {n_salt:6d} jumps in {cpu:8.3f} s = "
          f"{rate_salt:9.1f} jumps/s   (statuses {statuses})")
    for method in ("RK45", "DOP853"):
        replay(runs[0], method=method, rtol=RTOL, resync=True, max_jumps=1)   # imports and first calls
        t0 = time.process_time()
        refs = [replay(r, method=method, rtol=RTOL, resync=True) for r in runs]
        cpu_ref = time.process_time() - t0
        n_ref = sum(len(f.jumps) for f in refs)
        rate_ref = n_ref / cpu_ref
        print(f"  solve_ivp {method:<7s}    rtol {RTOL:g}: {n_ref:6d} jumps in {cpu_ref:8.3f} s = "
              f"{rate_ref:9.1f} jumps/s   salt_core / solve_ivp = {rate_salt / rate_ref:6.1f}x   "
              f"(statuses {sorted({f.status for f in refs})})")


if __name__ == "__main__":
    main()
