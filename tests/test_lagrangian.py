"""The default (Lagrangian) solver: analytic limit, measured convergence orders, invariants.

Orders measured with these same runs (benchmarks/convergence.py prints them): space 2.0
(R and front velocity), time 3.0 for the Bogacki-Shampine pair. Tests assert the
measured order within +-0.35 of that, which any first-order slip would fail.
"""

import math

import numpy as np
import pytest

import woundflow as wf
from woundflow.analytic import initial_velocity
from woundflow.fields import derivative_along
from woundflow.solvers.lagrangian import run

TIMES = np.array([0.0, 5.0, 10.0, 20.0])


def observed_order(errors, ratio=2.0):
    errors = np.asarray(errors)
    return np.log(errors[:-1] / errors[1:]) / np.log(ratio)


@pytest.mark.parametrize("name", list(wf.PRESETS))
def test_initial_velocity_is_the_linear_elastic_solution(name):
    # At t = 0 F_e = I, so Gamma_D = 0 for any beta, zeta: we also set them to 0 explicitly.
    p = wf.preset(name, beta=0.0, zeta=0.0)
    errors = []
    for n in (24, 48, 96):
        raw = run(p, 1.0, output_times=[0.0], n_cells=n)
        exact = initial_velocity(p, raw.X)
        errors.append(np.abs(raw.v[0] - exact).max() / np.abs(exact).max())
    if p.k_h == 0.5:
        # u = g (r + c1 r + c2/r) is reproduced exactly by linear elements with midpoint quadrature.
        assert max(errors) < 1e-10
    else:
        assert errors[1] < 5e-5
        assert np.all(np.abs(observed_order(errors) - 2.0) < 0.35)


def test_initial_velocity_with_strong_anisotropic_fibers():
    p = wf.Params(beta=0, zeta=0, eta=100, k_h=0.3, gamma=0.02)
    errors = []
    for n in (24, 48, 96):
        raw = run(p, 1.0, output_times=[0.0], n_cells=n)
        exact = initial_velocity(p, raw.X)
        errors.append(np.abs(raw.v[0] - exact).max() / np.abs(exact).max())
    assert np.all(np.abs(observed_order(errors) - 2.0) < 0.35)


@pytest.fixture(scope="module")
def space_refinement():
    p = wf.preset("control-fiber")
    return {n: run(p, 30.0, output_times=TIMES, n_cells=n, tol=1e-9) for n in (24, 48, 96, 192)}


def test_space_convergence_order_of_R_and_front_velocity(space_refinement):
    ref = space_refinement[192]
    err_R, err_v = [], []
    for n in (24, 48, 96):
        raw = space_refinement[n]
        err_R.append(np.abs(raw.r[1:, 0] - ref.r[1:, 0]).max())
        err_v.append(np.abs(raw.v[1:, 0] - ref.v[1:, 0]).max())
    orders_R = observed_order(err_R)
    orders_v = observed_order(err_v)
    assert abs(orders_R[0] - 2.0) < 0.35, orders_R
    assert abs(orders_v[0] - 2.0) < 0.6, orders_v  # the front velocity converges at 2, pre-asymptotic at n=24
    assert abs(orders_R[1] - 2.0) < 0.35 and abs(orders_v[1] - 2.0) < 0.35
    # Already 48 cells (half the default of 96) meet the 0.1 % target on R(t) to 20 h.
    half_default = space_refinement[48]
    assert np.max(np.abs(half_default.r[1:, 0] - ref.r[1:, 0]) / ref.r[1:, 0]) < 1e-3


def test_time_convergence_order():
    p = wf.preset("control-fiber")
    ref = run(p, 20.0, output_times=TIMES, tol=1e-11, scheme="dopri5")
    errors = []
    for dt in (0.4, 0.2, 0.1):
        raw = run(p, 20.0, output_times=TIMES, tol=0.0, dt_max=dt)
        errors.append(np.abs(raw.r[1:, 0] - ref.r[1:, 0]).max())
    assert np.all(np.abs(observed_order(errors) - 3.0) < 0.35), observed_order(errors)


