"""Force and torque laws: analytic limits, reference values, continuity, signs and invariants."""

import math

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from salt_core.forces import (DRAG_LAWS, DRAG_SCHILLER_NAUMANN, DRAG_SN_ABOVE, DRAG_SN_BELOW, DRAG_YADE_HYDRO,
                              DRAG_YEN, NEWTON_RE, SPIN_RE_CROSSING,
                              drag_coefficient, drag_coefficient_re, drag_force, magnus_force, rotation_coefficient,
                              rotation_coefficient_re, settling_velocity, shear_lift_force, spin_torque)

RHO_F = 998.2
NU = 1.004e-6
MU = RHO_F * NU
D = 2e-3
LAWS = [DRAG_SCHILLER_NAUMANN, DRAG_YEN, DRAG_YADE_HYDRO]
STOKES = {DRAG_SCHILLER_NAUMANN: 24.0, DRAG_YEN: 24.0, DRAG_YADE_HYDRO: 24.4}

components = st.floats(min_value=-5.0, max_value=5.0, allow_nan=False, allow_subnormal=False)
vectors = st.tuples(components, components, components)


def clift_standard_drag(re):
    """Clift, Grace & Weber (1978) Table 5.2 recommended C_D(Re), an independent reference (0.01 < Re < 1500)."""
    lg = math.log10(re)
    if re <= 20.0:
        return 24.0 / re * (1.0 + 0.1315 * re ** (0.82 - 0.05 * lg))
    if re <= 260.0:
        return 24.0 / re * (1.0 + 0.1935 * re**0.6305)
    return 10.0 ** (1.6435 - 1.1242 * lg + 0.1558 * lg * lg)


# --- drag coefficient -------------------------------------------------------------------------------------------

def test_law_table():
    assert DRAG_LAWS == {"schiller-naumann": 0, "yen": 1, "yade-hydro": 2}


@pytest.mark.parametrize("law", LAWS)
def test_stokes_limit(law):
    assert drag_coefficient(1e-6, law) * 1e-6 == pytest.approx(STOKES[law], rel=2e-4)
    assert drag_coefficient_re(0.0, law) == STOKES[law]


def test_newton_plateau_of_schiller_naumann():
    for re in (1000.0 * (1 + 1e-12), 1500.0, 1e4, 1e5, 2e5):
        assert drag_coefficient(re, DRAG_SCHILLER_NAUMANN) == 0.44


def test_schiller_naumann_jump_at_1000_is_the_known_small_one():
    below = drag_coefficient(1000.0, DRAG_SCHILLER_NAUMANN)
    assert below == pytest.approx(0.024 * (1.0 + 0.15 * 1000.0**0.687), rel=1e-15)
    assert 0.0 < 0.44 - below < 0.0018  # 0.4383 -> 0.44, a 0.4 % step


@pytest.mark.parametrize("re", [1e-3, 1.0, 200.0, 999.999, 1000.0, 1000.001, 3000.0])
def test_the_two_branches_of_schiller_naumann_are_the_law_on_their_side_and_its_continuation_beyond(re):
    """The saltation loop integrates a step with the branch of its side of Re = 1000, continued across the jump."""
    below = 24.0 * (1.0 + 0.15 * re**0.687)
    assert drag_coefficient_re(re, DRAG_SN_BELOW) == below
    assert drag_coefficient_re(re, DRAG_SN_ABOVE) == 0.44 * re
    assert drag_coefficient(re, DRAG_SN_ABOVE) == 0.44
    side = DRAG_SN_ABOVE if re > NEWTON_RE else DRAG_SN_BELOW
    assert drag_coefficient_re(re, side) == drag_coefficient_re(re, DRAG_SCHILLER_NAUMANN)


def test_yen_reference_value():
    # Yen(200) as tabulated with the correlation in Caleb Bell's `fluids` (after Barati et al. 2014)
    assert drag_coefficient(200.0, DRAG_YEN) == pytest.approx(0.7822647002187014, rel=1e-14)


def test_yade_law_is_its_formula():
    for re in (0.01, 1.0, 37.0, 1e3, 1e5):
        assert drag_coefficient(re, DRAG_YADE_HYDRO) == pytest.approx(0.44 + 24.4 / re, rel=1e-15)


@pytest.mark.parametrize("re", [0.1, 1.0, 10.0, 50.0, 100.0, 200.0, 500.0, 800.0, 1000.0])
def test_schiller_naumann_and_yen_follow_the_standard_drag_curve(re):
    # measured deviations: Schiller-Naumann within 4 % up to Re = 800 (7 % at 1000), Yen within 16 %
    ref = clift_standard_drag(re)
    assert drag_coefficient(re, DRAG_SCHILLER_NAUMANN) == pytest.approx(ref, rel=0.05 if re <= 800.0 else 0.08)
    assert drag_coefficient(re, DRAG_YEN) == pytest.approx(ref, rel=0.17)


