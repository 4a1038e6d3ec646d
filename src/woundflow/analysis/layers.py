"""The paper's concentric material layers and velocity decay distances.

The experiments of the paper track cells of 10 concentric bands of 50 um starting at
the initial gap border and report, per band and time, the mean radius and the inward
velocity (`Fig1` a, b). The simulations are read the same way: the model point of a
band is the material point whose initial radius is the band's area-weighted mean
radius (:func:`~woundflow.analysis.material_points.layer_model_points`), and its
velocity is the simulated velocity at that material point (appendix `Sec.Fitting`),
split into the growth, elastic and fluidic sub-flows v = v_g + v_e + v_D (`Fig3`).

:func:`layers` returns that as the layer table of CONVENTIONS.md, so simulated and
measured layers are the same kind of table; :func:`decay_distances` measures how far
from the border the inward velocity drops to 1/2, 1/3 and 1/4 of the border velocity
(`Fig1` c), on the continuous simulated field or between the layers of a table.
"""

from __future__ import annotations

from collections.abc import Sequence
from fractions import Fraction

import numpy as np
import pandas as pd
import xarray as xr
from scipy.interpolate import CubicSpline

from woundflow.analysis.material_points import (
    kink_positions,
    layer_model_points,
    sample_at_material_points,
    spline_weights,
)
from woundflow.errors import DataFileError, ParameterError
from woundflow.io.layers import validate_layer_table

__all__ = ["layers", "decay_distances", "fraction_label", "frame_kinks", "DEFAULT_FRACTIONS", "SUBFLOW_COLUMNS"]

#: Fractions of the border velocity whose distances the paper reports (`Fig1` c).
DEFAULT_FRACTIONS: tuple[float, ...] = (1 / 2, 1 / 3, 1 / 4)

#: Sub-flow columns of a simulated layer table (inward, um/h; they sum to ``velocity``).
SUBFLOW_COLUMNS: tuple[str, ...] = ("v_g", "v_e", "v_D")

_SIMULATION_VARIABLES = ("r", "v")


def frame_kinks(ds: xr.Dataset, X_nodes: np.ndarray) -> np.ndarray | None:
    """The tension-only fibers' kink per frame (:func:`kink_positions`), where the slopes of v and its
    sub-flows jump; None for the paper's fiber law, without fibers or without the stretches."""
    if (
        ds.attrs.get("fiber_law") != "tension-only"
        or not float(ds.attrs.get("eta", 0.0)) > 0.0
        or X_nodes.size < 4
        or not all(name in ds.variables for name in ("f_er", "f_eth"))
    ):
        return None
    r, f_er, f_eth = (ds[name].transpose("time", "X").values for name in ("r", "f_er", "f_eth"))
    if not (np.all(np.isfinite(f_er)) and np.all(np.isfinite(f_eth))):
        return None  # frames without stretches (simulate(stretches=False))
    return kink_positions(X_nodes, r, f_er, f_eth, float(ds.attrs["k_h"]))


def _require_variables(ds: xr.Dataset, names: Sequence[str]) -> None:
    if not isinstance(ds, xr.Dataset):
        raise ParameterError(
            f"expected a simulation Dataset (woundflow.simulate(params)), got {type(ds).__name__}"
            + ("; simulate the parameters first" if type(ds).__name__ == "Params" else "")
        )
    missing = [name for name in names if name not in ds.variables]
    if missing:
        raise ParameterError(
            f"the Dataset lacks variable(s) {', '.join(missing)}; expected a simulation Dataset "
            "as returned by woundflow.simulate (see woundflow.fields.build_dataset)"
        )
    if "X" not in ds.dims or "time" not in ds.dims:
        raise ParameterError(f"the Dataset must have dims (time, X), got {tuple(ds.dims)}")


