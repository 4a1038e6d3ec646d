"""Space orders of the regularized model at the tension-only kink (issue 18): R, v_front, the ten layer
velocities and the closure time, against a fine run, printed (docs/verification.md §2.1).

Lagrangian (``--method lagrangian``, default): levels n_cells = 24 ... 1536 (tol 1e-9) against 6144 cells
(tol 1e-10). Eulerian (``--method eulerian``): levels n_cells = 50 ... 1600 against 3200 cells, RK4 with
dt = 0.025 h (shortened by the CFL guard on fine grids; its time error, ~1e-8 um in R, is far below the
space error). Outputs every 0.05 h from 0 to ``t_end`` (before closure); errors as the maximum and the
root mean square ("L2") over time; the layer velocities are those of the ten layer model points
(`analysis.material_points.layer_model_points`), the maximum and L2 over time and layers, sampled
across the tension-only kink (`analysis.material_points.kink_positions`) as `analysis.layers` and the
fits do, the one spline corrected there (``--kink-sampling subtract``, `kink_correction`), or piecewise
on each side (``--kink-sampling piecewise``; ``--spline-across``: one spline across it); orders level by
level and the least-squares slope
(all levels, and from the third level). With ``--out`` the rows are written to a JSON file.

    python benchmarks/studies/kink_space_orders.py [--method lagrangian] [--preset control-fiber]
        [--law tension-only] [--tau 600] [--t-end 18] [--out kink_space.json] [--spline-across]
        [--kink-sampling subtract|piecewise]
"""

from __future__ import annotations

import argparse
import json
import math
import os
import time

import numpy as np

import woundflow as wf
from woundflow.analysis.material_points import kink_positions, layer_model_points, sample_at_material_points
from woundflow.solvers import base

#: Levels and reference resolution (n_cells) per method.
LEVELS = {"lagrangian": (24, 48, 96, 192, 384, 768, 1536), "eulerian": (50, 100, 200, 400, 800, 1600)}
N_REFERENCE = {"lagrangian": 6144, "eulerian": 3200}
EULERIAN_DT = 0.025
KEYS = ("R_max", "R_l2", "V_max", "V_l2", "L_max", "L_l2", "closure")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--method", default="lagrangian", choices=sorted(LEVELS))
    parser.add_argument("--preset", default="control-fiber")
    parser.add_argument("--law", default="tension-only")
    parser.add_argument("--tau", type=float, default=600.0)
    parser.add_argument("--t-end", type=float, default=18.0)
    parser.add_argument("--out", default=None)
    parser.add_argument(
        "--kink-sampling",
        choices=("subtract", "piecewise"),
        default="subtract",
        help="how the layers are sampled across the kink (analysis.layers: subtract)",
    )
    parser.add_argument(
        "--spline-across", action="store_true", help="sample the layers with one spline across the kink (as before)"
    )
    args = parser.parse_args()
    p = wf.preset(args.preset, fiber_law=args.law, border_tension=args.tau)
    times = np.arange(0.0, args.t_end + 1e-9, 0.05)
    points = layer_model_points(p.r0)
    print("loadavg", os.getloadavg(), args.method, args.preset, args.law, args.tau, flush=True)
    levels, n_ref = LEVELS[args.method], N_REFERENCE[args.method]
    results = {}
    for n in (*levels, n_ref):
        start = time.perf_counter()
        if args.method == "lagrangian":
            options: dict = {"tol": 1e-10 if n == n_ref else 1e-9}
        else:
            options = {"dt": EULERIAN_DT}
        raw = base.run(args.method, p, 80.0, output_times=times, n_cells=n, **options)
        frames = slice(0, times.size)
        kinks = None
        if p.tension_only and not args.spline_across:
            kinks = kink_positions(raw.X, raw.r[frames], raw.f_er[frames], raw.f_eth[frames], p.k_h)
        layers = -sample_at_material_points(raw.X, raw.v[frames], points, kinks, method=args.kink_sampling)
        results[n] = (raw.r[: times.size, 0], raw.v[: times.size, 0], float(raw.closure_time), layers)
        print(n, f"{time.perf_counter() - start:.1f} s, closure {raw.closure_time:.6f} h", flush=True)
    R0, V0, C0, L0 = results[n_ref]
    rows = []
    for n in levels:
        R, V, C, L = results[n]
        rows.append(
            {
                "n": n,
                "R_max": float(np.max(np.abs(R - R0))),
                "R_l2": float(np.sqrt(np.mean((R - R0) ** 2))),
                "V_max": float(np.max(np.abs(V - V0))),
                "V_l2": float(np.sqrt(np.mean((V - V0) ** 2))),
                "L_max": float(np.max(np.abs(L - L0))),
                "L_l2": float(np.sqrt(np.mean((L - L0) ** 2))),
                "closure": abs(C - C0),
            }
        )
    print("n_cells " + "  ".join(f"{k:>16s}" for k in KEYS))
    for i, row in enumerate(rows):
        cells = []
        for k in KEYS:
            order = math.log2(rows[i - 1][k] / row[k]) if i and row[k] > 0 else math.nan
            cells.append(f"{row[k]:9.3g} ({order:5.2f})")
        print(f"{row['n']:7d} " + "  ".join(cells))
    slopes = {}
    x = np.log([row["n"] for row in rows])
    for k in KEYS:
        y = np.log([row[k] for row in rows])
        slopes[k] = (float(-np.polyfit(x, y, 1)[0]), float(-np.polyfit(x[2:], y[2:], 1)[0]))
        print(
            f"least-squares order {k}: {slopes[k][0]:.2f} (all levels), {slopes[k][1]:.2f} (from {rows[2]['n']} cells)"
        )
    if args.out:
        with open(args.out, "w") as handle:
            json.dump(
                {"args": vars(args), "rows": rows, "least_squares": slopes, "closure_reference": C0}, handle, indent=1
            )


if __name__ == "__main__":
    main()
