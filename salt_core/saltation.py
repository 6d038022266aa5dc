"""Python shell of the saltation loop: parameters in, a :class:`Trajectory` out.

:func:`simulate` packs the parameters, sizes the record buffers, runs the compiled
:func:`salt_core.trajectory.run_trajectory` and wraps the records. The status of a run is a name from
:data:`STATUS_MESSAGES`; a trajectory never ends by an exception.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field

import numpy as np

from salt_core import bed as _bed
from salt_core import layouts as _lay
from salt_core import trajectory as _tr
from salt_core.dynamics import history_size, pack_model, with_basset, with_turbulence
from salt_core.forces import DRAG_LAWS
from salt_core.params import SaltationParams

STATUS_NAMES = dict(enumerate(_lay.STATUS_NAMES))
STATUS_MESSAGES = {
    "stuck": "the particle came to rest among the bed spheres",
    "suspended": "no return to the bed in the second half of the time limit",
    "passed_through": "the particle fell below the bed zone (it slipped between the bed spheres)",
    "max_jumps": "the requested number of jumps was reached",
    "time_limit": "the time limit was reached while the particle was still interacting with the bed",
    "failed": "the computation failed",
}
FAIL_MESSAGES = {
    _lay.FAIL_NONE: "",
    _lay.FAIL_COLLISION_CAP: ("more than numerics.max_collisions collisions while the particle travelled less than "
                              "one bed-sphere diameter, faster than one per collapse interval on average (collisions "
                              "without time passing that no enduring contact took over)"),
    _lay.FAIL_EXTENSION_CAP: "the sector could not be extended to hold the spheres within one step's reach",
    _lay.FAIL_BUFFER: "a record buffer is full",
    _lay.FAIL_STEP_UNDERFLOW: "the step size fell below the round-off limit",
    _lay.FAIL_NONFINITE: "the state became non-finite",
    _lay.FAIL_STEP_BUDGET: "more integrator steps than numerics.max_steps (a stiff enduring contact)",
}

JUMP_COLUMNS = _lay.JUMP.names
COLLISION_COLUMNS = _lay.COLLISION.names
SECTOR_COLUMNS = _lay.SECTOR.names
ENTRY_OUTCOMES = dict(enumerate(_lay.ENTRY_NAMES))

#: Trajectory.counters: name -> field of the loop state (salt_core.layouts.RUN)
RUN_COUNTERS = {"collisions": "n_coll", "jumps": "n_jumps", "sectors": "n_sect", "spheres": "n_drawn",
                "steps": "n_steps", "rejected_steps": "n_rej", "rhs_evaluations": "n_rhs", "extensions": "n_ext",
                "dropped_spheres": "n_dropped", "eddies": "n_eddies",
                "reentrainments": "n_reentrained"}


def entry_outcomes(sectors) -> tuple[list, np.ndarray]:
    """Outcome names (:data:`ENTRY_OUTCOMES`) and collision counts of bed entries, from sector records (rows of
    :data:`SECTOR_COLUMNS`, e.g. ``Trajectory.sectors``)."""
    sectors = np.asarray(sectors, dtype=float).reshape(-1, len(SECTOR_COLUMNS))
    return [ENTRY_OUTCOMES[int(o)] for o in sectors[:, _lay.SECT_OUTCOME]], sectors[:, _lay.SECT_COLLISIONS]


def model_vector(params: SaltationParams) -> np.ndarray:
    """The packed force-model vector of :mod:`salt_core.dynamics` for these parameters."""
    f = params.forces
    model = pack_model(d=params.particle.diameter, rho_s=params.particle.density, rho_f=params.fluid.density,
                       nu=params.fluid.kinematic_viscosity, gravity=params.gravity_vector, u_star=params.flow.u_star,
                       y_ref=params.y_ref, y_r=params.y_r, kappa=params.flow.kappa, drag_law=DRAG_LAWS[f.drag_law],
                       c_l=f.lift_coefficient, c_m=f.added_mass_coefficient, drag=f.drag, shear_lift=f.shear_lift,
                       magnus=f.magnus, added_mass=f.added_mass, fluid_accel=f.fluid_accel,
                       spin_torque=f.spin_torque)
    fl = params.flow
    if fl.turbulence == "eddies":
        model = with_turbulence(model, depth=fl.depth, intensities=(fl.intensity_u, fl.intensity_v, fl.intensity_w),
                                eddy_size=fl.eddy_size, eddy_life=fl.eddy_lifetime)
    return with_basset(model, f.basset_window, f.basset_history) if f.basset else model


def support_depth(params: SaltationParams) -> float:
    """Depth [m] of the support layer below a sector's level (0.0 without one, ``bed.support_layer`` off)."""
    b = params.bed
    return _bed.support_depth(b.kind, b.diameter, params.sigma) if b.support_layer else 0.0


