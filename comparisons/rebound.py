"""Report part: the first collision of each bed entry in salt_core's hard-sphere law and in YADE's soft contact.

The entries and their YADE scenes come from :mod:`comparisons.dem_runs` (one cached run shared with
:mod:`comparisons.sequences`). Only entries whose first contact is with the same bed sphere in both models, and a
single contact in salt_core, are compared; the others are counted and listed.

Definitions (v' the velocity after the impact, v before it, n the unit normal from the bed-sphere centre to the
particle centre, a = d_s/2):

- **rebound angle in the x–y plane**: atan2(v'_y, v'_x) [deg], the angle of the path's projection on the vertical
  streamwise plane, from the downstream horizontal (90°: straight up, above 90°: backwards);
- **3-D rebound angle to the tangent plane**: asin(v'·n/|v'|) [deg], the angle between v' and the plane that touches
  both spheres at the contact point (90°: along the normal);
- **lateral deflection**: the turn of the horizontal velocity direction, atan2(v'_z, v'_x) − atan2(v_z, v_x)
  [deg] wrapped to (−180°, 180°];
- **speed ratio** |v'|/|v| and **spin after** |ω'| [rad/s];
- **regime**, from salt_core's Walton law on the analytic incoming state: the contact-point velocity
  u_c = v − a ω×n splits into u_n and u_t; the impact slides when tan θ = |u_t|/|u_n| exceeds
  tan θc = 7μ(1+e)/(2(1+β0)) (:func:`salt_core.collision.transition_angle`), else it is a no-slip impact.

Every DEM difference is DEM − salt_core, each model with its own incoming velocity. In the contact-time sweep the
reference is Walton's law applied to the DEM's own incoming state (:func:`salt_core.collision.walton_single`), so
that only the contact model differs.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from comparisons import dem_runs
from comparisons.sections import Check, Figure, Section, Table, Timer, figure_png
from comparisons.stats import mean_ci, median_below_entries, median_below_verdict

from salt_core import portable

KEY = "rebound"
TITLE = "Rebound angles: analytic contact vs DEM"

#: Acceptance (project, quick preset): median |Δ rebound angle| in the sliding regime [deg].
SLIDING_TOLERANCE_DEG = 0.5
REGIMES = ("sliding", "no-slip")
MEASURES = {"angle_xy": ("rebound angle, x–y plane", "deg"),
            "angle_tangent": ("3-D rebound angle to the tangent plane", "deg"),
            "deflection": ("lateral deflection", "deg"),
            "speed_ratio": ("speed ratio |v'|/|v|", ""),
            "spin": ("spin after |ω'|", "rad/s")}


# --- geometry of one impact ---------------------------------------------------------------------------------

def _wrap_deg(angle):
    """Angle [deg] wrapped to (−180, 180]."""
    a = math.fmod(angle + 180.0, 360.0)
    a = a + 360.0 if a <= 0.0 else a
    return a - 180.0


def impact_tangent(v, w, n, a) -> float:
    """tan θ = |u_t|/|u_n| of the contact-point velocity u_c = v − a ω×n [−] (inf for u_n ≥ 0: separating).

    ``v`` [m/s], ``w`` [rad/s] before the impact, ``n`` unit normal from the bed sphere to the particle, ``a``
    particle radius [m].
    """
    from salt_core.motion import contact_slip

    v, w, n = (np.asarray(x, dtype=float) for x in (v, w, n))
    un = portable.dot(v, n)     # the spin adds nothing along n
    ut = math.hypot(*contact_slip(np.concatenate([np.zeros(3), v, w]), n[0], n[1], n[2], a))
    return math.inf if un >= 0.0 else ut / -un


def regime(tan_theta: float, e: float, mu: float, beta0: float) -> str:
    """"sliding" when tan θ > tan θc = 7μ(1+e)/(2(1+β0)), else "no-slip" (salt_core's Walton transition)."""
    from salt_core.collision import transition_angle

    return "sliding" if tan_theta > math.tan(transition_angle(e, mu, beta0)) else "no-slip"


def rebound_measures(v_in, v_out, w_out, n) -> dict:
    """The rebound quantities of the module docstring for one impact: velocities [m/s], spin [rad/s], normal."""
    v_in, v_out, w_out, n = (np.asarray(x, dtype=float) for x in (v_in, v_out, w_out, n))
    speed = portable.norm(v_out)
    return {"angle_xy": math.degrees(math.atan2(v_out[1], v_out[0])),
            "angle_tangent": math.degrees(math.asin(max(-1.0, min(1.0, portable.dot(v_out, n) / speed)))),
            "deflection": _wrap_deg(math.degrees(math.atan2(v_out[2], v_out[0]) - math.atan2(v_in[2], v_in[0]))),
            "speed_ratio": speed / portable.norm(v_in),
            "spin": portable.norm(w_out)}


def differences(dem: dict, ana: dict) -> dict:
    """DEM − salt_core of each measure (angles wrapped to (−180°, 180°]; spin relative to salt_core's |ω'|)."""
    out = {k: dem[k] - ana[k] for k in ("angle_xy", "angle_tangent", "speed_ratio")}
    out["angle_xy"] = _wrap_deg(out["angle_xy"])
    out["deflection"] = _wrap_deg(dem["deflection"] - ana["deflection"])
    out["spin"] = (dem["spin"] - ana["spin"]) / ana["spin"] if ana["spin"] > 0.0 else math.nan
    return out


# --- one entry ----------------------------------------------------------------------------------------------

@dataclass
class FirstImpact:
    """The first collision of one entry in both models. ``reason`` is empty when compared, else why not."""
    index: int
    sphere_ana: int
    sphere_dem: int | None
    tan_theta: float
    regime: str
    reason: str = ""
    ana: dict = field(default_factory=dict)
    dem: dict = field(default_factory=dict)
    diff: dict = field(default_factory=dict)

    @property
    def compared(self) -> bool:
        return not self.reason


def first_impact(entry, scene, contact) -> FirstImpact:
    """Compare the first collision of ``entry`` (dem_runs.EntryRecord) with the scene's first DEM contact.

    ``contact`` is (e, μ, β0). Not compared, with the reason: no analytic collision; a simultaneous analytic
    contact (the single-contact law does not apply); a failed scene; no DEM contact; a DEM contact still open at the
    end; a different first sphere; no rebound velocity (an impact that leaves the grain on the sphere).
    """
    e, mu, beta0 = contact
    a = 0.5 * entry.d_s
    c0 = entry.collisions[0] if entry.collisions else None
    tan_theta = impact_tangent(entry.vector(0, "v"), entry.vector(0, "w"), entry.vector(0, "n"), a) if c0 else math.nan
    out = FirstImpact(index=entry.index, sphere_ana=c0["sphere"] if c0 else -1, sphere_dem=None, tan_theta=tan_theta,
                      regime=regime(tan_theta, e, mu, beta0) if c0 else "")
    dem = dem_runs.first_contact(scene)
    if dem is not None:
        out.sphere_dem = int(dem["bed_index"])
    if c0 is None:
        out.reason = "no analytic collision"
    elif c0["simultaneous"] > 1:
        out.reason = f"salt_core's first impact touches {c0['simultaneous']} spheres at once"
    elif scene.status == "failed":
        out.reason = f"DEM scene failed: {scene.message.splitlines()[0] if scene.message else 'no message'}"
    elif dem is None:
        out.reason = f"no DEM contact (scene ended {scene.status})"
    elif dem.get("v_after") is None:
        out.reason = f"DEM first contact with sphere {out.sphere_dem} still open at the end ({scene.status})"
    elif out.sphere_dem != out.sphere_ana:
        margin = " (margin sphere)" if dem["margin"] else ""
        out.reason = f"first sphere differs: salt_core {out.sphere_ana}, DEM {out.sphere_dem}{margin}"
    elif not portable.norm(entry.vector(0, "v_after")) > 0.0:
        out.reason = "salt_core's first impact leaves no rebound velocity (the grain stays on the sphere)"
    elif not portable.norm(dem["v_after"]) > 0.0:
        out.reason = "the DEM's first contact leaves no rebound velocity"
    if out.reason:
        return out
    out.ana = rebound_measures(entry.vector(0, "v"), entry.vector(0, "v_after"), entry.vector(0, "w_after"),
                               entry.vector(0, "n"))
    out.dem = rebound_measures(dem["v_before"], dem["v_after"], dem["w_after"], dem["normal"])
    out.diff = differences(out.dem, out.ana)
    return out


def sweep_differences(entries: dict, sweep, contact) -> dict:
    """Per contact time of the sweep: list of (regime, Δ rebound angle x–y [deg]) of the DEM against Walton's law
    applied to the DEM's own incoming state; entries whose first DEM contact is another sphere are left out."""
    return {tc: dem_own_differences(entries, rows, contact) for tc, rows in sweep.results.items()}


def dem_own_differences(entries: dict, rows, contact) -> list:
    """(regime, Δ rebound angle x–y [deg]) of the DEM against Walton's law applied to the DEM's own incoming state,
    for each (entry index, SceneResult) of ``rows`` whose first DEM contact is salt_core's first sphere: the error
    of the DEM itself at the scenes' contact time."""
    from salt_core.collision import walton_single

    e, mu, beta0 = contact
    got = []
    for i, res in rows:
        entry = entries[i]
        dem = dem_runs.first_contact(res)
        if (not entry.collisions or dem is None or dem.get("v_after") is None
                or dem["bed_index"] != entry.collisions[0]["sphere"] or entry.collisions[0]["simultaneous"] > 1):
            continue
        a = 0.5 * entry.d_s
        v1 = walton_single(*dem["v_before"], *dem["w_before"], *dem["normal"], a, e, mu, beta0)
        walton = rebound_measures(dem["v_before"], v1[0:3], v1[3:6], dem["normal"])
        measured = rebound_measures(dem["v_before"], dem["v_after"], dem["w_after"], dem["normal"])
        tan_theta = impact_tangent(entry.vector(0, "v"), entry.vector(0, "w"), entry.vector(0, "n"), a)
        got.append((regime(tan_theta, e, mu, beta0), _wrap_deg(measured["angle_xy"] - walton["angle_xy"])))
    return got


# --- statistics and figures ---------------------------------------------------------------------------------

def _median_abs(values):
    x = np.abs(np.asarray(values, dtype=float))
    x = x[np.isfinite(x)]
    return float(np.median(x)) if x.size else math.nan


def _fmt(x, digits=3):
    return "n/a" if not np.isfinite(x) else f"{x:.{digits}g}"


def _distribution_figure(compared):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(MEASURES), figsize=(16, 3.2))
    for ax, (key, (label, unit)) in zip(axes, MEASURES.items()):
        ana = [c.ana[key] for c in compared]
        dem = [c.dem[key] for c in compared]
        both = np.array(ana + dem, dtype=float)
        bins = np.histogram_bin_edges(both[np.isfinite(both)], bins=min(20, max(5, len(ana)))) if both.size else 5
        ax.hist(ana, bins=bins, histtype="step", lw=1.8, label="salt_core")
        ax.hist(dem, bins=bins, histtype="step", lw=1.8, ls="--", label="YADE")
        ax.set_xlabel(f"{label}" + (f" [{unit}]" if unit else ""))
        ax.set_ylabel("entries")
    axes[0].legend()
    fig.tight_layout()
    return figure_png(fig)


