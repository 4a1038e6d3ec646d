"""Numerical kernel of the Lagrangian solver, written once for two backends.

Formulation. Material coordinate X in [r0, r_out] (initial radius). Along a material
point the elastic stretches obey `eq:radial_system`, which integrates to the
multiplicative split F = F_e G:

    f_er = (dr/dX) / g_r,   f_eth = (r/X) / g_th,
    d ln g_r / dt = gamma + gamma_Dr(sigma),   d ln g_th / dt = gamma + gamma_Dth(sigma),

since d ln f_eth/dt = v/r - gamma - gamma_Dth and d ln(r/X)/dt = v/r (likewise for
f_er with dv/dr). The inelastic log-stretches a = ln g_r, b = ln g_th are the state;
the current radius r(X) follows from the quasi-static equilibrium
d(r sigma_rr)/dX = sigma_thth dr/dX (the equilibrium of `eq:radial_system` times r)
with sigma_rr = 0 at X = r0 (traction-free front, R = r(r0)) and r(r_out) = r_out
(v = 0 there), `eq:bc`; with a border line tension tau the front condition is
sigma_rr(R) = tau / R (``Params.border_tension``, docs/well-posedness.md).

Discretization. Linear finite elements for r on the nodes of X with one-point
(midpoint) quadrature; a, b live at the element midpoints, as internal variables at
quadrature points do. The weak form int (r s_rr dw/dX + s_thth dr/dX w) dX = 0 gives a
tridiagonal residual in r, solved by Newton's method with the analytic Jacobian.
The velocity v = dr/dt at any instant solves the time-derivative of the equilibrium,
K v = -dF/da da/dt - dF/db db/dt, with the same tridiagonal K. Time: an embedded
explicit Runge-Kutta pair with error control on (a, b); each stage solves the
equilibrium (warm-started), so the DAE is integrated as an ODE in (a, b).

Backends (:mod:`woundflow.solvers.backends`, shared with the Eulerian kernel). This
module, imported normally, is the plain NumPy backend (its functions are interpreted; the
tridiagonal solve is LAPACK's banded LU). :func:`load_backend` executes this same source a
second time as another module with numba's ``njit`` injected, which compiles every kernel
function (and a Thomas tridiagonal solve). One source, two backends; module-level functions
(not closures) so that numba's on-disk cache works across processes.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import NamedTuple

import numpy as np

from woundflow import constitutive
from woundflow.solvers import backends, base

__all__ = [
    "Tableau",
    "TABLEAUS",
    "STATUS_MESSAGES",
    "N_SCALARS",
    "T",
    "DT",
    "AREAL_MIN",
    "ONSET_TIME",
    "ONSET_X",
    "ONSET_RADIUS",
    "CLOSURE_TIME",
    "N_STEPS",
    "N_REJECTED",
    "FAIL_TIME",
    "FAIL_VALUE",
    "N_KINK_EVENTS",
    "KINK_TOL",
    "advance_dense",
    "advance_to_each",
    "hermite_value",
    "load_backend",
]


class Tableau(NamedTuple):
    """An explicit embedded Runge-Kutta pair (FSAL: last stage = first of the next step)."""

    a: np.ndarray  # (s, s) stage coefficients
    b: np.ndarray  # (s,) weights of the propagated solution
    e: np.ndarray  # (s,) weights of the error estimate (b - b_embedded)
    c: np.ndarray  # (s,) nodes
    order: int  # order of the propagated solution
    error_order: int  # order of the embedded one (step control exponent 1/(error_order + 1))


def _bogacki_shampine() -> Tableau:
    a = np.zeros((4, 4))
    a[1, 0] = 1 / 2
    a[2, 1] = 3 / 4
    a[3, :3] = [2 / 9, 1 / 3, 4 / 9]
    b = np.array([2 / 9, 1 / 3, 4 / 9, 0.0])
    b_low = np.array([7 / 24, 1 / 4, 1 / 3, 1 / 8])
    return Tableau(a, b, b - b_low, np.array([0.0, 0.5, 0.75, 1.0]), 3, 2)


def _dormand_prince() -> Tableau:
    a = np.zeros((7, 7))
    a[1, :1] = [1 / 5]
    a[2, :2] = [3 / 40, 9 / 40]
    a[3, :3] = [44 / 45, -56 / 15, 32 / 9]
    a[4, :4] = [19372 / 6561, -25360 / 2187, 64448 / 6561, -212 / 729]
    a[5, :5] = [9017 / 3168, -355 / 33, 46732 / 5247, 49 / 176, -5103 / 18656]
    a[6, :6] = [35 / 384, 0, 500 / 1113, 125 / 192, -2187 / 6784, 11 / 84]
    b = a[6].copy()
    b_low = np.array([5179 / 57600, 0, 7571 / 16695, 393 / 640, -92097 / 339200, 187 / 2100, 1 / 40])
    c = np.array([0, 1 / 5, 3 / 10, 4 / 5, 8 / 9, 1, 1])
    return Tableau(a, b, b - b_low, c, 5, 4)


TABLEAUS: dict[str, Tableau] = {"bs3": _bogacki_shampine(), "dopri5": _dormand_prince()}

# Named slots of the float64 scalar-state vector shared between the kernel and its driver.
# Module-level integers, so that numba compiles them in as constants.
T = 0  #: current time (h)
DT = 1  #: next step size (h)
AREAL_MIN = 2  #: minimum areal rate dv/dr + v/r at the current time (1/h)
ONSET_TIME = 3  #: constriction onset time (h), NaN until it happens
ONSET_X = 4  #: material coordinate of the onset (um)
ONSET_RADIUS = 5  #: current radius of that material point at onset (um)
CLOSURE_TIME = 6  #: closure time (h), NaN until it happens
N_STEPS = 7  #: accepted steps
N_REJECTED = 8  #: rejected adaptive steps
FAIL_TIME = 9  #: time of a failure (h)
FAIL_VALUE = 10  #: the value a failure message reports (Newton correction, step, X...)
N_KINK_EVENTS = 11  #: steps ended at a crossing of the tension-only fibers' kink I_k = 1
N_SCALARS = 12

#: An element within this of the kink I_k = 1 at a step's start is on it (not an event).
KINK_TOL = 1e-11
#: A kink crossing is located to this fraction of the step (the kept step overshoots it by less):
#: the overshoot delta leaves a local error O(delta^2), below the scheme's O(h^4) while delta < h^2.
KINK_STEP_TOL = 1e-3

STATUS_OK, STATUS_CLOSED, STATUS_NEWTON, STATUS_STEP, STATUS_MAX_STEPS, STATUS_NONFINITE, STATUS_ELLIPTICITY = range(7)
STEP_OK, STEP_NEWTON, STEP_ELLIPTICITY = range(3)
STATUS_MESSAGES = {
    STATUS_NEWTON: "the mechanical equilibrium did not converge (Newton's method: {value:.3g} um "
    "last correction) - the tissue may be too compressed near the front",
    STATUS_STEP: "the time step fell below {value:.3g} h (the problem became too stiff or singular)",
    STATUS_MAX_STEPS: "the maximum number of time steps ({value:.0f}) was exceeded",
    STATUS_NONFINITE: "a non-finite value appeared in the state",
    STATUS_ELLIPTICITY: "the tissue lost ellipticity at X = {value:.4g} um (d sigma_rr / d f_er <= 0: the fiber "
    "term softens the compressed tissue), so the quasi-static equilibrium has no unique solution beyond this time",
}


_jit: Callable = backends.jit_decorator(globals())


def _banded_solve(lower, diag, upper, rhs):
    """Tridiagonal solve with LAPACK's banded LU (partial pivoting), for the NumPy backend."""
    import scipy.linalg

    ab = np.zeros((3, diag.shape[0]))
    ab[0, 1:] = upper
    ab[1] = diag
    ab[2, :-1] = lower
    return scipy.linalg.solve_banded((1, 1), ab, rhs, check_finite=False)


