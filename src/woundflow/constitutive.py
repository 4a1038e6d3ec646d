"""Constitutive law of the radially symmetric model (`eq:radial_system`).

Pure, vectorized functions of the elastic stretches ``f_er``, ``f_eth`` (scalars or
arrays). They use arithmetic only, so the solvers compile the very same functions
with numba; the NumPy backend calls them as they are.

(They call no other module-level function, so that numba can compile each alone.)

The material is the 3D incompressible neo-Hookean plate with in-plane fibers
(`eq:W`, `eq:sigma3d_exp`), reduced by plane stress (sigma_zz = 0, `pressure`):
f_ez = 1 / (f_er f_eth) and p = mu f_ez**2. The fiber structure tensor is
H = diag(1 - k_h, k_h) in (r, theta), as in `eq:radial_system` (and CONVENTIONS.md).

Fiber laws (``Params.fiber_law``). The paper's fiber energy eta/4 (I_k - 1)^2 (`eq:W`)
resists compression of the fibers too; with ``tension_only=True`` the energy is
eta/4 <I_k - 1>_+^2 (fibers carry tension only, as in Holzapfel-Gasser-Ogden models):
the fiber stress factor eta (I_k - 1) becomes eta <I_k - 1>_+. The energy is C^1, the
stress continuous, the tangent jumps at I_k = 1; :func:`stress_tangent` returns the
one-sided tangent of the compressed side at I_k = 1 exactly (a generalized Jacobian,
with which Newton's method on this piecewise-smooth stress converges locally
superlinearly; ``docs/well-posedness.md``).
"""

from __future__ import annotations

import numpy as np

__all__ = [
    "fiber_invariant",
    "stresses",
    "stress_tangent",
    "rearrangement_rates",
    "dissipation",
    "strain_energy_density",
    "planar_stress_tensor",
    "inelastic_rate_tensor",
    "fiber_structure_tensor",
    "strain_energy_density_tensor",
]


def fiber_invariant(f_er, f_eth, k_h):
    """I_k = F_e^T F_e : H = (1 - k_h) f_er**2 + k_h f_eth**2."""
    return (1.0 - k_h) * f_er * f_er + k_h * f_eth * f_eth


def stresses(f_er, f_eth, mu, eta, k_h, tension_only=False):
    """Cauchy stresses (sigma_rr, sigma_thth) of `eq:radial_system`.

    sigma_rr = (mu + eta (1 - k_h)(I_k - 1)) f_er^2 - mu f_er^-2 f_eth^-2,
    sigma_thth = (mu + eta k_h (I_k - 1)) f_eth^2 - mu f_er^-2 f_eth^-2,
    with I_k - 1 replaced by <I_k - 1>_+ when ``tension_only``.
    """
    fiber = eta * ((1.0 - k_h) * f_er * f_er + k_h * f_eth * f_eth - 1.0)
    if tension_only:
        fiber = np.maximum(fiber, 0.0)
    pressure = mu / (f_er * f_er * f_eth * f_eth)
    sigma_rr = (mu + (1.0 - k_h) * fiber) * f_er * f_er - pressure
    sigma_thth = (mu + k_h * fiber) * f_eth * f_eth - pressure
    return sigma_rr, sigma_thth


