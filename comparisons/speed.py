"""Report part: speed against error of salt_core's compiled loop, of the solve_ivp path, and of YADE.

Three work–precision measurements, each against its own exact reference:

- **salt_core** at relative tolerances 1e-4 … 1e-10: saltation runs at u* = 0.1 m/s (transport stage ~1.5, other
  parameters at their defaults), each replayed on its own bed by :func:`salt_core.reference.replay` with DOP853 at
  rtol 1e-12, resynchronised at every collision (so each flight starts from the run's take-off and the difference is
  the error of that flight, its landing and its rebound, not the bed's amplification of earlier errors). Errors per
  jump: |ΔL|/L, |ΔH|/H and |Δθ|/θ, θ the rebound angle at the landing (post-collision velocity to the horizontal),
  against the time per jump of the run (the fastest of a few repeats, compiled code warm). Times of salt_core and
  solve_ivp are the CPU time of this single-threaded process: the wall time on an idle core, and robust to the
  other processes of a shared machine.
- **solve_ivp** (DOP853 and RK45 at a few rtols): the default-tolerance salt_core runs replayed the same way, errors
  against their DOP853 rtol 1e-12 replay, time per replayed jump.
- **YADE**: one oblique impact of the saltating sphere on one fixed bed sphere, no gravity and no fluid, over the
  contact time tc and the time step tc/k of ViscElMat (en and et calibrated to salt_core's e, μ, β0,
  :class:`yade_scenes.spec.ContactLaw`). Error of the rebound angle (to the tangent plane) and of the speed ratio
  |v'|/|v| against Walton's impulse :func:`salt_core.collision.walton_single` on the DEM's own incoming state,
  against the wall time of the scene inside YADE (``SceneResult.wall_time``; one YADE process, whose start-up is
  reported apart, running beside this process's salt_core and solve_ivp timing, each on a core of its own). One
  impact slides (45° from the normal), one sticks (15°); the transition is at 30° for the default e and μ.

Two ratios of times measured side by side: salt_core's floor share (its steady-rate runs' integrator steps, each
timed in this process, over the runs' time: :func:`step_floor`), and YADE's cost per step on the cross-check
scheme's entries against its bare step on the same scenes (:func:`bare_costs`).
"""

from __future__ import annotations

import dataclasses
import functools
import math
from types import SimpleNamespace
import time
from concurrent.futures import ProcessPoolExecutor

import numpy as np

from comparisons import dem_runs
from comparisons.sections import Check, Figure, Section, Table, Timer, figure_png
from salt_core import layouts as lay
from salt_core import portable
from salt_core.collision import walton_single
from salt_core.params import SaltationParams
from salt_core.reference import jump_differences, replay
from salt_core.saltation import bed_entries, simulate
from yade_scenes.runner import run_scenes
from yade_scenes.spec import BedSphere, ContactLaw, SceneSpec

KEY = "speed"
TITLE = "Speed against error"
#: the part whose DEM run this one times against salt_core, when it ran before it in this report
USES = ("rebound",)

U_STAR = 0.1                           # m/s
REFERENCE = ("DOP853", 1e-12)          # the exact reference of every error here
ACCEPTANCE = 1e-5                      # project acceptance: jump length and height, relative
TARGET_RATIO = 100.0                   # project target: salt_core faster than solve_ivp by this factor
IMPACT_ANGLES = {"sliding": 45.0, "sticking": 15.0}   # deg from the normal
TIMING_REPEATS = 3
STEADY_REPEATS = 10   # the steady rate times 0.03 s of runs at the quick preset: its rounds are cheap
SALT_RTOLS = (1e-4, 1e-5, 1e-6, 1e-7, 1e-8, 1e-9, 1e-10)
MEASURES = (("length", "jump length |ΔL|/L"), ("height", "jump height |ΔH|/H"),
            ("rebound_angle", "rebound angle |Δθ|/θ"))


def _sizes(preset):
    return {
        "seeds": preset.pick(tiny=2, quick=4, full=12),
        "jumps": preset.pick(tiny=4, quick=15, full=60),
        "rate_jumps": preset.pick(tiny=30, quick=300, full=1000),
        "salt_rtols": preset.pick(tiny=(1e-4, 1e-6, 1e-8), quick=SALT_RTOLS, full=SALT_RTOLS),
        # (and salt_core's default rtol, always: the like-for-like ratio is taken there)
        "ivp_rtols": preset.pick(tiny=(), quick=(1e-6, 1e-8, 1e-10),
                                 full=(1e-5, 1e-6, 1e-7, 1e-8, 1e-9, 1e-10, 1e-11)),
        "tcs": preset.pick(tiny=(1e-4, 1e-5), quick=(1e-4, 3e-5, 1e-5, 3e-6), full=(1e-4, 3e-5, 1e-5, 3e-6, 1e-6)),
        "dt_fractions": preset.pick(tiny=(20, 50), quick=(20, 50, 200), full=(20, 50, 100, 200, 500)),
        "dem_entries": preset.pick(tiny=2, quick=6, full=40),
    }


def _pooled(diffs):
    """Concatenate the per-jump differences of several runs (dicts of salt_core.reference.jump_differences)."""
    keys = [key for key, _ in MEASURES] + ["landing_incidence"]
    return {key: np.concatenate([d[key] for d in diffs]) if diffs else np.empty(0) for key in keys}


def _stats(values):
    """(median, max) of finite values, NaN when there are none."""
    x = np.asarray(values, dtype=float)
    x = x[np.isfinite(x)]
    return (float(np.median(x)), float(np.max(x))) if x.size else (math.nan, math.nan)


