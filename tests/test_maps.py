"""Parameter maps (Fig6): values, layout, the paper's slices, CLI."""

from __future__ import annotations

import math

import numpy as np
import xarray as xr

import woundflow as wf
from woundflow.cli import main
from woundflow.maps import PAPER_MAPS, parameter_map
from woundflow.plots.maps import plot_map
from woundflow.sweeps import ClosureOutcomes, params_dict


def test_map_holds_the_direct_simulations_on_its_grid(tmp_path):
    base = wf.preset("reference")
    betas, etas = (0.0, 0.02, 0.04), (0.0, 50.0)
    ds = parameter_map(base, ("beta", betas), ("eta", etas), tmp_path, t_end=120.0, workers=1, progress=False)
    assert ds["closure_time"].dims == ("eta", "beta") and ds.sizes == {"eta": 2, "beta": 3}
    direct = ClosureOutcomes(120.0)
    for i, eta in enumerate(etas):
        for j, beta in enumerate(betas):
            expected = direct(params_dict(base.replace(beta=beta, eta=eta)))
            for name in ("closure_time", "onset_time", "onset_ratio"):
                np.testing.assert_equal(float(ds[name][i, j]), expected[name])
    closure = ds["closure_time"].to_numpy()
    assert np.all(np.isfinite(closure))
    assert np.all(np.diff(closure, axis=1) < 0)  # more planar fluidity: faster closure (section 3.5)
    assert np.all(closure[1] < closure[0])  # fiber reinforcement shortens closure (section 3.5)
    np.testing.assert_allclose(ds["onset_ratio"], ds["onset_time"] / ds["closure_time"], rtol=1e-15)
    saved = xr.open_dataset(tmp_path / "map.nc", engine="h5netcdf")
    xr.testing.assert_equal(saved.load(), ds)
    fig = plot_map(ds)
    assert len(fig.axes) == 6  # three heatmaps and their colorbars


def test_paper_slices_are_those_of_section_3_5():
    names = [m.name for m in PAPER_MAPS]
    assert names == ["beta-eta", "beta-k_h", "zeta"]
    for item in PAPER_MAPS:
        base = wf.preset(item.base, **item.overrides)
        assert base.gamma == 0.02 and (item.x[0] == "zeta" or base.zeta == 0.015)
    beta_eta = PAPER_MAPS[0]
    assert beta_eta.overrides["k_h"] == 0.5 and 0.01 in beta_eta.x[1] and beta_eta.y[0] == "eta"


def test_cli_map_and_errors(tmp_path, capsys):
    out = tmp_path / "m"
    args = [
        "map",
        "--base",
        "reference",
        "--x",
        "beta=0:0.02:0.01",
        "--y",
        "k_h=0.4,0.5",
        "--t-end",
        "120",
        "--workers",
        "1",
        "--no-progress",
        "--out",
        str(out),
    ]
    assert main(args) == 0
    assert (out / "map.png").stat().st_size > 0 and (out / "results.csv").exists()
    ds = xr.open_dataset(out / "map.nc", engine="h5netcdf")
    assert ds.sizes == {"k_h": 2, "beta": 3} and ds.attrs["x"] == "beta" and ds.attrs["y"] == "k_h"
    assert main(["map", "--out", str(out)]) == 2
    assert "give --x" in capsys.readouterr().err
    assert main(["map", "--x", "beta=0,1", "--y", "beta=0,1", "--out", str(tmp_path / "z")]) == 2
    assert "different parameters" in capsys.readouterr().err


def test_cli_paper_maps(tmp_path):
    assert main(["map", "--paper", "--no-progress", "--out", str(tmp_path)]) == 0
    for item in PAPER_MAPS:
        ds = xr.open_dataset(tmp_path / item.name / "map.nc", engine="h5netcdf")
        assert (tmp_path / item.name / "map.png").exists() and ds["failed"].sum() == 0
        assert math.isfinite(float(ds["closure_time"].min()))
    zeta = xr.open_dataset(tmp_path / "zeta" / "map.nc", engine="h5netcdf")
    assert np.all(np.diff(zeta["closure_time"].to_numpy()) > 0)  # "increasing zeta substantially slowed closure"


def test_map_figure_hatches_missing_outcomes_and_frames_the_base(tmp_path):
    ds = parameter_map(
        wf.preset("reference"),
        ("beta", [0.0, 0.01, 0.02]),
        ("eta", [0.0, 30.0]),
        tmp_path,
        t_end=40.0,
        workers=1,
        progress=False,
    )
    fig = plot_map(ds)
    heatmaps = [ax for ax in fig.axes if ax.get_title()]
    assert [ax.get_xlabel() for ax in heatmaps] == [r"planar fluidity $\beta$ (1/($\mu$ h))"] * 3
    for ax, name in zip(heatmaps, ("closure_time", "onset_time", "onset_ratio"), strict=False):
        hatched = [p for p in ax.patches if p.get_gid() == "missing"]
        assert len(hatched) == int((~np.isfinite(ds[name].to_numpy())).sum())
        assert [p for p in ax.patches if p.get_gid() == "base-frame"]  # beta = 0.01 of the base is on the axis
    assert ds.attrs["base_beta"] == 0.01 and "beta" not in ds.attrs
