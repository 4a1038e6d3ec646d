"""``woundflow simulate2d``: the 2D solver for any gap shape (a thin layer over :func:`woundflow.simulate2d`)."""

from __future__ import annotations

import math
from pathlib import Path

import typer

from woundflow.cli.app import app
from woundflow.cli.simulate import load_config, resolve_params
from woundflow.params import PRESETS

__all__ = ["summary_2d"]


def summary_2d(ds) -> str:
    """A few lines: shape, mesh, closure/onset, final shape measures, breakdown if any."""
    attrs = ds.attrs
    last = ds.isel(time=-1)
    closure = attrs["closure_time"]
    lines = [
        f"gap {attrs['gap']}, outer {attrs['outer']}, fibers {attrs['fibers']}, fiber law {attrs['fiber_law']}, "
        f"border tension {attrs['border_tension']:g} mu um",
        f"mesh: {attrs['n_cells']} triangles (P{attrs['order']}), border element {attrs['resolution']:g} um; "
        f"{attrs['n_steps']} steps in {attrs['wall_time_s']:.1f} s",
        "closure time: "
        + ("not closed" if math.isnan(closure) else f"{closure:.3f} h")
        + f"; onset time: {attrs['onset_time']:.3f} h",
        f"at t = {float(last.time):.2f} h: equivalent radius {float(last.equivalent_radius):.1f} um, "
        f"circularity {float(last.circularity):.4f}, aspect ratio {float(last.aspect_ratio):.4f}",
    ]
    if "breakdown" in attrs:
        lines.append(f"stopped early: {attrs['breakdown']}")
    return "\n".join(lines)


@app.command("simulate2d")
def simulate2d_command(
    preset_name: str | None = typer.Option(None, "--preset", "-p", help=f"Base preset: {', '.join(PRESETS)}."),
    assignments: list[str] = typer.Option([], "--set", "-s", help="Override a parameter, e.g. --set beta=0.02."),
    config: Path | None = typer.Option(None, "--config", "-c", help="TOML file with preset, [params], [solver]."),
    t_end: float | None = typer.Option(None, "--t-end", help="Final time in h if not closed before (default 48)."),
    gap: str = typer.Option(
        "circle",
        "--gap",
        help="Gap: circle, ellipse:a=935,b=765,angle=30, fourier:n=3,eps=0.02, "
        "polygon:'x y;x y;..', mask:FILE.tif,frame=0,pixel=1.3.",
    ),
    outer: str | None = typer.Option(
        None,
        "--outer",
        help="Outer boundary: circle[:r=..] (default r_out about the gap centroid), rectangle:width=..,height=..",
    ),
    fibers: str = typer.Option("border", "--fibers", help="Fiber normals: border (distance to the border) or radial."),
    resolution: float | None = typer.Option(None, "--resolution", help="Element size at the border, um."),
    dt_output: float = typer.Option(0.5, "--dt-output", help="Output interval (h)."),
    out: Path | None = typer.Option(None, "--out", "-o", help="Write the Dataset to this netCDF file."),
    vtk: Path | None = typer.Option(None, "--vtk", help="Write a ParaView time series (VTU + .pvd) here."),
    plot: Path | None = typer.Option(None, "--plot", help="Write the overview figure (png, pdf, svg)."),
    keep_going: bool = typer.Option(
        False, "--truncate", help="On a breakdown keep the frames before it (and say why) instead of failing."
    ),
    progress: bool = typer.Option(True, "--progress/--no-progress", help="Show a progress bar."),
) -> None:
    """Simulate the closure of a gap of any shape with the 2D finite-element solver (`2Dsystem`)."""
    from woundflow.io.datasets import save_dataset
    from woundflow.solvers.twod import simulate2d

    cfg = load_config(config) if config else {}
    params = resolve_params(preset_name, cfg, assignments)
    final_time = t_end if t_end is not None else float(cfg.get("t_end", 48.0))
    ds = simulate2d(
        params,
        gap,
        outer=outer,
        t_end=final_time,
        resolution=resolution,
        fibers=fibers,
        dt_output=dt_output,
        progress=progress,
        on_breakdown="truncate" if keep_going else "raise",
        **dict(cfg.get("solver", {})),
    )
    typer.echo(summary_2d(ds))
    if out:
        save_dataset(ds, out)
        typer.echo(f"wrote {out}")
    if vtk:
        from woundflow.io.vtk import write_vtk_series

        typer.echo(f"wrote {write_vtk_series(ds, vtk)}")
    if plot:
        from woundflow.plots.twod import overview_2d

        overview_2d(ds).savefig(plot, dpi=150)
        typer.echo(f"wrote {plot}")
