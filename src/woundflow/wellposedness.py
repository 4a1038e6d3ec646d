"""Well-posedness of the planar velocity problem: ellipticity and the border's complementing condition.

Every solver's velocity problem is the time-differentiated equilibrium (`eq:radial_system`,
`2Dsystem`): int (sigma_dot - sigma L^T + tr(L) sigma) : grad w = (terms without L), whose
principal part is int grad w : A : L with the incremental modulus of the planar Cauchy
stress in the current configuration,

    A_ijkl = F_jJ F_lL d^2W/dF_iJ dF_kL + delta_kl sigma_ij

(W the plane-stress energy of `eq:W` per unit stress-free volume, F = F_e, J_e = 1 in 3D, so
sigma = dW/dF F^T). For W = mu/2 (|F|^2 + det(F)^-2 - 3) + eta/4 psi(I_k - 1), I_k = F^T F : H,
psi(x) = x^2 (``paper``) or <x>_+^2 (``tension-only``):

    A_ijkl = mu delta_ik b_jl + mu J^-2 (2 delta_ij delta_kl + delta_il delta_jk)
             + eta psi''(x)/2 * 2 h_ij h_kl + eta psi'(x)/2 delta_ik h_jl + delta_kl sigma_ij,

with b = F F^T, J = det F, h = F H F^T, x = I_k - 1 (derived in ``docs/well-posedness.md``).

* Ellipticity: the acoustic tensor Q(n)_ik = A_ijkl n_j n_l must be invertible for every unit
  direction n. :func:`ellipticity_margin` is min_n det Q(n) / det Q_I(n), Q_I the acoustic tensor
  at F_e = I (1 at rest, <= 0 where ellipticity is lost).
* Complementing condition at a border with inward normal e_1 and tangent e_2 (for
  orthotropic states aligned with the border: the radial front, F_e = diag(f_er, f_eth)): no
  surface mode u = a exp(i k (s + p x_n)), Im p > 0, may satisfy the traction condition.
  :func:`border_determinant` evaluates its Lopatinskii determinant as a symmetric function of
  the two decaying Stroh roots (continuous where they are double, as at isotropic states) and
  :func:`border_stability_margin` normalizes it by its value at F_e = I. A line tension tau of
  the border adds tau k to it (finite wavelengths only).

All functions are pure and vectorized over leading axes (``F`` of shape (..., 2, 2)); the 2D
solver calls :func:`ellipticity_margin` with its own F_e and H.
"""

from __future__ import annotations

import numpy as np

__all__ = [
    "structure_tensor",
    "planar_stress",
    "incremental_moduli",
    "acoustic_tensor",
    "acoustic_determinant",
    "ellipticity_margin",
    "reference_determinant",
    "determinant_coefficients",
    "acoustic_coefficients",
    "diagonal_ellipticity_margin",
    "border_determinant",
    "border_stability_margin",
    "radial_margins",
    "first_loss",
    "loss_attributes",
    "stability_warning",
]

#: Directions n = (cos t, sin t), t in [0, pi), sampled for the minimum of det Q(n); the
#: minimum is then refined by a parabola through the three samples around it.
N_DIRECTIONS = 180


def structure_tensor(k_h: float, angle=0.0) -> np.ndarray:
    """Fiber structure tensor H = (1 - k_h) a a + k_h a' a' with a = (cos angle, sin angle).

    ``angle = 0`` in the (r, theta) basis is the paper's H = diag(1 - k_h, k_h).
    """
    c, s = np.cos(angle), np.sin(angle)
    a = np.stack((c, s), axis=-1)
    b = np.stack((-s, c), axis=-1)
    return (1.0 - k_h) * a[..., :, None] * a[..., None, :] + k_h * b[..., :, None] * b[..., None, :]


def _kinematics(F, H, eta, tension_only):
    F = np.asarray(F, dtype=float)
    H = np.asarray(H, dtype=float)
    b = F @ np.swapaxes(F, -1, -2)
    h = F @ H @ np.swapaxes(F, -1, -2)
    J = F[..., 0, 0] * F[..., 1, 1] - F[..., 0, 1] * F[..., 1, 0]
    x = np.trace(np.swapaxes(F, -1, -2) @ F @ H, axis1=-2, axis2=-1) - 1.0
    active = np.ones_like(x) if not tension_only else (x > 0.0) * 1.0
    excess = np.maximum(x, 0.0) if tension_only else x
    return F, b, h, J, eta * excess, eta * active


