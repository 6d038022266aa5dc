"""Ensemble statistics of the saltation model against published relations for saltation in water.

The model (salt_core, defaults of the paper's Fig. 4 except the grain size) is run for sand and gravel with
``d_s = d_b`` over a range of transport stages ``T* = u*/u*c`` (u*c from the model's Shields curve). Each point is
an ensemble of independent runs (one child of ``preset.seed_sequence(KEY)`` per run, the same child for the same run
index at every point); each run contributes the means of its jumps after the start transient, and the confidence
intervals are Student-t intervals over these run means (:func:`salt_core.analysis.mean_ci`), since jumps of one
run are correlated. Only runs that saltate (jumps recorded after the transient) contribute.

The published relations are data: :data:`RELATIONS` holds each formula with its citation, variables, threshold
convention, the validity range applied here and what it was checked against. Relations that were considered but
whose coefficients could not be checked against a reachable source are listed in :data:`LEFT_OUT` with the reason;
they are not drawn.

The runs are the part's tasks: chunks of runs at one point, each a :class:`salt_core.ensemble.RunSummary`.
"""

from __future__ import annotations

import dataclasses
import math
import warnings
from dataclasses import dataclass
from typing import Callable

import numpy as np

from comparisons.protocol import Part, gathered_runs, run_chunk, run_chunk_tasks
from comparisons.sections import Check, Figure, Preset, Section, Table, Timer, figure_png
from comparisons.stats import CONFIDENCE, mean_interval, wilson_interval
from salt_core.ensemble import DISCARD_JUMPS, RunSummary

KEY = "literature"
TITLE = "Ensemble statistics against published experiments"

BAND = 2.0              # the check: every in-range model point within a factor BAND of each relation
MAX_FAILED = 0.05       # largest fraction of runs allowed to end 'failed'
QUANTITIES = {"length": "L/d_s", "height": "H/d_s", "velocity": "U/u*"}


# -- the physical conditions a relation is evaluated at --------------------------------------------------------------

@dataclass(frozen=True)
class Conditions:
    """One grain in one flow, in the variables the relations use (SI units).

    ``u_star_c`` is the model's critical shear velocity (its Shields curve); relations with their own threshold
    convention compute it themselves. ``w_s`` is the settling velocity of the model's drag law.
    """
    d: float            # grain diameter [m]
    s: float            # density ratio rho_s/rho_f [-]
    g: float            # gravity [m/s^2]
    nu: float           # kinematic viscosity [m^2/s]
    u_star: float       # shear velocity [m/s]
    u_star_c: float     # critical shear velocity of the model's Shields curve [m/s]
    w_s: float          # settling velocity [m/s]

    @classmethod
    def from_params(cls, params) -> "Conditions":
        """The conditions of a :class:`salt_core.params.SaltationParams` (grain = the saltating sphere)."""
        return cls(d=params.particle.diameter, s=params.density_ratio, g=params.flow.gravity,
                   nu=params.fluid.kinematic_viscosity, u_star=params.flow.u_star,
                   u_star_c=params.critical_shear_velocity, w_s=params.settling_velocity)

    def with_u_star(self, u_star: float) -> "Conditions":
        return dataclasses.replace(self, u_star=float(u_star))

    @property
    def shields(self) -> float:
        """theta = u*^2 / ((s-1) g d)."""
        return self.u_star**2 / ((self.s - 1.0) * self.g * self.d)

    @property
    def d_star(self) -> float:
        """D* = d ((s-1) g / nu^2)^(1/3)."""
        return self.d * ((self.s - 1.0) * self.g / self.nu**2) ** (1.0 / 3.0)

    @property
    def stage(self) -> float:
        """T* = u*/u*c with the model's threshold."""
        return self.u_star / self.u_star_c

    @property
    def excess_stage(self) -> float:
        """(u*^2 - u*c^2)/u*c^2 with the model's threshold."""
        return self.stage**2 - 1.0


# -- the relations ---------------------------------------------------------------------------------------------------

