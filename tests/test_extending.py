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


# -- walkthrough 3: a new report part ------------------------------------------------------------------------------

DOCS = Path(__file__).resolve().parents[1] / "docs" / "extending.md"

NEEDING = '''
from comparisons.protocol import Part, Task
from comparisons.sections import Check, Section


class Needing(Part):
    KEY, TITLE, NEEDS = "needing", "Needs the toy part", ("toy",)

    def setup(self, preset):
        return ()

    def plan(self, setup, done):
        return [Task("one", 1)]

    @staticmethod
    def compute(args):
        return args + 1

    def analyse(self, setup, results, needs):
        toy_mean = needs["toy"].tables[0].rows[0][0]
        section = Section(self.KEY, self.TITLE)
        section.checks.append(Check("reads the toy part's table", f"{toy_mean:.4g} m", "> 0", toy_mean > 0.0))
        section.checks.append(Check("its own task", str(results["one"]), "= 2", results["one"] == 2))
        return section


PART = Needing()
'''


def _toy_source() -> str:
    text = DOCS.read_text(encoding="utf-8")
    section = text[text.index("## 3. A new part of the validation report"):]
    return section.split("```python\n", 1)[1].split("```", 1)[0]


@pytest.fixture
def toy_parts(tmp_path, monkeypatch):
    """The walkthrough's comparisons/toy.py as written in the docs, and a part that needs it, importable."""
    package = tmp_path / "toyparts"
    package.mkdir()
    (package / "toy.py").write_text(_toy_source())
    (package / "needing.py").write_text(NEEDING)
    monkeypatch.syspath_prepend(str(package))
    import importlib
    toy, needing = importlib.import_module("toy"), importlib.import_module("needing")
    yield toy, needing
    for name in ("toy", "needing"):
        sys.modules.pop(name, None)


def test_the_walkthroughs_toy_part_runs_through_the_report_and_resumes(toy_parts, tmp_path):
    from comparisons.report import write_report
    from comparisons.sections import Preset

    toy, needing = toy_parts
    lines = []
    result = write_report(Preset("tiny", processes=1), tmp_path / "r", parts=(toy, needing), progress=lines.append)
    assert [p.state for p in result.parts] == ["passed", "passed"], [p.section.error for p in result.parts]
    section = result.parts[0].section
    (check,) = section.checks
    assert check.name == "jumps are forward" and check.passed is True
    mean, interval = section.tables[0].rows[0]
    assert mean > 0.0 and interval.startswith("[")
    assert section.parameters["tasks (computed / read back)"] == "1 / 0"
    stored = tmp_path / "r" / "work" / "toy" / "results" / "lengths.json"
    assert json.loads(stored.read_text())["result"]      # the task's result, on disk as it finished
    # --resume keeps finished parts; a part run again reads its stored task results back
    again = write_report(Preset("tiny", processes=1), tmp_path / "r", parts=(toy,), progress=lines.append,
                         resume=True)
    assert "kept from the earlier run" in lines[-1] and again.parts[0].section.tables[0].rows == section.tables[0].rows
    (tmp_path / "r" / "sections" / "toy.json").unlink()
    third = write_report(Preset("tiny", processes=1), tmp_path / "r", parts=(toy,), progress=lines.append,
                         resume=True)
    assert third.parts[0].section.parameters["tasks (computed / read back)"] == "0 / 1"
    assert third.parts[0].section.tables[0].rows == section.tables[0].rows


def test_a_part_whose_need_did_not_run_says_which(toy_parts, tmp_path):
    from comparisons.report import write_report
    from comparisons.sections import Preset

    _, needing = toy_parts
    result = write_report(Preset("tiny", processes=1), tmp_path, parts=(needing,), progress=lambda line: None)
    assert result.parts[0].state == "error"
    assert result.parts[0].section.error.splitlines()[-1] == (
        "ValueError: part 'needing' needs part 'toy', which was not run before it; run both (`--parts toy,needing`)")


def test_a_failing_task_fails_its_part_after_the_others_are_stored(tmp_path):
    from comparisons.protocol import Part, Task, run_part
    from comparisons.sections import Preset, Section

    class Half(Part):
        KEY, TITLE = "half", "Half of the tasks raise"

        def setup(self, preset):
            return ()

        def plan(self, setup, done):
            return [Task(f"t{k}", k) for k in range(4)]

        @staticmethod
        def compute(k):
            if k % 2:
                raise ArithmeticError(f"odd {k}")
            return k

        def analyse(self, setup, results, needs):
            return Section(self.KEY, self.TITLE)

    with pytest.raises(RuntimeError, match=r"^2 of 4 tasks of part 'half' failed \(t1: ArithmeticError: odd 1 "):
        run_part(Half(), Preset("tiny", processes=1), tmp_path)
    assert sorted(p.name for p in (tmp_path / "results").glob("*.json")) == ["t0.json", "t2.json"]
