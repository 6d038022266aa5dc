"""Right-hand sides of the motion: free flight, and enduring contact (rolling or sliding) on one bed sphere.

Free flight is :func:`salt_core.dynamics.derivatives`. In enduring contact the particle centre moves on the sphere
of radius R_c = (d_s + d_b)/2 around the bed-sphere centre c, n = (r - c)/R_c, contact point at -a n (a = d_s/2).
With the external force F (hydrodynamic + submerged weight [+ fluid acceleration]), torque T, translational mass
M = m + C_m m_f (+ the Basset window's mass, whose history stays reset in contact) and inertia I = m d_s^2/10,
the normal force N and the friction force f follow from

    M dv/dt = F + N n + f,     I dw/dt = T - a n x f,
    dv/dt . n = -|v|^2/R_c                         (the centre stays on the sphere),
    d/dt (v - a w x n) = 0                         (rolling: the contact point does not slip),

which gives N = -M |v|^2/R_c - F.n and, rolling, f = [-F_t/M + a (T x n)/I + a (w x v)_t/R_c] / (1/M + a^2/I).
Rolling holds while |f| <= mu N; otherwise the particle slides with f = -mu N u_c/max(|u_c|, u_reg) (u_c the slip
velocity of the contact point; below the small u_reg the friction is viscous, so that it is continuous). N <= 0 ends
the contact (lift-off). The context vector ``ctx`` carries the contact data.
"""

import math

from salt_core._jit import kernel
# the modes and the context's length are re-exported: the motion's users read them here
from salt_core.layouts import (C_C2X, C_C2Y, C_C2Z, C_CX, C_CY, C_CZ, C_MU, C_RC, C_UREG,  # noqa: F401
                               MODE_FREE, MODE_GROOVE, MODE_ROLL, MODE_SLIDE, N_CTX)
from salt_core.dynamics import (M_ADDED_MASS_ON, M_C_M, M_D, M_GX, M_GY, M_GZ, M_RHO_F, M_RHO_S, basset_window_mass,
                                derivatives, hydro_force_torque, path_fluid_acceleration_x, _fluid_accel_force_x)

# a groove whose 2 x 2 normal-force system has a smaller determinant is jammed (groove_forces)
JAM_DET = 1e-3


@kernel
def contact_slip(state, nx, ny, nz, a):
    """Tangential slip velocity (x, y, z) [m/s] of the contact point at -a n: u_c = v - a w x n, less its n part."""
    ucx = state[3] - a * (state[7] * nz - state[8] * ny)
    ucy = state[4] - a * (state[8] * nx - state[6] * nz)
    ucz = state[5] - a * (state[6] * ny - state[7] * nx)
    ucn = ucx * nx + ucy * ny + ucz * nz
    return ucx - ucn * nx, ucy - ucn * ny, ucz - ucn * nz


@kernel
def mass_properties(model):
    """(m, m_f, M, I): particle and displaced-fluid mass, translational mass with added mass, inertia."""
    d = model[M_D]
    vol = math.pi * d * d * d / 6.0
    m = model[M_RHO_S] * vol
    m_f = model[M_RHO_F] * vol
    c_m = model[M_C_M] if model[M_ADDED_MASS_ON] != 0.0 else 0.0
    return m, m_f, m + c_m * m_f + basset_window_mass(model), 0.1 * m * d * d


@kernel
def external_force_torque(state, model):
    """Hydrodynamic force + submerged weight [+ fluid-acceleration term] [N], and the fluid torque [N m]."""
    fx, fy, fz, tx, ty, tz = hydro_force_torque(state[0], state[1], state[2], state[3], state[4], state[5],
                                                state[6], state[7], state[8], model)
    m, m_f, big_m, inertia = mass_properties(model)
    c_m = model[M_C_M] if model[M_ADDED_MASS_ON] != 0.0 else 0.0
    fx += _fluid_accel_force_x(state[1], state[4], c_m, m_f, model)
    window = basset_window_mass(model)
    if window != 0.0:
        fx += window * path_fluid_acceleration_x(state, model)
    b = m - m_f
    return fx + b * model[M_GX], fy + b * model[M_GY], fz + b * model[M_GZ], tx, ty, tz


