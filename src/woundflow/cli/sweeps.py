"""``woundflow sweep``, ``fit``, ``synth`` and ``map``: thin layers over the sweep API."""

from __future__ import annotations

from pathlib import Path

import typer

from woundflow.cli.app import STUDY_T_END, app
from woundflow.errors import ParameterError
from woundflow.io.files import read_csv_file
from woundflow.params import PRESETS, Params, parse_assignment, preset

__all__ = ["base_params"]

_WORKERS = typer.Option(None, "--workers", "-j", help="Local worker processes (default: all cores; 1: in process).")
_SCHEDULER = typer.Option(
    None,
    "--scheduler",
    help="Address of a running dask.distributed scheduler, e.g. tcp://10.0.0.5:8786 (instead of local processes).",
)
_PROGRESS = typer.Option(True, "--progress/--no-progress", help="Show the progress bar (done, failed, time left).")
_N_CELLS = typer.Option(None, "--n-cells", help="Solver resolution (default: the solver's).")
_TOL = typer.Option(None, "--tol", help="Solver time-step tolerance (default: the solver's).")
_SET = typer.Option([], "--set", "-s", help="Override a base parameter, e.g. --set mu=1 (repeatable).")


def base_params(name: str | None, assignments: list[str], default: str = "reference") -> Params:
    """A preset (``default`` if None) with ``--set NAME=VALUE`` overrides."""
    changes = dict(parse_assignment(text) for text in assignments)
    return preset(name or default, **changes)


def _summary(result) -> str:
    return (
        f"{result.n_points} points: {result.n_cached} from the store, {result.n_computed} computed, "
        f"{result.n_failed} failed ({result.elapsed_s:.1f} s)"
    )


@app.command("sweep")
def sweep_command(
    out: Path = typer.Option(..., "--out", "-o", help="Output folder: results.sqlite (resumable) and results.csv."),
    base: str | None = typer.Option(
        None, "--base", "-b", help=f"Base preset ({', '.join(PRESETS)}; default reference)."
    ),
    params: list[str] = typer.Option(
        [],
        "--param",
        "-P",
        help="Swept parameter: NAME=START:STOP:STEP (stop included) or NAME=A,B,C (repeatable; a grid of all).",
    ),
    points: Path | None = typer.Option(
        None,
        "--points",
        help="CSV of parameter sets (one row each, columns named after parameters) instead of --param.",
    ),
    assignments: list[str] = _SET,
    t_end: float = typer.Option(STUDY_T_END, "--t-end", help="Simulated time per point (h) if not closed before."),
    workers: int | None = _WORKERS,
    scheduler: str | None = _SCHEDULER,
    chunk_size: int | None = typer.Option(None, "--chunk-size", help="Points per task (default: automatic)."),
    retry_failed: bool = typer.Option(False, "--retry-failed", help="Run points stored as failed again."),
    n_cells: int | None = _N_CELLS,
    tol: float | None = _TOL,
    max_steps: int | None = typer.Option(
        None, "--max-steps", help="Most time steps per point (default: the solver's); a point needing more is failed."
    ),
    progress: bool = _PROGRESS,
) -> None:
    """Closure time, onset time and their ratio over a grid; rerun the same command to resume."""
    from woundflow.sweeps import parse_axes, sweep

    if bool(params) == (points is not None):
        raise ParameterError("give --param ranges or --points FILE (one of the two)")
    table = None
    if points is not None:
        table = read_csv_file(points)
    result = sweep(
        base_params(base, assignments),
        out,
        axes=parse_axes(params) if params else None,
        points=table,
        t_end=t_end,
        n_cells=n_cells,
        tol=tol,
        max_steps=max_steps,
        workers=workers,
        scheduler=scheduler,
        chunk_size=chunk_size,
        retry_failed=retry_failed,
        progress=progress,
    )
    typer.echo(f"{_summary(result)}; table: {out / 'results.csv'}")


