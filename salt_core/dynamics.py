"""Equations of motion of the saltating sphere between collisions, from a packed model vector.

State (9 floats): x, y, z [m], v_x, v_y, v_z [m/s], ω_x, ω_y, ω_z [rad/s]. The flow is the log law of
:mod:`salt_core.flow`, u = (u_x(y), 0, 0), whose vorticity is ∇×u = (0, 0, −du_x/dy). With m = ρ_s V, m_f = ρ_f V,
V = π d³/6, I = m d²/10 (MODEL.md §3):

.. math::

    (m + C_m m_f)\\,\\dot{\\mathbf v} = (m - m_f)\\,\\mathbf g + \\mathbf F_D + \\mathbf F_L + \\mathbf F_M
        \\;[+\\; C_m m_f\\, v_y\\, \\tfrac{du_x}{dy}\\,\\hat{\\mathbf x}],
    \\qquad I\\,\\dot{\\boldsymbol\\omega} = \\mathbf T,

with the laws of :mod:`salt_core.forces`: drag at the centre velocity u(y); shear lift from the fluid velocity at
y ± d/2; Magnus lift and spin torque with Ω_r = ω − ½∇×u. C_m counts only with added mass on. The bracket is the
optional along-path fluid-acceleration term (Wiberg & Smith 1985; Niño & García 1994 lineage): the added-mass force
C_m m_f (du/dt|_path − dv/dt) with du/dt|_path = v_y du_x/dy x̂; it is part of the added-mass force, so it is also
zero with added mass off. The full (1 + C_m) m_f Du/Dt of the Maxey–Riley equation is zero in this steady uniform
flow. Gravity and buoyancy, (m − m_f) g, are always on; every other term has its switch.

**The model vector** is a float64 array of length :data:`N_MODEL`, built by :func:`pack_model`, read by index
constants:

==================== ===== ============================================================
index                unit  meaning
==================== ===== ============================================================
``M_D``              m     particle diameter d_s
``M_RHO_S``          kg/m³ particle density
``M_RHO_F``          kg/m³ fluid density
``M_NU``             m²/s  kinematic viscosity
``M_GX, M_GY, M_GZ`` m/s²  gravity vector (a bed slope rotates it)
``M_U_STAR``         m/s   friction velocity u*
``M_Y_REF``          m     log-law origin y_ref
``M_Y_R``            m     roughness length y_r = k_s/30
``M_KAPPA``          −     von Kármán constant
``M_DRAG_LAW``       −     drag-law code (:data:`salt_core.forces.DRAG_LAWS`), as a float
``M_C_L``            −     shear-lift coefficient
``M_C_M``            −     added-mass coefficient
``M_DRAG_ON`` …      −     switches, 0.0 or 1.0: drag, shear lift, Magnus, added mass,
``M_SPIN_TORQUE_ON``       fluid acceleration, spin torque
==================== ===== ============================================================

**Imposing the same motion in a DEM code (YADE).** YADE's python imports this module and calls the same kernels, so
the fluid force comes from the same source. The module and what it imports (:mod:`salt_core.flow`,
:mod:`salt_core.forces`, :mod:`salt_core._jit`) need only math and numpy, no numba and no scipy; they import each
other as ``salt_core.*``, so the directory holding ``salt_core`` must be on ``sys.path`` even when this file is loaded
by path. A DEM integrator solves M dv/dt = F_ext + M g_dem and I_dem dω/dt = T_ext. To reproduce the motion above
(with YADE's own HydroForceEngine off):

- set the sphere's mass to M = m + C_m m_f (C_m = 0 with added mass off) and its integrator gravity to the model's g;
- set its rotational inertia explicitly to I = m d²/10 (a density-derived inertia would be M d²/10);
- impose, each step, the force F_ext = F + (m − m_f) g − M g [+ C_m m_f v_y du_x/dy x̂] = F − (1 + C_m) m_f g [+ …],
  where F = F_D + F_L + F_M from :func:`hydro_force_torque` at the sphere's current state, and the torque
  T_ext = T from the same call.

:func:`dem_force_torque` returns exactly that (F_ext, T_ext).
"""

