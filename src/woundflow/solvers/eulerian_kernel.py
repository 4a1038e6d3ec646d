"""Numerical kernel of the Eulerian scheme (appendix `append:numerical`), one source for two backends.

The step of :mod:`woundflow.solvers.eulerian`: the time derivatives on the fixed r~ grid and
the nodal velocity from the time-differentiated discrete equilibrium (:func:`rhs`), the
classical RK4 step (:func:`rk4`), the minimum areal rate dv/dr + v/r that marks the
constriction onset (:func:`areal_minimum`), the 4-point Lagrange interpolation of the
sampling (:func:`lagrange4`; :func:`lagrange4_sides` across the tension-only kink) and the
validity check of a state (:func:`valid`).

The velocity system is tridiagonal plus one column (dR/dt = v(R)), solved by bordering and
the Thomas algorithm with two right-hand sides: it is a discrete 1D elliptic operator,
diagonally dominant in practice; a breakdown shows as non-finite values, which the solver
reports as a SolverError.

Backends (:mod:`woundflow.solvers.backends`): imported normally this module is the
``numpy`` backend (interpreted loops, a reference); :func:`load_backend` compiles the same
source with numba.
"""

from __future__ import annotations

from types import ModuleType

import numpy as np

from woundflow import constitutive
from woundflow.solvers import backends

__all__ = [
    "rhs",
    "stage_rhs",
    "fiber_moduli",
    "kink_roots",
    "kink_cells",
    "kink_hoop_rows",
    "kink_pair_roots",
    "kink_row_gradients",
    "kink_row_gradients_fd",
    "side_gradient",
    "rk4",
    "areal_minimum",
    "front_areal_rates",
    "lagrange4",
    "lagrange4_sides",
    "valid",
    "load_backend",
]

_jit = backends.jit_decorator(globals())

stresses = _jit(constitutive.stresses)
stress_tangent = _jit(constitutive.stress_tangent)
rearrangement_rates = _jit(constitutive.rearrangement_rates)


@_jit
def gradient(f, x, out):
    """d f / d x at the nodes x into ``out``: second-order differences, one-sided at both ends."""
    n = f.shape[0]
    for j in range(1, n - 1):
        h0 = x[j] - x[j - 1]
        h1 = x[j + 1] - x[j]
        out[j] = -h1 / (h0 * (h0 + h1)) * f[j - 1] + (h1 - h0) / (h0 * h1) * f[j] + h0 / (h1 * (h0 + h1)) * f[j + 1]
    a = x[1] - x[0]
    b = x[2] - x[1]
    out[0] = -(2 * a + b) / (a * (a + b)) * f[0] + (a + b) / (a * b) * f[1] - a / (b * (a + b)) * f[2]
    a = x[n - 1] - x[n - 2]
    b = x[n - 2] - x[n - 3]
    out[n - 1] = (2 * a + b) / (a * (a + b)) * f[n - 1] - (a + b) / (a * b) * f[n - 2] + a / (b * (a + b)) * f[n - 3]


@_jit
def side_gradient(f, x, eta_cells, out):
    """:func:`gradient` of a field whose slope jumps between cells on different sides of the kink: where
    the centred stencil of a cell holds a cell of the other side, the 3-point one-sided stencil on the
    cell's own side (second order on that side's smooth branch), in place."""
    n = f.shape[0]
    for j in range(1, n - 1):
        own = eta_cells[j] > 0.0
        if ((eta_cells[j - 1] > 0.0) == own) and ((eta_cells[j + 1] > 0.0) == own):
            continue
        if j + 2 < n and (eta_cells[j + 1] > 0.0) == own and (eta_cells[j + 2] > 0.0) == own:
            i1, i2 = j + 1, j + 2
        elif j >= 2 and (eta_cells[j - 1] > 0.0) == own and (eta_cells[j - 2] > 0.0) == own:
            i1, i2 = j - 1, j - 2
        else:
            continue
        x0, x1, x2 = x[j], x[i1], x[i2]
        out[j] = (
            f[j] * (2.0 * x0 - x1 - x2) / ((x0 - x1) * (x0 - x2))
            + f[i1] * (x0 - x2) / ((x1 - x0) * (x1 - x2))
            + f[i2] * (x0 - x1) / ((x2 - x0) * (x2 - x1))
        )


@_jit
def stretch_rates(f_er, f_eth, ger, geth, rho, sc, hs, dR, inv, a11, a12, a21, a22, g_dr, g_dth, gamma):
    """Coefficients of the stretch rates, affine in the velocity, and of the stress rates.

    d f / dt at cell j = L v_j + Rt v_{j+1} + Z dR/dt + C for f = f_er (``er_*``) and f_eth
    (``et_*``; its L and Rt are equal); the rates of sigma_rr (``a_*``) and sigma_thth
    (``b_*``) follow through the stress tangent.

    Returns:
        (er_l, er_r, er_z, er_c, et_l, et_z, et_c), (a_l, a_r, a_z, a_c), (b_l, b_r, b_z, b_c).
    """
    n = sc.shape[0]
    er_l, er_r, er_z, er_c = np.empty(n), np.empty(n), np.empty(n), np.empty(n)
    et_l, et_z, et_c = np.empty(n), np.empty(n), np.empty(n)
    a_l, a_r, a_z, a_c = np.empty(n), np.empty(n), np.empty(n), np.empty(n)
    b_l, b_r, b_z, b_c = np.empty(n), np.empty(n), np.empty(n), np.empty(n)
    for j in range(n):
        om = 1.0 - sc[j]
        er_l[j] = -0.5 * ger[j] * inv - f_er[j] / (hs[j] * dR)
        er_r[j] = -0.5 * ger[j] * inv + f_er[j] / (hs[j] * dR)
        er_z[j] = ger[j] * om * inv
        er_c[j] = -(gamma + g_dr[j]) * f_er[j]
        et_l[j] = -0.5 * geth[j] * inv + 0.5 * f_eth[j] / rho[j]
        et_z[j] = geth[j] * om * inv
        et_c[j] = -(gamma + g_dth[j]) * f_eth[j]
        a_l[j] = a11[j] * er_l[j] + a12[j] * et_l[j]
        a_r[j] = a11[j] * er_r[j] + a12[j] * et_l[j]
        a_z[j] = a11[j] * er_z[j] + a12[j] * et_z[j]
        a_c[j] = a11[j] * er_c[j] + a12[j] * et_c[j]
        b_l[j] = a21[j] * er_l[j] + a22[j] * et_l[j]
        b_r[j] = a21[j] * er_r[j] + a22[j] * et_l[j]
        b_z[j] = a21[j] * er_z[j] + a22[j] * et_z[j]
        b_c[j] = a21[j] * er_c[j] + a22[j] * et_c[j]
    return (er_l, er_r, er_z, er_c, et_l, et_z, et_c), (a_l, a_r, a_z, a_c), (b_l, b_r, b_z, b_c)


