"""Write the small text fixtures of tests/test_experiments_*.py (run once; output is committed).

Tracks: four cells moving straight towards the gap center (100, 100) um at constant
speeds, initial radii 55, 60 um (layer 1 of 20 um around a gap of radius 50 um) and
75, 80 um (layer 2), at angles 0, 90, 180, 270 degrees, speeds 6, 4, 2, 1 um/h; frames
every 10 min (1/6 h), 4 frames. Layer 1 moves inward at 5 um/h, layer 2 at 1.5 um/h.
In the TrackMate model XML the first cell divides after frame 1: its daughters move at
6 and 8 um/h. Pixel files use 0.5 um per pixel.

PIV: the linear field U = 0.004 X + 0.002 Y, V = 0.006 X + 0.008 Y (um/h, X, Y in um)
on a 4 x 3 grid with 32 um spacing (16 px at 2 um/px, frame interval 0.25 h), so
D_xx = 0.004, D_yy = 0.008, D_xy = 0.004 1/h exactly.
The layouts follow the documented exports (TrackMate 7 spots CSV with its four header
rows, TrackMate 6 one-row CSV, TrackMate model XML and "Export tracks to XML", trackpy
DataFrame CSV with its index column, PIVlab ASCII export with and without calibration,
OpenPIV ``tools.save`` text with header and its older 5-column headerless form).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

HERE = Path(__file__).parent
CENTER = (100.0, 100.0)
CELLS = [(55.0, 0.0, 6.0), (60.0, 90.0, 4.0), (75.0, 180.0, 2.0), (80.0, 270.0, 1.0)]  # r0, angle, speed
DT_H = 1.0 / 6.0
N_FRAMES = 4
PIXEL = 0.5


def position(r0, angle, speed, t):
    r = r0 - speed * t
    a = np.radians(angle)
    return CENTER[0] + r * np.cos(a), CENTER[1] + r * np.sin(a)


def spots():
    rows = []  # track, spot id, frame, x, y (um)
    for k, (r0, angle, speed) in enumerate(CELLS):
        for f in range(N_FRAMES):
            x, y = position(r0, angle, speed, f * DT_H)
            rows.append((k, 10 * k + f, f, x, y))
    return rows


def trackmate_v7_csv():
    lines = [
        "LABEL,ID,TRACK_ID,QUALITY,POSITION_X,POSITION_Y,POSITION_Z,POSITION_T,FRAME,RADIUS,VISIBILITY,MEAN_INTENSITY_CH1",
        "Label,Spot ID,Track ID,Quality,X,Y,Z,T,Frame,Radius,Visibility,Mean intensity ch1",
        "Label,Spot ID,Track ID,Quality,X,Y,Z,T,Frame,R,Visibility,Mean ch1",
        ",,,(quality),(micron),(micron),(micron),(sec),,(micron),,(counts)",
    ]
    for track, sid, f, x, y in spots():
        lines.append(f"ID{sid},{sid},{track},12.5,{x:.6f},{y:.6f},0.0,{f * 600.0:.1f},{f},5.0,1,101.3")
    lines.append("ID99,99,,3.1,20.000000,20.000000,0.0,0.0,0,5.0,1,88.0")  # a spot in no track
    (HERE / "trackmate_spots_v7.csv").write_text("\n".join(lines) + "\n")


def trackmate_v6_csv():
    lines = ["Label,ID,TRACK_ID,QUALITY,POSITION_X,POSITION_Y,POSITION_Z,POSITION_T,FRAME,RADIUS,VISIBILITY"]
    for track, sid, f, x, y in spots():
        lines.append(f"ID{sid},{sid},{track},12.5,{x / PIXEL:.6f},{y / PIXEL:.6f},0.0,{float(f):.1f},{f},10.0,1")
    (HERE / "trackmate_spots_v6_pixels.csv").write_text("\n".join(lines) + "\n")


def trackmate_model_xml():
    spot_rows = {}  # frame -> list of (id, x, y)
    tracks = {}
    for track, sid, f, x, y in spots():
        if track == 0 and f >= 2:
            continue
        spot_rows.setdefault(f, []).append((sid, x, y))
        tracks.setdefault(track, []).append(sid)
    # division of track 0 after frame 1: daughters A (6 um/h) and B (8 um/h) along the same ray
    r_div = 55.0 - 6.0 * 1 * DT_H
    daughters = {"A": (2, 3, 6.0), "B": (4, 5, 8.0)}
    for ids in daughters.values():
        for f, sid in zip((2, 3), ids[:2]):
            r = r_div - ids[2] * (f - 1) * DT_H
            spot_rows.setdefault(f, []).append((sid, CENTER[0] + r, CENTER[1]))
    # a track that is filtered out
    for f in range(N_FRAMES):
        spot_rows[f].append((40 + f, 10.0 + f, 10.0))
    out = ['<?xml version="1.0" encoding="UTF-8"?>', '<TrackMate version="7.11.1">', "  <Log>synthetic</Log>",
           '  <Model spatialunits="micron" timeunits="min">',
           "    <FeatureDeclarations/>", f'    <AllSpots nspots="{sum(len(v) for v in spot_rows.values())}">']
    for f in sorted(spot_rows):
        out.append(f'      <SpotsInFrame frame="{f}">')
        for sid, x, y in spot_rows[f]:
            out.append(f'        <Spot ID="{sid}" name="ID{sid}" QUALITY="10.0" POSITION_T="{f * 10.0:.1f}" '
                       f'MAX_INTENSITY_CH1="200.0" FRAME="{f}" VISIBILITY="1" POSITION_X="{x:.6f}" '
                       f'POSITION_Y="{y:.6f}" POSITION_Z="0.0" RADIUS="5.0" />')
        out.append("      </SpotsInFrame>")
    out.append("    </AllSpots>")
    out.append("    <AllTracks>")
    edges = {0: [(0, 1), (1, 2), (2, 3), (1, 4), (5, 4)],  # one edge written target-first
             1: [(10, 11), (11, 12), (12, 13)], 2: [(20, 21), (21, 22), (22, 23)], 3: [(30, 31), (31, 32), (32, 33)],
             4: [(40, 41), (41, 42), (42, 43)]}
    for tid, pairs in edges.items():
        out.append(f'      <Track name="Track_{tid}" TRACK_ID="{tid}" TRACK_INDEX="{tid}" NUMBER_SPOTS="{len(pairs) + 1}" '
                   f'NUMBER_GAPS="0" NUMBER_SPLITS="{1 if tid == 0 else 0}">')
        for a, b in pairs:
            out.append(f'        <Edge SPOT_SOURCE_ID="{a}" SPOT_TARGET_ID="{b}" LINK_COST="1.0" EDGE_TIME="5.0" />')
        out.append("      </Track>")
    out.append("    </AllTracks>")
    out.append("    <FilteredTracks>")
    for tid in range(4):
        out.append(f'      <TrackID TRACK_ID="{tid}" />')
    out.append("    </FilteredTracks>")
    out.append("  </Model>")
    out.append("  <Settings>")
    out.append('    <ImageData filename="gap.tif" folder="/data/" width="400" height="400" nslices="1" nframes="4" '
               'pixelwidth="0.5" pixelheight="0.5" voxeldepth="1.0" timeinterval="10.0" />')
    out.append("  </Settings>")
    out.append("</TrackMate>")
    (HERE / "trackmate_model.xml").write_text("\n".join(out) + "\n")


def trackmate_tracks_xml():
    out = ['<?xml version="1.0" encoding="UTF-8"?>',
           '<Tracks nTracks="4" spaceUnits="micron" frameInterval="10.0" timeUnits="min" '
           'generationDateTime="Sun, 13 Dec 2026 12:00:00" from="TrackMate v7.11.1">']
    by_track = {}
    for track, sid, f, x, y in spots():
        by_track.setdefault(track, []).append((f, x, y))
    for track, rows in by_track.items():
        out.append(f'  <particle nSpots="{len(rows)}">')
        for f, x, y in rows:
            out.append(f'    <detection t="{f}" x="{x:.6f}" y="{y:.6f}" z="0.0" />')
        out.append("  </particle>")
    out.append("</Tracks>")
    (HERE / "trackmate_tracks_export.xml").write_text("\n".join(out) + "\n")


def trackpy_csv():
    lines = [",y,x,mass,size,ecc,signal,raw_mass,ep,frame,particle"]
    for i, (track, sid, f, x, y) in enumerate(spots()):
        lines.append(f"{i},{y / PIXEL:.6f},{x / PIXEL:.6f},512.3,2.1,0.05,30.2,9000.0,0.01,{f},{track}")
    (HERE / "trackpy_linked.csv").write_text("\n".join(lines) + "\n")


def plain_csv():
    lines = ["track_id,t,x,y"]
    for track, sid, f, x, y in spots():
        lines.append(f"cell{track},{f * DT_H:.9f},{x:.6f},{y:.6f}")
    (HERE / "tracks_plain.csv").write_text("\n".join(lines) + "\n")


# ----------------------------------------------------------------------------- PIV

PIV_PIXEL = 2.0
PIV_DT = 0.25
XS_PX = np.array([16.0, 32.0, 48.0, 64.0])
YS_PX = np.array([16.0, 32.0, 48.0])


def linear_field_um(X, Y):
    return 0.004 * X + 0.002 * Y, 0.006 * X + 0.008 * Y


def piv_points():
    rows = []
    for xp in XS_PX:  # PIVlab writes column-major (reshape of the meshgrid), x outer
        for yp in YS_PX:
            X, Y = xp * PIV_PIXEL, yp * PIV_PIXEL
            U, V = linear_field_um(X, Y)
            rows.append((xp, yp, X, Y, U, V))
    return rows


def pivlab_txt():
    px = ["PIVlab by W.Th. & E.J.S., ASCII chart output - 13-Dec-2026",
          "FRAME: 1, filenames: gap_0001.tif & gap_0002.tif, conversion factor xy (px -> m): 1, "
          "conversion factor uv (px/frame -> m/s): 1",
          "x [px],y [px],u [px/frame],v [px/frame],vorticity [1/frame]"]
    si = ["PIVlab by W.Th. & E.J.S., ASCII chart output - 13-Dec-2026",
          "FRAME: 1, filenames: gap_0001.tif & gap_0002.tif, conversion factor xy (px -> m): 2e-06, "
          "conversion factor uv (px/frame -> m/s): 2.2222e-09",
          "x [m]\ty [m]\tu [m/s]\tv [m/s]\tVector type [-1 = mask; 0 = invalid; 1 = valid; 2 = interpolated]"]
    for i, (xp, yp, X, Y, U, V) in enumerate(piv_points()):
        px.append(f"{xp:.10g},{yp:.10g},{U * PIV_DT / PIV_PIXEL:.10g},{V * PIV_DT / PIV_PIXEL:.10g},0")
        kind = 0 if i == 5 else 1  # one invalid vector
        si.append(f"{X * 1e-6:.10g}\t{Y * 1e-6:.10g}\t{U * 1e-6 / 3600:.10g}\t{V * 1e-6 / 3600:.10g}\t{kind}")
    (HERE / "pivlab_px_0001.txt").write_text("\r\n".join(px) + "\r\n")
    (HERE / "pivlab_calibrated_0001.txt").write_text("\r\n".join(si) + "\r\n")


def openpiv_txt():
    new = ["# x\ty\tu\tv\tflags\tmask"]
    old = []
    for xp, yp, X, Y, U, V in piv_points():
        u, v = U * PIV_DT / PIV_PIXEL, V * PIV_DT / PIV_PIXEL
        new.append(f"{xp:.4e}\t{yp:.4e}\t{u:.6e}\t{v:.6e}\t{0:.4e}\t{0:.4e}")
        old.append(f"{xp:8.4f}\t{yp:8.4f}\t{u:8.6f}\t{v:8.6f}\t{0:8.4f}")
    (HERE / "openpiv_field_A0000.txt").write_text("\n".join(new) + "\n")
    (HERE / "openpiv_old_5col.txt").write_text("\n".join(old) + "\n")


def piv_csv():
    lines = ["time,x,y,u,v"]
    for t in (0.0, 0.5):
        for xp, yp, X, Y, U, V in piv_points():
            lines.append(f"{t},{X:.10g},{Y:.10g},{U:.10g},{V:.10g}")
    (HERE / "piv_plain.csv").write_text("\n".join(lines) + "\n")


if __name__ == "__main__":
    trackmate_v7_csv()
    trackmate_v6_csv()
    trackmate_model_xml()
    trackmate_tracks_xml()
    trackpy_csv()
    plain_csv()
    pivlab_txt()
    openpiv_txt()
    piv_csv()
