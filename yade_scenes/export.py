"""From a salt_core bed entry to a YADE scene, and scene files on disk.

A bed entry is what the analytic run saw between entering and leaving the bed zone: the final sector (with its
extensions), the particle's state at zone entry and the run's parameters. The scene holds the sector's spheres at
exactly their positions, with salt_core's indices, plus a *margin*: the lattice sites within ``margin_rings``
neighbour distances of the sector that it does not hold, with levels drawn like the sector's (same y0, σ, truncated
normal) from a generator seeded by ``margin_seed``, so that the export is deterministic and a DEM particle that
deviates from the analytic path does not fall off the sector's edge. Margin spheres are numbered after the sector's
and flagged ``margin=True``.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from .spec import FORMAT, UNITS, BedSphere, ContactLaw, SceneSpec, StopRules, write_json

__all__ = ["margin_sites", "path_sites", "bed_spheres", "scene_from_entry", "scene_from_bed_entry", "write_scenes",
           "read_scenes", "DEFAULT_TC", "DEFAULT_DT_FRACTION"]

#: Default contact time [s] and time step tc/DEFAULT_DT_FRACTION of exported saltation scenes.
DEFAULT_TC = 1e-4
DEFAULT_DT_FRACTION = 50


def margin_sites(sector, rings: int = 1) -> np.ndarray:
    """Lattice sites (int (k, 2)) within ``rings + 1/2`` neighbour distances of a sector site, not in the sector.

    ``rings = 1`` adds one ring of neighbours (for the cubic bed the diagonal neighbours too). Sorted by (j, i).
    """
    from salt_core import bed as sb

    if rings < 0:
        raise ValueError(f"`margin_rings` must be >= 0 (got {rings})")
    if rings == 0:
        return np.empty((0, 2), dtype=np.int64)
    have = {(int(i), int(j)) for i, j in sector.sites}
    radius = (rings + 0.5) * sector.d_b
    found = set()
    for x, _, z in sector.centres:
        for i, j in sb.sites_near(sector.kind, sector.d_b, sector.origin_x, sector.origin_z, sector.theta,
                                  float(x), float(z), radius):
            if (int(i), int(j)) not in have:
                found.add((int(i), int(j)))
    return np.array(sorted(found, key=lambda s: (s[1], s[0])), dtype=np.int64).reshape(-1, 2)


def path_sites(sector, points, width: float, exclude=()) -> np.ndarray:
    """Lattice sites (int (k, 2)) within ``width`` [m] horizontally of any of ``points`` ((x, z) [m]) that are
    neither sector sites nor in ``exclude``; sorted by (j, i)."""
    from salt_core import bed as sb

    have = {(int(i), int(j)) for i, j in sector.sites} | {(int(i), int(j)) for i, j in exclude}
    found = set()
    for x, z in points:
        for i, j in sb.sites_near(sector.kind, sector.d_b, sector.origin_x, sector.origin_z, sector.theta,
                                  float(x), float(z), width):
            if (int(i), int(j)) not in have:
                found.add((int(i), int(j)))
    return np.array(sorted(found, key=lambda s: (s[1], s[0])), dtype=np.int64).reshape(-1, 2)


def bed_spheres(sector, *, margin_rings: int = 1, margin_seed=0, path=(), path_width=None, support=0.0) -> tuple:
    """The sector's spheres (exact centres, indices 0..n−1) followed by the margin (flagged): the ring, then the
    sites within ``path_width`` [m] (default 2 d_b) of the horizontal ``path`` points ((x, z) [m]; a path a grain
    took over the edge of a smaller export). A path site's level is drawn from its own generator, seeded by
    ``margin_seed`` and the site, so that exporting along a longer path keeps the spheres already there. With a
    support layer (``support`` > 0: its depth below the sector level [m], salt_core.bed.support_depth; the sector
    then holds its own support spheres) each margin sphere is followed by its support sphere."""
    from salt_core import bed as sb
    from salt_core import lattice as sl

    spheres = [BedSphere(index=k, centre=tuple(float(c) for c in sector.centres[k]), d=float(sector.d_b),
                         site=tuple(int(s) for s in sector.sites[k]))
               for k in range(sector.centres.shape[0])]

    def add(i, j, level):
        x, z = sb.site_xz(sector.kind, sector.d_b, sector.origin_x, sector.origin_z, sector.theta, int(i), int(j))
        spheres.append(BedSphere(index=len(spheres), centre=(float(x), float(level), float(z)), d=float(sector.d_b),
                                 site=(int(i), int(j)), margin=True))
        if support > 0.0:
            x, z = sl.support_xz(sector.kind, sector.d_b, sector.origin_x, sector.origin_z, sector.theta, int(i),
                                 int(j))
            spheres.append(BedSphere(index=len(spheres), centre=(float(x), float(sector.y0 - support), float(z)),
                                     d=float(sector.d_b), site=(int(i), int(j)), margin=True))

    extra = margin_sites(sector, margin_rings)
    levels = np.empty(extra.shape[0])
    sb.draw_levels(np.random.default_rng(margin_seed), float(sector.y0), float(sector.sigma), levels)
    for k, (i, j) in enumerate(extra):
        add(i, j, levels[k])
    if len(path):
        width = 2.0 * sector.d_b if path_width is None else float(path_width)
        base = int(np.random.default_rng(margin_seed).integers(2**62))
        # the kernel's own source, run as Python: a compiled call boxes the Generator, which costs far more than
        # the one draw
        draw_level = getattr(sb._draw_level, "py_func", sb._draw_level)
        for i, j in path_sites(sector, path, width, exclude=extra):
            add(i, j, draw_level(np.random.default_rng([base, int(i) + 2**31, int(j) + 2**31]), float(sector.y0),
                                 float(sector.sigma)))
    return tuple(spheres)


def scene_from_entry(*, name, sector, state0, model, contact, d_s, rho_s, zone, t0=0.0, tc=DEFAULT_TC,
                     dt=None, t_max=0.5, margin_rings=1, margin_seed=0, law="viscel", stop=None,
                     sample_dt=0.0, contact_inertia="m", dt_free=None, force_interval=0.0,
                     near_force_steps=1, margin_path=(), support=0.0, bed_on_demand=False,
                     eddies=None) -> SceneSpec:
    """A SceneSpec from the fields of a bed entry.

    Parameters
    ----------
    name : scene label.
    sector : salt_core.bed.Sector, final (with its extensions).
    state0 : (x, y, z, vx, vy, vz, wx, wy, wz) at zone entry [m, m/s, rad/s]; t0 its time [s].
    model : salt_core.dynamics model vector (its gravity is the scene's).
    contact : (e, mu, beta0), or a ContactLaw (then ``tc`` and ``law`` are ignored).
    d_s, rho_s : particle diameter [m] and density [kg/m³]; zone : (y_low, y_high) [m].
    tc : contact time [s]; dt : time step [s], default tc/50; t_max : simulated time limit [s].
    margin_rings, margin_seed : margin ring width (lattice neighbour rings) and its level generator's seed.
    law : "viscel" or "hertz"; stop : StopRules; sample_dt : trajectory sampling interval [s] (0: none).
    contact_inertia : "m" or "M", see SceneSpec (matters only with added mass on).
    dt_free, force_interval, near_force_steps : the free-flight step and the fluid force's refresh, see SceneSpec.
    margin_path : (x, z) points [m] along which the margin is widened (:func:`bed_spheres`).
    support : depth of the bed's support layer below the sector level [m] (0: none), see :func:`bed_spheres`.
    bed_on_demand : bed spheres enter the YADE scene as the particle comes near them (SceneSpec).
    eddies : the eddy the grain is in at the start, with eddy fluctuations on (SceneSpec; BedEntry.eddy).
    """
    from salt_core import dynamics as dy

    if not isinstance(contact, ContactLaw):
        e, mu, beta0 = (float(c) for c in contact)
        contact = ContactLaw(kind=law, e=e, mu=mu, beta0=beta0, tc=tc)
    model = tuple(float(v) for v in model)
    gravity = (model[dy.M_GX], model[dy.M_GY], model[dy.M_GZ])
    return SceneSpec(
        name=name, d_s=float(d_s), rho_s=float(rho_s), state0=tuple(float(s) for s in state0),
        bed=bed_spheres(sector, margin_rings=margin_rings, margin_seed=margin_seed, path=margin_path,
                        support=support),
        gravity=gravity,
        model=model, contact=contact, dt=contact.tc / DEFAULT_DT_FRACTION if dt is None else float(dt),
        t_max=float(t_max), t0=float(t0), zone=tuple(float(z) for z in zone),
        stop=stop if stop is not None else StopRules(), sample_dt=sample_dt, contact_inertia=contact_inertia,
        dt_free=dt_free, force_interval=force_interval, near_force_steps=near_force_steps,
        bed_on_demand=bool(bed_on_demand), eddies=eddies,
    )


def scene_from_bed_entry(entry, params, *, name, margin_seed=0, **options) -> SceneSpec:
    """:func:`scene_from_entry` for a ``salt_core.saltation.BedEntry`` (its ``sector``, ``t0``, ``state0`` and, with
    eddies, ``eddy``) of a run with ``params`` (salt_core.params.SaltationParams: model vector, contact, particle,
    bed zone)."""
    from salt_core import saltation

    if params.forces.basset:
        raise ValueError("yade-export cannot reproduce `forces.basset` = true (the Basset history force): the DEM "
                         "force loop imposes the history-free force; export a run with basset = false")
    if params.contact.wet:
        raise ValueError("yade-export cannot reproduce `contact.wet` = true (e depending on the impact Stokes "
                         "number): the DEM contact has one restitution; export a run with wet = false")
    model = saltation.model_vector(params)
    eddy = getattr(entry, "eddy", None)
    if eddy is not None:
        from salt_core.layouts import M_EDDY_KEY
        model[M_EDDY_KEY] = float(eddy[0])
        # with eddies, salt_core's stuck is a rest of flow.stuck_time within flow.rest_drift of one place: so is
        # the scene's (a DEM grain also rocks in its pocket at each eddy change, a contact opening for a moment)
        drift = params.flow.rest_drift * params.particle.diameter
        stop = StopRules(stuck_time=params.flow.stuck_time or StopRules().stuck_time, rest_drift=drift or None)
        options = {"eddies": eddy, "stop": stop, **options}
    return scene_from_entry(
        name=name, sector=entry.sector, state0=entry.state0, model=model,
        contact=(params.contact.restitution, params.contact.friction, params.contact.beta0),
        d_s=params.particle.diameter, rho_s=params.particle.density, zone=saltation.bed_zone(params),
        t0=entry.t0, margin_seed=margin_seed, support=saltation.support_depth(params), **options)


def write_scenes(specs, path, *, about: dict | None = None) -> None:
    """Write SceneSpecs to ``path`` (scenes.json): a header (format, units, ``about``) and one object per scene."""
    doc = {"format": FORMAT, "units": UNITS,
           "about": about or {},
           "scenes": [s.to_json() for s in specs]}
    write_json(path, doc, indent=1)


def read_scenes(path) -> list:
    """SceneSpecs from a file written by :func:`write_scenes`."""
    doc = json.loads(Path(path).read_text())
    if doc.get("format") != FORMAT:
        raise ValueError(f"{path}: not a scene file (format {doc.get('format')!r}, expected {FORMAT!r})")
    return [SceneSpec.from_json(s) for s in doc["scenes"]]
