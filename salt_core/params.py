"""Run parameters: frozen dataclasses with units, docs and bounds, validated when built.

Every field declares its metadata in one place (``unit``, ``doc``, ``bounds`` or ``choices``, ``source``); the
same table drives validation, the ``saltation params`` listing, the TOML round trip and the metadata test. All
values are SI. Defaults are the paper's Fig. 4 case (d_s = d_b = 5 mm, sigma = d_b/3, u* = 0.025 m/s) in water
at 20 degC; see ``docs/model.md`` and the README for their sources.
"""

from __future__ import annotations

import dataclasses
import difflib
import math
import warnings
from dataclasses import dataclass, field, fields
from typing import Any

import numpy as np

from salt_core.forces import DRAG_LAWS

__all__ = [
    "Particle", "Bed", "Fluid", "Flow", "Contact", "Forces", "Numerics", "Start", "SaltationParams",
    "PhysicsWarning", "ConfigWarning", "SHIELDS_CURVES", "critical_shields", "load_toml", "dumps_toml",
    "params_from_dict", "OTHER_SECTIONS", "register_sections",
]


class PhysicsWarning(UserWarning):
    """A parameter set that is allowed but lies outside the validity range of a model assumption."""


class ConfigWarning(UserWarning):
    """A section of a configuration file that belongs to another command, left unread by this one."""


#: sections that a parameter file may hold for another command of the project, {section: command}: one file serves
#: `saltation simulate` and `saltation report` alike, and a command names the sections it does not read
#: (:func:`load_toml`). The packages above salt_core register theirs (:func:`register_sections`).
OTHER_SECTIONS: dict = {}


def register_sections(sections, command: str) -> None:
    """Declare ``sections`` (names of TOML tables) as read by ``command``, not by the parameter set."""
    OTHER_SECTIONS.update({str(s): command for s in sections})


def _p(default, unit, doc, bounds=None, choices=None, source=None, integer=False):
    """A parameter field: ``bounds`` is (low, high, low_inclusive, high_inclusive); None means unbounded."""
    return field(default=default, metadata=dict(unit=unit, doc=doc, bounds=bounds, choices=choices,
                                                source=source, integer=integer))


def _fmt_range(bounds, unit):
    lo, hi, lo_in, hi_in = bounds
    left = "[" if lo_in else "("
    right = "]" if hi_in else ")"
    lo_s = "-inf" if lo is None else f"{lo:g}"
    hi_s = "inf" if hi is None else f"{hi:g}"
    u = f" {unit}" if unit and unit != "1" else ""
    return f"{left}{lo_s}, {hi_s}{right}{u}"


def _fmt_value(value, unit):
    u = f" {unit}" if unit and unit != "1" else ""
    return f"{value!r}{u}"


class _Group:
    """Validation shared by all parameter groups, driven by the field metadata."""

    _section = ""

    def __post_init__(self):
        for f in fields(self):
            meta = f.metadata
            value = getattr(self, f.name)
            name = f"{self._section}.{f.name}"
            if meta.get("choices") is not None:
                if value not in meta["choices"]:
                    allowed = ", ".join(repr(c) for c in meta["choices"])
                    raise ValueError(f"`{name}` must be one of {allowed} (got {value!r})")
                continue
            if isinstance(f.default, bool):
                if not isinstance(value, (bool, np.bool_)):
                    raise ValueError(f"`{name}` must be true or false (got {value!r})")
                object.__setattr__(self, f.name, bool(value))
                continue
            if meta.get("integer"):
                if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, np.integer)):
                    raise ValueError(f"`{name}` must be an integer (got {value!r})")
                value = int(value)   # numpy integers are stored as Python ints (TOML, JSON, repr)
                object.__setattr__(self, f.name, value)
            elif isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, float, np.integer, np.floating)):
                raise ValueError(f"`{name}` must be a number in {meta['unit']} (got {value!r})")
            else:
                value = float(value) if isinstance(f.default, float) else value
                object.__setattr__(self, f.name, value)
                if not math.isfinite(value):
                    raise ValueError(f"`{name}` must be finite (got {value!r})")
            bounds = meta.get("bounds")
            if bounds is not None:
                lo, hi, lo_in, hi_in = bounds
                bad = ((lo is not None and (value < lo or (value == lo and not lo_in)))
                       or (hi is not None and (value > hi or (value == hi and not hi_in))))
                if bad:
                    raise ValueError(f"`{name}` must be in {_fmt_range(bounds, meta['unit'])} "
                                     f"(got {_fmt_value(value, meta['unit'])})")


