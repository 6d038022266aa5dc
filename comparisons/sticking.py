"""Report part "sticking": the probability that a bed entry ends stuck, against u*, in salt_core and in YADE.

What is run
-----------
1. **salt_core sweep.** For each shear velocity u* of a grid from well below the threshold u*c to a few times it
   (the paper's Fig. 4 case u* = 0.025 m/s is one of the grid points), ``salt_core.saltation.simulate`` runs from
   the default release (at rest, 1 d_s above the bed). Every bed entry with at least one collision is a Bernoulli
   trial: it ends ``stuck`` or it does not (``left_zone``, ``passed_through``). An entry inside which the run ended
   for another reason (``max_jumps``, ``time_limit``, ``failed``: outcome ``run_ended``) has no outcome: it is left
   out and counted as *censored*. The per-entry sticking probability gets a Wilson interval. A few u* are added
   inside the grid interval where the measured probability crosses 1/2, so that the fit below has points on its
   slope.
2. **Onset.** A logistic fit in ln u* of the grouped outcomes, p = 1/(1 + exp(-(a + b ln u*))), by maximum
   likelihood; the onset u*_50 = exp(-a/b) is where p = 1/2. Its interval comes from a cluster bootstrap over runs
   (the runs of each u* are resampled with replacement, with all their entries), because the entries of one run
   are not independent. The fit is repeated at other bed packings sigma (salt_core only).
3. **Jumps before sticking** at the Fig. 4 case: the per-run number of jumps of the runs that ended stuck.
4. **YADE.** At a few u* (the Fig. 4 case and the grid points around the measured crossing of p = 1/2) the first
   bed entries of salt_core runs (``bed_entries``) are exported (ViscElMat, contact inertia "M", dry contact), run
   again by salt_core on exactly the exported spheres and in YADE from zone entry
   (:func:`comparisons.dem_runs.identical_bed_pair`; a bed that a grain leaves is exported again, wider along its
   path). YADE's verdict (``stuck`` against ``left_zone`` or
   ``passed_through``; ``left_bed``, ``time_limit`` and ``failed`` are undecided) is set against salt_core's outcome
   of the same entry in a 2x2 table, and the two probabilities are compared with Newcombe's interval for paired
   data of their difference (the entries on which the models agree narrow it). The entries of one u* (the one
   nearest p = 1/2) run again at a second contact time ``tc_check``: the tc-sensitivity row, YADE's probability at
   both with the paired interval of their difference.

Time limit. 3 s of simulated time (quick, full): long enough for the grains that hop low inside the zone near the
onset (docs/dem.md). Contact time. A stuck scene lasts 0.3-0.8 s of simulated time, most of it rolling and resting in
contact, where every step is at the contact's dt. The quick preset uses tc = 2e-4 s with dt = tc/25 (docs/yade.md: the restitution
then scatters by about ±0.01), the full preset dt = tc/50, the tiny one (tests) tc = 1e-3 s.
"""

from __future__ import annotations

import functools
import math
from dataclasses import asdict, dataclass, field, replace
from typing import NamedTuple

import numpy as np

from . import dem_runs
from .protocol import Part, Task
from .sections import Check, Figure, Section, Table, Timer, figure_png, part_seed_sequence
from .stats import (CONFIDENCE, difference_entries, difference_verdict, family_level, newcombe_interval,
                    paired_cells, paired_newcombe_interval, wilson_interval)

from salt_core import portable

__all__ = ["KEY", "TITLE", "FIG4_U_STAR", "SIGMA_RELS", "StickingSetup", "setup_for", "EntryCounts", "SweepPoint",
           "LogisticFit", "Onset", "YadePoint", "entry_counts", "u_star_grid", "sweep_point", "run_sweep",
           "crossing", "refinement", "PART", "fit_logistic", "logistic_midpoint", "interpolated_crossing",
           "bootstrap_midpoint", "newcombe_interval", "paired_newcombe_interval", "monotone_decrease",
           "yade_grid_indices", "yade_verdict",
           "yade_point", "agreement",
           "tc_difference", "agreement_check", "agreement_table", "run"]

KEY = "sticking"
TITLE = "Sticking: analytic model vs DEM"

#: The paper's Fig. 4 shear velocity [m/s] (d_s = d_b = 5 mm, sigma = d_b/3): always a point of the grid.
FIG4_U_STAR = 0.025
#: Span of the u* grid in transport stages u*/u*c.
STAGE_RANGE = (0.3, 2.5)
#: Bed packings sigma/d_b of the sigma sweep; the first is the default packing, that of the main sweep.
SIGMA_RELS = (1.0 / 3.0, 1.0 / 6.0, 1.0 / 2.0)
#: The Fig. 4 check: most runs (more than STICK_FRACTION_MIN of them) stick within JUMPS_WITHIN jumps.
JUMPS_WITHIN = 100
STICK_FRACTION_MIN = 0.5
#: Largest fraction of bootstrap replicates whose fit may fail for the onset interval to count.
BOOT_FAIL_MAX = 0.05
#: Smallest fraction of the YADE entries that must be decided in both models for the agreement check.
DECIDED_MIN = 0.98
#: Acceptance: the interval of the sticking difference is at most this far from its estimate on either side.
DIFFERENCE_HALF_WIDTH = 0.15
#: Wall-time limit of one YADE scene [s].
SCENE_TIMEOUT = 120.0

#: salt_core entry outcomes that are a trial, and whether they count as stuck
ENTRY_VERDICT = {"stuck": True, "left_zone": False, "passed_through": False}
#: YADE scene statuses that decide an entry, and whether they count as stuck
YADE_VERDICT = {"stuck": True, "left_zone": False, "passed_through": False}


@dataclass(frozen=True)
class StickingSetup:
    """Sizes and numerics of the part for one preset.

    Parameters
    ----------
    n_grid : points of the u* grid (geometric in u*/u*c over STAGE_RANGE, the Fig. 4 u* replacing the nearest).
    n_refine : u* added inside the grid interval where the measured probability crosses 1/2 (see
        :func:`refinement`).
    runs : salt_core runs per u* at the default packing; sigma_runs : runs per u* at the other packings.
    n_boot : bootstrap replicates of each onset fit.
    yade_points : number of u* values compared with YADE; yade_entries : bed entries per such u*.
    tc : ViscElMat contact time [s]; dt_fraction : dt = tc / dt_fraction; t_max : simulated limit of a scene [s].
    margin_rings : lattice rings exported around each sector; the export grows along a grain's path over its edge
        (comparisons.dem_runs.identical_bed_pair), and salt_core's verdict is its run on exactly those spheres.
    dt_free, force_interval, near_force_steps : the scenes' free-flight step and fluid-force refresh (SceneSpec);
    sample_dt : DEM path sampling [s] (the path along which a bed is widened).
    fan_reach : how far downstream of the zone entry the export reaches [d_b] (comparisons.dem_runs.DemSetup);
        grains near the onset roll and hop on along the bed for up to 40 d_b (docs/dem.md).
    yade_u_stars : the u* [m/s] compared with YADE; empty: ``yade_points`` of the grid, chosen around the onset.
    tc_check : contact time [s] of the tc-sensitivity row: the entries of one u* (the YADE point nearest the onset)
        run again in YADE at this tc, dt = tc_check / dt_fraction; 0: no row. tc_check_entries : how many of
        them (the first ones; 0: all); paired with themselves at the main tc, 60 entries give an interval of
        about ±0.1.
    """

    n_grid: int
    n_refine: int
    runs: int
    sigma_runs: int
    n_boot: int
    yade_points: int
    yade_entries: int
    tc: float = 2e-4
    dt_fraction: float = 25.0
    t_max: float = 3.0
    margin_rings: int = 1
    dt_free: float = 5e-5
    force_interval: float = 2e-4
    near_force_steps: int = 4
    sample_dt: float = 2e-3
    fan_reach: float = 32.0
    tc_check_entries: int = 0
    yade_u_stars: tuple = ()
    tc_check: float = 0.0

    @property
    def dt(self) -> float:
        """YADE time step [s]."""
        return self.tc / self.dt_fraction


def setup_for(preset) -> StickingSetup:
    """The sizes of ``preset`` (tiny: tests, quick: the default report, full: a longer run), with the settings of its
    config's [sticking] table over them."""
    setup = replace(preset.pick(
        tiny=StickingSetup(n_grid=5, n_refine=2, runs=10, sigma_runs=6, n_boot=100, yade_points=2, yade_entries=6,
                           tc=1e-3, tc_check=2e-3, t_max=1.0),
        quick=StickingSetup(n_grid=9, n_refine=3, runs=50, sigma_runs=30, n_boot=400, yade_points=5,
                            yade_entries=100, tc_check=5e-4, tc_check_entries=60),
        full=StickingSetup(n_grid=13, n_refine=5, runs=150, sigma_runs=80, n_boot=2000, yade_points=7,
                           yade_entries=1000, dt_fraction=50.0, tc_check=1e-4)), **preset.overrides("sticking"))
    n = setup.tc_check_entries
    if not (isinstance(n, int) and not isinstance(n, bool) and 0 <= n <= setup.yade_entries):
        raise ValueError(f"`tc_check_entries` must be an integer in [0, yade_entries = {setup.yade_entries}] "
                         f"(0: all of them; got {n!r})")
    return setup