def planar_stress(F, H, mu: float, eta: float, tension_only: bool = False) -> np.ndarray:
    """Planar Cauchy stress sigma = mu (F F^T - det(F)^-2 I) + eta x F H F^T (`eq:sigma3d_exp`, plane stress).

    Args:
        F: Elastic deformation gradients F_e, shape (..., 2, 2).
        H: Fiber structure tensors (2, 2) or (..., 2, 2), trace 1.
        mu, eta: Ground and fiber moduli.
        tension_only: Fiber law ``tension-only`` (x = <I_k - 1>_+) instead of the paper's.

    Returns:
        sigma, shape (..., 2, 2); for diagonal F the stresses of :func:`woundflow.constitutive.stresses`.
    """
    F, b, h, J, fiber, _ = _kinematics(F, H, eta, tension_only)
    eye = np.eye(2)
    return mu * (b - (J**-2.0)[..., None, None] * eye) + fiber[..., None, None] * h


def incremental_moduli(F, H, mu: float, eta: float, tension_only: bool = False) -> np.ndarray:
    """Incremental modulus A_ijkl of the planar Cauchy stress in the current configuration.

    (sigma_dot - sigma L^T + tr(L) sigma)_ij = A_ijkl L_kl + (terms without L), L the velocity
    gradient (see the module docstring). With ``tension_only`` the fiber's second derivative is
    the one-sided one of the compressed side at I_k = 1.

    Returns:
        A, shape (..., 2, 2, 2, 2).
    """
    F, b, h, J, fiber, stiff = _kinematics(F, H, eta, tension_only)
    sigma = planar_stress(F, H, mu, eta, tension_only)
    d = np.eye(2)
    inv_J2 = (J**-2.0)[..., None, None, None, None]
    A = mu * np.einsum("ik,...jl->...ijkl", d, b)
    A = A + mu * inv_J2 * (2.0 * np.einsum("ij,kl->ijkl", d, d) + np.einsum("il,jk->ijkl", d, d))
    A = A + 2.0 * stiff[..., None, None, None, None] * np.einsum("...ij,...kl->...ijkl", h, h)
    A = A + fiber[..., None, None, None, None] * np.einsum("ik,...jl->...ijkl", d, h)
    return A + np.einsum("kl,...ij->...ijkl", d, sigma)


def acoustic_tensor(A, n) -> np.ndarray:
    """Q(n)_ik = A_ijkl n_j n_l for directions ``n`` (..., 2) (broadcast against A's points)."""
    n = np.asarray(n, dtype=float)
    return np.einsum("...ijkl,...j,...l->...ik", A, n, n, optimize=True)


def acoustic_determinant(A, angles) -> np.ndarray:
    """det Q(n) for n = (cos t, sin t), t in ``angles`` (m,): shape (..., m)."""
    return determinant_coefficients(A) @ _quartic_basis(angles)


def determinant_coefficients(A) -> np.ndarray:
    """det Q(n) = sum_p C_p cos^(4-p) sin^p for n = (cos t, sin t): the coefficients C, shape (..., 5).

    Q(n)_ik = A_i1k1 c^2 + (A_i1k2 + A_i2k1) c s + A_i2k2 s^2 entry by entry, so det Q = Q_11 Q_22 - Q_12 Q_21 is
    a quartic form in (c, s); evaluating it from these coefficients at m directions costs 5 m products per point
    instead of the acoustic tensors' 16 m (the 2D solver checks every quadrature point after every step).
    """
    A = np.asarray(A, dtype=float)
    p = A[..., :, 0, :, 0]
    q = A[..., :, 0, :, 1] + A[..., :, 1, :, 0]
    r = A[..., :, 1, :, 1]

    def product(i, k, j, l):  # noqa: E741 -- the quartic of Q_ik Q_jl
        a, b, c = p[..., i, k], q[..., i, k], r[..., i, k]
        d, e, f = p[..., j, l], q[..., j, l], r[..., j, l]
        return np.stack((a * d, a * e + b * d, a * f + b * e + c * d, b * f + c * e, c * f), axis=-1)

    return product(0, 0, 1, 1) - product(0, 1, 1, 0)


def _quartic_basis(angles) -> np.ndarray:
    """cos^(4-p) sin^p at ``angles`` (m,): shape (5, m)."""
    c, s = np.cos(angles), np.sin(angles)
    return np.stack([c ** (4 - k) * s**k for k in range(5)])


