"""Bound-and-prune grid search: the exhaustive grid search's answer for a fraction of the simulated time.

The paper's error (`Sec.Fitting`) is E = sqrt(S), S = sum over data times t_k of the squared
residuals at t_k. A simulation runs forward through the data times, so after t_k the partial
sum S_k is known, and S_k <= S: sqrt(S_k) is a lower bound of the point's final error. A grid
point can stop (be *pruned*) once that bound exceeds the error of the k-th best point found so
far: it can never enter the best k.

Exactness, step by step:

* Same numbers. The pruned run is the exhaustive run stopped early: the same solver, the
  same resolution, the same output times (the data times); the solver's steps up to an output
  time never depend on later ones (:func:`woundflow.solvers.lagrangian.run`, ``stop``). The
  error of a point that is not pruned is computed by the same code in both modes
  (:func:`grid_error`), so it is bitwise the same number.
* A true bound. S is accumulated one data time after the other, in the same order in both
  modes, and a floating-point sum of non-negative terms never decreases: the stored partial
  sum is bitwise <= the sum the exhaustive run reaches, and sqrt is monotone.
* The right threshold. A point is pruned only if its bound is *strictly* greater than a
  threshold T that is the exact error of the k-th best of a set of fully evaluated points,
  so T >= E_k (the k-th best error of the whole grid). The pruned point's error is then
  > E_k: it cannot be in the best k, not even by a tie (ties are ranked by grid order).
* A certificate. At the end every pruned bound is checked against the final k-th best
  exact error; a point that failed the check would be evaluated fully (it cannot happen; the
  check makes the result exact even if a threshold were wrong).
* Failed points (the solver raised) are failed in both modes, except that a point pruned
  before it would have failed is pruned; neither kind is ever ranked.

The search runs in rounds on :func:`woundflow.sweeps.run_points`, each round a resumable
sweep with its own store in ``OUT/search/round-NN`` whose point function carries the round's
threshold: round 0 a coarse sub-grid, evaluated fully; then rounds of the grid neighbours
(one step along each axis) of the current best k, pruned against their k-th best, until the
best k's neighbours have all been evaluated; then one round of every remaining point. Each
round's points and threshold are functions of the earlier rounds' stored results only, so a
search killed at any moment and run again gives exactly the same table.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Mapping, NamedTuple, Sequence

import numpy as np
import pandas as pd
from scipy.interpolate import CubicSpline

from woundflow.analysis.material_points import layer_model_points
from woundflow.errors import ParameterError
from woundflow.params import Params
from woundflow.sweeps.engine import results_table, run_points
from woundflow.sweeps.executors import make_executor
from woundflow.sweeps.grid import point_key
from woundflow.sweeps.outcomes import function_spec, onset_ratio, solver_options
from woundflow.sweeps.store import STORE_NAME, ResultStore

__all__ = ["BoundedLayerError", "grid_error", "pruned_search", "PrunedSearch", "spline_weights", "DEFAULT_TOP_K"]

#: How many of the best grid points a pruned search returns exactly (with their errors).
DEFAULT_TOP_K = 20


# --------------------------------------------------------------------------------------
# the bounded error of one point
# --------------------------------------------------------------------------------------
@functools.lru_cache(maxsize=16)
def _spline_weights(X_bytes: bytes, points_bytes: bytes) -> np.ndarray:
    X = np.frombuffer(X_bytes)
    return CubicSpline(X, np.eye(X.size), axis=0)(np.frombuffer(points_bytes))


def spline_weights(X_nodes: np.ndarray, X_points: np.ndarray) -> np.ndarray:
    """Matrix W with ``W @ values`` = the not-a-knot cubic spline of nodal ``values`` at ``X_points``.

    The spline is linear in the values, so one matrix (cached per mesh) replaces building a
    spline per data time; it is what
    :func:`~woundflow.analysis.material_points.sample_at_material_points` computes.
    """
    return _spline_weights(np.ascontiguousarray(X_nodes, float).tobytes(),
                           np.ascontiguousarray(X_points, float).tobytes())


class _Accumulator:
    """The solver's stop hook: adds each data time's squared residuals, stops past the threshold."""

    def __init__(self, blocks: list[tuple[np.ndarray, np.ndarray]], X_points: np.ndarray, prune_above: float):
        self.blocks = blocks
        self.X_points = X_points
        self.prune_above = prune_above
        self.n_done = 0  # data times accumulated
        self.squares = 0.0
        self._weights: np.ndarray | None = None

    def __call__(self, t: float, X: np.ndarray, r: np.ndarray, v: np.ndarray) -> bool:
        if self._weights is None:
            self._weights = spline_weights(X, self.X_points)
        velocity, layer = self.blocks[self.n_done]
        simulated = -(self._weights @ v)[layer]
        residual = velocity - np.where(np.isfinite(simulated), simulated, 0.0)
        self.squares += float(np.dot(residual, residual))
        self.n_done += 1
        return math.sqrt(self.squares) > self.prune_above


def _time_blocks(objective: Any) -> list[tuple[np.ndarray, np.ndarray]]:
    """Per distinct data time: the observed velocities and the layer index of each (data order)."""
    t_index, l_index = objective._index
    velocity = objective.observations.velocity
    return [(velocity[t_index == k], l_index[t_index == k]) for k in range(objective.observations.times.size)]


def grid_error(objective: Any, params: Mapping[str, float], prune_above: float = math.inf) -> dict[str, float]:
    """The paper's error of one grid point, or a lower bound of it once that exceeds ``prune_above``.

    Runs the fit's simulation (:meth:`LayerObjective.simulate`: the data times as output
    times) with a stop hook that adds each data time's squared residuals as the solver
    passes it (time after time; within a time in data order) and stops the run when the
    square root of the partial sum is > ``prune_above``. Data after a simulated closure
    count as in :class:`LayerObjective` (simulated velocity 0; ``reject``: infinite error).

    Returns:
        Outcomes: ``error`` (NaN if pruned), ``error_lower_bound`` (the error itself if not
        pruned), ``pruned_at`` (the data time (h) after which the run stopped; NaN if not
        pruned), ``simulated_time`` (h), ``closure_time``, ``onset_time``, ``onset_ratio``
        and ``n_after_closure`` (NaN if pruned: not known).

    Raises:
        SolverError: The simulation failed before it could be stopped.
        ParameterError: The layers reach beyond ``r_out``.
    """
    from woundflow.solvers.lagrangian import run

    observations = objective.observations
    times = observations.times
    blocks = _time_blocks(objective)
    p = Params(**params)
    X_points = layer_model_points(p.r0, observations.n_layers, objective.thickness)
    if X_points.max() > p.r_out:
        raise ParameterError(f"{observations.n_layers} layers of {objective.thickness:g} um reach beyond "
                             f"r_out = {p.r_out:g} um")
    hook = _Accumulator(blocks, X_points, float(prune_above))
    raw = run(p, float(times.max()), output_times=times, stop=hook, stretches=False,
              **solver_options(objective.n_cells, objective.tol))
    closed = not math.isnan(raw.closure_time)
    if hook.n_done < times.size and not closed:  # stopped by the hook
        nan = math.nan
        stopped = float(times[hook.n_done - 1])
        return {"error": nan, "error_lower_bound": math.sqrt(hook.squares), "pruned_at": stopped,
                "simulated_time": stopped, "closure_time": nan, "onset_time": nan, "onset_ratio": nan,
                "n_after_closure": nan}
    squares, n_after = hook.squares, 0
    for k in range(hook.n_done, times.size):
        velocity, _ = blocks[k]
        if raw.time.size and raw.time[-1] == times[k]:  # closed exactly at a data time
            simulated = -(spline_weights(raw.X, X_points) @ raw.v[-1])[blocks[k][1]]
            residual = velocity - simulated
        else:  # after closure: the tissue has stopped
            residual = velocity
            n_after += velocity.size
        squares += float(np.dot(residual, residual))
    error = math.inf if (n_after and objective.after_closure == "reject") else math.sqrt(squares)
    return {"error": error, "error_lower_bound": error, "pruned_at": math.nan,
            "simulated_time": float(raw.closure_time) if closed else float(times.max()),
            "closure_time": float(raw.closure_time), "onset_time": float(raw.onset_time),
            "onset_ratio": onset_ratio(raw.onset_time, raw.closure_time), "n_after_closure": float(n_after)}


@dataclass(frozen=True, eq=False)
class BoundedLayerError:
    """Point function of a pruned search round: :func:`grid_error` with a fixed threshold.

    Attributes:
        objective: The fit's :class:`LayerObjective`.
        prune_above: Stop a simulation once its error's lower bound is > this (inf: never).
    """

    objective: Any
    prune_above: float = math.inf

    def __call__(self, params: dict[str, float]) -> dict[str, float]:
        return grid_error(self.objective, params, self.prune_above)

    def spec(self) -> dict[str, Any]:
        """The objective's spec plus the threshold (a round resumes only with the same one)."""
        return {**function_spec(self.objective), "prune_above": self.prune_above}


