"""The ``saltation`` command: core sub-commands (params, bed, simulate).

``comparisons.cli`` adds the YADE and report commands to the same parser, so that salt_core never imports the
packages above it.

The contract of every sub-command:

- every error a user can cause prints one line ``saltation CMD: error: ...`` naming the option or parameter, the
  value and what is allowed, and exits with code 2; outputs are checked before anything is computed;
- Ctrl-C exits with code 130 and one line saying what was kept;
- a run that ends ``failed`` exits with code 1 (its records are written);
- an unexpected internal error prints one line and exits with code 1 (``SALTATION_TRACEBACK=1`` shows the
  traceback);
- warnings are printed once each, as one line (a library's deprecation notices are left out);
- long commands show progress on stderr when it is a terminal.
"""

from __future__ import annotations

import argparse
import math
import os
import signal
import sys
import time
import warnings

import numpy as np

#: Exit codes.
EXIT_OK, EXIT_FAILED, EXIT_USAGE, EXIT_INTERRUPTED = 0, 1, 2, 130
#: Largest ``bed --count`` (19 spheres a sector: about 2 million CSV rows).
MAX_BED_COUNT = 100_000


class UsageError(Exception):
    """A bad command line or configuration: printed as one line, exit code 2."""


class Progress:
    """A one-line progress counter on stderr, shown only when stderr is a terminal (at most 5 updates a second)."""

    def __init__(self, label: str, total: int, stream=None):
        self.label, self.total = label, total
        self.stream = sys.stderr if stream is None else stream
        self.enabled = bool(getattr(self.stream, "isatty", lambda: False)())
        self._last = 0.0
        self._shown = False

    def update(self, done: int, what: str = "") -> None:
        if not self.enabled:
            return
        now = time.monotonic()
        if now - self._last < 0.2 and done < self.total:
            return
        self._last = now
        self._shown = True
        self.stream.write(f"\r{self.label}: {done} of {self.total} {what}\033[K")
        self.stream.flush()

    def close(self) -> None:
        if self._shown:
            self.stream.write("\r\033[K")
            self.stream.flush()
            self._shown = False


# -- argument types ----------------------------------------------------------------------------------------------

def integer_argument(option, minimum, maximum=None):
    """An argparse type: an integer in [``minimum``, ``maximum``], with errors that name ``option`` and the text."""
    if maximum is not None:
        allowed = f"an integer in [{minimum}, {maximum}]"
    else:
        allowed = "a non-negative integer" if minimum == 0 else f"an integer >= {minimum}"

    def parse(text):
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"`{option}` must be {allowed} (got {text!r})") from None
        if value < minimum or (maximum is not None and value > maximum):
            raise argparse.ArgumentTypeError(f"`{option}` must be {allowed} (got {value})")
        return value
    return parse


def float_argument(option, unit="", minimum=None, maximum=None, *, open_low=False):
    """An argparse type: a finite number in the given range (``open_low``: the minimum itself is refused)."""
    u = f" {unit}" if unit else ""
    if minimum is not None and maximum is not None:
        allowed = f"a number in {'(' if open_low else '['}{minimum:g}, {maximum:g}]{u}"
    elif minimum is not None:
        allowed = f"a number {'>' if open_low else '>='} {minimum:g}{u}"
    else:
        allowed = f"a finite number{u}"

    def parse(text):
        try:
            value = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"`{option}` must be {allowed} (got {text!r})") from None
        bad = (not math.isfinite(value)
               or (minimum is not None and (value < minimum or (open_low and value == minimum)))
               or (maximum is not None and value > maximum))
        if bad:
            raise argparse.ArgumentTypeError(f"`{option}` must be {allowed} (got {text})")
        return value
    return parse


seed_argument = integer_argument("--seed", 0)


# -- parameters --------------------------------------------------------------------------------------------------

