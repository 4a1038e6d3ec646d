"""Regenerate the figures and numbers of docs/verification.md.

Usage (from the repository root)::

    python docs/make_verification.py            # all figures, a few minutes on 2 cores
    python docs/make_verification.py --quick    # coarser studies, for a smoke test

Writes PNG figures and ``numbers.json`` (the measured orders, the cost comparison)
into ``docs/figures/verification/``. Every timing is measured in this process and
reported as a ratio against the Lagrangian default, so the figures compare the
methods, not the machine.
"""

from __future__ import annotations

import argparse
import json
import math
import time
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

import woundflow as wf  # noqa: E402
from woundflow.analysis.material_points import layer_model_points, sample_at_material_points  # noqa: E402
from woundflow.solvers import eulerian as eu  # noqa: E402
from woundflow.solvers import linear  # noqa: E402
from woundflow.solvers.lagrangian import run as run_lagrangian  # noqa: E402

OUT = Path(__file__).resolve().parent / "figures" / "verification"
T_COMPARE = 30.0  # h: all presets are still open at 30 h
TIMES = np.arange(0.0, T_COMPARE + 1e-9, 1.0)


def fitted_order(h: np.ndarray, err: np.ndarray, last: int = 3) -> float:
    """Least-squares slope of log(err) against log(h) over the ``last`` finest points."""
    h, err = np.asarray(h, float)[-last:], np.asarray(err, float)[-last:]
    return float(np.polyfit(np.log(h), np.log(err), 1)[0])


def quantities(raw, p) -> dict[str, np.ndarray]:
    X_layers = layer_model_points(p.r0)
    return {"R": raw.r[:, 0], "v": sample_at_material_points(raw.X, raw.v, X_layers)}


def errors(q, ref) -> tuple[float, float]:
    return float(np.max(np.abs(q["R"] - ref["R"]))), float(np.max(np.abs(q["v"] - ref["v"])))


def timed(fn, repeats: int = 1):
    best, out = math.inf, None
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t0)
    return out, best


def reference_solution(p, quick: bool):
    """Richardson extrapolation of two fine Lagrangian runs (second order)."""
    n = 384 if quick else 768
    fine = quantities(run_lagrangian(p, T_COMPARE, n_cells=n, tol=1e-11, output_times=TIMES), p)
    finer = quantities(run_lagrangian(p, T_COMPARE, n_cells=2 * n, tol=1e-11, output_times=TIMES), p)
    return {k: finer[k] + (finer[k] - fine[k]) / 3.0 for k in fine}


def space_study(p, ref, quick: bool) -> dict:
    e_pts = [26, 51, 101, 201] if quick else [26, 51, 101, 201, 401]
    l_cells = [12, 24, 48, 96, 192] if quick else [12, 24, 48, 96, 192, 384]
    run_lagrangian(p, 1.0, output_times=[])  # compile / load the numba cache first
    res = {"eulerian": [], "lagrangian": []}
    for n in e_pts:
        raw, wall = timed(lambda n=n: eu.run_eulerian(p, T_COMPARE, n_points=n, output_times=TIMES), repeats=5)
        res["eulerian"].append((n - 1, *errors(quantities(raw, p), ref), wall))
    for n in l_cells:
        raw, wall = timed(lambda n=n: run_lagrangian(p, T_COMPARE, n_cells=n, output_times=TIMES), repeats=5)
        res["lagrangian"].append((n, *errors(quantities(raw, p), ref), wall))
    # and the time-converged Lagrangian (tight tolerance) for the pure space order
    res["lagrangian_tight"] = []
    for n in l_cells:
        raw = run_lagrangian(p, T_COMPARE, n_cells=n, tol=1e-10, output_times=TIMES)
        res["lagrangian_tight"].append((n, *errors(quantities(raw, p), ref)))
    return res


