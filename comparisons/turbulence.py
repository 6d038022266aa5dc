"""What the turbulent fluctuations change: the same runs with ``flow.turbulence = "none"`` and ``"eddies"``.

The literature part's points (d_s = d_b, transport stages T* = u*/u*c) are run twice on the same seeds (run k of
every point and both settings from child k of this part's stream): without fluctuations and with the eddies of
``salt_core.turbulence`` at their default coefficients. Runs with the same seed share their release but part
at the first eddy, so the two ensembles are compared as independent samples (Welch intervals of the difference of
the run means; Newcombe's for the sticking shares). Reported: L/d_s, H/d_s, U/u* and their spread over runs, the
model/relation ratios of the literature part's relations (do its checks move?), the lateral dispersion exponent
(var Z ∝ X^α over the runs' cumulative paths), the time at rest and the re-entrainments, and the sticking onset
u*_50 of the paper's Fig. 4 case (the sticking part's sweep and fit, with and without eddies). The part describes;
its checks are that no run fails with either setting and that every statistic could be computed.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import NamedTuple

import numpy as np

from comparisons import literature as lit
from comparisons import sticking
from comparisons.protocol import Part, Task
from comparisons.sections import Check, Figure, Preset, Section, Table, figure_png, part_seed_sequence
from comparisons.stats import CONFIDENCE, VERDICTS, mean_interval, newcombe_interval, welch

KEY = "turbulence"
TITLE = "Turbulent fluctuations: what the eddies change"
SETTINGS = ("none", "eddies")
MAX_FAILED = lit.MAX_FAILED
#: bins of the cumulative streamwise distance for the dispersion exponent, and its bootstrap replicates
DISPERSION_BINS = 8


@dataclass(frozen=True)
class TurbulenceSetup:
    """Sizes: ``n_runs`` runs of ``max_jumps`` jumps per point and setting, ``chunk`` runs per task; the onset
    sweep's ``onset_points`` u* values of ``onset_runs`` runs, ``n_boot`` bootstrap replicates."""
    preset: str
    seed: int
    n_runs: int
    max_jumps: int
    chunk: int
    onset_points: int
    onset_runs: int
    n_boot: int


def _points(setup: TurbulenceSetup, setting: str):
    sizes, stages = lit.sizes_and_stages(Preset(setup.preset))
    points = lit.build_points(sizes, stages, setup.max_jumps)
    return [(p.replace(flow={"turbulence": setting}), caught) for p, caught in points]


def _onset_params(setting: str):
    from salt_core.params import SaltationParams
    return SaltationParams().replace(flow={"turbulence": setting})


def _onset_grid(setup: TurbulenceSetup):
    return sticking.u_star_grid(_onset_params("none"), setup.onset_points)


def _runs_task(setup: TurbulenceSetup, setting: str, i: int, k0: int, k1: int) -> list:
    """Runs k0 <= k < k1 at point i: each its RunSummary (a dict) and its cumulative path after each jump
    (streamwise distance X and lateral shift Z [m]), for the dispersion exponent."""
    from salt_core.ensemble import summarize
    from salt_core.saltation import simulate

    params = _points(setup, setting)[i][0]
    out = []
    for seed in part_seed_sequence(setup.seed, KEY).spawn(setup.n_runs)[k0:k1]:
        run = simulate(params, np.random.default_rng(seed), record_path=False)
        out.append({"summary": asdict(summarize(run, params)),
                    "x": np.cumsum(run.jump("length")).tolist(), "z": np.cumsum(run.jump("lateral_shift")).tolist()})
    return out


def _onset_task(setup: TurbulenceSetup, setting: str, g: int) -> dict:
    seeds = part_seed_sequence(setup.seed, f"{KEY}-onset").spawn(setup.onset_points)
    return sticking.sweep_doc(sticking.sweep_point(_onset_params(setting), float(_onset_grid(setup)[g]),
                                                   setup.onset_runs, seeds[g]))


