"""Collision resolution (docs/model.md §4): Walton's law for one contact, the multi-contact rule, wet restitution.

Every test asserts a known answer or an invariant derived in ``salt_core/collision.py``'s docstring:
the contact-velocity map ``u_n' = -e u_n``, ``u_t' = -beta u_t``; the exact energy change; angular momentum about the
contact point; the stick/slide transition; Coulomb's bound; vertical rebound ``v' = e v`` from symmetric pockets.
"""

import itertools
import json
import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from salt_core import collision as col
from salt_core.collision import (
    CONVERGED,
    ENERGY_CAPPED,
    NOT_CONVERGED,
    REGIME_SEPARATING,
    REGIME_SLIDING,
    REGIME_STICKING,
    impact_stokes,
    kinetic_energy,
    resolve_contacts,
    transition_angle,
    walton_single,
    wet_restitution,
)

REPO = Path(__file__).resolve().parents[1]
A = 0.5e-3  # particle radius [m] (d_s = 1 mm)
E_DEF, MU_DEF, B0_DEF = 0.65, 0.1, 0.0
TOL = 1e-14
MAX_ITER = 5000

SETTINGS = settings(max_examples=200, deadline=None)

# ---------------------------------------------------------------- helpers


def _unit(x):
    x = np.asarray(x, dtype=float)
    return x / np.linalg.norm(x)


def contact_velocity(v, w, n, a):
    """u_c = v + w x (-a n)."""
    return np.asarray(v) - a * np.cross(w, n)


def walton(v, w, n, a=A, e=E_DEF, mu=MU_DEF, beta0=B0_DEF):
    out = walton_single(v[0], v[1], v[2], w[0], w[1], w[2], n[0], n[1], n[2], a, e, mu, beta0)
    return np.array(out[:3]), np.array(out[3:6]), out[6]


def resolve(v, w, normals, a=A, e=E_DEF, mu=MU_DEF, beta0=B0_DEF, tol=TOL, max_iter=MAX_ITER):
    normals = np.ascontiguousarray(normals, dtype=float)
    ov = np.empty(3)
    ow = np.empty(3)
    it, flag = resolve_contacts(np.asarray(v, float), np.asarray(w, float), normals, normals.shape[0], a, e, mu,
                                beta0, tol, max_iter, ov, ow)
    return ov, ow, it, flag


def energy(v, w, a=A):
    return kinetic_energy(np.asarray(v, float), np.asarray(w, float), 1.0, a)


def walton_beta(u_n_abs, u_t_abs, e, mu, beta0):
    """Walton's beta, written out independently of the kernel."""
    if u_t_abs == 0.0:
        return beta0
    return min(beta0, -1.0 + 3.5 * mu * (1.0 + e) * u_n_abs / u_t_abs)


def pocket(n_spheres, tilt, azimuth=0.0):
    """Normals of a symmetric pocket: n_spheres equal spheres around the vertical, each normal ``tilt`` from it."""
    phi = azimuth + 2.0 * np.pi * np.arange(n_spheres) / n_spheres
    return np.stack([np.sin(tilt) * np.cos(phi), np.full(n_spheres, np.cos(tilt)), np.sin(tilt) * np.sin(phi)], 1)


# ---------------------------------------------------------------- strategies

comp = st.floats(-1.0, 1.0, allow_nan=False)
vec3 = st.tuples(comp, comp, comp)
unit3 = vec3.filter(lambda x: 0.1 < math.sqrt(x[0] ** 2 + x[1] ** 2 + x[2] ** 2)).map(_unit)
speed = st.floats(0.01, 5.0)
radius = st.floats(1e-4, 1e-2)
e_st = st.floats(0.0, 1.0)
mu_st = st.floats(0.0, 1.0)
beta0_st = st.floats(-1.0, 1.0)


