"""yade_scenes without YADE: specs and their validation, calibration formulas, export, launcher pieces, CLI."""

import argparse
import json
import math

import numpy as np
import pytest

from yade_scenes import calibrate
from yade_scenes.export import bed_spheres, margin_sites, read_scenes, scene_from_entry, write_scenes
from yade_scenes.runner import YadeNotFoundError, clean_environment, find_yade, run_scenes
from yade_scenes.spec import BedSphere, ContactLaw, SceneSpec


def law(**kw):
    return ContactLaw(**{"e": 0.65, "mu": 0.1, "beta0": 0.0, "tc": 1e-5, "et": 0.5, **kw})


def spec(**kw):
    base = dict(name="s", d_s=0.01, rho_s=2650.0, state0=(0,) * 9, contact=law(), dt=1e-7, t_max=0.01)
    return SceneSpec(**{**base, **kw})


# --- the clipped oscillator ----------------------------------------------------------------------------------

def clipped_restitution_numerically(en, tc=1.0):
    """Integrate the ViscEl normal law m δ'' = −(kn δ + cn δ'), clipped at zero force, from δ = 0, δ' = 1."""
    from scipy.integrate import solve_ivp

    gamma, wd = -math.log(en) / tc, math.pi / tc
    k, c = wd**2 + gamma**2, 2 * gamma  # per unit mass

    def force(t, y):
        return k * y[0] + c * y[1]

    force.terminal, force.direction = True, -1
    sol = solve_ivp(lambda t, y: [y[1], -(k * y[0] + c * y[1])], (0, 2 * tc), [0.0, 1.0], events=force,
                    rtol=1e-12, atol=1e-14, first_step=1e-6)
    return -sol.y_events[0][0][1]


@pytest.mark.parametrize("en", [0.05, 0.3, 0.5, 0.8, 0.99])
def test_clipped_restitution_formula_matches_integration(en):
    assert calibrate.restitution_from_en(en) == pytest.approx(clipped_restitution_numerically(en), rel=1e-8)


def test_clipped_restitution_known_value():
    assert calibrate.restitution_from_en(0.5) == pytest.approx(0.5503, abs=1e-4)  # docs/yade.md, measured 0.5503


@pytest.mark.parametrize("e", [0.1354, 0.2, 0.3, 0.65, 0.9, 0.999, 1.0])
def test_en_inversion_round_trip(e):
    en = calibrate.en_for_restitution(e)
    assert en <= e
    assert calibrate.restitution_from_en(en) == pytest.approx(e, rel=1e-12)


def test_en_inversion_rejects_bad_e():
    with pytest.raises(ValueError, match=r"restitution `e` must be in \(exp\(-2\) = 0.1353, 1\].*got 1.5"):
        calibrate.en_for_restitution(1.5)
    with pytest.raises(ValueError, match=r"got 0.1\).*cannot rebound slower.*Hertz"):
        calibrate.en_for_restitution(0.1)  # the clipped oscillator's restitution tends to exp(-2) as en -> 0


def test_beta_from_impact_walton_sticking():
    # sticking impact with beta = 0.3: the contact point's tangential velocity reverses to -0.3 of itself
    a, n = 0.005, np.array([0.0, 1.0, 0.0])
    v, w = np.array([0.2, -1.0, 0.0]), np.zeros(3)
    ut = np.array([0.2, 0.0, 0.0])
    v2 = v - 1.65 * np.array([0, -1.0, 0]) - 2 / 7 * 1.3 * ut
    w2 = w + 5 / (7 * a) * 1.3 * np.cross(n, ut)
    assert calibrate.beta_from_impact(v, w, v2, w2, n, a) == pytest.approx(0.3, rel=1e-12)


def test_et_for_beta_table_interpolation_and_range():
    table = [(0.0001, 0.0, 0.65), (0.1, 0.15, 0.65), (0.5, 0.55, 0.65), (1.0, 0.95, 0.65)]
    assert calibrate.et_for_beta(0.35, 0.65, table=table) == pytest.approx(0.3)
    with pytest.raises(ValueError, match=r"`beta0` = 0.99 cannot be reached.*\[0.0000, 0.9500\]"):
        calibrate.et_for_beta(0.99, 0.65, table=table)


def test_shipped_calibration_covers_defaults():
    et = calibrate.et_for_beta(0.0, 0.65)
    assert 0 < et < 1e-3  # β0 = 0 needs et near 0 (YADE reaches β = 0 at et ≈ 1.5e-4)
    assert ContactLaw(e=0.65, mu=0.1, beta0=0.0).et == pytest.approx(et)


