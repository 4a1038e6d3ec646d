"""Fitting the model to layer velocities: grid search on the sweep engine, then refinement.

The paper (appendix `Sec.Fitting`) calibrates the model by a brute-force grid search
minimizing

    E = sqrt( sum_{i, k} (v_i^k - v_i(t_k))^2 ),

the measured inward velocity v_i^k of layer i at data time t_k against the simulated
inward velocity of the layer's model point (the material point at the band's
area-weighted mean initial radius, :func:`~woundflow.analysis.material_points.layer_model_points`).
:func:`fit` runs that grid search on :func:`woundflow.sweeps.run_points` (resumable,
local or Dask), then a bounded local refinement (``scipy.optimize.least_squares`` on
the residual vector, multi-start from the best grid points) that never ends worse than
the grid's best, and writes ``fit.json``, ``grid.csv`` and the figures.

Simulations that close before the last data time: at data times after the simulated
closure the simulated inward velocity is taken as 0 (the gap has closed, the tissue
has stopped); such a fit is penalized by the velocities it cannot reproduce, and
``n_after_closure`` counts these data points. ``after_closure="reject"`` gives such
points an infinite error instead (they can never be the best).
"""

from __future__ import annotations

import hashlib
import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping, NamedTuple, Sequence

import numpy as np
import pandas as pd

from woundflow.analysis.material_points import layer_model_points, sample_at_material_points
from woundflow.errors import DataFileError, ParameterError, SolverError, WoundflowError
from woundflow.io.layers import read_layer_table, validate_layer_table
from woundflow.params import Params
from woundflow.sweeps.engine import run_points
from woundflow.sweeps.grid import MODEL_PARAMETERS, OPTIONAL_PARAMETERS, full_points, grid_table, params_dict, parse_values
from woundflow.sweeps.outcomes import onset_ratio, solver_options

__all__ = [
    "LayerObservations",
    "LayerSimulation",
    "simulated_layer_velocities",
    "LayerObjective",
    "parameter_uncertainty",
    "FitResult",
    "fit",
    "compare_fits",
    "synthesize",
    "information_criteria",
    "PAPER_GRIDS",
    "paper_grid",
    "AFTER_CLOSURE_POLICIES",
]

#: What a simulation closing before a data time contributes there (see module doc).
AFTER_CLOSURE_POLICIES = ("zero", "reject")

_FIBER = {"beta": "0:0.05:0.005", "zeta": "0:0.05:0.005", "eta": "10:100:10", "k_h": "0.3:0.7:0.1"}
_NOFIBER = {"beta": "0:0.05:0.005", "zeta": "0:0.02:0.005"}

#: The grid searches of appendix `Sec.Fitting` (tables `tab:fiber-reinforcement`,
#: `tab:no-fiber-reinforcement`): name -> (fixed parameters, swept ranges).
PAPER_GRIDS: dict[str, tuple[dict[str, float], dict[str, str]]] = {
    "paper-fiber-control": ({}, {**_FIBER, "gamma": "0.012:0.024:0.002"}),
    "paper-fiber-treated": ({}, {**_FIBER, "gamma": "0.020:0.028:0.002"}),
    "paper-nofiber-control": ({"eta": 0.0, "k_h": 0.5}, {**_NOFIBER, "gamma": "0.022:0.030:0.002"}),
    "paper-nofiber-treated": ({"eta": 0.0, "k_h": 0.5}, {**_NOFIBER, "gamma": "0.024:0.036:0.002"}),
}


def paper_grid(name: str) -> tuple[dict[str, float], dict[str, tuple[float, ...]]]:
    """Fixed parameters and axes of a paper grid (``paper-fiber-control`` ...).

    Raises:
        ParameterError: Unknown name.
    """
    if name not in PAPER_GRIDS:
        raise ParameterError(f"unknown grid {name!r}; choose one of {', '.join(PAPER_GRIDS)}")
    fixed, ranges = PAPER_GRIDS[name]
    return dict(fixed), {k: parse_values(v, k) for k, v in ranges.items()}