# -- salt_core: entries, sweeps ---------------------------------------------------------------------------------

class EntryCounts(NamedTuple):
    """Bed entries with at least one collision in one run.

    stuck, trials : entries that ended stuck / that ended with an outcome (stuck, left_zone, passed_through).
    censored : entries without an outcome (the run ended inside them).
    first_stuck, first_trial : the same two counts for the run's first such entry only (the landing from release).
    """
    stuck: int
    trials: int
    censored: int
    first_stuck: int
    first_trial: int


def entry_counts(run) -> EntryCounts:
    """Count the bed entries of a ``salt_core.saltation.Trajectory`` (see :class:`EntryCounts`)."""
    from salt_core.saltation import entry_outcomes

    outcomes, coll = entry_outcomes(run.sectors)
    verdicts = [ENTRY_VERDICT.get(o) for o, c in zip(outcomes, coll) if c > 0]
    stuck = sum(v is True for v in verdicts)
    trials = sum(v is not None for v in verdicts)
    first = verdicts[0] if verdicts else None
    return EntryCounts(stuck=stuck, trials=trials, censored=len(verdicts) - trials,
                       first_stuck=int(first is True), first_trial=int(first is not None))


@dataclass
class SweepPoint:
    """The salt_core runs at one (sigma, u*): per-run entry counts, statuses and jump counts."""
    sigma_rel: float
    u_star: float
    stage: float
    counts: list = field(default_factory=list)     # EntryCounts per run
    statuses: list = field(default_factory=list)   # run status per run
    jumps: list = field(default_factory=list)      # jumps per run

    @property
    def k(self) -> int:
        return sum(c.stuck for c in self.counts)

    @property
    def n(self) -> int:
        return sum(c.trials for c in self.counts)

    @property
    def censored(self) -> int:
        return sum(c.censored for c in self.counts)

    def probability(self, confidence: float = CONFIDENCE) -> tuple[float, float, float]:
        """Per-entry sticking probability with its Wilson interval (NaN without trials)."""
        return wilson_interval(self.k, self.n, confidence)

    def per_run(self) -> tuple[np.ndarray, np.ndarray]:
        """(stuck, trials) per run, for the cluster bootstrap."""
        return (np.array([c.stuck for c in self.counts], dtype=float),
                np.array([c.trials for c in self.counts], dtype=float))


def u_star_grid(params, n: int, stage_range=STAGE_RANGE, include: float | None = FIG4_U_STAR) -> np.ndarray:
    """Shear velocities [m/s]: ``n`` points geometric in u*/u*c over ``stage_range``, the one nearest ``include``
    replaced by ``include`` (so that the grid holds the Fig. 4 case exactly; None: no such point); increasing."""
    if not (isinstance(n, int) and n >= 2):
        raise ValueError(f"`n_grid` must be an integer >= 2 (got {n!r})")
    u_c = params.critical_shear_velocity
    grid = u_c * portable.geomspace(stage_range[0], stage_range[1], n)
    if include is None:
        return grid
    if not grid[0] <= include <= grid[-1]:
        raise ValueError(f"`include` = {include} m/s must lie in the grid's span [{grid[0]:.4g}, {grid[-1]:.4g}] m/s "
                         f"(u*/u*c in {stage_range})")
    grid[np.argmin(np.abs(portable.log(grid / include)))] = include
    return np.sort(grid)


def sweep_point(params, u_star: float, runs: int, seed_sequence) -> SweepPoint:
    """``runs`` salt_core runs at ``u_star`` [m/s] with the other parameters of ``params``, run k seeded by child k
    of ``seed_sequence`` (so that a point's first runs do not depend on how many there are)."""
    from salt_core.saltation import simulate

    p = params.replace(flow={"u_star": float(u_star)})
    point = SweepPoint(sigma_rel=params.bed.sigma_rel, u_star=float(u_star), stage=p.transport_stage)
    for run_seed in seed_sequence.spawn(runs):
        run = simulate(p, np.random.default_rng(run_seed), record_path=False)
        point.counts.append(entry_counts(run))
        point.statuses.append(run.status)
        point.jumps.append(int(len(run.jumps)))
    return point


def run_sweep(params, u_stars, runs: int, seed_sequence) -> list[SweepPoint]:
    """:func:`sweep_point` at each u* [m/s] of ``u_stars``, point i seeded by child i of ``seed_sequence``."""
    return [sweep_point(params, u, runs, child) for u, child in zip(u_stars, seed_sequence.spawn(len(u_stars)))]


def crossing(points) -> tuple[int, int] | None:
    """Indices (i - 1, i) of the first neighbours, in increasing u*, with p >= 1/2 followed by p < 1/2; None if
    the measured probability never crosses 1/2 that way."""
    p = [pt.probability()[0] for pt in points]
    for i in range(1, len(p)):
        if p[i - 1] >= 0.5 > p[i]:
            return i - 1, i
    return None


def refinement(points, n_refine: int) -> list:
    """The ``n_refine`` u* [m/s] geometrically spaced strictly inside the grid interval where p crosses 1/2
    (:func:`crossing`), so that the onset fit has points on its slope; none when it does not cross."""
    bracket = crossing(points)
    if bracket is None or n_refine <= 0:
        return []
    lo, hi = points[bracket[0]].u_star, points[bracket[1]].u_star
    return [float(u) for u in portable.geomspace(lo, hi, n_refine + 2)[1:-1]]


# -- statistics -------------------------------------------------------------------------------------------------

@dataclass(frozen=True)
class LogisticFit:
    """Maximum-likelihood fit of p(x) = 1/(1 + exp(-(intercept + slope x))) to grouped binomial counts.

    ``midpoint`` = -intercept/slope is the x where p = 1/2; the ``deviance`` G^2 (twice the log-likelihood ratio to
    the saturated model) over ``dof`` = bins - 2 measures the fit (about 1 per dof for binomial scatter about a
    logistic curve, larger with overdispersion or another shape); ``converged`` is False when the likelihood has no
    finite maximum (separated data) or the iteration did not settle.
    """
    intercept: float
    slope: float
    converged: bool
    iterations: int
    deviance: float
    dof: int

    @property
    def midpoint(self) -> float:
        return -self.intercept / self.slope if self.converged and self.slope != 0.0 else math.nan

    def probability(self, x) -> np.ndarray:
        from scipy.special import expit
        return expit(self.intercept + self.slope * np.asarray(x, dtype=float))


def fit_logistic(x, k, n, *, max_iter: int = 100, tol: float = 1e-9) -> LogisticFit:
    """Fit a logistic curve in ``x`` to ``k`` successes out of ``n`` trials per bin (Newton's method).

    Parameters
    ----------
    x : array_like (m,)
        Bin positions (here ln u*, u* in m/s).
    k, n : array_like (m,)
        Successes and trials per bin (floats allowed); bins with n = 0 are left out.
    max_iter, tol : iteration limit and the step size [in the parameters] below which the fit has converged.
    """
    from scipy.special import expit, log_expit, xlogy

    x, k, n = (np.asarray(a, dtype=float).ravel() for a in (x, k, n))
    if not (x.shape == k.shape == n.shape):
        raise ValueError(f"`x`, `k`, `n` must have one length (got {x.size}, {k.size}, {n.size})")
    if np.any(n < 0) or np.any(k < 0) or np.any(k > n) or not np.isfinite(x).all():
        raise ValueError("`k` and `n` must satisfy 0 <= k <= n and `x` must be finite")
    use = n > 0
    x, k, n = x[use], k[use], n[use]
    bins = int(x.size)
    if bins < 2 or np.ptp(x) == 0.0:
        return LogisticFit(math.nan, math.nan, False, 0, math.nan, max(bins - 2, 0))
    # centred x keeps the Hessian well conditioned
    xm = float(np.sum(n * x) / np.sum(n))
    xc = x - xm
    share = float(np.clip(k.sum() / n.sum(), 1e-6, 1 - 1e-6))
    theta = np.array([math.log(share / (1 - share)), 0.0])

    def loglik(t):
        eta = t[0] + t[1] * xc
        return float(np.sum(k * log_expit(eta) + (n - k) * log_expit(-eta)))

    ll = loglik(theta)
    converged = False
    it = 0
    for it in range(1, max_iter + 1):
        p = expit(theta[0] + theta[1] * xc)
        r = k - n * p
        w = n * p * (1 - p)
        grad = np.array([r.sum(), (r * xc).sum()])
        hess = np.array([[w.sum(), (w * xc).sum()], [(w * xc).sum(), (w * xc * xc).sum()]])
        try:
            step = portable.solve2(hess, grad)
        except np.linalg.LinAlgError:
            break
        if not np.isfinite(step).all():
            break
        # converged when the full Newton step is negligible (with separated data it never is: b grows without end)
        if np.max(np.abs(step)) < tol * (1.0 + np.max(np.abs(theta))):
            theta = theta + step
            converged = True
            break
        # step halving: never accept a step that lowers the likelihood
        for _ in range(60):
            ll_trial = loglik(theta + step)
            if ll_trial >= ll - 1e-12 * (1.0 + abs(ll)):  # round-off near the maximum
                break
            step = 0.5 * step
        else:
            break
        theta, ll = theta + step, ll_trial
    a = theta[0] - theta[1] * xm
    b = theta[1]
    p = expit(a + b * x)
    # deviance G^2 = 2 sum[k ln(k/(n p)) + (n - k) ln((n - k)/(n (1 - p)))], with 0 ln 0 = 0
    log_n = portable.log(n)
    deviance = 2.0 * float(np.sum(xlogy(k, k) - k * log_n - k * log_expit(a + b * x)
                                  + xlogy(n - k, n - k) - (n - k) * log_n - (n - k) * log_expit(-(a + b * x))))
    return LogisticFit(float(a), float(b), bool(converged and np.isfinite(a) and np.isfinite(b)), it,
                       max(deviance, 0.0), bins - 2)