def van_rijn_critical_shields(d_star: float) -> float:
    """Critical Shields number of van Rijn (1984, eq. 2; his fit to the Shields curve), piecewise in D*."""
    if d_star <= 4.0:
        return 0.24 / d_star
    if d_star <= 10.0:
        return 0.14 * d_star**-0.64
    if d_star <= 20.0:
        return 0.04 * d_star**-0.10
    if d_star <= 150.0:
        return 0.013 * d_star**0.29
    return 0.055


def van_rijn_stage(c: Conditions) -> float:
    """van Rijn's T = (u*^2 - u*cr^2)/u*cr^2 = theta/theta_cr - 1, u*' = u* for a bed of spheres without bed forms."""
    return c.shields / van_rijn_critical_shields(c.d_star) - 1.0


SKLAR_DIETRICH_CRITICAL_SHIELDS = 0.03


def sklar_dietrich_excess(c: Conditions) -> float:
    """tau*/tau*c - 1 with tau*c = 0.03."""
    return c.shields / SKLAR_DIETRICH_CRITICAL_SHIELDS - 1.0


def _positive_power(x: float, coefficient: float, exponent: float) -> float:
    """coefficient * x**exponent for x > 0, NaN at and below the threshold (no transport)."""
    return coefficient * x**exponent if x > 0.0 else math.nan


def _van_rijn_height(c):
    return _positive_power(van_rijn_stage(c), 0.3 * c.d_star**0.7, 0.5)


def _sklar_dietrich_length(c):
    return _positive_power(sklar_dietrich_excess(c), 8.0, 0.88)


def _sklar_dietrich_height(c):
    return _positive_power(sklar_dietrich_excess(c), 1.44, 0.50)


def _sklar_dietrich_velocity(c):
    # U/sqrt(R g d) = 1.56 (...)^0.56, returned as U/u*
    return _positive_power(sklar_dietrich_excess(c), 1.56, 0.56) * math.sqrt((c.s - 1.0) * c.g * c.d) / c.u_star


def _fernandez_luque_velocity(c):
    # U = 11.5 (u* - 0.7 u*c), returned as U/u*
    return 11.5 * (1.0 - 0.7 * c.u_star_c / c.u_star) if c.u_star > 0.7 * c.u_star_c else math.nan


VAN_RIJN_D_RANGE = (0.2e-3, 2.0e-3)     # [m]
SUSPENSION_LIMIT = 0.5                   # u*/w_s above which the Sklar-Dietrich length is not used (see its note)
FERNANDEZ_LUQUE_MAX_SHIELDS = 0.1


@dataclass(frozen=True)
class Relation:
    """A published relation for one quantity, as data: formula text, citation, conventions and validity.

    ``value(c)`` is the relation's prediction in the panel's units (L/d, H/d or U/u*; NaN below its threshold);
    ``applies(c)`` is True inside the validity range applied here (``validity`` says it in words).
    """
    key: str
    quantity: str               # a key of QUANTITIES
    label: str                  # short name for legends
    formula: str
    variables: str
    threshold: str              # which critical condition the relation is evaluated with
    validity: str               # the validity range applied here, in words
    citation: str
    checked: str                # what the formula and its coefficients were checked against
    value: Callable[[Conditions], float]
    applies: Callable[[Conditions], bool]

    def evaluate(self, c: Conditions) -> float:
        """The prediction where the relation applies, NaN elsewhere."""
        return self.value(c) if self.applies(c) else math.nan


VAN_RIJN_1984 = ("van Rijn, L. C. (1984). Sediment transport, Part I: Bed load transport. J. Hydraul. Eng. "
                 "110(10), 1431-1456, doi:10.1061/(ASCE)0733-9429(1984)110:10(1431).")
SKLAR_DIETRICH_2004 = ("Sklar, L. S. & Dietrich, W. E. (2004). A mechanistic model for river incision into bedrock "
                       "by saltating bed load. Water Resour. Res. 40, W06301, doi:10.1029/2003WR002496.")
FERNANDEZ_LUQUE_1976 = ("Fernandez Luque, R. & van Beek, R. (1976). Erosion and transport of bed-load sediment. "
                        "J. Hydraul. Res. 14(2), 127-144, doi:10.1080/00221687609499677.")