# --------------------------------------------------------------------------------------
# observations and simulated layers
# --------------------------------------------------------------------------------------
@dataclass(frozen=True)
class LayerObservations:
    """Measured inward layer velocities, one entry per (layer, time).

    Attributes:
        layer: Layer number of each observation (1 = front).
        time: Data time (h).
        velocity: Inward velocity (um/h).
        radius: Measured layer radius (um), NaN where not given.
        source: Where the data came from (quoted in messages and ``fit.json``).
    """

    layer: np.ndarray
    time: np.ndarray
    velocity: np.ndarray
    radius: np.ndarray
    source: str = "data"

    @classmethod
    def from_table(cls, table: pd.DataFrame, source: str = "data", condition: str | None = None
                   ) -> "LayerObservations":
        """Validate a layer table (CONVENTIONS.md) and keep one condition.

        Raises:
            DataFileError: Invalid table, or several conditions and none chosen.
        """
        table = validate_layer_table(table, source)
        if "condition" in table.columns:
            conditions = sorted(map(str, table["condition"].unique()))
            if condition is not None:
                table = table[table["condition"].astype(str) == condition]
                if table.empty:
                    raise DataFileError(f"{source}: no rows with condition {condition!r}; "
                                        f"conditions: {', '.join(conditions)}")
            elif len(conditions) > 1:
                raise DataFileError(f"{source}: several conditions ({', '.join(conditions)}); "
                                    "choose one (--condition)")
        elif condition is not None:
            raise DataFileError(f"{source}: no 'condition' column to select {condition!r} from")
        if not (table["time"].max() > 0):
            raise DataFileError(f"{source}: every data time is 0 h; need data at t > 0")
        radius = table["radius"].to_numpy(float) if "radius" in table.columns else np.full(len(table), np.nan)
        return cls(table["layer"].to_numpy(int), table["time"].to_numpy(float),
                   table["velocity"].to_numpy(float), radius, source)

    @classmethod
    def read(cls, path: str | Path, condition: str | None = None) -> "LayerObservations":
        """Read a layer CSV (see :func:`woundflow.io.layers.read_layer_table`)."""
        table = read_layer_table(path)
        return cls.from_table(table, str(path), condition)

    @property
    def times(self) -> np.ndarray:
        """Distinct data times, increasing."""
        return np.unique(self.time)

    @property
    def n_layers(self) -> int:
        """Number of layers the data reaches (the highest layer number)."""
        return int(self.layer.max())

    def __len__(self) -> int:
        return int(self.velocity.size)

    def digest(self) -> str:
        """A hash of the data (recorded in the sweep store so a resume uses the same data)."""
        h = hashlib.sha1()
        for array in (self.layer.astype(np.int64), self.time, self.velocity):
            h.update(np.ascontiguousarray(array).tobytes())
        return h.hexdigest()[:16]

    def table(self) -> pd.DataFrame:
        """The observations as a layer table."""
        out = pd.DataFrame({"layer": self.layer, "time": self.time, "velocity": self.velocity})
        if np.isfinite(self.radius).any():
            out["radius"] = self.radius
        return out


class LayerSimulation(NamedTuple):
    """Simulated kinematics of the layers' model points at requested times.

    Attributes:
        time: The requested times (h), shape (nt,).
        layer_X: Initial radii of the model points (um), shape (nl,).
        inward: Inward velocity -v at the model points (um/h), shape (nt, nl); NaN at
            times after closure.
        radius: Current radius of the model points (um), shape (nt, nl); NaN after closure.
        gap_radius: R(t) (um), shape (nt,); NaN after closure.
        closure_time: h, NaN if not closed by the last time.
        onset_time: First time with areal_rate < 0 (h), NaN if never.
    """

    time: np.ndarray
    layer_X: np.ndarray
    inward: np.ndarray
    radius: np.ndarray
    gap_radius: np.ndarray
    closure_time: float
    onset_time: float