@st.composite
def approaching_impact(draw):
    """Random (v, w, n, a) with the contact point approaching the bed sphere (spin up to 2 |v| / a)."""
    n = draw(unit3)
    a = draw(radius)
    v = draw(speed) * draw(unit3)
    w = draw(st.floats(0.0, 2.0)) * np.linalg.norm(v) / a * np.array(draw(vec3))
    un = contact_velocity(v, w, n, a) @ n
    assume(un < -1e-3 * np.linalg.norm(v))
    return v, w, n, a


# ================================================================ single contact


@pytest.mark.parametrize("e", [0.0, 0.3, 0.65, 1.0])
@pytest.mark.parametrize("n", [(0.0, 1.0, 0.0), (0.3, 0.9, -0.2), (-0.8, 0.1, 0.5)])
def test_head_on_impact_reverses_velocity_and_gives_no_spin(n, e):
    n = _unit(n)
    v = -1.7 * n
    v1, w1, regime = walton(v, np.zeros(3), n, e=e, mu=0.4, beta0=0.0)
    np.testing.assert_allclose(v1, -e * v, rtol=0, atol=1e-15)
    np.testing.assert_allclose(A * w1, 0.0, rtol=0, atol=1e-15)  # spin as a contact-point speed: rounding only
    assert regime == REGIME_STICKING


@SETTINGS
@given(approaching_impact(), e_st, mu_st, beta0_st)
def test_contact_velocity_map_is_walton(imp, e, mu, beta0):
    """u_n' = -e u_n and u_t' = -beta u_t with beta = min(beta0, -1 + 7/2 mu (1+e)|u_n|/|u_t|)."""
    v, w, n, a = imp
    v1, w1, regime = walton(v, w, n, a, e, mu, beta0)
    uc0 = contact_velocity(v, w, n, a)
    uc1 = contact_velocity(v1, w1, n, a)
    un0 = uc0 @ n
    ut0 = uc0 - un0 * n
    # hypot, not norm: a slip of 1e-163 m/s would square to 0 and read as none (the kernel sees it)
    beta = walton_beta(-un0, math.hypot(*ut0), e, mu, beta0)
    scale = np.linalg.norm(uc0)
    assert abs(uc1 @ n - (-e * un0)) <= 1e-13 * scale
    np.testing.assert_allclose(uc1 - (uc1 @ n) * n, -beta * ut0, rtol=0, atol=1e-13 * scale)
    assert regime == (REGIME_SLIDING if beta < beta0 else REGIME_STICKING)


@SETTINGS
@given(approaching_impact(), e_st, mu_st, beta0_st)
def test_energy_change_is_exact_and_never_positive(imp, e, mu, beta0):
    """dE/m = -(1-e^2)|u_n|^2/2 - (1-beta^2)|u_t|^2/7 <= 0 for e in [0,1], beta0 in [-1,1]."""
    v, w, n, a = imp
    v1, w1, _ = walton(v, w, n, a, e, mu, beta0)
    uc0 = contact_velocity(v, w, n, a)
    un0 = uc0 @ n
    ut0 = np.linalg.norm(uc0 - un0 * n)
    beta = walton_beta(-un0, ut0, e, mu, beta0)
    e0, e1 = energy(v, w, a), energy(v1, w1, a)
    expected = -0.5 * (1 - e * e) * un0**2 - (1 - beta * beta) * ut0**2 / 7.0
    assert abs((e1 - e0) - expected) <= 1e-12 * e0
    assert e1 <= e0 * (1 + 1e-12)


@SETTINGS
@given(approaching_impact(), beta0_st)
def test_elastic_frictionless_impact_conserves_energy(imp, beta0):
    v, w, n, a = imp
    v1, w1, _ = walton(v, w, n, a, e=1.0, mu=0.0, beta0=beta0)
    assert abs(energy(v1, w1, a) - energy(v, w, a)) <= 1e-12 * energy(v, w, a)
    np.testing.assert_array_equal(w1, w)  # no tangential impulse, no torque


