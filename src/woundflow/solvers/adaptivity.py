"""Spatial error estimate and control of the Lagrangian solver (`eq:radial_system`, `eq:bc`).

A driver around the fixed-mesh solver :func:`woundflow.solvers.lagrangian.run`; the
kernel is not changed. Method (measured and defended in ``docs/verification.md``,
section "Spatial error control"):

* **Graded mesh.** The error sits in the front boundary layer: the material points next
  to the front end up at a radius 20 times smaller than where they started, so the hoop
  stretch r/X varies there on a scale of a few um. The controlled runs use a strongly
  graded material mesh (largest element :data:`ADAPTIVE_GRADING` = 64 times the smallest),
  which divides the error of the same number of cells by 10 to 100 on the hard points
  of the paper's grids (k_H = 0.7, no fluidity).
* **Estimate.** Every run is solved on two meshes, N/2 and N cells. The relative
  difference e of the two (the larger of max_t |R_N - R_{N/2}| / R_N over the probe times
  before closure: the caller's output times and every :data:`CHECK_INTERVAL` = 0.5 h, in
  every mode, the sweeps' ``output_times=[]`` included; and |t_c,N - t_c,N/2| / t_c,N) gives
  Richardson's estimate of the error of the finer run, e / (rho^p - 1) with rho = N /
  N_coarse and p :data:`ESTIMATE_ORDER` = 1.5 for the first pair (the scheme is second
  order, but the observed order between the coarse meshes is 1.3 to 2 where the error
  matters). After a refinement, p is observed from the last three meshes, for R(t) and the
  closure time each (:func:`observed_order`, clipped to :data:`ORDER_RANGE`). A run is
  accepted only if the fields r(X, t) of two nested meshes (every :data:`FRAME_INTERVAL`
  h) agree as well (FIELD_GUARD): R(t) can agree by cancellation. The first pair's finer mesh
  is run first, and refused when the hoop stretch changes across its first element by more than
  :data:`FRONT_RESOLUTION` (an unresolved front: there 32 and 64 cells can agree by a
  pre-asymptotic, non-monotone convergence); then its coarse mesh is not run, and the next
  pair is that mesh and one of twice its cells, at an order from 1.5 down to 1 the worse the
  front's resolution was (:func:`unresolved_order`).
* **Control.** If the estimate exceeds ``space_tol``, the run is repeated on a finer mesh
  (sized from the estimate and the order, at least 1.5 N) and the estimate is taken from
  the last two meshes, until it meets the tolerance or ``max_cells`` is reached; then a
  :class:`~woundflow.errors.SolverError` says so. The two meshes disagreeing on the
  outcome (one closes, one does not; one fails) counts as an infinite estimate; so does a
  loss of ellipticity (d sigma_rr / d f_er <= 0) at a node of the finer run that the
  kernel's element check did not see, since it lies between the quadrature points. A
  failure (SolverError) of the finer run is the result: it is raised.

``n_cells=N`` bypasses all of this: a fixed mesh of N cells, no estimate (NaN).
:func:`run_estimated` gives methods without their own control (the Eulerian one) an
estimate at their default resolution, and this control when ``space_tol`` is given.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any, NamedTuple

import numpy as np

from woundflow.errors import ParameterError, SolverError
from woundflow.params import Params
from woundflow.solvers import RawRun
from woundflow.validation import check_number

__all__ = [
    "ADAPTIVE_DEFAULTS",
    "ADAPTIVE_GRADING",
    "NEWTON_TOL",
    "STEP_MAX",
    "level_stepping",
    "ESTIMATE_ORDER",
    "ORDER_RANGE",
    "CHECK_INTERVAL",
    "FRAME_INTERVAL",
    "FRONT_RESOLUTION",
    "UNRESOLVED_ORDER_RANGE",
    "UNRESOLVED_RATIO",
    "Trace",
    "trace_of",
    "relative_differences",
    "field_difference",
    "richardson_estimate",
    "observed_order",
    "level_estimate",
    "front_resolution",
    "unresolved_order",
    "softening_possible",
    "unresolved_ellipticity",
    "run_controlled",
    "fixed_mesh_estimate",
    "ESTIMATED_METHODS",
    "estimated",
    "run_estimated",
]

#: Grading (largest / smallest element) of the controlled runs' meshes.
ADAPTIVE_GRADING = 64.0
#: Newton tolerance (um, the last correction) of the controlled runs' equilibria (the fixed mesh's default: 1e-9).
#: Newton converges quadratically, so the error left after a correction d is O(d^2 / scale): measured on four
#: points (64 cells), R(t) and the closure time move by at most 1e-10 (relative) from 1e-9, 7 orders below
#: space_tol, while each stage needs 2 equilibrium iterations instead of 3 (7 residual evaluations a step instead
#: of 10): the controlled runs cost less (docs/verification.md, section 7).
NEWTON_TOL = 1e-3
#: Largest time step (h) of the controlled runs where the material cannot soften (:func:`softening_possible`
#: False; the fixed mesh's default dt_max is 0.5 h, kept where it can, so that a step cannot jump over a
#: short loss of ellipticity). There the step is set by the time stepping's error control (``tol``) and
#: the 4 h frames: measured on 80 points of the grids (64 cells), 25 % fewer steps, R(t) and the closure
#: time within 1.7e-4 of the 0.5 h steps (7 % of space_tol), the onset time's own time error unchanged at
#: its maximum 3.4e-3 (median 2.7e-4 -> 5.1e-4) (docs/verification.md, section 7).
STEP_MAX = 2.0
#: Order assumed by the Richardson estimate of the first pair of meshes (see the module doc).
ESTIMATE_ORDER = 1.5
#: Range of the order observed from three meshes (:func:`observed_order`): never above the
#: scheme's order 2 (a faster decrease is a pre-asymptotic coarse mesh, not a faster scheme).
ORDER_RANGE = (1.5, 2.0)
#: Interval (h) of the probe times, besides the caller's output times, at which every mesh's R(t) is
#: recorded and compared: the grid of the benchmark's true errors. A probe stops the compiled loop
#: but records no frame (``probe_times`` of :func:`woundflow.solvers.base.run`): 0.5 h costs 9 %
#: more than no probe at all, where frames every 4 h cost 70 % (measured, docs/verification.md).
CHECK_INTERVAL = 0.5
#: Interval (h) of the frames (r, v only on the first mesh) of every level: the field guard
#: (:func:`field_difference`) and, on the finer ones, the nodal ellipticity check.
FRAME_INTERVAL = 4.0
#: A run is accepted only if the estimate from the whole field r(X, t) is below FIELD_GUARD space_tol too.
FIELD_GUARD = 2.0
#: Front resolution: if the hoop stretch r/X of the first pair's finer mesh (``base_cells``) changes by
#: more than this factor across its first element (:func:`front_resolution`, the 4 h frames before
#: closure), the mesh is not accepted, whatever its estimate: on the stiff-fiber points (k_H 0.6-0.7)
#: it and the mesh of half its cells can agree by a non-monotone, pre-asymptotic convergence
#: (measured on the 2,000 points: docs/verification.md, section 7). Refused refined meshes cost more
#: than they gained there, so later meshes are not tested. A refused mesh's coarse partner (half its
#: cells) is not run: the next pair is the refused mesh and twice its cells.
FRONT_RESOLUTION = 1.5
#: Front ratio (:func:`front_resolution`) of a refused mesh at which its pair with the mesh of twice its
#: cells is extrapolated at order 1 (:func:`unresolved_order`; ESTIMATE_ORDER at FRONT_RESOLUTION).
#: Measured offline on the 398 refused points of the 2,000: the order 1.5 under-estimated 15 of them
#: (below 0.5, true error above 1e-4; the worst 0.29 at a true error of 2.2e-3, front ratio 2.6),
#: order 1 none but over-estimated 51 (above 3) and refined a third of them again; the ramp to 2.2:
#: 4 and 39, none of the 4 with a true error above 0.2 space_tol.
UNRESOLVED_RATIO = 2.2
#: Range of the observed order of three meshes whose middle one failed the front resolution test
#: (:func:`level_estimate`). The controlled runs no longer have such triples: a refused mesh is the
#: first of its pair (its coarse mesh is not run); kept for callers of :func:`level_estimate`.
UNRESOLVED_ORDER_RANGE = (1.0, 2.0)

#: Below this fraction of its initial value, the ellipticity margin d sigma_rr / d f_er is
#: re-checked by a run with time steps of at most :data:`MARGIN_DT_MAX` (h).
MARGIN_FRACTION = 0.1
MARGIN_DT_MAX = 0.1
CHECK_INTERVAL_FINE = 0.5
#: A refined mesh is sized to bring the error to this fraction of space_tol at the scheme's order 2.
TARGET_FRACTION = 0.7
PREDICTION_ORDER = 2.0
#: Largest ratio of two successive meshes (Richardson is trusted only for moderate ratios).
MAX_RATIO = 4

#: Settings of the controlled runs (options of ``lagrangian.run`` when ``n_cells`` is not given).
ADAPTIVE_DEFAULTS: dict[str, Any] = dict(
    space_tol=2.5e-3,  # relative; half of the 0.5 % target, for estimates below the true error
    base_cells=64,  # finer mesh of the first pair (the coarse one has half)
    max_cells=1536,
)


_NODAL_LOSS = "d sigma_rr / d f_er <= 0 at a node at t = {:.4g} h, between the element checks"


class Trace(NamedTuple):
    """R(t) of one run at the probe times before its closure, and its closure time (NaN if none);
    ``resolved``: whether its mesh passed the front resolution test (:data:`FRONT_RESOLUTION`), and
    ``front_ratio``: the ratio that test measured (NaN: not tested)."""

    n_cells: int
    time: np.ndarray
    R: np.ndarray
    closure_time: float
    resolved: bool = True
    front_ratio: float = math.nan


def _near(times: np.ndarray, targets: np.ndarray) -> np.ndarray:
    """Which ``times`` lie within rounding of one of the sorted ``targets``: ``np.isclose(times[:, None],
    targets[None, :], rtol=1e-12, atol=1e-9).any(axis=1)``, by bisection instead of the outer comparison."""
    times = np.asarray(times, dtype=float)
    targets = np.asarray(targets, dtype=float)
    if not targets.size or not times.size:
        return np.zeros(times.shape, bool)
    at = np.searchsorted(targets, times)
    near = np.zeros(times.shape, bool)
    for index in (np.clip(at - 1, 0, targets.size - 1), np.clip(at, 0, targets.size - 1)):
        near |= np.abs(times - targets[index]) <= 1e-9 + 1e-12 * np.abs(targets[index])
    return near


def trace_of(raw: RawRun, seen: list[tuple[float, float]], probes: np.ndarray) -> Trace:
    """The :class:`Trace` of ``raw`` from the ``(t, R)`` its progress reported at ``probes`` (t > 0)."""
    if not seen:
        return Trace(raw.X.size - 1, np.zeros(0), np.zeros(0), raw.closure_time)
    t, R = (np.array(column, dtype=float) for column in zip(*seen, strict=True))
    keep = _near(t, probes)
    if math.isfinite(raw.closure_time):
        keep &= t < raw.closure_time
    return Trace(raw.X.size - 1, t[keep], R[keep], raw.closure_time)


def _front(run: RawRun | Trace) -> np.ndarray:
    return run.R if isinstance(run, Trace) else run.r[:, 0]


def _common_times_before_closure(fine: RawRun | Trace, coarse: RawRun | Trace) -> tuple[np.ndarray, np.ndarray]:
    """Frame indices (fine, coarse) of the output times both runs have, before either closed."""
    # rounded: the kernel hits an output time up to rounding, differently on each mesh; not
    # assumed unique: two output times a rounding apart (12 and 1.2 * 10) round to one value
    times, i_fine, i_coarse = np.intersect1d(np.round(fine.time, 9), np.round(coarse.time, 9), return_indices=True)
    before = np.ones(times.shape, bool)
    for run in (fine, coarse):
        if math.isfinite(run.closure_time):
            before &= times < run.closure_time
    return i_fine[before], i_coarse[before]


def relative_differences(fine: RawRun | Trace, coarse: RawRun | Trace, t_end: float) -> tuple[float, float]:
    """Relative differences of two runs of one problem on two meshes.

    Args:
        fine, coarse: Runs (or their traces) with records at the same output times.
        t_end: Their final time (h).

    Returns:
        (R difference, closure difference): max over the common output times before
        either run closed of |R_fine - R_coarse| / R_fine, and |t_c,fine - t_c,coarse| /
        t_c,fine (0 if neither closed; if only one did, at t_c, the lower bound (t_end - t_c) / t_c).
    """
    i_fine, i_coarse = _common_times_before_closure(fine, coarse)
    R_fine, R_coarse = _front(fine)[i_fine], _front(coarse)[i_coarse]
    r_diff = float(np.max(np.abs(R_fine - R_coarse) / R_fine)) if R_fine.size else 0.0
    closed = math.isfinite(fine.closure_time), math.isfinite(coarse.closure_time)
    if closed == (False, False):
        closure_diff = 0.0
    elif closed == (True, True):
        closure_diff = abs(fine.closure_time - coarse.closure_time) / fine.closure_time
    else:  # the other closes after t_end, if at all: the difference is at least (t_end - t_c) / t_c
        t_closed = fine.closure_time if closed[0] else coarse.closure_time
        closure_diff = max(t_end - t_closed, 0.0) / t_closed
    return r_diff, closure_diff


def field_difference(fine: RawRun, coarse: RawRun) -> float:
    """max over the common output times before closure and the shared nodes of |r_fine - r_coarse| / R_fine.

    For nested meshes (the fine one has m times the cells of the coarse one, same
    grading: every m-th fine node is a coarse node), so that no interpolation error
    enters; NaN otherwise. At the front node this is the R difference, so it is never
    smaller; inside it sees errors of the annulus that cancel in R(t).
    """
    n_fine, n_coarse = fine.X.size - 1, coarse.X.size - 1
    if n_fine % n_coarse or not np.allclose(fine.X[:: n_fine // n_coarse], coarse.X, rtol=1e-12, atol=1e-9):
        return math.nan
    step = n_fine // n_coarse
    i_fine, i_coarse = _common_times_before_closure(fine, coarse)
    r_fine, r_coarse = fine.r[i_fine][:, ::step], coarse.r[i_coarse]
    if not r_fine.size:
        return 0.0
    return float(np.max(np.abs(r_fine - r_coarse).max(axis=1) / r_fine[:, 0]))


def richardson_estimate(difference: float, ratio: float, order: float = ESTIMATE_ORDER) -> float:
    """Error of the finer of two runs from their difference: difference / (ratio^order - 1)."""
    if not (ratio > 1):
        raise ParameterError(f"the mesh ratio must be > 1, got {ratio!r}")
    return difference / (ratio**order - 1.0)


def ellipticity_margin_fraction(run: RawRun, params: Params) -> float:
    """Smallest nodal d sigma_rr / d f_er over the records, as a fraction of its value at t = 0 (1 if no fibers)."""
    if params.eta == 0 or run.time.size == 0:
        return 1.0
    from woundflow.constitutive import stress_tangent

    with np.errstate(all="ignore"):
        slope = stress_tangent(run.f_er, run.f_eth, params.mu, params.eta, params.k_h)[0]
        initial = stress_tangent(1.0, 1.0, params.mu, params.eta, params.k_h)[0]
    return float(np.nanmin(slope) / initial)


def softening_possible(params: Params) -> bool:
    """Whether d sigma_rr / d f_er can be <= 0 in some state of the material (`eq:radial_system`).

    d sigma_rr / d f_er times f_er^3 is 4 A u^3 + 2 c u^2 + 2 mu / f_eth^2 in u = f_er^2, with
    A = eta (1 - k_H)^2 and c = c_0 + s q, c_0 = mu - eta (1 - k_H), s = eta (1 - k_H) k_H,
    q = f_eth^2 (as in the kernel's ``ellipticity_crossing``). Its minimum over u > 0 is
    2 (c^3 / (27 A^2) + mu / q) where c < 0, so it can be negative only if q c^3 / (27 A^2 mu) < -1
    for some q in (0, -c_0 / s); q c^3 is smallest at q = -c_0 / (4 s), where it is -27 c_0^4 / (256 s):
    the radial equilibrium can lose ellipticity iff c_0 < 0 and c_0^4 > 256 s A^2 mu (taken with a
    margin of 1 %). Never with tension-only fibers or without fibers. Where it cannot, the controlled
    runs skip their nodal ellipticity checks (the stretches they need, the margin's rerun): they
    could never fire.
    """
    if params.eta <= 0 or params.tension_only:
        return False
    c_0 = params.mu - params.eta * (1.0 - params.k_h)
    s = params.eta * (1.0 - params.k_h) * params.k_h
    A = params.eta * (1.0 - params.k_h) ** 2
    if c_0 >= 0:
        return False
    if s <= 0:  # k_H = 0: c = c_0 < 0 for every f_eth, and mu / q -> 0
        return True
    return bool(c_0**4 > 0.99 * 256.0 * s * A * A * params.mu)


def unresolved_ellipticity(run: RawRun, params: Params) -> float:
    """Earliest output time at which d sigma_rr / d f_er <= 0 at a node of ``run`` (NaN if never).

    The kernel checks ellipticity at the element midpoints only; a non-elliptic zone
    at the outer boundary (compressed fibers, e.g. beta = zeta = 0, eta = 100,
    k_H = 0.5, gamma = 0.012) can lie between the last midpoint and the boundary node
    on a coarse mesh. The nodal stretches are the solver's second-order recovery.
    """
    if params.eta == 0 or run.time.size == 0:
        return math.nan
    from woundflow.constitutive import stress_tangent

    with np.errstate(all="ignore"):
        slope = stress_tangent(run.f_er, run.f_eth, params.mu, params.eta, params.k_h)[0]
    bad = np.flatnonzero(np.any(~(slope > 0), axis=1))
    return float(run.time[bad[0]]) if bad.size else math.nan


def level_stepping(params: Params) -> dict[str, Any]:
    """Time-stepping options of the controlled runs of ``params`` (the caller's own options override them):
    :data:`NEWTON_TOL`, and :data:`STEP_MAX` as ``dt_max`` where the material cannot soften."""
    settings: dict[str, Any] = {"newton_tol": NEWTON_TOL}
    if not softening_possible(params):
        settings["dt_max"] = STEP_MAX
    return settings


def _check_settings(space_tol: float, base_cells: int, max_cells: int) -> None:
    check_number(space_tol, "space_tol (a relative error)", minimum=0.0, lo_open=True, maximum=0.1)
    for name, value in (("base_cells", base_cells), ("max_cells", max_cells)):
        if int(value) != value or value < 8:
            raise ParameterError(f"{name} must be an integer >= 8, got {value!r}")
    if max_cells < base_cells:
        raise ParameterError(f"max_cells ({max_cells}) must be >= base_cells ({base_cells})")


def _next_cells(n_cells: int, estimate: float, space_tol: float, max_cells: int) -> int:
    """Mesh predicted to meet 0.7 space_tol, 1.5 to 4 times finer, a multiple of 16."""
    if math.isfinite(estimate) and estimate > 0:
        wanted = n_cells * (estimate / (TARGET_FRACTION * space_tol)) ** (1.0 / PREDICTION_ORDER)
    else:
        wanted = 2.0 * n_cells
    wanted = min(max(wanted, 1.5 * n_cells), MAX_RATIO * n_cells)
    return int(min(max_cells, 16 * math.ceil(wanted / 16)))


def observed_order(
    d_coarse: float, d_fine: float, n1: float, n2: float, n3: float, bounds: tuple[float, float] = ORDER_RANGE
) -> float:
    """Order p of three meshes n1 < n2 < n3 from their two differences, clipped to ``bounds``.

    Solves d_coarse / d_fine = (n1^-p - n2^-p) / (n2^-p - n3^-p) (errors C n^-p; for equal
    ratios rho this is rho^p) by bisection. A difference that does not shrink, or vanishes,
    gives an end of the range.
    """
    low, high = bounds
    if not (d_fine > 0):
        return high if d_coarse > 0 else low
    target = d_coarse / d_fine

    def ratio(p: float) -> float:
        return (n1**-p - n2**-p) / (n2**-p - n3**-p)

    if not (target > ratio(low)):
        return low
    if target >= ratio(high):
        return high
    for _ in range(60):
        middle = 0.5 * (low + high)
        low, high = (middle, high) if ratio(middle) < target else (low, middle)
    return 0.5 * (low + high)


def level_estimate(levels: list[Trace], t_end: float) -> float:
    """Estimated relative error of the finest of ``levels`` (R(t) and closure, as :func:`relative_differences`).

    Each of the two differences of the last two meshes is extrapolated on its own
    (Richardson), with the order observed from the last three meshes where there are
    three (:func:`observed_order`, within :data:`ORDER_RANGE`, or :data:`UNRESOLVED_ORDER_RANGE`
    where the middle mesh failed the front resolution test), else :data:`ESTIMATE_ORDER`;
    the larger is the estimate.
    """
    fine, coarse = levels[-1], levels[-2]
    ratio = fine.n_cells / coarse.n_cells
    last = relative_differences(fine, coarse, t_end)
    if len(levels) < 3:
        order = ESTIMATE_ORDER if coarse.resolved else unresolved_order(coarse.front_ratio)
        return max(richardson_estimate(d, ratio, order) for d in last)
    first = relative_differences(coarse, levels[-3], t_end)
    n1, n2, n3 = levels[-3].n_cells, coarse.n_cells, fine.n_cells
    bounds = ORDER_RANGE if coarse.resolved else UNRESOLVED_ORDER_RANGE
    return max(
        richardson_estimate(d_fine, ratio, observed_order(d_coarse, d_fine, n1, n2, n3, bounds))
        for d_coarse, d_fine in zip(first, last, strict=True)
    )


def unresolved_order(front_ratio: float) -> float:
    """Order of the Richardson estimate of a pair whose coarse mesh failed the front resolution test.

    From :data:`ESTIMATE_ORDER` at the test's threshold :data:`FRONT_RESOLUTION` down to 1 at the
    front ratio :data:`UNRESOLVED_RATIO`, linearly (1 beyond, or where the ratio is unknown): the
    more the front is under-resolved, the further the pair is from its asymptotic order
    (measured, docs/verification.md section 7).
    """
    if not math.isfinite(front_ratio):
        return 1.0
    share = (front_ratio - FRONT_RESOLUTION) / (UNRESOLVED_RATIO - FRONT_RESOLUTION)
    return ESTIMATE_ORDER - (ESTIMATE_ORDER - 1.0) * min(max(share, 0.0), 1.0)


def front_resolution(run: RawRun) -> float:
    """Largest change factor of the hoop stretch r/X across the first element, over the frames before closure.

    (r_1 / X_1) / (r_0 / X_0): the front node's material neighbours end up at radii several times
    their distance to the front when the boundary layer is thinner than the first element.
    1 on a resolved layer (the ratio tends to 1 as the first element shrinks); NaN without frames.
    """
    before = run.time < run.closure_time if math.isfinite(run.closure_time) else np.ones(run.time.shape, bool)
    r = run.r[before]
    if not r.size:
        return math.nan
    X = run.X
    return float(np.max((r[:, 1] / X[1]) / (r[:, 0] / X[0])))


def _monotone(progress: Callable[[float, float], None] | None) -> Callable[[float, float], None] | None:
    """A progress callback that reports only times beyond the furthest reported (reruns)."""
    if progress is None:
        return None
    furthest = [-math.inf]

    def report(t: float, R: float) -> None:
        if t > furthest[0]:
            furthest[0] = t
            progress(t, R)

    return report


def _select_rows(run: RawRun, targets: np.ndarray, estimate: float) -> RawRun:
    """The accepted run at the caller's output times (plus the closure frame), with its estimate."""
    # the kernel's times hit the targets up to rounding (t + (target - t))
    keep = _near(run.time, targets)
    if math.isfinite(run.closure_time) and keep.size:
        keep[-1] = True
    return run._replace(
        time=run.time[keep],
        r=run.r[keep],
        v=run.v[keep],
        f_er=run.f_er[keep],
        f_eth=run.f_eth[keep],
        spatial_error_estimate=float(estimate),
    )


def _recheck_ellipticity(
    run_fixed: Callable[..., RawRun],
    params: Params,
    t_end: float,
    times: np.ndarray,
    n_cells: int,
    report: Callable[[float, float], None] | None,
    options: dict[str, Any],
    estimate: float,
    why: str,
) -> tuple[RawRun, float, str]:
    """Rerun close to a loss of ellipticity with short steps and outputs every CHECK_INTERVAL_FINE h.

    A step of dt_max (0.5 h) can jump over a loss of ellipticity that lasts less than an
    hour, and the sparse check times can miss it at the nodes. The kernel's failure in
    the rerun is raised; a loss seen only at the nodes means "refine" (infinite estimate).
    """
    dense = np.union1d(times, np.arange(0.0, t_end + 1e-9, CHECK_INTERVAL_FINE))
    fine = run_fixed(
        params,
        t_end,
        output_times=dense[dense <= t_end],
        progress=report,
        n_cells=n_cells,
        **{**options, "dt_max": min(options.get("dt_max", math.inf), MARGIN_DT_MAX)},
    )
    loss = unresolved_ellipticity(fine, params)
    if math.isfinite(loss):
        return fine, math.inf, _NODAL_LOSS.format(loss)
    return fine, estimate, why


def _guarded(estimate: float, fine: RawRun, coarse: RawRun, t_end: float, space_tol: float) -> tuple[float, str]:
    """The estimate, raised where the r(X, t) fields of two nested meshes differ more than R(t) does.

    R(t) of two meshes can agree by cancellation while the annulus does not: the Richardson
    estimate of the field difference (:func:`field_difference`, every FRAME_INTERVAL h) above
    FIELD_GUARD space_tol refuses the run. NaN (meshes not nested) never refuses.
    """
    closure = relative_differences(fine, coarse, t_end)[1]
    ratio = (fine.X.size - 1) / (coarse.X.size - 1)
    guard = richardson_estimate(max(field_difference(fine, coarse), closure), ratio)
    if guard > FIELD_GUARD * space_tol:
        return max(estimate, guard / FIELD_GUARD), f"the r(X, t) fields differ (estimate {guard:.3g})"
    return estimate, ""


def _rows_at(run: RawRun, times: np.ndarray) -> RawRun:
    """The frames of ``run`` at ``times`` (and its closure frame): what every mode of a run has,
    so that the checks on them decide alike whatever the caller's output times."""
    keep = _near(run.time, times)
    if math.isfinite(run.closure_time) and keep.size:
        keep[-1] = True
    return run._replace(time=run.time[keep], r=run.r[keep], v=run.v[keep], f_er=run.f_er[keep], f_eth=run.f_eth[keep])


def _probe_grid(targets: np.ndarray, t_end: float) -> np.ndarray:
    """The caller's output times and every CHECK_INTERVAL h (those a rounding away from an output time left out)."""
    grid = np.arange(0.0, t_end + 1e-9, CHECK_INTERVAL)
    grid = grid[grid <= t_end]
    targets = np.asarray(targets, dtype=float)
    if targets.size:
        grid = grid[~_near(grid, targets)]
    return np.union1d(targets, grid)


def run_controlled(
    run_fixed: Callable[..., RawRun],
    params: Params,
    t_end: float,
    targets: np.ndarray,
    *,
    progress: Callable[[float, float], None] | None = None,
    space_tol: float = ADAPTIVE_DEFAULTS["space_tol"],
    base_cells: int = ADAPTIVE_DEFAULTS["base_cells"],
    max_cells: int = ADAPTIVE_DEFAULTS["max_cells"],
    recheck: bool = True,
    **options: Any,
) -> RawRun:
    """Run on refined meshes until the spatial error estimate meets ``space_tol``.

    Args:
        run_fixed: The fixed-mesh solver, ``lagrangian.run``.
        params: Model parameters.
        t_end: Final time (h).
        targets: The caller's output times (h), sorted; the returned run has these rows.
        progress: Called as ``progress(t, R)``; times never go back across reruns.
        space_tol: Tolerance on the estimated relative error of R(t) and of the closure time.
        base_cells: Cells of the finer mesh of the first pair (the coarse one has half).
        max_cells: Finest mesh tried.
        recheck: Re-run close to a loss of ellipticity with short steps (``dt_max``: Lagrangian only).
        **options: Other settings of ``run_fixed`` (``grading`` defaults to :data:`ADAPTIVE_GRADING`).

    Returns:
        The run on the finest mesh used, at ``targets``, with ``spatial_error_estimate``.

    Raises:
        SolverError: The finer run failed, or ``max_cells`` did not meet ``space_tol``.
    """
    _check_settings(space_tol, base_cells, max_cells)
    options.setdefault("grading", ADAPTIVE_GRADING)
    targets = np.asarray(targets, dtype=float)
    probes = _probe_grid(targets, t_end)
    check = np.arange(0.0, t_end + 1e-9, FRAME_INTERVAL)
    check = check[check <= t_end]
    # frames every FRAME_INTERVAL h: the field guard (field_difference) and the nodal ellipticity check
    frames = np.union1d(targets, check)
    # nodal stretches: the caller's frames, and the check frames where the nodal ellipticity checks need them
    softening = softening_possible(params)
    stretched: bool | np.ndarray = True if softening else targets
    report = _monotone(progress)

    def solve(n_cells: int, with_frames: bool) -> tuple[RawRun, Trace]:
        """A level: the finer ones with the caller's frames, the first one with r and v every 4 h only."""
        seen: list[tuple[float, float]] = []

        def collect(t: float, R: float) -> None:
            seen.append((t, R))
            if report is not None:
                report(t, R)

        raw = run_fixed(
            params,
            t_end,
            output_times=frames if with_frames else check,
            probe_times=probes,
            progress=collect,
            n_cells=n_cells,
            stretches=(stretched if with_frames else False),
            **options,
        )
        return raw, trace_of(raw, seen, probes)

    levels: list[Trace] = []
    history: list[int] = []
    coarse: RawRun | None = None
    n_cells = int(base_cells)
    while True:
        fine, trace = solve(n_cells, True)  # its SolverError is the result
        checked = _rows_at(fine, check)
        if not levels:  # the first pair: its finer mesh first, the front resolution test, then its coarse one
            resolution = front_resolution(checked)
            # the test applies to the first pair's finer mesh: refused later meshes cost more than they gain (measured)
            trace = trace._replace(resolved=not resolution > FRONT_RESOLUTION, front_ratio=resolution)
            if trace.resolved:
                history.append(base_cells // 2)
                try:
                    coarse, first = solve(base_cells // 2, False)
                    levels.append(first)
                except SolverError:
                    pass  # a failure of the coarse mesh alone is a discretization error: refine
        history.append(n_cells)
        levels.append(trace)
        if not trace.resolved:  # refused, whatever its estimate: twice the cells, this mesh their pair's coarse one
            # (the coarse mesh of half its cells is not run: measured, it saves a fifth of the runs' cost)
            estimate, why = (
                math.inf,
                f"front under-resolved (hoop stretch ratio {resolution:.3g} across the first element)",
            )
        elif len(levels) < 2 or coarse is None:
            estimate, why = math.inf, f"the {history[-2]}-cell mesh failed"
        else:
            estimate, why = _guarded(level_estimate(levels, t_end), checked, _rows_at(coarse, check), t_end, space_tol)
            loss = unresolved_ellipticity(checked, params) if softening else math.nan
            if math.isfinite(loss):
                estimate, why = math.inf, _NODAL_LOSS.format(loss)
        if (
            recheck
            and softening
            and estimate <= space_tol
            and ellipticity_margin_fraction(checked, params) < MARGIN_FRACTION
        ):
            fine, estimate, why = _recheck_ellipticity(
                run_fixed, params, t_end, targets, n_cells, report, options, estimate, why
            )
        if estimate <= space_tol:
            return _select_rows(fine, targets, estimate)
        if n_cells >= max_cells:
            detail = why or f"estimate {estimate:.3g} > space_tol {space_tol:.3g}"
            raise SolverError(
                f"the spatial error could not be brought below space_tol = {space_tol:.3g} within "
                f"max_cells = {max_cells} (meshes {', '.join(map(str, history))} cells: {detail}); "
                f"parameters: {params.as_attrs()}"
            )
        coarse, n_cells = fine, _next_cells(n_cells, estimate, space_tol, max_cells)


#: Methods without a mesh control of their own whose runs get an estimate from a second run on half
#: the cells when no resolution is given: method -> its resolution options.
ESTIMATED_METHODS: dict[str, tuple[str, ...]] = {"eulerian": ("n_points", "n_cells")}
#: Probe interval (h) of the estimated methods: a multiple of the Eulerian step (0.2 h), so that the
#: probes do not change the steps of a run at the default resolution.
ESTIMATE_PROBE_INTERVAL = 1.0


def estimated(name: str, options: dict[str, Any]) -> bool:
    """Whether a run of method ``name`` with ``options`` gets the estimate of :func:`run_estimated`.

    Raises:
        ParameterError: ``space_tol`` (or ``base_cells``, ``max_cells``) with a resolution option.
    """
    if name not in ESTIMATED_METHODS:
        return False
    resolution = [k for k in ESTIMATED_METHODS[name] if options.get(k) is not None]
    control = sorted(set(options) & set(ADAPTIVE_DEFAULTS))
    if resolution and control:
        raise ParameterError(
            f"{', '.join(control)}: options of the controlled mesh; {resolution[0]} = {options[resolution[0]]!r} is "
            "a fixed mesh without spatial error control: give one of the two"
        )
    return not resolution


def run_estimated(
    solver: Any,
    params: Params,
    t_end: float,
    targets: np.ndarray,
    progress: Callable[[float, float], None] | None,
    options: dict[str, Any],
    stretches: bool | np.ndarray = True,
) -> tuple[RawRun, dict[str, Any]]:
    """A run of an :data:`ESTIMATED_METHODS` method with its spatial error estimate.

    Without ``space_tol``: the run at the method's default resolution, exactly as before,
    and a second run on half its cells, both with probes every :data:`ESTIMATE_PROBE_INTERVAL`
    h; the estimate of :func:`level_estimate` (order :data:`ESTIMATE_ORDER`). With
    ``space_tol``: the mesh is controlled as the Lagrangian one (:func:`run_controlled`).

    Returns:
        The run and the checked options it ran with (``space_tol`` added where controlled).
    """
    from woundflow.solvers import base

    space = {k: options[k] for k in options if k in ADAPTIVE_DEFAULTS}
    rest = {k: v for k, v in options.items() if k not in space}
    report = _monotone(progress)

    def fixed(p: Params, t: float, **kwargs: Any) -> RawRun:
        inner = kwargs.get("stretches", True)
        kwargs["stretches"] = inner if stretches is True else (stretches if inner is True else False)
        return base.run(solver.name, p, t, **kwargs)

    if space:
        raw = run_controlled(fixed, params, t_end, targets, progress=report, recheck=False, **rest, **space)
        opts = base.check_options(solver, {**rest, "n_cells": raw.X.size - 1})
        opts["space_tol"] = float({**ADAPTIVE_DEFAULTS, **space}["space_tol"])
        return raw, opts
    opts = base.check_options(solver, rest)
    n_cells = int(opts["n_points"]) - 1
    grid = np.arange(0.0, t_end + 1e-9, ESTIMATE_PROBE_INTERVAL)
    probes = np.union1d(targets, grid[grid <= t_end])
    levels = []
    for cells, outputs in ((n_cells // 2, np.zeros(0)), (n_cells, targets)):
        seen: list[tuple[float, float]] = []

        def collect(t: float, R: float, seen: list[tuple[float, float]] = seen) -> None:
            seen.append((t, R))
            if report is not None:
                report(t, R)

        settings = {k: v for k, v in rest.items() if k not in ESTIMATED_METHODS[solver.name]}
        raw = fixed(
            params, t_end, output_times=outputs, probe_times=probes, progress=collect, n_cells=cells, **settings
        )
        levels.append(trace_of(raw, seen, probes))
    return raw._replace(spatial_error_estimate=level_estimate(levels, t_end)), opts


def fixed_mesh_estimate(
    run_fixed: Callable[..., RawRun],
    params: Params,
    t_end: float,
    targets: np.ndarray,
    n_cells: int,
    *,
    space_tol: float = ADAPTIVE_DEFAULTS["space_tol"],
    **options: Any,
) -> tuple[float, str]:
    """The controlled runs' error estimate of one fixed mesh, at one parameter set.

    Solves on ``n_cells // 2`` and ``n_cells`` cells (the controlled runs' grading unless
    ``options`` give one) with :func:`run_controlled`'s probes and frames, and returns the
    estimate it would compute from that pair (:func:`level_estimate` of the two, infinite at
    a loss of ellipticity at a node, :func:`unresolved_ellipticity`) and why it is not the
    R(t) and closure estimate (``""`` if it is). For callers that fix one mesh, chosen by the
    error control at one point, and check it at others (the posterior sampler); ``space_tol``
    is only checked for validity.

    Raises:
        SolverError: The finer run failed (a failure of the coarser one is an infinite estimate).
    """
    _check_settings(space_tol, max(int(n_cells), 8), max(int(n_cells), 8))
    options.setdefault("grading", ADAPTIVE_GRADING)
    targets = np.asarray(targets, dtype=float)
    probes = _probe_grid(targets, t_end)
    frames = targets
    if params.eta > 0:
        check = np.arange(0.0, t_end + 1e-9, FRAME_INTERVAL)
        frames = np.union1d(targets, check[check <= t_end])

    def solve(cells: int, outputs: np.ndarray) -> tuple[RawRun, Trace]:
        seen: list[tuple[float, float]] = []
        raw = run_fixed(
            params,
            t_end,
            output_times=outputs,
            probe_times=probes,
            progress=lambda t, R: seen.append((t, R)),
            n_cells=cells,
            **options,
        )
        return raw, trace_of(raw, seen, probes)

    try:
        coarse = solve(int(n_cells) // 2, np.zeros(0))[1]
    except SolverError:
        return math.inf, f"the {int(n_cells) // 2}-cell mesh failed"
    fine, trace = solve(int(n_cells), frames)
    loss = unresolved_ellipticity(fine, params)
    if math.isfinite(loss):
        return math.inf, _NODAL_LOSS.format(loss)
    return level_estimate([coarse, trace], t_end), ""
