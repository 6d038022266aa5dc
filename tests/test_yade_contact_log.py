"""The scene script's contact log followed through the kept interactions (``Contacts.follow``) against the walk of
the particle's interactions after every step (``Contacts.touching``, the log's definition): the same records, bit
for bit, on scenes whose contacts begin, end and overlap. Real YADE (marked ``yade``)."""

import json
import math
import subprocess
import textwrap
from dataclasses import replace

import pytest

from yade_scenes.runner import REPO_ROOT, clean_environment, find_yade
from yade_scenes.spec import BedSphere, ContactLaw, SceneSpec, StopRules

pytestmark = pytest.mark.yade

D = 0.005
RHO = 2650.0
STICKING = {"dt_free": 5e-5, "force_interval": 2e-4, "near_force_steps": 4}

DRIVER = textwrap.dedent("""
    import json, sys
    sys.path.insert(0, {root!r})
    sys.path.insert(0, {scripts!r})
    import scene_script as ss
    ss.load_yade({yade!r})
    scenes = json.load(open(sys.argv[1]))
    follow, kept = ss.Contacts.follow, [0, 0]

    def counted(self, t):
        done = follow(self, t)
        kept[0] += done and bool(self.watch)
        kept[1] += 1
        return done

    ss.Contacts.follow = counted
    out = {{"follow": [ss.run_scene(sc) for sc in scenes], "kept": kept}}
    ss.Contacts.follow = lambda self, t: False   # every step walks the interactions
    out["walk"] = [ss.run_scene(sc) for sc in scenes]
    json.dump(out, open(sys.argv[2], "w"))
""")


def water(u_star):
    from salt_core import dynamics

    return tuple(dynamics.pack_model(d=D, rho_s=RHO, rho_f=998.2, nu=1.004e-6, u_star=u_star, y_ref=0.00125,
                                     y_r=0.005 / 30, drag_law=0))


def pocket_landing():
    """Dropped into a pocket of three touching spheres: bounces, settles on all three, stuck (open contacts)."""
    r = D / math.sqrt(3.0)
    bed = tuple(BedSphere(index=k, centre=(r * math.cos(2 * math.pi * k / 3 + 0.3), 0.0,
                                           r * math.sin(2 * math.pi * k / 3 + 0.3)), d=D) for k in range(3))
    return SceneSpec(name="pocket", d_s=D, rho_s=RHO,
                     state0=(5e-5, (math.sqrt(2.0 / 3.0) + 0.1) * D, -3e-5, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0), bed=bed,
                     model=water(0.0), contact=ContactLaw(e=0.65, mu=0.1, beta0=0.0, tc=2e-4), dt=2e-4 / 25,
                     t_max=1.0, zone=(-D, 3 * D), stop=StopRules(stuck_speed=2e-3, stuck_time=0.02),
                     contact_inertia="M", **STICKING)


def rolling(u_star, on_demand):
    """Set down on a square layer of touching spheres in a flow: it rolls and hops from sphere to sphere, on one,
    two or more at once."""
    bed = tuple(BedSphere(index=i * 7 + j, centre=(i * D, 0.0, (j - 3) * D), d=D)
                for i in range(-2, 30) for j in range(7))
    y = math.sqrt(D * D - (0.5 * D) ** 2) + 0.02 * D
    return SceneSpec(name=f"rolling{u_star}", d_s=D, rho_s=RHO, state0=(0.5 * D, y, 0.1 * D, 0.05, 0.0, 0.0,
                                                                        0.0, 0.0, 0.0),
                     bed=bed, model=water(u_star), contact=ContactLaw(e=0.65, mu=0.1, beta0=0.0, tc=2e-4),
                     dt=2e-4 / 25, t_max=0.4, zone=(-D, 4 * D), stop=StopRules(stuck_speed=2e-3, stuck_time=0.02),
                     contact_inertia="M", sample_dt=2e-3, bed_on_demand=on_demand, **STICKING)


@pytest.fixture(scope="module")
def records(tmp_path_factory):
    yade = find_yade()
    tmp = tmp_path_factory.mktemp("contact_log")
    specs = [pocket_landing(), rolling(0.03, True), rolling(0.045, False)]
    (tmp / "scenes.json").write_text(json.dumps([s.to_json() for s in specs]))
    (tmp / "driver.py").write_text(DRIVER.format(root=str(REPO_ROOT), scripts=str(REPO_ROOT / "yade_scenes"),
                                                 yade=yade))
    python = open(yade, "rb").readline()[2:].decode().strip()
    proc = subprocess.run([python, str(tmp / "driver.py"), str(tmp / "scenes.json"), str(tmp / "out.json")],
                          env=clean_environment(), capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr[-3000:]
    return json.loads((tmp / "out.json").read_text())


def test_followed_contacts_log_what_the_walk_after_every_step_logs(records):
    assert len(records["follow"]) == len(records["walk"]) == 3
    for a, b in zip(records["follow"], records["walk"]):
        assert json.dumps(a, sort_keys=True) == json.dumps(b, sort_keys=True)


def test_the_scenes_exercise_the_contact_log(records):
    pocket, rolling_on_demand, rolling_all = records["follow"]
    assert pocket["status"] == "stuck" and len(pocket["open_contacts"]) == 3
    for rec in (rolling_on_demand, rolling_all):
        assert len(rec["collisions"]) >= 10, rec["status"]
        # contacts that overlap in time: the particle on two spheres at once
        spans = sorted((c["t_start"], c["t_end"]) for c in rec["collisions"])
        assert any(b[0] < a[1] for a, b in zip(spans, spans[1:]))
    # most steps in contact were followed without a walk
    kept, looked = records["kept"]
    assert kept > 0.5 * looked