@_jit
def kink_roots(f_er, f_eth, sc, hs, k_h, eta_cells):
    """Where the kink I_k = 1 lies inside a cell (r~, else NaN) and whether the part left of it is on the
    tension side.

    Between two neighbouring cell centres on different held sides ``eta_cells`` (a Runge-Kutta stage may
    pass the kink by round-off), the root of g = I_k - 1 is :func:`_root_gradient`'s; the cell that holds
    it gets it (a second root in one cell is left out). The root is not clamped to the two centres: a
    stage past a crossing by its stage error continues it smoothly (the held sides keep the pair). Unlike the
    Lagrangian elements (:func:`.kernel.kink_roots`), a root next to a node is kept: the residual's kink
    rows must stay continuous in the state.
    """
    n = sc.shape[0]
    g = np.empty(n)
    on = np.empty(n, dtype=np.bool_)
    for j in range(n):
        g[j] = (1.0 - k_h) * f_er[j] * f_er[j] + k_h * f_eth[j] * f_eth[j] - 1.0
        on[j] = eta_cells[j] > 0.0
    root = np.full(n, np.nan)
    left_on = np.zeros(n, dtype=np.bool_)
    dx = np.zeros(4)
    for e in range(n - 1):
        if on[e] == on[e + 1]:
            continue
        x = _root_gradient(g, sc, on, e, dx)
        holder = e if x <= sc[e + 1] - 0.5 * hs[e + 1] else e + 1
        if np.isnan(root[holder]):
            root[holder] = x
            left_on[holder] = on[e]
    return root, left_on


@_jit
def kink_cells(f_er, f_eth, sc, hs, rho, dR, mu, eta, k_h, eta_cells, kinks, tangent, stretch, sigma_rates):
    """The exact cell across the tension-only kink: its stretch and stress rates, in place.

    Where I_k - 1 changes sign between two cell centres, its root (:func:`kink_roots`) lies in one
    cell, at the fraction theta of it from its left node. The stress tangent jumps there, so dv/dr
    does: the chord slope (v_r - v_l) / h of that cell is theta sigma_L + (1 - theta) sigma_R, not the
    slope at its centre. With v linear on each part, the cell's state and each part's law
    (``eta_cells`` for the centre's side, the other side's the continuation), the material sigma_rr
    rate q = A11 (f_er sigma / dR - (gamma + g_Dr) f_er) + A12 D f_eth / Dt is
    the same on both parts (sigma_rr is C^1 across the kink); eliminating sigma_L and sigma_R gives
    q = H (f_er c / dR - (gamma + g_Dr) f_er) + H K D f_eth / Dt, with c the chord slope, H the
    theta-weighted harmonic mean of the two A11 and K = theta A12_L / A11_L + (1 - theta) A12_R / A11_R
    (docs/well-posedness.md section 5). The centre's material f_er rate then uses its own side's slope,
    omega (f_er c / dR - (gamma + g_Dr) f_er) + kappa D f_eth / Dt with omega = H / A11 and
    kappa = (H K - A12) / A11 of the centre's side; its sigma_rr and sigma_thth rates follow from it
    through its own tangent, as everywhere else. So the velocity rows stay the exact time derivative of
    the discrete equilibrium, and the state moves with the velocity they give. The advection of f_er near
    the kink takes :func:`side_gradient`; the straddled row's hoop term, :func:`kink_hoop_rows`.

    Args:
        f_er, f_eth, sc, hs, rho, dR, mu, eta, k_h: The state, the grid (cell centres and widths in r~,
            centre radii, R_out - R) and the fiber law's parameters.
        eta_cells: The side of each cell (:func:`fiber_moduli` of the step's start).
        kinks: :func:`kink_roots`.
        tangent: (a11, a12, a21, a22) of the cells, on their sides.
        stretch, sigma_rates: :func:`stretch_rates`' coefficients, changed in place in the kink cells.
    """
    n = sc.shape[0]
    a11, a12, a21, a22 = tangent
    er_l, er_r, er_z, er_c, et_l, et_z, et_c = stretch
    (a_l, a_r, a_z, a_c), (b_l, b_r, b_z, b_c) = sigma_rates
    root, left_on = kinks
    for j in range(n):
        if np.isnan(root[j]):
            continue
        theta = (root[j] - (sc[j] - 0.5 * hs[j])) / hs[j]
        other = stress_tangent(f_er[j], f_eth[j], mu, eta - eta_cells[j], k_h, False)
        if (eta_cells[j] > 0.0) == left_on[j]:  # the centre is on the left part
            a11_l, a12_l, a11_r, a12_r = a11[j], a12[j], other[0], other[1]
        else:
            a11_l, a12_l, a11_r, a12_r = other[0], other[1], a11[j], a12[j]
        harmonic = 1.0 / (theta / a11_l + (1.0 - theta) / a11_r)
        k = theta * a12_l / a11_l + (1.0 - theta) * a12_r / a11_r
        omega = harmonic / a11[j]
        kappa = (harmonic * k - a12[j]) / a11[j]
        chord = f_er[j] / (hs[j] * dR)
        hoop = 0.5 * f_eth[j] / rho[j]
        er_l[j] += (1.0 - omega) * chord + kappa * hoop
        er_r[j] += -(1.0 - omega) * chord + kappa * hoop
        er_c[j] = omega * er_c[j] + kappa * et_c[j]
        a_l[j] = a11[j] * er_l[j] + a12[j] * et_l[j]
        a_r[j] = a11[j] * er_r[j] + a12[j] * et_l[j]
        a_c[j] = a11[j] * er_c[j] + a12[j] * et_c[j]
        b_l[j] = a21[j] * er_l[j] + a22[j] * et_l[j]
        b_r[j] = a21[j] * er_r[j] + a22[j] * et_l[j]
        b_c[j] = a21[j] * er_c[j] + a22[j] * et_c[j]


