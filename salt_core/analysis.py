"""Statistics of saltation runs: jump means with Student-t intervals, sticking probability, lateral dispersion.

No I/O: every function takes arrays or :class:`salt_core.saltation.Trajectory` objects and returns numbers and
plain dicts (JSON-ready apart from NaN, which :mod:`salt_core.io` writes as ``null``).

Conventions
-----------
- Non-finite values (NaN, inf) are left out of every statistic; ``n`` counts the values used.
- ``std`` is the sample standard deviation (``ddof=1``); the interval of the mean is Student's t with ``n - 1``
  degrees of freedom, ``mean +- t_{(1+c)/2, n-1} std / sqrt(n)``. With ``n < 2`` the interval (and, for
  ``n = 0``, the mean) is NaN; no exception.
- Binomial proportions get the Wilson score interval (Wilson 1927), which stays inside [0, 1] and is sensible for
  0 or n successes.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence

import numpy as np

__all__ = ["JUMP_QUANTITIES", "mean_ci", "wilson_interval", "jump_statistics", "summarize", "ensemble_summary",
           "lateral_dispersion", "binned_variance", "regime_shares"]

# jump quantities summarised, with their units (columns of salt_core.saltation.JUMP_COLUMNS)
JUMP_QUANTITIES = {"length": "m", "lateral_shift": "m", "duration": "s", "height": "m", "mean_velocity": "m/s",
                   "impact_angle": "deg", "rebound_angle": "deg"}
# dimensionless jump quantities: name -> (jump column, scale)
_DIMENSIONLESS = {"length_over_d_s": ("length", "d_s"), "height_over_d_s": ("height", "d_s"),
                  "velocity_over_u_star": ("mean_velocity", "u_star")}


def _check_confidence(confidence) -> float:
    if isinstance(confidence, bool) or not isinstance(confidence, (int, float, np.floating, np.integer)) \
            or not 0.0 < float(confidence) < 1.0:
        raise ValueError(f"`confidence` must be in (0, 1) (got {confidence!r})")
    return float(confidence)


def mean_ci(values, confidence: float = 0.95) -> tuple[float, float, float, float, int]:
    """Mean, sample standard deviation and Student-t confidence interval of the mean.

    Parameters
    ----------
    values : array_like
        Samples (any shape, flattened); non-finite ones are left out.
    confidence : float
        Two-sided confidence level, in (0, 1).

    Returns
    -------
    mean, std, lo, hi : float
        ``std`` with ``ddof=1``; ``lo, hi = mean -+ t std/sqrt(n)``. NaN where undefined (``n < 2``).
    n : int
        Number of finite samples used.

    Examples
    --------
    >>> mean, std, lo, hi, n = mean_ci([1.0, 2.0, 3.0])
    >>> mean, std, n
    (2.0, 1.0, 3)
    >>> round(lo, 4), round(hi, 4)   # t_{0.975, 2} = 4.3027
    (-0.4841, 4.4841)
    """
    from scipy.special import stdtrit
    c = _check_confidence(confidence)
    x = np.asarray(values, dtype=float).ravel()
    x = x[np.isfinite(x)]
    n = int(x.size)
    if n == 0:
        return math.nan, math.nan, math.nan, math.nan, 0
    mean = float(x.mean())
    if n < 2:
        return mean, math.nan, math.nan, math.nan, n
    std = float(x.std(ddof=1))
    half = float(stdtrit(n - 1, 0.5 * (1.0 + c))) * std / math.sqrt(n)
    return mean, std, mean - half, mean + half, n


def wilson_interval(k: int, n: int, confidence: float = 0.95) -> tuple[float, float, float]:
    """Binomial proportion ``k/n`` with its Wilson score interval.

    ``lo, hi = (p + z^2/(2n) -+ z sqrt(p(1-p)/n + z^2/(4n^2))) / (1 + z^2/n)``, ``z`` the normal quantile at
    ``(1 + confidence)/2`` (Wilson 1927; Brown, Cai & DasGupta 2001).

    Returns
    -------
    p, lo, hi : float
        NaN for ``n = 0``.
    """
    c = _check_confidence(confidence)
    for name, v in (("k", k), ("n", n)):
        if isinstance(v, (bool, np.bool_)) or not isinstance(v, (int, np.integer)) or v < 0:
            raise ValueError(f"`{name}` must be an integer >= 0 (got {v!r})")
    if k > n:
        raise ValueError(f"`k` must be in [0, n] = [0, {n}] (got {k})")
    if n == 0:
        return math.nan, math.nan, math.nan
    return wilson_bounds(k / n, n, c)


def wilson_bounds(p: float, n: float, confidence: float = 0.95) -> tuple[float, float, float]:
    """(p, lo, hi): :func:`wilson_interval` of a proportion ``p`` in [0, 1] observed on ``n`` > 0 items, neither
    needing to be a count (the interval a larger sample with the same proportion would give)."""
    from scipy.special import ndtri
    z = float(ndtri(0.5 * (1.0 + _check_confidence(confidence))))
    denom = 1.0 + z * z / n
    centre = (p + z * z / (2 * n)) / denom
    half = z * math.sqrt(p * (1.0 - p) / n + z * z / (4.0 * n * n)) / denom
    # exact ends at p = 0 and p = 1 (the formula gives them up to round-off)
    lo = 0.0 if p == 0.0 else centre - half
    hi = 1.0 if p == 1.0 else centre + half
    return p, lo, hi


def _stat(values, confidence, unit):
    mean, std, lo, hi, n = mean_ci(values, confidence)
    return {"mean": mean, "std": std, "ci_low": lo, "ci_high": hi, "n": n, "unit": unit}


def _jump_array(run) -> np.ndarray:
    from salt_core.saltation import JUMP_COLUMNS
    return np.asarray(run.jumps, dtype=float).reshape(-1, len(JUMP_COLUMNS))


def _column(jumps, name):
    from salt_core.saltation import JUMP_COLUMNS
    return jumps[:, JUMP_COLUMNS.index(name)]


def _dimensionless_columns(run) -> dict[str, np.ndarray]:
    """The jump quantities of one run in units of d_s and u* (empty arrays where a scale is missing or zero)."""
    jumps = _jump_array(run)
    p = run.params
    scales = {"d_s": p.particle.diameter if p is not None else math.nan,
              "u_star": p.flow.u_star if p is not None else math.nan}
    out = {}
    for name, (col, scale) in _DIMENSIONLESS.items():
        s = scales[scale]
        out[name] = _column(jumps, col) / s if (math.isfinite(s) and s > 0.0) else np.zeros(0)
    return out


def jump_statistics(jumps: np.ndarray, confidence: float = 0.95) -> dict[str, dict]:
    """Mean, std, CI and n of each of :data:`JUMP_QUANTITIES` over the rows of ``jumps`` (JUMP_COLUMNS layout)."""
    from salt_core.saltation import JUMP_COLUMNS
    jumps = np.asarray(jumps, dtype=float).reshape(-1, len(JUMP_COLUMNS))
    return {name: _stat(_column(jumps, name), confidence, unit) for name, unit in JUMP_QUANTITIES.items()}


def summarize(run, confidence: float = 0.95) -> dict:
    """Jump statistics of one trajectory.

    Returns
    -------
    dict
        ``status``; ``confidence``; ``counts`` (jumps, collisions, sectors, spheres, collisions per jump);
        ``jumps``: for each of :data:`JUMP_QUANTITIES` a dict ``mean, std, ci_low, ci_high, n, unit``;
        ``dimensionless``: the same for ``length_over_d_s`` (L/d_s), ``height_over_d_s`` (H/d_s) and
        ``velocity_over_u_star`` (U/u*, present only when u* > 0); ``regimes``: :func:`regime_shares`.
    """
    c = _check_confidence(confidence)
    jumps = _jump_array(run)
    n_jumps = int(len(jumps))
    n_coll = int(len(run.collisions))
    counts = {"jumps": n_jumps, "collisions": n_coll, "sectors": int(len(run.sectors)),
              "spheres": int(len(run.spheres)),
              "collisions_per_jump": n_coll / n_jumps if n_jumps else math.nan}
    dimless = {}
    for name, values in _dimensionless_columns(run).items():
        if name == "velocity_over_u_star" and not (run.params is not None and run.params.flow.u_star > 0):
            continue
        dimless[name] = _stat(values, c, "1")
    return {"status": run.status, "confidence": c, "counts": counts, "jumps": jump_statistics(jumps, c),
            "dimensionless": dimless, "regimes": regime_shares([run], c)["regimes"]}


def regime_shares(runs: Iterable, confidence: float = 0.95) -> dict:
    """Time and streamwise distance in each regime of motion (``Trajectory.regimes``: hops inside the bed zone,
    flight above it, rolling, sliding, groove), pooled over the runs, with the shares of the total, and the mean
    over runs of each run's time share with its Student-t interval (``time_share_per_run``).
    Runs without regimes (replays) are left out; ``runs`` counts those used."""
    c = _check_confidence(confidence)
    used = [r.regimes for r in runs if getattr(r, "regimes", None)]
    names = list(used[0]) if used else []
    time = {n: float(sum(r[n][0] for r in used)) for n in names}
    dist = {n: float(sum(r[n][1] for r in used)) for n in names}
    t_all, x_all = sum(time.values()), sum(dist.values())
    out = {"runs": len(used), "regimes": {}}
    for n in names:
        per_run = [r[n][0] / sum(v[0] for v in r.values()) for r in used if sum(v[0] for v in r.values()) > 0]
        out["regimes"][n] = {"time_s": time[n], "distance_m": dist[n],
                             "time_share": time[n] / t_all if t_all > 0 else math.nan,
                             "distance_share": dist[n] / x_all if x_all != 0 else math.nan,
                             "time_share_per_run": _stat(per_run, c, "1")}
    return out


def lateral_dispersion(runs: Sequence, bins: int | Sequence[float] = 10) -> dict[str, list]:
    """Variance of the cumulative lateral shift against the cumulative streamwise distance, over many runs.

    For each run, the cumulative distance after jump k is ``X_k = sum_{i<=k} length_i`` and the cumulative lateral
    shift ``Z_k = sum_{i<=k} lateral_shift_i``. The points ``(X_k, Z_k)`` of all runs are binned by ``X``; in each
    bin the sample variance of ``Z`` (``ddof=1``) is reported with the mean ``X`` and the number of points. For a
    lateral random walk the variance grows linearly with distance.

    Parameters
    ----------
    runs : sequence of Trajectory
    bins : int or sequence of float
        Number of equal bins over ``[0, max X]``, or the bin edges [m] (increasing).

    Returns
    -------
    dict
        ``x_edges_m`` (n_bins + 1), ``x_mean_m``, ``variance_m2``, ``n`` (n_bins each); NaN where a bin has fewer
        than 2 points.
    """
    xs, zs = [], []
    for run in runs:
        jumps = _jump_array(run)
        if len(jumps) == 0:
            continue
        xs.append(np.cumsum(_column(jumps, "length")))
        zs.append(np.cumsum(_column(jumps, "lateral_shift")))
    return binned_variance(np.concatenate(xs) if xs else np.zeros(0), np.concatenate(zs) if zs else np.zeros(0), bins)


def binned_variance(x, z, bins: int | Sequence[float] = 10) -> dict[str, list]:
    """The sample variance of ``z`` in bins of ``x`` (the finite pairs; ``bins`` as in :func:`lateral_dispersion`):
    ``x_edges_m``, ``x_mean_m``, ``variance_m2``, ``n``, NaN where a bin has fewer than 2 points."""
    x, z = np.asarray(x, dtype=float), np.asarray(z, dtype=float)
    ok = np.isfinite(x) & np.isfinite(z)
    x, z = x[ok], z[ok]
    if isinstance(bins, (int, np.integer)) and not isinstance(bins, bool):
        if bins < 1:
            raise ValueError(f"`bins` must be an integer >= 1 or a sequence of edges in m (got {bins})")
        top = float(x.max()) if len(x) else 0.0
        edges = np.linspace(0.0, top if top > 0 else 1.0, int(bins) + 1)
    else:
        edges = np.asarray(bins, dtype=float).ravel()
        if edges.size < 2 or not np.all(np.diff(edges) > 0) or not np.isfinite(edges).all():
            raise ValueError(f"`bins` edges must be at least 2 increasing finite values in m (got {bins!r})")
    # bin k holds edges[k] <= x < edges[k+1], the last bin closed on the right
    idx = np.searchsorted(edges, x, side="right") - 1
    idx[x == edges[-1]] = len(edges) - 2
    n_bins = len(edges) - 1
    x_mean, var, count = [], [], []
    for k in range(n_bins):
        sel = idx == k
        m = int(sel.sum())
        count.append(m)
        x_mean.append(float(x[sel].mean()) if m else math.nan)
        var.append(float(z[sel].var(ddof=1)) if m >= 2 else math.nan)
    return {"x_edges_m": edges.tolist(), "x_mean_m": x_mean, "variance_m2": var, "n": count}


def ensemble_summary(runs: Iterable, confidence: float = 0.95, bins: int | Sequence[float] = 10) -> dict:
    """Statistics over many trajectories: pooled jumps, run outcomes, sticking probability, lateral dispersion.

    Returns
    -------
    dict
        ``runs``; ``confidence``; ``status_counts`` (every status name, zeros included); ``counts`` (total jumps,
        collisions, sectors); ``jumps_per_run`` (mean/CI); ``jumps`` and ``dimensionless`` as in
        :func:`summarize`, over the pooled jumps of all runs (each run scaled by its own d_s and u*);
        ``sticking``: see below; ``lateral_dispersion``: :func:`lateral_dispersion`.

    Sticking
    --------
    Every landing of the particle on the bed is a Bernoulli trial that ends either in a take-off (which becomes
    the next recorded jump) or in the particle coming to rest. A run that ended ``stuck`` after ``J`` jumps had
    ``J + 1`` landings with an outcome (the first is the release), one of them sticking; a run that ended otherwise
    had ``J`` landings that each led to a jump (its last landing, where the run stopped, has no outcome). So the
    sticking probability per landing is ``k / (J_total + k)``, ``k`` the stuck runs, with its Wilson interval
    (``probability``, ``ci_low``, ``ci_high``, ``trials``). ``per_jump_rate = k / J_total`` (stuck runs per jump)
    is given too; for small probabilities the two agree.
    """
    from salt_core.saltation import STATUS_MESSAGES
    c = _check_confidence(confidence)
    runs = list(runs)
    status_counts = {name: 0 for name in STATUS_MESSAGES}
    for run in runs:
        status_counts[run.status] = status_counts.get(run.status, 0) + 1
    jump_arrays = [_jump_array(r) for r in runs]
    pooled = np.concatenate(jump_arrays) if jump_arrays else _jump_array_empty()
    n_jumps = int(len(pooled))
    dimless_parts: dict[str, list] = {name: [] for name in _DIMENSIONLESS}
    any_u = False
    for run in runs:
        for name, values in _dimensionless_columns(run).items():
            dimless_parts[name].append(values)
        any_u |= run.params is not None and run.params.flow.u_star > 0
    dimless = {}
    for name, parts in dimless_parts.items():
        if name == "velocity_over_u_star" and not any_u:
            continue
        dimless[name] = _stat(np.concatenate(parts) if parts else np.zeros(0), c, "1")
    k = status_counts.get("stuck", 0)
    trials = n_jumps + k
    p, lo, hi = wilson_interval(k, trials, c)
    sticking = {"stuck_runs": k, "total_jumps": n_jumps, "trials": trials, "probability": p, "ci_low": lo,
                "ci_high": hi, "per_jump_rate": k / n_jumps if n_jumps else math.nan}
    n_coll = sum(int(len(r.collisions)) for r in runs)
    counts = {"jumps": n_jumps, "collisions": n_coll, "sectors": sum(int(len(r.sectors)) for r in runs),
              "collisions_per_jump": n_coll / n_jumps if n_jumps else math.nan}
    return {"runs": len(runs), "confidence": c, "status_counts": status_counts, "counts": counts,
            "regimes": regime_shares(runs, c)["regimes"],
            "jumps_per_run": _stat([len(a) for a in jump_arrays], c, "1"),
            "jumps": jump_statistics(pooled, c), "dimensionless": dimless, "sticking": sticking,
            "lateral_dispersion": lateral_dispersion(runs, bins)}


def _jump_array_empty() -> np.ndarray:
    from salt_core.saltation import JUMP_COLUMNS
    return np.zeros((0, len(JUMP_COLUMNS)))
