"""The contract of the ``saltation`` command and of the Python entry points, as one table of bad inputs.

Every case is something a user can get wrong. A CLI case must end with exit code 2 and exactly one line on stderr,
``saltation CMD: error: ...``, that holds the expected text (the option, the value, what is allowed), no traceback,
nothing on stdout, and no file written or changed. A Python case must raise the expected exception with the
expected message. The CLI runs in-process (``comparisons.cli.main``) for speed; the tests at the end run real
processes for the exit codes that need one (Ctrl-C, a failed run).
"""

import json
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from salt_core import io
from salt_core.params import SaltationParams, load_toml, params_from_dict
from salt_core.saltation import bed_entries, simulate
from waiting import wait_until

DIR = object()   # a file-table value: make a directory

# -- a valid scene file, to be corrupted ------------------------------------------------------------------------


def _scene_doc():
    from yade_scenes.export import FORMAT
    from yade_scenes.spec import ContactLaw, SceneSpec
    law = ContactLaw(e=0.65, mu=0.1, beta0=0.0, tc=1e-5, et=0.5)
    s = SceneSpec(name="s", d_s=0.01, rho_s=2650.0, state0=(0,) * 9, contact=law, dt=1e-7, t_max=0.01)
    return {"format": FORMAT, "units": "SI", "about": {}, "scenes": [s.to_json()]}


def _scenes(mutate):
    doc = _scene_doc()
    mutate(doc)
    return json.dumps(doc)


def _drop(key):
    def mutate(doc):
        del doc["scenes"][0][key]
    return mutate


def _set(key, value):
    def mutate(doc):
        doc["scenes"][0][key] = value
    return mutate


def _twice(doc):
    doc["scenes"].append(dict(doc["scenes"][0]))


TOML = {
    "restitution": "[contact]\nrestitution = 1.2\n",
    "ustar": "[flow]\nustar = 0.03\n",
    "section": "[flwo]\nu_star = 0.03\n",
    "syntax": "[flow\nu_star = 0.03\n",
    "string": "[flow]\nu_star = 'fast'\n",
    "rings": "[bed]\nrings = 2.5\n",
    "kind": "[bed]\nkind = 'square'\n",
    "table": "flow = 5\n",
    "wet": "[contact]\nwet = 1\n",
    "light": "[particle]\ndensity = 500.0\n",
    "nan": "[particle]\ndiameter = nan\n",
    "inf": "[flow]\nu_star = inf\n",
    "basset": "[forces]\nbasset = true\nbasset_window = 0.5\n",
    "basset_ok": "[forces]\nbasset = true\n",
    "wet_ok": "[contact]\nwet = true\n",
    "jumps": "[numerics]\nmax_jumps = 0\n",
}

_GRID = '[grid]\n"flow.u_star" = [0.1]\n'
SWEEP = {
    "ok": _GRID,
    "top": '[gird]\n"flow.u_star" = [0.1]\n',
    "setting": "[sweep]\nrun = 3\n" + _GRID,
    "runs": "[sweep]\nruns = 0\n" + _GRID,
    "confidence": "[sweep]\nconfidence = 95\n" + _GRID,
    "scalar": '[grid]\n"flow.u_star" = 0.1\n',
    "name": "[grid]\nu_star = [0.1]\n",
    "key": "[grid]\nflow.ustar = [0.1]\n",
    "value": '[grid]\n"flow.u_star" = [0.1, 5.0]\n',
    "uneven": '[[points]]\n"flow.u_star" = 0.1\n[[points]]\n"contact.restitution" = 0.5\n',
    "base": "[base.contact]\nrestitution = 1.2\n" + _GRID,
    "base_config": '[base]\nconfig = "base.toml"\n' + _GRID,
}

