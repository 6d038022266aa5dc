"""`saltation report --resume`: the parts an earlier report finished are kept, the others run; a part killed in the
middle runs only its unfinished YADE scenes again."""

import json
import os
import signal
import subprocess
import sys
import time
import types
from pathlib import Path

import pytest

from comparisons.report import write_report
from comparisons.sections import Check, Figure, Preset, Section, figure_png
from waiting import wait_until

CALLS = []


def _png():
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(figsize=(1, 1))
    ax.plot([0, 1])
    return figure_png(fig, dpi=30)


def _part(key, passed=True, interrupt=None):
    def run(preset, workdir):
        CALLS.append(key)
        if interrupt is not None and interrupt["on"]:
            raise KeyboardInterrupt
        s = Section(key, f"Part {key}", summary=f"the {key} part")
        s.figures.append(Figure(f"{key} figure", _png(), caption="a line"))
        s.checks.append(Check(f"{key} check", "1", "= 1", passed))
        s.seeds = {"draws": preset.seed}
        return s
    module = types.ModuleType(f"fake_{key}")
    module.KEY, module.TITLE, module.run = key, f"Part {key}", run
    return module


def test_resume_after_an_interruption_runs_only_the_unfinished_parts(tmp_path):
    interrupt = {"on": True}
    parts = [_part("one"), _part("two", passed=False), _part("three", interrupt=interrupt), _part("four")]
    preset = Preset("tiny", seed=5, processes=1)
    CALLS.clear()
    with pytest.raises(KeyboardInterrupt):
        write_report(preset, tmp_path, parts=parts, progress=lambda line: None)
    assert CALLS == ["one", "two", "three"]
    interrupt["on"] = False
    CALLS.clear()
    lines = []
    result = write_report(preset, tmp_path, parts=parts, progress=lines.append, resume=True)
    assert CALLS == ["three", "four"]
    assert [p.state for p in result.parts] == ["passed", "failed", "passed", "passed"]
    assert any("one: kept from the earlier run" in line for line in lines)
    # a kept part is shown as it was: its figure, checks and seeds
    page = result.index.read_text(encoding="utf-8")
    assert "one figure" in page and "two check" in page
    summary = json.loads((tmp_path / "report.json").read_text())
    assert summary["complete"] and summary["n_checks"] == 4 and summary["n_passed"] == 3
    # a resume of another seed would mix two reports
    with pytest.raises(ValueError, match=r"`--resume`: .* holds a report of preset 'tiny', seed 5 \(now 'tiny', "
                                         r"seed 6\)"):
        write_report(Preset("tiny", seed=6, processes=1), tmp_path, parts=parts, resume=True)


def test_resume_reruns_a_part_whose_figure_is_gone(tmp_path):
    parts = [_part("one"), _part("two")]
    preset = Preset("tiny", seed=5, processes=1)
    write_report(preset, tmp_path, parts=parts, progress=lambda line: None)
    (tmp_path / "sections" / "two-figure-1.png").unlink()
    CALLS.clear()
    write_report(preset, tmp_path, parts=parts, progress=lambda line: None, resume=True)
    assert CALLS == ["two"]


def _yade_processes_of(directory) -> list:
    """Pids of the processes whose command line names a file under ``directory`` (YADE's batch files)."""
    found = []
    for proc in Path("/proc").iterdir():
        try:
            if proc.name.isdigit() and str(directory) in (proc / "cmdline").read_bytes().decode(errors="replace"):
                found.append(int(proc.name))
        except OSError:
            pass
    return found


def _started_scenes(work) -> list:
    """Names of the scenes YADE started, from every progress file under ``work`` (a run of scenes rewrites them)."""
    return sorted(rec["name"] for path in Path(work).rglob("progress-*.jsonl")
                  for rec in map(json.loads, path.read_text().splitlines()) if rec["event"] == "start")


