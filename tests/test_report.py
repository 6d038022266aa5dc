"""Tests of the report writer (comparisons.report), its HTML (comparisons.html) and the ``saltation report`` command.

Fake part modules, whose checks, figures and errors are known beforehand, stand in for the real parts: a passing part,
a part with a failing check, a part that raises, a part that cannot be imported, and a part that looks at the files
while it runs. The last test runs the whole pipeline with the real parts and the real YADE (marked yade, slow).
"""

import base64
import importlib.metadata
import json
import re
import shutil
import subprocess
import sys
import time
import types
from dataclasses import asdict
from html.parser import HTMLParser

import pytest

from comparisons import report, sequences
from comparisons.html import PNG_MAGIC
from comparisons.report import ReportResult, write_report, yade_version
from comparisons.sections import Check, Figure, Preset, Section, Table, figure_png


# -- fake parts ---------------------------------------------------------------------------------------------------

def draw_png(slope):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(figsize=(2, 2))
    ax.plot([0, 1], [0, slope])
    return figure_png(fig, dpi=40)


def fake_part(key, title, run):
    module = types.ModuleType(f"fake_{key}")
    module.KEY, module.TITLE, module.run = key, title, run
    return module


PNG_A = draw_png(1.0)
ALPHA_CHECKS = [Check("mean speed", "0.51 m/s", "0.5 ± 0.05 m/s", True, detail="from 5 draws"),
                Check("restitution", "0.649", "0.65 ± 0.01", True)]
BETA_CHECKS = [Check("<script>alert(1)</script> & co", "3 mm", "< 5 mm", True),
               Check("sticking rate", "0.42", "0.10 ± 0.05", False, detail="too many stick")]
SEEN = {}  # report directory -> part key -> what the part saw while it ran (preset, workdir, the report's files)


def run_alpha(preset, workdir):
    SEEN.setdefault(workdir.parent.parent, {})["alpha"] = (preset, workdir, workdir.is_dir())
    x = preset.rng("alpha").normal(size=5)
    s = Section("alpha", "Alpha: everything passes", summary="First paragraph.\n\nSecond & last paragraph.")
    s.figures.append(Figure("a straight line", PNG_A, caption="slope 1 <exactly>"))
    s.tables.append(Table("numbers", ["i", "x [m]"], [[i, float(v)] for i, v in enumerate(x)], caption="five draws"))
    s.checks += ALPHA_CHECKS
    s.parameters = {"u* [m/s]": 0.025, "n": 5}
    s.seeds = {"draws": preset.seed_sequence("alpha").entropy}
    s.timings = {"drawing": 0.125}
    return s


def run_beta(preset, workdir):
    s = Section("beta", "Beta: one check fails", summary="A part with a failing check.")
    s.checks += BETA_CHECKS
    return s


def _deep_failure():
    raise RuntimeError("boom <b>not bold</b>")


def run_gamma(preset, workdir):
    _deep_failure()


def run_delta(preset, workdir):
    out = workdir.parent.parent
    SEEN.setdefault(out, {})["delta"] = {"index": (out / "index.html").read_text(), "alpha.json": (out / "sections/alpha.json").exists()}
    s = Section("delta", "Delta: runs after the failure")
    s.checks.append(Check("jumps counted", "10", "= 10", True))
    return s


ALPHA = fake_part("alpha", "Alpha: everything passes", run_alpha)
BETA = fake_part("beta", "Beta: one check fails", run_beta)
GAMMA = fake_part("gamma", "Gamma: raises", run_gamma)
DELTA = fake_part("delta", "Delta: runs after the failure", run_delta)
MISSING = "no_such_part_xyz"
MIXED = (ALPHA, BETA, GAMMA, MISSING, DELTA)


@pytest.fixture(scope="module")
def mixed(tmp_path_factory):
    """(ReportResult, index.html text, progress lines) of the report of the five fake parts."""
    lines = []
    out = tmp_path_factory.mktemp("report")
    result = write_report(Preset("tiny", seed=7, processes=1), out, parts=MIXED, progress=lines.append)
    return result, result.index.read_text(encoding="utf-8"), lines


