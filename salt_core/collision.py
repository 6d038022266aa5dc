"""Collision resolution: the hard-sphere impulse of the saltating sphere against fixed bed spheres (docs/model.md §4).

This module is the *physics* of a collision (the impulse law). Detection (which bed spheres touch, and when) is
geometry and lives elsewhere. All kernels take plain floats and numpy arrays in SI units, are compiled with numba
where it is installed (:func:`salt_core._jit.kernel`) and run unchanged as plain Python otherwise
(``NUMBA_DISABLE_JIT=1`` or no numba). They can be called from inside other njit code.

Conventions
-----------
``n``
    unit normal from the bed-sphere centre to the particle centre (points *out of* the bed sphere).
``a = d_s/2``
    particle radius. The contact point on the particle is at ``r = -a n`` from its centre.
``u_c = v + w x r = v - a w x n``
    velocity of the particle's material point at the contact; ``u_c . n < 0`` when approaching.
    Since ``(w x n) . n = 0`` the normal part equals the centre's normal velocity, ``u_c . n = v . n``.
``u_n = (u_c . n) n``, ``u_t = u_c - u_n``
    normal and tangential parts of the contact velocity.
``I = (2/5) m a^2``
    solid sphere. The bed spheres are fixed (infinite mass); no other force acts during the impulse.

Derivation of the single-contact law (and of the sign of the spin update)
-------------------------------------------------------------------------
An impulse ``J`` applied at ``r = -a n`` gives ``dv = J/m`` and ``dw = r x J / I = -a n x J / I``. The contact
velocity changes by

    du_c = J/m + dw x r = J/m + (a^2/I) (n x J) x n = J_n/m + (7/2) J_t/m,

using ``(n x J) x n = J - (J.n) n = J_t`` and ``a^2/I = 5/(2m)``: normal and tangential parts are decoupled, with
effective masses ``m`` and ``(2/7) m``. Walton's law prescribes ``u_n' = -e u_n`` and ``u_t' = -beta u_t``, hence

    J_n = -(1+e) m u_n,   J_t = -(2/7)(1+beta) m u_t,
    v'  = v - (1+e) u_n - (2/7)(1+beta) u_t,
    w'  = w - a n x J_t / I = w + (5/(7a)) (1+beta) n x u_t.

This is the sign of docs/model.md §4 (it agrees with the derivation for its ``n`` and ``r = -a n``). Coulomb's bound
``|J_t| <= mu |J_n|`` is reached when ``(2/7)(1+beta)|u_t| = mu (1+e)|u_n|``, which gives the sliding value
``beta = -1 + (7/2) mu (1+e) |u_n|/|u_t|``; Walton's ``beta = min(beta0, that)`` is "stick with ``beta0`` unless
that needs more than Coulomb allows".

What the single-contact rule conserves
--------------------------------------
* **Angular momentum about the contact point**, ``L_c = m (a n) x v + I w``, exactly, in every regime and for every
  ``(e, mu, beta)``: the impulse acts at that point, ``dL_c = a n x J - a n x J = 0``. (About the bed-sphere centre it
  is conserved only when ``J_t = 0``.) With ``beta = 0`` this and ``u_t' = 0`` give the classic rolling result
  ``v_t' = (5/7) v_t`` for a non-spinning sphere.
* **Kinetic energy** changes by exactly ``dE = -(1/2) m (1-e^2)|u_n|^2 - (1/7) m (1-beta^2)|u_t|^2``, so it never
  increases for ``e in [0, 1]``, ``mu >= 0``, ``beta0 in [-1, 1]`` (then ``beta in [-1, 1]``); ``e = 1, mu = 0``
  (``beta = -1``) conserves it, as does ``e = 1`` with a sticking ``beta0 = +-1``. ``beta0 > 1`` would create energy.
* Linear momentum is not conserved (the fixed bed absorbs ``-J``).

Transition angle
----------------
For a particle whose contact point approaches at angle ``theta`` from the inward normal ``-n``
(``tan theta = |u_t|/|u_n|``; for a non-spinning particle this is the angle of incidence of ``v`` measured from the
normal, *not* from the bed surface or the horizontal), the impact slides iff
``tan theta > 7 mu (1+e) / (2 (1+beta0))`` (:func:`transition_angle`). ``beta`` is continuous across it.

Several simultaneous contacts (:func:`resolve_contacts`)
--------------------------------------------------------
Unknowns: per contact ``i`` a normal impulse ``P_i >= 0`` along ``n_i`` and a tangential impulse ``T_i``
perpendicular to ``n_i``, all acting together on the one particle: ``dv = sum J_i/m``,
``dw = sum r_i x J_i / I``. Per-contact Walton targets, with ``u^-`` the incoming and ``u^+`` the outgoing contact
velocity:

* normal (Newton-type, complementary): ``u^+_n,i >= b_i := -e min(u^-_n,i, 0)``, ``P_i >= 0``,
  ``P_i (u^+_n,i - b_i) = 0``. A contact that is separating on arrival gets target 0: it may only be held off;
* tangential: ``u^+_t,i = -beta0 u^-_t,i`` if ``|T_i| < mu P_i`` (Coulomb's cone, the same ``mu`` as for one
  contact: for ``k = 1`` the cone ``|T| <= mu P`` *is* Walton's sliding branch), otherwise ``|T_i| = mu P_i`` with
  ``T_i`` opposed to ``u^+_t,i + beta0 u^-_t,i`` (maximal dissipation).

It is solved by projected Gauss-Seidel on the accumulated impulses (per unit mass): each sweep visits the contacts
in order, computes the impulse that would meet contact ``i``'s targets from the current particle state (its diagonal
block is ``1`` normal, ``7/2`` tangential, decoupled), clamps ``P_i >= 0``, projects ``T_i`` on the disc of radius
``mu P_i``, and applies the *change* to the shared ``v, w`` at once, so every contact sees the others. It stops when
the net impulse of a sweep (the change of ``v`` and of ``a w``) is below ``tol * (|v| + a|w|)`` and so is, at every
contact, the impulse change one more projected step would make (the natural residual of the complementarity
problem: it measures normal and tangential targets, the sign of ``P_i`` and the cone at once). When two contacts can
push against each other through the particle inside both friction cones (a sphere wedged between two with ``mu``
above the tangent of the half wedge angle) the state converges while the impulses grow without bound: no solution
of the targets exists, the residual stays large and the call ends unconverged after ``max_iter`` sweeps.

What it guarantees and assumes:

* ``k = 1``: exactly Walton's law (two sweeps, differences at rounding level).
* The fixed point of the sweeps is the solution of the complementarity problem, whatever the order of the contacts.
  When that solution is unique (frictionless with linearly independent normals; the symmetric 2-sphere pocket with
  friction and vertical incidence, as one shows by checking the sign cases; the 3-sphere pocket is checked
  numerically) the result does not depend on the order, and a configuration symmetric under a rotation or
  reflection that permutes the contacts gives a symmetric result: a vertical drop into a symmetric pocket rebounds
  vertically with ``v' = e v`` and no spin (the normal targets fix ``v'`` once they span the motion; friction then
  only sets the impulses, and requires ``cos(tilt) > mu sin(tilt)``, else the pocket is friction-locked).
* No contact is left approaching: ``u^+_n,i >= -tol * (|v| + a|w|)`` at every contact passed in.
* Energy: with all contacts approaching and ``mu = 0`` it changes by ``(1/2)(1-e) sum P_i u^-_n,i <= 0``, i.e. it is
  conserved for ``e = 1`` (to the iteration tolerance). Friction coupled between contacts, or a contact separating on
  arrival that is pushed into its sphere by the others, can make the Newton-type targets *create* energy (Newton's
  law is not energy-consistent for simultaneous contacts). A safeguard therefore runs after the sweeps when the
  energy would increase: the result is moved along the segment from the Walton-Newton solution towards the
  frictionless perfectly plastic solution ``v_c`` (the projection of ``v`` on the cone ``{v . n_i >= 0}``, computed
  exactly by enumerating active sets; spin unchanged; energy ``E_c <= E^-``) until the energy is
  ``E_c + e^2 (E^- - E_c)`` (what the frictionless Poisson rule ``v_c + e (v_c - v)`` gives: ``E^-`` for ``e = 1``,
  ``E_c`` for ``e = 0``). Every point of that segment is an admissible impulse (``P_i >= 0``, inside the Coulomb
  cone) and leaves no contact approaching, because both ends are and do. The return flag says when it mattered.
  (For random bed-like sets of 2-3 contacts with the default parameters this happened in 0.1-0.6 % of the cases,
  all of them with a contact separating on arrival.) Pass all touching spheres, not only the approaching ones: a
  separating sphere left out could be pushed into.
* When the sweeps do not converge within ``max_iter`` (no solution: a friction-locked wedge, or a Newton target
  that no velocity can meet, e.g. a particle enclosed by its contacts; or very ill-conditioned normals, nearly
  parallel or opposite), the iterate depends on the sweep order and is discarded: the result is ``v_c`` with the
  spin unchanged (perfectly plastic, frictionless), which is order-independent, dissipative and non-penetrating.
* Energy therefore never increases (beyond rounding), in every case.
* Assumed: all ``k`` contacts are simultaneous (the caller decides which spheres touch within its tolerance), the bed
  spheres are fixed, one ``(e, mu, beta0)`` for all contacts, normals are unit vectors, and no finite force (gravity,
  drag) contributes during the impulse.
* Linear momentum is not conserved (the bed absorbs it), nor, for ``k >= 2``, is angular momentum about any one
  point: there is no common point of application.
"""

