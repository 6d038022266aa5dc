"""Peak memory of the report's process over the sticking part at a preset's full size, YADE left out.

The part runs as the report runs it (comparisons.protocol.run_part, a pool of local processes): every salt_core
task for real (the sweeps, the bed entries, each entry's export and its run on the exported spheres), but each
YADE scene replaced by a copy of one real scene record (a stuck grain: samples, contacts), so that the report's
process stores, plans over and analyses as many results of the real size as the preset makes, in minutes instead
of the hour YADE takes. What the report's process holds is what this measures (its peak resident set, from
``getrusage``); a worker holds one task at a time.

    python benchmarks/sticking_memory.py [--preset full] [--processes 2] [--workdir DIR]
"""

import argparse
import json
import resource
import sys
import tempfile
import time
from dataclasses import asdict
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))


def template_scene(workdir: Path) -> dict:
    """One real scene record: the tiny sticking part's longest stuck scene (run here, in YADE)."""
    from comparisons import sticking
    from comparisons.sections import Preset

    sticking.run(Preset("tiny", processes=1), workdir)
    best = None
    for path in (workdir / "results").glob("scene-*.json"):
        scene = json.loads(path.read_text())["result"]["scene"]
        if scene["status"] == "stuck" and (best is None or len(path.read_bytes()) > best[0]):
            best = (len(path.read_bytes()), scene)
    if best is None:
        raise SystemExit("no stuck scene in the tiny sticking part: cannot make a template")
    return best[1]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--preset", default="full", choices=("tiny", "quick", "full"))
    parser.add_argument("--processes", type=int, default=2)
    parser.add_argument("--workdir", default=None)
    args = parser.parse_args()
    work = Path(args.workdir or tempfile.mkdtemp(prefix="sticking-memory-"))

    from comparisons import sticking
    from comparisons.protocol import run_part
    from comparisons.sections import Preset

    template = template_scene(work / "template")
    size = len(json.dumps(template))

    def scene_without_yade(setup, gi, n_points, u_star, entry, again):
        specs, records, _ = sticking.exported_entry(setup, gi, n_points, u_star, entry, again)
        return {"record": asdict(records[0]), "scene": {**template, "name": specs[0].name},
                "stop": [specs[0].stop.stuck_speed, specs[0].stop.stuck_time]}

    sticking._scene_task = scene_without_yade     # read at each call by sticking._compute (forked workers too)
    before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    t0 = time.perf_counter()
    section = run_part(sticking.PART, Preset(args.preset, processes=args.processes), work / "part")
    wall = time.perf_counter() - t0
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    workers = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss
    stored = sum(p.stat().st_size for p in (work / "part" / "results").glob("*.json"))
    n_scenes = len(list((work / "part" / "results").glob("scene-*.json")))
    n_tc = len(list((work / "part" / "results").glob("tc-*.json")))
    print(f"sticking part, preset {args.preset}, {args.processes} processes: "
          f"{section.parameters['tasks (computed / read back)']} tasks (computed / read back), {n_scenes} entry "
          f"scenes and {n_tc} tc-check scenes (each a copy of a {size / 1e3:.0f} kB YADE record), "
          f"{stored / 1e6:.0f} MB of stored results; wall {wall:.0f} s")
    print(f"peak resident set of the report's process: {peak / 1024:.0f} MB (before the part: "
          f"{before / 1024:.0f} MB); largest worker: {workers / 1024:.0f} MB")
    print(f"work directory: {work}")


if __name__ == "__main__":
    main()
