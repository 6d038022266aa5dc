"""Report part "paper": the reference paper's own results, reproduced or bounded.

The paper reports one computed result, its Fig. 4: a 5 mm grain over 5 mm bed spheres, sigma = d_b/3,
u* = 0.025 m/s, that sticks in the bed at its 13th jump. It gives neither the grain density nor the start. This
part asks under which stated assumptions the model gives that figure, and how sensitive that is.

What is run
-----------
1. **Jump number at sticking** at the Fig. 4 case, over grain densities from light plastic to quartz
   (:data:`DENSITIES`) and four starts (:func:`starts`): release at rest, release at the fluid velocity, a launch,
   and a saltating state (the take-off of jump :data:`SOURCE_JUMP` of a run at T* = :data:`SOURCE_STAGE`). Run ``k``
   of every point uses the same bed seed (and source seed ``k``), so the points are paired. The statistic of a run
   is J, the jumps it made before it stuck: a run that sticks at its first landing has J = 0; a run that ends
   otherwise (``max_jumps``, ``time_limit``, ``passed_through``, ``suspended``, ``failed``) is censored: it is
   known only that it had not stuck after J jumps (:func:`jump_numbers`, Kaplan-Meier).
2. **Quartz**: the u* where the mean J (sum J / stuck runs) is 13, ln(mean) linear in ln u* between the two u*
   around 13, with a cluster-bootstrap interval over runs.
3. **The figure**: a run that sticks at its 13th jump under the assumptions found in 1, drawn as the paper's Fig. 4.
4. **§2.4's claims**: a smaller sigma makes sticking harder (the ``beds`` part's check, cited from this report's
   sections, not run again); the onset of sticking u*_50 (per-entry probability 1/2, logistic fit in ln u* as in
   the ``sticking`` part) for the hexagonal and the cubic bed, same seeds and u*, and their ratio with a paired
   bootstrap interval.
5. **Numerics**: ``numerics.rest_speed_rel`` and ``numerics.collapse_gap_rel`` 10x smaller and larger, at the
   sticking onset (per-entry probability) and at the chosen Fig. 4 case (jump numbers), against the defaults.
"""

from __future__ import annotations

import math
import warnings
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import NamedTuple

import numpy as np

from .sections import Check, Figure, Section, Table, Timer, figure_png
from .stats import CONFIDENCE, newcombe_interval, wilson_interval
from .sticking import bootstrap_midpoint, entry_counts, fit_logistic, logistic_midpoint, run_sweep

from salt_core import portable

KEY = "paper"
TITLE = "The paper's own results: Fig. 4 and §2.4"
#: the parts this one cites when they ran before it in this report
USES = ("beds",)

FIG4_U_STAR = 0.025          # m/s, the paper's Fig. 4
TARGET_JUMPS = 13            # the paper's grain sticks at its 13th jump
#: grain densities [kg/m^3]: polystyrene (1050) to quartz (2650), dense where the median crosses 13
DENSITIES = (1050.0, 1150.0, 1200.0, 1250.0, 1275.0, 1300.0, 1325.0, 1350.0, 1400.0, 1500.0, 1700.0, 2000.0, 2650.0)
QUARTZ = 2650.0
SOURCE_STAGE = 2.0           # the saltating start: source run at u* = SOURCE_STAGE u*c of the same grain
SOURCE_JUMP = 10             # ... its take-off of this jump (past the start transient)
LAUNCH = {"kind": "launch", "launch_speed": 0.25, "launch_angle": 45.0, "spin": 0.0}   # 10 u* of Fig. 4, 45 deg
#: the figure and the numerics sensitivity use this start (the paper's most likely one: a release)
FIGURE_START = "release at rest"
#: numerics varied 10x down and up: (field, default)
NUMERICS = ("rest_speed_rel", "collapse_gap_rel")
#: quartz u* for the mean-13 search and the bed-onset sweep, as transport stages u*/u*c
QUARTZ_STAGES = (0.66, 0.90)
ONSET_STAGES = (0.45, 1.0)


def starts(params) -> dict[str, dict]:
    """The start conditions (name -> [start] fields) for a grain: the source u* of the saltating start is
    SOURCE_STAGE times this grain's u*c."""
    source = SOURCE_STAGE * params.critical_shear_velocity
    return {"release at rest": {"kind": "release", "velocity_rel": 0.0},
            "release at the fluid velocity": {"kind": "release", "velocity_rel": 1.0},
            "launch 0.25 m/s at 45 deg": dict(LAUNCH),
            f"saltating (take-off of jump {SOURCE_JUMP} at T* = {SOURCE_STAGE:g})":
                {"kind": "saltating", "source_u_star": source, "source_jump": SOURCE_JUMP}}


# -- runs --------------------------------------------------------------------------------------------------------

class RunOutcome(NamedTuple):
    """What one run gives the jump-number statistic: its status, jumps made and where it ended (x [m])."""
    status: str
    jumps: int
    distance: float


def run_outcome(params, seed):
    """One run with ``numpy.random.default_rng(seed)``; None when its start cannot be built (a saltating start
    whose source run stopped before the take-off)."""
    from salt_core.saltation import simulate
    try:
        run = simulate(params, np.random.default_rng(seed), record_path=False)
    except ValueError:
        if params.start.kind != "saltating":
            raise
        return None
    return RunOutcome(run.status, int(len(run.jumps)), float(run.final_state[0] - run.state0[0]))


def _apply(function, tasks):
    return [function(*task) for task in tasks]


