"""Measure the screening margin of :mod:`woundflow.fitting.screening`: how far a coarse screening run's
layer velocities are from the controlled run's, over the paper grids' parameter box.

For each sampled point: the controlled run (the fit's default mesh) and the screening runs on
16 and 32 cells, at every hour from 0 to MARGIN_HOURS h; the largest |u_controlled - u_screen|
(inward velocity, 0 after each run's closure) over 69 material points spread over
[r0, r0 + MARGIN_REACH] = [r0, r_out]. Points: uniform random in the box (a fifth without fibers), plus
"worst" points (stiff fibers k_H 0.6 to 0.7, eta 70 to 100, little fluidity: the points the
controlled mesh refines most) and fast closers (closure inside the window).

    python benchmarks/screen_margin.py run --points 800 --soft 600 --workers 2 --out DIR
    python benchmarks/screen_margin.py report --out DIR [--write FILE.json]

``run`` resumes: each chunk of points is one .npz file (``chunk-NNNN``: the box sample, ``soft-NNNN``:
the soft-fiber sample). ``report`` prints the per-hour envelope and the worst points, per fiber class
(:data:`woundflow.fitting.screening.K_H_EDGES`: the table of a class is the envelope over the sampled
points of that class only), and ``--write`` writes ``screen_margins.json``.

Why per class: the two meshes' velocities differ by up to 19 um/h near the closure on hoop-dominant
fibers (k_H > 0.5, a front boundary layer), and by less than 0.3 um/h with k_H <= 0.5 (margin7 on
808 points: docs/sweeps.md). One table for both made the screening blind near the closure for the
whole grid.
"""

from __future__ import annotations

import argparse
import math
import os
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

CELLS = (32, 64)  # the screening stages (margin7 and before also measured 16 cells, unused)
CHUNK = 20


def sample(n: int, seed: int = 0) -> list[dict]:
    from woundflow.fitting.screening import MARGIN_DOMAIN

    # first the box's corners that matter: stiffest fibers at the extremes of growth and fluidity
    out = [
        {"beta": beta, "zeta": 0.0, "eta": 100.0, "k_h": k_h, "gamma": gamma}
        for beta in (0.0, 0.05)
        for gamma in (0.012, 0.036)
        for k_h in (0.3, 0.7)
    ]
    rng = np.random.default_rng(seed)
    for i in range(n):
        p = {name: float(rng.uniform(*box)) for name, box in MARGIN_DOMAIN.items()}
        kind = i % 5
        if kind == 0:  # no fibers
            p.update(eta=0.0, k_h=0.5, zeta=float(rng.uniform(0.0, 0.02)))
        elif kind == 1:  # worst: stiff fibers, little fluidity
            p.update(
                k_h=float(rng.uniform(0.6, 0.7)), eta=float(rng.uniform(70, 100)), beta=float(rng.uniform(0, 0.01))
            )
        elif kind == 2:  # fast closers
            p.update(gamma=float(rng.uniform(0.028, 0.036)), beta=float(rng.uniform(0.03, 0.05)))
        out.append(p)
    return out


def sample_soft(n: int, seed: int = 1) -> list[dict]:
    """The soft-fiber class (k_H <= 0.5) on its own: its corners, then random points, a quarter each
    uniform, on the class's edge k_H = 0.5, fast closers, and stiff (eta 70 to 100) little-fluid ones."""
    from woundflow.fitting.screening import K_H_EDGES, MARGIN_DOMAIN

    edge = K_H_EDGES[0]
    out = [
        {"beta": beta, "zeta": 0.0, "eta": 100.0, "k_h": k_h, "gamma": gamma}
        for beta in (0.0, 0.05)
        for gamma in (0.012, 0.036)
        for k_h in (edge, 0.4)
    ]
    rng = np.random.default_rng(seed)
    low = MARGIN_DOMAIN["k_h"][0]
    for i in range(n):
        p = {name: float(rng.uniform(*box)) for name, box in MARGIN_DOMAIN.items()}
        p["k_h"] = float(rng.uniform(low, edge))
        kind = i % 4
        if kind == 1:  # on the edge of the class
            p.update(k_h=edge, eta=float(rng.uniform(50, 100)))
        elif kind == 2:  # fast closers
            p.update(gamma=float(rng.uniform(0.028, 0.036)), beta=float(rng.uniform(0.03, 0.05)))
        elif kind == 3:  # stiff, little fluidity, near the edge
            p.update(
                k_h=float(rng.uniform(edge - 0.05, edge)), eta=float(rng.uniform(70, 100)),
                zeta=float(rng.uniform(0, 0.01)), beta=float(rng.uniform(0, 0.01)),
            )  # fmt: skip
        out.append(p)
    return out


