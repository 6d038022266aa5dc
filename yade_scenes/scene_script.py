"""The script YADE executes: ``PYTHON scene_script.py --launcher YADE PROGRESS.jsonl``, fed on its stdin.

PYTHON is the interpreter named on the first line of the ``yade`` launcher script YADE (Debian's python3), which
this script loads as a module, not as ``__main__``: YADE's TCP Python prompt and XML-RPC server start only when the
launcher runs as ``__main__`` (``yade -n -x scene_script.py ...``, which also works, opens both on all interfaces).

Its stdin is the runner's queue (:mod:`yade_scenes.runner`): a header line ``{"repo_root": ...}``, then one line
``{"index": i, "scene": {...}}`` per scene, each read when the scene before it has ended, until end of file. Every
scene runs in the same YADE (``O.reset()`` between them), and the script appends JSON lines to PROGRESS.jsonl,
flushed at once so that a crash loses nothing already computed: ``{"event": "start", "index": i}`` before scene i
and ``{"event": "result", "index": i, ...}`` after it, each followed by a byte on stdout that wakes the runner. A
Python exception in a scene is recorded as a failed scene and the script reads the next one; a segfault or abort
kills the process, and the runner launches another for the scenes still queued.

Runs under Debian's python3 with YADE (numpy 1.24, no numba); imports salt_core.dynamics from the repository root
named in the header (its kernels then run as plain Python).

Time stepping. NewtonIntegrator is leap-frog: during step k the forces are evaluated at x(t_k) and the stored
velocity becomes v(t_k + dt/2). The hydrodynamic force needs v(t_k); it is taken as
v(t_k − dt/2) + a(t_k − dt)·dt/2, with a the acceleration of the previous step as measured when the previous step
was checked too, else the acceleration the imposed force and gravity give (exact without a contact), and the
initial velocity is set to v0 − a0·dt/2 so that the run starts from the exact state0; where the step changes, the
stored velocity is set again from the synchronised one. The collision log uses the same synchronised estimates
without contact force: "before" is the state at the first step whose geometry shows the contact, "after" the state
at the first step whose geometry no longer shows it (ViscEl's clipped force is zero over the last part of the
overlap, the "tail": ``t_force_end`` is the last step with a non-zero normal force). How many steps run between two
checks of the state, and at which step, is in :func:`run_scene`.

With ``flow_engine = "native"`` the fluid force comes from YADE's HydroForceEngine instead, whose vertical is z: the
scene is built in the rotated frame (X, Y, Z) = (x, −z, y) and every state is turned back before it is used or
reported.
"""

import json
import math
import os
import sys
import time
import traceback


def load_yade(launcher):
    """Run the ``yade`` launcher script as the module ``yade_launcher`` (so without its servers) with the options
    ``-n -x``: it sets up YADE's paths, plugins and logging as ``yade`` does."""
    import importlib.machinery
    import importlib.util

    argv = sys.argv
    sys.argv = [launcher, "-n", "-x"]
    try:
        loader = importlib.machinery.SourceFileLoader("yade_launcher", launcher)
        module = importlib.util.module_from_spec(importlib.util.spec_from_loader("yade_launcher", loader))
        loader.exec_module(module)
    finally:
        sys.argv = argv


def main():
    args = sys.argv[1:]
    if args[:1] == ["--launcher"]:
        load_yade(args[1])
        args = args[2:]
    out_path = args[0]
    lines = iter(sys.stdin.readline, "")   # one line at a time: the next scene is written when this one has ended
    root = json.loads(next(lines)).get("repo_root")
    if root and root not in sys.path:
        sys.path.insert(0, root)
    with open(out_path, "a") as out:
        for line in lines:
            item = json.loads(line)
            index, scene = item["index"], item["scene"]
            emit(out, {"event": "start", "index": index, "name": scene["name"]})
            wall = time.time()
            try:
                result = run_scene(scene)
            except Exception:
                result = {"status": "failed", "message": traceback.format_exc()}
            result.update(event="result", index=index, name=scene["name"], wall_time=time.time() - wall)
            emit(out, result)


def emit(out, record):
    out.write(json.dumps(record) + "\n")
    out.flush()
    try:
        os.write(1, b"\n")   # wakes the runner, which waits on this process's stdout
    except OSError:           # the runner has gone (and this process goes with it)
        pass


def to_yade(v, native):
    """salt_core (x, y, z), y up, to the frame of the scene: HydroForceEngine's (X, Y, Z) = (x, −z, y), Z up."""
    return (v[0], -v[2], v[1]) if native else tuple(v)


def from_yade(v, native):
    """Inverse of :func:`to_yade`, for a tuple or a YADE Vector3 (its components in one call: indexing costs three,
    tuple(Vector3) is 10x slower)."""
    a, b, c = v if v.__class__ is tuple else v.__getinitargs__()
    return (a, c, -b) if native else (a, b, c)


def fell_below(x, scene):
    """Status of a particle below the zone: ``passed_through`` the bed, or ``left_bed`` over its edge (no bed
    sphere centre within d_b horizontally: the exported sector and its margin were too small for this path)."""
    near = min(((x[0] - b["centre"][0]) ** 2 + (x[2] - b["centre"][2]) ** 2) ** 0.5 - b["d"]
               for b in scene["bed"]) if scene["bed"] else 1.0
    if near > 0.0:
        return "left_bed", "fell over the edge of the exported bed (margin too small for this path)"
    return "passed_through", "fell below the bed zone between bed spheres"