def fastest_runs(params, seeds, repeats=TIMING_REPEATS):
    """The runs of ``params`` from the ``seeds`` (ints or SeedSequences) and the fastest CPU time [s] of each over
    ``repeats`` rounds. A run takes milliseconds, so the fastest of its repeats rides out bursts of machine noise;
    the rounds go through all the seeds in turn, so that the repeats of one run are spread over the whole
    measurement rather than over one burst (with the repeats of each run back to back, the report's steady rate
    read 23 000 jumps/s in two of four runs and 34 000-36 000 in the others, on the same code)."""
    runs = [None] * len(seeds)
    best = [math.inf] * len(seeds)
    for _ in range(repeats):
        for k, seed in enumerate(seeds):
            t0 = time.process_time()
            runs[k] = simulate(params, np.random.default_rng(seed), record_path=False)
            best[k] = min(best[k], time.process_time() - t0)
    return runs, best


BARE_TARGET = 2.0    # project target: YADE's scenes as the scene script runs them against YADE's bare step
FLOOR_TARGET = 0.75   # project target: the share of a jump's time that its integrator steps alone take
KERNEL_CALLS = 200_000
KERNEL_REPEATS = 5


@functools.lru_cache(maxsize=1)
def _timing_kernels():
    """Compiled loops that time one Dormand–Prince step and one right-hand side from given states (numba; built
    on first use, a second or two, then kept for the process)."""
    import numba

    from salt_core.integrate import dp5_step
    from salt_core.motion import MODE_FREE, N_CTX, rhs

    @numba.njit
    def time_steps(n, states, model, atol, rtol, h):
        ctx = np.zeros(N_CTX)
        f0 = np.empty(states.shape)
        for k in range(states.shape[0]):
            rhs(MODE_FREE, states[k], model, ctx, f0[k])
        K = np.empty((7, states.shape[1]))
        y_new = np.empty(states.shape[1])
        work = np.empty(states.shape[1])
        acc = 0.0
        for i in range(n):
            k = i % states.shape[0]
            acc += dp5_step(MODE_FREE, states[k], f0[k], h, model, ctx, atol, rtol, K, y_new, work)
        return acc   # (returned, so that no step is optimised away)

    @numba.njit
    def time_rhs(n, states, model):
        ctx = np.zeros(N_CTX)
        out = np.empty(states.shape[1])
        acc = 0.0
        for i in range(n):
            rhs(MODE_FREE, states[i % states.shape[0]], model, ctx, out)
            acc += out[3]
        return acc

    return time_steps, time_rhs


def _flight_states(runs):
    """The ends of the runs' free flights: every take-off (after a collision) and every entry into the bed zone, so
    that the drag law is timed on both sides of Re = 1000 as the runs meet them."""
    take_offs = [np.concatenate([c[lay.COLL_X:lay.COLL_Z + 1], c[lay.COLL_VX_AFTER:lay.COLL_WZ_AFTER + 1]])
                 for r in runs for c in r.collisions]
    entries = [s[lay.SECT_X:lay.SECT_X + 9] for r in runs for s in r.sectors]
    return np.ascontiguousarray(take_offs + entries)


def _per_call(fun, *args):
    """Seconds per call of a timing loop: the fastest of KERNEL_REPEATS runs of KERNEL_CALLS calls (CPU time)."""
    fun(10, *args)
    best = math.inf
    for _ in range(KERNEL_REPEATS):
        t0 = time.process_time()
        fun(KERNEL_CALLS, *args)
        best = min(best, time.process_time() - t0)
    return best / KERNEL_CALLS


def step_floor(runs, params, seconds):
    """Where the time of ``runs`` (of ``params``, which took ``seconds`` of CPU time) goes: their integrator steps
    per jump (rejected ones included), the cost of one Dormand–Prince step and of one right-hand side on the
    states of their flights, and the share of the runs' time that their steps alone would take (the floor share:
    1 would be a loop with no cost but its steps). The step is timed in this process, beside the runs."""
    from salt_core.saltation import absolute_tolerances, model_vector

    n_jumps = sum(len(r.jumps) for r in runs)
    steps = sum(r.counters["steps"] + r.counters["rejected_steps"] for r in runs)
    states = _flight_states(runs)
    model, atol = model_vector(params), absolute_tolerances(params)
    time_steps, time_rhs = _timing_kernels()
    t_step = _per_call(time_steps, states, model, atol, params.numerics.rtol, 2e-3)
    t_rhs = _per_call(time_rhs, states, model)
    return SimpleNamespace(jumps=n_jumps, steps_per_jump=steps / max(n_jumps, 1), t_step=t_step, t_rhs=t_rhs,
                           t_jump=seconds / max(n_jumps, 1), share=steps * t_step / seconds)


def salt_core_point(params, seeds, truth_method, truth_rtol):
    """salt_core runs at ``params`` from the seeds (SeedSequences), their replays, and the timing.

    Returns (runs, replays, seconds per jump, pooled differences, statuses of the replays).
    """
    runs, best = fastest_runs(params, seeds)
    n_jumps = sum(len(r.jumps) for r in runs)
    refs = [replay(r, method=truth_method, rtol=truth_rtol, resync=True) for r in runs]
    diffs = [jump_differences(r, f) for r, f in zip(runs, refs)]
    return runs, refs, sum(best) / max(n_jumps, 1), _pooled(diffs), [f.status for f in refs]


