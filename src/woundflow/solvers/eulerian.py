"""The paper's fixed-domain Eulerian scheme (appendix `append:numerical`), a second method.

The moving annulus R(t) < r < r_out is mapped to the unit interval by
r~ = (r - R(t)) / (R_out - R(t)) (`append:numerical`). On the fixed r~ grid the
elastic stretches are advected with the relative velocity
v~ = (v - (1 - r~) dR/dt) / DeltaR and change by the elastic strain rates of
`eq:radial_system`; the front is material (v~ = 0 at r~ = 0 and at r~ = 1).

Velocity. As in the paper, the velocity is not an unknown of its own but follows from
the *time derivative* of the mechanical equilibrium. The equilibrium is discretized in
flux form, d(r sigma_rr)/dr = sigma_thth, on a staggered grid: stretches at cell
centres, velocity at nodes. Differentiating the *discrete* residuals exactly in time
(through the stretch equations, the grid motion and the front speed) gives a linear
system for the nodal velocity that is tridiagonal plus one column (dR/dt = v(R)),
solved each stage by a bordered banded solve. This is the semi-implicit step of the
paper: explicit in the stretches, implicit (linear two-point boundary-value problem)
in the velocity.

Drift control. Because the discrete constraint is differentiated exactly, its residual
E only drifts by the time-integration error. Baumgarte stabilization replaces
dE/dt = 0 by dE/dt = -lambda E (``drift_rate`` lambda, default 0.5/dt), so any residual
decays instead of accumulating; :func:`equilibrium_residual` measures it and the
Dataset reports its maximum (``max_equilibrium_residual``, relative to the stress
scale).

Material points. The reference map y(r~, t) (appendix `Sec.Fitting`,
dy/dt = -v dy/dr) is advected with the same scheme; at each output time the fields are
interpolated to the current positions r = y^{-1}(X) of the fixed material points X
(the initial node radii), so the Dataset has the layout of
:func:`woundflow.fields.build_dataset`.

Time stepping is classical fourth-order Runge-Kutta with a fixed step ``dt`` (shortened
to land on output times and on the closure time); the spatial scheme is second order.
"""

from __future__ import annotations

import math
import time as _time
from typing import NamedTuple

import numpy as np
import xarray as xr
from scipy.interpolate import CubicSpline
from scipy.linalg import solve_banded

from woundflow import constitutive
from woundflow.errors import ParameterError, SolverError
from woundflow.fields import build_dataset, derivative_along
from woundflow.params import Params
from woundflow.solvers import register_method

__all__ = [
    "simulate_eulerian",
    "run_eulerian",
    "EulerianRun",
    "EulerianState",
    "equilibrium_residual",
    "velocity_field",
    "initial_state",
]

#: Default number of grid nodes in r~ (cells = n_points - 1).
DEFAULT_N_POINTS = 201
#: Default time step (h).
DEFAULT_DT = 0.1
#: Default ratio of the largest to the smallest cell (refinement toward the front).
DEFAULT_GRADING = 64.0


class EulerianState(NamedTuple):
    """State of the scheme: front radius and cell-centred fields on the r~ grid."""

    R: float
    f_er: np.ndarray
    f_eth: np.ndarray
    y: np.ndarray


class _Grid(NamedTuple):
    s: np.ndarray  # nodes in r~, (N + 1,)
    sc: np.ndarray  # cell centres, (N,)
    hs: np.ndarray  # cell widths, (N,)
    w0: float  # extrapolation weights of sigma_rr to r~ = 0 from cells 0 and 1
    w1: float


class EulerianRun(NamedTuple):
    """Raw output of :func:`run_eulerian` on the fixed material points ``X``."""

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
    max_equilibrium_residual: float


def _make_grid(n_points: int, grading: float = 1.0) -> _Grid:
    """Nodes r~ = (e^{c xi} - 1)/(e^c - 1) on a uniform xi grid, c = ln(grading).

    The largest cell (at r~ = 1) is about ``grading`` times the smallest (at the
    front), where the gradients steepen as R(t) shrinks. The map is smooth, so the
    scheme stays second order.
    """
    xi = np.linspace(0.0, 1.0, n_points)
    c = math.log(grading)
    s = xi if c == 0.0 else np.expm1(c * xi) / math.expm1(c)
    s[0], s[-1] = 0.0, 1.0
    sc = 0.5 * (s[1:] + s[:-1])
    hs = np.diff(s)
    d = (sc[0] - s[0]) / (sc[1] - sc[0])
    return _Grid(s, sc, hs, 1.0 + d, -d)


