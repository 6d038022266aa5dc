"""Report part: each bed entry followed to its end in salt_core and in YADE, collision by collision.

The entries and their YADE scenes are those of :mod:`comparisons.dem_runs` (one cached run shared with
:mod:`comparisons.rebound`). Per entry: the number of collisions, the sequence of bed spheres hit, the outcome and
the take-off velocity; then agreement fractions and a table of every disagreement with its cause, classified from
the data by :func:`classify`.

Definitions:

- **sequence**: the bed spheres in the order their contacts began (salt_core's sector index, equal to YADE's
  ``bed_index`` for sector spheres; margin spheres exist only in YADE). Contacts that begin within one contact time
  tc of each other count as simultaneous and are ordered by sphere index in both models; repeated contacts with the
  same sphere in a row (micro-bounces, rolling chatter) count once.
- **outcome**: ``left_zone``, ``stuck`` or ``passed_through`` in both models; the DEM scene may also end
  ``time_limit`` (still in the zone at t_max), ``left_bed`` (over the edge of the exported spheres) or ``failed``;
  salt_core's entry ``run_ended`` when the whole run stopped inside it (its record is truncated).
- **take-off velocity**: the velocity after the last contact of the entry, and **exit velocity**: the velocity where
  the particle crosses the zone top (salt_core's zone-exit record; the DEM scene's final state, since a scene stops
  on leaving the zone), both compared when both models left the zone with the same sequence.
- **enduring DEM contact**: a contact that lasted more than ``ENDURING_FACTOR`` times the ViscEl impact duration.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from comparisons import dem_runs
from comparisons.sections import Check, Figure, Section, Table, Timer, figure_png
from comparisons.stats import (CONFIDENCE, difference_verdict, paired_cells, paired_newcombe_interval,
                               proportion_entries, proportion_verdict, wilson_interval)
from salt_core import portable
from salt_core import saltation

KEY = "sequences"
TITLE = "Sequential collisions"

#: Acceptance: the sequence agrees in at least this fraction of the entries, with the lower end of its 95 % Wilson
#: interval at least AGREEMENT_LOWER; and at most UNDECIDED_MAX of the DEM scenes end undecided.
AGREEMENT_TOLERANCE = 0.9
AGREEMENT_LOWER = 0.85
UNDECIDED_MAX = 0.02
UNDECIDED_STATUSES = ("left_bed", "time_limit", "failed")
#: A DEM contact longer than this many impact durations is an enduring contact (rolling, sliding, resting).
ENDURING_FACTOR = 3.0
#: salt_core left the zone, the DEM peaked less than this many d_s below its top: a marginal zone exit.
MARGINAL_EXIT = 0.1
#: A gap below this many d_s between a path and a sphere it did not touch is grazing.
GRAZING = 0.05
#: Prefix lengths k of the "same first k spheres" fractions.
PREFIXES = (1, 2, 3)
MODE_NAMES = {0: "free flight", 1: "rolling", 2: "sliding", 3: "sliding in a groove"}


# --- sequences ----------------------------------------------------------------------------------------------

def canonical_sequence(events, window: float) -> list:
    """Order contact events into a sequence of spheres.

    Parameters
    ----------
    events : iterable of (t [s], sphere index, payload)
    window : float
        Events beginning within ``window`` [s] of the first of a group are simultaneous: ordered by sphere index.

    Returns
    -------
    list of (sphere, payload)
        Consecutive repeats of a sphere are merged (the last payload of the run is kept).

    Examples
    --------
    >>> [s for s, _ in canonical_sequence([(0.0, 5, 'a'), (1e-9, 2, 'b'), (1.0, 2, 'c'), (2.0, 2, 'd')], 1e-6)]
    [2, 5, 2]
    """
    ordered = sorted(events, key=lambda ev: ev[0])
    groups, start = [], None
    for t, sphere, payload in ordered:
        if start is None or t - start > window:
            groups.append([])
            start = t
        groups[-1].append((int(sphere), payload))
    out = []
    for group in groups:
        for sphere, payload in sorted(group, key=lambda sp: sp[0]):
            if out and out[-1][0] == sphere:
                out[-1] = (sphere, payload)
            else:
                out.append((sphere, payload))
    return out


def common_prefix(a, b) -> int:
    """Length of the common leading part of two sequences."""
    k = 0
    for x, y in zip(a, b):
        if x != y:
            break
        k += 1
    return k


def analytic_sequence(entry, window: float) -> list:
    """salt_core's collisions of an entry (dem_runs.EntryRecord) as (sphere, row index) pairs."""
    return canonical_sequence([(c["t"], c["sphere"], i) for i, c in enumerate(entry.collisions)], window)