def stress_tangent(f_er, f_eth, mu, eta, k_h, tension_only=False):
    """Partial derivatives of the stresses with respect to the stretches.

    With ``tension_only`` the fiber terms count only where I_k > 1 (at I_k = 1 the
    compressed side's one-sided derivative).

    Returns:
        (d sigma_rr/d f_er, d sigma_rr/d f_eth, d sigma_thth/d f_er, d sigma_thth/d f_eth).
    """
    fiber = eta * ((1.0 - k_h) * f_er * f_er + k_h * f_eth * f_eth - 1.0)
    # 1 where the fiber term acts (same type for scalars and arrays, for numba).
    active = ((fiber > 0.0) + (0.0 if tension_only else 1.0)) > 0.0
    if tension_only:
        fiber = np.maximum(fiber, 0.0)
    pressure = mu / (f_er * f_er * f_eth * f_eth)
    er2 = f_er * f_er
    eth2 = f_eth * f_eth
    d_fiber_der = 2.0 * eta * (1.0 - k_h) * f_er * active
    d_fiber_deth = 2.0 * eta * k_h * f_eth * active
    # d(pressure)/d f = -2 pressure / f
    drr_der = (1.0 - k_h) * d_fiber_der * er2 + 2.0 * (mu + (1.0 - k_h) * fiber) * f_er + 2.0 * pressure / f_er
    drr_deth = (1.0 - k_h) * d_fiber_deth * er2 + 2.0 * pressure / f_eth
    dtt_der = k_h * d_fiber_der * eth2 + 2.0 * pressure / f_er
    dtt_deth = k_h * d_fiber_deth * eth2 + 2.0 * (mu + k_h * fiber) * f_eth + 2.0 * pressure / f_eth
    return drr_der, drr_deth, dtt_der, dtt_deth


def rearrangement_rates(sigma_rr, sigma_thth, beta, zeta):
    """Fluidic rearrangement rates (gamma_Dr, gamma_Dth) of `eq:radial_system` (`eq:GammaD2`).

    gamma_Dr = beta/2 (s_rr - s_thth) + zeta/3 (2 s_rr - s_thth), and symmetrically;
    their sum zeta (s_rr + s_thth) / 3 is the out-of-plane (thickness) rearrangement.
    """
    planar = 0.5 * beta * (sigma_rr - sigma_thth)
    gamma_dr = planar + zeta / 3.0 * (2.0 * sigma_rr - sigma_thth)
    gamma_dth = -planar + zeta / 3.0 * (2.0 * sigma_thth - sigma_rr)
    return gamma_dr, gamma_dth


def dissipation(sigma_rr, sigma_thth, gamma_dr, gamma_dth):
    """Rearrangement power sigma : Gamma_D = sigma_rr gamma_Dr + sigma_thth gamma_Dth.

    With sigma_zz = 0 the zz component of Gamma_D does no work. For the law of
    `eq:GammaD2` this equals (beta + zeta) sigma_D||:sigma_D|| + zeta/6 tr(sigma)^2 >= 0.
    """
    return sigma_rr * gamma_dr + sigma_thth * gamma_dth


def strain_energy_density(f_er, f_eth, mu, eta, k_h, tension_only=False):
    """Elastic energy per unit (stress-free = current, J_e = 1) volume, `eq:W`.

    W = mu/2 (f_er^2 + f_eth^2 + f_ez^2 - 3) + eta/4 (I_k - 1)^2 with f_ez = 1/(f_er f_eth)
    (eta/4 <I_k - 1>_+^2 when ``tension_only``).
    """
    f_ez = 1.0 / (f_er * f_eth)
    fiber = (1.0 - k_h) * f_er * f_er + k_h * f_eth * f_eth - 1.0
    if tension_only:
        fiber = np.maximum(fiber, 0.0)
    return 0.5 * mu * (f_er * f_er + f_eth * f_eth + f_ez * f_ez - 3.0) + 0.25 * eta * fiber * fiber


# --- General 2x2 tensors (the 2D solver, `2Dsystem`). The radial functions above are these
# evaluated at F_e = diag(f_er, f_eth), H = diag(1 - k_h, k_h) (tests check it). Written with
# arithmetic on the components only, so they accept complex arrays (complex-step derivatives).


def fiber_structure_tensor(normal, k_h):
    """H = (1 - k_h) n n + k_h t t for unit vectors ``normal[..., 2]`` (t = n rotated by 90 degrees).

    Returns:
        Array ``[..., 2, 2]``; for n = e_r this is the radial model's diag(1 - k_h, k_h) in (r, theta).
    """
    import numpy as np

    n = np.asarray(normal, dtype=float)
    nn = n[..., :, None] * n[..., None, :]
    eye = np.eye(2)
    return (1.0 - k_h) * nn + k_h * (eye - nn)


