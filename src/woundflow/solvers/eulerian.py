"""The paper's fixed-domain Eulerian scheme (appendix `append:numerical`), a second method.

The moving annulus R(t) < r < r_out is mapped to the unit interval by
r~ = (r - R(t)) / (R_out - R(t)) (`append:numerical`). On the fixed r~ grid the
elastic stretches are advected with the relative velocity
v~ = (v - (1 - r~) dR/dt) / DeltaR and change by the elastic strain rates of
`eq:radial_system`; the front is material (v~ = 0 at r~ = 0 and at r~ = 1).

Velocity. As in the paper, the velocity is not an unknown of its own but follows from
the *time derivative* of the mechanical equilibrium. The equilibrium is discretized in
flux form, d(r sigma_rr)/dr = sigma_thth, on a staggered grid: stretches at cell
centres, velocity at nodes. Differentiating the *discrete* residuals exactly in time
(through the stretch equations, the grid motion and the front speed) gives a linear
system for the nodal velocity that is tridiagonal plus one column (dR/dt = v(R)),
solved each stage by a bordered banded solve. This is the semi-implicit step of the
paper: explicit in the stretches, implicit (linear two-point boundary-value problem)
in the velocity.

Drift control. Because the discrete constraint is differentiated exactly, its residual
E only drifts by the time-integration error. Baumgarte stabilization replaces
dE/dt = 0 by dE/dt = -lambda E (``drift_rate`` lambda, default 0.5/dt), so any residual
decays instead of accumulating; :func:`equilibrium_residual` measures it and the
Dataset reports its maximum (``max_equilibrium_residual``, relative to the stress
scale).

Material points. The reference map y(r~, t) (appendix `Sec.Fitting`,
dy/dt = -v dy/dr) is advected with the same scheme; at each output time the fields are
interpolated to the current positions r = y^{-1}(X) of the fixed material points X
(the initial node radii), so the Dataset has the layout of
:func:`woundflow.fields.build_dataset`.

Grid. The r~ nodes are refined toward the front by a smooth exponential map (largest /
smallest cell = ``grading``), where the gradients steepen as R(t) shrinks.

Time stepping is classical fourth-order Runge-Kutta with a fixed step ``dt`` (shortened
to land on output times and on the closure time); the spatial scheme is second order.
Measured orders, the error-versus-cost comparison with the Lagrangian default and the
agreement of both methods: ``docs/verification.md``.

Backends. The step is written once, in loops, in :mod:`woundflow.solvers.eulerian_kernel`;
``backend="numba"`` (default) runs it compiled, ``backend="numpy"`` interpreted (a slow
reference), the mechanism of :mod:`woundflow.solvers.backends` that the Lagrangian kernel
uses too; they agree to round-off (tests/test_eulerian.py).
"""

from __future__ import annotations

import math
from typing import Any, NamedTuple

import numpy as np
import xarray as xr
from scipy.linalg import solve_banded

from woundflow import constitutive
from woundflow.errors import ParameterError, SolverError
from woundflow.fields import derivative_along
from woundflow.params import Params
from woundflow.solvers import base, eulerian_kernel
from woundflow.solvers.backends import check_backend
from woundflow.solvers.base import RawRun, SolverMethod, Stepper, crossing_fraction, register_method

__all__ = [
    "simulate_eulerian",
    "run_eulerian",
    "Eulerian",
    "EulerianStepper",
    "EulerianRun",
    "EulerianState",
    "equilibrium_residual",
    "velocity_field",
    "initial_state",
]

#: Default number of grid nodes in r~ (cells = n_points - 1).
DEFAULT_N_POINTS = 201
#: Default time step (h).
DEFAULT_DT = 0.2
#: Default ratio of the largest to the smallest cell (refinement toward the front).
DEFAULT_GRADING = 64.0
#: Largest equilibrium residual (relative to mu + eta) tolerated before the run is
#: declared failed; with the drift control it stays below 1e-6 in every verified run.
MAX_EQUILIBRIUM_RESIDUAL = 1e-4

#: Equilibrium residual (relative to mu + eta) of the initial state under a border tension.
INITIAL_TOL = 1e-12

#: Distance |I_k - 1| from the tension-only law's kink at which a crossing counts as located.
KINK_TOL = 1e-11

#: Distance (in r~) of the located kink from a node at which its crossing of the node counts as located
#: (~3e-5 of a cell at the kink; the rates are continuous there, only their slope jumps: 1e-12 instead
#: changes the time test's differences by < 1e-9 um and costs ~1500 more RK4 trials a run).
HOLDER_TOL = 1e-7

#: The compiled kernel, for the interpolation of the sampling and the state check (both backends).
_KERNEL = eulerian_kernel.load_backend("numba")


class EulerianState(NamedTuple):
    """State of the scheme: front radius and cell-centred fields on the r~ grid."""

    R: float
    f_er: np.ndarray
    f_eth: np.ndarray
    y: np.ndarray


class Rates(NamedTuple):
    """Time derivatives of a state and what they are solved with (:func:`.eulerian_kernel.rhs`)."""

    dR_dt: float  # front speed (um/h)
    df_er: np.ndarray  # stretch rates at the cell centres (1/h)
    df_eth: np.ndarray
    dy: np.ndarray  # rate of the reference map (um/h)
    v: np.ndarray  # velocity at the nodes (um/h)
    residual: np.ndarray  # discrete equilibrium residual E (units of mu)


