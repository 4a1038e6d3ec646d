"""The shared Typer application that every command module registers on."""

from __future__ import annotations

import typer

app = typer.Typer(
    name="woundflow",
    help="Fluidized growth-elasticity model of circular gap closure: simulate, verify, fit, analyze.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
    # Plain help text: "[params]" and similar must print as written, not be read as rich markup.
    rich_markup_mode=None,
)
