"""CPU cost of sampling layer velocities across the tension-only fibers' kink I_k = 1 (issue 18).

The fits' objective (:class:`woundflow.fitting.LayerObjective`) samples v at the layers' model points
with the mesh's one spline matrix W; with tension-only fibers it adds the singularity-subtraction
correction at each frame's kink (:func:`woundflow.analysis.material_points.kink_correction`), which needs
the frames' nodal stretches (the kinks' positions, :func:`~woundflow.analysis.material_points.kink_positions`).
Measured in one process, blocks interleaved, the best CPU time of each:

- one objective evaluation (a fixed mesh of ``--cells`` cells and the controlled default mesh) on
  synthetic data of a tension-only preset: "after" (this code) against "before" (the one spline and no
  stretches, the objective's path for the paper's law, forced by patching ``objective._kinked``), and the
  paper's law of the same preset (its path is the old code: the same cost as "before" up to the run);
- the sampling of :func:`woundflow.layers` (all fields of a tension-only Dataset): the one spline, the
  piecewise splines (``method="piecewise"``) and the correction (``method="subtract"``), and the kinks'
  positions alone;
- the explorer's :func:`woundflow.explorer.model.layer_velocities` (after) against the one spline.

    flock /tmp/woundflow-bench.lock python benchmarks/bench_kink_sampling.py
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np


def best_cpu(fn, repeat: int) -> float:
    """The smallest CPU time (s) of ``repeat`` calls."""
    out = []
    for _ in range(repeat):
        start = time.process_time()
        fn()
        out.append(time.process_time() - start)
    return min(out)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--preset", default="control-fiber")
    parser.add_argument("--border-tension", type=float, default=600.0)
    parser.add_argument("--cells", type=int, default=96)
    parser.add_argument("--repeat", type=int, default=7)
    parser.add_argument("--blocks", type=int, default=3)
    args = parser.parse_args()

    import woundflow as wf
    from woundflow.analysis.layers import frame_kinks
    from woundflow.analysis.material_points import layer_model_points, sample_at_material_points
    from woundflow.explorer import model
    from woundflow.fitting import LayerObjective, LayerObservations, objective, synthesize

    print(f"load average before: {os.getloadavg()}")
    p = wf.preset(args.preset, fiber_law="tension-only", border_tension=args.border_tension)
    paper = p.replace(fiber_law="paper")
    times = np.arange(0.0, 18.0 + 1e-9, 1.0)
    obs = LayerObservations.from_table(synthesize(p, times, n_cells=args.cells), "synthetic")
    kinked = objective._kinked

    def evaluate(params, n_cells, patched):
        objective._kinked = (lambda _p: False) if patched else kinked
        try:
            return LayerObjective(obs, n_cells=n_cells)(params.model_dump())["error"]
        finally:
            objective._kinked = kinked

    for n_cells in (args.cells, None):
        label = f"{n_cells} cells" if n_cells else "controlled mesh"
        cases = {
            "after": lambda n=n_cells: evaluate(p, n, False),
            "before": lambda n=n_cells: evaluate(p, n, True),
            "paper law": lambda n=n_cells: evaluate(paper, n, False),
        }
        for fn in cases.values():
            fn()  # compile, warm the caches
        errors = {name: fn() for name, fn in cases.items()}
        cpu: dict[str, list[float]] = {name: [] for name in cases}
        for _ in range(args.blocks):
            for name, fn in cases.items():
                cpu[name].append(best_cpu(fn, args.repeat))
        got = {name: min(v) for name, v in cpu.items()}
        print(
            f"objective, {args.preset} tension-only tau {args.border_tension:g}, {label}, {times.size} data times: "
            f"after {got['after'] * 1e3:.1f} ms, before {got['before'] * 1e3:.1f} ms "
            f"(after/before {got['after'] / got['before']:.3f}); paper law {got['paper law'] * 1e3:.1f} ms; "
            f"errors at the truth: after {errors['after']:.3g}, before {errors['before']:.3g} um/h"
        )

    ds = wf.simulate(p, 80.0)
    X = np.asarray(ds["X"].values, dtype=float)
    points = layer_model_points(float(X[0]), 10, 50.0)
    names = ("r", "v", "v_g", "v_e", "v_D")
    stacked = np.stack([ds[name].transpose("time", "X").values for name in names])
    kinks = frame_kinks(ds, X)
    cases = {
        "one spline": lambda: sample_at_material_points(X, stacked, points),
        "piecewise": lambda: sample_at_material_points(X, stacked, points, kinks, method="piecewise"),
        "subtract": lambda: sample_at_material_points(X, stacked, points, kinks, method="subtract"),
        "kink positions": lambda: frame_kinks(ds, X),
        "explorer after": lambda: model.layer_velocities(ds),
        "explorer one spline": lambda: sample_at_material_points(X, ds["v"].transpose("time", "X").values, points),
    }
    for fn in cases.values():
        fn()
    cpu = {name: [] for name in cases}
    for _ in range(args.blocks):
        for name, fn in cases.items():
            cpu[name].append(best_cpu(fn, args.repeat))
    got = {name: min(v) for name, v in cpu.items()}
    print(
        f"layers' sampling, {ds.sizes['time']} frames, {X.size - 1} cells, {len(names)} fields: "
        + ", ".join(f"{name} {value * 1e3:.2f} ms" for name, value in got.items())
        + f"; piecewise/one spline {got['piecewise'] / got['one spline']:.1f}, "
        f"subtract/one spline {got['subtract'] / got['one spline']:.2f}, "
        f"explorer after/one spline {got['explorer after'] / got['explorer one spline']:.1f}"
    )
    print(f"load average after: {os.getloadavg()}")


if __name__ == "__main__":
    main()