def _thomas_solve(lower, diag, upper, rhs):
    """Tridiagonal solve (Thomas algorithm) for the compiled backend.

    The equilibrium Jacobian is a discrete 1D elliptic operator (diagonally dominant in
    practice), for which elimination without pivoting is stable; a failed solve shows as
    non-finite values, which the Newton loop reports.
    """
    n = diag.shape[0]
    c = np.empty(n)
    d = np.empty(n)
    c[0] = upper[0] / diag[0] if n > 1 else 0.0
    d[0] = rhs[0] / diag[0]
    for i in range(1, n):
        denom = diag[i] - lower[i - 1] * c[i - 1]
        c[i] = upper[i] / denom if i < n - 1 else 0.0
        d[i] = (rhs[i] - lower[i - 1] * d[i - 1]) / denom
    x = np.empty(n)
    x[n - 1] = d[n - 1]
    for i in range(n - 2, -1, -1):
        x[i] = d[i] - c[i] * x[i + 1]
    return x


if backends.is_compiled(globals()):
    solve_tridiagonal = _jit(_thomas_solve)
else:
    solve_tridiagonal = _banded_solve
stresses = _jit(constitutive.stresses)
stress_tangent = _jit(constitutive.stress_tangent)
rearrangement_rates = _jit(constitutive.rearrangement_rates)
crossing_fraction = _jit(base.crossing_fraction)


@_jit
def element_fields(r, X, a, b, mu, eta, k_h, tension_only):
    h = X[1:] - X[:-1]
    r_mid = 0.5 * (r[1:] + r[:-1])
    dr = r[1:] - r[:-1]
    inv_g_r = np.exp(-a)
    inv_g_th = np.exp(-b)
    f_er = dr / h * inv_g_r
    f_eth = r_mid / (0.5 * (X[1:] + X[:-1])) * inv_g_th
    s_rr, s_tt = stresses(f_er, f_eth, mu, eta, k_h, tension_only)
    return h, r_mid, dr, inv_g_r, inv_g_th, f_er, f_eth, s_rr, s_tt


@_jit
def element_terms(X_l, X_r, r_l, r_r, a, b, mu, eta, k_h, tension_only):
    """One element's stresses and its block of the equilibrium Jacobian, d(res_l, res_r)/d(r_l, r_r).

    For an element [X_l, X_r] with nodal radii r_l, r_r and log-stretches a, b (one-point quadrature at the
    midpoint). One source for :func:`residual_jacobian`'s loop and :func:`velocity`'s split of the element
    that holds the tension-only kink.

    Returns:
        (r_mid, dr, s_rr, s_tt, j_ll, j_lr, j_rl, j_rr, f_er, f_eth, and the stress tangent
        drr_der, drr_deth, dtt_der, dtt_deth).
    """
    h = X_r - X_l
    X_mid = 0.5 * (X_r + X_l)
    r_mid = 0.5 * (r_r + r_l)
    dr = r_r - r_l
    inv_g_r = math.exp(-a)
    inv_g_th = math.exp(-b)
    f_er = dr / h * inv_g_r
    f_eth = r_mid / X_mid * inv_g_th
    s_rr, s_tt = stresses(f_er, f_eth, mu, eta, k_h, tension_only)
    drr_der, drr_deth, dtt_der, dtt_deth = stress_tangent(f_er, f_eth, mu, eta, k_h, tension_only)
    dfer = inv_g_r / h
    dfeth = 0.5 * inv_g_th / X_mid
    dsrr_l = -drr_der * dfer + drr_deth * dfeth
    dsrr_r = drr_der * dfer + drr_deth * dfeth
    dstt_l = -dtt_der * dfer + dtt_deth * dfeth
    dstt_r = dtt_der * dfer + dtt_deth * dfeth
    j_ll = -0.5 * s_rr - r_mid * dsrr_l + 0.5 * dr * dstt_l - 0.5 * s_tt
    j_lr = -0.5 * s_rr - r_mid * dsrr_r + 0.5 * dr * dstt_r + 0.5 * s_tt
    j_rl = 0.5 * s_rr + r_mid * dsrr_l + 0.5 * dr * dstt_l - 0.5 * s_tt
    j_rr = 0.5 * s_rr + r_mid * dsrr_r + 0.5 * dr * dstt_r + 0.5 * s_tt
    return r_mid, dr, s_rr, s_tt, j_ll, j_lr, j_rl, j_rr, f_er, f_eth, drr_der, drr_deth, dtt_der, dtt_deth


def _residual_jacobian_loops(r, X, a, b, mu, eta, k_h, tension_only, border_tension):
    """Nodal residual (free nodes 0..n-1) of the weak equilibrium and its tridiagonal Jacobian.

    The front node carries the line tension's load: the weak form's boundary term
    -R sigma_rr(R) w(r0) = -border_tension w(r0) (sigma_rr(R) = tau / R, independent of r).
    """
    n = r.shape[0] - 1
    res = np.zeros(n + 1)
    diag = np.zeros(n + 1)
    lower = np.empty(n - 1)
    upper = np.empty(n - 1)
    for e in range(n):
        terms = element_terms(X[e], X[e + 1], r[e], r[e + 1], a[e], b[e], mu, eta, k_h, tension_only)
        r_mid, dr, s_rr, s_tt, j_ll, j_lr, j_rl, j_rr = terms[:8]
        res[e] += -r_mid * s_rr + 0.5 * s_tt * dr
        res[e + 1] += r_mid * s_rr + 0.5 * s_tt * dr
        diag[e] += j_ll
        diag[e + 1] += j_rr
        if e < n - 1:
            upper[e] = j_lr
            lower[e] = j_rl
    res[0] += border_tension
    return res[:n], lower, diag[:n], upper


# One loop for both backends (array temporaries would dominate a vectorized form once compiled).
residual_jacobian = _jit(_residual_jacobian_loops)


