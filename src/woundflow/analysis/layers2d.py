"""Layers of a 2D run: bands of initial distance from the gap border (`Fig1` a, b; `Fig1S` d).

Band i (1 = front) holds the tissue whose initial distance to the gap border lies in
[(i-1) w, i w]. Per band and output time: the area-weighted (reference area) mean inward
velocity, toward the current gap centroid; the mean current distance from that centroid; and
the mean deviation angle between the velocity and the inward radial direction (degrees, 0 = the
flow points at the centroid). Means are integrals of the P2 fields by the midpoint rule on
sub-triangles (weighted by the curved element's Jacobian): 4 x 4 sub-triangles in a triangle that lies
in one band, 16 x 16 in one that a band edge cuts, where a sub-triangle that the edge crosses is cut along
the edge (the distance taken linear in it) and each part sampled at its own centroid.
"""

from __future__ import annotations

import numpy as np
import pandas as pd
import xarray as xr

from woundflow.errors import ParameterError
from woundflow.geometry import polygon_centroid
from woundflow.io.layers import validate_layer_table

__all__ = ["layers_2d", "is_2d_result"]

_SUBDIVISION = 4  # each triangle sampled at the centroids of 4^2 sub-triangles
_CUT_SUBDIVISION = 16  # ... and 16^2 where a band edge cuts it


def is_2d_result(ds: xr.Dataset) -> bool:
    """Whether ``ds`` is a 2D result of :func:`woundflow.simulate2d`."""
    return isinstance(ds, xr.Dataset) and "node" in ds.dims and "cell_nodes_p2" in ds


def _sample_points(m: int = _SUBDIVISION) -> np.ndarray:
    """Barycentric (xi, eta) of the centroids of the m^2 sub-triangles of the reference triangle."""
    return _sub_triangles(m).mean(axis=1)


def _sub_triangles(m: int) -> np.ndarray:
    """The m^2 sub-triangles of the reference triangle, (m^2, 3, 2) vertices in (xi, eta), counter-clockwise."""
    tris = []
    for i in range(m):
        for j in range(m - i):
            tris.append(((i, j), (i + 1, j), (i, j + 1)))  # upward sub-triangle
            if i + j < m - 1:
                tris.append(((i + 1, j), (i + 1, j + 1), (i, j + 1)))  # downward
    return np.array(tris, dtype=float) / m


def _clip_at_level(vertices: np.ndarray, values: np.ndarray, level: np.ndarray):
    """Split triangles (n, 3, 2) by the level set ``level`` (n,) of the linear interpolant of ``values`` (n, 3).

    Returns the area and centroid of the part below the level (values < level) and of the part above,
    ``(area_below, centroid_below, area_above, centroid_above)``: the part on the side of the lone vertex is a
    triangle, the other the rest of the triangle.
    """
    below = values < level[:, None]
    lone_below = below.sum(axis=1) == 1  # else one vertex lies above
    lone = np.where(lone_below, np.argmax(below, axis=1), np.argmin(below, axis=1))
    rows = np.arange(vertices.shape[0])
    v0, d0 = vertices[rows, lone], values[rows, lone]
    ends = []
    for k in (1, 2):
        other = (lone + k) % 3
        v1, d1 = vertices[rows, other], values[rows, other]
        t = (level - d0) / (d1 - d0)
        ends.append(v0 + t[:, None] * (v1 - v0))
    area = _area(vertices[:, 0], vertices[:, 1], vertices[:, 2])
    centroid = vertices.mean(axis=1)
    small = _area(v0, ends[0], ends[1])
    small_centroid = (v0 + ends[0] + ends[1]) / 3
    rest = area - small
    rest_centroid = (area[:, None] * centroid - small[:, None] * small_centroid) / np.maximum(rest, 1e-300)[:, None]
    rest_centroid = np.where(rest[:, None] > 1e-14 * area[:, None], rest_centroid, centroid)
    flip = ~lone_below[:, None]
    return (
        np.where(lone_below, small, rest),
        np.where(flip, rest_centroid, small_centroid),
        np.where(lone_below, rest, small),
        np.where(flip, small_centroid, rest_centroid),
    )


def _area(a: np.ndarray, b: np.ndarray, c: np.ndarray) -> np.ndarray:
    return 0.5 * np.abs((b[:, 0] - a[:, 0]) * (c[:, 1] - a[:, 1]) - (b[:, 1] - a[:, 1]) * (c[:, 0] - a[:, 0]))