@app.command("fit")
def fit_command(
    data: Path = typer.Argument(..., help="Layer velocities (CSV: layer, time, velocity[, radius, condition])."),
    out: Path = typer.Option(..., "--out", "-o", help="Output folder: fit.json, grid.csv, fit.png, landscape.png."),
    base: str | None = typer.Option(
        None, "--base", "-b", help="Preset of the parameters not swept (default reference)."
    ),
    params: list[str] = typer.Option(
        [],
        "--param",
        "-P",
        help="Swept parameter range (as for sweep); "
        "with --grid, replaces that axis (values the "
        "grid fixes, e.g. eta=0 without fibers, stay).",
    ),
    grids: list[str] = typer.Option(
        [],
        "--grid",
        "-g",
        help="Paper grid: paper-fiber-control, paper-fiber-treated, "
        "paper-nofiber-control, paper-nofiber-treated. Give two "
        "or more to compare models (AIC/BIC).",
    ),
    assignments: list[str] = _SET,
    condition: str | None = typer.Option(None, "--condition", help="Rows of this condition only."),
    refine: bool = typer.Option(True, "--refine/--no-refine", help="Local refinement after the grid search."),
    starts: int = typer.Option(3, "--starts", help="Refinement starts (best distinct grid points)."),
    after_closure: str = typer.Option(
        "zero",
        "--after-closure",
        help="Data after a simulated closure: 'zero' (simulated velocity 0) or 'reject' (infinite error).",
    ),
    thickness: float = typer.Option(
        50.0, "--layer-width", "--layer-thickness", help="Layer width (um), as in tracks (--layer-thickness: old name)."
    ),
    workers: int | None = _WORKERS,
    scheduler: str | None = _SCHEDULER,
    n_cells: int | None = _N_CELLS,
    tol: float | None = _TOL,
    figures: bool = typer.Option(True, "--figures/--no-figures", help="Draw fit.png and landscape.png."),
    progress: bool = _PROGRESS,
    weights: str = typer.Option(
        "auto",
        "--weights",
        help="Noise model of the likelihood: 'sem' (the data's "
        "velocity_sem column), 'none' (one unknown level); "
        "'auto': sem when the data have it.",
    ),
    sigma: float | None = typer.Option(None, "--sigma", help="A fixed noise level (um/h) instead of --weights."),
    profile: bool = typer.Option(
        False,
        "--profile",
        help="Profile likelihood of every free parameter: intervals in fit.json, profiles.csv, profiles.png.",
    ),
    level: float = typer.Option(0.95, "--level", help="Confidence level of the profile intervals."),
    skip_data_checks: bool = typer.Option(
        False, "--skip-data-checks", help="Fit data that look like a sign or unit mistake (refused by default)."
    ),
    exhaustive: bool = typer.Option(
        False,
        "--exhaustive",
        help="Simulate every grid point in full (for "
        "landscape.png); default: a pruned search with "
        "the same best points and errors.",
    ),
    top_k: int = typer.Option(20, "--top-k", help="Best grid points the pruned search gets exactly."),
) -> None:
    """Fit layer velocities: grid search on the sweep engine, then bounded refinement."""
    from woundflow.fitting import LayerObservations, compare_fits, fit, paper_grid
    from woundflow.fitting.report import fit_table, written_files
    from woundflow.sweeps import parse_axes

    if not grids and not params:
        raise ParameterError("give --grid NAME or --param ranges to search")
    observations = LayerObservations.read(data, condition)
    extra = parse_axes(params)
    models = {}
    for name in grids or [None]:
        fixed, axes = paper_grid(name) if name else ({}, {})
        axes.update({k: v for k, v in extra.items() if k not in fixed})  # a grid's fixed values stay
        models[name or "fit"] = (base_params(base, assignments).replace(**fixed), axes)
    options = dict(
        refine=refine,
        n_starts=starts,
        after_closure=after_closure,
        thickness=thickness,
        n_cells=n_cells,
        tol=tol,
        figures=figures,
        workers=workers,
        scheduler=scheduler,
        progress=progress,
        weights=weights,
        sigma=sigma,
        profile=profile,
        level=level,
        check_data=not skip_data_checks,
        exhaustive=exhaustive,
        top_k=top_k,
    )
    if len(models) == 1:
        ((name, (base_p, axes)),) = models.items()
        result = fit(observations, base_p, axes, out, name=name, **options)
        typer.echo(fit_table(result.summary))
        typer.echo(written_files(out))
        return
    table = compare_fits(observations, models, out, **options)
    typer.echo(
        table[["model", "error", "grid_error", "n_free", "aic", "bic", "delta_aic", "delta_bic"]].to_string(index=False)
    )
    typer.echo(f"written: {out / 'comparison.csv'} and one folder per model")


