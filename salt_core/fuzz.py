"""Random parameter sets over the whole declared parameter space, and a harness that runs them.

:func:`random_params` draws one :class:`salt_core.params.SaltationParams` from a seeded generator: grain size and
size ratio, density, transport stage, restitution, friction, beta0, bed packing, both beds, every force switch both
ways, all drag laws, wet restitution, the Basset force, slope, tolerance, the sector's rings and level range, the
log-law knobs, both Shields curves, the lift and added-mass coefficients, every start kind and both jump definitions
(the ranges of :data:`RANGES`, each inside the field's declared bounds). :func:`fuzz` runs many of them, half on a
bed with a support layer, each within a wall-time bound, and gathers every status and failure reason with the
parameters that gave it, so that a regime the loop does not yet handle shows up with a reproducible case. A
saltating start whose source run ends before its jump is refused by ``simulate`` with one line: the harness counts
it as ``refused``. ``benchmarks/fuzz.py`` runs a large sample; the test suite a small one.
"""

from __future__ import annotations

import math
import time
import warnings
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass

import numpy as np

from salt_core.forces import DRAG_LAWS
from salt_core.params import PhysicsWarning, SaltationParams

#: name -> (low, high, scale): uniform in the value ("lin") or in its logarithm ("log")
RANGES = {
    "diameter": (0.3e-3, 20e-3, "log"),          # d_s [m]
    "size_ratio": (0.25, 4.0, "log"),            # d_s / d_b
    "density": (1050.0, 7800.0, "log"),          # rho_s [kg/m^3]
    "transport_stage": (0.3, 6.0, "log"),        # u* / u*c
    "restitution": (0.2, 1.0, "lin"),
    "friction": (0.0, 1.0, "lin"),
    "beta0": (-1.0, 0.5, "lin"),
    "sigma_rel": (0.0, 0.5, "lin"),
    "slope": (0.0, 0.05, "lin"),                 # rad
    "rtol": (1e-9, 1e-5, "log"),
    "height_rel": (0.0, 5.0, "lin"),
    "velocity_rel": (0.0, 1.5, "lin"),
    "y0_half_range_rel": (0.0, 1.0, "lin"),      # in d_b
    "kappa": (0.3, 0.5, "lin"),
    "ks_rel": (0.1, 10.0, "log"),                # k_s / d_b
    "y_ref_rel": (-1.0, 1.5, "lin"),             # log-law origin / d_b
    "lift_coefficient": (0.0, 1.0, "lin"),
    "added_mass_coefficient": (0.0, 1.0, "lin"),
    "launch_speed": (0.0, 20.0, "lin"),          # [m/s]
    "launch_angle": (-90.0, 90.0, "lin"),        # [deg]
    "spin": (-10000.0, 10000.0, "lin"),          # [rad/s]
    "source_stage": (1.2, 4.0, "log"),           # saltating start: the source run's u* / u*c
    "flight_min_rel": (0.01, 10.0, "log"),       # in d_s
}
#: the most rings a sector is drawn with, and the most jumps a saltating start's source run makes
MAX_RINGS, MAX_SOURCE_JUMP = 8, 5
#: probabilities of the start kinds release, launch, saltating and of the jump definition "flight"
START_SHARES, FLIGHT_SHARE = (0.5, 0.25, 0.25), 0.5
#: probabilities of the switches that are off by default (the others are on with probability ON_SHARE)
WET_SHARE, BASSET_SHARE, FLUID_ACCEL_SHARE, CUBIC_SHARE, ON_SHARE = 0.3, 0.15, 0.2, 0.5, 0.9
#: share of the harness's runs on a bed with a support layer (drawn from a stream of its own, so that a case's
#: other parameters and its run's random draws do not depend on it)
SUPPORT_SHARE = 0.5
#: share of the harness's runs with eddy fluctuations (flow.turbulence = "eddies"; their coefficients drawn from
#: a third stream, TURBULENCE_RANGES)
TURBULENCE_SHARE = 1.0 / 3.0
TURBULENCE_RANGES = {
    "depth_rel": (10.0, 1000.0, "log"),          # h / d_b (at most the field's 100 m)
    "intensity_rel": (0.5, 2.0, "log"),          # each intensity / its default
    "eddy_size": (0.3, 3.0, "log"),
    "eddy_lifetime": (0.3, 3.0, "log"),
    "stuck_time": (0.0, 2.0, "lin"),             # [s]
}
#: the largest grain, in d_b, that passes between the touching spheres of a regular layer
PORE = {"hexagonal": 2.0 / math.sqrt(3.0) - 1.0, "cubic": math.sqrt(2.0) - 1.0}


def _draw(rng, name, ranges=RANGES):
    lo, hi, scale = ranges[name]
    if scale == "log":
        return float(math.exp(rng.uniform(math.log(lo), math.log(hi))))
    return float(rng.uniform(lo, hi))


