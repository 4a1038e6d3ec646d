"""Tests of the linearized model and its Maxwell limit (woundflow.solvers.linear, `subsec:Maxwell`)."""

from __future__ import annotations

import numpy as np
import pytest

import woundflow as wf
from woundflow import constitutive
from woundflow.analysis.material_points import sample_at_material_points
from woundflow.errors import ParameterError
from woundflow.solvers import eulerian as eu
from woundflow.solvers import linear


def test_moduli_are_the_tangent_of_the_nonlinear_stress_at_identity():
    for name in wf.PRESETS:
        p = wf.preset(name)
        t = constitutive.stress_tangent(1.0, 1.0, p.mu, p.eta, p.k_h)
        assert np.allclose(linear.elastic_moduli(p), np.array(t).reshape(2, 2))
        # and M reproduces the rearrangement law of eq:GammaD2
        s = np.array([0.3, -0.7])
        assert np.allclose(linear.rearrangement_matrix(p) @ s, constitutive.rearrangement_rates(*s, p.beta, p.zeta))


@pytest.mark.parametrize("name", ["control-fiber", "treated-nofiber"])
def test_elastic_velocity_solves_the_rate_problem(name):
    # sigma_dot = C (eps_dot - gamma) must be equilibrated, sigma_rr_dot(r0) = 0, v(r_out) = 0.
    p = wf.preset(name)
    r = np.linspace(p.r0, p.r_out, 4001)
    v = linear.elastic_velocity(p, r)
    dv = np.gradient(v, r, edge_order=2)
    C = linear.elastic_moduli(p)
    s_rr = C[0, 0] * (dv - p.gamma) + C[0, 1] * (v / r - p.gamma)
    s_tt = C[1, 0] * (dv - p.gamma) + C[1, 1] * (v / r - p.gamma)
    eq = np.gradient(s_rr, r, edge_order=2) + (s_rr - s_tt) / r
    scale = np.max(np.abs(s_tt)) / (p.r_out - p.r0)
    assert np.max(np.abs(eq[2:-2])) < 1e-5 * scale
    assert abs(s_rr[0]) < 1e-4 * np.max(np.abs(s_tt))
    assert abs(v[-1]) < 1e-12
    assert v[0] < 0  # growth pushes the front inward


@pytest.mark.parametrize("name", ["reference", "control-nofiber"])
def test_isotropic_closed_form_satisfies_the_linear_equations(name):
    # Finite differences in time of the closed form against de/dt = (v', v/r) - gamma - M sigma.
    p = wf.preset(name)
    t0, h = 7.0, 1e-3
    X = np.linspace(p.r0, p.r_out, 2001)
    ds = linear.isotropic_solution(p, t0 + h, X=X, output_times=[t0 - h, t0, t0 + h])
    e_r, e_t = ds["f_er"].values - 1.0, ds["f_eth"].values - 1.0
    v = ds["v"].values[1]
    s = np.stack((ds["sigma_rr"].values[1], ds["sigma_thth"].values[1]))
    g = linear.rearrangement_matrix(p) @ s
    rate_r = np.gradient(v, X, edge_order=2) - p.gamma - g[0]
    rate_t = v / X - p.gamma - g[1]
    assert np.max(np.abs((e_r[2] - e_r[0]) / (2 * h) - rate_r)) < 1e-6 * np.max(np.abs(rate_t))
    assert np.max(np.abs((e_t[2] - e_t[0]) / (2 * h) - rate_t)) < 1e-6 * np.max(np.abs(rate_t))
    # stress = C e, traction-free front, fixed outer edge, R = r0 + u(r0)
    C = linear.elastic_moduli(p)
    assert np.allclose(ds["sigma_rr"].values, C[0, 0] * e_r + C[0, 1] * e_t, atol=1e-12)
    assert np.max(np.abs(ds["sigma_rr"].isel(X=0).values)) < 1e-12
    assert np.max(np.abs(ds["v"].isel(X=-1).values)) < 1e-9
    assert np.allclose(ds["R"].values, p.r0 + ds["u"].isel(X=0).values)


@pytest.mark.parametrize("name", ["reference", "treated-fiber"])
def test_fe_solution_converges_to_closed_form_at_second_order(name):
    p = wf.preset(name)
    errors = []
    for n in (25, 50, 100):
        fe = linear.simulate_linear(p, 24.0, method="fe", n_cells=n, dt_output=6.0)
        cf = linear.isotropic_solution(p, 24.0, X=fe["X"].values, dt_output=6.0)
        errors.append(float(np.max(np.abs(fe["sigma_dev"] - cf["sigma_dev"]))))
        assert float(np.max(np.abs(fe["v"] - cf["v"]))) < 1e-6 * float(np.max(np.abs(cf["v"])))
    orders = np.log2(np.array(errors[:-1]) / np.array(errors[1:]))
    assert np.all((orders > 1.8) & (orders < 2.2)), orders


def test_fe_initial_velocity_matches_the_anisotropic_closed_form():
    p = wf.preset("control-fiber")
    fe = linear.simulate_linear(p, 1.0, method="fe", n_cells=100, output_times=[0.0])
    exact = linear.elastic_velocity(p, fe["X"].values)
    assert np.max(np.abs(fe["v"].values[0] - exact)) < 1e-4 * np.max(np.abs(exact))