def _reference_moduli(H, mu, eta, tension_only):
    H = np.asarray(H, dtype=float)
    return incremental_moduli(np.broadcast_to(np.eye(2), H.shape), H, mu, eta, tension_only)


def ellipticity_margin(
    F, H, mu: float, eta: float, tension_only: bool = False, return_direction: bool = False, reference=None
):
    """min over unit n of det Q(n) / det Q_I(n), Q_I the acoustic tensor at F_e = I.

    1 at rest; <= 0 where the velocity problem is not elliptic (a shear band of direction n
    can form: the 2D problem has no unique solution there).

    Args:
        F: Elastic deformation gradients, (..., 2, 2).
        H: Structure tensors, (2, 2) or (..., 2, 2).
        mu, eta: Moduli.
        tension_only: Tension-only fiber law.
        return_direction: Also return the minimizing angle of n (rad, in [0, pi)).
        reference: det Q_I(n) at the sampled directions, :func:`reference_determinant` of the same H, mu,
            eta and law (a caller with fixed H, such as the 2D solver, computes it once).

    Returns:
        The margin, shape (...), and with ``return_direction`` the angle too.
    """
    F = np.asarray(F, dtype=float)
    H = np.broadcast_to(np.asarray(H, dtype=float), F.shape)
    step = np.pi / N_DIRECTIONS
    if reference is None:
        reference = reference_determinant(H, mu, eta, tension_only)
    ratio = acoustic_coefficients(F, H, mu, eta, tension_only) @ _quartic_basis(np.arange(N_DIRECTIONS) * step)
    return _sampled_minimum(ratio / reference, step, return_direction)


def acoustic_coefficients(F, H, mu: float, eta: float, tension_only: bool = False) -> np.ndarray:
    """:func:`determinant_coefficients` of :func:`incremental_moduli` without the (..., 2, 2, 2, 2) tensor.

    Contracting A (module docstring) with n twice gives the acoustic tensor in closed form,

        Q(n) = (mu n.b n + eta x n.h n) I + 3 mu J^-2 n n + 2 eta psi''/2 (h n)(h n) + (sigma n) n,

    each entry a quadratic form p c^2 + q c s + r s^2 in n = (c, s); det Q is then the product of two such
    forms minus another (4x faster than building A, for the 2D solver's check of every quadrature point).
    """
    F, b, h, J, fiber, stiff = _kinematics(F, H, eta, tension_only)
    sigma = mu * (b - (J**-2.0)[..., None, None] * np.eye(2)) + fiber[..., None, None] * h
    iso = 3.0 * mu * J**-2.0
    # coefficients of c^2, c s, s^2 of the scalar mu n.b n + eta x n.h n and of n_i n_k
    alpha = [mu * b[..., 0, 0] + fiber * h[..., 0, 0], 2.0 * (mu * b[..., 0, 1] + fiber * h[..., 0, 1])]
    alpha.append(mu * b[..., 1, 1] + fiber * h[..., 1, 1])

    def entry(i, k):  # (p, q, r) of Q_ik
        hh = 2.0 * stiff
        p = hh * h[..., i, 0] * h[..., k, 0]
        q = hh * (h[..., i, 0] * h[..., k, 1] + h[..., i, 1] * h[..., k, 0])
        r = hh * h[..., i, 1] * h[..., k, 1]
        # (sigma n)_i n_k = (sigma_i0 c + sigma_i1 s) n_k
        if k == 0:
            p, q = p + sigma[..., i, 0], q + sigma[..., i, 1]
        else:
            q, r = q + sigma[..., i, 0], r + sigma[..., i, 1]
        # 3 mu J^-2 n_i n_k
        if i == k == 0:
            p = p + iso
        elif i == k == 1:
            r = r + iso
        else:
            q = q + iso
        if i == k:
            p, q, r = p + alpha[0], q + alpha[1], r + alpha[2]
        return p, q, r

    def product(u, v):
        (a, b_, c), (d, e, f) = u, v
        return np.stack((a * d, a * e + b_ * d, a * f + b_ * e + c * d, b_ * f + c * e, c * f), axis=-1)

    return product(entry(0, 0), entry(1, 1)) - product(entry(0, 1), entry(1, 0))


def reference_determinant(H, mu: float, eta: float, tension_only: bool = False) -> np.ndarray:
    """det Q_I(n) at F_e = I for the N_DIRECTIONS directions of :func:`ellipticity_margin`, shape (..., N)."""
    angles = np.arange(N_DIRECTIONS) * (np.pi / N_DIRECTIONS)
    return acoustic_determinant(_reference_moduli(H, mu, eta, tension_only), angles)