def test_adaptive_default_time_error_is_negligible():
    p = wf.preset("treated-fiber")
    ref = run(p, 40.0, output_times=TIMES, tol=1e-11, scheme="dopri5")
    raw = run(p, 40.0, output_times=TIMES)
    assert np.abs(raw.r[:, 0] - ref.r[:, 0]).max() < 1e-4 * p.r0
    assert abs(raw.closure_time - ref.closure_time) < 1e-3


@pytest.fixture(scope="module")
def control_fiber():
    return wf.simulate(wf.preset("control-fiber"), t_end=48.0, dt_output=0.5)


def test_dataset_layout(control_fiber):
    ds = control_fiber
    expected = {
        "R",
        "r",
        "v",
        "f_er",
        "f_eth",
        "f_ez",
        "sigma_rr",
        "sigma_thth",
        "sigma_iso",
        "sigma_dev",
        "dv_dr",
        "v_over_r",
        "areal_rate",
        "gamma_Dr",
        "gamma_Dth",
        "gamma_er",
        "gamma_eth",
        "v_g",
        "v_e",
        "v_D",
        "thickness",
        "dvz_dz",
    }
    assert expected <= set(ds.variables)
    # no n_cells: the mesh is controlled, its estimated spatial error meets space_tol
    assert ds.sizes["X"] == ds.attrs["n_cells"] + 1 and ds["time"].values[0] == 0.0
    assert ds.attrs["adaptive_mesh"] == 1 and 0 < ds.attrs["spatial_error_estimate"] <= ds.attrs["space_tol"]
    assert ds["X"].values[0] == 850.0 and ds["X"].values[-1] == 1700.0
    for key in (
        "beta",
        "zeta",
        "eta",
        "k_h",
        "gamma",
        "mu",
        "r0",
        "r_out",
        "closure_radius",
        "solver",
        "n_cells",
        "woundflow_version",
        "closure_time",
        "onset_time",
        "onset_X",
        "onset_radius",
    ):
        assert key in ds.attrs
    # The run stops at closure and its last frame is the closure time.
    assert ds["time"].values[-1] == pytest.approx(ds.attrs["closure_time"])
    assert ds["R"].values[-1] == pytest.approx(ds.attrs["closure_radius"], rel=1e-6)
    assert np.all(np.isfinite(ds.to_array().values))
    # The first frame is the instantaneous elastic response.
    np.testing.assert_allclose(
        ds["v"].isel(time=0), initial_velocity(wf.preset("control-fiber"), ds.X), rtol=0, atol=2e-3
    )


def test_invariants(control_fiber):
    ds = control_fiber
    assert np.all(ds["v"].isel(X=-1).values == 0.0)  # v(r_out) = 0
    assert np.all(ds["r"].isel(X=-1).values == 1700.0)
    assert np.abs(ds["sigma_rr"].isel(X=0)).max() < 1e-10  # sigma_rr(R) = 0
    np.testing.assert_allclose(ds["f_ez"], 1 / (ds["f_er"] * ds["f_eth"]))
    np.testing.assert_allclose(ds["dvz_dz"], 2 * ds.attrs["gamma"] - ds["dv_dr"] - ds["v_over_r"])
    # Material points keep their order (no interpenetration) and the gap only shrinks.
    assert np.all(np.diff(ds["r"].values, axis=1) > 0)
    assert np.all(np.diff(ds["R"].values) < 0)