import math

import numpy as np

from salt_core._jit import kernel

__all__ = [
    "walton_single",
    "resolve_contacts",
    "kinetic_energy",
    "wet_restitution",
    "impact_stokes",
    "transition_angle",
    "REGIME_SEPARATING",
    "REGIME_STICKING",
    "REGIME_SLIDING",
    "CONVERGED",
    "NOT_CONVERGED",
    "ENERGY_CAPPED",
]

# Regime codes returned by walton_single.
REGIME_SEPARATING = -1  #: ``u_c . n >= 0``: no impulse, input returned unchanged
REGIME_STICKING = 0  #: ``beta = beta0`` (Coulomb bound not reached)
REGIME_SLIDING = 1  #: ``beta < beta0``: the tangential impulse is at the Coulomb bound

# Flags returned by resolve_contacts.
NOT_CONVERGED = 0  #: the sweeps hit ``max_iter``; the perfectly plastic frictionless result is returned
CONVERGED = 1  #: converged to ``tol``; the Walton-Newton solution is returned
ENERGY_CAPPED = 2  #: converged, but that solution gains energy beyond its residuals; the safeguard set the result

_TWO_SEVENTHS = 2.0 / 7.0
_EPS = 2.220446049250313e-16


@kernel
def _norm3(x, y, z):
    """|(x, y, z)|, scaled so that a tiny vector's squares do not underflow to a zero norm."""
    m = max(abs(x), abs(y), abs(z))
    if m == 0.0 or not math.isfinite(m):
        return m
    x /= m
    y /= m
    z /= m
    return m * math.sqrt(x * x + y * y + z * z)


