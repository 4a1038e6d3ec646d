"""How sure is a fit: Gauss-Newton standard errors, profile likelihoods and their intervals.

A profile likelihood (Raue et al. 2009, as in pyPESTO) of parameter theta_i is
PL(theta_i) = min over the other free parameters of -log L. Its likelihood-ratio interval
{theta_i : 2 (PL(theta_i) - min -log L) <= chi2_1(level)} has asymptotically the
nominal coverage and, unlike standard errors, follows curved and bounded valleys. A
profile that stays below the threshold up to a bound marks the parameter as practically
non-identifiable within those bounds.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any, NamedTuple

import numpy as np
import pandas as pd

from woundflow.errors import ParameterError, SolverError, WoundflowError
from woundflow.fitting.likelihood import (
    GaussianLikelihood,
    check_bounds,
    maximize_likelihood,
)
from woundflow.fitting.objective import LayerObjective

__all__ = [
    "parameter_uncertainty",
    "lr_threshold",
    "local_covariance",
    "local_standard_errors",
    "profile_parameter",
    "profile_interval",
    "profile_threshold",
    "ProfileResult",
    "profile_likelihood",
]


def parameter_uncertainty(
    objective: LayerObjective,
    params: Mapping[str, float],
    free: Sequence[str],
    bounds: Mapping[str, tuple[float, float]],
    relative_step: float = 1e-3,
) -> dict[str, Any]:
    """Asymptotic standard errors of the free parameters at a least-squares optimum.

    Gauss-Newton covariance: cov = s^2 (J^T J)^-1 with s^2 = RSS / (n - k) and J the
    Jacobian of the residual vector (central differences of ``relative_step`` times each
    parameter's range, one-sided at a bound). Valid near the optimum for Gaussian,
    independent errors; a near-singular J^T J (a flat direction) shows as large errors
    and a correlation near +-1.

    Returns:
        ``{"standard_errors": {name: se}, "correlation": {name: {name: rho}}, "dof": n - k}``.
    """
    names = list(free)
    n, k = len(objective.observations), len(names)
    dof = max(n - k, 1)
    # The unweighted likelihood's covariance uses sigma_hat^2 = RSS / n; the classical one RSS / (n - k).
    cov = local_covariance(GaussianLikelihood(objective, "none"), params, names, bounds, relative_step) * n / dof
    if not np.isfinite(cov).all():
        raise SolverError("a neighbour of the optimum could not be simulated")
    se = np.sqrt(np.clip(np.diag(cov), 0.0, None))
    with np.errstate(invalid="ignore", divide="ignore"):
        corr = cov / np.outer(se, se)
    return {
        "standard_errors": {name: float(v) for name, v in zip(names, se, strict=True)},
        "correlation": {a: {b: float(corr[i, j]) for j, b in enumerate(names)} for i, a in enumerate(names)},
        "dof": int(dof),
    }


# --------------------------------------------------------------------------------------
# profile likelihood
# --------------------------------------------------------------------------------------
def lr_threshold(level: float = 0.95) -> float:
    """The likelihood-ratio threshold 2 (nll - nll_min) of a ``level`` interval of one
    parameter: the ``level`` quantile of chi^2 with 1 degree of freedom (3.84 at 95 %)."""
    from scipy.stats import chi2

    if not (0 < level < 1):
        raise ParameterError(f"level must be in (0, 1), got {level!r}")
    return float(chi2.ppf(level, 1))


def profile_threshold(likelihood: GaussianLikelihood, n_free: int, level: float = 0.95) -> float:
    """The threshold of 2 (nll - nll_min) for a ``level`` interval of one parameter.

    With known standard deviations: chi2_1(level) (:func:`lr_threshold`). With the unknown
    noise level profiled out, 2 (nll - nll_min) = n log(RSS / RSS_min), and the threshold is
    n log(1 + F_{1, n-k}(level) / (n - k)): the interval of the F test, exact for a model
    linear in its parameters (n observations, k free parameters), where chi2_1 is only the
    large-n limit (3.99 instead of 3.84 at n = 120, k = 4).
    """
    if likelihood.sd is not None:
        return lr_threshold(level)
    from scipy.stats import f

    dof = max(likelihood.n - int(n_free), 1)
    return float(likelihood.n * math.log1p(f.ppf(level, 1, dof) / dof))


def local_covariance(
    likelihood: GaussianLikelihood,
    params: Mapping[str, float],
    free: Sequence[str],
    bounds: Mapping[str, tuple[float, float]],
    relative_step: float = 1e-3,
) -> np.ndarray:
    """Covariance of the free parameters from the curvature of -log L at ``params``:
    (J^T J)^-1 of the scaled residuals (Gauss-Newton), times sigma_hat^2 = RSS / n when the
    noise level is unknown. J by central differences of ``relative_step`` times each range
    (one-sided at a bound). NaN where a simulation fails.
    """
    base = dict(params)
    k = len(free)
    try:
        res0 = likelihood.scaled_residuals(base)
        columns = []
        for name in free:
            lo, hi = bounds[name]
            step = relative_step * (hi - lo)
            up, down = min(base[name] + step, hi), max(base[name] - step, lo)
            diff = likelihood.scaled_residuals({**base, name: up}) - likelihood.scaled_residuals({**base, name: down})
            columns.append(diff / (up - down))
    except WoundflowError:
        return np.full((k, k), np.nan)
    jac = np.column_stack(columns)
    scale = float(np.mean(res0 * res0)) if likelihood.sd is None else 1.0
    return scale * np.linalg.pinv(jac.T @ jac)


def local_standard_errors(
    likelihood: GaussianLikelihood,
    params: Mapping[str, float],
    free: Sequence[str],
    bounds: Mapping[str, tuple[float, float]],
    relative_step: float = 1e-3,
) -> np.ndarray:
    """Standard errors from :func:`local_covariance`; NaN where the curvature vanishes or
    a simulation fails."""
    variance = np.diag(local_covariance(likelihood, params, free, bounds, relative_step))
    with np.errstate(invalid="ignore"):
        return np.sqrt(np.where(variance > 0, variance, np.nan))


@dataclass(frozen=True, eq=False)
class _ProfileTask:
    """One parameter's profile, as a point function for the sweep executors."""

    likelihood: GaussianLikelihood
    optimum: dict[str, float]
    free: tuple[str, ...]
    bounds: dict[str, tuple[float, float]]
    steps: tuple[float, ...]
    threshold: float
    max_points: int
    max_nfev: int

    def __call__(self, point: dict[str, float]) -> dict[str, float]:
        index = int(point["index"])
        rows = profile_parameter(
            self.likelihood,
            self.optimum,
            list(self.free),
            self.bounds,
            self.free[index],
            self.steps[index],
            self.threshold,
            self.max_points,
            self.max_nfev,
        )
        # Executors carry flat {str: float} outcomes: row k's column c travels as "k:c".
        return {f"{k}:{column}": float(value) for k, row in enumerate(rows) for column, value in row.items()}


def _unflatten(outcomes: Mapping[str, float]) -> list[dict[str, float]]:
    rows: dict[int, dict[str, float]] = {}
    for key, value in outcomes.items():
        k, column = key.split(":", 1)
        rows.setdefault(int(k), {})[column] = value
    return [rows[k] for k in sorted(rows)]


def _profile_point(
    likelihood: GaussianLikelihood,
    start: Mapping[str, float],
    others: list[str],
    bounds: Mapping[str, tuple[float, float]],
    name: str,
    value: float,
    max_nfev: int,
) -> dict[str, float]:
    fixed = {**{k: v for k, v in start.items() if k != "nll"}, name: float(value)}
    best = maximize_likelihood(likelihood, fixed, others, bounds, max_nfev=max_nfev)
    return {**best.params, "nll": best.nll}


def profile_parameter(
    likelihood: GaussianLikelihood,
    optimum: Mapping[str, float],
    free: list[str],
    bounds: Mapping[str, tuple[float, float]],
    name: str,
    step: float,
    threshold: float,
    max_points: int = 30,
    max_nfev: int = 60,
) -> list[dict[str, float]]:
    """The profile of ``name``: -log L minimized over the other free parameters at values
    walked from the optimum in both directions (step ``step``, doubled while the profile
    rises by less than threshold / 8 per step) until 2 (nll - nll_opt) exceeds
    ``threshold`` + 2 or a bound is reached; each point starts from its neighbour's
    optimum. Each crossing of the threshold is then refined by one profile point at the
    crossing interpolated linearly in the signed root sqrt(2 (nll - nll_opt)) (exact
    for a quadratic profile).

    Returns:
        Rows ``{every parameter..., "nll"}`` sorted by the value of ``name``, the
        optimum included.
    """
    others = [n for n in free if n != name]
    lo, hi = bounds[name]
    nll0 = likelihood.nll(optimum)
    rows = [{**optimum, "nll": nll0}]
    for direction in (-1.0, 1.0):
        previous, h, value = rows[0], float(step), float(optimum[name])
        for _ in range(max_points):
            value = min(max(value + direction * h, lo), hi)
            row = _profile_point(likelihood, previous, others, bounds, name, value, max_nfev)
            rows.append(row)
            rise = 2 * (row["nll"] - previous["nll"])
            previous = row
            if 2 * (row["nll"] - nll0) > threshold + 2 or value in (lo, hi):
                break
            if rise < threshold / 8:
                h *= 2
    rows.sort(key=lambda r: r[name])
    rows += _refine_crossings(likelihood, rows, others, bounds, name, threshold, max_nfev)
    rows.sort(key=lambda r: r[name])
    return rows


def _refine_crossings(likelihood, rows, others, bounds, name, threshold, max_nfev) -> list[dict[str, float]]:
    values = np.array([r[name] for r in rows])
    delta = 2 * (np.array([r["nll"] for r in rows]) - min(r["nll"] for r in rows))
    centre = int(np.argmin(delta))
    extra = []
    for side in (-1, 1):
        pair = _crossing_pair(delta, centre, side, threshold)
        if pair is None:
            continue
        i, j = pair
        value = _root_interpolate(values[i], delta[i], values[j], delta[j], threshold)
        start = rows[i] if delta[i] < delta[j] else rows[j]
        extra.append(_profile_point(likelihood, start, others, bounds, name, value, max_nfev))
    return extra


def _crossing_pair(delta: np.ndarray, centre: int, side: int, threshold: float) -> tuple[int, int] | None:
    """Indices (inside, outside) of the first pair from ``centre`` towards ``side`` whose
    profile values straddle ``threshold``; None when the profile stays below it."""
    k = centre
    while 0 <= k + side < delta.size:
        if delta[k] <= threshold < delta[k + side]:
            return k, k + side
        k += side
    return None


def _root_interpolate(x0: float, d0: float, x1: float, d1: float, threshold: float) -> float:
    """Where sqrt(delta) reaches sqrt(threshold) on the line through (x0, sqrt d0), (x1, sqrt d1)."""
    s0, s1, target = math.sqrt(max(d0, 0.0)), math.sqrt(max(d1, 0.0)), math.sqrt(threshold)
    if s1 == s0:
        return float(x1)
    return float(x0 + (target - s0) * (x1 - x0) / (s1 - s0))


def profile_interval(
    values: np.ndarray,
    nll: np.ndarray,
    bounds: tuple[float, float],
    level: float = 0.95,
    threshold: float | None = None,
) -> dict[str, Any]:
    """The likelihood-ratio interval of one profile: where 2 (nll - min nll) crosses
    ``threshold`` (default the chi^2_1 ``level`` quantile, :func:`lr_threshold`),
    interpolated in the signed root (exact for a quadratic profile).

    A side whose profile stays below the threshold up to the bound is open: its limit is
    the bound, ``lower_open``/``upper_open`` is true and the parameter is flagged not
    identifiable (practically non-identifiable within the bounds).

    Returns:
        ``{"estimate", "lower", "upper", "level", "identifiable", "lower_open", "upper_open"}``.
    """
    threshold = lr_threshold(level) if threshold is None else float(threshold)
    order = np.argsort(values)
    values, nll = np.asarray(values, float)[order], np.asarray(nll, float)[order]
    delta = 2 * (nll - np.nanmin(nll))
    centre = int(np.nanargmin(delta))
    limits = []
    for side, bound in ((-1, bounds[0]), (1, bounds[1])):
        pair = _crossing_pair(delta, centre, side, threshold)
        if pair is None:
            limits.append((float(bound), True))
        else:
            i, j = pair
            limits.append((_root_interpolate(values[i], delta[i], values[j], delta[j], threshold), False))
    (lower, lower_open), (upper, upper_open) = limits
    return {
        "estimate": float(values[centre]),
        "lower": lower,
        "upper": upper,
        "level": float(level),
        "identifiable": not (lower_open or upper_open),
        "lower_open": lower_open,
        "upper_open": upper_open,
    }


class ProfileResult(NamedTuple):
    """Profiles of every free parameter (:func:`profile_likelihood`).

    Attributes:
        table: ``parameter``, ``value``, ``nll``, ``delta`` (2 (nll - nll_min)) and every
            free parameter's value at that profile point (``profiles.csv``).
        intervals: ``{name: profile_interval(...)}``.
        optimum: The best point found (the start, or a better one a profile ran into).
        nll: Its negative log-likelihood.
        threshold: The LR threshold of ``level``.
        elapsed_s: Wall time.
    """

    table: pd.DataFrame
    intervals: dict[str, dict[str, Any]]
    optimum: dict[str, float]
    nll: float
    threshold: float
    elapsed_s: float


def profile_likelihood(
    likelihood: GaussianLikelihood,
    optimum: Mapping[str, float],
    free: Sequence[str],
    bounds: Mapping[str, tuple[float, float]],
    *,
    level: float = 0.95,
    max_points: int = 30,
    max_nfev: int = 60,
    workers: int | None = 1,
    scheduler: str | None = None,
) -> ProfileResult:
    """Profile likelihood of every free parameter and its likelihood-ratio interval.

    For each free parameter theta_i, -log L is minimized over the other free parameters
    on values of theta_i walked from ``optimum`` (:func:`profile_parameter`; first steps
    half the local standard error); the ``level`` interval is where
    2 (nll - nll_min) <= :func:`profile_threshold` (chi2_1(level), or its finite-sample F
    form when the noise level is profiled out; :func:`profile_interval`). The profiles of the
    parameters run in parallel on the sweep executors (``workers``, ``scheduler``).

    Args:
        likelihood: The likelihood.
        optimum: Every parameter at (or near) the maximum-likelihood point.
        free: Profiled parameters; the others stay at their ``optimum`` values.
        bounds: ``{name: (lo, hi)}``: the profile ends at a bound.
        level: Confidence level.
        max_points: Most profile points per side.
        max_nfev: Residual evaluations per profile point.
        workers, scheduler: Where the profiles run (see :func:`woundflow.sweeps.make_executor`).

    Raises:
        SolverError: A profile could not be computed.
    """
    import time

    from woundflow.sweeps.executors import make_executor

    start = time.perf_counter()
    free = list(free)
    bounds = check_bounds(free, bounds)
    optimum = {k: v for k, v in optimum.items() if k != "nll"}
    threshold = profile_threshold(likelihood, len(free), level)
    se = local_standard_errors(likelihood, optimum, free, bounds)
    spans = np.array([bounds[n][1] - bounds[n][0] for n in free])
    steps = np.where(np.isfinite(se), 0.5 * se, spans / 8)
    steps = np.clip(steps, spans * 1e-4, spans / 4)
    task = _ProfileTask(
        likelihood,
        optimum,
        tuple(free),
        bounds,
        tuple(float(s) for s in steps),
        threshold,
        int(max_points),
        int(max_nfev),
    )
    chunks = [[(name, {"index": float(i)})] for i, name in enumerate(free)]
    executor = make_executor(min(workers or len(free), len(free)) if scheduler is None else None, scheduler)
    profiles: dict[str, list[dict[str, float]]] = {}
    try:
        for records in executor.run(task, chunks):
            for record in records:
                if record["status"] != "done":
                    raise SolverError(f"profile of {record['key']} failed: {record['message']}")
                profiles[record["key"]] = _unflatten(record["outcomes"])
    finally:
        executor.close()
    rows = [
        {"parameter": name, "value": r[name], "nll": r["nll"], **{n: r[n] for n in free}}
        for name in free
        for r in profiles[name]
    ]
    table = pd.DataFrame(rows)
    best = table.loc[table["nll"].idxmin()]
    best_optimum = {**optimum, **{n: float(best[n]) for n in free}}
    table["delta"] = 2 * (table["nll"] - float(best["nll"]))
    intervals = {}
    for name in free:
        part = table[table["parameter"] == name]
        intervals[name] = profile_interval(
            part["value"].to_numpy(), part["nll"].to_numpy(), bounds[name], level, threshold
        )
    table = table[["parameter", "value", "nll", "delta", *free]]
    return ProfileResult(table, intervals, best_optimum, float(best["nll"]), threshold, time.perf_counter() - start)
