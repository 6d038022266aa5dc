"""Every record layout and packed vector of the loop, declared once: field name, unit, doc.

The compiled loop writes its results into float64 record arrays (one row per collision, jump, bed entry, bed
sphere, path point) and reads its inputs from packed float64 vectors (the force model, the run's configuration, the
contact context). Each is a :class:`Layout` here, and everything else reads it from here: the kernels by index
constants, the Python shell by column names, :mod:`salt_core.io` by names and units, the reference path and the
report by names.

Index constants are made from the layout's prefix and the field's name in capitals: the collision field
``vx_after`` is ``COLL_VX_AFTER``, the model field ``u_star`` is ``M_U_STAR``; ``N_COLL``, ``N_MODEL``, ``N_CFG``
and so on are the lengths. Numba reads them as compile-time constants.

The loop's own state (time, step, mode, counters, the current sector's frame, the jump being measured) is one
structured record, :data:`RUN` (a numpy structured dtype: numba passes a record by reference, and plain Python
reads the same fields of a ``numpy.record``); the Python shell reads the run's counters from it.
"""

# kernels read the constants of this module
from __future__ import annotations

import numpy as np

from salt_core._jit import COMPILED


class Layout:
    """An ordered set of named fields, each with a unit and a doc line (and a dtype for the state record).

    Parameters
    ----------
    name : str
        What the layout holds (for messages and documentation).
    prefix : str
        Prefix of the index constants (``COLL`` gives ``COLL_T``).
    count : str, optional
        Name of the length constant (default ``N_`` + prefix).
    fields : sequence of (name, unit, doc) or (name, dtype, unit, doc)
        Units as in the parameters ("m", "m/s", "rad/s", "s", "1" for a pure number, "" for a code or a flag).
    """

    def __init__(self, name, prefix, fields, count=None):
        rows = [f if len(f) == 4 else (f[0], "f8", f[1], f[2]) for f in fields]
        self.name = name
        self.prefix = prefix
        self.count = count or f"N_{prefix}"
        self.names = tuple(r[0] for r in rows)
        self.dtypes = tuple(r[1] for r in rows)
        self.units = dict((r[0], r[2]) for r in rows)
        self.docs = dict((r[0], r[3]) for r in rows)
        if len(set(self.names)) != len(self.names):
            raise ValueError(f"layout {name!r} declares a field twice")
        self._index = {n: i for i, n in enumerate(self.names)}
        #: a structured dtype with one field per entry (the state record's), each field aligned
        self.dtype = np.dtype([(n, t) for n, t in zip(self.names, self.dtypes)], align=True)

    def __len__(self):
        return len(self.names)

    def index(self, name: str) -> int:
        """Position of field ``name``."""
        try:
            return self._index[name]
        except KeyError:
            raise KeyError(f"{self.name} has no field {name!r}; its fields are {', '.join(self.names)}") from None

    def constant(self, name: str) -> str:
        """The index constant's name for field ``name``."""
        return f"{self.prefix}_{name.upper()}"

    def constants(self) -> dict:
        """Index constants {PREFIX_NAME: position} and N_PREFIX: the length."""
        out = {self.constant(n): i for i, n in enumerate(self.names)}
        out[self.count] = len(self.names)
        return out


_STATE = (("x", "m", "centre, streamwise"), ("y", "m", "centre, vertical"), ("z", "m", "centre, lateral"),
          ("vx", "m/s", "velocity"), ("vy", "m/s", "velocity"), ("vz", "m/s", "velocity"),
          ("wx", "rad/s", "spin"), ("wy", "rad/s", "spin"), ("wz", "rad/s", "spin"))


def _suffixed(rows, suffix, what):
    return tuple((n + suffix, u, f"{d} {what}") for n, u, d in rows)


#: The particle state, nine floats (the Basset history components follow it in the integrator's state).
STATE = Layout("particle state", "S", _STATE, count="N_STATE")

#: One row per collision with a bed sphere (several rows share a time when contacts are resolved together).
COLLISION = Layout("collision record", "COLL", (
    ("t", "s", "time of the collision"),
    ("sector", "", "bed entry (index of its sector)"),
    ("sphere", "", "index of the bed sphere within the entry's sector"),
    ("nx", "1", "unit normal from the bed sphere's centre to the particle's"),
    ("ny", "1", "unit normal, vertical"),
    ("nz", "1", "unit normal, lateral"),
) + _STATE[:3] + _suffixed(_STATE[3:], "", "before the collision") + _suffixed(_STATE[3:], "_after",
                                                                                 "after the collision") + (
    ("simultaneous", "", "number of spheres touched at this instant, resolved together"),
    ("restitution", "1", "normal restitution used (dry, or wet from the impact Stokes number)"),
    ("mode", "", "motion before the collision (salt_core.layouts.MODE_NAMES)"),
))