@kernel
def walton_single(vx, vy, vz, wx, wy, wz, nx, ny, nz, a, e, mu, beta0):
    """Walton's three-parameter impulse of a solid sphere against one fixed sphere.

    Parameters
    ----------
    vx, vy, vz : float
        Particle centre velocity before the impact [m/s].
    wx, wy, wz : float
        Particle angular velocity before the impact [rad/s].
    nx, ny, nz : float
        Unit normal from the bed-sphere centre to the particle centre [-].
    a : float
        Particle radius ``d_s/2`` [m].
    e : float
        Normal restitution coefficient, in [0, 1] [-].
    mu : float
        Coulomb friction coefficient, >= 0 [-].
    beta0 : float
        Tangential restitution of a sticking impact, in [-1, 1] [-] (0: the contact point stops; -1: no friction).

    Returns
    -------
    vx, vy, vz, wx, wy, wz : float
        Velocity [m/s] and angular velocity [rad/s] after the impact.
    regime : int
        ``REGIME_STICKING`` (0, ``beta = beta0``), ``REGIME_SLIDING`` (1, Coulomb bound), or
        ``REGIME_SEPARATING`` (-1, ``u_c . n >= 0``: nothing happens and the input is returned).

    Notes
    -----
    ``u_c = v - a w x n``, ``v' = v - (1+e) u_n - (2/7)(1+beta) u_t``, ``w' = w + (5/(7a))(1+beta) n x u_t``,
    ``beta = min(beta0, -1 + (7/2) mu (1+e)|u_n|/|u_t|)`` (``beta0`` when ``u_t = 0``).

    Conserves the angular momentum about the contact point exactly; the kinetic energy changes by
    ``-(m/2)(1-e^2)|u_n|^2 - (m/7)(1-beta^2)|u_t|^2`` (never positive for the stated ranges; zero for
    ``e = 1, mu = 0``). See the module docstring for the derivation.
    """
    vx = float(vx)
    vy = float(vy)
    vz = float(vz)
    wx = float(wx)
    wy = float(wy)
    wz = float(wz)
    # contact-point velocity u_c = v - a w x n
    cx = vx - a * (wy * nz - wz * ny)
    cy = vy - a * (wz * nx - wx * nz)
    cz = vz - a * (wx * ny - wy * nx)
    un = cx * nx + cy * ny + cz * nz
    if un >= 0.0:
        return vx, vy, vz, wx, wy, wz, REGIME_SEPARATING
    tx = cx - un * nx
    ty = cy - un * ny
    tz = cz - un * nz
    ut = _norm3(tx, ty, tz)
    beta = beta0
    regime = REGIME_STICKING
    if ut > 0.0:
        beta_slide = -1.0 + 3.5 * mu * (1.0 + e) * (-un) / ut
        if beta_slide < beta0:
            beta = beta_slide
            regime = REGIME_SLIDING
    fn = (1.0 + e) * un
    ft = _TWO_SEVENTHS * (1.0 + beta)
    fw = 5.0 * (1.0 + beta) / (7.0 * a)
    return (
        vx - fn * nx - ft * tx,
        vy - fn * ny - ft * ty,
        vz - fn * nz - ft * tz,
        wx + fw * (ny * tz - nz * ty),
        wy + fw * (nz * tx - nx * tz),
        wz + fw * (nx * ty - ny * tx),
        regime,
    )


