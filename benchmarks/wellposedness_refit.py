"""Refit synthetic data of the paper's model with the regularized models (issue 18).

Synthetic layer velocities (10 layers of 50 um, every 2 h to 24 h, no noise) from a preset
under the paper's model are fitted on a small grid of (beta, eta, gamma), other parameters
fixed at the preset, with refinement, under: the paper's model (control: must return the
preset), tension-only fibers, and tension-only fibers with a border tension tau. Prints the
best parameters, their shift from the truth, and the fit error (um/h, root sum of squares).

Run: ``python benchmarks/wellposedness_refit.py [--preset reference] [--tau 0,60] [--out DIR]``.
"""

from __future__ import annotations

import argparse
import json
import tempfile
from pathlib import Path

import numpy as np

import woundflow as wf
from woundflow.fitting import LayerObservations, fit, synthesize

AXES = {"beta": tuple(np.round(np.arange(0.0, 0.0301, 0.005), 3)), "eta": (10.0, 20.0, 30.0, 40.0, 50.0),
        "gamma": (0.016, 0.018, 0.02, 0.022, 0.024)}


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--preset", default="reference")
    parser.add_argument("--tau", default="0")
    parser.add_argument("--out", default=None)
    args = parser.parse_args()
    truth = wf.preset(args.preset)
    table = synthesize(truth, np.arange(2.0, 24.01, 2.0))
    observations = LayerObservations.from_table(table, "synthetic")
    out_root = Path(args.out or tempfile.mkdtemp(prefix="refit-"))
    models = {"paper": {}}
    for tau in (float(t) for t in args.tau.split(",")):
        models[f"tension-only, tau={tau:g}"] = {"fiber_law": "tension-only", "border_tension": tau}
    report = {}
    for label, changes in models.items():
        base = truth.replace(**changes)
        result = fit(observations, base, AXES, out_root / label.replace(" ", "").replace(",", "_"),
                     figures=False, progress=False, n_starts=2, max_nfev=30)
        best = result.refined_best
        shift = {n: best["params"][n] - getattr(truth, n) for n in AXES}
        report[label] = {"best": best["params"], "error": best["error"], "shift": shift}
        shown = ", ".join(f"{n}={best['params'][n]:.4g} ({shift[n]:+.3g})" for n in AXES)
        print(f"{label:<26} error {best['error']:8.3f} um/h   {shown}", flush=True)
    (out_root / "refit.json").write_text(json.dumps(report, indent=1))
    print(f"wrote {out_root / 'refit.json'}")


if __name__ == "__main__":
    main()