def logistic_midpoint(x, k, n) -> float:
    """The x where the logistic fit (:func:`fit_logistic`) gives p = 1/2; NaN when the fit does not converge."""
    return fit_logistic(x, k, n).midpoint


def interpolated_crossing(x, k, n) -> float:
    """The x where the measured proportion k/n first falls through 1/2, linear in x between the two bins around
    the crossing (bins ordered by x; empty bins skipped); NaN when it never does. Free of any curve shape."""
    x, k, n = (np.asarray(a, dtype=float) for a in (x, k, n))
    use = n > 0
    x, p = x[use], k[use] / n[use]
    for i in range(1, x.size):
        if p[i - 1] >= 0.5 > p[i]:
            return float(x[i - 1] + (p[i - 1] - 0.5) / (p[i - 1] - p[i]) * (x[i] - x[i - 1]))
    return math.nan


def bootstrap_midpoint(x, per_run, rng, n_boot: int, confidence: float = CONFIDENCE, estimator=logistic_midpoint):
    """Cluster-bootstrap interval of the x where p = 1/2.

    Parameters
    ----------
    x : array_like (m,)
        Bin positions.
    per_run : sequence of m pairs (stuck, trials), each an array over the runs of that bin
        Each replicate draws, in every bin, as many runs as it has, with replacement, and re-estimates.
    rng : numpy Generator; n_boot : replicates; confidence : two-sided level.
    estimator : callable (x, k, n) -> float
        :func:`logistic_midpoint` (default) or :func:`interpolated_crossing`; NaN marks a failed replicate.

    Returns
    -------
    lo, hi : float
        Percentile interval of the successful replicates (NaN when none succeeded).
    failed : int
        Replicates whose estimate is NaN.
    """
    x = np.asarray(x, dtype=float)
    if len(per_run) != x.size:
        raise ValueError(f"`per_run` must hold one (stuck, trials) pair per bin ({x.size}), got {len(per_run)}")
    if not (isinstance(n_boot, int) and n_boot >= 1):
        raise ValueError(f"`n_boot` must be an integer >= 1 (got {n_boot!r})")
    ks = np.zeros((n_boot, x.size))
    ns = np.zeros((n_boot, x.size))
    for i, (k_runs, n_runs) in enumerate(per_run):
        k_runs, n_runs = np.asarray(k_runs, dtype=float), np.asarray(n_runs, dtype=float)
        if k_runs.size == 0:
            continue
        idx = rng.integers(0, k_runs.size, size=(n_boot, k_runs.size))
        ks[:, i] = k_runs[idx].sum(axis=1)
        ns[:, i] = n_runs[idx].sum(axis=1)
    mids = np.array([estimator(x, ks[b], ns[b]) for b in range(n_boot)])
    ok = np.isfinite(mids)
    if not ok.any():
        return math.nan, math.nan, n_boot
    tail = 50.0 * (1.0 - confidence)
    lo, hi = np.percentile(mids[ok], [tail, 100.0 - tail])
    return float(lo), float(hi), int(n_boot - ok.sum())


def monotone_decrease(p, lo, hi) -> tuple[bool, str]:
    """Whether proportions ordered by increasing u* decrease within their intervals.

    Two conditions: no later point lies significantly above an earlier one (for every i < j, lo_j <= hi_i), and the
    first point lies significantly above the last (lo_first > hi_last), so that a flat curve does not pass.
    Points with NaN (no trials) are skipped. Returns (passed, a sentence naming the offending pair).
    """
    p, lo, hi = (np.asarray(a, dtype=float) for a in (p, lo, hi))
    keep = np.isfinite(p) & np.isfinite(lo) & np.isfinite(hi)
    idx = np.flatnonzero(keep)
    if idx.size < 2:
        return False, "fewer than two u* with trials"
    for a in range(idx.size):
        for b in range(a + 1, idx.size):
            i, j = idx[a], idx[b]
            if lo[j] > hi[i]:
                return False, (f"point {j} (p = {p[j]:.3f}, lower bound {lo[j]:.3f}) lies above the interval of the "
                               f"lower u* point {i} (p = {p[i]:.3f}, upper bound {hi[i]:.3f})")
    first, last = idx[0], idx[-1]
    if not lo[first] > hi[last]:
        return False, (f"no overall decrease: lowest u* p = {p[first]:.3f} (lower bound {lo[first]:.3f}) vs highest "
                       f"u* p = {p[last]:.3f} (upper bound {hi[last]:.3f})")
    return True, (f"no significant increase between any two of {idx.size} points; p falls from {p[first]:.3f} to "
                  f"{p[last]:.3f}")


# -- YADE -------------------------------------------------------------------------------------------------------

def yade_grid_indices(u_stars, probabilities, count: int, include: float | None = FIG4_U_STAR) -> list[int]:
    """Grid indices of the u* compared with YADE: ``include``, then the first grid point with p < 1/2 above it,
    the last one with p >= 1/2 below that, the one after the first, and so on upwards; at most ``count``.
    ``include`` None: the grid points nearest the crossing of p = 1/2, alternately above and below it."""
    u = np.asarray(u_stars, dtype=float)
    p = np.asarray(probabilities, dtype=float)
    if include is None:
        above = next((i for i in range(u.size) if p[i] < 0.5), u.size - 1)
        return sorted(sorted(range(u.size), key=lambda i: (abs(i - above + 0.5), -i))[:count])
    start = int(np.argmin(np.abs(u - include)))
    order = [start]
    above = next((i for i in range(start + 1, u.size) if p[i] < 0.5), None)
    if above is not None:
        order += [above, above - 1] + list(range(above + 1, u.size))
    order += list(range(start + 1, u.size)) + list(range(start - 1, -1, -1))
    chosen = []
    for i in order:
        if i not in chosen:
            chosen.append(i)
    return sorted(chosen[:count])


def yade_verdict(status: str):
    """True (stuck), False (left the bed zone or passed through) or None (undecided) for a YADE scene status."""
    return YADE_VERDICT.get(status)


@dataclass
class YadePoint:
    """salt_core and YADE verdicts on the same bed entries at one u*."""
    u_star: float
    stage: float
    entry_verdicts: list            # True/False/None per entry (salt_core)
    yade_verdicts: list             # True/False/None per entry (YADE)
    yade_statuses: list
    wall_times: list

    def table(self) -> np.ndarray:
        """Counts [salt_core stuck, not stuck, no outcome] x [YADE stuck, not stuck, undecided]."""
        out = np.zeros((3, 3), dtype=int)
        row = {True: 0, False: 1, None: 2}
        for a, y in zip(self.entry_verdicts, self.yade_verdicts):
            out[row[a], row[y]] += 1
        return out

    def decided(self) -> tuple[int, int, int]:
        """(salt_core stuck, YADE stuck, entries decided in both)."""
        t = self.table()
        both = t[:2, :2]
        return int(both[0].sum()), int(both[:, 0].sum()), int(both.sum())


def yade_point(u_star: float, u_c: float, pairs) -> YadePoint:
    """The verdicts of (EntryRecord, SceneResult) ``pairs`` at ``u_star`` [m/s] (u*c = ``u_c``)."""
    return YadePoint(u_star=u_star, stage=u_star / u_c,
                     entry_verdicts=[ENTRY_VERDICT.get(rec.outcome) for rec, _ in pairs],
                     yade_verdicts=[yade_verdict(r.status) for _, r in pairs],
                     yade_statuses=[r.status for _, r in pairs], wall_times=[r.wall_time for _, r in pairs])


def agreement(point: YadePoint, confidence: float = CONFIDENCE):
    """(salt_core p, YADE p, each (p, lo, hi) Wilson; d = p_salt_core - p_YADE with Newcombe's paired (d, lo, hi);
    entries decided in both) of one YadePoint, at ``confidence``: both models ran the same entries."""

    k_a, k_y, n = point.decided()
    (a, b), (c, d) = point.table()[:2, :2]
    return (wilson_interval(k_a, n, confidence), wilson_interval(k_y, n, confidence),
            paired_newcombe_interval(int(a), int(b), int(c), int(d), confidence), n)