@_jit
def solve_equilibrium(r_guess, X, a, b, mu, eta, k_h, tension_only, border_tension, tol, max_iter):
    """Newton's method with step halving that keeps every element orientation-preserving.

    With the tension-only fiber law the stress is only piecewise smooth (a kink at
    I_k = 1); the Jacobian is then the one-sided one of :func:`stress_tangent`, a
    generalized Jacobian of the semismooth residual, so the iteration still converges
    locally superlinearly (an element that crosses I_k = 1 costs an extra iteration).

    Returns (r, converged, last correction size).
    """
    r = r_guess.copy()
    n = r.shape[0] - 1
    size = np.inf
    for _ in range(max_iter):
        res, lower, diag, upper = residual_jacobian(r, X, a, b, mu, eta, k_h, tension_only, border_tension)
        step = solve_tridiagonal(lower, diag, upper, -res)
        size = np.max(np.abs(step))
        if not np.isfinite(size):
            return r, False, size
        damping = 1.0
        trial = r.copy()
        for _halving in range(30):
            trial = r.copy()
            trial[:n] += damping * step
            if np.all(trial[1:] - trial[:-1] > 0.0) and trial[0] > 0.0:
                break
            damping *= 0.5
        r = trial
        if size * damping < tol:
            return r, True, size
    return r, False, size


@_jit
def rates(r, X, a, b, gamma, beta, zeta, mu, eta, k_h, tension_only):
    """d(a, b)/dt = gamma + (gamma_Dr, gamma_Dth) at the element stresses."""
    fields = element_fields(r, X, a, b, mu, eta, k_h, tension_only)
    g_dr, g_dth = rearrangement_rates(fields[7], fields[8], beta, zeta)
    return gamma + g_dr, gamma + g_dth


#: A kink closer than this fraction of its element to a node does not split the element (the velocity
#: solve's condensation of the kink node would lose digits; the one-sided element errs by O(this h)).
KINK_SPLIT_MIN = 1e-6


@_jit
def kink_roots(r, X, a, b, k_h):
    """Where the tension-only fibers' kink I_k = 1 lies inside an element: its X, else NaN.

    Between two neighbouring midpoints where I_k - 1 changes sign, the root is extrapolated linearly
    from each side (the two nearest midpoints on that side: I_k - 1 is smooth on either side, but its
    slope in X jumps at the kink, so a chord across it would misplace the root by O(h)), the mean of
    the two estimates (one where only one side has two points; the chord where neither has), clamped
    to the two midpoints; the element that holds it gets it. The root is O(h^2) accurate. Roots within
    :data:`KINK_SPLIT_MIN` of an element's node, and a second root in one element, are left out.

    Returns:
        (root X per element or NaN, whether the part left of the root is on the tension side I_k > 1).
    """
    n_el = X.shape[0] - 1
    g = kink_excess(r, np.concatenate((a, b)), X, k_h)
    xm = 0.5 * (X[1:] + X[:-1])
    root = np.full(n_el, np.nan)
    left_on = np.zeros(n_el, dtype=np.bool_)
    for e in range(n_el - 1):
        if (g[e] > 0.0) == (g[e + 1] > 0.0):
            continue
        total = 0.0
        count = 0
        if e >= 1 and (g[e - 1] > 0.0) == (g[e] > 0.0) and g[e - 1] != g[e]:
            total += xm[e] - g[e] * (xm[e] - xm[e - 1]) / (g[e] - g[e - 1])
            count += 1
        if e + 2 < n_el and (g[e + 2] > 0.0) == (g[e + 1] > 0.0) and g[e + 2] != g[e + 1]:
            total += xm[e + 1] - g[e + 1] * (xm[e + 2] - xm[e + 1]) / (g[e + 2] - g[e + 1])
            count += 1
        x = total / count if count > 0 else xm[e] - g[e] * (xm[e + 1] - xm[e]) / (g[e + 1] - g[e])
        x = min(max(x, xm[e]), xm[e + 1])
        holder = e if x <= X[e + 1] else e + 1
        fraction = (x - X[holder]) / (X[holder + 1] - X[holder])
        if np.isnan(root[holder]) and KINK_SPLIT_MIN < fraction < 1.0 - KINK_SPLIT_MIN:
            root[holder] = x
            left_on[holder] = g[e] > 0.0
    # Between the front node and the first midpoint no midpoint lies on the front's side: the root is
    # extrapolated from the first two midpoints (both on the other side), where it falls inside the first
    # element's front half.
    if n_el >= 2 and np.isnan(root[0]) and (g[0] > 0.0) == (g[1] > 0.0) and g[1] != g[0]:
        x = xm[0] - g[0] * (xm[1] - xm[0]) / (g[1] - g[0])
        fraction = (x - X[0]) / (X[1] - X[0])
        if KINK_SPLIT_MIN < fraction < 0.5:
            root[0] = x
            left_on[0] = not g[0] > 0.0
    return root, left_on


@_jit
def _element_velocity_terms(X_l, X_r, r_l, r_r, a, b, a_dot, b_dot, mu, eta, k_h, tension_only):
    """One element's velocity-problem terms: d(res_l, res_r)/d(r_l, r_r) and d/dt at fixed r.

    The element terms of :func:`residual_jacobian` (``J``: ll, lr, rl, rr; :func:`element_terms`) and of
    :func:`velocity`'s forcing (``F``: l, r), for an element [X_l, X_r] with nodal radii r_l, r_r and
    log-stretches a, b.
    """
    terms = element_terms(X_l, X_r, r_l, r_r, a, b, mu, eta, k_h, tension_only)
    r_mid, dr, _, _, j_ll, j_lr, j_rl, j_rr, f_er, f_eth, drr_der, drr_deth, dtt_der, dtt_deth = terms
    srr_dot = -(drr_der * f_er * a_dot + drr_deth * f_eth * b_dot)
    stt_dot = -(dtt_der * f_er * a_dot + dtt_deth * f_eth * b_dot)
    f_l = -r_mid * srr_dot + 0.5 * dr * stt_dot
    f_r = r_mid * srr_dot + 0.5 * dr * stt_dot
    return j_ll, j_lr, j_rl, j_rr, f_l, f_r