@kernel
def kinetic_energy(v, w, m, a):
    """Kinetic energy of a solid sphere, translation plus spin.

    Parameters
    ----------
    v : ndarray, shape (3,)
        Centre velocity [m/s].
    w : ndarray, shape (3,)
        Angular velocity [rad/s].
    m : float
        Mass [kg].
    a : float
        Radius [m]; ``I = (2/5) m a^2``.

    Returns
    -------
    float
        ``m |v|^2 / 2 + I |w|^2 / 2`` [J].
    """
    v2 = v[0] * v[0] + v[1] * v[1] + v[2] * v[2]
    w2 = w[0] * w[0] + w[1] * w[1] + w[2] * w[2]
    return 0.5 * m * (v2 + 0.4 * a * a * w2)


@kernel
def impact_stokes(rho_s, un_abs, d_s, mu_f):
    """Impact Stokes number ``St = rho_s |u_n| d_s / (9 mu_f)``.

    Parameters
    ----------
    rho_s : float
        Particle density [kg/m^3].
    un_abs : float
        Magnitude of the normal approach velocity [m/s].
    d_s : float
        Particle diameter [m].
    mu_f : float
        Dynamic viscosity of the fluid [Pa s].

    Returns
    -------
    float
        St [-].
    """
    return rho_s * un_abs * d_s / (9.0 * mu_f)


@kernel
def wet_restitution(e_dry, st):
    """Restitution of an impact in a viscous fluid, ``e = e_dry exp(-35/St)`` (Legendre et al. 2006 form,
    docs/model.md §4).

    Parameters
    ----------
    e_dry : float
        Dry restitution coefficient [-].
    st : float
        Impact Stokes number, :func:`impact_stokes` [-].

    Returns
    -------
    float
        Wet restitution [-]: 0 for ``St <= 0`` (the limit St -> 0), ``e_dry`` as St -> inf.
    """
    if st <= 0.0:
        return 0.0
    return e_dry * math.exp(-35.0 / st)



