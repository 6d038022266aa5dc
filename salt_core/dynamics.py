"""Equations of motion of the saltating sphere between collisions, from a packed model vector.

State (9 floats): x, y, z [m], v_x, v_y, v_z [m/s], ω_x, ω_y, ω_z [rad/s]. The flow is the log law of
:mod:`salt_core.flow`, u = (u_x(y), 0, 0), whose vorticity is ∇×u = (0, 0, −du_x/dy). With m = ρ_s V, m_f = ρ_f V,
V = π d³/6, I = m d²/10 (docs/model.md §3):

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

**The model vector** is a float64 array of length ``N_MODEL``, built by :func:`pack_model`; its layout (name, unit,
doc of each entry) is :data:`salt_core.layouts.MODEL`, read by its index constants (``M_D``, ``M_U_STAR``, ...).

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

**The Basset history force** (off by default; docs/model.md §3) F_B = c_B ∫ (du_r/dτ)(t − τ)^(−1/2) dτ,
c_B = (3/2) d² √(π ρ_f μ), u_r = u − v, needs history: with it the model vector is longer (:func:`basset_modes`
appends its entries) and the state carries 3 n history components after the 9 above. The kernel is written as an
exponential sum, (t − τ)^(−1/2) = π^(−1/2) ∫ e^(ξ/2) exp(−e^ξ (t − τ)) dξ by the trapezoidal rule in ξ (step
``BASSET_DXI``, relative error about exp(−2π²/Δξ)), which turns the integral into n states
z_k(t) = ∫ exp(−x_k (t − τ)) du_r/dτ dτ with dz_k/dt = −x_k z_k + du_r/dt, F_B = c_B Σ w_k z_k. The fast end is
cut at x = 1/(π ε) (ε: ``forces.basset_window``), so that no state is stiffer than the flight's steps, and the
modes cut away, equilibrated within ε, are kept as c_B β du_r/dt with β = Σ w_k/x_k over them (≈ 2√ε, the
window's part of the integral for a steady du_r/dt): since du_r/dt = v_y du_x/dy x̂ − dv/dt holds the particle's
own acceleration, that part adds c_B β to the mass. The slow end is at x = 1e-6/T (T: ``forces.basset_history``),
where the kernel is low by about 2√(1e-6 s/(π T)) at an age s. Cost per step does not grow with the history. The
history is reset at every collision (with the jump of the relative velocity that a collision causes, the in-flight
part largely cancels: Lukerchenko, Dolanský & Vlasák 2012) and in enduring contact, where the Basset force is left
out.
"""

import math

import numpy as np

from salt_core._jit import kernel
from salt_core.flow import log_branch_gradient, log_branch_velocity, log_law_velocity
from salt_core.layouts import (M_ADDED_MASS_ON, M_C_L, M_C_M, M_D, M_DRAG_LAW, M_DRAG_ON, M_FLOW_SIDE,
                               M_FLUID_ACCEL_ON, M_GX, M_GY, M_GZ, M_KAPPA, M_MAGNUS_ON, M_NU, M_RHO_F, M_RHO_S,
                               M_SHEAR_LIFT_ON, M_SPIN_TORQUE_ON, M_TURB_U, M_TURB_V, M_TURB_W, M_TURBULENCE_ON,
                               M_EDDY_KEY, M_EDDY_LIFE, M_EDDY_SIZE, M_FLOW_DEPTH, M_INTENSITY_U, M_INTENSITY_V,
                               M_INTENSITY_W, M_U_STAR, M_Y_R, M_Y_REF, MODEL, N_MODEL)
from salt_core.forces import (DRAG_LAWS, drag_force, magnus_force, relative_speed_and_reynolds, shear_lift_force,
                              spin_and_rotational_reynolds, spin_torque)

# Basset entries appended after N_MODEL when the term is on (see basset_modes)
B_COEF, B_BETA, B_N = 0, 1, 2      # offsets: c_B [kg s^-1/2], beta [s^1/2], number of modes n
B_MODES = 3                        # then w_0..w_{n-1} [s^-1/2], x_0..x_{n-1} [1/s]
BASSET_DXI = 1.0                   # trapezoidal step in xi = ln x: kernel error about exp(-2 pi^2 / 1.0) ~ 3e-9
BASSET_SLOW = 1e-6                 # slowest rate kept, in units of 1/basset_history: kernel error ~ 2 sqrt(1e-6 s/pi T)

