"""`saltation report --resume`: the parts an earlier report finished are kept, the others run."""

import json
import types

import pytest

from comparisons.report import write_report
from comparisons.sections import Check, Figure, Preset, Section, figure_png

CALLS = []


def _png():
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(figsize=(1, 1))
    ax.plot([0, 1])
    return figure_png(fig, dpi=30)


def _part(key, passed=True, interrupt=None):
    def run(preset, workdir):
        CALLS.append(key)
        if interrupt is not None and interrupt["on"]:
            raise KeyboardInterrupt
        s = Section(key, f"Part {key}", summary=f"the {key} part")
        s.figures.append(Figure(f"{key} figure", _png(), caption="a line"))
        s.checks.append(Check(f"{key} check", "1", "= 1", passed))
        s.seeds = {"draws": preset.seed}
        return s
    module = types.ModuleType(f"fake_{key}")
    module.KEY, module.TITLE, module.run = key, f"Part {key}", run
    return module


def test_resume_after_an_interruption_runs_only_the_unfinished_parts(tmp_path):
    interrupt = {"on": True}
    parts = [_part("one"), _part("two", passed=False), _part("three", interrupt=interrupt), _part("four")]
    preset = Preset("tiny", seed=5, processes=1)
    CALLS.clear()
    with pytest.raises(KeyboardInterrupt):
        write_report(preset, tmp_path, parts=parts, progress=lambda line: None)
    assert CALLS == ["one", "two", "three"]
    interrupt["on"] = False
    CALLS.clear()
    lines = []
    result = write_report(preset, tmp_path, parts=parts, progress=lines.append, resume=True)
    assert CALLS == ["three", "four"]
    assert [p.state for p in result.parts] == ["passed", "failed", "passed", "passed"]
    assert any("one: kept from the earlier run" in line for line in lines)
    # a kept part is shown as it was: its figure, checks and seeds
    page = result.index.read_text(encoding="utf-8")
    assert "one figure" in page and "two check" in page
    summary = json.loads((tmp_path / "report.json").read_text())
    assert summary["complete"] and summary["n_checks"] == 4 and summary["n_passed"] == 3
    # a resume of another seed would mix two reports
    with pytest.raises(ValueError, match=r"`--resume`: .* holds a report of preset 'tiny', seed 5 \(now 'tiny', "
                                         r"seed 6\)"):
        write_report(Preset("tiny", seed=6, processes=1), tmp_path, parts=parts, resume=True)


def test_resume_reruns_a_part_whose_figure_is_gone(tmp_path):
    parts = [_part("one"), _part("two")]
    preset = Preset("tiny", seed=5, processes=1)
    write_report(preset, tmp_path, parts=parts, progress=lambda line: None)
    (tmp_path / "sections" / "two-figure-1.png").unlink()
    CALLS.clear()
    write_report(preset, tmp_path, parts=parts, progress=lambda line: None, resume=True)
    assert CALLS == ["two"]
