"""Pruned against exhaustive grid search of ``woundflow fit``, measured in the same run.

For each synthetic data set (made by ``woundflow synth``: noise 1 um/h, data every hour from 0 to
24 h, 10 layers; one truth off the grid) and each grid, this runs the default pruned fit (grid
search plus the refinement, 3 starts, no figures) and compares it with the exhaustive search:

* ``--n-cells N`` (a fixed mesh, how the table of stop 19 was made): the exhaustive fit is run in
  the same process, ``fit(..., exhaustive=True, n_cells=N)``.
* the controlled mesh (the default): the exhaustive grid's errors come from the cache of
  ``benchmarks/exhaustive_cache.py`` (every grid point's controlled layer velocities, data-independent;
  checked bitwise against the objective on a sample here). Its time is measured in this run on a
  random sample of ``--sample`` points (2 workers) and scaled to the grid; without a complete cache
  the identity is checked on that sample only (each of its points exact where the search kept it,
  its exact error above the threshold where pruned) and the table says so.

Per case it prints the wall and CPU times of the grid search, of the whole fit, the ratio to the
exhaustive search (``cpu x``: the exhaustive grid search's CPU seconds, scaled from its sample on the
controlled mesh, over the whole pruned fit's, refinement included: on a loaded machine the CPU ratio moves
far less than the wall-time one), the simulated hours (controlled mesh; the screening hours on 32 cells apart),
the time per grid point, the margin audit and whether the best point and the best 20 (grid index
and error, bit for bit) are identical. Run timings under ``flock /tmp/woundflow-bench.lock``; the
load average is printed with every row (compare ratios, not absolute times, on a shared machine).

The lead's check (every grid and weighting of issue 13 in one run, a few minutes on 2 idle cores; the
cache holds the whole exhaustive fiber grid too, so every case, the full grid's included, is checked
against its whole exhaustive grid):

    flock /tmp/woundflow-bench.lock python benchmarks/bench_pruned_fit.py --suite lead \
        --cache DIR --sample 40

    python benchmarks/bench_pruned_fit.py [--grids paper-fiber-control,paper-nofiber-control]
        [--subgrid k_h=0.6 --subgrid eta=40,50,60] [--cases control-fiber,treated-fiber,off-grid]
        [--weighted paper-nofiber-control] [--n-cells 96] [--cache DIR] [--workers 2]
"""

from __future__ import annotations

import argparse
import os
import resource
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import pandas as pd

sys.path.insert(0, str(Path(__file__).parent))
import exhaustive_cache  # noqa: E402

from woundflow import preset  # noqa: E402
from woundflow.fitting import LayerObjective, LayerObservations, fit, paper_grid  # noqa: E402
from woundflow.fitting.pruning import pruned_search  # noqa: E402
from woundflow.solvers.lagrangian import get_kernel  # noqa: E402
from woundflow.sweeps import run_points  # noqa: E402

