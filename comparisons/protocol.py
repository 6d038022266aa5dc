"""The protocol of a report part: a setup, a plan of tasks, the tasks' computation, and a pure analysis.

A part is a subclass of :class:`Part`, one instance of which its module holds as ``PART``:

- ``setup(preset)`` -> a frozen dataclass of every size and number the part uses (validated, one-line errors);
- ``plan(setup, done)`` -> the list of :class:`Task` the part needs, given the results ``done`` so far. The report
  calls it again after each round of tasks until every task it lists is done, so a part whose later tasks depend on
  earlier results (follow-ups, a second stage) lists them once it can;
- ``compute(args)`` -> a JSON-able result: one task, run where the report's executor puts it (this process, local
  processes, a Dask worker); a pure function of its arguments;
- ``analyse(setup, results, needs)`` -> a :class:`comparisons.sections.Section`: tables, figures and checks made from
  the stored results only (``results[name]``, read from disk when asked for) and from the Sections of the parts
  named in ``NEEDS`` (``needs[key]``).

The report owns the rest (:func:`run_part`): each result is written to ``WORKDIR/results/<task>.json`` as soon as
it is finished, under a key made of the part, its setup, the task and the package's code; a later run with the same
work directory (``--resume``) reads it back instead of computing it again. A task that raises fails the part after
every other task has finished and been stored. Timings, progress and the seed go into the Section.
"""

from __future__ import annotations

import collections
import dataclasses
import functools
import hashlib
import json
import time
from pathlib import Path

from salt_core.io import write_atomically

from .sections import Section

__all__ = ["Task", "Part", "Results", "run_part", "code_digest", "RESULTS_DIR", "run_chunk_tasks", "run_chunk",
           "gathered_runs"]

RESULTS_DIR = "results"
#: results the plans of one run keep after reading them (a plan reads the same ones again and again)
MEMO_SIZE = 64
RESULT_FORMAT = "saltation-part-result/1"


@dataclasses.dataclass(frozen=True)
class Task:
    """One unit of a part's work: ``name`` (unique in the part; letters, digits, ``-``, ``_``, ``.``) names its result
    file; ``args`` (picklable) is what ``compute`` takes; ``identity`` (JSON-able) is what its result depends on
    beyond the setup, for the key it is stored under (None: ``args``, which must then be JSON-able)."""
    name: str
    args: object
    identity: object = None


class Part:
    """Base of a report part (see the module docstring). ``KEY`` (the part's key in ``--parts`` and its file
    names), ``TITLE`` (the page's heading) and ``NEEDS`` (keys of the parts whose Sections ``analyse`` reads; the
    report runs them first) are class attributes."""
    KEY = ""
    TITLE = ""
    NEEDS: tuple = ()
    USES: tuple = ()      # parts analyse() reads when they ran before it in this report (in ``needs`` then)

    def setup(self, preset):
        raise NotImplementedError

    def plan(self, setup, done) -> list:
        raise NotImplementedError

    @staticmethod
    def compute(args):
        raise NotImplementedError

    def analyse(self, setup, results, needs) -> Section:
        raise NotImplementedError


class Results:
    """The stored results of a part's tasks, read from disk when asked for: ``results[name]``, ``name in results``,
    ``results.get(name)``, ``len(results)``; ``names`` in the plan's order. Holds nothing in memory but the names."""

    def __init__(self, directory: Path, keys: dict, memo=None):
        self._dir, self._keys = Path(directory), dict(keys)     # task name -> key of its stored result
        self._memo = memo      # an OrderedDict shared by the plans of one run: the last results read, kept

    @property
    def names(self) -> list:
        return list(self._keys)

    def __contains__(self, name) -> bool:
        return name in self._keys

    def __len__(self) -> int:
        return len(self._keys)

    def __getitem__(self, name):
        key = self._keys[name]
        if self._memo is not None and (name, key) in self._memo:
            self._memo.move_to_end((name, key))
            return self._memo[(name, key)]
        found = _stored(self._dir / f"{name}.json", key)
        if found is None:
            raise KeyError(f"the result of task {name!r} is not stored in {self._dir}")
        if self._memo is not None:
            self._memo[(name, key)] = found[0]
            while len(self._memo) > MEMO_SIZE:
                self._memo.popitem(last=False)
        return found[0]

    def get(self, name, default=None):
        return self[name] if name in self else default


