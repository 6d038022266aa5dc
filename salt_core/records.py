"""The loop's records: collisions, jumps, path points, and the run's final state.

Rows follow the layouts of :mod:`salt_core.layouts`. A jump runs from a take-off (the last collision of a bed entry,
or a lift-off from enduring contact) to the first collision of a later entry, and counts only if the particle left
the bed zone in between; its height is the highest centre minus (d_s + d_b)/2, i.e. the highest particle bottom
above the mean sphere top.
"""

import math

from salt_core._jit import kernel
from salt_core.layouts import (COLL_MODE, COLL_NX, COLL_NY, COLL_NZ, COLL_RESTITUTION, COLL_SECTOR,
                               COLL_SIMULTANEOUS, COLL_SPHERE, COLL_T, COLL_VX, COLL_VX_AFTER, COLL_WX,
                               COLL_WX_AFTER, COLL_X, COLL_Y, COLL_Z, ENTRY_ENDED, ENTRY_OPEN, JUMP_DURATION,
                               JUMP_HEIGHT, JUMP_IMPACT_ANGLE, JUMP_LATERAL_SHIFT, JUMP_LENGTH, JUMP_MEAN_VELOCITY,
                               JUMP_REBOUND_ANGLE, JUMP_SECTOR, JUMP_T_END, JUMP_T_START, JUMP_TAKEOFF_COLLISIONS,
                               JUMP_X_END, JUMP_X_START, MODE_FREE, MODE_ROLL, MODE_SLIDE, RUNNING, SECT_COLLISIONS,
                               SECT_OUTCOME)


@kernel
def record_collisions(st, coll, touch, ids, normals, n_t, y, v_in, w_in, v_out, w_out, e):
    """One row per sphere ``touch[:n_t]`` (window indices; ``ids`` gives their numbers in the entry's sector) of a
    collision at ``y``; returns False if the buffer is full."""
    if coll.shape[0] == 0:   # not kept: counted
        st.n_coll += n_t
        return True
    if st.n_coll + n_t > coll.shape[0]:
        return False
    for p in range(n_t):
        row = coll[st.n_coll]
        row[COLL_T] = st.t
        row[COLL_SECTOR] = st.sector
        row[COLL_SPHERE] = ids[touch[p]]
        row[COLL_NX] = normals[p, 0]
        row[COLL_NY] = normals[p, 1]
        row[COLL_NZ] = normals[p, 2]
        row[COLL_X] = y[0]
        row[COLL_Y] = y[1]
        row[COLL_Z] = y[2]
        for i in range(3):
            row[COLL_VX + i] = v_in[i]
            row[COLL_WX + i] = w_in[i]
            row[COLL_VX_AFTER + i] = v_out[i]
            row[COLL_WX_AFTER + i] = w_out[i]
        row[COLL_SIMULTANEOUS] = n_t
        row[COLL_RESTITUTION] = e
        row[COLL_MODE] = st.mode
        st.n_coll += 1
    return True


@kernel
def record_jump(st, jumps, y, v_in, d_s, d_b):
    """The jump that ends at this landing (``y``, incoming velocity ``v_in``), from the recorded take-off."""
    if st.n_jumps < jumps.shape[0]:
        jr = jumps[st.n_jumps]
        t = st.t
        jr[JUMP_T_START] = st.to_t
        jr[JUMP_T_END] = t
        jr[JUMP_X_START] = st.to_x
        jr[JUMP_X_END] = y[0]
        jr[JUMP_LENGTH] = y[0] - st.to_x
        jr[JUMP_LATERAL_SHIFT] = y[2] - st.to_z
        jr[JUMP_DURATION] = t - st.to_t
        jr[JUMP_HEIGHT] = st.max_y - 0.5 * d_s - 0.5 * d_b
        jr[JUMP_MEAN_VELOCITY] = (y[0] - st.to_x) / (t - st.to_t)
        jr[JUMP_IMPACT_ANGLE] = math.degrees(math.atan2(-v_in[1], math.hypot(v_in[0], v_in[2])))
        jr[JUMP_REBOUND_ANGLE] = math.degrees(math.atan2(st.to_vy, math.hypot(st.to_vx, st.to_vz)))
        jr[JUMP_TAKEOFF_COLLISIONS] = st.to_entry_coll
        jr[JUMP_SECTOR] = st.sector
    st.n_jumps += 1