_SD_VARIABLES = ("tau* = u*^2/((s-1) g d), tau*c = 0.03; fitted to a compilation of flume measurements of "
                 "saltation in water (sand to gravel)")
_SD_CHECKED = ("coefficients and exponents (8.0, 0.88; 1.44, 0.50; 1.56, 0.56) as implemented in public codes "
               "that apply Sklar & Dietrich (2004) (e.g. lizzytrower/giantooids; a 'Sklar-Dietrich' script with "
               "all three); tau*c = 0.03 as used there")

RELATIONS: tuple[Relation, ...] = (
    Relation(
        key="vanrijn1984_H", quantity="height", label="van Rijn (1984)",
        formula="H/d = 0.3 D*^0.7 T^0.5",
        variables="D* = d((s-1)g/nu^2)^(1/3); T = (u*^2 - u*cr^2)/u*cr^2 (grain shear velocity u*' = u*); "
                  "fitted to van Rijn's numerical saltation computations",
        threshold="u*cr from van Rijn's Shields curve theta_cr(D*) (piecewise, his eq. 2)",
        validity=f"sand, {VAN_RIJN_D_RANGE[0] * 1e3:g} mm <= d <= {VAN_RIJN_D_RANGE[1] * 1e3:g} mm; T > 0",
        citation=VAN_RIJN_1984,
        checked="formula and T as the bed-layer thickness of TELEMAC-GAIA (0.3 D*^0.7 ((tau-tau_c)/tau_c)^0.5 d) "
                "and a CFD bed-load module citing the van Rijn (1984) saltation height; theta_cr(D*) as in "
                "Delft3D's shld(); the d range from van Rijn (1984), not re-checked",
        value=_van_rijn_height,
        applies=lambda c: VAN_RIJN_D_RANGE[0] <= c.d <= VAN_RIJN_D_RANGE[1] and van_rijn_stage(c) > 0.0),
    Relation(
        key="sklardietrich2004_L", quantity="length", label="Sklar & Dietrich (2004)",
        formula="L/d = 8.0 (tau*/tau*c - 1)^0.88",
        variables=_SD_VARIABLES, threshold="tau*c = 0.03 (fixed)",
        validity=f"tau*/tau*c > 1; u*/w_s <= {SUSPENSION_LIMIT:g}",
        citation=SKLAR_DIETRICH_2004,
        checked=_SD_CHECKED + ". The paper's length relation may carry a suspension factor "
                "[1-(u*/w_s)^2]^(-1/2) that could not be checked: it is left out and the relation is used only "
                f"where u*/w_s <= {SUSPENSION_LIMIT:g} (that factor would be <= 1.155 there)",
        value=_sklar_dietrich_length,
        applies=lambda c: sklar_dietrich_excess(c) > 0.0 and c.u_star / c.w_s <= SUSPENSION_LIMIT),
    Relation(
        key="sklardietrich2004_H", quantity="height", label="Sklar & Dietrich (2004)",
        formula="H/d = 1.44 (tau*/tau*c - 1)^0.50",
        variables=_SD_VARIABLES, threshold="tau*c = 0.03 (fixed)", validity="tau*/tau*c > 1",
        citation=SKLAR_DIETRICH_2004, checked=_SD_CHECKED,
        value=_sklar_dietrich_height, applies=lambda c: sklar_dietrich_excess(c) > 0.0),
    Relation(
        key="sklardietrich2004_U", quantity="velocity", label="Sklar & Dietrich (2004)",
        formula="U/sqrt((s-1) g d) = 1.56 (tau*/tau*c - 1)^0.56",
        variables=_SD_VARIABLES, threshold="tau*c = 0.03 (fixed)", validity="tau*/tau*c > 1",
        citation=SKLAR_DIETRICH_2004, checked=_SD_CHECKED,
        value=_sklar_dietrich_velocity, applies=lambda c: sklar_dietrich_excess(c) > 0.0),
    Relation(
        key="fernandezluque1976_U", quantity="velocity", label="Fernandez Luque & van Beek (1976)",
        formula="U = 11.5 (u* - 0.7 u*c)",
        variables="U mean velocity of moving bed-load grains on a loose bed (flume experiments)",
        threshold="u*c of the model's Shields curve (the experiments used their measured threshold)",
        validity=f"u* > 0.7 u*c; theta <= {FERNANDEZ_LUQUE_MAX_SHIELDS:g} (range of the experiments)",
        citation=FERNANDEZ_LUQUE_1976,
        checked="formula, 11.5 and 0.7 as quoted by Di Cristo et al. (2016), J. Hydraul. Eng., "
                "doi:10.1061/(ASCE)HY.1943-7900.0001024, which also gives theta <= 0.1 as the experiments' range",
        value=_fernandez_luque_velocity,
        applies=lambda c: c.u_star > 0.7 * c.u_star_c and c.shields <= FERNANDEZ_LUQUE_MAX_SHIELDS),
)

