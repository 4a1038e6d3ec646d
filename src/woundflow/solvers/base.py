"""The solver contract: what every method of the radial problem supplies, and what they share.

A method (Lagrangian, Eulerian, linear, ...) supplies only

* its **options** (:attr:`SolverMethod.options`: name -> default) and their value checks
  (:meth:`SolverMethod.check`),
* its **state and step**: :meth:`SolverMethod.start` returns a :class:`Stepper`, an object
  holding the state of one run that can :meth:`~Stepper.advance` to a time (stopping early at
  closure), report the current :meth:`~Stepper.frame` on its material points ``X`` and its
  :meth:`~Stepper.outcomes` (onset, closure, step counts),
* its **fields**: :meth:`SolverMethod.fields` turns the recorded frames into the Dataset
  (default: :func:`woundflow.fields.build_dataset`, the nonlinear fields of `eq:radial_system`).

This module does the rest, once for every method (the model is py-pde's ``SolverBase`` and
``Controller``): the registry (:data:`METHODS`, :func:`register_method`), the option check
(:func:`check_options`: a :class:`~woundflow.errors.ParameterError` naming the bad option and
listing the method's options), the output times (:func:`output_times`: one behaviour, a time
beyond ``t_end`` is an error), progress reporting (:func:`progress_tracker`), the time loop
over the output times (:func:`integrate`), the onset interpolation (:func:`crossing_fraction`)
and the Dataset attributes (:func:`dataset_attrs`).

Adding a method::

    @register_method
    class MyMethod(SolverMethod):
        name = "mine"
        options = {"n_cells": 64, "dt": 0.1}

        def check(self, options):          # optional: raise ParameterError on bad values
            ...
            return options

        def start(self, params, t_end, options) -> Stepper:
            return MyStepper(params, **options)

after which ``woundflow.simulate(params, method="mine", dt=0.05)`` and the fast path
``woundflow.solvers.base.run("mine", params, ...)`` work, with the shared options
``output_times``, ``dt_output`` and ``progress``. The module defining the method must be
imported by :func:`load_methods`.
"""

from __future__ import annotations

import abc
import contextlib
import math
import time as _time
from collections.abc import Callable, Iterator, Sequence
from typing import Any, ClassVar, NamedTuple

import numpy as np
import xarray as xr

from woundflow.errors import ParameterError
from woundflow.params import Params
from woundflow.solvers.state import check_state, kernel_failure
from woundflow.validation import MAX_ELEMENTS, MAX_OUTPUT_FRAMES, check_number, check_size

__all__ = [
    "RawRun",
    "Stepper",
    "SolverMethod",
    "METHODS",
    "register_method",
    "load_methods",
    "get_method",
    "check_options",
    "output_times",
    "progress_tracker",
    "crossing_fraction",
    "integrate",
    "run_stepper",
    "dataset_attrs",
    "run",
    "simulate",
    "COMMON_OPTIONS",
    "Frame",
]

#: Options every method takes (handled here, not by the method).
COMMON_OPTIONS = ("output_times", "dt_output", "progress")

ProgressCallback = Callable[[float, float], None]
#: ``stop(t, X, r, v) -> bool``: end a run after this output-time frame (see :func:`integrate`); one
#: with a true attribute ``takes_stretches`` is called as ``stop(t, X, r, v, f_er, f_eth)``.
StopCallback = Callable[..., bool]
#: One recorded state: (r, v, f_er, f_eth) at the material points X.
Frame = tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]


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


