"""Constitutive law against hand values, zero stress at F_e = I, tangent and dissipation."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from woundflow import constitutive as c


def test_stress_free_reference_state():
    s_rr, s_tt = c.stresses(1.0, 1.0, mu=1.0, eta=50.0, k_h=0.6)
    assert s_rr == 0.0 and s_tt == 0.0
    assert c.strain_energy_density(1.0, 1.0, 1.0, 50.0, 0.6) == 0.0


def test_hand_computed_values():
    # f_er = 2, f_eth = 1/2: f_ez = 1, p = mu; I_k = 0.4*4 + 0.6*0.25 = 1.75.
    mu, eta, k = 1.5, 10.0, 0.6
    s_rr, s_tt = c.stresses(2.0, 0.5, mu, eta, k)
    assert s_rr == pytest.approx((mu + eta * 0.4 * 0.75) * 4.0 - mu)  # 16.5
    assert s_tt == pytest.approx((mu + eta * 0.6 * 0.75) * 0.25 - mu)  # -0.0
    # Pure neo-Hookean equibiaxial stretch 1.1: sigma = mu (1.21 - 1/1.4641).
    s_rr, s_tt = c.stresses(1.1, 1.1, 1.0, 0.0, 0.5)
    assert s_rr == pytest.approx(1.21 - 1 / 1.4641) and s_tt == pytest.approx(s_rr)


def test_rearrangement_hand_values_and_trace():
    g_r, g_t = c.rearrangement_rates(2.0, -1.0, beta=0.1, zeta=0.3)
    assert g_r == pytest.approx(0.05 * 3.0 + 0.1 * 5.0)
    assert g_t == pytest.approx(-0.05 * 3.0 + 0.1 * (-4.0))
    assert g_r + g_t == pytest.approx(0.3 * (2.0 - 1.0) / 3.0)  # zeta tr(sigma)/3


def test_vectorized():
    f = np.linspace(0.5, 1.5, 7)
    s_rr, s_tt = c.stresses(f, f[::-1], 1.0, 20.0, 0.4)
    assert s_rr.shape == (7,) and s_tt.shape == (7,)
    for i in range(7):
        assert s_rr[i] == pytest.approx(c.stresses(f[i], f[::-1][i], 1.0, 20.0, 0.4)[0])


stretch = st.floats(0.2, 5.0)
fluidity = st.floats(0.0, 1.0)
modulus = st.floats(0.0, 200.0)
dispersion = st.floats(0.0, 1.0)


@settings(max_examples=300, deadline=None)
@given(stretch, stretch, st.floats(0.1, 10.0), modulus, dispersion, fluidity, fluidity)
def test_dissipation_is_non_negative(f_er, f_eth, mu, eta, k_h, beta, zeta):
    s_rr, s_tt = c.stresses(f_er, f_eth, mu, eta, k_h)
    g_r, g_t = c.rearrangement_rates(s_rr, s_tt, beta, zeta)
    power = c.dissipation(s_rr, s_tt, g_r, g_t)
    # eq:GammaD2: (beta + zeta) sigma_D||:sigma_D|| + zeta/6 tr(sigma)^2
    closed = (beta + zeta) * 0.5 * (s_rr - s_tt) ** 2 + zeta / 6 * (s_rr + s_tt) ** 2
    assert power >= -1e-12 * (1 + abs(s_rr) + abs(s_tt)) ** 2
    assert power == pytest.approx(closed, rel=1e-9, abs=1e-12)


@settings(max_examples=200, deadline=None)
@given(stretch, stretch, st.floats(0.1, 10.0), modulus, dispersion)
def test_tangent_matches_finite_differences(f_er, f_eth, mu, eta, k_h):
    h = 1e-6
    tangent = c.stress_tangent(f_er, f_eth, mu, eta, k_h)
    plus_r, minus_r = c.stresses(f_er + h, f_eth, mu, eta, k_h), c.stresses(f_er - h, f_eth, mu, eta, k_h)
    plus_t, minus_t = c.stresses(f_er, f_eth + h, mu, eta, k_h), c.stresses(f_er, f_eth - h, mu, eta, k_h)
    fd = (
        (plus_r[0] - minus_r[0]) / (2 * h),
        (plus_t[0] - minus_t[0]) / (2 * h),
        (plus_r[1] - minus_r[1]) / (2 * h),
        (plus_t[1] - minus_t[1]) / (2 * h),
    )
    scale = 1 + max(abs(x) for x in fd)
    for exact, approx in zip(tangent, fd, strict=False):
        assert exact == pytest.approx(approx, abs=1e-5 * scale)


@settings(max_examples=200, deadline=None)
@given(stretch, stretch, st.floats(0.1, 10.0), modulus, dispersion)
def test_stress_is_the_energy_derivative(f_er, f_eth, mu, eta, k_h):
    # Plane stress, J_e = 1: sigma_rr = f_er dW/df_er with f_ez = 1/(f_er f_eth) eliminated.
    h = 1e-6
    w = lambda a, b: c.strain_energy_density(a, b, mu, eta, k_h)  # noqa: E731
    s_rr, s_tt = c.stresses(f_er, f_eth, mu, eta, k_h)
    d_er = (w(f_er + h, f_eth) - w(f_er - h, f_eth)) / (2 * h)
    d_eth = (w(f_er, f_eth + h) - w(f_er, f_eth - h)) / (2 * h)
    scale = 1 + abs(s_rr) + abs(s_tt)
    assert f_er * d_er == pytest.approx(s_rr, abs=1e-5 * scale)
    assert f_eth * d_eth == pytest.approx(s_tt, abs=1e-5 * scale)