def test_equilibrium_residual_and_subflows_converge(space_refinement):
    """Strong-form checks on the recovered nodal fields of the weak (FE) solution.

    The residual sigma_rr' + (sigma_rr - sigma_thth)/r, by finite differences of the
    recovered stresses, is relative to |sigma_rr'| + |sigma_rr - sigma_thth|/r (r dr
    weighted) at t = 5 and 10 h; measured orders 1.5 (48 -> 96 -> 192 -> 384 cells:
    0.051, 0.018, 0.0064, 0.0023), as differentiating recovered fields costs half an order.
    """
    p = wf.preset("control-fiber")
    residuals, subflow_errors = [], []
    for n in (48, 96, 192):
        raw = space_refinement[n]
        ds = wf.fields.build_dataset(raw.time, raw.X, raw.r, raw.v, raw.f_er, raw.f_eth, p)
        d = derivative_along(ds["sigma_rr"].values, ds["r"].values)[1:3]
        h = ((ds["sigma_rr"] - ds["sigma_thth"]).values / ds["r"].values)[1:3]
        weight = (ds["r"].values * np.gradient(ds["r"].values, axis=1))[1:3]
        residuals.append(np.sqrt(np.sum((d + h) ** 2 * weight) / np.sum((d**2 + h**2) * weight)))
        total = ds["v_g"] + ds["v_e"] + ds["v_D"]
        subflow_errors.append(float(np.abs(ds["v"] - total).max() / np.abs(ds["v"]).max()))
    assert residuals[-1] < 0.01
    assert np.all(observed_order(residuals) > 1.2)
    # v = v_g + v_e + v_D up to the quadrature of the sub-flow integrals: second order.
    assert subflow_errors[0] < 0.02
    assert np.all(np.abs(observed_order(subflow_errors) - 2.0) < 0.35)


def test_numpy_backend_matches_numba():
    p = wf.preset("treated-fiber")
    a = run(p, 10.0, output_times=TIMES[:3], backend="numba")
    b = run(p, 10.0, output_times=TIMES[:3], backend="numpy")
    np.testing.assert_allclose(a.r, b.r, rtol=1e-10)
    np.testing.assert_allclose(a.v, b.v, rtol=1e-8, atol=1e-9)


def test_paper_qualitative_trends():
    outcome = {name: run(wf.preset(name), 80.0, output_times=[]) for name in wf.PRESETS}
    # Treated closes before control (with fibers), as in the experiments and the fits.
    assert outcome["treated-fiber"].closure_time < outcome["control-fiber"].closure_time
    # Fiber runs: areal constriction first appears at the front (in the first 50 um layer).
    for name in ("control-fiber", "treated-fiber", "reference"):
        assert outcome[name].onset_X - 850.0 < 50.0
        # ... and before the no-fiber fits show any.
        assert outcome[name].onset_time < min(
            outcome["control-nofiber"].onset_time, outcome["treated-nofiber"].onset_time
        )
    # More thickness fluidity closes slower (section 3.5).
    closure = [run(wf.preset("reference", zeta=z), 80.0, output_times=[]).closure_time for z in (0.0, 0.015, 0.03)]
    assert closure[0] < closure[1] < closure[2]


def test_no_closure_gives_nan_not_error():
    raw = run(wf.preset("reference"), 5.0, output_times=[0.0, 5.0])
    assert math.isnan(raw.closure_time) and raw.time[-1] == 5.0


def test_failures_raise_with_time_and_reason():
    p = wf.preset("control-fiber")
    with pytest.raises(wf.SolverError, match=r"at t = .* maximum number of time steps"):
        run(p, 48.0, output_times=[], max_steps=10)
    with pytest.raises(wf.SolverError, match=r"at t = .*equilibrium did not converge"):
        run(p, 48.0, output_times=[], newton_iter=1, tol=0.0, dt_max=5.0)


def test_bad_options_are_named():
    p = wf.preset("reference")
    with pytest.raises(wf.ParameterError, match="n_cells"):
        run(p, 1.0, n_cells=2)
    with pytest.raises(wf.ParameterError, match="unknown solver option"):
        run(p, 1.0, ncells=40)
    with pytest.raises(wf.ParameterError, match="t_end"):
        wf.simulate(p, t_end=-1.0)
    with pytest.raises(wf.ParameterError, match="method"):
        wf.simulate(p, t_end=1.0, method="magic")


