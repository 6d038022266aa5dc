"""Files: the only module of salt_core (besides the CLI) that reads or writes them.

CSV tables (one header line of comma-separated names with units, numbers at full precision), the run directory of
``saltation simulate`` (:func:`write_run`) and the figures (:func:`plot_sector`, the trajectory figure of
:func:`write_run`). Figures are drawn with matplotlib's Agg canvas through :class:`matplotlib.figure.Figure`, so no
pyplot state and no display are involved; matplotlib is imported only when a figure is drawn.

Every error a user can cause (an output path that is a directory, a file where a directory is wanted, no permission)
is a ``ValueError`` subclass, :class:`OutputError`, whose message names the path and the fix; the CLI prints it as
one line.
"""

from __future__ import annotations

import json
import math
import os
import pathlib
from collections.abc import Iterable, Sequence

import numpy as np

from salt_core import layouts as _layouts

__all__ = ["OutputError", "write_csv", "prepare_dir", "plot_sector", "write_run", "JUMP_UNITS", "COLLISION_UNITS",
           "SECTOR_UNITS", "SPHERE_COLUMNS", "RUN_FILES", "column_header", "check_output_file", "check_run_dir",
           "collision_mode_names", "sphere_rows"]


class OutputError(ValueError):
    """An output path that cannot be written (a directory, a file in the way, no permission)."""


def _csv_units(layout) -> dict:
    """Column units of a record layout as they go into CSV headers ("m/s" -> "m_per_s"; "" for pure numbers)."""
    spelled = {"1": "", "m/s": "m_per_s", "rad/s": "rad_per_s"}
    return {n: spelled.get(u, u) for n, u in layout.units.items()}


# Units of the record columns, from their layouts (salt_core.layouts); "" = dimensionless or a count/index/code.
JUMP_UNITS = _csv_units(_layouts.JUMP)
COLLISION_UNITS = _csv_units(_layouts.COLLISION)
SECTOR_UNITS = _csv_units(_layouts.SECTOR)
# integer-valued columns (written without a decimal point)
_JUMP_INTS = ("takeoff_collisions", "sector")
_COLLISION_INTS = ("sector", "sphere", "simultaneous", "mode")
_SECTOR_INTS = ("first_sphere", "n_spheres", "extensions", "collisions", "outcome", "footprint_i", "footprint_j",
                "eddy")
SPHERE_COLUMNS = ("sector", "sphere", "i", "j", "x_m", "y_m", "z_m", "layer")
# the files of a run directory, in the order they are written
RUN_FILES = ("jumps.csv", "collisions.csv", "sectors.csv", "spheres.csv", "params.toml", "summary.json",
             "trajectory.png")

# colours of the figures
_BASE_COLOUR = "#9ecae1"
_EXT_COLOUR = "#fdd0a2"
_BED_EDGE = "#4a4a4a"
_HIT_COLOUR = "#3b3b3b"
_PATH_COLOUR = "#d62728"


def column_header(columns: Sequence[str], units: dict) -> str:
    """Comma-separated header with units appended to the names: ``length`` in m -> ``length_m``."""
    return ",".join(f"{c}_{units[c]}" if units.get(c) else c for c in columns)


# ---------------------------------------------------------------------------------------------------------------
# paths
# ---------------------------------------------------------------------------------------------------------------

def _os_reason(exc: OSError) -> str:
    return exc.strerror or type(exc).__name__


def _ensure_parent(path: pathlib.Path, what: str) -> None:
    parent = path.parent
    try:
        parent.mkdir(parents=True, exist_ok=True)
    except FileExistsError:
        raise OutputError(f"cannot write {what} {str(path)!r}: a parent, {str(parent)!r} or above, is a file, "
                          f"not a directory; choose another path") from None
    except NotADirectoryError:
        raise OutputError(f"cannot write {what} {str(path)!r}: a parent of it is a file, not a directory; "
                          f"choose another path") from None
    except OSError as exc:
        raise OutputError(f"cannot create the directory {str(parent)!r} for {what} {str(path)!r}: "
                          f"{_os_reason(exc)}") from None