def initial_state(
    params: Params, n_points: int = DEFAULT_N_POINTS, grading: float = DEFAULT_GRADING
) -> EulerianState:
    """Stress-free initial state f_e = 1, R = r0, y = initial radius (`eq:bc`)."""
    grid = _make_grid(n_points, grading)
    n = grid.sc.size
    y = params.r0 + grid.sc * (params.r_out - params.r0)
    return EulerianState(float(params.r0), np.ones(n), np.ones(n), y)


def _cell_gradient(values: np.ndarray, grid: _Grid) -> np.ndarray:
    """d/dr~ at the cell centres (second order, one-sided at both ends)."""
    return derivative_along(values, grid.sc)


def equilibrium_residual(params: Params, state: EulerianState, grading: float = DEFAULT_GRADING) -> np.ndarray:
    """Discrete equilibrium residuals of a state (units of mu).

    Entry 0 is sigma_rr extrapolated to the front (`eq:bc`, must be 0); entries
    1..N-1 are d(r sigma_rr)/dr - sigma_thth at the interior nodes (flux form of the
    equilibrium line of `eq:radial_system`).
    """
    grid = _make_grid(state.f_er.size + 1, grading)
    p = params
    rho = state.R + grid.sc * (p.r_out - state.R)
    a, b = constitutive.stresses(state.f_er, state.f_eth, p.mu, p.eta, p.k_h)
    flux = rho * a
    out = np.empty(state.f_er.size)
    out[0] = grid.w0 * a[0] + grid.w1 * a[1]
    out[1:] = (flux[1:] - flux[:-1]) / (rho[1:] - rho[:-1]) - 0.5 * (b[1:] + b[:-1])
    return out