def agreement_check(yp: YadePoint, family: int = 1) -> Check:
    """The check of one u*: salt_core's and YADE's per-entry sticking probabilities on the same entries agree.

    ``family``: how many such checks the part makes. Each is judged at 1 - (1 - CONFIDENCE)/family (Bonferroni),
    so that all of them hold together at CONFIDENCE when the models agree: at 95 % each, 5 checks of two models that
    agree would fail one of them in about one report in four."""
    level = family_level(family)
    pa, py, (d, d_lo, d_hi), n_both = agreement(yp, level)
    enough = n_both >= max(1, math.ceil(DECIDED_MIN * len(yp.yade_verdicts)))
    t = yp.table()
    joint = (f"the {_pct(level)} interval (so that the {family} u* hold together at {_pct(CONFIDENCE)}, "
             f"Bonferroni)" if family > 1 else f"the {_pct(CONFIDENCE)} interval")
    return Check(
        name=f"salt_core vs YADE per-entry sticking at u* = {yp.u_star:.4f} m/s (u*/u*c = {yp.stage:.2f})",
        value=f"salt_core {_fmt_p(*pa)}, YADE {_fmt_p(*py)}; difference {d:+.3f}, {_pct(level)} interval "
              f"[{d_lo:+.3f}, {d_hi:+.3f}] ({n_both} of {len(yp.yade_verdicts)} entries decided in both)",
        tolerance=f"{joint} of p_salt_core - p_YADE (Newcombe's square-and-add for paired data, "
                  f"combining the two Wilson intervals with the entries' correlation) contains 0 and lies within "
                  f"±{DIFFERENCE_HALF_WIDTH:g} of the difference, with at least {_pct(DECIDED_MIN)} of the "
                  f"entries decided in both",
        passed=difference_verdict(d, d_lo, d_hi, DIFFERENCE_HALF_WIDTH) if enough else False,
        needed=difference_entries(d, d_lo, d_hi, len(yp.yade_verdicts), DIFFERENCE_HALF_WIDTH),
        detail=f"discordant entries: salt_core stuck/YADE not {t[0, 1]}, YADE stuck/salt_core not {t[1, 0]}")


def agreement_table(yp: YadePoint) -> Table:
    """The 2x2 (and undecided) table of one u*: salt_core's outcome against YADE's on the same entries."""
    t = yp.table()
    labels = ("stuck", "not stuck", "no outcome (censored)")
    return Table(
        title=f"Same entries, salt_core vs YADE at u* = {yp.u_star:.4f} m/s (u*/u*c = {yp.stage:.2f})",
        columns=["salt_core \\ YADE", "stuck", "not stuck (left_zone, passed_through)",
                 "undecided (left_bed, time_limit, failed)"],
        rows=[[f"salt_core {labels[i]}", *map(int, t[i])] for i in range(3)],
        caption="YADE statuses: " + ", ".join(f"{s} {yp.yade_statuses.count(s)}"
                                              for s in sorted(set(yp.yade_statuses)))
                + f"; YADE wall time per scene {np.mean(yp.wall_times):.2f} s on average.")


def tc_difference(main: YadePoint, check: YadePoint):
    """YADE's sticking probability at the main tc minus that at the check tc, on the entries YADE decided at both
    (the same entries, in the same order): Newcombe's paired (d, lo, hi) and that number of entries."""
    both = [(a, b) for a, b in zip(main.yade_verdicts, check.yade_verdicts) if a is not None and b is not None]
    return paired_newcombe_interval(*paired_cells(both)), len(both)


def _scene_name(grid_index: int, entry) -> str:
    return f"u{grid_index}-e{entry.index}"


def dem_setup(setup: StickingSetup, u_star: float):
    """The scene numerics of ``setup`` as a :class:`comparisons.dem_runs.DemSetup` (for identical_bed_pair)."""
    return dem_runs.DemSetup(preset="sticking", seed=0, u_star=u_star, n_entries=1, tc=setup.tc, t_max=setup.t_max,
                             sweep_tcs=(), n_sweep=0, dt_fraction=setup.dt_fraction,
                             margin_rings=setup.margin_rings, contact_inertia="M", sample_dt=setup.sample_dt,
                             timeout=SCENE_TIMEOUT, dt_free=max(setup.dt_free, setup.dt),
                             force_interval=max(setup.force_interval, setup.dt),
                             near_force_steps=setup.near_force_steps,
                             fan_reach=setup.fan_reach)


# -- the part's tasks -------------------------------------------------------------------------------------------
#
# sweep-s<j>-g<i>  salt_core runs at grid point i of packing j; sweep-s<j>-f<i>: at refinement point i, once the
# grid says where p crosses 1/2; entries-u<g>: the bed entries of salt_core runs at YADE point g, once the main
# sweep chose the points; scene-u<g>-e<k>: entry k exported (both models on the same spheres) and run in YADE,
# widened and run again while the grain goes over the edge of its bed; tc-u<g>-e<k>: the same entry at the tc of
# the sensitivity row, on the bed its main scene ended on.

@dataclass(frozen=True)
class PartSetup:
    """The part's setup: its sizes, the report's seed and processes, and the case (``SaltationParams.to_dict()``)."""
    sizes: StickingSetup
    seed: int
    processes: int
    case: dict


def is_fig4_case(params) -> bool:
    """Whether ``params`` is the default case at some u*: the paper's Fig. 4 point and check belong to it only (the
    part sets u* itself)."""
    from salt_core.params import SaltationParams
    return params.replace(flow={"u_star": FIG4_U_STAR}) == SaltationParams()


class _Fixed:
    """What the setup fixes before any task: the case, the packings, the u* grid and the seed streams."""

    def __init__(self, setup: PartSetup):
        from salt_core.params import params_from_dict

        self.base = params_from_dict(setup.case)
        self.fig4_case = is_fig4_case(self.base)
        self.sigma_rels = (self.base.bed.sigma_rel,) + tuple(s for s in SIGMA_RELS[1:]
                                                             if not math.isclose(s, self.base.bed.sigma_rel))
        self.u_c = self.base.critical_shear_velocity
        self.grid = u_star_grid(self.base, setup.sizes.n_grid, include=FIG4_U_STAR if self.fig4_case else None)
        self.root = part_seed_sequence(setup.seed, KEY)
        sweep_seed, self.yade_seed, self.boot_seed = self.root.spawn(3)
        self.sigma_seeds = sweep_seed.spawn(len(self.sigma_rels))

    def packing(self, j: int):
        """The case at packing j (0: the case's own sigma)."""
        return self.base if j == 0 else self.base.replace(bed={"sigma_rel": self.sigma_rels[j]})


def _sweep_task(setup: PartSetup, j: int, kind: str, i: int, u_star: float) -> dict:
    fixed = _Fixed(setup)
    runs = setup.sizes.runs if j == 0 else setup.sizes.sigma_runs
    coarse, fine = fixed.sigma_seeds[j].spawn(2)
    seeds = coarse.spawn(len(fixed.grid)) if kind == "grid" else fine.spawn(setup.sizes.n_refine)
    return sweep_doc(sweep_point(fixed.packing(j), u_star, runs, seeds[i]))


def sweep_doc(point: SweepPoint) -> dict:
    """A :class:`SweepPoint` as a JSON-able task result (:func:`sweep_from` reads it back)."""
    return {"sigma_rel": point.sigma_rel, "u_star": point.u_star, "stage": point.stage,
            "counts": [list(c) for c in point.counts], "statuses": point.statuses, "jumps": point.jumps}


def sweep_from(doc) -> SweepPoint:
    return SweepPoint(doc["sigma_rel"], doc["u_star"], doc["stage"], [EntryCounts(*c) for c in doc["counts"]],
                      list(doc["statuses"]), list(doc["jumps"]))


def _entry_seeds(fixed: _Fixed, gi: int, n_points: int):
    """(entry seed, margin seed) of YADE point ``gi`` of ``n_points`` (one child of the YADE stream per point, so
    that a point's entries do not depend on which other points are chosen)."""
    return fixed.yade_seed.spawn(n_points)[gi].spawn(2)


def _entries_task(setup: PartSetup, gi: int, n_points: int, u_star: float) -> str:
    """The bed entries of salt_core runs at ``u_star``, pickled (numpy arrays and sectors, bit for bit)."""
    import base64
    import pickle

    from salt_core.saltation import bed_entries

    fixed = _Fixed(setup)
    entry_seed, _ = _entry_seeds(fixed, gi, n_points)
    found = bed_entries(fixed.base.replace(flow={"u_star": u_star}), np.random.default_rng(entry_seed),
                        setup.sizes.yade_entries)
    return base64.b64encode(pickle.dumps(found)).decode("ascii")


@functools.lru_cache(maxsize=32)
def _entries_from(text: str) -> list:
    """The entries an entries task stored (read again at every plan: kept)."""
    import base64
    import pickle
    return pickle.loads(base64.b64decode(text))


def exported_entry(setup: PartSetup, gi: int, n_points: int, u_star: float, entry, again):
    """(specs, records, follow) of entry ``entry`` of YADE point ``gi`` on its exported bed in both models: one-item
    lists that ``follow`` (:func:`comparisons.dem_runs.widening`) updates when it exports the entry again, wider;
    ``again`` = (path, widenings) of the main scene gives the tc-check scene on the bed that scene ended on."""
    fixed = _Fixed(setup)
    params = fixed.base.replace(flow={"u_star": u_star})
    dem = dem_setup(setup.sizes if again is None else replace(setup.sizes, tc=setup.sizes.tc_check), u_star)
    _, margin_seed = _entry_seeds(fixed, gi, n_points)
    margin = margin_seed.spawn(entry.index + 1)[entry.index]
    path, widenings = ((), 0) if again is None else again
    name = _scene_name(gi, entry) + ("" if again is None else "-tc")
    first_spec, first_record = dem_runs.identical_bed_pair(dem, params, entry, margin, name, path, widenings)
    specs, records = [first_spec], [first_record]
    follow = dem_runs.widening(specs, records, lambda k, nm, pth, n: dem_runs.identical_bed_pair(
        dem, params, entry, margin, nm, pth, n))
    return specs, records, follow


