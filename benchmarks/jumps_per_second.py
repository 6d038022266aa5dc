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

Then, in the same run, where salt_core's time goes (:func:`comparisons.speed.step_floor`): the integrator steps per
jump (rejected ones included), the cost of one Dormand–Prince step (six right-hand sides) and of one right-hand
side, averaged over the take-off and zone-entry states of these runs (one state alone misleads: where Re > 1000 the
drag is Newton's and cheaper than below, where it takes a power), the rate the steps alone would allow, and the
floor share: the part of a jump's time its steps take (the rest is event location, contact and site searches,
drawing the sectors, the loop and the Python shell). The same for runs near the threshold (u* = 0.06 m/s by
default), which roll and stick: more steps a jump, in enduring contact.

Run: .venv/bin/python benchmarks/jumps_per_second.py [u_star [jumps [runs [u_star_near]]]]
     (defaults 0.1 m/s, 100, 5, 0.06 m/s)
"""

import os
import sys
import time

from comparisons.speed import fastest_runs, step_floor
from salt_core.params import SaltationParams
from salt_core.reference import replay
from salt_core.saltation import simulate

REPEATS = 20   # salt_core runs take milliseconds: the fastest of many repeats rides out bursts of machine noise
RTOL = 3e-7


def _rates(u_star, jumps, n_runs):
    """salt_core's runs at u_star from seeds 1..n_runs, their rate and where their time goes (printed)."""
    p = SaltationParams().replace(flow={"u_star": u_star}, start={"velocity_rel": 1.0},
                                  numerics={"max_jumps": jumps, "t_max": 1e4})
    assert p.numerics.rtol == RTOL
    runs, best = fastest_runs(p, list(range(1, n_runs + 1)), REPEATS)
    cpu = sum(best)
    floor = step_floor(runs, p, cpu)
    rate = floor.jumps / cpu
    statuses = sorted({r.status for r in runs})
    ceiling = f"{1.0 / (floor.steps_per_jump * floor.t_step):,.0f}".replace(",", " ")
    print(f"u* = {u_star} m/s (u*/u*c = {p.transport_stage:.2f}), {n_runs} runs of up to {jumps} jumps, one core")
    print(f"  salt_core            rtol {p.numerics.rtol:g}: {floor.jumps:6d} jumps in {cpu:8.3f} s = "
          f"{rate:9.1f} jumps/s   (statuses {statuses})")
    print(f"  where the time goes: {floor.steps_per_jump:.1f} steps per jump (rejected ones included), "
          f"{floor.t_step * 1e9:.0f} ns per step, {floor.t_rhs * 1e9:.1f} ns per right-hand side;\n    the steps "
          f"take {floor.steps_per_jump * floor.t_step * 1e6:.1f} of the {floor.t_jump * 1e6:.1f} µs per jump: "
          f"floor share {floor.share:.2f} (alone they would allow {ceiling} jumps/s)")
    return runs, rate


def main():
    u_star = float(sys.argv[1]) if len(sys.argv) > 1 else 0.1
    jumps = int(sys.argv[2]) if len(sys.argv) > 2 else 100
    n_runs = int(sys.argv[3]) if len(sys.argv) > 3 else 5
    u_near = float(sys.argv[4]) if len(sys.argv) > 4 else 0.06
    if hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {min(os.sched_getaffinity(0))})
    simulate(SaltationParams().replace(numerics={"max_jumps": 2}), 0, record_path=False)   # compile / load
    runs, rate_salt = _rates(u_star, jumps, n_runs)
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
    _rates(u_near, jumps, n_runs)


if __name__ == "__main__":
    main()
