"""The YADE runs behind the report's DEM cross-check parts (:mod:`comparisons.rebound`, :mod:`comparisons.sequences`).

One set of bed entries, taken from real salt_core saltation runs, is exported as YADE scenes and followed in YADE
from zone entry to its end (:func:`entry_run`); the pairs (salt_core entry, SceneResult) are cached as JSON in
``dem_runs/`` next to the parts' work directories (:func:`cache_dir`), so that both parts read one YADE run. A
contact-time sweep (:func:`tc_sweep`) runs the first collision of some of those entries again at several contact
times.

Choices (stated in the report by the parts):

- **Parameters**: the case (:func:`case_params`: the report config's [params], else the defaults, paper Fig. 4:
  d_s = d_b = 5 mm, e 0.65, μ 0.1, β0 0) with u* = 0.07 m/s for the defaults, above the threshold u*c ≈ 0.065 m/s,
  so that entries rebound rather than stick (another case: :func:`case_u_star`), and dry impacts (``wet = false``:
  the DEM contact has one restitution).
- **Scenes**: :func:`yade_scenes.export.scene_from_bed_entry` with a margin ring of lattice sites around the sector,
  ViscElMat calibrated to (e, μ, β0), contact inertia "M" (the CLI default: with added mass on, the contact impulse
  splits between translation and spin as in salt_core's Walton law) and dt = tc/50 (docs/yade.md: the restitution
  scatters ±0.005 at tc/50).
- **Sweep scenes** start a short time before salt_core's first contact of the entry, not at zone entry: a stiff
  contact needs a small step, and the flight down to the bed would cost most of the steps. The start state is the
  analytic contact state moved back by one explicit step of salt_core's equations of motion
  (``salt_core.dynamics.derivatives``) over ``SWEEP_LEAD`` d_s of travel; each scene stops after its first contact.
"""

from __future__ import annotations

import functools
import hashlib
import json
import math
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from comparisons.stats import family_level, paired_cells, paired_newcombe_interval
from salt_core import portable
from salt_core.io import write_atomically

__all__ = ["U_STAR", "DT_FRACTION", "SWEEP_LEAD", "MARGIN_TRIES", "DemSetup", "EntryRecord", "DemPair", "DemRun",
           "SweepRun", "case_params", "case_u_star", "case_parameters", "fixed_bed_run", "polyline_distance",
           "identical_bed_pair", "widening", "CENSORED_OUTCOMES", "margin_cells", "margin_check", "dem_path",
           "dem_params", "reference_scene",
           "setup_for", "cache_dir", "entry_run", "timed_entry_run", "record_timings", "tc_sweep", "sweep_scene",
           "first_contact", "contact_sequence_records"]

#: Shear velocity of the cross-check runs [m/s] (transport stage ≈ 1.07 with the defaults).
U_STAR = 0.07
#: Time step of every scene: dt = tc / DT_FRACTION.
DT_FRACTION = 50.0
#: Travel before the analytic first contact at which a sweep scene starts, in particle diameters.
SWEEP_LEAD = 0.02
#: How often an entry's exported bed is widened along the path of a grain that went over its edge, per model.
MARGIN_TRIES = 6
#: Seed-sequence key shared by both DEM parts (one set of entries).
SEED_KEY = "dem_runs"
CACHE_FORMAT = "saltation-dem-pairs/2"


