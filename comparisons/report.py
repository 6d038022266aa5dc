"""The validation report: run the parts one by one and write DIR/index.html.

Each part (``comparisons.<name>`` with ``KEY``, ``TITLE`` and ``run(preset, workdir) -> Section``) runs in turn. A
part that cannot be imported or raises becomes a failed section that shows the tail of its traceback; the other parts
are unaffected. Every finished section is written at once to DIR/sections/<key>.json with its figures as
DIR/sections/<key>-figure-<n>.png, and DIR/index.html (plus the machine-readable DIR/report.json) is rewritten after
every part, so the report stays openable and complete up to the last finished part after a crash or Ctrl-C.

Layout of DIR::

    index.html            the self-contained report (see comparisons.html)
    report.json           environment, preset and the state, checks and wall time of every part
    sections/<key>.json   one finished section (figures replaced by the names of their PNG files)
    sections/<key>-figure-<n>.png
    work/<key>/           the part's working directory (YADE batches, logs)
"""

from __future__ import annotations

import datetime
import importlib
import importlib.metadata
import json
import numbers
import os
import platform
import re
import subprocess
import sys
import time
import traceback
from dataclasses import asdict, dataclass, field
from pathlib import Path
from types import ModuleType

from salt_core.io import write_atomically

from .sections import PRESET_NAMES, Check, Figure, Preset, Section, Table, checks_text

__all__ = ["PARTS", "PartResult", "ReportResult", "write_report", "collect_environment", "yade_version",
           "git_commit", "section_to_dict", "section_from_dict", "register",
           "report_command"]

PARTS = ("rebound", "sequences", "sticking", "speed", "literature", "beds", "paper", "turbulence")
TRACEBACK_LINES = 40        # lines of a failed part's traceback kept in the report (its tail)
SUBPROCESS_TIMEOUT = 60.0   # wall seconds allowed to `yade --version` and git
PACKAGE_ROOT = Path(__file__).resolve().parent.parent

#: state of a part -> what it means; "pending" parts have not run (yet, or ever after an interruption)
STATES = {
    "pending": "not run",
    "passed": "ran, every check passed",
    "failed": "ran, some check failed",
    "undecided": "ran, no check failed, but some sample was too small to decide a check",
    "error": "could not be imported, raised, or returned something that is not a Section",
    "interrupted": "was running when the report was interrupted",
}


@dataclass
class PartResult:
    """One part of the report: ``state`` (a key of :data:`STATES`), its Section once run, the wall time [s]."""
    key: str
    title: str
    state: str = "pending"
    section: Section | None = None
    wall_time: float | None = None
    executor: str = ""          # where its tasks ran (salt_core ensembles and YADE scenes)

    @property
    def checks(self) -> list:
        return list(self.section.checks) if self.section is not None else []

    @property
    def n_checks(self) -> int:
        return len(self.checks)

    @property
    def n_passed(self) -> int:
        return sum(c.passed is True for c in self.checks)

    @property
    def n_undecided(self) -> int:
        return sum(c.passed is None for c in self.checks)


#: the states of a part that ran to its end (kept by --resume, read by `saltation compare`)
FINISHED_STATES = ("passed", "failed", "undecided")


def part_state(section: Section) -> str:
    """"passed", "failed" or "undecided" of a section that ran to its end."""
    return "passed" if section.passed else "failed" if section.failed else "undecided"


@dataclass
class ReportResult:
    """What :func:`write_report` wrote: ``index`` is DIR/index.html; ``passed`` is True when every part ran and every
    check passed; ``environment`` is an ordered label -> text table (versions, machine, preset, date, wall time)."""
    out: Path
    preset: Preset
    parts: list
    environment: dict = field(default_factory=dict)
    wall_time: float = 0.0      # [s] of the whole report so far
    complete: bool = False      # False while the parts are still running (or after an interruption)

    @property
    def index(self) -> Path:
        return self.out / "index.html"

    @property
    def n_checks(self) -> int:
        return sum(p.n_checks for p in self.parts)

    @property
    def n_passed(self) -> int:
        return sum(p.n_passed for p in self.parts)

    @property
    def n_undecided(self) -> int:
        return sum(p.n_undecided for p in self.parts)

    @property
    def failed_parts(self) -> list:
        """Parts that did not deliver a section: raised, could not be imported, or were interrupted."""
        return [p for p in self.parts if p.state in ("error", "interrupted")]

    @property
    def passed(self) -> bool:
        return self.complete and all(p.state == "passed" for p in self.parts)


