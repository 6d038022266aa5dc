"""`report --config` (the DEM parts' sizes and numerics from a TOML file), `compare DIR` (a finished report's
tables printed again), and the small pure helpers of the DEM parts behind them."""

import json
import math
from types import SimpleNamespace

import numpy as np
import pytest

from comparisons import config, dem_runs, speed, sticking
from comparisons.sections import Check, Preset, Section, Table


def _saltation(argv, capsys):
    from comparisons.cli import main
    with pytest.raises(SystemExit) as exit_info:
        main(list(argv))
    out = capsys.readouterr()
    return exit_info.value.code, out.out, out.err


def test_config_sets_the_setups_over_the_preset():
    cfg = config.config_from_dict({"dem": {"n_entries": 3, "tc": 5e-5, "u_star": 0.08},
                                   "sticking": {"yade_u_stars": [0.045, 0.05], "tc_check": 0, "t_max": 2}})
    preset = Preset("quick", config=cfg)
    dem = dem_runs.setup_for(preset)
    assert (dem.n_entries, dem.tc, dem.u_star, dem.t_max) == (3, 5e-5, 0.08, 0.5)
    assert dem.n_sweep == 3     # at most the entries there are
    st = sticking.setup_for(preset)
    assert st.yade_u_stars == (0.045, 0.05) and st.tc_check == 0 and st.t_max == 2 and st.yade_entries == 100
    # without a config: the preset's own sizes
    assert sticking.setup_for(Preset("quick")).tc_check == 5e-4
    assert dem_runs.setup_for(Preset("quick")).n_entries == 300


def test_config_settings_do_not_depend_on_the_file_name():
    a = config.config_from_dict({"dem": {"tc": 5e-5}}, "report config 'a.toml'")
    b = config.config_from_dict({"dem": {"tc": 5e-5}}, "report config 'b.toml'")
    assert a.to_json() == b.to_json() and a.source != b.source


def test_compare_prints_the_tables_and_checks_of_a_finished_report(tmp_path, capsys):
    from comparisons.report import section_to_dict

    sec = Section("sticking", "Sticking: analytic model vs DEM",
                  tables=[Table("Same entries at u* = 0.05", ["a", "bb"], [[1, 2], ["x", "long cell"]], "cap")],
                  checks=[Check("salt_core vs YADE", "diff +0.01", "contains 0", True)])
    (tmp_path / "r" / "sections").mkdir(parents=True)
    data = section_to_dict(sec)
    data.update(state="passed", wall_time=12.5)
    (tmp_path / "r" / "sections" / "sticking.json").write_text(json.dumps(data))
    code, out, err = _saltation(["compare", str(tmp_path / "r")], capsys)
    assert code == 0, err
    assert "== Sticking: analytic model vs DEM [sticking: passed, 12.5 s]" in out
    assert "PASS  salt_core vs YADE: diff +0.01 (tolerance: contains 0)" in out
    assert "Same entries at u* = 0.05" in out and "x  long cell" in out
    assert err == f"saltation compare: not in {tmp_path / 'r'}: rebound, sequences, speed\n"


def test_polyline_distance_measures_to_the_segments_not_the_vertices():
    line = np.array([[0.0, 0.0], [4.0, 0.0], [4.0, 4.0]])
    assert dem_runs.polyline_distance(line, 2.0, 1.0) == pytest.approx(1.0)      # beside a segment's middle
    assert dem_runs.polyline_distance(line, 5.0, 5.0) == pytest.approx(math.sqrt(2.0))
    assert dem_runs.polyline_distance(line[:1], 3.0, 4.0) == pytest.approx(5.0)  # one point


def test_tc_difference_pairs_the_entries_decided_at_both_contact_times():
    def point(verdicts):
        return sticking.YadePoint(0.05, 0.8, [None] * len(verdicts), verdicts, [""] * len(verdicts),
                                  [0.0] * len(verdicts))
    (d, lo, hi), n = sticking.tc_difference(point([True, False, None, True]), point([True, None, False, False]))
    assert n == 2 and d == pytest.approx(0.5) and lo < d < hi


def test_dem_work_precision_rows_cost_and_error_per_scheme():
    params = dem_runs.dem_params()
    n = np.array([0.0, 1.0, 0.0])

    def result(steps, wall, v_after):
        c = {"normal": list(n), "v_before": [0.1, -0.3, 0.0], "w_before": [0.0, 0.0, 0.0], "v_after": v_after}
        return SimpleNamespace(status="collisions", collisions=[c], n_steps=steps, wall_time=wall)
    from salt_core.collision import walton_single
    a = 0.5 * params.particle.diameter
    exact = list(walton_single(0.1, -0.3, 0.0, 0.0, 0.0, 0.0, *n, a, params.contact.restitution,
                               params.contact.friction, params.contact.beta0)[0:3])
    schemes = speed.DEM_SCHEMES[:2]
    results = [result(1000, 1.0, exact), result(1000, 1.0, exact), result(100, 0.05, exact),
               result(100, 0.05, [exact[0], exact[1] * 1.01, exact[2]])]
    rows = speed.dem_work_precision(results, [0, 0, 1, 1], params, schemes)
    assert [r["label"] for r in rows] == [s[0] for s in schemes]
    assert rows[0]["entry"] == pytest.approx(1.0) and rows[0]["step"] == pytest.approx(1e-3)
    assert rows[1]["cheaper"] == pytest.approx(20.0) and rows[1]["steps"] == 100
    assert rows[0]["angle"] == pytest.approx([0.0, 0.0], abs=1e-9)
    assert rows[1]["compared"] == 2 and max(rows[1]["ratio"]) > 1e-3


@pytest.mark.yade
@pytest.mark.slow
def test_report_config_on_a_non_default_case_then_compare(tmp_path, capsys):
    (tmp_path / "r.toml").write_text("[sticking]\nyade_u_stars = [0.05]\nyade_entries = 4\ntc_check = 0\n")
    code, out, err = _saltation(["report", "--preset", "tiny", "--parts", "sticking", "--config",
                                 str(tmp_path / "r.toml"), "--out", str(tmp_path / "out")], capsys)
    assert code == 0, err
    env = json.loads((tmp_path / "out" / "report.json").read_text())["environment"]
    assert json.loads(env["config"])["sticking"]["yade_u_stars"] == [0.05]
    code, out, err = _saltation(["compare", str(tmp_path / "out"), "--parts", "sticking"], capsys)
    assert code == 0, err
    assert "Same entries, salt_core vs YADE at u* = 0.0500 m/s" in out and "salt_core vs YADE per-entry" in out
    assert "contact-time sensitivity" not in out    # tc_check = 0: no row
