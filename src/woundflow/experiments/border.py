"""Gap border dynamics from a stack of binary gap masks (paper `Fig1S` b).

Per frame of a TIFF stack (nonzero = gap), for the largest connected gap region:

* ``area`` (um^2): number of gap pixels x pixel_size^2,
* ``equivalent_radius`` (um): sqrt(area / pi), the radius R(t) compared with the model,
* ``perimeter`` (um): length of the 0.5 iso-line (marching squares, ``contourpy``) of the
  mask smoothed over 1 pixel; for a digitized disk it is within 0.6 % of 2 pi R, whereas
  the raw staircase overestimates it by 5.5 % and pixel-edge counts by 4/pi,
* ``circularity``: 4 pi area / perimeter^2 (1 for a circle, smaller for wavy borders; as
  the perimeter of digitized shapes comes out 0.4-0.6 % long, a smooth shape reads ~1 % low),
* ``center_x``, ``center_y`` (um): centroid of the region (pixel (i, j) at (j, i) * pixel_size),
* ``closed``: whether R(t) <= ``closure_fraction`` x R(first frame) (the model's default
  closure radius is 5 % of r0); ``attrs["closure_time"]`` is the first such time (NaN if never).
"""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np
import pandas as pd
from scipy import ndimage

from woundflow.errors import DataFileError, ParameterError

__all__ = ["read_mask_stack", "gap_region", "mask_perimeter", "border_metrics", "write_mask_stack"]


def read_mask_stack(path: str | Path) -> np.ndarray:
    """Read a TIFF stack of binary gap masks as a boolean array (frames, rows, columns).

    Raises:
        DataFileError: Unreadable file, not 2-D/3-D, or more than two grey levels.
    """
    import tifffile

    path = Path(path)
    if not path.exists():
        raise DataFileError(f"{path}: no such file")
    try:
        data = tifffile.imread(path)
    except Exception as exc:  # tifffile raises several types for non-TIFF input
        raise DataFileError(f"{path}: not a readable TIFF file ({exc})") from None
    data = np.asarray(data)
    if data.ndim == 2:
        data = data[None]
    if data.ndim != 3:
        raise DataFileError(
            f"{path}: expected a stack of 2-D masks (frames, rows, columns), got shape {data.shape}; "
            f"save one channel, one z-plane"
        )
    levels = np.unique(data[: min(len(data), 3)])
    if levels.size > 2:
        raise DataFileError(
            f"{path}: not a binary mask: {levels.size} grey levels in the first frames; threshold the "
            f"images first (gap = nonzero, tissue = 0)"
        )
    return data != 0


def write_mask_stack(masks: np.ndarray, path: str | Path) -> Path:
    """Write a boolean mask stack as an 8-bit TIFF (gap = 255); returns the path."""
    import tifffile

    path = Path(path)
    tifffile.imwrite(path, (np.asarray(masks) != 0).astype(np.uint8) * 255, photometric="minisblack")
    return path


def gap_region(mask: np.ndarray) -> np.ndarray:
    """The largest 4-connected nonzero region of a 2-D mask (boolean array)."""
    labels, n = ndimage.label(np.asarray(mask) != 0)
    if n <= 1:
        return labels > 0
    sizes = np.bincount(labels.ravel())[1:]
    return labels == (int(np.argmax(sizes)) + 1)


def mask_perimeter(region: np.ndarray, smoothing: float = 1.0) -> float:
    """Perimeter (pixels) of a boolean region: length of the 0.5 iso-line of the smoothed mask.

    The mask is smoothed with a Gaussian of ``smoothing`` pixels before marching squares;
    on the raw staircase the iso-line overestimates a circle's perimeter by 5.5 %, with
    1 pixel the error is below 0.6 % for radii of 8 to 150 pixels (tests).
    """
    import contourpy

    padded = np.pad(np.asarray(region, dtype=float), int(np.ceil(4 * smoothing)) + 1)
    if smoothing > 0:
        padded = ndimage.gaussian_filter(padded, smoothing)
    lines = contourpy.contour_generator(z=padded, name="serial").lines(0.5)
    return float(sum(np.sum(np.hypot(*np.diff(line, axis=0).T)) for line in lines))


def border_metrics(
    masks: np.ndarray,
    pixel_size: float,
    frame_interval: float,
    *,
    t0: float = 0.0,
    closure_fraction: float = 0.05,
    source: str = "masks",
) -> pd.DataFrame:
    """Area, equivalent radius, circularity and closure of the gap in every frame.

    Args:
        masks: Boolean stack (frames, rows, columns), True = gap.
        pixel_size: um per pixel.
        frame_interval: h per frame; frame k is at t0 + k * frame_interval.
        t0: Time of the first frame (h).
        closure_fraction: Closed when the equivalent radius <= this x the first frame's.
        source: Name quoted in messages.

    Returns:
        One row per frame (columns in the module docstring); ``attrs`` carry
        ``closure_time`` (h, NaN if not closed), ``pixel_size``, ``frame_interval``.
    """
    for name, value in (("pixel_size", pixel_size), ("frame_interval", frame_interval)):
        if value is None or not (np.isfinite(value) and value > 0):
            raise ParameterError(f"{name} must be > 0, got {value!r}")
    if not 0 < closure_fraction < 1:
        raise ParameterError(f"closure_fraction must be in (0, 1), got {closure_fraction!r}")
    masks = np.asarray(masks)
    if masks.ndim == 2:
        masks = masks[None]
    if masks.ndim != 3:
        raise DataFileError(f"{source}: expected masks of shape (frames, rows, columns), got {masks.shape}")
    if not masks[0].any():
        raise DataFileError(f"{source}: frame 1 has no gap pixel (nonzero); is the mask inverted?")
    rows = []
    touching = []
    for k, frame in enumerate(masks):
        region = gap_region(frame)
        area_px = float(region.sum())
        if area_px > 0:
            r_idx, c_idx = np.nonzero(region)
            cx, cy = c_idx.mean() * pixel_size, r_idx.mean() * pixel_size
            perimeter = mask_perimeter(region) * pixel_size
            if region[0].any() or region[-1].any() or region[:, 0].any() or region[:, -1].any():
                touching.append(k + 1)
        else:
            cx = cy = perimeter = np.nan
        area = area_px * pixel_size**2
        rows.append({
            "frame": k, "time": t0 + k * frame_interval, "area": area,
            "equivalent_radius": np.sqrt(area / np.pi), "perimeter": perimeter,
            "circularity": 4 * np.pi * area / perimeter**2 if perimeter and perimeter > 0 else np.nan,
            "center_x": cx, "center_y": cy,
        })
    table = pd.DataFrame(rows)
    radius0 = table["equivalent_radius"].iloc[0]
    table["closed"] = table["equivalent_radius"] <= closure_fraction * radius0
    closed = np.flatnonzero(table["closed"].to_numpy())
    table.attrs.update({
        "closure_time": float(table["time"].iloc[closed[0]]) if closed.size else float("nan"),
        "closure_fraction": float(closure_fraction), "pixel_size": float(pixel_size),
        "frame_interval": float(frame_interval), "source": source,
    })
    if touching:
        warnings.warn(
            f"{source}: the gap touches the image edge in frame(s) {touching[:5]}{' ...' if len(touching) > 5 else ''}: "
            f"area and circularity there cover only the visible part",
            UserWarning, stacklevel=2,
        )
    return table