# (id, argv, files, expected text in the one error line)
CLI_CASES = [
    # the command itself
    ("no-such-command", ["frobnicate"], {}, "invalid choice: 'frobnicate'"),
    ("unknown-global-option", ["--bogus"], {}, "unrecognized arguments: --bogus"),
    # params
    ("params-missing-config", ["params", "--config", "missing.toml"], {}, "config file 'missing.toml' does not exist"),
    ("params-config-dir", ["params", "--config", "d"], {"d": DIR}, "config file 'd' cannot be read: Is a directory"),
    ("params-empty-config", ["params", "--config", ""], {}, "config file '' does not exist"),
    ("params-toml-syntax", ["params", "--config", "c.toml"], {"c.toml": TOML["syntax"]},
     "config file 'c.toml' is not valid TOML"),
    ("params-binary-config", ["params", "--config", "c.toml"], {"c.toml": b"\xff\xfe\x00bad"},
     "config file 'c.toml' is not valid TOML"),
    ("params-unknown-key", ["params", "--config", "c.toml"], {"c.toml": TOML["ustar"]},
     "unknown key in [flow] 'ustar'; did you mean 'u_star'?"),
    ("params-unknown-section", ["params", "--config", "c.toml"], {"c.toml": TOML["section"]},
     "unknown section 'flwo'; did you mean 'flow'?"),
    ("params-restitution", ["params", "--config", "c.toml"], {"c.toml": TOML["restitution"]},
     "`contact.restitution` must be in [0, 1] (got 1.2)"),
    ("params-string", ["params", "--config", "c.toml"], {"c.toml": TOML["string"]},
     "`flow.u_star` must be a number in m/s (got 'fast')"),
    ("params-rings", ["params", "--config", "c.toml"], {"c.toml": TOML["rings"]},
     "`bed.rings` must be an integer (got 2.5)"),
    ("params-kind", ["params", "--config", "c.toml"], {"c.toml": TOML["kind"]},
     "`bed.kind` must be one of 'hexagonal', 'cubic' (got 'square')"),
    ("params-table", ["params", "--config", "c.toml"], {"c.toml": TOML["table"]},
     "[flow] must be a table of parameters (got 5)"),
    ("params-wet", ["params", "--config", "c.toml"], {"c.toml": TOML["wet"]},
     "`contact.wet` must be true or false (got 1)"),
    ("params-light", ["params", "--config", "c.toml"], {"c.toml": TOML["light"]},
     "`particle.density` must exceed `fluid.density` = 998.2 kg/m^3 (got 500 kg/m^3)"),
    ("params-nan", ["params", "--config", "c.toml"], {"c.toml": TOML["nan"]},
     "`particle.diameter` must be finite (got nan)"),
    ("params-inf", ["params", "--config", "c.toml"], {"c.toml": TOML["inf"]}, "`flow.u_star` must be finite (got inf)"),
    ("params-basset-window", ["params", "--config", "c.toml"], {"c.toml": TOML["basset"]},
     "`forces.basset_window` must be at most a tenth of `forces.basset_history` (got 0.5 s and 1 s)"),
    ("params-max-jumps", ["params", "--config", "c.toml"], {"c.toml": TOML["jumps"]},
     "`numerics.max_jumps` must be in [1, 1e+07] (got 0)"),
    ("params-positional", ["params", "extra"], {}, "unrecognized arguments: extra"),
    # bed
    ("bed-seed-negative", ["bed", "--seed", "-1", "--out", "b.csv"], {},
     "`--seed` must be a non-negative integer (got -1)"),
    ("bed-seed-word", ["bed", "--seed", "one", "--out", "b.csv"], {},
     "`--seed` must be a non-negative integer (got 'one')"),
    ("bed-seed-fraction", ["bed", "--seed", "1.5", "--out", "b.csv"], {},
     "`--seed` must be a non-negative integer (got '1.5')"),
    ("bed-count-zero", ["bed", "--count", "0", "--out", "b.csv"], {},
     "`--count` must be an integer in [1, 100000] (got 0)"),
    ("bed-count-huge", ["bed", "--count", "100001", "--out", "b.csv"], {},
     "`--count` must be an integer in [1, 100000] (got 100001)"),
    ("bed-count-word", ["bed", "--count", "many", "--out", "b.csv"], {},
     "`--count` must be an integer in [1, 100000] (got 'many')"),
    ("bed-extensions-negative", ["bed", "--extensions", "-1", "--out", "b.csv"], {},
     "`--extensions` must be an integer in [0, 50] (got -1)"),
    ("bed-extensions-huge", ["bed", "--extensions", "51", "--out", "b.csv"], {},
     "`--extensions` must be an integer in [0, 50] (got 51)"),
    ("bed-out-empty", ["bed", "--out", ""], {}, "`--out` must name a path (got '')"),
    ("bed-out-dot", ["bed", "--out", "."], {}, "the CSV file path must name a file (got '.')"),
    ("bed-out-dir", ["bed", "--out", "d"], {"d": DIR},
     "cannot write CSV file 'd': it is a directory; give a file name"),
    ("bed-out-under-file", ["bed", "--out", "f/b.csv"], {"f": "x"},
     "cannot write CSV file 'f/b.csv': a parent, "),
    ("bed-out-no-value", ["bed", "--out"], {}, "argument --out: expected one argument"),
    ("bed-out-missing", ["bed", "--seed", "1"], {}, "the following arguments are required: --out"),
    ("bed-plot-empty", ["bed", "--out", "b.csv", "--plot", ""], {}, "`--plot` must name a path (got '')"),
    ("bed-plot-dir", ["bed", "--out", "b.csv", "--plot", "d"], {"d": DIR},
     "cannot write figure 'd': it is a directory; give a file name"),
    ("bed-plot-is-out", ["bed", "--out", "b.csv", "--plot", "b.csv"], {},
     "`--plot` must differ from `--out` (both 'b.csv')"),
    ("bed-bad-config", ["bed", "--out", "b.csv", "--config", "c.toml"], {"c.toml": TOML["restitution"]},
     "`contact.restitution` must be in [0, 1] (got 1.2)"),
    ("bed-unknown-option", ["bed", "--out", "b.csv", "--bogus"], {}, "unrecognized arguments: --bogus"),
    # simulate
    ("simulate-ustar-nan", ["simulate", "--u-star", "nan", "--out", "r"], {},
     "`--u-star` must be a finite number m/s (got nan)"),
    ("simulate-ustar-inf", ["simulate", "--u-star", "inf", "--out", "r"], {},
     "`--u-star` must be a finite number m/s (got inf)"),
    ("simulate-ustar-word", ["simulate", "--u-star", "fast", "--out", "r"], {},
     "`--u-star` must be a finite number m/s (got 'fast')"),
    ("simulate-ustar-negative", ["simulate", "--u-star=-0.1", "--out", "r"], {},
     "`--u-star` (flow.u_star) must be in [0, 2] m/s (got -0.1 m/s)"),
    ("simulate-ustar-large", ["simulate", "--u-star", "5", "--out", "r"], {},
     "`--u-star` (flow.u_star) must be in [0, 2] m/s (got 5.0 m/s)"),
    ("simulate-jumps-zero", ["simulate", "--jumps", "0", "--out", "r"], {},
     "`--jumps` must be an integer >= 1 (got 0)"),
    ("simulate-jumps-float", ["simulate", "--jumps", "1e3", "--out", "r"], {},
     "`--jumps` must be an integer >= 1 (got '1e3')"),
    ("simulate-jumps-huge", ["simulate", "--jumps", "20000000", "--out", "r"], {},
     "`--jumps` (numerics.max_jumps) must be in [1, 1e+07] (got 20000000)"),
    ("simulate-seed-negative", ["simulate", "--seed", "-3", "--out", "r"], {},
     "`--seed` must be a non-negative integer (got -3)"),
    ("simulate-out-empty", ["simulate", "--out", ""], {}, "`--out` must name a path (got '')"),
    ("simulate-out-dot", ["simulate", "--out", "."], {},
     "output directory '.' is the working directory or one above it; name a new directory for the run"),
    ("simulate-out-parent", ["simulate", "--out", ".."], {},
     "output directory '..' is the working directory or one above it"),
    ("simulate-out-file", ["simulate", "--out", "r"], {"r": "x"},
     "output directory 'r' exists as a file; choose another path or remove it"),
    ("simulate-out-foreign-dir", ["simulate", "--out", "r"], {"r": DIR, "r/notes.txt": "mine"},
     "output directory 'r' holds files that are not a run's (e.g. 'notes.txt'); choose a new directory or empty it"),
    ("simulate-out-subdir", ["simulate", "--out", "r"], {"r": DIR, "r/sub": DIR},
     "output directory 'r' holds files that are not a run's (e.g. 'sub')"),
    ("simulate-out-under-file", ["simulate", "--out", "f/r"], {"f": "x"},
     "cannot write the output directory 'f/r': a parent, "),
    ("simulate-missing-config", ["simulate", "--config", "no.toml", "--out", "r"], {},
     "config file 'no.toml' does not exist"),
    ("simulate-light", ["simulate", "--config", "c.toml", "--out", "r"], {"c.toml": TOML["light"]},
     "`particle.density` must exceed `fluid.density`"),
    ("simulate-config-jumps", ["simulate", "--config", "c.toml", "--out", "r"], {"c.toml": TOML["jumps"]},
     "`numerics.max_jumps` must be in [1, 1e+07] (got 0)"),
    ("simulate-out-missing", ["simulate", "--seed", "1"], {}, "the following arguments are required: --out"),
    # yade-export
    ("export-entries-zero", ["yade-export", "--entries", "0", "--out", "e"], {},
     "`--entries` must be an integer in [1, 10000] (got 0)"),
    ("export-entries-huge", ["yade-export", "--entries", "10001", "--out", "e"], {},
     "`--entries` must be an integer in [1, 10000] (got 10001)"),
    ("export-entries-word", ["yade-export", "--entries", "x", "--out", "e"], {},
     "`--entries` must be an integer in [1, 10000] (got 'x')"),
    ("export-tc-zero", ["yade-export", "--tc", "0", "--out", "e"], {}, "`--tc` must be a number > 0 s (got 0)"),
    ("export-tc-negative", ["yade-export", "--tc=-1", "--out", "e"], {}, "`--tc` must be a number > 0 s (got -1)"),
    ("export-tc-nan", ["yade-export", "--tc", "nan", "--out", "e"], {}, "`--tc` must be a number > 0 s (got nan)"),
    ("export-dt-fraction", ["yade-export", "--dt-fraction", "10", "--out", "e"], {},
     "`--dt-fraction` must be a number >= 20 (got 10)"),
    ("export-dt-fraction-inf", ["yade-export", "--dt-fraction", "inf", "--out", "e"], {},
     "`--dt-fraction` must be a number >= 20 (got inf)"),
    ("export-t-max-zero", ["yade-export", "--t-max", "0", "--out", "e"], {},
     "`--t-max` must be a number > 0 s (got 0)"),
    ("export-t-max-nan", ["yade-export", "--t-max", "nan", "--out", "e"], {},
     "`--t-max` must be a number > 0 s (got nan)"),
    ("export-law", ["yade-export", "--law", "foo", "--out", "e"], {},
     "argument --law: invalid choice: 'foo' (choose from 'viscel', 'hertz')"),
    ("export-margin-negative", ["yade-export", "--margin-rings", "-1", "--out", "e"], {},
     "`--margin-rings` must be an integer in [0, 5] (got -1)"),
    ("export-margin-huge", ["yade-export", "--margin-rings", "9", "--out", "e"], {},
     "`--margin-rings` must be an integer in [0, 5] (got 9)"),
    ("export-inertia", ["yade-export", "--contact-inertia", "x", "--out", "e"], {},
     "argument --contact-inertia: invalid choice: 'x' (choose from 'm', 'M')"),
    ("export-out-empty", ["yade-export", "--out", ""], {}, "`--out` must name a path (got '')"),
    ("export-out-file", ["yade-export", "--out", "f"], {"f": "x"},
     "`--out` must be a directory (got 'f', which is a file); choose another path"),
    ("export-out-dot", ["yade-export", "--out", "."], {},
     "`--out` must name a directory for the scenes, not the working directory (got '.')"),
    ("export-out-results", ["yade-export", "--out", "e"], {"e": DIR, "e/results.json": "{}"},
     "`--out` 'e' holds results.json of earlier scenes, which new scenes would leave stale"),
    ("export-out-under-file", ["yade-export", "--out", "f/e"], {"f": "x"},
     "cannot write scene file 'f/e/scenes.json': a parent, "),
    ("export-missing-config", ["yade-export", "--config", "no.toml", "--out", "e"], {},
     "config file 'no.toml' does not exist"),
    ("export-bad-config", ["yade-export", "--config", "c.toml", "--out", "e"], {"c.toml": TOML["restitution"]},
     "`contact.restitution` must be in [0, 1] (got 1.2)"),
    ("export-basset", ["yade-export", "--config", "c.toml", "--out", "e"], {"c.toml": TOML["basset_ok"]},
     "yade-export cannot reproduce `forces.basset` = true"),
    ("export-wet", ["yade-export", "--config", "c.toml", "--out", "e"], {"c.toml": TOML["wet_ok"]},
     "yade-export cannot reproduce `contact.wet` = true"),
    ("export-seed", ["yade-export", "--seed", "-1", "--out", "e"], {},
     "`--seed` must be a non-negative integer (got -1)"),
    ("export-out-missing", ["yade-export"], {}, "the following arguments are required: --out"),
    # yade-run
    ("run-no-scenes", ["yade-run", "e"], {"e": DIR},
     "e/scenes.json does not exist: run `saltation yade-export --out e` first"),
    ("run-missing-dir", ["yade-run", "nowhere"], {}, "nowhere/scenes.json does not exist"),
    ("run-dir-empty", ["yade-run", ""], {}, "`DIR` must name the directory written by yade-export (got '')"),
    ("run-dir-file", ["yade-run", "f"], {"f": "x"},
     "`DIR` must be the directory written by yade-export (got 'f', which is a file)"),
    ("run-scenes-dir", ["yade-run", "e"], {"e": DIR, "e/scenes.json": DIR},
     "e/scenes.json is a directory, not a scene file; run `saltation yade-export` again"),
    ("run-scenes-list", ["yade-run", "e"], {"e": DIR, "e/scenes.json": "[1, 2]"},
     "e/scenes.json is not a scene file: it holds a JSON list, not an object with 'format' and 'scenes'"),
    ("run-scenes-truncated", ["yade-run", "e"], {"e": DIR, "e/scenes.json": _scenes(lambda d: None)[:-40]},
     "e/scenes.json is not valid JSON (line 1, column"),
    ("run-scenes-empty-file", ["yade-run", "e"], {"e": DIR, "e/scenes.json": ""},
     "e/scenes.json is not valid JSON (line 1, column 1: Expecting value); it may be truncated"),
    ("run-scenes-binary", ["yade-run", "e"], {"e": DIR, "e/scenes.json": b"\xff\xfe\x00"},
     "e/scenes.json is not a scene file: it is not UTF-8 text"),
    ("run-scenes-format", ["yade-run", "e"], {"e": DIR, "e/scenes.json": '{"format": "other/1", "scenes": []}'},
     "e/scenes.json is not a scene file (format 'other/1', expected "),
    ("run-scenes-none", ["yade-run", "e"], {"e": DIR, "e/scenes.json": _scenes(lambda d: d.update(scenes=[]))},
     "e/scenes.json holds no scenes ('scenes' must be a non-empty list, got list)"),
    ("run-scenes-not-list", ["yade-run", "e"], {"e": DIR, "e/scenes.json": _scenes(lambda d: d.update(scenes=3))},
     "e/scenes.json holds no scenes ('scenes' must be a non-empty list, got int)"),
    ("run-scene-not-object", ["yade-run", "e"],
     {"e": DIR, "e/scenes.json": _scenes(lambda d: d.update(scenes=["x"]))},
     "e/scenes.json: scene 0 is a JSON str, not an object"),
    ("run-scene-lacks-field", ["yade-run", "e"], {"e": DIR, "e/scenes.json": _scenes(_drop("d_s"))},
     "e/scenes.json: scene 0 ('s') has fields that a scene cannot have (missing 1 required"),
    ("run-scene-unknown-field", ["yade-run", "e"], {"e": DIR, "e/scenes.json": _scenes(_set("colour", "red"))},
     "e/scenes.json: scene 0 ('s') has fields that a scene cannot have (got an unexpected keyword argument 'colour')"),
    ("run-scene-bad-value", ["yade-run", "e"], {"e": DIR, "e/scenes.json": _scenes(_set("d_s", -1.0))},
     "e/scenes.json: scene 0 ('s') has a bad value (`d_s` must be a positive finite number [m] (got -1.0))"),
    ("run-scene-null-contact", ["yade-run", "e"], {"e": DIR, "e/scenes.json": _scenes(_set("contact", None))},
     "e/scenes.json: scene 0 ('s') has a bad value"),
    ("run-scene-short-state", ["yade-run", "e"], {"e": DIR, "e/scenes.json": _scenes(_set("state0", [0, 0]))},
     "e/scenes.json: scene 0 ('s') has a bad value"),
    ("run-scene-names", ["yade-run", "e"], {"e": DIR, "e/scenes.json": _scenes(_twice)},
     "e/scenes.json: scene names must be unique"),
    ("run-timeout-zero", ["yade-run", "e", "--timeout", "0"], {"e": DIR, "e/scenes.json": _scenes(lambda d: None)},
     "`--timeout` must be a number > 0 s (got 0)"),
    ("run-timeout-negative", ["yade-run", "e", "--timeout=-5"], {"e": DIR},
     "`--timeout` must be a number > 0 s (got -5)"),
    ("run-timeout-nan", ["yade-run", "e", "--timeout", "nan"], {"e": DIR},
     "`--timeout` must be a number > 0 s (got nan)"),
    ("run-timeout-inf", ["yade-run", "e", "--timeout", "inf"], {"e": DIR},
     "`--timeout` must be a number > 0 s (got inf)"),
    ("run-processes-zero", ["yade-run", "e", "--processes", "0"], {"e": DIR},
     "`--processes` must be an integer in [1, 64] (got 0)"),
    ("run-processes-huge", ["yade-run", "e", "--processes", "100"], {"e": DIR},
     "`--processes` must be an integer in [1, 64] (got 100)"),
    ("run-processes-word", ["yade-run", "e", "--processes", "two"], {"e": DIR},
     "`--processes` must be an integer in [1, 64] (got 'two')"),
    ("run-dir-missing", ["yade-run"], {}, "the following arguments are required: DIR"),
    # report
    ("report-preset", ["report", "--preset", "huge"], {}, "argument --preset: invalid choice: 'huge'"),
    ("report-seed", ["report", "--seed", "-1"], {}, "`--seed` must be a non-negative integer (got -1)"),
    ("report-processes", ["report", "--processes", "0"], {}, "`--processes` must be an integer >= 1 (got 0)"),
    ("report-out-file", ["report", "--out", "f"], {"f": "x"}, "`--out` must be a directory (got 'f', which is a file)"),
    ("report-out-empty", ["report", "--out", ""], {}, "`--out` must name a path (got '')"),
    ("report-config-missing", ["report", "--config", "r.toml"], {}, "report config 'r.toml' does not exist"),
    ("report-config-syntax", ["report", "--config", "r.toml"], {"r.toml": "[dem\n"},
     "report config 'r.toml' is not valid TOML"),
    ("report-config-table", ["report", "--config", "r.toml"], {"r.toml": "[stiking]\ntc = 1e-4\n"},
     "unknown key 'stiking' in the report config; did you mean 'sticking'?"),
    ("report-config-key", ["report", "--config", "r.toml"], {"r.toml": "[sticking]\ntcc = 1e-4\n"},
     "unknown key 'tcc' in [sticking]; did you mean 'tc'?"),
    ("report-config-tc", ["report", "--config", "r.toml"], {"r.toml": "[sticking]\ntc = 0.5\n"},
     "[sticking] `tc` must be a number in (0, 0.01] s (got 0.5 s)"),
    ("report-config-entries", ["report", "--config", "r.toml"], {"r.toml": "[dem]\nn_entries = 2.5\n"},
     "[dem] `n_entries` must be an integer in [1, 100000] (got 2.5)"),
    ("report-config-u-stars", ["report", "--config", "r.toml"], {"r.toml": "[sticking]\nyade_u_stars = [0.05, -1]\n"},
     "[sticking] `yade_u_stars` must be a non-empty list of numbers in (0, 1] m/s (got [0.05, -1])"),
    ("report-config-u-star", ["report", "--config", "r.toml"], {"r.toml": "[dem]\nu_star = 'fast'\n"},
     "[dem] `u_star` must be a number in (0, 1] m/s (got 'fast')"),
    ("report-config-not-table", ["report", "--config", "r.toml"], {"r.toml": "dem = 5\n"},
     "[dem] must be a table of settings (got 5)"),
    ("report-config-reference-tc", ["report", "--config", "r.toml"], {"r.toml": "[dem]\nreference_tc = -1\n"},
     "[dem] `reference_tc` must be a number in (0, 0.001] or 0 s (got -1 s)"),
    ("report-config-reference-longer", ["report", "--config", "r.toml"],
     {"r.toml": "[dem]\ntc = 1e-5\nreference_tc = 2e-5\n"},
     "[dem] `reference_tc` must be shorter than `tc` (got 2e-05 s and 1e-05 s)"),
    ("report-config-same-tc", ["report", "--config", "r.toml"], {"r.toml": "[sticking]\ntc = 1e-4\ntc_check = 1e-4\n"},
     "[sticking] `tc_check` must differ from `tc` (got 0.0001 s for both)"),
    ("report-resume-other-config", ["report", "--resume", "--out", "o", "--config", "r.toml"],
     {"r.toml": "[dem]\nn_entries = 3\n",
      "o/report.json": '{"environment": {"preset": "quick", "seed": "20261212"}}'},
     "`--resume`: 'o' holds a report of another `--config`"),
    # a scheduler address that does not parse, or whose port refuses: at once, without a Dask client
    ("report-scheduler-malformed", ["report", "--scheduler", "notanaddress"], {},
     "`--scheduler` must be the address of a Dask scheduler, e.g. tcp://host:8786 (got 'notanaddress': missing "
     "port number in address 'notanaddress')"),
    ("report-scheduler-refused", ["report", "--scheduler", "tcp://127.0.0.1:9"], {},
     "cannot reach the Dask scheduler at `--scheduler` 'tcp://127.0.0.1:9': connection refused after"),
    ("sweep-scheduler-malformed", ["sweep", "--config", "s.toml", "--out", "o", "--scheduler", "tcp://h:99999"],
     {"s.toml": SWEEP["ok"]}, "`--scheduler` must be the address of a Dask scheduler, e.g. tcp://host:8786 (got "
     "'tcp://h:99999': host 'h', port 99999)"),
    ("sweep-scheduler-scheme", ["sweep", "--config", "s.toml", "--out", "o", "--scheduler", "ucx://h:8786"],
     {"s.toml": SWEEP["ok"]}, "(got 'ucx://h:8786': the scheme 'ucx' is not supported; tcp is)"),
    ("sweep-scheduler-refused", ["sweep", "--config", "s.toml", "--out", "o", "--scheduler", "tcp://127.0.0.1:9"],
     {"s.toml": SWEEP["ok"]}, "cannot reach the Dask scheduler at `--scheduler` 'tcp://127.0.0.1:9': connection "
     "refused after"),
    # compare
    ("compare-missing", ["compare", "nowhere"], {}, "`DIR` must be a report directory (got 'nowhere', which does not exist)"),
    ("compare-file", ["compare", "f"], {"f": "x"}, "`DIR` must be a report directory (got 'f', which is a file)"),
    ("compare-empty", ["compare", "d"], {"d": DIR}, "`DIR` 'd' holds no finished part among rebound, sequences, "
                                                  "sticking, speed"),
    ("compare-parts", ["compare", "d", "--parts", "beds"], {"d": DIR},
     "`--parts` must be a comma-separated list of rebound, sequences, sticking, speed (got 'beds')"),
    ("compare-broken", ["compare", "d"], {"d/sections/rebound.json": "{"}, "cannot be read as a report section"),
    # sweep
    ("sweep-config-missing", ["sweep", "--out", "o"], {}, "the following arguments are required: --config"),
    ("sweep-config-file-missing", ["sweep", "--config", "s.toml", "--out", "o"], {},
     "sweep file 's.toml' does not exist"),
    ("sweep-toml-syntax", ["sweep", "--config", "s.toml", "--out", "o"], {"s.toml": "[grid\n"},
     "sweep file 's.toml' is not valid TOML"),
    ("sweep-top-key", ["sweep", "--config", "s.toml", "--out", "o"], {"s.toml": SWEEP["top"]},
     "unknown key 'gird' in the sweep file; did you mean 'grid'?"),
    ("sweep-setting", ["sweep", "--config", "s.toml", "--out", "o"], {"s.toml": SWEEP["setting"]},
     "unknown key 'run' in [sweep]; did you mean 'runs'?"),
    ("sweep-runs-zero", ["sweep", "--config", "s.toml", "--out", "o"], {"s.toml": SWEEP["runs"]},
     "[sweep] `runs` must be an integer in [1, 1e7] (got 0)"),
    ("sweep-confidence", ["sweep", "--config", "s.toml", "--out", "o"], {"s.toml": SWEEP["confidence"]},
     "[sweep] `confidence` must be a number in (0, 1) (got 95)"),
    ("sweep-no-points", ["sweep", "--config", "s.toml", "--out", "o"], {"s.toml": "[sweep]\nruns = 2\n"},
     "give the points as exactly one of [grid] (every combination) and [[points]] (one by one); it has neither"),
    ("sweep-grid-scalar", ["sweep", "--config", "s.toml", "--out", "o"], {"s.toml": SWEEP["scalar"]},
     "[grid]: `flow.u_star` must be a non-empty array of values (got 0.1)"),
    ("sweep-grid-name", ["sweep", "--config", "s.toml", "--out", "o"], {"s.toml": SWEEP["name"]},
     "[grid]: `u_star` must name a parameter as section.key (e.g. flow.u_star)"),
    ("sweep-grid-key", ["sweep", "--config", "s.toml", "--out", "o"], {"s.toml": SWEEP["key"]},
     "point 0 (flow.ustar = 0.1): unknown key in [flow] 'ustar'; did you mean 'u_star'?"),
    ("sweep-grid-value", ["sweep", "--config", "s.toml", "--out", "o"], {"s.toml": SWEEP["value"]},
     "point 1 (flow.u_star = 5.0): `flow.u_star` must be in [0, 2] m/s (got 5.0 m/s)"),
    ("sweep-points-uneven", ["sweep", "--config", "s.toml", "--out", "o"], {"s.toml": SWEEP["uneven"]},
     "[[points]] 0 has no `contact.restitution`; every point must set the same parameters"),
    ("sweep-base", ["sweep", "--config", "s.toml", "--out", "o"], {"s.toml": SWEEP["base"]},
     "[base]: `contact.restitution` must be in [0, 1] (got 1.2)"),
    ("sweep-base-config", ["sweep", "--config", "s.toml", "--out", "o"], {"s.toml": SWEEP["base_config"]},
     "[base]: config file 'base.toml' does not exist"),
    ("sweep-out-file", ["sweep", "--config", "s.toml", "--out", "o"], {"s.toml": SWEEP["ok"], "o": "x"},
     "`--out` must be a directory (got 'o', which is a file)"),
    ("sweep-out-foreign", ["sweep", "--config", "s.toml", "--out", "o"], {"s.toml": SWEEP["ok"], "o/notes.txt": "x"},
     "`--out` 'o' holds files that are not a sweep's (e.g. 'notes.txt'); choose a new directory or empty it"),
    ("sweep-out-done", ["sweep", "--config", "s.toml", "--out", "o"], {"s.toml": SWEEP["ok"], "o/sweep.json": "{}"},
     "`--out` 'o' holds a sweep already; add --resume to finish it, or choose a new directory"),
    ("sweep-resume-other", ["sweep", "--config", "s.toml", "--out", "o", "--resume"],
     {"s.toml": SWEEP["ok"], "o/sweep.json": '{"format": "saltation-sweep/1", "config": {"seed": 1}}'},
     "`--resume`: 'o' holds a sweep of another configuration (first difference: seed: 1 there, 0 now)"),
    ("sweep-processes", ["sweep", "--config", "s.toml", "--out", "o", "--processes", "0"], {"s.toml": SWEEP["ok"]},
     "`--processes` must be an integer in [1, 1024] (got 0)"),
    ("sweep-dask-workers", ["sweep", "--config", "s.toml", "--out", "o", "--dask-workers", "none"],
     {"s.toml": SWEEP["ok"]}, "`--dask-workers` must be an integer in [1, 1024] (got 'none')"),
    ("sweep-two-executors", ["sweep", "--config", "s.toml", "--out", "o", "--processes", "2", "--scheduler", "x"],
     {"s.toml": SWEEP["ok"]}, "argument --scheduler: not allowed with argument --processes"),
    ("sweep-scheduler-empty", ["sweep", "--config", "s.toml", "--out", "o", "--scheduler", " "],
     {"s.toml": SWEEP["ok"]}, "`--scheduler` must be the address of a Dask scheduler, e.g. tcp://host:8786"),
]


