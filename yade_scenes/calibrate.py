"""Contact-law calibration: YADE parameters that reproduce the hard-sphere law's (e, β0).

Normal restitution (ViscElMat)
------------------------------
ViscElMat's normal force is a linear spring–dashpot ``F = kn δ + cn δ'`` whose constants YADE derives from the
contact time ``tc`` and a coefficient ``en``: damping rate ``γ = −ln(en)/tc``, damped frequency ``ω_d = π/tc``.
The clipped restitution rises from exp(−2) = 0.135 (en → 0, overdamped limit of the clipping) to 1:
smaller e cannot be had from ViscEl. ``en`` would be the restitution of the *unclipped* oscillator; YADE clips the force at zero (no attraction), so the
sphere separates at the instant ``t*`` where ``kn δ + cn δ' = 0``, before δ returns to zero. Solving the oscillator,
``ω_d t* = π − 2φ`` with ``φ = atan(γ/ω_d)``, and the speed there is exactly ``v0 exp(−γ t*)``, so

    e(en) = en ** ((π − 2φ)/π),   φ = atan(−ln(en)/π)            (en = 0.5 → e = 0.5503)

:func:`restitution_from_en` evaluates it and :func:`en_for_restitution` inverts it by bisection (e(en) is increasing).
Hertz–Mindlin's ``en`` already is the restitution (docs/yade.md: within 0.3 %), so no inversion is needed there.

Tangential coefficient (ViscElMat ``et``)
-----------------------------------------
No closed form: in the sticking regime ViscEl's tangential spring–dashpot (capped at μ·F_n) gives an effective
Walton β that is neither ``et`` nor independent of ``en``. ``yade_scenes.beta_table`` measures β(et) in YADE from
small-angle impacts (one batch, one process) and :func:`et_for_beta` inverts the measured table by monotone linear
interpolation. Tables are cached in JSON (:data:`DEFAULT_CACHE`), keyed by e, the impact angle and tc/dt.

Measured (10° off the normal, μ = 0.5, tc/dt = 200, fixed-sphere mass ×1e6): β rises with et from ≈ 0 at
et → 0 (the viscous shear force saturates at μF_n and stops the contact point; no instability even at et = 1e-7)
to 0.95 at et = 1 for e = 0.65. β0 = 0 needs et ≈ 1.5e-4 (e = 0.65), 7e-4 (e = 0.9), 4e-7 (e = 0.3). For small e
the contact is too short for the shear spring: β tops out at 0.43 (e = 0.3) and 0.23 (e = 0.2), then falls. The
angle matters little in the sticking regime (β = 0.549 at 10°, 0.560 at 25° for et = 0.5), and tc/dt = 50 shifts β
by < 0.01.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

__all__ = [
    "restitution_from_en",
    "en_for_restitution",
    "contact_duration_from_en",
    "beta_from_impact",
    "table_key",
    "et_for_beta",
    "DEFAULT_CACHE",
]

#: Cache of measured β(et) tables (shipped with the package; regenerate with yade_scenes.beta_table.build_cache).
DEFAULT_CACHE = Path(__file__).with_name("et_calibration.json")


#: Smallest restitution of the clipped oscillator (en → 0): e → exp(−2).
E_MIN_VISCEL = math.exp(-2.0)


def restitution_from_en(en: float) -> float:
    """Restitution coefficient of ViscEl's clipped linear spring–dashpot with YADE parameter ``en`` (0 < en ≤ 1)."""
    if not 0.0 < en <= 1.0:
        raise ValueError(f"`en` must be in (0, 1] (got {en!r})")
    if en == 1.0:
        return 1.0
    phi = math.atan(-math.log(en) / math.pi)
    return en ** ((math.pi - 2.0 * phi) / math.pi)


def contact_duration_from_en(en: float, tc: float) -> float:
    """Duration [s] of a ViscEl contact (until the clipped force vanishes) for parameters ``en`` and ``tc`` [s]."""
    phi = math.atan(-math.log(en) / math.pi) if en < 1.0 else 0.0
    return tc * (math.pi - 2.0 * phi) / math.pi


def en_for_restitution(e: float, *, tol: float = 1e-14) -> float:
    """YADE ViscElMat ``en`` whose clipped oscillator gives the normal restitution ``e`` (0 < e ≤ 1).

    >>> round(en_for_restitution(0.5503), 3)
    0.5
    """
    if not E_MIN_VISCEL < e <= 1.0:
        raise ValueError(f"restitution `e` must be in (exp(-2) = {E_MIN_VISCEL:.4f}, 1] for a ViscEl contact "
                         f"(got {e!r}): the clipped oscillator cannot rebound slower, whatever en; "
                         f"use the Hertz-Mindlin contact")
    if e == 1.0:
        return 1.0
    # bisection on x = ln(en) in [-700, 0]: ln e = x (π − 2 atan(−x/π))/π increases with x
    target = math.log(e)
    lo, hi = -700.0, 0.0
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        if mid * (math.pi - 2.0 * math.atan(-mid / math.pi)) / math.pi < target:
            lo = mid
        else:
            hi = mid
        if hi - lo <= tol * max(1.0, abs(hi)):
            break
    return math.exp(0.5 * (lo + hi))


