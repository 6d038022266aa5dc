"""Turbulent velocity fluctuations as frozen eddies (the eddy-interaction model of Gosman & Ioannides 1983).

With ``flow.turbulence = "eddies"`` the fluid velocity at the grain is the log law's mean plus a fluctuation
(u', v', w') that holds over one eddy's interaction with the grain and is drawn afresh at the next. Eddy k is born
at the grain's centre height y_k, and there:

- its fluctuation is (σ_u n_0, σ_v n_1, σ_w n_2), with n_j standard normal draws of eddy k and the open-channel
  intensities of Nezu (1977) and Nezu & Nakagawa (1993), σ_i = c_i u* exp(-η/h): c_u = 2.30, c_v = 1.27 (vertical),
  c_w = 1.63 (lateral), η = y - y_ref the height above the log law's origin (held in [y_r, h]) and h the flow depth;
- its size is Prandtl's mixing length l_e = c_l κ η and its lifetime τ_e = c_τ l_e / σ, with
  σ = ((σ_u² + σ_v² + σ_w²)/3)^½ (= (2k/3)^½, k the turbulent kinetic energy);
- the grain crosses it in t_c = -τ_p ln(1 - l_e / (τ_p |u_r|)) (infinite where l_e >= τ_p |u_r|: the eddy carries
  the grain along), u_r the grain's velocity relative to the mean flow at birth and τ_p = 4 (ρ_s/ρ_f + C_m) d /
  (3 C_D |u_r|) its drag response time. Gosman & Ioannides take u_r with the fluctuation; without it an eddy's
  life does not depend on its own fluctuation, and the time average of the flow at a point at rest is the log law
  (with it, faster eddies pass sooner and that average falls short of the mean by about σ_u²/u);
- it lasts T_k = min(τ_e, t_c): eddy k + 1 is born at t_k + T_k.

The draws are a counter-based stream: n_j of eddy k is a pure function of the run's eddy key and (k, j), so that a
replay, or another model of the same path (the YADE scenes), sees the same eddies without sharing a generator's
state. The hash is integer arithmetic below 2**63 (the same in compiled and plain Python, on every machine); the
normals come from it by Box–Muller with the C library's log, sin and cos.

The kernels read the eddy's fluctuation from the model vector (``M_TURB_U`` ... ``M_TURB_W``), which the loop
writes at each eddy change, and the profile's coefficients from it too (``pack_model``'s ``turbulence``).
"""

import math

from salt_core._jit import kernel
from salt_core.forces import drag_coefficient_re
from salt_core.layouts import (M_C_M, M_D, M_DRAG_LAW, M_DRAG_ON, M_EDDY_KEY, M_EDDY_LIFE, M_EDDY_SIZE, M_FLOW_DEPTH,
                               M_ADDED_MASS_ON, M_INTENSITY_U, M_INTENSITY_V, M_INTENSITY_W, M_KAPPA, M_NU, M_RHO_F,
                               M_RHO_S, M_TURB_U, M_TURB_V, M_TURB_W, M_U_STAR, M_Y_R, M_Y_REF)

_MASK32 = 0xFFFFFFFF
_TWO_PI = 2.0 * math.pi


@kernel(inline=True)
def _mul32(x, c):
    """x * c modulo 2**32 for 32-bit x and c, with every product below 2**49 (no 64-bit overflow anywhere)."""
    lo = x * (c & 0xFFFF)
    hi = ((x * (c >> 16)) & 0xFFFF) << 16
    return (lo + hi) & _MASK32


@kernel(inline=True)
def _mix32(x):
    """A 32-bit integer hash of good avalanche (Wellons' lowbias32)."""
    x ^= x >> 16
    x = _mul32(x, 0x7FEB352D)
    x ^= x >> 15
    x = _mul32(x, 0x846CA68B)
    x ^= x >> 16
    return x


@kernel
def eddy_uniform(key, k, j):
    """Uniform draw j of eddy k under ``key`` (integers >= 0, key < 2**53), in (0, 1), 53 bits."""
    h = _mix32(key & _MASK32)
    h = _mix32(h ^ ((key >> 32) & _MASK32))
    h = _mix32(h ^ (k & _MASK32))
    h = _mix32(h ^ ((k >> 32) & _MASK32))
    a = _mix32(h ^ (2 * j + 1))
    b = _mix32(a ^ (2 * j + 2))
    return ((a >> 5) * 67108864.0 + (b >> 6) + 0.5) * (1.0 / 9007199254740992.0)