@_jit
def kink_hoop_rows(sc, kinks, b, res, eta_cells):
    """The row whose two cell centres straddle the kink: its hoop term over the two parts, in place.

    sigma_thth has a kink there that moves, so its rate at fixed r~ jumps: the row's mean
    (b_m + b_j) / 2, and its time derivative in the velocity rows, err by O(1) (an O(h) velocity).
    The residual takes the mean over the parts [r~_m, r~_k] and [r~_k, r~_j] with sigma_thth at the
    kink extrapolated linearly from each side (b_k: the two extrapolations weighted 1 - phi, phi),
    phi (b_m + b_k) / 2 + (1 - phi) (b_k + b_j) / 2 with phi = (r~_k - r~_m) / (r~_j - r~_m): O(h^2) like
    the other rows. That changes the row by C = D phi (1 - phi) (s_R - s_L) / 2 (D = r~_j - r~_m,
    s_L, s_R the slopes of sigma_thth from cells m - 1, m and j, j + 1; at the grid's ends a missing
    slope is 0), which vanishes when the root reaches either centre: the residual stays continuous
    when a cell changes side, also where a zone is born at the first or last cell. The row is the one between
    the root's pair of cells on different held sides ``eta_cells`` (not chosen by where the root lies,
    which a stage past a crossing may move beyond a centre). Its time derivative in the velocity rows
    is exact: the row's analytic gradient (:func:`kink_row_gradients`) times the stretch rates
    (:func:`kink_rows_solve`).

    Returns:
        phi per row (NaN where no kink lies between the row's cells).
    """
    n = sc.shape[0]
    root, left_on = kinks
    wm = np.full(n, np.nan)
    for h in range(n):
        if np.isnan(root[h]):
            continue
        i = h + 1 if (eta_cells[h] > 0.0) == left_on[h] else h  # the row between the pair's two cells
        if i < 1 or i >= n:
            continue
        m, j = i - 1, i
        x = root[h]
        phi = (x - sc[m]) / (sc[j] - sc[m])
        wm[i] = phi
        s_left = (b[m] - b[m - 1]) / (sc[m] - sc[m - 1]) if m >= 1 else 0.0
        s_right = (b[j + 1] - b[j]) / (sc[j + 1] - sc[j]) if j + 1 < n else 0.0
        res[i] += 0.5 * (sc[j] - sc[m]) * phi * (1.0 - phi) * (s_right - s_left)
    return wm


KINK_WINDOW = 4
"""Cells on each side of a kink row that its kink-aware hoop term can depend on (the root's two
midpoints per side, the extrapolations' neighbours), with one to spare."""

KINK_FD_STEP = 1e-7
"""Relative central-difference step of :func:`kink_row_gradients_fd`."""


@_jit
def _kink_correction(f_er, f_eth, sc, hs, mu, eta_cells, k_h, row):
    """The kink-aware change of one row of the residual (:func:`kink_hoop_rows`) on a window of cells."""
    a, b = stresses(f_er, f_eth, mu, eta_cells, k_h, False)
    kinks = kink_roots(f_er, f_eth, sc, hs, k_h, eta_cells)
    res = np.zeros(sc.shape[0])
    kink_hoop_rows(sc, kinks, b, res, eta_cells)
    return res[row]


@_jit
def _kink_row_arrays(wm):
    """The outputs of :func:`kink_row_gradients` for the kink rows of ``wm`` (the rows where it is not
    NaN): rows, first cells of their windows, and zeroed gradients on :data:`KINK_WINDOW` cells each side."""
    count = 0
    for i in range(wm.shape[0]):
        if not np.isnan(wm[i]):
            count += 1
    width = 2 * KINK_WINDOW
    rows = np.empty(count, dtype=np.int64)
    first = np.empty(count, dtype=np.int64)
    return rows, first, np.zeros((count, width)), np.zeros((count, width))


@_jit
def kink_row_gradients_fd(f_er, f_eth, sc, hs, mu, eta_cells, k_h, wm):
    """:func:`kink_row_gradients` by central differences (step :data:`KINK_FD_STEP`): its check.

    The root moves by g / (its slope) and g = I_k - 1 is small next to the kink (~1e-4 of f in the
    presets), so a step of 1e-7 in f is ~1e-3 of g: the differences err by ~1e-6 relative (second
    order in the step), which is what the solver's former use of them cost its time convergence; the
    solver uses the analytic gradient.

    Returns:
        (rows, first cell of each window, d/df_er and d/df_eth per row and window cell).
    """
    n = sc.shape[0]
    rows, first, g_er, g_eth = _kink_row_arrays(wm)
    k = 0
    for i in range(n):
        if np.isnan(wm[i]):
            continue
        lo = max(0, i - KINK_WINDOW)
        hi = min(n, i + KINK_WINDOW)
        rows[k], first[k] = i, lo
        x_er = f_er[lo:hi].copy()
        x_eth = f_eth[lo:hi].copy()
        s_w, h_w, e_w = sc[lo:hi], hs[lo:hi], eta_cells[lo:hi]
        for c in range(hi - lo):
            for which in range(2):
                x = x_er if which == 0 else x_eth
                x0 = x[c]
                step = KINK_FD_STEP * max(abs(x0), 1.0)
                x[c] = x0 + step
                up = _kink_correction(x_er, x_eth, s_w, h_w, mu, e_w, k_h, i - lo)
                x[c] = x0 - step
                down = _kink_correction(x_er, x_eth, s_w, h_w, mu, e_w, k_h, i - lo)
                x[c] = x0
                if which == 0:
                    g_er[k, c] = (up - down) / (2.0 * step)
                else:
                    g_eth[k, c] = (up - down) / (2.0 * step)
        k += 1
    return rows, first, g_er, g_eth


