"""Solvers of the radial moving-boundary problem (`eq:radial_system`, `eq:bc`).

Every method takes a :class:`~woundflow.params.Params` and returns the Dataset layout
of :func:`woundflow.fields.build_dataset`; :func:`simulate` picks one by name.
"""

from __future__ import annotations

import math
from typing import Any, Callable, NamedTuple

import numpy as np
import xarray as xr

from woundflow.errors import ParameterError
from woundflow.params import Params

__all__ = ["simulate", "register_method", "METHODS", "RawRun"]


class RawRun(NamedTuple):
    """Nodal arrays of a run on its material points, without the Dataset.

    What every solver's fast path returns (sweeps and fits use it): ``time`` (nt,),
    ``X`` (nx,), ``r``, ``v``, ``f_er``, ``f_eth`` (nt, nx), the scalar outcomes, and
    diagnostics a method may leave at their defaults.
    """

    time: np.ndarray
    X: np.ndarray
    r: np.ndarray
    v: np.ndarray
    f_er: np.ndarray
    f_eth: np.ndarray
    closure_time: float
    onset_time: float
    onset_X: float
    onset_radius: float
    n_steps: int
    n_rejected: int = 0  # rejected adaptive steps (Lagrangian)
    max_equilibrium_residual: float = math.nan  # drift of the differentiated equilibrium (Eulerian)
    spatial_error_estimate: float = math.nan  # estimated relative error of R(t), closure (controlled runs)

#: name -> function(params, t_end, **options) -> Dataset
METHODS: dict[str, Callable[..., xr.Dataset]] = {}


def register_method(name: str) -> Callable[[Callable[..., xr.Dataset]], Callable[..., xr.Dataset]]:
    """Decorator registering a solver function under ``name`` for :func:`simulate`."""

    def decorate(func: Callable[..., xr.Dataset]) -> Callable[..., xr.Dataset]:
        METHODS[name] = func
        return func

    return decorate


def _load_methods() -> None:
    # Imported here, not at module level, so that importing woundflow stays cheap.
    from woundflow.solvers import lagrangian  # noqa: F401

    try:
        from woundflow.solvers import eulerian  # noqa: F401
    except ImportError:  # the second method is optional while it is being built
        pass


def simulate(params: Params, t_end: float = 48.0, *, method: str = "lagrangian", **options: Any) -> xr.Dataset:
    """Simulate gap closure from f_e = 1 until R(t) <= closure_radius or ``t_end``.

    Args:
        params: Model parameters.
        t_end: Final time (h) if the gap has not closed before.
        method: ``"lagrangian"`` (default: material coordinate, Newton equilibrium,
            adaptive Runge-Kutta) or ``"eulerian"`` (the paper's fixed-domain scheme).
        **options: Passed to the method (resolution, tolerances, output times, progress).

    Returns:
        The Dataset described in :mod:`woundflow.fields`, with ``closure_time`` and
        ``onset_time`` in its attributes.
    """
    if not isinstance(params, Params):
        raise ParameterError(f"params must be a woundflow.Params, got {type(params).__name__}")
    if not (t_end > 0):
        raise ParameterError(f"t_end must be > 0 h, got {t_end!r}")
    _load_methods()
    if method not in METHODS:
        raise ParameterError(f"unknown method {method!r}; choose one of {', '.join(sorted(METHODS))}")
    return METHODS[method](params, t_end, **options)