def time_study(p) -> dict:
    times = np.array([6.0, 12.0, 18.0, 24.0])
    ref_e = eu.run_eulerian(p, 24.0, n_points=101, dt=0.0125, output_times=times)
    e = []
    for dt in (1.6, 0.8, 0.4, 0.2, 0.1):
        raw = eu.run_eulerian(p, 24.0, n_points=101, dt=dt, output_times=times)
        e.append((dt, float(np.max(np.abs(raw.r[:, 0] - ref_e.r[:, 0])))))
    ref_l = run_lagrangian(p, 24.0, n_cells=48, tol=0.0, dt_max=0.0125, output_times=times)
    lag = []
    for dt in (1.6, 0.8, 0.4, 0.2, 0.1):
        raw = run_lagrangian(p, 24.0, n_cells=48, tol=0.0, dt_max=dt, output_times=times)
        lag.append((dt, float(np.max(np.abs(raw.r[:, 0] - ref_l.r[:, 0])))))
    return {"eulerian": e, "lagrangian": lag}


def gamma_study() -> dict:
    times = np.arange(0.0, 24.01, 4.0)
    gammas = [0.008, 0.004, 0.002, 0.001, 0.0005]
    out = {}
    for name in ("reference", "control-fiber"):
        errs = []
        for g in gammas:
            p = wf.preset(name, gamma=g)
            X_pts = np.linspace(p.r0, p.r0 + 500.0, 11)
            raw = eu.run_eulerian(p, 24.0, n_points=101, output_times=times)
            lin = linear.simulate_linear(p, 24.0, output_times=times, n_cells=100)
            r_nl = sample_at_material_points(raw.X, raw.r, X_pts)
            r_lin = sample_at_material_points(lin["X"].values, lin["r"].values, X_pts)
            errs.append((g, float(np.max(np.abs(r_nl - r_lin))), float(np.max(np.abs(r_lin - X_pts)))))
        out[name] = errs
    return out


def relaxation_study() -> dict:
    out = {}
    for name in ("reference", "control-nofiber", "control-fiber"):
        p = wf.preset(name)
        for hold in (True, False):
            ds = linear.relaxation(p, 12.0, 36.0, hold_front=hold, n_cells=100)
            after = ds.sel(time=slice(12.0, None))
            dev = after["sigma_dev"].isel(X=0).values
            out[f"{name}|{'held' if hold else 'free'}"] = dict(
                t=(after["time"].values - 12.0).tolist(),
                ratio=(dev / dev[0]).tolist(),
                tau=p.relaxation_time,
                fit=ds.attrs["relaxation_time_fit"],
            )
    return out


def drift_study() -> dict:
    p = wf.preset("treated-nofiber")
    out = {}
    for label, lam in (("off", 0.0), ("on", None)):
        grid = eu._make_grid(101, eu.DEFAULT_GRADING)
        st = eu.initial_state(p, 101)
        dt = eu.DEFAULT_DT
        rate = 0.5 / dt if lam is None else lam
        t, hist = 0.0, []
        while st.R > 1.2 * p.closure_radius_um:
            st = eu._rk4_step(p, grid, st, dt, rate)
            t += dt
            hist.append((t, float(np.max(np.abs(eu.equilibrium_residual(p, st)))) / (p.mu + p.eta)))
        out[label] = hist
    return out


def _tidy(fig) -> None:
    """No labels on minor log ticks (they overlap)."""
    from matplotlib.ticker import NullFormatter

    for ax in fig.axes:
        ax.xaxis.set_minor_formatter(NullFormatter())
        ax.yaxis.set_minor_formatter(NullFormatter())


