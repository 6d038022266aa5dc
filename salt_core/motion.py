"""Right-hand sides of the motion: free flight, and enduring contact (rolling or sliding) on one bed sphere.

Free flight is :func:`salt_core.dynamics.derivatives`. In enduring contact the particle centre moves on the sphere
of radius R_c = (d_s + d_b)/2 around the bed-sphere centre c, n = (r - c)/R_c, contact point at -a n (a = d_s/2).
With the external force F (hydrodynamic + submerged weight [+ fluid acceleration]), torque T, translational mass
M = m + C_m m_f and inertia I = m d_s^2/10, the normal force N and the friction force f follow from

    M dv/dt = F + N n + f,     I dw/dt = T - a n x f,
    dv/dt . n = -|v|^2/R_c                         (the centre stays on the sphere),
    d/dt (v - a w x n) = 0                         (rolling: the contact point does not slip),

which gives N = -M |v|^2/R_c - F.n and, rolling, f = [-F_t/M + a (T x n)/I + a (w x v)_t/R_c] / (1/M + a^2/I).
Rolling holds while |f| <= mu N; otherwise the particle slides with f = -mu N u_c/|u_c| (u_c the slip velocity of
the contact point). N <= 0 ends the contact (lift-off). The context vector ``ctx`` carries the contact data.
"""

import math

from salt_core._jit import kernel
from salt_core.dynamics import (M_ADDED_MASS_ON, M_C_M, M_D, M_GX, M_GY, M_GZ, M_RHO_F, M_RHO_S, derivatives,
                                hydro_force_torque, _fluid_accel_force_x)

MODE_FREE = 0
MODE_ROLL = 1
MODE_SLIDE = 2

# context vector layout
C_CX = 0      # contact bed-sphere centre [m]
C_CY = 1
C_CZ = 2
C_RC = 3      # contact distance (d_s + d_b)/2 [m]
C_MU = 4      # friction coefficient
N_CTX = 5


@kernel
def mass_properties(model):
    """(m, m_f, M, I): particle and displaced-fluid mass, translational mass with added mass, inertia."""
    d = model[M_D]
    vol = math.pi * d * d * d / 6.0
    m = model[M_RHO_S] * vol
    m_f = model[M_RHO_F] * vol
    c_m = model[M_C_M] if model[M_ADDED_MASS_ON] != 0.0 else 0.0
    return m, m_f, m + c_m * m_f, 0.1 * m * d * d


@kernel
def external_force_torque(state, model):
    """Hydrodynamic force + submerged weight [+ fluid-acceleration term] [N], and the fluid torque [N m]."""
    fx, fy, fz, tx, ty, tz = hydro_force_torque(state[0], state[1], state[2], state[3], state[4], state[5],
                                                state[6], state[7], state[8], model)
    m, m_f, big_m, inertia = mass_properties(model)
    c_m = model[M_C_M] if model[M_ADDED_MASS_ON] != 0.0 else 0.0
    fx += _fluid_accel_force_x(state[1], state[4], c_m, m_f, model)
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
    # sliding: Coulomb friction against the slip velocity of the contact point u_c = v - a w x n
    ucx = vx - a * (wy * nz - wz * ny)
    ucy = vy - a * (wz * nx - wx * nz)
    ucz = vz - a * (wx * ny - wy * nx)
    ucn = ucx * nx + ucy * ny + ucz * nz
    ucx -= ucn * nx
    ucy -= ucn * ny
    ucz -= ucn * nz
    uc = math.sqrt(ucx * ucx + ucy * ucy + ucz * ucz)
    if uc == 0.0 or normal <= 0.0:
        return normal, 0.0, 0.0, 0.0, nx, ny, nz, f_roll
    k = -ctx[C_MU] * normal / uc
    return normal, k * ucx, k * ucy, k * ucz, nx, ny, nz, f_roll


@kernel
def rhs(mode, state, model, ctx, out):
    """d(state)/dt in the given mode (free flight, rolling or sliding on the contact sphere in ``ctx``)."""
    if mode == MODE_FREE:
        derivatives(state, model, out)
        return
    m, m_f, big_m, inertia = mass_properties(model)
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

