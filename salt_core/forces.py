"""Fluid force and torque laws on a sphere: drag, shear lift, Magnus lift and spin torque.

Every law is a kernel (see :mod:`salt_core._jit`): scalar floats in, a float or a tuple of floats out, vectors as
separate components, no Python objects and no exceptions, so it runs compiled inside the saltation loop and as plain
Python in YADE's interpreter (which imposes exactly these forces on its DEM sphere). SI units throughout.

Notation (docs/model.md §3): d sphere diameter, A = π d²/4, V = π d³/6, u fluid velocity at the sphere centre, v sphere
velocity, u_r = u − v (fluid relative to sphere), Re = |u_r| d/ν, Ω_r = ω − ½∇×u (spin relative to the fluid's own
rotation), Re_ω = |Ω_r| (d/2)²/ν.

Drag laws are chosen by integer code (a float code works too, as carried in the packed model vector):

========================= ==== =================================================================================
name                      code C_D(Re)
========================= ==== =================================================================================
``"schiller-naumann"``    0    24/Re (1 + 0.15 Re^0.687) for Re <= 1000, 0.44 above (default)
``"yen"``                 1    24/Re (1 + 0.15 √Re + 0.017 Re) − 0.208/(1 + 10⁴ Re^−0.5)
``"yade-hydro"``          2    0.44 + 24.4/Re, YADE's HydroForceEngine
========================= ==== =================================================================================

An unknown code gives NaN (kernels raise nothing; the params module validates the choice).
"""

import math

from salt_core._jit import kernel

DRAG_SCHILLER_NAUMANN = 0
DRAG_YEN = 1
DRAG_YADE_HYDRO = 2
#: Drag-law names accepted by the Python helpers and the params module, with their kernel codes.
DRAG_LAWS = {"schiller-naumann": DRAG_SCHILLER_NAUMANN, "yen": DRAG_YEN, "yade-hydro": DRAG_YADE_HYDRO}
#: The two branches of the Schiller–Naumann law, each continued across Re = 1000 (codes for the kernels only, not
#: user choices): the saltation loop integrates each step with the branch of the side of the jump it started on,
#: and switches at the located crossing, so that no step has stages on both sides of the discontinuity.
DRAG_SN_BELOW = 3   # 24/Re (1 + 0.15 Re^0.687) at every Re
DRAG_SN_ABOVE = 4   # the Newton 0.44 at every Re

#: Re_ω at which the Stokes rotlet 16π/Re_ω and the Dennis et al. law 6.45/√Re_ω + 32.1/Re_ω cross:
#: 16π/Re = 6.45/√Re + 32.1/Re  <=>  √Re = (16π − 32.1)/6.45, Re_ω ≈ 7.93.
SPIN_RE_CROSSING = ((16.0 * math.pi - 32.1) / 6.45) ** 2


#: Particle Reynolds number where the Schiller–Naumann law joins the Newton plateau; the drag jumps there by 0.4 %
NEWTON_RE = 1000.0


# ---- the breaks of the laws: the loop reads these and names no law ------------------------------------------
@kernel
def drag_jump_reynolds(law):
    """Particle Reynolds number [-] at which drag law ``law`` (or one of its branches) jumps, or 0.0 if it is
    continuous. The saltation loop switches the law's branch where Re crosses it (:mod:`salt_core.events`)."""
    if law == DRAG_SCHILLER_NAUMANN or law == DRAG_SN_BELOW or law == DRAG_SN_ABOVE:
        return NEWTON_RE
    return 0.0


@kernel
def drag_branch(law, above):
    """Code of the branch of drag law ``law`` on one side of its jump (``above``: Re above it), continued across the
    jump, so that a step can integrate one side's law on both sides; the law itself if it has no jump."""
    if law == DRAG_SCHILLER_NAUMANN or law == DRAG_SN_BELOW or law == DRAG_SN_ABOVE:
        return DRAG_SN_ABOVE if above else DRAG_SN_BELOW
    return law


