"""Tests of salt_core.analysis: intervals against hand calculations and published values, statistics of
hand-built trajectories whose answers are known.

- mean_ci: the Student-t interval written out by hand with scipy.stats.t, a t-table value, the n < 2 cases, and the
  coverage of the interval on normal samples (a binomial bound at fixed seed).
- wilson_interval: Newcombe (1998), Table I, method 3 (Wilson score without continuity correction): 81/263, 15/148,
  0/20, 1/29; its symmetry k <-> n - k.
- summarize / ensemble_summary / lateral_dispersion on Trajectory objects built from small arrays.
"""

import math
import re

import numpy as np
import pytest
from scipy import stats

from salt_core import analysis
from salt_core.analysis import ensemble_summary, lateral_dispersion, mean_ci, summarize, wilson_interval
from salt_core.params import SaltationParams
from salt_core.saltation import COLLISION_COLUMNS, JUMP_COLUMNS, SECTOR_COLUMNS, STATUS_MESSAGES, Trajectory


# -- mean_ci ----------------------------------------------------------------------------------------------------

def test_mean_ci_by_hand():
    x = [2.1, 3.4, 1.9, 5.0, 4.2]
    n = 5
    mean = sum(x) / n                                            # 3.32
    std = math.sqrt(sum((v - mean) ** 2 for v in x) / (n - 1))
    for c in (0.95, 0.9, 0.5, 0.999):
        half = stats.t.ppf(0.5 + c / 2, n - 1) * std / math.sqrt(n)
        m, s, lo, hi, k = mean_ci(x, confidence=c)
        assert k == n
        assert m == pytest.approx(mean, rel=1e-15)
        assert s == pytest.approx(std, rel=1e-14)
        assert lo == pytest.approx(mean - half, rel=1e-12)
        assert hi == pytest.approx(mean + half, rel=1e-12)
    assert mean_ci(np.array(x).reshape(5, 1)) == mean_ci(x)   # any shape, flattened


def test_mean_ci_t_table():
    # [1, 2, 3]: mean 2, std 1, t_{0.975, 2} = 4.303 (any t table): 2 -+ 4.303/sqrt(3)
    m, s, lo, hi, n = mean_ci([1.0, 2.0, 3.0])
    assert (m, s, n) == (2.0, 1.0, 3)
    assert hi - m == pytest.approx(4.3027 / math.sqrt(3.0), rel=1e-4)
    assert m - lo == pytest.approx(hi - m, rel=1e-14)
    # constant samples: a zero-width interval
    assert mean_ci([0.5] * 4) == (0.5, 0.0, 0.5, 0.5, 4)


def test_mean_ci_small_and_non_finite():
    m, s, lo, hi, n = mean_ci([])
    assert n == 0 and all(math.isnan(v) for v in (m, s, lo, hi))
    m, s, lo, hi, n = mean_ci([4.0])
    assert (m, n) == (4.0, 1) and all(math.isnan(v) for v in (s, lo, hi))
    # non-finite values are left out; n counts the values used
    assert mean_ci([1.0, math.nan, 2.0, 3.0, math.inf]) == mean_ci([1.0, 2.0, 3.0])
    assert mean_ci([math.nan])[4] == 0


@pytest.mark.parametrize("bad", [0.0, 1.0, 1.5, -0.1, True, "0.95", math.nan])
def test_mean_ci_bad_confidence(bad):
    with pytest.raises(ValueError, match=re.escape(f"`confidence` must be in (0, 1) (got {bad!r})")):
        mean_ci([1.0, 2.0], confidence=bad)


def test_mean_ci_coverage():
    """95 % intervals from n = 5 normal samples cover the true mean in 95 % of 4000 trials (binomial 4-sigma band)."""
    rng = np.random.default_rng(20240601)
    trials = 4000
    samples = rng.normal(1.7, 0.3, size=(trials, 5))
    hits = 0
    for row in samples:
        _, _, lo, hi, _ = mean_ci(row)
        hits += lo <= 1.7 <= hi
    sd = math.sqrt(trials * 0.95 * 0.05)
    assert abs(hits - 0.95 * trials) < 4 * sd


# -- Wilson interval --------------------------------------------------------------------------------------------

@pytest.mark.parametrize("k,n,lo,hi", [(81, 263, 0.2553, 0.3662), (15, 148, 0.0624, 0.1605), (0, 20, 0.0, 0.1611),
                                       (1, 29, 0.0061, 0.1718)])
def test_wilson_newcombe_1998(k, n, lo, hi):
    p, a, b = wilson_interval(k, n)
    assert p == k / n
    assert a == pytest.approx(lo, abs=6e-5)
    assert b == pytest.approx(hi, abs=6e-5)