@pytest.mark.parametrize("name", ["reference", "control-fiber"])
def test_nonlinear_approaches_linear_as_gamma_squared(name):
    # Linear theory is the O(gamma) term; the nonlinear error must scale like gamma^2.
    times = np.arange(0.0, 24.01, 4.0)
    gammas = np.array([0.002, 0.001, 0.0005])
    errors = []
    for g in gammas:
        p = wf.preset(name, gamma=g)
        raw = eu.run_eulerian(p, 24.0, n_points=61, output_times=times)
        lin = linear.simulate_linear(p, 24.0, output_times=times, method="auto", n_cells=60)
        X_pts = np.linspace(p.r0, p.r0 + 500.0, 11)
        r_nl = sample_at_material_points(raw.X, raw.r, X_pts)
        r_lin = sample_at_material_points(lin["X"].values, lin["r"].values, X_pts)
        errors.append(np.max(np.abs(r_nl - r_lin)))
    slopes = np.diff(np.log(errors)) / np.diff(np.log(gammas))
    assert np.all((slopes > 1.9) & (slopes < 2.1)), (errors, slopes)


@pytest.mark.parametrize("name", ["control-nofiber", "reference"])
def test_isotropic_relaxation_decays_with_maxwell_time(name):
    # eta = 0 or k_H = 1/2, front held after growth: sigma_dev = sigma_dev(t1) exp(-(t - t1)/tau).
    p = wf.preset(name)
    ds = linear.relaxation(p, t_grow=12.0, t_relax=36.0, hold_front=True, n_cells=50)
    after = ds.sel(time=slice(12.0, None))
    dev = after["sigma_dev"].values
    tt = after["time"].values - 12.0
    predicted = dev[0][None, :] * np.exp(-tt / p.relaxation_time)[:, None]
    assert np.max(np.abs(dev)) > 1e-3
    assert np.max(np.abs(dev - predicted)) < 1e-8 * np.max(np.abs(dev))
    assert ds.attrs["relaxation_time_fit"] == pytest.approx(p.relaxation_time, rel=1e-6)
    assert np.isclose(linear.local_relaxation_rates(p), 1.0 / p.relaxation_time, rtol=1e-12).any()


def test_free_front_relaxation_is_structural_not_tau():
    # With the front free the tissue keeps deforming (D_D != 0): decay time m / kappa.
    p = wf.preset("reference")
    ds = linear.relaxation(p, 12.0, 36.0, hold_front=False, n_cells=50)
    t_struct = linear.structural_relaxation_time(p)
    assert ds.attrs["relaxation_time_fit"] == pytest.approx(t_struct, rel=1e-6)
    assert abs(t_struct - p.relaxation_time) > 0.1 * p.relaxation_time


def test_fibers_change_the_relaxation_as_anisotropic_maxwell_says():
    p = wf.preset("control-fiber")  # eta = 50, k_H = 0.6
    ds = linear.relaxation(p, 12.0, 36.0, hold_front=True, n_cells=100, dt_output=0.05)
    fit = ds.attrs["relaxation_time_fit"]
    assert abs(fit - p.relaxation_time) > 0.1 * p.relaxation_time  # not the classical tau
    # eq:anisotropic_maxwell holds along the solution (away from the switch at t_grow) ...
    window = ds.sel(time=slice(13.0, 47.0))
    res = linear.maxwell_residual(window, p).values[1:-1, 2:-2]
    dev = window["sigma_dev"].values[1:-1, 2:-2]
    scale = 2.0 * p.mu * (p.beta + p.zeta) * np.max(np.abs(dev))
    assert np.max(np.abs(res)) < 1e-3 * scale
    # ... while the classical law (fiber term dropped) does not.
    classical = p.replace(eta=0.0)
    v = window["v"].values[1:-1, 2:-2]
    fiber_term = res - linear.maxwell_residual(window, classical).values[1:-1, 2:-2]
    assert np.max(np.abs(fiber_term)) > 0.05 * scale
    # with fibers the held annulus keeps flowing inside (D_D != 0), unlike the isotropic case
    growth_speed = float(np.max(np.abs(ds["v"].sel(time=slice(0.0, 12.0)).values)))
    assert np.max(np.abs(v)) > 1e-2 * growth_speed
    iso = linear.relaxation(wf.preset("reference"), 12.0, 36.0, hold_front=True, n_cells=50)
    assert float(np.max(np.abs(iso["v"].sel(time=slice(12.5, None)).values))) < 1e-9 * growth_speed


def test_fibers_shift_the_local_relaxation_rates():
    iso = linear.local_relaxation_rates(wf.preset("reference"))
    assert np.isclose(iso, 1.0 / wf.preset("reference").relaxation_time).any()
    fib = wf.preset("control-fiber")
    assert not np.isclose(linear.local_relaxation_rates(fib), 1.0 / fib.relaxation_time, rtol=1e-3).any()


def test_closed_form_rejects_anisotropic_parameters():
    with pytest.raises(ParameterError, match="k_h"):
        linear.simulate_linear(wf.preset("control-fiber"), 1.0, method="closed-form")
    with pytest.raises(ParameterError, match="method"):
        linear.simulate_linear(wf.preset("reference"), 1.0, method="spectral")