def layers(
    ds: xr.Dataset,
    n_layers: int = 10,
    thickness: float = 50.0,
    *,
    condition: str | None = None,
    average: str | None = None,
) -> pd.DataFrame:
    """Kinematics of the paper's concentric layers in a simulation (`Fig3`, `Sec.Fitting`).

    Layer i (1 = front) is the band [r0 + (i-1) w, r0 + i w] of initial radii, with r0
    the initial gap radius (``ds.X[0]``). With ``average="point"`` (the default for a radial
    run: the paper's `Sec.Fitting`, what the fits use) its values are those of the model point,
    the material point at the band's area-weighted mean initial radius, sampled with cubic
    splines in the material coordinate X (with tension-only fibers the one spline corrected at the
    kink I_k = 1, where the slope of v jumps, as the fits sample:
    :func:`~woundflow.analysis.material_points.kink_positions`,
    :func:`~woundflow.analysis.material_points.kink_correction`). With ``average="band"`` they
    are the band's means weighted by initial area (X dX), as the tracked cells of a band are averaged
    (:func:`woundflow.experiments.tracks.tracks_to_layers`) and as the layers of a 2D run are
    defined (the only definition there): the two differ by up to ~1 um/h in the front band near
    closure, where the velocity profile is most curved, so compare a 2D run with a radial one by
    ``average="band"`` on both.

    Args:
        ds: A simulation Dataset (:func:`woundflow.simulate`), dims (time, X); a 2D result of
            :func:`woundflow.simulate2d` gives bands of initial distance from the border instead
            (:func:`woundflow.analysis.layers2d.layers_2d`, with a ``deviation_angle`` column).
        n_layers: Number of layers (10 in the paper).
        thickness: Layer width w, um (50 in the paper).
        condition: If given, a ``condition`` column with this value is added.
        average: ``"point"`` (model points) or ``"band"`` (band means), see above; None (default)
            is ``"point"`` for a radial run and ``"band"`` for a 2D one.

    Returns:
        A layer table (passes :func:`woundflow.io.layers.validate_layer_table`), sorted by
        (layer, time), with columns ``layer``, ``time`` (h), ``radius`` (current radius of the
        model point, or the band's mean current radius, um), ``velocity`` (inward, -v, um/h),
        ``v_g``, ``v_e``, ``v_D`` (the growth, elastic and fluidic sub-flows, inward like ``velocity``, so that
        velocity = v_g + v_e + v_D; left out when the Dataset has no sub-flows), ``initial_radius``
        (X of the model point, which is also the band's mean initial radius, um) and optionally ``condition``.

    Raises:
        ParameterError: The Dataset is not a simulation Dataset, the layers reach
            beyond the outer boundary X[-1], ``average`` is unknown, or ``"point"`` for a 2D run.
    """
    from woundflow.analysis.layers2d import is_2d_result, layers_2d

    if average not in (None, "point", "band"):
        raise ParameterError(f"average must be 'point' or 'band', got {average!r}")
    if is_2d_result(ds):  # bands of initial distance from the border (woundflow.analysis.layers2d)
        if average == "point":
            raise ParameterError("the layers of a 2D run are band means (average='band'); a radial run gives both")
        return layers_2d(ds, n_layers, thickness, condition=condition)
    _require_variables(ds, _SIMULATION_VARIABLES)
    X_nodes = np.asarray(ds["X"].values, dtype=float)
    r0 = float(X_nodes[0])
    points = layer_model_points(r0, n_layers, thickness)
    outer_edge = r0 + int(n_layers) * float(thickness)
    if outer_edge > X_nodes[-1] * (1 + 1e-12):
        raise ParameterError(
            f"{int(n_layers)} layers of {float(thickness):g} um from r0 = {r0:g} um reach "
            f"{outer_edge:g} um, beyond the outer boundary r_out = {X_nodes[-1]:g} um"
        )
    time = np.asarray(ds["time"].values, dtype=float)
    # Sub-flows are sampled when present (any solver Dataset has them; a prescribed
    # kinematic field may not).
    names = _SIMULATION_VARIABLES + tuple(name for name in SUBFLOW_COLUMNS if name in ds.variables)
    if average == "band":
        sampled = _band_means(
            X_nodes, {name: ds[name].transpose("time", "X").values for name in names}, r0, points.size, thickness
        )
    else:
        stacked = np.stack([ds[name].transpose("time", "X").values for name in names])
        sampled = dict(
            zip(
                names,
                sample_at_material_points(X_nodes, stacked, points, frame_kinks(ds, X_nodes), method="subtract"),
                strict=True,
            )
        )
    n_times = time.size
    columns: dict[str, np.ndarray] = {
        "layer": np.repeat(np.arange(1, points.size + 1), n_times),
        "time": np.tile(time, points.size),
        # (nt, n_layers) -> layer-major order, matching the repeat/tile above.
        "radius": sampled["r"].T.ravel(),
        "velocity": -sampled["v"].T.ravel(),
    }
    for name in SUBFLOW_COLUMNS:
        if name in sampled:
            columns[name] = -sampled[name].T.ravel()
    columns["initial_radius"] = np.repeat(points, n_times)
    table = pd.DataFrame(columns)
    if condition is not None:
        table["condition"] = str(condition)
    return validate_layer_table(table, source="woundflow.layers")


#: Gauss-Legendre points per band and per mesh interval of the band means.
_BAND_GAUSS_POINTS = 4