@app.command("synth")
def synth_command(
    out: Path = typer.Option(..., "--out", "-o", help="Layer CSV to write."),
    preset_name: str = typer.Option(..., "--preset", "-p", help=f"Parameters of the truth ({', '.join(PRESETS)})."),
    assignments: list[str] = _SET,
    noise: float = typer.Option(0.0, "--noise", help="Standard deviation of Gaussian noise on each velocity (um/h)."),
    seed: int = typer.Option(0, "--seed", help="Seed of the noise (numpy default_rng)."),
    times: str = typer.Option("0:24:1", "--times", help="Data times (h): START:STOP:STEP or A,B,C."),
    n_layers: int = typer.Option(10, "--n-layers", "--layers", help="Number of layers (--layers: old name)."),
    thickness: float = typer.Option(
        50.0, "--layer-width", "--layer-thickness", help="Layer width (um), as in tracks (--layer-thickness: old name)."
    ),
    condition: str | None = typer.Option(None, "--condition", help="Value of a condition column (default: none)."),
    n_cells: int | None = _N_CELLS,
    tol: float | None = _TOL,
) -> None:
    """Synthetic layer velocities from a simulation plus documented Gaussian noise."""
    from woundflow.fitting import synthesize
    from woundflow.io.layers import write_layer_table
    from woundflow.sweeps import parse_values

    table = synthesize(
        base_params(preset_name, assignments),
        parse_values(times, "times"),
        noise=noise,
        seed=seed,
        n_layers=n_layers,
        thickness=thickness,
        condition=condition,
        n_cells=n_cells,
        tol=tol,
    )
    write_layer_table(table, out)
    typer.echo(f"{len(table)} rows ({table['layer'].nunique()} layers, {table['time'].nunique()} times) -> {out}")


@app.command("map")
def map_command(
    out: Path = typer.Option(..., "--out", "-o", help="Output folder: map.nc, map.png, results.csv."),
    base: str | None = typer.Option(None, "--base", "-b", help="Base preset (default reference)."),
    x: str | None = typer.Option(None, "--x", help="x axis: NAME=START:STOP:STEP or NAME=A,B,C."),
    y: str | None = typer.Option(None, "--y", help="y axis (omit for a 1D sweep)."),
    paper: bool = typer.Option(False, "--paper", help="The slices of the paper (Fig6, section 3.5) into OUT/NAME."),
    assignments: list[str] = _SET,
    t_end: float = typer.Option(STUDY_T_END, "--t-end", help="Simulated time per point (h) if not closed before."),
    workers: int | None = _WORKERS,
    scheduler: str | None = _SCHEDULER,
    n_cells: int | None = _N_CELLS,
    tol: float | None = _TOL,
    progress: bool = _PROGRESS,
) -> None:
    """Closure time, onset time and their ratio over a 2D slice, drawn as the paper's Fig6."""
    from woundflow.maps import paper_maps, parameter_map
    from woundflow.plots.maps import save_map_figure
    from woundflow.sweeps import parse_axis

    options = dict(t_end=t_end, workers=workers, scheduler=scheduler, n_cells=n_cells, tol=tol, progress=progress)
    if paper:
        if x or y:
            raise ParameterError("--paper runs the paper's slices; do not give --x/--y with it")
        maps = paper_maps(out, **options)
        typer.echo(f"written: {', '.join(str(out / name / 'map.png') for name in maps)}")
        return
    if x is None:
        raise ParameterError("give --x NAME=RANGE (and usually --y), or --paper")
    ds = parameter_map(base_params(base, assignments), parse_axis(x), parse_axis(y) if y else None, out, **options)
    save_map_figure(ds, out / "map.png")
    typer.echo(f"written: {out / 'map.nc'}, {out / 'map.png'}, {out / 'results.csv'}")
