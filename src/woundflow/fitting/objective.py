"""Layer observations, simulated layers and the paper's error (appendix `Sec.Fitting`).

The paper's error of a parameter set against measured inward layer velocities is

    E = sqrt( sum_{i, k} (v_i^k - v_i(t_k))^2 ),

the measured inward velocity v_i^k of layer i at data time t_k against the simulated
inward velocity of the layer's model point (the material point at the band's
area-weighted mean initial radius, :func:`~woundflow.analysis.material_points.layer_model_points`).

Simulations that close before the last data time: at data times after the simulated
closure the simulated inward velocity is taken as 0 (the gap has closed, the tissue
has stopped); such a fit is penalized by the velocities it cannot reproduce, and
``n_after_closure`` counts these data points. ``after_closure="reject"`` gives such
points an infinite error instead (they can never be the best).
"""

from __future__ import annotations

import hashlib
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np
import pandas as pd

from woundflow.analysis.material_points import (
    kink_correction,
    kink_positions,
    layer_model_points,
    sample_at_material_points,
    spline_weights,
)
from woundflow.errors import DataFileError, ParameterError
from woundflow.io.layers import read_layer_table, validate_layer_table
from woundflow.params import Params
from woundflow.sweeps.outcomes import onset_ratio, solver_options
from woundflow.validation import check_integer

__all__ = [
    "LayerObservations",
    "LayerSimulation",
    "simulated_layer_velocities",
    "LayerObjective",
    "information_criteria",
    "synthesize",
    "AFTER_CLOSURE_POLICIES",
]

#: What a simulation closing before a data time contributes there (see module doc).
AFTER_CLOSURE_POLICIES = ("zero", "reject")


# --------------------------------------------------------------------------------------
# observations and simulated layers
# --------------------------------------------------------------------------------------
@dataclass(frozen=True)
class LayerObservations:
    """Measured inward layer velocities, one entry per (layer, time).

    Attributes:
        layer: Layer number of each observation (1 = front).
        time: Data time (h).
        velocity: Inward velocity (um/h).
        radius: Measured layer radius (um), NaN where not given.
        source: Where the data came from (quoted in messages and ``fit.json``).
        sem: Standard error of each velocity (um/h, from a ``velocity_sem`` or ``sem``
            column, as ``woundflow tracks`` writes), None when the table has none.
    """

    layer: np.ndarray
    time: np.ndarray
    velocity: np.ndarray
    radius: np.ndarray
    source: str = "data"
    sem: np.ndarray | None = None

    @classmethod
    def from_table(cls, table: pd.DataFrame, source: str = "data", condition: str | None = None) -> LayerObservations:
        """Validate a layer table (CONVENTIONS.md) and keep one condition.

        Raises:
            DataFileError: Invalid table, or several conditions and none chosen.
        """
        table = validate_layer_table(table, source)
        if "condition" in table.columns:
            conditions = sorted(map(str, table["condition"].unique()))
            if condition is not None:
                table = table[table["condition"].astype(str) == condition]
                if table.empty:
                    raise DataFileError(
                        f"{source}: no rows with condition {condition!r}; conditions: {', '.join(conditions)}"
                    )
            elif len(conditions) > 1:
                raise DataFileError(f"{source}: several conditions ({', '.join(conditions)}); choose one (--condition)")
        elif condition is not None:
            raise DataFileError(f"{source}: no 'condition' column to select {condition!r} from")
        if not (table["time"].max() > 0):
            raise DataFileError(f"{source}: every data time is 0 h; need data at t > 0")
        radius = table["radius"].to_numpy(float) if "radius" in table.columns else np.full(len(table), np.nan)
        return cls(
            table["layer"].to_numpy(int),
            table["time"].to_numpy(float),
            table["velocity"].to_numpy(float),
            radius,
            source,
            _read_sem(table, source),
        )

    @classmethod
    def read(cls, path: str | Path, condition: str | None = None) -> LayerObservations:
        """Read a layer CSV (see :func:`woundflow.io.layers.read_layer_table`)."""
        table = read_layer_table(path)
        return cls.from_table(table, str(path), condition)

    @property
    def times(self) -> np.ndarray:
        """Distinct data times, increasing."""
        return np.unique(self.time)

    @property
    def n_layers(self) -> int:
        """Number of layers the data reaches (the highest layer number)."""
        return int(self.layer.max())

    def __len__(self) -> int:
        return int(self.velocity.size)

    def digest(self) -> str:
        """A hash of the data (recorded in the sweep store so a resume uses the same data)."""
        h = hashlib.sha1()
        for array in (self.layer.astype(np.int64), self.time, self.velocity):
            h.update(np.ascontiguousarray(array).tobytes())
        if self.sem is not None:
            h.update(np.ascontiguousarray(self.sem).tobytes())
        return h.hexdigest()[:16]

    def table(self) -> pd.DataFrame:
        """The observations as a layer table."""
        out = pd.DataFrame({"layer": self.layer, "time": self.time, "velocity": self.velocity})
        if np.isfinite(self.radius).any():
            out["radius"] = self.radius
        if self.sem is not None:
            out["velocity_sem"] = self.sem
        return out