import math

import numpy as np

from salt_core._jit import kernel
from salt_core.flow import log_law_gradient, log_law_velocity
from salt_core.forces import DRAG_LAWS, drag_force, magnus_force, shear_lift_force, spin_torque

M_D = 0
M_RHO_S = 1
M_RHO_F = 2
M_NU = 3
M_GX = 4
M_GY = 5
M_GZ = 6
M_U_STAR = 7
M_Y_REF = 8
M_Y_R = 9
M_KAPPA = 10
M_DRAG_LAW = 11
M_C_L = 12
M_C_M = 13
M_DRAG_ON = 14
M_SHEAR_LIFT_ON = 15
M_MAGNUS_ON = 16
M_ADDED_MASS_ON = 17
M_FLUID_ACCEL_ON = 18
M_SPIN_TORQUE_ON = 19
N_MODEL = 20

#: Names of the model-vector entries, in index order (for reports and unpacking).
MODEL_FIELDS = ("d", "rho_s", "rho_f", "nu", "gx", "gy", "gz", "u_star", "y_ref", "y_r", "kappa", "drag_law",
                "c_l", "c_m", "drag", "shear_lift", "magnus", "added_mass", "fluid_accel", "spin_torque")


def pack_model(*, d, rho_s, rho_f, nu, gravity=(0.0, -9.81, 0.0), u_star, y_ref, y_r, kappa=0.41, drag_law=0,
               c_l=0.2, c_m=0.5, drag=True, shear_lift=True, magnus=True, added_mass=True, fluid_accel=False,
               spin_torque=True):
    """Pack the force model into the float64 vector the kernels read.

    Values are not range-checked here (the params module validates them).

    Parameters
    ----------
    d : float
        Particle diameter d_s [m].
    rho_s, rho_f : float
        Particle and fluid densities [kg/m³].
    nu : float
        Kinematic viscosity [m²/s].
    gravity : sequence of 3 floats, optional
        Gravity vector [m/s²], default (0, −9.81, 0).
    u_star : float
        Friction velocity [m/s] (0 for fluid at rest).
    y_ref : float
        Log-law origin [m].
    y_r : float
        Roughness length [m] (k_s/30).
    kappa : float, optional
        von Kármán constant [-], default 0.41.
    drag_law : int or str, optional
        Drag-law code or name (:data:`salt_core.forces.DRAG_LAWS`), default 0 (Schiller–Naumann).
    c_l, c_m : float, optional
        Shear-lift (0.2) and added-mass (0.5) coefficients [-].
    drag, shear_lift, magnus, added_mass, fluid_accel, spin_torque : bool, optional
        Term switches (all on except the fluid-acceleration variant).

    Returns
    -------
    numpy.ndarray
        Shape (N_MODEL,), float64.

    Raises
    ------
    TypeError
        If gravity does not have three components.
    ValueError
        For an unknown drag-law name.
    """
    if isinstance(drag_law, str):
        if drag_law not in DRAG_LAWS:
            raise ValueError(f"`drag_law` must be one of {sorted(DRAG_LAWS)} (got {drag_law!r})")
        drag_law = DRAG_LAWS[drag_law]
    g = tuple(float(c) for c in gravity)
    if len(g) != 3:
        raise TypeError(f"`gravity` must have 3 components (got {len(g)}: {gravity!r})")
    model = np.empty(N_MODEL, dtype=np.float64)
    model[M_D] = d
    model[M_RHO_S] = rho_s
    model[M_RHO_F] = rho_f
    model[M_NU] = nu
    model[M_GX], model[M_GY], model[M_GZ] = g
    model[M_U_STAR] = u_star
    model[M_Y_REF] = y_ref
    model[M_Y_R] = y_r
    model[M_KAPPA] = kappa
    model[M_DRAG_LAW] = drag_law
    model[M_C_L] = c_l
    model[M_C_M] = c_m
    model[M_DRAG_ON] = 1.0 if drag else 0.0
    model[M_SHEAR_LIFT_ON] = 1.0 if shear_lift else 0.0
    model[M_MAGNUS_ON] = 1.0 if magnus else 0.0
    model[M_ADDED_MASS_ON] = 1.0 if added_mass else 0.0
    model[M_FLUID_ACCEL_ON] = 1.0 if fluid_accel else 0.0
    model[M_SPIN_TORQUE_ON] = 1.0 if spin_torque else 0.0
    return model


