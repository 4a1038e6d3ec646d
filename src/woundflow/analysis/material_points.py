"""Material points of the paper's concentric layers, and sampling fields at them."""

from __future__ import annotations

import functools

import numpy as np
from scipy.interpolate import CubicSpline

from woundflow.errors import ParameterError

__all__ = [
    "KINK_SAMPLING",
    "kink_correction",
    "kink_positions",
    "layer_model_points",
    "sample_at_material_points",
    "spline_weights",
]


def layer_model_points(r0: float, n_layers: int = 10, thickness: float = 50.0) -> np.ndarray:
    """Initial radii of the layers' model points (um), layer 1 at the front.

    The model point of layer i is the material point whose initial radius is the
    area-weighted mean initial radius of the band [a, b] = [r0 + (i-1) w, r0 + i w]:
    X_i = (2/3) (b^3 - a^3) / (b^2 - a^2), the mean radius of cells spread uniformly.

    Args:
        r0: Initial gap radius (um), > 0.
        n_layers: Number of layers, >= 1.
        thickness: Layer width w (um), > 0.
    """
    if not (r0 > 0):
        raise ParameterError(f"r0 must be > 0 um, got {r0!r}")
    if int(n_layers) != n_layers or n_layers < 1:
        raise ParameterError(f"n_layers must be an integer >= 1, got {n_layers!r}")
    if not (thickness > 0):
        raise ParameterError(f"layer thickness must be > 0 um, got {thickness!r}")
    inner = r0 + thickness * np.arange(int(n_layers))
    outer = inner + thickness
    return (2.0 / 3.0) * (outer**3 - inner**3) / (outer**2 - inner**2)


def _check_inside(X_nodes: np.ndarray, X_points: np.ndarray) -> None:
    if X_points.size and (X_points.min() < X_nodes[0] or X_points.max() > X_nodes[-1]):
        raise ParameterError(
            f"material points must lie in [{X_nodes[0]:g}, {X_nodes[-1]:g}] um, "
            f"got [{X_points.min():g}, {X_points.max():g}]"
        )


def kink_positions(
    X_nodes: np.ndarray, r: np.ndarray, f_er: np.ndarray, f_eth: np.ndarray, k_h: float, backend: str = "numba"
) -> np.ndarray:
    """X of the tension-only fibers' kink I_k = 1 inside the elements of each frame, from nodal fields.

    The kink's position is the one the Lagrangian velocity solve uses (:func:`woundflow.solvers.kernel.
    kink_roots`, from I_k - 1 at the element midpoints), to O(h^2): the inelastic log-stretches are
    recovered at the nodes from f_er = (dr/dX) exp(-a) (the run's own derivative, so that its error
    across the kink cancels) and f_eth = (r/X) exp(-b), and averaged to the midpoints; the front
    node, whose f_er is the border condition's, is left out.

    Args:
        X_nodes: Material coordinates of the nodes (um), shape (nx,), nx >= 4.
        r, f_er, f_eth: Nodal radius (um) and elastic stretches, shape (..., nx).
        k_h: The fibers' hoop weight.
        backend: The kernel's backend that locates the roots (``"numba"``: a hundredth of the
            interpreted loop's cost per frame; ``"numpy"``).

    Returns:
        Array (..., nx - 1): the kink's X in an element, NaN in the others.
    """
    from woundflow.fields import derivative_along
    from woundflow.solvers.lagrangian import get_kernel

    kernel = get_kernel(backend)

    X = np.asarray(X_nodes, dtype=float)
    r = np.asarray(r, dtype=float)
    a = np.log(derivative_along(r, X) / np.asarray(f_er, dtype=float))
    b = np.log(r / X / np.asarray(f_eth, dtype=float))
    a[..., 0] = a[..., 1] + (a[..., 1] - a[..., 2]) * (X[1] - X[0]) / (X[2] - X[1])
    a_mid = 0.5 * (a[..., 1:] + a[..., :-1])
    b_mid = 0.5 * (b[..., 1:] + b[..., :-1])
    frames = r.reshape(-1, X.size)
    out = np.empty((frames.shape[0], X.size - 1))
    for i, (r_i, a_i, b_i) in enumerate(
        zip(frames, a_mid.reshape(-1, X.size - 1), b_mid.reshape(-1, X.size - 1), strict=True)
    ):
        out[i] = kernel.kink_roots(np.ascontiguousarray(r_i), X, a_i.copy(), b_i.copy(), float(k_h))[0]
    return out.reshape(r.shape[:-1] + (X.size - 1,))