def _check_file_target(path, what: str) -> pathlib.Path:
    path = pathlib.Path(path)
    if str(path) in ("", "."):
        raise OutputError(f"the {what} path must name a file (got {str(path)!r})")
    if path.is_dir():
        raise OutputError(f"cannot write {what} {str(path)!r}: it is a directory; give a file name")
    _ensure_parent(path, what)
    return path


def _replace_file(path: pathlib.Path, what: str, write) -> pathlib.Path:
    """Write a file through a temporary one beside it, renamed into place: a reader (or a run interrupted while
    writing) sees either the old file or the complete new one. ``write(tmp_path)`` writes the content."""
    import tempfile
    if path.is_dir():
        raise OutputError(f"cannot write {what} {str(path)!r}: it is a directory; give a file name")
    try:
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    except OSError as exc:
        raise OutputError(f"cannot write {what} {str(path)!r}: {_os_reason(exc)}") from None
    os.close(fd)
    try:
        write(pathlib.Path(tmp))
        os.chmod(tmp, 0o644)
        os.replace(tmp, path)
    except OSError as exc:
        raise OutputError(f"cannot write {what} {str(path)!r}: {_os_reason(exc)}") from None
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)
    return path


def write_atomically(path, data, what: str = "file") -> pathlib.Path:
    """Write ``data`` (text, as UTF-8, or bytes) to ``path`` through a temporary file beside it (unique to this
    process and thread), renamed into place: a reader, or a run killed while writing, sees the old file or the whole
    new one. The project's one atomic writer; :class:`OutputError` names ``what`` and the path."""
    def write(tmp: pathlib.Path) -> None:
        if isinstance(data, (bytes, bytearray)):
            tmp.write_bytes(data)
        else:
            tmp.write_text(data, encoding="utf-8")
    return _replace_file(pathlib.Path(path), what, write)


def check_output_file(path, what: str = "output file") -> pathlib.Path:
    """Check, before any computation, that ``path`` can be written as a file: it names a file, is no directory,
    and its nearest existing parent is a writable directory. Nothing is created. Raises :class:`OutputError`."""
    raw = os.fspath(path)
    path = pathlib.Path(path)
    if str(raw).strip() in ("", "."):
        raise OutputError(f"the {what} path must name a file (got {raw!r})")
    if path.is_dir():
        raise OutputError(f"cannot write {what} {str(path)!r}: it is a directory; give a file name")
    _check_ancestor(path, what)
    return path


def _check_ancestor(path: pathlib.Path, what: str) -> None:
    parent = path.absolute().parent
    while not parent.exists():
        parent = parent.parent
    if not parent.is_dir():
        raise OutputError(f"cannot write {what} {str(path)!r}: a parent, {str(parent)!r}, is a file, not a "
                          f"directory; choose another path")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise OutputError(f"cannot write {what} {str(path)!r}: the directory {str(parent)!r} is not writable; "
                          f"choose another path")


def _open_for_writing(path: pathlib.Path, what: str, mode="w"):
    try:
        if "b" in mode:
            return open(path, mode)
        return open(path, mode, encoding="utf-8", newline="\n")
    except IsADirectoryError:
        raise OutputError(f"cannot write {what} {str(path)!r}: it is a directory; give a file name") from None
    except OSError as exc:
        raise OutputError(f"cannot write {what} {str(path)!r}: {_os_reason(exc)}") from None


def prepare_dir(path) -> pathlib.Path:
    """Create the directory ``path`` with its parents (``mkdir -p``) and return it as a :class:`pathlib.Path`.

    Raises
    ------
    OutputError
        If ``path`` (or a parent) exists as a file, or the directory cannot be created.
    """
    path = pathlib.Path(path)
    if path.exists() and not path.is_dir():
        raise OutputError(f"output directory {str(path)!r} exists as a file; choose another path or remove it")
    try:
        path.mkdir(parents=True, exist_ok=True)
    except (FileExistsError, NotADirectoryError):
        raise OutputError(f"cannot create output directory {str(path)!r}: a parent of it is a file, "
                          f"not a directory; choose another path") from None
    except OSError as exc:
        raise OutputError(f"cannot create output directory {str(path)!r}: {_os_reason(exc)}") from None
    if not os.access(path, os.W_OK | os.X_OK):
        raise OutputError(f"output directory {str(path)!r} is not writable; choose another path")
    return path