@_jit
def _root_gradient(g, xm, on, e, dx):
    """The root of g = I_k - 1 between the midpoints e and e + 1 (on different sides ``on``) and its
    derivatives with respect to g[e - 1], g[e], g[e + 1], g[e + 2] (into ``dx``).

    g is smooth on either side of the kink but its slope jumps there, so a chord across it would
    misplace the root by O(h): the root is extrapolated linearly from each side (its two nearest
    midpoints), x_L from e - 1, e and x_R from e + 1, e + 2 (O(h^2) each), and the two are blended,
    x_L weighted by the distance of midpoint e + 1 from the root (x_R's) and x_R by that of midpoint e
    (x_L's). Both weights move linearly in time as the root does, so the blend is smooth over a step,
    and as a midpoint's g vanishes the root goes to that midpoint, so it moves continuously when a cell
    changes side (the kink-aware residual, :func:`kink_hoop_rows`, must be continuous in the state). A
    side without two midpoints gives its nearest midpoint, weighted by |g| over the other side's slope
    (a zone of one cell is born at that midpoint); with neither, |g| (a one-cell zone next to one).
    Inside the branch that the state selects the root is an explicit rational function of the four g.
    """
    n = g.shape[0]
    s_left = 1.0 if on[e + 1] else -1.0  # the side's sign: the right midpoint's g
    s_right = 1.0 if on[e] else -1.0
    # The one-sided estimates and their derivatives (entries: g[e - 1], g[e], g[e + 1], g[e + 2]).
    x_l, dl0, dl1 = xm[e], 0.0, 0.0
    has_l = e >= 1 and on[e - 1] == on[e] and g[e - 1] != g[e]
    q_l = 1.0
    if has_l:
        d = xm[e] - xm[e - 1]
        q_l = (g[e] - g[e - 1]) / d  # the left slope
        x_l = xm[e] - g[e] / q_l
        dl0 = -g[e] / (q_l * q_l * d)
        dl1 = -1.0 / q_l + g[e] / (q_l * q_l * d)
    x_r, dr2, dr3 = xm[e + 1], 0.0, 0.0
    has_r = e + 2 < n and on[e + 2] == on[e + 1] and g[e + 2] != g[e + 1]
    q_r = 1.0
    if has_r:
        d = xm[e + 2] - xm[e + 1]
        q_r = (g[e + 2] - g[e + 1]) / d
        x_r = xm[e + 1] - g[e + 1] / q_r
        dr2 = -1.0 / q_r - g[e + 1] / (q_r * q_r * d)
        dr3 = g[e + 1] / (q_r * q_r * d)
    # The weights: w_l of x_l is midpoint e + 1's distance from the root, w_r of x_r midpoint e's.
    wl0, wl1, wl2, wl3 = 0.0, 0.0, 0.0, 0.0
    wr0, wr1, wr2, wr3 = 0.0, 0.0, 0.0, 0.0
    if has_r:
        w_l = xm[e + 1] - x_r
        wl2, wl3 = -dr2, -dr3
    elif has_l:
        a_l = abs(q_l)
        w_l = s_left * g[e + 1] / a_l
        wl2 = s_left / a_l
        sg = 1.0 if q_l > 0.0 else -1.0
        d = xm[e] - xm[e - 1]
        wl1 = -w_l * sg / (a_l * d)
        wl0 = w_l * sg / (a_l * d)
    else:
        w_l = s_left * g[e + 1]
        wl2 = s_left
    if has_l:
        w_r = x_l - xm[e]
        wr0, wr1 = dl0, dl1
    elif has_r:
        a_r = abs(q_r)
        w_r = s_right * g[e] / a_r
        wr1 = s_right / a_r
        sg = 1.0 if q_r > 0.0 else -1.0
        d = xm[e + 2] - xm[e + 1]
        wr3 = -w_r * sg / (a_r * d)
        wr2 = w_r * sg / (a_r * d)
    else:
        w_r = s_right * g[e]
        wr1 = s_right
    total = w_l + w_r
    if total > 0.0:
        x = (w_l * x_l + w_r * x_r) / total
        dx[0] = (wl0 * (x_l - x) + wr0 * (x_r - x) + w_l * dl0) / total
        dx[1] = (wl1 * (x_l - x) + wr1 * (x_r - x) + w_l * dl1) / total
        dx[2] = (wl2 * (x_l - x) + wr2 * (x_r - x) + w_r * dr2) / total
        dx[3] = (wl3 * (x_l - x) + wr3 * (x_r - x) + w_r * dr3) / total
    else:  # the chord
        d = xm[e + 1] - xm[e]
        q = g[e + 1] - g[e]
        x = xm[e] - g[e] * d / q
        dx[0], dx[3] = 0.0, 0.0
        dx[1] = -d * g[e + 1] / (q * q)
        dx[2] = d * g[e] / (q * q)
    return x


@_jit
def kink_pair_roots(g, sc, on):
    """The located root (:func:`_root_gradient`, as :func:`kink_roots`) of every pair of
    neighbouring cells on different held sides ``on``, by the pair's left cell (NaN elsewhere): the
    stepper's holder events (``EulerianStepper._kink_step``)."""
    n = sc.shape[0]
    out = np.full(n - 1, np.nan)
    dx = np.zeros(4)
    for e in range(n - 1):
        if on[e] != on[e + 1]:
            out[e] = _root_gradient(g, sc, on, e, dx)
    return out