def unpack_model(model):
    """The model vector as a dict of named floats (switches as bools, the drag law as an int code)."""
    out = {name: float(model[i]) for i, name in enumerate(MODEL_FIELDS)}
    out["drag_law"] = int(out["drag_law"])
    for name in MODEL_FIELDS[M_DRAG_ON:]:
        out[name] = out[name] != 0.0
    return out


@kernel
def hydro_force_torque(x, y, z, vx, vy, vz, wx, wy, wz, model):
    """Hydrodynamic force F_D + F_L + F_M and torque on the sphere, for the switched-on terms.

    No gravity, buoyancy or added-mass term is included (see :func:`derivatives`).

    Parameters
    ----------
    x, y, z : float
        Sphere centre [m] (only y matters in this flow).
    vx, vy, vz : float
        Sphere velocity [m/s].
    wx, wy, wz : float
        Sphere spin ω [rad/s].
    model : numpy.ndarray
        Packed model vector, see :func:`pack_model`.

    Returns
    -------
    tuple of float
        (F_x, F_y, F_z) [N] and (T_x, T_y, T_z) [N m].
    """
    d = model[M_D]
    rho_f = model[M_RHO_F]
    nu = model[M_NU]
    u_star = model[M_U_STAR]
    y_ref = model[M_Y_REF]
    y_r = model[M_Y_R]
    kappa = model[M_KAPPA]

    ux = log_law_velocity(y, u_star, y_ref, y_r, kappa)
    # Ω_r = ω − ½∇×u with ∇×u = (0, 0, −du_x/dy)
    orx = wx
    ory = wy
    orz = wz + 0.5 * log_law_gradient(y, u_star, y_ref, y_r, kappa)

    fx = 0.0
    fy = 0.0
    fz = 0.0
    if model[M_DRAG_ON] != 0.0:
        dx, dy, dz = drag_force(ux - vx, -vy, -vz, d, rho_f, nu, model[M_DRAG_LAW])
        fx += dx
        fy += dy
        fz += dz
    if model[M_SHEAR_LIFT_ON] != 0.0:
        half = 0.5 * d
        dut = log_law_velocity(y + half, u_star, y_ref, y_r, kappa) - vx
        dub = log_law_velocity(y - half, u_star, y_ref, y_r, kappa) - vx
        # the v_y² + v_z² parts of |u_r,top|² and |u_r,bottom|² are equal; leave them out so they cannot round
        fy += shear_lift_force(dut * dut, dub * dub, d, rho_f, model[M_C_L])
    if model[M_MAGNUS_ON] != 0.0:
        mx, my, mz = magnus_force(orx, ory, orz, vx - ux, vy, vz, d, rho_f)
        fx += mx
        fy += my
        fz += mz

    tx = 0.0
    ty = 0.0
    tz = 0.0
    if model[M_SPIN_TORQUE_ON] != 0.0:
        tx, ty, tz = spin_torque(orx, ory, orz, d, rho_f, nu)
    return fx, fy, fz, tx, ty, tz


@kernel
def _added_mass_coefficient(model):
    """C_m if added mass is on, else 0."""
    if model[M_ADDED_MASS_ON] != 0.0:
        return model[M_C_M]
    return 0.0