# -- environment --------------------------------------------------------------------------------------------------

def _distribution_version(name: str) -> str:
    try:
        return importlib.metadata.version(name)
    except importlib.metadata.PackageNotFoundError:
        return "not installed"


def _run_quietly(cmd, **kw):
    return subprocess.run(cmd, capture_output=True, text=True, stdin=subprocess.DEVNULL,
                          timeout=SUBPROCESS_TIMEOUT, **kw)


def yade_version(executable: str | None = None) -> str:
    """The YADE version from ``yade --version`` run in YADE's clean environment, e.g. ``"2023.02a (/usr/bin/yade)"``.

    ``executable`` is a name on PATH or a path (default ``yade``). Returns ``"not installed"`` when it is missing and
    ``"unknown (...)"`` with the reason when it does not answer; never raises.
    """
    from yade_scenes.runner import YadeNotFoundError, clean_environment, find_yade
    try:
        exe = find_yade(executable)
    except YadeNotFoundError:
        return "not installed"
    try:
        proc = _run_quietly([exe, "--version"], env=clean_environment())
    except (OSError, subprocess.TimeoutExpired) as exc:
        return f"unknown ({exe} --version failed: {exc})"
    match = re.search(r"Yade version:\s*(\S+)", proc.stdout + proc.stderr, re.I)
    if proc.returncode != 0 or match is None:
        last = (proc.stderr.strip().splitlines() or proc.stdout.strip().splitlines() or [""])[-1]
        return f"unknown ({exe} --version exited with code {proc.returncode}: {last})"
    return f"{match.group(1)} ({exe})"


def git_commit(root: Path = PACKAGE_ROOT) -> str:
    """The commit of the git checkout holding this package (``+ uncommitted changes`` when the tracked files differ),
    or ``"not a git checkout"``; never raises. Read-only: ``--no-optional-locks`` keeps git from touching the index."""
    git = ["git", "--no-optional-locks", "-C", str(root)]
    try:
        head = _run_quietly([*git, "rev-parse", "--verify", "HEAD"])
        # the package's own files must be tracked there, not merely lie below some other repository
        tracked = _run_quietly([*git, "ls-files", "--", "comparisons/sections.py"])
        if head.returncode != 0 or not tracked.stdout.strip():
            return "not a git checkout"
        dirty = _run_quietly([*git, "status", "--porcelain", "--untracked-files=no"])
    except (OSError, subprocess.TimeoutExpired):
        return "unknown (git did not run)"
    sha = head.stdout.strip()
    return f"{sha} + uncommitted changes" if dirty.stdout.strip() else sha


def _cpu_model() -> str:
    try:
        with open("/proc/cpuinfo", encoding="utf-8", errors="replace") as f:
            for line in f:
                if line.lower().startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown model"


def collect_environment(preset: Preset, yade: str | None = None) -> dict:
    """Label -> text: package and library versions, YADE, Python, machine, date, preset and git commit."""
    env = {"saltation": _distribution_version("saltation"), "git commit": git_commit()}
    for lib in ("numpy", "scipy", "numba", "matplotlib"):
        env[lib] = _distribution_version(lib)
    env["YADE"] = yade_version(yade)
    env["python"] = f"{platform.python_version()} ({platform.python_implementation()}, {sys.executable})"
    env["platform"] = platform.platform()
    env["CPU"] = f"{os.cpu_count()} logical CPUs, {_cpu_model()}"
    env["date"] = datetime.datetime.now().astimezone().isoformat(timespec="seconds")
    env["preset"] = preset.name
    env["seed"] = str(preset.seed)
    env["processes"] = str(preset.processes)
    if preset.config is not None:
        env["config"] = json.dumps(preset.config.to_json(), sort_keys=True)
    return env


# -- files --------------------------------------------------------------------------------------------------------

def _jsonable(value):
    """json.dumps ``default``: numpy scalars and arrays, paths; anything else as its text."""
    if isinstance(value, bool):
        return value
    if isinstance(value, numbers.Integral):
        return int(value)
    if isinstance(value, numbers.Real):
        return float(value)
    if hasattr(value, "tolist"):
        return value.tolist()
    return str(value)