def dem_sequence(scene, window: float) -> list:
    """The DEM contacts of a scene as (bed_index, contact record) pairs."""
    return canonical_sequence([(c["t_start"], c["bed_index"], c) for c in dem_runs.contact_sequence_records(scene)],
                              window)


# --- one entry ----------------------------------------------------------------------------------------------

@dataclass
class EntryComparison:
    """Both models' account of one entry; ``category``/``cause`` are set for a disagreement."""
    index: int
    n_ana: int
    n_dem: int
    seq_ana: list
    seq_dem: list
    outcome_ana: str
    outcome_dem: str
    prefix: int
    dv: list = field(default_factory=list)          # |Δv'| [m/s] after each agreeing collision
    dn: list = field(default_factory=list)          # angle [deg] between the two models' normals, same collisions
    grazing: list = field(default_factory=list)     # salt_core's |v_n|/|v| at the same collisions
    durations: list = field(default_factory=list)   # DEM contact durations in impact durations, sequence order
    ends_dem: list = field(default_factory=list)    # DEM contact end times [s] (scene end if open), sequence order
    starts_dem: list = field(default_factory=list)  # DEM contact start times [s], sequence order
    rows_ana: list = field(default_factory=list)    # salt_core's collision row of each sequence element
    margin_dem: list = field(default_factory=list)  # DEM contact with a margin sphere, sequence order
    modes_ana: list = field(default_factory=list)   # salt_core's mode at each collision of the sequence
    takeoff_ana: np.ndarray | None = None
    takeoff_dem: np.ndarray | None = None
    exit_ana: np.ndarray | None = None
    exit_dem: np.ndarray | None = None
    category: str = ""
    cause: str = ""

    @property
    def same_sequence(self) -> bool:
        return self.seq_ana == self.seq_dem

    @property
    def same_outcome(self) -> bool:
        return self.outcome_ana == self.outcome_dem

    @property
    def agrees(self) -> bool:
        return self.same_sequence and self.same_outcome

    def same_first(self, k: int) -> bool:
        return self.seq_ana[:k] == self.seq_dem[:k]


def _gap(position, centre, rc) -> float:
    """Surface gap [m] between the particle at ``position`` and a bed sphere at ``centre`` (rc = (d_s+d_b)/2)."""
    return portable.norm(np.asarray(position, dtype=float) - np.asarray(centre, dtype=float)) - rc


def closest_dem_approach(scene, centre, rc, after: float = -math.inf, until: float = math.inf) -> float:
    """Smallest gap [m] of the DEM's sampled path to a bed sphere at ``centre`` between the times ``after`` and
    ``until`` [s] (NaN without samples there)."""
    gaps = [_gap(s[1:4], centre, rc) for s in (scene.samples or []) if after <= s[0] <= until]
    return min(gaps) if gaps else math.nan


def dem_apex_after(scene, t: float) -> float:
    """Highest sampled centre level y [m] of the DEM path from time ``t`` [s] on (NaN without samples)."""
    ys = [s[2] for s in (scene.samples or []) if s[0] >= t]
    return max(ys) if ys else math.nan


def compare_entry(entry, scene, impact_duration: float, window: float) -> EntryComparison:
    """Compare one entry (dem_runs.EntryRecord) with its SceneResult.

    ``impact_duration`` [s] is the ViscEl contact duration of an impact (enduring contacts are longer);
    ``window`` [s] the simultaneity window of :func:`canonical_sequence`.
    """
    ana = analytic_sequence(entry, window)
    dem = dem_sequence(scene, window)
    cmp = EntryComparison(index=entry.index, n_ana=len(entry.collisions),
                          n_dem=len(dem_runs.contact_sequence_records(scene)),
                          seq_ana=[s for s, _ in ana], seq_dem=[s for s, _ in dem], outcome_ana=entry.outcome,
                          outcome_dem=scene.status, prefix=0)
    cmp.prefix = common_prefix(cmp.seq_ana, cmp.seq_dem)
    for _, rec in dem:
        end = rec["t_end"] if rec.get("t_end") is not None else scene.t_final
        cmp.durations.append((end - rec["t_start"]) / impact_duration)
        cmp.ends_dem.append(end)
        cmp.starts_dem.append(rec["t_start"])
        cmp.margin_dem.append(bool(rec["margin"]))
    cmp.rows_ana = [row for _, row in ana]
    cmp.modes_ana = [entry.collisions[row]["mode"] for row in cmp.rows_ana]
    for k in range(cmp.prefix):
        rec, row = dem[k][1], ana[k][1]
        n_ana, v_ana = entry.vector(row, "n"), entry.vector(row, "v")
        cmp.dn.append(math.degrees(math.acos(min(1.0, portable.dot(n_ana, rec["normal"])))))
        cmp.grazing.append(abs(portable.dot(v_ana, n_ana)) / portable.norm(v_ana))
        if rec.get("v_after") is None:
            break
        cmp.dv.append(portable.norm(np.asarray(rec["v_after"]) - entry.vector(row, "v_after")))
    if cmp.same_sequence and cmp.outcome_ana == cmp.outcome_dem == "left_zone" and ana:
        last = max((rec for _, rec in dem if rec.get("v_after") is not None), key=lambda r: r["t_end"],
                   default=None)
        if last is not None:
            cmp.takeoff_ana = entry.vector(len(entry.collisions) - 1, "v_after")
            cmp.takeoff_dem = np.asarray(last["v_after"], dtype=float)
        if entry.exit_state is not None and scene.final_state is not None:
            cmp.exit_ana = np.asarray(entry.exit_state[3:6], dtype=float)
            cmp.exit_dem = np.asarray(scene.final_state[3:6], dtype=float)
    if not cmp.agrees:
        cmp.category, cmp.cause = classify(cmp, entry, scene)
    return cmp


