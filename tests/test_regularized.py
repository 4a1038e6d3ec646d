"""The two regularizations of issue 18: tension-only fibers and a border line tension.

Hand values of the constitutive law, validation of the new parameters, the front
condition sigma_rr(R) = tau / R in both nonlinear solvers, the linear model's border
load against the nonlinear model in the small-deformation limit, and the agreement of
both methods (with the tolerances of tests/test_agreement.py) at a regularized preset.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from test_agreement import assert_agreement, compare_methods

import woundflow as wf
from woundflow import constitutive
from woundflow.cli import main
from woundflow.errors import ParameterError
from woundflow.io import load_dataset
from woundflow.solvers.linear import simulate_linear
from woundflow.sweeps.grid import full_points, grid_table, params_dict, point_key


def test_stress_hand_values_of_both_fiber_laws():
    # f = (1.2, 0.9), eta = 20, k = 0.5: I_k = 1.125 > 1, both laws give the same stresses.
    # p = 1 / (1.44 * 0.81); s_rr = (1 + 0.5 * 2.5) * 1.44 - p, s_tt = 2.25 * 0.81 - p.
    p = 1.0 / (1.44 * 0.81)
    for law in (False, True):
        s_rr, s_tt = constitutive.stresses(1.2, 0.9, 1.0, 20.0, 0.5, law)
        assert s_rr == pytest.approx(3.24 - p, rel=1e-14) and s_tt == pytest.approx(1.8225 - p, rel=1e-14)
    # f = (0.9, 0.9): I_k = 0.81 < 1; paper: (1 - 0.5 * 20 * 0.19) 0.81 - 1/0.6561, tension-only: no fiber.
    s_rr, _ = constitutive.stresses(0.9, 0.9, 1.0, 20.0, 0.5)
    assert s_rr == pytest.approx((1.0 - 1.9) * 0.81 - 1.0 / 0.6561, rel=1e-14)
    s_rr, s_tt = constitutive.stresses(0.9, 0.9, 1.0, 20.0, 0.5, True)
    assert s_rr == pytest.approx(0.81 - 1.0 / 0.6561, rel=1e-14) and s_tt == s_rr
    assert constitutive.strain_energy_density(0.9, 0.9, 1.0, 20.0, 0.5, True) == pytest.approx(
        0.5 * (1.62 + 1.0 / 0.6561 - 3.0), rel=1e-14
    )


@pytest.mark.parametrize("tension_only", [False, True])
def test_tangent_and_stress_are_derivatives(tension_only):
    # Stress = f dW/df (plane stress, J = 1) and the tangent = d stress / d f, by central
    # differences (h = 1e-6: error ~ h^2 ~ 1e-12 relative), on both sides of I_k = 1.
    rng = np.random.default_rng(3)
    f_er, f_eth = rng.uniform(0.6, 1.5, 200), rng.uniform(0.6, 1.5, 200)
    args = (1.0, 30.0, 0.35, tension_only)
    fiber = (0.65 * f_er**2 + 0.35 * f_eth**2) - 1.0
    keep = np.abs(fiber) > 1e-3  # away from the kink, where one-sided differences differ
    f_er, f_eth = f_er[keep], f_eth[keep]
    h = 1e-6
    W = constitutive.strain_energy_density
    s_rr, s_tt = constitutive.stresses(f_er, f_eth, *args)
    np.testing.assert_allclose(
        f_er * (W(f_er + h, f_eth, *args) - W(f_er - h, f_eth, *args)) / (2 * h), s_rr, rtol=1e-6, atol=1e-7
    )
    np.testing.assert_allclose(
        f_eth * (W(f_er, f_eth + h, *args) - W(f_er, f_eth - h, *args)) / (2 * h), s_tt, rtol=1e-6, atol=1e-7
    )
    tangent = constitutive.stress_tangent(f_er, f_eth, *args)
    plus_er, minus_er = constitutive.stresses(f_er + h, f_eth, *args), constitutive.stresses(f_er - h, f_eth, *args)
    plus_th, minus_th = constitutive.stresses(f_er, f_eth + h, *args), constitutive.stresses(f_er, f_eth - h, *args)
    d_er = [(a - b) / (2 * h) for a, b in zip(plus_er, minus_er, strict=True)]
    d_eth = [(a - b) / (2 * h) for a, b in zip(plus_th, minus_th, strict=True)]
    for got, want in zip(tangent, (d_er[0], d_eth[0], d_er[1], d_eth[1]), strict=True):
        np.testing.assert_allclose(got, want, rtol=1e-6, atol=1e-6)


def test_parameters_are_validated_and_set_from_the_command_line(tmp_path):
    p = wf.preset("reference", fiber_law="tension-only", border_tension=5)
    assert p.tension_only and p.border_tension == 5.0 and p.as_attrs()["fiber_law"] == "tension-only"
    with pytest.raises(ParameterError, match="fiber_law must be one of"):
        wf.preset("reference", fiber_law="one-sided")
    with pytest.raises(ParameterError, match=r"border_tension \(line tension of the gap border\) must be in \[0"):
        wf.preset("reference", border_tension=-1.0)
    out = tmp_path / "run.nc"
    code = main(
        [
            "simulate",
            "--preset",
            "control-nofiber",
            "--set",
            "fiber_law=tension-only",
            "--set",
            "border_tension=5",
            "--t-end",
            "2",
            "--out",
            str(out),
            "--no-progress",
        ]
    )
    assert code == 0
    ds = load_dataset(out)
    assert ds.attrs["fiber_law"] == "tension-only" and ds.attrs["border_tension"] == 5.0
    assert main(["simulate", "--preset", "reference", "--set", "fiber_law=nope", "--no-progress"]) == 2


def test_sweep_points_keep_their_keys_and_carry_the_regularizations():
    base = wf.preset("reference")
    paper_point = full_points(base, grid_table({"beta": [0.01]}))[0]
    assert "fiber_law" not in paper_point and "border_tension" not in paper_point
    assert point_key(paper_point) == point_key(params_dict(base))
    regular = full_points(base.replace(fiber_law="tension-only"), grid_table({"border_tension": [0.0, 10.0]}))
    assert [p.get("border_tension", 0.0) for p in regular] == [0.0, 10.0]
    assert all(p["fiber_law"] == "tension-only" for p in regular)
    assert wf.Params(**regular[1]) == base.replace(fiber_law="tension-only", border_tension=10.0)
    assert len({point_key(p) for p in [paper_point, *regular]}) == 3


@pytest.mark.parametrize("method", ["lagrangian", "eulerian"])
def test_front_carries_the_line_tension(method):
    # Young-Laplace: sigma_rr(R) = tau / R at every output time (the front condition).
    tau = 30.0
    ds = wf.simulate(wf.preset("control-nofiber", border_tension=tau), 6.0, method=method, dt_output=2.0)
    front = ds.sigma_rr.isel(X=0).values
    np.testing.assert_allclose(front, tau / ds.R.values, rtol=2e-3 if method == "eulerian" else 1e-9)
    # The tension pulls the border toward the gap centre: the gap is smaller at once.
    assert ds.R.values[0] < wf.preset("control-nofiber").r0


def test_linear_border_load_matches_the_nonlinear_model_at_small_strain():
    # A tension of 0.5 mu um strains the tissue by ~ tau / (mu r0) ~ 6e-4: the nonlinear
    # solution differs from the linear one by O(strain^2) relative, ~1e-3 of u.
    p = wf.Params(beta=0.02, zeta=0.01, eta=10.0, k_h=0.4, gamma=0.0, border_tension=0.5)
    lin = simulate_linear(p, 4.0, method="fe", n_cells=200, dt_output=1.0)
    non = wf.simulate(p, 4.0, dt_output=1.0, n_cells=200, tol=1e-9)
    u_lin = lin.R.values - p.r0
    u_non = non.R.values - p.r0
    assert np.all(u_lin < 0)
    np.testing.assert_allclose(u_non, u_lin, rtol=3e-3)
    with pytest.raises(ParameterError, match="no tension-only fibers"):
        simulate_linear(p.replace(fiber_law="tension-only"), 4.0)


@pytest.mark.parametrize(
    "name, changes",
    [
        ("control-fiber", dict(fiber_law="tension-only")),
        ("reference", dict(border_tension=20.0)),
        ("control-fiber", dict(fiber_law="tension-only", border_tension=600.0)),
    ],
)
def test_methods_agree_at_regularized_presets(name, changes):
    # The same derived tolerances as the presets (tests/test_agreement.py). With both
    # regularizations the fibers switch off cell by cell as the front passes; the Eulerian
    # steps end at each crossing of the kink I_k = 1 (EulerianStepper._kink_step), without
    # which its RK4 had an O(dt) error there.
    params = wf.preset(name, **changes)
    report = compare_methods(params, t_end=24.0)
    assert_agreement(report, f"{name}, {changes}")
    assert math.isfinite(report["R"]["diff"])


def test_a_fit_over_the_border_tension_refines_from_tau_zero(tmp_path):
    # Points at tau = 0 omit border_tension (their keys stay the paper's); the grid table
    # must still show 0 there, or the refinement would start from NaN.
    from woundflow.fitting import LayerObservations, fit, synthesize

    truth = wf.preset("control-nofiber", r0=400.0, r_out=800.0)
    observations = LayerObservations.from_table(synthesize(truth, [2.0, 4.0], n_layers=3), "synthetic")
    result = fit(
        observations,
        truth,
        {"border_tension": (0.0, 20.0)},
        tmp_path,
        figures=False,
        progress=False,
        n_starts=1,
        max_nfev=5,
        n_cells=24,
    )
    assert list(result.grid["border_tension"]) == [0.0, 20.0]
    # (5 residual evaluations: the refinement stays within a tiny fraction of the 20 mu um step)
    assert result.refined_best["params"]["border_tension"] == pytest.approx(0.0, abs=1e-2)
    assert result.refined_best["error"] <= result.grid_best["error"] + 1e-9


def test_kink_positions_from_nodal_fields_are_the_solvers_kink_to_second_order():
    # analysis.material_points.kink_positions recovers the kink I_k = 1 that kernel.velocity splits
    # at (kernel.kink_roots, from the element midpoints) from a frame's nodal r, f_er, f_eth. Measured
    # (control-fiber, tension-only, tau 600; max over t = 4.5, 6, 10, 14 h): 0.593, 0.155, 0.0397 um
    # on 48, 96, 192 cells (orders 1.94, 1.96).
    from woundflow.analysis.material_points import kink_positions
    from woundflow.solvers.lagrangian import DEFAULTS, LagrangianStepper

    p = wf.preset("control-fiber", fiber_law="tension-only", border_tension=600.0)
    errors = []
    for n in (48, 96, 192):
        stepper = LagrangianStepper(p, dict(DEFAULTS, n_cells=n, tol=1e-8))
        worst = 0.0
        for t in (4.5, 6.0, 10.0, 14.0):
            stepper.advance(t)
            r, _, f_er, f_eth = stepper.frame()
            solver = stepper.fns.kink_roots(stepper.r, stepper.X, stepper.y[:n], stepper.y[n:], p.k_h)[0]
            recovered = kink_positions(stepper.X, r, f_er, f_eth, p.k_h)
            assert np.sum(np.isfinite(solver)) == 1 and np.sum(np.isfinite(recovered)) == 1, (solver, recovered)
            worst = max(worst, abs(np.nanmax(solver) - np.nanmax(recovered)))
        errors.append(worst)
    orders = np.log2(np.array(errors[:-1]) / errors[1:])
    assert np.all(np.abs(orders - 2.0) < 0.3), (errors, orders)


def test_sampling_across_a_kink_is_piecewise():
    # A field whose slope jumps inside an element (at 0.37 of it): one spline across the kink errs by
    # O(h) near it, the piecewise splines (one per side, extrapolated up to the kink) by O(h^4).
    # Measured at points -0.9 ... 0.7 elements from it, 96, 192, 384 cells: spline 0.0554, 0.0277,
    # 0.0138 (order 1); piecewise 5.5e-6, 3.6e-7, 2.3e-8 (orders 3.9, 4.0).
    from woundflow.analysis.material_points import sample_at_material_points

    across, piecewise = [], []
    for n in (96, 192, 384):
        X = np.linspace(850.0, 1700.0, n + 1)
        h = X[1] - X[0]
        kink = X[n // 2] + 0.37 * h

        def field(x, kink=kink):
            return np.sin(x / 150.0) + 0.02 * np.maximum(x - kink, 0.0)

        points = kink + np.array([-0.9, -0.4, -0.1, 0.0, 0.2, 0.7]) * h
        values = np.stack([field(X), 2.0 * field(X)])  # two frames, one kink each
        exact = np.stack([field(points), 2.0 * field(points)])
        across.append(np.max(np.abs(sample_at_material_points(X, values, points) - exact)))
        sampled = sample_at_material_points(X, values, points, np.full((2, 1), kink))
        piecewise.append(np.max(np.abs(sampled - exact)))
    assert np.all(np.abs(np.log2(np.array(across[:-1]) / across[1:]) - 1.0) < 0.2), across
    assert np.all(np.log2(np.array(piecewise[:-1]) / piecewise[1:]) > 3.5), piecewise
    assert piecewise[0] < 1e-3 * across[0], (piecewise, across)
    X = np.linspace(850.0, 1700.0, 97)
    unchanged = sample_at_material_points(X, np.ones((2, 97)), X[3:6], np.full((2, 1), np.nan))
    assert np.array_equal(unchanged, np.ones((2, 3)))


def test_the_one_spline_corrected_at_a_kink_samples_it_to_high_order():
    # kink_correction (singularity subtraction): the one spline W @ f plus the correction at the kink,
    # the jumps of the first three derivatives estimated from the two sides' cubics (the compiled loop
    # of analysis.kink_kernel, the interpreted one the same to 1e-14). Measured at points
    # -0.9 ... 1.6 elements from the kink (at 0.37 of an element), 96, 192, 384 cells: a slope and a
    # curvature jump 1.43e-6, 8.2e-8, 1.05e-8 (orders 4.1, 3.0); one spline across it 0.055, 0.028,
    # 0.014 (order 1). In the first element (one node on the left: the slope from continuity) the
    # correction is order 2 (6.2e-4, 1.5e-4, 3.8e-5), the piecewise splines order 1 (they need two nodes
    # a side); two kinks three elements apart (three nodes between): order 3.1 (2.5e-5 at 96 cells).
    from woundflow.analysis.material_points import kink_correction, sample_at_material_points, spline_weights

    def orders(where, curvature):
        across, corrected = [], []
        for n in (96, 192, 384):
            X = np.linspace(850.0, 1700.0, n + 1)
            h = X[1] - X[0]
            kinks = np.array([X[e] + f * h for e, f in where(n)])

            def field(x, kinks=kinks):
                out = np.sin(x / 150.0)
                for j, kink in enumerate(kinks):
                    s = np.maximum(x - kink, 0.0)
                    out = out + (0.02 - 0.05 * j) * s + curvature * (np.cos(x / 90.0) - np.cos(kink / 90.0)) * (s > 0)
                return out

            offsets = np.array([-0.9, -0.4, -0.1, 0.0, 0.2, 0.7, 1.6]) * h
            points = np.clip(np.concatenate([kink + offsets for kink in kinks]), X[0], X[-1])
            values = np.stack([field(X), -3.0 * field(X)])  # two fields of one frame
            exact = np.stack([field(points), -3.0 * field(points)])
            W = spline_weights(X, points)
            across.append(np.max(np.abs(values @ W.T - exact)))
            row = np.full(n, np.nan)
            row[[int(np.searchsorted(X, kink)) - 1 for kink in kinks]] = kinks  # one row of kink_positions
            correction = kink_correction(X, values, points, row, W)
            assert np.allclose(kink_correction(X, values, points, row, W, backend="numpy"), correction, 0.0, 1e-14)
            sampled = values @ W.T + correction
            assert np.allclose(sampled, sample_at_material_points(X, values, points, row[None], method="subtract"))
            corrected.append(np.max(np.abs(sampled - exact)))
        return np.log2(np.array(across[:-1]) / across[1:]), np.log2(np.array(corrected[:-1]) / corrected[1:])

    across, inside = orders(lambda n: [(n // 2, 0.37)], 1.0)
    assert np.all(np.abs(across - 1.0) < 0.2) and np.all(inside > 2.8), (across, inside)
    assert np.all(orders(lambda n: [(n // 2, 0.03)], 0.0)[1] > 3.5)  # a slope jump only, next to a node
    assert np.all(np.abs(orders(lambda n: [(0, 0.4)], 1.0)[1] - 2.0) < 0.2)  # the front element
    assert np.all(orders(lambda n: [(n // 2, 0.37), (n // 2 + 3, 0.6)], 0.0)[1] > 2.8)  # two kinks
    X = np.linspace(850.0, 1700.0, 97)
    assert np.array_equal(kink_correction(X, np.ones((2, 97)), X[3:6], np.full(96, np.nan)), np.zeros((2, 3)))


def test_the_fits_sample_tension_only_layer_velocities_across_the_kink():
    # The fits' objective samples v with the mesh's one spline W and, with tension-only fibers, the
    # correction at each frame's kink (fitting.objective._inward_across_kinks), as analysis.layers does;
    # the piecewise splines (sample_at_material_points(method="piecewise")) sample the same frames to
    # within a tenth of what one spline across the kink misses. Measured (reference, tau 600, data every
    # hour to 18 h): 96 cells: corrected - piecewise max 1.71e-3, L2 1.33e-4 um/h against one spline -
    # piecewise 9.9e-3, 1.13e-3; 192 cells: 3.09e-4, 2.36e-5 against 5.95e-3, 5.02e-4.
    from woundflow.analysis.layers import frame_kinks, layers
    from woundflow.analysis.material_points import layer_model_points, sample_at_material_points, spline_weights
    from woundflow.fitting import LayerObjective, LayerObservations, synthesize
    from woundflow.fitting.objective import simulated_layer_velocities

    p = wf.preset("reference", fiber_law="tension-only", border_tension=600.0)
    times = np.arange(1.0, 18.0 + 1e-9, 1.0)
    points = layer_model_points(p.r0, 10, 50.0)
    for n, worst, mean in ((96, 0.3, 0.2), (192, 0.1, 0.1)):
        fits = simulated_layer_velocities(p, times, n_cells=n, radius=False).inward
        ds = wf.simulate(p, 18.0, output_times=times, n_cells=n)
        X, v = ds["X"].values, ds["v"].transpose("time", "X").values
        table = layers(ds).pivot(index="time", columns="layer", values="velocity").to_numpy()
        assert np.allclose(table, fits, rtol=0.0, atol=1e-10), np.max(np.abs(table - fits))
        piecewise = -sample_at_material_points(X, v, points, frame_kinks(ds, X), method="piecewise")
        one = -(v @ spline_weights(X, points).T)
        assert np.max(np.abs(fits - piecewise)) < worst * np.max(np.abs(one - piecewise)), n
        assert np.sqrt(np.mean((fits - piecewise) ** 2)) < mean * np.sqrt(np.mean((one - piecewise) ** 2)), n
    # the grid error reproduces the synthetic data bitwise, pruned or not
    obs = LayerObservations.from_table(synthesize(p, times, n_cells=96), "synthetic")
    objective = LayerObjective(obs, n_cells=96)
    assert objective(p.model_dump())["error"] == 0.0
    assert objective.bounded_error(p.model_dump(), prune_above=1e-12)["error"] == 0.0
    assert np.array_equal(objective.residuals(p), np.zeros(len(obs)))
    other = p.replace(eta=45.0).model_dump()
    pruned = objective.bounded_error(other, prune_above=0.1)
    assert math.isnan(pruned["error"]) and pruned["error_lower_bound"] <= objective(other)["error"]


@pytest.mark.slow
def test_layer_velocities_are_second_order_at_the_tension_only_kink():
    # analysis.layers samples v piecewise on each side of the kink (kink_positions); one spline across
    # it made the layer maximum of the reference preset order 1.62 (benchmarks/studies/kink_space_orders.py,
    # 2.05 now). Measured here (reference, tau 600, frames every 0.25 h to 18 h, against 1536 cells, 96,
    # 192, 384 cells): max 0.0207, 0.00653, 0.00123 um/h (orders 1.66, 2.41), L2 0.00307, 8.73e-4,
    # 1.84e-4 um/h (1.81, 2.25); the place of the largest errors moves with the kink, so the orders are
    # taken over both refinements: 2.04 (max), 2.03 (L2).
    from woundflow.analysis.layers import layers

    p = wf.preset("reference", fiber_law="tension-only", border_tension=600.0)

    def layer_velocities(n, tol):
        ds = wf.simulate(p, 18.0, n_cells=n, tol=tol, dt_output=0.25)
        return layers(ds).sort_values(["layer", "time"])["velocity"].to_numpy()

    reference = layer_velocities(1536, 1e-10)
    differences = [layer_velocities(n, 1e-9) - reference for n in (96, 192, 384)]
    largest = [np.max(np.abs(d)) for d in differences]
    l2 = [np.sqrt(np.mean(d**2)) for d in differences]
    assert 0.5 * math.log2(largest[0] / largest[2]) > 1.85, largest
    assert 0.5 * math.log2(l2[0] / l2[2]) > 1.85, l2
