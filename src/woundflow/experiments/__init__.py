"""From microscope data to model inputs: cell tracks, PIV fields and gap borders.

* :mod:`~woundflow.experiments.tracks`: TrackMate / trackpy / CSV tracks -> the layer table
  of CONVENTIONS.md (paper `Fig1` a,b; `Fig1S` c,d);
* :mod:`~woundflow.experiments.piv`: PIVlab / OpenPIV / CSV velocity fields -> strain rates
  D = sym(grad v), their invariants and azimuthal averages (`Fig2`);
* :mod:`~woundflow.experiments.border`: gap mask stacks -> area, radius, circularity,
  closure time (`Fig1S` b);
* :mod:`~woundflow.experiments.synthetic`: tracks and PIV made from a simulation, to test
  the pipeline end to end;
* the figures are in :mod:`woundflow.plots.experiments`.
"""

from __future__ import annotations

from woundflow.experiments.border import border_metrics, read_mask_stack
from woundflow.experiments.piv import azimuthal_average, read_piv, strain_rates
from woundflow.experiments.synthetic import model_layer_velocities, model_profile, synthetic_piv, synthetic_tracks
from woundflow.experiments.tracks import PartialDataWarning, gap_from_mask, read_tracks, tracks_to_layers

__all__ = [
    "read_tracks",
    "tracks_to_layers",
    "gap_from_mask",
    "PartialDataWarning",
    "read_piv",
    "strain_rates",
    "azimuthal_average",
    "read_mask_stack",
    "border_metrics",
    "synthetic_tracks",
    "synthetic_piv",
    "model_layer_velocities",
    "model_profile",
]