def simulated_layer_velocities(
    params: Params,
    times: Sequence[float] | np.ndarray,
    n_layers: int = 10,
    thickness: float = 50.0,
    *,
    n_cells: int | None = None,
    tol: float | None = None,
    radius: bool = True,
) -> LayerSimulation:
    """Inward velocity of the layers' model points at the given times (`Sec.Fitting`).

    One run of the fast path ``woundflow.solvers.lagrangian.run(params, max(times),
    output_times=times)``; the velocity of layer i is v at its model point X_i
    (:func:`layer_model_points`), sampled with :func:`sample_at_material_points`;
    inward = -v. Times after closure are NaN. ``radius=False`` skips sampling the
    current radii (left NaN; the fit's error does not need them).

    Raises:
        SolverError: The simulation failed.
        ParameterError: No time > 0, or a negative time.
    """
    from woundflow.solvers.lagrangian import run

    with_radius = radius
    times = np.asarray(times, dtype=float)
    if times.size == 0 or not np.all(np.isfinite(times)) or times.min() < 0 or not (times.max() > 0):
        raise ParameterError("times must be finite, >= 0 h and include a time > 0")
    raw = run(params, float(times.max()), output_times=times, **solver_options(n_cells, tol))
    X_points = layer_model_points(params.r0, n_layers, thickness)
    if X_points.max() > raw.X[-1]:
        raise ParameterError(f"{n_layers} layers of {thickness:g} um reach beyond r_out = {params.r_out:g} um")
    inward = np.full((times.size, X_points.size), np.nan)
    radii = np.full_like(inward, np.nan)
    gap = np.full(times.size, np.nan)
    if raw.time.size:
        closure = raw.closure_time
        usable = raw.time if math.isnan(closure) else raw.time[raw.time <= closure]
        rows = np.searchsorted(usable, times)
        rows = np.minimum(rows, max(usable.size - 1, 0))
        found = (usable.size > 0) & (usable[rows] == times) if usable.size else np.zeros(times.size, bool)
        if found.any():
            v = sample_at_material_points(raw.X, raw.v[rows[found]], X_points)
            inward[found] = -v
            if with_radius:
                radii[found] = sample_at_material_points(raw.X, raw.r[rows[found]], X_points)
            gap[found] = raw.r[rows[found], 0]
    return LayerSimulation(times, X_points, inward, radii, gap, float(raw.closure_time), float(raw.onset_time))


@dataclass(frozen=True, eq=False)
class LayerObjective:
    """The paper's error of one parameter set against layer observations (a point function).

    Picklable, so that the sweep engine can run it in worker processes or on Dask.

    Attributes:
        observations: The data.
        thickness: Layer width (um).
        after_closure: ``"zero"`` or ``"reject"`` (see the module doc).
        n_cells, tol: Solver resolution and tolerance (None: defaults).
    """

    observations: LayerObservations
    thickness: float = 50.0
    after_closure: str = "zero"
    n_cells: int | None = None
    tol: float | None = None
    _index: tuple = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        if self.after_closure not in AFTER_CLOSURE_POLICIES:
            raise ParameterError(f"after_closure must be one of {', '.join(AFTER_CLOSURE_POLICIES)}, "
                                 f"got {self.after_closure!r}")
        times = self.observations.times
        object.__setattr__(self, "_index", (np.searchsorted(times, self.observations.time),
                                            self.observations.layer - 1))

    def simulate(self, params: Params, radius: bool = True) -> LayerSimulation:
        """The simulated layers at the data times."""
        return simulated_layer_velocities(params, self.observations.times, self.observations.n_layers,
                                          self.thickness, n_cells=self.n_cells, tol=self.tol, radius=radius)

    def residuals_of(self, sim: LayerSimulation) -> tuple[np.ndarray, int]:
        """Residuals v_i^k - v_i(t_k) per observation, and the count after closure."""
        t_index, l_index = self._index
        simulated = sim.inward[t_index, l_index]
        after = ~np.isfinite(simulated)
        simulated = np.where(after, 0.0, simulated)
        return self.observations.velocity - simulated, int(after.sum())

    def residuals(self, params: Mapping[str, float] | Params) -> np.ndarray:
        """Residual vector at ``params`` (``reject`` policy: inf where closed early)."""
        p = params if isinstance(params, Params) else Params(**params)
        res, n_after = self.residuals_of(self.simulate(p, radius=False))
        if n_after and self.after_closure == "reject":
            return np.full(res.shape, np.inf)
        return res

    def __call__(self, params: dict[str, float]) -> dict[str, float]:
        sim = self.simulate(Params(**params), radius=False)
        res, n_after = self.residuals_of(sim)
        error = math.inf if (n_after and self.after_closure == "reject") else float(np.sqrt(np.sum(res * res)))
        return {
            "error": error,
            "closure_time": sim.closure_time,
            "onset_time": sim.onset_time,
            "onset_ratio": onset_ratio(sim.onset_time, sim.closure_time),
            "n_after_closure": float(n_after),
        }

    def spec(self) -> dict[str, Any]:
        """What the errors depend on besides the parameters (checked on resume)."""
        return {"data": self.observations.digest(), "n_observations": len(self.observations),
                "thickness": self.thickness, "after_closure": self.after_closure,
                "n_cells": self.n_cells, "tol": self.tol}