@kernel
def drag_coefficient_re(re, law):
    """Product C_D·Re of a drag law, finite down to Re = 0.

    Drag is computed from this product, F = (π/8) ρ_f ν d (C_D Re) u_r, so that no Reynolds number is ever divided
    by: the force is regular (Stokes) as |u_r| -> 0.

    Parameters
    ----------
    re : float
        Particle Reynolds number |u_r| d/ν [-], >= 0.
    law : int or float
        Drag-law code, see the module docstring.

    Returns
    -------
    float
        C_D·Re [-]; 24 at Re = 0 for Schiller–Naumann and Yen, 24.4 for the YADE law; NaN for an unknown code.
    """
    if law == DRAG_SCHILLER_NAUMANN:
        # Newton plateau above Re = 1000 (C_D jumps there from 0.4384 to 0.44, the usual form of the law)
        law = DRAG_SN_ABOVE if re > NEWTON_RE else DRAG_SN_BELOW
    if law == DRAG_SN_BELOW:
        return 24.0 * (1.0 + 0.15 * re**0.687)
    if law == DRAG_SN_ABOVE:
        return 0.44 * re
    if law == DRAG_YEN:
        # 0.208/(1 + 1e4 Re^-0.5) * Re written as 0.208 Re^1.5/(Re^0.5 + 1e4): no division by sqrt(0)
        s = math.sqrt(re)
        return 24.0 * (1.0 + 0.15 * s + 0.017 * re) - 0.208 * re * s / (s + 1.0e4)
    if law == DRAG_YADE_HYDRO:
        return 0.44 * re + 24.4
    return math.nan


@kernel
def drag_coefficient(re, law):
    """Drag coefficient C_D(Re) of a sphere.

    Parameters
    ----------
    re : float
        Particle Reynolds number |u_r| d/ν [-].
    law : int or float
        Drag-law code:

        - ``DRAG_SCHILLER_NAUMANN`` (0): Schiller & Naumann (1933), C_D = 24/Re (1 + 0.15 Re^0.687) for Re <= 1000
          and the Newton value 0.44 above (Clift, Grace & Weber 1978, *Bubbles, Drops and Particles*, Table 5.2).
          Within 4 % of Clift et al.'s standard drag curve up to Re = 800 (7 % low at 1000); used up to the drag
          crisis, Re ~ 2·10⁵.
        - ``DRAG_YEN`` (1): Yen (1992), *Sediment fall velocity in oscillating flow*, Univ. of Virginia, Dept. of
          Civil Engineering; C_D = 24/Re (1 + 0.15 √Re + 0.017 Re) − 0.208/(1 + 10⁴ Re^−0.5), Re <= 2·10⁵ (range as
          reviewed by Barati et al. 2014, Powder Technol. 257:11–19). The law of the saltation models of Lee & Hsu
          (1994, J. Hydraul. Eng. 120(7)) and Lee et al. (2006). Tends to 24/Re (Stokes) as Re -> 0; within 16 % of
          the standard curve for 0.1 <= Re <= 1000 (11 % low near Re = 50, 16 % high at Re = 1000).
        - ``DRAG_YADE_HYDRO`` (2): C_D = 0.44 + 24.4/Re, the law in YADE's HydroForceEngine source
          (``Cd = (0.44 + 24.4/Rep)*pow(1 - phiPart, -expoRZ)``; Maurin et al. 2015, Phys. Fluids 27:113302),
          without its hindrance factor, which is 1 for an isolated sphere (φ = 0). Its Stokes limit is 24.4/Re,
          1.7 % above Stokes' 24/Re; for 10 <= Re <= 200 it is 28–41 % below the standard curve, so it is for
          matching a YADE run, not for accuracy.

    Returns
    -------
    float
        C_D [-]; +inf at Re <= 0 (use :func:`drag_coefficient_re` there); NaN for an unknown code.

    Examples
    --------
    >>> round(drag_coefficient(200.0, DRAG_YEN), 10)
    0.7822647002
    """
    if re <= 0.0:
        return math.inf
    if (law == DRAG_SCHILLER_NAUMANN and re > NEWTON_RE) or law == DRAG_SN_ABOVE:
        return 0.44  # exactly the plateau value, not 0.44*re/re
    return drag_coefficient_re(re, law) / re