def test_a_tangential_slip_too_small_to_square_is_still_frictionless():
    """|u_t| = 7e-228: its square underflows, yet mu = 0 must give no tangential impulse and no spin (found by
    hypothesis: an unscaled norm read |u_t| = 0 and took the sticking impulse)."""
    v = np.array([0.0, 6.79045678e-228, -1.0])
    v1, w1, regime = walton(v, np.zeros(3), np.array([0.0, 0.0, 1.0]), a=0.0078125, e=1.0, mu=0.0, beta0=0.0)
    np.testing.assert_array_equal(w1, np.zeros(3))
    np.testing.assert_array_equal(v1, [0.0, 6.79045678e-228, 1.0])
    assert regime == REGIME_SLIDING


def test_beta0_range_is_the_energy_bound():
    """Sticking with e = 1: beta0 = +-1 conserves energy, |beta0| > 1 would create it (why beta0 is in [-1, 1])."""
    n = np.array([0.0, 1.0, 0.0])
    v = np.array([0.2, -1.0, 0.0])  # steep: sticks for large mu
    for beta0, sign in ((1.0, 0), (-1.0, 0), (1.2, 1), (0.5, -1)):
        v1, w1, regime = walton(v, np.zeros(3), n, e=1.0, mu=1.0, beta0=beta0)
        assert regime == REGIME_STICKING
        de = energy(v1, w1) - energy(v, np.zeros(3))
        assert (abs(de) < 1e-15) if sign == 0 else (np.sign(de) == sign)


@SETTINGS
@given(approaching_impact(), e_st, mu_st, beta0_st)
def test_angular_momentum_about_contact_point_is_conserved(imp, e, mu, beta0):
    """L_c = m (a n) x v + I w is unchanged in every regime: the impulse acts at the contact point.

    This also pins the sign and size of the spin update: dw must be (-a n) x J / I with J = m dv.
    """
    v, w, n, a = imp
    v1, w1, _ = walton(v, w, n, a, e, mu, beta0)
    inertia = 0.4 * a * a  # I/m

    def lc(v_, w_):
        return a * np.cross(n, v_) + inertia * w_

    scale = a * np.linalg.norm(v) + inertia * np.linalg.norm(w)
    np.testing.assert_allclose(lc(v1, w1), lc(v, w), rtol=0, atol=1e-13 * scale)
    # and the impulse law itself: dw = r x J / I with r = -a n, J = m dv
    np.testing.assert_allclose(w1 - w, np.cross(-a * n, v1 - v) / inertia, rtol=0, atol=1e-13 * scale / inertia)


def test_sticking_with_beta0_zero_leaves_the_sphere_rolling_at_five_sevenths():
    """Non-spinning, beta0 = 0, sticking: v_t' = 5/7 v_t, w' = (5/(7a)) n x v_t, u_t' = 0 (rolling)."""
    n = _unit([0.2, 1.0, -0.1])
    t = _unit(np.cross(n, [0.0, 0.0, 1.0]))
    v = 0.3 * t - 1.0 * n  # tan(theta) = 0.3 < tan(theta_c) = 0.5775
    v1, w1, regime = walton(v, np.zeros(3), n, e=0.65, mu=0.1, beta0=0.0)
    assert regime == REGIME_STICKING
    np.testing.assert_allclose(v1, 5.0 / 7.0 * 0.3 * t + 0.65 * n, rtol=0, atol=1e-15)
    np.testing.assert_allclose(w1, 5.0 / (7.0 * A) * np.cross(n, 0.3 * t), rtol=1e-14, atol=0)
    uc1 = contact_velocity(v1, w1, n, A)
    np.testing.assert_allclose(uc1 - (uc1 @ n) * n, 0.0, rtol=0, atol=1e-15)


def test_spin_sign_forward_motion_gives_forward_roll():
    """Moving in +x over a flat bed (n = +y): friction at the bottom spins it to roll forward, w_z < 0."""
    v1, w1, regime = walton(np.array([1.0, -0.5, 0.0]), np.zeros(3), np.array([0.0, 1.0, 0.0]))
    assert regime == REGIME_SLIDING
    assert w1[2] < 0 and w1[0] == 0 and w1[1] == 0
    assert v1[0] < 1.0


