"""The DEM cross-check on a user's case: `report --config` with a [params] table (salt_core's parameter names and
validation), and `compare DIR` on a yade-export / yade-run directory (salt_core on the exported spheres against
the YADE results). The pure tests check the parsing, the choices and the error paths; the ``yade``/``slow`` tests
run both commands end to end on the tiny preset with the real YADE."""

import json
import shutil
from pathlib import Path

import numpy as np
import pytest

from comparisons import config, dem_runs, sticking
from comparisons.sections import Preset
from salt_core.params import load_toml
from test_comparisons_config import _saltation

CASE = {"particle": {"diameter": 0.002}, "bed": {"diameter": 0.005}, "contact": {"restitution": 0.8}}
EXAMPLE = Path(__file__).resolve().parent.parent / "examples" / "report_config.toml"


def _needs_yade():
    if shutil.which("yade") is None:
        pytest.skip("YADE is not installed (apt-get install yade)")


# --- [params] in the report config ----------------------------------------------------------------------------

def test_params_table_sets_the_case_of_the_dem_parts():
    cfg = config.config_from_dict({"params": CASE})
    params = cfg.saltation_params()
    assert (params.particle.diameter, params.bed.diameter, params.contact.restitution) == (0.002, 0.005, 0.8)
    assert cfg.to_json()["params"] == CASE
    preset = Preset("quick", config=cfg)
    assert dem_runs.case_params(preset) == params
    # rebound and sequences at the default cross-check's transport stage of this case
    u = dem_runs.setup_for(preset).u_star
    assert dem_runs.dem_params(u, params).transport_stage == pytest.approx(dem_runs.dem_params().transport_stage)
    assert u < dem_runs.U_STAR        # a 2 mm grain starts to move at a lower u* than a 5 mm one
    # [params.flow] u_star, then [dem] u_star, choose the u* instead
    flow = config.config_from_dict({"params": {**CASE, "flow": {"u_star": 0.05}}})
    assert dem_runs.setup_for(Preset("quick", config=flow)).u_star == 0.05
    both = config.config_from_dict({"params": {**CASE, "flow": {"u_star": 0.05}}, "dem": {"u_star": 0.06}})
    assert dem_runs.setup_for(Preset("quick", config=both)).u_star == 0.06
    # no config: the defaults at U_STAR, as before
    assert dem_runs.setup_for(Preset("quick")).u_star == dem_runs.U_STAR
    assert dem_runs.case_params(Preset("quick")).to_dict() == dem_runs.dem_params(0.025).to_dict()


def test_the_example_config_is_the_documented_case():
    cfg = config.load_report_config(EXAMPLE)
    assert cfg.params == CASE and cfg.dem == {} and cfg.sticking == {}


# --- one config format: a `simulate --config` file is a report config, and back ----------------------------------

def test_parameter_sections_at_the_top_set_the_same_case_as_params_tables():
    top = config.config_from_dict({**CASE, "dem": {"n_entries": 3}})
    assert top.params == config.config_from_dict({"params": CASE}).params == CASE
    assert top.dem == {"n_entries": 3}
    assert top.saltation_params() == config.config_from_dict({"params": CASE}).saltation_params()
    # the two spellings together: each section once
    mixed = config.config_from_dict({"particle": CASE["particle"], "params": {"bed": CASE["bed"]}})
    assert mixed.params == {"particle": CASE["particle"], "bed": CASE["bed"]}
    with pytest.raises(config.ConfigError, match=r"^c: \[particle\] and \[params.particle\] both set the case; "
                                                 r"write it once, as \[particle\]$"):
        config.config_from_dict({"particle": CASE["particle"], "params": {"particle": CASE["particle"]}}, "c")


@pytest.mark.parametrize("doc, message", [
    ({"particle": {"diameter": 0.2}}, "`particle.diameter` must be in [1e-05, 0.1] m (got 0.2 m)"),
    ({"contact": {"wet": True}}, "`contact.wet` must be false (got True): the DEM contact has one restitution"),
    ({"partcle": {"diameter": 0.002}}, "unknown key 'partcle' in the report config; did you mean 'particle'?"),
])
def test_a_bad_parameter_section_of_a_report_config_is_one_line(doc, message):
    with pytest.raises(config.ConfigError) as info:
        config.config_from_dict(doc, "report config 'c.toml'")
    assert str(info.value) == f"report config 'c.toml': {message}"


