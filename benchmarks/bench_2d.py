"""2D solver against the radial solver for a circular gap, per preset; timing of a regularized run.

Part 1 (paper's model): each preset run until closure or its first loss of 2D well-posedness; the
largest relative difference of the equivalent radius from the radial solver's R(t) up to then, and
the breakdown the 2D run reports.
Part 2 (regularized model: fiber_law="tension-only", border_tension=TAU[preset], above each preset's tau*):
each preset to closure, the closure time and the 10 layer velocities against the radial solver with the same
regularization (band means on both sides: ``woundflow.layers(radial, average="band")``).
Part 3: wall time of the regularized control-fiber run to closure, and its ratio to the radial solver.

    python benchmarks/bench_2d.py [--resolution H] [--tau 300] [--parts 1,2,3] [--timing-resolution H]

(resolutions default to the solver's: the polar mesh's 60 um border cells for a circle).
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np

import woundflow as wf
from woundflow.params import Params

#: Border tensions (mu um) of part 2, above the border-mode analysis' tau* (issue 11: 120, 401, 507, 1277,
#: 254; the critical mode is n = 2), as tests/test_twod.py's slow five-preset test.
TAU = {
    "control-fiber": 300.0,
    "treated-fiber": 480.0,
    "control-nofiber": 600.0,
    "treated-nofiber": 1530.0,
    "reference": 300.0,
}


def _radial(params, t_end, times):
    ds = wf.simulate(params, t_end=t_end, output_times=times)
    return ds


def paper_model(resolution: float | None) -> None:
    print("part 1: paper's model, circle, equivalent radius vs radial R(t) up to the first loss")
    print(f"{'preset':<17}{'stops at (h)':>13}{'max |dR|/R':>12}  breakdown")
    for name in wf.PRESETS:
        p = wf.preset(name)
        start = time.perf_counter()
        ds = wf.simulate2d(p, "circle", t_end=48.0, resolution=resolution, dt_output=0.25, on_breakdown="truncate")
        wall = time.perf_counter() - start
        times = ds.time.values
        radial = _radial(p, float(times[-1]), times)
        n = min(radial.sizes["time"], times.size)
        error = np.max(np.abs(ds.equivalent_radius.values[:n] / radial.R.values[:n] - 1))
        stop = ds.attrs.get("breakdown", f"closed at {ds.attrs['closure_time']:.3f} h")
        if "breakdown_time" in ds.attrs:  # the tangent check's loss: its located time, mode and kind
            stop = (
                f"tangent loss at {ds.attrs['breakdown_time']:.3f} h, {ds.attrs['breakdown_kind']} mode "
                f"n = {ds.attrs['breakdown_mode']}: {stop}"
            )
        print(f"{name:<17}{times[-1]:>13.2f}{error:>12.2e}  ({wall:.0f} s, load {os.getloadavg()[0]:.1f}) {stop}")


def regularized(resolution: float | None) -> None:
    print("part 2: tension-only fibers, border_tension = TAU[preset]; closure and band-mean layers vs radial")
    print(f"{'preset':<17}{'tau':>6}{'closure 2D':>11}{'radial':>9}{'diff %':>8}{'layers max |dv|':>17}{'wall s':>8}")
    for name in wf.PRESETS:
        tau = TAU[name]
        p = wf.preset(name, fiber_law="tension-only", border_tension=tau)
        start = time.perf_counter()
        ds = wf.simulate2d(p, "circle", t_end=60.0, resolution=resolution, dt_output=1.0, on_breakdown="truncate")
        wall = time.perf_counter() - start
        radial = wf.simulate(p, t_end=60.0, dt_output=1.0, n_cells=1600)
        t2, t1 = ds.attrs["closure_time"], radial.attrs["closure_time"]
        reference = wf.layers(radial, average="band")
        both = wf.layers(ds).merge(reference, on=["layer", "time"], suffixes=("_2d", "_1d"))
        dv = float(np.abs(both.velocity_2d - both.velocity_1d).max())
        print(
            f"{name:<17}{tau:>6g}{t2:>11.3f}{t1:>9.3f}{100 * (t2 / t1 - 1):>8.3f}{dv:>17.3f}{wall:>8.1f}"
            + (f"  {ds.attrs['breakdown']}" if "breakdown" in ds.attrs else "")
        )


def timing(resolution: float | None, tau: float) -> None:
    """Wall time of the regularized control-fiber circle to closure, and its ratio to the radial solver.

    For the issue's one-core figure run as ``flock /tmp/woundflow-bench.lock env OMP_NUM_THREADS=1
    OPENBLAS_NUM_THREADS=1 taskset -c 0 python benchmarks/bench_2d.py --parts 3``; the load average is
    printed with it, and the process' CPU time: on a shared, oversubscribed machine the CPU time of a
    one-thread run is what it would take on an idle core; the ratio is measured in this process.
    """
    p = wf.preset("control-fiber", fiber_law="tension-only", border_tension=tau)
    wf.simulate(p, t_end=60.0)  # warm-up: load the numba caches
    wf.simulate2d(p, "circle", t_end=0.05, resolution=400.0, radial_cells=4)  # and the 2D assembly kernel's
    radial_walls, radial_cpus = [], []
    for _ in range(5):
        start, cpu_start = time.perf_counter(), time.process_time()
        radial = wf.simulate(p, t_end=60.0)
        radial_walls.append(time.perf_counter() - start)
        radial_cpus.append(time.process_time() - cpu_start)
    radial_wall, radial_cpu = float(np.median(radial_walls)), float(np.median(radial_cpus))
    load_before = os.getloadavg()
    start, cpu_start = time.perf_counter(), time.process_time()
    ds = wf.simulate2d(p, "circle", t_end=60.0, resolution=resolution)
    wall, cpu = time.perf_counter() - start, time.process_time() - cpu_start
    # accuracy of the timed run (not timed): against the radial solver on its fine mesh, band means on both sides
    fine = wf.simulate(p, t_end=60.0, n_cells=1600)
    t2, t1, t_fine = ds.attrs["closure_time"], radial.attrs["closure_time"], fine.attrs["closure_time"]
    both = wf.layers(ds).merge(wf.layers(fine, average="band"), on=["layer", "time"], suffixes=("_2d", "_1d"))
    dv = float(np.abs(both.velocity_2d - both.velocity_1d).max())
    print(
        f"part 3: regularized control-fiber (tau = {tau:g}) to closure at resolution {ds.attrs['resolution']:g} um: "
        f"2D {wall:.1f} s (CPU {cpu:.1f} s; {ds.attrs['n_cells']} P2 triangles, {ds.attrs['n_steps']} steps), "
        f"radial {radial_wall:.3f} s, CPU {radial_cpu:.3f} s (medians of 5), "
        f"ratio {wall / radial_wall:.0f} (wall), {cpu / radial_cpu:.0f} (CPU); "
        f"closure 2D {t2:.4f} h vs radial {t_fine:.4f} h (1600 cells; {100 * (t2 / t_fine - 1):+.3f} %; default "
        f"mesh {t1:.4f} h), layers max |dv| {dv:.3f} um/h vs the radial band means ({both.shape[0]} layer-times); "
        f"loadavg before {load_before[0]:.2f}, after {os.getloadavg()[0]:.2f}; "
        f"cpu affinity {sorted(os.sched_getaffinity(0))}, OMP_NUM_THREADS={os.environ.get('OMP_NUM_THREADS')}"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--resolution", type=float, default=None, help="parts 1-2 (default: the solver's)")
    parser.add_argument("--tau", type=float, default=300.0, help="border tension (mu um) of part 3")
    parser.add_argument(
        "--timing-resolution", type=float, default=None, help="resolution of part 3 (default: the solver's)"
    )
    parser.add_argument("--parts", default="1,2,3")
    args = parser.parse_args()
    parts = {int(x) for x in args.parts.split(",")}
    has_regularization = "border_tension" in Params.model_fields
    if 1 in parts:
        paper_model(args.resolution)
    if not has_regularization and parts & {2, 3}:
        print("parts 2-3 need Params.fiber_law and Params.border_tension (issue 18)")
        return
    if 2 in parts:
        regularized(args.resolution)
    if 3 in parts:
        timing(args.timing_resolution, args.tau)


if __name__ == "__main__":
    main()
