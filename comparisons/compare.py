"""``saltation compare DIR``: salt_core against YADE, as tables and checks printed in plain text.

DIR is one of two kinds:

- a **report directory** (``saltation report --out DIR``: it holds ``sections/``): the DEM parts it finished
  (rebound, sequences, sticking, speed) are read back from DIR/sections/<key>.json, which hold every table and check
  as the report wrote them, and printed without rerunning anything;
- a **YADE run directory** (``saltation yade-export --out DIR`` then ``saltation yade-run DIR``: it holds
  ``scenes.json`` and ``results.json``): salt_core runs the same entries on exactly the exported spheres and
  :mod:`comparisons.yade_dir` sets them against the YADE results with the report's analysis (rebound, sequences,
  sticking agreement); the sections are written as a report directory to ``--out`` (default DIR/compare) and
  printed.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

from comparisons.sections import needed_clause

__all__ = ["DEM_PARTS", "read_sections", "format_table", "format_section", "register", "compare_command"]

#: The parts whose tables set salt_core against YADE (or time them side by side).
DEM_PARTS = ("rebound", "sequences", "sticking", "speed")


def read_sections(out: Path, keys=DEM_PARTS) -> list:
    """The finished sections (passed or failed) of ``keys`` in report directory ``out``, in that order.

    Raises ValueError (one line) when ``out`` is no report directory or holds none of them."""
    from comparisons.report import FINISHED_STATES, section_from_dict

    out = Path(out)
    if not out.is_dir():
        raise ValueError(f"`DIR` must be a report directory (got {str(out)!r}, which "
                         f"{'is a file' if out.exists() else 'does not exist'}), or a yade-run directory")
    sections_dir = out / "sections"
    found = []
    for key in keys:
        path = sections_dir / f"{key}.json"
        if not path.is_file():
            continue
        try:
            data = json.loads(path.read_text(encoding="utf-8"))
            section = section_from_dict(data, sections_dir)
        except (OSError, ValueError, KeyError, TypeError) as exc:
            raise ValueError(f"{str(path)!r} cannot be read as a report section ({type(exc).__name__}: {exc})") \
                from None
        if data.get("state") in FINISHED_STATES:
            found.append((section, data.get("state"), data.get("wall_time")))
    if not found and not sections_dir.is_dir():
        raise ValueError(f"`DIR` {str(out)!r} holds no finished part among {', '.join(keys)} and is no yade-run "
                         f"directory either (neither sections/ nor scenes.json); give the --out of `saltation "
                         f"report` or of `saltation yade-export`")
    if not found:
        raise ValueError(f"`DIR` {str(out)!r} holds no finished part among {', '.join(keys)} (no "
                         f"sections/<part>.json of a part that ran to its end); run `saltation report --out "
                         f"{out}` first")
    return found


def format_table(table) -> str:
    """A report Table as aligned plain text: title, columns, rows, caption."""
    cells = [[str(c) for c in table.columns]] + [[str(c) for c in row] for row in table.rows]
    width = [max(len(r[k]) if k < len(r) else 0 for r in cells) for k in range(len(cells[0]))]
    lines = [table.title, "  ".join(c.ljust(w) for c, w in zip(cells[0], width)),
             "  ".join("-" * w for w in width)]
    lines += ["  ".join(c.ljust(w) for c, w in zip(row, width)) for row in cells[1:]]
    if table.caption:
        lines.append(table.caption)
    return "\n".join(lines)


def format_section(section, state: str, wall_time) -> str:
    """A section's checks and tables as plain text."""
    wall = f", {wall_time:.1f} s" if isinstance(wall_time, (int, float)) else ""
    lines = [f"== {section.title} [{section.key}: {state}{wall}]"]
    for c in section.checks:
        lines.append(f"{c.verdict.upper()}  {c.name}: {c.value} (tolerance: {c.tolerance})")
        if c.passed is None:
            lines.append(f"      {needed_clause(c)}")
    for t in section.tables:
        lines += ["", format_table(t)]
    return "\n".join(lines)


def register(subparsers) -> None:
    """Add ``compare`` to an argparse sub-parser collection (see comparisons.cli)."""
    p = subparsers.add_parser(
        "compare", help="salt_core against YADE: a finished report's tables, or a yade-run directory's results",
        description="DIR a report directory: read its DEM parts (rebound, sequences, sticking, speed) back from "
                    "DIR/sections/ and print their checks and tables (runs nothing). DIR a yade-run directory "
                    "(scenes.json, results.json): run salt_core on the exported spheres of the same entries, set "
                    "it against the YADE results (rebound, sequences, sticking), write the sections to --out and "
                    "print them.")
    p.add_argument("dir", metavar="DIR", help="a report directory (saltation report --out DIR) or a yade-run "
                                              "directory (saltation yade-export --out DIR; saltation yade-run DIR)")
    p.add_argument("--out", default=None, metavar="OUT",
                   help="yade-run directory only: where the comparison is written (default DIR/compare)")
    p.add_argument("--parts", type=_parts_argument, default=DEM_PARTS, metavar="LIST",
                   help=f"comma-separated parts to print (default {','.join(DEM_PARTS)})")
    p.set_defaults(func=compare_command)


def _parts_argument(text):
    import argparse

    names = [t.strip() for t in text.split(",") if t.strip()]
    if not names or any(n not in DEM_PARTS for n in names):
        raise argparse.ArgumentTypeError(f"`--parts` must be a comma-separated list of {', '.join(DEM_PARTS)} "
                                         f"(got {text!r})")
    return tuple(k for k in DEM_PARTS if k in names)


def compare_command(args) -> int:
    from comparisons import yade_dir

    d = Path(args.dir)
    if yade_dir.is_export_dir(d):
        return _compare_export(d, args)
    if args.out is not None:
        raise ValueError(f"`--out` is for a yade-run directory; {str(d)!r} is none (no scenes.json)")
    found = read_sections(d, args.parts)
    print("\n\n".join(format_section(*f) for f in found))
    missing = [k for k in args.parts if k not in {s.key for s, _, _ in found}]
    if missing:
        print(f"saltation compare: not in {args.dir}: {', '.join(missing)}", file=sys.stderr)
    return 0


def _compare_export(d: Path, args) -> int:
    """``compare`` on a yade-run directory: write the comparison to --out (default DIR/compare), print it."""
    from comparisons import yade_dir

    out = Path(args.out) if args.out is not None else d / "compare"
    if out.exists() and not out.is_dir():
        raise ValueError(f"`--out` must be a directory (got {str(out)!r}, which is a file)")
    parts = yade_dir.compare_export(d, out)
    shown = [p for p in parts if p.key in args.parts]
    print("\n\n".join(format_section(p.section, p.state, p.wall_time) for p in shown))
    checks = [c for p in parts for c in p.section.checks]
    counts = {v: sum(c.verdict == v for c in checks) for v in ("pass", "fail", "undecided")}
    print(f"\nsaltation compare: wrote {out / 'index.html'} and {out / 'sections'}; of {len(checks)} checks "
          f"{counts['pass']} pass, {counts['fail']} fail, {counts['undecided']} undecided"
          + (" (too few entries to tell; each says how many would decide it)" if counts["undecided"] else ""))
    return 0
