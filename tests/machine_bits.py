"""What another machine can change in the arithmetic, reproduced on this one.

- numpy picks the vector kernels of its ufuncs by the CPU when it is imported (``NPY_DISABLE_CPU_FEATURES`` turns
  them off); OpenBLAS picks its kernels by the CPU (``OPENBLAS_CORETYPE`` sets them); numba compiles for the host
  CPU (``NUMBA_CPU_NAME=generic`` for the baseline x86-64). :func:`other_machine_env` sets all three.
- This machine may lack the vector set another one has (AVX-512 here): :func:`numpy_one_ulp_off` moves the result
  of every dispatched transcendental ufunc by one ulp, the size of the difference such a CPU makes. A result that
  does not change under it does not go through those kernels.
- glibc's libm picks FMA variants of ``exp``, ``log``, ``pow``, ``sin``, … on CPUs with FMA and AVX2, and those round
  differently from the SSE2 ones in about one argument in 1 500 (measured): :data:`NO_FMA_TUNABLES` turns them off.
"""

import contextlib
import os
import platform

import numpy as np

#: numpy's ufuncs whose float64 loops a CPU's vector set may round differently (AVX-512 SVML, AVX2 kernels)
DISPATCHED_UFUNCS = ("exp", "exp2", "expm1", "log", "log2", "log10", "log1p", "sin", "cos", "tan", "arcsin",
                     "arccos", "arctan", "arctan2", "sinh", "cosh", "tanh", "arcsinh", "arccosh", "arctanh",
                     "power", "float_power", "hypot", "cbrt")

#: glibc's libm without its FMA, AVX and AVX2 variants (glibc >= 2.33 names)
NO_FMA_TUNABLES = "glibc.cpu.hwcaps=-AVX2,-FMA,-AVX,-FMA4"


def numpy_dispatch_targets():
    """The names of the vector targets this numpy dispatches to, as ``NPY_DISABLE_CPU_FEATURES`` takes them."""
    try:
        from numpy._core._multiarray_umath import __cpu_dispatch__
    except ImportError:  # numpy 1.x
        from numpy.core._multiarray_umath import __cpu_dispatch__
    return list(__cpu_dispatch__)


def other_machine_env(cache_dir, base=None):
    """The environment of a process that computes as a baseline x86-64 machine would: numpy's vector kernels off,
    OpenBLAS's oldest x86-64 kernels, numba compiling for the generic CPU into its own ``cache_dir``."""
    env = dict(os.environ if base is None else base)
    env.update(NPY_DISABLE_CPU_FEATURES=" ".join(numpy_dispatch_targets()), OPENBLAS_CORETYPE="Prescott",
               NUMBA_CPU_NAME="generic", SALTATION_CACHE_DIR=str(cache_dir))
    env.pop("NUMBA_CPU_FEATURES", None)
    return env


def stored_digests_apply():
    """Why the stored digests cannot be expected here, or None: they are the bits of x86-64 with glibc's libm."""
    if platform.machine() not in ("x86_64", "AMD64"):
        return f"the digests are stored for x86-64 (this is {platform.machine()})"
    if platform.libc_ver()[0] != "glibc":
        return "the digests are stored for glibc's libm (this C library is another)"
    return None


def glibc_uses_fma(environ=None):
    """Whether glibc's libm runs its FMA variants here: the CPU has FMA and AVX2, and no tunable turns them off."""
    environ = os.environ if environ is None else environ
    if "-FMA" in environ.get("GLIBC_TUNABLES", "") or "-AVX2" in environ.get("GLIBC_TUNABLES", ""):
        return False
    try:
        with open("/proc/cpuinfo", encoding="ascii", errors="replace") as f:
            flags = next((line.split(":", 1)[1].split() for line in f if line.startswith("flags")), [])
    except OSError:
        return True
    return "fma" in flags and "avx2" in flags


@contextlib.contextmanager
def numpy_one_ulp_off():
    """numpy's dispatched transcendental ufuncs replaced by copies whose results are one ulp off: what a CPU with
    another vector set can do to them. Compiled kernels are not affected (they call the C library)."""
    saved = {name: getattr(np, name) for name in DISPATCHED_UFUNCS}

    def off(ufunc):
        def call(*args, **kwargs):
            return np.nextafter(ufunc(*args, **kwargs), np.inf)
        return call

    try:
        for name, ufunc in saved.items():
            setattr(np, name, off(ufunc))
        yield
    finally:
        for name, ufunc in saved.items():
            setattr(np, name, ufunc)