#: One row per jump: from a take-off to the first collision of a later bed entry.
JUMP = Layout("jump record", "JUMP", (
    ("t_start", "s", "take-off time"),
    ("t_end", "s", "landing time"),
    ("x_start", "m", "take-off position, streamwise"),
    ("x_end", "m", "landing position, streamwise"),
    ("length", "m", "jump length x_end - x_start"),
    ("lateral_shift", "m", "lateral displacement"),
    ("duration", "s", "t_end - t_start"),
    ("height", "m", "highest particle bottom above the mean sphere top"),
    ("mean_velocity", "m/s", "length / duration"),
    ("impact_angle", "deg", "incoming path to the horizontal"),
    ("rebound_angle", "deg", "take-off path to the horizontal"),
    ("takeoff_collisions", "", "collisions in the take-off entry"),
    ("sector", "", "bed entry of the landing"),
))

#: One row per bed entry: its sector as drawn and extended, and the particle's state at entry and exit.
SECTOR = Layout("bed-entry record", "SECT", (
    ("t_entry", "s", "time of the zone entry"),
    ("centre_x", "m", "anticipated collision point, streamwise"),
    ("centre_z", "m", "anticipated collision point, lateral"),
    ("shift_x", "m", "random shift of the lattice, streamwise"),
    ("shift_z", "m", "random shift of the lattice, lateral"),
    ("origin_x", "m", "lattice origin, streamwise"),
    ("origin_z", "m", "lattice origin, lateral"),
    ("theta", "rad", "random rotation of the lattice about the vertical"),
    ("y0", "m", "sector level"),
    ("first_sphere", "", "row of the entry's first sphere in the sphere records"),
    ("n_spheres", "", "spheres of the sector, extensions included"),
    ("extensions", "", "sector extensions"),
    ("collisions", "", "collisions in the entry"),
    ("outcome", "", "how the entry ended (salt_core.layouts.ENTRY_NAMES)"),
    ("footprint_i", "", "lattice index of the last extension's footprint"),
    ("footprint_j", "", "lattice index of the last extension's footprint"),
) + _suffixed(_STATE, "", "at the zone entry") + (("t_exit", "s", "time of the zone exit (NaN if none)"),)
    + _suffixed(_STATE, "_exit", "at the zone exit (NaN if none)") + (
    ("eddy", "", "the eddy the grain is in at the entry (its index; -1 without eddies)"),
    ("eddy_end", "s", "when that eddy ends (inf without eddies)"),
    ("eddy_u", "m/s", "that eddy's fluctuation, streamwise"),
    ("eddy_v", "m/s", "that eddy's fluctuation, vertical"),
    ("eddy_w", "m/s", "that eddy's fluctuation, lateral")))
#: the bed-entry columns before the eddy state was added (tests/run_digest.py hashes these)
SECTOR_COLUMNS_BEFORE_EDDIES = 35

#: One row per bed sphere of an entry: the spheres of its random sector in the order drawn (with a support layer,
#: each followed by its support sphere), or the whole fixed bed.
SPHERE = Layout("bed-sphere record", "SPH", (
    ("sector", "", "bed entry the sphere belongs to"),
    ("i", "", "lattice index along the first lattice direction"),
    ("j", "", "lattice index along the second lattice direction"),
    ("x", "m", "centre, streamwise"),
    ("y", "m", "centre, vertical"),
    ("z", "m", "centre, lateral"),
    ("layer", "", "0: the random layer (or a fixed bed); 1: the support layer under it (its site is the random "
     "sphere's)"),
))

#: One row per path point (step ends and events), when the path is recorded.
PATH = Layout("path point", "PATH", (("t", "s", "time"),) + _STATE[:3])