@_jit
def velocity(r, X, a, b, a_dot, b_dot, mu, eta, k_h, tension_only):
    """Nodal velocity from the time-differentiated equilibrium (v = 0 at r_out).

    With the tension-only fiber law the stress tangent jumps at the kink I_k = 1, and so does dv/dX;
    one linear element across it would make v first order in space. The element that holds the kink
    (:func:`kink_roots`) is solved as two elements, one on each side's law, with a node on the kink
    (r there linear in the element), which is condensed out: the velocity problem on a mesh fitted to
    the kink (docs/verification.md section 2.1).
    """
    h, r_mid, dr, inv_g_r, inv_g_th, f_er, f_eth, s_rr, s_tt = element_fields(r, X, a, b, mu, eta, k_h, tension_only)
    drr_der, drr_deth, dtt_der, dtt_deth = stress_tangent(f_er, f_eth, mu, eta, k_h, tension_only)
    # f_er = lambda_r exp(-a): d f_er / dt at fixed r is -f_er da/dt.
    srr_dot = -(drr_der * f_er * a_dot + drr_deth * f_eth * b_dot)
    stt_dot = -(dtt_der * f_er * a_dot + dtt_deth * f_eth * b_dot)
    n = r.shape[0] - 1
    forcing = np.zeros(n + 1)
    forcing[:-1] += -r_mid * srr_dot + 0.5 * dr * stt_dot
    forcing[1:] += r_mid * srr_dot + 0.5 * dr * stt_dot
    _, lower, diag, upper = residual_jacobian(r, X, a, b, mu, eta, k_h, tension_only, 0.0)
    if tension_only and eta > 0.0:
        root, left_on = kink_roots(r, X, a, b, k_h)
        for e in range(n):
            if np.isnan(root[e]):
                continue
            x = root[e]
            r_k = r[e] + (x - X[e]) / (X[e + 1] - X[e]) * (r[e + 1] - r[e])
            # the whole element's terms out, its two parts' in (left: nodes e, k; right: k, e + 1)
            w = _element_velocity_terms(
                X[e], X[e + 1], r[e], r[e + 1], a[e], b[e], a_dot[e], b_dot[e], mu, eta, k_h, True
            )
            eta_l = eta if left_on[e] else 0.0
            eta_r = 0.0 if left_on[e] else eta
            left = _element_velocity_terms(X[e], x, r[e], r_k, a[e], b[e], a_dot[e], b_dot[e], mu, eta_l, k_h, False)
            right = _element_velocity_terms(
                x, X[e + 1], r_k, r[e + 1], a[e], b[e], a_dot[e], b_dot[e], mu, eta_r, k_h, False
            )
            # the kink node's row: left.j_rl v_e + (left.j_rr + right.j_ll) v_k + right.j_lr v_e+1 + f_k = 0
            d = left[3] + right[0]
            f_k = left[5] + right[4]
            diag[e] += left[0] - left[1] * left[2] / d - w[0]
            forcing[e] += left[4] - left[1] * f_k / d - w[4]
            forcing[e + 1] += right[5] - right[2] * f_k / d - w[5]
            if e < n - 1:
                upper[e] += -left[1] * right[1] / d - w[1]
                lower[e] += -right[2] * left[2] / d - w[2]
                diag[e + 1] += right[3] - right[2] * right[1] / d - w[3]
    v = np.zeros(n + 1)
    v[:n] = solve_tridiagonal(lower, diag, upper, -forcing[:n])
    return v


@_jit
def radial_tangent_minimum(r, X, a, b, mu, eta, k_h, tension_only):
    """Smallest d sigma_rr / d f_er over the elements, and the X where it is.

    The radial equilibrium is elliptic (a well-posed boundary-value problem for r)
    only while this stays positive; it is the coefficient of r'' in the equilibrium.
    """
    smallest = np.inf
    where = X[0]
    for e in range(X.shape[0] - 1):
        f_er = (r[e + 1] - r[e]) / (X[e + 1] - X[e]) * math.exp(-a[e])
        f_eth = 0.5 * (r[e + 1] + r[e]) / (0.5 * (X[e + 1] + X[e])) * math.exp(-b[e])
        value = stress_tangent(f_er, f_eth, mu, eta, k_h, tension_only)[0]
        if value < smallest:
            smallest = value
            where = 0.5 * (X[e + 1] + X[e])
    return smallest, where


@_jit
def ellipticity_crossing(r_old, y_old, r_new, y_new, X, mu, eta, k_h, tension_only):
    """X of an element whose f_er jumped across its non-elliptic band in one step, else -1.

    d sigma_rr / d f_er times f_er^3 is the cubic 4 A u^3 + 2 c u^2 + 2 mu / f_eth^2 in
    u = f_er^2, with A = eta (1 - k_h)^2 and c = mu + eta (1 - k_h)(k_h f_eth^2 - 1). It
    has a negative band (the fibers soften the compressed tissue) iff
    c^3 / (27 A^2) + mu / f_eth^2 < 0, centred on u* = -c / (3 A). A state on either side
    is elliptic, so checking states alone misses a snap through the band; f_eth moves
    continuously (it is r/X over g_th), f_er is what can jump.
    """
    A = eta * (1.0 - k_h) ** 2
    if A <= 0.0 or tension_only:
        # Tension-only fibers never soften: d sigma_rr / d f_er > 0 for every state.
        return -1.0
    n_el = X.shape[0] - 1
    for e in range(n_el):
        h = X[e + 1] - X[e]
        X_mid = 0.5 * (X[e + 1] + X[e])
        f_eth = 0.5 * (r_new[e + 1] + r_new[e]) / X_mid * math.exp(-y_new[n_el + e])
        c = mu + eta * (1.0 - k_h) * (k_h * f_eth * f_eth - 1.0)
        if c >= 0.0 or c**3 / (27.0 * A * A) + mu / (f_eth * f_eth) >= 0.0:
            continue
        centre = -c / (3.0 * A)
        u_old = ((r_old[e + 1] - r_old[e]) / h * math.exp(-y_old[e])) ** 2
        u_new = ((r_new[e + 1] - r_new[e]) / h * math.exp(-y_new[e])) ** 2
        if (u_old - centre) * (u_new - centre) < 0.0:
            return X_mid
    return -1.0


@_jit
def areal_minimum(r, v, X, front=np.nan):
    """Minimum of the areal rate dv/dr + v/r, and where it is (X and r).

    Candidates: every element midpoint, and both boundary nodes, where the midpoint
    values are extrapolated linearly in X; without the boundary nodes an onset at the
    front would be seen half an element late (first order in h instead of second).
    ``front``: the front node's rate where it is known otherwise (:func:`front_areal_rates`),
    instead of the extrapolation.
    """
    rate = (v[1:] - v[:-1]) / (r[1:] - r[:-1]) + 0.5 * (v[1:] + v[:-1]) / (0.5 * (r[1:] + r[:-1]))
    X_mid = 0.5 * (X[1:] + X[:-1])
    i = np.argmin(rate)
    best, where_X, where_r = rate[i], X_mid[i], 0.5 * (r[i] + r[i + 1])
    if np.isnan(front):
        front = rate[0] + (rate[1] - rate[0]) * (X[0] - X_mid[0]) / (X_mid[1] - X_mid[0])
    if front < best:
        best, where_X, where_r = front, X[0], r[0]
    back = rate[-1] + (rate[-2] - rate[-1]) * (X[-1] - X_mid[-1]) / (X_mid[-2] - X_mid[-1])
    if back < best:
        best, where_X, where_r = back, X[-1], r[-1]
    return best, where_X, where_r


