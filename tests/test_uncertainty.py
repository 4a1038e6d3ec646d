"""Likelihood, profile likelihoods and their intervals (issue 12)."""

from __future__ import annotations

import json
import math

import numpy as np
import pandas as pd
import pytest

import woundflow as wf
from woundflow.cli import main
from woundflow.errors import DataFileError, ParameterError
from woundflow.fitting import LayerObjective, LayerObservations, synthesize
from woundflow.fitting.likelihood import GaussianLikelihood, maximize_likelihood
from woundflow.fitting.uncertainty import local_standard_errors, lr_threshold, profile_interval, profile_likelihood
from woundflow.sweeps import params_dict

TIMES = np.arange(2.0, 24.0 + 1e-9, 2.0)


@pytest.fixture(scope="module")
def noisy():
    table = synthesize(wf.preset("control-fiber"), TIMES, noise=1.0, seed=4, n_layers=5)
    return table.assign(velocity_sem=1.0 + 0.5 * (table["layer"] % 2))  # known, unequal standard errors


def test_negative_log_likelihood_of_each_noise_model_by_hand(noisy):
    obs = LayerObservations.from_table(noisy)
    objective = LayerObjective(obs)
    params = params_dict(wf.preset("control-fiber", beta=0.031))
    res = objective.residuals(params)
    n, sem = res.size, noisy["velocity_sem"].to_numpy()
    by_hand = {
        "sem": 0.5 * np.sum((res / sem) ** 2) + np.sum(np.log(sem)) + 0.5 * n * math.log(2 * math.pi),
        "none": 0.5 * n * (math.log(np.sum(res**2) / n) + 1 + math.log(2 * math.pi)),
    }
    assert GaussianLikelihood(objective).mode == "sem"  # auto: the column is there
    for weights, expected in by_hand.items():
        assert GaussianLikelihood(objective, weights).nll(params) == pytest.approx(expected, rel=1e-12)
    fixed = GaussianLikelihood(objective, sigma=2.0)
    assert fixed.nll(params) == pytest.approx(
        0.5 * np.sum((res / 2) ** 2) + n * math.log(2.0) + 0.5 * n * math.log(2 * math.pi), rel=1e-12
    )
    # With the profiled level, the nll is minimal over sigma: the fixed-sigma nll at sigma_hat equals it.
    sigma_hat = math.sqrt(np.mean(res**2))
    assert GaussianLikelihood(objective, sigma=sigma_hat).nll(params) == pytest.approx(by_hand["none"], rel=1e-12)
    stats = GaussianLikelihood(objective, "none").statistics(params, n_free=0)
    assert stats["error"] == pytest.approx(math.sqrt(np.sum(res**2)), rel=1e-12)
    assert stats["chi2_per_dof"] == pytest.approx(1.0, rel=1e-12)  # sum(res^2) / (n sigma_hat^2), rounding


def test_standard_error_column_is_checked(noisy):
    with pytest.raises(DataFileError, match="velocity_sem"):
        LayerObservations.from_table(noisy.assign(velocity_sem=0.0), "x.csv")
    plain = LayerObservations.from_table(noisy.drop(columns="velocity_sem"))
    assert plain.sem is None and GaussianLikelihood(LayerObjective(plain)).mode == "none"
    with pytest.raises(ParameterError, match="velocity_sem"):
        GaussianLikelihood(LayerObjective(plain), "sem")
    with pytest.raises(ParameterError, match="sigma"):
        GaussianLikelihood(LayerObjective(plain), sigma=-1.0)
    assert LayerObservations.from_table(noisy.rename(columns={"velocity_sem": "sem"})).sem is not None


def test_profile_interval_of_a_quadratic_profile_is_the_wald_interval():
    """2 (nll - min) = ((x - 1) / 0.1)^2: the 95 % interval is 1 -+ 0.1 sqrt(3.841) exactly
    (the signed-root interpolation is exact for a quadratic); a profile that stays below the
    threshold up to the upper bound is open there and flags the parameter."""
    x = np.linspace(0.6, 1.5, 10)  # includes the minimum at 1
    interval = profile_interval(x, 0.5 * ((x - 1) / 0.1) ** 2, (0.0, 2.0))
    half = 0.1 * math.sqrt(lr_threshold(0.95))
    assert interval["lower"] == pytest.approx(1 - half, abs=1e-12) and interval["upper"] == pytest.approx(1 + half)
    assert interval["identifiable"] and lr_threshold(0.95) == pytest.approx(3.841459, rel=1e-6)
    flat = profile_interval(x, 0.5 * np.minimum((x - 1) / 0.1, 0.5) ** 2, (0.6, 1.5))
    assert flat["upper"] == 1.5 and flat["upper_open"] and not flat["identifiable"] and not flat["lower_open"]