#: Names of the model-vector entries, in index order (salt_core.layouts.MODEL).
MODEL_FIELDS = MODEL.names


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
    model[M_FLOW_SIDE] = 0.0
    # no fluctuations (with_turbulence switches them on)
    model[M_TURBULENCE_ON] = 0.0
    model[M_FLOW_DEPTH] = 1.0
    model[M_INTENSITY_U] = model[M_INTENSITY_V] = model[M_INTENSITY_W] = 0.0
    model[M_EDDY_SIZE] = model[M_EDDY_LIFE] = 1.0
    model[M_EDDY_KEY] = 0.0
    model[M_TURB_U] = model[M_TURB_V] = model[M_TURB_W] = 0.0
    return model


def with_turbulence(model, *, depth, intensities, eddy_size=1.0, eddy_life=1.0, key=0):
    """A copy of ``model`` with the eddy fluctuations on (salt_core.turbulence): flow depth [m], the intensities
    (sigma_u, sigma_v, sigma_w)/u* at the bed, the eddy size and lifetime coefficients, and the run's eddy key (an
    integer in [0, 2**53)); the current eddy's fluctuation zero until the loop draws the first."""
    if not (isinstance(key, (int, np.integer)) and 0 <= key < 2 ** 53):
        raise ValueError(f"`key` must be an integer in [0, 2**53) (got {key!r})")
    model = np.array(model, dtype=np.float64)
    model[M_TURBULENCE_ON] = 1.0
    model[M_FLOW_DEPTH] = depth
    model[M_INTENSITY_U], model[M_INTENSITY_V], model[M_INTENSITY_W] = (float(c) for c in intensities)
    model[M_EDDY_SIZE] = eddy_size
    model[M_EDDY_LIFE] = eddy_life
    model[M_EDDY_KEY] = float(key)
    model[M_TURB_U] = model[M_TURB_V] = model[M_TURB_W] = 0.0
    return model


def basset_modes(window, history):
    """Weights w_k [s^-1/2], rates x_k [1/s] and the near-window coefficient beta [s^1/2] of the exponential-sum
    Basset kernel (see the module docstring): rates from 1/(pi window) down to BASSET_SLOW/history."""
    if not (window > 0.0 and history > window):
        raise ValueError(f"`basset_window` must be > 0 and below `basset_history` (got {window:g} s, {history:g} s)")
    xi_fast = math.log(1.0 / (math.pi * window))
    n = int(math.ceil((xi_fast - math.log(BASSET_SLOW / history)) / BASSET_DXI)) + 1
    xi = [xi_fast - BASSET_DXI * k for k in range(n)]
    # the C library's exp, as in the kernels: numpy's vector exp rounds by the CPU's vector set
    w = np.array([BASSET_DXI * math.exp(0.5 * v) / math.sqrt(math.pi) for v in xi])
    x = np.array([math.exp(v) for v in xi])
    # the nodes above xi_fast, sum of w/x = (dxi/sqrt(pi)) sum_m exp(-(xi_fast + m dxi)/2), m >= 1
    q = math.exp(-0.5 * BASSET_DXI)
    beta = BASSET_DXI / math.sqrt(math.pi) * math.exp(-0.5 * xi_fast) * q / (1.0 - q)
    return w, x, beta


def with_basset(model, window, history):
    """The model vector with the Basset entries appended (:func:`basset_modes`): the Basset force on."""
    model = np.asarray(model, dtype=np.float64)[:N_MODEL]
    w, x, beta = basset_modes(window, history)
    d, rho_f, nu = model[M_D], model[M_RHO_F], model[M_NU]
    coef = 1.5 * d * d * math.sqrt(math.pi * rho_f * rho_f * nu)
    return np.concatenate([model, [coef, beta, float(w.size)], w, x])


@kernel
def basset_window_mass(model):
    """c_B beta [kg]: the mass the Basset window adds (0 with the term off). In enduring contact, where the history
    stays reset, this and the window's fluid-acceleration part c_B beta v_y du_x/dy are all of the Basset force."""
    if model.shape[0] <= N_MODEL:
        return 0.0
    return model[N_MODEL + B_COEF] * model[N_MODEL + B_BETA]