def measure(chunk: list[dict], hours_max: int) -> dict[str, np.ndarray]:
    """Per point and hour: the largest |u| of the controlled run, and per screening mesh the largest
    |u - u'| and the screening run's R / r0 (0 after its closure); the controlled closure time."""
    import woundflow as wf
    from woundflow.analysis.material_points import spline_weights
    from woundflow.errors import SolverError
    from woundflow.fitting.screening import MARGIN_REACH, screen_velocities
    from woundflow.solvers.lagrangian import run

    hours = np.arange(0.0, hours_max + 1e-9, 1.0)
    shape = (len(chunk), hours.size)
    out = {"speed": np.full(shape, np.nan), "closure": np.full(len(chunk), np.nan)}
    for cells in CELLS:
        out[f"du{cells}"] = np.full(shape, np.nan)
        out[f"R{cells}"] = np.full(shape, np.nan)
    for n, p in enumerate(chunk):
        params = wf.preset("control-fiber", **p)
        X = params.r0 + np.linspace(0.0, MARGIN_REACH, 69)
        try:
            ctrl = run(params, float(hours_max), output_times=hours, stretches=False)
        except SolverError:
            continue
        weights = spline_weights(ctrl.X, X)
        u = np.zeros((hours.size, X.size))
        closure = ctrl.closure_time
        for k, t in enumerate(hours):
            if math.isnan(closure) or t <= closure:
                j = int(np.argmin(np.abs(ctrl.time - t)))
                u[k] = -(weights @ ctrl.v[j])
        out["closure"][n] = closure
        out["speed"][n] = np.abs(u).max(axis=1)
        out.setdefault("u", np.full((len(chunk), hours.size, X.size), np.nan))[n] = u
        for cells in CELLS:
            try:
                got = list(screen_velocities(params, hours, X, cells))
            except SolverError:
                out[f"du{cells}"][n] = np.inf
                continue
            coarse = np.array([g[0] for g in got])
            out[f"du{cells}"][n] = np.abs(u - coarse).max(axis=1)
            out.setdefault(f"u{cells}", np.full((len(chunk), hours.size, X.size), np.nan))[n] = coarse
            out[f"R{cells}"][n] = np.array([g[1] for g in got]) / params.r0
    return out


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("action", choices=["run", "extend", "report"])
    parser.add_argument("--cells", type=int, default=64, help="extend: the screening mesh to add")
    parser.add_argument("--points", type=int, default=800)
    parser.add_argument("--soft", type=int, default=0, help="points of the soft-fiber sample (sample_soft)")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--hours", type=int, default=36)
    parser.add_argument("--out", type=Path, required=True)
    parser.add_argument("--write", type=Path, default=None, help="report: write the tables as this Python module")
    args = parser.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    points = sample(args.points)
    chunks = [points[i : i + CHUNK] for i in range(0, len(points), CHUNK)]
    soft = sample_soft(args.soft) if args.soft else []
    named = [(f"chunk-{i:04d}", c) for i, c in enumerate(chunks)]
    named += [(f"soft-{i:04d}", soft[i : i + CHUNK]) for i in range(0, len(soft), CHUNK)]
    if args.action == "run":
        todo = [(name, c) for name, c in named if not (args.out / f"{name}.npz").exists()]
        with ProcessPoolExecutor(args.workers) as pool:
            futures = {name: (c, pool.submit(measure, c, args.hours)) for name, c in todo}
            for name, (c, future) in futures.items():
                np.savez(
                    args.out / f"{name}.npz",
                    **future.result(),
                    points=np.array([[p[k] for k in ("beta", "zeta", "eta", "k_h", "gamma")] for p in c]),
                )
                print(f"{name} done, load {os.getloadavg()[0]:.1f}", flush=True)
        return
    if args.action == "extend":  # another screening mesh against the stored controlled runs
        todo = [(name, c) for name, c in named if f"u{args.cells}" not in np.load(args.out / f"{name}.npz")]
        with ProcessPoolExecutor(args.workers) as pool:
            futures = {name: pool.submit(extend, c, args.out / f"{name}.npz", args.cells) for name, c in todo}
            for name, future in futures.items():
                stored = dict(np.load(args.out / f"{name}.npz"))
                np.savez(args.out / f"{name}.npz", **stored, **future.result())
                print(f"{name} extended, load {os.getloadavg()[0]:.1f}", flush=True)
        return
    report(args.out, args.write)


