"""Compiled assembly loop of the 2D solver's tangent (:mod:`woundflow.solvers.fem2d`), one source for two backends.

:func:`stiffness_data` contracts dP/dF at every quadrature point with the shape-function gradients and adds each
entry of the element matrix straight into the data array of the tangent's fixed CSC pattern, through a precomputed
slot per (quadrature point, row dof, column dof). This replaces two batched products, a transposed copy of the
(n_qp, 12, 12) element matrices and a ``bincount`` over them (a measured 60 % of the assembly, docs/2d.md).

Backends (:mod:`woundflow.solvers.backends`): imported normally the loop runs interpreted (a reference, for tests
on small meshes); :func:`load_backend` compiles it with numba.
"""

from __future__ import annotations

from types import ModuleType

import numpy as np

from woundflow.solvers import backends

__all__ = ["stiffness_data", "load_backend"]

_jit = backends.jit_decorator(globals())


@_jit
def stiffness_data(dpdf, grad, weight, slot, out):
    """out[slot[q, 2a + i, 2b + k]] += w_q sum_{J, L} dN_a/dX_J dP_iJ/dF_kL dN_b/dX_L (out zeroed first).

    Args:
        dpdf: dP_iJ/dF_kL per quadrature point, (n_qp, 2, 2, 2, 2).
        grad: dN_a/dX_J per quadrature point, (n_qp, n_node_el, 2).
        weight: Quadrature weight x reference area, (n_qp,).
        slot: Index into ``out`` of each element-matrix entry, -1 for a fixed dof, (n_qp, 2 n_node_el, 2 n_node_el).
        out: The CSC data array, overwritten.
    """
    n_qp, n_node = grad.shape[0], grad.shape[1]
    out[:] = 0.0
    tmp = np.empty((n_node, 2, 2, 2))
    for q in range(n_qp):
        w = weight[q]
        for a in range(n_node):
            g0 = w * grad[q, a, 0]
            g1 = w * grad[q, a, 1]
            for i in range(2):
                for k in range(2):
                    for m in range(2):
                        tmp[a, i, k, m] = g0 * dpdf[q, i, 0, k, m] + g1 * dpdf[q, i, 1, k, m]
        for a in range(n_node):
            for i in range(2):
                row = 2 * a + i
                for b in range(n_node):
                    h0 = grad[q, b, 0]
                    h1 = grad[q, b, 1]
                    for k in range(2):
                        s = slot[q, row, 2 * b + k]
                        if s >= 0:
                            out[s] += tmp[a, i, k, 0] * h0 + tmp[a, i, k, 1] * h1


def load_backend(name: str) -> ModuleType:
    """This kernel built for backend ``name`` (``"numba"`` or ``"numpy"``)."""
    return backends.load_backend(__name__, name)