@kernel
def history_size(model):
    """Number of Basset history components in the state (3 per mode; 0 with the term off)."""
    if model.shape[0] <= N_MODEL:
        return 0
    return 3 * int(model[N_MODEL + B_N])


def unpack_model(model):
    """The model vector as a dict of named floats (switches as bools, the drag law as an int code)."""
    out = {name: float(model[i]) for i, name in enumerate(MODEL_FIELDS)}
    out["drag_law"] = int(out["drag_law"])
    for name in MODEL_FIELDS[M_DRAG_ON:M_FLOW_SIDE]:
        out[name] = out[name] != 0.0
    return out


@kernel(inline=True)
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

    ux, dudy = centre_flow(y, model)
    # Ω_r = ω − ½∇×u with ∇×u = (0, 0, −du_x/dy) (an eddy's uniform fluctuation has no curl)
    orx = wx
    ory = wy
    orz = wz + 0.5 * dudy
    up = 0.0
    urx = ux - vx
    ury = -vy
    urz = -vz
    if model[M_TURBULENCE_ON] != 0.0:
        up = model[M_TURB_U]
        urx = (ux + up) - vx
        ury = model[M_TURB_V] - vy
        urz = model[M_TURB_W] - vz

    fx = 0.0
    fy = 0.0
    fz = 0.0
    if model[M_SHEAR_LIFT_ON] != 0.0:
        half = 0.5 * d
        ut = log_law_velocity(y + half, u_star, y_ref, y_r, kappa)
        ub = log_law_velocity(y - half, u_star, y_ref, y_r, kappa)
        if up != 0.0:
            ut = ut + up
            ub = ub + up
        dut = ut - vx
        dub = ub - vx
        # the v_y² + v_z² parts of |u_r,top|² and |u_r,bottom|² are equal; leave them out so they cannot round
        fy += shear_lift_force(dut * dut, dub * dub, d, rho_f, model[M_C_L])
    if model[M_MAGNUS_ON] != 0.0:
        mx, my, mz = magnus_force(orx, ory, orz, -urx, -ury, -urz, d, rho_f)
        fx += mx
        fy += my
        fz += mz
    # the drag last: its chain (log law, |u_r|, Re^0.687) is the longest, and each stage of a step waits for it;
    # added last, no other term's addition waits behind it
    if model[M_DRAG_ON] != 0.0:
        dx, dy, dz = drag_force(urx, ury, urz, d, rho_f, nu, model[M_DRAG_LAW])
        fx += dx
        fy += dy
        fz += dz

    tx = 0.0
    ty = 0.0
    tz = 0.0
    if model[M_SPIN_TORQUE_ON] != 0.0:
        tx, ty, tz = spin_torque(orx, ory, orz, d, rho_f, nu)
    return fx, fy, fz, tx, ty, tz


@kernel
def centre_flow(y, model):
    """(u_x [m/s], du_x/dy [1/s]) of the log law at the centre height ``y`` [m], on the branch ``model[M_FLOW_SIDE]``
    selects: 0 the law itself; −1 its branch below the roughness level y_ref + y_r (fluid at rest) continued above
    it; +1 the logarithm continued below it (to y_ref, where it is singular). du_x/dy jumps from 0 to u*/(κ y_r) at
    that level, and with it Ω_r and the fluid acceleration: the stepper integrates each step on the branch of its
    start and switches at the located crossing (salt_core.trajectory), as it does for the drag's jump."""
    side = model[M_FLOW_SIDE]
    h = y - model[M_Y_REF]
    y_r = model[M_Y_R]
    # side 0: the branch the log law itself takes (salt_core.flow.log_law_velocity and log_law_gradient)
    if side < 0.0 or (side == 0.0 and h <= y_r):
        return 0.0, 0.0
    u_star = model[M_U_STAR]
    kappa = model[M_KAPPA]
    return log_branch_velocity(h, u_star, y_r, kappa), log_branch_gradient(h, u_star, kappa)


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
        return c_m * m_f * vy * centre_flow(y, model)[1]
    return 0.0