@dataclass(frozen=True)
class Particle(_Group):
    """The saltating sphere."""
    _section = "particle"
    diameter: float = _p(5e-3, "m", "saltating-sphere diameter d_s", (1e-5, 0.1, True, True),
                         source="paper Fig. 4 (5 mm)")
    density: float = _p(2650.0, "kg/m^3", "particle density rho_s (must exceed the fluid's)",
                        (100.0, 25000.0, True, True), source="quartz sand")


@dataclass(frozen=True)
class Bed(_Group):
    """The bed of fixed spheres (the paper's random hexagonal sectors, or Sekine & Kikkawa's cubic packing)."""
    _section = "bed"
    kind: str = _p("hexagonal", "", "in-plane packing of bed spheres", choices=("hexagonal", "cubic"),
                   source="paper §2.2 (hexagonal); Sekine & Kikkawa 1992 (cubic)")
    diameter: float = _p(5e-3, "m", "bed-sphere diameter d_b", (1e-5, 0.1, True, True), source="paper Fig. 4")
    sigma_rel: float = _p(1.0 / 3.0, "1", "std. deviation of bed-sphere levels, sigma/d_b", (0.0, 1.0, True, True),
                          source="Sekine & Kikkawa 1992 (sigma = d_b/3)")
    y0_half_range_rel: float = _p(0.2, "1", "half range of the uniform sector level y0, in d_b",
                                  (0.0, 1.0, True, True), source="paper §2.3 step 4")
    rings: int = _p(2, "1", "hexagon rings of a sector (2 gives the paper's 19 spheres)", (1, 8, True, True),
                    source="paper Fig. 2", integer=True)
    support_layer: bool = _p(False, "", "a regular layer of the same lattice one layer down, in the hollows under "
                             "the deepest random sphere: a thick bed no grain of d_s > 0.155 d_b (hexagonal) or "
                             "0.414 d_b (cubic) falls through (off: the paper's single random layer)",
                             source="docs/model.md §1")


@dataclass(frozen=True)
class Fluid(_Group):
    """The carrier fluid (water at 20 degC by default)."""
    _section = "fluid"
    density: float = _p(998.2, "kg/m^3", "fluid density rho_f", (1.0, 2000.0, True, True), source="water, 20 degC")
    kinematic_viscosity: float = _p(1.004e-6, "m^2/s", "kinematic viscosity nu", (1e-8, 1e-2, True, True),
                                    source="water, 20 degC")


@dataclass(frozen=True)
class Flow(_Group):
    """Steady uniform rough-wall log-law flow along x."""
    _section = "flow"
    u_star: float = _p(0.025, "m/s", "shear velocity u*", (0.0, 2.0, True, True), source="paper Fig. 4")
    kappa: float = _p(0.41, "1", "von Karman constant", (0.3, 0.5, True, True))
    ks_rel: float = _p(1.0, "1", "equivalent roughness k_s / d_b (literature: 1-3); y_r = k_s/30",
                       (0.1, 10.0, True, True), source="docs/model.md §2")
    y_ref_rel: float = _p(0.25, "1", "log-law origin y_ref / d_b (0.25 = a quarter d_b below the mean sphere top)",
                          (-1.0, 1.5, True, True), source="docs/model.md §2")
    slope: float = _p(0.0, "rad", "bed slope angle (rotates gravity about z)", (0.0, 0.3, True, True))
    gravity: float = _p(9.81, "m/s^2", "gravitational acceleration", (0.1, 100.0, True, True))
    shields_curve: str = _p("soulsby-whitehouse", "", "curve for the critical Shields number",
                            choices=("soulsby-whitehouse", "brownlie"),
                            source="Soulsby & Whitehouse 1997; Brownlie 1981")
    turbulence: str = _p("none", "", "velocity fluctuations: none (the mean log law) or eddies (frozen eddies "
                                     "drawn at the grain, an eddy-interaction model)", choices=("none", "eddies"),
                         source="Gosman & Ioannides 1983; docs/model.md §2.1")
    depth: float = _p(0.1, "m", "flow depth h (eddies: the intensity profile's scale)", (1e-3, 100.0, True, True))
    intensity_u: float = _p(2.30, "1", "eddies: streamwise intensity at the bed, sigma_u/u* = c_u exp(-eta/h)",
                            (0.0, 5.0, True, True), source="Nezu 1977; Nezu & Nakagawa 1993")
    intensity_v: float = _p(1.27, "1", "eddies: vertical intensity at the bed, sigma_v/u* = c_v exp(-eta/h)",
                            (0.0, 5.0, True, True), source="Nezu 1977; Nezu & Nakagawa 1993")
    intensity_w: float = _p(1.63, "1", "eddies: lateral intensity at the bed, sigma_w/u* = c_w exp(-eta/h)",
                            (0.0, 5.0, True, True), source="Nezu 1977; Nezu & Nakagawa 1993")
    eddy_size: float = _p(1.0, "1", "eddies: size l_e / (kappa eta), Prandtl's mixing length",
                          (0.01, 10.0, True, True), source="Gosman & Ioannides 1983; docs/model.md §2.1")
    eddy_lifetime: float = _p(1.0, "1", "eddies: lifetime / (l_e / rms fluctuation)", (0.01, 10.0, True, True),
                              source="Gosman & Ioannides 1983; docs/model.md §2.1")
    stuck_time: float = _p(0.5, "s", "eddies: a grain at rest this long is stuck (rest is tested again at every "
                                     "eddy change)", (0.0, 1e4, True, True), source="docs/model.md §2.1")
    rest_drift: float = _p(0.01, "d_s", "eddies: a rest goes on across a re-entrainment after which the grain "
                                        "rests again within this distance of where the rest began (a grain "
                                        "rattling in its pocket); 0: every re-entrainment ends it",
                           (0.0, 1.0, True, True), source="docs/model.md §2.1")


