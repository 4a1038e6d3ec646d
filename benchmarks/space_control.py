"""Spatial error control on random points of the paper's grids, against 1536 cells.

    python benchmarks/space_control.py run --points 2000 --workers 2 --out space_control.jsonl
    python benchmarks/space_control.py report space_control.jsonl
    python benchmarks/space_control.py cost --points 200 --repeats 1   # CPU-time ratio in one process
    python benchmarks/space_control.py cost --points 200 --repeats 1 --ab   # and the code before acc17d's stepping
    python benchmarks/space_control.py eulerian --points 30 --reference reference.jsonl

``run`` draws points from the fiber grid (control and treated gamma ranges together) and
the no-fiber grid (half each, CONVENTIONS.md), and for each one, in a worker process,
times today's fixed mesh (96 cells, grading 16) and the controlled run
(``lagrangian.run`` without ``n_cells``) with ``output_times=[]`` (the sweeps' fast path),
then runs both and the reference (1536 cells, grading 64, the controlled runs' grading)
with R recorded every 0.5 h, and every 10th point also 768 cells (the reference's own
error). One JSON line per point is appended to ``--out`` as it finishes (resumable:
points already in the file are skipped). ``report`` prints the distributions of the
true relative errors (R(t) to closure, closure time), of the effectivity estimate /
true error, the share of meshes used, and the mean cost ratio against today's mesh.
"""

from __future__ import annotations

import argparse
import json
import math
import multiprocessing
import os
import time
from pathlib import Path

import numpy as np

T_END = 120.0
TIMES = np.arange(0.0, T_END + 1e-9, 0.5)
REFERENCE = dict(n_cells=1536, grading=64.0)
TODAY = dict(n_cells=96)


def grid_values(lo: float, hi: float, step: float) -> np.ndarray:
    return np.round(np.arange(lo, hi + step / 2, step), 6)


def draw_points(n: int, seed: int) -> list[dict[str, float]]:
    """Half fiber-grid, half no-fiber-grid points, in a fixed random order."""
    rng = np.random.default_rng(seed)
    points = []
    for i in range(n):
        if i % 2 == 0:
            point = dict(
                beta=rng.choice(grid_values(0, 0.05, 0.005)),
                zeta=rng.choice(grid_values(0, 0.05, 0.005)),
                eta=rng.choice(grid_values(10, 100, 10)),
                k_h=rng.choice(grid_values(0.3, 0.7, 0.1)),
                gamma=rng.choice(grid_values(0.012, 0.028, 0.002)),
            )
        else:
            point = dict(
                beta=rng.choice(grid_values(0, 0.05, 0.005)),
                zeta=rng.choice(grid_values(0, 0.02, 0.005)),
                eta=0.0,
                k_h=0.5,
                gamma=rng.choice(grid_values(0.022, 0.036, 0.002)),
            )
        points.append({k: float(v) for k, v in point.items()})
    return points


def _timed(function, *args, **kwargs):
    from woundflow.errors import SolverError

    start = time.perf_counter()
    try:
        return function(*args, **kwargs), "", time.perf_counter() - start
    except SolverError as error:
        return None, str(error)[:200], time.perf_counter() - start


def _summary(raw) -> dict:
    return dict(
        closure=raw.closure_time,
        R=raw.r[:, 0].tolist(),
        time=raw.time.tolist(),
        n_cells=int(raw.X.size - 1),
        estimate=raw.spatial_error_estimate,
    )


def _warm_up() -> None:
    """Load the compiled kernel in a worker before anything is timed."""
    import woundflow as wf
    from woundflow.solvers.lagrangian import run

    run(wf.preset("reference"), 1.0, n_cells=8)
    run(wf.preset("reference"), 2.0)  # a controlled run: loads the probes' kernel too


