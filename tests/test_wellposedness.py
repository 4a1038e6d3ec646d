"""Ellipticity and the border's complementing condition (issue 18, docs/well-posedness.md).

Second methods: the incremental modulus against a central-difference linearization of the
planar stress; the minimum over directions against a dense scan; the closed-form border
determinant against a numerical Stroh computation (roots of det Q(p), null vectors, the
angle between the two decaying modes' tractions), which needs distinct roots and so is
used away from isotropic states. Loss times along the presets' radial runs: converged
between two resolutions and against the values the issue reports.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import woundflow as wf
from woundflow import constitutive
from woundflow import wellposedness as wp

H_FIBER = wp.structure_tensor(0.35, 0.4)  # fibers not aligned with the axes


def random_states(n: int, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    F = rng.uniform(0.5, 1.6, (n, 2, 2)) * np.array([[1.0, 0.4], [0.4, 1.0]])
    return F[np.linalg.det(F) > 0.3]


@pytest.mark.parametrize("tension_only", [False, True])
def test_incremental_moduli_linearize_the_stress(tension_only):
    # (sigma_dot - sigma L^T + tr(L) sigma) with F_dot = L F, by central differences
    # (h = 1e-6: truncation ~ h^2, round-off ~ 1e-16 / h ~ 1e-10 relative).
    F = random_states(400, 1)
    rng = np.random.default_rng(2)
    L = rng.normal(size=F.shape)
    args = (H_FIBER, 1.0, 30.0, tension_only)
    x = np.einsum("...mi,...mj,ij->...", F, F, H_FIBER) - 1.0
    F, L = F[np.abs(x) > 1e-3], L[np.abs(x) > 1e-3]  # off the tension-only kink
    h = 1e-6
    sigma = wp.planar_stress(F, *args)
    rate = (wp.planar_stress(F + h * L @ F, *args) - wp.planar_stress(F - h * L @ F, *args)) / (2 * h)
    expected = rate - sigma @ np.swapaxes(L, -1, -2) + np.trace(L, axis1=-2, axis2=-1)[:, None, None] * sigma
    got = np.einsum("...ijkl,...kl->...ij", wp.incremental_moduli(F, *args), L)
    np.testing.assert_allclose(got, expected, rtol=1e-6, atol=1e-6)


def test_planar_stress_is_the_radial_stress_for_diagonal_states():
    f_er, f_eth = np.meshgrid(np.linspace(0.5, 1.5, 7), np.linspace(0.4, 1.4, 6))
    F = np.zeros(f_er.shape + (2, 2))
    F[..., 0, 0], F[..., 1, 1] = f_er, f_eth
    for law in (False, True):
        sigma = wp.planar_stress(F, wp.structure_tensor(0.6), 1.0, 50.0, law)
        s_rr, s_tt = constitutive.stresses(f_er, f_eth, 1.0, 50.0, 0.6, law)
        np.testing.assert_allclose(sigma[..., 0, 0], s_rr, rtol=1e-13, atol=1e-13)
        np.testing.assert_allclose(sigma[..., 1, 1], s_tt, rtol=1e-13, atol=1e-13)


def test_ellipticity_margin_is_the_minimum_over_directions():
    # Dense scan (7200 directions, step 4.4e-4 rad: error ~ curvature * step^2 ~ 1e-6).
    F = random_states(60, 3)
    A = wp.incremental_moduli(F, H_FIBER, 1.0, 30.0)
    angles = np.linspace(0.0, np.pi, 7200, endpoint=False)
    ref = wp.incremental_moduli(np.broadcast_to(np.eye(2), F.shape), H_FIBER, 1.0, 30.0)
    dense = (wp.acoustic_determinant(A, angles) / wp.acoustic_determinant(ref, angles)).min(axis=-1)
    margin = wp.ellipticity_margin(F, H_FIBER, 1.0, 30.0)
    scale = np.maximum(1.0, np.abs(dense))
    np.testing.assert_allclose(margin / scale, dense / scale, atol=2e-4)
    assert np.any(dense < 0) and np.any(dense > 0)  # both sides are exercised


@pytest.mark.parametrize("tension_only", [False, True])
def test_closed_form_acoustic_determinant_equals_the_tensor_contraction(tension_only):
    # det Q(n) from the closed-form quartic coefficients (the 2D solver's check) against Q_ik = A_ijkl n_j n_l
    # contracted from the full moduli; the same arithmetic up to rounding, hence 1e-11 relative.
    F = random_states(60, 5)
    A = wp.incremental_moduli(F, H_FIBER, 1.0, 30.0, tension_only)
    angles = np.linspace(0.0, np.pi, 37)
    n = np.stack((np.cos(angles), np.sin(angles)), axis=-1)
    Q = np.einsum("...ijkl,mj,ml->...mik", A, n, n)
    contracted = Q[..., 0, 0] * Q[..., 1, 1] - Q[..., 0, 1] * Q[..., 1, 0]
    scale = np.max(np.abs(contracted), axis=-1, keepdims=True)
    np.testing.assert_allclose(wp.acoustic_determinant(A, angles) / scale, contracted / scale, rtol=0, atol=1e-11)
    closed = wp.acoustic_coefficients(F, H_FIBER, 1.0, 30.0, tension_only)
    np.testing.assert_allclose(closed, wp.determinant_coefficients(A), rtol=1e-11, atol=1e-11 * np.max(np.abs(closed)))


@pytest.mark.parametrize("tension_only", [False, True])
def test_diagonal_margin_equals_the_general_one(tension_only):
    # The radial runs' closed form (8 entries of A) against the full tensors, on stretched and
    # compressed diagonal states on both sides of the loss of ellipticity.
    rng = np.random.default_rng(7)
    f_er, f_eth = rng.uniform(0.4, 1.8, (2, 40, 25))
    F = np.zeros(f_er.shape + (2, 2))
    F[..., 0, 0], F[..., 1, 1] = f_er, f_eth
    for k_h, eta in ((0.3, 80.0), (0.5, 0.0), (0.62, 20.0)):
        general = wp.ellipticity_margin(F, wp.structure_tensor(k_h), 1.0, eta, tension_only)
        fast = wp.diagonal_ellipticity_margin(f_er, f_eth, k_h, 1.0, eta, tension_only)
        np.testing.assert_allclose(fast, general, rtol=1e-11, atol=1e-11)
    assert np.any(general < 0) or tension_only  # the paper's law loses ellipticity on some states


def test_equibiaxial_compression_loses_ellipticity_at_the_hand_value():
    # F = f I, k_H = 1/2: Q(n) = c I + d n n with c = f^2 (mu + eta (f^2 - 1)/2), so the
    # paper's fibers lose ellipticity at I_k = f^2 = 1 - 2 mu / eta; tension-only never.
    eta = 25.0
    f = np.sqrt(1.0 - 2.0 / eta) * np.array([1.0 - 1e-6, 1.0 + 1e-6])
    F = f[:, None, None] * np.eye(2)
    H = wp.structure_tensor(0.5)
    paper = wp.ellipticity_margin(F, H, 1.0, eta)
    assert paper[0] < 0 < paper[1] and np.all(np.abs(paper) < 1e-4)
    assert np.all(wp.ellipticity_margin(F, H, 1.0, eta, True) > 0.5)


def test_tension_only_fibers_stay_elliptic():
    F = random_states(1500, 4)
    for k_h, eta in ((0.3, 100.0), (0.5, 20.0), (0.7, 50.0)):
        H = wp.structure_tensor(k_h, 0.3)
        assert np.all(wp.ellipticity_margin(F, H, 1.0, eta, True) > 0)
        assert np.any(wp.ellipticity_margin(F, H, 1.0, eta) <= 0)


def stroh_traction_angle(A: np.ndarray) -> float:
    """|sin| of the angle between the tractions of the two decaying modes (0: condition fails)."""
    Q2, Q1, Q0 = A[:, 0, :, 0], A[:, 0, :, 1] + A[:, 1, :, 0], A[:, 1, :, 1]
    samples = np.linspace(-2.0, 2.0, 9)
    coefficients = np.polyfit(samples, [np.linalg.det(Q2 * p * p + Q1 * p + Q0) for p in samples], 4)
    roots = np.roots(coefficients)
    upper = roots[roots.imag > 0]
    if upper.size != 2:  # a real root: not elliptic along the border
        return math.nan
    tractions = []
    for p in upper:
        mode = np.linalg.svd(Q2 * p * p + Q1 * p + Q0)[2][-1].conj()
        t = (A[:, 0, :, 0] * p + A[:, 0, :, 1]) @ mode
        tractions.append(t / np.linalg.norm(t))
    return float(abs(tractions[0][0] * tractions[1][1] - tractions[0][1] * tractions[1][0]))


@pytest.mark.parametrize("eta, k_h", [(0.0, 0.5), (25.0, 0.5), (50.0, 0.6)])
def test_border_determinant_vanishes_where_the_stroh_tractions_align(eta, k_h):
    # Along a radial-like path f = (1 + s, 1 / (1 + 2 s)), the closed form changes sign
    # exactly where the numerical Stroh construction finds aligned tractions.
    H = wp.structure_tensor(k_h)
    path = np.linspace(0.05, 0.8, 301)
    F = np.zeros((path.size, 2, 2))
    F[:, 0, 0], F[:, 1, 1] = 1.0 + path, 1.0 / (1.0 + 2.0 * path)
    margin = wp.border_stability_margin(F, H, 1.0, eta)
    elliptic = np.isfinite(margin)
    path, F, margin = path[elliptic], F[elliptic], margin[elliptic]
    crossings = np.flatnonzero(np.diff(np.sign(margin)) != 0)
    assert crossings.size >= 1
    angles = np.array([stroh_traction_angle(wp.incremental_moduli(F[j], H, 1.0, eta)) for j in range(path.size)])
    for i in crossings:
        # The tractions align (angle ~ 0) at the sign change: a minimum at i or i + 1.
        window = angles[max(i - 3, 0) : i + 5]
        assert min(angles[i], angles[i + 1]) == pytest.approx(window.min()) and window.min() < 0.05 * window.max()
    away = np.ones(path.size, bool)
    for i in crossings:
        away[max(i - 10, 0) : i + 12] = False
    assert np.all(angles[away] > 0.01 * angles.max())  # no alignment the closed form misses


def test_border_determinant_at_rest_is_the_hand_value_and_continuous_at_double_roots():
    # Isotropic, stress free (A1111 = 4 mu, A1122 = 2 mu, shear mu): p = i is a double root.
    # D = f0 g0 + f1 g1 q^2 + f0 g1 (s^2 - q) - f1 g0 q = -4 - 16 - 24 + 8 = -36 (mu = 1).
    A = wp.incremental_moduli(np.eye(2), wp.structure_tensor(0.5), 1.0, 0.0)
    assert wp.border_determinant(A) == pytest.approx(-36.0, rel=1e-13)
    near = np.eye(2) + np.array([[1e-7, 0.0], [0.0, -1e-7]])
    assert wp.border_stability_margin(near, wp.structure_tensor(0.5), 1.0, 0.0) == pytest.approx(1.0, abs=1e-5)
    # A line tension adds tau k e g1 q |s| = -24 tau k: same sign as D, stabilizing.
    assert wp.border_determinant(A, 0.5) == pytest.approx(-36.0 - 12.0, rel=1e-13)


def _loss_times(name: str, n_cells: int, **changes) -> dict:
    ds = wf.simulate(wf.preset(name, **changes), 21.0, dt_output=0.25, n_cells=n_cells)
    return ds.attrs


#: Loss times the issue reports (from the moduli along the radial solutions), h.
ISSUE_INTERIOR = {"control-fiber": 7.6, "treated-fiber": 11.15, "reference": 13.75}
ISSUE_BORDER = {"control-nofiber": 10.0, "treated-nofiber": 7.8}


@pytest.mark.parametrize("name", list(wf.PRESETS))
def test_loss_times_converge_and_match_the_issue(name):
    coarse, fine = _loss_times(name, 48), _loss_times(name, 96)
    for key in ("ellipticity_loss_time", "border_instability_time"):
        a, b = coarse[key], fine[key]
        assert (math.isnan(a) and math.isnan(b)) or abs(a - b) <= 0.25, (key, a, b)  # one output step
    if name in ISSUE_INTERIOR:
        assert fine["ellipticity_loss_time"] == pytest.approx(ISSUE_INTERIOR[name], abs=0.5)
        assert fine["ellipticity_loss_X"] == fine["r_out"]
    else:
        assert math.isnan(fine["ellipticity_loss_time"])
    if name in ISSUE_BORDER:
        assert fine["border_instability_time"] == pytest.approx(ISSUE_BORDER[name], abs=0.5)


def test_tension_only_fibers_keep_every_preset_elliptic_to_closure():
    for name in ("control-fiber", "treated-fiber", "reference"):
        ds = wf.simulate(wf.preset(name, fiber_law="tension-only"), 60.0, dt_output=1.0)
        assert math.isnan(ds.attrs["ellipticity_loss_time"])
        assert float(ds.ellipticity_margin.min()) > 0


@pytest.mark.slow
def test_border_tension_above_its_critical_value_keeps_the_border_stable_to_closure():
    # tau* = 305 mu um for control-nofiber (benchmarks/wellposedness.py, bisection to 1 %):
    # 2 % above it the border margin (mode m = 2) stays positive to closure, 5 % below it fails.
    above = wf.simulate(wf.preset("control-nofiber", border_tension=1.02 * 305.0), 60.0, dt_output=0.1)
    below = wf.simulate(wf.preset("control-nofiber", border_tension=0.95 * 305.0), 60.0, dt_output=0.1)
    assert math.isfinite(above.attrs["closure_time"])
    assert math.isnan(above.attrs["border_instability_time"]) and float(above.border_stability_margin.min()) > 0
    assert below.attrs["border_instability_time"] < below.attrs["closure_time"]


def test_warning_says_the_margins_bound_the_first_loss():
    # The margins are short-wave (n -> infinity) conditions; the border-mode analysis finds the paper's
    # fiber presets' first loss at n = 5-6, earlier (control-fiber 6.74 h against the margins' 7.57 h).
    text = wp.stability_warning(
        {"ellipticity_loss_time": 7.57, "ellipticity_loss_X": 1700.0, "border_instability_time": math.nan}
    )
    assert text is not None
    assert "after t = 7.57 h at the latest" in text and "n -> infinity" in text and "woundflow stability" in text
    assert wp.stability_warning({"ellipticity_loss_time": math.nan, "border_instability_time": math.nan}) is None
    attrs = {"ellipticity_loss_time": 7.57, "ellipticity_loss_X": 1700.0, "border_instability_time": math.nan}
    with_modes = wp.stability_warning(attrs, (6.742, 6))
    assert with_modes is not None and "first loss at t = 6.74 h (mode n = 6)" in with_modes


@pytest.mark.slow
def test_mode_analysis_loss_tends_to_the_border_margin_as_n_grows():
    # treated-nofiber (paper's model): the border margin (half-plane complementing condition) fails at
    # 7.734 h. On a fine radial mesh the mode analysis' loss time per mode measured 7.717 (n = 16), 7.732
    # (n = 64), 7.739 (n = 128), 7.741 h (n = 256): it tends to the margin's as n grows, and a mode of
    # finite n loses first (0.02 h earlier). 40 s quiet, 115 s at load 14.
    from woundflow.stability import border_modes

    p = wf.preset("treated-nofiber")
    margin = wf.simulate(p, 10.0, dt_output=0.05).attrs["border_instability_time"]
    ds = border_modes(p, [16, 256], t_end=10.0, fields=False, n_cells=400, grading=100.0, dt=0.0625)
    t16, t256 = (float(t) for t in ds.loss_time.values)
    assert abs(margin - 7.734) < 0.01, margin
    assert abs(t256 - margin) < 0.02, (t256, margin)
    assert t16 < t256 and t16 < margin, (t16, t256, margin)
