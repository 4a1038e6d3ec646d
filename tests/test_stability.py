"""Border-mode stability (woundflow.stability): tangents, tension term, relabeling, 2D agreement."""

from __future__ import annotations

import numpy as np
import pytest

import woundflow as wf
from woundflow.stability import _linear, border_modes, mode_response

COARSE = dict(n_cells=60, grading=100.0, dt=0.5)


def test_tangents_are_block_diagonal_and_match_nine_directions():
    """The five paired complex steps equal nine separate directional derivatives (fiber preset, late state)."""
    p = wf.preset("control-fiber")
    base = _linear.sample_base(p, 5.0, 1.0, 12, 4.0, 1e-7)
    tg = _linear.tangents(p, base)
    f0, g0, h0 = _linear.base_tensors(p, base)
    j, e = -1, 0
    f, g = f0[j, e], g0[j, e]
    step = 1e-7
    for k in range(4):
        unit = np.zeros((2, 2))
        unit[k // 2, k % 2] = step
        for which, tangent_p, tangent_r in (("f", tg.c, tg.phi_f), ("g", tg.d, tg.phi_g)):
            fp, gp = (f + unit, g) if which == "f" else (f, g + unit)
            fm, gm = (f - unit, g) if which == "f" else (f, g - unit)
            plus, minus = _linear.piola_and_rate(fp, gp, h0, p), _linear.piola_and_rate(fm, gm, h0, p)
            for got, i in ((tangent_p, 0), (tangent_r, 1)):
                expected = ((plus[i] - minus[i]) / (2 * step)).ravel()
                np.testing.assert_allclose(got[j, e][:, k], expected, rtol=1e-6, atol=1e-6 * np.abs(expected).max())
    sym = np.array([[0.0, 1.0], [1.0, 0.0]]) * step
    plus, minus = _linear.piola_and_rate(f, g, h0 + sym, p), _linear.piola_and_rate(f, g, h0 - sym, p)
    np.testing.assert_allclose(tg.e[j, e], ((plus[0] - minus[0]) / (2 * step)).ravel(), rtol=1e-6, atol=1e-9)


@pytest.mark.parametrize(
    "name, changes",
    [("control-fiber", {}), ("treated-fiber", dict(fiber_law="tension-only")), ("control-nofiber", {})],
)
def test_compiled_tangents_equal_the_complex_step_of_the_constitutive_law(name, changes):
    """The compiled (analytic) tangents equal NumPy's complex step of constitutive.planar_stress_tensor."""
    p = wf.preset(name, **changes)
    base = _linear.sample_base(p, 20.0, 1.0, 30, 100.0, 1e-7)
    compiled, reference = _linear.tangents(p, base), _linear.tangents_reference(p, base)
    if changes:  # both branches of the tension-only law are exercised
        f0, g0, h0 = _linear.base_tensors(p, base)
        stretch = (f0[..., 0, 0] / g0[..., 0, 0]) ** 2 * h0[0, 0] + (f0[..., 1, 1] / g0[..., 1, 1]) ** 2 * h0[1, 1]
        assert (stretch > 1).any() and (stretch < 1).any()
    for key in ("c", "d", "e", "phi_f", "phi_g", "phi_h"):
        want = getattr(reference, key)
        np.testing.assert_allclose(getattr(compiled, key), want, rtol=0, atol=1e-12 * np.abs(want).max())


def test_banded_lu_solves_and_gives_the_determinant():
    """The compiled band LU (partial pivoting) against a dense solve and slogdet, pivoting forced."""
    from woundflow.stability import _loops

    rng = np.random.default_rng(3)
    n, kl = 40, 3
    dense = np.zeros((n, n))
    for k in range(-kl, kl + 1):
        dense += np.diag(rng.normal(size=n - abs(k)), k)
    dense[np.arange(n), np.arange(n)] *= 0.05  # small diagonal: rows are swapped
    ab = np.zeros((3 * kl + 1, n))
    for i in range(n):
        for j in range(max(0, i - kl), min(n, i + kl + 1)):
            ab[2 * kl + i - j, j] = dense[i, j]
    piv = np.zeros(n, np.int64)
    sign, logdet = _loops.band_factor(ab, piv)
    assert (piv != np.arange(n)).any()
    want_sign, want_logdet = np.linalg.slogdet(dense)
    assert sign == want_sign and logdet == pytest.approx(want_logdet, rel=1e-12)
    b = rng.normal(size=n)
    x = b.copy()
    _loops.band_solve(ab, piv, x)
    np.testing.assert_allclose(x, np.linalg.solve(dense, b), rtol=1e-10)


def test_loss_time_does_not_depend_on_the_time_step():
    """The loss time is located within the step on the interpolated base: dt = 1 h and 1/8 h agree."""
    p = wf.preset("control-fiber")
    coarse = border_modes(p, [6], 8.0, fields=False, n_cells=60, grading=100.0, dt=1.0)
    fine = border_modes(p, [6], 8.0, fields=False, n_cells=60, grading=100.0, dt=0.125)
    assert 6.0 < fine.attrs["loss_time"] < 7.5
    assert coarse.attrs["loss_time"] == pytest.approx(fine.attrs["loss_time"], abs=2e-3)
    from woundflow.stability import first_loss

    first = first_loss(p, [4, 6, 8], 8.0, n_cells=60, grading=100.0, dt=1.0)
    assert first.mode == 6 and first.time == pytest.approx(coarse.attrs["loss_time"], abs=1e-9)
    assert np.isnan(first.closure_time)  # not closed by 8 h


def test_a_loss_is_seen_where_eigenvalues_cross_in_pairs():
    """Past n = 2's first crossing (reference, 100 cells) a second eigenvalue crosses within the step:
    det K_2 has its t = 0 sign again at 14 h, but the count of negative eigenvalues has not."""
    p = wf.preset("reference")
    base, sol = mode_response(p, np.array([2]), 15.0, n_cells=100, grading=300.0, dt=0.5)
    row = int(np.flatnonzero(np.isclose(base.time, 14.0))[0])
    assert sol.det_sign[row, 0] == 1.0 and sol.negative[row, 0] == 2
    assert 13.5 < sol.loss_time[0] < 14.0
    fine = mode_response(p, np.array([2]), 15.0, n_cells=100, grading=300.0, dt=0.125)[1]
    assert sol.loss_time[0] == pytest.approx(fine.loss_time[0], abs=1e-3)


def test_base_steps_over_the_tension_only_kink_within_its_tolerance():
    """The mode base does not end steps at kink crossings (kink_events=False): same state, no events."""
    from woundflow.solvers import base, kernel, lagrangian

    p = wf.preset("treated-fiber", fiber_law="tension-only", border_tension=450.0)
    over, located = (_linear.sample_base(p, 6.0, 0.5, 60, 100.0, 1e-6, kink_events=k) for k in (False, True))
    excess = np.array(
        [
            kernel.kink_excess(r, np.concatenate((a, b)), over.X, p.k_h)
            for r, a, b in zip(over.r, over.a, over.b, strict=True)
        ]
    )
    assert np.any(np.diff(np.sign(excess), axis=0) != 0)  # elements cross the kink within the window
    np.testing.assert_allclose(over.r, located.r, rtol=1e-6)  # measured 6.5e-8
    np.testing.assert_allclose(np.stack((over.a, over.b)), np.stack((located.a, located.b)), atol=5e-6)  # 6.5e-7
    stepper = lagrangian.LagrangianStepper(
        p, base.check_options(base.get_method("lagrangian"), dict(kink_events=False))
    )
    stepper.advance(6.0)
    assert stepper.scalars[kernel.N_KINK_EVENTS] == 0 and stepper.t == pytest.approx(6.0)


def test_tension_term_is_the_second_variation_of_the_border_length():
    """tau d2L[dx, dx] / pi = tau (n U + V)^2 / R for x = (R + U cos) e_R + V sin e_Theta (eq. S4)."""
    R, n, U, V = 300.0, 5, 0.7, -0.4
    theta = np.linspace(0.0, 2 * np.pi, 20001)[:-1]

    def length(eps):
        rho, s = R + eps * U * np.cos(n * theta), eps * V * np.sin(n * theta)
        x = rho * np.cos(theta) - s * np.sin(theta)
        y = rho * np.sin(theta) + s * np.cos(theta)
        return np.sum(np.hypot(np.roll(x, -1) - x, np.roll(y, -1) - y))

    h = 1e-2
    second = (length(h) - 2 * length(0.0) + length(-h)) / h**2
    assert second / np.pi == pytest.approx((n * U + V) ** 2 / R, rel=1e-4)


def test_border_does_not_depend_on_how_the_shape_perturbation_is_extended():
    """Two maps of the annulus onto the perturbed domain (relabelings) give the same border (eq. S5)."""
    p = wf.preset("control-fiber", fiber_law="tension-only", border_tension=50.0)
    modes = np.array([2, 6])
    linear = mode_response(p, modes, 8.0, **COARSE)[1]
    curved = mode_response(p, modes, 8.0, extension=lambda X: p.r0 * ((p.r_out - X) / (p.r_out - p.r0)) ** 3, **COARSE)[
        1
    ]
    border_l, border_c = linear.u[:, :, 0], curved.u[:, :, 0]
    assert np.max(np.abs(border_c - border_l) / np.abs(border_l)) < 0.02
    assert not np.allclose(linear.u[:, :, 40], curved.u[:, :, 40], rtol=0.05)  # the interior does differ


def test_border_modes_dataset_and_the_short_wave_limit():
    """Dataset shape/attrs; short modes lose stability at the half-plane (complementing) condition's time."""
    p = wf.preset("control-nofiber")
    ds = border_modes(p, [2, 48], t_end=16.0, fields=False, dt=0.5)
    assert ds.relative_growth.dims == ("time", "mode")
    np.testing.assert_allclose(ds.relative_growth.isel(time=0), 1.0)
    assert ds.attrs["threshold_time"] == 0.0  # A_n / R grows from the start (the closing hole's kinematics)
    radial = wf.simulate(p, 14.0, dt_output=0.25)
    assert ds.loss_time.sel(mode=48) == pytest.approx(radial.attrs["border_instability_time"], abs=0.1)
    assert ds.loss_time.sel(mode=2) > ds.loss_time.sel(mode=48) + 2.0  # long waves later (finite size)
    assert ds.attrs["loss_mode"] == 48


@pytest.mark.filterwarnings("ignore")
def test_growth_agrees_with_a_2d_run_of_a_fourier_gap():
    """Relative amplitude of mode 3 of fourier:n=3,eps=0.005 (coarse 2D, 2 h) vs the linear prediction."""
    p = wf.preset("control-nofiber")
    ds2 = wf.simulate2d(p, "fourier:n=3,eps=0.005", t_end=2.0, resolution=80.0, dt_output=1.0)
    amp = ds2.border_mode_amplitude.sel(mode=3).values
    growth_2d = amp / amp[0]
    lin = border_modes(p, [3], t_end=2.0, fields=False).relative_growth.sel(mode=3)
    growth_lin = lin.interp(time=ds2.time.values).values
    assert growth_2d[-1] > 1.15  # the mode clearly grows
    np.testing.assert_allclose(growth_2d[1:] - 1.0, growth_lin[1:] - 1.0, rtol=0.05)


def test_critical_tension_separates_loss_from_no_loss():
    """Just above tau*_2 mode 2 keeps its stiffness to closure; just below it loses it."""
    from woundflow.stability import critical_tension

    p = wf.preset("control-nofiber")
    crit = critical_tension(p, [2], t_end=60.0, rtol=0.02, **COARSE)
    lo, hi = crit.attrs["critical_tension_bracket"]
    assert 0 < lo < hi <= 1.03 * lo
    assert crit.attrs["critical_mode"] == 2
    assert crit.attrs["critical_line_force_N"] == pytest.approx(crit.attrs["critical_tension"] * 1e-3 * 5e-6)
    above = border_modes(p.replace(border_tension=hi * 1.01), [2], 60.0, fields=False, **COARSE)
    below = border_modes(p.replace(border_tension=lo * 0.97), [2], 60.0, fields=False, **COARSE)
    assert np.isnan(above.loss_time.sel(mode=2)) and np.isfinite(below.loss_time.sel(mode=2))


def test_predict_shape_scales_the_initial_modes_by_their_growth():
    """A fourier gap's modes are recovered, scaled by relative_growth, and its circularity follows."""
    from woundflow.stability import predict_shape, shape_modes

    radius, modes = shape_modes("fourier:n=3,eps=0.02")
    assert radius == pytest.approx(850.0, rel=1e-3) and modes[3][0] == pytest.approx(0.02, rel=1e-4)
    assert max(eps for n, (eps, _) in modes.items() if n != 3) < 1e-6
    p = wf.preset("control-nofiber", border_tension=100.0)
    pred = predict_shape(p, "fourier:n=3,eps=0.02", t=[0.0, 4.0], n_max=4, **COARSE)
    growth = border_modes(p.replace(r0=radius), [2, 3, 4], 4.0, fields=False, **COARSE).relative_growth
    assert pred.mode_amplitude.sel(mode=3).values[-1] == pytest.approx(
        modes[3][0] * float(growth.sel(mode=3)[-1]), rel=1e-9
    )
    # circularity of r = R (1 + eps cos 3 theta): 1 - (n^2 - 1) eps^2 / 2 to second order
    assert pred.circularity.values[0] == pytest.approx(1 - 4 * 0.02**2, abs=2e-5)
    assert pred.circularity.values[1] < pred.circularity.values[0]


def test_cli_stability_preset_border_and_map(tmp_path):
    from typer.testing import CliRunner

    from woundflow.cli import app
    from woundflow.experiments.border import write_mask_stack

    runner = CliRunner()
    result = runner.invoke(
        app, ["stability", "-p", "control-nofiber", "--modes", "2:3", "--t-end", "3", "-o", str(tmp_path / "a")]
    )
    assert result.exit_code == 0, result.output
    assert "first loss: none before closure" in result.output
    table = __import__("pandas").read_csv(tmp_path / "a" / "modes.csv")
    assert list(table["mode"]) == [2, 3] and (tmp_path / "a" / "border_modes.png").exists()
    yy, xx = np.mgrid[0:400, 0:400]
    mask = ((xx - 200) / 150.0) ** 2 + ((yy - 200) / 120.0) ** 2 < 1  # an ellipse, 4 um pixels
    path = write_mask_stack(np.stack([mask, mask]), tmp_path / "masks.tif")
    result = runner.invoke(
        app,
        [
            "stability",
            "-p",
            "control-nofiber",
            "--border",
            str(path),
            "--pixel-size",
            "4",
            "--t-end",
            "2",
            "-o",
            str(tmp_path / "b"),
        ],
    )
    assert result.exit_code == 0, result.output
    assert "2: 0.1" in result.output  # the ellipse's mode 2, (a - b) / (a + b) = 0.11
    result = runner.invoke(
        app,
        [
            "stability",
            "--map",
            "-p",
            "control-nofiber",
            "--x",
            "beta=0.01,0.02",
            "--mode",
            "3",
            "--t-end",
            "3",
            "--workers",
            "1",
            "--no-progress",
            "-o",
            str(tmp_path / "c"),
        ],
    )
    assert result.exit_code == 0, result.output
    ds = __import__("xarray").open_dataset(tmp_path / "c" / "stability_map.nc")
    assert ds.max_relative_growth.shape == (2,) and np.all(ds.max_relative_growth > 1)


@pytest.mark.slow
def test_cli_critical_tension_map(tmp_path):
    """``--map --critical``: tau* over a slice on the sweep engine (control-nofiber: 510 mu um, n = 2)."""
    import xarray as xr
    from typer.testing import CliRunner

    from woundflow.cli import app

    args = ["stability", "--map", "--critical", "-p", "control-nofiber", "--x", "eta=0,20", "--modes", "2:3"]
    result = CliRunner().invoke(app, [*args, "--workers", "1", "--no-progress", "-o", str(tmp_path)])
    assert result.exit_code == 0, result.output
    tau = xr.open_dataset(tmp_path / "stability_map.nc")
    assert np.all(tau.critical_mode == 2) and 400 < float(tau.critical_tension[0]) < 600
    assert float(tau.critical_tension[1]) != float(tau.critical_tension[0])


def test_runaway_rate_lets_a_large_regular_mode_pass_and_still_stops_a_fast_small_one():
    """The 2D border-mode test with ``runaway_rate``: a mode fast only because it is large is no breakdown.

    A border r = R (1 + a cos 2 theta) moving inward at s + w cos 2 theta (R = 850, s = 10, w = 6 um/h): the
    mode's speed is above half the mean speed (the default test fires); its rate w / (a R) against the mean
    rate s / R is about 6 at a = 0.1 (passes runaway_rate = 10, fires at 5) and 120 at a = 0.005 (fires at 10).
    """
    from woundflow.errors import ParameterError, SolverError
    from woundflow.geometry import FourierCircle, OuterCircle, mesh_domain
    from woundflow.solvers import fem2d, twod

    p = wf.preset("control-nofiber")
    for a, fires in ((0.1, {0.0: True, 5.0: True, 10.0: False, np.inf: False}), (0.005, {10.0: True})):
        gap = FourierCircle(850.0, {2: (a, 0.0)})
        mesh = mesh_domain(gap.boundary(60), OuterCircle(1700).boundary(400), 60, 400)
        problem = fem2d.build_problem(p, mesh, order=1)
        g = np.broadcast_to(np.eye(2), (problem.n_qp, 2, 2)).copy()
        state = fem2d.State(3.0, problem.points.copy(), g, np.zeros_like(g), np.zeros_like(g))
        theta = np.arctan2(problem.points[:, 1], problem.points[:, 0])
        unit = problem.points / np.linalg.norm(problem.points, axis=1)[:, None]
        state.v = -(10.0 + 6.0 * np.cos(2 * theta))[:, None] * unit
        radius, amplitude = twod.border_radius_modes(problem, state, 8)
        # arc-length weights: the mean radius is R (1 + a^2 / 2) to second order
        assert radius == pytest.approx(850.0 * (1 + a * a / 2), rel=1e-3)
        assert amplitude[1] == pytest.approx(a * 850.0, rel=2e-2)
        assert np.all(amplitude[[0, 2]] < 1e-2 * amplitude[1])
        for rate, fire in fires.items():
            if fire:
                with pytest.raises(SolverError, match=r"border lost stability at t = 3 h.*mode n = 2 "):
                    twod._check_state(problem, state, False, np.zeros(8), 0.0, rate)
            else:
                mean = twod._check_state(problem, state, False, np.zeros(8), 0.0, rate)
                assert mean == pytest.approx(10.0 + 3.0 * a, rel=0.02)  # arc-length weighted mean speed
    for bad in (-1.0, float("nan"), "10", True):
        with pytest.raises(ParameterError, match="runaway_rate"):
            twod.check_options({"runaway_rate": bad})


@pytest.mark.slow
def test_runaway_rate_still_stops_the_2d_run_where_mode_2_becomes_singular():
    """control-nofiber, tension-only, tau = 305 < tau* (K_2 singular at 17.0 h, the mode analysis): with
    runaway_rate = 10 the polar-mesh run of a seeded n = 2 gap still stops naming mode 2 (measured 16.45 h)."""
    from woundflow.errors import SolverError

    p = wf.preset("control-nofiber", fiber_law="tension-only", border_tension=305.0)
    with pytest.raises(SolverError, match=r"border lost stability at t = 16\.[3-9]\d* h.*mode n = 2 "):
        wf.simulate2d(p, "fourier:n=2,eps=0.001", t_end=19.0, resolution=60, dt_output=0.25, runaway_rate=10.0)
