"""Throughput of the sweep engine on the paper's fiber grid (control, data to 24 h).

The paper's grid search with fibers for the control condition has
11 (beta) x 11 (zeta) x 10 (eta) x 5 (k_h) x 7 (gamma) = 42,350 points. Each point is
one fitting evaluation: a simulation to the last data time (24 h) with the layer
velocities at the data times (``woundflow.fitting.LayerObjective``, the lead's fast
path ``lagrangian.run``). This script runs a random sample of that grid (same seed,
same sample for every executor) with

1. the in-process serial executor (the baseline, ``workers=1``),
2. the local process executor (``--workers``, default 2),
3. a 2-worker ``dask.distributed`` LocalCluster on 127.0.0.1 (processes),

and prints points per second, the ratio to the baseline and the projected time of
the full 42,350-point grid. Each run uses a fresh store (nothing cached).

    python benchmarks/bench_sweep.py [--points 1000] [--workers 2] [--no-dask]
"""

from __future__ import annotations

import argparse
import shutil
import tempfile
import time
from pathlib import Path

import numpy as np

from woundflow import preset
from woundflow.fitting import LayerObjective, LayerObservations, paper_grid, synthesize
from woundflow.sweeps import full_points, grid_table, run_points

FULL_GRID = 42_350


def sample_points(n: int, seed: int = 1) -> list[dict]:
    fixed, axes = paper_grid("paper-fiber-control")
    table = grid_table(axes)
    assert len(table) == FULL_GRID, len(table)
    rows = np.random.default_rng(seed).choice(len(table), size=min(n, len(table)), replace=False)
    return full_points(preset("control-fiber", **fixed), table.iloc[np.sort(rows)].reset_index(drop=True))


def timed(label: str, points: list[dict], objective: LayerObjective, root: Path, **options) -> float:
    out = root / label.replace(" ", "_")
    shutil.rmtree(out, ignore_errors=True)
    start = time.perf_counter()
    result = run_points(points, out, objective, progress=False, **options)
    elapsed = time.perf_counter() - start
    assert result.n_computed == len(points), result
    rate = len(points) / elapsed
    print(
        f"{label:<28} {len(points):>6} pts  {elapsed:8.2f} s  {rate:8.1f} pts/s  "
        f"full grid {FULL_GRID / rate / 60:6.1f} min  (failed {result.n_failed})",
        flush=True,
    )
    return rate


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--points", type=int, default=1000, help="sample size of the 42,350-point grid")
    parser.add_argument("--serial-points", type=int, default=300, help="sample size for the serial baseline")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--no-dask", action="store_true")
    args = parser.parse_args()

    data = synthesize(preset("control-fiber"), np.arange(0.0, 24.0 + 1e-9, 1.0))
    objective = LayerObjective(LayerObservations.from_table(data, "synthetic control-fiber"))
    objective(dict(full_points(preset("control-fiber"), grid_table({}))[0]))  # compile / load numba here
    points = sample_points(args.points)
    root = Path(tempfile.mkdtemp(prefix="bench_sweep_"))
    print(f"sample of the paper fiber-control grid; data: 10 layers x 25 times to 24 h; store in {root}")
    try:
        stride = max(1, len(points) // args.serial_points)
        base = timed("serial (baseline)", points[::stride], objective, root, workers=1)  # same mix of points
        local = timed(f"local {args.workers} processes", points, objective, root, workers=args.workers)
        print(f"  local / serial = {local / base:.2f}")
        if not args.no_dask:
            from distributed import Client, LocalCluster

            start = time.perf_counter()
            with (
                LocalCluster(
                    n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1", dashboard_address=None
                ) as cluster,
                Client(cluster) as client,
            ):
                client.run(lambda: objective(dict(points[0])))  # warm the workers' numba cache
                print(f"  (LocalCluster start and warm-up {time.perf_counter() - start:.1f} s, not counted)")
                dask = timed("dask LocalCluster 2 workers", points, objective, root, client=client)
            print(f"  dask / serial = {dask / base:.2f}, dask / local = {dask / local:.2f}")
    finally:
        shutil.rmtree(root, ignore_errors=True)


if __name__ == "__main__":
    main()