def extend(chunk: list[dict], path: Path, cells: int) -> dict[str, np.ndarray]:
    """The ``cells`` screening runs of a stored chunk, against its stored controlled velocities."""
    import woundflow as wf
    from woundflow.errors import SolverError
    from woundflow.fitting.screening import MARGIN_REACH, screen_velocities

    stored = np.load(path)
    u_all = stored["u"]
    hours = np.arange(u_all.shape[1], dtype=float)
    du, R, coarse_all = np.full(u_all.shape[:2], np.nan), np.full(u_all.shape[:2], np.nan), np.full(u_all.shape, np.nan)
    for n, p in enumerate(chunk):
        if not np.isfinite(stored["speed"][n, 0]):
            continue
        params = wf.preset("control-fiber", **p)
        X = params.r0 + np.linspace(0.0, MARGIN_REACH, u_all.shape[2])
        try:
            got = list(screen_velocities(params, hours, X, cells))
        except SolverError:
            du[n] = np.inf
            continue
        coarse_all[n] = np.array([g[0] for g in got])
        du[n] = np.abs(u_all[n] - coarse_all[n]).max(axis=1)
        R[n] = np.array([g[1] for g in got]) / params.r0
    return {f"du{cells}": du, f"R{cells}": R, f"u{cells}": coarse_all}