@functools.lru_cache(maxsize=1)
def code_digest() -> str:
    """Digest of the package's code (salt_core, yade_scenes, comparisons): an edit makes every result new."""
    root = Path(__file__).resolve().parent.parent
    h = hashlib.sha256()
    for package in ("salt_core", "yade_scenes", "comparisons"):
        for path in sorted((root / package).glob("*.py")):
            h.update(f"{package}/{path.name}".encode())
            h.update(path.read_bytes())
    return h.hexdigest()[:16]


def task_key(part: Part, setup, task: Task) -> str:
    """The key a task's stored result must carry to be read back: part, setup, task and code."""
    what = task.args if task.identity is None else task.identity
    doc = {"part": part.KEY, "setup": _jsonable(setup), "task": task.name, "args": _jsonable(what),
           "code": code_digest()}
    return hashlib.sha256(json.dumps(doc, sort_keys=True, default=repr).encode()).hexdigest()[:32]


def _jsonable(value):
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return {"type": type(value).__name__, **{f.name: _jsonable(getattr(value, f.name))
                                                for f in dataclasses.fields(value)}}
    if isinstance(value, (list, tuple)):
        return [_jsonable(v) for v in value]
    if isinstance(value, dict):
        return {str(k): _jsonable(v) for k, v in value.items()}
    return value


def _stored(path: Path, key: str):
    """(result,) stored under ``path`` for ``key``, or None (missing, torn, another key)."""
    try:
        doc = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    if not isinstance(doc, dict) or doc.get("format") != RESULT_FORMAT or doc.get("key") != key:
        return None
    return (doc.get("result"),)


def _store(path: Path, key: str, result) -> None:
    write_atomically(path, json.dumps({"format": RESULT_FORMAT, "key": key, "result": result}), "task result")


def run_part(part: Part, preset, workdir: Path, executor=None, needs=None, stream=None) -> Section:
    """Run ``part`` on ``preset`` (see the module docstring) in ``workdir``: plan, compute what is not stored, then
    analyse. ``executor`` runs the tasks (None: a pool of ``preset.processes`` local processes, after the first task
    ran here, so that the forked workers inherit the kernels it compiled); ``needs`` maps the keys of ``NEEDS`` to
    their Sections. Raises RuntimeError naming the failed tasks once the others are stored."""
    from .executors import ProcessExecutor, SerialExecutor

    t0 = time.perf_counter()
    setup = part.setup(preset)
    directory = Path(workdir) / RESULTS_DIR
    directory.mkdir(parents=True, exist_ok=True)
    work = _Work(part, setup, directory)
    work.expand()
    if work.queue and executor is None:
        first = work.queue.pop(0)
        work.finish(first, _run_here(part, first))
        work.expand()
    local = None
    if executor is None:
        local = ProcessExecutor(preset.processes) if preset.processes > 1 and work.queue else SerialExecutor()
    try:
        work.run(executor if executor is not None else local, stream)
    finally:
        if local is not None:
            local.close()
    if work.failures:
        shown = "; ".join(f"{name}: {why}" for name, why in list(work.failures.items())[:3])
        raise RuntimeError(f"{len(work.failures)} of {len(work.keys)} tasks of part {part.KEY!r} failed ({shown}); "
                           f"the others are stored, and `--resume` runs only the failed ones")
    t2 = time.perf_counter()
    section = part.analyse(setup, Results(directory, work.keys), dict(needs or {}))
    section.timings.setdefault("plan and compute [s]", t2 - t0)
    section.timings.setdefault("analyse [s]", time.perf_counter() - t2)
    section.parameters.setdefault("tasks (computed / read back)", f"{work.computed} / {work.read_back}")
    return section