def test_onset_and_closure_times_converge_at_second_order():
    # control-nofiber, measured: onset 15.8650, 15.8230, 15.8124 (48, 96, 192 cells) against
    # 15.8098 at 384 (order 2.0); closure 32.2383, 32.2513, 32.2564, 32.2581 and 32.2586 at
    # 768: successive differences shrink by 2.5, 3.0, 3.4, i.e. the closure time (R -> 0.05 r0,
    # the most singular instant) reaches second order only slowly.
    p = wf.preset("control-nofiber")
    raws = {n: run(p, 80.0, output_times=[], n_cells=n) for n in (48, 96, 192, 384)}
    errors = [abs(raws[n].onset_time - raws[384].onset_time) for n in (48, 96)]
    assert abs(np.log2(errors[0] / errors[1]) - 2.0) < 0.35, errors
    closure = [raws[n].closure_time for n in (48, 96, 192, 384)]
    steps = np.diff(closure)
    ratios = steps[:-1] / steps[1:]
    assert np.all(steps > 0) and np.all(ratios > 2.2) and ratios[-1] > ratios[0]
    assert raws[96].onset_X == 850.0  # at the front node


@pytest.mark.parametrize("gamma", [0.012, 0.028])
@pytest.mark.parametrize("output_times", [[], None])
def test_loss_of_ellipticity_is_reported_not_stepped_over(gamma, output_times):
    # Strong fibers without fluidity: the radially compressed rear softens through the
    # fiber term until d sigma_rr / d f_er < 0. Whatever the step sequence (set here by the
    # output times), the run must stop with that reason, not return a run that never closes.
    p = wf.Params(beta=0.0, zeta=0.0, eta=79.0, k_h=0.625, gamma=gamma)
    for n in (48, 96):
        with pytest.raises(wf.SolverError, match="lost ellipticity"):
            run(p, 48.0, output_times=output_times, n_cells=n)


def _fixed_step_front(p, dt: float, times: np.ndarray) -> tuple[np.ndarray, int]:
    """R at ``times`` with fixed bs3 steps ``dt`` on 96 cells, and the steps ended at a kink crossing."""
    from woundflow.solvers import kernel
    from woundflow.solvers.lagrangian import Lagrangian

    method = Lagrangian()
    stepper = method.start(p, float(times[-1]), method.check(dict(Lagrangian.options, tol=0.0, dt_max=dt)))
    radii = []
    for t in times:
        stepper.advance(t)
        radii.append(stepper.R)
    return np.array(radii), int(stepper.scalars[kernel.N_KINK_EVENTS])


def test_time_order_three_across_the_tension_only_kink():
    # Both regularizations (issue 18): the tension-only fibers switch off element by element as
    # the front passes, and the rates d(a, b)/dt have a kink in time at each crossing of I_k = 1.
    # Steps end at each crossing (kernel.locate_kink). Measured against dt = 0.003 h (R every 0.4 h
    # to 18 h): errors 7.6e-4, 9.3e-5, 1.1e-5 um at dt = 0.4, 0.2, 0.1 h, orders 3.03, 3.01; without
    # the location 2.0e-3, 4.4e-4, 1.2e-5, 1.3e-5 um (orders 2.2, 5.3, -0.1 at dt = 0.05 h).
    p = wf.preset("control-fiber", fiber_law="tension-only", border_tension=600.0)
    times = np.arange(0.4, 18.0, 0.4)
    ref, _ = _fixed_step_front(p, 0.025, times)
    runs = [_fixed_step_front(p, dt, times) for dt in (0.4, 0.2, 0.1)]
    errors = [np.max(np.abs(radii - ref)) for radii, _ in runs]
    assert np.all(np.abs(observed_order(errors) - 3.0) < 0.3), (errors, observed_order(errors))
    assert errors[0] < 2e-3, errors
    assert all(events >= 40 for _, events in runs), [events for _, events in runs]


