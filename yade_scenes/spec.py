"""What a YADE scene contains: frozen, validated specifications and their JSON form.

A :class:`SceneSpec` is everything the scene script needs and nothing it has to compute from salt_core except the
hydrodynamic force: fixed bed spheres (with salt_core's sector index, margin spheres flagged), one free sphere, its
initial state, the force model vector, the contact law and the numerics. Units are SI throughout (m, s, kg, rad).

Mass and forces in the DEM (docs/model.md §3): the analytic model integrates
``(m + C_m m_f) dv/dt = (m − m_f) g + F`` and ``I dω/dt = T`` with ``I = m d²/10``. In YADE the free sphere gets
``state.mass = M = m + C_m m_f`` and ``state.inertia = (I, I, I)``; NewtonIntegrator applies ``M g``, and the scene
imposes ``F + (m − m_f) g − M g`` and T each step (``salt_core.dynamics.dem_force_torque``, the same source as the
analytic run). ρ_f and C_m (0 with added mass off) are read from the model vector; without a model there is no
fluid at all (vacuum: no buoyancy, no added mass).
"""

from __future__ import annotations

import json
import math
from dataclasses import asdict, dataclass, field
from pathlib import Path

__all__ = ["ContactLaw", "BedSphere", "StopRules", "SceneSpec", "FORMAT", "UNITS", "write_json"]

FORMAT = "saltation-yade-scene/1"
UNITS = "SI: lengths m, times s, masses kg, densities kg/m^3, velocities m/s, spins rad/s, forces N"
CONTACT_KINDS = ("viscel", "hertz")
DT_FRACTION = 20  # dt must be <= tc / DT_FRACTION
CRASH_MODES = (None, "raise", "abort", "hang")
NEAR_GAP_FRACTION = 0.001  # default near_gap / d_s


def _positive(name, value, unit=""):
    if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
        raise ValueError(f"`{name}` must be a positive finite number{unit and ' [' + unit + ']'} (got {value!r})")


def _vector(name, value, n):
    try:
        vals = tuple(float(v) for v in value)
    except TypeError:
        raise ValueError(f"`{name}` must be a sequence of {n} numbers (got {value!r})") from None
    if len(vals) != n or not all(math.isfinite(v) for v in vals):
        raise ValueError(f"`{name}` must be {n} finite numbers (got {value!r})")
    return vals


@dataclass(frozen=True)
class ContactLaw:
    """Contact law of the bed–particle contacts and its calibration to Walton's (e, μ, β0).

    Parameters
    ----------
    kind : "viscel" (ViscElMat, default) or "hertz" (FrictMat + Hertz–Mindlin).
    e : target normal restitution, (0, 1].
    mu : Coulomb friction coefficient ≥ 0 (YADE friction angle atan μ).
    beta0 : target Walton tangential restitution, [−1, 1].
    tc : contact time [s]. ViscEl: YADE's ``tc``. Hertz: the Young modulus is chosen so that an impact at ``v_ref``
        lasts ``tc`` (Hertz time 2.868 (m*²/(R* E*² v))^(1/5)); faster impacts are shorter.
    en : YADE ``en``; default: for ViscEl the inversion of the clipped oscillator (calibrate.en_for_restitution),
        for Hertz ``e``.
    et : ViscEl ``et`` (Hertz ``es``, > 0); default: for ViscEl interpolated in the measured β(et) table
        (calibrate.et_for_beta), for Hertz ``e`` (Hertz–Mindlin's sticking impacts act like β ≈ 0 anyway).
    v_ref : reference impact speed [m/s] of the Hertz stiffness.
    poisson : Poisson ratio (Hertz).
    fixed_mass_factor : fixed spheres' state.mass is multiplied by this (ViscEl builds the contact from both masses;
        without the factor a contact with a fixed sphere is too soft, docs/yade.md).
    """

    kind: str = "viscel"
    e: float = 0.65
    mu: float = 0.1
    beta0: float = 0.0
    tc: float = 1e-5
    en: float | None = None
    et: float | None = None
    v_ref: float = 1.0
    poisson: float = 0.3
    fixed_mass_factor: float = 1e6

    def __post_init__(self):
        if self.kind not in CONTACT_KINDS:
            raise ValueError(f"`kind` must be one of {CONTACT_KINDS} (got {self.kind!r})")
        if not 0.0 < self.e <= 1.0:
            raise ValueError(f"restitution `e` must be in (0, 1] (got {self.e!r})")
        if not (self.mu >= 0.0 and math.isfinite(self.mu)):
            raise ValueError(f"friction `mu` must be >= 0 (got {self.mu!r})")
        if not -1.0 <= self.beta0 <= 1.0:
            raise ValueError(f"`beta0` must be in [-1, 1] (got {self.beta0!r})")
        _positive("tc", self.tc, "s")
        _positive("v_ref", self.v_ref, "m/s")
        _positive("fixed_mass_factor", self.fixed_mass_factor)
        from . import calibrate

        if self.en is None:
            en = calibrate.en_for_restitution(self.e) if self.kind == "viscel" else self.e
            object.__setattr__(self, "en", en)
        elif not 0.0 < self.en <= 1.0:
            raise ValueError(f"`en` must be in (0, 1] (got {self.en!r})")
        if self.et is None:
            et = calibrate.et_for_beta(self.beta0, self.e) if self.kind == "viscel" else self.e
            object.__setattr__(self, "et", et)
        elif not 0.0 < self.et <= 1.0:
            raise ValueError(f"`et` must be in (0, 1] (got {self.et!r})")

    @property
    def friction_angle(self) -> float:
        """YADE friction angle [rad] = atan μ."""
        return math.atan(self.mu)

    def to_json(self) -> dict:
        return asdict(self)

    @classmethod
    def from_json(cls, data: dict) -> "ContactLaw":
        return cls(**data)


