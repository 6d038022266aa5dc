"""The β(et) tables of yade_scenes.calibrate, measured in YADE: small-angle impacts of a sphere on one fixed sphere,
Walton's β read from the contact-point velocity before and after (calibrate.beta_from_impact). ``build_cache()``
regenerates the shipped ``et_calibration.json`` (one YADE process per e, about 10 s in all)."""

from __future__ import annotations

import json
import math
import tempfile
from pathlib import Path

from salt_core.io import write_atomically

from . import calibrate
from .runner import run_scenes
from .spec import BedSphere, ContactLaw, SceneSpec

__all__ = ["measure_beta_table", "build_cache", "CACHE_E", "CACHE_ET"]


def measure_beta_table(e, ets, *, angle_deg=10.0, mu=0.5, tc=1e-5, tc_over_dt=200.0, speed=0.5,
                       workdir=None, cache=None, timeout=120.0):
    """Measure Walton's β for each ViscElMat ``et`` in ``ets`` from impacts ``angle_deg`` off the normal, in YADE.

    All impacts run in one YADE process: a sphere (d = 1 cm, ρ = 2650 kg/m³, no gravity) hits one fixed sphere at
    ``speed`` [m/s]; β is read from the contact-point velocity before and after (``calibrate.beta_from_impact``).
    ``mu`` should be large enough that the impact sticks (tan θ < 7μ(1+e)/(2(1+β))). Returns a list of
    ``(et, beta, e_measured)``; with ``cache`` (a JSON path) the table is stored under its key.
    """
    d = 0.01
    th = math.radians(angle_deg)
    n = (0.0, 1.0, 0.0)
    specs = []
    for k, et in enumerate(ets):
        law = ContactLaw(kind="viscel", e=e, mu=mu, beta0=0.0, tc=tc, et=float(et))
        gap = 1e-3 * d
        y = d + gap
        state0 = (0.0, y, 0.0, speed * math.sin(th), -speed * math.cos(th), 0.0, 0.0, 0.0, 0.0)
        specs.append(SceneSpec(name=f"beta_et{et:.6g}", d_s=d, rho_s=2650.0, state0=state0,
                               bed=(BedSphere(index=0, centre=(0.0, 0.0, 0.0), d=d),),
                               gravity=(0.0, 0.0, 0.0), contact=law, dt=tc / tc_over_dt,
                               t_max=2.0 * gap / (speed * math.cos(th)) + 5.0 * tc, stop_after_collisions=1))
    with tempfile.TemporaryDirectory(dir=workdir) as tmp:
        results = run_scenes(specs, tmp, processes=1, timeout=timeout)
    table = []
    for et, res in zip(ets, results):
        if res.status == "failed" or not res.collisions:
            table.append((float(et), float("nan"), float("nan")))
            continue
        c = res.collisions[0]
        beta = calibrate.beta_from_impact(c["v_before"], c["w_before"], c["v_after"], c["w_after"], n, d / 2)
        e_meas = -c["v_after"][1] / c["v_before"][1]
        table.append((float(et), beta, e_meas))
    if cache is not None:
        _store_table(cache, calibrate.table_key(e, angle_deg, tc_over_dt, mu), table)
    return table


def _store_table(cache, key, table):
    cache = Path(cache)
    data = json.loads(cache.read_text()) if cache.exists() else {
        "about": "Walton beta measured in YADE (ViscElMat, fixed-sphere mass x1e6) as a function of et; "
                 "rows are [et, beta, measured e]. Regenerate with yade_scenes.beta_table.build_cache.",
        "tables": {}}
    data["tables"][key] = [list(row) for row in table]
    write_atomically(cache, json.dumps(data, indent=1, sort_keys=True) + "\n")


#: The grids of the shipped cache (:func:`build_cache`).
CACHE_E = (0.2, 0.3, 0.4, 0.5, 0.6, 0.65, 0.7, 0.8, 0.9, 1.0)
CACHE_ET = (1e-7, 1e-6, 1e-5, 1e-4, 3e-4, 1e-3, 3e-3, 0.01, 0.02, 0.03, 0.05, 0.075, 0.1, 0.15, 0.2, 0.25, 0.3,
            0.35, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 0.95, 0.99, 1.0)


def build_cache(cache=calibrate.DEFAULT_CACHE, *, es=CACHE_E, ets=CACHE_ET, workdir=None):
    """Measure and store the β(et) tables of the shipped cache (one YADE process per e; about 10 s in all)."""
    for e in es:
        measure_beta_table(e, ets, cache=cache, workdir=workdir)