def evaluate(job: tuple[int, dict[str, float]]) -> dict:
    """Every run of one point (in a worker process)."""
    import woundflow as wf
    from woundflow.solvers.lagrangian import run

    index, point = job
    params = wf.Params(**point)
    record: dict = dict(index=index, params=point)
    _timed(run, params, 1.0, output_times=[], n_cells=8)  # the first run of a point is slower: not timed
    order = ("today", "controlled") if index % 2 else ("controlled", "today")
    for name in order:  # alternating, so that neither gains from going second
        options = TODAY if name == "today" else {}
        _, _, record[f"wall_{name}"] = _timed(run, params, T_END, output_times=[], **options)
    runs = [("today", TODAY), ("controlled", {}), ("reference", REFERENCE)]
    if index % 10 == 0:
        runs.append(("ref768", dict(n_cells=768, grading=64.0)))
    for name, options in runs:
        raw, failure, _ = _timed(run, params, T_END, output_times=TIMES, **options)
        record[name] = _summary(raw) if raw is not None else dict(failure=failure)
    return record


def evaluate_reference(job: tuple[int, dict[str, float]]) -> dict:
    """The reference runs of one point (1536 and 768 cells, grading 64), for the cache."""
    import woundflow as wf
    from woundflow.solvers.lagrangian import run

    index, point = job
    params = wf.Params(**point)
    record: dict = dict(index=index, params=point)
    for name, options in (("reference", REFERENCE), ("ref768", dict(n_cells=768, grading=64.0))):
        raw, failure, seconds = _timed(run, params, T_END, output_times=TIMES, **options)
        record[name] = _summary(raw) if raw is not None else dict(failure=failure)
        record[f"cpu_{name}"] = seconds
    return record


LADDER = (16, 24, 32, 48, 64, 96, 128, 192, 256, 384, 512, 768)


def probe_run(params, n_cells: int, grading: float = 64.0) -> dict:
    """R every 0.5 h (the TIMES grid) and the closure time of one fixed mesh, driving the stepper directly."""
    from woundflow.errors import SolverError
    from woundflow.solvers import base
    from woundflow.solvers.lagrangian import LagrangianStepper

    options = base.check_options(base.get_method("lagrangian"), dict(n_cells=n_cells, grading=grading))
    try:
        stepper = LagrangianStepper(params, options)
        R = [stepper.R]
        closed = False
        for t in TIMES[1:]:
            closed = stepper.advance(float(t))
            if closed:
                break
            R.append(stepper.R)
    except (SolverError, ArithmeticError) as error:
        return dict(failure=str(error)[:200])
    return dict(R=R, closure=stepper.t if closed else math.nan)


def evaluate_ladder(job: tuple[int, dict[str, float]]) -> dict:
    """Probe runs of one point on the meshes of :data:`LADDER` (grading 64)."""
    import woundflow as wf

    index, point = job
    params = wf.Params(**point)
    record: dict = dict(index=index, params=point)
    for n in LADDER:
        record[str(n)] = probe_run(params, n)
    return record


def run_ladder(n_points: int, workers: int, out: Path, seed: int) -> None:
    """Cache the probe runs of the points on the LADDER meshes (resumable)."""
    done = set()
    if out.exists():
        done = {json.loads(line)["index"] for line in out.read_text().splitlines() if line.strip()}
    jobs = [(i, p) for i, p in enumerate(draw_points(n_points, seed)) if i not in done]
    _warm_up()
    with multiprocessing.get_context("spawn").Pool(workers, initializer=_warm_up) as pool, out.open("a") as stream:
        for record in pool.imap_unordered(evaluate_ladder, jobs, chunksize=4):
            stream.write(json.dumps(record) + "\n")
            stream.flush()


def _probed(run, params, options: dict, frames=()) -> dict:
    """R on the TIMES grid of a fixed mesh, recorded by probes (no frames but ``frames``): the accepted run's R(t)."""
    seen: list[tuple[float, float]] = []
    raw, failure, _ = _timed(
        run, params, T_END, output_times=frames, probe_times=TIMES, progress=lambda t, R: seen.append((t, R)), **options
    )
    if raw is None:
        return dict(failure=failure)
    closure = raw.closure_time
    grid = {round(t, 9): R for t, R in seen if not (closure < t + 1e-12)}
    R = [params.r0] + [grid[round(t, 9)] for t in TIMES[1:] if round(t, 9) in grid]
    return dict(closure=closure, R=R, time=TIMES[: len(R)].tolist(), n_cells=int(raw.X.size - 1), estimate=math.nan)