@dataclass(frozen=True)
class Contact(_Group):
    """Walton's three-parameter hard-sphere impact law."""
    _section = "contact"
    restitution: float = _p(0.65, "1", "normal restitution e", (0.0, 1.0, True, True),
                            source="fits to sand saltation data (docs/model.md §4)")
    friction: float = _p(0.1, "1", "Coulomb friction coefficient mu", (0.0, 2.0, True, True),
                         source="fits to sand saltation data (docs/model.md §4)")
    beta0: float = _p(0.0, "1", "tangential restitution beta0 of a sticking impact (0: contact point stops)",
                      (-1.0, 1.0, True, True), source="Walton 1993; Lukerchenko et al.")
    wet: bool = _p(False, "", "wet restitution e = e_dry exp(-35/St) (impact Stokes number St)",
                   source="docs/model.md §4")


@dataclass(frozen=True)
class Forces(_Group):
    """Which terms of the equation of motion are on, and their coefficients."""
    _section = "forces"
    drag_law: str = _p("schiller-naumann", "", "drag coefficient law",
                       choices=tuple(DRAG_LAWS),
                       source="Schiller & Naumann 1933; Yen 1992; YADE HydroForceEngine")
    drag: bool = _p(True, "", "drag force")
    shear_lift: bool = _p(True, "", "shear lift (Wiberg & Smith 1985)")
    lift_coefficient: float = _p(0.2, "1", "shear-lift coefficient C_L", (0.0, 1.0, True, True),
                                 source="Wiberg & Smith 1985")
    magnus: bool = _p(True, "", "Magnus lift (Rubinow & Keller 1961)")
    added_mass: bool = _p(True, "", "added mass")
    added_mass_coefficient: float = _p(0.5, "1", "added-mass coefficient C_m", (0.0, 1.0, True, True))
    fluid_accel: bool = _p(False, "", "along-path fluid acceleration C_m m_f v_y du/dy (Wiberg-Smith variant)")
    spin_torque: bool = _p(True, "", "fluid torque on the spin (Dennis et al. 1980, Stokes limit)")
    basset: bool = _p(False, "", "Basset history force (exponential-sum history, reset at each collision; "
                                 "left out in enduring contact)", source="docs/model.md §3; salt_core.dynamics")
    basset_window: float = _p(1e-3, "s", "Basset: the most recent part of the history taken at the current "
                                         "relative acceleration (no history state is faster)", (1e-6, 1.0, True, True))
    basset_history: float = _p(1.0, "s", "Basset: the longest history represented to better than 0.2 %",
                               (1e-3, 1e5, True, True))

    def __post_init__(self):
        super().__post_init__()
        if self.basset and self.basset_window * 10.0 > self.basset_history:
            raise ValueError(f"`forces.basset_window` must be at most a tenth of `forces.basset_history` (got "
                             f"{self.basset_window:g} s and {self.basset_history:g} s)")


