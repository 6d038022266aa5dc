"""Bed model and sensitivity: the paper's hexagonal bed against Sekine & Kikkawa's cubic bed, and one-at-a-time
sensitivity of the saltation statistics to the log-law origin, the restitution, the friction, the bed packing and
the Basset history force (off/on).

All runs are the paper's grain (d_s = d_b = 5 mm, defaults of its Fig. 4) at one flow near the threshold, where the
particle both saltates and, now and then, sticks (``T* = u*/u*c = STAGE``). Run ``k`` of every condition uses child
``k`` of ``preset.seed_sequence(KEY)``: the hexagonal and cubic beds and every sensitivity level see the same seeds
and the same flow. Outputs per condition (see :class:`salt_core.ensemble.RunSummary`): L/d_s, H/d_s, U/u*
(means of each run's jumps after the start transient, Student-t intervals over runs), collisions per bed entry
(interval over runs) and sticking per bed entry (Wilson interval over all entries).

The hexagonal-cubic differences are reported with Welch's t-test (Fisher's exact test for sticking); they are
findings, not pass criteria. The checks are what must hold whatever the findings: no failed runs, bitwise
reproducibility, and the expected direction of three responses.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from comparisons.literature import MAX_FAILED, fmt_interval, point_statistics
from salt_core.ensemble import DISCARD_JUMPS, RunSummary
from comparisons.protocol import Part, Task, gathered_runs, run_chunk, run_chunk_tasks
from comparisons.sections import Check, Figure, Section, Table, Timer, figure_png, part_seed_sequence
from comparisons.stats import CONFIDENCE, mean_interval, welch

KEY = "beds"
TITLE = "Bed model and sensitivity"

STAGE = 1.2             # transport stage of all runs: saltation with occasional sticking (5 mm grain)
ALPHA = 0.05            # one-sided significance of the expected-direction checks
OUTPUTS = {"length": "L/d_s", "height": "H/d_s", "velocity": "U/u*", "collisions_per_entry": "collisions per entry",
           "sticking_per_entry": "sticking per entry"}
#: one-at-a-time sensitivity: (label, section, field, low, high); the base is the paper's default
SENSITIVITY = (
    ("log-law origin y_ref/d_b", "flow", "y_ref_rel", 0.0, 0.5),
    ("restitution e", "contact", "restitution", 0.5, 0.8),
    ("friction mu", "contact", "friction", 0.05, 0.2),
    ("packing sigma/d_b", "bed", "sigma_rel", 0.2, 0.45),
    ("Basset history force", "forces", "basset", False, True),
)


def _level(value) -> str:
    """A sensitivity level as text: off/on for a switch, else the number."""
    return ("on" if value else "off") if isinstance(value, bool) else f"{value:g}"


def base_params(max_jumps: int):
    """The paper's Fig. 4 grain and bed at u* = STAGE u*c."""
    from salt_core.params import SaltationParams
    p = SaltationParams().replace(numerics={"max_jumps": max_jumps})
    return p.replace(flow={"u_star": STAGE * p.critical_shear_velocity})


def conditions(max_jumps: int) -> list[tuple[str, str, object]]:
    """(label, level text, params): hexagonal base, cubic, then the low and high level of each sensitivity."""
    base = base_params(max_jumps)
    out = [("hexagonal bed (base)", "—", base), ("cubic bed", "—", base.replace(bed={"kind": "cubic"}))]
    for label, section, name, low, high in SENSITIVITY:
        for level in (low, high):
            out.append((label, _level(level), base.replace(**{section: {name: level}})))
    return out


def _per_run(runs, name):
    """The per-run values a difference test uses: jump quantities of the saltating runs, collisions per entry."""
    if name == "collisions_per_entry":
        return np.array([r.collisions_per_entry for r in runs if r.entries])
    return np.array([getattr(r, name) for r in runs if r.saltates])


