"""The compiled kernels' cache: keyed by the kernels' sources, not by where the checkout lies."""

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from salt_core._jit import HAVE_NUMBA

ROOT = Path(__file__).resolve().parents[1]

pytestmark = pytest.mark.skipif(not HAVE_NUMBA, reason="numba is not installed")

PROBE = ("import salt_core.turbulence as t; t.eddy_uniform(1, 2, 3); s = t.eddy_uniform.stats; "
         "print(sum(s.cache_hits.values()), sum(s.cache_misses.values()))")


def _probe(checkout, cache):
    env = {**os.environ, "PYTHONPATH": str(checkout), "SALTATION_CACHE_DIR": str(cache)}
    env.pop("NUMBA_DISABLE_JIT", None)
    out = subprocess.run([sys.executable, "-c", PROBE], env=env, cwd=checkout, capture_output=True, text=True,
                         timeout=600)
    assert out.returncode == 0, out.stderr[-2000:]
    return tuple(int(n) for n in out.stdout.split())


def test_a_kernel_compiled_in_one_checkout_loads_compiled_in_another_of_the_same_sources(tmp_path):
    for name in ("a", "b"):
        shutil.copytree(ROOT / "salt_core", tmp_path / name / "salt_core",
                        ignore=shutil.ignore_patterns("__pycache__"))
    cache = tmp_path / "cache"
    assert _probe(tmp_path / "a", cache) == (0, 1)       # compiled there
    assert _probe(tmp_path / "b", cache) == (1, 0)       # found compiled, in another directory
    # an edit to a kernel module is another cache: compiled again
    path = tmp_path / "b" / "salt_core" / "turbulence.py"
    path.write_text(path.read_text() + "\n# an edit\n")
    assert _probe(tmp_path / "b", cache) == (0, 1)