@kernel(inline=True)
def relative_speed_and_reynolds(urx, ury, urz, d, nu):
    """(|u_r| [m/s], Re = |u_r| d/ν [-]) of the relative velocity u_r: the Reynolds number the drag reads, and
    the one its jump's event function reads (salt_core.dynamics.particle_reynolds), to the bit."""
    # u_r,x comes last (from the log law of the flow): its square is added last; and d/ν, not a division on the
    # path from u_r to the force (see flow.log_branch_velocity)
    ur = math.sqrt(urx * urx + (ury * ury + urz * urz))
    return ur, ur * (d / nu)


@kernel(inline=True)
def spin_and_rotational_reynolds(orx, ory, orz, d, nu):
    """(|Ω_r| [rad/s], Re_ω = |Ω_r| (d/2)²/ν [-]) of the relative spin Ω_r: the Reynolds number the spin torque
    reads, and the one its kink's event function reads (salt_core.dynamics.rotational_reynolds), to the bit."""
    om = math.sqrt(orx * orx + ory * ory + orz * orz)
    r = 0.5 * d
    return om, om * (r * r / nu)


@kernel
def drag_force(urx, ury, urz, d, rho_f, nu, law):
    """Drag on a sphere, F_D = ½ ρ_f C_D(Re) A |u_r| u_r.

    Parameters
    ----------
    urx, ury, urz : float
        Relative velocity u_r = u − v of the fluid with respect to the sphere [m/s].
    d : float
        Sphere diameter [m].
    rho_f : float
        Fluid density [kg/m³].
    nu : float
        Kinematic viscosity [m²/s].
    law : int or float
        Drag-law code (see :func:`drag_coefficient`).

    Returns
    -------
    tuple of float
        (F_x, F_y, F_z) [N], parallel to u_r (so opposing the sphere's motion through the fluid); exactly zero at
        u_r = 0.
    """
    ur, re = relative_speed_and_reynolds(urx, ury, urz, d, nu)
    if ur == 0.0:
        return 0.0, 0.0, 0.0
    # ½ ρ C_D (π d²/4) |u_r| = (π/8) ρ ν d (C_D Re): regular as |u_r| -> 0
    k = 0.125 * math.pi * rho_f * nu * d * drag_coefficient_re(re, law)
    return k * urx, k * ury, k * urz


@kernel
def shear_lift_force(ur_top_sq, ur_bottom_sq, d, rho_f, c_l):
    """Shear lift of Wiberg & Smith (1985), F_L = ½ ρ_f C_L A (|u_r,top|² − |u_r,bottom|²).

    Wiberg, P. L. & Smith, J. D. (1985), "A theoretical model for saltating grains in water", J. Geophys. Res.
    90(C4):7341–7354; C_L = 0.2 there (from Chepil's measurements on hemispheres). A pressure-difference model, valid
    for a grain in the wall layer of a shear flow at moderate-to-large Re; it is the lift of YADE's HydroForceEngine.

    Parameters
    ----------
    ur_top_sq, ur_bottom_sq : float
        Squared relative speeds |u(y + d/2) − v|² and |u(y − d/2) − v|² [m²/s²] at the top and the bottom of the
        sphere. In the 1-D flow u = (u_x(y), 0, 0) only the x parts differ, so the difference equals YADE's
        (u_top − v_x)² − (u_bottom − v_x)².
    d : float
        Sphere diameter [m].
    rho_f : float
        Fluid density [kg/m³].
    c_l : float
        Lift coefficient [-] (0.2 by default in the model).

    Returns
    -------
    float
        F_y [N], the vertical component (the only one); > 0 when the fluid passes faster over the top.
    """
    return 0.5 * rho_f * c_l * (0.25 * math.pi * d * d) * (ur_top_sq - ur_bottom_sq)