def bed_zone(params: SaltationParams) -> tuple[float, float]:
    """(y_low, y_high) of the particle centre [m]: the paper's zone, its top raised above the highest sphere (and
    its bottom below the support layer, if there is one)."""
    return _bed.bed_zone(params.particle.diameter, params.bed.diameter, params.sigma,
                         params.bed.y0_half_range_rel * params.bed.diameter, support_depth(params) or None)


def config_vector(params: SaltationParams, *, t0=0.0, record_path=True, h_max=math.inf,
                  keep_all=True) -> np.ndarray:
    """The packed configuration vector of :func:`salt_core.trajectory.run_trajectory`."""
    cfg = np.zeros(_lay.N_CFG)
    d_s = params.particle.diameter
    g = params.flow.gravity
    y_low, y_high = bed_zone(params)
    cfg[_lay.P_KIND] = _bed.BED_KINDS[params.bed.kind]
    cfg[_lay.P_DB] = params.bed.diameter
    cfg[_lay.P_SIGMA] = params.sigma
    cfg[_lay.P_Y0H] = params.bed.y0_half_range_rel * params.bed.diameter
    cfg[_lay.P_RINGS] = params.bed.rings
    cfg[_lay.P_Y_LOW] = y_low
    cfg[_lay.P_Y_HIGH] = y_high
    cfg[_lay.P_E] = params.contact.restitution
    cfg[_lay.P_MU] = params.contact.friction
    cfg[_lay.P_BETA0] = params.contact.beta0
    cfg[_lay.P_WET] = float(params.contact.wet)
    cfg[_lay.P_MU_F] = params.fluid.density * params.fluid.kinematic_viscosity
    cfg[_lay.P_RTOL] = params.numerics.rtol
    cfg[_lay.P_T0] = t0
    cfg[_lay.P_T_MAX] = t0 + params.numerics.t_max
    cfg[_lay.P_MAX_JUMPS] = params.numerics.max_jumps
    cfg[_lay.P_MAX_COLL] = params.numerics.max_collisions
    cfg[_lay.P_MAX_EXT] = params.numerics.max_extensions
    cfg[_lay.P_V_REST] = params.numerics.rest_speed_rel * math.sqrt(g * d_s)
    cfg[_lay.P_COLLAPSE_DT] = params.numerics.collapse_gap_rel * math.sqrt(d_s / g)
    cfg[_lay.P_RECORD_PATH] = float(record_path)
    cfg[_lay.P_H_MAX] = h_max
    cfg[_lay.P_MAX_STEPS] = params.numerics.max_steps
    cfg[_lay.P_KEEP_ALL] = float(keep_all)
    cfg[_lay.P_SUPPORT] = support_depth(params)
    cfg[_lay.P_STUCK_TIME] = params.flow.stuck_time
    cfg[_lay.P_REST_DRIFT] = params.flow.rest_drift * d_s
    cfg[_lay.P_EDDY_INDEX] = -1.0
    cfg[_lay.P_EDDY_END] = math.inf
    if params.jumps.definition == "flight":
        cfg[_lay.P_JUMP_FLIGHT] = params.jumps.flight_min_rel * d_s
    return cfg


def absolute_tolerances(params: SaltationParams) -> np.ndarray:
    """Per-component absolute tolerances: lengths in d_s, velocities (and Basset history) in sqrt(g d_s), spins in
    sqrt(g/d_s)."""
    d_s = params.particle.diameter
    g = params.flow.gravity
    at = params.numerics.atol_rel
    n_hist = history_size(model_vector(params))
    # the Basset history components are velocities
    return np.array([at * d_s] * 3 + [at * math.sqrt(g * d_s)] * 3 + [at * math.sqrt(g / d_s)] * 3
                    + [at * math.sqrt(g * d_s)] * n_hist)


