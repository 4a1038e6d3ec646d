"""Refit synthetic tension-only layer data: how the fits' sampling across the kink moves the best point (issue 18).

Synthetic layer velocities (10 layers of 50 um, every hour from 1 to 18 h, no noise) of a preset with
tension-only fibers and a border tension, from a fine run (``--data-cells``, tol 1e-9: its sampling error and
its discretization error are far below the fit mesh's), are fitted on a grid of (beta, eta, gamma) around the
truth, other parameters fixed at the truth, exhaustive (every grid point run in full: no screening), then
refined (least squares), on the fits' mesh (``--cells``; default: the controlled mesh of ``woundflow fit``).
``--before`` samples the model's layer velocities with the mesh's one spline across the kink, as the fits
did before (by patching ``fitting.objective._kinked``; in this process: ``workers=1``); the default is the
fits' sampling now (the one spline corrected at the kink, ``analysis.material_points.kink_correction``).
Prints the grid's and the refined best point, their shift from the truth and the error (um/h).

    python benchmarks/studies/kink_refit.py [--preset reference] [--tau 600] [--cells 96] [--before]
"""

from __future__ import annotations

import argparse
import json
import os
import tempfile
import time
from pathlib import Path

import numpy as np

import woundflow as wf
from woundflow.fitting import LayerObservations, fit, objective, synthesize

FREE = ("beta", "eta", "gamma")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--preset", default="reference")
    parser.add_argument("--tau", type=float, default=600.0)
    parser.add_argument("--cells", type=int, default=None, help="the fits' fixed mesh (default: controlled)")
    parser.add_argument("--data-cells", type=int, default=768)
    parser.add_argument("--before", action="store_true", help="one spline across the kink (the old sampling)")
    parser.add_argument("--out", default=None, help="write the result as JSON")
    args = parser.parse_args()
    truth = wf.preset(args.preset, fiber_law="tension-only", border_tension=args.tau)
    times = np.arange(1.0, 18.0 + 1e-9, 1.0)
    table = synthesize(truth, times, n_cells=args.data_cells, tol=1e-9)
    observations = LayerObservations.from_table(table, "synthetic")
    axes = {name: tuple(getattr(truth, name) * np.array([0.6, 0.8, 1.0, 1.2, 1.4])) for name in FREE}
    if args.before:
        objective._kinked = lambda params: False
    start = time.process_time()
    with tempfile.TemporaryDirectory() as folder:
        result = fit(
            observations,
            truth,
            axes,
            Path(folder),
            figures=False,
            progress=False,
            n_starts=2,
            max_nfev=40,
            n_cells=args.cells,
            exhaustive=True,
            workers=1,
        )
    label = "before (one spline)" if args.before else "after (corrected at the kink)"
    report = {"label": label, "cpu_s": time.process_time() - start, "load": os.getloadavg()}
    for kind in ("grid_best", "refined_best"):
        best = getattr(result, kind)
        shift = {name: best["params"][name] / getattr(truth, name) - 1.0 for name in FREE}
        report[kind] = {"params": {n: best["params"][n] for n in FREE}, "error": best["error"], "shift": shift}
        shown = ", ".join(f"{n}={best['params'][n]:.5g} ({100 * shift[n]:+.2f} %)" for n in FREE)
        print(f"{label}, {kind}: error {best['error']:.4f} um/h, {shown}", flush=True)
    print(f"cpu {report['cpu_s']:.1f} s, load {report['load']}")
    if args.out:
        Path(args.out).write_text(json.dumps(report, indent=1))


if __name__ == "__main__":
    main()