def classify(cmp: EntryComparison, entry, scene) -> tuple[str, str]:
    """(category, cause) of a disagreement, from the data of both models.

    Checked in this order: a failed DEM scene; a truncated analytic record; then, when the sequences name different
    spheres at some position, the first such position (:func:`_parting`); otherwise (one sequence is the start of
    the other, or they are equal) a marginal zone exit (salt_core left the zone, the DEM's path peaked within
    ``MARGINAL_EXIT`` d_s of its top), the DEM scene's own endings (time limit, fell off the exported bed), a
    different outcome with equal sequences, and the parting of a sequence that goes on. "unclassified" is left when
    the data do not show a cause.
    """
    if cmp.outcome_dem == "failed":
        first = scene.message.splitlines()[0] if scene.message else "no message"
        return "DEM failed", f"DEM scene failed: {first}"
    if cmp.outcome_ana in ("run_ended", "open"):
        return "analytic truncated", (f"salt_core's run ended inside this entry (outcome {cmp.outcome_ana}): its "
                                      f"record stops after {cmp.n_ana} collisions")
    p = cmp.prefix
    if p < min(len(cmp.seq_ana), len(cmp.seq_dem)):
        return _parting(cmp, entry, scene)
    d_s = entry.d_s
    if cmp.outcome_ana == "left_zone" and cmp.outcome_dem != "left_zone" and len(cmp.seq_dem) == p:
        last = cmp.ends_dem[-1] if cmp.ends_dem else -math.inf
        short = (entry.zone[1] - dem_apex_after(scene, last)) / d_s
        if short < MARGINAL_EXIT:
            return "marginal zone exit", (f"salt_core left the zone after its collision {p}; the DEM's path after the "
                                          f"same collision peaked {short:.3g} d_s below the zone top, fell back and "
                                          f"ended {cmp.outcome_dem}")
    if cmp.outcome_dem == "time_limit" and len(cmp.seq_dem) == p:
        return "DEM time limit", (f"DEM scene still in the zone at its time limit, {scene.t_final - entry.t0:.3g} s "
                                  f"after zone entry, after {p} collisions agreeing with salt_core's "
                                  f"{len(cmp.seq_ana)} ({cmp.outcome_ana})")
    if cmp.outcome_dem == "left_bed" and len(cmp.seq_dem) == p:
        return "DEM left the bed", ("DEM particle fell over the edge of the exported spheres (sector and margin) "
                                    f"after {p} collisions agreeing with salt_core's")
    if cmp.same_sequence:
        extra = ""
        if cmp.durations and cmp.durations[-1] > ENDURING_FACTOR:
            extra = f"; the DEM's last contact lasted {cmp.durations[-1]:.1f} impact durations (enduring contact)"
        return "outcome", f"same spheres, different ending: salt_core {cmp.outcome_ana}, DEM {cmp.outcome_dem}{extra}"
    return _parting(cmp, entry, scene)