@dataclass(frozen=True)
class Numerics(_Group):
    """Integrator tolerances, limits and the thresholds of the sticking criterion."""
    _section = "numerics"
    rtol: float = _p(3e-7, "1", "relative tolerance of the flight integrator", (1e-13, 1e-2, True, True))
    atol_rel: float = _p(1e-8, "1", "absolute tolerance, in units of d_s, d_s*sqrt(g/d_s) for velocities",
                         (1e-14, 1e-2, True, True))
    t_max: float = _p(30.0, "s", "time limit of a trajectory", (1e-3, 1e5, True, True))
    max_jumps: int = _p(100, "1", "number of jumps after which a trajectory ends", (1, 10_000_000, True, True),
                        integer=True)
    max_collisions: int = _p(2000, "1", "collisions while the particle travels less than one bed-sphere diameter, "
                             "faster than one per collapse interval, before the run ends as failed (a safety limit)",
                             (10, 1_000_000, True, True),
                             integer=True)
    max_steps: int = _p(10_000_000, "1", "integrator steps of a trajectory before it ends as failed (a safety "
                        "limit: seconds of work)",
                        (100, 10**10, True, True), integer=True)
    max_extensions: int = _p(200, "1", "sector extensions a bed entry's window holds before it drops the spheres "
                             "out of the particle's reach (they stay in the records)", (1, 10_000, True, True),
                             integer=True)
    rest_speed_rel: float = _p(1e-3, "1", "speed below which a particle in contact is at rest, in sqrt(g d_s)",
                               (1e-8, 0.5, True, True), source="sticking criterion (docs/model.md §5)")
    collapse_gap_rel: float = _p(1e-6, "1", "bounce interval below which bouncing is an inelastic collapse, in "
                                 "sqrt(d_s/g)", (1e-12, 1e-1, True, True), source="sticking criterion")


@dataclass(frozen=True)
class Start(_Group):
    """Initial state of a trajectory: a release, a launch with a given velocity and spin, or a saltating state.

    ``kind`` picks which fields are read (docs/model.md §1, "Start"): ``release`` reads ``height_rel``,
    ``velocity_rel`` and ``spin``; ``launch`` reads ``height_rel``, ``launch_speed``, ``launch_angle`` and ``spin``;
    ``saltating`` reads ``source_u_star``, ``source_jump`` and ``source_seed``. The others keep their values unread.
    """
    _section = "start"
    kind: str = _p("release", "", "start condition", choices=("release", "launch", "saltating"),
                   source="docs/model.md §1")
    height_rel: float = _p(1.0, "1", "release or launch height of the particle bottom above the mean sphere top, "
                                     "in d_s", (0.0, 1000.0, True, True))
    velocity_rel: float = _p(0.0, "1", "release: initial streamwise velocity as a fraction of the local fluid "
                                       "velocity", (0.0, 2.0, True, True))
    launch_speed: float = _p(0.0, "m/s", "launch: speed of the particle centre", (0.0, 20.0, True, True))
    launch_angle: float = _p(0.0, "deg", "launch: angle of the velocity above the streamwise (+x) direction, in the "
                                         "x-y plane", (-90.0, 90.0, True, True))
    spin: float = _p(0.0, "rad/s", "release and launch: spin about the lateral axis z (negative: the top turns "
                                   "downstream)", (-10000.0, 10000.0, True, True))
    source_u_star: float = _p(0.1, "m/s", "saltating: shear velocity u* of the source run whose take-off state is "
                                          "the start", (0.0, 2.0, False, True))
    source_jump: int = _p(10, "1", "saltating: the jump of the source run whose take-off (its state at the zone "
                                   "exit) is the start", (1, 10_000, True, True), integer=True)
    source_seed: int = _p(0, "1", "saltating: seed of the source run (numpy.random.default_rng)",
                          (0, 2**63 - 1, True, True), integer=True)


@dataclass(frozen=True)
class Jumps(_Group):
    """What counts as a jump (docs/model.md §6)."""
    _section = "jumps"
    definition: str = _p("zone_exit", "", "a jump leaves the bed zone between its take-off and its landing (the "
                         "paper's), or is any free flight between impacts at least flight_min_rel d_s long",
                         choices=("zone_exit", "flight"))
    flight_min_rel: float = _p(1.0, "1", "least horizontal length of a flight that is a jump (definition "
                               "'flight'), in d_s", (1e-3, 1e3, True, True))


