"""Synthetic experiments from a simulation: cell tracks and PIV fields with noise.

They close the loop of the experimental pipeline: tracks made here and analysed by
:func:`woundflow.experiments.tracks.tracks_to_layers` must give back the simulation's layer
velocities within the noise, and PIV fields made here and analysed by
:func:`woundflow.experiments.piv.strain_rates` must give back its ``areal_rate`` profile.

The model is radially symmetric and Lagrangian: the material point of initial radius X
is at r(t, X) (Dataset variable ``r``) and moves with v(t, X). A synthetic cell keeps its
X and its polar angle, optionally turned by a rigid rotation ``rotation`` (rad/h, the
"rotational perturbation": a tangential velocity omega r that the layer analysis must
see as a deviation angle atan(omega r / |v|)); positions get independent Gaussian noise
of standard deviation ``noise`` (um) in x and y. PIV vectors are v(t, r) e_r on a square
grid (NaN inside the gap, where there is no tissue; 0 beyond the outer boundary r_out of
the model, where v = 0) plus Gaussian noise (um/h).
"""

from __future__ import annotations

import numpy as np
import pandas as pd
import xarray as xr
from scipy.interpolate import CubicSpline

from woundflow.analysis.material_points import sample_at_material_points
from woundflow.errors import ParameterError
from woundflow.validation import check_integer

__all__ = [
    "synthetic_tracks",
    "synthetic_piv",
    "model_profile",
    "model_layer_velocities",
    "default_center",
    "kinematic_dataset",
]


def _check_simulation(ds: xr.Dataset) -> None:
    missing = [v for v in ("r", "v") if v not in ds]
    if missing or "X" not in ds.coords or "time" not in ds.coords:
        raise ParameterError(
            f"the simulation Dataset needs variables r, v on dims (time, X); missing: {', '.join(missing) or 'dims'}"
        )


def default_center(ds: xr.Dataset) -> tuple[float, float]:
    """Gap center placing the whole model domain in positive image coordinates: (r_out, r_out)."""
    r_out = float(ds["X"].to_numpy()[-1])
    return (r_out, r_out)


def synthetic_tracks(
    ds: xr.Dataset,
    *,
    n_cells: int = 2000,
    noise: float = 1.0,
    rotation: float = 0.0,
    center: tuple[float, float] | None = None,
    n_layers: int = 10,
    layer_width: float = 50.0,
    seed: int = 0,
) -> pd.DataFrame:
    """Cell tracks advected by the model flow.

    Cells are spread uniformly over the area of the annulus X in [r0, r0 + n_layers
    layer_width] (clipped at r_out), at uniformly random angles, and sampled at the
    simulation's output times (one frame per time).

    Args:
        ds: Simulation Dataset (``r``, ``v`` on (time, X)).
        n_cells: Number of tracks.
        noise: Positional noise, standard deviation in x and y (um).
        rotation: Rigid angular velocity added to the flow (rad/h).
        center: Gap center (um); default :func:`default_center`.
        n_layers, layer_width: The annulus that is seeded.
        seed: Random seed.

    Returns:
        Plain track table ``track_id, frame, t, x, y`` and the truth ``X0`` (initial
        radius of the cell, um); ``attrs`` hold the ``center``, the initial gap radius
        ``gap_radius`` (r0) and the ``extent`` of the image.
    """
    _check_simulation(ds)
    if int(n_cells) != n_cells or n_cells < 1:
        raise ParameterError(f"n_cells must be an integer >= 1, got {n_cells!r}")
    if not noise >= 0:
        raise ParameterError(f"noise must be >= 0 um, got {noise!r}")
    rng = np.random.default_rng(check_integer(seed, "seed (--seed)", minimum=0))
    X = ds["X"].to_numpy()
    t = ds["time"].to_numpy()
    a, b = X[0], min(X[0] + n_layers * layer_width, X[-1])
    X0 = np.sqrt(rng.uniform(a * a, b * b, int(n_cells)))
    theta0 = rng.uniform(0.0, 2 * np.pi, int(n_cells))
    r = sample_at_material_points(X, ds["r"].to_numpy(), X0)  # (nt, n_cells)
    theta = theta0[None, :] + rotation * t[:, None]
    cx, cy = default_center(ds) if center is None else center
    x = cx + r * np.cos(theta) + noise * rng.standard_normal(r.shape)
    y = cy + r * np.sin(theta) + noise * rng.standard_normal(r.shape)
    nt, nc = r.shape
    table = (
        pd.DataFrame(
            {
                "track_id": np.tile(np.arange(nc), nt),
                "frame": np.repeat(np.arange(nt), nc),
                "t": np.repeat(t, nc),
                "x": x.ravel(),
                "y": y.ravel(),
                "X0": np.tile(X0, nt),
            }
        )
        .sort_values(["track_id", "frame"], kind="stable")
        .reset_index(drop=True)
    )
    table.attrs.update(
        {
            "center": (float(cx), float(cy)),
            "gap_radius": float(X[0]),
            "extent": (0.0, 2 * float(cx), 0.0, 2 * float(cy)),
            "noise": float(noise),
            "rotation": float(rotation),
            "source": "synthetic tracks",
        }
    )
    return table


