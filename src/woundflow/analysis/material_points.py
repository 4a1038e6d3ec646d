"""Material points of the paper's concentric layers, and sampling fields at them."""

from __future__ import annotations

import functools

import numpy as np
from scipy.interpolate import CubicSpline

from woundflow.errors import ParameterError

__all__ = ["layer_model_points", "sample_at_material_points", "spline_weights"]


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


def sample_at_material_points(X_nodes: np.ndarray, values: np.ndarray, X_points: np.ndarray) -> np.ndarray:
    """Interpolate nodal fields (..., nx) given on material nodes at material points.

    Cubic splines in X (not-a-knot) keep the interpolation error (O(h^4)) well below
    the solvers' second-order discretization error.

    Returns:
        Array of shape (..., len(X_points)).
    """
    X_nodes = np.asarray(X_nodes, dtype=float)
    X_points = np.asarray(X_points, dtype=float)
    _check_inside(X_nodes, X_points)
    return CubicSpline(X_nodes, np.asarray(values, dtype=float), axis=-1)(X_points)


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