class Stepper(abc.ABC):
    """The state of one run of a method, and its step.

    Attributes:
        X: Material points (initial radii, um) on which :meth:`frame` gives the fields.
    """

    X: np.ndarray

    #: Whether :func:`integrate` checks the state after each interval
    #: (:func:`woundflow.solvers.state.check_state`); off for linearized models, whose
    #: small-deformation fields may leave the nonlinear model's range by design.
    state_checks: ClassVar[bool] = True

    @property
    @abc.abstractmethod
    def t(self) -> float:
        """Current time (h)."""

    @property
    @abc.abstractmethod
    def R(self) -> float:
        """Current front radius (um)."""

    @abc.abstractmethod
    def advance(self, t_target: float) -> bool:
        """Integrate to ``t_target`` (h), or to closure if that comes first; True at closure.

        Raises:
            SolverError: The integration failed (the message says when and why).
        """

    @abc.abstractmethod
    def frame(self) -> Frame:
        """Fields ``(r, v, f_er, f_eth)`` at the material points :attr:`X` now."""

    def kinematics(self) -> tuple[np.ndarray, np.ndarray]:
        """``(r, v)`` now, as in :meth:`frame` (a method may skip the stretches' cost)."""
        r, v, _, _ = self.frame()
        return r, v

    def checked_stretches(self) -> tuple[np.ndarray, np.ndarray]:
        """Elastic stretches ``(f_er, f_eth)`` that the state checks test when no frame's
        stretches are recorded (``stretches=False``); default: the frame's. A method may
        return cheaper ones that show the same degeneracy (e.g. its elements')."""
        _, _, f_er, f_eth = self.frame()
        return f_er, f_eth

    @abc.abstractmethod
    def outcomes(self) -> dict[str, Any]:
        """``closure_time``, ``onset_time``, ``onset_X``, ``onset_radius``, ``n_steps``, and any
        other field of :class:`RawRun` the method reports (``n_rejected``, ``max_equilibrium_residual``)."""


class SolverMethod(abc.ABC):
    """A registered method: its options, its stepper and its fields (see the module docstring)."""

    #: Name under which :func:`simulate` finds the method.
    name: ClassVar[str]
    #: Its numerical options and their defaults (the only options it accepts besides COMMON_OPTIONS).
    options: ClassVar[dict[str, Any]]

    def check(self, options: dict[str, Any]) -> dict[str, Any]:
        """Validate the values of the merged options; return them (possibly normalized).

        Raises:
            ParameterError: A value is out of range (the message names the option).
        """
        return options

    @abc.abstractmethod
    def start(self, params: Params, t_end: float, options: dict[str, Any]) -> Stepper:
        """The initial state (t = 0) of a run with checked ``options``."""

    def settings(self, options: dict[str, Any]) -> dict[str, Any]:
        """Numerical settings recorded in the Dataset attributes (default: the scalar options)."""
        out: dict[str, Any] = {}
        for key, value in options.items():
            if isinstance(value, bool):
                out[key] = int(value)
            elif isinstance(value, (int, float, str)):
                out[key] = value
        return out

    def fields(self, params: Params, raw: RawRun, attrs: dict[str, Any]) -> xr.Dataset:
        """The Dataset of a run (default: :func:`woundflow.fields.build_dataset`)."""
        from woundflow.fields import build_dataset

        return build_dataset(raw.time, raw.X, raw.r, raw.v, raw.f_er, raw.f_eth, params, attrs)


#: name -> registered method
METHODS: dict[str, SolverMethod] = {}


def register_method(cls: type[SolverMethod]) -> type[SolverMethod]:
    """Class decorator registering a :class:`SolverMethod` under its ``name``."""
    METHODS[cls.name] = cls()
    return cls


def load_methods() -> None:
    """Import the modules that register the methods (not at import time: keeps ``import woundflow`` cheap)."""
    from woundflow.solvers import eulerian, lagrangian, linear, twod  # noqa: F401


def get_method(name: str) -> SolverMethod:
    """The registered method ``name``.

    Raises:
        ParameterError: No method has that name (the message lists them).
    """
    load_methods()
    if name not in METHODS:
        raise ParameterError(f"unknown method {name!r}; choose one of {', '.join(sorted(METHODS))}")
    return METHODS[name]


def check_options(method: SolverMethod, options: dict[str, Any]) -> dict[str, Any]:
    """Merge ``options`` into the method's defaults and check them.

    Raises:
        ParameterError: An option the method does not have (named, with the list of its
            options), or a bad value.
    """
    unknown = sorted(set(options) - set(method.options))
    if unknown:
        known = ", ".join([*method.options, *COMMON_OPTIONS])
        raise ParameterError(
            f"unknown solver option(s) {', '.join(unknown)} for method {method.name!r}; its options: {known}"
        )
    return method.check({**method.options, **options})