def load_params(config, overrides=None):
    """Parameters from ``config`` (None: the defaults) with command-line ``overrides`` {(section, key): (option,
    value)} applied before they are built, so that only the final set is validated and warned about. A bad
    override is reported under its option's name."""
    from salt_core.params import load_toml
    nested = {}
    for (section, key), (option, value) in (overrides or {}).items():
        nested.setdefault(section, {})[key] = value
    try:
        return load_toml(config, nested)
    except ValueError as exc:
        text = str(exc)
        for (section, key), (option, value) in (overrides or {}).items():
            name = f"`{section}.{key}`"
            if text.startswith(name):
                raise UsageError(f"`{option}` ({section}.{key}){text[len(name):]}") from None
        raise


# -- commands ----------------------------------------------------------------------------------------------------

def cmd_params(args):
    from dataclasses import fields

    from salt_core.params import SECTIONS
    p = load_params(args.config)
    for section, cls in SECTIONS.items():
        print(f"[{section}]")
        group = getattr(p, section)
        for f in fields(cls):
            unit = f.metadata["unit"]
            unit = "" if unit in ("", "1") else f" {unit}"
            print(f"  {f.name:<24} = {getattr(group, f.name)!r}{unit:<10}  # {f.metadata['doc']}")
    print("[derived]")
    for name, (value, unit, doc) in p.derived().items():
        unit = "" if unit in ("", "1") else f" {unit}"
        print(f"  {name:<24} = {value:.6g}{unit:<10}  # {doc}")
    return EXIT_OK


BED_COLUMNS = ("sector", "sphere", "i", "j", "extension", "x_m", "y_m", "z_m", "centre_x_m", "centre_z_m",
               "shift_x_m", "shift_z_m", "theta_rad", "y0_m")


def cmd_bed(args):
    from salt_core import bed
    from salt_core.io import check_output_file, plot_sector, write_csv
    out = check_output_file(args.out, "CSV file")
    if args.plot is not None:
        plot = check_output_file(args.plot, "figure")
        if plot.absolute() == out.absolute():
            raise UsageError(f"`--plot` must differ from `--out` (both {args.out!r})")
    p = load_params(args.config)
    rng = np.random.default_rng(args.seed)
    kind = bed.BED_KINDS[p.bed.kind]
    progress = Progress("saltation bed", args.count)
    # Ctrl-C is taken between sectors: an interrupt raised inside a compiled call that holds the generator can
    # crash the process (seen as a segmentation fault, one time in a few)
    interrupted = []
    previous = signal.signal(signal.SIGINT, lambda signum, frame: interrupted.append(signum))
    try:
        rows, first = _draw_beds(args, p, rng, kind, progress, interrupted)
    finally:
        signal.signal(signal.SIGINT, previous)
    progress.close()
    write_csv(out, ",".join(BED_COLUMNS), rows, int_columns=5)
    print(f"wrote {args.count} sectors ({len(rows)} spheres) to {args.out}")
    args.kept = f"{args.out} was written"
    if args.plot:
        sec, n_base = first
        plot_sector(args.plot, sec, p, n_base=n_base)
        print(f"drew sector 0 ({sec.n_spheres} spheres, as in the CSV) to {args.plot}")
    return EXIT_OK


def _draw_beds(args, p, rng, kind, progress, interrupted):
    """The rows of ``saltation bed``'s CSV and sector 0 with its base count; KeyboardInterrupt at the first sector
    after an interrupt."""
    from salt_core import bed
    rows = []
    first = None
    for s in range(args.count):
        if interrupted:
            raise KeyboardInterrupt
        sec = bed.build_sector(rng, kind, p.bed.diameter, p.sigma, 0.0, 0.0, rings=p.bed.rings,
                               y0_half_range=p.bed.y0_half_range_rel * p.bed.diameter)
        n_base = sec.n_spheres
        extension = [0] * n_base
        # the extensions follow their sector in the stream, so sector s is the same for every --count > s
        for e in range(1, args.extensions + 1):
            n = sec.n_spheres
            sec = bed.extend_sector(sec, rng, 1.0, 0.0)
            extension += [e] * (sec.n_spheres - n)
        if s == 0:
            first = (sec, n_base)
        for k in range(sec.n_spheres):
            x, y, z = sec.centres[k]
            i, j = sec.sites[k]
            rows.append((s, k, i, j, extension[k], x, y, z, sec.centre_x, sec.centre_z, sec.shift_x, sec.shift_z,
                         sec.theta, sec.y0))
        progress.update(s + 1, "sectors")
    return rows, first


