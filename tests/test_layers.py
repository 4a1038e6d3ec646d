"""Layers and decay distances on hand-built fields with known answers."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import woundflow as wf
from woundflow.analysis.layers import decay_distances, fraction_label, layers
from woundflow.errors import DataFileError, ParameterError
from woundflow.fields import build_dataset
from woundflow.io.layers import validate_layer_table

R0, R_OUT = 850.0, 1700.0
PARAMS = wf.preset("reference")  # r0 = 850, r_out = 1700


def gap_radius(t):
    return R0 - 10.0 * t


def affine_radius(t, X):
    """Current radius: the annulus [r0, r_out] mapped affinely onto [R(t), r_out]."""
    R = gap_radius(t)
    return R + (X - R0) * (R_OUT - R) / (R_OUT - R0)


def inward_speed(t, r, length, normalized=True):
    """U(t) exp(-(r - R)/L), optionally shifted and scaled so that it vanishes at r_out."""
    R = gap_radius(t)
    U = 20.0 + 2.0 * t
    e = np.exp(-(r - R) / length)
    if not normalized:
        return U * e
    e_out = np.exp(-(R_OUT - R) / length)
    return U * (e - e_out) / (1.0 - e_out)


def exponential_dataset(length=120.0, nx=401, times=(0.0, 1.0, 4.0, 9.0), normalized=True):
    time = np.asarray(times, dtype=float)
    X = np.linspace(R0, R_OUT, nx)
    r = affine_radius(time[:, None], X[None, :])
    v = -inward_speed(time[:, None], r, length, normalized)
    ones = np.ones_like(r)
    return build_dataset(time, X, r, v, ones, ones, PARAMS, {"solver": "hand-built"})


def area_weighted_mean_radius(a, b, n=20001):
    x = np.linspace(a, b, n)
    return np.trapezoid(x * x, x) / np.trapezoid(x, x)


def test_layer_table_follows_model_points_of_hand_built_field():
    length = 120.0
    ds = exponential_dataset(length)
    table = layers(ds)
    validate_layer_table(table)  # the same kind of table as measured layers
    assert list(table.columns[:4]) == ["layer", "time", "radius", "velocity"]
    assert sorted(table["layer"].unique()) == list(range(1, 11))
    assert len(table) == 10 * ds.sizes["time"]
    for i in (1, 5, 10):
        X_i = area_weighted_mean_radius(R0 + (i - 1) * 50.0, R0 + i * 50.0)
        rows = table[table["layer"] == i]
        np.testing.assert_allclose(rows["initial_radius"], X_i, rtol=1e-9)
        t = rows["time"].to_numpy()
        expected_r = affine_radius(t, X_i)
        np.testing.assert_allclose(rows["radius"], expected_r, rtol=1e-10)
        np.testing.assert_allclose(rows["velocity"], inward_speed(t, expected_r, length), rtol=1e-7)


def test_front_layer_is_slower_than_border_and_layers_slow_outward():
    table = layers(exponential_dataset(80.0))
    wide = table.pivot(index="time", columns="layer", values="velocity")
    assert np.all(np.diff(wide.to_numpy(), axis=1) < 0)
    border = -exponential_dataset(80.0)["v"].isel(X=0).to_numpy()
    assert np.all(wide[1].to_numpy() < border)


def test_subflows_are_sampled_inward_and_sum_to_velocity():
    ds = exponential_dataset(100.0)
    # Replace the derived sub-flows by known fields (outward positive, like v).
    ds = ds.assign(v_g=0.3 * ds["v"], v_e=0.5 * ds["v"], v_D=0.2 * ds["v"] + ds["r"] * 0.0)
    table = layers(ds)
    np.testing.assert_allclose(table["v_g"], 0.3 * table["velocity"], rtol=1e-9)
    np.testing.assert_allclose(table["v_e"], 0.5 * table["velocity"], rtol=1e-9)
    np.testing.assert_allclose(table["v_D"], 0.2 * table["velocity"], rtol=1e-9)


def test_derived_subflows_sum_to_velocity_within_discretization_error():
    table = layers(exponential_dataset(100.0, nx=801))
    total = table["v_g"] + table["v_e"] + table["v_D"]
    np.testing.assert_allclose(total, table["velocity"], atol=1e-3 * table["velocity"].abs().max())


def test_band_average_is_the_area_weighted_band_mean_of_a_hand_built_field():
    # average="band": the mean over the band of initial radii weighted by X dX (what the 2D layers and the
    # tracked cells of a band are), here against a fine trapezoid rule of the exact field.
    length = 60.0
    ds = exponential_dataset(length, nx=801)
    band, point = layers(ds, average="band"), layers(ds)
    assert list(band.columns) == list(point.columns)
    np.testing.assert_array_equal(band["initial_radius"], point["initial_radius"])  # = the band's mean X
    for i in (1, 4, 10):
        X = np.linspace(R0 + (i - 1) * 50.0, R0 + i * 50.0, 20001)
        rows = band[band["layer"] == i]
        for t, velocity, radius in zip(rows["time"], rows["velocity"], rows["radius"], strict=True):
            r = affine_radius(t, X)
            mean = np.trapezoid(X * inward_speed(t, r, length), X) / np.trapezoid(X, X)
            assert velocity == pytest.approx(mean, rel=1e-6)
            assert radius == pytest.approx(np.trapezoid(X * r, X) / np.trapezoid(X, X), rel=1e-10)
    # the velocity is convex in X, so the band mean exceeds the value at the mean radius (by 2.9 to 3.6 % here)
    front = band["layer"] == 1
    assert np.all(band["velocity"][front].to_numpy() > point["velocity"][front].to_numpy() * 1.02)
    total = band["v_g"] + band["v_e"] + band["v_D"]
    np.testing.assert_allclose(total, band["velocity"], atol=1e-3 * band["velocity"].abs().max())
    with pytest.raises(ParameterError, match="average must be"):
        layers(ds, average="mean")


def test_layers_options_and_errors():
    ds = exponential_dataset(100.0)
    table = layers(ds, n_layers=4, thickness=100.0, condition="control")
    assert set(table["condition"]) == {"control"}
    assert table["layer"].max() == 4
    with pytest.raises(ParameterError, match="beyond the outer boundary"):
        layers(ds, n_layers=20, thickness=50.0)
    with pytest.raises(ParameterError, match="lacks variable"):
        layers(ds.drop_vars("v"))
    # Without sub-flows (a prescribed kinematic field) the table has just the kinematics.
    bare = layers(ds.drop_vars(["v_g", "v_e", "v_D"]))
    assert not {"v_g", "v_e", "v_D"} & set(bare.columns)
    np.testing.assert_array_equal(bare["velocity"], layers(ds)["velocity"])


def test_lazy_exports():
    assert wf.layers is layers
    assert wf.decay_distances is decay_distances


@pytest.mark.parametrize("normalized", [True, False])
def test_decay_distances_of_continuous_exponential_field(normalized):
    length = 120.0
    ds = exponential_dataset(length, normalized=normalized)
    out = decay_distances(ds)
    assert list(out["fraction_label"].unique()) == ["1/2", "1/3", "1/4"]
    R = gap_radius(out["time"].to_numpy())
    f = out["fraction"].to_numpy()
    if normalized:
        e_out = np.exp(-(R_OUT - R) / length)
        expected = -length * np.log(f * (1 - e_out) + e_out)
    else:
        expected = length * np.log(1 / f)
    np.testing.assert_allclose(out["distance"], expected, rtol=1e-5)
    np.testing.assert_allclose(out["border_radius"], R, rtol=1e-12)


def test_decay_distances_scale_with_decay_length():
    short = decay_distances(exponential_dataset(60.0, normalized=False))
    long = decay_distances(exponential_dataset(180.0, normalized=False))
    np.testing.assert_allclose(long["distance"] / short["distance"], 3.0, rtol=1e-4)


def table_from_profile(speed_of_distance, n_layers=10, width=50.0, times=(0.0, 2.0, 5.0)):
    rows = []
    for t in times:
        front = 900.0 - 5.0 * t
        for i in range(1, n_layers + 1):
            d = (i - 1) * width * (1.0 + 0.01 * t)  # uneven in time: layers compress
            rows.append({"layer": i, "time": t, "radius": front + d, "velocity": (1 + 0.1 * t) * speed_of_distance(d)})
    return pd.DataFrame(rows)


def test_decay_distances_between_layers_exact_for_matching_interpolation():
    length = 90.0
    exp_table = table_from_profile(lambda d: 25.0 * np.exp(-d / length))
    out = decay_distances(exp_table, interpolation="log")
    np.testing.assert_allclose(out["distance"], length * np.log(1 / out["fraction"]), rtol=1e-12)
    # linear interpolation of an exponential overestimates the distance (convexity)
    linear = decay_distances(exp_table, interpolation="linear")
    assert np.all(linear["distance"] > out["distance"])

    reach = 400.0
    lin_table = table_from_profile(lambda d: 25.0 * (1 - d / reach))
    out = decay_distances(lin_table, fractions=[0.5, 0.2])
    np.testing.assert_allclose(out["distance"], (1 - out["fraction"]) * reach, rtol=1e-12)


def test_decay_distances_table_of_simulation_matches_continuous_field():
    length = 100.0
    ds = exponential_dataset(length, normalized=False)
    fine = layers(ds, n_layers=100, thickness=5.0)
    from_layers = decay_distances(fine, interpolation="log")
    continuous = decay_distances(ds)
    np.testing.assert_allclose(from_layers["distance"], continuous["distance"], rtol=1e-4)
    coarse = decay_distances(layers(ds), interpolation="linear")
    assert np.all(np.abs(coarse["distance"] / continuous["distance"] - 1) < 0.15)


def test_decay_distances_per_condition_and_nan_when_not_reached():
    a = table_from_profile(lambda d: 25.0 * np.exp(-d / 50.0)).assign(condition="control")
    b = table_from_profile(lambda d: 25.0 * np.exp(-d / 150.0)).assign(condition="treated")
    out = decay_distances(pd.concat([a, b]), interpolation="log")
    assert list(out["condition"].unique()) == ["control", "treated"]
    ratio = (
        out[out.condition == "treated"]["distance"].to_numpy() / out[out.condition == "control"]["distance"].to_numpy()
    )
    np.testing.assert_allclose(ratio, 3.0, rtol=1e-12)
    flat = table_from_profile(lambda d: 25.0 - 0.001 * d)
    assert decay_distances(flat)["distance"].isna().all()


def test_decay_distances_errors():
    table = table_from_profile(lambda d: 25.0 * np.exp(-d / 50.0))
    with pytest.raises(DataFileError, match="radius"):
        decay_distances(table.drop(columns="radius"))
    with pytest.raises(ParameterError, match="fractions"):
        decay_distances(table, fractions=[1.5])
    with pytest.raises(ParameterError, match="interpolation"):
        decay_distances(table, interpolation="cubic")
    with pytest.raises(ParameterError, match="layer table"):
        decay_distances(np.zeros(3))
    with pytest.raises(DataFileError, match="column 'velocity'"):
        decay_distances(table.assign(velocity=np.nan))


def test_fraction_label():
    assert [fraction_label(f) for f in (0.5, 1 / 3, 0.25, 0.2)] == ["1/2", "1/3", "1/4", "1/5"]


@settings(max_examples=25, deadline=None)
@given(length=st.floats(30.0, 400.0), fraction=st.floats(0.05, 0.95))
def test_decay_distance_is_length_times_log_inverse_fraction(length, fraction):
    ds = exponential_dataset(length, normalized=False, times=(0.0, 5.0))
    out = decay_distances(ds, fractions=[fraction])
    expected = length * np.log(1.0 / fraction)
    reachable = expected < (R_OUT - gap_radius(out["time"].to_numpy()))
    np.testing.assert_allclose(out["distance"][reachable], expected, rtol=1e-4)
    assert out["distance"][~reachable].isna().all()
    table = layers(ds, n_layers=17, thickness=50.0)
    from_layers = decay_distances(table, fractions=[fraction], interpolation="log")
    within = expected < table.groupby("time")["radius"].agg(lambda r: r.max() - r.min()).to_numpy()
    np.testing.assert_allclose(from_layers["distance"][within], expected, rtol=1e-6)
    assert from_layers["distance"][~within].isna().all()


def test_layer_velocity_is_rate_of_layer_radius_in_a_simulation():
    """Second method: the inward velocity equals -d(radius)/dt of the tracked model point."""
    ds = wf.simulate(wf.preset("control-fiber"), t_end=48.0, dt_output=0.1)
    table = layers(ds)
    for layer in (1, 5, 10):
        rows = table[table["layer"] == layer]
        t, radius, speed = (rows[c].to_numpy() for c in ("time", "radius", "velocity"))
        rate = -np.gradient(radius, t, edge_order=2)
        # central differences with dt = 0.1 h: error ~ dt^2 |r'''| / 6
        np.testing.assert_allclose(rate[1:-1], speed[1:-1], atol=1e-3 * np.abs(speed).max())
    np.testing.assert_allclose(table[table.layer == 1]["radius"].iloc[0], layer_points_first(), rtol=1e-12)


def layer_points_first():
    return wf.layer_model_points(R0)[0]
