"""Parameter sweeps: a grid or a list of parameter points x runs per point, as tasks on any executor, resumable.

The sweep file (TOML; every section but one of ``grid`` and ``points`` is optional)::

    [sweep]
    seed = 1               # root of every run's random stream
    runs = 40              # trajectories per point
    runs_per_task = 10     # trajectories in one task (the unit that is written, resumed or fails)
    confidence = 0.95      # of every interval
    discard = 5            # start-transient jumps left out of each run's means

    [base]                 # parameters of every point, as in a --config file
    config = "base.toml"   # optional: read first (a path relative to the sweep file)
    [base.numerics]
    max_jumps = 200

    [grid]                 # every combination of these values, the last name varying fastest
    "flow.u_star" = [0.08, 0.1, 0.12]
    "contact.restitution" = [0.6, 0.8]

    # or, instead of [grid], the points one by one:
    # [[points]]
    # "flow.u_star" = 0.08

    [dem]                  # optional: a DEM cross-check of every point (YADE on the workers)
    entries = 20           # bed entries per point, each run in salt_core and in YADE on one exported bed
    entries_per_task = 5   # entries in one DEM task
    tc = 3e-5              # ViscElMat contact time [s]
    t_max = 0.5            # simulated time limit of a scene [s]

Run ``k`` of every point uses the random stream ``SeedSequence(seed, spawn_key=(k,))`` (``SeedSequence(seed)
.spawn(runs)[k]``), as :func:`salt_core.ensemble.run_ensembles` does: a point's numbers depend only on its
parameters and the seed, never on the executor, the workers, the chunking or the order tasks finish in.

DEM entry ``k`` of a point is the ``discard + 1``-th bed entry with a collision of the stream of run ``k`` (the
trajectory of run ``k``, continued by new trajectories of that stream when it ends first), exported with the margin
seed ``SeedSequence(seed, spawn_key=(k, DEM_MARGIN_KEY))``: again independent of executor and chunking. A DEM task
on a worker where YADE is missing fails with a reason naming the worker; the other tasks finish.

Statistics stream: a task returns one :class:`salt_core.ensemble.RunSummary` per run (a few numbers), never the
jumps, so the memory of a sweep is that of one trajectory per worker whatever the number of runs per point.

Layout of the output directory (docs/sweeps.md describes every column)::

    sweep.json                  the configuration as run, its digest, the code's digest, the task list
    tasks/<task>.json           one finished task, written atomically when it finishes (its runs, or its failure)
    points.csv, points.parquet  one row per point: its parameters and statistics with intervals
    runs.csv, runs.parquet      one row per run: its seed and summary
    failures.csv                the failed tasks with their reasons (header only when none failed)
    dem.csv, dem.parquet        with [dem]: one row per DEM entry (first spheres, Δ rebound angle, why not compared)
    figure.png                  the main statistics against the first swept parameter
    log.txt                     executor and wall time of each session: the one file that differs between runs
"""

from __future__ import annotations

import dataclasses
import datetime
import difflib
import hashlib
import itertools
import json
import math
import sys
import time
import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from comparisons.stats import mean_interval, median_interval, wilson_interval
from salt_core.ensemble import DISCARD_JUMPS

__all__ = ["SweepConfig", "SweepResult", "load_sweep", "run_sweep", "run_task", "register", "sweep_command",
           "MANIFEST", "FORMAT"]

FORMAT = "saltation-sweep/1"
MANIFEST = "sweep.json"
TASKS_DIR = "tasks"
LOG = "log.txt"
#: [sweep] keys -> (default, what is allowed)
SWEEP_KEYS = {"seed": (0, "an integer in [0, 2^63)"), "runs": (20, "an integer in [1, 1e7]"),
              "runs_per_task": (10, "an integer in [1, 1e7]"), "confidence": (0.95, "a number in (0, 1)"),
              "discard": (DISCARD_JUMPS, "an integer in [0, 1e6]")}
TOP_KEYS = ("sweep", "base", "grid", "points", "dem")
#: [dem] keys -> (default, low, high, integer or not, unit); numbers must be in (low, high], integers in [low, high]
DEM_KEYS = {"entries": (None, 1, 10 ** 6, True, ""), "entries_per_task": (10, 1, 10 ** 6, True, ""),
            "tc": (3e-5, 0.0, 1e-2, False, "s"), "t_max": (0.5, 0.0, 100.0, False, "s")}
#: spawn-key tag of the margin seeds of the DEM entries (run k's margin: SeedSequence(seed, spawn_key=(k, tag)))
DEM_MARGIN_KEY = 0x44454D
#: statistics of a point: column stem -> (RunSummary attribute, what)
QUANTITIES = {"length_over_d_s": "length", "height_over_d_s": "height", "velocity_over_u_star": "velocity"}


class SweepError(ValueError):
    """A bad sweep file or output directory: one line naming the key, the value and what is allowed."""


# -- the configuration ------------------------------------------------------------------------------------------