@dataclass(frozen=True)
class BedSphere:
    """A fixed bed sphere: ``index`` in salt_core's sector numbering (margin spheres follow the sector's),
    ``centre`` (x, y, z) [m], diameter ``d`` [m], ``site`` the lattice indices (i, j), ``margin`` True for the
    ring added around the sector so that a deviating DEM particle does not fall off its edge."""

    index: int
    centre: tuple
    d: float
    site: tuple = (0, 0)
    margin: bool = False

    def __post_init__(self):
        object.__setattr__(self, "centre", _vector("centre", self.centre, 3))
        object.__setattr__(self, "site", tuple(int(s) for s in self.site))
        _positive("d", self.d, "m")


@dataclass(frozen=True)
class StopRules:
    """When a scene ends besides ``t_max``.

    stuck_speed [m/s], stuck_time [s]: *stuck* when the particle has been in contact with the bed without a break
    and the speed |v| of its centre has stayed below ``stuck_speed`` for ``stuck_time`` (salt_core's rest: a spin
    left in a pocket, with the centre at rest, does not move the grain on).
    rest_drift [m] or None: the rest goes on while the centre stays within this distance of where it began, even
    where a contact opens for a moment or the speed rises (a grain that rocks in its pocket as the eddies change
    the force); it is stuck when it is again in contact and slow at the end of ``stuck_time``. None: the rule
    above.
    """

    stuck_speed: float = 2e-3
    stuck_time: float = 0.02
    rest_drift: float | None = None

    def __post_init__(self):
        _positive("stuck_speed", self.stuck_speed, "m/s")
        _positive("stuck_time", self.stuck_time, "s")
        if self.rest_drift is not None:
            _positive("rest_drift", self.rest_drift, "m")

    def to_json(self) -> dict:
        return asdict(self)


