"""Finite-element kernel of the 2D solver (`2Dsystem`, `2DIC`, `2DBC`): total Lagrangian, P1 triangles.

Formulation. The reference configuration is the initial tissue domain (material points X). The
unknown is the current position x(X, t); the state is the inelastic deformation G at the
quadrature points, with F = grad_X x = F_e G. Along a material point the elastic dynamics of
`2Dsystem`, dF_e/dt = (L - Gamma) F_e with L = grad_x v, is exactly

    dG/dt = F_e^-1 Gamma(sigma) F,    Gamma = (gamma + zeta/6 tr sigma) I + (beta + zeta) sigma_D,

since dF/dt = L F; G(0) = I is `2DIC`. The equilibrium div_x sigma_|| = 0 (no thickness weight, as
in the radial reduction) is, pulled back to the reference domain,

    R(x; G) = int_Omega0 J sigma(F G^-1) F^-T : grad_X w dX + tau sum_border (dl/dx) w = 0,

with x = X on the outer boundary (v = 0) and the gap border traction-free apart from the line
tension tau (Young-Laplace: the variation of tau x border length). For a circular gap this is
the radial weak form int (r s_rr w' + s_thth r' w) dX of the Lagrangian radial solver.

Discretization. Linear (P1) triangles; F, G, H are constant per triangle (one quadrature point,
the 2D analogue of the radial solver's midpoint rule). The tangent dR/dx comes from complex-step
derivatives of the Piola stress (exact to rounding, no hand-derived second derivatives), sparse
assembly by a precomputed scatter pattern, SuperLU factorization. The velocity solves the
time-differentiated equilibrium K v = -dR/dG : dG/dt with the same K. Time: an embedded
Runge-Kutta pair (Bogacki-Shampine 3(2), FSAL) with error control on G; each stage solves the
equilibrium by Newton's method, warm-started with x + c dt v.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from woundflow import constitutive
from woundflow.errors import SolverError
from woundflow.geometry import Mesh, polygon_area
from woundflow.params import Params
from woundflow.solvers import fem2d_kernel

__all__ = ["Problem", "build_problem", "fiber_normals"]


def _kernel():
    """The compiled assembly loop (:mod:`woundflow.solvers.fem2d_kernel`, numba; built on first use)."""
    return fem2d_kernel.load_backend("numba")


_COMPLEX_STEP = 1e-30
#: Newton's chord iterations keep the factorization while each correction is at most this fraction of the last.
CHORD_CONTRACTION = 0.25
#: SuperLU's threshold for keeping a diagonal pivot (0: always, 1: partial pivoting).
PIVOT_THRESHOLD = 0.01
_EYE = np.eye(2)
_UNIT = np.zeros((4, 2, 2))
for _k in range(4):
    _UNIT[_k, _k // 2, _k % 2] = 1.0


def inv2(m: np.ndarray) -> np.ndarray:
    """Inverse of 2x2 matrices ``[..., 2, 2]``."""
    det = m[..., 0, 0] * m[..., 1, 1] - m[..., 0, 1] * m[..., 1, 0]
    out = np.empty_like(m)
    out[..., 0, 0] = m[..., 1, 1]
    out[..., 1, 1] = m[..., 0, 0]
    out[..., 0, 1] = -m[..., 0, 1]
    out[..., 1, 0] = -m[..., 1, 0]
    return out / det[..., None, None]


def det2(m: np.ndarray) -> np.ndarray:
    """Determinant of 2x2 matrices."""
    return m[..., 0, 0] * m[..., 1, 1] - m[..., 0, 1] * m[..., 1, 0]


def mul2(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Product of stacks of 2x2 matrices, entry by entry (2x faster than broadcasting, 4x than matmul for 2x2)."""
    a00, a01, a10, a11 = a[..., 0, 0], a[..., 0, 1], a[..., 1, 0], a[..., 1, 1]
    b00, b01, b10, b11 = b[..., 0, 0], b[..., 0, 1], b[..., 1, 0], b[..., 1, 1]
    out = np.empty(np.broadcast_shapes(a.shape, b.shape), dtype=np.result_type(a, b))
    out[..., 0, 0] = a00 * b00 + a01 * b10
    out[..., 0, 1] = a00 * b01 + a01 * b11
    out[..., 1, 0] = a10 * b00 + a11 * b10
    out[..., 1, 1] = a10 * b01 + a11 * b11
    return out