def _difference_figure(compared):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(MEASURES), figsize=(16, 3.2))
    for ax, (key, (label, unit)) in zip(axes, MEASURES.items()):
        groups = [[c.diff[key] for c in compared if c.regime == r and np.isfinite(c.diff[key])] for r in REGIMES]
        flat = np.array([x for g in groups for x in g], dtype=float)
        if flat.size:
            bins = np.histogram_bin_edges(flat, bins=min(20, max(5, flat.size)))
            ax.hist(groups, bins=bins, stacked=True, label=list(REGIMES))
        ax.axvline(0.0, color="k", lw=0.8)
        unit = "relative" if key == "spin" else unit
        ax.set_xlabel(f"Δ {label}" + (f" [{unit}]" if unit else ""))
        ax.set_ylabel("entries")
    axes[0].legend()
    fig.tight_layout()
    return figure_png(fig)


def _sweep_figure(sweep_diffs, main_tc, main_medians):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.4, 4.2))
    tcs = sorted(sweep_diffs)
    for r, marker in zip(REGIMES, ("o", "s")):
        med = [_median_abs([d for g, d in sweep_diffs[tc] if g == r]) for tc in tcs]
        ax.plot(tcs, med, marker=marker, label=f"{r}: DEM vs Walton on the DEM's incoming state")
        for tc in tcs:
            pts = [abs(d) for g, d in sweep_diffs[tc] if g == r]
            ax.plot([tc] * len(pts), pts, marker, ms=3, alpha=0.25, color=ax.lines[-1].get_color())
    for r, marker in zip(REGIMES, ("*", "P")):
        if np.isfinite(main_medians.get(r, math.nan)):
            ax.plot([main_tc], [main_medians[r]], marker, ms=12, mfc="none",
                    label=f"{r}: entry run, DEM vs salt_core")
    ax.set_xscale("log")
    ax.set_xlabel("contact time tc [s]")
    ax.set_ylabel("|Δ rebound angle, x–y plane| [deg]")
    ax.legend(fontsize=7)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    return figure_png(fig)


