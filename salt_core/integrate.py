"""Dormand–Prince 5(4) stepper with 4th-order dense output, for the 9-component saltation state.

The method is the tableau of Dormand & Prince (1980) with the continuous extension used by SciPy's RK45
(Shampine 1986), kept here as data. A step is a pure function of (mode, y, f0, h): it fills the stage array ``K``
(7 x 9; K[6] is f at the new point, first-same-as-last) and the new state, and returns the scaled RMS error norm.
Events are located by root-finding on the dense output between the two ends of an accepted step
(:func:`dense_coefficients` once per step, then :func:`dense_eval` at each trial point).
"""

import math

import numpy as np

from salt_core._jit import kernel
from salt_core.dynamics import derivatives
from salt_core.motion import MODE_FREE, rhs

ORDER = 5
ERROR_ORDER = 4

A = np.array([
    [0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
    [1 / 5, 0.0, 0.0, 0.0, 0.0, 0.0],
    [3 / 40, 9 / 40, 0.0, 0.0, 0.0, 0.0],
    [44 / 45, -56 / 15, 32 / 9, 0.0, 0.0, 0.0],
    [19372 / 6561, -25360 / 2187, 64448 / 6561, -212 / 729, 0.0, 0.0],
    [9017 / 3168, -355 / 33, 46732 / 5247, 49 / 176, -5103 / 18656, 0.0],
])
B = np.array([35 / 384, 0.0, 500 / 1113, 125 / 192, -2187 / 6784, 11 / 84, 0.0])
# difference between the 5th- and the embedded 4th-order weights
E = np.array([71 / 57600, 0.0, -71 / 16695, 71 / 1920, -17253 / 339200, 22 / 525, -1 / 40])
# dense output: y(t0 + s h) = y0 + h sum_i K_i sum_j P[i, j] s^(j+1)
P = np.array([
    [1.0, -8048581381 / 2820520608, 8663915743 / 2820520608, -12715105075 / 11282082432],
    [0.0, 0.0, 0.0, 0.0],
    [0.0, 131558114200 / 32700410799, -68118460800 / 10900136933, 87487479700 / 32700410799],
    [0.0, -1754552775 / 470086768, 14199869525 / 1410260304, -10690763975 / 1880347072],
    [0.0, 127303824393 / 49829197408, -318862633887 / 49829197408, 701980252875 / 199316789632],
    [0.0, -282668133 / 205662961, 2019193451 / 616988883, -1453857185 / 822651844],
    [0.0, 40617522 / 29380423, -110615467 / 29380423, 69997945 / 29380423],
])

N_STATE = 9   # the state without Basset history; with it the arrays are longer (their shapes count)


@kernel(inline=True)
def _stage_derivative(mode, y, model, ctx, out):
    """f(y) of one stage (:func:`salt_core.motion.rhs`), with free flight's right-hand side compiled into the step
    itself: it runs six times a step."""
    if mode == MODE_FREE:
        derivatives(y, model, out)
    else:
        rhs(mode, y, model, ctx, out)


@kernel
def dp5_step(mode, y, f0, h, model, ctx, atol, rtol, K, y_new, work):
    """One Dormand–Prince step of size ``h`` from ``y`` (f0 = f(y)). Returns the scaled RMS error norm.

    ``K`` (7, 9) receives the stages (K[6] = f(y_new)), ``y_new`` (9,) the 5th-order solution; ``work`` (9,) is
    scratch. The error of component i is scaled by atol[i] + rtol Y_i (:func:`error_scales`): Y_i = max(|y_i|,
    |y_new_i|) for the height y, the vertical velocity, the spin and the Basset history; the horizontal plane has
    no preferred axis and no origin, so its components are measured against lengths that have none either:
    x and z against the larger of the height and the step's horizontal displacement, v_x and v_z against the
    horizontal speed. (Scaled by |x| the tolerance grew with the distance travelled: at jump 60, 6 m downstream, a
    near-grazing landing was off by 1.3e-5 of the jump length. Scaled by their own |Δz| and |v_z|, the lateral
    components, near zero, held a third of the steps at the absolute tolerance.)
    """
    n = y.shape[0]
    for i in range(n):
        K[0, i] = f0[i]
    for s in range(1, 6):
        for i in range(n):
            acc = 0.0
            for j in range(s):
                acc += A[s, j] * K[j, i]
            work[i] = y[i] + h * acc
        _stage_derivative(mode, work, model, ctx, K[s])
    for i in range(n):
        acc = 0.0
        for j in range(6):
            acc += B[j] * K[j, i]
        y_new[i] = y[i] + h * acc
    _stage_derivative(mode, y_new, model, ctx, K[6])
    length, speed = _horizontal_scales(y, y_new)
    # two partial sums and 1/n: the norm's additions and division lie on the path to the next step's size
    err2 = 0.0
    err2_odd = 0.0
    for i in range(n):
        acc = 0.0
        for j in range(7):
            acc += E[j] * K[j, i]
        q = h * acc / (atol[i] + rtol * _error_size(y, y_new, i, length, speed))
        if i % 2 == 0:
            err2 += q * q
        else:
            err2_odd += q * q
    return math.sqrt((err2 + err2_odd) * (1.0 / n))


@kernel(inline=True)
def _horizontal_scales(y, y_new):
    """The horizontal plane's error lengths: (the larger of the height and the horizontal displacement [m], the
    larger horizontal speed of the two ends [m/s])."""
    dx = y_new[0] - y[0]
    dz = y_new[2] - y[2]
    length = max(math.sqrt(dx * dx + dz * dz), abs(y[1]), abs(y_new[1]))
    speed = math.sqrt(max(y[3] * y[3] + y[5] * y[5], y_new[3] * y_new[3] + y_new[5] * y_new[5]))
    return length, speed


@kernel(inline=True)
def _error_size(y, y_new, i, length, speed):
    """Y_i of the error scale atol[i] + rtol Y_i of component ``i`` (see :func:`dp5_step`)."""
    if i == 0 or i == 2:
        return length
    if i == 3 or i == 5:
        return speed
    return max(abs(y[i]), abs(y_new[i]))


def error_scales(y, y_new, atol, rtol):
    """The per-component error scales atol + rtol Y of a step from ``y`` to ``y_new`` (see :func:`dp5_step`), as an
    array: the scale each component of the error estimate is divided by."""
    y = np.asarray(y, dtype=float)
    y_new = np.asarray(y_new, dtype=float)
    length, speed = _horizontal_scales(y, y_new)
    return np.array([atol[i] + rtol * _error_size(y, y_new, i, length, speed) for i in range(y.shape[0])])


@kernel
def _dense_coefficients_of(h, K, i):
    """Coefficients (c1, c2, c3, c4) of component ``i``: y_i(s) = y0_i + c1 s + c2 s^2 + c3 s^3 + c4 s^4."""
    c1 = 0.0
    c2 = 0.0
    c3 = 0.0
    c4 = 0.0
    for j in range(7):
        c1 += K[j, i] * P[j, 0]
        c2 += K[j, i] * P[j, 1]
        c3 += K[j, i] * P[j, 2]
        c4 += K[j, i] * P[j, 3]
    return h * c1, h * c2, h * c3, h * c4


@kernel
def dense_component(y0, h, K, s, i):
    """Component ``i`` of the dense output at the fraction ``s`` in [0, 1] of the step."""
    c1, c2, c3, c4 = _dense_coefficients_of(h, K, i)
    return y0[i] + s * (c1 + s * (c2 + s * (c3 + s * c4)))


@kernel
def dense_state(y0, h, K, s, out):
    """The whole state at the fraction ``s`` of the step, into ``out``."""
    for i in range(out.shape[0]):
        out[i] = dense_component(y0, h, K, s, i)


@kernel
def dense_coefficients(h, K, Q):
    """The dense-output polynomial of a step, into ``Q`` (9, 4), for many evaluations by :func:`dense_eval`."""
    dense_coefficients_rows(h, K, Q, Q.shape[0])


@kernel
def dense_coefficients_rows(h, K, Q, n):
    """The rows 0..n-1 of :func:`dense_coefficients` (a use that reads only the first n components)."""
    for i in range(n):
        Q[i, 0], Q[i, 1], Q[i, 2], Q[i, 3] = _dense_coefficients_of(h, K, i)


@kernel(inline=True)
def dense_eval(y0, Q, s, out):
    """The state at the fraction ``s`` of the step whose coefficients :func:`dense_coefficients` gave, into ``out``
    (its first ``out.shape[0]`` components: events need only the first nine). Inlined, as the event functions are:
    the locators call it at every iteration."""
    for i in range(out.shape[0]):
        out[i] = y0[i] + s * (Q[i, 0] + s * (Q[i, 1] + s * (Q[i, 2] + s * Q[i, 3])))


@kernel
def next_step_size(h, err):
    """Standard step-size update with safety factor 0.9, growth limited to [0.2, 5]."""
    if err == 0.0:
        return 5.0 * h
    factor = 0.9 * err ** (-1.0 / ORDER)
    return h * min(5.0, max(0.2, factor))


@kernel(inline=True)
def illinois_update(s, g, on_start_side, sa, ga, sb, gb, side):
    """One Illinois step of a root bracket [sa, sb] with values ga, gb: the new iterate ``s`` (value ``g``) replaces
    the end on its side (``on_start_side``: sa's), and the value kept at the other end is halved when that end
    stayed twice in a row (``side`` remembers which end moved last, -1 sa, +1 sb). Returns (sa, ga, sb, gb, side)."""
    if on_start_side:
        sa, ga = s, g
        if side == -1:
            gb *= 0.5
        side = -1
    else:
        sb, gb = s, g
        if side == 1:
            ga *= 0.5
        side = 1
    return sa, ga, sb, gb, side
