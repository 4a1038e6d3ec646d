"""The explorer's on-demand 2D view: one :func:`woundflow.simulate2d` run and what the page draws of it.

The 2D model (`2Dsystem`, `2DIC`, `2DBC`) closes a gap of any shape; the page shows the border
at several times over the areal rate div v of every triangle at a chosen time. A run takes
seconds to minutes (it depends on the resolution), so the page runs it on request in a thread
and shows its progress; a breakdown (loss of ellipticity, border instability) ends the run
with the frames before it and its message (``on_breakdown="truncate"``).
"""

from __future__ import annotations

import importlib.util
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
import xarray as xr

from woundflow.errors import ParameterError, SolverError

__all__ = ["AVAILABLE", "RESOLUTIONS", "DEFAULT_GAP", "Run2D", "simulate_view", "cells_at", "borders"]

#: Whether the 2D solver and its extra (``woundflow[2d]``: triangle, shapely, scikit-fem) are installed.
AVAILABLE: bool = all(
    importlib.util.find_spec(name) is not None for name in ("woundflow.solvers.twod", "triangle", "shapely", "skfem")
)

#: Element sizes at the gap border the page offers (um): label -> resolution.
RESOLUTIONS: dict[str, float] = {
    "coarse (80 μm)": 80.0,
    "medium (40 μm)": 40.0,
    "fine (25 μm, simulate2d's default)": 25.0,
}

#: The gap the page proposes: an ellipse of the circular gap's area (935 x 765 ~ 850^2 um^2).
DEFAULT_GAP = "ellipse:a=935,b=765"


@dataclass
class Run2D:
    """A 2D run for the page: its Dataset (None if it could not start) and what ended it early."""

    gap: str
    resolution: float
    ds: xr.Dataset | None = None
    message: str | None = None

    @property
    def closure_time(self) -> float:
        """Closure time (h; NaN if not closed)."""
        return float(self.ds.attrs.get("closure_time", np.nan)) if self.ds is not None else np.nan


def simulate_view(
    values: dict[str, Any],
    gap: str,
    t_end: float,
    resolution: float,
    progress: Callable[[float, float], None] | None = None,
) -> Run2D:
    """Run :func:`woundflow.simulate2d` for the page; errors become the run's message.

    Args:
        values: Parameter values (CONVENTIONS.md names).
        gap: Gap shape in the command-line form (``ellipse:a=935,b=765``, ``fourier:n=3,eps=0.05``, ...).
        t_end: Final time (h).
        resolution: Element size at the gap border (um).
        progress: Called as ``progress(t, equivalent_radius)`` while the run advances.
    """
    from woundflow.params import Params
    from woundflow.solvers.twod import simulate2d

    run = Run2D(gap=gap, resolution=float(resolution))
    try:
        run.ds = simulate2d(
            Params(**values),
            gap,
            t_end=float(t_end),
            resolution=float(resolution),
            progress=progress or False,
            on_breakdown="truncate",
        )
        if run.ds.attrs.get("breakdown"):
            run.message = f"SolverError: {run.ds.attrs['breakdown']}"
    except (ParameterError, SolverError) as exc:
        run.message = f"{type(exc).__name__}: {exc}"
    return run


def cells_at(ds: xr.Dataset, time: float) -> dict[str, Any]:
    """Triangles (current corner positions) and their areal rate at the output time nearest ``time``.

    Returns:
        ``{"time": t, "xs": [...], "ys": [...], "areal_rate": ...}``: one 3-point list per cell.
    """
    index = int(np.abs(ds["time"].values - float(time)).argmin())
    corners = np.asarray(ds["face_nodes"].values, dtype=int)
    x = np.asarray(ds["x"].values[index], dtype=float)[corners]
    y = np.asarray(ds["y"].values[index], dtype=float)[corners]
    return {
        "time": float(ds["time"].values[index]),
        "xs": list(x),
        "ys": list(y),
        "areal_rate": np.asarray(ds["areal_rate"].values[index], dtype=float),
    }


def borders(ds: xr.Dataset, n: int = 6) -> dict[str, list]:
    """The closed gap border at ``n`` output times spread over the run (first and last included)."""
    times = np.asarray(ds["time"].values, dtype=float)
    picks = np.unique(np.linspace(0, times.size - 1, min(n, times.size)).round().astype(int))
    bx, by = ds["border_x"].values, ds["border_y"].values
    return {
        "xs": [np.append(bx[i], bx[i][0]) for i in picks],
        "ys": [np.append(by[i], by[i][0]) for i in picks],
        "time": [float(times[i]) for i in picks],
    }