def _sampled_minimum(ratio: np.ndarray, step: float, return_direction: bool = False):
    """Minimum over the last axis (N_DIRECTIONS samples, period pi), refined by a parabola."""
    i = np.argmin(ratio, axis=-1)
    take = lambda j: np.take_along_axis(ratio, (j % N_DIRECTIONS)[..., None], axis=-1)[..., 0]  # noqa: E731
    left, centre, right = take(i - 1), take(i), take(i + 1)
    # Vertex of the parabola through the three samples (periodic in t with period pi).
    curvature = left - 2.0 * centre + right
    shift = np.where(curvature > 0, 0.5 * (left - right) / np.where(curvature > 0, curvature, 1.0), 0.0)
    shift = np.clip(shift, -1.0, 1.0)
    margin = np.minimum(centre, centre - 0.25 * (left - right) * shift)
    if return_direction:
        return margin, np.mod((i + shift) * step, np.pi)
    return margin


def _diagonal_determinant_coefficients(f_er, f_eth, k_h: float, mu: float, eta: float, tension_only: bool):
    """det Q(n) = C4 cos^4 + C22 cos^2 sin^2 + C0 sin^4 for F_e = diag(f_er, f_eth), H = diag(1 - k_h, k_h).

    For diagonal F_e and H, b, h and sigma are diagonal, so A_ijkl (module docstring) has only
    the 8 entries whose indices pair up (A_1111, A_2222, A_1122, A_2211, A_1212, A_2121,
    A_1221, A_2112); then Q_11 = A_1111 c^2 + A_1212 s^2, Q_22 = A_2121 c^2 + A_2222 s^2 and
    Q_12 = (A_1122 + A_1221) c s, Q_21 = (A_2211 + A_2112) c s. Equal to
    :func:`acoustic_determinant` of :func:`incremental_moduli` to rounding, without the
    (..., 2, 2, 2, 2) tensors (9x less time on a 193-frame run).
    """
    f_er = np.asarray(f_er, dtype=float)
    f_eth = np.asarray(f_eth, dtype=float)
    b1, b2 = f_er**2, f_eth**2
    h1, h2 = (1.0 - k_h) * b1, k_h * b2
    inv_J2 = (f_er * f_eth) ** -2.0
    x = h1 + h2 - 1.0
    fiber = eta * (np.maximum(x, 0.0) if tension_only else x)
    stiff = eta * ((x > 0.0) * 1.0 if tension_only else np.ones_like(x))
    s1 = mu * (b1 - inv_J2) + fiber * h1
    s2 = mu * (b2 - inv_J2) + fiber * h2
    a1111 = mu * b1 + 3.0 * mu * inv_J2 + 2.0 * stiff * h1 * h1 + fiber * h1 + s1
    a2222 = mu * b2 + 3.0 * mu * inv_J2 + 2.0 * stiff * h2 * h2 + fiber * h2 + s2
    cross = 2.0 * mu * inv_J2 + 2.0 * stiff * h1 * h2
    a1212 = mu * b2 + fiber * h2
    a2121 = mu * b1 + fiber * h1
    q12 = cross + s1 + mu * inv_J2  # A_1122 + A_1221
    q21 = cross + s2 + mu * inv_J2  # A_2211 + A_2112
    return a1111 * a2121, a1111 * a2222 + a1212 * a2121 - q12 * q21, a1212 * a2222


def diagonal_ellipticity_margin(f_er, f_eth, k_h: float, mu: float, eta: float, tension_only: bool = False):
    """:func:`ellipticity_margin` of F_e = diag(f_er, f_eth) with H = diag(1 - k_h, k_h) (radial states).

    The same sampled directions and parabola refinement, with det Q(n) from the closed form of
    :func:`_diagonal_determinant_coefficients`.
    """
    step = np.pi / N_DIRECTIONS
    angles = np.arange(N_DIRECTIONS) * step
    c2, s2 = np.cos(angles) ** 2, np.sin(angles) ** 2
    basis = np.stack((c2 * c2, c2 * s2, s2 * s2))  # (3, m)
    coefficients = _diagonal_determinant_coefficients(f_er, f_eth, k_h, mu, eta, tension_only)
    rest = _diagonal_determinant_coefficients(1.0, 1.0, k_h, mu, eta, tension_only)
    reference = sum(float(c) * row for c, row in zip(rest, basis, strict=True))
    det = sum(np.asarray(c)[..., None] * row for c, row in zip(coefficients, basis, strict=True))
    return _sampled_minimum(det / reference, step)


