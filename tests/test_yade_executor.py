"""YADE scenes as executor tasks (yade_scenes.runner.run_scenes with an executor, marked ``yade``): the same records
as the local runner, follow-ups in rounds, the scene cache on the caller's side, and a worker without YADE failing
its own scenes only."""

import dataclasses
from dataclasses import asdict

import pytest

from comparisons.executors import DaskExecutor, Executor, guarded
from salt_core.ensemble import use_executor
from test_yade_acceptance import impact
from yade_scenes.runner import find_yade, run_scene_task, run_scenes

pytestmark = pytest.mark.yade

#: fields of a record that say how long or where, not what happened
TIMED = ("wall_time", "stderr")


def outcome(result) -> dict:
    return {k: v for k, v in asdict(result).items() if k not in TIMED}


class CountingExecutor(Executor):
    """The serial executor, counting the tasks it ran; ``no_yade`` indices run as on a worker without YADE."""
    name = "counting"

    def __init__(self, no_yade=()):
        self.ran, self.no_yade = [], set(no_yade)

    def map_unordered(self, fn, tasks):
        tasks = list(tasks)
        for i in reversed(range(len(tasks))):      # finishing out of order, as a cluster would
            task = tasks[i]
            self.ran.append(task[0].name)
            if len(self.ran) - 1 in self.no_yade:
                task = (task[0], "no-such-yade-here", task[2])
            yield i, guarded(fn, task)


SPECS = [impact(f"e{k}", 0.65, 10.0 * k) for k in range(3)]


def test_scenes_on_an_executor_give_the_local_records_and_their_follow_ups(tmp_path):
    find_yade()
    wider = impact("e0", 0.3, 0.0)      # the follow-up of scene 0: run in its place, its result becomes scene 0's

    followed = []

    def follow(k, result):
        followed.append(k)
        return wider if k == 0 and followed.count(0) == 1 else None

    local = run_scenes(SPECS, tmp_path / "local", processes=2, timeout=60.0)
    direct = run_scenes([wider], tmp_path / "direct", processes=1, timeout=60.0)[0]
    counting = CountingExecutor()
    tasks = run_scenes(SPECS, tmp_path / "tasks", timeout=60.0, executor=counting, follow=follow)
    assert counting.ran == ["e2", "e1", "e0", "e0"]          # three, then the follow-up in a second round
    assert [outcome(r) for r in tasks[1:]] == [outcome(r) for r in local[1:]]
    assert outcome(tasks[0]) == {**outcome(direct), "index": 0}
    # the cache is the caller's: the same call again runs nothing, and the local runner reads the same files
    again = CountingExecutor()
    assert [outcome(r) for r in run_scenes(SPECS[1:], tmp_path / "tasks", timeout=60.0, executor=again)] == \
        [{**outcome(r), "index": r.index - 1} for r in local[1:]]
    assert again.ran == []


def test_the_report_executor_takes_the_scenes_unless_they_are_timed_here(tmp_path):
    find_yade()
    counting = CountingExecutor()
    with use_executor(counting):
        run_scenes(SPECS[:1], tmp_path / "a", timeout=60.0)
        assert counting.ran == ["e0"]
        run_scenes(SPECS[1:2], tmp_path / "b", timeout=60.0, local=True)
        assert counting.ran == ["e0"]


def test_a_worker_without_yade_fails_its_scenes_in_one_line_and_the_others_go_on(tmp_path):
    find_yade()
    counting = CountingExecutor(no_yade={1})
    got = run_scenes(SPECS, tmp_path, timeout=60.0, executor=counting)
    assert [r.status for r in got] == ["collisions", "failed", "collisions"]
    assert "\n" not in got[1].message
    assert got[1].message.startswith("on ") and "YADE executable 'no-such-yade-here' not found on PATH" in \
        got[1].message
    # a failed scene is not kept: it runs again next time, the others are read back
    again = CountingExecutor()
    assert run_scenes(SPECS, tmp_path, timeout=60.0, executor=again)[1].status == "collisions"
    assert again.ran == ["e1"]


def test_one_worker_keeps_one_yade_process_for_its_scenes(tmp_path):
    find_yade()
    from yade_scenes import runner

    runner._close_worker_processes()
    first = run_scene_task((SPECS[0], None, 60.0))
    second = run_scene_task((dataclasses.replace(SPECS[1], name="x"), None, 60.0))
    assert first["status"] == second["status"] == "collisions"
    (process,) = runner._WORKER_PROCESSES.values()
    assert process.launches == 1
    runner._close_worker_processes()
    assert not process.workdir.exists()


@pytest.mark.slow
def test_scenes_on_a_local_dask_cluster_give_the_local_records(tmp_path):
    pytest.importorskip("distributed")
    find_yade()
    local = run_scenes(SPECS, tmp_path / "local", processes=2, timeout=60.0)
    with DaskExecutor(local_workers=2) as dask:
        on_dask = run_scenes(SPECS, tmp_path / "dask", timeout=60.0, executor=dask)
    assert [outcome(r) for r in on_dask] == [outcome(r) for r in local]
