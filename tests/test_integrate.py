"""The Dormand–Prince 5(4) stepper of salt_core.integrate on a problem with a known solution.

The problem: a sphere falling from rest in still water under the drag law "yade-hydro", C_D = 0.44 + 24.4/Re,
whose force is linear plus quadratic in the speed, F = (pi/8) rho_f d (24.4 nu + 0.44 d |v|) |v|. Vertical fall:

    dw/dt = g' - k1 w - k2 w^2,   w = -v_y,   g' = (m - m_f) g / M,   k1 = 24.4 (pi/8) rho_f nu d / M,
                                              k2 = 0.44 (pi/8) rho_f d^2 / M,   M = m + C_m m_f,

a Riccati equation with constant coefficients. With w+ > 0 > w- the roots of g' - k1 w - k2 w^2 and
r(t) = (w+/w-) exp(-k2 (w+ - w-) t), the solution from rest is

    w(t) = (w+ - r w-)/(1 - r),      depth s(t) = w+ t + ln((1 - r)/(1 - w+/w-)) / k2,

smooth and not polynomial, so a Runge–Kutta method shows its true order on it.
"""

import math

import numpy as np
import pytest

from salt_core.dynamics import pack_model
from salt_core.forces import DRAG_YADE_HYDRO
from salt_core.integrate import (E, ERROR_ORDER, ORDER, dense_coefficients, dense_eval, dense_state, dp5_step,
                                  error_scales, next_step_size)
from salt_core.motion import MODE_FREE, N_CTX, mass_properties, rhs

D, RHO_S, RHO_F, NU, G = 5e-3, 2650.0, 998.2, 1.004e-6, 9.81
Y0 = 0.1   # release height [m]


def fall_model():
    """Model vector: the sphere of the saltation defaults in still water, drag law yade-hydro, no spin."""
    return pack_model(d=D, rho_s=RHO_S, rho_f=RHO_F, nu=NU, gravity=(0.0, -G, 0.0), u_star=0.0, y_ref=0.0,
                      y_r=1e-4, drag_law=DRAG_YADE_HYDRO)


def fall_closed_form(model, t):
    """(depth [m], downward speed [m/s]) at time ``t`` [s] after release from rest (module docstring)."""
    m, m_f, big_m, inertia = mass_properties(model)
    d, rho_f, nu, g = model[0], model[2], model[3], -model[5]
    g1 = (m - m_f) * g / big_m
    k1 = 24.4 * math.pi / 8.0 * rho_f * nu * d / big_m
    k2 = 0.44 * math.pi / 8.0 * rho_f * d * d / big_m
    root = math.sqrt(k1 * k1 + 4.0 * k2 * g1)
    w_plus, w_minus = (-k1 + root) / (2.0 * k2), (-k1 - root) / (2.0 * k2)
    c = w_plus / w_minus
    r = c * np.exp(-k2 * (w_plus - w_minus) * t)
    return w_plus * t + np.log((1.0 - r) / (1.0 - c)) / k2, (w_plus - r * w_minus) / (1.0 - r)


def exact_state(model, t):
    depth, speed = fall_closed_form(model, t)
    return np.array([0.0, Y0 - depth, 0.0, 0.0, -speed, 0.0, 0.0, 0.0, 0.0])


class Stepper:
    """Buffers for dp5_step in free flight."""

    def __init__(self, model):
        self.model = model
        self.ctx = np.zeros(N_CTX)
        self.K = np.empty((7, 9))
        self.work = np.empty(9)
        self.f0 = np.empty(9)
        self.atol = np.ones(9)

    def step(self, y, h, rtol=0.0):
        """One step of size h [s] from y; returns (y_new, error norm). atol = 1, rtol = 0: absolute error."""
        rhs(MODE_FREE, y, self.model, self.ctx, self.f0)
        y_new = np.empty(9)
        err = dp5_step(MODE_FREE, y, self.f0, h, self.model, self.ctx, self.atol, rtol, self.K, y_new, self.work)
        return y_new, err


def test_closed_form_solves_the_equation_of_motion():
    """The closed form is the solution of salt_core's own right-hand side (so the tests below test the stepper)."""
    model = fall_model()
    ctx, out = np.zeros(N_CTX), np.empty(9)
    for t in (0.0, 0.01, 0.05, 0.2):
        y = exact_state(model, t)
        rhs(MODE_FREE, y, model, ctx, out)
        eps = 1e-6
        dvdt = (exact_state(model, t + eps)[4] - exact_state(model, max(t - eps, 0.0))[4]) / (
            t + eps - max(t - eps, 0.0))
        assert out[4] == pytest.approx(dvdt, rel=1e-6, abs=1e-6)
        assert out[1] == y[4]
        assert np.all(out[[0, 2, 3, 5, 6, 7, 8]] == 0.0)


