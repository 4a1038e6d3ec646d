"""Figures of the paper, one function per figure, each returning a matplotlib Figure.

All figures share one publication style (:mod:`woundflow.plots.style`): labels with
units, greyscale-readable colour maps, vector output (save as PDF or SVG).

=================================  ==========================================================
:func:`layer_velocities`           layer velocities and sub-flows v_g, v_e, v_D (`Fig3`)
:func:`layer_kinematics`           layer radius and velocity over time (`Fig1` a, b)
:func:`velocity_profiles`          velocity in r/R(t) and in r (`Fig3S`)
:func:`decay_distance_comparison`  distances to 1/2, 1/3, 1/4 border velocity (`Fig1` c)
:func:`strain_rate_maps`           strain rates, elastic and fluidic parts (`Fig4`, `Fig5`)
:func:`strain_rate_profiles`       the same as profiles at chosen times
:func:`mechanical_state_maps`      strains, stresses, iso/deviatoric parts (`Fig4S`, `FigS5`)
:func:`mechanical_state_profiles`  the same as profiles at chosen times
:func:`compare_runs`               parameter sets side by side (`Fig7-ref`, `-beta`, `-eta`, `-kH`)
:func:`overview_figure`            one run at a glance (``woundflow simulate --plot``)
=================================  ==========================================================

:mod:`woundflow.plots.paper` lists the runs and figures of the paper (``woundflow figures``).
"""

from __future__ import annotations

from woundflow.plots.comparison import compare_runs
from woundflow.plots.fields import (
    mechanical_state_maps,
    mechanical_state_profiles,
    strain_rate_maps,
    strain_rate_profiles,
)
from woundflow.plots.layers import (
    decay_distance_comparison,
    layer_kinematics,
    layer_velocities,
    velocity_profiles,
)
from woundflow.plots.overview import overview_figure
from woundflow.plots.style import publication_style

__all__ = [
    "compare_runs",
    "decay_distance_comparison",
    "layer_kinematics",
    "layer_velocities",
    "mechanical_state_maps",
    "mechanical_state_profiles",
    "overview_figure",
    "publication_style",
    "strain_rate_maps",
    "strain_rate_profiles",
    "velocity_profiles",
]
