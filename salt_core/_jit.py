"""One kernel, two ways to run it: numba-compiled where numba is installed, plain Python elsewhere.

YADE's own Python (Debian's python3, numpy 1.24) has no numba and imports the force laws from here, so every
kernel must stay valid plain Python. ``NUMBA_DISABLE_JIT=1`` (numba's own switch) runs the same source uncompiled,
which the tests use to check that both paths agree.

Numba's on-disk cache keys a kernel on its own file only: a kernel that inlines a callee from another module
would keep running the callee's old code after that module changed. So the cache lives in a directory named by
a hash of the source of every module that defines kernels, and an edit to any of them compiles everything afresh
(modules without kernels, such as the Python shells, do not count, unless kernels read their constants). Inside
it the kernels are filed by module name, not by where the checkout lies: another clone or worktree of the same
sources finds them compiled.
"""

import hashlib
import os
import sys
from pathlib import Path


# a module without kernels whose constants kernels read (numba freezes them into the compiled code) says so
KERNEL_CONSTANTS = b"# kernels read the constants of this module"


def _source_hash():
    digest = hashlib.sha256()
    for path in sorted(Path(__file__).parent.glob("*.py")):
        source = path.read_bytes()
        if b"@kernel" in source or KERNEL_CONSTANTS in source:
            digest.update(path.name.encode())
            digest.update(source)
    return digest.hexdigest()[:16]


def _cache_dir():
    base = os.environ.get("SALTATION_CACHE_DIR") or os.path.join(
        os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache"), "saltation")
    return os.path.join(base, f"numba-{_source_hash()}")


try:
    _had_numba = "numba" in sys.modules
    os.environ["NUMBA_CACHE_DIR"] = _cache_dir()
    # numba built against Intel's SVML vectorises loops of exp, log, sin, … with it: other roundings than the C
    # library's, chosen by the CPU's vector set (docs/performance.md, "The same bits everywhere")
    os.environ["NUMBA_DISABLE_INTEL_SVML"] = "1"
    import numba as _numba
    if _had_numba:  # numba read its configuration already: make it see the cache directory
        _numba.config.reload_config()
except ImportError:  # YADE's python, or a minimal install
    _numba = None
except OSError:      # an unreadable home: run with numba's default cache location
    import numba as _numba


def _file_kernels_by_module():
    """Put the package's kernels in the cache directory itself (numba's own locator files them under a hash of
    the checkout's absolute path, so that each clone compiled everything again)."""
    try:
        from numba.core import caching
    except ImportError:
        return
    here = os.path.dirname(os.path.abspath(__file__))

    class PackageCacheLocator(caching.UserProvidedCacheLocator):
        def __init__(self, py_func, py_file):
            super().__init__(py_func, py_file)
            self._cache_path = os.path.join(caching.config.CACHE_DIR, "salt_core")

        @classmethod
        def from_function(cls, py_func, py_file):
            if os.path.dirname(os.path.abspath(py_file)) != here:
                return None
            return super().from_function(py_func, py_file)

    impl = getattr(caching, "CacheImpl", None) or getattr(caching, "_CacheImpl", None)   # (older numba: _CacheImpl)
    classes = getattr(impl, "_locator_classes", None)
    if isinstance(classes, list) and not any(c.__name__ == "PackageCacheLocator" for c in classes):
        classes.insert(0, PackageCacheLocator)


if _numba is not None:
    _file_kernels_by_module()

HAVE_NUMBA = _numba is not None
#: whether kernels run compiled (numba installed and NUMBA_DISABLE_JIT unset)
COMPILED = HAVE_NUMBA and not _numba.config.DISABLE_JIT


def kernel(func=None, *, allocates=False, inline=False):
    """Compile ``func`` in nopython mode with an on-disk cache, or return it unchanged without numba.

    A kernel works on the arrays it is given and never creates one, so it is compiled without numba's
    reference-counting runtime: with it, every call of a small kernel pays atomic increments and decrements on
    each array argument, which would dominate a trajectory's time. A kernel that creates or returns arrays is
    declared ``@kernel(allocates=True)``, and so is any kernel that calls one.
    """
    if func is None:
        return lambda f: kernel(f, allocates=allocates, inline=inline)
    if _numba is None:
        return func
    options = dict(cache=True, fastmath=False, error_model="numpy")
    if not allocates:
        options["_nrt"] = False
    if inline:
        options["inline"] = "always"
    return _numba.njit(**options)(func)
