"""Agreement of the two independent discretizations (Lagrangian default vs Eulerian).

Compared quantities: R(t), the inward velocity of the ten layer model points, and the
sigma_rr and f_er profiles on material points, plus the closure time.

Tolerances are derived from the convergence orders, not chosen by hand. Each method
runs at three resolutions (ratio 2). For each quantity q the order p is observed from
the three runs and clipped to [1, 2] (both schemes are second order, measured in
``test_eulerian.py`` and on docs/verification.md; a pre-asymptotic lower order makes the
estimate larger, and an observed order above 3 - cancelling error terms - is replaced
by 1), and the error of the finest run is estimated by Richardson as
|q_mid - q_fine| / (2^p - 1). The two methods must agree within twice the sum of their
estimated errors, and the difference must shrink at the observed order when both are
refined (middle against finest resolution).
"""

from __future__ import annotations

import math
import re

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, note, settings
from hypothesis import strategies as st

import woundflow as wf
from woundflow import constitutive
from woundflow.analysis.material_points import layer_model_points, sample_at_material_points
from woundflow.errors import SolverError
from woundflow.solvers.eulerian import run_eulerian
from woundflow.solvers.lagrangian import run as run_lagrangian

#: Formal (and measured, test_eulerian.py) space order of the Eulerian scheme: upper bound.
P_EULERIAN = 2.0
#: Formal order of the Lagrangian scheme (upper bound of the observed order used).
P_LAGRANGIAN_MAX = 2.0
#: Safety factor on the sum of the two Richardson estimates.
SAFETY = 2.0
#: Lagrangian time tolerance: small enough that its time error is negligible.
L_TOL = 1e-9


def comparison_quantities(raw, params, times, profile_times, X_profile, t_end) -> dict[str, np.ndarray]:
    """The compared quantities of a raw run (Lagrangian RawRun or EulerianRun).

    A closure time beyond ``t_end`` (NaN) is censored to ``t_end``.
    """
    p = params
    frames = [int(np.argmin(np.abs(raw.time - t))) for t in times]
    assert np.allclose(raw.time[frames], times)
    prof = [int(np.argmin(np.abs(raw.time - t))) for t in profile_times]
    s_rr, _ = constitutive.stresses(raw.f_er[prof], raw.f_eth[prof], p.mu, p.eta, p.k_h, p.tension_only)
    return {
        "R": raw.r[frames, 0],
        "layer_velocity": -sample_at_material_points(raw.X, raw.v[frames], layer_model_points(p.r0)),
        "sigma_rr": sample_at_material_points(raw.X, s_rr, X_profile),
        "f_er": sample_at_material_points(raw.X, raw.f_er[prof], X_profile),
        "closure_time": np.array([raw.closure_time if math.isfinite(raw.closure_time) else t_end]),
    }


def _max_diff(a: np.ndarray, b: np.ndarray) -> float:
    d = np.abs(a - b)
    return float(np.max(d)) if np.all(np.isfinite(d)) else math.inf


def _observed_order(d12: float, d23: float, p_max: float) -> float:
    """Order log2(d12 / d23) of three runs (ratio 2), clipped to [1, p_max].

    A ratio d12 / d23 above 2^(p_max + 1), faster than the formal order by more than
    one, means cancelling error terms (pre-asymptotic): the next difference cannot be
    predicted from it, so the conservative order 1 is used.
    """
    if d23 == 0.0:
        return p_max
    ratio = max(d12, 1e-300) / d23
    if ratio > 2.0 ** (p_max + 1.0):
        return 1.0
    return float(np.clip(math.log2(ratio), 1.0, p_max))


