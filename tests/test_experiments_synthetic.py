"""End to end: synthetic tracks and PIV from a flow, analysed back into layers and strain rates."""

from __future__ import annotations

import warnings

import numpy as np
import pandas as pd
import pytest

import woundflow as wf
from woundflow import cli
from woundflow.analysis.material_points import layer_model_points
from woundflow.experiments import piv as pv
from woundflow.experiments import synthetic as sy
from woundflow.experiments import tracks as tr
from woundflow.io.datasets import save_dataset
from woundflow.io.layers import read_layer_table

# the prescribed test flow of synthetic.kinematic_dataset (treated-fiber geometry)
R0, R_OUT, SPEED, L, TAU = 850.0, 1700.0, 25.0, 200.0, 30.0


def _exact_r(X, t):
    a = SPEED / (R_OUT - R0)
    return X - a * TAU * (1 - np.exp(-t / TAU)) * (R_OUT - X) * np.exp(-(X - R0) / L)


def _exact_inward(X, t):
    a = SPEED / (R_OUT - R0)
    return a * np.exp(-t / TAU) * (R_OUT - X) * np.exp(-(X - R0) / L)


@pytest.fixture(scope="module")
def flow():
    return sy.kinematic_dataset(t_end=24.0, dt_output=0.5)


def _analyse(tracks: pd.DataFrame) -> pd.DataFrame:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", tr.PartialDataWarning)
        return tr.tracks_to_layers(tracks, tracks.attrs["center"], tracks.attrs["gap_radius"])


def _cell_means(tracks: pd.DataFrame, value) -> pd.DataFrame:
    """Per layer and time: mean of value(X0, t) over the cells that start in the layer."""
    first = tracks[tracks["frame"] == 0]
    X0 = first["X0"].to_numpy()
    layer = np.floor((X0 - R0) / 50.0).astype(int) + 1
    t = np.unique(tracks["t"])
    values = value(X0[None, :], t[:, None])
    table = pd.DataFrame({"layer": np.tile(layer, t.size), "time": np.repeat(t, X0.size), "exact": values.ravel()})
    grouped = table.groupby(["layer", "time"])["exact"]
    return pd.DataFrame({"exact": grouped.mean(), "spread": grouped.std() / np.sqrt(grouped.count())}).reset_index()


def test_synthetic_cells_follow_the_flow(flow):
    tracks = sy.synthetic_tracks(flow, n_cells=300, noise=0.0)
    cx, cy = tracks.attrs["center"]
    r = np.hypot(tracks["x"] - cx, tracks["y"] - cy)
    np.testing.assert_allclose(r, _exact_r(tracks["X0"].to_numpy(), tracks["t"].to_numpy()), rtol=1e-7)
    assert tracks["X0"].between(R0, R0 + 500.0).all()


def test_noise_free_tracks_give_the_layer_velocities_of_their_cells(flow):
    tracks = sy.synthetic_tracks(flow, n_cells=1500, noise=0.0)
    table = _analyse(tracks).merge(_cell_means(tracks, _exact_inward), on=["layer", "time"])
    interior = table[(table["time"] > 0) & (table["time"] < 24.0)]
    # central differences in time: error (dt^2 / 6) v'' / v = (0.5 / 30)^2 / 6 ~ 5e-5 relative
    np.testing.assert_allclose(interior["velocity"], interior["exact"], rtol=1e-4)
    ends = table[(table["time"] == 0) | (table["time"] == 24.0)]  # one-sided, second order: (dt^2 / 3) v'' / v
    np.testing.assert_allclose(ends["velocity"], ends["exact"], rtol=2e-4)
    assert sorted(table["layer"].unique()) == list(range(1, 11))


def test_noisy_tracks_reproduce_the_simulated_layer_velocities_within_the_noise(flow):
    tracks = sy.synthetic_tracks(flow, n_cells=1500, noise=1.5, seed=3)
    table = _analyse(tracks).merge(_cell_means(tracks, _exact_inward), on=["layer", "time"])
    interior = table[(table["time"] > 0) & (table["time"] < 24.0)]
    z = (interior["velocity"] - interior["exact"]) / interior["velocity_sem"]
    # the reported standard error is the real one: z is standard normal
    assert 0.8 < np.sqrt(np.mean(z**2)) < 1.2
    assert np.abs(z).max() < 4.5
    # and against the simulation's own layer velocities (model points of `Sec.Fitting`):
    model = sy.model_layer_velocities(flow).rename(columns={"velocity": "model", "radius": "model_radius"})
    both = interior.merge(model, on=["layer", "time"])
    X = layer_model_points(R0, 10, 50.0)
    band_bias = np.abs(both["exact"] - _exact_inward(X[both["layer"].to_numpy() - 1], both["time"].to_numpy()))
    tolerance = 4.5 * np.hypot(both["velocity_sem"], both["spread"]) + band_bias
    assert (np.abs(both["velocity"] - both["model"]) < tolerance).all()
    np.testing.assert_allclose(both["radius"], both["model_radius"], rtol=0.01)