# --- specs ---------------------------------------------------------------------------------------------------

def test_dt_above_tc_over_20_is_refused_with_the_numbers():
    with pytest.raises(ValueError, match=r"`dt` must be <= tc/20 = 5e-07 s .*tc = 1e-05 s \(got 1e-06 s\)"):
        spec(dt=1e-6)


@pytest.mark.parametrize("kw, match", [
    (dict(e=1.2), r"restitution `e` must be in \(0, 1\] \(got 1.2\)"),
    (dict(mu=-0.1), r"`mu` must be >= 0"),
    (dict(kind="dem"), r"`kind` must be one of \('viscel', 'hertz'\) \(got 'dem'\)"),
    (dict(tc=0.0), r"`tc` must be a positive"),
])
def test_contact_law_messages(kw, match):
    with pytest.raises(ValueError, match=match):
        law(**kw)


def test_spec_messages():
    with pytest.raises(ValueError, match=r"`state0` must be 9 finite numbers"):
        spec(state0=(0,) * 6)
    with pytest.raises(ValueError, match=r"`zone` must be \(y_low, y_high\)"):
        spec(zone=(1.0, 0.0))
    with pytest.raises(ValueError, match=r"`crash` must be one of"):
        spec(crash="segv")


def test_mass_inertia_and_model_consistency():
    from salt_core import dynamics

    model = dynamics.pack_model(d=0.01, rho_s=2650.0, rho_f=1000.0, nu=1e-6, u_star=0.0, y_ref=0.0, y_r=1e-4)
    s = spec(model=tuple(model))
    vol = math.pi * 0.01**3 / 6
    assert s.mass == pytest.approx(2650 * vol)
    assert s.yade_mass == pytest.approx((2650 + 0.5 * 1000) * vol)
    assert s.inertia == pytest.approx(2650 * vol * 0.01**2 / 10)   # m d²/10, not M d²/10
    off = dynamics.pack_model(d=0.01, rho_s=2650.0, rho_f=1000.0, nu=1e-6, u_star=0.0, y_ref=0.0, y_r=1e-4,
                              added_mass=False)
    assert spec(model=tuple(off)).yade_mass == pytest.approx(s.mass)
    with pytest.raises(ValueError, match=r"`d_s` = 0.02 differs from the model vector's 0.01"):
        spec(d_s=0.02, model=tuple(model))


def test_native_flow_engine_refuses_terms_it_lacks():
    from salt_core import dynamics

    kw = dict(d=0.01, rho_s=2650.0, rho_f=1000.0, nu=1e-6, u_star=0.0, y_ref=0.0, y_r=1e-4)
    with pytest.raises(ValueError, match=r"drag law 'yade-hydro'"):
        spec(model=tuple(dynamics.pack_model(**kw)), flow_engine="native", native_range=(-1, 1))
    model = dynamics.pack_model(**kw, drag_law="yade-hydro", spin_torque=False, added_mass=False)
    with pytest.raises(ValueError, match=r"no magnus term; pack the model with magnus=False"):
        spec(model=tuple(model), flow_engine="native", native_range=(-1, 1))
    model = dynamics.pack_model(**kw, drag_law="yade-hydro", magnus=False, spin_torque=False, added_mass=False)
    with pytest.raises(ValueError, match=r"needs `native_range`"):
        spec(model=tuple(model), flow_engine="native")
    s = spec(model=tuple(model), flow_engine="native", native_range=(-1, 1), native_cells=10)
    assert len(s.to_json()["derived"]["native"]["vx_fluid"]) == 11


def test_spec_json_round_trip():
    s = spec(bed=(BedSphere(index=0, centre=(0.1, 0.2, 0.3), d=0.01, site=(1, -2)),), zone=(-0.1, 0.1))
    text = json.dumps(s.to_json())
    assert SceneSpec.from_json(json.loads(text)) == s


# --- export --------------------------------------------------------------------------------------------------

@pytest.fixture(scope="module")
def sector():
    from salt_core import bed

    rng = np.random.default_rng(11)
    sec = bed.build_sector(rng, bed.HEXAGONAL, 0.005, 0.005 / 3, 0.01, -0.02)
    return bed.extend_sector(sec, rng, 1.0, 0.3)