def output_times(t_end: float, times: Sequence[float] | np.ndarray | None = None, dt_output: float = 0.5) -> np.ndarray:
    """The output times of a run: ``times`` checked, or every ``dt_output`` from 0 (and ``t_end``).

    Raises:
        ParameterError: ``t_end`` not finite and > 0, ``dt_output`` not > 0, or ``times`` not
            finite, >= 0, strictly increasing and <= ``t_end``.
    """
    t_end = check_number(t_end, "t_end", minimum=0.0, lo_open=True, unit="h")
    if times is None:
        dt_output = check_number(dt_output, "dt_output", minimum=0.0, lo_open=True, unit="h")
        check_size(
            t_end / dt_output + 1.0,
            "output frames",
            MAX_OUTPUT_FRAMES,
            f"t_end / dt_output = {t_end:g} h / {dt_output:g} h",
        )
        n_out = int(math.floor(t_end / dt_output + 1e-9))
        grid = np.arange(n_out + 1) * dt_output
        return np.append(grid, t_end) if n_out * dt_output < t_end - 1e-9 else grid
    check_size(float(np.size(times)), "output frames", MAX_OUTPUT_FRAMES, f"output_times ({np.size(times)} values)")
    out = np.asarray(times, dtype=float).ravel()
    if out.size and (np.any(~np.isfinite(out)) or out[0] < 0 or np.any(np.diff(out) <= 0)):
        raise ParameterError("output_times must be finite, >= 0 h and strictly increasing")
    if out.size and out[-1] > t_end + 1e-12:
        raise ParameterError(f"output_times must not exceed t_end = {t_end:g} h, got {out[-1]:g} h")
    return out


@contextlib.contextmanager
def progress_tracker(
    progress: bool | ProgressCallback | None, t_end: float, desc: str = "simulate"
) -> Iterator[ProgressCallback | None]:
    """A callback ``f(t, R)`` for ``progress``: True draws a progress bar on stderr, a callable is
    used as it is, False/None gives None. The bar is closed on exit."""
    if progress is not True:
        yield progress or None
        return
    from tqdm.auto import tqdm

    bar = tqdm(
        total=float(t_end),
        unit="h",
        desc=desc,
        disable=None,
        mininterval=0.2,
        bar_format="{l_bar}{bar}| {n:.1f}/{total:.1f} h [{elapsed}<{remaining}]",
    )

    def tracker(t: float, R: float) -> None:
        bar.update(min(t, float(t_end)) - bar.n)
        bar.set_postfix_str(f"R={R:.0f} um", refresh=False)

    try:
        yield tracker
    finally:
        bar.close()


def crossing_fraction(before: float, after: float) -> float:
    """Where in a step a quantity going from ``before`` > 0 to ``after`` <= 0 crosses zero.

    Linear interpolation, the fraction of the step in [0, 1]; 0 when it was not positive
    before. Plain arithmetic, so that the compiled kernels use it too (onset detection:
    the first time the areal rate dv/dr + v/r turns negative).
    """
    return before / (before - after) if before > 0 else 0.0


def _ask_stop(stop: StopCallback, stepper: Stepper, frame: tuple[np.ndarray, ...]) -> bool:
    """Whether ``stop`` ends the run after ``frame``: ``stop(t, X, r, v)``, or with the frame's nodal
    stretches too (NaN where the run records none) for a ``stop`` with a true ``takes_stretches``."""
    if getattr(stop, "takes_stretches", False):
        return bool(stop(stepper.t, stepper.X, *frame))
    return bool(stop(stepper.t, stepper.X, frame[0], frame[1]))


