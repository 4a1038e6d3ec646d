"""What the explorer computes for one parameter set, without any web framework.

The page (:mod:`woundflow.explorer.page`) only moves these results into plots: one
:func:`compute` call runs the model (`eq:radial_system`, `eq:bc`) with
:func:`woundflow.simulate`, samples the paper's 10 layers (:func:`woundflow.layers`), and,
when layer data are loaded, evaluates the paper's fitting error exactly as ``woundflow fit``
does (:class:`woundflow.fitting.LayerObjective`, appendix `Sec.Fitting`). Failures are
kept as messages, so that the page can show them instead of a blank plot.
"""

from __future__ import annotations

import base64
import io
import math
import tempfile
import time as _time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np
import pandas as pd
import xarray as xr

from woundflow.errors import DataFileError, ParameterError, SolverError
from woundflow.params import PRESETS, Params, preset

__all__ = [
    "SliderSpec",
    "SLIDERS",
    "CHOICES",
    "DT_OUTPUT",
    "DEFAULT_T_END",
    "INTERACTIVE_CELLS",
    "LIVE_DT_OUTPUT",
    "Superseded",
    "ExplorerRun",
    "compute",
    "initial_values",
    "params_toml",
    "areal_rate_map",
    "subflows_at",
    "layer_velocities",
    "read_observations",
    "netcdf_bytes",
    "encode",
    "PRESET_NAMES",
]

#: The presets the page offers.
PRESET_NAMES: tuple[str, ...] = tuple(PRESETS)

#: Output interval of the explorer's runs (h); the tests simulate with the same value.
DT_OUTPUT = 0.25
#: Final time of a run that has not closed (h).
DEFAULT_T_END = 48.0
#: Fixed mesh of the live redraw while a slider moves (cells). The default run controls its
#: mesh to ``space_tol`` (issue 17; up to 240 cells and several runs, 0.2 to 1.5 s), too slow
#: for a redraw within 0.5 s; 48 cells cost 0.1 to 0.3 s here (benchmarks/bench_explorer.py)
#: and move the closure time by < 0.1 % on the presets. The page says which result it shows,
#: and the controlled run replaces this one once the sliders rest.
INTERACTIVE_CELLS = 48
#: Output interval of the live redraw (h). At 48 cells most of a run's cost is per output
#: frame (the nodal stretches, state checks and Dataset fields of every frame), so twice the
#: interval of :data:`DT_OUTPUT` halves the run (benchmarks/bench_explorer.py); the steps,
#: hence the closure time, do not depend on it. The controlled run keeps :data:`DT_OUTPUT`.
LIVE_DT_OUTPUT = 0.5


class Superseded(Exception):
    """Raised inside :func:`compute` when ``cancelled()`` turns true: the parameters moved on."""


class SliderSpec(NamedTuple):
    """A parameter slider: its range, step, and the range the paper's grid searches cover.

    ``start``/``end`` stay inside the physical range of CONVENTIONS.md (``beta``, ``zeta``,
    ``eta`` >= 0, ``k_h`` in [0, 1], ``r_out`` > r0); ``grid`` is the union of the paper's
    grid-search ranges (appendix `Sec.Fitting`), marked on the slider; None where the paper
    has no grid (``r_out``, which it does not state).
    """

    name: str
    label: str
    unit: str
    start: float
    end: float
    step: float
    grid: tuple[float, float] | None


_MODEL_SLIDERS: tuple[SliderSpec, ...] = (
    SliderSpec("beta", "β planar fluidity", "1/(μ h)", 0.0, 0.1, 0.001, (0.0, 0.05)),
    SliderSpec("zeta", "ζ thickness fluidity", "1/(μ h)", 0.0, 0.1, 0.001, (0.0, 0.05)),
    SliderSpec("eta", "η fiber modulus", "μ", 0.0, 150.0, 1.0, (10.0, 100.0)),
    SliderSpec("k_h", "k_H fiber dispersion", "–", 0.0, 1.0, 0.01, (0.3, 0.7)),
    SliderSpec("gamma", "γ growth rate", "1/h", 0.0, 0.06, 0.0005, (0.012, 0.036)),
    SliderSpec("r_out", "r_out outer boundary", "μm", 900.0, 4000.0, 10.0, None),
    # Not in the paper (0 there): the Young-Laplace line tension of the gap border.
    SliderSpec("border_tension", "τ border line tension", "μ μm", 0.0, 100.0, 1.0, None),
)