#: How :func:`sample_at_material_points` samples across kinks.
KINK_SAMPLING = ("piecewise", "subtract")


def sample_at_material_points(
    X_nodes: np.ndarray,
    values: np.ndarray,
    X_points: np.ndarray,
    kinks: np.ndarray | None = None,
    method: str = "piecewise",
) -> np.ndarray:
    """Interpolate nodal fields (..., nx) given on material nodes at material points.

    Cubic splines in X (not-a-knot) keep the interpolation error (O(h^4)) well below
    the solvers' second-order discretization error. A field whose slope jumps at a point
    inside an element (the tension-only fibers' kink: v, the sub-flows) would make a
    spline across it O(h) wrong there: with ``kinks`` the spline is piecewise, one through
    the nodes between two kinks each, used (extrapolated into the kink's element) up to
    the kinks (``method="piecewise"``), or the one spline corrected at the kinks
    (``method="subtract"``: :func:`kink_correction`).

    Args:
        X_nodes: Material coordinates of the nodes (um), shape (nx,).
        values: Nodal values, shape (..., nx).
        X_points: Material points (um) inside [X_nodes[0], X_nodes[-1]].
        kinks: Optional X of the kinks per frame, shape (..., m) (or broadcast to it: one row
            per time for several fields stacked in front), NaN where none (:func:`kink_positions`).
        method: ``"piecewise"`` or ``"subtract"`` (:data:`KINK_SAMPLING`), with ``kinks``.

    Returns:
        Array of shape (..., len(X_points)).
    """
    X_nodes = np.asarray(X_nodes, dtype=float)
    X_points = np.asarray(X_points, dtype=float)
    values = np.asarray(values, dtype=float)
    _check_inside(X_nodes, X_points)
    out = CubicSpline(X_nodes, values, axis=-1)(X_points)
    if kinks is None:
        return out
    kinks = np.asarray(kinks, dtype=float)
    kinks = np.broadcast_to(kinks, values.shape[:-1] + kinks.shape[-1:]).reshape(-1, kinks.shape[-1])
    flat_values = values.reshape(-1, X_nodes.size)
    flat_out = out.reshape(-1, X_points.size)
    # frames with the same kinks (the fields of one time) share their splines
    rows, group = np.unique(np.where(np.isfinite(kinks), kinks, np.inf), axis=0, return_inverse=True)
    if method not in KINK_SAMPLING:
        raise ParameterError(f"method must be one of {', '.join(KINK_SAMPLING)}, got {method!r}")
    for g, row in enumerate(rows):
        breaks = row[np.isfinite(row)]
        if breaks.size == 0:
            continue
        members = np.flatnonzero(group.ravel() == g)
        if method == "subtract":
            flat_out[members] += kink_correction(X_nodes, flat_values[members], X_points, breaks)
            continue
        edges = np.concatenate(([-np.inf], breaks, [np.inf]))
        for lo, hi in zip(edges[:-1], edges[1:], strict=True):
            nodes = (X_nodes > lo) & (X_nodes < hi)
            points = np.flatnonzero((X_points >= lo) & (X_points <= hi))
            if nodes.sum() >= 2 and points.size:
                spline = CubicSpline(X_nodes[nodes], flat_values[np.ix_(members, np.flatnonzero(nodes))], axis=-1)
                flat_out[np.ix_(members, points)] = spline(X_points[points])
    return flat_out.reshape(out.shape)