def initial_state(params: SaltationParams) -> np.ndarray:
    """The start state (9,) named by ``start.kind`` (docs/model.md §1, "Start").

    release
        At rest or moving streamwise at ``start.velocity_rel`` times the local flow, ``start.height_rel`` d_s above
        the mean sphere top, spinning at ``start.spin`` about z.
    launch
        From the same height, at ``start.launch_speed`` in the x-y plane at ``start.launch_angle`` above +x,
        spinning at ``start.spin`` about z.
    saltating
        The take-off of jump ``start.source_jump`` of a run of the same grain and bed at u* = ``start.source_u_star``
        (released at rest, seed ``start.source_seed``): its velocity and spin where it left the bed zone, at x = z =
        0 on the zone top. Raises ValueError when that run ends before the jump.
    """
    from salt_core.flow import log_law_velocity
    s = params.start
    d_s = params.particle.diameter
    if s.kind == "saltating":
        return _saltating_start(params)
    y = 0.5 * params.bed.diameter + s.height_rel * d_s + 0.5 * d_s
    if s.kind == "launch":
        angle = math.radians(s.launch_angle)
        vx, vy = s.launch_speed * math.cos(angle), s.launch_speed * math.sin(angle)
    else:
        vx = s.velocity_rel * log_law_velocity(y, params.flow.u_star, params.y_ref, params.y_r, params.flow.kappa)
        vy = 0.0
    return np.array([0.0, y, 0.0, vx, vy, 0.0, 0.0, 0.0, s.spin])


def _saltating_start(params: SaltationParams) -> np.ndarray:
    """The take-off state of :func:`initial_state`'s ``saltating`` start."""
    from salt_core.params import Jumps, Start
    s = params.start
    # the source counts the paper's jumps whatever the run's definition: each leaves the bed zone, and its state
    # there is the start (a flight-definition hop may take off and land inside the zone)
    source = params.replace(flow={"u_star": s.source_u_star}, start=Start(), jumps=Jumps(),
                            numerics={"max_jumps": s.source_jump})
    run = simulate(source, np.random.default_rng(s.source_seed), record_path=False)
    if len(run.jumps) < s.source_jump:
        raise ValueError(f"`start.source_jump` = {s.source_jump} is not reached: the source run (u* = "
                         f"{s.source_u_star:g} m/s, seed {s.source_seed}) ended {run.status} after {len(run.jumps)} "
                         f"jumps; choose a smaller `start.source_jump`, a larger `start.source_u_star` or another "
                         f"`start.source_seed`")
    # the jump's take-off entry is the first one the particle left after the take-off
    t_exit = run.sectors[:, _lay.SECT_T_EXIT]
    takeoff = run.jumps[s.source_jump - 1, JUMP_COLUMNS.index("t_start")]
    entry = int(np.flatnonzero(t_exit >= takeoff)[0])
    state = run.exit_state(entry)
    state[0], state[1], state[2] = 0.0, bed_zone(params)[1], 0.0
    return state


