"""Fitting the model to layer velocities: grid search on the sweep engine, then refinement.

The paper (appendix `Sec.Fitting`) calibrates the model by a brute-force grid search
minimizing the error of :mod:`woundflow.fitting.objective`. :func:`fit` runs that grid
search on :func:`woundflow.sweeps.run_points` (resumable, local or Dask), then a bounded
local refinement (``scipy.optimize.least_squares`` on the residual vector, multi-start
from the best grid points) that never ends worse than the grid's best, and writes
``fit.json``, ``grid.csv`` and the figures.
"""

from __future__ import annotations

import json
import math
import warnings
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np
import pandas as pd

from woundflow.errors import DataFileError, ParameterError, SolverError, WoundflowError
from woundflow.fitting.likelihood import GaussianLikelihood, maximize_likelihood
from woundflow.fitting.objective import LayerObjective, LayerObservations, information_criteria
from woundflow.fitting.pruning import DEFAULT_TOP_K, pruned_search
from woundflow.fitting.uncertainty import ProfileResult, parameter_uncertainty, profile_likelihood
from woundflow.io.layers import implausible_layer_data
from woundflow.params import Params
from woundflow.sweeps.engine import run_points, write_table
from woundflow.sweeps.executors import SerialExecutor, make_executor
from woundflow.sweeps.grid import (
    MODEL_PARAMETERS,
    OPTIONAL_PARAMETERS,
    full_points,
    grid_table,
    params_dict,
    parse_values,
)
from woundflow.sweeps.outcomes import check_solver_options
from woundflow.validation import check_number

__all__ = [
    "FitResult",
    "fit",
    "compare_fits",
    "PAPER_GRIDS",
    "paper_grid",
]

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
        profiles: The profile likelihoods (``profile=True``), else None.
    """

    grid_best: dict[str, Any]
    refined_best: dict[str, Any]
    grid: pd.DataFrame
    summary: dict[str, Any]
    out_dir: Path
    profiles: ProfileResult | None = None

    @property
    def intervals(self) -> dict[str, dict[str, Any]] | None:
        """Profile-likelihood intervals ``{name: {"lower", "upper", "level", "identifiable", ...}}``."""
        return None if self.profiles is None else self.profiles.intervals


def check_fit_inputs(
    observations: LayerObservations,
    points: Sequence[Mapping[str, float]],
    thickness: float,
    n_cells: int | None,
    tol: float | None,
    check_data: bool = True,
    space_tol: float | None = None,
) -> None:
    """Check what a fit needs before any grid point runs (a bad option would fail every point).

    Raises:
        ParameterError: ``thickness`` not > 0, the data's layers reaching beyond r_out for some
            grid point, or a solver option out of range.
        DataFileError: With ``check_data``, data that look like a sign or unit mistake.
    """
    thickness = check_number(thickness, "layer thickness (--layer-thickness)", minimum=0.0, lo_open=True, unit="um")
    check_solver_options(1.0, n_cells, tol, None, space_tol)
    reach = max(p["r0"] + observations.n_layers * thickness - p["r_out"] for p in points)
    if reach > 1e-9:
        worst = max(points, key=lambda p: p["r0"] + observations.n_layers * thickness - p["r_out"])
        raise ParameterError(
            f"{observations.source}: {observations.n_layers} layers of {thickness:g} um from r0 = {worst['r0']:g} um "
            f"reach {worst['r0'] + observations.n_layers * thickness:g} um, beyond r_out = {worst['r_out']:g} um; "
            "use fewer layers, a smaller --layer-thickness or a larger r_out (--set r_out=...)"
        )
    reasons = implausible_layer_data(observations.table()) if check_data else []
    if reasons:
        raise DataFileError(
            f"{observations.source}: the data look like a sign or unit mistake: {'; '.join(reasons)} "
            "(--skip-data-checks, or fit(..., check_data=False), fits them anyway)"
        )


def _grid_best(
    grid: pd.DataFrame, n_failed: int, observations: LayerObservations, out_dir: Path, n_starts: int, check_data: bool
) -> pd.DataFrame:
    """The best grid rows; a SolverError saying why when none has a finite error, and a warning
    when most data fall after the best point's simulated closure (a time unit or origin mistake)."""
    best = _best_rows(grid, max(1, n_starts))
    if best.empty:
        failed = grid[grid["status"] == "failed"]
        reason = failed["message"].iloc[0] if len(failed) else "every error is infinite (after_closure='reject'?)"
        raise SolverError(
            f"no grid point gave a finite error ({n_failed} of {len(grid)} failed; "
            f"table: {out_dir / 'grid.csv'}); first: {reason}"
        )
    after = float(best.iloc[0].get("n_after_closure", 0.0))
    if check_data and after > 0.5 * len(observations):
        warnings.warn(
            f"{observations.source}: {after:.0f} of {len(observations)} data points fall after the best "
            "grid point's simulated closure: check the time unit (h) and origin, or the grid",
            UserWarning,
            stacklevel=3,
        )
    return best


