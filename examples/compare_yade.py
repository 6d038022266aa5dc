"""Compare a YADE run (``saltation yade-run DIR``) with salt_core, entry by entry.

Usage, from the repository's root, after ``yade-export --config FILE --seed S --entries N --out DIR`` and
``yade-run DIR``::

    .venv/bin/python examples/compare_yade.py DIR

The bed entries are made again from the config and seed that DIR/scenes.json records (the same seed draws the
same entries), so each scene of DIR/results.json is set beside the salt_core entry it was exported from. For each
entry it prints how the entry ended in both codes, the number of collisions, which bed sphere was hit first, and
the velocity just after the first collision (salt_core's Walton impulse against the DEM contact), with their
difference relative to the impact speed. The validation report (``saltation report``) makes this comparison on
many entries, with tolerances, figures and the contact-time sweep.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np


def main(argv: list[str]) -> int:
    if len(argv) != 1:
        print("usage: python examples/compare_yade.py DIR  (DIR written by yade-export and yade-run)", file=sys.stderr)
        return 2
    from salt_core.params import SaltationParams, load_toml
    from salt_core.saltation import COLLISION_COLUMNS, bed_entries
    from yade_scenes.commands import read_scene_file
    from yade_scenes.runner import read_results

    d = Path(argv[0])
    for name, step in (("scenes.json", "yade-export"), ("results.json", "yade-run")):
        if not (d / name).is_file():
            print(f"compare_yade: error: {d / name} does not exist: run `saltation {step}` first", file=sys.stderr)
            return 2
    specs = read_scene_file(d / "scenes.json")
    about = json.loads((d / "scenes.json").read_text())["about"]
    results = read_results(d / "results.json")
    params = SaltationParams() if about.get("config") is None else load_toml(about["config"])
    entries = bed_entries(params, np.random.default_rng(about["seed"]), about["entries"])
    col = COLLISION_COLUMNS.index
    after = [col("vx_after"), col("vy_after"), col("vz_after")]
    before = [col("vx"), col("vy"), col("vz")]

    print(f"{len(results)} scenes of {d} (config {about.get('config')}, seed {about['seed']})")
    print(f"{'entry':<10} {'salt_core':<15} {'YADE':<15} {'coll.':>7} {'sphere':>7}   "
          f"{'v after 1st collision [m/s], salt_core | YADE':<52} {'|dv|/|v_in|':>11}")
    diffs = []
    for spec, entry, res in zip(specs, entries, results):
        first = entry.collisions[0]
        v_ana = first[after]
        line = (f"{spec.name:<10} {entry.outcome:<15} {res.status:<15} "
                f"{len(entry.collisions):>3}|{len(res.collisions):<3} ")
        if res.collisions:
            c = res.collisions[0]
            v_dem = np.asarray(c["v_after"])
            rel = float(np.linalg.norm(v_dem - v_ana) / np.linalg.norm(first[before]))
            diffs.append(rel)
            line += (f"{int(first[col('sphere')]):>3}|{c['bed_index']:<3}   "
                     f"({v_ana[0]:+.3f}, {v_ana[1]:+.3f}, {v_ana[2]:+.3f}) | "
                     f"({v_dem[0]:+.3f}, {v_dem[1]:+.3f}, {v_dem[2]:+.3f})   {rel:>11.3g}")
        else:
            line += f"{int(first[col('sphere')]):>3}|-     (no collision in YADE: {res.message or res.status})"
        print(line)
    if diffs:
        print(f"median |dv|/|v_in| of the first collision over {len(diffs)} entries: {np.median(diffs):.3g}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
