"""The report as one self-contained HTML page: inline CSS, PNG figures as base64 data URIs, no scripts, no links out.

Order of the page: a header with the overall status and a table of every check of every part (none hidden), then one
section per part (summary, figures, tables, checks, parameters, seeds, timings, and an error box when it failed), then
the versions of everything that ran and the timings. All text from the parts is escaped.
"""

from __future__ import annotations

import base64
import numbers
from html import escape

from .sections import checks_text, needed_text

__all__ = ["render", "cell_text", "PNG_MAGIC"]

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"

CSS = """
body { font-family: system-ui, -apple-system, "Segoe UI", sans-serif; max-width: 72rem; margin: 0 auto;
       padding: 1rem 2rem 3rem; color: #1f2328; line-height: 1.45; }
h1 { margin-bottom: 0.2rem; }
h2 { border-bottom: 1px solid #d0d7de; padding-bottom: 0.2rem; margin-top: 2.5rem; }
table { border-collapse: collapse; margin: 0.6rem 0 1rem; font-size: 0.92rem; }
th, td { border: 1px solid #d0d7de; padding: 0.25rem 0.55rem; text-align: left; vertical-align: top; }
th { background: #f6f8fa; }
caption { caption-side: top; text-align: left; font-weight: 600; padding-bottom: 0.2rem; }
td.num { text-align: right; font-variant-numeric: tabular-nums; }
.verdict { font-weight: 700; white-space: nowrap; }
tr.pass .verdict, .badge.pass { color: #116329; background: #dafbe1; }
tr.fail .verdict, .badge.fail { color: #a40e26; background: #ffebe9; }
.badge { display: inline-block; padding: 0.05rem 0.5rem; border-radius: 0.7rem; font-size: 0.8em;
         font-weight: 700; vertical-align: middle; }
.badge.pending { color: #57606a; background: #eaeef2; }
tr.undecided .verdict, .badge.undecided, .status.undecided { color: #7d4e00; background: #fff8c5; }
.status { font-size: 1.25rem; font-weight: 700; padding: 0.5rem 0.9rem; border-radius: 0.4rem; }
.status.pass { color: #116329; background: #dafbe1; }
.status.fail { color: #a40e26; background: #ffebe9; }
.status.pending { color: #57606a; background: #eaeef2; }
.error { border: 2px solid #cf222e; background: #fff5f5; padding: 0.6rem 0.9rem; border-radius: 0.3rem; }
.error pre { white-space: pre-wrap; word-break: break-word; margin: 0.3rem 0 0; font-size: 0.85rem; }
.note { color: #57606a; }
figure { margin: 1rem 0; }
figure img { max-width: 100%; height: auto; border: 1px solid #d0d7de; }
figcaption { font-size: 0.9rem; color: #424a53; max-width: 60rem; }
p.caption { font-size: 0.9rem; color: #424a53; margin-top: -0.6rem; }
"""

_STATE_BADGE = {"passed": ("pass", "PASS"), "failed": ("fail", "FAIL"), "undecided": ("undecided", "UNDECIDED"),
                "error": ("fail", "ERROR"),
                "interrupted": ("fail", "INTERRUPTED"), "pending": ("pending", "NOT RUN")}


def cell_text(value) -> str:
    """A table cell or parameter as text (not yet escaped): floats to 6 significant digits, None as a dash."""
    if value is None:
        return "—"
    if isinstance(value, bool):
        return str(value)
    if isinstance(value, numbers.Integral):
        return str(int(value))
    if isinstance(value, numbers.Real):
        return f"{float(value):.6g}"
    return str(value)


def _td(value) -> str:
    cls = ' class="num"' if isinstance(value, numbers.Real) and not isinstance(value, bool) else ""
    return f"<td{cls}>{escape(cell_text(value))}</td>"


def _verdict(check) -> str:
    return f'<td class="verdict">{check.verdict.upper()}</td>'


def _row_class(check) -> str:
    return check.verdict


def _badge(state: str) -> str:
    cls, text = _STATE_BADGE[state]
    return f'<span class="badge {cls}">{text}</span>'


def _paragraphs(text: str, cls: str = "") -> str:
    attr = f' class="{cls}"' if cls else ""
    blocks = [b.strip() for b in text.split("\n\n") if b.strip()]
    return "".join(f"<p{attr}>{escape(b)}</p>" for b in blocks)


