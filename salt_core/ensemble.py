"""Ensembles: many trajectories over seeds and parameter sets, summarised run by run, in one or more processes.

Run ``k`` of every parameter set uses the same seed ``seeds[k]`` (children of one ``numpy.random.SeedSequence``),
so results do not depend on the number of processes, the chunking or the order runs finish in.
"""

from __future__ import annotations

import contextlib
import math
import time
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass

import numpy as np

DISCARD_JUMPS = 5       # start transient: jumps after a release from rest (measured to settle within ~5 jumps)

#: where :func:`run_ensembles` sends its chunks when no executor is passed (see :func:`use_executor`)
_default_executor = None


@dataclass(frozen=True)
class RunSummary:
    """What one trajectory contributes to the statistics.

    The jump means are over the jumps after the first ``discard`` (NaN when none is left). Bed entries count the
    entries with at least one collision and a known outcome (left the zone, stuck or passed through); an entry cut
    off by the end of the run has no outcome and is not counted.
    """
    status: str
    jumps: int              # jumps recorded
    kept: int               # jumps after the start transient
    length: float           # mean L/d_s of the kept jumps
    height: float           # mean H/d_s
    velocity: float         # mean U/u*
    entries: int
    stuck_entries: int
    collisions: int         # collisions in the counted entries
    # shares of the run's time in each regime of motion (salt_core.layouts.REGIMES)
    hops_share: float = math.nan
    flight_share: float = math.nan
    rolling_share: float = math.nan
    sliding_share: float = math.nan
    groove_share: float = math.nan
    rest_share: float = math.nan     # at rest (with eddies: rests that an eddy may end; 0 without)
    reentrainments: int = 0          # rests that an eddy ended (salt_core.saltation counters)

    @property
    def saltates(self) -> bool:
        return self.kept > 0

    @property
    def collisions_per_entry(self) -> float:
        return self.collisions / self.entries if self.entries else math.nan


def summarize_run(params, seed, discard: int = DISCARD_JUMPS) -> RunSummary:
    """Run one trajectory with ``numpy.random.default_rng(seed)`` and summarise it (see :class:`RunSummary`)."""
    from salt_core.saltation import simulate
    return summarize(simulate(params, np.random.default_rng(seed), record_path=False), params, discard)


def summarize(run, params, discard: int = DISCARD_JUMPS) -> RunSummary:
    """The :class:`RunSummary` of a trajectory ``run`` of ``params``."""
    from salt_core.saltation import entry_outcomes
    kept = run.jumps[discard:]
    d_s, u_star = params.particle.diameter, params.flow.u_star

    def mean(name, scale):
        return float(np.mean(run.jump(name)[discard:])) / scale if len(kept) else math.nan

    outcomes, collisions = entry_outcomes(run.sectors)
    counted = [i for i, o in enumerate(outcomes) if collisions[i] > 0 and o in ("left_zone", "stuck", "passed_through")]
    total = sum(t for t, _ in run.regimes.values())
    shares = {f"{name}_share": (t / total if total > 0 else math.nan) for name, (t, _) in run.regimes.items()}
    return RunSummary(status=run.status, jumps=len(run.jumps), kept=len(kept),
                      length=mean("length", d_s), height=mean("height", d_s),
                      velocity=mean("mean_velocity", u_star) if u_star > 0 else math.nan,
                      entries=len(counted), stuck_entries=sum(outcomes[i] == "stuck" for i in counted),
                      collisions=int(sum(collisions[i] for i in counted)),
                      reentrainments=run.counters["reentrainments"], **shares)


def _run_chunk(params, seeds, discard):
    return [summarize_run(params, s, discard) for s in seeds]


@contextlib.contextmanager
def use_executor(executor):
    """Within the block, :func:`run_ensembles` runs its chunks on ``executor`` (an object with
    ``map_unordered(fn, tasks)`` yielding ``(index, ("ok", value) or ("failed", reason))``, such as those of
    ``comparisons.executors``); None keeps the local process pool. A module setting, not a context variable, so
    that threads started in the block see it too."""
    global _default_executor
    before, _default_executor = _default_executor, executor
    try:
        yield executor
    finally:
        _default_executor = before


def _run_chunk_task(task):
    return _run_chunk(*task)


def current_executor():
    """The executor of the enclosing :func:`use_executor` block, or None."""
    return _default_executor


def run_ensembles(params_list, seeds, processes: int = 1, discard: int = DISCARD_JUMPS,
                  timings: dict | None = None, executor=None) -> list[list[RunSummary]]:
    """Run every parameter set with every seed: ``result[i][k]`` is run ``k`` of ``params_list[i]``.

    Run ``k`` uses ``seeds[k]`` (a ``numpy.random.SeedSequence`` or int) at every parameter set, so the results
    depend neither on ``processes`` nor on the order the runs finish in. ``processes > 1`` runs chunks of runs in a
    process pool. The first run is made first, in this process: it compiles the numba kernels or loads them from
    the cache, once, and the forked workers inherit them. Its wall time goes to ``timings["first run (compiles or
    loads the kernels)"]``, the rest to ``timings["other runs"]`` (when ``timings`` is given). ``executor`` (or
    the one of :func:`use_executor`) runs the chunks instead of the pool; a failed chunk raises RuntimeError.
    """
    params_list, seeds = list(params_list), list(seeds)
    if not (isinstance(processes, int) and processes >= 1):
        raise ValueError(f"`processes` must be an integer >= 1 (got {processes!r})")
    if not params_list or not seeds:
        return [[] for _ in params_list]
    timings = {} if timings is None else timings
    t0 = time.perf_counter()
    results = [[summarize_run(params_list[0], seeds[0], discard)]] + [[] for _ in params_list[1:]]
    t1 = time.perf_counter()
    _run_rest(params_list, seeds, processes, discard, results, executor or _default_executor)
    timings["first run (compiles or loads the kernels)"] = t1 - t0
    timings["other runs"] = time.perf_counter() - t1
    return results


def _run_rest(params_list, seeds, processes, discard, results, executor=None):
    """Append runs 1.. of the first parameter set and all runs of the others to ``results``, in seed order."""
    workers = getattr(executor, "workers", processes)
    step = len(seeds) if workers == 1 else max(1, math.ceil(len(seeds) / (2 * workers)))
    tasks = [(i, a, min(a + step, len(seeds))) for i in range(len(params_list))
             for a in range(1 if i == 0 else 0, len(seeds), step)]
    if executor is not None:
        chunks = {}
        for k, (state, value) in executor.map_unordered(
                _run_chunk_task, [(params_list[i], seeds[a:b], discard) for i, a, b in tasks]):
            if state != "ok":
                raise RuntimeError(f"runs {tasks[k][1]}..{tasks[k][2] - 1} of parameter set {tasks[k][0]} failed "
                                   f"on {getattr(executor, 'name', 'the executor')}: {value}")
            chunks[k] = value
        for k, (i, _, _) in enumerate(tasks):
            results[i].extend(chunks[k])
        return
    if processes == 1:
        for i, a, b in tasks:
            results[i].extend(_run_chunk(params_list[i], seeds[a:b], discard))
        return
    with ProcessPoolExecutor(max_workers=processes) as pool:
        futures = [pool.submit(_run_chunk, params_list[i], seeds[a:b], discard) for i, a, b in tasks]
        for (i, _, _), future in zip(tasks, futures):
            results[i].extend(future.result())