def steady_rate(params, seeds, jumps):
    """Jumps per CPU second of salt_core alone over runs of ``jumps`` jumps from the seeds, released at the fluid
    velocity (so that the release and the shell's per-run cost weigh little): the fastest of STEADY_REPEATS rounds
    (:func:`fastest_runs`); the jumps, and where their time goes (:func:`step_floor`)."""
    p = params.replace(start={"velocity_rel": 1.0}, numerics={"max_jumps": jumps})
    runs, best = fastest_runs(p, seeds, STEADY_REPEATS)
    n_jumps = sum(len(run.jumps) for run in runs)
    return n_jumps / sum(best), n_jumps, step_floor(runs, p, sum(best))


def ivp_point(runs, truths, method, rtol):
    """The solve_ivp replay of ``runs`` at (method, rtol): seconds per replayed jump and differences to ``truths``."""
    t0 = time.process_time()
    refs = [replay(r, method=method, rtol=rtol, resync=True) for r in runs]
    cpu = time.process_time() - t0
    n_jumps = sum(len(f.jumps) for f in refs)
    diffs = [jump_differences(f, t) for f, t in zip(refs, truths)]
    return cpu / max(n_jumps, 1), _pooled(diffs), [f.status for f in refs]


def impact_scenes(params, speed, tcs, dt_fractions):
    """SceneSpecs of one impact per (regime, tc, k): speed [m/s] at IMPACT_ANGLES from the normal, dt = tc/k."""
    d_s, d_b = params.particle.diameter, params.bed.diameter
    gap = 1e-3 * d_s
    specs, keys = [], []
    for regime, angle in IMPACT_ANGLES.items():
        th = math.radians(angle)
        state0 = (0.0, 0.5 * (d_s + d_b) + gap, 0.0, speed * math.sin(th), -speed * math.cos(th), 0.0, 0.0, 0.0, 0.0)
        for tc in tcs:
            law = ContactLaw(kind="viscel", e=params.contact.restitution, mu=params.contact.friction,
                             beta0=params.contact.beta0, tc=tc)
            for k in dt_fractions:
                specs.append(SceneSpec(name=f"{regime}-tc{tc:.0e}-k{k}", d_s=d_s, rho_s=params.particle.density,
                                       state0=state0, bed=(BedSphere(index=0, centre=(0.0, 0.0, 0.0), d=d_b),),
                                       gravity=(0.0, 0.0, 0.0), contact=law, dt=tc / k,
                                       t_max=2.0 * gap / (speed * math.cos(th)) + 5.0 * tc,
                                       stop_after_collisions=1))
                keys.append((regime, tc, k))
    return specs, keys


def impact_errors(result, params):
    """(|Δ rebound angle| [deg], |Δ speed ratio| relative) of one DEM impact against Walton's law, or None."""
    if result.status == "failed" or not result.collisions or result.collisions[0].get("v_after") is None:
        return None
    c = result.collisions[0]
    n = np.asarray(c["normal"], dtype=float)
    v_in = np.asarray(c["v_before"], dtype=float)
    out = walton_single(*v_in, *c["w_before"], *n, 0.5 * params.particle.diameter, params.contact.restitution,
                        params.contact.friction, params.contact.beta0)

    def angle_ratio(v):
        v = np.asarray(v, dtype=float)
        speed = portable.norm(v)
        return math.degrees(math.asin(max(-1.0, min(1.0, portable.dot(v, n) / speed)))), speed / portable.norm(v_in)

    th_dem, r_dem = angle_ratio(c["v_after"])
    th_w, r_w = angle_ratio(out[0:3])
    return abs(th_dem - th_w), abs(r_dem - r_w) / r_w


#: The DEM schemes of the work-precision table: (label, tc [s], dt = tc/k, dt_free [s] or None, near_force_steps,
#: force_interval [s]). The first is the every-step loop (every step at dt, the fluid force at every step), the cost
#: reference; with dt_free set, the fluid force is refreshed every force_interval of free flight (held over its
#: steps at their mean time) and every near_force_steps steps near the bed (SceneSpec).
DEM_SCHEMES = (
    ("every step", 3e-5, 50, None, 1, 0.0),
    ("cross-check", 3e-5, 50, 1e-5, 1, 1e-4),
    ("dt_free 1e-5, force every free step", 3e-5, 50, 1e-5, 1, 1e-5),
    ("dt_free 1e-5, force every 4th near step", 3e-5, 50, 1e-5, 4, 1e-5),
    ("dt_free 1e-5, force every 16th near step", 3e-5, 50, 1e-5, 16, 1e-5),
    ("dt_free 5e-5", 3e-5, 50, 5e-5, 1, 5e-5),
    ("dt_free 5e-5, force every 4th near step", 3e-5, 50, 5e-5, 4, 5e-5),
    ("tc 1e-4", 1e-4, 50, 1e-5, 1, 1e-4),
    ("tc 1e-5", 1e-5, 50, 1e-5, 1, 1e-4),
    ("dt tc/20", 3e-5, 20, 1e-5, 1, 1e-4),
    ("dt tc/200", 3e-5, 200, 1e-5, 1, 1e-4),
)


def dem_entry_scenes(params, entries, seeds, schemes=DEM_SCHEMES):
    """The first collision of each bed entry (``salt_core.saltation.BedEntry``), from zone entry, under each scheme:
    (specs, scheme index per spec). Exported as the DEM cross-check exports them (a margin ring, contact inertia
    M); each scene ends after its first contact."""
    from yade_scenes.export import scene_from_bed_entry

    specs, owner = [], []
    for j, (label, tc, k, dt_free, near, held) in enumerate(schemes):
        for n, (entry, seed) in enumerate(zip(entries, seeds)):
            spec = scene_from_bed_entry(entry, params, name=f"wp{j}-e{n}", margin_seed=seed, tc=tc, dt=tc / k,
                                        t_max=0.25, contact_inertia="M", dt_free=dt_free,
                                        force_interval=held, near_force_steps=near)
            specs.append(dataclasses.replace(spec, stop_after_collisions=1))
            owner.append(j)
    return specs, owner


