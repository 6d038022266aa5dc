"""Tests of salt_core.params: the metadata table, validation messages, derived numbers, TOML.

The metadata test walks every field of every section and builds, for each bound, the value just outside it (the
next float past an inclusive bound, the bound itself when it is exclusive, the next integer for integer fields), then
checks the exact message. The expected messages are written out here from the house format, not produced by calling
params.py's own formatters, so a change in the format shows up as a failure. Derived numbers are checked against
hand calculations, at inputs chosen so the arithmetic is exact or nearly so (e.g. R g / nu^2 = 1e12, so D* = 1e4 d).
"""

import dataclasses
import math
import re
import warnings

import pytest

from salt_core import forces
from salt_core import params as P
from salt_core.params import (Contact, Flow, Fluid, Particle, PhysicsWarning, SaltationParams, dumps_toml,
                              load_toml, params_from_dict)

FIELDS = [(section, f) for section, cls in P.SECTIONS.items() for f in dataclasses.fields(cls)]


def _unit(unit):
    """The unit as the messages show it: nothing for dimensionless ("1") or unitless ("") fields."""
    return f" {unit}" if unit not in ("", "1") else ""


def _range(bounds, unit):
    lo, hi, lo_in, hi_in = bounds
    lo_s = "-inf" if lo is None else f"{lo:g}"
    hi_s = "inf" if hi is None else f"{hi:g}"
    return f"{'[' if lo_in else '('}{lo_s}, {hi_s}{']' if hi_in else ')'}{_unit(unit)}"


def _outside(bound, inclusive, direction, integer):
    """The value just outside ``bound`` on the side ``direction`` (-1 below the lower bound, +1 above the upper)."""
    if integer:
        return bound + direction if inclusive else bound
    bound = float(bound)
    return math.nextafter(bound, direction * math.inf) if inclusive else bound


def _build(section, **values):
    return P.SECTIONS[section](**values)


@pytest.mark.parametrize("section,f", FIELDS, ids=[f"{s}.{f.name}" for s, f in FIELDS])
def test_field_metadata_and_messages(section, f):
    """Every field: unit and doc present, default valid, each bound and type rule enforced with the exact message."""
    meta = f.metadata
    name = f"{section}.{f.name}"
    unit = meta.get("unit")
    assert isinstance(unit, str), f"{name}: unit must be a string"
    assert isinstance(meta.get("doc"), str) and meta["doc"].strip(), f"{name}: empty doc"
    default = f.default
    assert default is not dataclasses.MISSING, f"{name}: no default"
    _build(section)   # the default builds

    if meta.get("choices") is not None:
        choices = meta["choices"]
        assert default in choices
        assert len(set(choices)) == len(choices)
        allowed = ", ".join(repr(c) for c in choices)
        for bad in ("no-such-" + str(default), str(default).upper(), 1):
            with pytest.raises(ValueError, match=re.escape(f"`{name}` must be one of {allowed} (got {bad!r})")):
                _build(section, **{f.name: bad})
        for good in choices:
            assert getattr(_build(section, **{f.name: good}), f.name) == good
        return

    if isinstance(default, bool):
        for bad in (1, 0, "true", None):
            with pytest.raises(ValueError, match=re.escape(f"`{name}` must be true or false (got {bad!r})")):
                _build(section, **{f.name: bad})
        return

    # numbers: a unit is required ("1" for dimensionless)
    assert unit, f"{name}: a numeric field needs a unit ('1' if dimensionless)"
    bounds = meta.get("bounds")
    assert bounds is not None, f"{name}: a numeric field needs bounds"
    lo, hi, lo_in, hi_in = bounds
    integer = bool(meta.get("integer"))
    assert isinstance(default, int if integer else float) and not isinstance(default, bool)
    # the default lies within the bounds
    assert lo is None or default > lo or (lo_in and default == lo), f"{name}: default below the bounds"
    assert hi is None or default < hi or (hi_in and default == hi), f"{name}: default above the bounds"

    for bound, inclusive, direction in ((lo, lo_in, -1), (hi, hi_in, +1)):
        if bound is None:
            continue
        bad = _outside(bound, inclusive, direction, integer)
        expected = f"`{name}` must be in {_range(bounds, unit)} (got {bad!r}{_unit(unit)})"
        with pytest.raises(ValueError, match=re.escape(expected)):
            _build(section, **{f.name: bad})
        if inclusive:   # the bound itself is allowed
            assert getattr(_build(section, **{f.name: bound if integer else float(bound)}), f.name) == bound

    if integer:
        for bad in (float(default), default + 0.5, True):
            with pytest.raises(ValueError, match=re.escape(f"`{name}` must be an integer (got {bad!r})")):
                _build(section, **{f.name: bad})
    else:
        for bad in (True, "1.0", None):
            with pytest.raises(ValueError, match=re.escape(f"`{name}` must be a number in {unit} (got {bad!r})")):
                _build(section, **{f.name: bad})
        for bad in (math.nan, math.inf, -math.inf):
            with pytest.raises(ValueError, match=re.escape(f"`{name}` must be finite (got {bad!r})")):
                _build(section, **{f.name: bad})