#: relations considered and not drawn, with the reason
LEFT_OUT: tuple[tuple[str, str], ...] = (
    ("van Rijn (1984): saltation length L/d = 3 D*^0.6 T^0.9 and particle velocity U/sqrt((s-1)gd) = 1.5 T^0.6",
     "no reachable source to check the coefficients against"),
    ("Sekine & Kikkawa (1992), J. Hydraul. Eng. 118(4): mean saltation velocity",
     "found only in a secondary source, whose normalisation (U/sqrt(g d (s-1)) against u*/w_s) could not be "
     "confirmed"),
    ("Lee & Hsu (1994), J. Hydraul. Eng. 120(7); Lee et al. (2000); Nino, Garcia & Ayala (1994), Water Resour. "
     "Res. 30(6); Hu & Hui (1996), J. Hydraul. Eng. 122(5); Abbott & Francis (1977), Phil. Trans. R. Soc. A 284",
     "no reachable source to check the formulas and coefficients against"),
)


# -- ensemble runs (shared with comparisons.beds) --------------------------------------------------------------------

def point_statistics(runs: list[RunSummary], confidence: float = CONFIDENCE) -> dict:
    """Statistics of one ensemble: run-mean intervals of each quantity over the runs that saltate, run counts."""
    saltating = [r for r in runs if r.saltates]
    stats = {name: mean_interval([getattr(r, name) for r in saltating], confidence) for name in QUANTITIES}
    stats["collisions_per_entry"] = mean_interval([r.collisions_per_entry for r in runs if r.entries], confidence)
    entries = sum(r.entries for r in runs)
    stats["sticking_per_entry"] = (*wilson_interval(sum(r.stuck_entries for r in runs), entries, confidence),
                                   entries)
    stats["runs"] = len(runs)
    stats["saltating"] = len(saltating)
    stats["failed"] = sum(r.status == "failed" for r in runs)
    stats["kept_jumps"] = sum(r.kept for r in runs)
    stats["jumps"] = sum(r.jumps for r in runs)
    return stats


def fmt_interval(mean: float, lo: float, hi: float) -> str:
    """'m [lo, hi]' to 3 significant digits (a dash for a missing value)."""
    if not math.isfinite(mean):
        return "—"
    if not (math.isfinite(lo) and math.isfinite(hi)):
        return f"{mean:.3g}"
    return f"{mean:.3g} [{lo:.3g}, {hi:.3g}]"


# -- this part --------------------------------------------------------------------------------------------------------

def sizes_and_stages(preset):
    """The literature points of ``preset``: grain sizes d [m] (d_s = d_b) and transport stages u*/u*c."""
    sizes = preset.pick(tiny=(1e-3,), quick=(0.5e-3, 1e-3, 5e-3), full=(0.5e-3, 1e-3, 2e-3, 5e-3))
    stages = preset.pick(tiny=(1.5, 2.5), quick=(1.25, 1.5, 2.0, 2.5, 3.0),
                         full=(1.2, 1.35, 1.5, 1.75, 2.0, 2.5, 3.0, 3.5))
    return sizes, stages


