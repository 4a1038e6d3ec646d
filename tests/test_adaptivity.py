"""Spatial error estimate and control of the Lagrangian solver (woundflow.solvers.adaptivity, issue 17).

Tolerances come from the measurements in docs/verification.md ("Spatial error control"):
the scheme converges at order 2 in space once the front layer is resolved (1.3 to 2
between 32 and 128 cells); the Richardson estimate with the assumed order 1.5 then
over-estimates by 2^2 - 1 / (2^1.5 - 1) = 1.6 asymptotically and under-estimates by no
more than (2^1.3 - 1) / (2^1.5 - 1) = 0.8 pre-asymptotically, so estimate / true error
lies in [0.5, 3] with margin on these points; and the reference (768 cells) is 10 times
more accurate than the controlled runs (its own error is below 2e-4 here).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import woundflow as wf
from woundflow.errors import ParameterError, SolverError
from woundflow.solvers import RawRun
from woundflow.solvers.adaptivity import (
    ADAPTIVE_DEFAULTS,
    ADAPTIVE_GRADING,
    field_difference,
    relative_differences,
    richardson_estimate,
)
from woundflow.solvers.lagrangian import run

T_END = 120.0
TIMES = np.arange(0.0, T_END + 1e-9, 0.5)
#: The issue's hard point: 1.2 % closure error at today's 96 cells.
HARD = wf.Params(beta=0.025, zeta=0.025, eta=80, k_h=0.7, gamma=0.012)


@pytest.fixture(scope="module")
def hard_reference():
    return run(HARD, T_END, output_times=TIMES, n_cells=768, grading=ADAPTIVE_GRADING)


def _true_error(raw: RawRun, reference: RawRun) -> float:
    return max(relative_differences(reference, raw, T_END))


def _fake_run(times, R, closure) -> RawRun:
    r = np.asarray(R, float)[:, None]
    return RawRun(np.asarray(times, float), np.zeros(2), r, r, r, r, closure, math.nan, math.nan, math.nan, 0)


def test_relative_differences_of_R_and_closure():
    fine = _fake_run([0, 1, 2], [850, 400, 100], 3.0)
    coarse = _fake_run([0, 1, 2], [850, 404, 99], 3.3)
    r_diff, closure_diff = relative_differences(fine, coarse, 10.0)
    assert r_diff == pytest.approx(0.01) and closure_diff == pytest.approx(0.1)
    # Only one closes by t_end: the other closes later, if at all; the lower bound is (t_end - t_c) / t_c.
    assert relative_differences(fine, _fake_run([0, 1, 2], [850, 400, 100], math.nan), 4.5)[1] == pytest.approx(0.5)
    assert richardson_estimate(0.03, 2.0, 2.0) == pytest.approx(0.01)
    with pytest.raises(ParameterError):
        richardson_estimate(0.03, 1.0)


def test_field_difference_sees_what_cancels_in_R():
    X_coarse, X_fine = np.array([850.0, 1275.0, 1700.0]), np.array([850.0, 1062.5, 1275.0, 1487.5, 1700.0])
    coarse = _fake_run([0.0, 1.0], [850.0, 400.0], math.nan)._replace(
        X=X_coarse, r=np.array([X_coarse, [400.0, 1000.0, 1700.0]])
    )
    fine_r = np.array([X_fine, [400.0, 800.0, 1010.0, 1400.0, 1700.0]])
    fine = coarse._replace(X=X_fine, r=fine_r)
    # Same R(t); the middle node (shared by both meshes) differs by 10 um, relative to R = 400 um.
    assert relative_differences(fine, coarse, 2.0) == (0.0, 0.0)
    assert field_difference(fine, coarse) == pytest.approx(10.0 / 400.0)


def test_richardson_estimate_of_two_meshes_tracks_the_true_error(hard_reference):
    runs = {n: run(HARD, T_END, output_times=TIMES, n_cells=n, grading=ADAPTIVE_GRADING) for n in (64, 128)}
    estimate = richardson_estimate(max(relative_differences(runs[128], runs[64], T_END)), 2.0)
    true = _true_error(runs[128], hard_reference)
    assert 0.5 <= estimate / true <= 3.0, (estimate, true)  # measured 2.0


def test_controlled_run_meets_the_tolerance_at_a_hard_point(hard_reference):
    fixed = run(HARD, T_END, output_times=TIMES, n_cells=96)  # today's default mesh: 2.6 % on R, 1.2 % closure
    assert _true_error(fixed, hard_reference) > 0.01
    raw = run(HARD, T_END, output_times=TIMES)
    space_tol = ADAPTIVE_DEFAULTS["space_tol"]
    assert raw.X.size - 1 > ADAPTIVE_DEFAULTS["base_cells"]  # it had to refine
    assert raw.spatial_error_estimate <= space_tol
    true = _true_error(raw, hard_reference)
    assert true <= 2 * space_tol  # the 0.5 % target
    assert 0.5 <= raw.spatial_error_estimate / true <= 4.0, (raw.spatial_error_estimate, true)  # measured 2.4
    np.testing.assert_allclose(raw.time, TIMES[TIMES < raw.closure_time].tolist() + [raw.closure_time])


def test_out_of_grid_closure_is_right_or_an_error():
    """beta = zeta = 0, eta = 1000, k_H = 1, gamma = -0.1: 96 cells closed at 20.41 h, converged 29.96 h.

    The solver-state checks (issue 16) may reject the crushed front at closure (f_er = 1e3):
    then the controlled run must raise too; otherwise it must give the converged closure.
    """
    p = wf.Params(beta=0, zeta=0, eta=1000, k_h=1, gamma=-0.1)
    try:
        reference = run(p, 96.0, output_times=[], n_cells=1536)
    except SolverError:
        with pytest.raises(SolverError):
            run(p, 96.0, output_times=[])
        return
    raw = run(p, 96.0, output_times=[])
    assert raw.closure_time == pytest.approx(reference.closure_time, rel=2 * ADAPTIVE_DEFAULTS["space_tol"])
    assert reference.closure_time == pytest.approx(29.957, abs=0.01)


def test_out_of_grid_breakdown_is_reported():
    """beta = zeta = 0, eta = 100, k_H = 0.5, gamma = 0.012: 96 cells 'not closed', finer meshes lose ellipticity."""
    p = wf.Params(beta=0, zeta=0, eta=100, k_h=0.5, gamma=0.012)
    with pytest.raises(SolverError, match="lost ellipticity"):
        run(p, 96.0, output_times=[])


def test_tolerance_out_of_reach_is_an_error_and_fixed_meshes_stay_fixed():
    p = wf.preset("control-fiber")
    with pytest.raises(SolverError, match="space_tol"):
        run(p, 30.0, output_times=[], space_tol=1e-6, max_cells=96)
    fixed = run(p, 30.0, output_times=[], n_cells=48)
    assert fixed.X.size == 49 and math.isnan(fixed.spatial_error_estimate)
    with pytest.raises(ParameterError, match="n_cells"):
        run(p, 30.0, n_cells=48, space_tol=1e-3)
    with pytest.raises(ParameterError, match="space_tol"):
        run(p, 30.0, space_tol=0.0)


def test_dataset_and_sweep_carry_the_estimate(tmp_path):
    p = wf.preset("treated-nofiber")
    ds = wf.simulate(p, 40.0)
    assert 0 < ds.attrs["spatial_error_estimate"] <= ds.attrs["space_tol"] == ADAPTIVE_DEFAULTS["space_tol"]
    assert math.isnan(wf.simulate(p, 10.0, n_cells=48).attrs["spatial_error_estimate"])
    from woundflow.sweeps import sweep

    result = sweep(p, tmp_path, axes={"gamma": [0.03, 0.034]}, t_end=60.0, workers=1, progress=False)
    table = result.table
    assert np.all((table["spatial_error_estimate"] > 0) & (table["spatial_error_estimate"] <= 2.5e-3))
    assert "spatial_error_estimate" in (tmp_path / "results.csv").read_text().splitlines()[0]