@pytest.mark.parametrize("e,mu,beta0", [(0.65, 0.1, 0.0), (0.3, 0.5, 0.4), (1.0, 0.05, -0.5), (0.0, 1.0, 0.9)])
def test_stick_slide_transition_is_at_theta_c_and_beta_is_continuous(e, mu, beta0):
    n = _unit([0.1, 1.0, 0.3])
    t = _unit(np.cross(n, [1.0, 0.0, 0.0]))
    theta_c = transition_angle(e, mu, beta0)
    assert math.tan(theta_c) == pytest.approx(7 * mu * (1 + e) / (2 * (1 + beta0)), rel=1e-14)
    betas = []
    for factor, expected in ((1 - 1e-9, REGIME_STICKING), (1 + 1e-9, REGIME_SLIDING)):
        theta = theta_c * factor
        v = 2.0 * (math.sin(theta) * t - math.cos(theta) * n)  # no spin: u_c = v, angle theta from -n
        v1, w1, regime = walton(v, np.zeros(3), n, A, e, mu, beta0)
        assert regime == expected
        uc0 = v - (v @ n) * n
        uc1 = contact_velocity(v1, w1, n, A)
        betas.append(-((uc1 - (uc1 @ n) * n) @ uc0) / (uc0 @ uc0))
    assert betas[0] == pytest.approx(beta0, abs=1e-12)
    assert abs(betas[1] - betas[0]) < 1e-7


@SETTINGS
@given(approaching_impact(), e_st, st.floats(0.0, 0.5), beta0_st)
def test_sliding_tangential_momentum_change_is_coulomb(imp, e, mu, beta0):
    """Sliding: |m dv_t| = mu |m dv_n| = mu (1+e) m |v_n|; sticking: |dv_t| <= that."""
    v, w, n, a = imp
    v1, w1, regime = walton(v, w, n, a, e, mu, beta0)
    dv = v1 - v
    dvn = dv @ n
    dvt = np.linalg.norm(dv - dvn * n)
    tiny = 1e-14 * np.linalg.norm(v)
    assert dvn == pytest.approx(-(1 + e) * (v @ n), rel=1e-12, abs=tiny)
    if regime == REGIME_SLIDING:
        assert dvt == pytest.approx(mu * (1 + e) * abs(v @ n), rel=1e-12, abs=tiny)
    else:
        assert dvt <= mu * (1 + e) * abs(v @ n) * (1 + 1e-12) + tiny


def test_separating_contact_is_a_no_op():
    n = np.array([0.0, 1.0, 0.0])
    v, w = np.array([0.4, 0.2, -0.1]), np.array([10.0, -3.0, 2.0])
    v1, w1, regime = walton(v, w, n)
    assert regime == REGIME_SEPARATING
    np.testing.assert_array_equal(v1, v)
    np.testing.assert_array_equal(w1, w)


def test_spin_does_not_change_the_normal_approach():
    """A particle moving parallel to the bed has no impact, whatever its spin: u_c . n = v . n."""
    n = np.array([0.0, 1.0, 0.0])
    *_, regime = walton(np.array([1.0, 0.0, 0.0]), np.array([0.0, 0.0, 500.0]), n)
    assert regime == REGIME_SEPARATING


def test_transition_angle_values_and_limits():
    assert math.degrees(transition_angle(0.65, 0.1, 0.0)) == pytest.approx(math.degrees(math.atan(0.5775)))
    assert transition_angle(0.65, 0.0, 0.0) == 0.0  # frictionless: always slides
    assert transition_angle(0.65, 0.1, -1.0) == pytest.approx(math.pi / 2)  # beta0 = -1: never slides


@pytest.mark.parametrize(
    "kwargs,match",
    [
        ({"e": 1.2, "mu": 0.1, "beta0": 0.0}, r"`e`.*\[0, 1\].*1\.2"),
        ({"e": -0.1, "mu": 0.1, "beta0": 0.0}, r"`e`.*-0\.1"),
        ({"e": 0.5, "mu": -0.1, "beta0": 0.0}, r"`mu`.*-0\.1"),
        ({"e": 0.5, "mu": 0.1, "beta0": 1.5}, r"`beta0`.*\[-1, 1\].*1\.5"),
        ({"e": float("nan"), "mu": 0.1, "beta0": 0.0}, r"`e`.*nan"),
    ],
)
def test_transition_angle_rejects_bad_parameters_by_name(kwargs, match):
    with pytest.raises(ValueError, match=match):
        transition_angle(**kwargs)


