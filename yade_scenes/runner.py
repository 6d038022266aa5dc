"""Launch YADE on batches of scenes and read the results back.

YADE runs as a subprocess of Debian's python3 (the project's Python cannot ``import yade``), without YADE's TCP and
XML-RPC servers (:func:`launch_command`), in a clean environment
(no PYTHONPATH, PYTHONHOME, VIRTUAL_ENV; PYTHONNOUSERSITE=1; OMP_NUM_THREADS=1). Each process runs a contiguous
chunk of the scenes (start-up costs 1–2 s, a scene under a millisecond to build). The scene script appends a
``start`` line before and a ``result`` line after each scene, so when a process dies (abort, segfault) or a scene
exceeds ``timeout`` wall seconds, that scene is recorded as ``failed`` with the process's stderr and a new process
continues with the next scene.

Every scene that ends (any status but ``failed``) is written at once to ``WORKDIR/scenes/<key>.json``, ``key`` a
digest of the scene's spec, the yade_scenes code, the scene script and the YADE executable; a later call with
the same work directory reads those instead of running them again, so a batch killed half-way (even SIGKILL)
loses only the scenes that were running. A failed scene is never stored: it runs again.
"""

from __future__ import annotations

import ctypes
import functools
import hashlib
import json
import os
import shutil
import signal
import subprocess
import threading
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

from .spec import FORMAT, UNITS, write_json

__all__ = ["SceneResult", "YadeNotFoundError", "find_yade", "launch_command", "clean_environment", "run_scenes",
           "scene_key", "write_results", "read_results", "SCRIPT", "SCENE_CACHE"]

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
    """Incremental reader of a progress file: start indices in order and result records by index."""

    def __init__(self, path: Path):
        self.path, self.offset, self.tail = path, 0, b""
        self.started, self.results = [], {}

    def update(self) -> bool:
        """Read what was appended since the last call; True if any complete line was new."""
        try:
            with open(self.path, "rb") as f:
                f.seek(self.offset)
                chunk = f.read()
        except FileNotFoundError:
            return False
        if not chunk:
            return False
        self.offset += len(chunk)
        lines = (self.tail + chunk).split(b"\n")
        self.tail = lines.pop()  # a torn last line waits for its end
        for line in lines:
            try:
                rec = json.loads(line)
            except json.JSONDecodeError:
                continue
            if rec.get("event") == "start":
                self.started.append(rec["index"])
            elif rec.get("event") == "result":
                self.results[rec["index"]] = rec
        return bool(lines)


@functools.lru_cache(maxsize=None)
def _code_digest(script) -> str:
    """Digest of the code a scene's result depends on: yade_scenes' modules and the scene script."""
    h = hashlib.sha256()
    for path in sorted(Path(__file__).parent.glob("*.py")) + [Path(script)]:
        h.update(path.name.encode())
        h.update(path.read_bytes())
    return h.hexdigest()


def scene_key(spec, yade: str, script=SCRIPT, legacy: bool = False) -> str:
    """The cache key of ``spec``'s result: a digest of the spec (every field, its name too), the code, the scene
    script, the launch and the YADE executable (its path, size and modification time)."""
    st = os.stat(yade)
    doc = {"format": SCENE_CACHE_FORMAT, "spec": spec.to_json(), "code": _code_digest(str(script)),
           "legacy": bool(legacy), "yade": [os.path.realpath(yade), st.st_size, st.st_mtime_ns]}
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


def _run_chunk(yade, batch_path: Path, n: int, workdir: Path, tag: str, timeout: float, poll: float = 0.05,
               script=SCRIPT, legacy: bool = False, finished=None):
    """Run all ``n`` scenes of one batch file, re-launching after crashes and time-outs; {index: record}.
    ``finished(index, record)`` is called once for every scene the script reports, as soon as it is read."""
    progress_path = workdir / f"progress-{tag}.jsonl"
    progress_path.unlink(missing_ok=True)
    progress = _Progress(progress_path)
    reported = set()

    def report():
        for i in [i for i in progress.results if i not in reported]:
            reported.add(i)
            if finished is not None:
                finished(i, progress.results[i])

    done = {}
    first = 0
    launch = 0
    while first < n:
        err_path = workdir / f"stderr-{tag}-{launch}.txt"
        launch += 1
        n_started = len(progress.started)
        with open(err_path, "wb") as err:
            args = (batch_path, progress_path, first)
            command = ([yade, "-n", "-x", str(script), *map(str, args)] if legacy
                       else launch_command(yade, script, *args))
            proc = subprocess.Popen(command,
                                    stdout=subprocess.DEVNULL, stderr=err, stdin=subprocess.DEVNULL,
                                    env=clean_environment(), cwd=str(workdir), start_new_session=True,
                                    preexec_fn=_die_with_parent)
            last_change, limit = time.monotonic(), timeout + STARTUP_ALLOWANCE
            timed_out = False
            while proc.poll() is None:
                time.sleep(poll)
                if progress.update():
                    last_change, limit = time.monotonic(), timeout
                    report()
                if time.monotonic() - last_change > limit:
                    timed_out = True
                    _kill(proc)
                    break
            code = proc.returncode
        progress.update()
        report()
        for i, rec in progress.results.items():
            if i >= first:
                done[i] = rec
        stderr = err_path.read_text(errors="replace")[-STDERR_TAIL:]
        pending = [i for i in progress.started if i >= first and i not in progress.results]
        missing = [i for i in range(first, n) if i not in done]
        if not missing:
            break
        if len(progress.started) == n_started:
            # the process never started a scene: YADE itself is broken here, re-launching will not help
            why = (f"timed out after {timeout + STARTUP_ALLOWANCE:g} s before the first scene started" if timed_out
                   else f"YADE process ended (exit code {code}) before the scene started")
            for i in missing:
                done[i] = {"status": "failed", "message": why, "stderr": stderr, "index": i}
            break
        # the scene that was running when the process died or was killed
        bad = pending[-1] if pending else missing[0]
        if timed_out:
            why = f"timed out after {timeout:g} s wall time"
        else:
            why = f"YADE process died (exit code {code}) during this scene"
        done[bad] = {"status": "failed", "message": why, "stderr": stderr, "index": bad}
        first = bad + 1
        while first < n and first in done:
            first += 1
    return done