def _global_error(model, n, t_end=0.1):
    st = Stepper(model)
    y = exact_state(model, 0.0)
    h = t_end / n
    for _ in range(n):
        y, _ = st.step(y, h)
    exact = exact_state(model, t_end)
    return max(abs(y[1] - exact[1]) / 0.01, abs(y[4] - exact[4]) / 0.5)


def test_fixed_steps_converge_at_order_five():
    model = fall_model()
    errors = [_global_error(model, n) for n in (32, 64, 128)]
    orders = [math.log2(a / b) for a, b in zip(errors, errors[1:])]
    assert ORDER == 5
    assert 1e-15 < errors[-1] < 1e-12   # well above round-off: the ratios measure truncation
    for p in orders:
        assert abs(p - ORDER) < 0.3, (errors, orders)


def test_dense_output_is_fourth_order_inside_a_step():
    """Local error of the continuous extension at s = 0.3 and 0.7 shrinks as h^5 (an order-4 interpolant).

    Errors are scaled per component (position by 1 cm, velocity by 0.5 m/s) and the largest is taken."""
    model = fall_model()
    st = Stepper(model)
    t0 = 0.02
    y0 = exact_state(model, t0)
    out = np.empty(9)
    for s in (0.3, 0.7):
        errs = []
        for h in (0.01, 0.005, 0.0025):
            st.step(y0, h)
            dense_state(y0, h, st.K, s, out)
            errs.append(np.max(np.abs(out - exact_state(model, t0 + s * h)) / [1, 0.01, 1, 1, 0.5, 1, 1, 1, 1]))
        slopes = [math.log2(a / b) for a, b in zip(errs, errs[1:])]
        for p in slopes:
            assert abs(p - 5.0) < 0.4, (s, errs, slopes)   # local error h^(4+1) of an order-4 interpolant
        # the ends of the interpolant are the step's ends
        dense_state(y0, h, st.K, 0.0, out)
        assert np.array_equal(out, y0)


def test_dense_output_ends_at_the_fifth_order_solution():
    model = fall_model()
    st = Stepper(model)
    y0 = exact_state(model, 0.01)
    y_new, _ = st.step(y0, 0.01)
    out = np.empty(9)
    dense_state(y0, 0.01, st.K, 1.0, out)
    assert np.allclose(out, y_new, rtol=1e-14, atol=1e-16)


def test_error_estimate_is_that_of_the_embedded_fourth_order_solution():
    """The estimate scales as h^(ERROR_ORDER + 1) and approaches the true local error of the 4th-order solution."""
    model = fall_model()
    st = Stepper(model)
    t0 = 0.02
    y0 = exact_state(model, t0)
    ests, ratios = [], []
    for h in (0.005, 0.0025, 0.00125):
        y_new, err = st.step(y0, h)
        ests.append(err)
        # the 4th-order solution is y_new minus the difference the estimate is made of
        y4 = y_new - h * (E @ st.K)
        true4 = np.sqrt(np.mean((y4 - exact_state(model, t0 + h)) ** 2))
        ratios.append(err / true4)
    slopes = [math.log2(a / b) for a, b in zip(ests, ests[1:])]
    assert ERROR_ORDER == 4
    # the slope falls to its asymptotic value as h shrinks (5.4 at 5 ms, 5.0 at 2.5 ms on this problem)
    assert abs(slopes[-1] - (ERROR_ORDER + 1)) < 0.3, (ests, slopes)
    assert slopes[0] > slopes[-1]
    assert abs(ratios[-1] - 1.0) < 0.05 and abs(ratios[-2] - 1.0) < 0.1, ratios


def test_last_stage_is_the_derivative_at_the_new_point():
    """First-same-as-last: K[6] = f(y_new) exactly, so the next step needs no new evaluation at its start."""
    model = fall_model()
    st = Stepper(model)
    y_new, _ = st.step(exact_state(model, 0.01), 0.005)
    f = np.empty(9)
    rhs(MODE_FREE, y_new, model, st.ctx, f)
    assert np.array_equal(st.K[6], f)


