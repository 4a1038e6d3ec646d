"""Fitting: simulated layers, the paper's error, synthetic data recovery, closure policy, CLI."""

from __future__ import annotations

import json
import math

import numpy as np
import pandas as pd
import pytest

import woundflow as wf
from woundflow.cli import main
from woundflow.errors import DataFileError, ParameterError
from woundflow.fitting import (
    LayerObjective,
    LayerObservations,
    fit,
    information_criteria,
    paper_grid,
    simulated_layer_velocities,
    synthesize,
)
from woundflow.sweeps import params_dict, parse_axes

TIMES = np.arange(0.0, 24.0 + 1e-9, 2.0)


@pytest.fixture(scope="module")
def truth_data():
    return synthesize(wf.preset("control-fiber"), TIMES)


def test_layer_velocities_match_the_dataset_layers_of_the_figures_issue():
    params = wf.preset("treated-fiber")
    sim = simulated_layer_velocities(params, TIMES)
    ds = wf.simulate(params, t_end=float(TIMES[-1]), output_times=TIMES)
    table = wf.layers(ds)
    expected = table.pivot(index="time", columns="layer", values="velocity").to_numpy()
    np.testing.assert_allclose(sim.inward, expected, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(sim.radius, table.pivot(index="time", columns="layer", values="radius"), rtol=1e-12)
    np.testing.assert_array_equal(sim.layer_X, wf.layer_model_points(params.r0))
    assert np.all(sim.inward > 0) and np.all(np.argmax(sim.inward, axis=1) == 0)  # inward, fastest at the front


def test_layer_velocities_converge_under_refinement():
    params = wf.preset("control-fiber")
    coarse = simulated_layer_velocities(params, TIMES, n_cells=48)
    fine = simulated_layer_velocities(params, TIMES, n_cells=192, tol=1e-8)
    assert np.max(np.abs(coarse.inward - fine.inward)) < 0.05 * np.max(np.abs(fine.inward))


def test_zero_noise_grid_containing_the_truth_recovers_it_exactly(truth_data, tmp_path):
    obs = LayerObservations.from_table(truth_data)
    axes = parse_axes(["beta=0.02:0.04:0.005", "eta=40,50,60", "gamma=0.014:0.018:0.002"])
    result = fit(
        obs,
        wf.preset("reference", zeta=0.015, k_h=0.6),
        axes,
        tmp_path,
        workers=2,
        progress=False,
        n_starts=2,
        exhaustive=True,
    )
    truth = params_dict(wf.preset("control-fiber"))
    assert result.grid_best["error"] == 0.0 and result.grid_best["params"] == truth
    assert result.refined_best["error"] == 0.0 and result.refined_best["params"] == truth
    saved = json.loads((tmp_path / "fit.json").read_text())
    assert saved["grid_best"] == result.grid_best and saved["refined_best"] == result.refined_best
    grid = pd.read_csv(tmp_path / "grid.csv")
    assert len(grid) == 5 * 3 * 3 and (grid["error"] > 0).sum() == len(grid) - 1
    assert (tmp_path / "fit.png").stat().st_size > 0 and (tmp_path / "landscape.png").stat().st_size > 0


def test_noisy_fit_refines_to_within_a_quarter_grid_step_of_an_off_grid_truth(tmp_path):
    """Noise SD 1 um/h on 130 velocities; truth between grid nodes. Refinement lands within
    0.25 grid steps of the truth in every parameter, below the grid's best error and at or
    below the error of the truth itself (it finds the least-squares optimum)."""
    truth = wf.preset("control-fiber", beta=0.032, gamma=0.017, eta=47.0)
    obs = LayerObservations.from_table(synthesize(truth, TIMES, noise=1.0, seed=1))
    axes = parse_axes(["beta=0.02:0.04:0.005", "gamma=0.012:0.022:0.002", "eta=30:70:10"])
    result = fit(obs, wf.preset("control-fiber"), axes, tmp_path, workers=1, progress=False, figures=False, n_starts=2)
    refined, grid = result.refined_best, result.grid_best
    for name, step in (("beta", 0.005), ("gamma", 0.002), ("eta", 10.0)):
        assert abs(refined["params"][name] - getattr(truth, name)) < 0.25 * step, name
    error_at_truth = LayerObjective(obs)(params_dict(truth))["error"]
    assert refined["error"] < grid["error"] and refined["error"] <= error_at_truth * (1 + 1e-9)


def test_synthetic_noise_is_seeded_gaussian(truth_data):
    noisy = synthesize(wf.preset("control-fiber"), TIMES, noise=2.0, seed=7)
    again = synthesize(wf.preset("control-fiber"), TIMES, noise=2.0, seed=7)
    pd.testing.assert_frame_equal(noisy, again)
    difference = (noisy["velocity"] - truth_data["velocity"]).to_numpy()
    np.testing.assert_allclose(difference, np.random.default_rng(7).normal(0.0, 2.0, len(noisy)), rtol=0, atol=1e-12)
    with pytest.raises(ParameterError, match="noise"):
        synthesize(wf.preset("control-fiber"), TIMES, noise=-1.0)


def test_simulation_closing_before_the_last_data_time(tmp_path):
    """Policy 'zero': data after the simulated closure count against a simulated velocity 0."""
    data = synthesize(wf.preset("treated-fiber"), np.arange(0.0, 40.0 + 1e-9, 4.0), n_layers=4)
    obs = LayerObservations.from_table(data)
    fast = wf.preset("treated-fiber", gamma=0.04)  # closes well before 40 h
    sim = simulated_layer_velocities(fast, obs.times, 4)
    assert sim.closure_time < 36.0
    after = obs.times > sim.closure_time
    assert np.isnan(sim.inward[after]).all() and np.isfinite(sim.inward[~after]).all()
    simulated = sim.inward[np.searchsorted(obs.times, obs.time), obs.layer - 1]
    by_hand = math.sqrt(np.sum(np.where(np.isnan(simulated), obs.velocity, obs.velocity - simulated) ** 2))
    outcome = LayerObjective(obs)(params_dict(fast))
    assert outcome["error"] == pytest.approx(by_hand, rel=1e-12)
    assert outcome["n_after_closure"] == 4 * after.sum()
    assert LayerObjective(obs, after_closure="reject")(params_dict(fast))["error"] == math.inf
    with pytest.raises(ParameterError, match="after_closure"):
        LayerObjective(obs, after_closure="drop")


def test_information_criteria_formula():
    ic = information_criteria(error=3.0, n_observations=100, n_free=5)
    assert ic["aic"] == pytest.approx(100 * math.log(9.0 / 100) + 10)
    assert ic["bic"] == pytest.approx(100 * math.log(9.0 / 100) + 5 * math.log(100))


def test_paper_grids_have_the_papers_sizes():
    sizes = {
        name: math.prod(len(v) for v in paper_grid(name)[1].values())
        for name in ("paper-fiber-control", "paper-fiber-treated", "paper-nofiber-control", "paper-nofiber-treated")
    }
    assert sizes == {
        "paper-fiber-control": 42_350,
        "paper-fiber-treated": 30_250,
        "paper-nofiber-control": 275,
        "paper-nofiber-treated": 385,
    }
    assert paper_grid("paper-nofiber-control")[0]["eta"] == 0.0
    with pytest.raises(ParameterError, match="unknown grid"):
        paper_grid("paper")


def test_observations_validation(truth_data, tmp_path):
    two = pd.concat([truth_data.assign(condition="a"), truth_data.assign(condition="b")])
    with pytest.raises(DataFileError, match="several conditions"):
        LayerObservations.from_table(two, "x.csv")
    assert len(LayerObservations.from_table(two, "x.csv", condition="b")) == len(truth_data)
    bad = tmp_path / "bad.csv"
    truth_data.drop(columns="velocity").to_csv(bad, index=False)
    assert main(["fit", str(bad), "--param", "beta=0,0.01", "--out", str(tmp_path / "o")]) == 2


def test_cli_synth_fit_and_model_comparison(tmp_path, capsys):
    data = tmp_path / "data.csv"
    assert main(["synth", "--preset", "control-fiber", "--times", "0:24:3", "--out", str(data)]) == 0
    table = pd.read_csv(data)
    assert set(table["layer"]) == set(range(1, 11)) and set(table["time"]) == set(np.arange(0, 25, 3.0))
    out = tmp_path / "cmp"
    args = [
        "fit",
        str(data),
        "--grid",
        "paper-fiber-control",
        "--grid",
        "paper-nofiber-control",
        "--param",
        "beta=0.025,0.03",
        "--param",
        "zeta=0.01,0.015",
        "--param",
        "eta=50",
        "--param",
        "k_h=0.6",
        "--param",
        "gamma=0.016,0.024",
        "--starts",
        "1",
        "--workers",
        "2",
        "--no-figures",
        "--no-progress",
        "--out",
        str(out),
    ]
    assert main(args) == 0
    comparison = pd.read_csv(out / "comparison.csv").set_index("model")
    fiber, nofiber = comparison.loc["paper-fiber-control"], comparison.loc["paper-nofiber-control"]
    assert fiber["error"] == 0.0 and fiber["eta"] == 50.0 and nofiber["eta"] == 0.0  # eta stays fixed
    assert nofiber["error"] > 1.0 and fiber["delta_aic"] == 0.0 and nofiber["delta_aic"] > 0
    assert fiber["n_free"] == 3 and nofiber["n_free"] == 3
    overall = json.loads((out / "fit.json").read_text())
    assert overall["best_model"] == "paper-fiber-control" and overall["refined_best"]["error"] == 0.0
    for model in comparison.index:
        summary = json.loads((out / model / "fit.json").read_text())
        assert summary["refined_best"]["error"] <= summary["grid_best"]["error"]
        assert len(pd.read_csv(out / model / "grid.csv")) == 8


def test_paper_nofiber_grid_recovers_the_papers_control_values(tmp_path, capsys):
    """The whole `paper-nofiber-control` grid (275 points) on noise-free data of the
    paper's no-fiber control fit (table tab:no-fiber-reinforcement) finds it exactly."""
    data = tmp_path / "control.csv"
    assert main(["synth", "--preset", "control-nofiber", "--times", "0:24:2", "--out", str(data)]) == 0
    out = tmp_path / "fit"
    assert (
        main(
            [
                "fit",
                str(data),
                "--grid",
                "paper-nofiber-control",
                "--starts",
                "1",
                "--no-figures",
                "--no-progress",
                "--out",
                str(out),
            ]
        )
        == 0
    )
    summary = json.loads((out / "fit.json").read_text())
    assert summary["grid_best"]["error"] == 0.0 and summary["n_grid_points"] == 275
    assert summary["grid_best"]["params"] == params_dict(wf.preset("control-nofiber"))


@pytest.mark.slow
def test_paper_fiber_grid_recovers_the_papers_control_values(tmp_path):
    """The full 42,350-point `paper-fiber-control` grid (minutes on 2 cores)."""
    data = tmp_path / "control.csv"
    assert main(["synth", "--preset", "control-fiber", "--times", "0:24:1", "--out", str(data)]) == 0
    out = tmp_path / "fit"
    assert (
        main(["fit", str(data), "--grid", "paper-fiber-control", "--starts", "1", "--no-progress", "--out", str(out)])
        == 0
    )
    summary = json.loads((out / "fit.json").read_text())
    assert summary["grid_best"]["error"] == 0.0 and summary["n_grid_points"] == 42_350
    assert summary["grid_best"]["params"] == params_dict(wf.preset("control-fiber"))


def test_standard_errors_match_the_scatter_of_refits():
    """Gauss-Newton standard errors against a Monte Carlo: 30 noisy data sets (SD 1 um/h)
    of one truth, each refitted by least squares; the empirical SD of the estimates must
    match the reported standard error (30 samples: SD known to about 13 %, so +-40 %)."""
    from scipy.optimize import least_squares

    from woundflow.fitting import parameter_uncertainty

    truth = wf.preset("control-fiber")
    free = ["beta", "gamma", "eta"]
    bounds = {"beta": (0.0, 0.05), "gamma": (0.012, 0.024), "eta": (10.0, 100.0)}
    scale = np.array([bounds[n][1] - bounds[n][0] for n in free])
    x_true = np.array([getattr(truth, n) for n in free])
    estimates, reported = [], []
    for seed in range(30):
        obs = LayerObservations.from_table(synthesize(truth, TIMES, noise=1.0, seed=seed))
        objective = LayerObjective(obs)
        base = params_dict(truth)

        def residual(z, objective=objective, base=base):
            return objective.residuals({**base, **dict(zip(free, z * scale, strict=False))})

        z = least_squares(residual, x_true / scale, diff_step=1e-4, xtol=1e-10, ftol=1e-12).x
        estimates.append(z * scale)
        if seed < 5:
            fitted = {**base, **dict(zip(free, z * scale, strict=False))}
            reported.append(
                [parameter_uncertainty(objective, fitted, free, bounds)["standard_errors"][n] for n in free]
            )
    empirical = np.std(np.array(estimates), axis=0, ddof=1)
    ratio = empirical / np.mean(np.array(reported), axis=0)
    print("empirical SD / reported SE:", dict(zip(free, ratio.round(3), strict=False)))
    assert np.all((ratio > 0.6) & (ratio < 1.6)), dict(zip(free, ratio, strict=False))
    # Unbiased to within the standard error of the mean.
    bias = np.abs(np.mean(np.array(estimates), axis=0) - x_true)
    assert np.all(bias < 3 * empirical / np.sqrt(30)), dict(zip(free, bias, strict=False))


def test_fit_json_reports_uncertainty(tmp_path):
    truth = wf.preset("control-fiber", beta=0.032)
    obs = LayerObservations.from_table(synthesize(truth, TIMES, noise=1.0, seed=3))
    axes = parse_axes(["beta=0.02:0.04:0.005", "gamma=0.014:0.018:0.002"])
    result = fit(obs, wf.preset("control-fiber"), axes, tmp_path, workers=1, progress=False, figures=False, n_starts=1)
    summary = json.loads((tmp_path / "fit.json").read_text())
    se = summary["uncertainty"]["standard_errors"]
    assert set(se) == {"beta", "gamma"} and all(0 < v < 0.01 for v in se.values())
    assert abs(result.refined_best["params"]["beta"] - 0.032) < 4 * se["beta"]
