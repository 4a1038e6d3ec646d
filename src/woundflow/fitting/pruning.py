"""Bound-and-prune grid search: the exhaustive grid search's best points for a fraction of its simulations.

The paper's error (`Sec.Fitting`) is E = sqrt(S), S the sum over the data times t_k of the
squared residuals at t_k. A simulation passes the data times in order, so after t_k the
partial sum S_k is known and sqrt(S_k) <= E. A grid point stops (is *pruned*) as soon as
that lower bound exceeds the error of the k-th best point found so far: it can never be
among the best k (:meth:`~woundflow.fitting.objective.LayerObjective.bounded_error`).

Why the answer is exactly the exhaustive one:

* Same numbers. A pruned run is the exhaustive run stopped early: same solver, resolution
  and output times (the data times), and the solver's steps up to an output time do not
  depend on later ones. A point that is not pruned gets its error from the same code as in
  an exhaustive search, bit for bit.
* A true bound. S is added up data time after data time in both modes; a floating-point
  sum of non-negative terms never decreases, so the stored S_k is <= the exhaustive S
  bitwise, and sqrt is monotone.
* A safe threshold. A point is pruned only if its bound is *strictly* greater than T, the
  exact error of the k-th best of some fully evaluated points, so T >= E_k, the k-th best
  error of the grid: a pruned point's error is > E_k, so it cannot be in the best k, not
  even through a tie (ties rank by grid order).
* A certificate. At the end every pruned bound is checked against the final k-th best exact
  error; a point failing the check would be evaluated fully (it cannot happen; the check
  keeps the result exact even if a threshold were wrong).
* Failed points (the solver raised) are failed in both modes, except that a point pruned
  before it would fail is pruned; neither is ever ranked.

The search runs in rounds, each a resumable sweep on :func:`woundflow.sweeps.run_points`
(local processes or Dask) with its own store ``OUT/search-topK/round-NN/results.sqlite``
whose point function carries that round's threshold:

0. ``seed``: a spread-out sample of 4 k points (a fixed pseudo-random order), in full;
1. ``spread``: the next 1/64 of the grid in that order, pruned against the seed's k-th best
   (so that the incumbents come from every region of the grid, not one basin);
2. ``neighbours``: the grid neighbours (one step along one axis) of the current best k not
   yet evaluated, pruned against their k-th best, repeated until the best k's neighbours
   have all been evaluated (the incumbent is then usually the final k-th best already);
3. ``rest``: every other point, pruned against the k-th best so far.

Each round's points and threshold depend only on the stored results of the rounds before,
so a search killed at any moment (kill -9) and started again ends with the same table as an
uninterrupted one.
"""

from __future__ import annotations

import hashlib
import math
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np
import pandas as pd

from woundflow.errors import ParameterError
from woundflow.fitting.objective import LayerObjective
from woundflow.sweeps.engine import results_table, run_points
from woundflow.sweeps.executors import make_executor
from woundflow.sweeps.grid import point_key
from woundflow.sweeps.outcomes import function_spec
from woundflow.sweeps.store import STORE_NAME, ResultStore

__all__ = ["BoundedLayerError", "PrunedSearch", "pruned_search", "DEFAULT_TOP_K"]

#: How many of the best grid points a pruned search returns exactly (with their errors).
DEFAULT_TOP_K = 20


@dataclass(frozen=True, eq=False)
class BoundedLayerError:
    """Point function of a pruned round: :meth:`LayerObjective.bounded_error` with a fixed threshold.

    Attributes:
        objective: The fit's objective.
        prune_above: Stop a simulation once its error's lower bound is > this (inf: never).
        grid: Digest of the whole grid (a round belongs to one search).
    """

    objective: LayerObjective
    prune_above: float = math.inf
    grid: str = ""

    def __call__(self, params: dict[str, float]) -> dict[str, float]:
        return self.objective.bounded_error(params, self.prune_above)

    def spec(self) -> dict[str, Any]:
        """The objective's spec, the threshold and the grid (a round resumes only with the same)."""
        return {**function_spec(self.objective), "prune_above": self.prune_above, "grid": self.grid}