def test_profiles_flag_a_parameter_without_effect_and_match_the_curvature(tmp_path):
    """Without fibers (eta = 0) k_h has no effect: its profile is flat to both bounds. gamma
    and beta are identified; their profile intervals agree with +-sqrt(3.84) local standard
    errors to 10 % (the model is close to linear in them over +-2 SE)."""
    truth = wf.preset("control-nofiber")
    obs = LayerObservations.from_table(synthesize(truth, TIMES, noise=0.5, seed=1, n_layers=5))
    likelihood = GaussianLikelihood(LayerObjective(obs))
    free, bounds = ["beta", "gamma", "k_h"], {"beta": (0.0, 0.05), "gamma": (0.01, 0.04), "k_h": (0.3, 0.7)}
    best = maximize_likelihood(likelihood, params_dict(truth), free, bounds)
    result = profile_likelihood(likelihood, best.params, free, bounds, workers=1)
    k_h = result.intervals["k_h"]
    assert not k_h["identifiable"] and k_h["lower_open"] and k_h["upper_open"]
    assert (k_h["lower"], k_h["upper"]) == (0.3, 0.7)
    se = dict(zip(free, local_standard_errors(likelihood, best.params, free, bounds), strict=True))
    for name in ("beta", "gamma"):
        interval = result.intervals[name]
        assert interval["identifiable"]
        width = interval["upper"] - interval["lower"]
        assert width == pytest.approx(2 * math.sqrt(result.threshold) * se[name], rel=0.1), name
        assert interval["lower"] < getattr(truth, name) < interval["upper"], name
    table = result.table
    assert set(table["parameter"]) == set(free) and (table["delta"] >= -1e-9).all()


def test_cli_fit_profile_writes_intervals_profiles_and_a_figure(tmp_path):
    data = tmp_path / "data.csv"
    table = synthesize(wf.preset("control-nofiber"), TIMES, noise=0.5, seed=2, n_layers=4)
    table.assign(velocity_sem=0.5).to_csv(data, index=False)
    out = tmp_path / "fit"
    assert (
        main(
            [
                "fit",
                str(data),
                "--base",
                "control-nofiber",
                "--param",
                "beta=0.01,0.02",
                "--param",
                "gamma=0.02,0.028",
                "--profile",
                "--starts",
                "1",
                "--workers",
                "1",
                "--no-progress",
                "--out",
                str(out),
            ]
        )
        == 0
    )
    summary = json.loads((out / "fit.json").read_text())
    assert summary["likelihood"]["weights"] == "sem" and 0.6 < summary["likelihood"]["chi2_per_dof"] < 1.5
    assert set(summary["intervals"]) == {"beta", "gamma"}
    assert all(v["identifiable"] and v["level"] == 0.95 for v in summary["intervals"].values())
    profiles = pd.read_csv(out / "profiles.csv")
    assert list(profiles.columns[:4]) == ["parameter", "value", "nll", "delta"]
    assert (out / "profiles.png").stat().st_size > 0
    assert main(["fit", str(data), "--param", "beta=0.01,0.02", "--weights", "bogus", "--out", str(out)]) == 2


def test_python_api_fits_r_out_and_writes_nothing_unless_asked(tmp_path, monkeypatch):
    """wf.fit frees any Params field: r_out (closure depends strongly on it) is recovered
    together with gamma, its 95 % interval contains the truth, and no file is written."""
    truth = wf.preset("treated-fiber", r_out=2550.0)
    table = synthesize(truth, TIMES, noise=0.5, seed=3, n_layers=5)
    monkeypatch.chdir(tmp_path)
    result = wf.fit(
        table,
        {"r_out": (1500.0, 5000.0), "gamma": (0.015, 0.035)},
        base="treated-fiber",
        start={"r_out": 2000.0},
        profile=True,
    )
    assert list(tmp_path.iterdir()) == []
    for name in ("r_out", "gamma"):
        interval = result.intervals[name]
        assert interval["identifiable"] and interval["lower"] < getattr(truth, name) < interval["upper"], name
    table = result.table().set_index("parameter")
    assert table.loc["r_out", "se"] > 0 and abs(result.correlation.loc["r_out", "gamma"]) <= 1
    assert result.statistics["weights"] == "none"
    assert result.simulate().inward.shape == (result.observations.times.size, 5)
    paths = result.save(tmp_path / "saved", figures=False)
    assert json.loads(paths["fit"].read_text())["intervals"]["r_out"]["level"] == 0.95


def test_sobol_indices_of_a_parameter_without_effect_vanish(tmp_path):
    """Without fibers k_h changes nothing: its first-order and total Sobol indices are 0
    exactly (the estimators difference runs that differ only in k_h); gamma then explains
    all of the closure-time variance: ST = 1 up to the estimator's sampling error (a ratio
    of two variance estimates from 16 base samples: SD about sqrt(2/16) = 0.35 at worst;
    0.91 here), so only ST > 0.6 is asserted."""
    from woundflow.sensitivity import SensitivityOutcomes, local_sensitivities, sobol_indices

    outcomes = SensitivityOutcomes(times=(6.0,), layers=(1,), t_end=60.0, n_cells=32)
    result = sobol_indices(
        wf.preset("control-nofiber"),
        {"gamma": (0.022, 0.03), "k_h": (0.3, 0.7)},
        tmp_path,
        n=16,
        outcomes=outcomes,
        workers=1,
        progress=False,
    )
    indices = result.indices.set_index(["output", "parameter"])
    assert len(result.samples) == 16 * 4
    for output in outcomes.names:
        assert indices.loc[(output, "k_h"), "S1"] == 0.0 and indices.loc[(output, "k_h"), "ST"] == 0.0
    assert indices.loc[("closure_time", "gamma"), "ST"] > 0.6
    point = wf.preset("control-nofiber")
    local = local_sensitivities(point, ["gamma", "k_h"], outcomes=outcomes).set_index(["output", "parameter"])
    closure = lambda g: outcomes(point.replace(gamma=g))["closure_time"]  # noqa: E731
    h = 0.01 * point.gamma
    by_hand = point.gamma * (closure(point.gamma + h) - closure(point.gamma - h)) / (2 * h) / closure(point.gamma)
    assert local.loc[("closure_time", "gamma"), "sensitivity"] == pytest.approx(by_hand, rel=1e-12)
    assert local.loc[("closure_time", "k_h"), "sensitivity"] == 0.0