# --------------------------------------------------------------------------------------
# the search
# --------------------------------------------------------------------------------------
class PrunedSearch(NamedTuple):
    """Outcome of :func:`pruned_search`.

    Attributes:
        table: One row per grid point (as ``grid.csv``): parameters, outcomes, ``status``
            (``done``, ``pruned``, ``failed``), ``message``.
        rounds: Per round: ``points``, ``threshold``, ``pruned``, ``failed``, ``computed``.
        top_k: How many best points are exact.
        threshold: The final k-th best error (every pruned bound is above it).
        n_failed: Failed points.
        elapsed_s: Wall time (s).
    """

    table: pd.DataFrame
    rounds: list[dict[str, Any]]
    top_k: int
    threshold: float
    n_failed: int
    elapsed_s: float


def _kth_best(records: Mapping[str, Mapping[str, Any]], k: int) -> float:
    """The k-th smallest finite exact error among the records (inf if fewer than k)."""
    errors = sorted(e for r in records.values() if r["status"] == "done"
                    and math.isfinite(e := float(r["outcomes"].get("error", math.nan))))
    return errors[k - 1] if len(errors) >= k else math.inf


def _best_keys(records: Mapping[str, Mapping[str, Any]], order: Mapping[str, int], k: int) -> list[str]:
    """Keys of the best k exact points, ranked by (error, grid order)."""
    ranked = sorted((float(r["outcomes"]["error"]), order[key], key) for key, r in records.items()
                    if r["status"] == "done" and math.isfinite(float(r["outcomes"].get("error", math.nan))))
    return [key for _, _, key in ranked[:k]]