def integrate(
    stepper: Stepper,
    times: np.ndarray,
    t_end: float,
    progress: ProgressCallback | None = None,
    stop: StopCallback | None = None,
    stretches: bool | np.ndarray = True,
    probes: np.ndarray | None = None,
) -> tuple[np.ndarray, list[tuple[np.ndarray, ...]], bool]:
    """Drive a stepper through the output times (the controller shared by all methods).

    Records a frame at every output time and at closure (the last frame), calls
    ``progress(t, R)`` after each output interval and stops at closure or ``t_end``, or
    when ``stop(t, X, r, v)``, called after each output-time frame, returns True (a ``stop`` with a true
    attribute ``takes_stretches`` gets the frame's ``f_er, f_eth`` as well). The
    frames before such a stop are exactly those of the unstopped run: the steps up to an
    output time never depend on later ones. ``stretches=False`` records NaN stretches
    (:meth:`Stepper.kinematics`), for callers that need only r and v; an array of times
    records the stretches only at those output times and at closure (NaN elsewhere: the
    spatial error control needs them at the caller's times only). Where a frame has no
    stretches the state check tests the method's cheaper :meth:`Stepper.checked_stretches`.
    ``probes``: more times (h) at which only ``progress(t, R)`` is called (no frame, no state check),
    e.g. for comparing R(t) of two meshes. A method with ``advance_each`` (Lagrangian) reaches a run of
    probes in one call and gives R there by its dense output, without shortening its steps (no
    probe changes the run's steps but the last of each run); otherwise each costs one truncated step.

    Returns:
        (frame times, frames ``(r, v, f_er, f_eth)``, whether the gap closed).
    """
    stamps: list[float] = []
    frames: list[tuple[np.ndarray, ...]] = []
    if isinstance(stretches, (bool, np.bool_)):
        stretch_times: set[float] | None = None
        everywhere = bool(stretches)
    else:
        stretch_times, everywhere = set(np.asarray(stretches, dtype=float).tolist()), False
    nan_row: np.ndarray | None = None  # one NaN array shared by the frames without stretches

    def record(frame: Frame | None = None, ask: bool = True, full: bool = everywhere) -> bool:
        """Record a frame; ``ask``: an output-time frame, which ``stop`` may end the run after."""
        nonlocal nan_row
        stamps.append(stepper.t)
        if full:
            frames.append(frame if frame is not None else stepper.frame())
        else:
            r, v = (frame[0], frame[1]) if frame is not None else stepper.kinematics()
            if nan_row is None or nan_row.shape != r.shape:
                nan_row = np.full_like(r, np.nan)
            frames.append((r, v, nan_row, nan_row))
        return ask and stop is not None and _ask_stop(stop, stepper, frames[-1])

    targets = np.asarray(times, dtype=float)
    stopped = False
    if targets.size and targets[0] == 0.0:
        stopped = record(full=everywhere or (stretch_times is not None and 0.0 in stretch_times))
        targets = targets[1:]
    stops = [] if stopped else targets.tolist()
    probed: set[float] = set()
    if not stopped and probes is not None and np.size(probes):
        extra = np.asarray(probes, dtype=float)
        extra = extra[(extra > stepper.t) & (extra <= t_end)]
        probed = set(extra.tolist()) - set(stops)
        stops = sorted(set(stops) | probed)
    if not stopped and (not stops or stops[-1] < t_end):
        stops.append(float(t_end))
    probed.discard(float(t_end))
    recorded = set(targets.tolist())
    closed = False
    params = getattr(stepper, "params", None)
    checks = params is not None and stepper.state_checks
    advance = stepper.advance
    # a method may reach a run of probe times in one call (Lagrangian: one kernel call, not one per probe)
    advance_each = getattr(stepper, "advance_each", None)
    previous = (stepper.t, stepper.R, math.nan)
    index = 0
    while index < len(stops):
        t_target = stops[index]
        index += 1
        if advance_each is not None and t_target in probed:
            index, closed = _through_probes(stepper, advance_each, stops, index - 1, probed, progress)
            if not closed:
                continue
            t_target = stops[index - 1]
        else:
            try:
                closed = advance(t_target)
            except ArithmeticError as exc:  # numba raises ZeroDivisionError where numpy would give inf
                raise kernel_failure(exc, stepper.t, stepper.R, params) from None
            if not closed and t_target in probed:
                if progress is not None:
                    progress(float(stepper.t), float(stepper.R))
                continue
        full = everywhere or (stretch_times is not None and (closed or t_target in stretch_times))
        if full:
            frame = stepper.frame()
            checked = frame[2], frame[3]
        else:  # r and v only; the checks see the method's cheapest stretches
            r_now, v_now = stepper.kinematics()
            frame = (r_now, v_now, r_now, r_now)  # record() keeps r and v only
            checked = stepper.checked_stretches() if checks else frame[2:]
        if checks:  # a collapsed or degenerate state is an error
            assert params is not None
            check_state(
                params, stepper.t, frame[0], {"f_er": checked[0], "f_eth": checked[1]}, previous, float(frame[1][0])
            )
            previous = (stepper.t, stepper.R, float(frame[1][0]))
        if closed:
            if stamps and stamps[-1] == stepper.t:  # ended on the last output's state (a truncated breakdown in the
                stamps.pop()  # step after it): that frame becomes the closing one, the times stay increasing
                frames.pop()
            record(frame, ask=False, full=full)  # the closure frame: not an output time
        elif t_target in recorded:
            stopped = record(frame, full=full)
        if progress is not None:
            progress(float(stepper.t), float(stepper.R))
        if closed or stopped:
            break
    return np.asarray(stamps, dtype=float), frames, closed


