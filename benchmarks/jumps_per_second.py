"""Jumps per second on one core: salt_core's compiled loop, and the same trajectories replayed by solve_ivp.

salt_core: the full model without Basset (the default force set) at u* = 0.1 m/s and its default tolerance
(rtol 3e-7). Reference: :func:`salt_core.reference.replay` of the very same runs (same beds, resynchronised at each
collision, so it follows the same trajectories) with solve_ivp at the same rtol 3e-7, by RK45 (the same
Dormand–Prince 5(4) pair as salt_core's stepper: the like-for-like comparison) and by DOP853 (8th order: more
accurate at that rtol). Times are the CPU time of this process, pinned to one core (one thread: equal to the wall
time on an idle core); the warm-up run that compiles or loads the kernels is excluded, and salt_core's time is the
fastest of 20 repeats of each run, in rounds through the runs (:func:`comparisons.speed.fastest_runs`). The replay
stops where salt_core enters an enduring contact (out of its scope) or where its integration parts from the run's
(say a flight that only just leaves the bed zone in one of them), so each code's rate counts its own jumps;
salt_core's time also holds its enduring-contact phases.

Then, in the same run, where salt_core's time goes: the integrator steps per jump (rejected ones included), the
cost of one Dormand–Prince step (six right-hand sides) and of one right-hand side, averaged over the take-off and
zone-entry states of these runs (one state alone misleads: where Re > 1000 the drag is Newton's and cheaper than
below, where it takes a power), and the rate the steps alone would allow (the rest of a jump's time is event
location, contact and site searches, and the loop).

Run: .venv/bin/python benchmarks/jumps_per_second.py [u_star [jumps [runs]]]   (defaults 0.1 m/s, 100, 5)
"""

import os
import sys
import time

import numba
import numpy as np

from comparisons.speed import fastest_runs
from salt_core import layouts as lay
from salt_core.integrate import dp5_step
from salt_core.motion import MODE_FREE, N_CTX, rhs
from salt_core.params import SaltationParams
from salt_core.reference import replay
from salt_core.saltation import absolute_tolerances, model_vector, simulate

REPEATS = 20   # salt_core runs take milliseconds: the fastest of many repeats rides out bursts of machine noise
RTOL = 3e-7
KERNEL_CALLS = 1_000_000
KERNEL_REPEATS = 5


@numba.njit
def _time_steps(n, states, model, atol, rtol, h):
    """n Dormand–Prince steps of size h, from the states in turn (the result is returned so none is optimised
    away)."""
    ctx = np.zeros(N_CTX)
    f0 = np.empty(states.shape)
    for k in range(states.shape[0]):
        rhs(MODE_FREE, states[k], model, ctx, f0[k])
    K = np.empty((7, states.shape[1]))
    y_new = np.empty(states.shape[1])
    work = np.empty(states.shape[1])
    acc = 0.0
    for i in range(n):
        k = i % states.shape[0]
        acc += dp5_step(MODE_FREE, states[k], f0[k], h, model, ctx, atol, rtol, K, y_new, work)
    return acc


@numba.njit
def _time_rhs(n, states, model):
    ctx = np.zeros(N_CTX)
    out = np.empty(states.shape[1])
    acc = 0.0
    for i in range(n):
        rhs(MODE_FREE, states[i % states.shape[0]], model, ctx, out)
        acc += out[3]
    return acc


def _flight_states(runs):
    """States of free flight from the runs: every take-off (after a collision) and every entry into the bed zone,
    the two ends of the flights, so that the drag law is timed on both sides of Re = 1000 as the runs meet them."""
    take_offs = [np.concatenate([c[lay.COLL_X:lay.COLL_Z + 1], c[lay.COLL_VX_AFTER:lay.COLL_WZ_AFTER + 1]])
                 for r in runs for c in r.collisions]
    entries = [s[lay.SECT_X:lay.SECT_X + 9] for r in runs for s in r.sectors]
    return np.ascontiguousarray(take_offs + entries)


def _per_call(fun, *args):
    """Seconds per call of a compiled timing loop: the fastest of KERNEL_REPEATS runs of KERNEL_CALLS calls."""
    fun(10, *args)
    best = float("inf")
    for _ in range(KERNEL_REPEATS):
        t0 = time.process_time()
        fun(KERNEL_CALLS, *args)
        best = min(best, time.process_time() - t0)
    return best / KERNEL_CALLS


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
    runs, best = fastest_runs(p, list(range(1, n_runs + 1)), REPEATS)
    cpu = sum(best)
    n_salt = sum(len(r.jumps) for r in runs)
    rate_salt = n_salt / cpu
    statuses = sorted({r.status for r in runs})
    print(f"u* = {u_star} m/s (u*/u*c = {p.transport_stage:.2f}), {n_runs} runs of up to {jumps} jumps, one core")
    print(f"  salt_core            rtol {p.numerics.rtol:g}: {n_salt:6d} jumps in {cpu:8.3f} s = "
          f"{rate_salt:9.1f} jumps/s   (statuses {statuses})")
    steps = sum(r.counters["steps"] + r.counters["rejected_steps"] for r in runs)
    states = _flight_states(runs)
    model, atol = model_vector(p), absolute_tolerances(p)
    t_step = _per_call(_time_steps, states, model, atol, p.numerics.rtol, 2e-3)
    t_rhs = _per_call(_time_rhs, states, model)
    per_jump = steps / n_salt
    ceiling = f"{1.0 / (per_jump * t_step):,.0f}".replace(",", " ")
    print(f"  where the time goes: {per_jump:.1f} steps per jump (rejected ones included), {t_step * 1e9:.0f} ns per "
          f"step, {t_rhs * 1e9:.1f} ns per right-hand side;\n    the steps take {per_jump * t_step * 1e6:.1f} of "
          f"the {1e6 / rate_salt:.1f} µs per jump (alone they would allow {ceiling} jumps/s)")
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