def test_error_norm_is_the_scaled_rms():
    """err = sqrt(mean((h E.K / (atol + rtol Y))^2)), per component, with the scales of error_scales."""
    model = fall_model()
    st = Stepper(model)
    y0 = exact_state(model, 0.01)
    rtol = 1e-3
    st.atol = np.full(9, 1e-9)
    y_new, err = st.step(y0, 0.01, rtol=rtol)
    scale = error_scales(y0, y_new, st.atol, rtol)
    assert err == pytest.approx(np.sqrt(np.mean((0.01 * (E @ st.K) / scale) ** 2)), rel=1e-12)


def test_error_scales_measure_the_vertical_on_its_own_and_the_horizontal_plane_without_axes():
    """y, v_y and the spin against their own size; x, z against the larger of the height and the horizontal
    displacement, v_x, v_z against the horizontal speed: the same scales whatever the horizontal axes' direction
    and origin."""
    atol = np.full(9, 1e-12)
    rtol = 1e-6
    y0 = np.array([1.0, 0.004, -2.0, 0.3, -0.05, 0.0, 1.0, -2.0, 3.0])
    y1 = np.array([1.003, 0.003, -1.996, 0.6, 0.02, 0.8, -4.0, 1.0, 0.5])
    s = error_scales(y0, y1, atol, rtol)
    np.testing.assert_allclose(s[[1, 4, 6, 7, 8]] - 1e-12, 1e-6 * np.array([0.004, 0.05, 4.0, 2.0, 3.0]), rtol=1e-12)
    np.testing.assert_allclose(s[[0, 2]] - 1e-12, 1e-6 * 0.005, rtol=1e-12)        # |(0.003, 0.004)| > height
    np.testing.assert_allclose(s[[3, 5]] - 1e-12, 1e-6 * 1.0, rtol=1e-12)          # |(0.6, 0.8)|
    # turned about the vertical and moved far downstream: the same scales
    c, sn = math.cos(0.7), math.sin(0.7)
    turn = np.eye(9)
    for a, b in ((0, 2), (3, 5), (6, 8)):
        turn[a, a], turn[a, b], turn[b, a], turn[b, b] = c, -sn, sn, c
    shift = np.array([500.0, 0.0, -30.0, 0, 0, 0, 0, 0, 0])
    s_turned = error_scales(turn @ y0 + shift, turn @ y1 + shift, atol, rtol)
    np.testing.assert_allclose(s_turned[[0, 1, 2, 3, 4, 5, 7]], s[[0, 1, 2, 3, 4, 5, 7]], rtol=1e-9)
    # a step that moves less than the height is measured against the height
    y1_short = y0.copy()
    y1_short[0] += 1e-4
    assert error_scales(y0, y1_short, atol, rtol)[0] == pytest.approx(1e-12 + 1e-6 * 0.004, rel=1e-12)


@pytest.mark.parametrize("err, factor", [(0.0, 5.0), (1.0, 0.9), (1e12, 0.2), (1e-12, 5.0),
                                         ((0.9 / 2.0) ** 5, 2.0), ((0.9 / 0.5) ** 5, 0.5)])
def test_next_step_size(err, factor):
    """h_new = h min(5, max(0.2, 0.9 err^(-1/5))): safety 0.9, growth limited to [0.2, 5]."""
    assert next_step_size(1e-3, err) == pytest.approx(factor * 1e-3, rel=1e-12)


def test_dense_coefficients_evaluate_the_same_interpolant():
    """dense_coefficients + dense_eval (the kernel's way: once per step, then many points) give dense_state's
    values to round-off, and a 9-component output takes the first nine of a longer state."""
    model = fall_model()
    st = Stepper(model)
    y0 = exact_state(model, 0.01)
    st.step(y0, 0.01)
    Q = np.empty((9, 4))
    dense_coefficients(0.01, st.K, Q)
    a, b = np.empty(9), np.empty(9)
    for s in np.linspace(0.0, 1.0, 11):
        dense_state(y0, 0.01, st.K, s, a)
        dense_eval(y0, Q, s, b)
        np.testing.assert_allclose(b, a, rtol=1e-14, atol=1e-16)
    longer = np.concatenate([y0, [1.0, 2.0]])
    q_long = np.vstack([Q, np.zeros((2, 4))])
    dense_eval(longer, q_long, 0.5, b)
    dense_state(y0, 0.01, st.K, 0.5, a)
    np.testing.assert_allclose(b, a, rtol=1e-14, atol=1e-16)
