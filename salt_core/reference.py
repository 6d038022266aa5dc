"""Reference path: the saltation loop of a salt_core run replayed with :func:`scipy.integrate.solve_ivp`.

:func:`replay` takes a :class:`salt_core.saltation.Trajectory` and integrates the same motion again with a general
purpose solver at a tight tolerance (default DOP853, rtol 1e-12), over *the same bed*: it starts from the same
initial state, and bed entry i of the reference uses sector i of the run, exactly as the run built and extended it
(``Trajectory.sector(i)``). Nothing of the physics is copied: the right-hand side is
:func:`salt_core.dynamics.derivatives_py` (the kernel salt_core's stepper calls in free flight, ``rhs`` with
``MODE_FREE``), collisions go through :func:`salt_core.collision.resolve_contacts` with the same gathering of
simultaneous contacts (every sphere within ``TOUCH_TOL`` of touching that is approaching, plus the one whose event
fired), the same wet restitution and the same tolerances, and the jump and collision records have the layouts and
definitions of :mod:`salt_core.layouts` and the kernels of :mod:`salt_core.records`: a jump runs from the last collision of one bed
entry (take-off) to the first collision of a later entry, its height is the highest centre minus (d_s + d_b)/2.

Events are solve_ivp event functions, located by its root finder on the solver's dense output; a terminal one
ends a *segment* (one solve_ivp call), and the next segment starts from the event's state:

- zone entry (y = y_high, downward) and exit (upward), falling below the zone (y = y_low), the apex (v_y = 0,
  downward; it ends a segment as it ends a step of salt_core's stepper);
- contact with each sphere k of the current sector: gap |r - r_k| - (d_s + d_b)/2, direction -1. For the spheres
  of the collision that starts a segment the gap is ~0 there, and a step ending after the gap closed again would
  put the root at the start: their event is gap/(t - t_hit), which has the same later roots;
- the kinks of the flow profile: the log law is zero below the roughness level y_ref + y_r, so the right-hand side
  has a kink where the centre (drag, Magnus, spin torque) or, for the shear lift, the centre -+ d_s/2 crosses it.
  A step across a kink has a blind error estimate (at rtol 1e-8 one crossing costs ~4e-9 m), so each crossing
  ends a segment;
- leaving the replayed bed: the distance from the particle centre to the nearest lattice site the run did *not*
  build (taken as a vertical segment over the whole truncated range of sphere levels, y0 +- 3 sigma) minus
  (d_s + d_b)/2. Below zero a sphere the run never drew could be touched: the replay stops
  (``left_replayed_bed``). The run's sector covers a margin around the run's own path, so a reference that stays
  close to that path never stops here.

solve_ivp sees an event only as a sign change between step ends, so a contact that opens and closes inside one
step would go unseen. As in salt_core's loop, a step in the bed zone travels at most R_c/2 (at a bound of the
speed the particle can reach there), and a second, non-terminal event per sphere fires at each minimum of its gap
below R_c. Three ways to miss an event are checked after every segment, and the segment is then rewound to the
last step end before the moment the event is known to have happened and integrated again up to that moment,
where its sign has changed: a gap minimum below zero (a contact that opened and closed inside one step); a
segment that ends inside a sphere whose event did not fire; a level crossed upward and back inside the step that
ends at the apex (an apex above the zone top: a missed exit).

Scope and limits
----------------
Free flight and impulsive collisions only. After each collision the reference applies salt_core's test for leaving
free flight: the particle is (nearly) at rest, or some touching sphere pushes against the acceleration of free
flight while the normal rebound speed is below ``numerics.rest_speed_rel`` sqrt(g d_s) or the interval since the
previous collision is below ``numerics.collapse_gap_rel`` sqrt(d_s/g) (an inelastic collapse). There salt_core
switches to rolling, sliding, a groove contact or rest, which this module does not model: the replay stops with the
status ``enduring_contact``. It also stops when the run's sectors are used up (``no_replayed_sector``), and at the
run's limits (``max_jumps``, ``time_limit``). With the Basset force on, its history states are integrated as well
and reset at each collision, as in salt_core. A run on a fixed bed (``simulate(bed=...)``) is replayed on that bed,
without the ``left_replayed_bed`` test.

Chaos and ``resync``
--------------------
A collision with a bed sphere amplifies a small error in the contact point by a factor of order |v| t/R_c, so two
integrations of the same bounces drift apart over a few jumps whatever their tolerances. With ``resync=True`` the
reference continues after each collision from the *run's* recorded post-collision state (when its own collision
matches the run's: same entry, same spheres; otherwise it stops with ``diverged``): every flight is then integrated
from the same take-off, and the differences measure the error of one flight, of its landing and of its rebound.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from scipy.integrate import solve_ivp

from salt_core import bed as _bed
from salt_core import lattice as _lattice
from salt_core import layouts as _lay
from salt_core import portable
from salt_core.collision import impact_restitution, resolve_contacts
from salt_core.contact_modes import presses
from salt_core.detect import MAX_TOUCHING, TOUCH_TOL, gather_touching
from salt_core.dynamics import derivatives_py, history_size
from salt_core.flow import log_law_velocity
from salt_core.layouts import MODE_FREE
from salt_core.records import bouncing_in_place, record_collisions, record_jump, record_takeoff
from salt_core.saltation import (COLLISION_COLUMNS, JUMP_COLUMNS, Trajectory, absolute_tolerances, bed_zone,
                                 config_vector, model_vector, support_depth)

__all__ = ["REFERENCE_STATUS", "ReferenceRun", "replay", "reference_tolerances", "jump_differences",
           "METHODS"]

#: solve_ivp methods accepted (explicit Runge-Kutta: the right-hand side is not stiff in free flight).
METHODS = ("DOP853", "RK45", "RK23")

REFERENCE_STATUS = {
    "max_jumps": "the requested number of jumps was reached",
    "time_limit": "the run's time limit (numerics.t_max) was reached",
    "enduring_contact": "salt_core leaves free flight here (rolling, sliding, groove or rest): out of scope",
    "left_replayed_bed": "the particle came within reach of a lattice site the run did not build",
    "no_replayed_sector": "more bed entries than the run built",
    "passed_through": "the particle fell below the bed zone",
    "diverged": "resync: the reference's collision differs from the run's (other spheres, another entry, or none)",
    "failed": "the integration failed",
}

_RESOLVE_TOL = 1e-12     # resolve_contacts tolerance and sweep cap: the values salt_core's loop passes
_RESOLVE_ITER = 2000


@dataclass
class ReferenceRun:
    """The records of one replay, in the layouts of :mod:`salt_core.saltation` (JUMP_COLUMNS, COLLISION_COLUMNS).

    ``entry_times`` (n,) [s] and ``entry_states`` (n, 9) are the zone entries, to compare with
    ``Trajectory.sectors[:, 0]`` and ``Trajectory.entry_state(i)``. ``counters``: solve_ivp calls (segments),
    right-hand-side evaluations (nfev), accepted steps, grazing rewinds, resyncs.
    """
    status: str
    message: str
    method: str
    rtol: float
    t_end: float
    final_state: np.ndarray
    jumps: np.ndarray
    collisions: np.ndarray
    entry_times: np.ndarray
    entry_states: np.ndarray
    counters: dict = field(default_factory=dict)

    def jump(self, name: str) -> np.ndarray:
        """One column of the jump records by name (see :data:`salt_core.saltation.JUMP_COLUMNS`)."""
        return self.jumps[:, JUMP_COLUMNS.index(name)]

    def collision(self, name: str) -> np.ndarray:
        """One column of the collision records by name (see :data:`salt_core.saltation.COLLISION_COLUMNS`)."""
        return self.collisions[:, COLLISION_COLUMNS.index(name)]


def reference_tolerances(params, rtol: float) -> np.ndarray:
    """salt_core's absolute tolerances (9,) scaled from its own rtol to ``rtol``: the same atol/rtol ratio."""
    return absolute_tolerances(params) * (rtol / params.numerics.rtol)


