"""Equations of motion: the model vector, exact limits, term switches, terminal settling, DEM form, JIT parity."""

import inspect
import json
import math
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from salt_core import dynamics as dy
from salt_core._jit import HAVE_NUMBA
from salt_core.flow import log_law_gradient, log_law_velocity
from salt_core.forces import DRAG_LAWS, drag_force, magnus_force, settling_velocity, shear_lift_force, spin_torque

REPO = Path(__file__).resolve().parents[1]
RHO_S = 2650.0
RHO_F = 998.2
NU = 1.004e-6
D = 5e-3
D_B = 5e-3
Y_REF = 0.25 * D_B
Y_R = D_B / 30.0
U_STAR = 0.025
KAPPA = 0.41

ALL_OFF = dict(drag=False, shear_lift=False, magnus=False, added_mass=False, fluid_accel=False, spin_torque=False)
TERMS = ("drag", "shear_lift", "magnus", "spin_torque")


def model(**kw):
    args = dict(d=D, rho_s=RHO_S, rho_f=RHO_F, nu=NU, u_star=U_STAR, y_ref=Y_REF, y_r=Y_R)
    args.update(kw)
    return dy.pack_model(**args)


def masses(d=D):
    vol = math.pi * d**3 / 6.0
    return RHO_S * vol, RHO_F * vol


def rhs(state, mdl):
    out = np.full(9, np.nan)
    dy.derivatives(np.asarray(state, dtype=np.float64), mdl, out)
    return out


# --- the model vector -------------------------------------------------------------------------------------------

def test_model_vector_layout():
    names = ["M_D", "M_RHO_S", "M_RHO_F", "M_NU", "M_GX", "M_GY", "M_GZ", "M_U_STAR", "M_Y_REF", "M_Y_R", "M_KAPPA",
             "M_DRAG_LAW", "M_C_L", "M_C_M", "M_DRAG_ON", "M_SHEAR_LIFT_ON", "M_MAGNUS_ON", "M_ADDED_MASS_ON",
             "M_FLUID_ACCEL_ON", "M_SPIN_TORQUE_ON", "M_FLOW_SIDE", "M_TURBULENCE_ON", "M_FLOW_DEPTH",
             "M_INTENSITY_U", "M_INTENSITY_V", "M_INTENSITY_W", "M_EDDY_SIZE", "M_EDDY_LIFE", "M_EDDY_KEY", "M_TURB_U",
             "M_TURB_V", "M_TURB_W"]
    assert [getattr(dy, n) for n in names] == list(range(len(names)))
    assert dy.N_MODEL == len(names) == len(dy.MODEL_FIELDS)


def test_pack_model_places_every_value():
    m = dy.pack_model(d=1.0, rho_s=2.0, rho_f=3.0, nu=4.0, gravity=(5.0, 6.0, 7.0), u_star=8.0, y_ref=9.0,
                      y_r=10.0, kappa=11.0, drag_law="yade-hydro", c_l=13.0, c_m=14.0, drag=True, shear_lift=False,
                      magnus=True, added_mass=False, fluid_accel=True, spin_torque=False)
    assert m.dtype == np.float64 and m.shape == (dy.N_MODEL,)
    expected = [1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, DRAG_LAWS["yade-hydro"], 13, 14, 1, 0, 1, 0, 1, 0, 0,
                0, 1, 0, 0, 0, 1, 1, 0, 0, 0, 0]      # no fluctuations
    assert m.tolist() == [float(v) for v in expected]
    t = dy.with_turbulence(m, depth=0.3, intensities=(2.0, 1.0, 1.5), eddy_size=0.5, eddy_life=2.0, key=7)
    assert t[dy.N_MODEL - 11:].tolist() == [1.0, 0.3, 2.0, 1.0, 1.5, 0.5, 2.0, 7.0, 0.0, 0.0, 0.0]
    assert t[:dy.N_MODEL - 11].tolist() == m[:dy.N_MODEL - 11].tolist() and m[dy.M_TURBULENCE_ON] == 0.0
    with pytest.raises(ValueError, match=r"`key` must be an integer in \[0, 2\*\*53\) \(got -1\)"):
        dy.with_turbulence(m, depth=0.3, intensities=(2.0, 1.0, 1.5), key=-1)
    u = dy.unpack_model(m)
    assert u["drag_law"] == 2 and u["shear_lift_on"] is False and u["fluid_accel_on"] is True and u["gy"] == 6.0