class TurbulencePart(Part):
    """The 'turbulence' part of the report (see the module docstring)."""
    KEY, TITLE = KEY, TITLE

    def setup(self, preset) -> TurbulenceSetup:
        return TurbulenceSetup(preset=preset.name, seed=preset.seed,
                               n_runs=preset.pick(tiny=6, quick=40, full=400),
                               max_jumps=preset.pick(tiny=15, quick=50, full=150),
                               chunk=preset.pick(tiny=3, quick=10, full=50),
                               onset_points=preset.pick(tiny=4, quick=9, full=13),
                               onset_runs=preset.pick(tiny=6, quick=30, full=150),
                               n_boot=preset.pick(tiny=50, quick=400, full=2000))

    def plan(self, setup: TurbulenceSetup, done) -> list:
        n_points = len(_points(setup, "none"))
        tasks = [Task(f"{s}-p{i:02d}-{k0:04d}", ("runs", setup, s, i, k0, min(k0 + setup.chunk, setup.n_runs)))
                 for s in SETTINGS for i in range(n_points) for k0 in range(0, setup.n_runs, setup.chunk)]
        return tasks + [Task(f"{s}-onset-g{g:02d}", ("onset", setup, s, g))
                        for s in SETTINGS for g in range(setup.onset_points)]

    @staticmethod
    def compute(args):
        kind, *rest = args
        return _runs_task(*rest) if kind == "runs" else _onset_task(*rest)

    def analyse(self, setup: TurbulenceSetup, results, needs) -> Section:
        return _analyse(setup, results)


PART = TurbulencePart()


def run(preset, workdir) -> Section:
    """The part run on its own (as the report runs it without an executor)."""
    from comparisons.protocol import run_part
    return run_part(PART, preset, workdir)


# -- statistics ---------------------------------------------------------------------------------------------------

class _Run(NamedTuple):
    run: object       # salt_core.ensemble.RunSummary
    x: list           # cumulative streamwise distance after each jump [m]
    z: list           # cumulative lateral shift [m]


def _ensembles(setup: TurbulenceSetup, results, setting: str) -> list:
    """Per point: that setting's runs (:class:`_Run`), in run order."""
    from salt_core.ensemble import RunSummary

    return [[_Run(RunSummary(**d["summary"]), d["x"], d["z"])
             for k0 in range(0, setup.n_runs, setup.chunk) for d in results[f"{setting}-p{i:02d}-{k0:04d}"]]
            for i in range(len(_points(setup, setting)))]


def dispersion_exponent(paths, bins: int = DISPERSION_BINS):
    """α of var Z ∝ X^α over the runs' cumulative paths (X, Z after each jump): the least-squares slope of
    ln var(Z) against ln X over equal bins of X (each with at least 2 points), NaN with fewer than 3 bins."""
    from salt_core.analysis import binned_variance

    x = np.concatenate([np.asarray(p[0], dtype=float) for p in paths]) if paths else np.zeros(0)
    z = np.concatenate([np.asarray(p[1], dtype=float) for p in paths]) if paths else np.zeros(0)
    keep = x > 0
    x, z = x[keep], z[keep]
    if len(x) < 6:
        return math.nan
    b = binned_variance(x, z, bins)
    pts = [(math.log(xm), math.log(v)) for xm, v, n in zip(b["x_mean_m"], b["variance_m2"], b["n"])
           if n >= 2 and v > 0]
    if len(pts) < 3:
        return math.nan
    # the least-squares slope written out in a fixed order (a BLAS solve rounds by the CPU's vector set)
    mx = sum(p[0] for p in pts) / len(pts)
    my = sum(p[1] for p in pts) / len(pts)
    return sum((p[0] - mx) * (p[1] - my) for p in pts) / sum((p[0] - mx) ** 2 for p in pts)


