"""Acceptance tests of the YADE cross-check, with the real YADE (marked ``yade``).

All scenes but the crash batch run in one batch of two YADE processes (module fixture), so the file costs a few
YADE start-ups. Reference answers: Walton's hard-sphere law (own small implementation below), the clipped-oscillator
restitution, salt_core's settling velocity, and the exact sector positions.
"""

import math

import numpy as np
import pytest

from yade_scenes.export import scene_from_entry
from yade_scenes.runner import find_yade, run_scenes
from yade_scenes.spec import BedSphere, ContactLaw, SceneSpec, StopRules

pytestmark = pytest.mark.yade

D = 0.01          # particle and bed sphere diameter in the impact tests [m]
RHO = 2650.0
TC = 1e-5
SPEED = 0.5       # impact speed [m/s]
E_TARGETS = (0.3, 0.65, 0.9)
SLIDING_ANGLES = (65.0, 75.0, 85.0)   # from the normal; sliding for tan θ > 7μ(1+e)/2 = 1.73 (θ > 60°)
STICKING = ((0.0, 10.0), (0.0, 30.0), (0.0, 45.0), (0.3, 20.0), (0.3, 40.0))  # (β0, angle from the normal)
MU = 0.3


def walton(v, w, n, a, e, mu, beta0):
    """Walton's hard-sphere law (docs/model.md §4): post-impact velocity and spin."""
    v, w, n = np.asarray(v, float), np.asarray(w, float), np.asarray(n, float)
    u = v - a * np.cross(w, n)
    un = np.dot(u, n) * n
    ut = u - un
    nut = np.linalg.norm(ut)
    beta = beta0 if nut == 0 else min(beta0, -1 + 3.5 * mu * (1 + e) * np.linalg.norm(un) / nut)
    v2 = v - (1 + e) * un - (2 / 7) * (1 + beta) * ut
    w2 = w + 5 / (7 * a) * (1 + beta) * np.cross(n, ut)
    return v2, w2


def impact(name, e, angle_deg, *, mu=MU, beta0=0.0, kind="viscel", ratio=200):
    """A sphere hitting one fixed sphere from above, ``angle_deg`` off the normal (+y), no gravity, no fluid."""
    gap = 1e-3 * D
    th = math.radians(angle_deg)
    law = ContactLaw(kind=kind, e=e, mu=mu, beta0=beta0, tc=TC, v_ref=SPEED)
    return SceneSpec(name=name, d_s=D, rho_s=RHO,
                     state0=(0.0, D + gap, 0.0, SPEED * math.sin(th), -SPEED * math.cos(th), 0, 0, 0, 0),
                     bed=(BedSphere(index=0, centre=(0.0, 0.0, 0.0), d=D),), gravity=(0.0, 0.0, 0.0),
                     contact=law, dt=TC / ratio, t_max=2 * gap / (SPEED * math.cos(th)) + 5 * TC,
                     stop_after_collisions=1)


def added_mass_impact(name, angle_deg, beta0, contact_inertia):
    """An oblique impact in water at rest (added mass on, no gravity): the DEM mass is M = m + C_m m_f."""
    base = impact(name, 0.65, angle_deg, beta0=beta0)
    model = fluid_model(D, RHO, gravity=(0.0, 0.0, 0.0))
    return SceneSpec.from_json({**base.to_json(), "model": list(model), "contact_inertia": contact_inertia})


def native_scene(name, engine, flow):
    """Settling (fluid at rest) or a flight in the log-law flow, with HydroForceEngine's terms only."""
    from salt_core import dynamics

    model = dynamics.pack_model(d=5e-3, rho_s=RHO, rho_f=998.2, nu=1.004e-6, u_star=0.04 if flow else 0.0,
                                y_ref=0.00125, y_r=0.005 / 30, drag_law="yade-hydro", magnus=False,
                                spin_torque=False, added_mass=False, shear_lift=flow)
    state0, t_max, rng = ((0, 0.01, 0, 0.2, 0.3, 0, 0, 0, 0), 0.05, (0.003, 0.05)) if flow else \
        ((0, 0.5, 0, 0, 0, 0, 0, 0, 0), 1.0, (-0.1, 0.6))
    return SceneSpec(name=name, d_s=5e-3, rho_s=RHO, state0=state0, model=tuple(model),
                     contact=ContactLaw(e=0.65, mu=0.1, beta0=0.0, tc=1e-3), dt=5e-5, t_max=t_max,
                     flow_engine=engine, native_range=rng, native_cells=4000)


