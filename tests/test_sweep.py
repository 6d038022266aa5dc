"""`saltation sweep`: the same files whatever the executor, resume after SIGKILL, failing tasks, bad input."""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from comparisons import executors, sweep

SWEEP = """
[sweep]
seed = 7
runs = {runs}
runs_per_task = {per_task}

[base.numerics]
max_jumps = {jumps}
t_max = 1000.0

[grid]
"flow.u_star" = [0.09, 0.12]
contact.restitution = [0.6, 0.8]
"""
VARYING = {"log.txt"}   # wall times and the executor's name: the one file allowed to differ


def _write_sweep(tmp_path, runs=6, per_task=2, jumps=20) -> Path:
    path = tmp_path / "sweep.toml"
    path.write_text(SWEEP.format(runs=runs, per_task=per_task, jumps=jumps))
    return path


def _files(out: Path) -> dict:
    return {str(p.relative_to(out)): p.read_bytes() for p in sorted(out.rglob("*"))
            if p.is_file() and p.name not in VARYING}


def _assert_same_files(a: Path, b: Path) -> None:
    fa, fb = _files(a), _files(b)
    assert sorted(fa) == sorted(fb)
    different = [name for name in fa if fa[name] != fb[name]]
    assert not different, different


@pytest.fixture(scope="module")
def serial_sweep(tmp_path_factory):
    """A small sweep run in this process: the reference the other executors must reproduce."""
    tmp = tmp_path_factory.mktemp("serial")
    cfg = sweep.load_sweep(_write_sweep(tmp))
    result = sweep.run_sweep(cfg, tmp / "out", executors.SerialExecutor(), terminal=False)
    return cfg, result


def test_the_tables_hold_every_point_with_intervals(serial_sweep):
    import pyarrow.parquet as pq
    cfg, result = serial_sweep
    assert result.n_tasks == 4 * 3 and not result.failed
    points = pq.read_table(result.out / "points.parquet").to_pydict()
    assert points["flow.u_star"] == [0.09, 0.09, 0.12, 0.12]
    assert points["contact.restitution"] == [0.6, 0.8, 0.6, 0.8]
    assert points["runs_done"] == [6] * 4
    for i in range(4):
        lo, m, hi = (points[f"length_over_d_s_{k}"][i] for k in ("ci_low", "mean", "ci_high"))
        assert lo < m < hi
    runs = pq.read_table(result.out / "runs.parquet").to_pydict()
    assert len(runs["run"]) == 4 * 6 and set(runs["seed_entropy"]) == {7}
    # the CSV holds the same numbers as the Parquet file
    header, *rows = (result.out / "points.csv").read_text().splitlines()
    assert header.split(",")[1] == '"flow.u_star"' and float(rows[2].split(",")[1]) == 0.12
    assert (result.out / "figure.png").read_bytes()[:4] == b"\x89PNG"


def test_two_processes_and_a_dask_cluster_write_the_same_files(serial_sweep, tmp_path):
    pytest.importorskip("distributed")
    cfg, reference = serial_sweep
    with executors.ProcessExecutor(2) as pool:
        sweep.run_sweep(cfg, tmp_path / "pool", pool, terminal=False)
    _assert_same_files(reference.out, tmp_path / "pool")
    with executors.DaskExecutor(local_workers=2) as dask:
        assert dask.workers == 2
        sweep.run_sweep(cfg, tmp_path / "dask", dask, terminal=False)
    _assert_same_files(reference.out, tmp_path / "dask")