def _band_means(
    X_nodes: np.ndarray, fields: dict[str, np.ndarray], r0: float, n_layers: int, thickness: float
) -> dict[str, np.ndarray]:
    """Means over each band [r0 + i w, r0 + (i + 1) w] weighted by initial area (X dX) of nodal fields (nt, nx).

    The fields' cubic splines in X (those of the point sampling) are integrated by Gauss-Legendre rules on
    every mesh interval inside the band (cut at the band edges): exact for the piecewise-cubic spline times X
    up to rounding. Returns arrays (nt, n_layers).
    """
    gauss, gauss_weights = np.polynomial.legendre.leggauss(_BAND_GAUSS_POINTS)
    points, weights, owner = [], [], []
    for i in range(n_layers):
        a, b = r0 + i * thickness, r0 + (i + 1) * thickness
        edges = np.unique(np.concatenate([[a, b], X_nodes[(X_nodes > a) & (X_nodes < b)]]))
        lo, hi = edges[:-1, None], edges[1:, None]
        x = 0.5 * (lo + hi) + 0.5 * (hi - lo) * gauss
        w = 0.5 * (hi - lo) * gauss_weights * x
        points.append(x.ravel())
        weights.append(w.ravel() / w.sum())
        owner.append(np.full(x.size, i))
    X_points, weight, band = np.concatenate(points), np.concatenate(weights), np.concatenate(owner)
    W = spline_weights(X_nodes, np.clip(X_points, X_nodes[0], X_nodes[-1]))
    # (n_layers, n_points) averaging matrix applied to the spline samples
    A = np.zeros((n_layers, X_points.size))
    A[band, np.arange(X_points.size)] = weight
    M = A @ W  # (n_layers, nx)
    return {name: values @ M.T for name, values in fields.items()}


def fraction_label(fraction: float) -> str:
    """A fraction as the paper writes it: 0.5 -> '1/2', 1/3 -> '1/3'."""
    exact = Fraction(float(fraction)).limit_denominator(100)
    return f"{exact.numerator}/{exact.denominator}"


def _check_fractions(fractions: Sequence[float]) -> np.ndarray:
    values = np.atleast_1d(np.asarray(fractions, dtype=float))
    if values.size == 0 or not np.all((values > 0) & (values < 1)):
        raise ParameterError(f"fractions must lie in (0, 1), got {list(np.atleast_1d(fractions))}")
    return values


def _first_bracket(position: np.ndarray, speed: np.ndarray, level: float) -> tuple[int | None, float]:
    """(j, x): the first node j with speed <= level, or (None, x) with x the answer already.

    x is NaN when the speed never falls to ``level``, and position[0] when it starts there.
    """
    below = np.flatnonzero(speed <= level)
    if below.size == 0:
        return None, np.nan
    j = int(below[0])
    return (None, float(position[0])) if j == 0 else (j, np.nan)


def _linear_weight(s0: float, s1: float, level: float) -> float:
    return (s0 - level) / (s0 - s1)


def _log_weight(s0: float, s1: float, level: float) -> float:
    if s1 <= 0:  # no logarithm of a stopped or reversed layer: fall back to linear
        return _linear_weight(s0, s1, level)
    return np.log(s0 / level) / np.log(s0 / s1)


def _crossing_between_nodes(position: np.ndarray, speed: np.ndarray, level: float, weight) -> float:
    j, done = _first_bracket(position, speed, level)
    if j is None:
        return done
    w = weight(speed[j - 1], speed[j], level)
    return float(position[j - 1] + w * (position[j] - position[j - 1]))


def _first_crossing_linear(position: np.ndarray, speed: np.ndarray, level: float) -> float:
    """First position where the piecewise-linear speed(position) falls to ``level``."""
    return _crossing_between_nodes(position, speed, level, _linear_weight)


def _first_crossing_log(position: np.ndarray, speed: np.ndarray, level: float) -> float:
    """As :func:`_first_crossing_linear` with speed interpolated log-linearly."""
    return _crossing_between_nodes(position, speed, level, _log_weight)


def _first_crossing_spline(position: np.ndarray, speed: np.ndarray, level: float) -> float:
    """First root of speed(position) = level for the cubic spline through the nodes."""
    j, done = _first_bracket(position, speed, level)
    if j is None:
        return done
    # The spline on a few nodes around the bracketing interval, solved in that interval.
    lo, hi = max(j - 3, 0), min(j + 3, position.size)
    spline = CubicSpline(position[lo:hi], speed[lo:hi])
    roots = spline.solve(level, extrapolate=False)
    roots = roots[(roots >= position[j - 1]) & (roots <= position[j])]
    if roots.size:
        return float(roots.min())
    return _first_crossing_linear(position[j - 1 : j + 1], speed[j - 1 : j + 1], level)