@dataclass
class Trajectory:
    """The records of one trajectory. Arrays are views into the kernel's buffers, trimmed to their counts."""
    status: str
    reason: str
    t_end: float
    final_state: np.ndarray
    jumps: np.ndarray          # (n_jumps, len(JUMP_COLUMNS))
    collisions: np.ndarray     # (n_collisions, len(COLLISION_COLUMNS))
    sectors: np.ndarray        # (n_sectors, len(SECTOR_COLUMNS))
    spheres: np.ndarray        # (n_spheres, 6): sector, i, j, x, y, z
    path: np.ndarray           # (n_points, 4): t, x, y, z at step ends and events
    counters: dict = field(default_factory=dict)
    #: regime name (salt_core.layouts.REGIMES) -> (time [s], streamwise distance [m]) the run spent in it
    regimes: dict = field(default_factory=dict)
    params: SaltationParams | None = None
    state0: np.ndarray | None = None   # the release state (9,)
    fixed_bed: bool = False            # True when run on simulate(bed=...): every sector is that bed
    eddy_key: int = 0                  # the key of the run's eddy draws (flow.turbulence = "eddies")

    @property
    def message(self) -> str:
        text = STATUS_MESSAGES[self.status]
        return f"{text}: {self.reason}" if self.reason else text

    def jump(self, name: str) -> np.ndarray:
        """One column of the jump records by name (see :data:`JUMP_COLUMNS`)."""
        return self.jumps[:, JUMP_COLUMNS.index(name)]

    def collision(self, name: str) -> np.ndarray:
        return self.collisions[:, COLLISION_COLUMNS.index(name)]

    def sector_spheres(self, index: int) -> np.ndarray:
        """Centres (n, 3) of the spheres of the sector built at bed entry ``index``, extensions included."""
        return self.spheres[self.spheres[:, 0] == index][:, 3:6]

    def sector(self, index: int) -> _bed.Sector:
        """The bed entry's sector as a :class:`salt_core.bed.Sector`, exactly as the run built and extended it."""
        p = self.params
        row = self.sectors[index]
        rows = self.spheres[self.spheres[:, 0] == index]
        col = SECTOR_COLUMNS.index
        sites = rows[:, 1:3].astype(np.int64)
        centres = rows[:, 3:6].copy()
        sites.setflags(write=False)
        centres.setflags(write=False)
        return _bed.Sector(kind=_bed.BED_KINDS[p.bed.kind], d_b=p.bed.diameter, sigma=p.sigma,
                           centre_x=float(row[col("centre_x")]), centre_z=float(row[col("centre_z")]),
                           shift_x=float(row[col("shift_x")]), shift_z=float(row[col("shift_z")]),
                           origin_x=float(row[col("origin_x")]), origin_z=float(row[col("origin_z")]),
                           theta=float(row[col("theta")]), y0=float(row[col("y0")]), rings=p.bed.rings,
                           sites=sites, centres=centres,
                           footprint=(int(row[col("footprint_i")]), int(row[col("footprint_j")])),
                           extensions=int(row[col("extensions")]))

    def entry_state(self, index: int) -> np.ndarray:
        """Particle state (9,) at the zone entry of bed entry ``index``."""
        return self.sectors[index, _lay.SECT_X:_lay.SECT_X + 9].copy()

    def exit_state(self, index: int) -> np.ndarray:
        """Particle state (9,) where bed entry ``index`` left the zone (NaN if it did not)."""
        return self.sectors[index, _lay.SECT_X_EXIT:_lay.SECT_X_EXIT + 9].copy()


# validation of simulate's inputs
COINCIDENT_REL = 1e-6     # bed spheres closer than this, in d_b, are one sphere given twice
MAX_FIXED_BED = 4096      # spheres of a fixed bed (each step scans them all)
MAX_SPEED = 100.0         # m/s: far above any grain speed in a water flow of the allowed u* (<= 2 m/s)


def fixed_bed(centres, params: SaltationParams) -> np.ndarray:
    """Validated (n, 3) centres [m] of a fixed bed for :func:`simulate` (``bed=``)."""
    c = np.array(centres, dtype=float, ndmin=2)
    if c.ndim != 2 or c.shape[1] != 3 or not 1 <= c.shape[0] <= MAX_FIXED_BED:
        raise ValueError(f"`bed` must be an (n, 3) array of sphere centres [m] with 1 <= n <= "
                         f"{MAX_FIXED_BED} (got shape {c.shape})")
    if not np.isfinite(c).all():
        raise ValueError("`bed` sphere centres must be finite [m]")
    # a duplicated centre is a mistake in the input, never a bed: its contacts would be resolved twice
    from scipy.spatial import cKDTree

    pairs = cKDTree(c).query_pairs(COINCIDENT_REL * params.bed.diameter, output_type="ndarray")
    if len(pairs):
        i, j = (int(k) for k in pairs[np.lexsort((pairs[:, 1], pairs[:, 0]))[0]])
        raise ValueError(f"`bed` spheres {i} and {j} coincide (centres {np.linalg.norm(c[i] - c[j]):.3g} m apart, "
                         f"at ({c[i, 0]:.6g}, {c[i, 1]:.6g}, {c[i, 2]:.6g}) m): remove the duplicate")
    # a sphere whose top the particle could touch above the zone would be missed there (a deep one is touched
    # only from above, inside the zone)
    y_low, y_high = bed_zone(params)
    rc = 0.5 * (params.particle.diameter + params.bed.diameter)
    bad = (c[:, 1] + rc > y_high) | (c[:, 1] + rc < y_low)
    if bad.any():
        k = int(np.argmax(bad))
        raise ValueError(f"`bed` sphere {k} at y = {c[k, 1]:.6g} m is outside the bed zone: its top contact "
                         f"level y + (d_s+d_b)/2 must lie in [{y_low:.6g}, {y_high:.6g}] m")
    return np.ascontiguousarray(c)