@_jit
def kink_row_gradients(f_er, f_eth, sc, hs, mu, eta_cells, k_h, wm):
    """d/d(f_er, f_eth) of the kink rows' change (:func:`kink_hoop_rows`), analytic.

    The kink-aware hoop term of a row i (cells m = i - 1 and j = i on the two sides) changes the row
    by C = ((1 - phi) b_m + phi b_j - b_k) / 2 = D phi (1 - phi) (s_R - s_L) / 2, with b_k the
    sigma_thth at the root extrapolated from both sides (D = r~_j - r~_m, s_L, s_R the one-sided slopes
    of sigma_thth; at the grid's ends a missing slope is 0). It depends on the stretches of the cells around it
    through their sigma_thth (on their held sides ``eta_cells``: the tangent a21, a22) and through the
    located root phi (:func:`_root_gradient`: g = I_k - 1 of cells i - 2 ... i + 1). Its gradient, on
    the window of :data:`KINK_WINDOW` cells each side, makes the velocity rows the time derivative of
    that residual row (:func:`stage_rhs`) and the projection's Jacobian complete
    (``eulerian.project_equilibrium``); :func:`kink_row_gradients_fd` checks it.

    Returns:
        (rows, first cell of each window, d/df_er and d/df_eth per row and window cell).
    """
    n = sc.shape[0]
    rows, first, g_er, g_eth = _kink_row_arrays(wm)
    g = np.empty(n)
    on = np.empty(n, dtype=np.bool_)
    for c in range(n):
        g[c] = (1.0 - k_h) * f_er[c] * f_er[c] + k_h * f_eth[c] * f_eth[c] - 1.0
        on[c] = eta_cells[c] > 0.0
    _, b = stresses(f_er, f_eth, mu, eta_cells, k_h, False)
    _, _, a21, a22 = stress_tangent(f_er, f_eth, mu, eta_cells, k_h, False)
    dx = np.zeros(4)
    db = np.zeros(4)  # dC/db of cells m - 1, m, j, j + 1
    k = 0
    for i in range(n):
        if np.isnan(wm[i]):
            continue
        lo = max(0, i - KINK_WINDOW)
        rows[k], first[k] = i, lo
        m, j = i - 1, i
        if on[m] == on[j]:  # the root sits on a centre (phi = 0 or 1): no pair to differentiate
            k += 1
            continue
        x = _root_gradient(g, sc, on, m, dx)
        d = sc[j] - sc[m]
        phi = (x - sc[m]) / d
        for c in range(4):
            db[c] = 0.0
        s_left, s_right = 0.0, 0.0
        kk = 0.5 * d * phi * (1.0 - phi)  # C = kk (s_R - s_L)
        if m >= 1:
            d_left = sc[m] - sc[m - 1]
            s_left = (b[m] - b[m - 1]) / d_left
            db[0] = kk / d_left
            db[1] = -kk / d_left
        if j + 1 < n:
            d_right = sc[j + 1] - sc[j]
            s_right = (b[j + 1] - b[j]) / d_right
            db[2] = -kk / d_right
            db[3] = kk / d_right
        dc_dphi = 0.5 * d * (1.0 - 2.0 * phi) * (s_right - s_left)
        for c in range(4):
            cell = m - 1 + c
            if cell < 0 or cell >= n:
                continue
            col = cell - lo
            dc_dg = dc_dphi * dx[c] / d
            g_er[k, col] += db[c] * a21[cell] + dc_dg * 2.0 * (1.0 - k_h) * f_er[cell]
            g_eth[k, col] += db[c] * a22[cell] + dc_dg * 2.0 * k_h * f_eth[cell]
        k += 1
    return rows, first, g_er, g_eth


@_jit
def kink_rows_solve(lower, diag, upper, rhs1, rhs2, stretch, kink_rows):
    """:func:`bordered_solve` with the kink rows completed (Sherman-Morrison-Woodbury).

    Row i of the velocity system is d/dt of residual row i; where :func:`kink_hoop_rows` changed that
    row, its time derivative gains sum_c g_er[c] df_er_c/dt + g_eth[c] df_eth_c/dt over the window
    (:func:`kink_row_gradients`), affine in the nodal velocity and dR/dt = v_0. Each such row is a
    rank-one change of the bordered tridiagonal system, solved through it.
    """
    rows, first, g_er, g_eth = kink_rows
    er_l, er_r, er_z, er_c, et_l, et_z, et_c = stretch
    n = diag.shape[0]
    count = rows.shape[0]
    rhs = rhs1.copy()
    coef = np.zeros((count, n))
    for k in range(count):
        i = rows[k]
        for c in range(g_er.shape[1]):
            j = first[k] + c
            if j >= n:
                break
            ge, gt = g_er[k, c], g_eth[k, c]
            coef[k, j] += ge * er_l[j] + gt * et_l[j]
            if j + 1 < n:
                coef[k, j + 1] += ge * er_r[j] + gt * et_l[j]
            coef[k, 0] += ge * er_z[j] + gt * et_z[j]
            rhs[i] -= ge * er_c[j] + gt * et_c[j]
    dR_dt, v = bordered_solve(lower, diag, upper, rhs, rhs2)
    if count == 0:
        return dR_dt, v
    z = np.zeros((count, n))
    for k in range(count):
        e = np.zeros(n)
        e[rows[k]] = 1.0
        _, w = bordered_solve(lower, diag, upper, e, rhs2)
        z[k] = w[:n]
    small = np.eye(count)
    cy = np.zeros(count)
    for k in range(count):
        cy[k] = np.dot(coef[k], v[:n])
        for q in range(count):
            small[k, q] += np.dot(coef[k], z[q])
    alpha = np.linalg.solve(small, cy)
    for k in range(count):
        for j in range(n):
            v[j] -= alpha[k] * z[k, j]
    return v[0], v


@_jit
def residual(R, a, b, rho, w0, w1, border_tension):
    """Discrete equilibrium residuals: front traction sigma_rr - tau / R, then the interior rows
    d(r sigma_rr)/dr - sigma_thth (flux form of `eq:radial_system`)."""
    n = rho.shape[0]
    res = np.empty(n)
    res[0] = w0 * a[0] + w1 * a[1] - border_tension / R
    for i in range(1, n):
        j, m = i, i - 1
        drho = rho[j] - rho[m]
        dflux = rho[j] * a[j] - rho[m] * a[m]
        res[i] = dflux / drho - 0.5 * (b[j] + b[m])
    return res


