"""The default solver: material coordinate, Newton equilibrium, adaptive Runge-Kutta.

See :mod:`woundflow.solvers.kernel` for the formulation and discretization. This module
supplies the method to the solver contract (:mod:`woundflow.solvers.base`): its options
(:data:`DEFAULTS`), its state and step (:class:`LagrangianStepper`: the mesh, the kernel's
state, :func:`woundflow.solvers.kernel.advance` between output times) and its nodal fields.
"""

from __future__ import annotations

import functools
import math
from typing import Any

import numpy as np
import xarray as xr

from woundflow.errors import ParameterError, SolverError
from woundflow.params import Params
from woundflow.solvers import base
from woundflow.solvers import kernel as _kernel
from woundflow.solvers.backends import check_backend
from woundflow.solvers.base import RawRun, SolverMethod, Stepper, register_method
from woundflow.validation import check_integer, check_number

__all__ = [
    "RawRun",
    "run",
    "simulate_lagrangian",
    "material_mesh",
    "get_kernel",
    "DEFAULTS",
    "Lagrangian",
    "LagrangianStepper",
]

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
    kink_events=True,  # tension-only fibers: end steps at kink crossings (kernel.locate_kink); False steps over them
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
    return _kernel.load_backend(backend)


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
    r: np.ndarray, X: np.ndarray, a: np.ndarray, b: np.ndarray, params: Params, weights: _NodalWeights | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """Elastic stretches at the nodes: f_er = (dr/dX)/g_r, f_eth = (r/X)/g_th.

    Inelastic stretches are recovered from the element midpoints to second order. At
    the front node f_er is the root of sigma_rr(f_er, f_eth) = 0: the traction-free
    condition (`eq:bc`) that the discrete solution satisfies weakly, imposed on the
    recovered field so that the reported front stress is the boundary condition itself
    (sigma_rr = tau / R with a border tension tau). ``weights``: the mesh's precomputed
    coefficients (:class:`_NodalWeights`; the same values, bit for bit, at a tenth of the cost
    for one frame).
    """
    from woundflow.constitutive import stress_tangent, stresses
    from woundflow.fields import derivative_along

    p = params
    front_r: Any
    front_th: Any
    front_traction: Any
    if weights is None or r.ndim != 1:
        f_er = derivative_along(r, X) * np.exp(-_nodal_from_elements(a, X))
        f_eth = r / X * np.exp(-_nodal_from_elements(b, X))
        front_r, front_th = f_er[..., 0].copy(), f_eth[..., 0]
        front_traction = p.border_tension / r[..., 0]
    else:
        f_er = weights.derivative(r) * np.exp(-weights.recover(a))
        f_eth = r / X * np.exp(-weights.recover(b))
        # Python floats: the same IEEE arithmetic as 0-d arrays, without numpy's per-call cost
        front_r, front_th = float(f_er[0]), float(f_eth[0])
        front_traction = p.border_tension / float(r[0])
    if isinstance(front_r, float):  # one frame: the same iteration in Python floats (max, abs: as numpy's)
        for _ in range(50):
            s_rr, _ = stresses(front_r, front_th, p.mu, p.eta, p.k_h, p.tension_only)
            slope = stress_tangent(front_r, front_th, p.mu, p.eta, p.k_h, p.tension_only)[0]
            step = (s_rr - front_traction) / slope
            front_r = max(front_r - step, 0.5 * front_r)
            if abs(step) <= 1e-13 * front_r:
                break
    else:
        for _ in range(50):
            s_rr, _ = stresses(front_r, front_th, p.mu, p.eta, p.k_h, p.tension_only)
            slope = stress_tangent(front_r, front_th, p.mu, p.eta, p.k_h, p.tension_only)[0]
            step = (s_rr - front_traction) / slope
            front_r = np.maximum(front_r - step, 0.5 * front_r)
            if np.all(np.abs(step) <= 1e-13 * front_r):
                break
    f_er[..., 0] = front_r
    return f_er, f_eth


