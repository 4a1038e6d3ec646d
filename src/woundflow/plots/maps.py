"""The parameter-map figure (`Fig6`): closure time, onset time and their ratio over a slice."""

from __future__ import annotations

from pathlib import Path

import matplotlib as mpl
import numpy as np
import xarray as xr
from matplotlib.figure import Figure
from matplotlib.patches import Patch, Rectangle

from woundflow.maps import OUTCOMES as MAP_OUTCOME_LABELS
from woundflow.plots._common import FULL_WIDTH, new_figure
from woundflow.plots.style import FIELD_CMAP, publication_style

__all__ = ["MAP_OUTCOME_LABELS", "PARAMETER_LABELS", "plot_map", "save_map_figure"]

#: Axis labels (symbol and unit) of the parameters a map can sweep.
PARAMETER_LABELS: dict[str, str] = {
    "beta": r"planar fluidity $\beta$ (1/($\mu$ h))",
    "zeta": r"thickness fluidity $\zeta$ (1/($\mu$ h))",
    "eta": r"fiber modulus $\eta$ ($\mu$)",
    "k_h": r"fiber dispersion $k_H$",
    "gamma": r"growth rate $\gamma$ (1/h)",
    "mu": r"shear modulus $\mu$",
    "r0": r"gap radius $R_0$ (µm)",
    "r_out": r"outer radius $R_{out}$ (µm)",
}


#: Cells where the outcome is missing: hatched, never a colour of the scale.
_MISSING = {"closure_time": "not closed", "onset_time": "no onset", "onset_ratio": "not closed or no onset"}


def _on_axis(values: np.ndarray, value: float | None) -> float | None:
    if value is None or values.size == 0:
        return None
    hits = np.flatnonzero(np.isclose(values, value, rtol=1e-9, atol=1e-12))
    return float(values[hits[0]]) if hits.size else None


def _frame(ax, xs: np.ndarray, ys: np.ndarray, x_mark: float | None, y_mark: float | None) -> None:
    """Red frame (`Fig6`): the cell of the marked values, or their column / row if only one is on the grid."""
    x_mark, y_mark = _on_axis(xs, x_mark), _on_axis(ys, y_mark)
    if x_mark is None and y_mark is None:
        return
    dx = np.diff(xs).min() if xs.size > 1 else 1.0
    dy = np.diff(ys).min() if ys.size > 1 else 1.0
    x0, width = (x_mark - dx / 2, dx) if x_mark is not None else (xs.min() - dx / 2, np.ptp(xs) + dx)
    y0, height = (y_mark - dy / 2, dy) if y_mark is not None else (ys.min() - dy / 2, np.ptp(ys) + dy)
    ax.add_patch(Rectangle((x0, y0), width, height, fill=False, edgecolor="red", lw=1.5, gid="base-frame"))


def _cell_sizes(values: np.ndarray) -> np.ndarray:
    """Width of each cell of a (possibly uneven) axis, as pcolormesh's "nearest" shading draws it."""
    if values.size == 1:
        return np.ones(1)
    edges = np.concatenate(
        [
            [values[0] - (values[1] - values[0]) / 2],
            (values[1:] + values[:-1]) / 2,
            [values[-1] + (values[-1] - values[-2]) / 2],
        ]
    )
    return np.diff(edges)


def _heatmap(fig, ax, xs, ys, values, name: str, cmap) -> None:
    mesh = ax.pcolormesh(xs, ys, np.ma.masked_invalid(values), shading="nearest", cmap=cmap)
    fig.colorbar(mesh, ax=ax, label=MAP_OUTCOME_LABELS[name])
    # missing outcomes (not closed, no onset) are hatched cells: distinct from any value of the scale
    widths, heights = _cell_sizes(xs), _cell_sizes(ys)
    for j, i in zip(*np.nonzero(~np.isfinite(values)), strict=False):
        ax.add_patch(
            Rectangle(
                (xs[i] - widths[i] / 2, ys[j] - heights[j] / 2),
                widths[i],
                heights[j],
                facecolor="white",
                edgecolor="0.6",
                hatch="////",
                linewidth=0.0,
                gid="missing",
            )
        )


def plot_map(ds: xr.Dataset, mark: dict[str, float] | None = None, title: str | None = None) -> Figure:
    """The `Fig6` panels: closure time, onset time and their ratio over a 1D or 2D slice.

    One colour map (the package's sequential map) for all three; cells where an outcome is
    missing (not closed, or no onset, by ``t_end``) are hatched, so they never read as a
    small value. The base parameters are framed in red.

    Args:
        ds: A map from :func:`woundflow.maps.parameter_map`.
        mark: Values to frame in red (default: the base parameters on the axes).
        title: Figure title (default: "Fig6").

    Returns:
        The Figure.
    """
    x, y = ds.attrs["x"], ds.attrs.get("y") or None
    if mark is None:  # the base values of the swept parameters (map.nc keeps them as base_NAME)
        found = {n: ds.attrs.get(f"base_{n}", ds.attrs.get(n)) for n in (x, y) if n}
        mark = {n: float(v) for n, v in found.items() if v is not None}
    cmap = mpl.colormaps[FIELD_CMAP]
    xs = ds[x].to_numpy()
    with publication_style():
        fig = new_figure(FULL_WIDTH * 1.45, 2.7)
        axes = fig.subplots(1, 3)
        for ax, name in zip(axes, MAP_OUTCOME_LABELS, strict=False):
            values = ds[name].to_numpy() if name in ds else np.full(ds[x].shape, np.nan)
            ax.set_xlabel(PARAMETER_LABELS.get(x, x))
            ax.set_title(MAP_OUTCOME_LABELS[name])
            if y is None:
                ax.plot(xs, values, "o-", color="0.2")
                ax.set_ylabel(MAP_OUTCOME_LABELS[name])
                if x in mark:
                    ax.axvline(mark[x], color="red", lw=1)
                continue
            ys = ds[y].to_numpy()
            _heatmap(fig, ax, xs, ys, values, name, cmap)
            ax.set_ylabel(PARAMETER_LABELS.get(y, y))
            _frame(ax, xs, ys, mark.get(x), mark.get(y))
        shown = ", ".join(
            f"{n} = {ds.attrs[n]:g}"
            for n in ("beta", "zeta", "eta", "k_h", "gamma")
            if n not in (x, y) and n in ds.attrs
        )
        fig.suptitle(f"{title or 'Fig6'}: {shown}; to t = {ds.attrs.get('t_end', float('nan')):g} h")
        if y is not None:
            handles = [
                Patch(facecolor="white", edgecolor="0.55", hatch="////", label="not closed / no onset"),
                Patch(facecolor="none", edgecolor="red", label="base parameters"),
            ]
            fig.legend(handles=handles, loc="outside lower center", ncol=2)
    return fig


def save_map_figure(ds: xr.Dataset, path: str | Path, title: str | None = None) -> Path:
    """Draw :func:`plot_map` into ``path`` (PNG/PDF/SVG by extension)."""
    import matplotlib.pyplot as plt

    fig = plot_map(ds, title=title)
    path = Path(path)
    fig.savefig(path, dpi=150)
    plt.close(fig)
    return path
