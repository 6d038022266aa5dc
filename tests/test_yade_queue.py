"""run_scenes feeds its YADE processes from one queue (marked ``yade``): a process takes the next scene when it has
ended the last, a follow-up scene runs ahead of the queue and its result becomes the scene's, cached follow-ups are
read back, and a failed scene has no follow-up."""

import json

import pytest

from test_yade_acceptance import impact
from yade_scenes.runner import find_yade, run_scenes
from yade_scenes.spec import SceneSpec

pytestmark = pytest.mark.yade


def started(workdir) -> dict:
    """{progress log: names of the scenes it started, in order} of the last call."""
    return {path.name: [rec["name"] for rec in map(json.loads, path.read_text().splitlines())
                        if rec["event"] == "start"]
            for path in sorted(workdir.glob("progress-*.jsonl"))}


def test_a_process_takes_the_next_scene_while_another_is_busy(tmp_path):
    find_yade()
    hang = SceneSpec.from_json({**impact("hang", 0.65, 0.0).to_json(), "crash": "hang"})
    quick = [impact(f"ok{k}", 0.65, 5.0 * k) for k in range(5)]
    results = run_scenes([hang] + quick, tmp_path, processes=2, timeout=8.0)
    assert [r.status for r in results] == ["failed"] + ["collisions"] * 5
    logs = started(tmp_path)
    # contiguous chunks would have given the hanging scene's process two of the quick ones as well
    assert sorted(logs.values()) == [["hang"], [f"ok{k}" for k in range(5)]], logs


def test_a_follow_up_runs_ahead_of_the_queued_scenes_and_its_result_becomes_the_scenes(tmp_path):
    find_yade()
    specs = [impact(f"s{k}", 0.65, 10.0 * k) for k in range(3)]
    again = impact("s0_again", 0.65, 30.0)
    calls = []

    def follow(k, result):
        calls.append((k, result.name, result.index))
        return again if result.name == "s0" else None

    results = run_scenes(specs, tmp_path, processes=1, timeout=30.0, follow=follow)
    # s1 went out the moment s0 ended, before s0's result was followed; the follow-up then goes before s2
    assert started(tmp_path) == {"progress-0.jsonl": ["s0", "s1", "s0_again", "s2"]}
    assert calls == [(0, "s0", 0), (1, "s1", 1), (0, "s0_again", 0), (2, "s2", 2)]
    assert [(r.name, r.index) for r in results] == [("s0_again", 0), ("s1", 1), ("s2", 2)]
    alone = run_scenes([again], tmp_path / "alone", processes=1, timeout=30.0)[0]
    assert results[0].collisions == alone.collisions and results[0].final_state == alone.final_state

    calls.clear()   # the same call again: every scene, the follow-up too, is read back, and followed alike
    cached = run_scenes(specs, tmp_path, processes=1, timeout=30.0, follow=follow)
    assert started(tmp_path) == {}
    assert calls == [(0, "s0", 0), (0, "s0_again", 0), (1, "s1", 1), (2, "s2", 2)]
    assert [(r.name, r.collisions) for r in cached] == [(r.name, r.collisions) for r in results]


def test_a_failed_scene_gets_no_follow_up(tmp_path):
    find_yade()
    bad = SceneSpec.from_json({**impact("raise", 0.65, 0.0).to_json(), "crash": "raise"})
    calls = []
    results = run_scenes([bad, impact("ok", 0.65, 0.0)], tmp_path, processes=1, timeout=30.0,
                         follow=lambda k, r: calls.append(r.name))
    assert [r.status for r in results] == ["failed", "collisions"]
    assert calls == ["ok"]