def test_regularized_space_orders_two_for_R_and_the_front_velocity():
    # The tension-only kink (issue 18, docs/verification.md 2.1): dv/dX jumps at I_k = 1, so one linear
    # element across it makes the velocity first order; kernel.velocity splits that element at the
    # kink (a node there, condensed). R(t) stays second order (the state equations are unchanged), and
    # the front velocity is second order too. Measured here (frames at `times`, against 384 cells):
    # v L2 0.0301, 0.00738, 0.00182 um/h (orders 2.03, 2.02), max 0.171, 0.0390, 0.00954 (2.13, 2.03);
    # with the one-sided element (before) L2 0.0753, 0.0381, 0.0189 (orders 0.98, 1.01), max 0.264, 0.132,
    # 0.0531 (1.00, 1.31).
    p = wf.preset("control-fiber", fiber_law="tension-only", border_tension=600.0)
    times = np.arange(0.0, 18.0, 0.25)
    k = times.size  # the frames at `times` (not the closing one)
    ref = run(p, 30.0, output_times=times, n_cells=384, tol=1e-8)
    err_R, err_v, max_v = [], [], []
    for n in (24, 48, 96):
        raw = run(p, 30.0, output_times=times, n_cells=n, tol=1e-8)
        err_R.append(np.sqrt(np.mean((raw.r[:k, 0] - ref.r[:k, 0]) ** 2)))
        err_v.append(np.sqrt(np.mean((raw.v[:k, 0] - ref.v[:k, 0]) ** 2)))
        max_v.append(np.max(np.abs(raw.v[:k, 0] - ref.v[:k, 0])))
    assert np.all(np.abs(observed_order(err_R) - 2.0) < 0.25), (err_R, observed_order(err_R))
    assert np.all(np.abs(observed_order(err_v) - 2.0) < 0.25), (err_v, observed_order(err_v))
    assert np.all(np.abs(observed_order(max_v) - 2.0) < 0.35), (max_v, observed_order(max_v))


def test_tension_only_onset_is_second_order_in_space():
    # With tension-only fibers and tau = 0 the constriction starts at the front when the fibers there
    # engage (I_k - 1 at the front turns positive and the areal rate jumps negative); the onset step
    # takes the front's rate from the time-differentiated traction condition on the front's side of
    # the kink (kernel.front_areal_rates) and places the onset at the crossing. Measured (tol 1e-9):
    # 24.080426, 24.070432, 24.067911 h (96, 192, 384 cells; orders 1.99), 1536 cells 24.067118 h;
    # the element rates' extrapolation (before) gave 24.575, 24.279, 24.169 h (orders 1.43): first order.
    p = wf.preset("control-fiber", fiber_law="tension-only", border_tension=0.0)
    raws = [run(p, 30.0, output_times=[], n_cells=n, tol=1e-9) for n in (96, 192, 384)]
    onsets = np.array([raw.onset_time for raw in raws])
    steps = np.abs(np.diff(onsets))
    assert abs(math.log2(steps[0] / steps[1]) - 2.0) < 0.25, onsets
    assert abs(onsets[-1] + (onsets[-1] - onsets[-2]) / 3.0 - 24.06712) < 2e-4, onsets  # Richardson vs 1536
    assert all(raw.onset_X == 850.0 for raw in raws)


def test_reference_tension_only_onset_is_converged_from_96_cells():
    # The reference preset's front engages its fibers at 10.52686 h with the areal rate still positive
    # (+3.155e-5 1/h); the rate reaches 0 at 10.54924 h. While the kink lies between the front and
    # element 0's midpoint, kernel.velocity splits element 0 there (kernel.kink_roots: the root
    # extrapolated from the first two midpoints), the front's state comes from the traction condition
    # (kernel.front_stretches) and the front's crossing ends a step (kernel.locate_kink). Measured (tol
    # 1e-9): 10.549297, 10.549240 h on 96, 192 cells (10.549247, 10.549239 on 384, 768). Before:
    # 10.540104, 10.540070 h (element 0 unsplit and the front's state extrapolated across the kink).
    p = wf.preset("reference", fiber_law="tension-only", border_tension=0.0)
    for n in (96, 192):
        raw = run(p, 11.0, output_times=[], n_cells=n, tol=1e-9)
        assert abs(raw.onset_time - 10.54924) < 1e-4, (n, raw.onset_time)
        assert raw.onset_X == 850.0


