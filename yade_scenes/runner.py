"""Launch YADE on batches of scenes and read the results back.

YADE runs as a subprocess of Debian's python3 (the project's Python cannot ``import yade``), without YADE's TCP and
XML-RPC servers (:func:`launch_command`), in a clean environment
(no PYTHONPATH, PYTHONHOME, VIRTUAL_ENV; PYTHONNOUSERSITE=1; OMP_NUM_THREADS=1). Each process is fed the
scenes one at a time from one queue (start-up costs 1–2 s, a scene under a millisecond to build), so no process idles
while scenes wait, and a follow-up scene (an entry exported again, wider) runs as soon as it is known. The scene
script appends a ``start`` line before and a ``result`` line after each scene (and writes a byte to its stdout,
on which the runner sleeps), so when a process dies (abort, segfault) or a scene exceeds ``timeout`` wall
seconds, that scene is recorded as ``failed`` with the process's stderr and a new process takes the next scene.

Every scene that ends (any status but ``failed``) is written at once to ``WORKDIR/scenes/<key>.json``, ``key`` a
digest of the scene's spec, the yade_scenes code, the scene script and the YADE executable; a later call with
the same work directory reads those instead of running them again, so a batch killed half-way (even SIGKILL)
loses only the scenes that were running. A failed scene is never stored: it runs again.
"""

from __future__ import annotations

import collections
import ctypes
import functools
import hashlib
import json
import os
import select
import shutil
import signal
import subprocess
import threading
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

from .spec import FORMAT, UNITS, write_json

__all__ = ["SceneResult", "YadeNotFoundError", "find_yade", "launch_command", "clean_environment", "run_scenes",
           "scene_key", "run_scene_task", "write_results", "read_results", "SCRIPT", "SCENE_CACHE"]

SCRIPT = Path(__file__).with_name("scene_script.py")
REPO_ROOT = Path(__file__).resolve().parent.parent
STARTUP_ALLOWANCE = 30.0  # wall seconds a process may take before its first scene starts
STDERR_TAIL = 4000
SCENE_CACHE = "scenes"                 # sub-directory of the work directory holding one file per finished scene
SCENE_CACHE_FORMAT = "saltation-scene-result/1"


class YadeNotFoundError(RuntimeError):
    """The YADE executable is missing."""


@dataclass
class SceneResult:
    """Outcome of one scene. ``status``: left_zone, stuck, time_limit, passed_through, left_bed, collisions (the requested
    number of contacts happened) or failed (``message`` says why; ``stderr`` holds the tail of YADE's stderr).
    Times are salt_core times (the scene's t0 + YADE time) [s]; ``final_state`` is (x, y, z, vx, vy, vz, wx, wy, wz).
    ``counters``: steps at dt_free (``steps_free``) and at the contact's dt (``steps_near``), checks of the state and
    evaluations of the fluid force.
    Each collision: t_start, t_end, t_force_end [s], bed_index (salt_core numbering), margin, normal, max_penetration
    [m], position/v/w before and after."""

    name: str
    index: int
    status: str
    message: str = ""
    t_final: float | None = None
    final_state: list | None = None
    n_steps: int = 0
    counters: dict = field(default_factory=dict)
    collisions: list = field(default_factory=list)
    open_contacts: list = field(default_factory=list)
    bed_bed_interactions: dict = field(default_factory=dict)
    samples: list = field(default_factory=list)
    bed_bodies: list = field(default_factory=list)
    wall_time: float = 0.0
    stderr: str = ""

    @classmethod
    def from_record(cls, record: dict) -> "SceneResult":
        known = {k: v for k, v in record.items() if k in cls.__dataclass_fields__}
        return cls(**known)


def find_yade(executable: str | None = None) -> str:
    """Path of the YADE executable (``executable``, else ``yade`` on PATH), or raise YadeNotFoundError."""
    name = executable or "yade"
    path = shutil.which(name)
    if path is None:
        raise YadeNotFoundError(
            f"YADE executable {name!r} not found on PATH; install it with `apt-get install -y yade` "
            f"(Debian/Ubuntu) or give the path of a YADE executable")
    return path