def _orthotropic_entries(A):
    """Entries of A (normal = axis 0, tangent = axis 1) used by the complementing condition."""
    return (
        A[..., 0, 0, 0, 0],
        A[..., 1, 1, 1, 1],
        A[..., 0, 0, 1, 1],
        A[..., 1, 1, 0, 0],
        A[..., 0, 1, 0, 1],
        A[..., 1, 0, 1, 0],
        A[..., 0, 1, 1, 0],
        A[..., 1, 0, 0, 1],
    )


def border_determinant(A, tension_k=0.0) -> np.ndarray:
    """Lopatinskii determinant of the traction condition for orthotropic, border-aligned moduli.

    Half-plane x_n > 0 (inward normal = axis 0, tangent = axis 1), modes a exp(i k (s + p x_n))
    with Im p > 0. det Q(p) = a4 p^4 + a2 p^2 + a0 (even in p for aligned orthotropy); its
    decaying roots p1, p2 enter through q = p1 p2 = -sqrt(a0 / a4) and |s| = |p1 + p2| =
    sqrt(a2 / a4 + 2 sqrt(a0 / a4)) only, so the determinant, divided by p2 - p1, stays
    continuous where the roots are double. With mode vectors a = (-Q_12, Q_11) and traction
    vectors B(p) a (docs/well-posedness.md):

        D = f0 g0 + f1 g1 q^2 + f0 g1 (s^2 - q) - f1 g0 q + tension_k e g1 q |s|,

    f0 = A1122 A1212, f1 = -A1111 A1221, g0 = A2121 A1212 - A2112 e, g1 = A1111 A2121,
    e = A1122 + A1221, and ``tension_k`` = tau k (a border line tension tau, wavenumber k).
    NaN where the state is not elliptic along the border (a root on the real axis).

    Args:
        A: Incremental moduli (..., 2, 2, 2, 2), axes (normal, tangent).
        tension_k: tau k (units of stress), broadcast against the points.

    Returns:
        D, shape (...).
    """
    a1111, a2222, a1122, a2211, a1212, a2121, a1221, a2112 = _orthotropic_entries(np.asarray(A, dtype=float))
    e = a1122 + a1221
    a4 = a1111 * a2121
    a0 = a1212 * a2222
    a2 = a1111 * a2222 + a1212 * a2121 - e * (a2211 + a2112)
    with np.errstate(invalid="ignore", divide="ignore"):
        root = np.sqrt(a0 / a4)
        q = -root
        s2 = -a2 / a4 - 2.0 * root  # (p1 + p2)^2 <= 0 for decaying pairs
        elliptic = (a4 > 0) & (a0 > 0) & (a2 / a4 > -2.0 * root)
        f0, f1 = a1122 * a1212, -a1111 * a1221
        g0, g1 = a2121 * a1212 - a2112 * e, a4
        D = f0 * g0 + f1 * g1 * q * q + f0 * g1 * (s2 - q) - f1 * g0 * q + tension_k * e * g1 * q * np.sqrt(-s2)
    return np.where(elliptic, D, np.nan)


def border_stability_margin(F, H, mu: float, eta: float, tension_only: bool = False, tension_k=0.0):
    """D(F_e) / D(I) of :func:`border_determinant` for a border with inward normal e_1.

    1 at rest (traction-free, tau = 0); <= 0 where a surface (Biot) instability of the border
    sets in: undulations of every short wavelength grow when ``tension_k`` = 0. NaN where the
    state is not elliptic along the border.
    """
    F = np.asarray(F, dtype=float)
    H = np.broadcast_to(np.asarray(H, dtype=float), F.shape)
    reference = border_determinant(_reference_moduli(H, mu, eta, tension_only))
    return border_determinant(incremental_moduli(F, H, mu, eta, tension_only), tension_k) / reference


