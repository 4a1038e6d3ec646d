"""PIV readers on hand-made fixtures, strain rates of analytic fields, azimuthal averages, bad data."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import xarray as xr
from scipy.io import savemat

from woundflow.errors import DataFileError
from woundflow.experiments import piv as pv

DATA = Path(__file__).parent / "data" / "experiments"
# the fixtures' linear field (make_fixtures.py): U = 0.004 X + 0.002 Y, V = 0.006 X + 0.008 Y
D_XX, D_YY, D_XY = 0.004, 0.008, 0.004
PIXEL, DT = 2.0, 0.25


def _assert_linear_field(rates: xr.Dataset) -> None:
    valid = np.isfinite(rates["vx"].to_numpy())
    assert valid.sum() >= 11
    assert np.isfinite(rates["D_xx"].to_numpy()).sum() >= valid.sum() - 2  # masked neighbours only
    for name, value in (
        ("D_xx", D_XX),
        ("D_yy", D_YY),
        ("D_xy", D_XY),
        ("areal_rate", D_XX + D_YY),
        ("iso_rate", (D_XX + D_YY) / 2),
        ("ext_rate", np.hypot((D_XX - D_YY) / 2, D_XY)),
    ):
        values = rates[name].to_numpy()
        np.testing.assert_allclose(values[np.isfinite(values)], value, rtol=1e-6, err_msg=name)
    angle = np.degrees(0.5 * np.arctan2(2 * D_XY, D_XX - D_YY))
    values = rates["principal_angle"].to_numpy()
    np.testing.assert_allclose(values[np.isfinite(values)], angle, rtol=1e-6)
    np.testing.assert_allclose(rates["x"], [32, 64, 96, 128])
    np.testing.assert_allclose(rates["y"], [32, 64, 96])


@pytest.mark.parametrize(
    "name, kwargs",
    [
        ("pivlab_px_0001.txt", {"pixel_size": PIXEL, "frame_interval": DT}),
        ("pivlab_calibrated_0001.txt", {}),
        ("openpiv_field_A0000.txt", {"pixel_size": PIXEL, "frame_interval": DT}),
        ("openpiv_old_5col.txt", {"pixel_size": PIXEL, "frame_interval": DT}),
        ("piv_plain.csv", {}),
    ],
)
def test_every_text_format_gives_the_strain_rate_of_the_fixture(name, kwargs):
    rates = pv.strain_rates(pv.read_piv(DATA / name, **kwargs))
    _assert_linear_field(rates)


def test_invalid_pivlab_vectors_are_masked():
    piv = pv.read_piv(DATA / "pivlab_calibrated_0001.txt")
    assert int(np.isnan(piv["vx"].to_numpy()).sum()) == 1
    assert piv.sizes == {"time": 1, "y": 3, "x": 4}


def test_plain_csv_holds_several_frames():
    piv = pv.read_piv(DATA / "piv_plain.csv")
    np.testing.assert_allclose(piv["time"], [0.0, 0.5])


def _pivlab_grid():
    x_px, y_px = np.meshgrid([16.0, 32.0, 48.0, 64.0], [16.0, 32.0, 48.0])
    X, Y = x_px * PIXEL, y_px * PIXEL
    U, V = 0.004 * X + 0.002 * Y, 0.006 * X + 0.008 * Y
    return x_px, y_px, U * DT / PIXEL, V * DT / PIXEL


def test_pivlab_mat_single_frame_and_session_export(tmp_path):
    x, y, u, v = _pivlab_grid()
    savemat(
        tmp_path / "frame.mat",
        {
            "x": x,
            "y": y,
            "u": u,
            "v": v,
            "typevector": np.ones_like(u),
            "calxy": 1.0,
            "caluv": 1.0,
            "info": "units are px respectively px/frame",
        },
    )
    frames = pv.read_piv(tmp_path / "frame.mat", pixel_size=PIXEL, frame_interval=DT)
    _assert_linear_field(pv.strain_rates(frames))
    n = 3

    def cells(arrays):  # a MATLAB cell array (n x 1), as PIVlab's session export writes it
        out = np.empty((n, 1), dtype=object)
        for k, array in enumerate(arrays):
            out[k, 0] = array
        return out

    typevector = np.ones_like(u)
    typevector[1, 2] = 0
    savemat(
        tmp_path / "session.mat",
        {
            "x": cells([x] * n),
            "y": cells([y] * n),
            "u_original": cells([u * 0] * n),
            "v_original": cells([v * 0] * n),
            "u_filtered": cells([u * (k + 1) for k in range(n)]),
            "v_filtered": cells([v * (k + 1) for k in range(n)]),
            "typevector_filtered": cells([typevector] * n),
            "units": np.array([["px", "px/frame"]], dtype=object),
            "calxy": 1.0,
        },
    )
    piv = pv.read_piv(tmp_path / "session.mat", pixel_size=PIXEL, frame_interval=DT, t0=2.0)
    np.testing.assert_allclose(piv["time"], [2.0, 2.25, 2.5])
    rates = pv.strain_rates(piv)
    last = rates["D_xx"].to_numpy()[2]
    assert np.isfinite(last).sum() == 10  # the masked vector and its neighbour at the grid edge
    np.testing.assert_allclose(last[np.isfinite(last)], 3 * D_XX, rtol=1e-6)
    assert int(np.isnan(rates["vx"].to_numpy()).sum()) == n


def _field(u_func, spacing=10.0, half=400.0):
    axis = np.arange(-half, half + spacing / 2, spacing)
    X, Y = np.meshgrid(axis, axis)
    u, v = u_func(X, Y)
    return pv.piv_dataset([0.0], [(axis, axis, u, v)])


def test_azimuthal_averages_of_analytic_radial_and_rotating_flows():
    a, b, omega = 0.01, 2000.0, 0.05
    expansion = pv.strain_rates(_field(lambda X, Y: (a * X, a * Y)))
    prof = pv.azimuthal_average(expansion, (0.0, 0.0), dr=20.0)
    np.testing.assert_allclose(prof["areal_rate"], 2 * a, rtol=1e-9)
    np.testing.assert_allclose(prof["D_rr"], a, rtol=1e-9)
    np.testing.assert_allclose(prof["radial_extension"], 0.0, atol=1e-12)
    rotation = pv.strain_rates(_field(lambda X, Y: (-omega * Y, omega * X)))
    prof = pv.azimuthal_average(rotation, (0.0, 0.0), dr=20.0)
    np.testing.assert_allclose(prof["areal_rate"], 0.0, atol=1e-12)
    ring = prof["radius_mean"].to_numpy()
    np.testing.assert_allclose(prof["v_theta"], omega * ring, rtol=1e-9)
    np.testing.assert_allclose(rotation["vorticity"], 2 * omega, rtol=1e-9)
    np.testing.assert_allclose(rotation["ext_rate"], 0.0, atol=1e-12)

    def source(X, Y):  # v_r = b / r: area preserving, radial stretching (D_rr - D_thth)/2 = -b / r^2
        r2 = X**2 + Y**2
        with np.errstate(divide="ignore", invalid="ignore"):
            u, v = b * X / r2, b * Y / r2
        u[r2 < 100.0**2] = np.nan  # a "gap" of radius 100 um
        v[r2 < 100.0**2] = np.nan
        return u, v

    prof = pv.azimuthal_average(pv.strain_rates(_field(source)), (0.0, 0.0), dr=20.0)
    ring = prof["radius_mean"].to_numpy()[0]
    inner = (prof["radius"].to_numpy() > 140.0) & (prof["radius"].to_numpy() < 380.0)
    # second-order differences: error ~ (h / r)^2 relative, here below 1 % of b / r^2
    np.testing.assert_allclose(prof["areal_rate"].to_numpy()[0][inner], 0.0, atol=0.01 * b / 140.0**2)
    np.testing.assert_allclose(prof["radial_extension"].to_numpy()[0][inner], -b / ring[inner] ** 2, rtol=0.01)
    np.testing.assert_allclose(prof["radial_alignment"].to_numpy()[0][inner], -1.0, atol=1e-6)
    axis = np.arange(-400.0, 405.0, 10.0)
    rho = np.hypot(*np.meshgrid(axis, axis)).ravel()
    edges = np.arange(0.0, rho.max() + 20.0, 20.0)
    exact = np.array(
        [
            np.mean(b / rho[(rho >= lo) & (rho < lo + 20.0) & (rho >= 100.0)]) if lo >= 100.0 else np.nan
            for lo in edges[:-1]
        ]
    )
    np.testing.assert_allclose(prof["v_r"].to_numpy()[0][inner], exact[inner], rtol=1e-12)


def test_bad_piv_data_is_a_clear_error(tmp_path):
    with pytest.raises(DataFileError, match="positions are in pixels; pass the pixel size"):
        pv.read_piv(DATA / "pivlab_px_0001.txt", frame_interval=DT)
    with pytest.raises(DataFileError, match="units disagree"):
        pv.read_piv(DATA / "pivlab_calibrated_0001.txt", pixel_size=PIXEL)
    with pytest.raises(DataFileError, match="OpenPIV text files carry no units"):
        pv.read_piv(DATA / "openpiv_field_A0000.txt")
    with pytest.raises(DataFileError, match="--frame-interval"):
        pv.read_piv([DATA / "pivlab_calibrated_0001.txt"] * 2)
    bad = tmp_path / "bad.csv"
    bad.write_text("x,y,u\n0,0,1\n")
    with pytest.raises(DataFileError, match=r"bad.csv: missing column\(s\) v"):
        pv.read_piv(bad, "csv")
    bad.write_text("x,y,u,v\n0,0,1,1\n10,0,1,1\n13,0,1,1\n")
    with pytest.raises(DataFileError, match="regular grid"):
        pv.read_piv(bad, "csv")
    rates = pv.strain_rates(pv.read_piv(DATA / "piv_plain.csv"))
    with pytest.raises(DataFileError, match="outside the image"):
        pv.azimuthal_average(rates, (1000.0, 50.0))


def test_piv_command_writes_rates_profiles_and_figures(tmp_path):
    from woundflow import cli

    out = tmp_path / "out"
    code = cli.main(
        [
            "piv",
            str(DATA / "pivlab_px_0001.txt"),
            str(DATA / "pivlab_px_0001.txt"),
            "--pixel-size",
            "2",
            "--frame-interval",
            "0.25",
            "--center",
            "80,64",
            "--dr",
            "40",
            "--out",
            str(out),
            "--plot",
        ]
    )
    assert code == 0
    with xr.open_dataset(out / "strain_rates.nc", engine="h5netcdf") as rates:
        np.testing.assert_allclose(rates["D_xy"], D_XY, rtol=1e-6)
        np.testing.assert_allclose(rates["time"], [0.0, 0.25])
    assert (out / "azimuthal.csv").stat().st_size > 0
    assert len(list(out.glob("fig2_*.png"))) == 2
    assert cli.main(["piv", str(DATA / "openpiv_field_A0000.txt"), "--out", str(out)]) == 2