def section_to_dict(section: Section, figure_files=()) -> dict:
    """A Section as JSON-ready data; each figure's PNG is replaced by its file name from ``figure_files``."""
    figures = [{"title": f.title, "caption": f.caption, "file": name}
               for f, name in zip(section.figures, figure_files)]
    return {"key": section.key, "title": section.title, "passed": section.passed, "error": section.error,
            "summary": section.summary, "figures": figures, "tables": [asdict(t) for t in section.tables],
            "checks": [asdict(c) for c in section.checks], "parameters": dict(section.parameters),
            "seeds": dict(section.seeds), "timings": dict(section.timings)}


def _write_section(sections_dir: Path, part: PartResult) -> None:
    for stale in sections_dir.glob(f"{part.key}-figure-*.png"):
        stale.unlink()
    names = []
    for n, fig in enumerate(part.section.figures, start=1):
        name = f"{part.key}-figure-{n}.png"
        write_atomically(sections_dir / name, fig.png)
        names.append(name)
    data = section_to_dict(part.section, names)
    data.update(state=part.state, wall_time=part.wall_time, executor=part.executor)
    write_atomically(sections_dir / f"{part.key}.json", json.dumps(data, indent=1, default=_jsonable))


def _write_index(result: ReportResult) -> None:
    from .html import render
    write_atomically(result.index, render(result))
    summary = {"environment": result.environment, "complete": result.complete, "passed": result.passed,
               "wall_time": result.wall_time, "n_checks": result.n_checks, "n_passed": result.n_passed,
               "n_undecided": result.n_undecided,
               "parts": [{"key": p.key, "title": p.title, "state": p.state, "wall_time": p.wall_time,
                          "n_checks": p.n_checks, "n_passed": p.n_passed, "n_undecided": p.n_undecided,
                          "executor": p.executor,
                          "error": p.section.error if p.section is not None else ""} for p in result.parts]}
    write_atomically(result.out / "report.json", json.dumps(summary, indent=1, default=_jsonable))


# -- running the parts --------------------------------------------------------------------------------------------

def _provisional_key(part) -> str:
    """The key of a part before it is imported: its module's KEY (or its PART's), else the last component of its
    name."""
    if isinstance(part, ModuleType):
        if getattr(part, "PART", None) is not None:
            return str(part.PART.KEY)
        return str(getattr(part, "KEY", part.__name__.rsplit(".", 1)[-1]))
    if isinstance(part, str) and part:
        return part.rsplit(".", 1)[-1]
    raise TypeError(f"each of `parts` must be a module or a module name (got {part!r})")


def _import_part(part) -> ModuleType:
    """A part's module: ``part`` itself, ``comparisons.<part>`` for a bare name, or the dotted name as given."""
    if isinstance(part, ModuleType):
        return part
    return importlib.import_module(part if "." in part else f"{__package__}.{part}")


def _validate(section, module_name: str) -> None:
    """Raise TypeError when a part's result could not be written; the message says what is wrong."""
    if not isinstance(section, Section):
        raise TypeError(f"{module_name}.run() returned {type(section).__name__}, not a comparisons.sections.Section")
    for name, items, cls in (("checks", section.checks, Check), ("figures", section.figures, Figure),
                             ("tables", section.tables, Table)):
        for k, item in enumerate(items):
            if not isinstance(item, cls):
                raise TypeError(f"{module_name}: section.{name}[{k}] is a {type(item).__name__}, not a {cls.__name__}")
    for k, fig in enumerate(section.figures):
        if not isinstance(fig.png, (bytes, bytearray)):
            raise TypeError(f"{module_name}: section.figures[{k}].png is a {type(fig.png).__name__}, not PNG bytes "
                            f"(use comparisons.sections.figure_png)")


def _traceback_tail() -> str:
    lines = traceback.format_exc().rstrip("\n").splitlines()
    if len(lines) > TRACEBACK_LINES:
        lines = [f"... ({len(lines) - TRACEBACK_LINES} lines of traceback left out)"] + lines[-TRACEBACK_LINES:]
    return "\n".join(lines)