def plot_all(space: dict, tstudy: dict, gam: dict, relax: dict, drift: dict, numbers: dict) -> None:
    OUT.mkdir(parents=True, exist_ok=True)
    # 1. convergence in space
    fig, axes = plt.subplots(1, 2, figsize=(9, 3.6))
    for ax, col, label in zip(
        axes, (1, 2), ("max |R - R_ref| (um), t <= 30 h", "max |v - v_ref| at the 10 layers (um/h)"), strict=False
    ):
        for key, style in (("eulerian", "o-"), ("lagrangian_tight", "s-")):
            arr = np.array(space[key])
            ax.loglog(
                arr[:, 0],
                arr[:, col],
                style,
                label=f"{key.split('_')[0]} (order {numbers['space_order'][key][col - 1]:.2f})",
            )
        n = np.array(space["eulerian"])[:, 0]
        ax.loglog(n, np.array(space["eulerian"])[0, col] * (n / n[0]) ** -2.0, "k:", label="slope -2")
        ax.set_xlabel("cells")
        ax.set_ylabel(label)
        ax.legend(fontsize=8)
    fig.suptitle("Convergence in space (preset reference)")
    _tidy(fig)
    fig.tight_layout()
    fig.savefig(OUT / "convergence_space.png", dpi=130)
    plt.close(fig)
    # 2. convergence in time
    fig, ax = plt.subplots(figsize=(4.8, 3.6))
    for key, style in (("eulerian", "o-"), ("lagrangian", "s-")):
        arr = np.array(tstudy[key])
        ax.loglog(arr[:, 0], arr[:, 1], style, label=f"{key} (order {numbers['time_order'][key]:.2f})")
    ax.set_xlabel("time step (h)")
    ax.set_ylabel("max |R - R_dt->0| (um)")
    ax.legend(fontsize=8)
    ax.set_title("Convergence in time (fixed steps)")
    _tidy(fig)
    fig.tight_layout()
    fig.savefig(OUT / "convergence_time.png", dpi=130)
    plt.close(fig)
    # 3. error against wall time
    fig, ax = plt.subplots(figsize=(4.8, 3.6))
    base = numbers["lagrangian_default_wall_s"]
    for key, style in (("eulerian", "o-"), ("lagrangian", "s-")):
        arr = np.array(space[key])
        ax.loglog(arr[:, 3] / base, arr[:, 1], style, label=key)
    ax.set_xlabel("wall time / Lagrangian default (48 cells)")
    ax.set_ylabel("max |R - R_ref| (um)")
    ax.legend(fontsize=8)
    ax.set_title("Error against cost (preset reference, 0-30 h)")
    _tidy(fig)
    fig.tight_layout()
    fig.savefig(OUT / "error_vs_cost.png", dpi=130)
    plt.close(fig)
    # 4. nonlinear vs linear
    fig, ax = plt.subplots(figsize=(4.8, 3.6))
    for name, style in (("reference", "o-"), ("control-fiber", "s-")):
        arr = np.array(gam[name])
        ax.loglog(arr[:, 0], arr[:, 1], style, label=f"{name} (slope {numbers['gamma_slope'][name]:.2f})")
    g = np.array(gam["reference"])[:, 0]
    ax.loglog(g, np.array(gam["reference"])[0, 1] * (g / g[0]) ** 2, "k:", label="slope 2")
    ax.set_xlabel("gamma (1/h)")
    ax.set_ylabel("max |r_nonlinear - r_linear| (um)")
    ax.legend(fontsize=8)
    ax.set_title("Nonlinear minus linear, 0-24 h")
    _tidy(fig)
    fig.tight_layout()
    fig.savefig(OUT / "linear_limit.png", dpi=130)
    plt.close(fig)
    # 5. relaxation
    fig, ax = plt.subplots(figsize=(5.4, 3.8))
    for key, d in relax.items():
        name, mode = key.split("|")
        ax.semilogy(
            d["t"],
            np.abs(d["ratio"]),
            "-" if mode == "held" else "--",
            label=f"{name}, front {mode} (fit {d['fit']:.1f} h)",
        )
    for name in ("reference", "control-nofiber", "control-fiber"):
        d = relax[f"{name}|held"]
        t = np.array(d["t"])
        ax.semilogy(t, np.exp(-t / d["tau"]), "k:", lw=1)
        ax.annotate(
            f"exp(-t/tau), tau = {d['tau']:.1f} h",
            (t[-1], math.exp(-t[-1] / d["tau"])),
            fontsize=7,
            ha="right",
            va="bottom",
        )
    ax.set_xlabel("time since gamma = 0 (h)")
    ax.set_ylabel("sigma_dev(front) / value at switch")
    ax.legend(fontsize=7)
    ax.set_title("Relaxation of the deviatoric stress (linear model)")
    _tidy(fig)
    fig.tight_layout()
    fig.savefig(OUT / "relaxation.png", dpi=130)
    plt.close(fig)
    # 6. drift
    fig, ax = plt.subplots(figsize=(4.8, 3.6))
    for key, label in (("off", "no drift control"), ("on", "Baumgarte, lambda = 0.5/dt")):
        arr = np.array(drift[key])
        ax.semilogy(arr[:, 0], arr[:, 1], label=label)
    ax.set_xlabel("time (h)")
    ax.set_ylabel("max equilibrium residual / (mu + eta)")
    ax.legend(fontsize=8)
    ax.set_title("Equilibrium drift, treated-nofiber, 100 cells")
    _tidy(fig)
    fig.tight_layout()
    fig.savefig(OUT / "drift.png", dpi=130)
    plt.close(fig)