@kernel
def eddy_normals(key, k):
    """The three standard normal draws (n_0, n_1, n_2) of eddy k under ``key``: Box–Muller on draws 0..3."""
    r = math.sqrt(-2.0 * math.log(eddy_uniform(key, k, 0)))
    a = _TWO_PI * eddy_uniform(key, k, 1)
    r2 = math.sqrt(-2.0 * math.log(eddy_uniform(key, k, 2)))
    return r * math.cos(a), r * math.sin(a), r2 * math.cos(_TWO_PI * eddy_uniform(key, k, 3))


@kernel
def eddy_height(y, model):
    """η [m]: the centre's height above the log law's origin, held in [y_r, h] (the profile's range)."""
    eta = y - model[M_Y_REF]
    if eta < model[M_Y_R]:
        eta = model[M_Y_R]
    if eta > model[M_FLOW_DEPTH]:
        eta = model[M_FLOW_DEPTH]
    return eta


@kernel
def intensities(y, model):
    """(σ_u, σ_v, σ_w) [m/s]: the rms fluctuations at centre height ``y`` [m] (streamwise, vertical, lateral)."""
    s = model[M_U_STAR] * math.exp(-eddy_height(y, model) / model[M_FLOW_DEPTH])
    return model[M_INTENSITY_U] * s, model[M_INTENSITY_V] * s, model[M_INTENSITY_W] * s


@kernel
def eddy_scales(y, model):
    """(l_e [m], τ_e [s]): size and lifetime of an eddy born at centre height ``y`` [m] (inf without
    fluctuations)."""
    su, sv, sw = intensities(y, model)
    size = model[M_EDDY_SIZE] * model[M_KAPPA] * eddy_height(y, model)
    sigma = math.sqrt((su * su + sv * sv + sw * sw) / 3.0)
    if sigma <= 0.0:
        return size, math.inf
    return size, model[M_EDDY_LIFE] * size / sigma


@kernel
def crossing_time(size, urx, ury, urz, model):
    """t_c [s]: the time the grain takes to cross an eddy of ``size`` [m] at the relative velocity u_r [m/s] it has
    at the eddy's birth (Gosman & Ioannides); inf if the eddy carries it along."""
    ur = math.sqrt(urx * urx + ury * ury + urz * urz)
    if ur <= 0.0:
        return math.inf
    if model[M_DRAG_ON] == 0.0:
        return size / ur
    d = model[M_D]
    c_m = model[M_C_M] if model[M_ADDED_MASS_ON] != 0.0 else 0.0
    re = ur * d / model[M_NU]
    c_d = drag_coefficient_re(re, model[M_DRAG_LAW]) / re if re > 0.0 else math.inf
    tau_p = 4.0 * (model[M_RHO_S] / model[M_RHO_F] + c_m) * d / (3.0 * c_d * ur)
    q = size / (tau_p * ur)
    if q >= 1.0:
        return math.inf
    return -tau_p * math.log1p(-q)


@kernel
def begin_eddy(k, state, u_mean, model):
    """Eddy k, born at ``state`` (x, y, z, v, ...) where the mean flow is ``u_mean`` [m/s]: writes its fluctuation
    into ``model`` and returns its life T_k [s]."""
    key = int(model[M_EDDY_KEY])
    n0, n1, n2 = eddy_normals(key, k)
    su, sv, sw = intensities(state[1], model)
    up = su * n0
    vp = sv * n1
    wp = sw * n2
    model[M_TURB_U] = up
    model[M_TURB_V] = vp
    model[M_TURB_W] = wp
    size, life = eddy_scales(state[1], model)
    # the crossing at the velocity relative to the mean flow: an eddy's life does not depend on its own
    # fluctuation, so that a point at rest samples the fluctuations without bias (its time average is the log law)
    cross = crossing_time(size, u_mean - state[3], -state[4], -state[5], model)
    return min(life, cross)