def information_criteria(error: float, n_observations: int, n_free: int) -> dict[str, float]:
    """AIC and BIC of a least-squares fit with Gaussian errors of unknown variance.

    With RSS = error^2: AIC = n ln(RSS/n) + 2k, BIC = n ln(RSS/n) + k ln n (k free
    parameters, n observations). Lower is better; compare models on the same data.
    """
    n, k = int(n_observations), int(n_free)
    rss = max(float(error) ** 2, 1e-300) if math.isfinite(error) else math.inf
    base = n * math.log(rss / n) if math.isfinite(rss) else math.inf
    return {"aic": base + 2 * k, "bic": base + k * math.log(n)}


# --------------------------------------------------------------------------------------
# fit
# --------------------------------------------------------------------------------------
class FitResult(NamedTuple):
    """Outcome of :func:`fit`.

    Attributes:
        grid_best: ``{"params": {...}, "error": e}`` of the best grid point.
        refined_best: Same after refinement (never worse than ``grid_best``).
        grid: Every grid point with its error (``grid.csv``).
        summary: Everything written to ``fit.json``.
        out_dir: Output folder.
    """

    grid_best: dict[str, Any]
    refined_best: dict[str, Any]
    grid: pd.DataFrame
    summary: dict[str, Any]
    out_dir: Path


def _best_rows(grid: pd.DataFrame, n: int) -> pd.DataFrame:
    ok = grid[(grid["status"] == "done") & np.isfinite(grid["error"].astype(float))]
    return ok.sort_values(["error", "point"]).head(n)


def _refine(objective: LayerObjective, base: dict[str, float], free: list[str],
            bounds: dict[str, tuple[float, float]], start: dict[str, float], max_nfev: int
            ) -> tuple[dict[str, float], float, int]:
    from scipy.optimize import least_squares

    lo = np.array([bounds[n][0] for n in free])
    span = np.array([bounds[n][1] - bounds[n][0] for n in free])
    penalty = 1e3 + np.abs(objective.observations.velocity)

    def to_params(z: np.ndarray) -> dict[str, float]:
        values = lo + np.clip(z, 0.0, 1.0) * span
        return {**base, **{n: float(v) for n, v in zip(free, values)}}

    def residual(z: np.ndarray) -> np.ndarray:
        try:
            res = objective.residuals(to_params(z))
        except WoundflowError:
            return penalty
        return np.where(np.isfinite(res), res, penalty)

    z0 = np.array([(start[n] - bounds[n][0]) / (bounds[n][1] - bounds[n][0]) for n in free])
    solution = least_squares(residual, np.clip(z0, 0.0, 1.0), bounds=(0.0, 1.0), method="trf",
                             diff_step=1e-3, x_scale=1.0, max_nfev=max_nfev, xtol=1e-8, ftol=1e-10)
    params = to_params(solution.x)
    error = float(np.sqrt(np.sum(residual(solution.x) ** 2)))
    return params, error, int(solution.nfev)