def dispersion_interval(paths, rng, n_boot: int, confidence: float = CONFIDENCE):
    """(α, lo, hi): :func:`dispersion_exponent` with a bootstrap interval over the runs (percentile)."""
    alpha = dispersion_exponent(paths)
    if not math.isfinite(alpha):
        return math.nan, math.nan, math.nan
    reps = [dispersion_exponent([paths[j] for j in rng.integers(0, len(paths), len(paths))]) for _ in range(n_boot)]
    reps = np.array([r for r in reps if math.isfinite(r)])
    if len(reps) < 10:
        return alpha, math.nan, math.nan
    q = (1.0 - confidence) / 2.0
    return alpha, float(np.quantile(reps, q)), float(np.quantile(reps, 1.0 - q))


def _fmt_diff(d, lo, hi) -> str:
    return "—" if not math.isfinite(d) else f"{d:+.3g} [{lo:+.3g}, {hi:+.3g}]"


# -- the section --------------------------------------------------------------------------------------------------

def _analyse(setup: TurbulenceSetup, results) -> Section:
    section = Section(key=KEY, title=TITLE)
    points = {s: _points(setup, s) for s in SETTINGS}
    ens = {s: _ensembles(setup, results, s) for s in SETTINGS}
    stats = {s: [lit.point_statistics([d.run for d in docs]) for docs in ens[s]] for s in SETTINGS}
    rng = np.random.default_rng(part_seed_sequence(setup.seed, f"{KEY}-bootstrap"))
    section.tables.append(_ensemble_table(points, ens, stats))
    section.tables.append(_dispersion_table(points, ens, rng, setup.n_boot))
    ratios = {s: lit.relation_ratios(points[s], stats[s]) for s in SETTINGS}
    relation_checks = {s: lit.checks(ratios[s], stats[s], Preset(setup.preset)) for s in SETTINGS}
    section.tables.append(_relation_table(relation_checks))
    onsets, sweeps = _onsets(setup, results, rng)
    section.tables.append(_onset_table(onsets, sweeps))
    section.figures.append(Figure(title="L/d_s, H/d_s and U/u* against transport stage, without and with eddies",
                                  png=_draw(points["none"], stats),
                                  caption=f"Means over the runs that saltate with {CONFIDENCE:.0%} intervals; "
                                          "the same seeds in both settings."))
    section.checks.extend(_checks(stats, ens, onsets))
    _describe(section, setup, points, stats, relation_checks, onsets)
    return section


def _ensemble_table(points, ens, stats) -> Table:
    rows = []
    for i, (p, _) in enumerate(points["none"]):
        row = [p.particle.diameter * 1e3, round(p.transport_stage, 4)]
        for name in lit.QUANTITIES:
            a = [getattr(d.run, name) for d in ens["none"][i] if d.run.saltates]
            b = [getattr(d.run, name) for d in ens["eddies"][i] if d.run.saltates]
            row += [lit.fmt_interval(*stats["none"][i][name][:3]), lit.fmt_interval(*stats["eddies"][i][name][:3]),
                    _fmt_diff(*welch(a, b)[:3])]
        sn, se = stats["none"][i]["sticking_per_entry"], stats["eddies"][i]["sticking_per_entry"]
        k = {s: (sum(d.run.stuck_entries for d in ens[s][i]), sum(d.run.entries for d in ens[s][i]))
             for s in SETTINGS}
        diff = newcombe_interval(*k["eddies"], *k["none"])
        rest = mean_interval([d.run.rest_share for d in ens["eddies"][i]])
        re_ = sum(d.run.reentrainments for d in ens["eddies"][i])
        row += [f"{sn[0]:.3g} / {se[0]:.3g}", _fmt_diff(*diff[:3]), lit.fmt_interval(*rest[:3]), re_]
        rows.append(row)
    cols = ["d_s = d_b [mm]", "T*"]
    for q in lit.QUANTITIES.values():
        cols += [f"{q} none", f"{q} eddies", f"Δ {q} ({CONFIDENCE:.0%} CI)"]
    cols += ["stuck per entry, none / eddies", f"Δ stuck per entry ({CONFIDENCE:.0%} CI)",
             "share of time at rest, eddies", "re-entrainments, eddies (all runs)"]
    return Table(title="The same runs without and with eddies", columns=cols, rows=rows,
                 caption="Means over runs of each run's mean after its start transient (runs that saltate); Δ is "
                         "eddies minus none: Welch's interval for the means, Newcombe's for the shares.")