@_jit
def front_stretches(r, y, X, mu, eta, k_h, border_tension):
    """The tension-only law's elastic stretches (f_er, f_eth) at the front, from the front itself.

    b extrapolated linearly in X from the first two midpoints (b is C^1 across the kink I_k = 1, where
    the slopes of f_er and of the rates jump: O(h^2)), f_eth = (R / X_0) e^-b, and f_er the root of the
    traction condition sigma_rr(f_er, f_eth) = tau / R (Newton's method from f_er's extrapolation).
    """
    n_el = X.shape[0] - 1
    w = (X[0] - 0.5 * (X[0] + X[1])) / (0.5 * (X[2] - X[0]))  # -1/2 on a uniform mesh
    f_eth = r[0] / X[0] * math.exp(-(y[n_el] + w * (y[n_el + 1] - y[n_el])))
    first = (r[1] - r[0]) / (X[1] - X[0]) * math.exp(-y[0])
    f_er = first + w * ((r[2] - r[1]) / (X[2] - X[1]) * math.exp(-y[1]) - first)
    traction = border_tension / r[0]
    for _ in range(50):
        s_rr = stresses(f_er, f_eth, mu, eta, k_h, True)[0]
        step = (s_rr - traction) / stress_tangent(f_er, f_eth, mu, eta, k_h, True)[0]
        f_er -= step
        if abs(step) <= 1e-14 * f_er:
            break
    return f_er, f_eth


@_jit
def event_excess(r, y, X, mu, eta, k_h, border_tension):
    """:func:`kink_excess` of the elements, and I_k - 1 at the front (:func:`front_stretches`) last."""
    n_el = X.shape[0] - 1
    g = np.empty(n_el + 1)
    g[:n_el] = kink_excess(r, y, X, k_h)
    f_er, f_eth = front_stretches(r, y, X, mu, eta, k_h, border_tension)
    g[n_el] = (1.0 - k_h) * f_er * f_er + k_h * f_eth * f_eth - 1.0
    return g


@_jit
def front_areal_rates(r, v, X, y, flow, mu, eta, k_h, border_tension):
    """The areal rate dv/dr + v/r at the front on either side of the tension-only fibers' kink.

    The element rates on both sides of the kink I_k = 1 follow different laws, so their linear
    extrapolation to the front (:func:`areal_minimum`) is O(1) wrong while the kink is in the first
    elements, and the front's rate, which jumps where the fibers there engage, is seen only when
    the first midpoint crosses (half an element late: a first-order onset). Here dv/dr at the
    front comes from the time-differentiated traction condition, d sigma_rr/dt = -tau v / R^2
    (sigma_rr(R) = tau / R, `eq:radial_system`'s border condition with the line tension), with
    d f_er/dt = f_er (dv/dr - da/dt) and d f_eth/dt = f_eth (v/R - db/dt), the stress tangent of
    either side's smooth law (the paper's law with the fibers on, the matrix alone with them off).
    The front's state comes from the front itself, not from the element midpoints (whose f_er, da/dt
    and db/dt have a slope that jumps at the kink, so that their extrapolation to the front errs by
    O(h) while the kink lies between the front and the second midpoint): (f_er, f_eth) of
    :func:`front_stretches` (the traction condition), and (da/dt, db/dt) the flow rule `eq:GammaD2`
    at those stresses.

    ``y``: the log-stretches (a, b); ``flow``: (gamma, beta, zeta).

    Returns:
        (rate with the fibers engaged, rate with them off, I_k - 1 at the front, and its time rates
        with the fibers engaged and off: d I_k/dt = 2 (1 - k_h) f_er^2 (dv/dr - da/dt) + 2 k_h f_eth^2
        (v/R - db/dt)).
    """
    gamma, beta, zeta = flow
    f_er, f_eth = front_stretches(r, y, X, mu, eta, k_h, border_tension)
    R = r[0]
    traction = border_tension / R
    s_tt = stresses(f_er, f_eth, mu, eta, k_h, True)[1]
    g_dr, g_dth = rearrangement_rates(traction, s_tt, beta, zeta)
    a_dot = gamma + g_dr
    b_dot = gamma + g_dth
    srr_dot = -border_tension * v[0] / (R * R)
    on = stress_tangent(f_er, f_eth, mu, eta, k_h, False)
    off = stress_tangent(f_er, f_eth, mu, 0.0, k_h, False)
    hoop = v[0] / R - b_dot  # d log f_eth / dt
    radial_on = (srr_dot - on[1] * f_eth * hoop) / (on[0] * f_er)  # dv/dr - da/dt = d log f_er / dt
    radial_off = (srr_dot - off[1] * f_eth * hoop) / (off[0] * f_er)
    er2 = 2.0 * (1.0 - k_h) * f_er * f_er
    eth2 = 2.0 * k_h * f_eth * f_eth
    g = (1.0 - k_h) * f_er * f_er + k_h * f_eth * f_eth - 1.0
    rate_on = a_dot + radial_on + v[0] / R
    rate_off = a_dot + radial_off + v[0] / R
    return rate_on, rate_off, g, er2 * radial_on + eth2 * hoop, er2 * radial_off + eth2 * hoop


@_jit
def onset_areal_rate(r, v, X, y, flow, mu, eta, k_h, tension_only, border_tension):
    """:func:`areal_minimum` of a run's state (the front's rate from :func:`front_areal_rates`, on the
    front's side of the kink, with tension-only fibers), and I_k - 1 at the front (NaN without that law).

    Returns:
        (minimum, its X, its r, I_k - 1 at the front).
    """
    if not (tension_only and eta > 0.0):
        best, where_X, where_r = areal_minimum(r, v, X)
        return best, where_X, where_r, np.nan
    rate_on, rate_off, g, _, _ = front_areal_rates(r, v, X, y, flow, mu, eta, k_h, border_tension)
    best, where_X, where_r = areal_minimum(r, v, X, rate_on if g > 0.0 else rate_off)
    return best, where_X, where_r, g


@_jit
def hermite_root(t0, t1, y0, y1, d0, d1, level):
    """Time in [t0, t1] where the cubic Hermite interpolant of y reaches ``level``."""
    lo, hi = 0.0, 1.0
    dt = t1 - t0
    for _ in range(60):
        s = 0.5 * (lo + hi)
        h00 = 2 * s**3 - 3 * s**2 + 1
        h10 = s**3 - 2 * s**2 + s
        h01 = -2 * s**3 + 3 * s**2
        h11 = s**3 - s**2
        value = h00 * y0 + h10 * dt * d0 + h01 * y1 + h11 * dt * d1
        if (value - level) * (y0 - level) > 0:
            lo = s
        else:
            hi = s
    return t0 + 0.5 * (lo + hi) * dt