#: Columns read as the standard error of each velocity, in this order of preference.
SEM_COLUMNS = ("velocity_sem", "sem")


def _read_sem(table: pd.DataFrame, source: str) -> np.ndarray | None:
    """The standard-error column of a validated layer table, checked (> 0, finite), or None."""
    column = next((c for c in SEM_COLUMNS if c in table.columns), None)
    if column is None:
        return None
    values = pd.to_numeric(table[column], errors="coerce").to_numpy(float)
    bad = np.flatnonzero(~(np.isfinite(values) & (values > 0)))
    if bad.size:
        row = int(bad[0])
        raise DataFileError(
            f"{source}: row {row + 1} (sorted by layer, time), column {column!r}: a standard "
            f"error must be a finite number > 0, got {table[column].iloc[row]!r} ({bad.size} such "
            "row(s)); drop the column or fit with --weights none"
        )
    return values


class LayerSimulation(NamedTuple):
    """Simulated kinematics of the layers' model points at requested times.

    Attributes:
        time: The requested times (h), shape (nt,).
        layer_X: Initial radii of the model points (um), shape (nl,).
        inward: Inward velocity -v at the model points (um/h), shape (nt, nl); NaN at
            times after closure.
        radius: Current radius of the model points (um), shape (nt, nl); NaN after closure.
        gap_radius: R(t) (um), shape (nt,); NaN after closure.
        closure_time: h, NaN if not closed by the last time.
        onset_time: First time with areal_rate < 0 (h), NaN if never.
        spatial_error_estimate: Estimated relative spatial error of the run (NaN on a fixed mesh).
    """

    time: np.ndarray
    layer_X: np.ndarray
    inward: np.ndarray
    radius: np.ndarray
    gap_radius: np.ndarray
    closure_time: float
    onset_time: float
    spatial_error_estimate: float = math.nan


