"""The default solver: material coordinate, Newton equilibrium, adaptive Runge-Kutta.

See :mod:`woundflow.solvers.kernel` for the formulation and discretization. This module
builds the mesh, drives the kernel between output times (calling progress trackers),
recovers nodal fields and returns the Dataset of :mod:`woundflow.fields`.
"""

from __future__ import annotations

import functools
import math
import time as _time
from typing import Any, Callable, Sequence

import numpy as np
import xarray as xr

from woundflow.errors import ParameterError, SolverError
from woundflow.fields import build_dataset
from woundflow.params import Params
from woundflow.solvers import RawRun, register_method
from woundflow.solvers import kernel as _kernel

__all__ = ["RawRun", "run", "simulate_lagrangian", "material_mesh", "get_kernel", "DEFAULTS"]

#: Default numerical settings (chosen by the convergence study in benchmarks/).
DEFAULTS: dict[str, Any] = dict(
    n_cells=96,
    grading=16.0,
    tol=1e-6,
    scheme="bs3",
    dt_max=0.5,
    dt_initial=0.01,
    newton_tol=1e-9,
    newton_iter=40,
    max_steps=200_000,
    backend="numba",
)


def material_mesh(params: Params, n_cells: int, grading: float) -> np.ndarray:
    """Nodes of the material coordinate X in [r0, r_out], refined toward the front.

    Element sizes grow geometrically-smoothly: X = r0 + (r_out - r0) (e^{s xi} - 1)/(e^s - 1)
    on a uniform xi grid, with s = ln(grading), so that the largest element is about
    ``grading`` times the smallest. The map is smooth, which keeps the scheme second order.
    """
    if int(n_cells) != n_cells or n_cells < 4:
        raise ParameterError(f"n_cells must be an integer >= 4, got {n_cells!r}")
    if not (grading >= 1.0) or not math.isfinite(grading):
        raise ParameterError(f"grading must be a finite number >= 1, got {grading!r}")
    xi = np.linspace(0.0, 1.0, int(n_cells) + 1)
    s = math.log(grading)
    phi = xi if s == 0.0 else np.expm1(s * xi) / math.expm1(s)
    X = params.r0 + (params.r_out - params.r0) * phi
    X[0], X[-1] = params.r0, params.r_out
    return X


@functools.cache
def get_kernel(backend: str = "numba"):
    """The kernel module for ``backend``: ``"numba"`` (compiled) or ``"numpy"`` (interpreted)."""
    if backend not in ("numba", "numpy"):
        raise ParameterError(f"unknown backend {backend!r}; choose 'numba' or 'numpy'")
    return _kernel.load_backend(backend)


def _check_options(options: dict[str, Any]) -> dict[str, Any]:
    unknown = set(options) - set(DEFAULTS)
    if unknown:
        raise ParameterError(
            f"unknown solver option(s) {', '.join(sorted(unknown))}; known: {', '.join(DEFAULTS)}"
        )
    merged = {**DEFAULTS, **options}
    if merged["scheme"] not in _kernel.TABLEAUS:
        raise ParameterError(f"unknown scheme {merged['scheme']!r}; choose one of {', '.join(_kernel.TABLEAUS)}")
    for name in ("dt_max", "dt_initial", "newton_tol"):
        if not (merged[name] > 0):
            raise ParameterError(f"{name} must be > 0, got {merged[name]!r}")
    return merged


def _nodal_from_elements(values: np.ndarray, X: np.ndarray) -> np.ndarray:
    """Second-order recovery of element-midpoint values at the nodes (linear in X)."""
    X_mid = 0.5 * (X[1:] + X[:-1])
    out = np.empty(values.shape[:-1] + (X.shape[0],))
    out[..., 1:-1] = values[..., :-1] + (values[..., 1:] - values[..., :-1]) * (
        (X[1:-1] - X_mid[:-1]) / (X_mid[1:] - X_mid[:-1])
    )
    for node, (i, j) in ((0, (0, 1)), (-1, (-1, -2))):
        slope = (values[..., j] - values[..., i]) / (X_mid[j] - X_mid[i])
        out[..., node] = values[..., i] + slope * (X[node] - X_mid[i])
    return out


