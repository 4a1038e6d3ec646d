"""Space order of the fits' model layer velocities with tension-only fibers (issue 18), before and after the
correction at the kink.

The fits' objective samples v at the ten layer model points with the mesh's one spline W; with tension-only
fibers it adds the correction at each frame's kink (`analysis.material_points.kink_correction`). For the
levels (tol 1e-9) and a fine run (tol 1e-10; its corrected sampling is the reference), with data every 0.25 h
from 0.5 to 18 h: "before" = W v (one spline across the kink, what the fits did), "after" = the corrected
sampling (checked equal, bit for bit, to `fitting.objective.simulated_layer_velocities` on levels up to 768
cells), "piecewise" = `sample_at_material_points(..., method="piecewise")`. Prints the max and L2 errors,
the least-squares and level-by-level orders. ``--cache`` keeps the sampled runs (JSON) between calls.

    python benchmarks/studies/fit_kink_orders.py --preset reference [--levels 96,192,384,768] [--fine 3072]
        [--tau 600] [--cache FILE.json]
"""

from __future__ import annotations

import argparse
import json
import os

import numpy as np

import woundflow as wf
from woundflow.analysis.material_points import (
    kink_correction,
    kink_positions,
    layer_model_points,
    sample_at_material_points,
    spline_weights,
)
from woundflow.fitting.objective import simulated_layer_velocities
from woundflow.solvers.lagrangian import run

KINDS = ("before", "after", "piecewise")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--preset", default="reference")
    parser.add_argument("--levels", default="96,192,384,768")
    parser.add_argument("--fine", type=int, default=3072)
    parser.add_argument("--tau", type=float, default=600.0)
    parser.add_argument("--cache", default=None)
    args = parser.parse_args()
    levels = [int(x) for x in args.levels.split(",")]
    p = wf.preset(args.preset, fiber_law="tension-only", border_tension=args.tau)
    times = np.round(np.arange(0.5, 18.0 + 1e-9, 0.25), 10)
    points = layer_model_points(p.r0, 10, 50.0)
    store = json.load(open(args.cache)) if args.cache and os.path.exists(args.cache) else {}

    def sample(n: int, tol: float) -> dict[str, np.ndarray]:
        key = f"{n}:{tol}"
        if key not in store:
            raw = run(p, float(times.max()), output_times=times, n_cells=n, tol=tol, stretches=True)
            W = spline_weights(raw.X, points)
            kinks = [kink_positions(raw.X, r, a, b, p.k_h) for r, a, b in zip(raw.r, raw.f_er, raw.f_eth, strict=True)]
            after = np.array(
                [-(W @ v + kink_correction(raw.X, v, points, k, W)) for v, k in zip(raw.v, kinks, strict=True)]
            )
            out = {
                "before": np.array([-(W @ v) for v in raw.v]),
                "after": after,
                "piecewise": -sample_at_material_points(raw.X, raw.v, points, np.array(kinks), method="piecewise"),
            }
            if n <= 768:
                sim = simulated_layer_velocities(p, times, n_cells=n, tol=tol, radius=False)
                out["same_as_objective"] = np.array([float(np.array_equal(sim.inward, after))])
            store[key] = {k: v.tolist() for k, v in out.items()}
            if args.cache:
                json.dump(store, open(args.cache, "w"))
        return {k: np.array(v) for k, v in store[key].items()}

    reference = sample(args.fine, 1e-10)["after"]
    print(f"{args.preset}, tension-only, tau {args.tau:g}, against {args.fine} cells; load {os.getloadavg()}")
    errors: dict[str, list[tuple[float, float]]] = {k: [] for k in KINDS}
    for n in levels:
        s = sample(n, 1e-9)
        line = [f"{n:5d}"]
        for kind in KINDS:
            d = s[kind] - reference
            errors[kind].append((float(np.max(np.abs(d))), float(np.sqrt(np.mean(d**2)))))
            line.append(f"{kind} max {errors[kind][-1][0]:.3e} L2 {errors[kind][-1][1]:.3e}")
        if "same_as_objective" in s:
            line.append(f"objective bitwise: {bool(s['same_as_objective'][0])}")
        print("  ".join(line), flush=True)
    h = np.log(1.0 / np.array(levels, dtype=float))
    for kind, values in errors.items():
        e = np.array(values)
        fit = [np.polyfit(h, np.log(e[:, j]), 1)[0] for j in range(2)]
        steps = np.log2(e[:-1] / e[1:])
        print(
            f"{kind}: least-squares order max {fit[0]:.2f} L2 {fit[1]:.2f}; level by level max "
            f"{np.round(steps[:, 0], 2)} L2 {np.round(steps[:, 1], 2)}"
        )


if __name__ == "__main__":
    main()
