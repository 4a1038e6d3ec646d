"""Front grading of the material mesh: accuracy to closure per preset at 96 cells.

For each preset, the max relative error of R(t) (every 0.5 h to closure) and the relative
closure-time error against 768 cells (grading 32, tol 1e-9), for gradings 16, 32, 64,
with the wall time of one run.

    python benchmarks/mesh_grading.py
"""

from __future__ import annotations

import time

import numpy as np

import woundflow as wf
from woundflow.solvers.lagrangian import run


def main() -> None:
    for name in wf.PRESETS:
        p = wf.preset(name)
        probe = run(p, 80, output_times=[], n_cells=768, grading=32)
        times = np.arange(0, np.floor(probe.closure_time) + 0.01, 0.5)
        ref = run(p, 80, output_times=times, n_cells=768, grading=32, tol=1e-9)
        line = [f"{name:16s}"]
        for grading in (16, 32, 64):
            start = time.perf_counter()
            raw = run(p, 80, output_times=times, n_cells=96, grading=grading)
            wall = time.perf_counter() - start
            k = min(len(raw.time), len(ref.time)) - 1
            rel = np.max(np.abs(raw.r[:k, 0] - ref.r[:k, 0]) / ref.r[:k, 0])
            closure = abs(raw.closure_time / ref.closure_time - 1)
            line.append(f"grading {grading}: R {rel:.1e} closure {closure:.1e} ({wall * 1e3:.0f} ms)")
        print(" | ".join(line))


if __name__ == "__main__":
    main()
