"""The 2D solver's tangent assembly (compiled kernel into a fixed CSC pattern) and its kept LU ordering."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse.linalg as spla

import woundflow as wf
from woundflow import geometry
from woundflow.solvers import fem2d, fem2d_kernel, twod


@pytest.fixture(scope="module")
def small():
    """A coarse polar mesh of a regularized control-fiber circle, at a deformed, grown state."""
    p = wf.preset("control-fiber", fiber_law="tension-only", border_tension=300.0)
    mesh = twod.make_mesh(p, geometry.Circle(p.r0), resolution=400.0, radial_cells=4)
    problem = fem2d.build_problem(p, mesh, "border", 2)
    rng = np.random.default_rng(1)
    g = np.eye(2) * 1.02 + 0.01 * rng.standard_normal((problem.n_qp, 2, 2))
    moved = problem.points * 0.98 + 0.5 * rng.standard_normal(problem.points.shape)
    x = problem.x_full(moved.ravel()[problem.free])  # v = 0 on the outer boundary
    return problem, x, fem2d.inv2(g)


def test_tangent_is_the_derivative_of_the_residual(small):
    problem, x, g_inv = small
    r, k, _ = problem.tangent(x, g_inv)
    np.testing.assert_allclose(r, problem.residual(x, g_inv), rtol=0, atol=1e-12 * np.abs(r).max())
    direction = np.random.default_rng(2).standard_normal(problem.n_free)
    h = 1e-4
    step = problem.x_full(x.ravel()[problem.free] + h * direction) - x
    plus, minus = problem.residual(x + step, g_inv), problem.residual(x - step, g_inv)
    central = (plus - minus) / (2 * h)
    kd = k @ direction
    # central differences are O(h^2) accurate: about 1e-8 of |K d| here
    assert np.abs(kd - central).max() <= 1e-6 * np.abs(kd).max()
    # the border tension's blocks are in it: without them the difference is of their size
    problem_no_tension = fem2d.build_problem(problem.params.model_copy(update={"border_tension": 0.0}), problem.mesh)
    k0 = problem_no_tension.tangent(x, g_inv)[1]
    assert np.abs((k - k0) @ direction).max() > 1e-3 * np.abs(kd).max()


def test_compiled_and_interpreted_kernels_agree(small):
    problem, x, g_inv = small
    _, dpdf = problem.piola_tangent(problem.deformation(x), g_inv)
    out = []
    for backend in ("numba", "numpy"):
        data = np.full(problem.csc_indices.shape[0], np.nan)
        fem2d_kernel.load_backend(backend).stiffness_data(
            dpdf, problem.grad, problem.weight, problem.element_slot, data
        )
        out.append(data)
    np.testing.assert_allclose(out[0], out[1], rtol=1e-13, atol=1e-13 * np.abs(out[1]).max())
    # the dense element matrices summed by dof give the same matrix
    nn = problem.grad.shape[1]
    ke = np.einsum("q,qaj,qijkl,qbl->qaibk", problem.weight, problem.grad, dpdf, problem.grad).reshape(
        -1, 2 * nn, 2 * nn
    )
    slot = problem.element_slot
    dense = np.bincount(slot[slot >= 0], ke[slot >= 0], minlength=out[0].size)
    np.testing.assert_allclose(out[0], dense, rtol=0, atol=1e-12 * np.abs(dense).max())


def test_kept_ordering_factorizes_the_same_matrix(small):
    problem, x, g_inv = small
    problem.cache.pop("lu_ordering", None)
    factor = fem2d.Factorization()
    r, k, _ = factor.refresh(problem, x, g_inv)
    assert isinstance(factor.lu, spla.SuperLU) and "lu_ordering" in problem.cache  # first: SuperLU's own MMD
    first, fill = factor.lu.solve(r), factor.lu.L.nnz + factor.lu.U.nnz
    factor.refresh(problem, x, g_inv)
    assert isinstance(factor.lu, fem2d._PermutedLU)  # later: the kept ordering, no reordering
    kept = factor.lu.solve(r)
    np.testing.assert_allclose(k @ kept, r, rtol=0, atol=1e-10 * np.abs(r).max())
    np.testing.assert_allclose(kept, first, rtol=0, atol=1e-10 * np.abs(first).max())
    assert factor.lu.L.nnz + factor.lu.U.nnz == fill  # the same ordering: the same fill
    assert factor.n_factor == 2
