"""Mean flow over the rough bed: the rough-wall logarithmic velocity profile.

The flow is steady, uniform and one-dimensional, u = (u_x(y), 0, 0), with the rough-wall log law

.. math:: u_x(y) = \\frac{u_*}{\\kappa} \\ln\\frac{y - y_{ref}}{y_r}, \\qquad y - y_{ref} > y_r,

and u_x = 0 at and below the roughness level y - y_ref <= y_r (so u_x is continuous there, its gradient is not).
y_ref is the origin of the log law (the zero-plane displacement), y_r = k_s/30 the roughness length of a fully
rough wall (Nikuradse; e.g. Schlichting & Gersten, *Boundary-Layer Theory*, 2017, §17.2), κ the von Kármán
constant (0.41). The law holds in the wall layer of a fully rough flow, roughly k_s⁺ = u* k_s/ν > 70 and
y - y_ref below ~0.2 of the flow depth; it is used here for the whole height a saltating grain reaches.

The profile functions are kernels (see :mod:`salt_core._jit`): scalar floats in, a float out, no exceptions, so
they run compiled inside the saltation loop and as plain Python in YADE's interpreter.
"""

import math

from salt_core._jit import kernel

#: k_s⁺ = u* k_s / ν above which the wall is hydraulically fully rough and the log law with y_r = k_s/30 applies
#: (Nikuradse's experiments; Schlichting & Gersten 2017). Below it the caller should warn, not fail.
FULLY_ROUGH_KS_PLUS = 70.0


@kernel
def log_law_velocity(y, u_star, y_ref, y_r, kappa):
    """Streamwise fluid velocity of the rough-wall log law.

    Parameters
    ----------
    y : float
        Height of the point [m] (y = 0 at the mean level of the bed-sphere centres).
    u_star : float
        Friction (shear) velocity u* [m/s], >= 0.
    y_ref : float
        Origin of the log law (zero-plane level) [m].
    y_r : float
        Roughness length, k_s/30 for a fully rough wall [m], > 0.
    kappa : float
        von Kármán constant [-], usually 0.41.

    Returns
    -------
    float
        u_x [m/s]: (u*/κ) ln((y − y_ref)/y_r) where y − y_ref > y_r, else 0.
    """
    h = y - y_ref
    if h <= y_r:
        # below the roughness level the log law would turn negative; the fluid there is taken at rest
        return 0.0
    return log_branch_velocity(h, u_star, y_r, kappa)


@kernel(inline=True)
def log_branch_velocity(h, u_star, y_r, kappa):
    """(u*/κ) ln(h/y_r) [m/s] at the height ``h`` = y − y_ref > 0 [m] above the law's origin: the logarithm alone,
    without the cut at the roughness level (the saltation loop continues it across that level, see
    :func:`salt_core.dynamics.centre_flow`)."""
    # 1/y_r and u*/κ depend on the model only, so no division lies between the height and the force (a division
    # is slow, and this path is in every stage of every step)
    return u_star / kappa * math.log(h * (1.0 / y_r))


@kernel(inline=True)
def log_branch_gradient(h, u_star, kappa):
    """u*/(κ h) [1/s], the gradient of :func:`log_branch_velocity`."""
    return u_star / (kappa * h)


@kernel
def log_law_gradient(y, u_star, y_ref, y_r, kappa):
    """Vertical gradient of the log-law velocity, du_x/dy.

    Parameters
    ----------
    y, u_star, y_ref, y_r, kappa : float
        As in :func:`log_law_velocity` ([m], [m/s], [m], [m], [-]).

    Returns
    -------
    float
        du_x/dy [1/s]: u*/(κ (y − y_ref)) where y − y_ref > y_r, else 0 (the same branch as the velocity, so the
        gradient jumps from 0 to u*/(κ y_r) at the roughness level).
    """
    h = y - y_ref
    if h <= y_r:
        return 0.0
    return log_branch_gradient(h, u_star, kappa)


def roughness_reynolds(u_star, k_s, nu):
    """Roughness Reynolds number k_s⁺ = u* k_s / ν.

    Parameters
    ----------
    u_star : float
        Friction velocity [m/s].
    k_s : float
        Equivalent sand roughness [m] (k_s = d_b by default, 1–3 d_b in the literature).
    nu : float
        Kinematic viscosity of the fluid [m²/s].

    Returns
    -------
    float
        k_s⁺ [-]. The log law with y_r = k_s/30 assumes a fully rough wall, k_s⁺ > :data:`FULLY_ROUGH_KS_PLUS` (70).

    Examples
    --------
    >>> round(roughness_reynolds(0.025, 0.005, 1.004e-6), 1)
    124.5
    """
    return u_star * k_s / nu