def cofactor2(m: np.ndarray) -> np.ndarray:
    """cof(F) = det(F) F^-T of 2x2 matrices (no division)."""
    out = np.empty_like(m)
    out[..., 0, 0] = m[..., 1, 1]
    out[..., 1, 1] = m[..., 0, 0]
    out[..., 0, 1] = -m[..., 1, 0]
    out[..., 1, 0] = -m[..., 0, 1]
    return out


def fiber_normals(points: np.ndarray, border_xy: np.ndarray, fibers: str) -> np.ndarray:
    """Unit fiber normal n at ``points`` (`fibers` = ``border`` or ``radial``).

    ``border``: the unit gradient of the distance to the initial gap border, (X - p)/|X - p| with p
    the nearest border point; ``radial``: the direction from the gap centroid. Both are e_r for a circle.
    """
    import shapely

    from woundflow.geometry import polygon_centroid

    if fibers == "radial":
        d = points - polygon_centroid(border_xy)
    else:
        ring = shapely.LinearRing(border_xy)
        pts = shapely.points(points)
        nearest = shapely.line_interpolate_point(ring, shapely.line_locate_point(ring, pts))
        d = points - shapely.get_coordinates(nearest)
    return d / np.linalg.norm(d, axis=1)[:, None]


def border_curve(ring: np.ndarray, refine: int = 8) -> np.ndarray:
    """The curved P2 border through ``ring`` (corner, midpoint, corner, ...; closed), ``refine`` points per edge.

    Each border edge is the parabola through its corners and midpoint (the elements' own edge). The fibers'
    normals and the 2D layers' distances are measured from it, not from the polygon of the corners: the
    direction to the nearest point of a chord deviates from the normal of the curve by up to half the chord's
    angle (pi / n_border, 0.034 rad for a 60 um border on an 850 um circle), which moved the t = 0 border speed
    of control-fiber by 1.1e-3 (0.05 um/h).
    """
    if ring.shape[0] % 2:
        return ring  # not corner/midpoint pairs: the polygon itself
    a, mid, b = ring[0::2], ring[1::2], np.roll(ring[0::2], -1, axis=0)
    s = (np.arange(refine) / refine)[None, :, None]
    curve = a[:, None] * (1 - s) * (1 - 2 * s) + mid[:, None] * 4 * s * (1 - s) + b[:, None] * s * (2 * s - 1)
    return curve.reshape(-1, 2)


