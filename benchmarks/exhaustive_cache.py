"""The exhaustive controlled-mesh grid, computed once and reused: the layer velocities of every grid point.

An exhaustive search's simulations do not depend on the data, only on the data times and layers.
This computes, for every point of a grid, the controlled (default-mesh) run's inward velocities at
the layers' model points at each data time (0 after closure), through
:meth:`~woundflow.fitting.objective.LayerObjective.bounded_error`'s own capture, so that the error
of any data set with those times and layers follows by the objective's own arithmetic, bit for bit
(:func:`errors`, checked against the objective on a sample by ``bench_pruned_fit.py``).

    python benchmarks/exhaustive_cache.py --grid paper-nofiber-control --workers 2 \
        --cache DIR [--subgrid k_h=0.5,0.6 --subgrid eta=40,50,60]

The folder ``DIR/<grid>-<digest>/`` holds one ``chunk-NNNN.npz`` per 50 points (resumable) and
``timing.txt`` (wall seconds per chunk, workers, load averages).
"""

from __future__ import annotations

import argparse
import hashlib
import math
import os
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

TIMES = np.arange(0.0, 24.0 + 1e-9, 1.0)
N_LAYERS = 10
CHUNK = 50


def grid_points(grid: str, subgrid: list[str]) -> tuple[list[dict], dict[str, tuple[float, ...]]]:
    import woundflow as wf
    from woundflow.fitting import paper_grid
    from woundflow.sweeps import full_points, grid_table, parse_values

    fixed, axes = paper_grid(grid)
    for text in subgrid:
        name, values = text.split("=", 1)
        axes[name] = parse_values(values, name)
    return full_points(wf.preset("control-fiber").replace(**fixed), grid_table(axes)), axes


def grid_points_from(base, axes) -> tuple[list[dict], dict]:
    """The grid points of ``axes`` over ``base`` (grid order)."""
    from woundflow.sweeps import full_points, grid_table

    return full_points(base, grid_table(axes)), dict(axes)


def folder(cache: Path, grid: str, points: list[dict]) -> Path:
    from woundflow.sweeps.grid import point_key

    digest = hashlib.sha1(
        ("\n".join(point_key(p) for p in points) + repr(TIMES.tolist()) + str(N_LAYERS) + solver_fingerprint()).encode()
    ).hexdigest()[:10]
    return cache / f"{grid}-{digest}"


def solver_fingerprint() -> str:
    """A digest of ten controlled runs' layer velocities (the preset, eight stiff-fiber corners of the fiber grid,
    a fast closer): a changed solver or mesh control gets a new cache (and the benchmark checks the cache against
    the objective on its timed sample)."""
    import woundflow as wf
    from woundflow.sweeps.grid import params_dict

    got: list[np.ndarray] = []
    corners = [  # the stiffest fibers at the extremes of growth and fluidity: where a mesh control changes first
        wf.preset("control-fiber", beta=beta, zeta=0.0, eta=100.0, k_h=k_h, gamma=gamma)
        for beta in (0.0, 0.05)
        for gamma in (0.012, 0.024)
        for k_h in (0.3, 0.7)
    ]
    for params in (
        wf.preset("control-fiber"),
        *corners,
        wf.preset("control-fiber", beta=0.05, zeta=0.05, eta=10.0, k_h=0.3, gamma=0.024),
    ):
        try:
            _dummy_objective().bounded_error(params_dict(params), inward=got)
        except Exception as exc:  # noqa: BLE001 - a failure is part of the fingerprint
            got.append(np.frombuffer(str(exc).encode(), dtype=np.uint8).astype(float))
    return hashlib.sha1(np.concatenate([np.ravel(g) for g in got]).tobytes()).hexdigest()[:12]


def _dummy_objective():
    """An objective with the benchmark's data times and layers (its velocities do not matter here)."""
    import pandas as pd

    from woundflow.fitting import LayerObjective, LayerObservations

    table = pd.DataFrame(
        [{"layer": layer, "time": t, "velocity": 1.0} for layer in range(1, N_LAYERS + 1) for t in TIMES]
    )
    return LayerObjective(LayerObservations.from_table(table, "cache"))


def compute(chunk: list[dict]) -> dict[str, np.ndarray]:
    from woundflow.errors import SolverError

    objective = _dummy_objective()
    inward = np.full((len(chunk), TIMES.size, N_LAYERS), np.nan)
    failed = np.zeros(len(chunk), bool)
    seconds = np.zeros(len(chunk))
    for n, p in enumerate(chunk):
        began = time.perf_counter()
        got: list[np.ndarray] = []
        try:
            objective.bounded_error(p, inward=got)
            inward[n] = np.array(got)
        except SolverError:
            failed[n] = True
        seconds[n] = time.perf_counter() - began
    return {"inward": inward, "failed": failed, "seconds": seconds}


def load(path: Path, n_points: int) -> dict[str, np.ndarray] | None:
    """The cached arrays in grid order, or None if incomplete."""
    n_chunks = math.ceil(n_points / CHUNK)
    files = [path / f"chunk-{i:04d}.npz" for i in range(n_chunks)]
    if not all(f.exists() for f in files):
        return None
    parts = [np.load(f) for f in files]
    return {key: np.concatenate([p[key] for p in parts]) for key in ("inward", "failed", "seconds")}


def errors(cached: dict[str, np.ndarray], objective) -> np.ndarray:
    """Each point's error for ``objective``'s data (NaN where the run failed), by the objective's arithmetic."""
    blocks = objective._blocks
    out = np.full(len(cached["failed"]), np.nan)
    for n in range(out.size):
        if cached["failed"][n]:
            continue
        squares = 0.0
        for k, (velocity, layer, scale) in enumerate(blocks):
            simulated = cached["inward"][n, k][layer]
            residual = (velocity - np.where(np.isfinite(simulated), simulated, 0.0)) * scale
            squares += float(np.dot(residual, residual))
        out[n] = math.sqrt(squares)
    return out


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--grid", required=True)
    parser.add_argument("--subgrid", action="append", default=[])
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--cache", type=Path, required=True)
    args = parser.parse_args()
    points, _ = grid_points(args.grid, args.subgrid)
    out = folder(args.cache, args.grid, points)
    out.mkdir(parents=True, exist_ok=True)
    (out / "grid.txt").write_text(f"{args.grid} {args.subgrid} {len(points)} points\n")
    chunks = [points[i : i + CHUNK] for i in range(0, len(points), CHUNK)]
    todo = [i for i in range(len(chunks)) if not (out / f"chunk-{i:04d}.npz").exists()]
    began = time.perf_counter()
    with ProcessPoolExecutor(args.workers) as pool, open(out / "timing.txt", "a") as log:
        futures = {i: pool.submit(compute, chunks[i]) for i in todo}
        for i, future in futures.items():
            np.savez(out / f"chunk-{i:04d}.npz", **future.result())
            log.write(f"chunk {i} at {time.perf_counter() - began:.1f} s, load {os.getloadavg()}\n")
            log.flush()
    print(out, len(points), "points", f"{time.perf_counter() - began:.1f} s")


if __name__ == "__main__":
    main()
