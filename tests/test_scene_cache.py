"""run_scenes keeps every finished scene under its work directory and reads it back instead of running it again
(marked ``yade``): a scene of another spec, a failed scene and ``reuse=False`` run in YADE."""

import json
from dataclasses import asdict

import pytest

from test_yade_acceptance import impact
from yade_scenes.runner import SCENE_CACHE, _cached, _store, find_yade, run_scenes, scene_key
from yade_scenes.spec import SceneSpec


def started(workdir) -> list:
    """Names of the scenes YADE started in the last call (its progress files are rewritten by every call)."""
    return [rec["name"] for path in sorted(workdir.glob("progress-*.jsonl"))
            for rec in map(json.loads, path.read_text().splitlines()) if rec["event"] == "start"]


@pytest.mark.yade
def test_finished_scenes_are_read_back_and_others_run(tmp_path):
    find_yade()
    ok = [impact(f"ok{k}", 0.65, 10.0 * k) for k in range(2)]
    bad = SceneSpec.from_json({**impact("raise", 0.65, 0.0).to_json(), "crash": "raise"})
    first = run_scenes([ok[0], bad, ok[1]], tmp_path, processes=1, timeout=30.0)
    assert [r.status for r in first] == ["collisions", "failed", "collisions"]
    assert started(tmp_path) == ["ok0", "raise", "ok1"]
    assert len(list((tmp_path / SCENE_CACHE).glob("*.json"))) == 2   # the failed scene is not kept

    again = run_scenes([ok[0], bad, ok[1]], tmp_path, processes=1, timeout=30.0)
    assert started(tmp_path) == ["raise"]                 # only the failed scene ran again
    assert [asdict(r) for r in again][::2] == [asdict(r) for r in first][::2]
    assert again[1].status == "failed" and "fault injected" in again[1].message

    # a result is never reused for another spec (the same name, another restitution) nor read from a torn file
    cached = tmp_path / SCENE_CACHE / f"{scene_key(ok[0], find_yade())}.json"
    cached.write_text(cached.read_text()[:50])
    other = impact("ok1", 0.3, 10.0)
    moved = run_scenes([other, ok[0]], tmp_path, processes=1, timeout=30.0)
    assert started(tmp_path) == ["ok1", "ok0"]
    assert moved[1].index == 1 and moved[1].collisions == first[0].collisions
    assert moved[0].collisions[0]["v_after"] != first[2].collisions[0]["v_after"]

    # reuse=False runs everything (the speed benchmarks time the scenes)
    run_scenes([ok[0]], tmp_path, processes=1, timeout=30.0, reuse=False)
    assert started(tmp_path) == ["ok0"]


def test_a_cache_file_of_another_key_is_not_read(tmp_path):
    path = tmp_path / "a.json"
    _store(path, "k1", {"status": "collisions"})
    assert _cached(path, "k1") == {"status": "collisions"}
    assert _cached(path, "k2") is None and _cached(tmp_path / "missing.json", "k1") is None
    assert not list(tmp_path.glob("*.tmp"))