def random_params(rng, *, max_jumps=200, t_max=30.0, support_layer=False, widened=True) -> SaltationParams:
    """One random parameter set (``bed.support_layer`` as given); the same generator state gives the same set. Sets
    outside a model assumption's validity (a flow not fully rough, say) are drawn on purpose, without their
    PhysicsWarning. ``widened=False`` draws the earlier, narrower space (the other fields at their defaults), in
    which the hard cases of tests/test_robust.py were found."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", PhysicsWarning)
        p = _random_params(rng, max_jumps, t_max)
        if widened:
            p = _widened(rng, p)
        return p.replace(bed={"support_layer": bool(support_layer)})


def _random_params(rng, max_jumps, t_max):
    d_s = _draw(rng, "diameter")
    d_b = d_s / _draw(rng, "size_ratio")
    forces = {"drag": bool(rng.random() < ON_SHARE), "shear_lift": bool(rng.random() < ON_SHARE),
              "magnus": bool(rng.random() < ON_SHARE), "added_mass": bool(rng.random() < ON_SHARE),
              "spin_torque": bool(rng.random() < ON_SHARE), "fluid_accel": bool(rng.random() < FLUID_ACCEL_SHARE),
              "basset": bool(rng.random() < BASSET_SHARE), "drag_law": str(rng.choice(sorted(DRAG_LAWS)))}
    p = SaltationParams().replace(
        particle={"diameter": d_s, "density": _draw(rng, "density")},
        bed={"diameter": d_b, "kind": "cubic" if rng.random() < CUBIC_SHARE else "hexagonal",
             "sigma_rel": _draw(rng, "sigma_rel")},
        contact={"restitution": _draw(rng, "restitution"), "friction": _draw(rng, "friction"),
                 "beta0": _draw(rng, "beta0"), "wet": bool(rng.random() < WET_SHARE)},
        forces=forces, flow={"slope": _draw(rng, "slope")},
        numerics={"rtol": _draw(rng, "rtol"), "max_jumps": max_jumps, "t_max": t_max},
        start={"height_rel": _draw(rng, "height_rel"), "velocity_rel": _draw(rng, "velocity_rel")})
    u_star_c = p.critical_shear_velocity
    return p.replace(flow={"u_star": min(2.0, _draw(rng, "transport_stage") * u_star_c)})


def _widened(rng, p):
    """The fields drawn after the first set's (so those keep their draws): sector shape and level range, the
    log-law knobs, the Shields curve, the lift and added-mass coefficients, the start kind and the jump
    definition."""
    from salt_core.params import SHIELDS_CURVES
    kind = str(rng.choice(["release", "launch", "saltating"], p=START_SHARES))
    start = {"kind": kind, "launch_speed": _draw(rng, "launch_speed"), "launch_angle": _draw(rng, "launch_angle"),
             "spin": _draw(rng, "spin"), "source_jump": int(rng.integers(1, MAX_SOURCE_JUMP + 1)),
             "source_seed": int(rng.integers(2**31))}
    p = p.replace(
        bed={"rings": int(rng.integers(1, MAX_RINGS + 1)), "y0_half_range_rel": _draw(rng, "y0_half_range_rel")},
        flow={"kappa": _draw(rng, "kappa"), "ks_rel": _draw(rng, "ks_rel"), "y_ref_rel": _draw(rng, "y_ref_rel"),
              "shields_curve": str(rng.choice(SHIELDS_CURVES))},
        forces={"lift_coefficient": _draw(rng, "lift_coefficient"),
                "added_mass_coefficient": _draw(rng, "added_mass_coefficient")},
        jumps={"definition": "flight" if rng.random() < FLIGHT_SHARE else "zone_exit",
               "flight_min_rel": _draw(rng, "flight_min_rel")},
        start=start)
    # the source grain saltates (u*c of the case's own Shields curve), as a saltating start needs
    return p.replace(start={"source_u_star": min(2.0, _draw(rng, "source_stage") * p.critical_shear_velocity)})


#: how the refusal of a saltating start whose source run ends before its jump begins (salt_core.saltation)
REFUSED_START = "`start.source_jump` = "


@dataclass(frozen=True)
class FuzzCase:
    """One run of the harness: its index, parameters (as a dict), outcome and cost."""
    index: int
    params: dict
    status: str
    reason: str
    jumps: int
    steps: int
    wall: float          # [s]
    error: str = ""      # an exception's text (a bug: a run never raises)


def with_random_turbulence(rng, p) -> SaltationParams:
    """``p`` with eddy fluctuations, their coefficients drawn from ``rng`` (:data:`TURBULENCE_RANGES`)."""
    f = SaltationParams().flow
    scale = {c: _draw(rng, "intensity_rel", TURBULENCE_RANGES) for c in "uvw"}
    return p.replace(flow={
        "turbulence": "eddies", "depth": min(100.0, _draw(rng, "depth_rel", TURBULENCE_RANGES) * p.bed.diameter),
        "intensity_u": f.intensity_u * scale["u"], "intensity_v": f.intensity_v * scale["v"],
        "intensity_w": f.intensity_w * scale["w"], "eddy_size": _draw(rng, "eddy_size", TURBULENCE_RANGES),
        "eddy_lifetime": _draw(rng, "eddy_lifetime", TURBULENCE_RANGES),
        "stuck_time": _draw(rng, "stuck_time", TURBULENCE_RANGES)})


def _one(args):
    """Case ``index`` of harness seed ``entropy``: (index, entropy, max_jumps, t_max [s], support_share[, widened[,
    turbulence_share]]); ``widened`` (default True) as in :func:`random_params`, ``turbulence_share`` (default 0)
    the chance of eddies (drawn from a stream of its own, so the case's other draws do not depend on it)."""
    index, entropy, max_jumps, t_max, support_share, *rest = args
    widened = rest[0] if rest else True
    turbulence_share = rest[1] if len(rest) > 1 else 0.0
    from salt_core.saltation import simulate
    rng = np.random.default_rng(np.random.SeedSequence(entropy, spawn_key=(index,)))   # = spawn(n)[index]
    support = np.random.default_rng(np.random.SeedSequence(entropy, spawn_key=(index, 1))).random() < support_share
    eddies = np.random.default_rng(np.random.SeedSequence(entropy, spawn_key=(index, 2)))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        p = random_params(rng, max_jumps=max_jumps, t_max=t_max, support_layer=support, widened=widened)
        if eddies.random() < turbulence_share:
            p = with_random_turbulence(eddies, p)
        t0 = time.perf_counter()
        try:
            run = simulate(p, rng, record_path=False)
        except ValueError as exc:
            if not str(exc).startswith(REFUSED_START):
                return FuzzCase(index, p.to_dict(), "exception", "", 0, 0, time.perf_counter() - t0,
                                f"{type(exc).__name__}: {exc}")
            # a saltating start whose source run never makes the jump asked for is refused, with one line
            return FuzzCase(index, p.to_dict(), "refused", str(exc), 0, 0, time.perf_counter() - t0)
        except Exception as exc:   # reported, never swallowed: the harness exists to find these
            return FuzzCase(index, p.to_dict(), "exception", "", 0, 0, time.perf_counter() - t0,
                            f"{type(exc).__name__}: {exc}")
    return FuzzCase(index, p.to_dict(), run.status, run.reason, len(run.jumps), run.counters["steps"],
                    time.perf_counter() - t0)


def fuzz(n, seed=0, *, max_jumps=200, t_max=30.0, processes=1, progress=None,
         support_share=SUPPORT_SHARE, turbulence_share=TURBULENCE_SHARE) -> list[FuzzCase]:
    """Run ``n`` random parameter sets (case i from child i of ``SeedSequence(seed)``, so a case does not depend
    on ``n``, the order or the number of processes), a share ``support_share`` of them on a bed with a support
    layer and a share ``turbulence_share`` with eddy fluctuations."""
    tasks = [(i, seed, max_jumps, t_max, support_share, True, turbulence_share) for i in range(n)]
    if processes <= 1:
        cases = []
        for task in tasks:
            cases.append(_one(task))
            if progress:
                progress(cases[-1])
        return cases
    with ProcessPoolExecutor(processes) as pool:
        cases = []
        for case in pool.map(_one, tasks, chunksize=4):
            cases.append(case)
            if progress:
                progress(case)
        return cases


def summarize_cases(cases) -> dict:
    """Counts by status and by failure reason, jumps in all, and the slowest cases."""
    by_status, by_reason = {}, {}
    for c in cases:
        by_status[c.status] = by_status.get(c.status, 0) + 1
        if c.status in ("failed", "exception"):
            key = c.reason or c.error
            by_reason[key] = by_reason.get(key, 0) + 1
    slowest = sorted(cases, key=lambda c: -c.wall)[:5]
    # the bottom of the bed, with and without a support layer under the random one
    through = {}
    for layer in (False, True):
        runs = [c for c in cases if c.params["bed"]["support_layer"] == layer]
        through["with support layer" if layer else "single layer"] = (
            sum(c.status == "passed_through" for c in runs), len(runs))
    # a support layer's pores let through grains of d_s < PORE[kind] d_b only
    wide = [c for c in cases if c.params["bed"]["support_layer"]
            and c.params["particle"]["diameter"] >= PORE[c.params["bed"]["kind"]] * c.params["bed"]["diameter"]]
    through["with support layer, grains wider than its pores"] = (
        sum(c.status == "passed_through" for c in wide), len(wide))
    return {"runs": len(cases), "jumps": sum(c.jumps for c in cases), "by_status": by_status,
            "by_reason": by_reason, "slowest": [(c.index, round(c.wall, 2), c.status) for c in slowest],
            "passed_through": through}
