"""Gap border metrics on digitized disks and ellipses, mask stacks on disk, bad masks."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
import tifffile

from woundflow.errors import DataFileError, ParameterError
from woundflow.experiments.border import border_metrics, mask_perimeter, read_mask_stack

ROWS, COLS = np.mgrid[0:300, 0:320]


def _disk(radius: float, cx: float = 160.3, cy: float = 149.6) -> np.ndarray:
    return (COLS - cx) ** 2 + (ROWS - cy) ** 2 <= radius**2


@pytest.mark.parametrize("radius", [8.0, 20.0, 60.0, 130.0])
def test_perimeter_of_digitized_disks(radius):
    np.testing.assert_allclose(mask_perimeter(_disk(radius)), 2 * np.pi * radius, rtol=0.006)


def test_circularity_of_an_ellipse():
    a, b = 120.0, 60.0
    mask = ((COLS - 160) / a) ** 2 + ((ROWS - 150) / b) ** 2 <= 1
    h = ((a - b) / (a + b)) ** 2
    perimeter = np.pi * (a + b) * (1 + 3 * h / (10 + np.sqrt(4 - 3 * h)))  # Ramanujan
    table = border_metrics(mask, pixel_size=1.0, frame_interval=1.0)
    np.testing.assert_allclose(table["perimeter"], perimeter, rtol=0.007)
    # the perimeter is 0.4-0.6 % long on digitized shapes, so circularity is ~1 % low
    np.testing.assert_allclose(table["circularity"], 4 * np.pi * np.pi * a * b / perimeter**2, rtol=0.015)


def test_shrinking_disk_radius_area_center_and_closure():
    radii = 100.0 - 10.0 * np.arange(11)  # the last frame is empty
    stack = np.stack([_disk(r) if r > 0 else np.zeros_like(ROWS, dtype=bool) for r in radii])
    stack[:, 5:9, 5:9] = True  # debris away from the gap: not the largest region
    with pytest.warns(UserWarning, match="gap is lost in frame 10"):
        table = border_metrics(stack, pixel_size=2.0, frame_interval=0.5, t0=1.0)
    np.testing.assert_allclose(table["time"], 1.0 + 0.5 * np.arange(11))
    np.testing.assert_allclose(table["equivalent_radius"][:-2], 2.0 * radii[:-2], rtol=0.01)
    # the debris is never taken for the gap: once the gap is gone its area is 0
    np.testing.assert_allclose(table["area"], [4.0 * _disk(r).sum() if r > 0 else 0.0 for r in radii])
    np.testing.assert_allclose(table["circularity"][:-2], 1.0, atol=0.02)
    np.testing.assert_allclose(table["center_x"][:-2], 2 * 160.3, atol=1.0)
    np.testing.assert_allclose(table["center_y"][:-2], 2 * 149.6, atol=1.0)
    assert table.attrs["closure_time"] == pytest.approx(6.0)
    assert table["closed"].tolist() == [False] * 10 + [True]


def test_mask_stacks_on_disk_and_the_border_command(tmp_path):
    radii = [80, 60, 40]
    path = tmp_path / "masks.tif"
    tifffile.imwrite(path, np.stack([_disk(r) for r in radii]).astype(np.uint8) * 255, photometric="minisblack")
    masks = read_mask_stack(path)
    assert masks.shape == (3, 300, 320) and masks.dtype == bool
    from woundflow import cli

    out = tmp_path / "border.csv"
    assert (
        cli.main(
            [
                "border",
                str(path),
                "--pixel-size",
                "0.5",
                "--frame-interval",
                "0.25",
                "--out",
                str(out),
                "--plot",
                str(tmp_path / "border.png"),
            ]
        )
        == 0
    )
    table = pd.read_csv(out)
    np.testing.assert_allclose(table["equivalent_radius"], 0.5 * np.array(radii), rtol=0.01)
    np.testing.assert_allclose(table["time"], [0.0, 0.25, 0.5])
    assert (tmp_path / "border.png").stat().st_size > 0


def test_bad_masks_are_clear_errors(tmp_path):
    grey = tmp_path / "grey.tif"
    tifffile.imwrite(grey, (np.arange(300 * 320).reshape(300, 320) % 7).astype(np.uint8))
    with pytest.raises(DataFileError, match="not a binary mask"):
        read_mask_stack(grey)
    deep = tmp_path / "deep.tif"
    tifffile.imwrite(deep, np.zeros((2, 2, 5, 6), dtype=np.uint8))
    with pytest.raises(DataFileError, match="stack of 2-D masks"):
        read_mask_stack(deep)
    text = tmp_path / "text.tif"
    text.write_text("not an image")
    with pytest.raises(DataFileError, match="not a readable TIFF"):
        read_mask_stack(text)
    with pytest.raises(DataFileError, match="no such file"):
        read_mask_stack(tmp_path / "missing.tif")
    with pytest.raises(DataFileError, match="inverted"):
        border_metrics(np.zeros((2, 10, 10), dtype=bool), 1.0, 1.0)
    with pytest.raises(ParameterError, match="pixel_size"):
        border_metrics(_disk(30), 0.0, 1.0)
    with pytest.warns(UserWarning, match="touches the image edge"):
        border_metrics(_disk(200), 1.0, 1.0)


def test_a_gap_smaller_than_a_speck_of_debris_is_still_followed():
    radii = [40.0, 20.0, 8.0, 3.0, 1.5]
    stack = np.stack([_disk(r) for r in radii])
    stack[:, 20:32, 20:32] = True  # a 12 x 12 px speck: larger than the gap in the last frames
    table = border_metrics(stack, pixel_size=1.0, frame_interval=1.0)
    np.testing.assert_allclose(table["center_x"], 160.3, atol=1.0)  # the centre does not jump to the speck
    np.testing.assert_allclose(table["center_y"], 149.6, atol=1.0)
    np.testing.assert_allclose(table["area"], [_disk(r).sum() for r in radii])
    assert (table["circularity"] <= 1.0).all() and (table["circularity"] > 0.8).all()


@pytest.mark.parametrize("radius", [0.8, 1.2, 1.6, 2.5, 4.0, 7.0])
def test_circularity_never_exceeds_one_even_for_a_few_pixels(radius):
    from woundflow.experiments.border import mask_circularity

    value = mask_circularity(_disk(radius))
    assert 0.5 < value <= 1.0


def test_messages_number_frames_as_the_table_does():
    stack = np.stack([_disk(200), _disk(200), _disk(50)])
    with pytest.warns(UserWarning, match=r"frame\(s\) \[0, 1\]"):
        table = border_metrics(stack, 1.0, 1.0)
    assert table["frame"].tolist() == [0, 1, 2]