def _ring_distance(ring: np.ndarray, points: np.ndarray, refine: int = 1) -> np.ndarray:
    """Distance from ``points`` (n, 2) to the closed polyline ``ring`` (m, 2).

    The nearest vertex of the polyline refined ``refine`` times (a k-d tree), then the exact distance to
    its two segments: exact wherever the nearest point of the curve lies next to the nearest vertex, i.e.
    except near the medial axis, which no band edge of a smooth border reaches. 50 times faster than
    ``shapely.distance`` on the 1e5 to 1e6 sample points of a run.
    """
    from scipy.spatial import cKDTree

    step = (np.roll(ring, -1, axis=0) - ring) / refine
    dense = (ring[:, None, :] + np.arange(refine)[None, :, None] * step[:, None, :]).reshape(-1, 2)
    nearest = cKDTree(dense).query(points)[1]
    best = np.full(points.shape[0], np.inf)
    for a in (nearest - 1, nearest):
        p, q = dense[a % dense.shape[0]], dense[(a + 1) % dense.shape[0]]
        seg = q - p
        t = np.clip(np.sum((points - p) * seg, axis=1) / np.sum(seg * seg, axis=1), 0.0, 1.0)
        best = np.minimum(best, np.linalg.norm(points - p - t[:, None] * seg, axis=1))
    return best


def _p2_values(xi: np.ndarray) -> np.ndarray:
    from woundflow.solvers.fem2d import _shape_values

    return _shape_values(2, xi)


def _p2_gradients(xi: np.ndarray) -> np.ndarray:
    from woundflow.solvers.fem2d import _shape_gradients

    return _shape_gradients(2, xi)