@kernel
def _project_on_cone(vx, vy, vz, normals, k):
    """Euclidean projection of ``v`` on the polyhedral cone ``{x : n_i . x >= 0, i < k}`` in R^3 (exact).

    The projection lies in the relative interior of a face whose span is ``{x : n_i . x = 0, i in A}`` for an active
    set ``A`` of at most 3 normals, so it is the nearest to ``v`` of the feasible candidates: ``v``, its projections
    on each plane ``n_i . x = 0``, on each line ``n_i x n_j``, and 0. This is the perfectly plastic frictionless
    impact (energy never increases: a projection on a convex cone through 0 is non-expansive).
    """
    slack = 1e-14 * math.sqrt(vx * vx + vy * vy + vz * vz)
    if _feasible(vx, vy, vz, normals, k, slack):
        return vx, vy, vz
    bx = 0.0
    by = 0.0
    bz = 0.0
    best = vx * vx + vy * vy + vz * vz
    for i in range(k):
        nx = normals[i, 0]
        ny = normals[i, 1]
        nz = normals[i, 2]
        d = vx * nx + vy * ny + vz * nz
        xx = vx - d * nx
        xy = vy - d * ny
        xz = vz - d * nz
        dist = d * d
        if dist < best and _feasible(xx, xy, xz, normals, k, slack):
            best = dist
            bx = xx
            by = xy
            bz = xz
        for j in range(i + 1, k):
            mx = normals[j, 0]
            my = normals[j, 1]
            mz = normals[j, 2]
            cx = ny * mz - nz * my
            cy = nz * mx - nx * mz
            cz = nx * my - ny * mx
            cc = cx * cx + cy * cy + cz * cz
            if cc < 1e-20:
                continue
            f = (vx * cx + vy * cy + vz * cz) / cc
            xx = f * cx
            xy = f * cy
            xz = f * cz
            dist = (vx - xx) ** 2 + (vy - xy) ** 2 + (vz - xz) ** 2
            if dist < best and _feasible(xx, xy, xz, normals, k, slack):
                best = dist
                bx = xx
                by = xy
                bz = xz
    return bx, by, bz


@kernel
def _feasible(xx, xy, xz, normals, k, slack):
    """True when ``n_i . x >= -slack`` for all ``i < k``."""
    for i in range(k):
        if xx * normals[i, 0] + xy * normals[i, 1] + xz * normals[i, 2] < -slack:
            return False
    return True


@kernel(inline=True)
def _contact_point_velocity(vx, vy, vz, wx, wy, wz, nx, ny, nz, a):
    """Velocity (x, y, z) of the contact point at -a n, u_c = v - a w x n [m/s], and its normal part u_n."""
    cx = vx - a * (wy * nz - wz * ny)
    cy = vy - a * (wz * nx - wx * nz)
    cz = vz - a * (wx * ny - wy * nx)
    return cx, cy, cz, cx * nx + cy * ny + cz * nz


@kernel(inline=True)
def _within_cone(jx, jy, jz, cap):
    """A tangential impulse (jx, jy, jz) scaled back onto the friction cone |J| <= cap."""
    jabs = math.sqrt(jx * jx + jy * jy + jz * jz)
    if jabs > cap or cap <= 0.0:  # (cap test: jabs may underflow to 0 for a denormal j)
        f = cap / jabs if jabs > cap else 0.0
        jx *= f
        jy *= f
        jz *= f
    return jx, jy, jz


@kernel
def _sweep(normals, k, a, mu, work, vx, vy, vz, wx, wy, wz):
    """One projected Gauss-Seidel sweep over the ``k`` contacts: each contact's normal impulse (W_nn = 1 per unit
    mass) and tangential impulse (W_tt = 7/2, capped by friction) toward its targets; the new (v, w)."""
    c_rot = 2.5 / a  # a / (I/m) = a / (0.4 a^2)
    for i in range(k):
        nx = normals[i, 0]
        ny = normals[i, 1]
        nz = normals[i, 2]
        cx, cy, cz, un = _contact_point_velocity(vx, vy, vz, wx, wy, wz, nx, ny, nz, a)
        p_old = work[i, 0]
        p_new = p_old + (work[i, 4] - un)
        if p_new < 0.0:
            p_new = 0.0
        dp = p_new - p_old
        work[i, 0] = p_new
        vx += dp * nx
        vy += dp * ny
        vz += dp * nz
        # tangential: dp changed u_c only along n
        tx = cx - un * nx
        ty = cy - un * ny
        tz = cz - un * nz
        jx, jy, jz = _within_cone(work[i, 1] + _TWO_SEVENTHS * (work[i, 5] - tx),
                                  work[i, 2] + _TWO_SEVENTHS * (work[i, 6] - ty),
                                  work[i, 3] + _TWO_SEVENTHS * (work[i, 7] - tz), mu * p_new)
        dx = jx - work[i, 1]
        dy = jy - work[i, 2]
        dz = jz - work[i, 3]
        work[i, 1] = jx
        work[i, 2] = jy
        work[i, 3] = jz
        vx += dx
        vy += dy
        vz += dz
        # dw = r x dJ / (I/m) = -(5/(2a)) n x dJ
        wx -= c_rot * (ny * dz - nz * dy)
        wy -= c_rot * (nz * dx - nx * dz)
        wz -= c_rot * (nx * dy - ny * dx)
    return vx, vy, vz, wx, wy, wz