def beta_from_impact(v_before, w_before, v_after, w_after, normal, a):
    """Walton's β = −(u_t'·t̂)/|u_t| of one impact, from velocities [m/s], spins [rad/s], normal, radius a [m].

    ``normal`` points from the bed sphere to the particle; the contact-point velocity is u_c = v − a ω × n.
    """
    n = _unit(normal)

    def tangential(v, w):
        wxn = _cross(w, n)
        u = [v[k] - a * wxn[k] for k in range(3)]
        un = sum(u[k] * n[k] for k in range(3))
        return [u[k] - un * n[k] for k in range(3)]

    ut = tangential(v_before, w_before)
    ut2 = tangential(v_after, w_after)
    norm = math.sqrt(sum(c * c for c in ut))
    if norm == 0.0:
        raise ValueError("`beta_from_impact` needs a non-zero incoming tangential contact velocity")
    return -sum(ut2[k] * ut[k] for k in range(3)) / norm**2


def _unit(v):
    s = math.sqrt(sum(c * c for c in v))
    return [c / s for c in v]


def _cross(a, b):
    return [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]


def table_key(e, angle_deg, tc_over_dt, mu):
    return f"e={e:.6g};angle={angle_deg:.6g};tc/dt={tc_over_dt:.6g};mu={mu:.6g}"


def _tables(cache, angle_deg):
    cache = Path(cache) if cache is not None else DEFAULT_CACHE
    if not cache.exists():
        raise ValueError(f"no et calibration cache at {cache}; run yade_scenes.beta_table.build_cache() "
                         f"or give `et` explicitly")
    out = {}
    for key, rows in json.loads(cache.read_text())["tables"].items():
        fields = dict(part.split("=") for part in key.split(";"))
        if float(fields["angle"]) == angle_deg:
            out[float(fields["e"])] = [tuple(r) for r in rows]
    return out


def _et_in_table(beta0, e, rows):
    rows = sorted((r for r in rows if math.isfinite(r[1])), key=lambda r: r[0])
    # β(et) rises, then (for small e) flattens or falls a little: only the rising part can be inverted
    top = max(range(len(rows)), key=lambda k: rows[k][1])
    rows = rows[: top + 1]
    ets = [r[0] for r in rows]
    betas = [r[1] for r in rows]
    for k in range(1, len(betas)):
        if betas[k] < betas[k - 1]:
            raise ValueError(f"measured β(et) at e = {e} is not monotone near et = {ets[k]}; re-measure the table")
    if not betas[0] - 1e-12 <= beta0 <= betas[-1] + 1e-12:
        raise ValueError(f"`beta0` = {beta0} cannot be reached by ViscElMat at e = {e}: measured β spans "
                         f"[{betas[0]:.4f}, {betas[-1]:.4f}] for et in [{ets[0]:g}, {ets[-1]:g}]; "
                         f"use the Hertz-Mindlin contact or another beta0")
    for k in range(1, len(betas)):
        if beta0 <= betas[k]:
            b0, b1 = betas[k - 1], betas[k]
            s = 0.0 if b1 == b0 else (beta0 - b0) / (b1 - b0)
            return ets[k - 1] + min(max(s, 0.0), 1.0) * (ets[k] - ets[k - 1])
    return ets[-1]


def et_for_beta(beta0, e, *, table=None, cache=None, angle_deg=10.0):
    """ViscElMat ``et`` whose measured β equals ``beta0`` at restitution ``e``.

    With ``table`` (rows ``(et, β, e_measured)``), linear interpolation in it. Otherwise from the cache: the et of
    the two cached e values around ``e``, interpolated linearly in e. Raises ValueError naming the reachable β range
    when ``beta0`` is out of reach (for e = 0.3 ViscEl's β tops out at 0.43).
    """
    if table is not None:
        return _et_in_table(beta0, e, table)
    tables = _tables(cache, angle_deg)
    es = sorted(tables)
    if not es or not es[0] - 1e-9 <= e <= es[-1] + 1e-9:
        raise ValueError(f"no et calibration for e = {e} (cached e: {es}); run "
                         f"yade_scenes.beta_table.measure_beta_table or give `et` explicitly")
    lo = max(k for k in es if k <= e + 1e-9)
    hi = min(k for k in es if k >= e - 1e-9)
    et_lo = _et_in_table(beta0, lo, tables[lo])
    if hi == lo:
        return et_lo
    et_hi = _et_in_table(beta0, hi, tables[hi])
    return et_lo + (e - lo) / (hi - lo) * (et_hi - et_lo)