def dem_work_precision(results, owner, params, schemes=DEM_SCHEMES) -> list:
    """One row per scheme: entries, steps and YADE wall time per entry and per step, the rebound-angle and
    rebound-speed errors of the first collision against Walton's impulse on the DEM's incoming state
    (:func:`impact_errors`; median and p95), and the cost per entry relative to the first scheme's."""
    rows = []
    for j, (label, tc, k, dt_free, near, held) in enumerate(schemes):
        mine = [r for r, o in zip(results, owner) if o == j]
        errors = [e for e in (impact_errors(r, params) for r in mine) if e is not None]
        steps = sum(r.n_steps for r in mine)
        wall = sum(r.wall_time for r in mine)
        rows.append({"label": label, "tc": tc, "k": k, "dt_free": dt_free, "near": near, "held": held,
                     "entries": len(mine),
                     "compared": len(errors), "steps": steps / max(len(mine), 1),
                     "entry": wall / max(len(mine), 1), "step": wall / max(steps, 1),
                     "angle": [e[0] for e in errors], "ratio": [e[1] for e in errors]})
    for row in rows:
        row["cheaper"] = rows[0]["entry"] / row["entry"] if row["entry"] > 0 else math.nan
    return rows


def _median_p95(values, spec):
    return "n/a" if not values else f"{np.median(values):{spec}} / {np.percentile(values, 95):{spec}}"


def _work_precision_figure(salt, ivp):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(MEASURES), figsize=(15, 4.2))
    for ax, (key, label) in zip(axes, MEASURES):
        x = [p["time"] for p in salt]
        y = [_stats(p["diff"][key])[0] for p in salt]
        ax.loglog(x, y, "o-", color="C0", label="salt_core (median)")
        ax.loglog(x, [_stats(p["diff"][key])[1] for p in salt], "o", color="C0", alpha=0.4, mfc="none",
                  label="salt_core (largest)")
        for xi, yi, p in zip(x, y, salt):
            if np.isfinite(yi):
                ax.annotate(f"{p['rtol']:.0e}", (xi, yi), fontsize=7, xytext=(3, 3), textcoords="offset points")
        for method, colour in (("DOP853", "C1"), ("RK45", "C2")):
            pts = [p for p in ivp if p["method"] == method]
            ax.loglog([p["time"] for p in pts], [_stats(p["diff"][key])[0] for p in pts], "s-", color=colour,
                      label=f"solve_ivp {method} (median)")
            for p in pts:
                m = _stats(p["diff"][key])[0]
                if np.isfinite(m):
                    ax.annotate(f"{p['rtol']:.0e}", (p["time"], m), fontsize=7, xytext=(3, -9),
                                textcoords="offset points", color=colour)
        ax.axhline(ACCEPTANCE, color="k", lw=0.8, ls="--")
        ax.set_xlabel("CPU time per jump, one core [s]")
        ax.set_ylabel(f"relative error, {label}")
        ax.set_title(label)
        ax.grid(True, which="both", alpha=0.3)
    axes[0].legend(fontsize=7)
    fig.tight_layout()
    return fig


def _yade_figure(yade_rows):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(2, 2, figsize=(11, 8))
    ks = sorted({r["k"] for r in yade_rows})
    for col, key, label in ((0, "angle", "|Δ rebound angle| [deg]"), (1, "ratio", "|Δ speed ratio| / ratio")):
        for j, k in enumerate(ks):
            for regime, marker in (("sliding", "o-"), ("sticking", "s--")):
                pts = sorted((r for r in yade_rows if r["k"] == k and r["regime"] == regime and r[key] is not None),
                             key=lambda r: -r["tc"])
                if not pts:
                    continue
                err = [max(r[key], 1e-16) for r in pts]
                axes[0, col].loglog([r["tc"] for r in pts], err, marker, color=f"C{j}", label=f"{regime}, dt = tc/{k}")
                axes[1, col].loglog([r["wall"] for r in pts], err, marker, color=f"C{j}")
                for r, e in zip(pts, err):
                    axes[1, col].annotate(f"{r['tc']:.0e}", (r["wall"], e), fontsize=7, xytext=(3, 3),
                                          textcoords="offset points")
        axes[0, col].set_xlabel("contact time tc [s]")
        axes[1, col].set_xlabel("YADE wall time per impact [s] (start-up excluded; labels: tc [s])")
        for row in (0, 1):
            axes[row, col].set_ylabel(label)
            axes[row, col].grid(True, which="both", alpha=0.3)
    axes[0, 0].legend(fontsize=7)
    axes[0, 0].set_title("rebound angle against Walton's impulse")
    axes[0, 1].set_title("speed ratio against Walton's impulse")
    fig.tight_layout()
    return fig


def _dem_costs(uses):
    """Costs of the report's DEM cross-check run, when the rebound part ran before this one in this report
    (``uses``: key -> Section): seconds per entry and per step in YADE (inside the scenes), per entry in salt_core
    on the same exported beds; None otherwise."""
    rebound = (uses or {}).get("rebound")
    if rebound is None:
        return None

    def timing(name):
        return rebound.timings.get(name, rebound.timings.get(f"{name} (cached run)", math.nan))

    n = rebound.parameters.get("entries", 0)
    steps = rebound.parameters.get("YADE steps (entry run)", 0)
    yade, salt = timing("YADE scene seconds"), timing("salt_core on the exported beds")
    if not n or not (math.isfinite(yade) and math.isfinite(salt)):
        return None
    return {"n": n, "yade_entry": yade / n, "yade_step": yade / max(steps, 1.0), "salt_entry": salt / n,
            "ratio": yade / salt}