def test_a_sweep_killed_with_sigkill_and_resumed_equals_an_uninterrupted_one(tmp_path):
    config = _write_sweep(tmp_path, runs=10, per_task=1, jumps=1500)
    cfg = sweep.load_sweep(config)
    sweep.run_sweep(cfg, tmp_path / "whole", executors.SerialExecutor(), terminal=False)
    n_tasks = len(cfg.tasks())
    killed = tmp_path / "killed"
    cmd = [sys.executable, "-m", "comparisons.cli", "sweep", "--config", str(config), "--out", str(killed),
           "--processes", "1"]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    try:
        deadline = time.monotonic() + 120
        while len(list((killed / "tasks").glob("*.json"))) < 3 and time.monotonic() < deadline:
            time.sleep(0.005)
    finally:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait()
    finished = len(list((killed / "tasks").glob("*.json")))
    assert 3 <= finished < n_tasks, "the kill must land mid-sweep"
    assert not (killed / "points.csv").exists()
    before = {p.name: p.read_bytes() for p in (killed / "tasks").glob("*.json")}
    done = subprocess.run(cmd + ["--resume"], capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    assert f"{finished} kept from before" in done.stdout
    after = {p.name: p.read_bytes() for p in (killed / "tasks").glob("*.json")}
    assert all(after[name] == data for name, data in before.items())   # finished tasks were not redone
    _assert_same_files(tmp_path / "whole", killed)
    assert [line.split(" ")[1] for line in (killed / "log.txt").read_text().splitlines()] == \
        ["started", "started", "stopped,"]


def failing_task(payload):
    """A task that fails at one point: the sweep must record it and finish the others."""
    if payload["params"]["contact"]["restitution"] == 0.8 and payload["first"] == 2:
        raise RuntimeError("no convergence at this point")
    return RUN_TASK(payload)


RUN_TASK = sweep.run_task


@pytest.mark.parametrize("processes", [1, 2])
def test_a_failing_task_is_recorded_and_the_others_finish(serial_sweep, tmp_path, monkeypatch, processes):
    import pyarrow.parquet as pq
    cfg, reference = serial_sweep
    monkeypatch.setattr(sweep, "run_task", failing_task)
    with executors.make_executor(processes) as ex:
        result = sweep.run_sweep(cfg, tmp_path / "out", ex, terminal=False)
    assert [r["task"] for r in result.failed] == ["p00001-r0000002", "p00003-r0000002"]
    assert "RuntimeError: no convergence at this point" in result.failed[0]["reason"]
    points = pq.read_table(tmp_path / "out" / "points.parquet").to_pydict()
    assert points["tasks_failed"] == [0, 1, 0, 1] and points["runs_done"] == [6, 4, 6, 4]
    failures = (tmp_path / "out" / "failures.csv").read_text().splitlines()
    assert len(failures) == 3 and "no convergence" in failures[1]
    # once the cause is gone, --resume runs the failed tasks only, and the sweep is whole
    monkeypatch.setattr(sweep, "run_task", RUN_TASK)
    again = sweep.run_sweep(cfg, tmp_path / "out", executors.SerialExecutor(), resume=True, terminal=False)
    assert again.ran == 2 and not again.failed
    _assert_same_files(reference.out, tmp_path / "out")


def test_progress_is_a_line_per_batch_off_a_terminal():
    import io
    stream = io.StringIO()
    progress = executors.TaskProgress("saltation sweep", 40, done=10, stream=stream, terminal=False)
    for k in range(30):
        progress.advance(failed=k == 3)
    progress.close()
    lines = stream.getvalue().splitlines()
    assert 1 <= len(lines) <= 21
    assert lines[-1].startswith("saltation sweep: 40 of 40 tasks, 1 failed (")


def test_progress_on_a_terminal_is_a_tqdm_bar():
    import io
    stream = io.StringIO()
    progress = executors.TaskProgress("saltation sweep", 5, stream=stream, terminal=True)
    for _ in range(5):
        progress.advance()
    progress.close()
    assert "saltation sweep:   0%|" in stream.getvalue() and "0/5 [" in stream.getvalue()


def test_the_dask_executor_without_distributed_says_how_to_install_it(monkeypatch):
    monkeypatch.setitem(sys.modules, "distributed", None)
    with pytest.raises(ValueError, match=r"pip install saltation\[distributed\]"):
        executors.DaskExecutor(local_workers=2)


def test_an_unreachable_scheduler_is_one_clear_error(monkeypatch):
    pytest.importorskip("distributed")
    monkeypatch.setattr(executors, "DASK_CONNECT_TIMEOUT", 1.0)
    with pytest.raises(ValueError, match=r"cannot reach the Dask scheduler at `--scheduler` 'tcp://127.0.0.1:9'"):
        executors.DaskExecutor(scheduler="tcp://127.0.0.1:9")


def test_a_port_that_never_answers_is_given_up_within_the_stated_timeout(monkeypatch):
    # a listening socket that is never served: the connection opens (the kernel's backlog), Dask's handshake waits
    pytest.importorskip("distributed")
    import socket
    monkeypatch.setattr(executors, "DASK_CONNECT_TIMEOUT", 1.5)
    with socket.socket() as silent:
        silent.bind(("127.0.0.1", 0))
        silent.listen(1)
        address = f"tcp://127.0.0.1:{silent.getsockname()[1]}"
        t0 = time.monotonic()
        with pytest.raises(ValueError) as error:
            executors.DaskExecutor(scheduler=address)
        waited = time.monotonic() - t0
    assert str(error.value).startswith(f"cannot reach the Dask scheduler at `--scheduler` {address!r}: the port "
                                       f"accepts connections but no Dask server answers")
    assert "(tried for up to 1.5 s)" in str(error.value)
    assert waited < 10.0   # it gave up (a Dask client would have waited a minute more in its clean-up)


def test_the_manifest_stores_the_seed_and_every_task(serial_sweep):
    cfg, result = serial_sweep
    manifest = json.loads((result.out / "sweep.json").read_text())
    assert manifest["config"]["seed"] == 7 and manifest["digest"] == cfg.digest
    assert manifest["tasks"] == [t.id for t in cfg.tasks()]
    task = json.loads((result.out / "tasks" / "p00002-r0000004.json").read_text())
    assert task["seed_entropy"] == 7 and task["spawn_keys"] == [[4], [5]] and len(task["summaries"]) == 2