def _dispersion_table(points, ens, rng, n_boot) -> Table:
    rows = []
    for i, (p, _) in enumerate(points["none"]):
        cells = []
        for s in SETTINGS:
            paths = [(d.x, d.z) for d in ens[s][i] if len(d.x)]
            cells.append(lit.fmt_interval(*dispersion_interval(paths, rng, n_boot)))
        rows.append([p.particle.diameter * 1e3, round(p.transport_stage, 4), *cells])
    return Table(title="Lateral dispersion exponent α (var Z ∝ X^α)",
                 columns=["d_s = d_b [mm]", "T*", f"α none ({CONFIDENCE:.0%} CI)", f"α eddies ({CONFIDENCE:.0%} CI)"],
                 rows=rows, caption=f"Least squares in log-log over {DISPERSION_BINS} bins of the cumulative "
                                    "streamwise distance; bootstrap over runs. α = 1 is a lateral random walk.")


def _relation_table(relation_checks) -> Table:
    rows = []
    for a, b in zip(relation_checks["none"], relation_checks["eddies"]):
        if a.name.startswith("model "):
            rows.append([a.name, a.value, lit_verdict(a), b.value, lit_verdict(b)])
    return Table(title="The literature part's checks of the relations, without and with eddies",
                 columns=["check", "none", "verdict", "eddies", "verdict"], rows=rows,
                 caption=f"Model/relation over the points inside each relation's validity range (tolerance: "
                         f"within a factor {lit.BAND:g}).")


def lit_verdict(check: Check) -> str:
    return VERDICTS[check.passed]


def _onsets(setup: TurbulenceSetup, results, rng):
    sweeps = {s: [sticking.sweep_from(results[f"{s}-onset-g{g:02d}"]) for g in range(setup.onset_points)]
              for s in SETTINGS}
    onsets = {}
    for s in SETTINGS:
        crossing = sticking.crossing(sweeps[s])
        onsets[s] = sticking.sweep_onset(sweeps[s], rng, setup.n_boot) if crossing is not None else None
    return onsets, sweeps


def _onset_table(onsets, sweeps) -> Table:
    u_c = _onset_params("none").critical_shear_velocity
    rows = []
    for s in SETTINGS:
        o = onsets[s]
        rows.append([s, "—" if o is None else f"{o.u50 / u_c:.3g} [{o.lo / u_c:.3g}, {o.hi / u_c:.3g}]",
                     "—" if o is None else f"{o.u50_interp / u_c:.3g} [{o.lo_interp / u_c:.3g}, "
                                           f"{o.hi_interp / u_c:.3g}]",
                     sum(pt.n for pt in sweeps[s]), sum(pt.k for pt in sweeps[s])])
    return Table(title="Sticking onset of the paper's Fig. 4 case (u*_50: per-entry sticking probability 1/2)",
                 columns=["turbulence", f"u*_50 / u*c, logistic ({CONFIDENCE:.0%} CI)",
                          f"u*_50 / u*c, interpolated ({CONFIDENCE:.0%} CI)", "entries", "stuck"],
                 rows=rows, caption="The sticking part's sweep and fit (cluster bootstrap over runs). With eddies, "
                                    "stuck is a rest of flow.stuck_time; without, any rest.")