def test_kink_between_the_front_and_the_first_midpoint_splits_element_0():
    # Between the front and element 0's midpoint no midpoint lies on the front's side of the kink:
    # kernel.kink_roots extrapolates the root from midpoints 0 and 1, and kernel.velocity splits element
    # 0 there, as on a mesh fitted to the kink (assembled densely here). Reference preset, 96 cells,
    # t = 10.535 h (the front engaged at 10.5274 h, element 0's midpoint not yet). Measured: the root at
    # 0.061 of element 0; the fitted mesh's velocity to 1.1e-12 of max |v|; with element 0 unsplit (as
    # before) v_front differs by 1.9e-3 um/h.
    from woundflow.constitutive import fiber_invariant
    from woundflow.solvers import kernel
    from woundflow.solvers.lagrangian import DEFAULTS, LagrangianStepper

    p = wf.preset("reference", fiber_law="tension-only", border_tension=0.0)
    stepper = LagrangianStepper(p, dict(DEFAULTS, n_cells=96, tol=1e-9))
    stepper.advance(10.535)
    X, r, n = stepper.X, stepper.r, stepper.n_el
    a, b = stepper.y[:n], stepper.y[n:]
    f_er, f_eth = kernel.front_stretches(r, stepper.y, X, p.mu, p.eta, p.k_h, 0.0)
    assert fiber_invariant(f_er, f_eth, p.k_h) > 1.0 > kernel.kink_excess(r, stepper.y, X, p.k_h)[0] + 1.0
    roots, left_on = kernel.kink_roots(r, X, a, b, p.k_h)
    assert np.sum(np.isfinite(roots)) == 1 and X[0] < roots[0] < 0.5 * (X[0] + X[1]) and left_on[0], roots[:3]
    a_dot, b_dot = kernel.rates(r, X, a, b, p.gamma, p.beta, p.zeta, p.mu, p.eta, p.k_h, True)
    v = kernel.velocity(r, X, a, b, a_dot, b_dot, p.mu, p.eta, p.k_h, True)
    x = roots[0]
    nodes = np.concatenate(([X[0], x], X[1:]))
    radii = np.concatenate(([r[0], r[0] + (x - X[0]) / (X[1] - X[0]) * (r[1] - r[0])], r[1:]))
    parts = [(0, p.eta, False), (0, 0.0, False)] + [(e, p.eta, True) for e in range(1, n)]
    fitted = _assembled_velocity(nodes, radii, parts, a, b, a_dot, b_dot, p)
    assert np.max(np.abs(v - np.delete(fitted, 1))) < 1e-9 * np.max(np.abs(v)), np.max(np.abs(v - np.delete(fitted, 1)))
    one_sided = _assembled_velocity(X, r, [(e, p.eta, True) for e in range(n)], a, b, a_dot, b_dot, p)
    assert abs(v[0] - one_sided[0]) > 1e-4, abs(v[0] - one_sided[0])


@pytest.mark.slow
def test_tension_only_onsets_converge_in_space():
    # benchmarks/studies/onset_space_orders.py, tol 1e-9. control-fiber: 96-1536 cells, orders of
    # the differences 1.99, 1.99, 2.00. treated-fiber: 8.219142, 8.219125, 8.219135, 8.219145 h on
    # 192-1536 cells, within the time error (tol 1e-9 to 1e-11 move it by 3e-5 h). reference: the
    # rate just after the front's fibers engage (10.52686 h) is +3.155e-5 1/h, positive on every
    # mesh, and reaches 0 at 10.5492 h. Until 17 Dec (wp18k) meshes up to 384 cells found 10.540-10.542 h
    # (element 0 unsplit while the kink lay in its front half, and the front's state extrapolated
    # across the kink); now 10.549297, 10.549240, 10.549247, 10.549239 h on 96 ... 768 cells.
    levels = (96, 192, 384, 768, 1536)
    onsets = {}
    for name in ("control-fiber", "treated-fiber", "reference"):
        p = wf.preset(name, fiber_law="tension-only", border_tension=0.0)
        onsets[name] = np.array([run(p, 30.0, output_times=[], n_cells=n, tol=1e-9).onset_time for n in levels])
    orders = observed_order(np.abs(np.diff(onsets["control-fiber"])))  # 1.99, 1.99, 2.00 measured
    assert np.all(np.abs(orders - 2.0) < 0.15), (onsets["control-fiber"], orders)
    assert np.ptp(onsets["treated-fiber"][1:]) < 5e-5, onsets["treated-fiber"]
    assert abs(onsets["treated-fiber"][-1] - 8.21914) < 5e-5, onsets["treated-fiber"]
    assert np.all(np.abs(onsets["reference"] - 10.54924) < 1e-4), onsets["reference"]