def entry_scene(sector, seed=5, **kw):
    from salt_core import bed, dynamics

    model = dynamics.pack_model(d=0.004, rho_s=2650.0, rho_f=998.2, nu=1.004e-6, u_star=0.04, y_ref=0.00125,
                                y_r=0.005 / 30)
    return scene_from_entry(name="e0", sector=sector, state0=(0.0, 0.01, 0.0, 0.3, -0.2, 0, 0, 0, 0),
                            model=model, contact=(0.65, 0.1, 0.0), d_s=0.004, rho_s=2650.0,
                            zone=bed.bed_zone(0.004, 0.005), margin_seed=seed, **kw)


def test_export_keeps_sector_positions_and_numbering(sector):
    s = entry_scene(sector)
    n = sector.centres.shape[0]
    assert n == 29
    for k in range(n):
        b = s.bed[k]
        assert (b.index, b.margin) == (k, False)
        assert np.max(np.abs(np.asarray(b.centre) - sector.centres[k])) <= 1e-12
        assert tuple(b.site) == tuple(sector.sites[k])
    assert all(b.margin and b.index >= n for b in s.bed[n:])


def test_margin_ring_is_the_next_ring_of_the_lattice(sector):
    from salt_core import bed

    extra = margin_sites(sector, 1)
    have = {tuple(s) for s in sector.sites}
    assert not have & {tuple(s) for s in extra}
    for i, j in extra:  # every margin site is a lattice neighbour of some sector site
        x, z = bed.site_xz(sector.kind, sector.d_b, sector.origin_x, sector.origin_z, sector.theta, i, j)
        dist = np.min(np.hypot(sector.centres[:, 0] - x, sector.centres[:, 2] - z))
        assert dist == pytest.approx(sector.d_b, rel=1e-9)
    spheres = bed_spheres(sector, margin_rings=1)
    y = np.array([b.centre[1] for b in spheres if b.margin])
    assert np.all(np.abs(y - sector.y0) <= 3 * sector.sigma + 1e-15)


def test_export_is_deterministic_and_readable(sector, tmp_path):
    a, b = entry_scene(sector, seed=5), entry_scene(sector, seed=5)
    assert a.to_json() == b.to_json()
    assert entry_scene(sector, seed=6).bed[-1] != a.bed[-1]
    write_scenes([a], tmp_path / "scenes.json", about={"seed": 5})
    doc = json.loads((tmp_path / "scenes.json").read_text())
    assert doc["units"].startswith("SI")
    assert read_scenes(tmp_path / "scenes.json") == [a]
    assert a.dt == pytest.approx(a.contact.tc / 50)


# --- launcher and CLI ----------------------------------------------------------------------------------------

def test_clean_environment(monkeypatch):
    monkeypatch.setenv("PYTHONPATH", "/x")
    monkeypatch.setenv("PYTHONHOME", "/y")
    monkeypatch.setenv("VIRTUAL_ENV", "/venv")
    monkeypatch.setenv("PATH", "/venv/bin:/usr/bin")
    env = clean_environment()
    assert not {"PYTHONPATH", "PYTHONHOME", "VIRTUAL_ENV"} & set(env)
    assert env["PYTHONNOUSERSITE"] == "1" and env["OMP_NUM_THREADS"] == "1"
    assert env["PATH"] == "/usr/bin"


def test_missing_yade_says_how_to_install(tmp_path):
    with pytest.raises(YadeNotFoundError, match=r"apt-get install -y yade"):
        find_yade("no-such-yade-binary")
    with pytest.raises(YadeNotFoundError, match=r"apt-get install -y yade"):
        run_scenes([spec()], tmp_path, yade="no-such-yade-binary")


def test_cli_registers_both_commands(tmp_path):
    from yade_scenes.commands import register

    parser = argparse.ArgumentParser(prog="saltation")
    register(parser.add_subparsers(dest="command"))
    args = parser.parse_args(["yade-export", "--config", "c.toml", "--seed", "3", "--entries", "4", "--out", "d"])
    assert (args.seed, args.entries, args.out) == (3, 4, "d")
    args = parser.parse_args(["yade-run", str(tmp_path)])
    with pytest.raises(ValueError, match=r"scenes.json does not exist: run `saltation yade-export"):
        args.func(args)


def fake_bed_entries(params, rng, n):
    """Stand-in for salt_core.saltation.bed_entries: sectors from salt_core.bed, the particle entering above."""
    from types import SimpleNamespace

    from salt_core import bed, saltation

    d_b, d_s = params.bed.diameter, params.particle.diameter
    out = []
    for k in range(n):
        sector = bed.build_sector(rng, bed.HEXAGONAL, d_b, d_b / 3, 0.0, 0.0)
        y_high = saltation.bed_zone(params)[1]
        out.append(SimpleNamespace(index=k, sector=sector, t0=0.1 * k,
                                   state0=np.array([-0.004, y_high, 0.0, 0.3, -0.2, 0.0, 0.0, 0.0, 0.0])))
    return out


