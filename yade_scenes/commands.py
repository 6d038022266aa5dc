"""The ``saltation`` sub-commands of this package: ``yade-export`` and ``yade-run``.

``register(subparsers)`` adds them to the main parser; each sets ``func`` to a function of the parsed arguments that
returns the exit code. Bad input raises ValueError with a one-line message (the main() prints it, exit code 2).
"""

from __future__ import annotations

from pathlib import Path

__all__ = ["register", "export_command", "run_command"]


def register(subparsers) -> None:
    """Add ``yade-export`` and ``yade-run`` to an argparse sub-parser collection."""
    p = subparsers.add_parser(
        "yade-export", help="export bed entries of analytic runs as YADE scenes (DIR/scenes.json)",
        description="Run the analytic model from a config and seed, collect N bed entries and write them as YADE "
                    "scenes (sector spheres at their exact positions plus a margin ring) to DIR/scenes.json.")
    p.add_argument("--config", required=True, metavar="FILE", help="parameter file (TOML)")
    p.add_argument("--seed", type=int, default=0, metavar="S", help="random seed (default 0)")
    p.add_argument("--entries", type=int, default=10, metavar="N", help="number of bed entries (default 10)")
    p.add_argument("--out", required=True, metavar="DIR", help="output directory")
    p.add_argument("--tc", type=float, default=None, metavar="SECONDS",
                   help="contact time of the DEM contact law (default 1e-4 s)")
    p.add_argument("--dt-fraction", type=float, default=50.0, metavar="K",
                   help="time step dt = tc/K, K >= 20 (default 50)")
    p.add_argument("--t-max", type=float, default=0.5, metavar="SECONDS",
                   help="simulated time limit of a scene (default 0.5 s)")
    p.add_argument("--law", choices=("viscel", "hertz"), default="viscel", help="DEM contact law")
    p.add_argument("--margin-rings", type=int, default=1, metavar="R",
                   help="lattice rings added around each sector (default 1)")
    p.add_argument("--contact-inertia", choices=("m", "M"), default="M",
                   help="particle moment of inertia while touching: (m + C_m m_f) d^2/10 (default), which keeps "
                        "the solid-sphere ratio I/(M a^2) = 2/5 of salt_core's Walton impulse, or m d^2/10")
    p.set_defaults(func=export_command)

    q = subparsers.add_parser("yade-run", help="run the scenes of DIR/scenes.json in YADE (DIR/results.json)",
                              description="Run DIR/scenes.json in YADE processes and write DIR/results.json.")
    q.add_argument("dir", metavar="DIR", help="directory written by yade-export")
    q.add_argument("--processes", type=int, default=2, metavar="P", help="parallel YADE processes (default 2)")
    q.add_argument("--timeout", type=float, default=300.0, metavar="SECONDS",
                   help="wall-time limit of one scene (default 300 s)")
    q.set_defaults(func=run_command)


def export_command(args) -> int:
    """``saltation yade-export``: write DIR/scenes.json."""
    import numpy as np

    from salt_core.params import load_toml

    from .export import DEFAULT_TC, scene_from_bed_entry, write_scenes

    if args.entries < 1:
        raise ValueError(f"`--entries` must be >= 1 (got {args.entries})")
    if args.dt_fraction < 20:
        raise ValueError(f"`--dt-fraction` must be >= 20: dt must be <= tc/20 (got {args.dt_fraction})")
    tc = DEFAULT_TC if args.tc is None else args.tc
    if not tc > 0:
        raise ValueError(f"`--tc` must be > 0 s (got {tc})")
    params = load_toml(args.config)
    try:
        from salt_core.saltation import bed_entries
    except ImportError as exc:
        raise ValueError(f"yade-export needs salt_core.saltation.bed_entries, which is not available ({exc})") from None
    entries = bed_entries(params, np.random.default_rng(args.seed), args.entries)
    specs = [scene_from_bed_entry(entry, params, name=f"entry{k:04d}", margin_seed=[args.seed, k], tc=tc,
                                  dt=tc / args.dt_fraction, t_max=args.t_max, law=args.law,
                                  margin_rings=args.margin_rings, contact_inertia=args.contact_inertia)
             for k, entry in enumerate(entries)]
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    write_scenes(specs, out / "scenes.json",
                 about={"config": str(args.config), "seed": args.seed, "entries": len(specs),
                        "note": "bed sphere index k < n_sector is salt_core's sector index; margin spheres follow"})
    print(f"wrote {len(specs)} scenes to {out / 'scenes.json'}")
    return 0


def run_command(args) -> int:
    """``saltation yade-run DIR``: run DIR/scenes.json, write DIR/results.json."""
    from .export import read_scenes
    from .runner import YadeNotFoundError, run_scenes, write_results

    d = Path(args.dir)
    path = d / "scenes.json"
    if not path.exists():
        raise ValueError(f"{path} does not exist: run `saltation yade-export --out {d}` first")
    specs = read_scenes(path)
    try:
        results = run_scenes(specs, d / "work", processes=args.processes, timeout=args.timeout)
    except YadeNotFoundError as exc:
        raise ValueError(str(exc)) from None
    write_results(results, d / "results.json")
    failed = sum(r.status == "failed" for r in results)
    print(f"ran {len(results)} scenes ({failed} failed); results in {d / 'results.json'}")
    return 0