@kernel
def magnus_force(orx, ory, orz, wx, wy, wz, d, rho_f):
    """Magnus lift of a spinning sphere, F_M = (π/8) ρ_f d³ Ω_r × w (Rubinow & Keller 1961).

    Rubinow, S. I. & Keller, J. B. (1961), "The transverse force on a spinning sphere moving in a viscous fluid",
    J. Fluid Mech. 11:447–459: F = π a³ ρ_f Ω × w, a = d/2, derived for Re << 1 and used in saltation models at
    larger Re (e.g. Lukerchenko et al. 2009), where it is an order-of-magnitude estimate.

    Parameters
    ----------
    orx, ory, orz : float
        Relative spin Ω_r = ω − ½∇×u [rad/s].
    wx, wy, wz : float
        Velocity of the sphere relative to the fluid, w = v − u = −u_r [m/s] (not the spin).
    d : float
        Sphere diameter [m].
    rho_f : float
        Fluid density [kg/m³].

    Returns
    -------
    tuple of float
        (F_x, F_y, F_z) [N]. A sphere with backspin (Ω_r,z > 0) moving forward (w_x > 0) is pushed up (F_y > 0).
    """
    k = 0.125 * math.pi * rho_f * d * d * d
    return (k * (ory * wz - orz * wy),
            k * (orz * wx - orx * wz),
            k * (orx * wy - ory * wx))


@kernel
def rotation_coefficient_re(re_w):
    """Product C_ω·Re_ω of the spin-torque coefficient, finite down to Re_ω = 0.

    C_ω = max(16π/Re_ω, 6.45/√Re_ω + 32.1/Re_ω), so C_ω·Re_ω = max(16π, 6.45 √Re_ω + 32.1).

    Parameters
    ----------
    re_w : float
        Rotational Reynolds number |Ω_r| (d/2)²/ν [-], >= 0.

    Returns
    -------
    float
        C_ω·Re_ω [-].
    """
    return max(16.0 * math.pi, 6.45 * math.sqrt(re_w) + 32.1)


@kernel
def rotation_coefficient(re_w):
    """Torque coefficient C_ω of a sphere spinning in a fluid at rest.

    C_ω = max(16π/Re_ω, 6.45/√Re_ω + 32.1/Re_ω), with the torque T = −(ρ_f/2)(d/2)⁵ C_ω |Ω_r| Ω_r:

    - Above the crossing, Dennis, Singh & Ingham (1980), "The steady flow due to a rotating sphere at low and
      moderate Reynolds numbers", J. Fluid Mech. 101:257–279. Crowe, Sommerfeld & Tsuji (1998, *Multiphase Flows
      with Droplets and Particles*) tabulate the same law in Re_R = ρ d² |Ω|/μ = 4 Re_ω as 12.9/√Re_R + 128.4/Re_R
      for 32 < Re_R < 1000, i.e. 8 < Re_ω < 250.
    - Below it, 16π/Re_ω, for which the torque is exactly the Stokes rotlet −π μ d³ Ω_r (Re_ω << 1).
    - The two cross at Re_ω = ((16π − 32.1)/6.45)² ≈ 7.93 (:data:`SPIN_RE_CROSSING`), where Crowe et al. switch
      too (Re_R = 32); the maximum of two continuous functions is continuous, with a kink there. Beyond Re_ω ~ 250
      the law is an extrapolation.

    Parameters
    ----------
    re_w : float
        Rotational Reynolds number |Ω_r| (d/2)²/ν [-].

    Returns
    -------
    float
        C_ω [-]; +inf at Re_ω <= 0.
    """
    if re_w <= 0.0:
        return math.inf
    return rotation_coefficient_re(re_w) / re_w