#: The sliders, in page order: every one whose parameter this version of ``Params`` has.
SLIDERS: tuple[SliderSpec, ...] = tuple(s for s in _MODEL_SLIDERS if s.name in Params.model_fields)

#: Parameters chosen from a list (name -> choices), where ``Params`` has them.
CHOICES: dict[str, tuple[str, ...]] = {
    name: choices for name, choices in (("fiber_law", ("paper", "tension-only")),) if name in Params.model_fields
}


def initial_values(preset_name: str, overrides: dict[str, Any] | None = None) -> dict[str, Any]:
    """Parameter values of a preset with optional overrides (validated as ``Params``).

    Raises:
        ParameterError: Unknown preset or an invalid override.
    """
    return preset(preset_name, **(overrides or {})).model_dump()


@dataclass
class ExplorerRun:
    """The explorer's result for one parameter set.

    Attributes:
        values: The parameter values asked for (valid or not).
        t_end: Final time (h).
        params: The validated parameters (None if invalid).
        ds: The simulation Dataset (None if it failed).
        layer_velocity: Inward velocity (um/h) of the paper's 10 layers, shape (10, time):
            the ``velocity`` column of :attr:`layers`, sampled alone (what the page draws).
        fit: ``LayerObjective``'s result (``error``, ``n_after_closure``, ...) when data are
            loaded, else None.
        message: Why the run or the error evaluation failed (the exception's text), else None.
        seconds: Wall time of :func:`compute` (s).
        n_cells: The fixed mesh asked for (:data:`INTERACTIVE_CELLS` for the live redraw), or
            None for the solver's default, the mesh controlled to ``space_tol``.
        dt_output: Output interval of the run (h).
    """

    values: dict[str, Any]
    t_end: float
    n_cells: int | None = None
    dt_output: float = DT_OUTPUT
    params: Params | None = None
    ds: xr.Dataset | None = None
    layer_velocity: np.ndarray | None = None
    fit: dict[str, float] | None = None
    message: str | None = None
    seconds: float = math.nan
    _layers: pd.DataFrame | None = field(default=None, repr=False)

    @property
    def layers(self) -> pd.DataFrame | None:
        """The simulated layer table (:func:`woundflow.layers`), None if failed; built on first use."""
        if self._layers is None and self.ds is not None:
            from woundflow.analysis.layers import layers

            self._layers = layers(self.ds)
        return self._layers

    @property
    def ok(self) -> bool:
        """True when the simulation succeeded."""
        return self.ds is not None

    @property
    def closure_time(self) -> float:
        """Closure time (h), NaN if not closed or failed."""
        return math.nan if self.ds is None else float(self.ds.attrs["closure_time"])

    @property
    def onset_time(self) -> float:
        """Constriction onset time (h), NaN if none or failed."""
        return math.nan if self.ds is None else float(self.ds.attrs["onset_time"])

    @property
    def interactive(self) -> bool:
        """True for a live redraw on the fixed interactive mesh, False for the controlled run."""
        return self.n_cells is not None

    @property
    def resolution(self) -> str:
        """What the page says about the result it shows (plain text)."""
        if self.interactive:
            return f"interactive resolution {self.n_cells} cells"
        if self.ds is None:  # not ok
            return "solver default (mesh controlled to space_tol)"
        tol = float(self.ds.attrs.get("space_tol", math.nan))
        cells = f" ({int(self.ds.attrs['n_cells'])} cells)"
        return f"converged within space_tol = {tol:g}{cells}" if math.isfinite(tol) else f"solver default{cells}"


