"""Tests of the ``saltation`` command (salt_core.cli) and of the files it writes (salt_core.io).

The CLI runs as a subprocess, as a user runs it: exit codes, one-line errors without a traceback, and the files.
The io part builds a :class:`salt_core.saltation.Trajectory` by hand from small arrays, so that what the files must
contain is known, and needs no trajectory kernel.
"""

import csv
import json
import math
import os
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from salt_core import bed, io
from salt_core.params import SECTIONS, SaltationParams, dumps_toml, load_toml
from salt_core.saltation import COLLISION_COLUMNS, JUMP_COLUMNS, SECTOR_COLUMNS, Trajectory

BED_HEADER = ("sector,sphere,i,j,extension,x_m,y_m,z_m,centre_x_m,centre_z_m,shift_x_m,shift_z_m,theta_rad,y0_m")
PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


def cli(*args, cwd=None):
    """Run ``python -m salt_core.cli args``; returns the CompletedProcess (text)."""
    env = dict(os.environ, PYTHONWARNINGS="default")
    return subprocess.run([sys.executable, "-m", "salt_core.cli", *map(str, args)], capture_output=True, text=True,
                          cwd=cwd, env=env, timeout=120)


def assert_one_line_error(proc, *fragments):
    assert proc.returncode == 2, (proc.returncode, proc.stderr)
    assert "Traceback" not in proc.stderr
    lines = proc.stderr.splitlines()
    assert len(lines) == 1, proc.stderr
    assert lines[0].startswith("saltation"), lines[0]
    assert "error:" in lines[0]
    for fragment in fragments:
        assert fragment in lines[0], (fragment, lines[0])
    assert proc.stdout == ""


# -- saltation compile ------------------------------------------------------------------------------------------

def test_compile_fills_the_cache_that_the_runs_read():
    from salt_core import _jit

    proc = subprocess.run([sys.executable, "-m", "salt_core.cli", "compile"], capture_output=True, text=True,
                          timeout=900)
    assert proc.returncode == 0, proc.stderr
    found = re.fullmatch(r"kernels ready in [\d.]+ s; cache (\S+)\n", proc.stdout)
    assert found and found.group(1) == _jit._cache_dir(), proc.stdout
    # module.function-line.pyXY.nbi: one index per compiled kernel
    cached = {p.name.split(".")[1].rsplit("-", 1)[0] for p in Path(found.group(1)).rglob("*.nbi")}
    assert {"run_trajectory", "_loop", "dp5_step"} <= cached, sorted(cached)


# -- saltation params -------------------------------------------------------------------------------------------

def test_params_prints_every_field_and_the_derived_block():
    proc = cli("params")
    assert proc.returncode == 0, proc.stderr
    assert proc.stderr == ""
    out = proc.stdout
    p = SaltationParams()
    for section, cls in SECTIONS.items():
        assert f"[{section}]" in out.splitlines()
        for name, value in p.to_dict()[section].items():
            assert re.search(rf"^  {re.escape(name)} += {re.escape(repr(value))}", out, re.M), (section, name)
    block = out.split("[derived]\n", 1)[1]
    for name, (value, unit, doc) in p.derived().items():
        assert re.search(rf"^  {name} += {re.escape(f'{value:.6g}')}", block, re.M), name
        assert doc in block
    # the order: sections as in SECTIONS, then [derived] last
    heads = [line for line in out.splitlines() if line.startswith("[")]
    assert heads == [f"[{s}]" for s in SECTIONS] + ["[derived]"]


def test_params_reads_a_config(tmp_path):
    (tmp_path / "c.toml").write_text("[flow]\nu_star = 0.05\n[bed]\nkind = 'cubic'\n")
    proc = cli("params", "--config", tmp_path / "c.toml")
    assert proc.returncode == 0, proc.stderr
    assert re.search(r"^  u_star += 0\.05 m/s", proc.stdout, re.M)
    assert re.search(r"^  kind += 'cubic'", proc.stdout, re.M)


