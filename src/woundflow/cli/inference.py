"""``woundflow sample`` and ``woundflow sensitivity``: thin layers over the inference API."""

from __future__ import annotations

from pathlib import Path
from typing import Optional

import typer

from woundflow.cli.app import app
from woundflow.cli.sweeps import base_params
from woundflow.errors import ParameterError
from woundflow.params import PRESETS

_N_CELLS = typer.Option(None, "--n-cells", help="Solver resolution (default: the solver's).")
_TOL = typer.Option(None, "--tol", help="Solver time-step tolerance (default: the solver's).")
_SET = typer.Option([], "--set", "-s", help="Override a base parameter, e.g. --set r_out=2550 (repeatable).")
_WORKERS = typer.Option(None, "--workers", "-j", help="Local worker processes (default: all cores; 1: in process).")
_SCHEDULER = typer.Option(None, "--scheduler", help="Address of a dask.distributed scheduler (instead of local "
                                                      "processes).")


@app.command("sample")
def sample_command(
    data: Path = typer.Argument(..., help="Layer velocities (CSV: layer, time, velocity[, velocity_sem, ...])."),
    out: Path = typer.Option(..., "--out", "-o", help="Output folder: chain.h5 (resumable), summary.csv, "
                                                      "posterior.nc, predictive.csv, corner.png, predictive.png."),
    base: Optional[str] = typer.Option(None, "--base", "-b", help=f"Preset of the fixed parameters "
                                                                  f"({', '.join(PRESETS)}; default reference)."),
    params: list[str] = typer.Option([], "--param", "-P", help="Sampled parameter and its uniform prior range: "
                                                               "NAME=LO:HI (repeatable; any Params field)."),
    priors: list[str] = typer.Option([], "--prior", help="Normal prior factor: NAME=normal:MEAN,SD (repeatable)."),
    assignments: list[str] = _SET,
    condition: Optional[str] = typer.Option(None, "--condition", help="Rows of this condition only."),
    walkers: int = typer.Option(32, "--walkers", help="Ensemble walkers (even, >= 2 x parameters)."),
    steps: int = typer.Option(2000, "--steps", help="Total steps of the chain; a rerun continues up to this."),
    burn: Optional[int] = typer.Option(None, "--burn", help="Burn-in steps (default: 2 x the longest "
                                                            "autocorrelation time, at most half)."),
    seed: int = typer.Option(0, "--seed", help="Seed of the initial ball and the sampler."),
    weights: str = typer.Option("auto", "--weights", help="'sem', 'none' or 'auto' (see woundflow fit)."),
    sigma: Optional[float] = typer.Option(None, "--sigma", help="A fixed noise level (um/h)."),
    thickness: float = typer.Option(50.0, "--layer-thickness", help="Layer width (um)."),
    checkpoint: float = typer.Option(10.0, "--checkpoint", help="Seconds between commits of chain.h5."),
    workers: Optional[int] = _WORKERS,
    scheduler: Optional[str] = _SCHEDULER,
    n_cells: Optional[int] = _N_CELLS,
    tol: Optional[float] = _TOL,
    figures: bool = typer.Option(True, "--figures/--no-figures", help="Draw corner.png and predictive.png."),
    draws: int = typer.Option(100, "--draws", help="Posterior draws simulated for the predictive bands."),
    progress: bool = typer.Option(True, "--progress/--no-progress", help="Print a line per commit."),
) -> None:
    """Posterior of parameters by ensemble MCMC (emcee); kill it and rerun the command to continue."""
    from woundflow.fitting import LayerObjective, LayerObservations
    from woundflow.fitting.likelihood import GaussianLikelihood
    from woundflow.fitting.sampling import parse_bounds, parse_prior, sample_posterior, write_sample_outputs
    from woundflow.sweeps import params_dict

    if not params:
        raise ParameterError("give at least one --param NAME=LO:HI to sample")
    bounds = dict(parse_bounds(text) for text in params)
    prior = dict(parse_prior(text) for text in priors)
    observations = LayerObservations.read(data, condition)
    likelihood = GaussianLikelihood(LayerObjective(observations, thickness, n_cells=n_cells, tol=tol), weights, sigma)
    fixed = params_dict(base_params(base, assignments))
    result = sample_posterior(likelihood, fixed, bounds, out, priors=prior, n_walkers=walkers, n_steps=steps,
                              seed=seed, burn=burn, checkpoint_s=checkpoint, workers=workers, scheduler=scheduler,
                              progress=progress)
    paths = write_sample_outputs(result, likelihood, fixed, figures=figures, n_draws=draws, seed=seed)
    per = result.elapsed_s / result.n_evaluations if result.n_evaluations else float("nan")
    typer.echo(result.summary.to_string(index=False, float_format=lambda v: f"{v:.5g}"))
    typer.echo(f"{result.chain.shape[0]} steps x {result.chain.shape[1]} walkers (burn-in {result.burn}), "
               f"acceptance {result.acceptance:.2f}; {result.n_evaluations} simulations in {result.elapsed_s:.1f} s "
               f"({1e3 * per:.1f} ms each)")
    typer.echo(f"written: {', '.join(str(p) for p in paths.values())}")
