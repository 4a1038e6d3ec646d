"""Energy bookkeeping of a simulation (`eq:dEw_dt`, `eq:Ewdynamic`).

With the elastic energy of the monolayer E = int h W dA (J_e = 1, so W per stress-free
volume is W per current volume) and d ln(h dA)/dt = div v (3D) = 2 gamma, the reduced
model satisfies exactly

    dE/dt = P_deformation - P_growth_stress - P_dissipation + P_growth_energy,

    P_deformation   = int h (sigma_rr dv/dr + sigma_thth v/r) dA,
    P_growth_stress = int h gamma (sigma_rr + sigma_thth) dA,
    P_dissipation   = int h sigma : Gamma_D dA >= 0,
    P_growth_energy = int h 2 gamma W dA,

the three terms of `eq:Ewdynamic` with sigma:Gamma split as in `eq:power_growth`. All
integrals are per unit initial thickness h0 (so h -> ``thickness``) over the annulus,
dA = 2 pi r dr. Separately, the planar equilibrium with sigma_rr(R) = 0 and v(r_out) = 0
makes int (sigma_rr dv/dr + sigma_thth v/r) dA vanish (no thickness weight): the
``planar_stress_power`` diagnostic.
"""

from __future__ import annotations

import numpy as np
import xarray as xr
from scipy.integrate import cumulative_trapezoid, trapezoid

__all__ = ["energy_budget"]


def _area_integral(density: np.ndarray, r: np.ndarray) -> np.ndarray:
    return trapezoid(2.0 * np.pi * r * density, r, axis=-1)


def energy_budget(ds: xr.Dataset) -> xr.Dataset:
    """Elastic energy and the power terms of its balance, per unit initial thickness.

    Args:
        ds: A simulation Dataset (any solver; layout of :mod:`woundflow.fields`).

    Returns:
        Dataset over ``time`` with ``elastic_energy`` (mu um^2), the powers
        ``deformation_power``, ``growth_stress_power``, ``dissipation_power``,
        ``growth_energy_power``, their balance ``energy_rate`` (mu um^2/h), the time
        integral of the balance ``energy_from_rates`` (to compare with
        ``elastic_energy - elastic_energy[0]``) and ``planar_stress_power``.
    """
    gamma = float(ds.attrs["gamma"])
    r = ds["r"].values
    h = ds["thickness"].values
    s_rr, s_tt = ds["sigma_rr"].values, ds["sigma_thth"].values
    W = ds["energy_density"].values
    stress_power = s_rr * ds["dv_dr"].values + s_tt * ds["v_over_r"].values
    terms = {
        "elastic_energy": _area_integral(h * W, r),
        "deformation_power": _area_integral(h * stress_power, r),
        "growth_stress_power": _area_integral(h * gamma * (s_rr + s_tt), r),
        "dissipation_power": _area_integral(h * ds["dissipation"].values, r),
        "growth_energy_power": _area_integral(h * 2.0 * gamma * W, r),
        "planar_stress_power": _area_integral(stress_power, r),
        "planar_stress_power_scale": _area_integral(
            np.abs(s_rr * ds["dv_dr"].values) + np.abs(s_tt * ds["v_over_r"].values), r
        ),
    }
    rate = (
        terms["deformation_power"]
        - terms["growth_stress_power"]
        - terms["dissipation_power"]
        + terms["growth_energy_power"]
    )
    terms["energy_rate"] = rate
    t = ds["time"].values
    terms["energy_from_rates"] = cumulative_trapezoid(rate, t, initial=0.0)
    units = {"elastic_energy": "mu um^2", "energy_from_rates": "mu um^2"}
    return xr.Dataset(
        {name: ("time", values, {"units": units.get(name, "mu um^2/h")}) for name, values in terms.items()},
        coords={"time": ds["time"]},
        attrs={"note": "per unit initial thickness h0; dA = 2 pi r dr"},
    )
