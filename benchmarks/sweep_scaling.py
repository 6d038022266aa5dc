"""Sweep executors side by side, and the memory of a 10^6-jump point.

    .venv/bin/python benchmarks/sweep_scaling.py [--tasks 8] [--rounds 2] [--jumps 1000000]

1. The same sweep (tasks of at least a second each) on 1 process, a pool of 2 processes and a local Dask cluster of
   2 workers (with the settings of ``executors.LOCAL_DASK_CONFIG``, and with Dask's own), in turns, ``--rounds``
   times; prints the best wall time of each and the ratios 1 process / pool (issue #20 asks >= 1.8 on 2 cores) and
   Dask / pool (within 15 %), and that the tables are identical. Every executor has its kernels loaded before its
   timed sweep; the start-up (cluster start, kernel loading) is printed beside it. On a shared machine only the
   ratios of one run mean anything.
2. A point of at least ``--jumps`` jumps in total (runs of up to 2000 jumps) and one of a tenth as many, each in a fresh process
   in this one process's executor; prints the peak resident memory of both: the statistics stream (a task keeps
   a few numbers per run), so the peak is that of one run, whatever the number of jumps a point.
"""

from __future__ import annotations

import argparse
import json
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

JUMPS_PER_RUN = 2000
SWEEP = """
[sweep]
seed = 1
runs = {runs}
runs_per_task = {per_task}

[base.flow]
u_star = 0.12

[base.numerics]
max_jumps = {jumps}
t_max = 100000.0

[grid]
"contact.restitution" = {restitutions}
"""

MEMORY_CHILD = """
import io, json, resource, sys
from comparisons import executors, sweep
cfg = sweep.load_sweep(sys.argv[1])
sweep.run_sweep(cfg, sys.argv[2], executors.SerialExecutor(), progress_stream=io.StringIO(), terminal=False)
import pyarrow.parquet as pq
jumps = pq.read_table(sys.argv[2] + "/points.parquet").to_pydict()["jumps"][0]
print(json.dumps({"jumps": jumps, "peak_rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024}))
"""


def _write(tmp: Path, name: str, **fields) -> Path:
    path = tmp / name
    path.write_text(SWEEP.format(**fields))
    return path


def _tree_cpu() -> dict:
    """{pid: CPU seconds} of this process and its descendants (the pool's processes, the Dask workers)."""
    import psutil
    me = psutil.Process()
    out = {}
    for proc in [me, *me.children(recursive=True)]:
        try:
            t = proc.cpu_times()
            out[proc.pid] = t.user + t.system
        except psutil.Error:   # ended in between
            pass
    return out


def _timed_sweep(config, out, executor) -> tuple:
    """(wall seconds, CPU seconds of this process and its descendants) of one sweep. The CPU seconds do not depend
    much on what else runs on the machine, so they show an executor's own overhead where the wall time cannot."""
    import io

    from comparisons import sweep
    cpu0 = _tree_cpu()
    t0 = time.perf_counter()
    sweep.run_sweep(sweep.load_sweep(config), out, executor, progress_stream=io.StringIO(), terminal=False)
    wall = time.perf_counter() - t0
    cpu1 = _tree_cpu()
    return wall, sum(c - cpu0.get(pid, 0.0) for pid, c in cpu1.items())