def _distances_from_profiles(
    time: np.ndarray,
    positions: np.ndarray,
    speeds: np.ndarray,
    fractions: np.ndarray,
    crossing,
) -> pd.DataFrame:
    """Decay distances of inward-speed profiles (nt, n) ordered from the border outward."""
    rows = []
    for t, position, speed in zip(time, positions, speeds, strict=False):
        border_speed = float(speed[0])
        for fraction in fractions:
            if border_speed > 0 and np.all(np.isfinite(speed)):
                distance = crossing(position, speed, fraction * border_speed) - position[0]
            else:
                distance = np.nan
            rows.append(
                (float(t), float(fraction), fraction_label(fraction), distance, border_speed, float(position[0]))
            )
    return pd.DataFrame(
        rows,
        columns=["time", "fraction", "fraction_label", "distance", "border_velocity", "border_radius"],
    )


def decay_distances(
    data: xr.Dataset | pd.DataFrame,
    fractions: Sequence[float] = DEFAULT_FRACTIONS,
    *,
    interpolation: str = "linear",
) -> pd.DataFrame:
    """Distance from the gap border to where the inward velocity is a fraction of the border's.

    The paper's measure of how localized the inward flow is (`Fig1` c). For each time and
    fraction f, the distance is d = r_f - r_b where r_b is the border and r_f the first
    radius outward of it with inward velocity u(r_f) = f u(r_b).

    * From a simulation Dataset the profile is the continuous field: r_b = R(t) and u is
      the cubic spline through the nodal velocities -v(r) at the current radii.
    * From a layer table (simulated by :func:`layers` or measured) the border is the front
      layer (layer 1): r_b and u(r_b) are its radius and velocity, and u is interpolated
      between consecutive layers, ``interpolation="linear"`` (default) or ``"log"``
      (log-linear, exact for exponentially decaying velocities). The table needs a
      ``radius`` column; with a ``condition`` column, each condition is treated apart.

    Args:
        data: A simulation Dataset or a layer table.
        fractions: Fractions f of the border velocity, each in (0, 1).
        interpolation: Between layers of a table: ``"linear"`` or ``"log"``.

    Returns:
        A tidy DataFrame with columns ``time`` (h), ``fraction``, ``fraction_label`` ('1/2'),
        ``distance`` (um; NaN where the velocity never falls to f times the border velocity,
        or the border does not move inward), ``border_velocity`` (um/h), ``border_radius``
        (um), plus ``condition`` if the table has one; sorted by (condition,) fraction
        (descending), time.

    Raises:
        ParameterError: Bad fractions or interpolation, or not a simulation Dataset.
        DataFileError: A layer table without a ``radius`` column, or otherwise invalid.
    """
    levels = _check_fractions(fractions)
    if isinstance(data, xr.Dataset):
        _require_variables(data, ("r", "v"))
        time = np.asarray(data["time"].values, dtype=float)
        positions = data["r"].transpose("time", "X").values
        speeds = -data["v"].transpose("time", "X").values
        table = _distances_from_profiles(time, positions, speeds, levels, _first_crossing_spline)
        return _sorted(table)
    if not isinstance(data, pd.DataFrame):
        raise ParameterError(f"decay_distances takes a simulation Dataset or a layer table, got {type(data).__name__}")
    crossings = {"linear": _first_crossing_linear, "log": _first_crossing_log}
    if interpolation not in crossings:
        raise ParameterError(f"interpolation must be 'linear' or 'log', got {interpolation!r}")
    table = validate_layer_table(data, source="decay_distances")
    if "radius" not in table.columns:
        raise DataFileError(
            "decay_distances: the layer table has no 'radius' column; the distances need the "
            "current radius of each layer"
        )
    groups = table.groupby("condition", sort=True) if "condition" in table.columns else [(None, table)]
    pieces = []
    for condition, group in groups:
        wide_speed = group.pivot(index="time", columns="layer", values="velocity").sort_index(axis=1)
        wide_radius = group.pivot(index="time", columns="layer", values="radius").sort_index(axis=1)
        if wide_speed.shape[1] < 2:
            raise DataFileError("decay_distances: a layer table needs at least 2 layers")
        piece = _distances_from_profiles(
            wide_speed.index.to_numpy(dtype=float),
            wide_radius.to_numpy(dtype=float),
            wide_speed.to_numpy(dtype=float),
            levels,
            crossings[interpolation],
        )
        if condition is not None:
            piece.insert(0, "condition", condition)
        pieces.append(piece)
    return _sorted(pd.concat(pieces, ignore_index=True))


def _sorted(table: pd.DataFrame) -> pd.DataFrame:
    keys = (["condition"] if "condition" in table.columns else []) + ["fraction", "time"]
    ascending = [True] * (len(keys) - 2) + [False, True]
    return table.sort_values(keys, ascending=ascending).reset_index(drop=True)