@pytest.mark.parametrize("name", ["yade.toml", "report_config.toml"])
def test_the_simulate_examples_are_report_configs_and_back(name, tmp_path, capsys):
    path = EXAMPLE.parent / name
    cfg = config.load_report_config(path)
    code, out, err = _saltation(["params", "--config", str(path)], capsys)
    assert code == 0 and err == ""
    assert cfg.saltation_params().to_dict() == load_toml(path).to_dict()


def test_simulate_commands_name_the_report_sections_they_leave(tmp_path, capsys):
    path = tmp_path / "both.toml"
    path.write_text("[particle]\ndiameter = 0.002\n[dem]\nn_entries = 3\n[sticking]\nruns = 4\n")
    code, out, err = _saltation(["params", "--config", str(path)], capsys)
    assert code == 0
    assert err == (f"saltation params: warning: config file {str(path)!r}: [dem], [sticking] are read by "
                   f"`saltation report`, not by this command\n")
    assert "diameter                 = 0.002 m" in out
    # a section that no command reads is still an error
    path.write_text("[particle]\ndiameter = 0.002\n[dme]\nn_entries = 3\n")
    code, out, err = _saltation(["params", "--config", str(path)], capsys)
    assert code == 2 and "unknown section 'dme'" in err


@pytest.mark.parametrize("params, message", [
    ({"particle": {"diameter": 0.2}},
     "[params] `particle.diameter` must be in [1e-05, 0.1] m (got 0.2 m)"),
    ({"contact": {"restitution": 1.5}},
     "[params] `contact.restitution` must be in [0, 1] (got 1.5)"),
    ({"particle": {"diamter": 0.002}},
     "[params] unknown key in [particle] 'diamter'; did you mean 'diameter'?"),
    ({"grain": {"diameter": 0.002}},
     "[params] unknown section 'grain'; valid: bed, contact, flow, fluid, forces, jumps, numerics, particle, start"),
    ({"contact": {"wet": True}},
     "[params] `contact.wet` must be false (got True): the DEM contact has one restitution"),
    ({"forces": {"basset": True}},
     "[params] `forces.basset` must be false (got True): YADE has no history force"),
    ({"particle": 0.002},
     "[params] must hold tables of salt_core parameters such as [params.particle] (got {'particle': 0.002})"),
])
def test_a_bad_case_is_one_line_naming_the_key(params, message):
    with pytest.raises(config.ConfigError) as info:
        config.config_from_dict({"params": params}, "report config 'c.toml'")
    assert str(info.value) == f"report config 'c.toml': {message}"


def test_report_with_a_bad_case_prints_one_line_and_exits_2(tmp_path, capsys):
    path = tmp_path / "c.toml"
    path.write_text("[params.particle]\ndiameter = -1.0\n")
    code, out, err = _saltation(["report", "--preset", "tiny", "--config", str(path), "--out",
                                 str(tmp_path / "r")], capsys)
    assert code == 2 and out == ""
    assert err == (f"saltation report: error: report config {str(path)!r}: [params] `particle.diameter` must be in "
                   f"[1e-05, 0.1] m (got -1.0 m)\n")
    assert not (tmp_path / "r").exists()


def test_case_parameters_name_what_differs_from_the_defaults():
    params = config.config_from_dict({"params": CASE}).saltation_params()
    shown = dem_runs.case_parameters(params)
    assert shown["case: salt_core parameters other than the defaults"] == \
        "particle.diameter = 0.002 m; contact.restitution = 0.8"
    assert shown["d_s, d_b [m]"] == [0.002, 0.005]
    assert dem_runs.case_parameters(params.to_dict()) == shown
    assert dem_runs.case_parameters(dem_runs.dem_params(0.025))["case: salt_core parameters other than the "
                                                                 "defaults"] == "none"


def test_sticking_around_the_onset_of_a_case_without_the_fig4_point():
    params = config.config_from_dict({"params": CASE}).saltation_params()
    grid = sticking.u_star_grid(params, 9, include=None)
    u_c = params.critical_shear_velocity
    assert grid / u_c == pytest.approx(np.geomspace(*sticking.STAGE_RANGE, 9))
    assert sticking.FIG4_U_STAR not in grid
    # the u* compared with YADE are the grid points nearest the crossing of p = 1/2, alternately above and below
    p = [1.0, 0.95, 0.9, 0.7, 0.55, 0.3, 0.1, 0.02, 0.0]
    assert sticking.yade_grid_indices(grid, p, 1, include=None) == [5]
    assert sticking.yade_grid_indices(grid, p, 2, include=None) == [4, 5]
    assert sticking.yade_grid_indices(grid, p, 5, include=None) == [3, 4, 5, 6, 7]
    assert sticking.yade_grid_indices(grid, [1.0] * 9, 2, include=None) == [7, 8]   # no crossing: the top