def _assembled_velocity(nodes, radii, parts, a, b, a_dot, b_dot, p):
    """Nodal velocity of the elements ``parts`` (element, eta, tension_only) on ``nodes``, assembled densely."""
    from woundflow.solvers import kernel

    m = len(parts)
    matrix, forcing = np.zeros((m + 1, m + 1)), np.zeros(m + 1)
    for j, (e, eta_j, tension_only) in enumerate(parts):
        terms = kernel._element_velocity_terms(
            nodes[j], nodes[j + 1], radii[j], radii[j + 1], a[e], b[e], a_dot[e], b_dot[e], p.mu, eta_j, p.k_h,
            tension_only,
        )  # fmt: skip
        matrix[j : j + 2, j : j + 2] += np.reshape(terms[:4], (2, 2))
        forcing[j : j + 2] += terms[4:]
    v = np.zeros(m + 1)
    v[:m] = np.linalg.solve(matrix[:m, :m], -forcing[:m])
    return v


def test_kink_element_velocity_is_the_velocity_on_a_mesh_fitted_to_the_kink():
    # kernel.velocity splits the element that holds I_k = 1 (tension-only fibers) at the kink and
    # condenses the node there; this is the velocity problem on the refined mesh with that node
    # (each part on its side's law), assembled and solved densely here. Measured: 4e-12 to 1.1e-11
    # um/h of max |v| = 38 um/h at t = 4.5, 6, 10 h; the unsplit element differs by 1e-3 to 1e-2 um/h.
    from woundflow.solvers import kernel
    from woundflow.solvers.lagrangian import DEFAULTS, LagrangianStepper

    p = wf.preset("control-fiber", fiber_law="tension-only", border_tension=600.0)
    stepper = LagrangianStepper(p, dict(DEFAULTS, n_cells=48, tol=1e-8))
    for t in (4.5, 10.0):
        stepper.advance(t)
        X, r, n = stepper.X, stepper.r, stepper.n_el
        a, b = stepper.y[:n], stepper.y[n:]
        a_dot, b_dot = kernel.rates(r, X, a, b, p.gamma, p.beta, p.zeta, p.mu, p.eta, p.k_h, True)
        v = kernel.velocity(r, X, a, b, a_dot, b_dot, p.mu, p.eta, p.k_h, True)
        roots, left_on = kernel.kink_roots(r, X, a, b, p.k_h)
        assert np.sum(~np.isnan(roots)) == 1, roots
        nodes, radii, parts = [X[0]], [r[0]], []
        for e in range(n):
            if not np.isnan(roots[e]):
                x = roots[e]
                nodes.append(x)
                radii.append(r[e] + (x - X[e]) / (X[e + 1] - X[e]) * (r[e + 1] - r[e]))
                parts += [(e, p.eta if left_on[e] else 0.0, False), (e, 0.0 if left_on[e] else p.eta, False)]
            else:
                parts.append((e, p.eta, True))
            nodes.append(X[e + 1])
            radii.append(r[e + 1])
        fitted = _assembled_velocity(nodes, radii, parts, a, b, a_dot, b_dot, p)
        on_mesh = np.isin(np.array(nodes), X)
        assert np.max(np.abs(v - fitted[on_mesh])) < 1e-9 * np.max(np.abs(v)), np.max(np.abs(v - fitted[on_mesh]))
        one_sided = _assembled_velocity(X, r, [(e, p.eta, True) for e in range(n)], a, b, a_dot, b_dot, p)
        assert np.max(np.abs(v - one_sided)) > 1e-4, np.max(np.abs(v - one_sided))
