"""The rough-wall log law: its roughness level, its slope in ln(y − y_ref), its gradient."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from salt_core.flow import FULLY_ROUGH_KS_PLUS, log_law_gradient, log_law_velocity, roughness_reynolds

U_STAR = 0.025
KAPPA = 0.41
D_B = 5e-3
Y_REF = 0.25 * D_B
Y_R = D_B / 30.0

heights = st.floats(min_value=-0.05, max_value=0.5, allow_nan=False)


def test_zero_at_the_roughness_level_exactly():
    # powers of two, so that y − y_ref == y_r holds exactly in floating point
    assert log_law_velocity(0.375, U_STAR, 0.25, 0.125, KAPPA) == 0.0
    assert log_law_gradient(0.375, U_STAR, 0.25, 0.125, KAPPA) == 0.0


@settings(deadline=None)
@given(heights)
def test_zero_at_and_below_the_roughness_level(y):
    if y - Y_REF <= Y_R:
        assert log_law_velocity(y, U_STAR, Y_REF, Y_R, KAPPA) == 0.0
        assert log_law_gradient(y, U_STAR, Y_REF, Y_R, KAPPA) == 0.0


@settings(deadline=None)
@given(heights)
def test_positive_above_the_roughness_level(y):
    if y - Y_REF > Y_R * (1.0 + 1e-12):
        assert log_law_velocity(y, U_STAR, Y_REF, Y_R, KAPPA) > 0.0
        assert log_law_gradient(y, U_STAR, Y_REF, Y_R, KAPPA) > 0.0


@pytest.mark.parametrize("k", [0.5, 1.0, 2.0, 5.0, 8.0])
def test_slope_in_log_height_is_u_star_over_kappa(k):
    # at y − y_ref = y_r e^k the law gives exactly (u*/κ) k
    y = Y_REF + Y_R * math.exp(k)
    assert log_law_velocity(y, U_STAR, Y_REF, Y_R, KAPPA) == pytest.approx(U_STAR / KAPPA * k, rel=1e-12)


def test_slope_between_two_heights():
    h = Y_R * np.array([1.5, 3.0, 10.0, 100.0, 1000.0])
    u = np.array([log_law_velocity(Y_REF + hi, U_STAR, Y_REF, Y_R, KAPPA) for hi in h])
    slope = np.diff(u) / np.diff(np.log(h))
    np.testing.assert_allclose(slope, U_STAR / KAPPA, rtol=1e-11)


@pytest.mark.parametrize("h_over_yr", [1.01, 1.5, 3.0, 30.0, 300.0, 3000.0])
def test_gradient_equals_central_difference(h_over_yr):
    y = Y_REF + h_over_yr * Y_R
    step = 1e-4 * (y - Y_REF)  # inside the smooth branch, error ~ step² ~ 1e-8 relative
    fd = (log_law_velocity(y + step, U_STAR, Y_REF, Y_R, KAPPA)
          - log_law_velocity(y - step, U_STAR, Y_REF, Y_R, KAPPA)) / (2.0 * step)
    assert log_law_gradient(y, U_STAR, Y_REF, Y_R, KAPPA) == pytest.approx(fd, rel=1e-7)


def test_continuous_at_the_roughness_level():
    y = Y_REF + Y_R * (1.0 + 1e-9)
    assert 0.0 < log_law_velocity(y, U_STAR, Y_REF, Y_R, KAPPA) < 1e-9 * U_STAR / KAPPA * 1.01


def test_still_fluid_for_zero_friction_velocity():
    assert log_law_velocity(0.1, 0.0, Y_REF, Y_R, KAPPA) == 0.0
    assert log_law_gradient(0.1, 0.0, Y_REF, Y_R, KAPPA) == 0.0


def test_roughness_reynolds_of_the_papers_case():
    # Fig. 4 of the reference paper: u* = 0.025 m/s over 5 mm spheres in water, fully rough
    ks_plus = roughness_reynolds(0.025, 5e-3, 1.004e-6)
    assert ks_plus == pytest.approx(0.025 * 5e-3 / 1.004e-6, rel=1e-15)
    assert ks_plus > FULLY_ROUGH_KS_PLUS