@dataclass(frozen=True)
class Task:
    """Runs (``kind`` "runs") or DEM entries (``kind`` "dem") ``first`` .. ``stop - 1`` of point ``point``."""
    point: int
    first: int
    stop: int
    kind: str = "runs"

    @property
    def id(self) -> str:
        return f"p{self.point:05d}-{'r' if self.kind == 'runs' else 'd'}{self.first:07d}"


@dataclass(frozen=True)
class SweepConfig:
    """A sweep as run: ``base`` is the full parameter dict of every point before its ``names`` get its ``values``."""
    seed: int
    runs: int
    runs_per_task: int
    confidence: float
    discard: int
    base: dict
    names: tuple
    values: tuple          # one tuple per point, aligned with ``names``
    dem: dict | None = None   # the [dem] settings (every key of DEM_KEYS), None without a DEM cross-check

    @property
    def n_points(self) -> int:
        return len(self.values)

    def point_dict(self, i: int) -> dict:
        """The nested parameter dict of point ``i``."""
        data = json.loads(json.dumps(self.base))
        for name, value in zip(self.names, self.values[i]):
            section, key = name.split(".", 1)
            data.setdefault(section, {})[key] = value
        return data

    def params(self, i: int):
        from salt_core.params import params_from_dict
        return params_from_dict(self.point_dict(i))

    def tasks(self) -> list:
        """The DEM tasks (first: they are the long ones), then the run tasks."""
        dem = []
        if self.dem is not None:
            n, per = self.dem["entries"], self.dem["entries_per_task"]
            dem = [Task(i, a, min(a + per, n), "dem") for i in range(self.n_points) for a in range(0, n, per)]
        return dem + [Task(i, a, min(a + self.runs_per_task, self.runs))
                      for i in range(self.n_points) for a in range(0, self.runs, self.runs_per_task)]

    def to_dict(self) -> dict:
        out = {"seed": self.seed, "runs": self.runs, "runs_per_task": self.runs_per_task,
               "confidence": self.confidence, "discard": self.discard, "base": self.base,
               "names": list(self.names), "values": [list(v) for v in self.values]}
        if self.dem is not None:
            out["dem"] = dict(self.dem)
        return out

    @property
    def digest(self) -> str:
        return hashlib.sha256(json.dumps(self.to_dict(), sort_keys=True).encode()).hexdigest()[:16]


def _unknown(key, valid, where) -> str:
    close = difflib.get_close_matches(key, list(valid), n=1)
    hint = f"; did you mean {close[0]!r}?" if close else f"; valid: {', '.join(valid)}"
    return f"unknown key {key!r} in {where}{hint}"


def _flat_names(table: dict, where: str) -> dict:
    """{"section.key": value} from a table written with quoted (``"flow.u_star"``) or bare dotted keys."""
    flat = {}
    for key, value in table.items():
        if isinstance(value, dict):
            for sub, v in value.items():
                if isinstance(v, dict):
                    raise SweepError(f"{where}: `{key}.{sub}` must be a parameter value, not a table")
                flat[f"{key}.{sub}"] = v
        elif "." in key:
            flat[key] = value
        else:
            raise SweepError(f"{where}: `{key}` must name a parameter as section.key (e.g. flow.u_star)")
    return flat


def _sweep_number(name, value):
    default, allowed = SWEEP_KEYS[name]
    if name == "confidence":
        ok = (isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)
              and 0.0 < value < 1.0)
        value = float(value) if ok else value
    else:
        top = {"seed": 2 ** 63 - 1, "discard": 10 ** 6}.get(name, 10 ** 7)
        low = 0 if name in ("seed", "discard") else 1
        ok = isinstance(value, int) and not isinstance(value, bool) and low <= value <= top
    if not ok:
        raise SweepError(f"[sweep] `{name}` must be {allowed} (got {value!r})")
    return value


def _dem_settings(table, where) -> dict:
    """The [dem] table checked, with the defaults filled in."""
    for key in table:
        if key not in DEM_KEYS:
            raise SweepError(f"{where}: {_unknown(key, DEM_KEYS, '[dem]')}")
    if "entries" not in table:
        raise SweepError(f"{where}: [dem] must set `entries` (bed entries per point followed in YADE), e.g. "
                         f"entries = 20")
    out = {}
    for key, (default, low, high, integer, unit) in DEM_KEYS.items():
        value = table.get(key, default)
        if integer:
            ok = isinstance(value, int) and not isinstance(value, bool) and low <= value <= high
            allowed = f"an integer in [{low}, {high:g}]"
        else:
            ok = (isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)
                  and low < value <= high)
            value = float(value) if ok else value
            allowed = f"a number in ({low:g}, {high:g}] {unit}"
        if not ok:
            raise SweepError(f"{where}: [dem] `{key}` must be {allowed} (got {value!r}{' ' + unit if unit else ''})")
        out[key] = value
    return out