#: The force model, packed by :func:`salt_core.dynamics.pack_model` (Basset entries follow when that term is on).
MODEL = Layout("force model", "M", (
    ("d", "m", "particle diameter d_s"),
    ("rho_s", "kg/m^3", "particle density"),
    ("rho_f", "kg/m^3", "fluid density"),
    ("nu", "m^2/s", "kinematic viscosity"),
    ("gx", "m/s^2", "gravity, streamwise (a bed slope rotates it)"),
    ("gy", "m/s^2", "gravity, vertical"),
    ("gz", "m/s^2", "gravity, lateral"),
    ("u_star", "m/s", "friction velocity u*"),
    ("y_ref", "m", "log-law origin"),
    ("y_r", "m", "roughness length k_s/30"),
    ("kappa", "1", "von Karman constant"),
    ("drag_law", "", "drag-law code (salt_core.forces.DRAG_LAWS), or the branch the stepper integrates"),
    ("c_l", "1", "shear-lift coefficient"),
    ("c_m", "1", "added-mass coefficient"),
    ("drag_on", "", "switch: drag (1.0 on, 0.0 off)"),
    ("shear_lift_on", "", "switch: shear lift"),
    ("magnus_on", "", "switch: Magnus lift"),
    ("added_mass_on", "", "switch: added mass"),
    ("fluid_accel_on", "", "switch: along-path fluid acceleration"),
    ("spin_torque_on", "", "switch: spin torque"),
    ("flow_side", "", "log-law branch at the centre: 0.0 the law; -1.0 / +1.0 a branch continued across y_r"),
    ("turbulence_on", "", "switch: eddy fluctuations of the flow (salt_core.turbulence)"),
    ("flow_depth", "m", "flow depth h (the intensity profile's scale)"),
    ("intensity_u", "1", "streamwise turbulence intensity at the bed, sigma_u / u*"),
    ("intensity_v", "1", "vertical turbulence intensity at the bed, sigma_v / u*"),
    ("intensity_w", "1", "lateral turbulence intensity at the bed, sigma_w / u*"),
    ("eddy_size", "1", "eddy size / mixing length kappa eta"),
    ("eddy_life", "1", "eddy lifetime / (size / rms fluctuation)"),
    ("eddy_key", "", "the run's key of the eddy draws (an integer below 2**53)"),
    ("turb_u", "m/s", "fluctuation of the current eddy, streamwise"),
    ("turb_v", "m/s", "fluctuation of the current eddy, vertical"),
    ("turb_w", "m/s", "fluctuation of the current eddy, lateral"),
), count="N_MODEL")

#: The run's configuration, packed by :func:`salt_core.saltation.config_vector`.
CONFIG = Layout("run configuration", "P", (
    ("kind", "", "bed kind (salt_core.bed.BED_KINDS)"),
    ("db", "m", "bed-sphere diameter d_b"),
    ("sigma", "m", "standard deviation of the sphere levels"),
    ("y0h", "m", "half range of the sector level y0"),
    ("rings", "", "rings of the base sector (2: 19 spheres)"),
    ("y_low", "m", "bed-zone bottom, particle centre"),
    ("y_high", "m", "bed-zone top, particle centre"),
    ("e", "1", "normal restitution (dry)"),
    ("mu", "1", "Coulomb friction"),
    ("beta0", "1", "tangential restitution of a sticking impact"),
    ("wet", "", "wet restitution on (1.0) or off"),
    ("mu_f", "Pa s", "dynamic viscosity of the fluid"),
    ("rtol", "1", "relative tolerance of the stepper"),
    ("t0", "s", "start time"),
    ("t_max", "s", "end time"),
    ("max_jumps", "", "jumps after which the run ends"),
    ("max_coll", "", "safety limit: collisions while the particle travels less than d_b"),
    ("max_ext", "", "sector extensions a bed entry's window holds before it drops spheres out of reach"),
    ("v_rest", "m/s", "speed below which the particle counts as at rest"),
    ("collapse_dt", "s", "bounce interval below which impacts become enduring contact"),
    ("record_path", "", "record the path (1.0) or not"),
    ("h_max", "s", "largest step"),
    ("max_steps", "", "safety limit: integrator steps"),
    ("keep_all", "", "keep every record (1.0), or the jump records alone (0.0: bounded memory)"),
    ("jump_flight", "m", "least horizontal flight between impacts that is a jump (0: a jump leaves the bed zone)"),
    ("support", "m", "depth of the support layer's centres below the sector level y0 (0: no support layer)"),
    ("stuck_time", "s", "with eddies: a rest this long ends the run stuck"),
    ("rest_drift", "m", "with eddies: a rest goes on across a move that ends within this distance of its start"),
    ("eddy_index", "", "with eddies: the eddy the run starts in (fluctuation in the model vector; -1: draw eddy 0)"),
    ("eddy_end", "s", "with eddies: when the eddy the run starts in ends"),
), count="N_CFG")

#: The contact context of the enduring-contact modes (:mod:`salt_core.motion`).
CONTEXT = Layout("contact context", "C", (
    ("cx", "m", "contact bed-sphere centre"),
    ("cy", "m", "contact bed-sphere centre"),
    ("cz", "m", "contact bed-sphere centre"),
    ("rc", "m", "contact distance (d_s + d_b)/2"),
    ("mu", "1", "friction coefficient"),
    ("c2x", "m", "second contact sphere centre (groove mode)"),
    ("c2y", "m", "second contact sphere centre"),
    ("c2z", "m", "second contact sphere centre"),
    ("ureg", "m/s", "slip speed below which groove friction is regularised"),
), count="N_CTX")