def parallel_map(function, tasks, processes: int) -> list:
    """``function(*task)`` of every task, in order. The first runs here (it compiles or loads the kernels, which
    the forked workers inherit), the rest in chunks on the report's executor (:func:`salt_core.ensemble.
    use_executor`), else in ``processes`` local processes."""
    tasks = list(tasks)
    if not tasks:
        return []
    from salt_core.ensemble import current_executor

    executor = current_executor()
    out = [function(*tasks[0])]
    rest = tasks[1:]
    if executor is None and (processes == 1 or len(rest) < 2):
        return out + _apply(function, rest)
    workers = executor.workers if executor is not None else processes
    step = max(1, math.ceil(len(rest) / (4 * workers)))
    chunks = [rest[a:a + step] for a in range(0, len(rest), step)]
    if executor is not None:     # the report's executor (--dask-workers, --scheduler)
        done = [None] * len(chunks)
        for k, (state, value) in executor.map_unordered(_apply_chunk, [(function, c) for c in chunks]):
            if state != "ok":
                raise RuntimeError(f"a chunk of the paper part's runs failed: {value}")
            done[k] = value
        return out + [x for part in done for x in part]
    with ProcessPoolExecutor(max_workers=processes) as pool:
        for part in pool.map(_apply, [function] * len(chunks), chunks):
            out.extend(part)
    return out


def _apply_chunk(task):
    return _apply(*task)


def run_outcomes(tasks, processes: int) -> list:
    """:func:`run_outcome` of every (params, seed) task, in order (see :func:`parallel_map`)."""
    return parallel_map(run_outcome, tasks, processes)


def point_tasks(params, start: dict, seeds) -> list:
    """(params, seed) of run k at one point: bed seed ``seeds[k]``; a saltating start's source seed is k."""
    if start.get("kind") == "saltating":
        return [(params.replace(start={**start, "source_seed": k}), s) for k, s in enumerate(seeds)]
    p = params.replace(start=start)
    return [(p, s) for s in seeds]


# -- the jump-number statistic ----------------------------------------------------------------------------------

@dataclass(frozen=True)
class JumpNumbers:
    """The jumps J made before sticking, over the runs of one point.

    ``stuck`` runs give J exactly (0: stuck at the first landing); the ``censored`` ones (any other ending) only
    that J is at least their jumps. ``median`` (with ``median_lo``, ``median_hi``) is the Kaplan-Meier median:
    the smallest J with survival S(J) = P(not stuck after J jumps) <= 1/2, and its interval the J where the
    log-log Greenwood band of S crosses 1/2 (NaN: not reached; ``median_hi`` inf: the band's top never falls to
    1/2). ``p`` is the per-landing sticking probability k/(sum J + k) with its Wilson interval (every landing a
    trial, as in salt_core.analysis.ensemble_summary), and ``mean`` = (1 - p)/p = sum J / k, its interval from
    p's.
    """
    runs: int
    stuck: int
    censored: int
    first_landing: int
    median: float
    median_lo: float
    median_hi: float
    p: float
    p_lo: float
    p_hi: float
    mean: float
    mean_lo: float
    mean_hi: float
    landings: int            # landings with an outcome: sum J + stuck
    survival: tuple          # S(0), S(1), ... up to the largest J observed


def _first_at_or_below(curve, level) -> float:
    below = np.flatnonzero(np.asarray(curve) <= level)
    return float(below[0]) if below.size else math.nan


def jump_numbers(jumps, stuck, confidence: float = CONFIDENCE) -> JumpNumbers:
    """The statistic of :class:`JumpNumbers` from per-run jumps made and whether each run ended stuck."""
    from scipy.stats import CensoredData, ecdf

    jumps = np.asarray(jumps, dtype=np.int64).ravel()
    stuck = np.asarray(stuck, dtype=bool).ravel()
    if jumps.shape != stuck.shape or (jumps < 0).any():
        raise ValueError(f"`jumps` (integers >= 0) and `stuck` must have one length (got {jumps.size}, "
                         f"{stuck.size})")
    n, k = int(jumps.size), int(stuck.sum())
    total = int(jumps.sum())
    p, p_lo, p_hi = wilson_interval(k, total + k, confidence)
    mean = total / k if k else math.nan
    mean_lo = (1.0 - p_hi) / p_hi if k else math.nan
    mean_hi = (1.0 - p_lo) / p_lo if k and p_lo > 0 else math.inf
    median = median_lo = median_hi = math.nan
    survival: tuple = ()
    if k:
        # a run censored after J jumps is at risk up to J - 1: its (J+1)-th landing has no outcome
        data = CensoredData(uncensored=jumps[stuck], right=jumps[~stuck] - 0.5)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)   # the band is undefined where S = 1
            sf = ecdf(data).sf
            band = sf.confidence_interval(confidence, method="log-log")
            grid = np.arange(0, int(jumps.max()) + 1)
            s, lo, hi = sf.evaluate(grid), band.low.evaluate(grid), band.high.evaluate(grid)
        survival = tuple(float(v) for v in s)
        # where S is 1 or 0 the band is undefined: it is S itself there
        lo, hi = np.where(np.isnan(lo), s, lo), np.where(np.isnan(hi), s, hi)
        median = _first_at_or_below(s, 0.5)
        median_lo = _first_at_or_below(lo, 0.5)
        median_hi = _first_at_or_below(hi, 0.5)
        if math.isnan(median_hi):
            median_hi = math.inf
    return JumpNumbers(runs=n, stuck=k, censored=n - k, first_landing=int((stuck & (jumps == 0)).sum()),
                       median=median, median_lo=median_lo, median_hi=median_hi, p=p, p_lo=p_lo, p_hi=p_hi,
                       mean=mean, mean_lo=mean_lo, mean_hi=mean_hi, landings=total + k,
                       survival=survival)