# collisions in a row within RATTLE_MOVE d_s of each other after which the particle rattles in place (a pocket, a
# wedge): however slowly the bouncing dies away (e near 1, a flow that feeds it), it is a contact
RATTLE_MOVE = 1e-2
MAX_RATTLE = 32


@kernel
def count_near(x, z, n, y, radius):
    """One more collision, at ``y``, counted from an anchor (x, z) [m] that ``n`` collisions stayed within
    horizontal ``radius`` [m] of: the anchor and count after it, (x, z, n), started again at ``y`` when it lies
    farther (or no collision was counted yet)."""
    if n == 0 or (y[0] - x) ** 2 + (y[2] - z) ** 2 > radius * radius:
        return y[0], y[2], 1
    return x, z, n + 1


@kernel
def rattles(st, y, d_s):
    """Count a collision at ``y``; whether the last MAX_RATTLE collisions all came within RATTLE_MOVE d_s [m] of
    the first of them."""
    st.rattle_x, st.rattle_z, st.rattle_n = count_near(st.rattle_x, st.rattle_z, st.rattle_n, y, RATTLE_MOVE * d_s)
    return st.rattle_n >= MAX_RATTLE


@kernel
def bouncing_in_place(st, y, d_b, max_collisions, collapse_dt):
    """Count a collision at ``y`` (time ``st.t``); whether more than ``max_collisions`` collisions came while the
    particle travelled less than ``d_b`` [m], on average faster than one per ``collapse_dt`` [s]: collisions
    without time passing that no contact mode took over (a safety limit; never one on the length of a bed entry).
    Bounces that take time, a grain the flow keeps rattling in a pocket, are motion: the count starts again once
    that much time has passed."""
    if st.t - st.anchor_t > max_collisions * collapse_dt:
        st.anchor_coll = 0
    st.anchor_x, st.anchor_z, st.anchor_coll = count_near(st.anchor_x, st.anchor_z, st.anchor_coll, y, d_b)
    if st.anchor_coll == 1:
        st.anchor_t = st.t
    return st.anchor_coll > max_collisions


@kernel
def record_takeoff(st, y):
    """The state ``y`` at time ``st.t`` is the take-off of the next jump."""
    st.to_t = st.t
    st.to_x = y[0]
    st.to_z = y[2]
    st.to_vx = y[3]
    st.to_vy = y[4]
    st.to_vz = y[5]
    st.max_y = y[1]


@kernel(inline=True)
def account(st, t, x):
    """The motion since the last account, to ``t`` [s] and the streamwise position ``x`` [m], goes to the regime
    of the present mode and zone (:data:`salt_core.layouts.REGIMES`)."""
    dt = t - st.t_acc
    dx = x - st.x_acc
    if st.resting:
        st.t_rest += dt
        st.x_rest += dx
    elif st.mode == MODE_FREE:
        if st.in_zone:
            st.t_hops += dt
            st.x_hops += dx
        else:
            st.t_flight += dt
            st.x_flight += dx
    elif st.mode == MODE_ROLL:
        st.t_rolling += dt
        st.x_rolling += dx
    elif st.mode == MODE_SLIDE:
        st.t_sliding += dt
        st.x_sliding += dx
    else:
        st.t_groove += dt
        st.x_groove += dx
    st.t_acc = t
    st.x_acc = x


@kernel(inline=True)
def record_path_point(st, path, t, y):
    """A path point (t, x, y, z), while the buffer has room."""
    if st.n_path < path.shape[0]:
        path[st.n_path, 0] = t
        path[st.n_path, 1] = y[0]
        path[st.n_path, 2] = y[1]
        path[st.n_path, 3] = y[2]
        st.n_path += 1


@kernel
def finish_run(st, sects, jumps, y, final):
    """Close the open entry, account the motion to its end, and store the final time and state in ``final`` (t,
    then the nine of the state)."""
    if st.status != RUNNING and st.sector >= 0 and sects[st.entry_row, SECT_OUTCOME] == ENTRY_OPEN:
        sects[st.entry_row, SECT_OUTCOME] = ENTRY_ENDED
        sects[st.entry_row, SECT_COLLISIONS] = st.entry_coll
    account(st, st.t, y[0])
    final[0] = st.t
    for i in range(9):
        final[1 + i] = y[i]