def radial_margins(f_er, f_eth, R, params, border_mode: int = 2):
    """Both margins along radial solutions: F_e = diag(f_er, f_eth), H = diag(1 - k_h, k_h).

    Args:
        f_er, f_eth: Elastic stretches (time, X); column 0 is the front.
        R: Front radius (time,), um: a border tension acts on the border's lowest shape
            mode, wavenumber k = border_mode / R (local, half-plane estimate).
        params: :class:`~woundflow.params.Params`.
        border_mode: Circumferential mode number m of that wavenumber (2: the lowest that
            changes the border's shape).

    Returns:
        (ellipticity margin (time, X), border stability margin (time,)).
    """
    p = params
    f_er = np.asarray(f_er, dtype=float)
    F = np.zeros(f_er.shape + (2, 2))
    F[..., 0, 0] = f_er
    F[..., 1, 1] = np.asarray(f_eth, dtype=float)
    H = structure_tensor(p.k_h)
    interior = diagonal_ellipticity_margin(f_er, f_eth, p.k_h, p.mu, p.eta, p.tension_only)
    tension_k = p.border_tension * border_mode / np.asarray(R, dtype=float)
    border = border_stability_margin(F[:, 0], H, p.mu, p.eta, p.tension_only, tension_k)
    return interior, border


def first_loss(time, margin) -> tuple[float, int]:
    """First time a margin reaches 0 (linear interpolation between frames) and that frame.

    Args:
        time: Output times (nt,), h.
        margin: Margin per frame (nt,); NaN (no longer elliptic along the border) counts as lost.

    Returns:
        (time, index of the first frame at or past the loss); (NaN, -1) when never.
    """
    time = np.asarray(time, dtype=float)
    margin = np.asarray(margin, dtype=float)
    lost = np.flatnonzero(~(margin > 0.0))
    if lost.size == 0:
        return float("nan"), -1
    i = int(lost[0])
    if i == 0 or not np.isfinite(margin[i]):
        return float(time[i]), i
    fraction = margin[i - 1] / (margin[i - 1] - margin[i])
    return float(time[i - 1] + fraction * (time[i] - time[i - 1])), i


def loss_attributes(time, X, interior, border) -> dict[str, float]:
    """``ellipticity_loss_time``, ``ellipticity_loss_X`` and ``border_instability_time`` (NaN when never)."""
    t_interior, i = first_loss(time, np.min(interior, axis=-1))
    where = float(np.asarray(X)[int(np.argmin(interior[i]))]) if i >= 0 else float("nan")
    t_border, _ = first_loss(time, border)
    return {"ellipticity_loss_time": t_interior, "ellipticity_loss_X": where, "border_instability_time": t_border}


def stability_warning(attrs, mode_loss: tuple[float, int] | None = None) -> str | None:
    """The command line's warning when a radial run passed a loss of 2D well-posedness, else None.

    ``mode_loss``: (time, mode) of the first loss over the border modes
    (:func:`woundflow.stability.first_loss`), reported when given (NaN time: no mode lost).

    Both margins are local, short-wave conditions: the limit n -> infinity of the border-mode
    analysis (:func:`woundflow.stability.border_modes`), whose loss time per mode n tends to the
    margins' as n grows (docs/well-posedness.md section 6). A border mode of finite n can lose
    stability earlier (the paper's fiber presets: n = 5-6, 0.8 to 1.7 h earlier), so the time in the
    warning is an upper bound of the first loss, and the warning says so.
    """
    parts = []
    t_interior = attrs.get("ellipticity_loss_time", float("nan"))
    t_border = attrs.get("border_instability_time", float("nan"))
    if np.isfinite(t_interior):
        parts.append(
            f"ellipticity lost at t = {t_interior:.2f} h, X = {attrs.get('ellipticity_loss_X'):.0f} um "
            "(the 2D velocity problem admits shear bands)"
        )
    if np.isfinite(t_border):
        parts.append(
            f"the border's complementing condition fails at t = {t_border:.2f} h "
            "(a surface instability: short border undulations grow)"
        )
    if not parts:
        return None
    first = np.nanmin([t_interior, t_border])
    if mode_loss is None:
        modes = "a border mode of finite n can lose stability earlier (`woundflow stability` gives the first loss)"
    elif np.isfinite(mode_loss[0]):
        modes = f"the border-mode analysis finds the first loss at t = {mode_loss[0]:.2f} h (mode n = {mode_loss[1]})"
    else:
        modes = "the border-mode analysis (modes 2-16) finds no earlier loss"
    return (
        f"the radial solution is not 2D-stable after t = {first:.2f} h at the latest: "
        + "; ".join(parts)
        + f". These are short-wave (n -> infinity) limits; {modes}. See docs/well-posedness.md; "
        "fiber_law='tension-only' and border_tension regularize"
    )
