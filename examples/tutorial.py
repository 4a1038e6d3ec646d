# ---
# jupyter:
#   jupytext:
#     formats: py:percent
#     text_representation:
#       extension: .py
#       format_name: percent
#   kernelspec:
#     display_name: Python 3
#     language: python
#     name: python3
# ---

# %% [markdown]
# # woundflow tutorial: from tracking and PIV exports to a fitted model
#
# This notebook walks through what an experimentalist does with woundflow:
#
# 1. read a **TrackMate** spots export and a **PIVlab** export of a closing gap,
# 2. turn the tracks into the paper's **layer velocities** (10 layers of 50 um),
# 3. **fit** the model to them, with standard errors,
# 4. draw the **paper's figures** for the fitted parameters, next to the data,
# 5. compute a **parameter map** of closure and constriction-onset times.
#
# We have no microscope here, so step 0 makes the two exports from a simulation with known
# parameters (`woundflow synth-tracks`, `woundflow synth-piv`): the fit should find them
# again. With your own data, start at step 1 with your files.
#
# The notebook is kept as a jupytext script (`examples/tutorial.py`); the test suite runs it
# (`tests/test_tutorial.py`), so every cell works with the installed woundflow. Open it
# in Jupyter with `jupytext --to notebook examples/tutorial.py`, or run it as a script.
# Set `WOUNDFLOW_TUTORIAL_DIR` to choose where its files go (default: a temporary folder).

# %%
import json
import os
import tempfile
from pathlib import Path

import matplotlib

if not os.environ.get("DISPLAY") and "ipykernel" not in matplotlib.get_backend():
    matplotlib.use("Agg")  # no screen and no notebook: draw into files
import matplotlib.pyplot as plt
import pandas as pd

import woundflow as wf
from woundflow import plots
from woundflow.cli import main as woundflow_cli
from woundflow.experiments import piv as piv_tools
from woundflow.experiments import tracks as track_tools
from woundflow.io import save_dataset

work = Path(os.environ.get("WOUNDFLOW_TUTORIAL_DIR") or tempfile.mkdtemp(prefix="woundflow-tutorial-"))
work.mkdir(parents=True, exist_ok=True)
print("files go to", work)

# %% [markdown]
# ## 0. Make a TrackMate and a PIVlab export (stand-ins for your microscope data)
#
# The "truth" is the treated preset with a planar fluidity of 0.015 instead of 0.01. The
# gap (radius 850 um) sits in the middle of a 3400 x 3400 um field of view, so its centre
# is at (1700, 1700) um. We record 12 h, one frame every 30 min.

# %%
truth = wf.preset("treated-fiber", beta=0.015)
flow = wf.simulate(truth, t_end=12.0, dt_output=0.5)
flow_file = save_dataset(flow, work / "truth.nc")

assert (
    woundflow_cli(
        [
            "synth-tracks",
            str(flow_file),
            "--format",
            "trackmate-csv",
            "--n-cells",
            "1500",
            "--noise",
            "1.0",
            "--seed",
            "1",
            "--out",
            str(work / "spots.csv"),
        ]
    )
    == 0
)
assert (
    woundflow_cli(
        [
            "synth-piv",
            str(flow_file),
            "--format",
            "pivlab",
            "--spacing",
            "100",
            "--noise",
            "0.5",
            "--out",
            str(work / "pivlab"),
        ]
    )
    == 0
)
print(sorted(p.name for p in (work / "pivlab").iterdir())[:3], "...")

# %% [markdown]
# ## 1. Read the exports
#
# `read_tracks` recognises TrackMate CSV/XML, trackpy and plain CSV files and returns one tidy
# table of spots (`track_id`, `frame`, `t` in h, `x`, `y` in um). `read_piv` does the same for
# PIVlab, OpenPIV and CSV fields (velocities `vx`, `vy` in um/h on a grid).

# %%

spots = track_tools.read_tracks(work / "spots.csv")
print(spots.head())

piv = piv_tools.read_piv(sorted((work / "pivlab").glob("*.txt")), frame_interval=0.5)
print(piv)

# %% [markdown]
# ## 2. Layer velocities and strain rates
#
# Cells are assigned to 10 layers of 50 um by their initial distance from the gap border;
# per layer and frame we average the inward velocity (the table `woundflow fit` reads).
# From PIV we take the planar strain rate and its azimuthal average about the gap centre.

# %%
layers = track_tools.tracks_to_layers(spots, center=(1700.0, 1700.0), radius=850.0)
layers.to_csv(work / "layers.csv", index=False)
print(layers.groupby("layer")["velocity"].mean().round(1))

rates = piv_tools.strain_rates(piv)
rings = piv_tools.azimuthal_average(rates, (1700.0, 1700.0))
print(rings["areal_rate"].isel(time=-1).to_series().dropna().head())

# %% [markdown]
# ## 3. Fit the model, with uncertainties
#
# A small grid over the planar fluidity `beta` and the growth rate `gamma` (the other
# parameters as in the treated preset), then a local refinement from the best grid points.
# `fit.json` holds the best parameters and their Gauss-Newton standard errors; the same
# fit runs from the command line as
# `woundflow fit layers.csv --base treated-fiber --param beta=... --param gamma=... --out fit`.

# %%
assert (
    woundflow_cli(
        [
            "fit",
            str(work / "layers.csv"),
            "--base",
            "treated-fiber",
            "--param",
            "beta=0.005:0.025:0.005",
            "--param",
            "gamma=0.020:0.028:0.004",
            "--workers",
            "1",
            "--no-progress",
            "--no-figures",
            "--out",
            str(work / "fit"),
        ]
    )
    == 0
)
summary = json.loads((work / "fit" / "fit.json").read_text())
best = summary["refined_best"]["params"]
errors = (summary.get("uncertainty") or {}).get("standard_errors", {})
for name in ("beta", "gamma"):
    print(f"{name}: {best[name]:.4g} +- {errors.get(name, float('nan')):.2g} (truth {getattr(truth, name)})")

# %% [markdown]
# ## 4. The paper's figures for the fitted parameters, with the data
#
# Every figure of the paper is a function of `woundflow.plots` that returns a matplotlib
# Figure. `layer_kinematics` is `Fig1` a, b; with `data=` it draws the measured layers over
# the model's (both from the same layer definition, so they compare like with like).

# %%
fitted = truth.replace(**best)
run = wf.simulate(fitted, t_end=12.0)
fig = plots.layer_kinematics(run, data=layers)
fig.savefig(work / "fig1ab.png", dpi=120)
fig = plots.layer_velocities(run)
fig.savefig(work / "fig3.png", dpi=120)
plt.close("all")
print(run.attrs["onset_time"], "h: onset of the front constriction")

# %% [markdown]
# ## 5. A parameter map
#
# Closure time, onset time and their ratio over (beta, eta), as in the paper's `Fig6`
# (here a coarse 3 x 3 slice to 60 h; `woundflow map --paper` draws the paper's).

# %%
assert (
    woundflow_cli(
        [
            "map",
            "--base",
            "treated-fiber",
            "--x",
            "beta=0:0.02:0.01",
            "--y",
            "eta=10:30:10",
            "--t-end",
            "60",
            "--workers",
            "1",
            "--no-progress",
            "--out",
            str(work / "map"),
        ]
    )
    == 0
)
table = pd.read_csv(work / "map" / "results.csv")
print(table[["beta", "eta", "closure_time", "onset_time"]].round(2))