class _Sector:
    """Geometry of one replayed sector: sphere centres and the lattice sites around it the run did not build."""

    def __init__(self, sector, rc, fixed, support=0.0):
        self.centres = np.ascontiguousarray(sector.centres, dtype=float)
        have = {(int(i), int(j)) for i, j in sector.sites}
        reach = rc + sector.d_b
        missing = set()
        # a fixed bed (simulate(bed=...)) is the whole bed: no lattice around it
        for x, _, z in ([] if fixed else self.centres):
            for i, j in _bed.sites_near(sector.kind, sector.d_b, sector.origin_x, sector.origin_z, sector.theta,
                                        float(x), float(z), reach):
                if (int(i), int(j)) not in have:
                    missing.add((int(i), int(j)))
        xz = [_bed.site_xz(sector.kind, sector.d_b, sector.origin_x, sector.origin_z, sector.theta, i, j)
              for i, j in sorted(missing)]
        self.missing_xz = np.array(xz, dtype=float).reshape(-1, 2)
        # with a support layer (its depth below y0, ``support``), a missing site lacks its support sphere too
        under = [_lattice.support_xz(sector.kind, sector.d_b, sector.origin_x, sector.origin_z, sector.theta, i, j)
                 for i, j in sorted(missing)] if support > 0.0 else []
        self.missing_support_xz = np.array(under, dtype=float).reshape(-1, 2)
        self.support_level = sector.y0 - support
        # a sphere the run did not draw would lie within the truncation of the level law
        self.level_lo = sector.y0 - _bed.LEVEL_TRUNCATION * sector.sigma
        self.level_hi = sector.y0 + _bed.LEVEL_TRUNCATION * sector.sigma
        self.left_bed = _left_bed_event(self, rc)
        self.sphere_events = [_sphere_events(c, rc) for c in self.centres]