def build_points(sizes, stages, max_jumps: int):
    """Parameter sets (d_s = d_b = d, u* = T* u*c) and the warnings their construction raised, per point."""
    from salt_core.params import SaltationParams
    points = []
    for d in sizes:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            grain = SaltationParams().replace(particle={"diameter": d}, bed={"diameter": d},
                                              numerics={"max_jumps": max_jumps})
        for stage in stages:
            with warnings.catch_warnings(record=True) as caught:
                warnings.simplefilter("always")
                p = grain.replace(flow={"u_star": stage * grain.critical_shear_velocity})
            points.append((p, [str(w.message) for w in caught]))
    return points


def _relation_table() -> Table:
    rows = [[r.label, QUANTITIES[r.quantity], r.formula, r.variables, r.threshold, r.validity, r.citation,
             r.checked] for r in RELATIONS]
    rows += [[name, "—", "not drawn", "—", "—", "—", "—", f"left out: {why}"] for name, why in LEFT_OUT]
    return Table(title="Published relations for saltation in water",
                 columns=["relation", "quantity", "formula", "variables", "threshold", "validity (applied)",
                          "citation", "checked against"],
                 rows=rows,
                 caption="Each relation is drawn only inside its validity range. Definitions of H differ between "
                         "sources (particle bottom or centre, reference level) by up to about 0.5 d.")


def _draw_panels(points, stats, sizes, stages):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.lines import Line2D
    colours = dict(zip(sizes, plt.rcParams["axes.prop_cycle"].by_key()["color"]))
    styles = {"vanrijn1984": "--", "sklardietrich2004": "-", "fernandezluque1976": ":"}
    fig, axes = plt.subplots(1, 3, figsize=(14, 4.3))
    grid = np.linspace(1.0, 1.05 * max(stages), 160)
    for ax, (name, label) in zip(axes, QUANTITIES.items()):
        for d in sizes:
            idx = [i for i, (p, _) in enumerate(points) if p.particle.diameter == d]
            x = [points[i][0].transport_stage for i in idx]
            m = np.array([stats[i][name][0] for i in idx])
            lo = np.array([stats[i][name][1] for i in idx])
            hi = np.array([stats[i][name][2] for i in idx])
            ax.errorbar(x, m, yerr=[np.nan_to_num(m - lo), np.nan_to_num(hi - m)], fmt="o", ms=5, capsize=3,
                        color=colours[d])
            base = Conditions.from_params(points[idx[0]][0])
            for rel in RELATIONS:
                if rel.quantity != name:
                    continue
                ys = [rel.evaluate(base.with_u_star(t * base.u_star_c)) for t in grid]
                ax.plot(grid, ys, styles[rel.key.split("_")[0]], color=colours[d], lw=1.4)
        ax.set_xlabel("transport stage T* = u*/u*c")
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
        top = ax.secondary_xaxis("top", functions=(lambda t: t**2 - 1.0,
                                                   lambda x: np.sqrt(np.maximum(x + 1.0, 0.0))))
        top.set_xlabel("(u*^2 - u*c^2)/u*c^2", fontsize=8)
    handles = [Line2D([], [], color=colours[d], marker="o", ls="none", label=f"model, d = {d * 1e3:g} mm")
               for d in sizes]
    seen = {}
    for rel in RELATIONS:
        seen.setdefault(rel.key.split("_")[0], rel.label)
    handles += [Line2D([], [], color="0.3", ls=styles[k], label=v) for k, v in seen.items()]
    fig.legend(handles=handles, loc="lower center", ncol=len(handles), fontsize=8, frameon=False)
    fig.tight_layout(rect=(0, 0.08, 1, 1))
    return figure_png(fig)