@_jit
def velocity_rows(R, a, rho, sc, w0, w1, border_tension, sigma_rates, res, lam, forcing, use_forcing):
    """The velocity system: d/dt of the residual rows = forcing (default -lam E of this state).

    Rows 1..N-1 couple the velocities of cells i - 1 and i; row 0 (the front traction) has
    its v_2 entry eliminated with row 1. Unknowns v_0..v_{N-1} (v_N = 0) plus dR/dt, whose
    column is the second right-hand side.

    Returns:
        (lower, diag, upper, rhs for the constant part, rhs for the dR/dt column).
    """
    (a_l, a_r, a_z, a_c), (b_l, b_r, b_z, b_c) = sigma_rates
    n = rho.shape[0]
    lower, diag, upper = np.zeros(n), np.empty(n), np.zeros(n)
    rhs1, rhs2 = np.empty(n), np.empty(n)
    for i in range(1, n):
        j, m = i, i - 1
        drho = rho[j] - rho[m]
        dsc = sc[j] - sc[m]
        dflux = rho[j] * a[j] - rho[m] * a[m]
        lower[i] = -rho[m] * a_l[m] / drho - 0.5 * b_l[m]
        diag[i] = rho[j] * a_l[j] / drho - rho[m] * a_r[m] / drho - 0.5 * (b_l[j] + b_r[m])
        upper[i] = rho[j] * a_r[j] / drho - 0.5 * b_r[j]
        rhs2[i] = (
            (rho[j] * a_z[j] - rho[m] * a_z[m]) / drho
            + (a[j] * (1.0 - sc[j]) - a[m] * (1.0 - sc[m])) / drho
            + dflux * dsc / (drho * drho)
            - 0.5 * (b_z[j] + b_z[m])
        )
        const = (rho[j] * a_c[j] - rho[m] * a_c[m]) / drho - 0.5 * (b_c[j] + b_c[m])
        f = forcing[i] if use_forcing else -lam * res[i]
        rhs1[i] = f - const
    c0 = w0 * a_l[0]
    c1 = w0 * a_r[0] + w1 * a_l[1]
    c2 = w1 * a_r[1]
    z0 = w0 * a_z[0] + w1 * a_z[1] + border_tension / (R * R)  # d/dt of -tau / R is (tau / R^2) dR/dt
    f0 = forcing[0] if use_forcing else -lam * res[0]
    r0 = f0 - (w0 * a_c[0] + w1 * a_c[1])
    factor = c2 / upper[1]
    diag[0] = c0 - factor * lower[1]
    upper[0] = c1 - factor * diag[1]
    rhs2[0] = z0 - factor * rhs2[1]
    rhs1[0] = r0 - factor * rhs1[1]
    upper[n - 1] = 0.0
    return lower, diag, upper, rhs1, rhs2


@_jit
def bordered_solve(lower, diag, upper, rhs1, rhs2):
    """Thomas algorithm for both right-hand sides, then the border: (dR/dt, nodal v with v_N = 0)."""
    n = diag.shape[0]
    cp = np.empty(n)
    x1 = np.empty(n)
    x2 = np.empty(n)
    pivot = diag[0]
    cp[0] = upper[0] / pivot
    x1[0] = rhs1[0] / pivot
    x2[0] = rhs2[0] / pivot
    for i in range(1, n):
        pivot = diag[i] - lower[i] * cp[i - 1]
        cp[i] = upper[i] / pivot
        x1[i] = (rhs1[i] - lower[i] * x1[i - 1]) / pivot
        x2[i] = (rhs2[i] - lower[i] * x2[i - 1]) / pivot
    for i in range(n - 2, -1, -1):
        x1[i] -= cp[i] * x1[i + 1]
        x2[i] -= cp[i] * x2[i + 1]
    dR_dt = x1[0] / (1.0 + x2[0])
    v = np.zeros(n + 1)
    for i in range(n):
        v[i] = x1[i] - dR_dt * x2[i]
    return dR_dt, v


@_jit
def fiber_moduli(f_er, f_eth, eta, k_h):
    """The tension-only law on one side of its kink: eta in the cells where I_k > 1, else 0.

    With these per-cell moduli the paper's law (smooth) gives the tension-only stresses of
    this state; held through a Runge-Kutta step it continues each cell's side smoothly.
    """
    n = f_er.shape[0]
    out = np.empty(n)
    for j in range(n):
        out[j] = eta if (1.0 - k_h) * f_er[j] * f_er[j] + k_h * f_eth[j] * f_eth[j] - 1.0 > 0.0 else 0.0
    return out


@_jit
def rhs(
    R, f_er, f_eth, y, sc, hs, w0, w1, r_out, mu, eta, k_h, tension_only, border_tension, beta, zeta, gamma, lam,
    forcing, use_forcing,
):  # fmt: skip
    """Time derivatives on the fixed grid and the nodal velocity.

    The velocity makes the discrete residual E evolve as dE/dt = ``forcing`` when
    ``use_forcing``, else as -lam E of this very state. The Runge-Kutta stages pass the
    forcing of the step's start, so that stage states (off the constraint by the stage error)
    do not feed back into the velocity: the drift correction keeps the fourth order.

    Returns:
        (dR/dt, df_er/dt, df_eth/dt, dy/dt, v at the nodes, equilibrium residual).
    """
    eta_cells = fiber_moduli(f_er, f_eth, eta, k_h) if tension_only else np.empty(0)
    return stage_rhs(
        R, f_er, f_eth, y, sc, hs, w0, w1, r_out, mu, eta, k_h, tension_only, border_tension, beta, zeta, gamma, lam,
        forcing, use_forcing, eta_cells,
    )  # fmt: skip