@dataclass(frozen=True)
class SceneSpec:
    """One YADE scene: a free sphere over fixed bed spheres. See the module docstring for the mass convention.

    Parameters
    ----------
    name : label, unique within a batch.
    d_s, rho_s : particle diameter [m] and density [kg/m³].
    state0 : (x, y, z, vx, vy, vz, wx, wy, wz) at the start [m, m/s, rad/s].
    bed : the fixed spheres (may be empty).
    gravity : [m/s²].
    model : salt_core.dynamics model vector (force and torque evaluated in YADE each step by
        ``dem_force_torque``; its d, ρ_s and gravity must equal the scene's), or None for no fluid at all.
    contact : the contact law.
    dt : time step [s], at most tc/20 (docs/yade.md: e scatters ±0.011 at tc/20, ±0.001 at tc/200).
    t_max : simulated time limit [s] (status ``time_limit``).
    t0 : the salt_core time [s] of the start; reported times are t0 + YADE time.
    zone : (y_low, y_high) [m] bed zone: leaving it upwards ends the scene (``left_zone``); below ``y_low`` it is
        ``passed_through`` (between bed spheres) or ``left_bed`` (over the edge of the exported spheres); None: no
        zone test.
    stop : stuck criterion; stop_after_collisions : end after this many completed contacts (0: never) — status
        ``collisions``, used by calibration and impact tests.
    sample_dt : record the state every sample_dt seconds (0: no trajectory).
    bare_steps : with n > 0, the scene is only built and stepped n times by plain ``O.step()`` at ``dt``, nothing
        else (no checks, no fluid force, no log): the cost of YADE's own step on it, the floor of any script
        that steps from Python (the record's ``counters["bare_seconds"]``, and ``"build_seconds"`` the scene's
        build; status "bare").
    crash : fault injection for tests: "raise" raises inside the scene, "abort" calls os.abort() (kills YADE),
        "hang" sleeps forever (the launcher's timeout kills the process).
    contact_inertia : "m" (default): I = m d²/10 always. "M": I = M d²/10 while the particle touches the bed, so
        that with added mass on the contact impulse splits between translation and spin as in salt_core's Walton
        law (2/7 for a solid sphere of the mass M that moves); without a fluid both are the same.
    flow_engine : "python" (default): the fluid force is salt_core's, evaluated in YADE's Python each step.
        "native": YADE's HydroForceEngine (C++): drag 0.44 + 24.4/Re (the model's drag law must be "yade-hydro"),
        buoyancy and optionally shear lift, in a rotated frame (YADE's X, Y, Z = x, −z, y: its vertical is z),
        with the log law sampled on ``native_cells`` cells over ``native_range`` = (y_bottom, y_top) [m]
        (piecewise constant; a particle outside the range gets no fluid force at all, buoyancy included). It has
        no Magnus force, spin torque or added mass: the model must have them off.
    diagnostics : also report the bed bodies' centres and masses as YADE holds them (``bed_bodies``).
    dt_free : time step [s] while no bed sphere is near (None: ``dt`` everywhere). The scene steps at ``dt`` while
        the surface gap to the nearest bed sphere is below ``near_gap`` + 2 |v| dt_free (two free-flight steps of
        travel at the current speed) or a contact is open, and at ``dt_free`` otherwise.
    force_interval : while at ``dt_free``, the imposed fluid force and torque are evaluated again after this much
        simulated time [s] (0: every step, near the bed too), and always where the time step changes and where a
        contact begins or ends. near_force_steps : near the bed and in contact (at ``dt``), every this many steps
        (with ``force_interval`` > 0).
    near_gap : see ``dt_free`` [m]; None: ``NEAR_GAP_FRACTION`` d_s.
    bed_on_demand : a bed sphere enters the YADE scene only once the particle comes within ``INSERT_REACH`` bed
        diameters (horizontally, beyond contact reach) of it, and stays. Spheres it never comes near cost YADE
        nothing, so that an export can reach far ahead of the grain; the contacts are those of the whole bed (a
        sphere is in the scene before the particle can reach it). Not with ``flow_engine`` = 'native'.
    eddies : with the model's eddy fluctuations on (salt_core.turbulence): (key, index, end, (u', v', w')), the run's
        eddy key, the eddy the grain is in at the start, the salt_core time [s] it ends and its fluctuation [m/s].
        The scene imposes that fluctuation until then, and draws each next eddy by the same rule from the DEM's
        own state (the same draws by index). None: no fluctuations (the model's must be off).
    """

    name: str
    d_s: float
    rho_s: float
    state0: tuple
    bed: tuple = ()
    gravity: tuple = (0.0, -9.81, 0.0)
    model: tuple | None = None
    contact: ContactLaw = field(default_factory=ContactLaw)
    dt: float = 5e-8
    t_max: float = 1.0
    t0: float = 0.0
    zone: tuple | None = None
    stop: StopRules = field(default_factory=StopRules)
    stop_after_collisions: int = 0
    sample_dt: float = 0.0
    crash: str | None = None
    diagnostics: bool = False
    contact_inertia: str = "m"
    flow_engine: str = "python"
    native_range: tuple | None = None
    native_cells: int = 2000
    dt_free: float | None = None
    force_interval: float = 0.0
    near_force_steps: int = 1
    near_gap: float | None = None
    bare_steps: int = 0
    bed_on_demand: bool = False
    eddies: tuple | None = None

    def __post_init__(self):
        if not isinstance(self.name, str) or not self.name:
            raise ValueError(f"`name` must be a non-empty string (got {self.name!r})")
        _positive("d_s", self.d_s, "m")
        _positive("rho_s", self.rho_s, "kg/m^3")
        object.__setattr__(self, "state0", _vector("state0", self.state0, 9))
        object.__setattr__(self, "gravity", _vector("gravity", self.gravity, 3))
        object.__setattr__(self, "bed", tuple(b if isinstance(b, BedSphere) else BedSphere(**b) for b in self.bed))
        if self.model is not None:
            object.__setattr__(self, "model", tuple(float(v) for v in self.model))
            self._check_model()
        if isinstance(self.contact, dict):
            object.__setattr__(self, "contact", ContactLaw.from_json(self.contact))
        if isinstance(self.stop, dict):
            object.__setattr__(self, "stop", StopRules(**self.stop))
        _positive("dt", self.dt, "s")
        _positive("t_max", self.t_max, "s")
        bound = self.contact.tc / DT_FRACTION
        if self.dt > bound * (1 + 1e-12):
            raise ValueError(f"`dt` must be <= tc/{DT_FRACTION} = {bound:.3g} s for a contact time tc = "
                             f"{self.contact.tc:.3g} s (got {self.dt:.3g} s); take dt = tc/50 ... tc/200")
        if self.zone is not None:
            zone = _vector("zone", self.zone, 2)
            if not zone[0] < zone[1]:
                raise ValueError(f"`zone` must be (y_low, y_high) with y_low < y_high (got {self.zone!r})")
            object.__setattr__(self, "zone", zone)
        if self.crash not in CRASH_MODES:
            raise ValueError(f"`crash` must be one of {CRASH_MODES} (got {self.crash!r})")
        if not (isinstance(self.bare_steps, int) and not isinstance(self.bare_steps, bool) and self.bare_steps >= 0):
            raise ValueError(f"`bare_steps` must be an integer >= 0 steps (0: the scene as it runs) "
                             f"(got {self.bare_steps!r})")
        if self.contact_inertia not in ("m", "M"):
            raise ValueError(f"`contact_inertia` must be 'm' or 'M' (got {self.contact_inertia!r})")
        if self.flow_engine not in ("python", "native"):
            raise ValueError(f"`flow_engine` must be 'python' or 'native' (got {self.flow_engine!r})")
        if self.flow_engine == "native" and self.bed_on_demand:
            raise ValueError("`bed_on_demand` needs `flow_engine` = 'python' (HydroForceEngine sizes its arrays on "
                             "the bodies of the scene at its start)")
        if self.flow_engine == "native":
            self._check_native()
        self._check_schedule()
        self._check_eddies()
        if self.stop_after_collisions < 0 or self.sample_dt < 0:
            raise ValueError("`stop_after_collisions` and `sample_dt` must be >= 0")
        idx = [b.index for b in self.bed]
        if len(set(idx)) != len(idx):
            raise ValueError("bed sphere indices must be unique")

    def _check_schedule(self):
        if self.dt_free is not None:
            _positive("dt_free", self.dt_free, "s")
            if self.dt_free < self.dt:
                raise ValueError(f"`dt_free` must be >= dt = {self.dt:.3g} s (got {self.dt_free:.3g} s)")
        if not (isinstance(self.force_interval, (int, float)) and math.isfinite(self.force_interval)
                and self.force_interval >= 0):
            raise ValueError(f"`force_interval` must be >= 0 s (got {self.force_interval!r})")
        if not (isinstance(self.near_force_steps, int) and self.near_force_steps >= 1):
            raise ValueError(f"`near_force_steps` must be an integer >= 1 (got {self.near_force_steps!r})")
        if self.near_gap is not None:
            _positive("near_gap", self.near_gap, "m")
        if self.flow_engine == "native" and (self.dt_free is not None or self.force_interval > 0):
            raise ValueError("`flow_engine` = 'native' steps at `dt` with its own force every step: give neither "
                             f"`dt_free` (got {self.dt_free!r}) nor `force_interval` (got {self.force_interval!r})")

    def _check_eddies(self):
        from salt_core import dynamics as dy

        on = self.model is not None and self.model[dy.M_TURBULENCE_ON] != 0.0
        if self.eddies is None:
            if on:
                raise ValueError("the model has eddy fluctuations on: give `eddies` = (key, index, end [s], "
                                 "(u', v', w') [m/s]), the eddy the grain is in at the start")
            return
        if not on:
            raise ValueError("`eddies` needs a model with eddy fluctuations on (salt_core.saltation.model_vector "
                             "of flow.turbulence = 'eddies')")
        if self.flow_engine == "native":
            raise ValueError("`eddies` needs `flow_engine` = 'python' (HydroForceEngine has no fluctuations)")
        key, index, end, fluct = self.eddies
        if not (isinstance(key, int) and 0 <= key < 2 ** 53 and isinstance(index, int) and index >= 0):
            raise ValueError(f"`eddies` key must be an integer in [0, 2**53) and index an integer >= 0 (got "
                             f"{key!r}, {index!r})")
        if not (float(end) > self.t0):
            raise ValueError(f"`eddies` end = {end!r} s must be after the start t0 = {self.t0} s")
        object.__setattr__(self, "eddies", (key, index, float(end), _vector("eddies fluctuation", fluct, 3)))

    def _check_native(self):
        from salt_core import dynamics as dy
        from salt_core.forces import DRAG_YADE_HYDRO

        if self.model is None:
            raise ValueError("`flow_engine` = 'native' needs the `model` vector")
        if int(self.model[dy.M_DRAG_LAW]) != DRAG_YADE_HYDRO or not self.model[dy.M_DRAG_ON]:
            raise ValueError("`flow_engine` = 'native' (HydroForceEngine) needs drag on with the drag law "
                             "'yade-hydro' (0.44 + 24.4/Re): pack the model with drag_law='yade-hydro'")
        for name, k in (("magnus", dy.M_MAGNUS_ON), ("spin_torque", dy.M_SPIN_TORQUE_ON),
                        ("added_mass", dy.M_ADDED_MASS_ON), ("fluid_accel", dy.M_FLUID_ACCEL_ON)):
            if self.model[k]:
                raise ValueError(f"`flow_engine` = 'native': HydroForceEngine has no {name} term; "
                                 f"pack the model with {name}=False")
        if self.native_range is None:
            raise ValueError("`flow_engine` = 'native' needs `native_range` = (y_bottom, y_top) [m], the span of "
                             "HydroForceEngine's profile (outside it the particle gets no fluid force)")
        lo, hi = _vector("native_range", self.native_range, 2)
        if not lo < self.state0[1] < hi:
            raise ValueError(f"`native_range` = ({lo}, {hi}) m must contain the start level y = {self.state0[1]} m")
        object.__setattr__(self, "native_range", (lo, hi))
        if int(self.native_cells) < 10:
            raise ValueError(f"`native_cells` must be >= 10 (got {self.native_cells})")

    def _native_profile(self):
        """HydroForceEngine's settings: vxFluid[k] (k = 1..n) is the log law at the centre of cell k−1."""
        if self.flow_engine != "native":
            return None
        from salt_core import dynamics as dy
        from salt_core.flow import log_law_velocity

        lo, hi = self.native_range
        n = int(self.native_cells)
        dz = (hi - lo) / n
        m = self.model
        u = [float(log_law_velocity(lo, m[dy.M_U_STAR], m[dy.M_Y_REF], m[dy.M_Y_R], m[dy.M_KAPPA]))]
        u += [float(log_law_velocity(lo + (k + 0.5) * dz, m[dy.M_U_STAR], m[dy.M_Y_REF], m[dy.M_Y_R],
                                     m[dy.M_KAPPA])) for k in range(n)]
        return {"z_ref": lo, "delta_z": dz, "n_cell": n, "vx_fluid": u, "dens_fluid": m[dy.M_RHO_F],
                "visco_dyn": m[dy.M_RHO_F] * m[dy.M_NU], "lift": bool(m[dy.M_SHEAR_LIFT_ON]), "cl": m[dy.M_C_L]}

    def _check_model(self):
        from salt_core import dynamics as dy

        if len(self.model) != dy.N_MODEL:
            raise ValueError(f"`model` must have {dy.N_MODEL} entries (salt_core.dynamics.pack_model), "
                             f"got {len(self.model)}")
        for name, k, value in (("d_s", dy.M_D, self.d_s), ("rho_s", dy.M_RHO_S, self.rho_s),
                               ("gravity[0]", dy.M_GX, self.gravity[0]), ("gravity[1]", dy.M_GY, self.gravity[1]),
                               ("gravity[2]", dy.M_GZ, self.gravity[2])):
            if not math.isclose(self.model[k], value, rel_tol=1e-12, abs_tol=1e-300):
                raise ValueError(f"`{name}` = {value} differs from the model vector's {self.model[k]}")

    @property
    def rho_f(self) -> float:
        """Fluid density [kg/m³] (0 without a model)."""
        if self.model is None:
            return 0.0
        from salt_core import dynamics as dy

        return self.model[dy.M_RHO_F]

    @property
    def c_m(self) -> float:
        """Added-mass coefficient in use (0 with added mass off or without a model)."""
        if self.model is None:
            return 0.0
        from salt_core import dynamics as dy

        return self.model[dy.M_C_M] if self.model[dy.M_ADDED_MASS_ON] != 0.0 else 0.0

    # derived numbers ------------------------------------------------------------------------------------------
    @property
    def volume(self) -> float:
        return math.pi * self.d_s**3 / 6.0

    @property
    def mass(self) -> float:
        """Particle mass m = ρ_s V [kg]."""
        return self.rho_s * self.volume

    @property
    def yade_mass(self) -> float:
        """Mass given to YADE, M = m + C_m m_f [kg]."""
        return self.mass + self.c_m * self.rho_f * self.volume

    @property
    def inertia(self) -> float:
        """Moment of inertia I = m d²/10 [kg m²] (the added mass does not rotate)."""
        return self.mass * self.d_s**2 / 10.0

    # JSON -----------------------------------------------------------------------------------------------------
    def to_json(self) -> dict:
        """A plain dict (JSON-ready), with the derived mass, inertia and constant force for the scene script."""
        return {
            "name": self.name,
            "d_s": self.d_s,
            "rho_s": self.rho_s,
            "state0": list(self.state0),
            "bed": [{"index": b.index, "centre": list(b.centre), "d": b.d, "site": list(b.site),
                     "margin": b.margin} for b in self.bed],
            "gravity": list(self.gravity),
            "model": None if self.model is None else list(self.model),
            "contact": self.contact.to_json(),
            "dt": self.dt,
            "t_max": self.t_max,
            "t0": self.t0,
            "zone": None if self.zone is None else list(self.zone),
            "stop": self.stop.to_json(),
            "stop_after_collisions": self.stop_after_collisions,
            "sample_dt": self.sample_dt,
            "crash": self.crash,
            "diagnostics": self.diagnostics,
            "contact_inertia": self.contact_inertia,
            "flow_engine": self.flow_engine,
            "native_range": None if self.native_range is None else list(self.native_range),
            "native_cells": self.native_cells,
            "dt_free": self.dt_free,
            "force_interval": self.force_interval,
            "near_force_steps": self.near_force_steps,
            "near_gap": self.near_gap,
            **({"bare_steps": self.bare_steps} if self.bare_steps else {}),
            "bed_on_demand": self.bed_on_demand,
            "eddies": None if self.eddies is None else list(self.eddies[:3]) + [list(self.eddies[3])],
            "derived": {"mass": self.mass, "yade_mass": self.yade_mass, "inertia": self.inertia,
                        "inertia_contact": self.inertia if self.contact_inertia == "m" else
                        self.yade_mass * self.d_s**2 / 10.0,
                        "native": self._native_profile(),
                        "rho_f": self.rho_f, "c_m": self.c_m,
                        "friction_angle": self.contact.friction_angle,
                        "near_gap": NEAR_GAP_FRACTION * self.d_s if self.near_gap is None else self.near_gap},
        }

    @classmethod
    def from_json(cls, data: dict) -> "SceneSpec":
        data = {k: v for k, v in data.items() if k != "derived"}
        data["bed"] = tuple(BedSphere(**b) for b in data.get("bed", ()))
        if data.get("model") is not None:
            data["model"] = tuple(data["model"])
        return cls(**data)


def write_json(path, doc, *, indent=None) -> None:
    """Write ``doc`` as JSON to ``path`` atomically: a temporary file of this process and thread beside it, then a
    rename, so that a reader (or a batch killed while writing) sees the old file or the whole new one."""
    from salt_core.io import write_atomically
    write_atomically(Path(path), json.dumps(doc, indent=indent) + "\n")