SECTIONS = {"particle": Particle, "bed": Bed, "fluid": Fluid, "flow": Flow, "contact": Contact,
            "forces": Forces, "numerics": Numerics, "start": Start, "jumps": Jumps}

SHIELDS_CURVES = ("soulsby-whitehouse", "brownlie")


def critical_shields(d, rho_s, rho_f, nu, g=9.81, curve="soulsby-whitehouse"):
    """Critical Shields number for the incipient motion of a grain of diameter ``d`` [m].

    soulsby-whitehouse
        theta_c = 0.30/(1 + 1.2 D*) + 0.055 (1 - exp(-0.020 D*)), D* = d ((s-1) g / nu^2)^(1/3)
        (Soulsby & Whitehouse 1997; Soulsby 1997, eq. 77).
    brownlie
        theta_c = 0.22 Rp^-0.6 + 0.06 exp(-17.77 Rp^-0.6), Rp = sqrt((s-1) g d) d / nu (Brownlie 1981, a fit to
        the Shields diagram).
    """
    r = rho_s / rho_f - 1.0
    if r <= 0:
        raise ValueError(f"`particle.density` must exceed the fluid density {rho_f:g} kg/m^3 "
                         f"(got {rho_s:g} kg/m^3)")
    if curve == "soulsby-whitehouse":
        d_star = d * (r * g / nu**2) ** (1.0 / 3.0)
        return 0.30 / (1.0 + 1.2 * d_star) + 0.055 * (1.0 - math.exp(-0.020 * d_star))
    if curve == "brownlie":
        rp = math.sqrt(r * g * d) * d / nu
        return 0.22 * rp**-0.6 + 0.06 * math.exp(-17.77 * rp**-0.6)
    raise ValueError(f"`flow.shields_curve` must be one of {', '.join(map(repr, SHIELDS_CURVES))} (got {curve!r})")