def _scene_task(setup: PartSetup, gi: int, n_points: int, u_star: float, entry, again) -> dict:
    """:func:`exported_entry`, run in YADE (in this worker's YADE process) and exported again, wider, while its
    grain goes over the edge. The entry's record, the scene's result and its stuck criterion."""
    from yade_scenes.runner import SceneResult, run_scene_task

    specs, records, follow = exported_entry(setup, gi, n_points, u_star, entry, again)
    stop = [specs[0].stop.stuck_speed, specs[0].stop.stuck_time]
    spec = specs[0]
    while spec is not None:
        record = run_scene_task((spec, None, SCENE_TIMEOUT))
        if record.get("yade_missing"):
            raise RuntimeError(record["message"])       # a worker without YADE: this task fails, not the entry
        result = SceneResult.from_record({**record, "name": spec.name, "index": 0})
        spec = follow(0, result) if result.status != "failed" else None
    return {"record": asdict(records[0]), "scene": asdict(result), "stop": stop}


def _compute(args):
    kind, *rest = args
    return {"sweep": _sweep_task, "entries": _entries_task, "scene": _scene_task}[kind](*rest)


# -- the part ---------------------------------------------------------------------------------------------------

def _pct(x: float) -> str:
    return f"{100 * x:.3g} %" if math.isfinite(x) else "n/a"


def _fmt_p(p, lo, hi) -> str:
    return f"{p:.3f} [{lo:.3f}, {hi:.3f}]" if math.isfinite(p) else "n/a"


@dataclass(frozen=True)
class Onset:
    """Where one sweep's per-entry sticking probability is 1/2, in m/s, with 95 % cluster-bootstrap intervals:
    from the logistic fit in ln u* (``fit``, ``u50``, ``lo``, ``hi``, ``failed`` replicates) and, free of the
    curve's shape, from linear interpolation in ln u* between the two u* around the crossing (``u50_interp``,
    ``lo_interp``, ``hi_interp``, ``failed_interp``)."""
    fit: LogisticFit
    u50: float
    lo: float
    hi: float
    failed: int
    u50_interp: float
    lo_interp: float
    hi_interp: float
    failed_interp: int


def sweep_onset(points, rng, n_boot) -> Onset:
    """The :class:`Onset` of a sweep (its points in increasing u*), ``n_boot`` bootstrap replicates from ``rng``."""
    x = portable.log([pt.u_star for pt in points])
    k, n = [pt.k for pt in points], [pt.n for pt in points]
    per_run = [pt.per_run() for pt in points]
    fit = fit_logistic(x, k, n)
    lo, hi, failed = bootstrap_midpoint(x, per_run, rng, n_boot)
    lo_i, hi_i, failed_i = bootstrap_midpoint(x, per_run, rng, n_boot, estimator=interpolated_crossing)
    return Onset(fit, math.exp(fit.midpoint), math.exp(lo), math.exp(hi), failed,
                 math.exp(interpolated_crossing(x, k, n)), math.exp(lo_i), math.exp(hi_i), failed_i)


def _fig4(main, u_c):
    """(Check, Table, summary text) of the paper's Fig. 4 case: runs that stick within JUMPS_WITHIN jumps."""

    fig4 = next(pt for pt in main if pt.u_star == FIG4_U_STAR)
    stuck_runs = [s == "stuck" and j <= JUMPS_WITHIN for s, j in zip(fig4.statuses, fig4.jumps)]
    k4, n4 = int(sum(stuck_runs)), len(stuck_runs)
    f4, f4_lo, f4_hi = wilson_interval(k4, n4)
    status_text = ", ".join(f"{s} {fig4.statuses.count(s)}" for s in sorted(set(fig4.statuses)))
    check = Check(
        name=f"Fig. 4 case (u* = {FIG4_U_STAR} m/s): runs that stick within {JUMPS_WITHIN} jumps",
        value=f"{_pct(f4)} ({k4} of {n4} runs; 95 % Wilson {_pct(f4_lo)} to {_pct(f4_hi)})",
        tolerance=f"more than {_pct(STICK_FRACTION_MIN)} of all runs (point estimate; runs that failed count as "
                  f"not stuck)",
        passed=f4 > STICK_FRACTION_MIN, detail=f"run statuses: {status_text}")
    jumps_stuck = np.array([j for s, j in zip(fig4.statuses, fig4.jumps) if s == "stuck"], dtype=int)
    values, counts = np.unique(jumps_stuck, return_counts=True)
    rows = [[f"stuck after {v} jumps", int(c)] for v, c in zip(values, counts)]
    rows += [[f"ended {s} (after {', '.join(str(j) for t, j in zip(fig4.statuses, fig4.jumps) if t == s)} jumps)",
              fig4.statuses.count(s)] for s in sorted(set(fig4.statuses) - {"stuck"})]
    table = Table(
        title=f"Fig. 4 case (u* = {FIG4_U_STAR} m/s): jumps before sticking, per run",
        columns=["outcome", "runs"], rows=rows,
        caption=f"{len(fig4.statuses)} salt_core runs released at rest 1 d_s above the bed; mean "
                f"{jumps_stuck.mean() if jumps_stuck.size else math.nan:.2f} jumps before sticking over the runs "
                f"that stuck.")
    median = f"{np.median(jumps_stuck):.0f}" if jumps_stuck.size else "n/a"
    text = (f"; at the Fig. 4 case u* = {FIG4_U_STAR} m/s (u*/u*c = {FIG4_U_STAR / u_c:.2f}) it is "
            f"{fig4.probability()[0]:.2f}, and {k4} of {n4} runs stuck within {JUMPS_WITHIN} jumps, after a median "
            f"of {median} jumps ({int(np.sum(jumps_stuck == 0))} of them at the first landing from the release; "
            f"the paper's Fig. 4 particle sticks after some ten jumps)")
    return check, table, text


def _tc_sensitivity(setup: StickingSetup, u_star: float, u_c: float, yade_points, tc_check):
    """(Check, Table) of the tc-sensitivity run at ``u_star`` [m/s]: ``tc_check`` = (records, results) of its
    entries at ``setup.tc_check``, set against the YadePoint of the main run at that u*."""
    check_tc = yade_point(u_star, u_c, list(zip(*tc_check)))
    n = len(check_tc.yade_verdicts)      # the first n entries of the main run at that u*
    main = next(yp for yp in yade_points if yp.u_star == u_star)
    main_tc = replace(main, entry_verdicts=main.entry_verdicts[:n], yade_verdicts=main.yade_verdicts[:n],
                      yade_statuses=main.yade_statuses[:n], wall_times=main.wall_times[:n])
    (d, d_lo, d_hi), n_tc = tc_difference(main_tc, check_tc)
    check = Check(
        name=f"YADE per-entry sticking, tc = {setup.tc:g} s against tc = {setup.tc_check:g} s at u* = "
             f"{u_star:.4f} m/s (the same entries)",
        value=f"difference {d:+.3f}, 95 % interval [{d_lo:+.3f}, {d_hi:+.3f}] ({n_tc} of "
              f"{len(main_tc.yade_verdicts)} entries decided at both tc)",
        tolerance=f"the 95 % interval (Newcombe, paired) contains 0 and lies within ±{DIFFERENCE_HALF_WIDTH:g} of "
                  f"the difference, with at least {_pct(DECIDED_MIN)} of the entries decided at both tc",
        passed=(difference_verdict(d, d_lo, d_hi, DIFFERENCE_HALF_WIDTH)
                if n_tc >= max(1, math.ceil(DECIDED_MIN * len(main_tc.yade_verdicts))) else False),
        needed=difference_entries(d, d_lo, d_hi, len(main_tc.yade_verdicts), DIFFERENCE_HALF_WIDTH))
    rows = []
    for tc, yp in ((setup.tc, main_tc), (setup.tc_check, check_tc)):
        pa, py, (dd, lo, hi), n = agreement(yp)
        undecided = [st for st, v in zip(yp.yade_statuses, yp.yade_verdicts) if v is None]
        rows.append([f"{tc:g}", f"{tc / setup.dt_fraction:g}", len(yp.yade_verdicts), n, _fmt_p(*pa), _fmt_p(*py),
                     f"{dd:+.3f} [{lo:+.3f}, {hi:+.3f}]" if math.isfinite(dd) else "n/a",
                     ", ".join(f"{st} {undecided.count(st)}" for st in sorted(set(undecided))) or "none",
                     f"{np.mean(yp.wall_times):.2f}"])
    rows.append([f"{setup.tc:g} against {setup.tc_check:g}", "", len(main_tc.yade_verdicts), n_tc, "",
                 f"difference {d:+.3f} [{d_lo:+.3f}, {d_hi:+.3f}]", "", "", ""])
    table = Table(
        title=f"YADE contact-time sensitivity at u* = {u_star:.4f} m/s (u*/u*c = {u_star / u_c:.2f})",
        columns=["YADE tc [s]", "dt [s]", "entries", "decided in both models", "salt_core p [95 % Wilson]",
                 "YADE p [95 % Wilson]", "salt_core - YADE [95 % Newcombe, paired]", "YADE undecided",
                 "YADE wall time per scene [s]"],
        rows=rows,
        caption="The same bed entries run in YADE at two contact times, each on the bed its main run ended on "
                "(widened again where a grain went over its edge; salt_core's verdict is its run on that bed). "
                "Last row: YADE at the main tc minus YADE at the other, on the entries decided at both.")
    return check, table