@pytest.mark.yade
@pytest.mark.slow
def test_a_report_killed_in_the_rebound_part_runs_only_its_unfinished_scenes_again(tmp_path):
    from yade_scenes.runner import SCENE_CACHE, find_yade
    find_yade()
    config = tmp_path / "dem.toml"
    config.write_text("[dem]\nn_entries = 3\nt_max = 0.15\n")
    cmd = [sys.executable, "-m", "comparisons.cli", "report", "--preset", "tiny", "--parts", "rebound",
           "--processes", "1", "--config", str(config), "--out"]
    whole = subprocess.run(cmd + [str(tmp_path / "whole")], capture_output=True, text=True, timeout=600)
    assert whole.returncode == 0, whole.stderr
    n_scenes = len(_started_scenes(tmp_path / "whole" / "work"))

    killed = tmp_path / "killed"
    proc = subprocess.Popen(cmd + [str(killed)], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                            start_new_session=True)
    scenes = killed / "work" / "dem_runs"
    try:
        deadline = time.monotonic() + 300
        while not list(scenes.glob(f"entries-*/{SCENE_CACHE}/*.json")) and time.monotonic() < deadline:
            time.sleep(0.005)
    finally:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait()
    kept = {p: (p.read_bytes(), p.stat().st_mtime_ns) for p in scenes.rglob(f"{SCENE_CACHE}/*.json")}
    kept_names = sorted(json.loads(data)["record"]["name"] for data, _ in kept.values())
    entries = sorted(f"entry{k:04d}" for k in range(3))
    assert 1 <= len(kept) < 3 and set(kept_names) < set(entries), "the kill must land among the entry scenes"
    assert not list(scenes.glob("entries-*.json")) and not (killed / "sections" / "rebound.json").exists()
    wait_until(lambda: not _yade_processes_of(killed), "YADE dying with the killed report")

    done = subprocess.run(cmd + [str(killed), "--resume"], capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr
    started = _started_scenes(killed / "work")
    assert [n for n in started if n.startswith("entry") and "_" not in n] == sorted(set(entries) - set(kept_names))
    assert len(started) == n_scenes - len(kept)            # every scene but the kept ones ran, each once
    assert {p: (p.read_bytes(), p.stat().st_mtime_ns) for p in kept} == kept   # and those were not rewritten
    a, b = (json.loads((d / "sections" / "rebound.json").read_text()) for d in (tmp_path / "whole", killed))
    assert a["tables"] == b["tables"] and a["checks"] == b["checks"]


@pytest.mark.yade
@pytest.mark.slow
def test_a_report_killed_in_the_sticking_part_recomputes_no_finished_task(tmp_path):
    """The sticking part's tasks (salt_core sweeps, bed entries, YADE scenes) are stored as they finish: killed once
    some YADE scenes are stored, the resumed report computes only the tasks that were not, rewrites none of the
    stored ones, and gives the tables of an uninterrupted run."""
    from yade_scenes.runner import find_yade
    find_yade()
    cmd = [sys.executable, "-m", "comparisons.cli", "report", "--preset", "tiny", "--parts", "sticking", "--out"]
    whole = subprocess.run(cmd + [str(tmp_path / "whole")], capture_output=True, text=True, timeout=900)
    assert whole.returncode == 0, whole.stderr
    total = sum(int(n) for n in _tasks(tmp_path / "whole").split(" / "))

    killed = tmp_path / "killed"
    results = killed / "work" / "sticking" / "results"
    proc = subprocess.Popen(cmd + [str(killed)], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                            start_new_session=True)
    try:
        wait_until(lambda: len(list(results.glob("scene-*.json"))) >= 2, "two YADE scenes stored", limit=900,
                   every=0.005)
    finally:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait()
    kept = {p: (p.read_bytes(), p.stat().st_mtime_ns) for p in results.glob("*.json")}
    assert any(p.name.startswith("sweep-") for p in kept) and not (killed / "sections" / "sticking.json").exists()
    assert len(kept) < total

    done = subprocess.run(cmd + [str(killed), "--resume"], capture_output=True, text=True, timeout=900)
    assert done.returncode == 0, done.stderr
    assert _tasks(killed) == f"{total - len(kept)} / {len(kept)}"       # computed / read back
    assert {p: (p.read_bytes(), p.stat().st_mtime_ns) for p in kept} == kept
    a, b = (json.loads((d / "sections" / "sticking.json").read_text()) for d in (tmp_path / "whole", killed))
    timed = "YADE wall time per scene [s]"
    for ta, tb in zip(a["tables"], b["tables"]):
        keep = [k for k, c in enumerate(ta["columns"]) if c != timed]
        assert [[r[k] for k in keep] for r in ta["rows"]] == [[r[k] for k in keep] for r in tb["rows"]], ta["title"]
    assert a["checks"] == b["checks"]


def _tasks(out: Path) -> str:
    return json.loads((out / "sections" / "sticking.json").read_text())["parameters"]["tasks (computed / read back)"]
