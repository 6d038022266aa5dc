"""The README's commands and the files of ``examples/``, run as a user runs them."""

import re
import shlex
import subprocess
from pathlib import Path

import pytest

from salt_core.params import load_toml

REPO = Path(__file__).resolve().parents[1]
README = (REPO / "README.md").read_text()


def _block_after(heading: str) -> list[str]:
    """The indented command lines of the first code block under ``heading``."""
    section = README.split(heading, 1)[1]
    lines = []
    for line in section.splitlines()[1:]:
        if line.startswith("    ") and line.strip():
            lines.append(line.strip())
        elif lines:
            break
    return lines


def test_the_example_config_is_above_the_threshold_and_exportable():
    p = load_toml(REPO / "examples" / "yade.toml")
    assert p.transport_stage > 1.0 and not p.contact.wet and not p.forces.basset


def test_the_readme_names_the_two_quick_start_commands_exactly():
    assert "    bash scripts/setup.sh && .venv/bin/saltation report --out report\n" in README
    assert "    bash scripts/setup.sh && .venv/bin/python -m pytest -q\n" in README
    assert len(README.splitlines()) <= 150


@pytest.mark.yade
@pytest.mark.slow
def test_the_readme_yade_workflow_works_as_written(tmp_path):
    """Export, run, compare: the README's three commands from the repository's root, the output directory moved
    into a temporary one."""
    commands = _block_after("## The YADE workflow")
    assert len(commands) == 3 and "yade-export" in commands[0] and "yade-run" in commands[1]
    out = str(tmp_path / "yade1")
    outputs = []
    for command in commands:
        argv = [out if a == "yade1" else a for a in shlex.split(command)]
        proc = subprocess.run(argv, cwd=REPO, capture_output=True, text=True, timeout=900)
        assert proc.returncode == 0, (command, proc.stderr)
        assert "Traceback" not in proc.stderr
        outputs.append(proc.stdout)
    assert "wrote 4 scenes" in outputs[0]
    assert "ran 4 scenes (0 failed)" in outputs[1]
    rows = [line.split() for line in outputs[2].splitlines() if line.startswith("entry0")]
    assert len(rows) == 4, outputs[2]
    # every entry hit the same first sphere in both codes, and the rebound agrees to a few per cent of the impact
    for row in rows:
        ana, dem = row[4].split("|")
        assert ana == dem, row
        assert float(row[-1]) < 0.05, row
    # `saltation compare` on those 4 entries: where every entry agrees nothing fails, and what 4 entries cannot
    # decide says so, with the entries that would
    proc = subprocess.run([str(REPO / ".venv" / "bin" / "saltation"), "compare", out], cwd=REPO, capture_output=True,
                          text=True, timeout=900)
    assert proc.returncode == 0, proc.stderr
    verdicts = [line.split()[0] for line in proc.stdout.splitlines() if line.split()[:1] in (["PASS"], ["FAIL"],
                                                                                            ["UNDECIDED"])]
    assert "FAIL" not in verdicts and "UNDECIDED" in verdicts, proc.stdout
    assert "the sequence of bed spheres agrees in most entries: 4/4 = 100 %" in proc.stdout
    assert re.search(r"^UNDECIDED  the sequence of bed spheres agrees.*\n +about 22 entries would decide it", proc.stdout,
                     re.M), proc.stdout
    assert re.search(r"of \d+ checks \d+ pass, 0 fail, \d+ undecided", proc.stdout), proc.stdout