def _event(fun, terminal, direction):
    fun.terminal = terminal
    fun.direction = direction
    return fun


def _level_event(level, terminal, direction):
    return _event(lambda t, y: y[1] - level, terminal, direction)


def _sphere_events(c, rc, t_hit=None):
    """Gap |r - c| - R_c [m] (terminal, closing) and a graze event (not terminal) for one sphere.

    The graze event is max(gap rate [m/s], gap - R_c [m]) (only its sign matters; r - 2 R_c below), rising through
    zero: it is negative while the sphere is within R_c of contact and getting closer, so it fires at every minimum
    of the gap below R_c, and one with a negative gap is a contact that opened and closed inside one step. A step
    in the zone travels less than R_c/2 (see ``_Replay._max_step``), so a gap that dips below zero inside a step
    is below R_c at its start; far spheres make no event and cost no root search.

    For a sphere hit at ``t_hit`` [s], the start of the segment, the gap is ~0 there: a step that ends after the
    gap has closed again would locate that root at the start. Its gap event is then gap/(t - t_hit), with the rate
    as its limit at t_hit: the same roots after t_hit, and the sign of the separation at t_hit.
    """
    cx, cy, cz = (float(v) for v in c)

    def rate(t, y):
        dx = y[0] - cx
        dy = y[1] - cy
        dz = y[2] - cz
        return (dx * y[3] + dy * y[4] + dz * y[5]) / math.sqrt(dx * dx + dy * dy + dz * dz)

    def gap(t, y):
        dx = y[0] - cx
        dy = y[1] - cy
        dz = y[2] - cz
        return math.sqrt(dx * dx + dy * dy + dz * dz) - rc

    def graze(t, y):
        dx = y[0] - cx
        dy = y[1] - cy
        dz = y[2] - cz
        r = math.sqrt(dx * dx + dy * dy + dz * dz)
        return max((dx * y[3] + dy * y[4] + dz * y[5]) / r, r - 2.0 * rc)

    def gap_after_hit(t, y):
        dt = t - t_hit
        return gap(t, y) / dt if dt > 1e-12 * max(1.0, abs(t_hit)) else rate(t, y)
    return _event(gap if t_hit is None else gap_after_hit, True, -1), _event(graze, False, 1)


def _left_bed_event(sec, rc):
    """Distance [m] to the nearest sphere the run might have drawn but did not, less R_c (terminal, closing)."""
    mxz = sec.missing_xz
    lo, hi = sec.level_lo, sec.level_hi

    sxz = sec.missing_support_xz

    def left_bed(t, y):
        d = 1.0
        if mxz.shape[0] > 0:
            dy = max(lo - y[1], 0.0, y[1] - hi)
            dx = mxz[:, 0] - y[0]
            dz = mxz[:, 1] - y[2]
            d = math.sqrt(float(np.min(dx * dx + dz * dz)) + dy * dy) - rc
        if sxz.shape[0] > 0:
            dx = sxz[:, 0] - y[0]
            dz = sxz[:, 1] - y[2]
            dy = sec.support_level - y[1]
            d = min(d, math.sqrt(float(np.min(dx * dx + dz * dz)) + dy * dy) - rc)
        return d
    return _event(left_bed, True, -1)