def test_wilson_by_formula_and_symmetry():
    z = stats.norm.ppf(0.95)   # 90 %
    k, n = 7, 40
    p = k / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z / (1 + z * z / n) * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n))
    assert wilson_interval(k, n, 0.9) == pytest.approx((p, centre - half, centre + half), rel=1e-12)
    for k in range(0, 11):
        _, lo, hi = wilson_interval(k, 10)
        _, lo2, hi2 = wilson_interval(10 - k, 10)
        assert lo == pytest.approx(1.0 - hi2, abs=1e-15) and hi == pytest.approx(1.0 - lo2, abs=1e-15)
        assert 0.0 <= lo <= k / 10 <= hi <= 1.0
    assert wilson_interval(10, 10)[2] == 1.0 and wilson_interval(0, 10)[1] == 0.0
    assert all(math.isnan(v) for v in wilson_interval(0, 0))


def test_wilson_bad_counts():
    with pytest.raises(ValueError, match=re.escape("`k` must be in [0, n] = [0, 3] (got 4)")):
        wilson_interval(4, 3)
    with pytest.raises(ValueError, match=re.escape("`n` must be an integer >= 0 (got 2.0)")):
        wilson_interval(1, 2.0)
    with pytest.raises(ValueError, match=re.escape("`k` must be an integer >= 0 (got -1)")):
        wilson_interval(-1, 2)


# -- summaries of hand-built trajectories -----------------------------------------------------------------------

def run_of(jumps, status="max_jumps", params=None, n_collisions=None):
    """A Trajectory whose jumps are given as dicts of JUMP_COLUMNS values (missing ones 0)."""
    params = SaltationParams() if params is None else params
    table = np.zeros((len(jumps), len(JUMP_COLUMNS)))
    for r, values in enumerate(jumps):
        for name, v in values.items():
            table[r, JUMP_COLUMNS.index(name)] = v
    n_coll = len(jumps) + 1 if n_collisions is None else n_collisions
    return Trajectory(status=status, reason="", t_end=1.0, final_state=np.zeros(9), jumps=table,
                      collisions=np.zeros((n_coll, len(COLLISION_COLUMNS))),
                      sectors=np.zeros((len(jumps) + 1, len(SECTOR_COLUMNS))), spheres=np.zeros((0, 6)),
                      path=np.zeros((0, 4)), counters={}, params=params)


THREE = [dict(length=0.02, lateral_shift=1e-3, duration=0.1, height=2e-3, mean_velocity=0.2, impact_angle=10.0,
              rebound_angle=40.0),
         dict(length=0.04, lateral_shift=-1e-3, duration=0.2, height=4e-3, mean_velocity=0.2, impact_angle=12.0,
              rebound_angle=30.0),
         dict(length=0.06, lateral_shift=3e-3, duration=0.3, height=6e-3, mean_velocity=0.2, impact_angle=14.0,
              rebound_angle=20.0)]


def test_summarize_known_answers():
    s = summarize(run_of(THREE, n_collisions=7))
    t2 = stats.t.ppf(0.975, 2)
    length = s["jumps"]["length"]
    assert length["unit"] == "m" and length["n"] == 3
    assert length["mean"] == pytest.approx(0.04, rel=1e-14)
    assert length["std"] == pytest.approx(0.02, rel=1e-12)
    assert length["ci_low"] == pytest.approx(0.04 - t2 * 0.02 / math.sqrt(3), rel=1e-12)
    assert length["ci_high"] == pytest.approx(0.04 + t2 * 0.02 / math.sqrt(3), rel=1e-12)
    assert s["jumps"]["lateral_shift"]["mean"] == pytest.approx(1e-3, rel=1e-12)
    assert s["jumps"]["duration"]["mean"] == pytest.approx(0.2, rel=1e-14)
    assert s["jumps"]["height"]["mean"] == pytest.approx(4e-3, rel=1e-14)
    assert s["jumps"]["mean_velocity"]["std"] == pytest.approx(0.0, abs=1e-15)
    assert s["jumps"]["impact_angle"] == pytest.approx(dict(mean=12.0, std=2.0, ci_low=12 - t2 * 2 / math.sqrt(3),
                                                            ci_high=12 + t2 * 2 / math.sqrt(3), n=3, unit="deg"))
    assert s["jumps"]["rebound_angle"]["mean"] == pytest.approx(30.0)
    assert set(s["jumps"]) == set(analysis.JUMP_QUANTITIES)
    # dimensionless: d_s = 5 mm, u* = 0.025 m/s
    d = s["dimensionless"]
    assert d["length_over_d_s"]["mean"] == pytest.approx(8.0, rel=1e-14)        # 0.04 / 0.005
    assert d["length_over_d_s"]["std"] == pytest.approx(4.0, rel=1e-12)
    assert d["height_over_d_s"]["mean"] == pytest.approx(0.8, rel=1e-14)
    assert d["velocity_over_u_star"]["mean"] == pytest.approx(8.0, rel=1e-14)   # 0.2 / 0.025
    assert s["counts"] == {"jumps": 3, "collisions": 7, "sectors": 4, "spheres": 0, "collisions_per_jump": 7 / 3}
    assert s["status"] == "max_jumps" and s["confidence"] == 0.95


