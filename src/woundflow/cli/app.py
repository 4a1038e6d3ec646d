"""The shared Typer application that every command module registers on."""

from __future__ import annotations

import typer

#: Default end times of the commands (h): one per kind of job, each with its reason.
#: A single run (simulate, simulate2d, figures, explore) stops at closure or after 48 h (every
#: preset closes by 39 h at r_out = 1700 um); a parameter study (sweep, map) goes to 120 h so
#: that the slow corners of the paper's grids (closures near 95 h) still close; synthetic data
#: (synth-tracks, synth-piv) cover 24 h, the paper's recordings.
RUN_T_END = 48.0
STUDY_T_END = 120.0
RECORDING_T_END = 24.0

app = typer.Typer(
    name="woundflow",
    help="Fluidized growth-elasticity model of circular gap closure: simulate, verify, fit, analyze.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
    # Plain help text: "[params]" and similar must print as written, not be read as rich markup.
    rich_markup_mode=None,
)
