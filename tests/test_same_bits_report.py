"""The report's numbers do not depend on the CPU's vector set: the tiny preset run here, and again in a process where
numpy's vector kernels are off and numpy's dispatched transcendentals are one ulp off (what an AVX-512 CPU can do to
them; tests/machine_bits.py). Every table and check is the same, value for value, but for what measures time (the
timings and the checks made of them). OpenBLAS's kernels are left as they are: the speed part's solve_ivp reference
goes through them inside SciPy (docs/performance.md, "The same bits everywhere")."""

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

import machine_bits

HERE = Path(__file__).resolve().parent
#: the columns and checks made of wall or CPU time
TIMED_COLUMNS = ("CPU time per jump [µs]", "wall time [ms]", "µs per step", "ms per entry", "cheaper than every step",
                 "YADE wall time per scene [s]")
TIMED_CHECKS = ("salt_core faster than solve_ivp", "salt_core against solve_ivp: the project's speed target",
                "salt_core per bed entry against YADE per entry", "salt_core's loop against its step floor",
                "YADE's cross-check entries against YADE's bare step")


def report(out, env, *options):
    cmd = [sys.executable, "-m", "comparisons.cli", "report", "--preset", "tiny", "--out", str(out), *options]
    proc = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=1800)
    assert proc.returncode == 0, proc.stderr[-3000:]
    return {path.stem: json.loads(path.read_text()) for path in sorted((out / "sections").glob("*.json"))}


def numbers(section):
    """What a section computed: its tables (timed columns left out) and its checks (timed ones left out)."""
    tables = []
    for table in section["tables"]:
        keep = [k for k, name in enumerate(table["columns"]) if name not in TIMED_COLUMNS]
        tables.append((table["title"], [table["columns"][k] for k in keep],
                       [[row[k] for k in keep] for row in table["rows"]]))
    checks = [c for c in section["checks"] if not c["name"].startswith(TIMED_CHECKS)]
    return {"error": section["error"], "tables": tables, "checks": checks}


@pytest.mark.yade
@pytest.mark.slow
@pytest.mark.skipif(machine_bits.stored_digests_apply() is not None, reason=str(machine_bits.stored_digests_apply()))
def test_the_tiny_reports_numbers_do_not_depend_on_the_cpus_vector_set(tmp_path):
    from yade_scenes.runner import find_yade
    find_yade()
    here = report(tmp_path / "here", dict(os.environ))
    # the kernels are compiled by the first run: numba could not type numpy's replaced ufuncs
    other = {**os.environ, "NPY_DISABLE_CPU_FEATURES": " ".join(machine_bits.numpy_dispatch_targets()),
             "PYTHONPATH": os.pathsep.join([str(HERE / "numpy_ulp_off"), str(HERE), str(HERE.parent)])}
    there = report(tmp_path / "there", other)
    assert sorted(here) == sorted(there) == ["beds", "literature", "paper", "rebound", "sequences", "speed",
                                             "sticking", "turbulence"]
    for key in here:
        assert numbers(here[key]) == numbers(there[key]), key


@pytest.mark.yade
@pytest.mark.slow
def test_the_tiny_report_on_a_local_dask_cluster_gives_the_local_tables(tmp_path):
    """Every task on the executor: the YADE scenes, the bed exports and the salt_core ensembles go to the Dask
    workers, and the tables and checks are those of the local run, value for value."""
    pytest.importorskip("distributed")
    from yade_scenes.runner import find_yade
    find_yade()
    parts = ("--parts", "rebound,sequences,sticking,beds")
    here = report(tmp_path / "here", dict(os.environ), *parts)
    there = report(tmp_path / "dask", dict(os.environ), *parts, "--dask-workers", "2")
    assert sorted(here) == sorted(there) == ["beds", "rebound", "sequences", "sticking"]
    for key in here:
        assert numbers(here[key]) == numbers(there[key]), key
        assert here[key]["executor"].startswith("this machine")
        assert there[key]["executor"] == "local Dask cluster of 2 workers"
    # the scenes ran on the workers: the local runner's progress logs are only in the local run's directory
    assert list((tmp_path / "here" / "work").rglob("progress-*.jsonl"))
    assert not list((tmp_path / "dask" / "work").rglob("progress-*.jsonl"))
    assert list((tmp_path / "dask" / "work").rglob("scenes/*.json"))       # and their cache is on this side
    page = (tmp_path / "dask" / "index.html").read_text()
    assert "its tasks ran on local Dask cluster of 2 workers" in page