def _rhs(
    p: Params,
    grid: _Grid,
    R: float,
    f_er: np.ndarray,
    f_eth: np.ndarray,
    y: np.ndarray,
    lam: float,
    forcing: np.ndarray | None = None,
):
    """Time derivatives on the fixed grid and the nodal velocity.

    The velocity makes the discrete residual E evolve as dE/dt = ``forcing``;
    by default forcing = -lam E of this very state. The Runge-Kutta stages pass the
    forcing of the step's start instead, so that stage states (which are off the
    constraint by the stage error) do not feed back into the velocity: the drift
    correction then does not spoil the fourth order of the step.

    Returns:
        (dR/dt, df_er/dt, df_eth/dt, dy/dt, v at the nodes, equilibrium residual).
    """
    sc, hs = grid.sc, grid.hs
    n = sc.size
    dR = p.r_out - R
    if not dR > 0:
        raise SolverError(f"front radius R = {R:g} um left the domain (r_out = {p.r_out:g} um)")
    inv = 1.0 / dR
    rho = R + sc * dR
    a, b = constitutive.stresses(f_er, f_eth, p.mu, p.eta, p.k_h)
    a11, a12, a21, a22 = constitutive.stress_tangent(f_er, f_eth, p.mu, p.eta, p.k_h)
    g_dr, g_dth = constitutive.rearrangement_rates(a, b, p.beta, p.zeta)
    grad_er = _cell_gradient(f_er, grid)
    grad_eth = _cell_gradient(f_eth, grid)
    grad_y = _cell_gradient(y, grid)
    one_minus = 1.0 - sc

    # d f / dt at cell j = L v_j + Rt v_{j+1} + Z dR/dt + C (affine in the velocity).
    er_l = -0.5 * grad_er * inv - f_er / (hs * dR)
    er_r = -0.5 * grad_er * inv + f_er / (hs * dR)
    er_z = grad_er * one_minus * inv
    er_c = -(p.gamma + g_dr) * f_er
    eth_l = -0.5 * grad_eth * inv + 0.5 * f_eth / rho
    eth_r = eth_l
    eth_z = grad_eth * one_minus * inv
    eth_c = -(p.gamma + g_dth) * f_eth
    a_l, a_r, a_z, a_c = (a11 * e + a12 * t for e, t in ((er_l, eth_l), (er_r, eth_r), (er_z, eth_z), (er_c, eth_c)))
    b_l, b_r, b_z, b_c = (a21 * e + a22 * t for e, t in ((er_l, eth_l), (er_r, eth_r), (er_z, eth_z), (er_c, eth_c)))

    # Residuals of the discrete equilibrium (see equilibrium_residual).
    flux = rho * a
    drho = rho[1:] - rho[:-1]
    dsc = sc[1:] - sc[:-1]
    dflux = flux[1:] - flux[:-1]
    res = np.empty(n)
    res[0] = grid.w0 * a[0] + grid.w1 * a[1]
    res[1:] = dflux / drho - 0.5 * (b[1:] + b[:-1])

    # Rows i = 1..N-1: d/dt of the interior residual, cells i-1 (m) and i (j).
    rj, rm = rho[1:], rho[:-1]
    sub = -rm * a_l[:-1] / drho - 0.5 * b_l[:-1]
    diag = rj * a_l[1:] / drho - rm * a_r[:-1] / drho - 0.5 * (b_l[1:] + b_r[:-1])
    sup = rj * a_r[1:] / drho - 0.5 * b_r[1:]
    zcol = (
        (rj * a_z[1:] - rm * a_z[:-1]) / drho
        + (a[1:] * one_minus[1:] - a[:-1] * one_minus[:-1]) / drho
        + dflux * dsc / drho**2
        - 0.5 * (b_z[1:] + b_z[:-1])
    )
    const = (rj * a_c[1:] - rm * a_c[:-1]) / drho - 0.5 * (b_c[1:] + b_c[:-1])
    if forcing is None:
        forcing = -lam * res
    rhs_rows = forcing[1:] - const

    # Row 0: d/dt of the front traction; its v_2 entry is eliminated with row 1.
    w0, w1 = grid.w0, grid.w1
    r0_c0 = w0 * a_l[0]
    r0_c1 = w0 * a_r[0] + w1 * a_l[1]
    r0_c2 = w1 * a_r[1]
    r0_z = w0 * a_z[0] + w1 * a_z[1]
    r0_rhs = forcing[0] - (w0 * a_c[0] + w1 * a_c[1])
    factor = r0_c2 / sup[0]
    r0_c0 -= factor * sub[0]
    r0_c1 -= factor * diag[0]
    r0_z -= factor * zcol[0]
    r0_rhs -= factor * rhs_rows[0]

    # Unknowns v_0..v_{N-1} (v_N = 0): tridiagonal matrix plus the dR/dt column.
    ab = np.zeros((3, n))
    ab[1, 0] = r0_c0
    ab[0, 1] = r0_c1
    ab[1, 1:] = diag
    ab[2, :-1] = sub
    ab[0, 2:] = sup[:-1]
    rhs = np.empty((n, 2))
    rhs[0, 0] = r0_rhs
    rhs[1:, 0] = rhs_rows
    rhs[0, 1] = r0_z
    rhs[1:, 1] = zcol
    try:
        sol = solve_banded((1, 1), ab, rhs, check_finite=True)
    except (np.linalg.LinAlgError, ValueError) as exc:
        raise SolverError(f"velocity system is singular or not finite at R = {R:g} um: {exc}") from None
    denom = 1.0 + sol[0, 1]
    dR_dt = sol[0, 0] / denom
    v = np.zeros(n + 1)
    v[:-1] = sol[:, 0] - dR_dt * sol[:, 1]

    v_l, v_r = v[:-1], v[1:]
    df_er = er_l * v_l + er_r * v_r + er_z * dR_dt + er_c
    df_eth = eth_l * v_l + eth_r * v_r + eth_z * dR_dt + eth_c
    v_rel = (0.5 * (v_l + v_r) - one_minus * dR_dt) * inv
    dy = -v_rel * grad_y
    return dR_dt, df_er, df_eth, dy, v, res


def velocity_field(
    params: Params, state: EulerianState, drift_rate: float = 0.0, grading: float = DEFAULT_GRADING
) -> tuple[np.ndarray, np.ndarray]:
    """Nodal radii and velocity of a state, from the differentiated equilibrium.

    Args:
        params: Model parameters.
        state: A state of the scheme (see :func:`initial_state`).
        drift_rate: Baumgarte rate lambda (1/h) of the constraint correction.
        grading: Grid grading the state was made with.

    Returns:
        (r at the nodes, v at the nodes), um and um/h.
    """
    grid = _make_grid(state.f_er.size + 1, grading)
    *_, v, _ = _rhs(params, grid, state.R, state.f_er, state.f_eth, state.y, drift_rate)
    return state.R + grid.s * (params.r_out - state.R), v