def sticking_test(runs_a, runs_b, alternative: str = "two-sided"):
    """Fisher's exact test of sticking per entry, b against a: (p_b - p_a, p-value)."""
    from scipy.stats import fisher_exact
    ka, na = sum(r.stuck_entries for r in runs_a), sum(r.entries for r in runs_a)
    kb, nb = sum(r.stuck_entries for r in runs_b), sum(r.entries for r in runs_b)
    if na == 0 or nb == 0:
        return math.nan, math.nan
    # rows (b, a): alternative 'greater' tests p_b > p_a
    _, p = fisher_exact([[kb, nb - kb], [ka, na - ka]], alternative=alternative)
    return kb / nb - ka / na, float(p)


def same_runs(a, b) -> bool:
    """True when two lists of RunSummary agree exactly (NaN equal to NaN)."""
    if len(a) != len(b):
        return False
    for x, y in zip(a, b):
        fx, fy = dataclasses.astuple(x), dataclasses.astuple(y)
        for u, v in zip(fx, fy):
            if isinstance(u, float) and isinstance(v, float):
                if not (u == v or (math.isnan(u) and math.isnan(v))):
                    return False
            elif u != v:
                return False
    return True


def _draw_bed_comparison(stats_hex, stats_cub, tests):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, axes = plt.subplots(1, len(OUTPUTS), figsize=(15, 3.6))
    for ax, (name, label) in zip(axes, OUTPUTS.items()):
        for x, st, colour in ((0, stats_hex, "C0"), (1, stats_cub, "C1")):
            m, lo, hi = st[name][:3]
            ax.errorbar([x], [m], yerr=[[np.nan_to_num(m - lo)], [np.nan_to_num(hi - m)]], fmt="o", capsize=4,
                        color=colour)
        ax.set_xticks([0, 1], ["hexagonal", "cubic"])
        ax.set_xlim(-0.6, 1.6)
        ax.set_title(f"{label}\np = {tests[name][-1]:.2g}", fontsize=9)
        ax.grid(alpha=0.3)
    fig.tight_layout()
    return figure_png(fig)


def _draw_tornado(base_stats, sens):
    """One panel per output; a row per parameter from its low to its high level, base value and interval shaded."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.lines import Line2D
    fig, axes = plt.subplots(1, len(OUTPUTS), figsize=(17, 4.0))
    for ax, (name, label) in zip(axes, OUTPUTS.items()):
        m0, lo0, hi0 = base_stats[name][:3]
        ax.axvspan(lo0, hi0, color="0.88", zorder=0)
        ax.axvline(m0, color="0.4", lw=1)
        span = [abs(s["high"][name][0] - s["low"][name][0]) for s in sens]
        order = sorted(range(len(sens)), key=lambda i: np.nan_to_num(span[i]))
        for row, i in enumerate(order):
            s = sens[i]
            (ml, ll, hl), (mh, lh, hh) = s["low"][name][:3], s["high"][name][:3]
            ax.plot([ml, mh], [row, row], color="0.7", lw=6, solid_capstyle="butt", zorder=1)
            ax.errorbar([ml], [row], xerr=[[np.nan_to_num(ml - ll)], [np.nan_to_num(hl - ml)]], fmt="v",
                        color="C0", capsize=3, zorder=2)
            ax.errorbar([mh], [row], xerr=[[np.nan_to_num(mh - lh)], [np.nan_to_num(hh - mh)]], fmt="^",
                        color="C3", capsize=3, zorder=2)
        ax.set_yticks(range(len(order)), [f"{sens[i]['label']}\n{sens[i]['levels']}" for i in order], fontsize=7)
        ax.set_title(label, fontsize=9)
        ax.grid(alpha=0.3, axis="x")
    handles = [Line2D([], [], marker="v", color="C0", ls="none", label="low level"),
               Line2D([], [], marker="^", color="C3", ls="none", label="high level"),
               Line2D([], [], color="0.4", label="base (interval shaded)")]
    fig.legend(handles=handles, loc="lower center", ncol=3, fontsize=8, frameon=False)
    fig.tight_layout(rect=(0, 0.07, 1, 1))
    return figure_png(fig)


@dataclasses.dataclass(frozen=True)
class BedsSetup:
    """The part's sizes: ``n_runs`` runs of ``max_jumps`` jumps per condition, the first ``n_repeat`` base runs run
    again; ``chunk`` runs per task; the report's ``seed`` and ``processes``."""
    seed: int
    n_runs: int
    max_jumps: int
    n_repeat: int
    chunk: int
    processes: int