@kernel(inline=True)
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
    buoyant = m - m_f
    out[0] = vx
    out[1] = vy
    out[2] = vz
    out[6] = tx * inv_inertia
    out[7] = ty * inv_inertia
    out[8] = tz * inv_inertia
    # the weight and the fluid acceleration first, the hydrodynamic force (its drag last) after them
    fx = (buoyant * model[M_GX] + _fluid_accel_force_x(state[1], vy, c_m, m_f, model)) + fx
    fy = buoyant * model[M_GY] + fy
    fz = buoyant * model[M_GZ] + fz
    if model.shape[0] <= N_MODEL:
        out[3] = fx * inv_mass
        out[4] = fy * inv_mass
        out[5] = fz * inv_mass
        return
    _basset_derivatives(state, model, m + c_m * m_f, fx, fy, fz, out)


@kernel
def particle_reynolds(state, model):
    """Particle Reynolds number |u(y) - v| d / nu [-] of the state (the one the drag law reads)."""
    return particle_reynolds_in(state, model, centre_flow(state[1], model)[0])


@kernel
def rotational_reynolds(state, model):
    """Rotational Reynolds number |Omega_r| (d/2)^2 / nu [-] of the state, Omega_r = omega - curl(u)/2 (the one the
    spin torque reads)."""
    return rotational_reynolds_in(state, model, centre_flow(state[1], model)[1])


@kernel
def particle_reynolds_in(state, model, u):
    """:func:`particle_reynolds` in the mean flow ``u`` [m/s] at the centre (given: the event functions of a step's
    end evaluate the flow there once for both Reynolds numbers)."""
    if model[M_TURBULENCE_ON] != 0.0:
        urx = (u + model[M_TURB_U]) - state[3]
        return relative_speed_and_reynolds(urx, model[M_TURB_V] - state[4], model[M_TURB_W] - state[5], model[M_D],
                                           model[M_NU])[1]
    urx = u - state[3]
    return relative_speed_and_reynolds(urx, -state[4], -state[5], model[M_D], model[M_NU])[1]


@kernel
def rotational_reynolds_in(state, model, du_dy):
    """:func:`rotational_reynolds` in the mean flow's gradient ``du_dy`` [1/s] at the centre (given)."""
    orz = state[8] + 0.5 * du_dy
    return spin_and_rotational_reynolds(state[6], state[7], orz, model[M_D], model[M_NU])[1]


@kernel
def path_fluid_acceleration_x(state, model):
    """du_x/dt along the particle's path, v_y du_x/dy [m/s²] (the flow is steady and varies only with y)."""
    return state[4] * centre_flow(state[1], model)[1]


@kernel
def _basset_derivatives(state, model, mass, fx, fy, fz, out):
    """dv/dt and the history derivatives dz_k/dt with the Basset force on (see the module docstring): the
    near-window part adds c_B beta to the mass, the modes add c_B sum w_k z_k."""
    b = N_MODEL
    coef = model[b + B_COEF]
    beta = model[b + B_BETA]
    n = int(model[b + B_N])
    afx = path_fluid_acceleration_x(state, model)
    hx = 0.0
    hy = 0.0
    hz = 0.0
    for k in range(n):
        w = model[b + B_MODES + k]
        hx += w * state[9 + 3 * k]
        hy += w * state[10 + 3 * k]
        hz += w * state[11 + 3 * k]
    inv = 1.0 / (mass + basset_window_mass(model))
    ax = (fx + coef * (hx + beta * afx)) * inv
    ay = (fy + coef * hy) * inv
    az = (fz + coef * hz) * inv
    out[3] = ax
    out[4] = ay
    out[5] = az
    # du_r/dt = du/dt - dv/dt
    rx = afx - ax
    for k in range(n):
        x = model[b + B_MODES + n + k]
        out[9 + 3 * k] = rx - x * state[9 + 3 * k]
        out[10 + 3 * k] = -ay - x * state[10 + 3 * k]
        out[11 + 3 * k] = -az - x * state[11 + 3 * k]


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
    state = np.ascontiguousarray(state, dtype=np.float64)
    out = np.empty(state.shape[0], dtype=np.float64)
    derivatives(state, model, out)
    return out
