"""2D time order with tension-only fibers, with and without kink event location.

control-fiber, fiber_law tension-only, border_tension 600, ellipse a=935 b=765, fixed bs3 steps
dt = 0.5 .. dt_min, gap area and border-tip x at t_end, against the finest dt with location.
The initial equilibrium is computed once and copied for every run (same mesh).
usage: python benchmarks/studies/twod_kink_events.py RESOLUTION RADIAL_CELLS T_END NLEVELS OUT.json [paper]
"""

from __future__ import annotations

import copy
import json
import math
import os
import sys
import time

import numpy as np

import woundflow as wf
from woundflow import geometry
from woundflow.solvers import fem2d, twod

res, cells, t_end, nlev, out = float(sys.argv[1]), int(sys.argv[2]), float(sys.argv[3]), int(sys.argv[4]), sys.argv[5]
law = sys.argv[6] if len(sys.argv) > 6 else "tension-only"
p = wf.preset("control-fiber", fiber_law=law, border_tension=600.0)
mesh = twod.make_mesh(p, geometry.Ellipse(935, 765), resolution=res, radial_cells=cells)
prob = fem2d.build_problem(p, mesh, "border", 2)
t0 = time.perf_counter()
base = twod.Stepper2D(prob, twod.check_options(dict(tol=0.0, dt_max=0.5, kink_events=True, newton_tol=1e-10)))
print(f"nq {prob.n_qp}, init {time.perf_counter() - t0:.1f} s", flush=True)
nodes = prob.border
tip = nodes[np.argmin(np.linalg.norm(prob.points[nodes] - [935.0, 0.0], axis=1))]
results = {}
dts = [0.5 / 2**k for k in range(nlev)]
for dt in dts:
    for located in (False, True):
        base.factor.lu = None
        st = copy.deepcopy(base)
        st.opts = twod.check_options(dict(tol=0.0, dt_max=dt, kink_events=located, newton_tol=1e-10))
        st.dt, st.kink_events = dt, located and law == "tension-only"
        start = time.perf_counter()
        st.advance(t_end)
        wall = time.perf_counter() - start
        area, x_tip = prob.gap_area(st.state.x), float(st.state.x[tip, 0])
        results[f"{dt:g} {located}"] = dict(
            dt=dt,
            located=located,
            area=area,
            tip=x_tip,
            steps=st.n_steps,
            events=st.n_kink_events,
            wall_s=wall,
            load=os.getloadavg()[0],
        )
        print(
            f"dt {dt:g} located {located}: area {area:.9f} tip {x_tip:.10f} steps {st.n_steps} events "
            f"{st.n_kink_events} ({wall:.1f} s, load {os.getloadavg()[0]:.1f})",
            flush=True,
        )
        json.dump(results, open(out, "w"), indent=1)
for located in (False, True):
    ref = results[f"{dts[-1]:g} True"]
    for q in ("area", "tip"):
        errs = [abs(results[f"{dt:g} {located}"][q] - ref[q]) for dt in dts[:-1]]
        orders = [math.log2(a / b) if b > 0 else math.inf for a, b in zip(errs[:-1], errs[1:], strict=True)]
        print(
            f"located {located} {q}: errors vs dt={dts[-1]:g} located: "
            + " ".join(f"{e:.3e}" for e in errs)
            + "  orders "
            + " ".join(f"{o:.2f}" for o in orders)
        )