class BedsPart(Part):
    """The 'beds' part of the report (see the module docstring)."""
    KEY, TITLE = KEY, TITLE

    def setup(self, preset) -> BedsSetup:
        return BedsSetup(seed=preset.seed, n_runs=preset.pick(tiny=8, quick=250, full=800),
                         max_jumps=preset.pick(tiny=15, quick=40, full=100), n_repeat=preset.pick(tiny=3, quick=10,
                                                                                                  full=20),
                         chunk=preset.pick(tiny=4, quick=25, full=50), processes=preset.processes)

    def plan(self, setup: BedsSetup, done) -> list:
        """One task per chunk of runs of each condition, and the reproducibility re-run of the first base runs."""
        tasks = run_chunk_tasks(len(conditions(setup.max_jumps)), setup.n_runs, setup.chunk,
                                lambda i, k0, k1: (setup, i, k0, k1))
        return tasks + [Task("repeat", (setup, 0, 0, setup.n_repeat))]

    @staticmethod
    def compute(args) -> list:
        """The RunSummaries (as dicts) of runs k0 <= k < k1 of condition i."""
        setup, i, k0, k1 = args
        return run_chunk(conditions(setup.max_jumps)[i][2], setup.seed, KEY, setup.n_runs, k0, k1)

    def analyse(self, setup: BedsSetup, results, needs) -> Section:
        section = Section(key=KEY, title=TITLE)
        conds = conditions(setup.max_jumps)
        ensembles = gathered_runs(results, len(conds), setup.n_runs, setup.chunk)
        repeat = [RunSummary(**r) for r in results["repeat"]]
        return _analyse(section, setup, conds, ensembles, repeat)


PART = BedsPart()


def run(preset, workdir) -> Section:
    """The part run on its own, all its tasks in this process or the preset's local processes (as the report
    would, without an executor)."""
    from .protocol import run_part
    return run_part(PART, preset, workdir)


