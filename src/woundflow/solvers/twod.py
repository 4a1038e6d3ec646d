"""Driver of the 2D solver: mesh the domain, integrate in time, detect closure and breakdowns.

The discretization is in :mod:`woundflow.solvers.fem2d`; :func:`run2d` returns the raw
records (positions, velocities, cell stresses and inelastic state at the output times) and
:mod:`woundflow.fields2d` turns them into the Dataset of CONVENTIONS.md ("2D results").
"""

from __future__ import annotations

import math
import time
from collections import deque
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import scipy.sparse.linalg as spla

from woundflow import geometry, wellposedness
from woundflow.errors import ParameterError, SolverError
from woundflow.params import Params
from woundflow.solvers import base, fem2d

__all__ = [
    "DEFAULTS_2D",
    "Run2D",
    "run2d",
    "simulate2d",
    "make_mesh",
    "FIBERS",
    "resolve_shapes",
    "TangentMonitor",
    "TangentLossError",
]

FIBERS = ("border", "radial")
MESHINGS = ("auto", "polar", "triangle")
#: Default element size along the gap border (um) per mesh kind: the polar mesh is exactly symmetric for a
#: circle and graded radially, so it needs far fewer border cells than the unstructured one (docs/2d.md).
RESOLUTION = {"polar": 60.0, "triangle": 25.0}

#: Fresh tangents an attempt of the t = 0 tension continuation may use before it counts as failed (then halved).
CONTINUATION_REFRESHES = 6

#: Numerical settings of the 2D solver (the convergence study is benchmarks/convergence2d.py).
DEFAULTS_2D: dict[str, Any] = dict(
    resolution=None,  # element size along the gap border at t = 0, um; None: RESOLUTION[meshing]
    meshing="auto",  # "polar" (star-shaped gap in an outer circle), "triangle", or "auto": polar where it applies
    radial_cells=24,  # polar mesh: cells from the border to the outer boundary
    radial_grading=64.0,  # polar mesh: largest / smallest radial cell (the radial solver's controlled mesh: 64)
    outer_factor=6.0,  # triangle mesh: element size at grading_length from the border / resolution
    tol=1e-5,  # local error tolerance on G per step; <= 0: fixed steps of dt_max
    dt_max=0.5,
    dt_initial=0.02,
    newton_tol=1e-6,  # um, largest Newton correction (positions ~1e3 um: 1e-9 relative)
    newton_iter=20,
    max_steps=20_000,
    ellipticity_check=True,
    order=2,  # polynomial degree of the position field (1: P1 triangles, 2: P2)
    kink_events=False,  # tension-only fibers: end steps at each quadrature point's crossing of I_k = 1
    runaway_rate=0.0,  # border-mode test: also require a mode's growth rate > this x mean border rate (0: off)
    tangent_check=True,  # stop where the tangent K = dR/dx stops being positive definite (TangentMonitor)
)

#: A quadrature point within this of the kink I_k = 1 at a step's start is on it (not an event).
KINK_TOL = 1e-11
#: A kink crossing is located to this fraction of the step (the kept step overshoots it by less).
KINK_STEP_TOL = 1e-3


@dataclass
class Run2D:
    """Raw result of :func:`run2d`."""

    problem: fem2d.Problem
    time: list[float] = field(default_factory=list)
    x: list[np.ndarray] = field(default_factory=list)
    v: list[np.ndarray] = field(default_factory=list)
    g: list[np.ndarray] = field(default_factory=list)
    sigma: list[np.ndarray] = field(default_factory=list)
    closure_time: float = math.nan
    onset_time: float = math.nan
    n_steps: int = 0
    n_rejected: int = 0
    n_factor: int = 0
    n_kink_events: int = 0
    failure: str | None = None


def check_options(options: dict[str, Any]) -> dict[str, Any]:
    """Merge ``options`` with :data:`DEFAULTS_2D`, rejecting unknown or invalid ones."""
    unknown = set(options) - set(DEFAULTS_2D)
    if unknown:
        raise ParameterError(
            f"unknown 2D solver option(s) {', '.join(sorted(unknown))}; known: {', '.join(DEFAULTS_2D)}"
        )
    merged = {**DEFAULTS_2D, **{k: v for k, v in options.items() if v is not None}}
    if not isinstance(merged["tol"], (int, float)) or not math.isfinite(merged["tol"]):
        raise ParameterError(f"tol must be a finite number, got {merged['tol']!r}")
    for name in ("resolution", "outer_factor", "dt_max", "dt_initial", "newton_tol"):
        value = merged[name]
        if name == "resolution" and value is None:
            continue
        if not isinstance(value, (int, float)) or not math.isfinite(value) or value <= 0:
            raise ParameterError(f"{name} must be a finite number > 0, got {value!r}")
    if merged["outer_factor"] < 1:
        raise ParameterError(f"outer_factor must be >= 1, got {merged['outer_factor']!r}")
    if merged["meshing"] not in MESHINGS:
        raise ParameterError(f"unknown meshing {merged['meshing']!r}; choose one of {', '.join(MESHINGS)}")
    cells = merged["radial_cells"]
    if isinstance(cells, bool) or not isinstance(cells, (int, np.integer)) or cells < 1:
        raise ParameterError(f"radial_cells must be an integer >= 1, got {cells!r}")
    for name in ("kink_events", "tangent_check", "ellipticity_check"):
        if not isinstance(merged[name], bool):
            raise ParameterError(f"{name} must be True or False, got {merged[name]!r}")
    grading = merged["radial_grading"]
    if not isinstance(grading, (int, float)) or not math.isfinite(grading) or grading < 1:
        raise ParameterError(f"radial_grading must be a finite number >= 1, got {grading!r}")
    rate = merged["runaway_rate"]
    if isinstance(rate, bool) or not isinstance(rate, (int, float)) or math.isnan(rate) or rate < 0:
        raise ParameterError(f"runaway_rate must be a number >= 0 (math.inf: no border-mode test), got {rate!r}")
    return merged