@_jit
def rk_step(
    y, r, v, k_first, dt, X, n_el, A, B, E, C, gamma, beta, zeta, mu, eta, k_h, tension_only, border_tension,
    newton_tol, newton_iter,
):  # fmt: skip
    """One embedded RK step; returns (y_new, r_new, k_last, error vector, code, detail).

    ``code`` is STEP_OK, STEP_NEWTON (``detail``: the last Newton correction) or
    STEP_ELLIPTICITY (a stage state with d sigma_rr / d f_er <= 0; ``detail``: its X).
    Newton at stage s starts from r + c_s dt v, the first-order predictor of r(t + c_s dt).
    """
    stages = B.shape[0]
    K = np.empty((stages, 2 * n_el))
    K[0] = k_first
    r_stage = r.copy()
    size = 0.0
    for s in range(1, stages):
        y_stage = y.copy()
        for j in range(s):
            if A[s, j] != 0.0:
                y_stage += dt * A[s, j] * K[j]
        r_guess = r + (C[s] * dt) * v
        if not (np.all(r_guess[1:] - r_guess[:-1] > 0.0) and r_guess[0] > 0.0):
            r_guess = r_stage
        r_stage, ok, size = solve_equilibrium(
            r_guess,
            X,
            y_stage[:n_el],
            y_stage[n_el:],
            mu,
            eta,
            k_h,
            tension_only,
            border_tension,
            newton_tol,
            newton_iter,
        )
        if not ok:
            return y, r, k_first, np.zeros(2 * n_el), STEP_NEWTON, size
        tangent, tangent_X = radial_tangent_minimum(
            r_stage, X, y_stage[:n_el], y_stage[n_el:], mu, eta, k_h, tension_only
        )
        if tangent <= 0.0:
            return y, r, k_first, np.zeros(2 * n_el), STEP_ELLIPTICITY, tangent_X
        ka, kb = rates(r_stage, X, y_stage[:n_el], y_stage[n_el:], gamma, beta, zeta, mu, eta, k_h, tension_only)
        K[s, :n_el] = ka
        K[s, n_el:] = kb
    y_new = y.copy()
    err = np.zeros(2 * n_el)
    for j in range(stages):
        y_new += dt * B[j] * K[j]
        err += dt * E[j] * K[j]
    # FSAL: the last stage is evaluated at y_new (c = 1, a[-1] = b).
    return y_new, r_stage, K[stages - 1].copy(), err, STEP_OK, size


@_jit
def kink_excess(r, y, X, k_h):
    """I_k - 1 of every element (the tension-only fiber law's kink is at 0), as :func:`element_fields`."""
    n_el = X.shape[0] - 1
    g = np.empty(n_el)
    for e in range(n_el):
        f_er = (r[e + 1] - r[e]) / (X[e + 1] - X[e]) * math.exp(-y[e])
        f_eth = 0.5 * (r[e + 1] + r[e]) / (0.5 * (X[e + 1] + X[e])) * math.exp(-y[n_el + e])
        g[e] = (1.0 - k_h) * f_er * f_er + k_h * f_eth * f_eth - 1.0
    return g


@_jit
def _crossed(g0, g, settled):
    """Whether an element that was off the kink at the step's start is on its other side in ``g``."""
    for e in range(g0.shape[0]):
        if settled[e] and (g[e] > 0.0) != (g0[e] > 0.0):
            return True
    return False


@_jit
def locate_kink(y, r, v, k_first, h, t, new, step_args, k_h):
    """Shorten a step to the first crossing of the tension-only fibers' kink I_k = 1 (event location).

    The stress is continuous at the kink but its derivative jumps, so the rates d(a, b)/dt of
    the equilibrium path have a kink in time where an element crosses: a Runge-Kutta step across
    it commits a local error O(h^2) (order 2 overall instead of the scheme's 3). The step is
    bracketed by its length, ``lo`` (no element changed side) and ``hi`` (one did), each trial a
    step from the start. Past the crossing I_k - 1 follows the other side's law (its slope
    jumps), so the crossing is extrapolated from one side only: the secant through the last two
    trials before it, else through the last two past it, else the chord from ``lo`` to ``hi``,
    the next trial aimed half the tolerance past it (bisection where that leaves the bracket);
    until the elements past the kink are within :data:`KINK_TOL` of it, or ``hi`` is less than
    :data:`KINK_STEP_TOL` of the step past the extrapolated crossing, or the bracket is shorter than
    that (a grazing element, whose I_k - 1 touches 0 and turns, ends there by bisection). The step kept
    ends just past the crossing (``hi``); each stage solves the equilibrium with the true law, and
    a stage a round-off past the kink only changes the (continuous) stress by a round-off. An
    element that starts within :data:`KINK_TOL` of the kink is not an event. The front's crossing
    (:func:`event_excess`, the last entry) is an event too: the rates do not kink there, but the front's
    areal rate does (:func:`front_areal_rates`), and the onset (:func:`_track_onset`) interpolates
    it linearly over a step.

    ``new``: the full step's (y, r, k_last, error vector). Returns the kept step's (y, r, k_last, error
    vector), its length and whether it was shortened.
    """
    X = step_args[0]
    mu, eta, border_tension = step_args[9], step_args[10], step_args[13]
    g0 = event_excess(r, y, X, mu, eta, k_h, border_tension)
    settled = np.abs(g0) > KINK_TOL
    g_hi = event_excess(new[1], new[0], X, mu, eta, k_h, border_tension)
    if not _crossed(g0, g_hi, settled):
        return new[0], new[1], new[2], new[3], h, False
    lo, hi = 0.0, h
    g_lo = g0
    t_prev, g_prev = 0.0, g0  # the trial before lo on the same side (the start while lo = 0)
    t_after, g_after = -1.0, g_hi  # the trial before hi on its side (none yet: -1)
    for _iteration in range(60):
        worst = 0.0  # largest |I_k - 1| past the kink
        crossing = hi  # the first crossing, extrapolated from one side
        two_sided = False  # whether it comes from two trials on one side (else the chord)
        for e in range(g0.shape[0]):
            if settled[e] and (g_hi[e] > 0.0) != (g0[e] > 0.0):
                worst = max(worst, abs(g_hi[e]))
                if lo > t_prev and g_lo[e] != g_prev[e]:
                    guess = lo - g_lo[e] * (lo - t_prev) / (g_lo[e] - g_prev[e])
                    two_sided = True
                elif t_after > hi and g_after[e] != g_hi[e] and (g_after[e] > 0.0) == (g_hi[e] > 0.0):
                    guess = hi - g_hi[e] * (hi - t_after) / (g_hi[e] - g_after[e])
                    two_sided = True
                else:
                    guess = lo + (hi - lo) * g_lo[e] / (g_lo[e] - g_hi[e])
                crossing = min(crossing, guess)
        if worst <= KINK_TOL or hi - lo <= KINK_STEP_TOL * h:
            break
        if two_sided and lo <= crossing <= hi and hi - crossing <= KINK_STEP_TOL * h:
            break
        trial = crossing + 0.5 * KINK_STEP_TOL * h  # aimed just past it, so that it becomes hi
        if not lo < trial < hi:
            trial = 0.5 * (lo + hi)
        y_c, r_c, k_c, err_c, code_c, _ = rk_step(y, r, v, k_first, trial, *step_args)
        if code_c != STEP_OK:
            break
        g = event_excess(r_c, y_c, X, mu, eta, k_h, border_tension)
        if _crossed(g0, g, settled):
            t_after, g_after = hi, g_hi
            hi, g_hi, new = trial, g, (y_c, r_c, k_c, err_c)
        else:
            t_prev, g_prev = lo, g_lo
            lo, g_lo = trial, g
    return new[0], new[1], new[2], new[3], hi, True