@kernel
def _worst_residual(normals, k, a, mu, work, vx, vy, vz, wx, wy, wz):
    """The largest impulse change one more projected step would make at any contact (the natural residual)."""
    worst = 0.0
    for i in range(k):
        nx = normals[i, 0]
        ny = normals[i, 1]
        nz = normals[i, 2]
        cx, cy, cz, un = _contact_point_velocity(vx, vy, vz, wx, wy, wz, nx, ny, nz, a)
        p_try = work[i, 0] + (work[i, 4] - un)
        if p_try < 0.0:
            p_try = 0.0
        res = abs(p_try - work[i, 0])
        jx, jy, jz = _within_cone(work[i, 1] + _TWO_SEVENTHS * (work[i, 5] - (cx - un * nx)),
                                  work[i, 2] + _TWO_SEVENTHS * (work[i, 6] - (cy - un * ny)),
                                  work[i, 3] + _TWO_SEVENTHS * (work[i, 7] - (cz - un * nz)), mu * p_try)
        res_t = math.sqrt((jx - work[i, 1]) ** 2 + (jy - work[i, 2]) ** 2 + (jz - work[i, 3]) ** 2)
        if res_t > res:
            res = res_t
        if res > worst:
            worst = res
    return worst


@kernel
def _toward_walton(px, py, pz, vx, vy, vz, wx, wy, wz, w0x, w0y, w0z, a, e, e_in):
    """The largest s in [0, 1] on q(s) = q_c + s (q_N - q_c), from the plastic projection q_c = (p, w0) toward the
    Walton-Newton solution q_N = (v, w), with energy <= E_c + e^2 (E^- - E_c) (and never above E^- = ``e_in``)."""
    s = 0.0
    e_c = 0.5 * (px * px + py * py + pz * pz + 0.4 * a * a * (w0x * w0x + w0y * w0y + w0z * w0z))
    e_target = e_c + e * e * (e_in - e_c)
    if e_target > e_in:
        e_target = e_in
    dvx = vx - px
    dvy = vy - py
    dvz = vz - pz
    dwx = wx - w0x
    dwy = wy - w0y
    dwz = wz - w0z
    qa = 0.5 * (dvx * dvx + dvy * dvy + dvz * dvz + 0.4 * a * a * (dwx * dwx + dwy * dwy + dwz * dwz))
    qb = px * dvx + py * dvy + pz * dvz + 0.4 * a * a * (w0x * dwx + w0y * dwy + w0z * dwz)
    gap = e_target - e_c
    if gap > 0.0 and qa > 0.0:
        root = math.sqrt(qb * qb + 4.0 * qa * gap)
        if qb > 0.0:
            s = 2.0 * gap / (qb + root)
        else:
            s = (root - qb) / (2.0 * qa)
        if s > 1.0:
            s = 1.0
    return s


@kernel
def impact_restitution(e_dry, wet, v, normals, k, rho_s, d_s, mu_f):
    """The normal restitution of an impact at velocity ``v`` [m/s] on the ``k`` contacts ``normals[:k]``: ``e_dry``,
    or with ``wet`` its wet value at the Stokes number of the fastest normal approach (:func:`wet_restitution`).
    The one place where dry or wet is chosen."""
    if not wet:
        return e_dry
    un = 0.0
    for p in range(k):
        un = max(un, -(v[0] * normals[p, 0] + v[1] * normals[p, 1] + v[2] * normals[p, 2]))
    return wet_restitution(e_dry, impact_stokes(rho_s, un, d_s, mu_f))


@kernel(allocates=True)
def resolve_contacts(v, w, normals, k, a, e, mu, beta0, tol, max_iter, out_v, out_w):
    """:func:`resolve_contacts_into` with a work array of its own (shape (k, 8)); the same arguments and results."""
    return resolve_contacts_into(v, w, normals, k, a, e, mu, beta0, tol, max_iter, out_v, out_w,
                                 np.empty((max(k, 1), 8)))