def _coarse_indices(shape: tuple[int, ...], budget: int) -> np.ndarray:
    """Flat indices of a sub-grid (every s-th value of each axis, ends included) of <= budget points."""
    def axis(n: int, stride: int) -> list[int]:
        return sorted({*range(0, n, stride), n - 1})

    stride = 1
    while math.prod(len(axis(n, stride)) for n in shape) > budget and stride < max(shape):
        stride += 1
    axes = [axis(n, stride) for n in shape]
    mesh = np.meshgrid(*axes, indexing="ij")
    return np.ravel_multi_index(tuple(m.ravel() for m in mesh), shape)


def _neighbours(flat: Sequence[int], shape: tuple[int, ...]) -> set[int]:
    """Flat indices one step along one axis from any of ``flat``."""
    out: set[int] = set()
    for index in flat:
        multi = np.unravel_index(index, shape)
        for axis, n in enumerate(shape):
            for step in (-1, 1):
                j = multi[axis] + step
                if 0 <= j < n:
                    moved = list(multi)
                    moved[axis] = j
                    out.add(int(np.ravel_multi_index(tuple(moved), shape)))
    return out


def _round(points, keys, indices, round_dir: Path, objective, threshold, executor, options) -> dict[str, dict]:
    """Run one round (resumable sweep) and return its stored records by key."""
    chosen = [points[i] for i in indices]
    function = BoundedLayerError(objective, float(threshold))
    run_points(chosen, round_dir, function, executor=executor, results_name=None, **options)
    with ResultStore(round_dir / STORE_NAME) as store:
        return store.records([keys[i] for i in indices])