@pytest.mark.parametrize("law", LAWS)
def test_continuity(law):
    re = np.geomspace(1e-3, 2e5, 60001)  # neighbours 1.00032 apart: 24/Re alone changes by 3.2e-4
    cd = np.array([drag_coefficient(r, law) for r in re])
    rel_step = np.abs(np.diff(cd)) / cd[1:]
    if law == DRAG_SCHILLER_NAUMANN:
        jump = np.searchsorted(re, 1000.0)  # the documented step between re[jump-1] and re[jump]
        rel_step = np.delete(rel_step, jump - 1)
    assert rel_step.max() < 4e-4
    assert np.all(np.diff(cd * re) > 0.0)  # drag force grows with the relative speed: a unique settling velocity


def test_unknown_law_gives_nan_not_an_exception():
    assert math.isnan(drag_coefficient(10.0, 7))
    assert all(math.isnan(c) for c in drag_force(1.0, 0.0, 0.0, D, RHO_F, NU, 7))


def test_drag_coefficient_at_zero_re_is_infinite_not_an_exception():
    assert drag_coefficient(0.0, DRAG_YEN) == math.inf


# --- drag force -------------------------------------------------------------------------------------------------

@pytest.mark.parametrize("law", LAWS)
def test_drag_is_zero_at_zero_relative_velocity(law):
    assert drag_force(0.0, 0.0, 0.0, D, RHO_F, NU, law) == (0.0, 0.0, 0.0)
    f = drag_force(5e-324, 0.0, -5e-324, D, RHO_F, NU, law)  # subnormal: still finite, no NaN
    assert all(math.isfinite(c) for c in f)


@pytest.mark.parametrize("law", LAWS)
def test_drag_opposes_motion_in_still_fluid(law):
    v = np.array([0.3, -0.2, 0.05])
    f = np.array(drag_force(*(-v), D, RHO_F, NU, law))
    assert f @ v < 0.0
    np.testing.assert_allclose(np.cross(f, v), 0.0, atol=1e-15 * np.linalg.norm(f) * np.linalg.norm(v))


def test_drag_magnitude_schiller_naumann():
    # 3π μ d |u_r| (1 + 0.15 Re^0.687) for Re < 1000
    ur = 0.1
    re = ur * D / NU
    f = drag_force(0.0, ur, 0.0, D, RHO_F, NU, DRAG_SCHILLER_NAUMANN)
    assert f[1] == pytest.approx(3.0 * math.pi * MU * D * ur * (1.0 + 0.15 * re**0.687), rel=1e-14)
    assert f[0] == 0.0 and f[2] == 0.0


@settings(deadline=None)
@given(vectors, st.sampled_from(LAWS))
def test_drag_is_parallel_to_relative_velocity_with_the_quadratic_magnitude(ur, law):
    ur = np.array(ur)
    speed = np.linalg.norm(ur)
    assume(speed > 1e-6)
    f = np.array(drag_force(*ur, D, RHO_F, NU, law))
    assert f @ ur > 0.0
    np.testing.assert_allclose(np.cross(f, ur), 0.0, atol=1e-14 * np.linalg.norm(f) * speed)
    cd = drag_coefficient(speed * D / NU, law)
    assert np.linalg.norm(f) == pytest.approx(0.5 * RHO_F * cd * math.pi * D * D / 4.0 * speed**2, rel=1e-13)


# --- shear lift -------------------------------------------------------------------------------------------------

def test_shear_lift_formula_and_sign():
    top, bottom = 0.3**2, 0.2**2
    f = shear_lift_force(top, bottom, D, RHO_F, 0.2)
    assert f == pytest.approx(0.5 * RHO_F * 0.2 * math.pi * D * D / 4.0 * (top - bottom), rel=1e-15)
    assert f > 0.0
    assert shear_lift_force(bottom, top, D, RHO_F, 0.2) == -f
    assert shear_lift_force(top, top, D, RHO_F, 0.2) == 0.0  # uniform flow: no lift


# --- Magnus lift ------------------------------------------------------------------------------------------------

def test_magnus_backspin_forward_is_pushed_up():
    fx, fy, fz = magnus_force(0.0, 0.0, 50.0, 0.4, 0.0, 0.0, D, RHO_F)
    assert fy == pytest.approx(math.pi / 8.0 * RHO_F * D**3 * 50.0 * 0.4, rel=1e-15)
    assert fy > 0.0 and fx == 0.0 and fz == 0.0
    # topspin forward, or backspin backward: pushed down
    assert magnus_force(0.0, 0.0, -50.0, 0.4, 0.0, 0.0, D, RHO_F)[1] < 0.0
    assert magnus_force(0.0, 0.0, 50.0, -0.4, 0.0, 0.0, D, RHO_F)[1] < 0.0


@settings(deadline=None)
@given(vectors, vectors)
def test_magnus_is_the_scaled_cross_product(om, w):
    f = np.array(magnus_force(*om, *w, D, RHO_F))
    ref = math.pi / 8.0 * RHO_F * D**3 * np.cross(om, w)
    np.testing.assert_allclose(f, ref, rtol=1e-13, atol=1e-16 * RHO_F * D**3 * 25.0)


# --- spin torque ------------------------------------------------------------------------------------------------