class _NodalWeights:
    """The coefficients of :func:`woundflow.fields.derivative_along` and :func:`_nodal_from_elements`
    on one mesh X, computed once: applied to a frame they give the same values, bit for bit (the
    coefficients are formed first there too)."""

    def __init__(self, X: np.ndarray):
        h0, h1 = X[1:-1] - X[:-2], X[2:] - X[1:-1]
        self.inner = (-h1 / (h0 * (h0 + h1)), (h1 - h0) / (h0 * h1), h0 / (h1 * (h0 + h1)))
        a, b = X[1] - X[0], X[2] - X[1]
        self.first = (-(2 * a + b) / (a * (a + b)), (a + b) / (a * b), a / (b * (a + b)))
        a, b = X[-1] - X[-2], X[-2] - X[-3]
        self.last = ((2 * a + b) / (a * (a + b)), (a + b) / (a * b), a / (b * (a + b)))
        X_mid = 0.5 * (X[1:] + X[:-1])
        self.w = (X[1:-1] - X_mid[:-1]) / (X_mid[1:] - X_mid[:-1])
        self.ends = tuple(
            (node, i, j, X_mid[j] - X_mid[i], X[node] - X_mid[i]) for node, (i, j) in ((0, (0, 1)), (-1, (-1, -2)))
        )
        self.n_nodes = X.shape[0]

    def derivative(self, f: np.ndarray) -> np.ndarray:
        out = np.empty(self.n_nodes)
        c0, c1, c2 = self.inner
        out[1:-1] = c0 * f[:-2] + c1 * f[1:-1] + c2 * f[2:]
        c0, c1, c2 = self.first
        out[0] = c0 * f[0] + c1 * f[1] - c2 * f[2]
        c0, c1, c2 = self.last
        out[-1] = c0 * f[-1] - c1 * f[-2] + c2 * f[-3]
        return out

    def recover(self, values: np.ndarray) -> np.ndarray:
        out = np.empty(self.n_nodes)
        out[1:-1] = values[:-1] + (values[1:] - values[:-1]) * self.w
        for node, i, j, dX, offset in self.ends:
            out[node] = values[i] + (values[j] - values[i]) / dX * offset
        return out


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
        raise SolverError(
            f"no initial equilibrium with border_tension = {p.border_tension:g} mu um "
            f"(Newton's last correction {size:.3g} um)"
        )
    return X, r