RECORDS = ("all", "jumps", "none")


def simulate(params: SaltationParams, rng, *, state0=None, record_path=True, h_max=math.inf,
             bed=None, records="all", eddy=None) -> Trajectory:
    """Run one trajectory.

    Parameters
    ----------
    params : SaltationParams
    rng : numpy.random.Generator or int
        The only source of randomness (the bed sectors); an int seeds ``numpy.random.default_rng``.
    state0 : array_like (9,), optional
        x, y, z [m], v [m/s], omega [rad/s]; default :func:`initial_state`.
    record_path : bool
        Keep the path (t, x, y, z) at every step end and event, for figures.
    h_max : float
        Largest step [s] (for tests of the event guards; the default leaves the choice to the error control).
    bed : array_like (n, 3), optional
        A fixed bed: these sphere centres [m] at every bed entry, never drawn and never extended (scenes of known
        geometry: pockets, crests, tests). Default: the random sectors of the paper.
    records : str
        ``"all"``: every record (jumps, collisions, bed entries, spheres, the path if asked). ``"jumps"``: the
        jump records alone, with the counters and regimes: memory then does not grow with the time in the bed
        zone, the collisions or the spheres drawn (long runs, long stays in the zone). ``"none"``: the counters and
        regimes alone, in a memory that does not grow with the run.
    eddy : tuple, optional
        With ``flow.turbulence = "eddies"``: start inside a given eddy, (run key, eddy index, when it ends [s, the
        run starts at 0], (u', v', w') [m/s]), as ``BedEntry.eddy`` gives it (with its end less the entry's t0),
        so that a run from another run's state sees the same eddies; the later eddies follow by index. Default: a
        new key from ``rng`` and eddy 0 at the start.
    """
    if not isinstance(params, SaltationParams):
        raise TypeError(f"`params` must be a SaltationParams (got {type(params).__name__})")
    rng = np.random.default_rng(rng) if not isinstance(rng, np.random.Generator) else rng
    y0 = (_initial_state(params) if state0 is None else np.asarray(state0, dtype=float)).copy()
    if y0.shape != (9,) or not np.isfinite(y0).all():
        raise ValueError(f"`state0` must be 9 finite numbers (x, y, z [m], v [m/s], omega [rad/s]) (got {y0!r})")
    if not (isinstance(h_max, (int, float, np.integer, np.floating)) and h_max > 0):
        raise ValueError(f"`h_max` must be a step size > 0 s, or math.inf for no limit (got {h_max!r})")
    if records not in RECORDS:
        raise ValueError(f"`records` must be one of {', '.join(map(repr, RECORDS))} (got {records!r})")
    keep = records == "all"
    cfg, model, atol, n_base = _packed(params, record_path and keep, float(h_max), keep)
    cfg, model = cfg.copy(), model.copy()   # (a run with eddies writes its key and start eddy into them)
    y_low = cfg[_lay.P_Y_LOW]
    if y0[1] < y_low:
        raise ValueError(f"`state0` y = {y0[1]:.6g} m is below the bed: the particle centre must lie above the "
                         f"bed zone's bottom y = {y_low:.6g} m (y = 0 is the mean level of bed-sphere centres)")
    speed = math.sqrt(y0[3] ** 2 + y0[4] ** 2 + y0[5] ** 2)
    if speed > MAX_SPEED:
        raise ValueError(f"`state0` speed must be at most {MAX_SPEED:g} m/s (got {speed:.6g} m/s): the velocity "
                         f"is state0[3:6] in m/s")
    num = params.numerics
    fixed = np.empty((0, 3)) if bed is None else fixed_bed(bed, params)
    n_base = max(n_base, fixed.shape[0])
    cap_sect = 4 * num.max_jumps + 64
    cap_sph = cap_sect * n_base + 10 * (2 * params.bed.rings + 1) * (num.max_extensions + 8 * num.max_jumps + 64)
    if params.bed.support_layer and bed is None:
        cap_sph *= 2   # each random sphere's support sphere follows it
    cap_coll = 32 * num.max_jumps + 2 * num.max_collisions + 64
    jumps = np.empty((num.max_jumps + 1 if records != "none" else 0, _lay.N_JUMP))
    cap_path = 400 * num.max_jumps + 2000 if record_path and keep else 0
    if not keep:   # one bed-entry row, reused; no collision or sphere rows
        cap_coll, cap_sect, cap_sph = 0, 1, 0
    final = np.empty(1 + _lay.N_STATE)
    eddy_key = 0
    if eddy is not None:
        eddy_key = _start_eddy(eddy, params, model, cfg)
    elif params.flow.turbulence == "eddies":
        # the run's eddy key: eddy k's draws are a function of it and k alone (salt_core.turbulence)
        eddy_key = int(rng.integers(0, 2 ** 53))
        model[_lay.M_EDDY_KEY] = float(eddy_key)
    start = rng.bit_generator.state
    # a full record buffer is no physics: run again from the same random state with the full buffers larger (those
    # more than half used), as large as the run needs (a grain that eddies re-entrain again and again collides
    # without end); the step budget bounds them
    rows = {"n_coll": cap_coll, "n_sect": cap_sect, "n_sph": cap_sph, "n_path": cap_path}
    while True:
        coll = np.empty((rows["n_coll"], _lay.N_COLL))
        sects = np.empty((rows["n_sect"], _lay.N_SECT))
        sph = np.empty((rows["n_sph"], _lay.N_SPH))
        path = np.empty((rows["n_path"], _lay.N_PATH))
        st = _lay.new_run_state()
        _tr.run_trajectory(y0, model, cfg, atol, rng, fixed, coll, jumps, sects, sph, path, st, final)
        out = st.item()   # one read of the record (its attributes are slow in Python), read by field position
        if out[_RUN_AT["reason"]] != _lay.FAIL_BUFFER:
            break
        full = [k for k, n in rows.items() if n and out[_RUN_AT[k]] > n // 2] or [k for k, n in rows.items() if n]
        if any(rows[k] > 8 * num.max_steps + 10_000 for k in full):
            break
        for k in full:
            rows[k] *= 8
        rng.bit_generator.state = start
    at = _RUN_AT
    counters = {name: int(out[at[field]]) for name, field in RUN_COUNTERS.items()}
    regimes = {name: (float(out[at[f"t_{name}"]]), float(out[at[f"x_{name}"]])) for name, _ in _lay.REGIMES}
    return Trajectory(status=STATUS_NAMES[int(out[at["status"]])], reason=FAIL_MESSAGES[int(out[at["reason"]])],
                      t_end=float(final[0]), final_state=final[1:].copy(),
                      jumps=jumps[:out[at["n_jumps"]]], collisions=coll[:out[at["n_coll"]] if keep else 0],
                      sectors=sects[:out[at["n_sect"]] if keep else 0], spheres=sph[:out[at["n_sph"]]],
                      path=path[:out[at["n_path"]]], counters=counters, regimes=regimes, params=params, state0=y0,
                      fixed_bed=bed is not None, eddy_key=eddy_key)


@functools.lru_cache(maxsize=64)
def _initial_state(params: SaltationParams) -> np.ndarray:
    """:func:`initial_state`, once per parameter set (a start from another run's take-off runs that run)."""
    return initial_state(params)


#: the position of each field of the loop state in ``RUN``'s item tuple
_RUN_AT = {name: i for i, name in enumerate(_lay.RUN.names)}


@functools.lru_cache(maxsize=64)
def _packed(params: SaltationParams, record_path: bool, h_max: float, keep: bool):
    """The vectors a run of ``params`` packs (configuration, model, absolute tolerances) and the base sector's
    sphere count: the same for every run of a parameter set, so packed once (the caller copies what a run
    writes)."""
    cfg = config_vector(params, record_path=record_path, h_max=h_max, keep_all=keep)
    n_base = len(_bed.base_sites(_bed.BED_KINDS[params.bed.kind], params.bed.rings))
    return cfg, model_vector(params), absolute_tolerances(params), n_base


def _start_eddy(eddy, params, model, cfg) -> int:
    """Put the eddy a run starts in (``simulate``'s ``eddy``) into ``model`` and ``cfg``; returns the run key."""
    if params.flow.turbulence != "eddies":
        raise ValueError(f"`eddy` needs flow.turbulence = 'eddies' (got {params.flow.turbulence!r})")
    try:
        key, index, end, fluct = eddy
        fluct = [float(c) for c in fluct]
        ok = (float(key) == int(key) and 0 <= int(key) < 2 ** 53 and float(index) == int(index) and int(index) >= 0
              and float(end) > 0.0 and len(fluct) == 3 and all(math.isfinite(c) for c in fluct))
    except (TypeError, ValueError):
        ok = False
    if not ok:
        raise ValueError(f"`eddy` must be (key: an integer in [0, 2**53), index: an integer >= 0, end: a time > 0 s, "
                         f"(u', v', w'): three finite velocities in m/s) (got {eddy!r})")
    model[_lay.M_EDDY_KEY] = float(int(key))
    model[_lay.M_TURB_U:_lay.M_TURB_U + 3] = fluct
    cfg[_lay.P_EDDY_INDEX] = float(int(index))
    cfg[_lay.P_EDDY_END] = float(end)
    return int(key)


@dataclass(frozen=True)
class BedEntry:
    """One bed-zone entry of a run: its sector (with extensions), the particle's state at entry, the outcome."""
    index: int
    sector: _bed.Sector
    t0: float
    state0: np.ndarray
    outcome: str
    collisions: np.ndarray     # the analytic collisions of this entry (rows of COLLISION_COLUMNS)
    t_exit: float = math.nan   # when it left the zone [s] (NaN unless outcome is left_zone)
    exit_state: np.ndarray = field(default_factory=lambda: np.full(9, math.nan))
    #: with eddies: (the run's eddy key, the index of the eddy the grain is in at the entry, when that eddy ends
    #: [s], its fluctuation (u', v', w') [m/s]); None without
    eddy: tuple | None = None


def _entry_eddy(run, i):
    """BedEntry.eddy of entry ``i`` of ``run`` (None without eddies)."""
    row = run.sectors[i]
    if row[_lay.SECT_EDDY] < 0:
        return None
    return (run.eddy_key, int(row[_lay.SECT_EDDY]), float(row[_lay.SECT_EDDY_END]),
            (float(row[_lay.SECT_EDDY_U]), float(row[_lay.SECT_EDDY_V]), float(row[_lay.SECT_EDDY_W])))


def bed_entries(params: SaltationParams, rng, n: int, *, with_collision_only=True) -> list[BedEntry]:
    """The first ``n`` bed entries of saltation runs (new trajectories are started until ``n`` are collected)."""
    rng = np.random.default_rng(rng) if not isinstance(rng, np.random.Generator) else rng
    if not (isinstance(n, int) and n >= 1):
        raise ValueError(f"`entries` must be an integer >= 1 (got {n!r})")
    out: list[BedEntry] = []
    sector_col = COLLISION_COLUMNS.index("sector")
    for _ in range(10 * n + 10):
        run = simulate(params, rng, record_path=False)
        outcomes, _ = entry_outcomes(run.sectors)
        for i, outcome in enumerate(outcomes):
            coll = run.collisions[run.collisions[:, sector_col] == i]
            if with_collision_only and len(coll) == 0:
                continue
            out.append(BedEntry(index=len(out), sector=run.sector(i), t0=float(run.sectors[i, _lay.SECT_T_ENTRY]),
                                state0=run.entry_state(i), outcome=outcome, collisions=coll.copy(),
                                t_exit=float(run.sectors[i, _lay.SECT_T_EXIT]), exit_state=run.exit_state(i),
                                eddy=_entry_eddy(run, i)))
            if len(out) == n:
                return out
    return out
