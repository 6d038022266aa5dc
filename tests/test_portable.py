"""salt_core.portable: the C library element by element and sums in a fixed order, so that a value does not depend
on numpy's vector kernels or OpenBLAS's; each function against its definition, numpy within an ulp, and the edges."""

import math

import numpy as np
import pytest

from salt_core import portable

X = np.random.default_rng(3).uniform(-30.0, 30.0, size=(7, 11))


def test_exp_log_hypot_and_atan2_are_the_c_librarys_element_by_element():
    assert portable.exp(X).tolist() == [[math.exp(v) for v in row] for row in X.tolist()]
    assert portable.log(np.abs(X)).tolist() == [[math.log(abs(v)) for v in row] for row in X.tolist()]
    assert portable.hypot(X, 2.5).tolist() == [[math.hypot(v, 2.5) for v in row] for row in X.tolist()]
    assert portable.degrees_atan2(X, -X).tolist() == \
        [[math.degrees(math.atan2(v, -v)) for v in row] for row in X.tolist()]
    # shapes and scalars as numpy's
    assert portable.exp(X).shape == X.shape and isinstance(portable.exp(1.0), float)
    assert portable.exp(X) == pytest.approx(np.exp(X), rel=2.3e-16)


def test_the_edges_are_numpys():
    assert portable.log([0.0, -1.0, 1.0]).tolist()[0] == -math.inf
    assert math.isnan(portable.log(-1.0)) and portable.log(1.0) == 0.0
    assert portable.exp(1000.0) == math.inf and portable.exp(-1000.0) == 0.0
    assert portable.exp([]).shape == (0,)


@pytest.mark.parametrize("start,stop,num", [(0.3, 2.5, 9), (2.5, 0.3, 7), (1e-3, 10.0, 40), (1.0, 1.0, 3),
                                            (0.7, 3.0, 2), (0.7, 3.0, 1)])
def test_geomspace_is_numpys_algorithm_with_both_ends_exact(start, stop, num):
    g = portable.geomspace(start, stop, num)
    a, b = math.log10(start), math.log10(stop)
    step = (b - a) / (num - 1) if num > 1 else 0.0      # numpy's linspace: k * step + start
    inner = [math.pow(10.0, k * step + a) for k in range(num)]
    assert g.tolist() == ([start] + inner[1:-1] + [stop] if num > 1 else [start])
    assert g == pytest.approx(np.geomspace(start, stop, num), rel=4.5e-16)


def test_geomspace_needs_positive_ends():
    with pytest.raises(ValueError, match=r"geomspace needs start and stop > 0 \(got 0.0, 1.0\)"):
        portable.geomspace(0.0, 1.0, 3)


def test_dot_and_norms_sum_in_index_order():
    a, b = X[0], X[1]
    total = 0.0
    for u, v in zip(a.tolist(), b.tolist()):
        total += u * v
    assert portable.dot(a, b) == total
    assert portable.dot(a, b) == pytest.approx(float(np.dot(a, b)), rel=1e-13)
    assert portable.norm(a) == math.sqrt(portable.dot(a, a))
    assert portable.norms(X).tolist() == [portable.norm(row) for row in X]
    assert portable.norms(X) == pytest.approx(np.linalg.norm(X, axis=1), rel=1e-15)
    with pytest.raises(ValueError, match=r"dot needs vectors of one length \(got 11 and 3\)"):
        portable.dot(a, [1.0, 2.0, 3.0])


def test_solve2_is_cramers_rule():
    m, r = [[2.0, 1.0], [1.0, 3.0]], [1.0, 2.0]
    assert portable.solve2(m, r).tolist() == [0.2, 0.6]
    assert portable.solve2(m, r) == pytest.approx(np.linalg.solve(m, r), rel=1e-15)
    with pytest.raises(np.linalg.LinAlgError, match=r"singular 2x2 system \(determinant 0.0\)"):
        portable.solve2([[1.0, 2.0], [2.0, 4.0]], r)