def test_basset_window_must_be_well_inside_the_history():
    P.Forces(basset=True, basset_window=1e-3, basset_history=1e-2)
    with pytest.raises(ValueError, match=re.escape("`forces.basset_window` must be at most a tenth of "
                                                   "`forces.basset_history` (got 0.002 s and 0.01 s)")):
        P.Forces(basset=True, basset_window=2e-3, basset_history=1e-2)


# -- derived quantities ------------------------------------------------------------------------------------------

def test_shields_number_of_the_default_case_by_hand():
    p = SaltationParams()
    # u* = 0.025 m/s, s = 2650/998.2, g = 9.81 m/s^2, d_s = 5 mm
    r = 2650.0 / 998.2 - 1.0
    assert r == pytest.approx(1.6547786, rel=1e-7)
    assert p.submerged_density_ratio == pytest.approx(r, rel=1e-15)
    assert p.shields_number == pytest.approx(0.025**2 / (r * 9.81 * 5e-3), rel=1e-14)
    assert p.shields_number == pytest.approx(0.0077002, rel=1e-4)   # 6.25e-4 / 0.0811669
    assert p.derived()["shields_number"] == (p.shields_number, "1", "theta = u*^2/((s-1) g d_s)")


@pytest.fixture
def round_case():
    """R = 1, g = 1 m/s^2, nu = 1e-6 m^2/s: R g / nu^2 = 1e12, so D* = 1e4 d; d = 1 mm gives D* = 10, Rp = 10^1.5."""
    with warnings.catch_warnings():
        warnings.simplefilter("error")   # k_s+ = 0.025 * 5e-3 / 1e-6 = 125: no warning
        return SaltationParams(particle=Particle(diameter=1e-3, density=2000.0),
                               fluid=Fluid(density=1000.0, kinematic_viscosity=1e-6), flow=Flow(gravity=1.0))


def test_soulsby_whitehouse_at_d_star_10(round_case):
    p = round_case
    assert p.dimensionless_diameter == pytest.approx(10.0, rel=1e-12)
    # 0.30/(1 + 12) + 0.055 (1 - e^-0.2) = 0.0230769 + 0.055 * 0.1812692 = 0.0330467
    assert p.critical_shields == pytest.approx(0.30 / 13.0 + 0.055 * (1.0 - math.exp(-0.2)), rel=1e-12)
    assert p.critical_shields == pytest.approx(0.0330467, rel=1e-5)


def test_brownlie_at_rp_10_to_1_5(round_case):
    p = round_case.replace(flow={"shields_curve": "brownlie"})
    # Rp = sqrt(1 * 1 * 1e-3) * 1e-3 / 1e-6 = 10^1.5, so Rp^-0.6 = 10^-0.9 = 0.1258925
    rp06 = 10.0 ** -0.9
    expected = 0.22 * rp06 + 0.06 * math.exp(-17.77 * rp06)   # 0.0276964 + 0.0064059
    assert p.critical_shields == pytest.approx(expected, rel=1e-12)
    assert p.critical_shields == pytest.approx(0.0341024, rel=1e-5)
    assert p.derived()["critical_shields"][2] == "theta_c (brownlie)"


