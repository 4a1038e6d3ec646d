"""Fitting the model to layer velocities (appendix `Sec.Fitting`).

- :mod:`~woundflow.fitting.objective`: observations, simulated layers, the paper's error,
  synthetic data.
- :mod:`~woundflow.fitting.search`: grid search on the sweep engine, refinement, model comparison.
- :mod:`~woundflow.fitting.uncertainty`: how sure a fit is.
- :mod:`~woundflow.fitting.plots`: figures of a fit.
"""

from woundflow.fitting.objective import (
    AFTER_CLOSURE_POLICIES,
    LayerObjective,
    LayerObservations,
    LayerSimulation,
    information_criteria,
    simulated_layer_velocities,
    synthesize,
)
from woundflow.fitting.plots import plot_fit, plot_landscape
from woundflow.fitting.search import (
    PAPER_GRIDS,
    FitResult,
    compare_fits,
    fit,
    paper_grid,
)
from woundflow.fitting.uncertainty import parameter_uncertainty

__all__ = [
    "LayerObservations",
    "LayerSimulation",
    "simulated_layer_velocities",
    "LayerObjective",
    "parameter_uncertainty",
    "FitResult",
    "fit",
    "compare_fits",
    "synthesize",
    "information_criteria",
    "PAPER_GRIDS",
    "paper_grid",
    "AFTER_CLOSURE_POLICIES",
    "plot_fit",
    "plot_landscape",
]