def planar_stress_tensor(fe, h, mu, eta, tension_only=False):
    """Planar Cauchy stress sigma_|| of `eq:sigma3d_exp` under plane stress (`pressure`), 2x2.

    sigma = mu F_e F_e^T + eta (I_k - 1) F_e H F_e^T - mu det(F_e)^-2 I, with I_k = F_e^T F_e : H;
    with ``tension_only`` the fiber term is eta <I_k - 1>_+ (fibers carry no compression).

    Args:
        fe: Elastic deformation F_e, ``[..., 2, 2]`` (real or complex).
        h: Fiber structure tensor H in the stress-free configuration, ``[..., 2, 2]``.
        mu, eta: Ground shear modulus and fiber modulus.
        tension_only: Use the tension-only fiber law.
    """
    import numpy as np

    a, b, c, d = fe[..., 0, 0], fe[..., 0, 1], fe[..., 1, 0], fe[..., 1, 1]
    h11, h12, h22 = h[..., 0, 0], h[..., 0, 1], h[..., 1, 1]
    # F_e H F_e^T, component by component
    fh11 = a * (a * h11 + b * h12) + b * (a * h12 + b * h22)
    fh12 = a * (c * h11 + d * h12) + b * (c * h12 + d * h22)
    fh22 = c * (c * h11 + d * h12) + d * (c * h12 + d * h22)
    stretch = fh11 + fh22 - 1.0  # I_k - 1
    if tension_only:
        stretch = np.where(np.real(stretch) > 0.0, stretch, 0.0 * stretch)
    fiber = eta * stretch
    det = a * d - b * c
    pressure = mu / (det * det)
    s11 = mu * (a * a + b * b) + fiber * fh11 - pressure
    s12 = mu * (a * c + b * d) + fiber * fh12
    s22 = mu * (c * c + d * d) + fiber * fh22 - pressure
    return np.stack([np.stack([s11, s12], axis=-1), np.stack([s12, s22], axis=-1)], axis=-2)


def inelastic_rate_tensor(sigma, gamma, beta, zeta):
    """Planar inelastic rate Gamma = (gamma + zeta/6 tr sigma) I + (beta + zeta) sigma_D of `2Dsystem`.

    Its trace-free part is the in-plane rearrangement, its trace 2 gamma + zeta/3 tr sigma the areal
    growth plus the thickness rearrangement; for diagonal sigma its diagonal is gamma + (gamma_Dr,
    gamma_Dth) of :func:`rearrangement_rates`.
    """
    import numpy as np

    trace = sigma[..., 0, 0] + sigma[..., 1, 1]
    iso = gamma + zeta / 6.0 * trace - 0.5 * (beta + zeta) * trace
    eye = np.eye(2)
    return (beta + zeta) * sigma + iso[..., None, None] * eye


def strain_energy_density_tensor(fe, h, mu, eta, tension_only=False):
    """W(F_e) of `eq:W` under plane stress for 2x2 F_e: mu/2 (F_e:F_e + det(F_e)^-2 - 3) + eta/4 (I_k - 1)^2.

    With ``tension_only`` the fiber term is eta/4 <I_k - 1>_+^2; for diagonal F_e this is
    :func:`strain_energy_density`.
    """
    import numpy as np

    a, b, c, d = fe[..., 0, 0], fe[..., 0, 1], fe[..., 1, 0], fe[..., 1, 1]
    h11, h12, h22 = h[..., 0, 0], h[..., 0, 1], h[..., 1, 1]
    stretch = (
        a * (a * h11 + b * h12) + b * (a * h12 + b * h22) + c * (c * h11 + d * h12) + d * (c * h12 + d * h22) - 1.0
    )
    if tension_only:
        stretch = np.maximum(stretch, 0.0)
    det = a * d - b * c
    return 0.5 * mu * (a * a + b * b + c * c + d * d + 1.0 / (det * det) - 3.0) + 0.25 * eta * stretch * stretch
