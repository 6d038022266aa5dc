"""The fuzz harness at scale: random parameter sets over the whole declared space (salt_core.fuzz), every status
and failure reason counted, the failing cases listed with the parameters that reproduce them.

Run: .venv/bin/python benchmarks/fuzz.py [runs [seed [max_jumps [processes]]]]   (defaults 1000, 0, 200, 2)
Case i is reproduced alone by salt_core.fuzz._one((i, seed, max_jumps, 30.0, SUPPORT_SHARE, True,
TURBULENCE_SHARE)) (salt_core.fuzz; a third of the cases with eddy fluctuations).
"""

import json
import sys
import time

from salt_core.fuzz import fuzz, summarize_cases


def main():
    n = int(sys.argv[1]) if len(sys.argv) > 1 else 1000
    seed = int(sys.argv[2]) if len(sys.argv) > 2 else 0
    max_jumps = int(sys.argv[3]) if len(sys.argv) > 3 else 200
    processes = int(sys.argv[4]) if len(sys.argv) > 4 else 2
    t0 = time.perf_counter()
    done = []

    def progress(case):
        done.append(case)
        if len(done) % 100 == 0:
            print(f"  {len(done)} of {n} runs, {time.perf_counter() - t0:.0f} s", flush=True)

    cases = fuzz(n, seed, max_jumps=max_jumps, processes=processes, progress=progress)
    summary = summarize_cases(cases)
    print(f"{summary['runs']} runs, {summary['jumps']} jumps in {time.perf_counter() - t0:.0f} s")
    print("by status:", json.dumps(summary["by_status"], sort_keys=True))
    print("failures by reason:", json.dumps(summary["by_reason"], sort_keys=True))
    print("slowest (index, wall s, status):", summary["slowest"])
    print("passed through the bed (runs, of):", json.dumps(summary["passed_through"]))
    for c in cases:
        if c.status in ("failed", "exception"):
            print(f"case {c.index}: {c.status} {c.reason or c.error}; {json.dumps(c.params)}")


if __name__ == "__main__":
    main()