@kernel
def spin_torque(orx, ory, orz, d, rho_f, nu):
    """Viscous torque on a spinning sphere, T = −(ρ_f/2)(d/2)⁵ C_ω(Re_ω) |Ω_r| Ω_r.

    C_ω as in :func:`rotation_coefficient` (Dennis, Singh & Ingham 1980, joined to the Stokes rotlet).

    Parameters
    ----------
    orx, ory, orz : float
        Relative spin Ω_r = ω − ½∇×u [rad/s].
    d : float
        Sphere diameter [m].
    rho_f : float
        Fluid density [kg/m³].
    nu : float
        Kinematic viscosity [m²/s].

    Returns
    -------
    tuple of float
        (T_x, T_y, T_z) [N m], antiparallel to Ω_r; exactly zero at Ω_r = 0; −π μ d³ Ω_r for Re_ω < 7.93.
    """
    om, re_w = spin_and_rotational_reynolds(orx, ory, orz, d, nu)
    if om == 0.0:
        return 0.0, 0.0, 0.0
    r = 0.5 * d
    # (ρ/2) r⁵ C_ω |Ω| = (ρ/2) r³ ν (C_ω Re_ω): no division by Re_ω
    k = -0.5 * rho_f * r * r * r * nu * rotation_coefficient_re(re_w)
    return k * orx, k * ory, k * orz


def _drag_law_code(law):
    """Map a drag-law name or code to its code, with a message naming the choices."""
    if isinstance(law, str):
        try:
            return DRAG_LAWS[law]
        except KeyError:
            raise ValueError(f"`law` must be one of {sorted(DRAG_LAWS)} (got {law!r})") from None
    if law not in DRAG_LAWS.values():
        raise ValueError(f"`law` must be a drag-law code in {sorted(DRAG_LAWS.values())} "
                         f"or a name in {sorted(DRAG_LAWS)} (got {law!r})")
    return int(law)


def settling_velocity(d, rho_s, rho_f, nu, g=9.81, law=DRAG_SCHILLER_NAUMANN):
    """Terminal settling velocity of an isolated sphere in fluid at rest.

    Solves (ρ_s − ρ_f) V g = ½ ρ_f C_D(Re) A w² for w, Re = w d/ν, by Brent's method. Added mass plays no part in the
    steady state. Valid where the drag law is (Re <= 2·10⁵ for Yen's law, below the drag crisis for the others).

    Parameters
    ----------
    d : float
        Sphere diameter [m], > 0.
    rho_s, rho_f : float
        Sphere and fluid densities [kg/m³], rho_s > rho_f.
    nu : float
        Kinematic viscosity [m²/s], > 0.
    g : float, optional
        Magnitude of gravity [m/s²], > 0 (default 9.81).
    law : int or str, optional
        Drag-law code or name (see :data:`DRAG_LAWS`); default Schiller–Naumann.

    Returns
    -------
    float
        Settling speed w_s [m/s], > 0.

    Raises
    ------
    ValueError
        For a sphere not denser than the fluid, a non-positive d, nu or g, or an unknown drag law.

    Examples
    --------
    >>> round(settling_velocity(0.5e-3, 2650.0, 998.2, 1.004e-6), 4)  # 0.5 mm sand in water at 20 °C
    0.0785
    """
    from scipy.optimize import brentq  # lazy: YADE's python imports this module without scipy

    code = _drag_law_code(law)
    if not rho_s > rho_f:
        raise ValueError(f"`rho_s` must exceed `rho_f` for the sphere to settle "
                         f"(got rho_s = {rho_s} kg/m³, rho_f = {rho_f} kg/m³)")
    for name, value, unit in (("d", d, "m"), ("nu", nu, "m²/s"), ("g", g, "m/s²")):
        if not value > 0.0:
            raise ValueError(f"`{name}` must be > 0 (got {value} {unit})")
    d, rho_s, rho_f, nu, g = float(d), float(rho_s), float(rho_f), float(nu), float(g)
    weight = (rho_s - rho_f) * math.pi * d**3 / 6.0 * g

    def excess_drag(w):
        return 0.125 * math.pi * rho_f * nu * d * float(drag_coefficient_re(w * d / nu, code)) * w - weight

    # every law has C_D Re >= 24, so the drag at the Stokes velocity already exceeds the weight: w_s <= w_Stokes
    w_stokes = weight / (3.0 * math.pi * rho_f * nu * d)
    return brentq(excess_drag, 0.0, 1.01 * w_stokes, xtol=1e-300, rtol=4.0 * 2.0**-52, maxiter=500)