# ---------------------------------------------------------------------------------------------------------------
# CSV
# ---------------------------------------------------------------------------------------------------------------

def _fmt_float(v) -> str:
    return "%.17g" % float(v)


def _fmt_int(v) -> str:
    if isinstance(v, (int, np.integer)) and not isinstance(v, (bool, np.bool_)):
        return str(int(v))
    f = float(v)
    if math.isfinite(f) and f == int(f):
        return str(int(f))
    return _fmt_float(f)   # a non-integer in an int column is written as it is, never silently truncated


def write_csv(path, header: str, rows, int_columns: int | Iterable[int] = 0,
              name_columns: dict | None = None) -> pathlib.Path:
    """Write a table as CSV: one header line, then one line per row.

    Parameters
    ----------
    path : str or path-like
        Output file; its parent directories are created.
    header : str
        Comma-separated column names (with units in the names, e.g. ``x_m``), written as the first line.
    rows : iterable of sequences, or ndarray of shape (n, m)
        The values; every row must have as many values as the header has names.
    int_columns : int or iterable of int
        An int ``k``: the first ``k`` columns are integers. An iterable: the indices of the integer columns.
        Integers are written without a decimal point; all other values as ``%.17g`` (exact round trip of a
        float64).
    name_columns : dict, optional
        {column index: {code: name}}: these columns hold integer codes, written as their names.

    Returns
    -------
    pathlib.Path
        The path written.

    Raises
    ------
    OutputError
        If ``path`` is a directory, a parent is a file, or the file cannot be written.
    ValueError
        If a row does not have as many values as the header has names.
    """
    path = _check_file_target(path, "CSV file")
    names = header.split(",")
    n_col = len(names)
    if isinstance(int_columns, (int, np.integer)) and not isinstance(int_columns, bool):
        if not 0 <= int_columns <= n_col:
            raise ValueError(f"`int_columns` must be in [0, {n_col}] for {n_col} columns (got {int_columns})")
        int_set = set(range(int(int_columns)))
    else:
        int_set = {int(i) for i in int_columns}
        bad = [i for i in int_set if not 0 <= i < n_col]
        if bad:
            raise ValueError(f"`int_columns` indices must be in [0, {n_col - 1}] (got {sorted(bad)})")
    fmts = [_fmt_int if k in int_set else _fmt_float for k in range(n_col)]
    for k, names_of in (name_columns or {}).items():
        fmts[k] = _fmt_name(names_of)
    lines = [header]
    for r, row in enumerate(rows):
        if len(row) != n_col:
            raise ValueError(f"row {r} of {str(path)!r} has {len(row)} values, the header {n_col} names")
        lines.append(",".join(f(v) for f, v in zip(fmts, row)))
    text = "\n".join(lines) + "\n"

    def write(tmp):
        with _open_for_writing(tmp, "CSV file") as fh:
            fh.write(text)
    return _replace_file(path, "CSV file", write)


def _fmt_name(names_of):
    def fmt(v):
        code = int(v) if math.isfinite(float(v)) else None
        return names_of.get(code, _fmt_int(v))   # an unknown code is written as the number, never dropped
    return fmt


def _write_records(path, array, columns, units, int_names, names=None):
    array = np.asarray(array, dtype=float).reshape(-1, len(columns))
    ints = [k for k, c in enumerate(columns) if c in int_names]
    name_columns = {columns.index(c): m for c, m in (names or {}).items()}
    return write_csv(path, column_header(columns, units), array, int_columns=ints, name_columns=name_columns)


# ---------------------------------------------------------------------------------------------------------------
# figures
# ---------------------------------------------------------------------------------------------------------------

def _new_figure(width, height):
    from matplotlib.figure import Figure
    return Figure(figsize=(width, height), dpi=110, layout="constrained")


def _save_figure(fig, path, what):
    path = _check_file_target(path, what)
    return _replace_file(path, what, lambda tmp: fig.savefig(tmp, format="png"))