def statistics_of(outcomes) -> tuple[JumpNumbers, int, np.ndarray]:
    """(jump numbers, runs whose start could not be built, distances [m] of the stuck runs) of one point."""
    built = [o for o in outcomes if o is not None]
    jn = jump_numbers([o.jumps for o in built], [o.status == "stuck" for o in built])
    distances = np.array([o.distance for o in built if o.status == "stuck"])
    return jn, len(outcomes) - len(built), distances


def contains(jn: JumpNumbers, value: float) -> bool:
    """Whether the median's interval holds ``value``."""
    return bool(math.isfinite(jn.median_lo) and jn.median_lo <= value <= jn.median_hi)


def median_region(densities, medians_by_start, target=TARGET_JUMPS) -> dict:
    """For each start: the densities whose median interval holds ``target`` (the region) and the density where
    the median crosses ``target``, linear between the two grid densities around it (NaN if it does not)."""
    out = {}
    for name, jns in medians_by_start.items():
        inside = [d for d, jn in zip(densities, jns) if contains(jn, target)]
        cross = math.nan
        for i in range(1, len(jns)):
            a, b = jns[i - 1].median, jns[i].median
            if math.isfinite(a) and math.isfinite(b) and a >= target >= b and a != b:
                cross = densities[i - 1] + (a - target) / (a - b) * (densities[i] - densities[i - 1])
                break
        out[name] = {"inside": inside, "crossing": cross}
    return out


def mean_crossing(target: float = TARGET_JUMPS):
    """An estimator (x, k, n) -> the x where the mean jumps before sticking, (n - k)/k with k stuck runs and n
    landings per bin, first rises through ``target``: linear in ln(mean) between the two bins around it (bins
    ordered by x; NaN if it does not). Free of any curve shape; for
    :func:`comparisons.sticking.bootstrap_midpoint`."""
    def estimate(x, k, n):
        x, k, n = (np.asarray(a, dtype=float) for a in (x, k, n))
        use = k > 0
        x, mean = x[use], (n[use] - k[use]) / k[use]
        for i in range(1, x.size):
            if mean[i - 1] < target <= mean[i] and mean[i - 1] > 0:
                a, b = math.log(mean[i - 1]), math.log(mean[i])
                return float(x[i - 1] + (math.log(target) - a) / (b - a) * (x[i] - x[i - 1]))
        return math.nan
    return estimate


def paired_replicates(x, per_run, seed, n_boot: int, estimator) -> np.ndarray:
    """The replicates of :func:`comparisons.sticking.bootstrap_midpoint`: the same ``seed`` draws the same runs
    for two sweeps with the same bins and runs per bin, so their replicates are paired (same seeds in both)."""
    values = []

    def record(*args):
        values.append(estimator(*args))
        return values[-1]
    bootstrap_midpoint(x, per_run, np.random.default_rng(seed), n_boot, CONFIDENCE, record)
    return np.array(values)


def per_landing_counts(outcomes) -> tuple[np.ndarray, np.ndarray]:
    """(stuck, landings with an outcome) per run: J + 1 landings for a stuck run, J for the others."""
    built = [o for o in outcomes if o is not None]
    stuck = np.array([o.status == "stuck" for o in built], dtype=float)
    return stuck, np.array([o.jumps for o in built], dtype=float) + stuck


# -- the part ----------------------------------------------------------------------------------------------------

@dataclass(frozen=True)
class PaperSetup:
    """Sizes of the part: ``runs`` per (density, start) point and per quartz u*; ``max_jumps`` of those runs;
    ``quartz_points`` u* of the quartz search; ``onset_points`` u* and ``onset_runs`` of the bed-onset sweeps;
    ``sensitivity_runs`` per numerics variant; ``n_boot`` bootstrap replicates; ``search`` seeds tried for the
    figure's run."""
    densities: tuple
    runs: int
    max_jumps: int
    quartz_points: int
    onset_points: int
    onset_runs: int
    sensitivity_runs: int
    n_boot: int
    search: int
    t_max: float = 3000.0


def setup_for(preset) -> PaperSetup:
    return preset.pick(
        tiny=PaperSetup(densities=(1300.0, 2650.0), runs=16, max_jumps=60, quartz_points=3, onset_points=4,
                        onset_runs=8, sensitivity_runs=12, n_boot=50, search=300),
        quick=PaperSetup(densities=DENSITIES, runs=200, max_jumps=300, quartz_points=6, onset_points=8,
                         onset_runs=200, sensitivity_runs=200, n_boot=300, search=3000),
        full=PaperSetup(densities=DENSITIES, runs=1000, max_jumps=1000, quartz_points=9, onset_points=12,
                        onset_runs=800, sensitivity_runs=1000, n_boot=2000, search=20000))


def base_params(setup: PaperSetup):
    """The Fig. 4 case (the defaults) with room for long runs: ``max_jumps`` and ``t_max`` of ``setup``."""
    from salt_core.params import SaltationParams
    return SaltationParams().replace(flow={"u_star": FIG4_U_STAR},
                                     numerics={"max_jumps": setup.max_jumps, "t_max": setup.t_max})


def _fmt_j(v) -> str:
    if isinstance(v, float) and math.isinf(v):
        return "∞"
    return "n/a" if not math.isfinite(v) else f"{v:g}"


def fmt_median(jn: JumpNumbers) -> str:
    return f"{_fmt_j(jn.median)} [{_fmt_j(jn.median_lo)}, {_fmt_j(jn.median_hi)}]"