def _best_rows(grid: pd.DataFrame, n: int) -> pd.DataFrame:
    if "error" not in grid.columns:  # every point failed: no outcome columns at all
        return grid.iloc[:0]
    ok = grid[(grid["status"] == "done") & np.isfinite(grid["error"].astype(float))]
    return ok.sort_values(["error", "point"]).head(n)


def _refine(
    objective: LayerObjective,
    base: dict[str, float],
    free: list[str],
    bounds: dict[str, tuple[float, float]],
    start: dict[str, float],
    max_nfev: int,
) -> tuple[dict[str, float], float, int]:
    """Least squares on the paper's error from ``start``: (params, error, evaluations)."""
    best = maximize_likelihood(
        GaussianLikelihood(objective, "none"), base, free, bounds, start, max_nfev, tolerances=(1e-8, 1e-10, 1e-8)
    )
    return best.params, math.sqrt(best.chi2), best.nfev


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
    space_tol: float | None = None,
    figures: bool = True,
    name: str | None = None,
    weights: str = "auto",
    sigma: float | None = None,
    profile: bool = False,
    level: float = 0.95,
    check_data: bool = True,
    exhaustive: bool = False,
    top_k: int = DEFAULT_TOP_K,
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
        space_tol: Tolerance of the controlled mesh's spatial error estimate (None: the solver's; not with n_cells).
        figures: Draw the figures.
        name: Label of this model in ``fit.json`` (e.g. the grid name).
        weights, sigma: The likelihood (:class:`~woundflow.fitting.likelihood.GaussianLikelihood`):
            ``fit.json["likelihood"]`` holds its maximum (from the refined point), chi^2 per
            degree of freedom and the noise level; the grid search and ``refined_best`` stay
            on the paper's unweighted error.
        profile: Profile every free parameter from the maximum-likelihood point
            (:func:`~woundflow.fitting.uncertainty.profile_likelihood`): ``intervals`` in
            ``fit.json``, ``profiles.csv`` and ``profiles.png``.
        level: Confidence level of the profile intervals.
        check_data: Refuse data that look like a sign or unit mistake
            (:func:`~woundflow.io.layers.implausible_layer_data`) and warn when most data fall after
            the simulated closure; False fits them anyway (``fit --skip-data-checks``).
        exhaustive, top_k: Simulate every grid point fully (``landscape.png`` needs it); default: the
            pruned search of :mod:`woundflow.fitting.pruning`, exact for the best ``top_k`` (>= ``n_starts``).
        **sweep_options: For :func:`~woundflow.sweeps.run_points` (workers, scheduler, ...).

    Raises:
        ParameterError: A layer or solver option is out of range (checked before any point runs).
        DataFileError: The data look like a sign or unit mistake (unless ``check_data=False``).
        SolverError: No grid point could be simulated.
    """
    if int(n_starts) < 1 or int(max_nfev) < 1:
        raise ParameterError(f"n_starts and max_nfev must be >= 1, got {n_starts!r} and {max_nfev!r}")
    out_dir = Path(out_dir)
    objective = LayerObjective(observations, thickness, after_closure, n_cells, tol, space_tol=space_tol)
    points = full_points(base, grid_table(axes), source="grid")
    check_fit_inputs(observations, points, thickness, n_cells, tol, check_data, space_tol)
    free = [n for n, values in axes.items() if len(values) > 1]
    bounds = {n: (float(min(axes[n])), float(max(axes[n]))) for n in free}
    uncertainty: dict[str, Any] | None = None
    grid, log, grid_best, refined_best, starts = _search_and_refine(
        points,
        axes,
        base,
        name,
        out_dir,
        objective,
        observations,
        free,
        bounds,
        refine=refine,
        exhaustive=exhaustive,
        top_k=top_k,
        n_starts=n_starts,
        max_nfev=max_nfev,
        check_data=check_data,
        sweep_options=sweep_options,
    )
    if refine and free:
        uncertainty = _uncertainty(objective, refined_best, free, bounds)
    likelihood = GaussianLikelihood(objective, weights, sigma)
    statistics, profiles = _likelihood_summary(
        likelihood, refined_best["params"], free, bounds, refine, profile, level, sweep_options
    )
    summary = _summary(
        name, base, observations, after_closure, free, bounds, grid, log, grid_best, refined_best, starts
    )
    summary.update(
        uncertainty=uncertainty,
        likelihood=statistics,
        intervals=None if profiles is None else profiles.intervals,
    )
    if profiles is not None:
        profiles.table.to_csv(out_dir / "profiles.csv", index=False)
    (out_dir / "fit.json").write_text(json.dumps(summary, indent=2, allow_nan=True))
    if figures:
        _draw_figures(
            objective,
            Params(**refined_best["params"]),
            grid,
            free,
            out_dir,
            name,
            profiles,
            (uncertainty or {}).get("standard_errors"),
        )
    return FitResult(grid_best, refined_best, grid, summary, out_dir, profiles)


def _summary(
    name: str | None,
    base: Params,
    observations: LayerObservations,
    after_closure: str,
    free: list[str],
    bounds: dict[str, tuple[float, float]],
    grid: pd.DataFrame,
    log: dict[str, Any],
    grid_best: dict[str, Any],
    refined_best: dict[str, Any],
    starts: list[dict[str, Any]],
) -> dict[str, Any]:
    """The search's part of ``fit.json`` (:func:`fit` adds the uncertainty, likelihood and intervals)."""
    n_obs = len(observations)
    return {
        "model": name,
        "grid_best": grid_best,
        "refined_best": refined_best,
        # what `woundflow simulate --from-fit` needs to run the best fit: the fixed values too
        "base_parameters": base.model_dump(),
        "free_parameters": free,
        "bounds": bounds,
        "n_observations": n_obs,
        "n_grid_points": len(grid),
        "n_failed": log["n_failed"],
        "search": log,
        "information_criteria": information_criteria(refined_best["error"], n_obs, len(free)),
        "after_closure": after_closure,
        "data": observations.source,
        "refinement_starts": starts,
    }