@dataclass(frozen=True)
class SaltationParams:
    """All parameters of a saltation run, with derived dimensionless numbers as properties."""
    particle: Particle = field(default_factory=Particle)
    bed: Bed = field(default_factory=Bed)
    fluid: Fluid = field(default_factory=Fluid)
    flow: Flow = field(default_factory=Flow)
    contact: Contact = field(default_factory=Contact)
    forces: Forces = field(default_factory=Forces)
    numerics: Numerics = field(default_factory=Numerics)
    start: Start = field(default_factory=Start)
    jumps: Jumps = field(default_factory=Jumps)

    def __post_init__(self):
        for name, cls in SECTIONS.items():
            value = getattr(self, name)
            if not isinstance(value, cls):
                raise TypeError(f"`{name}` must be a salt_core.params.{cls.__name__} (got {_describe(value)}); "
                                f"from a dict: SaltationParams().replace({name}={{...}}) or "
                                f"params_from_dict({{'{name}': {{...}}}})")
        if self.particle.density <= self.fluid.density:
            raise ValueError(f"`particle.density` must exceed `fluid.density` = {self.fluid.density:g} kg/m^3 "
                             f"(got {self.particle.density:g} kg/m^3): a light particle does not saltate")
        if self.flow.u_star > 0 and self.roughness_reynolds < 70.0:
            warnings.warn(f"k_s+ = u* k_s / nu = {self.roughness_reynolds:.3g} < 70: the flow is not fully rough, "
                          f"the rough-wall log law is outside its validity range", PhysicsWarning, stacklevel=3)

    # -- construction -----------------------------------------------------------------------------------------
    def replace(self, **sections) -> "SaltationParams":
        """A copy with some sections or fields replaced: ``p.replace(flow={"u_star": 0.04})``."""
        merged = {}
        for name, value in sections.items():
            if name not in SECTIONS:
                raise ValueError(_unknown_key_message(name, SECTIONS, "section"))
            current = getattr(self, name)
            if isinstance(value, dict):
                _check_keys(name, value, SECTIONS[name])
                value = dataclasses.replace(current, **value)
            elif not isinstance(value, SECTIONS[name]):
                raise TypeError(f"`{name}` must be a dict of [{name}] fields or a salt_core.params."
                                f"{SECTIONS[name].__name__} (got {_describe(value)})")
            merged[name] = value
        return dataclasses.replace(self, **merged)

    def to_dict(self) -> dict[str, dict[str, Any]]:
        return {name: {f.name: getattr(getattr(self, name), f.name) for f in fields(SECTIONS[name])}
                for name in SECTIONS}

    # -- derived quantities -----------------------------------------------------------------------------------
    @property
    def density_ratio(self) -> float:
        """s = rho_s / rho_f."""
        return self.particle.density / self.fluid.density

    @property
    def submerged_density_ratio(self) -> float:
        """R = s - 1."""
        return self.density_ratio - 1.0

    @property
    def sigma(self) -> float:
        """Standard deviation of bed-sphere levels [m]."""
        return self.bed.sigma_rel * self.bed.diameter

    @property
    def k_s(self) -> float:
        """Equivalent roughness [m]."""
        return self.flow.ks_rel * self.bed.diameter

    @property
    def y_r(self) -> float:
        """Roughness length of the log law, k_s/30 [m]."""
        return self.k_s / 30.0

    @property
    def y_ref(self) -> float:
        """Log-law origin [m] (y = 0 is the mean level of bed-sphere centres)."""
        return self.flow.y_ref_rel * self.bed.diameter

    @property
    def gravity_vector(self) -> tuple[float, float, float]:
        """Gravity [m/s^2], tilted by the bed slope so that it has a downstream component."""
        a = self.flow.slope
        g = self.flow.gravity
        return (g * math.sin(a), -g * math.cos(a), 0.0)

    @property
    def shields_number(self) -> float:
        """theta = u*^2 / ((s-1) g d_s)."""
        return self.flow.u_star**2 / (self.submerged_density_ratio * self.flow.gravity * self.particle.diameter)

    @property
    def dimensionless_diameter(self) -> float:
        """D* = d_s ((s-1) g / nu^2)^(1/3)."""
        nu = self.fluid.kinematic_viscosity
        return self.particle.diameter * (self.submerged_density_ratio * self.flow.gravity / nu**2) ** (1 / 3)

    @property
    def critical_shields(self) -> float:
        """theta_c from the curve named by ``flow.shields_curve``."""
        return critical_shields(self.particle.diameter, self.particle.density, self.fluid.density,
                                self.fluid.kinematic_viscosity, self.flow.gravity, self.flow.shields_curve)

    @property
    def critical_shear_velocity(self) -> float:
        """u*c = sqrt(theta_c (s-1) g d_s) [m/s]."""
        return math.sqrt(self.critical_shields * self.submerged_density_ratio * self.flow.gravity
                         * self.particle.diameter)

    @property
    def transport_stage(self) -> float:
        """u* / u*c."""
        return self.flow.u_star / self.critical_shear_velocity

    @property
    def roughness_reynolds(self) -> float:
        """k_s+ = u* k_s / nu."""
        return self.flow.u_star * self.k_s / self.fluid.kinematic_viscosity

    @property
    def settling_velocity(self) -> float:
        """Terminal settling velocity w_s [m/s] in still fluid, from the chosen drag law."""
        from salt_core.forces import DRAG_LAWS, settling_velocity
        return settling_velocity(self.particle.diameter, self.particle.density, self.fluid.density,
                                 self.fluid.kinematic_viscosity, self.flow.gravity, DRAG_LAWS[self.forces.drag_law])

    def impact_stokes_number(self, normal_speed: float) -> float:
        """St = rho_s |u_n| d_s / (9 mu_f) of an impact with normal speed ``normal_speed`` [m/s]."""
        mu_f = self.fluid.density * self.fluid.kinematic_viscosity
        return self.particle.density * abs(normal_speed) * self.particle.diameter / (9.0 * mu_f)

    def derived(self) -> dict[str, tuple[float, str, str]]:
        """Derived quantities as {name: (value, unit, doc)}."""
        return {
            "density_ratio": (self.density_ratio, "1", "s = rho_s/rho_f"),
            "shields_number": (self.shields_number, "1", "theta = u*^2/((s-1) g d_s)"),
            "dimensionless_diameter": (self.dimensionless_diameter, "1", "D* = d_s ((s-1) g/nu^2)^(1/3)"),
            "critical_shields": (self.critical_shields, "1", f"theta_c ({self.flow.shields_curve})"),
            "critical_shear_velocity": (self.critical_shear_velocity, "m/s", "u*c = sqrt(theta_c (s-1) g d_s)"),
            "transport_stage": (self.transport_stage, "1", "u*/u*c"),
            "settling_velocity": (self.settling_velocity, "m/s", f"w_s ({self.forces.drag_law} drag)"),
            "roughness_reynolds": (self.roughness_reynolds, "1", "k_s+ = u* k_s/nu"),
            "roughness_length": (self.y_r, "m", "y_r = k_s/30"),
            "log_law_origin": (self.y_ref, "m", "y_ref"),
            "sigma": (self.sigma, "m", "std. deviation of bed-sphere levels"),
        }