def test_pack_model_defaults():
    u = dy.unpack_model(model())
    assert (u["gx"], u["gy"], u["gz"]) == (0.0, -9.81, 0.0)
    assert (u["kappa"], u["drag_law"], u["c_l"], u["c_m"]) == (0.41, 0, 0.2, 0.5)
    assert [u[k] for k in dy.MODEL_FIELDS[dy.M_DRAG_ON:dy.M_FLOW_SIDE]] == [True, True, True, True, False, True]
    assert u["flow_side"] == 0.0   # the log law itself (the stepper's branches are its own)


def test_pack_model_messages():
    with pytest.raises(ValueError, match=r"`drag_law` must be one of .*'newton'"):
        model(drag_law="newton")
    with pytest.raises(TypeError, match=r"`gravity` must have 3 components \(got 2"):
        model(gravity=(0.0, -9.81))


# --- exact limits -----------------------------------------------------------------------------------------------

@pytest.mark.parametrize("added_mass", [True, False])
def test_no_flow_no_hydro_terms_gives_reduced_gravity_exactly(added_mass):
    slope = math.radians(3.0)
    g = (9.81 * math.sin(slope), -9.81 * math.cos(slope), 0.0)
    mdl = model(u_star=0.0, gravity=g, **{**ALL_OFF, "added_mass": added_mass})
    m, m_f = masses()
    c_m = 0.5 if added_mass else 0.0
    state = [0.1, 0.02, -0.01, 0.3, -0.2, 0.1, 5.0, -3.0, 40.0]
    out = rhs(state, mdl)
    assert out[:3].tolist() == state[3:6]
    np.testing.assert_allclose(out[3:6], (m - m_f) / (m + c_m * m_f) * np.array(g), rtol=1e-15, atol=0.0)
    assert out[6:].tolist() == [0.0, 0.0, 0.0]


def test_every_switch_off_gives_no_hydro_force():
    f = dy.hydro_force_torque(0.0, 0.01, 0.0, 0.1, 0.2, 0.3, 10.0, 20.0, 30.0, model(**ALL_OFF))
    assert f == (0.0,) * 6


STATE = (0.0, 0.0035, 0.0, 0.12, -0.05, 0.02, 3.0, -4.0, 25.0)  # centre 2.25 mm above y_ref: bottom below it


def single(term):
    return model(**{**ALL_OFF, term: True})


def test_drag_switch_gives_the_drag_law():
    x, y, z, vx, vy, vz, wx, wy, wz = STATE
    u = log_law_velocity(y, U_STAR, Y_REF, Y_R, KAPPA)
    f = dy.hydro_force_torque(*STATE, single("drag"))
    assert f == (*drag_force(u - vx, -vy, -vz, D, RHO_F, NU, 0), 0.0, 0.0, 0.0)


def test_shear_lift_switch_gives_the_lift_law():
    x, y, z, vx, vy, vz, wx, wy, wz = STATE
    top = log_law_velocity(y + D / 2, U_STAR, Y_REF, Y_R, KAPPA) - vx
    bottom = log_law_velocity(y - D / 2, U_STAR, Y_REF, Y_R, KAPPA) - vx
    assert bottom == -vx  # this state's bottom is below the roughness level, where u = 0
    f = dy.hydro_force_torque(*STATE, single("shear_lift"))
    assert f == (0.0, shear_lift_force(top**2, bottom**2, D, RHO_F, 0.2), 0.0, 0.0, 0.0, 0.0)
    # the full |u_r|² of top and bottom differ by the same amount
    full = shear_lift_force(top**2 + vy**2 + vz**2, bottom**2 + vy**2 + vz**2, D, RHO_F, 0.2)
    assert f[1] == pytest.approx(full, rel=1e-12)


def test_magnus_switch_uses_spin_relative_to_the_fluid():
    x, y, z, vx, vy, vz, wx, wy, wz = STATE
    u = log_law_velocity(y, U_STAR, Y_REF, Y_R, KAPPA)
    half_vorticity_z = -0.5 * log_law_gradient(y, U_STAR, Y_REF, Y_R, KAPPA)
    f = dy.hydro_force_torque(*STATE, single("magnus"))
    assert f == (*magnus_force(wx, wy, wz - half_vorticity_z, vx - u, vy, vz, D, RHO_F), 0.0, 0.0, 0.0)