def _check_dem_point(params) -> None:
    """The exported scenes reproduce neither the wet restitution nor the Basset force: refuse them up front."""
    for section, key in (("contact", "wet"), ("forces", "basset")):
        if getattr(getattr(params, section), key):
            raise ValueError(f"[dem] needs `{section}.{key}` = false (got true): the DEM scene cannot reproduce it; "
                             f"set it to false or leave out [dem]")


def load_sweep(path) -> SweepConfig:
    """Read and check a sweep file (module docstring); every point's parameters are built, so a bad value anywhere
    is reported before anything runs."""
    from salt_core.params import _read_toml, load_toml
    path = Path(path)
    where = f"sweep file {str(path)!r}"
    try:
        doc = _read_toml(path)
    except ValueError as exc:
        raise SweepError(str(exc).replace("config file", "sweep file", 1)) from None
    for key in doc:
        if key not in TOP_KEYS:
            raise SweepError(f"{where}: {_unknown(key, TOP_KEYS, 'the sweep file')}")
    for key in TOP_KEYS:
        if key in doc and not isinstance(doc[key], (list if key == "points" else dict)):
            kind = "an array of tables [[points]]" if key == "points" else f"a table [{key}]"
            raise SweepError(f"{where}: `{key}` must be {kind} (got {doc[key]!r})")
    settings = dict(doc.get("sweep", {}))
    for key in settings:
        if key not in SWEEP_KEYS:
            raise SweepError(f"{where}: {_unknown(key, SWEEP_KEYS, '[sweep]')}")
    numbers = {name: _sweep_number(name, settings.get(name, default)) for name, (default, _) in SWEEP_KEYS.items()}

    base_table = dict(doc.get("base", {}))
    config = base_table.pop("config", None)
    if config is not None and not isinstance(config, str):
        raise SweepError(f"{where}: [base] `config` must be the path of a parameter file (got {config!r})")
    config_path = None if config is None else (path.parent / config)
    try:
        base = load_toml(config_path, base_table).to_dict()
    except (ValueError, TypeError) as exc:
        raise SweepError(f"{where}, [base]: {exc}") from None

    if ("grid" in doc) == ("points" in doc):
        raise SweepError(f"{where}: give the points as exactly one of [grid] (every combination) and [[points]] "
                         f"(one by one); it has {'both' if 'grid' in doc else 'neither'}")
    if "grid" in doc:
        grid = _flat_names(doc["grid"], f"{where}, [grid]")
        if not grid:
            raise SweepError(f"{where}: [grid] must name at least one parameter, e.g. \"flow.u_star\" = [0.05, 0.1]")
        for name, values in grid.items():
            if not isinstance(values, list) or not values:
                raise SweepError(f"{where}, [grid]: `{name}` must be a non-empty array of values (got {values!r})")
        names = tuple(grid)
        values = tuple(itertools.product(*grid.values()))
    else:
        points = [_flat_names(p, f"{where}, [[points]] {i}") if isinstance(p, dict) else p
                  for i, p in enumerate(doc["points"])]
        if not points or not all(isinstance(p, dict) for p in points):
            raise SweepError(f"{where}: `points` must be a non-empty array of tables [[points]]")
        names = tuple(dict.fromkeys(n for p in points for n in p))
        missing = [(i, n) for i, p in enumerate(points) for n in names if n not in p]
        if missing:
            i, n = missing[0]
            raise SweepError(f"{where}: [[points]] {i} has no `{n}`; every point must set the same parameters "
                             f"(set it to the base value there)")
        values = tuple(tuple(p[n] for n in names) for p in points)

    dem = _dem_settings(doc["dem"], where) if "dem" in doc else None
    cfg = SweepConfig(base=base, names=names, values=values, dem=dem, **numbers)
    for i in range(cfg.n_points):
        try:
            p = cfg.params(i)
            if dem is not None:
                _check_dem_point(p)
        except (ValueError, TypeError) as exc:
            raise SweepError(f"{where}, point {i} ({_describe_point(cfg, i)}): {exc}") from None
        # the values as the parameters hold them (floats as floats), so the tables have one type a column
        typed = tuple(getattr(getattr(p, n.split(".", 1)[0]), n.split(".", 1)[1]) for n in names)
        cfg = dataclasses.replace(cfg, values=cfg.values[:i] + (typed,) + cfg.values[i + 1:])
    return cfg


def parameter_unit(name: str) -> str:
    """The unit of a parameter ``section.key`` ("" when dimensionless)."""
    from salt_core.params import SECTIONS
    section, key = name.split(".", 1)
    unit = next(f.metadata["unit"] for f in dataclasses.fields(SECTIONS[section]) if f.name == key)
    return "" if unit in ("", "1") else unit


def _describe_point(cfg, i) -> str:
    return ", ".join(f"{n} = {v!r}" for n, v in zip(cfg.names, cfg.values[i])) or "the base parameters"


# -- one task ------------------------------------------------------------------------------------------------------

