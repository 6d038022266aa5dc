"""``saltation compare DIR`` on a ``yade-export`` / ``yade-run`` directory: its YADE results against salt_core.

DIR holds ``scenes.json`` (``saltation yade-export``) and ``results.json`` (``saltation yade-run``). The bed entries
are drawn again from the parameters and seed that scenes.json records (the same seed draws the same entries; a
scene whose start state is not its entry's is an error), and each entry is run by salt_core on exactly the spheres
of its exported scene (:func:`comparisons.dem_runs.fixed_bed_run`). The pairs (salt_core entry, YADE result) then
go through the same analysis as the report's parts: :func:`comparisons.rebound.analyse` (rebound-angle differences
with intervals), :func:`comparisons.sequences.analyse` (same-sequence share with its Wilson interval, outcomes, the
causes of every disagreement) and the per-entry sticking agreement of :mod:`comparisons.sticking`.

salt_core's fixed bed holds only spheres whose contact level lies in its bed zone (at most
``salt_core.saltation.MAX_FIXED_BED``); an exported sphere outside it is in YADE's scene and not in salt_core's
bed. The sections count such spheres and the entries whose DEM grain touched one.
"""

from __future__ import annotations

import json
import time
from pathlib import Path

import numpy as np

from comparisons import dem_runs
from comparisons.sections import Section

__all__ = ["is_export_dir", "read_export", "export_pairs", "compare_export"]

#: A scene's start state and sector and its entry's drawn again must agree to this tolerance (relative, and [m]).
STATE_TOLERANCE = 1e-9


def is_export_dir(d: Path) -> bool:
    """True for a directory written by ``saltation yade-export`` (it holds scenes.json)."""
    return (Path(d) / "scenes.json").is_file()


def _params(about: dict, d: Path):
    """The export's saltation parameters: recorded in scenes.json, else read again from its config file."""
    from salt_core.params import SaltationParams, load_toml, params_from_dict

    if isinstance(about.get("params"), dict):
        return params_from_dict(about["params"])
    if about.get("config") is None:
        return SaltationParams()
    path = Path(about["config"])
    if not path.is_file():
        raise ValueError(f"{d / 'scenes.json'} was exported with the config {str(path)!r}, which does not exist "
                         f"here; run compare from the directory the export ran in")
    return load_toml(path)


def read_export(d: Path):
    """(specs, results, about, params) of an export directory that ``yade-run`` finished; ValueError (one line)."""
    from yade_scenes.commands import read_scene_file
    from yade_scenes.runner import read_results

    d = Path(d)
    specs = read_scene_file(d / "scenes.json")
    if not (d / "results.json").is_file():
        raise ValueError(f"{d} holds scenes.json but no results.json: run `saltation yade-run {d}` first")
    about = json.loads((d / "scenes.json").read_text(encoding="utf-8")).get("about") or {}
    if not isinstance(about.get("seed"), int):
        raise ValueError(f"{d / 'scenes.json'} records no seed of its entries (`about.seed`); export it again with "
                         f"`saltation yade-export`")
    try:
        results = read_results(d / "results.json")
    except (OSError, ValueError, KeyError, TypeError) as exc:
        raise ValueError(f"{d / 'results.json'} cannot be read as YADE results ({type(exc).__name__}: {exc}); run "
                         f"`saltation yade-run {d}` again") from None
    names = [s.name for s in specs]
    if sorted(r.name for r in results) != sorted(names):
        raise ValueError(f"{d / 'results.json'} does not hold the results of the scenes of scenes.json (another "
                         f"export?); run `saltation yade-run {d}` again")
    by_name = {r.name: r for r in results}
    return specs, [by_name[n] for n in names], about, _params(about, d)


