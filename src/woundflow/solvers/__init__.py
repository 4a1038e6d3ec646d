"""Solvers of the radial moving-boundary problem (`eq:radial_system`, `eq:bc`).

Every method plugs into one contract, :mod:`woundflow.solvers.base`: it supplies its
options, its state and step, and its fields; the registry, the option and output-time
checks, the time loop, progress and the Dataset attributes are shared. :func:`simulate`
picks a method by name (``lagrangian``, ``eulerian``, ``linear``) and returns the Dataset
of :func:`woundflow.fields.build_dataset`; :func:`run` is the fast path (a :class:`RawRun`).
"""

from __future__ import annotations

from woundflow.solvers.base import METHODS, RawRun, register_method, run, simulate

__all__ = ["simulate", "run", "register_method", "METHODS", "RawRun"]