def cmd_simulate(args):
    from salt_core import io
    from salt_core.params import dumps_toml
    from salt_core.saltation import simulate
    out = io.check_run_dir(args.out)
    overrides = {}
    if args.u_star is not None:
        overrides[("flow", "u_star")] = ("--u-star", args.u_star)
    if args.jumps is not None:
        overrides[("numerics", "max_jumps")] = ("--jumps", args.jumps)
    p = load_params(args.config, overrides)
    args.kept = f"nothing was written; {str(out)!r} is unchanged (a run directory is written when the run ends)"
    if sys.stderr.isatty():
        print(f"saltation simulate: up to {p.numerics.max_jumps} jumps or {p.numerics.t_max:g} s of motion (the "
              f"first run on a machine also compiles the kernels)", file=sys.stderr, flush=True)
    seq = np.random.SeedSequence(args.seed)
    try:
        run, wall = _simulate_apart(simulate, p, seq)
    except MemoryError:
        raise UsageError(f"the record buffers of a run of up to {p.numerics.max_jumps} jumps do not fit in memory; "
                         f"choose fewer jumps (`--jumps` or numerics.max_jumps)") from None
    io.write_run(out, run, seed_entropy=seq.entropy, wall_time=wall, params_toml=dumps_toml(p))
    print(f"{run.status}: {run.message}; {run.counters['jumps']} jumps, {run.counters['collisions']} collisions "
          f"in {wall:.2f} s; wrote {out}")
    if run.status == "failed":
        print(f"saltation simulate: the run failed ({run.reason}); its records are in {out}", file=sys.stderr)
        return EXIT_FAILED
    if run.status == "stuck" and run.counters["jumps"] == 0:
        print(f"  the transport stage u*/u*c is {p.transport_stage:.2f}: below about 1 the grain comes to rest at its "
              f"first landing; a larger --u-star saltates (e.g. 0.1 m/s)")
    return EXIT_OK


def _timed(simulate, params, seq):
    t0 = time.perf_counter()
    run = simulate(params, np.random.default_rng(seq))
    return run, time.perf_counter() - t0


def _simulate_apart(simulate, params, seq):
    """Run ``simulate`` in a forked child process and return (run, wall time [s]).

    The compiled loop does not look at signals, so in this process Ctrl-C would wait for the end of the run; the
    parent stays free to stop the child at once and to show the elapsed time on a terminal. Without fork (not
    Linux or macOS) the run is made here.
    """
    import multiprocessing
    import signal
    try:
        ctx = multiprocessing.get_context("fork")
    except ValueError:
        return _timed(simulate, params, seq)
    receive, send = ctx.Pipe(duplex=False)

    def child():
        signal.signal(signal.SIGINT, signal.SIG_IGN)   # the parent decides what Ctrl-C does
        try:
            send.send(("ok", _timed(simulate, params, seq)))
        except BaseException as exc:
            send.send(("error", exc))
        finally:
            send.close()

    proc = ctx.Process(target=child, daemon=True)
    proc.start()
    send.close()
    progress = Progress("saltation simulate", params.numerics.max_jumps)
    t0 = time.monotonic()
    try:
        while not receive.poll(0.25):
            if not proc.is_alive() and not receive.poll(0.25):
                break
            if progress.enabled:
                progress.stream.write(f"\rsaltation simulate: running, {time.monotonic() - t0:.0f} s\033[K")
                progress.stream.flush()
                progress._shown = True
        try:
            kind, value = receive.recv()
        except EOFError:
            proc.join()
            raise RuntimeError(f"the simulation process ended without a result (exit code {proc.exitcode}); "
                               f"it may have run out of memory") from None
    except BaseException:
        proc.kill()
        proc.join()
        raise
    finally:
        progress.close()
    proc.join()
    if kind == "error":
        raise value
    return value