def _run_collision_groups(run):
    """Groups of simultaneous collision records of the run: list of (first row, n rows)."""
    groups = []
    k = 0
    nsim = COLLISION_COLUMNS.index("simultaneous")
    while k < len(run.collisions):
        n = max(int(run.collisions[k, nsim]), 1)
        groups.append((k, n))
        k += n
    return groups


def replay(run: Trajectory, *, method: str = "DOP853", rtol: float = 1e-12, atol=None, state0=None,
           max_jumps: int | None = None, resync: bool = False) -> ReferenceRun:
    """Replay the bed of a salt_core run with :func:`scipy.integrate.solve_ivp` (see the module docstring).

    Parameters
    ----------
    run : salt_core.saltation.Trajectory
        A run of :func:`salt_core.saltation.simulate` (it keeps every sector it built and its parameters).
    method : str
        solve_ivp method, one of :data:`METHODS`.
    rtol : float
        Relative tolerance [-], in [1e-13, 1e-2].
    atol : float or array_like (9,), optional
        Absolute tolerance [m, m/s, rad/s]; default :func:`reference_tolerances` (salt_core's, scaled to ``rtol``).
    state0 : array_like (9,), optional
        Initial state; default the state the run started from: its release state (``run.state0``), lifted as
        the run lifted it when it lay inside a sphere of the release sector (``run.entry_state(0)``).
    max_jumps : int, optional
        Stop after this many jumps; default the run's ``numerics.max_jumps``.
    resync : bool
        After each collision, continue from the run's post-collision state (see "Chaos and resync").

    Returns
    -------
    ReferenceRun
    """
    if not isinstance(run, Trajectory) or run.params is None:
        raise TypeError(f"`run` must be a Trajectory returned by simulate (got {type(run).__name__})")
    if method not in METHODS:
        raise ValueError(f"`method` must be one of {', '.join(METHODS)} (got {method!r})")
    if not (isinstance(rtol, (int, float)) and 1e-13 <= rtol <= 1e-2):
        raise ValueError(f"`rtol` must be a number in [1e-13, 1e-2] (got {rtol!r})")
    p = run.params
    atol = reference_tolerances(p, rtol) if atol is None else np.broadcast_to(np.asarray(atol, float), (9,))
    if not (np.all(np.isfinite(atol)) and np.all(atol > 0)):
        raise ValueError(f"`atol` must be positive and finite [m, m/s, rad/s] (got {atol!r})")
    max_jumps = p.numerics.max_jumps if max_jumps is None else int(max_jumps)
    if max_jumps < 1:
        raise ValueError(f"`max_jumps` must be >= 1 (got {max_jumps})")
    if state0 is None:
        released_in_zone = len(run.sectors) and run.sectors[0, _lay.SECT_T_ENTRY] == 0.0
        state0 = run.entry_state(0) if released_in_zone else run.state0
    y = np.asarray(state0, dtype=float).copy()
    if y.shape != (9,) or not np.isfinite(y).all():
        raise ValueError(f"`state0` must be 9 finite numbers (x, y, z [m], v [m/s], omega [rad/s]) (got {y!r})")
    replayer = _Replay(run, method, float(rtol), atol, max_jumps, resync)
    return replayer.run(np.concatenate([y, np.zeros(replayer.n_hist)]))