def _parting(cmp: EntryComparison, entry, scene) -> tuple[str, str]:
    """(category, cause) at the first position p where the sequences part (one of them may have ended there)."""
    d_s = entry.d_s
    rc = 0.5 * (entry.d_s + entry.d_b)
    p = cmp.prefix
    nxt_ana = cmp.seq_ana[p] if p < len(cmp.seq_ana) else None
    nxt_dem = cmp.seq_dem[p] if p < len(cmp.seq_dem) else None
    if nxt_dem is not None and cmp.margin_dem[p]:
        return "DEM margin sphere", (f"DEM hit margin sphere {nxt_dem} outside the analytic sector after {p} "
                                     f"agreeing collision{'s' * (p != 1)}")
    if p == 0:
        i = cmp.seq_ana[0]
        if nxt_dem is None:
            miss = closest_dem_approach(scene, entry.bed[i], rc)
            passed = f"passed {miss / d_s:.3g} d_s from it (grazing)" if np.isfinite(miss) else "was not sampled"
            return "first contact differs", (f"first contact differs: salt_core hit {i}, the DEM touched nothing; "
                                             f"its path {passed}")
        row = entry.collisions[0]
        gap_ana = _gap((row["x"], row["y"], row["z"]), entry.bed[nxt_dem], rc)
        first_dem = dem_runs.first_contact(scene)
        gap_dem = _gap(first_dem["position_before"], entry.bed[i], rc)
        return "first contact differs", (
            f"first contact differs: grazing, salt_core hit {i} when sphere {nxt_dem} was {gap_ana / d_s:.3g} d_s "
            f"away; the DEM hit {nxt_dem} when {i} was {gap_dem / d_s:.3g} d_s away")
    s = cmp.seq_ana[p - 1]
    dur = cmp.durations[p - 1]
    rolled = [MODE_NAMES.get(m, str(m)) for m in cmp.modes_ana[p:p + 1] if m != 0]
    if dur > ENDURING_FACTOR and not rolled:
        return "DEM enduring contact", (f"DEM contact with sphere {s} lasted {dur:.1f} impact durations, longer than "
                                        f"tc (enduring contact / rolling) where salt_core bounced off it")
    if rolled and dur <= ENDURING_FACTOR:
        return "salt_core enduring contact", (f"salt_core was {rolled[0]} on sphere {s} before its next collision "
                                              f"where the DEM bounced off it (contact {dur:.2f} impact durations)")
    if not cmp.dv:
        return "unclassified", (f"sequences part after collision {p} but the DEM contact with sphere {s} has no "
                                f"velocity after it (still open at the end of the scene)")
    growth = (f"|Δv'| grew from {cmp.dv[0]:.3g} to {cmp.dv[-1]:.3g} m/s" if len(cmp.dv) > 1 else
              f"|Δv'| = {cmp.dv[0]:.3g} m/s after it")
    if nxt_ana is not None:
        until = cmp.starts_dem[p] if nxt_dem is not None else math.inf
        miss = closest_dem_approach(scene, entry.bed[nxt_ana], rc, after=cmp.ends_dem[p - 1], until=until)
        passed = f"came within {miss / d_s:.3g} d_s of it" if np.isfinite(miss) else "(not sampled) missed it"
        where = f"salt_core hit {nxt_ana} next; the DEM path {passed}"
        if nxt_dem is not None:
            row = entry.collisions[cmp.rows_ana[p]]
            gap = _gap((row["x"], row["y"], row["z"]), entry.bed[nxt_dem], rc)
            where += f" and hit {nxt_dem} first, {gap / d_s:.3g} d_s from salt_core's path at its collision"
            miss = min(miss, gap) if np.isfinite(miss) else gap
        else:
            where += f" and ended {cmp.outcome_dem}"
        if miss < GRAZING * d_s:
            where += " (grazing)"
    else:
        row = entry.collisions[-1]
        gap = _gap((row["x"], row["y"], row["z"]), entry.bed[nxt_dem], rc)
        where = (f"salt_core ended {cmp.outcome_ana} without touching {nxt_dem} (it was {gap / d_s:.3g} d_s away at "
                 f"salt_core's last collision), the DEM hit it")
    both = " (both in enduring contact)" if rolled and dur > ENDURING_FACTOR else ""
    j = int(np.argmax(cmp.dn))
    normals = (f"; the contact normals differed by up to {cmp.dn[j]:.2g}° (collision {j + 1}, salt_core's "
               f"|v_n|/|v| = {cmp.grazing[j]:.2g})")
    return "divergence", f"divergence after collision {p}{both}: sensitivity, {growth}{normals}; {where}"


# --- the part -----------------------------------------------------------------------------------------------

def _fmt(x, digits=3):
    return "n/a" if x is None or not np.isfinite(x) else f"{x:.{digits}g}"


