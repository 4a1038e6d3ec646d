"""Pruned against exhaustive grid search of ``woundflow fit``, measured in the same run.

For each of several synthetic data sets (made by ``woundflow synth``: noise 1 um/h, data every
hour from 0 to 24 h, 10 layers; one truth off the grid) and each paper grid, this runs

1. ``fit(..., exhaustive=True)``: every grid point simulated to 24 h (the baseline),
2. ``fit(...)``: the default pruned search (:mod:`woundflow.fitting.pruning`),

both with the refinement (3 starts) and without figures, each into a fresh folder, and checks
that both give the identical best grid point and the identical best 20 (grid index and error,
bit for bit). It prints per case the wall times of the grid search and of the whole fit
(grid + refinement), their ratio, the simulated hours of both searches (the fraction saved)
and the time per grid point.

The machine these numbers come from may be shared: compare the ratios, which are measured
in the same process a few seconds apart, rather than the absolute times.

    python benchmarks/bench_pruned_fit.py [--grids paper-fiber-control,paper-nofiber-control]
        [--cases control-fiber,treated-fiber,off-grid] [--weighted paper-nofiber-control] [--workers 2]
"""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from woundflow import preset
from woundflow.fitting import LayerObjective, LayerObservations, fit, paper_grid
from woundflow.fitting.pruning import pruned_search
from woundflow.solvers.lagrangian import get_kernel
from woundflow.sweeps import full_points, grid_table, run_points

#: Synthetic truths: name -> ``woundflow synth`` arguments (preset and --set overrides).
CASES: dict[str, list[str]] = {
    "control-fiber": ["--preset", "control-fiber"],  # on the fiber grid
    "treated-fiber": ["--preset", "treated-fiber"],  # on the fiber grid (gamma at the control range's upper end)
    "off-grid": [
        "--preset",
        "control-fiber",
        "--set",
        "beta=0.032",
        "--set",
        "zeta=0.012",
        "--set",
        "eta=47",
        "--set",
        "k_h=0.55",
        "--set",
        "gamma=0.017",
    ],
    "control-nofiber": ["--preset", "control-nofiber"],
}
TOP = 20


def synth(case: str, out: Path, seed: int) -> Path:
    path = out / f"{case}.csv"
    cli = [sys.executable, "-c", "from woundflow.cli import main; main()"]
    subprocess.run(
        [*cli, "synth", *CASES[case], "--noise", "1", "--seed", str(seed), "--times", "0:24:1", "--out", str(path)],
        check=True,
        capture_output=True,
    )
    return path


def top(grid, k: int = TOP) -> list[tuple[int, float]]:
    done = grid[(grid["status"] == "done") & np.isfinite(grid["error"].astype(float))]
    best = done.sort_values(["error", "point"]).head(k)
    return list(zip(best["point"].astype(int), best["error"].astype(float), strict=True))


def timed_fit(observations, grid_name: str, out: Path, workers: int, exhaustive: bool) -> dict:
    fixed, axes = paper_grid(grid_name)
    base = preset("control-fiber").replace(**fixed)
    shutil.rmtree(out, ignore_errors=True)
    start = time.perf_counter()
    result = fit(
        observations,
        base,
        axes,
        out,
        exhaustive=exhaustive,
        workers=workers,
        progress=False,
        figures=False,
        name=grid_name,
    )
    total = time.perf_counter() - start
    search = result.summary["search"]
    return {
        "total_s": total,
        "grid_s": search["elapsed_s"],
        "hours": search["simulated_hours"],
        "top": top(result.grid),
        "best": result.grid_best,
        "refined": result.refined_best["error"],
        "n": len(result.grid),
        "pruned": search.get("n_pruned", 0),
        "rounds": len(search.get("rounds", [])),
    }