def _run_part(part, entry, preset: Preset, workdir: Path, executor=None, finished=None) -> None:
    """Import and run one part, filling ``part`` (state, section, wall time); errors become an error section.
    A module with ``PART`` (a :class:`comparisons.protocol.Part`) runs through :func:`comparisons.protocol.run_part`
    on ``executor`` with the Sections of its NEEDS (and of its USES that ran) from ``finished`` (key ->
    PartResult); a module with ``run`` is called as ``run(preset, workdir)``, or ``run(preset, workdir, uses)``
    when it declares ``USES`` (the parts it reads when they ran before it in this report: key -> Section)."""
    t0 = time.perf_counter()
    try:
        module = _import_part(entry)
        protocol_part = getattr(module, "PART", None)
        owner = protocol_part if protocol_part is not None else module
        part.key, part.title = str(owner.KEY), str(owner.TITLE)
        part_dir = workdir / part.key
        part_dir.mkdir(parents=True, exist_ok=True)
        if protocol_part is not None:
            from .protocol import run_part
            needs = {**_used(protocol_part, finished or {}), **_needed(protocol_part, finished or {})}
            section = run_part(protocol_part, preset, part_dir, executor, needs)
        elif getattr(module, "USES", ()):
            section = module.run(preset, part_dir, _used(module, finished or {}))
        else:
            section = module.run(preset, part_dir)
        _validate(section, module.__name__)
    except KeyboardInterrupt:
        part.state, part.wall_time = "interrupted", time.perf_counter() - t0
        part.section = Section(part.key, part.title, error="interrupted (KeyboardInterrupt) while running")
        raise
    except (Exception, SystemExit):   # a part calling sys.exit() must not end the report either
        part.state = "error"
        part.section = Section(part.key, part.title, error=_traceback_tail())
    else:
        part.section = section
        part.state = part_state(section)
    part.wall_time = time.perf_counter() - t0


def _used(owner, finished: dict) -> dict:
    """key -> Section of each part in ``owner.USES`` (parts it reads when this report ran them before it, and does
    without otherwise) that ran to its end in this report."""
    return {key: finished[key].section for key in getattr(owner, "USES", ())
            if key in finished and finished[key].state in FINISHED_STATES}


def _needed(protocol_part, finished: dict) -> dict:
    """key -> Section of each part ``protocol_part`` NEEDS; ValueError naming one that did not run to its end."""
    needs = {}
    for key in protocol_part.NEEDS:
        done = finished.get(key)
        if done is None or done.state not in FINISHED_STATES:
            state = "was not run before it" if done is None else f"ended {done.state}"
            raise ValueError(f"part {protocol_part.KEY!r} needs part {key!r}, which {state}; run both "
                             f"(`--parts {key},{protocol_part.KEY}`)")
        needs[key] = done.section
    return needs


def _describe(part: PartResult) -> str:
    """The progress line of a finished part."""
    if part.state == "error":
        return f"FAILED after {part.wall_time:.1f} s: {part.section.error.splitlines()[-1]}"
    text = f"done in {part.wall_time:.1f} s; {checks_text(part.n_passed, part.n_checks, part.n_undecided)}"
    failed = [c.name for c in part.checks if c.passed is False]
    return text + (f"; failed: {', '.join(failed)}" if failed else "")


def section_from_dict(data: dict, sections_dir: Path) -> Section:
    """The Section that :func:`section_to_dict` wrote to ``sections_dir`` (figures read back from their PNGs)."""
    figures = [Figure(f["title"], (sections_dir / f["file"]).read_bytes(), f.get("caption", ""))
               for f in data["figures"]]
    return Section(data["key"], data["title"], summary=data["summary"], figures=figures,
                   tables=[Table(**t) for t in data["tables"]], checks=[Check(**c) for c in data["checks"]],
                   parameters=dict(data["parameters"]), seeds=dict(data["seeds"]), timings=dict(data["timings"]),
                   error=data["error"])


def _finished_part(sections_dir: Path, key: str) -> PartResult | None:
    """The part as an earlier run left it in ``sections_dir`` when it ran to the end (passed or failed), else None."""
    path = sections_dir / f"{key}.json"
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
        if data.get("state") not in FINISHED_STATES:
            return None
        section = section_from_dict(data, sections_dir)
    except (OSError, ValueError, KeyError, TypeError):   # missing, half-written by hand, or a figure is gone
        return None
    return PartResult(key, section.title, state=data["state"], section=section, wall_time=data.get("wall_time"),
                      executor=data.get("executor", ""))


def _check_resumable(out: Path, preset: Preset) -> None:
    """``resume`` continues a report of the same preset and seed only: parts of two would not belong together."""
    try:
        env = json.loads((out / "report.json").read_text(encoding="utf-8"))["environment"]
    except (OSError, ValueError, KeyError, TypeError):
        return
    old = (env.get("preset"), env.get("seed"))
    if old != (preset.name, str(preset.seed)):
        raise ValueError(f"`--resume`: {str(out)!r} holds a report of preset {old[0]!r}, seed {old[1]} (now "
                         f"{preset.name!r}, seed {preset.seed}); resume with those, or choose another `--out`")
    now = json.dumps(preset.config.to_json(), sort_keys=True) if preset.config is not None else None
    if env.get("config") != now:
        raise ValueError(f"`--resume`: {str(out)!r} holds a report of another `--config` (there: "
                         f"{env.get('config') or 'none'}; now: {now or 'none'}); resume with that, or choose another "
                         f"`--out`")