def fmt_mean(jn: JumpNumbers) -> str:
    if not math.isfinite(jn.mean):
        return "n/a"
    return f"{jn.mean:.3g} [{jn.mean_lo:.3g}, {_fmt_j(jn.mean_hi) if math.isinf(jn.mean_hi) else f'{jn.mean_hi:.3g}'}]"


def jump_grid(base, densities, seeds, processes):
    """Item 1: (points [(density, start name, start)], {(density, start name): statistics_of(...)})."""
    points = [(rho, name, start) for rho in densities
              for name, start in starts(base.replace(particle={"density": rho})).items()]
    tasks, slices = [], []
    for rho, _, start in points:
        a = len(tasks)
        tasks += point_tasks(base.replace(particle={"density": rho}), start, seeds)
        slices.append(slice(a, len(tasks)))
    outcomes = run_outcomes(tasks, processes)
    return points, {(rho, name): statistics_of(outcomes[sl]) for (rho, name, _), sl in zip(points, slices)}


def quartz_u13(base, setup, seed_sequence, boot_seed, processes):
    """Item 2: (u* grid, JumpNumbers per u*, (u*_13, lo, hi, failed replicates)) for quartz released at rest."""
    quartz = base.replace(particle={"density": QUARTZ})
    u = quartz.critical_shear_velocity * portable.geomspace(*QUARTZ_STAGES, setup.quartz_points)
    seeds = seed_sequence.spawn(setup.runs)
    out = run_outcomes([(quartz.replace(flow={"u_star": float(v)}), s) for v in u for s in seeds], processes)
    points = [out[i * setup.runs:(i + 1) * setup.runs] for i in range(len(u))]
    x = portable.log(u)
    per_run = [per_landing_counts(o) for o in points]
    estimator = mean_crossing()
    u13 = estimator(x, [k.sum() for k, _ in per_run], [n.sum() for _, n in per_run])
    lo, hi, failed = bootstrap_midpoint(x, per_run, np.random.default_rng(boot_seed), setup.n_boot, CONFIDENCE,
                                        estimator)
    return u, [statistics_of(o)[0] for o in points], (math.exp(u13), math.exp(lo), math.exp(hi), failed)


def bed_onsets(onset_base, u_onset, runs, seed_sequence, boot_seed, n_boot):
    """Item 4: (sweeps by bed kind, {kind: (u*_50, lo, hi, failed replicates), "ratio": (cubic/hexagonal, lo,
    hi)}); both beds run the same seeds at the same u*, and each bootstrap replicate resamples the same runs."""
    sweeps = {kind: run_sweep(onset_base.replace(bed={"kind": kind}), u_onset, runs, seed_sequence)
              for kind in ("hexagonal", "cubic")}
    onsets, replicates = {}, {}
    for kind, pts in sweeps.items():
        x = portable.log([pt.u_star for pt in pts])
        replicates[kind] = portable.exp(paired_replicates(x, [pt.per_run() for pt in pts], boot_seed, n_boot,
                                                    logistic_midpoint))
        ok = np.isfinite(replicates[kind])
        onsets[kind] = (math.exp(logistic_midpoint(x, [pt.k for pt in pts], [pt.n for pt in pts])),
                        *np.percentile(replicates[kind][ok], [2.5, 97.5]), int((~ok).sum()))
    ratios = replicates["cubic"] / replicates["hexagonal"]
    ratios = ratios[np.isfinite(ratios)]
    onsets["ratio"] = (onsets["cubic"][0] / onsets["hexagonal"][0], *np.percentile(ratios, [2.5, 97.5]))
    return sweeps, onsets


def numerics_sensitivity(near_onset, fig_params, seeds, processes):
    """Item 5: [(label, stuck entries, entries near the onset, JumpNumbers at the Fig. 4 case)], the defaults
    first, then each of NUMERICS 10x smaller and larger; every variant runs the same seeds."""
    variants = [("defaults", {})] + [(f"{name} x {f:g}", {name: getattr(fig_params.numerics, name) * f})
                                     for name in NUMERICS for f in (0.1, 10.0)]
    tasks = []
    for _, change in variants:
        tasks += [(near_onset.replace(numerics=change), s) for s in seeds]
        tasks += [(fig_params.replace(numerics=change), s) for s in seeds]
    runs = parallel_map(entry_run, tasks, processes)
    m = len(seeds)
    out = []
    for i, (label, _) in enumerate(variants):
        onset_runs, fig_runs = runs[2 * i * m:(2 * i + 1) * m], runs[(2 * i + 1) * m:(2 * i + 2) * m]
        out.append((label, sum(c.stuck for c, _ in onset_runs), sum(c.trials for c, _ in onset_runs),
                    statistics_of([o for _, o in fig_runs])[0]))
    return out


