"""salt_core's jumps per second on two commits, side by side in one run on this machine.

Each commit is checked out into a temporary work tree; the two are timed in alternating subprocesses (A B A B ...),
each pinned to one core, on the runs of ``benchmarks/jumps_per_second.py`` (u* = 0.1 m/s, up to 100 jumps, seeds
1..5, the fastest of 20 repeats of each run). The first round of each compiles its kernels and is not counted.
It prints every round's rates, the medians, and the ratio new / old; the runs' digests must agree when a change was
meant to leave the runs as they are.

Run: .venv/bin/python benchmarks/compare_commits.py OLD [NEW [ROUNDS]]   (NEW: the work tree as it is; 4 rounds)
"""

import json
import os
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

PROBE = r"""
import hashlib, json, os, sys
import numpy as np
os.sched_setaffinity(0, {min(os.sched_getaffinity(0))})
from comparisons.speed import fastest_runs
from salt_core.params import SaltationParams
from salt_core.saltation import simulate
p = SaltationParams().replace(flow={"u_star": 0.1}, start={"velocity_rel": 1.0},
                              numerics={"max_jumps": 100, "t_max": 1e4})
simulate(p.replace(numerics={"max_jumps": 2}), 0, record_path=False)
runs, best = fastest_runs(p, [1, 2, 3, 4, 5], 20)
h = hashlib.sha256()
for r in runs:
    for a in (r.jumps, r.collisions, r.sectors):
        h.update(np.ascontiguousarray(a).tobytes())
print(json.dumps({"rate": sum(len(r.jumps) for r in runs) / sum(best), "digest": h.hexdigest()[:16]}))
"""


def _tree(commit, tmp):
    """A work tree of ``commit`` (None: this one as it is)."""
    if commit is None:
        return ROOT
    path = Path(tmp) / commit
    subprocess.run(["git", "-C", str(ROOT), "worktree", "add", "--detach", "-f", str(path), commit], check=True,
                   capture_output=True)
    return path


def _measure(tree):
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    env["PYTHONPATH"] = str(tree)
    out = subprocess.run([sys.executable, "-c", PROBE], env=env, cwd=str(tree), check=True, capture_output=True,
                         text=True).stdout
    return json.loads(out.strip().splitlines()[-1])


def main():
    if len(sys.argv) < 2:
        sys.exit("usage: compare_commits.py OLD [NEW [ROUNDS]]")
    old = sys.argv[1]
    new = sys.argv[2] if len(sys.argv) > 2 and sys.argv[2] != "." else None
    rounds = int(sys.argv[3]) if len(sys.argv) > 3 else 4
    with tempfile.TemporaryDirectory() as tmp:
        trees = {"old": _tree(old, tmp), "new": _tree(new, tmp)}
        try:
            for name, tree in trees.items():
                _measure(tree)   # compile
            rates = {"old": [], "new": []}
            digests = {}
            for i in range(rounds):
                for name, tree in trees.items():
                    r = _measure(tree)
                    rates[name].append(r["rate"])
                    digests[name] = r["digest"]
                print(f"round {i + 1}: old {rates['old'][-1]:9.0f}  new {rates['new'][-1]:9.0f} jumps/s")
        finally:
            for name, tree in trees.items():
                if tree != ROOT:
                    subprocess.run(["git", "-C", str(ROOT), "worktree", "remove", "--force", str(tree)],
                                   capture_output=True)
    m_old, m_new = statistics.median(rates["old"]), statistics.median(rates["new"])
    print(f"median: old ({old}) {m_old:.0f}, new ({new or 'work tree'}) {m_new:.0f} jumps/s; "
          f"new / old = {m_new / m_old:.3f}")
    print(f"digests of the runs: old {digests['old']}, new {digests['new']}"
          + ("  (the same runs)" if digests["old"] == digests["new"] else "  (the runs differ)"))


if __name__ == "__main__":
    main()
