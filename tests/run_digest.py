"""A fixed set of runs and their digest: the loop's results bit for bit (tests/test_digest.py stores it)."""

import hashlib
import math

import numpy as np

from salt_core.layouts import SECTOR_COLUMNS_BEFORE_EDDIES
from salt_core.params import SaltationParams
from salt_core.saltation import simulate

# (label, overrides, seed): both beds, Basset on and off, wet restitution, enduring contact, sticking
CASES = (
    ("hexagonal", {"flow": {"u_star": 0.1}, "numerics": {"max_jumps": 30}}, 3),
    ("cubic", {"bed": {"kind": "cubic"}, "flow": {"u_star": 0.1}, "numerics": {"max_jumps": 30}}, 4),
    ("basset", {"flow": {"u_star": 0.08}, "forces": {"basset": True}, "numerics": {"max_jumps": 10}}, 5),
    ("wet", {"flow": {"u_star": 0.06}, "contact": {"wet": True}, "numerics": {"max_jumps": 20}}, 6),
    ("fig4_sticks", {}, 1),
    ("sand_rolls", {"particle": {"diameter": 0.001}, "bed": {"diameter": 0.002}, "flow": {"u_star": 0.03},
                    "contact": {"friction": 0.4}, "numerics": {"max_jumps": 20}}, 7),
    ("yen_slope", {"forces": {"drag_law": "yen", "fluid_accel": True}, "flow": {"u_star": 0.09, "slope": 0.05},
                   "numerics": {"max_jumps": 15}}, 8),
    ("light_no_magnus", {"particle": {"density": 1300.0}, "forces": {"magnus": False}, "flow": {"u_star": 0.05},
                         "numerics": {"max_jumps": 15}}, 9),
)


def runs():
    for label, overrides, seed in CASES:
        p = SaltationParams().replace(**overrides)
        yield label, simulate(p, np.random.default_rng(seed))
    # a fixed bed: a pocket of three spheres, the grain dropped off-centre into it
    p = SaltationParams().replace(flow={"u_star": 0.02})
    r = 0.005 / math.sqrt(3.0)
    pocket = [(r * math.cos(a), 0.0, r * math.sin(a)) for a in (0.0, 2.0944, 4.18879)]
    yield "fixed_pocket", simulate(p, np.random.default_rng(10), bed=pocket,
                                   state0=[0.00005, 0.009, 0.00002, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0])


# the counters hashed: those of the runs when the digests were stored (a counter added later has its own tests)
COUNTERS = ("collisions", "jumps", "sectors", "spheres", "steps", "rejected_steps", "rhs_evaluations", "extensions")


def run_digest(run):
    h = hashlib.sha256()
    h.update(run.status.encode())
    h.update(run.reason.encode())
    # the sphere and bed-entry columns the digests were stored with (the layer column and the entry's eddy state,
    # added later, have their own tests)
    for a in (run.final_state, run.jumps, run.collisions, run.sectors[:, :SECTOR_COLUMNS_BEFORE_EDDIES],
              run.spheres[:, :6], run.path):
        h.update(np.ascontiguousarray(a, dtype=np.float64).tobytes())
    for k in sorted(COUNTERS):
        h.update(f"{k}={run.counters[k]}".encode())
    return h.hexdigest()


def digests():
    return {label: run_digest(run) for label, run in runs()}


if __name__ == "__main__":
    import json
    import sys
    if "--json" in sys.argv:
        if "--numpy-one-ulp-off" in sys.argv:
            from machine_bits import numpy_one_ulp_off
            digests()  # compiles every kernel first: a kernel compiled under the patch would fail to type it
            with numpy_one_ulp_off():
                print(json.dumps(digests()))
        else:
            print(json.dumps(digests()))
        raise SystemExit(0)
    for label, run in runs():
        modes = sorted(set(run.collisions[:, -1].astype(int))) if len(run.collisions) else []
        print(f'"{label}": "{run_digest(run)[:16]}",  # {run.status} {len(run.jumps)} jumps '
              f'{len(run.collisions)} coll modes={modes} steps={run.counters["steps"]}')