def _search_and_refine(
    points: list[dict[str, float]],
    axes: Mapping[str, Sequence[float]],
    base: Params,
    name: str | None,
    out_dir: Path,
    objective: LayerObjective,
    observations: LayerObservations,
    free: list[str],
    bounds: dict[str, tuple[float, float]],
    *,
    refine: bool,
    exhaustive: bool,
    top_k: int,
    n_starts: int,
    max_nfev: int,
    check_data: bool,
    sweep_options: dict[str, Any],
) -> tuple[pd.DataFrame, dict[str, Any], dict[str, Any], dict[str, Any], list[dict[str, Any]]]:
    """The grid search and the refinement's starts of :func:`fit`, on one executor (its worker processes).

    Returns:
        The grid table, the search log, the grid's best entry, the refined best entry and the starts.
    """
    starts: list[dict[str, Any]] = []
    owned = sweep_options.get("executor") is None
    if owned:
        options = {k: sweep_options.get(k) for k in ("workers", "scheduler", "client")}
        sweep_options["executor"] = make_executor(**options)
    try:
        grid, log = _grid_search(
            points, axes, base, name, out_dir, objective, exhaustive, top_k, n_starts, sweep_options
        )
        best = _grid_best(grid, log["n_failed"], observations, out_dir, n_starts, check_data)
        row0 = best.iloc[0]
        grid_best = _entry(row0, row0["error"])
        refined_best = dict(grid_best)
        if refine and free:
            refined_best, starts = _refine_starts(
                objective, best, params_dict(base), free, bounds, max_nfev, grid_best, sweep_options["executor"]
            )
    finally:
        if owned:
            sweep_options.pop("executor").close()
    return grid, log, grid_best, refined_best, starts