def test_rotation_shows_as_the_deviation_angle(flow):
    omega = 0.01  # rad/h
    tracks = sy.synthetic_tracks(flow, n_cells=800, noise=0.0, rotation=omega)
    table = _analyse(tracks)
    angle = _cell_means(tracks, lambda X, t: np.degrees(np.arctan2(omega * _exact_r(X, t), _exact_inward(X, t))))
    both = table.merge(angle, on=["layer", "time"])
    interior = both[(both["time"] > 0) & (both["time"] < 24.0)]
    np.testing.assert_allclose(interior["deviation_angle"], interior["exact"], rtol=1e-3)
    assert interior["deviation_angle"].max() > 20.0  # far layers move slowly: large angles


def _piv_error(flow, spacing, noise=0.0, seed=0):
    """Ring averages of the PIV strain rates, the model at the rings, and the usable rings."""
    times = flow["time"].to_numpy()[::16]
    fields = sy.synthetic_piv(flow, spacing=spacing, noise=noise, times=times, seed=seed)
    center = (fields.attrs["center_x"], fields.attrs["center_y"])
    rates = pv.strain_rates(fields)
    prof = pv.azimuthal_average(rates, center, dr=50.0)
    # the model's areal_rate at every grid vector, averaged over the same rings
    X, Y = np.meshgrid(rates["x"].to_numpy() - center[0], rates["y"].to_numpy() - center[1])
    exact = sy.model_profile(flow, "areal_rate", np.hypot(X, Y).ravel(), times).reshape(rates["areal_rate"].shape)
    exact[np.isnan(rates["areal_rate"].to_numpy())] = np.nan
    model = pv.azimuthal_average(rates.assign(areal_rate=(rates["areal_rate"].dims, exact)), center, dr=50.0)
    front = flow["R"].sel(time=times).to_numpy()[:, None]
    rings = prof["radius"].to_numpy()[None, :]
    inside = (rings > front + 75.0) & (rings < R_OUT - 75.0)  # away from the gap edge and the kink at r_out
    return prof, model["areal_rate"].to_numpy(), inside


def test_synthetic_piv_reproduces_the_areal_rate_profile(flow):
    prof, model, inside = _piv_error(flow, 25.0)
    error = np.abs(prof["areal_rate"].to_numpy() - model)[inside]
    scale = np.nanmax(np.abs(model[inside]))
    assert error.max() < 0.01 * scale
    prof_fine, model_fine, inside_fine = _piv_error(flow, 12.5)
    error_fine = np.abs(prof_fine["areal_rate"].to_numpy() - model_fine)[inside & inside_fine]
    assert error.max() / error_fine.max() > 3.0  # second order in the grid spacing
    # against the simulation's profile at the rings' mean radius (ring averaging adds O(dr^2))
    at_radius = sy.model_profile(flow, "areal_rate", prof["radius_mean"].to_numpy(), prof["time"].to_numpy())
    np.testing.assert_allclose(prof["areal_rate"].to_numpy()[inside], at_radius[inside], atol=0.01 * scale)
    # the model's extension: (D_rr - D_thth)/2 = (dv/dr - v/r)/2
    radial_ext = 0.5 * (
        sy.model_profile(flow, "dv_dr", prof["radius_mean"].to_numpy(), prof["time"].to_numpy())
        - sy.model_profile(flow, "v_over_r", prof["radius_mean"].to_numpy(), prof["time"].to_numpy())
    )
    np.testing.assert_allclose(prof["radial_extension"].to_numpy()[inside], radial_ext[inside], atol=0.01 * scale)


def test_noisy_synthetic_piv_stays_within_the_noise(flow):
    sigma, spacing = 1.0, 25.0
    clean, model, inside = _piv_error(flow, spacing)
    noisy, _, _ = _piv_error(flow, spacing, noise=sigma, seed=5)
    discretization = np.abs(clean["areal_rate"].to_numpy() - model)
    # tr D of central differences has standard deviation sigma / h per vector; a ring of n vectors
    # averages it (at least) by sqrt(n)
    bound = discretization + 5.0 * sigma / spacing / np.sqrt(np.maximum(noisy["n_points"].to_numpy(), 1))
    assert (np.abs(noisy["areal_rate"].to_numpy() - model)[inside] < bound[inside]).all()


