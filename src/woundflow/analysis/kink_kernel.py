"""Compiled loop of :func:`woundflow.analysis.material_points.kink_correction`, one source for two backends.

The singularity subtraction at a kink of a sampled field (the tension-only fibers' kink I_k = 1, where the
slopes of v and its sub-flows jump): per kink a few 4 x 4 solves and one pass over the weight matrix, a few
microseconds compiled where the same steps in NumPy calls cost tens (the fits sample one frame per data time).

Backends (:mod:`woundflow.solvers.backends`): imported normally the loop runs interpreted (a reference);
:func:`load_backend` compiles it with numba.
"""

from __future__ import annotations

from types import ModuleType

import numpy as np

from woundflow.solvers import backends

__all__ = ["KINK_DEGREE", "correction", "load_backend"]

_jit = backends.jit_decorator(globals())

#: Degree of the two sides' polynomials at a kink (and the highest derivative jump subtracted).
KINK_DEGREE = 3


@_jit
def _taylor(X, values, first, stop, at, out):
    """out[j, f] = d^j/dX^j at ``at`` of the polynomial through ``values[f]`` at the nodes ``first:stop`` (1 to
    KINK_DEGREE + 1 of them; the derivatives beyond its degree are 0): Gaussian elimination with partial pivoting
    of its Vandermonde system in X - at."""
    count = stop - first
    m = values.shape[0]
    A = np.empty((count, count))
    B = np.empty((count, m))
    for i in range(count):
        s = X[first + i] - at
        power = 1.0
        for j in range(count):
            A[i, j] = power
            power *= s
        for f in range(m):
            B[i, f] = values[f, first + i]
    for col in range(count):
        pivot = col
        for i in range(col + 1, count):
            if abs(A[i, col]) > abs(A[pivot, col]):
                pivot = i
        if pivot != col:
            for j in range(count):
                A[col, j], A[pivot, j] = A[pivot, j], A[col, j]
            for f in range(m):
                B[col, f], B[pivot, f] = B[pivot, f], B[col, f]
        for i in range(col + 1, count):
            factor = A[i, col] / A[col, col]
            for j in range(col, count):
                A[i, j] -= factor * A[col, j]
            for f in range(m):
                B[i, f] -= factor * B[col, f]
    out[:] = 0.0
    factorial = 1.0
    for i in range(count - 1, -1, -1):
        for f in range(m):
            total = B[i, f]
            for j in range(i + 1, count):
                total -= A[i, j] * B[j, f]
            B[i, f] = total / A[i, i]
    for j in range(count):
        if j > 1:
            factorial *= j
        for f in range(m):
            out[j, f] = B[j, f] * factorial


@_jit
def correction(X, values, points, W, kinks, out):
    """Add to ``out`` (m, n_points) what corrects the one spline ``W @ values`` at the sorted ``kinks``.

    At each kink X_k the jumps J_j of the field's derivatives j = 1 .. degree are those of the two sides'
    polynomials through the nearest KINK_DEGREE + 1 nodes each, not beyond the neighbouring kinks (degree:
    one less than the fewer nodes of a side, at least 1; with one node a side's slope comes from the other
    side's value at X_k); out -= sum_j J_j (W psi_j(X) - psi_j(points)), psi_j = (X - X_k)_+^j / j!.

    Args:
        X: Node coordinates, increasing, (nx,).
        values: Nodal values of the fields, (m, nx).
        points: The sample points, (n_points,).
        W: The one spline's weights, (n_points, nx).
        kinks: The kinks' positions, finite and increasing.
        out: (m, n_points), added to.
    """
    nx = X.shape[0]
    m = values.shape[0]
    span = KINK_DEGREE + 1
    below = np.searchsorted(X, kinks, side="left")  # nodes [0, below) lie left of the kink
    above = np.searchsorted(X, kinks, side="right")  # nodes [above, nx) right of it
    lo = np.empty((span, m))
    hi = np.empty((span, m))
    weights = np.empty(points.shape[0])
    for i in range(kinks.shape[0]):
        at = kinks[i]
        first = max(above[i - 1] if i > 0 else 0, below[i] - span)
        stop = min(below[i + 1] if i + 1 < kinks.shape[0] else nx, above[i] + span)
        n_left = below[i] - first
        n_right = stop - above[i]
        if min(n_left, n_right) == 0 or n_left + n_right < 3:
            continue
        _taylor(X, values, first, below[i], at, lo)
        _taylor(X, values, above[i], stop, at, hi)
        if n_left == 1:
            for f in range(m):
                lo[1, f] = (hi[0, f] - lo[0, f]) / (at - X[first])
        if n_right == 1:
            for f in range(m):
                hi[1, f] = (hi[0, f] - lo[0, f]) / (X[stop - 1] - at)
        degree = max(1, min(n_left, n_right) - 1)
        factorial = 1.0
        for j in range(1, degree + 1):
            factorial *= j
            for p in range(points.shape[0]):
                total = 0.0
                for n in range(above[i], nx):
                    total += W[p, n] * (X[n] - at) ** j
                s = points[p] - at
                if s > 0.0:
                    total -= s**j
                weights[p] = total / factorial
            for f in range(m):
                jump = hi[j, f] - lo[j, f]
                for p in range(points.shape[0]):
                    out[f, p] -= jump * weights[p]


def load_backend(name: str) -> ModuleType:
    """This kernel built for backend ``name`` (``"numba"`` or ``"numpy"``)."""
    return backends.load_backend(__name__, name)