class LagrangianStepper(Stepper):
    """State of a Lagrangian run: nodal radii r, inelastic log-stretches y = (a, b), the
    first stage k_first, the nodal velocity v and the kernel's named scalars
    (:data:`woundflow.solvers.kernel.T` ...), advanced by the compiled kernel."""

    def __init__(self, params: Params, options: dict[str, Any]):
        p = self.params = params
        self.opts = options
        self.fns = get_kernel(options["backend"])
        self.tableau = _kernel.TABLEAUS[options["scheme"]]
        self.X = material_mesh(p, options["n_cells"], options["grading"])
        self.n_el = n_el = self.X.shape[0] - 1
        self.y = np.zeros(2 * n_el)
        self.r = self.X.copy()
        a, b = self.y[:n_el], self.y[n_el:]
        self.material = material = (p.mu, p.eta, p.k_h, p.tension_only)
        if p.border_tension > 0.0:
            # The line tension loads the border at once: start from the elastic equilibrium with it.
            self.r, converged, size = self.fns.solve_equilibrium(
                self.r, self.X, a, b, *material, p.border_tension, options["newton_tol"], options["newton_iter"]
            )
            if not converged:
                raise SolverError(
                    f"no initial equilibrium with border_tension = {p.border_tension:g} mu um "
                    f"(Newton's last correction {size:.3g} um)"
                )
        a0, b0 = self.fns.rates(self.r, self.X, a, b, p.gamma, p.beta, p.zeta, *material)
        self.k_first = np.concatenate((a0, b0))
        self.v = self.fns.velocity(self.r, self.X, a, b, a0, b0, *material)
        self.scalars = scalars = np.full(_kernel.N_SCALARS, np.nan)
        scalars[[_kernel.T, _kernel.DT, _kernel.N_STEPS, _kernel.N_REJECTED, _kernel.N_KINK_EVENTS]] = (
            0.0,
            options["dt_initial"],
            0.0,
            0.0,
            0.0,
        )
        areal0, where_X, where_r, _ = self.fns.onset_areal_rate(
            self.r, self.v, self.X, self.y, (p.gamma, p.beta, p.zeta), *material, p.border_tension
        )
        scalars[_kernel.AREAL_MIN] = areal0
        if areal0 < 0:
            scalars[[_kernel.ONSET_TIME, _kernel.ONSET_X, _kernel.ONSET_RADIUS]] = 0.0, where_X, where_r
        self.dt_fixed = options["dt_max"] if options["tol"] <= 0 else 0.0
        self.closed = False
        self._weights: _NodalWeights | None = None
        self._widths: tuple[np.ndarray, np.ndarray] | None = None
        tab = self.tableau
        # the kernel's arguments after t_target, fixed for the run: built once, not at every call
        self._tail = (
            self.X,
            tab.a,
            tab.b,
            tab.e,
            tab.c,
            tab.error_order,
            p.gamma,
            p.beta,
            p.zeta,
            *self.material,
            p.border_tension,
            p.closure_radius_um,
            float(options["tol"]),
            float(self.dt_fixed),
            float(options["dt_max"]),
            float(options["newton_tol"]),
            int(options["newton_iter"]),
            float(options["max_steps"]),
            bool(options["kink_events"]),
        )
        self._state = (self.y, self.r, self.k_first, self.v, self.scalars)

    @property
    def t(self) -> float:
        return float(self.scalars[_kernel.T])

    @property
    def R(self) -> float:
        return float(self.r[0])

    def advance(self, t_target: float) -> bool:
        status = self.fns.advance(*self._state, float(t_target), *self._tail)
        self._check(status)
        return self.closed

    def advance_each(self, targets: list[float]) -> tuple[list[float], list[float], bool, SolverError | None]:
        """:meth:`advance` to the last of ``targets`` in one call of the kernel, with R at the others
        from the steps' cubic Hermite interpolant (R and the front velocity at both ends of the step
        containing each; the steps are not shortened to them: ``kernel.advance_to_each``). For the
        probe times of :func:`base.integrate`.

        Returns:
            The times and front radii reached (the last one at closure if the gap closed), whether
            it closed, and the failure (the :class:`SolverError` :meth:`advance` raises) that
            stopped it, if any.
        """
        times = np.asarray(targets, dtype=float)
        t_out, R_out = np.empty(times.size), np.empty(times.size)
        status, count = self.fns.advance_to_each(*self._state, times, t_out, R_out, *self._tail)
        reached, radii = t_out[:count].tolist(), R_out[:count].tolist()
        try:
            self._check(status)
        except SolverError as error:
            return reached, radii, False, error
        return reached, radii, self.closed, None

    def _check(self, status: int) -> None:
        """Raise the failure of a kernel status; note a closure."""
        if status not in (_kernel.STATUS_OK, _kernel.STATUS_CLOSED):
            message = _kernel.STATUS_MESSAGES[status].format(value=self.scalars[_kernel.FAIL_VALUE])
            raise SolverError(
                f"simulation failed at t = {self.scalars[_kernel.FAIL_TIME]:.4g} h (R = {self.r[0]:.4g} um): "
                f"{message}; parameters: {self.params.as_attrs()}"
            )
        self.closed = status == _kernel.STATUS_CLOSED

    def frame(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        n_el = self.n_el
        if self._weights is None:
            self._weights = _NodalWeights(self.X)
        f_er, f_eth = _nodal_stretches(self.r, self.X, self.y[:n_el], self.y[n_el:], self.params, self._weights)
        return self.r.copy(), self.v.copy(), f_er, f_eth

    def kinematics(self) -> tuple[np.ndarray, np.ndarray]:
        return self.r.copy(), self.v.copy()

    def checked_stretches(self) -> tuple[np.ndarray, np.ndarray]:
        """The elements' elastic stretches (what the kernel's equilibrium uses): a crushed or
        torn element shows there as at its nodes, at a hundredth of :meth:`frame`'s cost."""
        X, r, n_el = self.X, self.r, self.n_el
        if self._widths is None:
            self._widths = (X[1:] - X[:-1], X[1:] + X[:-1])
        f_er = (r[1:] - r[:-1]) / self._widths[0] * np.exp(-self.y[:n_el])
        f_eth = (r[1:] + r[:-1]) / self._widths[1] * np.exp(-self.y[n_el:])
        return f_er, f_eth

    def outcomes(self) -> dict[str, Any]:
        s = self.scalars
        return {
            "closure_time": float(s[_kernel.CLOSURE_TIME]) if self.closed else math.nan,
            "onset_time": float(s[_kernel.ONSET_TIME]),
            "onset_X": float(s[_kernel.ONSET_X]),
            "onset_radius": float(s[_kernel.ONSET_RADIUS]),
            "n_steps": int(s[_kernel.N_STEPS]),
            "n_rejected": int(s[_kernel.N_REJECTED]),
        }


@register_method
class Lagrangian(SolverMethod):
    """The default method: material coordinate, Newton equilibrium, adaptive Runge-Kutta."""

    name = "lagrangian"
    options = DEFAULTS
    #: Options of the controlled mesh (:data:`woundflow.solvers.adaptivity.ADAPTIVE_DEFAULTS`), not with n_cells.
    control_options = ("space_tol", "base_cells", "max_cells")

    def check(self, options: dict[str, Any]) -> dict[str, Any]:
        if options["scheme"] not in _kernel.TABLEAUS:
            raise ParameterError(f"unknown scheme {options['scheme']!r}; choose one of {', '.join(_kernel.TABLEAUS)}")
        check_backend(options["backend"])
        for name in ("dt_max", "dt_initial", "newton_tol"):
            check_number(options[name], name, minimum=0.0, lo_open=True)
        check_number(options["tol"], "tol", maximum=1.0)
        check_number(options["grading"], "grading", minimum=1.0)
        if not isinstance(options["kink_events"], (bool, np.bool_)):
            raise ParameterError(f"kink_events must be True or False, got {options['kink_events']!r}")
        for name, least in (("n_cells", 4), ("newton_iter", 1), ("max_steps", 1)):
            options[name] = check_integer(options[name], name, minimum=least)
        return options

    def start(self, params: Params, t_end: float, options: dict[str, Any]) -> LagrangianStepper:
        return LagrangianStepper(params, options)

    def settings(self, options: dict[str, Any]) -> dict[str, Any]:
        return {
            "scheme": options["scheme"],
            "backend": options["backend"],
            "n_cells": int(options["n_cells"]),
            "grading": float(options["grading"]),
            "tol": float(options["tol"]),
            "adaptive_mesh": int(options.get("adaptive_mesh", 0)),
            "space_tol": float(options.get("space_tol", math.nan)),
        }

    def controlled(
        self, params: Params, t_end: float, targets: np.ndarray, progress: Any, options: dict[str, Any]
    ) -> tuple[RawRun, dict[str, Any]]:
        """A run without ``n_cells``: the mesh is controlled to ``space_tol`` (:mod:`woundflow.solvers.adaptivity`).

        Returns:
            The run on the finest mesh used and the settings it ran with.
        """
        from woundflow.solvers import adaptivity

        space = {k: options[k] for k in options if k in adaptivity.ADAPTIVE_DEFAULTS}
        rest = {k: v for k, v in options.items() if k not in space and k != "n_cells"}
        rest = {**adaptivity.level_stepping(params), **rest}  # the controlled runs' time stepping (its doc)
        opts = base.check_options(self, rest)
        raw = adaptivity.run_controlled(run, params, t_end, targets, progress=progress, **rest, **space)
        opts.update(
            n_cells=raw.X.size - 1,
            grading=rest.get("grading", adaptivity.ADAPTIVE_GRADING),
            adaptive_mesh=1,
            space_tol={**adaptivity.ADAPTIVE_DEFAULTS, **space}["space_tol"],
        )
        return raw, opts


def run(params: Params, t_end: float = 48.0, **options: Any) -> RawRun:
    """Integrate the model and return nodal arrays at the output times (no Dataset).

    :func:`woundflow.solvers.base.run` with ``method="lagrangian"``: ``output_times``
    (default every ``dt_output``; ``[]`` records only the closure frame), ``dt_output``,
    ``progress`` and the numerical settings of :data:`DEFAULTS` (``n_cells``, ``grading``,
    ``tol`` (<= 0 for fixed steps of ``dt_max``), ``scheme`` (``bs3``/``dopri5``), ``backend``...).
    Without ``n_cells`` the mesh is controlled: reruns on refined meshes until the estimated
    relative spatial error of R(t) and of the closure time is below ``space_tol`` (with
    ``base_cells``, ``max_cells``; :mod:`woundflow.solvers.adaptivity`), reported as
    ``spatial_error_estimate``; ``n_cells=N`` is a fixed mesh of N cells (estimate NaN).

    Raises:
        ParameterError: Bad option or output times.
        SolverError: The equilibrium or the time stepping failed, or the spatial error
            estimate stayed above ``space_tol`` up to ``max_cells``; says when and why.
    """
    return base.run("lagrangian", params, t_end, **options)


def simulate_lagrangian(params: Params, t_end: float = 48.0, **options: Any) -> xr.Dataset:
    """Simulate with the Lagrangian solver and return the Dataset of :mod:`woundflow.fields`.

    :func:`woundflow.solvers.base.simulate` with ``method="lagrangian"`` (same options as :func:`run`;
    the first frame is t = 0, with the instantaneous elastic velocity, the last one at closure).
    """
    return base.simulate(params, t_end, method="lagrangian", **options)