def evaluate_cached(job: tuple[int, dict]) -> dict:
    """Today's mesh and the controlled run (the fast path, CPU-timed) at one point whose references are cached.

    R(t) of both on the TIMES grid comes from a rerun of their mesh with probes at TIMES (dense output:
    they do not change the steps); the controlled one with the controller's 4 h frames and time stepping
    (``adaptivity.level_stepping``), so that it is the accepted run itself.
    """
    import woundflow as wf
    from woundflow.solvers import adaptivity
    from woundflow.solvers.lagrangian import run

    index, cached = job
    params = wf.Params(**cached["params"])
    record: dict = dict(index=index, params=cached["params"], reference=cached["reference"])
    if "ref768" in cached:  # the out-of-sample references have it at every third point only
        record["ref768"] = cached["ref768"]
    _timed(run, params, 1.0, output_times=[], n_cells=8)  # the first run of a point is slower: not timed
    for name in ("today", "controlled") if index % 2 else ("controlled", "today"):
        start = time.process_time()
        raw, failure, _ = _timed(run, params, T_END, output_times=[], **(TODAY if name == "today" else {}))
        record[f"wall_{name}"] = time.process_time() - start  # CPU time of the fast path
        if raw is None:
            record[name] = dict(failure=failure)
        elif name == "today":
            record[name] = _probed(run, params, TODAY)
        else:
            # the accepted level exactly (bit for bit): its mesh, the controlled runs' time stepping and 4 h frames
            mesh = dict(n_cells=int(raw.X.size - 1), grading=adaptivity.ADAPTIVE_GRADING)
            frames = np.arange(0.0, T_END + 1e-9, adaptivity.FRAME_INTERVAL)
            record[name] = _probed(run, params, {**mesh, **adaptivity.level_stepping(params)}, frames)
            record[name]["estimate"] = raw.spatial_error_estimate
            record[name]["fast_closure"] = raw.closure_time
    return record


def run_cached(reference: Path, workers: int, out: Path, limit: int | None) -> None:
    """``run`` against the cached references of ``reference`` (``reference`` command), resumable."""
    done = set()
    if out.exists():
        done = {json.loads(line)["index"] for line in out.read_text().splitlines() if line.strip()}
    cached = [json.loads(line) for line in reference.read_text().splitlines() if line.strip()]
    jobs = sorted((r["index"], r) for r in cached if r["index"] not in done)
    if limit is not None:
        jobs = [job for job in jobs if job[0] < limit]
    _warm_up()
    with multiprocessing.get_context("spawn").Pool(workers, initializer=_warm_up) as pool, out.open("a") as stream:
        for record in pool.imap_unordered(evaluate_cached, jobs, chunksize=4):
            stream.write(json.dumps(record) + "\n")
            stream.flush()


def run_references(n_points: int, workers: int, out: Path, seed: int) -> None:
    """Compute (once) and cache the reference runs of the points, one JSON line each (resumable)."""
    done = set()
    if out.exists():
        done = {json.loads(line)["index"] for line in out.read_text().splitlines() if line.strip()}
    jobs = [(i, p) for i, p in enumerate(draw_points(n_points, seed)) if i not in done]
    _warm_up()
    with multiprocessing.get_context("spawn").Pool(workers, initializer=_warm_up) as pool, out.open("a") as stream:
        for record in pool.imap_unordered(evaluate_reference, jobs, chunksize=4):
            stream.write(json.dumps(record) + "\n")
            stream.flush()


def run_benchmark(n_points: int, workers: int, out: Path, seed: int) -> None:
    done = set()
    if out.exists():
        done = {json.loads(line)["index"] for line in out.read_text().splitlines() if line.strip()}
    jobs = [(i, p) for i, p in enumerate(draw_points(n_points, seed)) if i not in done]
    _warm_up()  # compile (or load) the numba cache once before the workers start
    with multiprocessing.get_context("spawn").Pool(workers, initializer=_warm_up) as pool, out.open("a") as stream:
        for record in pool.imap_unordered(evaluate, jobs, chunksize=4):
            stream.write(json.dumps(record) + "\n")
            stream.flush()