def run(preset, workdir) -> Section:
    """Compare first-collision rebounds of salt_core and YADE on the preset's entries; see the module docstring."""
    section = Section(key=KEY, title=TITLE)
    setup, dem_run = dem_runs.timed_entry_run(section, preset, workdir)
    with Timer(section.timings, "tc sweep (YADE, or cache)"):
        sweep = dem_runs.tc_sweep(preset, workdir, dem_run)
    dem_runs.record_timings(section, {**dem_run.timings, **sweep.timings}, dem_run.cached)
    return analyse(section, setup, dem_run, sweep)


def analyse(section, setup, dem_run, sweep=None) -> Section:
    """The tables, figures and checks of the part on ``dem_run``'s pairs (a dem_runs.DemRun, with ``setup`` its
    DemSetup) and the contact-time ``sweep`` (a dem_runs.SweepRun, or None: no sweep); fills ``section``."""
    from salt_core.collision import transition_angle
    from salt_core.params import params_from_dict

    p = dem_run.params
    contact = (p["contact"]["restitution"], p["contact"]["friction"], p["contact"]["beta0"])
    theta_c = math.degrees(transition_angle(*contact))

    with Timer(section.timings, "analysis and figures"):
        impacts = [first_impact(pair.entry, pair.scene, contact) for pair in dem_run.pairs]
        compared = [c for c in impacts if c.compared]
        skipped = [c for c in impacts if not c.compared]
        by_regime = {r: [c for c in compared if c.regime == r] for r in REGIMES}
        medians = {r: {k: _median_abs([c.diff[k] for c in by_regime[r]]) for k in MEASURES} for r in REGIMES}
        entries = {pair.entry.index: pair.entry for pair in dem_run.pairs}
        sweep_diffs = sweep_differences(entries, sweep, contact) if sweep is not None else {}
        sweep_medians = {tc: {r: _median_abs([d for g, d in rows if g == r]) for r in REGIMES} | {
            "all": _median_abs([d for _, d in rows])} for tc, rows in sweep_diffs.items()}

        rows = []
        for r in REGIMES:
            for k, (label, unit) in MEASURES.items():
                vals = [c.diff[k] for c in by_regime[r]]
                mean, _, lo, hi, n = mean_ci(vals)
                unit = "relative" if k == "spin" else unit
                rows.append([r, f"Δ {label}", unit, n, _fmt(mean), f"[{_fmt(lo)}, {_fmt(hi)}]",
                             _fmt(medians[r][k])])
        section.tables.append(Table(
            title="DEM − salt_core at the first collision, by regime",
            columns=["regime", "quantity", "unit", "n", "mean", "95 % CI of the mean", "median |Δ|"], rows=rows,
            caption=f"Regime from salt_core's Walton law: sliding when tan θ > tan θc, θc = {theta_c:.2f}°. "
                    "Spin: (|ω'|_DEM − |ω'|_salt_core)/|ω'|_salt_core."))
        section.tables.append(Table(
            title="Entries not compared",
            columns=["entry", "salt_core first sphere", "DEM first sphere", "reason"],
            rows=[[c.index, c.sphere_ana, "-" if c.sphere_dem is None else c.sphere_dem, c.reason]
                  for c in skipped],
            caption=f"{len(skipped)} of {len(impacts)} entries."))
        section.tables += [] if sweep is None else [Table(
            title="Contact-time sweep: median |Δ rebound angle, x–y plane| [deg]",
            columns=["tc [s]", "dt [s]", "n", "sliding", "no-slip", "all"],
            rows=[[f"{tc:g}", f"{tc / setup.sweep_dt_fraction:g}", len(sweep_diffs[tc]), _fmt(m["sliding"]),
                   _fmt(m["no-slip"]), _fmt(m["all"])] for tc, m in sorted(sweep_medians.items())],
            caption="DEM against Walton's law on the DEM's own incoming state, first collision of the first "
                    f"{setup.n_sweep} entries, each scene started {dem_runs.SWEEP_LEAD:g} d_s before the contact.")]
        if compared:
            section.figures.append(Figure(
                "Rebound quantities at the first collision", _distribution_figure(compared),
                f"salt_core (solid) and YADE (dashed), {len(compared)} entries hitting the same first sphere."))
            section.figures.append(Figure(
                "DEM − salt_core at the first collision", _difference_figure(compared),
                "Stacked by regime (salt_core's Walton law on the analytic incoming state)."))
        if sweep_diffs:
            section.figures.append(Figure(
                "How the DEM difference shrinks with the contact time",
                _sweep_figure(sweep_diffs, setup.tc, {r: medians[r]["angle_xy"] for r in REGIMES}),
                f"Lines: median over the first {setup.n_sweep} entries, dots: single entries; dt = tc/"
                f"{setup.sweep_dt_fraction:g}. Stars: the entry run at tc = {setup.tc:g} s (dt = tc/"
                f"{setup.dt_fraction:g}) against salt_core."))

    section.checks.append(_sliding_check(by_regime, medians, dem_run, setup, contact))
    tcs = sorted(sweep_medians)
    if len(tcs) >= 2:
        small, large = sweep_medians[tcs[0]]["all"], sweep_medians[tcs[-1]]["all"]
        section.checks.append(Check(
            name="the DEM difference shrinks with the contact time",
            value=f"median |Δ| {_fmt(large)}° at tc = {tcs[-1]:g} s, {_fmt(small)}° at tc = {tcs[0]:g} s",
            tolerance="smaller at the smallest tc than at the largest",
            passed=bool(np.isfinite(small) and np.isfinite(large) and small < large),
            detail="DEM against Walton's law on the DEM's incoming state"))

    n, n_slide, med_slide = len(impacts), len(by_regime["sliding"]), medians["sliding"]["angle_xy"]
    sweep_text = ", ".join(f"{_fmt(sweep_medians[tc]['all'])}° at {tc:g} s" for tc in sorted(sweep_medians,
                                                                                           reverse=True))
    section.summary = (
        f"{n} bed entries of salt_core runs at u* = {setup.u_star:g} m/s ({_case_text(p)}, dry "
        f"impacts) were followed in YADE (ViscElMat, tc = {setup.tc:g} s, dt = tc/{setup.dt_fraction:g}). "
        f"{len(compared)} hit the same bed sphere first in both models ({n_slide} sliding, "
        f"{len(by_regime['no-slip'])} no-slip by salt_core's Walton law, θc = {theta_c:.1f}°); {len(skipped)} did "
        f"not and are listed. Median |Δ rebound angle| in the x–y plane: {_fmt(med_slide)}° sliding, "
        f"{_fmt(medians['no-slip']['angle_xy'])}° no-slip; to the tangent plane: "
        f"{_fmt(medians['sliding']['angle_tangent'])}° and {_fmt(medians['no-slip']['angle_tangent'])}°; "
        f"median |Δ speed ratio| {_fmt(medians['sliding']['speed_ratio'])} and "
        f"{_fmt(medians['no-slip']['speed_ratio'])}; median relative |Δ spin| "
        f"{_fmt(medians['sliding']['spin'])} and {_fmt(medians['no-slip']['spin'])}. "
        + (f"Against Walton's law on its own incoming state the DEM's median |Δ rebound angle| is {sweep_text}."
           if sweep_text else "")
        + (" The YADE runs were read from the cache." if dem_run.cached else ""))
    section.parameters = {
        "u* [m/s]": setup.u_star, "transport stage u*/u*c": round(params_from_dict(p).transport_stage, 4),
        **dem_runs.case_parameters(p),
        "e, mu, beta0": contact, "theta_c [deg]": round(theta_c, 3), "entries": setup.n_entries,
        "tc [s]": setup.tc, "dt [s]": setup.dt, "t_max [s]": setup.t_max, "margin rings": setup.margin_rings,
        "contact inertia": setup.contact_inertia, "sweep tc [s]": list(setup.sweep_tcs),
        "sweep entries": setup.n_sweep, "sweep dt": f"tc/{setup.sweep_dt_fraction:g}",
        "sweep lead [d_s]": dem_runs.SWEEP_LEAD,
        "YADE steps (entry run)": int(dem_run.timings.get("YADE scene steps", 0)),
    }
    section.seeds = {"bed entries (SeedSequence entropy, key 'dem_runs')": dem_run.seed_entropy}
    return section