def _draw_ratios(ratio_rows, sizes):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import matplotlib.ticker
    colours = dict(zip(sizes, plt.rcParams["axes.prop_cycle"].by_key()["color"]))
    markers = {r.key: m for r, m in zip(RELATIONS, "osD^v<>")}
    fig, ax = plt.subplots(figsize=(8, 4.3))
    ax.axhspan(1.0 / BAND, BAND, color="0.9", zorder=0, label=f"factor {BAND:g} band")
    for row in ratio_rows:
        if row["in_range"] and math.isfinite(row["ratio"]):
            ax.plot(row["stage"], row["ratio"], markers[row["relation"].key], color=colours[row["d"]], ms=6,
                    mfc="none")
    for rel in RELATIONS:
        ax.plot([], [], markers[rel.key], color="0.3", mfc="none", ls="none",
                label=f"{rel.label}: {QUANTITIES[rel.quantity]}")
    for d in sizes:
        ax.plot([], [], "s", color=colours[d], ls="none", label=f"d = {d * 1e3:g} mm")
    ax.set_yscale("log")
    ticks = [0.25, 0.5, 1.0, 2.0, 4.0]
    ax.set_yticks(ticks, [f"{t:g}" for t in ticks])
    ax.yaxis.set_minor_formatter(matplotlib.ticker.NullFormatter())
    ax.axhline(1.0, color="0.4", lw=0.8)
    ax.set_xlabel("transport stage T* = u*/u*c")
    ax.set_ylabel("model / relation")
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=7, loc="center left", bbox_to_anchor=(1.01, 0.5), frameon=False)
    fig.tight_layout()
    return figure_png(fig)


@dataclass(frozen=True)
class LiteratureSetup:
    """The part's sizes: ``n_runs`` runs of ``max_jumps`` jumps at each point of the preset's grain sizes and
    stages, ``chunk`` runs per task; the report's preset name, seed and processes."""
    preset: str
    seed: int
    processes: int
    n_runs: int
    max_jumps: int
    chunk: int


class LiteraturePart(Part):
    """The 'literature' part of the report (see the module docstring)."""
    KEY, TITLE = KEY, TITLE

    def setup(self, preset) -> LiteratureSetup:
        return LiteratureSetup(preset=preset.name, seed=preset.seed, processes=preset.processes,
                               n_runs=preset.pick(tiny=6, quick=150, full=600),
                               max_jumps=preset.pick(tiny=15, quick=50, full=150),
                               chunk=preset.pick(tiny=3, quick=25, full=50))

    def plan(self, setup: LiteratureSetup, done) -> list:
        return run_chunk_tasks(len(_points(setup)), setup.n_runs, setup.chunk, lambda i, k0, k1: (setup, i, k0, k1))

    @staticmethod
    def compute(args) -> list:
        """The RunSummaries (as dicts) of runs k0 <= k < k1 at point i."""
        setup, i, k0, k1 = args
        return run_chunk(_points(setup)[i][0], setup.seed, KEY, setup.n_runs, k0, k1)

    def analyse(self, setup: LiteratureSetup, results, needs) -> Section:
        points = _points(setup)
        ensembles = gathered_runs(results, len(points), setup.n_runs, setup.chunk)
        return _analyse(Section(key=KEY, title=TITLE), Preset(setup.preset, seed=setup.seed,
                                                              processes=setup.processes),
                        setup, points, ensembles)


PART = LiteraturePart()


def run(preset, workdir) -> Section:
    """The part run on its own (as the report runs it without an executor)."""
    from comparisons.protocol import run_part
    return run_part(PART, preset, workdir)


def _points(setup: LiteratureSetup):
    sizes, stages = sizes_and_stages(Preset(setup.preset))
    return build_points(sizes, stages, setup.max_jumps)