def yade_timing(impacts, wp_specs, workdir, bare_of=()):
    """(SceneResults of ``impacts`` and then ``wp_specs``, YADE's start-up [s], wall time [s], the bare costs of the
    entries ``bare_of`` (indices into ``wp_specs``; :func:`bare_costs`)) from YADE processes run from a process of
    its own beside the report's salt_core and solve_ivp timing (each on its own core). Its first scene, a copy of
    the first impact, pays the first-call costs inside YADE and is left out."""
    warm = dataclasses.replace(impacts[0], name="warm-up")
    t0 = time.perf_counter()
    results = run_scenes([warm] + list(impacts) + list(wp_specs), workdir, processes=1, timeout=120.0,
                         reuse=False, local=True)   # timed here: never read from the cache, never sent elsewhere
    wall = time.perf_counter() - t0
    wp_results = results[1 + len(impacts):]
    try:
        bare = bare_costs([wp_specs[i] for i in bare_of], [wp_results[i] for i in bare_of], workdir)
    except Exception:   # (the floor's measurement failing loses nothing measured before it)
        bare = None
    return results[1:], max(0.0, wall - sum(r.wall_time for r in results)), wall, bare


def bare_costs(specs, results, workdir):
    """YADE's bare step on the scenes ``specs`` that gave ``results``: each built again and stepped by plain
    ``O.step()`` as many times as its run took (SceneSpec.bare_steps), in one YADE process. Returns (seconds per
    step of the runs as the scene script ran them, less the scene's build, which the bare run times; seconds per
    bare step), or None if none ran."""
    ran = [(s, r) for s, r in zip(specs, results) if r.n_steps > 0 and r.status != "failed"]
    if not ran:
        return None
    bare = [dataclasses.replace(s, name=f"{s.name}-bare", bare_steps=r.n_steps) for s, r in ran]
    done = run_scenes(bare, workdir, processes=1, timeout=120.0, reuse=False, local=True)
    steps = sum(r.n_steps for _, r in ran)
    bare_seconds = sum(r.counters.get("bare_seconds", math.nan) for r in done)
    build_seconds = sum(r.counters.get("build_seconds", math.nan) for r in done)
    return (sum(r.wall_time for _, r in ran) - build_seconds) / steps, bare_seconds / steps


def _fmt(x, spec=".2e"):
    return "n/a" if x is None or not np.isfinite(x) else format(x, spec)


def run(preset, workdir, uses=None) -> Section:
    section = Section(key=KEY, title=TITLE)
    m = _measure(preset, workdir, section)
    with Timer(section.timings, "analysis and figures"):
        verdicts = _checks(section, m, uses)
        _tables_and_figures(section, m)
        _summary(section, m, verdicts)
    return section


def _measure(preset, workdir, section):
    """Every timing and error of the part: salt_core over rtol, solve_ivp, YADE beside them, the steady rate."""
    size = _sizes(preset)
    base = SaltationParams().replace(flow={"u_star": U_STAR}, numerics={"max_jumps": size["jumps"]})
    default_rtol = base.numerics.rtol
    ss = preset.seed_sequence(KEY)
    seeds = ss.spawn(size["seeds"])

    # ---- salt_core over its tolerance, with YADE's scenes beside it -------------------------------------------
    salt, default_runs, default_truths = [], None, None
    yade_rows, yade_error, startup, wp_rows, yade_job, bare = [], "", math.nan, [], None, None
    dem_params = dem_runs.dem_params()
    wp_seeds = ss.spawn(size["dem_entries"] + 1)
    wp_entries = bed_entries(dem_params, np.random.default_rng(wp_seeds[0]), size["dem_entries"])
    pool = ProcessPoolExecutor(max_workers=1)
    try:
        with Timer(section.timings, "salt_core over rtol (runs, timing and their DOP853 replays)"):
            # compile (or load) the kernels outside the timing
            simulate(base.replace(numerics={"max_jumps": 1}), 0, record_path=False)
            # the default rtol first: its landings set the impact speed of YADE's scenes, which then run beside
            # the rest of this process's timing
            for rtol in [default_rtol] + sorted(set(size["salt_rtols"]) - {default_rtol}, reverse=True):
                p = base.replace(numerics={"rtol": rtol})
                runs, truths, t_jump, diff, statuses = salt_core_point(p, seeds, *REFERENCE)
                salt.append({"rtol": rtol, "time": t_jump, "diff": diff, "statuses": statuses,
                             "jumps": sum(len(r.jumps) for r in runs)})
                if rtol == default_rtol:
                    default_runs, default_truths = runs, truths
                    coll = np.concatenate([r.collisions for r in default_runs])
                    landing_speed = float(np.median(portable.norms(coll[:, lay.COLL_VX:lay.COLL_VZ + 1])))
                    specs, keys = impact_scenes(base, landing_speed, size["tcs"], size["dt_fractions"])
                    wp_specs, wp_owner = dem_entry_scenes(dem_params, wp_entries, wp_seeds[1:])
                    yade_job = pool.submit(yade_timing, specs, wp_specs, workdir / "yade",
                                           [i for i, o in enumerate(wp_owner) if DEM_SCHEMES[o][0] == "cross-check"])
            salt.sort(key=lambda point: point["rtol"], reverse=True)

        # ---- the solve_ivp path on the default runs ------------------------------------------------------------
        ivp = []
        with Timer(section.timings, "solve_ivp replays (DOP853, RK45)"):
            for method in ("DOP853", "RK45"):
                for rtol in sorted(set(size["ivp_rtols"]) | {default_rtol}, reverse=True):
                    t_jump, diff, statuses = ivp_point(default_runs, default_truths, method, rtol)
                    ivp.append({"method": method, "rtol": rtol, "time": t_jump, "diff": diff, "statuses": statuses})

        # ---- YADE: one impact over tc and dt, and the work-precision entries ------------------------------------
        with Timer(section.timings, "waiting for YADE after the solve_ivp replays"):
            try:
                results, startup, wall, bare = yade_job.result()
                section.timings["YADE impacts and work-precision entries (one process, beside the above)"] = wall
                wp_rows = dem_work_precision(results[len(specs):], wp_owner, dem_params)
                for (regime, tc, k), res in zip(keys, results[:len(specs)]):
                    err = impact_errors(res, base)
                    yade_rows.append({"regime": regime, "tc": tc, "k": k, "wall": res.wall_time,
                                      "steps": res.n_steps, "status": res.status,
                                      "angle": None if err is None else err[0],
                                      "ratio": None if err is None else err[1]})
            except Exception as exc:   # YADE missing or broken: the salt_core and solve_ivp results still stand
                yade_error = f"{type(exc).__name__}: {exc}"
    finally:
        pool.shutdown(cancel_futures=True)

    # (after the runs above: YADE's process and those of the parts before this one have finished)
    with Timer(section.timings, "salt_core steady rate"):
        rate, rate_jumps, floor = steady_rate(base, seeds, size["rate_jumps"])

    return SimpleNamespace(size=size, base=base, default_rtol=default_rtol, ss=ss, seeds=seeds, salt=salt, ivp=ivp,
                           yade_rows=yade_rows, yade_error=yade_error, startup=startup, wp_rows=wp_rows,
                           landing_speed=landing_speed, rate=rate, rate_jumps=rate_jumps, floor=floor,
                           bare=bare)


