"""``woundflow explore``: the interactive explorer in the browser (:mod:`woundflow.explorer`)."""

from __future__ import annotations

from pathlib import Path

import typer

from woundflow.cli.app import RUN_T_END, app
from woundflow.params import PRESETS


@app.command("explore")
def explore_command(
    preset_name: str = typer.Option("control-fiber", "--preset", "-p", help=f"Starting preset: {', '.join(PRESETS)}."),
    data: Path | None = typer.Option(
        None, "--data", "-d", help="Layer velocities to overlay (CSV: layer, time, velocity[, radius, condition])."
    ),
    condition: str | None = typer.Option(None, "--condition", help="Rows of this condition only."),
    port: int = typer.Option(5006, "--port", help="Port of the local server."),
    address: str = typer.Option("127.0.0.1", "--address", help="Address to listen on."),
    t_end: float = typer.Option(RUN_T_END, "--t-end", help="Final time in h if not closed before."),
    browser: bool = typer.Option(True, "--browser/--no-browser", help="Open the page in a web browser."),
) -> None:
    """Interactive explorer: sliders for the parameters, live R(t), layers, areal-rate map, sub-flows."""
    try:
        from woundflow.explorer import explore
    except ImportError as exc:  # pragma: no cover - depends on the installation
        raise OSError(f"the explorer needs Bokeh: pip install 'woundflow[explorer]' ({exc})") from None

    explore(preset_name, data, t_end, condition).serve(port, address, open_browser=browser, announce=typer.echo)