def pruned_search(
    points: Sequence[Mapping[str, float]],
    shape: tuple[int, ...],
    out_dir: str | Path,
    objective: Any,
    *,
    top_k: int = DEFAULT_TOP_K,
    coarse_budget: int | None = None,
    workers: int | None = None,
    scheduler: str | None = None,
    client: Any = None,
    executor: Any = None,
    max_rounds: int = 64,
    description: str = "fit",
    **options: Any,
) -> PrunedSearch:
    """The best ``top_k`` points of a grid, exactly as an exhaustive search ranks them.

    Args:
        points: Every grid point (full parameter dicts) in grid order, the last axis
            fastest (:func:`~woundflow.sweeps.grid.grid_table`).
        shape: Number of values of each axis (``prod(shape) == len(points)``).
        out_dir: Folder of the round stores (``OUT/search/round-NN/results.sqlite``).
        objective: The fit's :class:`LayerObjective`.
        top_k: How many best points must be exact (>= 1).
        coarse_budget: Points of round 0's sub-grid (default: 1/64 of the grid, at least
            ``4 top_k``).
        workers, scheduler, client, executor: Where the points run (as for ``run_points``).
        max_rounds: Most neighbour rounds before the final round.
        description: Label of the progress bars.
        **options: For :func:`~woundflow.sweeps.run_points` (chunk_size, progress, retry_failed).

    Returns:
        A :class:`PrunedSearch`; its table lists every point.
    """
    import time

    start = time.perf_counter()
    if int(top_k) < 1:
        raise ParameterError(f"top_k must be >= 1, got {top_k!r}")
    if math.prod(shape) != len(points):
        raise ParameterError(f"grid shape {shape} does not hold {len(points)} points")
    top_k = int(top_k)
    out_dir = Path(out_dir)
    points = [dict(p) for p in points]
    keys = [point_key(p) for p in points]
    order = {key: i for i, key in enumerate(keys)}
    budget = coarse_budget or max(4 * top_k, len(points) // 64)
    records: dict[str, dict] = {}
    rounds: list[dict[str, Any]] = []
    owned = executor is None
    executor = executor or make_executor(workers, scheduler, client)

    def run_round(indices: Sequence[int], threshold: float) -> None:
        number = len(rounds)
        indices = sorted(set(int(i) for i in indices))
        options["description"] = f"{description} round {number} ({len(indices)} points)"
        got = _round(points, keys, indices, out_dir / "search" / f"round-{number:02d}", objective,
                     threshold, executor, options)
        records.update(got)
        statuses = [r["status"] for r in got.values()]
        rounds.append({"round": number, "points": len(indices), "threshold": threshold,
                       "pruned": sum(math.isfinite(float(r["outcomes"].get("pruned_at", math.nan)))
                                     for r in got.values()),
                       "failed": statuses.count("failed")})

    try:
        run_round(_coarse_indices(shape, budget), math.inf)
        for _ in range(max_rounds):
            best = [order[key] for key in _best_keys(records, order, top_k)]
            fresh = [i for i in _neighbours(best, shape) if keys[i] not in records]
            if not fresh:
                break
            run_round(fresh, _kth_best(records, top_k))
        remaining = [i for i, key in enumerate(keys) if key not in records]
        if remaining:
            run_round(remaining, _kth_best(records, top_k))
        for _ in range(max_rounds):  # the certificate: every pruned bound above the final k-th best
            threshold = _kth_best(records, top_k)
            doubtful = [order[key] for key, r in records.items()
                        if math.isfinite(float(r["outcomes"].get("pruned_at", math.nan)))
                        and not float(r["outcomes"]["error_lower_bound"]) > threshold]
            if not doubtful:
                break
            run_round(doubtful, math.inf)
    finally:
        if owned:
            executor.close()
    threshold = _kth_best(records, top_k)
    table = results_table(points, records, keys)
    pruned = np.isfinite(table["pruned_at"].astype(float)) & (table["status"] == "done")
    table.loc[pruned, "status"] = "pruned"
    n_failed = int((table["status"] == "failed").sum())
    return PrunedSearch(table, rounds, top_k, threshold, n_failed, time.perf_counter() - start)