def _nodal_stretches(
    r: np.ndarray, X: np.ndarray, a: np.ndarray, b: np.ndarray, params: Params
) -> tuple[np.ndarray, np.ndarray]:
    """Elastic stretches at the nodes: f_er = (dr/dX)/g_r, f_eth = (r/X)/g_th.

    Inelastic stretches are recovered from the element midpoints to second order. At
    the front node f_er is the root of sigma_rr(f_er, f_eth) = 0: the traction-free
    condition (`eq:bc`) that the discrete solution satisfies weakly, imposed on the
    recovered field so that the reported front stress is the boundary condition itself
    (sigma_rr = tau / R with a border tension tau).
    """
    from woundflow.constitutive import stress_tangent, stresses
    from woundflow.fields import derivative_along

    f_er = derivative_along(r, X) * np.exp(-_nodal_from_elements(a, X))
    f_eth = r / X * np.exp(-_nodal_from_elements(b, X))
    p = params
    front_r, front_th = f_er[..., 0].copy(), f_eth[..., 0]
    front_traction = p.border_tension / r[..., 0]
    for _ in range(50):
        s_rr, _ = stresses(front_r, front_th, p.mu, p.eta, p.k_h, p.tension_only)
        slope = stress_tangent(front_r, front_th, p.mu, p.eta, p.k_h, p.tension_only)[0]
        step = (s_rr - front_traction) / slope
        front_r = np.maximum(front_r - step, 0.5 * front_r)
        if np.all(np.abs(step) <= 1e-13 * front_r):
            break
    f_er[..., 0] = front_r
    return f_er, f_eth


def elastic_equilibrium(params: Params, n_cells: int = 800, grading: float = 16.0) -> tuple[np.ndarray, np.ndarray]:
    """The elastic equilibrium before any growth (G = I): nodes X and radii r(X).

    Only a border tension loads it (sigma_rr(R) = tau / R); without one r = X.

    Raises:
        SolverError: Newton's method did not converge.
    """
    p = params
    fns = get_kernel("numba")
    X = material_mesh(p, n_cells, grading)
    zeros = np.zeros(X.shape[0] - 1)
    r, converged, size = fns.solve_equilibrium(
        X.copy(), X, zeros, zeros, p.mu, p.eta, p.k_h, p.tension_only, p.border_tension, 1e-10, 60
    )
    if not converged:
        raise SolverError(f"no initial equilibrium with border_tension = {p.border_tension:g} mu um "
                          f"(Newton's last correction {size:.3g} um)")
    return X, r


def run(
    params: Params,
    t_end: float = 48.0,
    *,
    output_times: Sequence[float] | np.ndarray | None = None,
    dt_output: float = 0.5,
    progress: Callable[[float, float], None] | None = None,
    **options: Any,
) -> RawRun:
    """Integrate the model and return nodal arrays at the output times (no Dataset).

    Args:
        params: Model parameters.
        t_end: Final time (h) if the gap has not closed before.
        output_times: Times (h) at which to record the fields; default every
            ``dt_output`` from 0 to ``t_end``. Times after closure are dropped and the
            closure time is appended. ``[]`` records nothing (only the scalar outcomes).
        dt_output: Output interval when ``output_times`` is None (h).
        progress: Called as ``progress(t, R)`` after each output interval.
        **options: Numerical settings, see :data:`DEFAULTS` (``n_cells``, ``grading``, ``tol``
            (<= 0 for fixed steps of ``dt_max``), ``scheme`` (``bs3``/``dopri5``), ``backend``...).

    Raises:
        SolverError: The equilibrium or the time stepping failed; says when and why.
    """
    opts = _check_options(options)
    p = params
    if not (t_end > 0) or not math.isfinite(t_end):
        raise ParameterError(f"t_end must be a finite time > 0 h, got {t_end!r}")
    if output_times is None:
        if not (dt_output > 0):
            raise ParameterError(f"dt_output must be > 0 h, got {dt_output!r}")
        n_out = int(math.floor(t_end / dt_output + 1e-9))
        output_times = np.append(np.arange(n_out + 1) * dt_output, t_end if n_out * dt_output < t_end - 1e-9 else [])
    targets = np.unique(np.asarray(output_times, dtype=float))
    if targets.size and (targets[0] < 0 or not np.all(np.isfinite(targets))):
        raise ParameterError("output_times must be finite and >= 0 h")
    targets = targets[targets <= t_end]
    fns = get_kernel(opts["backend"])
    tableau = _kernel.TABLEAUS[opts["scheme"]]
    X = material_mesh(p, opts["n_cells"], opts["grading"])
    n_el = X.shape[0] - 1
    y = np.zeros(2 * n_el)
    r = X.copy()
    material = (p.mu, p.eta, p.k_h, p.tension_only)
    if p.border_tension > 0.0:
        # The line tension loads the border at once: start from the elastic equilibrium with it.
        r, converged, size = fns.solve_equilibrium(
            r, X, y[:n_el], y[n_el:], *material, p.border_tension, opts["newton_tol"], opts["newton_iter"]
        )
        if not converged:
            raise SolverError(f"no initial equilibrium with border_tension = {p.border_tension:g} mu um "
                              f"(Newton's last correction {size:.3g} um)")
    a0, b0 = fns.rates(r, X, y[:n_el], y[n_el:], p.gamma, p.beta, p.zeta, *material)
    k_first = np.concatenate((a0, b0))
    v = fns.velocity(r, X, y[:n_el], y[n_el:], a0, b0, *material)
    scalars = np.full(_kernel.N_SCALARS, np.nan)
    scalars[[0, 1, 7, 8]] = 0.0, opts["dt_initial"], 0.0, 0.0
    areal0, where_X, where_r = fns.areal_minimum(r, v, X)
    scalars[2] = areal0
    if areal0 < 0:
        scalars[3:6] = 0.0, where_X, where_r
    dt_fixed = opts["dt_max"] if opts["tol"] <= 0 else 0.0
    closure_radius = p.closure_radius_um
    records: list[tuple[float, np.ndarray, np.ndarray, np.ndarray]] = []

    def record() -> None:
        records.append((scalars[0], r.copy(), v.copy(), y.copy()))

    if targets.size and targets[0] == 0.0:
        record()
        targets = targets[1:]
    closed = False
    for t_target in list(targets) + ([t_end] if not targets.size or targets[-1] < t_end else []):
        status = fns.advance(
            y, r, k_first, v, scalars, float(t_target), X, tableau.a, tableau.b, tableau.e, tableau.c,
            tableau.error_order, p.gamma, p.beta, p.zeta, *material, p.border_tension, closure_radius,
            float(opts["tol"]), float(dt_fixed), float(opts["dt_max"]), float(opts["newton_tol"]),
            int(opts["newton_iter"]), float(opts["max_steps"]),
        )
        if status not in (_kernel.STATUS_OK, _kernel.STATUS_CLOSED):
            message = _kernel.STATUS_MESSAGES[status].format(value=scalars[10])
            raise SolverError(
                f"simulation failed at t = {scalars[9]:.4g} h (R = {r[0]:.4g} um): {message}; "
                f"parameters: {p.as_attrs()}"
            )
        closed = status == _kernel.STATUS_CLOSED
        if closed or t_target in targets:
            if targets.size or closed:
                record()
        if progress is not None:
            progress(float(scalars[0]), float(r[0]))
        if closed:
            break
    if records:
        t_out = np.array([rec[0] for rec in records])
        r_out = np.array([rec[1] for rec in records])
        v_out = np.array([rec[2] for rec in records])
        y_out = np.array([rec[3] for rec in records])
        f_er, f_eth = _nodal_stretches(r_out, X, y_out[:, :n_el], y_out[:, n_el:], p)
    else:
        t_out = np.zeros(0)
        r_out = v_out = f_er = f_eth = np.zeros((0, X.shape[0]))
    return RawRun(
        time=t_out, X=X, r=r_out, v=v_out, f_er=f_er, f_eth=f_eth,
        closure_time=float(scalars[6]) if closed else math.nan,
        onset_time=float(scalars[3]), onset_X=float(scalars[4]), onset_radius=float(scalars[5]),
        n_steps=int(scalars[7]), n_rejected=int(scalars[8]),
    )


