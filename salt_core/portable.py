"""Array maths whose bits do not depend on the CPU: the C library's scalar functions, element by element.

numpy picks its vector kernels when it is imported, by the CPU's vector set: its AVX-512 ``exp``, ``log``, ``sin``,
``power``, ``arctan2``, ``hypot``, … (and its AVX2 ``tanh``) round differently in the last bit from the baseline
ones, and ``np.dot``, ``@`` and ``np.linalg`` go through OpenBLAS, whose kernels (and so their order of summation)
are chosen by CPU too. A value that feeds a trajectory, a bed or a reported statistic goes through this module
instead: ``math`` is the C library the compiled kernels call, and sums of products are written out in a fixed
order. Elementwise ``+ - * /``, ``sqrt``, ``np.sum`` (pairwise, in a fixed order) and comparisons are exact in
IEEE arithmetic and need no help. What is and is not guaranteed: docs/performance.md, "The same bits everywhere".
"""

import math

import numpy as np

__all__ = ["exp", "log", "geomspace", "dot", "norm", "norms", "hypot", "degrees_atan2", "solve2"]


def _exp(v):
    try:
        return math.exp(v)
    except OverflowError:
        return math.inf


def _elementwise(func, x):
    a = np.asarray(x, dtype=np.float64)
    out = np.fromiter((func(float(v)) for v in a.ravel()), dtype=np.float64, count=a.size)
    return out.reshape(a.shape) if a.ndim else float(out[0])


def exp(x):
    """``e**x`` element by element [same shape as ``x``; a float for a scalar]."""
    return _elementwise(_exp, x)


def _log(v):
    if v > 0.0:
        return math.log(v)
    return -math.inf if v == 0.0 else math.nan


def log(x):
    """Natural logarithm element by element, ``-inf`` at 0 and NaN below, as numpy's [same shape as ``x``; a float
    for a scalar]."""
    return _elementwise(_log, x)


def geomspace(start, stop, num):
    """``num`` numbers from ``start`` to ``stop`` (both > 0, both kept exactly), evenly spaced in their logarithm:
    numpy's ``geomspace`` algorithm (``10**linspace(log10 start, log10 stop)``) through the C library, so the
    same bits as numpy gives where its ``power`` is the C library's (every CPU without AVX-512)."""
    if not (start > 0.0 and stop > 0.0):
        raise ValueError(f"geomspace needs start and stop > 0 (got {start!r}, {stop!r})")
    num = int(num)
    if num < 1:
        return np.empty(0)
    if num == 1:
        return np.array([float(start)])
    a, b = math.log10(start), math.log10(stop)
    step = (b - a) / (num - 1)
    out = np.array([math.pow(10.0, float(k) * step + a) for k in range(num)])
    out[0], out[-1] = start, stop
    return out


def dot(a, b) -> float:
    """The dot product of two vectors, summed in index order (no BLAS)."""
    a = np.asarray(a, dtype=np.float64).ravel()
    b = np.asarray(b, dtype=np.float64).ravel()
    if a.shape != b.shape:
        raise ValueError(f"dot needs vectors of one length (got {a.size} and {b.size})")
    total = 0.0
    for x, y in zip(a.tolist(), b.tolist()):
        total += x * y
    return total


def norm(a) -> float:
    """The Euclidean length of a vector, summed in index order (no BLAS)."""
    return math.sqrt(dot(a, a))


def norms(a):
    """The Euclidean length of each row of a (k, m) array [k], summed in column order."""
    a = np.asarray(a, dtype=np.float64)
    total = np.zeros(a.shape[0])
    for j in range(a.shape[1]):
        total = total + a[:, j] * a[:, j]
    return np.sqrt(total)


def hypot(x, y):
    """``sqrt(x**2 + y**2)`` element by element, the C library's ``hypot`` [same shape as the broadcast]."""
    x, y = np.broadcast_arrays(np.asarray(x, dtype=np.float64), np.asarray(y, dtype=np.float64))
    out = np.fromiter((math.hypot(u, v) for u, v in zip(x.ravel().tolist(), y.ravel().tolist())),
                      dtype=np.float64, count=x.size)
    return out.reshape(x.shape) if x.ndim else float(out[0])


def degrees_atan2(y, x):
    """``atan2(y, x)`` in degrees, element by element [same shape as the broadcast]."""
    y, x = np.broadcast_arrays(np.asarray(y, dtype=np.float64), np.asarray(x, dtype=np.float64))
    out = np.fromiter((math.degrees(math.atan2(u, v)) for u, v in zip(y.ravel().tolist(), x.ravel().tolist())),
                      dtype=np.float64, count=y.size)
    return out.reshape(y.shape) if y.ndim else float(out[0])


def solve2(m, r):
    """The solution of the 2x2 system ``m @ s = r`` by Cramer's rule (no LAPACK); ``LinAlgError`` when singular."""
    (a, b), (c, d) = np.asarray(m, dtype=np.float64).tolist()
    r0, r1 = np.asarray(r, dtype=np.float64).tolist()
    det = a * d - b * c
    if det == 0.0 or not math.isfinite(det):
        raise np.linalg.LinAlgError(f"singular 2x2 system (determinant {det!r})")
    return np.array([(r0 * d - b * r1) / det, (a * r1 - c * r0) / det])