class Page(HTMLParser):
    """The tables (id, rows of (tr class, cell texts)), img sources, link targets and script tags of a page."""

    def __init__(self, text):
        super().__init__(convert_charrefs=True)
        self.tables, self.imgs, self.hrefs, self.scripts = [], [], [], 0
        self._cell = None
        self.feed(text)

    def handle_starttag(self, tag, attrs):
        attrs = dict(attrs)
        if tag == "table":
            self.tables.append({"id": attrs.get("id"), "rows": []})
        elif tag == "tr":
            self.tables[-1]["rows"].append((attrs.get("class"), []))
        elif tag in ("td", "th"):
            self._cell = []
        elif tag == "img":
            self.imgs.append(attrs.get("src", ""))
        elif tag in ("a", "link"):
            self.hrefs.append(attrs.get("href", ""))
        elif tag == "script":
            self.scripts += 1

    def handle_endtag(self, tag):
        if tag in ("td", "th") and self._cell is not None:
            self.tables[-1]["rows"][-1][1].append("".join(self._cell).strip())
            self._cell = None

    def handle_data(self, data):
        if self._cell is not None:
            self._cell.append(data)

    def table(self, table_id):
        (t,) = [t for t in self.tables if t["id"] == table_id]
        return t["rows"]


# -- the writer ---------------------------------------------------------------------------------------------------

def test_states_counts_and_overall_result(mixed):
    result, _, _ = mixed
    assert isinstance(result, ReportResult) and result.complete
    assert [(p.key, p.state) for p in result.parts] == [
        ("alpha", "passed"), ("beta", "failed"), ("gamma", "error"), (MISSING, "error"), ("delta", "passed")]
    assert (result.n_checks, result.n_passed) == (5, 4)
    assert not result.passed
    assert [p.key for p in result.failed_parts] == ["gamma", MISSING]
    assert all(p.wall_time >= 0 for p in result.parts)
    assert result.wall_time >= sum(p.wall_time for p in result.parts)


def test_only_passing_parts_pass(tmp_path):
    result = write_report(Preset("tiny"), tmp_path, parts=(ALPHA, DELTA), progress=lambda line: None)
    assert result.passed and (result.n_passed, result.n_checks) == (3, 3)
    page = result.index.read_text()
    assert re.search(r'class="status pass"[^>]*>PASS — all 3 checks of 2 parts passed<', page)


def run_epsilon(preset, workdir):
    s = Section("epsilon", "Epsilon: too few entries to decide")
    s.checks += [Check("rebound angle", "0.3° over 3 entries", "< 0.5°", None, detail="median", needed=6),
                 Check("jumps counted", "10", "= 10", True)]
    return s


EPSILON = fake_part("epsilon", "Epsilon: too few entries to decide", run_epsilon)


def test_an_undecided_check_is_neither_pass_nor_fail_and_says_what_would_decide_it(tmp_path):
    lines = []
    result = write_report(Preset("tiny"), tmp_path, parts=(ALPHA, EPSILON), progress=lines.append)
    assert [p.state for p in result.parts] == ["passed", "undecided"]
    assert (result.n_checks, result.n_passed, result.n_undecided) == (4, 3, 1) and not result.passed
    assert "[2/2] epsilon: done in" in lines[-1] and lines[-1].endswith("1 of 2 checks passed, 1 undecided")
    page = result.index.read_text()
    status = re.search(r'<p class="status (\w+)" id="status">([^<]*)</p>', page)
    assert status.group(1) == "undecided" and status.group(2).startswith("UNDECIDED — no check failed; 3 of 4 checks "
                                                                          "passed, 1 undecided")
    rows = Page(page).table("summary")[1:]
    assert rows[2] == ("undecided", ["epsilon", "rebound angle", "0.3° over 3 entries", "< 0.5°", "UNDECIDED"])
    assert "median; undecided: about 6 entries would decide it at the observed proportion or spread" in page
    summary = json.loads((tmp_path / "report.json").read_text())
    assert (summary["n_checks"], summary["n_passed"], summary["n_undecided"]) == (4, 3, 1)
    section = json.loads((tmp_path / "sections" / "epsilon.json").read_text())
    assert section["state"] == "undecided" and section["checks"][0]["passed"] is None
    assert section["checks"][0]["needed"] == 6
    # an undecided part ran to its end: --resume keeps it
    again = write_report(Preset("tiny"), tmp_path, parts=(ALPHA, EPSILON), progress=lines.append, resume=True)
    assert [p.state for p in again.parts] == ["passed", "undecided"] and "kept from the earlier run" in lines[-1]
    assert again.parts[1].checks[0].verdict == "undecided"