def test_summarize_without_flow_and_without_jumps():
    still = SaltationParams().replace(flow={"u_star": 0.0})
    s = summarize(run_of(THREE, params=still))
    assert "velocity_over_u_star" not in s["dimensionless"]   # U/u* only for u* > 0
    assert s["dimensionless"]["length_over_d_s"]["n"] == 3
    s = summarize(run_of([], status="stuck"))
    assert s["counts"]["jumps"] == 0 and math.isnan(s["counts"]["collisions_per_jump"])
    for stat in list(s["jumps"].values()) + list(s["dimensionless"].values()):
        assert stat["n"] == 0 and math.isnan(stat["mean"]) and math.isnan(stat["ci_low"])
    one = summarize(run_of(THREE[:1]))["jumps"]["length"]
    assert one["mean"] == 0.02 and one["n"] == 1 and math.isnan(one["ci_high"])


def test_ensemble_summary():
    runs = [run_of(THREE[:2], status="stuck"), run_of([], status="stuck"), run_of(THREE, status="max_jumps"),
            run_of(THREE[1:2], status="passed_through")]
    e = ensemble_summary(runs, confidence=0.9)
    assert e["runs"] == 4
    assert set(e["status_counts"]) == set(STATUS_MESSAGES)
    assert e["status_counts"]["stuck"] == 2 and e["status_counts"]["max_jumps"] == 1
    assert e["status_counts"]["passed_through"] == 1 and e["status_counts"]["suspended"] == 0
    # 6 jumps in all; 2 stuck runs -> 8 landings with an outcome, 2 of them sticking
    st = e["sticking"]
    assert (st["stuck_runs"], st["total_jumps"], st["trials"]) == (2, 6, 8)
    assert (st["probability"], st["ci_low"], st["ci_high"]) == wilson_interval(2, 8, 0.9)
    assert st["per_jump_rate"] == pytest.approx(2 / 6)
    pooled = [j["length"] for j in THREE[:2] + THREE + THREE[1:2]]
    m, s, lo, hi, n = mean_ci(pooled, 0.9)
    assert e["jumps"]["length"] == pytest.approx(dict(mean=m, std=s, ci_low=lo, ci_high=hi, n=n, unit="m"))
    assert e["dimensionless"]["length_over_d_s"]["mean"] == pytest.approx(m / 5e-3)
    assert e["jumps_per_run"]["mean"] == pytest.approx(6 / 4)
    assert e["counts"]["jumps"] == 6 and e["counts"]["collisions"] == 3 + 1 + 4 + 2


def test_ensemble_summary_of_nothing():
    e = ensemble_summary([])
    assert e["runs"] == 0 and e["counts"]["jumps"] == 0
    assert math.isnan(e["sticking"]["probability"]) and e["jumps"]["length"]["n"] == 0


def test_lateral_dispersion_known_variance():
    # two mirror-image runs, 1 mm jumps sideways: Z = +-1 mm after X = 2 cm, +-2 mm after X = 4 cm
    mm = 1e-3
    a = run_of([dict(length=0.02, lateral_shift=mm)] * 2)
    b = run_of([dict(length=0.02, lateral_shift=-mm)] * 2)
    d = lateral_dispersion([a, b], bins=[0.0, 0.03, 0.05])
    assert d["n"] == [2, 2]
    assert d["x_mean_m"] == pytest.approx([0.02, 0.04])
    assert d["variance_m2"] == pytest.approx([2 * mm**2, 8 * mm**2])   # var(+-1) = 2, var(+-2) = 8 (ddof=1)
    d = lateral_dispersion([a, b], bins=2)   # equal bins over [0, 4 cm], the last one closed
    assert d["x_edges_m"] == pytest.approx([0.0, 0.02, 0.04])
    assert d["n"] == [0, 4] and math.isnan(d["variance_m2"][0])
    with pytest.raises(ValueError, match=re.escape("`bins` must be an integer >= 1")):
        lateral_dispersion([a], bins=0)
    with pytest.raises(ValueError, match="increasing"):
        lateral_dispersion([a], bins=[0.0, 0.0])
    assert ensemble_summary([a, b], bins=[0.0, 0.03, 0.05])["lateral_dispersion"]["variance_m2"] == \
        pytest.approx([2 * mm**2, 8 * mm**2])
