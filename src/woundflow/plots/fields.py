"""Space-time maps and profiles of strain rates and of the mechanical state.

Strain rates (`Fig4`, `Fig5`): the velocity gradient splits as
grad v = Gamma_g + Gamma_e + Gamma_D, i.e. dv/dr = gamma + gamma_er + gamma_Dr,
v/r = gamma + gamma_eth + gamma_Dth, areal dv/dr + v/r = 2 gamma + (gamma_er + gamma_eth)
+ (gamma_Dr + gamma_Dth). The figures show, for the radial, circumferential and areal
components (rows), the fluidic (left), elastic (middle) and total (right) rates.

Mechanical state (`Fig4S`, `FigS5`): strains (elastic stretches f_er, f_eth, the areal
stretch f_er f_eth and the thickness stretch f_ez), stresses sigma_rr, sigma_thth and their
isotropic and deviatoric parts.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import xarray as xr
from matplotlib.figure import Figure
from matplotlib.ticker import MaxNLocator

from woundflow.plots._common import (
    FULL_WIDTH,
    as_dataset,
    as_runs,
    centred_limits,
    field_values,
    new_figure,
    profile_panel,
    profile_time_indices,
    robust_limits,
    run_subfigures,
    set_map_limits,
    space_time_map,
)
from woundflow.plots.style import axis_label, publication_style

__all__ = [
    "STRAIN_RATE_GRID",
    "MECHANICAL_STATE_GRID",
    "strain_rate_maps",
    "strain_rate_profiles",
    "mechanical_state_maps",
    "mechanical_state_profiles",
]

#: Rows radial, circumferential, areal; columns fluidic, elastic, total (`Fig4`).
STRAIN_RATE_GRID: tuple[tuple[str, str, str], ...] = (
    ("gamma_Dr", "gamma_er", "dv_dr"),
    ("gamma_Dth", "gamma_eth", "v_over_r"),
    ("gamma_D_areal", "gamma_e_areal", "areal_rate"),
)
STRAIN_RATE_COLUMNS = ("fluidic", "elastic", "total")
STRAIN_RATE_ROWS = ("radial", "circumferential", "areal")

#: Columns: strains (radial, circumferential), areal and thickness stretches, stresses,
#: isotropic/deviatoric stress (`Fig4S`).
MECHANICAL_STATE_GRID: tuple[tuple[str, ...], ...] = (
    ("f_er", "f_e_areal", "sigma_rr", "sigma_iso"),
    ("f_eth", "f_ez", "sigma_thth", "sigma_dev"),
)
MECHANICAL_STATE_COLUMNS = ("strains", "areal / thickness", "stresses", "iso. / dev. parts")


def _title(fig, label: str, ds: xr.Dataset, multiple: bool, index: int) -> None:
    from woundflow.plots._common import parameter_summary

    prefix = f"({chr(ord('a') + index)}) " if multiple else ""
    fig.suptitle(f"{prefix}{label}: {parameter_summary(ds)}", fontsize=8.5)


def strain_rate_maps(runs: xr.Dataset | Mapping[str, xr.Dataset]) -> Figure:
    """Space-time maps of the strain rates and their fluidic and elastic parts (`Fig4`, `Fig5`).

    Per run a 3 x 3 grid: rows radial, circumferential, areal; columns fluidic
    (gamma_D), elastic (gamma_e), total (from the velocity). Horizontal axis the current
    radius r (the coloured region starts at the gap border R(t)), vertical axis time.
    Panels of a row share one colour scale (2-98 % of the values, symmetric about 0
    so that mid-grey is 0, darker contraction, lighter extension), the same for every run,
    so that runs compare directly; a black line marks 0.

    Args:
        runs: A simulation Dataset or a mapping label -> Dataset (stacked, (a), (b), ...).

    Returns:
        The Figure.
    """
    items = [(label, as_dataset(ds, "strain_rate_maps")) for label, ds in as_runs(runs)]
    row_limits = [centred_limits([field_values(ds, n) for _, ds in items for n in names]) for names in STRAIN_RATE_GRID]
    with publication_style():
        fig = new_figure(FULL_WIDTH, 0.3 + 4.6 * len(items))
        for index, (sub, (label, ds)) in enumerate(zip(run_subfigures(fig, len(items)), items, strict=False)):
            _title(sub, label, ds, len(items) > 1, index)
            axes = sub.subplots(3, 3, sharex=True, sharey=True)
            for row, names in enumerate(STRAIN_RATE_GRID):
                values = [field_values(ds, n) for n in names]
                vmin, vmax = row_limits[row]
                for col, (name, z) in enumerate(zip(names, values, strict=False)):
                    mesh = space_time_map(axes[row, col], ds, z, vmin, vmax)
                    axes[row, col].set_title(axis_label(name), fontsize=7.5)
                cbar = sub.colorbar(mesh, ax=axes[row, :], extend="both", shrink=0.9, pad=0.01)
                cbar.set_label(f"{STRAIN_RATE_ROWS[row]} rate (1/h)")
                axes[row, 0].set_ylabel(axis_label("time"))
            set_map_limits(axes, [ds])
            for col in range(3):
                axes[-1, col].set_xlabel(axis_label("r"))
                axes[0, col].annotate(
                    STRAIN_RATE_COLUMNS[col], (0.5, 1.22), xycoords="axes fraction", ha="center", fontweight="bold"
                )
    return fig


def strain_rate_profiles(runs: xr.Dataset | Mapping[str, xr.Dataset], times: Sequence[float] | None = None) -> Figure:
    """Profiles over r of the strain rates and their parts at chosen times (`Fig4`, `Fig5`).

    Same grid as :func:`strain_rate_maps`; one curve per time, panels of a row share y.

    Args:
        runs: A simulation Dataset or a mapping label -> Dataset.
        times: Output times (h); default 5 spread over the run.

    Returns:
        The Figure.
    """
    return _profile_grid(runs, times, STRAIN_RATE_GRID, STRAIN_RATE_COLUMNS, "strain_rate_profiles", share_rows=True)


def mechanical_state_maps(runs: xr.Dataset | Mapping[str, xr.Dataset]) -> Figure:
    """Space-time maps of strains, stresses and their iso/deviatoric parts (`Fig4S`, `FigS5`).

    Per run a 2 x 4 grid: elastic stretches f_er, f_eth; areal stretch f_er f_eth and
    thickness stretch f_ez = 1/(f_er f_eth); stresses sigma_rr, sigma_thth; isotropic
    (sigma_rr + sigma_thth)/2 and deviatoric (sigma_rr - sigma_thth)/2 stress. Each panel has
    its own colour bar, with one scale per variable for all runs, so that runs compare
    directly (the paper's control/treated pairs); a black line marks 1 for stretches and 0
    for stresses.

    Args:
        runs: A simulation Dataset or a mapping label -> Dataset.

    Returns:
        The Figure.
    """
    items = [(label, as_dataset(ds, "mechanical_state_maps")) for label, ds in as_runs(runs)]
    n_rows, n_cols = len(MECHANICAL_STATE_GRID), len(MECHANICAL_STATE_GRID[0])
    limits = {
        name: robust_limits([field_values(ds, name) for _, ds in items])
        for names in MECHANICAL_STATE_GRID
        for name in names
    }
    with publication_style():
        fig = new_figure(FULL_WIDTH, 0.3 + 3.3 * len(items))
        for index, (sub, (label, ds)) in enumerate(zip(run_subfigures(fig, len(items)), items, strict=False)):
            _title(sub, label, ds, len(items) > 1, index)
            axes = sub.subplots(n_rows, n_cols, sharex=True, sharey=True)
            for row, names in enumerate(MECHANICAL_STATE_GRID):
                for col, name in enumerate(names):
                    ax = axes[row, col]
                    vmin, vmax = limits[name]
                    mesh = space_time_map(
                        ax, ds, field_values(ds, name), vmin, vmax, level=1.0 if name.startswith("f_") else 0.0
                    )
                    cbar = sub.colorbar(mesh, ax=ax, extend="both", pad=0.01, aspect=15)
                    cbar.ax.tick_params(labelsize=6)
                    cbar.locator = MaxNLocator(5)
                    cbar.update_ticks()
                    ax.set_title(axis_label(name), fontsize=7.5)
                axes[row, 0].set_ylabel(axis_label("time"))
            set_map_limits(axes, [ds])
            for col in range(n_cols):
                axes[-1, col].set_xlabel(axis_label("r"))
                axes[0, col].annotate(
                    MECHANICAL_STATE_COLUMNS[col], (0.5, 1.22), xycoords="axes fraction", ha="center", fontweight="bold"
                )
    return fig


def mechanical_state_profiles(
    runs: xr.Dataset | Mapping[str, xr.Dataset], times: Sequence[float] | None = None
) -> Figure:
    """Profiles over r of strains, stresses and their parts at chosen times (`Fig4S`, `FigS5`).

    Args:
        runs: A simulation Dataset or a mapping label -> Dataset.
        times: Output times (h); default 5 spread over the run.

    Returns:
        The Figure.
    """
    return _profile_grid(
        runs, times, MECHANICAL_STATE_GRID, MECHANICAL_STATE_COLUMNS, "mechanical_state_profiles", share_rows=False
    )


def _profile_grid(runs, times, grid, column_titles, what: str, share_rows: bool) -> Figure:
    items = [(label, as_dataset(ds, what)) for label, ds in as_runs(runs)]
    n_rows, n_cols = len(grid), len(grid[0])
    with publication_style():
        fig = new_figure(FULL_WIDTH, 0.5 + 1.45 * n_rows * len(items))
        for index, (sub, (label, ds)) in enumerate(zip(run_subfigures(fig, len(items)), items, strict=False)):
            _title(sub, label, ds, len(items) > 1, index)
            indices = profile_time_indices(ds, times)
            axes = sub.subplots(n_rows, n_cols, sharex=True, sharey="row" if share_rows else False)
            for row, names in enumerate(grid):
                for col, name in enumerate(names):
                    ax = axes[row, col]
                    profile_panel(ax, ds, name, indices)
                    ax.set_ylabel(axis_label(name))
                    ax.set_xlabel(axis_label("r") if row == n_rows - 1 else "")
            for col in range(n_cols):
                axes[0, col].set_title(column_titles[col], fontweight="bold")
            handles, labels = axes[0, 0].get_legend_handles_labels()
            sub.legend(handles, labels, loc="outside lower center", ncol=len(labels))
    return fig