def test_every_check_is_in_the_summary_with_tolerance_and_verdict(mixed):
    result, page, _ = mixed
    rows = Page(page).table("summary")
    assert rows[0][1] == ["part", "check", "value", "tolerance", "result"]
    expected = [(("pass" if c.passed else "fail"), [p.KEY, c.name, c.value, c.tolerance, "PASS" if c.passed else "FAIL"])
                for p, checks in ((ALPHA, ALPHA_CHECKS), (BETA, BETA_CHECKS)) for c in checks]
    expected += [("fail", ["gamma", "(the part did not run to the end)", "RuntimeError: boom <b>not bold</b>",
                           "runs without error", "ERROR"])]
    got = [(cls, cells) for cls, cells in rows[1:]]
    assert got[:len(expected)] == expected
    assert got[len(expected)][1][0] == MISSING and got[len(expected)][1][2].startswith("ModuleNotFoundError")
    assert got[len(expected) + 1] == ("pass", ["delta", "jumps counted", "10", "= 10", "PASS"])
    assert len(got) == len(expected) + 2
    status = re.search(r'<p class="status (\w+)" id="status">([^<]*)</p>', page)
    assert status.group(1) == "fail"
    assert status.group(2).startswith("FAIL — 4 of 5 checks passed; 2 part(s) did not run to the end: gamma, ")


def test_each_section_shows_its_checks_parameters_seeds_and_timings(mixed):
    _, page, _ = mixed
    alpha = page.split('id="part-alpha"', 1)[1].split("</section>", 1)[0]
    for text in ("First paragraph.", "Second &amp; last paragraph.", "Checks (2 of 2 passed)", "from 5 draws",
                 "u* [m/s]", "0.025", "Seeds", str(Preset("tiny", seed=7).seed_sequence("alpha").entropy),
                 "drawing", "0.12 s", "Table 1.1. numbers", "five draws", "slope 1 &lt;exactly&gt;"):
        assert text in alpha, text
    beta = page.split('id="part-beta"', 1)[1].split("</section>", 1)[0]
    assert "Checks (1 of 2 passed)" in beta and "too many stick" in beta


def test_a_raising_part_shows_its_error_and_the_others_are_complete(mixed):
    result, page, lines = mixed
    gamma = result.parts[2].section
    assert gamma.error.splitlines()[-1] == "RuntimeError: boom <b>not bold</b>"
    assert "_deep_failure" in gamma.error and "Traceback" in gamma.error
    box = page.split('id="part-gamma"', 1)[1].split("</section>", 1)[0]
    assert 'class="error"' in box and "RuntimeError: boom &lt;b&gt;not bold&lt;/b&gt;" in box
    assert "_deep_failure" in box
    missing = page.split(f'id="part-{MISSING}"', 1)[1].split("</section>", 1)[0]
    assert "No module named" in missing and 'class="error"' in missing
    # the part after the failures ran in full
    assert result.parts[4].state == "passed" and "jumps counted" in page
    assert any(line.startswith("[3/5] gamma: FAILED after") and line.endswith("RuntimeError: boom <b>not bold</b>")
               for line in lines)


def test_progress_lines_name_each_part_its_time_and_checks(mixed):
    _, _, lines = mixed
    assert lines[0].startswith("report: preset tiny, seed 7, 1 processes, 5 parts")
    for i, key in enumerate(("alpha", "beta", "gamma", MISSING, "delta"), start=1):
        assert f"[{i}/5] {key}: started" in lines
    assert re.search(r"^\[1/5\] alpha: done in \d+\.\d s; 2 of 2 checks passed$", "\n".join(lines), re.M)
    assert "[2/5] beta: done in" in "\n".join(lines)
    assert any(line.endswith("1 of 2 checks passed; failed: sticking rate") for line in lines)