class _Replay:
    """The loop of :func:`replay`: one solve_ivp call per segment between terminal events."""

    def __init__(self, run, method, rtol, atol, max_jumps, resync):
        p = run.params
        self.run_ = run
        self.method, self.rtol, self.atol = method, rtol, atol
        self.max_jumps = max_jumps
        self.resync = resync
        self.groups = _run_collision_groups(run) if resync else []
        self.model = model_vector(p)
        self.n_hist = history_size(self.model)   # Basset history components after the nine
        cfg = config_vector(p, record_path=False)
        self.y_low, self.y_high = bed_zone(p)
        self.support = support_depth(p)
        self.d_s = p.particle.diameter
        self.d_b = p.bed.diameter
        self.rc = 0.5 * (self.d_s + self.d_b)
        self.e_dry, self.mu, self.beta0 = p.contact.restitution, p.contact.friction, p.contact.beta0
        self.wet = p.contact.wet
        self.rho_s = p.particle.density
        self.mu_f = cfg[_lay.P_MU_F]
        self.v_rest = cfg[_lay.P_V_REST]
        self.collapse_dt = cfg[_lay.P_COLLAPSE_DT]
        self.t_max = cfg[_lay.P_T_MAX]
        self.max_coll = p.numerics.max_collisions
        self.g = p.flow.gravity
        self.u_top = log_law_velocity(self.y_high, p.flow.u_star, p.y_ref, p.y_r, p.flow.kappa)
        # levels where the fluid velocity seen by a force has its kink (zero below the roughness level y_ref + y_r):
        # the centre (drag, Magnus, spin torque) and, for the shear lift, the centre -+ d_s/2. No step may straddle
        # one (a kink makes the step's error estimate blind), so each crossing ends a segment.
        base = p.y_ref + p.y_r
        self.kinks = []
        if p.flow.u_star > 0.0:
            self.kinks = [base] + ([base - 0.5 * self.d_s, base + 0.5 * self.d_s] if p.forces.shear_lift else [])
        self.counters = {"segments": 0, "nfev": 0, "steps": 0, "rewinds": 0, "resyncs": 0}

    def _events(self, t, y, in_zone, sec, with_apex, hit):
        """solve_ivp events of the next segment and their tags (kind, index).

        The apex ends a segment, as it ends a step of salt_core's stepper: a flight that only just leaves the zone
        would otherwise cross y_high up and down inside one step, unseen. A segment that starts at the apex has no
        apex event (it would fire again at its start) but ends at the next trough (v_y rising through zero), so a
        flight that the lift carries up again has its second apex found too (the highest point is the largest
        segment end). ``hit``: the spheres of a collision at ``t``.
        """
        events = [_level_event(self.y_high, True, 1 if in_zone else -1)]
        tags = [("exit" if in_zone else "entry", 0)]
        events.append(_event(lambda t, s: s[4], True, -1 if with_apex else 1))
        tags.append(("apex" if with_apex else "trough", 0))
        for i, level in enumerate(self.kinks):
            # the next crossing is away from the side the particle is on (at the level itself: where it goes)
            side = y[1] - level if abs(y[1] - level) > 1e-9 * self.rc else y[4]
            events.append(_level_event(level, True, -1 if side > 0 else 1))
            tags.append(("kink", i))
        if not in_zone:
            return events, tags
        events += [_level_event(self.y_low, True, -1), sec.left_bed]
        tags += [("bottom", 0), ("left_bed", 0)]
        for k, c in enumerate(sec.centres):
            events += _sphere_events(c, self.rc, t) if k in hit else sec.sphere_events[k]
            tags += [("gap", k), ("graze", k)]
        return events, tags

    def _missed(self, sol, tags, events, sec, in_zone):
        """Earliest time [s] by which the segment ``sol`` passed an event unseen, or None.

        A contact that closed and opened inside one step shows as a graze event (a minimum of a negative gap). A
        level crossed upward and back inside the step that ends at the apex shows as an apex above it.
        """
        # a graze at the segment's start is the touch the segment starts from (it opens), not a missed contact
        times = [tm for (kind, k), tms, yms in zip(tags, sol.t_events, sol.y_events) if kind == "graze"
                 for tm, ym in zip(tms, yms)
                 if sol.t[0] < tm < sol.t[-1] and portable.norm(ym[:3] - sec.centres[k]) < self.rc]
        if in_zone and sol.status == 1:
            # the segment ends inside a sphere whose event did not fire: that contact opened in the last step
            ended = {k for (kind, k), tms in zip(tags, sol.t_events) if kind == "gap" and len(tms)
                     and tms[-1] == sol.t[-1]}
            gaps = portable.norms(sol.y[:3, -1] - sec.centres) - self.rc
            if any(g < -TOUCH_TOL * self.rc for k, g in enumerate(gaps) if k not in ended):
                times.append(sol.t[-1])
        if sol.status == 1:
            apex = [i for i, tag in enumerate(tags) if tag[0] == "apex"]
            if apex and len(sol.t_events[apex[0]]) and sol.t_events[apex[0]][-1] == sol.t[-1]:
                y_a, y_b = sol.y[1, -2], sol.y[1, -1]
                levels = [self.y_high] if in_zone else []
                levels += [self.kinks[k] for kind, k in tags if kind == "kink"
                           and events[tags.index((kind, k))].direction > 0]
                if any(y_a < level < y_b for level in levels):
                    times.append(sol.t[-1])
        return min(times) if times else None

    def _rhs(self, t, y):
        return derivatives_py(t, y, self.model)

    def _max_step(self, y, in_zone):
        """Largest step [s]: in the zone, a travel of at most R_c/2 at a bound of the speed the particle can reach
        there (its speed, the flow speed at the zone top and a fall through the whole zone)."""
        if not in_zone:
            return math.inf
        speed = portable.norm(y[3:6]) + self.u_top + math.sqrt(2.0 * self.g * (self.y_high - self.y_low))
        return 0.5 * self.rc / speed

    def _solve(self, t, y, t_bound, events, max_step):
        sol = solve_ivp(self._rhs, (t, t_bound), y, method=self.method, rtol=self.rtol, atol=self.atol,
                        events=events, max_step=max_step)
        self.counters["segments"] += 1
        self.counters["nfev"] += sol.nfev
        self.counters["steps"] += len(sol.t) - 1
        return sol

    def run(self, y):
        run = self.run_
        t = 0.0
        entry_t, entry_y = [], []
        # the bookkeeping of salt_core's loop, in its own state record and record buffers
        st = _lay.new_run_state(attributes=True)
        st.sector = -1
        st.max_y = y[1]
        st.last_coll_t = -1e300
        coll = np.empty((2 * len(run.collisions) + 64, _lay.N_COLL))
        jumps = np.empty((self.max_jumps + 1, _lay.N_JUMP))
        touch = np.empty(MAX_TOUCHING, dtype=np.int64)
        normals = np.zeros((MAX_TOUCHING, 3))
        v_out, w_out = np.empty(3), np.empty(3)
        in_zone = y[1] < self.y_high
        sec = None
        status = None
        n_groups = 0

        def enter(t, y):
            nonlocal sec
            st.sector += 1
            st.entry_coll = st.anchor_coll = 0
            if st.sector >= len(run.sectors):
                return "no_replayed_sector"
            sec = _Sector(run.sector(st.sector), self.rc, run.fixed_bed, self.support)
            entry_t.append(t)
            entry_y.append(y[:9].copy())
            return None

        if in_zone:
            status = enter(t, y)
        with_apex = True
        hit = ()
        while status is None:
            if t >= self.t_max:
                status = "time_limit"
                break
            events, tags = self._events(t, y, in_zone, sec, with_apex, hit)
            with_apex = True
            hit = ()
            max_step = self._max_step(y, in_zone)
            sol = self._solve(t, y, self.t_max, events, max_step)
            if sol.status < 0:
                status = "failed"
                break
            # crossings solve_ivp cannot see (no sign change at the step ends): rewind to the last step end before
            # the moment they are known to have happened and integrate again up to it, where the event fires
            for _ in range(8):
                tm = self._missed(sol, tags, events, sec, in_zone)
                if tm is None:
                    break
                i = int(np.searchsorted(sol.t, tm)) - 1
                self.counters["rewinds"] += 1
                st.max_y = max(st.max_y, float(np.max(sol.y[1, :i + 1])))
                sol = self._solve(sol.t[i], sol.y[:, i], tm, events, max_step)
            else:
                status = "failed"     # the repeats keep missing the event: give up rather than pass through
                break
            if sol.status < 0:
                status = "failed"
                break
            t_seg_end = sol.t[-1]
            # the highest point: step ends (the apex ends a segment)
            st.max_y = max(st.max_y, float(np.max(sol.y[1])))
            fired = [i for i, (ev, te) in enumerate(zip(events, sol.t_events))
                     if ev.terminal and len(te) and te[-1] == t_seg_end]
            t = float(t_seg_end)
            y = sol.y[:, -1].copy()
            if not fired:
                if t >= self.t_max:
                    status = "time_limit"
                    break
                continue     # a rewound segment that found no contact at its bound: go on from there
            kind, ev_k = tags[fired[0]]
            y = np.asarray(sol.y_events[fired[0]][-1], dtype=float).copy()
            if kind in ("kink", "trough"):
                continue
            if kind == "apex":
                with_apex = False
                continue
            if kind == "entry":
                in_zone = True
                status = enter(t, y)
                continue
            if kind == "exit":
                in_zone = False
                if st.entry_coll > 0:
                    st.left_zone = True
                continue
            if kind == "bottom":
                status = "passed_through"
                break
            if kind == "left_bed":
                status = "left_replayed_bed"
                break
            # ---- contact: the loop's own gathering, impact law and records (salt_core.detect, .records) ------
            st.t = t
            centres = np.ascontiguousarray(sec.centres)
            whole = np.arange(len(centres), dtype=np.int64)   # the replayed sector is whole: its own window
            n_t = gather_touching(y, centres, whole, len(centres), ev_k, -1, -1, self.rc, touch, normals)
            v_in, w_in = y[3:6].copy(), y[6:9].copy()
            e = impact_restitution(self.e_dry, self.wet, v_in, normals, n_t, self.rho_s, self.d_s, self.mu_f)
            resolve_contacts(v_in, w_in, normals, n_t, 0.5 * self.d_s, e, self.mu, self.beta0, _RESOLVE_TOL,
                             _RESOLVE_ITER, v_out, w_out)
            y[3:6], y[6:9] = v_out, w_out
            y[9:] = 0.0   # the Basset history restarts at a collision, as in salt_core
            while not record_collisions(st, coll, touch, whole, normals, n_t, y, v_in, w_in, v_out, w_out, e):
                coll = np.concatenate([coll, np.empty_like(coll)])
            # a jump ends at the first collision after the particle left the zone
            if st.entry_coll == 0 and st.left_zone and st.have_takeoff:
                record_jump(st, jumps, y, v_in, self.d_s, self.d_b)
                if st.n_jumps >= self.max_jumps:
                    status = "max_jumps"
            touched = sorted(int(k) for k in touch[:n_t])
            if self.resync and status is None:
                if n_groups >= len(self.groups):
                    status = "diverged"
                    break
                first, n = self.groups[n_groups]
                rows = run.collisions[first:first + n]
                if (int(rows[0, _lay.COLL_SECTOR]) != st.sector
                        or sorted(int(s) for s in rows[:, _lay.COLL_SPHERE]) != touched):
                    status = "diverged"
                    break
                t = float(rows[0, _lay.COLL_T])
                y = np.concatenate([rows[0, _lay.COLL_X:_lay.COLL_Z + 1],
                                    rows[0, _lay.COLL_VX_AFTER:_lay.COLL_VZ_AFTER + 1],
                                    rows[0, _lay.COLL_WX_AFTER:_lay.COLL_WZ_AFTER + 1], np.zeros(self.n_hist)])
                self.counters["resyncs"] += 1
            n_groups += 1
            hit = tuple(touched)
            st.left_zone = False
            st.entry_coll += 1
            if bouncing_in_place(st, y, self.d_b, self.max_coll, self.collapse_dt) and status is None:
                status = "failed"
            st.have_takeoff = True
            st.t = t
            record_takeoff(st, y)
            st.to_entry_coll = st.entry_coll
            dt_prev = t - st.last_coll_t
            st.last_coll_t = t
            if status is None and self._leaves_free_flight(y, normals, n_t, dt_prev):
                status = "enduring_contact"
        self.counters["entries"] = len(entry_t)
        return ReferenceRun(
            status=status, message=REFERENCE_STATUS[status], method=self.method, rtol=self.rtol, t_end=t,
            final_state=y[:9].copy(), jumps=jumps[:min(st.n_jumps, len(jumps))].copy(),
            collisions=coll[:st.n_coll].copy(), entry_times=np.array(entry_t),
            entry_states=np.array(entry_y).reshape(-1, 9), counters=self.counters)

    def _leaves_free_flight(self, y, normals, n_t, dt_prev):
        """salt_core's test after a collision for rest or enduring contact (salt_core.contact_modes)."""
        a = 0.5 * self.d_s
        speed = portable.norm(y[3:6])
        spin_speed = a * portable.norm(y[6:9])
        if speed + spin_speed < self.v_rest:
            return True
        acc = derivatives_py(0.0, y, self.model)
        return any(presses(y, acc, normals, q, self.v_rest, self.collapse_dt, dt_prev) for q in range(n_t))