@register_method("lagrangian")
def simulate_lagrangian(
    params: Params,
    t_end: float = 48.0,
    *,
    output_times: Sequence[float] | np.ndarray | None = None,
    dt_output: float = 0.5,
    progress: bool | Callable[[float, float], None] = False,
    **options: Any,
) -> xr.Dataset:
    """Simulate with the Lagrangian solver and return the Dataset of :mod:`woundflow.fields`.

    Args:
        params: Model parameters.
        t_end: Final time (h) if the gap has not closed before.
        output_times: Output times (h); default every ``dt_output`` (the first is t = 0,
            with the instantaneous elastic velocity). The last frame is at closure.
        dt_output: Output interval (h) when ``output_times`` is None.
        progress: True for a progress bar on stderr, or a callable ``f(t, R)``.
        **options: Numerical settings, see :data:`DEFAULTS`.
    """
    opts = _check_options(options)
    wall = _time.perf_counter()
    tracker: Callable[[float, float], None] | None
    bar = None
    if progress is True:
        from tqdm.auto import tqdm

        bar = tqdm(
            total=float(t_end), unit="h", desc="simulate", disable=None, mininterval=0.2,
            bar_format="{l_bar}{bar}| {n:.1f}/{total:.1f} h [{elapsed}<{remaining}]",
        )

        def tracker(t: float, R: float) -> None:
            bar.update(min(t, float(t_end)) - bar.n)
            bar.set_postfix_str(f"R={R:.0f} um", refresh=False)

    else:
        tracker = progress or None
    try:
        raw = run(params, t_end, output_times=output_times, dt_output=dt_output, progress=tracker, **opts)
    finally:
        if bar is not None:
            bar.close()
    attrs = {
        "solver": "lagrangian",
        "scheme": opts["scheme"],
        "backend": opts["backend"],
        "n_cells": int(opts["n_cells"]),
        "grading": float(opts["grading"]),
        "tol": float(opts["tol"]),
        "t_end": float(t_end),
        "closure_time": raw.closure_time,
        "onset_time": raw.onset_time,
        "onset_X": raw.onset_X,
        "onset_radius": raw.onset_radius,
        "n_steps": raw.n_steps,
        "n_rejected": raw.n_rejected,
        "wall_time_s": _time.perf_counter() - wall,
    }
    return build_dataset(raw.time, raw.X, raw.r, raw.v, raw.f_er, raw.f_eth, params, attrs)
