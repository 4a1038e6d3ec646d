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
from woundflow.validation import MAX_ELEMENTS, MAX_OUTPUT_FRAMES, check_integer, check_number, check_size

__all__ = ["simulate", "register_method", "METHODS", "RawRun", "check_output_size"]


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


def check_output_size(t_end: Any, options: dict[str, Any]) -> None:
    """Check ``t_end``, ``dt_output``/``output_times`` and ``n_cells`` and bound the output they size.

    Args:
        t_end: Final time (h): a finite number > 0.
        options: The solver options given to :func:`simulate` (only the ones above are read).

    Raises:
        ParameterError: A value is not a number in its range, or the output would hold more than
            :data:`~woundflow.validation.MAX_OUTPUT_FRAMES` frames or
            :data:`~woundflow.validation.MAX_ELEMENTS` values per field.
    """
    t_end = check_number(t_end, "t_end", minimum=0.0, lo_open=True, unit="h")
    if options.get("output_times") is not None:
        n_frames = float(np.size(options["output_times"]))
        check_size(n_frames, "output frames", MAX_OUTPUT_FRAMES, f"output_times ({n_frames:g} values)")
    else:
        dt_output = check_number(options.get("dt_output", 0.5), "dt_output", minimum=0.0, lo_open=True, unit="h")
        n_frames = t_end / dt_output + 1.0
        check_size(n_frames, "output frames", MAX_OUTPUT_FRAMES, f"t_end / dt_output = {t_end:g} h / {dt_output:g} h")
    n_nodes = 97.0
    for name in ("n_cells", "n_points"):
        if options.get(name) is not None:
            n_nodes = check_integer(options[name], name, minimum=4) + 1.0
            check_size(n_frames * n_nodes, "values per field", MAX_ELEMENTS,
                       f"{n_frames:g} output frames x {n_nodes:g} nodes ({name})")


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
    check_output_size(t_end, options)
    _load_methods()
    if method not in METHODS:
        raise ParameterError(f"unknown method {method!r}; choose one of {', '.join(sorted(METHODS))}")
    return METHODS[method](params, t_end, **options)
