"""Tracks -> layers: readers of every format on hand-made fixtures, the layer analysis, bad data."""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from woundflow.errors import DataFileError, ParameterError
from woundflow.experiments import tracks as tr
from woundflow.io.layers import read_layer_table, validate_layer_table

DATA = Path(__file__).parent / "data" / "experiments"
CENTER = (100.0, 100.0)
DT = 1.0 / 6.0
# fixture cells (make_fixtures.py): r0, angle (deg), inward speed (um/h)
CELLS = [(55.0, 0.0, 6.0), (60.0, 90.0, 4.0), (75.0, 180.0, 2.0), (80.0, 270.0, 1.0)]


def _layers(spots: pd.DataFrame, **kw) -> pd.DataFrame:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", tr.PartialDataWarning)
        return tr.tracks_to_layers(spots, CENTER, 50.0, n_layers=2, layer_width=20.0, min_cells=1, **kw)


def _expected(times: np.ndarray) -> dict[int, tuple[np.ndarray, np.ndarray]]:
    """Layer velocity and mean radius of the four straight-moving fixture cells."""
    out = {}
    for layer, cells in ((1, CELLS[:2]), (2, CELLS[2:])):
        speed = np.mean([c[2] for c in cells])
        radius = np.mean([[c[0] - c[2] * t for c in cells] for t in times], axis=1)
        out[layer] = (np.full(times.size, speed), radius)
    return out


@pytest.mark.parametrize(
    "name, kwargs",
    [
        ("trackmate_spots_v7.csv", {}),
        ("trackmate_spots_v7.csv", {"frame_interval": DT}),
        ("trackmate_spots_v6_pixels.csv", {"pixel_size": 0.5, "frame_interval": DT}),
        ("trackmate_tracks_export.xml", {}),
        ("trackpy_linked.csv", {"pixel_size": 0.5, "frame_interval": DT}),
        ("tracks_plain.csv", {}),
    ],
)
def test_every_format_gives_the_layer_velocities_of_the_fixture(name, kwargs):
    spots = tr.read_tracks(DATA / name, **kwargs)
    assert spots["track_id"].nunique() == 4
    np.testing.assert_allclose(np.sort(spots["t"].unique()), np.arange(4) * DT, rtol=1e-6)
    table = _layers(spots)
    validate_layer_table(table)
    expected = _expected(np.arange(4) * DT)
    for layer, (velocity, radius) in expected.items():
        rows = table[table["layer"] == layer]
        np.testing.assert_allclose(rows["velocity"], velocity, rtol=1e-5)
        np.testing.assert_allclose(rows["radius"], radius, rtol=1e-6)
        assert (rows["n_cells"] == 2).all()
        np.testing.assert_allclose(rows["deviation_angle"], 0.0, atol=1e-3)


def test_trackmate_model_xml_follows_divisions_and_filters_tracks():
    spots = tr.read_tracks(DATA / "trackmate_model.xml")
    assert sorted(spots["track_id"].unique()) == [0, 1, 2, 3]  # track 4 is not in FilteredTracks
    lineage = spots[spots["track_id"] == 0]
    assert lineage["segment"].nunique() == 3  # mother + two daughters
    assert spots.attrs["extent"] == (0.0, 200.0, 0.0, 200.0)
    table = _layers(spots)
    first = table[table["layer"] == 1].set_index("time")
    # frames 0, 1: mother (6 um/h) and cell 2 (4 um/h); frames 2, 3: daughters (6, 8) and cell 2
    np.testing.assert_allclose(first["velocity"].to_numpy(), [5.0, 5.0, 6.0, 6.0], rtol=1e-5)
    np.testing.assert_array_equal(first["n_cells"].to_numpy(), [2, 2, 3, 3])


def test_center_outside_the_image_is_an_error():
    spots = tr.read_tracks(DATA / "trackmate_model.xml")
    with pytest.raises(DataFileError, match="outside the image"):
        tr.tracks_to_layers(spots, (300.0, 100.0), 50.0, n_layers=2, layer_width=20.0, min_cells=1)


def test_units_that_disagree_are_errors():
    with pytest.raises(DataFileError, match="units disagree.*frame interval"):
        tr.read_tracks(DATA / "trackmate_spots_v7.csv", frame_interval=0.5)
    with pytest.raises(DataFileError, match="units disagree.*pixel size"):
        tr.read_tracks(DATA / "trackmate_spots_v7.csv", pixel_size=0.5)
    with pytest.raises(DataFileError, match="units disagree"):
        tr.read_tracks(DATA / "trackmate_tracks_export.xml", frame_interval=1.0)
    with pytest.raises(DataFileError, match="--pixel-size"):
        tr.read_tracks(DATA / "trackpy_linked.csv", frame_interval=DT)