def hertz_young(law, m_eff, r_eff):
    """Young modulus [Pa] whose Hertz impact at law['v_ref'] lasts law['tc'] (identical materials, E* = E/(2(1-ν²)))."""
    e_star = m_eff / math.sqrt(r_eff * law["v_ref"]) * (2.868 / law["tc"]) ** 2.5
    return 2.0 * (1.0 - law["poisson"] ** 2) * e_star


def build_scene(scene):
    """O.reset() and build the bodies, materials and engines of ``scene``; returns (particle id, {body id: bed},
    insert), ``insert(bed)`` adding a bed sphere to the scene later. With ``bed_on_demand`` the bed spheres are left
    to ``insert`` (:class:`OnDemandBed`)."""
    from yade import O, utils
    from yade.wrapper import (Bo1_Sphere_Aabb, ForceResetter, FrictMat, HydroForceEngine, Ig2_Sphere_Sphere_ScGeom,
                              InsertionSortCollider, InteractionLoop, Ip2_FrictMat_FrictMat_MindlinPhys,
                              Ip2_ViscElMat_ViscElMat_ViscElPhys, Law2_ScGeom_MindlinPhys_Mindlin,
                              Law2_ScGeom_ViscElPhys_Basic, NewtonIntegrator, ViscElMat)

    O.reset()
    native = scene.get("flow_engine") == "native"
    law = scene["contact"]
    derived = scene["derived"]
    d_s = scene["d_s"]
    if law["kind"] == "viscel":
        mat = ViscElMat(tc=law["tc"], en=law["en"], et=law["et"], frictionAngle=derived["friction_angle"],
                        density=scene["rho_s"])
        ip2 = Ip2_ViscElMat_ViscElMat_ViscElPhys()
        law2 = Law2_ScGeom_ViscElPhys_Basic()
    else:
        d_b = scene["bed"][0]["d"] if scene["bed"] else d_s
        r_eff = 0.25 * d_s * d_b / (0.5 * (d_s + d_b))
        mat = FrictMat(young=hertz_young(law, derived["yade_mass"], r_eff), poisson=law["poisson"],
                       frictionAngle=derived["friction_angle"], density=scene["rho_s"])
        ip2 = Ip2_FrictMat_FrictMat_MindlinPhys(en=law["en"], es=law["et"])
        law2 = Law2_ScGeom_MindlinPhys_Mindlin()
    O.materials.append(mat)
    bed_of = {}

    def insert(bed):
        body = utils.sphere(to_yade(bed["centre"], native), 0.5 * bed["d"], fixed=True, material=mat, mask=0b11)
        if law["kind"] == "viscel":
            body.state.mass *= law["fixed_mass_factor"]
        bed_of[O.bodies.append(body)] = bed

    def particle():
        s = scene["state0"]
        body = utils.sphere(to_yade(s[0:3], native), 0.5 * d_s, fixed=False, material=mat, mask=0b01)
        body.state.mass = derived["yade_mass"]
        body.state.inertia = (derived["inertia"],) * 3
        return O.bodies.append(body)

    if scene.get("bed_on_demand"):
        pid = particle()
    else:
        for bed in scene["bed"]:
            insert(bed)
        pid = particle()
    gravity = to_yade(scene["gravity"], native)
    engines = [
        ForceResetter(),
        InsertionSortCollider([Bo1_Sphere_Aabb()], avoidSelfInteractionMask=0b10),
        InteractionLoop([Ig2_Sphere_Sphere_ScGeom()], [ip2], [law2]),
        NewtonIntegrator(damping=0.0, gravity=gravity),
    ]
    if native:
        nat = derived["native"]
        hydro = HydroForceEngine(densFluid=nat["dens_fluid"], viscoDyn=nat["visco_dyn"], zRef=nat["z_ref"],
                                 gravity=gravity, deltaZ=nat["delta_z"], expoRZ=3.1, lift=nat["lift"],
                                 Cl=nat["cl"], nCell=nat["n_cell"], vCell=1.0, radiusPart=0.5 * d_s, ids=[pid],
                                 phiMax=0.64)
        engines.insert(3, hydro)
    O.engines = engines
    O.dt = scene["dt"]
    if native:
        hydro.initialization()  # after the bodies exist (else segfault, docs/yade.md)
        hydro.vxFluid = nat["vx_fluid"]
        hydro.phiPart = [0.0] * nat["n_cell"]
    return pid, bed_of, insert