def run_task(payload: dict) -> list:
    """The :class:`salt_core.ensemble.RunSummary` of runs ``first`` .. ``stop - 1`` of one point, as dicts; for a
    payload of ``kind`` "dem", :func:`run_dem_task`.

    ``payload``: ``params`` (nested dict), ``seed``, ``first``, ``stop``, ``discard``. Runs on a worker: the
    physics warnings were shown once when the sweep file was read.
    """
    from salt_core.ensemble import summarize_run
    from salt_core.params import PhysicsWarning, params_from_dict
    if payload.get("kind") == "dem":
        return run_dem_task(payload)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", PhysicsWarning)
        params = params_from_dict(payload["params"])
        return [dataclasses.asdict(summarize_run(params, np.random.SeedSequence(payload["seed"], spawn_key=(k,)),
                                                 payload["discard"]))
                for k in range(payload["first"], payload["stop"])]


def run_dem_task(payload: dict) -> list:
    """DEM entries ``first`` .. ``stop - 1`` of one point (module docstring), each in salt_core and in YADE on one
    exported bed (:func:`comparisons.dem_runs.identical_bed_pair`, widened where a grain goes over its edge), and
    their first collisions compared (:func:`comparisons.rebound.first_impact`): one dict per entry.

    ``payload`` as for :func:`run_task`, with ``dem`` (the [dem] settings). The scenes run in one YADE process in a
    temporary directory of the worker. Raises YadeNotFoundError naming the worker when it has no YADE.
    """
    import tempfile

    from comparisons import dem_runs, rebound
    from comparisons.executors import worker_name
    from salt_core.params import PhysicsWarning, params_from_dict
    from salt_core.saltation import bed_entries
    from yade_scenes.runner import YadeNotFoundError, find_yade, run_scenes
    try:
        find_yade()
    except YadeNotFoundError as exc:
        raise YadeNotFoundError(f"YADE not found on worker {worker_name()}: {exc}") from None
    dem, seed, first, stop = payload["dem"], payload["seed"], payload["first"], payload["stop"]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", PhysicsWarning)
        params = params_from_dict(payload["params"])
    setup = dem_runs.DemSetup(preset="sweep", seed=seed, u_star=params.flow.u_star, n_entries=stop - first,
                              tc=dem["tc"], t_max=dem["t_max"], sweep_tcs=(), n_sweep=0)
    ks = list(range(first, stop))
    entries = [bed_entries(params, np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(k,))),
                           payload["discard"] + 1)[-1] for k in ks]
    margin = [np.random.SeedSequence(seed, spawn_key=(k, DEM_MARGIN_KEY)) for k in ks]
    made = [dem_runs.identical_bed_pair(setup, params, e, m, f"entry{k:07d}") for k, e, m in zip(ks, entries, margin)]
    specs, records = [m[0] for m in made], [m[1] for m in made]
    with tempfile.TemporaryDirectory(prefix="saltation-dem-") as tmp:
        rebuild = (lambda j, name, path, n: dem_runs.identical_bed_pair(setup, params, entries[j], margin[j], name,
                                                                       path, n))
        results = run_scenes(specs, tmp, processes=1, timeout=setup.timeout,
                             follow=dem_runs.widening(specs, records, rebuild))
    c = params.contact
    out = []
    for k, record, result in zip(ks, records, results):
        impact = rebound.first_impact(record, result, (c.restitution, c.friction, c.beta0))
        angle = impact.diff.get("angle_xy")
        out.append({"entry": k, "scene_status": result.status, "sphere_salt_core": impact.sphere_ana,
                    "sphere_dem": -1 if impact.sphere_dem is None else impact.sphere_dem,
                    "compared": impact.compared, "regime": impact.regime,
                    "d_angle_xy": None if angle is None or not math.isfinite(angle) else float(angle),
                    "reason": impact.reason})
    return out


def _payload(cfg: SweepConfig, task: Task) -> dict:
    payload = {"params": cfg.point_dict(task.point), "seed": cfg.seed, "first": task.first, "stop": task.stop,
               "discard": cfg.discard}
    if task.kind == "dem":
        payload.update(kind="dem", dem=dict(cfg.dem))
    return payload


def _task_record(cfg: SweepConfig, task: Task, outcome) -> dict:
    state, value = outcome
    span, results = ("entries", "dem") if task.kind == "dem" else ("runs", "summaries")
    return {"format": FORMAT, "task": task.id, "kind": task.kind, "point": task.point, span: [task.first, task.stop],
            "status": state, "reason": "" if state == "ok" else str(value), "seed_entropy": cfg.seed,
            "spawn_keys": [[k] for k in range(task.first, task.stop)],
            results: value if state == "ok" else []}


# -- the output directory ---------------------------------------------------------------------------------------

def code_digest(dem: bool = False) -> str:
    """Digest of the code that makes a run's numbers (salt_core's modules and this one; with ``dem``, yade_scenes'
    modules and the DEM comparison's too)."""
    import salt_core
    import yade_scenes
    h = hashlib.sha256()
    paths = sorted(Path(salt_core.__file__).parent.glob("*.py")) + [Path(__file__)]
    if dem:
        here = Path(__file__).parent
        paths += sorted(Path(yade_scenes.__file__).parent.glob("*.py")) + [here / "dem_runs.py", here / "rebound.py"]
    for p in paths:
        h.update(p.name.encode())
        h.update(p.read_bytes())
    return h.hexdigest()[:16]