def _make(root: Path, files: dict) -> None:
    for name, content in files.items():
        path = root / name
        if content is DIR:
            path.mkdir(parents=True, exist_ok=True)
        else:
            path.parent.mkdir(parents=True, exist_ok=True)
            path.write_bytes(content if isinstance(content, bytes) else content.encode())


def _snapshot(root: Path) -> dict:
    return {str(p.relative_to(root)): (p.is_dir(), None if p.is_dir() else p.read_bytes())
            for p in sorted(root.rglob("*"))}


def saltation(argv, capsys):
    """Run the console script in-process; returns (exit code, stdout, stderr)."""
    from comparisons.cli import main
    with pytest.raises(SystemExit) as exit_info:
        main(list(argv))
    out = capsys.readouterr()
    return exit_info.value.code, out.out, out.err


@pytest.mark.parametrize("argv,files,expected", [c[1:] for c in CLI_CASES], ids=[c[0] for c in CLI_CASES])
def test_a_bad_command_line_is_one_clear_line(argv, files, expected, tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    _make(tmp_path, files)
    before = _snapshot(tmp_path)
    code, out, err = saltation(argv, capsys)
    assert code == 2, (code, err)
    assert "Traceback" not in err
    lines = err.splitlines()
    assert len(lines) == 1, err
    assert re.match(r"saltation( [a-z-]+)?: error: ", lines[0]), lines[0]
    assert expected in lines[0], (expected, lines[0])
    assert out == ""
    assert _snapshot(tmp_path) == before   # nothing written, nothing changed


# -- the Python entry points ------------------------------------------------------------------------------------

P = SaltationParams()
D = P.bed.diameter
TOP = np.array([0.0, 0.5 * D + 1.5 * P.particle.diameter, 0.0, 0, 0, 0, 0, 0, 0])


def _simulate(**kw):
    return lambda: simulate(P, 0, **kw)


def _sector(rng=None, kind="hexagonal", d_b=D, sigma=D / 3, x_c=0.0, **kw):
    from salt_core.bed import build_sector
    return build_sector(np.random.default_rng(0) if rng is None else rng, kind, d_b, sigma, x_c, 0.0, **kw)


def _extend(sector, vx, vz):
    from salt_core.bed import extend_sector
    return extend_sector(sector, np.random.default_rng(0), vx, vz)


def _zone(d_s, d_b):
    from salt_core.bed import bed_zone
    return bed_zone(d_s, d_b)


def _ensembles(**kw):
    from salt_core.ensemble import run_ensembles
    return run_ensembles([P], [1], **kw)


def _replay(run):
    from salt_core.reference import replay
    return replay(run)


def _mean_ci(values, **kw):
    from salt_core.analysis import mean_ci
    return mean_ci(values, **kw)


PY_CASES = [
    ("replace-int-section", lambda: P.replace(flow=5), TypeError,
     "`flow` must be a dict of [flow] fields or a salt_core.params.Flow (got int 5)"),
    ("replace-wrong-group", lambda: P.replace(flow=P.bed), TypeError,
     "`flow` must be a dict of [flow] fields or a salt_core.params.Flow (got Bed "),
    ("constructor-dict-section", lambda: SaltationParams(particle={"diameter": 1e-3}), TypeError,
     "`particle` must be a salt_core.params.Particle (got dict {'diameter': 0.001}); from a dict: "
     "SaltationParams().replace(particle={...}) or params_from_dict({'particle': {...}})"),
    ("constructor-none-section", lambda: SaltationParams(flow=None), TypeError,
     "`flow` must be a salt_core.params.Flow (got NoneType None)"),
    ("replace-unknown-section", lambda: P.replace(flwo={}), ValueError, "unknown section 'flwo'; did you mean 'flow'?"),
    ("replace-unknown-key", lambda: P.replace(flow={"ustar": 0.1}), ValueError,
     "unknown key in [flow] 'ustar'; did you mean 'u_star'?"),
    ("replace-string-value", lambda: P.replace(flow={"u_star": "x"}), ValueError,
     "`flow.u_star` must be a number in m/s (got 'x')"),
    ("replace-float-for-int", lambda: P.replace(numerics={"max_jumps": 2.5}), ValueError,
     "`numerics.max_jumps` must be an integer (got 2.5)"),
    ("replace-numpy-out-of-range", lambda: P.replace(contact={"restitution": np.float64(1.2)}), ValueError,
     "`contact.restitution` must be in [0, 1] (got 1.2)"),
    ("replace-numpy-int-out-of-range", lambda: P.replace(numerics={"max_jumps": np.int64(0)}), ValueError,
     "`numerics.max_jumps` must be in [1, 1e+07] (got 0)"),
    ("replace-numpy-nan", lambda: P.replace(flow={"u_star": np.float32("nan")}), ValueError,
     "`flow.u_star` must be finite (got nan)"),
    ("replace-bool-for-number", lambda: P.replace(flow={"u_star": True}), ValueError,
     "`flow.u_star` must be a number in m/s (got True)"),
    ("params-from-non-dict", lambda: params_from_dict(5), TypeError,
     "parameters must be a dict {section: {key: value}} (got int 5)"),
    ("params-from-dict-non-table", lambda: params_from_dict({"flow": 5}), ValueError,
     "[flow] must be a table of parameters (got 5)"),
    ("load-toml-missing", lambda: load_toml("/nonexistent/c.toml"), ValueError,
     "config file '/nonexistent/c.toml' does not exist"),
    ("simulate-not-params", lambda: simulate({"flow": {}}, 0), TypeError,
     "`params` must be a SaltationParams (got dict)"),
    ("simulate-h-max-zero", _simulate(h_max=0.0), ValueError,
     "`h_max` must be a step size > 0 s, or math.inf for no limit (got 0.0)"),
    ("simulate-h-max-negative", _simulate(h_max=-1.0), ValueError, "`h_max` must be a step size > 0 s"),
    ("simulate-h-max-nan", _simulate(h_max=float("nan")), ValueError, "`h_max` must be a step size > 0 s"),
    ("simulate-h-max-string", _simulate(h_max="1"), ValueError, "`h_max` must be a step size > 0 s"),
    ("simulate-state0-below-bed", _simulate(state0=[0, -0.02, 0, 0, 0, 0, 0, 0, 0]), ValueError,
     "`state0` y = -0.02 m is below the bed: the particle centre must lie above the bed zone's bottom y = -0.01 m"),
    ("simulate-state0-fast", _simulate(state0=TOP + [0, 0, 0, 1e6, 0, 0, 0, 0, 0]), ValueError,
     "`state0` speed must be at most 100 m/s (got 1e+06 m/s)"),
    ("simulate-state0-shape", _simulate(state0=[0, 0.01, 0]), ValueError,
     "`state0` must be 9 finite numbers (x, y, z [m], v [m/s], omega [rad/s])"),
    ("simulate-state0-nan", _simulate(state0=TOP + [0, np.nan, 0, 0, 0, 0, 0, 0, 0]), ValueError,
     "`state0` must be 9 finite numbers"),
    ("simulate-bed-coincident", _simulate(state0=TOP, bed=[[0, 0, 0], [0.005, 0, 0], [0, 0, 0]]), ValueError,
     "`bed` spheres 0 and 2 coincide (centres 0 m apart, at (0, 0, 0) m): remove the duplicate"),
    ("simulate-bed-shape", _simulate(state0=TOP, bed=[[0, 0]]), ValueError,
     "`bed` must be an (n, 3) array of sphere centres [m]"),
    ("simulate-bed-nan", _simulate(state0=TOP, bed=[[0, np.nan, 0]]), ValueError,
     "`bed` sphere centres must be finite [m]"),
    ("simulate-bed-high", _simulate(state0=TOP, bed=[[0, 0.02, 0]]), ValueError,
     "`bed` sphere 0 at y = 0.02 m is outside the bed zone"),
    ("bed-entries-zero", lambda: bed_entries(P, 0, 0), ValueError, "`entries` must be an integer >= 1 (got 0)"),
    ("build-sector-kind", lambda: _sector(kind="square"), ValueError,
     "`kind` must be one of 'hexagonal', 'cubic' (or the codes HEXAGONAL=0, CUBIC=1) (got 'square')"),
    ("build-sector-diameter", lambda: _sector(d_b=-0.005), ValueError, "`d_b` must be > 0 m (got -0.005 m)"),
    ("build-sector-sigma", lambda: _sector(sigma=-1.0), ValueError, "`sigma` must be >= 0 m (got -1 m)"),
    ("build-sector-centre", lambda: _sector(x_c=float("nan")), ValueError, "`x_c` must be finite (got nan m)"),
    ("build-sector-rings", lambda: _sector(rings=0), ValueError, "`rings` must be an integer >= 1 (got 0)"),
    ("build-sector-rng", lambda: _sector(rng="seed"), TypeError,
     "`rng` must be a numpy.random.Generator (got str); make one with numpy.random.default_rng(seed)"),
    ("extend-sector-still", lambda: _extend(_sector(), 0.0, 0.0), ValueError,
     "`vx`, `vz` must not both be 0 m/s: the extension follows the direction of the horizontal velocity"),
    ("extend-not-a-sector", lambda: _extend("x", 1.0, 0.0), TypeError, "`sector` must be a Sector (got str)"),
    ("bed-zone-diameter", lambda: _zone(-1.0, 0.005), ValueError, "`d_s` must be > 0 m (got -1 m)"),
    ("ensembles-processes", lambda: _ensembles(processes=0), ValueError,
     "`processes` must be an integer >= 1 (got 0)"),
    ("replay-not-a-run", lambda: _replay("x"), TypeError, "`run` must be a Trajectory returned by simulate (got str)"),
    ("mean-ci-confidence", lambda: _mean_ci([1.0, 2.0], confidence=1.5), ValueError,
     "`confidence` must be in (0, 1) (got 1.5)"),
    ("io-check-run-dir-empty", lambda: io.check_run_dir(""), io.OutputError,
     "the output directory must be named (got '')"),
    ("io-check-output-file-empty", lambda: io.check_output_file(""), io.OutputError,
     "the output file path must name a file (got '')"),
    ("io-write-csv-row", lambda: io.write_csv("/tmp/never-written-by-a-bad-row.csv", "a,b", [(1,)]), ValueError,
     "row 0 of '/tmp/never-written-by-a-bad-row.csv' has 1 values, the header 2 names"),
]


@pytest.mark.parametrize("call,exc,message", [c[1:] for c in PY_CASES], ids=[c[0] for c in PY_CASES])
def test_a_bad_python_call_is_a_clear_error(call, exc, message):
    with pytest.raises(exc, match=re.escape(message)):
        call()


def test_the_table_is_large_enough():
    assert len(CLI_CASES) + len(PY_CASES) >= 100
    commands = {c[1][0] for c in CLI_CASES}
    assert {"params", "bed", "simulate", "yade-export", "yade-run", "report", "sweep"} <= commands


# -- what the bad inputs above must not break: good inputs of the same kinds ------------------------------------

def test_numpy_scalars_are_numbers():
    p = P.replace(flow={"u_star": np.float32(0.1)}, numerics={"max_jumps": np.int64(5)},
                  contact={"wet": np.bool_(False)})
    assert type(p.flow.u_star) is float and p.flow.u_star == pytest.approx(0.1)
    assert type(p.numerics.max_jumps) is int and p.numerics.max_jumps == 5
    assert type(p.contact.wet) is bool
    assert load_toml(None, {"flow": {"u_star": 0.1}}).flow.u_star == 0.1


def test_a_fixed_bed_with_touching_spheres_and_a_start_on_one_is_accepted():
    bed = [[0, 0, 0], [D, 0, 0]]   # touching, not coincident
    rc = 0.5 * (P.particle.diameter + D)
    run = simulate(P.replace(numerics={"max_jumps": 1, "t_max": 0.05}), 0, bed=bed,
                   state0=[0, rc, 0, 0, 0, 0, 0, 0, 0], record_path=False)
    assert run.status != "failed", run.message


# -- real processes: Ctrl-C, a failed run, warnings -------------------------------------------------------------

def _interruptible():
    # a shell without job control starts background jobs with Ctrl-C ignored, and children inherit that
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def _process(*args, cwd, **kw):
    env = dict(os.environ, PYTHONWARNINGS="default")
    return subprocess.Popen([sys.executable, "-m", "comparisons.cli", *map(str, args)], cwd=cwd, env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            preexec_fn=_interruptible, **kw)


def _on_a_terminal(*args, cwd):
    """The command with its stderr on a pseudo-terminal, where it shows its progress; returns (process, the
    terminal's reading end)."""
    import pty
    reader, writer = pty.openpty()
    env = dict(os.environ, PYTHONWARNINGS="default")
    proc = subprocess.Popen([sys.executable, "-m", "comparisons.cli", *map(str, args)], cwd=cwd, env=env,
                            stdout=subprocess.PIPE, stderr=writer, text=True, preexec_fn=_interruptible)
    os.close(writer)
    return proc, reader


def _read_terminal(reader, until=None, limit=600.0):
    """What the terminal shows, read until the text ``until`` appears (None: until the process closes it). The
    limit only keeps a broken command from hanging the suite; no verdict depends on it."""
    import select
    text = ""
    deadline = time.monotonic() + limit
    while until is None or until not in text:
        ready, _, _ = select.select([reader], [], [], max(deadline - time.monotonic(), 0.0))
        if not ready:
            raise AssertionError(f"the terminal did not show {until!r} within {limit:g} s; it showed {text[-500:]!r}")
        try:
            chunk = os.read(reader, 4096)
        except OSError:   # the process closed its side
            chunk = b""
        if not chunk:
            if until is None:
                return text
            raise AssertionError(f"the terminal closed before showing {until!r}; it showed {text[-500:]!r}")
        text += chunk.decode(errors="replace")
    return text


def _interrupted_once_shown(marker, *args, cwd):
    """Run the command on a terminal, send Ctrl-C once it shows ``marker``, and return all it showed; it must exit
    130 without a traceback."""
    proc, terminal = _on_a_terminal(*args, cwd=cwd)
    try:
        _read_terminal(terminal, until=marker)
        proc.send_signal(signal.SIGINT)
        shown = _read_terminal(terminal)
    finally:
        os.close(terminal)
    proc.communicate(timeout=120)
    assert proc.returncode == 130, (proc.returncode, shown)
    assert "Traceback" not in shown
    return shown


def _last_line(terminal_text):
    """The last line a terminal shows: carriage returns and erase-line codes of progress counters resolved."""
    lines = [line.rstrip("\r").split("\r")[-1].replace("\033[K", "").strip() for line in terminal_text.split("\n")]
    return [line for line in lines if line][-1]


# a run that cannot end by itself while the test looks: the collisions are elastic (restitution 1: no rest in a
# pocket), u* is 4.6 times the threshold, the tolerance tight, and 100 000 jumps or 1e5 s are minutes away
ENDLESS = ("[flow]\nu_star = 0.3\n[contact]\nrestitution = 1.0\n[numerics]\nrtol = 1e-12\nmax_jumps = 100000\n"
           "t_max = 100000.0\nmax_steps = 10000000000\n")


@pytest.mark.slow
def test_ctrl_c_in_bed_exits_130_and_says_what_was_kept(tmp_path):
    # the kernels compiled first (an interrupt inside numba's compiler can crash the process: not what is tested)
    warm = _process("bed", "--count", 2, "--out", "warm.csv", cwd=tmp_path)
    warm.communicate(timeout=600)
    assert warm.returncode == 0
    (tmp_path / "warm.csv").unlink()
    # its progress counter shows it drawing sectors
    shown = _interrupted_once_shown(" sectors", "bed", "--count", 100_000, "--out", "b.csv", cwd=tmp_path)
    assert _last_line(shown) == "saltation bed: interrupted (Ctrl-C); nothing was written"
    assert not (tmp_path / "b.csv").exists()
    assert list(tmp_path.iterdir()) == []   # no temporary file left either


@pytest.mark.slow
def test_ctrl_c_in_simulate_leaves_the_earlier_run_unchanged(tmp_path):
    first = _process("simulate", "--seed", 1, "--jumps", 2, "--out", "r", cwd=tmp_path)
    first.communicate(timeout=600)
    assert first.returncode == 0
    before = _snapshot(tmp_path / "r")
    (tmp_path / "long.toml").write_text(ENDLESS)
    # the run's process has started
    shown = _interrupted_once_shown("saltation simulate: running", "simulate", "--seed", 2, "--config", "long.toml",
                                    "--out", "r", cwd=tmp_path)
    assert _last_line(shown) == ("saltation simulate: interrupted (Ctrl-C); nothing was written; 'r' is "
                                 "unchanged (a run directory is written when the run ends)")
    assert _snapshot(tmp_path / "r") == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["long.toml", "r"]


@pytest.mark.slow
def test_a_failed_run_exits_1_with_its_records(tmp_path):
    (tmp_path / "c.toml").write_text("[flow]\nu_star = 0.1\n[numerics]\nmax_steps = 100\n")
    proc = _process("simulate", "--config", "c.toml", "--out", "r", cwd=tmp_path)
    out, err = proc.communicate(timeout=600)
    assert proc.returncode == 1, (proc.returncode, out, err)
    assert "Traceback" not in err
    assert err.strip().splitlines()[-1] == ("saltation simulate: the run failed (more integrator steps than "
                                            "numerics.max_steps (a stiff enduring contact)); its records are in r")
    assert json.loads((tmp_path / "r" / "summary.json").read_text())["status"] == "failed"


@pytest.mark.slow
def test_a_physics_warning_is_one_line_once(tmp_path):
    proc = _process("simulate", "--u-star", 0.01, "--jumps", 1, "--out", "r", cwd=tmp_path)
    out, err = proc.communicate(timeout=600)
    assert proc.returncode == 0, err
    lines = err.splitlines()
    assert lines == ["saltation simulate: warning: k_s+ = u* k_s / nu = 49.8 < 70: the flow is not fully rough, "
                     "the rough-wall log law is outside its validity range"]


# -- the bugs of the issue, each as it was reproduced -----------------------------------------------------------

def test_simulate_checks_its_output_before_computing(tmp_path, monkeypatch, capsys):
    """An unwritable --out used to be found only after the run: the computed run was lost."""
    import salt_core.saltation as core

    def computed(*args, **kw):
        raise AssertionError("simulate ran before --out was checked")
    monkeypatch.setattr(core, "simulate", computed)
    monkeypatch.chdir(tmp_path)
    (tmp_path / "taken").write_text("x")
    code, out, err = saltation(["simulate", "--u-star", "0.1", "--out", "taken"], capsys)
    assert code == 2 and "exists as a file" in err, err


def test_yade_export_checks_its_output_before_computing(tmp_path, monkeypatch, capsys):
    import salt_core.saltation as core

    def computed(*args, **kw):
        raise AssertionError("bed entries computed before --out was checked")
    monkeypatch.setattr(core, "bed_entries", computed)
    monkeypatch.chdir(tmp_path)
    (tmp_path / "f").write_text("x")
    code, out, err = saltation(["yade-export", "--out", "f"], capsys)
    assert code == 2 and "which is a file" in err, err


def test_a_run_directory_is_replaced_whole_or_not_at_all(tmp_path, monkeypatch):
    """A write that fails half-way (here: the figure) leaves the earlier run's files, all of them, as they were,
    and no temporary directory."""
    from test_cli import _trajectory

    run = _trajectory(2)
    io.write_run(tmp_path / "r", run, seed_entropy=1, wall_time=0.0, params_toml="")
    before = _snapshot(tmp_path / "r")

    def broken(path, run):
        raise io.OutputError("disk full (injected)")
    monkeypatch.setattr(io, "_plot_trajectory", broken)
    longer = _trajectory(3)
    with pytest.raises(io.OutputError, match=r"disk full \(injected\)"):
        io.write_run(tmp_path / "r", longer, seed_entropy=2, wall_time=0.0, params_toml="")
    assert _snapshot(tmp_path / "r") == before
    assert [p.name for p in tmp_path.iterdir()] == ["r"]
    monkeypatch.undo()
    io.write_run(tmp_path / "r", longer, seed_entropy=2, wall_time=0.0, params_toml="")
    assert json.loads((tmp_path / "r" / "summary.json").read_text())["seed_entropy"] == "2"
    assert [p.name for p in tmp_path.iterdir()] == ["r"]


def test_a_directory_with_other_files_is_never_replaced(tmp_path):
    from test_cli import _trajectory

    (tmp_path / "mine").mkdir()
    (tmp_path / "mine" / "thesis.tex").write_text("years of work")
    with pytest.raises(io.OutputError, match=re.escape("holds files that are not a run's (e.g. 'thesis.tex')")):
        io.write_run(tmp_path / "mine", _trajectory(1), seed_entropy=1, wall_time=0.0, params_toml="")
    assert (tmp_path / "mine" / "thesis.tex").read_text() == "years of work"


def test_the_bed_figure_shows_sector_0_as_in_the_csv_whatever_the_count(tmp_path, monkeypatch, capsys):
    """`bed --plot` drew sector 0's extension after all --count sectors were drawn, so the figure changed with
    --count while the CSV rows of sector 0 did not, and the extension shown was in no CSV."""
    from salt_core import bed
    drawn = []
    monkeypatch.setattr(io, "plot_sector", lambda path, sector, p, n_base: drawn.append((sector, n_base)))
    monkeypatch.chdir(tmp_path)
    rows = {}
    for count in (1, 3):
        code, out, err = saltation(["bed", "--seed", "5", "--count", str(count), "--extensions", "1",
                                    "--out", f"b{count}.csv", "--plot", f"b{count}.png"], capsys)
        assert code == 0, err
        lines = (tmp_path / f"b{count}.csv").read_text().splitlines()
        rows[count] = [line for line in lines[1:] if line.startswith("0,")]
    assert rows[1] == rows[3] and len(rows[1]) == 19 + 10
    (sec1, n1), (sec3, n3) = drawn
    assert n1 == n3 == 19
    np.testing.assert_array_equal(sec1.centres, sec3.centres)
    csv_centres = np.array([[float(v) for v in r.split(",")[5:8]] for r in rows[1]])
    np.testing.assert_array_equal(sec1.centres, csv_centres)
    assert isinstance(sec1, bed.Sector) and sec1.extensions == 1


def test_progress_is_shown_on_a_terminal_only():
    from salt_core.cli import Progress

    class Tty(list):
        def __init__(self, tty):
            super().__init__()
            self.tty = tty

        def isatty(self):
            return self.tty

        def write(self, text):
            self.append(text)

        def flush(self):
            pass
    tty, pipe = Tty(True), Tty(False)
    for stream in (tty, pipe):
        bar = Progress("saltation bed", 10, stream=stream)
        for k in range(1, 11):
            bar.update(k, "sectors")
        bar.close()
    assert pipe == []
    assert tty[0] == "\rsaltation bed: 1 of 10 sectors\033[K" and "\rsaltation bed: 10 of 10 sectors\033[K" in tty
    assert tty[-1] == "\r\033[K"


def _yade_processes_under(path: Path) -> list:
    pids = []
    for entry in os.listdir("/proc"):
        if entry.isdigit():
            try:
                cmd = Path(f"/proc/{entry}/cmdline").read_bytes().replace(b"\0", b" ").decode(errors="replace")
            except OSError:
                continue
            if str(path) in cmd and "comparisons.cli" not in cmd:
                pids.append(int(entry))
    return pids


@pytest.mark.yade
@pytest.mark.slow
def test_ctrl_c_in_yade_run_stops_yade_and_keeps_the_old_results(tmp_path):
    repo = Path(__file__).resolve().parents[1]
    export = _process("yade-export", "--config", repo / "examples" / "yade.toml", "--seed", 1, "--entries", 6,
                      "--out", tmp_path / "e", cwd=tmp_path)
    export.communicate(timeout=600)
    assert export.returncode == 0
    (tmp_path / "e" / "results.json").write_text('{"earlier": true}\n')
    proc = _process("yade-run", tmp_path / "e", "--processes", 1, cwd=tmp_path)
    wait_until(lambda: _yade_processes_under(tmp_path / "e") or proc.poll() is not None, "a YADE process")
    assert proc.poll() is None
    proc.send_signal(signal.SIGINT)
    out, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, (proc.returncode, err)
    assert "Traceback" not in err
    last = err.strip().splitlines()[-1]
    assert re.fullmatch(r"saltation yade-run: interrupted \(Ctrl-C\); YADE stopped; .*results\.json is unchanged; "
                        r"\d of 6 scenes had finished \(their records are in .*progress-\*\.jsonl\)", last), last
    assert (tmp_path / "e" / "results.json").read_text() == '{"earlier": true}\n'
    wait_until(lambda: _yade_processes_under(tmp_path / "e") == [], "YADE stopped")


def test_yade_run_with_a_failed_scene_exits_1_and_names_it(tmp_path, monkeypatch, capsys):
    from yade_scenes import runner
    from yade_scenes.runner import SceneResult

    def fake_run(specs, workdir, processes, timeout):
        return [SceneResult(name=s.name, index=k, status="failed", message="YADE process died (exit code -11)")
                for k, s in enumerate(specs)]
    monkeypatch.setattr(runner, "run_scenes", fake_run)
    monkeypatch.setattr(runner, "find_yade", lambda executable=None: "yade")
    monkeypatch.chdir(tmp_path)
    _make(tmp_path, {"e": DIR, "e/scenes.json": _scenes(lambda d: None)})
    code, out, err = saltation(["yade-run", "e"], capsys)
    assert code == 1
    assert out == "ran 1 scenes (1 failed); results in e/results.json\n"
    assert err == "saltation yade-run: 1 of 1 scenes failed (first, s: YADE process died (exit code -11))\n"
    assert json.loads((tmp_path / "e" / "results.json").read_text())["scenes"][0]["status"] == "failed"