def run(preset, workdir, uses=None) -> Section:
    """The 'paper' part of the report (see the module docstring)."""
    setup = setup_for(preset)
    section = Section(KEY, TITLE)
    base = base_params(setup)
    root = preset.seed_sequence(KEY)
    grid_seed, quartz_seed, onset_seed, sens_seed, boot_seed, search_seed = root.spawn(6)
    boot_seeds = boot_seed.spawn(2)
    with Timer(section.timings, "jump numbers over density and start [s]"):
        points, grid = jump_grid(base, setup.densities, grid_seed.spawn(setup.runs), preset.processes)
    start_names = list(dict.fromkeys(name for _, name, _ in points))
    by_start = {name: [grid[(rho, name)][0] for rho in setup.densities] for name in start_names}
    region = median_region(setup.densities, by_start)
    # the figure's assumptions: the release at rest, the density whose median is nearest 13
    fig_rho = min(setup.densities, key=lambda r: abs(np.nan_to_num(grid[(r, FIGURE_START)][0].median, nan=1e9)
                                                     - TARGET_JUMPS))
    fig_params = base.replace(particle={"density": fig_rho}, start=starts(base)[FIGURE_START])
    with Timer(section.timings, "quartz u* sweep and bootstrap [s]"):
        u_quartz, q_stats, (u13, u13_lo, u13_hi, failed13) = quartz_u13(base, setup, quartz_seed, boot_seeds[0],
                                                                       preset.processes)
    u_c = base.replace(particle={"density": QUARTZ}).critical_shear_velocity
    onset_base = base.replace(particle={"density": QUARTZ}, numerics={"max_jumps": 100, "t_max": 30.0})
    u_onset = u_c * portable.geomspace(*ONSET_STAGES, setup.onset_points)
    with Timer(section.timings, "bed onset sweeps, hexagonal and cubic, and bootstrap [s]"):
        sweeps, onsets = bed_onsets(onset_base, u_onset, setup.onset_runs, onset_seed, boot_seeds[1], setup.n_boot)
    u50 = onsets["hexagonal"][0]
    near_onset = onset_base.replace(flow={"u_star": u50 if math.isfinite(u50) else float(u_onset[len(u_onset) // 2])})
    with Timer(section.timings, "numerics sensitivity [s]"):
        sens = numerics_sensitivity(near_onset, fig_params, sens_seed.spawn(setup.sensitivity_runs),
                                    preset.processes)
    with Timer(section.timings, "search for a run that sticks at its 13th jump [s]"):
        found = find_run(fig_params, search_seed, setup.search)

    with Timer(section.timings, "figures [s]"):
        section.figures.append(_median_figure(setup.densities, by_start, grid))
        section.figures.append(_survival_figure(fig_rho, {n: grid[(fig_rho, n)][0] for n in start_names}))
        section.figures.append(_quartz_figure(u_quartz, q_stats, u13, u13_lo, u13_hi, u_c))
        section.figures.append(_onset_figure(sweeps, onsets, u_c))
        if found is not None:
            section.figures.append(_fig4_figure(found[1], found[0], Path(workdir)))
    section.tables.extend(_tables(base, points, grid, region, u_quartz, q_stats, u_c, near_onset, fig_rho, sens))
    section.checks.extend(checks(region, by_start, setup, u13, u13_lo, u13_hi, failed13, u_quartz, onsets,
                                 u_onset, sens, found, fig_params, uses))
    section.summary = _summary(region, fig_rho, grid, u13, u13_lo, u13_hi, onsets, sens, found, setup)
    section.parameters = {
        "case": f"d_s = d_b = 5 mm, sigma = d_b/3, hexagonal bed, u* = {FIG4_U_STAR} m/s (the defaults)",
        "densities [kg/m^3]": ", ".join(f"{d:g}" for d in setup.densities),
        "starts": "; ".join(f"{k}: {v}" for k, v in starts(base).items()).replace(
            f"'source_u_star': {SOURCE_STAGE * base.critical_shear_velocity!r}",
            f"'source_u_star': {SOURCE_STAGE:g} u*c of the grain"),
        "runs per point": setup.runs, "numerics.max_jumps": setup.max_jumps, "numerics.t_max [s]": setup.t_max,
        "quartz u* [m/s]": ", ".join(f"{u:.4f}" for u in u_quartz),
        "bed onset u* [m/s] (quartz, max_jumps 100)": ", ".join(f"{u:.4f}" for u in u_onset),
        "runs per bed-onset u*": setup.onset_runs, "runs per numerics variant": setup.sensitivity_runs,
        "bootstrap replicates": setup.n_boot, "confidence": CONFIDENCE, "processes": preset.processes}
    section.seeds = {
        "root": f"SeedSequence(entropy={root.entropy}, spawn_key=(), pool: [seed, crc32('{KEY}')]); children 0-5: "
                "density grid, quartz, bed onset, numerics, bootstrap, figure search",
        "density grid": f"run k of every (density, start) uses child k of child 0 (spawn({setup.runs})); the "
                        "saltating start's source run uses seed k",
        "figure run": f"child {found[0]} of spawn({setup.search}) of child 5" if found else "none found"}
    return section


def _tables(base, points, grid, region, u_quartz, q_stats, u_c, near_onset, fig_rho, sens) -> list[Table]:
    out = []
    out.append(Table(
        title=f"Jumps before sticking at the Fig. 4 case (u* = {FIG4_U_STAR} m/s), by density and start",
        columns=["density [kg/m^3]", "T* = u*/u*c", "start", "runs", "stuck", "of them at the first landing",
                 "censored", "starts not built", "median J [95 % CI] (Kaplan-Meier)",
                 "mean J = sum J / stuck [95 % CI]", "distance to sticking [m], median (quartiles)"],
        rows=[[f"{rho:g}", f"{base.replace(particle={'density': rho}).transport_stage:.2f}", name, jn.runs,
               jn.stuck, jn.first_landing, jn.censored, skipped, fmt_median(jn), fmt_mean(jn), _fmt_dist(dist)]
              for (rho, name, _) in points for jn, skipped, dist in [grid[(rho, name)]]],
        caption="J: jumps made before the grain stuck (0: stuck at its first landing). A censored run ended "
                "otherwise (mostly max_jumps): only J >= its jumps is known. The median's interval is read from "
                "the 95 % log-log band of the Kaplan-Meier survival curve; the mean's from the Wilson interval of "
                "the per-landing sticking probability. 'starts not built': saltating starts whose source run "
                f"stuck before its jump {SOURCE_JUMP} (left out)."))
    out.append(Table(
        title=f"Where the median J is {TARGET_JUMPS}",
        columns=["start", f"densities whose median interval holds {TARGET_JUMPS} [kg/m^3]",
                 f"density where the median crosses {TARGET_JUMPS} (interpolated) [kg/m^3]"],
        rows=[[name, ", ".join(f"{d:g}" for d in r["inside"]) or "none",
               f"{r['crossing']:.0f}" if math.isfinite(r["crossing"]) else "none"] for name, r in region.items()]))
    out.append(Table(
        title="Quartz: jumps before sticking against u* (release at rest)",
        columns=["u* [m/s]", "T*", "runs", "stuck", "censored", "mean J [95 % CI]", "median J [95 % CI]"],
        rows=[[f"{u:.4f}", f"{u / u_c:.3f}", jn.runs, jn.stuck, jn.censored, fmt_mean(jn), fmt_median(jn)]
              for u, jn in zip(u_quartz, q_stats)]))
    out.append(Table(
        title="Numerics of the sticking verdict",
        columns=["numerics", f"per-entry sticking at u* = {near_onset.flow.u_star:.4f} m/s [95 % Wilson]",
                 "difference to the defaults [95 % Newcombe]",
                 f"median J at {fig_rho:g} kg/m^3 [95 % CI]", "per-landing p [95 % Wilson]",
                 "difference to the defaults [95 % Newcombe]"],
        rows=_sensitivity_rows(sens)))

    return out


def entry_run(params, seed):
    """(entry counts, run outcome) of one run with ``numpy.random.default_rng(seed)``."""
    from salt_core.saltation import simulate
    run = simulate(params, np.random.default_rng(seed), record_path=False)
    return entry_counts(run), RunOutcome(run.status, int(len(run.jumps)), float(run.final_state[0]))


def find_run(params, seed_sequence, tries: int):
    """(k, run) of the first child k of ``seed_sequence.spawn(tries)`` whose run sticks after exactly
    TARGET_JUMPS jumps (its path recorded), or None."""
    from salt_core.saltation import simulate
    for k, s in enumerate(seed_sequence.spawn(tries)):
        run = simulate(params, np.random.default_rng(s), record_path=False)
        if run.status == "stuck" and len(run.jumps) == TARGET_JUMPS:
            return k, simulate(params, np.random.default_rng(s))
    return None


def _fmt_dist(d) -> str:
    if len(d) == 0:
        return "n/a"
    q1, q2, q3 = np.percentile(d, [25, 50, 75])
    return f"{q2:.3g} ({q1:.3g}-{q3:.3g})"


def _sensitivity_rows(sens):
    _, k0, n0, jn0 = sens[0]
    rows = []
    for label, k, n, jn in sens:
        p, lo, hi = wilson_interval(k, n)
        d, dlo, dhi = newcombe_interval(k, n, k0, n0)
        dj, djlo, djhi = newcombe_interval(jn.stuck, jn.landings, jn0.stuck, jn0.landings)
        rows.append([label, f"{p:.3f} [{lo:.3f}, {hi:.3f}] ({n} entries)", f"{d:+.3f} [{dlo:+.3f}, {dhi:+.3f}]",
                     fmt_median(jn), f"{jn.p:.4f} [{jn.p_lo:.4f}, {jn.p_hi:.4f}]",
                     f"{dj:+.4f} [{djlo:+.4f}, {djhi:+.4f}]"])
    return rows


def cited_beds_check(uses: dict):
    """The ``beds`` part's sigma check (a Check) when that part ran before this one in this report (``uses``: key ->
    Section, :data:`USES`), else None."""
    beds = (uses or {}).get("beds")
    if beds is None:
        return None
    return next((c for c in beds.checks if c.name.startswith("sticking per entry increases with sigma")), None)


def checks(region, by_start, setup, u13, u13_lo, u13_hi, failed13, u_quartz, onsets, u_onset, sens, found,
           fig_params, uses) -> list[Check]:
    """The part's checks: the paper's claims (Fig. 4, §2.4) and the numerics of the verdict."""
    out = []
    holders = {name: r["inside"] for name, r in region.items() if r["inside"]}
    out.append(Check(
        name=f"Fig. 4: some (density, start) at u* = {FIG4_U_STAR} m/s has a median of {TARGET_JUMPS} jumps "
             "before sticking",
        value="; ".join(f"{n}: {', '.join(f'{d:g}' for d in v)} kg/m^3" for n, v in holders.items()) or "none",
        tolerance=f"the 95 % interval of the Kaplan-Meier median holds {TARGET_JUMPS} at one grid density or more",
        passed=bool(holders),
        detail="; ".join(f"{n}: median crosses {TARGET_JUMPS} at {r['crossing']:.0f} kg/m^3"
                         for n, r in region.items() if math.isfinite(r["crossing"]))))
    inside = math.isfinite(u13_lo) and u_quartz[0] <= u13_lo <= u13 <= u13_hi <= u_quartz[-1]
    out.append(Check(
        name=f"quartz: the u* where the mean number of jumps before sticking is {TARGET_JUMPS} (paper: "
             f"{FIG4_U_STAR} m/s)",
        value=f"u*_13 = {u13:.4f} m/s (95 % CI {u13_lo:.4f} to {u13_hi:.4f} m/s), {u13 / FIG4_U_STAR:.2f} times "
              "the paper's",
        tolerance=f"found inside the swept u* [{u_quartz[0]:.4f}, {u_quartz[-1]:.4f}] m/s with its interval; at "
                  f"most 5 % of {setup.n_boot} bootstrap fits failed",
        passed=bool(inside and failed13 <= 0.05 * setup.n_boot),
        detail=f"{failed13} bootstrap replicates failed; ln(mean J) linear in ln u* between the two u* "
               f"around {TARGET_JUMPS}, cluster bootstrap over runs"))
    if found is not None:
        k, run = found
        out.append(Check(
            name=f"Fig. 4 drawn: a run that sticks at its {TARGET_JUMPS}th jump "
                 f"({fig_params.particle.density:g} kg/m^3, release at rest)",
            value=f"seed child {k}: {run.status} after {len(run.jumps)} jumps, {len(run.collisions)} collisions",
            tolerance=f"status stuck after exactly {TARGET_JUMPS} jumps", passed=True))
    else:
        out.append(Check(name=f"Fig. 4 drawn: a run that sticks at its {TARGET_JUMPS}th jump",
                         value=f"none in {setup.search} seeds", tolerance="one found", passed=False))
    beds = cited_beds_check(uses)
    if beds is not None:
        out.append(Check(
            name="§2.4: the smaller sigma, the harder to stick (the beds part's result, cited)",
            value=beds.value, tolerance=beds.tolerance, passed=beds.passed,
            detail="from this report's beds part, not run again"))
    (h, h_lo, h_hi, h_f), (c, c_lo, c_hi, c_f) = onsets["hexagonal"], onsets["cubic"]
    r, r_lo, r_hi = onsets["ratio"]
    out.append(Check(
        name="§2.4: the u* at which the particle sticks differs between bed organisations (hexagonal, cubic)",
        value=f"u*_50 hexagonal {h:.4f} m/s [{h_lo:.4f}, {h_hi:.4f}], cubic {c:.4f} m/s [{c_lo:.4f}, {c_hi:.4f}]; "
              f"cubic/hexagonal {r:.3f} [{r_lo:.3f}, {r_hi:.3f}]",
        tolerance="the 95 % paired cluster-bootstrap interval of the ratio excludes 1",
        passed=bool(math.isfinite(r_lo) and (r_lo > 1.0 or r_hi < 1.0)),
        detail=f"per-entry sticking probability 1/2, logistic fit in ln u*, same seeds and u* for both beds "
               f"({len(u_onset)} u* from {u_onset[0]:.4f} to {u_onset[-1]:.4f} m/s), each replicate resampling "
               f"the same runs of both; failed bootstrap fits {h_f} and {c_f}"))
    _, k0, n0, jn0 = sens[0]
    for label, k, n, jn in sens[1:]:
        d, dlo, dhi = newcombe_interval(k, n, k0, n0)
        dj, djlo, djhi = newcombe_interval(jn.stuck, jn.landings, jn0.stuck, jn0.landings)
        out.append(Check(
            name=f"the sticking verdict is the model's: numerics.{label} against the defaults",
            value=f"per-entry sticking near the onset {d:+.3f} [{dlo:+.3f}, {dhi:+.3f}]; per-landing p at the Fig. 4 "
                  f"case {dj:+.4f} [{djlo:+.4f}, {djhi:+.4f}]; median J {fmt_median(jn)} against "
                  f"{fmt_median(jn0)}",
            tolerance="both 95 % Newcombe intervals of the difference hold 0 (same seeds; conservative when paired)",
            passed=bool(dlo <= 0.0 <= dhi and djlo <= 0.0 <= djhi),
            detail=f"per-entry {wilson_interval(k, n)[0]:.3f} against {wilson_interval(k0, n0)[0]:.3f}"))
    return out


def _summary(region, fig_rho, grid, u13, u13_lo, u13_hi, onsets, sens, found, setup) -> str:
    jn = grid[(fig_rho, FIGURE_START)][0]
    crossings = "; ".join(f"{n}: {r['crossing']:.0f} kg/m^3" for n, r in region.items()
                          if math.isfinite(r["crossing"])) or "none"
    quartz = grid.get((QUARTZ, FIGURE_START))
    q_text = (f"Quartz released at rest sticks at its first landing in {quartz[0].first_landing} of "
              f"{quartz[0].runs} runs. " if quartz else "")
    h, c = onsets["hexagonal"], onsets["cubic"]
    return (f"At the Fig. 4 case (u* = {FIG4_U_STAR} m/s), {setup.runs} runs per (density, start). {q_text}"
            f"The median number of jumps before sticking falls steeply with density; it is {TARGET_JUMPS} at "
            f"(interpolated) {crossings}, i.e. near the threshold of motion (T* = u*/u*c about 1). At "
            f"{fig_rho:g} kg/m^3, release at rest: median {fmt_median(jn)}, mean {fmt_mean(jn)}. For quartz the "
            f"mean is {TARGET_JUMPS} at u* = {u13:.4f} m/s ({u13_lo:.4f} to {u13_hi:.4f}), "
            f"{u13 / FIG4_U_STAR:.1f} times the paper's {FIG4_U_STAR} m/s. Onset of sticking u*_50: hexagonal "
            f"{h[0]:.4f} [{h[1]:.4f}, {h[2]:.4f}] m/s, cubic {c[0]:.4f} [{c[1]:.4f}, {c[2]:.4f}] m/s."
            + (f" A run that sticks at its {TARGET_JUMPS}th jump is drawn as the paper's figure." if found else ""))


# -- figures -----------------------------------------------------------------------------------------------------

def _plt():
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    return plt


def _median_figure(densities, by_start, grid) -> Figure:
    plt = _plt()
    fig, ax = plt.subplots(figsize=(8, 4.2))
    for i, (name, jns) in enumerate(by_start.items()):
        x = np.array(densities) * (1 + 0.004 * (i - 1.5))
        m = np.array([j.median for j in jns])
        lo = np.array([j.median_lo for j in jns])
        hi = np.array([min(j.median_hi, 1e4) for j in jns])
        ax.errorbar(x, m + 0.5, yerr=[np.nan_to_num(m - lo), np.nan_to_num(hi - m)], fmt="o-", ms=3, capsize=2,
                    label=name)
    ax.axhline(TARGET_JUMPS + 0.5, color="k", ls="--", lw=1, label=f"the paper: {TARGET_JUMPS} jumps")
    ax.set_yscale("log")
    ax.set_xlabel("grain density [kg/m^3]")
    ax.set_ylabel("median jumps before sticking + 0.5")
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=7)
    return Figure(f"Median number of jumps before sticking at u* = {FIG4_U_STAR} m/s against grain density",
                  figure_png(fig),
                  "Kaplan-Meier medians with 95 % intervals (log-log band), shifted by 0.5 so that 0 can be drawn; "
                  "the four starts are offset slightly in density for legibility.")


def _survival_figure(rho, jns) -> Figure:
    plt = _plt()
    fig, ax = plt.subplots(figsize=(7, 3.8))
    for name, jn in jns.items():
        ax.step(np.arange(len(jn.survival)), jn.survival, where="post", label=name)
    ax.axvline(TARGET_JUMPS, color="k", ls="--", lw=1)
    ax.axhline(0.5, color="0.5", ls=":", lw=1)
    ax.set_xlabel("jumps J")
    ax.set_ylabel("P(not stuck after J jumps)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)
    return Figure(f"Kaplan-Meier survival of the jump number at {rho:g} kg/m^3, u* = {FIG4_U_STAR} m/s",
                  figure_png(fig), f"The dashed line is the paper's {TARGET_JUMPS} jumps.")


def _quartz_figure(u, stats, u13, lo, hi, u_c) -> Figure:
    plt = _plt()
    fig, ax = plt.subplots(figsize=(7, 3.8))
    m = np.array([s.mean for s in stats])
    ax.errorbar(u, m, yerr=[np.nan_to_num(m - [s.mean_lo for s in stats]),
                            np.nan_to_num(np.minimum([s.mean_hi for s in stats], 1e4) - m)], fmt="o", capsize=3,
                label="mean J = sum J / stuck, 95 % CI")
    ax.plot(u, m, color="C1", lw=1, label="linear in log-log between the points (the estimate)")
    ax.axhline(TARGET_JUMPS, color="k", ls="--", lw=1)
    if math.isfinite(lo):
        ax.axvspan(lo, hi, color="C1", alpha=0.2, label=f"u*_13 = {u13:.4f} m/s, 95 % CI")
    ax.axvline(FIG4_U_STAR, color="C3", lw=1)
    ax.text(FIG4_U_STAR, ax.get_ylim()[1] * 0.6, " the paper's 0.025 m/s", color="C3", fontsize=7)
    ax.set_yscale("log")
    ax.set_xlabel(f"u* [m/s] (u*c = {u_c:.4f} m/s)")
    ax.set_ylabel("jumps before sticking")
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=7)
    return Figure("Quartz: the mean number of jumps before sticking against u*", figure_png(fig))


def _onset_figure(sweeps, onsets, u_c) -> Figure:
    plt = _plt()
    fig, ax = plt.subplots(figsize=(7, 3.8))
    for i, (kind, pts) in enumerate(sweeps.items()):
        u = np.array([pt.u_star for pt in pts])
        pr = np.array([pt.probability() for pt in pts])
        ax.errorbar(u * (1 + 0.005 * i), pr[:, 0], yerr=[pr[:, 0] - pr[:, 1], pr[:, 2] - pr[:, 0]], fmt="o",
                    capsize=3, color=f"C{i}", label=f"{kind}: u*_50 = {onsets[kind][0]:.4f} m/s")
        fit = fit_logistic(portable.log(u), [pt.k for pt in pts], [pt.n for pt in pts])
        uu = np.geomspace(u[0], u[-1], 100)
        ax.plot(uu, fit.probability(np.log(uu)), color=f"C{i}")
        ax.axvspan(onsets[kind][1], onsets[kind][2], color=f"C{i}", alpha=0.15)
    ax.set_xscale("log")
    ax.set_xlabel(f"u* [m/s] (quartz, u*c = {u_c:.4f} m/s)")
    ax.set_ylabel("per-entry sticking probability")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)
    return Figure("§2.4: onset of sticking on the hexagonal and the cubic bed, same seeds", figure_png(fig),
                  "95 % Wilson intervals; shaded: 95 % cluster-bootstrap intervals of u*_50.")


def _fig4_figure(run, k, workdir: Path) -> Figure:
    from salt_core.io import _plot_trajectory
    from salt_core.saltation import bed_zone
    path = workdir / "fig4.png"
    _plot_trajectory(path, run)
    p = run.params
    return Figure(f"The paper's Fig. 4 in the model: sticking at the {TARGET_JUMPS}th jump",
                  path.read_bytes(),
                  f"{p.particle.density:g} kg/m^3 grain released at rest, d_s = d_b = 5 mm, sigma = d_b/3, "
                  f"u* = {p.flow.u_star} m/s; side and plan views with every sector drawn; dark spheres took part "
                  f"in collisions. A jump counts only if the grain left the bed zone (top at y = "
                  f"{bed_zone(p)[1] * 1e3:.1f} mm): the lower arcs are hops within one bed entry. Figure-search "
                  f"child {k}.")
