"""``saltation report --config FILE``: a TOML file that sets the DEM parts' sizes and numerics over the preset's.

Layout (every key optional; a key left out keeps the preset's value)::

    [dem]                 # rebound and sequences (comparisons.dem_runs.DemSetup)
    n_entries = 300       # bed entries followed in YADE
    u_star = 0.07         # shear velocity [m/s]
    tc = 3e-5             # ViscElMat contact time [s]
    t_max = 0.5           # simulated time limit of a scene [s]

    [sticking]            # comparisons.sticking.StickingSetup
    runs = 50             # salt_core runs per u*
    yade_entries = 100    # bed entries per u* compared with YADE
    yade_u_stars = [0.045, 0.05]   # the u* [m/s] compared with YADE (default: chosen around the onset)
    tc = 2e-4             # ViscElMat contact time [s]
    tc_check = 5e-4       # contact time [s] of the tc-sensitivity row (0: no row)
    t_max = 3.0           # simulated time limit of a scene [s]

    [particle]            # the case: salt_core's parameter sections, as in a `saltation simulate --config` file
    diameter = 0.002      # (salt_core.params); missing keys take salt_core's defaults. [params.<section>] is
    [bed]                 # read the same (the older spelling); a section set both ways is an error
    diameter = 0.005
    [contact]
    restitution = 0.8

So a ``saltation simulate`` file is a report config, and a report config serves ``simulate``, ``params`` and
``bed``: they name its [dem] and [sticking] in a warning and leave them (salt_core.params.OTHER_SECTIONS).

The case is what the DEM parts (rebound, sequences, sticking) run: rebound and sequences at [dem]
``u_star``, else at the case's ``flow.u_star`` when [flow] sets it, else at the default cross-check's
transport stage (:func:`comparisons.dem_runs.case_u_star`); the sticking part sweeps u* around that case's onset.
Its impacts must be dry and without the Basset force (a DEM contact has one restitution, and YADE has no history
force).

Every value is checked before anything runs; a bad one is a one-line error that names the key, its value with units
and what is allowed (:class:`ConfigError`).
"""

from __future__ import annotations

import difflib
import math
from dataclasses import dataclass, field

__all__ = ["ConfigError", "ReportConfig", "KEYS", "load_report_config", "config_from_dict"]


class ConfigError(ValueError):
    """A bad report configuration: one line naming the key, its value and what is allowed."""


def _integer(low, high):
    def check(v):
        return isinstance(v, int) and not isinstance(v, bool) and low <= v <= high
    return check, f"an integer in [{low}, {high:g}]"


def _number(low, high, *, low_open=True, zero=False):
    def check(v):
        if not (isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)):
            return False
        return (zero and v == 0) or ((low < v if low_open else low <= v) and v <= high)
    text = f"a number in {'(' if low_open else '['}{low:g}, {high:g}]" + (" or 0" if zero else "")
    return check, text


def _numbers(low, high):
    one, text = _number(low, high)

    def check(v):
        return isinstance(v, list) and len(v) >= 1 and all(one(x) for x in v)
    return check, f"a non-empty list of numbers in ({low:g}, {high:g}]"


#: [table] -> key -> (check, allowed text, unit)
KEYS = {
    "dem": {
        "n_entries": (*_integer(1, 100_000), ""),
        "u_star": (*_number(0.0, 1.0), "m/s"),
        "tc": (*_number(0.0, 1e-3), "s"),
        "t_max": (*_number(0.0, 100.0), "s"),
        "reference_tc": (*_number(0.0, 1e-3, zero=True), "s"),
    },
    "sticking": {
        "runs": (*_integer(2, 100_000), ""),
        "sigma_runs": (*_integer(2, 100_000), ""),
        "yade_entries": (*_integer(1, 100_000), ""),
        "yade_points": (*_integer(1, 50), ""),
        "yade_u_stars": (*_numbers(0.0, 1.0), "m/s"),
        "tc": (*_number(0.0, 1e-2), "s"),
        "tc_check": (*_number(0.0, 1e-2, zero=True), "s"),
        "t_max": (*_number(0.0, 100.0), "s"),
    },
}


@dataclass(frozen=True)
class ReportConfig:
    """Checked overrides of the DEM parts' setups: ``dem`` (DemSetup fields), ``sticking`` (StickingSetup fields),
    ``source`` the file they came from."""
    dem: dict = field(default_factory=dict)
    sticking: dict = field(default_factory=dict)
    source: str = ""
    params: dict = field(default_factory=dict)   # {section: {key: value}} of the case, as the file set them

    def to_json(self) -> dict:
        """The settings (not the file's name: the same settings from another file resume a report)."""
        doc = {"dem": dict(self.dem), "sticking": {k: list(v) if isinstance(v, tuple) else v
                                                    for k, v in self.sticking.items()}}
        if self.params:
            doc["params"] = {k: dict(v) for k, v in self.params.items()}
        return doc

    def saltation_params(self):
        """The case as ``salt_core.params.SaltationParams`` (the defaults without a [params] table)."""
        from salt_core.params import params_from_dict

        return params_from_dict(self.params)