def _as_raw(summary: dict):
    from woundflow.solvers import RawRun

    R = np.asarray(summary["R"], float)
    r = R[:, None] if R.size else np.zeros((0, 1))
    return RawRun(
        time=np.asarray(summary["time"], float),
        X=np.zeros(summary["n_cells"] + 1),
        r=r,
        v=r,
        f_er=r,
        f_eth=r,
        closure_time=summary["closure"],
        onset_time=math.nan,
        onset_X=math.nan,
        onset_radius=math.nan,
        n_steps=0,
        spatial_error_estimate=summary["estimate"],
    )


def true_errors(run: dict, reference: dict) -> tuple[float, float]:
    """Relative errors (R(t) to closure, closure time) of ``run`` against ``reference``."""
    from woundflow.solvers.adaptivity import relative_differences

    return relative_differences(_as_raw(reference), _as_raw(run), T_END)


def _quantiles(values) -> str:
    values = np.asarray(values, float)
    if not values.size:
        return "(none)"
    return (
        f"median {np.median(values):.2e}  99% {np.quantile(values, 0.99):.2e}  max {values.max():.2e}  "
        f"(n = {values.size})"
    )


def report(path: Path) -> None:
    records = [json.loads(line) for line in path.read_text().splitlines() if line.strip()]
    print(f"{len(records)} points from {path}")
    consistent = [r for r in records if "failure" not in r["reference"] and "failure" not in r["controlled"]]
    ref_failed = [r for r in records if "failure" in r["reference"]]
    ctl_failed = [r for r in records if "failure" in r["controlled"]]
    print(
        f"reference failed (SolverError) at {len(ref_failed)}, controlled at {len(ctl_failed)}; "
        f"both at {sum('failure' in r['controlled'] for r in ref_failed)}"
    )
    for r in ctl_failed:
        if "failure" not in r["reference"]:
            print("  controlled failed, reference did not:", r["params"], r["controlled"]["failure"][:160])
    for r in ref_failed:
        if "failure" not in r["controlled"]:
            print("  reference failed, controlled did not:", r["params"], r["reference"]["failure"][:160])
    for name in ("today", "controlled"):
        rows = [r for r in consistent if "failure" not in r[name]]
        errors = np.array([true_errors(r[name], r["reference"]) for r in rows])
        print(f"{name:10s} R(t) error     {_quantiles(errors[:, 0])}")
        print(f"{name:10s} closure error  {_quantiles(errors[:, 1])}")
        print(f"{name:10s} share of points above 0.5 %: {np.mean(errors.max(axis=1) > 5e-3):.4f}")
    errors = np.array([max(true_errors(r["controlled"], r["reference"])) for r in consistent])
    estimates = np.array([r["controlled"]["estimate"] for r in consistent])
    checks = [
        max(true_errors(r["ref768"], r["reference"]))
        for r in records
        if "ref768" in r and "failure" not in r["ref768"] and "failure" not in r["reference"]
    ]
    print(f"reference's own error (768 vs 1536 cells, the 1536 error is about a quarter): {_quantiles(checks)}")
    fiber = np.array([r["params"]["eta"] > 0 for r in consistent])
    from woundflow.solvers.adaptivity import ADAPTIVE_DEFAULTS

    # floors: none; 1e-4 (where the 1536-cell reference's own error, up to ~2e-4 at the 99th percentile of
    # 768 vs 1536 / 3, is no longer small against the true error); 0.1 space_tol (below which the control
    # only needs the estimate to stay below space_tol: no decision depends on the ratio)
    for floor, why in (
        (0.0, "no floor"),
        (1e-4, "floor 1e-4"),
        (0.1 * ADAPTIVE_DEFAULTS["space_tol"], "floor 0.1 space_tol"),
        # the proposed floor (docs/verification.md section 7): below it no decision of the control depends on
        # the ratio, and the error is a tenth of the 0.5 % target
        (0.2 * ADAPTIVE_DEFAULTS["space_tol"], "floor 0.2 space_tol"),
    ):
        meaningful = errors > floor
        effectivity = estimates[meaningful] / errors[meaningful]
        inside = (effectivity >= 0.5) & (effectivity <= 3)
        print(
            f"effectivity (estimate / true error), {why} (true error > {floor:g}): {_quantiles(effectivity)}; "
            f"min {effectivity.min():.2f}; share in [0.5, 3]: {np.mean(inside):.3f} (fiber grid "
            f"{np.mean(inside[fiber[meaningful]]):.3f}, no-fiber {np.mean(inside[~fiber[meaningful]]):.3f}); "
            f"below 0.5: {np.mean(effectivity < 0.5):.3f}, above 3: {np.mean(effectivity > 3):.3f}"
        )
    floor = 1e-4
    print(
        f"  where the true error <= {floor:g} (reference error comparable): "
        f"estimates {_quantiles(estimates[~(errors > floor)])}"
    )
    cells = np.array([r["controlled"]["n_cells"] for r in consistent])
    values, counts = np.unique(cells, return_counts=True)
    print("meshes of the accepted runs:", ", ".join(f"{v}: {c}" for v, c in zip(values, counts, strict=True)))
    today = np.array([r["wall_today"] for r in records])
    controlled = np.array([r["wall_controlled"] for r in records])
    print(
        f"mean wall time: today's fixed mesh {today.mean() * 1e3:.1f} ms, "
        f"controlled {controlled.mean() * 1e3:.1f} ms, "
        f"ratio {controlled.mean() / today.mean():.2f} (same processes, interleaved; median of the per-point "
        f"ratios {np.median(controlled / today):.2f})"
    )


