"""Layers, decay distances and the paper's figures from Python.

Run: ``python examples/layer_figures.py [OUT_DIR]`` (a few seconds; writes PDFs and PNGs).
The same set for the whole paper: ``woundflow figures --paper --out OUT_DIR``.
"""

from __future__ import annotations

import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")

import woundflow as wf  # noqa: E402
from woundflow import plots  # noqa: E402
from woundflow.plots.export import save_figure  # noqa: E402


def main(out: Path) -> None:
    out.mkdir(parents=True, exist_ok=True)
    control = wf.simulate(wf.preset("control-fiber"), t_end=48.0)
    treated = wf.simulate(wf.preset("treated-fiber"), t_end=48.0)

    # The paper's 10 layers of 50 um: a tidy table like the measured ones (+ v_g, v_e, v_D).
    table = wf.layers(control, condition="control")
    print(table.head())
    table.to_csv(out / "layers-control.csv", index=False)

    # Distances from the border to 1/2, 1/3, 1/4 of the border velocity (Fig1 c):
    # on the continuous field, and between the layers as for measured data.
    continuous = wf.decay_distances(control)
    between_layers = wf.decay_distances(table)
    print(continuous.groupby("fraction_label")["distance"].max())
    print(between_layers.groupby("fraction_label")["distance"].max())

    runs = {"control": control, "treated": treated}
    save_figure(plots.layer_velocities(runs), out / "Fig3-layer-velocities")
    # Simulated layers stand in for measured ones here (issue 6 produces real tables).
    save_figure(plots.decay_distance_comparison(runs, data={"control": table}), out / "Fig1c-decay-distances")
    save_figure(plots.strain_rate_maps(runs), out / "Fig4-strain-rate-maps")
    save_figure(plots.strain_rate_profiles(control, times=[4, 12, 24]), out / "Fig4-profiles-control")
    beta = {f"β = {b:g}": wf.simulate(wf.preset("reference", beta=b)) for b in (0.0, 0.03)}
    save_figure(plots.compare_runs(beta), out / "Fig7-beta")
    print(f"figures in {out}")


if __name__ == "__main__":
    main(Path(sys.argv[1] if len(sys.argv) > 1 else "figures-example"))