@_jit
def _error_norm(err, y, y_new, tol):
    """The mixed error norm of a step, |err| / (tol (1 + |y|)), root mean square over the state."""
    return math.sqrt(np.mean((err / (tol * (1.0 + np.maximum(np.abs(y), np.abs(y_new))))) ** 2))


@_jit
def _failure_status(code):
    """The run status of a step that failed with ``code`` (STEP_NEWTON, STEP_ELLIPTICITY or a step too small)."""
    if code == STEP_NEWTON:
        return STATUS_NEWTON
    if code == STEP_ELLIPTICITY:
        return STATUS_ELLIPTICITY
    return STATUS_STEP


@_jit
def _fail(scalars, t, value, status):
    """Record a failure at time ``t`` (with the value its message reports) and return its status."""
    scalars[FAIL_TIME] = t
    scalars[FAIL_VALUE] = value
    return status


@_jit
def _track_onset(scalars, t, h, old, new, X, flow, law, border_tension):
    """Constriction onset: the first time the areal rate turns negative somewhere (linear
    interpolation of its minimum between the two ends of the step from t to t + h).

    ``old``, ``new``: the step's (r, v, y) at t and t + h; ``flow``: (gamma, beta, zeta). With
    tension-only fibers the front's rate jumps where I_k - 1 there changes sign (:func:`front_areal_rates`):
    an onset at the front in a step across that crossing is the zero of the new side's rate (linear
    between its values at both ends), but not before the crossing. The crossing is where I_k - 1's
    tangent at t reaches 0 (its slope jumps at the crossing, by a factor of 5-10 for the fiber presets,
    so the chord across the step would put it late), else the chord.
    """
    r, v, y = old
    r_new, v_new, y_new = new
    mu, eta, k_h, tension_only = law
    areal_new, where_X, where_r, g_new = onset_areal_rate(r_new, v_new, X, y_new, flow, *law, border_tension)
    if np.isnan(scalars[ONSET_TIME]) and areal_new < 0.0:
        areal_old = scalars[AREAL_MIN]
        fraction = crossing_fraction(areal_old, areal_new)
        if where_X == X[0] and not np.isnan(g_new):
            rate_on, rate_off, g_old, g_dot_on, g_dot_off = front_areal_rates(
                r, v, X, y, flow, mu, eta, k_h, border_tension
            )
            if (g_old > 0.0) != (g_new > 0.0):
                side_old = rate_on if g_new > 0.0 else rate_off  # the new side's rate at t
                # I_k - 1's slope jumps at the crossing: extrapolated from the old side (its rate at t)
                g_dot = g_dot_off if g_new > 0.0 else g_dot_on
                crossing = g_old / (g_old - g_new)  # the chord, where the tangent misses 0 in the step
                tangent = -g_old / (h * g_dot) if g_dot != 0.0 else -1.0
                if 0.0 <= tangent <= 1.0:
                    crossing = tangent
                fraction = max(crossing, crossing_fraction(side_old, areal_new))
        scalars[ONSET_TIME] = t + h * fraction
        scalars[ONSET_X] = where_X
        # The material point at where_X, moved back to the (interpolated) onset time.
        scalars[ONSET_RADIUS] = where_r + (1.0 - fraction) * (np.interp(where_X, X, r) - where_r)
    scalars[AREAL_MIN] = areal_new


@_jit
def _store(y, r, k_first, v, y_new, r_new, k_new, v_new):
    """Make the step's end the current state (in place)."""
    y[:] = y_new
    r[:] = r_new
    k_first[:] = k_new
    v[:] = v_new


@_jit
def _land_on_closure(y, r, v, k_first, t, t_new, new, closure_radius, step_args, law):
    """The step that ends at closure: the Hermite root of R(t) = closure radius in [t, t_new], and the
    state there (``new``, the full step's end (y, r, k, v), if the shortened step fails).

    ``step_args``: the arguments of :func:`rk_step` after the step size; ``law``: (mu, eta, k_h,
    tension_only). Returns (y, r, k, v, t, closure time).
    """
    y_new, r_new, k_new, v_new = new
    X = step_args[0]
    n_el = X.shape[0] - 1
    t_close = hermite_root(t, t_new, r[0], r_new[0], v[0], v_new[0], closure_radius)
    h_close = t_close - t
    if h_close > 0.0:
        y_c, r_c, k_c, _, code_c, _ = rk_step(y, r, v, k_first, h_close, *step_args)
        if code_c == STEP_OK:
            y_new, r_new, k_new = y_c, r_c, k_c
            v_new = velocity(r_new, X, y_new[:n_el], y_new[n_el:], k_new[:n_el], k_new[n_el:], *law)
            t_new = t_close
    return y_new, r_new, k_new, v_new, t_new, t_close


@_jit
def hermite_value(t0, t1, y0, y1, d0, d1, t):
    """The cubic Hermite interpolant on [t0, t1] of values y and slopes d at the ends, at t."""
    dt = t1 - t0
    s = (t - t0) / dt
    h00 = 2 * s**3 - 3 * s**2 + 1
    h10 = s**3 - 2 * s**2 + s
    h01 = -2 * s**3 + 3 * s**2
    h11 = s**3 - s**2
    return h00 * y0 + h10 * dt * d0 + h01 * y1 + h11 * dt * d1


@_jit
def _dense_probes(probes, R_probe, count, t0, t1, R0, R1, v0, v1, before):
    """Front radius at the probe times from ``count`` on in (t0, t1] (``before``: < t1 only), by Hermite
    interpolation of R (slope: the front velocity v[0]) over the step; returns the new count."""
    while count < probes.shape[0] and (probes[count] < t1 or (probes[count] == t1 and not before)):
        R_probe[count] = hermite_value(t0, t1, R0, R1, v0, v1, probes[count])
        count += 1
    return count


