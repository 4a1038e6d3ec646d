"""Figures of the experimental analysis (matplotlib, Agg backend).

* :func:`plot_layers`: radial position and inward velocity of each layer over time
  (`Fig1` a,b) and the layer-mean velocity and deviation angle (`Fig1S` c);
* :func:`plot_strain_maps`: `Fig2` maps of the isotropic and extension-contraction rates
  (colour: magnitude; bars: principal direction of extension);
* :func:`plot_azimuthal`: ring averages of the strain rates against radius;
* :func:`plot_border`: gap radius and circularity over time (`Fig1S` b).

Each returns the :class:`matplotlib.figure.Figure`; ``path`` saves it.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402
import xarray as xr  # noqa: E402

__all__ = ["plot_layers", "plot_strain_maps", "plot_azimuthal", "plot_border"]


def _save(fig: plt.Figure, path: str | Path | None) -> plt.Figure:
    if path is not None:
        fig.savefig(Path(path), dpi=130, bbox_inches="tight")
    return fig


def plot_layers(table: pd.DataFrame, path: str | Path | None = None) -> plt.Figure:
    """Layer radius and inward velocity vs time, and per-layer means of velocity and angle."""
    fig, axes = plt.subplots(1, 3, figsize=(14, 4))
    layers = sorted(table["layer"].unique())
    colors = plt.cm.viridis(np.linspace(0, 0.9, len(layers)))
    for color, layer in zip(colors, layers):
        rows = table[table["layer"] == layer]
        axes[0].plot(rows["time"], rows["radius"], color=color, label=f"L{layer}")
        axes[1].plot(rows["time"], rows["velocity"], color=color)
    axes[0].set(xlabel="time (h)", ylabel="mean radial position (um)", title="layer position")
    axes[1].set(xlabel="time (h)", ylabel="inward radial velocity (um/h)", title="layer velocity")
    axes[0].legend(fontsize=7, ncol=2)
    means = table.groupby("layer")[["velocity", "deviation_angle"]].mean()
    ax = axes[2]
    ax.bar(means.index - 0.2, means["velocity"], width=0.4, color="tab:blue", label="velocity")
    ax.set(xlabel="layer", ylabel="mean inward velocity (um/h)", title="Fig1S c")
    twin = ax.twinx()
    twin.bar(means.index + 0.2, means["deviation_angle"], width=0.4, color="tab:orange", label="deviation angle")
    twin.set_ylabel("mean deviation angle (deg)")
    ax.set_xticks(list(means.index))
    fig.tight_layout()
    return _save(fig, path)


def plot_strain_maps(rates: xr.Dataset, time: float, path: str | Path | None = None, *,
                     stride: int | None = None) -> plt.Figure:
    """`Fig2` maps at one time: iso_rate and ext_rate in colour, extension direction as bars."""
    frame = rates.sel(time=time, method="nearest")
    x = frame["x"].to_numpy()
    y = frame["y"].to_numpy()
    extent = (x[0], x[-1], y[-1], y[0])
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.8))
    iso = frame["iso_rate"].to_numpy()
    lim = np.nanmax(np.abs(iso)) if np.isfinite(iso).any() else 1.0
    im = axes[0].imshow(iso, extent=extent, cmap="RdBu_r", vmin=-lim, vmax=lim)
    fig.colorbar(im, ax=axes[0], label="(lambda1 + lambda2)/2 (1/h)")
    ext = frame["ext_rate"].to_numpy()
    im = axes[1].imshow(ext, extent=extent, cmap="magma")
    fig.colorbar(im, ax=axes[1], label="(lambda1 - lambda2)/2 (1/h)")
    step = stride or max(1, len(x) // 25)
    X, Y = np.meshgrid(x[::step], y[::step])
    phi = np.radians(frame["principal_angle"].to_numpy()[::step, ::step])
    size = ext[::step, ::step] / (np.nanmax(ext) or 1.0)
    axes[1].quiver(X, Y, size * np.cos(phi), size * np.sin(phi), headwidth=0, headlength=0, headaxislength=0,
                   pivot="middle", color="cyan", angles="xy")
    for ax, title in zip(axes, ("isotropic rate", "extension-contraction")):
        ax.set(xlabel="x (um)", ylabel="y (um)", title=f"{title}, t = {float(frame['time']):g} h")
    fig.tight_layout()
    return _save(fig, path)


def plot_azimuthal(profiles: xr.Dataset, path: str | Path | None = None,
                   model: dict[str, np.ndarray] | None = None) -> plt.Figure:
    """Ring averages of areal_rate and radial_extension vs radius (up to 8 times shown).

    ``model`` may give arrays (time, radius) of the simulated ``areal_rate`` (and
    ``radial_extension``) at the same rings, drawn dashed.
    """
    fig, axes = plt.subplots(1, 2, figsize=(11, 4))
    shown = np.unique(np.linspace(0, profiles.sizes["time"] - 1, min(8, profiles.sizes["time"])).astype(int))
    colors = plt.cm.plasma(np.linspace(0, 0.9, shown.size))
    for k, color in zip(shown, colors):
        t = float(profiles["time"][k])
        axes[0].plot(profiles["radius"], profiles["areal_rate"][k], color=color, label=f"{t:g} h")
        axes[1].plot(profiles["radius"], profiles["radial_extension"][k], color=color)
        if model is not None:
            axes[0].plot(profiles["radius"], model["areal_rate"][k], "--", color=color, lw=0.8)
            if "radial_extension" in model:
                axes[1].plot(profiles["radius"], model["radial_extension"][k], "--", color=color, lw=0.8)
    axes[0].axhline(0, color="k", lw=0.5)
    axes[1].axhline(0, color="k", lw=0.5)
    axes[0].set(xlabel="distance from the gap center (um)", ylabel="areal rate tr D (1/h)")
    axes[1].set(xlabel="distance from the gap center (um)", ylabel="(D_rr - D_thth)/2 (1/h)")
    axes[0].legend(fontsize=7)
    fig.tight_layout()
    return _save(fig, path)


def plot_border(table: pd.DataFrame, path: str | Path | None = None) -> plt.Figure:
    """Equivalent radius and circularity of the gap over time (`Fig1S` b)."""
    fig, axes = plt.subplots(1, 2, figsize=(10, 3.8))
    axes[0].plot(table["time"], table["equivalent_radius"], "o-", ms=3)
    axes[0].set(xlabel="time (h)", ylabel="equivalent radius (um)", title="gap border")
    closure = table.attrs.get("closure_time", np.nan)
    if np.isfinite(closure):
        axes[0].axvline(closure, color="k", ls="--", lw=0.8, label=f"closure {closure:g} h")
        axes[0].legend()
    axes[1].plot(table["time"], table["circularity"], "o-", ms=3, color="tab:green")
    axes[1].set(xlabel="time (h)", ylabel="circularity 4 pi A / P^2", ylim=(0, 1.1))
    fig.tight_layout()
    return _save(fig, path)