def test_central_difference_and_window_on_a_quadratic_track():
    t = np.arange(11) * 0.5
    x = 3.0 * t**2 + 2.0 * t
    spots = tr.validate_tracks(pd.DataFrame({"track_id": 1, "t": t, "x": x, "y": 0.0 * t}))
    v3 = tr.track_velocities(spots, window=3)["vx"].to_numpy()
    v5 = tr.track_velocities(spots, window=5)["vx"].to_numpy()
    exact = 6.0 * t + 2.0
    # local parabolas are exact for a parabola, at the ends too (shifted windows)
    np.testing.assert_allclose(v3, exact, rtol=1e-10)
    np.testing.assert_allclose(v5, exact, rtol=1e-10)
    np.testing.assert_allclose(v3[0], (-3 * x[0] + 4 * x[1] - x[2]) / (2 * 0.5), rtol=1e-12)
    cubic = tr.track_velocities(spots.assign(x=t**3), window=3)["vx"].to_numpy()
    np.testing.assert_allclose(cubic[1:-1], (t[2:] ** 3 - t[:-2] ** 3) / 1.0, rtol=1e-12)  # central difference
    rng = np.random.default_rng(0)
    noisy = tr.track_velocities(spots.assign(x=rng.normal(size=(4000, t.size)).ravel()[: t.size]), window=5)
    assert np.isfinite(noisy["vx"]).all()
    two = tr.validate_tracks(pd.DataFrame({"track_id": 2, "t": [0.0, 0.5], "x": [1.0, 2.0], "y": 0.0}))
    np.testing.assert_allclose(tr.track_velocities(two)["vx"], 2.0)
    one = tr.validate_tracks(pd.DataFrame({"track_id": 3, "t": [0.0], "x": [1.0], "y": 0.0}))
    assert np.isnan(tr.track_velocities(one)["vx"]).all()
    with pytest.raises(ParameterError, match="odd"):
        tr.track_velocities(spots, window=4)


def test_gaps_inside_tracks_are_bridged_or_split():
    t = np.array([0, 1, 2, 4, 5, 9, 10], dtype=float)  # a 1-frame gap, then a 3-frame gap
    spots = tr.validate_tracks(pd.DataFrame({"track_id": 7, "t": t, "x": 2.0 * t, "y": 0.0 * t}), max_gap=2)
    assert spots["segment"].nunique() == 2
    assert spots.attrs["n_long_gaps"] == 1
    np.testing.assert_allclose(tr.track_velocities(spots)["vx"], 2.0)
    spots = spots.assign(x=spots["x"] + 155.0, y=100.0)
    with pytest.warns(tr.PartialDataWarning, match="1 gap.s. of more than 2 missing frames"):
        table = tr.tracks_to_layers(spots, CENTER, 50.0, n_layers=1, layer_width=20.0, min_cells=1)
    np.testing.assert_allclose(table["velocity"], -2.0)  # moving outward
    np.testing.assert_allclose(table["deviation_angle"], 180.0)


def test_partial_data_is_reported_not_averaged():
    spots = tr.read_tracks(DATA / "tracks_plain.csv")
    shorter = spots[~((spots["track_id"] == "cell3") & (spots["frame"] == 3))]  # layer 2 loses a cell at t = 0.5 h
    with warnings.catch_warnings(record=True) as record:
        warnings.simplefilter("always", tr.PartialDataWarning)
        table = tr.tracks_to_layers(shorter, CENTER, 50.0, n_layers=3, layer_width=20.0, min_cells=2)
    messages = [str(w.message) for w in record if issubclass(w.category, tr.PartialDataWarning)]
    assert any("layer 2: 1 of 4 time(s) have fewer than 2 cells (t = 0.5 h): left out" in m for m in messages)
    assert any("layer 3: no track starts in it (empty layer)" in m for m in messages)
    assert len(table.attrs["report"]) == len(messages) == 2
    second = table[table["layer"] == 2]
    np.testing.assert_allclose(second["time"], np.arange(3) * DT)  # the thin time is left out, not averaged
    np.testing.assert_allclose(second["velocity"], 1.5, rtol=1e-5)  # fixture positions are rounded to 1e-6 um
    with pytest.raises(DataFileError, match="every .layer, time. has fewer than 3 cells"):
        tr.tracks_to_layers(spots, CENTER, 50.0, n_layers=2, layer_width=20.0, min_cells=3)


def test_late_tracks_and_tracks_in_the_gap_are_reported():
    t = np.arange(4) * 0.5
    frames = [
        pd.DataFrame({"track_id": k, "t": t, "x": 100.0 + r0 - t, "y": 100.0}) for k, r0 in enumerate((55, 58, 61))
    ]
    late = pd.DataFrame({"track_id": 9, "t": t[1:], "x": 157.0 - t[1:], "y": 100.0})
    inside = pd.DataFrame({"track_id": 10, "t": t, "x": 120.0, "y": 100.0})
    spots = pd.concat(frames + [late, inside], ignore_index=True)
    with pytest.warns(tr.PartialDataWarning) as record:
        table = tr.tracks_to_layers(spots, CENTER, 50.0, n_layers=1, layer_width=20.0, min_cells=3)
    messages = " | ".join(str(w.message) for w in record)
    assert "1 of 5 tracks start more than 0 frame(s)" in messages
    assert "1 of 5 tracks start inside the gap" in messages
    np.testing.assert_allclose(table["velocity"], 1.0)
    assert (table["n_cells"] == 3).all()


