"""How sure is a fit: asymptotic (Gauss-Newton) standard errors at a least-squares optimum."""

from __future__ import annotations

from typing import Any, Mapping, Sequence

import numpy as np

from woundflow.fitting.objective import LayerObjective

__all__ = ["parameter_uncertainty"]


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
    base = dict(params)
    res0 = objective.residuals(base)
    n, k = res0.size, len(names)
    jac = np.empty((n, k))
    for j, name in enumerate(names):
        lo, hi = bounds[name]
        step = relative_step * (hi - lo)
        up, down = min(base[name] + step, hi), max(base[name] - step, lo)
        res_up = objective.residuals({**base, name: up})
        res_down = objective.residuals({**base, name: down})
        jac[:, j] = (res_up - res_down) / (up - down)
    dof = max(n - k, 1)
    scale = float(np.sum(res0 * res0)) / dof
    cov = scale * np.linalg.pinv(jac.T @ jac)
    se = np.sqrt(np.clip(np.diag(cov), 0.0, None))
    with np.errstate(invalid="ignore", divide="ignore"):
        corr = cov / np.outer(se, se)
    return {
        "standard_errors": {name: float(v) for name, v in zip(names, se)},
        "correlation": {a: {b: float(corr[i, j]) for j, b in enumerate(names)} for i, a in enumerate(names)},
        "dof": int(dof),
    }