def pocket_scene():
    """A sphere at rest touching three fixed spheres (an equilateral triangle of side d_b) under gravity."""
    d_b, d_s = 0.005, 0.005
    r = d_b / math.sqrt(3.0)
    bed = tuple(BedSphere(index=k, centre=(r * math.cos(2 * math.pi * k / 3), 0.0, r * math.sin(2 * math.pi * k / 3)),
                          d=d_b) for k in range(3))
    h = math.sqrt((0.5 * (d_s + d_b)) ** 2 - r * r)
    law = ContactLaw(e=0.65, mu=0.1, beta0=0.0, tc=1e-4)
    return SceneSpec(name="pocket", d_s=d_s, rho_s=RHO, state0=(0.0, h, 0.0, 0, 0, 0, 0, 0, 0), bed=bed,
                     contact=law, dt=2e-6, t_max=0.2, zone=(-0.01, 0.01),
                     stop=StopRules(stuck_speed=2e-3, stuck_time=0.02))


def fluid_model(d, rho_s, *, u_star=0.0, drag_law=0, **switches):
    from salt_core import dynamics

    return dynamics.pack_model(d=d, rho_s=rho_s, rho_f=998.2, nu=1.004e-6, u_star=u_star, y_ref=0.00125,
                               y_r=0.005 / 30, drag_law=drag_law, **switches)


def settling_scene(d, law, t_max):
    model = fluid_model(d, RHO, drag_law=law)
    return SceneSpec(name=f"settle_{d}_{law}", d_s=d, rho_s=RHO, state0=(0, 0, 0, 0, 0, 0, 0, 0, 0),
                     model=tuple(model), contact=ContactLaw(e=0.65, mu=0.1, beta0=0.0, tc=1e-3), dt=5e-5,
                     t_max=t_max)


def flight_scene():
    """Free flight in vacuum under gravity: leap-frog with the half-step start is exact for constant g."""
    return SceneSpec(name="flight", d_s=D, rho_s=RHO, state0=(0.0, 0.0, 0.0, 0.3, 1.0, -0.2, 5.0, -3.0, 1.0),
                     contact=ContactLaw(e=0.65, mu=0.1, beta0=0.0, tc=1e-3), dt=1e-5, t_max=0.1, t0=2.0,
                     sample_dt=0.01)


def sector_and_scene():
    """A salt_core sector with one extension, exported with a margin ring, the particle entering the zone above it."""
    from salt_core import bed

    rng = np.random.default_rng(7)
    d_b, d_s = 0.005, 0.005
    sector = bed.build_sector(rng, bed.HEXAGONAL, d_b, d_b / 3, 0.0, 0.0)
    sector = bed.extend_sector(sector, rng, 1.0, 0.1)
    zone = bed.bed_zone(d_s, d_b)
    model = fluid_model(d_s, RHO, u_star=0.04)
    state0 = (-0.004, zone[1], 0.0, 0.4, -0.25, 0.0, 0.0, 0.0, 0.0)
    spec = scene_from_entry(name="sector", sector=sector, state0=state0, model=model, contact=(0.65, 0.1, 0.0),
                            d_s=d_s, rho_s=RHO, zone=zone, tc=1e-4, t_max=0.03, margin_seed=3)
    spec = SceneSpec.from_json({**spec.to_json(), "diagnostics": True})
    return sector, spec


@pytest.fixture(scope="module")
def batch(tmp_path_factory):
    find_yade()
    specs = [impact(f"head_{e}", e, 0.0, ratio=500) for e in E_TARGETS]  # e scatters ±1.3 % at tc/200
    specs += [impact(f"slide_{a}", 0.65, a) for a in SLIDING_ANGLES]
    specs += [impact(f"stick_{b}_{a}", 0.65, a, beta0=b) for b, a in STICKING]
    specs += [impact("hertz_head", 0.65, 0.0, kind="hertz")]
    specs += [added_mass_impact(f"added_{a}_{ci}", a, 0.3, ci) for a in (20.0, 75.0) for ci in ("m", "M")]
    specs += [pocket_scene(), settling_scene(1e-3, 0, 0.4), settling_scene(5e-3, 2, 1.0), flight_scene()]
    specs += [native_scene("native_settle", "native", False)]
    specs += [native_scene(f"{eng}_flow", eng, True) for eng in ("python", "native")]
    sector, spec = sector_and_scene()
    specs.append(spec)
    # the same entry with a lateral kick: it bounces over the edge of sector and margin
    specs.append(SceneSpec.from_json({**spec.to_json(), "name": "off_edge", "t_max": 0.3,
                                      "state0": list(spec.state0[:5]) + [0.3, 0.0, 0.0, 0.0]}))
    results = run_scenes(specs, tmp_path_factory.mktemp("yade"), processes=2, timeout=120)
    return {s.name: (s, r) for s, r in zip(specs, results)}, sector