@kernel
def contact_forces(mode, state, model, ctx):
    """Normal force N [N], friction (fx, fy, fz) [N], normal n and rolling-friction demand |f_roll| [N].

    Returns (N, fx, fy, fz, nx, ny, nz, f_roll) where f_roll is the friction rolling would need (used to
    detect the roll-to-slide transition); in sliding mode the friction is the Coulomb one.
    """
    m, m_f, big_m, inertia = mass_properties(model)
    a = 0.5 * model[M_D]
    rc = ctx[C_RC]
    nx = state[0] - ctx[C_CX]
    ny = state[1] - ctx[C_CY]
    nz = state[2] - ctx[C_CZ]
    r = math.sqrt(nx * nx + ny * ny + nz * nz)
    nx /= r
    ny /= r
    nz /= r
    vx, vy, vz = state[3], state[4], state[5]
    wx, wy, wz = state[6], state[7], state[8]
    fx, fy, fz, tx, ty, tz = external_force_torque(state, model)
    fn = fx * nx + fy * ny + fz * nz
    v2 = vx * vx + vy * vy + vz * vz
    normal = -big_m * v2 / rc - fn
    # rolling friction demand
    ftx, fty, ftz = fx - fn * nx, fy - fn * ny, fz - fn * nz
    txn_x, txn_y, txn_z = ty * nz - tz * ny, tz * nx - tx * nz, tx * ny - ty * nx
    wv_x, wv_y, wv_z = wy * vz - wz * vy, wz * vx - wx * vz, wx * vy - wy * vx
    wvn = wv_x * nx + wv_y * ny + wv_z * nz
    wv_x -= wvn * nx
    wv_y -= wvn * ny
    wv_z -= wvn * nz
    denom = 1.0 / big_m + a * a / inertia
    rx = (-ftx / big_m + a * txn_x / inertia + a * wv_x / rc) / denom
    ry = (-fty / big_m + a * txn_y / inertia + a * wv_y / rc) / denom
    rz = (-ftz / big_m + a * txn_z / inertia + a * wv_z / rc) / denom
    f_roll = math.sqrt(rx * rx + ry * ry + rz * rz)
    if mode == MODE_ROLL:
        return normal, rx, ry, rz, nx, ny, nz, f_roll
    # sliding: Coulomb friction against the slip velocity of the contact point
    ucx, ucy, ucz = contact_slip(state, nx, ny, nz, a)
    uc = math.sqrt(ucx * ucx + ucy * ucy + ucz * ucz)
    if uc == 0.0 or normal <= 0.0:
        return normal, 0.0, 0.0, 0.0, nx, ny, nz, f_roll
    # regularised below u_reg, as in the groove: a slip that turns in 3-D can fade without reversing its
    # component along any fixed direction, and an unregularised Coulomb force then chatters
    k = -ctx[C_MU] * normal / max(uc, ctx[C_UREG])
    return normal, k * ucx, k * ucy, k * ucz, nx, ny, nz, f_roll


@kernel
def unit(x, y, z):
    """The unit vector along (x, y, z)."""
    r = math.sqrt(x * x + y * y + z * z)
    return x / r, y / r, z / r


@kernel
def _friction_per_normal(state, nx, ny, nz, a, mu, u_reg):
    """Friction per unit normal force, -mu u_c/max(|u_c|, u_reg), at the contact of normal n (zero without slip)."""
    ucx, ucy, ucz = contact_slip(state, nx, ny, nz, a)
    uc = max(math.sqrt(ucx * ucx + ucy * ucy + ucz * ucz), u_reg)
    if uc > 0.0:
        return -mu * ucx / uc, -mu * ucy / uc, -mu * ucz / uc
    return 0.0, 0.0, 0.0