def compute(
    values: dict[str, Any],
    t_end: float = DEFAULT_T_END,
    observations=None,
    n_cells: int | None = None,
    cancelled=None,
    dt_output: float = DT_OUTPUT,
) -> ExplorerRun:
    """Simulate one parameter set, sample its layers and (with data) the paper's error.

    Args:
        values: Parameter values (names of CONVENTIONS.md).
        t_end: Final time (h) if the gap has not closed before.
        observations: A :class:`~woundflow.fitting.LayerObservations`, or None.
        n_cells: A fixed mesh (the live redraw: :data:`INTERACTIVE_CELLS`) for the run and the
            error, or None for the solver's default (the mesh controlled to ``space_tol``, as
            ``woundflow simulate`` and ``woundflow fit`` run).
        cancelled: A callable checked after every output interval; when it returns True the
            run stops with :class:`Superseded` (the page's background run, overtaken by a newer
            slider position).
        dt_output: Output interval (h): :data:`DT_OUTPUT`, or :data:`LIVE_DT_OUTPUT` for the
            page's live redraw.

    Returns:
        An :class:`ExplorerRun`; a ``ParameterError`` or ``SolverError`` is caught and kept
        as its ``message`` (the type name first), so this never raises for bad parameters.

    Raises:
        Superseded: ``cancelled()`` turned true.
    """
    from woundflow.solvers import simulate

    started = _time.perf_counter()
    run = ExplorerRun(values=dict(values), t_end=float(t_end), n_cells=n_cells, dt_output=float(dt_output))
    resolution: dict[str, Any] = {} if n_cells is None else {"n_cells": int(n_cells)}
    progress = None
    if cancelled is not None:

        def progress(t: float, radius: float) -> None:
            if cancelled():
                raise Superseded

    try:
        run.params = Params(**values)
        run.ds = simulate(run.params, float(t_end), dt_output=run.dt_output, progress=progress, **resolution)
        run.layer_velocity = layer_velocities(run.ds)
        if observations is not None:
            from woundflow.fitting import LayerObjective

            if cancelled is not None and cancelled():
                raise Superseded
            # The same objective as `woundflow fit` (at the same resolution as the run shown).
            run.fit = LayerObjective(observations, n_cells=n_cells)(run.params.model_dump())
    except (ParameterError, SolverError) as exc:
        run.message = f"{type(exc).__name__}: {exc}"
    run.seconds = _time.perf_counter() - started
    return run


def layer_velocities(ds: xr.Dataset, n_layers: int = 10, thickness: float = 50.0) -> np.ndarray:
    """Inward velocity of the paper's layers, shape (n_layers, time): ``woundflow.layers``'s alone.

    The same model points and cubic splines in X as :func:`woundflow.layers` (`Sec.Fitting`),
    for the velocity only: a live redraw needs neither the other columns nor the table. With
    tension-only fibers the one spline is corrected at the kink I_k = 1, where the slope of v jumps
    (:func:`~woundflow.analysis.material_points.kink_correction`, the fits' sampling), so that the
    velocities stay second order in space there.

    Raises:
        ParameterError: The layers reach beyond the outer boundary (as :func:`woundflow.layers`).
    """
    from woundflow.analysis.material_points import layer_model_points, sample_at_material_points

    X_nodes = np.asarray(ds["X"].values, dtype=float)
    r0 = float(X_nodes[0])
    if r0 + int(n_layers) * float(thickness) > X_nodes[-1] * (1 + 1e-12):
        from woundflow.analysis.layers import layers

        layers(ds, n_layers, thickness)  # raises its ParameterError, which says why
    points = layer_model_points(r0, n_layers, thickness)
    from woundflow.analysis.layers import frame_kinks

    kinks = frame_kinks(ds, X_nodes)
    v = ds["v"].transpose("time", "X").values
    return -sample_at_material_points(X_nodes, v, points, kinks, method="subtract").T


def _toml_value(value: Any) -> str:
    if isinstance(value, str):
        return '"' + value.replace("\\", "\\\\").replace('"', '\\"') + '"'
    return repr(float(value))