def _analyse(section, setup, conds, ensembles, repeat) -> Section:
    n_runs, max_jumps, n_repeat = setup.n_runs, setup.max_jumps, setup.n_repeat
    stats = [point_statistics(runs) for runs in ensembles]
    hexa, cubic = ensembles[0], ensembles[1]

    tests = {name: welch(_per_run(hexa, name), _per_run(cubic, name)) for name in OUTPUTS
             if name != "sticking_per_entry"}
    diff, p_stick = sticking_test(hexa, cubic)
    tests["sticking_per_entry"] = (diff, math.nan, math.nan, p_stick)
    sens = []
    for j, (label, _, _, low, high) in enumerate(SENSITIVITY):
        i = 2 + 2 * j
        sens.append(dict(label=label, levels=f"{_level(low)} / {_level(high)}", low=stats[i], high=stats[i + 1],
                         runs_low=ensembles[i], runs_high=ensembles[i + 1]))

    with Timer(section.timings, "figures"):
        section.figures.append(Figure(
            title="Hexagonal (paper) against cubic (Sekine & Kikkawa 1992) bed, same seeds and flow",
            png=_draw_bed_comparison(stats[0], stats[1], tests),
            caption=f"{CONFIDENCE:.0%} intervals; p: two-sided Welch t-test on run means (Fisher's exact test for "
                    "sticking per entry)."))
        section.figures.append(Figure(
            title="One-at-a-time sensitivity (tornado)",
            png=_draw_tornado(stats[0], sens),
            caption=f"Each row runs from the low (down triangle) to the high level (up triangle) of one parameter, "
                    f"others at the base; whiskers are {CONFIDENCE:.0%} intervals, the grey band is the base "
                    "interval. Rows are sorted by the size of the response."))

    def cells(st):
        return [fmt_interval(*st[name][:3]) for name in OUTPUTS]

    section.tables.append(Table(
        title="Hexagonal against cubic bed",
        columns=["quantity", f"hexagonal ({CONFIDENCE:.0%} CI)", f"cubic ({CONFIDENCE:.0%} CI)",
                 f"cubic - hexagonal ({CONFIDENCE:.0%} CI)", "test", "p (two-sided)"],
        rows=[[label, fmt_interval(*stats[0][name][:3]), fmt_interval(*stats[1][name][:3]),
               fmt_interval(*tests[name][:3]),
               "Fisher exact" if name == "sticking_per_entry" else "Welch t", tests[name][3]]
              for name, label in OUTPUTS.items()],
        caption="Reported, not a pass criterion."))
    section.tables.append(Table(
        title="All conditions",
        columns=["condition", "level", *[f"{v} ({CONFIDENCE:.0%} CI)" for v in OUTPUTS.values()], "runs",
                 "saltating runs", "failed runs", "bed entries"],
        rows=[[label, level, *cells(st), st["runs"], st["saltating"], st["failed"], st["sticking_per_entry"][3]]
              for (label, level, _), st in zip(conds, stats)]))

    section.checks.extend(checks([f"{label} {level}".replace(" —", "") for label, level, _ in conds], ensembles,
                                  stats, sens, repeat, n_repeat))
    base = conds[0][2]
    largest = {}
    for name, label in OUTPUTS.items():
        m0 = stats[0][name][0]
        if m0 and math.isfinite(m0):
            rel = [(abs(s["high"][name][0] - s["low"][name][0]) / abs(m0), s["label"]) for s in sens]
            rel = [r for r in rel if math.isfinite(r[0])]
            if rel:
                largest[label] = max(rel)
    significant = [OUTPUTS[n] for n in OUTPUTS if math.isfinite(tests[n][3]) and tests[n][3] < ALPHA]
    section.summary = (
        f"{len(conds)} conditions x {n_runs} runs of the paper's grain (d_s = d_b = "
        f"{base.particle.diameter * 1e3:g} mm) at T* = {STAGE:g} (u* = {base.flow.u_star:.4g} m/s), "
        f"{sum(st['kept_jumps'] for st in stats)} jumps after the start transient in all. Hexagonal against cubic "
        f"bed: L/d_s {fmt_interval(*stats[0]['length'][:3])} against {fmt_interval(*stats[1]['length'][:3])}, "
        f"sticking per entry {stats[0]['sticking_per_entry'][0]:.3g} against "
        f"{stats[1]['sticking_per_entry'][0]:.3g}; differences significant at p < {ALPHA:g}: "
        f"{', '.join(significant) if significant else 'none'}. Largest one-at-a-time response (low to high level, "
        "relative to the base): "
        + "; ".join(f"{k}: {v[1]} ({v[0]:.0%})" for k, v in largest.items()) + ".")
    section.parameters = {
        "grain d_s = d_b [mm]": base.particle.diameter * 1e3, "transport stage T* = u*/u*c": STAGE,
        "u* [m/s]": round(base.flow.u_star, 6), "runs per condition": n_runs,
        "jumps per run (numerics.max_jumps)": max_jumps, "jumps discarded per run (start transient)": DISCARD_JUMPS,
        "confidence": CONFIDENCE, "one-sided significance of the direction checks": ALPHA,
        **{f"{label} (base; low / high)": f"{_level(getattr(getattr(base, sec), name))}; {_level(low)} / "
                                            f"{_level(high)}"
           for label, sec, name, low, high in SENSITIVITY},
        "processes": setup.processes}
    ss = part_seed_sequence(setup.seed, KEY)
    section.seeds = {"runs": f"SeedSequence(entropy={ss.entropy}); child k of spawn({n_runs}) seeds run k of every "
                             "condition"}
    return section