def _refine_starts(
    objective: LayerObjective,
    best: pd.DataFrame,
    fixed: Mapping[str, Any],
    free: list[str],
    bounds: dict[str, tuple[float, float]],
    max_nfev: int,
    grid_best: dict[str, Any],
    executor: Any = None,
) -> tuple[dict[str, Any], list[dict[str, Any]]]:
    """Refine from each of the ``best`` grid rows: (the best entry found, one record per start).

    The starts are independent: they run at once on ``executor`` (the grid search's worker processes; None:
    one after the other here), each exactly as it would alone, and are taken in order (the first best wins).
    """
    refined_best = dict(grid_best)
    starts = []
    rows = [row for _, row in best.iterrows()]
    # the free values too: a start reads them from its base (a free parameter need not be a model one)
    bases = [{**fixed, **{n: float(row[n]) for n in dict.fromkeys([*MODEL_PARAMETERS, *free])}} for row in rows]
    task = _RefineStart(objective, tuple(free), dict(bounds), int(max_nfev))
    chunks = [[(str(i), point_base)] for i, point_base in enumerate(bases)]
    records: dict[str, dict[str, Any]] = {}
    for done in (executor or SerialExecutor()).run(task, chunks):
        records.update((record["key"], record) for record in done)
    for i, (row, point_base) in enumerate(zip(rows, bases, strict=True)):
        record = records[str(i)]
        if record["status"] != "done":
            raise SolverError(f"refinement start {i + 1} failed: {record['message']}")
        start = {n: float(row[n]) for n in free}
        end = {n: record["outcomes"][f"end.{n}"] for n in free}
        params, error, nfev = {**point_base, **end}, record["outcomes"]["error"], int(record["outcomes"]["nfev"])
        starts.append({"start": start, "start_error": float(row["error"]), "end": end, "error": error, "nfev": nfev})
        if error < refined_best["error"]:
            refined_best = _entry(params, error)
    return refined_best, starts


@dataclass(frozen=True, eq=False)
class _RefineStart:
    """One refinement start (:func:`_refine` from a grid point) as a point function of the sweep executors:
    ``error``, ``nfev`` and ``end.NAME`` per free parameter."""

    objective: LayerObjective
    free: tuple[str, ...]
    bounds: dict[str, tuple[float, float]]
    max_nfev: int

    def __call__(self, point_base: dict[str, Any]) -> dict[str, float]:
        start = {n: float(point_base[n]) for n in self.free}
        params, error, nfev = _refine(self.objective, point_base, list(self.free), self.bounds, start, self.max_nfev)
        return {"error": error, "nfev": float(nfev), **{f"end.{n}": float(params[n]) for n in self.free}}


def _uncertainty(
    objective: LayerObjective, refined_best: dict[str, Any], free: list[str], bounds: dict[str, tuple[float, float]]
) -> dict[str, Any] | None:
    """Local uncertainty of the refined optimum, None where it has no finite error or a neighbour fails."""
    if not math.isfinite(refined_best["error"]):
        return None
    try:
        return parameter_uncertainty(objective, refined_best["params"], free, bounds)
    except WoundflowError:  # a neighbour of the optimum could not be simulated
        return None


def _grid_search(
    points: list[dict[str, float]],
    axes: Mapping[str, Sequence[float]],
    base: Params,
    name: str | None,
    out_dir: Path,
    objective: LayerObjective,
    exhaustive: bool,
    top_k: int,
    n_starts: int,
    sweep_options: dict[str, Any],
) -> tuple[pd.DataFrame, dict[str, Any]]:
    """The grid table (also written to ``grid.csv``) and what the search did (``fit.json["search"]``)."""
    sweep_options.setdefault("description", f"fit {name}" if name else "fit")
    sweep_options["identity"] = {"base": params_dict(base)}
    shape, top_k = tuple(len(v) for v in axes.values()), max(int(top_k), int(n_starts))
    if exhaustive:
        result = run_points(points, out_dir, objective, results_name="grid.csv", **sweep_options)
        grid = result.table
        search: dict[str, Any] = {"mode": "exhaustive", "elapsed_s": result.elapsed_s}
    else:
        found = pruned_search(points, shape, out_dir, objective, top_k=top_k, **sweep_options)
        grid = found.table
        write_table(grid, out_dir / "grid.csv")
        search = {
            "mode": "pruned",
            "top_k": found.top_k,
            "threshold": found.threshold,
            "n_pruned": int((grid["status"] == "pruned").sum()),
            "rounds": found.rounds,
            "audit": found.audit,
            "elapsed_s": found.elapsed_s,
        }
    hours = grid["simulated_time"].astype(float) if "simulated_time" in grid.columns else pd.Series(dtype=float)
    screened = grid["screened_time"].astype(float) if "screened_time" in grid.columns else pd.Series(dtype=float)
    search.update(
        n_failed=int((grid["status"] == "failed").sum()),
        simulated_hours=math.fsum(hours.dropna()),
        screened_hours=math.fsum(screened.dropna()),  # on the coarse screening mesh (controlled-mesh searches)
    )
    return grid, search


