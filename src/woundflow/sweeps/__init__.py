"""Parameter sweeps at scale: grids, a resumable results store, local and Dask executors.

Typical use::

    from woundflow import preset
    from woundflow.sweeps import parse_axes, sweep
    result = sweep(preset("reference"), "out", axes=parse_axes(["beta=0:0.05:0.005", "eta=10,20,50"]))
    result.table  # also out/results.csv

See ``docs/sweeps.md`` for the store, resuming, failures and Dask clusters.
"""

from woundflow.sweeps.engine import RESULTS_NAME, SweepResult, results_table, run_points, sweep
from woundflow.sweeps.executors import DaskExecutor, LocalExecutor, SerialExecutor, make_executor
from woundflow.sweeps.grid import full_points, grid_table, params_dict, parse_axes, parse_axis, parse_values, point_key
from woundflow.sweeps.outcomes import ClosureOutcomes, onset_ratio
from woundflow.sweeps.store import STORE_NAME, ResultStore, SweepSpecError

__all__ = [
    "sweep",
    "run_points",
    "results_table",
    "SweepResult",
    "RESULTS_NAME",
    "ResultStore",
    "STORE_NAME",
    "SweepSpecError",
    "SerialExecutor",
    "LocalExecutor",
    "DaskExecutor",
    "make_executor",
    "parse_values",
    "parse_axis",
    "parse_axes",
    "grid_table",
    "full_points",
    "params_dict",
    "point_key",
    "ClosureOutcomes",
    "onset_ratio",
]