def launch_command(yade: str, script, *args) -> list:
    """The command that runs ``script`` with YADE loaded but none of its servers: the interpreter named on the
    first line of the ``yade`` launcher script, then ``script --launcher YADE args...`` (see scene_script.main).
    A launcher that is not a Python script (a wrapper, a binary) is run as ``yade -n -x script args...``."""
    try:
        with open(yade, "rb") as f:
            first = f.readline(200).decode("utf-8", "replace").strip()
    except OSError:
        first = ""
    parts = first[2:].split() if first.startswith("#!") else []
    if parts and "python" in Path(parts[-1]).name:
        return [*parts, str(script), "--launcher", yade, *map(str, args)]
    return [yade, "-n", "-x", str(script), *map(str, args)]


def clean_environment() -> dict:
    """The environment for YADE: the current one without the virtualenv's Python variables."""
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "PYTHONHOME", "VIRTUAL_ENV")}
    venv = os.environ.get("VIRTUAL_ENV")
    if venv:
        env["PATH"] = os.pathsep.join(p for p in env.get("PATH", "").split(os.pathsep)
                                      if not p.startswith(venv))
    env.update(PYTHONNOUSERSITE="1", OMP_NUM_THREADS="1")
    return env


class _Progress:
    """Incremental reader of a progress file: the complete lines appended since the last call, in order."""

    def __init__(self, path: Path):
        self.path, self.offset, self.tail = path, 0, b""

    def read(self) -> list:
        try:
            with open(self.path, "rb") as f:
                f.seek(self.offset)
                chunk = f.read()
        except FileNotFoundError:
            return []
        self.offset += len(chunk)
        lines = (self.tail + chunk).split(b"\n")
        self.tail = lines.pop()  # a torn last line waits for its end
        records = []
        for line in lines:
            try:
                records.append(json.loads(line))
            except json.JSONDecodeError:
                continue
        return records


@functools.lru_cache(maxsize=None)
def _code_digest(script) -> str:
    """Digest of the code a scene's result depends on: yade_scenes' modules and the scene script."""
    h = hashlib.sha256()
    for path in sorted(Path(__file__).parent.glob("*.py")) + [Path(script)]:
        h.update(path.name.encode())
        h.update(path.read_bytes())
    return h.hexdigest()


def scene_key(spec, yade: str | None, script=SCRIPT, legacy: bool = False) -> str:
    """The cache key of ``spec``'s result: a digest of the spec (every field, its name too), the code, the scene
    script, the launch and the YADE executable (its path, size and modification time; None: this machine has no
    YADE, the scenes run on an executor's workers, whose YADE the key cannot see)."""
    if yade is None:
        identity = ["the executor's workers"]
    else:
        st = os.stat(yade)
        identity = [os.path.realpath(yade), st.st_size, st.st_mtime_ns]
    doc = {"format": SCENE_CACHE_FORMAT, "spec": spec.to_json(), "code": _code_digest(str(script)),
           "legacy": bool(legacy), "yade": identity}
    return hashlib.sha256(json.dumps(doc, sort_keys=True, default=str).encode()).hexdigest()[:32]


def _cached(path: Path, key: str) -> dict | None:
    """The result record stored under ``path`` for ``key``, or None (missing, unreadable, another key)."""
    try:
        doc = json.loads(path.read_text())
    except (OSError, ValueError):
        return None
    if not isinstance(doc, dict) or doc.get("format") != SCENE_CACHE_FORMAT or doc.get("key") != key:
        return None
    return doc.get("record")


def _store(path: Path, key: str, record: dict) -> None:
    """Write one finished scene's record atomically."""
    write_json(path, {"format": SCENE_CACHE_FORMAT, "key": key, "record": record})


def _die_with_parent():
    """preexec_fn: YADE gets SIGKILL when the thread that launched it ends (its launcher was killed), so that a
    killed batch leaves no YADE process running on. Linux only; elsewhere nothing."""
    if _PRCTL is not None:
        _PRCTL(1, int(signal.SIGKILL))   # PR_SET_PDEATHSIG