@functools.lru_cache(maxsize=16)
def _spline_weights(X_bytes: bytes, points_bytes: bytes) -> np.ndarray:
    X = np.frombuffer(X_bytes)
    weights = CubicSpline(X, np.eye(X.size), axis=0)(np.frombuffer(points_bytes))
    weights.flags.writeable = False
    return weights


def spline_weights(X_nodes: np.ndarray, X_points: np.ndarray) -> np.ndarray:
    """Matrix W such that ``W @ values`` samples nodal ``values`` at ``X_points`` as
    :func:`sample_at_material_points` does (the not-a-knot cubic spline is linear in the values).

    One matrix per mesh (cached) instead of one spline per frame: what a fit evaluating many
    frames of the same mesh needs. Shape (len(X_points), len(X_nodes)).
    """
    X_nodes = np.ascontiguousarray(X_nodes, dtype=float)
    X_points = np.ascontiguousarray(X_points, dtype=float)
    _check_inside(X_nodes, X_points)
    return _spline_weights(X_nodes.tobytes(), X_points.tobytes())


def kink_correction(
    X_nodes: np.ndarray,
    values: np.ndarray,
    X_points: np.ndarray,
    kinks: np.ndarray,
    weights: np.ndarray | None = None,
    backend: str = "numba",
) -> np.ndarray:
    """What to add to the one spline across a frame's kinks, ``W @ values``, to sample it as if piecewise.

    Singularity subtraction: at a kink X_k inside an element the jumps J_j of the field's derivatives
    j = 1, 2, 3 are estimated from the two sides' polynomials through the four nearest nodes each
    (fewer near the ends or another kink: then only the jumps up to the lower degree; with one node a
    side's slope comes from the other side's value at X_k, the field being continuous); with
    psi_j = (X - X_k)_+^j / j!, ``W @ (f - sum_j J_j psi_j) + sum_j J_j psi_j`` samples a remainder whose
    jumps are the estimates' errors, O(h^(4-j)) in derivative j, which one spline interpolates to
    O(h^4) (``W @ f``: O(h)). The correction, ``-sum_j J_j (W psi_j(X_nodes) - psi_j(X_points))`` summed
    over the kinks, keeps the mesh's one weight matrix (:func:`spline_weights`) and costs a few
    4 x 4 solves per kink (a compiled loop, :mod:`woundflow.analysis.kink_kernel`).

    Args:
        X_nodes: Material coordinates of the nodes (um), shape (nx,).
        values: Nodal values of the fields of one frame, shape (m, nx) or (nx,).
        X_points: Material points (um) inside [X_nodes[0], X_nodes[-1]].
        kinks: The frame's kinks' X (um), NaN entries ignored (e.g. one row of :func:`kink_positions`).
        weights: ``spline_weights(X_nodes, X_points)`` if already at hand.
        backend: The loop's backend (:mod:`woundflow.analysis.kink_kernel`): ``"numba"`` (compiled) or
            ``"numpy"`` (interpreted).

    Returns:
        The correction, shape (m, len(X_points)) or (len(X_points),).
    """
    from woundflow.analysis import kink_kernel

    X = np.ascontiguousarray(X_nodes, dtype=float)
    points = np.ascontiguousarray(X_points, dtype=float)
    values = np.asarray(values, dtype=float)
    out = np.zeros((values.size // X.size, points.size))
    kinks = np.asarray(kinks, dtype=float).ravel()
    kinks = np.sort(kinks[np.isfinite(kinks)])
    if kinks.size:
        W = spline_weights(X, points) if weights is None else weights
        flat = np.ascontiguousarray(values.reshape(-1, X.size))
        kink_kernel.load_backend(backend).correction(X, flat, points, np.ascontiguousarray(W), kinks, out)
    return out.reshape(values.shape[:-1] + (points.size,))