def model_layer_velocities(ds: xr.Dataset, *, n_layers: int = 10, layer_width: float = 50.0) -> pd.DataFrame:
    """The simulation's layer table: inward velocity and radius of each layer's model point.

    The model point of a layer is its area-weighted mean initial radius
    (:func:`woundflow.analysis.material_points.layer_model_points`), as in the fit
    (paper section `Sec.Fitting`).
    """
    from woundflow.analysis.layers import layers

    _check_simulation(ds)
    return layers(ds, n_layers, layer_width)[["layer", "time", "velocity", "radius"]]


def model_profile(ds: xr.Dataset, variable: str, radius: np.ndarray, times: np.ndarray | None = None) -> np.ndarray:
    """A simulated field at current radii: ``variable`` (time, X) evaluated at r = ``radius``.

    Args:
        ds: Simulation Dataset.
        variable: e.g. ``"areal_rate"``, ``"v"``.
        radius: Radii (um), shape (nr,) or (nt, nr).
        times: Output times of ``ds`` to use (must be among them); default all.

    Returns:
        (nt, nr) array; NaN outside [R(t), r_out].
    """
    _check_simulation(ds)
    all_t = ds["time"].to_numpy()
    times = all_t if times is None else np.asarray(times, dtype=float)
    index = [int(np.argmin(np.abs(all_t - t))) for t in times]
    for t, k in zip(times, index, strict=False):
        if abs(all_t[k] - t) > 1e-9 * max(1.0, abs(t)):
            raise ParameterError(f"time {t:g} h is not an output time of the simulation")
    radius = np.broadcast_to(np.asarray(radius, dtype=float), (len(times), np.shape(radius)[-1]))
    out = np.full(radius.shape, np.nan)
    r = ds["r"].to_numpy()
    values = ds[variable].to_numpy()
    for row, k in enumerate(index):
        spline = CubicSpline(r[k], values[k])
        inside = (radius[row] >= r[k][0]) & (radius[row] <= r[k][-1])
        out[row, inside] = spline(radius[row, inside])
    return out