def run_scenes(specs, workdir, *, processes: int = 2, timeout: float = 120.0, yade: str | None = None,
               script=SCRIPT, legacy_launch: bool = False, reuse: bool = True):
    """Run ``specs`` (SceneSpec) in up to ``processes`` YADE processes; returns a SceneResult per spec, in order.

    ``timeout`` is the wall-time limit of one scene [s]. ``workdir`` receives the batch files, progress logs and
    stderr of every process, and ``scenes/<key>.json`` for every scene that ended (module docstring): with
    ``reuse`` (the default) a scene found there is read, not run. ``reuse=False`` runs every scene (timings).
    Raises YadeNotFoundError when YADE is missing; a scene that fails does not raise.
    ``script`` and ``legacy_launch`` (``yade -n -x script``, with YADE's servers) are for benchmarks of other
    scene scripts.
    """
    specs = list(specs)
    names = [s.name for s in specs]
    if len(set(names)) != len(names):
        raise ValueError("scene names in a batch must be unique")
    if processes < 1:
        raise ValueError(f"`processes` must be >= 1 (got {processes})")
    exe = find_yade(yade)
    # absolute: YADE runs with the work directory as its cwd, where a relative path would point elsewhere
    workdir = Path(workdir).resolve()
    cache = workdir / SCENE_CACHE
    cache.mkdir(parents=True, exist_ok=True)
    keys = [scene_key(spec, exe, script, legacy_launch) for spec in specs]
    records = {}
    if reuse:
        for i, key in enumerate(keys):
            rec = _cached(cache / f"{key}.json", key)
            if rec is not None:
                records[i] = rec
    todo = [i for i in range(len(specs)) if i not in records]
    k = min(processes, len(todo))
    bounds = [round(c * len(todo) / k) for c in range(k + 1)] if k else [0]
    errors = []

    def work(c):
        chunk = todo[bounds[c]:bounds[c + 1]]
        batch = workdir / f"batch-{c}.json"
        batch.write_text(json.dumps({"format": FORMAT, "units": UNITS, "repo_root": str(REPO_ROOT),
                                     "scenes": [specs[i].to_json() for i in chunk]}))

        def finished(j, rec):
            if rec.get("status") != "failed":
                _store(cache / f"{keys[chunk[j]]}.json", keys[chunk[j]], rec)

        try:
            for j, rec in _run_chunk(exe, batch, len(chunk), workdir, str(c), timeout, script=script,
                                     legacy=legacy_launch, finished=finished).items():
                records[chunk[j]] = rec
        except BaseException as exc:  # pragma: no cover - reported below
            errors.append(exc)

    threads = [threading.Thread(target=work, args=(c,)) for c in range(k)]
    for th in threads:
        th.start()
    for th in threads:
        th.join()
    if errors:
        raise errors[0]
    out = []
    for i, spec in enumerate(specs):
        rec = dict(records.get(i, {"status": "failed", "message": "no result recorded"}))
        rec.update(name=spec.name, index=i)
        out.append(SceneResult.from_record(rec))
    return out


def write_results(results, path) -> None:
    """Write SceneResults to ``path`` as JSON (atomically)."""
    doc = {"format": "saltation-yade-results/1", "units": UNITS, "scenes": [asdict(r) for r in results]}
    write_json(path, doc, indent=1)


def read_results(path):
    """SceneResults from a file written by :func:`write_results`."""
    doc = json.loads(Path(path).read_text())
    return [SceneResult.from_record(r) for r in doc["scenes"]]