@kernel
def groove_forces(state, model, ctx):
    """Normal forces (N1, N2) [N] and total friction (fx, fy, fz) [N] and its torque about the centre [N m]
    while touching two spheres, with Coulomb friction against each contact's slip u_c. Below the slip speed
    ctx[C_UREG] the friction is regularised, f = -mu N u_c / u_reg: without it a contact whose slip reaches zero
    chatters between opposite friction directions and the integrator's steps collapse.

    Both constraints a.n_i = -|v|^2/R_c give a 2 x 2 linear system for N1, N2. Its determinant ``det`` (1 - (n1.n2)^2
    without friction) goes to zero where the normals oppose (a grain pinched between the spheres) or where the
    friction turns the normal forces against each other (Painleve's paradox in a wedge): the forces grow without
    bound there and change sign through infinity. Below JAM_DET (forces of about 1/JAM_DET times the load) the
    groove is jammed; N1 = N2 = -1 then, no force acts, and the caller sticks the contacts (a tangential impact,
    :func:`salt_core.contact_modes.stick_in_wedge`).
    Returns (N1, N2, fx, fy, fz, tx, ty, tz, det).
    """
    m, m_f, big_m, inertia = mass_properties(model)
    a = 0.5 * model[M_D]
    rc = ctx[C_RC]
    mu = ctx[C_MU]
    n1x, n1y, n1z = unit(state[0] - ctx[C_CX], state[1] - ctx[C_CY], state[2] - ctx[C_CZ])
    n2x, n2y, n2z = unit(state[0] - ctx[C_C2X], state[1] - ctx[C_C2Y], state[2] - ctx[C_C2Z])
    vx, vy, vz = state[3], state[4], state[5]
    fx, fy, fz, tx, ty, tz = external_force_torque(state, model)
    # friction direction per unit normal force, -mu u_c/|u_c| (zero where the contact does not slip)
    q1x, q1y, q1z = _friction_per_normal(state, n1x, n1y, n1z, a, mu, ctx[C_UREG])
    q2x, q2y, q2z = _friction_per_normal(state, n2x, n2y, n2z, a, mu, ctx[C_UREG])
    v2 = vx * vx + vy * vy + vz * vz
    d1x, d1y, d1z = n1x + q1x, n1y + q1y, n1z + q1z
    d2x, d2y, d2z = n2x + q2x, n2y + q2y, n2z + q2z
    a11 = d1x * n1x + d1y * n1y + d1z * n1z
    a12 = d2x * n1x + d2y * n1y + d2z * n1z
    a21 = d1x * n2x + d1y * n2y + d1z * n2z
    a22 = d2x * n2x + d2y * n2y + d2z * n2z
    b1 = -big_m * v2 / rc - (fx * n1x + fy * n1y + fz * n1z)
    b2 = -big_m * v2 / rc - (fx * n2x + fy * n2y + fz * n2z)
    det = a11 * a22 - a12 * a21
    if det < JAM_DET:
        return -1.0, -1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, det
    big_n1 = (b1 * a22 - a12 * b2) / det
    big_n2 = (a11 * b2 - a21 * b1) / det
    f1x, f1y, f1z = big_n1 * q1x, big_n1 * q1y, big_n1 * q1z
    f2x, f2y, f2z = big_n2 * q2x, big_n2 * q2y, big_n2 * q2z
    # torque of the friction at r_i = -a n_i: -a n_i x f_i
    tqx = -a * ((n1y * f1z - n1z * f1y) + (n2y * f2z - n2z * f2y))
    tqy = -a * ((n1z * f1x - n1x * f1z) + (n2z * f2x - n2x * f2z))
    tqz = -a * ((n1x * f1y - n1y * f1x) + (n2x * f2y - n2y * f2x))
    return (big_n1, big_n2, big_n1 * n1x + big_n2 * n2x + f1x + f2x, big_n1 * n1y + big_n2 * n2y + f1y + f2y,
            big_n1 * n1z + big_n2 * n2z + f1z + f2z, tqx, tqy, tqz, det)


