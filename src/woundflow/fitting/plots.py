"""Figures of a fit: data against the model (`Fig3S`), error landscape, profiles, corner plot, posterior bands."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence

import numpy as np
import pandas as pd

from woundflow.fitting.objective import LayerObjective
from woundflow.params import Params

__all__ = ["plot_fit", "plot_landscape", "plot_profiles", "plot_corner", "plot_predictive"]


def plot_fit(objective: LayerObjective, params: Params, title: str | None = None):
    """Data against the fit (`Fig3S`): inward velocity against time, r/R(t) and r.

    Model lines are the simulated layers at the data times; markers are the data (at the
    measured radius where given, else at the simulated model-point radius).
    """
    import matplotlib.pyplot as plt

    obs = objective.observations
    sim = objective.simulate(params)
    t_index, l_index = objective._index
    fig, axes = plt.subplots(1, 3, figsize=(15, 4.5), constrained_layout=True)
    colors = plt.cm.viridis(np.linspace(0, 0.9, obs.n_layers))
    for layer in range(obs.n_layers):
        mask = obs.layer == layer + 1
        axes[0].plot(sim.time, sim.inward[:, layer], color=colors[layer], lw=1.5)
        axes[0].plot(obs.time[mask], obs.velocity[mask], "o", ms=3, color=colors[layer], label=f"L{layer + 1}")
    radius = np.where(np.isfinite(obs.radius), obs.radius, sim.radius[t_index, l_index])
    gap = sim.gap_radius[t_index]
    times = obs.times
    tcolors = plt.cm.plasma(np.linspace(0, 0.9, times.size))
    for k, t in enumerate(times):
        m = obs.time == t
        axes[1].plot(sim.radius[k] / sim.gap_radius[k], sim.inward[k], color=tcolors[k], lw=1)
        axes[1].plot(radius[m] / gap[m], obs.velocity[m], "o", ms=3, color=tcolors[k])
        axes[2].plot(sim.radius[k], sim.inward[k], color=tcolors[k], lw=1)
        axes[2].plot(radius[m], obs.velocity[m], "o", ms=3, color=tcolors[k])
    axes[0].set(xlabel="time (h)", ylabel="inward velocity (um/h)", title="layers (lines: model)")
    axes[0].legend(fontsize=7, ncol=2)
    axes[1].set(xlabel="r / R(t)", ylabel="inward velocity (um/h)", title="rescaled coordinate")
    axes[2].set(xlabel="r (um)", ylabel="inward velocity (um/h)", title="Eulerian coordinate")
    shown = ", ".join(f"{n}={getattr(params, n):.4g}" for n in ("beta", "zeta", "eta", "k_h", "gamma"))
    fig.suptitle(f"{title + ': ' if title else ''}{shown}", fontsize=10)
    return fig


def plot_landscape(grid: pd.DataFrame, free: Sequence[str]):
    """Error landscape in pairs of parameters: the minimum grid error over the others."""
    import matplotlib.pyplot as plt

    pairs = [(a, b) for i, a in enumerate(free) for b in free[i + 1 :]]
    ncols = min(4, len(pairs))
    nrows = math.ceil(len(pairs) / ncols)
    fig, axes = plt.subplots(nrows, ncols, figsize=(4 * ncols, 3.4 * nrows), constrained_layout=True, squeeze=False)
    ok = grid[grid["status"] == "done"].copy()
    ok["error"] = ok["error"].astype(float).replace(np.inf, np.nan)
    for ax, (a, b) in zip(axes.flat, pairs, strict=False):
        table = ok.groupby([b, a])["error"].min().unstack(a)
        mesh = ax.pcolormesh(
            table.columns.to_numpy(), table.index.to_numpy(), table.to_numpy(), shading="nearest", cmap="viridis_r"
        )
        best = ok.loc[ok["error"].idxmin()] if ok["error"].notna().any() else None
        if best is not None:
            ax.plot(best[a], best[b], "r*", ms=10)
        ax.set(xlabel=a, ylabel=b)
        fig.colorbar(mesh, ax=ax, label="min error (um/h)")
    for ax in list(axes.flat)[len(pairs) :]:
        ax.set_visible(False)
    return fig


def plot_profiles(profiles):
    """Profile likelihoods: 2 (nll - nll_min) against each free parameter, with the LR
    threshold, the interval (shaded) and the estimate; a non-identifiable parameter
    (a profile flat to a bound) is named so in its title.

    Args:
        profiles: A :class:`~woundflow.fitting.uncertainty.ProfileResult`.
    """
    import matplotlib.pyplot as plt

    names = list(profiles.intervals)
    ncols = min(4, len(names))
    nrows = math.ceil(len(names) / ncols)
    fig, axes = plt.subplots(nrows, ncols, figsize=(3.8 * ncols, 3.2 * nrows), constrained_layout=True, squeeze=False)
    for ax, name in zip(axes.flat, names, strict=False):
        part = profiles.table[profiles.table["parameter"] == name].sort_values("value")
        interval = profiles.intervals[name]
        ax.plot(part["value"], part["delta"], "o-", ms=3, color="C0")
        ax.axhline(profiles.threshold, color="C3", ls="--", lw=1, label=f"{interval['level']:.0%} threshold")
        ax.axvspan(interval["lower"], interval["upper"], color="C0", alpha=0.12)
        ax.axvline(interval["estimate"], color="k", lw=0.8)
        flag = "" if interval["identifiable"] else " (not identifiable)"
        ax.set(
            xlabel=name,
            ylabel="2 (nll - nll_min)",
            title=f"{name}{flag}",
            ylim=(-0.2, max(2.0 * profiles.threshold, 1.0)),
        )
    axes.flat[0].legend(fontsize=7)
    for ax in list(axes.flat)[len(names) :]:
        ax.set_visible(False)
    return fig


def plot_corner(samples: np.ndarray, names: Sequence[str], truths: Mapping[str, float] | None = None):
    """Corner plot of posterior draws: histograms on the diagonal, pair scatter below, with
    the 2.5/50/97.5 % quantiles (dashed) and optional reference values (red).

    Args:
        samples: Draws, shape (n, len(names)).
        names: Parameter names.
        truths: Values to mark (e.g. the truth of synthetic data, or the best fit).
    """
    import matplotlib.pyplot as plt

    k = len(names)
    fig, axes = plt.subplots(k, k, figsize=(2.4 * k + 0.6, 2.4 * k + 0.6), constrained_layout=True, squeeze=False)
    for i in range(k):
        for j in range(k):
            ax = axes[i, j]
            if j > i:
                ax.set_visible(False)
                continue
            if i == j:
                ax.hist(samples[:, i], bins=40, color="C0", histtype="stepfilled", alpha=0.6)
                for q in np.quantile(samples[:, i], [0.025, 0.5, 0.975]):
                    ax.axvline(q, color="k", ls="--", lw=0.8)
                ax.set_yticks([])
            else:
                ax.plot(samples[:, j], samples[:, i], ".", ms=1, alpha=0.25, color="C0", rasterized=True)
                if truths and names[i] in truths:
                    ax.axhline(truths[names[i]], color="C3", lw=0.8)
            if truths and names[j] in truths:
                ax.axvline(truths[names[j]], color="C3", lw=0.8)
            if i == k - 1:
                ax.set_xlabel(names[j])
            if j == 0 and i > 0:
                ax.set_ylabel(names[i])
    return fig


def plot_predictive(bands: pd.DataFrame, observations, title: str | None = None):
    """Posterior bands of the layer velocities (95 % of the model, lighter: with the
    observation noise) and the median, against the data.

    Args:
        bands: :func:`~woundflow.fitting.sampling.posterior_predictive` table.
        observations: The :class:`~woundflow.fitting.objective.LayerObservations`.
    """
    import matplotlib.pyplot as plt

    layers = sorted(bands["layer"].unique())
    fig, ax = plt.subplots(figsize=(7, 4.8), constrained_layout=True)
    colors = plt.cm.viridis(np.linspace(0, 0.9, len(layers)))
    for color, layer in zip(colors, layers, strict=True):
        part = bands[bands["layer"] == layer].sort_values("time")
        ax.fill_between(part["time"], part["pred_q2.5"], part["pred_q97.5"], color=color, alpha=0.12, lw=0)
        ax.fill_between(part["time"], part["q2.5"], part["q97.5"], color=color, alpha=0.35, lw=0)
        ax.plot(part["time"], part["q50"], color=color, lw=1.2)
        mask = observations.layer == layer
        ax.plot(observations.time[mask], observations.velocity[mask], "o", ms=3, color=color, label=f"L{layer}")
    ax.set(
        xlabel="time (h)",
        ylabel="inward velocity (um/h)",
        title=title or "posterior: 95 % band of the model (dark), with noise (light)",
    )
    ax.legend(fontsize=7, ncol=2)
    return fig