def parameter_uncertainty(
    objective: LayerObjective,
    params: Mapping[str, float],
    free: Sequence[str],
    bounds: Mapping[str, tuple[float, float]],
    relative_step: float = 1e-3,
) -> dict[str, Any]:
    """Asymptotic standard errors of the free parameters at a least-squares optimum.

    Gauss-Newton covariance: cov = s^2 (J^T J)^-1 with s^2 = RSS / (n - k) and J the
    Jacobian of the residual vector (central differences of ``relative_step`` times each
    parameter's range, one-sided at a bound). Valid near the optimum for Gaussian,
    independent errors; a near-singular J^T J (a flat direction) shows as large errors
    and a correlation near +-1.

    Returns:
        ``{"standard_errors": {name: se}, "correlation": {name: {name: rho}}, "dof": n - k}``.
    """
    names = list(free)
    base = dict(params)
    res0 = objective.residuals(base)
    n, k = res0.size, len(names)
    jac = np.empty((n, k))
    for j, name in enumerate(names):
        lo, hi = bounds[name]
        step = relative_step * (hi - lo)
        up, down = min(base[name] + step, hi), max(base[name] - step, lo)
        res_up = objective.residuals({**base, name: up})
        res_down = objective.residuals({**base, name: down})
        jac[:, j] = (res_up - res_down) / (up - down)
    dof = max(n - k, 1)
    scale = float(np.sum(res0 * res0)) / dof
    cov = scale * np.linalg.pinv(jac.T @ jac)
    se = np.sqrt(np.clip(np.diag(cov), 0.0, None))
    with np.errstate(invalid="ignore", divide="ignore"):
        corr = cov / np.outer(se, se)
    return {
        "standard_errors": {name: float(v) for name, v in zip(names, se)},
        "correlation": {a: {b: float(corr[i, j]) for j, b in enumerate(names)} for i, a in enumerate(names)},
        "dof": int(dof),
    }


def _entry(params: Mapping[str, Any], error: float) -> dict[str, Any]:
    values: dict[str, Any] = {n: float(params[n]) for n in MODEL_PARAMETERS if n in params}
    # The regularizations (fiber_law, border_tension) and closure_radius, where a point sets them.
    for name in OPTIONAL_PARAMETERS:
        value = params[name] if name in params else None
        if isinstance(value, str):
            values[name] = value
        elif value is not None and math.isfinite(float(value)):
            values[name] = float(value)
    return {"params": values, "error": float(error)}


