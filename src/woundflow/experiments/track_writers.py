"""Write a spots table in the layouts of the tracking tools that ``woundflow tracks`` reads.

``woundflow synth-tracks --format`` uses these, so that synthetic tracks go through the same
readers as real exports (TrackMate spots CSV and model XML, trackpy, plain CSV). The input
is the tidy spots table of :mod:`woundflow.experiments.tracks` (``track_id``, ``frame``,
``t`` in h, ``x``, ``y`` in um); every writer keeps the tool's own units (TrackMate: micron
and seconds, trackpy: pixels and frames).
"""

from __future__ import annotations

from pathlib import Path
from xml.sax.saxutils import quoteattr

import numpy as np
import pandas as pd

from woundflow.errors import ParameterError

__all__ = ["TRACK_WRITE_FORMATS", "write_tracks", "write_trackmate_csv", "write_trackmate_xml", "write_trackpy_csv"]

#: Formats of ``woundflow synth-tracks --format``.
TRACK_WRITE_FORMATS = ("csv", "trackmate-csv", "trackmate-xml", "trackpy")

_SECONDS_PER_HOUR = 3600.0


def _spots(tracks: pd.DataFrame) -> pd.DataFrame:
    """The spots sorted by track and frame, with integer track numbers and spot ids."""
    missing = [c for c in ("track_id", "frame", "t", "x", "y") if c not in tracks.columns]
    if missing:
        raise ParameterError(f"the spots table lacks column(s) {', '.join(missing)}")
    spots = tracks.sort_values(["track_id", "frame"]).reset_index(drop=True)
    spots["track_number"] = pd.factorize(spots["track_id"], sort=True)[0]
    spots["spot_id"] = np.arange(len(spots))
    return spots


def write_trackmate_csv(tracks: pd.DataFrame, path: str | Path) -> Path:
    """TrackMate >= 7 spots CSV: four header rows (keys, names, short names, units), micron, s."""
    spots = _spots(tracks)
    lines = [
        "LABEL,ID,TRACK_ID,QUALITY,POSITION_X,POSITION_Y,POSITION_Z,POSITION_T,FRAME,RADIUS,VISIBILITY",
        "Label,Spot ID,Track ID,Quality,X,Y,Z,T,Frame,Radius,Visibility",
        "Label,Spot ID,Track ID,Quality,X,Y,Z,T,Frame,R,Visibility",
        ",,,(quality),(micron),(micron),(micron),(sec),,(micron),",
    ]
    for row in spots.itertuples(index=False):
        lines.append(
            f"ID{row.spot_id},{row.spot_id},{row.track_number},1.0,{row.x:.6f},{row.y:.6f},0.0,"
            f"{row.t * _SECONDS_PER_HOUR:.3f},{int(row.frame)},5.0,1"
        )
    path = Path(path)
    path.write_text("\n".join(lines) + "\n")
    return path


def write_trackmate_xml(tracks: pd.DataFrame, path: str | Path, *, pixel_size: float = 1.0) -> Path:
    """TrackMate model XML (AllSpots, AllTracks edges between consecutive spots, FilteredTracks).

    Positions in micron, times in s; ``pixel_size`` (um) only fills the ImageData record.
    """
    spots = _spots(tracks)
    frames = np.sort(spots["frame"].unique())
    times = spots.groupby("frame")["t"].first()
    interval = float(np.median(np.diff(times.to_numpy()))) * _SECONDS_PER_HOUR if len(times) > 1 else 1.0
    # an image that holds every spot (readers check the gap center against it)
    width, height = (int(np.ceil(max(float(spots[c].max()), 0.0) / pixel_size)) + 1 for c in ("x", "y"))
    out = [
        '<?xml version="1.0" encoding="UTF-8"?>',
        '<TrackMate version="7.11.1">',
        "  <Log>woundflow synth-tracks</Log>",
        '  <Model spatialunits="micron" timeunits="sec">',
        "    <FeatureDeclarations/>",
        f'    <AllSpots nspots="{len(spots)}">',
    ]
    for frame in frames:
        out.append(f'      <SpotsInFrame frame="{int(frame)}">')
        for row in spots[spots["frame"] == frame].itertuples(index=False):
            out.append(
                f'        <Spot ID="{row.spot_id}" name="ID{row.spot_id}" QUALITY="1.0" '
                f'POSITION_T="{row.t * _SECONDS_PER_HOUR:.3f}" FRAME="{int(row.frame)}" VISIBILITY="1" '
                f'POSITION_X="{row.x:.6f}" POSITION_Y="{row.y:.6f}" POSITION_Z="0.0" RADIUS="5.0" />'
            )
        out.append("      </SpotsInFrame>")
    out += ["    </AllSpots>", "    <AllTracks>"]
    for number, track in spots.groupby("track_number"):
        ids = track["spot_id"].to_numpy()
        name = quoteattr(f"Track_{number}")
        out.append(
            f'      <Track name={name} TRACK_ID="{number}" TRACK_INDEX="{number}" NUMBER_SPOTS="{len(ids)}" '
            'NUMBER_GAPS="0" NUMBER_SPLITS="0">'
        )
        for a, b in zip(ids[:-1], ids[1:], strict=False):
            out.append(f'        <Edge SPOT_SOURCE_ID="{a}" SPOT_TARGET_ID="{b}" LINK_COST="1.0" />')
        out.append("      </Track>")
    out += ["    </AllTracks>", "    <FilteredTracks>"]
    out += [f'      <TrackID TRACK_ID="{number}" />' for number in sorted(spots["track_number"].unique())]
    out += [
        "    </FilteredTracks>",
        "  </Model>",
        "  <Settings>",
        f'    <ImageData filename="synthetic.tif" folder="" width="{width}" height="{height}" nslices="1" '
        f'nframes="{len(frames)}" pixelwidth="{pixel_size:g}" pixelheight="{pixel_size:g}" voxeldepth="1.0" '
        f'timeinterval="{interval:g}" />',
        "  </Settings>",
        "</TrackMate>",
    ]
    path = Path(path)
    path.write_text("\n".join(out) + "\n")
    return path


def write_trackpy_csv(tracks: pd.DataFrame, path: str | Path, *, pixel_size: float) -> Path:
    """A linked trackpy DataFrame saved with ``to_csv``: x, y in pixels, ``frame``, ``particle``."""
    if not pixel_size > 0:
        raise ParameterError(f"pixel_size must be > 0 um per pixel for trackpy files, got {pixel_size!r}")
    spots = _spots(tracks)
    table = pd.DataFrame(
        {
            "y": spots["y"] / pixel_size,
            "x": spots["x"] / pixel_size,
            "mass": 1.0,
            "frame": spots["frame"].astype(int),
            "particle": spots["track_number"],
        }
    )
    path = Path(path)
    table.to_csv(path, float_format="%.6f")
    return path


def write_tracks(tracks: pd.DataFrame, path: str | Path, format: str = "csv", *, pixel_size: float = 1.0) -> Path:
    """Write spots in one of :data:`TRACK_WRITE_FORMATS`; returns the path."""
    from woundflow.experiments.tracks import write_tracks_csv

    if format == "csv":
        return write_tracks_csv(tracks, path)
    if format == "trackmate-csv":
        return write_trackmate_csv(tracks, path)
    if format == "trackmate-xml":
        return write_trackmate_xml(tracks, path, pixel_size=pixel_size)
    if format == "trackpy":
        return write_trackpy_csv(tracks, path, pixel_size=pixel_size)
    raise ParameterError(f"unknown track format {format!r}; choose one of {', '.join(TRACK_WRITE_FORMATS)}")
