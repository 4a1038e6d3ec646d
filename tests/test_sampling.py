"""Posterior sampling (issue 12): resumable after kill -9, outputs, priors."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time

import h5py
import numpy as np
import pandas as pd
import pytest

import woundflow as wf
from woundflow.cli import main
from woundflow.errors import ParameterError
from woundflow.fitting import synthesize
from woundflow.fitting.sampling import parse_bounds, parse_prior

STEPS = 50


def _iteration(path) -> int:
    try:
        with h5py.File(path, "r") as f:
            return int(f["mcmc"].attrs["iteration"])
    except (OSError, KeyError):
        return 0


@pytest.fixture(scope="module")
def data(tmp_path_factory):
    path = tmp_path_factory.mktemp("data") / "layers.csv"
    synthesize(wf.preset("control-fiber"), np.arange(4.0, 24.1, 4.0), noise=1.0, seed=5, n_layers=3, n_cells=32).to_csv(
        path, index=False
    )
    return path


def _args(data, out):
    return [
        "sample",
        str(data),
        "--base",
        "control-fiber",
        "--param",
        "beta=0:0.1",
        "--param",
        "gamma=0.005:0.04",
        "--walkers",
        "8",
        "--steps",
        str(STEPS),
        "--n-cells",
        "32",
        "--workers",
        "1",
        "--checkpoint",
        "0",
        "--seed",
        "3",
        "--draws",
        "20",
        "--no-progress",
        "--out",
        str(out),
    ]


def test_kill_9_mid_run_then_rerun_gives_the_uninterrupted_chain(data, tmp_path):
    """The killed run's chain.h5 holds a whole number of steps; the rerun continues it to
    exactly STEPS steps, and (random state and likelihood being deterministic) the result
    equals, step for step, the chain of a run that was never interrupted: no step lost,
    none repeated."""
    reference = tmp_path / "reference"
    assert main(_args(data, reference) + ["--no-figures"]) == 0
    out = tmp_path / "killed"
    code = "import sys; from woundflow.cli import main; sys.exit(main(sys.argv[1:]))"
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(p for p in sys.path if p)}
    proc = subprocess.Popen(
        [sys.executable, "-c", code, *_args(data, out), "--no-figures"],
        env=env,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    deadline = time.monotonic() + 120
    while _iteration(out / "chain.h5") < 5 and proc.poll() is None and time.monotonic() < deadline:
        time.sleep(0.01)
    assert proc.poll() is None, "the run ended before it could be killed"
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    at_kill = _iteration(out / "chain.h5")
    assert 5 <= at_kill < STEPS
    assert main(_args(data, out)) == 0
    with h5py.File(out / "chain.h5", "r") as f, h5py.File(reference / "chain.h5", "r") as g:
        assert int(f["mcmc"].attrs["iteration"]) == STEPS
        chain, expected = f["mcmc"]["chain"][:], g["mcmc"]["chain"][:]
        assert chain.shape == (STEPS, 8, 2)
        np.testing.assert_array_equal(chain, expected)
        np.testing.assert_array_equal(f["mcmc"]["log_prob"][:], g["mcmc"]["log_prob"][:])
    summary = pd.read_csv(out / "summary.csv").set_index("parameter")
    assert list(summary.columns) == ["mean", "sd", "q2.5", "q50", "q97.5", "tau", "ess", "r_hat"]
    assert summary.loc["beta", "q2.5"] < 0.03 < summary.loc["beta", "q97.5"]
    assert summary.loc["gamma", "q2.5"] < 0.016 < summary.loc["gamma", "q97.5"]
    import arviz as az

    posterior = az.from_netcdf(str(out / "posterior.nc")).posterior
    assert posterior.sizes["chain"] == 8 and set(posterior.data_vars) == {"beta", "gamma"}
    bands = pd.read_csv(out / "predictive.csv")
    assert (bands["q2.5"] <= bands["q50"]).all() and (bands["q50"] <= bands["q97.5"]).all()
    assert (bands["pred_q2.5"] <= bands["q2.5"] + 1e-9).mean() > 0.9  # noise widens the band
    assert (out / "corner.png").stat().st_size > 0 and (out / "predictive.png").stat().st_size > 0
    # A rerun of a complete chain computes nothing; other settings are refused.
    assert main(_args(data, out) + ["--no-figures"]) == 0
    assert main(_args(data, out) + ["--walkers", "10"]) == 2


def test_parsers_of_ranges_and_priors():
    assert parse_bounds("r_out=1200:5000") == ("r_out", (1200.0, 5000.0))
    assert parse_prior("eta=normal:50,10") == ("eta", (50.0, 10.0))
    for bad in ("beta=0.1:0", "speed=0:1", "beta=0"):
        with pytest.raises(ParameterError):
            parse_bounds(bad)
    for bad in ("eta=normal:50", "eta=uniform:0,1", "eta=normal:50,-1"):
        with pytest.raises(ParameterError):
            parse_prior(bad)