def _rk4_step(p: Params, grid: _Grid, state: EulerianState, dt: float, lam: float, k1=None):
    R, fr, ft, y = state
    if k1 is None:
        k1 = _rhs(p, grid, R, fr, ft, y, lam)
    f = -lam * k1[5]
    k2 = _rhs(p, grid, R + 0.5 * dt * k1[0], fr + 0.5 * dt * k1[1], ft + 0.5 * dt * k1[2], y + 0.5 * dt * k1[3], lam, f)
    k3 = _rhs(p, grid, R + 0.5 * dt * k2[0], fr + 0.5 * dt * k2[1], ft + 0.5 * dt * k2[2], y + 0.5 * dt * k2[3], lam, f)
    k4 = _rhs(p, grid, R + dt * k3[0], fr + dt * k3[1], ft + dt * k3[2], y + dt * k3[3], lam, f)
    w = dt / 6.0
    new = EulerianState(
        R + w * (k1[0] + 2 * k2[0] + 2 * k3[0] + k4[0]),
        fr + w * (k1[1] + 2 * k2[1] + 2 * k3[1] + k4[1]),
        ft + w * (k1[2] + 2 * k2[2] + 2 * k3[2] + k4[2]),
        y + w * (k1[3] + 2 * k2[3] + 2 * k3[3] + k4[3]),
    )
    if not (np.isfinite(new.R) and np.all(np.isfinite(new.f_er)) and np.all(np.isfinite(new.f_eth))):
        raise SolverError("non-finite stretches; reduce dt or increase n_points")
    if np.any(new.f_er <= 0) or np.any(new.f_eth <= 0):
        raise SolverError("a stretch became non-positive; reduce dt")
    return new


def _extend(values_cells: np.ndarray, grid: _Grid, left: float | None = None, right: float | None = None):
    """Cell values plus values at r~ = 0 and 1 (given, or quadratic extrapolation)."""
    sc = grid.sc
    if left is None:
        left = float(CubicSpline(sc[:4], values_cells[:4])(0.0))
    if right is None:
        right = float(CubicSpline(sc[-4:], values_cells[-4:])(1.0))
    return np.concatenate(([0.0], sc, [1.0])), np.concatenate(([left], values_cells, [right]))


def _sample(p: Params, grid: _Grid, state: EulerianState, v: np.ndarray, X: np.ndarray):
    """Fields at the material points X (initial radii) via the inverse reference map."""
    s_ext, y_ext = _extend(state.y, grid, p.r0, p.r_out)
    if np.any(np.diff(y_ext) <= 0):
        raise SolverError("the reference map y(r) lost monotonicity; reduce dt or increase n_points")
    s_at = CubicSpline(y_ext, s_ext)(X)
    s_at[0], s_at[-1] = 0.0, 1.0
    s_at = np.clip(s_at, 0.0, 1.0)
    r = state.R + s_at * (p.r_out - state.R)
    v_at = CubicSpline(grid.s, v)(s_at)
    f_er = CubicSpline(*_extend(state.f_er, grid))(s_at)
    f_eth = CubicSpline(*_extend(state.f_eth, grid))(s_at)
    return r, v_at, f_er, f_eth


def _output_times(t_end: float, output_times, dt_output: float) -> np.ndarray:
    if output_times is None:
        if not (dt_output > 0):
            raise ParameterError(f"dt_output must be > 0 h, got {dt_output!r}")
        n = int(math.floor(t_end / dt_output + 1e-9))
        times = dt_output * np.arange(n + 1)
        if t_end - times[-1] > 1e-9 * max(1.0, t_end):
            times = np.append(times, t_end)
        return times
    times = np.asarray(output_times, dtype=float).ravel()
    if times.size and (np.any(~np.isfinite(times)) or np.any(np.diff(times) <= 0) or times[0] < 0):
        raise ParameterError("output_times must be finite, >= 0 and strictly increasing")
    if times.size and times[-1] > t_end + 1e-12:
        raise ParameterError(f"output_times must not exceed t_end = {t_end:g} h, got {times[-1]:g}")
    return times


