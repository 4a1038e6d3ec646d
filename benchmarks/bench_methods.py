"""Error against wall time of the two solvers (Lagrangian default vs Eulerian).

Usage::

    python benchmarks/bench_methods.py [--preset reference] [--t-end 30]

For each resolution it prints the error of R(t) and of the ten layer velocities over
0..t_end against a Richardson-extrapolated fine Lagrangian reference, and the wall
time as a ratio to the Lagrangian solver at 48 cells measured in this process (best
of five, after a warm-up that loads the numba caches).
"""

from __future__ import annotations

import argparse
import time

import numpy as np

import woundflow as wf
from woundflow.analysis.material_points import layer_model_points, sample_at_material_points
from woundflow.solvers.eulerian import run_eulerian
from woundflow.solvers.lagrangian import run as run_lagrangian


def _quantities(raw, p):
    return raw.r[:, 0], sample_at_material_points(raw.X, raw.v, layer_model_points(p.r0))


def _best_of(fn, repeats=3):
    best, out = float("inf"), None
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t0)
    return out, best


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--preset", default="reference", choices=list(wf.PRESETS))
    parser.add_argument("--t-end", type=float, default=30.0, help="compared window 0..t_end (h), before closure")
    args = parser.parse_args(argv)
    p = wf.preset(args.preset)
    times = np.arange(0.0, args.t_end + 1e-9, 1.0)
    R1, v1 = _quantities(run_lagrangian(p, args.t_end, n_cells=768, tol=1e-11, output_times=times), p)
    R2, v2 = _quantities(run_lagrangian(p, args.t_end, n_cells=1536, tol=1e-11, output_times=times), p)
    R_ref, v_ref = R2 + (R2 - R1) / 3.0, v2 + (v2 - v1) / 3.0
    run_lagrangian(p, 1.0, output_times=[])  # warm-up: load the numba caches
    run_eulerian(p, 1.0, output_times=[])
    rows = [
        ("lagrangian", n, lambda n=n: run_lagrangian(p, args.t_end, n_cells=n, output_times=times))
        for n in (24, 48, 96, 192, 384)
    ]
    rows += [
        ("eulerian", n, lambda n=n: run_eulerian(p, args.t_end, n_points=n + 1, output_times=times))
        for n in (50, 100, 200, 400)
    ]
    results = []
    for method, n, fn in rows:
        raw, wall = _best_of(fn, repeats=5)
        R, v = _quantities(raw, p)
        results.append((method, n, np.max(np.abs(R - R_ref)), np.max(np.abs(v - v_ref)), wall))
    base = next(r[4] for r in results if r[0] == "lagrangian" and r[1] == 48)
    print(
        f"preset {args.preset}, 0..{args.t_end:g} h; wall ratios against the Lagrangian solver at 48 cells "
        f"({base * 1e3:.2f} ms)"
    )
    print(f"{'method':<11} {'cells':>6} {'err R (um)':>11} {'err v (um/h)':>13} {'wall / L48':>11}")
    for method, n, err_r, err_v, wall in results:
        print(f"{method:<11} {n:>6d} {err_r:>11.3g} {err_v:>13.3g} {wall / base:>11.2f}")


if __name__ == "__main__":
    main()
