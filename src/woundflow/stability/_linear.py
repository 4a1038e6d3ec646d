"""The linearized 2D model per Fourier mode (`2Dsystem` about the radial solution), discretized in X.

Notation (``docs/stability.md``). Reference polar coordinates (X, Theta) on the initial annulus
r0 <= X <= r_out, and tensor components in the polar basis (e_R, e_Theta) at the material point,
flattened row-major as (RR, RT, TR, TT). The base state is the radial solution on the Lagrangian
solver's own mesh: nodal radii r(X), and per element (midpoint quadrature, as the solver) the
inelastic log-stretches a, b, i.e. F0 = diag(dr/dX, r/X), G0 = diag(e^a, e^b), H0 = diag(1 - k_H, k_H).

A perturbation of mode n has the position x = r e_R + (u(X) cos n Theta) e_R + (w(X) sin n Theta) e_Theta
and inelastic state G = G0 + dG, with dG_RR, dG_TT proportional to cos n Theta and dG_RT, dG_TR to
sin n Theta (the base is mirror-symmetric, so the tangents never mix the two). Storing the cos
amplitudes on the diagonal and the sin amplitudes off it (the "amplitude matrix"), every
linearized tensor relation of the model is the same 4x4 tangent acting on amplitude matrices:

    dF^ = B_n (u_i, w_i, u_i+1, w_i+1),     (eq. S1, the mode's displacement gradient)
    dP^ = C dF^ + D dG^ + E dh,             (eq. S2, C = dP/dF, D = dP/dG, E = dP/dH)
    d/dt dG^ = Phi_F dF^ + Phi_G dG^ + Phi_H dh,   (eq. S3, Phi = F_e^-1 Gamma(sigma) F, `2Dsystem`)

with P = J sigma(F G^-1, H) F^-T the Piola stress of :mod:`woundflow.solvers.fem2d` and dh the
amplitude of the fiber tensor's perturbation dH = dh (e_R e_T + e_T e_R) sin n Theta. The tangents
are the closed-form linearization of :func:`piola_and_rate` (compiled, :func:`tangents`), tested
against complex-step derivatives of :func:`woundflow.constitutive.planar_stress_tensor` and
:func:`woundflow.constitutive.inelastic_rate_tensor` themselves (:func:`tangents_reference`).
The equilibrium (the 2D weak form integrated over Theta, divided by pi) is

    K_n(t) (u, w) = - sum_e h_e X_e B_n^T (D dG^ + E dh),          (eq. S4)
    K_n = sum_e h_e X_e B_n^T C B_n + (tau / R) [[n^2, n], [n, 1]] at the border node,

the last term the second variation of tau x border length (``docs/stability.md``; with the base
stress sigma_rr(R) = tau / R it gives the Young-Laplace restoring force tau (n^2 - 1) / R^2).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from woundflow import constitutive
from woundflow.params import Params
from woundflow.solvers.fem2d import cofactor2, inv2, mul2
from woundflow.stability import _loops

_STEP = 1e-30
_UNIT = np.zeros((4, 2, 2))
for _k in range(4):
    _UNIT[_k, _k // 2, _k % 2] = 1.0
_SYM = np.array([[0.0, 1.0], [1.0, 0.0]])


@dataclass
class BaseState:
    """The radial solution sampled on a uniform time grid (every half step of the mode integration).

    Attributes:
        time: Grid times (h), ``time[2 j]`` the full steps.
        X: Nodes of the material coordinate (um), ``X[0] = r0`` the border.
        r: Nodal radii (time, node).
        a, b: Inelastic log-stretches ln g_r, ln g_th per element (time, element).
        closure_time: Closure time of the base (h, NaN if it did not close by the grid's end).
    """

    time: np.ndarray
    X: np.ndarray
    r: np.ndarray
    a: np.ndarray
    b: np.ndarray
    closure_time: float


def sample_base(
    params: Params, t_end: float, dt: float, n_cells: int, grading: float, tol: float, kink_events: bool = False
) -> BaseState:
    """Run the Lagrangian radial solver and record its state every ``dt / 2`` up to closure or ``t_end``.

    The last interval is shortened so that the grid ends exactly at the closure time (minus 1e-9 h).
    With tension-only fibers the solver steps over the kink crossings by default (``kink_events``
    False; the error control keeps them to ``tol``): the mode integration (fixed RK4 steps of the
    tangents, which jump at a crossing) is first order there anyway, and locating the ~400 crossings
    of the 200-cell base made it 3-10x costlier for a change of the growth below 6e-4 (docs/stability.md).

    Raises:
        SolverError: The radial solver failed.
    """
    from woundflow.solvers import base, lagrangian

    method = base.get_method("lagrangian")
    opts = base.check_options(method, dict(n_cells=n_cells, grading=grading, tol=tol, kink_events=kink_events))
    stepper = lagrangian.LagrangianStepper(params, opts)
    times, rs, ys = [0.0], [stepper.r.copy()], [stepper.y.copy()]

    def record(t: float) -> None:
        times.append(t)
        rs.append(stepper.r.copy())
        ys.append(stepper.y.copy())

    closure = math.nan
    t0 = 0.0
    while t0 < t_end - 1e-9:
        step = min(dt, t_end - t0)
        saved, kept = _save(stepper), len(times)
        closed = stepper.advance(t0 + 0.5 * step)
        if not closed:
            record(t0 + 0.5 * step)
            closed = stepper.advance(t0 + step)
        if not closed:
            record(t0 + step)
            t0 += step
            continue
        # closed within this step: redo it, shortened to end just before the closure
        closure = stepper.t
        _restore(stepper, saved)
        del times[kept:], rs[kept:], ys[kept:]
        step = closure - 1e-9 - t0
        if step > 1e-6:
            for target in (t0 + 0.5 * step, t0 + step):
                stepper.advance(target)
                record(target)
        break
    y = np.array(ys)
    n_el = stepper.n_el
    return BaseState(np.array(times), stepper.X.copy(), np.array(rs), y[:, :n_el], y[:, n_el:], closure)


def _save(stepper):
    return (stepper.y.copy(), stepper.r.copy(), stepper.k_first.copy(), stepper.v.copy(), stepper.scalars.copy())


def _restore(stepper, saved) -> None:
    stepper.y[:], stepper.r[:], stepper.k_first[:], stepper.v[:], stepper.scalars[:] = saved
    stepper.closed = False


@dataclass
class Tangents:
    """Per grid time and element: the 4x4 tangents of eq. S2 and S3 (and the quadrature weights).

    ``c[t, e]`` is dP^/dF^ (rows: the Piola amplitude's components, columns: the direction), likewise
    ``d`` (dP/dG), ``e`` (dP/dH along e_R e_T + e_T e_R, shape (time, element, 4)), ``phi_f``,
    ``phi_g``, ``phi_h``.
    """

    c: np.ndarray
    d: np.ndarray
    e: np.ndarray
    phi_f: np.ndarray
    phi_g: np.ndarray
    phi_h: np.ndarray
    weight: np.ndarray  # (element,) h_e X_e
    X_mid: np.ndarray
    h: np.ndarray


def piola_and_rate(f: np.ndarray, g: np.ndarray, h: np.ndarray, params: Params) -> tuple[np.ndarray, np.ndarray]:
    """P = J sigma(F G^-1, H) F^-T and dG/dt = F_e^-1 Gamma(sigma) F (`2Dsystem`), real or complex 2x2 stacks."""
    p = params
    fe = mul2(f, inv2(g))
    sigma = constitutive.planar_stress_tensor(fe, h, p.mu, p.eta, p.tension_only)
    rate = constitutive.inelastic_rate_tensor(sigma, p.gamma, p.beta, p.zeta)
    return mul2(sigma, cofactor2(f)), mul2(mul2(inv2(fe), rate), f)


def base_tensors(params: Params, base: BaseState) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """F0, G0 (time, element, 2, 2) and H0 (2, 2) of the base state in the polar basis."""
    X = base.X
    h = np.diff(X)
    x_mid = 0.5 * (X[1:] + X[:-1])
    r_mid = 0.5 * (base.r[:, 1:] + base.r[:, :-1])
    f0 = np.zeros(base.a.shape + (2, 2))
    f0[..., 0, 0] = np.diff(base.r, axis=1) / h
    f0[..., 1, 1] = r_mid / x_mid
    g0 = np.zeros_like(f0)
    g0[..., 0, 0] = np.exp(base.a)
    g0[..., 1, 1] = np.exp(base.b)
    return f0, g0, np.diag([1.0 - params.k_h, params.k_h])


#: The five complex-step directions (F, G, H) of :func:`tangents` and the columns each one gives: at a
#: diagonal (mirror-symmetric) base a diagonal direction answers on the diagonal components only and
#: an off-diagonal one off it, so one evaluation carries a diagonal and an off-diagonal column.
_DIRECTIONS = (
    ("f", (0, 1), None),  # dF = E_RR + E_RT: columns RR (diagonal rows), RT (off-diagonal rows)
    ("f", (3, 2), None),  # dF = E_TT + E_TR
    ("g", (0, None), "h"),  # dG = E_RR, dH = e_R e_T + e_T e_R: column RR of D, and E
    ("g", (3, 1), None),  # dG = E_TT + E_RT
    ("g", (None, 2), None),  # dG = E_TR
)
_DIAG, _OFF = [0, 3], [1, 2]


def base_stretches(base: BaseState) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """F_RR = dr/dX, F_TT = r/X (element midpoints), G_RR = e^a, G_TT = e^b per (grid time, element)."""
    X = base.X
    x_mid = 0.5 * (X[1:] + X[:-1])
    f_rr = np.diff(base.r, axis=1) / np.diff(X)
    f_tt = 0.5 * (base.r[:, 1:] + base.r[:, :-1]) / x_mid
    return f_rr, f_tt, np.exp(base.a), np.exp(base.b)


def law(params: Params) -> tuple:
    """The constitutive constants of :func:`_loops.tangents`: (h_RR, h_TT, mu, eta, tension_only, gamma, beta, zeta)."""
    p = params
    return (
        1.0 - float(p.k_h),
        float(p.k_h),
        float(p.mu),
        float(p.eta),
        bool(p.tension_only),
        float(p.gamma),
        float(p.beta),
        float(p.zeta),
    )


def tangents(params: Params, base: BaseState) -> Tangents:
    """The tangents of eq. S2, S3 at every grid time and element, compiled (:func:`_loops.tangents`).

    The linearization of :func:`piola_and_rate` at the diagonal base, in closed form and real
    arithmetic (``docs/stability.md`` sec. 1); :func:`tangents_reference` (complex steps of
    :func:`woundflow.constitutive.planar_stress_tensor` itself) is its test reference.
    (:func:`integrate` makes them row by row inside the compiled loop instead.)
    """
    X = base.X
    h = np.diff(X)
    x_mid = 0.5 * (X[1:] + X[:-1])
    shape = base.a.shape
    stretches = [np.ascontiguousarray(v).ravel() for v in base_stretches(base)]
    size = stretches[0].size
    c, d, phi_f, phi_g = (np.zeros((size, 4, 4)) for _ in range(4))
    e, phi_h = np.zeros((size, 4)), np.zeros((size, 4))
    f_rr, f_tt, g_rr, g_tt = stretches
    h_rr, h_tt, mu, eta, tension_only, gamma, beta, zeta = law(params)
    _loops.tangents(
        f_rr, f_tt, g_rr, g_tt, h_rr, h_tt, mu, eta, tension_only, gamma, beta, zeta, c, d, e, phi_f, phi_g, phi_h
    )
    m44, m4 = shape + (4, 4), shape + (4,)
    return Tangents(
        c.reshape(m44),
        d.reshape(m44),
        e.reshape(m4),
        phi_f.reshape(m44),
        phi_g.reshape(m44),
        phi_h.reshape(m4),
        h * x_mid,
        x_mid,
        h,
    )


def tangents_reference(params: Params, base: BaseState) -> Tangents:
    """Complex-step tangents of eq. S2, S3 by NumPy on the constitutive law itself (the reference of :func:`tangents`).

    The base is diagonal in the polar basis, so the tangents map diagonal amplitude components to
    diagonal ones and off-diagonal to off-diagonal (``tests/test_stability.py`` checks it against
    nine separate directions); each evaluation perturbs one of each (:data:`_DIRECTIONS`).
    """
    f0, g0, h0 = base_tensors(params, base)
    shape = f0.shape
    df = np.zeros((5,) + shape, complex)
    dg = np.zeros_like(df)
    dh = np.zeros((5, 2, 2), complex)
    for k, (which, (diag, off), extra) in enumerate(_DIRECTIONS):
        target = df if which == "f" else dg
        for column in (diag, off):
            if column is not None:
                target[k] += 1j * _STEP * _UNIT[column]
        if extra == "h":
            dh[k] = 1j * _STEP * _SYM
    piola, rate = piola_and_rate(f0[None] + df, g0[None] + dg, h0 + dh[:, None, None], params)
    out = {}
    for name, values in (("p", piola), ("r", rate)):
        flat = values.imag.reshape((5,) + shape[:2] + (4,)) / _STEP
        dfdx = np.zeros(shape[:2] + (4, 4))
        dgdx = np.zeros(shape[:2] + (4, 4))
        for k, (which, (diag, off), _) in enumerate(_DIRECTIONS):
            target = dfdx if which == "f" else dgdx
            if diag is not None:
                target[..., _DIAG, diag] = flat[k][..., _DIAG]
            if off is not None:
                target[..., _OFF, off] = flat[k][..., _OFF]
        dhdx = np.zeros(shape[:2] + (4,))
        dhdx[..., _OFF] = flat[2][..., _OFF]
        out[name] = (dfdx, dgdx, dhdx)
    X = base.X
    h = np.diff(X)
    x_mid = 0.5 * (X[1:] + X[:-1])
    (c, d, e), (phi_f, phi_g, phi_h) = ([np.ascontiguousarray(v) for v in out[k]] for k in ("p", "r"))
    return Tangents(c, d, e, phi_f, phi_g, phi_h, h * x_mid, x_mid, h)


def mode_gradients(X: np.ndarray, modes: np.ndarray) -> np.ndarray:
    """B_n of eq. S1 per mode and element, (mode, element, 4, 4): dF^ from (u_i, w_i, u_i+1, w_i+1).

    dF^_RR = u', dF^_RT = -(n u + w)/X, dF^_TR = w', dF^_TT = (u + n w)/X (u, w at the midpoint).
    """
    h = np.diff(X)
    inv = 0.5 / (0.5 * (X[1:] + X[:-1]))
    n_el = h.size
    b0 = np.zeros((n_el, 4, 4))
    b1 = np.zeros((n_el, 4, 4))
    b0[:, 0, 0], b0[:, 0, 2] = -1.0 / h, 1.0 / h
    b0[:, 2, 1], b0[:, 2, 3] = -1.0 / h, 1.0 / h
    b0[:, 1, 1] = b0[:, 1, 3] = -inv
    b1[:, 1, 0] = b1[:, 1, 2] = -inv
    b0[:, 3, 0] = b0[:, 3, 2] = inv
    b1[:, 3, 1] = b1[:, 3, 3] = inv
    n = np.asarray(modes, dtype=float)[:, None, None, None]
    return b0[None] + n * b1[None]


_KL = 3  # half bandwidth of K_n: node i's two dofs couple to node i +- 1's


@dataclass
class ModeSolution:
    """The linear solution of every mode at the full steps of the grid.

    Attributes:
        time: Full-step times (h).
        u, w: Nodal amplitudes (time, mode, node) of x - x0 = u cos(n Theta) e_R + w sin(n Theta) e_Theta (um).
        g: Inelastic amplitudes (time, mode, element, 4).
        loss_time: Per mode, the first time K_n(t) is singular (its determinant changes sign;
            linear in time between grid points), NaN if never. The solution is NaN after it.
        det_sign: sign of det K_n(t) / det K_n(0) at every grid time (time grid, mode).
        negative: number of negative eigenvalues of K_n(t) (time grid, mode).
        tension_compliance: s_n(t) = v^T K_n(t)^-1 v, v = (n, 1) on the border dofs (time grid, mode):
            with a frozen base, det(K_n + d_tau v v^T / R) = det K_n (1 + d_tau s_n / R) (rank one).
        radius: R(t) on the whole grid.
    """

    time: np.ndarray
    u: np.ndarray
    w: np.ndarray
    g: np.ndarray
    loss_time: np.ndarray
    det_sign: np.ndarray
    negative: np.ndarray
    tension_compliance: np.ndarray
    radius: np.ndarray


class ModeSystem:
    """Eq. S1-S4 of a set of modes on one base: the law, the modes, the fiber perturbation, the tension."""

    def __init__(self, params: Params, base: BaseState, modes: np.ndarray, dh: np.ndarray) -> None:
        self.params, self.base = params, base
        self.weight = np.diff(base.X) * 0.5 * (base.X[1:] + base.X[:-1])  # h_e X_e
        self.modes = np.asarray(modes, dtype=float)
        self.dh = np.ascontiguousarray(dh, dtype=float)  # (mode, element) amplitude of dH
        self.tension = float(params.border_tension)
        self.n_node = base.X.size
        self.n_dof = 2 * self.n_node


def integrate(system: ModeSystem, g0: np.ndarray) -> ModeSolution:
    """Classical Runge-Kutta (RK4) for eq. S3 on the base grid (stages at the recorded half steps).

    Compiled per mode (:func:`_loops.integrate_modes`: K_n assembled and factored by a banded LU at
    every grid time, stages 2 and 3 sharing the midpoint's factors). A mode whose K_n turns singular
    in a step is stopped there (NaN from then on); its loss time is located within the step by
    :func:`locate_loss`.
    """
    base = system.base
    time = base.time
    n_full = (time.size - 1) // 2
    n_mode = system.modes.size
    out_q = np.full((n_full + 1, n_mode, system.n_dof), np.nan)
    out_g = np.full((n_full + 1,) + g0.shape, np.nan)
    sign = np.empty((time.size, n_mode))
    logdet = np.empty((time.size, n_mode))
    compliance = np.empty((time.size, n_mode))
    negative = np.empty((time.size, n_mode), np.int64)
    lost_row = np.empty(n_mode, np.int64)
    radius = np.ascontiguousarray(base.r[:, 0])
    _loops.integrate_modes(
        time,
        base.X,
        radius,
        tuple(np.ascontiguousarray(v) for v in base_stretches(base)),
        law(system.params),
        system.weight,
        system.modes,
        system.dh,
        system.tension,
        np.ascontiguousarray(g0, dtype=float),
        out_q,
        out_g,
        sign,
        logdet,
        compliance,
        negative,
        lost_row,
    )
    loss = np.full(n_mode, np.nan)
    for m in np.flatnonzero(lost_row >= 0):
        loss[m] = locate_loss(system, int(lost_row[m]), float(system.modes[m]), int(negative[0, m]))
    return ModeSolution(
        time[::2], out_q[..., 0::2], out_q[..., 1::2], out_g, loss, sign, negative, compliance, radius.copy()
    )


def interpolated_base(base: BaseState, rows: slice, t: float) -> BaseState:
    """The base at time t within a step (rows j, j + 1, j + 2): quadratic interpolation of r, a, b in time."""
    times = base.time[rows]
    w = np.ones(3)
    for i in range(3):
        for k in range(3):
            if k != i:
                w[i] *= (t - times[k]) / (times[i] - times[k])
    r, a, b = (np.tensordot(w, values[rows], axes=1)[None] for values in (base.r, base.a, base.b))
    return BaseState(np.array([t]), base.X, r, a, b, math.nan)


def stiffness_sign(system: ModeSystem, base: BaseState, n: float) -> tuple[float, int]:
    """(sign of det K_n, number of negative eigenvalues of K_n) of one mode at the single time of ``base``."""
    tg = tangents(system.params, base)
    ab = np.zeros((3 * _KL + 1, system.n_dof))
    piv = np.zeros(system.n_dof, np.int64)
    v = np.empty(system.n_dof)
    radius = float(base.r[0, 0])
    sign, _, _, negative = _loops.factor_row(tg.c[0], tg.weight, base.X, n, system.tension, radius, ab, piv, v)
    return sign, negative


def locate_loss(system: ModeSystem, j: int, n: float, negative0: int, tol: float = 1e-6) -> float:
    """The time in the step of rows j..j+2 where K_n first turns singular (bisection to ``tol`` h).

    K_n is evaluated on the base interpolated quadratically in time within the step
    (:func:`interpolated_base`), so the loss time does not depend on the step (an O(dt^3) error of
    the interpolation) as a linear interpolation of the determinant between rows would. The test is
    the one of the integration: the sign of det K_n and its number of negative eigenvalues against
    those at t = 0 (``negative0``).
    """
    base = system.base
    rows = slice(j, j + 3)
    times = base.time[rows]
    sign0 = stiffness_sign(system, interpolated_base(base, rows, times[0]), n)[0]

    def intact(t: float) -> bool:
        sign, negative = stiffness_sign(system, interpolated_base(base, rows, t), n)
        return sign == sign0 and negative == negative0

    lo, hi = (times[0], times[1]) if not intact(times[1]) else (times[1], times[2])
    while hi - lo > tol:
        mid = 0.5 * (lo + hi)
        if intact(mid):
            lo = mid
        else:
            hi = mid
    return float(0.5 * (lo + hi))
