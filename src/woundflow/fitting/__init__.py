"""Fitting the model to layer velocities (appendix `Sec.Fitting`)."""

from woundflow.fitting.search import *  # noqa: F401,F403
from woundflow.fitting.search import __all__  # noqa: F401