def test_synthetic_commands_feed_the_analysis_commands(flow, tmp_path):
    from woundflow import cli

    sim = save_dataset(flow.isel(time=slice(0, 13)), tmp_path / "flow.nc")
    tracks = tmp_path / "tracks.csv"
    assert cli.main(["synth-tracks", str(sim), "--out", str(tracks), "--n-cells", "600", "--noise", "0"]) == 0
    layers = tmp_path / "layers.csv"
    assert cli.main(["tracks", str(tracks), "--center", "1700,1700", "--radius", "850", "--out", str(layers)]) == 0
    table = read_layer_table(layers)
    model = sy.model_layer_velocities(flow.isel(time=slice(0, 13)))
    both = table.merge(model, on=["layer", "time"], suffixes=("", "_model"))
    np.testing.assert_allclose(both["velocity"], both["velocity_model"], rtol=0.05)
    piv_csv = tmp_path / "piv.csv"
    assert cli.main(["synth-piv", str(sim), "--out", str(piv_csv), "--noise", "0", "--spacing", "50"]) == 0
    assert cli.main(["piv", str(piv_csv), "--center", "1700,1700", "--out", str(tmp_path / "piv")]) == 0
    profiles = pd.read_csv(tmp_path / "piv" / "azimuthal.csv")
    assert {"areal_rate", "ext_rate", "v_r", "radial_extension"} <= set(profiles.columns)
    pivlab = tmp_path / "pivlab"
    assert cli.main(["synth-piv", str(sim), "--out", str(pivlab), "--format", "pivlab", "--spacing", "50"]) == 0
    read_back = pv.read_piv(sorted(pivlab.glob("*.txt")), frame_interval=0.5)
    direct = sy.synthetic_piv(flow.isel(time=slice(0, 13)), spacing=50.0, noise=0.5, seed=0)
    np.testing.assert_allclose(read_back["vx"], direct["vx"], rtol=1e-6, atol=1e-9)
    openpiv = tmp_path / "openpiv"
    assert (
        cli.main(
            [
                "synth-piv",
                str(sim),
                "--out",
                str(openpiv),
                "--format",
                "openpiv",
                "--spacing",
                "50",
                "--pixel-size",
                "2",
            ]
        )
        == 0
    )
    read_back = pv.read_piv(sorted(openpiv.glob("*.txt")), "openpiv", pixel_size=2.0, frame_interval=0.5)
    np.testing.assert_allclose(read_back["vy"], direct["vy"], rtol=1e-5, atol=1e-6)


def test_end_to_end_on_the_solver(tmp_path):
    ds = wf.simulate(wf.preset("treated-fiber"), t_end=12.0)
    tracks = sy.synthetic_tracks(ds, n_cells=1500, noise=1.0, seed=1)
    table = _analyse(tracks)
    model = sy.model_layer_velocities(ds)
    both = table.merge(model, on=["layer", "time"], suffixes=("", "_model"))
    interior = both[(both["time"] > 0) & (both["time"] < 12.0)]
    z = (interior["velocity"] - interior["velocity_model"]) / interior["velocity_sem"]
    assert np.sqrt(np.mean(z**2)) < 2.0  # noise plus the spread of cells over each 50 um layer
    fields = sy.synthetic_piv(ds, spacing=25.0, noise=0.0, times=ds["time"].to_numpy()[::8])
    prof = pv.azimuthal_average(pv.strain_rates(fields), (fields.attrs["center_x"], fields.attrs["center_y"]), dr=50.0)
    model_rate = sy.model_profile(ds, "areal_rate", prof["radius_mean"].to_numpy(), prof["time"].to_numpy())
    rings = prof["radius"].to_numpy()[None, :]
    front = ds["R"].sel(time=prof["time"]).to_numpy()[:, None]
    inside = (rings > front + 75.0) & (rings < R_OUT - 75.0)
    scale = np.nanmax(np.abs(model_rate[inside]))
    assert np.nanmax(np.abs(prof["areal_rate"].to_numpy() - model_rate)[inside]) < 0.05 * scale


@pytest.mark.parametrize(
    "format, extra",
    [
        ("csv", []),
        ("trackmate-csv", []),
        ("trackmate-xml", []),
        ("trackpy", ["--pixel-size", "0.65", "--frame-interval", "0.5"]),
    ],
)
def test_synthetic_tracks_in_every_format_read_back_to_the_same_layers(tmp_path, format, extra):
    sim = tmp_path / "sim.nc"
    assert cli.main(["simulate", "-p", "treated-fiber", "--t-end", "4", "--out", str(sim), "--no-progress"]) == 0
    layers = {}
    for fmt in ("csv", format):
        suffix = ".xml" if fmt == "trackmate-xml" else ".csv"
        tracks = tmp_path / f"tracks-{fmt}{suffix}"
        pixel = ["--pixel-size", "0.65"] if fmt == "trackpy" else []
        assert (
            cli.main(
                [
                    "synth-tracks",
                    str(sim),
                    "--format",
                    fmt,
                    *pixel,
                    "--n-cells",
                    "300",
                    "--noise",
                    "0.5",
                    "--out",
                    str(tracks),
                ]
            )
            == 0
        )
        out = tmp_path / f"layers-{fmt}.csv"
        read_extra = extra if fmt == format else []
        assert (
            cli.main(
                ["tracks", str(tracks), *read_extra, "--center", "1700,1700", "--radius", "850", "--out", str(out)]
            )
            == 0
        )
        layers[fmt] = read_layer_table(out)
    np.testing.assert_allclose(layers[format]["velocity"], layers["csv"]["velocity"], rtol=1e-5, atol=1e-4)
    np.testing.assert_array_equal(layers[format]["n_cells"], layers["csv"]["n_cells"])