def _circles(ax, xy_mm, diameter_mm, facecolors, edgecolor=_BED_EDGE, linewidth=0.6, zorder=1):
    """Circles of one diameter [mm] at the points ``xy_mm`` (n, 2) in data units."""
    from matplotlib.collections import EllipseCollection
    if len(xy_mm) == 0:
        return None
    d = np.full(len(xy_mm), diameter_mm)
    coll = EllipseCollection(d, d, np.zeros(len(xy_mm)), units="xy", offsets=xy_mm,
                             offset_transform=ax.transData, facecolors=facecolors, edgecolors=edgecolor,
                             linewidths=linewidth, zorder=zorder)
    ax.add_collection(coll)
    return coll


def _legend(ax, patches, **kw):
    """Legend of the labelled lines of ``ax`` plus proxy patches [(facecolour, label)] for circle collections."""
    from matplotlib.patches import Patch
    handles, labels = ax.get_legend_handles_labels()
    for colour, label in patches:
        handles.append(Patch(facecolor=colour, edgecolor=_BED_EDGE, linewidth=0.6))
        labels.append(label)
    if handles:
        ax.legend(handles, labels, framealpha=0.85, **kw)


def _limits(ax, x_mm, y_mm, pad_mm):
    if len(x_mm):
        ax.set_xlim(float(np.min(x_mm)) - pad_mm, float(np.max(x_mm)) + pad_mm)
    if len(y_mm):
        ax.set_ylim(float(np.min(y_mm)) - pad_mm, float(np.max(y_mm)) + pad_mm)