def _wilson_text(k, n):
    """(k/n, "p % (95 % Wilson [lo, hi] %)"), the text "0/0" when n = 0."""

    p, lo, hi = wilson_interval(k, n)
    return p, f"{100 * p:.0f} % (95 % Wilson [{100 * lo:.0f}, {100 * hi:.0f}] %)" if n else "0/0"


def _fraction_text(k, n):
    p, text = _wilson_text(k, n)
    return p, f"{k}/{n} = {text}" if n else text


def _bed_table(pairs) -> Table:
    """salt_core on the random bed against salt_core on the exported bed (sector, margin), entry by entry."""
    records = [p.entry for p in pairs]
    outcomes = sorted({r.outcome for r in records} | {r.random_outcome for r in records})
    same_seq = sum(r.random_spheres == [c["sphere"] for c in r.collisions] for r in records)
    rows = [[o, sum(r.random_outcome == o for r in records), sum(r.outcome == o for r in records)] for o in outcomes]
    n_margin = [r.n_margin for r in records]
    widened = sum(r.widenings > 0 for r in records)
    dropped = sum(len(r.dropped) for r in records)
    return Table(
        title="The exported bed in salt_core: random-bed run against the run on the exported spheres",
        columns=["outcome", "random bed (the run that made the entry)", "exported bed (compared with YADE)"],
        rows=rows + [["same sphere sequence", "", f"{same_seq} of {len(records)}"]],
        caption=f"The exported bed: the sector ({int(np.mean([r.n_sector for r in records]))} spheres on average) and "
                f"a margin of {int(np.min(n_margin))}–{int(np.max(n_margin))} spheres (median "
                f"{int(np.median(n_margin))}: a ring of the lattice and a corridor 2 d_b wide ahead of the last "
                f"collision); {widened} entries were widened along a path that went over the edge; "
                f"{dropped} spheres were left out of both models (outside salt_core's fixed-bed zone, or, in a bed "
                f"bigger than its {saltation.MAX_FIXED_BED}, farthest from the entry's path).")


def _reference(comps, dem_run, setup) -> tuple[Table, Check]:
    """salt_core against the DEM, and the DEM against itself at ``setup.reference_tc``, on the same entries.

    salt_core's impact is the limit tc -> 0 of the DEM's. The DEM at the reference contact time tc_ref lies
    between the two: tc_ref from salt_core and tc - tc_ref from the DEM at the main tc (equally far at
    tc_ref = tc/2). If salt_core is where the DEM goes as its contact shortens, the DEM at tc_ref has the same
    sequence as salt_core as often as it has the same as the DEM at tc; the check asks that, by Newcombe's paired
    interval of the difference on the entries that both DEM runs decided. (salt_core against the DEM at tc spans
    the whole tc and is expected to part more often than the DEM from itself.)"""

    n_undecided = sum(ref.status in UNDECIDED_STATUSES for ref in dem_run.reference)
    rows = []
    for cmp, ref in zip(comps, dem_run.reference):
        if ref.status not in UNDECIDED_STATUSES and cmp.outcome_dem not in UNDECIDED_STATUSES:
            seq_ref = [s for s, _ in dem_sequence(ref, setup.tc)]
            rows.append((cmp.seq_ana == cmp.seq_dem, seq_ref == cmp.seq_dem, seq_ref == cmp.seq_ana))
    n = len(rows)
    ana_dem, dem_dem, ana_ref = (sum(r[i] for r in rows) for i in range(3))
    cells = paired_cells((ana_with_ref, dem_with_ref) for _, dem_with_ref, ana_with_ref in rows)
    d, lo, hi = paired_newcombe_interval(*cells)

    ref_tc = setup.reference_tc
    table = Table(
        title=f"Sequences: salt_core against the DEM, and the DEM against itself at tc = {ref_tc:g} s",
        columns=["same sequence", "entries", "fraction [95 % Wilson]"],
        rows=[[label, f"{k}/{n}", _wilson_text(k, n)[1]] for label, k in (
            (f"salt_core and the DEM at tc = {setup.tc:g} s", ana_dem),
            (f"the DEM at tc = {setup.tc:g} s and at {ref_tc:g} s", dem_dem),
            (f"salt_core and the DEM at tc = {ref_tc:g} s", ana_ref),
            ("all three", sum(all(r) for r in rows)))],
        caption=f"The same scenes (beds, start states) run again with the contact time {ref_tc:g} s, dt = "
                f"tc/{setup.dt_fraction:g}; {n_undecided} of those scenes ended undecided, and entries undecided "
                f"in either DEM run are left out.")
    check = Check(
        name=f"the DEM at tc = {ref_tc:g} s has salt_core's sequence as often as the DEM's at tc = {setup.tc:g} s",
        value=(f"with salt_core {ana_ref}/{n}, with the DEM at {setup.tc:g} s {dem_dem}/{n}; difference "
               f"{100 * d:+.1f} points, {100 * CONFIDENCE:g} % paired interval [{100 * lo:+.1f}, {100 * hi:+.1f}]")
        if n else "no entry decided in both DEM runs",
        tolerance=f"the {100 * CONFIDENCE:g} % paired interval (Newcombe) of the difference contains 0 (contact times "
                  f"{ref_tc:g} s from salt_core's instantaneous impact, {setup.tc - ref_tc:g} s from the DEM's), "
                  f"with at most {100 * UNDECIDED_MAX:g} % of the reference scenes undecided",
        passed=(False if n_undecided > UNDECIDED_MAX * len(dem_run.reference) else difference_verdict(d, lo, hi)),
        detail=f"discordant entries: the reference DEM with salt_core only {cells[1]}, with the DEM at "
               f"{setup.tc:g} s only {cells[2]}; salt_core and the DEM at {setup.tc:g} s: {ana_dem}/{n}; "
               f"reference scenes undecided: {n_undecided}")
    return table, check