def _anchor(key: str) -> str:
    return "part-" + "".join(c if c.isalnum() or c in "-_" else "-" for c in key)


def _status_line(result) -> tuple[str, str]:
    """(css class, text) of the overall status."""
    n, m, u = result.n_passed, result.n_checks, result.n_undecided
    counted = checks_text(n, m, u)
    failed = result.failed_parts
    pending = [p for p in result.parts if p.state == "pending"]
    parts_note = ""
    if failed:
        parts_note = f"; {len(failed)} part(s) did not run to the end: {', '.join(p.key for p in failed)}"
    if not result.complete:
        text = f"INCOMPLETE — {len(pending)} of {len(result.parts)} parts not run; so far {counted}"
        return "pending", text + parts_note
    if result.passed:
        return "pass", f"PASS — all {m} checks of {len(result.parts)} parts passed"
    if result.failed_parts or any(p.state == "failed" for p in result.parts):
        return "fail", f"FAIL — {counted}{parts_note}"
    return "undecided", (f"UNDECIDED — no check failed; {counted} (their samples are too small to decide: see "
                         f"the entries each would need)")


def _summary_table(result) -> str:
    rows = []
    for part in result.parts:
        link = f'<a href="#{_anchor(part.key)}">{escape(part.key)}</a>'
        for check in part.checks:
            rows.append(f'<tr class="{_row_class(check)}"><td>{link}</td><td>{escape(check.name)}</td>'
                        f"<td>{escape(check.value)}</td><td>{escape(check.tolerance)}</td>{_verdict(check)}"
                        "</tr>")
        if part.state in ("error", "interrupted"):
            last = part.section.error.strip().splitlines()[-1] if part.section.error.strip() else part.state
            rows.append(f'<tr class="fail"><td>{link}</td><td>(the part did not run to the end)</td>'
                        f'<td>{escape(last)}</td><td>runs without error</td><td class="verdict">ERROR</td></tr>')
        elif part.state == "pending":
            rows.append(f'<tr><td>{link}</td><td>(not run)</td><td>—</td><td>—</td><td>—</td></tr>')
    head = "<tr><th>part</th><th>check</th><th>value</th><th>tolerance</th><th>result</th></tr>"
    return f'<table id="summary"><thead>{head}</thead><tbody>{"".join(rows)}</tbody></table>'


def _figure(fig, label: str) -> str:
    png = bytes(fig.png)
    if not png.startswith(PNG_MAGIC):
        return (f'<div class="error"><strong>Figure {escape(label)} ({escape(fig.title)}) is not a PNG image</strong>'
                f"<pre>{len(png)} bytes starting {escape(repr(png[:16]))}</pre></div>")
    data = base64.b64encode(png).decode("ascii")
    caption = f"<strong>Figure {escape(label)}.</strong> {escape(fig.title)}"
    if fig.caption:
        caption += f" — {escape(fig.caption)}"
    return (f'<figure><img src="data:image/png;base64,{data}" alt="{escape(fig.title)}">'
            f"<figcaption>{caption}</figcaption></figure>")


def _table(table, label: str) -> str:
    head = "".join(f"<th>{escape(str(c))}</th>" for c in table.columns)
    body = "".join("<tr>" + "".join(_td(v) for v in row) + "</tr>" for row in table.rows)
    out = (f"<table><caption>Table {escape(label)}. {escape(table.title)}</caption><thead><tr>{head}</tr></thead>"
           f"<tbody>{body}</tbody></table>")
    if table.caption:
        out += f'<p class="caption">{escape(table.caption)}</p>'
    return out


def _checks_table(checks) -> str:
    head = "<tr><th>check</th><th>value</th><th>tolerance</th><th>result</th><th>detail</th></tr>"
    rows = "".join(f'<tr class="{_row_class(c)}"><td>{escape(c.name)}</td><td>{escape(c.value)}</td>'
                   f"<td>{escape(c.tolerance)}</td>{_verdict(c)}<td>{escape(needed_text(c))}</td></tr>"
                   for c in checks)
    return f"<table><thead>{head}</thead><tbody>{rows}</tbody></table>"