def executors_side_by_side(tmp: Path, n_tasks: int, rounds: int) -> None:
    from comparisons import executors, sweep
    # one task: 25 runs of 2000 jumps (about a second or more on one core)
    config = _write(tmp, "scaling.toml", runs=25 * n_tasks // 2, per_task=25, jumps=JUMPS_PER_RUN,
                    restitutions="[0.6, 0.8]")
    cfg = sweep.load_sweep(config)
    t0 = time.perf_counter()
    executors.SerialExecutor().warm_up(sweep.run_task, sweep.warm_up_payload(cfg))
    here = time.perf_counter() - t0

    def dask_defaults():
        tuned, executors.LOCAL_DASK_CONFIG = executors.LOCAL_DASK_CONFIG, {}
        try:
            return executors.DaskExecutor(local_workers=2)
        finally:
            executors.LOCAL_DASK_CONFIG = tuned

    kinds = {"1 process": lambda: executors.SerialExecutor(),
             "pool of 2 processes": lambda: executors.ProcessExecutor(2),
             "local Dask, 2 workers": lambda: executors.DaskExecutor(local_workers=2),
             "local Dask, its defaults": dask_defaults}
    best = {k: float("inf") for k in kinds}
    cpu = {k: float("inf") for k in kinds}
    start = {k: float("inf") for k in kinds}
    warm = {k: float("inf") for k in kinds}
    tables = {}
    for r in range(rounds):
        for kind, make in kinds.items():
            out = tmp / f"{kind.replace(' ', '_').replace(',', '')}-{r}"
            t0 = time.perf_counter()
            with make() as ex:
                t1 = time.perf_counter()
                # the kernels are loaded where the tasks run before the timed sweep, for every executor alike: this
                # process's were loaded above (the pool's forks inherit them), each Dask worker loads its own
                ex.warm_up(sweep.run_task, sweep.warm_up_payload(cfg))
                t2 = time.perf_counter()
                wall, used = _timed_sweep(config, out, ex)
                best[kind], cpu[kind] = min(best[kind], wall), min(cpu[kind], used)
            start[kind], warm[kind] = min(start[kind], t1 - t0), min(warm[kind], t2 - t1)
            tables[kind] = (out / "points.csv").read_bytes()
    one_task = best["1 process"] / n_tasks
    print(f"{n_tasks} tasks of about {one_task:.2f} s on one core; best of {rounds} rounds: wall and CPU seconds "
          f"of the sweep (CPU: this process and its children), start-up before it:")
    for kind, t in best.items():
        first = f"kernels loaded in this process {here:.2f} s" if kind in ("1 process", "pool of 2 processes") \
            else f"cluster start {start[kind]:.2f} s, kernels loaded on its workers {warm[kind]:.2f} s"
        print(f"  {kind:<24} {t:7.2f} s  CPU {cpu[kind]:6.2f} s   ({first})")
    pool = best["pool of 2 processes"]
    print(f"  1 process / pool of 2:  {best['1 process'] / pool:.2f}x  (asked: >= 1.8)")
    print(f"  Dask 2 workers / pool:  {best['local Dask, 2 workers'] / pool:.3f}  (asked: within 1.15; with Dask's "
          f"default settings {best['local Dask, its defaults'] / pool:.3f})")
    print(f"  CPU Dask / pool:        {cpu['local Dask, 2 workers'] / cpu['pool of 2 processes']:.3f}  (with Dask's "
          f"default settings {cpu['local Dask, its defaults'] / cpu['pool of 2 processes']:.3f})")
    print(f"  identical points tables: {'yes' if len(set(tables.values())) == 1 else 'NO'}")


def memory_of_a_point(tmp: Path, jumps: int) -> None:
    rows = []
    for total in (jumps // 10, jumps):
        runs = max(1, -(-total // (JUMPS_PER_RUN // 2)))   # some runs stick before their 2000 jumps
        config = _write(tmp, f"memory-{total}.toml", runs=runs, per_task=50, jumps=JUMPS_PER_RUN,
                        restitutions="[0.65]")
        t0 = time.perf_counter()
        proc = subprocess.run([sys.executable, "-c", MEMORY_CHILD, str(config), str(tmp / f"memory-{total}")],
                              capture_output=True, text=True, check=True)
        got = json.loads(proc.stdout.strip().splitlines()[-1])
        rows.append((runs, got["jumps"], got["peak_rss_mb"], time.perf_counter() - t0))
    print(f"peak resident memory of one point in one process (runs of {JUMPS_PER_RUN} jumps):")
    for runs, n, mb, wall in rows:
        print(f"  {runs:6d} runs, {n:8d} jumps: {mb:6.0f} MB  ({wall:.0f} s)")
    print(f"  ratio of the peaks (10x the jumps): {rows[1][2] / rows[0][2]:.3f}")


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--tasks", type=int, default=8, help="tasks of the scaling sweep (default 8)")
    parser.add_argument("--rounds", type=int, default=2, help="rounds of the three executors (default 2)")
    parser.add_argument("--jumps", type=int, default=1_000_000, help="jumps of the memory point (default 1e6; 0: "
                                                                      "no memory measurement)")
    args = parser.parse_args(argv)
    with tempfile.TemporaryDirectory() as tmp:
        executors_side_by_side(Path(tmp), args.tasks, args.rounds)
        if args.jumps:
            memory_of_a_point(Path(tmp), args.jumps)
    print(f"(this process: peak {resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024:.0f} MB)")


if __name__ == "__main__":
    main()