def plot_sector(path, sector, params, n_base: int) -> pathlib.Path:
    """Draw a bed sector in plan (x–z) and side (x–y) view, like the paper's Figs. 2 and 3.

    Parameters
    ----------
    path : str or path-like
        PNG file to write (parents created).
    sector : salt_core.bed.Sector
        The sector, possibly extended.
    params : salt_core.params.SaltationParams
        For d_s (bed-zone bounds) and the title.
    n_base : int
        Spheres with index < ``n_base`` belong to the base sector, the others to its extensions.

    Returns
    -------
    pathlib.Path
    """
    from salt_core import bed as _bed
    if not isinstance(sector, _bed.Sector):
        raise TypeError(f"`sector` must be a salt_core.bed.Sector (got {type(sector).__name__})")
    n = sector.n_spheres
    if isinstance(n_base, bool) or not isinstance(n_base, (int, np.integer)) or not 0 <= n_base <= n:
        raise ValueError(f"`n_base` must be an integer in [0, {n}] for a sector of {n} spheres (got {n_base!r})")
    mm = 1e3
    c = np.asarray(sector.centres) * mm
    d_mm = sector.d_b * mm
    base = np.arange(n) < n_base
    colours = np.where(base, _BASE_COLOUR, _EXT_COLOUR)
    d_s = params.particle.diameter
    y0_half = params.bed.y0_half_range_rel * params.bed.diameter
    paper_low, paper_high = _bed.paper_bed_zone(d_s, sector.d_b)
    _, zone_high = _bed.bed_zone(d_s, sector.d_b, sector.sigma, y0_half)

    fig = _new_figure(9.5, 8.0)
    ax_plan, ax_side = fig.subplots(2, 1, gridspec_kw=dict(height_ratios=[1.6, 1.0]))

    # plan view x–z
    _circles(ax_plan, c[:, [0, 2]][base], d_mm, _BASE_COLOUR)
    _circles(ax_plan, c[:, [0, 2]][~base], d_mm, _EXT_COLOUR)
    for k in range(n):
        ax_plan.annotate(str(k), (c[k, 0], c[k, 2]), ha="center", va="center", fontsize=6, color="#333333")
    ax_plan.plot([sector.centre_x * mm], [sector.centre_z * mm], marker="x", color=_PATH_COLOUR, ms=9, mew=2,
                 ls="none", label="sector centre (anticipated collision point)", zorder=5)
    ax_plan.plot([sector.origin_x * mm], [sector.origin_z * mm], marker="+", color="k", ms=8, ls="none",
                 label="lattice site (0, 0)", zorder=5)
    _limits(ax_plan, c[:, 0], c[:, 2], 0.8 * d_mm)
    ax_plan.set_aspect("equal", adjustable="box")
    ax_plan.set_xlabel("x (streamwise) [mm]")
    ax_plan.set_ylabel("z (lateral) [mm]")
    ax_plan.set_title("plan view", fontsize=9)
    _legend(ax_plan, [(_BASE_COLOUR, f"base sector ({int(base.sum())} spheres)")]
            + ([(_EXT_COLOUR, f"extension ({int((~base).sum())} spheres)")] if (~base).any() else []),
            loc="upper left", bbox_to_anchor=(1.02, 1.0), fontsize=7)

    # side view x–y
    order = np.argsort(c[:, 2])  # far spheres (small z) first, so near ones are drawn on top
    _circles(ax_side, c[order][:, [0, 1]], d_mm, colours[order], linewidth=0.5)
    x_lo = float(c[:, 0].min()) - d_mm if n else -d_mm
    x_hi = float(c[:, 0].max()) + d_mm if n else d_mm
    lines = [(sector.y0, "--", "k", "sector level y0"),
             (paper_low, ":", "#1f77b4", "paper bed zone, bottom"),
             (paper_high, ":", "#1f77b4", "paper bed zone, top"),
             (zone_high, "-.", "#2ca02c", "raised bed-zone top (used)")]
    for y, ls, col, label in lines:
        ax_side.hlines(y * mm, x_lo, x_hi, linestyles=ls, colors=col, linewidth=1.0,
                       label=f"{label}, y = {y * mm:.2f} mm", zorder=3)
    ax_side.set_xlim(x_lo, x_hi)
    ys = np.array([paper_low, paper_high, zone_high]) * mm
    ax_side.set_ylim(min(ys.min(), (c[:, 1].min() if n else 0.0) - d_mm) - 0.3 * d_mm,
                     max(ys.max(), (c[:, 1].max() if n else 0.0) + d_mm) + 0.3 * d_mm)
    ax_side.set_aspect("equal", adjustable="box")
    ax_side.set_xlabel("x (streamwise) [mm]")
    ax_side.set_ylabel("y (vertical) [mm]")
    ax_side.set_title("side view (bed-zone bounds for the particle centre)", fontsize=9)
    _legend(ax_side, [], loc="upper left", bbox_to_anchor=(1.02, 1.0), fontsize=7)

    fig.suptitle(f"{sector.kind_name} bed sector: d_b = {sector.d_b * mm:g} mm, sigma = {sector.sigma * mm:.3g} mm, "
                 f"rotation {math.degrees(sector.theta):.1f} deg, {n} spheres "
                 f"({sector.extensions} extension{'' if sector.extensions == 1 else 's'})",
                 fontsize=9)
    return _save_figure(fig, path, "figure")


def _collision_sphere_rows(run) -> np.ndarray:
    """Row indices into ``run.spheres`` of the spheres hit in collisions (sorted, unique, in range)."""
    from salt_core.saltation import COLLISION_COLUMNS, SECTOR_COLUMNS
    coll = np.asarray(run.collisions).reshape(-1, len(COLLISION_COLUMNS))
    sects = np.asarray(run.sectors).reshape(-1, len(SECTOR_COLUMNS))
    if len(coll) == 0 or len(sects) == 0:
        return np.zeros(0, dtype=np.int64)
    s = coll[:, COLLISION_COLUMNS.index("sector")].astype(np.int64)
    k = coll[:, COLLISION_COLUMNS.index("sphere")].astype(np.int64)
    ok = (s >= 0) & (s < len(sects)) & (k >= 0)
    rows = sects[s[ok], SECTOR_COLUMNS.index("first_sphere")].astype(np.int64) + k[ok]
    rows = rows[(rows >= 0) & (rows < len(run.spheres))]
    return np.unique(rows)