@_jit
def advance(
    y, r, k_first, v, scalars, t_target, X, A, B, E, C, error_order, gamma, beta, zeta, mu, eta, k_h, tension_only,
    border_tension, closure_radius, tol, dt_fixed, dt_max, newton_tol, newton_iter, max_steps, kink_events=True,
):  # fmt: skip
    """Integrate from scalars[T] to t_target, or to closure; updates the state in place.

    ``tol > 0``: adaptive steps with the mixed error norm |err| / (tol (1 + |y|));
    otherwise fixed steps ``dt_fixed`` (the last one shortened to land on t_target).
    ``kink_events``: with tension-only fibers, end steps at kink crossings (:func:`locate_kink`);
    False steps over them (local error O(h^2) at a crossing, kept to ``tol`` by the step control).
    Returns a status code (STATUS_OK, STATUS_CLOSED or a failure).
    """
    none = np.empty(0)
    return advance_dense(
        y, r, k_first, v, scalars, t_target, none, none, X, A, B, E, C, error_order, gamma, beta, zeta,
        mu, eta, k_h, tension_only, border_tension, closure_radius, tol, dt_fixed, dt_max, newton_tol, newton_iter,
        max_steps, kink_events,
    )[0]  # fmt: skip


@_jit
def advance_dense(
    y, r, k_first, v, scalars, t_target, probes, R_probe, X, A, B, E, C, error_order, gamma, beta, zeta, mu, eta,
    k_h, tension_only, border_tension, closure_radius, tol, dt_fixed, dt_max, newton_tol, newton_iter, max_steps,
    kink_events=True,
):  # fmt: skip
    """:func:`advance`, and the front radius at the increasing ``probes`` (< t_target) on the way.

    ``R_probe[i]``: R at ``probes[i]`` by cubic Hermite interpolation over the step that contains it
    (R and its slope v[0] at both ends; the steps are those of :func:`advance`, not shortened to the
    probes). Returns (status, number of probes reached: those before a failure or the closure).
    """
    n_el = X.shape[0] - 1
    count = 0
    t = scalars[T]
    dt = scalars[DT]
    adaptive = tol > 0.0
    factor = 1.0
    law = (mu, eta, k_h, tension_only)
    step_args = (X, n_el, A, B, E, C, gamma, beta, zeta, *law, border_tension, newton_tol, newton_iter)
    kink_events = kink_events and tension_only and eta > 0.0  # steps end at crossings of I_k = 1
    while t < t_target - 1e-12 * max(1.0, abs(t_target)):
        if scalars[N_STEPS] >= max_steps:
            return _fail(scalars, t, max_steps, STATUS_MAX_STEPS), count
        if not adaptive:
            dt = dt_fixed
        dt = min(dt, dt_max)
        last = t + dt >= t_target
        h = t_target - t if last else dt
        y_new, r_new, k_new, err, code, detail = rk_step(y, r, v, k_first, h, *step_args)
        ok = code == STEP_OK
        attempted = h
        if ok and kink_events:
            y_new, r_new, k_new, err, h, located = locate_kink(
                y, r, v, k_first, h, t, (y_new, r_new, k_new, err), step_args, k_h
            )
            if located:
                scalars[N_KINK_EVENTS] += 1
                last = False
        if adaptive:
            norm = _error_norm(err, y, y_new, tol) if ok else np.inf
            if not np.isfinite(norm) or norm > 1.0:
                scalars[N_REJECTED] += 1
                dt = h * (0.25 if not np.isfinite(norm) else max(0.2, 0.9 * norm ** (-1.0 / (error_order + 1))))
                if dt < 1e-9:  # steps shrank to nothing: report why the last one failed
                    return _fail(scalars, t, detail if not ok else dt, _failure_status(code)), count
                continue
            factor = 5.0 if norm == 0.0 else min(5.0, max(0.2, 0.9 * norm ** (-1.0 / (error_order + 1))))
        elif not ok:
            return _fail(scalars, t, detail, _failure_status(code)), count
        if not np.all(np.isfinite(y_new)):
            scalars[FAIL_TIME] = t
            return STATUS_NONFINITE, count
        crossed = ellipticity_crossing(r, y, r_new, y_new, X, *law)
        if crossed >= 0.0:
            return _fail(scalars, t + h, crossed, STATUS_ELLIPTICITY), count
        v_new = velocity(r_new, X, y_new[:n_el], y_new[n_el:], k_new[:n_el], k_new[n_el:], mu, eta, k_h, tension_only)
        t_new = t + h
        scalars[N_STEPS] += 1
        _track_onset(scalars, t, h, (r, v, y), (r_new, v_new, y_new), X, (gamma, beta, zeta), law, border_tension)
        if r_new[0] <= closure_radius:
            new = (y_new, r_new, k_new, v_new)
            y_new, r_new, k_new, v_new, t_new, t_close = _land_on_closure(
                y, r, v, k_first, t, t_new, new, closure_radius, step_args, law
            )
            count = _dense_probes(probes, R_probe, count, t, t_new, r[0], r_new[0], v[0], v_new[0], True)
            _store(y, r, k_first, v, y_new, r_new, k_new, v_new)
            scalars[T] = t_new
            scalars[CLOSURE_TIME] = t_close
            return STATUS_CLOSED, count
        count = _dense_probes(probes, R_probe, count, t, t_new, r[0], r_new[0], v[0], v_new[0], False)
        _store(y, r, k_first, v, y_new, r_new, k_new, v_new)
        t = t_new
        scalars[T] = t
        if adaptive and not (last and h < dt):
            # A step shortened to land on t_target says nothing about the next one.
            # After a step ended at a kink crossing, resume with the step size that was tried.
            dt = max(h * factor, attempted) if attempted > h else h * factor
        scalars[DT] = dt
    return STATUS_OK, count


@_jit
def advance_to_each(
    y, r, k_first, v, scalars, targets, t_out, R_out, X, A, B, E, C, error_order, gamma, beta, zeta, mu, eta, k_h,
    tension_only, border_tension, closure_radius, tol, dt_fixed, dt_max, newton_tol, newton_iter, max_steps,
    kink_events=True,
):  # fmt: skip
    """:func:`advance` to the last of the increasing ``targets``, with R at the others on the way (probe times).

    ``t_out[i]``, ``R_out[i]``: the time and front radius r[0] at target i, from the dense output of
    :func:`advance_dense` before the last one (the steps are not shortened to the probes: a run of
    probes costs the steps of one output interval), the state itself at the last one or at closure.
    Stops at closure or at a failure. Returns (status, number of targets reached: those before a
    failure, the closing one included).
    """
    n = targets.shape[0]
    status, count = advance_dense(
        y, r, k_first, v, scalars, targets[n - 1], targets[: n - 1], R_out, X, A, B, E, C, error_order, gamma, beta,
        zeta, mu, eta, k_h, tension_only, border_tension, closure_radius, tol, dt_fixed, dt_max, newton_tol,
        newton_iter, max_steps, kink_events,
    )  # fmt: skip
    t_out[:count] = targets[:count]
    if status != STATUS_OK and status != STATUS_CLOSED:
        return status, count
    t_out[count] = scalars[T]
    R_out[count] = r[0]
    return status, count + 1


def load_backend(name: str):
    """Return the kernel module for backend ``name`` (``"numpy"`` or ``"numba"``)."""
    return backends.load_backend(__name__, name)