def _libc_prctl():
    try:
        return ctypes.CDLL(None, use_errno=True).prctl
    except (OSError, AttributeError):
        return None


_PRCTL = _libc_prctl()   # looked up here, not in the forked child, which must not load libraries


def _kill(proc):
    try:
        os.killpg(proc.pid, signal.SIGKILL)
    except (ProcessLookupError, PermissionError):
        pass
    proc.wait()


class _Queue:
    """The scenes of one :func:`run_scenes` call as (slot, spec index, spec): the given ones in order, and each
    follow-up ahead of them as soon as it is known, so that a chain of follow-ups ends early. ``take()`` waits
    while the queue is empty but a scene is still out (it may add a follow-up), and returns None when all is done;
    ``take(wait=False)`` does not wait."""

    def __init__(self, specs):
        self.items = collections.deque((i, i, spec) for i, spec in enumerate(specs))
        self.slots = len(specs)
        self.out = 0            # taken and not done
        self.aborted = False
        self.broken = None      # the failed record of a scene YADE could not even start: every other scene gets it
        self.cond = threading.Condition()

    def take(self, wait: bool = True):
        with self.cond:
            while wait and not self.items and self.out and not self.aborted:
                self.cond.wait()
            if not self.items or self.aborted:
                return None
            self.out += 1
            return self.items.popleft()

    def done(self, k: int, follow_up=None) -> None:
        with self.cond:
            if follow_up is not None:
                self.items.appendleft((self.slots, k, follow_up))
                self.slots += 1
            self.out -= 1
            self.cond.notify_all()

    def abort(self) -> None:
        with self.cond:
            self.aborted = True
            self.cond.notify_all()