def test_sections_are_written_as_json_with_their_pngs(mixed):
    result, _, _ = mixed
    d = result.out / "sections"
    alpha = json.loads((d / "alpha.json").read_text())
    assert alpha["state"] == "passed" and alpha["passed"] is True
    assert alpha["checks"] == [asdict(c) for c in ALPHA_CHECKS]
    assert alpha["figures"] == [{"title": "a straight line", "caption": "slope 1 <exactly>", "file": "alpha-figure-1.png"}]
    assert (d / "alpha-figure-1.png").read_bytes() == PNG_A
    assert alpha["tables"][0]["rows"][0][0] == 0 and isinstance(alpha["tables"][0]["rows"][0][1], float)
    assert alpha["seeds"]["draws"] == Preset("tiny", seed=7).seed_sequence("alpha").entropy
    gamma = json.loads((d / "gamma.json").read_text())
    assert gamma["state"] == "error" and "RuntimeError: boom" in gamma["error"] and gamma["passed"] is False
    assert json.loads((d / "beta.json").read_text())["checks"][1]["passed"] is False
    summary = json.loads((result.out / "report.json").read_text())
    assert [p["state"] for p in summary["parts"]] == [p.state for p in result.parts]
    assert (summary["n_checks"], summary["n_passed"], summary["complete"]) == (5, 4, True)


def test_parts_get_the_preset_and_their_own_workdir(mixed):
    result, _, _ = mixed
    preset, workdir, existed = SEEN[result.out]["alpha"]
    assert preset == Preset("tiny", seed=7, processes=1)
    assert workdir == result.out / "work" / "alpha" and existed


def test_the_index_is_rewritten_after_every_part(mixed):
    # delta ran last: the page it saw held alpha's checks and gamma's error, and delta as not run yet
    seen = SEEN[mixed[0].out]["delta"]
    assert seen["alpha.json"]
    assert "mean speed" in seen["index"] and "RuntimeError: boom" in seen["index"]
    assert "INCOMPLETE — 1 of 5 parts not run" in seen["index"]
    assert "not run yet" in seen["index"].split('id="part-delta"', 1)[1]


def test_the_page_has_no_external_references_and_embeds_its_figures(mixed):
    result, page, _ = mixed
    doc = Page(page)
    assert doc.scripts == 0 and "<script" not in page.lower()
    assert not re.search(r"""(src|href)\s*=\s*["']?\s*(https?:|//|file:)""", page, re.I)
    assert not re.search(r"<link|@import|url\(", page, re.I)
    assert all(h.startswith("#") for h in doc.hrefs)
    assert doc.imgs == ["data:image/png;base64," + base64.b64encode(PNG_A).decode()]
    assert base64.b64decode(doc.imgs[0].split(",", 1)[1]).startswith(PNG_MAGIC)


def test_all_text_is_escaped(mixed):
    _, page, _ = mixed
    assert "&lt;script&gt;alert(1)&lt;/script&gt; &amp; co" in page
    assert "<b>not bold</b>" not in page


def test_versions_and_run_are_recorded(mixed):
    result, page, _ = mixed
    env = result.environment
    assert env["saltation"] == importlib.metadata.version("saltation")
    for lib in ("numpy", "scipy", "numba", "matplotlib"):
        assert env[lib] == importlib.metadata.version(lib)
    assert (env["preset"], env["seed"], env["processes"]) == ("tiny", "7", "1")
    assert env["python"].startswith(".".join(map(str, sys.version_info[:3])))
    assert re.fullmatch(r"\d+\.\d s", env["wall time"])
    assert re.match(r"\d{4}-\d\d-\d\dT\d\d:\d\d:\d\d", env["date"])
    assert env["YADE"] == yade_version()
    versions = Page(page).tables[-2]["rows"]
    assert ["numpy", env["numpy"]] in [cells for _, cells in versions]
    assert ["YADE", env["YADE"]] in [cells for _, cells in versions]
    if shutil.which("git"):
        head = subprocess.run(["git", "-C", str(report.PACKAGE_ROOT), "rev-parse", "HEAD"], capture_output=True,
                              text=True)
        if head.returncode == 0:
            assert env["git commit"].split()[0] == head.stdout.strip()


def test_yade_version_when_missing_and_when_present():
    assert yade_version("no-such-yade-executable-xyz") == "not installed"
    if shutil.which("yade"):
        assert re.match(r"\d{4}\.\d\d\w* \(/", yade_version())


def test_keyboard_interrupt_keeps_what_finished(tmp_path):
    def run_stop(preset, workdir):
        raise KeyboardInterrupt

    lines = []
    with pytest.raises(KeyboardInterrupt):
        write_report(Preset("tiny"), tmp_path, parts=(ALPHA, fake_part("stop", "Stop", run_stop), DELTA),
                     progress=lines.append)
    assert (tmp_path / "sections/alpha.json").exists() and not (tmp_path / "sections/delta.json").exists()
    page = (tmp_path / "index.html").read_text()
    assert "mean speed" in page and "INTERRUPTED" in page and "NOT RUN" in page
    assert "INCOMPLETE — 1 of 3 parts not run" in page
    assert lines[-1].startswith("[2/3] stop: interrupted after")