def _manifest(cfg: SweepConfig) -> dict:
    return {"format": FORMAT, "digest": cfg.digest, "code": code_digest(cfg.dem is not None), "config": cfg.to_dict(),
            "tasks": [t.id for t in cfg.tasks()]}


def _first_difference(a: dict, b: dict, prefix="") -> str:
    for key in list(dict.fromkeys([*a, *b])):
        if a.get(key) != b.get(key):
            if isinstance(a.get(key), dict) and isinstance(b.get(key), dict):
                return _first_difference(a[key], b[key], f"{prefix}{key}.")
            return f"{prefix}{key}: {a.get(key)!r} there, {b.get(key)!r} now"
    return "none"


def check_output(out: Path, cfg: SweepConfig, resume: bool) -> None:
    """Refuse an output directory that cannot take this sweep, before anything runs."""
    if out.exists() and not out.is_dir():
        raise SweepError(f"`--out` must be a directory (got {str(out)!r}, which is a file)")
    manifest = out / MANIFEST
    if not out.exists() or not any(out.iterdir()):
        return
    if not manifest.is_file():
        first = sorted(p.name for p in out.iterdir())[0]
        raise SweepError(f"`--out` {str(out)!r} holds files that are not a sweep's (e.g. {first!r}); choose a new "
                         f"directory or empty it")
    if not resume:
        raise SweepError(f"`--out` {str(out)!r} holds a sweep already; add --resume to finish it, or choose a new "
                         f"directory")
    try:
        old = json.loads(manifest.read_text())
    except (OSError, ValueError) as exc:
        raise SweepError(f"`--resume`: {str(manifest)!r} cannot be read ({exc}); choose a new directory") from None
    now = _manifest(cfg)
    if old.get("format") != FORMAT or old.get("digest") != now["digest"]:
        raise SweepError(f"`--resume`: {str(out)!r} holds a sweep of another configuration (first difference: "
                         f"{_first_difference(old.get('config', {}), now['config'])}); resume it with its own "
                         f"sweep file, or choose a new directory")
    if old.get("code") != now["code"]:
        raise SweepError(f"`--resume`: {str(out)!r} was made by other code (digest {old.get('code')}, now "
                         f"{now['code']}); resuming would mix the numbers of two versions; choose a new directory")


def _read_tasks(out: Path) -> dict:
    """{task id: record} of the task files in ``out`` (a half-written temporary file is removed)."""
    records = {}
    tasks_dir = out / TASKS_DIR
    if not tasks_dir.is_dir():
        return records
    for tmp in tasks_dir.glob("*.tmp"):
        tmp.unlink()
    for path in sorted(tasks_dir.glob("*.json")):
        try:
            rec = json.loads(path.read_text())
        except ValueError:      # not written by os.replace, so not ours: run the task again
            continue
        records[rec.get("task", path.stem)] = rec
    return records


# -- running --------------------------------------------------------------------------------------------------------

@dataclass
class SweepResult:
    out: Path
    n_tasks: int
    ran: int                # tasks run in this session
    failed: list            # task records that failed
    wall_time: float
    executor: str

    @property
    def tables(self) -> list:
        return [self.out / n for n in ("points.csv", "points.parquet", "runs.csv", "runs.parquet",
                                       "failures.csv", "figure.png", "dem.csv", "dem.parquet") if (self.out / n).exists()]


def warm_up_payload(cfg: SweepConfig) -> dict:
    """A one-jump task of the first point: running it compiles or loads every kernel the sweep calls."""
    data = cfg.point_dict(0)
    data.setdefault("numerics", {})["max_jumps"] = 1
    return {"params": data, "seed": cfg.seed, "first": 0, "stop": 1, "discard": 0}


def _log(out: Path, text: str) -> None:
    """A line of DIR/log.txt (a session killed with SIGKILL leaves its start line only)."""
    with open(out / LOG, "a", encoding="utf-8") as log:
        log.write(f"{datetime.datetime.now().astimezone().isoformat(timespec='seconds')} {text}\n")