class _Yade:
    """One worker's YADE process, launched when a scene needs it and fed one scene at a time on its stdin; after a
    crash or a time-out the next scene launches another. A ``script`` other than :data:`SCRIPT` takes a batch file
    instead (``BATCH PROGRESS FIRST``, benchmarks of older scene scripts): one process per scene."""

    def __init__(self, exe, script, legacy: bool, workdir: Path, tag: str, timeout: float, poll: float = 0.05):
        self.exe, self.script, self.legacy, self.workdir, self.tag = exe, script, legacy, workdir, tag
        self.timeout, self.poll = timeout, poll
        self.queue_fed = Path(script) == SCRIPT
        self.progress_path = workdir / f"progress-{tag}.jsonl"
        self.progress = _Progress(self.progress_path)
        self.proc = self.err = self.err_path = None
        self.stdout_open = False
        self.fresh = True               # the scene sent is the first of its process
        self.launches = 0

    def _launch(self, spec) -> None:
        self.err_path = self.workdir / f"stderr-{self.tag}-{self.launches}.txt"
        self.launches += 1
        if self.queue_fed:
            args = (self.progress_path,)
        else:
            batch = self.workdir / f"batch-{self.tag}.json"
            batch.write_text(json.dumps({"format": FORMAT, "units": UNITS, "repo_root": str(REPO_ROOT),
                                         "scenes": [spec.to_json()]}))
            args = (batch, self.progress_path, 0)
        command = ([self.exe, "-n", "-x", str(self.script), *map(str, args)] if self.legacy
                   else launch_command(self.exe, self.script, *args))
        self.err = open(self.err_path, "wb")
        self.proc = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=self.err,
                                     stdin=subprocess.PIPE if self.queue_fed else subprocess.DEVNULL,
                                     env=clean_environment(), cwd=str(self.workdir), start_new_session=True,
                                     preexec_fn=_die_with_parent)
        self.stdout_open = True
        if self.queue_fed:
            self._send({"format": FORMAT, "units": UNITS, "repo_root": str(REPO_ROOT)})

    def _send(self, doc) -> None:
        try:
            self.proc.stdin.write((json.dumps(doc) + "\n").encode())
            self.proc.stdin.flush()
        except OSError:      # the process has died: seen, and recorded, by the wait that follows
            pass

    def _end(self, kill: bool) -> str:
        """Let the process end (``kill``: end it now); the tail of its stderr."""
        if kill:
            _kill(self.proc)
        else:
            if self.proc.stdin:
                try:
                    self.proc.stdin.close()
                except OSError:
                    pass
            try:
                self.proc.wait(timeout=STARTUP_ALLOWANCE)
            except subprocess.TimeoutExpired:
                _kill(self.proc)
        self.proc.stdout.close()
        self.err.close()
        self.proc = None
        return self.err_path.read_text(errors="replace")[-STDERR_TAIL:]

    def close(self) -> None:
        if self.proc is not None:
            self._end(kill=False)

    def _wait_for_a_line(self, seconds: float) -> None:
        """Sleep until the process writes to its stdout (the scene script writes a byte after each progress line,
        so this side wakes at once and spends nothing while a scene runs) or ``seconds`` pass."""
        if self.stdout_open:
            ready, _, _ = select.select([self.proc.stdout], [], [], seconds)
            if ready and not os.read(self.proc.stdout.fileno(), 65536):
                self.stdout_open = False    # closed: the process is ending; poll until it has
        else:
            time.sleep(min(seconds, self.poll))

    def send(self, slot: int, spec) -> None:
        """Give the process (launched if there is none) its next scene; :meth:`wait` for its result."""
        if self.proc is not None and self.proc.poll() is not None:   # died between scenes (its thread ended)
            self._end(kill=False)
        self.fresh = self.proc is None or not self.queue_fed
        if self.fresh:
            self._launch(spec)
        if self.queue_fed:
            self._send({"index": slot, "scene": spec.to_json()})

    def wait(self) -> tuple[dict, bool]:
        """(record, broken) of the scene sent: its result line, or a failed record saying why; ``broken`` when a
        process launched for it ended or hung before it started (YADE itself does not work here)."""
        fresh = self.fresh
        since, limit = time.monotonic(), self.timeout + (STARTUP_ALLOWANCE if fresh else 0.0)
        started = False
        while True:
            ended = self.proc.poll() is not None
            for rec in self.progress.read():
                if rec.get("event") == "start":
                    started, since, limit = True, time.monotonic(), self.timeout
                elif rec.get("event") == "result":
                    if not self.queue_fed:
                        self._end(kill=False)
                    return rec, False
            left = limit - (time.monotonic() - since)
            if ended or left <= 0.0:
                break
            self._wait_for_a_line(min(left, 1.0))
        timed_out = not ended
        code = self.proc.returncode
        stderr = self._end(kill=timed_out)
        if not started and fresh:
            why = (f"timed out after {self.timeout + STARTUP_ALLOWANCE:g} s before the first scene started" if timed_out
                   else f"YADE process ended (exit code {code}) before the scene started")
            return {"status": "failed", "message": why, "stderr": stderr}, True
        why = (f"timed out after {self.timeout:g} s wall time" if timed_out
               else f"YADE process died (exit code {code}) during this scene")
        return {"status": "failed", "message": why, "stderr": stderr}, False