def weighted_case(observations, grid_name: str, out: Path, workers: int) -> tuple[str, bool]:
    """The grid search alone on sqrt(chi^2) with standard errors 0.5 + 0.1 layer (um/h)."""
    table = observations.table()
    table["velocity_sem"] = 0.5 + 0.1 * table["layer"]
    objective = LayerObjective(LayerObservations.from_table(table, "weighted"), weights="sem")
    fixed, axes = paper_grid(grid_name)
    points = full_points(preset("control-fiber").replace(**fixed), grid_table(axes))
    shutil.rmtree(out, ignore_errors=True)
    start = time.perf_counter()
    full = run_points(points, out / "exhaustive", objective, workers=workers, progress=False).table
    full_s = time.perf_counter() - start
    start = time.perf_counter()
    found = pruned_search(
        points, [len(v) for v in axes.values()], out / "pruned", objective, workers=workers, progress=False
    )
    pruned_s = time.perf_counter() - start
    same = top(full) == top(found.table)
    saved = 1 - found.table["simulated_time"].sum() / full["simulated_time"].sum()
    return (
        f"{grid_name:<22} weighted (sem)   {len(points):>6} grid only: exhaustive {full_s:.1f} s, pruned "
        f"{pruned_s:.1f} s, x{full_s / pruned_s:.1f}, hours saved {saved:.1%}, same top-20: "
        f"{'yes' if same else 'NO'}"
    ), same


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--grids", default="paper-fiber-control,paper-nofiber-control")
    parser.add_argument(
        "--cases", default="control-fiber,treated-fiber,off-grid", help=f"comma-separated, of {', '.join(CASES)}"
    )
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument(
        "--weighted",
        default="",
        help="grids to also search with a weighted (sem) error (grid search only, first data set)",
    )
    parser.add_argument("--keep", type=Path, default=None, help="folder to keep the fits in (default: temporary)")
    args = parser.parse_args()
    get_kernel("numba")  # compiled (or loaded from the cache) once, before any timing
    root = args.keep or Path(tempfile.mkdtemp(prefix="bench_pruned_"))
    root.mkdir(parents=True, exist_ok=True)
    print(f"{os.cpu_count()} cores, {args.workers} workers; data: noise 1 um/h, times 0:24:1 h, 10 layers")
    header = (
        f"{'grid':<22} {'data':<16} {'points':>6} {'exh grid s':>10} {'exh fit s':>9} {'pr grid s':>9} "
        f"{'pr fit s':>8} {'grid x':>6} {'fit x':>6} {'hours saved':>11} {'ms/pt exh':>9} {'ms/pt pr':>8} "
        f"{'pruned':>7} {'rounds':>6} same"
    )
    print(header)
    failures = 0
    for seed, case in enumerate(args.cases.split(","), start=1):
        data = synth(case, root, seed)
        observations = LayerObservations.read(data)
        for grid_name in args.grids.split(","):
            tag = f"{grid_name}-{case}"
            full = timed_fit(observations, grid_name, root / tag / "exhaustive", args.workers, True)
            pruned = timed_fit(observations, grid_name, root / tag / "pruned", args.workers, False)
            same = full["best"] == pruned["best"] and full["top"] == pruned["top"]
            failures += not same
            print(
                f"{grid_name:<22} {case:<16} {full['n']:>6} {full['grid_s']:>10.1f} {full['total_s']:>9.1f} "
                f"{pruned['grid_s']:>9.1f} {pruned['total_s']:>8.1f} {full['grid_s'] / pruned['grid_s']:>6.1f} "
                f"{full['total_s'] / pruned['total_s']:>6.1f} {1 - pruned['hours'] / full['hours']:>11.1%} "
                f"{1e3 * full['grid_s'] / full['n']:>9.2f} {1e3 * pruned['grid_s'] / pruned['n']:>8.2f} "
                f"{pruned['pruned']:>7} {pruned['rounds']:>6} {'yes' if same else 'NO'}",
                flush=True,
            )
    first = LayerObservations.read(root / f"{args.cases.split(',')[0]}.csv")
    for grid_name in filter(None, args.weighted.split(",")):
        line, same = weighted_case(first, grid_name, root / f"weighted-{grid_name}", args.workers)
        failures += not same
        print(line, flush=True)
    print("identical best point and top-20 in every case" if not failures else f"{failures} case(s) DIFFER")
    sys.exit(1 if failures else 0)


if __name__ == "__main__":
    main()