@dataclass(frozen=True)
class DemSetup:
    """Sizes and numerics of the DEM cross-check for one preset.

    Parameters
    ----------
    preset : preset name; seed : the preset's seed (the entries come from ``preset.seed_sequence(SEED_KEY)``).
    u_star : shear velocity [m/s]; n_entries : bed entries followed in YADE.
    tc : ViscElMat contact time of the entry scenes [s]; dt = tc / ``dt_fraction``.
    t_max : simulated time limit of an entry scene [s] (an entry still in the zone then ends as ``time_limit``).
    sweep_tcs : contact times of the sweep [s]; n_sweep : entries (the first ones) whose first collision is swept;
    sweep_dt_fraction : dt = tc / sweep_dt_fraction in the sweep (finer than the entry run: the sweep scenes are
    short, and a fine step keeps the restitution's step-phase scatter, ±0.001 at tc/200, out of the tc effect).
    margin_rings : lattice rings exported around each sector; an entry whose grain goes over the edge of its
    exported bed in either model is exported again with the lattice sites within 2 d_b of that path added (up to
    ``MARGIN_TRIES`` times, :func:`identical_bed_pair`). contact_inertia : "M" or "m" (SceneSpec).
    dt_free, force_interval, near_force_steps : the scene's free-flight step [s] and fluid-force refresh
    (SceneSpec; the benchmark benchmarks/dem_entry_cost.py measures their cost and error).
    sample_dt : the DEM path is sampled every ``sample_dt`` [s] (how close it passed a sphere it did not touch).
    timeout : wall-time limit of one scene [s].
    fan_reach : the export also holds the lattice downstream of the zone entry, within ``FAN_HALF_ANGLE`` of the
    flow direction and ``fan_reach`` bed diameters of the entry point (:func:`downstream_fan`; 0: none), where
    grains that roll and hop on along the bed go. bed_on_demand : bed spheres enter the YADE scene only as the
    grain comes near them (SceneSpec), so that a large export costs YADE nothing where the grain does not go.
    reference_tc : contact time [s], shorter than tc, of a second YADE run of the same scenes (dt = reference_tc /
    dt_fraction; 0: none; tc/2 puts it as far from salt_core's instantaneous impact as from the main run): does
    the DEM go towards salt_core's sequences as its contact shortens (:mod:`comparisons.sequences`).
    """

    preset: str
    seed: int
    u_star: float
    n_entries: int
    tc: float
    t_max: float
    sweep_tcs: tuple
    n_sweep: int
    dt_fraction: float = DT_FRACTION
    sweep_dt_fraction: float = 200.0
    margin_rings: int = 1
    contact_inertia: str = "M"
    dt_free: float = 1e-5
    force_interval: float = 1e-4
    near_force_steps: int = 1
    sample_dt: float = 1e-4
    timeout: float = 300.0
    fan_reach: float = 0.0
    bed_on_demand: bool = True
    reference_tc: float = 0.0

    def __post_init__(self):
        for name in ("u_star", "tc", "t_max", "dt_fraction", "sweep_dt_fraction", "sample_dt", "timeout"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise ValueError(f"`{name}` must be a positive number (got {value!r})")
        if not (isinstance(self.fan_reach, (int, float)) and math.isfinite(self.fan_reach) and self.fan_reach >= 0):
            raise ValueError(f"`fan_reach` must be a number >= 0 bed diameters (got {self.fan_reach!r})")
        if not (isinstance(self.reference_tc, (int, float)) and 0 <= self.reference_tc < self.tc):
            raise ValueError(f"`reference_tc` must be a contact time in [0, tc = {self.tc:g} s) (0: no reference "
                             f"run; got {self.reference_tc!r})")
        for name in ("dt_fraction", "sweep_dt_fraction"):
            if getattr(self, name) < 20:
                raise ValueError(f"`{name}` must be >= 20: dt must be <= tc/20 (got {getattr(self, name)})")
        if not (isinstance(self.n_entries, int) and self.n_entries >= 1):
            raise ValueError(f"`n_entries` must be an integer >= 1 (got {self.n_entries!r})")
        if not (isinstance(self.n_sweep, int) and 0 <= self.n_sweep <= self.n_entries):
            raise ValueError(f"`n_sweep` must be an integer in [0, n_entries = {self.n_entries}] "
                             f"(got {self.n_sweep!r})")
        tcs = tuple(float(t) for t in self.sweep_tcs)
        if not all(math.isfinite(t) and t > 0 for t in tcs):
            raise ValueError(f"`sweep_tcs` must be positive contact times [s] (got {self.sweep_tcs!r})")
        object.__setattr__(self, "sweep_tcs", tcs)

    @property
    def dt(self) -> float:
        """Time step of the entry scenes [s]."""
        return self.tc / self.dt_fraction

    def to_json(self) -> dict:
        return asdict(self)


def dem_params(u_star: float = U_STAR, case=None):
    """The saltation parameters of the cross-check: ``case`` (a SaltationParams; default: the defaults) with
    ``u_star`` [m/s] and dry impacts."""
    from salt_core.params import SaltationParams

    return (case or SaltationParams()).replace(flow={"u_star": float(u_star)}, contact={"wet": False})


def case_params(preset):
    """The case the DEM parts run: the report config's [params] (comparisons.config), else the defaults."""
    from salt_core.params import SaltationParams

    config = getattr(preset, "config", None)
    return config.saltation_params() if config is not None else SaltationParams()


def case_u_star(preset) -> float:
    """u* [m/s] of the rebound and sequences parts: [dem] ``u_star``, else the case's ``flow.u_star`` when its
    [params.flow] sets it, else ``U_STAR`` scaled to the case's u*c (the default cross-check's transport stage)."""
    over = preset.overrides("dem")
    if "u_star" in over:
        return float(over["u_star"])
    config = getattr(preset, "config", None)
    if config is not None and "u_star" in config.params.get("flow", {}):
        return float(config.params["flow"]["u_star"])
    case = case_params(preset)
    return U_STAR * (case.critical_shear_velocity / dem_params().critical_shear_velocity)


def case_parameters(params) -> dict:
    """Section parameters that say which case a part ran (``params``: a SaltationParams or its ``to_dict()``):
    the values that differ from salt_core's defaults, with units, and the grain and bed diameters."""
    from dataclasses import fields

    from salt_core.params import SECTIONS, SaltationParams, params_from_dict

    params = params if isinstance(params, SaltationParams) else params_from_dict(params)
    default = SaltationParams()
    changed = []
    for name, cls in SECTIONS.items():
        for f in fields(cls):
            value = getattr(getattr(params, name), f.name)
            if value != getattr(getattr(default, name), f.name):
                unit = f.metadata.get("unit", "")
                changed.append(f"{name}.{f.name} = {value!r}{f' {unit}' if unit and unit != '1' else ''}")
    return {"case: salt_core parameters other than the defaults": "; ".join(changed) or "none",
            "d_s, d_b [m]": [params.particle.diameter, params.bed.diameter]}


def setup_for(preset) -> DemSetup:
    """The DEM setup of a preset (the quick preset: 300 entries; the full preset ten times that), with the settings
    of its config's [dem] table over it."""
    over = preset.overrides("dem")
    over.pop("u_star", None)    # read by case_u_star
    n_entries = over.pop("n_entries", preset.pick(tiny=4, quick=300, full=3000))
    return DemSetup(
        preset=preset.name, seed=preset.seed, u_star=case_u_star(preset),
        n_entries=n_entries,
        tc=over.pop("tc", preset.pick(tiny=3e-5, quick=2e-5, full=2e-5)),
        t_max=over.pop("t_max", preset.pick(tiny=0.25, quick=0.5, full=0.5)),
        sweep_tcs=preset.pick(tiny=(1e-4, 1e-5), quick=(1e-4, 3e-5, 1e-5, 3e-6),
                              full=(1e-4, 3e-5, 1e-5, 3e-6)),
        n_sweep=min(n_entries, preset.pick(tiny=2, quick=12, full=60)),
        reference_tc=over.pop("reference_tc", preset.pick(tiny=0.0, quick=0.0, full=1e-5)),
        **over)


# --- what the analytic model saw -------------------------------------------------------------------------------

@dataclass
class EntryRecord:
    """One bed entry as salt_core ran it, with the geometry of its YADE scene (JSON-ready).

    ``collisions``: salt_core's collisions of the entry, one dict per row with the keys of
    ``salt_core.saltation.COLLISION_COLUMNS`` (time [s], sphere index, normal, position [m], velocities [m/s] and
    spins [rad/s] before and after, ``simultaneous`` count, ``mode`` at the impact: 0 free flight, 1 rolling,
    2 sliding, 3 groove). ``bed``: centres [m] of the scene's bed spheres by index, the sector's ``n_sector`` first,
    margin spheres after. ``zone``: (y_low, y_high) [m].
    """

    index: int
    t0: float
    state0: list
    outcome: str
    collisions: list
    n_sector: int
    bed: list
    zone: list
    d_s: float
    d_b: float
    exit_state: list | None = None   # salt_core's state (9) where the entry left the zone, None if it did not
    n_margin: int = 0                # margin spheres of the exported bed (after the sector's)
    margin_rings: int = 0
    dropped: list = field(default_factory=list)   # sector/margin indices left out of both models (see fixed_bed_run)
    random_outcome: str = ""         # the random-bed run's outcome and sphere sequence of this entry
    random_spheres: list = field(default_factory=list)
    margin_path: list = field(default_factory=list)   # (x, z) [m] along which the margin was widened
    widenings: int = 0               # exports again along a path that went over the edge (salt_core's or YADE's)

    @classmethod
    def from_entry(cls, entry, spec) -> "EntryRecord":
        from salt_core.saltation import COLLISION_COLUMNS

        rows = [{name: float(v) for name, v in zip(COLLISION_COLUMNS, row)} for row in np.asarray(entry.collisions)]
        for row in rows:
            for name in ("sector", "sphere", "simultaneous", "mode"):
                row[name] = int(row[name])
        return cls(index=int(entry.index), t0=float(entry.t0), state0=[float(s) for s in entry.state0],
                   outcome=str(entry.outcome), collisions=rows, n_sector=int(entry.sector.n_spheres),
                   bed=[list(b.centre) for b in spec.bed], zone=list(spec.zone), d_s=float(spec.d_s),
                   d_b=float(spec.bed[0].d),
                   exit_state=None if np.isnan(entry.exit_state).any() else [float(s) for s in entry.exit_state],
                   n_margin=sum(bool(b.margin) for b in spec.bed))

    def vector(self, row: int, name: str) -> np.ndarray:
        """A 3-vector of collision ``row``: "n", "x", "v", "w", "v_after" or "w_after"."""
        c = self.collisions[row]
        keys = {"n": ("nx", "ny", "nz"), "x": ("x", "y", "z"), "v": ("vx", "vy", "vz"), "w": ("wx", "wy", "wz"),
                "v_after": ("vx_after", "vy_after", "vz_after"), "w_after": ("wx_after", "wy_after", "wz_after")}
        return np.array([c[k] for k in keys[name]])


@dataclass
class DemPair:
    """A bed entry and its YADE scene result (:class:`yade_scenes.runner.SceneResult`)."""
    entry: EntryRecord
    scene: object


@dataclass
class DemRun:
    """The entry run: setup, parameters (``params.to_dict()``), pairs, the entropy of the entries' SeedSequence,
    timings [s] (of the run that made the cache, ``cached`` True when read from it), the cache file, and
    ``reference``: the SceneResults of the same scenes at ``setup.reference_tc``, in the pairs' order (empty
    without that run)."""
    setup: DemSetup
    params: dict
    pairs: list
    seed_entropy: list
    timings: dict = field(default_factory=dict)
    cached: bool = False
    path: Path | None = None
    reference: list = field(default_factory=list)


@dataclass
class SweepRun:
    """First collisions at several contact times: ``results[tc]`` is a list of (entry index, SceneResult)."""
    setup: DemSetup
    results: dict
    timings: dict = field(default_factory=dict)
    cached: bool = False


def _digest(obj) -> str:
    return hashlib.sha256(json.dumps(obj, sort_keys=True, default=str).encode()).hexdigest()[:16]


@functools.lru_cache(maxsize=1)
def _source_digest() -> str:
    """Digest of the code that makes the pairs (salt_core, yade_scenes, this module): edited code, new cache.
    Taken once per process, so that the parts of one report agree on it."""
    import salt_core
    import yade_scenes

    paths = [p for package in (salt_core, yade_scenes) for p in sorted(Path(package.__file__).parent.glob("*.py"))]
    h = hashlib.sha256()
    for path in paths + [Path(__file__)]:
        h.update(path.name.encode())
        h.update(path.read_bytes())
    return h.hexdigest()[:16]


def cache_dir(workdir) -> Path:
    """Where the pairs are cached: ``dem_runs/`` next to a part's work directory. The report gives each part
    ``work/<key>/``, so rebound and sequences share ``work/dem_runs/``."""
    d = Path(workdir).resolve().parent / "dem_runs"
    d.mkdir(parents=True, exist_ok=True)
    return d


def _write_json(path: Path, doc: dict) -> None:
    write_atomically(path, json.dumps(doc) + "\n")


def _entry_spec(setup: DemSetup, params, entry, seed, rings, name, path):
    from yade_scenes.export import scene_from_bed_entry

    return scene_from_bed_entry(entry, params, name=name, margin_seed=seed, tc=setup.tc, dt=setup.dt,
                                t_max=setup.t_max, margin_rings=rings, contact_inertia=setup.contact_inertia,
                                sample_dt=setup.sample_dt, dt_free=setup.dt_free,
                                force_interval=setup.force_interval, near_force_steps=setup.near_force_steps,
                                margin_path=path, bed_on_demand=setup.bed_on_demand)


def fixed_bed_run(entry, spec, params, path=()):
    """salt_core on exactly the scene's bed: ``simulate(..., bed=...)`` from the entry's zone-entry state.

    salt_core's fixed bed holds at most ``MAX_FIXED_BED`` spheres, each with its top contact level inside the bed
    zone: spheres outside that are left out of the scene too, so that both models see the same spheres, and so
    are, for a bigger bed, the spheres farthest (horizontally) from the random-bed
    run's path (its entry state and collisions) and from ``path`` ((x, z) [m], the path the margin was widened
    along). Returns (spec on the kept spheres, BedEntry of the fixed-bed run
    with salt_core's times and the scene's sphere indices, the dropped indices, its path (x, z) [m] in the entry).
    """
    from dataclasses import replace

    from salt_core.layouts import SECT_T_EXIT
    from salt_core.saltation import MAX_FIXED_BED, COLLISION_COLUMNS, BedEntry, bed_zone, entry_outcomes, simulate

    lo, hi = bed_zone(params)
    rc = 0.5 * (params.particle.diameter + params.bed.diameter)
    kept = [b for b in spec.bed if lo <= b.centre[1] + rc <= hi]
    if len(kept) > MAX_FIXED_BED:
        col = COLLISION_COLUMNS.index
        # the random-bed run's path as the line through its entry point and collisions (its hops between them
        # pass over spheres as near to that line as to the collisions), the margin path as its dense points
        hops = np.vstack([np.asarray(entry.state0)[[0, 2]], np.asarray(entry.collisions)[:, [col("x"), col("z")]]])
        points = np.asarray(path, dtype=float).reshape(-1, 2)
        far = [min(polyline_distance(hops, b.centre[0], b.centre[2]),
                   float(portable.hypot(points[:, 0] - b.centre[0], points[:, 1] - b.centre[2]).min(initial=math.inf)))
               for b in kept]
        keep = set(np.argsort(far, kind="stable")[:MAX_FIXED_BED].tolist())
        kept = [b for k, b in enumerate(kept) if k in keep]
    kept_index = {b.index for b in kept}
    dropped = [b.index for b in spec.bed if b.index not in kept_index]
    spec = replace(spec, bed=tuple(kept))
    eddy = getattr(entry, "eddy", None)
    if eddy is not None:   # the eddy the random-bed run was in at the entry, and the later ones by index, as in YADE
        eddy = (eddy[0], eddy[1], eddy[2] - entry.t0, eddy[3])
    run = simulate(params, np.random.default_rng(0), state0=entry.state0, bed=[b.centre for b in kept], eddy=eddy)
    outcomes, _ = entry_outcomes(run.sectors)
    t_end = float(run.sectors[0, SECT_T_EXIT]) if outcomes else math.nan
    t_end = t_end if math.isfinite(t_end) else run.t_end
    col = COLLISION_COLUMNS.index
    coll = run.collisions[run.collisions[:, col("sector")] == 0].copy()
    coll[:, col("t")] += entry.t0
    coll[:, col("sphere")] = [kept[int(k)].index for k in coll[:, col("sphere")]]
    fixed = BedEntry(index=entry.index, sector=entry.sector, t0=entry.t0, state0=entry.state0,
                     outcome=outcomes[0] if outcomes else "run_ended", collisions=coll,
                     t_exit=float(run.sectors[0, SECT_T_EXIT]) + entry.t0 if outcomes else math.nan,
                     exit_state=run.exit_state(0) if outcomes else np.full(9, math.nan))
    path = run.path[run.path[:, 0] <= t_end][:, [1, 3]]
    return spec, fixed, dropped, path


def polyline_distance(points, x: float, z: float) -> float:
    """Horizontal distance [m] from (x, z) to the polyline through ``points`` ((k, 2) of (x, z) [m], k >= 1)."""
    p = np.asarray(points, dtype=float).reshape(-1, 2)
    if len(p) == 1:
        return float(math.hypot(p[0, 0] - x, p[0, 1] - z))
    a, b = p[:-1], p[1:]
    ab = b - a
    length2 = ab[:, 0] * ab[:, 0] + ab[:, 1] * ab[:, 1]
    s = np.clip(((x - a[:, 0]) * ab[:, 0] + (z - a[:, 1]) * ab[:, 1]) / np.where(length2 > 0.0, length2, 1.0), 0.0, 1.0)
    nearest = a + s[:, None] * ab
    return float(portable.hypot(nearest[:, 0] - x, nearest[:, 1] - z).min())


def identical_bed_pair(setup: DemSetup, params, entry, seed, name, path=(), widenings=0):
    """(scene, EntryRecord) of one entry on one exported bed for both models.

    The bed: the entry's sector, ``setup.margin_rings`` lattice rings and the sites within 2 d_b of ``path``
    (default: :func:`ahead_of_last_contact`, where a grain that deviates a little carries on). While
    salt_core's run on it passes through where its random-bed run did not (it went over the edge), the sites along
    its own path are added and it runs again, up to ``MARGIN_TRIES`` times; a bed bigger than salt_core's fixed bed
    may be loses its spheres farthest from the entry's path (:func:`fixed_bed_run`).
    """
    from salt_core.saltation import COLLISION_COLUMNS

    d_b = params.bed.diameter
    path = ([list(map(float, p)) for p in path]
            or ahead_of_last_contact(entry, d_b) + downstream_fan(entry, d_b, setup.fan_reach))
    for _ in range(MARGIN_TRIES + 1):
        spec = _entry_spec(setup, params, entry, seed, setup.margin_rings, name, path)
        spec, fixed, dropped, walked = fixed_bed_run(entry, spec, params, path)
        if not (fixed.outcome == "passed_through" and entry.outcome != "passed_through"):
            break
        path += walked.tolist()
        widenings += 1
    rings = setup.margin_rings
    record = EntryRecord.from_entry(fixed, spec)
    record.margin_rings, record.dropped, record.margin_path, record.widenings = rings, dropped, path, widenings
    record.random_outcome = str(entry.outcome)
    record.random_spheres = [int(k) for k in np.asarray(entry.collisions)[:, COLLISION_COLUMNS.index("sphere")]]
    return spec, record


def widening(specs, records, rebuild):
    """The ``follow`` of ``run_scenes`` that exports again, wider along the DEM path, each entry whose YADE grain
    went over the edge of its bed, to run again in both models (up to ``MARGIN_TRIES`` times); ``specs`` and
    ``records`` are updated in place. ``rebuild(k, name, path, widenings)`` returns entry k's (spec, EntryRecord)
    with the margin widened along path."""
    attempts = [0] * len(specs)

    def follow(k, result):
        if result.status != "left_bed" or attempts[k] == MARGIN_TRIES:
            return None
        attempts[k] += 1
        # the extension ahead doubles with each attempt: a grain that hops on along the bed is caught up with in a
        # few exports, not one stretch of MARGIN_AHEAD_TIME at a time
        path = records[k].margin_path + dem_path(result, records[k].d_b, 2.0 ** (attempts[k] - 1))
        specs[k], records[k] = rebuild(k, f"{specs[k].name.split('_m')[0]}_m{attempts[k]}", path,
                                       records[k].widenings + 1)
        return specs[k]

    return follow


#: Outcomes of salt_core's run that decide nothing: the whole run stopped inside the entry (its record is cut).
CENSORED_OUTCOMES = ("run_ended", "open")


def margin_cells(records, outcome: str) -> tuple[tuple[int, int, int, int], int]:
    """salt_core's exported-bed run against its random-bed run of the same entries, for one ``outcome``.

    Returns ((a, b, c, d), censored): a entries ended ``outcome`` on both beds, b on the exported bed only, c on
    the random bed only, d on neither; ``censored`` entries are left out, those whose run on either bed stopped
    inside the entry (:data:`CENSORED_OUTCOMES`: a random-bed run cut at the end of its trajectory decides
    nothing, while the exported-bed run from the same zone-entry state is followed to the entry's end)."""

    decided = [(r.outcome == outcome, r.random_outcome == outcome) for r in records
               if r.outcome not in CENSORED_OUTCOMES and r.random_outcome not in CENSORED_OUTCOMES]
    return paired_cells(decided), len(records) - len(decided)


def margin_check(records, outcome: str, what: str, family: int = 1):
    """The check that the exported bed (the sector and its margin) leaves salt_core's ``outcome`` fraction as the
    random bed gives it: Newcombe's paired interval of (exported - random) on the same entries contains 0.

    ``what``: the entries, for the check's name; ``family``: how many such checks the part makes (each is judged at
    1 - 0.05/family, Bonferroni, as the parts' other paired checks)."""
    from comparisons.sections import Check

    level = family_level(family)
    (a, b, c, d), censored = margin_cells(records, outcome)
    n = a + b + c + d
    diff, lo, hi = paired_newcombe_interval(a, b, c, d, level)
    return Check(
        name=f"the exported bed leaves salt_core's {outcome} fraction as the random bed gives it ({what})",
        value=(f"{outcome}: {a + b}/{n} on the exported bed, {a + c}/{n} on the random bed; difference "
               f"{100 * diff:+.2f} points, {100 * level:.3g} % interval [{100 * lo:+.2f}, {100 * hi:+.2f}]")
        if n else "no entry decided on both beds",
        tolerance=f"the {100 * level:.3g} % paired interval (Newcombe) of exported - random contains 0",
        passed=bool(n and lo <= 0.0 <= hi),
        detail=f"discordant entries: {outcome} on the exported bed only {b}, on the random bed only {c}; "
               f"censored (left out): {censored}, entries whose random-bed run was cut at the end of its "
               f"trajectory inside them")


#: A path over the edge of the bed is extended ahead of where the grain left it, by what it travels in this time
#: at its horizontal speed there, between MARGIN_AHEAD_MIN and MARGIN_AHEAD_MAX bed-sphere diameters.
MARGIN_AHEAD_TIME = 0.1
MARGIN_AHEAD_MIN, MARGIN_AHEAD_MAX = 4.0, 16.0


def _ahead(x, z, vx, vz, d_b, scale=1.0):
    """Points every d_b/2 ahead of (x, z) [m] along (vx, vz) [m/s] (see MARGIN_AHEAD_TIME), ``scale`` times as far."""
    speed = math.hypot(vx, vz)
    if not speed > 0.0:
        return []
    ahead = scale * min(max(speed * MARGIN_AHEAD_TIME, MARGIN_AHEAD_MIN * d_b), MARGIN_AHEAD_MAX * d_b)
    return [[x + 0.5 * k * d_b * vx / speed, z + 0.5 * k * d_b * vz / speed] for k in range(1, int(2 * ahead / d_b) + 1)]


def ahead_of_last_contact(entry, d_b: float) -> list:
    """(x, z) [m] ahead of the random-bed run's last collision of the entry, along the velocity after it."""
    from salt_core.saltation import COLLISION_COLUMNS

    rows = np.asarray(entry.collisions)
    if not rows.size:
        return []
    col = COLLISION_COLUMNS.index
    last = rows[-1]
    return _ahead(float(last[col("x")]), float(last[col("z")]), float(last[col("vx_after")]),
                  float(last[col("vz_after")]), d_b)


#: Half angle of the downstream fan [degrees]: where 90 % of the DEM grains that went over the edge of a bed of the
#: random-bed run's path and corridor went, measured in the sticking part near the onset (docs/dem.md).
FAN_HALF_ANGLE = 40.0


def downstream_fan(entry, d_b: float, reach: float) -> list:
    """(x, z) [m] points of a square grid of ``2.5 d_b`` over the fan downstream (+x) of the entry's zone-entry
    point, within ``FAN_HALF_ANGLE`` of the flow and ``reach`` bed diameters of it: the grid points within half a
    cell's diagonal (1.77 d_b) of the fan, so that every place of the fan lies within 1.77 d_b of one, inside the
    export's path width of 2 d_b. [] for ``reach`` = 0."""
    if not reach > 0.0:
        return []
    x0, z0 = float(entry.state0[0]), float(entry.state0[2])
    half, radius = math.radians(FAN_HALF_ANGLE), reach * d_b
    step = 2.5 * d_b
    edge = (math.cos(half), math.sin(half))
    n = int(math.ceil(radius / step)) + 1
    points = []
    for a in range(-1, n + 1):
        for b in range(-n, n + 1):
            dx, dz = a * step, abs(b) * step
            if math.atan2(dz, dx) <= half:
                gap = max(0.0, math.hypot(dx, dz) - radius)
            else:   # beside the fan: the distance to its straight edge
                t = min(max(dx * edge[0] + dz * edge[1], 0.0), radius)
                gap = math.hypot(dx - t * edge[0], dz - t * edge[1])
            if gap <= step / math.sqrt(2.0):
                points.append([x0 + a * step, z0 + b * step])
    return points


def dem_path(result, d_b: float, scale: float = 1.0) -> list:
    """(x, z) [m] of a scene's trajectory samples and final state, extended ahead along its horizontal velocity
    (``MARGIN_AHEAD_TIME``, ``scale`` times as far), every d_b/2."""
    points = [[s[1], s[3]] for s in result.samples or ()]
    if result.final_state:
        x, _, z, vx, _, vz = result.final_state[:6]
        points += [[x, z]] + _ahead(x, z, vx, vz, d_b, scale)
    return points


def entry_run(preset, workdir, setup: DemSetup | None = None, *, cached_only: bool = False) -> DemRun | None:
    """The entries of ``setup`` (default :func:`setup_for` ``(preset)``) in salt_core and YADE, cached in
    :func:`cache_dir` ``(workdir)``.

    The cache key holds the preset name, the seed, the parameters, every number of the setup (tc, dt, t_max,
    sizes) and a digest of the source of salt_core and yade_scenes: a run with other settings or edited code never
    reads a stale file. ``cached_only``: None instead of a new run when there is no cache.
    """
    from salt_core.saltation import bed_entries
    from yade_scenes.runner import SceneResult, run_scenes

    setup = setup or setup_for(preset)
    params = dem_params(setup.u_star, case_params(preset))
    ss = preset.seed_sequence(SEED_KEY)
    key = _digest({"format": CACHE_FORMAT, "setup": setup.to_json(), "params": params.to_dict(),
                   "entropy": ss.entropy, "spawn_key": list(ss.spawn_key), "source": _source_digest()})
    path = cache_dir(workdir) / f"entries-{setup.preset}-{key}.json"
    if path.exists():
        doc = json.loads(path.read_text())
        pairs = [DemPair(EntryRecord(**p["entry"]), SceneResult.from_record(p["scene"])) for p in doc["pairs"]]
        return DemRun(setup=setup, params=doc["params"], pairs=pairs, seed_entropy=doc["seed_entropy"],
                      timings=doc["timings"], cached=True, path=path,
                      reference=[SceneResult.from_record(r) for r in doc.get("reference", [])])
    if cached_only:
        return None
    timings = {}
    children = ss.spawn(setup.n_entries + 1)
    t = time.perf_counter()
    entries = bed_entries(params, np.random.default_rng(children[0]), setup.n_entries)
    timings["salt_core entries"] = time.perf_counter() - t
    t = time.perf_counter()
    made = [identical_bed_pair(setup, params, e, children[k + 1], f"entry{k:04d}") for k, e in enumerate(entries)]
    timings["salt_core on the exported beds"] = time.perf_counter() - t
    specs, records = [m[0] for m in made], [m[1] for m in made]
    t = time.perf_counter()
    rebuild = (lambda k, name, margin, n: identical_bed_pair(setup, params, entries[k], children[k + 1], name,
                                                             margin, n))
    results = run_scenes(specs, path.with_suffix(""), processes=preset.processes, timeout=setup.timeout,
                         follow=widening(specs, records, rebuild))
    timings["YADE entry scenes"] = time.perf_counter() - t
    timings["YADE scene steps"] = float(sum(r.n_steps for r in results))
    timings["YADE scene seconds"] = float(sum(r.wall_time for r in results))
    reference = []
    if setup.reference_tc:
        t = time.perf_counter()
        reference = run_scenes([reference_scene(s, setup.reference_tc, setup.dt_fraction) for s in specs],
                               path.with_suffix("") / "reference", processes=preset.processes, timeout=setup.timeout)
        timings[f"YADE reference scenes, tc = {setup.reference_tc:g} s"] = time.perf_counter() - t
    pairs = [DemPair(rec, r) for rec, r in zip(records, results)]
    doc = {"format": CACHE_FORMAT, "key": key, "setup": setup.to_json(), "params": params.to_dict(),
           "seed_entropy": ss.entropy, "timings": timings,
           "pairs": [{"entry": asdict(p.entry), "scene": asdict(p.scene)} for p in pairs],
           "reference": [asdict(r) for r in reference]}
    _write_json(path, doc)
    return DemRun(setup=setup, params=params.to_dict(), pairs=pairs, seed_entropy=ss.entropy, timings=timings,
                  path=path, reference=reference)


def reference_scene(spec, tc: float, dt_fraction: float = DT_FRACTION):
    """``spec`` on the same bed from the same state with the contact time ``tc`` [s] and dt = tc/``dt_fraction``
    (the calibrated en and et do not depend on tc)."""
    from dataclasses import replace

    return replace(spec, name=f"{spec.name}_ref", contact=replace(spec.contact, tc=tc), dt=tc / dt_fraction)


def sweep_scene(entry: EntryRecord, params, tc: float, *, dt_fraction: float = DT_FRACTION,
                contact_inertia: str = "M", dt_free=None, force_interval: float = 0.0, near_force_steps: int = 1):
    """The entry's scene started ``SWEEP_LEAD`` d_s of travel before salt_core's first contact, with contact time
    ``tc`` [s] and dt = tc/``dt_fraction``; it ends after its first contact (status ``collisions``).

    The bed is the entry's exported bed (sector and margin, as in the entry run); the start state is the analytic
    state at the contact moved back by one explicit step of salt_core's equations of motion.
    """
    from salt_core import dynamics
    from salt_core.saltation import model_vector
    from yade_scenes.spec import BedSphere, ContactLaw, SceneSpec

    model = model_vector(params)
    state = np.concatenate([entry.vector(0, "x"), entry.vector(0, "v"), entry.vector(0, "w")])
    lead = SWEEP_LEAD * entry.d_s / max(portable.norm(state[3:6]), 1e-12)
    start = state - lead * dynamics.derivatives_py(0.0, state, model)
    c = params.contact
    return SceneSpec(
        name=f"entry{entry.index:04d}_tc{tc:.3g}", d_s=entry.d_s, rho_s=params.particle.density,
        state0=tuple(float(s) for s in start),
        bed=tuple(BedSphere(index=k, centre=tuple(b), d=entry.d_b, margin=k >= entry.n_sector)
                  for k, b in enumerate(entry.bed)),
        gravity=params.gravity_vector, model=tuple(float(v) for v in model),
        contact=ContactLaw(kind="viscel", e=c.restitution, mu=c.friction, beta0=c.beta0, tc=tc),
        dt=tc / dt_fraction, t_max=lead + 50.0 * tc, t0=entry.collisions[0]["t"] - lead, zone=tuple(entry.zone),
        stop_after_collisions=1, contact_inertia=contact_inertia, dt_free=dt_free, force_interval=force_interval,
        near_force_steps=near_force_steps)


def timed_entry_run(section, preset, workdir):
    """(setup, DemRun) of the preset, the run's wall time recorded in ``section.timings``."""
    from comparisons.sections import Timer

    setup = setup_for(preset)
    with Timer(section.timings, "entry run (salt_core + YADE, or cache)"):
        run = entry_run(preset, workdir, setup)
    return setup, run


def record_timings(section, timings: dict, cached: bool) -> None:
    """Copy a DEM run's own timings (not its step counts) into ``section.timings``, marked when read from cache."""
    for name, value in timings.items():
        if "steps" not in name:
            section.timings[f"{name}{' (cached run)' if cached else ''}"] = value


def tc_sweep(preset, workdir, run: DemRun) -> SweepRun:
    """First collisions of the first ``setup.n_sweep`` entries of ``run`` at each contact time of the sweep, cached
    in :func:`cache_dir` ``(workdir)`` (the key: the entry run's file, the contact times, dt/tc and the lead)."""
    from salt_core.params import params_from_dict
    from yade_scenes.runner import SceneResult, run_scenes

    setup = run.setup
    params = params_from_dict(run.params)
    key = _digest({"format": CACHE_FORMAT, "run": run.path.name if run.path else None,
                   "sweep": [setup.sweep_tcs, setup.n_sweep, setup.sweep_dt_fraction, SWEEP_LEAD]})
    path = cache_dir(workdir) / f"sweep-{setup.preset}-{key}.json"
    if path.exists():
        doc = json.loads(path.read_text())
        results = {float(tc): [(int(i), SceneResult.from_record(r)) for i, r in rows]
                   for tc, rows in doc["results"]}
        return SweepRun(setup=setup, results=results, timings=doc["timings"], cached=True)
    chosen = [p.entry for p in run.pairs[:setup.n_sweep] if p.entry.collisions]
    specs, owners = [], []
    for tc in setup.sweep_tcs:
        for e in chosen:
            specs.append(sweep_scene(e, params, tc, dt_fraction=setup.sweep_dt_fraction,
                                     contact_inertia=setup.contact_inertia, dt_free=setup.dt_free,
                                     force_interval=setup.force_interval, near_force_steps=setup.near_force_steps))
            owners.append((tc, e.index))
    t = time.perf_counter()
    res = run_scenes(specs, path.with_suffix(""), processes=preset.processes, timeout=setup.timeout) if specs else []
    timings = {"YADE sweep scenes": time.perf_counter() - t, "YADE sweep steps": float(sum(r.n_steps for r in res))}
    results = {tc: [] for tc in setup.sweep_tcs}
    for (tc, i), r in zip(owners, res):
        results[tc].append((i, r))
    _write_json(path, {"format": CACHE_FORMAT, "key": key, "timings": timings,
                       "results": [[tc, [[i, asdict(r)] for i, r in rows]] for tc, rows in results.items()]})
    return SweepRun(setup=setup, results=results, timings=timings)


# --- reading the DEM side ---------------------------------------------------------------------------------------

def contact_sequence_records(scene) -> list:
    """The DEM contacts of a scene in the order they started (closed ones, then those still open at the end)."""
    closed = list(scene.collisions or [])
    still = list(scene.open_contacts or [])
    return sorted(closed + still, key=lambda c: c["t_start"])


def first_contact(scene):
    """The DEM contact that started first (a dict of the SceneResult's collision log), or None."""
    seq = contact_sequence_records(scene)
    return seq[0] if seq else None
