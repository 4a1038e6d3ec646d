"""Command line: a thin layer over the Python API (``woundflow --help``).

Each concept registers its commands on the shared :data:`app` from its own module;
:func:`main` turns the package's errors into one clear line and a non-zero exit.
"""

from __future__ import annotations

import sys

import click

from woundflow.cli.app import app
from woundflow.errors import WoundflowError

# Importing a command module registers its commands on ``app``.
from woundflow.cli import simulate as _simulate  # noqa: F401,E402
from woundflow.cli import figures as _figures  # noqa: F401,E402
from woundflow.cli import sweeps as _sweeps  # noqa: F401,E402
from woundflow.cli import experiments as _experiments  # noqa: F401,E402

__all__ = ["app", "main"]


def main(argv: list[str] | None = None) -> int:
    """Run the command line; returns (and exits with) the exit status."""
    try:
        result = app(args=argv, standalone_mode=False, prog_name="woundflow")
    except click.exceptions.Exit as exc:
        code = exc.exit_code
    except click.ClickException as exc:
        exc.show()
        code = exc.exit_code
    except click.exceptions.Abort:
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
