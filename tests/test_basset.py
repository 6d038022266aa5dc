"""The Basset history force (salt_core.dynamics): its exponential-sum kernel, the near-window part, a settling
grain against an independent solution of the integro-differential equation, and the saltation loop with it."""

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from salt_core.dynamics import (N_MODEL, basset_modes, derivatives_py, history_size, hydro_force_torque,
                                with_basset)
from salt_core.motion import mass_properties
from salt_core.params import SaltationParams
from salt_core.reference import replay, jump_differences
from salt_core.saltation import absolute_tolerances, model_vector, simulate

WINDOW, HISTORY = 1e-3, 1.0


def test_the_exponential_sum_is_the_kernel_over_the_represented_history():
    """sum w_k exp(-x_k s) = s^-1/2 from ten windows to a tenth of the history (trapezoid error ~3e-9, slow-end
    truncation ~2 sqrt(1e-6 s/(pi T)) <= 4e-4), and below s^-1/2 only where the window part takes over."""
    w, x, beta = basset_modes(WINDOW, HISTORY)
    for s in np.geomspace(10 * WINDOW, 0.1 * HISTORY, 30):
        assert np.sum(w * np.exp(-x * s)) * math.sqrt(s) == pytest.approx(1.0, abs=5e-4)
    assert np.sum(w * np.exp(-x * 1e-4)) * math.sqrt(1e-4) < 0.5   # inside the window: left to beta
    # beta: the modes cut above 1/(pi window), about the window's part 2 sqrt(window) of the integral
    assert 0.5 * 2 * math.sqrt(WINDOW) < beta < 2 * math.sqrt(WINDOW)
    assert x.max() == pytest.approx(1.0 / (math.pi * WINDOW)) and x.min() <= 1e-6 / HISTORY


@pytest.mark.parametrize("t", [0.01, 0.03, 0.1])
def test_a_steady_relative_acceleration_gives_the_history_integral_2a_sqrt_t(t):
    """du_r/dt = a since 0: the integral is 2 a sqrt(t); the states hold a (1 - exp(-x t))/x and the window adds
    beta a."""
    w, x, beta = basset_modes(WINDOW, HISTORY)
    integral = np.sum(w * (1.0 - np.exp(-x * t)) / x) + beta
    assert integral == pytest.approx(2.0 * math.sqrt(t), rel=1e-3)


def test_bad_window_is_refused():
    with pytest.raises(ValueError, match=r"`basset_window` must be > 0 and below `basset_history` \(got 2 s, 1 s\)"):
        basset_modes(2.0, 1.0)


def _settling(dt, t_end, model, big_m, c_b, weight):
    """Independent solution: M dv/dt = F(v) - W + c_B int_0^t (du_r/dtau)(t - tau)^-1/2 dtau, u_r = -v, by product
    integration on a uniform grid (du_r/dtau constant on each interval, integrated exactly against the kernel),
    implicit in the last interval."""
    n = int(round(t_end / dt))
    v = np.zeros(n + 1)
    for k in range(1, n + 1):
        tk = k * dt
        j = np.arange(k)
        wts = 2.0 * (np.sqrt(tk - j * dt) - np.sqrt(tk - (j + 1) * dt)) / dt
        known = -np.dot(v[1:k] - v[:k - 1], wts[:k - 1]) if k > 1 else 0.0
        vk = v[k - 1]
        for _ in range(60):
            force = hydro_force_torque(0.0, 1.0, 0.0, 0.0, vk, 0.0, 0.0, 0.0, 0.0, model)[1] - weight
            new = v[k - 1] + dt * (force + c_b * known) / (big_m + c_b * wts[k - 1] * dt)
            if abs(new - vk) < 1e-16:
                break
            vk = new
        v[k] = vk
    return v