def measured(spec, res):
    assert res.status == "collisions", (res.status, res.message, res.stderr)
    assert len(res.collisions) == 1
    return res.collisions[0]


@pytest.mark.parametrize("e", E_TARGETS)
def test_head_on_restitution_within_one_percent(batch, e):
    spec, res = batch[0][f"head_{e}"]
    c = measured(spec, res)
    e_meas = -c["v_after"][1] / c["v_before"][1]
    assert e_meas == pytest.approx(e, rel=0.01)
    assert np.allclose(c["w_after"], 0.0, atol=1e-9)  # head-on: no spin


def test_hertz_mindlin_head_on(batch):
    spec, res = batch[0]["hertz_head"]
    c = measured(spec, res)
    assert -c["v_after"][1] / c["v_before"][1] == pytest.approx(0.65, rel=0.01)


def rebound_angles(spec, c, beta0):
    """(YADE, Walton) rebound angle from the normal [deg]."""
    n = np.asarray(c["normal"])
    v2, _ = walton(c["v_before"], c["w_before"], n, D / 2, spec.contact.e, spec.contact.mu, beta0)

    def angle(v):
        vn = np.dot(v, n)
        return math.degrees(math.atan2(np.linalg.norm(np.asarray(v) - vn * n), vn))

    return angle(c["v_after"]), angle(v2)


@pytest.mark.parametrize("angle", SLIDING_ANGLES)
def test_sliding_rebound_angle_within_one_degree(batch, angle):
    spec, res = batch[0][f"slide_{angle}"]
    c = measured(spec, res)
    yade_angle, walton_angle = rebound_angles(spec, c, 0.0)
    assert abs(yade_angle - walton_angle) < 1.0, (yade_angle, walton_angle)


@pytest.mark.parametrize("beta0, angle", STICKING)
def test_sticking_rebound_angle_within_two_degrees_after_calibration(batch, beta0, angle):
    spec, res = batch[0][f"stick_{beta0}_{angle}"]
    c = measured(spec, res)
    yade_angle, walton_angle = rebound_angles(spec, c, beta0)
    assert abs(yade_angle - walton_angle) < 2.0, (yade_angle, walton_angle, spec.contact.et)


@pytest.mark.parametrize("angle", [20.0, 75.0])
def test_added_mass_impulse_matches_walton_with_contact_inertia_M(batch, angle):
    spec, res = batch[0][f"added_{angle}_M"]
    c = measured(spec, res)
    yade_angle, walton_angle = rebound_angles(spec, c, 0.3)
    assert abs(yade_angle - walton_angle) < 2.0, (yade_angle, walton_angle)
    if angle < 60:  # sticking; sliding with et = 0.24 spins ~15 % too fast (ViscEl's shear spring, docs/yade.md)
        _, w2 = walton(c["v_before"], c["w_before"], c["normal"], D / 2, 0.65, MU, 0.3)
        assert c["w_after"][2] == pytest.approx(w2[2], rel=0.02)


def test_sphere_in_pocket_is_stuck(batch):
    spec, res = batch[0]["pocket"]
    assert res.status == "stuck", (res.status, res.message, res.stderr)
    assert len(res.open_contacts) == 3
    assert np.allclose(res.final_state[0:3:2], 0.0, atol=1e-6)   # still centred over the pocket
    assert abs(res.final_state[1] - spec.state0[1]) < 1e-5


@pytest.mark.parametrize("d, law", [(1e-3, 0), (5e-3, 2)])  # Schiller-Naumann; YADE's 0.44 + 24.4/Re
def test_settling_at_terminal_velocity(batch, d, law):
    from salt_core.forces import settling_velocity

    spec, res = batch[0][f"settle_{d}_{law}"]
    assert res.status == "time_limit", (res.status, res.message, res.stderr)
    w_s = settling_velocity(d, RHO, 998.2, 1.004e-6, 9.81, law)
    assert -res.final_state[4] == pytest.approx(w_s, rel=0.005)
    assert np.allclose(res.final_state[3:6:2], 0.0, atol=1e-12)


def test_native_hydro_force_engine_settles_at_terminal_velocity(batch):
    from salt_core.forces import settling_velocity

    spec, res = batch[0]["native_settle"]
    assert res.status == "time_limit", (res.message, res.stderr)
    w_s = settling_velocity(5e-3, RHO, 998.2, 1.004e-6, 9.81, "yade-hydro")
    assert -res.final_state[4] == pytest.approx(w_s, rel=0.005)