#: The regimes of a particle's motion that a run accounts its time and streamwise distance to (fields t_<name>,
#: x_<name> of RUN): free flight inside the bed zone (hops between impacts that do not leave it) and above it,
#: and the three enduring-contact modes.
REGIMES = (("hops", "in free flight inside the bed zone"), ("flight", "in free flight above the bed zone"),
           ("rolling", "rolling on one sphere"), ("sliding", "sliding on one sphere"),
           ("groove", "sliding along the groove of two spheres"),
           ("rest", "at rest, held by the spheres it touches (with eddies: until an eddy moves it again)"))
_REGIME_FIELDS = (tuple((f"t_{name}", "f8", "s", f"time {doc}") for name, doc in REGIMES)
                  + tuple((f"x_{name}", "f8", "m", f"streamwise distance {doc}") for name, doc in REGIMES))

#: The loop's state: one record instead of the loop's local variables (counters are read by the Python shell).
RUN = Layout("loop state", "R", (
    ("t", "f8", "s", "time"),
    ("h", "f8", "s", "next step size"),
    ("err", "f8", "1", "error norm of the last accepted step"),
    ("status", "i8", "", "run status (salt_core.layouts.STATUS_NAMES)"),
    ("reason", "i8", "", "why a run failed (salt_core.layouts.FAIL_NAMES)"),
    ("mode", "i8", "", "motion mode (salt_core.layouts.MODE_NAMES)"),
    ("contact_k", "i8", "", "sphere of an enduring contact (-1: none)"),
    ("contact_k2", "i8", "", "second sphere of a groove contact (-1: none)"),
    ("groove_forced", "?", "", "the groove was taken whatever its normal forces (the contact modes cycled)"),
    ("in_zone", "?", "", "the particle is in the bed zone"),
    ("build_now", "?", "", "a sector is to be built at the next step"),
    ("stalled", "i8", "", "events in a row after which the centre had not moved"),
    ("x_event", "f8", "m", "centre at the last event"),
    ("y_event", "f8", "m", "centre at the last event"),
    ("z_event", "f8", "m", "centre at the last event"),
    ("drag_rule", "i8", "", "how the drag branch is chosen in free flight (DRAG_OWN, DRAG_BY_SIDE, DRAG_HELD)"),
    ("sector", "i8", "", "current bed entry (-1: none yet)"),
    ("entry_row", "i8", "", "its row in the bed-entry records (0 when they are not kept)"),
    ("entry_spheres", "i8", "", "spheres drawn in the current entry (the next sphere's number in its sector)"),
    ("n_sites", "i8", "", "spheres in the current sector's window (salt_core.sectors)"),
    ("entry_dropped", "i8", "", "spheres of the current entry dropped from its window"),
    ("window_radius", "f8", "m", "a full window drops the spheres farther than this from the particle"),
    ("ox", "f8", "m", "current sector's lattice origin"),
    ("oz", "f8", "m", "current sector's lattice origin"),
    ("theta", "f8", "rad", "current sector's rotation"),
    ("cos_theta", "f8", "1", "its cosine"),
    ("sin_theta", "f8", "1", "its sine"),
    ("y0", "f8", "m", "current sector's level"),
    ("fi", "i8", "", "footprint of the last extension"),
    ("fj", "i8", "", "footprint of the last extension"),
    ("n_ext_entry", "i8", "", "extensions in the current entry"),
    ("entry_coll", "i8", "", "collisions in the current entry"),
    ("anchor_x", "f8", "m", "where the collisions of the current entry last moved a bed-sphere diameter on"),
    ("anchor_z", "f8", "m", "where the collisions of the current entry last moved a bed-sphere diameter on"),
    ("anchor_coll", "i8", "", "collisions since the particle was at the anchor"),
    ("anchor_t", "f8", "s", "when the particle was at the anchor"),
    ("rattle_x", "f8", "m", "where the collisions in a row began that stayed within a hundredth of d_s"),
    ("rattle_z", "f8", "m", "where the collisions in a row began that stayed within a hundredth of d_s"),
    ("rattle_n", "i8", "", "those collisions"),
    ("n_cand", "i8", "", "candidate spheres of the last step"),
    ("have_takeoff", "?", "", "a take-off was recorded"),
    ("left_zone", "?", "", "the particle left the zone since the take-off"),
    ("to_t", "f8", "s", "take-off time"),
    ("to_x", "f8", "m", "take-off position"),
    ("to_z", "f8", "m", "take-off position"),
    ("to_vx", "f8", "m/s", "take-off velocity"),
    ("to_vy", "f8", "m/s", "take-off velocity"),
    ("to_vz", "f8", "m/s", "take-off velocity"),
    ("to_entry_coll", "i8", "", "collisions of the take-off entry"),
    ("max_y", "f8", "m", "highest centre since the take-off"),
    ("last_coll_t", "f8", "s", "time of the last collision"),
    ("t_last_bed", "f8", "s", "time of the last contact with the bed"),
    ("n_coll", "i8", "", "collision records"),
    ("n_jumps", "i8", "", "jumps (records: at most the buffer's rows)"),
    ("n_sect", "i8", "", "bed entries"),
    ("n_sph", "i8", "", "sphere records"),
    ("n_drawn", "i8", "", "bed spheres drawn (each recorded, when the records are kept)"),
    ("n_path", "i8", "", "path points"),
    ("n_steps", "i8", "", "accepted steps"),
    ("n_rej", "i8", "", "rejected steps"),
    ("n_rhs", "i8", "", "right-hand-side evaluations"),
    ("n_ext", "i8", "", "sector extensions, all entries"),
    ("n_dropped", "i8", "", "spheres dropped from the sector windows, all entries"),
    ("n_eddies", "i8", "", "eddies drawn (the current one's index is one less)"),
    ("t_eddy", "f8", "s", "when the current eddy ends"),
    ("resting", "?", "", "at rest, held by the spheres it touches, until an eddy change moves it"),
    ("rest_since", "f8", "s", "when the present rest began"),
    ("rest_x", "f8", "m", "where the present rest began (inf before the first)"),
    ("rest_y", "f8", "m", "where the present rest began"),
    ("rest_z", "f8", "m", "where the present rest began"),
    ("n_reentrained", "i8", "", "rests that an eddy ended (the grain moved again)"),
    ("turb_u", "f8", "m/s", "the current eddy's fluctuation, streamwise"),
    ("turb_v", "f8", "m/s", "the current eddy's fluctuation, vertical"),
    ("turb_w", "f8", "m/s", "the current eddy's fluctuation, lateral"),
    ("t_acc", "f8", "s", "time up to which the motion is accounted to its regimes"),
    ("x_acc", "f8", "m", "streamwise position up to which the motion is accounted to its regimes"),
) + _REGIME_FIELDS, count="N_RUN")