class _Grid(NamedTuple):
    s: np.ndarray  # nodes in r~, (N + 1,)
    sc: np.ndarray  # cell centres, (N,)
    hs: np.ndarray  # cell widths, (N,)
    w0: float  # extrapolation weights of sigma_rr to r~ = 0 from cells 0 and 1
    w1: float


#: The Eulerian fast path returns the shared raw-run record (``max_equilibrium_residual`` set).
EulerianRun = RawRun


def _make_grid(n_points: int, grading: float = 1.0) -> _Grid:
    """Nodes r~ = (e^{c xi} - 1)/(e^c - 1) on a uniform xi grid, c = ln(grading).

    The largest cell (at r~ = 1) is about ``grading`` times the smallest (at the
    front), where the gradients steepen as R(t) shrinks. The map is smooth, so the
    scheme stays second order.
    """
    xi = np.linspace(0.0, 1.0, n_points)
    c = math.log(grading)
    s = xi if c == 0.0 else np.expm1(c * xi) / math.expm1(c)
    s[0], s[-1] = 0.0, 1.0
    sc = 0.5 * (s[1:] + s[:-1])
    hs = np.diff(s)
    d = (sc[0] - s[0]) / (sc[1] - sc[0])
    return _Grid(s, sc, hs, 1.0 + d, -d)


def initial_state(params: Params, n_points: int = DEFAULT_N_POINTS, grading: float = DEFAULT_GRADING) -> EulerianState:
    """Initial state: no growth yet (G = I), elastic equilibrium (`eq:bc`).

    Without a border tension this is the stress-free f_e = 1, R = r0, y = initial radius.
    A border tension tau loads the border at once (sigma_rr(R) = tau / R): the elastic
    equilibrium r(X) is then solved on a fine material mesh (the Lagrangian kernel's
    Newton solve) and sampled at the cell centres (f_er = dr/dX, f_eth = r/X, y = X), and
    projected onto this grid's discrete equilibrium (:func:`project_equilibrium`). Sampled
    only, it is off that equilibrium by ~2e-7 of mu + eta, which the drift control relaxes at
    its rate 0.5 / dt: a path that depends on dt and set a floor of ~1e-6 um under the time
    differences of R (benchmarks/convergence_regularized.py --kink).
    """
    grid = _make_grid(n_points, grading)
    n = grid.sc.size
    y = params.r0 + grid.sc * (params.r_out - params.r0)
    if params.border_tension == 0.0:
        return EulerianState(float(params.r0), np.ones(n), np.ones(n), y)
    from woundflow.solvers.lagrangian import elastic_equilibrium

    X, r = elastic_equilibrium(params, n_cells=max(8 * n, 800))
    R = float(r[0])
    rho = R + grid.sc * (params.r_out - R)
    X_at = _lagrange4(r, X, rho)
    slope = _lagrange4(X, derivative_along(r, X), X_at)
    return project_equilibrium(params, grid, EulerianState(R, slope, rho / X_at, X_at), tol=INITIAL_TOL, max_iter=30)


def equilibrium_residual(
    params: Params,
    state: EulerianState,
    grading: float | None = DEFAULT_GRADING,
    grid: _Grid | None = None,
    eta_cells: np.ndarray | None = None,
) -> np.ndarray:
    """Discrete equilibrium residuals of a state (units of mu).

    Entry 0 is sigma_rr extrapolated to the front minus tau / R (`eq:bc`, must be 0); entries
    1..N-1 are d(r sigma_rr)/dr - sigma_thth at the interior nodes (flux form of the
    equilibrium line of `eq:radial_system`); with tension-only fibers the row whose cells straddle the
    kink takes the hoop mean over its two parts (:func:`.eulerian_kernel.kink_hoop_rows`).

    Args:
        params: Model parameters.
        state: A state of the scheme.
        grading: Grid grading the state was made with (ignored when ``grid`` is given).
        grid: The grid itself, if at hand.
        eta_cells: With tension-only fibers, the sides of the kink to take the law on (per-cell fiber
            modulus, :func:`.eulerian_kernel.fiber_moduli`; default: the state's own).
    """
    if grid is None:
        grid = _make_grid(state.f_er.size + 1, DEFAULT_GRADING if grading is None else grading)
    p = params
    rho = state.R + grid.sc * (p.r_out - state.R)
    if p.tension_only and p.eta > 0.0 and eta_cells is not None:
        a, b = constitutive.stresses(state.f_er, state.f_eth, p.mu, eta_cells, p.k_h, False)
    else:
        a, b = constitutive.stresses(state.f_er, state.f_eth, p.mu, p.eta, p.k_h, p.tension_only)
    res = _KERNEL.residual(float(state.R), a, b, rho, grid.w0, grid.w1, p.border_tension)
    if p.tension_only and p.eta > 0.0:
        if eta_cells is None:
            eta_cells = _KERNEL.fiber_moduli(state.f_er, state.f_eth, p.eta, p.k_h)
        kinks = _KERNEL.kink_roots(state.f_er, state.f_eth, grid.sc, grid.hs, p.k_h, eta_cells)
        _KERNEL.kink_hoop_rows(grid.sc, kinks, b, res, eta_cells)
    return res