# --- compare DIR: which kind of directory ---------------------------------------------------------------------

def test_compare_on_a_directory_of_neither_kind_is_one_line(tmp_path, capsys):
    (tmp_path / "d").mkdir()
    code, out, err = _saltation(["compare", str(tmp_path / "d")], capsys)
    assert code == 2 and out == ""
    assert err == (f"saltation compare: error: `DIR` {str(tmp_path / 'd')!r} holds no finished part among rebound, "
                   f"sequences, sticking, speed and is no yade-run directory either (neither sections/ nor "
                   f"scenes.json); give the --out of `saltation report` or of `saltation yade-export`\n")
    code, out, err = _saltation(["compare", str(tmp_path / "none")], capsys)
    assert code == 2 and err == (f"saltation compare: error: `DIR` must be a report directory (got "
                                 f"{str(tmp_path / 'none')!r}, which does not exist), or a yade-run directory\n")


def test_compare_out_only_for_a_yade_run_directory(tmp_path, capsys):
    (tmp_path / "r" / "sections").mkdir(parents=True)
    code, out, err = _saltation(["compare", str(tmp_path / "r"), "--out", str(tmp_path / "o")], capsys)
    assert code == 2
    assert err == (f"saltation compare: error: `--out` is for a yade-run directory; {str(tmp_path / 'r')!r} is none "
                   f"(no scenes.json)\n")


def _export(tmp_path, capsys, entries=2):
    d = tmp_path / "y"
    code, out, err = _saltation(["yade-export", "--config", str(EXAMPLE.parent / "yade.toml"), "--seed", "1",
                                 "--entries", str(entries), "--tc", "3e-5", "--t-max", "0.25", "--out", str(d)],
                                capsys)
    assert code == 0, err
    return d


def test_compare_on_an_export_that_yade_run_did_not_finish(tmp_path, capsys):
    d = _export(tmp_path, capsys)
    code, out, err = _saltation(["compare", str(d)], capsys)
    assert code == 2
    assert err == (f"saltation compare: error: {d} holds scenes.json but no results.json: run `saltation yade-run "
                   f"{d}` first\n")


def test_compare_refuses_scenes_that_the_recorded_seed_does_not_draw(tmp_path, capsys):
    from yade_scenes.runner import SceneResult, write_results

    d = _export(tmp_path, capsys)
    doc = json.loads((d / "scenes.json").read_text())
    write_results([SceneResult(name=s["name"], index=k, status="left_zone") for k, s in enumerate(doc["scenes"])],
                  d / "results.json")
    doc["about"]["seed"] = 2            # the scenes were drawn with seed 1
    (d / "scenes.json").write_text(json.dumps(doc))
    code, out, err = _saltation(["compare", str(d)], capsys)
    assert code == 2
    assert err == (f"saltation compare: error: scene 'entry0000' of {d / 'scenes.json'} is not entry 0 drawn again "
                   f"from its config and seed (another start state or sector): another seed or version of salt_core "
                   f"made it\n")


# --- end to end with YADE -------------------------------------------------------------------------------------