def params_toml(params: Params, t_end: float = DEFAULT_T_END) -> str:
    """The parameters as a run configuration for ``woundflow simulate --config``.

    Every field of ``params`` is written (``closure_radius`` only when set), so the file
    reproduces the run without a preset.
    """
    lines = [
        "# woundflow run configuration, written by `woundflow explore`",
        "# run it with: woundflow simulate --config FILE",
        f"t_end = {_toml_value(t_end)}",
        "",
        "[params]",
    ]
    for name, value in params.model_dump().items():
        if value is not None:
            lines.append(f"{name} = {_toml_value(value)}")
    return "\n".join(lines) + "\n"


def areal_rate_map(ds: xr.Dataset, n_r: int = 240) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The areal rate dv/dr + v/r on a fixed (time, r) grid, NaN outside the tissue.

    Each output time's profile (on the moving material points r(t, X)) is interpolated
    linearly onto ``n_r`` radii from 0 to r_out; radii in the gap (r < R(t)) are NaN.

    Returns:
        ``(time, r, values)`` with ``values`` of shape (len(time), n_r).
    """
    t = np.asarray(ds["time"].values, dtype=float)
    r_nodes = np.asarray(ds["r"].values, dtype=float)
    rate = np.asarray(ds["areal_rate"].values, dtype=float)
    r_grid = np.linspace(0.0, float(ds.attrs["r_out"]), n_r)
    values = np.full((t.size, n_r), np.nan)
    for i in range(t.size):
        inside = (r_grid >= r_nodes[i, 0]) & (r_grid <= r_nodes[i, -1])
        values[i, inside] = np.interp(r_grid[inside], r_nodes[i], rate[i])
    return t, r_grid, values


def subflows_at(ds: xr.Dataset, time: float) -> dict[str, np.ndarray]:
    """Inward velocity and its sub-flows v_g, v_e, v_D against r at the output time nearest ``time``.

    Inward means -v (CONVENTIONS.md), so that the curves read like the paper's `Fig3`.

    Returns:
        ``{"time": t, "r": ..., "v": ..., "v_g": ..., "v_e": ..., "v_D": ...}`` (um, um/h).
    """
    times = np.asarray(ds["time"].values, dtype=float)
    i = _nearest(times, float(time))
    out: dict[str, Any] = {"time": float(times[i]), "r": np.asarray(ds["r"].values[i], dtype=float)}
    for name in ("v", "v_g", "v_e", "v_D"):
        out[name] = -np.asarray(ds[name].values[i], dtype=float)
    return out


def _nearest(times: np.ndarray, time: float) -> int:
    """Index of the output time nearest ``time`` (a tie goes to the later one, as ``ds.sel`` does)."""
    right = int(np.searchsorted(times, time))
    if right == 0:
        return 0
    if right == times.size:
        return times.size - 1
    return right - 1 if time - times[right - 1] < times[right] - time else right


def read_observations(content: bytes | str | Path, source: str = "data"):
    """Layer observations from a CSV file path or the bytes of an uploaded file.

    Raises:
        DataFileError: The file is not a valid layer table (CONVENTIONS.md) or has several
            conditions.
    """
    from woundflow.fitting import LayerObservations

    if isinstance(content, (str, Path)):
        return LayerObservations.read(content)
    try:
        table = pd.read_csv(io.BytesIO(content))
    except (ValueError, UnicodeDecodeError, pd.errors.ParserError) as exc:
        raise DataFileError(f"{source}: not a readable CSV file ({exc})") from None
    return LayerObservations.from_table(table, source)


def netcdf_bytes(ds: xr.Dataset) -> bytes:
    """The Dataset as the netCDF file ``woundflow simulate --out`` writes."""
    from woundflow.io.datasets import save_dataset

    with tempfile.TemporaryDirectory() as folder:
        path = save_dataset(ds, Path(folder) / "run.nc")
        return path.read_bytes()


def encode(content: bytes | str) -> str:
    """Base64 text of a download (what the page's JavaScript turns back into a file)."""
    raw = content.encode() if isinstance(content, str) else content
    return base64.b64encode(raw).decode("ascii")