def fit(
    observations: LayerObservations,
    base: Params,
    axes: Mapping[str, Sequence[float]],
    out_dir: str | Path,
    *,
    refine: bool = True,
    n_starts: int = 3,
    max_nfev: int = 40,
    thickness: float = 50.0,
    after_closure: str = "zero",
    n_cells: int | None = None,
    tol: float | None = None,
    figures: bool = True,
    name: str | None = None,
    **sweep_options: Any,
) -> FitResult:
    """Grid search over ``axes`` (on the sweep engine), then bounded multi-start refinement.

    Args:
        observations: Layer velocities.
        base: Parameters that are not swept.
        axes: ``{name: values}`` of the grid (e.g. :func:`paper_grid`).
        out_dir: Output folder: ``results.sqlite`` (resumable), ``grid.csv``, ``fit.json``,
            ``fit.png`` (data against the best fit, `Fig3S`), ``landscape.png``.
        refine: Run the local refinement after the grid search.
        n_starts: Refinement starts, from the best distinct grid points.
        max_nfev: Residual evaluations per start (least_squares ``max_nfev``).
        thickness: Layer width (um).
        after_closure: ``"zero"`` or ``"reject"`` (module doc).
        n_cells, tol: Solver resolution and tolerance.
        figures: Draw the figures.
        name: Label of this model in ``fit.json`` (e.g. the grid name).
        **sweep_options: For :func:`~woundflow.sweeps.run_points` (workers, scheduler, ...).

    Raises:
        SolverError: No grid point could be simulated.
    """
    if int(n_starts) < 1 or int(max_nfev) < 1:
        raise ParameterError(f"n_starts and max_nfev must be >= 1, got {n_starts!r} and {max_nfev!r}")
    out_dir = Path(out_dir)
    objective = LayerObjective(observations, thickness, after_closure, n_cells, tol)
    points = full_points(base, grid_table(axes), source="grid")
    sweep_options.setdefault("description", f"fit {name}" if name else "fit")
    result = run_points(points, out_dir, objective, results_name="grid.csv", **sweep_options)
    grid = result.table
    best = _best_rows(grid, max(1, n_starts))
    if best.empty:
        reasons = grid["message"].replace("", np.nan).dropna().unique()[:3]
        raise SolverError(f"no grid point gave a finite error ({result.n_failed} failed; e.g. {'; '.join(reasons)})")
    row0 = best.iloc[0]
    grid_best = _entry(row0, row0["error"])
    free = [n for n, values in axes.items() if len(values) > 1]
    bounds = {n: (float(min(axes[n])), float(max(axes[n]))) for n in free}
    refined_best = dict(grid_best)
    starts = []
    if refine and free:
        fixed = params_dict(base)
        for _, row in best.iterrows():
            start = {n: float(row[n]) for n in free}
            point_base = {**fixed, **{n: float(row[n]) for n in MODEL_PARAMETERS}}
            params, error, nfev = _refine(objective, point_base, free, bounds, start, max_nfev)
            starts.append({"start": start, "start_error": float(row["error"]),
                           "end": {n: params[n] for n in free}, "error": error, "nfev": nfev})
            if error < refined_best["error"]:
                refined_best = _entry(params, error)
    uncertainty = None
    if refine and free and math.isfinite(refined_best["error"]):
        try:
            uncertainty = parameter_uncertainty(objective, refined_best["params"], free, bounds)
        except WoundflowError:  # a neighbour of the optimum could not be simulated
            uncertainty = None
    n_obs = len(observations)
    summary = {
        "model": name,
        "grid_best": grid_best,
        "refined_best": refined_best,
        "free_parameters": free,
        "bounds": bounds,
        "n_observations": n_obs,
        "n_grid_points": result.n_points,
        "n_failed": result.n_failed,
        "information_criteria": information_criteria(refined_best["error"], n_obs, len(free)),
        "after_closure": after_closure,
        "data": observations.source,
        "refinement_starts": starts,
        "uncertainty": uncertainty,
    }
    (out_dir / "fit.json").write_text(json.dumps(summary, indent=2, allow_nan=True))
    if figures:
        _draw_figures(objective, Params(**refined_best["params"]), grid, free, out_dir, name)
    return FitResult(grid_best, refined_best, grid, summary, out_dir)


def _draw_figures(objective: LayerObjective, params: Params, grid: pd.DataFrame, free: list[str],
                  out_dir: Path, name: str | None) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig = plot_fit(objective, params, title=name)
    fig.savefig(out_dir / "fit.png", dpi=120)
    plt.close(fig)
    if len(free) >= 2:
        fig = plot_landscape(grid, free)
        fig.savefig(out_dir / "landscape.png", dpi=120)
        plt.close(fig)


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

    pairs = [(a, b) for i, a in enumerate(free) for b in free[i + 1:]]
    ncols = min(4, len(pairs))
    nrows = math.ceil(len(pairs) / ncols)
    fig, axes = plt.subplots(nrows, ncols, figsize=(4 * ncols, 3.4 * nrows), constrained_layout=True,
                             squeeze=False)
    ok = grid[grid["status"] == "done"].copy()
    ok["error"] = ok["error"].astype(float).replace(np.inf, np.nan)
    for ax, (a, b) in zip(axes.flat, pairs):
        table = ok.groupby([b, a])["error"].min().unstack(a)
        mesh = ax.pcolormesh(table.columns.to_numpy(), table.index.to_numpy(), table.to_numpy(),
                             shading="nearest", cmap="viridis_r")
        best = ok.loc[ok["error"].idxmin()] if ok["error"].notna().any() else None
        if best is not None:
            ax.plot(best[a], best[b], "r*", ms=10)
        ax.set(xlabel=a, ylabel=b)
        fig.colorbar(mesh, ax=ax, label="min error (um/h)")
    for ax in list(axes.flat)[len(pairs):]:
        ax.set_visible(False)
    return fig