def simulated_layer_velocities(
    params: Params,
    times: Sequence[float] | np.ndarray,
    n_layers: int = 10,
    thickness: float = 50.0,
    *,
    n_cells: int | None = None,
    tol: float | None = None,
    radius: bool = True,
    grading: float | None = None,
    space_tol: float | None = None,
) -> LayerSimulation:
    """Inward velocity of the layers' model points at the given times (`Sec.Fitting`).

    One run of the fast path ``woundflow.solvers.lagrangian.run(params, max(times),
    output_times=times)``; the velocity of layer i is v at its model point X_i
    (:func:`layer_model_points`), sampled with :func:`sample_at_material_points`;
    inward = -v. Times after closure are NaN. ``radius=False`` skips sampling the
    current radii (left NaN; the fit's error does not need them) and the solver's nodal
    stretches. ``grading``: the fixed mesh's grading (with ``n_cells``; default the solver's).

    Raises:
        SolverError: The simulation failed.
        ParameterError: No time > 0, or a negative time.
    """
    from woundflow.solvers.lagrangian import run

    with_radius = radius
    times = np.asarray(times, dtype=float)
    if times.size == 0 or not np.all(np.isfinite(times)) or times.min() < 0 or not (times.max() > 0):
        raise ParameterError("times must be finite, >= 0 h and include a time > 0")
    options = {
        **solver_options(n_cells, tol, space_tol=space_tol),
        **({} if grading is None else {"grading": float(grading)}),
    }
    kinked = _kinked(params)
    stretches: bool | np.ndarray = with_radius or (times if kinked else False)
    raw = run(params, float(times.max()), output_times=times, stretches=stretches, **options)
    X_points = layer_model_points(params.r0, n_layers, thickness)
    if X_points.max() > raw.X[-1]:
        raise ParameterError(f"{n_layers} layers of {thickness:g} um reach beyond r_out = {params.r_out:g} um")
    inward = np.full((times.size, X_points.size), np.nan)
    radii = np.full_like(inward, np.nan)
    gap = np.full(times.size, np.nan)
    if raw.time.size:
        closure = raw.closure_time
        usable = raw.time if math.isnan(closure) else raw.time[raw.time <= closure]
        rows = np.searchsorted(usable, times)
        rows = np.minimum(rows, max(usable.size - 1, 0))
        found = (usable.size > 0) & (usable[rows] == times) if usable.size else np.zeros(times.size, bool)
        if found.any():
            # Row by row with the spline's weight matrix: the same arithmetic as the grid
            # error (LayerObjective.bounded_error), so synthetic data reproduce it bitwise.
            weights = spline_weights(raw.X, X_points)
            if kinked:  # the same arithmetic as _ErrorAccumulator's across the kinks
                inward[found] = [
                    _inward_across_kinks(
                        weights, raw.X, X_points, raw.r[row], raw.v[row], raw.f_er[row], raw.f_eth[row], params.k_h
                    )
                    for row in rows[found]
                ]
            else:
                inward[found] = [-(weights @ raw.v[row]) for row in rows[found]]
            if with_radius:
                radii[found] = sample_at_material_points(raw.X, raw.r[rows[found]], X_points)
            gap[found] = raw.r[rows[found], 0]
    return LayerSimulation(
        times,
        X_points,
        inward,
        radii,
        gap,
        float(raw.closure_time),
        float(raw.onset_time),
        float(raw.spatial_error_estimate),
    )


def _kinked(params: Params) -> bool:
    """Whether v's slope jumps inside the tissue (the tension-only fibers' kink I_k = 1): the layer
    velocities are then sampled across it (:func:`_inward_across_kinks`)."""
    return params.tension_only and params.eta > 0.0


def _inward_across_kinks(
    weights: np.ndarray,
    X: np.ndarray,
    X_points: np.ndarray,
    r: np.ndarray,
    v: np.ndarray,
    f_er: np.ndarray,
    f_eth: np.ndarray,
    k_h: float,
) -> np.ndarray:
    """Inward velocity at ``X_points`` of one frame with tension-only fibers: the mesh's one spline
    (``weights``) corrected at the frame's kinks (:func:`~woundflow.analysis.material_points.kink_positions`,
    :func:`~woundflow.analysis.material_points.kink_correction`), so that it stays second order there."""
    kinks = kink_positions(X, r, f_er, f_eth, k_h)
    return -(weights @ v + kink_correction(X, v, X_points, kinks, weights))