def run_sweep(cfg: SweepConfig, out, executor, *, resume: bool = False, progress_stream=None,
              terminal: bool | None = None) -> SweepResult:
    """Run the tasks of ``cfg`` not yet finished in ``out`` on ``executor`` and write the tables and figure.

    Each finished task is written at once to ``out/tasks/<id>.json``. With ``resume``, tasks finished before (in
    an earlier, interrupted session) are kept and failed ones run again; the tables are made from the task files
    only, so a resumed sweep writes the same files as an uninterrupted one.
    """
    from comparisons.executors import TaskProgress
    from salt_core.io import write_atomically
    t0 = time.perf_counter()
    out = Path(out)
    check_output(out, cfg, resume)
    (out / TASKS_DIR).mkdir(parents=True, exist_ok=True)
    manifest = out / MANIFEST
    if not manifest.exists():
        write_atomically(manifest, json.dumps(_manifest(cfg), indent=1) + "\n")
    tasks = cfg.tasks()
    done = {k for k, rec in _read_tasks(out).items() if rec.get("status") == "ok"}
    todo = [t for t in tasks if t.id not in done]
    _log(out, f"started on {executor.name}: {len(todo)} of {len(tasks)} tasks to run")
    progress = TaskProgress("saltation sweep", len(tasks), done=len(tasks) - len(todo), stream=progress_stream,
                            terminal=terminal)
    try:
        if todo:
            executor.warm_up(run_task, warm_up_payload(cfg))
        for index, outcome in executor.map_unordered(run_task, [_payload(cfg, t) for t in todo]):
            record = _task_record(cfg, todo[index], outcome)
            write_atomically(out / TASKS_DIR / f"{record['task']}.json", json.dumps(record, indent=1) + "\n")
            progress.advance(failed=record["status"] != "ok")
    finally:
        progress.close()
        _log(out, f"stopped, {progress.done - (len(tasks) - len(todo))} of {len(todo)} tasks finished in "
                  f"{time.perf_counter() - t0:.1f} s ({progress.failed} failed)")
    records = _read_tasks(out)
    write_tables(cfg, out, [records[t.id] for t in tasks])
    failed = [records[t.id] for t in tasks if records[t.id]["status"] != "ok"]
    return SweepResult(out=out, n_tasks=len(tasks), ran=len(todo), failed=failed,
                       wall_time=time.perf_counter() - t0, executor=executor.name)


# -- tables and figure ------------------------------------------------------------------------------------------------

def point_rows(cfg: SweepConfig, records: list) -> dict:
    """The points table as {column: values}: parameters, run counts and statistics with intervals."""
    from comparisons.literature import point_statistics
    from salt_core.layouts import REGIMES
    from salt_core.ensemble import RunSummary
    by_point = [[] for _ in range(cfg.n_points)]
    failed = [0] * cfg.n_points
    for rec in records:
        if rec["kind"] == "runs":
            by_point[rec["point"]].extend(RunSummary(**s) for s in rec["summaries"])
            failed[rec["point"]] += rec["status"] != "ok"
    cols: dict = {"point": list(range(cfg.n_points))}
    for j, name in enumerate(cfg.names):
        cols[name] = [v[j] for v in cfg.values]
    cols["transport_stage"] = [cfg.params(i).transport_stage for i in range(cfg.n_points)]
    rows = []
    for i, runs in enumerate(by_point):
        s = point_statistics(runs, cfg.confidence)
        stuck = sum(r.status == "stuck" for r in runs)
        landing = wilson_interval(stuck, s["jumps"] + stuck, cfg.confidence)
        row = {"runs": cfg.runs, "runs_done": s["runs"], "tasks_failed": failed[i], "saltating_runs": s["saltating"],
               "stuck_runs": stuck, "failed_runs": s["failed"], "jumps": s["jumps"], "kept_jumps": s["kept_jumps"]}
        for stem, attr in QUANTITIES.items():
            row.update(_interval_columns(stem, s[attr]))
        row.update(_interval_columns("collisions_per_entry", s["collisions_per_entry"]))
        row.update(_interval_columns("sticking_per_entry", s["sticking_per_entry"], "entries"))
        row.update(_interval_columns("sticking_per_landing", (*landing, s["jumps"] + stuck), "landings"))
        for regime, _ in REGIMES:   # the share of a run's time in each regime of motion, over the runs
            row.update(_interval_columns(f"{regime}_time_share",
                                         mean_interval([getattr(r, f"{regime}_share") for r in runs], cfg.confidence)))
        if cfg.dem is not None:
            row.update(_dem_columns(cfg, [rec for rec in records if rec["kind"] == "dem" and rec["point"] == i]))
        rows.append(row)
    for key in rows[0]:
        cols[key] = [r[key] for r in rows]
    return cols


def _dem_columns(cfg: SweepConfig, records: list) -> dict:
    """A point's DEM columns: entries done, failed DEM tasks, the share of entries whose first contact is with the
    same sphere in both models (Wilson interval over the entries whose scene did not fail) and the median
    |Δ rebound angle, x–y plane| [deg] over the compared entries (distribution-free interval)."""
    rows = [r for rec in records for r in rec["dem"]]
    judged = [r for r in rows if r["scene_status"] != "failed" and r["sphere_salt_core"] >= 0]
    same = sum(r["sphere_dem"] == r["sphere_salt_core"] for r in judged)
    out = {"dem_entries": cfg.dem["entries"], "dem_entries_done": len(rows),
           "dem_tasks_failed": sum(rec["status"] != "ok" for rec in records),
           "dem_compared": sum(r["compared"] for r in rows)}
    out.update(_interval_columns("dem_same_first_sphere_share", (*wilson_interval(same, len(judged), cfg.confidence),
                                                                 len(judged)), "entries"))
    angles = [abs(r["d_angle_xy"]) for r in rows if r["compared"] and r["d_angle_xy"] is not None]
    median, lo, hi, n = median_interval(angles, cfg.confidence)
    stem = "dem_abs_d_rebound_angle"
    out.update({f"{stem}_median": median, f"{stem}_ci_low": lo, f"{stem}_ci_high": hi, f"{stem}_n": n})
    return out