def test_kinetic_energy_known_value():
    m, a = 2.0, 0.1
    assert kinetic_energy(np.array([1.0, 2.0, 2.0]), np.array([0.0, 10.0, 0.0]), m, a) == pytest.approx(
        0.5 * m * 9.0 + 0.5 * 0.4 * m * a * a * 100.0, rel=1e-15)


# ================================================================ several contacts


@SETTINGS
@given(approaching_impact(), e_st, mu_st, beta0_st)
def test_one_contact_reproduces_walton_single(imp, e, mu, beta0):
    v, w, n, a = imp
    v1, w1, _ = walton(v, w, n, a, e, mu, beta0)
    ov, ow, it, flag = resolve(v, w, n[None, :], a, e, mu, beta0, tol=1e-13, max_iter=50)
    scale = np.linalg.norm(v) + a * np.linalg.norm(w)
    assert flag == CONVERGED and it <= 2
    np.testing.assert_allclose(ov, v1, rtol=0, atol=1e-13 * scale)
    np.testing.assert_allclose(a * ow, a * w1, rtol=0, atol=1e-13 * scale)


PARAMS = [(0.65, 0.1, 0.0), (1.0, 0.0, 0.0), (0.5, 0.5, 0.5), (0.3, 0.4, -0.5), (0.9, 1.0, 0.0)]
# cos(tilt) > mu sin(tilt): otherwise friction locks the pocket and no solution exists (see the wedge test below)
POCKETS = [(n, tilt, *p) for n in (2, 3) for tilt in (0.25, 0.62, 1.0) for p in PARAMS
           if math.cos(tilt) - p[1] * math.sin(tilt) > 0.1]


@pytest.mark.parametrize("n_spheres,tilt,e,mu,beta0", POCKETS)
def test_vertical_drop_into_symmetric_pocket_rebounds_vertically(n_spheres, tilt, e, mu, beta0):
    """Both/all normal targets active and the normals spanning the motion: v' = (0, e V, 0), no spin."""
    normals = pocket(n_spheres, tilt, azimuth=0.37)
    speed_ = 1.3
    ov, ow, it, flag = resolve([0.0, -speed_, 0.0], np.zeros(3), normals, e=e, mu=mu, beta0=beta0)
    assert flag == CONVERGED
    assert it <= 1000
    np.testing.assert_allclose(ov, [0.0, e * speed_, 0.0], rtol=0, atol=1e-12 * speed_)
    np.testing.assert_allclose(A * ow, 0.0, rtol=0, atol=1e-12 * speed_)


@pytest.mark.parametrize("n_spheres", [2, 3])
def test_symmetric_pocket_result_does_not_depend_on_contact_order(n_spheres):
    normals = pocket(n_spheres, 0.62, azimuth=1.1)
    results = []
    for perm in itertools.permutations(range(n_spheres)):
        ov, ow, _, flag = resolve([0.0, -1.0, 0.0], np.zeros(3), normals[list(perm)], e=0.65, mu=0.3, beta0=0.2)
        assert flag == CONVERGED
        results.append(np.concatenate([ov, A * ow]))
    for r in results[1:]:
        np.testing.assert_allclose(r, results[0], rtol=0, atol=1e-12)


def test_elastic_frictionless_pocket_conserves_energy():
    for n_spheres in (2, 3):
        normals = pocket(n_spheres, 0.5, azimuth=0.2)
        v, w = np.array([0.0, -2.0, 0.0]), np.array([30.0, -10.0, 50.0])
        ov, ow, it, flag = resolve(v, w, normals, e=1.0, mu=0.0, beta0=0.0)
        assert flag == CONVERGED
        assert energy(ov, ow) == pytest.approx(energy(v, w), rel=1e-12)