def _compile_entry_points():
    """Compile (or load) the kernels that Python calls directly, each on a tiny input: the right-hand side of the
    replays, the impulse laws of the comparisons, the lattice and level draws of the export, the drag law."""
    from . import bed, collision, dynamics, forces, lattice
    from .params import SaltationParams
    from .saltation import model_vector

    dynamics.derivatives_py(0.0, np.full(9, 0.01), model_vector(SaltationParams()))
    collision.walton_single(0.1, -0.1, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 1e-3, 0.65, 0.1, 0.0)
    collision.resolve_contacts(np.array([0.1, -0.1, 0.0]), np.zeros(3), np.array([[0.0, 1.0, 0.0]]), 1, 1e-3, 0.65,
                               0.1, 0.0, 1e-12, 50, np.empty(3), np.empty(3))
    lattice.sites_near(0, 5e-3, 0.0, 0.0, 0.0, 0.0, 0.0, 1e-2)
    bed.draw_levels(np.random.default_rng(0), 0.0, 1e-3, np.empty(3))
    forces.drag_coefficient_re(10.0, 0)


def cmd_compile(args):
    """Compile the kernels into numba's on-disk cache, or load them from it: one short run of the loop, and beside
    it, in a second process (the compiler is single-threaded), the kernels that Python calls directly."""
    import multiprocessing

    from . import _jit
    from .params import SaltationParams
    from .saltation import simulate

    t = time.perf_counter()
    beside = multiprocessing.get_context("fork").Process(target=_compile_entry_points, daemon=True)
    beside.start()
    simulate(SaltationParams().replace(flow={"u_star": 0.07}, numerics={"max_jumps": 2}), np.random.default_rng(0))
    beside.join()
    if beside.exitcode != 0:   # the kernels it missed compile at their first call
        print(f"compiling the directly called kernels ended with exit code {beside.exitcode}", file=sys.stderr)
    if _jit.COMPILED:
        print(f"kernels ready in {time.perf_counter() - t:.1f} s; cache {os.environ.get('NUMBA_CACHE_DIR')}")
    else:
        print("numba is missing or NUMBA_DISABLE_JIT is set: the kernels run as plain Python, nothing to compile")
    return 0


def build_parser(extra_commands=()):
    """The parser with the core commands; each of ``extra_commands`` is called with the sub-parsers to add more."""
    parser = _Parser(prog="saltation", description="Saltation of a sphere over a random bed of spheres.")
    sub = parser.add_subparsers(dest="command", parser_class=_Parser)
    sp = sub.add_parser("params", help="print the resolved parameters with units and the derived quantities")
    sp.add_argument("--config", metavar="FILE", help="TOML file of parameters (missing keys take defaults)")
    sp.set_defaults(func=cmd_params)
    sb = sub.add_parser("bed", help="write N random bed sectors as CSV, and draw sector 0")
    sb.add_argument("--config", metavar="FILE", help="TOML file of parameters (default: the defaults)")
    sb.add_argument("--seed", type=seed_argument, default=0, metavar="S", help="random seed (default 0)")
    sb.add_argument("--count", type=integer_argument("--count", 1, MAX_BED_COUNT), default=1, metavar="N",
                    help=f"number of sectors, at most {MAX_BED_COUNT} (default 1)")
    sb.add_argument("--extensions", type=integer_argument("--extensions", 0, 50), default=0, metavar="E",
                    help="extensions of each sector in +x, 10 spheres each (default 0)")
    sb.add_argument("--out", required=True, metavar="FILE", help="CSV file, one row per sphere")
    sb.add_argument("--plot", metavar="FILE", help="PNG: plan and side view of sector 0, exactly as in the CSV")
    sb.set_defaults(func=cmd_bed)
    ss = sub.add_parser("simulate", help="run one saltation trajectory and write its records to a directory")
    ss.add_argument("--config", metavar="FILE", help="TOML file of parameters (default: the defaults)")
    ss.add_argument("--u-star", type=float_argument("--u-star", "m/s"), dest="u_star", metavar="V",
                    help="shear velocity u* [m/s] (overrides the config)")
    ss.add_argument("--jumps", type=integer_argument("--jumps", 1), metavar="N",
                    help="number of jumps after which the run ends (overrides the config)")
    ss.add_argument("--seed", type=seed_argument, default=0, metavar="S", help="random seed (default 0)")
    ss.add_argument("--out", required=True, metavar="DIR",
                    help="output directory: new, empty, or an earlier run's (replaced as a whole)")
    ss.set_defaults(func=cmd_simulate)
    sc = sub.add_parser("compile", help="compile the kernels into the cache now (a first run would wait for it)")
    sc.set_defaults(func=cmd_compile)
    for register in extra_commands:
        register(sub)
    return parser


