"""Exceptions of the package: each message names what is wrong and where."""

from __future__ import annotations

__all__ = ["WoundflowError", "ParameterError", "DataFileError", "SolverError"]


class WoundflowError(Exception):
    """Base class of every error the package raises on purpose."""


class ParameterError(WoundflowError, ValueError):
    """A parameter value is outside its physical range (the message names it)."""


class DataFileError(WoundflowError, ValueError):
    """A user's data file is unusable; the message names the file, row and field."""


class SolverError(WoundflowError, RuntimeError):
    """A simulation could not be completed; the message says when and why."""