class PrunedSearch(NamedTuple):
    """Outcome of :func:`pruned_search`.

    Attributes:
        table: One row per grid point (``grid.csv``): parameters, outcomes (``error``,
            ``error_lower_bound``, ``pruned_at``, ...), ``status`` (``done``, ``pruned`` or
            ``failed``), ``message``.
        rounds: Per round: ``round``, ``kind``, ``points``, ``threshold``, ``pruned``,
            ``failed``, ``simulated_hours``, ``elapsed_s``.
        top_k: How many best points are exact.
        threshold: The final k-th best error (every pruned bound is above it).
        n_failed: Failed points.
        elapsed_s: Wall time of this call (s).
    """

    table: pd.DataFrame
    rounds: list[dict[str, Any]]
    top_k: int
    threshold: float
    n_failed: int
    elapsed_s: float


def _exact(record: Mapping[str, Any]) -> float:
    """The exact error of a record (NaN if failed or pruned)."""
    return float(record["outcomes"].get("error", math.nan)) if record["status"] == "done" else math.nan


def _is_pruned(record: Mapping[str, Any]) -> bool:
    return record["status"] == "done" and math.isfinite(float(record["outcomes"].get("pruned_at", math.nan)))


def _ranked(records: Mapping[str, Mapping[str, Any]], order: Mapping[str, int]) -> list[tuple[float, int]]:
    """(error, grid index) of the points with a finite exact error, best first (ties: grid order)."""
    return sorted((e, order[key]) for key, r in records.items() if math.isfinite(e := _exact(r)))


def _kth_best(records: Mapping[str, Mapping[str, Any]], order: Mapping[str, int], k: int) -> float:
    """The k-th best exact error among the records (inf if fewer than k)."""
    ranked = _ranked(records, order)
    return ranked[k - 1][0] if len(ranked) >= k else math.inf


def _neighbours(flat: Sequence[int], shape: tuple[int, ...]) -> set[int]:
    """Flat grid indices one step along one axis from any of ``flat``."""
    out: set[int] = set()
    for index in flat:
        multi = np.unravel_index(index, shape)
        for axis, n in enumerate(shape):
            for step in (-1, 1):
                if 0 <= multi[axis] + step < n:
                    moved = list(multi)
                    moved[axis] += step
                    out.add(int(np.ravel_multi_index(tuple(moved), shape)))
    return out


def _chunk_size(n_points: int, n_workers: int) -> int:
    """Points per task of a round: about 16 tasks per worker, at most 512 (pruned points are cheap,
    and each task is one transaction of the store)."""
    return max(1, min(512, math.ceil(n_points / (16 * max(1, n_workers)))))


def grid_digest(keys: Sequence[str]) -> str:
    """A digest of the grid's point keys, in order (names the search's folder)."""
    return hashlib.sha1("\n".join(keys).encode()).hexdigest()[:12]