def _checks(section, m, uses) -> SimpleNamespace:
    """The part's checks; what the summary reuses."""
    size, salt, ivp, yade_rows, default_rtol = m.size, m.salt, m.ivp, m.yade_rows, m.default_rtol
    seeds, rate, rate_jumps, yade_error = m.seeds, m.rate, m.rate_jumps, m.yade_error
    d_salt = next(p for p in salt if p["rtol"] == default_rtol)
    dl, dh, inc = (d_salt["diff"][k] for k in ("length", "height", "landing_incidence"))
    # a grazing landing moves the landing point by delta |v|/|v_n| for an error delta normal to the sphere:
    # the length is checked as |dL|/L |v_n|/|v|, the error of the flight itself
    conditioned = dl * np.minimum(inc, 1.0)
    worst = max(_stats(conditioned)[1], _stats(dh)[1])
    n_cmp = int(dl.size)
    raw_over = dl >= ACCEPTANCE
    over_text = (f"; raw |dL|/L above {ACCEPTANCE:g} in {int(raw_over.sum())} of {n_cmp} jumps, at landings with "
                 f"|v_n|/|v| <= {inc[raw_over].max():.3f}" if raw_over.any() else "")
    section.checks.append(Check(
        name=f"salt_core at its default rtol {default_rtol:g}: jump length and height against DOP853 1e-12",
        value=f"max {worst:.2e} over {n_cmp} jumps (|dL|/L |v_n|/|v| {_stats(conditioned)[1]:.2e}, |dH|/H "
              f"{_stats(dh)[1]:.2e}; raw |dL|/L max {_stats(dl)[1]:.2e}, median {_stats(dl)[0]:.1e})",
        tolerance=f"< {ACCEPTANCE:g} (every jump; the length weighted by the landing's |v_n|/|v|)",
        passed=bool(n_cmp > 0 and worst < ACCEPTANCE),
        detail=f"replay statuses: {sorted(set(d_salt['statuses']))}{over_text}"))
    same_rtol = [p for p in ivp if p["rtol"] == default_rtol]
    ratios = {p["method"]: p["time"] / d_salt["time"] for p in same_rtol}
    best = min(ratios.values()) if ratios else math.nan
    ratio_text = ", ".join(f"{m} {r:.1f}x" for m, r in ratios.items())
    section.checks.append(Check(
        name=f"salt_core faster than solve_ivp at the same rtol {default_rtol:g}",
        value=f"{ratio_text} (time per jump: salt_core {d_salt['time'] * 1e6:.0f} µs)",
        tolerance="ratio > 1 (against the faster solve_ivp method)", passed=bool(best > 1.0)))
    section.checks.append(Check(
        name="salt_core against solve_ivp: the project's speed target",
        value=f"{best:.1f}x", tolerance=f">= {TARGET_RATIO:g}x", passed=bool(best >= TARGET_RATIO),
        detail="solve_ivp drives every event (zone, apex, kinks, two per sphere) from Python; salt_core "
               "locates them inside one compiled loop"))
    rate_text = (f"{rate:,.0f} jumps/s".replace(",", " ") + f" on one core ({rate_jumps} jumps in {len(seeds)} "
                 f"runs of up to {size['rate_jumps']} at the default rtol, released at the fluid velocity)")
    floor = m.floor
    section.checks.append(Check(
        name="salt_core's loop against its step floor (the share of a jump's time its integrator steps take)",
        value=f"{floor.share:.2f} ({floor.steps_per_jump:.1f} steps a jump at {floor.t_step * 1e9:.0f} ns, "
              f"{floor.t_rhs * 1e9:.0f} ns a right-hand side: {floor.steps_per_jump * floor.t_step * 1e6:.1f} of "
              f"the {floor.t_jump * 1e6:.1f} µs a jump)",
        tolerance=f">= {FLOOR_TARGET:g} (a ratio of two times measured in this process, side by side)",
        passed=bool(floor.share >= FLOOR_TARGET),
        detail="the rest of a jump's time: event location, the contact search, drawing and extending the "
               "sectors, the loop's bookkeeping and the Python shell of each run"))
    dem = _dem_costs(uses)
    if dem is not None:
        section.checks.append(Check(
            name="salt_core per bed entry against YADE per entry, on the same exported beds",
            value=f"{dem['ratio']:.0f}x (YADE {dem['yade_entry'] * 1e3:.0f} ms per entry, "
                  f"{dem['yade_step'] * 1e6:.1f} µs per step; salt_core {dem['salt_entry'] * 1e3:.2f} ms)",
            tolerance="ratio > 1 (measured in the report's DEM cross-check run)", passed=bool(dem["ratio"] > 1),
            detail=f"{dem['n']} entries of the rebound and sequences parts, timed by this report's rebound part; "
                   f"salt_core's time holds each run on the fixed bed to its end"))
    if m.bare is not None:
        script, bare = m.bare
        section.checks.append(Check(
            name="YADE's cross-check entries against YADE's bare step on the same scenes",
            value=f"{script / bare:.2f}x ({script * 1e6:.1f} µs a step as the scene script runs them, "
                  f"{bare * 1e6:.1f} µs a plain O.step())",
            tolerance=f"<= {BARE_TARGET:g}x (a ratio of two times measured on the same scenes, one after the other)",
            passed=bool(script / bare <= BARE_TARGET),
            detail=f"{m.size['dem_entries']} entries of the cross-check scheme, the whole exported bed in the scene; "
                   f"the scene script's time holds its checks, the fluid force and the contact log (the scene's "
                   f"build left out of both)"))
    finest = max(size["dt_fractions"])
    sliding = sorted((r for r in yade_rows if r["regime"] == "sliding" and r["k"] == finest
                      and r["angle"] is not None), key=lambda r: r["tc"])
    if len(sliding) >= 2:
        small, large = sliding[0], sliding[-1]
        section.checks.append(Check(
            name=f"YADE rebound-angle error falls with the contact time (sliding impact, dt = tc/{finest})",
            value=f"{small['angle']:.3g}° at tc = {small['tc']:g} s, {large['angle']:.3g}° at tc = "
                  f"{large['tc']:g} s",
            tolerance="error at the smallest tc < error at the largest", passed=bool(small["angle"] <
                                                                                     large["angle"])))
    else:
        section.checks.append(Check(
            name="YADE rebound-angle error falls with the contact time", value="no YADE result",
            tolerance="at least two contact times", passed=False, detail=yade_error or "scenes failed"))
    return SimpleNamespace(d_salt=d_salt, worst=worst, ratio_text=ratio_text, rate_text=rate_text,
                           sliding=sliding, finest=finest)