@_jit
def stage_rhs(
    R, f_er, f_eth, y, sc, hs, w0, w1, r_out, mu, eta, k_h, tension_only, border_tension, beta, zeta, gamma, lam,
    forcing, use_forcing, eta_cells,
):  # fmt: skip
    """:func:`rhs` with the tension-only law held on the sides of the kink given by ``eta_cells``
    (:func:`fiber_moduli` of the step's start; unused for the paper's law).

    The time-differentiated equilibrium contains the stress tangent, which jumps at the kink:
    the velocity is discontinuous in the state there. The stages of a step therefore keep the
    start's sides (the smooth continuation of each cell's law), and the stepper ends steps
    where a cell crosses (``EulerianStepper._kink_step``).
    """
    n = sc.shape[0]
    dR = r_out - R
    inv = 1.0 / dR
    rho = R + sc * dR
    if tension_only:
        a, b = stresses(f_er, f_eth, mu, eta_cells, k_h, False)
        a11, a12, a21, a22 = stress_tangent(f_er, f_eth, mu, eta_cells, k_h, False)
    else:
        a, b = stresses(f_er, f_eth, mu, eta, k_h, False)
        a11, a12, a21, a22 = stress_tangent(f_er, f_eth, mu, eta, k_h, False)
    g_dr, g_dth = rearrangement_rates(a, b, beta, zeta)
    ger, geth, gy = np.empty(n), np.empty(n), np.empty(n)
    gradient(f_er, sc, ger)
    gradient(f_eth, sc, geth)
    gradient(y, sc, gy)
    if tension_only and eta > 0.0:
        side_gradient(f_er, sc, eta_cells, ger)
    stretch, sigma_rr_rates, sigma_thth_rates = stretch_rates(
        f_er, f_eth, ger, geth, rho, sc, hs, dR, inv, a11, a12, a21, a22, g_dr, g_dth, gamma
    )
    res = residual(R, a, b, rho, w0, w1, border_tension)
    wm = np.full(n, np.nan)
    if tension_only and eta > 0.0:
        kinks = kink_roots(f_er, f_eth, sc, hs, k_h, eta_cells)
        kink_cells(
            f_er, f_eth, sc, hs, rho, dR, mu, eta, k_h, eta_cells, kinks, (a11, a12, a21, a22), stretch,
            (sigma_rr_rates, sigma_thth_rates),
        )  # fmt: skip
        wm = kink_hoop_rows(sc, kinks, b, res, eta_cells)
    lower, diag, upper, rhs1, rhs2 = velocity_rows(
        R, a, rho, sc, w0, w1, border_tension, (sigma_rr_rates, sigma_thth_rates), res, lam, forcing, use_forcing
    )
    if tension_only and eta > 0.0:
        kink_rows = kink_row_gradients(f_er, f_eth, sc, hs, mu, eta_cells, k_h, wm)
        dR_dt, v = kink_rows_solve(lower, diag, upper, rhs1, rhs2, stretch, kink_rows)
    else:
        dR_dt, v = bordered_solve(lower, diag, upper, rhs1, rhs2)
    er_l, er_r, er_z, er_c, et_l, et_z, et_c = stretch
    df_er, df_eth, dy = np.empty(n), np.empty(n), np.empty(n)
    for j in range(n):
        vl = v[j]
        vr = v[j + 1]
        df_er[j] = er_l[j] * vl + er_r[j] * vr + er_z[j] * dR_dt + er_c[j]
        df_eth[j] = et_l[j] * (vl + vr) + et_z[j] * dR_dt + et_c[j]
        v_rel = (0.5 * (vl + vr) - (1.0 - sc[j]) * dR_dt) * inv
        dy[j] = -v_rel * gy[j]
    return dR_dt, df_er, df_eth, dy, v, res


@_jit
def rk4(
    R, f_er, f_eth, y, dt, sc, hs, w0, w1, r_out, mu, eta, k_h, tension_only, border_tension, beta, zeta, gamma, lam, k1
):
    """One classical RK4 step from the rates ``k1`` at its start; the stages use the drift
    forcing of the step's start and, for the tension-only law, its sides of the kink
    (:func:`stage_rhs`). Returns the new (R, f_er, f_eth, y)."""
    k1_R, k1_er, k1_eth, k1_y, _, k1_res = k1
    forcing = -lam * k1_res
    h = 0.5 * dt
    eta_cells = fiber_moduli(f_er, f_eth, eta, k_h) if tension_only else np.empty(0)
    args = (
        sc, hs, w0, w1, r_out, mu, eta, k_h, tension_only, border_tension, beta, zeta, gamma, lam, forcing, True,
        eta_cells,
    )  # fmt: skip
    k2 = stage_rhs(R + h * k1_R, f_er + h * k1_er, f_eth + h * k1_eth, y + h * k1_y, *args)
    k3 = stage_rhs(R + h * k2[0], f_er + h * k2[1], f_eth + h * k2[2], y + h * k2[3], *args)
    k4 = stage_rhs(R + dt * k3[0], f_er + dt * k3[1], f_eth + dt * k3[2], y + dt * k3[3], *args)
    w = dt / 6.0
    return (
        R + w * (k1_R + 2 * k2[0] + 2 * k3[0] + k4[0]),
        f_er + w * (k1_er + 2 * k2[1] + 2 * k3[1] + k4[1]),
        f_eth + w * (k1_eth + 2 * k2[2] + 2 * k3[2] + k4[2]),
        y + w * (k1_y + 2 * k2[3] + 2 * k3[3] + k4[3]),
    )


@_jit
def front_areal_rates(R, v0, f_er, f_eth, sc, mu, eta, k_h, border_tension, beta, zeta, gamma):
    """The areal rate dv/dr + v/r at the front on either side of the tension-only fibers' kink, from the
    front's own state: the Eulerian counterpart of :func:`.kernel.front_areal_rates`.

    The nodal velocity's slope jumps at the kink I_k = 1, so while the kink is near the front the
    differences of v (:func:`areal_minimum`) straddle it and the front's rate is O(1) wrong there (a
    first-order onset). Here f_eth at the front is extrapolated linearly in r~ from the first two cell
    centres (f_eth = r / X e^-b is C^1 across the kink: O(h^2)), f_er is the root of the traction
    condition sigma_rr(f_er, f_eth) = tau / R (`eq:radial_system`; Newton's method from f_er's
    extrapolation), (da/dt, db/dt) is the flow rule `eq:GammaD2` at those stresses, and dv/dr follows
    from the time-differentiated traction condition d sigma_rr/dt = -tau v0 / R^2 with
    d f_er/dt = f_er (dv/dr - da/dt), d f_eth/dt = f_eth (v0/R - db/dt) and either side's stress
    tangent (the paper's law with the fibers on, the matrix alone with them off). ``v0``: the front's
    velocity dR/dt.

    Returns:
        (rate with the fibers engaged, rate with them off, I_k - 1 at the front, and its time rates with
        the fibers engaged and off: d I_k/dt = 2 (1 - k_h) f_er^2 (dv/dr - da/dt) + 2 k_h f_eth^2
        (v0/R - db/dt)).
    """
    w = -sc[0] / (sc[1] - sc[0])
    fe = f_eth[0] + w * (f_eth[1] - f_eth[0])
    fr = f_er[0] + w * (f_er[1] - f_er[0])
    traction = border_tension / R
    for _ in range(50):
        s_rr = stresses(fr, fe, mu, eta, k_h, True)[0]
        step = (s_rr - traction) / stress_tangent(fr, fe, mu, eta, k_h, True)[0]
        fr -= step
        if abs(step) <= 1e-14 * fr:
            break
    s_tt = stresses(fr, fe, mu, eta, k_h, True)[1]
    g_dr, g_dth = rearrangement_rates(traction, s_tt, beta, zeta)
    a_dot = gamma + g_dr
    b_dot = gamma + g_dth
    srr_dot = -border_tension * v0 / (R * R)
    on = stress_tangent(fr, fe, mu, eta, k_h, False)
    off = stress_tangent(fr, fe, mu, 0.0, k_h, False)
    hoop = v0 / R - b_dot
    radial_on = (srr_dot - on[1] * fe * hoop) / (on[0] * fr)
    radial_off = (srr_dot - off[1] * fe * hoop) / (off[0] * fr)
    er2 = 2.0 * (1.0 - k_h) * fr * fr
    eth2 = 2.0 * k_h * fe * fe
    g = (1.0 - k_h) * fr * fr + k_h * fe * fe - 1.0
    rate_on = a_dot + radial_on + v0 / R
    rate_off = a_dot + radial_off + v0 / R
    return rate_on, rate_off, g, er2 * radial_on + eth2 * hoop, er2 * radial_off + eth2 * hoop


