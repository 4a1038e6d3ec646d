"""Simulation Datasets on disk (netCDF-4 through h5netcdf)."""

from __future__ import annotations

from pathlib import Path

import xarray as xr

__all__ = ["save_dataset", "load_dataset"]


def save_dataset(ds: xr.Dataset, path: str | Path) -> Path:
    """Write a simulation Dataset to ``path`` (netCDF); returns the path."""
    path = Path(path)
    ds.to_netcdf(path, engine="h5netcdf", invalid_netcdf=False)
    return path


def load_dataset(path: str | Path) -> xr.Dataset:
    """Read a Dataset written by :func:`save_dataset` into memory."""
    with xr.open_dataset(Path(path), engine="h5netcdf") as ds:
        return ds.load()