def _describe(value) -> str:
    text = repr(value)
    text = text if len(text) <= 60 else text[:57] + "..."
    return f"{type(value).__name__} {text}"


# -- dictionaries and TOML --------------------------------------------------------------------------------------

def _unknown_key_message(key, valid, what):
    close = difflib.get_close_matches(key, list(valid), n=1)
    hint = f"; did you mean {close[0]!r}?" if close else f"; valid: {', '.join(sorted(valid))}"
    return f"unknown {what} {key!r}{hint}"


def _check_keys(section, values, cls):
    names = {f.name for f in fields(cls)}
    for key in values:
        if key not in names:
            raise ValueError(_unknown_key_message(key, names, f"key in [{section}]"))


def params_from_dict(data: dict) -> SaltationParams:
    """Build parameters from a nested dict ``{section: {key: value}}``; unknown keys are errors with a hint."""
    if not isinstance(data, dict):
        raise TypeError(f"parameters must be a dict {{section: {{key: value}}}} (got {_describe(data)})")
    groups = {}
    for section, values in data.items():
        if section not in SECTIONS:
            raise ValueError(_unknown_key_message(section, SECTIONS, "section"))
        if not isinstance(values, dict):
            raise ValueError(f"[{section}] must be a table of parameters (got {values!r})")
        _check_keys(section, values, SECTIONS[section])
        cls = SECTIONS[section]
        # TOML integers are valid floats: convert where the field is a float.
        conv = {}
        for f in fields(cls):
            if f.name in values:
                v = values[f.name]
                if isinstance(f.default, float) and isinstance(v, int) and not isinstance(v, bool):
                    v = float(v)
                conv[f.name] = v
        groups[section] = cls(**conv)
    return SaltationParams(**groups)


def load_toml(path, overrides: dict | None = None) -> SaltationParams:
    """Read parameters from a TOML file (missing keys take their defaults). Sections of another command
    (:data:`OTHER_SECTIONS`, such as the report's [dem]) are left unread, with a :class:`ConfigWarning` naming them.

    ``overrides`` ({section: {key: value}}) replace values of the file before the parameters are built, so that
    only the final set is validated and warned about. ``path`` None reads no file (the defaults).
    """
    data = {} if path is None else _read_toml(path)
    others = sorted(s for s in data if s in OTHER_SECTIONS and s not in SECTIONS)
    if others:
        import warnings
        tables = ", ".join(f"[{s}]" for s in others)
        commands = " and ".join(sorted({f"`{OTHER_SECTIONS[s]}`" for s in others}))
        warnings.warn(f"config file {str(path)!r}: {tables} {'is' if len(others) == 1 else 'are'} read by "
                      f"{commands}, not by this command", ConfigWarning, stacklevel=2)
        data = {k: v for k, v in data.items() if k not in others}
    for section, values in (overrides or {}).items():
        table = data.setdefault(section, {})
        if isinstance(table, dict):
            table.update(values)
    return params_from_dict(data)


def _read_toml(path) -> dict:
    try:
        import tomllib
    except ImportError:  # Python < 3.11
        import tomli as tomllib
    try:
        with open(path, "rb") as fh:
            data = tomllib.load(fh)
    except FileNotFoundError:
        raise ValueError(f"config file {str(path)!r} does not exist") from None
    except OSError as exc:
        raise ValueError(f"config file {str(path)!r} cannot be read: {exc.strerror}") from None
    except tomllib.TOMLDecodeError as exc:
        raise ValueError(f"config file {str(path)!r} is not valid TOML: {exc}") from None
    except UnicodeDecodeError:
        raise ValueError(f"config file {str(path)!r} is not valid TOML: it is not UTF-8 text") from None
    return data


def dumps_toml(params: SaltationParams) -> str:
    """The parameters as TOML text (all keys, so a saved run is fully specified)."""
    import tomli_w
    return tomli_w.dumps(params.to_dict())