def compare_fits(
    observations: LayerObservations,
    models: Mapping[str, tuple[Params, Mapping[str, Sequence[float]]]],
    out_dir: str | Path,
    **options: Any,
) -> pd.DataFrame:
    """Fit several models (e.g. with and without fibers) and compare them.

    Each model is fitted into ``out_dir/NAME``; ``out_dir/comparison.csv`` lists per
    model the error, the number of free parameters, AIC, BIC, their differences to the
    best model and the refined parameters; ``out_dir/fit.json`` holds ``best_model``
    (lowest AIC), its ``grid_best`` and ``refined_best``, and every model's summary.
    """
    out_dir = Path(out_dir)
    rows = []
    summaries = {}
    for name, (base, axes) in models.items():
        result = fit(observations, base, axes, out_dir / name, name=name, **options)
        summaries[name] = {k: result.summary[k] for k in
                           ("grid_best", "refined_best", "information_criteria", "free_parameters")}
        ic = result.summary["information_criteria"]
        rows.append({"model": name, "error": result.refined_best["error"],
                     "grid_error": result.grid_best["error"],
                     "n_free": len(result.summary["free_parameters"]),
                     "n_observations": result.summary["n_observations"], **ic,
                     **result.refined_best["params"]})
    table = pd.DataFrame(rows)
    for column in ("aic", "bic"):
        table[f"delta_{column}"] = table[column] - table[column].min()
    table.to_csv(out_dir / "comparison.csv", index=False)
    best = str(table.loc[table["aic"].idxmin(), "model"])
    overall = {"best_model": best, "criterion": "aic", "grid_best": summaries[best]["grid_best"],
               "refined_best": summaries[best]["refined_best"], "models": summaries}
    (out_dir / "fit.json").write_text(json.dumps(overall, indent=2, allow_nan=True))
    return table


# --------------------------------------------------------------------------------------
# synthetic data
# --------------------------------------------------------------------------------------
def synthesize(
    params: Params,
    times: Sequence[float] | np.ndarray,
    *,
    noise: float = 0.0,
    seed: int = 0,
    n_layers: int = 10,
    thickness: float = 50.0,
    condition: str | None = None,
    n_cells: int | None = None,
    tol: float | None = None,
) -> pd.DataFrame:
    """Layer data from a simulation plus Gaussian noise, to test fitting.

    The velocities are exactly what :func:`fit` simulates (:func:`simulated_layer_velocities`
    at the same times), plus independent normal noise of standard deviation ``noise``
    (um/h) on each velocity, drawn by ``numpy.random.default_rng(seed)`` in (layer, time)
    order; radii are noise-free. Times after the simulated closure are left out.

    Returns:
        A layer table (``layer``, ``time``, ``velocity``, ``radius``, [``condition``]).
    """
    if not (noise >= 0) or not math.isfinite(noise):
        raise ParameterError(f"noise must be a finite standard deviation >= 0 um/h, got {noise!r}")
    times = np.unique(np.asarray(times, dtype=float))
    sim = simulated_layer_velocities(params, times, n_layers, thickness, n_cells=n_cells, tol=tol)
    rng = np.random.default_rng(seed)
    rows = []
    for layer in range(n_layers):
        for k, t in enumerate(times):
            if not np.isfinite(sim.inward[k, layer]):
                continue
            rows.append({"layer": layer + 1, "time": float(t), "velocity": float(sim.inward[k, layer]),
                         "radius": float(sim.radius[k, layer])})
    table = pd.DataFrame(rows)
    if noise > 0:
        table["velocity"] = table["velocity"] + rng.normal(0.0, noise, len(table))
    if condition is not None:
        table["condition"] = condition
    return validate_layer_table(table, "synthetic data")