def pruned_search(
    points: Sequence[Mapping[str, float]],
    shape: Sequence[int],
    out_dir: str | Path,
    objective: LayerObjective,
    *,
    top_k: int = DEFAULT_TOP_K,
    workers: int | None = None,
    scheduler: str | None = None,
    client: Any = None,
    executor: Any = None,
    chunk_size: int | None = None,
    max_rounds: int = 100,
    description: str = "fit",
    **options: Any,
) -> PrunedSearch:
    """The grid's best ``top_k`` points with their exact errors, as an exhaustive search ranks them.

    Args:
        points: Every grid point (full parameter dicts) in grid order, the last axis
            fastest (:func:`~woundflow.sweeps.grid.grid_table`).
        shape: Number of values of each axis (their product is ``len(points)``).
        out_dir: Output folder; the rounds' stores go to ``out_dir/search-topK/round-NN``; another grid or
            base in the same folder is refused by the stores (their spec holds the grid digest and the run).
        objective: The fit's objective.
        top_k: How many best points must be exact (>= 1).
        workers, scheduler, client, executor: Where the points run (as for ``run_points``).
        chunk_size: Points per task (default :func:`_chunk_size` per round).
        max_rounds: Most neighbour rounds (the search stays exact if they are cut short).
        description: Label of the progress bars.
        **options: For :func:`~woundflow.sweeps.run_points` (``progress``, ``retry_failed``).

    Returns:
        A :class:`PrunedSearch`; its table lists every point in grid order.
    """
    start = time.perf_counter()
    shape = tuple(int(n) for n in shape)
    if int(top_k) < 1:
        raise ParameterError(f"top_k must be >= 1, got {top_k!r}")
    if math.prod(shape) != len(points):
        raise ParameterError(f"a grid of shape {shape} has {math.prod(shape)} points, got {len(points)}")
    top_k = int(top_k)
    points = [dict(p) for p in points]
    keys = [point_key(p) for p in points]
    order = {key: i for i, key in enumerate(keys)}
    digest = grid_digest(keys)
    # one folder per k, not per grid: another run in the same --out is refused by the stores' identity
    folder = Path(out_dir) / f"search-top{top_k}"
    records: dict[str, dict] = {}
    rounds: list[dict[str, Any]] = []
    owned = executor is None
    executor = executor or make_executor(workers, scheduler, client)

    def run_round(kind: str, indices: Sequence[int] | np.ndarray, threshold: float) -> None:
        number = len(rounds)
        chosen = [points[i] for i in sorted(set(int(i) for i in indices))]
        began = time.perf_counter()
        function = BoundedLayerError(objective, float(threshold), digest)
        size = chunk_size or _chunk_size(len(chosen), executor.n_workers)
        round_dir = folder / f"round-{number:02d}"
        run_points(
            chosen,
            round_dir,
            function,
            executor=executor,
            results_name=None,
            chunk_size=size,
            description=f"{description}: round {number} ({kind})",
            **options,
        )
        with ResultStore(round_dir / STORE_NAME) as store:
            got = store.records([point_key(p) for p in chosen])
        records.update(got)
        rounds.append(
            {
                "round": number,
                "kind": kind,
                "points": len(chosen),
                "threshold": float(threshold),
                "pruned": sum(_is_pruned(r) for r in got.values()),
                "failed": sum(r["status"] == "failed" for r in got.values()),
                "simulated_hours": math.fsum(r["outcomes"].get("simulated_time", 0.0) for r in got.values()),
                "elapsed_s": time.perf_counter() - began,
            }
        )

    try:
        spread = np.random.default_rng(0).permutation(len(points))
        n_seed = min(len(points), 4 * top_k)
        run_round("seed", spread[:n_seed], math.inf)
        n_spread = len(points) // 64
        if n_spread:
            run_round("spread", spread[n_seed : n_seed + n_spread], _kth_best(records, order, top_k))
        for _ in range(max_rounds):
            best = [index for _, index in _ranked(records, order)[:top_k]]
            fresh = [i for i in _neighbours(best, shape) if keys[i] not in records]
            if not fresh:
                break
            run_round("neighbours", fresh, _kth_best(records, order, top_k))
        remaining = [i for i, key in enumerate(keys) if key not in records]
        if remaining:
            run_round("rest", remaining, _kth_best(records, order, top_k))
        while True:  # the certificate: every pruned bound above the final k-th best
            threshold = _kth_best(records, order, top_k)
            doubtful = [
                order[key]
                for key, r in records.items()
                if _is_pruned(r) and not float(r["outcomes"]["error_lower_bound"]) > threshold
            ]
            if not doubtful:
                break
            run_round("check", doubtful, math.inf)
    finally:
        if owned:
            executor.close()
    table = results_table(points, records, keys)
    if "pruned_at" in table.columns:
        table.loc[np.isfinite(table["pruned_at"].astype(float)) & (table["status"] == "done"), "status"] = "pruned"
    n_failed = int((table["status"] == "failed").sum())
    return PrunedSearch(table, rounds, top_k, threshold, n_failed, time.perf_counter() - start)