@st.composite
def contact_set(draw, k_max=4):
    k = draw(st.integers(1, k_max))
    normals = np.array([draw(unit3) for _ in range(k)])
    a = draw(radius)
    v = draw(speed) * draw(unit3)
    w = draw(st.floats(0.0, 2.0)) * np.linalg.norm(v) / a * np.array(draw(vec3))
    return v, w, normals, a


@settings(max_examples=300, deadline=None)
@given(contact_set(), e_st, mu_st, beta0_st)
def test_multi_contact_never_gains_energy_and_leaves_nothing_approaching(cs, e, mu, beta0):
    """Any contact set (approaching or not, wedged or not): E' <= E, and v' . n_i >= -tol scale at every contact."""
    v, w, normals, a = cs
    tol = 1e-12
    ov, ow, it, flag = resolve(v, w, normals, a, e, mu, beta0, tol=tol, max_iter=300)
    assert flag in (CONVERGED, NOT_CONVERGED, ENERGY_CAPPED)
    assert 1 <= it <= 300
    assert energy(ov, ow, a) <= energy(v, w, a) * (1 + 1e-12)
    scale = np.linalg.norm(v) + a * np.linalg.norm(w)
    assert np.min(normals @ ov) >= -tol * scale


@settings(max_examples=200, deadline=None)
@given(contact_set(k_max=3), beta0_st)
def test_elastic_frictionless_contact_set_conserves_energy(cs, beta0):
    """e = 1, mu = 0, all contacts approaching, well-conditioned normals: a unique solution exists and E' = E."""
    v, w, normals, a = cs
    normals = normals * -np.sign(normals @ v)[:, None]  # turn every contact into an approaching one
    assume(np.all(normals @ v < -0.05 * np.linalg.norm(v)))
    assume(abs(np.linalg.det(normals @ normals.T)) > 0.05)  # independent normals, PGS converges in time
    ov, ow, it, flag = resolve(v, w, normals, a, 1.0, 0.0, beta0)
    assert flag == CONVERGED
    assert energy(ov, ow, a) == pytest.approx(energy(v, w, a), rel=1e-12)
    np.testing.assert_array_equal(ow, w)  # frictionless: normal impulses exert no torque


@settings(max_examples=100, deadline=None)
@given(contact_set(k_max=3))
def test_frictionless_result_does_not_depend_on_contact_order(cs):
    """Frictionless, independent normals: the solution is unique, so every PGS order finds it."""
    v, w, normals, a = cs
    assume(abs(np.linalg.det(normals @ normals.T)) > 0.05)
    ref = None
    for perm in itertools.permutations(range(len(normals))):
        ov, ow, _, flag = resolve(v, w, normals[list(perm)], a, 0.6, 0.0, 0.0)
        assert flag != NOT_CONVERGED  # ENERGY_CAPPED is deterministic too: it caps the unique solution
        if ref is None:
            ref = ov
        np.testing.assert_allclose(ov, ref, rtol=0, atol=1e-12 * np.linalg.norm(v))


def test_separating_contact_pushed_in_is_energy_capped_with_known_answer():
    """n1 = +y (approaching), n2 = (s, -c, 0) (separating, but in the way once the bounce starts), e = 1, mu = 0.

    Newton's targets give v_N = (c/s, 1, 0) with |v_N| > |v|: energy would be created. The plastic solution is 0,
    the cap energy for e = 1 is the incoming one, so the answer is v_N scaled to |v| = 1.
    """
    s, c = math.sin(0.8), math.cos(0.8)
    normals = np.array([[0.0, 1.0, 0.0], [s, -c, 0.0]])
    v = np.array([0.0, -1.0, 0.0])
    ov, ow, _, flag = resolve(v, np.zeros(3), normals, e=1.0, mu=0.0)
    assert flag == ENERGY_CAPPED
    v_n = np.array([c / s, 1.0, 0.0])
    np.testing.assert_allclose(ov, v_n / np.linalg.norm(v_n), rtol=0, atol=1e-12)
    assert energy(ov, ow) == pytest.approx(energy(v, np.zeros(3)), rel=1e-12)
    assert np.all(normals @ ov >= -1e-12)


