"""The overview figure of one run (``woundflow simulate --plot``), in the style of the paper figures."""

from __future__ import annotations

import math
from typing import Literal

import numpy as np
import xarray as xr
from matplotlib.figure import Figure
from matplotlib.lines import Line2D

from woundflow.plots._common import (
    FULL_WIDTH,
    as_dataset,
    centred_limits,
    field_values,
    new_figure,
    parameter_summary,
    profile_panel,
    profile_time_indices,
    set_map_limits,
    space_time_map,
)
from woundflow.plots.style import axis_label, publication_style

__all__ = ["overview_figure"]


def _radius_and_front_velocity(ax, ds: xr.Dataset) -> None:
    """R(t) (left axis) and the inward front velocity (right axis), closure and onset marked."""
    time = np.asarray(ds["time"].values, dtype=float)
    (radius,) = ax.plot(time, ds["R"].values, color="k")
    twin = ax.twinx()
    (front,) = twin.plot(time, -field_values(ds, "v")[:, 0], color="0.45", linestyle="--")
    ax.set_xlabel(axis_label("time"))
    ax.set_ylabel(axis_label("R"))
    twin.set_ylabel("inward front velocity (µm/h)", color="0.3")
    twin.tick_params(axis="y", colors="0.3")
    twin.spines["right"].set_visible(True)  # the publication style hides right spines; this axis needs one
    handles, names = [radius, front], ["gap radius R", "front velocity"]
    marks: tuple[tuple[str, str, Literal["-", ":"]], ...] = (
        ("closure", "closure_time", "-"),
        ("onset", "onset_time", ":"),
    )
    for name, key, style in marks:
        value = float(ds.attrs.get(key, math.nan))
        if math.isfinite(value):
            ax.axvline(value, color="0.2", linewidth=0.8, linestyle=style)
            handles.append(Line2D([], [], color="0.2", linewidth=0.8, linestyle=style))
            names.append(f"{name} {value:.1f} h")
    if not math.isfinite(float(ds.attrs.get("closure_time", math.nan))):
        names.append(f"not closed by {time[-1]:g} h")
        handles.append(Line2D([], [], linestyle="none"))
    # the legend sits under the axes, where it covers no curve
    ax.legend(handles, names, loc="upper center", bbox_to_anchor=(0.5, -0.22), ncol=2, fontsize="small")
    ax.set_title("gap radius and front velocity")


def overview_figure(ds: xr.Dataset) -> Figure:
    """R(t) with the front velocity, inward velocity profiles, and the areal-rate map of one run.

    Args:
        ds: A simulation Dataset (:func:`woundflow.simulate`).

    Returns:
        The Figure (three panels, the parameters in the title).
    """
    ds = as_dataset(ds, "overview_figure")
    with publication_style():
        fig = new_figure(FULL_WIDTH * 1.35, 2.9)
        axes = fig.subplots(1, 3, gridspec_kw={"width_ratios": [1.0, 1.0, 1.15]})
        _radius_and_front_velocity(axes[0], ds)
        profile_panel(axes[1], ds, "v", profile_time_indices(ds), sign=-1.0, legend=True)
        axes[1].set_ylabel(axis_label("velocity"))
        axes[1].set_title("velocity profiles")
        areal = field_values(ds, "areal_rate")
        mesh = space_time_map(axes[2], ds, areal, *centred_limits([areal]))
        set_map_limits(axes[2:], [ds])
        axes[2].set_xlabel(axis_label("r"))
        axes[2].set_ylabel(axis_label("time"))
        fig.colorbar(mesh, ax=axes[2], extend="both", label=axis_label("areal_rate"))
        axes[2].set_title("areal strain rate")
        fig.suptitle(parameter_summary(ds))
    return fig