def make_mesh(
    params: Params,
    gap,
    outer=None,
    resolution: float | None = None,
    outer_factor: float = 6.0,
    *,
    meshing: str = "auto",
    radial_cells: int = 24,
    radial_grading: float = 64.0,
) -> geometry.Mesh:
    """Mesh of the tissue between ``gap`` and ``outer`` (default: circle r_out about the gap centroid).

    ``meshing="polar"`` (and ``"auto"`` where it applies: a Circle, Ellipse or FourierCircle gap in an outer
    circle) is the body-fitted structured mesh of :func:`woundflow.geometry.polar_mesh`: cells of about
    ``resolution`` along the border (a multiple of 4 of them) and ``radial_cells`` graded cells across, exactly
    symmetric for a circle. ``"triangle"`` is a quality triangle mesh graded from ``resolution`` at the border
    to ``outer_factor * resolution`` away from it (polygons, masks, rectangular outer boundaries).
    """
    outer = outer if outer is not None else geometry.default_outer(params.r_out)
    polar_ok = geometry.is_star_shaped(gap) and isinstance(outer, geometry.OuterCircle)
    if meshing == "polar" and not polar_ok:
        raise ParameterError(
            "meshing='polar' needs a circle, ellipse or fourier gap inside an outer circle; use meshing='triangle'"
        )
    if resolution is None:
        resolution = RESOLUTION["polar" if meshing in ("polar", "auto") and polar_ok else "triangle"]
    if meshing in ("polar", "auto") and polar_ok:
        dense = gap.boundary(resolution / 8)
        perimeter = float(np.sum(np.linalg.norm(np.roll(dense, -1, axis=0) - dense, axis=1)))
        n_theta = 4 * max(4, math.ceil(perimeter / resolution / 4))
        return geometry.polar_mesh(gap, outer, n_theta, int(radial_cells), float(radial_grading))
    gap_points = gap.boundary(resolution)
    h_outer = outer_factor * resolution
    centroid = geometry.polygon_centroid(gap_points)
    outer_points = (
        outer.boundary(h_outer, centroid) if not isinstance(outer, geometry.Polygon) else outer.boundary(h_outer)
    )
    # dense copies of the exact curves: P2 edge midpoints are placed on them (curved elements)
    gap_curve = gap.boundary(resolution / 32)
    outer_curve = (
        outer.boundary(h_outer / 32, centroid)
        if not isinstance(outer, geometry.Polygon)
        else outer.boundary(h_outer / 32)
    )
    return geometry.mesh_domain(
        gap_points, outer_points, resolution, h_outer, gap_curve=gap_curve, outer_curve=outer_curve
    )


def _mesh_options(opts: dict[str, Any]) -> dict[str, Any]:
    """The options of :func:`make_mesh` among the solver's."""
    names = ("resolution", "outer_factor", "meshing", "radial_cells", "radial_grading")
    return {name: opts[name] for name in names}


def _equivalent_radius(problem: fem2d.Problem, x: np.ndarray) -> float:
    return math.sqrt(max(problem.gap_area(x), 0.0) / math.pi)


def _min_areal_rate(problem: fem2d.Problem, state: fem2d.State) -> float:
    assert state.v is not None  # called on accepted states, after add_velocity
    lgrad = problem.velocity_gradient(state.v, state.x)
    return float(np.min(lgrad[:, 0, 0] + lgrad[:, 1, 1]))


def _where(problem: fem2d.Problem, qp: int, x: np.ndarray) -> str:
    cell = int(problem.qp_element[qp])
    tri = problem.mesh.triangles[cell]
    X = problem.mesh.points[tri].mean(axis=0)
    xc = x[tri].mean(axis=0)
    d = float(problem.mesh.border_distance[tri].mean())
    return (
        f"triangle {cell} at X = ({X[0]:.0f}, {X[1]:.0f}) um, {d:.0f} um from the initial border "
        f"(now at ({xc[0]:.0f}, {xc[1]:.0f}) um)"
    )


def border_speed_modes(problem: fem2d.Problem, state: fem2d.State, n_modes: int = 8) -> tuple[float, np.ndarray]:
    """Mean inward normal speed of the border and the amplitudes of its Fourier modes 1..n_modes in the
    angle about the gap centroid (um/h)."""
    assert state.v is not None  # called on accepted states, after add_velocity
    nodes = problem.border
    x, v = state.x[nodes], state.v[nodes]
    tangent = np.roll(x, -1, axis=0) - np.roll(x, 1, axis=0)
    normal = np.column_stack([tangent[:, 1], -tangent[:, 0]])  # into the gap for a CCW border... outward of it
    normal /= np.linalg.norm(normal, axis=1)[:, None]
    speed = -np.sum(v * normal, axis=1)  # inward (toward the gap interior) positive
    return _border_fourier(x, tangent, speed, n_modes)


def _border_fourier(x: np.ndarray, tangent: np.ndarray, values: np.ndarray, n_modes: int) -> tuple[float, np.ndarray]:
    """Arc-length mean of ``values`` on the border nodes ``x`` (``tangent``: next minus previous node) and the
    amplitudes of its Fourier modes 1..n_modes in the angle about the border nodes' centroid."""
    center = x.mean(axis=0)
    theta = np.arctan2(x[:, 1] - center[1], x[:, 0] - center[0])
    weights = np.linalg.norm(tangent, axis=1) / 2
    total = weights.sum()
    mean = float(np.sum(weights * values) / total)
    n = np.arange(1, n_modes + 1)[:, None]
    coeff = 2 * np.sum(weights * (values - mean) * np.exp(-1j * n * theta), axis=1) / total
    return mean, np.abs(coeff)


def _instability_text(problem: fem2d.Problem, state: fem2d.State) -> str:
    mean, modes = border_speed_modes(problem, state, 32)
    n = int(np.argmax(modes)) + 1
    return (
        f"the border speed (mean {mean:.3g} um/h inward) carries a growing undulation, mode n = {n} about the gap "
        f"centroid ({modes[n - 1]:.3g} um/h at t = {state.t:.4g} h): the border of the compressed tissue is unstable "
        f"to border modes, so the quasi-static velocity problem becomes singular (a border_tension stabilizes it)"
    )


def ellipticity_margin(problem: fem2d.Problem, x: np.ndarray, g: np.ndarray) -> np.ndarray:
    """:func:`woundflow.wellposedness.ellipticity_margin` at every quadrature point (F_e = F G^-1, its H).

    min over directions n of det Q(n) / det Q_I(n): 1 at rest, <= 0 where the velocity problem is not
    elliptic (strong ellipticity in the current configuration; the 2D tangent's referential acoustic
    tensor has the same sign, tests/test_twod.py).
    """
    p = problem.params
    fe = fem2d.mul2(problem.deformation(x), fem2d.inv2(g))
    key = ("ellipticity_reference", p.mu, p.eta, problem.tension_only)
    if key not in problem.cache:  # det Q_I(n) depends on the fixed H only
        problem.cache[key] = wellposedness.reference_determinant(problem.fiber_h, p.mu, p.eta, problem.tension_only)
    return wellposedness.ellipticity_margin(
        fe, problem.fiber_h, p.mu, p.eta, problem.tension_only, reference=problem.cache[key]
    )


def border_radius_modes(problem: fem2d.Problem, state: fem2d.State, n_modes: int = 8) -> tuple[float, np.ndarray]:
    """Mean distance of the border nodes from their centroid and the amplitudes of its Fourier modes 1..n_modes (um),
    with the weights and angles of :func:`border_speed_modes`."""
    x = state.x[problem.border]
    tangent = np.roll(x, -1, axis=0) - np.roll(x, 1, axis=0)
    offset = x - x.mean(axis=0)
    return _border_fourier(x, tangent, np.hypot(offset[:, 0], offset[:, 1]), n_modes)