def test_friction_locked_wedge_does_not_converge_but_stays_safe():
    """Wedged between two spheres 100 deg apart with mu = 1 > tan(40 deg): impulses grow without bound.

    The fallback is the perfectly plastic frictionless impact: the particle keeps only its velocity along the wedge
    (here +z), loses the rest, and its spin is untouched.
    """
    normals = pocket(2, math.radians(50.0))
    v, w = np.array([0.0, -1.0, 0.3]), np.array([0.0, 0.0, 40.0])
    ov, ow, it, flag = resolve(v, w, normals, e=0.65, mu=1.0, beta0=0.0, tol=1e-12, max_iter=200)
    assert flag == NOT_CONVERGED and it == 200
    np.testing.assert_allclose(ov, [0.0, 0.0, 0.3], rtol=0, atol=1e-15)
    np.testing.assert_array_equal(ow, w)


def test_iteration_count_is_bounded_for_a_typical_pocket():
    """d_s = d_b three-sphere pocket (normals 35 deg from vertical): converges in a few tens of sweeps."""
    normals = pocket(3, math.asin(1.0 / math.sqrt(3.0)))
    _, _, it, flag = resolve([0.05, -1.0, 0.02], [10.0, 0.0, -20.0], normals, tol=1e-12)
    assert flag == CONVERGED
    assert it <= 60


def test_degenerate_inputs():
    normals = np.array([[0.0, 1.0, 0.0]])
    v, w = np.array([0.3, 0.5, 0.0]), np.array([1.0, 2.0, 3.0])
    ov, ow, it, flag = resolve(v, w, normals[:0])  # k = 0
    assert (it, flag) == (0, CONVERGED)
    np.testing.assert_array_equal(ov, v)
    ov, ow, it, flag = resolve(v, w, normals)  # separating
    assert (it, flag) == (1, CONVERGED)
    np.testing.assert_array_equal(ov, v)
    np.testing.assert_array_equal(ow, w)
    ov, ow, it, flag = resolve(np.zeros(3), np.zeros(3), normals)  # at rest
    assert (it, flag) == (0, CONVERGED)


def test_output_may_alias_input_and_extra_rows_are_ignored():
    normals = np.vstack([pocket(3, 0.6), [[1.0, 0.0, 0.0]]])  # 4 rows, k = 3
    v, w = np.array([0.1, -1.0, 0.0]), np.array([5.0, 0.0, 0.0])
    ov, ow, *_ = resolve(v, w, normals[:3])
    v2, w2 = v.copy(), w.copy()
    resolve_contacts(v2, w2, normals, 3, A, E_DEF, MU_DEF, B0_DEF, TOL, MAX_ITER, v2, w2)
    np.testing.assert_array_equal(v2, ov)
    np.testing.assert_array_equal(w2, ow)


def test_kernels_are_callable_from_njit_code():
    numba = pytest.importorskip("numba")
    if os.environ.get("NUMBA_DISABLE_JIT") == "1":
        pytest.skip("JIT disabled")

    @numba.njit
    def loop(v, w, normals):
        ov = np.empty(3)
        ow = np.empty(3)
        r = walton_single(v[0], v[1], v[2], w[0], w[1], w[2], 0.0, 1.0, 0.0, 1e-3, 0.65, 0.1, 0.0)
        it, flag = resolve_contacts(v, w, normals, normals.shape[0], 1e-3, 0.65, 0.1, 0.0, 1e-12, 100, ov, ow)
        e_st_ = wet_restitution(0.65, impact_stokes(2650.0, 0.5, 1e-3, 1e-3))
        return r[0], r[6], it, flag, ov[1], kinetic_energy(ov, ow, 1.0, 1e-3), e_st_

    out = loop(np.array([0.0, -1.0, 0.0]), np.zeros(3), pocket(3, 0.6))
    assert out[1] == REGIME_STICKING and out[3] == CONVERGED
    assert out[4] == pytest.approx(0.65, rel=1e-12)