def export_pairs(d: Path):
    """(DemSetup, DemRun, spheres, entries) of an export directory: the DemRun pairs each entry run by salt_core on
    its scene's spheres with its YADE result; ``spheres`` counts the exported spheres outside salt_core's bed,
    ``entries`` the entries whose DEM grain touched one."""
    from salt_core.saltation import COLLISION_COLUMNS, bed_entries

    specs, results, about, params = read_export(d)
    t = time.perf_counter()
    entries = bed_entries(params, np.random.default_rng(about["seed"]), len(specs))
    if len(entries) != len(specs):
        raise ValueError(f"the config and seed of {d / 'scenes.json'} give {len(entries)} bed entries, the file "
                         f"holds {len(specs)} scenes: it was made by another version of salt_core")
    pairs, outside, touched = [], 0, 0
    for k, (spec, entry, result) in enumerate(zip(specs, entries, results)):
        sector = [b.centre for b in spec.bed if not b.margin]
        if not (np.allclose(spec.state0, entry.state0, rtol=STATE_TOLERANCE, atol=STATE_TOLERANCE)
                and np.shape(sector) == np.shape(entry.sector.centres)
                and np.allclose(sector, entry.sector.centres, rtol=0.0, atol=STATE_TOLERANCE)):
            raise ValueError(f"scene {spec.name!r} of {d / 'scenes.json'} is not entry {k} drawn again from its "
                             f"config and seed (another start state or sector): another seed or version of salt_core "
                             f"made it")
        kept, fixed, dropped, _ = dem_runs.fixed_bed_run(entry, spec, params)
        record = dem_runs.EntryRecord.from_entry(fixed, kept)
        record.dropped = dropped
        record.random_outcome = str(entry.outcome)
        record.random_spheres = [int(s) for s in np.asarray(entry.collisions)[:, COLLISION_COLUMNS.index("sphere")]]
        outside += len(dropped)
        touched += any(c["bed_index"] in dropped for c in dem_runs.contact_sequence_records(result))
        pairs.append(dem_runs.DemPair(record, result))
    spec = specs[0]
    setup = dem_runs.DemSetup(
        preset="yade-run", seed=about["seed"], u_star=params.flow.u_star, n_entries=len(specs), tc=spec.contact.tc,
        t_max=spec.t_max, sweep_tcs=(), n_sweep=0, dt_fraction=spec.contact.tc / spec.dt,
        margin_rings=int(about.get("margin_rings", 1)), contact_inertia=spec.contact_inertia,
        dt_free=spec.dt_free if spec.dt_free is not None else spec.dt, force_interval=spec.force_interval,
        near_force_steps=spec.near_force_steps, sample_dt=spec.sample_dt if spec.sample_dt > 0 else 1e-4)
    timings = {"salt_core on the exported beds": time.perf_counter() - t,
               "YADE scene seconds (yade-run)": float(sum(r.wall_time for r in results)),
               "YADE scene steps": float(sum(r.n_steps for r in results))}
    run = dem_runs.DemRun(setup=setup, params=params.to_dict(), pairs=pairs, seed_entropy=[about["seed"]],
                          timings=timings, path=Path(d) / "results.json")
    return setup, run, outside, touched


def _sticking_section(run) -> Section:
    """The per-entry sticking agreement of the pairs (the sticking part's check and 2x2 table at one u*)."""
    from salt_core.params import params_from_dict

    from comparisons import sticking

    params = params_from_dict(run.params)
    point = sticking.yade_point(params.flow.u_star, params.critical_shear_velocity,
                                [(p.entry, p.scene) for p in run.pairs])
    section = Section(sticking.KEY, sticking.TITLE)
    section.checks.append(sticking.agreement_check(point))
    section.tables.append(sticking.agreement_table(point))
    section.summary = (f"The {len(run.pairs)} exported entries at u* = {point.u_star:.4f} m/s (u*/u*c = "
                       f"{point.stage:.2f}): does each end stuck, in salt_core on the exported spheres and in YADE?")
    section.parameters.update(dem_runs.case_parameters(params))
    return section


def compare_export(d: Path, out: Path) -> list:
    """Compare the export directory ``d`` with salt_core and write the sections as a report directory ``out``
    (``out/index.html``, ``out/sections/<part>.json`` and the figures); returns the report's PartResults."""
    from comparisons import rebound, sequences
    from comparisons.report import PartResult, ReportResult, _write_index, _write_section, part_state
    from comparisons.sections import Preset

    t0 = time.perf_counter()
    setup, run, outside, touched = export_pairs(d)
    note = (f" salt_core's fixed bed cannot hold {outside} of the exported spheres (contact level outside its bed "
            f"zone); the DEM grain touched one of them in {touched} of {len(run.pairs)} entries." if outside else "")
    parts = []
    for make in (lambda: rebound.analyse(Section(rebound.KEY, rebound.TITLE), setup, run),
                 lambda: sequences.analyse(Section(sequences.KEY, sequences.TITLE), setup, run),
                 lambda: _sticking_section(run)):
        t = time.perf_counter()
        section = make()
        section.summary = f"From the YADE run in {d}. " + section.summary + note
        section.timings["salt_core on the exported beds"] = run.timings["salt_core on the exported beds"]
        parts.append(PartResult(section.key, section.title, part_state(section), section,
                                time.perf_counter() - t))
    sections_dir = Path(out) / "sections"
    sections_dir.mkdir(parents=True, exist_ok=True)
    for part in parts:
        _write_section(sections_dir, part)
    env = {"compared": str(d), "entries": str(len(run.pairs)), "seed": str(setup.seed),
           "wall time": f"{time.perf_counter() - t0:.1f} s"}
    _write_index(ReportResult(Path(out), Preset("tiny"), parts, env, time.perf_counter() - t0, complete=True))
    return parts