def test_spin_crossing_value():
    assert SPIN_RE_CROSSING == pytest.approx(7.93, abs=0.005)
    stokes = 16.0 * math.pi / SPIN_RE_CROSSING
    dennis = 6.45 / math.sqrt(SPIN_RE_CROSSING) + 32.1 / SPIN_RE_CROSSING
    assert stokes == pytest.approx(dennis, rel=1e-14)


def test_spin_coefficient_is_continuous_at_the_crossing():
    c0 = rotation_coefficient(SPIN_RE_CROSSING)
    for eps in (1e-6, 1e-9):
        assert rotation_coefficient(SPIN_RE_CROSSING * (1 - eps)) == pytest.approx(c0, rel=3 * eps)
        assert rotation_coefficient(SPIN_RE_CROSSING * (1 + eps)) == pytest.approx(c0, rel=3 * eps)


def test_spin_coefficient_branches():
    for re in (1e-3, 1.0, 7.9):
        assert rotation_coefficient(re) == pytest.approx(16.0 * math.pi / re, rel=1e-15)
    for re in (7.95, 20.0, 250.0, 1000.0):
        assert rotation_coefficient(re) == pytest.approx(6.45 / math.sqrt(re) + 32.1 / re, rel=1e-15)
    assert rotation_coefficient_re(0.0) == 16.0 * math.pi


def test_spin_torque_is_the_stokes_rotlet_at_small_re():
    om = np.array([0.3, -0.1, 0.5])  # Re_ω ~ 6e-4
    t = np.array(spin_torque(*om, D, RHO_F, NU))
    np.testing.assert_allclose(t, -math.pi * MU * D**3 * om, rtol=1e-14)


def test_spin_torque_dennis_branch():
    om = 400.0  # Re_ω = 400 (1e-3)²/1.004e-6 ≈ 398
    re_w = om * (D / 2) ** 2 / NU
    tz = spin_torque(0.0, 0.0, om, D, RHO_F, NU)[2]
    c_w = 6.45 / math.sqrt(re_w) + 32.1 / re_w
    assert tz == pytest.approx(-0.5 * RHO_F * (D / 2) ** 5 * c_w * om * om, rel=1e-14)


def test_spin_torque_zero_at_zero_spin():
    assert spin_torque(0.0, 0.0, 0.0, D, RHO_F, NU) == (0.0, 0.0, 0.0)


@settings(deadline=None)
@given(st.tuples(*[st.floats(min_value=-1e4, max_value=1e4, allow_nan=False, allow_subnormal=False)] * 3))
def test_spin_torque_dissipates(om):
    om = np.array(om)
    t = np.array(spin_torque(*om, D, RHO_F, NU))
    assert t @ om <= 0.0
    if np.linalg.norm(om) > 0.0:
        np.testing.assert_allclose(np.cross(t, om), 0.0, atol=1e-14 * np.linalg.norm(t) * np.linalg.norm(om))


# --- settling velocity ------------------------------------------------------------------------------------------

@pytest.mark.parametrize("law", LAWS)
@pytest.mark.parametrize("d", [0.1e-3, 0.5e-3, 2e-3, 10e-3])
def test_settling_velocity_balances_weight_and_drag(law, d):
    w = settling_velocity(d, 2650.0, RHO_F, NU, 9.81, law)
    weight = (2650.0 - RHO_F) * math.pi * d**3 / 6.0 * 9.81
    drag = -drag_force(0.0, -w, 0.0, d, RHO_F, NU, law)[1]
    assert drag == pytest.approx(weight, rel=1e-13)


@pytest.mark.parametrize("law", LAWS)
def test_settling_velocity_stokes_limit(law):
    d = 5e-6  # Re ~ 2e-5
    w = settling_velocity(d, 2650.0, RHO_F, NU, 9.81, law)
    stokes = (2650.0 - RHO_F) * 9.81 * d * d / (18.0 * MU)
    assert w == pytest.approx(stokes * 24.0 / STOKES[law], rel=2e-3)


def test_settling_velocity_accepts_law_names():
    assert settling_velocity(1e-3, 2650.0, RHO_F, NU, law="yen") == settling_velocity(1e-3, 2650.0, RHO_F, NU,
                                                                                       law=DRAG_YEN)


def test_settling_velocity_messages():
    with pytest.raises(ValueError, match=r"`rho_s` must exceed `rho_f`.*rho_s = 900"):
        settling_velocity(1e-3, 900.0, RHO_F, NU)
    with pytest.raises(ValueError, match=r"`rho_s` must exceed"):
        settling_velocity(1e-3, RHO_F, RHO_F, NU)
    with pytest.raises(ValueError, match=r"`d` must be > 0 \(got -0.001 m\)"):
        settling_velocity(-1e-3, 2650.0, RHO_F, NU)
    with pytest.raises(ValueError, match=r"`law` must be one of .*'stokes'"):
        settling_velocity(1e-3, 2650.0, RHO_F, NU, law="stokes")
    with pytest.raises(ValueError, match=r"`law` must be a drag-law code"):
        settling_velocity(1e-3, 2650.0, RHO_F, NU, law=5)