def _unknown(key, valid, where) -> str:
    close = difflib.get_close_matches(key, list(valid), n=1)
    hint = f"; did you mean {close[0]!r}?" if close else f"; valid: {', '.join(valid)}"
    return f"unknown key {key!r} in {where}{hint}"


def _with_unit(value, unit) -> str:
    return f"{value!r} {unit}" if unit and isinstance(value, (int, float)) and not isinstance(value, bool) \
        else repr(value)


def config_from_dict(doc: dict, where: str = "the report config") -> ReportConfig:
    """A :class:`ReportConfig` from the TOML's tables; raises :class:`ConfigError`."""
    from salt_core.params import SECTIONS

    tables = {}
    doc = dict(doc)
    nested = doc.pop("params", {})
    top = {name: doc.pop(name) for name in list(doc) if name in SECTIONS}
    both = sorted(set(top) & set(nested if isinstance(nested, dict) else {}))
    if both:
        raise ConfigError(f"{where}: [{both[0]}] and [params.{both[0]}] both set the case; write it once, as "
                          f"[{both[0]}]")
    if top and isinstance(nested, dict):
        case = _case({**top, **nested}, where, "")
    else:
        case = _case(nested, where)
    for name, values in doc.items():
        if name not in KEYS:
            raise ConfigError(f"{where}: {_unknown(name, [*KEYS, *SECTIONS], 'the report config')}")
        if not isinstance(values, dict):
            raise ConfigError(f"{where}: [{name}] must be a table of settings (got {values!r})")
        checked = {}
        for key, value in values.items():
            if key not in KEYS[name]:
                raise ConfigError(f"{where}: {_unknown(key, KEYS[name], f'[{name}]')}")
            check, allowed, unit = KEYS[name][key]
            if not check(value):
                raise ConfigError(f"{where}: [{name}] `{key}` must be {allowed}{f' {unit}' if unit else ''} "
                                  f"(got {_with_unit(value, unit)})")
            checked[key] = tuple(float(x) for x in value) if isinstance(value, list) else value
        tables[name] = checked
    dem = tables.get("dem", {})
    if dem.get("reference_tc") and "tc" in dem and dem["reference_tc"] >= dem["tc"]:
        raise ConfigError(f"{where}: [dem] `reference_tc` must be shorter than `tc` (got {dem['reference_tc']!r} s "
                          f"and {dem['tc']!r} s)")
    sticking = tables.get("sticking", {})
    if "yade_u_stars" in sticking and "yade_points" in sticking:
        raise ConfigError(f"{where}: [sticking] sets both `yade_u_stars` and `yade_points`; set one")
    if sticking.get("tc_check") and sticking["tc_check"] == sticking.get("tc"):
        raise ConfigError(f"{where}: [sticking] `tc_check` must differ from `tc` (got {sticking['tc_check']!r} s "
                          f"for both)")
    return ReportConfig(dem=tables.get("dem", {}), sticking=sticking, source=where, params=case)


def _case(values, where: str, label: str = "[params] ") -> dict:
    """The case's tables checked by salt_core's own validation (``params_from_dict``): its message names the key,
    the value with its unit and what is allowed (after ``label``, where the tables were written)."""
    import warnings

    from salt_core.params import params_from_dict

    if not isinstance(values, dict) or not all(isinstance(v, dict) for v in values.values()):
        raise ConfigError(f"{where}: [params] must hold tables of salt_core parameters such as [params.particle] "
                          f"(got {values!r})")
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")      # a physics warning is salt_core's to give when the case runs
            params = params_from_dict(values)
    except (ValueError, TypeError) as exc:
        raise ConfigError(f"{where}: {label}{exc}") from None
    if params.contact.wet:
        raise ConfigError(f"{where}: {label}`contact.wet` must be false (got True): the DEM contact has one "
                          f"restitution")
    if params.forces.basset:
        raise ConfigError(f"{where}: {label}`forces.basset` must be false (got True): YADE has no history force")
    return {k: dict(v) for k, v in values.items()}


def load_report_config(path) -> ReportConfig:
    """Read and check a report config file (module docstring)."""
    from salt_core.params import _read_toml

    where = f"report config {str(path)!r}"
    try:
        doc = _read_toml(path)
    except ValueError as exc:
        raise ConfigError(str(exc).replace("config file", "report config", 1)) from None
    return config_from_dict(doc, where)


def _register() -> None:
    # a `saltation simulate` file may carry the report's sections: the one-trajectory commands name and skip them
    from salt_core.params import register_sections
    register_sections(KEYS, "saltation report")


_register()