def _through_probes(
    stepper: Stepper,
    advance_each: Callable[[list[float]], tuple[list[float], list[float], bool, Exception | None]],
    stops: list[float],
    first: int,
    probed: set[float],
    progress: ProgressCallback | None,
) -> tuple[int, bool]:
    """Reach the probe times ``stops[first:]`` up to the next non-probe stop in one call of the
    method's ``advance_each``, reporting ``progress`` at each (:func:`integrate`).

    The call goes on to that next stop, so that no probe shortens a step (the Lagrangian
    ``advance_each`` gives R at the probes by dense output); :func:`integrate` then finds the
    stepper at that stop (its ``advance`` takes no step) and records it as usual.

    Returns:
        (index after the last stop reached, whether the gap closed: then at ``stops[index - 1]``,
        whose frame :func:`integrate` records).

    Raises:
        SolverError: The failure that stopped the method (after the progress of the probes before it).
    """
    end = first + 1
    while end < len(stops) and stops[end] in probed:
        end += 1
    try:
        reached, radii, closed, failure = advance_each(stops[first : min(end + 1, len(stops))])
    except ArithmeticError as exc:
        raise kernel_failure(exc, stepper.t, stepper.R, getattr(stepper, "params", None)) from None
    count = len(reached)
    # the probes only: not the closing target (the caller's frame), nor the next stop (integrate's)
    reported = min(count - 1 if closed else count, end - first)
    if progress is not None:
        for t_probe, R_probe in zip(reached[:reported], radii[:reported], strict=True):
            progress(t_probe, R_probe)
    if failure is not None:
        raise failure
    return (first + count, True) if closed else (end, False)


def run_stepper(
    stepper: Stepper,
    times: np.ndarray,
    t_end: float,
    progress: ProgressCallback | None = None,
    stop: StopCallback | None = None,
    stretches: bool | np.ndarray = True,
    probes: np.ndarray | None = None,
) -> RawRun:
    """:func:`integrate` a stepper and collect its frames and outcomes into a :class:`RawRun`."""
    stamps, frames, _ = integrate(stepper, times, t_end, progress, stop, stretches, probes)
    if frames:
        r, v, f_er, f_eth = (np.array(column) for column in zip(*frames, strict=True))
    else:
        r = v = f_er = f_eth = np.zeros((0, stepper.X.shape[0]))
    return RawRun(time=stamps, X=stepper.X, r=r, v=v, f_er=f_er, f_eth=f_eth, **stepper.outcomes())


def run(
    method: str,
    params: Params,
    t_end: float = 48.0,
    *,
    output_times: Sequence[float] | np.ndarray | None = None,
    dt_output: float = 0.5,
    progress: bool | ProgressCallback | None = None,
    stop: StopCallback | None = None,
    stretches: bool | np.ndarray = True,
    probe_times: Sequence[float] | np.ndarray | None = None,
    **options: Any,
) -> RawRun:
    """Run a method and return the nodal arrays at the output times (fast path, no Dataset).

    Args:
        method: A registered method name (``lagrangian``, ``eulerian``, ``linear``, ...).
        params: Model parameters.
        t_end: Final time (h) if the gap has not closed before.
        output_times: Times (h) of the frames (<= ``t_end``, increasing); default every
            ``dt_output`` from 0. A frame is added at closure, and the run stops there.
            ``[]`` records only the closure frame (if any) and the scalar outcomes.
        dt_output: Output interval when ``output_times`` is None (h).
        progress: True for a progress bar, or a callable ``f(t, R)`` after each output interval.
        stop: Called as ``stop(t, X, r, v)`` after each output-time frame (the arrays are the
            frame's); True ends the run there with the frames so far, which are exactly those
            of the unstopped run. A stopped run has ``closure_time`` NaN and the onset found so
            far (:func:`integrate`). The fit's pruned grid search stops runs this way.
        stretches: False: skip the nodal elastic stretches (NaN), for callers needing r and v only;
            an array of times: the stretches only at those output times and at closure (:func:`integrate`).
        probe_times: More times (h) at which only ``progress(t, R)`` is called (:func:`integrate`'s
            ``probes``: R by dense output for the Lagrangian method); on a fixed mesh only (the
            spatial error control's checks).
        **options: The method's numerical options (see its ``options``).

    Raises:
        ParameterError: Bad parameters, option or output times.
        SolverError: The integration failed.
    """
    return _run(
        get_method(method), params, t_end, output_times, dt_output, progress, options, stop, stretches, probe_times
    )[0]


