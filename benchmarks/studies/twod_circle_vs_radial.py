"""A regularized 2D circle (polar mesh) against the radial solver (1600 cells) to closure: closure
times, the largest layer-velocity difference against the radial band means
(``woundflow.layers(radial, average="band")``, the 2D layers' definition) and against the radial point
layers (the radial default), the largest border-mode amplitude, and the CPU time."""

from __future__ import annotations

import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

import numpy as np
from _common import load, parser, save

import woundflow as wf

args = parser(__doc__, "twod_circle_vs_radial.json")
args.add_argument("preset")
args.add_argument("tension", type=float, help="border_tension (mu um); fibers are tension-only")
args.add_argument("--resolution", type=float, default=60.0)
args.add_argument("--radial-cells", type=int, default=24)
args.add_argument("--radial-grading", type=float, default=64.0)
args.add_argument("--t-end", type=float, default=40.0)
args.add_argument("--netcdf", type=Path, help="also write the 2D Dataset there (to recompute comparisons)")
opts = args.parse_args()

params = wf.preset(opts.preset, fiber_law="tension-only", border_tension=opts.tension)
start = time.process_time()
ds = wf.simulate2d(
    params,
    "circle",
    t_end=opts.t_end,
    resolution=opts.resolution,
    dt_output=1.0,
    radial_cells=opts.radial_cells,
    radial_grading=opts.radial_grading,
    on_breakdown="truncate",
)
cpu = time.process_time() - start
if opts.netcdf:
    from woundflow.io.datasets import save_dataset

    save_dataset(ds, opts.netcdf)
radial = wf.simulate(params, t_end=opts.t_end, dt_output=1.0, n_cells=1600)

layers_2d = wf.layers(ds)  # band means (the 2D layers' only definition)
result = {
    "preset": opts.preset,
    "border_tension": opts.tension,
    "resolution": ds.attrs["resolution"],
    "radial_cells": opts.radial_cells,
    "closure_2d": ds.attrs["closure_time"],
    "closure_radial": radial.attrs["closure_time"],
    "n_cells": ds.attrs["n_cells"],
    "n_steps": ds.attrs["n_steps"],
    "cpu_s": cpu,
    "border_mode_max": float(ds.border_mode_amplitude.max()),
    "breakdown": ds.attrs.get("breakdown"),
}
n = min(ds.sizes["time"], radial.sizes["time"]) - 1  # frames before the closure frame
result["max_equivalent_radius_error"] = float(np.abs(ds.equivalent_radius.values[:n] / radial.R.values[:n] - 1).max())
# like with like: the radial band means (average="band"); the radial point layers (the default, the paper's
# Sec.Fitting) for reference, which differ from the band means by up to ~1.4 um/h in the front band
for label, average in (("band_mean", "band"), ("point", "point")):
    reference = wf.layers(radial, average=average)
    both = layers_2d.merge(reference, on=["layer", "time"], suffixes=("_2d", "_1d"))
    dv = np.abs(both.velocity_2d - both.velocity_1d)
    k = int(dv.idxmax())
    result[f"max_layer_difference_vs_{label}"] = float(dv.max())
    result[f"where_vs_{label}"] = [float(both.time[k]), int(both.layer[k])]
    result["n_layer_rows"] = len(both)
result["closure_difference_percent"] = 100 * (result["closure_2d"] / result["closure_radial"] - 1)
print(result, f"load {load():.1f}")
save(opts.out, result)
