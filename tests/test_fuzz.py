"""The fuzz harness on a small sample: random parameter sets across the declared space run to a physical status
or a named failure, never an exception; the draws are reproducible and inside their ranges."""

import math

import numpy as np
import pytest

from salt_core.fuzz import RANGES, REFUSED_START, fuzz, random_params, summarize_cases
from salt_core.saltation import STATUS_MESSAGES


def test_the_draws_are_reproducible_and_inside_their_ranges():
    a = [random_params(np.random.default_rng(s)) for s in range(40)]
    b = [random_params(np.random.default_rng(s)) for s in range(40)]
    assert [p.to_dict() for p in a] == [p.to_dict() for p in b]
    lo, hi, _ = RANGES["size_ratio"]
    for p in a:
        assert RANGES["diameter"][0] <= p.particle.diameter <= RANGES["diameter"][1]
        assert lo * (1 - 1e-12) <= p.particle.diameter / p.bed.diameter <= hi * (1 + 1e-12)
        assert RANGES["density"][0] <= p.particle.density <= RANGES["density"][1]
        assert p.flow.u_star <= 2.0
    # every switch is drawn both ways, both beds and every drag law appear
    assert {p.bed.kind for p in a} == {"hexagonal", "cubic"}
    assert {p.contact.wet for p in a} == {True, False}
    assert {p.forces.basset for p in a} == {True, False}
    assert len({p.forces.drag_law for p in a}) == 3
    assert {p.start.kind for p in a} == {"release", "launch", "saltating"}
    assert {p.jumps.definition for p in a} == {"zone_exit", "flight"}
    assert {p.flow.shields_curve for p in a} == {"soulsby-whitehouse", "brownlie"}
    assert len({p.bed.rings for p in a}) > 4


@pytest.mark.slow
def test_a_small_sample_ends_without_exceptions():
    cases = fuzz(8, seed=3, max_jumps=10, t_max=5.0)
    summary = summarize_cases(cases)
    assert summary["runs"] == 8 and "exception" not in summary["by_status"], summary
    for c in cases:
        assert c.status in STATUS_MESSAGES or (c.status == "refused" and c.reason.startswith(REFUSED_START))
        assert (c.reason != "") == (c.status in ("failed", "refused"))
        assert math.isfinite(c.wall)
    # both beds' bottoms are run, and the pass-through fraction is reported with each
    assert {c.params["bed"]["support_layer"] for c in cases} == {True, False}
    assert sum(n for _, n in list(summary["passed_through"].values())[:2]) == 8
    # a case does not depend on how many were run
    again = fuzz(3, seed=3, max_jumps=10, t_max=5.0)
    assert [(c.status, c.jumps, c.steps) for c in again] == [(c.status, c.jumps, c.steps) for c in cases[:3]]
