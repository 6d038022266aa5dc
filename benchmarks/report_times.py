"""The validation report's part times, side by side for one or more report directories (say the quick report of
two commits, each run from a clean clone on the same machine), with each part's ratio to the first report's.

Each report's ``report.json`` holds its wall time and each part's; the part's sections/KEY.json its timings, of
which the longest are printed under it with ``--detail``. The checks' outcome per part is printed beside, so that a
faster report that lost a check shows it.

Run: .venv/bin/python benchmarks/report_times.py [--detail] REPORT_DIR [REPORT_DIR ...]
"""

import json
import sys
from pathlib import Path


def _load(directory):
    path = Path(directory) / "report.json"
    try:
        doc = json.loads(path.read_text())
    except (OSError, ValueError) as exc:
        raise SystemExit(f"report_times: {path}: not a report's report.json ({exc})")
    parts = {p["key"]: p for p in doc["parts"]}
    timings = {}
    for key in parts:
        section = Path(directory) / "sections" / f"{key}.json"
        timings[key] = json.loads(section.read_text()).get("timings", {}) if section.exists() else {}
    return doc, parts, timings


def main(argv):
    detail = "--detail" in argv
    dirs = [a for a in argv if a != "--detail"]
    if not dirs:
        raise SystemExit("usage: report_times.py [--detail] REPORT_DIR [REPORT_DIR ...]")
    reports = [_load(d) for d in dirs]
    for k, (doc, _, _) in enumerate(reports):
        env = doc["environment"]
        print(f"[{k}] {dirs[k]}: commit {env.get('git commit', '?')[:10]}, preset {env.get('preset', '?')}, "
              f"{doc['n_passed']} of {doc['n_checks']} checks passed, {doc.get('n_undecided', 0)} undecided")
    keys = list(dict.fromkeys(key for _, parts, _ in reports for key in parts))
    print(f"{'part':14s}" + "".join(f"{'[' + str(k) + '] s':>12s}{'ratio':>7s}  checks " for k in range(len(reports))))
    for key in keys + ["(report)"]:
        row = f"{key:14s}"
        first = None
        for doc, parts, _ in reports:
            if key == "(report)":
                wall, checks = doc["wall_time"], f"{doc['n_passed']}/{doc['n_checks']}"
            elif key in parts:
                wall, checks = parts[key]["wall_time"], f"{parts[key]['n_passed']}/{parts[key]['n_checks']}"
            else:
                wall, checks = None, ""
            if wall is None:   # (not in this report, or not run)
                row += f"{'-':>12s}{'':>7s}  {checks:7s}"
                continue
            first = wall if first is None else first
            row += f"{wall:12.1f}{wall / first:7.2f}  {checks:7s}"
        print(row)
        if detail and key != "(report)":
            names = list(dict.fromkeys(n for _, _, timings in reports for n in timings.get(key, {})))
            for name in names:
                cells = "".join(f"{t.get(key, {}).get(name, float('nan')):12.1f}{'':16s}" for _, _, t in reports)
                print(f"    {name[:60]:60s}\n{'':14s}{cells}")


if __name__ == "__main__":
    main(sys.argv[1:])
