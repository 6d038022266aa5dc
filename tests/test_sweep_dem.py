"""`saltation sweep` with a [dem] section: DEM tasks per point next to the run tasks; a worker without YADE fails
its DEM tasks only, naming itself; the same DEM rows whatever the executor and chunking; bad [dem] input."""

import os
import re
from pathlib import Path

import pytest

from comparisons import executors, sweep

SWEEP = """
[sweep]
seed = 3
runs = 4
runs_per_task = 2

[base.numerics]
max_jumps = 20

[grid]
"flow.u_star" = [0.07, 0.09]
{dem}
"""
DEM = "[dem]\nentries = {entries}\nentries_per_task = {per_task}\n"


def _config(tmp_path, name, dem="", u_stars="[0.07, 0.09]") -> sweep.SweepConfig:
    path = tmp_path / name
    path.write_text(SWEEP.format(dem=dem).replace("[0.07, 0.09]", u_stars))
    return sweep.load_sweep(path)


def _table(path) -> dict:
    import pyarrow.parquet as pq
    return pq.read_table(path).to_pydict()


def test_a_worker_without_yade_fails_the_dem_tasks_only_and_names_itself(tmp_path):
    distributed = pytest.importorskip("distributed")
    import logging
    cfg = _config(tmp_path, "dem.toml", DEM.format(entries=2, per_task=1))
    plain = _config(tmp_path, "plain.toml")
    sweep.run_sweep(plain, tmp_path / "plain", executors.SerialExecutor(), terminal=False)
    # the workers' PATH without the directories that hold a `yade`
    path = os.pathsep.join(d for d in os.environ.get("PATH", "").split(os.pathsep) if not (Path(d) / "yade").exists())
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None,
                                  silence_logs=logging.ERROR, env={"PATH": path}) as cluster:
        with executors.DaskExecutor(scheduler=cluster.scheduler_address) as dask:
            workers = set(cluster.scheduler_info["workers"])
            result = sweep.run_sweep(cfg, tmp_path / "out", dask, terminal=False)
    dem_tasks = [t.id for t in cfg.tasks() if t.kind == "dem"]
    assert sorted(r["task"] for r in result.failed) == sorted(dem_tasks) and len(dem_tasks) == 4
    for record in result.failed:
        match = re.fullmatch(r"YadeNotFoundError: YADE not found on worker (\S+): YADE executable 'yade' not found "
                             r"on PATH; install it with `apt-get install -y yade` \(Debian/Ubuntu\) or give the path "
                             r"of a YADE executable \(at sweep\.py:\d+\)", record["reason"])
        assert match and match.group(1) in workers, record["reason"]
    points = _table(tmp_path / "out" / "points.parquet")
    assert points["runs_done"] == [4, 4] and points["tasks_failed"] == [0, 0]
    assert points["dem_tasks_failed"] == [2, 2] and points["dem_entries_done"] == [0, 0]
    # the runs are those of the same sweep without [dem], to the byte
    assert (tmp_path / "out" / "runs.parquet").read_bytes() == (tmp_path / "plain" / "runs.parquet").read_bytes()
    failures = (tmp_path / "out" / "failures.csv").read_text().splitlines()
    assert failures[0] == '"task","kind","point","first_run","last_run","reason"' and len(failures) == 5
    assert all(',"dem",' in line for line in failures[1:])


@pytest.mark.yade
def test_the_dem_rows_do_not_depend_on_the_executor_or_the_chunking(tmp_path):
    from yade_scenes.runner import find_yade
    find_yade()
    serial = _config(tmp_path, "a.toml", DEM.format(entries=3, per_task=3), u_stars="[0.07]")
    chunked = _config(tmp_path, "b.toml", DEM.format(entries=3, per_task=2), u_stars="[0.07]")
    sweep.run_sweep(serial, tmp_path / "serial", executors.SerialExecutor(), terminal=False)
    with executors.ProcessExecutor(2) as pool:
        result = sweep.run_sweep(chunked, tmp_path / "pool", pool, terminal=False)
    assert not result.failed
    for name in ("dem.csv", "dem.parquet", "points.csv", "points.parquet"):
        assert (tmp_path / "serial" / name).read_bytes() == (tmp_path / "pool" / name).read_bytes(), name
    a, pa = _table(tmp_path / "serial" / "dem.parquet"), _table(tmp_path / "serial" / "points.parquet")
    assert a["point"] == [0, 0, 0] and a["entry"] == [0, 1, 2] and pa["dem_entries_done"] == [3]
    assert set(a["scene_status"]) <= {"left_zone", "stuck", "time_limit", "passed_through", "left_bed"}
    # the columns are the rows counted: same first sphere over the judged entries, the median over the compared
    same = sum(d == s for d, s in zip(a["sphere_dem"], a["sphere_salt_core"]))
    assert pa["dem_same_first_sphere_share_entries"] == [3]
    assert pa["dem_same_first_sphere_share_mean"] == [same / 3]
    compared = sorted(abs(x) for x, c in zip(a["d_angle_xy"], a["compared"]) if c)
    assert pa["dem_abs_d_rebound_angle_n"] == [len(compared)] and len(compared) >= 1
    assert pa["dem_abs_d_rebound_angle_median"] == [compared[len(compared) // 2] if len(compared) % 2 else
                                                    0.5 * (compared[len(compared) // 2 - 1] + compared[len(compared) // 2])]


@pytest.mark.parametrize("dem,message", [
    ("[dem]\nentries_per_task = 2\n", "[dem] must set `entries` (bed entries per point followed in YADE), e.g. "
                                      "entries = 20"),
    ("[dem]\nentries = 0\n", "[dem] `entries` must be an integer in [1, 1e+06] (got 0)"),
    ("[dem]\nentries = 2\ntc = -1e-5\n", "[dem] `tc` must be a number in (0, 0.01] s (got -1e-05 s)"),
    ("[dem]\nentries = 2\nentry = 3\n", "unknown key 'entry' in [dem]; did you mean 'entries'?"),
    ("[dem]\nentries = 2\n[base.contact]\nwet = true\n",
     "point 0 (flow.u_star = 0.07): [dem] needs `contact.wet` = false (got true): the DEM scene cannot reproduce "
     "it; set it to false or leave out [dem]"),
])
def test_bad_dem_settings_are_one_line_naming_the_key(tmp_path, dem, message):
    path = tmp_path / "s.toml"
    path.write_text(SWEEP.format(dem=dem))
    with pytest.raises(sweep.SweepError) as err:
        sweep.load_sweep(path)
    assert message in str(err.value) and "\n" not in str(err.value)


def test_the_example_sweep_files_load():
    root = Path(__file__).resolve().parent.parent / "examples"
    plain, dem = sweep.load_sweep(root / "sweep.toml"), sweep.load_sweep(root / "sweep_dem.toml")
    assert plain.dem is None and len(plain.tasks()) == 6 * 4
    assert dem.dem == {"entries": 12, "entries_per_task": 4, "tc": 3e-5, "t_max": 0.5}
    assert [t.id for t in dem.tasks()][:4] == ["p00000-d0000000", "p00000-d0000004", "p00000-d0000008",
                                               "p00001-d0000000"]
