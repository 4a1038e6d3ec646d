"""Layers of a 2D run: bands of initial distance from the gap border (`Fig1` a, b; `Fig1S` d).

Band i (1 = front) holds the tissue whose initial distance to the gap border lies in
[(i-1) w, i w]. Per band and output time: the area-weighted (reference area) mean inward
velocity, toward the current gap centroid; the mean current distance from that centroid; and
the mean deviation angle between the velocity and the inward radial direction (degrees, 0 = the
flow points at the centroid). Means are integrals of the P2 fields over sub-triangle samples, so a
band edge that cuts a triangle is resolved to a sixteenth of the triangle.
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


def is_2d_result(ds: xr.Dataset) -> bool:
    """Whether ``ds`` is a 2D result of :func:`woundflow.simulate2d`."""
    return isinstance(ds, xr.Dataset) and "node" in ds.dims and "cell_nodes_p2" in ds


def _sample_points() -> np.ndarray:
    """Barycentric (xi, eta) of the centroids of the m^2 sub-triangles of the reference triangle."""
    m = _SUBDIVISION
    pts = []
    for i in range(m):
        for j in range(m - i):
            pts.append(((i + 1 / 3) / m, (j + 1 / 3) / m))  # upward sub-triangle
            if i + j < m - 1:
                pts.append(((i + 2 / 3) / m, (j + 2 / 3) / m))  # downward
    return np.array(pts)


def _p2_values(xi: np.ndarray) -> np.ndarray:
    from woundflow.solvers.fem2d import _shape_values

    return _shape_values(2, xi)


def layers_2d(ds: xr.Dataset, n_layers: int = 10, thickness: float = 50.0, *, condition: str | None = None):
    """Layer table of a 2D run (module docstring), in the format of :func:`woundflow.layers`.

    Returns:
        Columns ``layer``, ``time``, ``radius`` (um), ``velocity`` (inward, um/h), ``deviation_angle``
        (degrees), ``initial_distance`` (band centre, um) and optionally ``condition``.

    Raises:
        ParameterError: Not a 2D result, or the bands reach beyond the tissue.
    """
    import shapely

    if not is_2d_result(ds):
        raise ParameterError("layers_2d needs a 2D result of woundflow.simulate2d")
    if int(n_layers) != n_layers or n_layers < 1 or not thickness > 0:
        raise ParameterError(f"need an integer n_layers >= 1 and thickness > 0, got {n_layers!r}, {thickness!r}")
    cells = ds["cell_nodes_p2"].values
    shape = _p2_values(_sample_points())  # (ns, 6)
    ref = np.stack([ds["X"].values, ds["Y"].values], axis=-1)
    ref_samples = np.einsum("sa,eaj->esj", shape, ref[cells]).reshape(-1, 2)
    corners = ref[cells[:, :3]]
    e1, e2 = corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0]
    area = 0.5 * np.abs(e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0])
    weight = np.repeat(area / shape.shape[0], shape.shape[0])
    ring = shapely.LinearRing(ref[ds["border_p2_node"].values])
    distance = shapely.distance(ring, shapely.points(ref_samples))
    band = np.floor(distance / thickness).astype(int)
    if distance.max() < n_layers * thickness:
        raise ParameterError(f"{n_layers} layers of {thickness:g} um reach beyond the tissue ({distance.max():.0f} um)")
    rows = []
    for k, t in enumerate(ds["time"].values):
        frame = ds.isel(time=k)
        x = np.stack([frame["x"].values, frame["y"].values], axis=-1)
        v = np.stack([frame["vx"].values, frame["vy"].values], axis=-1)
        xs = np.einsum("sa,eaj->esj", shape, x[cells]).reshape(-1, 2)
        vs = np.einsum("sa,eaj->esj", shape, v[cells]).reshape(-1, 2)
        center = polygon_centroid(np.stack([frame["border_x"].values, frame["border_y"].values], axis=-1))
        offset = xs - center
        radius = np.linalg.norm(offset, axis=1)
        inward = -np.sum(vs * offset, axis=1) / radius
        speed = np.linalg.norm(vs, axis=1)
        angle = np.degrees(np.arccos(np.clip(inward / np.maximum(speed, 1e-300), -1.0, 1.0)))
        for i in range(int(n_layers)):
            sel = band == i
            w = weight[sel]
            rows.append(
                (
                    i + 1,
                    float(t),
                    *(float(np.sum(w * q[sel]) / np.sum(w)) for q in (radius, inward, angle)),
                    (i + 0.5) * thickness,
                )
            )
    table = pd.DataFrame(rows, columns=["layer", "time", "radius", "velocity", "deviation_angle", "initial_distance"])
    if condition is not None:
        table["condition"] = str(condition)
    return validate_layer_table(table, source="woundflow.layers")