def _tables_and_figures(section, m) -> None:
    """The work-precision tables and figures."""
    size, salt, ivp, yade_rows, wp_rows = m.size, m.salt, m.ivp, m.yade_rows, m.wp_rows
    landing_speed, startup = m.landing_speed, m.startup
    rows = []
    for p in salt:
        rows.append(["salt_core", f"rtol {p['rtol']:.0e}", int(p["diff"]["length"].size),
                     f"{p['time'] * 1e6:.1f}"]
                    + [f"{_fmt(_stats(p['diff'][k])[0])} / {_fmt(_stats(p['diff'][k])[1])}" for k, _ in MEASURES])
    for p in ivp:
        rows.append([f"solve_ivp {p['method']}", f"rtol {p['rtol']:.0e}", int(p["diff"]["length"].size),
                     f"{p['time'] * 1e6:.1f}"]
                    + [f"{_fmt(_stats(p['diff'][k])[0])} / {_fmt(_stats(p['diff'][k])[1])}" for k, _ in MEASURES])
    section.tables.append(Table(
        title="Work and precision of the flight integration",
        columns=["code", "setting", "jumps compared", "CPU time per jump [µs]"]
                + [f"{label}: median / max" for _, label in MEASURES],
        rows=rows,
        caption=f"Errors against DOP853 at rtol 1e-12 on the same beds, resynchronised at each collision; "
                f"u* = {U_STAR} m/s, {size['seeds']} runs of up to {size['jumps']} jumps per setting."))
    if yade_rows:
        section.tables.append(Table(
            title="YADE: one impact on one fixed sphere against Walton's impulse",
            columns=["impact", "tc [s]", "dt", "steps", "wall time [ms]", "|Δ rebound angle| [deg]",
                     "|Δ speed ratio| / ratio", "status"],
            rows=[[r["regime"], f"{r['tc']:.0e}", f"tc/{r['k']}", r["steps"], f"{r['wall'] * 1e3:.1f}",
                   _fmt(r["angle"], ".3g"), _fmt(r["ratio"], ".2e"), r["status"]] for r in yade_rows],
            caption=f"Impact speed {landing_speed:.3f} m/s (median landing speed of the salt_core runs), "
                    f"{IMPACT_ANGLES['sliding']:g}° (sliding) and {IMPACT_ANGLES['sticking']:g}° (sticking) "
                    f"from the normal, no gravity, no fluid; one YADE process. Its start-up (and the launcher's "
                    f"polling), excluded from the wall times: {startup:.2f} s."))
    if wp_rows:
        section.tables.append(Table(
            title="YADE work and precision on bed entries: force refresh, free-flight step, tc and dt",
            columns=["scheme", "tc [s]", "dt", "dt_free [s]", "force held in free flight [s]",
                     "force every k-th near step", "entries",
                     "steps per entry", "µs per step", "ms per entry", "cheaper than every step",
                     "|Δ rebound angle| vs Walton, median / p95 [deg]",
                     "|Δ rebound speed| / speed vs Walton, median / p95"],
            rows=[[r["label"], f"{r['tc']:.0e}", f"tc/{r['k']}", "= dt" if r["dt_free"] is None
                   else f"{r['dt_free']:.0e}", "every step" if r["dt_free"] is None else f"{r['held']:.0e}",
                   r["near"], f"{r['compared']} of {r['entries']}",
                   f"{r['steps']:.0f}", f"{r['step'] * 1e6:.1f}", f"{r['entry'] * 1e3:.1f}",
                   f"{r['cheaper']:.1f}x", _median_p95(r["angle"], ".3f"), _median_p95(r["ratio"], ".2e")]
                  for r in wp_rows],
            caption=f"Measured in this run, one YADE process, side by side: the first collision of "
                    f"{size['dem_entries']} bed entries of salt_core runs at the DEM cross-check's parameters "
                    f"(u* = {dem_runs.U_STAR} m/s, dry impacts), exported as the cross-check exports them and "
                    f"run from zone entry to the end of the first contact under each scheme. Costs are the "
                    f"scenes' own wall time (start-up excluded; the machine may be shared, so compare within "
                    f"the table). Errors: the DEM's rebound against Walton's impulse on the DEM's own incoming "
                    f"state (the rigid-contact limit of the calibrated contact); 'compared': scenes whose first "
                    f"contact closed. 'cross-check' is the scheme of the rebound and sequences parts."))
    section.figures.append(Figure(
        title="Work–precision: salt_core and solve_ivp",
        png=figure_png(_work_precision_figure(salt, ivp)),
        caption="Median (solid) and largest (open circles, salt_core) relative error per jump against DOP853 rtol "
                "1e-12, against the CPU time per jump on one core; labels: rtol. Dashed: the 1e-5 "
                "acceptance."))
    if yade_rows:
        section.figures.append(Figure(
            title="Work–precision: YADE over contact time and time step",
            png=figure_png(_yade_figure(yade_rows)),
            caption="One impact on one fixed sphere against Walton's impulse on the DEM's incoming state, "
                    "against the contact time (top) and the wall time of the scene (bottom)."))