def test_spin_torque_switch_uses_spin_relative_to_the_fluid():
    x, y, z, vx, vy, vz, wx, wy, wz = STATE
    half_vorticity_z = -0.5 * log_law_gradient(y, U_STAR, Y_REF, Y_R, KAPPA)
    f = dy.hydro_force_torque(*STATE, single("spin_torque"))
    assert f == (0.0, 0.0, 0.0, *spin_torque(wx, wy, wz - half_vorticity_z, D, RHO_F, NU))


def test_terms_add_up():
    total = np.array(dy.hydro_force_torque(*STATE, model()))
    parts = sum(np.array(dy.hydro_force_torque(*STATE, single(t))) for t in TERMS)
    np.testing.assert_allclose(total, parts, rtol=1e-14, atol=1e-14 * np.abs(total).max())


def test_particle_at_rest_in_shear_flow_is_lifted():
    for y in (0.004, 0.01, 0.03):
        f = dy.hydro_force_torque(0.0, y, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, single("shear_lift"))
        assert f[1] > 0.0


def test_no_shear_lift_in_uniform_flow():
    # u* = 0: the fluid is at rest everywhere, top and bottom see the same relative velocity
    f = dy.hydro_force_torque(0.0, 0.01, 0.0, 0.3, -0.1, 0.05, 0.0, 0.0, 0.0, model(u_star=0.0, **{
        **ALL_OFF, "shear_lift": True}))
    assert f == (0.0,) * 6


def test_co_rotating_particle_gets_no_torque_and_no_magnus():
    y = 0.01
    wz = -0.5 * log_law_gradient(y, U_STAR, Y_REF, Y_R, KAPPA)  # ω = ½∇×u
    u = log_law_velocity(y, U_STAR, Y_REF, Y_R, KAPPA)
    f = dy.hydro_force_torque(0.0, y, 0.0, u + 0.1, 0.05, 0.0, 0.0, 0.0, wz, model(drag=False, shear_lift=False))
    assert f == (0.0,) * 6


def test_non_rotating_particle_is_spun_towards_the_fluid_rotation():
    out = rhs([0.0, 0.01, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0], model())
    assert out[8] < 0.0 and out[6] == 0.0 and out[7] == 0.0  # the flow's vorticity is −du/dy ẑ


def test_spin_is_driven_by_the_torque_over_m_d2_over_10():
    mdl = model(drag=False, shear_lift=False, magnus=False)
    state = list(STATE)
    m, _ = masses()
    t = dy.hydro_force_torque(*state, mdl)[3:]
    np.testing.assert_allclose(rhs(state, mdl)[6:], np.array(t) / (m * D * D / 10.0), rtol=1e-15)


def test_fluid_acceleration_term():
    y, vy = 0.01, 0.2
    state = [0.0, y, 0.0, 0.1, vy, 0.0, 0.0, 0.0, 0.0]
    m, m_f = masses()
    dudy = log_law_gradient(y, U_STAR, Y_REF, Y_R, KAPPA)
    on = rhs(state, model(fluid_accel=True))
    off = rhs(state, model(fluid_accel=False))
    assert on[3] - off[3] == pytest.approx(0.5 * m_f * vy * dudy / (m + 0.5 * m_f), rel=1e-9)
    assert on[4:].tolist() == off[4:].tolist()
    # it is part of the added-mass force: nothing without added mass
    assert rhs(state, model(fluid_accel=True, added_mass=False)).tolist() == \
        rhs(state, model(fluid_accel=False, added_mass=False)).tolist()


@settings(deadline=None, max_examples=200)
@given(st.floats(min_value=-0.005, max_value=0.1), st.tuples(*[st.floats(-1.0, 1.0)] * 3),
       st.tuples(*[st.floats(-300.0, 300.0)] * 3))
def test_torque_dissipates_relative_spin(y, v, w):
    f = dy.hydro_force_torque(0.0, y, 0.0, *v, *w, model())
    half_vorticity = np.array([0.0, 0.0, -0.5 * log_law_gradient(y, U_STAR, Y_REF, Y_R, KAPPA)])
    assert np.dot(f[3:], np.array(w) - half_vorticity) <= 0.0


# --- terminal settling, against scipy's integrator --------------------------------------------------------------

