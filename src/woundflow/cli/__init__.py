"""Command line: a thin layer over the Python API (``woundflow --help``).

Each concept registers its commands on the shared :data:`app` from its own module;
:func:`main` turns the package's errors into one clear line and a non-zero exit.
"""

from __future__ import annotations

import sys

import typer

from woundflow.cli.app import app
from woundflow.errors import WoundflowError

# Importing a command module registers its commands on ``app``.
from woundflow.cli import simulate as _simulate  # noqa: F401,E402
from woundflow.cli import figures as _figures  # noqa: F401,E402
from woundflow.cli import sweeps as _sweeps  # noqa: F401,E402
from woundflow.cli import experiments as _experiments  # noqa: F401,E402
from woundflow.cli import simulate2d as _simulate2d  # noqa: F401,E402
from woundflow.cli import explore as _explore  # noqa: F401,E402

__all__ = ["app", "main"]


def _click_errors() -> tuple[tuple[type, ...], tuple[type, ...]]:
    """(usage-error, abort) classes of the click Typer runs on: its vendored copy, or click."""
    usage: list[type] = []
    abort: list[type] = [typer.Abort]
    try:  # typer >= 0.2x ships its own click as typer._click
        from typer._click import exceptions as vendored

        usage.append(vendored.ClickException)
    except ImportError:
        pass
    try:
        import click

        usage.append(click.ClickException)
        abort.append(click.exceptions.Abort)
    except ImportError:
        pass
    return tuple(usage), tuple(abort)


_USAGE_ERRORS, _ABORTS = _click_errors()


def main(argv: list[str] | None = None) -> int:
    """Run the command line; returns (and exits with) the exit status."""
    try:
        result = app(args=argv, standalone_mode=False, prog_name="woundflow")
    except typer.Exit as exc:
        code = exc.exit_code
    except _USAGE_ERRORS as exc:
        if type(exc).__name__ == "NoArgsIsHelpError":
            exc.show()  # the help text itself
        else:
            command = getattr(getattr(exc, "ctx", None), "command_path", "woundflow")
            print(f"woundflow: error: {exc.format_message()} (see '{command} --help')", file=sys.stderr)
        code = exc.exit_code
    except _ABORTS:
        print("woundflow: aborted", file=sys.stderr)
        code = 130
    except (WoundflowError, ValueError, OSError) as exc:
        print(f"woundflow: error: {exc}", file=sys.stderr)
        code = 2
    else:
        code = result if isinstance(result, int) else 0
    if argv is None:
        sys.exit(code)
    return code