def _analyse(section, preset, setup: LiteratureSetup, points, ensembles) -> Section:
    sizes, stages = sizes_and_stages(preset)
    n_runs, max_jumps = setup.n_runs, setup.max_jumps
    stats = [point_statistics(runs) for runs in ensembles]

    with Timer(section.timings, "statistics and figures"):
        point_rows = []
        for (p, caught), st in zip(points, stats):
            c = Conditions.from_params(p)
            point_rows.append([p.particle.diameter * 1e3, round(c.stage, 4), round(c.excess_stage, 4), c.u_star,
                               round(c.shields, 5), round(p.roughness_reynolds, 1), st["runs"], st["saltating"],
                               st["failed"], st["kept_jumps"],
                               *[fmt_interval(*st[name][:3]) for name in QUANTITIES],
                               "; ".join(m.split(":")[0] for m in caught) if caught else "—"])
        ratio_rows = relation_ratios(points, stats)
        section.figures.append(Figure(
            title="L/d_s, H/d_s and U/u* against transport stage: model and published relations",
            png=_draw_panels(points, stats, sizes, stages),
            caption=f"Points: model ensemble means over the runs that saltate, with {CONFIDENCE:.0%} intervals "
                    f"of the mean over runs (each run: mean of its jumps after the first {DISCARD_JUMPS}). Curves: "
                    "relations in the colour of the grain size, drawn only inside their validity range."))
        section.figures.append(Figure(
            title="Model / relation at every point inside a relation's validity range",
            png=_draw_ratios(ratio_rows, sizes),
            caption=f"The grey band is the factor-{BAND:g} tolerance of the checks."))

    section.tables.append(_relation_table())
    section.tables.append(Table(
        title="Model ensembles",
        columns=["d_s = d_b [mm]", "T* = u*/u*c", "(u*^2-u*c^2)/u*c^2", "u* [m/s]", "theta", "k_s+", "runs",
                 "saltating runs", "failed runs", "jumps used", f"L/d_s ({CONFIDENCE:.0%} CI)",
                 f"H/d_s ({CONFIDENCE:.0%} CI)", f"U/u* ({CONFIDENCE:.0%} CI)", "warnings"],
        rows=point_rows,
        caption=f"u*c from the {points[0][0].flow.shields_curve} Shields curve; other parameters at the paper's "
                "Fig. 4 defaults. k_s+ < 70 means the rough-wall log law is outside its range (the model warns)."))
    section.tables.append(Table(
        title="Model / relation per point",
        columns=["d_s [mm]", "T*", "relation", "quantity", "model", "relation value", "model / relation",
                 "in validity range", f"within factor {BAND:g}"],
        rows=[[r["d"] * 1e3, round(r["stage"], 4), r["relation"].label, QUANTITIES[r["relation"].quantity],
               r["model"], r["predicted"], r["ratio"], "yes" if r["in_range"] else "no",
               ("yes" if 1.0 / BAND <= r["ratio"] <= BAND else "no") if r["in_range"] and math.isfinite(r["ratio"])
               else "—"] for r in ratio_rows]))

    section.checks.extend(checks(ratio_rows, stats, preset))
    n_jumps = sum(st["kept_jumps"] for st in stats)
    in_band = [r for r in ratio_rows if r["in_range"] and math.isfinite(r["ratio"])]
    n_ok = sum(1.0 / BAND <= r["ratio"] <= BAND for r in in_band)
    worst = max(in_band, key=lambda r: abs(math.log(r["ratio"])), default=None)
    section.summary = (
        f"{len(points)} model points (d_s = d_b in {', '.join(f'{d * 1e3:g}' for d in sizes)} mm, T* = "
        f"{', '.join(f'{t:g}' for t in stages)}), {n_runs} independent runs each, {n_jumps} jumps after the start "
        f"transient in all, against {len(RELATIONS)} published relations from "
        f"{len({r.citation for r in RELATIONS})} publications ({len(LEFT_OUT)} further groups of relations were "
        f"considered and left out because their coefficients could not be checked). {n_ok} of {len(in_band)} "
        f"model/relation ratios inside the relations' validity ranges lie within a factor {BAND:g}"
        + (f"; the largest deviation is {worst['ratio']:.2f} ({worst['relation'].label}, "
           f"{QUANTITIES[worst['relation'].quantity]}, d = {worst['d'] * 1e3:g} mm, T* = {worst['stage']:.3g})."
           if worst else "."))
    section.parameters = {
        "grain sizes d_s = d_b [mm]": ", ".join(f"{d * 1e3:g}" for d in sizes),
        "transport stages T* = u*/u*c": ", ".join(f"{t:g}" for t in stages),
        "runs per point": n_runs, "jumps per run (numerics.max_jumps)": max_jumps,
        "jumps discarded per run (start transient)": DISCARD_JUMPS, "confidence": CONFIDENCE,
        "tolerance band (factor)": BAND, "Shields curve": points[0][0].flow.shields_curve,
        "restitution e": points[0][0].contact.restitution, "friction mu": points[0][0].contact.friction,
        "sigma/d_b": round(points[0][0].bed.sigma_rel, 6), "bed": points[0][0].bed.kind,
        "processes": preset.processes}
    ss = preset.seed_sequence(KEY)
    section.seeds = {"runs": f"SeedSequence(entropy={ss.entropy}); child k of spawn({n_runs}) seeds run k at "
                             "every point"}
    return section