def test_a_part_that_exits_or_returns_no_section_or_bad_items_is_an_error(tmp_path):
    def run_none(preset, workdir):
        return None

    def run_bad_check(preset, workdir):
        return Section("bad", "Bad", checks=[("name", "1", "2", True)])

    def run_exit(preset, workdir):
        sys.exit(3)

    result = write_report(Preset("tiny"), tmp_path, parts=(fake_part("none", "None", run_none),
                                                           fake_part("bad", "Bad", run_bad_check),
                                                           fake_part("exit", "Exit", run_exit)),
                          progress=lambda line: None)
    assert [p.state for p in result.parts] == ["error", "error", "error"]
    assert result.parts[2].section.error.endswith("SystemExit: 3")
    assert result.parts[0].section.error.endswith("fake_none.run() returned NoneType, not a "
                                                  "comparisons.sections.Section")
    assert result.parts[1].section.error.endswith("fake_bad: section.checks[0] is a tuple, not a Check")


def test_a_figure_that_is_not_a_png_is_shown_as_an_error(tmp_path):
    def run_text_figure(preset, workdir):
        return Section("txt", "Text", figures=[Figure("not an image", b"hello")])

    result = write_report(Preset("tiny"), tmp_path, parts=(fake_part("txt", "Text", run_text_figure),),
                          progress=lambda line: None)
    page = result.index.read_text()
    assert "is not a PNG image" in page and "<img" not in page


def test_bad_arguments_of_write_report(tmp_path):
    with pytest.raises(ValueError, match=r"`parts` must have distinct keys \(got 'alpha' more than once\)"):
        write_report(Preset("tiny"), tmp_path, parts=(ALPHA, "alpha"))
    with pytest.raises(TypeError, match=r"each of `parts` must be a module or a module name \(got 3\)"):
        write_report(Preset("tiny"), tmp_path, parts=(3,))
    (tmp_path / "file").write_text("")
    with pytest.raises(ValueError, match=r"`out` must be a directory \(got '.*file', which is a file\)"):
        write_report(Preset("tiny"), tmp_path / "file", parts=(ALPHA,))


# -- the command --------------------------------------------------------------------------------------------------

def saltation(*args):
    return subprocess.run([sys.executable, "-m", "comparisons.cli", *map(str, args)], capture_output=True,
                          text=True, timeout=120)


@pytest.mark.parametrize("args, fragments", [
    (["--preset", "huge"], ["--preset", "invalid choice: 'huge'", "tiny", "quick", "full"]),
    (["--processes", "0"], ["`--processes` must be an integer >= 1 (got 0)"]),
    (["--processes", "two"], ["`--processes` must be an integer >= 1 (got 'two')"]),
    (["--seed", "-3"], ["`--seed` must be a non-negative integer (got -3)"]),
    (["--colour"], ["unrecognized arguments: --colour"]),
    (["--parts", "rebound,speeed"], ["`--parts` must be a comma-separated list of rebound, sequences, sticking, "
                                     "speed, literature, beds, paper, turbulence (got 'rebound,speeed')"]),
])
def test_report_command_bad_arguments_are_one_line(args, fragments, tmp_path):
    proc = saltation("report", "--out", tmp_path / "r", *args)
    assert proc.returncode == 2, proc.stderr
    assert proc.stdout == "" and "Traceback" not in proc.stderr
    (line,) = proc.stderr.splitlines()
    assert line.startswith("saltation") and ": error: " in line
    for fragment in fragments:
        assert fragment in line, (fragment, line)
    assert not (tmp_path / "r").exists()


def test_report_command_out_is_a_file(tmp_path):
    (tmp_path / "f").write_text("")
    proc = saltation("report", "--out", tmp_path / "f")
    assert proc.returncode == 2 and proc.stdout == ""
    assert proc.stderr.strip() == f"saltation report: error: `--out` must be a directory (got '{tmp_path / 'f'}', " \
                                  "which is a file)"


