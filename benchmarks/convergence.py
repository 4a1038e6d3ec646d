"""Measured convergence orders of the Lagrangian solver (space and time), per preset.

    python benchmarks/convergence.py [--presets control-fiber treated-fiber ...]

Space: n_cells = 24, 48, 96, 192 against 384 (tol 1e-9); errors of R and of the front
velocity, max over t = 5, 10, 20 h. Time: fixed steps dt = 0.4, 0.2, 0.1, 0.05 h against
Dormand-Prince at tol 1e-11, for both embedded pairs.
"""

from __future__ import annotations

import argparse

import numpy as np

import woundflow as wf
from woundflow.solvers.lagrangian import run

TIMES = np.array([0.0, 5.0, 10.0, 20.0])


def orders(errors):
    errors = np.asarray(errors)
    return np.log2(errors[:-1] / errors[1:])


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--presets", nargs="*", default=list(wf.PRESETS))
    args = parser.parse_args()
    for name in args.presets:
        p = wf.preset(name)
        ref = run(p, 30.0, output_times=TIMES, n_cells=384, tol=1e-9)
        eR, ev, _etc = [], [], []
        for n in (24, 48, 96, 192):
            raw = run(p, 30.0, output_times=TIMES, n_cells=n, tol=1e-9)
            eR.append(np.abs(raw.r[1:, 0] - ref.r[1:, 0]).max())
            ev.append(np.abs(raw.v[1:, 0] - ref.v[1:, 0]).max())
        print(f"{name}: space  R errors {np.array2string(np.array(eR), precision=2)} orders {np.round(orders(eR), 2)}")
        print(
            f"{name}: space  v_front errors {np.array2string(np.array(ev), precision=2)} "
            f"orders {np.round(orders(ev), 2)}"
        )
        tref = run(p, 20.0, output_times=TIMES, tol=1e-11, scheme="dopri5")
        for scheme in ("bs3", "dopri5"):
            et = []
            for dt in (0.4, 0.2, 0.1, 0.05):
                raw = run(p, 20.0, output_times=TIMES, tol=0.0, dt_max=dt, scheme=scheme)
                et.append(np.abs(raw.r[1:, 0] - tref.r[1:, 0]).max())
            print(
                f"{name}: time {scheme:6s} R errors {np.array2string(np.array(et), precision=2)} "
                f"orders {np.round(orders(et), 2)}"
            )


if __name__ == "__main__":
    main()