def _interval_columns(stem, stat, count="n") -> dict:
    mean, lo, hi, n = stat
    return {f"{stem}_mean": float(mean), f"{stem}_ci_low": float(lo), f"{stem}_ci_high": float(hi),
            f"{stem}_{count}": int(n)}


def run_rows(cfg: SweepConfig, records: list) -> dict:
    """The runs table as {column: values}: point, run, its seed, its summary."""
    names = ("status", "jumps", "kept", "length", "height", "velocity", "entries", "stuck_entries", "collisions",
             "hops_share", "flight_share", "rolling_share", "sliding_share", "groove_share")
    renamed = {"length": "length_over_d_s", "height": "height_over_d_s", "velocity": "velocity_over_u_star"}
    cols = {"point": [], "run": [], "seed_entropy": [], "spawn_key": []}
    cols.update({renamed.get(n, n): [] for n in names})
    for rec in (r for r in records if r["kind"] == "runs"):
        for k, summary in zip(range(*rec["runs"]), rec["summaries"]):
            cols["point"].append(rec["point"])
            cols["run"].append(k)
            cols["seed_entropy"].append(rec["seed_entropy"])
            cols["spawn_key"].append(k)
            for n in names:
                cols[renamed.get(n, n)].append(summary[n])
    return cols


def dem_rows(records: list) -> dict:
    """The DEM table as {column: values}: one row per DEM entry of the finished DEM tasks."""
    names = ("entry", "scene_status", "sphere_salt_core", "sphere_dem", "compared", "regime", "d_angle_xy", "reason")
    cols = {"point": [], **{n: [] for n in names}}
    for rec in (r for r in records if r["kind"] == "dem"):
        for row in rec["dem"]:
            cols["point"].append(rec["point"])
            for n in names:
                cols[n].append(math.nan if row[n] is None else row[n])
    return cols


def failure_rows(records: list) -> dict:
    """The failed tasks; a DEM task's runs are those whose streams its entries come from (its entries' numbers)."""
    bad = [r for r in records if r["status"] != "ok"]
    span = [r["runs" if r["kind"] == "runs" else "entries"] for r in bad]
    return {"task": [r["task"] for r in bad], "kind": [r["kind"] for r in bad], "point": [r["point"] for r in bad],
            "first_run": [a for a, _ in span], "last_run": [b - 1 for _, b in span],
            "reason": [r["reason"] for r in bad]}


def _arrow_table(cols: dict):
    import pyarrow as pa
    arrays = {}
    for name, values in cols.items():
        if values and all(isinstance(v, str) for v in values):
            arrays[name] = pa.array(values, pa.string())
        elif values and all(isinstance(v, (bool, np.bool_)) for v in values):
            arrays[name] = pa.array(values, pa.bool_())
        elif values and all(isinstance(v, (int, np.integer)) and not isinstance(v, bool) for v in values):
            arrays[name] = pa.array(values, pa.int64())
        elif not values:
            arrays[name] = pa.array([], pa.string() if name in ("task", "kind", "reason", "scene_status", "regime")
                                    else pa.int64())
        else:
            arrays[name] = pa.array([float(v) for v in values], pa.float64())
    return pa.table(arrays)


def _write_table(cols: dict, out: Path, stem: str, parquet: bool = True) -> None:
    import io

    import pyarrow.csv as pcsv
    import pyarrow.parquet as pq

    from salt_core.io import write_atomically
    table = _arrow_table(cols)
    buf = io.BytesIO()
    pcsv.write_csv(table, buf)
    write_atomically(out / f"{stem}.csv", buf.getvalue())
    if parquet:
        buf = io.BytesIO()
        pq.write_table(table, buf)
        write_atomically(out / f"{stem}.parquet", buf.getvalue())


def write_tables(cfg: SweepConfig, out: Path, records: list) -> None:
    from salt_core.io import write_atomically
    points = point_rows(cfg, records)
    _write_table(points, out, "points")
    _write_table(run_rows(cfg, records), out, "runs")
    _write_table(failure_rows(records), out, "failures", parquet=False)
    if cfg.dem is not None:
        _write_table(dem_rows(records), out, "dem")
    write_atomically(out / "figure.png", figure_png(cfg, points))