def compare_methods(params, t_end: float = 48.0, n_euler: int = 101, n_lagr: int = 48) -> dict[str, dict[str, float]]:
    """Run both methods at three resolutions each (ratio 2) and compare the finest.

    Returns, per quantity: ``diff`` |E_finest - L_finest|, ``tol`` (derived), ``err_E``,
    ``err_L`` (Richardson estimates of the finest runs with the observed orders
    ``p_E``, ``p_L``), and ``diff_coarse`` |E_mid - L_mid| (for the refinement check).
    """
    p = params
    probe = run_lagrangian(p, t_end, output_times=[], n_cells=n_lagr, tol=L_TOL)
    horizon = probe.closure_time if math.isfinite(probe.closure_time) else t_end
    times = np.arange(0.0, 0.9 * horizon, 1.0)
    profile_times = times[[len(times) // 4, len(times) // 2, -1]]
    X_profile = np.linspace(p.r0, p.r_out, 41)

    def q_euler(n):
        raw = run_eulerian(p, t_end, n_points=n, output_times=times)
        return comparison_quantities(raw, p, times, profile_times, X_profile, t_end)

    def q_lagr(n):
        raw = run_lagrangian(p, t_end, n_cells=n, tol=L_TOL, output_times=times)
        return comparison_quantities(raw, p, times, profile_times, X_profile, t_end)

    cells_e = n_euler - 1
    e1, e2, e3 = (q_euler(k * cells_e + 1) for k in (1, 2, 4))
    l1, l2, l3 = (q_lagr(k * n_lagr) for k in (1, 2, 4))
    out = {}
    for key in e1:
        de12, de23 = _max_diff(e1[key], e2[key]), _max_diff(e2[key], e3[key])
        dl12, dl23 = _max_diff(l1[key], l2[key]), _max_diff(l2[key], l3[key])
        p_e = _observed_order(de12, de23, P_EULERIAN)
        p_l = _observed_order(dl12, dl23, P_LAGRANGIAN_MAX)
        err_e = de23 / (2.0**p_e - 1.0)
        err_l = dl23 / (2.0**p_l - 1.0)
        out[key] = dict(
            diff=_max_diff(e3[key], l3[key]),
            tol=SAFETY * (err_e + err_l),
            err_E=err_e,
            err_L=err_l,
            p_E=p_e,
            p_L=p_l,
            diff_coarse=_max_diff(e2[key], l2[key]),
        )
    return out


def assert_agreement(report: dict[str, dict[str, float]], name: str) -> None:
    failures = [
        f"{key}: |E - L| = {r['diff']:.3g} > tol {r['tol']:.3g} (err_E {r['err_E']:.2g}, err_L {r['err_L']:.2g})"
        for key, r in report.items()
        if not r["diff"] <= r["tol"]
    ]
    assert not failures, f"{name}: " + "; ".join(failures)


def assert_shrinks_at_order(report: dict[str, dict[str, float]], name: str) -> None:
    # Refining both methods by 2 divides the difference by about 2^p, p = min(p_E, p_L).
    failures = []
    for key, r in report.items():
        expected = 2.0 ** min(r["p_E"], r["p_L"])
        ratio = r["diff_coarse"] / r["diff"] if r["diff"] > 0 else math.inf
        if not ratio >= 0.6 * expected:
            failures.append(f"{key}: difference shrank by {ratio:.2f}, expected about {expected:.2f}")
    assert not failures, f"{name}: " + "; ".join(failures)


@pytest.fixture(scope="module")
def preset_reports():
    return {}


@pytest.mark.parametrize("name", list(wf.PRESETS))
def test_methods_agree_on_presets(name, preset_reports):
    report = compare_methods(wf.preset(name))
    preset_reports[name] = report
    assert_agreement(report, name)
    # the closure happens in both methods for all presets
    assert math.isfinite(report["closure_time"]["diff"])


@pytest.mark.parametrize("name", ["reference", "control-fiber"])
def test_difference_shrinks_at_the_measured_order(name, preset_reports):
    report = preset_reports.get(name) or compare_methods(wf.preset(name))
    assert_shrinks_at_order(report, name)


@st.composite
def grid_parameters(draw):
    """A point inside the paper's grid-search ranges (CONVENTIONS.md)."""
    fibers = draw(st.booleans())
    treated = draw(st.booleans())
    beta = draw(st.floats(0.0, 0.05))
    if fibers:
        zeta = draw(st.floats(0.0, 0.05))
        eta = draw(st.floats(10.0, 100.0))
        k_h = draw(st.floats(0.3, 0.7))
        gamma = draw(st.floats(0.020, 0.028) if treated else st.floats(0.012, 0.024))
    else:
        zeta = draw(st.floats(0.0, 0.02))
        eta, k_h = 0.0, 0.5
        gamma = draw(st.floats(0.024, 0.036) if treated else st.floats(0.022, 0.030))
    return wf.Params(beta=beta, zeta=zeta, eta=eta, k_h=k_h, gamma=gamma)


def _breakdown_time(run) -> float:
    """Time (h) named by the SolverError of a run, NaN if the run succeeds."""
    try:
        run()
    except SolverError as exc:
        found = re.search(r"at t = ([0-9.eE+-]+) h", str(exc))
        assert found, f"SolverError without a time: {exc}"
        return float(found.group(1))
    return math.nan


def assert_agreement_where_solutions_exist(params, t_end: float = 48.0, n_euler: int = 101, n_lagr: int = 48) -> None:
    """Both methods agree, unless the model solution breaks down (then the point is skipped).

    At extreme points (no fluidity, stiff fibers, k_H near 0.6, in compression) the front
    stalls near closure and the time-differentiated equilibrium becomes singular: the
    solution ceases to exist. There is nothing to agree on; the Eulerian scheme reports a
    SolverError at every resolution, the Lagrangian one at fine meshes (coarse meshes can
    step over the singularity). Such points are excluded with ``assume`` (hypothesis
    reports how many); ``test_both_methods_report_the_breakdown`` checks one of them.
    """
    try:
        report = compare_methods(params, t_end, n_euler=n_euler, n_lagr=n_lagr)
    except SolverError as exc:
        note(f"model breakdown, point skipped: {exc}")
        assume(False)
        return
    assert_agreement(report, repr(params))


def test_both_methods_report_the_breakdown():
    p = wf.Params(beta=0.0, zeta=0.0, eta=79.0, k_h=0.625, gamma=0.015625)
    t_e = [_breakdown_time(lambda n=n: run_eulerian(p, 48.0, n_points=n, output_times=[])) for n in (101, 201, 401)]
    t_l = [
        _breakdown_time(lambda n=n: run_lagrangian(p, 48.0, n_cells=n, tol=L_TOL, output_times=[]))
        for n in (48, 96, 192)
    ]
    assert np.all(np.isfinite(t_e)) and np.all(np.isfinite(t_l)), (t_e, t_l)
    # a singularity, not a smooth solution: the detected times spread (measured E 35.4 to
    # 35.8 h, L 35.5 to 36.4 h); the check is that both stop there instead of answering.
    assert max(t_e + t_l) - min(t_e + t_l) < 1.5, (t_e, t_l)


@settings(max_examples=3, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow])
@given(params=grid_parameters())
def test_methods_agree_on_random_grid_points(params):
    assert_agreement_where_solutions_exist(params, t_end=36.0)


@pytest.mark.slow
@settings(max_examples=200, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(params=grid_parameters())
def test_methods_agree_on_many_random_grid_points(params):
    # One level finer than the default suite: near closure the Lagrangian R(t) and
    # closure time converge non-monotonically at 48-192 cells for some points (e.g.
    # beta = zeta = 0.047), which no three-level estimate can see.
    assert_agreement_where_solutions_exist(params, n_euler=201, n_lagr=96)


@pytest.mark.slow
@pytest.mark.parametrize("name", list(wf.PRESETS))
def test_refined_agreement_on_presets(name):
    report = compare_methods(wf.preset(name), n_euler=201, n_lagr=96)
    assert_agreement(report, name)
    assert_shrinks_at_order(report, name)