@pytest.mark.parametrize("law", sorted(DRAG_LAWS.values()))
@pytest.mark.parametrize("d", [0.5e-3, 2e-3])
def test_terminal_settling_velocity(d, law):
    from scipy.integrate import solve_ivp

    mdl = dy.pack_model(d=d, rho_s=RHO_S, rho_f=RHO_F, nu=NU, u_star=0.0, y_ref=0.0, y_r=1e-4, drag_law=law,
                        shear_lift=False, magnus=False)
    w_s = settling_velocity(d, RHO_S, RHO_F, NU, 9.81, law)
    m, m_f = masses(d)
    # relaxation time; drag grows at least linearly with speed, so the error decays at least like exp(−t/τ)
    tau = w_s * (m + 0.5 * m_f) / ((m - m_f) * 9.81)
    sol = solve_ivp(dy.derivatives_py, (0.0, 35.0 * tau), np.array([0.0, 1.0, 0.0] + [0.0] * 6), args=(mdl,),
                    method="DOP853", rtol=1e-12, atol=1e-15)
    assert sol.success
    vy = sol.y[4]
    assert abs(vy[-1]) == pytest.approx(w_s, rel=1e-6)
    assert np.all(np.diff(vy) <= 1e-10 * w_s) and np.all(-vy <= w_s * (1 + 1e-10))  # from below, no overshoot
    assert np.all(sol.y[[3, 5, 6, 7, 8]] == 0.0)


# --- the DEM form -----------------------------------------------------------------------------------------------

@pytest.mark.parametrize("kw", [{}, {"fluid_accel": True}, {"added_mass": False},
                                {"gravity": (0.5, -9.8, 0.1), "drag_law": "yen"}])
def test_dem_force_reproduces_the_motion(kw):
    mdl = model(**kw)
    m, m_f = masses()
    c_m = 0.0 if kw.get("added_mass") is False else 0.5
    big_m = m + c_m * m_f
    g = mdl[dy.M_GX:dy.M_GZ + 1]
    for state in (STATE, (0.0, 0.02, 0.0, 0.4, 0.1, -0.05, -10.0, 0.0, 60.0)):
        f = np.array(dy.dem_force_torque(*state, mdl))
        out = rhs(state, mdl)
        np.testing.assert_allclose((f[:3] + big_m * g) / big_m, out[3:6], rtol=0, atol=1e-14 * 9.81)
        np.testing.assert_allclose(f[3:] / (m * D * D / 10.0), out[6:], rtol=1e-15)


# --- numba and plain Python give the same numbers ---------------------------------------------------------------

def _probe_values(dy):
    """Kernel outputs on a fixed set of models and states, as float.hex strings (runs in a subprocess too)."""
    import math

    import numpy as np

    from salt_core import flow, forces

    rng = np.random.default_rng(20240611)
    d, y_ref, y_r = 5e-3, 1.25e-3, 5e-3 / 30.0
    models = []
    for law in (0, 1, 2):
        for fluid_accel in (False, True):
            models.append(dy.pack_model(d=d, rho_s=2650.0, rho_f=998.2, nu=1.004e-6, gravity=(0.3, -9.8, 0.05),
                                        u_star=0.04, y_ref=y_ref, y_r=y_r, drag_law=law, fluid_accel=fluid_accel))
    models.append(dy.pack_model(d=d, rho_s=2650.0, rho_f=998.2, nu=1.004e-6, u_star=0.0, y_ref=y_ref, y_r=y_r,
                                drag=False, magnus=False, added_mass=False))
    states = [np.array([0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]),  # at rest in still fluid: zero drag
              np.array([0.0, 0.01, 0.0, 0.5, 0.0, 0.0, 0.0, 0.0,
                        -0.5 * flow.log_law_gradient(0.01, 0.04, y_ref, y_r, 0.41)])]  # co-rotating
    for _ in range(40):
        s = np.empty(9)
        s[0:3] = rng.uniform(-0.1, 0.1, 3)
        s[1] = rng.uniform(-0.006, 0.06)
        s[3:6] = rng.uniform(-1.0, 1.0, 3)
        s[6:9] = rng.uniform(-200.0, 200.0, 3)
        states.append(s)
    states.append(np.array([0.0, 0.03, 0.0, 3.0, 0.0, 0.0, 0.0, 0.0, 0.0]))  # Re ~ 1.5e4
    values = []
    out = np.empty(9)
    for mdl in models:
        for s in states:
            values.extend(dy.hydro_force_torque(*(float(c) for c in s), mdl))
            values.extend(dy.dem_force_torque(*(float(c) for c in s), mdl))
            dy.derivatives(s, mdl, out)
            values.extend(out)
    for re in np.geomspace(1e-6, 2e5, 57):
        for law in (0, 1, 2):
            values.append(forces.drag_coefficient(float(re), law))
        values.append(forces.rotation_coefficient(float(re)))
    values.extend(forces.spin_torque(1.0, -2.0, math.pi, 2e-3, 998.2, 1.004e-6))
    return [float(v).hex() for v in values]