def _checks(stats, ens, onsets) -> list:
    out = []
    for s in SETTINGS:
        n_failed = sum(st["failed"] for st in stats[s])
        n_runs = sum(st["runs"] for st in stats[s])
        out.append(Check(name=f"runs end without 'failed' status, turbulence {s}",
                         value=f"{n_failed} of {n_runs} runs failed", tolerance=f"< {MAX_FAILED:.0%}",
                         passed=n_failed / n_runs < MAX_FAILED))
    found = [s for s in SETTINGS if onsets[s] is not None]
    out.append(Check(name="the sticking onset is found with and without eddies",
                     value=f"found for: {', '.join(found) or 'neither'}", tolerance="both",
                     passed=len(found) == len(SETTINGS),
                     detail="the sweep's per-entry sticking probability crosses 1/2 in its u* range"))
    return out


def _describe(section, setup, points, stats, relation_checks, onsets) -> None:
    moved = [(a.name, lit_verdict(a), lit_verdict(b)) for a, b in zip(relation_checks["none"],
                                                                     relation_checks["eddies"])
             if a.name.startswith("model ") and a.passed != b.passed]
    u_c = _onset_params("none").critical_shear_velocity

    def onset(o):   # the logistic fit's, else (a fit that did not converge) the interpolated crossing's
        return f"{o.u50 / u_c:.3g} u*c" if math.isfinite(o.u50) else f"{o.u50_interp / u_c:.3g} u*c (interpolated)"
    onset_text = ", ".join(f"{s} {onset(onsets[s])}" for s in SETTINGS if onsets[s] is not None)
    section.summary = (
        f"{len(points['none'])} points of the literature part, {setup.n_runs} runs each without and with eddies "
        f"(the same seeds). Checks of the published relations that change their verdict with eddies: "
        + ("; ".join(f"{n} ({a} → {b})" for n, a, b in moved) if moved else "none")
        + f". Sticking onset u*_50: {onset_text or 'not found'}.")
    section.parameters = {"runs per point and setting": setup.n_runs, "jumps per run": setup.max_jumps,
                          "onset sweep": f"{setup.onset_points} u* values, {setup.onset_runs} runs each",
                          "eddy coefficients": "the defaults of flow.intensity_*, eddy_size, eddy_lifetime, "
                                               "stuck_time (docs/model.md §2.1)",
                          "bootstrap replicates": setup.n_boot, "confidence": CONFIDENCE}
    ss = part_seed_sequence(setup.seed, KEY)
    section.seeds = {"runs": f"SeedSequence(entropy={ss.entropy}); child k of spawn({setup.n_runs}) seeds run k "
                             "at every point in both settings",
                     "onset": f"the stream of '{KEY}-onset', child g seeds the runs at u* value g"}


def _draw(points, stats) -> bytes:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 3, figsize=(11, 3.4))
    sizes = sorted({p.particle.diameter for p, _ in points})
    for ax, (name, label) in zip(axes, lit.QUANTITIES.items()):
        for d, colour in zip(sizes, ("C0", "C1", "C2", "C3")):
            idx = [i for i, (p, _) in enumerate(points) if p.particle.diameter == d]
            x = [points[i][0].transport_stage for i in idx]
            for s, style in zip(SETTINGS, ("o-", "s--")):
                m = [stats[s][i][name][0] for i in idx]
                err = [[m[j] - stats[s][i][name][1] for j, i in enumerate(idx)],
                       [stats[s][i][name][2] - m[j] for j, i in enumerate(idx)]]
                ax.errorbar(x, m, yerr=np.nan_to_num(err), fmt=style, color=colour, ms=3, capsize=2,
                            label=f"{d * 1e3:g} mm, {s}")
        ax.set_xlabel("T* = u*/u*c")
        ax.set_ylabel(label)
    axes[-1].legend(fontsize=6, loc="center left", bbox_to_anchor=(1.01, 0.5), frameon=False)
    fig.tight_layout()
    return figure_png(fig)
