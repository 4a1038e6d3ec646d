"""The simulations and figures of the paper, as data (what ``woundflow figures`` draws).

:data:`PAPER_RUNS` names every simulation behind a figure of the paper: the calibrated
presets (tables `tab:fiber-reinforcement`, `tab:no-fiber-reinforcement`), the reference
case of the parameter study (`Fig7-ref`) and the pairs its captions compare (`Fig7-beta`,
`Fig7-eta`, `Fig7-kH`, all on the reference case). :data:`PAPER_FIGURES` says which
function draws which paper figure from which runs; :func:`run_figures` is the set for a
single run.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator, Mapping
from dataclasses import dataclass, field
from typing import Any

import pandas as pd
import xarray as xr
from matplotlib.figure import Figure

from woundflow import plots
from woundflow.params import Params, preset

__all__ = [
    "RunSpec",
    "FigureSpec",
    "PAPER_RUNS",
    "PAPER_FIGURES",
    "paper_params",
    "paper_figures",
    "run_figures",
    "SINGLE_RUN_FIGURES",
]


@dataclass(frozen=True)
class RunSpec:
    """A simulation of the paper: a preset with overrides and the label its figures use."""

    preset: str
    label: str
    overrides: dict[str, float] = field(default_factory=dict)

    def params(self) -> Params:
        """The validated parameters of this run."""
        return preset(self.preset, **self.overrides)


@dataclass(frozen=True)
class FigureSpec:
    """A figure of the paper: output name, paper label, drawing function and runs."""

    name: str
    paper: str
    runs: tuple[str, ...]
    draw: Callable[..., Figure]
    takes_data: bool = False
    options: dict[str, Any] = field(default_factory=dict)


PAPER_RUNS: dict[str, RunSpec] = {
    "control-fiber": RunSpec("control-fiber", "control, with fibers"),
    "treated-fiber": RunSpec("treated-fiber", "treated, with fibers"),
    "control-nofiber": RunSpec("control-nofiber", "control, no fibers"),
    "treated-nofiber": RunSpec("treated-nofiber", "treated, no fibers"),
    "reference": RunSpec("reference", "reference"),
    "beta-0": RunSpec("reference", "β = 0", {"beta": 0.0}),
    "beta-0.03": RunSpec("reference", "β = 0.03", {"beta": 0.03}),
    "eta-0": RunSpec("reference", "η = 0", {"eta": 0.0}),
    "eta-50": RunSpec("reference", "η = 50", {"eta": 50.0}),
    "kH-0.2": RunSpec("reference", "$k_H$ = 0.2", {"k_h": 0.2}),
    "kH-0.8": RunSpec("reference", "$k_H$ = 0.8", {"k_h": 0.8}),
}

_FIBER = ("control-fiber", "treated-fiber")
_NOFIBER = ("control-nofiber", "treated-nofiber")

PAPER_FIGURES: tuple[FigureSpec, ...] = (
    FigureSpec("Fig1c-decay-distances", "Fig1 c", _FIBER, plots.decay_distance_comparison, takes_data=True),
    FigureSpec("Fig1ab-layer-kinematics", "Fig1 a, b (simulated)", _FIBER, plots.layer_kinematics, takes_data=True),
    FigureSpec("Fig3-layer-velocities", "Fig3", _FIBER, plots.layer_velocities),
    FigureSpec("Fig3S-velocity-profiles", "Fig3S", _FIBER, plots.velocity_profiles, takes_data=True),
    FigureSpec("Fig4-strain-rate-maps", "Fig4", _FIBER, plots.strain_rate_maps),
    FigureSpec("Fig4-strain-rate-profiles", "Fig4 (profiles)", _FIBER, plots.strain_rate_profiles),
    FigureSpec("Fig4S-mechanical-state-maps", "Fig4S", _FIBER, plots.mechanical_state_maps),
    FigureSpec("Fig4S-mechanical-state-profiles", "Fig4S (profiles)", _FIBER, plots.mechanical_state_profiles),
    FigureSpec("Fig5-strain-rate-maps", "Fig5", _NOFIBER, plots.strain_rate_maps),
    FigureSpec("Fig5-strain-rate-profiles", "Fig5 (profiles)", _NOFIBER, plots.strain_rate_profiles),
    FigureSpec("FigS5-mechanical-state-maps", "FigS5", _NOFIBER, plots.mechanical_state_maps),
    FigureSpec("FigS5-mechanical-state-profiles", "FigS5 (profiles)", _NOFIBER, plots.mechanical_state_profiles),
    FigureSpec("Fig7-ref", "Fig7-ref", ("reference",), plots.compare_runs),
    FigureSpec("Fig7-beta", "Fig7-beta", ("beta-0", "beta-0.03"), plots.compare_runs),
    FigureSpec("Fig7-eta", "Fig7-eta", ("eta-0", "eta-50"), plots.compare_runs),
    FigureSpec("Fig7-kH", "Fig7-kH", ("kH-0.2", "kH-0.8"), plots.compare_runs),
)

#: The figures of one run (``woundflow figures --preset``): (name, function, takes data,
#: the paper figure of the same kind).
SINGLE_RUN_FIGURES: tuple[tuple[str, Callable[..., Figure], bool, str], ...] = (
    ("decay-distances", plots.decay_distance_comparison, True, "Fig1 c"),
    ("layer-kinematics", plots.layer_kinematics, True, "Fig1 a, b"),
    ("layer-velocities", plots.layer_velocities, False, "Fig3"),
    ("velocity-profiles", plots.velocity_profiles, True, "Fig3S"),
    ("strain-rate-maps", plots.strain_rate_maps, False, "Fig4 / Fig5"),
    ("strain-rate-profiles", plots.strain_rate_profiles, False, "Fig4 / Fig5 (profiles)"),
    ("mechanical-state-maps", plots.mechanical_state_maps, False, "Fig4S / FigS5"),
    ("mechanical-state-profiles", plots.mechanical_state_profiles, False, "Fig4S / FigS5 (profiles)"),
    ("overview", plots.compare_runs, False, "Fig7-ref"),
)


def paper_params() -> dict[str, Params]:
    """Parameters of every run in :data:`PAPER_RUNS`."""
    return {name: spec.params() for name, spec in PAPER_RUNS.items()}


def _condition(run_name: str) -> str:
    return run_name.split("-")[0]


def paper_figures(
    runs: Mapping[str, xr.Dataset], data: Mapping[str, pd.DataFrame] | None = None
) -> Iterator[tuple[FigureSpec, Figure]]:
    """Draw every figure of :data:`PAPER_FIGURES`, one at a time (close each after use).

    Args:
        runs: Datasets keyed by the names of :data:`PAPER_RUNS` (all that the figures use).
        data: Optional measured layer tables keyed by condition (``"control"``, ``"treated"``);
            drawn over the simulations in the figures that take data.

    Yields:
        (spec, figure) pairs.
    """
    for spec in PAPER_FIGURES:
        missing = [name for name in spec.runs if name not in runs]
        if missing:
            raise KeyError(f"{spec.name} needs the run(s) {', '.join(missing)}")
        selected = {PAPER_RUNS[name].label: runs[name] for name in spec.runs}
        kwargs = dict(spec.options)
        if spec.takes_data and data:
            matched = {PAPER_RUNS[name].label: data[_condition(name)] for name in spec.runs if _condition(name) in data}
            if matched:
                kwargs["data"] = matched
        yield spec, spec.draw(selected, **kwargs)


def run_figures(ds: xr.Dataset, label: str, data: pd.DataFrame | None = None) -> Iterator[tuple[str, Figure]]:
    """Draw the whole set of figures for one run.

    Args:
        ds: The simulation Dataset.
        label: Its label in titles and legends.
        data: Optional measured layer table drawn over the simulation.

    Yields:
        (name, figure) pairs.
    """
    for name, draw, takes_data, _ in SINGLE_RUN_FIGURES:
        kwargs = {"data": {label: data}} if (takes_data and data is not None) else {}
        yield name, draw({label: ds}, **kwargs)