def _cut_cell_samples(
    cells: np.ndarray, all_cells: np.ndarray, ref: np.ndarray, ring: np.ndarray, thickness: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Sample points of the cells that a band edge cuts: (cell, xi, reference area in xi, band) per point.

    Each cell is split into 16 x 16 sub-triangles; the distance to the border, computed at their vertices, is
    taken linear in each, and a sub-triangle that a band edge crosses is cut along that level line into its two
    parts, each sampled at its own centroid with its own area (the midpoint rule on the parts), so the band
    edges are followed to second order instead of to the sub-triangle size.
    """
    m = _CUT_SUBDIVISION
    sub = _sub_triangles(m)  # (ns, 3, 2)
    grid, index = np.unique(np.round(sub.reshape(-1, 2) * m).astype(int), axis=0, return_inverse=True)
    index = index.reshape(sub.shape[:2])  # (ns, 3) grid vertex of each corner
    positions = np.matmul(_p2_values(grid / m), ref[all_cells[cells]])  # (nc, ng, 2)
    distance = _ring_distance(ring, positions.reshape(-1, 2)).reshape(positions.shape[:2])
    corner = distance[:, index]  # (nc, ns, 3)
    bands = np.floor(corner / thickness).astype(int)
    lo, hi = bands.min(axis=2).ravel(), bands.max(axis=2).ravel()
    corner = corner.reshape(-1, 3)
    vertices = np.broadcast_to(sub, (cells.size,) + sub.shape).reshape(-1, 3, 2)
    owner = np.repeat(cells, sub.shape[0])
    whole = hi - lo != 1  # in one band (or, rarely, across two edges: by the mean of its corners)
    whole_band = np.where(lo == hi, lo, np.floor(corner.mean(axis=1) / thickness).astype(int))[whole]
    split = ~whole
    a_lo, c_lo, a_hi, c_hi = _clip_at_level(vertices[split], corner[split], hi[split] * thickness)
    n_whole = int(whole.sum())
    return (
        np.concatenate([owner[whole], owner[split], owner[split]]),
        np.concatenate([vertices[whole].mean(axis=1), c_lo, c_hi]),
        np.concatenate([np.full(n_whole, 0.5 / m**2), a_lo, a_hi]),
        np.concatenate([whole_band, lo[split], hi[split]]),
    )


def _band_samples(ref: np.ndarray, all_cells: np.ndarray, border_nodes: np.ndarray, n_layers: int, thickness: float):
    """The bands' quadrature on the reference mesh (module docstring).

    Args:
        ref: Reference coordinates of the P2 nodes (n_node, 2).
        all_cells: P2 nodes of each cell (n_cell, 6).
        border_nodes: Border nodes in order, corners and edge midpoints.
        n_layers, thickness: The bands.

    Returns:
        ``(interpolate, means, areas)``: sparse matrices (n_points, n_node), nodal values -> values at the
        sample points, and (n_layers, n_points), sample values -> each band's mean weighted by reference area;
        the bands' reference areas (n_layers,), um^2.

    Raises:
        ParameterError: The bands reach beyond the tissue.
    """
    from woundflow.solvers.fem2d import border_curve

    ring = border_curve(ref[border_nodes])  # distances from the curved border, not from its chords
    # the coarse samples and the P2 nodes of each cell: a cell whose band index varies among them is cut
    coarse_xi = _sample_points()
    coarse = np.matmul(_p2_values(coarse_xi), ref[all_cells])
    d_coarse = _ring_distance(ring, coarse.reshape(-1, 2)).reshape(coarse.shape[:2])
    d_nodes = _ring_distance(ring, ref[all_cells].reshape(-1, 2)).reshape(all_cells.shape)
    index = np.floor(np.concatenate([d_coarse, d_nodes], axis=1) / thickness)
    cut = index.min(axis=1) != index.max(axis=1)
    inside = index.min(axis=1) < n_layers  # cells with tissue in the bands
    reach = max(d_coarse.max(), d_nodes.max())
    if reach < n_layers * thickness:
        raise ParameterError(f"{n_layers} layers of {thickness:g} um reach beyond the tissue ({reach:.0f} um)")
    # sample points: (cell, reference xi, reference-area weight, band) of every point
    parts: list[tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]] = []
    if np.any(~cut & inside):  # cells inside one band: the centroids of their 4 x 4 sub-triangles
        cells = np.flatnonzero(~cut & inside)
        ns = coarse_xi.shape[0]
        parts.append(
            (
                np.repeat(cells, ns),
                np.tile(coarse_xi, (cells.size, 1)),
                np.full(cells.size * ns, 0.5 / ns),
                np.floor(d_coarse[cells].ravel() / thickness).astype(int),
            )
        )
    if np.any(cut & inside):
        parts.append(_cut_cell_samples(np.flatnonzero(cut & inside), all_cells, ref, ring, thickness))
    cell_of = np.concatenate([q[0] for q in parts])
    xi_of = np.concatenate([q[1] for q in parts])
    area_of = np.concatenate([q[2] for q in parts])
    band = np.concatenate([q[3] for q in parts])
    shape = _p2_values(xi_of)  # (n, 6)
    nodes = all_cells[cell_of]  # (n, 6)
    grads = _p2_gradients(xi_of)  # (n, 6, 2)
    jac = np.einsum("nkj,nki->nij", grads, ref[nodes])  # dX_i / dxi_j
    weight = area_of * np.abs(jac[:, 0, 0] * jac[:, 1, 1] - jac[:, 0, 1] * jac[:, 1, 0])
    keep = band < int(n_layers)
    shape, nodes, weight, band = shape[keep], nodes[keep], weight[keep], band[keep]
    from scipy.sparse import csr_matrix

    n_points = shape.shape[0]
    interpolate = csr_matrix(
        (shape.ravel(), (np.repeat(np.arange(n_points), 6), nodes.ravel())), shape=(n_points, ref.shape[0])
    )

    # (n_layers, n_points): the weighted mean over each band
    areas = np.bincount(band, weight, minlength=n_layers)
    means = csr_matrix((weight / areas[band], (band, np.arange(n_points))), shape=(n_layers, n_points))
    return interpolate, means, areas


def layers_2d(ds: xr.Dataset, n_layers: int = 10, thickness: float = 50.0, *, condition: str | None = None):
    """Layer table of a 2D run (module docstring), in the format of :func:`woundflow.layers`.

    Returns:
        Columns ``layer``, ``time``, ``radius`` (um), ``velocity`` (inward, um/h), ``deviation_angle``
        (degrees), ``initial_distance`` (band centre, um) and optionally ``condition``.

    Raises:
        ParameterError: Not a 2D result, or the bands reach beyond the tissue.
    """
    if not is_2d_result(ds):
        raise ParameterError("layers_2d needs a 2D result of woundflow.simulate2d")
    if int(n_layers) != n_layers or n_layers < 1 or not thickness > 0:
        raise ParameterError(f"need an integer n_layers >= 1 and thickness > 0, got {n_layers!r}, {thickness!r}")
    interpolate, means, _ = _band_samples(
        np.stack([ds["X"].values, ds["Y"].values], axis=-1),
        ds["cell_nodes_p2"].values,
        ds["border_p2_node"].values,
        int(n_layers),
        float(thickness),
    )

    def sample(field: np.ndarray) -> np.ndarray:
        """Nodal field (n_node, 2) at every sample point."""
        return np.asarray(interpolate @ field)

    rows = []
    for k, t in enumerate(ds["time"].values):
        frame = ds.isel(time=k)
        x = np.stack([frame["x"].values, frame["y"].values], axis=-1)
        v = np.stack([frame["vx"].values, frame["vy"].values], axis=-1)
        xs, vs = sample(x), sample(v)
        center = polygon_centroid(np.stack([frame["border_x"].values, frame["border_y"].values], axis=-1))
        offset = xs - center
        radius = np.linalg.norm(offset, axis=1)
        inward = -np.sum(vs * offset, axis=1) / radius
        speed = np.linalg.norm(vs, axis=1)
        angle = np.degrees(np.arccos(np.clip(inward / np.maximum(speed, 1e-300), -1.0, 1.0)))
        band_means = means @ np.column_stack([radius, inward, angle])
        for i in range(int(n_layers)):
            rows.append((i + 1, float(t), *(float(q) for q in band_means[i]), (i + 0.5) * thickness))
    table = pd.DataFrame(rows, columns=["layer", "time", "radius", "velocity", "deviation_angle", "initial_distance"])
    if condition is not None:
        table["condition"] = str(condition)
    return validate_layer_table(table, source="woundflow.layers")