def _plot_trajectory(path, run):
    """Side view (x–y) over plan view (x–z) of the path over the bed spheres of all sectors (paper's Fig. 4)."""
    params = run.params
    mm = 1e3
    sph = np.asarray(run.spheres, dtype=float).reshape(-1, _layouts.N_SPH)
    pth = np.asarray(run.path, dtype=float).reshape(-1, 4)
    d_mm = params.bed.diameter * mm
    pad = max(d_mm, params.particle.diameter * mm)
    hit = np.zeros(len(sph), dtype=bool)
    hit[_collision_sphere_rows(run)] = True
    xs = np.concatenate([sph[:, 3], pth[:, 1]]) * mm
    x_lim = (float(xs.min()) - pad, float(xs.max()) + pad) if len(xs) else (-pad, pad)
    span_x = x_lim[1] - x_lim[0]
    panels = []   # (sphere column, path column, label, y limits, equal aspect)
    for col, pcol, label in ((4, 2, "y (vertical) [mm]"), (5, 3, "z (lateral) [mm]")):
        ys = np.concatenate([sph[:, col], pth[:, pcol]]) * mm
        y_lim = (float(ys.min()) - pad, float(ys.max()) + pad) if len(ys) else (-pad, pad)
        equal = span_x / (y_lim[1] - y_lim[0]) <= 25.0   # equal aspect where the panel stays readable
        panels.append((col, pcol, label if equal else label + " (stretched)", y_lim, equal))
    width = 10.0
    heights = [min(4.0, max(1.4, 8.6 * (p[3][1] - p[3][0]) / span_x)) if p[4] else 2.2 for p in panels]
    fig = _new_figure(width, sum(heights) + 1.4)
    axes = fig.subplots(2, 1, gridspec_kw=dict(height_ratios=heights))
    for ax, (col, pcol, label, y_lim, equal), title in zip(
            axes, panels, ("side view; dark spheres took part in collisions", "plan view")):
        if len(sph):
            # side view: far spheres (small z) first, near ones on top; plan view: lowest first
            order = np.argsort(sph[:, 5] if col == 4 else sph[:, 4], kind="stable")
            face = np.where(hit[order], _HIT_COLOUR, "#e6e6e6")
            _circles(ax, sph[order][:, [3, col]] * mm, d_mm, face, linewidth=0.3)
        if len(pth):
            ax.plot(pth[:, 1] * mm, pth[:, pcol] * mm, color=_PATH_COLOUR, lw=0.9, zorder=4,
                    label="particle centre")
            ax.plot([pth[0, 1] * mm], [pth[0, pcol] * mm], "o", color=_PATH_COLOUR, ms=3, zorder=5,
                    label="start of the recorded path")
            from matplotlib.patches import Circle
            ax.add_patch(Circle((pth[-1, 1] * mm, pth[-1, pcol] * mm), 0.5 * params.particle.diameter * mm,
                                fill=False, edgecolor=_PATH_COLOUR, linewidth=1.0, zorder=5,
                                label="particle at the end"))
        if not len(sph) and not len(pth):
            ax.text(0.5, 0.5, "no path and no bed spheres recorded", ha="center", va="center",
                    transform=ax.transAxes)
        ax.set_xlim(*x_lim)
        ax.set_ylim(*y_lim)
        if equal:
            ax.set_aspect("equal", adjustable="box")
        ax.set_ylabel(label)
        ax.set_xlabel("x (streamwise) [mm]")
        ax.set_title(title, fontsize=9)
    if len(pth):
        axes[0].legend(loc="upper right", fontsize=7, framealpha=0.85)
    fig.suptitle(f"saltation trajectory, u* = {params.flow.u_star:g} m/s: {run.status}, {len(run.jumps)} jumps, "
                 f"{len(run.collisions)} collisions, t_end = {run.t_end:.3g} s", fontsize=10)
    return _save_figure(fig, path, "figure")


# ---------------------------------------------------------------------------------------------------------------
# run directory
# ---------------------------------------------------------------------------------------------------------------