def run_scenes(specs, workdir, *, processes: int = 2, timeout: float = 120.0, yade: str | None = None,
               script=SCRIPT, legacy_launch: bool = False, reuse: bool = True, follow=None, executor=None,
               local: bool = False):
    """Run ``specs`` (SceneSpec) in up to ``processes`` YADE processes; returns a SceneResult per spec, in order.

    Each process takes the next scene of one queue when it has ended the last, so a process is never idle while
    scenes wait. ``follow(k, result)``, when given, is called with each result of spec ``k`` that did not fail and
    returns a SceneSpec to run in its place (its result becomes spec ``k``'s), or None: a follow-up runs ahead of the
    scenes still queued, beside the others (an entry exported again, wider, when its grain went over the edge of
    its bed). A process gets its next scene the moment it has ended one, before that result is stored and
    followed.

    ``timeout`` is the wall-time limit of one scene [s]. ``workdir`` receives the progress logs and stderr of every
    process, and ``scenes/<key>.json`` for every scene that ended (module docstring): with ``reuse`` (the default)
    a scene found there is read, not run. ``reuse=False`` runs every scene (timings).
    Raises YadeNotFoundError when YADE is missing; a scene that fails does not raise.
    ``script`` and ``legacy_launch`` (``yade -n -x script``, with YADE's servers) are for benchmarks of other
    scene scripts.

    ``executor`` (a ``comparisons.executors.Executor``; default: the one of
    :func:`salt_core.ensemble.use_executor`, if any) runs each scene as one task on its workers instead of the
    local processes (:func:`run_scene_task`); the cache stays on this side, so a worker needs no shared files,
    and a worker without YADE fails its scenes with one line while the others go on. ``local`` keeps the scenes
    in local processes whatever the executor (timings of this machine).
    """
    specs = list(specs)
    names = [s.name for s in specs]
    if len(set(names)) != len(names):
        raise ValueError("scene names in a batch must be unique")
    if processes < 1:
        raise ValueError(f"`processes` must be >= 1 (got {processes})")
    if executor is None and not local and Path(script) == SCRIPT and not legacy_launch:
        from salt_core.ensemble import current_executor
        executor = current_executor()
    if executor is not None:
        return _run_on_executor(specs, workdir, executor, timeout=timeout, yade=yade, reuse=reuse, follow=follow)
    exe = find_yade(yade)
    # absolute: YADE runs with the work directory as its cwd, where a relative path would point elsewhere
    workdir = Path(workdir).resolve()
    cache = workdir / SCENE_CACHE
    cache.mkdir(parents=True, exist_ok=True)
    for old in workdir.glob("progress-*.jsonl"):   # the logs of this call only
        old.unlink()
    queue = _Queue(specs)
    records, errors = {}, []
    follow_lock = threading.Lock()

    def start(item, yade_process):
        """(item, key, record) of a scene taken from the queue: its record when it is in the cache (or YADE is
        broken here), else None and the scene is sent to ``yade_process``."""
        if item is None:
            return None
        slot, k, spec = item
        key = scene_key(spec, exe, script, legacy_launch)
        rec = _cached(cache / f"{key}.json", key) if reuse else None
        if rec is None and queue.broken is not None:
            rec = dict(queue.broken)
        if rec is None:
            yade_process.send(slot, spec)
        return item, key, rec

    def finish(k, spec, rec):
        follow_up = None
        try:
            rec = records[k] = {**rec, "name": spec.name, "index": k}
            if follow is not None and rec.get("status") != "failed":
                with follow_lock:
                    follow_up = follow(k, SceneResult.from_record(rec))
        finally:
            queue.done(k, follow_up)

    def work(tag):
        yade_process = _Yade(exe, script, legacy_launch, workdir, tag, timeout)
        try:
            current = start(queue.take(), yade_process)
            while current is not None:
                (slot, k, spec), key, rec = current
                following = None
                if rec is None:
                    rec, broken = yade_process.wait()
                    if broken:
                        queue.broken = rec
                    # the process is idle: its next scene goes out before this side's bookkeeping of the last
                    following = start(queue.take(wait=False), yade_process)
                    if not broken and rec.get("status") != "failed":
                        _store(cache / f"{key}.json", key, rec)
                finish(k, spec, rec)
                current = following or start(queue.take(), yade_process)
        except BaseException as exc:  # pragma: no cover - reported below
            errors.append(exc)
            queue.abort()
        finally:
            yade_process.close()

    threads = [threading.Thread(target=work, args=(str(c),)) for c in range(min(processes, len(specs)))]
    for th in threads:
        th.start()
    for th in threads:
        th.join()
    if errors:
        raise errors[0]
    return [SceneResult.from_record(records.get(i, {"status": "failed", "message": "no result recorded",
                                                     "name": spec.name, "index": i}))
            for i, spec in enumerate(specs)]