def test_bad_files_name_the_file_row_and_column(tmp_path):
    bad = tmp_path / "bad.csv"
    bad.write_text("track_id,t,x\n1,0,5\n")
    with pytest.raises(DataFileError, match=r"bad.csv: missing column\(s\) y"):
        tr.read_tracks(bad)
    bad.write_text("track_id,t,x,y\n1,0,5,1\n1,0.5,nan,1\n")
    with pytest.raises(DataFileError, match=r"bad.csv: row 2, column 'x'"):
        tr.read_tracks(bad)
    bad.write_text("track_id,t,x,y\n1,0,5,1\n1,0,6,1\n")
    with pytest.raises(DataFileError, match="more than one spot in frame"):
        tr.read_tracks(bad)
    lines = (DATA / "trackmate_spots_v7.csv").read_text().splitlines()
    lines[6] = lines[6].replace(",100.000000,", ",,", 1)  # file line 7: a spot without POSITION_Y
    broken = tmp_path / "broken_spots.csv"
    broken.write_text("\n".join(lines) + "\n")
    with pytest.raises(DataFileError, match=r"broken_spots.csv: line 7, column 'POSITION_Y'"):
        tr.read_tracks(broken)
    tm = tmp_path / "edges.csv"
    tm.write_text("LABEL,ID,SPOT_SOURCE_ID,SPOT_TARGET_ID,POSITION_X\nE0,0,1,2,3\n")
    with pytest.raises(DataFileError, match="TRACK_ID.*'Spots' table"):
        tr.read_tracks(tm, "trackmate")
    with pytest.raises(DataFileError, match="no such file"):
        tr.read_tracks(tmp_path / "missing.csv")
    odd = tmp_path / "odd.csv"
    odd.write_text("a,b\n1,2\n")
    with pytest.raises(DataFileError, match="--format"):
        tr.read_tracks(odd)


def test_gap_geometry_from_a_mask():
    rows, cols = np.mgrid[0:200, 0:300]
    mask = (cols - 170.0) ** 2 + (rows - 90.0) ** 2 <= 40.0**2
    center, radius = tr.gap_from_mask(mask, pixel_size=0.5)
    np.testing.assert_allclose(center, (85.0, 45.0), atol=1e-9)
    np.testing.assert_allclose(radius, 20.0, rtol=0.01)


def test_tracks_command_writes_a_table_that_fit_reads(tmp_path):
    import tifffile

    from woundflow import cli

    out = tmp_path / "layers.csv"
    code = cli.main(
        [
            "tracks",
            str(DATA / "trackmate_spots_v7.csv"),
            "--center",
            "100,100",
            "--radius",
            "50",
            "--n-layers",
            "2",
            "--layer-width",
            "20",
            "--min-cells",
            "1",
            "--condition",
            "control",
            "--out",
            str(out),
            "--plot",
            str(tmp_path / "layers.png"),
        ]
    )
    assert code == 0
    table = read_layer_table(out)
    np.testing.assert_allclose(table.loc[table["layer"] == 1, "velocity"], 5.0, rtol=1e-5)
    assert (table["condition"] == "control").all()
    assert (tmp_path / "layers.png").stat().st_size > 0
    rows, cols = np.mgrid[0:400, 0:400]  # 0.5 um pixels: gap of radius 50 um at (100, 100) um
    tifffile.imwrite(tmp_path / "first.tif", (((cols - 200) ** 2 + (rows - 200) ** 2) <= 100**2).astype(np.uint8) * 255)
    code = cli.main(
        [
            "tracks",
            str(DATA / "trackmate_model.xml"),
            "--mask",
            str(tmp_path / "first.tif"),
            "--n-layers",
            "2",
            "--layer-width",
            "20",
            "--min-cells",
            "1",
            "--out",
            str(out),
        ]
    )
    assert code == 0  # the mask's pixel size comes from the XML's ImageData (0.5 um)
    np.testing.assert_allclose(read_layer_table(out).query("layer == 1")["velocity"], [5.0, 5.0, 6.0, 6.0], rtol=1e-3)
    # a calibrated CSV gives no pixel size for the mask; --pixel-size would rescale the positions
    assert (
        cli.main(["tracks", str(DATA / "tracks_plain.csv"), "--mask", str(tmp_path / "first.tif"), "--out", str(out)])
        == 2
    )
    assert (
        cli.main(
            [
                "tracks",
                str(DATA / "trackmate_spots_v7.csv"),
                "--mask",
                str(tmp_path / "first.tif"),
                "--pixel-size",
                "0.5",
                "--out",
                str(out),
            ]
        )
        == 2
    )
    assert cli.main(["tracks", str(DATA / "tracks_plain.csv"), "--out", str(out)]) == 2