class Contacts:
    """The open contacts of the particle and the closed ones, with their log records (see the module docstring).

    The particle's only possible partners are bed spheres (the bed's masks keep bed spheres from interacting), and an
    interaction is real once its geometry exists until YADE resets it. So while ``O.interactions.countReal()`` equals
    the number of open contacts and each of their interactions is still real with a positive depth, the set of
    overlaps :meth:`touching` would find is the open one: :meth:`follow` then reads their depth and force from the
    objects kept (``watch``) without walking the interactions. Anything else (a real interaction more or fewer, one
    reset, a depth not positive, bed spheres that interact) walks them as :meth:`touching` does."""

    def __init__(self, pid, bed_of, t0):
        from yade import O

        self.pid, self.bed_of, self.t0 = pid, bed_of, t0
        self.interactions = O.interactions
        self.count_real = O.interactions.countReal
        self.active = {}      # bed body id -> open collision record
        self.closed = []
        # (record, interaction, geometry, the norm of its normal force) of each open contact: the force is a
        # reference into the interaction's physics, its norm() that of the force after each step
        self.watch = []

    def touching(self):
        """{bed body id: (interaction, geometry, penetration depth)} of the contacts whose geometry shows an
        overlap after the last step."""
        now = {}
        pid = self.pid
        for inter in self.interactions.withBody(pid):
            if inter.isReal:
                geom = inter.geom
                depth = geom.penetrationDepth
                if depth > 0.0:
                    now[inter.id1 if inter.id2 == pid else inter.id2] = (inter, geom, depth)
        return now

    def follow(self, t) -> bool:
        """After a step at time t: the open contacts' depth and force when the set of overlaps is the open one
        (see the class docstring), True; False when only :meth:`touching` can tell (records then partly updated
        with the same values :meth:`update` gives them)."""
        watch = self.watch
        if self.count_real() != len(watch):
            return False
        for rec, inter, geom, force_norm in watch:
            if not inter.isReal:
                return False
            depth = geom.penetrationDepth
            if not depth > 0.0:
                return False
            if depth > rec["max_penetration"]:
                rec["max_penetration"] = depth
            if force_norm() > 0.0:
                rec["t_force_end"] = self.t0 + t
        return True

    def update(self, now, t, state):
        """Open and close records for the overlaps ``now`` seen at time t (``state()`` gives x, v, w there);
        True when a contact began or ended."""
        changed = False
        x = v = w = None
        watch = []
        for other, (inter, geom, depth) in now.items():
            rec = self.active.get(other)
            if rec is None:
                if x is None:
                    x, v, w = state()
                bed = self.bed_of[other]
                c = bed["centre"]
                dist = math.sqrt(sum((x[k] - c[k]) ** 2 for k in range(3)))
                rec = {"t_start": self.t0 + t, "bed_index": bed["index"], "margin": bed["margin"],
                       "normal": [(x[k] - c[k]) / dist for k in range(3)],
                       "position_before": list(x), "v_before": list(v), "w_before": list(w),
                       "max_penetration": 0.0, "t_force_end": self.t0 + t}
                self.active[other] = rec
                changed = True
            if depth > rec["max_penetration"]:
                rec["max_penetration"] = depth
            force_norm = inter.phys.normalForce.norm
            if force_norm() > 0.0:
                rec["t_force_end"] = self.t0 + t
            watch.append((rec, inter, geom, force_norm))
        for other in [o for o in self.active if o not in now]:
            if x is None:
                x, v, w = state()
            rec = self.active.pop(other)
            rec.update(t_end=self.t0 + t, position_after=list(x), v_after=list(v), w_after=list(w))
            self.closed.append(rec)
            changed = True
        self.watch = watch
        return changed


def bed_gap(x, centres, reach, top=None):
    """Smallest surface gap [m] between the particle at ``x`` and the bed spheres, and whether the particle is off
    the bed's edge: no sphere centre within contact reach horizontally, at a level where the lattice would hold it
    (below the highest contact level ``top``, default that of ``centres``). (inf, False) without a bed."""
    return bed_distances(x, centres, reach, top)[:2]


def bed_distances(x, centres, reach, top=None):
    """:func:`bed_gap`'s (gap, off) and the edge margin [m]: the least horizontal distance from ``x`` to a sphere
    centre less that sphere's contact reach (> 0 off the edge; -inf without a bed)."""
    if centres is None or not len(centres):
        return math.inf, False, -math.inf
    import numpy

    d = centres - numpy.array(x)
    horizontal = d[:, 0] * d[:, 0] + d[:, 2] * d[:, 2]
    top = float((centres[:, 1] + reach).max()) if top is None else top
    off = bool((horizontal > reach * reach).all() and x[1] < top)
    edge = float((numpy.sqrt(horizontal) - reach).min())
    return float((numpy.sqrt(horizontal + d[:, 1] * d[:, 1]) - reach).min()), off, edge


class GapBound:
    """The gap to the bed, evaluated exactly only where a decision needs it.

    The gap to a fixed set of spheres is 1-Lipschitz in the particle's position and the edge margin in its
    horizontal position, so one exact evaluation at x_ref bounds both near it: |gap(x) - gap_ref| <= |x - x_ref|,
    and the particle is on the bed while edge_ref + |x - x_ref|_h < 0. A test the bound decides has the exact
    test's answer; ``invalidate()`` when the set of spheres changes."""

    def __init__(self, distances, top):
        self.distances, self.top = distances, top   # distances(x) -> (gap, off, edge margin)
        self.ref = None

    def invalidate(self) -> None:
        self.ref = None

    def exact(self, x):
        """(gap, off) at ``x``, the new reference."""
        if self.ref is None or self.ref[0] != x:
            gap, off, edge = self.distances(x)
            self.ref = (x, gap, off, edge)
        return self.ref[1], self.ref[2]

    def bounds(self, x):
        """(lower bound, upper bound) of the gap at ``x`` (both the exact gap at the reference); None where the
        particle may be off the edge (then only :meth:`exact` decides)."""
        if self.ref is None:
            return None
        xr, gap, _, edge = self.ref
        if xr == x:
            return gap, gap
        dx, dy, dz = x[0] - xr[0], x[1] - xr[1], x[2] - xr[2]
        h = math.sqrt(dx * dx + dz * dz)
        # the margins cover the round-off of the exact evaluations (far below any gap a decision compares)
        if x[1] < self.top and edge + h * (1.0 + 1e-9) + 1e-15 >= 0.0:
            return None
        travel = math.sqrt(dx * dx + dy * dy + dz * dz) * (1.0 + 1e-9) + 1e-15
        return gap - travel, gap + travel