def _summary(section, m, v) -> None:
    """The part's summary, parameters and seeds (``v``: what :func:`_checks` measured)."""
    size, base, default_rtol, ss, yade_rows = m.size, m.base, m.default_rtol, m.ss, m.yade_rows
    yade_error, landing_speed, startup = m.yade_error, m.landing_speed, m.startup
    d_salt, worst, ratio_text, rate_text = v.d_salt, v.worst, v.ratio_text, v.rate_text
    sliding, finest = v.sliding, v.finest
    yade_text = (f" YADE (ViscElMat, one impact at {landing_speed:.2f} m/s) needs "
                 f"{min(r['wall'] for r in yade_rows) * 1e3:.1f}–{max(r['wall'] for r in yade_rows) * 1e3:.1f}"
                 f" ms per impact (inside YADE) plus {startup:.1f} s start-up; its sliding rebound-angle error "
                 f"at dt = tc/{finest} goes from {sliding[-1]['angle']:.3g}° at tc = {sliding[-1]['tc']:g} s to "
                 f"{sliding[0]['angle']:.3g}° at tc = {sliding[0]['tc']:g} s."
                 if len(sliding) >= 2 else f" The YADE sweep gave no result ({yade_error or 'scenes failed'}).")
    section.summary = (
        f"salt_core's compiled loop integrates a jump in {d_salt['time'] * 1e6:.0f} µs at its default rtol "
        f"{default_rtol:g}, with a median error of {_stats(d_salt['diff']['length'])[0]:.1e} in jump length "
        f"and {_stats(d_salt['diff']['height'])[0]:.1e} in height (largest {worst:.1e}) against DOP853 at rtol "
        f"1e-12 on the same beds; the solve_ivp path at the same rtol is {ratio_text} slower. The rebound angle "
        f"at the landing is the most sensitive measure (median {_stats(d_salt['diff']['rebound_angle'])[0]:.1e}"
        f", largest {_stats(d_salt['diff']['rebound_angle'])[1]:.1e} relative): a landing point off by δ turns "
        f"the normal by δ/R_c. Steady rate: {rate_text}." + yade_text)
    section.parameters = {
        "u* [m/s]": U_STAR, "transport stage u*/u*c": round(base.transport_stage, 3),
        "runs per setting": size["seeds"], "jumps per run (max)": size["jumps"],
        "salt_core rtols": ", ".join(f"{r:.0e}" for r in size["salt_rtols"]),
        "solve_ivp rtols": ", ".join(f"{r:.0e}" for r in size["ivp_rtols"]),
        "reference": f"{REFERENCE[0]} rtol {REFERENCE[1]:g}, resynchronised at each collision",
        "timing": f"CPU time of one core (one thread: the wall time on an idle core), fastest of "
                  f"{TIMING_REPEATS} repeats per run (salt_core), one pass (solve_ivp); YADE: wall time of "
                  f"each scene inside YADE",
        "YADE contact times tc [s]": ", ".join(f"{t:.0e}" for t in size["tcs"]),
        "YADE time steps": ", ".join(f"tc/{k}" for k in size["dt_fractions"]),
        "YADE impact angles from the normal [deg]": str(IMPACT_ANGLES),
    }
    section.seeds = {"saltation runs (SeedSequence entropy, one child per run)": ss.entropy}