def test_transport_stage_is_u_star_over_critical(round_case):
    for p in (SaltationParams(), round_case, round_case.replace(flow={"u_star": 0.05, "shields_curve": "brownlie"})):
        u_c = math.sqrt(p.critical_shields * p.submerged_density_ratio * p.flow.gravity * p.particle.diameter)
        assert p.critical_shear_velocity == pytest.approx(u_c, rel=1e-14)
        assert p.transport_stage == pytest.approx(p.flow.u_star / u_c, rel=1e-14)
    # round case: u*c = sqrt(0.0330467 * 1 * 1 * 1e-3) = 5.74863e-3 m/s
    assert round_case.critical_shear_velocity == pytest.approx(5.74863e-3, rel=1e-5)


@pytest.mark.parametrize("law", sorted(forces.DRAG_LAWS))
def test_settling_velocity_positive_and_from_forces(law):
    p = SaltationParams().replace(forces={"drag_law": law})
    w = p.settling_velocity
    assert w > 0.0
    assert w == forces.settling_velocity(5e-3, 2650.0, 998.2, 1.004e-6, 9.81, forces.DRAG_LAWS[law])
    assert p.derived()["settling_velocity"] == (w, "m/s", f"w_s ({law} drag)")


def test_roughness_reynolds_warning():
    # k_s+ = u* k_s / nu = 0.01 * 5e-3 / 1.004e-6 = 49.8 < 70
    with pytest.warns(PhysicsWarning, match=re.escape("k_s+ = u* k_s / nu = 49.8 < 70")):
        p = SaltationParams(flow=Flow(u_star=0.01))
    assert p.roughness_reynolds == pytest.approx(0.01 * 5e-3 / 1.004e-6, rel=1e-14)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        p = SaltationParams()                       # 0.025 * 5e-3 / 1.004e-6 = 124.5
        assert p.roughness_reynolds == pytest.approx(124.50199, rel=1e-6)
        SaltationParams(flow=Flow(u_star=0.0))      # still water: no flow, no log law to warn about
        SaltationParams(flow=Flow(u_star=70 * 1.004e-6 / 5e-3 * (1 + 1e-12)))  # just above 70


def test_light_particle_is_refused():
    msg = ("`particle.density` must exceed `fluid.density` = 998.2 kg/m^3 (got 998.2 kg/m^3): "
           "a light particle does not saltate")
    with pytest.raises(ValueError, match=re.escape(msg)):
        SaltationParams(particle=Particle(density=998.2))
    with pytest.raises(ValueError, match=re.escape("(got 500 kg/m^3)")):
        SaltationParams(particle=Particle(density=500.0))
    with pytest.raises(ValueError, match=re.escape("`particle.density` must exceed `fluid.density` = 1500 kg/m^3")):
        params_from_dict({"fluid": {"density": 1500}, "particle": {"density": 1400}})


# -- TOML and replace --------------------------------------------------------------------------------------------

def test_toml_round_trip(tmp_path):
    p = SaltationParams().replace(
        particle={"diameter": 1e-3 / 3.0}, bed={"kind": "cubic", "rings": 3, "sigma_rel": 0.1 + 0.2},
        flow={"u_star": 0.0314159, "shields_curve": "brownlie"}, contact={"wet": True},
        forces={"drag_law": "yen", "magnus": False}, numerics={"max_jumps": 7, "rtol": 1e-10})
    path = tmp_path / "p.toml"
    path.write_text(dumps_toml(p), encoding="utf-8")
    q = load_toml(path)
    assert q == p
    assert q.to_dict() == p.to_dict()
    assert load_toml(_write(tmp_path, "d.toml", dumps_toml(SaltationParams()))) == SaltationParams()