def synthetic_piv(
    ds: xr.Dataset,
    *,
    spacing: float = 25.0,
    noise: float = 0.0,
    center: tuple[float, float] | None = None,
    half_width: float | None = None,
    times: np.ndarray | None = None,
    seed: int = 0,
) -> xr.Dataset:
    """PIV velocity fields of the simulated flow on a square grid.

    Args:
        ds: Simulation Dataset.
        spacing: Grid spacing (um).
        noise: Velocity noise, standard deviation of u and v (um/h).
        center: Gap center (um); default :func:`default_center`.
        half_width: Half side of the square field of view (um); default r_out.
        times: Output times of ``ds`` to sample; default all.
        seed: Random seed.

    Returns:
        Dataset (time, y, x) with ``u``, ``v`` (um/h), as :func:`woundflow.experiments.piv.read_piv`.
    """
    _check_simulation(ds)
    if not spacing > 0:
        raise ParameterError(f"spacing must be > 0 um, got {spacing!r}")
    if not noise >= 0:
        raise ParameterError(f"noise must be >= 0 um/h, got {noise!r}")
    from woundflow.experiments.piv import piv_dataset

    rng = np.random.default_rng(check_integer(seed, "seed (--seed)", minimum=0))
    r_out = float(ds["X"].to_numpy()[-1])
    cx, cy = default_center(ds) if center is None else center
    half = r_out if half_width is None else float(half_width)
    offsets = np.arange(-np.floor(half / spacing), np.floor(half / spacing) + 1) * spacing
    x = cx + offsets
    y = cy + offsets
    GX, GY = np.meshgrid(x - cx, y - cy)
    rho = np.hypot(GX, GY)
    with np.errstate(invalid="ignore", divide="ignore"):
        c, s = GX / rho, GY / rho
    all_t = ds["time"].to_numpy()
    times = all_t if times is None else np.asarray(times, dtype=float)
    radial = model_profile(ds, "v", rho.ravel(), times).reshape(len(times), *rho.shape)
    r = ds["r"].to_numpy()
    frames = []
    for k, t in enumerate(times):
        row = int(np.argmin(np.abs(all_t - t)))
        vr = radial[k].copy()
        vr[rho > r[row][-1]] = 0.0
        vr[rho < r[row][0]] = np.nan
        u = vr * c + noise * rng.standard_normal(rho.shape)
        v = vr * s + noise * rng.standard_normal(rho.shape)
        u[~np.isfinite(vr)] = np.nan
        v[~np.isfinite(vr)] = np.nan
        frames.append((x, y, u, v))
    piv = piv_dataset(times, frames, "synthetic PIV")
    piv.attrs.update({"center_x": float(cx), "center_y": float(cy), "noise": float(noise), "spacing": float(spacing)})
    return piv


def kinematic_dataset(
    params=None,
    *,
    t_end: float = 24.0,
    dt_output: float = 0.5,
    front_speed: float = 25.0,
    decay_length: float = 200.0,
    slowdown_time: float = 30.0,
    n_nodes: int = 801,
) -> xr.Dataset:
    """A prescribed closing flow in the simulation layout (a test flow, not the model).

    Material point X moves as r(t, X) = X - s(t) (r_out - X) exp(-(X - r0) / L) with
    s(t) = a tau (1 - exp(-t / tau)), so v(t, X) = -a exp(-t / tau) (r_out - X)
    exp(-(X - r0) / L), a = front_speed / (r_out - r0); it is smooth, monotone in X and
    slows down in time, and its ``areal_rate`` etc. follow from
    :func:`woundflow.fields.build_dataset` (elastic stretches set to 1). Useful to test
    the experimental pipeline without a solver.

    Args:
        params: Model parameters (geometry r0, r_out); default preset ``treated-fiber``.
        t_end, dt_output: Output times 0, dt_output, ..., t_end (h).
        front_speed: Initial inward speed of the front (um/h).
        decay_length: L (um).
        slowdown_time: tau (h).
        n_nodes: Material nodes from r0 to r_out.
    """
    from woundflow.fields import build_dataset
    from woundflow.params import preset

    p = preset("treated-fiber") if params is None else params
    X = np.linspace(p.r0, p.r_out, int(n_nodes))
    t = np.arange(0.0, t_end + 0.5 * dt_output, dt_output)
    a = front_speed / (p.r_out - p.r0)
    shape = (p.r_out - X) * np.exp(-(X - p.r0) / decay_length)
    s = a * slowdown_time * (1.0 - np.exp(-t / slowdown_time))
    r = X[None, :] - s[:, None] * shape[None, :]
    v = -a * np.exp(-t / slowdown_time)[:, None] * shape[None, :]
    if np.any(r[:, 0] <= 0):
        raise ParameterError("the prescribed flow closes the gap before t_end; lower front_speed or t_end")
    ones = np.ones_like(r)
    return build_dataset(
        t,
        X,
        r,
        v,
        ones,
        ones,
        p,
        {"solver": "kinematic test flow", "closure_time": float("nan"), "onset_time": float("nan")},
    )
