"""Measured orders of convergence of the 2D solver in space and time, ellipse a = 935, b = 765 um.

Quantities at t = T: the gap area and the position of the border point that starts at (a, 0).
Space: border element sizes h, h/2, h/4 at a tight time tolerance; time: fixed Bogacki-Shampine
steps dt, dt/2, dt/4 on one mesh. Orders from successive differences (Richardson):
p = log2(|q(h) - q(h/2)| / |q(h/2) - q(h/4)|).

    python benchmarks/convergence2d.py [--preset reference] [--t 4] [--h 120] [--dt 1.0]
"""

from __future__ import annotations

import argparse
import math
import time

import numpy as np

import woundflow as wf
from woundflow import geometry
from woundflow.solvers.twod import run2d


def quantities(params, h: float, t_end: float, **options) -> tuple[float, float, float]:
    """(gap area, x of the material border point starting at (a, 0), wall time) at t_end."""
    start = time.perf_counter()
    run = run2d(params, geometry.Ellipse(935, 765), t_end=t_end, output_times=[t_end], resolution=h, **options)
    wall = time.perf_counter() - start
    nodes = run.problem.border
    tip = nodes[np.argmin(np.linalg.norm(run.problem.points[nodes] - [935.0, 0.0], axis=1))]
    return run.problem.gap_area(run.x[-1]), float(run.x[-1][tip, 0]), wall


def orders(values: list[float]) -> list[float]:
    diffs = [abs(a - b) for a, b in zip(values[:-1], values[1:], strict=True)]
    return [math.log2(d0 / d1) if d1 > 0 else math.inf for d0, d1 in zip(diffs[:-1], diffs[1:], strict=True)]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--preset", default="reference")
    parser.add_argument("--t", type=float, default=4.0, help="time of the comparison (h)")
    parser.add_argument("--h", type=float, default=120.0, help="coarsest border element size (um)")
    parser.add_argument("--dt", type=float, default=1.0, help="largest fixed time step (h)")
    args = parser.parse_args()
    params = wf.preset(args.preset)
    print(f"ellipse a=935 b=765, preset {args.preset}, t = {args.t:g} h")
    print("space (tol = 1e-8):")
    rows = []
    for h in (args.h, args.h / 2, args.h / 4):
        area, tip, wall = quantities(params, h, args.t, tol=1e-8)
        rows.append((area, tip))
        print(f"  h = {h:6.1f} um: area = {area:.6f} um^2, border tip x = {tip:.6f} um  ({wall:.1f} s)")
    print(f"  orders: area {orders([r[0] for r in rows])[0]:.2f}, tip {orders([r[1] for r in rows])[0]:.2f}")
    print(f"time (fixed steps, h = {args.h / 2:g} um):")
    rows = []
    for dt in (args.dt, args.dt / 2, args.dt / 4):
        area, tip, wall = quantities(params, args.h / 2, args.t, tol=0.0, dt_max=dt)
        rows.append((area, tip))
        print(f"  dt = {dt:6.3f} h: area = {area:.6f} um^2, border tip x = {tip:.6f} um  ({wall:.1f} s)")
    print(f"  orders: area {orders([r[0] for r in rows])[0]:.2f}, tip {orders([r[1] for r in rows])[0]:.2f}")


if __name__ == "__main__":
    main()