def relation_ratios(points, stats) -> list[dict]:
    """Model / relation at every point and relation: dicts of ``d`` [m], ``stage``, ``relation``, ``model``,
    ``predicted``, ``ratio`` and ``in_range`` (``points`` as :func:`build_points`, ``stats`` as
    :func:`point_statistics`)."""
    rows = []
    for (p, _), st in zip(points, stats):
        c = Conditions.from_params(p)
        for rel in RELATIONS:
            model = st[rel.quantity][0]
            predicted = rel.value(c)
            ratio = model / predicted if (math.isfinite(predicted) and predicted > 0) else math.nan
            rows.append(dict(d=p.particle.diameter, stage=c.stage, relation=rel, model=model, predicted=predicted,
                             ratio=ratio, in_range=rel.applies(c)))
    return rows


def checks(ratio_rows, stats, preset) -> list[Check]:
    """The part's checks: each relation within the band at its in-range points, coverage, run counts, failures.

    ``ratio_rows`` are dicts with ``d`` [m], ``stage``, ``relation``, ``model``, ``predicted``, ``ratio`` and
    ``in_range``; ``stats`` are :func:`point_statistics` results.
    """
    out = []
    for rel in RELATIONS:
        rows = [r for r in ratio_rows if r["relation"] is rel and r["in_range"] and math.isfinite(r["ratio"])]
        if not rows:
            continue
        ratios = [r["ratio"] for r in rows]
        worst = max(rows, key=lambda r: abs(math.log(r["ratio"])))
        out.append(Check(
            name=f"model {QUANTITIES[rel.quantity]} within a factor {BAND:g} of {rel.label}",
            value=f"model/relation in [{min(ratios):.4g}, {max(ratios):.4g}] over {len(rows)} points",
            tolerance=f"{1 / BAND:g} <= model/relation <= {BAND:g} at every point in the validity range",
            passed=all(1.0 / BAND <= x <= BAND for x in ratios),
            detail=f"worst: {worst['ratio']:.4g} at d = {worst['d'] * 1e3:g} mm, T* = {worst['stage']:.3g}"))
    covered = {r["relation"].key for r in ratio_rows if r["in_range"] and math.isfinite(r["ratio"])}
    missing = [rel.label + " " + QUANTITIES[rel.quantity] for rel in RELATIONS if rel.key not in covered]
    out.append(Check(
        name="every relation is compared at some model point inside its validity range",
        value=f"{len(covered)} of {len(RELATIONS)} relations compared",
        tolerance="all relations", passed=not missing,
        detail=("not compared: " + ", ".join(missing)) if missing else ""))
    min_saltating = preset.pick(tiny=3, quick=20, full=50)
    fewest = min(stats, key=lambda st: st["saltating"])
    out.append(Check(
        name="every point has enough saltating runs for its confidence interval",
        value=f"fewest saltating runs at a point: {fewest['saltating']} of {fewest['runs']}",
        tolerance=f">= {min_saltating} runs", passed=fewest["saltating"] >= min_saltating))
    n_failed = sum(st["failed"] for st in stats)
    n_runs = sum(st["runs"] for st in stats)
    out.append(Check(
        name="runs end without 'failed' status",
        value=f"{n_failed} of {n_runs} runs failed ({n_failed / n_runs:.1%})",
        tolerance=f"< {MAX_FAILED:.0%}", passed=n_failed / n_runs < MAX_FAILED))
    return out
