"""ParaView-readable export of a 2D run: one VTU file per output time and a ``.pvd`` time series (meshio).

Points are the current positions of the triangle corners (z = 0) with the nodal fields (velocity,
reference position, initial distance from the border); cell data are the cell fields of the Dataset.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import xarray as xr

from woundflow.errors import ParameterError

__all__ = ["write_vtk_series"]


def write_vtk_series(ds: xr.Dataset, directory: str | Path, stem: str = "woundflow2d") -> Path:
    """Write ``directory/stem_0000.vtu ...`` and ``directory/stem.pvd`` (opens as a time series); returns the .pvd.

    Raises:
        ParameterError: ``ds`` is not a 2D result (no UGRID ``face_nodes``).
    """
    import meshio

    if "face_nodes" not in ds or "node" not in ds.dims:
        raise ParameterError("write_vtk_series needs a 2D result of woundflow.simulate2d (dims node, cell)")
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    faces = ds["face_nodes"].values.astype(np.int64)
    corners = np.unique(faces)
    renumber = -np.ones(ds.sizes["node"], np.int64)
    renumber[corners] = np.arange(corners.size)
    cells = [("triangle", renumber[faces])]
    cell_names = [n for n, v in ds.data_vars.items() if v.dims == ("time", "cell")]
    entries = []
    for k, t in enumerate(ds["time"].values):
        frame = ds.isel(time=k)
        points = np.column_stack([frame["x"].values[corners], frame["y"].values[corners], np.zeros(corners.size)])
        velocity = np.column_stack([frame["vx"].values[corners], frame["vy"].values[corners], np.zeros(corners.size)])
        point_data = {
            "velocity": velocity,
            "X": ds["X"].values[corners],
            "Y": ds["Y"].values[corners],
            "border_distance": ds["border_distance"].values[corners],
        }
        cell_data = {name: [frame[name].values] for name in cell_names}
        name = f"{stem}_{k:04d}.vtu"
        meshio.write(directory / name, meshio.Mesh(points, cells, point_data=point_data, cell_data=cell_data))
        entries.append(f'    <DataSet timestep="{float(t):.6g}" group="" part="0" file="{name}"/>')
    pvd = directory / f"{stem}.pvd"
    pvd.write_text(
        '<?xml version="1.0"?>\n<VTKFile type="Collection" version="0.1">\n  <Collection>\n'
        + "\n".join(entries)
        + "\n  </Collection>\n</VTKFile>\n"
    )
    return pvd