def _counts_figure(comparisons):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.ticker import MaxNLocator

    fig, (ax, bx) = plt.subplots(1, 2, figsize=(11, 3.6))
    top = max([c.n_ana for c in comparisons] + [c.n_dem for c in comparisons] + [1])
    edges = np.arange(0.5, top + 1.5)
    ax.hist([[c.n_ana for c in comparisons], [c.n_dem for c in comparisons]], bins=edges,
            label=["salt_core", "YADE"])
    ax.set_xlabel("collisions in the entry")
    ax.set_ylabel("entries")
    ax.legend()
    for c in comparisons:
        if len(c.dv) >= 1:
            bx.semilogy(np.arange(1, len(c.dv) + 1), np.maximum(c.dv, 1e-9), "o-", ms=3, alpha=0.6)
    bx.xaxis.set_major_locator(MaxNLocator(integer=True))
    bx.set_xlabel("collision number (sequence agrees up to it)")
    bx.set_ylabel("|v'_DEM − v'_salt_core| [m/s]")
    bx.grid(alpha=0.3)
    fig.tight_layout()
    return figure_png(fig)


def _agreement_figure(comparisons):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    n = len(comparisons)
    labels, values, lows, highs = [], [], [], []
    for label, k in ([(f"same first {k}", sum(c.same_first(k) for c in comparisons)) for k in PREFIXES]
                     + [("identical sequence", sum(c.same_sequence for c in comparisons)),
                        ("same outcome", sum(c.same_outcome for c in comparisons)),
                        ("both", sum(c.agrees for c in comparisons))]):
        p, lo, hi = wilson_interval(int(k), n)
        labels.append(label)
        values.append(p)
        lows.append(p - lo)
        highs.append(hi - p)
    fig, ax = plt.subplots(figsize=(7, 3.6))
    ax.bar(labels, values, yerr=[lows, highs], capsize=4)
    ax.axhline(AGREEMENT_TOLERANCE, color="r", ls="--", lw=1, label="acceptance (identical sequence)")
    ax.set_ylim(0, 1.05)
    ax.set_ylabel(f"fraction of {n} entries")
    ax.legend(fontsize=8)
    plt.setp(ax.get_xticklabels(), rotation=20, ha="right")
    fig.tight_layout()
    return figure_png(fig)


def _takeoff_figure(pairs):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(4.6, 4.2))
    ana = np.array([a for a, _ in pairs])
    dem = np.array([d for _, d in pairs])
    for k, name in enumerate(("v_x", "v_y", "v_z")):
        ax.plot(ana[:, k], dem[:, k], "o", ms=4, label=name)
    lim = [min(ana.min(), dem.min()), max(ana.max(), dem.max())]
    ax.plot(lim, lim, "k-", lw=0.8)
    ax.set_xlabel("salt_core take-off velocity [m/s]")
    ax.set_ylabel("YADE take-off velocity [m/s]")
    ax.legend()
    fig.tight_layout()
    return figure_png(fig)


def run(preset, workdir) -> Section:
    """Follow the preset's entries to their end in both models and compare them; see the module docstring."""
    section = Section(key=KEY, title=TITLE)
    setup, dem_run = dem_runs.timed_entry_run(section, preset, workdir)
    dem_runs.record_timings(section, dem_run.timings, dem_run.cached)
    return analyse(section, setup, dem_run)