@kernel
def _fluid_accel_force_x(y, vy, c_m, m_f, model):
    """Along-path fluid-acceleration part of the added-mass force, C_m m_f v_y du_x/dy [N] (x only)."""
    if model[M_FLUID_ACCEL_ON] != 0.0 and c_m != 0.0:
        return c_m * m_f * vy * log_law_gradient(y, model[M_U_STAR], model[M_Y_REF], model[M_Y_R], model[M_KAPPA])
    return 0.0


@kernel
def derivatives(state, model, out):
    """Right-hand side of the equations of motion, d(state)/dt.

    Parameters
    ----------
    state : numpy.ndarray
        Shape (9,): x, y, z [m], v_x, v_y, v_z [m/s], ω_x, ω_y, ω_z [rad/s].
    model : numpy.ndarray
        Packed model vector, see :func:`pack_model`.
    out : numpy.ndarray
        Shape (>= 9,), float64; out[0:9] is overwritten with (v, dv/dt [m/s²], dω/dt [rad/s²]).
    """
    d = model[M_D]
    vol = math.pi * d * d * d / 6.0
    m = model[M_RHO_S] * vol
    m_f = model[M_RHO_F] * vol
    c_m = _added_mass_coefficient(model)
    inv_mass = 1.0 / (m + c_m * m_f)
    inv_inertia = 10.0 / (m * d * d)

    vx = state[3]
    vy = state[4]
    vz = state[5]
    fx, fy, fz, tx, ty, tz = hydro_force_torque(state[0], state[1], state[2], vx, vy, vz,
                                                state[6], state[7], state[8], model)
    fx += _fluid_accel_force_x(state[1], vy, c_m, m_f, model)
    buoyant = m - m_f
    out[0] = vx
    out[1] = vy
    out[2] = vz
    out[3] = (buoyant * model[M_GX] + fx) * inv_mass
    out[4] = (buoyant * model[M_GY] + fy) * inv_mass
    out[5] = (buoyant * model[M_GZ] + fz) * inv_mass
    out[6] = tx * inv_inertia
    out[7] = ty * inv_inertia
    out[8] = tz * inv_inertia


@kernel
def dem_force_torque(x, y, z, vx, vy, vz, wx, wy, wz, model):
    """Force and torque a DEM code imposes to reproduce :func:`derivatives` (see the module docstring).

    Assumes the DEM sphere has mass M = m + C_m m_f, inertia I = m d²/10 and integrator gravity equal to the model's.

    Parameters
    ----------
    x, y, z, vx, vy, vz, wx, wy, wz : float
        Sphere position [m], velocity [m/s] and spin [rad/s].
    model : numpy.ndarray
        Packed model vector.

    Returns
    -------
    tuple of float
        (F_x, F_y, F_z) [N] = F + (m − m_f) g − M g [+ fluid-acceleration term] and (T_x, T_y, T_z) [N m].
    """
    d = model[M_D]
    vol = math.pi * d * d * d / 6.0
    m_f = model[M_RHO_F] * vol
    c_m = _added_mass_coefficient(model)
    fx, fy, fz, tx, ty, tz = hydro_force_torque(x, y, z, vx, vy, vz, wx, wy, wz, model)
    fx += _fluid_accel_force_x(y, vy, c_m, m_f, model)
    # (m − m_f) g − (m + C_m m_f) g = −(1 + C_m) m_f g
    k = -(1.0 + c_m) * m_f
    return fx + k * model[M_GX], fy + k * model[M_GY], fz + k * model[M_GZ], tx, ty, tz


def derivatives_py(t, state, model):
    """``fun(t, y)`` for :func:`scipy.integrate.solve_ivp`: :func:`derivatives` into a new array.

    Parameters
    ----------
    t : float
        Time [s] (unused: the flow is steady).
    state : array_like
        Shape (9,), the state.
    model : numpy.ndarray
        Packed model vector.

    Returns
    -------
    numpy.ndarray
        Shape (9,), d(state)/dt.
    """
    out = np.empty(9, dtype=np.float64)
    derivatives(np.ascontiguousarray(state, dtype=np.float64), model, out)
    return out