@kernel
def rhs(mode, state, model, ctx, out):
    """d(state)/dt in the given mode (free flight, rolling or sliding on the contact sphere in ``ctx``)."""
    if mode == MODE_FREE:
        derivatives(state, model, out)
        return
    # in enduring contact the Basset force is left out and its history stays reset (salt_core.dynamics)
    for i in range(9, out.shape[0]):
        out[i] = 0.0
    m, m_f, big_m, inertia = mass_properties(model)
    if mode == MODE_GROOVE:
        n1, n2, cfx, cfy, cfz, ctx_, cty, ctz, det = groove_forces(state, model, ctx)
        fx, fy, fz, tx, ty, tz = external_force_torque(state, model)
        out[0] = state[3]
        out[1] = state[4]
        out[2] = state[5]
        out[3] = (fx + cfx) / big_m
        out[4] = (fy + cfy) / big_m
        out[5] = (fz + cfz) / big_m
        out[6] = (tx + ctx_) / inertia
        out[7] = (ty + cty) / inertia
        out[8] = (tz + ctz) / inertia
        return
    a = 0.5 * model[M_D]
    normal, frx, fry, frz, nx, ny, nz, f_roll = contact_forces(mode, state, model, ctx)
    if normal < 0.0:
        normal = 0.0   # the lift-off event ends the mode; never pull the particle onto the sphere
        frx = fry = frz = 0.0
    fx, fy, fz, tx, ty, tz = external_force_torque(state, model)
    out[0] = state[3]
    out[1] = state[4]
    out[2] = state[5]
    out[3] = (fx + normal * nx + frx) / big_m
    out[4] = (fy + normal * ny + fry) / big_m
    out[5] = (fz + normal * nz + frz) / big_m
    # torque of the friction at the contact point r = -a n: r x f = -a n x f
    out[6] = (tx - a * (ny * frz - nz * fry)) / inertia
    out[7] = (ty - a * (nz * frx - nx * frz)) / inertia
    out[8] = (tz - a * (nx * fry - ny * frx)) / inertia


@kernel
def project_onto_contact(mode, state, model, ctx):
    """Remove the drift of a constrained step: centre on the sphere, velocity tangent, rolling without slip."""
    rc = ctx[C_RC]
    if mode == MODE_GROOVE:
        # alternate projections onto the two spheres converge to their intersection circle
        for _ in range(4):
            for c in range(2):
                ox = ctx[C_CX] if c == 0 else ctx[C_C2X]
                oy = ctx[C_CY] if c == 0 else ctx[C_C2Y]
                oz = ctx[C_CZ] if c == 0 else ctx[C_C2Z]
                nx, ny, nz = unit(state[0] - ox, state[1] - oy, state[2] - oz)
                state[0] = ox + rc * nx
                state[1] = oy + rc * ny
                state[2] = oz + rc * nz
        n1x, n1y, n1z = unit(state[0] - ctx[C_CX], state[1] - ctx[C_CY], state[2] - ctx[C_CZ])
        n2x, n2y, n2z = unit(state[0] - ctx[C_C2X], state[1] - ctx[C_C2Y], state[2] - ctx[C_C2Z])
        # the velocity along the groove, t = n1 x n2
        tx, ty, tz = unit(n1y * n2z - n1z * n2y, n1z * n2x - n1x * n2z, n1x * n2y - n1y * n2x)
        vt = state[3] * tx + state[4] * ty + state[5] * tz
        state[3] = vt * tx
        state[4] = vt * ty
        state[5] = vt * tz
        return
    nx = state[0] - ctx[C_CX]
    ny = state[1] - ctx[C_CY]
    nz = state[2] - ctx[C_CZ]
    r = math.sqrt(nx * nx + ny * ny + nz * nz)
    nx /= r
    ny /= r
    nz /= r
    state[0] = ctx[C_CX] + rc * nx
    state[1] = ctx[C_CY] + rc * ny
    state[2] = ctx[C_CZ] + rc * nz
    vn = state[3] * nx + state[4] * ny + state[5] * nz
    state[3] -= vn * nx
    state[4] -= vn * ny
    state[5] -= vn * nz
    if mode == MODE_ROLL:
        a = 0.5 * model[M_D]
        wn = state[6] * nx + state[7] * ny + state[8] * nz
        # w = (w.n) n + (n x v)/a satisfies v = a w x n
        state[6] = wn * nx + (ny * state[5] - nz * state[4]) / a
        state[7] = wn * ny + (nz * state[3] - nx * state[5]) / a
        state[8] = wn * nz + (nx * state[4] - ny * state[3]) / a

