"""The sweep engine: run a point function over many parameter sets, resumably.

:func:`run_points` is the core: it opens (or resumes) the store in the output folder,
sends only the points without a stored result to an executor in chunks, writes each
chunk's records in one transaction as it arrives, and finally writes
``DIR/results.csv`` (one row per point, in the given order, a column per parameter
and outcome, then ``status`` and ``message``). The table depends only on the points
and the stored results, so an interrupted and resumed sweep writes the same table
as an uninterrupted one. :func:`sweep` is the closure/onset sweep of the CLI.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any, NamedTuple

import pandas as pd

from woundflow.errors import ParameterError, SolverError
from woundflow.params import Params
from woundflow.sweeps.executors import Chunk, make_executor
from woundflow.sweeps.grid import (
    MODEL_PARAMETERS,
    OPTIONAL_PARAMETERS,
    check_points_table,
    full_points,
    grid_table,
    params_dict,
    point_key,
)
from woundflow.sweeps.outcomes import ClosureOutcomes, function_spec
from woundflow.sweeps.progress import SweepProgress
from woundflow.sweeps.store import STORE_NAME, ResultStore, StoreError, SweepLock
from woundflow.validation import check_number

__all__ = [
    "SweepResult",
    "run_points",
    "sweep",
    "RESULTS_NAME",
    "NO_MESSAGE",
    "write_table",
    "auto_chunk_size",
    "store_spec",
]

#: File name of the final table inside the output folder.
RESULTS_NAME = "results.csv"
#: What a results CSV holds in ``message`` for a point without one (computed, pruned).
NO_MESSAGE = "-"


def write_table(table: pd.DataFrame, path: str | Path) -> Path:
    """Write a results table as CSV, ``message`` never empty (:data:`NO_MESSAGE` where there is none).

    An empty cell reads back as NaN, so a column of mostly empty messages with a few failures
    would be float in some of ``pandas.read_csv``'s chunks and text in others (its
    ``DtypeWarning``); with a placeholder the column is text throughout.
    """
    out = table.copy()
    if "message" in out.columns:
        message = out["message"].astype(object)
        out["message"] = message.where(message.notna() & (message.astype(str) != ""), NO_MESSAGE)
    out.to_csv(path, index=False)
    return Path(path)


class SweepResult(NamedTuple):
    """What a sweep produced.

    Attributes:
        table: One row per point (parameters, outcomes, status, message).
        out_dir: The output folder (store and ``results.csv``).
        n_points: Number of distinct points.
        n_cached: Points already in the store when this run started.
        n_computed: Points computed by this run.
        n_failed: Points recorded as failed (all runs).
        elapsed_s: Wall time of this run (s).
    """

    table: pd.DataFrame
    out_dir: Path
    n_points: int
    n_cached: int
    n_computed: int
    n_failed: int
    elapsed_s: float


def auto_chunk_size(n_pending: int, n_workers: int) -> int:
    """Points per task: about 16 tasks per worker, between 1 and 64 points each."""
    return max(1, min(64, math.ceil(n_pending / (16 * max(1, n_workers)))))


def _chunks(items: Sequence[tuple[str, dict]], size: int) -> list[Chunk]:
    return [list(items[i : i + size]) for i in range(0, len(items), size)]


def _column_default(name: str) -> Any:
    default = OPTIONAL_PARAMETERS.get(name)
    return math.nan if default is None else default


def results_table(
    points: Sequence[Mapping[str, float]], records: Mapping[str, Mapping[str, Any]], keys: Sequence[str] | None = None
) -> pd.DataFrame:
    """The final table: one row per point, parameters, outcomes, ``status``, ``message``.

    Points without a record (the sweep was stopped) have status ``missing``.
    """
    keys = [point_key(p) for p in points] if keys is None else keys
    param_columns = [n for n in MODEL_PARAMETERS] + [
        name for name in OPTIONAL_PARAMETERS if any(name in p for p in points)
    ]
    outcome_names: dict[str, None] = {}  # in order of first appearance (a dict: a record may have 1,000s)
    for done in records.values():
        outcome_names.update(dict.fromkeys(done["outcomes"]))
    outcome_columns = list(outcome_names)
    rows = []
    for index, (key, point) in enumerate(zip(keys, points, strict=False)):
        rec = records.get(key)
        row: dict[str, Any] = {"point": index}
        # A point omits an optional parameter at its default (border_tension 0, fiber_law "paper").
        row.update({n: point.get(n, _column_default(n)) for n in param_columns})
        outcomes = rec["outcomes"] if rec else {}
        row.update({n: outcomes.get(n, math.nan) for n in outcome_columns})
        row["status"] = rec["status"] if rec else "missing"
        row["message"] = rec["message"] if rec else ""
        rows.append(row)
    return pd.DataFrame(rows, columns=["point", *param_columns, *outcome_columns, "status", "message"])


def store_spec(
    function: Callable[[dict[str, float]], dict[str, Any]], identity: Mapping[str, Any] | None = None
) -> dict[str, Any]:
    """Everything a store's points depend on: the point function and its options (solver options,
    data digest), what defines the run (``identity``: base parameters, ``--set``), and the package
    version. A resume must present the same, or the store refuses it."""
    from woundflow import __version__

    spec = dict(function_spec(function))
    if identity:
        spec["run"] = dict(identity)
    spec["woundflow_version"] = __version__
    return spec


def run_points(
    points: Sequence[Mapping[str, float]],
    out_dir: str | Path,
    function: Callable[[dict[str, float]], dict[str, Any]],
    *,
    workers: int | None = None,
    scheduler: str | None = None,
    client: Any = None,
    executor: Any = None,
    chunk_size: int | None = None,
    retry_failed: bool = False,
    progress: bool = True,
    description: str = "sweep",
    on_records: Callable[[list[dict[str, Any]]], None] | None = None,
    results_name: str | None = RESULTS_NAME,
    identity: Mapping[str, Any] | None = None,
) -> SweepResult:
    """Evaluate ``function`` at every point, resuming from the store in ``out_dir``.

    Args:
        points: Parameter sets (dicts of every model parameter, as from
            :func:`~woundflow.sweeps.grid.full_points`).
        out_dir: Output folder; holds ``results.sqlite`` and the final table.
        function: Picklable point function (see :mod:`woundflow.sweeps.outcomes`).
        workers: Local processes (default all cores; 1 = in this process).
        scheduler: Address of a running ``dask.distributed`` scheduler (instead of local).
        client: A ``distributed.Client`` (instead of ``scheduler``).
        executor: Any executor object (overrides the three above).
        chunk_size: Points per task (default :func:`auto_chunk_size`).
        retry_failed: Run the points stored as failed again.
        progress: Show a progress bar (done, failed, time left) on stderr.
        description: Label of the progress bar.
        on_records: Called with each chunk's records after they are stored.
        results_name: File name of the final table (None: do not write it).
        identity: What else defines this run (e.g. ``{"base": {...}}``), recorded in the store;
            a resume with another identity, point function, options or package version is refused.

    Returns:
        A :class:`SweepResult`; ``table`` is also written to ``out_dir/results_name``.
    """
    start = time.perf_counter()
    if chunk_size is not None and int(chunk_size) < 1:
        raise ParameterError(f"chunk_size must be >= 1 point, got {chunk_size!r}")
    out_dir = Path(out_dir)
    points = [dict(p) for p in points]
    keys = [point_key(p) for p in points]
    unique: dict[str, dict[str, float]] = {}
    for key, point in zip(keys, points, strict=False):
        unique.setdefault(key, dict(point))
    if out_dir.exists() and not out_dir.is_dir():
        raise StoreError(f"{out_dir}: is a file, not a folder; give --out a folder")
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise StoreError(f"{out_dir}: cannot create the output folder ({exc.strerror or exc})") from None
    lock = SweepLock(out_dir / STORE_NAME).acquire()  # a second process on this folder stops here
    try:
        store = ResultStore(out_dir / STORE_NAME, spec=store_spec(function, identity))
    except BaseException:
        lock.release()
        raise
    try:
        finished = store.finished_keys(include_failed=not retry_failed)
        pending = [(k, p) for k, p in unique.items() if k not in finished]
        n_cached = len(unique) - len(pending)
        cached_failed = sum(
            1 for r in store.records([k for k in unique if k in finished]).values() if r["status"] == "failed"
        )
        bar = SweepProgress(
            len(unique), already=n_cached, failed=cached_failed, enabled=progress, description=description
        )
        n_computed = 0
        if pending:
            owned = executor is None
            executor = executor or make_executor(workers, scheduler, client)
            try:
                size = chunk_size or auto_chunk_size(len(pending), executor.n_workers)
                for records in executor.run(function, _chunks(pending, int(size))):
                    store.record(records)
                    n_computed += len(records)
                    bar.update(len(records), sum(r["status"] == "failed" for r in records))
                    if on_records is not None:
                        on_records(records)
            finally:
                bar.close()
                if owned:
                    executor.close()
        else:
            bar.close()
        records = store.records(list(unique))
    finally:
        store.close()
        lock.release()
    table = results_table(points, records, keys)
    if results_name:
        write_table(table, out_dir / results_name)
    n_failed = int((table.drop_duplicates("point")["status"] == "failed").sum())
    return SweepResult(table, out_dir, len(unique), n_cached, n_computed, n_failed, time.perf_counter() - start)


def sweep(
    base: Params,
    out_dir: str | Path,
    axes: Mapping[str, Sequence[float]] | None = None,
    points: pd.DataFrame | None = None,
    *,
    t_end: float = 120.0,
    n_cells: int | None = None,
    tol: float | None = None,
    max_steps: int | None = None,
    space_tol: float | None = None,
    **options: Any,
) -> SweepResult:
    """Closure time, onset time and their ratio over a grid or a list of parameter sets.

    Args:
        base: Parameters that are not swept.
        out_dir: Output folder (``results.sqlite``, ``results.csv``).
        axes: ``{name: values}`` of a full grid (last axis fastest), or
        points: A table with one row per parameter set (columns named after parameters).
        t_end: Simulated time of each point (h).
        n_cells, tol, max_steps: Solver resolution, tolerance and step limit (None: defaults).
        space_tol: Tolerance of the controlled mesh's spatial error estimate (None: the solver's); not with n_cells.
        **options: Passed to :func:`run_points` (workers, scheduler, progress, ...).
    """
    if (axes is None) == (points is None):
        raise ParameterError("give either axes (a grid) or points (a table), not both or neither")
    check_number(t_end, "t_end", minimum=0.0, lo_open=True, unit="h")
    table = grid_table(axes) if axes is not None else check_points_table(points)
    full = full_points(base, table, source="grid" if axes is not None else table.attrs.get("source", "points"))
    function = ClosureOutcomes(float(t_end), n_cells, tol, max_steps, space_tol)
    function.check()
    result = run_points(full, out_dir, function, identity={"base": params_dict(base)}, **options)
    if result.n_points and result.n_failed == result.n_points:
        first = result.table.loc[result.table["status"] == "failed", "message"].iloc[0]
        raise SolverError(
            f"every one of the {result.n_points} point(s) failed (table: {out_dir}/{RESULTS_NAME}); point 1: {first}"
        )
    return result