def write_report(preset: Preset, out: Path, parts=PARTS, progress=print, *, resume: bool = False,
                 executor=None) -> ReportResult:
    """Run the report's parts in order and write DIR/index.html, DIR/report.json and DIR/sections/.

    Parameters
    ----------
    preset : Preset
        Sizes, seed and number of YADE processes, handed to every part.
    out : path
        Output directory DIR; created if missing. Files of an earlier report there are overwritten.
    parts : sequence of str or module
        Part modules, or their names (a bare name ``x`` means ``comparisons.x``), run in this order.
    progress : callable of str
        Receives one line when each part starts and when it ends (wall seconds, checks passed, failures).
    resume : bool
        Keep every part an earlier report in ``out`` (same preset and seed) finished, passed or failed; run the
        others (never run, interrupted, or raised). An interrupted part runs again from its start, but the YADE
        scenes it had finished are read back from ``out/work`` (:func:`yade_scenes.runner.run_scenes`).
    executor : comparisons.executors.Executor, optional
        Where the parts' ensembles run (:func:`salt_core.ensemble.use_executor`); None: a local pool of
        ``preset.processes``.

    Returns
    -------
    ReportResult
        With ``complete=True``. A part that raises does not raise here; KeyboardInterrupt does, after index.html
        was rewritten with everything finished before it.
    """
    t_start = time.perf_counter()
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise ValueError(f"`out` must be a directory (got {str(out)!r}, which is a file)")
    entries = list(parts)
    keys = [_provisional_key(p) for p in entries]
    duplicates = sorted({k for k in keys if keys.count(k) > 1})
    if duplicates:
        raise ValueError(f"`parts` must have distinct keys (got {', '.join(map(repr, duplicates))} more than once)")
    sections_dir, workdir = out / "sections", out / "work"
    if resume:
        _check_resumable(out, preset)
    sections_dir.mkdir(parents=True, exist_ok=True)
    workdir.mkdir(parents=True, exist_ok=True)

    result = ReportResult(out=out, preset=preset, parts=[PartResult(k, k) for k in keys],
                          environment=collect_environment(preset))
    if executor is not None:
        result.environment["tasks on"] = executor.name
    progress(f"report: preset {preset.name}, seed {preset.seed}, {preset.processes} processes, {len(keys)} parts; "
             f"YADE {result.environment['YADE']}; writing {result.index}")

    def update():
        result.wall_time = time.perf_counter() - t_start
        result.environment["wall time"] = f"{result.wall_time:.1f} s" + ("" if result.complete else " so far")
        _write_index(result)

    from salt_core.ensemble import use_executor
    where = (executor.name if executor is not None
             else f"this machine ({preset.processes} YADE processes, a pool of {preset.processes} local processes)")
    update()
    for i, (entry, part) in enumerate(zip(entries, result.parts), start=1):
        kept = _finished_part(sections_dir, part.key) if resume else None
        if kept is not None:
            result.parts[i - 1] = kept
            progress(f"[{i}/{len(keys)}] {kept.key}: kept from the earlier run ({_describe(kept)})")
            update()
            continue
        progress(f"[{i}/{len(keys)}] {part.key}: started")
        part.executor = where
        try:
            with use_executor(executor):
                _run_part(part, entry, preset, workdir, executor, {p.key: p for p in result.parts[:i - 1]})
        except KeyboardInterrupt:
            progress(f"[{i}/{len(keys)}] {part.key}: interrupted after {part.wall_time:.1f} s")
            update()
            raise
        _write_section(sections_dir, part)
        progress(f"[{i}/{len(keys)}] {part.key}: {_describe(part)}")
        update()
    result.complete = True
    update()
    return result


# -- the `saltation report` command -------------------------------------------------------------------------------

