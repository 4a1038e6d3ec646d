"""Tests of the paper's fixed-domain Eulerian scheme (woundflow.solvers.eulerian).

Checks against exact solutions (the closed-form elastic velocity at t = 0), measured
convergence orders in space (2) and time (4), the drift of the equilibrium constraint,
the reference-map tracking of material points, the boundary conditions, the Dataset
layout, and input validation.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import woundflow as wf
from woundflow import constitutive
from woundflow.errors import ParameterError, SolverError
from woundflow.fields import VARIABLE_UNITS
from woundflow.solvers import eulerian as eu
from woundflow.solvers import linear


def observed_order(errors: list[float], ratio: float = 2.0) -> np.ndarray:
    """Orders log(e_k / e_{k+1}) / log(ratio) of successive refinements."""
    e = np.asarray(errors)
    return np.log(e[:-1] / e[1:]) / math.log(ratio)


@pytest.mark.parametrize("name", ["control-fiber", "control-nofiber"])
def test_initial_velocity_converges_at_second_order_to_closed_form(name):
    p = wf.preset(name)
    errors = []
    for n in (41, 81, 161):
        raw = eu.run_eulerian(p, 1.0, n_points=n, output_times=[0.0])
        exact = linear.elastic_velocity(p, raw.X)
        errors.append(np.max(np.abs(raw.v[0] - exact)))
    orders = observed_order(errors)
    assert np.all((orders > 1.9) & (orders < 2.1)), orders
    assert errors[-1] < 1e-3 * abs(linear.elastic_velocity(p, np.array([p.r0]))[0])


def test_time_stepping_is_fourth_order():
    p = wf.preset("reference")
    ref = eu.run_eulerian(p, 12.0, n_points=41, dt=0.025, output_times=[12.0])
    errors = []
    for dt in (0.8, 0.4, 0.2):
        raw = eu.run_eulerian(p, 12.0, n_points=41, dt=dt, output_times=[12.0])
        errors.append(np.max(np.abs(raw.r[0] - ref.r[0])) + np.max(np.abs(raw.v[0] - ref.v[0])))
    orders = observed_order(errors)
    assert np.all((orders > 3.6) & (orders < 4.4)), orders


def _front_radii_and_kink_events(p, dt: float, times=(5.0, 10.0, 20.0)) -> tuple[np.ndarray, int]:
    stepper = eu.Eulerian().start(p, times[-1], eu.Eulerian().check(dict(eu.Eulerian.options, dt=dt)))
    radii = []
    for t in times:
        stepper.advance(t)
        radii.append(stepper.R)
    return np.array(radii), stepper.n_kink_events


def test_time_stepping_converges_across_the_tension_only_kink():
    # Both regularizations (issue 18): the tension-only fibers switch off cell by cell as the
    # front passes (93 crossings of I_k = 1 by t = 20 h). Steps end at each crossing and the
    # stages keep the step's sides of the kink; without that, R(dt) - R(dt/2) was 0.34, 0.12
    # um at dt = 0.2, 0.1 h (orders 1.5, then 5.3). Measured with it: 1.4e-6, 1.3e-7 um (order
    # 3.45; the next halving gives 3.0e-8, order 2.1, near the floor set by the projections).
    # The bounds: order >= 2 (the target), differences 10x the measured ones.
    p = wf.preset("control-fiber", fiber_law="tension-only", border_tension=600.0)
    runs = [_front_radii_and_kink_events(p, dt) for dt in (0.2, 0.1, 0.05)]
    diffs = [float(np.max(np.abs(a[0] - b[0]))) for a, b in zip(runs[:-1], runs[1:], strict=True)]
    assert diffs[0] < 1.4e-5 and diffs[1] < 1.3e-6, diffs
    assert observed_order(diffs)[0] >= 2.0, diffs
    assert all(events >= 50 for _, events in runs), [events for _, events in runs]


def test_space_convergence_of_the_gap_radius_is_second_order():
    # R(12 h) at three resolutions against a fine run: second order.
    p = wf.preset("treated-fiber")
    fine = eu.run_eulerian(p, 12.0, n_points=641, output_times=[12.0]).r[0, 0]
    errors = [abs(eu.run_eulerian(p, 12.0, n_points=n, output_times=[12.0]).r[0, 0] - fine) for n in (41, 81, 161)]
    orders = observed_order(errors)
    assert np.all((orders > 1.7) & (orders < 2.4)), (errors, orders)


def test_discrete_constraint_is_differentiated_exactly():
    # d/dt of the discrete equilibrium residual along the scheme's own rates is -lambda E.
    p = wf.preset("control-fiber")
    grid = eu._make_grid(61, eu.DEFAULT_GRADING)
    state = eu.initial_state(p, 61)
    for _ in range(40):
        state = eu._rk4_step(p, grid, state, 0.1, 0.0)
    bump = 1.0 + 1e-3 * np.sin(np.linspace(0.0, 7.0, state.f_er.size))
    state = eu.EulerianState(state.R, state.f_er * bump, state.f_eth, state.y)
    lam = 3.0
    k = eu._rhs(p, grid, state.R, state.f_er, state.f_eth, state.y, lam)
    eps = 1e-5

    def shifted(sign):
        return eu.EulerianState(*(x + sign * eps * dx for x, dx in zip(state, k[:4], strict=False)))

    d_res = (eu.equilibrium_residual(p, shifted(+1)) - eu.equilibrium_residual(p, shifted(-1))) / (2 * eps)
    res = eu.equilibrium_residual(p, state)
    assert np.max(np.abs(res)) > 1e-4
    assert np.max(np.abs(d_res + lam * res)) < 1e-6 * np.max(np.abs(lam * res))


def test_discrete_constraint_is_differentiated_exactly_across_the_kink():
    # The same with tension-only fibers: the row whose cells straddle the kink takes its hoop
    # term over its two parts (eulerian_kernel.kink_hoop_rows), a function of the located root;
    # its velocity row adds that row's analytic gradient times the stretch rates.
    from woundflow.solvers import eulerian_kernel as ek

    p = wf.preset("control-fiber", fiber_law="tension-only", border_tension=600.0)
    stepper = eu.Eulerian().start(p, 8.0, eu.Eulerian().check(dict(eu.Eulerian.options, n_points=61)))
    stepper.advance(6.0)
    grid, state = stepper.grid, stepper.state
    bump = 1.0 + 1e-3 * np.sin(np.linspace(0.0, 7.0, state.f_er.size))
    state = eu.EulerianState(state.R, state.f_er * bump, state.f_eth, state.y)
    eta = ek.fiber_moduli(state.f_er, state.f_eth, p.eta, p.k_h)
    kinks = ek.kink_roots(state.f_er, state.f_eth, grid.sc, grid.hs, p.k_h, eta)
    b = constitutive.stresses(state.f_er, state.f_eth, p.mu, eta, p.k_h, False)[1]
    rows = np.flatnonzero(~np.isnan(ek.kink_hoop_rows(grid.sc, kinks, b, np.zeros(b.size), eta)))
    assert rows.size == 1
    lam = 3.0
    k = eu._rhs(p, grid, state.R, state.f_er, state.f_eth, state.y, lam)
    eps = 1e-5

    def shifted(sign):
        return eu.EulerianState(*(x + sign * eps * dx for x, dx in zip(state, k[:4], strict=False)))

    d_res = (
        eu.equilibrium_residual(p, shifted(+1), grid=grid) - eu.equilibrium_residual(p, shifted(-1), grid=grid)
    ) / (2 * eps)
    res = eu.equilibrium_residual(p, state, grid=grid)
    assert np.max(np.abs(res)) > 1e-4
    assert np.max(np.abs(d_res + lam * res)) < 1e-6 * np.max(np.abs(lam * res))
    assert abs(d_res[rows[0]] + lam * res[rows[0]]) < 1e-6 * np.max(np.abs(lam * res))


def test_drift_control_damps_a_perturbed_constraint():
    # Start off the constraint: with drift rate lambda the residual decays as exp(-lambda t).
    p = wf.preset("reference")
    grid = eu._make_grid(61, eu.DEFAULT_GRADING)
    st = eu.initial_state(p, 61)
    bump = 1.0 + 1e-4 * np.cos(np.linspace(0.0, 5.0, st.f_er.size))
    st = eu.EulerianState(st.R, st.f_er * bump, st.f_eth, st.y)
    res0 = np.max(np.abs(eu.equilibrium_residual(p, st)))
    dt, lam, n = 0.05, 2.0, 20
    for _ in range(n):
        st = eu._rk4_step(p, grid, st, dt, lam)
    res1 = np.max(np.abs(eu.equilibrium_residual(p, st)))
    # With the forcing frozen over a step E_{n+1} = (1 - lambda dt) E_n + O(dt^5).
    expected = res0 * (1.0 - lam * dt) ** n
    assert res1 == pytest.approx(expected, rel=0.05)
    assert res1 < 0.2 * res0


def test_drift_stays_small_and_control_reduces_it():
    p = wf.preset("treated-nofiber")  # purely elastic: the largest strains at closure
    off = eu.run_eulerian(p, 48.0, n_points=61, output_times=[], drift_rate=0.0)
    on = eu.run_eulerian(p, 48.0, n_points=61, output_times=[])
    assert math.isfinite(on.closure_time)
    # Stress residual far below the O(h^2) stress discretization error (~1e-3 here) ...
    assert on.max_equilibrium_residual < 1e-6
    # ... and an order of magnitude below the uncontrolled drift.
    assert on.max_equilibrium_residual < 0.1 * off.max_equilibrium_residual


@pytest.fixture(scope="module")
def reference_dataset():
    return wf.simulate(wf.preset("reference"), t_end=48.0, method="eulerian", n_points=101, dt_output=0.25)


def test_dataset_layout_and_attributes(reference_dataset):
    ds = reference_dataset
    p = wf.preset("reference")
    assert set(VARIABLE_UNITS) <= set(ds.variables)
    assert ds["r"].dims == ("time", "X")
    assert ds["X"].values[0] == p.r0 and ds["X"].values[-1] == p.r_out
    assert ds.attrs["solver"] == "eulerian"
    assert ds["time"].values[0] == 0.0
    assert np.all(np.diff(ds["R"].values) < 0)
    for key in ("closure_time", "onset_time", "onset_X", "onset_radius", "n_points", "dt", "grading"):
        assert key in ds.attrs
    # The run stops at closure: last frame at the closure time, R there = closure radius.
    assert ds["time"].values[-1] == pytest.approx(ds.attrs["closure_time"], abs=1e-12)
    assert ds["R"].values[-1] == pytest.approx(p.closure_radius_um, rel=1e-8)
    assert ds.attrs["max_equilibrium_residual"] < 1e-8


def test_boundary_conditions_hold(reference_dataset):
    ds = reference_dataset
    assert np.max(np.abs(ds["v"].isel(X=-1).values)) < 1e-12  # v(r_out) = 0
    # traction-free front: sigma_rr(R) = 0 up to the second-order extrapolation error
    scale = float(np.max(np.abs(ds["sigma_thth"].values)))
    assert np.max(np.abs(ds["sigma_rr"].isel(X=0).values)) < 2e-3 * scale
    # dR/dt = v(R): compare centred differences of R with the front velocity
    t, R, vf = ds["time"].values, ds["R"].values, ds["v"].isel(X=0).values
    dRdt = (R[2:] - R[:-2]) / (t[2:] - t[:-2])
    ok = np.diff(t)[1:] > 0.2  # skip the shorter step into closure
    assert np.max(np.abs(dRdt[ok] - vf[1:-1][ok])) < 2e-2 * np.max(np.abs(vf))


def test_reference_map_tracks_material_points(reference_dataset):
    # The sampled radii r(X, t) must move with the sampled velocity: dr/dt = v at fixed X.
    ds = reference_dataset.isel(time=slice(0, -2))
    t, r, v = ds["time"].values, ds["r"].values, ds["v"].values
    drdt = (r[2:] - r[:-2]) / (t[2:, None] - t[:-2, None])
    err = np.max(np.abs(drdt - v[1:-1]))
    assert err < 1e-2 * np.max(np.abs(v))
    # and the initial positions are the material coordinates
    assert np.allclose(r[0], ds["X"].values)


def test_stresses_follow_from_the_stretches(reference_dataset):
    ds = reference_dataset
    p = wf.preset("reference")
    s_rr, s_tt = constitutive.stresses(ds["f_er"].values, ds["f_eth"].values, p.mu, p.eta, p.k_h)
    assert np.allclose(ds["sigma_rr"].values, s_rr) and np.allclose(ds["sigma_thth"].values, s_tt)


def test_simulate_dispatches_and_respects_output_times():
    p = wf.preset("control-fiber")
    ds = wf.simulate(p, t_end=6.0, method="eulerian", n_points=41, output_times=[0.0, 1.5, 6.0])
    assert list(ds["time"].values) == [0.0, 1.5, 6.0]
    assert math.isnan(ds.attrs["closure_time"])


@pytest.mark.parametrize(
    "options, fragment",
    [
        (dict(n_points=3), "n_points"),
        (dict(dt=0.0), "dt"),
        (dict(grading=0.5), "grading"),
        (dict(output_times=[2.0, 1.0]), "output_times"),
        (dict(drift_rate=-1.0), "drift_rate"),
    ],
)
def test_bad_options_raise_parameter_error(options, fragment):
    with pytest.raises(ParameterError, match=fragment):
        eu.run_eulerian(wf.preset("reference"), 1.0, **options)


@pytest.mark.parametrize("name", ["control-fiber", "treated-nofiber"])
def test_numba_and_numpy_backends_agree(name):
    p = wf.preset(name)
    a = eu.run_eulerian(p, 48.0, n_points=41, output_times=[6.0, 24.0], backend="numba")
    b = eu.run_eulerian(p, 48.0, n_points=41, output_times=[6.0, 24.0], backend="numpy")
    assert a.closure_time == pytest.approx(b.closure_time, abs=1e-9)
    for name_ in ("r", "v", "f_er", "f_eth"):
        assert np.allclose(getattr(a, name_), getattr(b, name_), rtol=1e-9, atol=1e-9)
    assert a.n_steps == b.n_steps


def test_numba_and_numpy_backends_agree_across_the_kink():
    # Tension-only fibers under a border tension: the stages hold per-cell fiber moduli.
    p = wf.preset("control-fiber", fiber_law="tension-only", border_tension=600.0)
    a = eu.run_eulerian(p, 8.0, n_points=41, output_times=[4.0, 8.0], backend="numba")
    b = eu.run_eulerian(p, 8.0, n_points=41, output_times=[4.0, 8.0], backend="numpy")
    assert a.n_steps == b.n_steps > 40  # 40 steps of dt = 0.2 h plus the crossings
    for name_ in ("r", "v", "f_er", "f_eth"):
        assert np.allclose(getattr(a, name_), getattr(b, name_), rtol=1e-9, atol=1e-9)


def _kink_state(g_cells: np.ndarray, k_h: float, n: int):
    """Stretches at the cell centres of an n-node grid whose I_k - 1 is ``g_cells`` (f_eth given)."""
    grid = eu._make_grid(n, eu.DEFAULT_GRADING)
    f_eth = 1.0 + 0.02 * np.cos(3.0 * grid.sc)
    f_er = np.sqrt((g_cells + 1.0 - k_h * f_eth**2) / (1.0 - k_h))
    return grid, f_er, f_eth


@pytest.mark.parametrize("zone", ["two sides", "one-cell zone"])
def test_kink_row_gradient_is_the_derivative_of_the_kink_row(zone):
    # The velocity rows and the projection take the kink row's gradient analytically
    # (eulerian_kernel.kink_row_gradients: through sigma_thth and the located root); against
    # central differences of the row itself (kink_row_gradients_fd) it must agree to the
    # differences' own error. Both root branches: two cells on each side, and a zone of one cell
    # (its side has a single midpoint).
    from woundflow.solvers import eulerian_kernel as ek

    p = wf.preset("control-fiber", fiber_law="tension-only")
    grid = eu._make_grid(61, eu.DEFAULT_GRADING)
    x = grid.sc
    if zone == "two sides":
        g = np.where(x < 0.31, 0.03 * (0.31 - x), 0.11 * (0.31 - x)) + 0.02 * (x - 0.31) ** 2
    else:
        e = np.searchsorted(x, 0.4)  # the zone: g < 0 in cell e only, its roots in cells e - 1 and e + 1
        g = 0.05 * (np.abs(x - x[e]) - 0.85 * (x[e + 1] - x[e])) + 0.01 * (x - x[e]) ** 2
    _, f_er, f_eth = _kink_state(g, p.k_h, 61)
    kernel = ek.load_backend("numba")
    eta = kernel.fiber_moduli(f_er, f_eth, p.eta, p.k_h)
    kinks = kernel.kink_roots(f_er, f_eth, grid.sc, grid.hs, p.k_h, eta)
    b = kernel.stresses(f_er, f_eth, p.mu, eta, p.k_h, False)[1]
    wm = kernel.kink_hoop_rows(grid.sc, kinks, b, np.zeros(f_er.size), eta)
    rows = np.flatnonzero(~np.isnan(wm))
    assert rows.size == (1 if zone == "two sides" else 2), rows
    exact = kernel.kink_row_gradients(f_er, f_eth, grid.sc, grid.hs, p.mu, eta, p.k_h, wm)
    fd = kernel.kink_row_gradients_fd(f_er, f_eth, grid.sc, grid.hs, p.mu, eta, p.k_h, wm)
    assert np.array_equal(exact[0], rows) and np.array_equal(exact[0], fd[0])
    for k in range(rows.size):
        scale = max(np.max(np.abs(exact[2][k])), np.max(np.abs(exact[3][k])))
        assert np.count_nonzero(exact[2][k]) >= 3 and scale > 0.1 * (p.mu + p.eta)
        for analytic, differenced in zip(exact[2:], fd[2:], strict=True):
            assert np.max(np.abs(analytic[k] - differenced[k])) < 1e-6 * scale
    interpreted = ek.load_backend("numpy").kink_row_gradients(f_er, f_eth, grid.sc, grid.hs, p.mu, eta, p.k_h, wm)
    assert np.allclose(interpreted[2], exact[2], rtol=1e-12, atol=1e-12 * scale)


def test_sampling_across_a_kink_takes_each_side_s_stencil():
    # The Dataset of a tension-only run samples v, f_er, f_eth (slope jump at the kink) at the
    # material points with stencils on each query's side of the located kink
    # (eulerian_kernel.lagrange4_sides). A field with a slope jump at x_k on the default graded nodes,
    # worst case over 13 kink positions: the plain 4-point stencil is first order (measured max errors
    # 0.0180, 0.0118, 0.00468 at 41, 81, 161 nodes, 0.97 over both halvings), the sided one fourth
    # (2.77e-4, 2.95e-5, 2.62e-6: 3.36). The bounds: < 1.5 and > 3.
    from woundflow.solvers import eulerian_kernel as ek

    kernel = ek.load_backend("numba")

    def field(x, xk):
        return np.where(x < xk, np.sin(3.0 * x), np.sin(3.0 * xk) + 2.0 * (x - xk) + np.cos(x) - np.cos(xk))

    xq = np.linspace(0.0, 1.0, 401)
    plain, sided = [], []
    for n in (41, 81, 161):
        s = eu._make_grid(n, eu.DEFAULT_GRADING).s
        ep = es = 0.0
        for xk in np.linspace(0.2, 0.6, 13):
            exact = field(xq, xk)
            ep = max(ep, float(np.max(np.abs(kernel.lagrange4(s, field(s, xk)[None], xq)[0] - exact))))
            got = kernel.lagrange4_sides(s, field(s, xk)[None], xq, np.array([xk]))[0]
            es = max(es, float(np.max(np.abs(got - exact))))
        plain.append(ep)
        sided.append(es)
    assert 0.5 * math.log2(plain[0] / plain[2]) < 1.5, plain
    assert 0.5 * math.log2(sided[0] / sided[2]) > 3.0, sided
    # Without cuts it is the plain stencil, bit for bit; a zone of two points between two cuts is
    # interpolated linearly from them alone; the interpreted backend agrees.
    x = np.linspace(0.0, 1.0, 11)
    vals = np.stack((np.sin(x), np.cos(x)))
    assert np.array_equal(kernel.lagrange4_sides(x, vals, xq, np.zeros(0)), kernel.lagrange4(x, vals, xq))
    zone = np.where((x > 0.42) & (x < 0.63), 5.0 * x, 0.0)[None]
    inside = np.linspace(0.45, 0.6, 7)
    assert np.allclose(kernel.lagrange4_sides(x, zone, inside, np.array([0.42, 0.63]))[0], 5.0 * inside)
    cuts = np.array([0.33, 0.77])
    assert np.allclose(
        ek.load_backend("numpy").lagrange4_sides(x, vals, xq, cuts), kernel.lagrange4_sides(x, vals, xq, cuts)
    )


def test_reference_tension_only_onset_is_the_lagrangian_one():
    # Issue 18 (wp18l): with tension-only fibers and tau = 0 the onset is at the front, just after the
    # fibers there engage. The nodal differences of v straddle the kink of v's slope, and main's onset
    # (10.540 h at 201 points, first order towards ~10.527 h) missed the Lagrangian's converged
    # 10.549243 h (tests/test_lagrangian.py). The front's rate from its own state (the traction
    # condition, `eulerian_kernel.front_areal_rates`) gives 10.547998 h at 201 points and 10.549308,
    # 10.549259, 10.549247 h at 401, 801, 1601 (dt 0.05 h; dt 0.2 h the same to 2e-7 h). The
    # 201-point error, 1.25e-3 h, is the solver's v_front while the kink lies between cells 0 and 1
    # (the straddled row's hoop term has no left slope there); the bound is twice it.
    p = wf.preset("reference", fiber_law="tension-only")
    ds = eu.simulate_eulerian(p, 10.7, n_points=201, dt=0.2)
    assert abs(ds.attrs["onset_time"] - 10.549243) < 2.5e-3, ds.attrs["onset_time"]


@pytest.mark.slow
def test_front_velocity_is_second_order_at_the_tension_only_kink():
    # The kink-aware rows (the exact kink cell, one-sided f_er gradients, the straddled row's
    # hoop term over its two parts with its analytic gradient) make v_front second order across
    # the kink; before them it was first order (main: L2 errors 0.0171, 0.00919, 0.00855 um/h at
    # 100, 200, 400 cells, order 0.5 over both refinements). Measured with them (control-fiber,
    # tension-only, tau 600, dt 0.025 h, every 0.05 h to 18 h, against 1600 cells): L2 0.0131,
    # 0.00287, 7.99e-4 um/h (orders 2.19, 1.85; 2.02 over both); R max 0.0406, 0.0103, 0.00247 um.
    # The bounds: the measured orders less 0.25.
    from woundflow.solvers.base import run

    p = wf.preset("control-fiber", fiber_law="tension-only", border_tension=600.0)
    times = np.arange(0.0, 18.0 + 1e-9, 0.05)

    def front(n):
        raw = run("eulerian", p, 80.0, output_times=times, n_cells=n, dt=0.025)
        return raw.r[: times.size, 0], raw.v[: times.size, 0]

    R_ref, v_ref = front(1600)
    runs = [front(n) for n in (100, 200, 400)]
    l2 = [float(np.sqrt(np.mean((v - v_ref) ** 2))) for _, v in runs]
    r_max = [float(np.max(np.abs(R - R_ref))) for R, _ in runs]
    assert 0.5 * math.log2(l2[0] / l2[2]) > 1.77, l2
    assert np.all(observed_order(l2) > 1.6), l2
    assert 0.5 * math.log2(r_max[0] / r_max[2]) > 1.8, r_max


@pytest.mark.slow
def test_layer_velocities_are_second_order_at_the_tension_only_kink():
    # analysis.layers of an Eulerian Dataset: v, f_er, f_eth sampled at the material points on each
    # side of the kink (eulerian._sample) and the kink located from the nodal stretches
    # (kink_positions(point_values=True)). Measured (reference, tension-only, tau 600, dt 0.025 h, every
    # 0.05 h to 18 h, against 1600 cells; 200, 400, 800 cells): max 0.0139, 0.00324, 6.33e-4 um/h
    # (orders 2.10, 2.35; 2.23 over both), L2 1.34e-3, 3.61e-4, 6.24e-5 (2.21 over both). Before (one
    # stencil across the kink, the kink from dr/dX): max 0.0187, 0.00923, 0.00392 (1.02, 1.24; 1.13),
    # L2 1.51e-3, 4.67e-4, 1.16e-4 (1.85). The bounds: about the measured orders less 0.25.
    from woundflow.analysis.layers import layers

    p = wf.preset("reference", fiber_law="tension-only", border_tension=600.0)

    def layer_velocities(n):
        ds = wf.simulate(p, 18.0, method="eulerian", n_cells=n, dt=0.025, dt_output=0.05)
        return layers(ds).sort_values(["layer", "time"])["velocity"].to_numpy()

    reference = layer_velocities(1600)
    differences = [layer_velocities(n) - reference for n in (200, 400, 800)]
    largest = [float(np.max(np.abs(d))) for d in differences]
    l2 = [float(np.sqrt(np.mean(d**2))) for d in differences]
    assert 0.5 * math.log2(largest[0] / largest[2]) > 1.95, largest
    assert np.all(observed_order(largest) > 1.85), largest
    assert 0.5 * math.log2(l2[0] / l2[2]) > 2.0, l2


@pytest.mark.slow
@pytest.mark.parametrize("name", list(wf.PRESETS))
def test_space_order_on_all_presets(name):
    # Self-convergence of R(t) and the layer velocities over 0..24 h at 51..801 nodes.
    from woundflow.analysis.material_points import layer_model_points, sample_at_material_points

    p = wf.preset(name)
    times = np.arange(0.0, 24.01, 2.0)
    runs = [eu.run_eulerian(p, 24.0, n_points=n, output_times=times) for n in (51, 101, 201, 401, 801)]
    q = [
        np.concatenate((r.r[:, 0], sample_at_material_points(r.X, r.v, layer_model_points(p.r0)).ravel())) for r in runs
    ]
    diffs = [np.max(np.abs(a - b)) for a, b in zip(q[:-1], q[1:], strict=False)]
    orders = observed_order(diffs)
    assert np.all(orders[-2:] > 1.8), (diffs, orders)


def test_velocity_field_of_the_initial_state_is_the_elastic_solution():
    p = wf.preset("treated-fiber")
    r, v = eu.velocity_field(p, eu.initial_state(p, 161))
    assert r[0] == p.r0 and r[-1] == p.r_out
    exact = linear.elastic_velocity(p, r)
    assert np.max(np.abs(v - exact)) < 1e-3 * np.max(np.abs(exact))


def test_singular_equilibrium_is_reported_not_hidden():
    # No fluidity and stiff fibers in compression: the front stalls near closure and the
    # velocity problem becomes singular (the Lagrangian solver's Newton fails there too).
    p = wf.Params(beta=0.0, zeta=0.0, eta=79.0, k_h=0.625, gamma=0.015625)
    with pytest.raises(SolverError, match=r"at t = 3[45]\.\d+ h"):
        eu.run_eulerian(p, 48.0, n_points=101, output_times=[])