def _check_state(
    problem: fem2d.Problem,
    state: fem2d.State,
    check_ellipticity: bool,
    speed0: np.ndarray,
    speed_scale: float = 0.0,
    runaway_rate: float = 0.0,
) -> float:
    """Raise SolverError on an inverted triangle, loss of ellipticity (det Q <= 0) or a runaway border mode.

    A border mode has run away when its speed exceeds half the border's speed scale: the larger of the mean
    inward speed now and ``speed_scale`` (the caller passes half the largest mean speed so far). Without the
    floor a border that slows to a stall before closure (treated-nofiber with a strong line tension: 5 um/h
    at 20 h against 38 um/h earlier) would be flagged for an undulation of a few um/h that is not growing
    without bound.

    With ``runaway_rate > 0`` the mode must also grow faster than ``runaway_rate`` times the border's mean rate
    (its speed over its amplitude above ``runaway_rate`` x speed scale / mean radius): a singular mode stiffness
    K_n drives the speed like 1/(t* - t) at a finite amplitude, so its rate diverges, while a regular mode that
    has grown to a finite amplitude (issue 11: treated-fiber with tension-only fibers, n = 2 at A_2/R = 17 %,
    rate 3.7 x the mean rate) moves fast only because it is large. ``math.inf`` turns the mode test off.

    Returns:
        The mean inward border speed (um/h).
    """
    jac = fem2d.det2(problem.deformation(state.x))
    if np.any(jac <= 0):
        cell = int(np.argmin(jac))
        raise SolverError(
            f"the mesh degenerated at t = {state.t:.4g} h: {_where(problem, cell, state.x)} is inverted "
            f"(det F = {jac[cell]:.3g}); the border may be folding onto itself"
        )
    if check_ellipticity:
        margin = ellipticity_margin(problem, state.x, state.g)
        if np.any(margin <= 0):
            cell = int(np.argmin(margin))
            raise SolverError(
                f"the velocity problem lost ellipticity at t = {state.t:.4g} h: det of the acoustic tensor <= 0 "
                f"({margin[cell]:.3g} of its stress-free value) at {_where(problem, cell, state.x)}; the compressed "
                f"fibers soften the tissue (fiber law 'paper'), so the quasi-static equilibrium is not unique beyond "
                f"this time (use fiber_law='tension-only')"
            )
    mean, modes = border_speed_modes(problem, state, speed0.size)
    # the border speed's undulation relative to its own initial pattern (shapes have one at t = 0)
    runaway = modes - speed0
    scale = max(abs(mean), speed_scale)
    fast = runaway > 0.5 * scale
    if runaway_rate > 0 and np.any(fast):
        radius, amplitude = border_radius_modes(problem, state, speed0.size)
        with np.errstate(divide="ignore", invalid="ignore"):
            fast &= runaway > runaway_rate * scale / radius * amplitude
    if np.any(fast):
        raise SolverError(f"the border lost stability at t = {state.t:.4g} h: " + _instability_text(problem, state))
    return mean


#: Block size of :class:`TangentMonitor` (a circle's border modes come in degenerate cos/sin pairs).
TANGENT_BLOCK = 2
#: Iterations of :class:`TangentMonitor` at t = 0 (from random vectors); afterwards one per accepted step.
TANGENT_START_ITERATIONS = 6
#: Accepted states kept to locate a tangent loss (the monitor sees it in the step or a step late: docs/2d.md).
TANGENT_HISTORY = 6
#: The monitor iterates at an accepted state this long (h) after its last one, or at every accepted state once its
#: value has fallen below TANGENT_NEAR of its value at t = 0 (the steps of a run are 0.02-0.5 h).
TANGENT_INTERVAL = 0.5
TANGENT_NEAR = 0.25


class TangentLossError(SolverError):
    """The 2D tangent lost positive definiteness: ``time`` (h, NaN if before the states kept), ``mode`` (dominant
    angular mode of the eigenvector's border displacement about the gap centroid) and ``kind`` ("border" or
    "interior": where the eigenvector's largest displacement is)."""

    def __init__(self, message: str, time: float, mode: int, kind: str) -> None:
        super().__init__(message)
        self.time, self.mode, self.kind = time, mode, kind


class TangentMonitor:
    """The smallest eigenvalue of the 2D tangent K = dR/dx (its symmetric part), tracked by LOBPCG iterations.

    K is symmetric to 9e-5 of its largest entry (measured at t = 0 with a border tension of 300 mu um); it is
    positive definite while the quasi-static equilibrium is stable, and its first eigenvalue to change sign is
    the loss of `2Dsystem`'s well-posedness: a border mode (docs/well-posedness.md section 6: time and mode of
    the border-mode analysis) or an interior one. On the exactly symmetric polar mesh of a circle nothing seeds
    the unstable mode, so the border-speed runaway test of :func:`_check_state` never fires; the eigenvalue
    does. A monitored accepted state (:meth:`due`: every :data:`TANGENT_INTERVAL` h, every state once the value
    is below :data:`TANGENT_NEAR` of its start) takes one block LOBPCG iteration (Rayleigh-Ritz on the block, its
    preconditioned residuals, one preconditioned random vector, which keeps every mode in reach on a symmetric
    mesh, and the previous update), preconditioned by the step's possibly stale LU of K: one solve of
    ``TANGENT_BLOCK + 1`` right-hand sides and a few products with K. A Ritz value bounds the smallest
    eigenvalue from above, so a negative one proves the loss; :func:`locate_tangent_loss` then finds its time,
    mode and place from the states kept in ``history``.
    """

    def __init__(self, n: int, seed: int = 0) -> None:
        self.rng = np.random.default_rng(seed)
        self.n = n
        self.block: np.ndarray | None = None
        self.previous: np.ndarray | None = None
        self.scale = math.nan  # largest diagonal entry of K at the first call (values are relative to it)
        self.value = math.inf
        self.start_value = math.nan  # the value after the start iterations (TANGENT_NEAR's reference)
        self.history: deque[fem2d.State] = deque(maxlen=TANGENT_HISTORY)
        self.n_updates = 0
        self.cpu_seconds = 0.0  # process time spent in update (its cost: the check does nothing else until a loss)

    def due(self, t: float) -> bool:
        """Whether the accepted state at ``t`` gets an iteration (:data:`TANGENT_INTERVAL`, :data:`TANGENT_NEAR`)."""
        if not self.history or self.value < TANGENT_NEAR * self.start_value:
            return True
        return t - self.history[-1].t >= TANGENT_INTERVAL - 1e-9

    def update(self, k, solve: Callable[[np.ndarray], np.ndarray]) -> float:
        """One iteration at the tangent ``k`` with the preconditioner ``solve`` (an approximate K^-1).

        Returns:
            The smallest Ritz value, relative to the largest diagonal entry of the first K.
        """
        started = time.process_time()
        x = self.block
        if x is None:
            x = np.linalg.qr(self.rng.standard_normal((self.n, TANGENT_BLOCK)))[0]
            self.scale = float(np.max(np.abs(k.diagonal())))
        kx = k @ x
        theta = np.einsum("ij,ij->j", x, kx)
        w = solve(np.column_stack([kx - x * theta, self.rng.standard_normal(self.n)]))
        extra = w if self.previous is None else np.column_stack([w, self.previous])
        extra /= np.linalg.norm(extra, axis=0)
        basis = np.column_stack([x, extra])
        k_basis = np.column_stack([kx, k @ extra])
        # Rayleigh-Ritz in span(basis) through its Gram matrix (cheaper than a QR of the n x 7 basis); directions
        # the others repeat (a vanishing previous update) are dropped with the Gram matrix's tiny eigenvalues
        gram_values, gram_vectors = np.linalg.eigh(basis.T @ basis)
        keep = gram_values > 1e-10 * gram_values[-1]
        c = gram_vectors[:, keep] / np.sqrt(gram_values[keep])
        h = c.T @ (basis.T @ k_basis) @ c
        values, vectors = np.linalg.eigh(0.5 * (h + h.T))
        new = basis @ (c @ vectors[:, :TANGENT_BLOCK])
        self.previous = new - x @ (x.T @ new)
        self.block = new
        self.value = float(values[0]) / self.scale
        self.n_updates += 1
        self.cpu_seconds += time.process_time() - started
        return self.value