def cost(n_points: int, seed: int, repeats: int, front_resolution: float | None = None, ab: bool = False) -> None:
    """Mean CPU time (process time, robust to other load) of today's mesh and the controlled run, one process.

    ``front_resolution``: another threshold of the front resolution test (``inf``: without it).
    ``ab``: also the controlled run with the fixed mesh's time stepping (``adaptivity.level_stepping``
    without its changes: Newton tolerance 1e-9 um, steps of at most 0.5 h; the code before helper
    acc17d), interleaved in the same process.
    """
    import woundflow as wf
    from woundflow.solvers import adaptivity
    from woundflow.solvers.lagrangian import run

    if front_resolution is not None:
        adaptivity.FRONT_RESOLUTION = front_resolution
        print(f"front resolution test threshold {front_resolution:g}")

    _warm_up()
    print(f"load average {os.getloadavg()}")
    names = ["today", "controlled"] + (["fixed stepping"] if ab else [])
    totals = dict.fromkeys(names, 0.0)
    stepping = adaptivity.NEWTON_TOL, adaptivity.STEP_MAX
    for index, point in enumerate(draw_points(n_points, seed)):
        params = wf.Params(**point)
        run(params, 1.0, output_times=[], n_cells=8)  # the first run of a point is slower: not timed
        for _ in range(repeats):
            first = index % len(names)
            for name in names[first:] + names[:first]:  # rotated, so that none gains from its place
                adaptivity.NEWTON_TOL, adaptivity.STEP_MAX = (1e-9, 0.5) if name == "fixed stepping" else stepping
                start = time.process_time()
                _timed(run, params, T_END, output_times=[], **(TODAY if name == "today" else {}))
                totals[name] += time.process_time() - start
    adaptivity.NEWTON_TOL, adaptivity.STEP_MAX = stepping
    n = n_points * repeats
    print(f"load average {os.getloadavg()}")
    print(
        f"{n_points} points x {repeats}: mean CPU time today's fixed mesh {totals['today'] / n * 1e3:.1f} ms, "
        f"controlled {totals['controlled'] / n * 1e3:.1f} ms, ratio {totals['controlled'] / totals['today']:.2f}"
    )
    if ab:
        print(
            f"controlled with the fixed mesh's time stepping (the code before acc17d) "
            f"{totals['fixed stepping'] / n * 1e3:.1f} ms, ratio {totals['fixed stepping'] / totals['today']:.2f}"
        )