class _Parser(argparse.ArgumentParser):
    """argparse with one-line errors (no usage block), exit code 2."""

    def error(self, message):
        head, sep, rest = message.partition(": ")
        if head.startswith("argument ") and rest.startswith("`"):   # our types name the option already
            message = rest
        print(f"{self.prog}: error: {message}", file=sys.stderr)
        sys.exit(EXIT_USAGE)


def _one_line(exc) -> str:
    return " ".join(str(exc).split()) or type(exc).__name__


def _check_paths(args) -> None:
    """Options that name an output must name something: ``--out ""`` would write into the working directory."""
    for attr in ("out", "plot"):
        value = getattr(args, attr, None)
        if value is not None and str(value).strip() == "":
            raise UsageError(f"`--{attr}` must name a path (got {value!r})")


def run(argv, parser):
    """Parse and dispatch under the contract of the module docstring; returns the exit code."""
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:   # argparse already printed its one-line usage error, or the help
        return exc.code if isinstance(exc.code, int) else EXIT_USAGE
    except KeyboardInterrupt:
        print("saltation: interrupted (Ctrl-C); nothing was written", file=sys.stderr)
        return EXIT_INTERRUPTED
    if not getattr(args, "func", None):
        parser.print_help()
        return EXIT_OK
    name = f"saltation {args.command}"
    if not hasattr(args, "kept"):
        args.kept = "nothing was written"
    seen = set()

    def show(message, category, filename, lineno, file=None, line=None):
        text = f"{name}: warning: {_one_line(message)}"
        if text not in seen:
            seen.add(text)
            print(text, file=sys.stderr, flush=True)

    try:
        with warnings.catch_warnings():
            warnings.simplefilter("always")
            # a library's deprecation notice is for its callers' developers, not for the user of a command
            warnings.simplefilter("ignore", DeprecationWarning)
            warnings.simplefilter("ignore", PendingDeprecationWarning)
            warnings.showwarning = show
            _check_paths(args)
            return args.func(args)
    except KeyboardInterrupt:
        print(f"\n{name}: interrupted (Ctrl-C); {args.kept}", file=sys.stderr)
        return EXIT_INTERRUPTED
    except BrokenPipeError:   # the reader of stdout went away (`saltation params | head`): not an error of ours
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return EXIT_OK
    except (UsageError, ValueError, TypeError, OSError) as exc:
        print(f"{name}: error: {_one_line(exc)}", file=sys.stderr)
        return EXIT_USAGE
    except Exception as exc:
        if os.environ.get("SALTATION_TRACEBACK"):
            raise
        print(f"{name}: internal error: {type(exc).__name__}: {_one_line(exc)} (a bug; SALTATION_TRACEBACK=1 shows "
              f"the traceback)", file=sys.stderr)
        return EXIT_FAILED


def main(argv=None):
    sys.exit(run(argv, build_parser()))


if __name__ == "__main__":
    main()