def _jsonable(obj):
    """Plain JSON values: numpy scalars and arrays to Python, non-finite floats to None (strict JSON)."""
    if isinstance(obj, dict):
        return {str(k): _jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return [_jsonable(v) for v in obj.tolist()]
    if isinstance(obj, (bool, np.bool_)):
        return bool(obj)
    if isinstance(obj, (int, np.integer)):
        return int(obj)
    if isinstance(obj, (float, np.floating)):
        f = float(obj)
        return f if math.isfinite(f) else None
    if obj is None or isinstance(obj, str):
        return obj
    return str(obj)


def _package_version() -> str:
    from importlib.metadata import PackageNotFoundError, version
    try:
        return version("saltation")
    except PackageNotFoundError:
        return "unknown"


def collision_mode_names() -> dict[int, str]:
    """{code: name} of the ``mode`` column of collisions: the particle's motion just before the collision."""
    return dict(enumerate(_layouts.MODE_NAMES))


def sphere_rows(run) -> np.ndarray:
    """The rows of ``spheres.csv``: ``run.spheres`` (sector, i, j, x, y, z, layer) with the sphere's index within
    its sector inserted as the second column (the ``sphere`` of collisions.csv)."""
    sph = np.asarray(run.spheres, dtype=float).reshape(-1, _layouts.N_SPH)
    index = np.zeros(len(sph))
    counts: dict[int, int] = {}
    for r, s in enumerate(sph[:, 0].astype(np.int64).tolist()):
        index[r] = counts.get(s, 0)
        counts[s] = index[r] + 1
    return np.column_stack([sph[:, :1], index, sph[:, 1:]])


def _is_run_dir(path: pathlib.Path) -> bool:
    """True for a directory that holds nothing but the files of a run (so replacing it loses nothing else)."""
    return all(entry.name in RUN_FILES and entry.is_file() for entry in path.iterdir())


def check_run_dir(path) -> pathlib.Path:
    """Check, before any computation, that ``path`` can receive a run directory; nothing is created.

    Allowed: a path that does not exist yet (below a writable directory), an empty directory, or the directory
    of an earlier run (only :data:`RUN_FILES` in it), which the new run replaces as a whole.

    Raises
    ------
    OutputError
        For an empty path, the working directory or one above it, a file, a directory that holds other files, or
        no permission.
    """
    if str(os.fspath(path)).strip() == "":
        raise OutputError(f"the output directory must be named (got {os.fspath(path)!r})")
    path = pathlib.Path(path)
    absolute = path.absolute()
    try:
        cwd = pathlib.Path.cwd().resolve()
        if absolute.resolve() == cwd or absolute.resolve() in cwd.parents:
            raise OutputError(f"output directory {str(path)!r} is the working directory or one above it; name a "
                              f"new directory for the run")
    except FileNotFoundError:   # the working directory was removed
        pass
    if path.exists() and not path.is_dir():
        raise OutputError(f"output directory {str(path)!r} exists as a file; choose another path or remove it")
    if path.is_dir():
        try:
            if not _is_run_dir(path):
                others = sorted(e.name for e in path.iterdir() if e.name not in RUN_FILES)
                raise OutputError(f"output directory {str(path)!r} holds files that are not a run's (e.g. "
                                  f"{(others or ['a sub-directory'])[0]!r}); choose a new directory or empty it")
        except PermissionError:
            raise OutputError(f"output directory {str(path)!r} is not readable; choose another path") from None
    _check_ancestor(path, "the output directory")
    return path


def write_run(out_dir, run, *, seed_entropy, wall_time: float, params_toml: str) -> dict[str, pathlib.Path]:
    """Write the records of one trajectory as a directory, atomically.

    Files (:data:`RUN_FILES`, described in ``docs/outputs.md``): ``jumps.csv``, ``collisions.csv``, ``sectors.csv``
    (columns of :data:`salt_core.saltation.JUMP_COLUMNS`, ``COLLISION_COLUMNS``, ``SECTOR_COLUMNS`` with units in
    the names; the codes of ``outcome`` and ``mode`` written as names), ``spheres.csv`` (:data:`SPHERE_COLUMNS`),
    ``params.toml`` (``params_toml`` as given), ``summary.json`` (parameters, derived quantities, seed entropy as a
    string, package version, status, counters, times, the statistics of :func:`salt_core.analysis.summarize`) and
    ``trajectory.png`` (side and plan view of the path over the bed spheres; spheres hit are dark).

    The files are written into a temporary directory beside ``out_dir``, which then replaces ``out_dir`` (an
    earlier run's directory, see :func:`check_run_dir`) by renaming: a failure or an interrupt leaves either the
    old or the new complete set.

    Parameters
    ----------
    out_dir : str or path-like
        Directory (created with its parents if missing).
    run : salt_core.saltation.Trajectory
    seed_entropy : int or None
        ``numpy.random.SeedSequence.entropy`` of the run (stored as a decimal string: it may exceed 64 bits).
    wall_time : float
        Wall-clock time of the simulation [s].
    params_toml : str
        The parameters as TOML text (``salt_core.params.dumps_toml``).

    Returns
    -------
    dict
        File kind -> path written (inside ``out_dir``).
    """
    import shutil
    import tempfile

    if run.params is None:
        raise ValueError("`run.params` must be the SaltationParams of the run (got None): the summary and the "
                         "figure need them; salt_core.saltation.simulate sets them")
    out = check_run_dir(out_dir)
    _ensure_parent(out.absolute(), "the output directory")
    try:
        tmp = pathlib.Path(tempfile.mkdtemp(dir=out.absolute().parent, prefix=f".{out.name}.", suffix=".tmp"))
    except OSError as exc:
        raise OutputError(f"cannot create output directory {str(out)!r}: {_os_reason(exc)}") from None
    try:
        names = _write_run_files(tmp, run, seed_entropy=seed_entropy, wall_time=wall_time, params_toml=params_toml)
        os.chmod(tmp, 0o755)
        old = None
        if out.is_dir():
            old = pathlib.Path(tempfile.mkdtemp(dir=out.absolute().parent, prefix=f".{out.name}.", suffix=".old"))
            os.replace(out, old)
        try:
            os.replace(tmp, out)
        except OSError:
            if old is not None:
                os.replace(old, out)
            raise
        if old is not None:
            shutil.rmtree(old, ignore_errors=True)
    except OSError as exc:
        raise OutputError(f"cannot write output directory {str(out)!r}: {_os_reason(exc)}") from None
    finally:
        if tmp.exists():
            shutil.rmtree(tmp, ignore_errors=True)
    return {kind: out / name for kind, name in names.items()}


def _write_run_files(out, run, *, seed_entropy, wall_time, params_toml) -> dict[str, str]:
    from salt_core import analysis
    from salt_core.saltation import COLLISION_COLUMNS, ENTRY_OUTCOMES, JUMP_COLUMNS, SECTOR_COLUMNS

    modes = collision_mode_names()
    names = dict(zip(("jumps", "collisions", "sectors", "spheres", "params", "summary", "figure"), RUN_FILES))
    _write_records(out / names["jumps"], run.jumps, JUMP_COLUMNS, JUMP_UNITS, _JUMP_INTS)
    _write_records(out / names["collisions"], run.collisions, COLLISION_COLUMNS, COLLISION_UNITS, _COLLISION_INTS,
                   names={"mode": modes})
    _write_records(out / names["sectors"], run.sectors, SECTOR_COLUMNS, SECTOR_UNITS, _SECTOR_INTS,
                   names={"outcome": ENTRY_OUTCOMES})
    write_csv(out / names["spheres"], ",".join(SPHERE_COLUMNS), sphere_rows(run), int_columns=(0, 1, 2, 3, 7))
    with _open_for_writing(out / names["params"], "parameter file") as fh:
        fh.write(params_toml)

    p = run.params
    summary = {
        "package": "saltation",
        "version": _package_version(),
        "status": run.status,
        "message": run.message,
        "seed_entropy": None if seed_entropy is None else str(seed_entropy),
        "t_end_s": run.t_end,
        "wall_time_s": wall_time,
        "counters": dict(run.counters),
        "params": p.to_dict(),
        "derived": {name: {"value": v, "unit": u, "doc": doc} for name, (v, u, doc) in p.derived().items()},
        "statistics": analysis.summarize(run),
        "files": dict(names),
        "names": {"sectors.csv outcome": list(ENTRY_OUTCOMES.values()),
                  "collisions.csv mode": list(modes.values())},
    }
    text = json.dumps(_jsonable(summary), indent=2, allow_nan=False) + "\n"
    with _open_for_writing(out / names["summary"], "summary") as fh:
        fh.write(text)
    _plot_trajectory(out / names["figure"], run)
    return names