def _run_on_executor(specs, workdir, executor, *, timeout, yade, reuse, follow):
    """:func:`run_scenes` with one executor task per scene. The scenes run in rounds: the given ones, then the
    follow-ups their results asked for, and so on (each chain of follow-ups is a function of its results only, so
    the records are those of the local runner)."""
    try:
        exe = find_yade(yade)
    except YadeNotFoundError:
        exe = None                  # the workers may have it: each says so for itself
    cache = Path(workdir).resolve() / SCENE_CACHE
    cache.mkdir(parents=True, exist_ok=True)
    records = {}
    current = list(enumerate(specs))        # (spec index, spec) of this round
    while current:
        keys = [scene_key(spec, exe) for _, spec in current]
        found = [_cached(cache / f"{key}.json", key) if reuse else None for key in keys]
        todo = [j for j, rec in enumerate(found) if rec is None]
        tasks = [(current[j][1], yade, timeout) for j in todo]
        following = []
        finished = [(j, rec) for j, rec in enumerate(found) if rec is not None]
        for t, (state, value) in executor.map_unordered(run_scene_task, tasks):
            j = todo[t]
            rec = value if state == "ok" else {"status": "failed", "message": f"the task failed: {value}"}
            if rec.get("status") != "failed":
                _store(cache / f"{keys[j]}.json", keys[j], rec)
            finished.append((j, rec))
        for j, rec in sorted(finished, key=lambda item: item[0]):
            k, spec = current[j]
            records[k] = {**rec, "name": spec.name, "index": k}
            follow_up = follow(k, SceneResult.from_record(records[k])) if follow and rec.get("status") != "failed" \
                else None
            if follow_up is not None:
                following.append((k, follow_up))
        current = following
    return [SceneResult.from_record(records[i]) for i in range(len(specs))]


_WORKER_PROCESSES = {}      # (process id, executable, timeout, thread) -> _Yade of that worker thread
_WORKER_LOCK = threading.Lock()


def run_scene_task(task) -> dict:
    """Run one scene where an executor put it: ``task`` = (SceneSpec, YADE executable or None, timeout [s]).
    Returns the scene's record. Each worker thread keeps one YADE process for the scenes it is given (YADE's start
    costs a second or two), in a temporary directory of its own; a worker without YADE returns a failed record
    saying so (with ``yade_missing``)."""
    import socket
    import tempfile

    spec, yade, timeout = task
    where = f"{socket.gethostname()} (process {os.getpid()})"
    try:
        exe = find_yade(yade)
    except YadeNotFoundError as exc:
        return {"status": "failed", "message": f"on {where}: {exc}", "yade_missing": True}
    # the process id too: a forked worker inherits its parent's table, whose YADE processes are not its own
    slot = (os.getpid(), exe, float(timeout), threading.get_ident())
    with _WORKER_LOCK:
        process = _WORKER_PROCESSES.get(slot)
        if process is None:
            if not any(key[0] == os.getpid() for key in _WORKER_PROCESSES):
                import atexit
                import multiprocessing.util
                atexit.register(_close_worker_processes)
                # a pool's worker process ends without atexit, but runs multiprocessing's finalizers
                multiprocessing.util.Finalize(None, _close_worker_processes, exitpriority=10)
            workdir = Path(tempfile.mkdtemp(prefix="saltation-yade-"))
            process = _WORKER_PROCESSES[slot] = _Yade(exe, SCRIPT, False, workdir, f"t{len(_WORKER_PROCESSES)}",
                                                      float(timeout))
    process.send(0, spec)
    rec, _ = process.wait()
    if rec.get("status") == "failed":
        rec = {**rec, "message": f"on {where}: {rec.get('message', '')}"}
    return rec


def _close_worker_processes() -> None:
    """End this process's YADE processes of :func:`run_scene_task` and remove their directories."""
    with _WORKER_LOCK:
        for slot in [key for key in _WORKER_PROCESSES if key[0] == os.getpid()]:
            process = _WORKER_PROCESSES.pop(slot)
            process.close()
            shutil.rmtree(process.workdir, ignore_errors=True)


def write_results(results, path) -> None:
    """Write SceneResults to ``path`` as JSON (atomically)."""
    doc = {"format": "saltation-yade-results/1", "units": UNITS, "scenes": [asdict(r) for r in results]}
    write_json(path, doc, indent=1)


def read_results(path):
    """SceneResults from a file written by :func:`write_results`."""
    doc = json.loads(Path(path).read_text())
    return [SceneResult.from_record(r) for r in doc["scenes"]]

