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

import dataclasses
import functools
import hashlib
import json
import time
from pathlib import Path

from salt_core.io import write_atomically

from .sections import Section

__all__ = ["Task", "Part", "Results", "run_part", "code_digest", "RESULTS_DIR"]

RESULTS_DIR = "results"
RESULT_FORMAT = "saltation-part-result/1"


@dataclasses.dataclass(frozen=True)
class Task:
    """One unit of a part's work: ``name`` (unique in the part; letters, digits, ``-``, ``_``, ``.``) names its result
    file; ``args`` (picklable, and JSON-able for its key) is what ``compute`` takes."""
    name: str
    args: object


class Part:
    """Base of a report part (see the module docstring). ``KEY`` (the part's key in ``--parts`` and its file
    names), ``TITLE`` (the page's heading) and ``NEEDS`` (keys of the parts whose Sections ``analyse`` reads; the
    report runs them first) are class attributes."""
    KEY = ""
    TITLE = ""
    NEEDS: tuple = ()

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

    def __init__(self, directory: Path, keys: dict):
        self._dir, self._keys = Path(directory), dict(keys)     # task name -> key of its stored result

    @property
    def names(self) -> list:
        return list(self._keys)

    def __contains__(self, name) -> bool:
        return name in self._keys

    def __len__(self) -> int:
        return len(self._keys)

    def __getitem__(self, name):
        found = _stored(self._dir / f"{name}.json", self._keys[name])
        if found is None:
            raise KeyError(f"the result of task {name!r} is not stored in {self._dir}")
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
    doc = {"part": part.KEY, "setup": _jsonable(setup), "task": task.name, "args": _jsonable(task.args),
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
    from .executors import ProcessExecutor, SerialExecutor, TaskProgress

    t0 = time.perf_counter()
    setup = part.setup(preset)
    directory = Path(workdir) / RESULTS_DIR
    directory.mkdir(parents=True, exist_ok=True)
    keys, failures, counts = {}, {}, {"computed": 0, "read back": 0}
    compute_seconds = 0.0
    local = None
    try:
        while True:
            tasks = _planned(part, setup, Results(directory, {n: k for n, k in keys.items() if n not in failures}))
            new = [t for t in tasks if t.name not in keys]
            for task in new:
                keys[task.name] = task_key(part, setup, task)
            todo = [t for t in new if _stored(directory / f"{t.name}.json", keys[t.name]) is None]
            counts["read back"] += len(new) - len(todo)
            if not new:
                break
            t1 = time.perf_counter()
            if todo and executor is None and local is None:
                first, todo = todo[0], todo[1:]
                _finish(directory, keys, failures, first, _run_here(part, first))
                counts["computed"] += 1
                local = ProcessExecutor(preset.processes) if preset.processes > 1 and todo else SerialExecutor()
            runner = executor if executor is not None else local
            if todo:
                progress = TaskProgress(f"{part.KEY}", len(todo), stream=stream)
                try:
                    for i, (state, value) in runner.map_unordered(part.compute, [t.args for t in todo]):
                        _finish(directory, keys, failures, todo[i], (state, value))
                        progress.advance(failed=state != "ok")
                finally:
                    progress.close()
                counts["computed"] += len(todo)
            compute_seconds += time.perf_counter() - t1
    finally:
        if local is not None:
            local.close()
    if failures:
        shown = "; ".join(f"{name}: {why}" for name, why in list(failures.items())[:3])
        raise RuntimeError(f"{len(failures)} of {len(keys)} tasks of part {part.KEY!r} failed ({shown}); the "
                           f"others are stored, and `--resume` runs only the failed ones")
    t2 = time.perf_counter()
    section = part.analyse(setup, Results(directory, keys), dict(needs or {}))
    section.timings.setdefault("plan and compute [s]", t2 - t0)
    section.timings.setdefault("analyse [s]", time.perf_counter() - t2)
    section.parameters.setdefault("tasks (computed / read back)", f"{counts['computed']} / {counts['read back']}")
    return section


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


def _finish(directory: Path, keys: dict, failures: dict, task: Task, outcome) -> None:
    state, value = outcome
    if state == "ok":
        _store(directory / f"{task.name}.json", keys[task.name], value)
        failures.pop(task.name, None)
    else:
        failures[task.name] = value