def cost_at_equal_error(space: dict) -> list[dict]:
    """Wall time of each method interpolated (log-log) at the other's errors."""
    e = np.array(space["eulerian"])
    lag = np.array(space["lagrangian"])
    rows = []
    for target in lag[:, 1]:
        if e[:, 1].min() <= target <= e[:, 1].max():
            order = np.argsort(e[:, 1])
            wall_e = math.exp(np.interp(math.log(target), np.log(e[order, 1]), np.log(e[order, 3])))
            wall_l = lag[np.argmin(np.abs(lag[:, 1] - target)), 3]
            rows.append({"error_um": float(target), "eulerian_over_lagrangian_wall": float(wall_e / wall_l)})
    return rows


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="coarser studies (smoke test)")
    args = parser.parse_args(argv)
    p = wf.preset("reference")
    t0 = time.perf_counter()
    ref = reference_solution(p, args.quick)
    space = space_study(p, ref, args.quick)
    tstudy = time_study(p)
    gam = gamma_study()
    relax = relaxation_study()
    drift = drift_study()
    lag_default = [row for row in space["lagrangian"] if row[0] == 48][0]
    numbers = {
        "preset": "reference",
        "space_order": {
            key: [-fitted_order(np.array(space[key])[:, 0], np.array(space[key])[:, c]) for c in (1, 2)]
            for key in ("eulerian", "lagrangian_tight")
        },
        "time_order": {key: fitted_order(np.array(v)[:, 0], np.array(v)[:, 1]) for key, v in tstudy.items()},
        "gamma_slope": {k: fitted_order(np.array(v)[:, 0], np.array(v)[:, 1]) for k, v in gam.items()},
        "relaxation": {k: {"tau": d["tau"], "fit": d["fit"]} for k, d in relax.items()},
        "lagrangian_default_wall_s": lag_default[3],
        "space": space,
        "time": tstudy,
        "gamma": gam,
        "cost_at_equal_error": cost_at_equal_error(space),
        "drift_max": {k: max(r for _, r in v) for k, v in drift.items()},
        "wall_s_total": None,
    }
    plot_all(space, tstudy, gam, relax, drift, numbers)
    numbers["wall_s_total"] = time.perf_counter() - t0
    (OUT / "numbers.json").write_text(json.dumps(numbers, indent=1))
    print(
        json.dumps(
            {k: numbers[k] for k in ("space_order", "time_order", "gamma_slope", "cost_at_equal_error", "drift_max")},
            indent=1,
        )
    )
    print(f"figures written to {OUT}")


if __name__ == "__main__":
    main()