def run_eulerian(
    params: Params,
    t_end: float = 48.0,
    *,
    n_points: int = DEFAULT_N_POINTS,
    dt: float = DEFAULT_DT,
    grading: float = DEFAULT_GRADING,
    output_times=None,
    dt_output: float = 0.5,
    drift_rate: float | None = None,
    progress: bool = False,
) -> EulerianRun:
    """Integrate the Eulerian scheme and sample it at the material points (fast path).

    Args:
        params: Model parameters.
        t_end: Final time (h); the run stops earlier at closure (R <= closure radius).
        n_points: Number of r~ nodes (>= 5); the stretches live on the n_points - 1 cells.
        dt: Runge-Kutta step (h).
        grading: Ratio of the largest to the smallest cell (>= 1; 1 = uniform r~ grid).
        output_times: Times (h) of the frames; default every ``dt_output`` from 0.
            Frames after closure are dropped and the closure time is appended.
        dt_output: Output spacing when ``output_times`` is None (h).
        drift_rate: Baumgarte rate lambda (1/h) of the equilibrium drift control;
            default 0.5 / dt; 0 switches it off.
        progress: Show a progress bar.

    Returns:
        :class:`EulerianRun` with fields on the material points X (initial node radii).

    Raises:
        ParameterError: Bad resolution, step or output times.
        SolverError: The integration failed (message says when).
    """
    p = params
    if not isinstance(p, Params):
        raise ParameterError(f"params must be a woundflow.Params, got {type(p).__name__}")
    if int(n_points) != n_points or n_points < 5:
        raise ParameterError(f"n_points must be an integer >= 5, got {n_points!r}")
    n_points = int(n_points)
    if not (dt > 0 and math.isfinite(dt)):
        raise ParameterError(f"dt must be a finite number > 0 h, got {dt!r}")
    if not (t_end > 0):
        raise ParameterError(f"t_end must be > 0 h, got {t_end!r}")
    if not (grading >= 1.0 and math.isfinite(grading)):
        raise ParameterError(f"grading must be a finite number >= 1, got {grading!r}")
    lam = 0.5 / dt if drift_rate is None else float(drift_rate)
    if not (lam >= 0 and lam * dt <= 2.0):
        raise ParameterError(f"drift_rate must be in [0, 2/dt] = [0, {2.0 / dt:g}] 1/h, got {lam:g}")
    times = _output_times(t_end, output_times, dt_output)
    grid = _make_grid(n_points, grading)
    X = p.r0 + grid.s * (p.r_out - p.r0)
    rc = p.closure_radius_um
    stress_scale = p.mu + p.eta

    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=float(t_end), unit="h", desc="eulerian")

    state = initial_state(p, n_points, grading)
    t = 0.0
    k1 = _rhs(p, grid, state.R, state.f_er, state.f_eth, state.y, lam)
    frames: list[tuple[float, tuple]] = []
    out_idx = 0
    n_steps = 0
    closure_time = math.nan
    onset = (math.nan, math.nan, math.nan)
    prev_min_areal = None
    max_res = 0.0

    def areal_min(st: EulerianState, v: np.ndarray):
        r_nodes = st.R + grid.s * (p.r_out - st.R)
        areal = derivative_along(v, r_nodes) + v / r_nodes
        i = int(np.argmin(areal))
        return float(areal[i]), i, r_nodes[i]

    def record_onset(t_now, st, v, t_prev):
        nonlocal onset, prev_min_areal
        m, i, r_i = areal_min(st, v)
        if math.isnan(onset[0]) and m < 0:
            if prev_min_areal is None:
                t_on = t_now
            else:
                m0 = prev_min_areal
                t_on = t_prev + (t_now - t_prev) * m0 / (m0 - m) if m0 > 0 else t_now
            s_ext, y_ext = _extend(st.y, grid, p.r0, p.r_out)
            X_on = float(np.interp(grid.s[i], s_ext, y_ext))
            onset = (float(t_on), X_on, float(r_i))
        prev_min_areal = m

    record_onset(0.0, state, k1[4], 0.0)
    while out_idx < times.size and times[out_idx] <= 1e-12:
        frames.append((0.0, _sample(p, grid, state, k1[4], X)))
        out_idx += 1

    t_stop = float(t_end)
    while t < t_stop - 1e-12:
        step = min(dt, t_stop - t)
        if out_idx < times.size:
            step = min(step, times[out_idx] - t)
        new = _rk4_step(p, grid, state, step, lam, k1)
        if new.R <= rc:
            # Secant iteration on the step length so that the last frame is at closure.
            lo, hi = 0.0, step
            R_lo, R_hi = state.R, new.R
            for _ in range(30):
                trial = lo + (hi - lo) * (R_lo - rc) / (R_lo - R_hi)
                trial = min(max(trial, lo + 1e-3 * (hi - lo)), hi - 1e-3 * (hi - lo)) if _ < 29 else trial
                cand = _rk4_step(p, grid, state, trial, lam, k1)
                if abs(cand.R - rc) <= 1e-10 * p.r0:
                    break
                if cand.R > rc:
                    lo, R_lo = trial, cand.R
                else:
                    hi, R_hi = trial, cand.R
            new, step = cand, trial
            t_new = t + step
            k1 = _rhs(p, grid, new.R, new.f_er, new.f_eth, new.y, lam)
            state, n_steps = new, n_steps + 1
            record_onset(t_new, state, k1[4], t)
            max_res = max(max_res, float(np.max(np.abs(k1[5]))) / stress_scale)
            closure_time = t_new
            frames.append((t_new, _sample(p, grid, state, k1[4], X)))
            t = t_new
            break
        t_new = t + step
        state = new
        n_steps += 1
        k1 = _rhs(p, grid, state.R, state.f_er, state.f_eth, state.y, lam)
        max_res = max(max_res, float(np.max(np.abs(k1[5]))) / stress_scale)
        record_onset(t_new, state, k1[4], t)
        t_prev, t = t, t_new
        if bar is not None:
            bar.update(step)
        if out_idx < times.size and abs(t - times[out_idx]) <= 1e-9 * max(1.0, t):
            t = float(times[out_idx])
            frames.append((t, _sample(p, grid, state, k1[4], X)))
            out_idx += 1
    if bar is not None:
        bar.close()

    nt = len(frames)
    nx = X.size
    arr = {k: np.empty((nt, nx)) for k in ("r", "v", "f_er", "f_eth")}
    tt = np.empty(nt)
    for k, (tk, (r, v, fr, ft)) in enumerate(frames):
        tt[k] = tk
        arr["r"][k], arr["v"][k], arr["f_er"][k], arr["f_eth"][k] = r, v, fr, ft
    return EulerianRun(
        tt, X, arr["r"], arr["v"], arr["f_er"], arr["f_eth"], closure_time, *onset, n_steps, max_res
    )


