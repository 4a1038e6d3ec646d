"""woundflow: the fluidized growth-elasticity model of circular gap closure.

Simulate, verify, fit and analyze the radially symmetric moving-boundary model of
Wei, Jiang et al. (`eq:radial_system`, `eq:bc`). Typical use::

    import woundflow as wf
    ds = wf.simulate(wf.preset("control-fiber"), t_end=48)
    ds.attrs["closure_time"], ds.attrs["onset_time"]
"""

from __future__ import annotations

__version__ = "0.1.0"  # the only place the version is written (pyproject.toml reads it)

from woundflow.errors import DataFileError, ParameterError, SolverError, WoundflowError
from woundflow.params import PARAMETER_NAMES, PRESETS, Params, preset
from woundflow.solvers import simulate

#: Public names that live in heavier modules, imported on first use.
_LAZY = {
    "layer_model_points": "woundflow.analysis.material_points",
    "layers": "woundflow.analysis.layers",
    "decay_distances": "woundflow.analysis.layers",
    "simulate2d": "woundflow.solvers.twod",
    "explore": "woundflow.explorer",
    "fit": "woundflow.fitting.api",
    "sample_posterior": "woundflow.fitting.sampling",
    "sobol_indices": "woundflow.sensitivity",
}


def __getattr__(name: str):
    if name in _LAZY:
        import importlib

        return getattr(importlib.import_module(_LAZY[name]), name)
    raise AttributeError(f"module 'woundflow' has no attribute {name!r}")


__all__ = [
    "__version__",
    "layer_model_points",
    "layers",
    "decay_distances",
    "explore",
    "fit",
    "sample_posterior",
    "sobol_indices",
    "Params",
    "preset",
    "PRESETS",
    "PARAMETER_NAMES",
    "simulate",
    "simulate2d",
    "WoundflowError",
    "ParameterError",
    "DataFileError",
    "SolverError",
]