def _rebound_angle(rows):
    """Rebound angle [deg] of collision records: the post-collision velocity to the horizontal."""
    vx, vy, vz = rows[:, _lay.COLL_VX_AFTER], rows[:, _lay.COLL_VY_AFTER], rows[:, _lay.COLL_VZ_AFTER]
    return portable.degrees_atan2(vy, portable.hypot(vx, vz))


def jump_differences(run, ref: ReferenceRun) -> dict:
    """Differences between a run and its replay on the jumps both completed before the run's first enduring contact.

    ``run`` is the one under test: a :class:`salt_core.saltation.Trajectory`, or a :class:`ReferenceRun` (a
    replay at another method or tolerance); ``ref`` the replay taken as exact. The run's enduring contact starts
    at the collision before its first record whose ``mode`` is not free flight; only jumps landing no later than
    that count. Jump j of both must land on the same entry and spheres at that point (else the comparison stops
    before it: ``n`` counts the leading jumps that agree).

    Returns
    -------
    dict
        ``n`` (int): jumps compared; ``length``, ``height`` (n,): |ref - run| / |ref| [-]; ``rebound_angle`` (n,):
        |ref - run| / |ref| [-] of the rebound angle at each landing (the post-collision velocity to the horizontal,
        computed by each from its own landing state); ``rebound_angle_deg`` (n,): the same difference [deg];
        ``t_landing`` (n,): |ref - run| [s] of the landing times; ``landing_incidence`` (n,): |v_n|/|v| of the
        reference's landing (a grazing landing, small |v_n|/|v|, moves the landing point by δ |v|/|v_n| for an
        error δ normal to the sphere, so its jump length is ill-conditioned); ``same_spheres``: whether every collision up to
        the last compared landing hit the same entry and spheres in the same order.
    """
    mode = run.collisions[:, _lay.COLL_MODE]
    t_cut = math.inf
    enduring = np.nonzero(mode != MODE_FREE)[0]
    if enduring.size:
        first = enduring[0]
        t_cut = run.collisions[first - 1, _lay.COLL_T] if first > 0 else -math.inf
    n_run = int(np.sum(run.jumps[:, _lay.JUMP_T_END] <= t_cut))
    n = min(n_run, len(ref.jumps))
    rc, fc = run.collisions, ref.collisions
    idx_run = [int(np.nonzero(rc[:, _lay.COLL_T] == tj)[0][0]) for tj in run.jumps[:n, _lay.JUMP_T_END]]
    idx_ref = [int(np.nonzero(fc[:, _lay.COLL_T] == tj)[0][0]) for tj in ref.jumps[:n, _lay.JUMP_T_END]]
    keep = 0
    for a, b in zip(idx_run, idx_ref):
        if a != b or any(rc[a, c] != fc[b, c] for c in (_lay.COLL_SECTOR, _lay.COLL_SPHERE)):
            break
        keep += 1
    n = keep
    last = idx_run[n - 1] + 1 if n else 0
    cols = [_lay.COLL_SECTOR, _lay.COLL_SPHERE]
    same = bool(np.array_equal(rc[:last][:, cols], fc[:last][:, cols]))
    ja, jb = run.jumps[:n], ref.jumps[:n]
    th_run = _rebound_angle(rc[idx_run[:n]]) if n else np.empty(0)
    th_ref = _rebound_angle(fc[idx_ref[:n]]) if n else np.empty(0)
    return {
        "n": n,
        "length": np.abs(jb[:, _lay.JUMP_LENGTH] - ja[:, _lay.JUMP_LENGTH]) / np.abs(jb[:, _lay.JUMP_LENGTH]),
        "height": np.abs(jb[:, _lay.JUMP_HEIGHT] - ja[:, _lay.JUMP_HEIGHT]) / np.abs(jb[:, _lay.JUMP_HEIGHT]),
        "rebound_angle": np.abs(th_ref - th_run) / np.abs(th_ref),
        "rebound_angle_deg": np.abs(th_ref - th_run),
        "t_landing": np.abs(jb[:, _lay.JUMP_T_END] - ja[:, _lay.JUMP_T_END]),
        "landing_incidence": _incidence(fc[idx_ref[:n]]) if n else np.empty(0),
        "same_spheres": same,
    }


def _incidence(rows):
    """|v_n|/|v| of the incoming velocity at collision records ``rows`` against their normals."""
    v = rows[:, _lay.COLL_VX:_lay.COLL_VZ + 1]
    nrm = rows[:, _lay.COLL_NX:_lay.COLL_NZ + 1]
    return np.abs(np.sum(v * nrm, axis=1)) / portable.norms(v)
