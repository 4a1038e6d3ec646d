"""Wall time and accuracy of one control-fiber simulation to closure (issue 2).

Prints, for the default resolution: the median wall time of the compiled (numba)
kernel after warm-up, the same for the plain NumPy backend of the same scheme, their
ratio (both measured in this process), and the error of R(t) and of the closure time
against a refined run (4x the cells, tight tolerance).

    python benchmarks/bench_solver.py [--repeat 21] [--preset control-fiber]
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np

import woundflow as wf
from woundflow.solvers.lagrangian import DEFAULTS, run


def timed(params, repeat, **options):
    times = []
    for _ in range(repeat):
        start = time.perf_counter()
        raw = run(params, 80.0, output_times=[], **options)
        times.append(time.perf_counter() - start)
    return statistics.median(times), raw


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=21)
    parser.add_argument("--preset", default="control-fiber")
    args = parser.parse_args()
    p = wf.preset(args.preset)
    run(p, 80.0, output_times=[])  # JIT warm-up (or cache load)
    numba_s, raw = timed(p, args.repeat)
    numpy_s, raw_np = timed(p, max(3, args.repeat // 4), backend="numpy")
    times = np.linspace(0.0, np.floor(raw.closure_time), 2 * int(np.floor(raw.closure_time)) + 1)
    fine = run(p, 80.0, output_times=times, n_cells=4 * DEFAULTS["n_cells"], tol=1e-10)
    default = run(p, 80.0, output_times=times)
    rel = np.abs(default.r[:, 0] - fine.r[:, 0]) / fine.r[:, 0]
    print(
        f"preset {args.preset}: default n_cells={DEFAULTS['n_cells']}, scheme={DEFAULTS['scheme']}, "
        f"tol={DEFAULTS['tol']:g}"
    )
    print(f"steps to closure: {raw.n_steps} accepted, {raw.n_rejected} rejected; closure at {raw.closure_time:.4f} h")
    print(f"numba kernel: median {numba_s * 1e3:.2f} ms per simulation to closure ({args.repeat} runs)")
    print(f"numpy kernel: median {numpy_s * 1e3:.2f} ms per simulation to closure")
    print(f"speed-up numba / numpy (same scheme, same process): {numpy_s / numba_s:.1f}x")
    print(f"max |R - R_ref| / R_ref over t = 0..{times[-1]:.0f} h (every 0.5 h): {rel.max():.2e}")
    print(f"max |R - R_ref| / r0: {np.abs(default.r[:, 0] - fine.r[:, 0]).max() / p.r0:.2e}")
    print(
        f"closure time error vs refined ({4 * DEFAULTS['n_cells']} cells): "
        f"{default.closure_time - fine.closure_time:+.4f} h "
        f"({abs(default.closure_time / fine.closure_time - 1):.2e} relative)"
    )
    print(f"numpy and numba closure times differ by {abs(raw_np.closure_time - raw.closure_time):.2e} h")


if __name__ == "__main__":
    main()