def _p2_nodes(mesh: Mesh) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Edge-midpoint nodes: (points, 6-node elements, ordered border nodes, outer nodes).

    Element node order: corners 0, 1, 2, then the midpoints of edges 01, 12, 20.
    """
    tri = mesh.triangles
    n_vertex = mesh.points.shape[0]
    edges = np.sort(np.concatenate([tri[:, [0, 1]], tri[:, [1, 2]], tri[:, [2, 0]]]), axis=1)
    unique, inverse = np.unique(edges, axis=0, return_inverse=True)
    inverse = inverse.ravel()
    mid = 0.5 * (mesh.points[unique[:, 0]] + mesh.points[unique[:, 1]])
    points = np.concatenate([mesh.points, mid])
    ne = tri.shape[0]
    elements = np.column_stack([tri, n_vertex + inverse.reshape(3, ne).T])
    key = {tuple(e): n_vertex + k for k, e in enumerate(unique.tolist())}
    loop = mesh.border
    border_nodes = []
    for a, b in zip(loop, np.roll(loop, -1), strict=True):
        border_nodes += [a, key[(min(a, b), max(a, b))]]
    outer_set = set(mesh.outer.tolist())
    outer_mid = np.array(
        [n_vertex + k for k, (a, b) in enumerate(unique.tolist()) if a in outer_set and b in outer_set], dtype=np.int64
    )
    border = np.array(border_nodes)
    if mesh.polar is not None and mesh.param is not None:
        # polar mesh: every midpoint is the map's image of the parameter midpoint (angles unwrapped)
        pa, pb = mesh.param[unique[:, 0]], mesh.param[unique[:, 1]]
        dtheta = np.angle(np.exp(1j * (pb[:, 1] - pa[:, 1])))
        points[n_vertex:] = mesh.polar(0.5 * (pa[:, 0] + pb[:, 0]), pa[:, 1] + 0.5 * dtheta)
    else:
        for nodes, curve in ((border[1::2], mesh.gap_curve), (outer_mid, mesh.outer_curve)):
            if curve is not None and nodes.size:
                points[nodes] = _project(points[nodes], curve)
    return points, elements, border, np.concatenate([mesh.outer, outer_mid])


def _project(points: np.ndarray, curve: np.ndarray) -> np.ndarray:
    """Nearest points on a closed polyline."""
    import shapely

    ring = shapely.LinearRing(curve)
    return shapely.get_coordinates(
        shapely.line_interpolate_point(ring, shapely.line_locate_point(ring, shapely.points(points)))
    )


#: Quadrature on the reference triangle: (points (nq, 2), weights summing to 1).
_QUADRATURE = {
    1: (np.array([[1 / 3, 1 / 3]]), np.array([1.0])),
    2: (np.array([[1 / 6, 1 / 6], [2 / 3, 1 / 6], [1 / 6, 2 / 3]]), np.full(3, 1 / 3)),
}


def _shape_values(order: int, xi: np.ndarray) -> np.ndarray:
    """N_a at reference points (nq, nn)."""
    lam = np.column_stack([1 - xi[:, 0] - xi[:, 1], xi[:, 0], xi[:, 1]])
    if order == 1:
        return lam
    mids = [4 * lam[:, a] * lam[:, b] for a, b in ((0, 1), (1, 2), (2, 0))]
    return np.column_stack([lam * (2 * lam - 1)] + mids)


def _shape_gradients(order: int, xi: np.ndarray) -> np.ndarray:
    """d N_a / d(xi, eta) at reference points xi (nq, 2): (nq, nn, 2)."""
    if order == 1:
        return np.broadcast_to(np.array([[-1.0, -1.0], [1.0, 0.0], [0.0, 1.0]]), (xi.shape[0], 3, 2))
    lam = np.column_stack([1 - xi[:, 0] - xi[:, 1], xi[:, 0], xi[:, 1]])
    dlam = np.array([[-1.0, -1.0], [1.0, 0.0], [0.0, 1.0]])
    out = np.empty((xi.shape[0], 6, 2))
    for a in range(3):
        out[:, a] = (4 * lam[:, a] - 1)[:, None] * dlam[a]
    for k, (a, b) in enumerate(((0, 1), (1, 2), (2, 0))):
        out[:, 3 + k] = 4 * (lam[:, a, None] * dlam[b] + lam[:, b, None] * dlam[a])
    return out


@dataclass
class Problem:
    """Discrete 2D problem: nodes, quadrature-point operators, material data and the sparse pattern.

    Everything "per quadrature point" is indexed by q; ``qp_element[q]`` is its triangle.
    """

    params: Params
    mesh: Mesh  # the (vertex) mesh
    order: int
    points: np.ndarray  # (n_node, 2) all nodes (vertices, then edge midpoints for P2)
    elements: np.ndarray  # (ne, nn)
    border: np.ndarray  # ordered border nodes (P2: vertices and midpoints interleaved)
    qp_element: np.ndarray  # (nq,)
    qp_nodes: np.ndarray  # (nq, nn)
    grad: np.ndarray  # (nq, nn, 2) reference gradients of the shape functions
    weight: np.ndarray  # (nq,) quadrature weight x reference area
    fiber_h: np.ndarray  # (nq, 2, 2) structure tensor H
    tension_only: bool
    border_tension: float
    free: np.ndarray  # free dof indices (2 node + component)
    dof_to_free: np.ndarray  # (2 n_node,) index into free, -1 for fixed
    csc_indices: np.ndarray
    csc_indptr: np.ndarray
    border_edges: np.ndarray  # (nb, 2) consecutive border node pairs
    grad_matrix: sp.csr_matrix  # (2 nq, n_node): row J nq + q holds dN_a/dX_J at q, so F[:, :, J] = rows J @ x
    grad_matrix_t: sp.csr_matrix  # its transpose (the internal force's scatter)
    element_slot: np.ndarray  # (nq, 2 nn, 2 nn) int32: CSC data index of each element-matrix entry, -1 if fixed
    tension_slot: np.ndarray  # (nb, 16): CSC data index of the line tension's 2x2 blocks per border edge, -1 if fixed
    cache: dict = field(default_factory=dict)  # derived data of fixed inputs (the ellipticity check's reference)

    @property
    def n_free(self) -> int:
        return self.free.shape[0]

    @property
    def n_qp(self) -> int:
        return self.qp_element.shape[0]

    # --- kinematics and stress -------------------------------------------------------------
    def deformation(self, x: np.ndarray) -> np.ndarray:
        """F = grad_X x at the quadrature points, (nq, 2, 2) (x: (n_node, 2))."""
        # F_iJ = sum_a x_a,i dN_a/dX_J by one sparse product (5x faster than gathering x per element)
        return (self.grad_matrix @ x).reshape(2, -1, 2).transpose(1, 2, 0)

    def cauchy(self, fe: np.ndarray) -> np.ndarray:
        p = self.params
        return constitutive.planar_stress_tensor(fe, self.fiber_h, p.mu, p.eta, self.tension_only)

    def piola(self, f: np.ndarray, g_inv: np.ndarray) -> np.ndarray:
        """P = J sigma(F G^-1) F^-T = sigma cof(F) (real or complex F, G^-1)."""
        return mul2(self.cauchy(mul2(f, g_inv)), cofactor2(f))

    def piola_tangent(self, f: np.ndarray, g_inv: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """P and dP_iJ/dF_kL (nq, 2, 2, 2, 2) by complex-step differentiation."""
        fc = f[None].astype(complex) + 1j * _COMPLEX_STEP * _UNIT[:, None]
        pc = self.piola(fc, g_inv[None])
        d = np.moveaxis(pc.imag / _COMPLEX_STEP, 0, -1).reshape(f.shape + (2, 2))
        return pc[0].real, d

    # --- assembly ------------------------------------------------------------------------------
    def _internal_vector(self, piola: np.ndarray) -> np.ndarray:
        """int P : grad_X w dX as a nodal vector (2 n_node,): r_a,i = sum_q w_q P_iJ dN_a/dX_J."""
        weighted = (self.weight[:, None, None] * piola).transpose(2, 0, 1).reshape(-1, 2)  # row J nq + q, column i
        return (self.grad_matrix_t @ weighted).ravel()

    def residual(self, x: np.ndarray, g_inv: np.ndarray) -> np.ndarray:
        """Residual on the free dofs."""
        r = self._internal_vector(self.piola(self.deformation(x), g_inv))
        r += self._tension_vector(x)
        return r[self.free]

    def _tension_vector(self, x: np.ndarray) -> np.ndarray:
        out = np.zeros(2 * x.shape[0])
        if self.border_tension == 0.0:
            return out
        a, b = self.border_edges.T
        t = x[b] - x[a]
        t /= np.linalg.norm(t, axis=1)[:, None]
        for nodes, sign in ((a, -1.0), (b, 1.0)):
            for i in range(2):
                out += np.bincount(2 * nodes + i, sign * self.border_tension * t[:, i], minlength=out.shape[0])
        return out

    def _tension_blocks(self, x: np.ndarray) -> np.ndarray:
        """The line tension's stiffness per border edge: the (a, a), (b, b), (a, b), (b, a) 2x2 blocks, (nb, 16)."""
        a, b = self.border_edges.T
        t = x[b] - x[a]
        length = np.linalg.norm(t, axis=1)
        t /= length[:, None]
        block = self.border_tension * (_EYE - t[:, :, None] * t[:, None, :]) / length[:, None, None]
        return np.concatenate([block, block, -block, -block], axis=1).reshape(-1, 16)

    def tangent(self, x: np.ndarray, g_inv: np.ndarray) -> tuple[np.ndarray, sp.csc_matrix, np.ndarray]:
        """Residual (free dofs), tangent K = dR/dx (free x free, CSC) and dP/dF per quadrature point.

        K_q[a, i, b, k] = w_q sum_{J, L} dN_a/dX_J dP_iJ/dF_kL dN_b/dX_L is added into the fixed CSC pattern by the
        compiled loop of :mod:`woundflow.solvers.fem2d_kernel`; the line tension's blocks into the same pattern
        (consecutive border nodes share an element).
        """
        f = self.deformation(x)
        piola, dpdf = self.piola_tangent(f, g_inv)
        r = self._internal_vector(piola)
        data = np.empty(self.csc_indices.shape[0])
        _kernel().stiffness_data(dpdf, self.grad, self.weight, self.element_slot, data)
        if self.border_tension != 0.0:
            r += self._tension_vector(x)
            keep = self.tension_slot >= 0
            np.add.at(data, self.tension_slot[keep], self._tension_blocks(x)[keep])
        k = sp.csc_matrix((data, self.csc_indices, self.csc_indptr), shape=(self.n_free, self.n_free))
        return r[self.free], k, dpdf

    def rate_vector(self, x: np.ndarray, g_inv: np.ndarray, g_dot: np.ndarray) -> np.ndarray:
        """dR/dG : dG/dt on the free dofs (complex step along d(G^-1) = -G^-1 dG G^-1)."""
        direction = -mul2(mul2(g_inv, g_dot), g_inv)
        piola = self.piola(self.deformation(x).astype(complex), g_inv + 1j * _COMPLEX_STEP * direction)
        return self._internal_vector(piola.imag / _COMPLEX_STEP)[self.free]

    # --- the model's rates --------------------------------------------------------------------
    def inelastic_rate(self, x: np.ndarray, g: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """dG/dt = F_e^-1 Gamma(sigma) F and sigma, per quadrature point."""
        p = self.params
        f = self.deformation(x)
        fe = mul2(f, inv2(g))
        sigma = self.cauchy(fe)
        gamma = constitutive.inelastic_rate_tensor(sigma, p.gamma, p.beta, p.zeta)
        return mul2(mul2(inv2(fe), gamma), f), sigma

    def x_full(self, x_free: np.ndarray) -> np.ndarray:
        x = self.points.copy().ravel()
        x[self.free] = x_free
        return x.reshape(-1, 2)

    def gap_area(self, x: np.ndarray) -> float:
        """Area enclosed by the current border (um^2; P2: quadratic edges, exactly)."""
        pts = x[self.border]
        area = float(polygon_area(pts))
        if self.order == 2:
            p0, p1, p2 = pts[0::2], pts[1::2], np.roll(pts[0::2], -1, axis=0)
            e1, e2 = p1 - p0, p2 - p0
            # the parabola bulges 4/3 of the triangle (p0, p1, p2) beyond the chord; the polygon has 1
            area += float(np.sum(0.5 * (e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0]))) / 3.0
        return area

    def velocity_gradient(self, v: np.ndarray, x: np.ndarray) -> np.ndarray:
        """L = grad_x v = (dF/dt) F^-1 per quadrature point."""
        return mul2(self.deformation(v), inv2(self.deformation(x)))


