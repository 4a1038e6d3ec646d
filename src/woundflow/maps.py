"""Parameter maps: closure time, onset time and their ratio over 2D slices (`Fig6`).

Section 3.5 of the paper fixes gamma = 0.02 and zeta = 0.015 (the ``reference``
preset of `Fig7-ref`) and maps, for each simulation, the closure time, the time at
which a region of negative areal strain rate first appears (onset), and their ratio
onset / closure, over beta against eta (at k_h = 0.5) and beta against k_h; it also
sweeps zeta. :func:`parameter_map` computes one slice on the sweep engine
(resumable, local or Dask) and returns it as an ``xarray.Dataset``; :func:`plot_map`
draws the three heatmaps with the base values framed in red, as in `Fig6`.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Sequence

import numpy as np
import xarray as xr

from woundflow.errors import ParameterError
from woundflow.io.datasets import save_dataset
from woundflow.params import Params, parameter_attrs, preset
from woundflow.sweeps.engine import sweep
from woundflow.sweeps.grid import parse_values

__all__ = ["MapSlice", "PAPER_MAPS", "parameter_map", "plot_map", "paper_maps", "OUTCOMES"]

#: Outcomes drawn in a map: variable -> (label, colormap).
OUTCOMES: dict[str, tuple[str, str]] = {
    "closure_time": ("closure time (h)", "viridis"),
    "onset_time": ("constriction onset time (h)", "magma"),
    "onset_ratio": ("onset time / closure time", "coolwarm"),
}


@dataclass(frozen=True)
class MapSlice:
    """One slice of parameter space: x (and optionally y) axes over a base preset.

    Attributes:
        name: Folder name of the slice.
        x: (parameter, values) along x.
        y: (parameter, values) along y, or None for a 1D sweep.
        base: Preset the other parameters come from.
        overrides: Changes to the preset.
    """

    name: str
    x: tuple[str, tuple[float, ...]]
    y: tuple[str, tuple[float, ...]] | None = None
    base: str = "reference"
    overrides: dict[str, float] = field(default_factory=dict)


#: The slices of section 3.5 / `Fig6` (base ``reference``: gamma 0.02, zeta 0.015,
#: beta 0.01, eta 25, k_h 0.5). The paper does not list the map ranges; these cover
#: the fitted ranges of appendix `Sec.Fitting` and the k_h values of `Fig7-kH`.
PAPER_MAPS: tuple[MapSlice, ...] = (
    MapSlice("beta-eta", ("beta", parse_values("0:0.05:0.005")), ("eta", parse_values("0:100:10")),
             overrides={"k_h": 0.5}),
    MapSlice("beta-k_h", ("beta", parse_values("0:0.05:0.005")), ("k_h", parse_values("0.2:0.8:0.1"))),
    MapSlice("zeta", ("zeta", parse_values("0:0.05:0.005"))),
)


def parameter_map(
    base: Params,
    x: tuple[str, Sequence[float]],
    y: tuple[str, Sequence[float]] | None,
    out_dir: str | Path,
    *,
    t_end: float = 120.0,
    **options: Any,
) -> xr.Dataset:
    """Closure time, onset time and onset/closure over a 1D or 2D slice.

    Args:
        base: Parameters not on the axes.
        x: (name, values) of the x axis.
        y: (name, values) of the y axis, or None.
        out_dir: Output folder (``results.sqlite``, ``results.csv``, ``map.nc``).
        t_end: Simulated time (h); points not closed by then have NaN closure time.
        **options: For :func:`woundflow.sweeps.sweep` (workers, scheduler, n_cells, ...).

    Returns:
        Dataset with dims (y, x) (or (x,)) and variables ``closure_time``,
        ``onset_time``, ``onset_ratio``, ``failed``; attrs carry the base parameters.
    """
    axes = {x[0]: tuple(x[1])}
    if y is not None:
        if y[0] == x[0]:
            raise ParameterError(f"x and y must be different parameters, got {x[0]!r} twice")
        axes = {y[0]: tuple(y[1]), x[0]: tuple(x[1])}
    out_dir = Path(out_dir)
    result = sweep(base, out_dir, axes=axes, t_end=t_end, **options)
    table = result.table
    dims = [y[0], x[0]] if y is not None else [x[0]]
    shape = tuple(len(axes[d]) for d in dims)
    coords = {d: (d, np.asarray(axes[d], float), parameter_attrs(d)) for d in dims}
    data = {}
    for name, (label, _) in OUTCOMES.items():
        values = table[name].to_numpy(float) if name in table else np.full(len(table), np.nan)
        data[name] = (dims, values.reshape(shape), {"long_name": label, "units": "h" if "time" in name else "1"})
    data["failed"] = (dims, (table["status"] == "failed").to_numpy().astype("int8").reshape(shape),
                      {"long_name": "simulation failed"})
    ds = xr.Dataset(data, coords=coords)
    # The swept parameters are coordinates: the base values of those would only mislead.
    ds.attrs.update({name: value for name, value in base.as_attrs().items() if name not in dims})
    ds.attrs["t_end"] = float(t_end)
    ds.attrs["x"] = x[0]
    ds.attrs["y"] = y[0] if y is not None else ""
    save_dataset(ds, out_dir / "map.nc")
    return ds


def plot_map(ds: xr.Dataset, mark: dict[str, float] | None = None, title: str | None = None):
    """The `Fig6` panels: closure time, onset time and their ratio.

    Args:
        ds: A map from :func:`parameter_map`.
        mark: Values to frame in red (default: the base parameters on the axes).
        title: Figure title.
    """
    import matplotlib.pyplot as plt
    from matplotlib.patches import Rectangle

    x, y = ds.attrs["x"], ds.attrs.get("y") or None
    mark = {n: ds.attrs[n] for n in (x, y) if n and n in ds.attrs} if mark is None else mark
    fig, axes = plt.subplots(1, 3, figsize=(15, 4.2), constrained_layout=True)
    xs = ds[x].to_numpy()
    for ax, (name, (label, cmap)) in zip(axes, OUTCOMES.items()):
        values = ds[name].to_numpy()
        if y is None:
            ax.plot(xs, values, "o-")
            ax.set(xlabel=x, ylabel=label)
            if x in mark:
                ax.axvline(mark[x], color="red", lw=1)
            continue
        ys = ds[y].to_numpy()
        current = plt.get_cmap(cmap).with_extremes(bad="lightgray")
        mesh = ax.pcolormesh(xs, ys, np.ma.masked_invalid(values), shading="nearest", cmap=current)
        fig.colorbar(mesh, ax=ax, label=label)
        ax.set(xlabel=x, ylabel=y, title=label)
        _frame(ax, xs, ys, mark.get(x), mark.get(y), Rectangle)
    shown = ", ".join(f"{n}={ds.attrs[n]:g}" for n in ("beta", "zeta", "eta", "k_h", "gamma")
                      if n not in (x, y))
    fig.suptitle(f"{title + ': ' if title else ''}{shown}; gray: not closed / no onset by "
                 f"t = {ds.attrs.get('t_end', float('nan')):g} h", fontsize=10)
    return fig


def _on_axis(values: np.ndarray, value: float | None) -> float | None:
    if value is None or values.size == 0:
        return None
    hits = np.flatnonzero(np.isclose(values, value, rtol=1e-9, atol=1e-12))
    return float(values[hits[0]]) if hits.size else None


def _frame(ax, xs: np.ndarray, ys: np.ndarray, x_mark: float | None, y_mark: float | None, Rectangle) -> None:
    """Red frame (`Fig6`): the cell of the marked values, or their column / row if only one is on the grid."""
    x_mark, y_mark = _on_axis(xs, x_mark), _on_axis(ys, y_mark)
    if x_mark is None and y_mark is None:
        return
    dx = np.diff(xs).min() if xs.size > 1 else 1.0
    dy = np.diff(ys).min() if ys.size > 1 else 1.0
    x0, width = (x_mark - dx / 2, dx) if x_mark is not None else (xs.min() - dx / 2, np.ptp(xs) + dx)
    y0, height = (y_mark - dy / 2, dy) if y_mark is not None else (ys.min() - dy / 2, np.ptp(ys) + dy)
    ax.add_patch(Rectangle((x0, y0), width, height, fill=False, edgecolor="red", lw=2))


def save_map_figure(ds: xr.Dataset, path: str | Path, title: str | None = None) -> Path:
    """Draw :func:`plot_map` into ``path`` (PNG/PDF/SVG by extension)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig = plot_map(ds, title=title)
    path = Path(path)
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def paper_maps(out_dir: str | Path, *, t_end: float = 120.0, figures: bool = True,
               **options: Any) -> dict[str, xr.Dataset]:
    """Run the slices of :data:`PAPER_MAPS` into ``out_dir/NAME`` (with ``map.png``)."""
    out_dir = Path(out_dir)
    maps = {}
    for item in PAPER_MAPS:
        base = preset(item.base, **item.overrides)
        ds = parameter_map(base, item.x, item.y, out_dir / item.name, t_end=t_end,
                           description=f"map {item.name}", **options)
        if figures:
            save_map_figure(ds, out_dir / item.name / "map.png", title=item.name)
        maps[item.name] = ds
    return maps