#: Synthetic truths: name -> ``woundflow synth`` arguments (preset and --set overrides).
CASES: dict[str, list[str]] = {
    "control-fiber": ["--preset", "control-fiber"],  # on the fiber grid
    "treated-fiber": ["--preset", "treated-fiber"],  # on the fiber grid (gamma at the control range's upper end)
    "off-grid": [
        "--preset",
        "control-fiber",
        *("--set beta=0.032 --set zeta=0.012 --set eta=47".split()),
        *("--set k_h=0.55 --set gamma=0.017".split()),
    ],  # fmt: skip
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


def top(grid: pd.DataFrame, k: int = TOP) -> list[tuple[int, float]]:
    done = grid[(grid["status"] == "done") & np.isfinite(grid["error"].astype(float))]
    best = done.sort_values(["error", "point"]).head(k)
    return list(zip(best["point"].astype(int), best["error"].astype(float), strict=True))


def cpu_s() -> float:
    """CPU seconds of this process and its finished children (the workers)."""
    own, kids = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
    return own.ru_utime + own.ru_stime + kids.ru_utime + kids.ru_stime


def timed_fit(observations, base, axes, out: Path, workers: int, exhaustive: bool, n_cells, objective=None):
    """A whole fit (grid and refinement); with a weighted ``objective``, its pruned grid search alone
    (``fit`` searches the grid on the paper's unweighted error)."""
    shutil.rmtree(out, ignore_errors=True)
    start, cpu = time.perf_counter(), cpu_s()
    if objective is not None:
        points, _ = exhaustive_cache.grid_points_from(base, axes)
        found = pruned_search(points, [len(v) for v in axes.values()], out, objective, workers=workers, progress=False)
        table = found.table
        return {
            "total_s": time.perf_counter() - start, "cpu_s": cpu_s() - cpu, "grid_s": found.elapsed_s,
            "hours": float(table["simulated_time"].astype(float).sum()),
            "screened": float(table.get("screened_time", pd.Series(dtype=float)).astype(float).sum()),
            "grid": table, "best": top(table, 1), "n": len(table), "pruned": int((table["status"] == "pruned").sum()),
            "rounds": found.rounds, "audit": found.audit, "threshold": found.threshold,
        }  # fmt: skip
    result = fit(observations, base, axes, out, exhaustive=exhaustive, workers=workers, progress=False,
                 figures=False, n_cells=n_cells)  # fmt: skip
    search = result.summary["search"]
    return {
        "total_s": time.perf_counter() - start,
        "cpu_s": cpu_s() - cpu,
        "grid_s": search["elapsed_s"],
        "hours": search["simulated_hours"],
        "screened": search.get("screened_hours", 0.0),
        "grid": result.grid,
        "best": result.grid_best,
        "n": len(result.grid),
        "pruned": search.get("n_pruned", 0),
        "rounds": search.get("rounds", []),
        "audit": search.get("audit", {}),
        "threshold": search.get("threshold", np.nan),
    }


def exhaustive_controlled(grid_name, subgrid, observations, objective, cache, workers, sample, root):
    """The exhaustive grid's errors (from the cache, or None), its wall and CPU times scaled from a sample
    run here, the sample's table, and the simulated hours of the whole grid (scaled from the sample)."""
    points, _ = exhaustive_cache.grid_points(grid_name, subgrid)
    rng = np.random.default_rng(7)
    chosen = np.sort(rng.choice(len(points), min(sample, len(points)), replace=False))
    start, cpu = time.perf_counter(), cpu_s()
    table = run_points([points[i] for i in chosen], root, objective, workers=workers, progress=False).table
    per_point = (time.perf_counter() - start) / len(chosen)
    cpu_per_point = (cpu_s() - cpu) / len(chosen)
    table["point"] = chosen
    hours = table["simulated_time"].astype(float).sum() * len(points) / len(chosen)
    errors = None
    cached = exhaustive_cache.load(exhaustive_cache.folder(cache, grid_name, points), len(points)) if cache else None
    if cached is not None:
        errors = exhaustive_cache.errors(cached, objective)
        ok = table["status"] == "done"
        assert np.array_equal(errors[chosen[ok.to_numpy()]], table.loc[ok, "error"].to_numpy()), "cache != objective"
    return errors, per_point * len(points), cpu_per_point * len(points), table, hours


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--grids", default="paper-fiber-control,paper-nofiber-control")
    parser.add_argument("--subgrid", action="append", default=[], help="NAME=VALUES: restrict a fiber grid's axis")
    parser.add_argument("--cases", default="control-fiber,treated-fiber,off-grid", help=f"of {', '.join(CASES)}")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--n-cells", type=int, default=None, help="a fixed mesh (default: the controlled mesh)")
    parser.add_argument("--cache", type=Path, default=None, help="exhaustive_cache.py folder (controlled mesh)")
    parser.add_argument("--sample", type=int, default=200, help="points of the timed exhaustive sample")
    parser.add_argument("--weighted", default="", help="grids also fitted with sem weights (first data set)")
    parser.add_argument("--rounds", action="store_true", help="print each pruned search's rounds")
    parser.add_argument(
        "--suite",
        choices=["lead"],
        default=None,
        help="lead: the full fiber grid (control-fiber; against its whole exhaustive grid where the cache holds it, "
        "else on the timed sample), the fiber sub-grid k_h=0.6, eta=40,50,60 (3 data sets) and both no-fiber "
        "grids (control-fiber), the no-fiber control grid with sem weights, all checked against the whole cached "
        "exhaustive grid (--cache)",
    )
    parser.add_argument("--keep", type=Path, default=None, help="folder to keep the fits in (default: temporary)")
    args = parser.parse_args()
    get_kernel("numba")  # compiled (or loaded from the cache) once, before any timing
    root = args.keep or Path(tempfile.mkdtemp(prefix="bench_pruned_"))
    root.mkdir(parents=True, exist_ok=True)
    mesh = f"fixed {args.n_cells} cells" if args.n_cells else "controlled mesh"
    print(f"{os.cpu_count()} cores, {args.workers} workers, {mesh}; data: noise 1 um/h, times 0:24:1 h, 10 layers")
    print(f"{'grid':<24} {'data':<15} {'points':>6} {'exh grid s':>10} {'pr grid s':>9} {'pr cpu s':>8} "
          f"{'pr fit s':>8} {'grid x':>6} {'fit x':>6} {'h saved':>7} {'scr h':>7} {'ms/pt ex':>8} {'ms/pt pr':>8} "
          f"{'pruned':>6} {'audit':>11} {'exh cpu s':>9} {'cpu x':>5} same        load")  # fmt: skip
    failures = 0
    began = time.perf_counter()
    cases = args.cases.split(",")
    jobs = [(case, grid, args.subgrid, "none") for case in cases for grid in args.grids.split(",")]
    jobs += [(cases[0], grid, args.subgrid, "sem") for grid in filter(None, args.weighted.split(","))]
    if args.suite == "lead":
        cases = ["control-fiber", "treated-fiber", "off-grid"]
        sub = ["k_h=0.6", "eta=40,50,60"]
        jobs = [("control-fiber", "paper-fiber-control", [], "none")]
        jobs += [(case, "paper-fiber-control", sub, "none") for case in cases]
        jobs += [("control-fiber", grid, [], "none") for grid in ("paper-nofiber-control", "paper-nofiber-treated")]
        jobs += [("control-fiber", "paper-nofiber-control", [], "sem")]
    for case, grid_name, subgrid, weights in jobs:
        data = synth(case, root, cases.index(case) + 1)
        observations = LayerObservations.read(data)
        if weights == "sem":  # standard errors 0.5 + 0.1 layer (um/h)
            table = observations.table()
            table["velocity_sem"] = 0.5 + 0.1 * table["layer"]
            observations = LayerObservations.from_table(table, "weighted")
        subgrid = subgrid if "fiber-" in grid_name else []
        points, axes = exhaustive_cache.grid_points(grid_name, subgrid)
        base = preset("control-fiber").replace(**paper_grid(grid_name)[0])
        tag = f"{grid_name}-{case}-{weights}"
        objective = LayerObjective(observations, n_cells=args.n_cells, weights=weights)
        weighted = objective if weights == "sem" else None
        pruned = timed_fit(observations, base, axes, root / tag / "pruned", args.workers, False, args.n_cells, weighted)
        checked = "grid"
        if args.n_cells and weighted is None:
            full = timed_fit(observations, base, axes, root / tag / "full", args.workers, True, args.n_cells)
            exh_s, exh_fit_s, exh_hours, exh_cpu = full["grid_s"], full["total_s"], full["hours"], full["cpu_s"]
            same = full["best"] == pruned["best"] and top(full["grid"]) == top(pruned["grid"])
        elif args.n_cells:
            start, cpu = time.perf_counter(), cpu_s()
            full_table = run_points(points, root / tag / "ex", objective, workers=args.workers, progress=False).table
            exh_s = exh_fit_s = time.perf_counter() - start
            exh_cpu = cpu_s() - cpu
            exh_hours = float(full_table["simulated_time"].astype(float).sum())
            same = top(full_table) == top(pruned["grid"])
        else:
            errors, exh_s, exh_cpu, sample, exh_hours = exhaustive_controlled(
                grid_name, subgrid, observations, objective, args.cache, args.workers, args.sample, root / tag / "ex"
            )
            exh_fit_s = exh_s + pruned["total_s"] - pruned["grid_s"]  # the same refinement from the same points
            grid = pruned["grid"]
            if errors is not None:
                full = grid.assign(error=errors, status=np.where(np.isfinite(errors), "done", "failed"))
                same = top(full) == top(grid)
            else:
                checked = f"sample {len(sample)}"
                rows = grid.loc[sample["point"].to_numpy()]
                kept = rows["status"].to_numpy() == "done"
                cut = rows["status"].to_numpy() == "pruned"
                exact = sample["error"].to_numpy(float)
                same = bool(np.array_equal(rows["error"].to_numpy(float)[kept], exact[kept])
                            and np.all(exact[cut] > pruned["threshold"]))  # fmt: skip
        failures += not same
        if args.rounds:
            for r in pruned["rounds"]:
                print(f"    round {r['round']:>2} {r['kind']:<20} {r['points']:>6} points, {r['pruned']:>6} pruned, "
                      f"T = {r['threshold']:.4g}, {r['elapsed_s']:.2f} s", flush=True)  # fmt: skip
        audit = pruned["audit"]
        audit_text = f"{audit.get('max_margin_ratio', float('nan')):.2f}/{audit.get('violations', 0)}" if audit else "-"
        name = grid_name + ("*" if subgrid else "")
        print(
            f"{name:<24} {case + ('/sem' if weights == 'sem' else ''):<15} {pruned['n']:>6} {exh_s:>10.1f} "
            f"{pruned['grid_s']:>9.1f} {pruned['cpu_s']:>8.1f} {pruned['total_s']:>8.1f} "
            f"{exh_s / pruned['grid_s']:>6.1f} {exh_fit_s / pruned['total_s']:>6.1f} "
            f"{1 - pruned['hours'] / exh_hours:>7.1%} {pruned['screened']:>7.0f} {1e3 * exh_s / pruned['n']:>8.2f} "
            f"{1e3 * pruned['grid_s'] / pruned['n']:>8.2f} {pruned['pruned']:>6} {audit_text:>11} "
            f"{exh_cpu:>9.0f} {exh_cpu / pruned['cpu_s']:>5.1f} "
            f"{'yes' if same else 'NO'} ({checked}) {os.getloadavg()[0]:.1f}",
            flush=True,
        )
    print("* sub-grid", " ".join(f"--subgrid {t}" for t in (args.subgrid or ["k_h=0.6", "eta=40,50,60"])))
    print("identical best point and top-20 in every case" if not failures else f"{failures} case(s) DIFFER")
    print(f"benchmark wall time {time.perf_counter() - began:.0f} s, load average {os.getloadavg()}")
    sys.exit(1 if failures else 0)


if __name__ == "__main__":
    main()