def test_native_flow_agrees_with_the_python_force_loop(batch):
    (_, py), (_, nat) = batch[0]["python_flow"], batch[0]["native_flow"]
    assert py.status == nat.status == "time_limit"
    # HydroForceEngine samples the log law per cell (4000 cells) and takes the lift from cells ± d/2 away
    assert np.allclose(nat.final_state[:3], py.final_state[:3], rtol=0, atol=2e-5)
    assert np.allclose(nat.final_state[3:6], py.final_state[3:6], rtol=0, atol=5e-4)


def test_falling_off_the_exported_bed_is_left_bed(batch):
    spec, res = batch[0]["off_edge"]
    assert res.status == "left_bed", (res.status, res.message, res.stderr)


def test_free_flight_is_exact_and_times_are_salt_core_times(batch):
    spec, res = batch[0]["flight"]
    assert res.status == "time_limit"
    t = res.t_final - spec.t0
    assert t == pytest.approx(0.1)
    x0, v0, g = np.array(spec.state0[:3]), np.array(spec.state0[3:6]), np.array(spec.gravity)
    assert np.allclose(res.final_state[:3], x0 + v0 * t + 0.5 * g * t * t, rtol=0, atol=1e-12)
    assert np.allclose(res.final_state[3:6], v0 + g * t, rtol=0, atol=1e-12)
    assert np.allclose(res.final_state[6:], spec.state0[6:], rtol=0, atol=1e-12)
    assert [round(s[0], 9) for s in res.samples[:3]] == [2.0, 2.01, 2.02]


def test_exported_positions_and_no_bed_bed_interactions(batch):
    scenes, sector = batch
    spec, res = scenes["sector"]
    assert res.status == "time_limit", (res.status, res.stderr)
    n = sector.centres.shape[0]
    got = {b["index"]: b["centre"] for b in res.bed_bodies}
    assert len(got) == len(spec.bed) > n
    for k in range(n):
        assert np.max(np.abs(np.asarray(got[k]) - sector.centres[k])) <= 1e-12
    assert res.n_steps > 1000
    assert res.bed_bed_interactions == {"potential": 0, "real": 0}
    for c in res.collisions:
        assert 0 <= c["bed_index"] < len(spec.bed)
        assert c["margin"] == (c["bed_index"] >= n)
        assert c["t_end"] > c["t_start"] >= spec.t0


def test_crashing_and_hanging_scenes_do_not_lose_the_others(tmp_path):
    find_yade()
    good = [impact(f"ok{k}", 0.65, 0.0) for k in range(3)]
    bad = {mode: SceneSpec.from_json({**impact(mode, 0.65, 0.0).to_json(), "crash": mode})
           for mode in ("abort", "raise", "hang")}
    results = run_scenes([good[0], bad["abort"], good[1], bad["raise"], bad["hang"], good[2]], tmp_path,
                         processes=1, timeout=2.0)
    assert [r.name for r in results] == ["ok0", "abort", "ok1", "raise", "hang", "ok2"]
    assert [r.status for r in results] == ["collisions", "failed", "collisions", "failed", "failed", "collisions"]
    assert "died" in results[1].message and "exit code -6" in results[1].message
    assert "fault injected" in results[3].message
    assert "timed out after 2 s" in results[4].message
    assert results[0].collisions[0]["v_after"] == results[2].collisions[0]["v_after"]  # deterministic
    assert len(list(tmp_path.glob("stderr-*"))) == 3  # launched again after the abort and after the hang


def test_cli_export_then_run(monkeypatch, tmp_path):
    from test_yade_scenes import export_with_fake_entries

    from yade_scenes.runner import read_results

    parser, out = export_with_fake_entries(monkeypatch, tmp_path, extra=("--t-max", "0.01"))
    args = parser.parse_args(["yade-run", str(out), "--processes", "1"])
    assert args.func(args) == 0
    results = read_results(out / "results.json")
    assert [r.name for r in results] == ["entry0000", "entry0001"]
    assert all(r.status != "failed" for r in results), [r.message for r in results]
    assert results[1].t_final == pytest.approx(0.1 + 0.01, abs=1e-9) or results[1].status != "time_limit"


def test_cli_run_with_a_relative_directory(monkeypatch, tmp_path):
    """`saltation yade-run DIR` with DIR relative to the working directory (as in `report --out report`): YADE runs
    with the work directory as its cwd, so the runner must hand it absolute paths."""
    from test_yade_scenes import export_with_fake_entries

    from yade_scenes.runner import read_results

    parser, out = export_with_fake_entries(monkeypatch, tmp_path, extra=("--t-max", "0.01"))
    monkeypatch.chdir(out.parent)
    args = parser.parse_args(["yade-run", out.name, "--processes", "1"])
    assert args.func(args) == 0
    results = read_results(out / "results.json")
    assert len(results) == 2
    assert all(r.status != "failed" for r in results), [r.message for r in results]