def test_report_command_writes_the_report_and_exits_0_when_checks_fail(tmp_path, monkeypatch, capsys):
    from comparisons.cli import main
    monkeypatch.setattr(report, "PARTS", (ALPHA, BETA, GAMMA))
    with pytest.raises(SystemExit) as exit_:
        main(["report", "--preset", "tiny", "--seed", "11", "--processes", "1", "--out", str(tmp_path / "r")])
    assert exit_.value.code == 0
    out = capsys.readouterr().out.splitlines()
    assert out[-1] == (f"report: {tmp_path / 'r' / 'index.html'} — 3 of 4 checks passed; "
                       "1 part(s) did not run to the end: gamma")
    assert "[2/3] beta: started" in out
    assert json.loads((tmp_path / "r/report.json").read_text())["environment"]["seed"] == "11"


def test_report_command_runs_the_chosen_parts_in_the_report_order(tmp_path, monkeypatch, capsys):
    from comparisons.cli import main
    chosen = []
    monkeypatch.setattr(report, "write_report", lambda preset, out, parts, progress, **options:
                        chosen.append(parts) or
                        report.ReportResult(out=out, preset=preset, parts=[], environment={}, complete=True))
    with pytest.raises(SystemExit) as exit_:
        main(["report", "--parts", "speed, rebound", "--out", str(tmp_path / "r")])
    assert exit_.value.code == 0
    assert chosen == [("rebound", "speed")]


# -- the whole pipeline -------------------------------------------------------------------------------------------

@pytest.mark.yade
@pytest.mark.slow
def test_the_whole_report_with_the_real_parts(tmp_path):
    t0 = time.perf_counter()
    result = write_report(Preset("tiny"), tmp_path, progress=print)
    wall = time.perf_counter() - t0
    print(f"tiny report: {wall:.1f} s, {result.n_passed} of {result.n_checks} checks passed")
    errors = {p.key: p.section.error.splitlines()[-1] for p in result.failed_parts}
    assert not errors, errors
    assert [p.key for p in result.parts] == list(report.PARTS)
    page = result.index.read_text()
    for part in result.parts:
        assert part.n_checks >= 1, f"{part.key} states no checks"
        assert (tmp_path / "sections" / f"{part.key}.json").exists()
        for check in part.checks:
            assert check.tolerance and check.value
    rows = Page(page).table("summary")[1:]
    assert len(rows) == result.n_checks
    assert result.environment["YADE"].startswith("2023.02")
    # the analytic contact model against the DEM: the acceptance metrics hold on the tiny preset too
    checks = {(p.key, c.name): c for p in result.parts for c in p.checks}
    assert checks[("sequences", "every disagreement is listed with a cause")].passed
    # tiny's few sliding entries all lie below the tolerance, but fewer than 6 leave the median's 95 % interval
    # unbounded: undecided, and 6 entries with none above would decide it
    slide = checks[("rebound", "median |Δ rebound angle (x–y plane)|, sliding regime")]
    n_slide, exceed = (int(x) for x in re.search(r"over (\d+) entries \((\d+) at or above", slide.value).groups())
    assert exceed == 0 and slide.passed is (True if n_slide >= 6 else None) and slide.needed == max(6, n_slide + 1)
    # (the agreement of the sequences, on tiny's 4 entries a coin toss, is held to its tolerance on quick and full;
    # here it must judge the fraction it states: a pass needs the Wilson interval's lower end at its bound, a fail
    # its upper end below the tolerance)
    from salt_core.analysis import wilson_interval

    agree = checks[("sequences", "the sequence of bed spheres agrees in most entries")]
    k, n = (int(v) for v in agree.value.split(" = ")[0].split("/"))
    p_seq, lo, hi = wilson_interval(k, n)
    expected = (True if p_seq >= sequences.AGREEMENT_TOLERANCE and lo >= sequences.AGREEMENT_LOWER
                else False if hi < sequences.AGREEMENT_TOLERANCE else None)
    assert agree.passed is expected, agree.value
    # the sticking agreement at 6 entries per u*: its interval holds 0, and it cannot be narrow enough to decide
    from comparisons import sticking

    agreement = [c for (key, name), c in checks.items() if key == "sticking" and "vs YADE" in name]
    assert agreement
    for c in agreement:
        d, lo, hi = (float(x) for x in re.search(
            r"difference ([-+.\d]+), [.\d]+ % interval \[([-+.\d]+), ([-+.\d]+)\]", c.value).groups())
        assert lo <= 0.0 <= hi, c.value
        assert c.passed is None and max(d - lo, hi - d) > sticking.DIFFERENCE_HALF_WIDTH, c.value
        assert c.needed > 6, (c.value, c.needed)
