"""docs/extending.md, walkthrough 1, done: a toy drag law with a jump added in forces.py alone, and the loop locates
its jump without a line of loop code changed.

The edits are made on a copy of the package (the three steps of the walkthrough, nothing else), which runs in a
subprocess uncompiled (``NUMBA_DISABLE_JIT=1``: the same source, and no compile of a second package). A grain falls
from rest through still water, past Re = 50, where the toy law's C_D Re jumps from 24 to 72; each event the loop
takes is logged with the particle Reynolds number there.
"""

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

CORE = Path(__file__).resolve().parents[1] / "salt_core"
LOOP_FILES = ("trajectory.py", "events.py", "detect.py", "sectors.py", "contact_modes.py", "records.py",
              "layouts.py", "integrate.py", "dynamics.py", "motion.py", "saltation.py")
TOY_RE = 50.0

# (anchor in forces.py, text inserted after it): the walkthrough's three steps
EDITS = (
    ("DRAG_SN_ABOVE = 4   # the Newton 0.44 at every Re\n",
     "DRAG_TOY, DRAG_TOY_BELOW, DRAG_TOY_ABOVE = 5, 6, 7\nDRAG_LAWS[\"toy-step\"] = DRAG_TOY\n"),
    ("        return 0.44 * re + 24.4\n",
     "    if law == DRAG_TOY:\n        law = DRAG_TOY_ABOVE if re > 50.0 else DRAG_TOY_BELOW\n"
     "    if law == DRAG_TOY_BELOW:\n        return 24.0\n    if law == DRAG_TOY_ABOVE:\n        return 72.0\n"),
    ("    continuous. The saltation loop switches the law's branch where Re crosses it (:mod:`salt_core.events`).\"\"\"\n",
     "    if law == DRAG_TOY or law == DRAG_TOY_BELOW or law == DRAG_TOY_ABOVE:\n        return 50.0\n"),
    ("    jump, so that a step can integrate one side's law on both sides; the law itself if it has no jump.\"\"\"\n",
     "    if law == DRAG_TOY or law == DRAG_TOY_BELOW or law == DRAG_TOY_ABOVE:\n"
     "        return DRAG_TOY_ABOVE if above else DRAG_TOY_BELOW\n"),
)

SCRIPT = r"""
import json, sys
import numpy as np
import salt_core.trajectory as tr
from salt_core.dynamics import particle_reynolds
from salt_core.events import EV_CONTACT, EV_DRAG_BREAK
from salt_core.layouts import M_DRAG_LAW
from salt_core.params import SaltationParams
from salt_core.saltation import simulate

log = []
take_event = tr.take_event

def logged(st, y, f0, K, Q, tmp, model, flight, cfg, err, s_ev, ev, *rest):
    ok = take_event(st, y, f0, K, Q, tmp, model, flight, cfg, err, s_ev, ev, *rest)
    log.append({"ev": int(ev), "t": float(st.t), "re": float(particle_reynolds(y, model)),
                "branch": float(flight[M_DRAG_LAW])})
    return ok

tr.take_event = logged
p = SaltationParams().replace(particle={"diameter": 0.001}, bed={"diameter": 0.001}, flow={"u_star": 0.0},
                              forces={"drag_law": sys.argv[1]}, start={"height_rel": 5.0},
                              numerics={"max_jumps": 1, "t_max": 0.05})
run = simulate(p, 1, record_path=False)
import salt_core
print(json.dumps({"log": log, "status": run.status, "drag_break": EV_DRAG_BREAK, "contact": EV_CONTACT,
                  "package": salt_core.__file__}))
"""


def _run(package_root, law):
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    env.update(PYTHONPATH=str(package_root), NUMBA_DISABLE_JIT="1")
    out = subprocess.run([sys.executable, "-c", SCRIPT, law], env=env, capture_output=True, text=True, timeout=600,
                         cwd=str(package_root))
    assert out.returncode == 0, out.stderr[-2000:]
    return json.loads(out.stdout.strip().splitlines()[-1])


@pytest.fixture(scope="module")
def toy_package(tmp_path_factory):
    root = tmp_path_factory.mktemp("extended")
    shutil.copytree(CORE, root / "salt_core", ignore=shutil.ignore_patterns("__pycache__"))
    forces = root / "salt_core" / "forces.py"
    text = forces.read_text()
    for anchor, insert in EDITS:
        assert text.count(anchor) == 1, f"the walkthrough's anchor is gone from forces.py: {anchor!r}"
        text = text.replace(anchor, anchor + insert)
    forces.write_text(text)
    return root


def test_the_new_law_touches_forces_alone(toy_package):
    changed = [f.name for f in (toy_package / "salt_core").glob("*.py")
               if f.read_bytes() != (CORE / f.name).read_bytes()]
    assert changed == ["forces.py"]
    assert all((toy_package / "salt_core" / name).read_bytes() == (CORE / name).read_bytes() for name in LOOP_FILES)


def test_the_loop_locates_the_new_law_s_jump(toy_package):
    out = _run(toy_package, "toy-step")
    assert out["package"].startswith(str(toy_package))
    landing = min(e["t"] for e in out["log"] if e["ev"] == out["contact"])
    breaks = [e for e in out["log"] if e["ev"] == out["drag_break"] and e["t"] < landing]
    # the fall from rest crosses Re = 50 once before it lands (Re about 180 at the landing, 300 at the terminal
    # speed of the upper branch)
    assert len(breaks) == 1
    assert abs(breaks[0]["re"] - TOY_RE) < 1e-6 * TOY_RE
    # the branch switched there: the step after the crossing integrates the law above the jump
    assert breaks[0]["branch"] == 7.0
    # before the crossing the particle was slower
    assert all(e["re"] < TOY_RE for e in out["log"] if e["t"] < breaks[0]["t"])


def test_without_a_jump_the_same_fall_has_no_break_event(toy_package):
    """The same fall under a continuous law (Yen's) takes no drag-break event: the event is the law's, not the
    loop's."""
    out = _run(toy_package, "yen")
    assert [e for e in out["log"] if e["ev"] == out["drag_break"]] == []