def _sliding_check(by_regime, medians, dem_run, setup, contact) -> Check:
    """The median |Δ rebound angle| of the sliding entries lies below SLIDING_TOLERANCE_DEG plus the DEM's own
    error at the run's contact time (the DEM against Walton's law on its own incoming state, same scenes): pass
    when its distribution-free 95 % interval lies below, fail when it lies above, else undecided."""
    sliding = by_regime["sliding"]
    entries = {pair.entry.index: pair.entry for pair in dem_run.pairs}
    scenes = {pair.entry.index: pair.scene for pair in dem_run.pairs}
    own = dem_own_differences(entries, [(c.index, scenes[c.index]) for c in sliding], contact)
    own_median = _median_abs([d for _, d in own])
    limit = SLIDING_TOLERANCE_DEG + (own_median if math.isfinite(own_median) else 0.0)
    n = len(sliding)
    exceed = sum(not abs(c.diff["angle_xy"]) < limit for c in sliding)
    return Check(
        name="median |Δ rebound angle (x–y plane)|, sliding regime",
        value=f"{_fmt(medians['sliding']['angle_xy'])}° over {n} entries ({exceed} at or above {_fmt(limit)}°)",
        tolerance=f"< {SLIDING_TOLERANCE_DEG:g}° + the DEM's own error at tc = {setup.tc:g} s "
                  f"({_fmt(own_median)}° over {len(own)} entries: the DEM against Walton's law on its own incoming "
                  f"state) = {_fmt(limit)}°, for the 95 % interval of the median (fails when it lies above)",
        passed=median_below_verdict(exceed, n), needed=median_below_entries(exceed, n),
        detail=f"tc = {setup.tc:g} s, dt = {setup.dt:g} s; no-slip regime: "
               f"{_fmt(medians['no-slip']['angle_xy'])}° over {len(by_regime['no-slip'])} entries")


def _case_text(params: dict) -> str:
    changed = dem_runs.case_parameters(params)["case: salt_core parameters other than the defaults"]
    return "other parameters at their defaults" if changed == "none" else f"the case {changed}"