def test_params_unknown_key_is_one_line(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text("[flow]\nustar = 0.03\n")
    proc = cli("params", "--config", bad)
    assert_one_line_error(proc, "saltation params: error:", "unknown key in [flow] 'ustar'",
                          "did you mean 'u_star'?")


def test_params_missing_config_is_one_line(tmp_path):
    proc = cli("params", "--config", tmp_path / "missing.toml")
    assert_one_line_error(proc, "does not exist", "missing.toml")


def test_params_config_is_a_directory_is_one_line(tmp_path):
    proc = cli("params", "--config", tmp_path)
    assert_one_line_error(proc, "cannot be read", "Is a directory")


def test_negative_seed_names_the_option(tmp_path):
    proc = cli("bed", "--seed", "-1", "--out", tmp_path / "b.csv")
    assert_one_line_error(proc, "`--seed` must be a non-negative integer (got -1)")


def test_params_bad_value_is_one_line(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text("[contact]\nrestitution = 1.2\n")
    assert_one_line_error(cli("params", "--config", bad), "`contact.restitution` must be in [0, 1] (got 1.2)")


# -- saltation bed ----------------------------------------------------------------------------------------------

def _read_csv(path):
    with open(path, newline="") as fh:
        rows = list(csv.reader(fh))
    return rows[0], rows[1:]


def test_bed_writes_csv_and_plot(tmp_path):
    proc = cli("bed", "--seed", 1, "--count", 3, "--out", "x.csv", "--plot", "x.png", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert "Traceback" not in proc.stderr
    header, rows = _read_csv(tmp_path / "x.csv")
    assert ",".join(header) == BED_HEADER
    assert len(rows) == 3 * 19
    assert all(len(r) == len(header) for r in rows)
    # integer sector and sphere indices, 19 spheres per sector
    assert [(int(r[0]), int(r[1])) for r in rows] == [(s, k) for s in range(3) for k in range(19)]
    # the numbers are the sectors that build_sector draws from default_rng(seed), exactly (%.17g round trip)
    p = SaltationParams()
    rng = np.random.default_rng(1)
    values = np.array([[float(v) for v in r[5:]] for r in rows])
    for s in range(3):
        sec = bed.build_sector(rng, p.bed.kind, p.bed.diameter, p.sigma, 0.0, 0.0, rings=p.bed.rings,
                               y0_half_range=p.bed.y0_half_range_rel * p.bed.diameter)
        block = values[19 * s:19 * (s + 1)]
        assert [(int(r[2]), int(r[3]), int(r[4])) for r in rows[19 * s:19 * (s + 1)]] == \
            [(i, j, 0) for i, j in sec.sites.tolist()]
        np.testing.assert_array_equal(block[:, 0:3], sec.centres)
        np.testing.assert_array_equal(block[:, 3:9], np.tile([sec.centre_x, sec.centre_z, sec.shift_x, sec.shift_z,
                                                              sec.theta, sec.y0], (19, 1)))
    png = (tmp_path / "x.png").read_bytes()
    assert len(png) > 10_000 and png.startswith(PNG_MAGIC)
    assert "wrote 3 sectors (57 spheres) to x.csv" in proc.stdout


def test_bed_same_seed_same_bytes(tmp_path):
    a = cli("bed", "--seed", 7, "--count", 2, "--out", tmp_path / "a.csv")
    b = cli("bed", "--seed", 7, "--count", 2, "--out", tmp_path / "sub" / "b.csv")   # parents are created
    c = cli("bed", "--seed", 8, "--count", 2, "--out", tmp_path / "c.csv")
    assert a.returncode == b.returncode == c.returncode == 0, (a.stderr, b.stderr, c.stderr)
    data = (tmp_path / "a.csv").read_bytes()
    assert data == (tmp_path / "sub" / "b.csv").read_bytes()
    assert data != (tmp_path / "c.csv").read_bytes()


def test_bed_count_zero_is_one_line(tmp_path):
    proc = cli("bed", "--seed", 1, "--count", 0, "--out", tmp_path / "x.csv")
    assert_one_line_error(proc, "saltation bed: error: `--count` must be an integer in [1, 100000] (got 0)")
    assert not (tmp_path / "x.csv").exists()


def test_bed_out_is_a_directory_is_one_line(tmp_path):
    proc = cli("bed", "--seed", 1, "--out", tmp_path)
    assert_one_line_error(proc, "it is a directory")


@pytest.mark.parametrize("args,fragment", [
    (("bed", "--seed", 1, "--out", "x.csv", "--bogus"), "unrecognized arguments: --bogus"),
    (("bed", "--seed", "one", "--out", "x.csv"), "`--seed` must be a non-negative integer (got 'one')"),
    (("frobnicate",), "invalid choice: 'frobnicate'"),
    (("bed", "--seed", 1, "--count", "many", "--out", "x.csv"), "`--count` must be an integer in [1, 100000] (got 'many')"),
    (("simulate", "--seed", 1, "--jumps", 0, "--out", "run"), "`--jumps` must be an integer >= 1 (got 0)"),
])
def test_bad_command_line_is_one_line(tmp_path, args, fragment):
    proc = cli(*args, cwd=tmp_path)
    assert_one_line_error(proc, fragment)
    assert not (tmp_path / "x.csv").exists()


# -- io: CSV and directories ------------------------------------------------------------------------------------

def test_write_csv_formats_ints_and_full_precision_floats(tmp_path):
    path = io.write_csv(tmp_path / "deep" / "er" / "t.csv", "a,b,x_m", [(1, 2.0, 0.1), (3, -4, 1 / 3)],
                        int_columns=2)
    assert path == tmp_path / "deep" / "er" / "t.csv"
    assert path.read_text() == "a,b,x_m\n1,2,0.10000000000000001\n3,-4,0.33333333333333331\n"
    header, rows = _read_csv(path)
    assert float(rows[1][2]) == 1 / 3   # exact round trip
    # int columns by index; NaN never silently becomes an int
    path = io.write_csv(tmp_path / "u.csv", "x,n", np.array([[2.5, 7.0], [math.nan, math.nan]]), int_columns=[1])
    assert path.read_text() == "x,n\n2.5,7\nnan,nan\n"
    # no rows: the header only
    assert io.write_csv(tmp_path / "e.csv", "a,b", []).read_text() == "a,b\n"


def test_write_csv_errors(tmp_path):
    with pytest.raises(io.OutputError, match=re.escape(f"cannot write CSV file {str(tmp_path)!r}: it is a "
                                                       f"directory")):
        io.write_csv(tmp_path, "a", [(1,)])
    (tmp_path / "f").write_text("")
    with pytest.raises(io.OutputError, match="is a file, not a directory"):
        io.write_csv(tmp_path / "f" / "x.csv", "a", [(1,)])
    with pytest.raises(ValueError, match=re.escape("row 1 of")):
        io.write_csv(tmp_path / "x.csv", "a,b", [(1, 2), (3,)])
    assert issubclass(io.OutputError, ValueError)   # so the CLI prints it as one line
    if os.geteuid() != 0:   # root may write anywhere
        ro = tmp_path / "ro"
        ro.mkdir()
        ro.chmod(0o500)
        with pytest.raises(io.OutputError, match="Permission denied"):
            io.write_csv(ro / "x.csv", "a", [(1,)])


def test_prepare_dir(tmp_path):
    d = io.prepare_dir(str(tmp_path / "a" / "b"))
    assert d == tmp_path / "a" / "b" and d.is_dir()
    assert io.prepare_dir(d) == d   # exists: fine
    (tmp_path / "file").write_text("x")
    with pytest.raises(io.OutputError, match=re.escape(f"output directory {str(tmp_path / 'file')!r} exists as a "
                                                       f"file")):
        io.prepare_dir(tmp_path / "file")
    with pytest.raises(io.OutputError, match="a parent of it is a file"):
        io.prepare_dir(tmp_path / "file" / "sub")


# -- io: figures and the run directory --------------------------------------------------------------------------

def test_plot_sector(tmp_path):
    p = SaltationParams()
    rng = np.random.default_rng(3)
    sec = bed.build_sector(rng, "hexagonal", p.bed.diameter, p.sigma, 0.01, 0.0)
    ext = bed.extend_sector(sec, rng, 0.3, 0.1)
    path = io.plot_sector(tmp_path / "figs" / "s.png", ext, p, n_base=sec.n_spheres)
    assert path.read_bytes().startswith(PNG_MAGIC)
    with pytest.raises(ValueError, match=re.escape("`n_base` must be an integer in [0, 29] for a sector of 29 "
                                                   "spheres (got 30)")):
        io.plot_sector(tmp_path / "t.png", ext, p, n_base=30)
    with pytest.raises(io.OutputError, match="it is a directory"):
        io.plot_sector(tmp_path, sec, p, n_base=19)


def _trajectory(n_jumps, status="max_jumps", path=True):
    """A hand-built run: one sector per bed entry, one collision with sphere 3 in each, straight-line jumps."""
    p = SaltationParams()
    rng = np.random.default_rng(11)
    sectors, spheres, jumps, collisions, points = [], [], [], [], []
    x = t = 0.0
    for s in range(n_jumps + 1):
        sec = bed.build_sector(rng, "hexagonal", p.bed.diameter, p.sigma, x, 0.0)
        row = np.zeros(len(SECTOR_COLUMNS))
        row[SECTOR_COLUMNS.index("t_entry")] = t
        row[SECTOR_COLUMNS.index("centre_x")] = x
        row[SECTOR_COLUMNS.index("first_sphere")] = len(spheres)
        row[SECTOR_COLUMNS.index("n_spheres")] = sec.n_spheres
        row[SECTOR_COLUMNS.index("outcome")] = 1
        sectors.append(row)
        spheres.extend([s, *sec.sites[k], *sec.centres[k], 0] for k in range(sec.n_spheres))
        c = np.zeros(len(COLLISION_COLUMNS))
        c[[COLLISION_COLUMNS.index(n) for n in ("t", "sector", "sphere", "simultaneous")]] = (t, s, 3, 1)
        collisions.append(c)
        if s < n_jumps:
            length, duration = 0.02 * (s + 1), 0.1
            j = np.zeros(len(JUMP_COLUMNS))
            for name, v in (("t_start", t), ("t_end", t + duration), ("x_start", x), ("x_end", x + length),
                            ("length", length), ("lateral_shift", 1e-3 * (-1) ** s), ("duration", duration),
                            ("height", 2e-3 * (s + 1)), ("mean_velocity", length / duration),
                            ("impact_angle", 10.0 + s), ("rebound_angle", 30.0 - s), ("takeoff_collisions", 1),
                            ("sector", s)):
                j[JUMP_COLUMNS.index(name)] = v
            jumps.append(j)
            points.extend([t + duration * f, x + length * f, 6e-3 + 2e-3 * math.sin(math.pi * f), 0.0]
                          for f in np.linspace(0.0, 1.0, 9))
            x += length
            t += duration
    return Trajectory(status=status, reason="", t_end=t, final_state=np.zeros(9),
                      jumps=np.array(jumps).reshape(-1, len(JUMP_COLUMNS)),
                      collisions=np.array(collisions).reshape(-1, len(COLLISION_COLUMNS)),
                      sectors=np.array(sectors).reshape(-1, len(SECTOR_COLUMNS)),
                      spheres=np.array(spheres, dtype=float).reshape(-1, 7),
                      path=np.array(points if path else []).reshape(-1, 4),
                      counters={"jumps": n_jumps, "collisions": n_jumps + 1, "sectors": n_jumps + 1}, params=p)


def test_write_run(tmp_path):
    run = _trajectory(3)
    text = dumps_toml(run.params)
    entropy = 2**100 + 12345
    written = io.write_run(tmp_path / "out", run, seed_entropy=entropy, wall_time=1.25, params_toml=text)
    out = tmp_path / "out"
    assert {p.name for p in out.iterdir()} == {"jumps.csv", "collisions.csv", "sectors.csv", "spheres.csv",
                                              "params.toml", "summary.json", "trajectory.png"}
    assert set(written) == {"jumps", "collisions", "sectors", "spheres", "params", "summary", "figure"}

    header, rows = _read_csv(out / "jumps.csv")
    assert len(header) == len(JUMP_COLUMNS) and len(rows) == 3
    for name in ("t_start_s", "length_m", "lateral_shift_m", "duration_s", "height_m", "mean_velocity_m_per_s",
                 "impact_angle_deg", "rebound_angle_deg", "takeoff_collisions", "sector"):
        assert name in header
    np.testing.assert_array_equal(np.array(rows, dtype=float), run.jumps)
    assert rows[2][header.index("sector")] == "2"   # integer columns without a decimal point
    header, rows = _read_csv(out / "collisions.csv")
    assert header[:3] == ["t_s", "sector", "sphere"] and "vx_after_m_per_s" in header and "wz_rad_per_s" in header
    mode = header.index("mode")
    assert [r[mode] for r in rows] == ["free"] * 4   # codes are written as names
    numbers = [[v for k, v in enumerate(r) if k != mode] for r in rows]
    np.testing.assert_array_equal(np.array(numbers, dtype=float), np.delete(run.collisions, mode, axis=1))
    header, rows = _read_csv(out / "sectors.csv")
    assert len(header) == len(SECTOR_COLUMNS) and "theta_rad" in header and "first_sphere" in header
    outcome = header.index("outcome")
    assert [r[outcome] for r in rows] == ["left_zone"] * 4
    numbers = [[v for k, v in enumerate(r) if k != outcome] for r in rows]
    np.testing.assert_array_equal(np.array(numbers, dtype=float), np.delete(run.sectors, outcome, axis=1))
    header, rows = _read_csv(out / "spheres.csv")
    assert header == ["sector", "sphere", "i", "j", "x_m", "y_m", "z_m", "layer"] and len(rows) == 4 * 19
    values = np.array(rows, dtype=float)
    np.testing.assert_array_equal(values[:, [0, 2, 3, 4, 5, 6, 7]], run.spheres)
    assert values[:, 1].tolist() == list(range(19)) * 4   # the index within the sector, as in collisions.csv

    assert (out / "params.toml").read_text() == text
    assert load_toml(out / "params.toml") == run.params
    summary = json.loads((out / "summary.json").read_text())
    assert summary["seed_entropy"] == str(entropy)
    assert summary["params"] == run.params.to_dict()
    assert summary["derived"]["shields_number"]["value"] == run.params.shields_number
    assert summary["status"] == "max_jumps" and summary["message"] == run.message
    assert summary["counters"] == run.counters and summary["wall_time_s"] == 1.25
    assert summary["t_end_s"] == pytest.approx(0.3)
    from importlib.metadata import version
    assert summary["version"] == version("saltation")
    assert summary["statistics"]["counts"]["jumps"] == 3
    assert summary["statistics"]["jumps"]["length"]["mean"] == pytest.approx(0.04)
    assert summary["files"] == {"jumps": "jumps.csv", "collisions": "collisions.csv", "sectors": "sectors.csv",
                                "spheres": "spheres.csv", "params": "params.toml", "summary": "summary.json",
                                "figure": "trajectory.png"}
    assert summary["names"]["collisions.csv mode"] == ["free", "rolling", "sliding", "groove"]
    assert (out / "trajectory.png").read_bytes().startswith(PNG_MAGIC)
    # the spheres hit: row first_sphere(s) + 3 of every sector
    assert io._collision_sphere_rows(run).tolist() == [19 * s + 3 for s in range(4)]


def test_write_run_with_nothing_recorded(tmp_path):
    run = _trajectory(0, status="stuck", path=False)
    run.collisions = run.collisions[:0]
    io.write_run(tmp_path, run, seed_entropy=None, wall_time=0.0, params_toml="")
    assert (tmp_path / "jumps.csv").read_text() == io.column_header(JUMP_COLUMNS, io.JUMP_UNITS) + "\n"
    summary = json.loads((tmp_path / "summary.json").read_text())   # strict JSON: NaN is written as null
    assert summary["seed_entropy"] is None
    assert summary["statistics"]["jumps"]["length"] == {"mean": None, "std": None, "ci_low": None,
                                                        "ci_high": None, "n": 0, "unit": "m"}
    assert (tmp_path / "trajectory.png").stat().st_size > 0
    run.spheres = run.spheres[:0]
    run.sectors = run.sectors[:0]
    io.write_run(tmp_path / "empty", run, seed_entropy=3, wall_time=0.0, params_toml="")
    assert (tmp_path / "empty" / "trajectory.png").stat().st_size > 0
    (tmp_path / "taken").write_text("")
    with pytest.raises(io.OutputError, match="exists as a file"):
        io.write_run(tmp_path / "taken", run, seed_entropy=3, wall_time=0.0, params_toml="")


# -- saltation simulate (needs the compiled trajectory kernel) --------------------------------------------------

@pytest.mark.slow
def test_simulate_three_jumps(tmp_path):
    proc = cli("simulate", "--seed", 1, "--jumps", 3, "--out", tmp_path / "run")
    assert proc.returncode == 0, proc.stderr
    out = tmp_path / "run"
    for name in ("jumps.csv", "collisions.csv", "sectors.csv", "spheres.csv", "params.toml", "summary.json",
                 "trajectory.png"):
        assert (out / name).stat().st_size > 0, name
    summary = json.loads((out / "summary.json").read_text())
    assert summary["params"]["numerics"]["max_jumps"] == 3
    assert summary["counters"]["jumps"] <= 3
    assert summary["seed_entropy"] == "1"