class _ErrorAccumulator:
    """Stop hook of :meth:`LayerObjective.bounded_error`: the squared residuals, data time by data time.

    With ``k_h`` (tension-only fibers) it takes the frames' nodal stretches (``takes_stretches``) and
    samples across the kinks (:func:`_inward_across_kinks`); otherwise the mesh's one spline."""

    def __init__(self, blocks: tuple, X_points: np.ndarray, prune_above: float, k_h: float | None = None) -> None:
        self.blocks = blocks  # per data time: (observed velocities, their layer indices, 1 / their weight)
        self.X_points = X_points
        self.prune_above = prune_above
        self.k_h = k_h
        self.takes_stretches = k_h is not None
        self.n_done = 0
        self.squares = 0.0
        self.stopped = False
        self._weights: np.ndarray | None = None
        self.inward: list[np.ndarray] | None = None  # set to a list to keep each data time's simulated velocities

    def __call__(
        self,
        t: float,
        X: np.ndarray,
        r: np.ndarray,
        v: np.ndarray,
        f_er: np.ndarray | None = None,
        f_eth: np.ndarray | None = None,
    ) -> bool:
        if self._weights is None:
            self._weights = spline_weights(X, self.X_points)
        velocity, layer, scale = self.blocks[self.n_done]
        if self.k_h is None:
            every = -(self._weights @ v)
        else:
            assert f_er is not None and f_eth is not None
            every = _inward_across_kinks(self._weights, X, self.X_points, r, v, f_er, f_eth, self.k_h)
        if self.inward is not None:
            self.inward.append(every)
        simulated = every[layer]
        residual = (velocity - np.where(np.isfinite(simulated), simulated, 0.0)) * scale
        self.squares += float(np.dot(residual, residual))
        self.n_done += 1
        self.stopped = math.sqrt(self.squares) > self.prune_above
        return self.stopped

    def add_after_closure(self) -> int:
        """The next data time is after the closure: simulated velocity 0. Returns its count."""
        velocity, _, scale = self.blocks[self.n_done]
        if self.inward is not None:
            self.inward.append(np.zeros(self.X_points.size))
        residual = velocity * scale
        self.squares += float(np.dot(residual, residual))
        self.n_done += 1
        return velocity.size