def envelope(du: np.ndarray, R: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The margin table: per hour, R / r0 bin (and position bin, if ``du`` has that axis), the largest
    |du| over the points and over every (earlier hour, larger R) state, inf where no point was in that
    state; and the counts per (hour, R bin)."""
    from woundflow.fitting.screening import N_BINS, R_BIN

    hours = du.shape[1]
    table = np.full((hours, N_BINS, *du.shape[2:]), -np.inf)
    count = np.zeros((hours, N_BINS), int)
    bins = np.clip((R / R_BIN).astype(int), 0, N_BINS - 1)
    for h in range(hours):
        for b in range(N_BINS):
            here = bins[:, h] == b
            count[h, b] = int(here.sum())
            if count[h, b]:
                table[h, b] = du[here, h].max(axis=0)
    table = np.maximum.accumulate(table, axis=0)  # later hours: at least the earlier ones
    table = np.maximum.accumulate(table[:, ::-1], axis=1)[:, ::-1]  # smaller R: at least the larger ones
    table[count == 0] = np.inf
    return table, count


def by_position(du: np.ndarray) -> np.ndarray:
    """|du| at the 69 sampled points (12.5 um apart) -> its maximum per X_BIN-wide position bin."""
    from woundflow.fitting.screening import N_XBINS, X_BIN

    step = 12.5
    index = np.minimum((np.arange(du.shape[-1]) * step / X_BIN).astype(int), N_XBINS - 1)
    return np.stack([du[..., index == b].max(axis=-1) for b in range(N_XBINS)], axis=-1)


def _ceil3(value: float) -> float:
    """``value`` rounded *up* to 3 significant digits (a margin must not shrink in the rounding)."""
    if value <= 0:
        return 0.0
    scale = 10.0 ** (math.floor(math.log10(value)) - 2)
    rounded = float(f"{math.ceil(value / scale * (1 - 1e-12)) * scale:.3g}")
    return rounded if rounded >= value else float(f"{rounded + scale:.3g}")


def report(out: Path, write: Path | None = None) -> None:
    from woundflow.fitting.screening import K_H_EDGES, N_BINS, R_BIN, SCREEN_STAGES, k_h_class

    files = sorted(out.glob("chunk-*.npz")) + sorted(out.glob("soft-*.npz"))
    keys = set.intersection(*(set(np.load(f).files) for f in files))
    data = {key: np.concatenate([np.load(f)[key] for f in files]) for key in keys}
    ok = np.isfinite(data["speed"][:, 0])
    print(
        f"{len(ok)} points measured ({len(files)} files), {int((~ok).sum())} controlled runs failed (left out: a "
        "failed point fails in both searches); closing within the window: "
        f"{int(np.isfinite(data['closure'][ok]).sum())}"
    )
    print(
        "largest |u| (um/h) per hour:", np.array2string(data["speed"][ok].max(axis=0), precision=1, max_line_width=200)
    )
    classes = np.array([k_h_class(k) for k in data["points"][:, 3]])
    tables: dict[int, list[np.ndarray]] = {}
    counts = {}
    for cells in CELLS:
        if f"du{cells}" not in data:
            continue
        tables[cells] = []
        for klass in range(len(K_H_EDGES) + 1):
            here = ok & (classes == klass)
            du, R = data[f"du{cells}"][here], data[f"R{cells}"][here]
            failed = np.isinf(du).any(axis=1)
            du, R = du[~failed], R[~failed]
            counts[klass] = int(len(du))
            table, count = envelope(du, R)
            by_x = envelope(by_position(np.abs(data["u"][here][~failed] - data[f"u{cells}"][here][~failed])), R)[0]
            tables[cells].append(by_x)
            print(f"\n{cells} cells, fiber class {klass} ({len(du)} points, {int(failed.sum())} screening failed):")
            print("  max |du| per hour (any state):", np.array2string(du.max(axis=0), precision=3, max_line_width=200))
            print("  by position (um from r0, bins of 50 um), at R / r0 in [0.1, 0.125), hours 8, 12, 24:")
            for h in (8, 12, 24):
                print(f"  {h:>2} h: " + " ".join(f"{v:6.3g}" for v in by_x[h, 4]))
            print(f"  table (rows: hour; columns: R / r0 bins of {R_BIN} from 0 (closed) to 1), counts in brackets:")
            for h in range(0, table.shape[0], 4):
                print(f"  {h:>2} h: " + " ".join(f"{table[h, b]:6.3g}[{count[h, b]:>3}]" for b in range(0, N_BINS, 2)))
            worst = np.argsort(du.max(axis=1))[-3:][::-1]
            pts = data["points"][here][~failed]
            for w in worst:
                h = int(np.argmax(du[w]))
                print(
                    f"  worst: {np.round(pts[w], 4)} max |du| {du[w].max():.3g} at {h} h (R/r0 {R[w, h]:.2f}), "
                    f"controlled closure {data['closure'][here][~failed][w]:.3g} h"
                )
    if write is not None:  # inf (no sampled run in that state) as null
        import json

        document = {
            "about": "Measured screening margins (benchmarks/screen_margin.py report --write; do not edit): "
            "largest |u_controlled - u_screen| (um/h) by [fiber class][hour][R / r0 bin][X - r0 bin], see "
            "woundflow.fitting.screening.DELTA",
            "points": [counts[k] for k in sorted(counts)],
            "hours": int(data["speed"].shape[1] - 1),
            "k_h_edges": list(K_H_EDGES),
            "tables": {
                str(cells): [
                    [[[None if np.isinf(v) else _ceil3(v) for v in row] for row in hour] for hour in t]
                    for t in per_class
                ]
                for cells, per_class in tables.items()
                if cells in SCREEN_STAGES
            },
        }
        write.write_text(json.dumps(document, separators=(",", ":")) + "\n")
        print(f"wrote {write}")


if __name__ == "__main__":
    main()