def build_problem(params: Params, mesh: Mesh, fibers: str = "border", order: int = 2) -> Problem:
    """Quadrature-point operators, fibers and the sparse scatter pattern of the 2D problem on ``mesh``."""
    if order not in (1, 2):
        raise ValueError(f"order must be 1 or 2, got {order!r}")
    tri = mesh.triangles
    xy = mesh.points[tri]
    e1, e2 = xy[:, 1] - xy[:, 0], xy[:, 2] - xy[:, 0]
    det = e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0]
    if np.any(det <= 0):
        raise SolverError("the mesh has inverted or degenerate triangles")
    if order == 2:
        points, elements, border, outer = _p2_nodes(mesh)
    else:
        points, elements, border, outer = mesh.points, tri, mesh.border, mesh.outer
    xi, w = _QUADRATURE[order]
    nq_el = xi.shape[0]
    ref = _shape_gradients(order, xi)  # (nq_el, nn, 2)
    node_xy = points[elements]  # (ne, nn, 2); isoparametric map X(xi) = sum_a N_a(xi) X_a
    jac = np.einsum("eai,qaj->eqij", node_xy, ref)  # dX_i/dxi_j
    jac_det = det2(jac)
    if np.any(jac_det <= 0):
        raise SolverError("the curved mesh has inverted elements: refine the border (smaller resolution)")
    grad = np.einsum("qak,eqkj->eqaj", ref, inv2(jac)).reshape(-1, ref.shape[1], 2)
    qp_element = np.repeat(np.arange(tri.shape[0]), nq_el)
    weight = (0.5 * jac_det * w[None, :]).ravel()
    qp_xy = np.einsum("qa,eaj->eqj", _shape_values(order, xi), node_xy).reshape(-1, 2)
    normals = fiber_normals(qp_xy, border_curve(points[border]) if order == 2 else points[border], fibers)
    fiber_h = constitutive.fiber_structure_tensor(normals, params.k_h)
    n_dof = 2 * points.shape[0]
    fixed = np.zeros(n_dof, bool)
    fixed[2 * outer] = True
    fixed[2 * outer + 1] = True
    free = np.flatnonzero(~fixed)
    dof_to_free = -np.ones(n_dof, np.int64)
    dof_to_free[free] = np.arange(free.shape[0])
    qp_nodes = elements[qp_element]
    nn2 = 2 * elements.shape[1]
    dofs = (2 * qp_nodes[:, :, None] + np.arange(2)).reshape(-1, nn2)
    rows = np.broadcast_to(dofs[:, :, None], (dofs.shape[0], nn2, nn2)).reshape(-1)
    cols = np.broadcast_to(dofs[:, None, :], (dofs.shape[0], nn2, nn2)).reshape(-1)
    fr, fc = dof_to_free[rows], dof_to_free[cols]
    mask = (fr >= 0) & (fc >= 0)
    n_free = free.shape[0]
    keys = fc[mask] * n_free + fr[mask]  # column-major: CSC order
    unique, slot = np.unique(keys, return_inverse=True)
    indices = unique % n_free
    indptr = np.searchsorted(unique // n_free, np.arange(n_free + 1))
    edges = np.column_stack([border, np.roll(border, -1)])
    n_qp, nn = qp_nodes.shape
    element_slot = -np.ones((n_qp, nn2, nn2), np.int32)
    element_slot.reshape(-1)[mask] = slot.ravel()
    # the line tension's blocks (a, a), (b, b), (a, b), (b, a) of each border edge (a, b), rows i, columns k
    pair_rows = np.stack([edges[:, 0], edges[:, 1], edges[:, 0], edges[:, 1]], axis=1)
    pair_cols = np.stack([edges[:, 0], edges[:, 1], edges[:, 1], edges[:, 0]], axis=1)
    t_rows = dof_to_free[2 * pair_rows[:, :, None, None] + np.arange(2)[:, None]]
    t_cols = dof_to_free[2 * pair_cols[:, :, None, None] + np.arange(2)[None, :]]
    valid = ((t_rows >= 0) & (t_cols >= 0)).reshape(-1, 16)  # a fixed dof has no entry
    tension_slot = np.where(valid, np.searchsorted(unique, (t_cols * n_free + t_rows).reshape(-1, 16)), -1)
    grad_matrix = sp.csr_matrix(
        (
            grad.transpose(2, 0, 1).ravel(),
            (np.repeat(np.arange(2 * n_qp), nn), np.tile(qp_nodes, (2, 1)).ravel()),
        ),
        shape=(2 * n_qp, points.shape[0]),
    )
    tension = float(getattr(params, "border_tension", 0.0) or 0.0)
    tension_only = getattr(params, "fiber_law", "paper") == "tension-only"
    return Problem(
        params,
        mesh,
        order,
        points,
        elements,
        border,
        qp_element,
        qp_nodes,
        grad,
        weight,
        fiber_h,
        tension_only,
        tension,
        free,
        dof_to_free,
        indices,
        indptr,
        edges,
        grad_matrix,
        grad_matrix.T.tocsr(),
        element_slot,
        tension_slot,
    )


class _PermutedLU:
    """SuperLU factors of P K P^T (a fixed fill-reducing symmetric permutation P), solving K x = b."""

    def __init__(self, lu: spla.SuperLU, order: np.ndarray) -> None:
        self.inner = lu
        self.order = order  # K[order][:, order] was factorized: x = y[inverse] where y solves it for b[order]
        self.inverse = np.argsort(order)

    def solve(self, b: np.ndarray) -> np.ndarray:
        return self.inner.solve(b[self.order])[self.inverse]

    def __getattr__(self, name: str):
        return getattr(self.inner, name)  # L, U, perm_r, ... of the permuted matrix


class Factorization:
    """A (possibly stale) LU factorization of the tangent, reused across Newton solves.

    The fill-reducing ordering (MMD on the pattern of K + K^T) depends on the sparsity pattern only, which is fixed
    for a problem: it is computed by the first factorization and kept in ``problem.cache``; later factorizations
    permute the tangent's data by it and ask SuperLU for no ordering (the same factors, without the ordering's cost).
    """

    def __init__(self) -> None:
        self.lu: spla.SuperLU | _PermutedLU | None = None
        self.n_factor = 0

    def refresh(self, problem: Problem, x: np.ndarray, g_inv: np.ndarray):
        r, k, dpdf = problem.tangent(x, g_inv)
        if not np.all(np.isfinite(k.data)):
            raise _NewtonFailure(math.inf)
        # a fill-reducing order of K + K^T (the FEM pattern is symmetric) kept by preferring diagonal pivots: with
        # SuperLU's default partial pivoting the fill of some tangents grew 4x and a factorization 6x slower
        options = dict(diag_pivot_thresh=PIVOT_THRESHOLD, options=dict(SymmetricMode=True))
        ordering = problem.cache.get("lu_ordering")
        try:
            if ordering is None:
                lu = spla.splu(k, permc_spec="MMD_AT_PLUS_A", **options)
                problem.cache["lu_ordering"] = _ordering(k, lu.perm_c)
                self.lu = lu
            else:
                order, data_map, indices, indptr = ordering
                permuted = sp.csc_matrix((k.data[data_map], indices, indptr), shape=k.shape)
                self.lu = _PermutedLU(spla.splu(permuted, permc_spec="NATURAL", **options), order)
        except RuntimeError:  # exactly singular tangent
            raise _NewtonFailure(math.inf) from None
        self.n_factor += 1
        return r, k, dpdf


def _ordering(k: sp.csc_matrix, perm_c: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(order, data map, indices, indptr): K[order][:, order] has data K.data[data map] in that CSC pattern.

    ``perm_c`` is SuperLU's column permutation (column i of K is column perm_c[i] of K P_c).
    """
    order = np.argsort(perm_c)
    labels = sp.csc_matrix((np.arange(1, k.nnz + 1, dtype=float), k.indices, k.indptr), shape=k.shape)
    permuted = labels[order][:, order].tocsc()
    permuted.sort_indices()
    return order, permuted.data.astype(np.int64) - 1, permuted.indices.copy(), permuted.indptr.copy()


def newton(
    problem: Problem,
    x_free: np.ndarray,
    g_inv: np.ndarray,
    tol: float,
    max_iter: int,
    factor: Factorization,
    max_refresh: int | None = None,
) -> np.ndarray:
    """Solve R(x; G) = 0 from ``x_free`` by Newton's method with a reused (chord) tangent.

    The factorization is refreshed when the corrections contract by less than a factor 4 per
    iteration, so that slowly converging chord steps never replace true Newton steps for long.

    Raises:
        _NewtonFailure: no convergence within ``max_iter`` iterations (or ``max_refresh`` factorizations).
    """
    with np.errstate(all="ignore"):  # a diverging iterate shows as non-finite values, handled below
        return _newton_iterations(problem, x_free, g_inv, tol, max_iter, factor, max_refresh)


def _newton_iterations(problem, x_free, g_inv, tol, max_iter, factor, max_refresh):
    previous = math.inf
    step = math.inf
    refreshes = 0
    for _ in range(max_iter):
        x = problem.x_full(x_free)
        if factor.lu is None:
            if max_refresh is not None and refreshes >= max_refresh:
                raise _NewtonFailure(step)
            refreshes += 1
            r = factor.refresh(problem, x, g_inv)[0]
        else:
            r = problem.residual(x, g_inv)
        if not np.all(np.isfinite(r)):
            raise _NewtonFailure(step)
        dx = factor.lu.solve(-r)
        step = float(np.max(np.abs(dx)))
        if not math.isfinite(step):
            raise _NewtonFailure(step)
        x_free = x_free + dx
        if step <= tol:
            return x_free
        if step > CHORD_CONTRACTION * previous:
            factor.lu = None  # contraction too slow: next iteration uses a fresh tangent
        previous = step
    raise _NewtonFailure(step)


class _NewtonFailure(Exception):
    def __init__(self, step: float) -> None:
        super().__init__(step)
        self.step = step


@dataclass
class State:
    """Solution at one instant: time, positions (full), inelastic G, its rate and the stress."""

    t: float
    x: np.ndarray
    g: np.ndarray
    g_dot: np.ndarray
    sigma: np.ndarray
    v: np.ndarray | None = None
    tangent: sp.csc_matrix | None = None  # K = dR/dx at (x, G), kept by add_velocity (the tangent-loss check reads it)


def equilibrium_state(
    problem: Problem,
    t: float,
    g: np.ndarray,
    x_guess: np.ndarray,
    tol: float,
    max_iter: int,
    factor: Factorization,
    max_refresh: int | None = None,
) -> State:
    """Equilibrium positions for G and the rates dG/dt (no velocity); see :func:`newton`."""
    x_free = newton(problem, x_guess.ravel()[problem.free], inv2(g), tol, max_iter, factor, max_refresh)
    x = problem.x_full(x_free)
    g_dot, sigma = problem.inelastic_rate(x, g)
    return State(t, x, g, g_dot, sigma)


def add_velocity(problem: Problem, state: State, factor: Factorization, rtol: float = 1e-10) -> State:
    """Velocity from the time-differentiated equilibrium K v = -dR/dG : dG/dt.

    K is assembled at the equilibrium; the reused factorization preconditions GMRES (a fresh
    one is made when it no longer converges in a few iterations).
    """
    g_inv = inv2(state.g)
    k = problem.tangent(state.x, g_inv)[1]
    rhs = -problem.rate_vector(state.x, g_inv, state.g_dot)
    if factor.lu is None:
        factor.refresh(problem, state.x, g_inv)
    lu = factor.lu
    assert lu is not None  # refresh factorizes the tangent or raises
    precondition = spla.LinearOperator(k.shape, matvec=lu.solve)
    v_free, info = spla.gmres(k, rhs, x0=lu.solve(rhs), M=precondition, rtol=rtol, restart=20, maxiter=2)
    if info != 0:  # the reused factorization is too far from K: factorize K itself
        factor.refresh(problem, state.x, g_inv)
        lu = factor.lu
        assert lu is not None  # as above
        v_free = lu.solve(rhs)
    v = np.zeros(state.x.size)
    v[problem.free] = v_free
    state.v = v.reshape(-1, 2)
    state.tangent = k
    return state


# Bogacki-Shampine 3(2), first same as last.
_BS3_A = ((), (0.5,), (0.0, 0.75), (2 / 9, 1 / 3, 4 / 9))
_BS3_C = (0.0, 0.5, 0.75, 1.0)
_BS3_E = (2 / 9 - 7 / 24, 1 / 3 - 1 / 4, 4 / 9 - 1 / 3, -1 / 8)


def rk_step(
    problem: Problem, state: State, dt: float, tol: float, max_iter: int, factor: Factorization
) -> tuple[State, float]:
    """One Bogacki-Shampine step of dG/dt with equilibrium stages; returns (new state, error norm).

    The new state has no velocity yet (:func:`add_velocity` once the step is accepted).
    """
    assert state.v is not None  # steps start from an accepted state, which has its velocity (add_velocity)
    rates = [state.g_dot]
    stage = state
    known: list[np.ndarray] = []  # the stages' positions so far (fractions _BS3_C[1:] of the step)
    for a_row, c in zip(_BS3_A[1:], _BS3_C[1:], strict=True):
        g = state.g + dt * sum(a * k for a, k in zip(a_row, rates, strict=False))
        guess = _extrapolate(state.x, dt * state.v, _BS3_C[1 : 1 + len(known)], known, c)
        stage = equilibrium_state(problem, state.t + c * dt, g, guess, tol, max_iter, factor)
        rates.append(stage.g_dot)
        known.append(stage.x)
    error = dt * sum(e * k for e, k in zip(_BS3_E, rates, strict=True))
    return stage, float(np.max(np.abs(error)))


def _extrapolate(x0: np.ndarray, slope: np.ndarray, fractions, xs: list[np.ndarray], c: float) -> np.ndarray:
    """Newton's starting guess at fraction ``c`` of a step: the polynomial x0 + slope s + sum_k a_k s^(k+1) through
    the earlier stages' positions ``xs`` at ``fractions`` of the step (slope: dt v at the step's start).

    With no earlier stage it is the linear predictor x0 + c dt v; each stage adds one order, so the later
    stages start within O(dt^3) and O(dt^4) of their equilibrium and Newton needs fewer corrections.
    """
    if not xs:
        return x0 + c * slope
    s = np.asarray(fractions, dtype=float)
    powers = np.arange(2, s.size + 2)
    rhs = np.stack([x - x0 - f * slope for f, x in zip(s, xs, strict=True)]).reshape(s.size, -1)
    coeff = np.linalg.solve(s[:, None] ** powers[None, :], rhs)
    return x0 + c * slope + np.tensordot(c**powers, coeff, axes=1).reshape(x0.shape)