#: With ``bed_on_demand``, a bed sphere enters the scene once the particle's centre comes within its contact reach
#: plus INSERT_REACH bed diameters horizontally of it, measured from the place of the last insertion (the anchor),
#: which moves on when the particle is REFRESH_STEP bed diameters from it; between two checks the particle travels
#: at most MAX_TRAVEL bed diameters. A sphere not yet in the scene is then more than INSERT_REACH - REFRESH_STEP
#: (> MAX_TRAVEL) diameters beyond reach at every check: it cannot be touched before the next one inserts it.
INSERT_REACH, REFRESH_STEP, MAX_TRAVEL = 2.0, 0.5, 1.0


class OnDemandBed:
    """The bed spheres of a ``bed_on_demand`` scene: which are in YADE's scene, and the gap to the bed.

    ``gap(x)`` is :func:`bed_gap` over the spheres in the scene, capped at the least gap a sphere not yet in it can
    have ((INSERT_REACH - REFRESH_STEP) d_b): exact wherever it decides a step (the near-bed distance is far
    smaller). The off-edge test needs only the spheres in the scene (those within contact reach are all there)."""

    def __init__(self, beds, centres, reach, d_b, insert):
        import numpy

        self.beds, self.centres, self.reach, self.insert = beds, centres, reach, insert
        self.pending = numpy.ones(len(beds), dtype=bool)
        self.refresh_step, self.cap = REFRESH_STEP * d_b, (INSERT_REACH - REFRESH_STEP) * d_b
        self.insert_reach = reach + INSERT_REACH * d_b
        self.top = float((centres[:, 1] + reach).max())
        self.anchor = None
        self.inside = numpy.zeros(0, dtype=numpy.int64)
        self.inside_centres, self.inside_reach = centres[self.inside], reach[self.inside]

    def refresh(self, x):
        """Insert the spheres near ``x`` once the particle has moved REFRESH_STEP from the anchor; True if any."""
        import numpy

        if self.anchor is not None and math.hypot(x[0] - self.anchor[0], x[2] - self.anchor[2]) <= self.refresh_step:
            return False
        self.anchor = x
        d0, d2 = self.centres[:, 0] - x[0], self.centres[:, 2] - x[2]
        new = numpy.flatnonzero(self.pending & (d0 * d0 + d2 * d2 < self.insert_reach * self.insert_reach))
        for k in new:
            self.insert(self.beds[int(k)])
        self.pending[new] = False
        if new.size:
            self.inside = numpy.flatnonzero(~self.pending)
            self.inside_centres, self.inside_reach = self.centres[self.inside], self.reach[self.inside]
        return bool(new.size)

    def gap(self, x):
        return self.distances(x)[:2]

    def distances(self, x):
        """:func:`bed_distances` over the spheres in the scene, the gap capped (see the class docstring)."""
        gap, off, edge = bed_distances(x, self.inside_centres, self.inside_reach, self.top)
        return min(gap, self.cap), off, edge


def safe_time(distance, speed, acc):
    """Longest time [s] in which a particle at ``speed`` [m/s] with acceleration at most ``acc`` [m/s²] travels
    less than ``distance`` [m] (inf for an infinite distance)."""
    if distance == math.inf:
        return math.inf
    if distance <= 0.0:
        return 0.0
    if acc <= 0.0:
        return distance / speed if speed > 0.0 else math.inf
    return 2.0 * distance / (speed + math.sqrt(speed * speed + 2.0 * acc * distance))


def run_scene(scene):
    """Build and step one scene; returns its result record (status, collisions, final state, ...).

    The loop alternates *checks* and runs of plain ``O.step()``. A check reads the state, tests the endings,
    chooses the time step (``dt_free`` far from the bed, ``dt`` near it or in contact), evaluates the fluid force
    when it is due, and says how many steps may follow before the next check: as many as the particle needs to
    come halfway to the near-bed distance or to a zone boundary at its speed and at most |a| + g of acceleration,
    capped by the next force evaluation and trajectory sample. Steps near the bed look for contacts after each
    step (a contact that begins or ends calls a check at once); steps far from it do nothing else.
    """
    if scene.get("crash") == "raise":
        raise RuntimeError("fault injected by the scene option crash='raise'")
    if scene.get("crash") == "abort":
        os.abort()
    while scene.get("crash") == "hang":
        time.sleep(1.0)
    if scene.get("bare_steps"):
        return bare_run(scene)
    run = SceneRun(scene)
    while True:
        n = run.check()
        if n is None:
            break
        run.advance(n)
    return run.result()