class SceneOutcome(NamedTuple):
    """What the analysis keeps of one YADE scene and its entry (not the whole records: a part of any size)."""
    outcome: str            # salt_core's outcome on the exported bed
    random_outcome: str     # salt_core's outcome of the same entry on its random bed
    status: str             # the YADE scene's status
    wall_time: float        # [s]


class StickingPart(Part):
    """The part (see the module docstring): salt_core sweeps in u* and packing, the onset fits, and YADE on the same
    bed entries at a few u*."""
    KEY, TITLE = KEY, TITLE

    def setup(self, preset) -> PartSetup:
        sizes = setup_for(preset)
        base = dem_runs.case_params(preset)
        if base.contact.wet:
            raise ValueError("the sticking part needs `contact.wet` = false (the DEM contact has one restitution)")
        if is_fig4_case(base) and base.numerics.max_jumps < JUMPS_WITHIN:
            raise ValueError(f"`numerics.max_jumps` must be >= {JUMPS_WITHIN} for the Fig. 4 check "
                             f"(got {base.numerics.max_jumps})")
        return PartSetup(sizes=sizes, seed=preset.seed, processes=preset.processes, case=base.to_dict())

    def plan(self, setup: PartSetup, done) -> list:
        """The main sweep, then the YADE tasks its outcome unlocks, then the other packings (in the order that
        keeps the longest chain moving: the YADE scenes wait for the main sweep, the other packings for nothing)."""
        fixed = _Fixed(setup)
        sweeps = [_sweep_tasks(setup, fixed, j, done) for j in range(len(fixed.sigma_rels))]
        main = sweeps[0][1]
        yade = _yade_tasks(setup, fixed, main, done) if main is not None else []
        return sweeps[0][0] + yade + [t for tasks, _ in sweeps[1:] for t in tasks]

    compute = staticmethod(_compute)

    def analyse(self, setup: PartSetup, results, needs) -> Section:
        fixed = _Fixed(setup)
        sweeps = {}
        for j, s_rel in enumerate(fixed.sigma_rels):
            names = [n for n in results.names if n.startswith(f"sweep-s{j}-")]
            sweeps[s_rel] = sorted((sweep_from(results[n]) for n in names), key=lambda pt: pt.u_star)
        main = sweeps[fixed.sigma_rels[0]]
        yade_u, chosen, tc_index = _yade_choice(setup, fixed, main)
        scenes = {gi: _scene_outcomes(results, "scene", gi) for gi in chosen}
        tc_check = _scene_outcomes(results, "tc", tc_index) if tc_index is not None else None
        stop = next((results[n]["stop"] for n in results.names if n.startswith("scene-")), None)
        section = Section(KEY, TITLE)
        section.timings["YADE scenes [s]"] = sum(o.wall_time for rows in scenes.values() for o in rows)
        if tc_check is not None:
            section.timings[f"YADE scenes of the tc check, tc = {setup.sizes.tc_check:g} s [s]"] = \
                sum(o.wall_time for o in tc_check)
        with Timer(section.timings, "fits and bootstrap [s]"):
            boot_rngs = [np.random.default_rng(s) for s in fixed.boot_seed.spawn(len(fixed.sigma_rels))]
            onsets = {s: sweep_onset(sweeps[s], rng, setup.sizes.n_boot) for s, rng in zip(fixed.sigma_rels, boot_rngs)}
        yade_points = [yade_point(float(yade_u[gi]), fixed.u_c, [(o, o) for o in scenes[gi]]) for gi in chosen]
        tc_point = None if tc_index is None else float(yade_u[tc_index])
        return _section(section, setup.sizes, fixed, sweeps, onsets, yade_points, scenes, tc_point, tc_check, stop)


PART = StickingPart()


def run(preset, workdir) -> Section:
    """The part run on its own (as the report runs it without an executor)."""
    from .protocol import run_part
    return run_part(PART, preset, workdir)


def _sweep_tasks(setup: PartSetup, fixed: _Fixed, j: int, done):
    """(tasks, sorted SweepPoints once all are done, else None) of packing j: the grid, then its refinement."""
    grid = [Task(f"sweep-s{j}-g{i}", ("sweep", setup, j, "grid", i, float(u))) for i, u in enumerate(fixed.grid)]
    if not all(t.name in done for t in grid):
        return grid, None
    points = [sweep_from(done[t.name]) for t in grid]
    fine = [Task(f"sweep-s{j}-f{i}", ("sweep", setup, j, "fine", i, u))
            for i, u in enumerate(refinement(points, setup.sizes.n_refine))]
    if not all(t.name in done for t in fine):
        return grid + fine, None
    return grid + fine, sorted(points + [sweep_from(done[t.name]) for t in fine], key=lambda pt: pt.u_star)


def _yade_choice(setup: PartSetup, fixed: _Fixed, main):
    """(YADE u* array, chosen indices into it, index of the tc-check point or None) from the main sweep."""
    probs = [pt.probability() for pt in main]
    if setup.sizes.yade_u_stars:
        yade_u, chosen = np.array(setup.sizes.yade_u_stars, dtype=float), list(range(len(setup.sizes.yade_u_stars)))
    else:
        yade_u = np.array([pt.u_star for pt in main])
        chosen = yade_grid_indices(yade_u, [p for p, _, _ in probs], setup.sizes.yade_points,
                                   include=FIG4_U_STAR if fixed.fig4_case else None)
    # the tc-sensitivity row at the YADE point whose salt_core probability is nearest 1/2 (the steepest one)
    tc_index = ((min(chosen, key=lambda i: abs(probs[i][0] - 0.5)) if not setup.sizes.yade_u_stars else chosen[0])
                if setup.sizes.tc_check else None)
    return yade_u, chosen, tc_index


def _yade_tasks(setup: PartSetup, fixed: _Fixed, main, done) -> list:
    """The entries, scene and tc-check tasks of the YADE points the main sweep chose, each once its inputs are
    done."""
    yade_u, chosen, tc_index = _yade_choice(setup, fixed, main)
    n_points = len(yade_u)
    tasks = []
    for gi in chosen:
        u = float(yade_u[gi])
        entries = Task(f"entries-u{gi}", ("entries", setup, gi, n_points, u))
        tasks.append(entries)
        if entries.name not in done:
            continue
        found = _entries_from(done[entries.name])
        scenes = [Task(f"scene-u{gi}-e{e.index}", ("scene", setup, gi, n_points, u, e, None),
                       identity=["scene", gi, n_points, u, e.index]) for e in found]
        tasks += scenes
        if gi != tc_index:
            continue
        mine = scenes[:setup.sizes.tc_check_entries or len(scenes)]
        for task, e in zip(mine, found):
            if task.name in done:
                record = done[task.name]["record"]
                again = (record["margin_path"], record["widenings"])
                tasks.append(Task(f"tc-u{gi}-e{e.index}", ("scene", setup, gi, n_points, u, e, again),
                                  identity=["tc", gi, n_points, u, e.index, again]))
    return tasks


def _scene_outcomes(results, kind: str, gi: int) -> list:
    """The SceneOutcomes of the ``kind`` tasks ("scene", "tc") of YADE point ``gi``, in entry order, read one at a
    time."""
    prefix = f"{kind}-u{gi}-e"
    names = sorted((n for n in results.names if n.startswith(prefix)), key=lambda n: int(n[len(prefix):]))
    out = []
    for name in names:
        doc = results[name]
        out.append(SceneOutcome(doc["record"]["outcome"], doc["record"]["random_outcome"], doc["scene"]["status"],
                                doc["scene"]["wall_time"]))
    return out


def _section(section, setup: StickingSetup, fixed: _Fixed, sweeps, onsets, yade_points, scenes, tc_point, tc_check,
             stop) -> Section:
    """The part's checks, tables, figures, summary and parameters from its analysed numbers."""
    main = sweeps[fixed.sigma_rels[0]]
    probs = [pt.probability() for pt in main]
    fig4 = _fig4(main, fixed.u_c) if fixed.fig4_case else None
    tc = _tc_sensitivity(setup, tc_point, fixed.u_c, yade_points, (tc_check, tc_check)) if tc_point is not None \
        else None
    everyone = [o for rows in scenes.values() for o in rows]
    section.checks += _checks(setup, fixed, main, probs, onsets, yade_points, everyone, fig4, tc)
    section.tables += _tables(setup, main, probs, onsets, sweeps, fixed.u_c)
    section.tables += [agreement_table(yp) for yp in yade_points]
    if tc is not None:
        section.tables.append(tc[1])
    if fig4 is not None:
        section.tables.append(fig4[1])
    with Timer(section.timings, "figures [s]"):
        section.figures.append(_probability_figure(main, probs, onsets[fixed.sigma_rels[0]], yade_points, fixed.u_c,
                                                   FIG4_U_STAR if fixed.fig4_case else None))
        section.figures.append(_sigma_figure(sweeps, onsets, fixed.u_c))
        section.figures.append(_jumps_figure(main))
    section.summary = _summary(setup, fixed, main, onsets, yade_points, everyone, fig4, section.checks)
    _describe_run(section, setup, fixed, main, yade_points, stop)
    return section


