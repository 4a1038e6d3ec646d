"""Commands of this concept register on the shared app (filled in by its issue)."""

from woundflow.cli.app import app  # noqa: F401