@pytest.mark.yade
@pytest.mark.slow
def test_compare_on_a_yade_run_directory_end_to_end(tmp_path, capsys):
    _needs_yade()
    d = _export(tmp_path, capsys, entries=3)
    code, out, err = _saltation(["yade-run", str(d), "--processes", "1"], capsys)
    assert code == 0, err
    code, out, err = _saltation(["compare", str(d)], capsys)
    assert code == 0, err
    results = json.loads((d / "results.json").read_text())["scenes"]
    for key, title in (("rebound", "Rebound angles"), ("sequences", "Sequential collisions"),
                       ("sticking", "Sticking")):
        assert f"== {title}" in out
        section = json.loads((d / "compare" / "sections" / f"{key}.json").read_text())
        assert section["summary"].startswith(f"From the YADE run in {d}.")
        assert section["parameters"]["d_s, d_b [m]"] == [0.005, 0.005]
    seq = json.loads((d / "compare" / "sections" / "sequences.json").read_text())
    rows = {r[0]: r for r in next(t for t in seq["tables"] if t["title"] == "All entries")["rows"]}
    # the YADE side of each row is the run's own result: its statuses, entry by entry
    assert [rows[k][4].split(" / ")[1] for k in sorted(rows)] == [r["status"] for r in results]
    agreement = next(t for t in seq["tables"] if t["title"] == "Agreement")["rows"][0]
    assert agreement[0] == "identical sequence" and "95 % Wilson" in agreement[1]
    reb = json.loads((d / "compare" / "sections" / "rebound.json").read_text())
    assert reb["tables"][0]["columns"][5] == "95 % CI of the mean"
    stick = json.loads((d / "compare" / "sections" / "sticking.json").read_text())
    assert stick["tables"][0]["title"] == "Same entries, salt_core vs YADE at u* = 0.0700 m/s (u*/u*c = 1.07)"
    assert "saltation compare: wrote" in out and (d / "compare" / "index.html").is_file()
    # the written comparison is a report directory: compare reads it back without running anything
    code, again, err = _saltation(["compare", str(d / "compare"), "--parts", "sequences"], capsys)
    assert code == 0 and "== Sequential collisions" in again and "== Rebound" not in again


@pytest.mark.yade
@pytest.mark.slow
def test_report_config_runs_the_dem_parts_on_the_case(tmp_path, capsys):
    _needs_yade()
    out_dir = tmp_path / "out"
    code, out, err = _saltation(["report", "--preset", "tiny", "--processes", "1", "--parts",
                                 "rebound,sequences,sticking", "--config", str(EXAMPLE), "--out", str(out_dir)],
                                capsys)
    assert code == 0, err
    report = json.loads((out_dir / "report.json").read_text())
    assert json.loads(report["environment"]["config"])["params"] == CASE
    assert all(p["error"] == "" for p in report["parts"]), [p["error"][-300:] for p in report["parts"]]
    changed = "particle.diameter = 0.002 m"
    for key in ("rebound", "sequences", "sticking"):
        section = json.loads((out_dir / "sections" / f"{key}.json").read_text())
        assert section["parameters"]["d_s, d_b [m]"] == [0.002, 0.005], key
        assert changed in section["parameters"]["case: salt_core parameters other than the defaults"], key
        assert "contact.restitution = 0.8" in section["parameters"]["case: salt_core parameters other than the "
                                                                    "defaults"]
    # the entries YADE ran are 2 mm grains over 5 mm spheres, with the case's restitution
    cache = next((out_dir / "work" / "dem_runs").glob("entries-tiny-*.json"))
    doc = json.loads(cache.read_text())
    assert doc["params"]["particle"]["diameter"] == 0.002 and doc["params"]["contact"]["restitution"] == 0.8
    assert {p["entry"]["d_s"] for p in doc["pairs"]} == {0.002}
    assert {p["entry"]["d_b"] for p in doc["pairs"]} == {0.005}
    stick = json.loads((out_dir / "sections" / "sticking.json").read_text())
    assert not any(c["name"].startswith("Fig. 4") for c in stick["checks"])   # the paper's case only
    assert stick["summary"].count("the case particle.diameter = 0.002 m") == 1


@pytest.mark.yade
@pytest.mark.slow
def test_the_tiny_report_runs_on_a_simulate_config(tmp_path, capsys):
    # examples/yade.toml is the README's `yade-export --config` file: [flow] and [contact] sections, no [dem]
    _needs_yade()
    out_dir = tmp_path / "out"
    code, out, err = _saltation(["report", "--preset", "tiny", "--processes", "1", "--parts", "rebound,sequences",
                                 "--config", str(EXAMPLE.parent / "yade.toml"), "--out", str(out_dir)], capsys)
    assert code == 0, err
    report = json.loads((out_dir / "report.json").read_text())
    assert json.loads(report["environment"]["config"])["params"] == {"flow": {"u_star": 0.07},
                                                                      "contact": {"wet": False}}
    assert all(p["error"] == "" for p in report["parts"]), [p["error"][-300:] for p in report["parts"]]
    doc = json.loads(next((out_dir / "work" / "dem_runs").glob("entries-tiny-*.json")).read_text())
    assert doc["params"]["flow"]["u_star"] == 0.07

