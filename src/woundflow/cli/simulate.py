"""``woundflow simulate`` and ``woundflow presets``."""

from __future__ import annotations

import tomllib
from pathlib import Path
from typing import Any, Optional

import typer

from woundflow.cli.app import app
from woundflow.errors import ParameterError
from woundflow.params import PARAMETER_NAMES, PRESETS, Params, parse_assignment, preset

__all__ = ["load_config", "resolve_params"]

_CONFIG_KEYS = {"preset", "t_end", "method", "params", "solver"}


def load_config(path: Path) -> dict[str, Any]:
    """Read a TOML run configuration.

    Layout: optional top-level ``preset``, ``t_end`` (h), ``method``; a ``[params]`` table
    of parameter values (names of CONVENTIONS.md); a ``[solver]`` table of numerical
    options (``n_cells``, ``tol``, ...).
    """
    try:
        with open(path, "rb") as handle:
            config = tomllib.load(handle)
    except FileNotFoundError:
        raise ParameterError(f"{path}: no such configuration file") from None
    except tomllib.TOMLDecodeError as exc:
        raise ParameterError(f"{path}: not valid TOML ({exc})") from None
    unknown = set(config) - _CONFIG_KEYS
    if unknown:
        raise ParameterError(f"{path}: unknown key(s) {', '.join(sorted(unknown))}; known: {', '.join(sorted(_CONFIG_KEYS))}")
    for table in ("params", "solver"):
        if table in config and not isinstance(config[table], dict):
            raise ParameterError(f"{path}: [{table}] must be a table")
    bad = set(config.get("params", {})) - set(PARAMETER_NAMES)
    if bad:
        raise ParameterError(f"{path}: unknown parameter(s) {', '.join(sorted(bad))} in [params]")
    return config


def resolve_params(preset_name: str | None, config: dict[str, Any], assignments: list[str]) -> Params:
    """Parameters from a preset, then the config's [params], then ``--set`` assignments."""
    base_name = preset_name or config.get("preset")
    values: dict[str, Any] = preset(base_name).model_dump() if base_name else {}
    values.update(config.get("params", {}))
    for text in assignments:
        name, value = parse_assignment(text)
        values[name] = value
    missing = [n for n in ("beta", "zeta", "eta", "k_h", "gamma") if n not in values]
    if missing:
        raise ParameterError(f"no value for {', '.join(missing)}: give --preset, a config [params] table or --set")
    return Params(**values)


@app.command("presets")
def presets_command() -> None:
    """List the parameter presets (paper tables and the reference case of Fig7-ref)."""
    names = ("beta", "zeta", "eta", "k_h", "gamma")
    typer.echo(f"{'preset':<17}" + "".join(f"{n:>8}" for n in names))
    for name, values in PRESETS.items():
        typer.echo(f"{name:<17}" + "".join(f"{values[n]:>8g}" for n in names))


@app.command("simulate")
def simulate_command(
    preset_name: Optional[str] = typer.Option(None, "--preset", "-p", help=f"Base preset: {', '.join(PRESETS)}."),
    assignments: list[str] = typer.Option([], "--set", "-s", help="Override a parameter, e.g. --set beta=0.02 (repeatable)."),
    config: Optional[Path] = typer.Option(None, "--config", "-c", help="TOML file with preset, [params], [solver]."),
    t_end: Optional[float] = typer.Option(None, "--t-end", help="Final time in h if not closed before (default 48)."),
    method: Optional[str] = typer.Option(None, "--method", help="Solver: lagrangian (default) or eulerian."),
    dt_output: float = typer.Option(0.5, "--dt-output", help="Output interval (h)."),
    out: Optional[Path] = typer.Option(None, "--out", "-o", help="Write the Dataset to this netCDF file."),
    plot: Optional[Path] = typer.Option(None, "--plot", help="Write an overview figure (png, pdf, svg)."),
    progress: bool = typer.Option(True, "--progress/--no-progress", help="Show a progress bar."),
) -> None:
    """Simulate gap closure for a preset (and overrides); print a summary."""
    from woundflow.io.datasets import save_dataset
    from woundflow.report import overview_figure, summary_text
    from woundflow.solvers import simulate
    from woundflow.wellposedness import stability_warning

    cfg = load_config(config) if config else {}
    params = resolve_params(preset_name, cfg, assignments)
    final_time = t_end if t_end is not None else float(cfg.get("t_end", 48.0))
    options = dict(cfg.get("solver", {}))
    ds = simulate(
        params, final_time, method=method or cfg.get("method", "lagrangian"), dt_output=dt_output,
        progress=progress, **options,
    )
    typer.echo(summary_text(ds))
    warning = stability_warning(ds.attrs)
    if warning:
        typer.echo(f"warning: {warning}", err=True)
    if out:
        save_dataset(ds, out)
        typer.echo(f"wrote {out}")
    if plot:
        fig = overview_figure(ds)
        fig.savefig(plot, dpi=150)
        typer.echo(f"wrote {plot}")