@register_method("eulerian")
def simulate_eulerian(
    params: Params,
    t_end: float = 48.0,
    *,
    n_points: int = DEFAULT_N_POINTS,
    dt: float = DEFAULT_DT,
    grading: float = DEFAULT_GRADING,
    output_times=None,
    dt_output: float = 0.5,
    drift_rate: float | None = None,
    progress: bool = False,
) -> xr.Dataset:
    """Simulate gap closure with the paper's fixed-domain Eulerian scheme.

    Same arguments as :func:`run_eulerian`; returns the Dataset of
    :func:`woundflow.fields.build_dataset` (dims time, X; X = initial radii of the
    tracked material points) with ``solver = "eulerian"``, the resolution, the
    closure and onset times and ``max_equilibrium_residual`` in its attributes.
    """
    started = _time.perf_counter()
    raw = run_eulerian(
        params,
        t_end,
        n_points=n_points,
        dt=dt,
        grading=grading,
        output_times=output_times,
        dt_output=dt_output,
        drift_rate=drift_rate,
        progress=progress,
    )
    if raw.time.size == 0:
        raise ParameterError("no output times: give output_times with at least one time")
    attrs = {
        "solver": "eulerian",
        "n_points": int(n_points),
        "dt": float(dt),
        "grading": float(grading),
        "drift_rate": float(0.5 / dt if drift_rate is None else drift_rate),
        "n_steps": int(raw.n_steps),
        "closure_time": float(raw.closure_time),
        "onset_time": float(raw.onset_time),
        "onset_X": float(raw.onset_X),
        "onset_radius": float(raw.onset_radius),
        "max_equilibrium_residual": float(raw.max_equilibrium_residual),
        "wall_time": float(_time.perf_counter() - started),
    }
    return build_dataset(raw.time, raw.X, raw.r, raw.v, raw.f_er, raw.f_eth, params, attrs)