def _tangent_spectrum(problem: fem2d.Problem, state: fem2d.State, eigenpairs: bool = True):
    """(number of negative eigenvalues or None, the 6 eigenvalues nearest 0, their eigenvectors, sym(K)) at ``state``.

    The count is the inertia of a fresh LU with symmetric pivoting (Sylvester's law); None if SuperLU pivoted off
    the diagonal. The eigenpairs come from shift-invert Lanczos about 0 with that LU.
    """
    k = state.tangent if state.tangent is not None else problem.tangent(state.x, fem2d.inv2(state.g))[1]
    ks = (0.5 * (k + k.T)).tocsc()
    lu = spla.splu(
        ks, permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=fem2d.PIVOT_THRESHOLD, options=dict(SymmetricMode=True)
    )
    negative = int(np.sum(lu.U.diagonal() < 0)) if np.array_equal(lu.perm_r, lu.perm_c) else None
    if not eigenpairs and negative is not None:
        return negative, np.zeros(0), np.zeros((ks.shape[0], 0)), ks
    operator = spla.LinearOperator(ks.shape, matvec=lu.solve, dtype=float)
    values, vectors = spla.eigsh(ks, k=6, sigma=0.0, which="LM", OPinv=operator)
    return negative, values, vectors, ks


def _eigenvector_shape(problem: fem2d.Problem, x: np.ndarray, vector: np.ndarray) -> tuple[int, str, str]:
    """(dominant angular mode of the border displacement about the gap centroid, "border"/"interior", where)."""
    full = np.zeros(problem.points.size)
    full[problem.free] = vector
    u = full.reshape(-1, 2)
    nodes = problem.border
    rel = x[nodes] - x[nodes].mean(axis=0)
    radial = np.sum(u[nodes] * rel, axis=1) / np.linalg.norm(rel, axis=1)
    theta = np.arctan2(rel[:, 1], rel[:, 0])
    n = np.arange(0, min(32, nodes.size // 4) + 1)[:, None]
    mode = int(np.argmax(np.abs(np.sum(radial * np.exp(-1j * n * theta), axis=1))))
    size = np.linalg.norm(u, axis=1)
    kind = "border" if size[nodes].max() >= 0.5 * size.max() else "interior"
    node = int(np.argmax(size))
    X = problem.points[node]
    d = float(np.min(np.linalg.norm(problem.points[nodes] - X, axis=1)))
    return mode, kind, f"largest displacement at X = ({X[0]:.0f}, {X[1]:.0f}) um, {d:.0f} um from the initial border"


#: A tangent loss is located by bisection to this time (h) between the monitored states around it.
TANGENT_TIME_TOL = 0.004


def _negative_count(problem: fem2d.Problem, state: fem2d.State) -> int:
    """Number of negative eigenvalues of sym(K) at ``state`` (the inertia of a fresh factorization)."""
    negative, values = _tangent_spectrum(problem, state, eigenpairs=False)[:2]
    return int(negative) if negative is not None else int(np.sum(values < 0))


def locate_tangent_loss(
    problem: fem2d.Problem, monitor: TangentMonitor, tol_x: float = 1e-6, n_iter: int = 20
) -> TangentLossError:
    """The loss the monitor saw in its newest state: its time, mode and place, as the error to raise.

    Walks back through ``monitor.history`` to the newest state whose tangent is positive definite (inertia of a
    fresh factorization, Sylvester's law), then bisects the time to the next state, each trial a Runge-Kutta
    step from that state (:func:`fem2d.rk_step`, Newton tolerance ``tol_x``), to :data:`TANGENT_TIME_TOL`; the
    mode and place are those of the most negative eigenvalue at the first indefinite trial.
    """
    states = list(monitor.history)
    after = states[-1]
    before = None
    for state in reversed(states[:-1]):
        if _negative_count(problem, state) == 0:
            before = state
            break
        after = state
    scale = monitor.scale
    if before is None:
        t_loss = math.nan
        when = f"at or before t = {after.t:.4g} h (the earliest state kept)"
    else:
        lo, hi, factor = 0.0, after.t - before.t, fem2d.Factorization()
        with np.errstate(all="ignore"):
            while hi - lo > TANGENT_TIME_TOL:
                mid = 0.5 * (lo + hi)
                try:
                    trial = fem2d.rk_step(problem, before, mid, tol_x, n_iter, factor)[0]
                    fem2d.add_velocity(problem, trial, factor)
                except fem2d._NewtonFailure:
                    break
                if _negative_count(problem, trial) == 0:
                    lo = mid
                else:
                    hi, after = mid, trial
        t_loss = before.t + 0.5 * (lo + hi)
        when = (
            f"at t = {t_loss:.4g} h: an eigenvalue of the 2D tangent K = dR/dx changed sign (K positive definite at "
            f"{before.t + lo:.4g} h, not at {before.t + hi:.4g} h: the inertia of its factorization, bisected "
            f"between the monitored states at {before.t:.4g} and {states[-1].t:.4g} h)"
        )
    _, values, vectors, _ = _tangent_spectrum(problem, after)
    j = int(np.argmin(values))
    value_after, vector = float(values[j]), vectors[:, j]
    mode, kind, where = _eigenvector_shape(problem, after.x, vector)
    when += f"; the smallest eigenvalue there {value_after / scale:.3g} of K's largest diagonal entry"
    if kind == "border":
        message = (
            f"the border lost stability {when}; its eigenvector is a border mode, mode n = {mode} about the gap "
            f"centroid ({where}): the compressed border is unstable to border modes and the quasi-static equilibrium "
            f"is not unique beyond this time (a border_tension above the mode analysis' tau* stabilizes it)"
        )
    else:
        message = (
            f"the velocity problem lost stability {when}; its eigenvector is an interior mode ({where}; border "
            f"content n = {mode}): the quasi-static equilibrium is not unique beyond this time (the compressed "
            f"fibers soften the tissue with fiber_law 'paper'; use fiber_law='tension-only')"
        )
    return TangentLossError(message, t_loss, mode, kind)


def _output_targets(t_end: float, output_times, dt_output: float) -> np.ndarray:
    if output_times is None:
        n_out = int(math.floor(t_end / dt_output + 1e-9))
        targets = np.arange(n_out + 1) * dt_output
        if targets[-1] < t_end - 1e-9:
            targets = np.append(targets, t_end)
    else:
        targets = np.unique(np.asarray(output_times, dtype=float))
        if targets.size and (targets[0] < 0 or not np.all(np.isfinite(targets))):
            raise ParameterError("output_times must be finite and >= 0 h")
        targets = targets[targets <= t_end]
    return targets


def initial_equilibrium(problem: fem2d.Problem, tol: float, max_iter: int, factor: fem2d.Factorization) -> fem2d.State:
    """The equilibrium at t = 0 (G = I, `2DIC`): x = X unless a border tension pulls the border in.

    A strong tension (hundreds of mu um) moves the border by ~100 um at once, beyond Newton's reach from x = X
    where tension-only fibers sit at their kink; the tension is then applied by adaptive continuation: the
    fraction of it grows by the last successful increment, doubled after a success and halved (from the last
    equilibrium) after a failure, instead of restarting equal steps from x = X after each failure. An attempt
    fails after :data:`CONTINUATION_REFRESHES` fresh tangents (a diverging Newton iteration refreshes at every
    iteration: control-fiber at tau = 300 spent 18 factorizations on its failed first attempt).

    Raises:
        SolverError: No equilibrium with increments down to 1/1024 of the tension.
    """
    g0 = np.broadcast_to(np.eye(2), (problem.n_qp, 2, 2)).copy()
    tau, x = problem.border_tension, problem.points
    done, increment = 0.0, 1.0
    try:
        while done < 1.0:
            trial = min(1.0, done + increment)
            problem.border_tension = tau * trial
            factor.lu = None
            try:
                x = fem2d.equilibrium_state(problem, 0.0, g0, x, tol, max_iter, factor, CONTINUATION_REFRESHES).x
            except fem2d._NewtonFailure:
                increment /= 2
                if increment < 1 / 1024:
                    raise SolverError(
                        f"no equilibrium at t = 0 under the border tension {tau:g} mu um: Newton's method failed "
                        f"beyond {done * tau:.4g} mu um even with increments of {increment * 2 * tau:.3g} mu um"
                    ) from None
                continue
            done, increment = trial, 2 * increment
    finally:
        problem.border_tension = tau
    return fem2d.equilibrium_state(problem, 0.0, g0, x, tol, max_iter, factor)


class Stepper2D:
    """The 2D model advanced between output times (the shape of the solver contract's Stepper).

    ``advance(t_target)`` integrates with adaptive steps to ``t_target`` or stops at closure
    (returns True; ``t`` is then the closure time); ``state`` is the current solution.
    """

    def __init__(self, problem: fem2d.Problem, opts: dict[str, Any]) -> None:
        self.problem = problem
        self.opts = opts
        self.factor = fem2d.Factorization()
        self.state = initial_equilibrium(problem, opts["newton_tol"], int(opts["newton_iter"]), self.factor)
        try:
            fem2d.add_velocity(problem, self.state, self.factor)
        except fem2d._NewtonFailure:
            raise SolverError(
                "the velocity problem at t = 0 is singular: the tangent K = dR/dx could not be factorized"
            ) from None
        # border modes tracked: up to a quarter of the border points (the shortest resolved waves), at most 32
        n_modes = int(min(32, max(8, problem.border.size // 8)))
        mean0, self.speed0 = border_speed_modes(problem, self.state, n_modes)
        self.peak_speed = abs(mean0)  # largest mean inward border speed so far (the runaway test's floor)
        self.fixed = opts["tol"] <= 0
        self.dt = opts["dt_max"] if self.fixed else opts["dt_initial"]
        self.closure_radius = problem.params.closure_radius_um
        self.areal_min = _min_areal_rate(problem, self.state)
        self.onset_time = 0.0 if self.areal_min < 0 else math.nan
        self.closure_time = math.nan
        self.n_steps = 0
        self.n_rejected = 0
        self.n_kink_events = 0
        p = problem.params
        self.kink_events = bool(opts["kink_events"]) and problem.tension_only and p.eta > 0
        self.monitor: TangentMonitor | None = None
        if opts["tangent_check"]:
            self.monitor = TangentMonitor(problem.n_free)
            for _ in range(TANGENT_START_ITERATIONS - 1):
                self.monitor.update(self.state.tangent, self._preconditioner())
            self._check_tangent(self.state)

    @property
    def t(self) -> float:
        return self.state.t

    @property
    def radius(self) -> float:
        """Equivalent radius sqrt(A / pi) of the gap now (um)."""
        return _equivalent_radius(self.problem, self.state.x)

    def advance(self, t_target: float, progress: Callable[[float, float], None] | None = None) -> bool:
        """Integrate to ``t_target``; True if the gap closed first (then ``t`` is the closure time).

        Raises:
            SolverError: breakdown (ellipticity, border modes, inverted mesh) or a collapsing step.
        """
        opts, problem = self.opts, self.problem
        tol_x, n_iter = opts["newton_tol"], int(opts["newton_iter"])
        while self.state.t < t_target - 1e-12:
            if self.n_steps >= opts["max_steps"]:
                raise SolverError(
                    f"the maximum number of time steps ({opts['max_steps']}) was exceeded at t = {self.t:.4g} h"
                )
            attempted = min(self.dt, opts["dt_max"], t_target - self.state.t)
            new, err, step = self._try_step(attempted, tol_x, n_iter)
            if new is None:
                continue
            try:
                fem2d.add_velocity(problem, new, self.factor)
            except fem2d._NewtonFailure:
                raise SolverError(
                    f"the velocity problem became singular at t = {new.t:.5g} h (equivalent radius "
                    f"{_equivalent_radius(problem, new.x):.4g} um): the tangent K = dR/dx could not be factorized; "
                    + _instability_text(problem, self.state)
                ) from None
            if self.monitor is not None:
                self._check_tangent(new)
            mean = _check_state(
                problem, new, opts["ellipticity_check"], self.speed0, 0.5 * self.peak_speed, opts["runaway_rate"]
            )
            self.peak_speed = max(self.peak_speed, abs(mean))
            self.n_steps += 1
            if _equivalent_radius(problem, new.x) <= self.closure_radius:
                try:
                    new = _closure_state(
                        problem, self.state, new, step, self.closure_radius, tol_x, n_iter, self.factor
                    )
                except fem2d._NewtonFailure as failure:
                    raise SolverError(
                        f"Newton's method for the equilibrium did not converge (last correction {failure.step:.3g} um) "
                        f"in the step from t = {self.t:.5g} h (equivalent radius {self.radius:.4g} um) re-taken to end "
                        f"at the closure radius {self.closure_radius:.4g} um; the step to t = {new.t:.5g} h had "
                        f"converged; " + _instability_text(problem, self.state)
                    ) from None
                self._track_onset(new)
                self.state, self.closure_time = new, new.t
                return True
            self._track_onset(new)
            self.state = new
            if not self.fixed:
                self.dt = step * min(5.0, max(0.2, 0.9 * max(err, 1e-12) ** (-1 / 3)))
                if step < attempted:  # ended at a kink crossing: resume with the step size that was tried
                    self.dt = max(self.dt, attempted)
            if progress is not None:
                progress(self.t, self.radius)
        return False

    def _preconditioner(self) -> Callable[[np.ndarray], np.ndarray]:
        lu = self.factor.lu
        assert lu is not None  # add_velocity leaves a factorization
        return lu.solve

    def _check_tangent(self, state: fem2d.State) -> None:
        """One :class:`TangentMonitor` iteration at an accepted state; raises TangentLossError on a loss."""
        monitor = self.monitor
        assert monitor is not None and state.tangent is not None  # add_velocity keeps the tangent
        if not monitor.due(state.t):
            state.tangent = None
            return
        monitor.history.append(state)
        if monitor.update(state.tangent, self._preconditioner()) < 0:
            raise locate_tangent_loss(self.problem, monitor, self.opts["newton_tol"], int(self.opts["newton_iter"]))
        if math.isnan(monitor.start_value):
            monitor.start_value = monitor.value
        if len(monitor.history) > 1:
            monitor.history[-2].tangent = None  # only the newest tangent is kept (the others are reassembled)

    def _try_step(self, step: float, tol_x: float, n_iter: int):
        """One attempted step: (new state, scaled error, its length), or (None, inf, step) after a rejection.

        With ``kink_events`` a step is shortened to the first kink crossing (:func:`locate_kink`) before its
        error is judged.
        """
        last_newton = math.nan
        try:
            new, err = fem2d.rk_step(self.problem, self.state, step, tol_x, n_iter, self.factor)
            if self.kink_events:
                new, err, step, located = locate_kink(
                    self.problem, self.state, step, new, err, tol_x, n_iter, self.factor
                )
                self.n_kink_events += located
            err = 0.0 if self.fixed else err / self.opts["tol"]
        except fem2d._NewtonFailure as failure:
            new, err, last_newton = None, math.inf, failure.step
        if err <= 1.0:
            return new, err, step
        self.n_rejected += 1
        self.dt = step * (0.25 if new is None else max(0.2, 0.9 * err ** (-1 / 3)))
        if self.dt < 1e-4:
            why = (
                f"Newton's method for the equilibrium did not converge (last correction {last_newton:.3g} um)"
                if new is None
                else "the error estimate did not fall below the tolerance"
            )
            raise SolverError(
                f"the time step fell below 1e-4 h at t = {self.t:.5g} h (equivalent radius {self.radius:.4g} um): "
                f"{why}; " + _instability_text(self.problem, self.state)
            )
        return None, math.inf, step

    def _track_onset(self, new: fem2d.State) -> None:
        """First time the areal rate turns negative somewhere (linear in time between steps)."""
        areal = _min_areal_rate(self.problem, new)
        if math.isnan(self.onset_time) and areal < 0 <= self.areal_min:
            self.onset_time = self.state.t + (new.t - self.state.t) * self.areal_min / (self.areal_min - areal)
        self.areal_min = areal


def run2d(
    params: Params,
    gap,
    *,
    outer=None,
    t_end: float = 48.0,
    fibers: str = "border",
    output_times: Sequence[float] | None = None,
    dt_output: float = 0.5,
    progress: Callable[[float, float], None] | None = None,
    raise_on_failure: bool = True,
    mesh: geometry.Mesh | None = None,
    **options: Any,
) -> Run2D:
    """Integrate the 2D model from F_e = I (`2DIC`) until closure or ``t_end``.

    Args:
        params: Model parameters (``border_tension`` and ``fiber_law`` honoured when present).
        gap: A :mod:`woundflow.geometry` gap shape.
        outer: Outer boundary (default: circle of ``params.r_out`` about the gap centroid).
        t_end: Final time (h).
        fibers: ``"border"`` or ``"radial"`` fiber normals.
        output_times: Output times (h); default every ``dt_output``. The closure time is appended.
        progress: Called as ``progress(t, equivalent_radius)`` after each step.
        raise_on_failure: If False, a breakdown ends the run and is reported in ``Run2D.failure``
            with the frames up to it; if True it raises.
        mesh: A prepared mesh (else built from gap/outer and ``resolution``).
        **options: See :data:`DEFAULTS_2D`.

    Raises:
        SolverError: Loss of ellipticity, mesh degeneration, Newton failure or a collapsing step;
            the message says when, where and why.
    """
    opts = check_options(options)
    if fibers not in FIBERS:
        raise ParameterError(f"unknown fibers {fibers!r}; choose one of {', '.join(FIBERS)}")
    if not (t_end > 0) or not math.isfinite(t_end):
        raise ParameterError(f"t_end must be a finite time > 0 h, got {t_end!r}")
    if mesh is None:
        mesh = make_mesh(params, gap, outer, **_mesh_options(opts))
    problem = fem2d.build_problem(params, mesh, fibers, int(opts["order"]))
    targets = list(_output_targets(t_end, output_times, dt_output))
    result = Run2D(problem)
    stepper = Stepper2D(problem, opts)

    def record(s: fem2d.State) -> None:
        assert s.v is not None  # the stepper's state is always an accepted one (with its velocity)
        result.time.append(s.t)
        result.x.append(s.x.copy())
        result.v.append(s.v.copy())
        result.g.append(s.g.copy())
        result.sigma.append(s.sigma.copy())

    if targets and targets[0] == 0.0:
        record(stepper.state)
        targets.pop(0)
    try:
        for t_target in targets + ([t_end] if not targets or targets[-1] < t_end else []):
            closed = stepper.advance(t_target, progress)
            if closed or t_target in targets:
                record(stepper.state)
            if closed:
                break
    except SolverError as exc:
        if raise_on_failure:
            raise
        result.failure = str(exc)
    result.closure_time, result.onset_time = stepper.closure_time, stepper.onset_time
    result.n_steps, result.n_rejected, result.n_factor = stepper.n_steps, stepper.n_rejected, stepper.factor.n_factor
    result.n_kink_events = stepper.n_kink_events
    return result


def kink_excess(problem: fem2d.Problem, x: np.ndarray, g: np.ndarray) -> np.ndarray:
    """I_k - 1 = F_e^T F_e : H - 1 at every quadrature point (the tension-only fiber law's kink is at 0)."""
    fe = fem2d.mul2(problem.deformation(x), fem2d.inv2(g))
    return np.einsum("qki,qkj,qij->q", fe, fe, problem.fiber_h) - 1.0


def locate_kink(problem, state, step, new, err, tol_x, n_iter, factor):
    """Shorten a step to the first crossing of the tension-only fibers' kink I_k = 1 (event location).

    The 2D analogue of :func:`woundflow.solvers.kernel.locate_kink`: the stress is continuous at the kink
    but its derivative jumps, so dG/dt has a kink in time where a quadrature point crosses and a
    Runge-Kutta step across it commits a local error O(dt^2) (order 2 instead of 3). The step is
    bracketed by its length (``lo``: no point changed side, ``hi``: one did), each trial a step from
    the start; the crossing is extrapolated from one side (secant through the last two trials on a
    side, else the chord), each trial aimed half the tolerance past it, until the points past the kink
    are within :data:`KINK_TOL` of it or the step kept overshoots the crossing by less than
    :data:`KINK_STEP_TOL` of the step. Points starting within :data:`KINK_TOL` of the kink are not
    events. The cost is a few trial steps per distinct crossing time (docs/well-posedness.md).

    Returns:
        (kept state, its error norm, its length, whether the step was shortened). A trial whose
        equilibrium fails ends the search with the shortest step past the crossing found so far.
    """
    g0 = kink_excess(problem, state.x, state.g)
    settled = np.abs(g0) > KINK_TOL
    side0 = g0 > 0.0
    g_hi = kink_excess(problem, new.x, new.g)
    if not np.any(settled & ((g_hi > 0.0) != side0)):
        return new, err, step, False
    lo, hi, g_lo = 0.0, step, g0
    t_prev, g_prev = 0.0, g0  # the trial before lo (the start while lo = 0)
    t_after, g_after = -1.0, g_hi  # the trial before hi on its side (none yet: -1)
    with np.errstate(divide="ignore", invalid="ignore"):
        for _ in range(60):
            past = settled & ((g_hi > 0.0) != side0)
            chord = lo + (hi - lo) * g_lo / (g_lo - g_hi)
            use_lo = (lo > t_prev) & (g_lo != g_prev)
            use_hi = ~use_lo & (t_after > hi) & (g_after != g_hi) & ((g_after > 0.0) == (g_hi > 0.0))
            guess = np.where(
                use_lo,
                lo - g_lo * (lo - t_prev) / (g_lo - g_prev),
                np.where(use_hi, hi - g_hi * (hi - t_after) / (g_hi - g_after), chord),
            )
            crossing = float(np.min(guess[past]))
            two_sided = bool(np.any((use_lo | use_hi)[past]))
            if np.max(np.abs(g_hi[past])) <= KINK_TOL or hi - lo <= KINK_STEP_TOL * step:
                break
            if two_sided and lo <= crossing <= hi and hi - crossing <= KINK_STEP_TOL * step:
                break
            trial = crossing + 0.5 * KINK_STEP_TOL * step  # aimed just past it, so that it becomes hi
            if not lo < trial < hi:
                trial = 0.5 * (lo + hi)
            try:
                cand, err_c = fem2d.rk_step(problem, state, trial, tol_x, n_iter, factor)
            except fem2d._NewtonFailure:
                break
            g = kink_excess(problem, cand.x, cand.g)
            if np.any(settled & ((g > 0.0) != side0)):
                t_after, g_after = hi, g_hi
                hi, g_hi, new, err = trial, g, cand, err_c
            else:
                t_prev, g_prev = lo, g_lo
                lo, g_lo = trial, g
    return new, err, hi, True


def _closure_state(problem, old, new, step, closure_r, tol_x, n_iter, factor) -> fem2d.State:
    """Re-take the last step so that it ends at equivalent radius = closure radius (secant on the area).

    Raises:
        fem2d._NewtonFailure: An equilibrium of a re-taken step did not converge (the caller reports it).
    """
    target = math.pi * closure_r**2
    lo, a_lo, hi, a_hi = 0.0, problem.gap_area(old.x), step, problem.gap_area(new.x)
    for _ in range(8):
        trial = lo + (hi - lo) * (a_lo - target) / (a_lo - a_hi)
        cand, _ = fem2d.rk_step(problem, old, trial, tol_x, n_iter, factor)
        fem2d.add_velocity(problem, cand, factor)
        area = problem.gap_area(cand.x)
        if abs(area - target) <= 1e-6 * target:
            return cand
        if area > target:
            lo, a_lo = trial, area
        else:
            hi, a_hi, new = trial, area, cand
    return new


def resolve_shapes(params: Params, gap, outer):
    """Gap and outer boundary objects from shapes or their string forms (``circle``: radius r0)."""
    if gap is None:
        gap = geometry.Circle(params.r0)
    if isinstance(gap, str):
        gap = geometry.parse_gap(gap, params.r0)
    if isinstance(outer, str):
        outer = geometry.parse_outer(outer, params.r_out)
    shapes = (geometry.Circle, geometry.Ellipse, geometry.FourierCircle, geometry.Polygon)
    if not isinstance(gap, shapes):
        raise ParameterError(f"gap must be a woundflow.geometry shape or its string form, got {type(gap).__name__}")
    if outer is not None and not isinstance(outer, (geometry.OuterCircle, geometry.Rectangle, geometry.Polygon)):
        raise ParameterError(
            f"outer must be OuterCircle, Rectangle or Polygon (or a string), got {type(outer).__name__}"
        )
    return gap, outer


#: Options of the registered method "fem2d" besides the numerical ones (shape and fibers of the run).
_RUN_OPTIONS: dict[str, Any] = dict(gap="circle", outer=None, fibers="border", on_breakdown="raise")


class _ContractStepper(base.Stepper):
    """:class:`Stepper2D` in the solver contract's shape; frames are (x, v, G, sigma) at the nodes/points.

    With ``on_breakdown="truncate"`` a breakdown ends the run like a closure would (the last frame is the
    last accepted state), its message kept in :attr:`failure`; the closure time stays NaN.
    """

    def __init__(self, stepper: Stepper2D, truncate: bool) -> None:
        self.inner = stepper
        self.X = stepper.problem.points
        self.truncate = truncate
        self.failure: str | None = None
        self.error: SolverError | None = None

    @property
    def t(self) -> float:
        return self.inner.t

    @property
    def R(self) -> float:
        return self.inner.radius

    def advance(self, t_target: float) -> bool:
        try:
            return self.inner.advance(t_target)
        except SolverError as exc:
            if not self.truncate:
                raise
            self.failure, self.error = str(exc), exc
            return True

    def frame(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        s = self.inner.state
        assert s.v is not None  # the stepper's state is always an accepted one (with its velocity)
        return s.x.copy(), s.v.copy(), s.g.copy(), s.sigma.copy()

    def outcomes(self) -> dict[str, float]:
        inner = self.inner
        return dict(
            closure_time=inner.closure_time,
            onset_time=inner.onset_time,
            onset_X=math.nan,
            onset_radius=math.nan,
            n_steps=inner.n_steps,
            n_rejected=inner.n_rejected,
        )


@base.register_method
class FEM2D(base.SolverMethod):
    """The 2D finite-element method in the solver contract: ``woundflow.simulate(p, method="fem2d", gap=...)``."""

    name = "fem2d"
    options = {**DEFAULTS_2D, **_RUN_OPTIONS}

    def check(self, options: dict[str, Any]) -> dict[str, Any]:
        numeric = check_options({k: v for k, v in options.items() if k in DEFAULTS_2D})
        if options["fibers"] not in FIBERS:
            raise ParameterError(f"unknown fibers {options['fibers']!r}; choose one of {', '.join(FIBERS)}")
        if options["on_breakdown"] not in ("raise", "truncate"):
            raise ParameterError(f"on_breakdown must be 'raise' or 'truncate', got {options['on_breakdown']!r}")
        return {**options, **numeric}

    def start(self, params: Params, t_end: float, options: dict[str, Any]) -> base.Stepper:
        gap, outer = resolve_shapes(params, options["gap"], options["outer"])
        mesh = make_mesh(params, gap, outer, **_mesh_options(options))
        problem = fem2d.build_problem(params, mesh, options["fibers"], int(options["order"]))
        self._last = (problem, gap, outer)  # read by fields() of the same run
        numeric = {k: options[k] for k in DEFAULTS_2D}
        return _ContractStepper(Stepper2D(problem, numeric), options["on_breakdown"] == "truncate")

    def settings(self, options: dict[str, Any]) -> dict[str, Any]:
        out = super().settings({k: v for k, v in options.items() if k in DEFAULTS_2D or k == "fibers"})
        problem, gap, outer = self._last
        kind = "polar" if problem.mesh.polar is not None else "triangle"
        out.update(
            gap=gap.describe(),
            outer=(outer or geometry.default_outer(problem.params.r_out)).describe(),
            meshing=kind,
            resolution=float(options["resolution"] if options["resolution"] is not None else RESOLUTION[kind]),
            n_cells=int(problem.mesh.triangles.shape[0]),
            n_nodes=int(problem.points.shape[0]),
            border_tension=float(problem.border_tension),
            fiber_law="tension-only" if problem.tension_only else "paper",
        )
        return out

    def fields(self, params: Params, raw: base.RawRun, attrs: dict[str, Any]):
        from woundflow.fields2d import build_dataset_2d

        problem = self._last[0]
        run = Run2D(problem, time=list(raw.time), x=list(raw.r), v=list(raw.v), g=list(raw.f_er), sigma=list(raw.f_eth))
        return build_dataset_2d(run, params, attrs)


def simulate2d(
    params: Params,
    gap=None,
    *,
    outer=None,
    t_end: float = 48.0,
    resolution: float | None = None,
    fibers: str = "border",
    output_times: Sequence[float] | None = None,
    progress: bool | Callable[[float, float], None] = False,
    dt_output: float = 0.5,
    on_breakdown: str = "raise",
    **options: Any,
):
    """Solve the 2D model (`2Dsystem`, `2DIC`, `2DBC`) for any gap shape; returns an ``xarray.Dataset``.

    The same as ``woundflow.simulate(params, t_end, method="fem2d", gap=gap, ...)``: the solver contract
    (option checks, output times, progress, Dataset attributes) with the 2D fields.

    Args:
        params: Model parameters (``border_tension`` and ``fiber_law`` are honoured when present).
        gap: A :mod:`woundflow.geometry` shape or its string form (default: circle of radius r0).
        outer: Outer boundary (v = 0); default a circle of radius r_out about the gap centroid.
        t_end: Final time (h) if the gap has not closed before.
        resolution: Element size along the gap border at t = 0 (um); default :data:`RESOLUTION` of the mesh kind
            (60 um for the polar mesh of a circle, ellipse or Fourier gap, 25 um for triangle meshes).
        fibers: ``"border"`` (normal of the distance to the initial border) or ``"radial"``.
        output_times: Output times (h); default every ``dt_output``; the first frame is t = 0 with
            the instantaneous elastic velocity, the last the closure (equivalent radius = closure_radius).
        progress: True for a progress bar on stderr, or a callable ``f(t, equivalent_radius)``.
        dt_output: Output interval (h) when ``output_times`` is None.
        on_breakdown: ``"raise"`` (a :class:`SolverError` saying when, where and why) or ``"truncate"``
            (return the frames before the breakdown, with its message in ``attrs["breakdown"]``).
        **options: Numerical settings, see :data:`DEFAULTS_2D`.

    Returns:
        The Dataset of :mod:`woundflow.fields2d` with ``closure_time`` and ``onset_time`` attributes.
    """
    import time as _time

    if not isinstance(params, Params):
        raise ParameterError(f"params must be a woundflow.Params, got {type(params).__name__}")
    solver = base.get_method("fem2d")
    gap, outer = resolve_shapes(params, gap, outer)
    run_options = dict(gap=gap, outer=outer, fibers=fibers, on_breakdown=on_breakdown, **options)
    if resolution is not None:
        run_options["resolution"] = resolution
    started = _time.perf_counter()
    opts = base.check_options(solver, run_options)
    targets = base.output_times(t_end, output_times, dt_output)
    stepper = solver.start(params, float(t_end), opts)
    with base.progress_tracker(progress, t_end, desc="simulate2d") as tracker:
        raw = base.run_stepper(stepper, targets, float(t_end), tracker)
    attrs = base.dataset_attrs(solver, opts, t_end, raw, _time.perf_counter() - started)
    attrs["solver"] = "fem2d"
    if isinstance(stepper, _ContractStepper) and stepper.failure:  # FEM2D.start makes a _ContractStepper
        attrs["breakdown"] = stepper.failure
        if isinstance(stepper.error, TangentLossError):
            error = stepper.error
            attrs.update(breakdown_time=error.time, breakdown_mode=error.mode, breakdown_kind=error.kind)
    return solver.fields(params, raw, attrs)