def _mapping_table(mapping: dict, value_header: str, fmt=cell_text) -> str:
    rows = "".join(f"<tr><td>{escape(str(k))}</td><td>{escape(fmt(v))}</td></tr>" for k, v in mapping.items())
    return f"<table><thead><tr><th>name</th><th>{escape(value_header)}</th></tr></thead><tbody>{rows}</tbody></table>"


def _seconds(value) -> str:
    return f"{float(value):.2f} s" if isinstance(value, numbers.Real) and not isinstance(value, bool) else str(value)


def _part_section(number: int, part, complete: bool) -> str:
    out = [f'<section id="{_anchor(part.key)}"><h2>{number}. {escape(part.title)} {_badge(part.state)}</h2>',
           f'<p class="note">part <code>{escape(part.key)}</code>'
           + (f"; wall time {part.wall_time:.1f} s" if part.wall_time is not None else "")
           + (f"; its tasks ran on {escape(part.executor)}" if part.executor else "") + "</p>"]
    section = part.section
    if section is None:
        why = "not run yet (the report is still running)" if not complete else "not run"
        out.append(f'<p class="note">{escape(why)}</p></section>')
        return "".join(out)
    if section.error:
        out.append(f'<div class="error"><strong>This part did not run to the end.</strong> The tail of its error:'
                   f"<pre>{escape(section.error)}</pre></div>")
    if section.summary:
        out.append(_paragraphs(section.summary))
    for k, fig in enumerate(section.figures, start=1):
        out.append(_figure(fig, f"{number}.{k}"))
    for k, table in enumerate(section.tables, start=1):
        out.append(_table(table, f"{number}.{k}"))
    if section.checks:
        out.append(f"<h3>Checks ({checks_text(part.n_passed, part.n_checks, part.n_undecided, noun='')})</h3>"
                   f"{_checks_table(section.checks)}")
    elif not section.error:
        out.append('<p class="note">This part states no checks.</p>')
    for title, mapping, header, fmt in (("Parameters", section.parameters, "value", cell_text),
                                        ("Seeds", section.seeds, "entropy / seed", cell_text),
                                        ("Timings", section.timings, "wall time", _seconds)):
        if mapping:
            out.append(f"<h3>{title}</h3>{_mapping_table(mapping, header, fmt)}")
    out.append("</section>")
    return "".join(out)


def _timings_table(result) -> str:
    rows = "".join(f"<tr><td>{escape(p.key)}</td><td>{_badge(p.state)}</td>"
                   f'<td class="num">{escape("—" if p.wall_time is None else f"{p.wall_time:.1f} s")}</td>'
                   f'<td class="num">{p.n_passed} / {p.n_checks}</td></tr>' for p in result.parts)
    total = (f'<tr><th>total</th><th></th><th class="num">{result.wall_time:.1f} s</th>'
             f'<th class="num">{result.n_passed} / {result.n_checks}</th></tr>')
    return ("<table><thead><tr><th>part</th><th>state</th><th>wall time</th><th>checks passed</th></tr></thead>"
            f"<tbody>{rows}{total}</tbody></table>")


def render(result, title: str = "saltation validation report") -> str:
    """The whole page for a :class:`comparisons.report.ReportResult` (complete or still running), as text."""
    status_cls, status_text = _status_line(result)
    env = result.environment
    facts = ", ".join(f"{k} {env[k]}" for k in ("preset", "seed", "processes", "date", "wall time") if k in env)
    toc = "".join(f'<li><a href="#{_anchor(p.key)}">{escape(p.title)}</a> {_badge(p.state)}</li>'
                  for p in result.parts)
    body = [f"<header><h1>{escape(title)}</h1><p class=\"note\">{escape(facts)}</p>",
            f'<p class="status {status_cls}" id="status">{escape(status_text)}</p>',
            f"<ol>{toc}</ol><h2>All checks</h2>{_summary_table(result)}</header><main>"]
    body += [_part_section(n, p, result.complete) for n, p in enumerate(result.parts, start=1)]
    body.append(f"</main><footer><h2>Versions and run</h2>{_mapping_table(env, 'value')}"
                f"<h2>Timings</h2>{_timings_table(result)}</footer>")
    content = "\n".join(body)
    return ("<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">"
            f"<meta name=\"viewport\" content=\"width=device-width, initial-scale=1\"><title>{escape(title)}</title>"
            f"<style>{CSS}</style></head><body>\n{content}\n</body></html>\n")
