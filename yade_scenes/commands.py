"""The ``saltation`` sub-commands of this package: ``yade-export`` and ``yade-run``.

``register(subparsers)`` adds them to the main parser; each sets ``func`` to a function of the parsed arguments that
returns the exit code. Bad input raises ValueError (or salt_core.cli.UsageError) with a one-line message, checked
before anything is computed; salt_core.cli prints it and exits with code 2.
"""

from __future__ import annotations

import json
import os
import signal
import sys
import threading
import time
from pathlib import Path

__all__ = ["register", "export_command", "run_command", "read_scene_file", "MAX_ENTRIES"]

#: Largest ``yade-export --entries``.
MAX_ENTRIES = 10_000


def register(subparsers) -> None:
    """Add ``yade-export`` and ``yade-run`` to an argparse sub-parser collection."""
    from salt_core.cli import float_argument, integer_argument, seed_argument

    p = subparsers.add_parser(
        "yade-export", help="export bed entries of analytic runs as YADE scenes (DIR/scenes.json)",
        description="Run the analytic model from a config and seed, collect N bed entries and write them as YADE "
                    "scenes (sector spheres at their exact positions plus a margin ring) to DIR/scenes.json.")
    p.add_argument("--config", metavar="FILE", help="parameter file (TOML; default: the defaults)")
    p.add_argument("--seed", type=seed_argument, default=0, metavar="S", help="random seed (default 0)")
    p.add_argument("--entries", type=integer_argument("--entries", 1, MAX_ENTRIES), default=10, metavar="N",
                   help="number of bed entries (default 10)")
    p.add_argument("--out", required=True, metavar="DIR", help="output directory (new, or one without results)")
    p.add_argument("--tc", type=float_argument("--tc", "s", 0.0, open_low=True), default=None, metavar="SECONDS",
                   help="contact time of the DEM contact law (default 1e-4 s)")
    p.add_argument("--dt-fraction", type=float_argument("--dt-fraction", "", 20.0), default=50.0, metavar="K",
                   help="time step dt = tc/K, K >= 20 (default 50)")
    p.add_argument("--t-max", type=float_argument("--t-max", "s", 0.0, open_low=True), default=0.5,
                   metavar="SECONDS", help="simulated time limit of a scene (default 0.5 s)")
    p.add_argument("--law", choices=("viscel", "hertz"), default="viscel", help="DEM contact law")
    p.add_argument("--margin-rings", type=integer_argument("--margin-rings", 0, 5), default=1, metavar="R",
                   help="lattice rings added around each sector (default 1)")
    p.add_argument("--contact-inertia", choices=("m", "M"), default="M",
                   help="particle moment of inertia while touching: (m + C_m m_f) d^2/10 (default), which keeps "
                        "the solid-sphere ratio I/(M a^2) = 2/5 of salt_core's Walton impulse, or m d^2/10")
    p.set_defaults(func=export_command)

    q = subparsers.add_parser("yade-run", help="run the scenes of DIR/scenes.json in YADE (DIR/results.json)",
                              description="Run DIR/scenes.json in YADE processes and write DIR/results.json.")
    q.add_argument("dir", metavar="DIR", help="directory written by yade-export")
    q.add_argument("--processes", type=integer_argument("--processes", 1, 64), default=2, metavar="P",
                   help="parallel YADE processes (default 2)")
    q.add_argument("--timeout", type=float_argument("--timeout", "s", 0.0, open_low=True), default=300.0,
                   metavar="SECONDS", help="wall-time limit of one scene (default 300 s)")
    q.set_defaults(func=run_command)


def _check_export_dir(out: Path) -> None:
    from salt_core.cli import UsageError
    from salt_core.io import OutputError, check_output_file

    if out.exists() and not out.is_dir():
        raise UsageError(f"`--out` must be a directory (got {str(out)!r}, which is a file); choose another path")
    if out.absolute().resolve() == Path.cwd().resolve():
        raise UsageError(f"`--out` must name a directory for the scenes, not the working directory (got "
                         f"{str(out)!r})")
    if (out / "results.json").exists():
        raise UsageError(f"`--out` {str(out)!r} holds results.json of earlier scenes, which new scenes would leave "
                         f"stale; choose a new directory or remove it")
    try:
        check_output_file(out / "scenes.json", "scene file")
    except OutputError as exc:
        raise UsageError(str(exc)) from None