def _rhs(
    p: Params,
    grid: _Grid,
    R: float,
    f_er: np.ndarray,
    f_eth: np.ndarray,
    y: np.ndarray,
    lam: float,
    forcing: np.ndarray | None = None,
    backend: str = "numba",
) -> tuple[float, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Time derivatives on the fixed grid and the nodal velocity (:func:`.eulerian_kernel.rhs`).

    The velocity makes the discrete residual E evolve as dE/dt = ``forcing``; by default
    forcing = -lam E of this very state.

    Returns:
        (dR/dt, df_er/dt, df_eth/dt, dy/dt, v at the nodes, equilibrium residual).

    Raises:
        SolverError: The front left the domain (R >= r_out).
    """
    if not p.r_out - R > 0:
        raise SolverError(f"front radius R = {R:g} um left the domain (r_out = {p.r_out:g} um)")
    use_forcing = forcing is not None
    forcing = np.zeros(grid.sc.size) if forcing is None else np.asarray(forcing, dtype=float)
    kernel = eulerian_kernel.load_backend(backend)
    args = _kernel_args(p, grid, lam)
    return kernel.rhs(float(R), f_er, f_eth, y, *args, forcing, use_forcing)


def _kernel_args(p: Params, grid: _Grid, lam: float) -> tuple:
    """The grid and parameter arguments of :func:`.eulerian_kernel.rhs` and ``rk4``, in their order."""
    return (
        grid.sc,
        grid.hs,
        grid.w0,
        grid.w1,
        p.r_out,
        p.mu,
        p.eta,
        p.k_h,
        p.tension_only,
        p.border_tension,
        p.beta,
        p.zeta,
        p.gamma,
        lam,
    )


def project_equilibrium(
    params: Params,
    grid: _Grid,
    state: EulerianState,
    tol: float = 1e-10,
    max_iter: int = 20,
    eta_cells: np.ndarray | None = None,
) -> EulerianState:
    """Newton projection of a state onto the discrete equilibrium E = 0 (f_er corrected, f_eth kept).

    The scheme keeps E = 0 by differentiating it in time; that is exact only where the
    stress is smooth in the stretches. The tension-only fiber law has a kink at I_k = 1: a
    step over which a cell crossed it would leave a residual of order dt times the jump of
    the tangent (amplified by r / h of the flux form). The stepper ends steps at crossings
    (:meth:`EulerianStepper._kink_step`), and such runs still restore E = 0 after each step
    (then a correction of ~1e-10 of mu + eta); it also projects the initial state under a
    border tension. Row 0 couples cells 0 and 1, row i cells i - 1 and i: the Jacobian
    in f_er is banded (one upper entry; with tension-only fibers the kink rows' gradient widens
    it). ``eta_cells``: the sides of the kink to hold (the step's start, for a state at a
    crossing: E then stays smooth in the step length, which the event search needs), else the
    state's own.
    """
    p = params
    rho = state.R + grid.sc * (p.r_out - state.R)
    f_er = state.f_er.copy()
    drho = rho[1:] - rho[:-1]
    kink_aware = p.tension_only and p.eta > 0.0
    for _ in range(max_iter):
        res = equilibrium_residual(p, state._replace(f_er=f_er), grading=None, grid=grid, eta_cells=eta_cells)
        if np.max(np.abs(res)) <= tol * (p.mu + p.eta):
            break
        if kink_aware and eta_cells is not None:
            a11, _, a21, _ = constitutive.stress_tangent(f_er, state.f_eth, p.mu, eta_cells, p.k_h, False)
        else:
            a11, _, a21, _ = constitutive.stress_tangent(f_er, state.f_eth, p.mu, p.eta, p.k_h, p.tension_only)
        w = eulerian_kernel.KINK_WINDOW if kink_aware else 1
        ab = np.zeros((2 * w + 1, f_er.size))
        ab[w, 0] = grid.w0 * a11[0]
        ab[w - 1, 1] = grid.w1 * a11[1]
        ab[w, 1:] = rho[1:] * a11[1:] / drho - 0.5 * a21[1:]
        ab[w + 1, :-1] = -rho[:-1] * a11[:-1] / drho - 0.5 * a21[:-1]
        if kink_aware:
            _kink_jacobian(p, grid, f_er, state.f_eth, ab, w, eta_cells)
        f_er = f_er - solve_banded((w, w), ab, res)
    return state._replace(f_er=f_er)


def _kink_jacobian(
    p: Params,
    grid: _Grid,
    f_er: np.ndarray,
    f_eth: np.ndarray,
    ab: np.ndarray,
    w: int,
    eta_cells: np.ndarray | None = None,
) -> None:
    """Add the kink rows' dependence (:func:`.eulerian_kernel.kink_row_gradients`) to the banded
    Jacobian ``ab`` (``w`` bands each side) of :func:`project_equilibrium`, in place."""
    if eta_cells is None:
        eta_cells = _KERNEL.fiber_moduli(f_er, f_eth, p.eta, p.k_h)
    _, b = constitutive.stresses(f_er, f_eth, p.mu, eta_cells, p.k_h, False)
    kinks = _KERNEL.kink_roots(f_er, f_eth, grid.sc, grid.hs, p.k_h, eta_cells)
    wm = _KERNEL.kink_hoop_rows(grid.sc, kinks, b, np.zeros(f_er.size), eta_cells)
    rows, first, g_er, _ = _KERNEL.kink_row_gradients(f_er, f_eth, grid.sc, grid.hs, p.mu, eta_cells, p.k_h, wm)
    for i, lo, g in zip(rows, first, g_er, strict=True):
        for c in range(g.size):
            j = int(lo) + c
            if j < f_er.size and abs(int(i) - j) <= w:
                ab[w + int(i) - j, j] += g[c]


def velocity_field(
    params: Params, state: EulerianState, drift_rate: float = 0.0, grading: float = DEFAULT_GRADING
) -> tuple[np.ndarray, np.ndarray]:
    """Nodal radii and velocity of a state, from the differentiated equilibrium.

    Args:
        params: Model parameters.
        state: A state of the scheme (see :func:`initial_state`).
        drift_rate: Baumgarte rate lambda (1/h) of the constraint correction.
        grading: Grid grading the state was made with.

    Returns:
        (r at the nodes, v at the nodes), um and um/h.
    """
    grid = _make_grid(state.f_er.size + 1, grading)
    *_, v, _ = _rhs(params, grid, state.R, state.f_er, state.f_eth, state.y, drift_rate)
    return state.R + grid.s * (params.r_out - state.R), v


def _rk4_step(
    p: Params, grid: _Grid, state: EulerianState, dt: float, lam: float, k1=None, backend: str = "numba"
) -> EulerianState:
    """One RK4 step of the scheme (:func:`.eulerian_kernel.rk4`) from ``state``; ``k1``: its rates, if at hand."""
    if k1 is None:
        k1 = _rhs(p, grid, state.R, state.f_er, state.f_eth, state.y, lam, backend=backend)
    kernel = eulerian_kernel.load_backend(backend)
    args = _kernel_args(p, grid, lam)
    return _checked(EulerianState(*kernel.rk4(float(state.R), state.f_er, state.f_eth, state.y, float(dt), *args, k1)))


def _checked(new: EulerianState) -> EulerianState:
    if _KERNEL.valid(float(new.R), new.f_er, new.f_eth):
        return new
    if not (np.isfinite(new.R) and np.all(np.isfinite(new.f_er)) and np.all(np.isfinite(new.f_eth))):
        raise SolverError("non-finite stretches or velocity; reduce dt or increase n_points")
    raise SolverError("a stretch became non-positive; reduce dt")


def _lagrange4(x: np.ndarray, values: np.ndarray, xq: np.ndarray) -> np.ndarray:
    """Local cubic (4-point Lagrange) interpolation on nonuniform nodes, O(h^4).

    ``values`` (n,) or (m, n) has the nodes on its last axis; queries outside
    [x[0], x[-1]] use the end stencils (extrapolation).
    """
    vals = np.asarray(values, dtype=float)
    out = _KERNEL.lagrange4(
        np.ascontiguousarray(x, dtype=float),
        np.ascontiguousarray(np.atleast_2d(vals)),
        np.atleast_1d(np.asarray(xq, float)),
    )
    return out[0] if vals.ndim == 1 else out


def _extend(values_cells: np.ndarray, grid: _Grid, left: Any = None, right: Any = None):
    """Cell values plus values at r~ = 0 and 1 (given, or cubic extrapolation)."""
    sc = grid.sc
    if left is None:
        left = _lagrange4(sc[:4], values_cells[..., :4], np.array([0.0]))[..., 0]
    if right is None:
        right = _lagrange4(sc[-4:], values_cells[..., -4:], np.array([1.0]))[..., 0]
    lead = values_cells.shape[:-1]
    s_ext = np.concatenate(([0.0], sc, [1.0]))
    v_ext = np.concatenate(
        (np.broadcast_to(left, lead)[..., None], values_cells, np.broadcast_to(right, lead)[..., None]), axis=-1
    )
    return s_ext, v_ext


def _kink_cuts(p: Params, grid: _Grid, state: EulerianState) -> np.ndarray:
    """The tension-only kink's positions in r~ (increasing; none for the paper's law or eta = 0).

    The root of I_k - 1 between every two neighbouring cell centres on different sides
    (:func:`.eulerian_kernel.kink_pair_roots`, the kernel's located kink), kept between the two
    centres, so that each centre lies on its own side of it.
    """
    if not (p.tension_only and p.eta > 0.0):
        return np.zeros(0)
    g = constitutive.fiber_invariant(state.f_er, state.f_eth, p.k_h) - 1.0
    on = g > 0.0
    pairs = np.flatnonzero(on[:-1] != on[1:])
    if pairs.size == 0:
        return np.zeros(0)
    roots = _KERNEL.kink_pair_roots(g, grid.sc, on)[pairs]
    return np.clip(roots, grid.sc[pairs], grid.sc[pairs + 1])


def _lagrange4_sides(x: np.ndarray, values: np.ndarray, xq: np.ndarray, cuts: np.ndarray) -> np.ndarray:
    """:func:`_lagrange4`, each query's stencil on its side of ``cuts`` (:func:`.eulerian_kernel.lagrange4_sides`)."""
    vals = np.asarray(values, dtype=float)
    out = _KERNEL.lagrange4_sides(
        np.ascontiguousarray(x, dtype=float),
        np.ascontiguousarray(np.atleast_2d(vals)),
        np.atleast_1d(np.asarray(xq, float)),
        np.ascontiguousarray(cuts, dtype=float),
    )
    return out[0] if vals.ndim == 1 else out


def _sample(p: Params, grid: _Grid, state: EulerianState, v: np.ndarray, X: np.ndarray):
    """Fields at the material points X (initial radii) via the inverse reference map.

    With tension-only fibers (eta > 0) the fields' slope jumps at the kink I_k = 1: there the reference
    map, the nodal v and the cell-centred stretches are interpolated with stencils on each query's side
    of the located kink (:func:`_kink_cuts`, :func:`_lagrange4_sides`), second order across it
    (docs/verification.md section 2.1); a stencil across it is first order there.
    """
    cuts = _kink_cuts(p, grid, state)
    s_ext, y_ext = _extend(state.y, grid, p.r0, p.r_out)
    if np.any(np.diff(y_ext) <= 0):
        raise SolverError("the reference map y(r) lost monotonicity; reduce dt or increase n_points")
    if cuts.size == 0:
        s_at = _lagrange4(y_ext, s_ext, X)
    else:
        s_at = _lagrange4_sides(y_ext, s_ext, X, _lagrange4_sides(s_ext, y_ext, cuts, cuts))
    s_at[0], s_at[-1] = 0.0, 1.0
    s_at = np.clip(s_at, 0.0, 1.0)
    r = state.R + s_at * (p.r_out - state.R)
    f = np.stack((state.f_er, state.f_eth))
    if cuts.size == 0:
        v_at = _lagrange4(grid.s, v, s_at)
        s_ext, f_ext = _extend(f, grid)
        f_er, f_eth = _lagrange4(s_ext, f_ext, s_at)
    else:
        v_at = _lagrange4_sides(grid.s, v, s_at, cuts)
        ends = _lagrange4_sides(grid.sc, f, np.array([0.0, 1.0]), cuts)
        s_ext, f_ext = _extend(f, grid, ends[:, 0], ends[:, 1])
        f_er, f_eth = _lagrange4_sides(s_ext, f_ext, s_at, cuts)
    return r, v_at, f_er, f_eth


def _old_side_root(before: tuple[float, float] | None, t_prev: float, g_old: float, g_dot: float) -> float:
    """Time after ``t_prev`` where the front's I_k - 1 reaches 0 on the old side of the kink: the
    quadratic through its value ``g_old`` and slope ``g_dot`` at ``t_prev`` and its value ``before``
    = (t, I_k - 1) at the step's previous start (NaN without one). The step that holds the front's
    crossing can start far before it (its length set by the cells' crossing events), where the tangent
    alone errs by g'' tau^2 / (2 g')."""
    if before is None:
        return math.nan
    t_pp, g_pp = before
    d = t_prev - t_pp
    if not d > 0.0 or g_dot == 0.0:
        return math.nan
    c = (g_pp - g_old + g_dot * d) / (d * d)
    disc = g_dot * g_dot - 4.0 * c * g_old
    if disc < 0.0:
        return math.nan
    return -2.0 * g_old / (g_dot + math.copysign(math.sqrt(disc), g_dot))


class EulerianStepper(Stepper):
    """State of an Eulerian run on the fixed r~ grid and its RK4 step.

    Holds the state (:class:`EulerianState`), the derivatives at it (``k1``, :class:`Rates`: dR/dt,
    the stretch and reference-map rates, the nodal velocity and the equilibrium residual), the
    time, the step count, the onset tracking and the largest equilibrium residual seen.
    """

    def __init__(self, params: Params, options: dict[str, Any]):
        p = self.params = params
        self.dt = float(options["dt"])
        self.cfl = float(options["cfl"])
        self.lam = float(options["drift_rate"])
        self.grid = grid = _make_grid(int(options["n_points"]), float(options["grading"]))
        self.X = p.r0 + grid.s * (p.r_out - p.r0)
        self.backend = options["backend"]
        self.kernel = eulerian_kernel.load_backend(self.backend)
        self._args = _kernel_args(p, grid, self.lam)
        # The tension-only law's kink I_k = 1: steps end where a cell crosses it (event location,
        # :meth:`_kink_step`), and each step is projected back onto the equilibrium.
        self._project = p.tension_only and p.eta > 0.0
        self._holder_events = self._project
        self.n_kink_events = 0
        self._no_forcing = np.zeros(grid.sc.size)
        self.state = initial_state(p, int(options["n_points"]), float(options["grading"]))
        self._t = 0.0
        self.k1 = self._rhs(self.state)
        self.n_steps = 0
        self.closure_time = math.nan
        self.onset = (math.nan, math.nan, math.nan)
        self._last_areal: float | None = None
        self._last_front: tuple[float, float, float, float, float] | None = None
        self._g_before: tuple[float, float] | None = None  # (t, front I_k - 1) a step before the last
        self._last_R = self.state.R
        self.max_residual = 0.0
        self._track_onset(0.0, 0.0)

    @property
    def t(self) -> float:
        return self._t

    @property
    def R(self) -> float:
        return float(self.state.R)

    # -- the kernel ---------------------------------------------------------------
    def _rhs(self, st: EulerianState) -> Rates:
        if not self.params.r_out - st.R > 0:
            raise SolverError(f"front radius R = {st.R:g} um left the domain (r_out = {self.params.r_out:g} um)")
        return Rates(*self.kernel.rhs(float(st.R), st.f_er, st.f_eth, st.y, *self._args, self._no_forcing, False))

    def _rk4(self, h: float) -> EulerianState:
        st = self.state
        try:
            new = EulerianState(
                *self.kernel.rk4(float(st.R), st.f_er, st.f_eth, st.y, float(h), *self._args, tuple(self.k1))
            )
            new = _checked(new)
            if not self._project:
                return new
            held = self.kernel.fiber_moduli(st.f_er, st.f_eth, self.params.eta, self.params.k_h)
            return project_equilibrium(self.params, self.grid, new, eta_cells=held)
        except SolverError as exc:
            raise SolverError(
                f"simulation failed at t = {self._t:.4g} h (R = {st.R:.4g} um): {exc}; "
                f"parameters: {self.params.as_attrs()}"
            ) from None

    def _areal_minimum(self) -> tuple[float, int]:
        """Minimum areal rate over the nodes and its node; with tension-only fibers the front's rate is
        :meth:`_front_rates`' on the front's side of the kink."""
        front = math.nan
        if self._project:
            rate_on, rate_off, g, _, _ = self._front_rates()
            front = rate_on if g > 0.0 else rate_off
        m, i = self.kernel.areal_minimum(self.k1.v, float(self.state.R), self.grid.s, self.params.r_out, front)
        return float(m), int(i)

    def _front_rates(self) -> tuple[float, float, float, float, float]:
        """:func:`.eulerian_kernel.front_areal_rates` of the current state (tension-only fibers)."""
        p, st = self.params, self.state
        out = self.kernel.front_areal_rates(
            float(st.R), float(self.k1.v[0]), st.f_er, st.f_eth, self.grid.sc, p.mu, p.eta, p.k_h,
            p.border_tension, p.beta, p.zeta, p.gamma,
        )  # fmt: skip
        return tuple(float(x) for x in out)  # type: ignore[return-value]

    # -- step ---------------------------------------------------------------------
    def _step_size(self, t_target: float) -> float:
        """``dt``, shortened to land on ``t_target`` and by the advective CFL guard |v~| dt / h <= cfl
        (centred differences + RK4 are stable up to about 2.8; it binds only on fine grids)."""
        p, grid, st, k1 = self.params, self.grid, self.state, self.k1
        v = k1.v
        v_rel = np.abs(0.5 * (v[:-1] + v[1:]) - (1.0 - grid.sc) * k1.dR_dt) / ((p.r_out - st.R) * grid.hs)
        rate = float(np.max(v_rel))
        return min(self.dt, t_target - self._t, self.cfl / rate if rate > 0 else math.inf)

    def _accept(self, new: EulerianState, t_new: float) -> None:
        t_old = self._t
        self.state = new
        self.n_steps += 1
        self.k1 = self._rhs(new)
        self._check_constraint(t_new)
        self._track_onset(t_new, t_old)
        self._t = t_new

    def advance(self, t_target: float) -> bool:
        rc = self.params.closure_radius_um
        while self._t < t_target - 1e-12:
            step = self._step_size(t_target)
            new = self._rk4(step)
            if self._project:
                new, step = self._kink_step(step, new)
            if new.R <= rc:
                new, step = self._closure_step(step, new)
                self._accept(new, self._t + step)
                self.closure_time = self._t
                return True
            self._accept(new, self._t + step)
            if abs(self._t - t_target) <= 1e-9 * max(1.0, self._t):
                self._t = float(t_target)
        return False

    # -- closure search and onset tracking ----------------------------------------
    def _closure_step(self, step: float, new: EulerianState) -> tuple[EulerianState, float]:
        """The step length (and its state) at which R reaches the closure radius.

        Regula falsi on the step length, each trial kept off the bracket ends (so that it
        cannot stall), until |R - closure radius| <= 1e-10 r0 or 30 trials.
        """
        rc, r0 = self.params.closure_radius_um, self.params.r0
        lo, hi = 0.0, step
        R_lo, R_hi = self.state.R, new.R
        cand, trial = new, step
        for _iteration in range(30):
            trial = lo + (hi - lo) * (R_lo - rc) / (R_lo - R_hi)
            trial = min(max(trial, lo + 1e-3 * (hi - lo)), hi - 1e-3 * (hi - lo))
            cand = self._rk4(trial)
            if abs(cand.R - rc) <= 1e-10 * r0:
                break
            if cand.R > rc:
                lo, R_lo = trial, cand.R
            else:
                hi, R_hi = trial, cand.R
        return cand, trial

    def _fiber_excess(self, st: EulerianState) -> np.ndarray:
        """I_k - 1 at the cell centres (the tension-only fibers act where it is > 0)."""
        return constitutive.fiber_invariant(st.f_er, st.f_eth, self.params.k_h) - 1.0

    def _kink_step(self, step: float, new: EulerianState) -> tuple[EulerianState, float]:
        """Shorten a step to the first time a cell crosses the kink I_k = 1 of the tension-only law,
        or the located kink crosses a node.

        The velocity follows from the time-differentiated equilibrium, which contains the stress
        tangent: it jumps where a cell crosses the kink, and a Runge-Kutta step across a
        crossing commits an O(step) error that no order of the scheme removes. Ending the step
        at the crossing keeps every step on one side of the kink in every cell (the stages hold
        the start's sides, :func:`.eulerian_kernel.stage_rhs`); the next step starts on the new
        side. The kink-aware rows (:func:`.eulerian_kernel.kink_cells`) put the exact kink cell
        in the cell that holds the located root: when the root crosses the node between its two
        cells the correction moves to the other cell, continuously but with a jump of its
        derivative, so those crossings are events too (``HOLDER_TOL`` in r~; without them
        R(dt) - R(dt/2) was 4.4e-5 instead of 2.9e-6 um, tests/test_eulerian.py). The crossing is
        bracketed by the step length, ``lo`` (no event) and ``hi`` (one); regula falsi
        (Illinois) on the event functions (the cells' I_k - 1, the roots' offsets from those
        nodes), each trial an RK4 step from the start, until those past their zero are within
        tolerance of it, or 60 trials. The step kept ends just past the crossing (``hi``). An
        event function that starts within its tolerance of zero is not an event (it has just
        crossed: no chattering).
        """
        g0 = self._fiber_excess(self.state)
        side0 = g0 > 0.0
        pairs = np.flatnonzero(side0[:-1] != side0[1:]) if self._holder_events else np.zeros(0, dtype=int)

        def events(st: EulerianState) -> np.ndarray:
            g = self._fiber_excess(st)
            if pairs.size == 0:
                return g
            x = self.kernel.kink_pair_roots(g, self.grid.sc, side0)
            return np.concatenate((g, x[pairs] - self.grid.s[pairs + 1]))

        z0 = events(self.state)
        tol = np.concatenate((np.full(g0.size, KINK_TOL), np.full(pairs.size, HOLDER_TOL)))
        settled = np.abs(z0) > tol
        sign0 = z0 > 0.0

        def crossed(z: np.ndarray) -> np.ndarray:
            return settled & ((z > 0.0) != sign0)

        z_hi = events(new)
        if not np.any(crossed(z_hi)):
            return new, step
        lo, hi = 0.0, step
        z_lo = z0
        at_hi = new
        prev: tuple[float, np.ndarray] | None = None  # the previous trial on the lo side
        w_lo = w_hi = 1.0  # Illinois weights: the bracket end that stays has its values halved
        for _iteration in range(60):
            cells = np.nonzero(crossed(z_hi))[0]
            if np.all(np.abs(z_hi[cells]) <= tol[cells]) or hi - lo <= 1e-13 * max(1.0, self._t):
                break
            trial = math.nan
            if prev is not None:
                # An event function of the trial length can have a slope jump at its root (past a
                # node the stages of a trial take the other holder; past a crossing the kept state's
                # law changes), which makes regula falsi linear: the secant through two trials before
                # it, where it is smooth, finds the root; aim a little past it (a twentieth of the
                # tolerance on that slope). wp18h.
                t_p, z_p = prev
                slope = (z_lo[cells] - z_p[cells]) / (lo - t_p)
                with np.errstate(divide="ignore", invalid="ignore"):
                    past = lo - (z_lo[cells] + 0.05 * np.sign(slope) * tol[cells]) / slope
                past = past[np.isfinite(past) & (past > lo)]
                if past.size and float(np.min(past)) < hi:
                    trial = float(np.min(past))
            if math.isnan(trial):
                # The first crossing within [lo, hi], each event function taken linear in time.
                a, b = w_lo * z_lo[cells], w_hi * z_hi[cells]
                frac = float(np.min(a / (a - b)))
                trial = lo + (hi - lo) * min(max(frac, 1e-6), 1.0 - 1e-6)
            cand = self._rk4(trial)
            z = events(cand)
            if np.any(crossed(z)):
                hi, z_hi, at_hi = trial, z, cand
                w_hi, w_lo = 1.0, 0.5 * w_lo
            else:
                prev = (lo, z_lo)
                lo, z_lo = trial, z
                w_lo, w_hi = 1.0, 0.5 * w_hi
        self.n_kink_events += 1
        # The trials were projected on the start's sides (E smooth in the step length); the state kept
        # is projected on its own, unless that takes a located crossing back (a correction past the
        # tolerance; then the held sides' projection stays, off E = 0 by that much).
        own = self._projected_own(at_hi)
        if np.array_equal(crossed(events(own)), crossed(z_hi)):
            at_hi = own
        return at_hi, hi

    def _projected_own(self, st: EulerianState) -> EulerianState:
        try:
            return project_equilibrium(self.params, self.grid, st)
        except SolverError as exc:
            raise SolverError(
                f"simulation failed at t = {self._t:.4g} h (R = {self.state.R:.4g} um): {exc}; "
                f"parameters: {self.params.as_attrs()}"
            ) from None

    def _check_constraint(self, t_now: float) -> None:
        # With the drift control the residual stays ~1e-8; a jump means the
        # time-differentiated equilibrium became singular and its solution is lost.
        p = self.params
        res = float(np.max(np.abs(self.k1.residual))) / (p.mu + p.eta)
        if not res <= MAX_EQUILIBRIUM_RESIDUAL:
            raise SolverError(
                f"simulation failed at t = {t_now:.4g} h (R = {self.state.R:.4g} um): the equilibrium was lost "
                f"(residual {res:.2g} of mu + eta) - the velocity problem became singular; the tissue "
                f"may be too compressed near the front; parameters: {p.as_attrs()}"
            )
        self.max_residual = max(self.max_residual, res)

    def _track_onset(self, t_now: float, t_prev: float) -> None:
        """First time the minimum areal rate turns negative, interpolated linearly in time
        between steps (:func:`~woundflow.solvers.base.crossing_fraction`); the radius likewise,
        X from the reference map.

        With tension-only fibers the front's rate jumps where I_k - 1 there changes sign
        (:func:`.eulerian_kernel.front_areal_rates`): as in the Lagrangian (:func:`.kernel._track_onset`),
        an onset at the front in a step across that crossing is the zero of the new side's rate (linear
        between its values at both ends), but not before the crossing, where I_k - 1 continued on the old
        side reaches 0 (:func:`_old_side_root`; else its tangent there, else the chord).
        """
        if not math.isnan(self.onset[0]):
            return
        p, grid, st = self.params, self.grid, self.state
        m, i = self._areal_minimum()
        front_old, front, before = self._last_front, None, self._g_before
        if self._project:
            front = self._last_front = self._front_rates()
            if front_old is not None and t_now > t_prev:
                self._g_before = (t_prev, front_old[2])
        if m < 0:
            frac = crossing_fraction(self._last_areal if self._last_areal is not None else 0.0, m)
            if i == 0 and front is not None and front_old is not None and (front_old[2] > 0.0) != (front[2] > 0.0):
                rate_on, rate_off, g_old, g_dot_on, g_dot_off = front_old
                g_new = front[2]
                side_old = rate_on if g_new > 0.0 else rate_off  # the new side's rate at t_prev
                g_dot = g_dot_off if g_new > 0.0 else g_dot_on  # I_k - 1's slope on the old side
                crossing = g_old / (g_old - g_new)
                tangent = -g_old / ((t_now - t_prev) * g_dot) if g_dot != 0.0 else -1.0
                if 0.0 <= tangent <= 1.0:
                    crossing = tangent
                    quadratic = _old_side_root(before, t_prev, g_old, g_dot)
                    if 0.0 <= quadratic <= t_now - t_prev:
                        crossing = quadratic / (t_now - t_prev)
                frac = max(crossing, crossing_fraction(side_old, m))
            t_on = t_prev + (t_now - t_prev) * frac
            R_on = self._last_R + (st.R - self._last_R) * frac
            s_ext, y_ext = _extend(st.y, grid, p.r0, p.r_out)
            X_on = float(np.interp(grid.s[i], s_ext, y_ext))
            self.onset = (float(t_on), X_on, float(R_on + grid.s[i] * (p.r_out - R_on)))
        self._last_areal = m
        self._last_R = st.R

    # -- fields and outcomes ------------------------------------------------------
    def frame(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        return _sample(self.params, self.grid, self.state, self.k1.v, self.X)

    def outcomes(self) -> dict[str, Any]:
        return {
            "closure_time": self.closure_time,
            "onset_time": self.onset[0],
            "onset_X": self.onset[1],
            "onset_radius": self.onset[2],
            "n_steps": self.n_steps,
            "max_equilibrium_residual": self.max_residual,
        }


@register_method
class Eulerian(SolverMethod):
    """The paper's fixed-domain scheme (appendix `append:numerical`).

    Options: ``n_points`` (r~ nodes, >= 5; or ``n_cells`` = n_points - 1, the resolution
    name of the default solver), ``dt`` (RK4 step, h), ``grading`` (largest / smallest cell,
    >= 1), ``drift_rate`` (Baumgarte rate lambda, 1/h; default 0.5 / dt, 0 switches it off),
    ``backend`` (``numba``, or ``numpy``: the same loops interpreted, a slow reference),
    ``cfl`` (largest advective Courant number; steps are shortened below ``dt`` to keep it).
    """

    name = "eulerian"
    options = {
        "n_points": DEFAULT_N_POINTS,
        "dt": DEFAULT_DT,
        "grading": DEFAULT_GRADING,
        "drift_rate": None,
        "backend": "numba",
        "cfl": 1.0,
        "n_cells": None,
    }

    def check(self, options: dict[str, Any]) -> dict[str, Any]:
        opts = dict(options)
        n_cells, n_points, dt = opts.pop("n_cells"), opts["n_points"], opts["dt"]
        if n_cells is not None:
            if n_points != DEFAULT_N_POINTS:
                raise ParameterError("give either n_points or n_cells, not both")
            if int(n_cells) != n_cells or n_cells < 4:
                raise ParameterError(f"n_cells must be an integer >= 4, got {n_cells!r}")
            n_points = int(n_cells) + 1
        if int(n_points) != n_points or n_points < 5:
            raise ParameterError(f"n_points must be an integer >= 5, got {n_points!r}")
        opts["n_points"] = int(n_points)
        if not (dt > 0 and math.isfinite(dt)):
            raise ParameterError(f"dt must be a finite number > 0 h, got {dt!r}")
        if not (opts["grading"] >= 1.0 and math.isfinite(opts["grading"])):
            raise ParameterError(f"grading must be a finite number >= 1, got {opts['grading']!r}")
        lam = 0.5 / dt if opts["drift_rate"] is None else float(opts["drift_rate"])
        if not (lam >= 0 and lam * dt <= 2.0):
            raise ParameterError(f"drift_rate must be in [0, 2/dt] = [0, {2.0 / dt:g}] 1/h, got {lam:g}")
        opts["drift_rate"] = lam
        if not (0 < opts["cfl"] <= 2.5):
            raise ParameterError(f"cfl must be in (0, 2.5], got {opts['cfl']!r}")
        check_backend(opts["backend"])
        return opts

    def start(self, params: Params, t_end: float, options: dict[str, Any]) -> EulerianStepper:
        return EulerianStepper(params, options)

    def settings(self, options: dict[str, Any]) -> dict[str, Any]:
        return {
            "n_points": options["n_points"],
            "n_cells": options["n_points"] - 1,
            "dt": float(options["dt"]),
            "grading": float(options["grading"]),
            "backend": options["backend"],
            "drift_rate": float(options["drift_rate"]),
            "cfl": float(options["cfl"]),
        }


def run_eulerian(params: Params, t_end: float = 48.0, **options: Any) -> EulerianRun:
    """Integrate the Eulerian scheme and sample it at the material points (fast path).

    :func:`woundflow.solvers.base.run` with ``method="eulerian"``: the options of
    :class:`Eulerian` plus ``output_times``, ``dt_output`` and ``progress``.

    Returns:
        :class:`EulerianRun` with fields on the material points X (initial node radii).

    Raises:
        ParameterError: Bad resolution, step, option or output times.
        SolverError: The integration failed (message says when).
    """
    return base.run("eulerian", params, t_end, **options)


def simulate_eulerian(params: Params, t_end: float = 48.0, **options: Any) -> xr.Dataset:
    """Simulate gap closure with the paper's fixed-domain Eulerian scheme.

    :func:`woundflow.solvers.base.simulate` with ``method="eulerian"`` (options as
    :func:`run_eulerian`); the Dataset of :func:`woundflow.fields.build_dataset` (dims time, X;
    X = initial radii of the tracked material points) with ``solver = "eulerian"``, the
    resolution, the closure and onset times and ``max_equilibrium_residual`` in its attributes.
    """
    return base.simulate(params, t_end, method="eulerian", **options)