def register(subparsers) -> None:
    """Add ``report`` to an argparse sub-parser collection (see comparisons.cli)."""
    from salt_core.cli import integer_argument, seed_argument
    default = Preset()
    p = subparsers.add_parser(
        "report", help="run the validation report and write DIR/index.html",
        description="Run every part of the validation report (analytic model against YADE, speed, literature, "
                    "beds) and write a self-contained DIR/index.html. Exits 0 when the report was written, "
                    "whether or not its checks pass.")
    p.add_argument("--preset", choices=PRESET_NAMES, default=default.name,
                   help="size of the runs: tiny (tests), quick (default, about 8 minutes on 2 cores), full")
    p.add_argument("--seed", type=seed_argument, default=default.seed, metavar="S",
                   help=f"root seed of every part's random streams (default {default.seed})")
    p.add_argument("--processes", type=integer_argument("--processes", 1), default=default.processes, metavar="P",
                   help=f"parallel YADE processes (default {default.processes})")
    p.add_argument("--out", default="report", metavar="DIR", help="output directory (default report)")
    p.add_argument("--parts", type=parts_argument, default=None, metavar="LIST",
                   help="comma-separated parts to run, in the report's order (default all: "
                        f"{','.join(map(_provisional_key, PARTS))})")
    p.add_argument("--resume", action="store_true",
                   help="keep the parts an earlier report in DIR finished (same preset and seed); run the others, "
                        "reading back the YADE scenes an interrupted part had finished")
    p.add_argument("--config", default=None, metavar="FILE",
                   help="TOML file setting the DEM parts' sizes and numerics over the preset's ([dem]: n_entries, "
                        "u_star, tc, t_max, reference_tc; [sticking]: runs, yade_entries, yade_u_stars, tc, "
                        "tc_check, t_max) and their case ([particle], [bed], ...: salt_core's parameters, as in a "
                        "`simulate --config` file; see comparisons/config.py)")
    from comparisons.executors import add_executor_arguments
    add_executor_arguments(p, None)
    p.set_defaults(func=report_command)


def parts_argument(text):
    """An argparse type: a comma-separated selection of :data:`PARTS`, returned in the report's order."""
    import argparse

    keys = [_provisional_key(p) for p in PARTS]
    names = [t.strip() for t in text.split(",") if t.strip()]
    if not names or any(n not in keys for n in names):
        raise argparse.ArgumentTypeError(f"`--parts` must be a comma-separated list of {', '.join(keys)} "
                                         f"(got {text!r})")
    return tuple(part for part, key in zip(PARTS, keys) if key in with_needs(names))


def with_needs(names) -> set:
    """``names`` and every part their protocol parts NEED, and what those need (keys of :data:`PARTS`)."""
    chosen, todo = set(), list(names)
    while todo:
        key = todo.pop()
        if key in chosen:
            continue
        chosen.add(key)
        entry = next((p for p in PARTS if _provisional_key(p) == key), None)
        try:
            module = _import_part(entry) if entry is not None else None
        except Exception:   # noqa: BLE001 - a part that cannot be imported fails when it runs, with its traceback
            module = None
        todo += list(getattr(getattr(module, "PART", None), "NEEDS", ()))
    return chosen


def report_command(args) -> int:
    """``saltation report``: write the report, print one final line; 0 once written, 130 on Ctrl-C."""
    from salt_core.cli import UsageError
    out = Path(args.out)
    if out.exists() and not out.is_dir():
        raise UsageError(f"`--out` must be a directory (got {args.out!r}, which is a file)")
    config = None
    if args.config is not None:
        from comparisons.config import load_report_config
        config = load_report_config(args.config)
    preset = Preset(args.preset, seed=args.seed, processes=args.processes, config=config)
    if args.resume:
        _check_resumable(out, preset)
    executor = None
    if args.scheduler is not None or args.dask_workers is not None:
        from comparisons.executors import executor_from_args
        executor = executor_from_args(args)
    try:
        # PARTS read at call time, not bound at import, so that a test can replace the list
        result = write_report(preset, out, parts=args.parts or PARTS, progress=lambda line: print(line, flush=True),
                              resume=args.resume, executor=executor)
    except KeyboardInterrupt:
        print(f"saltation report: interrupted; {out / 'index.html'} holds the parts that finished; `--resume` "
              f"runs the others", file=sys.stderr)
        return 130
    finally:
        if executor is not None:
            executor.close()
    line = f"report: {result.index} — {checks_text(result.n_passed, result.n_checks, result.n_undecided)}"
    if result.failed_parts:
        line += (f"; {len(result.failed_parts)} part(s) did not run to the end: "
                 f"{', '.join(p.key for p in result.failed_parts)}")
    print(line)
    return 0