LAYOUTS = (STATE, COLLISION, JUMP, SECTOR, SPHERE, PATH, MODEL, CONFIG, CONTEXT, RUN)
for _layout in LAYOUTS:
    globals().update(_layout.constants())

# ---- codes, each with its name (the io module writes names) ---------------------------------------------------
#: Run status codes and names.
STATUS_NAMES = ("running", "stuck", "suspended", "passed_through", "max_jumps", "time_limit", "failed")
RUNNING, STUCK, SUSPENDED, PASSED_THROUGH, MAX_JUMPS, TIME_LIMIT, FAILED = range(len(STATUS_NAMES))
#: Why a run failed.
FAIL_NAMES = ("none", "collision_cap", "extension_cap", "buffer", "step_underflow", "nonfinite", "step_budget")
(FAIL_NONE, FAIL_COLLISION_CAP, FAIL_EXTENSION_CAP, FAIL_BUFFER, FAIL_STEP_UNDERFLOW, FAIL_NONFINITE,
 FAIL_STEP_BUDGET) = range(len(FAIL_NAMES))
#: Motion modes (the ``mode`` of a collision record: the motion before it).
MODE_NAMES = ("free", "rolling", "sliding", "groove")
MODE_FREE, MODE_ROLL, MODE_SLIDE, MODE_GROOVE = range(len(MODE_NAMES))
#: How a bed entry ended.
ENTRY_NAMES = ("open", "left_zone", "stuck", "passed_through", "run_ended")
ENTRY_OPEN, ENTRY_LEFT, ENTRY_STUCK, ENTRY_PASSED, ENTRY_ENDED = range(len(ENTRY_NAMES))


def new_run_state(attributes=False):
    """A zeroed loop-state record (:data:`RUN`), as the kernels take it: a ``numpy.void`` for compiled kernels (the
    cheaper to make), a ``numpy.record`` (its fields read and set as attributes) for kernels run as plain Python,
    or with ``attributes``."""
    if COMPILED and not attributes:
        return np.zeros(1, dtype=RUN.dtype)[0]
    return np.zeros(1, dtype=RUN.dtype).view(np.recarray)[0]