_PROBE_MAIN = """
import json, sys
if sys.argv[1] == "no-numba":
    # YADE's python: no numba, no scipy, the module loaded from its file
    sys.modules["numba"] = None
    sys.modules["scipy"] = None
    import importlib.util
    spec = importlib.util.spec_from_file_location("yade_side_dynamics", sys.argv[2])
    dy = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(dy)
    from salt_core._jit import HAVE_NUMBA
    assert not HAVE_NUMBA
else:
    import salt_core.dynamics as dy
print(json.dumps(_probe_values(dy)))
"""


def _run_probe(mode, extra_env):
    script = textwrap.dedent(inspect.getsource(_probe_values)) + _PROBE_MAIN
    env = {**os.environ, **extra_env, "PYTHONPATH": str(REPO)}
    res = subprocess.run([sys.executable, "-c", script, mode, str(REPO / "salt_core" / "dynamics.py")],
                         capture_output=True, text=True, env=env, cwd=REPO, timeout=120)
    assert res.returncode == 0, res.stderr
    return json.loads(res.stdout)


@pytest.mark.skipif(not HAVE_NUMBA, reason="numba not installed: nothing to compare the plain-Python run with")
@pytest.mark.parametrize("mode, env", [("disable-jit", {"NUMBA_DISABLE_JIT": "1"}), ("no-numba", {})],
                         ids=["NUMBA_DISABLE_JIT", "numba-and-scipy-absent"])
def test_compiled_and_plain_python_agree_bitwise(mode, env):
    assert hasattr(dy.derivatives, "py_func")  # this process runs the compiled kernels
    jitted = _probe_values(dy)
    plain = _run_probe(mode, env)
    assert len(plain) == len(jitted)
    mismatches = [(i, a, b) for i, (a, b) in enumerate(zip(jitted, plain)) if a != b]
    assert not mismatches, mismatches[:10]


@pytest.mark.skipif(not HAVE_NUMBA, reason="numba not installed")
def test_kernels_are_callable_from_compiled_code():
    import numba

    @numba.njit
    def step(state, mdl, dt):
        out = np.empty(9)
        dy.derivatives(state, mdl, out)
        f = dy.hydro_force_torque(state[0], state[1], state[2], state[3], state[4], state[5],
                                  state[6], state[7], state[8], mdl)
        return state + dt * out, f[1]

    state = np.array(STATE)
    new, fy = step(state, model(), 1e-4)
    np.testing.assert_allclose(new, state + 1e-4 * rhs(state, model()), rtol=1e-15)
    assert fy == dy.hydro_force_torque(*STATE, model())[1]


def test_centre_flow_branches_of_the_log_law():
    """Side 0 is the log law itself (zero up to y_ref + y_r, then u*/κ ln((y - y_ref)/y_r), gradient u*/(κ (y - y_ref)));
    side -1 is its branch at rest continued above the roughness level; side +1 its logarithm continued below it."""
    m = model()
    u_star, y_ref, y_r, kappa = m[dy.M_U_STAR], m[dy.M_Y_REF], m[dy.M_Y_R], m[dy.M_KAPPA]
    above, below = y_ref + 3.0 * y_r, y_ref + 0.5 * y_r
    for y in (above, below, y_ref + y_r):
        assert dy.centre_flow(y, m) == (log_law_velocity(y, u_star, y_ref, y_r, kappa),
                                        log_law_gradient(y, u_star, y_ref, y_r, kappa))
    m[dy.M_FLOW_SIDE] = -1.0
    assert dy.centre_flow(above, m) == (0.0, 0.0)
    m[dy.M_FLOW_SIDE] = 1.0
    u, dudy = dy.centre_flow(below, m)
    assert math.isclose(u, u_star / kappa * math.log(0.5), rel_tol=1e-14)
    assert math.isclose(dudy, u_star / (kappa * 0.5 * y_r), rel_tol=1e-14)
    assert dy.centre_flow(above, m) == dy.centre_flow(above, model())