def export_command(args) -> int:
    """``saltation yade-export``: write DIR/scenes.json."""
    import numpy as np

    from salt_core.cli import load_params

    from .export import DEFAULT_TC, scene_from_bed_entry, write_scenes

    out = Path(args.out)
    _check_export_dir(out)
    tc = DEFAULT_TC if args.tc is None else args.tc
    params = load_params(args.config)
    if params.forces.basset or params.contact.wet:
        scene_from_bed_entry(None, params, name="check")   # raises the reason before any run is computed
    from salt_core.saltation import bed_entries
    entries = bed_entries(params, np.random.default_rng(args.seed), args.entries)
    if not entries:
        raise ValueError(f"the runs of this config and seed made no bed entry with a collision (u* = "
                         f"{params.flow.u_star:g} m/s); check the config")
    specs = [scene_from_bed_entry(entry, params, name=f"entry{k:04d}", margin_seed=[args.seed, k], tc=tc,
                                  dt=tc / args.dt_fraction, t_max=args.t_max, law=args.law,
                                  margin_rings=args.margin_rings, contact_inertia=args.contact_inertia)
             for k, entry in enumerate(entries)]
    out.mkdir(parents=True, exist_ok=True)
    write_scenes(specs, out / "scenes.json",
                 about={"config": None if args.config is None else str(args.config), "seed": args.seed,
                        "entries": len(specs), "params": params.to_dict(), "margin_rings": args.margin_rings,
                        "note": "bed sphere index k < n_sector is salt_core's sector index; margin spheres follow"})
    short = f" (only {len(specs)} of the {args.entries} asked for were found)" if len(specs) < args.entries else ""
    print(f"wrote {len(specs)} scenes to {out / 'scenes.json'}{short}")
    return 0


def read_scene_file(path: Path) -> list:
    """The SceneSpecs of a scenes.json, with a one-line ValueError naming the file for anything unreadable."""
    from .export import FORMAT
    from .spec import SceneSpec

    again = "run `saltation yade-export` again"
    if path.is_dir():
        raise ValueError(f"{path} is a directory, not a scene file; {again}")
    try:
        text = path.read_text(encoding="utf-8")
    except UnicodeDecodeError:
        raise ValueError(f"{path} is not a scene file: it is not UTF-8 text; {again}") from None
    except OSError as exc:
        raise ValueError(f"{path} cannot be read: {exc.strerror or type(exc).__name__}") from None
    try:
        doc = json.loads(text)
    except json.JSONDecodeError as exc:
        raise ValueError(f"{path} is not valid JSON (line {exc.lineno}, column {exc.colno}: {exc.msg}); it may be "
                         f"truncated: {again}") from None
    if not isinstance(doc, dict):
        raise ValueError(f"{path} is not a scene file: it holds a JSON {type(doc).__name__}, not an object with "
                         f"'format' and 'scenes'; {again}")
    if doc.get("format") != FORMAT:
        raise ValueError(f"{path} is not a scene file (format {doc.get('format')!r}, expected {FORMAT!r}); {again}")
    scenes = doc.get("scenes")
    if not isinstance(scenes, list) or not scenes:
        raise ValueError(f"{path} holds no scenes ('scenes' must be a non-empty list, got "
                         f"{type(scenes).__name__}); {again}")
    specs = []
    for k, scene in enumerate(scenes):
        label = f"scene {k}" + (f" ({scene.get('name')!r})" if isinstance(scene, dict) and "name" in scene else "")
        if not isinstance(scene, dict):
            raise ValueError(f"{path}: {label} is a JSON {type(scene).__name__}, not an object; {again}")
        try:
            specs.append(SceneSpec.from_json(scene))
        except KeyError as exc:
            raise ValueError(f"{path}: {label} lacks the field {exc.args[0]!r}; {again}") from None
        except TypeError as exc:
            msg = str(exc).split(")", 1)[-1].strip() if "__init__()" in str(exc) else str(exc)
            raise ValueError(f"{path}: {label} has fields that a scene cannot have ({msg}); {again}") from None
        except (ValueError, AttributeError, IndexError) as exc:
            raise ValueError(f"{path}: {label} has a bad value ({' '.join(str(exc).split())}); {again}") from None
    names = [s.name for s in specs]
    if len(set(names)) != len(names):
        raise ValueError(f"{path}: scene names must be unique; {again}")
    return specs


