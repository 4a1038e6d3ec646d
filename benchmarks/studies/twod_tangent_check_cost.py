"""Cost of the 2D tangent-loss check (twod.TangentMonitor) on the regularized control-fiber circle to closure.

The check does nothing but one LOBPCG iteration per monitored step until a loss, so its cost is the process
time of those iterations (counted by the monitor) against the run's; with ``--ab`` the run is also repeated
without the check (``tangent_check=False``) in the same process, order off, on, off, on.
usage: python benchmarks/studies/twod_tangent_check_cost.py [--tau 300] [--ab] [--out F.json]
"""

from __future__ import annotations

import os
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from _common import parser, save

import woundflow as wf
from woundflow import geometry
from woundflow.solvers import fem2d, twod

args = parser(__doc__, "twod_tangent_check_cost.json")
args.add_argument("--tau", type=float, default=300.0)
args.add_argument("--ab", action="store_true", help="also time the run without the check (twice each)")
opts = args.parse_args()
p = wf.preset("control-fiber", fiber_law="tension-only", border_tension=opts.tau)
problem = fem2d.build_problem(p, twod.make_mesh(p, geometry.Circle(p.r0)), "border", 2)
results: dict = {"tau": opts.tau, "runs": []}
for check in (False, True, False, True) if opts.ab else (True,):
    load = os.getloadavg()[0]
    start = time.process_time()
    stepper = twod.Stepper2D(problem, twod.check_options({"tangent_check": check}))
    closed = stepper.advance(60.0)
    cpu = time.process_time() - start
    run = dict(check=check, cpu_s=cpu, closed=closed, closure=stepper.closure_time, steps=stepper.n_steps, load=load)
    if stepper.monitor is not None:
        run.update(
            monitor_cpu_s=stepper.monitor.cpu_seconds,
            monitor_updates=stepper.monitor.n_updates,
            monitor_share=stepper.monitor.cpu_seconds / cpu,
            smallest_value=stepper.monitor.value,
        )
    results["runs"].append(run)
    print(run, flush=True)
    save(opts.out, results)
if opts.ab:
    off = [r["cpu_s"] for r in results["runs"] if not r["check"]]
    on = [r["cpu_s"] for r in results["runs"] if r["check"]]
    results["ratio_on_off"] = sum(on) / sum(off)
    print(f"CPU with / without the check: {results['ratio_on_off']:.4f} (load {os.getloadavg()[0]:.1f})")
    save(opts.out, results)