def _interval(values):
    return mean_interval(values)[:3]


def _direction_check(name, label, runs_low, runs_high, levels, increases: bool, why: str) -> Check:
    """Check that output ``name`` moves in the expected direction from the low to the high level (one-sided)."""
    a, b = _per_run(runs_low, name), _per_run(runs_high, name)
    diff, lo, hi, p = welch(a, b, alternative="greater" if increases else "less")
    word = "increases" if increases else "decreases"
    return Check(
        name=f"{OUTPUTS[name]} {word} with {label} ({why})",
        value=f"{OUTPUTS[name]}: {fmt_interval(*_interval(a))} at {levels[0]:g}, {fmt_interval(*_interval(b))} at "
              f"{levels[1]:g}; one-sided Welch p = {p:.3g}",
        tolerance=f"change {'> 0' if increases else '< 0'} at one-sided p < {ALPHA:g}",
        passed=math.isfinite(p) and p < ALPHA,
        detail=f"difference {fmt_interval(diff, lo, hi)}")


def checks(labels, ensembles, stats, sens, repeat, n_repeat) -> list[Check]:
    """The part's checks: failures, reproducibility (``repeat`` = the first ``n_repeat`` base runs run again) and
    the expected direction of three responses (``sens``: one dict per SENSITIVITY entry)."""
    n_failed = sum(st["failed"] for st in stats)
    n_runs = sum(st["runs"] for st in stats)
    worst = max(range(len(stats)), key=lambda i: stats[i]["failed"])
    out = [Check(
        name="bed and sensitivity runs end without 'failed' status",
        value=f"{n_failed} of {n_runs} runs failed ({n_failed / n_runs:.1%})",
        tolerance=f"< {MAX_FAILED:.0%}", passed=n_failed / n_runs < MAX_FAILED,
        detail=f"most in '{labels[worst]}': {stats[worst]['failed']} of {stats[worst]['runs']}")]
    identical = same_runs(repeat, ensembles[0][:n_repeat])
    m_pool = _interval([r.length for r in ensembles[0][:n_repeat]])[0]
    m_again = _interval([r.length for r in repeat])[0]
    out.append(Check(
        name="results reproducible: the same seeds give the same runs (re-run in this process)",
        value=f"{n_repeat} base runs re-run: {'identical' if identical else 'different'}; mean L/d_s "
              f"{m_pool!r} then {m_again!r}",
        tolerance="bitwise identical run summaries", passed=identical))
    by_label = {s["label"]: s for s in sens}
    for label, _, name, low, high in SENSITIVITY:
        s = by_label[label]
        if name == "restitution":
            # the height, not the length: with Walton's law a larger e also takes more tangential momentum in
            # sliding impacts (mu (1 + e) |v_n|), so the rebound steepens and L need not grow
            out.append(_direction_check("height", "restitution e", s["runs_low"], s["runs_high"], (low, high),
                                        True, "a livelier rebound gives higher jumps"))
        elif name == "y_ref_rel":
            out.append(_direction_check("velocity", "the log-law origin y_ref", s["runs_low"], s["runs_high"],
                                        (low, high), False, "a higher origin gives slower flow near the bed"))
        elif name == "sigma_rel":
            _, p = sticking_test(s["runs_low"], s["runs_high"], alternative="greater")
            pl, ph = s["low"]["sticking_per_entry"], s["high"]["sticking_per_entry"]
            out.append(Check(
                name="sticking per entry increases with sigma (paper §2.4: the tighter the bed, the harder to stick)",
                value=f"sticking per entry {fmt_interval(*pl[:3])} at sigma/d_b = {low:g} ({pl[3]} entries), "
                      f"{fmt_interval(*ph[:3])} at {high:g} ({ph[3]} entries); one-sided Fisher p = {p:.3g}",
                tolerance=f"increase at one-sided p < {ALPHA:g}", passed=math.isfinite(p) and p < ALPHA))
    return out
