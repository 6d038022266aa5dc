"""One kernel, two ways to run it: numba-compiled where numba is installed, plain Python elsewhere.

YADE's own Python (Debian's python3, numpy 1.24) has no numba and imports the force laws from here, so every
kernel must stay valid plain Python. ``NUMBA_DISABLE_JIT=1`` (numba's own switch) runs the same source uncompiled,
which the tests use to check that both paths agree.
"""

try:
    import numba as _numba
except ImportError:  # YADE's python, or a minimal install
    _numba = None

HAVE_NUMBA = _numba is not None


def kernel(func):
    """Compile ``func`` in nopython mode with an on-disk cache, or return it unchanged without numba."""
    if _numba is None:
        return func
    return _numba.njit(cache=True, fastmath=False, error_model="numpy")(func)
