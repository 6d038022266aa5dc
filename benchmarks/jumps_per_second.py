"""Jumps per second of the compiled saltation loop on one core (full model, no Basset), at the default tolerance.

Prints the rate of one long trajectory above the threshold of motion, after a warm-up run that pays the compile.
Run: .venv/bin/python benchmarks/jumps_per_second.py [u_star] [jumps]
"""

import sys
import time

from salt_core.params import SaltationParams
from salt_core.saltation import simulate


def main():
    u_star = float(sys.argv[1]) if len(sys.argv) > 1 else 0.1
    jumps = int(sys.argv[2]) if len(sys.argv) > 2 else 2000
    p = SaltationParams().replace(flow={"u_star": u_star}, start={"velocity_rel": 1.0},
                                  numerics={"max_jumps": jumps, "t_max": 1e4})
    simulate(p.replace(numerics={"max_jumps": 2}), 0, record_path=False)   # compile / load the cache
    total_jumps = 0
    total_time = 0.0
    statuses = {}
    for seed in range(1, 6):
        t0 = time.perf_counter()
        run = simulate(p, seed, record_path=False)
        total_time += time.perf_counter() - t0
        total_jumps += run.counters["jumps"]
        statuses[run.status] = statuses.get(run.status, 0) + 1
    print(f"u* = {u_star} m/s (u*/u*c = {p.transport_stage:.2f}), rtol = {p.numerics.rtol:g}: "
          f"{total_jumps} jumps in {total_time:.3f} s = {total_jumps / total_time:.0f} jumps/s; statuses {statuses}")


if __name__ == "__main__":
    main()
