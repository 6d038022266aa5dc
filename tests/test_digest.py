"""The loop's results bit for bit: a fixed set of runs (tests/run_digest.py) against their stored digests, in this
process and in processes that compute as other x86-64 machines would (tests/machine_bits.py).

A change that moves code around (layouts, kernels, the loop's structure) must leave every digest as it is. A change
of the physics or of the numerics changes them on purpose: then run ``python tests/run_digest.py`` (and the same
with ``GLIBC_TUNABLES=glibc.cpu.hwcaps=-AVX2,-FMA,-AVX,-FMA4`` for the second table) and store the new digests
here, saying in the commit why the runs changed.
"""

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

import machine_bits
from run_digest import digests as compute_digests

HERE = Path(__file__).resolve().parent

DIGESTS = {
    "hexagonal": "9a77f90ab56dfafb81de25cf6d80c5e33042b2ef829f3ce0564d572c50e0609a",
    "cubic": "d5f048b0e31356ac63203682f1f95652386043d71f97063aa0d52e6bec79a564",
    "basset": "da0945fc769e1f70970321c13ad4ecf11605d2f33579ae8d80dbfeae6db64322",
    "wet": "2ed1e5f3b49c51ba274d4af347765c02f77e7210ff441c345f24aafa50443004",
    "fig4_sticks": "66b69ef49db15ac6615a597f4188132f4c96bc2d2e1e94fbd1becc08248d38f2",
    "sand_rolls": "c7428397b7d6d65e673ed7de1c2a85d388c5708892b472508e18495c2998e051",
    "yen_slope": "eb0ce12a8660f80db15aa323aaf634391023bef80c02759fd13b00cf51733540",
    "light_no_magnus": "850a3338362f33bbf75f529fa9f8b4a21e03defd32234631433c4d8bce0f973f",
    "fixed_pocket": "fa4e009c2d20d3d15a1d0c1357ba464a25e2761a5514f49667220602f3c5bc11",
}

#: the same runs where glibc's libm has no FMA variants to pick (a CPU without FMA or AVX2): its exp, log, pow,
#: sin, … round otherwise in about one argument in 1 500, and five of the nine runs part from the others
DIGESTS_WITHOUT_FMA = {
    **DIGESTS,
    "hexagonal": "589a9855d51474de4485d63073944012e4e65ed0be94c69fac84c3cd8db5ea08",
    "cubic": "f8a95b7b33da12c791cf0aa77cd8fbb4469a4b29d9111e9b60060a4eeffe82c4",
    "basset": "12a9aa6f2dabf4570c199b76cdd98a712a1d526490ecd68bf32c478c0cdcd4b4",
    "light_no_magnus": "b432403d1a135fbc2de7850a62e4833125e9d0c24bf21dacc978afb30cac5958",
    "fixed_pocket": "aebbfce6bcfa84753bfaa2462c5eef05ba29bb782d32109244986bd5d63d4f85",
}

not_here = machine_bits.stored_digests_apply()
pytestmark = pytest.mark.skipif(not_here is not None, reason=str(not_here))


def expected(environ=None):
    return DIGESTS if machine_bits.glibc_uses_fma(environ) else DIGESTS_WITHOUT_FMA


def digests_in_subprocess(env, *flags):
    env = {**env, "PYTHONPATH": os.pathsep.join([str(HERE.parent), str(HERE)])}
    proc = subprocess.run([sys.executable, str(HERE / "run_digest.py"), "--json", *flags], env=env,
                          capture_output=True, text=True, timeout=1800)
    assert proc.returncode == 0, proc.stderr[-3000:]
    return json.loads(proc.stdout)


def generic_cache_dir():
    base = os.environ.get("SALTATION_CACHE_DIR") or os.path.join(
        os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache"), "saltation")
    return os.path.join(base, "generic-cpu")


@pytest.fixture(scope="module")
def digests():
    return compute_digests()


@pytest.mark.parametrize("label", sorted(DIGESTS))
def test_runs_are_bitwise_unchanged(digests, label):
    assert digests[label] == expected()[label]


def test_every_case_is_checked(digests):
    assert sorted(digests) == sorted(DIGESTS) == sorted(DIGESTS_WITHOUT_FMA)


@pytest.mark.slow
def test_the_same_bits_without_vector_kernels_and_on_the_generic_cpu():
    # numpy's AVX2/AVX-512 kernels off, OpenBLAS's oldest kernels, numba compiled for the baseline x86-64 (in a
    # cache of its own: the first run here compiles every kernel)
    env = machine_bits.other_machine_env(generic_cache_dir())
    assert digests_in_subprocess(env) == expected(env)


@pytest.mark.slow
def test_the_same_bits_when_numpy_rounds_its_transcendentals_otherwise():
    # what a CPU with AVX-512 does to numpy's exp, log, sin, power, … : nothing of it may reach a run
    assert digests_in_subprocess(dict(os.environ), "--numpy-one-ulp-off") == expected()


@pytest.mark.slow
@pytest.mark.skipif(not machine_bits.glibc_uses_fma(), reason="glibc's libm runs without FMA here already")
def test_glibc_without_its_fma_variants_gives_the_second_table():
    env = {**os.environ, "GLIBC_TUNABLES": machine_bits.NO_FMA_TUNABLES}
    assert digests_in_subprocess(env) == DIGESTS_WITHOUT_FMA