def _checks(setup: StickingSetup, fixed: _Fixed, main, probs, onsets, yade_points, everyone, fig4, tc) -> list:
    u_main = np.array([pt.u_star for pt in main])
    p_arr = np.array([p for p, _, _ in probs])
    ok, detail = monotone_decrease(p_arr, np.array([lo for _, lo, _ in probs]), np.array([hi for _, _, hi in probs]))
    checks = [Check(
        name="per-entry sticking probability decreases with u* (salt_core)",
        value=f"p = {p_arr[0]:.3f} at u* = {u_main[0]:.4f} m/s ... {p_arr[-1]:.3f} at u* = {u_main[-1]:.4f} m/s "
              f"({len(main)} points)",
        tolerance="95 % Wilson intervals: no higher-u* point entirely above a lower-u* point's interval, and the "
                  "lowest-u* interval entirely above the highest-u* one",
        passed=ok, detail=detail)]
    if fig4 is not None:
        checks.append(fig4[0])
    on, grid = onsets[fixed.sigma_rels[0]], fixed.grid
    inside = (math.isfinite(on.lo) and math.isfinite(on.hi) and grid[0] <= on.lo <= on.u50 <= on.hi <= grid[-1])
    checks.append(Check(
        name="onset of sticking u*_50 (p = 1/2, logistic fit in ln u*, sigma = d_b/3)",
        value=f"u*_50 = {on.u50:.4f} m/s (95 % CI {on.lo:.4f} to {on.hi:.4f} m/s), u*_50/u*c = "
              f"{on.u50 / fixed.u_c:.3f}",
        tolerance=f"fit converged; u*_50 and its 95 % cluster-bootstrap CI inside the swept range "
                  f"[{grid[0]:.4f}, {grid[-1]:.4f}] m/s; at most {_pct(BOOT_FAIL_MAX)} of {setup.n_boot} "
                  f"replicates failed",
        passed=bool(on.fit.converged and inside and on.failed <= BOOT_FAIL_MAX * setup.n_boot),
        detail=f"slope {on.fit.slope:.2f} per unit ln u*; deviance/dof = {on.fit.deviance:.1f}/{on.fit.dof} (entries "
               f"of a run are correlated, so more than 1 per dof is expected); {on.failed} bootstrap fits failed; "
               f"interpolated crossing {on.u50_interp:.4f} m/s ({on.lo_interp:.4f} to {on.hi_interp:.4f} m/s)"))
    checks += [agreement_check(yp, len(yade_points)) for yp in yade_points]
    checks.append(dem_runs.margin_check(everyone, "stuck", f"the YADE entries of the {len(yade_points)} u*"))
    if tc is not None:
        checks.append(tc[0])
    return checks


def _tables(setup: StickingSetup, main, probs, onsets, sweeps, u_c) -> list:
    rows = []
    for pt, (p, lo, hi) in zip(main, probs):
        first_k = sum(c.first_stuck for c in pt.counts)
        first_n = sum(c.first_trial for c in pt.counts)
        statuses = ", ".join(f"{s} {pt.statuses.count(s)}" for s in sorted(set(pt.statuses)))
        later = wilson_interval(pt.k - first_k, pt.n - first_n)
        rows.append([f"{pt.u_star:.4f}", f"{pt.stage:.2f}", len(pt.counts), pt.n, pt.k, _fmt_p(p, lo, hi),
                     f"{first_k}/{first_n}", _fmt_p(*later), pt.censored, statuses])
    tables = [Table(
        title="salt_core: per-entry sticking probability against u* (sigma = d_b/3)",
        columns=["u* [m/s]", "u*/u*c", "runs", "entries", "stuck", "p [95 % Wilson]", "first entry stuck",
                 "p of later entries [95 % Wilson]", "censored entries", "run statuses"],
        rows=rows,
        caption="Entries with at least one collision. 'first entry stuck': the landing from the release at rest "
                "(1 d_s above the bed); 'later entries': the landings of saltation jumps. Censored entries (the run "
                "ended inside them: failed, max_jumps) are left out.")]
    rows = []
    for s in sorted(onsets):
        o, pts = onsets[s], sweeps[s]
        rows.append([f"{s:.3f}", len(pts[0].counts), sum(pt.n for pt in pts), f"{o.u50:.4f}",
                     f"{o.lo:.4f} to {o.hi:.4f}", f"{o.u50 / u_c:.3f}", f"{o.fit.slope:.2f}",
                     f"{o.fit.deviance:.1f}/{o.fit.dof}", o.failed, f"{o.u50_interp:.4f}",
                     f"{o.lo_interp:.4f} to {o.hi_interp:.4f}", o.failed_interp])
    tables.append(Table(
        title="salt_core: onset of sticking against bed packing sigma",
        columns=["sigma/d_b", "runs per u*", "entries", "u*_50, logistic [m/s]", "95 % CI [m/s]", "u*_50/u*c",
                 "slope [1/ln u*]", "deviance/dof", "failed bootstrap fits", "u*_50, interpolated [m/s]",
                 "95 % CI [m/s]", "failed bootstrap replicates"],
        rows=rows,
        caption=f"Logistic fit in ln u* of the per-entry outcomes on the u* grid plus {setup.n_refine} u* inside the "
                f"interval where each packing's measured p crosses 1/2, and the shape-free crossing (linear in ln u* "
                f"between the two u* around it); CIs from "
                f"{setup.n_boot} cluster-bootstrap replicates (runs resampled within each u*)."))
    return tables


def _summary(setup: StickingSetup, fixed: _Fixed, main, onsets, yade_points, everyone, fig4, checks) -> str:
    u_c, grid = fixed.u_c, fixed.grid
    u_main = [pt.u_star for pt in main]
    p_first, p_last = main[0].probability()[0], main[-1].probability()[0]
    on = onsets[fixed.sigma_rels[0]]
    u50 = on.u50
    agree = [c for c in checks if c.name.startswith("salt_core vs YADE")]
    onset_text = "; ".join(f"sigma = d_b/{1 / s:.0f}: {onsets[s].u50:.4f} m/s ({onsets[s].lo:.4f} to "
                           f"{onsets[s].hi:.4f}), interpolated {onsets[s].u50_interp:.4f} m/s "
                           f"({onsets[s].lo_interp:.4f} to {onsets[s].hi_interp:.4f})" for s in sorted(onsets))
    below = [pt for pt in main if pt.u_star < u50] if math.isfinite(u50) else []
    above = [pt for pt in main if pt.u_star > u50] if math.isfinite(u50) else []
    first_below = (sum(c.first_stuck for pt in below for c in pt.counts),
                   sum(c.first_trial for pt in below for c in pt.counts))
    later_above = wilson_interval(sum(pt.k - sum(c.first_stuck for c in pt.counts) for pt in above),
                                  sum(pt.n - sum(c.first_trial for c in pt.counts) for pt in above))
    changed = dem_runs.case_parameters(fixed.base)["case: salt_core parameters other than the defaults"]
    case_text = "the Fig. 4 defaults" if fixed.fig4_case else f"the case {changed}"
    undecided = [o.status for o in everyone if yade_verdict(o.status) is None]
    undecided_text = ", ".join(f"{s} {undecided.count(s)}" for s in sorted(set(undecided))) or "none"
    return (
        f"salt_core ran {setup.runs} trajectories at each of {len(main)} shear velocities u* = {u_main[0]:.4f} to "
        f"{u_main[-1]:.4f} m/s (u*/u*c = {grid[0] / u_c:.2f} to {grid[-1] / u_c:.2f}, u*c = {u_c:.4f} m/s) with "
        f"{case_text}; each bed entry with a collision is a trial that ends stuck or not. The per-entry "
        f"sticking probability is {p_first:.2f} at the lowest u* and {p_last:.3f} at the highest"
        f"{fig4[2] if fig4 is not None else ''}. A logistic fit in ln u* puts the onset (p = 1/2) at u*_50 = "
        f"{u50:.4f} m/s (95 % CI {on.lo:.4f} to {on.hi:.4f} m/s, u*_50/u*c = {u50 / u_c:.2f}); below it the "
        f"first landing from the release stuck in {first_below[0]} of {first_below[1]} runs, above it the "
        f"landings of saltation jumps stick with p = {_fmt_p(*later_above)} (pooled). Against the bed packing: "
        f"{onset_text}. YADE (ViscElMat, tc = {setup.tc:g} s, dt = tc/{setup.dt_fraction:g}) re-ran "
        f"{len(everyone)} of these bed entries from zone entry at {len(yade_points)} u*; the two models' per-entry "
        f"probabilities agree within the combined 95 % intervals at {sum(c.passed is True for c in agree)} of "
        f"{len(agree)} u* (too few entries to tell at {sum(c.passed is None for c in agree)}); YADE left "
        f"{len(undecided)} of {len(everyone)} scenes undecided ({undecided_text}).")