@kernel
def resolve_contacts_into(v, w, normals, k, a, e, mu, beta0, tol, max_iter, out_v, out_w, work):
    """Resolve ``k`` simultaneous contacts with fixed spheres together (multi-contact Walton law).

    Parameters
    ----------
    v : ndarray, shape (3,)
        Centre velocity before the impact [m/s].
    w : ndarray, shape (3,)
        Angular velocity before the impact [rad/s].
    normals : ndarray, shape (K, 3), K >= k
        Rows ``0..k-1``: unit normals, each from a touching bed-sphere centre to the particle centre [-].
    k : int
        Number of contacts.
    a : float
        Particle radius ``d_s/2`` [m].
    e, mu, beta0 : float
        Walton's parameters, as in :func:`walton_single` [-].
    tol : float
        Relative tolerance [-]. Converged when the net impulse of a sweep (the particle's velocity change plus
        ``a`` times its spin change) and the impulse change one more step would make at each contact are below
        ``tol * (|v| + a|w|)`` (impulses per unit mass, relative to the incoming momentum). ``1e-12`` is sound.
    max_iter : int
        Maximum number of Gauss-Seidel sweeps.
    out_v, out_w : ndarray, shape (3,)
        Receive the velocity [m/s] and angular velocity [rad/s] after the impact. They may be ``v`` and ``w``
        themselves (the inputs are read first).

    Returns
    -------
    iterations : int
        Sweeps done (``k = 1``: 2; nothing approaching: 1; ``k = 0``: 0).
    flag : int
        ``CONVERGED`` (1), ``NOT_CONVERGED`` (0, ``max_iter`` reached: the perfectly plastic frictionless result
        ``v_c`` is returned, spin unchanged; see the module docstring), or ``ENERGY_CAPPED`` (2, converged, but the
        Walton-Newton solution gains more energy than its residuals explain, so the safeguard set the result).
        Gains at the level of the residuals are removed too, without changing the flag from 1.

    work : ndarray, shape (K, 8), K >= k
        Scratch (impulses and targets per contact); :func:`resolve_contacts` allocates it.

    Notes
    -----
    Formulation, guarantees and assumptions: module docstring, "Several simultaneous contacts".
    """
    v0x = v[0] * 1.0
    v0y = v[1] * 1.0
    v0z = v[2] * 1.0
    w0x = w[0] * 1.0
    w0y = w[1] * 1.0
    w0z = w[2] * 1.0
    out_v[0] = v0x
    out_v[1] = v0y
    out_v[2] = v0z
    out_w[0] = w0x
    out_w[1] = w0y
    out_w[2] = w0z
    scale = math.sqrt(v0x * v0x + v0y * v0y + v0z * v0z) + a * math.sqrt(w0x * w0x + w0y * w0y + w0z * w0z)
    if k <= 0 or scale == 0.0:
        return 0, CONVERGED
    atol = tol * scale
    # work columns: 0 P, 1-3 T, 4 normal target b, 5-7 tangential target
    for i in range(k):
        for j in range(4):
            work[i, j] = 0.0
        nx = normals[i, 0]
        ny = normals[i, 1]
        nz = normals[i, 2]
        cx, cy, cz, un = _contact_point_velocity(v0x, v0y, v0z, w0x, w0y, w0z, nx, ny, nz, a)
        work[i, 4] = -e * un if un < 0.0 else 0.0
        work[i, 5] = -beta0 * (cx - un * nx)
        work[i, 6] = -beta0 * (cy - un * ny)
        work[i, 7] = -beta0 * (cz - un * nz)

    vx = v0x
    vy = v0y
    vz = v0z
    wx = w0x
    wy = w0y
    wz = w0z
    iterations = 0
    converged = False
    while iterations < max_iter:
        iterations += 1
        sx = vx
        sy = vy
        sz = vz
        swx = wx
        swy = wy
        swz = wz
        vx, vy, vz, wx, wy, wz = _sweep(normals, k, a, mu, work, vx, vy, vz, wx, wy, wz)
        # Cheap gate: the net impulse of the sweep (the particle's state change, spin as a contact-point velocity).
        change = math.sqrt((vx - sx) ** 2 + (vy - sy) ** 2 + (vz - sz) ** 2) + a * math.sqrt(
            (wx - swx) ** 2 + (wy - swy) ** 2 + (wz - swz) ** 2
        )
        # Then the test proper: the impulse change one more projected step would make at each contact (the natural
        # residual) must be below atol everywhere. In a friction-locked squeeze the state is stationary but this
        # stays large: no solution of the targets exists.
        if change <= atol and _worst_residual(normals, k, a, mu, work, vx, vy, vz, wx, wy, wz) <= atol:
            converged = True
            break

    e_in = 0.5 * (v0x * v0x + v0y * v0y + v0z * v0z + 0.4 * a * a * (w0x * w0x + w0y * w0y + w0z * w0z))
    e_out = 0.5 * (vx * vx + vy * vy + vz * vz + 0.4 * a * a * (wx * wx + wy * wy + wz * wz))
    flag = CONVERGED
    if converged and e_out <= e_in * (1.0 + 8.0 * _EPS):
        out_v[0] = vx
        out_v[1] = vy
        out_v[2] = vz
        out_w[0] = wx
        out_w[1] = wy
        out_w[2] = wz
        return iterations, flag
    if not converged:
        flag = NOT_CONVERGED
    else:
        # a gain larger than what the residuals (<= atol at each impulse) can explain is a property of the targets
        explained = 8.0 * _EPS * e_in
        for i in range(k):
            explained += atol * (work[i, 0] + math.sqrt(work[i, 1] ** 2 + work[i, 2] ** 2 + work[i, 3] ** 2))
        if e_out - e_in > explained:
            flag = ENERGY_CAPPED

    # --- safeguard: frictionless perfectly plastic solution (projection of v on {v . n_i >= 0}), spin unchanged
    px, py, pz = _project_on_cone(v0x, v0y, v0z, normals, k)
    s = 0.0
    if converged:
        s = _toward_walton(px, py, pz, vx, vy, vz, wx, wy, wz, w0x, w0y, w0z, a, e, e_in)
    # not converged: no (or no timely) solution of the targets, and the iterate depends on the sweep order: v_c
    out_v[0] = px + s * (vx - px)
    out_v[1] = py + s * (vy - py)
    out_v[2] = pz + s * (vz - pz)
    out_w[0] = w0x + s * (wx - w0x)
    out_w[1] = w0y + s * (wy - w0y)
    out_w[2] = w0z + s * (wz - w0z)
    return iterations, flag