def _write(tmp_path, name, text):
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return path


def test_unknown_key_suggests_the_nearest(tmp_path):
    path = _write(tmp_path, "bad.toml", "[flow]\nustar = 0.03\n")
    with pytest.raises(ValueError, match=re.escape("unknown key in [flow] 'ustar'; did you mean 'u_star'?")):
        load_toml(path)
    path = _write(tmp_path, "bad2.toml", "[flow]\nzzzz = 1\n")   # nothing close: the valid keys are listed
    valid = "valid: depth, eddy_lifetime, eddy_size, gravity, intensity_u"
    with pytest.raises(ValueError, match=re.escape(f"unknown key in [flow] 'zzzz'; {valid}")):
        load_toml(path)


def test_unknown_section_suggests_the_nearest(tmp_path):
    path = _write(tmp_path, "bad.toml", "[flwo]\nu_star = 0.03\n")
    with pytest.raises(ValueError, match=re.escape("unknown section 'flwo'; did you mean 'flow'?")):
        load_toml(path)
    with pytest.raises(ValueError, match=re.escape("[flow] must be a table of parameters (got 0.03)")):
        params_from_dict({"flow": 0.03})


def test_integer_toml_numbers_for_float_fields(tmp_path):
    p = load_toml(_write(tmp_path, "int.toml", "[flow]\ngravity = 10\nslope = 0\n[particle]\ndensity = 2650\n"))
    assert p.flow.gravity == 10.0 and type(p.flow.gravity) is float
    assert p.flow.slope == 0.0 and type(p.flow.slope) is float
    assert type(p.particle.density) is float
    # but a float for an integer field, and an int for a boolean, are errors
    with pytest.raises(ValueError, match=re.escape("`bed.rings` must be an integer (got 2.0)")):
        load_toml(_write(tmp_path, "f.toml", "[bed]\nrings = 2.0\n"))
    with pytest.raises(ValueError, match=re.escape("`contact.wet` must be true or false (got 1)")):
        load_toml(_write(tmp_path, "b.toml", "[contact]\nwet = 1\n"))
    # and an out-of-range value in a file has the field's message
    with pytest.raises(ValueError, match=re.escape("`flow.u_star` must be in [0, 2] m/s (got 3.0 m/s)")):
        load_toml(_write(tmp_path, "r.toml", "[flow]\nu_star = 3.0\n"))


def test_missing_and_broken_toml_files(tmp_path):
    missing = tmp_path / "nope.toml"
    with pytest.raises(ValueError, match=re.escape(f"config file {str(missing)!r} does not exist")):
        load_toml(missing)
    with pytest.raises(ValueError, match=re.escape("is not valid TOML")):
        load_toml(_write(tmp_path, "broken.toml", "[flow\nu_star = \n"))


def test_replace():
    p = SaltationParams()
    q = p.replace(flow={"u_star": 0.04}, contact=Contact(restitution=0.5))
    assert q.flow.u_star == 0.04 and q.contact.restitution == 0.5
    assert q.flow.kappa == p.flow.kappa and q.particle == p.particle and q.bed == p.bed
    assert p.flow.u_star == 0.025   # the original is unchanged (frozen)
    with pytest.raises(dataclasses.FrozenInstanceError):
        p.flow.u_star = 1.0
    assert p.replace() == p
    with pytest.raises(ValueError, match=re.escape("unknown section 'flwo'; did you mean 'flow'?")):
        p.replace(flwo={"u_star": 0.04})
    with pytest.raises(ValueError, match=re.escape("unknown key in [flow] 'ustar'; did you mean 'u_star'?")):
        p.replace(flow={"ustar": 0.04})
    with pytest.raises(ValueError, match=re.escape("`contact.restitution` must be in [0, 1] (got 1.2)")):
        p.replace(contact={"restitution": 1.2})
    with pytest.raises(ValueError, match=re.escape("`particle.density` must exceed `fluid.density`")):
        p.replace(fluid={"density": 1990.0}, particle={"density": 1500.0})