class _Work:
    """The tasks of one part run: those planned so far (``keys``), those waiting to be computed (``queue``, in the
    plan's order: a part lists first what the rest waits for) and those that failed."""

    #: wall seconds between two plans while tasks run (so that a task a finished one unlocks is queued soon), and
    #: at least this many times what the last plan took (so that planning never starves the workers)
    REPLAN, REPLAN_SHARE = 1.0, 20.0

    def __init__(self, part: Part, setup, directory: Path):
        self.part, self.setup, self.directory = part, setup, directory
        self.keys, self.failures, self.queue, self.running = {}, {}, [], set()
        self.order = {}
        self.computed = self.read_back = 0
        self.planned_at, self.replan_after = -float("inf"), self.REPLAN
        self.memo = collections.OrderedDict()

    def expand(self) -> None:
        """Plan until the plan lists nothing new, queueing what is not stored (stored results count as done)."""
        started = time.monotonic()
        while True:
            waiting = self._waiting()
            done = Results(self.directory, {n: k for n, k in self.keys.items()
                                            if n not in self.failures and n not in waiting}, self.memo)
            tasks = _planned(self.part, self.setup, done)
            self.order = {t.name: i for i, t in enumerate(tasks)}
            new = [t for t in tasks if t.name not in self.keys]
            for task in new:
                self.keys[task.name] = task_key(self.part, self.setup, task)
            todo = [t for t in new if _stored(self.directory / f"{t.name}.json", self.keys[t.name]) is None]
            self.read_back += len(new) - len(todo)
            self.queue += todo
            if len(todo) == len(new):     # nothing read back that could unlock more
                break
        self.queue.sort(key=lambda t: self.order.get(t.name, len(self.order)))
        now = time.monotonic()
        self.replan_after = max(self.REPLAN, self.REPLAN_SHARE * (now - started))
        self.planned_at = now

    def _waiting(self) -> set:
        return {t.name for t in self.queue} | self.running

    def pull(self):
        if not self.queue or time.monotonic() - self.planned_at >= self.replan_after:
            self.expand()
        if not self.queue:
            return None
        task = self.queue.pop(0)
        self.running.add(task.name)
        return task, task.args

    def run(self, executor, stream) -> None:
        from .executors import TaskProgress

        progress = TaskProgress(self.part.KEY, len(self.queue), stream=stream)
        try:
            for task, outcome in executor.stream(self.part.compute, self.pull):
                self.running.discard(task.name)
                self.finish(task, outcome)
                progress.grow(progress.done + 1 + len(self.queue) + len(self.running))
                progress.advance(failed=outcome[0] != "ok")
        finally:
            progress.close()

    def finish(self, task: Task, outcome) -> None:
        state, value = outcome
        if state == "ok":
            _store(self.directory / f"{task.name}.json", self.keys[task.name], value)
            self.failures.pop(task.name, None)
        else:
            self.failures[task.name] = value
        self.computed += 1


# -- ensembles: runs of salt_core at a few parameter sets, in chunks ---------------------------------------------

def run_chunk_tasks(n_points: int, n_runs: int, chunk: int, args) -> list:
    """Tasks ``p<i>-<k0>``: runs k0 <= k < k1 (``chunk`` of them) at parameter set i; ``args(i, k0, k1)`` is what
    the part's ``compute`` takes for them."""
    return [Task(f"p{i:02d}-{k0:04d}", args(i, k0, min(k0 + chunk, n_runs)))
            for i in range(n_points) for k0 in range(0, n_runs, chunk)]


def run_chunk(params, seed: int, key: str, n_runs: int, k0: int, k1: int) -> list:
    """The RunSummaries (as dicts) of runs k0 <= k < k1 of ``params``, run k seeded by child k of
    ``spawn(n_runs)`` of the part's stream (so that run k is the same at every parameter set)."""
    from salt_core.ensemble import summarize_run

    from .sections import part_seed_sequence
    seeds = part_seed_sequence(seed, key).spawn(n_runs)[k0:k1]
    return [dataclasses.asdict(summarize_run(params, s)) for s in seeds]


def gathered_runs(results, n_points: int, n_runs: int, chunk: int) -> list:
    """``out[i][k]``: the RunSummary of run k at parameter set i, from the results of :func:`run_chunk_tasks`."""
    from salt_core.ensemble import RunSummary
    return [[RunSummary(**r) for k0 in range(0, n_runs, chunk) for r in results[f"p{i:02d}-{k0:04d}"]]
            for i in range(n_points)]


def _planned(part: Part, setup, done: Results) -> list:
    tasks = list(part.plan(setup, done))
    names = [t.name for t in tasks]
    if len(set(names)) != len(names) or not all(isinstance(t, Task) for t in tasks):
        raise ValueError(f"part {part.KEY!r}: plan() must return Tasks with distinct names")
    bad = [n for n in names if not n or not all(c.isalnum() or c in "-_." for c in n) or n.startswith(".")]
    if bad:
        raise ValueError(f"part {part.KEY!r}: task names must be letters, digits, '-', '_' and '.' (got {bad[0]!r})")
    return tasks


def _run_here(part: Part, task: Task):
    from .executors import guarded
    return guarded(part.compute, task.args)