@dataclass(frozen=True, eq=False)
class LayerObjective:
    """The paper's error of one parameter set against layer observations (a point function).

    Picklable, so that the sweep engine can run it in worker processes or on Dask.

    Attributes:
        observations: The data.
        thickness: Layer width (um).
        after_closure: ``"zero"`` or ``"reject"`` (see the module doc).
        n_cells, tol: Solver resolution and tolerance (None: defaults).
        grading: Grading of the fixed mesh of ``n_cells`` (None: the solver's default); e.g.
            the controlled runs' :data:`~woundflow.solvers.adaptivity.ADAPTIVE_GRADING` for a
            mesh chosen by the error control (:func:`woundflow.fitting.sampling.choose_mesh`).
        space_tol: Tolerance of the controlled mesh's spatial error estimate (None: the solver's).
        weights: The grid error's weights (:meth:`bounded_error`, ``__call__``): ``"none"``,
            the paper's error, or ``"sem"``: each residual divided by its standard error
            (the data's ``velocity_sem``), i.e. sqrt(chi^2). :meth:`residuals` stay unweighted
            (:class:`~woundflow.fitting.likelihood.GaussianLikelihood` weights them itself).
    """

    observations: LayerObservations
    thickness: float = 50.0
    after_closure: str = "zero"
    n_cells: int | None = None
    tol: float | None = None
    weights: str = "none"
    grading: float | None = None
    space_tol: float | None = None
    _index: tuple = field(init=False, repr=False, compare=False)
    _blocks: tuple = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        if self.after_closure not in AFTER_CLOSURE_POLICIES:
            raise ParameterError(
                f"after_closure must be one of {', '.join(AFTER_CLOSURE_POLICIES)}, got {self.after_closure!r}"
            )
        times = self.observations.times
        t_index, l_index = np.searchsorted(times, self.observations.time), self.observations.layer - 1
        object.__setattr__(self, "_index", (t_index, l_index))
        if self.weights not in ("none", "sem"):
            raise ParameterError(f"weights must be 'none' or 'sem', got {self.weights!r}")
        if self.weights == "sem" and self.observations.sem is None:
            raise DataFileError(f"{self.observations.source}: weights 'sem' need a velocity_sem column")
        velocity = self.observations.velocity
        sem = self.observations.sem
        scale = np.ones_like(velocity) if self.weights == "none" or sem is None else np.asarray(1.0 / sem)
        object.__setattr__(
            self,
            "_blocks",
            tuple((velocity[t_index == k], l_index[t_index == k], scale[t_index == k]) for k in range(times.size)),
        )

    def simulate(self, params: Params, radius: bool = True) -> LayerSimulation:
        """The simulated layers at the data times."""
        return simulated_layer_velocities(
            params,
            self.observations.times,
            self.observations.n_layers,
            self.thickness,
            n_cells=self.n_cells,
            tol=self.tol,
            radius=radius,
            grading=self.grading,
            space_tol=self.space_tol,
        )

    def residuals_of(self, sim: LayerSimulation) -> tuple[np.ndarray, int]:
        """Residuals v_i^k - v_i(t_k) per observation, and the count after closure."""
        t_index, l_index = self._index
        simulated = sim.inward[t_index, l_index]
        after = ~np.isfinite(simulated)
        simulated = np.where(after, 0.0, simulated)
        return self.observations.velocity - simulated, int(after.sum())

    def residuals(self, params: Mapping[str, float] | Params) -> np.ndarray:
        """Residual vector at ``params`` (``reject`` policy: inf where closed early)."""
        p = params if isinstance(params, Params) else Params(**params)
        res, n_after = self.residuals_of(self.simulate(p, radius=False))
        if n_after and self.after_closure == "reject":
            return np.full(res.shape, np.inf)
        return res

    def __call__(self, params: dict[str, float]) -> dict[str, float]:
        return self.bounded_error(params)

    def bounded_error(
        self, params: Mapping[str, float], prune_above: float = math.inf, inward: list[np.ndarray] | None = None
    ) -> dict[str, float]:
        """The paper's error of a grid point, or a lower bound of it once that exceeds ``prune_above``.

        One simulation with the data times as output times; a stop hook adds each data
        time's squared residuals as the solver passes it (time after time, within a time
        in data order) and stops the run as soon as the square root of the partial sum S_k
        is > ``prune_above``. The partial sum is a true lower bound: a floating-point sum of
        non-negative terms never decreases, and the steps up to a data time do not depend
        on later ones (``lagrangian.run(stop=...)``), so an unstopped run reaches a sum >= S_k
        bitwise. With ``prune_above`` = inf (the default, and ``__call__``) nothing stops:
        the exact error, computed by the same code as a pruned search's. ``inward``, a list,
        receives the simulated inward velocities of every layer at each data time passed (0
        after the closure), the same numbers the error is made of.

        Returns:
            ``error`` (NaN if pruned), ``error_lower_bound`` (= ``error`` if not pruned),
            ``pruned_at`` (the data time (h) after which the run stopped, NaN if not pruned),
            ``simulated_time`` (h), ``closure_time``, ``onset_time``, ``onset_ratio``,
            ``n_after_closure`` (NaN if pruned: not reached).

        Raises:
            SolverError: The simulation failed before it could stop.
            ParameterError: The layers reach beyond ``r_out``.
        """
        from woundflow.solvers.lagrangian import run

        times = self.observations.times
        p = params if isinstance(params, Params) else Params(**params)
        X_points = layer_model_points(p.r0, self.observations.n_layers, self.thickness)
        if X_points.max() > p.r_out:
            raise ParameterError(
                f"{self.observations.n_layers} layers of {self.thickness:g} um reach beyond r_out = {p.r_out:g} um"
            )
        # A controlled mesh (n_cells None, issue 17) is chosen from whole runs: no early stop there.
        fixed_mesh = self.n_cells is not None
        kinked = _kinked(p)
        hook = _ErrorAccumulator(
            self._blocks, X_points, float(prune_above) if fixed_mesh else math.inf, p.k_h if kinked else None
        )
        hook.inward = inward
        raw = run(
            p,
            float(times.max()),
            output_times=times,
            stop=hook if fixed_mesh else None,
            stretches=times if kinked else False,  # the kinks' positions need the frames' stretches
            **solver_options(self.n_cells, self.tol, space_tol=self.space_tol),
            **({} if self.grading is None else {"grading": float(self.grading)}),
        )
        closed = not math.isnan(raw.closure_time)
        nan = math.nan
        if hook.stopped:
            stopped = float(times[hook.n_done - 1])
            return {
                "error": nan,
                "error_lower_bound": math.sqrt(hook.squares),
                "pruned_at": stopped,
                "simulated_time": stopped,
                "closure_time": nan,
                "onset_time": nan,
                "onset_ratio": nan,
                "n_after_closure": nan,
                "spatial_error_estimate": nan,
            }
        n_after = 0
        for k in range(hook.n_done, times.size):  # frames the hook did not see, then after the closure
            row = int(np.searchsorted(raw.time, times[k]))
            if row < raw.time.size and raw.time[row] == times[k] and not (closed and times[k] > raw.closure_time):
                hook(times[k], raw.X, raw.r[row], raw.v[row], raw.f_er[row], raw.f_eth[row])
            else:
                n_after += hook.add_after_closure()
        error = math.inf if (n_after and self.after_closure == "reject") else math.sqrt(hook.squares)
        return {
            "error": error,
            "error_lower_bound": error,
            "pruned_at": nan,
            "simulated_time": float(raw.closure_time) if closed else float(times.max()),
            "closure_time": float(raw.closure_time),
            "onset_time": float(raw.onset_time),
            "onset_ratio": onset_ratio(raw.onset_time, raw.closure_time),
            "n_after_closure": float(n_after),
            "spatial_error_estimate": float(raw.spatial_error_estimate),
        }

    def spec(self) -> dict[str, Any]:
        """What the errors depend on besides the parameters (checked on resume)."""
        return {
            "data": self.observations.digest(),
            "n_observations": len(self.observations),
            "thickness": self.thickness,
            "after_closure": self.after_closure,
            "n_cells": self.n_cells,
            "tol": self.tol,
            **({"weights": "sem"} if self.weights == "sem" else {}),
            **({} if self.grading is None else {"grading": float(self.grading)}),
            **({"space_tol": self.space_tol} if self.space_tol is not None else {}),
        }