def figure_png(cfg: SweepConfig, points: dict) -> bytes:
    """L/d_s, H/d_s, U/u* and the sticking probability per landing against the first swept parameter, one line
    per combination of the others, with their intervals."""
    import io

    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    panels = [("length_over_d_s", "L/d_s"), ("height_over_d_s", "H/d_s"), ("velocity_over_u_star", "U/u*"),
              ("sticking_per_landing", "sticking per landing")]
    x_name = cfg.names[0] if cfg.names else "point"
    xs = points[x_name]
    categorical = not all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in xs)
    positions = {v: k for k, v in enumerate(dict.fromkeys(xs))} if categorical else None
    groups: dict = {}
    for i in range(cfg.n_points):
        key = tuple(f"{n} = {points[n][i]:g}" if isinstance(points[n][i], float) else f"{n} = {points[n][i]}"
                    for n in cfg.names[1:])
        groups.setdefault(key, []).append(i)
    fig, axes = plt.subplots(2, 2, figsize=(9, 6.5), constrained_layout=True)
    for ax, (stem, label) in zip(axes.flat, panels):
        for key, idx in groups.items():
            idx = sorted(idx, key=lambda i: positions[xs[i]] if categorical else xs[i])
            x = np.array([positions[xs[i]] if categorical else xs[i] for i in idx], dtype=float)
            m = np.array([points[f"{stem}_mean"][i] for i in idx])
            lo = np.array([points[f"{stem}_ci_low"][i] for i in idx])
            hi = np.array([points[f"{stem}_ci_high"][i] for i in idx])
            err = np.nan_to_num(np.vstack([m - lo, hi - m]), nan=0.0)
            ax.errorbar(x, m, yerr=err, marker="o", capsize=3, label=", ".join(key) or None)
        ax.set_ylabel(label)
        unit = parameter_unit(x_name) if cfg.names else ""
        ax.set_xlabel(f"{x_name} [{unit}]" if unit else x_name)
        if categorical:
            ax.set_xticks(range(len(positions)), [str(v) for v in positions])
        ax.grid(alpha=0.3)
    if len(groups) > 1:
        axes.flat[0].legend(fontsize=7)
    fig.suptitle(f"{cfg.n_points} points x {cfg.runs} runs, seed {cfg.seed}; {cfg.confidence:.0%} intervals "
                 f"(Student t over run means; Wilson for the probability)", fontsize=9)
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=100)
    plt.close(fig)
    return buf.getvalue()


# -- the `saltation sweep` command ------------------------------------------------------------------------------------

def register(subparsers) -> None:
    """Add ``sweep`` to an argparse sub-parser collection (see comparisons.cli)."""
    from comparisons.executors import add_executor_arguments
    p = subparsers.add_parser(
        "sweep", help="run a grid or list of parameter points x runs, and write tables with intervals",
        description="Run every point of SWEEP.toml with its runs, as tasks in this process, in local processes or "
                    "on a Dask cluster, and write DIR/points.csv and .parquet (parameters and statistics with "
                    "intervals), DIR/runs.csv and .parquet and DIR/figure.png. Each finished task is kept in "
                    "DIR/tasks; --resume finishes an interrupted sweep. docs/sweeps.md has the file format.")
    p.add_argument("--config", required=True, metavar="SWEEP.toml", help="the sweep file")
    p.add_argument("--out", required=True, metavar="DIR", help="output directory (new, empty, or the sweep's own "
                                                               "with --resume)")
    p.add_argument("--resume", action="store_true",
                   help="finish the sweep in DIR: keep its finished tasks, run the rest and the failed ones")
    add_executor_arguments(p, "local processes (default: all cores; 1 runs the tasks in this process)")
    p.set_defaults(func=sweep_command)


def sweep_command(args) -> int:
    """``saltation sweep``: 0 when every task finished, 1 when some failed (the others are written)."""
    from comparisons.executors import executor_from_args
    cfg = load_sweep(args.config)
    out = Path(args.out)
    check_output(out, cfg, args.resume)
    args.kept = (f"the finished tasks are in {str(out / TASKS_DIR)!r}; `--resume` finishes the sweep")
    with executor_from_args(args) as executor:
        tasks = cfg.tasks()
        n_dem = sum(t.kind == "dem" for t in tasks)
        dem = (f" and {n_dem} DEM tasks of up to {cfg.dem['entries_per_task']} bed entries ({cfg.dem['entries']} a "
               f"point)" if n_dem else "")
        print(f"sweep: {cfg.n_points} points x {cfg.runs} runs = {len(tasks) - n_dem} tasks of up to "
              f"{cfg.runs_per_task} runs{dem}, on {executor.name}; writing {out}", flush=True)
        result = run_sweep(cfg, out, executor, resume=args.resume)
    kept = result.n_tasks - result.ran
    line = (f"sweep: {result.n_tasks} tasks ({result.ran} run now{f', {kept} kept from before' if kept else ''}) "
            f"in {result.wall_time:.1f} s; wrote {out / 'points.csv'}, points.parquet, runs.csv, runs.parquet, "
            f"figure.png{', dem.csv, dem.parquet' if n_dem else ''}")
    print(line)
    if result.failed:
        print(f"saltation sweep: {len(result.failed)} of {result.n_tasks} tasks failed (first: {result.failed[0]['task']}"
              f": {result.failed[0]['reason']}); reasons in {out / 'failures.csv'}; --resume runs them again",
              file=sys.stderr)
        return 1
    return 0
