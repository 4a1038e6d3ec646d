"""Compiled screening run of :mod:`woundflow.fitting.screening`: one loop from t = 0 to the pruning decision.

:class:`woundflow.fitting.screening.ScreenBound` screens a grid point by stepping the Lagrangian
kernel from data time to data time on a coarse fixed mesh and adding up the weighted residuals and
the margin. Driven from Python, most of a screening run's time is the driver (building the stepper,
calling the kernel once per data time, sampling the velocities), not the kernel's steps: most runs
are pruned after one to three data times. :func:`screen_run` is that driver in one compiled call:
the same initial state as :class:`~woundflow.solvers.lagrangian.LagrangianStepper` (kept in step with
its constructor; no border
tension: the measured margin covers none), the same :func:`woundflow.solvers.kernel.advance` calls
to the same data times (so the same steps and velocities, bit for bit), the same spline weights,
and the running bound ||r'_J|| - M_J of the module doc of :mod:`~woundflow.fitting.screening`.

Written once for two backends like the solver kernels (:mod:`woundflow.solvers.backends`): imported
normally it runs interpreted over the NumPy kernel; :func:`load_backend` compiles it with numba over
the compiled kernel.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from woundflow.solvers import backends
from woundflow.solvers import kernel as _kernel_source

__all__ = ["SCREEN_OK", "SCREEN_FAILED", "screen_run", "screen_points", "load_backend"]

#: Status of :func:`screen_run`: the bound is valid (possibly -inf), or the screening run failed (no bound).
SCREEN_OK, SCREEN_FAILED = 0, 1

_jit: Callable = backends.jit_decorator(globals())
if backends.is_compiled(globals()):
    _kernel = backends.load_backend(_kernel_source.__name__, "numba")
else:
    _kernel = _kernel_source
_advance = _kernel.advance
_rates = _kernel.rates
_velocity = _kernel.velocity
_areal_minimum = _kernel.areal_minimum
_T, _DT, _N_STEPS, _N_REJECTED, _AREAL_MIN = (
    _kernel.T,
    _kernel.DT,
    _kernel.N_STEPS,
    _kernel.N_REJECTED,
    _kernel.AREAL_MIN,
)
_N_KINK_EVENTS = _kernel.N_KINK_EVENTS
_N_SCALARS = _kernel.N_SCALARS
_OK, _CLOSED = _kernel.STATUS_OK, _kernel.STATUS_CLOSED


@_jit
def screen_run(
    X, W, times, limit, velocity, layer, scale, offsets, deltas, safety, r0, r_bin, prune_above,
    gamma, beta, zeta, mu, eta, k_h, tension_only, closure_radius,
    A, B, E, C, error_order, tol, dt_initial, dt_max, newton_tol, newton_iter, max_steps,
):  # fmt: skip
    """Screen one point: (bound, data times used, sum of squared weighted residuals, status).

    Args:
        X: Nodes of the screening mesh.
        W: Spline weights (layers x nodes) of the layers' model points.
        times: The data times; ``limit``: use at most the first ``limit`` of them.
        velocity, layer, scale: The observations, flat in data order: observed inward velocity,
            layer index (row of ``W``) and weight.
        offsets: Observations of data time k are ``offsets[k]:offsets[k + 1]``.
        deltas: Per observation and R / r0 bin, delta w (before the safety factor; inf: not measured).
        safety: The safety factor S (0: no margin).
        r0, r_bin: Initial radius and width of the R / r0 bins.
        prune_above: Stop once the bound is > this.
        gamma ... tension_only: The material parameters; closure_radius: the closure radius (um).
        A ... max_steps: The Runge-Kutta tableau and the solver options, as
            :func:`woundflow.solvers.kernel.advance` takes them.

    The bound is sqrt(sum_i max(0, |r'_i| - S delta_i w_i)^2) over the observations passed (an
    observation without a measured margin adds nothing).
    """
    n_el = X.shape[0] - 1
    n_bins = deltas.shape[1]
    y = np.zeros(2 * n_el)
    r = X.copy()
    a0, b0 = _rates(r, X, y[:n_el], y[n_el:], gamma, beta, zeta, mu, eta, k_h, tension_only)
    k_first = np.concatenate((a0, b0))
    v = _velocity(r, X, y[:n_el], y[n_el:], a0, b0, mu, eta, k_h, tension_only)
    scalars = np.full(_N_SCALARS, np.nan)
    scalars[_T] = 0.0
    scalars[_DT] = dt_initial
    scalars[_N_STEPS] = 0.0
    scalars[_N_REJECTED] = 0.0
    scalars[_N_KINK_EVENTS] = 0.0
    scalars[_AREAL_MIN] = _areal_minimum(r, v, X)[0]
    dt_fixed = dt_max if tol <= 0.0 else 0.0
    closed = False
    sum_sq = 0.0
    sum_bound = 0.0
    bound = 0.0
    used = 0
    inward = np.zeros(W.shape[0])
    for k in range(min(limit, times.shape[0])):
        t = times[k]
        if not closed and t > scalars[_T]:
            status = _advance(
                y, r, k_first, v, scalars, t, X, A, B, E, C, error_order, gamma, beta, zeta, mu, eta, k_h,
                tension_only, 0.0, closure_radius, tol, dt_fixed, dt_max, newton_tol, newton_iter, max_steps,
            )  # fmt: skip
            if status != _OK and status != _CLOSED:
                return -np.inf, k, sum_sq, SCREEN_FAILED
            closed = status == _CLOSED
            if not np.all(np.isfinite(r)) or not np.all(r[1:] - r[:-1] > 0.0):
                return -np.inf, k, sum_sq, SCREEN_FAILED
        if closed and t > scalars[_T]:
            inward[:] = 0.0
            R = 0.0
        else:
            for j in range(W.shape[0]):
                total = 0.0
                for node in range(W.shape[1]):
                    total += W[j, node] * v[node]
                inward[j] = -total
            R = r[0]
        column = min(n_bins - 1, max(0, int(R / r0 / r_bin)))
        for i in range(offsets[k], offsets[k + 1]):
            residual = (velocity[i] - inward[layer[i]]) * scale[i]
            sum_sq += residual * residual
            excess = abs(residual) - (safety * deltas[i, column] if safety != 0.0 else 0.0)
            if excess > 0.0:
                sum_bound += excess * excess
        used = k + 1
        bound = math.sqrt(sum_bound)
        if bound > prune_above:
            break
    return bound, used, sum_sq, SCREEN_OK


@_jit
def screen_points(
    X, W, times, limit, velocity, layer, scale, offsets, deltas, safety, r0, r_bin, prune_above,
    gamma, beta, zeta, mu, eta, k_h, tension_only, closure_radius,
    A, B, E, C, error_order, tol, dt_initial, dt_max, newton_tol, newton_iter, max_steps,
    bounds, used, squares, status,
):  # fmt: skip
    """:func:`screen_run` for many points of one screening mesh and fiber class, in one call.

    ``gamma``, ``beta``, ``zeta``, ``eta`` and ``k_h`` are arrays (one entry per point); the other
    arguments are :func:`screen_run`'s. Writes point j's (bound, data times used, sum of squares,
    status) to ``bounds[j]``, ``used[j]``, ``squares[j]``, ``status[j]``: the same numbers as
    :func:`screen_run` called for that point alone, without a Python call per point.
    """
    for j in range(gamma.shape[0]):
        bounds[j], used[j], squares[j], status[j] = screen_run(
            X, W, times, limit, velocity, layer, scale, offsets, deltas, safety, r0, r_bin, prune_above,
            gamma[j], beta[j], zeta[j], mu, eta[j], k_h[j], tension_only, closure_radius,
            A, B, E, C, error_order, tol, dt_initial, dt_max, newton_tol, newton_iter, max_steps,
        )  # fmt: skip


def load_backend(name: str = "numba"):
    """This module for backend ``name`` (``"numba"``: compiled, over the compiled solver kernel)."""
    return backends.load_backend(__name__, name)