def bare_run(scene):
    """The scene built and stepped ``bare_steps`` times by plain ``O.step()`` at its contact dt: YADE's own cost."""
    from yade import O

    t0 = time.perf_counter()
    build_scene(scene)
    O.dt = scene["dt"]
    n = int(scene["bare_steps"])
    t1 = time.perf_counter()
    for _ in range(n):
        O.step()
    return {"status": "bare", "n_steps": n,
            "counters": {"build_seconds": t1 - t0, "bare_seconds": time.perf_counter() - t1}}


class SceneRun:
    """One scene's state between checks (see :func:`run_scene`)."""

    def __init__(self, scene):
        from yade import O

        self.O, self.scene = O, scene
        self.pid, self.bed_of, insert = build_scene(scene)
        self.native = scene.get("flow_engine") == "native"
        self.st = O.bodies[self.pid].state
        # vel and angVel are references into the state (pos is a copy): their components as they are now
        self.vel_now, self.angvel_now = self.st.vel.__getinitargs__, self.st.angVel.__getinitargs__
        self.forces = O.forces
        self.dt_contact = scene["dt"]
        self.dt_free = scene.get("dt_free") or self.dt_contact
        self.interval_free = scene.get("force_interval") or 0.0
        self.interval_near = ((scene.get("near_force_steps") or 1) * self.dt_contact if self.interval_free
                              else 0.0)
        self.near_gap = scene["derived"]["near_gap"]
        self.free_step = self.dt_free > self.dt_contact
        self.t_max = scene["t_max"]
        self.t0 = scene["t0"]
        self.g = scene["gravity"]
        self.g_norm = math.sqrt(sum(c * c for c in self.g))
        self.mass = scene["derived"]["yade_mass"]
        self.inertia = scene["derived"]["inertia"]
        self.inertia_contact = scene["derived"].get("inertia_contact", self.inertia)
        self.zone = scene["zone"]
        self.stop = scene["stop"]
        self.rest_drift = self.stop.get("rest_drift")
        self.rest_span = 0.05 * self.stop["stuck_time"]   # the longest span in contact
        self.n_stop = scene["stop_after_collisions"]
        self.sample_dt = scene["sample_dt"]
        self.centres = self.reach = None
        if scene["bed"]:
            import numpy

            self.centres = numpy.array([b["centre"] for b in scene["bed"]], dtype=float)
            self.reach = numpy.array([0.5 * (b["d"] + scene["d_s"]) for b in scene["bed"]], dtype=float)
        self.on_demand = None
        if scene.get("bed_on_demand") and self.centres is not None:
            d_b = max(b["d"] for b in scene["bed"])
            self.on_demand = OnDemandBed(scene["bed"], self.centres, self.reach, d_b, insert)
            self.on_demand.refresh(tuple(scene["state0"][0:3]))
            self.max_travel = MAX_TRAVEL * d_b
        if self.on_demand is not None:
            self.gaps = GapBound(self.on_demand.distances, self.on_demand.top)
        elif self.centres is not None and len(self.centres):
            self.gaps = GapBound(lambda x: bed_distances(x, self.centres, self.reach),
                                 float((self.centres[:, 1] + self.reach).max()))
        else:
            self.gaps = GapBound(lambda x: bed_distances(x, None, None), -math.inf)
        self.fluid = None
        if scene["model"] is not None:
            import salt_core.dynamics as dynamics

            self.model = [float(m) for m in scene["model"]]  # plain floats: the pure-Python kernel runs 3x faster
            self.fluid = dynamics.dem_force_torque  # F + (m - m_f) g - M g, and T (the analytic run's source)
        self.impose = self.fluid is not None and not self.native  # native: HydroForceEngine applies the force
        self.eddy_end = math.inf
        if scene.get("eddies"):
            from salt_core.layouts import M_TURB_U

            _, self.eddy_index, end, fluct = scene["eddies"]
            self.model[M_TURB_U:M_TURB_U + 3] = [float(c) for c in fluct]
            self.eddy_end = end - self.t0
        self.contacts = Contacts(self.pid, self.bed_of, self.t0)
        self._start()

    def gap_to_bed(self, x):
        return self.gaps.exact(x)

    def force_torque(self, x, v, w):
        if self.fluid is None:
            return (0.0, 0.0, 0.0), (0.0, 0.0, 0.0)
        f = self.fluid(x[0], x[1], x[2], v[0], v[1], v[2], w[0], w[1], w[2], self.model)
        return (float(f[0]), float(f[1]), float(f[2])), (float(f[3]), float(f[4]), float(f[5]))

    def _impose(self, f, tq) -> None:
        if self.native:
            f, tq = to_yade(f, True), to_yade(tq, True)
        self.forces.setPermF(self.pid, f)
        self.forces.setPermT(self.pid, tq)

    def _start(self) -> None:
        scene, native, st, g = self.scene, self.native, self.st, self.g
        self.x = x = tuple(scene["state0"][0:3])
        self.v = v = tuple(scene["state0"][3:6])
        self.w = w = tuple(scene["state0"][6:9])
        self.f, self.tq = f, tq = self.force_torque(x, v, w)
        self.far = self.dt_free > self.dt_contact and self.gap_to_bed(x)[0] > (self.near_gap + 2.0 * math.sqrt(
            sum(c * c for c in v)) * self.dt_free)
        self.dt = dt = self.dt_free if self.far else self.dt_contact
        self.inertia_now = self.inertia
        acc = tuple(f[k] / self.mass + g[k] for k in range(3))
        alpha = tuple(tq[k] / self.inertia_now for k in range(3))
        self.acc_free, self.alpha_free = acc, alpha
        # leap-frog start: the stored velocity is the one half a step before t = 0
        self.O.dt = dt
        st.vel = to_yade([v[k] - 0.5 * dt * acc[k] for k in range(3)], native)
        st.angVel = to_yade([w[k] - 0.5 * dt * alpha[k] for k in range(3)], native)
        if self.impose:
            self._impose(f, tq)
        self.counters = {"steps_free": 0, "steps_near": 0, "checks": 0, "force_evaluations": 1}
        self.t_force = 0.0
        self.samples = []
        self.next_sample = 0.0
        self.slow_since = None
        self.status, self.message = None, ""
        self.step = 0
        self.t = 0.0
        self.measured_from = None   # (step, vh, wh) of the last check, for a measured acceleration one step later
        self.changed = False        # a contact began or ended since the last check

    def check(self):
        """Read the state, test the endings, set the step and the force: the number of steps until the next check,
        or None when the scene has ended (``status`` says how)."""
        active = self._observe()
        if self.status is not None or self._ended(active):
            return None
        if self.t >= self.eddy_end - 1e-9 * self.dt:
            self._next_eddy()
        gap, vel, near = self._gap(active)
        if self.status is not None:
            return None
        switched = self._set_step(active, gap, near)
        self._refresh_force()
        return self._span(active, vel, near, switched)

    def _observe(self):
        """The synchronised state of this step (and a trajectory sample); the active contacts."""
        native, st, dt = self.native, self.st, self.dt
        self.counters["checks"] += 1
        x, vh, wh = st.pos.__getinitargs__(), self.vel_now(), self.angvel_now()
        if native:
            x, vh, wh = from_yade(x, True), from_yade(vh, True), from_yade(wh, True)
        self.x = x
        measured_from = self.measured_from
        # (the per-component expressions written out: this runs once a step in free flight)
        if measured_from is not None and measured_from[0] == self.step - 1:
            # one step since the last check: the acceleration of that step, as measured (contact included)
            v0, w0 = measured_from[1], measured_from[2]
            acc = ((vh[0] - v0[0]) / dt, (vh[1] - v0[1]) / dt, (vh[2] - v0[2]) / dt)
            alpha = ((wh[0] - w0[0]) / dt, (wh[1] - w0[1]) / dt, (wh[2] - w0[2]) / dt)
        elif native:
            acc, alpha = self._free_accelerations()
        else:
            # force, torque and inertia are those of the last check's span
            acc, alpha = self.acc_free, self.alpha_free
        self.vh, self.wh, self.acc, self.alpha = vh, wh, acc, alpha
        h = 0.5 * dt
        self.v = v = (vh[0] + h * acc[0], vh[1] + h * acc[1], vh[2] + h * acc[2])
        self.w = w = (wh[0] + h * alpha[0], wh[1] + h * alpha[1], wh[2] + h * alpha[2])
        active = self.contacts.active
        t, sample_dt = self.t, self.sample_dt
        if sample_dt and t >= self.next_sample - 1e-12 * sample_dt:
            self.samples.append([self.t0 + t, *x, *v, *w])
            self.next_sample += sample_dt
        if not math.isfinite(sum(x) + sum(v) + sum(w)):   # a NaN or an infinity in any component
            self.status, self.message = "failed", "non-finite particle state (time step too large for the contact?)"
        return active

    def _next_eddy(self) -> None:
        """The next eddy, drawn by salt_core's rule (salt_core.turbulence) from this scene's state: the same draws
        by index as the analytic run; its force is imposed at once."""
        from salt_core.dynamics import centre_flow
        from salt_core.turbulence import begin_eddy

        self.eddy_index += 1
        state = list(self.x) + list(self.v) + list(self.w)
        life = begin_eddy(self.eddy_index, state, centre_flow(self.x[1], self.model)[0], self.model)
        self.eddy_end = self.t + life
        self.changed = True
        self.counters["eddies"] = self.counters.get("eddies", 0) + 1

    def _free_accelerations(self):
        """(linear, angular) acceleration the imposed force, torque and gravity give."""
        f, tq, m, g, i = self.f, self.tq, self.mass, self.g, self.inertia_now
        return (f[0] / m + g[0], f[1] / m + g[1], f[2] / m + g[2]), (tq[0] / i, tq[1] / i, tq[2] / i)

    def _ended(self, active) -> bool:
        """The endings other than the bed's: stuck, the zone left, the collisions wanted, the time limit."""
        x, v, t, stop, zone = self.x, self.v, self.t, self.stop, self.zone
        # at rest is the centre at rest, as in salt_core: a grain held in a pocket while the flow spins it only
        # grinds there
        self.speed = speed = math.sqrt(v[0] ** 2 + v[1] ** 2 + v[2] ** 2)
        drift = self.rest_drift
        if drift and self.slow_since is not None:
            r = self.rest_at
            if (x[0] - r[0]) ** 2 + (x[1] - r[1]) ** 2 + (x[2] - r[2]) ** 2 > drift * drift:
                self.slow_since = None       # moved on: a rest begins again where it is
        if active and speed < stop["stuck_speed"]:
            if self.slow_since is None:
                self.slow_since, self.rest_at = t, x
            if t - self.slow_since >= stop["stuck_time"]:
                self.status = "stuck"
                self.message = (f"in contact and slower than {stop['stuck_speed']} m/s for {stop['stuck_time']} s"
                                + (f", the centre within {drift:g} m of one place" if drift else ""))
                return True
        elif not drift:
            self.slow_since = None
        if zone is not None and not active:
            if x[1] > zone[1] and v[1] > 0.0:
                self.status = "left_zone"
                return True
            if x[1] < zone[0]:
                self.status, self.message = fell_below(x, self.scene)
                return True
        if self.n_stop and not active and len(self.contacts.closed) >= self.n_stop:
            self.status = "collisions"
            return True
        if t >= self.t_max - 0.5 * self.dt:
            self.status = "time_limit"
            return True
        return False

    def _gap(self, active):
        """(gap to the bed or a lower bound of it, speed, near-bed distance); ends the scene when it left the bed
        or reached it in a free-flight step. ``gap_exact`` says which the gap is (:class:`GapBound`)."""
        x, v = self.x, self.v
        if self.on_demand is not None and self.on_demand.refresh(x):
            self.gaps.invalidate()
        # in contact the step is the contact's and the scene cannot leave the bed: no gap needed
        off_edge = False
        if active:
            gap, self.gap_exact = 0.0, True
        else:
            bound = self.gaps.bounds(x)
            if bound is None or (self.far and bound[0] < 0.0):
                (gap, off_edge), self.gap_exact = self.gaps.exact(x), True
            else:
                gap, self.gap_exact = bound[0], bound[0] == bound[1]
        self.gap_now = gap
        self.gap_high = gap if self.gap_exact else bound[1]
        vel = self.speed   # (_ended's)
        near = self.near_gap + 2.0 * vel * self.dt_free
        if off_edge and not active:
            self.status, self.message = "left_bed", ("went over the edge of the exported bed (margin too small for "
                                                     "this path)")
        elif self.far and gap < 0.0:
            self.status, self.message = "failed", "the particle reached a bed sphere during a free-flight step"
        return gap, vel, near

    def _set_step(self, active, gap, near) -> bool:
        """The contact's step near the bed, the free-flight one elsewhere, and the inertia of the mode; True when
        the step changed."""
        st, native = self.st, self.native
        want_far = self.free_step and not active and self._gap_above(gap, near if self.far else 1.5 * near)
        new_dt = self.dt_free if want_far else self.dt_contact
        switched = new_dt != self.dt
        if switched:
            # re-start the leap-frog at the new step from the synchronised state
            v, w, acc, alpha = self.v, self.w, self.acc, self.alpha
            st.vel = to_yade([v[k] - 0.5 * new_dt * acc[k] for k in range(3)], native)
            st.angVel = to_yade([w[k] - 0.5 * new_dt * alpha[k] for k in range(3)], native)
            self.O.dt = self.dt = new_dt
            self.far = want_far
            self.changed = True
        new_inertia = self.inertia_contact if active else self.inertia
        if new_inertia != self.inertia_now:
            st.inertia = (new_inertia,) * 3
            self.inertia_now = new_inertia
        return switched

    def _gap_above(self, gap, threshold) -> bool:
        """Whether the exact gap exceeds ``threshold``, from ``gap`` (:meth:`_gap`'s) or the upper bound when one
        of them decides."""
        if gap > threshold or self.gap_exact:
            return gap > threshold
        if self.gap_high <= threshold:
            return False
        self.gap_now = self.gaps.exact(self.x)[0]
        self.gap_exact = True
        return self.gap_now > threshold

    def _refresh_force(self) -> None:
        """The fluid force at this state, when it is due."""
        interval = self.interval_free if self.far else self.interval_near
        if self.impose and (self.changed or interval == 0.0 or self.t - self.t_force >= interval * (1.0 - 1e-9)):
            x, v, w = self.x, self.v, self.w
            h = 0.5 * (interval - self.dt) if self.far else 0.0
            if h > 0.0:
                # the kicks of the held force's k steps want the force at their times: their mean is the force
                # (k - 1)/2 steps ahead, predicted along this acceleration (second order, as the leap-frog)
                acc, alpha = self.acc, self.alpha
                x = (x[0] + h * (v[0] + 0.5 * h * acc[0]), x[1] + h * (v[1] + 0.5 * h * acc[1]),
                     x[2] + h * (v[2] + 0.5 * h * acc[2]))
                v = (v[0] + h * acc[0], v[1] + h * acc[1], v[2] + h * acc[2])
                w = (w[0] + h * alpha[0], w[1] + h * alpha[1], w[2] + h * alpha[2])
            self.f, self.tq = self.force_torque(x, v, w)
            self._impose(self.f, self.tq)
            self.t_force = self.t
            self.counters["force_evaluations"] += 1
        self.changed = False
        self.interval = interval

    def _span(self, active, vel, near, switched) -> int:
        """How many steps may follow before the next check, and (``quiet``) how many of the first of them cannot
        begin a contact (no look for contacts needed after them)."""
        t, x, zone, dt_free, interval = self.t, self.x, self.zone, self.dt_free, self.interval
        # the acceleration without contact force: the contact log's states are taken at steps next to a contact's
        # start and end, where the contact force is zero or clipped to zero
        # (native: HydroForceEngine's force is known only as measured, at every step)
        self.acc_free, self.alpha_free = acc_free, _ = ((self.acc, self.alpha) if self.native
                                                        else self._free_accelerations())
        # (``if a < span: span = a`` is min(span, a))
        span = min(self.t_max, self.eddy_end) - t
        if self.impose:
            a = self.t_force + interval - t
            if a < span:
                span = a
        elif self.native and 0.0 < span:
            span = 0.0
        if self.sample_dt:
            a = self.next_sample - t
            if a < span:
                span = a
        if active:
            a = self.rest_span
            if a < span:
                span = a
        else:
            a_max = math.sqrt(acc_free[0] * acc_free[0] + acc_free[1] * acc_free[1]
                              + acc_free[2] * acc_free[2]) + self.g_norm
            if zone is not None:
                span = min(span, safe_time(0.5 * min(abs(x[1] - zone[0]), abs(zone[1] - x[1])), vel, a_max))
            if not self.far:
                span = min(span, 0.5 * dt_free)
        if self.on_demand is not None and vel > 0.0:
            span = min(span, self.max_travel / vel)
        if self.far and not active:
            reach = safe_time(0.5 * (self.gap_now - near), vel, a_max)
            if reach < span and not self.gap_exact:     # the bound would shorten the span: the exact gap decides
                self.gap_now, self.gap_exact = self.gaps.exact(x)[0], True
                reach = safe_time(0.5 * (self.gap_now - near), vel, a_max)
            span = min(span, reach)
        n = max(1, int(span / self.dt + 1e-9))
        # half the gap (or its bound) at the speed and acceleration bound: no sphere reached in these steps
        self.quiet = 0
        if not (active or self.far or self.native or self.gap_now <= 0.0):
            quiet = safe_time(0.5 * self.gap_now, vel, a_max)
            self.quiet = n if quiet >= n * self.dt else int(quiet / self.dt)   # (inf without a bed)
        self.measured_from = (self.step, self.vh, self.wh) if n == 1 and not switched else None
        return n

    def advance(self, n: int) -> None:
        """``n`` steps: plain ones far from the bed, near it each followed by a look for contacts (a contact that
        begins or ends stops the run of steps)."""
        O, dt = self.O, self.dt
        if self.far:
            for _ in range(n):
                O.step()
            self.step += n
            self.t += n * dt
            self.counters["steps_free"] += n
            return
        st, native, contacts = self.st, self.native, self.contacts
        acc_free, alpha_free = self.acc_free, self.alpha_free
        quiet = min(n, self.quiet)
        for _ in range(quiet):
            O.step()
            self.t += dt
        self.step += quiet
        self.counters["steps_near"] += quiet
        t, follow, vel_now, angvel_now = self.t, contacts.follow, self.vel_now, self.angvel_now
        done = 0
        for _ in range(n - quiet):
            xb, vb, wb = st.pos, vel_now(), angvel_now()
            O.step()
            done += 1
            if follow(t):
                t += dt
                continue

            def state_before():
                vs, ws = from_yade(vb, native), from_yade(wb, native)
                return (from_yade(xb, native), tuple(vs[k] + 0.5 * dt * acc_free[k] for k in range(3)),
                        tuple(ws[k] + 0.5 * dt * alpha_free[k] for k in range(3)))

            now = contacts.touching()
            if (now or contacts.active) and contacts.update(now, t, state_before):
                self.changed = True
                t += dt
                break
            t += dt
        self.t = t
        self.step += done
        self.counters["steps_near"] += done

    def result(self) -> dict:
        """The scene's record."""
        O, native, t = self.O, self.native, self.t
        open_contacts = []
        for rec in self.contacts.active.values():
            rec.update(t_end=None, position_after=None, v_after=None, w_after=None)
            open_contacts.append(rec)
        bed_ids = set(self.bed_of)
        potential = real = 0
        for inter in O.interactions:
            if inter.id1 in bed_ids and inter.id2 in bed_ids:
                potential += 1
                real += bool(inter.isReal)
        bed_bodies = []
        if self.scene.get("diagnostics"):
            for bid, bed in self.bed_of.items():
                b = O.bodies[bid]
                bed_bodies.append({"index": bed["index"], "centre": list(from_yade(b.state.pos, native)),
                                   "mass": b.state.mass})
        return {
            "status": self.status,
            "bed_bodies": bed_bodies,
            "message": self.message,
            "t_final": self.t0 + t,
            "final_state": list(self.x) + list(self.v) + list(self.w),
            "n_steps": self.step,
            "counters": self.counters,
            "collisions": self.contacts.closed,
            "open_contacts": open_contacts,
            "bed_bed_interactions": {"potential": potential, "real": real},
            "samples": self.samples,
        }


if __name__ == "__main__":
    main()