def _finished(work: Path) -> int:
    """Scenes with a result in the runner's progress logs (``work/progress-*.jsonl``)."""
    done = set()
    for log in work.glob("progress-*.jsonl"):
        try:
            lines = log.read_text(errors="replace").splitlines()
        except OSError:
            continue
        for line in lines:
            try:
                rec = json.loads(line)
            except json.JSONDecodeError:   # a line being written
                continue
            if isinstance(rec, dict) and rec.get("event") == "result":
                done.add((log.name, rec.get("index")))
    return len(done)


def _children() -> list:
    """Process ids whose parent is this process (the YADE processes of the runner's threads)."""
    me, kids = os.getpid(), []
    for entry in os.listdir("/proc"):
        if entry.isdigit():
            try:
                with open(f"/proc/{entry}/stat") as fh:
                    fields = fh.read().rsplit(")", 1)[1].split()
            except OSError:
                continue
            if int(fields[1]) == me:
                kids.append(int(entry))
    return kids


def _stop_yade() -> None:
    """Kill the YADE processes (each leads its own session, so Ctrl-C does not reach them)."""
    for _ in range(3):   # a runner thread may launch the next scene between two sweeps
        for pid in _children():
            try:
                os.killpg(pid, signal.SIGKILL)
            except (ProcessLookupError, PermissionError):
                pass
        time.sleep(0.1)


def run_command(args) -> int:
    """``saltation yade-run DIR``: run DIR/scenes.json, write DIR/results.json; 1 when a scene failed."""
    from salt_core.cli import Progress

    from .runner import YadeNotFoundError, find_yade, run_scenes, write_results

    d = Path(args.dir)
    if str(args.dir).strip() == "":
        raise ValueError("`DIR` must name the directory written by yade-export (got '')")
    if d.exists() and not d.is_dir():
        raise ValueError(f"`DIR` must be the directory written by yade-export (got {str(d)!r}, which is a file)")
    path = d / "scenes.json"
    if not path.exists():
        raise ValueError(f"{path} does not exist: run `saltation yade-export --out {d}` first")
    specs = read_scene_file(path)
    if not os.access(d, os.W_OK | os.X_OK):
        raise ValueError(f"cannot write {d / 'results.json'}: the directory {str(d)!r} is not writable")
    try:
        find_yade()
    except YadeNotFoundError as exc:
        raise ValueError(str(exc)) from None
    work = d / "work"
    outcome = {}

    def target():
        try:
            outcome["results"] = run_scenes(specs, work, processes=args.processes, timeout=args.timeout)
        except BaseException as exc:   # handed to the main thread
            outcome["error"] = exc

    # the batch runs in a daemon thread so that the main thread stays free for Ctrl-C and the progress line
    thread = threading.Thread(target=target, daemon=True)
    progress = Progress("saltation yade-run", len(specs))
    try:
        thread.start()
        while thread.is_alive():
            thread.join(0.5)
            progress.update(_finished(work), "scenes done")
    except KeyboardInterrupt:
        progress.close()
        _stop_yade()
        had = "is unchanged" if (d / "results.json").exists() else "was not written"
        print(f"\nsaltation yade-run: interrupted (Ctrl-C); YADE stopped; {d / 'results.json'} {had}; "
              f"{_finished(work)} of {len(specs)} scenes had finished (their records are in "
              f"{work}/progress-*.jsonl)", file=sys.stderr, flush=True)
        os._exit(130)   # the runner's threads would wait for scenes that no longer run
    progress.close()
    if "error" in outcome:
        raise outcome["error"]
    results = outcome["results"]
    write_results(results, d / "results.json")
    failed = [r for r in results if r.status == "failed"]
    print(f"ran {len(results)} scenes ({len(failed)} failed); results in {d / 'results.json'}")
    if failed:
        first = " ".join(str(failed[0].message).split())
        print(f"saltation yade-run: {len(failed)} of {len(results)} scenes failed (first, {failed[0].name}: "
              f"{first})", file=sys.stderr)
        return 1
    return 0