def test_a_grain_settling_from_rest_matches_an_independent_solution_of_the_history_integral():
    """5 mm quartz from rest in still water: salt_core's equations (modes + window) against a direct product
    integration of the Basset integral. They agree to 1e-3 of the speed at 20-100 ms (the window's steady
    approximation weighs most early), while leaving the Basset force out changes the speed by more than 3 %."""
    p = SaltationParams().replace(flow={"u_star": 0.0}, forces={"basset": True, "magnus": False,
                                                                "shear_lift": False, "spin_torque": False})
    model = model_vector(p)
    assert model.shape[0] > N_MODEL
    d, rho_f, nu = p.particle.diameter, p.fluid.density, p.fluid.kinematic_viscosity
    m, m_f, big_m, inertia = mass_properties(model[:N_MODEL])   # without the window's mass: the solver has it all
    c_b = 1.5 * d * d * math.sqrt(math.pi * rho_f * rho_f * nu)
    t_end = 0.1
    y0 = np.zeros(9 + history_size(model))
    y0[1] = 1.0
    with_h = solve_ivp(derivatives_py, (0, t_end), y0, args=(model,), rtol=1e-10, atol=1e-12, dense_output=True,
                       method="DOP853")
    without = solve_ivp(derivatives_py, (0, t_end), y0[:9], args=(model[:N_MODEL],), rtol=1e-10, atol=1e-12,
                        dense_output=True, method="DOP853")
    dt = 2e-5
    v = _settling(dt, t_end, model, big_m, c_b, (m - m_f) * 9.81)
    for t in (0.02, 0.05, 0.1):
        exact = v[int(round(t / dt))]
        assert with_h.sol(t)[4] == pytest.approx(exact, rel=1e-3)
        assert abs(without.sol(t)[4] / exact - 1.0) > 0.03


def test_with_basset_appends_to_the_model_and_the_history_is_a_velocity_in_the_tolerances():
    p = SaltationParams().replace(forces={"basset": True})
    model = model_vector(p)
    np.testing.assert_array_equal(model[:N_MODEL], model_vector(p.replace(forces={"basset": False})))
    np.testing.assert_array_equal(model, with_basset(model[:N_MODEL], WINDOW, HISTORY))
    n_hist = history_size(model)
    assert n_hist == 3 * len(basset_modes(WINDOW, HISTORY)[0]) and history_size(model[:N_MODEL]) == 0
    atol = absolute_tolerances(p)
    assert atol.shape == (9 + n_hist,) and np.all(atol[9:] == atol[3])


def test_saltation_with_basset_agrees_with_solve_ivp_and_differs_from_without():
    """The compiled loop with the history states (reset at every collision) against the same equations under
    solve_ivp (DOP853, rtol 1e-12, the same beds, resynchronised at collisions): jump length and height to 1e-5."""
    base = SaltationParams().replace(flow={"u_star": 0.1}, start={"velocity_rel": 1.0},
                                     numerics={"max_jumps": 8, "t_max": 100.0})
    p = base.replace(forces={"basset": True})
    for seed in (1, 2):
        run = simulate(p, seed, record_path=False)
        assert run.status == "max_jumps", run.message
        ref = replay(run, method="DOP853", rtol=1e-12, resync=True)
        diff = jump_differences(run, ref)
        assert diff["n"] >= 5 and diff["same_spheres"]
        assert diff["length"].max() < 1e-5 and diff["height"].max() < 1e-5
        # the same first take-off without the history force flies otherwise
        plain = simulate(base, seed, record_path=False)
        assert abs(plain.jump("length")[0] / run.jump("length")[0] - 1.0) > 1e-3


@pytest.mark.filterwarnings("ignore::salt_core.params.PhysicsWarning")
@pytest.mark.parametrize("u_star, d_s, kind", [(0.05, 5e-3, "cubic"), (0.025, 5e-3, "hexagonal"),
                                               (0.2, 1e-3, "hexagonal")])
def test_no_failed_runs_with_basset(u_star, d_s, kind):
    """With the history force on, every run still ends with a physical status. A run at 0.05 m/s once cycled
    through zero-time contacts to the collision cap: free flight carried the window's mass and enduring contact
    did not, so each took the other's way out. Seed 34 at 0.05 m/s (cubic) once clung to Re = 1000 in free flight
    and was switched between the drag's branches 299 421 times, 4e-14 s apart, to the step budget: the branch is now
    held there until Re leaves the band around 1000 (salt_core.trajectory.DRAG_HOLD_BAND)."""
    p = SaltationParams().replace(flow={"u_star": u_star}, particle={"diameter": d_s}, bed={"kind": kind},
                                  forces={"basset": True}, start={"velocity_rel": 1.0},
                                  numerics={"max_jumps": 30, "t_max": 10.0})
    statuses = [simulate(p, seed, record_path=False).status for seed in range(40)]
    assert "failed" not in statuses