def _figures(section, comps, takeoffs) -> None:
    """The part's figures: collisions per entry, the agreement, the take-off velocities."""
    if comps:
        section.figures.append(Figure(
            "Collisions per entry and the growth of the velocity difference", _counts_figure(comps),
            "Left: collisions per entry (raw contact counts). Right: |Δv'| after each collision while the "
            "sequences agree, one line per entry."))
        section.figures.append(Figure(
            "Agreement of the sequences", _agreement_figure(comps),
            "Fractions of the entries with 95 % Wilson intervals."))
    if takeoffs:
        section.figures.append(Figure(
            "Take-off velocity after the last contact", _takeoff_figure(takeoffs),
            f"{len(takeoffs)} entries with identical sequences that left the zone in both models."))


def analyse(section, setup, dem_run) -> Section:
    """The tables, figures and checks of the part on ``dem_run``'s pairs (a dem_runs.DemRun, with ``setup`` its
    DemSetup); fills ``section``."""
    from yade_scenes.calibrate import contact_duration_from_en
    from yade_scenes.spec import ContactLaw

    c = dem_run.params["contact"]
    law = ContactLaw(e=c["restitution"], mu=c["friction"], beta0=c["beta0"], tc=setup.tc)
    impact_duration = contact_duration_from_en(law.en, law.tc)

    with Timer(section.timings, "analysis and figures"):
        comps = [compare_entry(p.entry, p.scene, impact_duration, setup.tc) for p in dem_run.pairs]
        n = len(comps)
        bad = [cmp for cmp in comps if not cmp.agrees]
        unclassified = [cmp for cmp in bad if not cmp.cause or cmp.category == "unclassified"]
        same_seq = sum(cmp.same_sequence for cmp in comps)
        p_seq, seq_text = _fraction_text(same_seq, n)
        _, out_text = _fraction_text(sum(cmp.same_outcome for cmp in comps), n)
        prefix_texts = {k: _fraction_text(sum(cmp.same_first(k) for cmp in comps), n)[1] for k in PREFIXES}
        takeoffs = [(cmp.takeoff_ana, cmp.takeoff_dem) for cmp in comps if cmp.takeoff_ana is not None]
        rel = [portable.norm(d - a) / portable.norm(a) for a, d in takeoffs]
        dang = [math.degrees(math.atan2(d[1], math.hypot(d[0], d[2])) - math.atan2(a[1], math.hypot(a[0], a[2])))
                for a, d in takeoffs]
        exits = [(cmp.exit_ana, cmp.exit_dem) for cmp in comps if cmp.exit_ana is not None]
        rel_exit = [portable.norm(d - a) / portable.norm(a) for a, d in exits]
        categories = {}
        for cmp in bad:
            categories[cmp.category] = categories.get(cmp.category, 0) + 1

        section.tables.append(Table(
            title="Every disagreement and its cause",
            columns=["entry", "salt_core spheres", "DEM spheres", "outcome salt_core / DEM", "category", "cause"],
            rows=[[cmp.index, " ".join(map(str, cmp.seq_ana)), " ".join(map(str, cmp.seq_dem)),
                   f"{cmp.outcome_ana} / {cmp.outcome_dem}", cmp.category or "unclassified", cmp.cause]
                  for cmp in bad],
            caption=f"{len(bad)} of {n} entries differ in their sequence of spheres or their outcome; causes are "
                    "classified automatically from both models' records (sequences.classify)."))
        section.tables.append(Table(
            title="Agreement",
            columns=["measure", "entries"],
            rows=[["identical sequence", seq_text]] + [[f"same first {k} spheres", t] for k, t in prefix_texts.items()]
                 + [["same outcome", out_text],
                    ["collisions per entry (mean, salt_core / DEM)",
                     f"{np.mean([cmp.n_ana for cmp in comps]):.2f} / {np.mean([cmp.n_dem for cmp in comps]):.2f}"],
                    ["take-off |Δv|/|v| (median, entries with identical sequences that left the zone)",
                     f"{_fmt(float(np.median(rel)) if rel else math.nan)} over {len(rel)}"],
                    ["take-off angle to the horizontal, median |Δ| [deg]",
                     _fmt(float(np.median(np.abs(dang))) if dang else math.nan)],
                    ["exit velocity at the zone top |Δv|/|v| (median, same entries)",
                     f"{_fmt(float(np.median(rel_exit)) if rel_exit else math.nan)} over {len(rel_exit)}"]]
                 + [[f"disagreements: {k}", v] for k, v in sorted(categories.items())]))
        section.tables.append(Table(
            title="All entries",
            columns=["entry", "collisions salt_core / DEM", "salt_core spheres", "DEM spheres",
                     "outcome salt_core / DEM", "DEM contact durations [impact durations]"],
            rows=[[cmp.index, f"{cmp.n_ana} / {cmp.n_dem}", " ".join(map(str, cmp.seq_ana)),
                   " ".join(map(str, cmp.seq_dem)), f"{cmp.outcome_ana} / {cmp.outcome_dem}",
                   " ".join(f"{d:.2g}" for d in cmp.durations)] for cmp in comps]))
        _figures(section, comps, takeoffs)


    section.checks.append(Check(
        name="the sequence of bed spheres agrees in most entries",
        value=seq_text, tolerance=f">= {100 * AGREEMENT_TOLERANCE:.0f} % of the entries, the 95 % Wilson interval's "
                                  f"lower end >= {100 * AGREEMENT_LOWER:.0f} % (fails when its upper end is below "
                                  f"{100 * AGREEMENT_TOLERANCE:.0f} %)",
        passed=proportion_verdict(same_seq, n, AGREEMENT_TOLERANCE, AGREEMENT_LOWER),
        needed=proportion_entries(same_seq, n, AGREEMENT_TOLERANCE, AGREEMENT_LOWER),
        detail=f"same first sphere: {prefix_texts[1]}; same outcome: {out_text}"))
    if dem_run.reference:
        table, check = _reference(comps, dem_run, setup)
        section.tables.append(table)
        section.checks.append(check)
    section.tables.append(_bed_table(dem_run.pairs))
    section.checks.append(dem_runs.margin_check([p.entry for p in dem_run.pairs], "left_zone", "the entries"))
    undecided = [p.scene.status for p in dem_run.pairs if p.scene.status in UNDECIDED_STATUSES]
    section.checks.append(Check(
        name="DEM scenes that end undecided",
        value=f"{len(undecided)} of {len(dem_run.pairs)}" + (
            " (" + ", ".join(f"{s} {undecided.count(s)}" for s in sorted(set(undecided))) + ")" if undecided else ""),
        tolerance=f"<= {100 * UNDECIDED_MAX:g} % ({', '.join(UNDECIDED_STATUSES)})",
        passed=len(undecided) <= UNDECIDED_MAX * len(dem_run.pairs),
        detail="an entry whose grain went over the edge of its bed was exported again along its path, up to "
               f"{dem_runs.MARGIN_TRIES} times"))
    section.checks.append(Check(
        name="every disagreement is listed with a cause",
        value=f"{len(bad) - len(unclassified)} of {len(bad)} disagreements classified",
        tolerance="all (no 'unclassified' row)", passed=not unclassified,
        detail="; ".join(f"entry {cmp.index}" for cmp in unclassified) or
               ", ".join(f"{k}: {v}" for k, v in sorted(categories.items())) or "no disagreement"))

    section.summary = (
        f"The {n} bed entries of the DEM cross-check (u* = {setup.u_star:g} m/s, tc = {setup.tc:g} s, "
        f"dt = tc/{setup.dt_fraction:g}) were followed to their end in salt_core and in YADE. "
        f"Identical sequence of bed spheres: {seq_text}; same first sphere: {prefix_texts[1]}; same outcome: "
        f"{out_text}. Collisions per entry: {np.mean([cmp.n_ana for cmp in comps]):.2f} (salt_core) and "
        f"{np.mean([cmp.n_dem for cmp in comps]):.2f} (YADE) on average. "
        + (f"Where both left the zone with the same sequence ({len(rel)} entries) the take-off velocities differ "
           f"by a median {100 * float(np.median(rel)):.2g} %. " if rel else "")
        + (f"The {len(bad)} disagreements are listed with their causes ("
           + ", ".join(f"{k}: {v}" for k, v in sorted(categories.items())) + ")." if bad else
           "There is no disagreement.")
        + (" The YADE runs were read from the cache." if dem_run.cached else ""))
    section.parameters = {
        "u* [m/s]": setup.u_star, **dem_runs.case_parameters(dem_run.params), "entries": setup.n_entries,
        "tc [s]": setup.tc, "dt [s]": setup.dt,
        "t_max [s]": setup.t_max, "impact duration [s]": impact_duration, "enduring factor": ENDURING_FACTOR,
        "simultaneity window [s]": setup.tc, "margin rings": setup.margin_rings,
        "contact inertia": setup.contact_inertia, "DEM path sampling [s]": setup.sample_dt,
        "reference DEM run, tc [s]": setup.reference_tc or "none",
    }
    section.seeds = {"bed entries (SeedSequence entropy, key 'dem_runs')": dem_run.seed_entropy}
    return section