# ================================================================ wet restitution


def test_wet_restitution_limits_and_value():
    assert wet_restitution(0.65, 0.0) == 0.0
    assert wet_restitution(0.65, 1e-3) == 0.0  # exp(-35000) underflows: viscous impact, no rebound
    assert wet_restitution(0.65, 1.0) == pytest.approx(0.65 * math.exp(-35.0), rel=1e-14)
    assert wet_restitution(0.65, 1e12) == pytest.approx(0.65, rel=1e-10)
    assert wet_restitution(0.65, 35.0) == pytest.approx(0.65 / math.e, rel=1e-15)
    sts = np.logspace(-1, 6, 50)
    es = [wet_restitution(0.8, s) for s in sts]
    assert all(b >= a for a, b in zip(es, es[1:]))


def test_impact_stokes_number():
    # 1 mm quartz at 0.5 m/s in water: 2650 * 0.5 * 1e-3 / (9 * 1.002e-3)
    assert impact_stokes(2650.0, 0.5, 1e-3, 1.002e-3) == pytest.approx(146.92836549, rel=1e-9)


# ================================================================ same physics without numba

CASES_SCRIPT = r"""
import json, sys
import numpy as np
from salt_core.collision import walton_single, resolve_contacts

def pocket(k, tilt, az):
    phi = az + 2*np.pi*np.arange(k)/k
    return np.stack([np.sin(tilt)*np.cos(phi), np.full(k, np.cos(tilt)), np.sin(tilt)*np.sin(phi)], 1)

rng = np.random.default_rng(12345)
out = []
for i in range(20):
    n = rng.normal(size=3); n /= np.linalg.norm(n)
    v = rng.normal(size=3); w = rng.normal(size=3) * 300.0
    r = walton_single(*v, *w, *n, 1e-3, 0.65, 0.3, 0.1)
    out.append([float(x).hex() for x in r[:6]] + [int(r[6])])
for k in (1, 2, 3, 4):
    N = rng.normal(size=(k, 3)); N /= np.linalg.norm(N, axis=1)[:, None]
    for normals in (N, pocket(3, 0.6, 0.3)):
        v = rng.normal(size=3); w = rng.normal(size=3) * 300.0
        ov = np.empty(3); ow = np.empty(3)
        it, flag = resolve_contacts(v, w, normals, normals.shape[0], 1e-3, 0.65, 0.3, 0.1, 1e-12, 500, ov, ow)
        out.append([float(x).hex() for x in (*ov, *ow)] + [int(it), int(flag)])
json.dump(out, sys.stdout)
"""


def _run_cases(disable_jit):
    env = dict(os.environ)
    env["PYTHONPATH"] = str(REPO) + os.pathsep + env.get("PYTHONPATH", "")
    if disable_jit:
        env["NUMBA_DISABLE_JIT"] = "1"
    else:
        env.pop("NUMBA_DISABLE_JIT", None)
    res = subprocess.run([sys.executable, "-c", CASES_SCRIPT], env=env, capture_output=True, text=True, timeout=120,
                         check=True)
    return json.loads(res.stdout)


def test_plain_python_and_jit_give_the_same_results():
    pytest.importorskip("numba")
    plain = _run_cases(disable_jit=True)
    jitted = _run_cases(disable_jit=False)
    assert len(plain) == len(jitted)
    for p, j in zip(plain, jitted):
        fp = np.array([float.fromhex(x) for x in p if isinstance(x, str)])
        fj = np.array([float.fromhex(x) for x in j if isinstance(x, str)])
        np.testing.assert_allclose(fp, fj, rtol=1e-14, atol=1e-14 * np.abs(fj).max())
        assert [x for x in p if isinstance(x, int)] == [x for x in j if isinstance(x, int)]


def test_module_exports():
    for name in col.__all__:
        assert hasattr(col, name)