def _likelihood_summary(
    likelihood: GaussianLikelihood,
    params: Mapping[str, float],
    free: list[str],
    bounds: dict[str, tuple[float, float]],
    refine: bool,
    profile: bool,
    level: float,
    sweep_options: Mapping[str, Any],
) -> tuple[dict[str, Any], ProfileResult | None]:
    """The likelihood's maximum (refined from ``params`` unless the weights are the paper's),
    its statistics and, if asked, the profiles."""
    optimum = dict(params)
    if refine and free and likelihood.mode != "none":  # with equal weights the refined point is the MLE
        optimum = maximize_likelihood(likelihood, optimum, free, bounds).params
    profiles = None
    if profile and free:
        profiles = profile_likelihood(
            likelihood,
            optimum,
            free,
            bounds,
            level=level,
            workers=sweep_options.get("workers"),
            scheduler=sweep_options.get("scheduler"),
        )
        optimum = profiles.optimum
    statistics = {
        **likelihood.statistics(optimum, len(free)),
        "params": {n: float(optimum[n]) for n in MODEL_PARAMETERS if n in optimum},
    }
    return statistics, profiles


def _draw_figures(
    objective: LayerObjective,
    params: Params,
    grid: pd.DataFrame,
    free: list[str],
    out_dir: Path,
    name: str | None,
    profiles: ProfileResult | None = None,
    standard_errors: Mapping[str, float] | None = None,
) -> None:
    import matplotlib.pyplot as plt  # the backend is the caller's choice (the CLI and tests pick Agg)

    from woundflow.fitting.plots import plot_fit, plot_landscape

    fig = plot_fit(objective, params, title=name, standard_errors=standard_errors, free=free)
    fig.savefig(out_dir / "fit.png", dpi=150)
    plt.close(fig)
    if len(free) >= 2:  # after a pruned search, cells known only by a bound are hatched
        fig = plot_landscape(grid, free, refined={n: float(getattr(params, n)) for n in free}, title=name)
        fig.savefig(out_dir / "landscape.png", dpi=150)
        plt.close(fig)
    if profiles is not None:
        from woundflow.fitting.plots import plot_profiles

        fig = plot_profiles(profiles)
        fig.savefig(out_dir / "profiles.png", dpi=120)
        plt.close(fig)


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
        summaries[name] = {
            k: result.summary[k]
            for k in ("grid_best", "refined_best", "base_parameters", "information_criteria", "free_parameters")
        }
        ic = result.summary["information_criteria"]
        rows.append(
            {
                "model": name,
                "error": result.refined_best["error"],
                "grid_error": result.grid_best["error"],
                "n_free": len(result.summary["free_parameters"]),
                "n_observations": result.summary["n_observations"],
                **ic,
                **result.refined_best["params"],
            }
        )
    table = pd.DataFrame(rows)
    for column in ("aic", "bic"):
        table[f"delta_{column}"] = table[column] - table[column].min()
    table.to_csv(out_dir / "comparison.csv", index=False)
    best = str(table.loc[table["aic"].idxmin(), "model"])
    overall = {
        "best_model": best,
        "criterion": "aic",
        "grid_best": summaries[best]["grid_best"],
        "refined_best": summaries[best]["refined_best"],
        "base_parameters": summaries[best]["base_parameters"],
        "models": summaries,
    }
    (out_dir / "fit.json").write_text(json.dumps(overall, indent=2, allow_nan=True))
    return table
