"""Simulation Datasets on disk (netCDF-4 through h5netcdf), following the CF conventions.

Every file written here carries the global attributes ``Conventions`` and ``history``
(when, which woundflow version, which command), and its variables carry UDUNITS unit strings
(stresses are in units of the shear modulus mu: unit ``"1"``, long name ``"... / mu"``).
"""

from __future__ import annotations

import shlex
import sys
from datetime import UTC, datetime
from pathlib import Path

import xarray as xr

__all__ = ["save_dataset", "load_dataset", "cf_attributes", "CF_VERSION"]

CF_VERSION = "CF-1.8"


def _command_line() -> str:
    """The command that is running, as a user would type it."""
    argv = list(sys.argv)
    if argv and Path(argv[0]).name in {"woundflow", "__main__.py"}:
        return shlex.join(["woundflow", *argv[1:]])
    return "Python API"


def cf_attributes(ds: xr.Dataset, command: str | None = None) -> xr.Dataset:
    """A copy of ``ds`` with the CF global attributes.

    Simulated time is elapsed time (h since the wound was made), not calendar time, so it
    carries no ``standard_name: time`` (that asks for a reference date).

    Args:
        ds: Any woundflow Dataset.
        command: What produced it, for ``history`` (default: the running command line).

    Returns:
        The Dataset with ``Conventions``, ``history`` (a new line appended to any existing
        one) and ``source``.
    """
    from woundflow import __version__

    out = ds.copy()
    stamp = datetime.now(UTC).strftime("%Y-%m-%dT%H:%M:%SZ")
    line = f"{stamp} woundflow {__version__}: {command or _command_line()}"
    previous = str(out.attrs.get("history", "")).strip()
    out.attrs["Conventions"] = CF_VERSION
    out.attrs["history"] = f"{previous}\n{line}" if previous else line
    out.attrs.setdefault("source", f"woundflow {__version__}")
    return out


def save_dataset(ds: xr.Dataset, path: str | Path, command: str | None = None) -> Path:
    """Write a Dataset to ``path`` (netCDF-4) with the CF attributes; returns the path."""
    path = Path(path)
    cf_attributes(ds, command).to_netcdf(path, engine="h5netcdf", invalid_netcdf=False)
    return path


def load_dataset(path: str | Path) -> xr.Dataset:
    """Read a Dataset written by :func:`save_dataset` into memory."""
    with xr.open_dataset(Path(path), engine="h5netcdf") as ds:
        return ds.load()
