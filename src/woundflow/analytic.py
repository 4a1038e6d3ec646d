"""Closed-form solutions used to verify the solvers.

Instantaneous (t -> 0) response. At t = 0 the tissue is stress free (F_e = I), so
Gamma_D = 0 and only growth acts: the velocity field is that of a linear elastic
annulus with the isotropic planar eigenstrain rate gamma, fixed at r_out and traction
free at R = r0, whatever beta and zeta are.

Linearizing `eq:radial_system` about F_e = I (plane stress, 3D incompressible,
p = mu f_ez^2 ~ mu (1 - 2 tr E)) gives a cylindrically orthotropic law for the
elastic strains e_r = u' - g, e_th = u/r - g (g = gamma t):

    sigma_rr   = C11 e_r + C12 e_th,   C11 = 4 mu + 2 eta (1 - k_h)^2,
    sigma_thth = C12 e_r + C22 e_th,   C12 = 2 mu + 2 eta k_h (1 - k_h),
                                        C22 = 4 mu + 2 eta k_h^2.

Equilibrium sigma_rr' + (sigma_rr - sigma_thth)/r = 0 becomes
C11 (u'' + u'/r) - C22 u/r^2 = (C11 - C22) g / r, solved by
u = g (r + c1 r^k + c2 r^-k) with k = sqrt(C22/C11); c1, c2 follow from u(r_out) = 0
and sigma_rr(r0) = 0. Since u is linear in g, v = du/dt = gamma (r + c1 r^k + c2 r^-k).
"""

from __future__ import annotations

import numpy as np

from woundflow.params import Params

__all__ = ["orthotropic_moduli", "initial_velocity"]


def orthotropic_moduli(mu: float, eta: float, k_h: float) -> tuple[float, float, float]:
    """Linearized plane-stress moduli (C11, C12, C22) of the fiber-reinforced plate at F_e = I."""
    c11 = 4.0 * mu + 2.0 * eta * (1.0 - k_h) ** 2
    c12 = 2.0 * mu + 2.0 * eta * k_h * (1.0 - k_h)
    c22 = 4.0 * mu + 2.0 * eta * k_h**2
    return c11, c12, c22


def initial_velocity(params: Params, r: np.ndarray) -> np.ndarray:
    """Instantaneous elastic velocity v(r, t=0) of the annulus [r0, r_out] (um/h).

    Args:
        params: Model parameters (beta and zeta do not enter).
        r: Radii in [r0, r_out] (um).
    """
    p = params
    c11, c12, c22 = orthotropic_moduli(p.mu, p.eta, p.k_h)
    k = np.sqrt(c22 / c11)
    R, Ro = p.r0, p.r_out
    # Rows: u(r_out) = 0 ; C11 u'(R) + C12 u(R)/R - (C11 + C12) = 0 (per unit g).
    matrix = np.array(
        [
            [Ro**k, Ro**-k],
            [(c11 * k + c12) * R ** (k - 1.0), (-c11 * k + c12) * R ** (-k - 1.0)],
        ]
    )
    rhs = np.array([-Ro, 0.0])
    c1, c2 = np.linalg.solve(matrix, rhs)
    r = np.asarray(r, dtype=float)
    return p.gamma * (r + c1 * r**k + c2 * r**-k)