@_jit
def areal_minimum(v, R, s, r_out, front=np.nan):
    """Minimum over the nodes of the areal rate dv/dr + v/r (second-order differences) and its node.

    ``front``: the front node's rate where it is known otherwise (:func:`front_areal_rates`), instead of
    the one-sided difference.
    """
    n = v.shape[0]
    dR = r_out - R
    best, where = np.inf, 0
    for i in range(n):
        if i == 0 and not np.isnan(front):
            if front < best:
                best, where = front, 0
            continue
        if i == 0:
            a, b = (s[1] - s[0]) * dR, (s[2] - s[1]) * dR
            d = -(2 * a + b) / (a * (a + b)) * v[0] + (a + b) / (a * b) * v[1] - a / (b * (a + b)) * v[2]
        elif i == n - 1:
            a, b = (s[n - 1] - s[n - 2]) * dR, (s[n - 2] - s[n - 3]) * dR
            d = (2 * a + b) / (a * (a + b)) * v[n - 1] - (a + b) / (a * b) * v[n - 2] + a / (b * (a + b)) * v[n - 3]
        else:
            h0, h1 = (s[i] - s[i - 1]) * dR, (s[i + 1] - s[i]) * dR
            d = -h1 / (h0 * (h0 + h1)) * v[i - 1] + (h1 - h0) / (h0 * h1) * v[i] + h0 / (h1 * (h0 + h1)) * v[i + 1]
        areal = d + v[i] / (R + s[i] * dR)
        if areal < best:
            best, where = areal, i
    return best, where


@_jit
def lagrange4(x, values, xq):
    """4-point Lagrange interpolation of the rows of ``values`` (m, n) at ``xq`` (q,)."""
    n = x.shape[0]
    m = values.shape[0]
    out = np.empty((m, xq.shape[0]))
    for q in range(xq.shape[0]):
        i = np.searchsorted(x, xq[q]) - 2
        i = min(max(i, 0), n - 4)
        for k in range(4):
            w = 1.0
            for j in range(4):
                if j != k:
                    w *= (xq[q] - x[i + j]) / (x[i + k] - x[i + j])
            if k == 0:
                for r in range(m):
                    out[r, q] = w * values[r, i]
            else:
                for r in range(m):
                    out[r, q] += w * values[r, i + k]
    return out


@_jit
def lagrange4_sides(x, values, xq, cuts):
    """:func:`lagrange4` with each query's stencil on its own side of the breakpoints ``cuts``.

    The fields of a tension-only run are smooth on either side of the kink but their slope jumps there
    (:func:`kink_roots`), so a stencil straddling it interpolates to O(h) only. Here the points x
    between the two cuts around a query (a point on a cut counts on both sides) make its stencil: the 4
    nearest of them (shifted away from the cut, an extrapolation of less than a point spacing), or all
    of them where fewer than 4 lie there (a zone of 1 to 3 points). Without cuts it is
    :func:`lagrange4`.

    Args:
        x: The points (n,), increasing.
        values: The values at them (m, n), one field a row.
        xq: The queries (q,).
        cuts: The breakpoints (c,), increasing (c may be 0).

    Returns:
        The interpolated values (m, q).
    """
    n = x.shape[0]
    m = values.shape[0]
    nc = cuts.shape[0]
    out = np.empty((m, xq.shape[0]))
    for q in range(xq.shape[0]):
        c = np.searchsorted(cuts, xq[q])
        lo = 0 if c == 0 else np.searchsorted(x, cuts[c - 1], side="left")
        hi = n if c == nc else np.searchsorted(x, cuts[c], side="right")
        k = min(4, hi - lo)
        if k <= 0:  # no point on this side (cuts closer than the points): the plain stencil
            lo, hi, k = 0, n, min(4, n)
        i = np.searchsorted(x, xq[q]) - k // 2
        i = min(max(i, lo), hi - k)
        for r in range(m):
            out[r, q] = 0.0
        for a in range(k):
            w = 1.0
            for b in range(k):
                if b != a:
                    w *= (xq[q] - x[i + b]) / (x[i + a] - x[i + b])
            for r in range(m):
                out[r, q] += w * values[r, i + a]
    return out


@_jit
def valid(R, f_er, f_eth):
    """Whether a state is finite with positive stretches."""
    if not np.isfinite(R):
        return False
    for j in range(f_er.shape[0]):
        if not (f_er[j] > 0.0 and f_eth[j] > 0.0 and np.isfinite(f_er[j]) and np.isfinite(f_eth[j])):
            return False
    return True


def load_backend(name: str) -> ModuleType:
    """This kernel built for backend ``name`` (``"numba"`` or ``"numpy"``)."""
    return backends.load_backend(__name__, name)