def _run(
    solver: SolverMethod,
    params: Params,
    t_end: float,
    times: Sequence[float] | np.ndarray | None,
    dt_output: float,
    progress: bool | ProgressCallback | None,
    options: dict[str, Any],
    stop: StopCallback | None = None,
    stretches: bool | np.ndarray = True,
    probes: Sequence[float] | np.ndarray | None = None,
) -> tuple[RawRun, dict[str, Any]]:
    if not isinstance(params, Params):
        raise ParameterError(f"params must be a woundflow.Params, got {type(params).__name__}")
    targets = output_times(t_end, times, dt_output)
    controlled = getattr(solver, "controlled", None)
    both = set(options) & set(getattr(solver, "control_options", ()))
    if controlled is not None and options.get("n_cells") is not None and both:
        raise ParameterError(
            f"{', '.join(sorted(both))}: options of the controlled mesh; n_cells = {options['n_cells']!r} is a "
            "fixed mesh without spatial error control: give one of the two"
        )
    if controlled is not None and options.get("n_cells") is None:  # spatial error control (issue 17)
        if probes is not None:
            raise ParameterError("probe_times needs a fixed mesh (n_cells)")
        with progress_tracker(progress, t_end, desc=solver.name) as tracker:
            return controlled(params, float(t_end), targets, tracker, options)
    if controlled is None and stop is None and probes is None:
        from woundflow.solvers import adaptivity

        if adaptivity.estimated(solver.name, options):  # an estimate from a run on half the cells
            with progress_tracker(progress, t_end, desc=solver.name) as tracker:
                return adaptivity.run_estimated(solver, params, float(t_end), targets, tracker, options, stretches)
    opts = check_options(solver, options)
    for name in ("n_cells", "n_points"):  # every frame holds a value per node, for each field
        if isinstance(opts.get(name), int):
            check_size(
                float(targets.size + 1) * (opts[name] + 1),
                "values per field",
                MAX_ELEMENTS,
                f"{targets.size + 1} output frames x {opts[name] + 1} nodes ({name})",
            )
    stepper = solver.start(params, float(t_end), opts)
    with progress_tracker(progress, t_end, desc=solver.name) as tracker:
        checks = None if probes is None else np.asarray(probes, dtype=float)
        return run_stepper(stepper, targets, float(t_end), tracker, stop, stretches, checks), opts


def dataset_attrs(
    solver: SolverMethod, options: dict[str, Any], t_end: float, raw: RawRun, wall_time_s: float
) -> dict[str, Any]:
    """Attributes of a run's Dataset: method and settings, t_end, outcomes, diagnostics, wall time."""
    attrs: dict[str, Any] = {"solver": solver.name, **solver.settings(options), "t_end": float(t_end)}
    if "space_tol" in options and "space_tol" not in attrs:  # a method controlled by adaptivity.run_estimated
        attrs["space_tol"] = float(options["space_tol"])
    for key in ("closure_time", "onset_time", "onset_X", "onset_radius"):
        attrs[key] = float(getattr(raw, key))
    attrs["n_steps"] = int(raw.n_steps)
    attrs["n_rejected"] = int(raw.n_rejected)
    if not math.isnan(raw.max_equilibrium_residual):
        attrs["max_equilibrium_residual"] = float(raw.max_equilibrium_residual)
    attrs["spatial_error_estimate"] = float(raw.spatial_error_estimate)  # NaN on a fixed mesh
    attrs["wall_time_s"] = float(wall_time_s)
    return attrs


def simulate(
    params: Params,
    t_end: float = 48.0,
    *,
    method: str = "lagrangian",
    output_times: Sequence[float] | np.ndarray | None = None,
    dt_output: float = 0.5,
    progress: bool | ProgressCallback | None = None,
    **options: Any,
) -> xr.Dataset:
    """Simulate with a registered method and return its Dataset (see :func:`run` for the arguments).

    Raises:
        ParameterError: Bad parameters, method, option or output times, or no frame to return.
        SolverError: The integration failed.
    """
    solver = get_method(method)
    started = _time.perf_counter()
    raw, opts = _run(solver, params, t_end, output_times, dt_output, progress, options)
    if raw.time.size == 0:
        raise ParameterError("no output times: give output_times with at least one time")
    attrs = dataset_attrs(solver, opts, t_end, raw, _time.perf_counter() - started)
    return solver.fields(params, raw, attrs)
