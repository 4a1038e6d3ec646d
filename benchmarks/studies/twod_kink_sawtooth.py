"""The tension-only kink's sawtooth in the 2D velocity: the circle's mean inward border speed against the radial
solver (1600 cells, same regularization) on a fine time grid, with the number of quadrature points on the
compressed side of the kink (I_k < 1). On the polar mesh a whole ring of quadrature points crosses the kink at
once, and the border speed jumps each time (docs/2d.md, Verification).
usage: python benchmarks/studies/twod_kink_sawtooth.py PRESET TAU T0 T1 DT [RESOLUTION RADIAL_CELLS] --out F.json
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

import numpy as np
from _common import parser, save

import woundflow as wf
from woundflow import geometry
from woundflow.solvers import fem2d, twod

args = parser(__doc__, "twod_kink_sawtooth.json")
for name, kind in (("preset", str), ("tau", float), ("t0", float), ("t1", float), ("dt", float)):
    args.add_argument(name, type=kind)
args.add_argument("resolution", type=float, nargs="?", default=60.0)
args.add_argument("radial_cells", type=int, nargs="?", default=24)
opts = args.parse_args()
p = wf.preset(opts.preset, fiber_law="tension-only", border_tension=opts.tau)
mesh = twod.make_mesh(p, geometry.Circle(p.r0), resolution=opts.resolution, radial_cells=opts.radial_cells)
problem = fem2d.build_problem(p, mesh, "border", 2)
stepper = twod.Stepper2D(problem, twod.check_options({"tangent_check": False}))
times = np.round(np.arange(opts.t0, opts.t1 + 1e-9, opts.dt), 6)
radial = wf.simulate(p, t_end=float(times[-1]), output_times=np.union1d([0.0], times), n_cells=1600)
rows = []
for t in times:
    stepper.advance(float(t))
    mean, _ = twod.border_speed_modes(problem, stepper.state, 8)
    v_radial = -float(radial.v.isel(X=0).sel(time=t, method="nearest"))
    excess = twod.kink_excess(problem, stepper.state.x, stepper.state.g)
    rows.append(dict(t=float(t), v2d=mean, v1d=v_radial, dv=mean - v_radial, compressed=int((excess < 0).sum())))
    print(json.dumps(rows[-1]), flush=True)
save(opts.out, {"preset": opts.preset, "tau": opts.tau, "n_qp": problem.n_qp, "rows": rows})