def _describe_run(section, setup: StickingSetup, fixed: _Fixed, main, yade_points, stop) -> None:
    """The section's parameters and seeds."""
    u_main = [pt.u_star for pt in main]
    changed = dem_runs.case_parameters(fixed.base)["case: salt_core parameters other than the defaults"]
    section.parameters.update({
        "u* grid [m/s]": ", ".join(f"{u:.4f}" for u in fixed.grid),
        "u* added where p crosses 1/2 (sigma = d_b/3) [m/s]": ", ".join(f"{u:.4f}" for u in u_main
                                                                       if u not in fixed.grid) or "none",
        "u*c [m/s] (Soulsby-Whitehouse)": f"{fixed.u_c:.4f}",
        "runs per u* (sigma = d_b/3)": setup.runs,
        "runs per u* (other sigma)": setup.sigma_runs,
        "sigma/d_b of the sweep": ", ".join(f"{s:.3f}" for s in fixed.sigma_rels),
        "other parameters": ("salt_core defaults (paper Fig. 4: d_s = d_b = 5 mm, rho_s 2650 kg/m^3, e 0.65, "
                             "mu 0.1, beta0 0, release at rest 1 d_s above the bed, max_jumps "
                             f"{fixed.base.numerics.max_jumps})") if fixed.fig4_case else f"the case: {changed}",
        **dem_runs.case_parameters(fixed.base),
        "bootstrap replicates": setup.n_boot,
        "YADE u* [m/s]": ", ".join(f"{yp.u_star:.4f}" for yp in yade_points),
        "YADE entries per u*": setup.yade_entries,
        "YADE contact": f"ViscElMat calibrated to (e, mu, beta0), tc = {setup.tc:g} s, dt = {setup.dt:g} s, "
                        f"contact inertia M, margin rings {setup.margin_rings}",
        "YADE t_max [s]": setup.t_max,
        "YADE stuck criterion": (f"in contact and |v| < {stop[0]:g} m/s for {stop[1]:g} s") if stop else "n/a",
        "confidence": CONFIDENCE,
    })
    section.seeds.update({
        "entropy (SeedSequence of the part)": str(fixed.root.entropy),
        "spawn_key": str(fixed.root.spawn_key),
        "layout": "children 0: sweeps (one child per sigma, per u*, per run), 1: YADE entries (one child per grid "
                  "point), 2: bootstrap (one child per sigma)",
    })


def _u_axis(ax) -> None:
    """Log u* axis with plain-number ticks at 1, 1.5, 2, 3, 5, 7 times powers of ten."""
    from matplotlib.ticker import FixedLocator, FormatStrFormatter, NullFormatter

    ax.set_xscale("log")
    lo, hi = ax.get_xlim()
    ticks = [m * 10.0 ** e for e in range(math.floor(math.log10(lo)), math.ceil(math.log10(hi)) + 1)
             for m in (1, 1.5, 2, 3, 5, 7) if lo <= m * 10.0 ** e <= hi]
    ax.xaxis.set_major_locator(FixedLocator(ticks))
    ax.xaxis.set_major_formatter(FormatStrFormatter("%g"))
    ax.xaxis.set_minor_formatter(NullFormatter())


def _probability_figure(points, probs, onset, yade_points, u_c, fig4_u=FIG4_U_STAR) -> Figure:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fit, u50, lo50, hi50 = onset.fit, onset.u50, onset.lo, onset.hi
    u = np.array([pt.u_star for pt in points])
    p = np.array([q[0] for q in probs])
    err = np.array([[q[0] - q[1] for q in probs], [q[2] - q[0] for q in probs]])
    fig, ax = plt.subplots(figsize=(7.0, 4.2))
    ax.errorbar(u, p, yerr=err, fmt="o", color="k", capsize=3, label="salt_core, all entries (95 % Wilson)")
    if fit.converged:
        uu = np.geomspace(u[0], u[-1], 200)
        ax.plot(uu, fit.probability(np.log(uu)), "-", color="0.4", label="logistic fit in ln u*")
        ax.axvline(u50, color="tab:green", lw=1)
        if math.isfinite(lo50):
            ax.axvspan(lo50, hi50, color="tab:green", alpha=0.2, label=f"u*_50 = {u50:.4f} m/s and 95 % CI")
    for yp in yade_points:
        k_a, k_y, n = yp.decided()
        for k, f, mk, col, lab in ((k_a, 0.97, "s", "tab:blue", "salt_core, entries run in YADE"),
                                   (k_y, 1.03, "D", "tab:red", "YADE, same entries")):
            q, lo, hi = wilson_interval(k, n)
            if n:
                ax.errorbar([yp.u_star * f], [q], yerr=[[q - lo], [hi - q]], fmt=mk, color=col, mfc="none",
                            capsize=3, label=lab if yp is yade_points[0] else None)
    ax.axvline(u_c, color="k", ls="--", lw=0.8, label=f"u*c = {u_c:.4f} m/s")
    if fig4_u is not None:
        ax.axvline(fig4_u, color="tab:orange", ls=":", lw=1.2, label=f"Fig. 4 case, u* = {fig4_u} m/s")
    _u_axis(ax)
    ax.set_xlabel("shear velocity u* [m/s]")
    ax.set_ylabel("P(bed entry ends stuck)")
    ax.set_ylim(-0.03, 1.03)
    ax.legend(fontsize=7, loc="upper right")
    ax.grid(alpha=0.3)
    return Figure(title="Per-entry sticking probability against u*: salt_core and YADE", png=figure_png(fig),
                  caption="Black: every entry with a collision of the salt_core runs (sigma = d_b/3). Squares and "
                          "diamonds: the bed entries re-run in YADE, salt_core's and YADE's verdicts on the same "
                          "entries (those decided in both), shifted sideways by 3 % for legibility.")


def _sigma_figure(sweeps, onsets, u_c) -> Figure:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax, bx) = plt.subplots(1, 2, figsize=(9.0, 3.8), gridspec_kw={"width_ratios": [1.6, 1]},
                                 layout="constrained")
    for s, color in zip(sorted(sweeps), ("tab:blue", "k", "tab:red")):
        pts = sweeps[s]
        u = np.array([pt.u_star for pt in pts])
        pr = [pt.probability() for pt in pts]
        ax.errorbar(u, [q[0] for q in pr], yerr=[[q[0] - q[1] for q in pr], [q[2] - q[0] for q in pr]], fmt="o",
                    ms=4, color=color, capsize=2, label=f"sigma = {s:.3f} d_b")
        o = onsets[s]
        if o.fit.converged:
            uu = np.geomspace(u[0], u[-1], 200)
            ax.plot(uu, o.fit.probability(np.log(uu)), "-", color=color, lw=1)
        for u50, lo, hi, shift, marker, label in ((o.u50, o.lo, o.hi, 0.98, "o", "logistic fit"),
                                                  (o.u50_interp, o.lo_interp, o.hi_interp, 1.02, "s",
                                                   "interpolated crossing")):
            if math.isfinite(u50):
                bx.errorbar([s * shift], [u50], yerr=[[u50 - lo], [hi - u50]] if math.isfinite(lo) else None,
                            fmt=marker, mfc="none" if marker == "s" else color, color=color, capsize=3,
                            label=label if s == min(sweeps) else None)
    ax.axvline(u_c, color="k", ls="--", lw=0.8)
    _u_axis(ax)
    ax.set_xlabel("u* [m/s]")
    ax.set_ylabel("P(bed entry ends stuck)")
    ax.legend(fontsize=7)
    ax.grid(alpha=0.3)
    bx.legend(fontsize=7)
    bx.set_xlabel("sigma / d_b")
    bx.set_ylabel("onset u*_50 [m/s]")
    bx.grid(alpha=0.3)
    return Figure(title="Onset of sticking against bed packing sigma (salt_core)", png=figure_png(fig),
                  caption="Left: per-entry sticking probability with 95 % Wilson intervals and the logistic fits. "
                          "Right: u*_50 (p = 1/2) from the logistic fit (circles) and from linear interpolation in "
                          "ln u* around the crossing (squares), with 95 % cluster-bootstrap intervals; dashed: u*c.")


def _jumps_figure(points) -> Figure:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7.0, 3.8))
    cmap = plt.get_cmap("viridis")
    top = max(max(pt.jumps) for pt in points)
    j = np.arange(0, top + 1)
    for i, pt in enumerate(points):
        stuck = np.array([n for s, n in zip(pt.statuses, pt.jumps) if s == "stuck"])
        within = np.array([np.sum(stuck <= k) for k in j]) / len(pt.statuses)
        fig4 = pt.u_star == FIG4_U_STAR
        ax.step(j, within, where="post", color="tab:orange" if fig4 else cmap(i / max(len(points) - 1, 1)),
                lw=2.5 if fig4 else 1.0, label=f"u* = {pt.u_star:.4f} m/s" + (" (Fig. 4)" if fig4 else ""))
    ax.axvline(JUMPS_WITHIN, color="k", ls=":", lw=0.8)
    ax.set_xlim(-0.5, max(top, 10) + 0.5)
    ax.set_ylim(-0.02, 1.02)
    ax.set_xlabel("jumps J")
    ax.set_ylabel("fraction of runs stuck after at most J jumps")
    ax.legend(fontsize=6, ncol=2, loc="center right")
    ax.grid(alpha=0.3)
    return Figure(title="Jumps before sticking, per run (salt_core, sigma = d_b/3)", png=figure_png(fig),
                  caption="Fraction of the runs at each u* that ended stuck after at most J jumps (J = 0: stuck at "
                          "the first landing after the release); runs that ended otherwise (failed, max_jumps) "
                          "count as not stuck. Thick orange: the paper's Fig. 4 case.")