def information_criteria(error: float, n_observations: int, n_free: int) -> dict[str, float]:
    """AIC and BIC of a least-squares fit with Gaussian errors of unknown variance.

    With RSS = error^2: AIC = n ln(RSS/n) + 2k, BIC = n ln(RSS/n) + k ln n (k free
    parameters, n observations). Lower is better; compare models on the same data.
    """
    n, k = int(n_observations), int(n_free)
    rss = max(float(error) ** 2, 1e-300) if math.isfinite(error) else math.inf
    base = n * math.log(rss / n) if math.isfinite(rss) else math.inf
    return {"aic": base + 2 * k, "bic": base + k * math.log(n)}


# --------------------------------------------------------------------------------------
# synthetic data
# --------------------------------------------------------------------------------------
def synthesize(
    params: Params,
    times: Sequence[float] | np.ndarray,
    *,
    noise: float = 0.0,
    seed: int = 0,
    n_layers: int = 10,
    thickness: float = 50.0,
    condition: str | None = None,
    n_cells: int | None = None,
    tol: float | None = None,
) -> pd.DataFrame:
    """Layer data from a simulation plus Gaussian noise, to test fitting.

    The velocities are exactly what :func:`fit` simulates (:func:`simulated_layer_velocities`
    at the same times), plus independent normal noise of standard deviation ``noise``
    (um/h) on each velocity, drawn by ``numpy.random.default_rng(seed)`` in (layer, time)
    order; radii are noise-free. Times after the simulated closure are left out.

    Returns:
        A layer table (``layer``, ``time``, ``velocity``, ``radius``, [``condition``]).
    """
    if not (noise >= 0) or not math.isfinite(noise):
        raise ParameterError(f"noise must be a finite standard deviation >= 0 um/h, got {noise!r}")
    times = np.unique(np.asarray(times, dtype=float))
    sim = simulated_layer_velocities(params, times, n_layers, thickness, n_cells=n_cells, tol=tol)
    rng = np.random.default_rng(check_integer(seed, "seed (--seed)", minimum=0))
    rows = []
    for layer in range(n_layers):
        for k, t in enumerate(times):
            if not np.isfinite(sim.inward[k, layer]):
                continue
            rows.append(
                {
                    "layer": layer + 1,
                    "time": float(t),
                    "velocity": float(sim.inward[k, layer]),
                    "radius": float(sim.radius[k, layer]),
                }
            )
    table = pd.DataFrame(rows)
    if noise > 0:
        table["velocity"] = table["velocity"] + rng.normal(0.0, noise, len(table))
    if condition is not None:
        table["condition"] = condition
    return validate_layer_table(table, "synthetic data")