def export_with_fake_entries(monkeypatch, tmp_path, entries=2, extra=()):
    from salt_core import saltation

    from yade_scenes.commands import register

    monkeypatch.setattr(saltation, "bed_entries", fake_bed_entries)
    tmp_path.mkdir(parents=True, exist_ok=True)
    config = tmp_path / "run.toml"
    config.write_text("[flow]\nu_star = 0.04\n")
    parser = argparse.ArgumentParser(prog="saltation")
    register(parser.add_subparsers(dest="command"))
    out = tmp_path / "scenes"
    args = parser.parse_args(["yade-export", "--config", str(config), "--seed", "4", "--entries", str(entries),
                              "--out", str(out), *extra])
    assert args.func(args) == 0
    return parser, out


def test_export_command_writes_scenes(monkeypatch, tmp_path):
    _, out = export_with_fake_entries(monkeypatch, tmp_path)
    specs = read_scenes(out / "scenes.json")
    assert [s.name for s in specs] == ["entry0000", "entry0001"]
    assert specs[1].t0 == pytest.approx(0.1)
    assert specs[0].contact.e == 0.65 and specs[0].dt == pytest.approx(1e-4 / 50)
    _, again = export_with_fake_entries(monkeypatch, tmp_path / "again")
    scenes = [json.loads((d / "scenes.json").read_text())["scenes"] for d in (out, again)]
    assert json.dumps(scenes[0]) == json.dumps(scenes[1])   # deterministic, to the last digit


def test_export_command_refuses_a_large_dt(monkeypatch, tmp_path, capsys):
    with pytest.raises(SystemExit):
        export_with_fake_entries(monkeypatch, tmp_path, extra=("--dt-fraction", "10"))
    assert "`--dt-fraction` must be a number >= 20 (got 10)" in capsys.readouterr().err


def test_a_broken_yade_fails_every_scene_once_with_its_exit_code(tmp_path):
    results = run_scenes([spec(name="a"), spec(name="b")], tmp_path, processes=1, yade="false")
    assert [r.status for r in results] == ["failed", "failed"]
    assert all("exit code 1) before the scene started" in r.message for r in results)
    assert len(list(tmp_path.glob("stderr-*"))) == 1   # not re-launched per scene


def test_a_bed_entry_exports_its_sector_and_refuses_what_the_dem_cannot_impose():
    """scene_from_bed_entry: the entry's sector spheres at their exact centres, its entry state and time; a run
    with wet restitution or with the Basset history force is refused with the reason (the DEM force loop imposes
    neither)."""
    from salt_core.params import SaltationParams
    from salt_core.saltation import bed_entries
    from yade_scenes.export import scene_from_bed_entry

    p = SaltationParams().replace(flow={"u_star": 0.1}, contact={"wet": False})
    entry = bed_entries(p, 4, 1)[0]
    scene = scene_from_bed_entry(entry, p, name="e0")
    n = entry.sector.centres.shape[0]
    np.testing.assert_array_equal(np.array([s.centre for s in scene.bed[:n]]), entry.sector.centres)
    assert all(s.margin for s in scene.bed[n:]) and not any(s.margin for s in scene.bed[:n])
    assert scene.state0 == tuple(entry.state0) and scene.t0 == entry.t0
    with pytest.raises(ValueError, match=r"yade-export cannot reproduce `forces.basset` = true"):
        scene_from_bed_entry(entry, p.replace(forces={"basset": True}), name="e0")
    with pytest.raises(ValueError, match=r"yade-export cannot reproduce `contact.wet` = true"):
        scene_from_bed_entry(entry, p.replace(contact={"wet": True}), name="e0")
    # calm flow: the rest is the contact unbroken; with eddies salt_core's rest time, and the drift of a rest
    assert scene.stop.rest_drift is None and scene.eddies is None
    windy = p.replace(flow={"turbulence": "eddies", "stuck_time": 0.4})
    entry = bed_entries(windy, 4, 1)[0]
    scene = scene_from_bed_entry(entry, windy, name="e0")
    assert scene.eddies == entry.eddy and scene.stop.stuck_time == 0.4
    assert scene.stop.rest_drift == pytest.approx(0.01 * windy.particle.diameter)