def eulerian(n_points: int, reference: Path, seed: int) -> None:
    """Effectivity of the Eulerian estimate (default resolution, a second run on half the cells) on the
    five presets (Lagrangian reference at 1536 cells computed here) and ``n_points`` random points of the
    cached references (``reference`` command)."""
    import woundflow as wf
    from woundflow.errors import SolverError
    from woundflow.solvers import base
    from woundflow.solvers.adaptivity import Trace, relative_differences
    from woundflow.solvers.lagrangian import run

    refs = {r["index"]: r for r in map(json.loads, reference.read_text().splitlines()) if r}
    sample = sorted(np.random.default_rng(seed).choice(sorted(refs), n_points, replace=False).tolist())
    names = ("reference", "control-fiber", "treated-fiber", "control-nofiber", "treated-nofiber")
    effectivities = []
    for name, params, cached in [(n, wf.preset(n), None) for n in names] + [
        (f"point {i}", wf.Params(**refs[i]["params"]), refs[i]["reference"]) for i in sample
    ]:
        if cached is None:
            truth = run(params, T_END, output_times=TIMES, **REFERENCE)
        elif "failure" in cached:
            continue
        else:
            R = np.asarray(cached["R"], float)
            truth = Trace(REFERENCE["n_cells"], TIMES[: R.size], R, cached["closure"])
        try:
            raw = base.run("eulerian", params, T_END, output_times=TIMES)
        except SolverError as error:
            print(f"{name}: Eulerian run failed: {str(error)[:120]}")
            continue
        true = max(relative_differences(truth, raw, T_END))
        effectivities.append(raw.spatial_error_estimate / true)
        print(f"{name:16s} true {true:.2e} estimate {raw.spatial_error_estimate:.2e} ratio {effectivities[-1]:.2f}")
    values = np.array(effectivities)
    inside = np.mean((values >= 0.5) & (values <= 3))
    print(
        f"{values.size} runs: effectivity {_quantiles(values)}; min {values.min():.2f}; share in [0.5, 3] {inside:.3f}"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = parser.add_subparsers(dest="command", required=True)
    run_parser = sub.add_parser("run")
    run_parser.add_argument("--points", type=int, default=2000)
    run_parser.add_argument("--workers", type=int, default=2)
    run_parser.add_argument("--seed", type=int, default=17)
    run_parser.add_argument("--out", type=Path, default=Path("space_control.jsonl"))
    cost_parser = sub.add_parser("cost")
    cost_parser.add_argument("--points", type=int, default=200)
    cost_parser.add_argument("--repeats", type=int, default=2)
    cost_parser.add_argument("--seed", type=int, default=17)
    cost_parser.add_argument("--front-resolution", type=float, default=None, help="inf: without the front test")
    cost_parser.add_argument("--ab", action="store_true", help="also the controlled run with the fixed mesh's stepping")
    eulerian_parser = sub.add_parser("eulerian")
    eulerian_parser.add_argument("--points", type=int, default=30)
    eulerian_parser.add_argument("--reference", type=Path, required=True)
    eulerian_parser.add_argument("--seed", type=int, default=5)
    ref_parser = sub.add_parser("reference")
    ref_parser.add_argument("--points", type=int, default=2000)
    ref_parser.add_argument("--workers", type=int, default=1)
    ref_parser.add_argument("--seed", type=int, default=17)
    ref_parser.add_argument("--out", type=Path, default=Path("space_control_reference.jsonl"))
    cached_parser = sub.add_parser("cached")
    cached_parser.add_argument("--reference", type=Path, required=True)
    cached_parser.add_argument("--workers", type=int, default=1)
    cached_parser.add_argument("--limit", type=int, default=None, help="only points with index < LIMIT")
    cached_parser.add_argument("--out", type=Path, default=Path("space_control.jsonl"))
    ladder_parser = sub.add_parser("ladder")
    ladder_parser.add_argument("--points", type=int, default=2000)
    ladder_parser.add_argument("--workers", type=int, default=1)
    ladder_parser.add_argument("--seed", type=int, default=17)
    ladder_parser.add_argument("--out", type=Path, default=Path("space_control_ladder.jsonl"))
    report_parser = sub.add_parser("report")
    report_parser.add_argument("path", type=Path)
    args = parser.parse_args()
    if args.command == "run":
        run_benchmark(args.points, args.workers, args.out, args.seed)
    elif args.command == "cached":
        run_cached(args.reference, args.workers, args.out, args.limit)
    elif args.command == "ladder":
        run_ladder(args.points, args.workers, args.out, args.seed)
    elif args.command == "reference":
        run_references(args.points, args.workers, args.out, args.seed)
    elif args.command == "cost":
        cost(args.points, args.seed, args.repeats, args.front_resolution, args.ab)
    elif args.command == "eulerian":
        eulerian(args.points, args.reference, args.seed)
    else:
        report(args.path)


if __name__ == "__main__":
    main()