def transition_angle(e, mu, beta0):
    """Angle of incidence at which a single Walton impact turns from sticking to sliding.

    Parameters
    ----------
    e : float
        Normal restitution, in [0, 1] [-].
    mu : float
        Coulomb friction coefficient, >= 0 [-].
    beta0 : float
        Tangential restitution of a sticking impact, in [-1, 1] [-].

    Returns
    -------
    float
        ``theta_c`` [rad], ``tan theta_c = 7 mu (1+e) / (2 (1+beta0))`` (``pi/2`` for ``beta0 = -1``: never slides).
        ``theta`` is the angle between the incoming contact-point velocity ``u_c`` and the inward normal ``-n``,
        ``tan theta = |u_t|/|u_n|``; for a non-spinning particle, the angle of incidence of its velocity measured
        from the normal (not from the bed surface). ``theta < theta_c``: sticking (``beta = beta0``);
        ``theta > theta_c``: sliding.

    Raises
    ------
    ValueError
        If a parameter is outside its range; the message names it and shows the value.

    Examples
    --------
    >>> round(math.degrees(transition_angle(0.65, 0.1, 0.0)), 3)
    30.006
    """
    e = float(e)
    mu = float(mu)
    beta0 = float(beta0)
    if not 0.0 <= e <= 1.0:
        raise ValueError(f"`e` (normal restitution) must be in [0, 1] (got {e!r})")
    if not (mu >= 0.0 and math.isfinite(mu)):
        raise ValueError(f"`mu` (Coulomb friction coefficient) must be finite and >= 0 (got {mu!r})")
    if not -1.0 <= beta0 <= 1.0:
        raise ValueError(f"`beta0` (tangential restitution) must be in [-1, 1] (got {beta0!r})")
    return math.atan2(7.0 * mu * (1.0 + e), 2.0 * (1.0 + beta0))
